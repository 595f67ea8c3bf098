//! The Beta Process Autoregressive HMM baseline (Fox et al. 2009/2014), as used for robot
//! demonstrations by Niekum et al. 2012 and compared against ProbS in the paper's
//! "Experimental Evaluation" (letters: seven primitives, AR order 2, on velocities).
//!
//! Model (Fox, Hughes, Sudderth & Jordan, AOAS 2014, Sec. 3):
//! - features `F` (which behaviours a sequence may use) from the two-parameter Indian buffet
//!   process with mass `γ` and concentration `c` (the marginal of a beta process);
//! - per sequence a sticky HMM over its active features: `η_jk ~ Gamma(α + κ δ_jk, 1)`,
//!   `π_j ∝ η_j ⊙ f_i` (i.e. `π_j ~ Dir(α + κ δ_j)` restricted to the active features), the
//!   initial state uniform over the active features;
//! - vector autoregressive emissions of order `r`: `y_t = A_k [y_{t−1}; …; y_{t−r}] + e_t`,
//!   `e_t ~ N(0, Σ_k)`, with the matrix-normal inverse-Wishart prior `Σ_k ~ IW(ν, S)`,
//!   `A_k | Σ_k ~ MN(0, Σ_k, K⁻¹)`;
//! - Gamma hyper-priors on `α`, `κ`, `γ` and `c`.
//!
//! Prior defaults (documented choices): `ν = D + 2` and `S = 0.75 ·` (empirical covariance
//! of the first differences of the data) as in Fox et al. 2014; `K = 1 · v̄ · I` with `v̄` the
//! mean per-dimension variance of the data, which makes the prior on `A` invariant to the
//! data's units (Fox et al. use `K = 10 I` on unit-scale data); `α ~ Gamma(1, 1)`,
//! `κ ~ Gamma(25, 0.5)` (mean 50, the stickiness of the HDP peers), `γ ~ Gamma(1, 1)`,
//! `c ~ Gamma(1, 1)`.
//!
//! Sampler (the exact moves are documented in `sampler.rs`): shared feature flips by
//! Metropolis–Hastings with the state sequence marginalised by the forward algorithm;
//! reversible-jump birth/death of unique features, both with data-driven proposals (MNIW
//! posterior of a random window, Hughes et al. 2012) and with prior proposals; state
//! sequences by backward filtering / forward sampling; transition weights, emission
//! parameters from their conditionals; hyper-parameters. The split–merge moves of Hughes
//! et al. 2012 are **not** implemented.
//!
//! Usage as in the paper: fit on velocities — differentiate positions first (the caller's
//! job; [`differences`] does it), AR order 1 or 2.
//!
//! ```
//! use probseg_eval::bparhmm::BpArHmm;
//! use faer::Mat;
//! // Two regimes of a scalar AR(1) process, switching once (deterministic pseudo-noise).
//! let mut values = vec![1.0f64; 200];
//! for t in 1..200 {
//!     let coefficient = if t < 100 { 0.95 } else { -0.9 };
//!     let noise = ((t as f64 * 12.9898).sin() * 43758.5453).fract() - 0.5;
//!     values[t] = coefficient * values[t - 1] + 0.2 * noise;
//! }
//! let series = Mat::from_fn(200, 1, |t, _| values[t]);
//! let fit = BpArHmm::new().ar_order(1).sweeps(30).chains(1).seed(3).fit(&[series]).unwrap();
//! assert_eq!(fit.labels[0].len(), 200);
//! assert!(fit.features >= 1);
//! assert_eq!(fit.trace.len(), 30);
//! ```

mod hmm;
mod ibp;
mod mniw;
mod sampler;

use faer::Mat;
use rayon::prelude::*;
use sampler::{Chain, Data, SequenceData, Settings};

