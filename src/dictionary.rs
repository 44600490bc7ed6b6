//! The motion-word dictionary: method step 7.
//!
//! From the teacher data (basic motions with a name), per part, for every combination of two
//! motion words inside a posture of a name, statistics of the keys of all teacher motions of
//! that part whose name contains it; per key element the mean and the variance, and the
//! *partial feature vector*: the mean where the variance is below a threshold, `-` elsewhere.
//!
//! Decisions (DESIGN.md, Conventions: Dictionary statistics, binding, and what it leaves open):
//! - **Entries** ([`Entry`]) are unordered pairs of distinct words of one posture; a posture
//!   of one word contributes that word alone. **Repeated words** in a posture count once
//!   (`Chudan Chudan Tsuki` is the pair chudan+tsuki; `Tsuki Tsuki` is the entry tsuki).
//! - **Containment**: an entry is contained in a teacher name when all its words occur
//!   within one posture of that name; so the one-word entry `tsuki` is contained in every
//!   name that has the word tsuki anywhere. Statistics are kept for every contained entry
//!   (so every word's one-word entry exists: it also gives the per-part vocabulary), and
//!   [`EntryStats::formed`] counts the teacher motions whose name *forms* the entry (a pair
//!   inside a posture, or a one-word posture): [`Dictionary::entries`] lists the formed
//!   ones — the paper's dictionary.
//! - A motion counts **once per entry**, however many of its postures contain it (a name
//!   without `>` is both postures but counts once).
//! - **Start and end posture** both describe the **whole key** (the paper compares the
//!   generated key with the whole stored key): the start posture's entries gather the whole
//!   key of the motion, not the first half of each element's samples.
//! - **Statistics** per element in level units: linear elements count, Σx, Σx² (mean,
//!   population variance, so that one teacher motion gives its key with variance 0); angle
//!   elements count, Σcos, Σsin of the level's angle 2πL/m (circular mean; variance
//!   (σ·m/2π)², σ = √(−2 ln R)). A mean becomes a letter by rounding half up (angles: the
//!   circular mean in level units, rounded half up, modulo m — the angle rule of
//!   [`crate::key::angle_level`], with a 10⁻⁹-level tolerance so that an exact half is not
//!   lost to float error). R ≈ 0 (no mean direction) is infinite variance, `-`.
//! - A **partial vector** element is defined where the variance is below the threshold
//!   (levels², [`DEFAULT_THRESHOLD`]); the threshold is applied when reading, it is not part
//!   of the stored statistics.
//! - Teacher names are split **without a vocabulary** (only separators and CamelCase), so
//!   that the dictionary does not depend on the order motions were named in; queries are
//!   split with the dictionary's vocabulary ([`Dictionary::parse_name`]).
//!
//! **Persistence**: the store's `dictionary` tree (written only here), keys:
//! - `[part index, 0] word \0 word` (a one-word entry: `[part index, 0] word`) → postcard
//!   [`EntryStats`];
//! - `[part index, 1] canonical name` → postcard u64: teacher motions of the part with that
//!   name (for [`crate::generate::generate_all_names`]);
//! - `\xffmeta` → postcard meta: layout version, key parameters and ranges the sums were
//!   taken under, the last motion id covered, the takes that contributed, and a *pending*
//!   naming.
//!
//! The dictionary covers every teacher motion with an id up to `covered` in a take that is
//! not discarded. [`Dictionary::open`] loads it and catches up ([`Dictionary::sync`]):
//! motions added since (an import) are added, the motions of takes discarded since are
//! subtracted; a database whose key parameters changed (re-keying), whose contributing take
//! was purged unseen, whose records do not decode, or with a naming cut short by a crash is
//! rebuilt from the motions. Renaming goes through [`Dictionary::name_motion`], which
//! subtracts the old name's contributions and adds the new one's (a rename made directly with
//! [`Store::set_name`] is not seen until a rebuild). Each change is one atomic sled batch.

use crate::key::{KeyParams, Ranges};
use crate::name::{Name, NameError, Posture, Vocabulary, Word};
use crate::part::Part;
use crate::pattern::Pattern;
use crate::store::{MotionId, MotionRecord, Store, StoreError, TakeId, TakeState};
use serde::{Deserialize, Serialize};
use std::borrow::Borrow;
use std::collections::{BTreeMap, BTreeSet};
use std::f64::consts::TAU;
use std::fmt;

