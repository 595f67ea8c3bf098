//! The settings of a ProbS run ([`Params`]): one group per part of the model and the search,
//! a checked builder with documented defaults.
//!
//! Scales are relative to the data so that the defaults do not depend on its units: the
//! observation noise `Σ_y` is a fraction of each dimension's variance, the covariance
//! regularisation a fraction of the mean per-dimension variance (after the optional scaling),
//! and the cut prior a cost per segment counted in weights. The reasons behind each default
//! are in `docs/experiments.md`.

use crate::error::{Error, Result};
pub use crate::scorer::Likelihood;
use serde::{Deserialize, Serialize};

/// Which library ProbS's EM starts from.
///
/// Iteration 0 is always the EM-GMM baseline (all candidate cuts active); this setting only
/// chooses where ProbS's own EM continues from (`docs/conventions.md`, "Starts").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Start {
    /// The paper: continue from the EM-GMM baseline's library.
    AllCuts,
    /// A library fitted with uniform weights on *all* segments `s_{i,j}` (G-means' `K` and
    /// labels from the all-cuts segmentation), which escapes the over-segmented fixed point.
    AllSegments,
    /// A library fitted on all segments, each weighted by its probability in a uniformly
    /// random segmentation (every candidate cut active with probability 1/2): a segment
    /// skipping `j` candidate cuts weighs `2^{-(j+2)}` (`2^{-(j+1)}` at an end), so the library
    /// is not dominated by long segments (beyond the paper).
    RandomSegmentation,
    /// Deterministic annealing (Ueda & Nakano 1998) from the all-cuts start: for each `β` of
    /// [`ANNEALING_SCHEDULE`] in turn, EM runs (until it converges, stops or reaches
    /// `max_iterations`) with the posterior over segmentations tempered, `p_β(S|τ) ∝
    /// p(S|τ)^β = Π_{s∈S} f(s)^β` (the factors `f(s) = p(c_s) p(s|Θ)` of Eq. 11 raised to `β`), then
    /// untempered (`β = 1`). A flatter posterior spreads the weights `α` of the weighted EM-GMM
    /// over many segmentations before it commits to one, so it can escape fixed points that
    /// the other starts share. Beyond the paper; part of `Best` with the fine-shape likelihood
    /// only; with `max_iterations = 0`, all-cuts.
    #[cfg_attr(
        feature = "cli",
        value(
            help = "Deterministic annealing (Ueda & Nakano 1998) from the all-cuts start: EM with the posterior over segmentations tempered by a schedule of exponents β < 1, then untempered, so that it can escape fixed points the other starts share (beyond the paper; part of `best` with the fine-shape likelihood only)"
        )
    )]
    Annealed,
    /// Run all-cuts, all-segments and random-segmentation (and, with the fine-shape
    /// likelihood, annealed, each start's library searched over sizes before they are
    /// compared) and keep the run with the highest final objective (with
    /// `max_iterations = 0`, only all-cuts). The per-step objective ranks an annealed answer
    /// that is not a fixed point of EM above the truth, so it does not choose among annealed
    /// runs (`docs/conventions.md`, "Starts").
    Best,
    /// A segmentation given to [`Params::fit_from`] (reported only; not a setting).
    #[cfg_attr(feature = "cli", value(skip))]
    Given,
}

/// The model of a segmentation ProbS fits (`docs/conventions.md`, "Semi-Markov model").
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum SegmentModel {
    /// A hidden semi-Markov model over the candidate cuts: a segment `s` labelled `k` scores
    /// `c · log p(s | θ_k) + log p(d_s | k) + log p(c_s)`, with a log-normal duration `d_s`
    /// per primitive, and consecutive labels pay `log A[k', k]` (with start and end
    /// probabilities). The forward–backward over (cut, primitive) sums over every
    /// segmentation and labelling, and the library size is paid for in the objective
    /// (its BIC cost).
    #[default]
    SemiMarkov,
    /// The paper's model: every segment an independent draw from the mixture (Eqs. 4–6), the
    /// library size proposed by G-means (Algorithm 1).
    Paper,
}

