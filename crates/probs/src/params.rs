//! The settings of a ProbS run ([`Params`]), a checked builder with documented defaults.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Which library the first E-step of ProbS starts from.
///
/// Iteration 0 is always the EM-GMM baseline (all candidate cuts active); this setting only
/// chooses where ProbS's own EM continues from (`algorithm-notes.md`, "Initialisation decides
/// the fixed point").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
    /// p(S|τ)^β = Π_{s∈S} (p(s|Θ) p(c_s))^β` (Eq. 10 with every factor raised to `β`, `p(s|Θ)`
    /// including the likelihood weight `c`), then untempered (`β = 1`). A flatter posterior
    /// spreads the weights `α` of the weighted EM-GMM over many segmentations before it
    /// commits to one (G-means still sizes the library from the most probable segmentation,
    /// which does not depend on `β`), so it can escape fixed points that the three other
    /// starts share. Beyond the paper; not part of `Best`; with `max_iterations = 0`, all-cuts.
    Annealed,
    /// Run the three starts and keep the run with the higher final objective (with
    /// `max_iterations = 0`, only all-cuts).
    Best,
    /// A segmentation given to [`Params::fit_from`](crate::Params::fit_from) (reported only;
    /// not a setting).
    Given,
}

impl std::str::FromStr for Start {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "all-cuts" => Ok(Self::AllCuts),
            "all-segments" => Ok(Self::AllSegments),
            "random-segmentation" => Ok(Self::RandomSegmentation),
            "annealed" => Ok(Self::Annealed),
            "best" => Ok(Self::Best),
            _ => Err(Error::config(
                "start",
                format!(
                    "`{s}`: expected all-cuts, all-segments, random-segmentation, annealed or best"
                ),
            )),
        }
    }
}

/// The tempering exponents `β < 1` of [`Start::Annealed`], in the order they are run; EM runs
/// at each (until it converges or stops, at most `max_iterations` times) before the next, and
/// finally at `β = 1`.
pub const ANNEALING_SCHEDULE: [f64; 4] = [0.01, 0.03, 0.1, 0.3];

/// Which segments G-means runs on in the M-step to choose the library size `K`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum GMeansOn {
    /// The projections of the current most probable segmentation (`algorithm-notes.md`).
    MostProbable,
    /// All projections weighted by their `α` (weights enter the split test through the
    /// effective sample size).
    Weighted,
}

impl std::str::FromStr for GMeansOn {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "most-probable" => Ok(Self::MostProbable),
            "weighted" => Ok(Self::Weighted),
            _ => Err(Error::config(
                "gmeans_on",
                format!("`{s}`: expected most-probable or weighted"),
            )),
        }
    }
}

/// How a segment is scored under a primitive in the E-step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Likelihood {
    /// The paper: `p(s|θ) = Π_t N(s_t | φ_tᵀ μ, φ_tᵀ Σ φ_t + Σ_y)`, time steps independent.
    PerStep,
    /// The exact marginal `N(s | Φ μ, Φ Σ Φᵀ + Σ_y ⊗ I)` with the weights shared across the
    /// segment's time steps ([`promp::JointMarginal`]). Its determinant already charges each
    /// segment for its weights, so use it with a weaker prior (`prior_strength = 0` or a
    /// larger `p_cut`) than the per-step default.
    Joint,
    /// The per-step likelihood of the part of the segment its basis represents, and the rest
    /// scored under one noise for every primitive (beyond the paper): with `ŵ` the segment's
    /// projection (Eq. 19) and `r_t = s_t − φ_tᵀ ŵ`, `log p(s|θ) = Σ_t log N(φ_tᵀ ŵ | φ_tᵀ μ,
    /// φ_tᵀ Σ φ_t + Σ_y) + Σ_t log N(r_t | 0, σ_r²)`, where `σ_r²` per dimension is the mean
    /// squared residual of the segments between consecutive candidate cuts (at least `Σ_y`).
    /// A broad primitive then cannot excuse what the basis misses, and a merged segment pays
    /// for its residual. It suits movements separated by pauses (chair assembly: mean F1 over
    /// generator seeds 0.94 with `prior_strength = 2`, against 0.61) but not writing or table
    /// tennis (REPORT, sensitivity).
    Split,
}

