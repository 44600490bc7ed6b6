//! The pipeline thread: frames in from the link, takes, calibration, marks, raw-first
//! storage, and events out to watchers.
//!
//! It owns everything that changes with each frame. Frames arrive through the link's
//! bounded crossbeam channel; commands from the control socket through another, each with
//! a channel for its reply. Events go out through a tokio broadcast channel, whose `send`
//! never waits: a watcher that falls behind loses the oldest events, capture never waits
//! for a client. Between takes frames are watched, not stored; during a take every frame is
//! stored raw first ([`LiveTake`]).

use super::actors::{ActorBook, ActorEntry};
use super::config::Config;
use super::event::{CaptureHandle, Cmd, Event, LiveFrame, Op, Shared};
use super::json;
use super::live::LiveTake;
use super::protocol::{CmdResult, Code, ProtoError, Reply};
use crate::fields;
use crate::frame::{Frame, MAX_SENSORS};
use crate::link::{DeviceNotice, LinkEvent, LinkStats};
use crate::part::Part;
use crate::pipeline::PipelineConfig;
use crate::site::SiteMap;
use crate::standardize::{Calibration, StandardModel, Standardizer, StdFrame};
use crate::store::{MotionRecord, Store, TakeId, TakeSource};
use crate::time::{rfc3339_ms, utc_now_ms};
use crossbeam_channel::{Receiver, Sender};
use serde_json::Value;
use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::sync::{Arc, RwLock};
use std::time::{Duration, Instant};
use tokio::sync::broadcast;

/// Everything the pipeline thread starts with.
pub struct CaptureSetup {
    pub config: Config,
    pub store: Store,
    pub model: StandardModel,
    pub sites: SiteMap,
    /// The pipeline settings (n and m change with `rekey`).
    pub pipeline: Arc<RwLock<PipelineConfig>>,
    pub events: broadcast::Sender<Event>,
    pub link: Arc<LinkStats>,
    /// The search index, told of every motion stored (it never makes capture wait).
    pub catalog: Arc<super::catalog::Catalog>,
}

/// Starts the pipeline thread on the link's frames.
pub fn spawn(
    setup: CaptureSetup,
    frames: Receiver<LinkEvent>,
) -> std::io::Result<(CaptureHandle, std::thread::JoinHandle<()>)> {
    let (tx, cmds) = crossbeam_channel::bounded(64);
    let shared = Arc::new(Shared::default());
    let handle = CaptureHandle { tx, shared: shared.clone() };
    let actors = ActorBook::load(&setup.config.daemon.db);
    let window = (setup.config.capture.calibration_s * setup.config.tracker.fps).round().max(2.0) as usize;
    let mut c = Capture {
        flush: setup.config.flush_interval(),
        window,
        setup,
        shared,
        take: None,
        actors,
        calibrating: None,
        idle_std: None,
        scratch: StdFrame::default(),
        rekeying: false,
        rate: (0, 0),
        frames_seen: 0,
        connected: false,
        out: Vec::with_capacity(16),
        started: Instant::now(),
        last_error: None,
    };
    let thread = std::thread::Builder::new().name("buyofud-capture".into()).spawn(move || c.run(frames, cmds))?;
    Ok((handle, thread))
}

/// A pending `calibrate`.
struct Calibrating {
    actor: String,
    uid: Option<u32>,
    since_ms: i64,
    deadline: Instant,
    window: VecDeque<Frame>,
    reply: Sender<CmdResult>,
    /// Why the latest full window was not taken.
    why_not: String,
}

struct Capture {
    setup: CaptureSetup,
    shared: Arc<Shared>,
    flush: Duration,
    /// Frames in a calibration stretch.
    window: usize,
    take: Option<LiveTake>,
    actors: ActorBook,
    calibrating: Option<Calibrating>,
    /// Standardizes frames between takes: the actor last calibrated or recorded.
    idle_std: Option<(String, Standardizer)>,
    scratch: StdFrame,
    rekeying: bool,
    /// Start of the rate window (monotonic ns) and frames in it.
    rate: (u64, u64),
    frames_seen: u64,
    connected: bool,
    out: Vec<MotionRecord>,
    started: Instant,
    last_error: Option<String>,
}

