//! Property tests over the positions reader of `teleswarm topology` (CSV and JSON): arbitrary
//! text and mutations of valid files never panic; a refusal names the file; an accepted file has
//! at least two UAVs, distinct ids and finite coordinates.

use proptest::prelude::*;
use std::panic::{AssertUnwindSafe, catch_unwind};
use teleswarm::topology_cmd::read_positions;

const CSV: &str = "id,x,y,z\n1,3,3,2.5\n2,0,0,0\n3,6,4,0\n4,0,5,0\n5,5,0,-1\n";
const JSON: &str =
    r#"[{"id": 1, "x": 3, "y": 3, "z": 2.5}, {"id": 2, "x": 0, "y": 0, "z": 0}, {"id": 3, "x": 6, "y": 4, "z": 0}]"#;

fn read_checked(text: &[u8], ext: &str) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(format!("positions.{ext}"));
    std::fs::write(&path, text).unwrap();
    let out = catch_unwind(AssertUnwindSafe(|| read_positions(&path)))
        .unwrap_or_else(|_| panic!("the reader panicked on {:?}", String::from_utf8_lossy(text)));
    match out {
        Err(e) => assert!(format!("{e:#}").contains("positions."), "an error that names no file: {e:#}"),
        Ok(p) => {
            assert!(p.len() >= 2);
            let mut ids: Vec<u16> = p.iter().map(|(id, _)| *id).collect();
            ids.sort();
            ids.dedup();
            assert_eq!(ids.len(), p.len(), "an id twice");
            assert!(p.iter().all(|(id, v)| *id >= 1 && v.iter().all(|x| x.is_finite())));
        }
    }
}

fn mutate(text: &str, edits: &[(usize, u8, u8)]) -> Vec<u8> {
    let mut b = text.as_bytes().to_vec();
    for &(i, byte, how) in edits {
        let n = b.len().max(1);
        match how % 3 {
            0 if !b.is_empty() => b[i % n] = byte,
            1 => b.insert(i % (b.len() + 1), byte),
            _ if !b.is_empty() => drop(b.remove(i % n)),
            _ => {}
        }
    }
    b
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_text_never_panics(text in prop::collection::vec(any::<u8>(), 0..200), ext in prop::sample::select(vec!["csv", "json", "txt"])) {
        read_checked(&text, ext);
    }

    #[test]
    fn mutated_files_never_panic(edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..5), json in any::<bool>()) {
        let (text, ext) = if json { (JSON, "json") } else { (CSV, "csv") };
        read_checked(&mutate(text, &edits), ext);
    }

    /// Numbers of every size in valid rows: huge, tiny, negative zero, exponents.
    #[test]
    fn extreme_numbers_never_panic(xs in prop::collection::vec(any::<f64>(), 6), ids in prop::collection::vec(any::<u32>(), 2)) {
        let text = format!("id,x,y,z\n{},{:e},{:e},{:e}\n{},{:e},{:e},{:e}\n", ids[0], xs[0], xs[1], xs[2], ids[1], xs[3], xs[4], xs[5]);
        read_checked(text.as_bytes(), "csv");
    }
}

#[test]
fn the_valid_files_are_read() {
    for (text, ext, n) in [(CSV, "csv", 5), (JSON, "json", 3)] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(format!("p.{ext}"));
        std::fs::write(&path, text).unwrap();
        assert_eq!(read_positions(&path).unwrap().len(), n);
    }
}
