//! One MCMC chain of the BP-AR-HMM (Fox, Hughes, Sudderth & Jordan 2014, Sec. 4), with the
//! data-driven birth proposals of Hughes, Fox & Sudderth 2012.
//!
//! State: features `F` (which behaviours each sequence may use), per-sequence transition
//! weights `η_i` (`η_jk ~ Gamma(α + κ δ_jk, 1)`, `π_j ∝ η_j ⊙ f_i`), per-behaviour VAR
//! parameters `θ_k = (A_k, Σ_k)`, state sequences `z_i`, hyper-parameters `α, κ, γ, c`.
//! One sweep:
//! 1. for each sequence `i`:
//!    - shared features (used by another sequence): Metropolis–Hastings flips of `f_ik` with
//!      `z_i` marginalised by the forward algorithm, prior odds `m_{−i,k} : (N − 1 + c − m_{−i,k})`;
//!      a feature switched on draws its new `η` entries from their prior;
//!    - unique features (used by `i` only): reversible-jump birth/death (Geyer–Møller
//!      acceptance for a Poisson(`γ c / (c + N − 1)`) number of unique features), twice: once
//!      with a data-driven proposal (`θ*` from the MNIW posterior of a random window of
//!      `y_i`, the window being an auxiliary variable drawn afresh for either move), once with
//!      a prior proposal (which lets features that lost their data die);
//!    - `z_i` by backward filtering / forward sampling;
//!    - `η_i | z_i`: `π_j ~ Dir(α + κ δ_j + n_j)`, `Σ_k η_jk ~ Gamma(K_i α + κ, 1)`;
//! 2. unused features are removed; `θ_k` drawn from its MNIW posterior;
//! 3. `γ` by Gibbs (conjugate Gamma), `c`, `α`, `κ` by random-walk Metropolis on the log scale;
//! 4. the collapsed joint `ln p(y, z, F, α, κ, γ, c)` (θ and π integrated out) is recorded.

use super::GammaPrior;
use super::hmm::{backward_filter_forward_sample, forward_log_likelihood};
use super::mniw::{Emission, Mniw, Stats};
use rand::rngs::StdRng;
use rand::{Rng, RngExt, SeedableRng};
use rand_distr::{Distribution, Gamma};

mod hyperparameters;

/// One sequence as regression pairs: `x` is `steps × m` (`ỹ_t`), `y` is `steps × d`.
#[derive(Clone, Debug)]
pub(crate) struct SequenceData {
    pub(crate) steps: usize,
    pub(crate) x: Vec<f64>,
    pub(crate) y: Vec<f64>,
    /// `x` transposed (`m × steps`).
    pub(crate) xt: Vec<f64>,
    /// `y` transposed (`d × steps`).
    pub(crate) yt: Vec<f64>,
}

impl SequenceData {
    /// From row-major regression pairs.
    pub(crate) fn new(steps: usize, d: usize, m: usize, x: Vec<f64>, y: Vec<f64>) -> Self {
        let xt = (0..m)
            .flat_map(|j| (0..steps).map(move |t| (t, j)))
            .map(|(t, j)| x[t * m + j])
            .collect();
        let yt = (0..d)
            .flat_map(|i| (0..steps).map(move |t| (t, i)))
            .map(|(t, i)| y[t * d + i])
            .collect();
        SequenceData {
            steps,
            x,
            y,
            xt,
            yt,
        }
    }
}

/// All sequences and their dimensions.
#[derive(Clone, Debug)]
pub(crate) struct Data {
    pub(crate) d: usize,
    pub(crate) m: usize,
    pub(crate) sequences: Vec<SequenceData>,
}

impl Data {
    fn x(&self, i: usize, t: usize) -> &[f64] {
        &self.sequences[i].x[t * self.m..(t + 1) * self.m]
    }
    fn y(&self, i: usize, t: usize) -> &[f64] {
        &self.sequences[i].y[t * self.d..(t + 1) * self.d]
    }
}

/// Sampler settings (validated by the caller).
#[derive(Clone, Debug)]
pub(crate) struct Settings {
    pub(crate) sweeps: usize,
    pub(crate) initial_features: usize,
    pub(crate) birth_window: usize,
    pub(crate) alpha_prior: GammaPrior,
    pub(crate) kappa_prior: GammaPrior,
    pub(crate) gamma_prior: GammaPrior,
    pub(crate) concentration_prior: GammaPrior,
    pub(crate) sample_hyperparameters: bool,
}