impl Capture {
    fn run(&mut self, frames: Receiver<LinkEvent>, cmds: Receiver<Cmd>) {
        let mut frames = Some(frames);
        let never = crossbeam_channel::never();
        loop {
            let rx = frames.as_ref().unwrap_or(&never);
            crossbeam_channel::select! {
                recv(rx) -> ev => match ev {
                    Ok(LinkEvent::Frame(f)) => self.frame(f),
                    Ok(LinkEvent::Device(n)) => self.device(n),
                    Err(_) => {
                        tracing::warn!("the link has ended: no more frames");
                        frames = None;
                    }
                },
                recv(cmds) -> cmd => match cmd {
                    Ok(Cmd { op: Op::Shutdown, reply }) => {
                        let r = self.stop_take("shutdown");
                        let _ = reply.send(r.map(|f| Reply::ack("shutdown", f)));
                        break;
                    }
                    Ok(Cmd { op, reply }) => {
                        if let Some(r) = self.command(op, &reply) {
                            let _ = reply.send(r);
                        }
                    }
                    Err(_) => {
                        // Every handle is gone: the daemon is stopping.
                        let _ = self.stop_take("shutdown");
                        break;
                    }
                },
                default(Duration::from_millis(50)) => {}
            }
            self.tick();
        }
        self.shared.open_take.store(0, Ordering::Release);
    }

    fn publish(&self, ev: Event) {
        if self.setup.events.receiver_count() > 0 {
            let _ = self.setup.events.send(ev);
        }
    }

    fn publish_motions(&mut self) {
        self.setup.catalog.committed(&self.out);
        for m in self.out.drain(..) {
            if self.setup.events.receiver_count() > 0 {
                let _ = self.setup.events.send(Event::Motion(Arc::new(m)));
            }
        }
    }

    fn fault(&mut self, what: &str, e: impl std::fmt::Display) {
        let msg = format!("{what}: {e}");
        tracing::error!("{msg}");
        self.last_error = Some(msg);
    }

    fn frame(&mut self, f: Frame) {
        self.frames_seen += 1;
        self.measure_rate(f.received_ns);
        let ms = utc_now_ms();
        let mut at = None;
        let mut std = None;
        if let Some(t) = &mut self.take {
            match t.push(&f, &mut self.out) {
                Ok(seq) => at = Some((t.id, seq)),
                Err(e) => {
                    let id = t.id;
                    self.fault(&format!("take {id}: storing a frame"), e);
                }
            }
            if let Some(t) = &self.take {
                std = t.last_standardized().copied();
            }
        }
        if std.is_none() {
            if let Some((_, s)) = &mut self.idle_std {
                s.standardize(&f, &mut self.scratch);
                std = Some(self.scratch);
            }
        }
        let live = LiveFrame { take: at, ms, frame: f, std };
        if let Ok(mut l) = self.shared.latest.try_lock() {
            *l = Some(live);
        }
        self.publish(Event::Frame(live));
        self.publish_motions();
        if self.calibrating.is_some() {
            self.calibration_frame(&f);
        }
    }

    fn measure_rate(&mut self, ns: u64) {
        let (start, n) = self.rate;
        if start == 0 || ns < start {
            self.rate = (ns, 0);
        } else if ns - start >= 1_000_000_000 {
            let rate = n as f64 / ((ns - start) as f64 / 1e9);
            self.shared.rate_milli.store((rate * 1000.0).round() as u64, Ordering::Relaxed);
            self.rate = (ns, 0);
        }
        self.rate.1 += 1;
        self.shared.last_frame_ns.store(ns, Ordering::Relaxed);
    }

    fn device(&mut self, notice: DeviceNotice) {
        let store = self.setup.store.clone();
        match &notice {
            DeviceNotice::Connected { .. } => self.connected = true,
            DeviceNotice::Lost { .. } => {
                self.connected = false;
                if let Some(t) = &mut self.take {
                    t.lost();
                }
            }
            DeviceNotice::Reconnected { .. } => {
                self.connected = true;
                if let Some(t) = &mut self.take {
                    match t.reconnected(&store) {
                        Ok(Some((after, ms))) => tracing::info!("take {}: gap of {ms} ms after frame {after}", t.id),
                        Ok(None) => {}
                        Err(e) => {
                            let id = t.id;
                            self.fault(&format!("take {id}: recording a gap"), e);
                        }
                    }
                }
            }
        }
        self.publish(Event::Device { notice, ms: utc_now_ms() });
    }

