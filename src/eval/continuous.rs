//! `buyofu eval --continuous`: the whole chain on takes nobody marked.
//!
//! Teacher rows are keyed as the named basic motions they are. The rows of each database
//! label file are joined, in file order, into one continuous take (30 fps raw frames end to
//! end, standardized with the first row's calibration); the rows only give the truth: each
//! is a range of the take with its name. Boundaries are detected, none supplied (each part's
//! detector on its default sites, all parts' boundaries clustered within [`CLUSTER_TOL`]
//! frames), and the range search ([`crate::search::ranges`]) returns named, non-overlapping
//! ranges. A hit is correct when its range overlaps a not yet matched truth range of its
//! name with IoU ≥ `iou`; hits are matched best first. Table 1's columns per name, recall
//! and precision over all, average precision per name (over its hits ranked by distance,
//! divided by its appearances) and their mean.

use super::parallel::best_of;
use crate::frame::Frame;
use crate::labels::{self, LabelError, LabelRow};
use crate::name::Name;
use crate::part::Part;
use crate::pipeline::PipelineConfig;
use crate::poses::Compare;
use crate::range::Standardized;
use crate::recording::{self, RecordingError};
use crate::search::ranges::{self, BodyKeyer, Exemplar, RangeHit, RangeSearch};
pub use crate::search::ranges::{Windows, CLUSTER_TOL};
use crate::site::SiteMap;
use crate::standardize::{Calibration, StandardModel, UpperFrame};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The levels `--continuous --choose` tries unless told: finer than the pre-cut grid's,
/// since a window's key is compared with whole motions' (chosen after seeing m = 12 beat
/// m = 9 on the Shorin-ryu database sessions: README).
pub const DEFAULT_GRID_M: &str = "7,9,12,16";

/// The pipeline's rate, at which every take is cut and scored.
pub const FPS: f32 = 30.0;

#[derive(Debug, thiserror::Error)]
pub enum ContinuousError {
    #[error(transparent)]
    Labels(#[from] LabelError),
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error("{0}")]
    Setup(String),
}

/// One name's line of the table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ContinuousRow {
    pub name: String,
    pub appearances: usize,
    pub retrieved: usize,
    pub correct: usize,
    pub faults: usize,
    pub ap: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ContinuousReport {
    pub iou: f32,
    /// Hits farther than this (mean level difference) were dropped; None: none dropped.
    pub reject: Option<f32>,
    /// The key setting ([`key_text`]).
    pub key: String,
    pub takes: usize,
    pub frames: u64,
    /// Cut points the detector gave (all takes).
    pub cuts: usize,
    pub rows: Vec<ContinuousRow>,
    pub recall: f64,
    pub precision: f64,
    pub map: f64,
}

/// A truth range of a joined take.
#[derive(Clone, Debug, PartialEq)]
pub struct Truth {
    pub name: String,
    pub start: u64,
    pub end: u64,
}

fn read_rows(path: &Path) -> Result<Vec<LabelRow>, ContinuousError> {
    let rows = labels::read(path)?;
    let whole: Vec<LabelRow> = rows.into_iter().filter(|r| r.part.is_none()).collect();
    if whole.is_empty() {
        return Err(ContinuousError::Setup(format!("{}: no whole-body rows", path.display())));
    }
    Ok(whole)
}

/// One row's recording at [`FPS`], cut to its range.
fn row_frames(r: &LabelRow) -> Result<recording::Recording, ContinuousError> {
    let mut rec = recording::load(&r.file, r.skeleton.as_deref(), r.fps, FPS)?;
    if let Some((a, b)) = r.range {
        let (a, b) = (rec.frame_of(a) as usize, (rec.frame_of(b) as usize).min(rec.frames.len()));
        rec.frames = rec.frames.get(a..b).map(<[_]>::to_vec).unwrap_or_default();
    }
    Ok(rec)
}

