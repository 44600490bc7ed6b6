//! Travel: where the body goes during a motion, beside the paper's keys.
//!
//! Every key site is standardized relative to the body (the waist, or its heading and the
//! floor point below it), so the keys cannot tell a walk forward from a walk backward, a
//! step to the left from one to the right, or a turn from standing: the body's own path is
//! gone. Travel keeps it, from the same standardized frames ([`StdFrame::root`], so it is
//! re-computed from the stored raw frames like the keys): at `n` points over the motion,
//! as the keys sample it, the root's velocity between consecutive points in the body's mean
//! heading over the motion (forward and left, metres per second of the standard model, so
//! that a step is a step whatever the actor's size), and the heading's change since the
//! start. Speed is not normalized away (the keys are): a run is a fast walk only by its speed.
//!
//! Why the mean heading and not the first frame's: the waist turns with every stride (10–20°
//! either way in a walk), so one frame's heading puts a stride's sway into the direction of
//! travel, and a walk that drifts 20° to the side of where the body faces looked like one
//! that goes straight. The mean over the motion's frames averages the sway out.
//!
//! [`StdFrame::root`]: crate::standardize::StdFrame::root

use crate::key::{nearest_valid, point_frame};
use crate::standardize::StdSample;
use std::f32::consts::{PI, TAU};

/// A motion's travel: `n − 1` forward and `n − 1` left velocities (m/s, in the mean
/// heading), then `n − 1` heading changes (radians in `(−π, π]`), one per interval between
/// sample points.
#[derive(Clone, Debug, PartialEq)]
pub struct Travel(Box<[f32]>);

/// Where a root sample faces, on the floor (its rotation's +X, the vertical dropped).
fn facing(s: &StdSample) -> glam::Vec2 {
    (s.rot * glam::Vec3::X).truncate()
}

/// The heading (about +Z) of a root sample's rotation.
fn heading(s: &StdSample) -> f32 {
    let f = facing(s);
    f.y.atan2(f.x)
}

/// The circular mean of the valid roots' headings over frames `a..=b`; None when no root
/// is valid or they cancel.
fn mean_heading(get: impl Fn(u64) -> StdSample, a: u64, b: u64) -> Option<f32> {
    let sum: glam::Vec2 = (a..=b).map(&get).filter(|s| s.valid).map(|s| facing(&s).normalize_or_zero()).sum();
    (sum.length() > 1e-6).then(|| sum.y.atan2(sum.x))
}

/// `a` wrapped into `(−π, π]`.
fn wrap(a: f32) -> f32 {
    let w = a.rem_euclid(TAU);
    if w > PI {
        w - TAU
    } else {
        w
    }
}

impl Travel {
    /// The travel over frames `a..=b` at `n` points (`n ≥ 2`), `get(i)` giving frame `i`'s
    /// root sample; an invalid root is bridged from the nearest valid frame. The mean heading
    /// is over every valid frame (the first frame's heading if they cancel). None when no
    /// frame of the range has a valid root, or the range is a single frame.
    pub fn of(get: impl Fn(u64) -> StdSample, a: u64, b: u64, n: usize, fps: f32) -> Option<Travel> {
        if b <= a || n < 2 || fps.is_nan() || fps <= 0.0 {
            return None;
        }
        let near = |i: u64| nearest_valid(&get, i, a, b);
        let first = near(a)?;
        let yaw0 = heading(&first);
        let (s0, c0) = mean_heading(&get, a, b).unwrap_or(yaw0).sin_cos();
        let mut out = vec![0.0f32; 3 * (n - 1)];
        let mut prev = (a, first);
        for k in 1..n {
            let t = point_frame(a, b, n, k);
            let s = near(t)?;
            let d = s.pos - prev.1.pos;
            let dt = (t.saturating_sub(prev.0)).max(1) as f32 / fps;
            out[k - 1] = (d.x * c0 + d.y * s0) / dt;
            out[n - 1 + k - 1] = (-d.x * s0 + d.y * c0) / dt;
            out[2 * (n - 1) + k - 1] = wrap(heading(&s) - yaw0);
            prev = (t, s);
        }
        Some(Travel(out.into_boxed_slice()))
    }

    /// The values, in the order of [`Travel`].
    pub fn values(&self) -> &[f32] {
        &self.0
    }