/// The tempering exponents `β < 1` of [`Start::Annealed`], in the order they are run; EM runs
/// at each (until it converges or stops, at most `max_iterations` times) before the next, and
/// finally at `β = 1`.
pub const ANNEALING_SCHEDULE: [f64; 4] = [0.01, 0.03, 0.1, 0.3];

/// The cut prior `p(c_s)` (Eq. 8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PriorSettings {
    /// `p_c`, `0 < p_c < 1`: how probable a candidate cut is a true one. `None` (the default):
    /// derived from [`PriorSettings::strength`].
    pub p_cut: Option<f64>,
    /// With `p_cut = None`, every segment of a segmentation costs
    /// `ln((1 − p_c)/p_c) = κ · (D·B/2) · ln n̄` nats, `κ` this strength, `D·B` the number of
    /// weights of a segment and `n̄` the mean length of the segments between consecutive
    /// candidate cuts: the BIC / description-length cost of the weights a new segment brings
    /// (κ = 1). It does not depend on the data's units, and only logarithmically on the
    /// sampling rate.
    pub strength: f64,
}

impl Default for PriorSettings {
    fn default() -> Self {
        Self {
            p_cut: None,
            strength: 1.0,
        }
    }
}

/// The basis of every primitive and the projection of segments onto it (Eq. 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BasisSettings {
    /// Basis functions per dimension `B`.
    pub count: usize,
    /// Width of each RBF relative to the spacing of the centres.
    pub width: f64,
    /// Ridge `ε` of the projection (Eq. 1).
    pub ridge: f64,
}

impl Default for BasisSettings {
    fn default() -> Self {
        Self {
            count: 8,
            width: 0.5,
            ridge: 1e-6,
        }
    }
}

/// How a segment is scored under a primitive ([`SegmentScorer`](crate::SegmentScorer)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LikelihoodSettings {
    /// The likelihood of a segment under one primitive.
    pub kind: Likelihood,
    /// The weight `c` of every segment's log-likelihood in the E-step and the objective,
    /// `c · log p(s|θ_k)` (the paper has `c = 1`). The per-step likelihood treats the `n`
    /// samples of a segment as independent, although a ProMP segment carries only `B` values
    /// per dimension: its log-likelihood, and what a cut gains in it, grows with the sampling
    /// rate and outweighs any prior. `None` (the default) calibrates the composite likelihood
    /// to its effective sample size, `c = min(1, B/n̄)` (`n̄` the mean length of the segments
    /// between consecutive candidate cuts).
    pub weight: Option<f64>,
    /// Observation noise `Σ_y` of each dimension as a fraction of that dimension's variance.
    pub noise: f64,
}

impl Default for LikelihoodSettings {
    fn default() -> Self {
        Self {
            kind: Likelihood::PerStep,
            weight: None,
            noise: 1e-3,
        }
    }
}

/// How the data are transformed before learning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DataSettings {
    /// Express each segment relative to its first sample (beyond the paper).
    pub translation_invariant: bool,
    /// Centre and scale every dimension to unit variance before learning (beyond the paper).
    pub scale: bool,
}

impl Default for DataSettings {
    fn default() -> Self {
        Self {
            translation_invariant: true,
            scale: false,
        }
    }
}

/// The M-step's mixture: G-means for the library size and the weighted EM-GMM (Eqs. 19–22).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MixtureSettings {
    /// G-means critical value of `A*²` (1.8692 is α = 0.0001, as in the paper).
    pub critical_value: f64,
    /// G-means does not split clusters smaller than this.
    pub min_cluster_size: usize,
    /// Optional upper bound on the number of primitives.
    pub max_primitives: Option<usize>,
    /// Covariance regularisation `r·I` added to every `Σ_k`, as a fraction of the mean
    /// per-dimension variance of the data.
    pub regularization: f64,
    /// Tolerance of the weighted EM-GMM inside each M-step (mean log-likelihood).
    pub em_tolerance: f64,
    /// Iteration cap of the weighted EM-GMM inside each M-step.
    pub em_max_iterations: usize,
}

