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
    /// Import of BVH text: the synthetic performer written as BVH in memory, then parsed,
    /// placed on the 15 sites, resampled to 30 fps and ingested into sled by `buyofu
    /// import`'s own code; MB/s of text and × real time, per stage and in all.
    Import {
        /// Seconds of motion to write and import.
        #[arg(long, default_value_t = 600.0)]
        seconds: f64,
        /// Frame rate of the BVH written.
        #[arg(long, default_value_t = 100.0)]
        fps: f32,
        #[arg(long)]
        json: bool,
    },
    /// Decode throughput of both codecs against the link's own maximum frame rate.
    ///
    /// Each protocol's stream is decoded once over its first tenth to warm up (caches,
    /// branch predictors, tables built on first use), then `passes` times in full, each
    /// time by a fresh lexer behind `Box<dyn Lexer>`, a byte at a time, as the link does.
    /// The figure is the median pass, timed by the decoding thread's CPU clock so that
    /// other processes on a busy machine do not count as decoding time (`--wall`: by the
    /// wall clock instead; both are printed).
    Codec {
        /// Frames to decode per protocol.
        #[arg(long, default_value_t = 200_000)]
        frames: usize,
        /// Timed passes per protocol (the median is reported).
        #[arg(long, default_value_t = 5)]
        passes: usize,
        /// Take the ratios from the wall clock rather than the thread's CPU clock.
        #[arg(long)]
        wall: bool,
        #[arg(long)]
        json: bool,
    },
    /// Trust under faults: unplugs 3 s apart (reconnect times), a line with byte errors
    /// (corrupt samples accepted, clean samples kept), SIGKILLs during a take (frames
    /// lost); the simulator and the daemon, beside this binary.
    Faults(crate::bench_faults::Args),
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
        Bench::Codec { frames, passes, wall, json } => codec(frames, passes.max(1), wall, json),
        Bench::Ingest { seconds, json } => ingest(seconds, json),
        Bench::Import { seconds, fps, json } => import(seconds, fps, json),
        Bench::Search { motions, json } => crate::bench_search::run(motions, json),
        Bench::Faults(a) => crate::bench_faults::run(a),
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

/// Feeds `bytes` to `lexer` a byte at a time, returning the frames it completed. Never
/// inlined, so that each byte is a real call through the trait object, as in the link.
#[inline(never)]
fn count_frames(lexer: &mut dyn Lexer, bytes: &[u8]) -> u64 {
    let mut n = 0u64;
    for &b in bytes {
        if lexer.push(b).is_some() {
            n += 1;
        }
    }
    n
}

/// CPU time consumed by the calling thread, in seconds.
fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Decode rates of one protocol: frames per second of the thread's CPU time and of the
/// wall clock (each the median pass), and the frames every pass decoded.
struct Rate {
    cpu_fps: f64,
    wall_fps: f64,
    frames: Vec<u64>,
}

/// Decodes `bytes` with fresh lexers from `new_lexer`: a warm-up over the first tenth,
/// then `passes` timed passes.
fn decode_rate(new_lexer: &dyn Fn() -> Box<dyn Lexer>, bytes: &[u8], passes: usize) -> Rate {
    count_frames(new_lexer().as_mut(), &bytes[..bytes.len() / 10]);
    let (mut cpu, mut wall, mut frames) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..passes {
        let mut lexer = new_lexer();
        let (cpu0, wall0) = (thread_cpu_s(), Instant::now());
        let n = count_frames(lexer.as_mut(), bytes);
        let (dcpu, dwall) = (thread_cpu_s() - cpu0, wall0.elapsed().as_secs_f64());
        cpu.push(n as f64 / dcpu);
        wall.push(n as f64 / dwall);
        frames.push(n);
    }
    Rate { cpu_fps: median(cpu), wall_fps: median(wall), frames }
}

/// The record both Flock benches time: the daemon's default format, 15 birds in group mode.
fn daemon_flock_layout() -> RecordLayout {
    RecordLayout { format: flock::startup::FlockSetup::default().format, button: false, group: true }
}

/// A record format's configuration name (`position_quaternion`).
pub(crate) fn format_name(format: Format) -> String {
    serde_json::json!(format).as_str().unwrap_or_default().to_owned()
}

