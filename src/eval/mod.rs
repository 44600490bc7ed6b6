//! The evaluation of the paper's Table 1: teacher data builds the dictionary, the
//! database's names are only the ground truth, and every name of the database is searched.
//!
//! In a temporary database the teacher rows are imported with their names and the
//! dictionary is built from them; the database rows are imported with their boundaries but
//! without names. For each distinct name of the database the generated key is searched
//! (per part, or `body` over ranges all parts share) and scored: appearances (motions of
//! that name), retrieved, correct, faults; recall and precision over all names; in ranked
//! mode also precision at R (R = appearances) and mean average precision over the full
//! ranking.

use crate::dictionary::{Dictionary, DictionaryError};
use crate::generate::{self, GenerateError};
use crate::import::{self, CutRow, ImportError, Importer};
use crate::name::Name;
use crate::part::Part;
use crate::pattern::Pattern;
use crate::pipeline::PipelineConfig;
use crate::search::{Index, Mode, SearchError, Teachers};
use crate::standardize::StandardModel;
use crate::store::{MotionId, MotionRecord, Store, StoreError};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;

pub mod choose;
pub mod clips;
pub mod continuous;
pub mod folds;
pub mod parallel;

/// A mode as `buyofu eval` reads it: [`Mode`]'s text, and `ranked` alone for `ranked` with K =
/// each name's appearances (R), kept as `Mode::Ranked(0)`.
pub fn parse_mode(s: &str) -> Result<Mode, crate::search::ModeError> {
    if s == "ranked" {
        return Ok(Mode::Ranked(0));
    }
    s.parse()
}

/// The text of a mode as [`parse_mode`] reads it (`ranked` for `Mode::Ranked(0)`).
pub fn mode_text(mode: Mode) -> String {
    match mode {
        Mode::Ranked(0) => "ranked".to_string(),
        m => m.to_string(),
    }
}

/// One part, or the whole body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    Part(Part),
    Body,
}

impl std::str::FromStr for Target {
    type Err = crate::part::UnknownPart;
    fn from_str(s: &str) -> Result<Target, Self::Err> {
        if s == "body" {
            Ok(Target::Body)
        } else {
            s.parse().map(Target::Part)
        }
    }
}

impl std::fmt::Display for Target {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Target::Part(p) => write!(f, "{p}"),
            Target::Body => f.write_str("body"),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Import(#[from] ImportError),
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Dictionary(#[from] DictionaryError),
    #[error(transparent)]
    Search(#[from] SearchError),
    #[error("{0}")]
    Setup(String),
}

/// One line of Table 1.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Row {
    pub name: String,
    pub appearances: usize,
    pub retrieved: usize,
    pub correct: usize,
    pub faults: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    pub mode: String,
    pub part: String,
    pub rows: Vec<Row>,
    pub recall: f64,
    pub precision: f64,
    pub p_at_r: Option<f64>,
    pub map: Option<f64>,
}

/// The prepared databases: teacher dictionary, database index and ground truth.
pub struct Prepared {
    _dir: tempfile::TempDir,
    dict: Dictionary,
    index: Index,
    /// Database motion → its true (canonical) name.
    truth: HashMap<MotionId, String>,
    /// Database motions per part.
    per_part: [Vec<MotionId>; 5],
    /// Canonical name → number of shared (all-part) ranges of that name.
    body_truth: BTreeMap<String, usize>,
    /// The database's names as written in its label file, by canonical name.
    shown: BTreeMap<String, String>,
    /// The teacher motions and ranges `knn` votes with.
    teachers: Teachers,
}

/// Table 1 as a confusion matrix: how often a database item of each true name (row) was
/// retrieved by the search for each name (column), and how many were retrieved by none.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Confusion {
    pub mode: String,
    pub part: String,
    /// Canonical names, rows and columns alike, alphabetical.
    pub names: Vec<String>,
    /// `counts[true][searched]`.
    pub counts: Vec<Vec<usize>>,
    /// Per true name: items no search retrieved.
    pub missed: Vec<usize>,
}

/// Imports teacher and database label files into a temporary database.
pub fn prepare(
    teacher: &[PathBuf],
    database: &[PathBuf],
    cfg: &PipelineConfig,
    threshold: f64,
) -> Result<Prepared, EvalError> {
    let dir = tempfile::tempdir().map_err(|e| EvalError::Setup(format!("temporary database: {e}")))?;
    let store = Store::open(dir.path())?;
    let model = StandardModel::default();
    store.set_params(cfg.key_params().map_err(|e| EvalError::Setup(e.to_string()))?, cfg.ranges_or_default(&model))?;
    let load = |labels: &[PathBuf], names: bool| -> Result<Vec<CutRow>, EvalError> {
        let mut jobs = Vec::new();
        for l in labels {
            jobs.extend(import::plan(&[], Some(l))?);
        }
        let importer = Importer { store: &store, cfg, model: &model, names };
        let mut rows = Vec::new();
        for j in jobs {
            let c = import::check(j, cfg.fps)?;
            rows.extend(importer.import_rows(c, |_| {})?.1);
        }
        Ok(rows)
    };
    load(teacher, true)?;
    let truth_rows = load(database, false)?;
    let params = cfg.key_params().map_err(|e| EvalError::Setup(e.to_string()))?;
    let all: Vec<MotionRecord> = store.all_motions()?.collect::<Result<_, _>>()?;
    let dict = Dictionary::build(all.iter().filter(|m| m.name.is_some()), params, threshold);
    let canon = Name::canonical;
    let mut rows_by_span: HashMap<(u64, u64, u64), Vec<&CutRow>> = HashMap::new();
    for r in &truth_rows {
        rows_by_span.entry((r.take.0, r.start, r.end)).or_default().push(r);
    }
    let mut truth = HashMap::new();
    let mut per_part: [Vec<MotionId>; 5] = Default::default();
    let db: Vec<&MotionRecord> = all.iter().filter(|m| m.name.is_none()).collect();
    for m in &db {
        let row = rows_by_span
            .get(&(m.take.0, m.start, m.end))
            .and_then(|rs| rs.iter().find(|r| r.part.is_none_or(|p| p == m.part)));
        if let Some(r) = row {
            truth.insert(m.id, canon(&r.name));
            per_part[m.part.index()].push(m.id);
        }
    }
    let mut body_truth = BTreeMap::new();
    let mut shown = BTreeMap::new();
    for r in truth_rows.iter().filter(|r| r.part.is_none()) {
        *body_truth.entry(canon(&r.name)).or_insert(0) += 1;
    }
    for r in &truth_rows {
        shown.entry(canon(&r.name)).or_insert_with(|| r.name.clone());
    }
    let index = Index::build(params, db.iter().copied())?;
    let teachers = Teachers::of(all.iter().filter(|m| m.name.is_some()));
    Ok(Prepared { _dir: dir, dict, index, truth, per_part, body_truth, shown, teachers })
}

impl Prepared {
    /// The names of the database, canonical, in order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.shown.keys().map(String::as_str)
    }

