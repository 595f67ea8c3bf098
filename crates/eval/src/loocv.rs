//! Leave-one-out cross-validation of a segmentation (paper: "Leave-One-Out Cross
//! Validation", Fig. 7c): for every trajectory `τ`, learn a library from the segments of all
//! other trajectories (G-means + EM-GMM on their projections, as the M-step does), then sum
//! `log p(s | Θ)` over the segments of `τ`; report the mean over `τ`.
//!
//! Every segmentation is scored with the likelihood weight `c = 1`, the paper's likelihood,
//! whatever `likelihood.weight` says: the calibrated weight `c = min(1, B/n̄)` depends on the
//! mean length `n̄` of the segments it is computed from, so with it the held-out
//! log-likelihood of a coarse segmentation (long segments, small `c`) would be scaled down
//! against a fine one's, and LOOCV would rank segmentations by their number of cuts rather
//! than by how well their libraries predict held-out data.

use probs::{Params, Start, Trajectory};
use segment_graph::Cuts;

/// Errors of the cross-validation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoocvError {
    /// Fewer than two trajectories: nothing to leave out.
    #[error("leave-one-out needs at least 2 trajectories, got {0}")]
    TooFew(usize),
    /// The segmentations do not match the trajectories.
    #[error("trajectory {index}: {message}")]
    Segmentation {
        /// Trajectory index.
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// Learning or scoring failed.
    #[error("leaving out trajectory {index}: {source}")]
    Probs {
        /// Trajectory left out.
        index: usize,
        /// The driver's error.
        source: probs::Error,
    },
}

/// The held-out log-likelihood of every trajectory and their mean.
#[derive(Debug, Clone, PartialEq)]
pub struct Loocv {
    /// `Σ_{s ∈ S_τ} log p(s | Θ_{−τ})` for every `τ`.
    pub per_trajectory: Vec<f64>,
    /// Mean over trajectories.
    pub mean: f64,
}

/// Leave-one-out cross-validation of the segmentations `cuts` (active interior cuts per
/// trajectory) with the library settings of `params`, scored with `c = 1`.
///
/// # Errors
/// [`LoocvError`] naming the trajectory.
pub fn loocv(
    params: &Params,
    trajectories: &[Trajectory],
    cuts: &[Vec<usize>],
) -> Result<Loocv, LoocvError> {
    loocv_with_progress(params, trajectories, cuts, &mut |_, _| {})
}

/// [`loocv`] calling `progress(done, total)` after each held-out trajectory.
///
/// # Errors
/// Those of [`loocv`].
pub fn loocv_with_progress(
    params: &Params,
    trajectories: &[Trajectory],
    cuts: &[Vec<usize>],
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Loocv, LoocvError> {
    if trajectories.len() < 2 {
        return Err(LoocvError::TooFew(trajectories.len()));
    }
    if cuts.len() != trajectories.len() {
        return Err(LoocvError::Segmentation {
            index: cuts.len().min(trajectories.len()),
            message: format!(
                "{} segmentations for {} trajectories",
                cuts.len(),
                trajectories.len()
            ),
        });
    }
    let validated: Vec<Cuts> = trajectories
        .iter()
        .zip(cuts)
        .enumerate()
        .map(|(index, (t, c))| {
            Cuts::new(t.len(), c.clone()).map_err(|e| LoocvError::Segmentation {
                index,
                message: e.to_string(),
            })
        })
        .collect::<Result<_, _>>()?;
    // Only the segments between consecutive active cuts exist: span 0, no EM iterations; the
    // same weight c = 1 for every segmentation (see the module's documentation).
    let learn = params
        .clone()
        .likelihood_weight(Some(1.0))
        .max_span(Some(0))
        .max_iterations(0)
        .start(Start::AllCuts);
    let mut per_trajectory = Vec::with_capacity(trajectories.len());
    for held in 0..trajectories.len() {
        let others: Vec<Trajectory> = trajectories
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != held)
            .map(|(_, t)| t.clone())
            .collect();
        let other_cuts: Vec<Cuts> = validated
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != held)
            .map(|(_, c)| c.clone())
            .collect();
        let fit = learn
            .fit(&others, &other_cuts)
            .map_err(|source| LoocvError::Probs {
                index: held,
                source,
            })?;
        let library = &fit.baseline.library;
        let points = validated[held].points();
        let data = trajectories[held].data.as_ref();
        let mut total = 0.0;
        for k in 0..points.len() - 1 {
            let last = k + 2 == points.len();
            total += library
                .segment_log_likelihood(data, points[k], points[k + 1], last)
                .map_err(|source| LoocvError::Probs {
                    index: held,
                    source,
                })?;
        }
        per_trajectory.push(total);
        progress(held + 1, trajectories.len());
    }
    let mean = per_trajectory.iter().sum::<f64>() / per_trajectory.len() as f64;
    Ok(Loocv {
        per_trajectory,
        mean,
    })
}
