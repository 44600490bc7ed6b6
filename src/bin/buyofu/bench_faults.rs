//! `buyofu bench faults`: trust under faults, measured against the simulator.
//!
//! 1. **Unplugs.** `buyofu-sim` (15 birds and an ERC, real time, at its 115200-baud line
//!    rate) and `buyofud` with the real start-up waits; once frames flow, the adapter is
//!    pulled for 1 s (`SIGUSR1`) every `--spacing` seconds, `--unplugs` times. A watcher
//!    on the query socket times each DEVICE `lost` to the next `reconnected`.
//! 2. **Line errors.** The daemon's link (in this process, its own code) polls a
//!    `buyofu-sim --max --noise 0` in lock step, twice: once on a clean line, once with
//!    `--line-errors RATE`, each for `--line-minutes` of 30 fps frames. In lock step every
//!    poll is the next 1/30 s of motion however fast it comes, so the link polls at 300
//!    per second and is told that measurements are 1/30 s apart (`measurement_interval`):
//!    the plausibility check judges the motion at its real pace, and ten minutes of frames
//!    take about a minute. Each frame of the noisy run is aligned to the clean run (the
//!    clean frame that most of its samples equal); a sample accepted as valid that is more
//!    than 2 cm or 2° from the nearest of the aligned clean frame and its two neighbours
//!    (a record that arrives late lands in the next frame) is `bad_accepted`; `clean_kept`
//!    is the share of all samples that arrived valid and within those bounds.
//! 3. **SIGKILLs.** A take runs; `flush` is asked, then after a random 50–450 ms the daemon
//!    is killed (SIGKILL) and restarted. Frames of the take a raw watcher saw but the
//!    restarted daemon does not have are the loss (`worst_loss_ms` at 30 fps); frames the
//!    `flush` reported but that are missing are `lost_after_flush`.
//!
//! Every run uses the Flock output record `--format` (default the daemon's); shorter runs
//! for iterating: `--unplugs 0 --kills 0 --line-minutes 1`.

use crate::client::{Client, ClientError};
use anyhow::{bail, Context};
use buyofu::frame::Frame;
use buyofu::link::{self, LinkConfig, LinkEvent};
use buyofu::tracker::flock::{FlockSetup, Format};
use buyofu::tracker::{Protocol, Waits};
use rand::{Rng, SeedableRng};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

#[derive(clap::Args)]
pub struct Args {
    /// Unplugs of 1 s each.
    #[arg(long, default_value_t = 20)]
    unplugs: usize,
    /// Seconds from one unplug to the next.
    #[arg(long, default_value_t = 3.0)]
    spacing: f64,
    /// Byte error rate of the line-error run.
    #[arg(long, default_value_t = 1e-3)]
    line_errors: f64,
    /// Minutes of 30 fps frames in the line-error run.
    #[arg(long, default_value_t = 10.0)]
    line_minutes: f64,
    /// SIGKILLs during a take.
    #[arg(long, default_value_t = 5)]
    kills: usize,
    /// The Flock's output record (`[tracker.flock] format`), in every run; default the
    /// daemon's.
    #[arg(long, value_parser = parse_format)]
    format: Option<Format>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Keep the files (configuration, database, logs) in DIR.
    #[arg(long, value_name = "DIR")]
    keep: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

/// A format by its configuration name (`position_quaternion`).
fn parse_format(s: &str) -> Result<Format, String> {
    serde_json::from_value(Value::String(s.to_owned())).map_err(|_| {
        let names: Vec<String> = Format::ALL.iter().map(|&f| crate::bench::format_name(f)).collect();
        format!("unknown format '{s}' ({})", names.join(", "))
    })
}

const SENSORS: usize = 15;
const FPS: f64 = 30.0;
/// Polls per second of the lock-step line-error run.
const REPLAY_POLL_HZ: f64 = 300.0;
const POS_TOL_M: f32 = 0.02;
const ANG_TOL_DEG: f32 = 2.0;

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(a.spacing > 1.0, "--spacing {}: more than the 1 s each unplug lasts", a.spacing);
    anyhow::ensure!((0.0..=1.0).contains(&a.line_errors), "--line-errors {}: a probability", a.line_errors);
    let tmp;
    let dir = match &a.keep {
        Some(d) => {
            std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
            d.clone()
        }
        None => {
            tmp = tempfile::tempdir()?;
            tmp.path().to_path_buf()
        }
    };
    let format = a.format.unwrap_or(FlockSetup::default().format);
    let bins = Bins::find()?;
    let say = |m: &str| eprintln!("bench faults: {m}");

