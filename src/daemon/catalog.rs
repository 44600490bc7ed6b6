//! The daemon's search state: the in-memory inverted index of every searchable motion and
//! the motion-word dictionary, both kept current while the daemon runs.
//!
//! **Index.** Built from the store at start ([`Index::from_store`]: discarded takes left
//! out). Motions the pipeline thread commits during a take reach it through
//! [`Catalog::committed`], which must never make capture wait on a search: the records go
//! to a small pending list (a mutex held only to push or to take the list), and the
//! pipeline thread applies them itself only when the index lock is free at that moment
//! (`try_write`); otherwise the next search applies them before it reads. So a search sees
//! every motion committed before it began. Discarded and purged takes are remembered
//! (`hidden`), so that a record of such a take still pending is never inserted after its
//! take was removed. After re-keying the index is rebuilt (its key parameters changed).
//!
//! **Dictionary.** The stored one, opened (and caught up) at start; naming a motion goes
//! through [`Dictionary::name_motion`], which subtracts the old name's contributions and
//! adds the new one's (so renaming does not double-count) with a crash-safe mark in the
//! store. Motions named by range, and named motions the pipeline cuts later, are new
//! motions: they mark the dictionary stale, and the next use catches it up
//! ([`Dictionary::sync`]), as do discarding and purging. Searches share a read lock.
//!
//! **Teachers.** The named motions `knn` votes with ([`Teachers`]), read from the store on
//! the first `knn` search and kept until a name, a named motion, a discard, a purge or a
//! re-keying changes them (the same events that touch the dictionary), so that a `knn`
//! search does not read every motion of the database each time. The range search's teachers
//! (those ranges' body keys, computed from their stored frames: [`store_exemplars`]) are
//! cached beside them and forgotten with them.

use crate::dictionary::{Dictionary, DictionaryError};
use crate::part::Part;
use crate::range::RangeError;
use crate::search::ranges::{store_exemplars, Exemplar, StoredKeyer};
use crate::search::{Index, SearchError, Span, Teachers};
use crate::store::{MotionId, MotionRecord, Store, TakeId, TakeState};
use std::collections::HashSet;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, RwLock, RwLockReadGuard, RwLockWriteGuard};
use std::time::Instant;

/// What the index needs of a committed motion.
#[derive(Clone, Debug)]
struct Pending {
    id: MotionId,
    part: Part,
    span: Span,
    key: Vec<u8>,
}

/// The index and what it must never hold again.
pub struct Live {
    pub index: Index,
    /// Takes discarded (at start, or since) or purged: a motion of one, named or cut late,
    /// never enters the index.
    hidden: HashSet<TakeId>,
}

impl Live {
    fn insert(&mut self, p: &Pending) {
        if self.hidden.contains(&p.span.take) {
            return;
        }
        if let Err(e) = self.index.insert_key(p.id, p.part, p.span, &p.key) {
            tracing::warn!("search index: motion {} left out: {e}", p.id);
        }
    }
}

