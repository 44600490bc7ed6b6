//! Boundary F1: found boundaries against true ones, matched one to one within a tolerance.
//!
//! A found boundary is a true positive when it is matched to a true boundary at most `tol`
//! frames away; each boundary of either list is matched at most once. The matching is a
//! *maximum* one: both lists sorted, each true boundary in turn takes the earliest unmatched
//! found boundary within `[t − tol, t + tol]`, skipping found ones below `t − tol` (they are
//! too early for every later true boundary too). On a line this greedy choice is optimal
//! (an exchange argument: the earliest usable partner is never worse for the boundaries
//! after it), so no other matching has more pairs. Duplicates count separately.
//!
//! Precision is `tp / (tp + fp)`, recall `tp / (tp + fn)`, each 1 when its denominator is 0
//! (nothing found: no false positive; nothing to find: nothing missed), and F1 their
//! harmonic mean (0 when both are 0). Scores of several takes add up by their counts
//! ([`Score::add`]: micro-averaging).

use serde::{Deserialize, Serialize};

/// Counts and the figures derived from them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Score {
    pub tp: u64,
    pub fp: u64,
    #[serde(rename = "fn")]
    pub fn_: u64,
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
}

impl Default for Score {
    fn default() -> Self {
        Score::from_counts(0, 0, 0)
    }
}

impl Score {
    pub fn from_counts(tp: u64, fp: u64, fn_: u64) -> Score {
        let ratio = |a: u64, b: u64| if b == 0 { 1.0 } else { a as f64 / b as f64 };
        let precision = ratio(tp, tp + fp);
        let recall = ratio(tp, tp + fn_);
        let f1 = if precision + recall > 0.0 { 2.0 * precision * recall / (precision + recall) } else { 0.0 };
        Score { tp, fp, fn_, precision, recall, f1 }
    }

    /// The score of both sets of takes together (counts added).
    pub fn add(&self, other: &Score) -> Score {
        Score::from_counts(self.tp + other.tp, self.fp + other.fp, self.fn_ + other.fn_)
    }
}

/// Matched pairs `(truth index, found index)` of the maximum one-to-one matching within
/// `tol`, indices into the sorted copies `truth` and `found` (both must be sorted).
fn matching_sorted(truth: &[u64], found: &[u64], tol: u64, mut pair: impl FnMut(usize, usize)) -> u64 {
    let mut j = 0;
    let mut tp = 0;
    for (i, &t) in truth.iter().enumerate() {
        while j < found.len() && found[j] < t.saturating_sub(tol) {
            j += 1;
        }
        if j < found.len() && found[j] <= t.saturating_add(tol) {
            pair(i, j);
            tp += 1;
            j += 1;
        }
    }
    tp
}

/// Scores `found` against `truth` (frames, any order) within ±`tol` frames.
pub fn score(truth: &[u64], found: &[u64], tol: u64) -> Score {
    let mut t = truth.to_vec();
    let mut f = found.to_vec();
    t.sort_unstable();
    f.sort_unstable();
    let tp = matching_sorted(&t, &f, tol, |_, _| {});
    Score::from_counts(tp, f.len() as u64 - tp, t.len() as u64 - tp)
}