    /// Periodic work: the 200 ms flush, the calibration deadline.
    fn tick(&mut self) {
        if let Some(t) = &mut self.take {
            if let Err(e) = t.maybe_flush(self.flush, &mut self.out) {
                let id = t.id;
                self.fault(&format!("take {id}: flushing frames"), e);
            }
        }
        self.publish_motions();
        if let Some(c) = &self.calibrating {
            if Instant::now() >= c.deadline {
                let c = self.calibrating.take().expect("checked");
                let why = if c.why_not.is_empty() { "no frames came".to_string() } else { c.why_not };
                let _ = c.reply.send(Err(ProtoError::new(
                    Code::Timeout,
                    format!(
                        "calibrate {}: no still stretch of {} s within {} s (last: {why}); stand still, arms down, and try again",
                        c.actor, self.setup.config.capture.calibration_s, self.setup.config.capture.calibration_timeout_s
                    ),
                )));
            }
        }
    }

    /// Runs a command; `None` when the reply comes later (calibrate).
    fn command(&mut self, op: Op, reply: &Sender<CmdResult>) -> Option<CmdResult> {
        Some(match op {
            Op::TakeStart { actor, label, uid } => self.take_start(actor, label, uid),
            Op::TakeStop => match self.take {
                None => Err(ProtoError::new(Code::NoOpenTake, "take.stop: no take is open")),
                Some(_) => self.stop_take("take.stop").map(|f| Reply::ack("take.stop", f)),
            },
            Op::Discard { take } => self.discard(take),
            Op::Mark { part } => self.mark(part),
            Op::NameRange { take, part, from, to, name, uid } => self.name_range(take, part, from, to, &name, uid),
            Op::Calibrate { actor, uid } => return self.calibrate(actor, uid, reply.clone()),
            Op::Status => Ok(self.status()),
            Op::Flush => self.flush(),
            Op::BeginRekey => {
                if let Some(t) = &self.take {
                    Err(ProtoError::new(Code::TakeOpen, format!("rekey: take {} is open; stop it first", t.id)))
                } else if self.rekeying {
                    Err(ProtoError::new(Code::Busy, "rekey: a re-keying is already running"))
                } else {
                    self.rekeying = true;
                    Ok(Reply::ack("rekey", Default::default()))
                }
            }
            Op::EndRekey { params } => {
                self.rekeying = false;
                if let Some(p) = params {
                    if let Ok(mut cfg) = self.setup.pipeline.write() {
                        cfg.n = p.n;
                        cfg.m = p.m;
                    }
                }
                Ok(Reply::ack("rekey", Default::default()))
            }
            Op::Shutdown => unreachable!("handled by run"),
        })
    }

    fn take_start(&mut self, actor: String, label: Option<String>, uid: Option<u32>) -> CmdResult {
        if let Some(t) = &self.take {
            return Err(ProtoError::new(
                Code::TakeOpen,
                format!("take.start: take {} (actor {}) is open; take.stop it first", t.id, t.actor),
            ));
        }
        if self.rekeying {
            return Err(ProtoError::new(Code::Busy, "take.start: re-keying is running; try again when it is done"));
        }
        let cal = self.actors.get(&actor).map(|e| e.calibration);
        let source = TakeSource::Live { port: self.setup.config.tracker.port.clone() };
        let store = self.setup.store.clone();
        let id = store
            .begin_take(&actor, label.as_deref(), source, cal, &self.setup.sites, uid)
            .map_err(ProtoError::internal)?;
        let rec = store.take(id).map_err(ProtoError::internal)?.ok_or_else(|| ProtoError::internal("take vanished"))?;
        let cfg = self.pipeline_cfg();
        let live = match LiveTake::new(&store, &rec, &cfg, &self.setup.model) {
            Ok(l) => l,
            Err(e) => {
                // Nothing was recorded: throw the empty take away rather than leave it open.
                let _ = store.discard_take(id);
                return Err(ProtoError::from(e));
            }
        };
        if let Some(c) = cal {
            self.idle_std = Some((actor.clone(), self.standardizer(c)));
        }
        self.shared.open_take.store(id.0, Ordering::Release);
        let connected = self.connected;
        self.take = Some(live);
        tracing::info!("take {id} started: actor {actor}, uid {uid:?}, calibrated {}", cal.is_some());
        let mut f = fields! {
            "take" => id.0,
            "actor" => actor,
            "label" => label,
            "started" => rfc3339_ms(rec.started_ms),
            "calibrated" => cal.is_some(),
            "connected" => connected,
        };
        if cal.is_none() {
            f.insert("warning".into(), Value::String(uncalibrated_warning(&actor)));
        }
        if !connected {
            f.insert(
                "device".into(),
                Value::String("the tracker is not connected: frames are stored when it comes".into()),
            );
        }
        Ok(Reply::ack("take.start", f))
    }