/// The default variance threshold, in levels² (the paper's and DESIGN.md's 0.5).
pub const DEFAULT_THRESHOLD: f64 = 0.5;

/// Layout version of the `dictionary` tree's records.
const LAYOUT_VERSION: u32 = 1;
const META_KEY: &[u8] = b"\xffmeta";
const TAG_ENTRY: u8 = 0;
const TAG_NAME: u8 = 1;

/// Tolerance (levels) for rounding a circular mean half up.
const HALF_UP_EPS: f64 = 1e-9;

/// A dictionary entry: two distinct words of one posture (unordered), or one word.
#[derive(Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Entry {
    first: Word,
    second: Option<Word>,
}

impl Entry {
    /// The unordered pair `a`, `b`; the one-word entry when they are the same word.
    pub fn pair(a: Word, b: Word) -> Entry {
        match a.cmp(&b) {
            std::cmp::Ordering::Less => Entry { first: a, second: Some(b) },
            std::cmp::Ordering::Greater => Entry { first: b, second: Some(a) },
            std::cmp::Ordering::Equal => Entry::single(a),
        }
    }

    pub fn single(w: Word) -> Entry {
        Entry { first: w, second: None }
    }

    /// The words, alphabetical (one or two).
    pub fn words(&self) -> Vec<&Word> {
        std::iter::once(&self.first).chain(self.second.as_ref()).collect()
    }

    pub fn is_single(&self) -> bool {
        self.second.is_none()
    }

    /// The entries a posture forms: every pair of its distinct words, or its one word.
    pub fn of_posture(p: &Posture) -> Vec<Entry> {
        let w = p.distinct_words();
        if w.len() == 1 {
            return vec![Entry::single(w[0].clone())];
        }
        let mut out = Vec::with_capacity(w.len() * (w.len() - 1) / 2);
        for (i, a) in w.iter().enumerate() {
            for b in &w[i + 1..] {
                out.push(Entry::pair((*a).clone(), (*b).clone()));
            }
        }
        out
    }

    /// The entries a name forms (start posture's and end posture's), each once, sorted:
    /// what a key is generated from.
    pub fn of_name(n: &Name) -> Vec<Entry> {
        let set: BTreeSet<Entry> = n.postures().into_iter().flat_map(Entry::of_posture).collect();
        set.into_iter().collect()
    }

    /// Whether the entry is contained in the name: all its words within one posture.
    pub fn is_contained_in(&self, n: &Name) -> bool {
        n.postures().iter().any(|p| self.words().iter().all(|w| p.words.contains(w)))
    }

    /// Parses the [`Display`](fmt::Display) form `word+word` or `word`.
    pub fn parse(text: &str) -> Option<Entry> {
        let mut it = text.split('+');
        let a = Word::new(it.next()?.trim())?;
        match (it.next(), it.next()) {
            (None, _) => Some(Entry::single(a)),
            (Some(b), None) => Some(Entry::pair(a, Word::new(b.trim())?)),
            _ => None,
        }
    }

    fn store_key(&self, part: Part) -> Vec<u8> {
        let mut k = vec![part.index() as u8, TAG_ENTRY];
        k.extend_from_slice(self.first.as_str().as_bytes());
        if let Some(s) = &self.second {
            k.push(0);
            k.extend_from_slice(s.as_str().as_bytes());
        }
        k
    }

    fn from_store_key(rest: &[u8]) -> Option<Entry> {
        let text = std::str::from_utf8(rest).ok()?;
        let mut it = text.splitn(2, '\0');
        let a = Word::new(it.next()?)?;
        match it.next() {
            None => Some(Entry::single(a)),
            Some(b) => Some(Entry::pair(a, Word::new(b)?)),
        }
    }
}

impl fmt::Display for Entry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.second {
            None => write!(f, "{}", self.first),
            Some(s) => write!(f, "{}+{}", self.first, s),
        }
    }
}

impl fmt::Debug for Entry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Entry({self})")
    }
}

/// The entries a teacher name contributes to, each with whether the name forms it.
fn contributions(n: &Name) -> BTreeMap<Entry, bool> {
    let mut out: BTreeMap<Entry, bool> =
        n.distinct_words().into_iter().map(|w| (Entry::single(w.clone()), false)).collect();
    for e in Entry::of_name(n) {
        out.insert(e, true);
    }
    out
}