fn codec(frames: usize, passes: usize, wall: bool, json: bool) -> anyhow::Result<ExitCode> {
    // Flock: 15 birds, group mode, the daemon's default record format, ERC full scale.
    let birds: Vec<u8> = (2..=16).collect();
    let layout = daemon_flock_layout();
    let format = layout.format;
    let codec = Codec::new(flock::FULL_SCALE_ERC_IN);
    let mut fbytes = Vec::with_capacity(frames * birds.len() * layout.len());
    for k in 0..frames {
        for (i, &a) in birds.iter().enumerate() {
            codec.encode_record(&mut fbytes, format, &pose(i, k), Some(a), None);
        }
    }
    let flexer = FlockLexer::new(layout, codec, &birds)?;
    let flock = decode_rate(&|| Box::new(flexer.clone()), &fbytes, passes);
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
    let llexer = LibertyLexer::new(stations, &items, LibertyUnits::Inches);
    let liberty = decode_rate(&|| Box::new(llexer.clone()), &lbytes, passes);
    let liberty_max = Budget { bytes_per_frame: 8 * items.record_len(), wire_fps: 0.0, baud: BAUD }.ceiling_fps();
    anyhow::ensure!(
        flock.frames.iter().chain(&liberty.frames).all(|&n| n as usize == frames),
        "decoded {:?} Flock and {:?} Liberty frames of {frames}",
        flock.frames,
        liberty.frames
    );

    let pick = |r: &Rate| if wall { r.wall_fps } else { r.cpu_fps };
    let (flock_fps, liberty_fps) = (pick(&flock), pick(&liberty));
    let flock_ratio = flock_fps / flock_max;
    let liberty_ratio = liberty_fps / liberty_max;
    let clock = if wall { "wall" } else { "thread_cpu" };
    if json {
        println!(
            "{}",
            serde_json::json!({
                "flock_fps": flock_fps.round(), "liberty_fps": liberty_fps.round(),
                "flock_link_max_fps": flock_max, "liberty_link_max_fps": liberty_max,
                "flock_ratio": flock_ratio.round(), "liberty_ratio": liberty_ratio.round(),
                "clock": clock, "passes": passes, "flock_format": format,
                "flock_cpu_fps": flock.cpu_fps.round(), "liberty_cpu_fps": liberty.cpu_fps.round(),
                "flock_wall_fps": flock.wall_fps.round(), "liberty_wall_fps": liberty.wall_fps.round(),
            })
        );
    } else {
        let clock = if wall { "the wall clock" } else { "the decoding thread's CPU clock" };
        println!(
            "decode throughput, {frames} frames each, median of {passes} passes after a warm-up, by {clock}, \
             against the link's ceiling at {BAUD} baud (10 bits a byte):"
        );
        let (fw, lw) = (flock.wall_fps, liberty.wall_fps);
        let name = format_name(format);
        println!("  Flock 15 birds {name:<21} group: {flock_fps:>12.0} frames/s  link max {flock_max:>6.1}  ratio {flock_ratio:>9.0}×  (wall clock {fw:.0}/s)");
        println!("  Liberty 8 stations pos+Euler+count:   {liberty_fps:>12.0} frames/s  link max {liberty_max:>6.1}  ratio {liberty_ratio:>9.0}×  (wall clock {lw:.0}/s)");
    }
    Ok(ExitCode::SUCCESS)
}