    say(&format!("format {}", json!(format)));
    say(&format!("{} unplugs, {} s apart", a.unplugs, a.spacing));
    let unplugs = unplug_run(&bins, &dir.join("unplugs"), format, a.unplugs, a.spacing)?;
    say(&format!("{} kills during a take", a.kills));
    let kills = kill_run(&bins, &dir.join("kills"), format, a.kills, a.seed)?;
    say(&format!("line errors at {}: {} min of frames, clean and noisy", a.line_errors, a.line_minutes));
    let frames = (a.line_minutes * 60.0 * FPS).round() as usize;
    let line = line_run(&bins, &dir.join("line"), format, frames, a.line_errors, a.seed)?;

    let mut times = unplugs.times.clone();
    times.sort_by(f64::total_cmp);
    let out = json!({
        "format": format,
        "unplugs": a.unplugs,
        "reconnected": unplugs.reconnected,
        "reconnect_p50_s": round3(percentile(&times, 0.50)),
        "reconnect_p99_s": round3(percentile(&times, 0.99)),
        "lost_notices": unplugs.lost,
        "bad_accepted": line.bad_accepted,
        "clean_kept": (line.clean_kept * 1e4).round() / 1e4,
        "implausible_samples": line.refused.implausible,
        "rejected_records": line.refused.rejected,
        "line_frames": line.frames,
        "kills": a.kills,
        "lost_after_flush": kills.lost_after_flush,
        "worst_loss_ms": kills.worst_loss_ms.round(),
    });
    if a.json {
        println!("{out}");
    } else {
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(ExitCode::SUCCESS)
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// The nearest-rank percentile of sorted values (NaN when there are none).
fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// The simulator and the daemon, beside this binary.
struct Bins {
    sim: PathBuf,
    daemon: PathBuf,
}

impl Bins {
    fn find() -> anyhow::Result<Bins> {
        let exe = std::env::current_exe().context("locating the buyofu binary")?;
        let find = |name: &str| {
            let p = exe.with_file_name(name);
            if p.is_file() {
                Ok(p)
            } else {
                bail!("{name} is not beside {}: build the workspace (cargo build --release --workspace)", exe.display())
            }
        };
        Ok(Bins { sim: find("buyofu-sim")?, daemon: find("buyofud")? })
    }
}

/// A child process killed when dropped.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

impl Proc {
    fn spawn(mut cmd: Command, log: &Path) -> anyhow::Result<Proc> {
        let f = std::fs::File::create(log).with_context(|| format!("creating {}", log.display()))?;
        cmd.stdin(Stdio::null()).stdout(f.try_clone()?).stderr(f);
        Ok(Proc(cmd.spawn().with_context(|| format!("starting {:?}", cmd.get_program()))?))
    }

    fn signal(&self, sig: libc::c_int) {
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(self.0.id() as libc::pid_t, sig) };
    }
}

/// A scene: the directory, the simulator on `tty`, a daemon configuration.
struct Scene {
    dir: PathBuf,
    tty: PathBuf,
    config: PathBuf,
}

impl Scene {
    fn new(dir: &Path, format: Format) -> anyhow::Result<Scene> {
        std::fs::create_dir_all(dir)?;
        let tty = dir.join("tty");
        let config = dir.join("buyofu.toml");
        let text = format!(
            "[daemon]\nrun_dir = {run:?}\ndb = {db:?}\ncontrol_group = \"\"\nlog = \"info,sled=warn\"\n\n[tracker]\nport = {tty:?}\n\n\
             [tracker.flock]\nformat = {format}\n",
            run = dir.join("run").display().to_string(),
            db = dir.join("db").display().to_string(),
            tty = tty.display().to_string(),
            format = json!(format),
        );
        std::fs::write(&config, text)?;
        Ok(Scene { dir: dir.to_path_buf(), tty, config })
    }

