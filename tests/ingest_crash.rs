//! Raw first, through the whole pipeline: an ingest process killed with SIGKILL mid-take
//! keeps, after restart, every frame it had flushed, and its take is interrupted.

use buyofu::frame::{Frame, Pose, Sample};
use buyofu::ingest::Ingest;
use buyofu::mocap::SiteRig;
use buyofu::pipeline::PipelineConfig;
use buyofu::site::SiteMap;
use buyofu::standardize::{Calibration, StandardModel};
use buyofu::store::{Store, TakeSource, TakeState};
use buyofu::synthetic::{Actor, Performance, JOINT_COUNT};
use glam::Quat;
use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::Duration;

const CHILD_ENV: &str = "BUYOFU_INGEST_CRASH_CHILD";

/// The synthetic performer's frames, deterministic, and its calibration.
struct Source {
    perf: Performance,
    rig: SiteRig,
    local: [Quat; JOINT_COUNT],
    joints: Vec<Pose>,
}

impl Source {
    fn new() -> Source {
        let perf = Performance::kata(&Actor::preset(1), 2, 1.0);
        let rig = SiteRig::detect(perf.skeleton()).unwrap();
        Source { perf, rig, local: [Quat::IDENTITY; JOINT_COUNT], joints: vec![Pose::IDENTITY; JOINT_COUNT] }
    }

    fn sites(&mut self, seq: u64) -> [Pose; 15] {
        let root = self.perf.pose_at(seq as f64 / 30.0, &mut self.local);
        self.perf.skeleton().forward(root, &self.local, &mut self.joints);
        let mut out = [Pose::IDENTITY; 15];
        self.rig.poses_from_joints(&self.joints, &mut out);
        out
    }

    fn frame(&mut self, seq: u64) -> Frame {
        let mut f = Frame::new(15);
        for (s, p) in f.samples_mut().iter_mut().zip(self.sites(seq)) {
            *s = Sample::valid(p);
        }
        f.received_ns = seq * 33_333_333;
        f
    }

    fn calibration(&mut self) -> Calibration {
        self.perf.skeleton().rest_pose(&mut self.joints);
        let mut rest = [Pose::IDENTITY; 15];
        self.rig.poses_from_joints(&self.joints, &mut rest);
        Calibration::from_rest_and_first(&rest, &self.sites(0)).unwrap()
    }
}

#[test]
fn ingest_crash_child() {
    let Ok(dir) = std::env::var(CHILD_ENV) else { return };
    let store = Store::open(dir.as_ref()).unwrap();
    let mut src = Source::new();
    let cal = src.calibration();
    let take = store
        .begin_take(
            "crash",
            None,
            TakeSource::Live { port: "sim".into() },
            Some(cal),
            &buyofu::site::SiteMap::default(),
            None,
        )
        .unwrap();
    let mut ingest = Ingest::new(
        &store,
        take,
        &PipelineConfig::default(),
        &StandardModel::default(),
        cal,
        &SiteMap::default(),
        None,
    )
    .unwrap();
    let mut out = std::io::stdout().lock();
    for seq in 0.. {
        ingest.push(&src.frame(seq)).unwrap();
        if ingest.maybe_flush(Duration::from_millis(200)).unwrap() {
            writeln!(out, "flushed {}", seq + 1).unwrap();
            out.flush().unwrap();
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn sigkill_mid_take_keeps_every_flushed_frame() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["ingest_crash_child", "--exact", "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, dir.path())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let mut flushed = 0;
    while flushed < 300 {
        let line = lines.next().expect("child output").unwrap();
        if let Some(n) = line.strip_prefix("flushed ") {
            flushed = n.parse().unwrap();
        }
    }
    // SAFETY: plain kill(2) of our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGKILL) };
    child.wait().unwrap();

    let store = Store::open(dir.path()).unwrap();
    let takes = store.takes().unwrap();
    assert_eq!(takes.len(), 1);
    assert_eq!(takes[0].state, TakeState::Interrupted);
    assert_eq!(store.recovered(), &[takes[0].id]);
    let mut src = Source::new();
    let mut n = 0u64;
    for r in store.frames(takes[0].id) {
        let (seq, f) = r.unwrap();
        assert_eq!(seq, n, "frames contiguous from 0");
        assert_eq!(f, src.frame(seq), "frame {seq} as written");
        n += 1;
    }
    assert!(n >= flushed, "{n} frames stored, {flushed} reported flushed");
    // What was cut before the kill is there, each motion within the stored frames.
    for m in store.motions_of_take(takes[0].id).unwrap() {
        assert!(m.end <= n);
    }
}
