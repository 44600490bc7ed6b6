//! Search that answers with time ranges: where in a continuous take a named motion is.
//!
//! In a take nobody marked, the detector cuts each part on its own, and a technique often
//! comes out as a run of two or three basic motions whose ends differ between parts, so
//! neither one stored motion nor a range that all five parts share is the technique. The
//! range search therefore looks at *windows*: every stretch `[c_i, c_j)` between two cut
//! points of the take (the boundaries of all parts together, clustered), spanning at most
//! [`RangeSearch::max_cuts`] of them. Each window is keyed whole — the paper's key, `6n`
//! letters per representative site, every part over the same frames, from the stored raw
//! frames ([`crate::range::Standardized`]) — and compared with the teacher motions (whole
//! named basic motions, keyed the same way): its distance to a name is the mean level
//! difference to that name's nearest teacher (angles along the circle), among teachers
//! whose length is within [`RangeSearch::length_ratio`] of the window's. Windows then
//! compete for the take as a whole ([`RangeSearch::tile`]): the take is tiled by windows and
//! by gaps that no name explains, and the tiling of least total distance per frame wins, so
//! hits do not overlap, each carries one name, and none is farther than the reject distance.
//! A hit is a take range, its name, its distance and how many cut intervals it spans.

use crate::key::{KeyParams, Ranges};
use crate::part::Part;
use crate::pipeline::{PartSites, DEFAULT_ROTATION, DEFAULT_WARP};
use crate::poses::{Compare, PoseMetric, Poses};
use crate::range::{RangeError, Standardized};
use crate::search::distance::level_distance;
use crate::search::Teachers;
use crate::standardize::{StandardModel, UpperFrame};
use crate::store::{MotionId, Store, TakeId, TakeRecord};
use crate::travel::Travel;

/// Boundaries of different parts this close (frames) are one cut point.
pub const CLUSTER_TOL: u64 = 3;

/// Which windows are searched.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Windows {
    /// Extra cut points every this many frames (0: boundaries only).
    pub grid: u64,
    /// A window spans at most this many cut intervals.
    pub max_cuts: usize,
}

impl Default for Windows {
    /// A cut point at least every 5 frames (1/6 s), windows of up to 12 intervals (2 s at
    /// the grid alone): chosen after seeing the Shorin-ryu continuous figures (README).
    fn default() -> Self {
        Windows { grid: 5, max_cuts: 12 }
    }
}

impl Windows {
    /// `s` with these windows' span.
    pub fn apply(self, mut s: RangeSearch) -> RangeSearch {
        s.max_cuts = self.max_cuts;
        s
    }
}

/// The cut points of a take of `len` frames: the `boundaries` of all parts together (in
/// any order, repeats counting once: a stored motion's end is the next one's start), and
/// every `grid` frames (0: none) where a boundary may be missing, clustered within
/// [`CLUSTER_TOL`], with the take's first frame (0) and its end.
pub fn cut_points(mut boundaries: Vec<u64>, len: u64, grid: u64) -> Vec<u64> {
    if let Some(steps) = len.checked_div(grid) {
        boundaries.extend((1..steps).map(|k| k * grid));
    }
    boundaries.sort_unstable();
    boundaries.dedup();
    let mut cuts = vec![0];
    cuts.extend(crate::segment::eval::cluster(boundaries, CLUSTER_TOL).into_iter().filter(|&c| c > 0 && c < len));
    cuts.push(len);
    cuts.dedup();
    cuts
}

/// A teacher motion: its name, its body key (parts in [`Part::ALL`] order, and its travel
/// when travel is weighed) and its length.
#[derive(Clone, Debug, PartialEq)]
pub struct Exemplar {
    pub name: String,
    pub key: BodyKey,
    pub frames: u64,
}

impl Exemplar {
    pub fn new(name: String, key: BodyKey, frames: u64) -> Exemplar {
        Exemplar { name, key, frames }
    }
}

/// What a window or a teacher is compared by: its shape (the body key, or its poses), and
/// its travel when weighed.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyKey {
    pub shape: Shape,
    pub travel: Option<Travel>,
}

/// A window's or a teacher's shape, as [`BodyKeyer::compare`] says.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Every part's key, concatenated in [`Part::ALL`] order.
    Levels(Vec<u8>),
    /// Every part's representative sites' poses, in [`Part::ALL`] order.
    Poses(Poses),
}

