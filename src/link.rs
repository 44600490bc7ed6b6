//! The link: the tokio task that runs one tracker.
//!
//! It opens the port, runs the device's start-up dialogue, checks the link budget, then
//! polls once per frame period (or lets the device stream) and hands every frame to the
//! pipeline through a bounded crossbeam channel. Like VRPN's trackers it resets and
//! reconnects by itself: a watchdog reopens and resets the device when no complete frame
//! came for a while, and a vanished port is retried with backoff until it reappears.

pub mod plausible;
pub mod port;

use crate::frame::{monotonic_ns, Frame};
use crate::rawlog::RawLogWriter;
use crate::tracker::budget::{Budget, BudgetError};
use crate::tracker::flock::{self, FlockSession, FlockSetup};
use crate::tracker::liberty::{self, LibertySession, LibertySetup};
use crate::tracker::{Lexer, LexerStats, Mode, Protocol, TrackerError, Waits};
use crossbeam_channel::{Sender, TrySendError};
use plausible::{Checker, Plausibility};
use port::Port;
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::watch;
use tokio::time::{Instant, MissedTickBehavior};

/// Everything the link needs to know.
#[derive(Clone, Debug)]
pub struct LinkConfig {
    pub port: String,
    pub protocol: Protocol,
    pub baud: u32,
    /// Receivers (Flock) or stations (Liberty) expected.
    pub sensors: usize,
    /// Frames per second when polling.
    pub fps: f64,
    pub mode: Mode,
    pub waits: Waits,
    /// No complete frame for this long: reopen and reset the device.
    pub watchdog: Duration,
    /// First wait before retrying a lost port; doubles up to `backoff_max`.
    pub backoff_initial: Duration,
    pub backoff_max: Duration,
    pub flock: FlockSetup,
    pub liberty: LibertySetup,
    /// Limits a sample must meet to count as valid.
    pub plausibility: Plausibility,
    /// Time between two measurements for the plausibility check; `None` (default): the
    /// poll period, or the device's stream period. A simulator in lock step (`buyofu-sim
    /// --max`) measures 1/rate apart in device time however fast it is polled: a replay
    /// faster than real time gives that here, so that motion is judged at its own pace.
    pub measurement_interval: Option<Duration>,
    /// Record every byte received into this raw byte log.
    pub log: Option<PathBuf>,
}

impl LinkConfig {
    /// Defaults of the Conventions: 115200 baud, 30 fps, polling, real waits.
    pub fn new(port: impl Into<String>, protocol: Protocol, sensors: usize) -> LinkConfig {
        LinkConfig {
            port: port.into(),
            protocol,
            baud: 115_200,
            sensors,
            fps: 30.0,
            mode: Mode::Poll,
            waits: Waits::real(),
            watchdog: Duration::from_secs(2),
            backoff_initial: Duration::from_millis(100),
            backoff_max: Duration::from_secs(2),
            flock: FlockSetup::default(),
            liberty: LibertySetup::default(),
            plausibility: Plausibility::default(),
            measurement_interval: None,
            log: None,
        }
    }

    /// The budget the configuration asks for, known before talking to the device.
    pub fn budget(&self) -> Budget {
        let (bytes_per_frame, wire_fps) = match self.protocol {
            Protocol::Flock => (
                self.flock.layout().len() * self.sensors,
                match self.mode {
                    Mode::Poll => self.fps,
                    // Before the dialogue the device's rate is its default; the session's
                    // own figure is checked again after start-up.
                    Mode::Stream => flock::DEFAULT_MEASUREMENT_RATE_HZ as f64 / self.flock.report.divisor() as f64,
                },
            ),
            Protocol::Liberty => (
                liberty::bytes_per_station(&self.liberty.items) * self.sensors,
                match self.mode {
                    Mode::Poll => self.fps,
                    Mode::Stream => liberty::RATE_HZ,
                },
            ),
        };
        Budget { bytes_per_frame, wire_fps, baud: self.baud }
    }

    /// Checks the link budget of this configuration.
    pub fn check_budget(&self) -> Result<Budget, BudgetError> {
        let b = self.budget();
        b.check().map(|_| b)
    }
}

