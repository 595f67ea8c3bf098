//! Velocity estimates from sampled trajectories, with optional smoothing.

use crate::error::{Error, Result};
use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef, Side};
use serde::{Deserialize, Serialize};

/// How [`derivative`] suppresses sampling noise before differentiating.
///
/// Finite differences amplify noise by `1/dt`; without smoothing, quantised or noisy data
/// (e.g. pen positions quantised to 0.1 mm at 600 Hz) produce a zero crossing or a curvature
/// peak at almost every sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Smoothing {
    /// Central differences of the raw samples (one-sided at both ends).
    None,
    /// Gaussian smoothing of the positions (standard deviation `sigma` in **samples**, kernel
    /// truncated at `4 sigma`), then central differences. The ends are extended by odd
    /// reflection (`x[-k] = 2 x[0] - x[k]`), which keeps straight lines straight, so a
    /// constant velocity is estimated exactly up to the very first and last sample.
    Gaussian {
        /// Standard deviation of the kernel in samples (`> 0`).
        sigma: f64,
    },
    /// Savitzky–Golay derivative: at every sample, the derivative at that sample of the
    /// least-squares polynomial of degree `order` fitted to `window` consecutive samples
    /// (centred where possible, shifted inwards at the ends). Exact for polynomials of degree
    /// `≤ order`.
    SavitzkyGolay {
        /// Number of samples of the fit (odd, `> order`).
        window: usize,
        /// Polynomial degree (`≥ 1`).
        order: usize,
    },
}

impl Default for Smoothing {
    /// Gaussian with `sigma = 2` samples.
    fn default() -> Self {
        Self::Gaussian { sigma: 2.0 }
    }
}

impl Smoothing {
    /// Checks the parameters.
    ///
    /// # Errors
    /// [`Error::BadParameter`] for `sigma` not finite and positive, an even `window`, a
    /// `window ≤ order` or `order = 0`.
    pub fn validate(&self) -> Result<()> {
        match *self {
            Self::None => Ok(()),
            Self::Gaussian { sigma } => {
                if sigma.is_finite() && sigma > 0.0 {
                    Ok(())
                } else {
                    Err(Error::bad_parameter(
                        "Gaussian smoothing",
                        "sigma",
                        sigma,
                        "a finite number of samples > 0",
                    ))
                }
            }
            Self::SavitzkyGolay { window, order } => {
                if order == 0 {
                    return Err(Error::bad_parameter(
                        "Savitzky-Golay smoothing",
                        "order",
                        order,
                        "a polynomial degree >= 1 (degree 0 has no derivative)",
                    ));
                }
                if window % 2 == 0 || window <= order {
                    return Err(Error::bad_parameter(
                        "Savitzky-Golay smoothing",
                        "window",
                        window,
                        "an odd number of samples greater than the order",
                    ));
                }
                Ok(())
            }
        }
    }

    /// Smallest trajectory this smoothing can differentiate.
    fn min_len(&self) -> usize {
        match *self {
            Self::SavitzkyGolay { window, .. } => window.max(2),
            _ => 2,
        }
    }
}

/// Checks that `trajectory` has at least `min` rows, at least one column and only finite values.
pub(crate) fn check_trajectory(trajectory: MatRef<'_, f64>, min: usize, what: &str) -> Result<()> {
    if trajectory.ncols() == 0 {
        return Err(Error::NoDimensions);
    }
    if trajectory.nrows() < min {
        return Err(Error::TooShort {
            len: trajectory.nrows(),
            min,
            what: what.to_owned(),
        });
    }
    for column in 0..trajectory.ncols() {
        for row in 0..trajectory.nrows() {
            let value = trajectory[(row, column)];
            if !value.is_finite() {
                return Err(Error::NonFinite { row, column, value });
            }
        }
    }
    Ok(())
}

pub(crate) fn check_dt(dt: f64) -> Result<()> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(Error::bad_parameter(
            "derivative",
            "dt",
            dt,
            "a finite sampling interval > 0 (seconds per sample)",
        ))
    }
}

