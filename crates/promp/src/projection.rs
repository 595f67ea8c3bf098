//! Ridge projection of segments onto basis weights (paper, Eq. 1).
//!
//! In the paper's notation `w = (ΦΦᵀ + εI)⁻¹ Φ s` with `Φ` the features × time matrix. Here
//! the feature matrix is stored time × features (`n × B`, row `t` = `φ(z_t)ᵀ`), so the same
//! operator reads `P = (ΦᵀΦ + εI)⁻¹ Φᵀ` (`B × n`). Because the full feature matrix of a
//! `D`-dimensional segment is block diagonal (`I_D ⊗ Φ`), the projection separates per
//! dimension: `w_d = P s_{·,d}`, one `B × n` by `n × D` product for the whole segment. The
//! dense block-diagonal matrix is never built.

use std::collections::HashMap;
use std::sync::{Arc, PoisonError, RwLock};

use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_upper_triangular_in_place;
use faer::{Accum, Mat, MatMut, MatRef, Par};
use serde::{Deserialize, Serialize};

use crate::basis::{Basis, RbfBasis, feature_matrix};
use crate::error::{Error, Result, check_finite_matrix};

/// Default ridge `ε` of Eq. 1 ([`Projector::default`]): small against `ΦᵀΦ`, whose entries
/// grow with the number of time steps, so that the projection stays duration invariant.
pub const DEFAULT_RIDGE: f64 = 1e-6;

/// Relative size below which a diagonal entry of the QR factor `R` counts as zero.
const SINGULAR_TOLERANCE: f64 = 1e-13;

/// The ridge operator `P = (ΦᵀΦ + εI)⁻¹ Φᵀ` (`B × n`) for one segment length `n` (Eq. 1).
///
/// It is computed from the QR factorisation of the stacked matrix `[Φ; √ε I]` (`P = R⁻¹ Q₁ᵀ`
/// with `Q₁` the first `n` rows of `Q`), which avoids squaring the condition number of `Φ`.
#[derive(Clone, Debug, PartialEq)]
pub struct ProjectionOperator {
    len: usize,
    matrix: Mat<f64>,
}

impl ProjectionOperator {
    /// The operator for `n` time steps with basis `basis` and ridge `ε = ridge`.
    ///
    /// # Errors
    /// [`Error::TooShort`] if `n < 2`, [`Error::InvalidRidge`] if `ridge` is negative or not
    /// finite, [`Error::SingularProjection`] if `ΦᵀΦ + εI` is numerically singular (possible
    /// only with `ridge == 0`).
    pub fn new<B: Basis + ?Sized>(basis: &B, n: usize, ridge: f64) -> Result<ProjectionOperator> {
        check_ridge(ridge)?;
        let features = feature_matrix(basis, n)?;
        let size = basis.size();
        if size == 0 {
            return Err(Error::ZeroBasisFunctions);
        }
        let root = ridge.sqrt();
        let stacked = Mat::<f64>::from_fn(n + size, size, |row, column| {
            if row < n {
                features[(row, column)]
            } else if row - n == column {
                root
            } else {
                0.0
            }
        });
        let qr = stacked.qr();
        let r = qr.thin_R();
        let largest = (0..size).map(|i| r[(i, i)].abs()).fold(0.0, f64::max);
        let smallest = (0..size)
            .map(|i| r[(i, i)].abs())
            .fold(f64::INFINITY, f64::min);
        if smallest.is_nan() || smallest <= largest * SINGULAR_TOLERANCE {
            return Err(Error::SingularProjection { len: n });
        }
        let q = qr.compute_thin_Q();
        let mut matrix = q.as_ref().subrows(0, n).transpose().to_owned();
        solve_upper_triangular_in_place(r, matrix.as_mut(), Par::Seq);
        Ok(ProjectionOperator { len: n, matrix })
    }

    /// Number of time steps `n` this operator projects.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always `false`: an operator covers at least two time steps.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Number of basis functions `B`.
    pub fn basis_count(&self) -> usize {
        self.matrix.nrows()
    }

    /// The `B × n` matrix `P`.
    pub fn matrix(&self) -> MatRef<'_, f64> {
        self.matrix.as_ref()
    }

    /// Eq. 1 for every dimension of `segment` (`n × D`), written dimension-major into `out`
    /// (`out[d·B + b]`, length `D·B`). The hot path: no validation beyond `debug_assert`.
    ///
    /// # Panics
    /// If `segment.nrows() != self.len()` or `out.len() != D·B` (faer's shape checks).
    pub fn project_into(&self, segment: MatRef<'_, f64>, out: &mut [f64]) {
        debug_assert_eq!(segment.nrows(), self.len);
        debug_assert_eq!(out.len(), segment.ncols() * self.basis_count());
        let size = self.basis_count();
        let dims = segment.ncols();
        let weights = MatMut::from_column_major_slice_mut(out, size, dims);
        matmul(
            weights,
            Accum::Replace,
            self.matrix.as_ref(),
            segment,
            1.0,
            Par::Seq,
        );
    }
}

fn check_ridge(ridge: f64) -> Result<()> {
    if ridge.is_finite() && ridge >= 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidRidge { ridge })
    }
}