/// What one chain returns: its best sample and its trace.
#[derive(Clone, Debug)]
pub(crate) struct ChainResult {
    /// Per sequence, per AR step, the behaviour (feature index of that sample).
    pub(crate) states: Vec<Vec<usize>>,
    pub(crate) log_probability: f64,
    pub(crate) trace: Vec<f64>,
    pub(crate) best_sweep: usize,
    pub(crate) hyperparameters: [f64; 4],
    pub(crate) birth_acceptance: f64,
    pub(crate) flip_acceptance: f64,
}

/// Below this, a row of cached scaled likelihoods is recomputed with its own maximum.
const UNDERFLOW: f64 = 1e-150;
/// Above this gap to the cached row maximum a new column forces a rebase of the cache.
const OVERFLOW_GAP: f64 = 500.0;

fn draw_gamma<R: Rng + ?Sized>(shape: f64, rng: &mut R) -> f64 {
    Gamma::new(shape, 1.0)
        .map(|g| g.sample(rng))
        .unwrap_or(f64::MIN_POSITIVE)
        .max(f64::MIN_POSITIVE)
}

fn retain_mask<T>(values: &mut Vec<T>, keep: &[bool]) {
    let mut index = 0;
    values.retain(|_| {
        index += 1;
        keep[index - 1]
    });
}

pub(crate) struct Chain<'a> {
    data: &'a Data,
    prior: &'a Mniw,
    settings: &'a Settings,
    rng: StdRng,
    thetas: Vec<Emission>,
    /// `active[i][k]` = `f_ik`.
    active: Vec<Vec<bool>>,
    /// `eta[i][j][k]`; entries of inactive features are meaningless.
    eta: Vec<Vec<Vec<f64>>>,
    /// Per sequence, per AR step, the feature index.
    z: Vec<Vec<usize>>,
    loglik: Vec<Vec<Vec<f64>>>,
    explik: Vec<Vec<Vec<f64>>>,
    rowmax: Vec<Vec<f64>>,
    alpha: f64,
    kappa: f64,
    mass: f64,
    concentration: f64,
    emissions: Vec<f64>,
    offsets: Vec<f64>,
    transition: Vec<f64>,
    initial: Vec<f64>,
    buffer: Vec<f64>,
    residual: Vec<f64>,
    states: Vec<usize>,
    births: (usize, usize),
    flips: (usize, usize),
    /// Test hook: replace every sequence likelihood by 1, so that the moves must leave the
    /// prior invariant.
    flat_likelihood: bool,
}

impl<'a> Chain<'a> {
    pub(crate) fn new(data: &'a Data, prior: &'a Mniw, settings: &'a Settings, seed: u64) -> Self {
        let n = data.sequences.len();
        let mean = |p: GammaPrior| p.shape / p.rate;
        let mut chain = Chain {
            data,
            prior,
            settings,
            rng: StdRng::seed_from_u64(seed),
            thetas: Vec::new(),
            active: vec![Vec::new(); n],
            eta: vec![Vec::new(); n],
            z: data.sequences.iter().map(|s| vec![0; s.steps]).collect(),
            loglik: vec![Vec::new(); n],
            explik: vec![Vec::new(); n],
            rowmax: data.sequences.iter().map(|s| vec![0.0; s.steps]).collect(),
            alpha: mean(settings.alpha_prior),
            kappa: mean(settings.kappa_prior),
            mass: mean(settings.gamma_prior),
            concentration: mean(settings.concentration_prior),
            emissions: Vec::new(),
            offsets: Vec::new(),
            transition: Vec::new(),
            initial: Vec::new(),
            buffer: Vec::new(),
            residual: Vec::new(),
            states: Vec::new(),
            births: (0, 0),
            flips: (0, 0),
            flat_likelihood: false,
        };
        for _ in 0..settings.initial_features.max(1) {
            let i = chain.rng.random_range(0..n);
            let theta = chain.window_posterior(i).sample(&mut chain.rng);
            let k = chain.push_feature(theta);
            for s in 0..n {
                chain.active[s][k] = true;
                chain.draw_eta(s, k);
            }
        }
        chain
    }

    fn feature_count(&self) -> usize {
        self.thetas.len()
    }

