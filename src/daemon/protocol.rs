//! The wire protocol of both sockets (docs/PROTOCOL.md): JSON objects, one per line.
//!
//! A request names its command in `"cmd"` and may carry an `"id"`, echoed in its reply;
//! every reply and pushed object carries `"class"`. On connect the server sends `VERSION`.
//! A line longer than [`MAX_LINE`] bytes is answered `ERROR` (`line_too_long`) and the
//! connection is closed; every other bad request gets an `ERROR` saying what was wrong and
//! the connection stays usable.

use super::catalog::CatalogError;
use crate::dictionary::DictionaryError;
use crate::export::ExportError;
use crate::ingest::IngestError;
use crate::range::RangeError;
use crate::store::StoreError;
use serde_json::{Map, Value};
use std::fmt;
use tokio::io::{AsyncBufRead, AsyncBufReadExt};

/// The most items (motions, search hits) one reply lists, and how many when a request
/// gives no `"limit"`.
pub const MAX_LIMIT: u64 = 1000;
pub const DEFAULT_LIMIT: u64 = 100;

/// The longest request line, newline excluded.
pub const MAX_LINE: usize = 64 * 1024;

/// Protocol version: the major changes when a client written for an earlier one could
/// misread a reply, the minor when something is added.
pub const PROTO_MAJOR: u32 = 1;
pub const PROTO_MINOR: u32 = 0;

/// The `"code"` of an `ERROR`: one word a program can act on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Code {
    /// The request line is longer than [`MAX_LINE`]; the connection is closed.
    LineTooLong,
    /// Not JSON (or not UTF-8).
    BadJson,
    /// JSON, but not an object.
    NotObject,
    /// An object without a string `"cmd"`.
    MissingCmd,
    /// No such command on this socket.
    UnknownCommand,
    /// An argument missing, of the wrong type, out of range, or not known to the command.
    BadArgument,
    NoSuchTake,
    NoSuchMotion,
    /// The command needs an open take and there is none.
    NoOpenTake,
    /// A take is open and the command needs none (`take.start`, `rekey`).
    TakeOpen,
    /// The take's state does not allow this (`take.purge` of a take not discarded, naming
    /// frames of a discarded take, …).
    BadState,
    /// The actor (or take) has no calibration: no basic motions can be cut.
    NotCalibrated,
    /// The request ran out of time (`calibrate` found no still stretch).
    Timeout,
    /// Too many clients, or another long operation is running.
    Busy,
    /// The daemon is stopping.
    ShuttingDown,
    /// A search name has words no teacher motion has (the message lists them with the
    /// closest known words).
    UnknownWord,
    /// The key generated from a search name (or given) is all `-`: it says nothing to compare.
    BlankKey,
    /// A body search on a database without time ranges shared by all five parts.
    NoSharedRanges,
    /// A `knn` search for a name no teacher motion (of that part, or range) carries.
    NotTaught,
    /// The reply would be over a bound (an export of too many frames, or a list of files
    /// past one reply's size): the message says the bound and how to ask in parts.
    TooLarge,
    /// A fault of the daemon or its database (the message says which).
    Internal,
    /// The peer's credentials are not those the socket is for (its group, the daemon's
    /// user or root); the connection is closed.
    NotPermitted,
    /// The open take has `capture.max_pending_names` named ranges waiting for their frames.
    TooManyPending,
    /// A named range reaching frames still to come is longer than the live history
    /// (`pipeline.history_s`): name it once its last frame has come (it is then cut from
    /// the stored frames).
    BeyondHistory,
    /// No request came for `daemon.idle_ms`; the connection is closed.
    Idle,
    /// A control command on the web console's WebSocket without the daemon's web token.
    Unauthorized,
}

