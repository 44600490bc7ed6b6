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
//! - **Slot order.** [`Index::build`] (start-up) gives each part's slots in key order, so that
//!   similar keys are neighbours: the first elements' bitmaps are compact slot ranges, and a
//!   query's candidates share bitmap words and key-table cache lines (measured at 1M motions:
//!   within:1 and ranked:10 about 25–30 % faster). Later inserts take free or new slots.
//! - **Key layout.** All keys of a part have one length (`6n` per representative site), set by
//!   the first motion of the part (reset when the part empties); `n` and `m` are fixed per index:
//!   after re-keying with other parameters, build a new index.
//!
//! # Answering
//!
//! Each mode reduces to *conditions* "the letter at element e is one of a set", applied by
//! `select`: first the condition whose bitmaps span the fewest 2^16-slot chunks (it bounds every
//! later operation to those containers; with slots in key order the first elements' bitmaps
//! are compact: exact twice as fast at 1M motions), then the most selective (sizes kept beside
//! the bitmaps); the first two intersected, then each further condition applied to the running
//! set — intersect with the one letter's bitmap, or subtract the far letters' bitmaps (no union
//! is built). When the running set is down to [`VERIFY_AT`] slots, the remaining conditions are
//! read from those slots' keys, prefetched: on a large, cold index a bitmap test of a small set
//! costs a cache miss per slot *and condition*, a key one per slot for all of them (measured
//! with 200 000 motions in a part, thread CPU time: within:1 and ranked:10 about 25 % faster
//! than bitmaps alone, exact about even; reading keys at 8192 slots was slower again). A key's
//! letter is exactly its bitmap membership, so the answer is the same; nothing is scanned: only
//! slots that survived the bitmaps are read.
//!
//! - `exact`: one condition per defined element, its letter.
//! - `within:K`: per defined element, the letters within K (circular on angles); an element
//!   all of whose letters are within K excludes nothing and is dropped. Keys of the hits are
//!   read to report their distances.
//! - `ranked:K`: threshold search on the summed distance `S`. A key whose sum is ≤ S differs at no
//!   more than S elements, so (pigeonhole) dealing the defined elements into S + 1 groups, at
//!   least one group matches exactly: the union of the groups' exact matches holds every motion
//!   with sum ≤ S. Those candidates are verified with their keys. Starting at S = 0, S grows
//!   (to the K-th smallest sum verified so far, or 2S + 1) until at least K motions with sum ≤ S
//!   are known; they are then exactly the K best (every other motion has a larger sum). Ties are
//!   broken by motion id.
//! - `nearest`: the candidates of X's threshold (the largest sum whose mean is ≤ `reject`) as
//!   above — every motion when there is no rejection —, each checked exactly against every
//!   other name's pattern.

use super::body::Shared;
use super::distance::{accepts, nearer, Compiled};
use super::{Hit, Mode, SearchError};
use crate::key::{Key, KeyParams};
use crate::part::Part;
use crate::pattern::Pattern;
use crate::store::{MotionId, MotionRecord, Store, TakeId};
use roaring::RoaringBitmap;
use std::borrow::Borrow;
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

/// What the index keeps of a record, while building.
struct Entry {
    id: MotionId,
    part: Part,
    span: Span,
    key: Key,
}

