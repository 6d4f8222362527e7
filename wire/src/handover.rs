//! The bundle a peer hands its files over in, to `teleswarm record` (docs/wire.md, "Handing the
//! files over"): the protocol version byte, a u8 count, then per file a u8 tag, a u64
//! little-endian length and that many bytes. Tags are strictly increasing, so each file appears
//! at most once and a bundle has exactly one encoding.
//!
//! Plain bytes rather than zenoh-ext's serialization: a bundle is mostly file contents, which
//! pass through unchanged, and a reader in any language needs nothing but this paragraph.

use teleswarm_proto::{PROTOCOL_VERSION, WireError};

/// One of the files a peer hands over; the tag is its byte on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum HandoverFile {
    /// `trace/<peer>.csv` (agents and the operator).
    Trace = 1,
    /// The peer's `--report` JSON (netem's is `netem.json` of the run directory).
    Report = 2,
    /// The `--obs-log`: every observation sample it published, as `teleswarm run` reads it.
    ObsLog = 3,
    /// The `--events-log`: its events as raised, one JSON object per line.
    EventsLog = 4,
}

impl HandoverFile {
    pub const ALL: [HandoverFile; 4] =
        [HandoverFile::Trace, HandoverFile::Report, HandoverFile::ObsLog, HandoverFile::EventsLog];

    fn from_tag(tag: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|f| *f as u8 == tag)
    }
}

/// The bundle of `files`, which must be in tag order with no tag twice (a programming error
/// otherwise: the peer builds the list itself).
pub fn encode_bundle(files: &[(HandoverFile, Vec<u8>)]) -> Vec<u8> {
    assert!(files.windows(2).all(|w| w[0].0 < w[1].0), "handover files out of order");
    let len = 2 + files.iter().map(|(_, b)| 9 + b.len()).sum::<usize>();
    let mut out = Vec::with_capacity(len);
    out.push(PROTOCOL_VERSION);
    out.push(files.len() as u8);
    for (file, bytes) in files {
        out.push(*file as u8);
        out.extend((bytes.len() as u64).to_le_bytes());
        out.extend_from_slice(bytes);
    }
    out
}

/// The files of a bundle, in tag order.
pub fn decode_bundle(bytes: &[u8]) -> Result<Vec<(HandoverFile, Vec<u8>)>, WireError> {
    let mut rest = bytes;
    let mut take = |n: usize, field: &'static str| -> Result<&[u8], WireError> {
        if rest.len() < n {
            return Err(WireError::Truncated { field });
        }
        let (head, tail) = rest.split_at(n);
        rest = tail;
        Ok(head)
    };
    let version = take(1, "bundle.version")?[0];
    if version != PROTOCOL_VERSION {
        return Err(WireError::WrongVersion { found: version, expected: PROTOCOL_VERSION });
    }
    let count = take(1, "bundle.count")?[0];
    let mut files: Vec<(HandoverFile, Vec<u8>)> = Vec::with_capacity(usize::from(count).min(4));
    for _ in 0..count {
        let tag = take(1, "bundle.tag")?[0];
        let file = HandoverFile::from_tag(tag).ok_or(WireError::UnknownTag { what: "handover file", tag })?;
        if files.last().is_some_and(|(last, _)| *last >= file) {
            return Err(WireError::Unordered { field: "bundle.tag" });
        }
        let len = u64::from_le_bytes(take(8, "bundle.len")?.try_into().expect("8 bytes"));
        let len = usize::try_from(len).map_err(|_| WireError::Truncated { field: "bundle.data" })?;
        files.push((file, take(len, "bundle.data")?.to_vec()));
    }
    if !rest.is_empty() {
        return Err(WireError::TrailingBytes { count: rest.len() });
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bundle_round_trips_and_its_layout_is_the_documented_one() {
        let files = vec![(HandoverFile::Trace, b"t_s\n".to_vec()), (HandoverFile::EventsLog, Vec::new())];
        let bytes = encode_bundle(&files);
        let mut expected = vec![PROTOCOL_VERSION, 2, 1];
        expected.extend(4u64.to_le_bytes());
        expected.extend(b"t_s\n");
        expected.push(4);
        expected.extend(0u64.to_le_bytes());
        assert_eq!(bytes, expected);
        assert_eq!(decode_bundle(&bytes).unwrap(), files);
        assert_eq!(decode_bundle(&encode_bundle(&[])).unwrap(), []);
    }

    #[test]
    fn every_malformed_bundle_is_refused_with_where_it_went_wrong() {
        let good = encode_bundle(&[(HandoverFile::Report, b"{}".to_vec()), (HandoverFile::ObsLog, vec![7; 3])]);
        // Every proper prefix is truncated, and one byte more is trailing.
        for n in 0..good.len() {
            assert!(matches!(decode_bundle(&good[..n]), Err(WireError::Truncated { .. })), "prefix {n}");
        }
        let mut long = good.clone();
        long.push(0);
        assert_eq!(decode_bundle(&long), Err(WireError::TrailingBytes { count: 1 }));
        let mut version = good.clone();
        version[0] ^= 0xff;
        assert!(matches!(decode_bundle(&version), Err(WireError::WrongVersion { .. })));
        let mut tag = good.clone();
        tag[2] = 9;
        assert_eq!(decode_bundle(&tag), Err(WireError::UnknownTag { what: "handover file", tag: 9 }));
        let twice =
            [vec![PROTOCOL_VERSION, 2], vec![2], 0u64.to_le_bytes().to_vec(), vec![2], 0u64.to_le_bytes().to_vec()];
        assert_eq!(decode_bundle(&twice.concat()), Err(WireError::Unordered { field: "bundle.tag" }));
        let mut huge = vec![PROTOCOL_VERSION, 1, 1];
        huge.extend(u64::MAX.to_le_bytes());
        assert!(matches!(decode_bundle(&huge), Err(WireError::Truncated { .. })));
    }
}
