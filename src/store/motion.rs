//! Basic motion records: one part's motion between two boundaries of a take, with its key.
//!
//! Names are never lost: every name a motion was given stays in its history, which is the
//! source of truth for the name (the record carries a copy of the latest for searches).
//!
//! sled transactions would make the three writes of a motion (history, index entry,
//! record) atomic, but each costs a log seal (~0.2 ms here) and, once used, puts every later
//! sled operation of the process behind a global lock; an hour of capture gives some 18000
//! motions. So the writes are ordered instead — history, then index, then record — and
//! readers follow the record: an index entry without its record (a motion being written,
//! or cut short by a crash) is skipped. After a crash `repair` restores the invariants.

use super::codec;
use super::error::{Result, StoreError};
use super::ids::{MotionId, TakeId};
use super::take::TakeState;
use super::Store;
use crate::key::Key;
use crate::part::Part;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;

const TREE: &str = "motions";
const INDEX: &str = "motions_by_take";
const NAMES: &str = "names";

/// Where a motion's boundaries came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BoundarySource {
    /// Marked by the operator during capture.
    Supplied,
    /// Found by the segmenter.
    Detected,
    /// From a label file's `start=`/`end=` (or a whole labelled file).
    Label,
}

/// One name a motion was given: by whom and when.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct NameEntry {
    pub name: String,
    /// The peer's uid, if known.
    pub uid: Option<u32>,
    /// UTC ms.
    pub ms: i64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotionRecord {
    pub id: MotionId,
    pub take: TakeId,
    pub part: Part,
    /// First frame seq.
    pub start: u64,
    /// One past the last frame seq.
    pub end: u64,
    pub source: BoundarySource,
    pub key: Key,
    /// The unquantized resampled values behind the key (for ranking), one per letter.
    pub values: Vec<f32>,
    pub name: Option<String>,
    pub named_by: Option<u32>,
    pub named_ms: Option<i64>,
}

#[cfg(test)]
impl MotionRecord {
    /// A motion for unit tests: labelled boundaries, frames `start..end` of `take`, the key
    /// parsed with `params`, a name if given.
    pub(crate) fn for_test(
        id: u64,
        take: u64,
        part: Part,
        (start, end): (u64, u64),
        key: &str,
        params: crate::key::KeyParams,
        name: Option<&str>,
    ) -> MotionRecord {
        MotionRecord {
            id: MotionId(id),
            take: TakeId(take),
            part,
            start,
            end,
            source: BoundarySource::Label,
            key: Key::parse(key, params).expect("a test key"),
            values: Vec::new(),
            name: name.map(str::to_string),
            named_by: None,
            named_ms: None,
        }
    }
}

/// A motion to add: everything but the id.
#[derive(Clone, Debug, PartialEq)]
pub struct NewMotion {
    pub take: TakeId,
    pub part: Part,
    pub start: u64,
    pub end: u64,
    pub source: BoundarySource,
    pub key: Key,
    pub values: Vec<f32>,
    /// A name known when the motion is cut (teacher data from a label file).
    pub name: Option<NameEntry>,
}

fn check_values(take: TakeId, key: &Key, values: &[f32]) -> Result<()> {
    if values.is_empty() || values.len() == key.len() {
        Ok(())
    } else {
        Err(StoreError::BadMotion {
            take,
            msg: format!("{} values for a key of {} letters (one value per letter, or none)", values.len(), key.len()),
        })
    }
}

fn check_name(take: TakeId, name: &str) -> Result<()> {
    if name.trim().is_empty() {
        Err(StoreError::BadMotion { take, msg: "a motion name cannot be empty".into() })
    } else {
        Ok(())
    }
}

impl Store {
    /// Stores a basic motion of an existing, not discarded take and returns its id
    /// ([`Store::insert_motion`] returns the whole record).
    pub fn add_motion(&self, m: NewMotion) -> Result<MotionId> {
        self.insert_motion(m).map(|r| r.id)
    }