    fn usage(&self, k: usize) -> usize {
        self.active.iter().filter(|a| a[k]).count()
    }

    fn active_list(&self, i: usize) -> Vec<usize> {
        (0..self.feature_count())
            .filter(|&k| self.active[i][k])
            .collect()
    }

    /// MNIW posterior given a uniformly placed window of sequence `i`.
    fn window_posterior(&mut self, i: usize) -> Mniw {
        let steps = self.data.sequences[i].steps;
        let length = self.settings.birth_window.min(steps);
        let start = self.rng.random_range(0..=steps - length);
        let mut stats = Stats::new(self.data.d, self.data.m);
        for t in start..start + length {
            stats.add(self.data.x(i, t), self.data.y(i, t));
        }
        self.prior
            .posterior(&stats)
            .unwrap_or_else(|| self.prior.clone())
    }

    /// Appends a feature (inactive everywhere) and returns its index.
    fn push_feature(&mut self, theta: Emission) -> usize {
        let k = self.feature_count();
        self.thetas.push(theta);
        for i in 0..self.data.sequences.len() {
            self.active[i].push(false);
            for row in self.eta[i].iter_mut() {
                row.push(1.0);
            }
            self.eta[i].push(vec![1.0; k + 1]);
            self.loglik[i].push(Vec::new());
            self.explik[i].push(Vec::new());
        }
        k
    }

    /// Removes the last feature (a rejected birth).
    fn pop_feature(&mut self) {
        self.thetas.pop();
        for i in 0..self.data.sequences.len() {
            self.active[i].pop();
            self.eta[i].pop();
            for row in self.eta[i].iter_mut() {
                row.pop();
            }
            self.loglik[i].pop();
            self.explik[i].pop();
        }
    }

    /// Fresh prior draws for row and column `k` of `η_i`.
    fn draw_eta(&mut self, i: usize, k: usize) {
        for j in 0..self.feature_count() {
            let shape = self.alpha + if j == k { self.kappa } else { 0.0 };
            self.eta[i][k][j] = draw_gamma(shape, &mut self.rng);
            if j != k {
                self.eta[i][j][k] = draw_gamma(self.alpha, &mut self.rng);
            }
        }
    }

    /// `ln p(y_t | θ_k)` for every step of sequence `i`, cached with its scaled exponential.
    fn compute_column(&mut self, i: usize, k: usize) {
        let steps = self.data.sequences[i].steps;
        let mut column = std::mem::take(&mut self.loglik[i][k]);
        let sequence = &self.data.sequences[i];
        self.thetas[k].log_likelihood_series(
            &sequence.xt,
            &sequence.yt,
            steps,
            &mut self.residual,
            &mut column,
        );
        let rebase = column
            .iter()
            .zip(&self.rowmax[i])
            .any(|(l, m)| l - m > OVERFLOW_GAP);
        let mut scaled = std::mem::take(&mut self.explik[i][k]);
        scaled.clear();
        scaled.extend(
            column
                .iter()
                .zip(&self.rowmax[i])
                .map(|(l, m)| (l - m).exp()),
        );
        self.loglik[i][k] = column;
        self.explik[i][k] = scaled;
        if rebase {
            self.rebase(i);
        }
    }

    /// Recomputes the row maxima of sequence `i` over all cached columns and their scaling.
    fn rebase(&mut self, i: usize) {
        let steps = self.data.sequences[i].steps;
        let rowmax = &mut self.rowmax[i];
        rowmax.fill(f64::NEG_INFINITY);
        for column in self.loglik[i].iter().filter(|c| !c.is_empty()) {
            for (m, l) in rowmax.iter_mut().zip(column) {
                *m = m.max(*l);
            }
        }
        for m in rowmax.iter_mut() {
            if !m.is_finite() {
                *m = 0.0;
            }
        }
        for k in 0..self.loglik[i].len() {
            if self.loglik[i][k].len() == steps {
                let scaled: Vec<f64> = self.loglik[i][k]
                    .iter()
                    .zip(rowmax.iter())
                    .map(|(l, m)| (l - m).exp())
                    .collect();
                self.explik[i][k] = scaled;
            }
        }
    }

