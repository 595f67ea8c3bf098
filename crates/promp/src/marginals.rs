//! Per-time-step marginals of a primitive for one segment length, cached for scoring.

use std::ops::Range;

use crate::error::{Error, Result, check_finite_matrix};
use crate::linalg::cholesky_in_place;
use faer::MatRef;

/// `ln(2π)`.
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Dimensions up to which [`StepMarginals::log_likelihood`] works in a stack buffer.
const STACK_DIMS: usize = 64;

/// Everything the per-step likelihood needs for one `(n, primitive)` pair:
/// `p(s_t | θ) = N(s_t | Φ_tᵀ μ, C_t)` with `C_t = Φ_tᵀ Σ Φ_t + Σ_y` (paper, section "Movement
/// Primitive Representation", with the observation noise `Σ_y` added), for `t = 0..n` at
/// phase `z_t = t / (n - 1)`: the means, the Cholesky factors `C_t = L_t L_tᵀ` and the
/// log-normalisers `-½ (D ln 2π + ln det C_t)`, `ln det C_t = 2 Σ ln (L_t)_ii`.
#[derive(Clone, Debug, PartialEq)]
pub struct StepMarginals {
    dims: usize,
    len: usize,
    /// `len × dims`, row-major.
    means: Vec<f64>,
    /// `len` blocks of `dims × dims`, row-major, lower triangular.
    cholesky: Vec<f64>,
    /// `len × dims`: `1 / (L_t)_ii`.
    inverse_diagonals: Vec<f64>,
    /// `len`: `-½ (D ln 2π + ln det C_t)`.
    log_normalisers: Vec<f64>,
}

impl StepMarginals {
    /// Builds from per-step means (`len × dims`, row-major) and covariances `C_t` (`len` blocks
    /// `dims × dims`, row-major, symmetric), factorising each in place, `C_t = L_t L_tᵀ`
    /// (Cholesky–Banachiewicz).
    ///
    /// # Errors
    /// The index of the first step whose covariance is not (numerically) positive definite.
    pub(crate) fn from_covariances(
        dims: usize,
        len: usize,
        means: Vec<f64>,
        mut cholesky: Vec<f64>,
    ) -> std::result::Result<StepMarginals, usize> {
        debug_assert_eq!(means.len(), len * dims);
        debug_assert_eq!(cholesky.len(), len * dims * dims);
        for (t, block) in cholesky.chunks_exact_mut(dims * dims).enumerate() {
            if !cholesky_in_place(block, dims) {
                return Err(t);
            }
        }
        // A separate pass: independent steps, so the logarithms and divisions overlap.
        let mut inverse_diagonals = Vec::with_capacity(len * dims);
        let mut log_normalisers = Vec::with_capacity(len);
        let constant = -0.5 * dims as f64 * LN_2PI;
        for block in cholesky.chunks_exact(dims * dims) {
            // ½ ln det C_t = Σ_i ln (L_t)_ii, as one logarithm of the product when that is a
            // normal number (no overflow or underflow), else term by term.
            let mut product = 1.0;
            for diagonal in block.iter().step_by(dims + 1) {
                product *= diagonal;
                inverse_diagonals.push(1.0 / diagonal);
            }
            let half_log_det = if product.is_normal() {
                product.ln()
            } else {
                block.iter().step_by(dims + 1).map(|d| d.ln()).sum()
            };
            log_normalisers.push(constant - half_log_det);
        }
        Ok(StepMarginals {
            dims,
            len,
            means,
            cholesky,
            inverse_diagonals,
            log_normalisers,
        })
    }

    /// Number of time steps `n`.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always `false`: marginals cover at least two time steps.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Number of dimensions `D`.
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// Mean `Φ_tᵀ μ` of step `t` (length `D`).
    ///
    /// # Panics
    /// If `t >= len()`.
    pub fn mean(&self, t: usize) -> &[f64] {
        &self.means[t * self.dims..(t + 1) * self.dims]
    }

    /// Lower Cholesky factor `L_t` of step `t`, row-major `D × D`.
    ///
    /// # Panics
    /// If `t >= len()`.
    pub fn cholesky(&self, t: usize) -> &[f64] {
        let block = self.dims * self.dims;
        &self.cholesky[t * block..(t + 1) * block]
    }

    /// `ln det C_t` of step `t`.
    ///
    /// # Panics
    /// If `t >= len()`.
    pub fn log_det(&self, t: usize) -> f64 {
        -2.0 * self.log_normalisers[t] - self.dims as f64 * LN_2PI
    }

    /// `Σ_{t ∈ scored} ln N(s_t | Φ_tᵀ μ, C_t)` (the log of `p(s | θ)` restricted to the
    /// scored rows). The hot path: no allocation for `D ≤ 64`, no finiteness check.
    ///
    /// Returns NaN if `segment` is not `len() × dims()` or `scored` is not inside `0..len()`;
    /// use [`Self::checked_log_likelihood`] for a typed error instead.
    pub fn log_likelihood(&self, segment: MatRef<'_, f64>, scored: Range<usize>) -> f64 {
        let dims = self.dims;
        if segment.nrows() != self.len
            || segment.ncols() != dims
            || scored.start > scored.end
            || scored.end > self.len
        {
            return f64::NAN;
        }
        let mut stack = [0.0f64; STACK_DIMS];
        let mut heap = Vec::new();
        let whitened: &mut [f64] = if dims <= STACK_DIMS {
            &mut stack[..dims]
        } else {
            heap.resize(dims, 0.0);
            &mut heap
        };
        let mut total = 0.0;
        for t in scored {
            let mean = &self.means[t * dims..(t + 1) * dims];
            let lower = &self.cholesky[t * dims * dims..(t + 1) * dims * dims];
            let inverse_diagonal = &self.inverse_diagonals[t * dims..(t + 1) * dims];
            let row = segment.row(t);
            let mut quadratic = 0.0;
            // Forward substitution L x = s_t - μ_t; the quadratic form is xᵀx.
            for i in 0..dims {
                let mut value = row[i] - mean[i];
                let lower_row = &lower[i * dims..i * dims + i];
                for (l, x) in lower_row.iter().zip(whitened.iter()) {
                    value -= l * x;
                }
                value *= inverse_diagonal[i];
                whitened[i] = value;
                quadratic += value * value;
            }
            total += self.log_normalisers[t] - 0.5 * quadratic;
        }
        total
    }

    /// [`Self::log_likelihood`] with validation.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for a segment that is not `len() × dims()`,
    /// [`Error::InvalidRange`] for `scored` outside `0..len()`, [`Error::NonFinite`] for NaN or
    /// infinite samples.
    pub fn checked_log_likelihood(
        &self,
        segment: MatRef<'_, f64>,
        scored: Range<usize>,
    ) -> Result<f64> {
        if segment.nrows() != self.len {
            return Err(Error::DimensionMismatch {
                what: "segment rows",
                expected: self.len,
                found: segment.nrows(),
            });
        }
        if segment.ncols() != self.dims {
            return Err(Error::DimensionMismatch {
                what: "segment columns",
                expected: self.dims,
                found: segment.ncols(),
            });
        }
        if scored.start > scored.end || scored.end > self.len {
            return Err(Error::InvalidRange {
                start: scored.start,
                end: scored.end,
                rows: self.len,
            });
        }
        check_finite_matrix("segment", segment)?;
        Ok(self.log_likelihood(segment, scored))
    }
}