/// What the link tells the pipeline. Frames travel by value: boxing them would allocate
/// per frame on the real-time path.
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum LinkEvent {
    Frame(Frame),
    Device(DeviceNotice),
}

/// Device notices, in order of occurrence.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "lowercase")]
pub enum DeviceNotice {
    /// The start-up dialogue finished; frames follow.
    Connected { port: String, detail: String },
    /// The port vanished or the device stalled; the link is retrying (one per loss, however
    /// many attempts the return takes).
    Lost { port: String, reason: String },
    /// Frames flow again after a loss (one per return).
    Reconnected { port: String },
}

/// Live counters of a link, readable from any thread.
#[derive(Debug, Default)]
pub struct LinkStats {
    pub connected: AtomicBool,
    pub frames: AtomicU64,
    pub discarded_bytes: AtomicU64,
    pub rejected_records: AtomicU64,
    pub saturated_samples: AtomicU64,
    /// Samples that decoded but no body could have produced (marked invalid).
    pub implausible_samples: AtomicU64,
    pub reconnects: AtomicU64,
    /// Full start-up dialogues run (the first, and every reconnect that found the device
    /// changed).
    pub startups: AtomicU64,
    /// Reconnects that found the device as the last start-up left it and went on at once.
    pub resumes: AtomicU64,
    /// Frames dropped because the pipeline's channel was full.
    pub overflow: AtomicU64,
    /// Utilization of the link in parts per million (the budget's figure).
    pub utilization_ppm: AtomicU64,
    last_error: Mutex<Option<String>>,
    /// What the last start-up assumed because the device did not say.
    assumed: Mutex<Vec<String>>,
    lexer_base: Mutex<LexerStats>,
}

/// A copy of [`LinkStats`] at one moment.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LinkSnapshot {
    pub connected: bool,
    pub frames: u64,
    pub discarded_bytes: u64,
    pub rejected_records: u64,
    pub saturated_samples: u64,
    pub implausible_samples: u64,
    pub reconnects: u64,
    pub startups: u64,
    pub resumes: u64,
    pub overflow: u64,
    pub utilization: f64,
    pub last_error: Option<String>,
    pub assumed: Vec<String>,
}

impl LinkStats {
    pub fn snapshot(&self) -> LinkSnapshot {
        LinkSnapshot {
            connected: self.connected.load(Ordering::Relaxed),
            frames: self.frames.load(Ordering::Relaxed),
            discarded_bytes: self.discarded_bytes.load(Ordering::Relaxed),
            rejected_records: self.rejected_records.load(Ordering::Relaxed),
            saturated_samples: self.saturated_samples.load(Ordering::Relaxed),
            implausible_samples: self.implausible_samples.load(Ordering::Relaxed),
            reconnects: self.reconnects.load(Ordering::Relaxed),
            startups: self.startups.load(Ordering::Relaxed),
            resumes: self.resumes.load(Ordering::Relaxed),
            overflow: self.overflow.load(Ordering::Relaxed),
            utilization: self.utilization_ppm.load(Ordering::Relaxed) as f64 / 1e6,
            last_error: self.last_error.lock().map(|e| e.clone()).unwrap_or(None),
            assumed: self.assumed.lock().map(|a| a.clone()).unwrap_or_default(),
        }
    }

    fn set_assumed(&self, assumed: &[String]) {
        if let Ok(mut a) = self.assumed.lock() {
            a.clear();
            a.extend_from_slice(assumed);
        }
    }

    fn set_error(&self, e: &TrackerError) {
        if let Ok(mut l) = self.last_error.lock() {
            *l = Some(e.to_string());
        }
    }

    /// Publishes a session's lexer counters on top of those of earlier sessions.
    fn publish(&self, lexer: LexerStats) {
        let base = self.lexer_base.lock().map(|b| *b).unwrap_or_default();
        self.discarded_bytes.store(base.discarded_bytes + lexer.discarded_bytes, Ordering::Relaxed);
        self.rejected_records.store(base.rejected_records + lexer.rejected_records, Ordering::Relaxed);
        self.saturated_samples.store(base.saturated_samples + lexer.saturated_samples, Ordering::Relaxed);
    }

