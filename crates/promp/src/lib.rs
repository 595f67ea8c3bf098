//! Probabilistic Movement Primitives (ProMPs) as ProbS uses them (paper, section "Movement
//! Primitive Representation", Eqs. 1–2; conventions in `docs/conventions.md`, "Phase, basis and projection").
//!
//! - [`RbfBasis`]: normalised Gaussian basis functions over the phase `z ∈ [0, 1]`; a segment
//!   of `n` steps has phase `z_t = t / (n - 1)`, which makes its projection duration invariant.
//! - [`Projector`] / [`ProjectionOperator`]: the ridge projection of Eq. 1,
//!   `w = (ΦᵀΦ + εI)⁻¹ Φᵀ s` per dimension, with the `B × n` operator cached per length `n`.
//! - [`Promp`]: the primitive `w ~ N(μ, Σ)` (Eq. 2) over the `D·B` weights (dimension-major,
//!   `w[d·B + b]`) with diagonal observation noise `Σ_y`; the per-step likelihood
//!   `p(s_t | θ) = N(s_t | Φ_tᵀ μ, Φ_tᵀ Σ Φ_t + Σ_y)` (via cached [`StepMarginals`]),
//!   weighted fitting, conditioning on via points, sampling; [`Promp::imitate`] learns one from
//!   demonstrations in one call, [`Promp::mean_at`] / [`Promp::var_at`] (and `_time`) read it
//!   at a phase or a time.
//! - [`log_sum_exp`] / [`log_sum_exp_iter`]: `ln Σ exp(·)` in log space, for the crates above
//!   (segment-graph messages, mixture responsibilities, the E-step).
//! - [`linalg`]: a Cholesky factorisation and triangular solves on flat row-major buffers, for
//!   the many small matrices here and in the BP-AR-HMM baseline.
//!
//! Data convention: a segment is a `faer::MatRef<f64>` with one row per time step and one
//! column per dimension.
//!
//! ```
//! use faer::Mat;
//! use probseg_promp::{FitOptions, Projector, Promp, RbfBasis};
//!
//! // Project two noisy demonstrations of a 2-D movement (different durations).
//! let projector = Projector::new(RbfBasis::new(6, 0.5)?, 1e-8)?;
//! let demo = |n: usize, offset: f64| {
//!     Mat::from_fn(n, 2, |t, d| {
//!         let z = t as f64 / (n - 1) as f64;
//!         if d == 0 { (3.0 * z).sin() + offset } else { z * z - offset }
//!     })
//! };
//! let first = projector.project(demo(50, 0.0).as_ref())?;
//! let second = projector.project(demo(80, 0.1).as_ref())?;
//! let weights = Mat::from_fn(2, 12, |i, k| if i == 0 { first[k] } else { second[k] });
//!
//! // A primitive fitted to them (regularised: two samples, twelve weights).
//! let options = FitOptions::new(2).regularization(1e-3).noise(vec![1e-3, 1e-3]);
//! let primitive = Promp::fit(RbfBasis::new(6, 0.5)?, 2, weights.as_ref(), &[1.0, 1.0], &options)?;
//!
//! // Score a new segment on all its rows, with marginals cached for its length.
//! let segment = demo(60, 0.05);
//! let marginals = primitive.marginals(60)?;
//! let score = marginals.log_likelihood(segment.as_ref(), 0..60);
//! assert!((score - primitive.log_likelihood(segment.as_ref(), 0..60)?).abs() < 1e-9);
//! assert!(score > primitive.log_likelihood(demo(60, 2.0).as_ref(), 0..60)?);
//! # Ok::<(), probseg_promp::Error>(())
//! ```

mod basis;
mod batch;
mod error;
pub mod fine;
mod fit;
mod gaussian;
mod joint;
pub mod linalg;
mod log_space;
mod marginals;
mod projection;
mod promp;
pub mod serde_mat;

pub use basis::{
    Basis, DEFAULT_BASIS_COUNT, DEFAULT_BASIS_WIDTH, NORMALISER_EPSILON, RbfBasis, StepFeatures,
    feature_matrix, phase,
};
pub use batch::{BATCH_LANES, SegmentBatch};
pub use error::{Error, Result};
pub use joint::JointMarginal;
pub use log_space::{log_sum_exp, log_sum_exp_iter};
pub use marginals::{KEPT_BYTES_PER_THREAD, StepMarginals};
pub use projection::{DEFAULT_RIDGE, ProjectionOperator, Projector};
pub use promp::{DEFAULT_NOISE, DEFAULT_REGULARIZATION, FitOptions, Promp, ViaKind, ViaPoint};

// The crates whose types the public API uses, so that users need no matching versions.
pub use faer;
pub use rand;
