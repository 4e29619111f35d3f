//! Seeded pseudo-random values for the library's unit tests: uniform in `[-0.5, 0.5)` from a
//! 64-bit linear congruential sequence, so every test builds the same data on every machine
//! without a random-number crate in its setup.

/// A generator of uniform values in `[-0.5, 0.5)` starting from `seed`.
pub(crate) fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

/// The first `count` values of [`uniform`]`(seed)`.
pub(crate) fn values(count: usize, seed: u64) -> Vec<f64> {
    let mut next = uniform(seed);
    (0..count).map(|_| next()).collect()
}