    /// Stores a basic motion of an existing, not discarded take and returns the record as
    /// stored (what watchers and the search catalog are given). Visible to readers at once;
    /// durable with the caller's next flush.
    pub fn insert_motion(&self, m: NewMotion) -> Result<MotionRecord> {
        let take = self.take(m.take)?.ok_or(StoreError::NoTake(m.take))?;
        if take.state == TakeState::Discarded {
            return Err(StoreError::TakeDiscarded(m.take));
        }
        if m.start >= m.end {
            return Err(StoreError::BadMotion {
                take: m.take,
                msg: format!("frames {}..{} are empty (end is exclusive)", m.start, m.end),
            });
        }
        check_values(m.take, &m.key, &m.values)?;
        if let Some(n) = &m.name {
            check_name(m.take, &n.name)?;
        }
        let id = MotionId(self.inner.motion_ids.next()?);
        let mut rec = MotionRecord {
            id,
            take: m.take,
            part: m.part,
            start: m.start,
            end: m.end,
            source: m.source,
            key: m.key,
            values: m.values,
            name: None,
            named_by: None,
            named_ms: None,
        };
        copy_name(&mut rec, m.name.as_ref());
        let key = id.to_be_bytes();
        let bytes = codec::encode(&rec, format_args!("motion {id}"))?;
        let history = match m.name {
            Some(n) => Some(codec::encode(&vec![n], format_args!("names of motion {id}"))?),
            None => None,
        };
        let mut index = [0u8; 16];
        index[..8].copy_from_slice(&m.take.to_be_bytes());
        index[8..].copy_from_slice(&key);
        let i = &self.inner;
        let doing = || format!("writing motion {id}");
        if let Some(h) = history {
            i.names.insert(key, h).map_err(|e| StoreError::sled(e, doing()))?;
        }
        i.motions_by_take.insert(index, &[]).map_err(|e| StoreError::sled(e, doing()))?;
        i.motions.insert(key, bytes).map_err(|e| StoreError::sled(e, doing()))?;
        Ok(rec)
    }

    pub fn motion(&self, id: MotionId) -> Result<Option<MotionRecord>> {
        let k = id.to_be_bytes();
        codec::get(&self.inner.motions, TREE, &k)?.map(|r| checked(&k, r)).transpose()
    }

    /// A take's motions in id order, through the index.
    pub fn motions_of_take(&self, take: TakeId) -> Result<Vec<MotionRecord>> {
        let i = &self.inner;
        let mut out = Vec::new();
        for kv in i.motions_by_take.scan_prefix(take.to_be_bytes()) {
            let (k, _) = kv.map_err(|e| StoreError::sled(e, format_args!("reading motions of take {take}")))?;
            let id = MotionId(super::ids::u64_key(INDEX, &k, 8)?);
            // No record: being written right now, or cut short by a crash (module doc).
            if let Some(rec) = self.motion(id)? {
                out.push(rec);
            }
        }
        Ok(out)
    }

    /// Every motion in id order, except those of discarded takes (what searches see).
    pub fn all_motions(&self) -> Result<MotionIter> {
        let mut hidden = HashSet::new();
        for t in self.takes()? {
            if t.state == TakeState::Discarded {
                hidden.insert(t.id);
            }
        }
        Ok(MotionIter { iter: self.inner.motions.iter(), hidden })
    }

    /// Every stored motion in id order, those of discarded takes included.
    pub fn all_motions_with_discarded(&self) -> MotionIter {
        MotionIter { iter: self.inner.motions.iter(), hidden: HashSet::new() }
    }

    /// Stored motions, those of discarded takes included (sled counts by scanning).
    pub fn motion_count(&self) -> usize {
        self.inner.motions.len()
    }

    /// Names a motion (or renames it: the earlier names stay in its history). Flushed.
    pub fn set_name(&self, id: MotionId, name: &str, uid: Option<u32>, ms: i64) -> Result<()> {
        let key = id.to_be_bytes();
        let i = &self.inner;
        // One naming at a time: the history and the record's copy change in the same order.
        let _one = i.naming.lock().unwrap_or_else(|e| e.into_inner());
        let rec = self.motion(id)?.ok_or(StoreError::NoMotion(id))?;
        check_name(rec.take, name)?;
        let entry = NameEntry { name: name.to_string(), uid, ms };
        let mut history = self.name_history(id)?;
        history.push(entry.clone());
        codec::put(&i.names, NAMES, &key, &history)?;
        codec::update(&i.motions, TREE, &key, |r: &mut MotionRecord| {
            copy_name(r, Some(&entry));
            Ok(())
        })?
        .ok_or(StoreError::NoMotion(id))?;
        self.inner.flush()
    }

    /// Every name a motion was given, oldest first (the last is the current one).
    pub fn name_history(&self, id: MotionId) -> Result<Vec<NameEntry>> {
        Ok(codec::get(&self.inner.names, NAMES, &id.to_be_bytes())?.unwrap_or_default())
    }