/// The teacher motions of label files, keyed whole.
pub fn exemplars(
    teachers: &[PathBuf],
    keyer: &BodyKeyer,
    cfg: &PipelineConfig,
    model: &StandardModel,
) -> Result<Vec<Exemplar>, ContinuousError> {
    let mut out = Vec::new();
    for t in teachers {
        for c in load(t, cfg.upper_frame, model)? {
            let n = c.frames.len() as u64;
            if let Some(key) = keyer.key(&c.frames, 0, n) {
                out.push(Exemplar::new(c.name, key, n));
            }
        }
    }
    Ok(out)
}

/// One clip of a label file, standardized (what every key setting is computed from).
pub(super) struct Clip {
    pub(super) name: String,
    pub(super) frames: Standardized,
}

/// The clips of a label file's whole-body rows.
pub(super) fn load(path: &Path, upper: UpperFrame, model: &StandardModel) -> Result<Vec<Clip>, ContinuousError> {
    let mut out = Vec::new();
    for r in read_rows(path)? {
        let rec = row_frames(&r)?;
        let frames = Standardized::of_frames(&rec.frames, rec.calibration, &SiteMap::default(), upper, model);
        out.push(Clip { name: Name::canonical(&r.name), frames });
    }
    Ok(out)
}

/// A continuous take to search: raw frames (30 fps, the default sensor order), the
/// calibration they are standardized with, and the truth.
#[derive(Clone, Debug)]
pub struct JoinedTake {
    pub frames: Vec<Frame>,
    pub calibration: Calibration,
    pub truth: Vec<Truth>,
}

impl JoinedTake {
    /// A database label file's rows joined into one take, end to end, with the first row's
    /// calibration; each row is a truth range.
    pub fn of_labels(path: &Path) -> Result<JoinedTake, ContinuousError> {
        let mut frames = Vec::new();
        let mut truth = Vec::new();
        let mut cal = None;
        for r in read_rows(path)? {
            let rec = row_frames(&r)?;
            cal.get_or_insert(rec.calibration);
            let start = frames.len() as u64;
            frames.extend(rec.frames);
            truth.push(Truth { name: Name::canonical(&r.name), start, end: frames.len() as u64 });
        }
        let calibration = cal.ok_or_else(|| ContinuousError::Setup(format!("{}: no rows", path.display())))?;
        Ok(JoinedTake { frames, calibration, truth })
    }

    fn standardized(&self, cfg: &PipelineConfig, model: &StandardModel) -> Standardized {
        Standardized::of_frames(&self.frames, self.calibration, &SiteMap::default(), cfg.upper_frame, model)
    }
}

/// The cut points of a take: every part's detected boundaries together, and every `grid`
/// frames (0: none) where the detector may have missed one ([`ranges::cut_points`]). Each
/// part's detector watches the part's key sites, as the daemon's pipeline does, so that a
/// take searched live and offline is cut alike.
pub fn cut_points(frames: &Standardized, cfg: &PipelineConfig, grid: u64) -> Vec<u64> {
    let mut all = Vec::new();
    for p in Part::ALL {
        all.extend(crate::segment::detect(&cfg.detector, FPS, cfg.sites.of(p), frames.as_slice()));
    }
    ranges::cut_points(all, frames.len() as u64, grid)
}

/// Intersection over union of two ranges.
pub fn iou(a: (u64, u64), b: (u64, u64)) -> f64 {
    let inter = a.1.min(b.1).saturating_sub(a.0.max(b.0));
    let union = a.1.max(b.1) - a.0.min(b.0);
    if union == 0 {
        return 0.0;
    }
    inter as f64 / union as f64
}