    /// Folds a finished session's lexer counters into the base.
    fn retire(&self, lexer: LexerStats) {
        if let Ok(mut b) = self.lexer_base.lock() {
            b.discarded_bytes += lexer.discarded_bytes;
            b.rejected_records += lexer.rejected_records;
            b.saturated_samples += lexer.saturated_samples;
        }
    }
}

/// A running link: stop it with [`LinkHandle::stop`].
pub struct LinkHandle {
    pub stats: Arc<LinkStats>,
    stop: watch::Sender<bool>,
    task: tokio::task::JoinHandle<Result<(), TrackerError>>,
}

impl LinkHandle {
    /// Asks the link to shut the device down and waits for it.
    pub async fn stop(self) -> Result<(), TrackerError> {
        let _ = self.stop.send(true);
        self.task.await.map_err(|e| TrackerError::Config(format!("link task failed: {e}")))?
    }

    /// Waits for the link to end by itself (a fatal error, or the device's end).
    pub async fn join(self) -> Result<(), TrackerError> {
        self.task.await.map_err(|e| TrackerError::Config(format!("link task failed: {e}")))?
    }

    pub fn is_finished(&self) -> bool {
        self.task.is_finished()
    }
}

/// Starts the link on the current tokio runtime. The budget is checked first: a
/// configuration that cannot fit is refused here, before the port is touched.
pub fn spawn(cfg: LinkConfig, tx: Sender<LinkEvent>) -> Result<LinkHandle, TrackerError> {
    let budget = cfg.check_budget()?;
    let stats = Arc::new(LinkStats::default());
    stats.utilization_ppm.store((budget.utilization() * 1e6) as u64, Ordering::Relaxed);
    let (stop, stop_rx) = watch::channel(false);
    let task = tokio::spawn(run(cfg, tx, stats.clone(), stop_rx));
    Ok(LinkHandle { stats, stop, task })
}

/// Why a session ended.
enum End {
    Stopped,
    Lost(TrackerError),
}

async fn run(
    cfg: LinkConfig,
    tx: Sender<LinkEvent>,
    stats: Arc<LinkStats>,
    mut stop: watch::Receiver<bool>,
) -> Result<(), TrackerError> {
    let mut log = match &cfg.log {
        Some(path) => Some(open_log(&cfg, path)?),
        None => None,
    };
    let mut backoff = cfg.backoff_initial;
    let mut ever_connected = false;
    // The device as the last finished start-up left it: a reconnect checks it against this.
    let mut known: Option<Session> = None;
    // A DEVICE `lost` went out for the current outage (one per loss, not per attempt).
    let mut lost_reported = false;
    loop {
        let attempt = session(&cfg, &tx, &stats, &mut stop, log.take(), known.take(), ever_connected).await;
        log = attempt.log;
        known = attempt.known;
        ever_connected |= attempt.had_frames;
        stats.connected.store(false, Ordering::Relaxed);
        let e = match attempt.end {
            End::Stopped => break,
            End::Lost(e) if is_fatal(&e) => {
                stats.set_error(&e);
                finish_log(log);
                return Err(e);
            }
            End::Lost(e) => e,
        };
        stats.set_error(&e);
        if attempt.had_frames {
            // Frames flowed since the last loss: this is a new one.
            lost_reported = false;
            backoff = cfg.backoff_initial;
        }
        let next =
            if known.is_some() { "then checking whether the device kept its state" } else { "then a full start-up" };
        if lost_reported {
            tracing::info!(port = %cfg.port, error = %e, "tracker not back yet; next attempt in {backoff:?}, {next}");
        } else {
            lost_reported = true;
            tracing::warn!(port = %cfg.port, error = %e, "tracker lost; reopening in {backoff:?}, {next}");
            let _ =
                tx.try_send(LinkEvent::Device(DeviceNotice::Lost { port: cfg.port.clone(), reason: e.to_string() }));
        }
        tokio::select! {
            _ = tokio::time::sleep(backoff) => {}
            _ = stop.changed() => break,
        }
        backoff = (backoff * 2).min(cfg.backoff_max);
    }
    finish_log(log);
    Ok(())
}

