//! Flock of Birds.
