//! `buyofu.toml`: every setting of the daemon, with defaults that run it as a system service
//! (`/run/buyofu`, `/var/lib/buyofu`), each overridable so that it also runs unprivileged
//! from a checkout. `config/buyofu.toml` lists every setting with its default, commented; a
//! test checks that the file and [`Config::default`] agree.
//!
//! Unknown keys are refused (a misspelt setting would otherwise be silently ignored), and
//! [`Config::validate`] checks everything the daemon relies on before it touches the device.

use crate::frame::MAX_SENSORS;
use crate::link::plausible::Plausibility;
use crate::link::LinkConfig;
use crate::pipeline::PipelineConfig;
use crate::site::{Site, SiteMap};
use crate::standardize::StandardModel;
use crate::tracker::flock::FlockSetup;
use crate::tracker::liberty::LibertySetup;
use crate::tracker::{Mode, Protocol, Waits};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Where the daemon looks for its configuration when `--config` is not given (and the file
/// exists; otherwise the defaults apply).
pub const DEFAULT_CONFIG_PATH: &str = "/etc/buyofu/buyofu.toml";

/// The shipped configuration file, every setting at its default.
pub const SHIPPED_CONFIG: &str = include_str!("../../config/buyofu.toml");

/// Socket file names inside the run directory.
pub const CONTROL_SOCKET: &str = "control.sock";
pub const QUERY_SOCKET: &str = "query.sock";

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: {msg}")]
    Read { path: String, msg: String },
    #[error("{path}: {msg}")]
    Parse { path: String, msg: String },
    #[error("{0}")]
    Invalid(String),
}

/// The whole configuration file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    pub daemon: DaemonConfig,
    pub tracker: TrackerConfig,
    pub capture: CaptureConfig,
    pub watch: WatchConfig,
    pub pipeline: PipelineConfig,
    pub search: SearchConfig,
    pub web: WebConfig,
}

/// `[daemon]`: sockets, database, standard model, clients.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DaemonConfig {
    /// Directory of `control.sock` and `query.sock` (mode 0750).
    pub run_dir: PathBuf,
    /// Group of the query socket (mode 0660) and of the run directory; empty: the daemon's
    /// own primary group. Its members may query, not control.
    pub socket_group: String,
    /// The sled database directory (created if missing).
    pub db: PathBuf,
    /// Standard model file; empty: the built-in `config/standard-model.toml`.
    pub standard_model: PathBuf,
    /// Connections at once per socket; more are answered `busy` and closed.
    pub max_clients: usize,
    /// Log filter (tracing `EnvFilter` syntax); the `BUYOFU_LOG` variable overrides it.
    pub log: String,
    /// Group of the control socket (mode 0660): the operators. Empty: the daemon's own
    /// primary group. Checked by the kernel (the file's mode) and again by the daemon
    /// (the peer's credentials).
    pub control_group: String,
    /// A connection that sends no request for this long is closed (a watcher never is).
    pub idle_ms: u64,
    /// Connections of the control socket beyond `max_clients`, kept for an operator's
    /// next command: one that sends no request within [`RESERVED_IDLE`] is closed.
    pub control_reserve: usize,
}

/// How long a connection in a reserved slot of the control socket may stay idle.
pub const RESERVED_IDLE: Duration = Duration::from_secs(5);

impl Default for DaemonConfig {
    fn default() -> Self {
        DaemonConfig {
            run_dir: PathBuf::from("/run/buyofu"),
            socket_group: String::new(),
            db: PathBuf::from("/var/lib/buyofu/db"),
            standard_model: PathBuf::new(),
            max_clients: 64,
            log: "info".into(),
            control_group: "buyofu-ctl".into(),
            idle_ms: 600_000,
            control_reserve: 4,
        }
    }
}

