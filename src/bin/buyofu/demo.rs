//! `buyofu demo`: the whole method on a simulated rig, in a temporary directory, in under a
//! minute. The simulator performs the synthetic kata on a pty (one run per actor, each
//! standing still first so that `calibrate` finds its reference pose), `buyofud` captures
//! it, and everything goes through the two sockets as an operator and a downstream program
//! would: calibrate, a take per actor, name the detected motions of two actors after the
//! simulator's ground truth (teacher data), rebuild the dictionary, then search every name
//! for the third actor and score it as the paper's Table 1.
//!
//! The truth's frames are the written BVH's; the simulator in lock step (`--max`, one
//! measurement per poll) makes take frame `s` measurement `s` of its run, so that frame
//! `s − still` of the BVH is what the daemon saw at `s`.

use crate::client::{req, Client, ClientError};
use anyhow::{bail, Context};
use buyofu::eval::{Report, Row};
use buyofu::labels::{self, LabelRow};
use buyofu::part::Part;
use serde_json::{json, Value};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[derive(clap::Args)]
pub struct Args {
    /// Keep the files (database, configuration, logs, BVH, truth) in DIR.
    #[arg(long, value_name = "DIR")]
    keep: Option<PathBuf>,
    /// Print the result as one JSON object.
    #[arg(long)]
    json: bool,
    /// How much faster than tempo 1 the kata is performed (1 = about 49 s an actor).
    #[arg(long, default_value_t = 4.0)]
    tempo: f64,
    /// Search mode for the third actor: exact, within:K, ranked:K, nearest[:R], knn[:K]
    /// (the evaluation's best: a vote of the nearest teacher motions).
    #[arg(long, default_value = "knn")]
    mode: String,
    /// Key the paper's way (n = m = 5, one site per part) instead of the evaluation's choice.
    #[arg(long)]
    paper_key: bool,
    /// The kata's seed (the same for every actor).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Then leave buyofud running on the demo's database, with the browser console on ADDR
    /// (default 127.0.0.1:8790) and a simulator performing the first actor's kata live, and
    /// print the console's URL (the files are kept).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8790")]
    web: Option<String>,
}

/// `buyofu eval`'s default key, picked on the Shorin-ryu sessions (README, Retrieval evaluation):
/// n = 8, m = 9, hand and forearm for each arm, both feet for the legs.
const CHOSEN_KEY: &str = "n = 8\nm = 9\n\n[pipeline.sites]\nhead = [\"head\"]\n\
    right_arm = [\"right_hand\", \"right_forearm\"]\nleft_arm = [\"left_hand\", \"left_forearm\"]\n\
    trunk = [\"chest\"]\nlegs = [\"right_foot\", \"left_foot\"]\n";

/// Actors in the simulator's order; the first two are teachers, the third the database.
const ACTORS: [&str; 3] = ["A1", "A2", "A3"];
/// Seconds each actor stands still before the kata: `calibrate` needs one.
const STILL_S: f64 = 2.0;
const FPS: f64 = 30.0;

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

fn check_interrupt() -> anyhow::Result<()> {
    if INTERRUPTED.load(Ordering::SeqCst) {
        bail!("interrupted");
    }
    Ok(())
}

/// Children and files of the demo, cleaned up however it ends.
struct Scene {
    dir: PathBuf,
    keep: bool,
    children: Vec<(String, Child)>,
}

impl Scene {
    fn spawn(&mut self, what: &str, mut cmd: Command, log: &Path) -> anyhow::Result<usize> {
        let out = std::fs::OpenOptions::new().create(true).append(true).open(log)?;
        let child = cmd
            .stdin(Stdio::null())
            .stdout(out.try_clone()?)
            .stderr(out)
            .spawn()
            .with_context(|| format!("starting {what}"))?;
        self.children.push((what.to_string(), child));
        Ok(self.children.len() - 1)
    }

