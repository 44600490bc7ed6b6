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
use super::calibration::{Calibrating, Stillness};
use super::config::Config;
use super::event::{
    Answer, Calibrated, CalibratingStatus, CaptureHandle, Cmd, Done, Event, LiveFrame, Op, Publisher, Shared, Status,
    TakeStarted, TakeStatus, TakeStopped,
};
use super::live::LiveTake;
use super::meter::Meter;
use super::protocol::{Code, ProtoError};
use super::supervise::Reporter;
use crate::escape::escaped;
use crate::frame::Frame;
use crate::link::{DeviceNotice, LinkEvent, LinkStats};
use crate::part::Part;
use crate::pipeline::PipelineConfig;
use crate::site::SiteMap;
use crate::standardize::{Calibration, StandardModel, Standardizer, StdFrame};
use crate::store::{MotionRecord, Store, TakeId, TakeSource};
use crate::time::utc_now_ms;
use crossbeam_channel::{Receiver, Sender};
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
    /// Told when the pipeline thread ends, or when the link does (its channel closes).
    pub supervisor: Reporter,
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
    let cc = &setup.config.capture;
    let still = Stillness {
        seconds: cc.calibration_s,
        frames: (cc.calibration_s * setup.config.tracker.fps).round().max(2.0) as usize,
        position_m: cc.still_position_m,
        angle_deg: cc.still_angle_deg,
    };
    let publisher = Publisher::new(setup.events.clone(), setup.catalog.clone());
    let mut c = Capture {
        publisher,
        flush: setup.config.flush_interval(),
        still,
        setup,
        shared,
        take: None,
        actors,
        calibrating: None,
        idle_std: None,
        scratch: StdFrame::default(),
        rekeying: false,
        meter: Meter::default(),
        out: Vec::with_capacity(16),
    };
    let supervisor = c.setup.supervisor.clone();
    let thread =
        super::supervise::thread("buyofud-capture", "pipeline thread", supervisor, move || c.run(frames, cmds))?;
    Ok((handle, thread))
}

