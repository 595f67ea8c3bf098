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

impl Drop for StepMarginals {
    /// Hands the buffers to [`spare`] for the next marginals built on this thread.
    fn drop(&mut self) {
        spare::keep(std::mem::take(&mut self.means));
        spare::keep(std::mem::take(&mut self.cholesky));
        spare::keep(std::mem::take(&mut self.inverse_diagonals));
        spare::keep(std::mem::take(&mut self.log_normalisers));
    }
}

/// Bytes of [`StepMarginals`] buffers that each thread keeps for reuse after they are dropped
/// (a memory estimate counts them once per worker thread).
pub const KEPT_BYTES_PER_THREAD: usize = 8 << 20;

/// Buffers of dropped [`StepMarginals`], kept per thread for the next ones.
///
/// An E-step builds the marginals of every (segment length, primitive) and drops them once
/// that length is scored: thousands of buffers of up to `n · D²` values per E-step. Freed to
/// the system allocator, the larger ones go back to the kernel and come back as fresh pages
/// (page faults, and the allocator's trimming serialises the worker threads); kept here, they
/// are reused warm. Only the allocation changes: a kept buffer is zeroed like a fresh one, so
/// the marginals are the same value for value.
mod spare {
    use std::cell::RefCell;

    /// At most this many values ([`KEPT_BYTES_PER_THREAD`](super::KEPT_BYTES_PER_THREAD)) are
    /// kept per thread.
    pub(super) const MAX_VALUES: usize = super::KEPT_BYTES_PER_THREAD / 8;

    thread_local! {
        /// The kept buffers and their total capacity.
        static SPARE: RefCell<(Vec<Vec<f64>>, usize)> = const { RefCell::new((Vec::new(), 0)) };
    }

    /// `len` zeros, in a kept buffer when there is one.
    pub(super) fn zeroed(len: usize) -> Vec<f64> {
        let kept = SPARE
            .try_with(|spare| {
                let (buffers, total) = &mut *spare.borrow_mut();
                let buffer = buffers.pop()?;
                *total -= buffer.capacity();
                Some(buffer)
            })
            .ok()
            .flatten();
        match kept {
            Some(mut buffer) => {
                buffer.clear();
                buffer.resize(len, 0.0);
                buffer
            }
            None => vec![0.0; len],
        }
    }

    /// The total capacity kept on this thread.
    #[cfg(test)]
    pub(super) fn kept() -> usize {
        SPARE.with(|spare| spare.borrow().1)
    }

    /// Keeps `buffer` for [`zeroed`] while the thread's kept total stays within [`MAX_VALUES`].
    pub(super) fn keep(buffer: Vec<f64>) {
        let capacity = buffer.capacity();
        if capacity == 0 {
            return;
        }
        // A thread being torn down has no spare list any more; the buffer is then freed.
        let _ = SPARE.try_with(|spare| {
            let (buffers, total) = &mut *spare.borrow_mut();
            if *total + capacity <= MAX_VALUES {
                *total += capacity;
                buffers.push(buffer);
            }
        });
    }
}