    pub fn dictionary(&self) -> &Dictionary {
        &self.dict
    }

    /// Scores `mode` for `target`.
    pub fn score(&self, target: Target, mode: Mode) -> Result<Report, EvalError> {
        let mut rows = Vec::new();
        let mut ap = Vec::new();
        let mut p_at_r = Vec::new();
        let all_names = self.all_name_patterns(target);
        for (canon, shown) in &self.shown {
            let appearances = self.appearances(target, canon);
            if appearances == 0 {
                continue;
            }
            // The ranked list of database items for this name, best first: ids for a part,
            // a representative motion per range for the body.
            let ranked = self.retrieve(target, canon, mode, &all_names, appearances)?;
            let correct = ranked.iter().filter(|id| self.truth.get(id) == Some(canon)).count();
            rows.push(Row {
                name: shown.clone(),
                appearances,
                retrieved: ranked.len(),
                correct,
                faults: ranked.len() - correct,
            });
            if matches!(mode, Mode::Ranked(_)) {
                let full = self.retrieve(target, canon, Mode::Ranked(usize::MAX / 2), &all_names, appearances)?;
                let rel: Vec<bool> = full.iter().map(|id| self.truth.get(id) == Some(canon)).collect();
                p_at_r.push(rel.iter().take(appearances).filter(|&&r| r).count() as f64 / appearances as f64);
                ap.push(average_precision(&rel, appearances));
            }
        }
        let sum = |f: fn(&Row) -> usize| rows.iter().map(f).sum::<usize>() as f64;
        let (app, ret, cor) = (sum(|r| r.appearances), sum(|r| r.retrieved), sum(|r| r.correct));
        let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
        Ok(Report {
            mode: mode.to_string(),
            part: target.to_string(),
            recall: if app > 0.0 { cor / app } else { 0.0 },
            precision: if ret > 0.0 { cor / ret } else { 0.0 },
            p_at_r: mean(&p_at_r),
            map: mean(&ap),
            rows,
        })
    }

    /// Which names the searches of `mode` retrieve for the database items of each name.
    pub fn confusion(&self, target: Target, mode: Mode) -> Result<Confusion, EvalError> {
        let names: Vec<String> = self.shown.keys().cloned().collect();
        let all_names = self.all_name_patterns(target);
        let mut counts = vec![vec![0; names.len()]; names.len()];
        let mut hit: std::collections::HashSet<MotionId> = std::collections::HashSet::new();
        let row = |n: &str| names.iter().position(|x| x == n);
        for (col, canon) in names.iter().enumerate() {
            let appearances = self.appearances(target, canon);
            for id in self.retrieve(target, canon, mode, &all_names, appearances.max(1))? {
                if let Some(r) = self.truth.get(&id).and_then(|t| row(t)) {
                    counts[r][col] += 1;
                }
                hit.insert(id);
            }
        }
        let missed = names
            .iter()
            .map(|n| {
                let found = hit.iter().filter(|id| self.truth.get(id) == Some(n)).count();
                self.appearances(target, n).saturating_sub(found)
            })
            .collect();
        Ok(Confusion { mode: mode.to_string(), part: target.to_string(), names, counts, missed })
    }