impl Default for MixtureSettings {
    fn default() -> Self {
        Self {
            critical_value: 1.8692,
            min_cluster_size: 4,
            max_primitives: None,
            regularization: 1e-3,
            em_tolerance: 1e-6,
            em_max_iterations: 200,
        }
    }
}

/// ProbS's EM loop (Algorithm 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EmSettings {
    /// Stop when `Σ_τ log p(τ|Θ)` changes by less than this fraction between iterations (and
    /// the most probable segmentations and the library size stay the same).
    pub tolerance: f64,
    /// Maximum number of ProbS iterations after iteration 0.
    pub max_iterations: usize,
    /// Seconds after which the fit stops at the next iteration's or move's end and returns the
    /// best library so far ([`Ending::TimeLimit`](crate::Ending::TimeLimit); `None`: no limit).
    /// A bound on time for large inputs, not a setting of the method: where it stops depends
    /// on the machine's speed, so a run it stops is not reproducible.
    pub time_limit: Option<f64>,
}

impl Default for EmSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-6,
            max_iterations: 30,
            time_limit: None,
        }
    }
}

/// Where EM starts, how far it searches, and which segments exist.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SearchSettings {
    /// Where ProbS's EM starts.
    pub start: Start,
    /// A segment may skip at most this many candidate cuts (`None`: any number, as in the
    /// paper).
    pub max_span: Option<usize>,
    /// Perturbation restarts after the starts have converged (beyond the paper; iterated
    /// local search): each flips every candidate cut of the best run's most probable
    /// segmentation with probability [`SearchSettings::restart_flip`], runs EM from that
    /// segmentation, and replaces the best run when its final objective is higher
    /// ([`Fit::restart`](crate::Fit::restart) says which). `0` turns them off; they are not run
    /// by [`Params::fit_from`], which starts from its given segmentation.
    pub restarts: usize,
    /// Probability with which a restart flips each candidate cut, `0 < q ≤ 1`.
    pub restart_flip: f64,
}

impl Default for SearchSettings {
    fn default() -> Self {
        Self {
            start: Start::Best,
            max_span: None,
            restarts: 0,
            restart_flip: 0.25,
        }
    }
}

/// Options beyond the paper that are off by default: each helps on some data and hurts on
/// other (`docs/experiments.md` has the evidence). All of them act in the paper model's M-step
/// (G-means and the weighted EM-GMM) and its choice of size: with `model: semi-markov` (the
/// default) they change only the paper-model stage its starts come from, not the semi-Markov
/// EM, whose M-step is its own closed form, nor its library search, which always pays the
/// library's BIC cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Extensions {
    /// Learn each primitive's observation noise `Σ_y` in the M-step from the projection
    /// residuals ([`LikelihoodSettings::noise`] then only floors the split likelihood's `σ_r²`).
    pub learn_noise: bool,
    /// G-means compares segments by their mean shapes `Φ w` at `B` fixed phases instead of by
    /// their raw weights.
    pub gmeans_on_shapes: bool,
    /// Judge a change of the library size, and the choice between starts, by the objective
    /// minus the BIC cost of the library's parameters.
    pub library_penalty: bool,
    /// Pseudo-segments `n₀` of a prior on every primitive's weight covariance (0 turns it
    /// off): after the weighted EM-GMM, each `Σ_k` becomes `(N_k Σ_k + n₀ Σ̄) / (N_k + n₀)`,
    /// the MAP estimate under an inverse-Wishart prior centred on the `α`-weighted covariance
    /// `Σ̄` of all segments' weights (`N_k` the primitive's weighted segment count).
    pub covariance_prior: f64,
    /// Extra k-means++ starts of the 2-means in G-means' split test; the lowest-inertia
    /// partition is tested ([`mixture::GMeans::split_starts`]). `0` is Hamerly & Elkan's
    /// principal-component start alone, as in the paper.
    pub gmeans_split_starts: usize,
}