    /// Recomputes every cached likelihood column (after the θ update).
    fn refresh(&mut self) {
        for i in 0..self.data.sequences.len() {
            for k in 0..self.feature_count() {
                let mut column = std::mem::take(&mut self.loglik[i][k]);
                let sequence = &self.data.sequences[i];
                self.thetas[k].log_likelihood_series(
                    &sequence.xt,
                    &sequence.yt,
                    sequence.steps,
                    &mut self.residual,
                    &mut column,
                );
                self.loglik[i][k] = column;
            }
            self.rebase(i);
        }
    }

    /// Fills the scaled emission matrix, transition matrix and initial distribution of
    /// sequence `i` restricted to `features`.
    fn prepare(&mut self, i: usize, features: &[usize]) {
        let ka = features.len();
        let steps = self.data.sequences[i].steps;
        self.emissions.clear();
        self.emissions.resize(steps * ka, 0.0);
        self.offsets.clear();
        self.offsets.extend_from_slice(&self.rowmax[i]);
        for (a, &k) in features.iter().enumerate() {
            let column = &self.explik[i][k];
            for t in 0..steps {
                self.emissions[t * ka + a] = column[t];
            }
        }
        for t in 0..steps {
            let row = &mut self.emissions[t * ka..(t + 1) * ka];
            let largest = row.iter().cloned().fold(0.0, f64::max);
            if largest < UNDERFLOW {
                let local = features
                    .iter()
                    .map(|&k| self.loglik[i][k][t])
                    .fold(f64::NEG_INFINITY, f64::max);
                if local.is_finite() {
                    for (value, &k) in row.iter_mut().zip(features) {
                        *value = (self.loglik[i][k][t] - local).exp();
                    }
                    self.offsets[t] = local;
                }
            }
        }
        self.transition.clear();
        self.transition.resize(ka * ka, 0.0);
        let eta = &self.eta[i];
        for (a, &j) in features.iter().enumerate() {
            let sum: f64 = features.iter().map(|&k| eta[j][k]).sum();
            for (b, &k) in features.iter().enumerate() {
                self.transition[a * ka + b] = eta[j][k] / sum;
            }
        }
        self.initial.clear();
        self.initial.resize(ka, 1.0 / ka as f64);
    }

    /// `ln p(y_i | f_i, η_i, θ)` with `z_i` summed out.
    fn sequence_log_likelihood(&mut self, i: usize, features: &[usize]) -> f64 {
        if features.is_empty() {
            return f64::NEG_INFINITY;
        }
        if self.flat_likelihood {
            return 0.0;
        }
        self.prepare(i, features);
        forward_log_likelihood(
            &self.emissions,
            &self.offsets,
            features.len(),
            &self.transition,
            &self.initial,
            &mut self.buffer,
        )
    }

    fn accept(&mut self, log_ratio: f64) -> bool {
        log_ratio >= 0.0 || self.rng.random::<f64>().ln() < log_ratio
    }

    /// MH flips of the shared features of sequence `i`; returns `ln p(y_i | f_i, η_i, θ)`
    /// of the final state.
    fn flip_shared(&mut self, i: usize) -> f64 {
        let n = self.data.sequences.len() as f64;
        let mut features = self.active_list(i);
        let mut current = self.sequence_log_likelihood(i, &features);
        for k in 0..self.feature_count() {
            let others = self.usage(k) - usize::from(self.active[i][k]);
            if others == 0 {
                continue;
            }
            let p_on = others as f64 / (n - 1.0 + self.concentration);
            let proposal: Vec<usize>;
            let log_prior_ratio;
            if self.active[i][k] {
                if features.len() == 1 {
                    continue;
                }
                proposal = features.iter().copied().filter(|&j| j != k).collect();
                log_prior_ratio = (1.0 - p_on).ln() - p_on.ln();
            } else {
                self.draw_eta(i, k);
                let mut with = features.clone();
                with.push(k);
                with.sort_unstable();
                proposal = with;
                log_prior_ratio = p_on.ln() - (1.0 - p_on).ln();
            }
            let proposed = self.sequence_log_likelihood(i, &proposal);
            self.flips.1 += 1;
            if self.accept(proposed - current + log_prior_ratio) {
                self.flips.0 += 1;
                self.active[i][k] = !self.active[i][k];
                features = proposal;
                current = proposed;
            }
        }
        current
    }