impl Code {
    pub fn as_str(self) -> &'static str {
        match self {
            Code::LineTooLong => "line_too_long",
            Code::BadJson => "bad_json",
            Code::NotObject => "not_object",
            Code::MissingCmd => "missing_cmd",
            Code::UnknownCommand => "unknown_command",
            Code::BadArgument => "bad_argument",
            Code::NoSuchTake => "no_such_take",
            Code::NoSuchMotion => "no_such_motion",
            Code::NoOpenTake => "no_open_take",
            Code::TakeOpen => "take_open",
            Code::BadState => "bad_state",
            Code::NotCalibrated => "not_calibrated",
            Code::Timeout => "timeout",
            Code::Busy => "busy",
            Code::ShuttingDown => "shutting_down",
            Code::UnknownWord => "unknown_word",
            Code::BlankKey => "blank_key",
            Code::NotTaught => "not_taught",
            Code::NoSharedRanges => "no_shared_ranges",
            Code::TooLarge => "too_large",
            Code::Internal => "internal",
            Code::NotPermitted => "not_permitted",
            Code::TooManyPending => "too_many_pending",
            Code::BeyondHistory => "beyond_history",
            Code::Idle => "idle",
            Code::Unauthorized => "unauthorized",
        }
    }

    /// Every code (for the documentation test).
    pub const ALL: [Code; 26] = [
        Code::LineTooLong,
        Code::BadJson,
        Code::NotObject,
        Code::MissingCmd,
        Code::UnknownCommand,
        Code::BadArgument,
        Code::NoSuchTake,
        Code::NoSuchMotion,
        Code::NoOpenTake,
        Code::TakeOpen,
        Code::BadState,
        Code::NotCalibrated,
        Code::Timeout,
        Code::Busy,
        Code::ShuttingDown,
        Code::UnknownWord,
        Code::BlankKey,
        Code::NoSharedRanges,
        Code::NotTaught,
        Code::TooLarge,
        Code::Internal,
        Code::NotPermitted,
        Code::TooManyPending,
        Code::BeyondHistory,
        Code::Idle,
        Code::Unauthorized,
    ];
}

impl fmt::Display for Code {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// An error reply.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ProtoError {
    pub code: Code,
    pub message: String,
}

impl ProtoError {
    pub fn new(code: Code, message: impl Into<String>) -> ProtoError {
        ProtoError { code, message: message.into() }
    }

    pub fn bad_argument(message: impl Into<String>) -> ProtoError {
        ProtoError::new(Code::BadArgument, message)
    }

    pub fn internal(message: impl fmt::Display) -> ProtoError {
        ProtoError::new(Code::Internal, message.to_string())
    }
}

impl fmt::Display for ProtoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.code, self.message)
    }
}

impl std::error::Error for ProtoError {}

// How the library's errors reach a client: one place, beside the error type.

impl From<StoreError> for ProtoError {
    fn from(e: StoreError) -> ProtoError {
        match e {
            StoreError::NoTake(id) => ProtoError::new(Code::NoSuchTake, format!("no take {id}")),
            StoreError::NoMotion(id) => ProtoError::new(Code::NoSuchMotion, format!("no basic motion {id}")),
            e @ (StoreError::NotDiscarded { .. } | StoreError::TakeNotOpen { .. } | StoreError::TakeDiscarded(_)) => {
                ProtoError::new(Code::BadState, e.to_string())
            }
            e @ StoreError::BadMotion { .. } => ProtoError::bad_argument(e.to_string()),
            e => ProtoError::internal(format!("database: {e}")),
        }
    }
}

impl From<DictionaryError> for ProtoError {
    fn from(e: DictionaryError) -> ProtoError {
        match e {
            DictionaryError::Store(e) => e.into(),
            e @ DictionaryError::Name { .. } => ProtoError::bad_argument(format!("name: {e}")),
            e => ProtoError::internal(format!("motion-word dictionary: {e}")),
        }
    }
}

impl From<CatalogError> for ProtoError {
    fn from(e: CatalogError) -> ProtoError {
        match e {
            CatalogError::Dictionary(e) => e.into(),
            CatalogError::Index(e) => ProtoError::internal(e),
            CatalogError::Range(e) => e.into(),
        }
    }
}

/// Any failure of the take's engine is the daemon's (the store under it): internal.
impl From<IngestError> for ProtoError {
    fn from(e: IngestError) -> ProtoError {
        ProtoError::internal(format!("database: {e}"))
    }
}

/// Reading a stored range: a missing frame is the client's range, a missing calibration
/// the take's state, the store's failure the daemon's.
impl From<RangeError> for ProtoError {
    fn from(e: RangeError) -> ProtoError {
        match e {
            RangeError::Store(e) => ProtoError::internal(format!("database: {e}")),
            e @ RangeError::NotCalibrated { .. } => ProtoError::new(Code::NotCalibrated, e.to_string()),
            e @ (RangeError::Hole { .. } | RangeError::Beyond { .. }) => ProtoError::bad_argument(e.to_string()),
        }
    }
}