impl BodyKey {
    /// A body key of levels.
    pub fn levels(levels: Vec<u8>, travel: Option<Travel>) -> BodyKey {
        BodyKey { shape: Shape::Levels(levels), travel }
    }
}

/// One range found.
#[derive(Clone, Debug, PartialEq)]
pub struct RangeHit {
    pub start: u64,
    pub end: u64,
    pub name: String,
    pub distance: f32,
    /// Cut intervals (detected basic motions, all parts together) the range spans.
    pub spans: usize,
}

/// How body keys are made: the key settings, each part's sites, and how much travel weighs.
#[derive(Clone, Debug)]
pub struct BodyKeyer {
    pub params: KeyParams,
    pub sites: PartSites,
    pub ranges: Ranges,
    /// What one unit of [`Travel::distance`] (1 m/s, 1 radian) adds to the mean level
    /// difference of the keys; 0: the keys alone (the paper's comparison), no travel computed.
    pub travel: f32,
    /// Frames per second of the standardized frames (travel is in metres per second).
    pub fps: f32,
    /// Keys or poses.
    pub compare: Compare,
    /// With [`Compare::Poses`]: how poses are compared ([`Poses::distance`]).
    pub metric: PoseMetric,
}

impl BodyKeyer {
    /// Keys alone, no travel, at 30 fps.
    pub fn new(params: KeyParams, sites: PartSites, ranges: Ranges) -> BodyKeyer {
        BodyKeyer {
            params,
            sites,
            ranges,
            travel: 0.0,
            fps: 30.0,
            compare: Compare::Keys,
            metric: PoseMetric { rotation: DEFAULT_ROTATION, warp: DEFAULT_WARP },
        }
    }

    /// As `cfg` says (sites, ranges, travel, comparison), with key parameters `params` (the
    /// store's, which may differ from the configuration's).
    pub fn configured(params: KeyParams, cfg: &crate::pipeline::PipelineConfig, model: &StandardModel) -> BodyKeyer {
        BodyKeyer {
            params,
            sites: cfg.sites.clone(),
            ranges: cfg.ranges_or_default(model),
            travel: cfg.travel,
            fps: cfg.fps,
            compare: cfg.compare,
            metric: PoseMetric { rotation: cfg.rotation, warp: cfg.warp },
        }
    }

    /// The body key of frames `[a, b)`: every part's key over the same frames, concatenated
    /// in [`Part::ALL`] order (or their sites' poses), and the travel over them when it
    /// weighs. None when a part cannot be keyed there.
    pub fn key(&self, frames: &Standardized, a: u64, b: u64) -> Option<BodyKey> {
        let shape = match self.compare {
            Compare::Keys => {
                let mut levels = Vec::new();
                for p in Part::ALL {
                    let (k, _) = frames.key(a, b, p, self.sites.of(p), &self.ranges, self.params).ok()?;
                    levels.extend_from_slice(k.levels());
                }
                Shape::Levels(levels)
            }
            Compare::Poses => {
                let sites = Part::ALL.into_iter().flat_map(|p| self.sites.of(p).iter().copied());
                let get = |i: u64, s: crate::site::Site| frames.sample(i, s);
                Shape::Poses(Poses::of(get, a, b.saturating_sub(1), sites, self.params.n)?)
            }
        };
        // A range without one valid root sample has no travel: it is compared by its shape
        // alone, rather than left out (travel weighs by default).
        let travel = if self.travel > 0.0 {
            Travel::of(|i| frames.root(i), a, b.saturating_sub(1), self.params.n, self.fps)
        } else {
            None
        };
        Some(BodyKey { shape, travel })
    }

    /// For each element of a body key, whether it is an angle (compared along the circle).
    pub fn angles(&self) -> Vec<bool> {
        let n = self.params.n;
        let mut out = Vec::new();
        for p in Part::ALL {
            for _ in self.sites.of(p) {
                out.extend((0..6 * n).map(|i| i / n >= 3));
            }
        }
        out
    }
}

/// The range search's settings and teachers.
#[derive(Clone, Debug)]
pub struct RangeSearch {
    /// The teachers, shortest first (then in the order given).
    exemplars: Vec<Exemplar>,
    /// Each one's place in the order given (ties go to the earlier).
    given: Vec<usize>,
    angles: Vec<bool>,
    m: u8,
    travel: f32,
    metric: PoseMetric,
    /// A window spans at most this many cut intervals.
    pub max_cuts: usize,
    /// A teacher is compared with windows from `1/r` to `r` times its length.
    pub length_ratio: f32,
}

