//! The one error type of the recorded-file readers and the writer.
//!
//! Every malformed input names the file and the line where reading stopped, and says what
//! was expected there, so that an operator importing hundreds of clips can fix the one bad
//! file without a debugger. Readers never panic on input: every problem ends up here.

use std::fmt;
use std::path::PathBuf;

/// Why reading (or writing) a motion file failed.
#[derive(Debug, thiserror::Error)]
pub enum MocapError {
    /// The file could not be opened, read or written.
    /// (The I/O error is part of the message, not a `source`, so that a report that prints
    /// the chain does not print it twice.)
    #[error("{}: {error}", file.display())]
    Io { file: PathBuf, error: std::io::Error },
    /// The text is malformed at `line` (1-based; for a file that ends too early, the line
    /// after its last one; 0 for an unusable [`ReadOptions`](super::ReadOptions) value).
    #[error("{file}:{line}: {kind}")]
    Parse { file: String, line: usize, kind: ParseError },
}

impl MocapError {
    /// True when the only problem is a BVH `Frame Time` that gives no usable rate (0, negative,
    /// absurd or missing): the caller can read again with an explicit `fps`
    /// ([`crate::mocap::ReadOptions::with_fps`]), as the Shorin-ryu clips need (100 fps).
    pub fn is_frame_time_unusable(&self) -> bool {
        matches!(self, MocapError::Parse { kind: ParseError::FrameTimeUnusable { .. }, .. })
    }

    /// The line the error points at, if it is a parse error.
    pub fn line(&self) -> Option<usize> {
        match self {
            MocapError::Parse { line, .. } => Some(*line),
            MocapError::Io { .. } => None,
        }
    }

    /// What went wrong, without the file and line, if it is a parse error.
    pub fn kind(&self) -> Option<&ParseError> {
        match self {
            MocapError::Parse { kind, .. } => Some(kind),
            MocapError::Io { .. } => None,
        }
    }
}

/// What is wrong at a line of a motion file.
#[derive(Debug, Clone, PartialEq)]
pub enum ParseError {
    /// Something else than `expected` stood where `expected` belongs.
    Expected { expected: String, found: String },
    /// A token that should be a (finite) number.
    BadNumber { token: String },
    /// A BVH channel name outside Xposition … Zrotation.
    UnknownChannel { name: String },
    /// A required section or keyword never appears.
    MissingSection { section: String },
    /// A line has too few or too many values.
    ValueCount { what: String, expected: usize, found: usize },
    /// The file ends before all the frames it announces.
    Truncated { expected: usize, found: usize },
    /// An AMC line names a bone the ASF does not define.
    UnknownBone { name: String },
    /// `Frame Time` gives no usable rate and no fps override was given.
    FrameTimeUnusable { value: String },
    /// The content is well-formed text but describes something unusable (a cycle in the
    /// hierarchy, a duplicate bone, axes that are not perpendicular, …).
    Invalid { reason: String },
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParseError::Expected { expected, found } => {
                write!(f, "expected {expected}, found {found}")
            }
            ParseError::BadNumber { token } => write!(f, "expected a number, found '{token}'"),
            ParseError::UnknownChannel { name } => write!(
                f,
                "unknown channel '{name}' (expected Xposition, Yposition, Zposition, \
                 Xrotation, Yrotation or Zrotation)"
            ),
            ParseError::MissingSection { section } => write!(f, "missing {section}"),
            ParseError::ValueCount { what, expected, found } => {
                write!(f, "{what}: expected {expected} values, found {found}")
            }
            ParseError::Truncated { expected, found } => {
                write!(f, "file ends after {found} of the {expected} frames it announces (truncated?)")
            }
            ParseError::UnknownBone { name } => {
                write!(f, "bone '{name}' is not defined in the skeleton (ASF)")
            }
            ParseError::FrameTimeUnusable { value } => write!(
                f,
                "Frame Time '{value}' gives no usable frame rate; pass the rate explicitly \
                 (fps option)"
            ),
            ParseError::Invalid { reason } => f.write_str(reason),
        }
    }
}

