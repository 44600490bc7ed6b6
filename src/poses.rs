//! Poses: the key sites' standardized samples themselves, an alternative to comparing keys.
//!
//! A key quantizes each site's position to `m` levels per axis and its orientation to `m`
//! levels of each Euler angle (method step 5). Both lose what tells close techniques apart:
//! a level step is a fifth to a ninth of a part's reach, and Euler angles jump near their
//! poles (a forearm pointing straight down turns its roll and azimuth into noise). For the
//! range search ([`crate::search::ranges`]) a window can instead be compared by *poses*: at
//! the key's `n` points, every representative site's standardized position (metres of the
//! standard model) and orientation (a unit quaternion), as the keys sample them; two poses
//! differ by the mean absolute position difference per axis plus `rotation` × the angle
//! between the orientations (radians, which has no poles). Like travel they come from the
//! standardized frames, so they are computed again from the stored raw frames whenever
//! asked and `rekey` has nothing to store; the paper's keys stay what the index stores and
//! what its modes compare.

use crate::key::nearest_valid;
use crate::site::Site;
use crate::standardize::StdSample;
use glam::{Quat, Vec3};

/// What the range search compares a window with a teacher by.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Compare {
    /// The paper's keys: the mean level difference (the default).
    #[default]
    Keys,
    /// The key sites' samples unquantized ([`Poses`]).
    Poses,
}

impl Compare {
    pub fn name(self) -> &'static str {
        match self {
            Compare::Keys => "keys",
            Compare::Poses => "poses",
        }
    }
}

impl std::str::FromStr for Compare {
    type Err = String;
    fn from_str(s: &str) -> Result<Compare, String> {
        match s {
            "keys" => Ok(Compare::Keys),
            "poses" => Ok(Compare::Poses),
            _ => Err(format!("'{s}': keys or poses")),
        }
    }
}

impl std::fmt::Display for Compare {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A motion's poses: `n` samples per site, sites in the order given, each sample's position
/// and orientation.
#[derive(Clone, Debug, PartialEq)]
pub struct Poses(Box<[(Vec3, Quat)]>);

impl Poses {
    /// The poses of `sites` over frames `a..=b` at `n` points (`n ≥ 2`), `get(i, site)`
    /// giving frame `i`'s sample of `site`; an invalid sample is bridged from the nearest
    /// valid frame, as the keys bridge it. None when a site has no valid sample in the range,
    /// or the range is a single frame.
    pub fn of(
        get: impl Fn(u64, Site) -> StdSample,
        a: u64,
        b: u64,
        sites: impl IntoIterator<Item = Site>,
        n: usize,
    ) -> Option<Poses> {
        if b <= a || n < 2 {
            return None;
        }
        let at = |k: usize| a + ((k as f64 * (b - a) as f64 / (n - 1) as f64).round() as u64);
        let mut out = Vec::new();
        for site in sites {
            for k in 0..n {
                let s = nearest_valid(|i| get(i, site), at(k), a, b)?;
                out.push((s.pos, s.rot));
            }
        }
        Some(Poses(out.into_boxed_slice()))
    }

    /// Poses of samples already taken (position, orientation), in the layout of
    /// [`Poses::of`].
    pub fn new(samples: Vec<(Vec3, Quat)>) -> Poses {
        Poses(samples.into_boxed_slice())
    }

    /// Samples held.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The mean difference of two poses of the same layout: per sample, the mean absolute
    /// position difference of the three axes (metres) plus `rotation` × the angle between the
    /// orientations (radians); None when their lengths differ or they are empty.
    pub fn distance(&self, other: &Poses, rotation: f32) -> Option<f32> {
        self.distance_within(other, rotation, f32::INFINITY)
    }

