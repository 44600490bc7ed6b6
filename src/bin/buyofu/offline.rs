//! The offline `--db` commands: import, motions, rekey. They open the database directly,
//! so they work only when no daemon holds it; the store's lock says so clearly if one does.

use anyhow::Context;
use buyofu::import::{self, Importer, Outcome};
use buyofu::key::KeyParams;
use buyofu::pipeline::PipelineConfig;
use buyofu::standardize::StandardModel;
use buyofu::store::{MotionRecord, Store, StoreError};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct ImportArgs {
    /// Database directory (created if missing).
    #[arg(long)]
    db: PathBuf,
    /// Label file: names and frame ranges of the files' basic motions.
    #[arg(long)]
    labels: Option<PathBuf>,
    /// The user's own site mapping for every file whose label rows name no sites= file.
    #[arg(long, value_name = "FILE.toml")]
    sites: Option<PathBuf>,
    /// BVH or AMC files, or directories (their .bvh files, recursively; AMC files need a
    /// label row with skeleton=FILE.asf).
    files: Vec<PathBuf>,
}

#[derive(clap::Args)]
pub struct MotionsArgs {
    /// Database directory (offline); without it, the daemon's query socket answers.
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// Only this take's motions.
    #[arg(long)]
    pub take: Option<u64>,
    /// Only motions of exactly this name.
    #[arg(long)]
    pub name: Option<String>,
    #[arg(long)]
    pub part: Option<buyofu::part::Part>,
    /// At most this many.
    #[arg(long)]
    pub limit: Option<usize>,
    /// JSON (offline: one array; from the daemon: one motion object a line).
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args)]
pub struct RekeyArgs {
    /// Database directory (offline); without it, the daemon re-keys its database.
    #[arg(long)]
    pub db: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
    /// Sample points per element.
    #[arg(long)]
    pub n: usize,
    /// Quantization levels.
    #[arg(long)]
    pub m: u8,
}

/// `--db` names a database that a running daemon holds: the socket is the way in.
#[derive(Debug, thiserror::Error)]
#[error("the database {dir} is held by a running buyofud{pid}: use the daemon's socket (drop --db) or stop it")]
pub struct DbHeld {
    dir: String,
    pid: String,
}

/// Opens the database for an offline command.
pub fn open_store(db: &Path) -> anyhow::Result<Store> {
    match Store::open(db) {
        Err(StoreError::InUse { dir }) => {
            let pid = lock_holder(&dir.join("db")).map(|p| format!(" (pid {p})")).unwrap_or_default();
            Err(DbHeld { dir: dir.display().to_string(), pid }.into())
        }
        r => r.with_context(|| format!("opening the database {}", db.display())),
    }
}

/// The pid holding a lock on `file`, from /proc/locks (Linux; `None` elsewhere or when the
/// holder is not visible, e.g. in another pid namespace).
fn lock_holder(file: &Path) -> Option<u32> {
    use std::os::unix::fs::MetadataExt;
    let ino = std::fs::metadata(file).ok()?.ino();
    let locks = std::fs::read_to_string("/proc/locks").ok()?;
    // "1: FLOCK  ADVISORY  WRITE 4242 fd:01:1234567 0 EOF"
    locks.lines().find_map(|l| {
        let f: Vec<&str> = l.split_whitespace().collect();
        let (pid, dev_ino) = (f.get(4)?, f.get(5)?);
        let lock_ino: u64 = dev_ino.rsplit(':').next()?.parse().ok()?;
        (lock_ino == ino).then(|| pid.parse().ok()).flatten()
    })
}

/// A progress bar on a terminal, nothing otherwise.
fn bar(len: u64, what: &str) -> ProgressBar {
    let target =
        if std::io::stderr().is_terminal() { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() };
    let b = ProgressBar::with_draw_target(Some(len), target);
    let style = ProgressStyle::with_template(&format!("{what} {{bar:40}} {{pos}}/{{len}} {{msg}} ({{eta}})"))
        .unwrap_or_else(|_| ProgressStyle::default_bar());
    b.set_style(style);
    b
}

/// The pipeline settings and standard model of the configuration (`--config`, else
/// /etc/buyofu/buyofu.toml if it exists, else the built-in defaults), as the daemon reads
/// them: offline commands key, cut and standardize as a daemon on that configuration does.
pub fn settings(config: Option<&Path>) -> anyhow::Result<(PipelineConfig, StandardModel)> {
    let (c, _) = buyofu::daemon::config::Config::load_default(config)?;
    Ok((c.pipeline(), c.standard_model()?))
}

