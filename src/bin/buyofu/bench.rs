//! `buyofu bench …`: benchmarks whose figures are ratios to a baseline measured in the
//! same run, so that they hold on a noisy machine.

use buyofu::frame::Pose;
use buyofu::tracker::budget::Budget;
use buyofu::tracker::flock::{self, Codec, FlockLexer, Format, RecordLayout};
use buyofu::tracker::liberty::{self, ItemList, LibertyLexer, LibertyUnits, Record, StationSet};
use buyofu::tracker::Lexer;
use buyofu::units::quat_from_euler;
use glam::Vec3;
use std::process::ExitCode;
use std::time::Instant;

#[derive(clap::Subcommand)]
pub enum Bench {
    /// One hour of 15-sensor synthetic capture through decode → standardize → segment →
    /// key → sled, against real time (30 fps).
    Ingest {
        /// Seconds of capture to ingest.
        #[arg(long, default_value_t = 3600.0)]
        seconds: f64,
        #[arg(long)]
        json: bool,
    },
    /// Decode throughput of both codecs against the link's own maximum frame rate.
    Codec {
        /// Frames to decode per protocol.
        #[arg(long, default_value_t = 200_000)]
        frames: usize,
        #[arg(long)]
        json: bool,
    },
    /// Query latency of the inverted index (exact, within:1, ranked:10) against SQLite LIKE/GLOB
    /// and a linear scan, over generated basic motions.
    Search {
        /// Stored basic motions.
        #[arg(long, default_value_t = 1_000_000)]
        motions: usize,
        #[arg(long)]
        json: bool,
    },
}

pub fn run(b: Bench) -> anyhow::Result<ExitCode> {
    match b {
        Bench::Codec { frames, json } => codec(frames, json),
        Bench::Ingest { seconds, json } => ingest(seconds, json),
        Bench::Search { motions, json } => crate::bench_search::run(motions, json),
    }
}

const BAUD: u32 = 115_200;

/// A pose that moves with `k` so that every record differs.
fn pose(i: usize, k: usize) -> Pose {
    let t = k as f32 * 0.01 + i as f32;
    Pose {
        pos: Vec3::new(1.0 + 0.3 * t.sin(), 0.4 * t.cos(), -1.0 + 0.2 * (0.5 * t).sin()),
        rot: quat_from_euler(t.sin(), 0.5 * t.cos(), 0.3 * t.sin()),
    }
}

/// Decodes `bytes` with `lexer`, returning frames per second and the frame count.
fn decode_rate(lexer: &mut dyn Lexer, bytes: &[u8]) -> (f64, u64) {
    let start = Instant::now();
    let mut n = 0u64;
    for &b in bytes {
        if lexer.push(b).is_some() {
            n += 1;
        }
    }
    let dt = start.elapsed().as_secs_f64();
    (n as f64 / dt, n)
}

fn codec(frames: usize, json: bool) -> anyhow::Result<ExitCode> {
    // Flock: 15 birds, group mode, POSITION/ANGLES, ERC full scale.
    let birds: Vec<u8> = (2..=16).collect();
    let layout = RecordLayout { format: Format::PositionAngles, button: false, group: true };
    let codec = Codec::new(flock::FULL_SCALE_ERC_IN);
    let mut fbytes = Vec::with_capacity(frames * birds.len() * layout.len());
    for k in 0..frames {
        for (i, &a) in birds.iter().enumerate() {
            codec.encode_record(&mut fbytes, Format::PositionAngles, &pose(i, k), Some(a), None);
        }
    }
    let mut flexer = FlockLexer::new(layout, codec, &birds)?;
    let (flock_fps, fn_) = decode_rate(&mut flexer, &fbytes);
    let flock_max = Budget { bytes_per_frame: birds.len() * layout.len(), wire_fps: 0.0, baud: BAUD }.ceiling_fps();

    // Liberty: 8 stations, position + Euler + frame count.
    let items = ItemList::DAEMON;
    let stations = StationSet::first(8);
    let mut lbytes = Vec::with_capacity(frames * 8 * items.record_len());
    for k in 0..frames {
        for s in 1..=8u8 {
            let mut r = Record::new(s, liberty::record::CMD_SINGLE, pose(s as usize, k));
            r.frame_count = k as u32;
            liberty::encode_record(&r, &items, LibertyUnits::Inches, &mut lbytes);
        }
    }
    let mut llexer = LibertyLexer::new(stations, &items, LibertyUnits::Inches);
    let (liberty_fps, ln) = decode_rate(&mut llexer, &lbytes);
    let liberty_max = Budget { bytes_per_frame: 8 * items.record_len(), wire_fps: 0.0, baud: BAUD }.ceiling_fps();
    anyhow::ensure!(
        fn_ as usize == frames && ln as usize == frames,
        "decoded {fn_} Flock and {ln} Liberty frames of {frames}"
    );

    let flock_ratio = flock_fps / flock_max;
    let liberty_ratio = liberty_fps / liberty_max;
    if json {
        println!(
            "{}",
            serde_json::json!({
                "flock_fps": flock_fps.round(), "liberty_fps": liberty_fps.round(),
                "flock_link_max_fps": flock_max, "liberty_link_max_fps": liberty_max,
                "flock_ratio": flock_ratio.round(), "liberty_ratio": liberty_ratio.round(),
            })
        );
    } else {
        println!(
            "decode throughput, {frames} frames each, against the link's ceiling at {BAUD} baud (10 bits a byte):"
        );
        println!("  Flock 15 birds POSITION/ANGLES group: {flock_fps:>12.0} frames/s  link max {flock_max:>6.1}  ratio {flock_ratio:>9.0}×");
        println!("  Liberty 8 stations pos+Euler+count:   {liberty_fps:>12.0} frames/s  link max {liberty_max:>6.1}  ratio {liberty_ratio:>9.0}×");
    }
    Ok(ExitCode::SUCCESS)
}

