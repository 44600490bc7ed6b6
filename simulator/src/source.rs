//! Motion sources: what the emulated sensors measure.

use buyofu::frame::Pose;

/// Sensor poses as a function of device time. Poses are in the world frame of the capture
/// volume (tracker axes, metres, origin on the floor at the volume's centre), one per
/// site in the default sensor order.
pub trait Source: Send {
    /// Sites the source produces (15 for a body).
    fn sensors(&self) -> usize;

    /// Length of one pass in seconds; the simulator loops it.
    fn duration(&self) -> f64;

    /// The poses at `t` seconds into the pass (`out.len()` ≥ `sensors()`). No allocation.
    fn sample(&mut self, t: f64, out: &mut [Pose]);
}
