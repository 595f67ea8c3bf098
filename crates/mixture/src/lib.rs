//! Weighted EM for Gaussian mixtures, Anderson–Darling normality test and G-means: the
//! M-step of ProbS (paper, "Maximization Step", Eq. 19–22 and the updates below them;
//! Algorithm 1, M-step items 2–3).
//!
//! The projected segments `w ∈ W` are plain points (rows of an `n × p` matrix) with weights
//! `α_w`. [`GMeans`] picks the number of primitives `K` and an initial labelling `L`;
//! [`WeightedEm`] then maximises `Q_W(Θ, Θ') = Σ_k Σ_w α_w β_{k,w} ln λ_k p(w | θ_k)` (Eq. 22)
//! over a full-covariance [`GaussianMixture`] (Eq. 21). Likelihoods live in log space and
//! covariances are used through their Cholesky factors.
//!
//! ```
//! use faer::Mat;
//! use probseg_mixture::{GMeans, Init, WeightedEm};
//!
//! // Two well separated groups in 2-D, every point with weight alpha = 0.5.
//! let points = Mat::from_fn(200, 2, |i, j| {
//!     let offset = if i < 100 { 0.0 } else { 10.0 };
//!     offset + ((i * 7 + j * 13) % 17) as f64 / 17.0
//! });
//! let alpha = vec![0.5; 200];
//! let gmeans = GMeans::new().fit(points.as_ref(), Some(&alpha))?;
//! let fit = WeightedEm::new()
//!     .tolerance(1e-8)
//!     .fit(points.as_ref(), &alpha, Init::Labels(gmeans.labels))?;
//! assert_eq!(fit.model.k(), gmeans.centers.nrows());
//! assert!(fit.history.windows(2).all(|h| h[1] >= h[0] - 1e-12));
//! # Ok::<(), probseg_mixture::Error>(())
//! ```

mod anderson_darling;
mod data;
mod em;
mod error;
mod gmeans;
mod gmm;
mod kmeans;
pub mod niw;

pub use anderson_darling::{
    AndersonDarling, anderson_darling, anderson_darling_weighted, log_normal_cdf,
};
pub use em::{EmFit, EmStep, Init, WeightedEm};
pub use error::{Error, Result};
pub use gmeans::{GMeans, GMeansFit, SplitTest};
pub use gmm::GaussianMixture;
pub use kmeans::{KMeans, KMeansFit};
pub use niw::{
    NormalInverseWishart, POOLED_FACTORS, POOLED_KAPPA, PooledMember, PooledPrior,
    ln_multivariate_gamma, pooled_prior,
};

// The crates whose types the public API uses, so that users need no matching versions.
pub use faer;
