//! buyofu-sim: a byte-exact Flock of Birds / Polhemus Liberty emulator on a pseudo-terminal.
//!
//! - [`pty`]: the pseudo-terminal pair and the `--link` symlink (unplug, plug in).
//! - [`clock`]: device time, paced or in lock step with the reader.
//! - [`device`]: the interface of an emulated device; [`flock`] and [`liberty`] implement it.
//! - [`source`]: what the sensors measure (synthetic performer, BVH, ASF/AMC).
//! - [`sim`]: the run loop tying them together; tests drive it in-process.
//!
//! It depends on the device layer (`buyofu-tracker`) and the motion it plays (`buyofu-motion`)
//! only, not on the library `buyofu`: no sled, no tokio. The tests that drive it with the
//! daemon's tokio serial port are the root crate's (`tests/sim_startup.rs`, `tests/link_pty.rs`).

pub mod cli;
pub mod clock;
pub mod device;
pub mod flock;
pub mod liberty;
pub mod pty;
pub mod sim;
pub mod source;
pub mod testkit;
