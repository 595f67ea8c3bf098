//! The two inner loops of the semi-Markov messages: per-column log-sum-exp of a small block
//! (the segment sums, `O(|A| · K)` in all) and the `K × K` transition sums once per cut
//! point.

use promp::log_sum_exp_iter;

/// A log-value below which `exp` leaves the normal range of `f64` with a safe margin
/// (`e^−600 ≈ 3 · 10⁻²⁶¹`; subnormals start at `e^−708`).
const NORMAL_RANGE: f64 = -600.0;

/// Scratch for the per-column log-sum-exp of a `rows × width` row-major block,
/// `out[k] = logsumexp_r values[r · width + k]`, in two passes (column maxima, then the
/// shifted sums), without allocating per call. After a call it holds the shifted
/// exponentials `exp(values[r · width + k] − max_k)` and the maxima, for the marginals.
pub(super) struct ColumnSums {
    values: Vec<f64>,
    maxima: Vec<f64>,
    rows: usize,
}

impl ColumnSums {
    pub(super) fn new(width: usize) -> Self {
        Self {
            values: Vec::new(),
            maxima: vec![f64::NEG_INFINITY; width],
            rows: 0,
        }
    }

    /// Fills `rows` rows of `out.len()` values with `fill(row, slice)`, then writes the
    /// per-column log-sum-exp to `out`: `max + ln Σ exp(v − max)`, the same sum in the same
    /// order as [`promp::log_sum_exp`] of the column. A column of `−∞` gives `−∞`, one
    /// holding `+∞` gives `+∞` (an overflow, caught by the caller).
    pub(super) fn log_sum_exp(
        &mut self,
        rows: usize,
        mut fill: impl FnMut(usize, &mut [f64]),
        out: &mut [f64],
    ) {
        let width = out.len();
        if self.values.len() < rows * width {
            self.values.resize(rows * width, 0.0);
        }
        self.rows = rows;
        let values = &mut self.values[..rows * width];
        for (row, slice) in values.chunks_exact_mut(width).enumerate() {
            fill(row, slice);
        }
        let maxima = &mut self.maxima[..width];
        maxima.fill(f64::NEG_INFINITY);
        for row in values.chunks_exact(width) {
            for (max, &value) in maxima.iter_mut().zip(row) {
                *max = max.max(value);
            }
        }
        out.fill(0.0);
        for row in values.chunks_exact_mut(width) {
            for ((sum, &max), value) in out.iter_mut().zip(maxima.iter()).zip(row) {
                *value = (*value - max).exp();
                *sum += *value;
            }
        }
        for (out, &max) in out.iter_mut().zip(maxima.iter()) {
            *out = if max.is_finite() { max + out.ln() } else { max };
        }
    }

    /// `(exp(values[r · width + k] − max_k), max_k)` of the last call: the shifted
    /// exponentials (NaN in a column whose maximum is not finite) and the column maxima.
    pub(super) fn exponentials(&self) -> (&[f64], &[f64]) {
        let width = self.maxima.len();
        (&self.values[..self.rows * width], &self.maxima)
    }
}

/// One way through the `K × K` block of `log A`: `out[k] = logsumexp_{k'} (log M[k, k'] +
/// values[k'])` with `M[k, k'] = A[k', k]` (into a label: the entering message `G`) or
/// `M[k, k'] = A[k, k']` (out of a label: the backward message `H`).
///
/// Done with `K` exponentials instead of `K²`: `out[k] = m + μ_k + ln Σ_{k'} exp(values[k'] − m)
/// · exp(log M[k, k'] − μ_k)` with `m = max values` and `μ_k = max_{k'} log M[k, k']`, the
/// second factors computed once per model. Exact to rounding when the largest term
/// `t_k = max_{k'} (log M[k, k'] + values[k'])` has `t_k − m − μ_k ≥ −600`: every factor of a
/// term that matters is then a normal number, and a term whose factor underflows is below
/// `e^−108` of the sum. Otherwise (a label far below the best one, reachable only through a
/// heavily penalised transition) the row falls back to the log-space sum.
pub(super) struct Mixing {
    width: usize,
    /// `log M`, row-major `K × K` (output label, input label).
    log: Vec<f64>,
    /// `μ_k`, per output label.
    max: Vec<f64>,
    /// `exp(log M[k, k'] − μ_k)` (0 for a row of `−∞`).
    scaled: Vec<f64>,
    /// `exp(values[k'] − m)` of the last [`Self::prepare`].
    exponentials: Vec<f64>,
    /// `m = max values` of the last [`Self::prepare`].
    values_max: f64,
}