    /// The mean difference of two travels of the same `n` (velocities in m/s, heading
    /// changes in radians along the circle: a quarter turn weighs as 1.6 m/s); None when
    /// their lengths differ.
    pub fn distance(&self, other: &Travel) -> Option<f32> {
        if self.0.len() != other.0.len() || self.0.is_empty() {
            return None;
        }
        let third = self.0.len() / 3;
        let sum: f32 = self
            .0
            .iter()
            .zip(other.0.iter())
            .enumerate()
            .map(|(i, (x, y))| if i >= 2 * third { wrap(x - y).abs() } else { (x - y).abs() })
            .sum();
        Some(sum / self.0.len() as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Quat, Vec3};
    use proptest::prelude::*;

    /// A root walking at `v` (m/s, world) from `start`, facing `yaw`, turning `turn` rad/s.
    fn walk(start: Vec3, yaw: f32, v: Vec3, turn: f32, frames: u64) -> Vec<StdSample> {
        (0..frames)
            .map(|i| {
                let t = i as f32 / 30.0;
                StdSample { pos: start + v * t, rot: Quat::from_rotation_z(yaw + turn * t), valid: true }
            })
            .collect()
    }

    fn travel(s: &[StdSample], n: usize) -> Travel {
        Travel::of(|i| s[i as usize], 0, s.len() as u64 - 1, n, 30.0).unwrap()
    }

    #[test]
    fn forward_back_left_and_right_differ_and_are_measured_in_the_mean_heading() {
        let yaw = 1.1f32;
        let (fwd, left) = (Vec3::new(yaw.cos(), yaw.sin(), 0.0), Vec3::new(-yaw.sin(), yaw.cos(), 0.0));
        let t = travel(&walk(Vec3::new(3.0, -2.0, 0.9), yaw, fwd * 1.5, 0.0, 91), 4);
        for k in 0..3 {
            assert!((t.values()[k] - 1.5).abs() < 1e-3, "{:?}", t.values());
            assert!(t.values()[3 + k].abs() < 1e-3);
            assert!(t.values()[6 + k].abs() < 1e-4);
        }
        let back = travel(&walk(Vec3::ZERO, yaw, -fwd * 1.5, 0.0, 91), 4);
        let side = travel(&walk(Vec3::ZERO, yaw, left * 1.5, 0.0, 91), 4);
        assert!((t.distance(&back).unwrap() - 1.0).abs() < 1e-3, "3 of 9 values differ by 3 m/s");
        assert!((side.values()[3] - 1.5).abs() < 1e-3);
        assert!(t.distance(&side).unwrap() > 0.9);
    }

    #[test]
    fn a_strides_sway_is_not_a_direction_but_a_drift_is() {
        // Walking along +x at 1.2 m/s for 3 s, the waist swaying ±0.3 rad once a second,
        // starting at any phase of the sway, with the body facing `off` away from the path.
        let swaying = |phase: f32, off: f32| -> Vec<StdSample> {
            (0..91)
                .map(|i| {
                    let t = i as f32 / 30.0;
                    let yaw = off + 0.3 * (TAU * t + phase).sin();
                    StdSample { pos: Vec3::X * 1.2 * t, rot: Quat::from_rotation_z(yaw), valid: true }
                })
                .collect()
        };
        for phase in [0.0, 1.0, PI / 2.0, 4.0] {
            let t = travel(&swaying(phase, 0.0), 4);
            for k in 0..3 {
                assert!((t.values()[k] - 1.2).abs() < 0.02, "phase {phase}: {:?}", t.values());
                assert!(t.values()[3 + k].abs() < 0.02, "phase {phase}: {:?}", t.values());
            }
            // Facing 20° to the left of the path, the path goes to the right.
            let drift = travel(&swaying(phase, 0.35), 4);
            for k in 0..3 {
                assert!((drift.values()[3 + k] + 1.2 * 0.35f32.sin()).abs() < 0.02, "{:?}", drift.values());
            }
        }
    }

    #[test]
    fn a_turn_is_the_heading_change_and_wraps() {
        // Half a turn a second for three seconds: +π/2 after 1 s, then across ±π.
        let t = travel(&walk(Vec3::ZERO, 3.0, Vec3::ZERO, PI / 2.0, 91), 4);
        let h = &t.values()[6..];
        assert!((h[0] - PI / 2.0).abs() < 1e-3 && (h[1].abs() - PI).abs() < 1e-3 && (h[2] + PI / 2.0).abs() < 1e-3);
        let still = travel(&walk(Vec3::ZERO, 3.0, Vec3::ZERO, 0.0, 91), 4);
        // Headings compare along the circle: π/2, π and 3π/2 are π/2, π and π/2 from 0.
        assert!((t.distance(&still).unwrap() - 2.0 * PI / 9.0).abs() < 1e-3);
    }

    #[test]
    fn invalid_roots_are_bridged_and_none_valid_is_none() {
        let mut s = walk(Vec3::ZERO, 0.0, Vec3::X, 0.0, 31);
        let whole = travel(&s, 3);
        s[15].valid = false;
        let bridged = travel(&s, 3);
        assert!(bridged.distance(&whole).unwrap() < 0.1);
        s.iter_mut().for_each(|x| x.valid = false);
        assert!(Travel::of(|i| s[i as usize], 0, 30, 3, 30.0).is_none());
        assert!(Travel::of(|i| s[i as usize], 5, 5, 3, 30.0).is_none());
    }

    proptest! {
        #[test]
        fn travel_ignores_where_the_motion_starts_and_which_way_it_faces(
            x in -5.0f32..5.0, y in -5.0f32..5.0, yaw in -3.1f32..3.1, speed in 0.0f32..4.0, dir in -3.1f32..3.1,
            turn in -1.0f32..1.0, n in 2usize..12,
        ) {
            // The same motion (velocity `dir` off the heading) placed and faced elsewhere.
            let here = walk(Vec3::ZERO, 0.0, Vec3::new(dir.cos(), dir.sin(), 0.0) * speed, turn, 61);
            let v = Vec3::new((yaw + dir).cos(), (yaw + dir).sin(), 0.0) * speed;
            let there = walk(Vec3::new(x, y, 0.0), yaw, v, turn, 61);
            let d = travel(&here, n).distance(&travel(&there, n)).unwrap();
            prop_assert!(d < 1e-3, "{d}");
        }
    }
}