impl std::str::FromStr for Likelihood {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "per-step" => Ok(Self::PerStep),
            "joint" => Ok(Self::Joint),
            "split" => Ok(Self::Split),
            _ => Err(Error::config(
                "likelihood",
                format!("`{s}`: expected per-step, joint or split"),
            )),
        }
    }
}

/// Settings of ProbS (Algorithm 1) with documented defaults; build with the setters, checked by
/// [`Params::validate`] (called by [`Params::fit`](crate::Params::fit)).
///
/// Scales are relative to the data so that the defaults do not depend on its units: the
/// observation noise `Σ_y` is a fraction of each dimension's variance, the covariance
/// regularisation a fraction of the mean per-dimension variance (after the optional scaling).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Params {
    /// `p_c` of the cut prior (Eq. 8), `0 < p_c < 1`: how probable a candidate cut is a true
    /// one. `None` (the default): derived from [`Params::prior_strength`].
    pub p_cut: Option<f64>,
    /// With `p_cut = None`, every segment of a segmentation costs
    /// `ln((1 − p_c)/p_c) = κ · (D·B/2) · ln n̄` nats, `κ` this strength, `D·B` the number of
    /// weights of a segment (`D` data columns, `B` basis functions) and `n̄` the mean length of
    /// the segments between consecutive candidate cuts: the BIC /
    /// description-length cost of the weights a new segment brings (κ = 1). It does not depend
    /// on the data's units, and only logarithmically on the sampling rate.
    pub prior_strength: f64,
    /// Basis functions per dimension `B`.
    pub basis_count: usize,
    /// Width of each RBF relative to the spacing of the centres.
    pub basis_width: f64,
    /// Ridge `ε` of the projection (Eq. 1).
    pub ridge: f64,
    /// Observation noise `Σ_y` of each dimension as a fraction of that dimension's variance.
    pub noise: f64,
    /// Covariance regularisation `r·I` added to every `Σ_k`, as a fraction of the mean
    /// per-dimension variance of the data.
    pub regularization: f64,
    /// G-means critical value of `A*²` (1.8692 is α = 0.0001, as in the paper).
    pub critical_value: f64,
    /// Extra k-means++ starts of the 2-means in G-means' split test; the lowest-inertia
    /// partition is tested ([`mixture::GMeans::split_starts`]; beyond the paper). `0`, the
    /// default, is Hamerly & Elkan's principal-component start alone, as in the paper.
    pub gmeans_split_starts: usize,
    /// G-means does not split clusters smaller than this.
    pub min_cluster_size: usize,
    /// Optional upper bound on the number of primitives.
    pub max_primitives: Option<usize>,
    /// Stop when `Σ_τ log p(τ|Θ)` changes by less than this fraction between iterations.
    pub tolerance: f64,
    /// Maximum number of ProbS iterations after iteration 0.
    pub max_iterations: usize,
    /// Tolerance of the weighted EM-GMM inside each M-step (mean log-likelihood).
    pub em_tolerance: f64,
    /// Iteration cap of the weighted EM-GMM inside each M-step.
    pub em_max_iterations: usize,
    /// Seed of every random choice (G-means, k-means++).
    pub seed: u64,
    /// Worker threads (`None`: as many as cores). Results do not depend on it.
    pub threads: Option<usize>,
    /// A segment may skip at most this many candidate cuts (`None`: any number, as in the paper).
    pub max_span: Option<usize>,
    /// Express each segment relative to its first sample (beyond the paper).
    pub translation_invariant: bool,
    /// Centre and scale every dimension to unit variance before learning (beyond the paper).
    pub scale: bool,
    /// Where ProbS's EM starts.
    pub start: Start,
    /// Which segments G-means runs on.
    pub gmeans_on: GMeansOn,
    /// Learn each primitive's observation noise `Σ_y` in the M-step from the projection
    /// residuals (beyond the paper; [`Params::noise`] is then not used).
    pub learn_noise: bool,
    /// How a segment is scored under a primitive.
    pub likelihood: Likelihood,
    /// The weight `c` of every segment's log-likelihood in the E-step and the objective,
    /// `c · log p(s|θ_k)` (beyond the paper, which has `c = 1`). The per-step likelihood
    /// (Eq. 20) treats the `n` samples of a segment as independent, although a ProMP segment
    /// carries only `B` values per dimension: its log-likelihood, and what a cut gains in it,
    /// grows with the sampling rate, and outweighs any prior. `None` (the default)
    /// calibrates the composite likelihood to its effective sample size,
    /// `c = min(1, B/n̄)` (`n̄` the mean length of the segments between consecutive candidate
    /// cuts), for the per-step likelihood, and `c = 1` for the joint one, which already
    /// counts the weights once. One constant for all segments: a segment spanning `k` candidate
    /// intervals still counts about `k·B` effective samples, and denser candidates raise `c`
    /// and lower the cut cost (both depend on `n̄`), so it is a heuristic calibration, not an
    /// exact one. [`Params::library_penalty`]'s BIC cost is not weighted, so with `c ≪ 1` it
    /// weighs relatively more.
    pub likelihood_weight: Option<f64>,
    /// G-means compares segments by their mean shapes `Φ w` at `B` fixed phases instead of by
    /// their raw weights (beyond the paper).
    pub gmeans_on_shapes: bool,
    /// Judge a change of the library size, and the choice between starts, by the objective
    /// minus the BIC cost of the library's parameters (beyond the paper).
    pub library_penalty: bool,
    /// Pseudo-segments `n₀` of a prior on every primitive's weight covariance (beyond the
    /// paper; 0, the default, turns it off): after the weighted EM-GMM, each `Σ_k` becomes
    /// `(N_k Σ_k + n₀ Σ̄) / (N_k + n₀)`, the MAP estimate under an inverse-Wishart prior centred
    /// on the `α`-weighted covariance `Σ̄` of all segments' weights (`N_k` the primitive's
    /// weighted segment count). A primitive learned from a few segments in many dimensions is
    /// otherwise so narrow that its per-step likelihood loses to one broad primitive.
    pub covariance_prior: f64,
    /// Perturbation restarts after the starts have converged (beyond the paper; iterated
    /// local search): each flips every candidate cut of the best run's most probable
    /// segmentation with probability [`Params::restart_flip`] (seeded by [`Params::seed`]),
    /// runs EM from that segmentation, and replaces the best run when its final objective is
    /// higher ([`Fit::restart`](crate::Fit::restart) says which). `0` turns them off; they are
    /// not run by [`Params::fit_from`], which starts from its given segmentation.
    pub restarts: usize,
    /// Probability with which a restart flips each candidate cut, `0 < q ≤ 1`.
    pub restart_flip: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            p_cut: None,
            prior_strength: 1.0,
            basis_count: 8,
            basis_width: 0.5,
            ridge: 1e-6,
            noise: 1e-3,
            regularization: 1e-3,
            critical_value: 1.8692,
            gmeans_split_starts: 0,
            min_cluster_size: 4,
            max_primitives: None,
            tolerance: 1e-6,
            max_iterations: 30,
            em_tolerance: 1e-6,
            em_max_iterations: 200,
            seed: 0,
            threads: None,
            max_span: None,
            translation_invariant: true,
            scale: false,
            start: Start::Best,
            gmeans_on: GMeansOn::MostProbable,
            learn_noise: false,
            likelihood: Likelihood::PerStep,
            likelihood_weight: None,
            gmeans_on_shapes: false,
            library_penalty: false,
            covariance_prior: 0.0,
            restarts: 0,
            restart_flip: 0.25,
        }
    }
}