/// Velocity estimate `dx/dt` of every column of `trajectory` (`T` rows = time, `D` columns),
/// sampled every `dt` (time units per sample). Same shape as the input.
///
/// # Errors
/// [`Error::BadParameter`] for `dt` not finite and positive or bad smoothing parameters,
/// [`Error::NoDimensions`], [`Error::TooShort`] for fewer than 2 samples (or fewer than the
/// Savitzky–Golay window), [`Error::NonFinite`] for NaN or infinite values.
///
/// ```
/// use probseg_heuristics::{derivative, Smoothing};
/// let x = faer::Mat::from_fn(50, 1, |t, _| 3.0 * t as f64 * 0.1);
/// let v = derivative(x.as_ref(), 0.1, &Smoothing::Gaussian { sigma: 2.0 }).unwrap();
/// assert!((0..50).all(|t| (v[(t, 0)] - 3.0).abs() < 1e-9));
/// ```
pub fn derivative(trajectory: MatRef<'_, f64>, dt: f64, smoothing: &Smoothing) -> Result<Mat<f64>> {
    check_dt(dt)?;
    smoothing.validate()?;
    check_trajectory(trajectory, smoothing.min_len(), "a derivative")?;
    Ok(derivative_unchecked(trajectory, dt, smoothing))
}

/// [`derivative`] without the checks (inputs already validated).
pub(crate) fn derivative_unchecked(
    trajectory: MatRef<'_, f64>,
    dt: f64,
    smoothing: &Smoothing,
) -> Mat<f64> {
    let (rows, columns) = (trajectory.nrows(), trajectory.ncols());
    let mut velocity = Mat::<f64>::zeros(rows, columns);
    let mut column_in = vec![0.0; rows];
    let mut column_out = vec![0.0; rows];
    match *smoothing {
        Smoothing::None => {
            for j in 0..columns {
                copy_column(trajectory, j, &mut column_in);
                central_differences(&column_in, dt, &mut column_out);
                store_column(&mut velocity, j, &column_out);
            }
        }
        Smoothing::Gaussian { sigma } => {
            let kernel = gaussian_kernel(sigma, rows);
            let mut smoothed = vec![0.0; rows];
            for j in 0..columns {
                copy_column(trajectory, j, &mut column_in);
                gaussian_smooth(&column_in, &kernel, &mut smoothed);
                central_differences(&smoothed, dt, &mut column_out);
                store_column(&mut velocity, j, &column_out);
            }
        }
        Smoothing::SavitzkyGolay { window, order } => {
            let filters = savitzky_golay_filters(window, order);
            let half = window / 2;
            for j in 0..columns {
                copy_column(trajectory, j, &mut column_in);
                for t in 0..rows {
                    // Window start, shifted inwards at the ends; `position` is t's place in it.
                    let start = t.saturating_sub(half).min(rows - window);
                    let position = t - start;
                    let filter = &filters[position * window..(position + 1) * window];
                    let sum: f64 = filter
                        .iter()
                        .zip(&column_in[start..start + window])
                        .map(|(h, x)| h * x)
                        .sum();
                    column_out[t] = sum / dt;
                }
                store_column(&mut velocity, j, &column_out);
            }
        }
    }
    velocity
}

fn copy_column(matrix: MatRef<'_, f64>, column: usize, out: &mut [f64]) {
    for (row, value) in out.iter_mut().enumerate() {
        *value = matrix[(row, column)];
    }
}

fn store_column(matrix: &mut Mat<f64>, column: usize, values: &[f64]) {
    for (row, &value) in values.iter().enumerate() {
        matrix[(row, column)] = value;
    }
}

/// Central differences inside, one-sided differences at both ends (like `numpy.gradient`).
fn central_differences(x: &[f64], dt: f64, out: &mut [f64]) {
    let n = x.len();
    out[0] = (x[1] - x[0]) / dt;
    out[n - 1] = (x[n - 1] - x[n - 2]) / dt;
    for t in 1..n - 1 {
        out[t] = (x[t + 1] - x[t - 1]) / (2.0 * dt);
    }
}

/// Normalised Gaussian weights `w[0..=radius]` (one side; symmetric), radius `⌈4σ⌉` capped at
/// `rows - 1` so odd reflection stays inside the data.
fn gaussian_kernel(sigma: f64, rows: usize) -> Vec<f64> {
    let radius = ((4.0 * sigma).ceil() as usize).min(rows.saturating_sub(1));
    let mut weights: Vec<f64> = (0..=radius)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    let total = weights[0] + 2.0 * weights[1..].iter().sum::<f64>();
    for w in &mut weights {
        *w /= total;
    }
    weights
}

