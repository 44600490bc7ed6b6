//! A tiny portable pseudo-random generator (SplitMix64).
//!
//! The kata, its timing and each actor's style must come out the same on every platform
//! and for every version of `rand` (whose `SmallRng` is explicitly not portable), because
//! teacher data generated on one machine is searched on another. SplitMix64 is enough for
//! choosing moves and small deviations.

/// SplitMix64 state.
#[derive(Clone, Debug)]
pub(crate) struct Mix(u64);

impl Mix {
    pub(crate) fn new(seed: u64) -> Mix {
        Mix(seed ^ 0x9e37_79b9_7f4a_7c15)
    }

    /// A generator for one item of a family (e.g. step `k` of seed `s`): independent
    /// streams without carrying state from item to item.
    pub(crate) fn keyed(seed: u64, a: u64, b: u64) -> Mix {
        let mut m = Mix::new(seed);
        let x = m.next_u64() ^ a.wrapping_mul(0xd6e8_feb8_6659_fd93);
        let mut m = Mix::new(x);
        let y = m.next_u64() ^ b.wrapping_mul(0xa076_1d64_78bd_642f);
        Mix::new(y)
    }

    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub(crate) fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in [lo, hi).
    pub(crate) fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform in [-a, a).
    pub(crate) fn sym(&mut self, a: f32) -> f32 {
        self.range(-a, a)
    }

    /// Uniform index in 0..n (n > 0).
    pub(crate) fn below(&mut self, n: usize) -> usize {
        (((self.next_u64() >> 32) * n as u64) >> 32) as usize
    }

    /// True with probability `p`.
    pub(crate) fn chance(&mut self, p: f32) -> bool {
        self.unit() < p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u64> = (0..4).map(|_| Mix::new(7).next_u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        assert_ne!(Mix::keyed(1, 2, 3).next_u64(), Mix::keyed(1, 3, 2).next_u64());
        let mut m = Mix::new(3);
        assert!((0..1000).all(|_| m.below(5) < 5));
        assert!((0..1000).all(|_| (0.0..1.0).contains(&m.unit())));
    }
}