/// Errors of the BP-AR-HMM baseline.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// No sequences were given.
    #[error("no sequences given")]
    NoSequences,
    /// A sequence has too few time steps for the autoregressive order.
    #[error("sequence {sequence} has {length} time steps, at least {needed} are needed")]
    TooShort {
        /// Index of the sequence.
        sequence: usize,
        /// Its number of rows.
        length: usize,
        /// The minimum (`ar_order + 2`).
        needed: usize,
    },
    /// Sequences disagree on the number of columns (or have none).
    #[error("sequence {sequence} has {found} columns, expected {expected}")]
    DimensionMismatch {
        /// Index of the sequence.
        sequence: usize,
        /// Columns of the first sequence.
        expected: usize,
        /// Columns of this one.
        found: usize,
    },
    /// A value is NaN or infinite.
    #[error("sequence {sequence} row {row} column {column} is not finite")]
    NonFinite {
        /// Index of the sequence.
        sequence: usize,
        /// Row (time step).
        row: usize,
        /// Column (dimension).
        column: usize,
    },
    /// A setting is out of its range.
    #[error("invalid parameter {name} = {value}")]
    InvalidParameter {
        /// Name of the builder setting.
        name: &'static str,
        /// The offending value.
        value: f64,
    },
    /// The data's first differences have a singular covariance (e.g. a constant column), so
    /// the default inverse-Wishart scale is not positive definite.
    #[error("singular data: the covariance of the first differences is not positive definite")]
    SingularData,
}

/// `Result` with this module's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// A Gamma(shape, rate) hyper-prior.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GammaPrior {
    /// Shape `a`.
    pub shape: f64,
    /// Rate `b` (mean `a / b`).
    pub rate: f64,
}

impl GammaPrior {
    /// Gamma(shape, rate).
    pub fn new(shape: f64, rate: f64) -> Self {
        GammaPrior { shape, rate }
    }
}

/// Settings of the BP-AR-HMM sampler (builder; checked by [`BpArHmm::fit`]).
#[derive(Clone, Debug)]
pub struct BpArHmm {
    ar_order: usize,
    sweeps: usize,
    chains: usize,
    seed: u64,
    alpha_prior: GammaPrior,
    kappa_prior: GammaPrior,
    gamma_prior: GammaPrior,
    concentration_prior: GammaPrior,
    sample_hyperparameters: bool,
    initial_features: usize,
    birth_window: Option<usize>,
    noise_scale: f64,
    ar_precision: f64,
    degrees_of_freedom: Option<f64>,
}

impl Default for BpArHmm {
    fn default() -> Self {
        Self::new()
    }
}

impl BpArHmm {
    /// Defaults: AR order 1, 500 sweeps, 4 chains, seed 0, the priors of the module doc.
    pub fn new() -> Self {
        BpArHmm {
            ar_order: 1,
            sweeps: 500,
            chains: 4,
            seed: 0,
            alpha_prior: GammaPrior::new(1.0, 1.0),
            kappa_prior: GammaPrior::new(25.0, 0.5),
            gamma_prior: GammaPrior::new(1.0, 1.0),
            concentration_prior: GammaPrior::new(1.0, 1.0),
            sample_hyperparameters: true,
            initial_features: 5,
            birth_window: None,
            noise_scale: 0.75,
            ar_precision: 1.0,
            degrees_of_freedom: None,
        }
    }

    /// Autoregressive order `r` (1 or 2; any `r ≥ 1` is accepted).
    pub fn ar_order(mut self, order: usize) -> Self {
        self.ar_order = order;
        self
    }

    /// Number of MCMC sweeps per chain.
    pub fn sweeps(mut self, sweeps: usize) -> Self {
        self.sweeps = sweeps;
        self
    }

    /// Number of independent chains (run in parallel; the best sample over all is returned).
    pub fn chains(mut self, chains: usize) -> Self {
        self.chains = chains;
        self
    }

    /// Seed of the chains (chain `c` uses a seed derived from this and `c`).
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Gamma(shape, rate) prior on the transition concentration `α` (its mean is the start).
    pub fn alpha_prior(mut self, shape: f64, rate: f64) -> Self {
        self.alpha_prior = GammaPrior::new(shape, rate);
        self
    }

    /// Gamma(shape, rate) prior on the self-transition bonus `κ` (stickiness).
    pub fn kappa_prior(mut self, shape: f64, rate: f64) -> Self {
        self.kappa_prior = GammaPrior::new(shape, rate);
        self
    }

    /// Gamma(shape, rate) prior on the IBP mass `γ`.
    pub fn gamma_prior(mut self, shape: f64, rate: f64) -> Self {
        self.gamma_prior = GammaPrior::new(shape, rate);
        self
    }

    /// Gamma(shape, rate) prior on the IBP (beta process) concentration `c`.
    pub fn concentration_prior(mut self, shape: f64, rate: f64) -> Self {
        self.concentration_prior = GammaPrior::new(shape, rate);
        self
    }

    /// Whether `α, κ, γ, c` are resampled (otherwise they stay at their prior means).
    pub fn sample_hyperparameters(mut self, sample: bool) -> Self {
        self.sample_hyperparameters = sample;
        self
    }

