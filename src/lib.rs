//! buyofu: a motion-capture database daemon.
//!
//! The data flow of DESIGN.md, module by module:
//!
//! ```text
//! tracker ─serial─▶ link ─▶ tracker::{flock, liberty} ─Frame─▶ standardize ─▶ segment ─▶ key ─▶ store
//! ```
//!
//! - [`frame`], [`site`], [`units`]: the core types and conventions (metres, quaternions,
//!   tracker frame, sensor order).
//! - [`tracker`]: device protocols (codecs and lexers, both directions), the serial port, the
//!   link budget.
//! - [`link`]: the tokio task that runs a device: start-up, polling or streaming, watchdog,
//!   reconnect.
//! - [`rawlog`]: raw byte logs for replay.
//! - [`mocap`]: BVH and ASF/AMC readers, forward kinematics to the sites; [`inspect`]: what a
//!   file is made of and where its sites go.
//! - [`synthetic`]: the built-in performer that the simulator and benchmarks use.
//! - [`time`]: UTC timestamps.
//! - [`name`], [`dictionary`], [`generate`]: motion names, the motion-word dictionary, keys
//!   generated from names (method steps 6–8).
//! - [`search`]: matching modes, the inverted index; [`eval`]: the paper's Table 1.
//! - [`export`]: takes, ranges and basic motions out as BVH and CSV.
//! - [`daemon`]: `buyofud`: takes, the control and query sockets (docs/PROTOCOL.md).

pub mod daemon;
pub mod dictionary;
pub mod eval;
pub mod export;
pub mod frame;
pub mod generate;
pub mod import;
pub mod ingest;
pub mod inspect;
pub mod key;
pub mod labels;
pub mod link;
pub mod mocap;
pub mod name;
pub mod part;
pub mod pattern;
pub mod pipeline;
pub mod rawlog;
pub mod recording;
pub mod rekey;
pub mod search;
pub mod segment;
pub mod site;
pub mod standardize;
pub mod store;
pub mod synthetic;
pub mod time;
pub mod tracker;
pub mod units;