    /// One reversible-jump birth or death of a unique feature of sequence `i`, whose current
    /// `ln p(y_i | f_i, η_i, θ)` is `current`; returns that of the new state.
    fn birth_death(&mut self, i: usize, data_driven: bool, current: f64) -> f64 {
        let n = self.data.sequences.len() as f64;
        let features = self.active_list(i);
        let unique: Vec<usize> = features
            .iter()
            .copied()
            .filter(|&k| self.usage(k) == 1)
            .collect();
        let count = unique.len();
        let lambda = self.mass * self.concentration / (self.concentration + n - 1.0);
        let proposal_distribution = if data_driven {
            self.window_posterior(i)
        } else {
            self.prior.clone()
        };
        let p_birth = |count: usize| -> f64 { if count == 0 { 1.0 } else { 0.5 } };
        if count == 0 || self.rng.random_bool(0.5) {
            let theta = proposal_distribution.sample(&mut self.rng);
            let log_proposal_ratio = if data_driven {
                self.prior.log_density(&theta) - proposal_distribution.log_density(&theta)
            } else {
                0.0
            };
            let k = self.push_feature(theta);
            self.draw_eta(i, k);
            self.compute_column(i, k);
            let mut with = features.clone();
            with.push(k);
            let proposed = self.sequence_log_likelihood(i, &with);
            let log_ratio = proposed - current + lambda.ln() - ((count + 1) as f64).ln()
                + (1.0 - p_birth(count + 1)).ln()
                - p_birth(count).ln()
                + log_proposal_ratio;
            self.births.1 += 1;
            if self.accept(log_ratio) {
                self.births.0 += 1;
                self.active[i][k] = true;
                for s in 0..self.data.sequences.len() {
                    if s != i {
                        self.compute_column(s, k);
                    }
                }
                proposed
            } else {
                self.pop_feature();
                current
            }
        } else {
            let k = unique[self.rng.random_range(0..count)];
            if features.len() == 1 {
                return current;
            }
            let without: Vec<usize> = features.iter().copied().filter(|&j| j != k).collect();
            let proposed = self.sequence_log_likelihood(i, &without);
            let log_proposal_ratio = if data_driven {
                proposal_distribution.log_density(&self.thetas[k])
                    - self.prior.log_density(&self.thetas[k])
            } else {
                0.0
            };
            let log_ratio = proposed - current + (count as f64).ln() - lambda.ln()
                + p_birth(count - 1).ln()
                - (1.0 - p_birth(count)).ln()
                + log_proposal_ratio;
            if self.accept(log_ratio) {
                self.active[i][k] = false;
                proposed
            } else {
                current
            }
        }
    }

    /// `z_i` by backward filtering / forward sampling.
    fn sample_states(&mut self, i: usize) {
        let features = self.active_list(i);
        self.prepare(i, &features);
        let steps = self.data.sequences[i].steps;
        self.states.resize(steps, 0);
        let mut states = std::mem::take(&mut self.states);
        let mut messages = std::mem::take(&mut self.buffer);
        backward_filter_forward_sample(
            &self.emissions,
            &self.offsets,
            features.len(),
            &self.transition,
            &self.initial,
            &mut messages,
            &mut states,
            &mut self.rng,
        );
        for (z, &s) in self.z[i].iter_mut().zip(&states) {
            *z = features[s];
        }
        self.states = states;
        self.buffer = messages;
    }

    /// Transition counts `n_jk` of `z_i` over the active features (`features.len()²`).
    fn transition_counts(&self, i: usize, features: &[usize]) -> Vec<f64> {
        let ka = features.len();
        let mut position = vec![usize::MAX; self.feature_count()];
        for (a, &k) in features.iter().enumerate() {
            position[k] = a;
        }
        let mut counts = vec![0.0; ka * ka];
        for pair in self.z[i].windows(2) {
            counts[position[pair[0]] * ka + position[pair[1]]] += 1.0;
        }
        counts
    }

    /// `η_i | z_i`.
    fn sample_eta(&mut self, i: usize) {
        let features = self.active_list(i);
        let ka = features.len();
        let counts = self.transition_counts(i, &features);
        let mut draws = vec![0.0; ka];
        for (a, &j) in features.iter().enumerate() {
            for (b, _) in features.iter().enumerate() {
                let shape = self.alpha + if a == b { self.kappa } else { 0.0 } + counts[a * ka + b];
                draws[b] = draw_gamma(shape, &mut self.rng);
            }
            let total: f64 = draws.iter().sum();
            let sum = draw_gamma(ka as f64 * self.alpha + self.kappa, &mut self.rng);
            for (b, &k) in features.iter().enumerate() {
                self.eta[i][j][k] = (draws[b] / total * sum).max(f64::MIN_POSITIVE);
            }
        }
    }