/// One element's sums, in level units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Sums {
    /// Σx, Σx² of the levels.
    Linear { sum: f64, sum_sq: f64 },
    /// Σcos, Σsin of the levels' angles 2πL/m.
    Angle { sum_cos: f64, sum_sin: f64 },
}

/// Mean and variance of one element, in level units (angles: mean in `[0, m)`, NaN when
/// the levels have no mean direction, and then infinite variance).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ElementStat {
    pub mean: f64,
    pub variance: f64,
}

/// An entry's statistics: every element of every contained motion's key is counted, so one
/// count serves all elements.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EntryStats {
    /// Teacher motions whose name contains the entry.
    pub count: u64,
    /// Of those, the ones whose name forms it (a pair inside a posture, or a one-word
    /// posture); 0 for a word's one-word entry when it never stood alone.
    pub formed: u64,
    /// One per key element.
    pub sums: Vec<Sums>,
}

impl EntryStats {
    fn empty(len: usize, p: KeyParams) -> EntryStats {
        let sums = (0..len)
            .map(|e| {
                if p.is_angle(e) {
                    Sums::Angle { sum_cos: 0.0, sum_sin: 0.0 }
                } else {
                    Sums::Linear { sum: 0.0, sum_sq: 0.0 }
                }
            })
            .collect();
        EntryStats { count: 0, formed: 0, sums }
    }

    /// Adds (`sign` 1) or subtracts (`sign` −1) one key.
    fn apply(&mut self, levels: &[u8], m: u8, sign: f64) {
        for (s, &l) in self.sums.iter_mut().zip(levels) {
            match s {
                Sums::Linear { sum, sum_sq } => {
                    let x = l as f64;
                    *sum += sign * x;
                    *sum_sq += sign * x * x;
                }
                Sums::Angle { sum_cos, sum_sin } => {
                    let a = level_angle(l, m);
                    *sum_cos += sign * a.cos();
                    *sum_sin += sign * a.sin();
                }
            }
        }
    }

    /// Mean and variance of element `e` (levels of `m`); `None` past the key's end or with
    /// no motions.
    pub fn element(&self, e: usize, m: u8) -> Option<ElementStat> {
        let s = self.sums.get(e)?;
        if self.count == 0 {
            return None;
        }
        let c = self.count as f64;
        Some(match *s {
            Sums::Linear { sum, sum_sq } => {
                let mean = sum / c;
                ElementStat { mean, variance: (sum_sq / c - mean * mean).max(0.0) }
            }
            Sums::Angle { sum_cos, sum_sin } => circular(sum_cos / c, sum_sin / c, m),
        })
    }

    /// The partial feature vector: the mean's letter where the variance is below
    /// `threshold`, `-` elsewhere.
    pub fn partial(&self, m: u8, threshold: f64) -> Pattern {
        let angle = |s: &Sums| matches!(s, Sums::Angle { .. });
        Pattern::new(
            (0..self.sums.len())
                .map(|e| {
                    let st = self.element(e, m)?;
                    (st.variance < threshold).then(|| mean_letter(st.mean, angle(&self.sums[e]), m)).flatten()
                })
                .collect(),
        )
    }
}

/// The angle of level `l`: 2πl/m.
pub fn level_angle(l: u8, m: u8) -> f64 {
    TAU * l as f64 / m as f64
}

/// Circular mean (levels, `[0, m)`) and variance (levels²) from the mean cosine and sine.
fn circular(c: f64, s: f64, m: u8) -> ElementStat {
    let r = (c * c + s * s).sqrt().min(1.0);
    if r < 1e-9 {
        return ElementStat { mean: f64::NAN, variance: f64::INFINITY };
    }
    let sigma = (-2.0 * r.ln()).max(0.0).sqrt();
    let lv = sigma * m as f64 / TAU;
    let mean = (s.atan2(c) / TAU * m as f64).rem_euclid(m as f64);
    ElementStat { mean, variance: lv * lv }
}

/// The letter of a mean level: rounding half up (angles: modulo m). `None` for NaN.
pub fn mean_letter(mean: f64, angle: bool, m: u8) -> Option<u8> {
    if !mean.is_finite() {
        return None;
    }
    Some(if angle {
        ((mean + 0.5 + HALF_UP_EPS).floor() as i64).rem_euclid(m as i64) as u8
    } else {
        (mean + 0.5).floor().clamp(0.0, (m - 1) as f64) as u8
    })
}