/// Marks each hit correct or not: best first, a hit takes the unmatched truth range of its
/// name with the highest IoU, if that IoU is at least `min_iou`. `hits` and `truth` are of
/// one take.
pub fn match_hits(hits: &[RangeHit], truth: &[Truth], min_iou: f64) -> Vec<bool> {
    let mut order: Vec<usize> = (0..hits.len()).collect();
    order.sort_by(|&a, &b| hits[a].distance.total_cmp(&hits[b].distance));
    let mut taken = vec![false; truth.len()];
    let mut correct = vec![false; hits.len()];
    for i in order {
        let h = &hits[i];
        let best = truth
            .iter()
            .enumerate()
            .filter(|(t, x)| !taken[*t] && x.name == h.name)
            .map(|(t, x)| (t, iou((h.start, h.end), (x.start, x.end))))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((t, v)) = best.filter(|&(_, v)| v >= min_iou) {
            taken[t] = true;
            correct[i] = v >= min_iou;
        }
    }
    correct
}

/// Average precision of one name: its hits ranked by distance, precision at each correct
/// one, summed and divided by the name's appearances.
pub fn average_precision(mut ranked: Vec<(f32, bool)>, appearances: usize) -> f64 {
    if appearances == 0 {
        return 0.0;
    }
    ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut hits, mut sum) = (0usize, 0.0);
    for (k, (_, ok)) in ranked.iter().enumerate() {
        if *ok {
            hits += 1;
            sum += hits as f64 / (k + 1) as f64;
        }
    }
    sum / appearances as f64
}

/// One searched take: its cut points, every scored window, the truth.
struct Take {
    cuts: Vec<u64>,
    windows: Vec<RangeHit>,
    truth: Vec<Truth>,
}

/// Searched takes with their search: windows scored once, so that the reject distance can
/// be varied.
struct Searched {
    search: RangeSearch,
    takes: Vec<Take>,
    frames: u64,
    cuts: usize,
}

impl Searched {
    /// Every take's hits at `reject`, each marked correct or not.
    fn hits(&self, reject: Option<f32>, min_iou: f32) -> Vec<(RangeHit, bool)> {
        let mut out = Vec::new();
        for t in &self.takes {
            let hits = self.search.tile(&t.cuts, &t.windows, reject);
            let ok = match_hits(&hits, &t.truth, min_iou as f64);
            out.extend(hits.into_iter().zip(ok));
        }
        out
    }

    fn truth(&self) -> impl Iterator<Item = &Truth> {
        self.takes.iter().flat_map(|t| &t.truth)
    }

    /// (recall + precision) / 2 at `reject`.
    fn score(&self, reject: Option<f32>, min_iou: f32) -> f64 {
        let kept = self.hits(reject, min_iou);
        let correct = kept.iter().filter(|h| h.1).count() as f64;
        let recall = correct / self.truth().count().max(1) as f64;
        let precision = if kept.is_empty() { 0.0 } else { correct / kept.len() as f64 };
        (recall + precision) / 2.0
    }
}

/// How one setting searches: its key, windows and standardization.
#[derive(Clone, Copy)]
struct Setting<'a> {
    keyer: &'a BodyKeyer,
    cfg: &'a PipelineConfig,
    model: &'a StandardModel,
    w: Windows,
}

impl Setting<'_> {
    /// The database files joined and searched with the teacher files' motions.
    fn search(
        &self,
        teachers: &[PathBuf],
        database: &[PathBuf],
        progress: &mut impl FnMut(&Path, usize),
    ) -> Result<Searched, ContinuousError> {
        let mut out = self.searcher(teachers)?;
        for d in database {
            let take = JoinedTake::of_labels(d)?;
            let n = self.add(&mut out, &take);
            progress(d, n);
        }
        Ok(out)
    }

    /// No take searched yet, with the teacher files' motions.
    fn searcher(&self, teachers: &[PathBuf]) -> Result<Searched, ContinuousError> {
        let (keyer, cfg, model) = (self.keyer, self.cfg, self.model);
        let search = self.w.apply(RangeSearch::new(exemplars(teachers, keyer, cfg, model)?, keyer));
        if search.exemplars().is_empty() {
            return Err(ContinuousError::Setup("the teacher files give no motion to compare with".into()));
        }
        Ok(Searched { search, takes: Vec::new(), frames: 0, cuts: 0 })
    }

    /// Cuts `take`, keys its windows into `out`; the windows keyed.
    fn add(&self, out: &mut Searched, take: &JoinedTake) -> usize {
        let std = take.standardized(self.cfg, self.model);
        let cuts = cut_points(&std, self.cfg, self.w.grid);
        out.frames += std.len() as u64;
        out.cuts += cuts.len();
        let windows = out.search.windows(&cuts, |a, b| self.keyer.key(&std, a, b));
        let n = windows.len();
        out.takes.push(Take { cuts, windows, truth: take.truth.clone() });
        n
    }

    /// Leave-one-teacher-out: every ordered pair of teacher files, one the teachers, the
    /// other joined and searched.
    fn teacher_runs(
        &self,
        teachers: &[PathBuf],
        progress: &mut impl FnMut(&Path, usize),
    ) -> Result<Vec<Searched>, ContinuousError> {
        if teachers.len() < 2 {
            return Err(ContinuousError::Setup("choosing on the teacher files needs 2 or more of them".into()));
        }
        let mut runs = Vec::new();
        for (i, a) in teachers.iter().enumerate() {
            for (j, b) in teachers.iter().enumerate() {
                if i != j {
                    runs.push(self.search(std::slice::from_ref(a), std::slice::from_ref(b), progress)?);
                }
            }
        }
        Ok(runs)
    }
}