fn is_fatal(e: &TrackerError) -> bool {
    matches!(e, TrackerError::Config(_) | TrackerError::Budget(_))
}

fn open_log(cfg: &LinkConfig, path: &std::path::Path) -> Result<RawLogWriter, TrackerError> {
    let started = crate::time::utc_now_rfc3339();
    let headers = [
        ("protocol", cfg.protocol.to_string()),
        ("sensors", cfg.sensors.to_string()),
        ("baud", cfg.baud.to_string()),
        ("rate", cfg.fps.to_string()),
        ("mode", format!("{:?}", cfg.mode).to_lowercase()),
        ("started", started),
    ];
    RawLogWriter::create(path, &headers)
        .map_err(|e| TrackerError::Config(format!("cannot write log {}: {e}", path.display())))
}

fn finish_log(log: Option<RawLogWriter>) {
    if let Some(l) = log {
        if let Err(e) = l.finish() {
            tracing::error!(error = %e, "raw byte log incomplete");
        }
    }
}

/// The device-specific half of a session.
enum Session {
    Flock(FlockSession),
    Liberty(LibertySession),
}

impl Session {
    async fn start(cfg: &LinkConfig, port: &mut Port) -> Result<Session, TrackerError> {
        Ok(match cfg.protocol {
            Protocol::Flock => Session::Flock(flock::startup(port, &cfg.flock, cfg.sensors, &cfg.waits).await?),
            Protocol::Liberty => Session::Liberty(liberty::startup(port, &cfg.liberty, cfg.sensors, &cfg.waits).await?),
        })
    }

    /// Checks that the device is still as this session's start-up left it.
    async fn resume(&self, cfg: &LinkConfig, port: &mut Port) -> Result<(), TrackerError> {
        match self {
            Session::Flock(s) => flock::resume(port, s, &cfg.waits).await,
            Session::Liberty(s) => liberty::resume(port, s, &cfg.waits).await,
        }
    }

    fn assumed(&self) -> &[String] {
        match self {
            Session::Flock(s) => s.assumptions(),
            Session::Liberty(s) => &s.assumed,
        }
    }

    fn lexer(&self) -> Box<dyn Lexer> {
        match self {
            Session::Flock(s) => Box::new(s.lexer()),
            Session::Liberty(s) => Box::new(s.lexer()),
        }
    }

    fn budget(&self, cfg: &LinkConfig) -> Budget {
        let (bytes_per_frame, wire_fps) = match self {
            Session::Flock(s) => (s.bytes_per_frame(), s.wire_fps(cfg.fps)),
            Session::Liberty(s) => (s.bytes_per_frame(), s.wire_fps(cfg.fps)),
        };
        Budget { bytes_per_frame, wire_fps, baud: cfg.baud }
    }

    fn poll_bytes(&self) -> &'static [u8] {
        match self {
            Session::Flock(_) => FlockSession::poll_bytes(),
            Session::Liberty(_) => LibertySession::poll_bytes(),
        }
    }

    fn stream_start_bytes(&self) -> Vec<u8> {
        match self {
            Session::Flock(s) => s.stream_start_bytes(),
            Session::Liberty(s) => s.stream_start_bytes(),
        }
    }

    /// The device's position range in metres (the Flock's full scale; a Liberty states none).
    fn range_m(&self) -> f32 {
        match self {
            Session::Flock(s) => s.full_scale_in() * 0.0254,
            Session::Liberty(_) => f32::INFINITY,
        }
    }

    fn describe(&self) -> String {
        match self {
            Session::Flock(s) => format!(
                "Flock of Birds {}, {} receivers at FBB {:?}, ERC {}, {:?} addressing, full scale {} in, {} Hz",
                s.model_id(),
                s.receivers().len(),
                s.receivers(),
                s.erc().map_or("none".to_string(), |a| a.to_string()),
                s.addressing(),
                s.full_scale_in(),
                s.measurement_rate_hz()
            ),
            Session::Liberty(s) => format!(
                "Polhemus Liberty '{}', stations {}, items {}, {:?}",
                s.who_am_i.lines().next().unwrap_or("").trim(),
                s.stations,
                s.items,
                s.units
            ),
        }
    }

    async fn shutdown(&self, port: &mut Port) -> Result<(), TrackerError> {
        match self {
            Session::Flock(_) => flock::shutdown(port).await,
            Session::Liberty(_) => liberty::shutdown(port).await,
        }
    }
}