/// Exporting: the ids and the range are the client's, a take that cannot give the 15
/// sites (or has none of one in the range) the take's state, the store the daemon's.
impl From<ExportError> for ProtoError {
    fn from(e: ExportError) -> ProtoError {
        match e {
            ExportError::Store(e) => e.into(),
            ExportError::NoTake(id) => ProtoError::new(Code::NoSuchTake, format!("no take {id}")),
            ExportError::NoMotion(id) => ProtoError::new(Code::NoSuchMotion, format!("no basic motion {id}")),
            e @ ExportError::NotCalibrated(_) => ProtoError::new(Code::NotCalibrated, e.to_string()),
            e @ (ExportError::Beyond { .. }
            | ExportError::Empty { .. }
            | ExportError::Gap { .. }
            | ExportError::UnknownFormat(_)
            | ExportError::UnknownFrame(_)
            | ExportError::BadOffset { .. }) => ProtoError::bad_argument(e.to_string()),
            e @ (ExportError::NoSample { .. } | ExportError::MissingSite { .. }) => {
                ProtoError::new(Code::BadState, e.to_string())
            }
            e @ ExportError::Io { .. } => ProtoError::internal(e),
        }
    }
}

/// A reply: its class and its other fields (in order).
#[derive(Clone, Debug, PartialEq)]
pub struct Reply {
    pub class: &'static str,
    pub fields: Map<String, Value>,
}

impl Reply {
    pub fn new(class: &'static str, fields: Map<String, Value>) -> Reply {
        Reply { class, fields }
    }

    /// `{"class":"ACK","cmd":CMD, …fields}`.
    pub fn ack(cmd: &str, fields: Map<String, Value>) -> Reply {
        let mut f = Map::with_capacity(fields.len() + 1);
        f.insert("cmd".into(), Value::String(cmd.into()));
        f.extend(fields);
        Reply { class: "ACK", fields: f }
    }
}

/// What a handler returns.
pub type CmdResult = Result<Reply, ProtoError>;

/// Builds a JSON object from `key => value` pairs, in order.
#[macro_export]
macro_rules! fields {
    ($($k:expr => $v:expr),* $(,)?) => {{
        #[allow(unused_mut)]
        let mut m = serde_json::Map::new();
        $( m.insert(String::from($k), serde_json::json!($v)); )*
        m
    }};
}

/// One line of output: `{"class":…,"id":…(if any),…}` and a newline.
pub fn line(class: &str, id: Option<&Value>, fields: &Map<String, Value>) -> String {
    let mut m = Map::with_capacity(fields.len() + 2);
    m.insert("class".into(), Value::String(class.into()));
    if let Some(id) = id {
        m.insert("id".into(), id.clone());
    }
    for (k, v) in fields {
        if k != "class" && k != "id" {
            m.insert(k.clone(), v.clone());
        }
    }
    let mut s = Value::Object(m).to_string();
    s.push('\n');
    s
}

/// An `ERROR` line.
pub fn error_line(id: Option<&Value>, e: &ProtoError) -> String {
    line("ERROR", id, &crate::fields! { "code" => e.code.as_str(), "message" => e.message })
}

/// The greeting sent on connect.
pub fn version_line(socket: &str) -> String {
    line(
        "VERSION",
        None,
        &crate::fields! {
            "release" => env!("CARGO_PKG_VERSION"),
            "proto_major" => PROTO_MAJOR,
            "proto_minor" => PROTO_MINOR,
            "socket" => socket,
        },
    )
}

/// A parsed request.
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    pub cmd: String,
    pub id: Option<Value>,
    /// Every member but `cmd` and `id`.
    pub args: Map<String, Value>,
}

/// A request that could not be parsed: the error, and the id if one could be read.
#[derive(Clone, Debug, PartialEq)]
pub struct BadRequest {
    pub id: Option<Value>,
    pub error: ProtoError,
}

fn kind(v: &Value) -> String {
    let mut shown = v.to_string();
    if shown.len() > 40 {
        let mut cut = 37;
        while !shown.is_char_boundary(cut) {
            cut -= 1;
        }
        shown.truncate(cut);
        shown.push_str("...");
    }
    let what = match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    };
    format!("{shown} ({what})")
}

impl Request {
    /// Parses one line (without its newline).
    pub fn parse(bytes: &[u8]) -> Result<Request, BadRequest> {
        let bad = |id, code, message: String| BadRequest { id, error: ProtoError::new(code, message) };
        let text = std::str::from_utf8(bytes)
            .map_err(|e| bad(None, Code::BadJson, format!("the request is not UTF-8 text: {e}")))?;
        let v: Value = serde_json::from_str(text).map_err(|e| {
            bad(
                None,
                Code::BadJson,
                format!("malformed JSON: {e} (one JSON object per line, e.g. {{\"cmd\":\"status\"}})"),
            )
        })?;
        let Value::Object(mut obj) = v else {
            return Err(bad(
                None,
                Code::NotObject,
                format!("a request is a JSON object with \"cmd\", not {}", kind(&v)),
            ));
        };
        let id = obj.remove("id");
        let cmd = match obj.remove("cmd") {
            Some(Value::String(s)) => s,
            Some(other) => {
                return Err(bad(
                    id,
                    Code::MissingCmd,
                    format!("\"cmd\" must be a string naming a command, not {}", kind(&other)),
                ))
            }
            None => {
                return Err(bad(id, Code::MissingCmd, "the request has no \"cmd\" (e.g. {\"cmd\":\"status\"})".into()))
            }
        };
        Ok(Request { cmd, id, args: obj })
    }

