//! buyofu: a motion-capture database daemon.
//!
//! The data flow of DESIGN.md, module by module, in the order a frame travels:
//!
//! ```text
//! tracker ─serial─▶ link ─▶ tracker::{flock, liberty} ─Frame─▶ standardize ─▶ segment ─▶ key ─▶ store
//! ```
//!
//! - [`units`], [`frame`], [`site`]: metres, quaternions, the tracker frame, sensor order
//!   (re-exported from the `buyofu-tracker` crate, as are the next two).
//! - [`tracker`]: the Flock and Liberty protocols: codecs, lexers, start-up dialogues, link budget.
//! - [`rawlog`]: raw byte logs, written by the monitor and replayed by the simulator.
//! - [`link`]: the tokio task that runs a device: polling or streaming, watchdog, reconnect.
//! - [`mocap`]: BVH and ASF/AMC files from other tools, forward kinematics to the sites
//!   (re-exported from the `buyofu-motion` crate, as are [`synthetic`], [`labels`] and [`part`]);
//!   [`inspect`]: what a file is made of and where its sites go.
//! - [`synthetic`]: the built-in karate performer of the simulator, tests and benchmarks.
//! - [`recording`]: a recorded file as raw frames at the pipeline's rate, with its calibration.
//! - [`labels`]: label files (which file holds which named basic motion).
//! - [`standardize`]: method step 2, waist-relative and heading frames scaled to the standard model.
//! - [`part`]: the five parts and their representative sites (method step 3).
//! - [`segment`]: method step 4, the online boundary detector and its evaluation.
//! - [`key`]: method step 5, keys of `6n` letters per site; [`travel`]: beside them, where
//!   the body goes (the keys are body-relative); [`poses`]: the key sites' samples
//!   unquantized, what the range search may compare instead of the keys.
//! - [`pipeline`]: raw frames → standardized → boundaries → keyed basic motions.
//! - [`ingest`]: one take into the store, raw first: the one engine of live capture and import.
//! - [`store`]: the sled database: takes, raw frame blocks, basic motions, names, dictionary.
//! - [`range`]: a stored range of a take, standardized and keyed again (naming, re-keying).
//! - [`import`]: `buyofu import`, recorded files through [`ingest`].
//! - [`rekey`]: every key recomputed from the raw frames.
//! - [`name`]: method step 6, motion names and motion words.
//! - [`dictionary`]: method step 7, the motion-word dictionary.
//! - [`pattern`]: a generated key, a level or `-` per element.
//! - [`generate`]: method step 8, a search key from a name.
//! - [`search`]: matching modes (the paper's and `nearest`, `knn`), the inverted index.
//! - [`eval`]: the paper's Table 1 on label files.
//! - [`export`]: takes, ranges and basic motions out as BVH and CSV.
//! - [`time`]: UTC timestamps; [`escape`]: client text made safe for logs and terminals.
//! - [`daemon`]: `buyofud`, takes and the control and query sockets (docs/PROTOCOL.md).

pub use buyofu_motion::{labels, mocap, part, synthetic};
pub use buyofu_tracker::{frame, rawlog, site, tracker, units};

pub mod daemon;
pub mod dictionary;
pub mod escape;
pub mod eval;
pub mod export;
pub mod generate;
pub mod import;
pub mod ingest;
pub mod inspect;
pub mod key;
pub mod link;
pub mod name;
pub mod pattern;
pub mod pipeline;
pub mod poses;
pub mod range;
pub mod recording;
pub mod rekey;
pub mod search;
pub mod segment;
pub mod standardize;
pub mod store;
pub mod time;
pub mod travel;
