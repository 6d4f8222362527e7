//! What more than one of wire's test files reads from docs/wire.md.

/// docs/wire.md, whole.
pub fn wire_md() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/wire.md")).expect("docs/wire.md exists")
}

/// The bytes of the annotated example after `marker` in `doc`: its first ```text block, one
/// `hex bytes  # comment` line after another.
pub fn annotated_bytes(doc: &str, marker: &str) -> Vec<u8> {
    let after =
        &doc[doc.find(marker).unwrap_or_else(|| panic!("docs/wire.md has the marker {marker}")) + marker.len()..];
    let block = &after[after.find("```text\n").expect("a ```text block follows the marker") + 8..];
    let block = &block[..block.find("```").expect("the block is closed")];
    block
        .lines()
        .flat_map(|line| line.split('#').next().unwrap().split_whitespace())
        .map(|h| u8::from_str_radix(h, 16).unwrap_or_else(|_| panic!("`{h}` is not a hex byte")))
        .collect()
}