/// `[tracker]`: the device and its link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerConfig {
    /// Serial port (the udev rules' stable symlink, or a simulator's `--link`).
    pub port: String,
    pub protocol: Protocol,
    /// Receivers (Flock) or stations (Liberty).
    pub sensors: usize,
    pub baud: u32,
    /// Frames per second: the poll rate, and the pipeline's frame rate.
    pub fps: f64,
    /// `poll` (the daemon is the clock) or `stream` (the device's rate).
    pub mode: Mode,
    /// Short start-up waits: for a simulator only (real devices need the long ones).
    pub fast_startup: bool,
    /// No complete frame for this long: reopen and reset the device.
    pub watchdog_ms: u64,
    /// First wait before retrying a lost port; doubles up to `backoff_max_ms`.
    pub backoff_initial_ms: u64,
    pub backoff_max_ms: u64,
    /// Record every byte received into this raw byte log; empty: none.
    pub raw_log: PathBuf,
    /// Sensor index → site (index i: the i-th receiver by FBB address, or station).
    pub sites: Vec<Site>,
    pub flock: FlockSetup,
    pub liberty: LibertySetup,
    /// `[tracker.plausibility]`: the limits a sample must meet to count (see
    /// [`Plausibility`] for where the defaults come from).
    pub plausibility: Plausibility,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig {
            port: "/dev/buyofu/tracker0".into(),
            protocol: Protocol::Flock,
            sensors: 15,
            baud: 115_200,
            fps: 30.0,
            mode: Mode::Poll,
            fast_startup: false,
            watchdog_ms: 2000,
            backoff_initial_ms: 100,
            backoff_max_ms: 2000,
            raw_log: PathBuf::new(),
            sites: Site::ALL.to_vec(),
            flock: FlockSetup::default(),
            liberty: LibertySetup::default(),
            plausibility: Plausibility::default(),
        }
    }
}

/// `[capture]`: the pipeline thread.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CaptureConfig {
    /// Frames the link may queue for the pipeline thread (beyond: dropped and counted).
    pub queue: usize,
    /// Raw frames of a take are flushed at least this often (at most 200: Durability).
    pub flush_ms: u64,
    /// Frames per stored block (one sled value).
    pub block_frames: u16,
    /// `calibrate`: length of the still stretch that becomes the reference pose, seconds.
    pub calibration_s: f64,
    /// Still: every sensor within this distance of its mean position over the stretch.
    pub still_position_m: f32,
    /// Still: every sensor within this angle of its first orientation in the stretch.
    pub still_angle_deg: f32,
    /// `calibrate` fails when no still stretch came within this time.
    pub calibration_timeout_s: f64,
    /// Named ranges of the open take waiting for frames still to come; a `name` beyond is
    /// refused (`too_many_pending`).
    pub max_pending_names: usize,
}

impl Default for CaptureConfig {
    fn default() -> Self {
        CaptureConfig {
            queue: 1024,
            flush_ms: 200,
            block_frames: crate::store::DEFAULT_BLOCK_FRAMES,
            calibration_s: 1.0,
            still_position_m: 0.01,
            still_angle_deg: 2.0,
            calibration_timeout_s: 30.0,
            max_pending_names: 256,
        }
    }
}

/// `[watch]`: watchers on the query socket.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WatchConfig {
    /// Events (frames, motions, notices) buffered for each watcher; one that falls further
    /// behind skips the oldest and gets a `LAG`.
    pub queue: usize,
    /// A client whose socket takes no line for this long is disconnected.
    pub stuck_ms: u64,
    /// Kernel send buffer of a watching connection, bytes (0: the system's default).
    pub send_buffer: usize,
}

impl Default for WatchConfig {
    fn default() -> Self {
        WatchConfig { queue: 256, stuck_ms: 2000, send_buffer: 65536 }
    }
}

/// `[search]`: the motion-word dictionary and matching on the query socket.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SearchConfig {
    /// Variance threshold of the dictionary's partial vectors, levels²: an element keeps its
    /// mean below it, else `-`.
    pub threshold: f64,
    /// Reject distance of `nearest` (mean level difference): a motion farther than this from
    /// the name nearest to it is retrieved for no name. `None`: no rejection.
    pub reject: Option<f32>,
}