/// Sample `index` (may lie outside `0..n`) of `x` extended by odd reflection about both ends.
#[inline]
fn reflected(x: &[f64], index: isize) -> f64 {
    let n = x.len() as isize;
    if index < 0 {
        2.0 * x[0] - x[(-index) as usize]
    } else if index >= n {
        2.0 * x[(n - 1) as usize] - x[(2 * (n - 1) - index) as usize]
    } else {
        x[index as usize]
    }
}

fn gaussian_smooth(x: &[f64], kernel: &[f64], out: &mut [f64]) {
    let n = x.len();
    let radius = kernel.len() - 1;
    for t in 0..n {
        let mut sum = kernel[0] * x[t];
        if t >= radius && t + radius < n {
            for k in 1..=radius {
                sum += kernel[k] * (x[t - k] + x[t + k]);
            }
        } else {
            let ti = t as isize;
            for k in 1..=radius {
                let ki = k as isize;
                sum += kernel[k] * (reflected(x, ti - ki) + reflected(x, ti + ki));
            }
        }
        out[t] = sum;
    }
}

/// Savitzky–Golay first-derivative filters: row `p` (`window` weights, row-major) gives the
/// derivative (per sample) at position `p` of the window of the least-squares polynomial of
/// degree `order`: `h_p = A (AᵀA)⁻¹ g(p)` with `A` the Vandermonde matrix of the positions,
/// computed by a Cholesky solve of `AᵀA z = g(p)` (no inverse).
pub(crate) fn savitzky_golay_filters(window: usize, order: usize) -> Vec<f64> {
    let terms = order + 1;
    let half = ((window - 1) as f64 / 2.0).max(1.0);
    // Positions scaled to [-1, 1] for conditioning.
    let u: Vec<f64> = (0..window)
        .map(|k| (k as f64 - (window - 1) as f64 / 2.0) / half)
        .collect();
    let vandermonde = Mat::from_fn(window, terms, |k, j| u[k].powi(j as i32));
    let gram = Mat::from_fn(terms, terms, |a, b| {
        (0..window)
            .map(|k| vandermonde[(k, a)] * vandermonde[(k, b)])
            .sum::<f64>()
    });
    let cholesky = gram
        .llt(Side::Lower)
        .expect("Vandermonde Gram matrix of distinct points is positive definite");
    let mut filters = vec![0.0; window * window];
    for p in 0..window {
        // g_j = d/du u^j at u_p, times du/dk = 1/half.
        let g = Mat::from_fn(terms, 1, |j, _| {
            if j == 0 {
                0.0
            } else {
                j as f64 * u[p].powi(j as i32 - 1) / half
            }
        });
        let z = cholesky.solve(&g);
        for k in 0..window {
            filters[p * window + k] = (0..terms).map(|j| vandermonde[(k, j)] * z[(j, 0)]).sum();
        }
    }
    filters
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::linalg::solvers::SolveLstsq;

    fn column(f: impl Fn(f64) -> f64, n: usize, dt: f64) -> Mat<f64> {
        Mat::from_fn(n, 1, |t, _| f(t as f64 * dt))
    }

    #[test]
    fn central_differences_of_a_parabola_are_exact_inside() {
        let dt = 0.05;
        let x = column(|t| 2.0 * t * t - t, 40, dt);
        let v = derivative(x.as_ref(), dt, &Smoothing::None).unwrap();
        for t in 1..39 {
            let expected = 4.0 * t as f64 * dt - 1.0;
            assert!((v[(t, 0)] - expected).abs() < 1e-10);
        }
        // One-sided ends: (x1 - x0)/dt = 2 dt - 1.
        assert!((v[(0, 0)] - (2.0 * dt - 1.0)).abs() < 1e-10);
    }

    #[test]
    fn gaussian_derivative_of_a_sine_matches_the_transfer_function() {
        // Sampled Gaussian smoothing multiplies a sinusoid of ω rad/sample by
        // Σ_k w_k cos(ωk) (computed independently here), central differences by sin(ω)/ω.
        let (dt, sigma, omega) = (0.01, 3.0, 0.15);
        let n = 400;
        let x = Mat::from_fn(n, 1, |t, _| (omega * t as f64).sin());
        let v = derivative(x.as_ref(), dt, &Smoothing::Gaussian { sigma }).unwrap();
        let radius = (4.0 * sigma).ceil() as i64;
        let weights: Vec<f64> = (-radius..=radius)
            .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
            .collect();
        let total: f64 = weights.iter().sum();
        let gain: f64 = (-radius..=radius)
            .zip(&weights)
            .map(|(k, w)| w / total * (omega * k as f64).cos())
            .sum();
        for t in 20..n - 20 {
            let expected = gain * (omega * t as f64).cos() * omega.sin() / dt;
            assert!((v[(t, 0)] - expected).abs() < 1e-9, "t={t}");
        }
    }

    #[test]
    fn gaussian_keeps_lines_exact_at_the_ends() {
        let x = Mat::from_fn(30, 2, |t, j| (j as f64 + 1.0) * t as f64 - 4.0);
        let v = derivative(x.as_ref(), 0.5, &Smoothing::Gaussian { sigma: 5.0 }).unwrap();
        for t in 0..30 {
            assert!((v[(t, 0)] - 2.0).abs() < 1e-9);
            assert!((v[(t, 1)] - 4.0).abs() < 1e-9);
        }
    }

    #[test]
    fn savitzky_golay_is_exact_for_polynomials_of_its_order() {
        let dt = 0.1;
        let x = column(|t| t.powi(3) - 2.0 * t * t + 0.5, 30, dt);
        let smoothing = Smoothing::SavitzkyGolay {
            window: 7,
            order: 3,
        };
        let v = derivative(x.as_ref(), dt, &smoothing).unwrap();
        for t in 0..30 {
            let s = t as f64 * dt;
            let expected = 3.0 * s * s - 4.0 * s;
            assert!((v[(t, 0)] - expected).abs() < 1e-8, "t={t}");
        }
    }

    #[test]
    fn savitzky_golay_matches_a_least_squares_fit_by_qr() {
        // Independent computation: fit the polynomial to each window with faer's QR and
        // differentiate the coefficients.
        let (window, order, dt) = (9, 2, 0.2);
        let n = 25;
        let x = Mat::from_fn(n, 1, |t, _| ((t * 7919) % 13) as f64 * 0.3 - 1.0);
        let v = derivative(x.as_ref(), dt, &Smoothing::SavitzkyGolay { window, order }).unwrap();
        for t in 0..n {
            let start = t.saturating_sub(window / 2).min(n - window);
            let design = Mat::from_fn(window, order + 1, |k, j| {
                ((start + k) as f64 - t as f64).powi(j as i32)
            });
            let rhs = Mat::from_fn(window, 1, |k, _| x[(start + k, 0)]);
            let coefficients = design.qr().solve_lstsq(&rhs);
            let expected = coefficients[(1, 0)] / dt;
            assert!((v[(t, 0)] - expected).abs() < 1e-9, "t={t}");
        }
    }

    #[test]
    fn rejects_bad_input() {
        let good = Mat::from_fn(10, 1, |t, _| t as f64);
        assert!(matches!(
            derivative(good.as_ref(), 0.0, &Smoothing::None),
            Err(Error::BadParameter { .. })
        ));
        assert!(matches!(
            derivative(good.as_ref(), f64::NAN, &Smoothing::None),
            Err(Error::BadParameter { .. })
        ));
        let mut bad = good.clone();
        bad[(4, 0)] = f64::NAN;
        assert!(matches!(
            derivative(bad.as_ref(), 0.1, &Smoothing::None),
            Err(Error::NonFinite {
                row: 4,
                column: 0,
                ..
            })
        ));
        let short = Mat::from_fn(1, 1, |_, _| 0.0);
        assert!(matches!(
            derivative(short.as_ref(), 0.1, &Smoothing::None),
            Err(Error::TooShort { len: 1, .. })
        ));
        let sg = Smoothing::SavitzkyGolay {
            window: 11,
            order: 2,
        };
        assert!(matches!(
            derivative(good.as_ref(), 0.1, &sg),
            Err(Error::TooShort {
                len: 10,
                min: 11,
                ..
            })
        ));
        for smoothing in [
            Smoothing::Gaussian { sigma: -1.0 },
            Smoothing::SavitzkyGolay {
                window: 4,
                order: 2,
            },
            Smoothing::SavitzkyGolay {
                window: 3,
                order: 3,
            },
            Smoothing::SavitzkyGolay {
                window: 5,
                order: 0,
            },
        ] {
            assert!(matches!(
                derivative(good.as_ref(), 0.1, &smoothing),
                Err(Error::BadParameter { .. })
            ));
        }
        let empty = Mat::<f64>::zeros(10, 0);
        assert_eq!(
            derivative(empty.as_ref(), 0.1, &Smoothing::None),
            Err(Error::NoDimensions)
        );
    }
}