    /// Removes features no sequence uses, remapping `z`.
    fn prune(&mut self) {
        let keep: Vec<bool> = (0..self.feature_count())
            .map(|k| self.usage(k) > 0)
            .collect();
        if keep.iter().all(|&k| k) {
            return;
        }
        let mut map = vec![usize::MAX; keep.len()];
        let mut next = 0;
        for (k, &kept) in keep.iter().enumerate() {
            if kept {
                map[k] = next;
                next += 1;
            }
        }
        retain_mask(&mut self.thetas, &keep);
        for i in 0..self.data.sequences.len() {
            retain_mask(&mut self.active[i], &keep);
            retain_mask(&mut self.eta[i], &keep);
            for row in self.eta[i].iter_mut() {
                retain_mask(row, &keep);
            }
            retain_mask(&mut self.loglik[i], &keep);
            retain_mask(&mut self.explik[i], &keep);
            for z in self.z[i].iter_mut() {
                *z = map[*z];
            }
        }
    }

    /// `θ_k` from the MNIW posterior of the data assigned to `k`; returns
    /// `Σ_k ln p(Y_k | X_k)` (θ integrated out) for the joint.
    fn sample_thetas(&mut self) -> f64 {
        let (d, m) = (self.data.d, self.data.m);
        let mut stats: Vec<Stats> = (0..self.feature_count())
            .map(|_| Stats::new(d, m))
            .collect();
        for i in 0..self.data.sequences.len() {
            for t in 0..self.data.sequences[i].steps {
                stats[self.z[i][t]].add(self.data.x(i, t), self.data.y(i, t));
            }
        }
        let mut log_marginal = 0.0;
        for (k, s) in stats.iter().enumerate() {
            let posterior = self
                .prior
                .posterior(s)
                .unwrap_or_else(|| self.prior.clone());
            if s.count > 0.0 {
                log_marginal += self.prior.log_marginal(&posterior, s.count);
            }
            self.thetas[k] = posterior.sample(&mut self.rng);
        }
        log_marginal
    }

    /// Runs all sweeps and returns the best sample, calling `on_sweep` after each.
    pub(crate) fn run(mut self, on_sweep: &(dyn Fn() + Sync)) -> ChainResult {
        let mut best = ChainResult {
            states: self.z.clone(),
            log_probability: f64::NEG_INFINITY,
            trace: Vec::with_capacity(self.settings.sweeps),
            best_sweep: 0,
            hyperparameters: [self.alpha, self.kappa, self.mass, self.concentration],
            birth_acceptance: 0.0,
            flip_acceptance: 0.0,
        };
        self.refresh();
        for sweep in 0..self.settings.sweeps {
            self.sweep();
            let log_marginal = self.sample_thetas();
            if self.settings.sample_hyperparameters {
                self.sample_hyperparameters();
            }
            let log_joint = self.log_joint(log_marginal);
            best.trace.push(log_joint);
            if log_joint > best.log_probability {
                best.log_probability = log_joint;
                best.states.clone_from(&self.z);
                best.best_sweep = sweep;
                best.hyperparameters = [self.alpha, self.kappa, self.mass, self.concentration];
            }
            self.refresh();
            on_sweep();
        }
        let ratio = |(accepted, tried): (usize, usize)| accepted as f64 / tried.max(1) as f64;
        best.birth_acceptance = ratio(self.births);
        best.flip_acceptance = ratio(self.flips);
        best
    }

