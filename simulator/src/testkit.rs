//! A sensor source for tests of the emulated Flock, shared by the simulator's own tests and
//! the library's tests of its start-up dialogues against it (`tests/sim_startup.rs`).

use crate::device::Sensors;
use crate::flock::transmitter_position;
use buyofu_tracker::frame::Pose;
use buyofu_tracker::tracker::flock::Hemisphere;
use buyofu_tracker::units::quat_from_euler_deg;
use glam::Vec3;

/// Fixed poses; counts the measurements taken.
pub struct Fixed {
    pub poses: Vec<Pose>,
    pub measurements: usize,
}

impl Sensors for Fixed {
    fn time_us(&self) -> u64 {
        self.measurements as u64 * 10_000
    }
    fn poses(&mut self) -> &[Pose] {
        self.measurements += 1;
        &self.poses
    }
}

/// `n` distinct poses in front of a forward transmitter, within 36 inches of it.
pub fn fixed(n: usize) -> Fixed {
    let poses = (0..n)
        .map(|i| {
            let k = i as f32;
            Pose {
                pos: transmitter_position(Hemisphere::Forward)
                    + Vec3::new(0.2 + 0.03 * k, 0.3 - 0.04 * k, 0.03 * k - 0.2),
                rot: quat_from_euler_deg(20.0 * k - 150.0, 5.0 * k - 35.0, 170.0 - 11.0 * k),
            }
        })
        .collect();
    Fixed { poses, measurements: 0 }
}
