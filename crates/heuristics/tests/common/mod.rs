//! Synthetic trajectories with known boundaries.
#![allow(dead_code)]

use faer::Mat;

/// Minimum-jerk profile `10 s³ − 15 s⁴ + 6 s⁵` on `s ∈ [0, 1]`.
pub fn minimum_jerk(s: f64) -> f64 {
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

/// Concatenated minimum-jerk strokes: stroke `k` moves by `displacements[k]` (a D-vector) over
/// `durations[k]` samples, optionally followed by `rest` samples standing still. Returns the
/// trajectory and the boundaries (sample where each stroke ends and the next starts; for
/// rests, the first and last sample of each rest run).
pub fn strokes(
    durations: &[usize],
    displacements: &[Vec<f64>],
    rest: usize,
) -> (Mat<f64>, Vec<usize>) {
    let dims = displacements[0].len();
    let mut rows: Vec<Vec<f64>> = vec![vec![0.0; dims]];
    let mut boundaries = Vec::new();
    for (k, (&duration, displacement)) in durations.iter().zip(displacements).enumerate() {
        let start = rows.last().unwrap().clone();
        for step in 1..=duration {
            let s = minimum_jerk(step as f64 / duration as f64);
            rows.push((0..dims).map(|d| start[d] + s * displacement[d]).collect());
        }
        if k + 1 < durations.len() {
            boundaries.push(rows.len() - 1);
            if rest > 0 {
                let end = rows.last().unwrap().clone();
                for _ in 0..rest {
                    rows.push(end.clone());
                }
                boundaries.push(rows.len() - 1);
            }
        }
    }
    let trajectory = Mat::from_fn(rows.len(), dims, |t, d| rows[t][d]);
    (trajectory, boundaries)
}

/// Asserts that `found` and `expected` pair up one to one within `tolerance` samples.
pub fn assert_matches(found: &[usize], expected: &[usize], tolerance: usize) {
    assert_eq!(
        found.len(),
        expected.len(),
        "found {found:?}, expected {expected:?}"
    );
    for (f, e) in found.iter().zip(expected) {
        assert!(
            f.abs_diff(*e) <= tolerance,
            "found {found:?}, expected {expected:?} (tolerance {tolerance})"
        );
    }
}