/// Circular mean of levels (each an angle 2πL/m), as a level through the angle rule; `None`
/// when empty or without a mean direction.
pub fn circular_mean_level(levels: impl IntoIterator<Item = u8>, m: u8) -> Option<u8> {
    let (mut c, mut s, mut n) = (0.0, 0.0, 0usize);
    for l in levels {
        let a = level_angle(l, m);
        c += a.cos();
        s += a.sin();
        n += 1;
    }
    if n == 0 {
        return None;
    }
    let st = circular(c / n as f64, s / n as f64, m);
    mean_letter(st.mean, true, m)
}

#[derive(Debug, thiserror::Error)]
pub enum DictionaryError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("motion {id}: its name '{name}' cannot be used: {source}")]
    Name {
        id: MotionId,
        name: String,
        #[source]
        source: NameError,
    },
    #[error("motion {id} ({part}): a key of {len} letters, but {expected}")]
    Key { id: MotionId, part: Part, len: usize, expected: String },
    #[error("motion {id} was not counted in the dictionary under its name '{name}' (rebuild it)")]
    NotCounted { id: MotionId, name: String },
    #[error("corrupt dictionary record at key {key}: {msg} (rebuild with `buyofu dictionary --rebuild`)")]
    Corrupt { key: String, msg: String },
}

/// A teacher motion that the dictionary could not use, and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Skipped {
    pub id: MotionId,
    pub reason: String,
}

/// What [`Dictionary::sync`] did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SyncReport {
    /// Teacher motions added (new since the last sync).
    pub added: usize,
    /// Teacher motions subtracted (their take was discarded).
    pub removed: usize,
    /// Rebuilt from every motion instead (and why).
    pub rebuilt: Option<String>,
}

#[derive(Clone, Debug, Default)]
struct PartDict {
    entries: BTreeMap<Entry, EntryStats>,
    /// Canonical teacher names and their motion counts.
    names: BTreeMap<String, u64>,
}

impl PartDict {
    fn key_len(&self) -> Option<usize> {
        self.entries.values().next().map(|s| s.sums.len())
    }
}

#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Dirty {
    Entry(Part, Entry),
    Name(Part, String),
}

#[derive(Serialize, Deserialize)]
struct Meta {
    version: u32,
    params: KeyParams,
    ranges: Option<Ranges>,
    covered: Option<MotionId>,
    takes: Vec<TakeId>,
    pending: Option<MotionId>,
}

/// The motion-word dictionary of every part; see the module documentation.
#[derive(Clone, Debug)]
pub struct Dictionary {
    params: KeyParams,
    ranges: Option<Ranges>,
    threshold: f64,
    parts: [PartDict; 5],
    vocabulary: Vocabulary,
    covered: Option<MotionId>,
    takes: BTreeSet<TakeId>,
    dirty: BTreeSet<Dirty>,
    skipped: Vec<Skipped>,
}

impl Dictionary {
    /// An empty dictionary for keys of `params`, reading partial vectors with `threshold`
    /// (levels²).
    pub fn new(params: KeyParams, threshold: f64) -> Dictionary {
        Dictionary {
            params,
            ranges: None,
            threshold,
            parts: Default::default(),
            vocabulary: Vocabulary::new(),
            covered: None,
            takes: BTreeSet::new(),
            dirty: BTreeSet::new(),
            skipped: Vec::new(),
        }
    }

    /// The dictionary of the teacher motions among `motions` (unnamed ones are ignored; a
    /// teacher motion that cannot be used is left out and listed in [`Dictionary::skipped`]).
    /// In memory only.
    pub fn build<M: Borrow<MotionRecord>>(
        motions: impl IntoIterator<Item = M>,
        params: KeyParams,
        threshold: f64,
    ) -> Dictionary {
        let mut d = Dictionary::new(params, threshold);
        for m in motions {
            d.add_or_skip(m.borrow());
        }
        d
    }

