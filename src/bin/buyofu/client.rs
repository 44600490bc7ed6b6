//! The client of buyofud's sockets (docs/PROTOCOL.md): finding them, connecting, the
//! greeting, requests with an `id`, and the objects pushed before a reply.
//!
//! Every way of failing is a [`ClientError`] with an exit code of its own, so that scripts
//! can tell "no daemon" from "the daemon said no" (`buyofu --help` lists the codes).

use buyofu::daemon::config::{Config, CONTROL_SOCKET, QUERY_SOCKET};
use buyofu::escape::escaped;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Write};
use std::os::unix::fs::MetadataExt;
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The protocol major version this client speaks.
pub const PROTO_MAJOR: u64 = 1;

/// Exit codes (documented in `buyofu --help`).
pub mod exit {
    /// Any other failure (bad input, files).
    pub const FAILURE: u8 = 1;
    /// No daemon answers on the socket.
    pub const NO_DAEMON: u8 = 3;
    /// The socket exists but this user may not connect to it.
    pub const PERMISSION: u8 = 4;
    /// The daemon answered `ERROR`.
    pub const REFUSED: u8 = 5;
    /// The daemon spoke something this client does not understand.
    pub const PROTOCOL: u8 = 6;
    /// `--db` names a database a running buyofud holds.
    pub const DB_HELD: u8 = 7;
}

#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error("no buyofud at {path}: {source}; start it, or pass --socket-dir")]
    NoDaemon { path: PathBuf, source: std::io::Error },
    #[error(
        "permission denied on {path}: the socket belongs to group {group}; \
         join it (usermod -aG {group} $USER, then log in again) or run as a member"
    )]
    Permission { path: PathBuf, group: String },
    /// An `ERROR` reply: printed as `<code>: <message>`.
    #[error("{code}: {message}")]
    Refused { code: String, message: String },
    #[error("{path}: {msg}")]
    Protocol { path: PathBuf, msg: String },
}

impl ClientError {
    pub fn exit_code(&self) -> u8 {
        match self {
            ClientError::NoDaemon { .. } => exit::NO_DAEMON,
            ClientError::Permission { .. } => exit::PERMISSION,
            ClientError::Refused { .. } => exit::REFUSED,
            ClientError::Protocol { .. } => exit::PROTOCOL,
        }
    }
}

/// Which socket.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Socket {
    Control,
    Query,
}

/// Where the sockets are, from the command line, the environment or the configuration.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct SocketArgs {
    /// Directory of control.sock and query.sock (default: $BUYOFU_RUN_DIR, else the
    /// configuration's run_dir).
    #[arg(long, value_name = "DIR", global = true)]
    pub socket_dir: Option<PathBuf>,
    /// Configuration file whose run_dir holds the sockets (default: /etc/buyofu/buyofu.toml
    /// if it exists, else the built-in defaults).
    #[arg(long, value_name = "FILE", global = true)]
    pub config: Option<PathBuf>,
}

impl SocketArgs {
    /// The run directory of the sockets.
    pub fn dir(&self) -> anyhow::Result<PathBuf> {
        if let Some(d) = &self.socket_dir {
            return Ok(d.clone());
        }
        if self.config.is_none() {
            if let Some(d) = std::env::var_os("BUYOFU_RUN_DIR").filter(|d| !d.is_empty()) {
                return Ok(PathBuf::from(d));
            }
        }
        let (config, _) = Config::load_default(self.config.as_deref())?;
        Ok(config.daemon.run_dir)
    }

    pub fn path(&self, socket: Socket) -> anyhow::Result<PathBuf> {
        let name = match socket {
            Socket::Control => CONTROL_SOCKET,
            Socket::Query => QUERY_SOCKET,
        };
        Ok(self.dir()?.join(name))
    }

    pub fn connect(&self, socket: Socket) -> anyhow::Result<Client> {
        Ok(Client::connect(&self.path(socket)?)?)
    }
}

/// One connection to a socket of buyofud.
pub struct Client {
    path: PathBuf,
    reader: BufReader<UnixStream>,
    writer: UnixStream,
    next_id: u64,
    /// The `VERSION` greeting.
    pub version: Value,
}

/// The group name of a file (its gid when the name is unknown).
fn group_of(path: &Path) -> String {
    let gid = match std::fs::metadata(path) {
        Ok(m) => m.gid(),
        Err(_) => return "of the run directory (ls -ld it)".into(),
    };
    // SAFETY: getgrgid returns a pointer to static storage or null; read at once.
    unsafe {
        let g = libc::getgrgid(gid);
        if g.is_null() || (*g).gr_name.is_null() {
            return gid.to_string();
        }
        std::ffi::CStr::from_ptr((*g).gr_name).to_string_lossy().into_owned()
    }
}

