//! `knn:K` matching: a motion is retrieved for name X when X has the most votes among the K
//! teacher motions nearest to it.
//!
//! Why: on the Shorin-ryu clips the generated keys of names that share words (`Mae Geri Left`,
//! `Yoko Geri Left`, `Hiza Geri Left` all average the pair geri+left) sit closer to each other
//! than the teacher motions of one name do, so assigning a motion to the nearest *generated* key
//! confuses them; the teacher motions themselves keep the names apart. The query is still a
//! name — X's teacher motions and every other teacher motion are the data — but the name must
//! have been taught whole (a name only made of known words has no teacher motion to vote).
//!
//! Distances are the mean level distance of [`Compiled`] patterns (circular on angles), compared
//! exactly ([`nearer`]). The K nearest include every teacher motion tied with the K-th, so the
//! result does not depend on the order teachers are given in. A tie in votes goes to the tied
//! name whose teacher motion is nearest (so that, as in `nearest`, a motion is retrieved for
//! one name: with K = 3 a 1–1–1 vote is common, and retrieving for all three names cost
//! precision); only names tied in votes *and* in that distance all retrieve it.

use super::distance::{nearer, Compiled};
use super::SearchError;
use crate::pattern::Pattern;
use std::cmp::Ordering;

/// Teacher patterns compiled for one part, with the index of the name each carries.
pub(super) struct Voters {
    pub(super) teachers: Vec<(usize, Compiled)>,
    names: usize,
    own: usize,
    k: usize,
}

impl Voters {
    /// `own` is the searched name's index among `names` distinct names.
    pub(super) fn new(teachers: Vec<(usize, Compiled)>, names: usize, own: usize, k: usize) -> Voters {
        Voters { teachers, names, own, k }
    }

    /// The voters for `name` among `teachers`, each pattern compiled by `compile` (`None`:
    /// the part holds no keys, so nothing can be retrieved). All-`-` teachers do not vote.
    pub(super) fn build(
        name: &str,
        teachers: &[(String, Pattern)],
        k: usize,
        mut compile: impl FnMut(&Pattern) -> Result<Option<Compiled>, SearchError>,
    ) -> Result<Option<Voters>, SearchError> {
        if k == 0 {
            return Err(SearchError::BadKnn);
        }
        let (names, idx) = name_indices(teachers);
        let own = names.iter().position(|n| *n == name).ok_or_else(|| SearchError::UnknownName(name.into()))?;
        let mut compiled = Vec::with_capacity(teachers.len());
        for ((_, p), &i) in teachers.iter().zip(&idx) {
            if p.is_blank() {
                continue;
            }
            match compile(p)? {
                Some(c) => compiled.push((i, c)),
                None => return Ok(None),
            }
        }
        Ok(Some(Voters::new(compiled, names.len(), own, k)))
    }

    /// The mean distance to the nearest teacher motion of the searched name when the key's
    /// vote retrieves it, else `None`.
    pub(super) fn retrieves(&self, key: &[u8]) -> Option<f32> {
        let ranked: Vec<(usize, u32, usize)> =
            self.teachers.iter().map(|(n, c)| (*n, c.sum(key), c.defined())).collect();
        let dist = ranked.iter().map(|&(n, s, d)| (n, s as f64, d as f64));
        vote(dist.collect(), self.names, self.own, self.k, |a, b| {
            nearer(a.1 as u32, a.2 as usize, b.1 as u32, b.2 as usize)
        })
    }
}

