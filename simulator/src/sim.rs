//! The simulator's run loop: the device on a pty, paced by its clock, fed by a source.

use crate::clock::Clock;
use crate::device::{Device, Sensors};
use crate::pty::{self, VirtualPort};
use crate::source::Source;
use buyofu_tracker::frame::Pose;
use buyofu_tracker::rawlog::RawLog;
use rand::rngs::SmallRng;
use rand::SeedableRng;
use std::io::{self, Read, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Sensor noise added to every measurement (standard deviations).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Noise {
    pub pos_m: f32,
    pub rot_rad: f32,
}

impl Noise {
    pub const NONE: Noise = Noise { pos_m: 0.0, rot_rad: 0.0 };

    /// Scales the default noise (1 mm, 0.1°) by `k`.
    pub fn scaled(k: f32) -> Noise {
        Noise { pos_m: 0.001 * k, rot_rad: 0.1f32.to_radians() * k }
    }
}

/// How fast device time runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pace {
    /// Wall clock × speed.
    Speed(f64),
    /// As fast as the reader takes: every measurement advances one device period.
    Max,
}

/// What the device measures.
pub enum Feed {
    /// Sensor poses from a motion source.
    Motion(Box<dyn Source>),
    /// A raw byte log replayed after the start-up dialogue.
    Replay(RawLog),
}

/// Simulator settings independent of the protocol.
#[derive(Clone, Debug)]
pub struct SimConfig {
    pub rate_hz: f64,
    pub pace: Pace,
    /// Stop after this many measurements (frames); loop the source otherwise.
    pub frames: Option<u64>,
    pub seed: u64,
    pub noise: Noise,
    /// Symlink to point at the pty.
    pub link: Option<PathBuf>,
}

/// What a finished simulator did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SimReport {
    pub measurements: u64,
    pub bytes_out: u64,
    pub bytes_in: u64,
    pub unplugs: u64,
}

enum Control {
    /// Drop the pty, wait, make a new one.
    Unplug(Duration),
    Stop,
}

/// A running simulator.
pub struct SimHandle {
    control: mpsc::Sender<Control>,
    thread: Option<JoinHandle<io::Result<SimReport>>>,
    path: Arc<Mutex<PathBuf>>,
    measurements: Arc<AtomicU64>,
    done: Arc<AtomicBool>,
}

impl SimHandle {
    /// The current slave path (changes on unplug).
    pub fn slave_path(&self) -> PathBuf {
        self.path.lock().map(|p| p.clone()).unwrap_or_default()
    }

    /// Measurements taken so far.
    pub fn measurements(&self) -> u64 {
        self.measurements.load(Ordering::Relaxed)
    }

    /// Whether the simulator stopped by itself (`--frames` reached).
    pub fn is_done(&self) -> bool {
        self.done.load(Ordering::Relaxed)
    }

    /// Pulls the adapter: the pty disappears for `down`, then a new one is linked.
    pub fn unplug(&self, down: Duration) {
        let _ = self.control.send(Control::Unplug(down));
    }

    /// Stops the simulator and returns its report.
    pub fn stop(mut self) -> io::Result<SimReport> {
        let _ = self.control.send(Control::Stop);
        self.join_inner()
    }

    /// Waits for the simulator to stop by itself.
    pub fn join(mut self) -> io::Result<SimReport> {
        self.join_inner()
    }

    fn join_inner(&mut self) -> io::Result<SimReport> {
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| io::Error::other("simulator thread panicked"))?,
            None => Ok(SimReport::default()),
        }
    }
}

impl Drop for SimHandle {
    fn drop(&mut self) {
        let _ = self.control.send(Control::Stop);
        let _ = self.join_inner();
    }
}

/// Starts a simulator in its own thread: the pty exists and the link points at it when
/// this returns.
pub fn spawn(cfg: SimConfig, device: Box<dyn Device>, feed: Feed) -> io::Result<SimHandle> {
    let port = VirtualPort::plug(cfg.link.as_deref())?;
    let path = Arc::new(Mutex::new(port.slave_path().to_path_buf()));
    let (control, rx) = mpsc::channel();
    let measurements = Arc::new(AtomicU64::new(0));
    let done = Arc::new(AtomicBool::new(false));
    let mut runner = Runner::new(cfg, device, feed, port, path.clone(), measurements.clone());
    let done2 = done.clone();
    let thread = std::thread::Builder::new().name("buyofu-sim".into()).spawn(move || {
        let r = runner.run(&rx);
        done2.store(true, Ordering::Relaxed);
        if let Some(link) = &runner.cfg.link {
            pty::unlink(link);
        }
        r
    })?;
    Ok(SimHandle { control, thread: Some(thread), path, measurements, done })
}

