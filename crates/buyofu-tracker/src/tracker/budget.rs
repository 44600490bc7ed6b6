//! The link budget: will the frames fit through the serial line?
//!
//! Bytes per frame × the frame rate that actually crosses the wire, against the baud rate
//! at 10 bits a byte (8N1: start, 8 data, stop). Checked before the first poll so that an
//! impossible configuration is refused with the numbers instead of silently dropping frames.

use serde::Serialize;

/// Bits on the wire per byte at 8N1.
pub const BITS_PER_BYTE: u32 = 10;

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Budget {
    pub bytes_per_frame: usize,
    /// Frames per second crossing the wire (poll rate, or the device's stream rate).
    pub wire_fps: f64,
    pub baud: u32,
}

#[derive(Debug, thiserror::Error, PartialEq)]
#[error("link budget exceeded: {bytes_per_frame} bytes/frame × {wire_fps} frames/s = {need:.0} B/s, but {baud} baud carries only {have:.0} B/s at 10 bits a byte ({pct:.0}% of the link); the link's ceiling for this frame is {ceiling:.1} frames/s")]
pub struct BudgetError {
    pub bytes_per_frame: usize,
    pub wire_fps: f64,
    pub baud: u32,
    pub need: f64,
    pub have: f64,
    pub pct: f64,
    pub ceiling: f64,
}

impl Budget {
    /// Bytes per second the link can carry.
    pub fn capacity(&self) -> f64 {
        self.baud as f64 / BITS_PER_BYTE as f64
    }

    /// Bytes per second the frames need.
    pub fn need(&self) -> f64 {
        self.bytes_per_frame as f64 * self.wire_fps
    }

    /// Fraction of the link the frames use.
    pub fn utilization(&self) -> f64 {
        self.need() / self.capacity()
    }

    /// The most frames per second this frame size allows.
    pub fn ceiling_fps(&self) -> f64 {
        self.capacity() / self.bytes_per_frame.max(1) as f64
    }

    /// Ok when the frames fit.
    pub fn check(&self) -> Result<(), BudgetError> {
        if self.need() <= self.capacity() {
            return Ok(());
        }
        Err(BudgetError {
            bytes_per_frame: self.bytes_per_frame,
            wire_fps: self.wire_fps,
            baud: self.baud,
            need: self.need(),
            have: self.capacity(),
            pct: self.utilization() * 100.0,
            ceiling: self.ceiling_fps(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spec_arithmetic_flock_15_birds() {
        // 15 birds × 13 bytes × 30 fps = 5850 B/s, about half of 11520 B/s.
        let b = Budget { bytes_per_frame: 15 * 13, wire_fps: 30.0, baud: 115_200 };
        assert_eq!(b.need(), 5850.0);
        assert_eq!(b.capacity(), 11520.0);
        assert!(b.check().is_ok());
        assert!((b.ceiling_fps() - 59.08).abs() < 0.01);
        // Streaming at the device's 100 Hz would not fit.
        assert!(Budget { wire_fps: 100.0, ..b }.check().is_err());
    }

    #[test]
    fn spec_arithmetic_liberty_15_stations() {
        // 15 × 34 bytes (position + Euler + CR LF) × 30 fps = 15300 B/s > 11520 B/s.
        let e = Budget { bytes_per_frame: 15 * 34, wire_fps: 30.0, baud: 115_200 }.check().unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("510 bytes/frame") && msg.contains("15300 B/s") && msg.contains("11520"), "{msg}");
    }
}