/// The reject distance that maximizes the mean (recall + precision) / 2 over the runs, and
/// that mean (None: keeping every hit is best). Candidates: the distances of the hits found
/// without one; of several that score alike, the middle one.
fn best_reject(runs: &[Searched], min_iou: f32) -> (Option<f32>, f64) {
    let mut candidates: Vec<f32> = runs.iter().flat_map(|r| r.hits(None, min_iou)).map(|h| h.0.distance).collect();
    candidates.sort_by(f32::total_cmp);
    candidates.dedup();
    let score = |tau: Option<f32>| runs.iter().map(|r| r.score(tau, min_iou)).sum::<f64>() / runs.len().max(1) as f64;
    let all = score(None);
    let scored: Vec<(f32, f64)> = candidates.into_iter().map(|t| (t, score(Some(t)))).collect();
    let best = scored.iter().map(|c| c.1).fold(all, f64::max);
    if best <= all {
        return (None, all);
    }
    // The middle of the candidates that score best: neither the loosest nor the tightest.
    let tied: Vec<f32> = scored.iter().filter(|c| c.1 >= best).map(|c| c.0).collect();
    (Some(tied[tied.len() / 2]), best)
}

/// How hits are thresholded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reject {
    /// Keep every hit.
    None,
    /// Drop hits farther than this.
    At(f32),
    /// Chosen on the teacher files alone: every ordered pair of them, one the teachers, the
    /// other joined and searched; the distance with the best mean (recall + precision) / 2.
    Teachers,
}

/// The body keyer of a configuration.
pub(super) fn keyer_of(cfg: &PipelineConfig, model: &StandardModel) -> Result<BodyKeyer, ContinuousError> {
    let params = cfg.key_params().map_err(|e| ContinuousError::Setup(e.to_string()))?;
    Ok(BodyKeyer::configured(params, cfg, model))
}

/// One candidate of [`choose`]: its score on the teacher files and its reject distance.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Candidate {
    pub key: String,
    pub score: f64,
    pub reject: Option<f32>,
}

/// The key setting chosen on the teacher files alone: each of `candidates` scored by
/// leave-one-teacher-out (its best reject distance, [`best_reject`]); the best wins, ties
/// to the earlier one. Returns its index and every candidate's line; `progress` hears each,
/// in order. The candidates are scored side by side ([`best_of`]).
pub fn choose(
    teachers: &[PathBuf],
    candidates: &[PipelineConfig],
    model: &StandardModel,
    min_iou: f32,
    w: Windows,
    progress: impl FnMut(&Candidate),
) -> Result<(usize, Vec<Candidate>), ContinuousError> {
    let score = |cfg: &PipelineConfig| -> Result<Candidate, ContinuousError> {
        let keyer = keyer_of(cfg, model)?;
        let runs = Setting { keyer: &keyer, cfg, model, w }.teacher_runs(teachers, &mut |_, _| {})?;
        let (reject, score) = best_reject(&runs, min_iou);
        Ok(Candidate { key: key_text(cfg), score, reject })
    };
    let (best, lines) = best_of(candidates, score, |c| c.score, progress)?;
    let i = best.ok_or_else(|| ContinuousError::Setup("no key setting to choose from".into()))?;
    Ok((i, lines))
}