    fn appearances(&self, target: Target, canon: &str) -> usize {
        match target {
            Target::Part(p) => {
                self.per_part[p.index()].iter().filter(|id| self.truth.get(id).is_some_and(|t| t == canon)).count()
            }
            Target::Body => self.body_truth.get(canon).copied().unwrap_or(0),
        }
    }

    /// Generated patterns of every teacher name, per part (for `nearest` and body queries).
    fn all_name_patterns(&self, target: Target) -> Vec<(String, Vec<(Part, Pattern)>)> {
        let parts: Vec<Part> = match target {
            Target::Part(p) => vec![p],
            Target::Body => Part::ALL.to_vec(),
        };
        let mut by_name: BTreeMap<String, Vec<(Part, Pattern)>> = BTreeMap::new();
        for &p in &parts {
            for (n, pat) in generate::generate_all_names(p, &self.dict) {
                by_name.entry(n).or_default().push((p, pat));
            }
        }
        by_name.into_iter().collect()
    }

    fn patterns_of(&self, target: Target, canon: &str) -> Vec<(Part, Pattern)> {
        let parts: Vec<Part> = match target {
            Target::Part(p) => vec![p],
            Target::Body => Part::ALL.to_vec(),
        };
        parts
            .into_iter()
            .filter_map(|p| match generate::generate_from_text(canon, p, &self.dict) {
                Ok(pat) => Some((p, pat)),
                Err(GenerateError::Blank { .. }) | Err(GenerateError::UnknownWords { .. }) => None,
                Err(_) => None,
            })
            .collect()
    }

    fn retrieve(
        &self,
        target: Target,
        canon: &str,
        mode: Mode,
        all_names: &[(String, Vec<(Part, Pattern)>)],
        appearances: usize,
    ) -> Result<Vec<MotionId>, EvalError> {
        match (target, mode) {
            (Target::Part(p), Mode::Knn(k)) => {
                if !self.teachers.teaches(p, canon) {
                    return Ok(Vec::new());
                }
                let hits = self.index.search_knn(p, canon, self.teachers.part(p), k)?;
                return Ok(hits.into_iter().map(|h| h.id).collect());
            }
            (Target::Body, Mode::Knn(k)) => {
                if !self.teachers.teaches_body(canon) {
                    return Ok(Vec::new());
                }
                return Ok(self
                    .index
                    .search_body_knn(canon, self.teachers.bodies(), k)?
                    .into_iter()
                    .map(|h| h.motions[0].1)
                    .collect());
            }
            _ => {}
        }
        let query = self.patterns_of(target, canon);
        if query.is_empty() {
            return Ok(Vec::new());
        }
        // `ranked` without a meaningful K retrieves as many as the name appears.
        let mode = match mode {
            Mode::Ranked(0) => Mode::Ranked(appearances),
            m => m,
        };
        match (target, mode) {
            (Target::Part(p), Mode::Nearest { reject }) => {
                let names: Vec<(String, Pattern)> =
                    all_names.iter().filter_map(|(n, q)| q.first().map(|(_, pat)| (n.clone(), pat.clone()))).collect();
                if !names.iter().any(|(n, _)| n == canon) {
                    return Ok(Vec::new());
                }
                Ok(self.index.search_nearest(p, canon, &names, reject)?.into_iter().map(|h| h.id).collect())
            }
            (Target::Part(p), m) => Ok(self.index.search(p, &query[0].1, m)?.into_iter().map(|h| h.id).collect()),
            (Target::Body, Mode::Nearest { reject }) => {
                if !all_names.iter().any(|(n, _)| n == canon) {
                    return Ok(Vec::new());
                }
                Ok(self
                    .index
                    .search_body_nearest(canon, all_names, reject)?
                    .into_iter()
                    .map(|h| h.motions[0].1)
                    .collect())
            }
            (Target::Body, m) => Ok(self.index.search_body(&query, m)?.into_iter().map(|h| h.motions[0].1).collect()),
        }
    }
}

/// Average precision of a ranked relevance list with `total` relevant items.
fn average_precision(rel: &[bool], total: usize) -> f64 {
    let mut hits = 0;
    let mut sum = 0.0;
    for (i, &r) in rel.iter().enumerate() {
        if r {
            hits += 1;
            sum += hits as f64 / (i + 1) as f64;
        }
    }
    if total == 0 {
        0.0
    } else {
        sum / total as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn average_precision_of_simple_rankings() {
        assert_eq!(average_precision(&[true, true, false], 2), 1.0);
        assert!((average_precision(&[false, true, false, true], 2) - (0.5 + 0.5) / 2.0).abs() < 1e-12);
        assert_eq!(average_precision(&[false, false], 2), 0.0);
    }
}
