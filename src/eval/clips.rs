//! Pre-cut clips through the range search: every database clip keyed whole and named after
//! its nearest teacher motion, as a window of a continuous take is ([`RangeSearch::nearest`]),
//! so that what carries the continuous search (the keys, and [`crate::travel`] when it
//! weighs) is measured on supplied boundaries too, across performers and styles.
//!
//! Unlike a window, a clip's length does not limit its teachers: its boundaries were given,
//! so a slow performer's whole technique is still that technique. Table 1's columns (in
//! [`ContinuousReport`] form: every clip is retrieved once, correct when its nearest
//! teacher carries its name).

use super::continuous::{key_text, keyer_of, load, score_hits, Clip, ContinuousError, ContinuousReport, Truth};
use super::parallel::best_of;
use super::Confusion;
use crate::pipeline::PipelineConfig;
use crate::search::ranges::{BodyKey, BodyKeyer, Exemplar, RangeHit, RangeSearch};
use crate::standardize::{StandardModel, UpperFrame};
use std::path::{Path, PathBuf};

/// The travel weights `--travel teachers` tries by default: none (the keys alone), then
/// doubling from a quarter of a level per m/s.
pub const DEFAULT_TRAVEL_GRID: &str = "0,0.25,0.5,1,2,4";

/// A clip keyed whole under one setting (`key` None: it cannot be keyed there).
struct Keyed<'a> {
    name: &'a str,
    key: Option<BodyKey>,
    frames: u64,
}

/// Every clip of `files` keyed once under `keyer`.
fn key_files<'a>(files: &[&'a [Clip]], keyer: &BodyKeyer) -> Vec<Vec<Keyed<'a>>> {
    let one = |c: &'a Clip| {
        let frames = c.frames.len() as u64;
        Keyed { name: &c.name, key: keyer.key(&c.frames, 0, frames), frames }
    };
    files.iter().map(|f| f.iter().map(one).collect()).collect()
}

/// A clip's true name and the name it was given (None: it could not be keyed).
type Named<'a> = (&'a str, Option<String>);

