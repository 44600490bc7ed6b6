//! buyofu: a motion-capture database daemon.
//!
//! The data flow of DESIGN.md, module by module:
//!
//! ```text
//! tracker ─serial─▶ link ─▶ tracker::{flock, liberty} ─Frame─▶ standardize ─▶ segment ─▶ key ─▶ store
//! ```
//!
//! - [`frame`], [`site`], [`units`]: the core types and conventions (metres, quaternions,
//!   tracker frame, sensor order); re-exported from the `buyofu-tracker` crate.
//! - [`tracker`]: device protocols (codecs and lexers, both directions, start-up dialogues),
//!   the link budget; re-exported from `buyofu-tracker`.
//! - [`link`]: the tokio task that runs a device: start-up, polling or streaming, watchdog,
//!   reconnect; [`link::port`], the tokio serial port the dialogues run over.
//! - [`rawlog`]: raw byte logs for replay; re-exported from `buyofu-tracker`.
//! - [`mocap`]: BVH and ASF/AMC readers, forward kinematics to the sites.
//! - [`synthetic`]: the built-in performer that the simulator and benchmarks use.
//! - [`time`]: UTC timestamps.
//! - [`name`], [`dictionary`], [`generate`]: motion names, the motion-word dictionary, keys
//!   generated from names (method steps 6–8).
//! - [`search`]: matching modes, the inverted index; [`eval`]: the paper's Table 1.
//! - [`daemon`]: `buyofud`: takes, the control and query sockets (docs/PROTOCOL.md).

// The device layer lives in its own crate (no sled, no tokio), shared with the simulator;
// its modules keep their old paths here.
pub use buyofu_tracker::{frame, rawlog, site, tracker, units};

pub mod daemon;
pub mod dictionary;
pub mod eval;
pub mod generate;
pub mod import;
pub mod ingest;
pub mod key;
pub mod labels;
pub mod link;
pub mod mocap;
pub mod name;
pub mod part;
pub mod pattern;
pub mod pipeline;
pub mod range;
pub mod recording;
pub mod rekey;
pub mod search;
pub mod segment;
pub mod standardize;
pub mod store;
pub mod synthetic;
pub mod time;
