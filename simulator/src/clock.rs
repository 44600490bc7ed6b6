//! Device time: paced by the wall clock (optionally faster), or in lock step with the
//! reader (`--max`), where every measurement advances time by one device period.

use std::time::{Duration, Instant};

#[derive(Clone, Debug)]
pub enum Clock {
    /// Device time = wall time since start × speed.
    Timed { start: Instant, speed: f64 },
    /// Device time advances one period per frame the device sends: a measurement period
    /// per poll, the report period per streamed frame.
    Lockstep { now_us: u64 },
}

impl Clock {
    pub fn timed(speed: f64) -> Clock {
        Clock::Timed { start: Instant::now(), speed: speed.max(1e-6) }
    }

    /// Lock step, starting at zero.
    pub fn lockstep() -> Clock {
        Clock::Lockstep { now_us: 0 }
    }

    /// Device time since power-on, microseconds.
    pub fn now_us(&self) -> u64 {
        match self {
            Clock::Timed { start, speed } => (start.elapsed().as_secs_f64() * speed * 1e6) as u64,
            Clock::Lockstep { now_us, .. } => *now_us,
        }
    }

    /// Called after the device sent a frame: lock step moves on by `period`.
    pub fn advance(&mut self, period: Duration) {
        if let Clock::Lockstep { now_us } = self {
            *now_us += period.as_micros() as u64;
        }
    }

    /// In lock step a streamed frame is due whenever the reader can take it.
    pub fn is_lockstep(&self) -> bool {
        matches!(self, Clock::Lockstep { .. })
    }

    /// Wall time until device time reaches `device_us` (zero when past or lock step).
    pub fn wall_until(&self, device_us: u64) -> Duration {
        match self {
            Clock::Timed { speed, .. } => {
                let now = self.now_us();
                Duration::from_secs_f64(device_us.saturating_sub(now) as f64 / 1e6 / speed)
            }
            Clock::Lockstep { .. } => Duration::ZERO,
        }
    }

    /// Scales a device-time duration to wall time.
    pub fn to_wall(&self, d: Duration) -> Duration {
        match self {
            Clock::Timed { speed, .. } => d.div_f64(*speed),
            Clock::Lockstep { .. } => Duration::ZERO,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lockstep_advances_per_measurement() {
        let mut c = Clock::lockstep();
        assert_eq!(c.now_us(), 0);
        c.advance(Duration::from_millis(10));
        c.advance(Duration::from_millis(10));
        assert_eq!(c.now_us(), 20_000);
        assert_eq!(c.wall_until(1_000_000), Duration::ZERO);
    }

    #[test]
    fn timed_runs_faster_with_speed() {
        let c = Clock::timed(1000.0);
        std::thread::sleep(Duration::from_millis(5));
        assert!(c.now_us() >= 5_000_000);
    }
}