impl RangeSearch {
    pub fn new(exemplars: Vec<Exemplar>, keyer: &BodyKeyer) -> RangeSearch {
        let mut given: Vec<usize> = (0..exemplars.len()).collect();
        given.sort_by_key(|&i| (exemplars[i].frames.max(1), i));
        // Kept shortest first, each key copied anew in that order: a window's length band is
        // then one stretch of memory, read in order, where 200,000 teachers visited in length
        // order but stored as given cost a cache miss each (`bench search`).
        let exemplars = given.iter().map(|&i| exemplars[i].clone()).collect();
        RangeSearch {
            exemplars,
            given,
            angles: keyer.angles(),
            m: keyer.params.m,
            travel: keyer.travel,
            metric: keyer.metric,
            max_cuts: 4,
            length_ratio: 1.6,
        }
    }

    /// The teachers, shortest first (equal lengths in the order given): what the indices
    /// [`RangeSearch::nearest`] returns point into.
    pub fn exemplars(&self) -> &[Exemplar] {
        &self.exemplars
    }

    /// Whether a teacher of `teacher` frames is compared with a window of `window` frames.
    fn fits(&self, window: u64, teacher: u64) -> bool {
        let q = window as f32 / teacher.max(1) as f32;
        q <= self.length_ratio && q >= 1.0 / self.length_ratio
    }

    /// What travel adds to the distance of `key` to teacher `e`.
    fn travel_term(&self, key: &BodyKey, e: &Exemplar) -> f32 {
        match (&key.travel, &e.key.travel) {
            (Some(a), Some(b)) if self.travel > 0.0 => self.travel * a.distance(b).unwrap_or(0.0),
            _ => 0.0,
        }
    }

    /// The distance of shape `a` to shape `b` (the mean level difference, or the poses'
    /// distance), or None when they cannot be compared or it is certain to exceed `bound`.
    fn shape_within(&self, a: &Shape, b: &Shape, bound: f32) -> Option<f32> {
        match (a, b) {
            (Shape::Levels(x), Shape::Levels(y)) if x.len() == y.len() => {
                // One level of margin for rounding.
                let limit = if bound.is_finite() {
                    ((bound as f64 * x.len() as f64).ceil() as u32).saturating_add(1)
                } else {
                    u32::MAX
                };
                self.sum_within(x, y, limit).map(|sum| sum as f32 / x.len().max(1) as f32)
            }
            (Shape::Poses(x), Shape::Poses(y)) => x.distance_within(y, self.metric, bound),
            _ => None,
        }
    }

    /// The teacher nearest to a window key of `frames` frames (the first of equals, in
    /// teacher order) and its distance: what a scan of every teacher of a fitting length
    /// gives, found faster. Only the teachers of the length band are visited (sorted by
    /// length), and a teacher's sum of differences stops as soon as it passes the best so
    /// far (every term is ≥ 0, so it can no longer win).
    pub fn nearest(&self, key: &BodyKey, frames: u64) -> Option<(usize, f32)> {
        let len = |e: &Exemplar| e.frames.max(1);
        // Shorter teachers first: the window is too long for a prefix, too short for a suffix.
        let lo = self.exemplars.partition_point(|e| !self.fits(frames, len(e)) && frames > len(e));
        let hi = lo + self.exemplars[lo..].partition_point(|e| self.fits(frames, len(e)));
        let mut best: Option<(f32, usize)> = None;
        for (i, e) in self.exemplars[lo..hi].iter().enumerate().map(|(k, e)| (lo + k, e)) {
            let t = self.travel_term(key, e);
            let bound = match best {
                None => f32::INFINITY,
                Some((d, _)) if d < t => continue,
                // A margin for rounding (of `shape + t`, and of the poses' partial sums)
                // that scales with d, so that a tie is compared in full as the scan does.
                Some((d, _)) => d - t + d.abs() * 1e-5 + 1e-6,
            };
            if let Some(shape) = self.shape_within(&key.shape, &e.key.shape, bound) {
                let d = shape + t;
                if best.is_none_or(|b| d.total_cmp(&b.0).then(self.given[i].cmp(&self.given[b.1])).is_lt()) {
                    best = Some((d, i));
                }
            }
        }
        best.map(|(d, i)| (i, d))
    }

