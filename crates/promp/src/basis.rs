//! Basis functions over the phase `z ∈ [0, 1]` (paper, "Movement Primitive Representation":
//! the features `Φ` of Eq. 1, "usually represented as radial basis functions").

use faer::Mat;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A set of scalar basis functions `φ(z) ∈ R^B` over the phase `z ∈ [0, 1]`.
///
/// A `D`-dimensional primitive uses the same `B` functions for every dimension, so its feature
/// matrix is block diagonal, `Φ_t = I_D ⊗ φ(z_t)`, and its weights are `w ∈ R^{D·B}`
/// (dimension-major, `w[d·B + b]`).
pub trait Basis: Send + Sync {
    /// Number of functions `B`.
    fn size(&self) -> usize;
    /// Writes `φ_b(z)` for `b = 0..B` into `out`.
    ///
    /// # Panics
    /// If `out.len() != self.size()` (a programming error, not bad data).
    fn eval(&self, z: f64, out: &mut [f64]);
    /// Writes the derivatives `dφ_b/dz` for `b = 0..B` into `out`.
    ///
    /// # Panics
    /// If `out.len() != self.size()`.
    fn deriv(&self, z: f64, out: &mut [f64]);
}

/// Added to the normaliser `Σ_b g_b(z)` of [`RbfBasis`] so that it never divides by zero
/// (relevant only for very narrow widths, where the Gaussians underflow between centres).
pub const NORMALISER_EPSILON: f64 = 1e-10;

/// Default number of basis functions per dimension, [`RbfBasis::default`].
pub const DEFAULT_BASIS_COUNT: usize = 10;

/// Default width of [`RbfBasis::default`], relative to the centre spacing. With `0.5` the
/// standard deviation of each Gaussian is half the distance between neighbouring centres,
/// close to the default of the Python library `movement_primitives` (its "overlap 0.7"
/// gives `σ ≈ 0.53` spacings for 10 functions).
pub const DEFAULT_BASIS_WIDTH: f64 = 0.5;

/// Normalised Gaussian radial basis functions over `z ∈ [0, 1]`.
///
/// With `B = count` functions, the centres are evenly spaced, `c_b = b / (B - 1)` (a single
/// function sits at `0.5`), the spacing is `h = 1 / (B - 1)` (`1` for `B = 1`) and every
/// Gaussian has standard deviation `σ = width · h`:
///
/// `g_b(z) = exp(-(z - c_b)² / (2σ²))`, `φ_b(z) = g_b(z) / (Σ_k g_k(z) + ε)`,
///
/// with `ε =` [`NORMALISER_EPSILON`]. The functions sum to (almost exactly) one at every phase.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RbfBasisParts")]
pub struct RbfBasis {
    count: usize,
    width: f64,
}

/// The serialized form of [`RbfBasis`], validated on deserialization.
#[derive(Deserialize)]
struct RbfBasisParts {
    count: usize,
    width: f64,
}

impl TryFrom<RbfBasisParts> for RbfBasis {
    type Error = Error;
    fn try_from(parts: RbfBasisParts) -> Result<Self> {
        RbfBasis::new(parts.count, parts.width)
    }
}

impl RbfBasis {
    /// `count` normalised Gaussians of standard deviation `width` centre spacings.
    ///
    /// # Errors
    /// [`Error::ZeroBasisFunctions`] if `count == 0`, [`Error::InvalidWidth`] if `width` is
    /// not positive and finite.
    pub fn new(count: usize, width: f64) -> Result<RbfBasis> {
        if count == 0 {
            return Err(Error::ZeroBasisFunctions);
        }
        if !(width.is_finite() && width > 0.0) {
            return Err(Error::InvalidWidth { width });
        }
        Ok(RbfBasis { count, width })
    }

    /// Number of functions `B`.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Width relative to the centre spacing.
    pub fn width(&self) -> f64 {
        self.width
    }