/// The matched pairs themselves (true, found), for reports and offsets.
pub fn pairs(truth: &[u64], found: &[u64], tol: u64) -> Vec<(u64, u64)> {
    let mut t = truth.to_vec();
    let mut f = found.to_vec();
    t.sort_unstable();
    f.sort_unstable();
    let mut out = Vec::new();
    matching_sorted(&t, &f, tol, |i, j| out.push((t[i], f[j])));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Maximum bipartite matching by augmenting paths: the reference.
    fn brute(truth: &[u64], found: &[u64], tol: u64) -> u64 {
        fn augment(i: usize, adj: &[Vec<usize>], seen: &mut [bool], owner: &mut [Option<usize>]) -> bool {
            for &j in &adj[i] {
                if !seen[j] {
                    seen[j] = true;
                    if owner[j].is_none_or(|k| augment(k, adj, seen, owner)) {
                        owner[j] = Some(i);
                        return true;
                    }
                }
            }
            false
        }
        let adj: Vec<Vec<usize>> =
            truth.iter().map(|&t| (0..found.len()).filter(|&j| found[j].abs_diff(t) <= tol).collect()).collect();
        let mut owner = vec![None; found.len()];
        let mut n = 0;
        for i in 0..truth.len() {
            let mut seen = vec![false; found.len()];
            if augment(i, &adj, &mut seen, &mut owner) {
                n += 1;
            }
        }
        n
    }

    #[test]
    fn hand_made_cases() {
        let s = score(&[10, 50, 90], &[12, 49, 200], 5);
        assert_eq!((s.tp, s.fp, s.fn_), (2, 1, 1));
        assert!((s.f1 - 2.0 / 3.0).abs() < 1e-12);
        // One found boundary cannot serve two true ones.
        let s = score(&[10, 12], &[11], 5);
        assert_eq!((s.tp, s.fp, s.fn_), (1, 0, 1));
        // The greedy must not take the partner a later boundary needs more.
        let s = score(&[10, 16], &[14, 20], 5);
        assert_eq!(s.tp, 2);
        assert_eq!(score(&[], &[], 5).f1, 1.0);
        assert_eq!(score(&[3], &[], 5).f1, 0.0);
        assert_eq!(score(&[], &[3], 5).f1, 0.0);
        assert_eq!(score(&[0], &[u64::MAX], u64::MAX).tp, 1);
        assert_eq!(pairs(&[50, 10], &[49, 12], 5), vec![(10, 12), (50, 49)]);
        let sum = Score::from_counts(1, 1, 0).add(&Score::from_counts(1, 0, 2));
        assert_eq!((sum.tp, sum.fp, sum.fn_), (2, 1, 2));
    }

    proptest! {
        #[test]
        fn a_list_scores_perfectly_against_itself(x in prop::collection::vec(0u64..10_000, 0..60), tol in 0u64..20) {
            let s = score(&x, &x, tol);
            prop_assert_eq!(s.f1, 1.0);
            prop_assert_eq!(s.tp as usize, x.len());
        }

        #[test]
        fn shifting_within_the_tolerance_keeps_it_perfect(
            x in prop::collection::vec(100u64..10_000, 0..60),
            tol in 0u64..10,
            shifts in prop::collection::vec(-10i64..=10, 60),
            common in any::<bool>(),
        ) {
            // The same shift for all (order kept), or one per boundary, each within tol.
            let found: Vec<u64> = x.iter().enumerate().map(|(i, &t)| {
                let d = if common { shifts[0] } else { shifts[i] };
                let d = d.clamp(-(tol as i64), tol as i64);
                (t as i64 + d) as u64
            }).collect();
            let s = score(&x, &found, tol);
            prop_assert_eq!(s.f1, 1.0, "{:?} vs {:?}", x, found);
        }

        #[test]
        fn greedy_is_a_maximum_matching(
            t in prop::collection::vec(0u64..200, 0..14),
            f in prop::collection::vec(0u64..200, 0..14),
            tol in 0u64..15,
        ) {
            let s = score(&t, &f, tol);
            prop_assert_eq!(s.tp, brute(&t, &f, tol));
            prop_assert_eq!(s.tp + s.fn_, t.len() as u64);
            prop_assert_eq!(s.tp + s.fp, f.len() as u64);
            prop_assert!((0.0..=1.0).contains(&s.f1));
            prop_assert!((0.0..=1.0).contains(&s.precision) && (0.0..=1.0).contains(&s.recall));
            // Symmetric in its counts.
            let r = score(&f, &t, tol);
            prop_assert_eq!((r.tp, r.fp, r.fn_), (s.tp, s.fn_, s.fp));
            for (a, b) in pairs(&t, &f, tol) {
                prop_assert!(a.abs_diff(b) <= tol);
            }
        }

        #[test]
        fn never_panics(t in prop::collection::vec(any::<u64>(), 0..30), f in prop::collection::vec(any::<u64>(), 0..30), tol in any::<u64>()) {
            let s = score(&t, &f, tol);
            prop_assert!(s.f1.is_finite());
        }
    }
}