    /// Built in memory from every motion of the store (not discarded), under the store's key
    /// parameters (the defaults when none are recorded).
    pub fn from_store(store: &Store, threshold: f64) -> Result<Dictionary, DictionaryError> {
        let (params, ranges) = match store.params()? {
            Some((p, r)) => (p, Some(r)),
            None => (KeyParams::default(), None),
        };
        let mut d = Dictionary::new(params, threshold);
        d.ranges = ranges;
        for m in store.all_motions()? {
            let m = m?;
            d.covered = d.covered.max(Some(m.id));
            d.add_or_skip(&m);
        }
        Ok(d)
    }

    /// [`Dictionary::from_store`], then stored (replacing whatever the tree held).
    pub fn rebuild(store: &Store, threshold: f64) -> Result<Dictionary, DictionaryError> {
        let mut d = Dictionary::from_store(store, threshold)?;
        d.save_all(store)?;
        Ok(d)
    }

    /// The stored dictionary as it was last saved, without catching up. `None` when there
    /// is none, or it cannot be used as it is: another layout version, other key parameters
    /// than the store's, or a naming cut short (the reason is logged).
    pub fn load(store: &Store, threshold: f64) -> Result<Option<Dictionary>, DictionaryError> {
        Ok(Dictionary::load_or_reason(store, threshold)?.ok())
    }

    fn load_or_reason(store: &Store, threshold: f64) -> Result<Result<Dictionary, String>, DictionaryError> {
        let records = store.dictionary_records()?;
        let corrupt = |k: &[u8], msg: String| DictionaryError::Corrupt { key: describe(k), msg };
        let Some((_, meta)) = records.iter().find(|(k, _)| k == META_KEY) else {
            return Ok(Err(if records.is_empty() { "none stored" } else { "no meta record" }.into()));
        };
        let meta: Meta = postcard::from_bytes(meta).map_err(|e| corrupt(META_KEY, e.to_string()))?;
        if meta.version != LAYOUT_VERSION {
            return Ok(Err(format!("layout version {} (this build writes {LAYOUT_VERSION})", meta.version)));
        }
        let current = store.params()?;
        let stored = meta.ranges.map(|r| (meta.params, r));
        if current.is_some() && current != stored || current.is_none() && meta.params != KeyParams::default() {
            return Ok(Err("the key parameters changed (re-keyed)".into()));
        }
        if let Some(id) = meta.pending {
            return Ok(Err(format!("the naming of motion {id} was cut short")));
        }
        let mut d = Dictionary::new(meta.params, threshold);
        d.ranges = meta.ranges;
        d.covered = meta.covered;
        d.takes = meta.takes.into_iter().collect();
        for (k, v) in &records {
            if k == META_KEY {
                continue;
            }
            let part = k.first().and_then(|&i| Part::ALL.get(i as usize).copied());
            match (part, k.get(1)) {
                (Some(part), Some(&TAG_ENTRY)) => {
                    let e = Entry::from_store_key(&k[2..]).ok_or_else(|| corrupt(k, "not an entry".into()))?;
                    let s: EntryStats = postcard::from_bytes(v).map_err(|e| corrupt(k, e.to_string()))?;
                    if s.count == 0 || s.formed > s.count || s.sums.len() % d.params.per_site() != 0 {
                        return Err(corrupt(
                            k,
                            format!("count {}, formed {}, {} sums", s.count, s.formed, s.sums.len()),
                        ));
                    }
                    if e.is_single() {
                        d.vocabulary.add(e.first.as_str(), s.count);
                    }
                    d.parts[part.index()].entries.insert(e, s);
                }
                (Some(part), Some(&TAG_NAME)) => {
                    let name = std::str::from_utf8(&k[2..]).map_err(|e| corrupt(k, e.to_string()))?;
                    let c: u64 = postcard::from_bytes(v).map_err(|e| corrupt(k, e.to_string()))?;
                    d.parts[part.index()].names.insert(name.to_string(), c);
                }
                _ => return Err(corrupt(k, "unknown record".into())),
            }
        }
        Ok(Ok(d))
    }

    /// The stored dictionary, caught up with the store ([`Dictionary::sync`]); rebuilt (and
    /// stored) when there is none or it cannot be used.
    pub fn open(store: &Store, threshold: f64) -> Result<Dictionary, DictionaryError> {
        Ok(Dictionary::open_report(store, threshold)?.0)
    }