/// A key setting as text: `n=8 m=9 legs=right_foot,left_foot right_arm=… left_arm=…`.
pub fn key_text(cfg: &PipelineConfig) -> String {
    let sites = |s: &[crate::site::Site]| s.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",");
    let travel = if cfg.travel > 0.0 { format!(" travel={}", cfg.travel) } else { String::new() };
    let shape = match cfg.compare {
        Compare::Keys => format!("m={}", cfg.m),
        Compare::Poses => format!("poses rotation={} warp={}", cfg.rotation, cfg.warp),
    };
    format!(
        "n={} {shape} legs={} right_arm={} left_arm={}{travel}",
        cfg.n,
        sites(&cfg.sites.legs),
        sites(&cfg.sites.right_arm),
        sites(&cfg.sites.left_arm)
    )
}

/// Runs the evaluation: `progress` hears each take as it is searched.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    teachers: &[PathBuf],
    database: &[PathBuf],
    cfg: &PipelineConfig,
    model: &StandardModel,
    min_iou: f32,
    reject: Reject,
    w: Windows,
    mut progress: impl FnMut(&Path, usize),
) -> Result<ContinuousReport, ContinuousError> {
    let keyer = keyer_of(cfg, model)?;
    let setting = Setting { keyer: &keyer, cfg, model, w };
    let tau = match reject {
        Reject::None => None,
        Reject::At(t) => Some(t),
        Reject::Teachers => best_reject(&setting.teacher_runs(teachers, &mut progress)?, min_iou).0,
    };
    let run = setting.search(teachers, database, &mut progress)?;
    Ok(run.report(tau, min_iou, database.len(), cfg))
}

/// The evaluation of takes given as frames (a take recorded live, say) at a fixed reject
/// distance: what [`evaluate`] does with the takes it joins.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_takes(
    teachers: &[PathBuf],
    takes: &[JoinedTake],
    cfg: &PipelineConfig,
    model: &StandardModel,
    min_iou: f32,
    reject: Option<f32>,
    w: Windows,
) -> Result<ContinuousReport, ContinuousError> {
    let keyer = keyer_of(cfg, model)?;
    let setting = Setting { keyer: &keyer, cfg, model, w };
    let mut run = setting.searcher(teachers)?;
    for t in takes {
        setting.add(&mut run, t);
    }
    Ok(run.report(reject, min_iou, takes.len(), cfg))
}

impl Searched {
    /// Table 1 of the hits at `reject`.
    fn report(&self, reject: Option<f32>, min_iou: f32, takes: usize, cfg: &PipelineConfig) -> ContinuousReport {
        let mut r = score_hits(self.hits(reject, min_iou), self.truth(), min_iou);
        (r.takes, r.frames, r.cuts, r.reject, r.key) = (takes, self.frames, self.cuts, reject, key_text(cfg));
        r
    }
}

/// Table 1 of hits, each marked correct ([`match_hits`]), against the truth of their takes;
/// the report's takes, frames, cuts, reject and key are left for the caller.
pub fn score_hits<'a>(
    hits: impl IntoIterator<Item = (RangeHit, bool)>,
    truth: impl IntoIterator<Item = &'a Truth>,
    min_iou: f32,
) -> ContinuousReport {
    // name → (appearances, scored hits)
    let mut per_name: BTreeMap<String, (usize, Vec<(f32, bool)>)> = BTreeMap::new();
    for t in truth {
        per_name.entry(t.name.clone()).or_default().0 += 1;
    }
    for (h, ok) in hits {
        per_name.entry(h.name).or_default().1.push((h.distance, ok));
    }
    report(per_name, min_iou, 0, 0, 0)
}