/// Table 1 of `database`'s keyed clips against `teachers`' (keyed by `keyer`, from `cfg`),
/// and each clip's names.
fn table<'a>(
    keyer: &BodyKeyer,
    teachers: &[&[Keyed<'_>]],
    database: &[&[Keyed<'a>]],
    cfg: &PipelineConfig,
) -> Result<(ContinuousReport, Vec<Named<'a>>), ContinuousError> {
    let exemplars = teachers
        .iter()
        .flat_map(|t| t.iter())
        .filter_map(|c| Some(Exemplar::new(c.name.to_string(), c.key.clone()?, c.frames)))
        .collect();
    let mut search = RangeSearch::new(exemplars, keyer);
    if search.exemplars().is_empty() {
        return Err(ContinuousError::Setup("the teacher files give no motion to compare with".into()));
    }
    search.length_ratio = f32::INFINITY;
    let (mut hits, mut truth, mut end, mut pairs) = (Vec::new(), Vec::new(), 0u64, Vec::new());
    for c in database.iter().flat_map(|d| d.iter()) {
        // Clips laid end to end, so that each is its own range of one virtual take.
        let t = Truth { name: c.name.to_string(), start: end, end: end + c.frames };
        let found = c.key.as_ref().and_then(|k| search.nearest(k, c.frames));
        if let Some((e, distance)) = found {
            let name = search.exemplars()[e].name.clone();
            let ok = name == t.name;
            hits.push((RangeHit { start: t.start, end: t.end, name, distance, spans: 1 }, ok));
        }
        pairs.push((c.name, found.map(|(e, _)| search.exemplars()[e].name.clone())));
        truth.push(t);
        end += c.frames;
    }
    let mut r = score_hits(hits, &truth, 1.0);
    (r.takes, r.frames, r.key) = (database.len(), end, key_text(cfg));
    Ok((r, pairs))
}

/// The confusion matrix of clips named (true name, name found): every name either side,
/// alphabetical; a clip that could not be keyed is missed.
fn confusion(pairs: &[Named<'_>]) -> Confusion {
    let mut names: Vec<String> =
        pairs.iter().flat_map(|(t, f)| std::iter::once(t.to_string()).chain(f.clone())).collect();
    names.sort();
    names.dedup();
    let at = |n: &str| names.binary_search_by(|x| x.as_str().cmp(n)).expect("listed above");
    let mut counts = vec![vec![0; names.len()]; names.len()];
    let mut missed = vec![0; names.len()];
    for (t, f) in pairs {
        match f {
            Some(f) => counts[at(t)][at(f)] += 1,
            None => missed[at(t)] += 1,
        }
    }
    Confusion { mode: "clips".into(), part: "body".into(), names, counts, missed }
}

fn slices<T>(v: &[Vec<T>]) -> Vec<&[T]> {
    v.iter().map(Vec::as_slice).collect()
}

/// Table 1 of the database files' clips, each named by its nearest teacher motion among the
/// teacher files' clips (keyed with `cfg`, travel weighed by `cfg.travel`), and its confusion
/// matrix (true name × name found).
pub fn evaluate(
    teachers: &[PathBuf],
    database: &[PathBuf],
    cfg: &PipelineConfig,
    model: &StandardModel,
    mut progress: impl FnMut(&Path, usize),
) -> Result<(ContinuousReport, Confusion), ContinuousError> {
    let t: Vec<Vec<Clip>> = teachers.iter().map(|p| load(p, cfg.upper_frame, model)).collect::<Result<_, _>>()?;
    let mut d = Vec::new();
    for p in database {
        let clips = load(p, cfg.upper_frame, model)?;
        progress(p, clips.len());
        d.push(clips);
    }
    let keyer = keyer_of(cfg, model)?;
    let (t, d) = (key_files(&slices(&t), &keyer), key_files(&slices(&d), &keyer));
    let (report, pairs) = table(&keyer, &slices(&t), &slices(&d), cfg)?;
    Ok((report, confusion(&pairs)))
}

/// One candidate of [`choose`]: its key setting and its score on the teacher files.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Candidate {
    pub key: String,
    pub score: f64,
}

/// The setting chosen on the teacher files alone: each of `candidates` (key settings and
/// travel weights) scored by leave-one-file-out (each teacher file searched with the others
/// as teachers; score: the mean of (recall + precision) / 2); the best wins, ties to the
/// earlier candidate (list the keys alone before any travel). Returns its index and every
/// candidate's line; `progress` hears each, in order. The files are read once, and the
/// candidates scored side by side ([`best_of`]).
pub fn choose(
    teachers: &[PathBuf],
    candidates: &[PipelineConfig],
    model: &StandardModel,
    progress: impl FnMut(&Candidate),
) -> Result<(usize, Vec<Candidate>), ContinuousError> {
    if teachers.len() < 2 {
        return Err(ContinuousError::Setup("choosing on the teacher files needs 2 or more of them".into()));
    }
    let mut loaded: Vec<(UpperFrame, Vec<Vec<Clip>>)> = Vec::new();
    for cfg in candidates {
        if !loaded.iter().any(|(u, _)| *u == cfg.upper_frame) {
            let files = teachers.iter().map(|p| load(p, cfg.upper_frame, model)).collect::<Result<_, _>>()?;
            loaded.push((cfg.upper_frame, files));
        }
    }
    let score = |cfg: &PipelineConfig| -> Result<Candidate, ContinuousError> {
        let files = &loaded.iter().find(|(u, _)| *u == cfg.upper_frame).expect("loaded above").1;
        // Each file keyed once for this setting, then searched with the others.
        let keyer = keyer_of(cfg, model)?;
        let keyed = key_files(&slices(files), &keyer);
        let mut sum = 0.0;
        for (i, held) in keyed.iter().enumerate() {
            let others: Vec<&[Keyed<'_>]> =
                keyed.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, t)| t.as_slice()).collect();
            let (r, _) = table(&keyer, &others, &[held.as_slice()], cfg)?;
            sum += (r.recall + r.precision) / 2.0;
        }
        Ok(Candidate { key: key_text(cfg), score: sum / files.len() as f64 })
    };
    let (best, lines) = best_of(candidates, score, |c| c.score, progress)?;
    let c = best.ok_or_else(|| ContinuousError::Setup("no setting to choose from".into()))?;
    Ok((c, lines))
}