/// `[web]`: the browser console (README, "The browser console"; docs/PROTOCOL.md, WebSocket).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct WebConfig {
    /// Address of the console's HTTP and WebSocket server; empty: no console. A bare port
    /// (`"8790"`) or `localhost:PORT` is loopback; any other host must be an IP address,
    /// given explicitly (`"0.0.0.0:8790"` serves every interface).
    pub listen: String,
    /// Host names, besides `localhost` and IP addresses, by which the page may be reached
    /// (the `Host` header): any other is refused, so that a page of another site cannot
    /// reach the console through DNS rebinding.
    pub hosts: Vec<String>,
}

impl WebConfig {
    /// The address to bind; `None` when the console is off.
    pub fn addr(&self) -> Result<Option<std::net::SocketAddr>, ConfigError> {
        let l = self.listen.trim();
        if l.is_empty() {
            return Ok(None);
        }
        let loopback = std::net::Ipv4Addr::LOCALHOST;
        if let Ok(port) = l.parse::<u16>() {
            return Ok(Some((loopback, port).into()));
        }
        if let Some(port) = l.strip_prefix("localhost:").and_then(|p| p.parse::<u16>().ok()) {
            return Ok(Some((loopback, port).into()));
        }
        l.parse().map(Some).map_err(|_| {
            ConfigError::Invalid(format!(
                "web.listen = {l:?}: give IP:PORT (\"127.0.0.1:8790\"), localhost:PORT or a port"
            ))
        })
    }
}

impl Default for SearchConfig {
    fn default() -> Self {
        SearchConfig { threshold: crate::dictionary::DEFAULT_THRESHOLD, reject: None }
    }
}

impl SearchConfig {
    /// The mode a search without `mode` (or with plain `nearest`) uses.
    pub fn nearest(&self) -> crate::search::Mode {
        crate::search::Mode::Nearest { reject: self.reject.unwrap_or(f32::INFINITY) }
    }
}

