//! Units and the one Euler convention of the code.
//!
//! Both trackers report Euler angles as azimuth (about Z), elevation (about Y) and roll
//! (about X), applied in that order to the moving body: intrinsic Z-Y-X. The quaternion
//! of a pose is the sensor → tracker rotation `Rz(az)·Ry(el)·Rx(roll)`; every codec converts
//! to and from that quaternion here and nowhere else, so the convention has one home.

use glam::{EulerRot, Quat};

/// Metres per inch.
pub const INCH: f32 = 0.0254;
/// Metres per centimetre.
pub const CM: f32 = 0.01;

/// Quaternion (sensor → tracker) of tracker Euler angles in radians.
pub fn quat_from_euler(azimuth: f32, elevation: f32, roll: f32) -> Quat {
    Quat::from_euler(EulerRot::ZYX, azimuth, elevation, roll)
}

/// Tracker Euler angles (azimuth, elevation, roll) in radians of a quaternion; azimuth and
/// roll in (−π, π], elevation in [−π/2, π/2].
pub fn euler_from_quat(q: Quat) -> (f32, f32, f32) {
    q.to_euler(EulerRot::ZYX)
}

/// [`quat_from_euler`] with angles in degrees.
pub fn quat_from_euler_deg(azimuth: f32, elevation: f32, roll: f32) -> Quat {
    quat_from_euler(azimuth.to_radians(), elevation.to_radians(), roll.to_radians())
}

/// [`euler_from_quat`] in degrees.
pub fn euler_deg_from_quat(q: Quat) -> [f32; 3] {
    let (a, e, r) = euler_from_quat(q);
    [a.to_degrees(), e.to_degrees(), r.to_degrees()]
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn azimuth_turns_forward_to_right() {
        // +X forward, +Y right, +Z down: a positive azimuth turns the nose to the right.
        let q = quat_from_euler_deg(90.0, 0.0, 0.0);
        assert!((q * Vec3::X - Vec3::Y).length() < 1e-6);
    }

    #[test]
    fn elevation_raises_the_nose() {
        // Z is down, so raising the nose points +X towards −Z.
        let q = quat_from_euler_deg(0.0, 90.0, 0.0);
        assert!((q * Vec3::X - Vec3::NEG_Z).length() < 1e-6);
    }

    #[test]
    fn euler_round_trip() {
        let q = quat_from_euler_deg(30.0, -20.0, 10.0);
        let [a, e, r] = euler_deg_from_quat(q);
        assert!((a - 30.0).abs() < 1e-3 && (e + 20.0).abs() < 1e-3 && (r - 10.0).abs() < 1e-3);
    }
}