    /// Distance between neighbouring centres (`1` for a single function).
    pub fn spacing(&self) -> f64 {
        if self.count > 1 {
            1.0 / (self.count - 1) as f64
        } else {
            1.0
        }
    }

    /// Centre `c_b` of function `b`.
    pub fn centre(&self, b: usize) -> f64 {
        if self.count > 1 {
            b as f64 * self.spacing()
        } else {
            0.5
        }
    }

    /// Standard deviation `σ = width · spacing` of every Gaussian.
    pub fn sigma(&self) -> f64 {
        self.width * self.spacing()
    }

    /// Unnormalised Gaussians into `out`, returns the normaliser `Σ g + ε`.
    #[inline]
    fn gaussians(&self, z: f64, out: &mut [f64]) -> f64 {
        let inv_two_var = 0.5 / (self.sigma() * self.sigma());
        let mut sum = NORMALISER_EPSILON;
        for (b, slot) in out.iter_mut().enumerate() {
            let offset = z - self.centre(b);
            let g = (-offset * offset * inv_two_var).exp();
            *slot = g;
            sum += g;
        }
        sum
    }
}

impl Default for RbfBasis {
    /// [`DEFAULT_BASIS_COUNT`] (10) functions of width [`DEFAULT_BASIS_WIDTH`] (0.5).
    fn default() -> Self {
        RbfBasis {
            count: DEFAULT_BASIS_COUNT,
            width: DEFAULT_BASIS_WIDTH,
        }
    }
}

impl Basis for RbfBasis {
    fn size(&self) -> usize {
        self.count
    }

    fn eval(&self, z: f64, out: &mut [f64]) {
        assert_eq!(out.len(), self.count, "RbfBasis::eval: output length");
        let sum = self.gaussians(z, out);
        let inv = 1.0 / sum;
        for value in out.iter_mut() {
            *value *= inv;
        }
    }

    fn deriv(&self, z: f64, out: &mut [f64]) {
        assert_eq!(out.len(), self.count, "RbfBasis::deriv: output length");
        // φ_b = g_b / S, S = Σ g + ε, g_b' = -(z - c_b)/σ² g_b, φ_b' = (g_b' - φ_b S') / S.
        let sum = self.gaussians(z, out);
        let inv_var = 1.0 / (self.sigma() * self.sigma());
        let mut sum_deriv = 0.0;
        for (b, g) in out.iter().enumerate() {
            sum_deriv += -(z - self.centre(b)) * inv_var * g;
        }
        for (b, value) in out.iter_mut().enumerate() {
            let g = *value;
            let g_deriv = -(z - self.centre(b)) * inv_var * g;
            *value = (g_deriv - g / sum * sum_deriv) / sum;
        }
    }
}

/// The features of an `n`-step segment under one [`RbfBasis`]: [`feature_matrix`] together
/// with the basis it was computed from, so that [`Promp::marginals_at`](crate::Promp::marginals_at)
/// can rely on the structure of that basis (and refuse the features of another).
#[derive(Clone, Debug, PartialEq)]
pub struct StepFeatures {
    basis: RbfBasis,
    features: Mat<f64>,
}

impl StepFeatures {
    /// The `n × B` features of `basis` at the phases `z_t = t / (n − 1)`.
    ///
    /// # Errors
    /// [`Error::TooShort`] if `n < 2`.
    pub fn new(basis: &RbfBasis, n: usize) -> Result<StepFeatures> {
        Ok(StepFeatures {
            basis: basis.clone(),
            features: feature_matrix(basis, n)?,
        })
    }

    /// The basis the features are of.
    pub fn basis(&self) -> &RbfBasis {
        &self.basis
    }

    /// The `n × B` feature matrix, row `t` is `φ(z_t)ᵀ`.
    pub fn features(&self) -> faer::MatRef<'_, f64> {
        self.features.as_ref()
    }

    /// Number of steps `n`.
    pub fn len(&self) -> usize {
        self.features.nrows()
    }

    /// Always `false`: features cover at least two steps.
    pub fn is_empty(&self) -> bool {
        self.features.nrows() == 0
    }
}