impl Default for Extensions {
    fn default() -> Self {
        Self {
            learn_noise: false,
            gmeans_on_shapes: false,
            library_penalty: false,
            covariance_prior: 0.0,
            gmeans_split_starts: 0,
        }
    }
}

/// Settings of ProbS (Algorithm 1) with documented defaults, grouped by what they change;
/// build with the setters, checked by [`Params::validate`] (called by [`Params::fit`]).
/// As JSON (`probs segment --params`), every group is an object and every field optional:
/// `{"prior": {"strength": 2}, "search": {"start": "annealed"}}`; unknown keys are refused.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// The segmentation model: semi-Markov (default) or the paper's independent segments.
    pub model: SegmentModel,
    /// The cut prior (Eq. 8).
    pub prior: PriorSettings,
    /// The basis and the projection (Eq. 1).
    pub basis: BasisSettings,
    /// How a segment is scored under a primitive.
    pub likelihood: LikelihoodSettings,
    /// The data's preprocessing.
    pub data: DataSettings,
    /// G-means and the weighted EM-GMM of the M-step.
    pub mixture: MixtureSettings,
    /// The EM loop.
    pub em: EmSettings,
    /// The starts and the search.
    pub search: SearchSettings,
    /// Options beyond the paper, off by default.
    pub extensions: Extensions,
    /// Seed of every random choice (G-means, k-means++, restarts).
    pub seed: u64,
    /// Worker threads (`None`: as many as cores). Results do not depend on it.
    pub threads: Option<usize>,
    /// The memory budget in bytes that [`Params::fit`] checks its estimate against before
    /// allocating anything (`limits::check_memory`; `None`: half the machine's memory,
    /// `limits::default_budget`). Past it, the fit refuses with the estimate and the largest
    /// `search.max_span` that fits.
    pub memory_limit: Option<u64>,
}

