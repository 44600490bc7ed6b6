//! Level distances between a pattern and stored keys.
//!
//! The distance of one element is the absolute difference of the levels, circular on angle
//! elements (`min(|a − b|, m − |a − b|)`: with `m = 5`, levels 0 and 4 are 1 apart) and linear
//! on positions. A pattern's distance to a key is the *mean* over the pattern's defined elements;
//! internally it is kept as the integer *sum* (all motions of a part are compared over the same
//! defined elements, so sums order exactly as means, with no rounding), and means of different
//! patterns are compared exactly by cross-multiplying ([`nearer`]).

use super::SearchError;
use crate::key::KeyParams;
use crate::part::Part;
use crate::pattern::Pattern;
use std::cmp::Ordering;

/// The distance between levels `a` and `b` of one element.
pub fn level_distance(a: u8, b: u8, angle: bool, m: u8) -> u8 {
    let d = a.abs_diff(b);
    if angle {
        d.min(m.saturating_sub(d))
    } else {
        d
    }
}

/// The largest distance an element can have: `m − 1` for a position, `⌊m/2⌋` for an angle.
pub fn max_distance(angle: bool, m: u8) -> u8 {
    if angle {
        m / 2
    } else {
        m - 1
    }
}

/// A pattern compiled against one key layout: per defined element, its distance to each letter.
#[derive(Clone, Debug)]
pub struct Compiled {
    /// `(element, level)` of every defined element, in element order.
    pub(crate) elements: Vec<(usize, u8)>,
    /// `table[i · m + l]`: distance of letter `l` at the i-th defined element.
    table: Vec<u8>,
    m: usize,
    len: usize,
    max_sum: u32,
}

impl Compiled {
    /// Compiles `pattern` for `part` keys of `len` letters under `params`; the levels must be below
    /// `m` and the lengths equal.
    pub fn new(part: Part, pattern: &Pattern, len: usize, params: KeyParams) -> Result<Compiled, SearchError> {
        if pattern.len() != len {
            return Err(SearchError::PatternLength { part, got: pattern.len(), want: len });
        }
        let m = params.m as usize;
        let mut elements = Vec::with_capacity(len);
        let mut table = Vec::with_capacity(len * m);
        let mut max_sum = 0u32;
        for (e, l) in pattern.levels().iter().enumerate() {
            let Some(l) = *l else { continue };
            if l >= params.m {
                return Err(SearchError::PatternLevel { element: e, level: l, m: params.m });
            }
            let angle = params.is_angle(e);
            elements.push((e, l));
            table.extend((0..params.m).map(|k| level_distance(l, k, angle, params.m)));
            max_sum += max_distance(angle, params.m) as u32;
        }
        Ok(Compiled { elements, table, m, len, max_sum })
    }

    /// Defined elements (the mean's divisor).
    pub fn defined(&self) -> usize {
        self.elements.len()
    }

    /// Letters of the keys this pattern is compiled for.
    pub fn key_len(&self) -> usize {
        self.len
    }

    /// The largest sum any key can reach.
    pub fn max_sum(&self) -> u32 {
        self.max_sum
    }

    /// Summed distance to a key of [`Compiled::key_len`] levels.
    #[inline]
    pub fn sum(&self, key: &[u8]) -> u32 {
        debug_assert_eq!(key.len(), self.len);
        let mut s = 0u32;
        for (i, &(e, _)) in self.elements.iter().enumerate() {
            s += self.table[i * self.m + key[e] as usize] as u32;
        }
        s
    }

    /// Whether every defined element is within `k` levels (stops at the first that is not).
    #[inline]
    pub fn within(&self, key: &[u8], k: u8) -> bool {
        self.elements.iter().enumerate().all(|(i, &(e, _))| self.table[i * self.m + key[e] as usize] <= k)
    }

    /// Letters of the i-th defined element within `k` levels of the pattern's.
    pub fn letters_within(&self, i: usize, k: u8) -> impl Iterator<Item = u8> + '_ {
        self.table[i * self.m..(i + 1) * self.m].iter().enumerate().filter(move |(_, &d)| d <= k).map(|(l, _)| l as u8)
    }

    /// The letters of the i-th defined element within `k` levels, as a mask (bit l = letter l).
    pub fn near_mask(&self, i: usize, k: u8) -> u32 {
        self.letters_within(i, k).fold(0, |m, l| m | 1 << l)
    }

    /// The mean distance of a sum.
    pub fn mean(&self, sum: u32) -> f32 {
        mean(sum, self.defined())
    }

    /// The largest sum whose mean is within `reject` (`mean ≤ reject`, as [`accepts`] decides).
    pub fn max_sum_within(&self, reject: f32) -> u32 {
        let n = self.defined();
        if reject.is_infinite() || n == 0 {
            return self.max_sum;
        }
        let mut s = ((reject as f64 * n as f64).floor().max(0.0) as u64).min(self.max_sum as u64) as u32;
        while s < self.max_sum && accepts(s + 1, n, reject) {
            s += 1;
        }
        while s > 0 && !accepts(s, n, reject) {
            s -= 1;
        }
        s
    }
}