impl Config {
    /// Parses configuration text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Config, ConfigError> {
        let parse_err = |msg: String| ConfigError::Parse { path: origin.into(), msg };
        let cfg: Config = toml::from_str(text).map_err(|e| parse_err(e.to_string()))?;
        // The device set-up sections take defaults for absent keys but do not refuse
        // unknown ones themselves: check them against what their defaults serialize to.
        let table: toml::Table = toml::from_str(text).map_err(|e| parse_err(e.to_string()))?;
        let tracker = table.get("tracker").and_then(|t| t.as_table());
        for (name, known) in [
            ("flock", known_keys(&FlockSetup::default())),
            ("liberty", known_keys(&LibertySetup::default()).into_iter().chain(optional_liberty_keys()).collect()),
        ] {
            if let Some(section) = tracker.and_then(|t| t.get(name)).and_then(|s| s.as_table()) {
                for key in section.keys() {
                    if !known.iter().any(|k| k == key) {
                        return Err(parse_err(format!(
                            "unknown key `{key}` in [tracker.{name}] (known: {})",
                            known.join(", ")
                        )));
                    }
                }
            }
        }
        Ok(cfg)
    }

    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::Read { path: path.display().to_string(), msg: e.to_string() })?;
        Config::parse(&text, &path.display().to_string())
    }

    /// `--config FILE` if given (it must exist), else [`DEFAULT_CONFIG_PATH`] if it exists,
    /// else the defaults. Returns the configuration and the file it came from.
    pub fn load_default(explicit: Option<&Path>) -> Result<(Config, Option<PathBuf>), ConfigError> {
        match explicit {
            Some(p) => Ok((Config::load(p)?, Some(p.to_path_buf()))),
            None => {
                let p = Path::new(DEFAULT_CONFIG_PATH);
                if p.exists() {
                    Ok((Config::load(p)?, Some(p.to_path_buf())))
                } else {
                    Ok((Config::default(), None))
                }
            }
        }
    }

    pub fn control_socket(&self) -> PathBuf {
        self.daemon.run_dir.join(CONTROL_SOCKET)
    }

    pub fn query_socket(&self) -> PathBuf {
        self.daemon.run_dir.join(QUERY_SOCKET)
    }

    /// The standard model the configuration names (or the built-in one).
    pub fn standard_model(&self) -> Result<StandardModel, ConfigError> {
        if self.daemon.standard_model.as_os_str().is_empty() {
            Ok(StandardModel::default())
        } else {
            StandardModel::load(&self.daemon.standard_model).map_err(|e| ConfigError::Invalid(e.to_string()))
        }
    }

    pub fn site_map(&self) -> Result<SiteMap, ConfigError> {
        SiteMap::new(self.tracker.sites.clone()).map_err(|e| ConfigError::Invalid(format!("tracker.sites: {e}")))
    }

    /// The pipeline settings, at the tracker's frame rate.
    pub fn pipeline(&self) -> PipelineConfig {
        let mut p = self.pipeline.clone();
        p.fps = self.tracker.fps as f32;
        p
    }

    pub fn flush_interval(&self) -> Duration {
        Duration::from_millis(self.capture.flush_ms)
    }

    /// The link's settings.
    pub fn link(&self) -> LinkConfig {
        let t = &self.tracker;
        let mut l = LinkConfig::new(t.port.clone(), t.protocol, t.sensors);
        l.baud = t.baud;
        l.fps = t.fps;
        l.mode = t.mode;
        l.flock = t.flock.clone();
        l.liberty = t.liberty.clone();
        // One mode setting: the device's start-up follows the link's.
        l.flock.mode = t.mode;
        l.liberty.mode = t.mode;
        l.waits = if t.fast_startup { Waits::short() } else { Waits::real() };
        l.watchdog = Duration::from_millis(t.watchdog_ms);
        l.backoff_initial = Duration::from_millis(t.backoff_initial_ms);
        l.backoff_max = Duration::from_millis(t.backoff_max_ms);
        l.log = (!t.raw_log.as_os_str().is_empty()).then(|| t.raw_log.clone());
        l.plausibility = t.plausibility.clone();
        l
    }

    /// Everything the daemon relies on, checked before anything is opened.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: String| Err(ConfigError::Invalid(m));
        let d = &self.daemon;
        if d.run_dir.as_os_str().is_empty() {
            return bad("daemon.run_dir is empty".into());
        }
        if d.db.as_os_str().is_empty() {
            return bad("daemon.db is empty".into());
        }
        if d.max_clients == 0 {
            return bad("daemon.max_clients = 0: no client could connect".into());
        }
        if d.idle_ms == 0 {
            return bad("daemon.idle_ms = 0: every connection would be closed at once".into());
        }
        if let Err(e) = tracing_subscriber::EnvFilter::try_new(&d.log) {
            return bad(format!("daemon.log = {:?}: {e}", d.log));
        }
        let t = &self.tracker;
        if t.port.is_empty() {
            return bad("tracker.port is empty".into());
        }
        if t.sensors == 0 || t.sensors > MAX_SENSORS {
            return bad(format!("tracker.sensors = {}: 1 to {MAX_SENSORS}", t.sensors));
        }
        if t.sites.len() != t.sensors {
            return bad(format!(
                "tracker.sites lists {} sites for {} sensors: give one site per sensor, in sensor order",
                t.sites.len(),
                t.sensors
            ));
        }
        self.site_map()?;
        if !(t.fps.is_finite() && t.fps > 0.0 && t.fps <= 1000.0) {
            return bad(format!("tracker.fps = {}: must be in (0, 1000]", t.fps));
        }
        if t.baud == 0 {
            return bad("tracker.baud = 0".into());
        }
        if t.watchdog_ms == 0 || t.backoff_initial_ms == 0 || t.backoff_max_ms < t.backoff_initial_ms {
            return bad(
                "tracker: watchdog_ms and backoff_initial_ms must be positive, backoff_max_ms ≥ backoff_initial_ms"
                    .into(),
            );
        }
        if let Err(e) = self.link().check_budget() {
            return bad(format!("tracker: {e}"));
        }
        t.plausibility.validate().map_err(ConfigError::Invalid)?;
        let c = &self.capture;
        if c.queue == 0 {
            return bad("capture.queue = 0".into());
        }
        if !(1..=200).contains(&c.flush_ms) {
            return bad(format!(
                "capture.flush_ms = {}: 1 to 200 (raw frames are flushed at least every 200 ms)",
                c.flush_ms
            ));
        }
        if c.block_frames == 0 {
            return bad("capture.block_frames = 0".into());
        }
        if !(c.calibration_s.is_finite() && c.calibration_s > 0.0 && c.calibration_s <= 10.0) {
            return bad(format!("capture.calibration_s = {}: must be in (0, 10]", c.calibration_s));
        }
        if (c.calibration_s * t.fps).round() < 2.0 {
            return bad("capture.calibration_s: the still stretch must span at least 2 frames".into());
        }
        if !(c.still_position_m.is_finite() && c.still_position_m > 0.0) {
            return bad(format!("capture.still_position_m = {}: must be positive", c.still_position_m));
        }
        if !(c.still_angle_deg.is_finite() && c.still_angle_deg > 0.0) {
            return bad(format!("capture.still_angle_deg = {}: must be positive", c.still_angle_deg));
        }
        // Bounded: the pipeline thread waits this long as a Duration (1e300 s panicked it).
        if !(c.calibration_timeout_s >= c.calibration_s && c.calibration_timeout_s <= 3600.0) {
            return bad(format!(
                "capture.calibration_timeout_s = {}: must be at least calibration_s and at most 3600",
                c.calibration_timeout_s
            ));
        }
        if c.max_pending_names == 0 {
            return bad("capture.max_pending_names = 0: no range could be named ahead of its frames".into());
        }
        let w = &self.watch;
        if w.queue == 0 {
            return bad("watch.queue = 0".into());
        }
        if w.stuck_ms == 0 {
            return bad("watch.stuck_ms = 0".into());
        }
        if self.pipeline.fps != PipelineConfig::default().fps && (self.pipeline.fps as f64 - t.fps).abs() > 1e-6 {
            return bad(format!(
                "pipeline.fps = {}: the pipeline's frame rate is tracker.fps ({}); remove pipeline.fps",
                self.pipeline.fps, t.fps
            ));
        }
        self.pipeline().validate().map_err(|e| ConfigError::Invalid(format!("pipeline: {e}")))?;
        // The live history is allocated whole: a negative one kept 2 frames (no motion was
        // ever keyed), a huge one could not be allocated.
        let h = self.pipeline.history_s as f64;
        if !(h >= 1.0 && h * t.fps <= MAX_HISTORY_FRAMES) {
            return bad(format!(
                "pipeline.history_s = {h}: at least 1 s, and at most {MAX_HISTORY_FRAMES} frames at tracker.fps"
            ));
        }
        let s = &self.search;
        if !(s.threshold.is_finite() && s.threshold >= 0.0) {
            return bad(format!("search.threshold = {}: a variance in levels², ≥ 0", s.threshold));
        }
        if let Some(r) = s.reject.filter(|r| !(r.is_finite() && *r >= 0.0)) {
            return bad(format!("search.reject = {r}: a distance in levels, ≥ 0 (leave it out for no rejection)"));
        }
        self.web.addr()?;
        if let Some(h) = self.web.hosts.iter().find(|h| h.is_empty() || h.contains([':', '/', ' '])) {
            return bad(format!("web.hosts: {h:?} is not a host name (no port, scheme or path)"));
        }
        self.standard_model()?;
        Ok(())
    }
}