impl Client {
    /// Connects, reads the greeting and checks the protocol's major version.
    pub fn connect(path: &Path) -> Result<Client, ClientError> {
        let stream = UnixStream::connect(path).map_err(|e| match e.kind() {
            std::io::ErrorKind::PermissionDenied => {
                // The socket itself, or the run directory that holds it, may be the one refused.
                let target = if std::fs::metadata(path).is_ok() { path } else { path.parent().unwrap_or(path) };
                ClientError::Permission { path: path.to_path_buf(), group: group_of(target) }
            }
            _ => ClientError::NoDaemon { path: path.to_path_buf(), source: e },
        })?;
        let proto = |msg: String| ClientError::Protocol { path: path.to_path_buf(), msg };
        let writer = stream.try_clone().map_err(|e| proto(format!("cloning the connection: {e}")))?;
        let mut c = Client {
            path: path.to_path_buf(),
            reader: BufReader::new(stream),
            writer,
            next_id: 0,
            version: Value::Null,
        };
        c.set_timeout(Some(Duration::from_secs(10)));
        let greeting = c.line()?.ok_or_else(|| proto("the daemon closed the connection before its greeting".into()))?;
        if greeting["class"] != "VERSION" {
            // A refusal (too many clients) comes instead of the greeting.
            if greeting["class"] == "ERROR" {
                return Err(refused(&greeting));
            }
            return Err(proto(format!("expected a VERSION greeting, got {greeting}")));
        }
        match greeting["proto_major"].as_u64() {
            Some(PROTO_MAJOR) => {}
            other => {
                return Err(proto(format!(
                    "the daemon speaks protocol {} but this buyofu speaks {PROTO_MAJOR}: use the buyofu of the same release ({})",
                    other.map_or("?".into(), |v| v.to_string()),
                    greeting["release"].as_str().unwrap_or("?")
                )))
            }
        }
        c.version = greeting;
        c.set_timeout(None);
        Ok(c)
    }

    /// How long a read may wait (`None`: for ever, as for `calibrate` or `watch`).
    pub fn set_timeout(&mut self, t: Option<Duration>) {
        let _ = self.reader.get_ref().set_read_timeout(t);
    }

    fn protocol(&self, msg: String) -> ClientError {
        ClientError::Protocol { path: self.path.clone(), msg }
    }

    /// The next object; `None` when the daemon closed the connection.
    pub fn line(&mut self) -> Result<Option<Value>, ClientError> {
        let mut s = String::new();
        match self.reader.read_line(&mut s) {
            Ok(0) => Ok(None),
            Ok(_) => serde_json::from_str(&s)
                .map(Some)
                .map_err(|e| self.protocol(format!("a line that is not JSON ({e}): {s:?}"))),
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => Ok(None),
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {
                Err(self.protocol("no answer from the daemon in time".into()))
            }
            Err(e) => Err(self.protocol(format!("reading: {e}"))),
        }
    }

    /// Sends `req` (an object with `cmd`) with a fresh `id`; objects that come before the
    /// reply (pushed ones, `PROGRESS`) go to `on_push`. An `ERROR` reply is an error.
    pub fn request_with(&mut self, mut req: Value, mut on_push: impl FnMut(&Value)) -> Result<Value, ClientError> {
        self.next_id += 1;
        let id = json!(self.next_id);
        req["id"] = id.clone();
        let mut line = req.to_string();
        line.push('\n');
        self.writer.write_all(line.as_bytes()).map_err(|e| self.protocol(format!("sending: {e}")))?;
        loop {
            let v =
                self.line()?.ok_or_else(|| self.protocol("the daemon closed the connection before replying".into()))?;
            let is_reply = v.get("id") == Some(&id) && v["class"] != "PROGRESS";
            if !is_reply {
                on_push(&v);
                continue;
            }
            if v["class"] == "ERROR" {
                return Err(refused(&v));
            }
            // The id is this client's own bookkeeping, not part of the answer.
            let mut v = v;
            if let Some(m) = v.as_object_mut() {
                m.shift_remove("id");
            }
            return Ok(v);
        }
    }

    /// A request whose pushed objects do not matter.
    pub fn request(&mut self, req: Value) -> Result<Value, ClientError> {
        self.request_with(req, |_| {})
    }
}

fn refused(v: &Value) -> ClientError {
    ClientError::Refused {
        code: escaped(v["code"].as_str().unwrap_or("error")).to_string(),
        // The message may quote a client's name: escaped for the terminal.
        message: v["message"].as_str().map_or_else(|| v.to_string(), |m| escaped(m).to_string()),
    }
}

/// A request object: `cmd` and the arguments that are given (`None`s are left out, so the
/// daemon's defaults apply).
pub fn req(cmd: &str, args: &[(&str, Option<Value>)]) -> Value {
    let mut m = serde_json::Map::new();
    m.insert("cmd".into(), json!(cmd));
    for (k, v) in args {
        if let Some(v) = v {
            m.insert((*k).into(), v.clone());
        }
    }
    Value::Object(m)
}
