//! What the pipeline thread measures about itself for `status`: the frame rate over the
//! last second (published to [`Shared`] so that readers never ask the thread), frames seen,
//! whether the device is connected, the last fault, and the uptime.

use super::event::Shared;
use std::sync::atomic::Ordering;
use std::time::Instant;

#[derive(Debug)]
pub struct Meter {
    /// Start of the rate window (monotonic ns) and frames in it.
    window: (u64, u64),
    pub frames_seen: u64,
    pub connected: bool,
    pub last_error: Option<String>,
    started: Instant,
}

impl Default for Meter {
    fn default() -> Self {
        Meter { window: (0, 0), frames_seen: 0, connected: false, last_error: None, started: Instant::now() }
    }
}

impl Meter {
    /// A frame received at monotonic `ns`: counted, and the rate of the last whole second
    /// published when a second has passed.
    pub fn frame(&mut self, ns: u64, shared: &Shared) {
        self.frames_seen += 1;
        let (start, n) = self.window;
        if start == 0 || ns < start {
            self.window = (ns, 0);
        } else if ns - start >= 1_000_000_000 {
            let rate = n as f64 / ((ns - start) as f64 / 1e9);
            shared.rate_milli.store((rate * 1000.0).round() as u64, Ordering::Relaxed);
            self.window = (ns, 0);
        }
        self.window.1 += 1;
        shared.last_frame_ns.store(ns, Ordering::Relaxed);
    }

    /// Logs a fault and keeps it for `status`.
    pub fn fault(&mut self, what: &str, e: impl std::fmt::Display) {
        let msg = format!("{what}: {e}");
        tracing::error!("{msg}");
        self.last_error = Some(msg);
    }

    pub fn uptime_s(&self) -> u64 {
        self.started.elapsed().as_secs()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::monotonic_ns;

    #[test]
    fn the_rate_is_that_of_the_last_whole_second() {
        let shared = Shared::default();
        let mut m = Meter::default();
        assert_eq!(shared.frame_rate(), 0.0, "no frame yet");
        // 30 fps for 2.5 s, ending now.
        let now = monotonic_ns();
        let start = now - 2_500_000_000;
        for k in 0..=75u64 {
            m.frame(start + k * 1_000_000_000 / 30, &shared);
        }
        assert_eq!(m.frames_seen, 76);
        assert!((shared.frame_rate() - 30.0).abs() < 0.1, "{}", shared.frame_rate());
    }

    #[test]
    fn a_stream_that_stopped_reads_zero() {
        let shared = Shared::default();
        let mut m = Meter::default();
        let old = monotonic_ns() - 10_000_000_000;
        for k in 0..40u64 {
            m.frame(old + k * 33_333_333, &shared);
        }
        assert_eq!(shared.frame_rate(), 0.0, "the last frame came 8 s ago");
    }

    #[test]
    fn faults_are_kept_for_status() {
        let mut m = Meter::default();
        m.fault("take 3: storing a frame", "disk full");
        assert_eq!(m.last_error.as_deref(), Some("take 3: storing a frame: disk full"));
    }
}
