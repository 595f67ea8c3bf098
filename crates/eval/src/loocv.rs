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
//!
//! LOOCV scores the held-out trajectory's own segments, so a method's cuts are given to it.
//! [`predictive_loocv_with_progress`] scores the same held-out library without them: Eq. 6's
//! `log p(τ | Θ)`, summed over every segmentation of the task's candidate cuts.

use probs::{Params, Start, Trajectory};
use segment_graph::Cuts;

/// Errors of the cross-validation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoocvError {
    /// A likelihood whose held-out libraries this LOOCV cannot learn.
    #[error("{0}")]
    Unsupported(String),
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
    /// The held-out trajectory's candidate cuts or their message passing failed.
    #[error("leaving out trajectory {index}: {source}")]
    Graph {
        /// Trajectory left out.
        index: usize,
        /// The segment graph's error.
        source: segment_graph::Error,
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
    Ok(held_out(params, trajectories, cuts, None, progress)?.0)
}

/// Predictive leave-one-out cross-validation: for every trajectory `τ`, the library learned
/// from the segmentations `cuts` of all other trajectories (as [`loocv`]), then the held-out
/// `log p(τ | Θ_{−τ})` of Eq. 6 — the sum over every segmentation `S` of `τ`'s `candidates` of
/// `p(S) Π_{s∈S} p(s | Θ)`, with Eq. 4's `p(s | Θ) = Σ_k λ_k p(s | θ_k)` (`c = 1`) and `p(S)`
/// the Bernoulli prior of Eq. 8 normalised over segmentations (each candidate a cut with
/// training's `p_c`, `Params::segment_cost` at the candidates' mean segment length). Unlike
/// [`loocv`], the held-out trajectory's segmentation is not given: every method whose library
/// is scored this way is scored over the same candidates, so the score compares libraries, not
/// numbers of cuts.
///
/// # Errors
/// [`LoocvError`] naming the trajectory; [`LoocvError::Segmentation`] also when `candidates`
/// do not match the trajectories.
pub fn predictive_loocv_with_progress(
    params: &Params,
    trajectories: &[Trajectory],
    cuts: &[Vec<usize>],
    candidates: &[Cuts],
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Loocv, LoocvError> {
    let (_, predictive) = held_out(params, trajectories, cuts, Some(candidates), progress)?;
    Ok(predictive.expect("candidates were given"))
}

/// [`loocv`] and [`predictive_loocv_with_progress`] at once, learning each held-out library
/// once: `(LOOCV, predictive LOOCV)`.
///
/// # Errors
/// Those of both.
pub fn both_with_progress(
    params: &Params,
    trajectories: &[Trajectory],
    cuts: &[Vec<usize>],
    candidates: &[Cuts],
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(Loocv, Loocv), LoocvError> {
    let (loocv, predictive) = held_out(params, trajectories, cuts, Some(candidates), progress)?;
    Ok((loocv, predictive.expect("candidates were given")))
}

/// For every held-out trajectory, the library learned without it, then its own segments'
/// `Σ log p(s | Θ)` and, with `candidates`, the predictive `log p(τ | Θ)`.
fn held_out(
    params: &Params,
    trajectories: &[Trajectory],
    cuts: &[Vec<usize>],
    candidates: Option<&[Cuts]>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(Loocv, Option<Loocv>), LoocvError> {
    if params.likelihood.kind == probs::Likelihood::FineShape {
        // The held-in libraries are learned without EM, and without EM a library is the
        // EM-GMM baseline's, scored per step: a fine-shape LOOCV would silently be another.
        return Err(LoocvError::Unsupported(
            "LOOCV of the fine-shape likelihood is not built: its held-in libraries need the semi-Markov EM".into(),
        ));
    }
    let validated = validate(trajectories, cuts)?;
    let predictive = candidates
        .map(|c| Predictive::new(params, trajectories, c))
        .transpose()?;
    let (mut own, mut summed) = (Vec::new(), Vec::new());
    for held in 0..trajectories.len() {
        let library = learn_without(params, trajectories, &validated, held)?;
        let data = trajectories[held].data.as_ref();
        let points = validated[held].points();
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
        own.push(total);
        if let Some(predictive) = &predictive {
            summed.push(predictive.log_p(&library, data, held)?);
        }
        progress(held + 1, trajectories.len());
    }
    Ok((Loocv::of(own), predictive.map(|_| Loocv::of(summed))))
}

/// What the predictive score needs besides the library: the candidates and training's prior.
struct Predictive<'a> {
    candidates: &'a [Cuts],
    prior: segment_graph::CutPrior,
}

impl<'a> Predictive<'a> {
    fn new(
        params: &Params,
        trajectories: &[Trajectory],
        candidates: &'a [Cuts],
    ) -> Result<Self, LoocvError> {
        if candidates.len() != trajectories.len() {
            return Err(LoocvError::Segmentation {
                index: candidates.len().min(trajectories.len()),
                message: format!(
                    "{} sets of candidate cuts for {} trajectories",
                    candidates.len(),
                    trajectories.len()
                ),
            });
        }
        if let Some(index) =
            (0..trajectories.len()).find(|&i| candidates[i].len() != trajectories[i].len())
        {
            return Err(LoocvError::Segmentation {
                index,
                message: format!(
                    "candidate cuts for {} rows, the trajectory has {}",
                    candidates[index].len(),
                    trajectories[index].len()
                ),
            });
        }
        let samples: usize = trajectories.iter().map(Trajectory::len).sum();
        let segments: usize = candidates.iter().map(|c| c.interior().len() + 1).sum();
        let cost = params.segment_cost(trajectories[0].dims(), samples as f64 / segments as f64);
        let prior = segment_graph::CutPrior::from_cost(cost)
            .map_err(|source| LoocvError::Graph { index: 0, source })?;
        Ok(Self { candidates, prior })
    }

    /// `log p(τ | Θ)` of trajectory `held` (`data`) over its candidates under `library`.
    fn log_p(
        &self,
        library: &probs::Library,
        data: faer::MatRef<'_, f64>,
        held: usize,
    ) -> Result<f64, LoocvError> {
        let graph_error = |source| LoocvError::Graph {
            index: held,
            source,
        };
        let graph = segment_graph::SegmentGraph::new(self.candidates[held].clone(), None)
            .map_err(graph_error)?;
        let points = graph.cuts().points();
        let mut factors = graph.log_priors(&self.prior);
        for (factor, segment) in factors.iter_mut().zip(graph.segments()) {
            let last = segment.end + 1 == points.len();
            *factor += library
                .segment_log_likelihood(data, points[segment.start], points[segment.end], last)
                .map_err(|source| LoocvError::Probs {
                    index: held,
                    source,
                })?;
        }
        let posterior = segment_graph::posterior(&graph, &factors).map_err(graph_error)?;
        // `Σ_S Π_s p(c_s) = p_c`: dividing by it makes the prior over segmentations the
        // normalised Bernoulli one, each candidate a cut with probability `p_c`
        // (`segment_graph::CutPrior`).
        Ok(posterior.log_z - self.prior.log_p_cut())
    }
}

impl Loocv {
    fn of(per_trajectory: Vec<f64>) -> Self {
        let mean = per_trajectory.iter().sum::<f64>() / per_trajectory.len() as f64;
        Self {
            per_trajectory,
            mean,
        }
    }
}

/// The segmentations `cuts` checked against the trajectories (at least two).
fn validate(trajectories: &[Trajectory], cuts: &[Vec<usize>]) -> Result<Vec<Cuts>, LoocvError> {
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
    trajectories
        .iter()
        .zip(cuts)
        .enumerate()
        .map(|(index, (t, c))| {
            Cuts::new(t.len(), c.clone()).map_err(|e| LoocvError::Segmentation {
                index,
                message: e.to_string(),
            })
        })
        .collect()
}

/// The library learned from the segments of every trajectory but `held` (G-means and the
/// weighted EM-GMM on their projections, as iteration 0 does): only the segments between
/// consecutive active cuts exist (span 0, no EM iterations), and every segmentation is scored
/// with the same weight `c = 1` (see the module's documentation).
fn learn_without(
    params: &Params,
    trajectories: &[Trajectory],
    validated: &[Cuts],
    held: usize,
) -> Result<probs::Library, LoocvError> {
    let learn = params
        .clone()
        .likelihood_weight(Some(1.0))
        .max_span(Some(0))
        .max_iterations(0)
        .start(Start::AllCuts);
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
    Ok(fit.baseline.library)
}