    /// What [`RangeSearch::nearest`] finds, the slow way: every teacher of a fitting length
    /// compared whole, the first of equals in the order given (the reference of its tests
    /// and of `bench search`).
    pub fn scan_nearest(&self, key: &BodyKey, frames: u64) -> Option<(usize, f32)> {
        self.exemplars
            .iter()
            .enumerate()
            .filter(|(_, e)| self.fits(frames, e.frames))
            .filter_map(|(i, e)| {
                let shape = self.shape_within(&key.shape, &e.key.shape, f32::INFINITY)?;
                Some((i, shape + self.travel_term(key, e)))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1).then(self.given[a.0].cmp(&self.given[b.0])))
    }

    /// The sum of level differences of two keys, or None once it exceeds `bound`.
    fn sum_within(&self, a: &[u8], b: &[u8], bound: u32) -> Option<u32> {
        let mut sum = 0u32;
        for ((x, y), angle) in a.chunks(32).zip(b.chunks(32)).zip(self.angles.chunks(32)) {
            sum += x
                .iter()
                .zip(y)
                .zip(angle)
                .map(|((&x, &y), &angle)| level_distance(x, y, angle, self.m) as u32)
                .sum::<u32>();
            if sum > bound {
                return None;
            }
        }
        Some(sum)
    }

    /// Every window between the cut points `cuts` (sorted; the take's first and last frame
    /// included) of at most [`RangeSearch::max_cuts`] intervals, keyed by `key(a, b)`, with
    /// its nearest name: the candidates [`RangeSearch::tile`] chooses from.
    pub fn windows(&self, cuts: &[u64], key: impl Fn(u64, u64) -> Option<BodyKey>) -> Vec<RangeHit> {
        let mut windows = Vec::new();
        for i in 0..cuts.len() {
            for j in i + 1..cuts.len().min(i + 1 + self.max_cuts) {
                let (a, b) = (cuts[i], cuts[j]);
                if b < a + 2 {
                    continue;
                }
                let Some(k) = key(a, b) else { continue };
                if let Some((e, d)) = self.nearest(&k, b - a) {
                    windows.push(RangeHit {
                        start: a,
                        end: b,
                        name: self.exemplars[e].name.clone(),
                        distance: d,
                        spans: j - i,
                    });
                }
            }
        }
        windows
    }

    /// The hits of a take: the non-overlapping windows that explain it best together. The
    /// take is tiled, cut point to cut point, by windows and by *gaps* (frames no name
    /// explains); a window costs its distance per frame, a gap `reject` per frame, and the
    /// tiling of least total cost wins (dynamic programming over the cut points). So a
    /// window is kept only when nearer than `reject`, and a window that looks good alone but
    /// would leave its neighbours badly explained (half of one technique and half of the
    /// next) loses to the pair that fits both. `None`: every frame is explained by a window
    /// where one exists. Hits in take order.
    pub fn tile(&self, cuts: &[u64], windows: &[RangeHit], reject: Option<f32>) -> Vec<RangeHit> {
        let index = |c: u64| cuts.binary_search(&c).ok();
        let mut ending: Vec<Vec<(usize, usize)>> = vec![Vec::new(); cuts.len()];
        for (w, h) in windows.iter().enumerate() {
            if let (Some(i), Some(j)) = (index(h.start), index(h.end)) {
                ending[j].push((i, w));
            }
        }
        // (frames no window explains, cost), compared in that order: with a reject distance
        // a gap is paid in the cost and the first stays 0; without one, the fewest
        // unexplained frames win whatever the windows' distances (in level or pose units).
        let mut cost = vec![(0u64, 0.0f64); cuts.len()];
        let mut back: Vec<Option<usize>> = vec![None; cuts.len()];
        for j in 1..cuts.len() {
            let (gaps, c) = cost[j - 1];
            let span = cuts[j] - cuts[j - 1];
            cost[j] = match reject {
                Some(r) => (gaps, c + f64::from(r) * span as f64),
                None => (gaps + span, c),
            };
            for &(i, w) in &ending[j] {
                let (gaps, c) = cost[i];
                let with = (gaps, c + windows[w].distance as f64 * (cuts[j] - cuts[i]) as f64);
                if with.0 < cost[j].0 || (with.0 == cost[j].0 && with.1 < cost[j].1) {
                    cost[j] = with;
                    back[j] = Some(w);
                }
            }
        }
        let mut out = Vec::new();
        let mut j = cuts.len().saturating_sub(1);
        while j > 0 {
            match back[j] {
                Some(w) => {
                    out.push(windows[w].clone());
                    j = index(windows[w].start).unwrap_or(0);
                }
                None => j -= 1,
            }
        }
        out.reverse();
        out
    }

