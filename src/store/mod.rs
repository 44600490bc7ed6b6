//! The store: takes, raw frames and basic motions in an embedded sled database.
//!
//! Raw first (DESIGN.md, Principles): every raw frame is stored before anything derived
//! from it, and everything derived (boundaries, keys, names' motions) can be recomputed
//! from the frames. The store is the only code that knows the on-disk layout.
//!
//! Table of contents:
//! - [`schema`]: the `meta` tree — schema version (refusing newer ones), id reservations,
//!   key parameters `n`, `m` and the ranges.
//! - [`ids`]: [`TakeId`], [`MotionId`], allocated monotonically and never reused.
//! - [`take`]: [`TakeRecord`] and its life: open → closed / interrupted → discarded → purged.
//! - [`frames`]: raw frames in fixed-layout blocks, [`FrameWriter`], [`StoredFrames`].
//! - [`motion`]: [`MotionRecord`], the per-take index, name history, re-keying.
//! - [`error`]: [`StoreError`], saying what went wrong and where.
//!
//! Trees (all keys big-endian so that they sort numerically):
//!
//! | tree              | key                         | value                                  |
//! |-------------------|-----------------------------|----------------------------------------|
//! | `meta`            | text                        | schema version u32 LE, id marks u64 LE, postcard [`KeyParams`], [`Ranges`] |
//! | `takes`           | take id u64                 | postcard [`TakeRecord`]                |
//! | `frames`          | take id u64, first seq u64  | a frame block (layout in [`frames`])   |
//! | `motions`         | motion id u64               | postcard [`MotionRecord`]              |
//! | `motions_by_take` | take id u64, motion id u64  | empty                                  |
//! | `names`           | motion id u64               | postcard `Vec<`[`NameEntry`]`>`, oldest first |
//! | `dictionary`      | see [`crate::dictionary`]   | the motion-word dictionary (derived: rebuilt from motions) |
//!
//! Durability: "flushed" means sled `flush()` returned. [`Store::begin_take`] and the
//! operator's changes (close, discard, purge, calibration, names, parameters) are flushed
//! before they return; frames are flushed by the caller through [`FrameWriter::flush`] /
//! [`FrameWriter::maybe_flush`] (at least every [`FLUSH_INTERVAL`] in live capture) and when
//! the take closes; motions and re-keying are flushed by the caller ([`Store::flush`]).
//! A take still open when the database is opened was cut short by a crash: it is marked
//! interrupted, keeping every frame that reached the disk ([`Store::recovered`]).

pub mod error;
pub mod frames;
pub mod ids;
pub mod motion;
pub mod schema;
pub mod take;

mod codec;
mod dict;

pub use error::StoreError;
pub use frames::{FrameWriter, StoredFrames, FLUSH_INTERVAL};
pub use ids::{MotionId, TakeId};
pub use motion::{BoundarySource, MotionIter, MotionRecord, NameEntry, NewMotion};
pub use schema::SCHEMA_VERSION;
pub use take::{Gap, TakeRecord, TakeSource, TakeState};

use crate::key::{KeyParams, Ranges};
use error::Result;
use frames::Block;
use ids::IdAllocator;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// Frames per block by default: one second at 30 fps.
pub const DEFAULT_BLOCK_FRAMES: u16 = 30;

/// Motion ids reserved per flush of the reservation (see [`ids`]): after a crash the next
/// motion id skips at most this many.
const MOTION_ID_BATCH: u64 = 1024;

/// How a store is opened.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StoreOptions {
    /// Frames per block (a block is one sled value); 1..=65535.
    pub block_frames: u16,
}

impl Default for StoreOptions {
    fn default() -> Self {
        StoreOptions { block_frames: DEFAULT_BLOCK_FRAMES }
    }
}

/// The database. Cheap to clone (one shared handle); `Send + Sync`, so that the pipeline
/// thread writes while query tasks read. The database stays open (locked) until the last
/// clone, [`FrameWriter`] and iterator is dropped.
#[derive(Clone)]
pub struct Store {
    inner: Arc<Inner>,
}

struct Inner {
    dir: PathBuf,
    db: sled::Db,
    meta: sled::Tree,
    takes: sled::Tree,
    frames: sled::Tree,
    motions: sled::Tree,
    motions_by_take: sled::Tree,
    names: sled::Tree,
    dictionary: sled::Tree,
    take_ids: IdAllocator,
    motion_ids: IdAllocator,
    /// The live frame writers by take, so that closing a take from anywhere writes the
    /// frames its writer still buffers.
    writers: Mutex<HashMap<TakeId, Arc<Mutex<Block>>>>,
    /// Serializes naming (see [`motion`]).
    naming: Mutex<()>,
    recovered: Vec<TakeId>,
    block_frames: u16,
    /// Last, so that it is dropped after every sled handle above.
    _release: ReleaseWait,
}

/// Waits, when the last handle is dropped, until sled has let go of the database lock.
/// sled's I/O threads finish their writes after the `Db` is dropped and only then close
/// the locked file, so without this a reopen in the same process (a test, a tool that
/// closes and reopens) could find the database "in use" for a few milliseconds.
struct ReleaseWait {
    db_file: PathBuf,
}