    /// Number of features every sequence starts with (parameters from random windows).
    pub fn initial_features(mut self, features: usize) -> Self {
        self.initial_features = features;
        self
    }

    /// Window length of the data-driven birth proposal (default `max(20, 3·D·r)`).
    pub fn birth_window(mut self, steps: usize) -> Self {
        self.birth_window = Some(steps);
        self
    }

    /// `S = noise_scale · Cov(first differences)` (default 0.75, Fox et al. 2014).
    pub fn noise_scale(mut self, scale: f64) -> Self {
        self.noise_scale = scale;
        self
    }

    /// `K = ar_precision · v̄ · I`, `v̄` the mean variance of the data (default 1).
    pub fn ar_precision(mut self, precision: f64) -> Self {
        self.ar_precision = precision;
        self
    }

    /// Inverse-Wishart degrees of freedom `ν` (default `D + 2`; must exceed `D − 1`).
    pub fn degrees_of_freedom(mut self, nu: f64) -> Self {
        self.degrees_of_freedom = Some(nu);
        self
    }

    fn check(&self, d: usize) -> Result<()> {
        let bad = |name: &'static str, value: f64| Err(Error::InvalidParameter { name, value });
        if self.ar_order == 0 {
            return bad("ar_order", 0.0);
        }
        if self.sweeps == 0 {
            return bad("sweeps", 0.0);
        }
        if self.chains == 0 {
            return bad("chains", 0.0);
        }
        for (name, prior) in [
            ("alpha_prior", self.alpha_prior),
            ("kappa_prior", self.kappa_prior),
            ("gamma_prior", self.gamma_prior),
            ("concentration_prior", self.concentration_prior),
        ] {
            for value in [prior.shape, prior.rate] {
                if !(value > 0.0 && value.is_finite()) {
                    return bad(name, value);
                }
            }
        }
        if self.birth_window.is_some_and(|w| w < 2) {
            return bad("birth_window", self.birth_window.unwrap_or(0) as f64);
        }
        if !(self.noise_scale > 0.0 && self.noise_scale.is_finite()) {
            return bad("noise_scale", self.noise_scale);
        }
        if !(self.ar_precision > 0.0 && self.ar_precision.is_finite()) {
            return bad("ar_precision", self.ar_precision);
        }
        if let Some(nu) = self.degrees_of_freedom
            && !(nu > d as f64 - 1.0 && nu.is_finite())
        {
            return bad("degrees_of_freedom", nu);
        }
        Ok(())
    }

    /// Runs the sampler on `sequences` (each `T × D`, rows = time) and returns the sample
    /// with the highest joint log-probability over all chains and sweeps.
    pub fn fit(&self, sequences: &[Mat<f64>]) -> Result<BpArHmmFit> {
        self.fit_with_progress(sequences, &|_, _| {})
    }

    /// [`BpArHmm::fit`] calling `progress(done, total)` after every sweep of every chain
    /// (`total = chains × sweeps`; chains run in parallel, so calls may come from several
    /// threads).
    pub fn fit_with_progress(
        &self,
        sequences: &[Mat<f64>],
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<BpArHmmFit> {
        let done = std::sync::atomic::AtomicUsize::new(0);
        let total = self.chains * self.sweeps;
        let on_sweep = || {
            let now = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(now, total);
        };
        let start = std::time::Instant::now();
        let (data, prior) = self.prepare(sequences)?;
        let m = data.m;
        let settings = Settings {
            sweeps: self.sweeps,
            initial_features: self.initial_features,
            birth_window: self.birth_window.unwrap_or((3 * m).max(20)),
            alpha_prior: self.alpha_prior,
            kappa_prior: self.kappa_prior,
            gamma_prior: self.gamma_prior,
            concentration_prior: self.concentration_prior,
            sample_hyperparameters: self.sample_hyperparameters,
        };
        let results: Vec<_> = (0..self.chains)
            .into_par_iter()
            .map(|chain| {
                let seed = self
                    .seed
                    .wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(chain as u64 + 1));
                Chain::new(&data, &prior, &settings, seed).run(&on_sweep)
            })
            .collect();
        let mut best = 0;
        for (c, result) in results.iter().enumerate() {
            if result.log_probability > results[best].log_probability {
                best = c;
            }
        }
        let result = &results[best];
        // Compact labels by first appearance; the first r steps copy step r.
        let mut map = std::collections::HashMap::new();
        let labels: Vec<Vec<usize>> = result
            .states
            .iter()
            .map(|states| {
                let mut compact: Vec<usize> = states
                    .iter()
                    .map(|&k| {
                        let next = map.len();
                        *map.entry(k).or_insert(next)
                    })
                    .collect();
                let first = compact[0];
                let mut labels = vec![first; self.ar_order];
                labels.append(&mut compact);
                labels
            })
            .collect();
        let [alpha, kappa, gamma, concentration] = result.hyperparameters;
        Ok(BpArHmmFit {
            labels,
            features: map.len(),
            log_probability: result.log_probability,
            trace: result.trace.clone(),
            seconds: start.elapsed().as_secs_f64(),
            best_chain: best,
            best_sweep: result.best_sweep,
            alpha,
            kappa,
            gamma,
            concentration,
            birth_acceptance: result.birth_acceptance,
            flip_acceptance: result.flip_acceptance,
        })
    }