    /// [`Poses::distance`], or None as soon as the mean is certain to exceed `bound` (every
    /// term is ≥ 0, so a partial sum over the bound can no longer come back under it).
    pub fn distance_within(&self, other: &Poses, rotation: f32, bound: f32) -> Option<f32> {
        if self.0.len() != other.0.len() || self.0.is_empty() {
            return None;
        }
        let len = self.0.len() as f32;
        let limit = bound * len;
        let mut sum = 0.0f32;
        for (x, y) in self.0.chunks(16).zip(other.0.chunks(16)) {
            sum += x.iter().zip(y).map(|(a, b)| sample_distance(a, b, rotation)).sum::<f32>();
            if sum > limit {
                return None;
            }
        }
        Some(sum / len)
    }
}

fn sample_distance((p, q): &(Vec3, Quat), (r, s): &(Vec3, Quat), rotation: f32) -> f32 {
    let d = (*p - *r).abs();
    let rot = if rotation > 0.0 { rotation * q.angle_between(*s) } else { 0.0 };
    (d.x + d.y + d.z) / 3.0 + rot
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample(pos: Vec3, rot: Quat) -> StdSample {
        StdSample { pos, rot, valid: true }
    }

    /// A hand moving along +X at 1 m/s and turning about Z at 1 rad/s, the foot still.
    fn motion(frames: u64) -> Vec<[StdSample; 2]> {
        (0..frames)
            .map(|i| {
                let t = i as f32 / 30.0;
                [sample(Vec3::new(t, 0.0, 1.0), Quat::from_rotation_z(t)), sample(Vec3::ZERO, Quat::IDENTITY)]
            })
            .collect()
    }

    fn poses_of(m: &[[StdSample; 2]], n: usize) -> Poses {
        let get = |i: u64, s: Site| m[i as usize][usize::from(s == Site::RightFoot)];
        Poses::of(get, 0, m.len() as u64 - 1, [Site::RightHand, Site::RightFoot], n).unwrap()
    }

    #[test]
    fn distances_are_metres_per_axis_and_weighted_radians() {
        let m = motion(31);
        let a = poses_of(&m, 4);
        assert_eq!(a.len(), 8);
        let moved: Vec<[StdSample; 2]> =
            m.iter().map(|[h, f]| [sample(h.pos + Vec3::new(0.3, 0.0, 0.0), h.rot), *f]).collect();
        // The hand's 4 samples are 0.1 m off per axis on average, the foot's 4 not at all.
        assert!((a.distance(&poses_of(&moved, 4), 1.0).unwrap() - 0.05).abs() < 1e-5);
        let turned: Vec<[StdSample; 2]> =
            m.iter().map(|[h, f]| [sample(h.pos, h.rot * Quat::from_rotation_x(0.4)), *f]).collect();
        let b = poses_of(&turned, 4);
        assert!((a.distance(&b, 1.0).unwrap() - 0.2).abs() < 1e-4);
        assert!((a.distance(&b, 0.5).unwrap() - 0.1).abs() < 1e-4);
        assert_eq!(a.distance(&b, 0.0), Some(0.0));
        assert_eq!(a.distance(&poses_of(&m, 5), 1.0), None, "different layouts");
    }

    #[test]
    fn invalid_samples_are_bridged_and_none_valid_is_none() {
        let mut m = motion(31);
        let whole = poses_of(&m, 3);
        m[15][0].valid = false;
        assert!(poses_of(&m, 3).distance(&whole, 1.0).unwrap() < 0.01);
        m.iter_mut().for_each(|f| f[1].valid = false);
        let get = |i: u64, s: Site| m[i as usize][usize::from(s == Site::RightFoot)];
        assert!(Poses::of(get, 0, 30, [Site::RightHand, Site::RightFoot], 3).is_none());
        assert!(Poses::of(get, 4, 4, [Site::RightHand], 3).is_none());
    }

    proptest! {
        #[test]
        fn within_a_bound_is_the_distance_or_none_above_it(
            xs in proptest::collection::vec((-2.0f32..2.0, -3.0f32..3.0), 1..40),
            ys in proptest::collection::vec((-2.0f32..2.0, -3.0f32..3.0), 1..40),
            rotation in 0.0f32..2.0, bound in 0.0f32..3.0,
        ) {
            let len = xs.len().min(ys.len());
            let p = |v: &[(f32, f32)]| Poses(v[..len].iter().map(|&(x, a)| (Vec3::splat(x), Quat::from_rotation_y(a))).collect());
            let (a, b) = (p(&xs), p(&ys));
            let d = a.distance(&b, rotation).unwrap();
            prop_assert!(d >= 0.0);
            prop_assert!((d - b.distance(&a, rotation).unwrap()).abs() < 1e-4, "symmetric");
            match a.distance_within(&b, rotation, bound) {
                Some(w) => prop_assert!((w - d).abs() < 1e-5),
                None => prop_assert!(d > bound - 1e-5),
            }
        }
    }
}
