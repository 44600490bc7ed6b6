//! Polhemus Liberty.
