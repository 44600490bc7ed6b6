//! The offline `buyofu search --db DIR`: the key generated from a name (or a motion's own
//! key, or a key given) and the motions it retrieves, as the library computes them. Its
//! result is built as the daemon's `SEARCH` reply (docs/PROTOCOL.md), so that `--json` has
//! one shape online and offline and one printer ([`crate::show::search`]) serves both; the
//! hits are the daemon's own JSON ([`buyofu::daemon::json::hit`], [`buyofu::daemon::json::body_hit`]).

use crate::online::SearchQuery;
use anyhow::Context;
use buyofu::dictionary::{Dictionary, DEFAULT_THRESHOLD};
use buyofu::eval::Target;
use buyofu::generate;
use buyofu::part::Part;
use buyofu::pattern::Pattern;
use buyofu::search::{Index, Mode, Teachers};
use buyofu::store::{MotionId, MotionRecord, Store};
use serde_json::{json, Map, Value};
use std::path::Path;
use std::process::ExitCode;

/// Hits shown unless `--limit` says otherwise.
const DEFAULT_LIMIT: usize = 100;

pub fn run(db: &Path, q: SearchQuery) -> anyhow::Result<ExitCode> {
    let store = crate::offline::open_store(db)?;
    let v = search(&store, &q)?;
    crate::show::emit(&v, q.json, crate::show::search);
    Ok(ExitCode::SUCCESS)
}

fn motion(store: &Store, id: MotionId) -> anyhow::Result<MotionRecord> {
    store.motion(id)?.with_context(|| format!("no basic motion {}", id.0))
}