    /// [`Dictionary::open`], saying what it did.
    pub fn open_report(store: &Store, threshold: f64) -> Result<(Dictionary, SyncReport), DictionaryError> {
        let loaded = match Dictionary::load_or_reason(store, threshold) {
            Ok(r) => r,
            Err(DictionaryError::Corrupt { key, msg }) => Err(format!("corrupt record at {key}: {msg}")),
            Err(e) => return Err(e),
        };
        match loaded {
            Ok(mut d) => {
                let report = d.sync(store)?;
                Ok((d, report))
            }
            Err(why) => {
                if why != "none stored" {
                    tracing::warn!("rebuilding the motion-word dictionary: {why}");
                }
                let d = Dictionary::rebuild(store, threshold)?;
                Ok((d, SyncReport { rebuilt: Some(why), ..Default::default() }))
            }
        }
    }

    /// Catches up with the store: adds the motions added since the last sync, subtracts
    /// those of takes discarded since, and saves the changes; rebuilds when a contributing
    /// take was purged unseen or a subtraction does not fit.
    pub fn sync(&mut self, store: &Store) -> Result<SyncReport, DictionaryError> {
        let mut report = SyncReport::default();
        let rebuild = |d: &mut Dictionary, why: String| -> Result<SyncReport, DictionaryError> {
            tracing::warn!("rebuilding the motion-word dictionary: {why}");
            *d = Dictionary::rebuild(store, d.threshold)?;
            Ok(SyncReport { rebuilt: Some(why), ..Default::default() })
        };
        for t in self.takes.clone() {
            match store.take(t)? {
                None => return rebuild(self, format!("take {t} was purged")),
                Some(rec) if rec.state == TakeState::Discarded => {
                    for m in store.motions_of_take(t)? {
                        if self.covered.is_some_and(|c| m.id <= c) && m.name.is_some() {
                            match self.remove(&m) {
                                Ok(true) => report.removed += 1,
                                Ok(false) => {}
                                Err(e) => return rebuild(self, e.to_string()),
                            }
                        }
                    }
                    self.takes.remove(&t);
                }
                Some(_) => {}
            }
        }
        let covered = self.covered;
        for m in store.motions_after(self.covered)? {
            self.covered = self.covered.max(Some(m.id));
            if self.add_or_skip(&m) {
                report.added += 1;
            }
        }
        if !self.dirty.is_empty() || covered != self.covered || report.removed > 0 {
            self.save(store)?;
        }
        Ok(report)
    }

    /// Names (or renames) a motion in the store and updates the dictionary: the old name's
    /// contributions are subtracted, the new one's added, and the changes saved. A name that
    /// has no motion words is refused before anything is written. A crash between the
    /// store's write and the dictionary's leaves a mark that makes the next
    /// [`Dictionary::open`] rebuild.
    pub fn name_motion(
        &mut self,
        store: &Store,
        id: MotionId,
        name: &str,
        uid: Option<u32>,
        ms: i64,
    ) -> Result<(), DictionaryError> {
        Name::parse(name, None).map_err(|source| DictionaryError::Name { id, name: name.to_string(), source })?;
        self.sync(store)?;
        let old = store.motion(id)?.ok_or(StoreError::NoMotion(id))?;
        let hidden = store.take(old.take)?.is_none_or(|t| t.state == TakeState::Discarded);
        let counted = !hidden && self.covered.is_some_and(|c| id <= c);
        if !counted {
            store.set_name(id, name, uid, ms)?;
            return Ok(());
        }
        self.write_meta(store, Some(id))?;
        if let Err(e) = store.set_name(id, name, uid, ms) {
            self.write_meta(store, None)?;
            return Err(e.into());
        }
        if old.name.is_some() {
            if let Err(e) = self.remove(&old) {
                tracing::warn!("rebuilding the motion-word dictionary: {e}");
                *self = Dictionary::rebuild(store, self.threshold)?;
                return Ok(());
            }
        }
        let mut new = old;
        new.name = Some(name.to_string());
        self.add_or_skip(&new);
        self.save(store)
    }

    /// Adds one teacher motion (naming one more motion updates the entries, no rebuild).
    /// `Ok(false)` for a motion without a name. In memory; see [`Dictionary::save`].
    pub fn add(&mut self, m: &MotionRecord) -> Result<bool, DictionaryError> {
        self.apply(m, 1.0)
    }