impl Drop for ReleaseWait {
    fn drop(&mut self) {
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(2);
        while lock_is_held(&self.db_file) {
            if std::time::Instant::now() > deadline {
                tracing::warn!(
                    "{} is still locked: a sled handle (an iterator?) outlives the store",
                    self.db_file.display()
                );
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
}

impl Store {
    /// Creates or opens the database in `dir` with the default options.
    pub fn open(dir: &Path) -> Result<Store> {
        Store::open_with(dir, StoreOptions::default())
    }

    /// Creates or opens the database in `dir`: checks the schema (refusing a newer one)
    /// and marks takes left open by a crash as interrupted.
    pub fn open_with(dir: &Path, opts: StoreOptions) -> Result<Store> {
        if opts.block_frames == 0 {
            return Err(StoreError::BadBlockSize(0));
        }
        // HighThroughput: sled's default (LowSpace) cleans segments eagerly, rewriting the
        // large frame blocks again and again; measured 2-3x slower for an hour of frames.
        let db =
            sled::Config::new().path(dir).mode(sled::Mode::HighThroughput).open().map_err(|e| open_error(dir, e))?;
        let tree = |name: &str| db.open_tree(name).map_err(|e| StoreError::Open { dir: dir.to_path_buf(), source: e });
        let meta = tree("meta")?;
        let takes = tree("takes")?;
        let frames = tree("frames")?;
        let motions = tree("motions")?;
        let motions_by_take = tree("motions_by_take")?;
        let names = tree("names")?;
        let dictionary = tree("dictionary")?;
        let has_data = !takes.is_empty() || !frames.is_empty() || !motions.is_empty();
        schema::check(dir, &meta, &takes, has_data)?;

        let last_id = |t: &sled::Tree, name: &'static str| -> Result<Option<u64>> {
            match t.last().map_err(|e| StoreError::sled(e, format_args!("reading the last {name} key")))? {
                None => Ok(None),
                Some((k, _)) => ids::u64_key(name, &k, 0).map(Some),
            }
        };
        let take_ids = IdAllocator::open(&db, &meta, schema::NEXT_TAKE_KEY, 1, false, last_id(&takes, "takes")?)?;
        let motion_ids = IdAllocator::open(
            &db,
            &meta,
            schema::NEXT_MOTION_KEY,
            MOTION_ID_BATCH,
            true,
            last_id(&motions, "motions")?,
        )?;
        let mut inner = Inner {
            dir: dir.to_path_buf(),
            db,
            meta,
            takes,
            frames,
            motions,
            motions_by_take,
            names,
            dictionary,
            take_ids,
            motion_ids,
            writers: Mutex::new(HashMap::new()),
            naming: Mutex::new(()),
            recovered: Vec::new(),
            block_frames: opts.block_frames,
            _release: ReleaseWait { db_file: dir.join("db") },
        };
        inner.recovered = take::recover(&inner)?;
        if !inner.recovered.is_empty() {
            motion::repair(&inner)?;
        }
        Ok(Store { inner: Arc::new(inner) })
    }

    /// The database directory.
    pub fn dir(&self) -> &Path {
        &self.inner.dir
    }

    /// Takes that were open when the database was opened (cut short by a crash), now
    /// interrupted, in id order.
    pub fn recovered(&self) -> &[TakeId] {
        &self.inner.recovered
    }

    /// Makes every write so far durable (sled `flush()`).
    pub fn flush(&self) -> Result<()> {
        self.inner.flush()
    }

    /// The key parameters and ranges under which the stored keys were computed, if set.
    pub fn params(&self) -> Result<Option<(KeyParams, Ranges)>> {
        schema::params(&self.inner.meta)
    }

    /// Records the key parameters (after re-keying every motion with them). Flushed.
    pub fn set_params(&self, params: KeyParams, ranges: Ranges) -> Result<()> {
        schema::set_params(&self.inner.meta, params, &ranges)?;
        self.inner.flush()
    }

    /// Bytes the database occupies on disk.
    pub fn size_on_disk(&self) -> Result<u64> {
        self.inner.db.size_on_disk().map_err(|e| StoreError::sled(e, "measuring the database size"))
    }
}

impl Inner {
    fn flush(&self) -> Result<()> {
        self.db.flush().map_err(|e| StoreError::sled(e, format_args!("flushing {}", self.dir.display())))?;
        Ok(())
    }
}

impl Drop for Inner {
    /// A clean shutdown writes the exact next ids, so that ids stay dense across restarts.
    fn drop(&mut self) {
        let done = self.take_ids.write_exact().and_then(|()| self.motion_ids.write_exact()).and_then(|()| self.flush());
        if let Err(e) = done {
            tracing::warn!("closing the store: {e}");
        }
    }
}

/// sled reports a held lock as a plain I/O error: tell it apart by probing the lock.
fn open_error(dir: &Path, source: sled::Error) -> StoreError {
    if lock_is_held(&dir.join("db")) {
        StoreError::InUse { dir: dir.to_path_buf() }
    } else {
        StoreError::Open { dir: dir.to_path_buf(), source }
    }
}

/// Whether another open file description holds the `flock` that sled takes on `db`.
fn lock_is_held(db_file: &Path) -> bool {
    use std::os::fd::AsRawFd;
    let Ok(f) = std::fs::File::open(db_file) else {
        return false;
    };
    // SAFETY: flock on a descriptor we own; released at once if we got it.
    unsafe {
        if libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) == 0 {
            libc::flock(f.as_raw_fd(), libc::LOCK_UN);
            false
        } else {
            std::io::Error::last_os_error().raw_os_error() == Some(libc::EWOULDBLOCK)
        }
    }
}

#[cfg(test)]
mod tests;