/// Encodes `seconds` of the synthetic performer as Flock group POSITION/ANGLES bytes (what
/// the wire would carry at 30 fps) and returns them with the actor's calibration.
fn synthetic_wire(seconds: f64) -> anyhow::Result<(Vec<u8>, u64, buyofu::standardize::Calibration)> {
    use buyofu::mocap::SiteRig;
    use buyofu::synthetic::{Actor, Performance, JOINT_COUNT};
    let perf = Performance::looped(&Actor::preset(0), 1, 1.0, seconds);
    let rig = SiteRig::detect(perf.skeleton())?;
    let mut local = [glam::Quat::IDENTITY; JOINT_COUNT];
    let mut joints = vec![Pose::IDENTITY; JOINT_COUNT];
    let mut sites = [Pose::IDENTITY; 15];
    perf.skeleton().rest_pose(&mut joints);
    rig.poses_from_joints(&joints, &mut sites);
    let rest = sites;
    let codec = Codec::new(flock::FULL_SCALE_ERC_IN);
    let frames = (seconds * 30.0).round() as u64;
    let mut bytes = Vec::with_capacity(frames as usize * 15 * 13);
    let mut first = None;
    for k in 0..frames {
        let root = perf.pose_at(k as f64 / 30.0, &mut local);
        perf.skeleton().forward(root, &local, &mut joints);
        rig.poses_from_joints(&joints, &mut sites);
        first.get_or_insert(sites);
        for (i, p) in sites.iter().enumerate() {
            // The transmitter stands 1.8 m behind the volume at 1 m height (the simulator's
            // forward hemisphere).
            let rel = Pose { pos: p.pos - Vec3::new(-1.8, 0.0, -1.0), rot: p.rot };
            codec.encode_record(&mut bytes, Format::PositionAngles, &rel, Some(i as u8 + 2), None);
        }
    }
    let first = first.unwrap_or(rest);
    let shift = |a: [Pose; 15]| a.map(|p| Pose { pos: p.pos - Vec3::new(-1.8, 0.0, -1.0), rot: p.rot });
    let cal = buyofu::standardize::Calibration::from_rest_and_first(&shift(rest), &shift(first))?;
    Ok((bytes, frames, cal))
}

fn ingest(seconds: f64, json: bool) -> anyhow::Result<ExitCode> {
    use buyofu::ingest::Ingest;
    use buyofu::pipeline::PipelineConfig;
    use buyofu::site::SiteMap;
    use buyofu::standardize::StandardModel;
    use buyofu::store::{Store, TakeSource};
    anyhow::ensure!(seconds > 0.0 && seconds.is_finite(), "--seconds must be positive");
    let (bytes, frames, cal) = synthetic_wire(seconds)?;
    let dir = tempfile_dir()?;
    let store = Store::open(dir.path())?;
    let model = StandardModel::default();
    let cfg = PipelineConfig::default();
    let birds: Vec<u8> = (2..=16).collect();
    let layout = RecordLayout { format: Format::PositionAngles, button: false, group: true };
    let start = Instant::now();
    let take = store.begin_take("bench", Some("ingest"), TakeSource::Live { port: "bench".into() }, Some(cal), None)?;
    let mut ingest = Ingest::new(&store, take, &cfg, &model, cal, &SiteMap::default(), None)?;
    let mut lexer = FlockLexer::new(layout, Codec::new(flock::FULL_SCALE_ERC_IN), &birds)?;
    let mut n = 0u64;
    for &b in &bytes {
        if let Some(f) = lexer.push(b) {
            ingest.push(&f)?;
            n += 1;
        }
    }
    let (rec, _) = ingest.finish()?;
    let secs = start.elapsed().as_secs_f64();
    let motions = store.motions_of_take(take)?.len();
    anyhow::ensure!(n == frames && rec.frames == frames, "ingested {n} frames, stored {}, of {frames}", rec.frames);
    let factor = (frames as f64 / 30.0) / secs;
    if json {
        println!(
            "{}",
            serde_json::json!({"frames": frames, "seconds": secs, "realtime_factor": factor, "motions": motions})
        );
    } else {
        println!(
            "ingest: {frames} frames ({:.0} s of 15-sensor capture at 30 fps) in {secs:.2} s: {:.0} frames/s, {factor:.0}× real time; {motions} basic motions",
            frames as f64 / 30.0,
            frames as f64 / secs
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// A scratch database directory, removed afterwards.
fn tempfile_dir() -> anyhow::Result<TempDir> {
    let p = std::env::temp_dir().join(format!("buyofu-bench-{}-{}", std::process::id(), buyofu::time::utc_now_ms()));
    std::fs::create_dir_all(&p)?;
    Ok(TempDir(p))
}

struct TempDir(std::path::PathBuf);

impl TempDir {
    fn path(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