/// The device's view of the motion.
struct SimSensors {
    source: Option<Box<dyn Source>>,
    clock: Clock,
    all: Vec<Pose>,
    n: usize,
    noise: Noise,
    rng: SmallRng,
    count: Arc<AtomicU64>,
    /// How far a measurement moves lock-step time: the poll period or the stream period.
    step: Duration,
}

impl Sensors for SimSensors {
    fn time_us(&self) -> u64 {
        self.clock.now_us()
    }

    fn poses(&mut self) -> &[Pose] {
        let t = self.clock.now_us() as f64 / 1e6;
        match &mut self.source {
            Some(src) => {
                let d = src.duration();
                let t = if d > 0.0 { t % d } else { t };
                src.sample(t, &mut self.all);
            }
            None => self.all.fill(Pose::IDENTITY),
        }
        if self.noise != Noise::NONE {
            buyofu_motion::synthetic::add_noise(
                &mut self.all[..self.n],
                &mut self.rng,
                self.noise.pos_m,
                self.noise.rot_rad,
            );
        }
        self.count.fetch_add(1, Ordering::Relaxed);
        self.clock.advance(self.step);
        &self.all[..self.n]
    }
}

struct Replay {
    log: RawLog,
    next: usize,
    /// Device time at which the first data chunk is played.
    start_us: Option<u64>,
}

struct Runner {
    cfg: SimConfig,
    device: Box<dyn Device>,
    sensors: SimSensors,
    replay: Option<Replay>,
    port: Option<VirtualPort>,
    path: Arc<Mutex<PathBuf>>,
    report: SimReport,
    next_stream_us: u64,
    out: Vec<u8>,
}

impl Runner {
    fn new(
        cfg: SimConfig,
        device: Box<dyn Device>,
        feed: Feed,
        port: VirtualPort,
        path: Arc<Mutex<PathBuf>>,
        count: Arc<AtomicU64>,
    ) -> Runner {
        let clock = match cfg.pace {
            Pace::Speed(s) => Clock::timed(s),
            Pace::Max => Clock::lockstep(),
        };
        let n = device.sensors();
        let (source, replay) = match feed {
            Feed::Motion(s) => (Some(s), None),
            Feed::Replay(log) => (None, Some(Replay { log, next: 0, start_us: None })),
        };
        let all = vec![Pose::IDENTITY; source.as_ref().map_or(n, |s| s.sensors().max(n))];
        let sensors = SimSensors {
            source,
            clock,
            all,
            n,
            noise: cfg.noise,
            rng: SmallRng::seed_from_u64(cfg.seed),
            count,
            step: Duration::ZERO,
        };
        Runner {
            cfg,
            device,
            sensors,
            replay,
            port: Some(port),
            path,
            report: SimReport::default(),
            next_stream_us: 0,
            out: Vec::with_capacity(4096),
        }
    }

    fn run(&mut self, control: &mpsc::Receiver<Control>) -> io::Result<SimReport> {
        let mut buf = [0u8; 512];
        loop {
            match control.try_recv() {
                Ok(Control::Stop) | Err(mpsc::TryRecvError::Disconnected) => break,
                Ok(Control::Unplug(down)) => self.unplug(down)?,
                Err(mpsc::TryRecvError::Empty) => {}
            }
            if self.cfg.frames.is_some_and(|n| self.sensors.count.load(Ordering::Relaxed) >= n) {
                // Let the last frame reach the host before the port goes away.
                std::thread::sleep(Duration::from_millis(50));
                break;
            }
            self.set_timeout()?;
            let n = match self.port.as_mut().map(|p| p.master().read(&mut buf)) {
                Some(Ok(n)) => n,
                Some(Err(e)) if e.kind() == io::ErrorKind::TimedOut || e.kind() == io::ErrorKind::WouldBlock => 0,
                Some(Err(e)) if e.raw_os_error() == Some(libc::EIO) => {
                    std::thread::sleep(Duration::from_millis(5));
                    0
                }
                Some(Err(e)) => return Err(e),
                None => 0,
            };
            self.report.bytes_in += n as u64;
            let queries = self.device.queries_answered();
            let measured = self.sensors.count.load(Ordering::Relaxed);
            self.sensors.step = Duration::from_secs_f64(1.0 / self.cfg.rate_hz);
            self.device.on_input(&buf[..n], &mut self.sensors, &mut self.out);
            self.note_replay_start(queries, measured);
            self.stream()?;
            self.replay_due();
            self.write_out()?;
        }
        self.report.measurements = self.sensors.count.load(Ordering::Relaxed);
        Ok(self.report.clone())
    }