/// How one connection attempt ended.
struct Attempt {
    end: End,
    /// Frames flowed during it.
    had_frames: bool,
    /// The raw byte log, for the next attempt.
    log: Option<RawLogWriter>,
    /// The device as the last finished start-up left it, if that still stands.
    known: Option<Session>,
}

/// One connection: open, check the device against `known` (resume at once if it matches)
/// or run the full start-up, then carry frames until the device is lost or we are told to
/// stop.
async fn session(
    cfg: &LinkConfig,
    tx: &Sender<LinkEvent>,
    stats: &LinkStats,
    stop: &mut watch::Receiver<bool>,
    log: Option<RawLogWriter>,
    known: Option<Session>,
    reconnect: bool,
) -> Attempt {
    let fail = |end, log, known| Attempt { end, had_frames: false, log, known };
    let mut port = match Port::open(&cfg.port, cfg.baud) {
        Ok(p) => p,
        Err(e) => return fail(End::Lost(e), log, known),
    };
    port.set_log(log);
    let dev = match known {
        Some(dev) => match check_known(cfg, stats, &mut port, stop, dev).await {
            Ok(d) => d,
            Err((end, dev)) => return fail(end, port.take_log(), Some(dev)),
        },
        None => None,
    };
    let dev = match dev {
        Some(d) => d,
        // A start-up cut short leaves the device in no known state: the next attempt
        // starts it up from the beginning.
        None => match start_up(cfg, stats, &mut port, stop).await {
            Ok(d) => d,
            Err(end) => return fail(end, port.take_log(), None),
        },
    };
    stats.set_assumed(dev.assumed());
    let budget = dev.budget(cfg);
    if let Err(e) = budget.check() {
        return fail(End::Lost(e.into()), port.take_log(), None);
    }
    stats.utilization_ppm.store((budget.utilization() * 1e6) as u64, Ordering::Relaxed);
    let interval = cfg.measurement_interval.map_or(1.0 / budget.wire_fps.max(1e-3), |d| d.as_secs_f64());
    let checker = Checker::new(&cfg.plausibility, dev.range_m(), interval);
    let mut frames = FrameSide { lexer: dev.lexer(), checker, tx, stats, flowing: false };
    let end = carry(cfg, &dev, &mut port, &mut frames, stop, reconnect).await;
    if matches!(end, End::Stopped) {
        if let Err(e) = dev.shutdown(&mut port).await {
            tracing::debug!(error = %e, "device shutdown");
        }
    }
    stats.retire(frames.lexer.stats());
    // A watchdog timeout means the device stopped answering polls: start it up afresh.
    let known = match &end {
        End::Lost(TrackerError::Timeout { .. }) => None,
        _ => Some(dev),
    };
    Attempt { end, had_frames: frames.flowing, log: port.take_log(), known }
}

/// Checks the device on `port` against `dev`, the session its last start-up made:
/// `Ok(Some)` to resume it, `Ok(None)` when it differs (a full start-up follows), `Err`
/// when the attempt ends here — stopped, or the port gone again while checking, in which
/// case the device may still be as it was and `dev` is kept.
async fn check_known(
    cfg: &LinkConfig,
    stats: &LinkStats,
    port: &mut Port,
    stop: &mut watch::Receiver<bool>,
    dev: Session,
) -> Result<Option<Session>, (End, Session)> {
    let checked = tokio::select! {
        r = dev.resume(cfg, port) => r,
        _ = stop.changed() => return Err((End::Stopped, dev)),
    };
    match checked {
        Ok(()) => {
            stats.resumes.fetch_add(1, Ordering::Relaxed);
            tracing::info!(port = %cfg.port, "device state as the last start-up left it; resuming");
            Ok(Some(dev))
        }
        Err(e) if e.is_disconnect() => Err((End::Lost(e), dev)),
        Err(e) => {
            tracing::info!(port = %cfg.port, reason = %e, "device state differs; full start-up");
            Ok(None)
        }
    }
}

