//! Keys: method step 5 — a basic motion as `6n` letters per representative site.
//!
//! Each of the six elements (X, Y, Z, Rx, Ry, Rz) of a site's standardized sample is
//! sampled at `n` equal intervals over the motion, both ends included, whatever its length
//! (so speed does not matter), and quantized to `m` levels written as letters from `A`.
//! Positions: `⌊(v − lo)/(hi − lo) · m⌋` clamped to `0..m−1` over a per-part, per-axis range.
//! Angles: `round(θ/2π · m) mod m` — the paper's `m+1` grid points over a full turn with the
//! last identified with 0, so that 359° and 1° are the same letter.

use crate::part::Part;
use crate::site::Site;
use crate::standardize::{StandardModel, StdSample};
use glam::EulerRot;
use serde::{Deserialize, Serialize};
use std::f32::consts::TAU;
use std::fmt;
use std::str::FromStr;

/// Elements per site: X, Y, Z, Rx, Ry, Rz.
pub const ELEMENTS: usize = 6;

/// The most sample points a key may have: bounds the per-comparison work and lets the
/// comparisons keep their rows on the stack.
pub const MAX_N: usize = 64;

/// `n` sample points and `m` levels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyParams {
    pub n: usize,
    pub m: u8,
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum KeyError {
    #[error("n = {0}: a key needs at least 2 sample points (and at most 64)")]
    BadN(usize),
    #[error("m = {0}: levels must be 2..=26 (letters A–Z)")]
    BadM(u8),
    #[error("key '{key}': {msg}")]
    Parse { key: String, msg: String },
    #[error("no valid sample of {0} in the motion")]
    NoSamples(Site),
}

impl KeyParams {
    pub fn new(n: usize, m: u8) -> Result<KeyParams, KeyError> {
        if !(2..=MAX_N).contains(&n) {
            return Err(KeyError::BadN(n));
        }
        if !(2..=26).contains(&m) {
            return Err(KeyError::BadM(m));
        }
        Ok(KeyParams { n, m })
    }

    /// Letters per site.
    pub fn per_site(&self) -> usize {
        ELEMENTS * self.n
    }

    /// Whether element `e` (of a site's `6n`) is an angle.
    pub fn is_angle(&self, e: usize) -> bool {
        (e % self.per_site()) / self.n >= 3
    }
}

impl Default for KeyParams {
    fn default() -> Self {
        KeyParams { n: 5, m: 5 }
    }
}

/// A stored key: one level per element, written as letters.
#[derive(Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Key(Box<[u8]>);

impl Key {
    /// A key from levels; every level must be below `m`.
    pub fn from_levels(levels: Vec<u8>, m: u8) -> Result<Key, KeyError> {
        if let Some(l) = levels.iter().find(|&&l| l >= m) {
            return Err(KeyError::Parse { key: format!("{levels:?}"), msg: format!("level {l} not below m = {m}") });
        }
        Ok(Key(levels.into_boxed_slice()))
    }

    /// Parses letters `A`.. with every letter below `m` and the length a multiple of `6n`.
    pub fn parse(s: &str, p: KeyParams) -> Result<Key, KeyError> {
        let err = |msg: String| KeyError::Parse { key: s.to_string(), msg };
        if s.is_empty() || s.len() % p.per_site() != 0 {
            return Err(err(format!("length {} is not a multiple of 6n = {}", s.len(), p.per_site())));
        }
        let mut levels = Vec::with_capacity(s.len());
        for c in s.bytes() {
            match c {
                b'A'..=b'Z' if c - b'A' < p.m => levels.push(c - b'A'),
                _ => return Err(err(format!("'{}' is not a level letter A–{}", c as char, (b'A' + p.m - 1) as char))),
            }
        }
        Ok(Key(levels.into_boxed_slice()))
    }

    pub fn levels(&self) -> &[u8] {
        &self.0
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl fmt::Display for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for &l in self.0.iter() {
            fmt::Write::write_char(f, (b'A' + l) as char)?;
        }
        Ok(())
    }
}

impl fmt::Debug for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Key({self})")
    }
}