    /// Validates the input, builds the regression pairs and the MNIW prior.
    fn prepare(&self, sequences: &[Mat<f64>]) -> Result<(Data, mniw::Mniw)> {
        let first = sequences.first().ok_or(Error::NoSequences)?;
        let d = first.ncols();
        let r = self.ar_order;
        for (index, sequence) in sequences.iter().enumerate() {
            if sequence.ncols() != d || d == 0 {
                return Err(Error::DimensionMismatch {
                    sequence: index,
                    expected: d,
                    found: sequence.ncols(),
                });
            }
            if sequence.nrows() < r.max(1) + 2 {
                return Err(Error::TooShort {
                    sequence: index,
                    length: sequence.nrows(),
                    needed: r.max(1) + 2,
                });
            }
            for row in 0..sequence.nrows() {
                for column in 0..d {
                    if !sequence[(row, column)].is_finite() {
                        return Err(Error::NonFinite {
                            sequence: index,
                            row,
                            column,
                        });
                    }
                }
            }
        }
        self.check(d)?;
        let m = d * r;
        let data = Data {
            d,
            m,
            sequences: sequences
                .iter()
                .map(|sequence| {
                    let steps = sequence.nrows() - r;
                    let mut x = Vec::with_capacity(steps * m);
                    let mut y = Vec::with_capacity(steps * d);
                    for t in r..sequence.nrows() {
                        for lag in 1..=r {
                            for column in 0..d {
                                x.push(sequence[(t - lag, column)]);
                            }
                        }
                        for column in 0..d {
                            y.push(sequence[(t, column)]);
                        }
                    }
                    SequenceData::new(steps, d, m, x, y)
                })
                .collect(),
        };
        // Pooled covariance of first differences and mean per-dimension variance.
        let (difference_covariance, mean_variance) = pooled_moments(sequences, d);
        let scale: Vec<f64> = difference_covariance
            .iter()
            .map(|v| v * self.noise_scale)
            .collect();
        let mut precision = vec![0.0; m * m];
        for i in 0..m {
            precision[i * m + i] = self.ar_precision * mean_variance.max(f64::MIN_POSITIVE);
        }
        let nu = self.degrees_of_freedom.unwrap_or(d as f64 + 2.0);
        let prior = mniw::Mniw::new(d, m, nu, scale, vec![0.0; d * m], precision)
            .ok_or(Error::SingularData)?;
        Ok((data, prior))
    }
}

/// Covariance (`D × D`, row-major) of the first differences pooled over all sequences, and
/// the mean over dimensions of the pooled variance of the values.
fn pooled_moments(sequences: &[Mat<f64>], d: usize) -> (Vec<f64>, f64) {
    let mut count = 0.0;
    let mut sum = vec![0.0; d];
    let mut outer = vec![0.0; d * d];
    let mut value_count = 0.0;
    let mut value_sum = vec![0.0; d];
    let mut value_square = vec![0.0; d];
    for sequence in sequences {
        for t in 0..sequence.nrows() {
            for i in 0..d {
                let v = sequence[(t, i)];
                value_sum[i] += v;
                value_square[i] += v * v;
            }
            value_count += 1.0;
            if t == 0 {
                continue;
            }
            count += 1.0;
            for i in 0..d {
                let di = sequence[(t, i)] - sequence[(t - 1, i)];
                sum[i] += di;
                for j in 0..d {
                    outer[i * d + j] += di * (sequence[(t, j)] - sequence[(t - 1, j)]);
                }
            }
        }
    }
    let mut covariance = vec![0.0; d * d];
    for i in 0..d {
        for j in 0..d {
            covariance[i * d + j] =
                (outer[i * d + j] - sum[i] * sum[j] / count) / (count - 1.0).max(1.0);
        }
    }
    let mean_variance = (0..d)
        .map(|i| {
            let mean = value_sum[i] / value_count;
            (value_square[i] / value_count - mean * mean).max(0.0)
        })
        .sum::<f64>()
        / d as f64;
    (covariance, mean_variance)
}

