//! Shared helpers of the daemon tests: a rig of an in-process simulator on a real pty and
//! a `buyofud` process on it, in a temporary directory; a blocking JSON-lines client; the
//! examples of docs/PROTOCOL.md and a shape check for replies.
#![allow(dead_code)]

use buyofu::frame::Pose;
use buyofu_sim::flock::{FlockDevice, FlockDeviceConfig};
use buyofu_sim::sim::{self, Feed, Pace, SimConfig, SimHandle};
use buyofu_sim::source::{Source, Synthetic};
use serde_json::{json, Value};
use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The synthetic performer, standing still (at attention) for `still` seconds first: the
/// stretch that `calibrate` takes as the reference pose.
pub struct StillThenKata {
    inner: Synthetic,
    still: f64,
}

impl StillThenKata {
    pub fn new(still: f64) -> StillThenKata {
        StillThenKata { inner: Synthetic::new(1, 3, 2.0).expect("synthetic performer"), still }
    }
}

impl Source for StillThenKata {
    fn sensors(&self) -> usize {
        15
    }

    fn duration(&self) -> f64 {
        self.still + self.inner.duration()
    }

    fn sample(&mut self, t: f64, out: &mut [Pose]) {
        self.inner.sample((t - self.still).max(0.0), out)
    }
}

/// How a rig is set up.
pub struct RigOptions {
    /// Seconds the performer stands still at the start of each pass.
    pub still_s: f64,
    /// More configuration text, appended (sections of its own).
    pub extra: String,
    /// `[pipeline] boundaries`.
    pub boundaries: &'static str,
    /// Simulator pacing: `Pace::Max` is lock step, one measurement per poll.
    pub pace: Pace,
    /// `[daemon] socket_group`.
    pub group: &'static str,
    /// `[daemon] control_group`.
    pub control_group: &'static str,
    /// More settings, each `(section, "key = value")`, put into the sections the rig writes
    /// (`daemon`, `tracker`, `capture`, `pipeline`).
    pub settings: &'static [(&'static str, &'static str)],
}

impl Default for RigOptions {
    fn default() -> Self {
        RigOptions {
            still_s: 4.0,
            extra: String::new(),
            boundaries: "supplied",
            pace: Pace::Max,
            group: "",
            control_group: "",
            settings: &[],
        }
    }
}

pub struct Rig {
    pub dir: tempfile::TempDir,
    pub sim: Option<SimHandle>,
    pub daemon: Option<Child>,
    pub config: PathBuf,
    pub run_dir: PathBuf,
    pub db: PathBuf,
    pub tty: PathBuf,
    pub log: PathBuf,
    starts: usize,
}

pub fn daemon_bin() -> &'static str {
    env!("CARGO_BIN_EXE_buyofud")
}

/// Starts a simulator on a pty at `tty`.
pub fn start_sim(tty: &Path, still_s: f64, pace: Pace) -> SimHandle {
    let cfg = SimConfig { rate_hz: 30.0, pace, seed: 5, link: Some(tty.into()), ..SimConfig::default() };
    let dev = Box::new(FlockDevice::new(FlockDeviceConfig { sensors: 15, erc: Some(1), rate_hz: 30.0 }));
    sim::spawn(cfg, dev, Feed::Motion(Box::new(StillThenKata::new(still_s)))).expect("simulator starts")
}

impl Rig {
    /// A simulator and a daemon on it, ready (the device connected).
    pub fn start(opts: RigOptions) -> Rig {
        let mut rig = Rig::prepare(&opts);
        rig.sim = Some(start_sim(&rig.tty, opts.still_s, opts.pace));
        rig.start_daemon();
        rig.wait_connected(Duration::from_secs(15));
        rig
    }