    /// Read timeout: short enough to meet the next streamed frame or replay chunk.
    fn set_timeout(&mut self) -> io::Result<()> {
        let mut wait = Duration::from_millis(5);
        if self.device.stream_period().is_some() {
            wait = wait.min(self.sensors.clock.wall_until(self.next_stream_us));
        }
        let wait = wait.max(Duration::from_micros(200));
        match self.port.as_mut() {
            Some(p) => p.set_read_timeout(wait),
            None => {
                std::thread::sleep(wait);
                Ok(())
            }
        }
    }

    /// In replay, the first measurement after a query starts the playback.
    fn note_replay_start(&mut self, queries_before: u64, measured_before: u64) {
        let Some(r) = &mut self.replay else { return };
        if r.start_us.is_none() && queries_before > 0 && self.sensors.count.load(Ordering::Relaxed) > measured_before {
            r.start_us = Some(self.sensors.clock.now_us());
            // The device's own records are replaced by the log from here on.
            self.out.clear();
        }
        if r.start_us.is_some() {
            self.out.clear();
        }
    }

    fn stream(&mut self) -> io::Result<()> {
        let Some(period) = self.device.stream_period() else {
            self.next_stream_us = 0;
            return Ok(());
        };
        let now = self.sensors.clock.now_us();
        if self.next_stream_us == 0 {
            self.next_stream_us = now;
        }
        let lock = self.sensors.clock.is_lockstep();
        let mut emitted = 0;
        while (lock && emitted == 0) || (!lock && self.sensors.clock.now_us() >= self.next_stream_us) {
            let measured = self.sensors.count.load(Ordering::Relaxed);
            let queries = self.device.queries_answered();
            self.sensors.step = period;
            self.device.emit_stream(&mut self.sensors, &mut self.out);
            self.note_replay_start(queries, measured);
            self.next_stream_us += period.as_micros().max(1) as u64;
            emitted += 1;
            if emitted >= 64 || self.cfg.frames.is_some_and(|n| self.sensors.count.load(Ordering::Relaxed) >= n) {
                // Far behind (a stalled reader): skip ahead instead of bursting.
                self.next_stream_us = self.next_stream_us.max(self.sensors.clock.now_us());
                break;
            }
        }
        Ok(())
    }

    /// Appends every replay chunk whose recorded time has come.
    fn replay_due(&mut self) {
        let Some(r) = &mut self.replay else { return };
        let Some(start) = r.start_us else { return };
        let data = r.log.data_chunks();
        if data.is_empty() {
            return;
        }
        let t0 = data[0].0;
        let elapsed = self.sensors.clock.now_us().saturating_sub(start);
        let lock = self.sensors.clock.is_lockstep();
        while r.next < data.len() && (lock || data[r.next].0 - t0 <= elapsed) {
            self.out.extend_from_slice(&data[r.next].1);
            r.next += 1;
            if lock {
                break;
            }
        }
        if r.next >= data.len() {
            // Loop the recording.
            r.next = 0;
            r.start_us = Some(self.sensors.clock.now_us() + 1);
        }
    }

    fn write_out(&mut self) -> io::Result<()> {
        if self.out.is_empty() {
            return Ok(());
        }
        let Some(port) = self.port.as_mut() else {
            self.out.clear();
            return Ok(());
        };
        let deadline = Instant::now() + Duration::from_millis(100);
        let mut off = 0;
        while off < self.out.len() {
            match port.master().write(&self.out[off..]) {
                Ok(n) => off += n,
                Err(e)
                    if e.kind() == io::ErrorKind::TimedOut
                        || e.kind() == io::ErrorKind::WouldBlock
                        || e.kind() == io::ErrorKind::Interrupted =>
                {
                    if Instant::now() > deadline {
                        // The host stopped reading: a real device's bytes would be lost too.
                        break;
                    }
                }
                Err(e) => return Err(e),
            }
        }
        self.report.bytes_out += off as u64;
        self.out.clear();
        Ok(())
    }

    fn unplug(&mut self, down: Duration) -> io::Result<()> {
        self.port = None;
        if let Some(link) = &self.cfg.link {
            pty::unlink(link);
        }
        self.report.unplugs += 1;
        std::thread::sleep(down);
        let port = VirtualPort::plug(self.cfg.link.as_deref())?;
        if let Ok(mut p) = self.path.lock() {
            *p = port.slave_path().to_path_buf();
        }
        self.port = Some(port);
        Ok(())
    }
}