impl Entry {
    fn of(r: &MotionRecord) -> Entry {
        Entry { id: r.id, part: r.part, span: Span::of(r), key: r.key.clone() }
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
    /// `postings[i].len()`, kept beside (reading it from the bitmaps chases cold pointers).
    counts: Vec<u32>,
    /// A range `(lo, hi)` of 2^16-slot chunks holding every member of `postings[i]` (widened on
    /// insert, never narrowed: an estimate of the containers an operation on it touches).
    chunks: Vec<(u16, u16)>,
    /// See [`VERIFY_AT`].
    verify_at: u64,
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
            counts: Vec::new(),
            chunks: Vec::new(),
            verify_at: VERIFY_AT,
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
            self.counts = vec![0; self.len * self.m];
            self.chunks = vec![(u16::MAX, 0); self.len * self.m];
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
            self.counts[e * self.m + l as usize] += 1;
            let (lo, hi) = &mut self.chunks[e * self.m + l as usize];
            let c = (slot >> 16) as u16;
            (*lo, *hi) = ((*lo).min(c), (*hi).max(c));
        }
        self.alive.insert(slot);
        slot
    }

    fn remove(&mut self, slot: u32) {
        let at = slot as usize * self.len;
        for e in 0..self.len {
            let l = self.keys[at + e] as usize;
            self.postings[e * self.m + l].remove(slot);
            self.counts[e * self.m + l] -= 1;
        }
        self.alive.remove(slot);
        if self.alive.is_empty() {
            let verify_at = self.verify_at;
            *self = PartIndex::new(self.m as u8);
            self.verify_at = verify_at;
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
        self.select((0..c.defined()).map(|i| self.cond(c.elements[i].0, c.near_mask(i, k))).collect())
    }

    /// A superset of the slots whose summed distance is at most `s` (pigeonhole over `s + 1`
    /// groups that must each match exactly); `None` when that is every slot.
    fn threshold_candidates(&self, c: &Compiled, s: u32) -> Option<RoaringBitmap> {
        let groups = s as usize + 1;
        if s >= c.max_sum() || groups > c.defined() {
            return None;
        }
        // Most selective first, dealt round-robin, so that every group gets selective elements.
        let mut order: Vec<Cond> = (0..c.defined()).map(|i| self.cond(c.elements[i].0, c.near_mask(i, 0))).collect();
        order.sort_unstable_by_key(|c| c.size);
        let mut out = RoaringBitmap::new();
        for g in 0..groups {
            out |= self.select(order.iter().skip(g).step_by(groups).copied().collect());
        }
        Some(out)
    }

    /// The condition "letter at `e` is one of `near`" with the size of its set.
    fn cond(&self, e: usize, near: u32) -> Cond {
        let size = letters(near).map(|l| self.counts[e * self.m + l as usize] as u64).sum();
        let (lo, hi) = letters(near)
            .map(|l| self.chunks[e * self.m + l as usize])
            .fold((u16::MAX, 0), |(a, b), (lo, hi)| (a.min(lo), b.max(hi)));
        Cond { e, near, size, chunks: hi.saturating_sub(lo) as u32 + 1 }
    }

    /// The slots meeting every condition. Bitmaps first, most selective first: the two smallest
    /// intersected, then each further condition applied to the running set — an intersection
    /// with its one letter's bitmap, or the removal of its far letters' bitmaps (no union is
    /// built). Once the running set is down to `verify_at` slots, the remaining conditions are
    /// read from those slots' keys (prefetched), a key's letter at `e` being exactly its
    /// membership in the bitmaps of `e`: on a cold index each bitmap probe of a small set is a
    /// cache miss per slot and condition, a key is one per slot for every condition at once.
    fn select(&self, mut conds: Vec<Cond>) -> RoaringBitmap {
        let full = (1u32 << self.m) - 1;
        conds.retain(|c| c.near != full);
        conds.sort_unstable_by_key(|c| c.size);
        // The first condition bounds every later operation to its chunks: take the narrowest
        // (with slots in key order, the first elements' bitmaps are compact ranges).
        if let Some(i) = (0..conds.len()).min_by_key(|&i| (conds[i].chunks, i)) {
            conds[..=i].rotate_right(1);
        }
        let Some(first) = conds.first() else {
            return self.alive.clone();
        };
        let (mut acc, mut next) = match (single(first.near), conds.get(1).and_then(|c| single(c.near))) {
            (Some(a), Some(b)) => (self.posting(first.e, a) & self.posting(conds[1].e, b), 2),
            _ => (self.near_set(first), 1),
        };
        while next < conds.len() && !acc.is_empty() {
            if acc.len() <= self.verify_at {
                let rest = &conds[next..];
                let mut kept = Vec::with_capacity(acc.len() as usize);
                self.each_key(acc.iter(), |slot, key| {
                    if rest.iter().all(|c| c.near >> key[c.e] & 1 == 1) {
                        kept.push(slot);
                    }
                });
                return RoaringBitmap::from_sorted_iter(kept).expect("slots in order");
            }
            let c = &conds[next];
            let near = c.near.count_ones();
            if let Some(l) = single(c.near) {
                acc &= self.posting(c.e, l);
            } else if self.m as u32 - near <= near {
                for l in letters(full & !c.near) {
                    acc -= self.posting(c.e, l);
                }
            } else {
                acc &= self.near_set(c);
            }
            next += 1;
        }
        acc
    }

    /// Calls `f(slot, key)` for each slot, prefetching the keys a few slots ahead.
    #[inline]
    fn each_key(&self, slots: impl Iterator<Item = u32>, mut f: impl FnMut(u32, &[u8])) {
        const AHEAD: usize = 8;
        let mut ring = [0u32; AHEAD];
        let mut n = 0usize;
        for slot in slots {
            self.prefetch(slot);
            if n >= AHEAD {
                let s = ring[n % AHEAD];
                f(s, self.key(s));
            }
            ring[n % AHEAD] = slot;
            n += 1;
        }
        for i in n.saturating_sub(AHEAD)..n {
            let s = ring[i % AHEAD];
            f(s, self.key(s));
        }
    }

    #[inline]
    fn prefetch(&self, slot: u32) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            let at = slot as usize * self.len;
            if let Some(k) = self.keys.get(at..at + self.len) {
                // SAFETY: a prefetch is only a hint (SSE, always present on x86_64); the
                // addresses are inside the key table.
                unsafe {
                    _mm_prefetch::<_MM_HINT_T0>(k.as_ptr() as *const i8);
                    _mm_prefetch::<_MM_HINT_T0>(k.as_ptr().add(self.len - 1) as *const i8);
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = slot;
    }

    /// The union of a condition's letters' bitmaps.
    fn near_set(&self, c: &Cond) -> RoaringBitmap {
        let mut it = letters(c.near);
        let first = it.next().map(|l| self.posting(c.e, l).clone()).unwrap_or_default();
        it.fold(first, |acc, l| acc | self.posting(c.e, l))
    }

    /// The `k` best `(sum, slot)`, sorted by sum then motion id.
    pub(super) fn ranked(&self, c: &Compiled, k: usize) -> Vec<(u32, u32)> {
        if k == 0 {
            return Vec::new();
        }
        let total = self.alive.len();
        let mut seen = RoaringBitmap::new();
        let mut verified: Vec<(u32, u32)> = Vec::new();
        let mut s = 0u32;
        let complete = loop {
            let fresh = match self.threshold_candidates(c, s) {
                Some(cands) => cands - &seen,
                None => &self.alive - &seen,
            };
            self.each_key(fresh.iter(), |slot, key| verified.push((c.sum(key), slot)));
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
        let mut out: Vec<(u32, u32)> = Vec::new();
        self.each_key(cands.iter(), |slot, key| {
            let sx = c.sum(key);
            if accepts(sx, n, reject)
                && rivals.iter().all(|r| nearer(r.sum(key), r.defined(), sx, n) != std::cmp::Ordering::Less)
            {
                out.push((sx, slot));
            }
        });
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
        let mut v: Vec<(u32, u32)> = Vec::with_capacity(set.len() as usize);
        self.each_key(set.iter(), |slot, key| v.push((c.sum(key), slot)));
        self.sort(&mut v);
        v
    }
}

/// Running sets of at most this many slots are checked on their keys (see `select`).
pub const VERIFY_AT: u64 = 1024;

/// "The letter at element `e` is one of `near`" (bit l = letter l); `size` = slots that meet it.
#[derive(Clone, Copy, Debug)]
struct Cond {
    e: usize,
    near: u32,
    size: u64,
    /// Chunks of 2^16 slots its bitmaps span (see `PartIndex::chunks`).
    chunks: u32,
}

/// The letters of a mask.
fn letters(mask: u32) -> impl Iterator<Item = u8> {
    (0..26u8).filter(move |l| mask >> l & 1 == 1)
}

/// The letter of a one-letter mask.
fn single(mask: u32) -> Option<u8> {
    (mask.count_ones() == 1).then(|| mask.trailing_zeros() as u8)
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
    ///
    /// Each part's motions are given slots in key order, so that motions with similar keys sit
    /// side by side: a query's candidates then share bitmap words and key-table cache lines.
    /// (Answers do not depend on slot order: ties are broken by motion id.) Should an id come
    /// twice, its last record counts.
    pub fn build<R: Borrow<MotionRecord>>(
        params: KeyParams,
        motions: impl IntoIterator<Item = R>,
    ) -> Result<Index, SearchError> {
        Index::build_entries(params, motions.into_iter().map(|r| Entry::of(r.borrow())).collect())
    }

    fn build_entries(params: KeyParams, mut entries: Vec<Entry>) -> Result<Index, SearchError> {
        // The last record of each id (stable sort: input order kept among equal ids).
        entries.sort_by_key(|e| e.id);
        entries.reverse();
        entries.dedup_by_key(|e| e.id);
        entries.sort_unstable_by(|a, b| (a.part, &a.key, a.id).cmp(&(b.part, &b.key, b.id)));
        let mut ix = Index::new(params);
        for e in &entries {
            ix.insert_key(e.id, e.part, e.span, e.key.levels())?;
        }
        Ok(ix)
    }

    /// The index of every motion a search sees in `store` ([`Store::all_motions`]: discarded
    /// takes hidden), with the store's key parameters (the default if none were recorded).
    pub fn from_store(store: &Store) -> Result<Index, SearchError> {
        let params = store.params()?.map(|(p, _)| p).unwrap_or_default();
        let entries = store.all_motions()?.map(|r| r.map(|r| Entry::of(&r))).collect::<Result<Vec<_>, _>>()?;
        Index::build_entries(params, entries)
    }

    pub fn params(&self) -> KeyParams {
        self.params
    }

    /// Sets the size of running candidate sets from which `select` reads keys instead of
    /// bitmaps ([`VERIFY_AT`] by default; 0: bitmaps only). Answers do not depend on it.
    pub fn set_verify_at(&mut self, slots: u64) {
        for p in &mut self.parts {
            p.verify_at = slots;
        }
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
            Mode::Knn(_) => return Err(SearchError::KnnNeedsTeachers(mode)),
        })
    }

    /// The motions of `part` retrieved for `name` under [`Mode::Knn`]`(k)`: those whose `k`
    /// nearest teacher motions (every teacher tied with the k-th included) vote most for `name`
    /// (a vote tie: the tied name with the nearest teacher). `teachers` are the teacher motions' keys as patterns
    /// (usually [`Pattern::of_key`]), each with its name; all-`-` ones do not vote. Sorted by the
    /// distance to `name`'s nearest teacher motion, then id. Every stored key is compared with
    /// every teacher (the vote needs them all), so this scans the part.
    pub fn search_knn(
        &self,
        part: Part,
        name: &str,
        teachers: &[(String, Pattern)],
        k: usize,
    ) -> Result<Vec<Hit>, SearchError> {
        let pi = &self.parts[part.index()];
        let Some(voters) = super::knn::Voters::build(name, teachers, k, |p| pi.compile(part, p, self.params))? else {
            return Ok(Vec::new());
        };
        let mut hits = Vec::new();
        pi.each_key(pi.alive.iter(), |slot, key| {
            if let Some(distance) = voters.retrieves(key) {
                hits.push(Hit { id: pi.ids[slot as usize], distance });
            }
        });
        hits.sort_unstable_by(|a, b| a.distance.total_cmp(&b.distance).then(a.id.cmp(&b.id)));
        Ok(hits)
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
            Mode::Knn(_) => return Err(SearchError::KnnNeedsTeachers(mode)),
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
