//! buyofu-sim: a byte-exact Flock of Birds / Polhemus Liberty emulator on a pseudo-terminal.

pub mod device;
pub mod flock;
pub mod liberty;