struct Capture {
    setup: CaptureSetup,
    publisher: Publisher,
    shared: Arc<Shared>,
    flush: Duration,
    still: Stillness,
    take: Option<LiveTake>,
    actors: ActorBook,
    calibrating: Option<Calibrating>,
    /// Standardizes frames between takes: the actor last calibrated or recorded.
    idle_std: Option<(String, Standardizer)>,
    scratch: StdFrame,
    rekeying: bool,
    meter: Meter,
    /// Motions stored since the last publication: [`Capture::publish_motions`] is their
    /// one way out.
    out: Vec<MotionRecord>,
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
                        // The link task ended (it owns the sending side): no more frames.
                        self.setup.supervisor.report("link", "ended (the pipeline's frame channel closed)");
                        frames = None;
                    }
                },
                recv(cmds) -> cmd => match cmd {
                    Ok(Cmd { op: Op::Shutdown, reply }) => {
                        let r = self.stop_take("shutdown");
                        let _ = reply.send(r.map(Done::TakeStopped));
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
        self.publisher.motions(&mut self.out);
    }

    fn fault(&mut self, what: &str, e: impl std::fmt::Display) {
        self.meter.fault(what, e);
    }

    fn frame(&mut self, f: Frame) {
        self.meter.frame(f.received_ns, &self.shared);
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

    fn device(&mut self, notice: DeviceNotice) {
        let store = self.setup.store.clone();
        match &notice {
            DeviceNotice::Connected { .. } => self.meter.connected = true,
            DeviceNotice::Lost { .. } => {
                self.meter.connected = false;
                if let Some(t) = &mut self.take {
                    t.lost();
                }
            }
            DeviceNotice::Reconnected { .. } => {
                self.meter.connected = true;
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
        if self.calibrating.as_ref().is_some_and(|c| c.expired(Instant::now())) {
            if let Some(c) = self.calibrating.take() {
                let _ = c.reply.send(Err(c.timeout_error(self.setup.config.capture.calibration_timeout_s)));
            }
        }
    }

    /// Runs a command; `None` when the reply comes later (calibrate).
    fn command(&mut self, op: Op, reply: &Sender<Answer>) -> Option<Answer> {
        Some(match op {
            Op::TakeStart { actor, label, uid } => self.take_start(actor, label, uid),
            Op::TakeStop => match self.take {
                None => Err(ProtoError::new(Code::NoOpenTake, "take.stop: no take is open")),
                Some(_) => self.stop_take("take.stop").map(Done::TakeStopped),
            },
            Op::Discard { take } => self.discard(take),
            Op::Mark { part } => self.mark(part),
            Op::NameRange { take, part, from, to, name, uid } => self.name_range(take, part, from, to, &name, uid),
            Op::Calibrate { actor, uid } => return self.calibrate(actor, uid, reply.clone()),
            Op::Status => Ok(Done::Status(Box::new(self.status()))),
            Op::Flush => self.flush(),
            Op::BeginRekey => {
                if let Some(t) = &self.take {
                    Err(ProtoError::new(Code::TakeOpen, format!("rekey: take {} is open; stop it first", t.id)))
                } else if self.rekeying {
                    Err(ProtoError::new(Code::Busy, "rekey: a re-keying is already running"))
                } else {
                    self.rekeying = true;
                    Ok(Done::Ack)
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
                Ok(Done::Ack)
            }
            Op::Shutdown => unreachable!("handled by run"),
        })
    }

    fn take_start(&mut self, actor: String, label: Option<String>, uid: Option<u32>) -> Answer {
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
        self.take = Some(live);
        tracing::info!("take {id} started: actor {}, uid {uid:?}, calibrated {}", escaped(&actor), cal.is_some());
        let (calibrated, connected) = (cal.is_some(), self.meter.connected);
        Ok(Done::TakeStarted(TakeStarted { take: id, actor, label, started_ms: rec.started_ms, calibrated, connected }))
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
    fn stop_take(&mut self, why: &str) -> Result<Option<TakeStopped>, ProtoError> {
        let Some(t) = self.take.take() else { return Ok(None) };
        self.shared.open_take.store(0, Ordering::Release);
        let id = t.id;
        let motions = t.motions;
        let unnamed = t.names_without_frames();
        for (from, to, name) in &unnamed {
            tracing::warn!("take {id} ends before frames {from}..{to} named \"{}\": not stored", escaped(name));
        }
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
        Ok(Some(TakeStopped {
            take: id,
            state: rec.state,
            frames: rec.frames,
            motions,
            gaps: rec.gaps.len(),
            stopped_ms: rec.stopped_ms,
            unnamed,
        }))
    }

    fn discard(&mut self, take: TakeId) -> Answer {
        let store = self.setup.store.clone();
        if self.take.as_ref().is_some_and(|t| t.id == take) {
            self.take = None;
            self.shared.open_take.store(0, Ordering::Release);
        }
        // The store seals the writer (writing its frames) before marking the take.
        let rec = store.discard_take(take).map_err(ProtoError::from)?;
        tracing::info!("take {take} discarded ({} frames kept until purged)", rec.frames);
        Ok(Done::Discarded { take, state: rec.state, frames: rec.frames })
    }

    fn mark(&mut self, part: Option<Part>) -> Answer {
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
        let motions = self.out[before..].iter().map(|m| m.id).collect();
        let take = t.id;
        self.publish_motions();
        match at {
            None => Err(ProtoError::new(Code::BadState, "mark: no frame has arrived in this take yet")),
            Some(seq) => Ok(Done::Marked { take, seq, part, motions }),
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
    ) -> Answer {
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
                // Refused now rather than acknowledged and dropped when its last frame comes.
                let history = t.history_frames().unwrap_or(u64::MAX);
                if to - from > history {
                    let fps = self.setup.config.tracker.fps;
                    return Err(ProtoError::new(
                        Code::BeyondHistory,
                        format!(
                            "name: frames {from}..{to} of take {take} ({:.1} s) are more than the live history \
                             keeps ({history} frames, {:.1} s: pipeline.history_s) and reach frames still to come: \
                             name them again once frame {} has come (or after take.stop), and they are cut from \
                             the stored frames",
                            (to - from) as f64 / fps,
                            history as f64 / fps,
                            to - 1
                        ),
                    ));
                }
                let max = self.setup.config.capture.max_pending_names;
                if t.pending_names() >= max {
                    return Err(ProtoError::new(
                        Code::TooManyPending,
                        format!(
                            "name: {max} named ranges of take {take} already wait for their frames \
                             (capture.max_pending_names): name frames {from}..{to} once they have come"
                        ),
                    ));
                }
                t.supply(part, from, to, name, uid);
                return Ok(Done::NamePending { take, part, from, to, name: name.to_string() });
            }
            // Every frame is here: write them; the handler cuts from the stored frames (off
            // this thread: a long range takes a while to read).
            t.flush(&mut self.out).map_err(ProtoError::from)?;
            self.publish_motions();
        }
        Ok(Done::RangeStored)
    }

    fn calibrate(&mut self, actor: String, uid: Option<u32>, reply: Sender<Answer>) -> Option<Answer> {
        if let Some(c) = &self.calibrating {
            return Some(Err(ProtoError::new(
                Code::Busy,
                format!("calibrate: actor {} is being calibrated; wait for it to finish", c.actor),
            )));
        }
        let timeout = Duration::from_secs_f64(self.setup.config.capture.calibration_timeout_s);
        tracing::info!("calibrating actor {}: waiting for a still stretch", escaped(&actor));
        self.calibrating = Some(Calibrating::new(actor, uid, self.still, timeout, reply));
        None
    }

    fn calibration_frame(&mut self, f: &Frame) {
        let Some(c) = &mut self.calibrating else { return };
        let Some(cal) = c.frame(f, &self.setup.sites) else { return };
        let Some(c) = self.calibrating.take() else { return };
        let result = self.calibrated(&c.actor, cal, c.uid, utc_now_ms(), c.since_ms).map(Done::Calibrated);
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
        since_ms: i64,
    ) -> Result<Calibrated, ProtoError> {
        self.actors
            .set(actor, ActorEntry { calibration: cal, ms, uid })
            .map_err(|e| ProtoError::internal(format!("writing the actors' calibrations: {e}")))?;
        self.idle_std = Some((actor.to_string(), self.standardizer(cal)));
        tracing::info!("actor {} calibrated", escaped(actor));
        let mut cutting = None;
        let cfg = self.pipeline_cfg();
        let store = self.setup.store.clone();
        if let Some(t) = self.take.as_mut().filter(|t| t.actor == actor && !t.cutting()) {
            store.set_calibration(t.id, cal).map_err(ProtoError::internal)?;
            t.start_cutting(cal, &cfg, &self.setup.model).map_err(ProtoError::from)?;
            cutting = Some((t.id, t.next_seq()));
        }
        Ok(Calibrated { actor: actor.to_string(), ms, calibration: cal, since_ms, cutting })
    }

    fn flush(&mut self) -> Answer {
        let store = self.setup.store.clone();
        let mut done = Done::Flushed { take: None, frames: 0 };
        if let Some(t) = &mut self.take {
            t.flush(&mut self.out).map_err(ProtoError::from)?;
            done = Done::Flushed { take: Some(t.id), frames: t.next_seq() };
        }
        store.flush().map_err(ProtoError::internal)?;
        self.publish_motions();
        Ok(done)
    }

    fn status(&self) -> Status {
        let take = self.take.as_ref().map(|t| TakeStatus {
            id: t.id,
            actor: t.actor.clone(),
            label: t.label.clone(),
            uid: t.uid,
            started_ms: t.started_ms,
            frames: t.next_seq(),
            motions: t.motions,
            gaps: t.gaps,
            cut_from: t.cut_from(),
        });
        let calibrating = self.calibrating.as_ref().map(|c| CalibratingStatus {
            actor: c.actor.clone(),
            since_ms: c.since_ms,
            last: c.why_not.clone(),
        });
        let actors = self.actors.iter().map(|(a, e)| (a.clone(), e.ms, e.uid)).collect();
        let pipeline = self.pipeline_cfg();
        Status {
            take,
            calibrating,
            actors,
            rekeying: self.rekeying,
            frames_seen: self.meter.frames_seen,
            n: pipeline.n,
            m: pipeline.m,
            boundaries: pipeline.boundaries,
            uptime_s: self.meter.uptime_s(),
            last_error: self.meter.last_error.clone(),
        }
    }
}

/// What the ACK of `take.start` and `status` say of a take whose actor is not calibrated.
pub fn uncalibrated_warning(actor: &str) -> String {
    format!(
        "actor {actor} is not calibrated: raw frames are stored, no basic motions are cut until \
         {{\"cmd\":\"calibrate\",\"actor\":\"{actor}\"}} succeeds"
    )
}

#[cfg(test)]
mod tests {
    //! The take job of the pipeline thread, driven as the link and the control socket drive
    //! it: frames through the link's channel, commands through the handle, a real store.
    use super::*;
    use crate::link::LinkEvent;
    use crate::recording::from_clip;
    use crate::store::TakeState;
    use crate::synthetic::{Actor, Performance};
    use std::path::Path;

    struct Rig {
        _dir: tempfile::TempDir,
        store: Store,
        handle: CaptureHandle,
        frames: Sender<LinkEvent>,
        events: broadcast::Receiver<Event>,
        thread: Option<std::thread::JoinHandle<()>>,
    }

    fn rig() -> Rig {
        let dir = tempfile::tempdir().unwrap();
        let mut config = Config::default();
        config.daemon.db = dir.path().join("db");
        let store = Store::open(&config.daemon.db).unwrap();
        let catalog = Arc::new(super::super::catalog::Catalog::open(&store, 0.5).unwrap());
        let (events, rx) = broadcast::channel(4096);
        let setup = CaptureSetup {
            pipeline: Arc::new(RwLock::new(config.pipeline())),
            config,
            store: store.clone(),
            model: StandardModel::default(),
            sites: SiteMap::default(),
            events,
            link: Arc::new(LinkStats::default()),
            catalog,
            supervisor: super::super::supervise::channel().0,
        };
        let (tx, frames) = crossbeam_channel::bounded(1024);
        let (handle, thread) = spawn(setup, frames).unwrap();
        Rig { _dir: dir, store, handle, frames: tx, events: rx, thread: Some(thread) }
    }

    impl Rig {
        /// A command once every frame sent so far has been taken (the thread handles one
        /// thing at a time, so the frame in hand is done before the command).
        fn call(&self, op: Op) -> Answer {
            self.settle();
            self.handle.call(op, CaptureHandle::TIMEOUT)
        }

        fn settle(&self) {
            while !self.frames.is_empty() {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }

    impl Drop for Rig {
        fn drop(&mut self) {
            let _ = self.call(Op::Shutdown);
            if let Some(t) = self.thread.take() {
                let _ = t.join();
            }
        }
    }

    fn kata_frames() -> Vec<Frame> {
        let perf = Performance::kata(&Actor::preset(1), 1, 1.0);
        from_clip(perf.clip(100.0), Path::new("kata.bvh"), 30.0).unwrap().frames
    }

    #[test]
    fn an_uncalibrated_take_stores_raw_frames_and_refuses_marks() {
        let r = rig();
        let Ok(Done::TakeStarted(t)) = r.call(Op::TakeStart { actor: "ann".into(), label: None, uid: Some(5) }) else {
            panic!("take.start")
        };
        assert!(!t.calibrated && !t.connected);
        let e = r.call(Op::TakeStart { actor: "bob".into(), label: None, uid: None }).unwrap_err();
        assert_eq!(e.code, Code::TakeOpen);
        for f in kata_frames().iter().take(60) {
            r.frames.send(LinkEvent::Frame(*f)).unwrap();
        }
        let e = r.call(Op::Mark { part: None }).unwrap_err();
        assert_eq!(e.code, Code::NotCalibrated, "{e}");
        let e = r.call(Op::BeginRekey).unwrap_err();
        assert_eq!(e.code, Code::TakeOpen, "no re-keying with a take open");
        let Ok(Done::TakeStopped(Some(s))) = r.call(Op::TakeStop) else { panic!("take.stop") };
        assert_eq!((s.take, s.state, s.frames, s.motions), (t.take, TakeState::Closed, 60, 0));
        assert_eq!(r.store.take(t.take).unwrap().unwrap().frames, 60, "every frame stored raw");
        assert!(matches!(r.call(Op::TakeStop), Err(e) if e.code == Code::NoOpenTake));
    }

    #[test]
    fn a_calibrated_take_cuts_publishes_and_names_pending_ranges() {
        let mut r = rig();
        let frames = kata_frames();
        // Calibrate from the performer's first, standing frame held still.
        let (reply_tx, reply_rx) = crossbeam_channel::bounded(1);
        r.handle.tx.send(Cmd { op: Op::Calibrate { actor: "ann".into(), uid: None }, reply: reply_tx }).unwrap();
        // Still frames until the calibration answers (the command and the frames race).
        let mut still = 0u64;
        let answer = loop {
            if let Ok(a) = reply_rx.try_recv() {
                break a;
            }
            assert!(still < 3000, "no calibration after {still} still frames");
            r.frames.send(LinkEvent::Frame(frames[0])).unwrap();
            still += 1;
            r.settle();
        };
        let Ok(Done::Calibrated(c)) = answer else { panic!("calibrate: {answer:?}") };
        assert_eq!(c.actor, "ann");
        let Ok(Done::TakeStarted(t)) = r.call(Op::TakeStart { actor: "ann".into(), label: None, uid: None }) else {
            panic!("take.start")
        };
        assert!(t.calibrated);
        let pending =
            r.call(Op::NameRange { take: t.take, part: None, from: 30, to: 90, name: "A > B".into(), uid: Some(9) });
        assert!(matches!(pending, Ok(Done::NamePending { from: 30, to: 90, .. })), "{pending:?}");
        for f in &frames {
            r.frames.send(LinkEvent::Frame(*f)).unwrap();
        }
        let Ok(Done::Marked { motions, .. }) = r.call(Op::Mark { part: None }) else { panic!("mark") };
        assert!(!motions.is_empty(), "a mark ends every part's motion");
        let Ok(Done::TakeStopped(Some(s))) = r.call(Op::TakeStop) else { panic!("take.stop") };
        let stored = r.store.motions_of_take(t.take).unwrap();
        assert_eq!(stored.len() as u64, s.motions);
        let named: Vec<_> = stored.iter().filter(|m| m.name.is_some()).collect();
        assert_eq!(named.len(), 5, "the named range, one motion per part");
        assert!(named.iter().all(|m| (m.start, m.end, m.named_by) == (30, 90, Some(9))));
        // Every stored motion was published once, to watchers as to the catalog.
        let mut published = 0;
        while let Ok(ev) = r.events.try_recv() {
            if let Event::Motion(m) = ev {
                assert_eq!(m.take, t.take);
                published += 1;
            }
        }
        assert_eq!(published, stored.len());
        // Status is typed: the take is gone, the calibration kept.
        let Ok(Done::Status(st)) = r.call(Op::Status) else { panic!("status") };
        assert!(st.take.is_none());
        assert_eq!(st.actors.len(), 1);
        assert_eq!(st.frames_seen, still + frames.len() as u64);
    }
}