/// The most frames of live history (`pipeline.history_s` × `tracker.fps`): an hour at 60 fps.
const MAX_HISTORY_FRAMES: f64 = 216_000.0;

/// The keys a set-up section's default serializes to.
fn known_keys<T: Serialize>(v: &T) -> Vec<String> {
    match toml::Value::try_from(v) {
        // `mode` follows tracker.mode: it is not a key of its own there.
        Ok(toml::Value::Table(t)) => t.keys().filter(|k| *k != "mode").cloned().collect(),
        _ => Vec::new(),
    }
}

/// Liberty keys whose default is absent (`None`), so that they do not serialize.
fn optional_liberty_keys() -> impl Iterator<Item = String> {
    ["position_filter", "attitude_filter"].into_iter().map(String::from)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_file_lists_the_defaults() {
        let shipped = Config::parse(SHIPPED_CONFIG, "config/buyofu.toml").unwrap();
        assert_eq!(shipped, Config::default());
        shipped.validate().unwrap();
    }

    #[test]
    fn unknown_keys_and_bad_values_are_refused_with_their_place() {
        let e = Config::parse("[tracker]\nprot = \"flock\"\n", "x.toml").unwrap_err().to_string();
        assert!(e.contains("x.toml") && e.contains("prot"), "{e}");
        let e = Config::parse("[tracker]\nprotocol = \"serial\"\n", "x.toml").unwrap_err().to_string();
        assert!(e.contains("protocol") || e.contains("serial"), "{e}");
        let c = Config::parse("[tracker]\nsensors = 8\n", "x.toml").unwrap();
        assert!(c.validate().unwrap_err().to_string().contains("tracker.sites"));
        let c = Config::parse("[capture]\nflush_ms = 500\n", "x.toml").unwrap();
        assert!(c.validate().unwrap_err().to_string().contains("flush_ms"));
        let e = Config::parse("[tracker.flock]\nhemispher = \"aft\"\n", "x.toml").unwrap_err().to_string();
        assert!(e.contains("hemispher") && e.contains("tracker.flock"), "{e}");
        Config::parse(
            "[tracker.liberty]\nposition_filter = { sensitivity = 0.2, low = 0.2, high = 0.8, max_rate = 0.95 }\n",
            "x",
        )
        .unwrap();
        let c = Config::parse("[pipeline]\nn = 1\n", "x.toml").unwrap();
        assert!(c.validate().unwrap_err().to_string().contains("pipeline"));
        let c = Config::parse("[search]\nreject = -1.0\n", "x.toml").unwrap();
        assert!(c.validate().unwrap_err().to_string().contains("search.reject"));
        let c = Config::parse("[search]\nthreshold = -0.5\n", "x.toml").unwrap();
        assert!(c.validate().unwrap_err().to_string().contains("search.threshold"));
        let c = Config::parse("[search]\nreject = 1.5\n", "x.toml").unwrap();
        assert_eq!(c.search.nearest(), crate::search::Mode::Nearest { reject: 1.5 });
        assert!(Config::parse("[search]\nrejct = 1.5\n", "x.toml").is_err());
        let c = Config::parse("[daemon]\nidle_ms = 0\n", "x.toml").unwrap();
        assert!(c.validate().unwrap_err().to_string().contains("daemon.idle_ms"));
        let c = Config::parse("[capture]\nmax_pending_names = 0\n", "x.toml").unwrap();
        assert!(c.validate().unwrap_err().to_string().contains("capture.max_pending_names"));
    }

    #[test]
    fn the_link_follows_the_tracker_section() {
        let mut c = Config::default();
        c.tracker.mode = Mode::Stream;
        c.tracker.fast_startup = true;
        let l = c.link();
        assert_eq!((l.mode, l.flock.mode, l.liberty.mode), (Mode::Stream, Mode::Stream, Mode::Stream));
        assert_eq!(l.waits, Waits::short());
        assert_eq!(c.pipeline().fps, 30.0);
    }
}
