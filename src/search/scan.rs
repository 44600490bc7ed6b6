//! The linear scan: every key of the part compared with the pattern, one after the other.
//!
//! The baseline of `buyofu bench search` (keys held flat in memory per part, the fastest a scan
//! gets) and a reference for the tests. Same answers as [`Index`](super::Index), same order.

use super::distance::{accepts, nearer, Compiled};
use super::knn::Voters;
use super::{Hit, Mode, SearchError};
use crate::key::KeyParams;
use crate::part::Part;
use crate::pattern::Pattern;
use crate::store::MotionId;
use std::collections::BinaryHeap;

/// Keys per part, flat.
pub struct Scan {
    params: KeyParams,
    parts: [ScanPart; 5],
}

#[derive(Default)]
struct ScanPart {
    len: usize,
    ids: Vec<MotionId>,
    keys: Vec<u8>,
}

impl ScanPart {
    fn keys(&self) -> impl Iterator<Item = (MotionId, &[u8])> {
        self.ids.iter().copied().zip(self.keys.chunks_exact(self.len.max(1)))
    }
}

impl Scan {
    pub fn new(params: KeyParams) -> Scan {
        Scan { params, parts: Default::default() }
    }

    /// Adds a motion's key (levels below `m`; every key of a part of one length).
    pub fn push(&mut self, id: MotionId, part: Part, key: &[u8]) -> Result<(), SearchError> {
        let p = &mut self.parts[part.index()];
        if key.is_empty() || key.iter().any(|&l| l >= self.params.m) {
            return Err(SearchError::BadKey { id, msg: format!("not a key of levels below m = {}", self.params.m) });
        }
        if p.len == 0 {
            p.len = key.len();
        } else if p.len != key.len() {
            return Err(SearchError::KeyLength { id, part, got: key.len(), want: p.len });
        }
        p.ids.push(id);
        p.keys.extend_from_slice(key);
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.parts.iter().map(|p| p.ids.len()).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn compile(&self, part: Part, pattern: &Pattern) -> Result<Option<Compiled>, SearchError> {
        let p = &self.parts[part.index()];
        if pattern.is_blank() {
            return Err(SearchError::BlankPattern { part });
        }
        if p.len == 0 {
            return Ok(None);
        }
        Compiled::new(part, pattern, p.len, self.params).map(Some)
    }

    /// As [`Index::search`](super::Index::search).
    pub fn search(&self, part: Part, pattern: &Pattern, mode: Mode) -> Result<Vec<Hit>, SearchError> {
        let Some(c) = self.compile(part, pattern)? else { return Ok(Vec::new()) };
        let p = &self.parts[part.index()];
        let mut v: Vec<(u32, MotionId)> = match mode {
            Mode::Exact => p.keys().filter(|(_, k)| c.within(k, 0)).map(|(id, _)| (0, id)).collect(),
            Mode::Within(w) => p.keys().filter(|(_, k)| c.within(k, w)).map(|(id, k)| (c.sum(k), id)).collect(),
            Mode::Ranked(n) => {
                // The n best so far, worst on top.
                let mut heap = BinaryHeap::with_capacity(n.min(p.ids.len()).saturating_add(1));
                for (id, k) in p.keys() {
                    let s = (c.sum(k), id);
                    if heap.len() < n {
                        heap.push(s);
                    } else if heap.peek().is_some_and(|top| s < *top) {
                        heap.pop();
                        heap.push(s);
                    }
                }
                heap.into_vec()
            }
            Mode::Nearest { .. } => return Err(SearchError::NearestNeedsNames(mode)),
            Mode::Knn(_) => return Err(SearchError::KnnNeedsTeachers(mode)),
        };
        v.sort_unstable();
        Ok(v.into_iter().map(|(s, id)| Hit { id, distance: c.mean(s) }).collect())
    }

    /// As [`Index::search_nearest`](super::Index::search_nearest).
    pub fn search_nearest(
        &self,
        part: Part,
        name: &str,
        names: &[(String, Pattern)],
        reject: f32,
    ) -> Result<Vec<Hit>, SearchError> {
        super::index::check_reject(reject)?;
        let own = &names.iter().find(|(n, _)| n == name).ok_or_else(|| SearchError::UnknownName(name.into()))?.1;
        let Some(c) = self.compile(part, own)? else { return Ok(Vec::new()) };
        let rivals = names
            .iter()
            .filter(|(n, p)| n != name && !p.is_blank())
            .map(|(_, p)| self.compile(part, p).map(|c| c.expect("the part has motions")))
            .collect::<Result<Vec<_>, _>>()?;
        let mut v: Vec<(u32, MotionId)> = self.parts[part.index()]
            .keys()
            .filter_map(|(id, k)| {
                let sx = c.sum(k);
                let ok = accepts(sx, c.defined(), reject)
                    && rivals.iter().all(|r| nearer(r.sum(k), r.defined(), sx, c.defined()).is_ge());
                ok.then_some((sx, id))
            })
            .collect();
        v.sort_unstable();
        Ok(v.into_iter().map(|(s, id)| Hit { id, distance: c.mean(s) }).collect())
    }

    /// As [`Index::search_knn`](super::Index::search_knn).
    pub fn search_knn(
        &self,
        part: Part,
        name: &str,
        teachers: &[(String, Pattern)],
        k: usize,
    ) -> Result<Vec<Hit>, SearchError> {
        let Some(voters) = self.voters(part, name, teachers, k)? else { return Ok(Vec::new()) };
        let mut v: Vec<Hit> = self.parts[part.index()]
            .keys()
            .filter_map(|(id, key)| voters.retrieves(key).map(|distance| Hit { id, distance }))
            .collect();
        v.sort_unstable_by(|a, b| a.distance.total_cmp(&b.distance).then(a.id.cmp(&b.id)));
        Ok(v)
    }

    fn voters(
        &self,
        part: Part,
        name: &str,
        teachers: &[(String, Pattern)],
        k: usize,
    ) -> Result<Option<Voters>, SearchError> {
        Voters::build(name, teachers, k, |p| self.compile(part, p))
    }
}