impl Mixing {
    /// `M[k, k'] = log_table[k' · (K+1) + k]` when `into` (columns of `A`), else
    /// `log_table[k · (K+1) + k']` (rows of `A`).
    pub(super) fn new(log_table: &[f64], labels: usize, into: bool) -> Self {
        let stride = labels + 1;
        let log: Vec<f64> = (0..labels * labels)
            .map(|n| {
                let (k, other) = (n / labels, n % labels);
                if into {
                    log_table[other * stride + k]
                } else {
                    log_table[k * stride + other]
                }
            })
            .collect();
        let max: Vec<f64> = log
            .chunks_exact(labels)
            .map(|row| row.iter().copied().fold(f64::NEG_INFINITY, f64::max))
            .collect();
        let scaled = log
            .chunks_exact(labels)
            .zip(&max)
            .flat_map(|(row, &mu)| {
                row.iter()
                    .map(move |&a| if mu.is_finite() { (a - mu).exp() } else { 0.0 })
            })
            .collect();
        Self {
            width: labels,
            log,
            max,
            scaled,
            exponentials: vec![0.0; labels],
            values_max: f64::NEG_INFINITY,
        }
    }

    /// Computes `m = max values` and the `K` exponentials `exp(values[k'] − m)` that
    /// [`Self::apply`] and [`Self::weights`] use.
    pub(super) fn prepare(&mut self, values: &[f64]) {
        let m = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        self.values_max = m;
        if m.is_finite() {
            for (e, &v) in self.exponentials.iter_mut().zip(values) {
                *e = (v - m).exp();
            }
        }
    }

    /// `out[k] = logsumexp_{k'} (log M[k, k'] + values[k'])` (see the type).
    pub(super) fn apply(&mut self, values: &[f64], out: &mut [f64]) {
        self.prepare(values);
        let m = self.values_max;
        if !m.is_finite() {
            // All −∞ (or an overflow, +∞, caught by the caller).
            out.fill(m);
            return;
        }
        for (k, out) in out.iter_mut().enumerate() {
            let log_row = &self.log[k * self.width..(k + 1) * self.width];
            let largest = log_row
                .iter()
                .zip(values)
                .map(|(a, v)| a + v)
                .fold(f64::NEG_INFINITY, f64::max);
            let mu = self.max[k];
            *out = if largest == f64::NEG_INFINITY {
                f64::NEG_INFINITY
            } else if largest - m - mu >= NORMAL_RANGE {
                let scaled_row = &self.scaled[k * self.width..(k + 1) * self.width];
                let sum: f64 = scaled_row
                    .iter()
                    .zip(&self.exponentials)
                    .map(|(a, e)| a * e)
                    .sum();
                m + mu + sum.ln()
            } else {
                log_sum_exp_iter(log_row.iter().zip(values).map(|(a, v)| a + v))
            };
        }
    }