    /// Subtracts one teacher motion as it was added (same name and key): for a rename, or a
    /// discarded take. `Ok(false)` for a motion without a name; an error, with nothing
    /// changed, when the dictionary does not hold it.
    pub fn remove(&mut self, m: &MotionRecord) -> Result<bool, DictionaryError> {
        self.apply(m, -1.0)
    }

    fn add_or_skip(&mut self, m: &MotionRecord) -> bool {
        match self.add(m) {
            Ok(added) => added,
            Err(e) => {
                tracing::warn!("motion-word dictionary: leaving out {e}");
                self.skipped.push(Skipped { id: m.id, reason: e.to_string() });
                false
            }
        }
    }

    fn apply(&mut self, m: &MotionRecord, sign: f64) -> Result<bool, DictionaryError> {
        let Some(text) = &m.name else {
            return Ok(false);
        };
        let name_err = |source| DictionaryError::Name { id: m.id, name: text.clone(), source };
        let name = Name::parse(text, None).map_err(name_err)?;
        let levels = m.key.levels();
        let p = self.params;
        let key_err = |expected: String| DictionaryError::Key { id: m.id, part: m.part, len: levels.len(), expected };
        if levels.is_empty() || levels.len() % p.per_site() != 0 {
            return Err(key_err(format!("keys are a multiple of 6n = {} letters", p.per_site())));
        }
        if let Some(l) = levels.iter().find(|&&l| l >= p.m) {
            return Err(key_err(format!("level {l} is not below m = {} (re-keyed? rebuild)", p.m)));
        }
        let pd = &mut self.parts[m.part.index()];
        if let Some(len) = pd.key_len().filter(|&l| l != levels.len()) {
            return Err(key_err(format!("the dictionary's {} keys have {len}", m.part)));
        }
        let contrib = contributions(&name);
        let canonical = name.to_string();
        if sign < 0.0 {
            let missing = contrib
                .iter()
                .any(|(e, &formed)| pd.entries.get(e).is_none_or(|s| s.count == 0 || formed && s.formed == 0))
                || pd.names.get(&canonical).is_none_or(|&c| c == 0);
            if missing {
                return Err(DictionaryError::NotCounted { id: m.id, name: text.clone() });
            }
        }
        for (e, formed) in contrib {
            let s = pd.entries.entry(e.clone()).or_insert_with(|| EntryStats::empty(levels.len(), p));
            s.apply(levels, p.m, sign);
            if sign > 0.0 {
                s.count += 1;
                s.formed += u64::from(formed);
            } else {
                s.count -= 1;
                s.formed -= u64::from(formed);
            }
            if s.count == 0 {
                // Dropped rather than kept at zero: no float residue survives.
                pd.entries.remove(&e);
            }
            if e.is_single() {
                if sign > 0.0 {
                    self.vocabulary.add(e.first.as_str(), 1);
                } else {
                    self.vocabulary.subtract(e.first.as_str(), 1);
                }
            }
            self.dirty.insert(Dirty::Entry(m.part, e));
        }
        let c = pd.names.entry(canonical.clone()).or_insert(0);
        if sign > 0.0 {
            *c += 1;
        } else {
            *c -= 1;
            if *c == 0 {
                pd.names.remove(&canonical);
            }
        }
        self.dirty.insert(Dirty::Name(m.part, canonical));
        if sign > 0.0 {
            self.takes.insert(m.take);
        }
        Ok(true)
    }

    /// Writes the changes since the last save (and the meta record) in one atomic batch.
    pub fn save(&mut self, store: &Store) -> Result<(), DictionaryError> {
        let mut changes = Vec::with_capacity(self.dirty.len() + 1);
        for d in std::mem::take(&mut self.dirty) {
            changes.push(match d {
                Dirty::Entry(part, e) => {
                    let v = self.parts[part.index()].entries.get(&e).map(encode).transpose()?;
                    (e.store_key(part), v)
                }
                Dirty::Name(part, n) => {
                    let v = self.parts[part.index()].names.get(&n).map(encode).transpose()?;
                    (name_key(part, &n), v)
                }
            });
        }
        changes.push((META_KEY.to_vec(), Some(self.meta_bytes(None)?)));
        store.write_dictionary(changes, false)?;
        Ok(())
    }