    fn pipeline_cfg(&self) -> PipelineConfig {
        let mut cfg = self.setup.pipeline.read().map(|c| c.clone()).unwrap_or_default();
        cfg.fps = self.setup.config.tracker.fps as f32;
        cfg
    }

    fn standardizer(&self, cal: Calibration) -> Standardizer {
        Standardizer::new(&self.setup.model, cal, &self.setup.sites, self.pipeline_cfg().upper_frame)
    }

    /// Closes the open take (if any); its final fields.
    fn stop_take(&mut self, why: &str) -> Result<serde_json::Map<String, Value>, ProtoError> {
        let Some(t) = self.take.take() else { return Ok(fields! { "take" => Value::Null }) };
        self.shared.open_take.store(0, Ordering::Release);
        let id = t.id;
        let motions = t.motions;
        let store = self.setup.store.clone();
        let rec = t.finish(&store, &mut self.out);
        self.publish_motions();
        let rec = rec.map_err(|e| {
            self.fault(&format!("take {id}: closing"), &e);
            ProtoError::from(e)
        })?;
        if let Some(c) = rec.calibration {
            self.idle_std = Some((rec.actor.clone(), self.standardizer(c)));
        }
        let motions = store.motions_of_take(id).map(|m| m.len() as u64).unwrap_or(motions);
        tracing::info!("take {id} closed ({why}): {} frames, {motions} basic motions", rec.frames);
        Ok(fields! {
            "take" => id.0,
            "state" => rec.state.name(),
            "frames" => rec.frames,
            "motions" => motions,
            "gaps" => rec.gaps.len(),
            "stopped" => rec.stopped_ms.map(rfc3339_ms),
        })
    }

    fn discard(&mut self, take: TakeId) -> CmdResult {
        let store = self.setup.store.clone();
        if self.take.as_ref().is_some_and(|t| t.id == take) {
            self.take = None;
            self.shared.open_take.store(0, Ordering::Release);
        }
        // The store seals the writer (writing its frames) before marking the take.
        let rec = store.discard_take(take).map_err(ProtoError::from)?;
        tracing::info!("take {take} discarded ({} frames kept until purged)", rec.frames);
        Ok(Reply::ack(
            "take.discard",
            fields! { "take" => take.0, "state" => rec.state.name(), "frames" => rec.frames },
        ))
    }

    fn mark(&mut self, part: Option<Part>) -> CmdResult {
        let Some(t) = &mut self.take else {
            return Err(ProtoError::new(Code::NoOpenTake, "mark: no take is open (take.start first)"));
        };
        if !t.cutting() {
            return Err(ProtoError::new(
                Code::NotCalibrated,
                format!("mark: take {}: {}", t.id, uncalibrated_warning(&t.actor)),
            ));
        }
        let before = self.out.len();
        let at = t.mark(part, &mut self.out).map_err(ProtoError::from)?;
        let ids: Vec<u64> = self.out[before..].iter().map(|m| m.id.0).collect();
        let take = t.id;
        self.publish_motions();
        match at {
            None => Err(ProtoError::new(Code::BadState, "mark: no frame has arrived in this take yet")),
            Some(at) => Ok(Reply::ack(
                "mark",
                fields! { "take" => take.0, "seq" => at, "part" => part.map(|p| p.name()), "motions" => ids },
            )),
        }
    }

