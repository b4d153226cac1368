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