macro_rules! setters {
    ($($(#[$doc:meta])* $name:ident: $ty:ty),* $(,)?) => {
        impl Params {
            $(
                $(#[$doc])*
                #[must_use]
                pub fn $name(mut self, value: $ty) -> Self {
                    self.$name = value;
                    self
                }
            )*
        }
    };
}

setters! {
    /// Sets [`Params::p_cut`].
    p_cut: Option<f64>,
    /// Sets [`Params::prior_strength`].
    prior_strength: f64,
    /// Sets [`Params::basis_count`].
    basis_count: usize,
    /// Sets [`Params::basis_width`].
    basis_width: f64,
    /// Sets [`Params::ridge`].
    ridge: f64,
    /// Sets [`Params::noise`].
    noise: f64,
    /// Sets [`Params::regularization`].
    regularization: f64,
    /// Sets [`Params::critical_value`].
    critical_value: f64,
    /// Sets [`Params::gmeans_split_starts`].
    gmeans_split_starts: usize,
    /// Sets [`Params::min_cluster_size`].
    min_cluster_size: usize,
    /// Sets [`Params::max_primitives`].
    max_primitives: Option<usize>,
    /// Sets [`Params::tolerance`].
    tolerance: f64,
    /// Sets [`Params::max_iterations`].
    max_iterations: usize,
    /// Sets [`Params::em_tolerance`].
    em_tolerance: f64,
    /// Sets [`Params::em_max_iterations`].
    em_max_iterations: usize,
    /// Sets [`Params::seed`].
    seed: u64,
    /// Sets [`Params::threads`].
    threads: Option<usize>,
    /// Sets [`Params::max_span`].
    max_span: Option<usize>,
    /// Sets [`Params::translation_invariant`].
    translation_invariant: bool,
    /// Sets [`Params::scale`].
    scale: bool,
    /// Sets [`Params::start`].
    start: Start,
    /// Sets [`Params::gmeans_on`].
    gmeans_on: GMeansOn,
    /// Sets [`Params::learn_noise`].
    learn_noise: bool,
    /// Sets [`Params::likelihood`].
    likelihood: Likelihood,
    /// Sets [`Params::gmeans_on_shapes`].
    gmeans_on_shapes: bool,
    /// Sets [`Params::library_penalty`].
    library_penalty: bool,
    /// Sets [`Params::likelihood_weight`].
    likelihood_weight: Option<f64>,
    /// Sets [`Params::covariance_prior`].
    covariance_prior: f64,
    /// Sets [`Params::restarts`].
    restarts: usize,
    /// Sets [`Params::restart_flip`].
    restart_flip: f64,
}

impl Params {
    /// The cost per segment a run uses, `ln((1 − p_c)/p_c)` nats: from [`Params::p_cut`], or
    /// `κ · (D·B/2) · ln n̄` (see [`Params::prior_strength`]) with `D` data columns, `B`
    /// basis functions and `n̄` the mean length of the segments between consecutive candidate
    /// cuts (at least 1). The E-step uses the cost directly, so no `p_c` underflows.
    pub fn segment_cost(&self, dims: usize, mean_segment_length: f64) -> f64 {
        match self.p_cut {
            Some(p) => ((1.0 - p) / p).ln(),
            None => {
                self.prior_strength
                    * 0.5
                    * (dims * self.basis_count) as f64
                    * mean_segment_length.max(1.0).ln()
            }
        }
    }

    /// The weight `c` of [`Params::likelihood_weight`] for segments of mean length
    /// `mean_segment_length`: the explicit value, else `min(1, B/n̄)` for the per-step
    /// likelihood and 1 for the joint one.
    pub fn effective_likelihood_weight(&self, mean_segment_length: f64) -> f64 {
        match (self.likelihood_weight, self.likelihood) {
            (Some(c), _) => c,
            (None, Likelihood::PerStep | Likelihood::Split) => {
                (self.basis_count as f64 / mean_segment_length.max(1.0)).min(1.0)
            }
            (None, _) => 1.0,
        }
    }

    /// The `p_c = 1/(1 + e^cost)` of [`Params::segment_cost`], for reporting (it underflows
    /// to 0 for costs above about 745 nats; the E-step does not use it).
    pub fn effective_p_cut(&self, dims: usize, mean_segment_length: f64) -> f64 {
        self.p_cut
            .unwrap_or_else(|| 1.0 / (1.0 + self.segment_cost(dims, mean_segment_length).exp()))
    }

    /// Checks every setting.
    ///
    /// # Errors
    /// [`Error::Config`] naming the first setting out of range.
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
        if let Some(p) = self.p_cut
            && !(p > 0.0 && p < 1.0)
        {
            return Err(Error::config(
                "p_cut",
                format!("{p}: must lie strictly between 0 and 1"),
            ));
        }
        non_negative("prior_strength", self.prior_strength)?;
        if self.basis_count == 0 {
            return Err(Error::config(
                "basis_count",
                "0: need at least one basis function",
            ));
        }
        positive("basis_width", self.basis_width)?;
        non_negative("ridge", self.ridge)?;
        positive("noise", self.noise)?;
        positive("regularization", self.regularization)?;
        positive("critical_value", self.critical_value)?;
        positive("tolerance", self.tolerance)?;
        positive("em_tolerance", self.em_tolerance)?;
        if self.em_max_iterations == 0 {
            return Err(Error::config(
                "em_max_iterations",
                "0: need at least one iteration",
            ));
        }
        if self.min_cluster_size < 2 {
            return Err(Error::config(
                "min_cluster_size",
                format!("{}: must be at least 2", self.min_cluster_size),
            ));
        }
        if self.max_primitives == Some(0) {
            return Err(Error::config(
                "max_primitives",
                "0: need at least one primitive",
            ));
        }
        if self.start == Start::Given {
            return Err(Error::config(
                "start",
                "given: only Params::fit_from starts from a given segmentation",
            ));
        }
        if let Some(c) = self.likelihood_weight {
            positive("likelihood_weight", c)?;
        }
        non_negative("covariance_prior", self.covariance_prior)?;
        if !(self.restart_flip > 0.0 && self.restart_flip <= 1.0) {
            return Err(Error::config(
                "restart_flip",
                format!("{}: must lie in (0, 1]", self.restart_flip),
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
        let partial: Params = serde_json::from_str(r#"{"p_cut": 0.25}"#).unwrap();
        assert_eq!(partial, Params::default().p_cut(Some(0.25)));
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
        // The joint likelihood counts the weights once already; an explicit weight wins.
        let joint = params.clone().likelihood(Likelihood::Joint);
        assert_eq!(joint.effective_likelihood_weight(32.0), 1.0);
        assert_eq!(
            joint
                .likelihood_weight(Some(0.3))
                .effective_likelihood_weight(32.0),
            0.3
        );
    }

    #[test]
    fn starts_parse_from_their_names() {
        for start in [
            Start::AllCuts,
            Start::AllSegments,
            Start::RandomSegmentation,
            Start::Annealed,
            Start::Best,
        ] {
            let name = serde_json::to_value(start).unwrap();
            let parsed: Start = name.as_str().unwrap().parse().unwrap();
            assert_eq!(parsed, start);
        }
        assert!("given".parse::<Start>().is_err());
    }

    #[test]
    fn bad_settings_are_named() {
        let cases = [
            (Params::default().p_cut(Some(1.0)), "p_cut"),
            (Params::default().p_cut(Some(f64::NAN)), "p_cut"),
            (Params::default().prior_strength(-1.0), "prior_strength"),
            (Params::default().start(Start::Given), "start"),
            (Params::default().basis_count(0), "basis_count"),
            (Params::default().noise(-1.0), "noise"),
            (Params::default().regularization(0.0), "regularization"),
            (Params::default().threads(Some(0)), "threads"),
            (Params::default().ridge(f64::INFINITY), "ridge"),
            (
                Params::default().likelihood_weight(Some(0.0)),
                "likelihood_weight",
            ),
            (
                Params::default().likelihood_weight(Some(f64::NAN)),
                "likelihood_weight",
            ),
            (Params::default().restart_flip(0.0), "restart_flip"),
            (Params::default().covariance_prior(-1.0), "covariance_prior"),
            (
                Params::default().covariance_prior(f64::NAN),
                "covariance_prior",
            ),
            (Params::default().restart_flip(f64::NAN), "restart_flip"),
            (Params::default().restart_flip(1.5), "restart_flip"),
        ];
        for (params, name) in cases {
            match params.validate() {
                Err(Error::Config { name: got, .. }) => assert_eq!(got, name),
                other => panic!("{name}: expected a config error, got {other:?}"),
            }
        }
    }
}
