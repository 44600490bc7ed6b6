//! The inverted index: per part, element position × letter → the motions with that letter there.
//!
//! # Design
//!
//! - **Per part, dense ids.** Each part numbers its motions with dense `u32` ids (slots) and keeps
//!   a side table slot → [`MotionId`] (`ids`), so that the [`RoaringBitmap`]s are over a compact
//!   range (a part's motions are interleaved with the other parts' in the store's id space; dense
//!   slots give denser, faster containers). Slots freed by [`Index::remove`] are reused. A map
//!   [`MotionId`] → (part, slot) serves removal and search by example.
//! - **Postings.** For a part whose keys have `L` letters: `L · m` bitmaps, `postings[e·m + l]` =
//!   slots whose key has letter `l` at element `e`, and `alive` = every slot in use. The letters of
//!   one element are disjoint, so the size of a union of letters is the sum of their sizes.
//! - **Keys only.** Beside the bitmaps the index keeps each motion's key (`L` bytes a slot, flat)
//!   for exact distances, and its time range ([`Span`]) for body search. It keeps no unquantized
//!   values: every mode is defined on levels, and the measured cost of quantization is small
//!   (DESIGN.md, "What is known"), so ranking by values would change the answers for little gain.
//! - **Key layout.** All keys of a part have one length (`6n` per representative site), set by
//!   the first motion of the part (reset when the part empties); `n` and `m` are fixed per index:
//!   after re-keying with other parameters, build a new index.
//!
//! # Answering
//!
//! - `exact`: the intersection over the pattern's defined elements of `postings[e·m + p_e]`,
//!   smallest first, stopping when empty. No key is read.
//! - `within:K`: the intersection over elements of the union of the letters within K of the
//!   pattern's letter (circular on angles); an element all of whose letters are within K is
//!   skipped. Keys are read only to report each hit's distance.
//! - `ranked:K`: threshold search on the summed distance `S`. A key whose sum is ≤ S differs at no
//!   more than S elements, so (pigeonhole) dealing the defined elements into S + 1 groups, at
//!   least one group matches exactly: the union of the groups' intersections holds every motion
//!   with sum ≤ S. Those candidates are verified with their keys. Starting at S = 0, S grows
//!   (to the K-th smallest sum verified so far, or 2S + 1) until at least K motions with sum ≤ S
//!   are known; they are then exactly the K best (every other motion has a larger sum). Ties are
//!   broken by motion id.
//! - `nearest`: the candidates of X's threshold `⌊reject · defined⌋` as above (every motion when
//!   there is no rejection), each checked against every other name's pattern exactly.

use super::body::Shared;
use super::distance::{accepts, nearer, Compiled};
use super::{Hit, Mode, SearchError};
use crate::key::KeyParams;
use crate::part::Part;
use crate::pattern::Pattern;
use crate::store::{MotionId, MotionRecord, Store, TakeId};
use roaring::RoaringBitmap;
use std::borrow::{Borrow, Cow};
use std::collections::HashMap;
use std::fmt;

/// A time range of a take: frames `start..end` (end exclusive), as in [`MotionRecord`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Span {
    pub take: TakeId,
    pub start: u64,
    pub end: u64,
}

impl Span {
    pub fn of(rec: &MotionRecord) -> Span {
        Span { take: rec.take, start: rec.start, end: rec.end }
    }
}

/// The searchable form of every stored motion's key; see the module documentation.
pub struct Index {
    params: KeyParams,
    pub(super) parts: [PartIndex; 5],
    by_id: HashMap<MotionId, (Part, u32)>,
    pub(super) shared: Shared,
}

/// One part's motions.
pub(super) struct PartIndex {
    /// Letters per key; 0 while the part is empty.
    pub(super) len: usize,
    m: usize,
    /// Slot → motion id (stale for free slots).
    pub(super) ids: Vec<MotionId>,
    /// Slot → key, `len` levels a slot.
    keys: Vec<u8>,
    /// Slot → time range.
    pub(super) spans: Vec<Span>,
    free: Vec<u32>,
    pub(super) alive: RoaringBitmap,
    postings: Vec<RoaringBitmap>,
}

