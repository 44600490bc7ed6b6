//! The offline `buyofu search --db DIR`: the same searches as the daemon's `search`,
//! `search.key` and `search.like` ([`buyofu::daemon::search`]), run on the database itself —
//! the index built from it, its stored dictionary, its named motions as `knn`'s teachers — so
//! that `--json` prints exactly the daemon's `SEARCH` reply and one printer
//! ([`crate::show::search`]) serves both. A refusal is the daemon's error, code and message.

use crate::online::SearchQuery;
use anyhow::Context;
use buyofu::daemon::protocol::ProtoError;
use buyofu::daemon::search::{self as daemon_search, Source, Target};
use buyofu::dictionary::{Dictionary, DEFAULT_THRESHOLD};
use buyofu::pipeline::PipelineConfig;
use buyofu::search::ranges::{store_exemplars, StoredKeyer};
use buyofu::search::{Index, Mode, Teachers};
use buyofu::standardize::StandardModel;
use buyofu::store::{MotionId, Store, TakeId};
use serde_json::Value;
use std::path::Path;
use std::process::ExitCode;
use std::sync::Arc;

/// Hits shown unless `--limit` says otherwise.
const DEFAULT_LIMIT: usize = 100;

pub fn run(db: &Path, q: SearchQuery, config: Option<&Path>) -> anyhow::Result<ExitCode> {
    let settings = crate::offline::settings(config)?;
    let store = crate::offline::open_store(db)?;
    let v = search(&store, &q, &settings)?;
    crate::show::emit(&v, q.json, crate::show::search);
    Ok(ExitCode::SUCCESS)
}

/// [`run`], then every hit exported into `dir`.
pub fn run_export(
    db: &Path,
    q: SearchQuery,
    dir: &Path,
    format: buyofu::export::Format,
    kind: buyofu::export::FrameKind,
    config: Option<&Path>,
) -> anyhow::Result<ExitCode> {
    let settings = crate::offline::settings(config)?;
    let store = crate::offline::open_store(db)?;
    let v = search(&store, &q, &settings)?;
    crate::show::emit(&v, q.json, crate::show::search);
    let (cfg, model) = settings;
    let files = crate::export::hits(&mut crate::export::Source::Offline(store, cfg, model), &v, dir, format, kind)?;
    eprintln!("exported {} hits into {}", files.len(), dir.display());
    Ok(ExitCode::SUCCESS)
}

/// The `SEARCH` object for a query; a refusal is a [`ProtoError`] (downcast to tell codes).
/// `settings`: the configuration's pipeline and standard model ([`crate::offline::settings`]).
pub fn search(store: &Store, q: &SearchQuery, settings: &(PipelineConfig, StandardModel)) -> anyhow::Result<Value> {
    let target = match q.part.as_deref() {
        None => None,
        Some("body") => Some(Target::Body),
        Some(p) => Some(Target::Part(p.parse().map_err(|e| anyhow::anyhow!("--part {p}: {e} (or body)"))?)),
    };
    let ranges = daemon_search::ranges_mode(q.mode.as_deref()).map_err(anyhow::Error::msg)?;
    let limit = q.limit.unwrap_or(DEFAULT_LIMIT);
    let index = Index::from_store(store).context("building the search index")?;
    let dict = Dictionary::open(store, DEFAULT_THRESHOLD).context("opening the motion-word dictionary")?;
    let teachers = || Teachers::from_store(store).map(Arc::new).map_err(ProtoError::internal);
    // The configuration's sites and ranges; the key parameters the keyer takes from the
    // index (the database's).
    let (cfg, model) = settings;
    let keyer = daemon_search::body_keyer(&index, cfg, model);
    let keying = StoredKeyer { keyer: &keyer, upper: cfg.upper_frame, model };
    let exemplars = || {
        let t = Teachers::from_store(store).map_err(ProtoError::internal)?;
        store_exemplars(store, &t, keying).map(Arc::new).map_err(ProtoError::from)
    };
    let src = Source { store, index: &index, dict: &dict, teachers: &teachers, keying, exemplars: &exemplars };
    if let Some(reject) = ranges {
        let Some(name) = &q.name else { anyhow::bail!("search --mode ranges: give the NAME") };
        let reply =
            daemon_search::by_ranges(&src, name, target.unwrap_or(Target::Body), q.take.map(TakeId), reject, limit)?;
        return Ok(object(reply));
    }
    anyhow::ensure!(q.take.is_none(), "search --take is for --mode ranges (the other modes search every take)");
    let mode: Mode = q.mode.as_deref().unwrap_or("nearest").parse()?;
    let reply = match (q.like, &q.key, &q.name) {
        (Some(id), _, _) => daemon_search::like(&src, MotionId(id), target, mode, limit),
        (None, Some(key), _) => {
            let Some(Target::Part(part)) = target else { anyhow::bail!("search --key: give the key's --part") };
            daemon_search::by_key(&src, key, part, mode, limit)
        }
        (None, None, Some(name)) => daemon_search::by_name(&src, name, target.unwrap_or(Target::Body), mode, limit),
        (None, None, None) => anyhow::bail!("search: give a NAME, --like ID or --key KEY"),
    }?;
    Ok(object(reply))
}

/// A reply as the daemon sends it (without an id).
fn object(reply: buyofu::daemon::protocol::Reply) -> Value {
    let mut v = serde_json::Map::with_capacity(reply.fields.len() + 1);
    v.insert("class".into(), Value::from(reply.class));
    v.extend(reply.fields);
    Value::Object(v)
}
