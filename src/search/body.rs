//! Body search: the whole body over the time ranges that all five parts share.
//!
//! A *shared range* is a [`Span`] `(take, start, end)` for which every one of the five parts has a
//! motion with exactly that range — what boundaries without a part give (operator marks for the
//! whole body, whole labelled clips), not the per-part boundaries the segmenter detects. The index
//! keeps, per range, the slots of each part's motions there ([`Shared`]), updated on every insert
//! and remove.
//!
//! A body query is one pattern per part; parts whose pattern is all `-` (or that the query leaves
//! out) do not take part. A range matches when every taking part has a motion there that matches
//! (`exact`, `within:K`; answered from the per-part bitmaps, starting from the smallest); its
//! distance is the *sum* over the taking parts of each part's mean distance (0 for `exact`), and
//! `ranked:K` gives the K ranges of smallest sum (a scan over the shared ranges, which are few:
//! one per clip). [`Index::search_body_nearest`] compares names that may define different parts,
//! so there a name's distance is the *mean* over its taking parts. Where a part has several
//! motions with the same range, the best of them stands for the part. Ties are broken by range
//! (take, start, end).

use super::distance::Compiled;
use super::index::{check_reject, Index, PartIndex, Span};
use super::{Mode, SearchError};
use crate::part::Part;
use crate::pattern::Pattern;
use crate::store::MotionId;
use roaring::RoaringBitmap;
use std::collections::{HashMap, HashSet};

/// One retrieved range: its distance and the motion standing for each of the five parts there
/// (for a part of the query the best-matching one, otherwise the lowest id).
#[derive(Clone, Debug, PartialEq)]
pub struct BodyHit {
    pub span: Span,
    pub distance: f32,
    pub motions: Vec<(Part, MotionId)>,
}

/// Ranges → per part, the slots of that part's motions with exactly that range.
#[derive(Default)]
pub(super) struct Shared {
    map: HashMap<Span, [Vec<u32>; 5]>,
    complete: usize,
}

fn is_complete(e: &[Vec<u32>; 5]) -> bool {
    e.iter().all(|v| !v.is_empty())
}

impl Shared {
    pub(super) fn insert(&mut self, span: Span, part: Part, slot: u32) {
        let e = self.map.entry(span).or_default();
        let was = is_complete(e);
        e[part.index()].push(slot);
        if !was && is_complete(e) {
            self.complete += 1;
        }
    }

    pub(super) fn remove(&mut self, span: Span, part: Part, slot: u32) {
        let Some(e) = self.map.get_mut(&span) else { return };
        let was = is_complete(e);
        e[part.index()].retain(|&s| s != slot);
        if was && !is_complete(e) {
            self.complete -= 1;
        }
        if e.iter().all(|v| v.is_empty()) {
            self.map.remove(&span);
        }
    }

    pub(super) fn complete(&self) -> usize {
        self.complete
    }

    fn complete_ranges(&self) -> impl Iterator<Item = (&Span, &[Vec<u32>; 5])> {
        self.map.iter().filter(|(_, e)| is_complete(e))
    }
}

/// One taking part of a query.
struct Taking {
    part: Part,
    c: Compiled,
}

impl Index {
    /// Ranges shared by all five parts.
    pub fn shared_ranges(&self) -> usize {
        self.shared.complete()
    }

