//! Flock device.