    fn sim(&self, bins: &Bins) -> anyhow::Result<Proc> {
        let mut c = Command::new(&bins.sim);
        c.args(["--protocol", "flock", "--sensors", "15", "--link"]).arg(&self.tty);
        let p = Proc::spawn(c, &self.dir.join("buyofu-sim.log"))?;
        wait_for(|| self.tty.exists(), Duration::from_secs(10), "the simulator's pty")?;
        Ok(p)
    }

    fn daemon(&self, bins: &Bins, n: usize) -> anyhow::Result<Proc> {
        let mut c = Command::new(&bins.daemon);
        c.arg("--config").arg(&self.config);
        Proc::spawn(c, &self.dir.join(format!("buyofud.{n}.log")))
    }

    fn socket(&self, name: &str) -> PathBuf {
        self.dir.join("run").join(name)
    }

    /// Connects once the daemon serves, then waits until frames flow.
    fn connected(&self, daemon: &mut Proc) -> anyhow::Result<Client> {
        let deadline = Instant::now() + Duration::from_secs(30);
        let mut c = loop {
            match Client::connect(&self.socket("control.sock")) {
                Ok(c) => break c,
                Err(ClientError::NoDaemon { .. }) if Instant::now() < deadline => {
                    if let Some(s) = daemon.0.try_wait()? {
                        bail!("buyofud exited ({s}); see the logs in {}", self.dir.display());
                    }
                    std::thread::sleep(Duration::from_millis(50));
                }
                Err(e) => return Err(e.into()),
            }
        };
        loop {
            let s = c.request(json!({"cmd": "status"}))?;
            if s["device"]["connected"] == true && s["frames_seen"].as_u64().unwrap_or(0) > 0 {
                return Ok(c);
            }
            if Instant::now() > deadline {
                bail!("the device did not connect: {s}");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// A watcher on the query socket in its own thread: every pushed object with its
    /// arrival time.
    fn watch(&self, frames: &str) -> anyhow::Result<mpsc::Receiver<(Instant, Value)>> {
        let mut w = Client::connect(&self.socket("query.sock"))?;
        w.request(json!({"cmd": "watch", "frames": frames, "motions": false}))?;
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            while let Ok(Some(v)) = w.line() {
                if tx.send((Instant::now(), v)).is_err() {
                    break;
                }
            }
        });
        Ok(rx)
    }
}

fn wait_for(mut ok: impl FnMut() -> bool, within: Duration, what: &str) -> anyhow::Result<()> {
    let deadline = Instant::now() + within;
    while !ok() {
        if Instant::now() > deadline {
            bail!("no {what} within {within:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

struct Unplugs {
    reconnected: usize,
    lost: usize,
    /// Seconds from each `lost` to the next `reconnected`.
    times: Vec<f64>,
}

fn unplug_run(bins: &Bins, dir: &Path, format: Format, n: usize, spacing: f64) -> anyhow::Result<Unplugs> {
    let scene = Scene::new(dir, format)?;
    let sim = scene.sim(bins)?;
    let mut daemon = scene.daemon(bins, 0)?;
    scene.connected(&mut daemon)?;
    let rx = scene.watch("none")?;
    let start = Instant::now();
    let mut r = Unplugs { reconnected: 0, lost: 0, times: Vec::new() };
    let mut lost_at: Option<Instant> = None;
    let mut sent = 0;
    let end = start + Duration::from_secs_f64(spacing * n as f64) + Duration::from_secs(10);
    while Instant::now() < end && !(sent == n && r.reconnected == n) {
        let next = start + Duration::from_secs_f64(spacing * sent as f64);
        if sent < n && Instant::now() >= next {
            sim.signal(libc::SIGUSR1);
            sent += 1;
        }
        let until = if sent < n { next.max(Instant::now()) + Duration::from_millis(5) } else { end };
        let Ok((t, v)) = rx.recv_timeout(until.saturating_duration_since(Instant::now())) else { continue };
        if v["class"] != "DEVICE" {
            continue;
        }
        match v["event"].as_str() {
            Some("lost") => {
                r.lost += 1;
                lost_at = Some(t);
            }
            Some("reconnected") => {
                r.reconnected += 1;
                if let Some(l) = lost_at.take() {
                    r.times.push(t.duration_since(l).as_secs_f64());
                }
            }
            _ => {}
        }
    }
    daemon.signal(libc::SIGTERM);
    let _ = daemon.0.wait();
    Ok(r)
}

struct Kills {
    lost_after_flush: u64,
    worst_loss_ms: f64,
}

fn kill_run(bins: &Bins, dir: &Path, format: Format, n: usize, seed: u64) -> anyhow::Result<Kills> {
    let scene = Scene::new(dir, format)?;
    let _sim = scene.sim(bins)?;
    let mut rng = rand::rngs::SmallRng::seed_from_u64(seed);
    let mut k = Kills { lost_after_flush: 0, worst_loss_ms: 0.0 };
    for i in 0..n {
        let mut daemon = scene.daemon(bins, i)?;
        let mut c = scene.connected(&mut daemon)?;
        let rx = scene.watch("raw")?;
        let take = c.request(json!({"cmd": "take.start", "actor": "bench"}))?["take"].clone();
        let mut seen = 0u64;
        let mut drain = |until: Instant| {
            while let Ok((_, v)) = rx.recv_timeout(until.saturating_duration_since(Instant::now())) {
                if v["class"] == "FRAME" && v["take"] == take {
                    seen = seen.max(v["seq"].as_u64().unwrap_or(0) + 1);
                }
            }
        };
        drain(Instant::now() + Duration::from_millis(1500));
        let flushed = c.request(json!({"cmd": "flush"}))?["frames"].as_u64().context("flush: no frame count")?;
        drain(Instant::now() + Duration::from_millis(rng.gen_range(50..450)));
        daemon.signal(libc::SIGKILL);
        let _ = daemon.0.wait();
        drop(daemon);
        let mut restarted = scene.daemon(bins, 100 + i)?;
        let mut q = loop {
            match Client::connect(&scene.socket("query.sock")) {
                Ok(q) => break q,
                Err(ClientError::NoDaemon { .. }) => std::thread::sleep(Duration::from_millis(50)),
                Err(e) => return Err(e.into()),
            }
        };
        let takes = q.request(json!({"cmd": "takes"}))?;
        let stored = takes["takes"]
            .as_array()
            .and_then(|t| t.iter().find(|t| t["id"] == take))
            .and_then(|t| t["frames"].as_u64())
            .context("the killed take is not listed")?;
        k.lost_after_flush += flushed.saturating_sub(stored);
        k.worst_loss_ms = k.worst_loss_ms.max(seen.saturating_sub(stored) as f64 * 1000.0 / FPS);
        restarted.signal(libc::SIGTERM);
        let _ = restarted.0.wait();
    }
    Ok(k)
}

struct Line {
    bad_accepted: u64,
    clean_kept: f64,
    refused: Refused,
    frames: usize,
}

fn line_run(bins: &Bins, dir: &Path, format: Format, frames: usize, rate: f64, seed: u64) -> anyhow::Result<Line> {
    std::fs::create_dir_all(dir)?;
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build()?;
    // The clean run has a margin so that every noisy frame finds its clean one.
    let run = Replay { bins, dir, format, seed, rt: &rt };
    let (clean, _) = run.frames("clean", frames + REALIGN_WINDOW as usize, 0.0)?;
    let (noisy, refused) = run.frames("noisy", frames, rate)?;
    let mut bad = 0u64;
    let mut kept = 0u64;
    let mut offset: isize = 0;
    for (j, f) in noisy.iter().enumerate() {
        let o = align(f, &clean, j as isize, offset);
        if o != offset && std::env::var_os("BUYOFU_BENCH_DEBUG").is_some() {
            eprintln!("frame {j}: offset {offset} -> {o}");
        }
        offset = o;
        let at = |d: isize| clean.get((j as isize + offset + d).max(0) as usize);
        for (i, s) in f.samples().iter().enumerate().filter(|(_, s)| s.valid) {
            let close = (-1..=1).filter_map(at).any(|c| {
                let r = c.samples()[i];
                r.pose.pos.distance(s.pose.pos) <= POS_TOL_M
                    && r.pose.rot.angle_between(s.pose.rot).to_degrees() <= ANG_TOL_DEG
            });
            if close {
                kept += 1;
            } else {
                bad += 1;
                if std::env::var_os("BUYOFU_BENCH_DEBUG").is_some() {
                    if let Some(c) = at(0) {
                        let r = c.samples()[i];
                        eprintln!(
                            "bad: frame {j} sensor {i}: {:.3} m, {:.2} deg",
                            r.pose.pos.distance(s.pose.pos),
                            r.pose.rot.angle_between(s.pose.rot).to_degrees()
                        );
                    }
                }
            }
        }
    }
    Ok(Line {
        bad_accepted: bad,
        clean_kept: kept as f64 / (noisy.len() * SENSORS).max(1) as f64,
        refused,
        frames: noisy.len(),
    })
}

/// The offset (clean index − noisy index) at which most of `f`'s valid samples equal the
/// clean frame's: near `prev` when most match there, else anywhere within
/// [`REALIGN_WINDOW`] (a start-up dialogue run again on the noisy line moves the
/// measurements on); `prev` when no frame matches at all.
fn align(f: &Frame, clean: &[Frame], j: isize, prev: isize) -> isize {
    let score = |o: isize| {
        let Some(c) = clean.get((j + o).max(0) as usize) else { return 0 };
        f.samples().iter().zip(c.samples()).filter(|(a, b)| a.valid && a.pose.pos.distance(b.pose.pos) < 1e-5).count()
    };
    let best = |range: &mut dyn Iterator<Item = isize>| {
        range.map(|o| (score(o), -(o - prev).abs(), o)).max().map_or((0, prev), |(s, _, o)| (s, o))
    };
    let (near, o) = best(&mut (-3..=3).map(|d| prev + d));
    if 2 * near > f.valid_count() {
        return o;
    }
    match best(&mut (-REALIGN_WINDOW..=REALIGN_WINDOW).map(|d| prev + d)) {
        (s, o) if 2 * s > f.valid_count() => o,
        _ => prev,
    }
}

/// How far (in frames) the alignment looks when it lost the noisy run.
const REALIGN_WINDOW: isize = 400;

/// What the link refused in a run: samples found implausible, records rejected by the lexer.
struct Refused {
    implausible: u64,
    rejected: u64,
}

/// The lock-step runs of the simulator through the link.
struct Replay<'a> {
    bins: &'a Bins,
    dir: &'a Path,
    format: Format,
    seed: u64,
    rt: &'a tokio::runtime::Runtime,
}

impl Replay<'_> {
    /// One run: `frames` frames at byte error rate `errors`, and what the link refused.
    fn frames(&self, name: &str, frames: usize, errors: f64) -> anyhow::Result<(Vec<Frame>, Refused)> {
        let Replay { bins, dir, format, seed, rt } = *self;
        let tty = dir.join(format!("{name}.tty"));
        let mut c = Command::new(&bins.sim);
        c.args(["--protocol", "flock", "--sensors", "15", "--max", "--rate", "30", "--noise", "0"])
            .args(["--seed", &seed.to_string(), "--line-errors", &errors.to_string(), "--link"])
            .arg(&tty);
        let _sim = Proc::spawn(c, &dir.join(format!("{name}.sim.log")))?;
        wait_for(|| tty.exists(), Duration::from_secs(10), "the simulator's pty")?;
        let mut cfg = LinkConfig::new(tty.to_str().context("a UTF-8 path")?, Protocol::Flock, SENSORS);
        cfg.fps = REPLAY_POLL_HZ;
        // Only the budget check reads it: a pty carries any rate.
        cfg.baud = 2_000_000;
        cfg.waits = Waits::short();
        cfg.flock.format = format;
        cfg.measurement_interval = Some(Duration::from_secs_f64(1.0 / FPS));
        let (tx, rx) = crossbeam_channel::bounded(4096);
        let h = {
            let _g = rt.enter();
            link::spawn(cfg, tx)?
        };
        let mut out = Vec::with_capacity(frames);
        let deadline = Instant::now() + Duration::from_secs_f64(frames as f64 / REPLAY_POLL_HZ * 4.0 + 30.0);
        while out.len() < frames {
            match rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
                Ok(LinkEvent::Frame(f)) => out.push(f),
                Ok(LinkEvent::Device(_)) => {}
                Err(_) => bail!("{name} run: {} of {frames} frames in time; see {}", out.len(), dir.display()),
            }
        }
        let stats = h.stats.snapshot();
        rt.block_on(h.stop())?;
        Ok((out, Refused { implausible: stats.implausible_samples, rejected: stats.rejected_records }))
    }
}
