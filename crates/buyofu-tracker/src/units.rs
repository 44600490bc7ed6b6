//! Units and the one Euler convention of the code.
//!
//! Both trackers report Euler angles as azimuth (about Z), elevation (about Y) and roll
//! (about X), applied in that order to the moving body: intrinsic Z-Y-X. The quaternion
//! of a pose is the sensor → tracker rotation `Rz(az)·Ry(el)·Rx(roll)`; every codec converts
//! to and from that quaternion here and nowhere else, so the convention has one home.

use glam::{EulerRot, Mat3, Quat};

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
///
/// From the rotation matrix's elements in f64, the elevation by an arctangent: near ±90° an
/// arcsine of the sine is ill-conditioned, and glam's f32 extraction gave angles that stood
/// for a rotation several of the Flock's angle steps (0.0055°) from the quaternion. At the
/// pole itself only azimuth − roll is defined; roll is then 0.
pub fn euler_from_quat(q: Quat) -> (f32, f32, f32) {
    let q = q.as_dquat().normalize();
    let (w, x, y, z) = (q.w, q.x, q.y, q.z);
    let m00 = 1.0 - 2.0 * (y * y + z * z);
    let m10 = 2.0 * (x * y + w * z);
    let m20 = 2.0 * (x * z - w * y);
    let m21 = 2.0 * (y * z + w * x);
    let m22 = 1.0 - 2.0 * (x * x + y * y);
    let cos_el = m00.hypot(m10);
    let elevation = (-m20).atan2(cos_el);
    let (azimuth, roll) = if cos_el > 1e-12 {
        (m10.atan2(m00), m21.atan2(m22))
    } else {
        let (m01, m11) = (2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z));
        ((-m01).atan2(m11), 0.0)
    };
    (azimuth as f32, elevation as f32, roll as f32)
}

/// [`quat_from_euler`] with angles in degrees.
pub fn quat_from_euler_deg(azimuth: f32, elevation: f32, roll: f32) -> Quat {
    quat_from_euler(azimuth.to_radians(), elevation.to_radians(), roll.to_radians())
}

/// [`quat_from_euler`] from the sines and cosines `(sin, cos)` of the *half* angles.
///
/// The same arithmetic as glam's intrinsic Z-Y-X path, operation for operation (so the
/// result is bit-identical), without its run-time dispatch on the rotation order. Decoders
/// that already hold the half-angle sines (or look them up) use it directly.
#[inline]
pub fn quat_from_half_sin_cos(azimuth: (f32, f32), elevation: (f32, f32), roll: (f32, f32)) -> Quat {
    let ((si, ci), (sj, cj), (sh, ch)) = (azimuth, elevation, roll);
    let cc = ci * ch;
    let cs = ci * sh;
    let sc = si * ch;
    let ss = si * sh;
    Quat::from_xyzw(cj * cs - sj * sc, cj * ss + sj * cc, cj * sc - sj * cs, cj * cc + sj * ss)
}

/// `(sin, cos)` of half of `deg` degrees, as [`quat_from_euler_deg`] computes them.
#[inline]
pub fn half_sin_cos_deg(deg: f32) -> (f32, f32) {
    (deg.to_radians() * 0.5).sin_cos()
}

/// [`quat_from_euler_deg`], bit for bit, without the rotation-order dispatch: the fast
/// path for decoders.
#[inline]
pub fn quat_from_euler_deg_fast(azimuth: f32, elevation: f32, roll: f32) -> Quat {
    quat_from_half_sin_cos(half_sin_cos_deg(azimuth), half_sin_cos_deg(elevation), half_sin_cos_deg(roll))
}

/// [`euler_from_quat`] in degrees.
pub fn euler_deg_from_quat(q: Quat) -> [f32; 3] {
    let (a, e, r) = euler_from_quat(q);
    [a.to_degrees(), e.to_degrees(), r.to_degrees()]
}

/// The rotation a decoded quaternion stands for, normalized, when its squared length is
/// within `tolerance` of 1; `None` when it is further (or not finite): a unit quaternion
/// has one number more than a rotation needs, and that redundancy is what tells a
/// corrupted record from a true one.
pub fn rotation_of_unit_quat(q: Quat, tolerance: f32) -> Option<Quat> {
    let len2 = q.length_squared();
    if !len2.is_finite() || (len2 - 1.0).abs() > tolerance {
        return None;
    }
    Some(q / len2.sqrt())
}

/// The rotation a decoded direction cosine matrix stands for, when every element of
/// `MᵀM − I` is within `tolerance` and the determinant is positive (a rotation, not a
/// reflection); `None` otherwise. Six constraints on nine numbers: the same test as
/// [`rotation_of_unit_quat`], with more redundancy.
pub fn rotation_of_orthonormal(m: Mat3, tolerance: f32) -> Option<Quat> {
    let gram = (m.transpose() * m - Mat3::IDENTITY).to_cols_array();
    let worst = gram.iter().fold(0.0f32, |a, e| a.max(e.abs()));
    // The fold's `max` skips NaN elements: a matrix that is not finite is refused here.
    if !m.is_finite() || worst > tolerance || m.determinant() <= 0.0 {
        return None;
    }
    let q = Quat::from_mat3(&m).normalize();
    q.is_finite().then_some(q)
}

