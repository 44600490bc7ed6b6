//! Raw byte logs: everything received from a device, with its timing, for replay.
//!
//! Format (DESIGN.md): text header lines `# key: value` (protocol, sensors, baud, rate,
//! started) ended by the line `# data`; then chunks of `u64 LE microseconds since start`,
//! `u32 LE length`, and that many bytes as received.
//!
//! A chunk of length zero is a *mark*: the link writes one when the device's start-up
//! dialogue is over and frames begin, so that a replay can answer the dialogue live and
//! then play back only what followed (gpsd's regression logs work the same way).

use std::fs::File;
use std::io::{self, BufRead, BufReader, BufWriter, Read, Write};
use std::path::Path;
use std::time::Instant;

/// Writes a raw byte log.
pub struct RawLogWriter {
    out: BufWriter<File>,
    start: Instant,
    error: Option<io::Error>,
}

impl RawLogWriter {
    /// Creates `path` and writes the header (`headers` as key/value pairs).
    pub fn create(path: &Path, headers: &[(&str, String)]) -> io::Result<RawLogWriter> {
        let mut out = BufWriter::new(File::create(path)?);
        for (k, v) in headers {
            writeln!(out, "# {k}: {v}")?;
        }
        writeln!(out, "# data")?;
        out.flush()?;
        Ok(RawLogWriter { out, start: Instant::now(), error: None })
    }

    /// Appends one chunk received now. An I/O error is kept and reported by [`finish`];
    /// the capture itself never stops for the log.
    pub fn record(&mut self, bytes: &[u8]) {
        if self.error.is_some() || bytes.is_empty() {
            return;
        }
        let us = self.start.elapsed().as_micros() as u64;
        let r = self
            .out
            .write_all(&us.to_le_bytes())
            .and_then(|_| self.out.write_all(&(bytes.len() as u32).to_le_bytes()))
            .and_then(|_| self.out.write_all(bytes));
        if let Err(e) = r {
            self.error = Some(e);
        }
    }

    /// Writes a zero-length chunk: the start-up dialogue ended here.
    pub fn mark(&mut self) {
        if self.error.is_some() {
            return;
        }
        let us = self.start.elapsed().as_micros() as u64;
        let r = self.out.write_all(&us.to_le_bytes()).and_then(|_| self.out.write_all(&0u32.to_le_bytes()));
        if let Err(e) = r {
            self.error = Some(e);
        }
    }

    /// Flushes the log; returns the first error met while writing, if any.
    pub fn finish(mut self) -> io::Result<()> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.out.flush()
    }
}

/// A raw byte log read back.
#[derive(Debug, Clone, PartialEq)]
pub struct RawLog {
    pub headers: Vec<(String, String)>,
    /// (microseconds since start, bytes)
    pub chunks: Vec<(u64, Vec<u8>)>,
}

#[derive(Debug, thiserror::Error)]
pub enum RawLogError {
    #[error("{path}: {source}")]
    Io { path: String, source: io::Error },
    #[error("{path}: line {line}: {msg}")]
    Header { path: String, line: usize, msg: String },
    #[error("{path}: chunk {chunk} at byte {offset} is truncated")]
    Truncated { path: String, chunk: usize, offset: u64 },
}

impl RawLog {
    pub fn header(&self, key: &str) -> Option<&str> {
        self.headers.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    /// The chunks after the last mark (all of them when there is none): the frames part
    /// of the capture.
    pub fn data_chunks(&self) -> &[(u64, Vec<u8>)] {
        match self.chunks.iter().rposition(|(_, b)| b.is_empty()) {
            Some(i) => &self.chunks[i + 1..],
            None => &self.chunks,
        }
    }

    /// Reads a whole log, checking it.
    pub fn read(path: &Path) -> Result<RawLog, RawLogError> {
        let p = path.display().to_string();
        let ioe = |source| RawLogError::Io { path: p.clone(), source };
        let mut r = BufReader::new(File::open(path).map_err(ioe)?);
        let mut headers = Vec::new();
        let mut offset = 0u64;
        let mut line_no = 0;
        loop {
            let mut line = Vec::new();
            let n = r.read_until(b'\n', &mut line).map_err(ioe)?;
            line_no += 1;
            offset += n as u64;
            if n == 0 {
                return Err(RawLogError::Header { path: p, line: line_no, msg: "no '# data' line".into() });
            }
            let Ok(l) = std::str::from_utf8(&line) else {
                let msg = "not UTF-8 text (header lines are '# key: value', ended by '# data')".into();
                return Err(RawLogError::Header { path: p, line: line_no, msg });
            };
            let l = l.trim_end_matches(['\r', '\n']);
            if l == "# data" {
                break;
            }
            let Some(kv) = l.strip_prefix("# ") else {
                return Err(RawLogError::Header {
                    path: p,
                    line: line_no,
                    msg: format!("expected '# key: value', got {l:?}"),
                });
            };
            let (k, v) = kv.split_once(": ").unwrap_or((kv, ""));
            headers.push((k.to_string(), v.to_string()));
        }
        let mut chunks = Vec::new();
        loop {
            let mut head = [0u8; 12];
            match read_full(&mut r, &mut head).map_err(ioe)? {
                0 => break,
                12 => {}
                _ => return Err(RawLogError::Truncated { path: p, chunk: chunks.len(), offset }),
            }
            let us = u64::from_le_bytes(head[..8].try_into().expect("8 bytes"));
            let len = u32::from_le_bytes(head[8..].try_into().expect("4 bytes")) as usize;
            // Read as the bytes come: a corrupt length must not allocate gigabytes first.
            let mut data = Vec::new();
            (&mut r).take(len as u64).read_to_end(&mut data).map_err(ioe)?;
            if data.len() != len {
                return Err(RawLogError::Truncated { path: p, chunk: chunks.len(), offset });
            }
            offset += 12 + len as u64;
            chunks.push((us, data));
        }
        Ok(RawLog { headers, chunks })
    }
}

fn read_full(r: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..])? {
            0 => break,
            n => got += n,
        }
    }
    Ok(got)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_truncation() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.log");
        let mut w = RawLogWriter::create(&path, &[("protocol", "flock".into()), ("sensors", "15".into())]).unwrap();
        w.record(&[1, 2, 3]);
        w.mark();
        w.record(&[0x80; 20]);
        w.finish().unwrap();
        let log = RawLog::read(&path).unwrap();
        assert_eq!(log.header("protocol"), Some("flock"));
        assert_eq!(log.chunks.len(), 3);
        assert_eq!(log.chunks[0].1, vec![1, 2, 3]);
        assert!(log.chunks[0].0 <= log.chunks[2].0);
        assert_eq!(log.data_chunks().len(), 1);
        assert_eq!(log.data_chunks()[0].1, vec![0x80; 20]);

        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 5]).unwrap();
        let e = RawLog::read(&path).unwrap_err().to_string();
        assert!(e.contains("chunk 2") && e.contains("truncated"), "{e}");
    }
}
