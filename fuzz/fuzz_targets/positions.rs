//! The positions reader of `teleswarm topology` (CSV, and JSON when the first byte says so) on any
//! text: no panic; a refusal names the file; accepted positions are at least 2 distinct ids
//! 1..=65535 at finite coordinates, and read back the same from their canonical CSV.
#![no_main]

use libfuzzer_sys::fuzz_target;
use teleswarm::topology_cmd::parse_positions;

fuzz_target!(|bytes: &[u8]| {
    let Some((&first, rest)) = bytes.split_first() else { return };
    let Ok(text) = std::str::from_utf8(rest) else { return };
    match parse_positions(text, "p.txt", first & 1 == 1) {
        Err(e) => assert!(format!("{e:#}").starts_with("p.txt: "), "{e:#}"),
        Ok(p) => {
            assert!(p.len() >= 2 && p.iter().all(|(id, q)| *id >= 1 && q.iter().all(|x| x.is_finite())));
            let csv: String = std::iter::once("id,x,y,z\n".to_string())
                .chain(p.iter().map(|(id, q)| format!("{id},{:?},{:?},{:?}\n", q.x, q.y, q.z)))
                .collect();
            assert_eq!(parse_positions(&csv, "canonical.csv", false).unwrap(), p);
        }
    }
});