impl FromStr for Key {
    type Err = KeyError;
    /// Letters only, without checking against `m` or `n` (use [`Key::parse`] for that).
    fn from_str(s: &str) -> Result<Key, KeyError> {
        if s.is_empty() || !s.bytes().all(|c| c.is_ascii_uppercase()) {
            return Err(KeyError::Parse { key: s.into(), msg: "a key is letters A–Z".into() });
        }
        Ok(Key(s.bytes().map(|c| c - b'A').collect()))
    }
}

/// Position ranges `[lo, hi]` in metres, per part and axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ranges(pub [[[f32; 2]; 3]; 5]);

impl Ranges {
    /// From the standard model's reach: a part's site cannot be farther from its frame's
    /// origin than the chain that holds it. Head: the trunk; trunk (chest): half of it;
    /// arms: the trunk plus an arm plus the shoulder (a quarter of the trunk); legs: the
    /// waist height horizontally, floor to waist height vertically.
    pub fn from_model(m: &StandardModel) -> Ranges {
        let sym = |r: f32| [[-r, r], [-r, r], [-r, r]];
        let arm = m.trunk_length * 1.25 + m.arm_length;
        let h = m.waist_height;
        Ranges([sym(m.trunk_length), sym(arm), sym(arm), sym(m.trunk_length * 0.5), [[-h, h], [-h, h], [0.0, h]]])
    }

    pub fn get(&self, part: Part, axis: usize) -> [f32; 2] {
        self.0[part.index()][axis]
    }
}

impl Default for Ranges {
    fn default() -> Self {
        Ranges::from_model(&StandardModel::default())
    }
}

/// The six element values of a sample: position (metres) and Rx, Ry, Rz in [0, 2π).
pub fn elements(s: &StdSample) -> [f32; ELEMENTS] {
    let (az, el, roll) = s.rot.to_euler(EulerRot::ZYX);
    [s.pos.x, s.pos.y, s.pos.z, wrap(roll), wrap(el), wrap(az)]
}

/// An angle wrapped into [0, 2π).
pub fn wrap(a: f32) -> f32 {
    let w = a.rem_euclid(TAU);
    if w >= TAU {
        0.0
    } else {
        w
    }
}

/// Level of a position value.
pub fn position_level(v: f32, [lo, hi]: [f32; 2], m: u8) -> u8 {
    let x = ((v - lo) / (hi - lo) * m as f32).floor();
    x.clamp(0.0, (m - 1) as f32) as u8
}

/// Level of an angle (radians, any turn).
pub fn angle_level(theta: f32, m: u8) -> u8 {
    let l = (wrap(theta) / TAU * m as f32).round() as i64;
    l.rem_euclid(m as i64) as u8
}

/// Interpolates angles along the shorter arc.
fn lerp_angle(a: f32, b: f32, t: f32) -> f32 {
    let mut d = (b - a).rem_euclid(TAU);
    if d > TAU / 2.0 {
        d -= TAU;
    }
    wrap(a + d * t)
}

/// The valid sample of frames `a..=b` nearest to frame `i` (the earlier of two equally
/// near): how keys and travel bridge an invalid sample.
pub fn nearest_valid(get: impl Fn(u64) -> StdSample, i: u64, a: u64, b: u64) -> Option<StdSample> {
    (0..=(b - a))
        .flat_map(|d| [i.checked_sub(d), i.checked_add(d)])
        .flatten()
        .filter(|&j| j >= a && j <= b)
        .map(get)
        .find(|s| s.valid)
}

/// The frame of sample point `k` of `n` (`n ≥ 2`) spread evenly over frames `a..=b`, rounded:
/// where travel and poses sample a motion.
pub fn point_frame(a: u64, b: u64, n: usize, k: usize) -> u64 {
    a + ((k as f64 * (b - a) as f64 / (n - 1) as f64).round() as u64)
}