/// The vote over `(name index, sum, divisor)` distances (mean = sum / divisor), ordered by
/// `cmp`: the K nearest with ties at the K-th, the names with most votes, among them the one
/// with the nearest teacher (all of those tied there too). Returns the own name's nearest mean
/// when it is among the winners.
pub(super) fn vote(
    mut d: Vec<(usize, f64, f64)>,
    names: usize,
    own: usize,
    k: usize,
    cmp: impl Fn(&(usize, f64, f64), &(usize, f64, f64)) -> Ordering,
) -> Option<f32> {
    if d.is_empty() || k == 0 {
        return None;
    }
    d.sort_by(&cmp);
    let kth = d[k.min(d.len()) - 1];
    let mut votes = vec![0usize; names];
    for t in d.iter().take_while(|t| cmp(t, &kth) != Ordering::Greater) {
        votes[t.0] += 1;
    }
    let best = *votes.iter().max().expect("at least one name");
    if votes[own] != best {
        return None;
    }
    // `d` is sorted: the first teacher of a most-voted name is the nearest of them.
    let nearest_winner = d.iter().find(|t| votes[t.0] == best).expect("a winner has a teacher");
    let own_nearest = d.iter().find(|t| t.0 == own).expect("own has votes");
    if cmp(own_nearest, nearest_winner) != Ordering::Equal {
        return None;
    }
    Some(if own_nearest.2 == 0.0 { 0.0 } else { (own_nearest.1 / own_nearest.2) as f32 })
}

/// Name indices of `(name, _)` items: the distinct names in first-seen order, and each item's.
pub(super) fn name_indices<T>(items: &[(String, T)]) -> (Vec<&str>, Vec<usize>) {
    let mut names: Vec<&str> = Vec::new();
    let idx = items
        .iter()
        .map(|(n, _)| match names.iter().position(|x| x == n) {
            Some(i) => i,
            None => {
                names.push(n);
                names.len() - 1
            }
        })
        .collect();
    (names, idx)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn by_mean(a: &(usize, f64, f64), b: &(usize, f64, f64)) -> Ordering {
        (a.1 / a.2).total_cmp(&(b.1 / b.2))
    }

    #[test]
    fn majority_of_the_k_nearest_wins() {
        // Name 0 nearest once, name 1 twice among the three nearest.
        let d = vec![(0, 1.0, 1.0), (1, 2.0, 1.0), (1, 3.0, 1.0), (0, 9.0, 1.0)];
        assert_eq!(vote(d.clone(), 2, 0, 1, by_mean), Some(1.0));
        assert_eq!(vote(d.clone(), 2, 1, 1, by_mean), None);
        assert_eq!(vote(d.clone(), 2, 1, 3, by_mean), Some(2.0));
        assert_eq!(vote(d.clone(), 2, 0, 3, by_mean), None);
        // K past the teachers counts them all: 2 votes each, the tie goes to the nearer name.
        assert_eq!(vote(d.clone(), 2, 0, 10, by_mean), Some(1.0));
        assert_eq!(vote(d, 2, 1, 10, by_mean), None);
        // 1–1–1 among the 3 nearest: the nearest name wins alone.
        let d = vec![(2, 1.5, 1.0), (0, 1.0, 1.0), (1, 2.0, 1.0), (0, 8.0, 1.0)];
        assert_eq!(vote(d.clone(), 3, 0, 3, by_mean), Some(1.0));
        assert_eq!(vote(d.clone(), 3, 1, 3, by_mean), None);
        assert_eq!(vote(d, 3, 2, 3, by_mean), None);
    }

    #[test]
    fn ties_at_the_kth_distance_all_vote() {
        // K = 1, but names 0 and 1 are equally near: tied in votes and in distance, both
        // retrieved, whatever the order of the teachers.
        let d = vec![(1, 2.0, 2.0), (0, 1.0, 1.0), (2, 5.0, 1.0)];
        assert_eq!(vote(d.clone(), 3, 0, 1, by_mean), Some(1.0));
        assert_eq!(vote(d.clone(), 3, 1, 1, by_mean), Some(1.0));
        assert_eq!(vote(d.clone(), 3, 2, 1, by_mean), None);
        let mut r = d;
        r.reverse();
        assert_eq!(vote(r, 3, 1, 1, by_mean), Some(1.0));
        assert_eq!(vote(Vec::new(), 1, 0, 1, by_mean), None);
    }

    #[test]
    fn names_are_indexed_in_first_seen_order() {
        let items = vec![("b".to_string(), ()), ("a".to_string(), ()), ("b".to_string(), ())];
        let (names, idx) = name_indices(&items);
        assert_eq!(names, vec!["b", "a"]);
        assert_eq!(idx, vec![0, 1, 0]);
    }
}