/// See the module documentation.
pub struct Catalog {
    live: RwLock<Live>,
    pending: Mutex<Vec<Pending>>,
    dict: RwLock<Dictionary>,
    /// Named motions were added since the dictionary last caught up.
    dict_stale: AtomicBool,
    /// The teacher motions of `knn`, while no name has changed since they were read.
    teachers: Mutex<Option<Arc<Teachers>>>,
    /// The range search's teachers (body keys of the named ranges), forgotten with `teachers`.
    exemplars: Mutex<Option<Arc<Vec<Exemplar>>>>,
    threshold: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum CatalogError {
    #[error("search index: {0}")]
    Index(#[from] SearchError),
    #[error("motion-word dictionary: {0}")]
    Dictionary(#[from] DictionaryError),
    #[error("range search teachers: {0}")]
    Range(#[from] RangeError),
}

fn read<T>(l: &RwLock<T>) -> RwLockReadGuard<'_, T> {
    l.read().unwrap_or_else(|e| e.into_inner())
}

fn write<T>(l: &RwLock<T>) -> RwLockWriteGuard<'_, T> {
    l.write().unwrap_or_else(|e| e.into_inner())
}

impl Catalog {
    /// The index built from the store and the stored dictionary caught up with it (built
    /// when there is none); logs how long each took.
    pub fn open(store: &Store, threshold: f64) -> Result<Catalog, CatalogError> {
        let t = Instant::now();
        let index = Index::from_store(store)?;
        let hidden: HashSet<TakeId> = store
            .takes()
            .map_err(SearchError::from)?
            .into_iter()
            .filter(|t| t.state == TakeState::Discarded)
            .map(|t| t.id)
            .collect();
        tracing::info!(
            "search index: {} motions, {} ranges shared by all parts, built in {:.3} s",
            index.len(),
            index.shared_ranges(),
            t.elapsed().as_secs_f64()
        );
        let t = Instant::now();
        let (dict, report) = Dictionary::open_report(store, threshold)?;
        let teachers: u64 = Part::ALL.iter().map(|&p| dict.teacher_count(p)).sum();
        tracing::info!(
            "motion-word dictionary: {} words from {teachers} teacher motions, opened in {:.3} s ({})",
            dict.vocabulary().len(),
            t.elapsed().as_secs_f64(),
            match &report.rebuilt {
                Some(why) => format!("rebuilt: {why}"),
                None =>
                    format!("{} teacher motions added, {} subtracted since last time", report.added, report.removed),
            }
        );
        Ok(Catalog {
            live: RwLock::new(Live { index, hidden }),
            pending: Mutex::new(Vec::new()),
            dict: RwLock::new(dict),
            dict_stale: AtomicBool::new(false),
            teachers: Mutex::new(None),
            exemplars: Mutex::new(None),
            threshold,
        })
    }

    fn teachers_slot(&self) -> std::sync::MutexGuard<'_, Option<Arc<Teachers>>> {
        self.teachers.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The teacher motions may have changed: read them again on the next `knn` search.
    fn forget_teachers(&self) {
        *self.teachers_slot() = None;
        *self.exemplars_slot() = None;
    }

    fn exemplars_slot(&self) -> std::sync::MutexGuard<'_, Option<Arc<Vec<Exemplar>>>> {
        self.exemplars.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The range search's teachers: the body teachers' ranges keyed whole with `k` (the
    /// daemon's keying, which changes only with re-keying, when they are forgotten too).
    pub fn exemplars(&self, store: &Store, k: StoredKeyer<'_>) -> Result<Arc<Vec<Exemplar>>, CatalogError> {
        if let Some(e) = self.exemplars_slot().as_ref() {
            return Ok(Arc::clone(e));
        }
        let t = Instant::now();
        let teachers = self.teachers(store)?;
        let e = Arc::new(store_exemplars(store, &teachers, k)?);
        *self.exemplars_slot() = Some(Arc::clone(&e));
        tracing::debug!("range search: {} teacher ranges keyed in {:.3} s", e.len(), t.elapsed().as_secs_f64());
        Ok(e)
    }

    /// The named motions of the takes not discarded, as `knn`'s teachers.
    pub fn teachers(&self, store: &Store) -> Result<Arc<Teachers>, CatalogError> {
        if let Some(t) = self.teachers_slot().as_ref() {
            return Ok(Arc::clone(t));
        }
        let t = Arc::new(Teachers::from_store(store).map_err(SearchError::from)?);
        *self.teachers_slot() = Some(Arc::clone(&t));
        Ok(t)
    }

    fn pending(&self) -> std::sync::MutexGuard<'_, Vec<Pending>> {
        self.pending.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Applies the pending records (the caller holds the write lock).
    fn apply(&self, live: &mut Live) {
        let batch = std::mem::take(&mut *self.pending());
        for p in &batch {
            live.insert(p);
        }
    }

    /// Motions just stored (by the pipeline thread, or named by range): queued for the
    /// index, and applied at once if nobody is searching. Never waits for a search.
    pub fn committed(&self, recs: &[MotionRecord]) {
        if recs.is_empty() {
            return;
        }
        if recs.iter().any(|r| r.name.is_some()) {
            self.dict_stale.store(true, Ordering::Release);
            self.forget_teachers();
        }
        self.pending().extend(recs.iter().map(|r| Pending {
            id: r.id,
            part: r.part,
            span: Span::of(r),
            key: r.key.levels().to_vec(),
        }));
        if let Ok(mut live) = self.live.try_write() {
            self.apply(&mut live);
        }
    }

    /// The index with every motion committed so far, for reading.
    pub fn index(&self) -> RwLockReadGuard<'_, Live> {
        if !self.pending().is_empty() {
            let mut live = write(&self.live);
            self.apply(&mut live);
        }
        read(&self.live)
    }

    /// A take was discarded or purged: its motions leave the index (for good) and the
    /// dictionary subtracts its teacher motions.
    pub fn hide_take(&self, store: &Store, take: TakeId) -> Result<usize, CatalogError> {
        let removed = {
            let mut live = write(&self.live);
            self.apply(&mut live);
            live.hidden.insert(take);
            live.index.remove_take(take)
        };
        self.forget_teachers();
        write(&self.dict).sync(store)?;
        Ok(removed)
    }

    /// Rebuilds the index and reopens the dictionary from the store (after re-keying).
    pub fn reload(&self, store: &Store) -> Result<(), CatalogError> {
        let t = Instant::now();
        {
            let mut live = write(&self.live);
            // Every pending record is in the store already: the new index has it.
            self.pending().clear();
            live.index = Index::from_store(store)?;
        }
        self.forget_teachers();
        *write(&self.dict) = Dictionary::open(store, self.threshold)?;
        self.dict_stale.store(false, Ordering::Release);
        tracing::info!("search index and dictionary reloaded in {:.3} s", t.elapsed().as_secs_f64());
        Ok(())
    }

    /// The dictionary, caught up first if named motions were added since.
    pub fn dictionary(&self, store: &Store) -> Result<RwLockReadGuard<'_, Dictionary>, CatalogError> {
        if self.dict_stale.swap(false, Ordering::AcqRel) {
            if let Err(e) = write(&self.dict).sync(store) {
                self.dict_stale.store(true, Ordering::Release);
                return Err(e.into());
            }
        }
        Ok(read(&self.dict))
    }

    /// Names (or renames) a motion in the store and in the dictionary.
    pub fn name_motion(
        &self,
        store: &Store,
        id: MotionId,
        name: &str,
        uid: Option<u32>,
        ms: i64,
    ) -> Result<(), DictionaryError> {
        let r = write(&self.dict).name_motion(store, id, name, uid, ms);
        self.forget_teachers();
        r
    }

    /// Rebuilds the dictionary from every named motion of the takes not discarded.
    pub fn rebuild_dictionary(&self, store: &Store) -> Result<RwLockReadGuard<'_, Dictionary>, CatalogError> {
        {
            let mut d = write(&self.dict);
            *d = Dictionary::rebuild(store, self.threshold)?;
            self.dict_stale.store(false, Ordering::Release);
        }
        self.forget_teachers();
        Ok(read(&self.dict))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::key::Key;
    use crate::store::{BoundarySource, NameEntry, NewMotion, TakeSource};
    use std::sync::Arc;
    use std::time::Duration;

    fn motion(store: &Store, take: TakeId, start: u64, key: &str, name: Option<&str>) -> MotionRecord {
        let id = store
            .add_motion(NewMotion {
                take,
                part: Part::RightArm,
                start,
                end: start + 10,
                source: BoundarySource::Supplied,
                key: key.parse::<Key>().unwrap(),
                values: Vec::new(),
                name: name.map(|n| NameEntry { name: n.into(), uid: None, ms: 0 }),
            })
            .unwrap();
        store.motion(id).unwrap().unwrap()
    }

    #[test]
    fn committed_motions_never_wait_for_a_search_and_discarded_takes_stay_out() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let take = store
            .begin_take(
                "a",
                None,
                TakeSource::Live { port: "/dev/null".into() },
                None,
                &crate::site::SiteMap::default(),
                None,
            )
            .unwrap();
        let first = motion(&store, take, 0, &"ABCDE".repeat(6), Some("Age Uke"));
        let cat = Arc::new(Catalog::open(&store, crate::dictionary::DEFAULT_THRESHOLD).unwrap());
        assert!(cat.index().index.contains(first.id));
        assert_eq!(cat.dictionary(&store).unwrap().vocabulary().count("age"), 1);

        // A search holds the index: committing from another thread returns at once.
        let second = motion(&store, take, 10, &"BBBBB".repeat(6), Some("Gedan Barai"));
        let reading = cat.index();
        let (tx, rx) = std::sync::mpsc::channel();
        let (c2, rec) = (cat.clone(), second.clone());
        std::thread::spawn(move || {
            c2.committed(std::slice::from_ref(&rec));
            tx.send(()).unwrap();
        });
        rx.recv_timeout(Duration::from_secs(5)).expect("committed waited for the search");
        assert!(!reading.index.contains(second.id), "applied under a reader");
        drop(reading);
        // The next search applies it; the dictionary catches up with the named motion.
        assert!(cat.index().index.contains(second.id));
        assert_eq!(cat.dictionary(&store).unwrap().vocabulary().count("gedan"), 1);

        // Discarded: out of the index, subtracted from the dictionary; a record of the take
        // still on its way is not inserted after.
        let late = motion(&store, take, 20, &"CCCCC".repeat(6), None);
        store.discard_take(take).unwrap();
        assert_eq!(cat.hide_take(&store, take).unwrap(), 2);
        cat.committed(std::slice::from_ref(&late));
        assert!(cat.index().index.is_empty());
        assert!(cat.dictionary(&store).unwrap().vocabulary().is_empty());
        // After a restart too: a motion of a take discarded before is named (the store
        // allows it), and stays out of the index.
        drop(cat);
        let cat = Catalog::open(&store, crate::dictionary::DEFAULT_THRESHOLD).unwrap();
        cat.name_motion(&store, late.id, "Mae Geri", None, 1).unwrap();
        cat.committed(&[store.motion(late.id).unwrap().unwrap()]);
        assert!(cat.index().index.is_empty());
        assert!(cat.dictionary(&store).unwrap().vocabulary().is_empty());
    }
}
