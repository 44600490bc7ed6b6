//! The continuous take live (issue 12, item 3): one Shorin-ryu clip per name of session 3
//! joined into one performance, replayed by the simulator (a Flock of Birds over a pty) into
//! `buyofud`, which cuts it with its detector — nobody marks anything. Sessions 1 and 2
//! (two clips a name) are the teachers, imported with their names. Every name searched
//! through the query socket (`"mode":"ranges"`) scores, by IoU ≥ 0.5, as `eval
//! --continuous`'s engine ([`continuous::evaluate_takes`]) scores the frames the daemon
//! stored, with the calibration it took: the daemon's online detector, its stored
//! boundaries, its catalog of teacher ranges and its search give the offline figures. Skipped
//! when `../shared/data` is absent.

mod common;
mod daemon_util;

use buyofu::daemon::config::Config;
use buyofu::eval::continuous::{self, JoinedTake, Truth, Windows};
use buyofu::frame::{Frame, Pose};
use buyofu::search::ranges::RangeHit;
use buyofu::site::SiteMap;
use buyofu::standardize::{Calibration, StandardModel};
use buyofu::store::{Store, TakeId};
use buyofu_sim::flock::{FlockDevice, FlockDeviceConfig};
use buyofu_sim::sim::{self, Feed, Noise, Pace, SimConfig};
use buyofu_sim::source::Source;
use daemon_util::{calibrate, Rig, RigOptions};
use serde_json::json;
use std::process::Command;
use std::time::{Duration, Instant};

/// Still frames before the performance: time to calibrate and start the take.
const STILL_FRAMES: usize = 210;

/// The daemon's key: `buyofu eval`'s default (n = 8, m = 9, hand and forearm, both feet);
/// travel as shipped (`pipeline::DEFAULT_TRAVEL`).
const KEY: &str = "n = 8\nm = 9\n\n[pipeline.sites]\nhead = [\"head\"]\n\
    right_arm = [\"right_hand\", \"right_forearm\"]\nleft_arm = [\"left_hand\", \"left_forearm\"]\n\
    trunk = [\"chest\"]\nlegs = [\"right_foot\", \"left_foot\"]\n";

/// The joined frames played one a measurement (30 Hz, lock step), after the first pose held.
struct Replay {
    poses: Vec<[Pose; 15]>,
}

impl Source for Replay {
    fn sensors(&self) -> usize {
        15
    }

    fn duration(&self) -> f64 {
        (STILL_FRAMES + self.poses.len()) as f64 / 30.0
    }

    fn sample(&mut self, t: f64, out: &mut [Pose]) {
        let k = ((t * 30.0).round() as usize).saturating_sub(STILL_FRAMES).min(self.poses.len() - 1);
        let n = out.len().min(15);
        out[..n].copy_from_slice(&self.poses[k][..n]);
    }
}

fn poses(f: &Frame) -> [Pose; 15] {
    let mut p = [Pose::IDENTITY; 15];
    for (x, s) in p.iter_mut().zip(f.samples()) {
        *x = s.pose;
    }
    p
}