    /// Re-keying: a new key and values for a motion; id, boundaries and name are kept.
    /// Durable with the caller's next flush.
    pub fn replace_key(&self, id: MotionId, key: Key, values: Vec<f32>) -> Result<()> {
        let k = id.to_be_bytes();
        codec::update(&self.inner.motions, TREE, &k, |r: &mut MotionRecord| {
            check_values(r.take, &key, &values)?;
            // Cloned: the closure runs again if another writer changed the record meanwhile.
            r.key = key.clone();
            r.values = values.clone();
            Ok(())
        })?
        .ok_or(StoreError::NoMotion(id))?;
        Ok(())
    }
}

/// A decoded record that serde accepted but that no build writes is corruption too.
fn checked(key: &[u8], r: MotionRecord) -> Result<MotionRecord> {
    let bad = if r.start >= r.end {
        Some(format!("frames {}..{} are empty", r.start, r.end))
    } else if let Some(l) = r.key.levels().iter().find(|&&l| l >= 26) {
        Some(format!("key level {l} is not a letter"))
    } else if !r.values.is_empty() && r.values.len() != r.key.len() {
        Some(format!("{} values for {} key letters", r.values.len(), r.key.len()))
    } else {
        None
    };
    match bad {
        None => Ok(r),
        Some(msg) => Err(StoreError::Corrupt { tree: TREE, key: codec::describe_key(key), msg }),
    }
}

/// The record's copy of the current name.
fn copy_name(r: &mut MotionRecord, latest: Option<&NameEntry>) {
    r.name = latest.map(|n| n.name.clone());
    r.named_by = latest.and_then(|n| n.uid);
    r.named_ms = latest.map(|n| n.ms);
}

/// After a crash: removes index entries and name histories whose motion is missing, adds
/// missing index entries, and makes each record's name the latest of its history.
pub(super) fn repair(inner: &super::Inner) -> Result<()> {
    let err = |what: &'static str| move |e| StoreError::sled(e, format_args!("repairing motions: {what}"));
    let mut fixed = 0usize;
    for kv in inner.motions_by_take.iter() {
        let (k, _) = kv.map_err(err("reading the index"))?;
        let id = super::ids::u64_key(INDEX, &k, 8)?.to_be_bytes();
        if !inner.motions.contains_key(id).map_err(err("reading motions"))? {
            inner.motions_by_take.remove(&k).map_err(err("removing an index entry"))?;
            fixed += 1;
        }
    }
    for kv in inner.names.iter() {
        let (k, _) = kv.map_err(err("reading name histories"))?;
        if !inner.motions.contains_key(&k).map_err(err("reading motions"))? {
            inner.names.remove(&k).map_err(err("removing a name history"))?;
            fixed += 1;
        }
    }
    for kv in inner.motions.iter() {
        let (k, v) = kv.map_err(err("reading motions"))?;
        let mut rec: MotionRecord = codec::decode(TREE, &k, &v)?;
        let mut index = [0u8; 16];
        index[..8].copy_from_slice(&rec.take.to_be_bytes());
        index[8..].copy_from_slice(&k);
        if !inner.motions_by_take.contains_key(index).map_err(err("reading the index"))? {
            inner.motions_by_take.insert(index, &[]).map_err(err("adding an index entry"))?;
            fixed += 1;
        }
        let history: Option<Vec<NameEntry>> = codec::get(&inner.names, NAMES, &k)?;
        let latest = history.as_ref().and_then(|h| h.last());
        if rec.name.as_ref() != latest.map(|n| &n.name) {
            copy_name(&mut rec, latest);
            codec::put(&inner.motions, TREE, &k, &rec)?;
            fixed += 1;
        }
    }
    if fixed > 0 {
        tracing::warn!("repaired {fixed} motion index entries and names after a crash");
        inner.flush()?;
    }
    Ok(())
}

/// Motions in id order; see [`Store::all_motions`].
pub struct MotionIter {
    iter: sled::Iter,
    hidden: HashSet<TakeId>,
}

impl Iterator for MotionIter {
    type Item = Result<MotionRecord>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let (k, v) = match self.iter.next()? {
                Ok(kv) => kv,
                Err(e) => return Some(Err(StoreError::sled(e, "reading motions"))),
            };
            match codec::decode::<MotionRecord>(TREE, &k, &v).and_then(|r| checked(&k, r)) {
                Ok(r) if self.hidden.contains(&r.take) => continue,
                r => return Some(r),
            }
        }
    }
}