    /// The hits of a take at `reject` ([`RangeSearch::windows`], then
    /// [`RangeSearch::tile`]).
    pub fn search(
        &self,
        cuts: &[u64],
        key: impl Fn(u64, u64) -> Option<BodyKey>,
        reject: Option<f32>,
    ) -> Vec<RangeHit> {
        self.tile(cuts, &self.windows(cuts, key), reject)
    }
}

/// How a stored take's frames become body keys: the keyer and the standardization.
#[derive(Clone, Copy, Debug)]
pub struct StoredKeyer<'a> {
    pub keyer: &'a BodyKeyer,
    pub upper: UpperFrame,
    pub model: &'a StandardModel,
}

/// The teachers of a store's range search: every range whose five parts' motions carry one
/// name (the body teachers of `knn`, [`Teachers::bodies`]), keyed whole from its stored
/// frames (standardized with its take's calibration). A range that cannot be read or keyed
/// (frames missing, no calibration) teaches nothing; a failing store is an error.
pub fn store_exemplars(store: &Store, teachers: &Teachers, k: StoredKeyer<'_>) -> Result<Vec<Exemplar>, RangeError> {
    let mut takes = std::collections::BTreeMap::new();
    let mut out = Vec::new();
    for (name, take, a, b) in teachers.body_spans() {
        if let std::collections::btree_map::Entry::Vacant(v) = takes.entry(take) {
            v.insert(store.take(take)?);
        }
        let Some(rec) = &takes[&take] else { continue };
        let std = match Standardized::range(store, rec, a, b, k.upper, k.model) {
            Ok(s) => s,
            Err(RangeError::Store(e)) => return Err(e.into()),
            Err(_) => continue,
        };
        if let Some(key) = k.keyer.key(&std, a, b) {
            out.push(Exemplar::new(name.to_string(), key, b - a));
        }
    }
    Ok(out)
}

/// A hit in a stored take: the range, and the stored motions (all parts) overlapping it, in
/// id order.
#[derive(Clone, Debug, PartialEq)]
pub struct TakeHit {
    pub take: TakeId,
    pub hit: RangeHit,
    pub motions: Vec<MotionId>,
}

