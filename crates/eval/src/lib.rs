//! Evaluation of movement primitive libraries: encoding length, leave-one-out cross-validation,
//! the EM-GMM and BP-AR-HMM baselines, and ground-truth segmentation metrics.

pub mod bparhmm;
pub mod loocv;
pub mod metrics;

// The crates whose types the public API uses, so that users need no matching versions.
pub use faer;
pub use probs;
