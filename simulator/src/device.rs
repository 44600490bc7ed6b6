//! The interface between an emulated device and the simulator around it.
//!
//! The simulator owns the pty, the clock and the motion source; a [`Device`] owns the
//! protocol state (formats, group mode, stream or point, hemisphere, …) and turns host
//! bytes and sensor poses into exactly the bytes the real device would send.

use buyofu_tracker::frame::Pose;
use std::time::Duration;

/// What the device can measure right now.
pub trait Sensors {
    /// Device time since power-on in microseconds (paced by `--speed`).
    fn time_us(&self) -> u64;

    /// The pose of every sensor now, in the *world* frame of the capture volume: tracker
    /// axes (+X forward, +Y right, +Z down), metres, origin on the floor at the centre of
    /// the volume. The device places its transmitter and reports positions relative to it.
    /// In lock-step pacing (`--max`) each call advances the source by one measurement.
    fn poses(&mut self) -> &[Pose];
}

/// An emulated tracker.
pub trait Device: Send {
    /// Handles bytes written by the host (any command at any time, split anywhere);
    /// appends whatever the device answers to `out`.
    fn on_input(&mut self, bytes: &[u8], sensors: &mut dyn Sensors, out: &mut Vec<u8>);

    /// The interval (device time) between streamed frames while streaming, else `None`.
    fn stream_period(&self) -> Option<Duration>;

    /// Appends one streamed frame of records (called every `stream_period`).
    fn emit_stream(&mut self, sensors: &mut dyn Sensors, out: &mut Vec<u8>);

    /// Switches the device off and on: back to its power-on (factory) state.
    fn power_on(&mut self);

    /// The number of sensors (receivers or stations) the device reports.
    fn sensors(&self) -> usize;

    /// How many queries (Flock EXAMINE, Liberty who-am-I / station map) the device has
    /// answered. A log replay starts at the first measurement after a query: that is where
    /// every host's start-up dialogue ends and its frames begin.
    fn queries_answered(&self) -> u64 {
        0
    }
}