/// First differences `v_t = x_{t+1} − x_t` (`(T − 1) × D`): the velocities the paper fitted
/// the BP-AR-HMM on (per sample; divide by the sampling interval for physical units — the
/// segmentation does not change).
pub fn differences(sequence: &Mat<f64>) -> Mat<f64> {
    let rows = sequence.nrows().saturating_sub(1);
    Mat::from_fn(rows, sequence.ncols(), |t, j| {
        sequence[(t + 1, j)] - sequence[(t, j)]
    })
}

/// The returned sample of [`BpArHmm::fit`].
#[derive(Clone, Debug)]
pub struct BpArHmmFit {
    /// Per sequence, per time step, the behaviour (`0..features`, numbered by first
    /// appearance); the first `r` steps copy step `r`.
    pub labels: Vec<Vec<usize>>,
    /// Number of behaviours used by the returned sample.
    pub features: usize,
    /// Collapsed joint `ln p(y, z, F, α, κ, γ, c)` (θ and π integrated out) of the sample.
    pub log_probability: f64,
    /// The same joint after every sweep of the best chain.
    pub trace: Vec<f64>,
    /// Wall-clock seconds of the whole fit.
    pub seconds: f64,
    /// Index of the chain the sample came from.
    pub best_chain: usize,
    /// Sweep (0-based) the sample came from.
    pub best_sweep: usize,
    /// `α` of the sample.
    pub alpha: f64,
    /// `κ` of the sample.
    pub kappa: f64,
    /// IBP mass `γ` of the sample.
    pub gamma: f64,
    /// IBP concentration `c` of the sample.
    pub concentration: f64,
    /// Acceptance rate of birth proposals in the best chain.
    pub birth_acceptance: f64,
    /// Acceptance rate of shared-feature flips in the best chain.
    pub flip_acceptance: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression pairs for r = 2: `ỹ_t = [y_{t−1}; y_{t−2}]`, `y_t` for `t = 2..T`; the
    /// prior's scale is 0.75 × the covariance of the first differences, computed directly.
    #[test]
    fn regression_pairs_and_prior_scale() {
        let values = [[1.0, 10.0], [2.0, 8.0], [4.0, 9.0], [7.0, 5.0], [11.0, 6.0]];
        let sequence = Mat::from_fn(5, 2, |t, j| values[t][j]);
        let (data, prior) = BpArHmm::new()
            .ar_order(2)
            .prepare(std::slice::from_ref(&sequence))
            .unwrap();
        let s = &data.sequences[0];
        assert_eq!(s.steps, 3);
        assert_eq!(&s.x[..4], &[2.0, 8.0, 1.0, 10.0]);
        assert_eq!(&s.y[..2], &[4.0, 9.0]);
        assert_eq!(&s.x[8..], &[7.0, 5.0, 4.0, 9.0]);
        assert_eq!(&s.y[4..], &[11.0, 6.0]);
        assert_eq!(s.xt[..3], [2.0, 4.0, 7.0]);
        let diffs = differences(&sequence);
        assert_eq!(diffs.nrows(), 4);
        assert_eq!((diffs[(0, 0)], diffs[(3, 1)]), (1.0, 1.0));
        // Sample covariance of the differences, two-pass.
        let n = 4.0;
        let mean = [
            (0..4).map(|t| diffs[(t, 0)]).sum::<f64>() / n,
            (0..4).map(|t| diffs[(t, 1)]).sum::<f64>() / n,
        ];
        for i in 0..2 {
            for j in 0..2 {
                let covariance = (0..4)
                    .map(|t| (diffs[(t, i)] - mean[i]) * (diffs[(t, j)] - mean[j]))
                    .sum::<f64>()
                    / (n - 1.0);
                assert!((prior.scale[i * 2 + j] - 0.75 * covariance).abs() < 1e-12);
            }
        }
        assert_eq!(prior.nu, 4.0);
    }
}