/// `buyofu import` with the daemon's configuration: keyed as the daemon keys.
fn import(rig: &Rig, labels: &std::path::Path) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_buyofu"));
    cmd.arg("--config").arg(&rig.config).arg("import").arg("--db").arg(&rig.db).arg("--labels").arg(labels);
    let out = cmd.output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn a_continuous_take_searched_live_scores_as_offline() {
    let Some(data) = common::shared_data() else { return };
    let work = tempfile::tempdir().unwrap();
    let teachers: Vec<_> =
        [1, 2].iter().map(|&s| common::shorinryu_subset(s, &data, work.path(), |_, before| before < 2)).collect();
    let database = common::shorinryu_subset(3, &data, work.path(), |_, before| before < 1);
    let joined = JoinedTake::of_labels(&database).unwrap();

    let opts = RigOptions { boundaries: "detected", extra: KEY.into(), ..RigOptions::default() };
    let mut rig = Rig::prepare(&opts);
    for t in &teachers {
        import(&rig, t);
    }
    let replay = Replay { poses: joined.frames.iter().map(poses).collect() };
    let total = (STILL_FRAMES + replay.poses.len()) as u64;
    let cfg = SimConfig {
        rate_hz: 30.0,
        pace: Pace::Max,
        frames: Some(total),
        seed: 1,
        noise: Noise::NONE,
        link: Some(rig.tty.clone()),
        ..SimConfig::default()
    };
    let dev = Box::new(FlockDevice::new(FlockDeviceConfig { sensors: 15, erc: Some(1), rate_hz: 30.0 }));
    rig.sim = Some(sim::spawn(cfg, dev, Feed::Motion(Box::new(replay))).expect("simulator starts"));
    rig.start_daemon();
    rig.wait_connected(Duration::from_secs(15));
    let mut c = rig.control();
    calibrate(&mut c, "A3");
    let take = c.ok(json!({"cmd": "take.start", "actor": "A3"}))["take"].as_u64().unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    while !rig.sim.as_ref().unwrap().is_done() {
        assert!(Instant::now() < deadline, "the replay did not end:\n{}", rig.log_text());
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_millis(300));
    let frames = c.ok(json!({"cmd": "take.stop"}))["frames"].as_u64().unwrap();
    let n = joined.frames.len() as u64;
    assert!(frames > n && frames < total, "take {take}: {frames} frames of {total} sent:\n{}", rig.log_text());
    // The take began while the first pose was held: that many still frames come first.
    let lead = (frames - n) as usize;

    let truth: Vec<Truth> = joined
        .truth
        .iter()
        .map(|t| Truth { name: t.name.clone(), start: t.start + lead as u64, end: t.end + lead as u64 })
        .collect();

    // Live: every name through the query socket.
    let mut q = rig.query();
    let mut hits = Vec::new();
    let mut names: Vec<&str> = truth.iter().map(|t| t.name.as_str()).collect();
    names.dedup();
    for name in names {
        let r = q.ok(json!({"cmd": "search", "name": name, "mode": "ranges", "take": take, "limit": 1000}));
        for h in r["hits"].as_array().unwrap() {
            hits.push(RangeHit {
                start: h["frames"][0].as_u64().unwrap(),
                end: h["frames"][1].as_u64().unwrap(),
                name: h["name"].as_str().unwrap().to_string(),
                distance: h["distance"].as_f64().unwrap() as f32,
                spans: h["spans"].as_u64().unwrap() as usize,
            });
        }
    }
    let ok = continuous::match_hits(&hits, &truth, 0.5);
    let live = continuous::score_hits(hits.into_iter().zip(ok), &truth, 0.5);
    drop((c, q));
    let status = rig.signal_and_wait(libc::SIGTERM, Duration::from_secs(20));
    assert!(status.success(), "{status}\n{}", rig.log_text());

    // Offline: the frames the daemon stored, with the calibration it took, by the engine of
    // `eval --continuous` at the daemon's key.
    let store = Store::open(&rig.db).unwrap();
    let rec = store.take(TakeId(take)).unwrap().unwrap();
    let stored: Vec<Frame> = store.frames_from(TakeId(take), 0).map(|r| r.unwrap().1).collect();
    assert_eq!(stored.len() as u64, frames);
    let recorded = JoinedTake { frames: stored, calibration: rec.calibration.unwrap(), truth: truth.clone() };
    // The daemon's own configuration (its database took the same n and m at import).
    let pcfg = Config::load(&rig.config).unwrap().pipeline();
    let model = StandardModel::default();
    let offline =
        continuous::evaluate_takes(&teachers, &[recorded], &pcfg, &model, 0.5, None, Windows::default()).unwrap();
    // For the record: the performance as the files hold it (before the tracker's
    // quantization), calibrated from its first pose.
    let mut source_frames = vec![joined.frames[0]; lead];
    source_frames.extend(joined.frames.iter().cloned());
    let calibration = Calibration::from_frames(&source_frames[..1], &SiteMap::default()).unwrap();
    let source = JoinedTake { frames: source_frames, calibration, truth: truth.clone() };
    let source =
        continuous::evaluate_takes(&teachers, &[source], &pcfg, &model, 0.5, None, Windows::default()).unwrap();
    let line = |r: &continuous::ContinuousReport| {
        let sum = |f: fn(&continuous::ContinuousRow) -> usize| r.rows.iter().map(f).sum::<usize>();
        format!(
            "recall {:.3} precision {:.3} ({} of {} correct, {} retrieved)",
            r.recall,
            r.precision,
            sum(|x| x.correct),
            sum(|x| x.appearances),
            sum(|x| x.retrieved)
        )
    };
    println!(
        "continuous take, {frames} frames (lead {lead}): live {}; offline on the stored frames {}; on the files' \
         frames {}",
        line(&live),
        line(&offline),
        line(&source)
    );
    assert_eq!(
        (live.recall, live.precision),
        (offline.recall, offline.precision),
        "live {live:?}\noffline {offline:?}"
    );
    assert_eq!(live.rows, offline.rows);
    assert!(live.recall >= 0.5, "the live take finds its techniques: {}", line(&live));
}