/// The range search over one stored take: its cut points are its stored motions'
/// boundaries (all parts) and every `grid` frames ([`cut_points`]); its windows are keyed
/// from its stored frames. Returns the hits and the frames searched.
pub fn search_take(
    store: &Store,
    take: &TakeRecord,
    search: &RangeSearch,
    k: StoredKeyer<'_>,
    grid: u64,
    reject: Option<f32>,
) -> Result<(Vec<TakeHit>, u64), RangeError> {
    let motions = store.motions_of_take(take.id)?;
    let std = Standardized::whole(store, take, k.upper, k.model)?;
    let len = std.frames().last().map_or(0, |(seq, _)| seq + 1);
    let bounds = motions.iter().flat_map(|m| [m.start, m.end]).collect();
    let cuts = cut_points(bounds, len, grid);
    let hits = search.search(&cuts, |a, b| k.keyer.key(&std, a, b), reject);
    let out = hits
        .into_iter()
        .map(|hit| {
            let mut ids: Vec<MotionId> =
                motions.iter().filter(|m| m.start < hit.end && m.end > hit.start).map(|m| m.id).collect();
            ids.sort();
            TakeHit { take: take.id, hit, motions: ids }
        })
        .collect();
    Ok((out, len))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::standardize::StdSample;

    #[test]
    fn cut_points_join_boundaries_and_the_grid() {
        // Boundaries of two parts 2 frames apart are one cut; the grid fills the rest.
        assert_eq!(cut_points(vec![31, 12, 10], 40, 0), [0, 10, 31, 40]);
        assert_eq!(cut_points(vec![22], 40, 10), [0, 10, 20, 30, 40]);
        assert_eq!(cut_points(Vec::new(), 0, 5), [0]);
        // A boundary given twice (the end of one stored motion, the start of the next) or
        // by several parts counts once: the same cuts as the set.
        assert_eq!(cut_points(vec![12, 12, 12, 10, 15, 31], 40, 5), cut_points(vec![10, 12, 15, 31], 40, 5));
    }

    fn named(a: u64, b: u64, name: &str, d: f32) -> RangeHit {
        RangeHit { start: a, end: b, name: name.into(), distance: d, spans: 1 }
    }

    fn search_of_m(m: u8) -> RangeSearch {
        let keyer = BodyKeyer::new(KeyParams::new(2, m).unwrap(), PartSites::default(), Ranges::default());
        RangeSearch::new(Vec::new(), &keyer)
    }

    #[test]
    fn the_tiling_fits_the_whole_take_not_the_best_window() {
        let s = search_of_m(5);
        let cuts = [0, 10, 20, 30];
        // The best single window straddles two techniques; the pair beside it fits both.
        let w = [named(5, 25, "X", 0.1), named(0, 10, "A", 0.2), named(10, 30, "B", 0.2)];
        let cuts2 = [0, 5, 10, 20, 25, 30];
        let got: Vec<String> = s.tile(&cuts2, &w, None).iter().map(|h| h.name.clone()).collect();
        assert_eq!(got, ["A", "B"]);
        // A window whose ends are not cut points is never a hit.
        assert_eq!(s.tile(&cuts, &w[..1], None), []);
    }

    #[test]
    fn the_reject_distance_leaves_gaps() {
        let s = search_of_m(5);
        let cuts = [0, 10, 20, 30];
        let w = [named(0, 10, "A", 0.2), named(10, 20, "B", 0.9), named(20, 30, "C", 0.4)];
        let names = |r| s.tile(&cuts, &w, r).into_iter().map(|h| h.name).collect::<Vec<_>>();
        assert_eq!(names(None), ["A", "B", "C"]);
        assert_eq!(names(Some(0.5)), ["A", "C"]);
        assert_eq!(names(Some(0.1)), Vec::<String>::new());
        // A window just over the reject distance loses to the gap over the same frames.
        assert_eq!(names(Some(0.4)), ["A"]);
    }

    /// A travel of `n = 3` from six values (two intervals: forward, left, heading change).
    fn travel(v: &[f32]) -> crate::travel::Travel {
        let f = |i: usize| StdSample {
            pos: glam::Vec3::new(v[i], v[i + 2], 0.0),
            rot: glam::Quat::from_rotation_z(v[i + 4]),
            valid: true,
        };
        let at = [StdSample { pos: glam::Vec3::ZERO, rot: glam::Quat::IDENTITY, valid: true }, f(0), f(1)];
        crate::travel::Travel::of(|i| at[(i / 10) as usize], 0, 20, 3, 30.0).unwrap()
    }

    proptest::proptest! {
        /// The nearest teacher is the scan's: every teacher of a fitting length compared
        /// whole, the first of equals; with travel weighed too.
        #[test]
        fn nearest_is_the_scans(
            teachers in proptest::collection::vec(
                (proptest::collection::vec(0u8..5, 60), 1u64..80, proptest::collection::vec(-2.0f32..2.0, 6)),
                0..40,
            ),
            key in proptest::collection::vec(0u8..5, 60),
            moved in proptest::collection::vec(-2.0f32..2.0, 6),
            frames in 1u64..120,
            weight in proptest::prop_oneof![proptest::strategy::Just(0.0f32), 0.0f32..3.0],
        ) {
            let mut keyer = BodyKeyer::new(KeyParams::new(2, 5).unwrap(), PartSites::default(), Ranges::default());
            keyer.travel = weight;
            let ex: Vec<Exemplar> = teachers
                .into_iter()
                .map(|(levels, frames, t)| Exemplar::new(String::new(), BodyKey::levels(levels, Some(travel(&t))), frames))
                .collect();
            let s = RangeSearch::new(ex, &keyer);
            let key = BodyKey::levels(key, Some(travel(&moved)));
            proptest::prop_assert_eq!(s.nearest(&key, frames), s.scan_nearest(&key, frames));
        }
    }

    proptest::proptest! {
        /// The same with poses compared: the bound that stops a teacher early never loses
        /// the scan's nearest (nor its distance, nor the first of equals).
        #[test]
        fn nearest_is_the_scans_with_poses(
            teachers in proptest::collection::vec(
                (proptest::collection::vec((-1.0f32..1.0, -3.0f32..3.0), 24), 1u64..80, proptest::collection::vec(-2.0f32..2.0, 6)),
                0..40,
            ),
            key in proptest::collection::vec((-1.0f32..1.0, -3.0f32..3.0), 24),
            moved in proptest::collection::vec(-2.0f32..2.0, 6),
            frames in 1u64..120,
            rotation in 0.0f32..1.0,
            warp in 0usize..3,
            weight in proptest::prop_oneof![proptest::strategy::Just(0.0f32), 0.0f32..3.0],
        ) {
            let poses = |v: &[(f32, f32)]| {
                let shape = v.iter().map(|&(x, a)| (glam::Vec3::new(x, -x, 0.5 * x), glam::Quat::from_rotation_x(a)));
                Shape::Poses(Poses::new(6, shape.collect()).unwrap())
            };
            let mut keyer = BodyKeyer::new(KeyParams::new(2, 5).unwrap(), PartSites::default(), Ranges::default());
            (keyer.travel, keyer.compare, keyer.metric) = (weight, Compare::Poses, PoseMetric { rotation, warp });
            let ex: Vec<Exemplar> = teachers
                .iter()
                .map(|(p, frames, t)| {
                    Exemplar::new(String::new(), BodyKey { shape: poses(p), travel: Some(travel(t)) }, *frames)
                })
                .collect();
            let s = RangeSearch::new(ex, &keyer);
            let key = BodyKey { shape: poses(&key), travel: Some(travel(&moved)) };
            proptest::prop_assert_eq!(s.nearest(&key, frames), s.scan_nearest(&key, frames));
        }
    }

    #[test]
    fn poses_are_keyed_from_the_frames_and_never_compared_with_levels() {
        let mut keyer = BodyKeyer::new(KeyParams::new(4, 5).unwrap(), PartSites::default(), Ranges::default());
        keyer.compare = Compare::Poses;
        let frame = |i: usize| {
            let mut f = crate::standardize::StdFrame::default();
            for s in f.samples.iter_mut() {
                *s = StdSample { pos: glam::Vec3::splat(i as f32 * 0.01), rot: glam::Quat::IDENTITY, valid: true };
            }
            f
        };
        let frames = Standardized::of_std((0..30).map(frame).collect());
        let key = keyer.key(&frames, 0, 30).unwrap();
        let sites: usize = Part::ALL.iter().map(|&p| keyer.sites.of(p).len()).sum();
        match &key.shape {
            Shape::Poses(p) => assert_eq!(p.len(), 4 * sites),
            other => panic!("{other:?}"),
        }
        let levels = Exemplar::new("keys".into(), BodyKey::levels(vec![0; keyer.angles().len()], None), 30);
        let s = RangeSearch::new(vec![levels], &keyer);
        assert_eq!(s.nearest(&key, 30), None, "a key of levels is no teacher of poses");
        assert_eq!(s.scan_nearest(&key, 30), None);
    }

    #[test]
    fn a_range_without_a_valid_root_is_keyed_without_travel() {
        let mut keyer = BodyKeyer::new(KeyParams::new(4, 5).unwrap(), PartSites::default(), Ranges::default());
        keyer.travel = 0.5;
        let frame = |i: usize, root_valid: bool| {
            let mut f = crate::standardize::StdFrame::default();
            for s in f.samples.iter_mut() {
                *s = StdSample { pos: glam::Vec3::splat(i as f32 * 0.01), rot: glam::Quat::IDENTITY, valid: true };
            }
            f.root = StdSample { pos: glam::Vec3::X * (i as f32 * 0.05), rot: glam::Quat::IDENTITY, valid: root_valid };
            f
        };
        let lost = Standardized::of_std((0..30).map(|i| frame(i, false)).collect());
        let key = keyer.key(&lost, 0, 30).expect("the keys do not need the root");
        assert_eq!(key.travel, None);
        let walked = Standardized::of_std((0..30).map(|i| frame(i, true)).collect());
        let with = keyer.key(&walked, 0, 30).unwrap();
        assert!(with.travel.is_some());
        assert_eq!(key.shape, with.shape);
        // Against a teacher with travel it is compared by its keys alone.
        let s = RangeSearch::new(vec![Exemplar::new("walk".into(), with, 30)], &keyer);
        assert_eq!(s.nearest(&key, 30), Some((0, 0.0)));
    }

    #[test]
    fn without_a_reject_distance_every_frame_a_window_covers_is_explained() {
        // A near window over the first half, a far one over the whole: without a reject
        // distance the whole is explained, whatever the distances' scale.
        let keyer = BodyKeyer::new(KeyParams::new(2, 5).unwrap(), PartSites::default(), Ranges::default());
        let s = RangeSearch::new(Vec::new(), &keyer);
        let hit = |start, end, distance| RangeHit { start, end, name: String::new(), distance, spans: 1 };
        for scale in [1.0f32, 100.0, 0.01] {
            let windows = [hit(0, 10, 0.5 * scale), hit(0, 20, 3.0 * scale)];
            assert_eq!(s.tile(&[0, 10, 20], &windows, None), vec![windows[1].clone()], "scale {scale}");
            // With a reject distance the gap may win.
            assert_eq!(s.tile(&[0, 10, 20], &windows, Some(2.0 * scale)), vec![windows[0].clone()]);
        }
    }

    #[test]
    fn ties_go_to_the_teacher_given_first_whatever_its_length() {
        let keyer = BodyKeyer::new(KeyParams::new(2, 5).unwrap(), PartSites::default(), Ranges::default());
        let len = keyer.angles().len();
        let ex = |name: &str, frames| Exemplar::new(name.into(), BodyKey::levels(vec![1; len], None), frames);
        // Given longer first: stored shortest first, the tie still goes to the longer.
        let s = RangeSearch::new(vec![ex("long", 40), ex("short", 30)], &keyer);
        let key = BodyKey::levels(vec![1; len], None);
        let (i, d) = s.nearest(&key, 35).unwrap();
        assert_eq!((s.exemplars()[i].name.as_str(), d), ("long", 0.0));
        assert_eq!(s.scan_nearest(&key, 35), Some((i, d)));
    }

    #[test]
    fn travel_tells_apart_what_the_keys_cannot() {
        // Equal keys: a walk forward and a walk backward look alike body-relative.
        let mut keyer = BodyKeyer::new(KeyParams::new(2, 5).unwrap(), PartSites::default(), Ranges::default());
        let len = keyer.angles().len();
        let ex = |name: &str, v: f32| {
            Exemplar::new(name.into(), BodyKey::levels(vec![1; len], Some(travel(&[v, v, 0.0, 0.0, 0.0, 0.0]))), 30)
        };
        let back = BodyKey::levels(vec![1; len], Some(travel(&[-0.5, -1.0, 0.0, 0.0, 0.0, 0.0])));
        let s = RangeSearch::new(vec![ex("forward", 1.0), ex("backward", -1.0)], &keyer);
        assert_eq!(s.nearest(&back, 30), Some((0, 0.0)), "keys alone: a tie, the first teacher");
        keyer.travel = 1.0;
        let s = RangeSearch::new(vec![ex("forward", 1.0), ex("backward", -1.0)], &keyer);
        let (i, d) = s.nearest(&back, 30).unwrap();
        assert_eq!(s.exemplars()[i].name, "backward");
        assert!(d > 0.0 && d < 1.0, "{d}");
    }

    /// Keys as plain numbers: a window's key is the level pattern of the names it covers.
    #[test]
    fn windows_compete_and_the_best_tile_the_take() {
        let keyer = BodyKeyer::new(KeyParams::new(2, 5).unwrap(), PartSites::default(), Ranges::default());
        let len = keyer.angles().len();
        let ex = |name: &str, level: u8| Exemplar::new(name.into(), BodyKey::levels(vec![level; len], None), 30);
        let s = RangeSearch::new(vec![ex("A", 0), ex("B", 2)], &keyer);
        // The take: A over 0..30 cut in two (0, 14, 30), then B over 30..60.
        let cuts = [0, 14, 30, 60];
        let key = |a: u64, b: u64| {
            let level = if b <= 30 {
                0
            } else if a >= 30 {
                2
            } else {
                1
            };
            // A window inside A's first half looks like A but is too short for it.
            Some(BodyKey::levels(vec![level; len], None)).filter(|_| b - a > 0)
        };
        let hits = s.search(&cuts, key, None);
        let got: Vec<(u64, u64, &str)> = hits.iter().map(|h| (h.start, h.end, h.name.as_str())).collect();
        assert_eq!(got, [(0, 30, "A"), (30, 60, "B")], "{hits:?}");
        assert_eq!(hits[0].spans, 2, "A came as a run of two cut intervals");
    }
}