    /// Waits for child `i` to exit by itself.
    fn wait(&mut self, i: usize, timeout: Duration) -> anyhow::Result<std::process::ExitStatus> {
        let deadline = Instant::now() + timeout;
        loop {
            check_interrupt()?;
            if let Some(s) = self.children[i].1.try_wait()? {
                return Ok(s);
            }
            if Instant::now() > deadline {
                bail!("{} did not finish within {timeout:?}", self.children[i].0);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// SIGTERM (the daemon closes its take and flushes), then SIGKILL if it lingers.
    fn stop(&mut self, i: usize) {
        let child = &mut self.children[i].1;
        if child.try_wait().ok().flatten().is_some() {
            return;
        }
        // SAFETY: kill(2) on our own child, which has not been reaped.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if child.try_wait().ok().flatten().is_some() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = child.kill();
        let _ = child.wait();
    }
}

impl Drop for Scene {
    fn drop(&mut self) {
        for i in 0..self.children.len() {
            self.stop(i);
        }
        if !self.keep {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// A binary installed beside this `buyofu`.
fn sibling(name: &str) -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the buyofu binary")?;
    let path = exe.with_file_name(name);
    if !path.is_file() {
        bail!(
            "{name} is not beside {} (expected {}): build the workspace, e.g. cargo build --release --workspace",
            exe.display(),
            path.display()
        );
    }
    Ok(path)
}

fn progress(json: bool, msg: &str) {
    if json {
        eprintln!("demo: {msg}");
    } else {
        println!("demo: {msg}");
    }
}

/// Frames of a BVH file (its `Frames:` line).
fn bvh_frames(path: &Path) -> anyhow::Result<u64> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    text.lines()
        .find_map(|l| l.trim().strip_prefix("Frames:").and_then(|n| n.trim().parse().ok()))
        .with_context(|| format!("{}: no Frames: line", path.display()))
}

/// Connects to a socket, waiting for the daemon to bind it.
fn connect(path: &Path, scene: &mut Scene, daemon: usize) -> anyhow::Result<Client> {
    let deadline = Instant::now() + Duration::from_secs(15);
    loop {
        check_interrupt()?;
        match Client::connect(path) {
            Ok(c) => return Ok(c),
            Err(ClientError::NoDaemon { .. }) if Instant::now() < deadline => {
                if let Some(s) = scene.children[daemon].1.try_wait()? {
                    bail!("buyofud exited ({s}) before serving; see {}", scene.dir.join("buyofud.log").display());
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            Err(e) => return Err(e.into()),
        }
    }
}

/// One detected motion with its place in the truth.
struct Motion {
    id: u64,
    part: Part,
    /// The truth name it overlaps most (none when it overlaps nothing).
    truth: Option<String>,
}

/// The truth segment of `part` that `[from, to)` (BVH frames) overlaps most.
fn truth_name(rows: &[&LabelRow], part: Part, from: i64, to: i64) -> Option<String> {
    rows.iter()
        .filter(|r| r.part == Some(part))
        .filter_map(|r| {
            let (a, b) = r.range?;
            let overlap = to.min(b as i64) - from.max(a as i64);
            (overlap > 0).then_some((overlap, &r.name))
        })
        .max_by_key(|(o, _)| *o)
        .map(|(_, n)| n.clone())
}

fn all_motions(q: &mut Client, take: u64) -> anyhow::Result<Vec<Value>> {
    let mut out = Vec::new();
    let mut cursor = Value::Null;
    loop {
        let v = q.request(json!({"cmd": "motions", "take": take, "limit": 1000, "cursor": cursor}))?;
        out.extend(v["motions"].as_array().cloned().unwrap_or_default());
        cursor = v["next"].clone();
        if cursor.is_null() {
            return Ok(out);
        }
    }
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    anyhow::ensure!(a.tempo.is_finite() && a.tempo > 0.0, "--tempo {}: must be positive", a.tempo);
    a.mode.parse::<buyofu::search::Mode>()?;
    let sim_bin = sibling("buyofu-sim")?;
    let daemon_bin = sibling("buyofud")?;
    // SAFETY: the handler only stores to an atomic.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t);
    }
    let (dir, keep) = match &a.keep {
        Some(d) => {
            std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
            anyhow::ensure!(
                std::fs::read_dir(d)?.next().is_none(),
                "--keep {}: the directory must be empty (the demo makes a fresh database)",
                d.display()
            );
            (std::fs::canonicalize(d)?, true)
        }
        None => (tempfile::Builder::new().prefix("buyofu-demo-").tempdir()?.keep(), false),
    };
    let mut scene = Scene { dir: dir.clone(), keep, children: Vec::new() };
    let result = demo(&a, &mut scene, &sim_bin, &daemon_bin, started);
    if keep {
        progress(a.json, &format!("files kept in {}", dir.display()));
    }
    result
}

fn demo(a: &Args, scene: &mut Scene, sim_bin: &Path, daemon_bin: &Path, started: Instant) -> anyhow::Result<ExitCode> {
    let dir = scene.dir.clone();
    let (bvh, truth, tty, run_dir) = (dir.join("kata.bvh"), dir.join("truth.tsv"), dir.join("tty"), dir.join("run"));
    let sim_log = dir.join("buyofu-sim.log");
    // The performances and their ground truth, written once (no device run: --frames 0).
    let mut gen = Command::new(sim_bin);
    gen.args(["--actors", "3", "--frames", "0"])
        .arg("--tempo")
        .arg(a.tempo.to_string())
        .arg("--seed")
        .arg(a.seed.to_string())
        .arg("--write-bvh")
        .arg(&bvh)
        .arg("--truth")
        .arg(&truth)
        .arg("--link")
        .arg(dir.join("gen-tty"));
    let g = scene.spawn("buyofu-sim (writing the kata)", gen, &sim_log)?;
    let s = scene.wait(g, Duration::from_secs(30))?;
    anyhow::ensure!(s.success(), "buyofu-sim could not write the kata ({s}); see {}", sim_log.display());
    let rows = labels::read(&truth).with_context(|| format!("reading the truth {}", truth.display()))?;
    let bvh_of = |k: usize| dir.join(format!("kata-a{k}.bvh"));
    progress(
        a.json,
        &format!("kata written: 3 actors, tempo {}, truth {} ({} rows)", a.tempo, truth.display(), rows.len()),
    );

    let config = dir.join("buyofu.toml");
    let text = format!(
        "[daemon]\nrun_dir = {run:?}\ndb = {db:?}\ncontrol_group = \"\"\nlog = \"info,sled=warn\"\n\n\
         [tracker]\nport = {tty:?}\nfast_startup = true\nwatchdog_ms = 1000\nbackoff_max_ms = 200\n\n\
         [capture]\ncalibration_timeout_s = 10.0\n\n{web}[pipeline]\nboundaries = \"detected\"\n{key}",
        web = a.web.as_ref().map_or(String::new(), |w| format!("[web]\nlisten = {w:?}\n\n")),
        run = run_dir.display().to_string(),
        db = dir.join("db").display().to_string(),
        tty = tty.display().to_string(),
        key = if a.paper_key { "" } else { CHOSEN_KEY },
    );
    std::fs::write(&config, text)?;
    let mut d = Command::new(daemon_bin);
    d.arg("--config").arg(&config).env_remove("BUYOFU_LOG");
    let daemon = scene.spawn("buyofud", d, &dir.join("buyofud.log"))?;
    let mut control = connect(&run_dir.join("control.sock"), scene, daemon)?;
    let mut query = Some(connect(&run_dir.join("query.sock"), scene, daemon)?);
    progress(a.json, &format!("buyofud serving on {}", run_dir.display()));

    let still_frames = (STILL_S * FPS).round() as i64;
    let mut takes = Vec::new();
    let mut motions: Vec<Vec<Motion>> = Vec::new();
    for (k, actor) in ACTORS.iter().enumerate() {
        let t0 = Instant::now();
        let n = still_frames as u64 + bvh_frames(&bvh_of(k))?;
        let take =
            control.request(req("take.start", &[("actor", Some(json!(actor))), ("label", Some(json!("kata")))]))?;
        let take_id = take["take"].as_u64().context("take.start: no take id")?;
        let mut sim = Command::new(sim_bin);
        sim.arg("--source")
            .arg(bvh_of(k))
            .args(["--max", "--rate", "30"])
            .arg("--still")
            .arg(STILL_S.to_string())
            .arg("--frames")
            .arg(n.to_string())
            .arg("--link")
            .arg(&tty);
        let s = scene.spawn(&format!("buyofu-sim (actor {actor})"), sim, &sim_log)?;
        control.request(req("calibrate", &[("actor", Some(json!(actor)))]))?;
        let secs = n as f64 / FPS + 30.0;
        let status = scene.wait(s, Duration::from_secs_f64(secs))?;
        anyhow::ensure!(status.success(), "buyofu-sim for {actor} failed ({status}); see {}", sim_log.display());
        // The simulator lets its last frame reach the daemon before it goes.
        std::thread::sleep(Duration::from_millis(150));
        let stop = control.request(req("take.stop", &[]))?;
        let frames = stop["frames"].as_u64().unwrap_or(0);
        anyhow::ensure!(
            frames <= n && frames + 3 >= n,
            "take {take_id} has {frames} frames but the simulator made {n}: the truth would not line up"
        );
        // Frames the daemon did not store come before the first stored one.
        let shift = (n - frames) as i64 - still_frames;
        let own: Vec<&LabelRow> = rows.iter().filter(|r| r.file.ends_with(format!("kata-a{k}.bvh"))).collect();
        let q = query.as_mut().context("the query socket")?;
        let ms: Vec<Motion> = all_motions(q, take_id)?
            .into_iter()
            .filter_map(|m| {
                let part: Part = m["part"].as_str()?.parse().ok()?;
                let (from, to) = (m["frames"][0].as_i64()?, m["frames"][1].as_i64()?);
                Some(Motion { id: m["id"].as_u64()?, part, truth: truth_name(&own, part, from + shift, to + shift) })
            })
            .collect();
        progress(
            a.json,
            &format!(
                "actor {actor}: calibrated, take {take_id} of {frames} frames, {} basic motions detected ({:.1} s)",
                ms.len(),
                t0.elapsed().as_secs_f64()
            ),
        );
        takes.push(json!({"actor": actor, "take": take_id, "frames": frames, "motions": ms.len()}));
        motions.push(ms);
    }

    // Teacher data: the first two actors' motions named after the truth.
    let mut named = 0;
    for ms in &motions[..2] {
        for m in ms {
            if let Some(name) = &m.truth {
                control.request(req("name", &[("motion", Some(json!(m.id))), ("name", Some(json!(name)))]))?;
                named += 1;
            }
        }
    }
    progress(a.json, &format!("named {named} basic motions of {} and {} (teacher data)", ACTORS[0], ACTORS[1]));
    // A buyofud without the search commands: the same searches offline, on its database.
    let mut offline: Option<buyofu::store::Store> = None;
    match control.request(req("dictionary.rebuild", &[])) {
        Ok(_) => progress(a.json, "dictionary rebuilt"),
        Err(ClientError::Refused { code, .. }) if code == "unknown_command" => {
            progress(a.json, "this buyofud has no search commands: stopping it and searching its database offline");
            drop((control, query));
            scene.stop(daemon);
            let store = crate::offline::open_store(&dir.join("db"))?;
            buyofu::dictionary::Dictionary::rebuild(&store, buyofu::dictionary::DEFAULT_THRESHOLD)?;
            offline = Some(store);
            query = None;
        }
        Err(e) => return Err(e.into()),
    }

    // The third actor: every name of its truth searched, per part.
    let database = &motions[2];
    let take3 = takes[2]["take"].as_u64().unwrap_or(0);
    let truth_of: HashMap<u64, &str> = database.iter().filter_map(|m| Some((m.id, m.truth.as_deref()?))).collect();
    let mut wanted: BTreeMap<(String, Part), usize> = BTreeMap::new();
    for m in database {
        if let Some(t) = &m.truth {
            *wanted.entry((t.clone(), m.part)).or_default() += 1;
        }
    }
    // A search offline keys as the daemon on the demo's configuration would.
    let settings = crate::offline::settings(Some(&config))?;
    let mut by_name: BTreeMap<String, Row> = BTreeMap::new();
    for ((name, part), appearances) in &wanted {
        let r = match (&mut query, &offline) {
            (Some(q), _) => q.request(req(
                "search",
                &[
                    ("name", Some(json!(name))),
                    ("part", Some(json!(part.name()))),
                    ("mode", Some(json!(a.mode))),
                    ("limit", Some(json!(1000))),
                ],
            )),
            (None, Some(store)) => offline_search(store, name, *part, &a.mode, &settings),
            (None, None) => unreachable!("one way to search"),
        };
        let hits: Vec<u64> = match r {
            Ok(v) => v["hits"]
                .as_array()
                .into_iter()
                .flatten()
                .filter(|h| h["take"].as_u64() == Some(take3))
                .filter_map(|h| h["motion"].as_u64())
                .collect(),
            // A name whose words the teachers never used for this part retrieves nothing.
            Err(ClientError::Refused { code, .. }) if code == "unknown_word" || code == "blank_key" => Vec::new(),
            Err(e) => return Err(e.into()),
        };
        let correct = hits.iter().filter(|id| truth_of.get(id) == Some(&name.as_str())).count();
        let row = by_name.entry(name.clone()).or_insert_with(|| Row {
            name: name.clone(),
            appearances: 0,
            retrieved: 0,
            correct: 0,
            faults: 0,
        });
        row.appearances += appearances;
        row.retrieved += hits.len();
        row.correct += correct;
        row.faults += hits.len() - correct;
    }
    let rows: Vec<Row> = by_name.into_values().collect();
    let sum = |f: fn(&Row) -> usize| rows.iter().map(f).sum::<usize>() as f64;
    let (app, ret, cor) = (sum(|r| r.appearances), sum(|r| r.retrieved), sum(|r| r.correct));
    let report = Report {
        mode: a.mode.clone(),
        part: "per part".into(),
        recall: if app > 0.0 { cor / app } else { 0.0 },
        precision: if ret > 0.0 { cor / ret } else { 0.0 },
        p_at_r: None,
        map: None,
        rows,
    };
    let seconds = started.elapsed().as_secs_f64();
    let web = match (&a.web, &query) {
        (Some(_), Some(_)) => Some(leave_running(scene, sim_bin, daemon, &bvh_of(0), &tty, &run_dir)?),
        (Some(_), None) => {
            progress(a.json, "--web: this buyofud has no search commands; it was stopped, so no console");
            None
        }
        (None, _) => None,
    };
    if a.json {
        let mut v = json!({"finished": true, "seconds": seconds, "takes": takes, "named": named, "table": report});
        if let Some(w) = &web {
            v["web"] = json!({"url": w.url, "buyofud_pid": w.daemon, "sim_pid": w.sim, "dir": scene.dir});
        }
        println!("{v}");
    } else {
        println!();
        println!(
            "Table 1: every name of {} searched with the dictionary of {} and {}",
            ACTORS[2], ACTORS[0], ACTORS[1]
        );
        print_table(&report);
        println!();
        println!("{}", by_hand(&a.mode));
        println!("done in {seconds:.1} s");
        if let Some(w) = &web {
            println!();
            println!("The browser console: {}", w.url);
            println!(
                "buyofud (pid {}) serves the demo's database in {}, buyofu-sim (pid {}) performs live; \
                 stop them with: kill {} {}",
                w.daemon,
                scene.dir.display(),
                w.sim,
                w.daemon,
                w.sim
            );
            println!("buyofu commands reach it with --socket-dir {}", run_dir.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// What `--web` left running.
struct LeftRunning {
    url: String,
    daemon: u32,
    sim: u32,
}

/// `--web`: buyofud keeps running with its console, a simulator performs the first actor's
/// kata on its port again and again, and the files stay.
fn leave_running(
    scene: &mut Scene,
    sim_bin: &Path,
    daemon: usize,
    bvh: &Path,
    tty: &Path,
    run_dir: &Path,
) -> anyhow::Result<LeftRunning> {
    let mut sim = Command::new(sim_bin);
    sim.arg("--source").arg(bvh).args(["--still", "2", "--rate", "30", "--link"]).arg(tty);
    let s = scene.spawn("buyofu-sim (live)", sim, &scene.dir.join("buyofu-sim.log"))?;
    let url = std::fs::read_to_string(run_dir.join(buyofu::daemon::web::URL_FILE))
        .context("reading the console's URL (web-url in the run directory)")?;
    let token = std::fs::read_to_string(run_dir.join(buyofu::daemon::web::TOKEN_FILE))
        .context("reading the console's token (web-token in the run directory)")?;
    scene.keep = true;
    // Taken out of the scene, so that it does not stop them (s comes after daemon).
    let sim = scene.children.remove(s).1;
    let d = scene.children.remove(daemon).1;
    Ok(LeftRunning { url: format!("{}#token={}", url.trim(), token.trim()), daemon: d.id(), sim: sim.id() })
}

/// Table 1, columns as wide as the names.
fn print_table(r: &Report) {
    let mut t = crate::table::Table::new(&["name", ">appearances", ">retrieved", ">correct", ">faults"]);
    for row in &r.rows {
        let cells = [row.appearances, row.retrieved, row.correct, row.faults].map(|n| n.to_string());
        t.row(std::iter::once(row.name.clone()).chain(cells).collect());
    }
    let total = |f: fn(&Row) -> usize| r.rows.iter().map(f).sum::<usize>().to_string();
    t.row(vec![
        "total".into(),
        total(|x| x.appearances),
        total(|x| x.retrieved),
        total(|x| x.correct),
        total(|x| x.faults),
    ]);
    println!("mode {}, {}", r.mode, r.part);
    t.print();
    println!("recall {:.3}, precision {:.3}", r.recall, r.precision);
}

/// One search on the database itself, its errors coded as the daemon's.
fn offline_search(
    store: &buyofu::store::Store,
    name: &str,
    part: Part,
    mode: &str,
    settings: &(buyofu::pipeline::PipelineConfig, buyofu::standardize::StandardModel),
) -> Result<Value, ClientError> {
    let q = crate::online::SearchQuery {
        name: Some(name.into()),
        like: None,
        key: None,
        take: None,
        part: Some(part.name().into()),
        mode: Some(mode.into()),
        limit: Some(usize::MAX),
        json: true,
    };
    crate::search::search(store, &q, settings).map_err(|e| {
        match e.downcast_ref::<buyofu::daemon::protocol::ProtoError>() {
            Some(p) => ClientError::Refused { code: p.code.as_str().into(), message: p.message.clone() },
            None => ClientError::Refused { code: "internal".into(), message: format!("{e:#}") },
        }
    })
}

/// The commands that do the same by hand.
fn by_hand(mode: &str) -> String {
    format!(
        "By hand (a simulator per actor on a pty, buyofud on it, buyofu in another terminal):
  buyofu-sim --actors 3 --tempo 4 --write-bvh kata.bvh --truth truth.tsv --frames 0
  buyofud --config buyofu.toml   # the demo's own: [pipeline] boundaries = \"detected\", its key (--keep DIR keeps it)
  export BUYOFU_RUN_DIR=/tmp/run
  buyofu take start --actor A1 --label kata
  buyofu-sim --source kata-a0.bvh --still 2 --max --rate 30 --link /tmp/tty &
  buyofu calibrate --actor A1
  buyofu take stop                      # when the kata is over; then A2, A3 the same way
  buyofu motions --take 1               # name each after truth.tsv:
  buyofu name --motion 7 'Yoi > JodanAgeUke'
  buyofu dictionary rebuild
  buyofu search 'Yoi > JodanAgeUke' --part right_arm --mode {mode}"
    )
}