    /// Replaces the stored dictionary with this one.
    fn save_all(&mut self, store: &Store) -> Result<(), DictionaryError> {
        let mut changes = Vec::new();
        for part in Part::ALL {
            let pd = &self.parts[part.index()];
            for (e, s) in &pd.entries {
                changes.push((e.store_key(part), Some(encode(s)?)));
            }
            for (n, c) in &pd.names {
                changes.push((name_key(part, n), Some(encode(c)?)));
            }
        }
        changes.push((META_KEY.to_vec(), Some(self.meta_bytes(None)?)));
        store.write_dictionary(changes, true)?;
        self.dirty.clear();
        Ok(())
    }

    fn meta_bytes(&self, pending: Option<MotionId>) -> Result<Vec<u8>, DictionaryError> {
        encode(&Meta {
            version: LAYOUT_VERSION,
            params: self.params,
            ranges: self.ranges,
            covered: self.covered,
            takes: self.takes.iter().copied().collect(),
            pending,
        })
    }

    fn write_meta(&self, store: &Store, pending: Option<MotionId>) -> Result<(), DictionaryError> {
        store.write_dictionary(vec![(META_KEY.to_vec(), Some(self.meta_bytes(pending)?))], false)?;
        Ok(())
    }

    pub fn params(&self) -> KeyParams {
        self.params
    }

    /// The variance threshold (levels²) for partial vectors.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    pub fn set_threshold(&mut self, threshold: f64) {
        self.threshold = threshold;
    }

    /// The paper's dictionary of a part: the entries that teacher names form, in order.
    pub fn entries(&self, part: Part) -> impl Iterator<Item = (&Entry, &EntryStats)> {
        self.parts[part.index()].entries.iter().filter(|(_, s)| s.formed > 0)
    }

    /// Statistics of any contained entry (a word's one-word entry too, formed or not).
    pub fn entry(&self, part: Part, e: &Entry) -> Option<&EntryStats> {
        self.parts[part.index()].entries.get(e)
    }

    /// The partial feature vector of an entry; `None` when no teacher motion of the part
    /// contains it.
    pub fn partial(&self, part: Part, e: &Entry) -> Option<Pattern> {
        self.entry(part, e).map(|s| s.partial(self.params.m, self.threshold))
    }

    /// Every motion word, with the number of teacher motions (any part) whose name has it.
    pub fn vocabulary(&self) -> &Vocabulary {
        &self.vocabulary
    }

    /// The words of one part's teacher motions, with their counts.
    pub fn vocabulary_of(&self, part: Part) -> Vocabulary {
        let mut v = Vocabulary::new();
        for (e, s) in &self.parts[part.index()].entries {
            if e.is_single() {
                v.add(e.first.as_str(), s.count);
            }
        }
        v
    }

    /// Whether a teacher motion of the part has the word.
    pub fn knows(&self, part: Part, w: &Word) -> bool {
        self.parts[part.index()].entries.contains_key(&Entry::single(w.clone()))
    }

    /// The distinct teacher names of a part (canonical text, [`Name`]'s `Display`) with
    /// their motion counts, alphabetical.
    pub fn teacher_names(&self, part: Part) -> impl Iterator<Item = (&str, u64)> {
        self.parts[part.index()].names.iter().map(|(n, &c)| (n.as_str(), c))
    }

    /// Teacher motions of a part.
    pub fn teacher_count(&self, part: Part) -> u64 {
        self.parts[part.index()].names.values().sum()
    }

    /// Parses a query name with the dictionary's vocabulary.
    pub fn parse_name(&self, text: &str) -> Result<Name, NameError> {
        Name::parse(text, Some(&self.vocabulary))
    }

    /// Teacher motions left out since this dictionary was built or opened, and why.
    pub fn skipped(&self) -> &[Skipped] {
        &self.skipped
    }
}

fn name_key(part: Part, canonical: &str) -> Vec<u8> {
    let mut k = vec![part.index() as u8, TAG_NAME];
    k.extend_from_slice(canonical.as_bytes());
    k
}

fn encode<T: Serialize>(v: &T) -> Result<Vec<u8>, DictionaryError> {
    postcard::to_stdvec(v).map_err(|e| DictionaryError::Corrupt { key: "(encoding)".into(), msg: e.to_string() })
}

fn describe(k: &[u8]) -> String {
    match std::str::from_utf8(k) {
        Ok(s) => format!("{s:?}"),
        Err(_) => format!("{k:02x?}"),
    }
}

#[cfg(test)]
mod tests;