/// Resamples one site over frames `a..=b` to `n` points per element, appending
/// `6n` values (X's n, then Y's, …, Rz's) to `values`. `get(i)` gives the site's sample of
/// frame `i`; invalid samples are bridged from the nearest valid frame.
pub fn resample(
    get: impl Fn(u64) -> StdSample,
    a: u64,
    b: u64,
    n: usize,
    site: Site,
    values: &mut Vec<f32>,
) -> Result<(), KeyError> {
    let valid_near = |i: u64| nearest_valid(&get, i, a, b).map(|s| elements(&s));
    let base = values.len();
    values.resize(base + ELEMENTS * n, 0.0);
    for k in 0..n {
        let t = a as f64 + k as f64 * (b - a) as f64 / (n - 1) as f64;
        let i0 = t.floor() as u64;
        let i1 = (i0 + 1).min(b);
        let frac = (t - i0 as f64) as f32;
        let e0 = valid_near(i0).ok_or(KeyError::NoSamples(site))?;
        let e1 = if frac > 0.0 { valid_near(i1).ok_or(KeyError::NoSamples(site))? } else { e0 };
        for (e, (x0, x1)) in e0.iter().zip(e1.iter()).enumerate() {
            values[base + e * n + k] = if e < 3 { x0 + (x1 - x0) * frac } else { lerp_angle(*x0, *x1, frac) };
        }
    }
    Ok(())
}

/// Quantizes resampled values (`6n` per site, in the order [`resample`] writes) to a key.
pub fn quantize(values: &[f32], part: Part, ranges: &Ranges, p: KeyParams) -> Key {
    let levels = values
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let axis = (i % p.per_site()) / p.n;
            if axis < 3 {
                position_level(v, ranges.get(part, axis), p.m)
            } else {
                angle_level(v, p.m)
            }
        })
        .collect();
    Key(levels)
}