/// Builds [`MocapError::Parse`] values for one file.
#[derive(Debug, Clone)]
pub(crate) struct Source {
    pub name: String,
}

impl Source {
    pub fn new(name: impl Into<String>) -> Source {
        Source { name: name.into() }
    }

    pub fn err(&self, line: usize, kind: ParseError) -> MocapError {
        MocapError::Parse { file: self.name.clone(), line, kind }
    }

    pub fn expected(&self, line: usize, expected: &str, found: &str) -> MocapError {
        self.err(line, ParseError::Expected { expected: expected.to_string(), found: found.to_string() })
    }

    pub fn invalid(&self, line: usize, reason: impl Into<String>) -> MocapError {
        self.err(line, ParseError::Invalid { reason: reason.into() })
    }

    /// A number token; NaN, infinities and values beyond `f32` are refused (they would
    /// poison FK silently).
    pub fn number(&self, line: usize, token: &str) -> Result<f64, MocapError> {
        match token.parse::<f64>() {
            Ok(v) if v.abs() <= f32::MAX as f64 => Ok(v),
            _ => Err(self.err(line, ParseError::BadNumber { token: token.to_string() })),
        }
    }
}

/// Reads a whole file as text ([`decode_text`]), mapping failures to [`MocapError::Io`].
pub(crate) fn read_text(path: &std::path::Path) -> Result<String, MocapError> {
    std::fs::read(path).map(decode_text).map_err(|error| MocapError::Io { file: path.to_path_buf(), error })
}

/// Motion files from other tools as the parsers want them: UTF-8 when the bytes are valid
/// UTF-8 (a byte order mark dropped), else Windows-1252 (Latin-1 with the 0x80–0x9F
/// printable extras), the encoding of old exporters' comments and names; CRLF and lone CR
/// line ends become LF, so that every reader counts lines the same way.
pub fn decode_text(bytes: Vec<u8>) -> String {
    let text = match String::from_utf8(bytes) {
        Ok(s) => s,
        Err(e) => e.into_bytes().iter().map(|&b| cp1252(b)).collect(),
    };
    let text = text.strip_prefix('\u{feff}').map(str::to_string).unwrap_or(text);
    if text.contains('\r') {
        text.replace("\r\n", "\n").replace('\r', "\n")
    } else {
        text
    }
}

/// One Windows-1252 byte as a character (undefined bytes as their Latin-1 code point).
fn cp1252(b: u8) -> char {
    const HIGH: [char; 32] = [
        '€', '\u{81}', '‚', 'ƒ', '„', '…', '†', '‡', 'ˆ', '‰', 'Š', '‹', 'Œ', '\u{8d}', 'Ž', '\u{8f}', '\u{90}', '‘',
        '’', '“', '”', '•', '–', '—', '˜', '™', 'š', '›', 'œ', '\u{9d}', 'ž', 'Ÿ',
    ];
    match b {
        0x80..=0x9f => HIGH[(b - 0x80) as usize],
        _ => b as char,
    }
}

/// A found-token description for messages: the token quoted, or "end of file".
pub(crate) fn found(token: Option<&str>) -> String {
    match token {
        Some(t) => format!("'{t}'"),
        None => "end of file".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::decode_text;

    #[test]
    fn bytes_decode_as_utf8_else_windows_1252_with_lf_line_ends() {
        assert_eq!(decode_text(b"\xef\xbb\xbfROOT f\xc3\xbcr\r\nJOINT".to_vec()), "ROOT für\nJOINT");
        assert_eq!(decode_text(b"# f\xfcr \x80\rA\r\nB\nC\r".to_vec()), "# für €\nA\nB\nC\n");
        assert_eq!(decode_text(b"plain\n".to_vec()), "plain\n");
    }
}
