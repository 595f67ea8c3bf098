//! Per-time-step marginals of a primitive for one segment length, cached for scoring.

use std::ops::Range;

use crate::error::{Error, Result, check_finite_matrix};
use crate::promp::multiply_add;
use faer::MatRef;

/// `ln(2π)`.
pub(crate) const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Dimensions up to which [`StepMarginals::log_likelihood`] works in a stack buffer.
const STACK_DIMS: usize = 64;

/// Steps per tile of the factorisation (and of `Promp`'s step moments).
pub(crate) const TILE: usize = 8;

/// A tile of values, one per step.
pub(crate) type Lanes = [f64; TILE];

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
    /// A builder that factorises the step covariances [`TILE`] steps at a time.
    pub(crate) fn build(dims: usize, len: usize) -> Builder {
        Builder {
            marginals: StepMarginals {
                dims,
                len,
                means: Vec::with_capacity(len * dims),
                cholesky: vec![0.0; len * dims * dims],
                inverse_diagonals: Vec::with_capacity(len * dims),
                log_normalisers: Vec::with_capacity(len),
            },
            factor: vec![[0.0; TILE]; dims * (dims + 1) / 2],
            inverse: vec![[0.0; TILE]; dims],
        }
    }

    /// Builds from per-step means (`len × dims`, row-major) and covariances `C_t` (`len` blocks
    /// `dims × dims`, row-major, symmetric) through [`StepMarginals::build`].
    ///
    /// # Errors
    /// The index of the first step whose covariance is not (numerically) positive definite.
    #[cfg(test)]
    pub(crate) fn from_covariances(
        dims: usize,
        len: usize,
        means: Vec<f64>,
        covariances: Vec<f64>,
    ) -> std::result::Result<StepMarginals, usize> {
        let mut builder = StepMarginals::build(dims, len);
        for start in (0..len).step_by(TILE) {
            let count = TILE.min(len - start);
            let lane = |f: &dyn Fn(usize) -> f64| -> Lanes {
                std::array::from_fn(|i| if i < count { f(start + i) } else { 1.0 })
            };
            let tile_means: Vec<Lanes> =
                (0..dims).map(|d| lane(&|t| means[t * dims + d])).collect();
            let mut tile_covariances = Vec::new();
            for d in 0..dims {
                for e in 0..=d {
                    tile_covariances.push(lane(&|t| covariances[t * dims * dims + d * dims + e]));
                }
            }
            builder.push::<false>(start, count, &tile_means, &tile_covariances)?;
        }
        Ok(builder.finish())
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

    /// `1 / (L_t)_ii` of step `t` (length `D`).
    pub(crate) fn inverse_diagonal(&self, t: usize) -> &[f64] {
        &self.inverse_diagonals[t * self.dims..(t + 1) * self.dims]
    }

    /// `-½ (D ln 2π + ln det C_t)` of step `t`.
    pub(crate) fn log_normaliser(&self, t: usize) -> f64 {
        self.log_normalisers[t]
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

/// [`StepMarginals`] under construction, a tile of [`TILE`] steps at a time.
pub(crate) struct Builder {
    marginals: StepMarginals,
    /// The factor of the current tile, `L[q(d, e)][i]` for `e ≤ d`, `q(d, e) = d(d+1)/2 + e`.
    factor: Vec<Lanes>,
    /// `1 / L[q(d, d)]` of the current tile.
    inverse: Vec<Lanes>,
}

impl Builder {
    /// Factorises the steps `start .. start + len` (`len ≤ TILE`, tiles in order) from their
    /// means `means[d][i]` and covariances `covariances[q(d, e)][i]`: `C_t = L_t L_tᵀ` by
    /// Cholesky–Banachiewicz on every lane at once, `1 / (L_t)_ii` and the log-normaliser
    /// `−½ (D ln 2π + ln det C_t)`, `ln det C_t = 2 Σ_i ln (L_t)_ii`. Lanes past `len` are
    /// ignored.
    ///
    /// # Errors
    /// The first step of the tile whose covariance is not (numerically) positive definite.
    #[inline(always)]
    pub(crate) fn push<const FUSED: bool>(
        &mut self,
        start: usize,
        len: usize,
        means: &[Lanes],
        covariances: &[Lanes],
    ) -> std::result::Result<(), usize> {
        let dims = self.marginals.dims;
        let (factor, inverse) = (&mut self.factor, &mut self.inverse);
        let mut bad = [false; TILE];
        for j in 0..dims {
            let jj = j * (j + 1) / 2;
            let mut diagonal = covariances[jj + j];
            for k in 0..j {
                for (value, &l) in diagonal.iter_mut().zip(&factor[jj + k]) {
                    *value = multiply_add::<FUSED>(-l, l, *value);
                }
            }
            for (value, bad) in diagonal.iter_mut().zip(bad.iter_mut()) {
                *bad |= !(*value > 0.0 && value.is_finite());
                *value = value.sqrt();
            }
            for (inv, &pivot) in inverse[j].iter_mut().zip(&diagonal) {
                *inv = 1.0 / pivot;
            }
            factor[jj + j] = diagonal;
            for r in (j + 1)..dims {
                let rr = r * (r + 1) / 2;
                let mut value = covariances[rr + j];
                for k in 0..j {
                    let (row, column) = (&factor[rr + k], &factor[jj + k]);
                    for ((v, &a), &b) in value.iter_mut().zip(row).zip(column) {
                        *v = multiply_add::<FUSED>(-a, b, *v);
                    }
                }
                for (v, &pivot) in value.iter_mut().zip(&diagonal) {
                    *v /= pivot;
                }
                factor[rr + j] = value;
            }
        }
        if let Some(i) = bad[..len].iter().position(|&b| b) {
            return Err(start + i);
        }
        let out = &mut self.marginals;
        let constant = -0.5 * dims as f64 * LN_2PI;
        for i in 0..len {
            let t = start + i;
            out.means.extend(means.iter().map(|lanes| lanes[i]));
            let block = &mut out.cholesky[t * dims * dims..(t + 1) * dims * dims];
            let mut product = 1.0;
            for d in 0..dims {
                let dd = d * (d + 1) / 2;
                block[d * dims..d * dims + d + 1]
                    .iter_mut()
                    .zip(&factor[dd..=dd + d])
                    .for_each(|(slot, lanes)| *slot = lanes[i]);
                product *= factor[dd + d][i];
                out.inverse_diagonals.push(inverse[d][i]);
            }
            // ½ ln det C_t as one logarithm of the product when that is a normal number (no
            // overflow or underflow), else term by term.
            let half_log_det = if product.is_normal() {
                product.ln()
            } else {
                (0..dims).map(|d| factor[d * (d + 1) / 2 + d][i].ln()).sum()
            };
            out.log_normalisers.push(constant - half_log_det);
        }
        Ok(())
    }

    /// The marginals, once every step is pushed.
    pub(crate) fn finish(self) -> StepMarginals {
        debug_assert_eq!(
            self.marginals.means.len(),
            self.marginals.len * self.marginals.dims
        );
        self.marginals
    }
}