    /// The directory and the configuration, nothing started.
    pub fn prepare(opts: &RigOptions) -> Rig {
        let dir = tempfile::tempdir().expect("tempdir");
        let run_dir = dir.path().join("run");
        let db = dir.path().join("db");
        let tty = dir.path().join("tty");
        let config = dir.path().join("buyofu.toml");
        let text = format!(
            "[daemon]\nrun_dir = {run:?}\ndb = {db:?}\nsocket_group = {group:?}\ncontrol_group = {control:?}\n\
             log = \"info,sled=warn\"\n\n\
             [tracker]\nport = {tty:?}\nfast_startup = true\nwatchdog_ms = 1000\nbackoff_max_ms = 300\n\n\
             [capture]\ncalibration_timeout_s = 10.0\n\n\
             [pipeline]\nboundaries = {b:?}\n\n{extra}\n",
            run = run_dir.display().to_string(),
            db = db.display().to_string(),
            tty = tty.display().to_string(),
            group = opts.group,
            control = opts.control_group,
            b = opts.boundaries,
            extra = opts.extra,
        );
        let mut text = text;
        for (section, line) in opts.settings {
            let head = format!("[{section}]\n");
            assert!(text.contains(&head), "the rig writes no [{section}]");
            text = text.replacen(&head, &format!("{head}{line}\n"), 1);
        }
        std::fs::write(&config, text).expect("config");
        let log = dir.path().join("buyofud.log");
        Rig { dir, sim: None, daemon: None, config, run_dir, db, tty, log, starts: 0 }
    }

    pub fn control_path(&self) -> PathBuf {
        self.run_dir.join("control.sock")
    }

    pub fn query_path(&self) -> PathBuf {
        self.run_dir.join("query.sock")
    }

    /// The daemon's command line (with this rig's configuration).
    pub fn command(&self) -> Command {
        let mut c = Command::new(daemon_bin());
        c.arg("--config").arg(&self.config);
        c
    }

    /// Starts `buyofud` and waits until both sockets answer.
    pub fn start_daemon(&mut self) {
        let cmd = self.command();
        self.spawn_daemon(cmd);
    }

    pub fn spawn_daemon(&mut self, mut cmd: Command) {
        self.starts += 1;
        let log = std::fs::OpenOptions::new().create(true).append(true).open(&self.log).expect("log file");
        let child = cmd
            .stdin(Stdio::null())
            .stdout(log.try_clone().expect("log"))
            .stderr(log)
            .env_remove("BUYOFU_LOG")
            .spawn()
            .expect("buyofud starts");
        self.daemon = Some(child);
        self.wait_sockets(Duration::from_secs(10));
    }

