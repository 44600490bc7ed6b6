//! `buyofu export --db`: a take, a frame range of a take or a basic motion as BVH or CSV
//! ([`buyofu::export`]); and the hits of an offline `search --export DIR`.

use anyhow::Context;
use buyofu::export::{self, Format, FrameKind, What};
use buyofu::pipeline::PipelineConfig;
use buyofu::standardize::StandardModel;
use buyofu::store::{MotionId, Store, TakeId};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("what").required(true).args(["take", "motion"])))]
pub struct Args {
    /// Database directory (offline: no daemon on it).
    #[arg(long)]
    db: PathBuf,
    /// A take (all its frames, or --from/--to).
    #[arg(long)]
    take: Option<u64>,
    /// First frame of the take (default 0).
    #[arg(long, requires = "take")]
    from: Option<u64>,
    /// One past the last frame (default: the take's end).
    #[arg(long, requires = "take")]
    to: Option<u64>,
    /// A basic motion: exactly its frames [start, end).
    #[arg(long, conflicts_with_all = ["from", "to"])]
    motion: Option<u64>,
    /// bvh or csv.
    #[arg(long, default_value = "bvh")]
    format: Format,
    /// raw (the tracker frame, as recorded) or standardized.
    #[arg(long, default_value = "raw")]
    frame: FrameKind,
    /// A file, or an existing directory (the file is named after the take or motion).
    #[arg(long)]
    out: PathBuf,
}

/// The pipeline's rate and standardization (an offline database stores only its key
/// parameters, which export does not use).
fn settings() -> (PipelineConfig, StandardModel) {
    (PipelineConfig::default(), StandardModel::default())
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let store = crate::offline::open_store(&a.db)?;
    let (cfg, model) = settings();
    let what = match (a.take, a.motion) {
        (Some(t), _) => What::Take { take: TakeId(t), from: a.from, to: a.to },
        (None, Some(m)) => What::Motion(MotionId(m)),
        (None, None) => anyhow::bail!("export: give --take or --motion"),
    };
    let path = export::export(&store, what, a.format, a.frame, &cfg, &model, &a.out)?;
    eprintln!("wrote {}", path.display());
    Ok(ExitCode::SUCCESS)
}

/// Exports every hit of a `SEARCH` object into `dir` (created): a part search's hits as
/// their motions, a body search's as their takes' frame ranges. Returns the files written.
pub fn hits(
    store: &Store,
    search: &Value,
    dir: &Path,
    format: Format,
    kind: FrameKind,
) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let (cfg, model) = settings();
    let mut out = Vec::new();
    for h in search["hits"].as_array().into_iter().flatten() {
        let what = match h["motion"].as_u64() {
            Some(m) => What::Motion(MotionId(m)),
            None => {
                let take = h["take"].as_u64().context("a search hit without a take")?;
                let frames = h["frames"].as_array().context("a search hit without frames")?;
                let at = |i: usize| frames.get(i).and_then(Value::as_u64).context("a search hit's frames");
                What::Take { take: TakeId(take), from: Some(at(0)?), to: Some(at(1)?) }
            }
        };
        out.push(export::export(store, what, format, kind, &cfg, &model, dir)?);
    }
    Ok(out)
}
