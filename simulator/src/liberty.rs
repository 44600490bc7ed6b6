//! Liberty device.