    fn err(&self, msg: impl fmt::Display) -> ProtoError {
        ProtoError::bad_argument(format!("{}: {msg}", self.cmd))
    }

    /// Refuses arguments the command does not take.
    pub fn allow(&self, known: &[&str]) -> Result<(), ProtoError> {
        for k in self.args.keys() {
            if !known.contains(&k.as_str()) {
                let takes =
                    if known.is_empty() { "no arguments".to_string() } else { format!("only {}", known.join(", ")) };
                return Err(self.err(format_args!("unknown argument \"{k}\" (it takes {takes})")));
            }
        }
        Ok(())
    }

    pub fn has(&self, k: &str) -> bool {
        self.args.get(k).is_some_and(|v| !v.is_null())
    }

    fn get(&self, k: &str) -> Option<&Value> {
        self.args.get(k).filter(|v| !v.is_null())
    }

    /// A required non-empty string.
    pub fn str(&self, k: &str) -> Result<&str, ProtoError> {
        match self.get(k) {
            None => Err(self.err(format_args!("\"{k}\" is required (a string)"))),
            Some(v) => self.opt_str(k).and_then(|s| s.ok_or_else(|| self.err(format_args!("\"{k}\": {}", kind(v))))),
        }
    }

    /// An optional string; present, it must be a non-empty string of at most 256 bytes.
    pub fn opt_str(&self, k: &str) -> Result<Option<&str>, ProtoError> {
        match self.get(k) {
            None => Ok(None),
            Some(Value::String(s)) if s.trim().is_empty() => Err(self.err(format_args!("\"{k}\" must not be empty"))),
            Some(Value::String(s)) if s.len() > 256 => {
                Err(self.err(format_args!("\"{k}\" is {} bytes long; at most 256", s.len())))
            }
            Some(Value::String(s)) => Ok(Some(s)),
            Some(v) => Err(self.err(format_args!("\"{k}\" must be a string, not {}", kind(v)))),
        }
    }

    /// A required non-negative integer.
    pub fn u64(&self, k: &str) -> Result<u64, ProtoError> {
        self.opt_u64(k)?.ok_or_else(|| self.err(format_args!("\"{k}\" is required (a non-negative integer)")))
    }

    pub fn opt_u64(&self, k: &str) -> Result<Option<u64>, ProtoError> {
        match self.get(k) {
            None => Ok(None),
            Some(v) => v
                .as_u64()
                .map(Some)
                .ok_or_else(|| self.err(format_args!("\"{k}\" must be a non-negative integer, not {}", kind(v)))),
        }
    }

    pub fn opt_bool(&self, k: &str) -> Result<Option<bool>, ProtoError> {
        match self.get(k) {
            None => Ok(None),
            Some(Value::Bool(b)) => Ok(Some(*b)),
            Some(v) => Err(self.err(format_args!("\"{k}\" must be true or false, not {}", kind(v)))),
        }
    }

    /// An optional body part name.
    pub fn opt_part(&self, k: &str) -> Result<Option<crate::part::Part>, ProtoError> {
        match self.opt_str(k)? {
            None => Ok(None),
            Some(s) => s.parse().map(Some).map_err(|e| self.err(format_args!("\"{k}\": {e}"))),
        }
    }

