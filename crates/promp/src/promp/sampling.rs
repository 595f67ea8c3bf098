//! Sampling weights and trajectories from a primitive.

use faer::Mat;
use rand_distr::{Distribution, StandardNormal};

use super::{Promp, check_len};
use crate::basis::{Basis, phase};
use crate::error::Result;

impl Promp {
    /// `count` weight samples `w = μ + L ξ`, `ξ ~ N(0, I)`, as rows of a `count × D·B` matrix.
    /// Deterministic for a seeded `rng` (normals drawn row by row).
    pub fn sample_weights<R: rand::Rng + ?Sized>(&self, rng: &mut R, count: usize) -> Mat<f64> {
        let size = self.weights_len();
        let mut samples = Mat::<f64>::zeros(count, size);
        let mut standard = vec![0.0; size];
        for i in 0..count {
            for slot in standard.iter_mut() {
                *slot = StandardNormal.sample(rng);
            }
            for j in 0..size {
                let mut value = self.mean[j];
                for k in 0..=j {
                    value += self.cholesky[(j, k)] * standard[k];
                }
                samples[(i, j)] = value;
            }
        }
        samples
    }

    /// One trajectory of `n` steps (`n × D`): a weight sample `w`, then `y_t = Φ_tᵀ w`, plus
    /// `N(0, Σ_y)` noise per step when `with_noise`.
    ///
    /// # Errors
    /// [`Error::TooShort`](crate::Error::TooShort) if `n < 2`.
    pub fn sample_trajectory<R: rand::Rng + ?Sized>(
        &self,
        rng: &mut R,
        n: usize,
        with_noise: bool,
    ) -> Result<Mat<f64>> {
        check_len(n)?;
        let weights = self.sample_weights(rng, 1);
        let size = self.basis.count();
        let mut values = vec![0.0; size];
        let mut trajectory = Mat::<f64>::zeros(n, self.dims);
        for t in 0..n {
            self.basis.eval(phase(t, n), &mut values);
            for d in 0..self.dims {
                let mut value: f64 = (0..size)
                    .map(|b| values[b] * weights[(0, d * size + b)])
                    .sum();
                if with_noise {
                    let standard: f64 = StandardNormal.sample(rng);
                    value += self.noise[d].sqrt() * standard;
                }
                trajectory[(t, d)] = value;
            }
        }
        Ok(trajectory)
    }
}
