//! Property tests over the positions reader of `teleswarm topology` (CSV and JSON): arbitrary
//! text and mutations of valid files (teleswarm-fuzzkit's byte mutations, splices between the
//! two formats, line edits) never panic; a refusal names the file; accepted positions are at
//! least two UAVs with distinct ids 1..=65535 at finite coordinates, and read back identical
//! from their canonical CSV.

use nalgebra::Vector3;
use proptest::prelude::*;
use teleswarm::topology_cmd::{parse_positions, read_positions};
use teleswarm_fuzzkit::bytes::{apply, mutations};
use teleswarm_fuzzkit::lines::{apply_line_edit, line_edit};
use teleswarm_fuzzkit::no_panic;

const CSV: &str = "id,x,y,z\n1,3,3,2.5\n2,0,0,0\n3,6,4,0\n4,0,5,0\n5,5,0,-1\n";
const JSON: &str =
    r#"[{"id": 1, "x": 3, "y": 3, "z": 2.5}, {"id": 2, "x": 0, "y": 0, "z": 0}, {"id": 3, "x": 6, "y": 4, "z": 0}]"#;
const FILE: &str = "positions.in";

/// The canonical CSV of some positions (`{:?}` prints an f64 that parses back to the same bits).
fn canonical_csv(p: &[(u16, Vector3<f64>)]) -> String {
    let rows = p.iter().map(|(id, q)| format!("{id},{:?},{:?},{:?}\n", q.x, q.y, q.z));
    std::iter::once("id,x,y,z\n".to_string()).chain(rows).collect()
}

fn parse_checked(text: &[u8], json: bool) {
    let text = String::from_utf8_lossy(text);
    let out = no_panic("the positions reader", text.as_bytes(), || parse_positions(&text, FILE, json));
    match out {
        Err(e) => assert!(format!("{e:#}").starts_with(&format!("{FILE}: ")), "an error that names no file: {e:#}"),
        Ok(p) => {
            assert!(p.len() >= 2);
            let mut ids: Vec<u16> = p.iter().map(|(id, _)| *id).collect();
            ids.sort();
            ids.dedup();
            assert_eq!(ids.len(), p.len(), "an id twice");
            assert!(p.iter().all(|(id, v)| *id >= 1 && v.iter().all(|x| x.is_finite())));
            let again = parse_positions(&canonical_csv(&p), "canonical.csv", false).expect("canonical CSV");
            let bits = |p: &[(u16, Vector3<f64>)]| p.iter().map(|(i, q)| (*i, q.map(f64::to_bits))).collect::<Vec<_>>();
            assert_eq!(bits(&again), bits(&p), "not read back the same from {}", canonical_csv(&p));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_text_never_panics(text in prop::collection::vec(any::<u8>(), 0..200), json in any::<bool>()) {
        parse_checked(&text, json);
    }

    /// A valid file mutated; a splice copies from the file of the other format.
    #[test]
    fn mutated_files_never_panic(ms in mutations(), json in any::<bool>()) {
        let (text, donor) = if json { (JSON, CSV) } else { (CSV, JSON) };
        parse_checked(&apply(text.as_bytes().to_vec(), &ms, donor.as_bytes()), json);
    }

    #[test]
    fn line_edits_never_panic(edits in prop::collection::vec(line_edit(), 1..4)) {
        let text = edits.iter().fold(CSV.to_string(), |t, e| apply_line_edit(&t, e));
        parse_checked(text.as_bytes(), false);
    }

    /// Numbers of every size in valid rows: huge, tiny, negative zero, exponents; ids at and
    /// past both ends of 1..=65535.
    #[test]
    fn extreme_numbers_never_panic(
        xs in prop::collection::vec(any::<f64>(), 6),
        ids in prop::collection::vec(prop_oneof![0u32..=2, 65534u32..=65537, any::<u32>()], 2),
    ) {
        let text = format!("id,x,y,z\n{},{:e},{:e},{:e}\n{},{:e},{:e},{:e}\n", ids[0], xs[0], xs[1], xs[2], ids[1], xs[3], xs[4], xs[5]);
        parse_checked(text.as_bytes(), false);
    }
}

#[test]
fn the_valid_files_are_read() {
    for (text, ext, n) in [(CSV, "csv", 5), (JSON, "json", 3)] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(format!("p.{ext}"));
        std::fs::write(&path, text).unwrap();
        let p = read_positions(&path).unwrap();
        assert_eq!(p.len(), n);
        assert_eq!(parse_positions(&canonical_csv(&p), "c.csv", false).unwrap(), p);
    }
}