    fn wait_sockets(&mut self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.daemon.as_mut().and_then(|c| c.try_wait().ok().flatten()) {
                panic!("buyofud exited ({status}) before serving:\n{}", self.log_text());
            }
            let ok = UnixStream::connect(self.control_path()).is_ok() && UnixStream::connect(self.query_path()).is_ok();
            if ok {
                return;
            }
            assert!(Instant::now() < deadline, "buyofud does not serve within {timeout:?}:\n{}", self.log_text());
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits until the daemon reports the device connected and frames flowing.
    pub fn wait_connected(&mut self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        let mut c = self.control();
        loop {
            let s = c.ok(json!({"cmd": "status"}));
            if s["device"]["connected"] == true && s["frames_seen"].as_u64().unwrap_or(0) > 0 {
                return;
            }
            assert!(Instant::now() < deadline, "the device did not connect: {s}\n{}", self.log_text());
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    pub fn control(&self) -> Client {
        Client::connect(&self.control_path())
    }

    pub fn query(&self) -> Client {
        Client::connect(&self.query_path())
    }

    pub fn pid(&self) -> i32 {
        self.daemon.as_ref().expect("daemon running").id() as i32
    }

    /// Sends a signal to the daemon and waits for it to exit; its exit status.
    pub fn signal_and_wait(&mut self, sig: i32, timeout: Duration) -> std::process::ExitStatus {
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(self.pid(), sig) };
        self.wait_exit(timeout)
    }

    pub fn wait_exit(&mut self, timeout: Duration) -> std::process::ExitStatus {
        let mut child = self.daemon.take().expect("daemon running");
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = child.try_wait().expect("wait") {
                return s;
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                panic!("buyofud did not exit within {timeout:?}:\n{}", self.log_text());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// SIGKILL: no chance to flush anything.
    pub fn kill(&mut self) {
        let mut child = self.daemon.take().expect("daemon running");
        child.kill().expect("SIGKILL");
        child.wait().expect("wait");
    }

    pub fn log_text(&self) -> String {
        let t = std::fs::read_to_string(&self.log).unwrap_or_default();
        let lines: Vec<&str> = t.lines().collect();
        lines[lines.len().saturating_sub(60)..].join("\n")
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        if let Some(mut c) = self.daemon.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        if std::thread::panicking() {
            eprintln!("--- buyofud log ---\n{}", self.log_text());
        }
    }
}

/// Classes that are pushed, never replies.
pub const PUSHED: [&str; 5] = ["FRAME", "MOTION", "DEVICE", "LAG", "PROGRESS"];

/// A blocking JSON-lines client.
pub struct Client {
    pub reader: BufReader<UnixStream>,
    pub writer: UnixStream,
    pub version: Value,
    /// Pushed objects read while waiting for replies.
    pub pushes: VecDeque<Value>,
    next_id: u64,
}

impl Client {
    pub fn connect(path: &Path) -> Client {
        let s = UnixStream::connect(path).unwrap_or_else(|e| panic!("connecting {}: {e}", path.display()));
        Client::on(s)
    }

    pub fn on(s: UnixStream) -> Client {
        s.set_read_timeout(Some(Duration::from_secs(30))).expect("timeout");
        let writer = s.try_clone().expect("clone");
        let mut c =
            Client { reader: BufReader::new(s), writer, version: Value::Null, pushes: VecDeque::new(), next_id: 1000 };
        c.version = c.line().expect("VERSION greeting");
        assert_eq!(c.version["class"], "VERSION", "{}", c.version);
        c
    }

    /// A client on a connection whose greeting (`VERSION`) was read already.
    pub fn on_greeted(s: UnixStream, greeting: &str) -> Client {
        s.set_read_timeout(Some(Duration::from_secs(30))).expect("timeout");
        let writer = s.try_clone().expect("clone");
        let version = serde_json::from_str(greeting).expect("VERSION greeting");
        Client { reader: BufReader::new(s), writer, version, pushes: VecDeque::new(), next_id: 1000 }
    }

    /// Reads one line as JSON; `None` at end of stream.
    pub fn line(&mut self) -> Option<Value> {
        let mut s = String::new();
        match self.reader.read_line(&mut s) {
            Ok(0) => None,
            Ok(_) => Some(serde_json::from_str(&s).unwrap_or_else(|e| panic!("reply is not JSON ({e}): {s:?}"))),
            Err(e) if matches!(e.kind(), std::io::ErrorKind::ConnectionReset) => None,
            Err(e) => panic!("reading a reply: {e}"),
        }
    }

    pub fn send_raw(&mut self, bytes: &[u8]) {
        self.writer.write_all(bytes).expect("write");
    }

    /// Sends a request as is and returns its reply (pushed objects before it are kept).
    pub fn send(&mut self, v: &Value) -> Value {
        let mut s = v.to_string();
        s.push('\n');
        self.send_raw(s.as_bytes());
        self.reply_to(v.get("id"))
    }

    /// The next line that is not a pushed object.
    pub fn reply(&mut self) -> Value {
        self.reply_to(None)
    }

    /// The reply to the request with `id` (pushed objects carry no id; without an id, the
    /// next line of a class that is not only pushed).
    pub fn reply_to(&mut self, id: Option<&Value>) -> Value {
        loop {
            let v = self.line().expect("a reply, not the end of the connection");
            if v["class"] == "PROGRESS" {
                self.pushes.push_back(v);
                continue;
            }
            let pushed = PUSHED.contains(&v["class"].as_str().unwrap_or("")) && v.get("id").is_none();
            if id.is_some_and(|id| v.get("id") == Some(id)) || !pushed {
                return v;
            }
            self.pushes.push_back(v);
        }
    }

    /// Sends with a fresh id, checks it is echoed, returns the reply.
    pub fn request(&mut self, mut v: Value) -> Value {
        self.next_id += 1;
        v["id"] = json!(self.next_id);
        let r = self.send(&v);
        assert_eq!(r["id"], json!(self.next_id), "id not echoed: {v} → {r}");
        r
    }

    /// A request that must succeed (any class but ERROR).
    pub fn ok(&mut self, v: Value) -> Value {
        let r = self.request(v.clone());
        assert_ne!(r["class"], "ERROR", "{v} → {r}");
        r
    }

    /// A request that must fail with `code`; returns the message.
    pub fn err(&mut self, v: Value, code: &str) -> String {
        let r = self.request(v.clone());
        assert_eq!(r["class"], "ERROR", "{v} → {r}");
        assert_eq!(r["code"], code, "{v} → {r}");
        let msg = r["message"].as_str().expect("message").to_string();
        assert!(!msg.is_empty());
        msg
    }

    /// Waits for a pushed object of `class` (skipping others) within `timeout`.
    pub fn wait_push(&mut self, class: &str, timeout: Duration) -> Value {
        let deadline = Instant::now() + timeout;
        if let Some(i) = self.pushes.iter().position(|p| p["class"] == class) {
            return self.pushes.remove(i).expect("found");
        }
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            assert!(!left.is_zero(), "no {class} within {timeout:?}");
            self.reader.get_ref().set_read_timeout(Some(left)).expect("timeout");
            let v = self.line().unwrap_or_else(|| panic!("connection closed while waiting for {class}"));
            if v["class"] == class {
                self.reader.get_ref().set_read_timeout(Some(Duration::from_secs(30))).expect("timeout");
                return v;
            }
        }
    }

    /// Reads until the server closes the connection (or `timeout`); the lines read.
    pub fn read_to_close(&mut self, timeout: Duration) -> Result<Vec<String>, Vec<String>> {
        self.reader.get_ref().set_read_timeout(Some(timeout)).expect("timeout");
        let mut all = String::new();
        match self.reader.read_to_string(&mut all) {
            Ok(_) => Ok(all.lines().map(str::to_string).collect()),
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => Ok(all.lines().map(str::to_string).collect()),
            Err(_) => Err(all.lines().map(str::to_string).collect()),
        }
    }
}

/// A 4 KiB receive buffer on a client's socket, so that a client that stops reading fills
/// it (and the daemon's send buffer) quickly.
pub fn small_receive_buffer(s: &impl std::os::fd::AsRawFd) {
    let v: libc::c_int = 4096;
    // SAFETY: setsockopt on our own socket with a c_int.
    unsafe {
        libc::setsockopt(
            s.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            &v as *const _ as *const libc::c_void,
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        );
    }
}

/// Calibrates `actor` (the performer must be standing still, as at the start of a pass).
pub fn calibrate(c: &mut Client, actor: &str) -> Value {
    let r = c.request(json!({"cmd": "calibrate", "actor": actor}));
    assert_eq!(r["class"], "ACK", "{r}");
    r
}

/// One example of docs/PROTOCOL.md: a fenced block tagged ```` ```json ROLE LABEL ````.
#[derive(Clone, Debug)]
pub struct Example {
    pub role: String,
    pub label: String,
    pub value: Value,
}

/// Every example of docs/PROTOCOL.md, in order.
pub fn doc_examples() -> Vec<Example> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/PROTOCOL.md");
    let text = std::fs::read_to_string(&path).expect("docs/PROTOCOL.md");
    let mut out = Vec::new();
    let mut lines = text.lines();
    while let Some(l) = lines.next() {
        let Some(tag) = l.trim().strip_prefix("```json ") else { continue };
        let mut words = tag.split_whitespace();
        let (Some(role), Some(label)) = (words.next(), words.next()) else { continue };
        let mut body = String::new();
        for b in lines.by_ref() {
            if b.trim() == "```" {
                break;
            }
            body.push_str(b);
            body.push('\n');
        }
        let value = serde_json::from_str(&body)
            .unwrap_or_else(|e| panic!("PROTOCOL.md: example {role} {label} is not one JSON value ({e}):\n{body}"));
        out.push(Example { role: role.into(), label: label.into(), value });
    }
    out
}

pub fn example<'a>(all: &'a [Example], role: &str, label: &str) -> &'a Value {
    &all.iter()
        .find(|e| e.role == role && e.label == label)
        .unwrap_or_else(|| panic!("no example {role} {label}"))
        .value
}

/// `actual` has at least `doc`'s members, with the same JSON types (a documented `null`
/// stands for any value; arrays compare their first elements).
pub fn assert_shape(doc: &Value, actual: &Value, at: &str) {
    match (doc, actual) {
        (Value::Null, _) => {}
        (Value::Object(d), Value::Object(a)) => {
            for (k, dv) in d {
                let av = a.get(k).unwrap_or_else(|| panic!("{at}: member \"{k}\" missing in {actual}"));
                assert_shape(dv, av, &format!("{at}.{k}"));
            }
        }
        (Value::Array(d), Value::Array(a)) => {
            if let (Some(d0), Some(a0)) = (d.first(), a.first()) {
                assert_shape(d0, a0, &format!("{at}[0]"));
            }
        }
        (Value::String(_), Value::String(_))
        | (Value::Bool(_), Value::Bool(_))
        | (Value::Number(_), Value::Number(_)) => {}
        _ => panic!("{at}: documented {doc}, got {actual}"),
    }
}
