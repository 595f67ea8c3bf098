//! Helpers shared by the integration tests.

/// Uniform pseudo-random numbers in `[0, 1)` for fixed test inputs (a tiny LCG: no dependence
/// on the code under test).
pub fn pseudo_random(seed: u64, count: usize) -> Vec<f64> {
    let mut state = seed;
    (0..count)
        .map(|_| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        })
        .collect()
}
