//! Seeded generators that mimic the paper's three experiments, with ground truth.
//!
//! All movements are built from overlapping minimum-jerk sub-movements (Flash & Hogan 1985):
//! the position is `p(t) = p₀ + Σ_k d_k · σ((t − t_k)/D_k)` with the minimum-jerk profile
//! `σ(τ) = 10τ³ − 15τ⁴ + 6τ⁵` on `[0, 1]`. Overlapping sub-movements give smooth paths whose
//! curvature and speed have several interior extrema, as natural writing and reaching do.

mod chair;
mod exact;
mod tennis;
mod writing;

pub use chair::{CHAIR_DT, chair_assembly};
pub use exact::{EXACT_DT, ordered_phases, swings_with_waits, unordered_primitives};
pub use tennis::{TENNIS_DT, table_tennis, table_tennis_swings};
pub use writing::{WRITING_DT, WRITING_TAILS, writing, writing_tail_variants};

use faer::Mat;
use rand::Rng;
use rand_distr::{Distribution, Normal};

/// Minimum-jerk position profile on `[0, 1]`, clamped outside.
pub(crate) fn minimum_jerk(tau: f64) -> f64 {
    let tau = tau.clamp(0.0, 1.0);
    tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
}

/// One minimum-jerk sub-movement: displacement `displacement` over `start .. start + duration`.
#[derive(Clone, Debug)]
pub(crate) struct SubMovement {
    pub start: f64,
    pub duration: f64,
    pub displacement: Vec<f64>,
}

impl SubMovement {
    pub fn end(&self) -> f64 {
        self.start + self.duration
    }
}

/// Sample `origin + Σ_k d_k σ((t − t_k)/D_k)` at `t = i·dt`, `i = 0 .. samples`.
pub(crate) fn render(
    origin: &[f64],
    movements: &[SubMovement],
    samples: usize,
    dt: f64,
) -> Mat<f64> {
    let dims = origin.len();
    let mut data = Mat::<f64>::zeros(samples, dims);
    for i in 0..samples {
        for d in 0..dims {
            data[(i, d)] = origin[d];
        }
    }
    for movement in movements {
        // Only samples after the start change; after the end the full displacement applies.
        let first = ((movement.start / dt).floor().max(0.0) as usize).min(samples);
        for i in first..samples {
            let s = minimum_jerk((i as f64 * dt - movement.start) / movement.duration);
            for d in 0..dims {
                data[(i, d)] += movement.displacement[d] * s;
            }
        }
    }
    data
}

/// Add i.i.d. Gaussian noise of standard deviation `std` to every entry.
pub(crate) fn add_noise<R: Rng>(data: &mut Mat<f64>, std: f64, rng: &mut R) {
    let normal = Normal::new(0.0, std).expect("noise standard deviation is finite and >= 0");
    for j in 0..data.ncols() {
        for i in 0..data.nrows() {
            data[(i, j)] += normal.sample(rng);
        }
    }
}

/// Sample index nearest to time `t`, clamped strictly inside `(0, samples − 1)`.
pub(crate) fn interior_index(t: f64, dt: f64, samples: usize) -> usize {
    ((t / dt).round() as usize).clamp(1, samples.saturating_sub(2).max(1))
}

/// Windows `(from, to)` in seconds as rows ([`interior_index`] of each end).
pub(crate) fn interior_windows(
    windows: &[(f64, f64)],
    dt: f64,
    samples: usize,
) -> Vec<(usize, usize)> {
    windows
        .iter()
        .map(|&(from, to)| {
            (
                interior_index(from, dt, samples),
                interior_index(to, dt, samples),
            )
        })
        .collect()
}

/// Number of samples covering `0 ..= end` at interval `dt`.
pub(crate) fn samples_until(end: f64, dt: f64) -> usize {
    (end / dt).ceil() as usize + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_jerk_profile_closed_form() {
        assert_eq!(minimum_jerk(-1.0), 0.0);
        assert_eq!(minimum_jerk(0.0), 0.0);
        assert_eq!(minimum_jerk(1.0), 1.0);
        assert_eq!(minimum_jerk(2.0), 1.0);
        assert!((minimum_jerk(0.5) - 0.5).abs() < 1e-15);
        // Symmetry σ(τ) + σ(1 − τ) = 1 and zero velocity at the ends (finite differences).
        for k in 0..=100 {
            let tau = k as f64 / 100.0;
            assert!((minimum_jerk(tau) + minimum_jerk(1.0 - tau) - 1.0).abs() < 1e-12);
        }
        let h = 1e-5;
        assert!((minimum_jerk(h) - minimum_jerk(0.0)) / h < 1e-8);
        // Peak velocity 1.875 at τ = 1/2 (σ' = 30τ²(1−τ)²).
        let v = (minimum_jerk(0.5 + h) - minimum_jerk(0.5 - h)) / (2.0 * h);
        assert!((v - 1.875).abs() < 1e-6);
    }

    #[test]
    fn render_reaches_the_sum_of_displacements() {
        let movements = vec![
            SubMovement {
                start: 0.1,
                duration: 0.5,
                displacement: vec![1.0, 2.0],
            },
            SubMovement {
                start: 0.4,
                duration: 0.3,
                displacement: vec![-3.0, 0.5],
            },
        ];
        let data = render(&[10.0, 20.0], &movements, 101, 0.01);
        assert_eq!(data[(0, 0)], 10.0);
        assert!((data[(100, 0)] - 8.0).abs() < 1e-12);
        assert!((data[(100, 1)] - 22.5).abs() < 1e-12);
        // At t = 0.35 only the first movement is active: σ(0.5) = 0.5.
        assert!((data[(35, 0)] - 10.5).abs() < 1e-12);
    }
}