/// The `SEARCH` object for a query.
pub fn search(store: &Store, q: &SearchQuery) -> anyhow::Result<Value> {
    let target: Target = match &q.part {
        Some(p) => p.parse().map_err(|e| anyhow::anyhow!("--part {p}: {e} (or body)"))?,
        None => Target::Body,
    };
    let default_mode = if q.like.is_some() { "ranked:10" } else { "nearest" };
    let mode: Mode = q.mode.as_deref().unwrap_or(default_mode).parse()?;
    let limit = q.limit.unwrap_or(DEFAULT_LIMIT);
    let index = Index::from_store(store).context("building the search index")?;
    let mut out = Map::new();
    out.insert("class".into(), json!("SEARCH"));
    if let Some(id) = q.like {
        let m = motion(store, MotionId(id))?;
        let hits = index.by_example(m.id, mode)?;
        out.insert("name".into(), Value::Null);
        out.insert("part".into(), json!(m.part.name()));
        out.insert("mode".into(), json!(mode.to_string()));
        out.insert("like".into(), json!(id));
        out.insert("key".into(), json!(m.key.to_string()));
        return part_hits(store, out, hits.into_iter().map(|h| (h.id, h.distance)), limit);
    }
    if let Some(k) = &q.key {
        let Target::Part(part) = target else { anyhow::bail!("search --key: a key is one part's, not body's") };
        let params = index.params();
        let pattern = Pattern::parse(k, params).with_context(|| format!("--key {k}"))?;
        let hits = index.search(part, &pattern, mode)?;
        out.insert("name".into(), Value::Null);
        out.insert("part".into(), json!(part.name()));
        out.insert("mode".into(), json!(mode.to_string()));
        out.insert("key".into(), json!(pattern.to_string()));
        return part_hits(store, out, hits.into_iter().map(|h| (h.id, h.distance)), limit);
    }
    let text = q.name.as_deref().context("search: give a NAME, --like ID or --key KEY")?;
    let dict = Dictionary::open(store, DEFAULT_THRESHOLD).context("opening the motion-word dictionary")?;
    let canon = dict.parse_name(text)?.to_string();
    out.insert("name".into(), json!(canon));
    out.insert("part".into(), json!(target.to_string()));
    out.insert("mode".into(), json!(mode.to_string()));
    let teachers = || -> anyhow::Result<Teachers> {
        let named: Vec<MotionRecord> =
            store.all_motions()?.filter(|m| m.as_ref().map_or(true, |m| m.name.is_some())).collect::<Result<_, _>>()?;
        Ok(Teachers::of(named))
    };
    let not_taught = |what: &str| {
        anyhow::anyhow!(
            "not_taught: search: knn votes with teacher motions, and no {what} is named '{canon}' yet: name some, or \
             search with mode nearest (which builds the key from the words)"
        )
    };
    match target {
        Target::Part(part) => {
            let generated = generate::generate_from_text(text, part, &dict);
            let pattern = match (generated, mode) {
                (Ok(p), _) => p,
                // knn does not need the words' key; the reply shows a blank one.
                (Err(_), Mode::Knn(_)) => Pattern::new(vec![None; index.key_len(part).unwrap_or(0)]),
                (Err(e), _) => return Err(e.into()),
            };
            out.insert("key".into(), json!(pattern.to_string()));
            let hits = match mode {
                Mode::Knn(k) => {
                    let t = teachers()?;
                    anyhow::ensure!(t.teaches(part, &canon), not_taught(&format!("{part} motion")));
                    index.search_knn(part, &canon, t.part(part), k)?
                }
                Mode::Nearest { reject } => {
                    let mut names = generate::generate_all_names(part, &dict);
                    if !names.iter().any(|(n, _)| *n == canon) {
                        names.push((canon.clone(), pattern.clone()));
                    }
                    index.search_nearest(part, &canon, &names, reject)?
                }
                m => index.search(part, &pattern, m)?,
            };
            part_hits(store, out, hits.into_iter().map(|h| (h.id, h.distance)), limit)
        }
        Target::Body => {
            anyhow::ensure!(
                index.shared_ranges() > 0,
                "no_shared_ranges: the database has no time ranges that all five parts share (marks or \
                 labelled clips without a part): search one part with --part"
            );
            let mut keys = Map::new();
            let mut query = Vec::new();
            for p in Part::ALL {
                match generate::generate_from_text(text, p, &dict) {
                    Ok(pat) => {
                        keys.insert(p.name().into(), json!(pat.to_string()));
                        query.push((p, pat));
                    }
                    Err(generate::GenerateError::Blank { .. }) | Err(generate::GenerateError::UnknownWords { .. }) => {
                        keys.insert(p.name().into(), Value::Null);
                    }
                    Err(e) => return Err(e.into()),
                }
            }
            let knn = matches!(mode, Mode::Knn(_));
            anyhow::ensure!(knn || !query.is_empty(), "blank_key: the name '{canon}' gives no key for any part");
            out.insert("keys".into(), Value::Object(keys));
            let hits = match mode {
                Mode::Knn(k) => {
                    let t = teachers()?;
                    anyhow::ensure!(t.teaches_body(&canon), not_taught("range of all five parts"));
                    index.search_body_knn(&canon, t.bodies(), k)?
                }
                Mode::Nearest { reject } => {
                    let mut names: std::collections::BTreeMap<String, Vec<(Part, Pattern)>> = Default::default();
                    for p in Part::ALL {
                        for (n, pat) in generate::generate_all_names(p, &dict) {
                            names.entry(n).or_default().push((p, pat));
                        }
                    }
                    names.insert(canon.clone(), query.clone());
                    let names: Vec<_> = names.into_iter().collect();
                    index.search_body_nearest(&canon, &names, reject)?
                }
                m => index.search_body(&query, m)?,
            };
            let truncated = hits.len() > limit;
            let mut rows = Vec::new();
            for h in hits.iter().take(limit) {
                let mut names = Vec::with_capacity(h.motions.len());
                for (_, id) in &h.motions {
                    names.push(motion(store, *id)?.name);
                }
                rows.push(buyofu::daemon::json::body_hit(h, &names));
            }
            out.insert("hits".into(), Value::Array(rows));
            out.insert("truncated".into(), json!(truncated));
            Ok(Value::Object(out))
        }
    }
}

/// Adds one part's hits (best first) to the reply.
fn part_hits(
    store: &Store,
    mut out: Map<String, Value>,
    hits: impl ExactSizeIterator<Item = (MotionId, f32)>,
    limit: usize,
) -> anyhow::Result<Value> {
    let truncated = hits.len() > limit;
    let mut rows = Vec::new();
    for (id, distance) in hits.take(limit) {
        rows.push(buyofu::daemon::json::hit(&motion(store, id)?, distance));
    }
    out.insert("hits".into(), Value::Array(rows));
    out.insert("truncated".into(), json!(truncated));
    Ok(Value::Object(out))
}
