//! Small deterministic helpers for tests and benchmarks across the crates.

/// `n` pseudo-random numbers in `[lo, hi)` from `seed` (a 64-bit LCG): the
/// same sequence on every machine, so tests and benchmarks are repeatable.
pub fn pseudo_random(n: usize, lo: f64, hi: f64, seed: u64) -> Vec<f64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            lo + (hi - lo) * ((s >> 11) as f64 / (1u64 << 53) as f64)
        })
        .collect()
}

/// [`pseudo_random`] without an end: the same numbers in the same order,
/// as many as a test asks for (a fixed-length list that runs out would
/// hand a test the same fallback value from then on).
pub struct PseudoRandom {
    state: u64,
    lo: f64,
    hi: f64,
}

impl PseudoRandom {
    pub fn new(lo: f64, hi: f64, seed: u64) -> Self {
        Self { state: seed, lo, hi }
    }

    /// The next number in `[lo, hi)`.
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> f64 {
        self.state = self.state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        self.lo + (self.hi - self.lo) * ((self.state >> 11) as f64 / (1u64 << 53) as f64)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_endless_sequence_is_the_list_and_goes_on() {
        let list = super::pseudo_random(1000, -1.0, 1.0, 7);
        let mut it = super::PseudoRandom::new(-1.0, 1.0, 7);
        let first: Vec<f64> = (0..1000).map(|_| it.next()).collect();
        assert_eq!(first, list);
        let more: Vec<f64> = (0..1000).map(|_| it.next()).collect();
        assert!(more.iter().all(|x| (-1.0..1.0).contains(x)) && more.windows(2).all(|w| w[0] != w[1]));
    }
}