/// The largest deviation [`rotation_of_unit_quat`] (`elements` = 4) or
/// [`rotation_of_orthonormal`] (`elements` = 3, a column) can see from a true rotation
/// whose elements are each off by at most `element_error` (quantization): with `v` unit
/// and `|εᵢ| ≤ e`, `|(v + ε)·(w + ε′) − v·w| ≤ |ε| + |ε′| + |ε||ε′| ≤ 2√k·e + k·e²`.
pub fn unit_tolerance(elements: usize, element_error: f32) -> f32 {
    let k = elements as f32;
    2.0 * k.sqrt() * element_error + k * element_error * element_error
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

    /// The fast path is the reference path, bit for bit (NaN for NaN).
    fn same_bits(a: Quat, b: Quat) -> bool {
        a.to_array().iter().zip(b.to_array()).all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
    }

    #[test]
    fn fast_euler_is_bit_identical() {
        let specials = [0.0, -0.0, 90.0, -90.0, 180.0, -180.0, 179.978, 360.5, 1e30, f32::INFINITY, f32::NAN];
        for &a in &specials {
            for &e in &specials {
                for &r in &specials {
                    assert!(same_bits(quat_from_euler_deg_fast(a, e, r), quat_from_euler_deg(a, e, r)), "{a} {e} {r}");
                }
            }
        }
        let mut x = 0x1234_5678u32;
        for _ in 0..100_000 {
            let mut next = || {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                (x as f32 / u32::MAX as f32 - 0.5) * 720.0
            };
            let (a, e, r) = (next(), next(), next());
            assert!(same_bits(quat_from_euler_deg_fast(a, e, r), quat_from_euler_deg(a, e, r)), "{a} {e} {r}");
        }
    }

    #[test]
    fn rotation_checks_refuse_what_is_not_a_rotation() {
        let q = quat_from_euler_deg(30.0, 20.0, 10.0);
        let got = rotation_of_unit_quat(q * 1.004, 0.01).expect("within tolerance");
        assert!((got.length() - 1.0).abs() < 1e-6 && got.dot(q) > 0.999_999);
        assert!(rotation_of_unit_quat(q * 1.01, 0.01).is_none(), "squared length 1.0201");
        assert!(rotation_of_unit_quat(Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0), 0.01).is_none());
        let m = Mat3::from_quat(q);
        assert!(rotation_of_orthonormal(m, 1e-5).is_some_and(|r| r.dot(q).abs() > 0.999_999));
        assert!(rotation_of_orthonormal(-m, 1e-5).is_none(), "a reflection");
        let mut skew = m;
        skew.x_axis.y += 0.05;
        assert!(rotation_of_orthonormal(skew, 0.02).is_none());
        skew.x_axis.y = f32::NAN;
        assert!(rotation_of_orthonormal(skew, 0.02).is_none());
        // One step of 1/8192 on each of four elements: 4 steps on the squared length.
        assert!((unit_tolerance(4, 1.0 / 8192.0) - 4.0 / 8192.0).abs() < 1e-7);
    }

    #[test]
    fn euler_angles_stand_for_their_quaternion_near_the_poles() {
        // Elevation within a degree of 90°: the extraction is ill-conditioned there (an
        // arcsine near 1), and computed in f32 the three angles turned back into a rotation
        // 0.025° from the quaternion, 4.5 of the Flock's angle steps (a proptest of the
        // codec found it).
        let angle = |a: Quat, b: Quat| 2.0 * (a.conjugate() * b).xyz().length().atan2((a.conjugate() * b).w.abs());
        for q in [
            Quat::from_xyzw(0.46106353, 0.5361813, 0.46102273, -0.536086).normalize(),
            quat_from_euler_deg(40.0, 89.7, -25.0),
            quat_from_euler_deg(-120.0, -89.95, 60.0),
            quat_from_euler_deg(75.0, 90.0, 0.0),
            quat_from_euler_deg(30.0, -20.0, 10.0),
        ] {
            let (a, e, r) = euler_from_quat(q);
            let back = quat_from_euler(a, e, r);
            assert!(angle(q, back) < 1e-5, "{q:?}: {} rad", angle(q, back));
        }
    }

    #[test]
    fn euler_round_trip() {
        let q = quat_from_euler_deg(30.0, -20.0, 10.0);
        let [a, e, r] = euler_deg_from_quat(q);
        assert!((a - 30.0).abs() < 1e-3 && (e + 20.0).abs() < 1e-3 && (r - 10.0).abs() < 1e-3);
    }
}