/// Phase of time step `t` of `n`: `z_t = t / (n - 1)`.
#[inline]
pub fn phase(t: usize, n: usize) -> f64 {
    t as f64 / (n - 1) as f64
}

/// The feature matrix for `n` time steps, `n × B`, row `t` is `φ(z_t)ᵀ` with `z_t = t/(n-1)`.
///
/// # Errors
/// [`Error::TooShort`] if `n < 2`.
pub fn feature_matrix<B: Basis + ?Sized>(basis: &B, n: usize) -> Result<Mat<f64>> {
    if n < 2 {
        return Err(Error::TooShort {
            what: "feature matrix",
            rows: n,
        });
    }
    let size = basis.size();
    let mut features = Mat::<f64>::zeros(n, size);
    let mut row = vec![0.0; size];
    for t in 0..n {
        basis.eval(phase(t, n), &mut row);
        for (b, value) in row.iter().enumerate() {
            features[(t, b)] = *value;
        }
    }
    Ok(features)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_parameters() {
        assert_eq!(RbfBasis::new(0, 1.0), Err(Error::ZeroBasisFunctions));
        for width in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                RbfBasis::new(5, width),
                Err(Error::InvalidWidth { .. })
            ));
        }
        assert!(matches!(
            feature_matrix(&RbfBasis::default(), 1),
            Err(Error::TooShort { rows: 1, .. })
        ));
    }

    #[test]
    fn matches_closed_form_and_sums_to_one() {
        let basis = RbfBasis::new(4, 0.7).unwrap();
        let sigma: f64 = 0.7 / 3.0;
        let mut out = vec![0.0; 4];
        for z in [0.0, 0.13, 0.5, 0.77, 1.0] {
            basis.eval(z, &mut out);
            let g: Vec<f64> = (0..4)
                .map(|b| {
                    let c = b as f64 / 3.0;
                    (-(z - c) * (z - c) / (2.0 * sigma * sigma)).exp()
                })
                .collect();
            let s: f64 = g.iter().sum::<f64>() + NORMALISER_EPSILON;
            for b in 0..4 {
                assert!((out[b] - g[b] / s).abs() < 1e-15);
            }
            assert!((out.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        }
        let single = RbfBasis::new(1, 1.0).unwrap();
        let mut one = [0.0];
        single.eval(0.1, &mut one);
        assert!((one[0] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn derivative_matches_central_difference() {
        let basis = RbfBasis::new(7, 0.6).unwrap();
        let (mut plus, mut minus, mut deriv) = (vec![0.0; 7], vec![0.0; 7], vec![0.0; 7]);
        let h = 1e-6;
        for z in [0.0, 0.21, 0.5, 0.93, 1.0] {
            basis.eval(z + h, &mut plus);
            basis.eval(z - h, &mut minus);
            basis.deriv(z, &mut deriv);
            for b in 0..7 {
                let numeric = (plus[b] - minus[b]) / (2.0 * h);
                assert!(
                    (numeric - deriv[b]).abs() < 1e-6 * (1.0 + numeric.abs()),
                    "z={z} b={b}: {numeric} vs {}",
                    deriv[b]
                );
            }
            // The functions sum to one, so their derivatives sum to zero.
            assert!(deriv.iter().sum::<f64>().abs() < 1e-8);
        }
    }

    #[test]
    fn feature_matrix_rows_are_basis_values() {
        let basis = RbfBasis::default();
        let features = feature_matrix(&basis, 5).unwrap();
        let mut row = vec![0.0; basis.size()];
        for t in 0..5 {
            basis.eval(t as f64 / 4.0, &mut row);
            for b in 0..basis.size() {
                assert_eq!(features[(t, b)], row[b]);
            }
        }
    }
}