macro_rules! setters {
    ($($(#[$doc:meta])* $name:ident: $ty:ty => $($path:ident).+),* $(,)?) => {
        impl Params {
            $(
                $(#[$doc])*
                #[must_use]
                pub fn $name(mut self, value: $ty) -> Self {
                    self.$($path).+ = value;
                    self
                }
            )*
        }
    };
}

setters! {
    /// Sets [`Params::model`].
    model: SegmentModel => model,
    /// Sets [`PriorSettings::p_cut`].
    p_cut: Option<f64> => prior.p_cut,
    /// Sets [`PriorSettings::strength`].
    prior_strength: f64 => prior.strength,
    /// Sets [`BasisSettings::count`].
    basis_count: usize => basis.count,
    /// Sets [`BasisSettings::width`].
    basis_width: f64 => basis.width,
    /// Sets [`BasisSettings::ridge`].
    ridge: f64 => basis.ridge,
    /// Sets [`LikelihoodSettings::kind`].
    likelihood: Likelihood => likelihood.kind,
    /// Sets [`LikelihoodSettings::weight`].
    likelihood_weight: Option<f64> => likelihood.weight,
    /// Sets [`LikelihoodSettings::noise`].
    noise: f64 => likelihood.noise,
    /// Sets [`DataSettings::translation_invariant`].
    translation_invariant: bool => data.translation_invariant,
    /// Sets [`DataSettings::scale`].
    scale: bool => data.scale,
    /// Sets [`MixtureSettings::critical_value`].
    critical_value: f64 => mixture.critical_value,
    /// Sets [`MixtureSettings::min_cluster_size`].
    min_cluster_size: usize => mixture.min_cluster_size,
    /// Sets [`MixtureSettings::max_primitives`].
    max_primitives: Option<usize> => mixture.max_primitives,
    /// Sets [`MixtureSettings::regularization`].
    regularization: f64 => mixture.regularization,
    /// Sets [`MixtureSettings::em_tolerance`].
    em_tolerance: f64 => mixture.em_tolerance,
    /// Sets [`MixtureSettings::em_max_iterations`].
    em_max_iterations: usize => mixture.em_max_iterations,
    /// Sets [`EmSettings::tolerance`].
    tolerance: f64 => em.tolerance,
    /// Sets [`EmSettings::max_iterations`].
    max_iterations: usize => em.max_iterations,
    /// Sets [`EmSettings::time_limit`].
    time_limit: Option<f64> => em.time_limit,
    /// Sets [`SearchSettings::start`].
    start: Start => search.start,
    /// Sets [`SearchSettings::max_span`].
    max_span: Option<usize> => search.max_span,
    /// Sets [`SearchSettings::restarts`].
    restarts: usize => search.restarts,
    /// Sets [`SearchSettings::restart_flip`].
    restart_flip: f64 => search.restart_flip,
    /// Sets [`Extensions::learn_noise`].
    learn_noise: bool => extensions.learn_noise,
    /// Sets [`Extensions::gmeans_on_shapes`].
    gmeans_on_shapes: bool => extensions.gmeans_on_shapes,
    /// Sets [`Extensions::library_penalty`].
    library_penalty: bool => extensions.library_penalty,
    /// Sets [`Extensions::covariance_prior`].
    covariance_prior: f64 => extensions.covariance_prior,
    /// Sets [`Extensions::gmeans_split_starts`].
    gmeans_split_starts: usize => extensions.gmeans_split_starts,
    /// Sets [`Params::seed`].
    seed: u64 => seed,
    /// Sets [`Params::threads`].
    threads: Option<usize> => threads,
    /// Sets [`Params::memory_limit`].
    memory_limit: Option<u64> => memory_limit,
}

impl Params {
    /// Settings from JSON (`{"prior": {"strength": 2}}`; missing fields take their defaults).
    ///
    /// # Errors
    /// [`Error::Config`] naming the unknown key or the bad value (`source` names where the
    /// text came from in the message).
    pub fn from_json(text: &str, source: &str) -> Result<Self> {
        serde_json::from_str(text).map_err(|e| Error::config("params", format!("{source}: {e}")))
    }

    /// The cost per segment a run uses, `ln((1 − p_c)/p_c)` nats (Eq. 8's log-odds): from
    /// [`PriorSettings::p_cut`], or `κ · (D·B/2) · ln n̄` (see [`PriorSettings::strength`]) with
    /// `D` data columns, `B` basis functions and `n̄` the mean length of the segments between
    /// consecutive candidate cuts (at least 1). The E-step uses the cost directly, so no `p_c`
    /// underflows.
    pub fn segment_cost(&self, dims: usize, mean_segment_length: f64) -> f64 {
        match self.prior.p_cut {
            Some(p) => ((1.0 - p) / p).ln(),
            None => {
                self.prior.strength
                    * 0.5
                    * (dims * self.basis.count) as f64
                    * mean_segment_length.max(1.0).ln()
            }
        }
    }

    /// The weight `c` of [`LikelihoodSettings::weight`] for segments of mean length
    /// `mean_segment_length`: the explicit value, else `min(1, B/n̄)`.
    pub fn effective_likelihood_weight(&self, mean_segment_length: f64) -> f64 {
        self.likelihood
            .weight
            .unwrap_or_else(|| (self.basis.count as f64 / mean_segment_length.max(1.0)).min(1.0))
    }

    /// The `p_c = 1/(1 + e^cost)` of [`Params::segment_cost`], for reporting (it underflows
    /// to 0 for costs above about 745 nats; the E-step does not use it).
    pub fn effective_p_cut(&self, dims: usize, mean_segment_length: f64) -> f64 {
        self.prior
            .p_cut
            .unwrap_or_else(|| 1.0 / (1.0 + self.segment_cost(dims, mean_segment_length).exp()))
    }

    /// Checks every setting.
    ///
    /// # Errors
    /// [`Error::Config`] naming the first setting out of range (as `group.field`).
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(Error::config(
                    name,
                    format!("{value}: must be positive and finite"),
                ))
            }
        };
        let non_negative = |name: &'static str, value: f64| {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(Error::config(
                    name,
                    format!("{value}: must be non-negative and finite"),
                ))
            }
        };
        if let Some(p) = self.prior.p_cut
            && !(p > 0.0 && p < 1.0)
        {
            return Err(Error::config(
                "prior.p_cut",
                format!("{p}: must lie strictly between 0 and 1"),
            ));
        }
        non_negative("prior.strength", self.prior.strength)?;
        if self.basis.count == 0 {
            return Err(Error::config(
                "basis.count",
                "0: need at least one basis function",
            ));
        }
        positive("basis.width", self.basis.width)?;
        non_negative("basis.ridge", self.basis.ridge)?;
        positive("likelihood.noise", self.likelihood.noise)?;
        if let Some(c) = self.likelihood.weight {
            positive("likelihood.weight", c)?;
        }
        if self.likelihood.kind == Likelihood::FineShape && self.model != SegmentModel::SemiMarkov {
            return Err(Error::config(
                "likelihood.kind",
                "fine-shape: needs the semi-Markov model (`model: semi-markov`)",
            ));
        }
        positive("mixture.regularization", self.mixture.regularization)?;
        positive("mixture.critical_value", self.mixture.critical_value)?;
        positive("mixture.em_tolerance", self.mixture.em_tolerance)?;
        if self.mixture.em_max_iterations == 0 {
            return Err(Error::config(
                "mixture.em_max_iterations",
                "0: need at least one iteration",
            ));
        }
        if self.mixture.min_cluster_size < 2 {
            return Err(Error::config(
                "mixture.min_cluster_size",
                format!("{}: must be at least 2", self.mixture.min_cluster_size),
            ));
        }
        if self.mixture.max_primitives == Some(0) {
            return Err(Error::config(
                "mixture.max_primitives",
                "0: need at least one primitive",
            ));
        }
        positive("em.tolerance", self.em.tolerance)?;
        if self.search.start == Start::Given {
            return Err(Error::config(
                "search.start",
                "given: only Params::fit_from starts from a given segmentation",
            ));
        }
        if !(self.search.restart_flip > 0.0 && self.search.restart_flip <= 1.0) {
            return Err(Error::config(
                "search.restart_flip",
                format!("{}: must lie in (0, 1]", self.search.restart_flip),
            ));
        }
        non_negative(
            "extensions.covariance_prior",
            self.extensions.covariance_prior,
        )?;
        if let Some(limit) = self.em.time_limit
            && !(limit.is_finite() && limit > 0.0)
        {
            return Err(Error::config(
                "em.time_limit",
                format!("{limit}: need a positive number of seconds"),
            ));
        }
        if self.memory_limit == Some(0) {
            return Err(Error::config(
                "memory_limit",
                "0 bytes: need a positive budget",
            ));
        }
        if self.threads == Some(0) {
            return Err(Error::config("threads", "0: need at least one thread"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip() {
        let params = Params::default();
        params.validate().unwrap();
        let json = serde_json::to_string(&params).unwrap();
        let back: Params = serde_json::from_str(&json).unwrap();
        assert_eq!(back, params);
        // Missing fields take their defaults.
        let partial = Params::from_json(r#"{"prior": {"p_cut": 0.25}}"#, "test").unwrap();
        assert_eq!(partial, Params::default().p_cut(Some(0.25)));
    }

    #[test]
    fn unknown_keys_are_refused_by_name() {
        for (text, key) in [
            (r#"{"no_such_key": 1}"#, "no_such_key"),
            (r#"{"prior": {"strenght": 2}}"#, "strenght"),
            (r#"{"p_cut": 0.1}"#, "p_cut"),
        ] {
            let message = Params::from_json(text, "inline").unwrap_err().to_string();
            assert!(message.contains(key), "{text}: {message}");
        }
    }

    #[test]
    fn automatic_prior_costs_the_weights_of_a_segment() {
        let params = Params::default();
        // D = 2, B = 8, n̄ = 50: cost 8 ln 50 nats, so (1 − p)/p = 50⁸.
        let p = params.effective_p_cut(2, 50.0);
        assert!((((1.0 - p) / p).ln() - 8.0 * 50f64.ln()).abs() < 1e-9);
        // Twice the strength, twice the cost; zero strength is the neutral 0.5.
        let q = params.clone().prior_strength(2.0).effective_p_cut(2, 50.0);
        assert!((((1.0 - q) / q).ln() - 16.0 * 50f64.ln()).abs() < 1e-6);
        assert_eq!(
            params.clone().prior_strength(0.0).effective_p_cut(2, 50.0),
            0.5
        );
        // An explicit p_c wins.
        assert_eq!(params.p_cut(Some(0.3)).effective_p_cut(2, 50.0), 0.3);
    }

    #[test]
    fn likelihood_weight_is_the_effective_sample_ratio() {
        let params = Params::default();
        // B = 8 weights per dimension, segments of 32 samples between candidates: c = 1/4.
        assert_eq!(params.effective_likelihood_weight(32.0), 0.25);
        // Segments shorter than B are not up-weighted.
        assert_eq!(params.effective_likelihood_weight(5.0), 1.0);
        assert_eq!(
            params
                .clone()
                .basis_count(16)
                .effective_likelihood_weight(32.0),
            0.5
        );
        // The split likelihood is calibrated the same way; an explicit weight wins.
        let split = params.clone().likelihood(Likelihood::Split);
        assert_eq!(split.effective_likelihood_weight(32.0), 0.25);
        assert_eq!(
            split
                .likelihood_weight(Some(0.3))
                .effective_likelihood_weight(32.0),
            0.3
        );
    }

    #[test]
    fn bad_settings_are_named() {
        let cases = [
            (Params::default().p_cut(Some(1.0)), "prior.p_cut"),
            (Params::default().p_cut(Some(f64::NAN)), "prior.p_cut"),
            (Params::default().prior_strength(-1.0), "prior.strength"),
            (Params::default().start(Start::Given), "search.start"),
            (Params::default().basis_count(0), "basis.count"),
            (Params::default().noise(-1.0), "likelihood.noise"),
            (
                Params::default().regularization(0.0),
                "mixture.regularization",
            ),
            (Params::default().threads(Some(0)), "threads"),
            (Params::default().ridge(f64::INFINITY), "basis.ridge"),
            (
                Params::default().likelihood_weight(Some(0.0)),
                "likelihood.weight",
            ),
            (
                Params::default().likelihood_weight(Some(f64::NAN)),
                "likelihood.weight",
            ),
            (Params::default().restart_flip(0.0), "search.restart_flip"),
            (
                Params::default().covariance_prior(-1.0),
                "extensions.covariance_prior",
            ),
            (
                Params::default().covariance_prior(f64::NAN),
                "extensions.covariance_prior",
            ),
            (
                Params::default().restart_flip(f64::NAN),
                "search.restart_flip",
            ),
            (Params::default().restart_flip(1.5), "search.restart_flip"),
        ];
        for (params, name) in cases {
            match params.validate() {
                Err(Error::Config { name: got, .. }) => assert_eq!(got, name),
                other => panic!("{name}: expected a config error, got {other:?}"),
            }
        }
    }
}