impl StepMarginals {
    /// A builder that factorises the step covariances [`TILE`] steps at a time.
    pub(crate) fn build(dims: usize, len: usize) -> Builder {
        Builder {
            marginals: StepMarginals {
                dims,
                len,
                means: spare::zeroed(len * dims),
                cholesky: spare::zeroed(len * dims * dims),
                inverse_diagonals: spare::zeroed(len * dims),
                log_normalisers: spare::zeroed(len),
            },
            factor: vec![[0.0; TILE]; dims * (dims + 1) / 2],
            inverse: vec![[0.0; TILE]; dims],
            pushed: 0,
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
    /// Steps pushed so far.
    pushed: usize,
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
        // 1 while every pivot of the lane so far is positive and finite (NaN fails both
        // comparisons), as numbers so that the check vectorises with the square roots.
        let mut good = [1.0f64; TILE];
        for j in 0..dims {
            let jj = j * (j + 1) / 2;
            let mut diagonal = covariances[jj + j];
            for k in 0..j {
                for (value, &l) in diagonal.iter_mut().zip(&factor[jj + k]) {
                    *value = multiply_add::<FUSED>(-l, l, *value);
                }
            }
            for (value, good) in diagonal.iter_mut().zip(good.iter_mut()) {
                let valid = *value > 0.0 && *value <= f64::MAX;
                *good = if valid { *good } else { 0.0 };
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
        if let Some(i) = good[..len].iter().position(|&g| g == 0.0) {
            return Err(start + i);
        }
        let out = &mut self.marginals;
        let constant = -0.5 * dims as f64 * LN_2PI;
        // ½ ln det C_t = ln Π_i (L_t)_ii, one logarithm of the product per step (all lanes at
        // once) when the product is a normal number (no overflow or underflow), else term by
        // term.
        let mut product = [1.0; TILE];
        for d in 0..dims {
            let diagonal = &factor[d * (d + 1) / 2 + d];
            for (p, &l) in product.iter_mut().zip(diagonal) {
                *p *= l;
            }
        }
        let logs = ln_lanes(&product);
        let rows = start * dims..(start + len) * dims;
        let (out_means, out_inverse) = (
            &mut out.means[rows.clone()],
            &mut out.inverse_diagonals[rows],
        );
        for d in 0..dims {
            for i in 0..len {
                out_means[i * dims + d] = means[d][i];
                out_inverse[i * dims + d] = inverse[d][i];
            }
        }
        let blocks = &mut out.cholesky[start * dims * dims..(start + len) * dims * dims];
        for d in 0..dims {
            let dd = d * (d + 1) / 2;
            for e in 0..=d {
                let lanes = &factor[dd + e];
                for i in 0..len {
                    blocks[i * dims * dims + d * dims + e] = lanes[i];
                }
            }
        }
        for i in 0..len {
            let half_log_det = if product[i].is_normal() {
                logs[i]
            } else {
                (0..dims).map(|d| factor[d * (d + 1) / 2 + d][i].ln()).sum()
            };
            out.log_normalisers[start + i] = constant - half_log_det;
        }
        self.pushed += len;
        Ok(())
    }

    /// The marginals, once every step is pushed.
    pub(crate) fn finish(self) -> StepMarginals {
        debug_assert_eq!(self.pushed, self.marginals.len, "every step is pushed");
        self.marginals
    }
}

/// `ln 2`, split so that `e · LN_2_HIGH` is exact for every binary exponent `e` of a double
/// (its low 21 bits are zero, and `|e| < 2¹¹`), with `LN_2_LOW` holding the rest of `ln 2`
/// beyond a double's precision (fdlibm's `ln2_hi` and `ln2_lo`).
const LN_2_HIGH: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN_2_LOW: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);

/// `ln x` of every lane, for positive normal numbers (other lanes give values that must not be
/// used; the caller checks [`f64::is_normal`]). Branch-free so that a tile's logarithms
/// vectorise: `x = m · 2^e` with `m ∈ [√½, √2)`, `ln x = e ln 2 + ln m`, and with `f = m − 1`
/// (exact), `s = f / (2 + f)`, `|s| ≤ 0.1716`: `ln m = 2 artanh(s) = f − (f²/2 − s (f²/2 + R))`,
/// `R = Σ_{k=1}^{10} 2 s^{2k} / (2k + 1)` (truncation below 10⁻¹⁷ relative). Written as
/// fdlibm's `log` does, so that the exact `f` leads and only small corrections are rounded
/// (accurate near `x = 1`, where the logarithm is small). Within 2 units in the last place of
/// [`f64::ln`] (tested).
#[inline(always)]
pub(crate) fn ln_lanes(x: &Lanes) -> Lanes {
    const MANTISSA: u64 = (1 << 52) - 1;
    const ONE: u64 = 0x3ff0_0000_0000_0000;
    // 2⁵² as a double: adding an integer below 2⁵² into its mantissa converts it exactly.
    const TWO_52: u64 = 0x4330_0000_0000_0000;
    let mut out = [0.0; TILE];
    for (o, &value) in out.iter_mut().zip(x) {
        let bits = value.to_bits();
        let mut m = f64::from_bits((bits & MANTISSA) | ONE);
        let biased = f64::from_bits(TWO_52 | (bits >> 52)) - f64::from_bits(TWO_52);
        let high = m > std::f64::consts::SQRT_2;
        m = if high { 0.5 * m } else { m };
        let e = biased - 1023.0 + if high { 1.0 } else { 0.0 };
        let f = m - 1.0;
        let s = f / (2.0 + f);
        let z = s * s;
        let mut series = 2.0 / 21.0;
        for k in (1..10).rev() {
            series = series * z + 2.0 / (2 * k + 1) as f64;
        }
        let r = z * series;
        let half_square = 0.5 * f * f;
        *o = e * LN_2_HIGH - ((half_square - (s * (half_square + r) + e * LN_2_LOW)) - f);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{Lanes, TILE, ln_lanes};
    use proptest::prelude::*;

    /// Units in the last place between `a` and `b`.
    fn ulps(a: f64, b: f64) -> f64 {
        let spacing = f64::from_bits(b.abs().to_bits() + 1) - b.abs();
        (a - b).abs() / spacing
    }

    fn ln_of(x: f64) -> f64 {
        let lanes: Lanes = [x; TILE];
        ln_lanes(&lanes)[0]
    }

    #[test]
    fn ln_2_splits_into_an_exact_high_part_and_a_low_part() {
        use super::{LN_2_HIGH, LN_2_LOW};
        assert_eq!(LN_2_HIGH.to_bits() & ((1 << 21) - 1), 0);
        assert_eq!(LN_2_HIGH + LN_2_LOW, std::f64::consts::LN_2);
        // The low part holds what the double nearest ln 2 rounds away (under half its ulp).
        let rounded_away = LN_2_HIGH - std::f64::consts::LN_2 + LN_2_LOW;
        assert!(rounded_away != 0.0 && rounded_away.abs() < 0.5 * f64::EPSILON * 0.5);
    }

    #[test]
    fn the_lane_logarithm_agrees_with_the_library_at_the_edges() {
        for x in [
            1.0,
            2.0,
            0.5,
            std::f64::consts::SQRT_2,
            std::f64::consts::FRAC_1_SQRT_2,
            std::f64::consts::E,
            f64::MIN_POSITIVE,
            f64::MAX,
            1.0 + f64::EPSILON,
            1.0 - f64::EPSILON / 2.0,
            1e-300,
            1e300,
        ] {
            let (fast, exact) = (ln_of(x), x.ln());
            assert!(
                fast == exact || ulps(fast, exact) <= 2.0,
                "ln {x:e}: {fast:e} against {exact:e} ({} ulp)",
                ulps(fast, exact)
            );
        }
        assert_eq!(ln_of(1.0), 0.0);
    }

    proptest! {
        #[test]
        fn the_lane_logarithm_is_within_two_ulps_of_the_library(
            mantissa in 1.0f64..2.0,
            exponent in -1022i32..1023,
        ) {
            let x = mantissa * 2f64.powi(exponent);
            prop_assume!(x.is_normal());
            let (fast, exact) = (ln_of(x), x.ln());
            prop_assert!(
                fast == exact || ulps(fast, exact) <= 2.0,
                "ln {x:e}: {fast:e} against {exact:e} ({} ulp)", ulps(fast, exact)
            );
        }

        #[test]
        fn the_lane_logarithm_is_accurate_near_one(offset in -0.3f64..0.4) {
            let x = 1.0 + offset;
            let (fast, exact) = (ln_of(x), x.ln());
            // Near 1 the logarithm is small: its error is relative to itself.
            prop_assert!(
                fast == exact || ulps(fast, exact) <= 2.0,
                "ln {x:e}: {fast:e} against {exact:e} ({} ulp)", ulps(fast, exact)
            );
        }
    }

    /// Marginals of `len` steps in `dims` dimensions whose values depend on `salt`.
    fn salted(dims: usize, len: usize, salt: f64) -> super::StepMarginals {
        let means = (0..len * dims).map(|i| salt + i as f64).collect();
        let mut covariances = vec![0.0; len * dims * dims];
        for t in 0..len {
            for d in 0..dims {
                for e in 0..dims {
                    let value = if d == e { 2.0 + salt + t as f64 } else { 0.5 };
                    covariances[t * dims * dims + d * dims + e] = value;
                }
            }
        }
        super::StepMarginals::from_covariances(dims, len, means, covariances).unwrap()
    }

    /// Buffers kept from dropped marginals (longer ones, holding other values) give the same
    /// marginals as fresh buffers, value for value.
    #[test]
    fn marginals_in_kept_buffers_equal_fresh_ones() {
        // Built first, into fresh buffers (or kept ones of this test thread, zeroed alike).
        let fresh = [salted(3, 5, 0.0), salted(2, 13, 0.25)];
        let expected = fresh.clone();
        drop(fresh);
        for round in 0..3 {
            let stale: Vec<_> = (0..4)
                .map(|i| salted(4, 30 + i, 7.0 + f64::from(round)))
                .collect();
            let cholesky_upper = stale[0].cholesky(0)[1];
            assert_eq!(cholesky_upper, 0.0, "the upper triangle is zero");
            drop(stale);
            let again = [salted(3, 5, 0.0), salted(2, 13, 0.25)];
            assert_eq!(again, expected, "round {round}");
        }
    }

    /// The kept buffers of a thread never hold more than their bound.
    #[test]
    fn kept_buffers_stay_within_their_bound() {
        let big = super::spare::MAX_VALUES / 2 + 1;
        super::spare::keep(vec![1.0; big]);
        super::spare::keep(vec![1.0; big]);
        assert!(super::spare::kept() <= super::spare::MAX_VALUES);
        let zeros = super::spare::zeroed(big + 3);
        assert!(zeros.iter().all(|&v| v == 0.0) && zeros.len() == big + 3);
    }
}