    /// An optional string that must be one of `choices`.
    pub fn opt_choice(&self, k: &str, choices: &[&'static str]) -> Result<Option<&'static str>, ProtoError> {
        match self.opt_str(k)? {
            None => Ok(None),
            Some(s) => {
                choices.iter().copied().find(|c| *c == s).map(Some).ok_or_else(|| {
                    self.err(format_args!("\"{k}\" is \"{s}\"; it must be one of {}", choices.join(", ")))
                })
            }
        }
    }
}

/// The outcome of reading one request line.
#[derive(Debug, PartialEq, Eq)]
pub enum ReadLine {
    /// `buf` holds one line without its newline (and without a trailing `\r`).
    Line,
    /// The line grew past [`MAX_LINE`].
    TooLong,
    /// The peer closed the connection (a last line without newline is returned first).
    Eof,
}

/// Reads one line into `buf`, which must be empty on the first call for each line. Cancel
/// safe: whatever was read stays in `buf`, so a cancelled call is simply called again.
pub async fn read_line<R: AsyncBufRead + Unpin>(r: &mut R, buf: &mut Vec<u8>) -> std::io::Result<ReadLine> {
    loop {
        let avail = r.fill_buf().await?;
        if avail.is_empty() {
            return Ok(if buf.is_empty() { ReadLine::Eof } else { ReadLine::Line });
        }
        match avail.iter().position(|&b| b == b'\n') {
            Some(i) => {
                if buf.len() + i > MAX_LINE {
                    return Ok(ReadLine::TooLong);
                }
                buf.extend_from_slice(&avail[..i]);
                r.consume(i + 1);
                if buf.last() == Some(&b'\r') {
                    buf.pop();
                }
                return Ok(ReadLine::Line);
            }
            None => {
                let n = avail.len();
                if buf.len() + n > MAX_LINE {
                    return Ok(ReadLine::TooLong);
                }
                buf.extend_from_slice(avail);
                r.consume(n);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_parse_and_bad_ones_say_why() {
        let r = Request::parse(br#"{"cmd":"take.start","actor":"A1","id":7}"#).unwrap();
        assert_eq!((r.cmd.as_str(), r.id.clone()), ("take.start", Some(Value::from(7))));
        assert_eq!(r.str("actor").unwrap(), "A1");
        assert!(r.allow(&["actor"]).is_ok());
        let e = r.allow(&[]).unwrap_err();
        assert!(e.message.contains("\"actor\""), "{e}");
        let e = Request::parse(b"{nope").unwrap_err();
        assert_eq!(e.error.code, Code::BadJson);
        let e = Request::parse(b"[1,2]").unwrap_err();
        assert_eq!(e.error.code, Code::NotObject);
        assert!(e.error.message.contains("an array"), "{}", e.error);
        let e = Request::parse(br#"{"cmd":5,"id":"x"}"#).unwrap_err();
        assert_eq!((e.error.code, e.id), (Code::MissingCmd, Some(Value::from("x"))));
        let r = Request::parse(br#"{"cmd":"mark","part":3,"take":-1}"#).unwrap();
        assert!(r.opt_part("part").unwrap_err().message.contains("must be a string"));
        assert!(r.u64("take").unwrap_err().message.contains("non-negative integer"));
        let r = Request::parse(br#"{"cmd":"mark","part":"tail"}"#).unwrap();
        assert!(r.opt_part("part").unwrap_err().message.contains("unknown part"));
        assert!(Request::parse(&[0xff, 0xfe]).unwrap_err().error.message.contains("UTF-8"));
    }

    #[test]
    fn lines_are_limited() {
        let rt = tokio::runtime::Builder::new_current_thread().build().unwrap();
        rt.block_on(async {
            let mut data = b"{\"cmd\":\"a\"}\r\n".to_vec();
            data.extend(std::iter::repeat_n(b'x', MAX_LINE + 10));
            data.push(b'\n');
            let mut r = tokio::io::BufReader::with_capacity(100, &data[..]);
            let mut buf = Vec::new();
            assert_eq!(read_line(&mut r, &mut buf).await.unwrap(), ReadLine::Line);
            assert_eq!(buf, b"{\"cmd\":\"a\"}");
            buf.clear();
            assert_eq!(read_line(&mut r, &mut buf).await.unwrap(), ReadLine::TooLong);
            let exact = vec![b'y'; MAX_LINE];
            let mut r = tokio::io::BufReader::with_capacity(64, &exact[..]);
            let mut buf = Vec::new();
            assert_eq!(read_line(&mut r, &mut buf).await.unwrap(), ReadLine::Line);
            assert_eq!(buf.len(), MAX_LINE);
            buf.clear();
            assert_eq!(read_line(&mut r, &mut buf).await.unwrap(), ReadLine::Eof);
        });
    }

    #[test]
    fn replies_put_class_and_id_first() {
        let l = line("ACK", Some(&Value::from("q1")), &crate::fields! {"cmd" => "flush", "class" => "x"});
        assert_eq!(l, "{\"class\":\"ACK\",\"id\":\"q1\",\"cmd\":\"flush\"}\n");
        assert!(version_line("control").contains("\"proto_major\":1"));
    }
}
