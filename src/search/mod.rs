//! Search: method steps 8–9 — comparing generated keys ([`Pattern`]s) with stored keys.
//!
//! - [`mode`]: the four matching rules, [`Mode`] (`exact`, `within:K`, `ranked:K`, `nearest[:R]`).
//! - [`distance`]: level distances (circular on angles) and patterns compiled to per-letter
//!   distance tables.
//! - [`index`]: the inverted index, [`Index`]: per part, element × letter → roaring bitmap of
//!   motions; answers every mode exactly as a linear scan would.
//! - [`knn`]: `knn:K`, the vote of the teacher motions nearest to a stored key.
//! - [`body`]: whole-body search over the time ranges that all five parts share.
//! - [`ranges`]: search that answers with time ranges of a continuous take (windows over
//!   runs of detected motions).
//! - [`scan`]: the linear scan, [`Scan`], the baseline of `buyofu bench search` and the
//!   reference of the tests.
//!
//! Results are [`Hit`]s (one part's motions) or [`BodyHit`]s (shared ranges), best first.
//!
//! [`Pattern`]: crate::pattern::Pattern

pub mod body;
pub mod distance;
pub mod index;
pub mod knn;
pub mod mode;
pub mod ranges;
pub mod scan;
pub mod teachers;

#[cfg(test)]
mod tests;

pub use body::BodyHit;
pub use index::{Index, Span};
pub use mode::{Mode, ModeError};
pub use scan::Scan;
pub use teachers::Teachers;

use crate::part::{Part, UnknownPart};
use crate::store::{MotionId, StoreError};

/// One retrieved motion: its id and its mean level difference over the pattern's defined
/// elements (0 for `exact`). Results are sorted by distance, then id.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub id: MotionId,
    pub distance: f32,
}

#[derive(Debug, thiserror::Error)]
pub enum SearchError {
    #[error("the pattern has {got} elements but {part} keys have {want}")]
    PatternLength { part: Part, got: usize, want: usize },
    #[error("the pattern has {got} elements: not a multiple of 6n = {per_site} (one site's key)")]
    PatternShape { got: usize, per_site: usize },
    #[error("pattern element {element} is level {level}, not below m = {m}")]
    PatternLevel { element: usize, level: u8, m: u8 },
    #[error("the {part} pattern is all '-': it says nothing to compare")]
    BlankPattern { part: Part },
    #[error("every pattern of the body query is all '-': it says nothing to compare")]
    BlankBody,
    #[error("{part} appears twice in the body query")]
    DuplicatePart { part: Part },
    #[error(transparent)]
    UnknownPart(#[from] UnknownPart),
    #[error("mode {0} compares a name with every other name: call the search with the names' patterns")]
    NearestNeedsNames(Mode),
    #[error("mode {0} votes with the teacher motions: call the search with the teachers' keys")]
    KnnNeedsTeachers(Mode),
    #[error("knn needs K ≥ 1 teacher motions to vote")]
    BadKnn,
    #[error("name '{0}' is not among the names given")]
    UnknownName(String),
    #[error("reject threshold {0} is not a distance ≥ 0")]
    BadReject(f32),
    #[error(
        "no time range is shared by all five parts (body search needs ranges cut by boundaries without a part, \
         such as whole labelled clips)"
    )]
    NoSharedRanges,
    #[error("motion {0} is not in the index")]
    NoMotion(MotionId),
    #[error("motion {id}: a key of {got} letters, but the index holds {part} keys of {want}")]
    KeyLength { id: MotionId, part: Part, got: usize, want: usize },
    #[error("motion {id}: {msg}")]
    BadKey { id: MotionId, msg: String },
    #[error(transparent)]
    Store(#[from] StoreError),
}