/// Projects segments of any length with one basis and ridge (Eq. 1), caching the operator of
/// every length it has seen. Thread safe: share one `Projector` between threads.
#[derive(Debug, Serialize, Deserialize)]
#[serde(try_from = "ProjectorParts", into = "ProjectorParts")]
pub struct Projector {
    basis: RbfBasis,
    ridge: f64,
    cache: RwLock<HashMap<usize, Arc<ProjectionOperator>>>,
}

/// The serialized form of a [`Projector`] (the cache is not stored).
#[derive(Serialize, Deserialize)]
struct ProjectorParts {
    basis: RbfBasis,
    ridge: f64,
}

impl TryFrom<ProjectorParts> for Projector {
    type Error = Error;
    fn try_from(parts: ProjectorParts) -> Result<Self> {
        Projector::new(parts.basis, parts.ridge)
    }
}

impl From<Projector> for ProjectorParts {
    fn from(projector: Projector) -> Self {
        ProjectorParts {
            basis: projector.basis,
            ridge: projector.ridge,
        }
    }
}

impl Clone for Projector {
    fn clone(&self) -> Self {
        let cache = self
            .cache
            .read()
            .unwrap_or_else(PoisonError::into_inner)
            .clone();
        Projector {
            basis: self.basis.clone(),
            ridge: self.ridge,
            cache: RwLock::new(cache),
        }
    }
}

impl Default for Projector {
    /// [`RbfBasis::default`] with [`DEFAULT_RIDGE`].
    fn default() -> Self {
        Projector {
            basis: RbfBasis::default(),
            ridge: DEFAULT_RIDGE,
            cache: RwLock::new(HashMap::new()),
        }
    }
}

impl Projector {
    /// A projector with basis `basis` and ridge `ε = ridge` (Eq. 1).
    ///
    /// # Errors
    /// [`Error::InvalidRidge`] if `ridge` is negative or not finite.
    pub fn new(basis: RbfBasis, ridge: f64) -> Result<Projector> {
        check_ridge(ridge)?;
        Ok(Projector {
            basis,
            ridge,
            cache: RwLock::new(HashMap::new()),
        })
    }

    /// The basis.
    pub fn basis(&self) -> &RbfBasis {
        &self.basis
    }

    /// The ridge `ε`.
    pub fn ridge(&self) -> f64 {
        self.ridge
    }

    /// The operator for `n` time steps, computed once per `n` and shared afterwards.
    ///
    /// # Errors
    /// As [`ProjectionOperator::new`].
    pub fn operator(&self, n: usize) -> Result<Arc<ProjectionOperator>> {
        if let Some(operator) = self
            .cache
            .read()
            .unwrap_or_else(PoisonError::into_inner)
            .get(&n)
        {
            return Ok(Arc::clone(operator));
        }
        // Computed outside the lock; concurrent computations of one `n` give identical
        // operators and the first one stored wins.
        let operator = Arc::new(ProjectionOperator::new(&self.basis, n, self.ridge)?);
        let mut cache = self.cache.write().unwrap_or_else(PoisonError::into_inner);
        Ok(Arc::clone(cache.entry(n).or_insert(operator)))
    }

    /// Number of cached operators.
    pub fn cached_len(&self) -> usize {
        self.cache
            .read()
            .unwrap_or_else(PoisonError::into_inner)
            .len()
    }

    /// [`Self::project`] into a caller-owned buffer `out` of length `D·B` (no allocation once
    /// the operator for this length is cached).
    ///
    /// # Errors
    /// As [`Self::project`], and [`Error::DimensionMismatch`] if `out.len() != D·B`.
    pub fn project_into(&self, segment: MatRef<'_, f64>, out: &mut [f64]) -> Result<()> {
        self.check_segment(segment)?;
        let expected = segment.ncols() * self.basis.count();
        if out.len() != expected {
            return Err(Error::DimensionMismatch {
                what: "projection output",
                expected,
                found: out.len(),
            });
        }
        self.operator(segment.nrows())?.project_into(segment, out);
        Ok(())
    }

    fn check_segment(&self, segment: MatRef<'_, f64>) -> Result<()> {
        if segment.nrows() < 2 {
            return Err(Error::TooShort {
                what: "segment",
                rows: segment.nrows(),
            });
        }
        if segment.ncols() == 0 {
            return Err(Error::ZeroDimensions { what: "segment" });
        }
        check_finite_matrix("segment", segment)
    }

    /// Eq. 1 for `segment` (`n × D`): the weights `w ∈ R^{D·B}`, dimension-major.
    ///
    /// # Errors
    /// [`Error::TooShort`] if `n < 2`, [`Error::ZeroDimensions`] if `D == 0`,
    /// [`Error::NonFinite`] for NaN or infinite samples, and the errors of [`Self::operator`].
    pub fn project(&self, segment: MatRef<'_, f64>) -> Result<Vec<f64>> {
        self.check_segment(segment)?;
        let operator = self.operator(segment.nrows())?;
        let mut out = vec![0.0; segment.ncols() * self.basis.count()];
        operator.project_into(segment, &mut out);
        Ok(out)
    }
}