/// The full start-up dialogue.
async fn start_up(
    cfg: &LinkConfig,
    stats: &LinkStats,
    port: &mut Port,
    stop: &mut watch::Receiver<bool>,
) -> Result<Session, End> {
    stats.startups.fetch_add(1, Ordering::Relaxed);
    tokio::select! {
        s = Session::start(cfg, port) => s.map_err(End::Lost),
        _ = stop.changed() => Err(End::Stopped),
    }
}

/// The frame side of a session: the lexer and where frames go.
struct FrameSide<'a> {
    lexer: Box<dyn Lexer>,
    checker: Checker,
    tx: &'a Sender<LinkEvent>,
    stats: &'a LinkStats,
    flowing: bool,
}

impl FrameSide<'_> {
    fn emit(&mut self, mut frame: Frame) {
        frame.received_ns = monotonic_ns();
        let implausible = self.checker.check(&mut frame);
        if implausible > 0 {
            self.stats.implausible_samples.fetch_add(implausible, Ordering::Relaxed);
        }
        self.stats.frames.fetch_add(1, Ordering::Relaxed);
        if let Err(TrySendError::Full(_)) = self.tx.try_send(LinkEvent::Frame(frame)) {
            self.stats.overflow.fetch_add(1, Ordering::Relaxed);
        }
        self.flowing = true;
    }

    fn feed(&mut self, bytes: &[u8]) -> bool {
        let mut any = false;
        for &b in bytes {
            if let Some(f) = self.lexer.push(b) {
                self.emit(f);
                any = true;
            }
        }
        self.stats.publish(self.lexer.stats());
        any
    }

    fn flush_partial(&mut self) {
        if let Some(f) = self.lexer.finish_frame() {
            self.emit(f);
        }
    }
}

/// Polls or streams until lost or stopped.
async fn carry(
    cfg: &LinkConfig,
    dev: &Session,
    port: &mut Port,
    frames: &mut FrameSide<'_>,
    stop: &mut watch::Receiver<bool>,
    reconnect: bool,
) -> End {
    if let Some(l) = port.take_log().map(|mut l| {
        l.mark();
        l
    }) {
        port.set_log(Some(l));
    }
    let period = Duration::from_secs_f64(1.0 / cfg.fps.max(0.1));
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(MissedTickBehavior::Skip);
    if cfg.mode == Mode::Stream {
        if let Err(e) = port.send(&dev.stream_start_bytes()).await {
            return End::Lost(e);
        }
    }
    let mut last_frame = Instant::now();
    let mut announced = false;
    let mut buf = [0u8; 1024];
    loop {
        let watchdog = last_frame + cfg.watchdog;
        tokio::select! {
            _ = stop.changed() => return End::Stopped,
            _ = tick.tick(), if cfg.mode == Mode::Poll => {
                frames.flush_partial();
                if let Err(e) = port.send(dev.poll_bytes()).await {
                    return End::Lost(e);
                }
            }
            r = port.read_some(&mut buf) => match r {
                Ok(n) => {
                    if frames.feed(&buf[..n]) {
                        last_frame = Instant::now();
                        if !announced {
                            announced = true;
                            frames.stats.connected.store(true, Ordering::Relaxed);
                            if reconnect {
                                frames.stats.reconnects.fetch_add(1, Ordering::Relaxed);
                            }
                            let notice = if reconnect {
                                DeviceNotice::Reconnected { port: cfg.port.clone() }
                            } else {
                                DeviceNotice::Connected { port: cfg.port.clone(), detail: dev.describe() }
                            };
                            tracing::info!(port = %cfg.port, "{}", dev.describe());
                            let _ = frames.tx.try_send(LinkEvent::Device(notice));
                        }
                    }
                }
                Err(e) => return End::Lost(e),
            },
            _ = tokio::time::sleep_until(watchdog) => {
                return End::Lost(TrackerError::Timeout { what: "a complete frame (watchdog)".into(), timeout: cfg.watchdog });
            }
        }
    }
}