    fn name_range(
        &mut self,
        take: TakeId,
        part: Option<Part>,
        from: u64,
        to: u64,
        name: &str,
        uid: Option<u32>,
    ) -> CmdResult {
        if let Some(t) = self.take.as_mut().filter(|t| t.id == take) {
            if to > t.next_seq() {
                // Frames still to come: the pipeline cuts the range when its last arrives.
                let Some(cut_from) = t.cut_from() else {
                    return Err(ProtoError::new(
                        Code::NotCalibrated,
                        format!("name: take {take}: {}", uncalibrated_warning(&t.actor)),
                    ));
                };
                if from < cut_from {
                    return Err(ProtoError::new(
                        Code::NotCalibrated,
                        format!(
                            "name: take {take} was calibrated at frame {cut_from}; frames {from}..{to} start before it and reach \
                             frames still to come: name them after the take ends"
                        ),
                    ));
                }
                t.supply(part, from, to, name, uid);
                return Ok(Reply::ack(
                    "name",
                    fields! {
                        "take" => take.0, "part" => part.map(|p| p.name()), "frames" => [from, to], "name" => name,
                        "pending" => true, "motions" => Vec::<u64>::new(),
                    },
                ));
            }
            // Every frame is here: write them; the handler cuts from the stored frames (off
            // this thread: a long range takes a while to read).
            t.flush(&mut self.out).map_err(ProtoError::from)?;
            self.publish_motions();
        }
        Ok(Reply::new(FLUSHED, Default::default()))
    }

    fn calibrate(&mut self, actor: String, uid: Option<u32>, reply: Sender<CmdResult>) -> Option<CmdResult> {
        if let Some(c) = &self.calibrating {
            return Some(Err(ProtoError::new(
                Code::Busy,
                format!("calibrate: actor {} is being calibrated; wait for it to finish", c.actor),
            )));
        }
        let timeout = Duration::from_secs_f64(self.setup.config.capture.calibration_timeout_s);
        tracing::info!("calibrating actor {actor}: waiting for a still stretch");
        self.calibrating = Some(Calibrating {
            actor,
            uid,
            since_ms: utc_now_ms(),
            deadline: Instant::now() + timeout,
            window: VecDeque::with_capacity(self.window + 1),
            reply,
            why_not: String::new(),
        });
        None
    }

    fn calibration_frame(&mut self, f: &Frame) {
        let Some(c) = &mut self.calibrating else { return };
        c.window.push_back(*f);
        while c.window.len() > self.window {
            c.window.pop_front();
        }
        if c.window.len() < self.window {
            return;
        }
        let cc = &self.setup.config.capture;
        if let Err(why) = still(c.window.make_contiguous(), cc.still_position_m, cc.still_angle_deg, &self.setup.sites)
        {
            c.why_not = why;
            return;
        }
        let cal = match Calibration::from_frames(c.window.make_contiguous(), &self.setup.sites) {
            Ok(cal) => cal,
            Err(e) => {
                c.why_not = format!("still, but not a reference pose: {e}");
                return;
            }
        };
        let c = self.calibrating.take().expect("checked");
        let ms = utc_now_ms();
        let result = self.calibrated(&c.actor, cal, c.uid, ms).map(|mut f| {
            f.insert("since".into(), Value::String(rfc3339_ms(c.since_ms)));
            Reply::ack("calibrate", f)
        });
        let _ = c.reply.send(result);
    }

    /// Records a new calibration; the open take of the same actor starts cutting if it
    /// could not yet.
    fn calibrated(
        &mut self,
        actor: &str,
        cal: Calibration,
        uid: Option<u32>,
        ms: i64,
    ) -> Result<serde_json::Map<String, Value>, ProtoError> {
        self.actors
            .set(actor, ActorEntry { calibration: cal, ms, uid })
            .map_err(|e| ProtoError::internal(format!("writing the actors' calibrations: {e}")))?;
        self.idle_std = Some((actor.to_string(), self.standardizer(cal)));
        tracing::info!("actor {actor} calibrated");
        let mut f = fields! {
            "actor" => actor,
            "calibrated" => rfc3339_ms(ms),
            "calibration" => json::calibration(&cal),
        };
        let cfg = self.pipeline_cfg();
        let store = self.setup.store.clone();
        if let Some(t) = self.take.as_mut().filter(|t| t.actor == actor && !t.cutting()) {
            store.set_calibration(t.id, cal).map_err(ProtoError::internal)?;
            t.start_cutting(cal, &cfg, &self.setup.model).map_err(ProtoError::from)?;
            f.insert("take".into(), Value::from(t.id.0));
            f.insert("cutting_from".into(), Value::from(t.next_seq()));
        }
        Ok(f)
    }