    /// Step 1 of the sweep (all sequences) and pruning.
    fn sweep(&mut self) {
        for i in 0..self.data.sequences.len() {
            let current = self.flip_shared(i);
            let current = self.birth_death(i, true, current);
            self.birth_death(i, false, current);
            self.sample_states(i);
            self.sample_eta(i);
        }
        self.prune();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bparhmm::ibp;
    use rand_distr::StandardNormal;

    fn toy_data(sequences: usize, steps: usize, seed: u64) -> (Data, Mniw) {
        let (d, m) = (2, 2);
        let mut rng = StdRng::seed_from_u64(seed);
        let sequences = (0..sequences)
            .map(|_| {
                let mut values = vec![[0.5, -0.3]];
                for t in 1..=steps {
                    let previous: [f64; 2] = values[t - 1];
                    let (a, b) = if (t / 40) % 2 == 0 {
                        (0.95, 0.2)
                    } else {
                        (-0.6, 0.0)
                    };
                    values.push([
                        a * previous[0]
                            + b * previous[1]
                            + 0.1 * rng.sample::<f64, _>(StandardNormal),
                        a * previous[1] - b * previous[0]
                            + 0.1 * rng.sample::<f64, _>(StandardNormal),
                    ]);
                }
                let x: Vec<f64> = values[..steps].iter().flatten().copied().collect();
                let y: Vec<f64> = values[1..].iter().flatten().copied().collect();
                SequenceData::new(steps, d, m, x, y)
            })
            .collect();
        let prior = Mniw::new(
            d,
            m,
            4.0,
            vec![0.01, 0.0, 0.0, 0.01],
            vec![0.0; 4],
            vec![1.0, 0.0, 0.0, 1.0],
        )
        .unwrap();
        (Data { d, m, sequences }, prior)
    }

    fn settings(initial_features: usize) -> Settings {
        Settings {
            sweeps: 1,
            initial_features,
            birth_window: 15,
            alpha_prior: GammaPrior::new(1.0, 1.0),
            kappa_prior: GammaPrior::new(10.0, 1.0),
            gamma_prior: GammaPrior::new(3.0, 2.0),
            concentration_prior: GammaPrior::new(1.0, 1.0),
            sample_hyperparameters: true,
        }
    }

    /// With the likelihood switched off, the birth/death kernels (data-driven, with their
    /// proposal-density ratio, and prior) must leave the prior of the unique features of a
    /// lone sequence invariant: Poisson(γ) conditioned on at least one feature. The
    /// data-driven kernel alone only mixes under a flat likelihood when its window posterior
    /// stays near the prior, hence the stronger prior for that case.
    #[test]
    fn birth_death_leaves_the_poisson_prior_invariant() {
        let (data, weak_prior) = toy_data(1, 60, 1);
        let strong_prior = Mniw::new(
            2,
            2,
            12.0,
            vec![0.1, 0.02, 0.02, 0.1],
            vec![0.1, 0.0, 0.0, 0.1],
            vec![20.0, 0.0, 0.0, 20.0],
        )
        .unwrap();
        let mut settings = settings(1);
        for (case, prior, kernels) in [
            ("data-driven", &strong_prior, vec![true]),
            ("prior", &weak_prior, vec![false]),
            ("both", &weak_prior, vec![true, false]),
        ] {
            settings.birth_window = 3;
            let mut chain = Chain::new(&data, prior, &settings, 5);
            chain.flat_likelihood = true;
            chain.refresh();
            let lambda = chain.mass; // γ c / (c + N − 1) with N = 1
            let draws = 60_000;
            let mut histogram = vec![0usize; 40];
            for _ in 0..draws {
                for &data_driven in &kernels {
                    chain.birth_death(0, data_driven, 0.0);
                }
                let first = chain.active_list(0)[0];
                chain.z[0].fill(first);
                chain.prune();
                histogram[chain.feature_count().min(39)] += 1;
            }
            let normaliser = 1.0 - (-lambda).exp();
            for (count, &observed) in histogram.iter().enumerate().take(6).skip(1) {
                let expected = (-lambda).exp() * lambda.powi(count as i32)
                    / (1..=count).map(|v| v as f64).product::<f64>()
                    / normaliser;
                let frequency = observed as f64 / draws as f64;
                assert!(
                    (frequency - expected).abs() < 0.02,
                    "{case}: {count} features: {frequency} vs {expected}"
                );
            }
        }
    }

    /// With the likelihood switched off, shared-feature flips and prior birth/death together
    /// must sample the IBP prior of `F` (conditioned on every sequence having a feature):
    /// the distribution of `K₊` is compared with an enumeration of [`ibp::log_prior`] over
    /// all classes of 3-row matrices.
    #[test]
    fn flips_and_births_sample_the_ibp_prior() {
        let (data, prior) = toy_data(3, 30, 3);
        let mut settings = settings(1);
        settings.gamma_prior = GammaPrior::new(1.0, 2.0);
        let mut chain = Chain::new(&data, &prior, &settings, 11);
        chain.flat_likelihood = true;
        chain.refresh();
        let (mass, concentration) = (chain.mass, chain.concentration);
        // Enumeration over counts of the 7 non-empty histories of 3 rows.
        let max = 5usize;
        let mut expected = [0.0; 12];
        let mut total = 0.0;
        let mut counts = [0usize; 7];
        for mut code in 0..(max + 1).pow(7) {
            for c in counts.iter_mut() {
                *c = code % (max + 1);
                code /= max + 1;
            }
            let covered =
                (0..3).all(|row| (0..7).any(|h| counts[h] > 0 && ((h + 1) >> row) & 1 == 1));
            if !covered {
                continue;
            }
            let columns: Vec<Vec<bool>> = (0..7)
                .flat_map(|h| {
                    std::iter::repeat_n(
                        (0..3).map(|row| ((h + 1) >> row) & 1 == 1).collect(),
                        counts[h],
                    )
                })
                .collect();
            let p = ibp::log_prior(&columns, 3, mass, concentration).exp();
            total += p;
            expected[columns.len().min(11)] += p;
        }
        let draws = 40_000;
        let mut histogram = [0usize; 12];
        for _ in 0..draws {
            for i in 0..3 {
                chain.flip_shared(i);
                chain.birth_death(i, false, 0.0);
                let first = chain.active_list(i)[0];
                chain.z[i].fill(first);
            }
            chain.prune();
            histogram[chain.feature_count().min(11)] += 1;
        }
        for k in 1..6 {
            let frequency = histogram[k] as f64 / draws as f64;
            let probability = expected[k] / total;
            assert!(
                (frequency - probability).abs() < 0.02,
                "K+ = {k}: {frequency} vs {probability}"
            );
        }
    }

    /// After sweeps, the state is consistent: every `z` is an active feature, every feature is
    /// used by some sequence, the caches agree with a fresh computation, and the forward
    /// likelihood from the cache equals one from freshly computed columns.
    #[test]
    fn sweeps_keep_the_state_consistent() {
        let (data, prior) = toy_data(3, 120, 2);
        let settings = settings(4);
        let mut chain = Chain::new(&data, &prior, &settings, 9);
        chain.refresh();
        for _ in 0..15 {
            chain.sweep();
            let log_marginal = chain.sample_thetas();
            chain.sample_hyperparameters();
            assert!(chain.log_joint(log_marginal).is_finite());
            chain.refresh();
            let k = chain.feature_count();
            assert!(k >= 1);
            for i in 0..3 {
                assert_eq!(chain.active[i].len(), k);
                assert_eq!(chain.eta[i].len(), k);
                assert!(chain.eta[i].iter().all(|row| row.len() == k));
                assert!(chain.z[i].iter().all(|&z| z < k && chain.active[i][z]));
            }
            assert!((0..k).all(|f| chain.usage(f) > 0));
            for i in 0..3 {
                let features = chain.active_list(i);
                let cached = chain.sequence_log_likelihood(i, &features);
                // Reference: log-space forward from the emission parameters directly.
                let ka = features.len();
                let mut transition = vec![0.0; ka * ka];
                for (a, &j) in features.iter().enumerate() {
                    let sum: f64 = features.iter().map(|&f| chain.eta[i][j][f]).sum();
                    for (b, &f) in features.iter().enumerate() {
                        transition[a * ka + b] = (chain.eta[i][j][f] / sum).ln();
                    }
                }
                let mut residual = vec![0.0; 2];
                let emission = |t: usize, f: usize, residual: &mut [f64]| {
                    chain.thetas[f].log_likelihood(data.x(i, t), data.y(i, t), residual)
                };
                let mut alpha: Vec<f64> = features
                    .iter()
                    .map(|&f| -(ka as f64).ln() + emission(0, f, &mut residual))
                    .collect();
                for t in 1..data.sequences[i].steps {
                    alpha = (0..ka)
                        .map(|b| {
                            let terms: Vec<f64> =
                                (0..ka).map(|a| alpha[a] + transition[a * ka + b]).collect();
                            let max = terms.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                            max + terms.iter().map(|v| (v - max).exp()).sum::<f64>().ln()
                                + emission(t, features[b], &mut residual)
                        })
                        .collect();
                }
                let max = alpha.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                let reference = max + alpha.iter().map(|v| (v - max).exp()).sum::<f64>().ln();
                assert!((cached - reference).abs() < 1e-8, "{cached} vs {reference}");
            }
        }
    }
}
