//! Sensor noise for the simulator: Gaussian position jitter and small random rotations.

use crate::frame::Pose;
use glam::{Quat, Vec3};
use rand::Rng;

/// One standard normal pair by the Box–Muller transform (rand 0.8 has no normal
/// distribution without `rand_distr`).
fn normal_pair<R: Rng + ?Sized>(rng: &mut R) -> (f32, f32) {
    // 1 − u lies in (0, 1], so the logarithm is finite.
    let u: f32 = 1.0 - rng.gen::<f32>();
    let v: f32 = rng.gen::<f32>();
    let r = (-2.0 * u.ln()).sqrt();
    let (s, c) = (std::f32::consts::TAU * v).sin_cos();
    (r * c, r * s)
}

fn normal3<R: Rng + ?Sized>(rng: &mut R) -> Vec3 {
    let (a, b) = normal_pair(rng);
    let (c, _) = normal_pair(rng);
    Vec3::new(a, b, c)
}

/// Adds noise to every pose: each position axis gets N(0, `pos_sigma_m`²); each
/// orientation is turned by a rotation vector (sensor frame) with N(0, `rot_sigma_rad`²)
/// per axis. Deterministic for a given `rng` state; a zero sigma leaves that part exact
/// and draws nothing for it.
pub fn add_noise<R: Rng + ?Sized>(poses: &mut [Pose], rng: &mut R, pos_sigma_m: f32, rot_sigma_rad: f32) {
    let pos_sigma = if pos_sigma_m.is_finite() { pos_sigma_m.max(0.0) } else { 0.0 };
    let rot_sigma = if rot_sigma_rad.is_finite() { rot_sigma_rad.max(0.0) } else { 0.0 };
    for p in poses {
        if pos_sigma > 0.0 {
            p.pos += normal3(rng) * pos_sigma;
        }
        if rot_sigma > 0.0 {
            p.rot = (p.rot * Quat::from_scaled_axis(normal3(rng) * rot_sigma)).normalize();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::SmallRng;
    use rand::SeedableRng;

    #[test]
    fn noise_has_the_asked_spread_and_is_reproducible() {
        let mut poses = vec![Pose::IDENTITY; 20_000];
        add_noise(&mut poses, &mut SmallRng::seed_from_u64(1), 0.01, 0.02);
        let var = poses.iter().map(|p| p.pos.x * p.pos.x).sum::<f32>() / poses.len() as f32;
        assert!((var.sqrt() - 0.01).abs() < 0.0005, "sigma {}", var.sqrt());
        let angle = poses.iter().map(|p| p.rot.angle_between(Quat::IDENTITY)).sum::<f32>() / poses.len() as f32;
        // Mean of a 3-D Gaussian vector's length: σ·√(8/π).
        assert!((angle - 0.02 * (8.0 / std::f32::consts::PI).sqrt()).abs() < 0.002, "angle {angle}");
        let mut again = vec![Pose::IDENTITY; 20_000];
        add_noise(&mut again, &mut SmallRng::seed_from_u64(1), 0.01, 0.02);
        assert_eq!(poses, again);
        let mut exact = vec![Pose::IDENTITY; 3];
        add_noise(&mut exact, &mut SmallRng::seed_from_u64(1), 0.0, 0.0);
        assert!(exact.iter().all(|p| *p == Pose::IDENTITY));
    }
}