fn report(
    per_name: BTreeMap<String, (usize, Vec<(f32, bool)>)>,
    iou: f32,
    takes: usize,
    frames: u64,
    cuts: usize,
) -> ContinuousReport {
    let mut rows = Vec::new();
    for (name, (appearances, hits)) in per_name {
        let correct = hits.iter().filter(|h| h.1).count();
        let ap = average_precision(hits.clone(), appearances);
        rows.push(ContinuousRow {
            name,
            appearances,
            retrieved: hits.len(),
            correct,
            faults: hits.len() - correct,
            ap,
        });
    }
    let sum = |f: fn(&ContinuousRow) -> usize| rows.iter().map(f).sum::<usize>();
    let (app, ret, cor) = (sum(|r| r.appearances), sum(|r| r.retrieved), sum(|r| r.correct));
    let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let named: Vec<&ContinuousRow> = rows.iter().filter(|r| r.appearances > 0).collect();
    let map = if named.is_empty() { 0.0 } else { named.iter().map(|r| r.ap).sum::<f64>() / named.len() as f64 };
    ContinuousReport {
        iou,
        reject: None,
        key: String::new(),
        takes,
        frames,
        cuts,
        recall: ratio(cor, app),
        precision: ratio(cor, ret),
        map,
        rows,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hit(a: u64, b: u64, name: &str, d: f32) -> RangeHit {
        RangeHit { start: a, end: b, name: name.into(), distance: d, spans: 1 }
    }

    fn truth(a: u64, b: u64, name: &str) -> Truth {
        Truth { name: name.into(), start: a, end: b }
    }

    #[test]
    fn iou_of_overlaps() {
        assert_eq!(iou((0, 10), (0, 10)), 1.0);
        assert_eq!(iou((0, 10), (10, 20)), 0.0);
        assert_eq!(iou((0, 10), (5, 15)), 5.0 / 15.0);
        assert_eq!(iou((0, 30), (10, 20)), 1.0 / 3.0);
    }

    #[test]
    fn hits_match_unmatched_truth_of_their_name_best_first() {
        let t = [truth(0, 30, "A"), truth(30, 60, "A"), truth(60, 90, "B")];
        // Two hits on the first A: the better one takes it, the other is a duplicate.
        let hits = [hit(0, 28, "A", 0.5), hit(2, 30, "A", 0.4), hit(60, 90, "A", 0.1)];
        assert_eq!(match_hits(&hits, &t, 0.5), [false, true, false]);
        // A hit spanning two truths of its name has IoU 0.5 with neither at most.
        let wide = [hit(0, 60, "A", 0.2)];
        assert_eq!(match_hits(&wide, &t, 0.5), [true]);
        assert_eq!(match_hits(&wide, &t, 0.51), [false]);
        // The right name at the wrong place is a fault.
        assert_eq!(match_hits(&[hit(30, 60, "B", 0.1)], &t, 0.5), [false]);
    }

    #[test]
    fn average_precision_ranks_by_distance() {
        assert_eq!(average_precision(vec![(0.1, true), (0.2, true)], 2), 1.0);
        // Ranked: fault, correct: precision 1/2 at the only correct hit, of 2 appearances.
        assert_eq!(average_precision(vec![(0.3, true), (0.1, false)], 2), 0.25);
        assert_eq!(average_precision(Vec::new(), 3), 0.0);
    }

    #[test]
    fn the_report_adds_up() {
        let mut m = BTreeMap::new();
        m.insert("A".to_string(), (2, vec![(0.1, true), (0.2, false)]));
        m.insert("B".to_string(), (1, vec![]));
        let r = report(m, 0.5, 1, 90, 4);
        assert_eq!((r.recall, r.precision), (1.0 / 3.0, 0.5));
        assert_eq!(r.rows[0].faults, 1);
        assert_eq!(r.map, (0.5 + 0.0) / 2.0);
    }
}
