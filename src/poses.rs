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

use crate::key::{nearest_valid, point_frame, MAX_N};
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

/// A motion's poses: `n` samples per site, sites in the order given, each sample's position
/// and orientation.
#[derive(Clone, Debug, PartialEq)]
pub struct Poses {
    n: usize,
    samples: Box<[(Vec3, Quat)]>,
}

/// How two poses are compared: what a radian weighs beside a metre, and how far in sample
/// points one motion may run ahead of the other.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseMetric {
    pub rotation: f32,
    /// 0: sample point k with sample point k only; w: k with any of k − w ..= k + w, along
    /// one monotone alignment of the whole motions (dynamic time warping in a band).
    pub warp: usize,
}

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
        if b <= a || !(2..=MAX_N).contains(&n) {
            return None;
        }
        let mut out = Vec::new();
        for site in sites {
            for k in 0..n {
                let s = nearest_valid(|i| get(i, site), point_frame(a, b, n, k), a, b)?;
                out.push((s.pos, s.rot));
            }
        }
        Some(Poses { n, samples: out.into_boxed_slice() })
    }

    /// Poses of samples already taken (position, orientation), `n` per site, in the layout
    /// of [`Poses::of`]. None when `n` is 0, over [`MAX_N`] or does not divide the samples.
    pub fn new(n: usize, samples: Vec<(Vec3, Quat)>) -> Option<Poses> {
        let fits = (1..=MAX_N).contains(&n) && samples.len() % n == 0;
        fits.then(|| Poses { n, samples: samples.into_boxed_slice() })
    }

    /// Samples held.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The difference of two poses of the same layout: the mean, along the best alignment
    /// `metric.warp` allows, of the difference at two sample points (per site, the mean
    /// absolute position difference of the three axes in metres plus `rotation` × the angle
    /// between the orientations in radians; averaged over the sites). Without warping it is
    /// the mean over every site and sample point. None when the layouts differ or are empty.
    pub fn distance(&self, other: &Poses, metric: PoseMetric) -> Option<f32> {
        self.distance_within(other, metric, f32::INFINITY)
    }

    /// [`Poses::distance`], or None as soon as it is certain to exceed `bound` (every cost is
    /// ≥ 0 and every alignment passes through every row, so a row whose least sum is over
    /// the bound can no longer come back under it).
    pub fn distance_within(&self, other: &Poses, metric: PoseMetric, bound: f32) -> Option<f32> {
        if self.n != other.n || self.samples.len() != other.samples.len() || self.samples.is_empty() {
            return None;
        }
        let n = self.n;
        let sites = self.samples.len() / n;
        let cost = |k: usize, l: usize| {
            let sum: f32 = (0..sites)
                .map(|s| sample_distance(&self.samples[s * n + k], &other.samples[s * n + l], metric.rotation))
                .sum();
            sum / sites as f32
        };
        // Symmetric steps (a diagonal step counts twice), normalized by 2n: the plain mean
        // when the alignment is the diagonal, never more than it.
        let limit = bound * 2.0 * n as f32;
        let w = metric.warp.min(n - 1);
        // Two rows on the stack: no allocation per comparison (n ≤ MAX_N by construction).
        let (mut prev_buf, mut row_buf) = ([f32::INFINITY; MAX_N], [f32::INFINITY; MAX_N]);
        let (mut prev, mut row) = (&mut prev_buf[..n], &mut row_buf[..n]);
        for k in 0..n {
            row.fill(f32::INFINITY);
            for l in k.saturating_sub(w)..=(k + w).min(n - 1) {
                let c = cost(k, l);
                row[l] = if k == 0 && l == 0 {
                    2.0 * c
                } else {
                    let diag = if k > 0 && l > 0 { prev[l - 1] + 2.0 * c } else { f32::INFINITY };
                    let up = if k > 0 { prev[l] + c } else { f32::INFINITY };
                    let left = if l > 0 { row[l - 1] + c } else { f32::INFINITY };
                    diag.min(up).min(left)
                };
            }
            if row.iter().copied().fold(f32::INFINITY, f32::min) > limit {
                return None;
            }
            std::mem::swap(&mut prev, &mut row);
        }
        Some(prev[n - 1] / (2.0 * n as f32))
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

    fn metric(rotation: f32) -> PoseMetric {
        PoseMetric { rotation, warp: 0 }
    }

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
        assert!((a.distance(&poses_of(&moved, 4), metric(1.0)).unwrap() - 0.05).abs() < 1e-5);
        let turned: Vec<[StdSample; 2]> =
            m.iter().map(|[h, f]| [sample(h.pos, h.rot * Quat::from_rotation_x(0.4)), *f]).collect();
        let b = poses_of(&turned, 4);
        assert!((a.distance(&b, metric(1.0)).unwrap() - 0.2).abs() < 1e-4);
        assert!((a.distance(&b, metric(0.5)).unwrap() - 0.1).abs() < 1e-4);
        assert_eq!(a.distance(&b, metric(0.0)), Some(0.0));
        assert_eq!(a.distance(&poses_of(&m, 5), metric(1.0)), None, "different layouts");
    }

    #[test]
    fn invalid_samples_are_bridged_and_none_valid_is_none() {
        let mut m = motion(31);
        let whole = poses_of(&m, 3);
        m[15][0].valid = false;
        assert!(poses_of(&m, 3).distance(&whole, metric(1.0)).unwrap() < 0.01);
        m.iter_mut().for_each(|f| f[1].valid = false);
        let get = |i: u64, s: Site| m[i as usize][usize::from(s == Site::RightFoot)];
        assert!(Poses::of(get, 0, 30, [Site::RightHand, Site::RightFoot], 3).is_none());
        assert!(Poses::of(get, 4, 4, [Site::RightHand], 3).is_none());
    }

    #[test]
    fn a_key_s_most_sample_points_compare_and_more_are_refused() {
        let still = |n: usize| Poses::new(n, vec![(Vec3::ZERO, Quat::IDENTITY); n]);
        let most = still(MAX_N).unwrap();
        let warp = PoseMetric { rotation: 1.0, warp: 2 };
        assert_eq!(most.distance(&most, warp), Some(0.0));
        assert!(still(MAX_N + 1).is_none());
        let m = motion(200);
        let get = |i: u64, s: Site| m[i as usize][usize::from(s == Site::RightFoot)];
        assert!(Poses::of(get, 0, 199, [Site::RightHand], MAX_N + 1).is_none());
    }

    #[test]
    fn warping_matches_a_motion_that_runs_ahead() {
        // A hand rising 0..1 m over 9 sample points, and the same rise a point earlier (the
        // first sample held): unwarped every point but the first is off, warped one is not.
        let rise = |shift: usize| {
            let z = |k: usize| (k + shift).min(8) as f32 / 8.0;
            Poses::new(9, (0..9).map(|k| (Vec3::new(0.0, 0.0, z(k)), Quat::IDENTITY)).collect()).unwrap()
        };
        let (a, b) = (rise(0), rise(1));
        let plain = a.distance(&b, metric(1.0)).unwrap();
        let warped = a.distance(&b, PoseMetric { rotation: 1.0, warp: 1 }).unwrap();
        assert!((plain - 8.0 / 9.0 / 8.0 / 3.0).abs() < 1e-5, "{plain}");
        assert!(warped < plain / 4.0, "{warped} vs {plain}");
        assert_eq!(a.distance(&a, PoseMetric { rotation: 1.0, warp: 2 }), Some(0.0));
    }

    /// The least mean cost over every monotone alignment within the band, by brute force:
    /// each path from (0, 0) to (n−1, n−1) by steps (1, 1), (1, 0), (0, 1), a diagonal step
    /// counting its cell twice, over 2n.
    fn brute(cost: &dyn Fn(usize, usize) -> f32, n: usize, w: usize) -> f32 {
        fn walk(cost: &dyn Fn(usize, usize) -> f32, n: usize, w: usize, k: usize, l: usize, sum: f32, best: &mut f32) {
            if k.abs_diff(l) > w {
                return;
            }
            if (k, l) == (n - 1, n - 1) {
                *best = best.min(sum);
                return;
            }
            if k + 1 < n && l + 1 < n {
                walk(cost, n, w, k + 1, l + 1, sum + 2.0 * cost(k + 1, l + 1), best);
            }
            if k + 1 < n {
                walk(cost, n, w, k + 1, l, sum + cost(k + 1, l), best);
            }
            if l + 1 < n {
                walk(cost, n, w, k, l + 1, sum + cost(k, l + 1), best);
            }
        }
        let mut best = f32::INFINITY;
        walk(cost, n, w, 0, 0, 2.0 * cost(0, 0), &mut best);
        best / (2.0 * n as f32)
    }

    proptest! {
        #[test]
        fn the_warped_distance_is_the_best_alignment_in_the_band(
            xs in proptest::collection::vec((-1.0f32..1.0, -3.0f32..3.0), 12),
            ys in proptest::collection::vec((-1.0f32..1.0, -3.0f32..3.0), 12),
            n in proptest::sample::select(vec![2usize, 3, 4, 6]),
            warp in 0usize..7, rotation in 0.0f32..1.0,
        ) {
            let p = |v: &[(f32, f32)]| {
                Poses::new(n, v.iter().map(|&(x, a)| (Vec3::new(x, 0.5 * x, -x), Quat::from_rotation_z(a))).collect()).unwrap()
            };
            let (a, b) = (p(&xs), p(&ys));
            let sites = 12 / n;
            let cost = |k: usize, l: usize| {
                (0..sites).map(|s| sample_distance(&a.samples[s * n + k], &b.samples[s * n + l], rotation)).sum::<f32>()
                    / sites as f32
            };
            let want = brute(&cost, n, warp.min(n - 1));
            let got = a.distance(&b, PoseMetric { rotation, warp }).unwrap();
            prop_assert!((got - want).abs() < 1e-4, "{got} vs {want}");
        }

        #[test]
        fn within_a_bound_is_the_distance_or_none_above_it(
            xs in proptest::collection::vec((-2.0f32..2.0, -3.0f32..3.0), 12),
            ys in proptest::collection::vec((-2.0f32..2.0, -3.0f32..3.0), 12),
            n in proptest::sample::select(vec![2usize, 3, 4, 6, 12]),
            rotation in 0.0f32..2.0, bound in 0.0f32..3.0, warp in 0usize..4,
        ) {
            let p = |v: &[(f32, f32)]| {
                Poses::new(n, v.iter().map(|&(x, a)| (Vec3::splat(x), Quat::from_rotation_y(a))).collect()).unwrap()
            };
            let (a, b) = (p(&xs), p(&ys));
            let m = PoseMetric { rotation, warp };
            let d = a.distance(&b, m).unwrap();
            let plain = a.distance(&b, PoseMetric { rotation, warp: 0 }).unwrap();
            prop_assert!(d >= 0.0 && d <= plain + 1e-5, "warping never costs: {d} > {plain}");
            prop_assert!((d - b.distance(&a, m).unwrap()).abs() < 1e-4, "symmetric");
            match a.distance_within(&b, m, bound) {
                Some(w) => prop_assert!((w - d).abs() < 1e-5),
                None => prop_assert!(d > bound - 1e-5),
            }
        }
    }
}