    fn flush(&mut self) -> CmdResult {
        let store = self.setup.store.clone();
        let mut f = fields! { "take" => Value::Null, "frames" => 0 };
        if let Some(t) = &mut self.take {
            t.flush(&mut self.out).map_err(ProtoError::from)?;
            f = fields! { "take" => t.id.0, "frames" => t.next_seq() };
        }
        store.flush().map_err(ProtoError::internal)?;
        self.publish_motions();
        Ok(Reply::ack("flush", f))
    }

    fn status(&self) -> Reply {
        let cfg = &self.setup.config;
        let snap = self.setup.link.snapshot();
        let take = self.take.as_ref().map(|t| {
            let mut o = fields! {
                "id" => t.id.0,
                "actor" => t.actor,
                "label" => t.label,
                "uid" => t.uid,
                "started" => rfc3339_ms(t.started_ms),
                "frames" => t.next_seq(),
                "motions" => t.motions,
                "gaps" => t.gaps,
                "calibrated" => t.cutting(),
                "cutting_from" => t.cut_from(),
            };
            if !t.cutting() {
                o.insert("warning".into(), Value::String(uncalibrated_warning(&t.actor)));
            }
            Value::Object(o)
        });
        let calibrating = self
            .calibrating
            .as_ref()
            .map(|c| serde_json::json!({"actor": c.actor, "since": rfc3339_ms(c.since_ms), "last": c.why_not}));
        let actors: Vec<Value> = self
            .actors
            .iter()
            .map(|(a, e)| serde_json::json!({"actor": a, "calibrated": rfc3339_ms(e.ms), "uid": e.uid}))
            .collect();
        let pipeline = self.pipeline_cfg();
        Reply::new(
            "STATUS",
            fields! {
                "device" => serde_json::json!({
                    "protocol": cfg.tracker.protocol.name(),
                    "port": cfg.tracker.port,
                    "connected": snap.connected,
                    "frame_rate": round3(self.shared.frame_rate()),
                }),
                "take" => take,
                "calibrating" => calibrating,
                "actors" => actors,
                "rekeying" => self.rekeying,
                "frames_seen" => self.frames_seen,
                "watchers" => self.setup.events.receiver_count(),
                "params" => serde_json::json!({"n": pipeline.n, "m": pipeline.m}),
                "boundaries" => pipeline.boundaries,
                "db" => cfg.daemon.db.display().to_string(),
                "uptime_s" => self.started.elapsed().as_secs(),
                "last_error" => self.last_error,
            },
        )
    }
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// The pipeline thread's answer to [`Op::NameRange`] when every frame of the range is
/// stored: the caller cuts the range from the stored frames.
pub const FLUSHED: &str = "FLUSHED";

/// What the ACK of `take.start` and `status` say of a take whose actor is not calibrated.
pub fn uncalibrated_warning(actor: &str) -> String {
    format!(
        "actor {actor} is not calibrated: raw frames are stored, no basic motions are cut until \
         {{\"cmd\":\"calibrate\",\"actor\":\"{actor}\"}} succeeds"
    )
}

/// Whether every sensor is valid and still over `frames`; else why not.
fn still(frames: &[Frame], max_dist: f32, max_angle_deg: f32, sites: &SiteMap) -> Result<(), String> {
    let n = frames.first().map_or(0, |f| f.len()).min(MAX_SENSORS);
    let name = |i: usize| sites.site(i).map_or_else(|| format!("sensor {i}"), |s| s.name().to_string());
    let max_angle = max_angle_deg.to_radians();
    for i in 0..n {
        let mut mean = glam::Vec3::ZERO;
        for f in frames {
            let s = f.samples().get(i).filter(|s| s.valid).ok_or_else(|| format!("{} has no valid sample", name(i)))?;
            mean += s.pose.pos;
        }
        mean /= frames.len() as f32;
        let first = frames[0].samples()[i].pose.rot;
        for f in frames {
            let s = &f.samples()[i];
            let d = s.pose.pos.distance(mean);
            if d > max_dist {
                return Err(format!("{} moved {:.1} cm", name(i), d * 100.0));
            }
            let q = first.inverse() * s.pose.rot;
            let angle = 2.0 * glam::Vec3::new(q.x, q.y, q.z).length().atan2(q.w.abs());
            if angle > max_angle {
                return Err(format!("{} turned {:.1}°", name(i), angle.to_degrees()));
            }
        }
    }
    if n == 0 {
        return Err("the frames have no sensors".into());
    }
    Ok(())
}