/// Encodes `seconds` of the synthetic performer as Flock group records of `layout` (what the
/// wire would carry at 30 fps) and returns them with the actor's calibration.
fn synthetic_wire(
    seconds: f64,
    layout: RecordLayout,
) -> anyhow::Result<(Vec<u8>, u64, buyofu::standardize::Calibration)> {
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
    let mut bytes = Vec::with_capacity(frames as usize * 15 * layout.len());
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
            codec.encode_record(&mut bytes, layout.format, &rel, Some(i as u8 + 2), None);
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
    // The daemon's default record, as `bench codec` times it.
    let layout = daemon_flock_layout();
    let (bytes, frames, cal) = synthetic_wire(seconds, layout)?;
    let dir = tempfile_dir()?;
    let store = Store::open(dir.path())?;
    let model = StandardModel::default();
    let cfg = PipelineConfig::default();
    let birds: Vec<u8> = (2..=16).collect();
    let start = Instant::now();
    let take = store.begin_take(
        "bench",
        Some("ingest"),
        TakeSource::Live { port: "bench".into() },
        Some(cal),
        &SiteMap::default(),
        None,
    )?;
    let mut ingest = Ingest::new(&store, take, &cfg, &model, cal, &SiteMap::default(), None)?;
    let mut lexer = FlockLexer::new(layout, Codec::new(flock::FULL_SCALE_ERC_IN), &birds)?;
    // As in the daemon: decoding on one thread, the pipeline and sled on another, frames
    // crossing through a bounded crossbeam channel.
    let (tx, rx) = crossbeam_channel::bounded::<buyofu::frame::Frame>(1024);
    let n = std::thread::scope(|scope| -> anyhow::Result<u64> {
        scope.spawn(move || {
            for &b in &bytes {
                if let Some(f) = lexer.push(b) {
                    if tx.send(f).is_err() {
                        break;
                    }
                }
            }
        });
        let mut n = 0u64;
        for f in rx {
            ingest.push(&f)?;
            n += 1;
        }
        Ok(n)
    })?;
    let (rec, _) = ingest.finish()?;
    let secs = start.elapsed().as_secs_f64();
    let motions = store.motions_of_take(take)?.len();
    anyhow::ensure!(n == frames && rec.frames == frames, "ingested {n} frames, stored {}, of {frames}", rec.frames);
    let factor = (frames as f64 / 30.0) / secs;
    if json {
        println!(
            "{}",
            serde_json::json!({"frames": frames, "seconds": secs, "realtime_factor": factor, "motions": motions, "flock_format": layout.format})
        );
    } else {
        println!(
            "ingest: {frames} frames ({:.0} s of 15-sensor capture at 30 fps, Flock {}) in {secs:.2} s: {:.0} frames/s, {factor:.0}× real time; {motions} basic motions",
            frames as f64 / 30.0,
            format_name(layout.format),
            frames as f64 / secs
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn import(seconds: f64, fps: f32, json: bool) -> anyhow::Result<ExitCode> {
    use buyofu::import::{Checked, Importer, Job, Outcome};
    use buyofu::mocap::{bvh, ReadOptions};
    use buyofu::pipeline::PipelineConfig;
    use buyofu::standardize::StandardModel;
    use buyofu::store::{Store, TakeSource};
    use buyofu::synthetic::{Actor, Performance};
    anyhow::ensure!(seconds > 0.0 && seconds.is_finite(), "--seconds must be positive");
    anyhow::ensure!(fps > 0.0 && fps.is_finite(), "--fps must be positive");
    let perf = Performance::looped(&Actor::preset(0), 1, 1.0, seconds);
    let mut text = Vec::new();
    bvh::write(&perf.clip(fps), &mut text)?;
    let mb = text.len() as f64 / 1e6;
    let dir = tempfile_dir()?;
    let store = Store::open(dir.path())?;
    let model = StandardModel::default();
    let cfg = PipelineConfig::default();
    let start = Instant::now();
    // The stages of `buyofu import` on the file's bytes: decode and parse, the sites and
    // the resampling to 30 fps, then the pipeline into sled.
    let decoded = buyofu::mocap::decode_text(text);
    let clip = bvh::load_str(&decoded, "bench.bvh", ReadOptions::default())?.clip;
    let t_parse = start.elapsed().as_secs_f64();
    let motion_s = clip.duration();
    let path = std::path::Path::new("bench.bvh");
    let recording = buyofu::recording::from_clip(clip, path, cfg.fps)?;
    let t_sites = start.elapsed().as_secs_f64() - t_parse;
    let source = TakeSource::File { path: path.to_path_buf(), digest: "bench".into() };
    let job = Job { file: path.to_path_buf(), rows: Vec::new(), labels: None, sites: None };
    let importer = Importer { store: &store, cfg: &cfg, model: &model, names: true };
    let outcome = importer.import(Checked { job, recording, source }, |_| {})?;
    let total = start.elapsed().as_secs_f64();
    let t_ingest = total - t_parse - t_sites;
    let Outcome::Imported { frames, motions, .. } = outcome else { anyhow::bail!("the bench file was skipped") };
    let rt = |s: f64| motion_s / s;
    if json {
        println!(
            "{}",
            serde_json::json!({
                "bvh_mb": mb, "bvh_fps": fps, "motion_seconds": motion_s, "frames": frames, "motions": motions,
                "seconds": total, "mb_per_s": mb / total, "realtime_factor": rt(total),
                "stages": {
                    "parse": {"seconds": t_parse, "mb_per_s": mb / t_parse, "realtime_factor": rt(t_parse)},
                    "sites_resample": {"seconds": t_sites, "realtime_factor": rt(t_sites)},
                    "ingest": {"seconds": t_ingest, "realtime_factor": rt(t_ingest)},
                },
            })
        );
    } else {
        println!(
            "import: {mb:.1} MB of BVH ({motion_s:.0} s at {fps} fps) in {total:.2} s: {:.1} MB/s, {:.0}× real time; {frames} frames at 30 fps, {motions} basic motions",
            mb / total,
            rt(total)
        );
        println!("  parse {t_parse:.2} s ({:.1} MB/s, {:.0}×), sites and resampling {t_sites:.2} s ({:.0}×), ingest {t_ingest:.2} s ({:.0}×)", mb / t_parse, rt(t_parse), rt(t_sites), rt(t_ingest));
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
