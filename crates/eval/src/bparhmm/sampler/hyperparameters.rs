//! Steps 3 and 4 of a sweep (see the parent module): the hyper-parameters `γ`, `c`, `α`, `κ`
//! given the features and the transition weights, and the collapsed joint
//! `ln p(y, z, F, α, κ, γ, c)` by which a chain keeps its best sample.

use super::{Chain, draw_gamma};
use crate::bparhmm::{GammaPrior, ibp};
use rand::RngExt;
use statrs::function::gamma::ln_gamma;

fn ln_gamma_density(x: f64, prior: GammaPrior) -> f64 {
    prior.shape * prior.rate.ln() - ln_gamma(prior.shape) + (prior.shape - 1.0) * x.ln()
        - prior.rate * x
}

impl Chain<'_> {
    fn feature_columns(&self) -> Vec<Vec<bool>> {
        (0..self.feature_count())
            .map(|k| self.active.iter().map(|a| a[k]).collect())
            .collect()
    }

    /// `γ` (Gibbs), `c`, `α`, `κ` (random-walk Metropolis on the log scale).
    pub(super) fn sample_hyperparameters(&mut self) {
        let n = self.data.sequences.len();
        let columns = self.feature_columns();
        let used = columns.len() as f64;
        // γ | F, c ~ Gamma(a + K₊, b + Σ_i c/(c+i−1)).
        let prior = self.settings.gamma_prior;
        let rate = prior.rate + ibp::harmonic(n, self.concentration);
        self.mass = draw_gamma(prior.shape + used, &mut self.rng) / rate;
        // c | F, γ.
        let concentration_target = |c: f64, mass: f64| {
            ibp::log_prior(&columns, n, mass, c)
                + ln_gamma_density(c, self.settings.concentration_prior)
                + c.ln()
        };
        let mut value = concentration_target(self.concentration, self.mass);
        for _ in 0..10 {
            let proposal = self.concentration * (0.5 * self.standard_normal()).exp();
            let proposed = concentration_target(proposal, self.mass);
            if self.accept(proposed - value) {
                self.concentration = proposal;
                value = proposed;
            }
        }
        // α, κ | η: ln Gamma(η_jk; α + κ δ_jk, 1) over the active entries.
        let (mut log_diagonal, mut log_off, mut n_diagonal, mut n_off) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let features = self.active_list(i);
            for &j in &features {
                for &k in &features {
                    let value = self.eta[i][j][k].ln();
                    if j == k {
                        log_diagonal += value;
                        n_diagonal += 1.0;
                    } else {
                        log_off += value;
                        n_off += 1.0;
                    }
                }
            }
        }
        let (alpha_prior, kappa_prior) = (self.settings.alpha_prior, self.settings.kappa_prior);
        let target = |alpha: f64, kappa: f64| {
            (alpha + kappa - 1.0) * log_diagonal - n_diagonal * ln_gamma(alpha + kappa)
                + (alpha - 1.0) * log_off
                - n_off * ln_gamma(alpha)
                + ln_gamma_density(alpha, alpha_prior)
                + ln_gamma_density(kappa, kappa_prior)
                + alpha.ln()
                + kappa.ln()
        };
        let mut value = target(self.alpha, self.kappa);
        for _ in 0..10 {
            let alpha = self.alpha * (0.3 * self.standard_normal()).exp();
            let proposed = target(alpha, self.kappa);
            if self.accept(proposed - value) {
                self.alpha = alpha;
                value = proposed;
            }
            let kappa = self.kappa * (0.3 * self.standard_normal()).exp();
            let proposed = target(self.alpha, kappa);
            if self.accept(proposed - value) {
                self.kappa = kappa;
                value = proposed;
            }
        }
    }

    fn standard_normal(&mut self) -> f64 {
        self.rng.sample(rand_distr::StandardNormal)
    }

    /// Collapsed joint `ln p(y, z, F, α, κ, γ, c)`: IBP prior, Dirichlet-multinomial
    /// state sequences (uniform initial state over the active features), MNIW marginals.
    pub(super) fn log_joint(&self, log_marginal: f64) -> f64 {
        let n = self.data.sequences.len();
        let mut value = ibp::log_prior(&self.feature_columns(), n, self.mass, self.concentration);
        for i in 0..n {
            let features = self.active_list(i);
            let ka = features.len();
            value -= (ka as f64).ln();
            let counts = self.transition_counts(i, &features);
            for a in 0..ka {
                let row = &counts[a * ka..(a + 1) * ka];
                let total_prior = ka as f64 * self.alpha + self.kappa;
                let total: f64 = row.iter().sum();
                value += ln_gamma(total_prior) - ln_gamma(total_prior + total);
                for (b, &count) in row.iter().enumerate() {
                    if count > 0.0 {
                        let prior = self.alpha + if a == b { self.kappa } else { 0.0 };
                        value += ln_gamma(prior + count) - ln_gamma(prior);
                    }
                }
            }
        }
        value += ln_gamma_density(self.alpha, self.settings.alpha_prior)
            + ln_gamma_density(self.kappa, self.settings.kappa_prior)
            + ln_gamma_density(self.mass, self.settings.gamma_prior)
            + ln_gamma_density(self.concentration, self.settings.concentration_prior);
        value + log_marginal
    }
}
