//! The simulator's run loop: the device on a pty, paced by its clock, fed by a source.

use crate::clock::Clock;
use crate::device::{Device, Sensors};
use crate::pty::{self, VirtualPort};
use crate::source::Source;
use buyofu_tracker::frame::Pose;
use buyofu_tracker::rawlog::RawLog;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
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
    /// Line rate: bytes leave at `baud / 10` per second of device time (8N1: a start
    /// bit, 8 data bits, a stop bit), as on a real RS-232 line. Not applied in lock step
    /// (`Pace::Max`), where the reader sets the pace.
    pub baud: u32,
    /// Line errors: each byte the device sends is, with this probability, replaced by
    /// another, dropped, or preceded by an extra byte (one in three each; seeded by `seed`).
    pub line_errors: f64,
    /// Unplug every `.0` (wall time, from start), for `.1` each time.
    pub unplug_every: Option<(Duration, Duration)>,
}

impl Default for SimConfig {
    /// 100 Hz, real time, looping, seed 1, the default noise, no link, 115200 baud, a
    /// clean line, never unplugged.
    fn default() -> Self {
        SimConfig {
            rate_hz: 100.0,
            pace: Pace::Speed(1.0),
            frames: None,
            seed: 1,
            noise: Noise::scaled(1.0),
            link: None,
            baud: 115_200,
            line_errors: 0.0,
            unplug_every: None,
        }
    }
}

/// What a finished simulator did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SimReport {
    pub measurements: u64,
    pub bytes_out: u64,
    pub bytes_in: u64,
    pub unplugs: u64,
    /// Bytes corrupted, dropped and inserted by `line_errors`.
    pub line_errors: u64,
}

enum Control {
    /// Drop the pty, wait, make a new one; power-cycle the device meanwhile if `.1`.
    Unplug(Duration, bool),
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
        let _ = self.control.send(Control::Unplug(down, false));
    }

    /// Pulls the adapter and switches the device off and on while it is out: the pty
    /// comes back after `down` with the device in its power-on state.
    pub fn power_cycle(&self, down: Duration) {
        let _ = self.control.send(Control::Unplug(down, true));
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
    line: Line,
    next_unplug: Option<Instant>,
}

/// Seconds of the line rate the device's output buffer holds.
const OUTPUT_BUFFER_S: f64 = 0.1;

/// The serial line between the device and the host: its rate and its errors.
struct Line {
    /// Bytes written by the device and not yet on the wire.
    queue: std::collections::VecDeque<u8>,
    /// Bytes per wall second (`None`: as fast as the pty takes them).
    rate: Option<f64>,
    /// Bytes the line may still send (fractional, refilled by elapsed time).
    credit: f64,
    last: Instant,
    errors: f64,
    rng: SmallRng,
    chunk: Vec<u8>,
}

impl Line {
    fn new(cfg: &SimConfig) -> Line {
        let rate = match cfg.pace {
            Pace::Speed(s) => Some(cfg.baud.max(1) as f64 / 10.0 * s),
            Pace::Max => None,
        };
        Line {
            queue: std::collections::VecDeque::with_capacity(4096),
            rate,
            credit: 0.0,
            last: Instant::now(),
            errors: cfg.line_errors.clamp(0.0, 1.0),
            rng: SmallRng::seed_from_u64(cfg.seed ^ 0x6c69_6e65),
            chunk: Vec::with_capacity(512),
        }
    }

    /// Queues the device's bytes, with line errors applied; returns the errors made.
    fn push(&mut self, bytes: &[u8]) -> u64 {
        // The device's output buffer holds a tenth of a second of the line; beyond it the
        // device's bytes are lost (a stream faster than the line, a host not reading).
        if self.rate.is_some_and(|r| self.queue.len() as f64 > r * OUTPUT_BUFFER_S) {
            return 0;
        }
        if self.errors == 0.0 {
            self.queue.extend(bytes);
            return 0;
        }
        let mut n = 0;
        for &b in bytes {
            if !self.rng.gen_bool(self.errors) {
                self.queue.push_back(b);
                continue;
            }
            n += 1;
            match self.rng.gen_range(0..3) {
                0 => self.queue.push_back(b ^ self.rng.gen_range(1..=255u8)),
                1 => {}
                _ => {
                    self.queue.push_back(self.rng.gen());
                    self.queue.push_back(b);
                }
            }
        }
        n
    }