    /// Ranges matching a body query (one pattern per part; all-`-` patterns do not take part),
    /// best first. [`Mode::Nearest`] needs every name's patterns: use
    /// [`Index::search_body_nearest`].
    pub fn search_body(&self, query: &[(Part, Pattern)], mode: Mode) -> Result<Vec<BodyHit>, SearchError> {
        let taking = self.taking(query)?;
        let mut hits = match mode {
            Mode::Exact | Mode::Within(_) => {
                let k = if let Mode::Within(k) = mode { k } else { 0 };
                let sets: Vec<RoaringBitmap> = taking.iter().map(|t| self.part(t.part).within_set(&t.c, k)).collect();
                let (first, _) = sets.iter().enumerate().min_by_key(|(_, s)| s.len()).expect("a taking part");
                let pi = self.part(taking[first].part);
                let mut done = HashSet::new();
                let mut hits = Vec::new();
                for slot in &sets[first] {
                    let span = pi.spans[slot as usize];
                    let Some(e) = self.shared.map.get(&span).filter(|e| is_complete(e)) else { continue };
                    if !done.insert(span) {
                        continue;
                    }
                    if let Some(h) = self.range_hit(span, e, &taking, Some(&sets)) {
                        hits.push(h);
                    }
                }
                hits
            }
            Mode::Ranked(k) => {
                let mut hits: Vec<BodyHit> = self
                    .shared
                    .complete_ranges()
                    .filter_map(|(&span, e)| self.range_hit(span, e, &taking, None))
                    .collect();
                sort(&mut hits);
                hits.truncate(k);
                hits
            }
            Mode::Nearest { .. } => return Err(SearchError::NearestNeedsNames(mode)),
            Mode::Knn(_) => return Err(SearchError::KnnNeedsTeachers(mode)),
        };
        sort(&mut hits);
        Ok(hits)
    }

    /// The ranges retrieved for `name` under [`Mode::Nearest`] with body patterns: a range is
    /// retrieved when no other name of `names` is strictly nearer to it than `name` (ties
    /// retrieve for each) and `name`'s distance is at most `reject`. A name's distance to a range
    /// is the mean over its parts that are not all `-` of each part's mean distance (names may
    /// define different parts). `name`'s patterns are its first entry; a name all of whose
    /// patterns are all `-` is no rival.
    pub fn search_body_nearest(
        &self,
        name: &str,
        names: &[(String, Vec<(Part, Pattern)>)],
        reject: f32,
    ) -> Result<Vec<BodyHit>, SearchError> {
        check_reject(reject)?;
        let own = &names.iter().find(|(n, _)| n == name).ok_or_else(|| SearchError::UnknownName(name.into()))?.1;
        let own = self.taking(own)?;
        let mut rivals = Vec::new();
        for (n, q) in names {
            if n == name {
                continue;
            }
            match self.taking(q) {
                Ok(t) => rivals.push(t),
                Err(SearchError::BlankBody) => {}
                Err(e) => return Err(e),
            }
        }
        let mean_over = |t: &[Taking], e: &[Vec<u32>; 5]| -> f64 {
            let sum: f64 = t.iter().map(|t| self.best(t, &e[t.part.index()], None).map_or(0.0, |b| b.0)).sum();
            sum / t.len() as f64
        };
        let mut hits = Vec::new();
        for (&span, e) in self.shared.complete_ranges() {
            let dx = mean_over(&own, e);
            if dx as f32 > reject || rivals.iter().any(|r| mean_over(r, e) < dx) {
                continue;
            }
            if let Some(mut h) = self.range_hit(span, e, &own, None) {
                h.distance = dx as f32;
                hits.push(h);
            }
        }
        sort(&mut hits);
        Ok(hits)
    }