/// The mean distance of a sum over `defined` elements (0 when nothing is defined).
pub fn mean(sum: u32, defined: usize) -> f32 {
    if defined == 0 {
        0.0
    } else {
        sum as f32 / defined as f32
    }
}

/// Whether a mean distance passes a rejection threshold.
pub fn accepts(sum: u32, defined: usize, reject: f32) -> bool {
    mean(sum, defined) <= reject
}

/// Compares the means `a_sum / a_n` and `b_sum / b_n` exactly.
pub fn nearer(a_sum: u32, a_n: usize, b_sum: u32, b_n: usize) -> Ordering {
    (a_sum as u64 * b_n as u64).cmp(&(b_sum as u64 * a_n as u64))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circular_on_angles_linear_on_positions() {
        // m = 5: angle levels 0 and 4 are neighbours across 2π.
        assert_eq!(level_distance(0, 4, true, 5), 1);
        assert_eq!(level_distance(4, 0, true, 5), 1);
        assert_eq!(level_distance(0, 2, true, 5), 2);
        assert_eq!(level_distance(0, 3, true, 5), 2);
        assert_eq!(level_distance(1, 4, true, 5), 2);
        assert_eq!(level_distance(0, 4, false, 5), 4);
        assert_eq!(level_distance(3, 1, false, 5), 2);
        // Even m: the opposite level is m/2 away.
        assert_eq!(level_distance(0, 3, true, 6), 3);
        assert_eq!(level_distance(1, 5, true, 6), 2);
        assert_eq!(max_distance(true, 5), 2);
        assert_eq!(max_distance(false, 5), 4);
    }

    #[test]
    fn compiled_sums_use_each_elements_kind() {
        let p = KeyParams { n: 2, m: 5 };
        // Elements: X X Y Y Z Z | Rx Rx Ry Ry Rz Rz.
        let pat = Pattern::parse("A---E-A---E-", p).unwrap();
        let c = Compiled::new(Part::Head, &pat, 12, p).unwrap();
        assert_eq!(c.defined(), 4);
        let key = [4, 0, 0, 0, 0, 0, 4, 0, 0, 0, 0, 0];
        // X: |0 − 4| = 4 (linear); Z: |4 − 0| = 4; Rx: 0 vs 4 → 1 (circular); Rz: 4 vs 0 → 1.
        assert_eq!(c.sum(&key), 10);
        assert_eq!(c.mean(10), 2.5);
        assert!(!c.within(&key, 1));
        assert_eq!(c.max_sum(), 4 + 4 + 2 + 2);
        assert_eq!(c.letters_within(2, 1).collect::<Vec<_>>(), vec![0, 1, 4]);
        assert_eq!(c.letters_within(0, 1).collect::<Vec<_>>(), vec![0, 1]);
    }

    #[test]
    fn compile_refuses_bad_patterns() {
        let p = KeyParams { n: 2, m: 3 };
        let pat = Pattern::new(vec![Some(1); 12]);
        assert!(matches!(Compiled::new(Part::Legs, &pat, 24, p), Err(SearchError::PatternLength { .. })));
        let bad = Pattern::new(vec![Some(3); 12]);
        assert!(matches!(Compiled::new(Part::Legs, &bad, 12, p), Err(SearchError::PatternLevel { level: 3, .. })));
    }

    #[test]
    fn reject_threshold_as_a_sum() {
        let p = KeyParams { n: 5, m: 5 };
        let pat = Pattern::new((0..30).map(|i| (i % 3 != 0).then_some(2)).collect());
        let c = Compiled::new(Part::Head, &pat, 30, p).unwrap();
        assert_eq!(c.defined(), 20);
        assert_eq!(c.max_sum_within(0.0), 0);
        assert_eq!(c.max_sum_within(0.5), 10);
        assert_eq!(c.max_sum_within(0.54), 10);
        assert_eq!(c.max_sum_within(0.55), 11);
        assert_eq!(c.max_sum_within(f32::INFINITY), c.max_sum());
        assert_eq!(c.max_sum_within(1e9), c.max_sum());
        for r in [0.0f32, 0.1, 0.33, 0.5, 0.95, 1.0, 1.7] {
            let s = c.max_sum_within(r);
            assert!(accepts(s, 20, r) && (s == c.max_sum() || !accepts(s + 1, 20, r)), "{r}");
        }
        assert_eq!(nearer(1, 3, 2, 6), Ordering::Equal);
        assert_eq!(nearer(1, 3, 2, 5), Ordering::Less);
    }
}