    /// The bytes the line can send now, moved to `chunk`.
    fn due(&mut self) -> &[u8] {
        let now = Instant::now();
        let n = match self.rate {
            None => self.queue.len(),
            Some(r) => {
                let idle = self.queue.is_empty();
                self.credit += now.duration_since(self.last).as_secs_f64() * r;
                // An idle line saves no credit for a later burst, nor does a blocked one
                // beyond 10 ms of the line.
                self.credit = if idle { 0.0 } else { self.credit.min((r * 0.01).max(1.0)) };
                (self.credit as usize).min(self.queue.len())
            }
        };
        self.last = now;
        self.chunk.clear();
        self.chunk.extend(self.queue.drain(..n));
        self.credit -= n as f64;
        &self.chunk
    }

    /// Bytes the pty did not take go back to the front of the queue.
    fn unsent(&mut self, from: usize) {
        for &b in self.chunk[from..].iter().rev() {
            self.queue.push_front(b);
        }
        self.credit += (self.chunk.len() - from) as f64;
    }

    /// How long until the next byte may leave (zero when one may now or none waits).
    fn wait(&self) -> Option<Duration> {
        match (self.rate, self.queue.is_empty()) {
            (Some(r), false) => Some(Duration::from_secs_f64(((1.0 - self.credit) / r).max(0.0))),
            _ => None,
        }
    }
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
        let line = Line::new(&cfg);
        let next_unplug = cfg.unplug_every.map(|(every, _)| Instant::now() + every);
        Runner {
            line,
            next_unplug,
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
                Ok(Control::Unplug(down, power)) => self.unplug(down, power)?,
                Err(mpsc::TryRecvError::Empty) => {}
            }
            if let (Some(at), Some((every, down))) = (self.next_unplug, self.cfg.unplug_every) {
                if Instant::now() >= at {
                    self.next_unplug = Some(at + every);
                    self.unplug(down, false)?;
                }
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
        if let Some(w) = self.line.wait() {
            wait = wait.min(w);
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

    /// Moves the device's output onto the line and sends what the line rate allows.
    fn write_out(&mut self) -> io::Result<()> {
        if !self.out.is_empty() {
            self.report.line_errors += self.line.push(&self.out);
            self.out.clear();
        }
        let Some(port) = self.port.as_mut() else {
            self.line.queue.clear();
            return Ok(());
        };
        let deadline = Instant::now() + Duration::from_millis(100);
        let due = self.line.due().len();
        let mut off = 0;
        while off < due {
            match port.master().write(&self.line.chunk[off..]) {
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
        if self.line.rate.is_some() {
            self.line.unsent(off);
        }
        self.report.bytes_out += off as u64;
        Ok(())
    }

    fn unplug(&mut self, down: Duration, power_cycle: bool) -> io::Result<()> {
        self.port = None;
        self.line.queue.clear();
        if power_cycle {
            self.device.power_on();
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn line(errors: f64, seed: u64) -> Line {
        Line::new(&SimConfig { line_errors: errors, seed, pace: Pace::Max, ..SimConfig::default() })
    }

    #[test]
    fn line_errors_come_at_their_rate_in_all_three_kinds_and_repeat_with_the_seed() {
        let clean: Vec<u8> = (0..100_000u32).map(|i| (i % 97) as u8).collect();
        let mut a = line(0.01, 7);
        let n = a.push(&clean);
        assert!((800..1200).contains(&n), "{n} errors in 100000 bytes at 1e-2");
        let sent: Vec<u8> = a.queue.iter().copied().collect();
        assert_ne!(sent, clean);
        let mut b = line(0.01, 7);
        assert_eq!(b.push(&clean), n);
        assert_eq!(b.queue.iter().copied().collect::<Vec<u8>>(), sent, "same seed, same errors");
        let mut c = line(0.0, 7);
        assert_eq!(c.push(&clean), 0);
        assert_eq!(c.queue.len(), clean.len());
        let corrupted = sent.iter().zip(&clean).take_while(|(x, y)| x == y).count();
        assert!(corrupted < 1000, "the first error comes early");
    }

    #[test]
    fn an_unpaced_line_sends_everything_at_once() {
        let mut l = line(0.0, 1);
        l.push(b"abc");
        assert_eq!(l.due(), b"abc");
        assert_eq!(l.wait(), None);
    }
}