/// The configuration's pipeline settings with the database's n, m and ranges once set (a
/// new database takes the configuration's), as the daemon does.
fn pipeline_for(store: &Store, mut cfg: PipelineConfig, model: &StandardModel) -> anyhow::Result<PipelineConfig> {
    match store.params()? {
        Some((p, r)) => {
            if (p.n, p.m) != (cfg.n, cfg.m) || cfg.ranges.is_some_and(|cr| cr != r) {
                eprintln!(
                    "note: the database is keyed with n = {}, m = {} (and its ranges); the configuration's differ: \
                     the database's are used (change them with rekey)",
                    p.n, p.m
                );
            }
            cfg.n = p.n;
            cfg.m = p.m;
            cfg.ranges = Some(r);
        }
        None => store.set_params(cfg.key_params()?, cfg.ranges_or_default(model))?,
    }
    Ok(cfg)
}

pub fn import(a: ImportArgs, config: Option<&Path>) -> anyhow::Result<ExitCode> {
    let jobs = import::plan_with(&a.files, a.labels.as_deref(), a.sites.as_deref())?;
    anyhow::ensure!(!jobs.is_empty(), "nothing to import: name files or directories, or a label file that names them");
    let (base, model) = settings(config)?;
    let store = open_store(&a.db)?;
    let cfg = pipeline_for(&store, base, &model)?;
    let importer = Importer { store: &store, cfg: &cfg, model: &model, names: true };
    // Each file on its own: read and checked whole before anything of it is stored, a
    // failure reported and the next file taken.
    let progress = bar(jobs.len() as u64, "importing");
    let (mut imported, mut skipped, mut failed, mut redone, mut motions, mut frames) = (0, 0, 0, 0, 0, 0);
    for j in jobs {
        progress.set_message(j.file.display().to_string());
        let file = j.file.display().to_string();
        let result = import::check(j, 30.0).and_then(|c| importer.import(c, |_| {}));
        match result {
            Ok(Outcome::Imported { frames: f, motions: m, redone: r, .. }) => {
                imported += 1;
                frames += f;
                motions += m;
                redone += usize::from(r.is_some());
            }
            Ok(Outcome::Skipped { .. }) => skipped += 1,
            // The store itself failing is no file's fault: stop.
            Err(e @ import::ImportError::Store(_)) => return Err(e.into()),
            Err(e) => {
                failed += 1;
                let msg = e.to_string();
                // Errors of a file's own content already start with its name.
                let line = if msg.starts_with(&file) { msg } else { format!("{file}: {msg}") };
                progress.suspend(|| eprintln!("failed: {line}"));
            }
        }
        progress.inc(1);
    }
    progress.finish_and_clear();
    eprintln!(
        "imported {imported} files ({frames} frames, {motions} basic motions); {skipped} already imported, skipped; {failed} failed; {redone} interrupted imports redone"
    );
    Ok(if failed > 0 { ExitCode::FAILURE } else { ExitCode::SUCCESS })
}

/// The offline `motions`: the same objects as the daemon's `MOTIONS`, filtered alike.
pub fn motions(db: &Path, a: MotionsArgs) -> anyhow::Result<ExitCode> {
    let store = open_store(db)?;
    let mut all: Vec<MotionRecord> = store.all_motions()?.collect::<Result<_, _>>()?;
    all.retain(|m| {
        a.take.is_none_or(|t| m.take.0 == t)
            && a.part.is_none_or(|p| m.part == p)
            && a.name.as_ref().is_none_or(|n| m.name.as_ref() == Some(n))
    });
    all.truncate(a.limit.unwrap_or(usize::MAX));
    let objects: Vec<serde_json::Value> = all.iter().map(buyofu::daemon::json::motion).collect();
    if a.json {
        println!("{}", serde_json::Value::Array(objects));
        return Ok(ExitCode::SUCCESS);
    }
    crate::show::motions(&objects);
    eprintln!("{} basic motions", all.len());
    Ok(ExitCode::SUCCESS)
}

pub fn rekey(db: &Path, a: RekeyArgs, config: Option<&Path>) -> anyhow::Result<ExitCode> {
    let params = KeyParams::new(a.n, a.m)?;
    let (base, model) = settings(config)?;
    let store = open_store(db)?;
    let cfg = pipeline_for(&store, base, &model)?;
    let ranges = cfg.ranges_or_default(&model);
    let progress = bar(store.motion_count() as u64, "re-keying");
    let report =
        buyofu::rekey::rekey(&store, params, ranges, &cfg, &model, |done, _| progress.set_position(done as u64))?;
    progress.finish_and_clear();
    eprintln!(
        "re-keyed {} basic motions of {} takes with n = {}, m = {} ({} left as they were)",
        report.motions, report.takes, a.n, a.m, report.skipped
    );
    Ok(ExitCode::SUCCESS)
}