impl PartIndex {
    fn new(m: u8) -> PartIndex {
        PartIndex {
            len: 0,
            m: m as usize,
            ids: Vec::new(),
            keys: Vec::new(),
            spans: Vec::new(),
            free: Vec::new(),
            alive: RoaringBitmap::new(),
            postings: Vec::new(),
        }
    }

    #[inline]
    pub(super) fn key(&self, slot: u32) -> &[u8] {
        let at = slot as usize * self.len;
        &self.keys[at..at + self.len]
    }

    fn insert(&mut self, id: MotionId, span: Span, key: &[u8]) -> u32 {
        if self.len == 0 {
            self.len = key.len();
            self.postings = vec![RoaringBitmap::new(); self.len * self.m];
        }
        debug_assert_eq!(key.len(), self.len);
        let slot = match self.free.pop() {
            Some(s) => {
                let at = s as usize * self.len;
                self.keys[at..at + self.len].copy_from_slice(key);
                self.ids[s as usize] = id;
                self.spans[s as usize] = span;
                s
            }
            None => {
                let s = u32::try_from(self.ids.len()).expect("more than 2^32 motions in one part");
                self.keys.extend_from_slice(key);
                self.ids.push(id);
                self.spans.push(span);
                s
            }
        };
        for (e, &l) in key.iter().enumerate() {
            self.postings[e * self.m + l as usize].insert(slot);
        }
        self.alive.insert(slot);
        slot
    }

    fn remove(&mut self, slot: u32) {
        let at = slot as usize * self.len;
        for e in 0..self.len {
            let l = self.keys[at + e] as usize;
            self.postings[e * self.m + l].remove(slot);
        }
        self.alive.remove(slot);
        if self.alive.is_empty() {
            *self = PartIndex::new(self.m as u8);
        } else {
            self.free.push(slot);
        }
    }

    /// Checks a pattern and compiles it; `None` when the part has no motions (nothing to find).
    pub(super) fn compile(
        &self,
        part: Part,
        pattern: &Pattern,
        params: KeyParams,
    ) -> Result<Option<Compiled>, SearchError> {
        let per_site = params.per_site();
        if pattern.is_empty() || pattern.len() % per_site != 0 {
            return Err(SearchError::PatternShape { got: pattern.len(), per_site });
        }
        if let Some((element, level)) =
            pattern.levels().iter().enumerate().find_map(|(e, l)| l.filter(|&l| l >= params.m).map(|l| (e, l)))
        {
            return Err(SearchError::PatternLevel { element, level, m: params.m });
        }
        if pattern.is_blank() {
            return Err(SearchError::BlankPattern { part });
        }
        if self.len == 0 {
            return Ok(None);
        }
        Compiled::new(part, pattern, self.len, params).map(Some)
    }

    /// The bitmap of motions with letter `l` at element `e`.
    fn posting(&self, e: usize, l: u8) -> &RoaringBitmap {
        &self.postings[e * self.m + l as usize]
    }

