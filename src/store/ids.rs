//! Take and motion ids, and their allocation.
//!
//! Ids are handed to operators and downstream programs, so an id must never come to mean
//! something else, not even after a crash that lost the record it was given to. The
//! allocator therefore persists a *reservation* (a high-water mark in the `meta` tree, every
//! id below it may have been handed out) and flushes it before handing out ids from a new
//! batch. After a crash the next id is the mark (a gap of at most one batch); after a clean
//! shutdown the exact next id is written, so ids stay dense in normal use.

use super::codec::describe_key;
use super::error::{Result, StoreError};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::num::ParseIntError;
use std::str::FromStr;
use std::sync::Mutex;

macro_rules! id_type {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        #[serde(transparent)]
        pub struct $name(pub u64);

        impl $name {
            /// The id as a sled key: big-endian, so that keys sort in id order.
            pub fn to_be_bytes(self) -> [u8; 8] {
                self.0.to_be_bytes()
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "{}", self.0)
            }
        }

        impl FromStr for $name {
            type Err = ParseIntError;
            fn from_str(s: &str) -> Result<$name, ParseIntError> {
                s.trim().parse().map($name)
            }
        }
    };
}

id_type!(
    /// A take: one continuous recording (live or imported).
    TakeId
);
id_type!(
    /// A basic motion: one part's motion between two boundaries of a take.
    MotionId
);

/// Reads a u64 id from an 8-byte big-endian key (or the first 8 bytes of a longer key).
pub(crate) fn u64_key(tree: &'static str, key: &[u8], at: usize) -> Result<u64> {
    key.get(at..at + 8).and_then(|b| <[u8; 8]>::try_from(b).ok()).map(u64::from_be_bytes).ok_or_else(|| {
        StoreError::Corrupt {
            tree,
            key: describe_key(key),
            msg: format!("key is {} bytes, expected at least {}", key.len(), at + 8),
        }
    })
}

/// Monotonic ids from a persisted reservation in the `meta` tree.
pub(crate) struct IdAllocator {
    meta: sled::Tree,
    db: sled::Db,
    /// The `meta` key holding the reservation mark (u64 little-endian).
    mark_key: &'static [u8],
    batch: u64,
    /// Whether a new reservation is flushed before its first id is handed out; false where
    /// the caller flushes before anyone sees the id (takes: [`Store::begin_take`] flushes).
    ///
    /// [`Store::begin_take`]: super::Store::begin_take
    flush_reservation: bool,
    state: Mutex<AllocState>,
}

struct AllocState {
    next: u64,
    /// Ids in `next..limit` are reserved durably and may be handed out without a flush.
    limit: u64,
}

impl IdAllocator {
    /// Starts after both the persisted mark and the largest id present (`max_present`), so
    /// that a lost or damaged mark still never leads to reuse.
    pub(crate) fn open(
        db: &sled::Db,
        meta: &sled::Tree,
        mark_key: &'static [u8],
        batch: u64,
        flush_reservation: bool,
        max_present: Option<u64>,
    ) -> Result<IdAllocator> {
        let mark = read_u64(meta, mark_key)?.unwrap_or(1);
        let next = mark.max(max_present.map_or(1, |m| m + 1));
        Ok(IdAllocator {
            meta: meta.clone(),
            db: db.clone(),
            mark_key,
            batch: batch.max(1),
            flush_reservation,
            state: Mutex::new(AllocState { next, limit: next }),
        })
    }

    /// The next id; reserves (and flushes) a new batch when the current one is used up.
    pub(crate) fn next(&self) -> Result<u64> {
        let mut st = self.state.lock().unwrap_or_else(|e| e.into_inner());
        if st.next >= st.limit {
            let limit = st.next + self.batch;
            write_u64(&self.meta, self.mark_key, limit)?;
            if self.flush_reservation {
                self.db
                    .flush()
                    .map_err(|e| StoreError::sled(e, format_args!("flushing the id reservation {limit}")))?;
            }
            st.limit = limit;
        }
        let id = st.next;
        st.next += 1;
        Ok(id)
    }

    /// Writes the exact next id (clean shutdown: no gap on the next start).
    pub(crate) fn write_exact(&self) -> Result<()> {
        let st = self.state.lock().unwrap_or_else(|e| e.into_inner());
        write_u64(&self.meta, self.mark_key, st.next)
    }
}

pub(crate) fn read_u64(meta: &sled::Tree, key: &'static [u8]) -> Result<Option<u64>> {
    let name = String::from_utf8_lossy(key);
    match meta.get(key).map_err(|e| StoreError::sled(e, format_args!("reading meta '{name}'")))? {
        None => Ok(None),
        Some(v) => <[u8; 8]>::try_from(&v[..]).map(|b| Some(u64::from_le_bytes(b))).map_err(|_| StoreError::Corrupt {
            tree: "meta",
            key: name.into_owned(),
            msg: format!("{} bytes, expected a u64 (8 bytes)", v.len()),
        }),
    }
}

pub(crate) fn write_u64(meta: &sled::Tree, key: &'static [u8], v: u64) -> Result<()> {
    meta.insert(key, &v.to_le_bytes())
        .map_err(|e| StoreError::sled(e, format_args!("writing meta '{}'", String::from_utf8_lossy(key))))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_display_and_parse() {
        assert_eq!(TakeId(42).to_string(), "42");
        assert_eq!("42".parse::<TakeId>().unwrap(), TakeId(42));
        assert_eq!(" 7 ".parse::<MotionId>().unwrap(), MotionId(7));
        assert!("x".parse::<MotionId>().is_err());
        assert_eq!(postcard::to_stdvec(&TakeId(300)).unwrap(), postcard::to_stdvec(&300u64).unwrap());
        assert!(TakeId(1).to_be_bytes() < TakeId(256).to_be_bytes());
    }

    /// A crash loses the in-memory position: the next start continues at the reservation,
    /// past every id that may have been handed out.
    #[test]
    fn a_crash_skips_the_rest_of_the_reservation() {
        let dir = tempfile::tempdir().unwrap();
        let db = sled::open(dir.path()).unwrap();
        let meta = db.open_tree("meta").unwrap();
        let a = IdAllocator::open(&db, &meta, b"next", 4, true, None).unwrap();
        assert_eq!((a.next().unwrap(), a.next().unwrap()), (1, 2));
        drop(a); // no write_exact: as after a crash
        let a = IdAllocator::open(&db, &meta, b"next", 4, true, None).unwrap();
        assert_eq!(a.next().unwrap(), 5);
        a.write_exact().unwrap();
        let a = IdAllocator::open(&db, &meta, b"next", 4, true, Some(3)).unwrap();
        assert_eq!(a.next().unwrap(), 6);
        let a = IdAllocator::open(&db, &meta, b"next", 4, true, Some(40)).unwrap();
        assert_eq!(a.next().unwrap(), 41);
    }
}