    /// The ranges retrieved for `name` under [`Mode::Knn`]`(k)` with whole-body teacher motions
    /// (one `(name, patterns per part)` per teacher range, usually its keys as patterns): a
    /// range is retrieved when its `k` nearest teachers (ties at the k-th included) vote most
    /// for `name`. A teacher's distance to a range is the mean over the teacher's parts that are
    /// not all `-` of each part's mean distance, as in [`Index::search_body_nearest`]; a teacher
    /// all of whose patterns are `-` does not vote. Sorted by the distance to `name`'s nearest
    /// teacher, then range.
    pub fn search_body_knn(
        &self,
        name: &str,
        teachers: &[(String, Vec<(Part, Pattern)>)],
        k: usize,
    ) -> Result<Vec<BodyHit>, SearchError> {
        if k == 0 {
            return Err(SearchError::BadKnn);
        }
        let (names, idx) = super::knn::name_indices(teachers);
        let own = names.iter().position(|n| *n == name).ok_or_else(|| SearchError::UnknownName(name.into()))?;
        let mut voters = Vec::with_capacity(teachers.len());
        for ((_, q), &i) in teachers.iter().zip(&idx) {
            match self.taking(q) {
                Ok(t) => voters.push((i, t)),
                Err(SearchError::BlankBody) => {}
                Err(e) => return Err(e),
            }
        }
        let own_taking = match voters.iter().find(|(i, _)| *i == own) {
            Some((_, t)) => t,
            None => return Ok(Vec::new()),
        };
        let mut hits = Vec::new();
        for (&span, e) in self.shared.complete_ranges() {
            let d: Vec<(usize, f64, f64)> = voters
                .iter()
                .map(|(i, t)| {
                    let sum: f64 = t.iter().map(|t| self.best(t, &e[t.part.index()], None).map_or(0.0, |b| b.0)).sum();
                    (*i, sum, t.len() as f64)
                })
                .collect();
            let cmp = |a: &(usize, f64, f64), b: &(usize, f64, f64)| (a.1 / a.2).total_cmp(&(b.1 / b.2));
            let Some(dx) = super::knn::vote(d, names.len(), own, k, cmp) else { continue };
            if let Some(mut h) = self.range_hit(span, e, own_taking, None) {
                h.distance = dx;
                hits.push(h);
            }
        }
        sort(&mut hits);
        Ok(hits)
    }

    fn part(&self, p: Part) -> &PartIndex {
        &self.parts[p.index()]
    }

    /// Checks a body query and compiles its taking parts.
    fn taking(&self, query: &[(Part, Pattern)]) -> Result<Vec<Taking>, SearchError> {
        let mut seen = [false; 5];
        let mut taking = Vec::new();
        for (part, pattern) in query {
            if std::mem::replace(&mut seen[part.index()], true) {
                return Err(SearchError::DuplicatePart { part: *part });
            }
            match self.part(*part).compile(*part, pattern, self.params()) {
                Ok(Some(c)) => taking.push(Taking { part: *part, c }),
                Ok(None) | Err(SearchError::BlankPattern { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        if self.shared.complete() == 0 {
            return Err(SearchError::NoSharedRanges);
        }
        if taking.is_empty() {
            return Err(SearchError::BlankBody);
        }
        Ok(taking)
    }

    /// A part's best motion among `slots` (only those in `filter` if given): `(mean, id)`.
    fn best(&self, t: &Taking, slots: &[u32], filter: Option<&RoaringBitmap>) -> Option<(f64, MotionId)> {
        let pi = self.part(t.part);
        slots
            .iter()
            .filter(|&&s| filter.is_none_or(|f| f.contains(s)))
            .map(|&s| (t.c.sum(pi.key(s)), pi.ids[s as usize]))
            .min()
            .map(|(sum, id)| (t.c.mean(sum) as f64, id))
    }

    /// The hit of a shared range if every taking part has a motion there (in its set, if given).
    fn range_hit(
        &self,
        span: Span,
        e: &[Vec<u32>; 5],
        taking: &[Taking],
        sets: Option<&[RoaringBitmap]>,
    ) -> Option<BodyHit> {
        let mut motions: Vec<(Part, MotionId)> = Part::ALL
            .iter()
            .map(|&p| {
                let pi = self.part(p);
                (p, e[p.index()].iter().map(|&s| pi.ids[s as usize]).min().expect("a complete range"))
            })
            .collect();
        let mut distance = 0f64;
        for (i, t) in taking.iter().enumerate() {
            let (d, id) = self.best(t, &e[t.part.index()], sets.map(|s| &s[i]))?;
            distance += d;
            motions[t.part.index()].1 = id;
        }
        Some(BodyHit { span, distance: distance as f32, motions })
    }
}

fn sort(hits: &mut [BodyHit]) {
    hits.sort_by(|a, b| a.distance.total_cmp(&b.distance).then(a.span.cmp(&b.span)));
}