    /// The conditional probabilities behind one output of [`Self::apply`]:
    /// `weights[k'] = exp(log M[k, k'] + values[k'] − out_k)` with `out_k = logsumexp_{k'}
    /// (log M[k, k'] + values[k'])` passed in as `total` (a distribution over `k'`), each to
    /// full relative precision: the scaled product where both of its factors and the product
    /// are normal numbers, the log-space exponential otherwise. `values` must be those of the
    /// last [`Self::prepare`] (whose exponentials are reused), and `total` finite.
    pub(super) fn weights(&self, k: usize, values: &[f64], total: f64, weights: &mut [f64]) {
        let m = self.values_max;
        let mu = self.max[k];
        let log_row = &self.log[k * self.width..(k + 1) * self.width];
        let scaled_row = &self.scaled[k * self.width..(k + 1) * self.width];
        // exp(log M + v − total) = scaled · e · exp(m + μ − total).
        let shift = m + mu - total;
        let scale = shift.exp();
        let fast = shift.abs() <= -NORMAL_RANGE;
        for ((((weight, &a), &s), &v), &e) in weights
            .iter_mut()
            .zip(log_row)
            .zip(scaled_row)
            .zip(values)
            .zip(&self.exponentials)
        {
            let exponent = a - mu + v - m;
            *weight = if exponent == f64::NEG_INFINITY {
                0.0
            } else if fast && exponent >= NORMAL_RANGE {
                (s * e * scale).min(1.0)
            } else {
                (a + v - total).exp().min(1.0)
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(seed: u64, count: usize, spread: f64) -> Vec<f64> {
        let mut state = seed;
        (0..count)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = (state >> 11) as f64 / (1u64 << 53) as f64;
                if u < 0.15 {
                    f64::NEG_INFINITY
                } else {
                    -spread * u
                }
            })
            .collect()
    }

    #[test]
    fn column_sums_match_log_sum_exp_per_column() {
        for width in [1, 3, 16, 40] {
            let mut columns = ColumnSums::new(width);
            let rows = 5;
            let block = values(width as u64, rows * width, 2000.0);
            let mut out = vec![0.0; width];
            columns.log_sum_exp(
                rows,
                |r, row| row.copy_from_slice(&block[r * width..(r + 1) * width]),
                &mut out,
            );
            let (exponentials, maxima) = columns.exponentials();
            for k in 0..width {
                let column: Vec<f64> = (0..rows).map(|r| block[r * width + k]).collect();
                assert_eq!(
                    out[k],
                    promp::log_sum_exp(&column),
                    "width {width} column {k}"
                );
                if maxima[k].is_finite() {
                    for r in 0..rows {
                        let expected = (column[r] - maxima[k]).exp();
                        assert_eq!(exponentials[r * width + k], expected);
                    }
                }
            }
        }
        let mut columns = ColumnSums::new(2);
        let mut out = [0.0; 2];
        let block = [f64::INFINITY, f64::NEG_INFINITY, 1.0, f64::NEG_INFINITY];
        columns.log_sum_exp(
            2,
            |r, row| row.copy_from_slice(&block[2 * r..2 * r + 2]),
            &mut out,
        );
        assert_eq!(out, [f64::INFINITY, f64::NEG_INFINITY]);
    }

    /// Against the direct log-space sums, for spreads from a few nats (the scaled path) to
    /// thousands (the fallback), and with forbidden entries.
    #[test]
    fn mixing_matches_log_space() {
        for labels in [1, 2, 3, 5, 8] {
            for (seed, spread) in [(1, 3.0), (2, 50.0), (3, 900.0), (4, 5000.0)] {
                let width = labels + 1;
                let table = values(seed, width * width, spread);
                for into in [true, false] {
                    let mut mixing = Mixing::new(&table, labels, into);
                    for trial in 0..20 {
                        let input = values(100 * seed + trial, labels, spread * 1.5);
                        let mut out = vec![0.0; labels];
                        mixing.apply(&input, &mut out);
                        for k in 0..labels {
                            let entry = |other: usize| {
                                if into {
                                    table[other * width + k]
                                } else {
                                    table[k * width + other]
                                }
                            };
                            let exact = log_sum_exp_iter((0..labels).map(|o| entry(o) + input[o]));
                            let tolerance = 1e-13 * (1.0 + exact.abs().min(1e300));
                            assert!(
                                out[k] == exact || (out[k] - exact).abs() <= tolerance,
                                "K {labels} spread {spread} into {into} k {k}: {} vs {exact}",
                                out[k]
                            );
                            if !exact.is_finite() {
                                continue;
                            }
                            let mut weights = vec![0.0; labels];
                            mixing.weights(k, &input, out[k], &mut weights);
                            for o in 0..labels {
                                let direct = (entry(o) + input[o] - exact).exp();
                                assert!(
                                    (weights[o] - direct).abs() <= 1e-12 * direct + 1e-300,
                                    "weight {o}: {} vs {direct}",
                                    weights[o]
                                );
                            }
                            let total: f64 = weights.iter().sum();
                            assert!((total - 1.0).abs() < 1e-12);
                        }
                    }
                }
            }
        }
    }
}
