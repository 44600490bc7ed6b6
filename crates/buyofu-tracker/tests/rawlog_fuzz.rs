//! Raw byte logs read back (issue 11, fuzzing): what the writer wrote comes back exactly;
//! a log cut short, with bytes changed or made of anything at all is refused with an error
//! naming the file and where, never a panic, and never an allocation its bytes do not hold.

use buyofu_tracker::rawlog::{RawLog, RawLogError, RawLogWriter};
use proptest::prelude::*;
use std::path::Path;

fn write_log(path: &Path, headers: &[(String, String)], chunks: &[Vec<u8>]) {
    let h: Vec<(&str, String)> = headers.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    let mut w = RawLogWriter::create(path, &h).expect("create");
    for c in chunks {
        if c.is_empty() {
            w.mark();
        } else {
            w.record(c);
        }
    }
    w.finish().expect("finish");
}

fn headers() -> impl Strategy<Value = Vec<(String, String)>> {
    prop::collection::vec(("[a-z_]{1,10}", "[ -~]{0,30}"), 0..5)
}

fn chunks() -> impl Strategy<Value = Vec<Vec<u8>>> {
    prop::collection::vec(prop::collection::vec(any::<u8>(), 0..80), 0..12)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn what_is_written_is_read_back(headers in headers(), chunks in chunks()) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.log");
        write_log(&path, &headers, &chunks);
        let log = RawLog::read(&path).expect("read back");
        prop_assert_eq!(&log.headers, &headers);
        let bytes: Vec<&Vec<u8>> = log.chunks.iter().map(|(_, b)| b).collect();
        prop_assert_eq!(bytes, chunks.iter().collect::<Vec<_>>());
        prop_assert!(log.chunks.windows(2).all(|w| w[0].0 <= w[1].0), "times run backwards");
    }

    /// Cut anywhere, bytes changed anywhere: read back or refused, never a panic; a log
    /// read back holds no more chunk bytes than follow its header.
    #[test]
    fn damaged_logs_are_refused_or_read(
        chunks in chunks(),
        cut in any::<prop::sample::Index>(),
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..4),
        cut_it in any::<bool>(),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.log");
        write_log(&path, &[("protocol".into(), "flock".into())], &chunks);
        let mut bytes = std::fs::read(&path).unwrap();
        for (at, b) in &flips {
            let i = at.index(bytes.len());
            bytes[i] = *b;
        }
        if cut_it {
            bytes.truncate(cut.index(bytes.len() + 1));
        }
        std::fs::write(&path, &bytes).unwrap();
        match RawLog::read(&path) {
            Ok(log) => {
                let body: usize = log.chunks.iter().map(|(_, b)| 12 + b.len()).sum();
                prop_assert!(body <= bytes.len());
            }
            Err(e) => prop_assert!(e.to_string().starts_with(&path.display().to_string()), "{}", e),
        }
    }

    #[test]
    fn any_bytes_are_refused_or_read(bytes in prop::collection::vec(any::<u8>(), 0..400), header in any::<bool>()) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.log");
        let mut all = if header { b"# protocol: flock\n# data\n".to_vec() } else { Vec::new() };
        all.extend_from_slice(&bytes);
        std::fs::write(&path, &all).unwrap();
        if let Err(e) = RawLog::read(&path) {
            prop_assert!(e.to_string().starts_with(&path.display().to_string()), "{}", e);
        }
    }
}

/// A chunk that claims 4 GiB in a log of a few bytes is truncation, found without
/// reserving the 4 GiB first.
#[test]
fn a_huge_length_is_truncation() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.log");
    let mut all = b"# protocol: flock\n# data\n".to_vec();
    all.extend_from_slice(&7u64.to_le_bytes());
    all.extend_from_slice(&u32::MAX.to_le_bytes());
    all.extend_from_slice(b"abc");
    std::fs::write(&path, &all).unwrap();
    let e = RawLog::read(&path).unwrap_err();
    assert!(matches!(e, RawLogError::Truncated { chunk: 0, .. }), "{e}");
}

/// A header that is not text is refused with its line, not as an I/O failure.
#[test]
fn a_binary_header_names_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.log");
    std::fs::write(&path, b"# protocol: flock\n\xff\xfe\x00\n# data\n").unwrap();
    let e = RawLog::read(&path).unwrap_err();
    assert!(matches!(e, RawLogError::Header { line: 2, .. }), "{e}");
    assert!(e.to_string().contains("UTF-8"), "{e}");
}