    /// Slots whose every defined element is within `k` levels of the pattern (0: exact).
    pub(super) fn within_set(&self, c: &Compiled, k: u8) -> RoaringBitmap {
        let mut sets: Vec<(u64, Cow<'_, RoaringBitmap>)> = Vec::with_capacity(c.defined());
        for (i, &(e, l)) in c.elements.iter().enumerate() {
            if k == 0 {
                let b = self.posting(e, l);
                sets.push((b.len(), Cow::Borrowed(b)));
                continue;
            }
            let letters: Vec<u8> = c.letters_within(i, k).collect();
            if letters.len() == self.m {
                continue; // every letter is near enough: this element excludes nothing
            }
            if let [one] = letters[..] {
                let b = self.posting(e, one);
                sets.push((b.len(), Cow::Borrowed(b)));
            } else {
                let size = letters.iter().map(|&l| self.posting(e, l).len()).sum();
                sets.push((
                    size,
                    Cow::Owned(letters.iter().map(|&l| self.posting(e, l)).fold(RoaringBitmap::new(), |a, b| a | b)),
                ));
            }
        }
        intersect(sets, &self.alive)
    }

    /// A superset of the slots whose summed distance is at most `s` (pigeonhole over `s + 1`
    /// groups that must each match exactly); `None` when that is every slot.
    fn threshold_candidates(&self, c: &Compiled, s: u32) -> Option<RoaringBitmap> {
        let groups = s as usize + 1;
        if s >= c.max_sum() || groups > c.defined() {
            return None;
        }
        // Most selective first, dealt round-robin, so that every group gets selective elements.
        let mut order: Vec<(u64, usize, u8)> =
            c.elements.iter().map(|&(e, l)| (self.posting(e, l).len(), e, l)).collect();
        order.sort_unstable();
        let mut out = RoaringBitmap::new();
        for g in 0..groups {
            let sets = order
                .iter()
                .skip(g)
                .step_by(groups)
                .map(|&(size, e, l)| (size, Cow::Borrowed(self.posting(e, l))))
                .collect();
            out |= intersect(sets, &self.alive);
        }
        Some(out)
    }

    /// The `k` best `(sum, slot)`, sorted by sum then motion id.
    pub(super) fn ranked(&self, c: &Compiled, k: usize) -> Vec<(u32, u32)> {
        let total = self.alive.len();
        let mut seen = RoaringBitmap::new();
        let mut verified: Vec<(u32, u32)> = Vec::new();
        let mut s = 0u32;
        let complete = loop {
            let fresh = match self.threshold_candidates(c, s) {
                Some(cands) => cands - &seen,
                None => &self.alive - &seen,
            };
            verified.extend(fresh.iter().map(|slot| (c.sum(self.key(slot)), slot)));
            seen |= fresh;
            if verified.len() as u64 == total {
                break true;
            }
            if verified.iter().filter(|v| v.0 <= s).count() >= k {
                break false;
            }
            let next = if verified.len() >= k {
                let mut sums: Vec<u32> = verified.iter().map(|v| v.0).collect();
                *sums.select_nth_unstable(k - 1).1
            } else {
                s * 2 + 1
            };
            s = next.max(s + 1);
        };
        if !complete {
            verified.retain(|v| v.0 <= s);
        }
        self.sort(&mut verified);
        verified.truncate(k);
        verified
    }

    /// Motions retrieved for X (`c`) among `rivals`: `(X's sum, slot)` sorted.
    fn nearest(&self, c: &Compiled, rivals: &[Compiled], reject: f32) -> Vec<(u32, u32)> {
        let smax = c.max_sum_within(reject);
        let cands = self.threshold_candidates(c, smax).unwrap_or_else(|| self.alive.clone());
        let n = c.defined();
        let mut out: Vec<(u32, u32)> = cands
            .iter()
            .filter_map(|slot| {
                let key = self.key(slot);
                let sx = c.sum(key);
                let retrieved = accepts(sx, n, reject)
                    && rivals.iter().all(|r| nearer(r.sum(key), r.defined(), sx, n) != std::cmp::Ordering::Less);
                retrieved.then_some((sx, slot))
            })
            .collect();
        self.sort(&mut out);
        out
    }

    /// Sorts `(sum, slot)` by sum, then motion id.
    fn sort(&self, v: &mut [(u32, u32)]) {
        v.sort_unstable_by_key(|&(sum, slot)| (sum, self.ids[slot as usize]));
    }

    fn hits(&self, c: &Compiled, v: &[(u32, u32)]) -> Vec<Hit> {
        v.iter().map(|&(sum, slot)| Hit { id: self.ids[slot as usize], distance: c.mean(sum) }).collect()
    }

    /// Sums of a set of slots, sorted.
    fn scored(&self, c: &Compiled, set: &RoaringBitmap) -> Vec<(u32, u32)> {
        let mut v: Vec<(u32, u32)> = set.iter().map(|slot| (c.sum(self.key(slot)), slot)).collect();
        self.sort(&mut v);
        v
    }
}

/// Intersection of `sets` (smallest first, stopping when empty); `all` when there are none.
fn intersect(mut sets: Vec<(u64, Cow<'_, RoaringBitmap>)>, all: &RoaringBitmap) -> RoaringBitmap {
    sets.sort_unstable_by_key(|s| s.0);
    let mut it = sets.into_iter();
    let Some((_, first)) = it.next() else {
        return all.clone();
    };
    let mut acc = first.into_owned();
    for (_, b) in it {
        if acc.is_empty() {
            break;
        }
        acc &= &*b;
    }
    acc
}

impl Index {
    /// An empty index for keys made with `params`.
    pub fn new(params: KeyParams) -> Index {
        Index {
            params,
            parts: Part::ALL.map(|_| PartIndex::new(params.m)),
            by_id: HashMap::new(),
            shared: Shared::default(),
        }
    }

    /// An index of `motions` (for example the store's at start-up).
    pub fn build<R: Borrow<MotionRecord>>(
        params: KeyParams,
        motions: impl IntoIterator<Item = R>,
    ) -> Result<Index, SearchError> {
        let mut ix = Index::new(params);
        for r in motions {
            ix.insert(r.borrow())?;
        }
        Ok(ix)
    }

    /// The index of every motion a search sees in `store` ([`Store::all_motions`]: discarded
    /// takes hidden), with the store's key parameters (the default if none were recorded).
    pub fn from_store(store: &Store) -> Result<Index, SearchError> {
        let params = store.params()?.map(|(p, _)| p).unwrap_or_default();
        let mut ix = Index::new(params);
        for r in store.all_motions()? {
            ix.insert(&r?)?;
        }
        Ok(ix)
    }

    pub fn params(&self) -> KeyParams {
        self.params
    }

    /// Motions indexed.
    pub fn len(&self) -> usize {
        self.by_id.len()
    }

    pub fn is_empty(&self) -> bool {
        self.by_id.is_empty()
    }

    /// Motions of one part.
    pub fn part_len(&self, part: Part) -> usize {
        self.parts[part.index()].alive.len() as usize
    }

    /// The key length of a part's motions (`None` while it has none).
    pub fn key_len(&self, part: Part) -> Option<usize> {
        Some(self.parts[part.index()].len).filter(|&l| l > 0)
    }

    pub fn contains(&self, id: MotionId) -> bool {
        self.by_id.contains_key(&id)
    }

    /// A motion's part and key letters.
    pub fn key(&self, id: MotionId) -> Option<(Part, &[u8])> {
        let &(part, slot) = self.by_id.get(&id)?;
        Some((part, self.parts[part.index()].key(slot)))
    }

    /// Adds a motion, or replaces its entry if its id is indexed already (re-keying).
    pub fn insert(&mut self, rec: &MotionRecord) -> Result<(), SearchError> {
        self.insert_key(rec.id, rec.part, Span::of(rec), rec.key.levels())
    }

    /// [`Index::insert`] from the parts of a record.
    pub fn insert_key(&mut self, id: MotionId, part: Part, span: Span, key: &[u8]) -> Result<(), SearchError> {
        let per_site = self.params.per_site();
        if key.is_empty() || key.len() % per_site != 0 {
            return Err(SearchError::BadKey {
                id,
                msg: format!("{} letters: not a multiple of 6n = {per_site}", key.len()),
            });
        }
        if let Some(l) = key.iter().find(|&&l| l >= self.params.m) {
            return Err(SearchError::BadKey { id, msg: format!("level {l} is not below m = {}", self.params.m) });
        }
        let pi = &self.parts[part.index()];
        // The part's length binds unless this motion is the part's only one (it is replaced).
        let only_self = pi.alive.len() == 1 && self.by_id.get(&id).is_some_and(|&(p, _)| p == part);
        if pi.len != 0 && pi.len != key.len() && !only_self {
            return Err(SearchError::KeyLength { id, part, got: key.len(), want: pi.len });
        }
        self.remove(id);
        let slot = self.parts[part.index()].insert(id, span, key);
        self.by_id.insert(id, (part, slot));
        self.shared.insert(span, part, slot);
        Ok(())
    }

    /// Removes a motion (discarded or purged take, or before re-keying); false if it was not
    /// indexed.
    pub fn remove(&mut self, id: MotionId) -> bool {
        let Some((part, slot)) = self.by_id.remove(&id) else {
            return false;
        };
        let pi = &mut self.parts[part.index()];
        self.shared.remove(pi.spans[slot as usize], part, slot);
        pi.remove(slot);
        true
    }

    /// Removes every motion of a take (discard or purge); returns how many.
    pub fn remove_take(&mut self, take: TakeId) -> usize {
        let ids: Vec<MotionId> = self
            .parts
            .iter()
            .flat_map(|pi| pi.alive.iter().filter(|&s| pi.spans[s as usize].take == take).map(|s| pi.ids[s as usize]))
            .collect();
        for &id in &ids {
            self.remove(id);
        }
        ids.len()
    }

    /// One part's motions matching `pattern` under `mode`, best first (distance, then id).
    /// [`Mode::Nearest`] needs every name's pattern: use [`Index::search_nearest`].
    pub fn search(&self, part: Part, pattern: &Pattern, mode: Mode) -> Result<Vec<Hit>, SearchError> {
        let pi = &self.parts[part.index()];
        let Some(c) = pi.compile(part, pattern, self.params)? else {
            return Ok(Vec::new());
        };
        Ok(match mode {
            Mode::Exact => {
                let mut hits: Vec<Hit> =
                    pi.within_set(&c, 0).iter().map(|s| Hit { id: pi.ids[s as usize], distance: 0.0 }).collect();
                hits.sort_unstable_by_key(|h| h.id);
                hits
            }
            Mode::Within(k) => pi.hits(&c, &pi.scored(&c, &pi.within_set(&c, k))),
            Mode::Ranked(k) => pi.hits(&c, &pi.ranked(&c, k)),
            Mode::Nearest { .. } => return Err(SearchError::NearestNeedsNames(mode)),
        })
    }

    /// The motions of `part` retrieved for `name` under [`Mode::Nearest`]: those to which no
    /// other name's pattern in `names` is strictly nearer than `name`'s (ties retrieve for each
    /// tied name) and whose distance to `name`'s pattern is at most `reject` (∞: no rejection).
    /// `name`'s pattern is its first entry in `names`; names whose pattern is all `-` are not
    /// rivals (they have no distance). Sorted by distance to `name`'s pattern, then id.
    pub fn search_nearest(
        &self,
        part: Part,
        name: &str,
        names: &[(String, Pattern)],
        reject: f32,
    ) -> Result<Vec<Hit>, SearchError> {
        check_reject(reject)?;
        let pi = &self.parts[part.index()];
        let own = &names.iter().find(|(n, _)| n == name).ok_or_else(|| SearchError::UnknownName(name.into()))?.1;
        let Some(c) = pi.compile(part, own, self.params)? else {
            return Ok(Vec::new());
        };
        let mut rivals = Vec::with_capacity(names.len());
        for (n, p) in names {
            if n == name || p.is_blank() {
                continue;
            }
            rivals.push(pi.compile(part, p, self.params)?.expect("the part has motions"));
        }
        Ok(pi.hits(&c, &pi.nearest(&c, &rivals, reject)))
    }

    /// Search by example: the motions of the same part nearest to motion `id`'s key, itself
    /// excluded. `mode` is `ranked:K` (the K nearest), `exact` or `within:K`.
    pub fn by_example(&self, id: MotionId, mode: Mode) -> Result<Vec<Hit>, SearchError> {
        let (part, key) = self.key(id).ok_or(SearchError::NoMotion(id))?;
        let pattern = Pattern::new(key.iter().map(|&l| Some(l)).collect());
        let mut hits = match mode {
            Mode::Ranked(k) => self.search(part, &pattern, Mode::Ranked(k.saturating_add(1)))?,
            Mode::Nearest { .. } => return Err(SearchError::NearestNeedsNames(mode)),
            _ => self.search(part, &pattern, mode)?,
        };
        hits.retain(|h| h.id != id);
        if let Mode::Ranked(k) = mode {
            hits.truncate(k);
        }
        Ok(hits)
    }
}

pub(super) fn check_reject(reject: f32) -> Result<(), SearchError> {
    if reject >= 0.0 {
        Ok(())
    } else {
        Err(SearchError::BadReject(reject))
    }
}

impl fmt::Debug for Index {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut d = f.debug_struct("Index");
        d.field("params", &self.params);
        for p in Part::ALL {
            d.field(p.name(), &self.part_len(p));
        }
        d.field("shared_ranges", &self.shared.complete()).finish()
    }
}