/// The key of one part over frames `a..=b`: resample each representative site, then
/// quantize. Returns the key and the unquantized values (for ranking).
pub fn key_of(
    get: impl Fn(u64, Site) -> StdSample,
    a: u64,
    b: u64,
    part: Part,
    sites: &[Site],
    ranges: &Ranges,
    p: KeyParams,
) -> Result<(Key, Vec<f32>), KeyError> {
    let mut values = Vec::with_capacity(sites.len() * p.per_site());
    for &s in sites {
        resample(|i| get(i, s), a, b, p.n, s, &mut values)?;
    }
    Ok((quantize(&values, part, ranges, p), values))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Quat, Vec3};
    use proptest::prelude::*;

    #[test]
    fn angle_wrap_359_and_1_degree_share_a_level() {
        for m in 2..=26u8 {
            assert_eq!(angle_level(359f32.to_radians(), m), angle_level(1f32.to_radians(), m), "m={m}");
            assert_eq!(angle_level(TAU, m), 0);
        }
        // m = 5: grid points every 72°, half-way rounds up.
        assert_eq!(angle_level(35f32.to_radians(), 5), 0);
        assert_eq!(angle_level(37f32.to_radians(), 5), 1);
        assert_eq!(angle_level(300f32.to_radians(), 5), 4);
        assert_eq!(angle_level(330f32.to_radians(), 5), 0);
    }

    #[test]
    fn position_levels_clamp() {
        let r = [-1.0, 1.0];
        assert_eq!(position_level(-5.0, r, 5), 0);
        assert_eq!(position_level(-1.0, r, 5), 0);
        assert_eq!(position_level(-0.61, r, 5), 0);
        assert_eq!(position_level(-0.59, r, 5), 1);
        assert_eq!(position_level(0.0, r, 5), 2);
        assert_eq!(position_level(1.0, r, 5), 4);
        assert_eq!(position_level(9.0, r, 5), 4);
    }

    /// A motion written out by hand: the right hand moves along +X from −0.5 m to 0.5 m over
    /// frames 0..=4 (0.25 m a frame) at y = 0.2, z = 0.1, while turning its azimuth from
    /// 0° to 160° (40° a frame); no elevation or roll. Ranges ±1.1 m (arms), n = m = 5.
    /// Sample times with n = 5 over [0, 4] are the frames themselves.
    ///   X: −0.5, −0.25, 0, 0.25, 0.5 → (v+1.1)/2.2·5 = 1.36, 1.93, 2.5, 3.07, 3.64 → B B C D D
    ///   Y: 0.2 → 2.95 → C ×5;  Z: 0.1 → 2.73 → C ×5
    ///   Rx, Ry: 0 → A ×5
    ///   Rz: 0°, 40°, 80°, 120°, 160° → ·5/360 = 0, 0.56, 1.11, 1.67, 2.22 → round → A B B C C
    #[test]
    fn key_of_a_hand_made_motion() {
        let ranges = Ranges([[[-1.1, 1.1]; 3]; 5]);
        let frame = |i: u64| StdSample {
            pos: Vec3::new(-0.5 + 0.25 * i as f32, 0.2, 0.1),
            rot: Quat::from_rotation_z((40.0 * i as f32).to_radians()),
            valid: true,
        };
        let (key, values) =
            key_of(|i, _| frame(i), 0, 4, Part::RightArm, &[Site::RightHand], &ranges, KeyParams::default()).unwrap();
        assert_eq!(key.to_string(), "BBCDDCCCCCCCCCCAAAAAAAAAAABBCC");
        assert_eq!(values.len(), 30);
        assert!((values[2] - 0.0).abs() < 1e-6);
    }

    #[test]
    fn resampling_is_independent_of_length() {
        // The same trajectory over 9 frames or 33 frames gives the same key.
        let ranges = Ranges::default();
        let traj = |t: f32| StdSample {
            pos: Vec3::new(0.6 * t - 0.3, 0.1, 0.4 * t),
            rot: Quat::from_rotation_y(t),
            valid: true,
        };
        let p = KeyParams::default();
        let k = |len: u64| {
            key_of(|i, _| traj(i as f32 / (len - 1) as f32), 0, len - 1, Part::RightArm, &[Site::RightHand], &ranges, p)
                .unwrap()
                .0
        };
        assert_eq!(k(9), k(33));
        assert_eq!(k(9), k(17));
    }

    #[test]
    fn shorter_arc_interpolation_across_zero() {
        let a = 350f32.to_radians();
        let b = 10f32.to_radians();
        assert!((lerp_angle(a, b, 0.5) - 0.0).abs() < 1e-5 || (lerp_angle(a, b, 0.5) - TAU).abs() < 1e-5);
    }

    #[test]
    fn invalid_samples_are_bridged() {
        let ranges = Ranges::default();
        let p = KeyParams::default();
        let s = |i: u64| StdSample { pos: Vec3::splat(0.1), rot: Quat::IDENTITY, valid: i != 2 };
        assert!(key_of(|i, _| s(i), 0, 4, Part::Head, &[Site::Head], &ranges, p).is_ok());
        let none = |_| StdSample::default();
        assert_eq!(
            key_of(|i, _| none(i), 0, 4, Part::Head, &[Site::Head], &ranges, p),
            Err(KeyError::NoSamples(Site::Head))
        );
    }

    proptest! {
        #[test]
        fn quantization_stays_in_range(v in -10.0f32..10.0, lo in -2.0f32..0.0, w in 0.1f32..4.0, m in 2u8..=26) {
            prop_assert!(position_level(v, [lo, lo + w], m) < m);
            prop_assert!(angle_level(v, m) < m);
        }

        #[test]
        fn angle_levels_are_periodic(theta in -20.0f32..20.0, m in 2u8..=26) {
            let a = angle_level(theta, m);
            let b = angle_level(theta + TAU, m);
            // Equal unless the value sits on a rounding edge within float error.
            let x = wrap(theta) / TAU * m as f32;
            prop_assume!((x - x.floor() - 0.5).abs() > 1e-3);
            prop_assert_eq!(a, b);
        }

        #[test]
        fn key_text_round_trips(levels in proptest::collection::vec(0u8..5, 30)) {
            let k = Key::from_levels(levels, 5).unwrap();
            prop_assert_eq!(Key::parse(&k.to_string(), KeyParams::default()).unwrap(), k);
        }
    }
}
