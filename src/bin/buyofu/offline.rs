//! The offline `--db` commands: import, motions, rekey. They open the database directly,
//! so they work only when no daemon holds it; the store's lock says so clearly if one does.

use anyhow::Context;
use buyofu::import::{self, Importer, Outcome};
use buyofu::key::KeyParams;
use buyofu::pipeline::PipelineConfig;
use buyofu::standardize::StandardModel;
use buyofu::store::{MotionRecord, Store};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct ImportArgs {
    /// Database directory (created if missing).
    #[arg(long)]
    db: PathBuf,
    /// Label file: names and frame ranges of the files' basic motions.
    #[arg(long)]
    labels: Option<PathBuf>,
    /// BVH or AMC files (AMC files need a label row with skeleton=FILE.asf).
    files: Vec<PathBuf>,
}

#[derive(clap::Args)]
pub struct MotionsArgs {
    #[arg(long)]
    db: PathBuf,
    /// A JSON array of objects instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
pub struct RekeyArgs {
    #[arg(long)]
    db: PathBuf,
    /// Sample points per element.
    #[arg(long)]
    n: usize,
    /// Quantization levels.
    #[arg(long)]
    m: u8,
}

/// Opens the database for an offline command.
pub fn open_store(db: &std::path::Path) -> anyhow::Result<Store> {
    Store::open(db).with_context(|| format!("opening the database {}", db.display()))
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

/// The pipeline settings of the database (its n, m and ranges once set), else the defaults.
fn pipeline_for(store: &Store, model: &StandardModel) -> anyhow::Result<PipelineConfig> {
    let mut cfg = PipelineConfig::default();
    match store.params()? {
        Some((p, r)) => {
            cfg.n = p.n;
            cfg.m = p.m;
            cfg.ranges = Some(r);
        }
        None => store.set_params(cfg.key_params()?, cfg.ranges_or_default(model))?,
    }
    Ok(cfg)
}

pub fn import(a: ImportArgs) -> anyhow::Result<ExitCode> {
    let jobs = import::plan(&a.files, a.labels.as_deref())?;
    anyhow::ensure!(!jobs.is_empty(), "nothing to import: name files, or a label file that names them");
    // Everything is read and checked before anything is stored.
    let reading = bar(jobs.len() as u64, "reading ");
    let mut checked = Vec::with_capacity(jobs.len());
    for j in jobs {
        reading.set_message(j.file.display().to_string());
        checked.push(import::check(j, 30.0)?);
        reading.inc(1);
    }
    reading.finish_and_clear();
    let store = open_store(&a.db)?;
    let model = StandardModel::default();
    let cfg = pipeline_for(&store, &model)?;
    let importer = Importer { store: &store, cfg: &cfg, model: &model, names: true };
    let total: u64 = checked.iter().map(|c| c.recording.frames.len() as u64).sum();
    let progress = bar(total, "importing");
    let (mut imported, mut skipped, mut redone, mut motions, mut frames) = (0, 0, 0, 0, 0);
    for c in checked {
        progress.set_message(c.job.file.display().to_string());
        let before = progress.position();
        match importer.import(c, |done| progress.set_position(before + done))? {
            Outcome::Imported { frames: f, motions: m, redone: r, .. } => {
                imported += 1;
                frames += f;
                motions += m;
                redone += usize::from(r.is_some());
            }
            Outcome::Skipped { .. } => skipped += 1,
        }
    }
    progress.finish_and_clear();
    eprintln!(
        "imported {imported} files ({frames} frames, {motions} basic motions); {skipped} already imported, skipped; {redone} interrupted imports redone"
    );
    Ok(ExitCode::SUCCESS)
}

fn motion_json(m: &MotionRecord) -> serde_json::Value {
    serde_json::json!({
        "id": m.id.0, "take": m.take.0, "part": m.part.name(),
        "frames": [m.start, m.end], "source": m.source, "key": m.key.to_string(), "name": m.name,
    })
}

pub fn motions(a: MotionsArgs) -> anyhow::Result<ExitCode> {
    let store = open_store(&a.db)?;
    let all: Vec<MotionRecord> = store.all_motions()?.collect::<Result<_, _>>()?;
    if a.json {
        println!("{}", serde_json::Value::Array(all.iter().map(motion_json).collect()));
        return Ok(ExitCode::SUCCESS);
    }
    println!("{:>8} {:>6} {:<10} {:>15} {:<9} {:<32} name", "id", "take", "part", "frames", "source", "key");
    for m in &all {
        let src = serde_json::to_value(m.source).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default();
        println!(
            "{:>8} {:>6} {:<10} {:>15} {:<9} {:<32} {}",
            m.id.0,
            m.take.0,
            m.part.name(),
            format!("{}..{}", m.start, m.end),
            src,
            m.key.to_string(),
            m.name.as_deref().unwrap_or("")
        );
    }
    eprintln!("{} basic motions", all.len());
    Ok(ExitCode::SUCCESS)
}

pub fn rekey(a: RekeyArgs) -> anyhow::Result<ExitCode> {
    let params = KeyParams::new(a.n, a.m)?;
    let store = open_store(&a.db)?;
    let model = StandardModel::default();
    let cfg = pipeline_for(&store, &model)?;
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
