//! buyofu-tracker: the device layer that the daemon (`buyofu`) and the simulator share.
//!
//! Everything here is about the tracker and its bytes, nothing about storage or a runtime:
//! no sled, no tokio. The start-up dialogues are `async` over [`tracker::wire::Wire`], which
//! the daemon's tokio port implements (`buyofu::link::port`). In the order a frame travels:
//!
//! ```text
//! serial bytes ─▶ rawlog (kept as received) ─▶ tracker::{flock, liberty} lexer ─▶ units ─▶ Frame ─▶ site map
//! ```

/// The frame every later stage receives: N samples with validity, device counter, receive time.
pub mod frame;
/// Raw byte logs: the bytes as received, with their timing, so that a capture replays exactly.
pub mod rawlog;
/// Sensor index → body site, so that the configuration names each sensor once for everyone.
pub mod site;
/// Both protocols in both directions (codecs, lexers, start-up dialogues) and the link budget.
pub mod tracker;
/// Inches and centimetres to metres, Euler angles to quaternions: the conversion made once, at the edge.
pub mod units;
