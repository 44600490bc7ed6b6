//! A sensor source for tests of the emulated Flock, shared by the simulator's own tests and
//! the library's tests of its start-up dialogues against it (`tests/sim_startup.rs`).

use crate::device::Sensors;
use crate::flock::transmitter_position;
use buyofu_tracker::frame::{Frame, Pose};
use buyofu_tracker::tracker::flock::{Format, Hemisphere};
use buyofu_tracker::units::{quat_from_euler_deg, INCH};
use glam::{Quat, Vec3};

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

/// The angle between two orientations, radians.
pub fn rotation_angle(a: Quat, b: Quat) -> f32 {
    let d = a.conjugate() * b;
    2.0 * Vec3::new(d.x, d.y, d.z).length().atan2(d.w.abs())
}

/// What a receiver at `world` should report, computed from the placement alone.
pub fn expected(world: &Pose, h: Hemisphere) -> Pose {
    Pose { pos: world.pos - transmitter_position(h), rot: world.rot }
}

/// Asserts that a decoded frame reports `s`'s poses within one position step and 1.5 mrad.
pub fn check_frame(frame: &Frame, s: &Fixed, format: Format, full_scale_in: f32) {
    let lsb_m = 4.0 * full_scale_in / 32768.0 * INCH;
    for (i, got) in frame.samples().iter().enumerate() {
        assert!(got.valid, "sensor {i}");
        let want = expected(&s.poses[i], Hemisphere::Forward);
        if format.has_position() {
            assert!((got.pose.pos - want.pos).abs().max_element() <= lsb_m, "{format:?} sensor {i} position");
        } else {
            assert_eq!(got.pose.pos, Vec3::ZERO);
        }
        if format != Format::Position {
            assert!(rotation_angle(got.pose.rot, want.rot) < 1.5e-3, "{format:?} sensor {i} orientation");
        }
    }
}
