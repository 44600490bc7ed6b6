//! The store's errors: each says what went wrong and where (directory, tree, key, id).

use super::ids::{MotionId, TakeId};
use super::take::TakeState;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// sled's exclusive lock on the database is held: two writers would corrupt it.
    #[error(
        "database {dir} is held by another process (is a buyofud running on it?): \
         stop that process, or use another database directory"
    )]
    InUse { dir: PathBuf },

    /// Written by a later build whose records this build cannot read safely.
    #[error(
        "database {dir} has schema version {found}, newer than this build supports \
         (version {supported}); use a newer buyofu"
    )]
    NewerSchema { dir: PathBuf, found: u32, supported: u32 },

    #[error("cannot open database {dir}: {source}")]
    Open {
        dir: PathBuf,
        #[source]
        source: sled::Error,
    },

    #[error("database error while {doing}: {source}")]
    Sled {
        doing: String,
        #[source]
        source: sled::Error,
    },

    /// A value on disk that does not decode: names the tree and the key.
    #[error("corrupt value in tree '{tree}' at key {key}: {msg}")]
    Corrupt { tree: &'static str, key: String, msg: String },

    #[error("cannot encode {what}: {msg}")]
    Encode { what: String, msg: String },

    #[error("no take {0}")]
    NoTake(TakeId),

    #[error("no basic motion {0}")]
    NoMotion(MotionId),

    #[error("take {id} is {state}, not open: {doing} needs an open take")]
    TakeNotOpen { id: TakeId, state: TakeState, doing: &'static str },

    #[error("take {id} is {state}: only a discarded take can be purged (discard it first)")]
    NotDiscarded { id: TakeId, state: TakeState },

    #[error("take {0} is discarded: no basic motions can be added to it")]
    TakeDiscarded(TakeId),

    #[error("take {0} already has a frame writer")]
    WriterExists(TakeId),

    #[error("take {take}: frame seq {seq} does not follow seq {last} (seqs must increase)")]
    SeqNotIncreasing { take: TakeId, seq: u64, last: u64 },

    #[error("basic motion of take {take}: {msg}")]
    BadMotion { take: TakeId, msg: String },

    #[error("block size of {0} frames is out of range 1..=65535")]
    BadBlockSize(usize),
}

impl StoreError {
    /// A sled error, with what the store was doing (call it inside `map_err` so that the
    /// text is only formatted on failure).
    pub(crate) fn sled(source: sled::Error, doing: impl std::fmt::Display) -> StoreError {
        StoreError::Sled { doing: doing.to_string(), source }
    }
}

/// Shorthand for the store's results.
pub type Result<T, E = StoreError> = std::result::Result<T, E>;
