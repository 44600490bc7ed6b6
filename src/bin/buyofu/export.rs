//! `buyofu export`: a take, a frame range of a take or a basic motion as BVH or CSV
//! ([`buyofu::export`]), offline with `--db` or through the daemon's query socket
//! (`export`, docs/PROTOCOL.md); and the hits of `search --export DIR`, either way. Both
//! ways write the same files: the same names ([`export::file_name`]) and the same bytes (the
//! daemon's reply carries the text [`export::write`] gives, in pages of whole lines).

use crate::client::{req, Client, Socket, SocketArgs};
use anyhow::Context;
use buyofu::export::{self, Format, FrameKind, What};
use buyofu::pipeline::PipelineConfig;
use buyofu::standardize::StandardModel;
use buyofu::store::{MotionId, Store, TakeId};
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("what").required(true).args(["take", "motion"])))]
pub struct Args {
    /// Database directory (offline: no daemon on it); without it, the daemon's query
    /// socket exports.
    #[arg(long)]
    db: Option<PathBuf>,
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

/// Where exports come from: the database itself, or a running daemon.
pub enum Source {
    /// The database, with the configuration's rate and standardization
    /// ([`crate::offline::settings`]: what a daemon on it uses).
    Offline(Store, PipelineConfig, StandardModel),
    Online(Client),
}

impl Source {
    /// Exports `what` to `out` (a file, or an existing directory that gets the file's own
    /// name); the path written.
    pub fn export(&mut self, what: What, format: Format, kind: FrameKind, out: &Path) -> anyhow::Result<PathBuf> {
        match self {
            Source::Offline(store, cfg, model) => Ok(export::export(store, what, format, kind, cfg, model, out)?),
            Source::Online(c) => online(c, what, format, kind, out),
        }
    }
}

/// The query socket's `export` request for `what`.
fn request(what: What, format: Format, kind: FrameKind) -> Value {
    let (take, from, to, motion) = match what {
        What::Take { take, from, to } => (Some(take.0), from, to, None),
        What::Motion(m) => (None, None, None, Some(m.0)),
    };
    req(
        "export",
        &[
            ("take", take.map(Value::from)),
            ("from", from.map(Value::from)),
            ("to", to.map(Value::from)),
            ("motion", motion.map(Value::from)),
            ("format", Some(json!(format.extension()))),
            ("frame", Some(json!(kind.to_string()))),
        ],
    )
}

/// The file being written through the daemon.
type Out = Option<(PathBuf, std::io::BufWriter<std::fs::File>)>;

/// One file through the daemon: its pages, written one after the other; a file left
/// half-written by a failure is removed.
fn online(c: &mut Client, what: What, format: Format, kind: FrameKind, out: &Path) -> anyhow::Result<PathBuf> {
    let mut file: Out = None;
    let result = pages(c, request(what, format, kind), out, &mut file);
    let Some((path, w)) = file else {
        return result.map(|_| out.to_path_buf());
    };
    let done = result.and_then(|_| {
        let f = w.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()?;
        Ok(())
    });
    match done {
        Ok(()) => Ok(path),
        Err(e) => {
            let _ = std::fs::remove_file(&path);
            Err(e.context(format!("exporting to {}", path.display())))
        }
    }
}

/// Asks for page after page of `r`, writing each into `file` (created at the first).
fn pages(c: &mut Client, mut r: Value, out: &Path, file: &mut Out) -> anyhow::Result<()> {
    let mut offset = 0u64;
    loop {
        r["offset"] = json!(offset);
        let v = c.request(r.clone())?;
        let f = v["files"].get(0).context("an EXPORT reply without files")?;
        let text = f["text"].as_str().context("an EXPORT file without text")?;
        if f["offset"].as_u64() != Some(offset) {
            anyhow::bail!("the daemon sent the page at {} for offset {offset}", f["offset"]);
        }
        if file.is_none() {
            let name = f["file"].as_str().context("an EXPORT file without a name")?;
            // A plain file name, nothing that climbs out of the folder.
            anyhow::ensure!(
                Path::new(name).file_name().is_some_and(|n| n == name),
                "the daemon named the file {name:?}: not a plain file name"
            );
            let path = if out.is_dir() { out.join(name) } else { out.to_path_buf() };
            let w = std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
            *file = Some((path, std::io::BufWriter::new(w)));
        }
        let (path, w) = file.as_mut().context("no file to write")?;
        w.write_all(text.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
        match f["next"].as_u64() {
            Some(n) if n > offset => offset = n,
            Some(n) => anyhow::bail!("the daemon's next page ({n}) is not past offset {offset}"),
            None => return Ok(()),
        }
    }
}

pub fn run(a: Args, s: &SocketArgs) -> anyhow::Result<ExitCode> {
    let what = match (a.take, a.motion) {
        (Some(t), _) => What::Take { take: TakeId(t), from: a.from, to: a.to },
        (None, Some(m)) => What::Motion(MotionId(m)),
        (None, None) => anyhow::bail!("export: give --take or --motion"),
    };
    let mut src = match &a.db {
        Some(db) => {
            let (cfg, model) = crate::offline::settings(s.config.as_deref())?;
            Source::Offline(crate::offline::open_store(db)?, cfg, model)
        }
        None => Source::Online(s.connect(Socket::Query)?),
    };
    let path = src.export(what, a.format, a.frame, &a.out)?;
    eprintln!("wrote {}", path.display());
    Ok(ExitCode::SUCCESS)
}

/// What a search hit stands for: a part search's hit its motion, a body search's its
/// take's frame range.
fn hit(h: &Value) -> anyhow::Result<What> {
    Ok(match h["motion"].as_u64() {
        Some(m) => What::Motion(MotionId(m)),
        None => {
            let take = h["take"].as_u64().context("a search hit without a take")?;
            let frames = h["frames"].as_array().context("a search hit without frames")?;
            let at = |i: usize| frames.get(i).and_then(Value::as_u64).context("a search hit's frames");
            What::Take { take: TakeId(take), from: Some(at(0)?), to: Some(at(1)?) }
        }
    })
}

/// Exports every hit of a `SEARCH` object into `dir` (created). Returns the files written.
pub fn hits(
    src: &mut Source,
    search: &Value,
    dir: &Path,
    format: Format,
    kind: FrameKind,
) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut out = Vec::new();
    for h in search["hits"].as_array().into_iter().flatten() {
        out.push(src.export(hit(h)?, format, kind, dir)?);
    }
    Ok(out)
}
