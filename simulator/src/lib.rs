//! buyofu-sim: a byte-exact Flock of Birds / Polhemus Liberty emulator on a pseudo-terminal.
//!
//! - [`pty`]: the pseudo-terminal pair and the `--link` symlink (unplug, plug in).
//! - [`clock`]: device time, paced or in lock step with the reader.
//! - [`device`]: the interface of an emulated device; [`flock`] and [`liberty`] implement it.
//! - [`source`]: what the sensors measure (synthetic performer, BVH, ASF/AMC).
//! - [`sim`]: the run loop tying them together; tests drive it in-process.

pub mod cli;
pub mod clock;
pub mod device;
pub mod flock;
pub mod liberty;
pub mod pty;
pub mod sim;
pub mod source;
