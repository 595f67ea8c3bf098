//! The prior over cuts (paper Eq. 8).

use crate::error::{Error, Result};
use crate::graph::{Segment, SegmentGraph};
use serde::{Deserialize, Serialize};

/// The cut prior of Eq. 8: `p(c_s) = (1 − p_c)^{c_s} p_c` for a segment that skips `c_s`
/// candidate cuts, with `0 < p_c < 1` the probability that a candidate cut is a true cut.
///
/// Eq. 8 writes the segmentation prior as `p(S) = p_c ∏_{s∈S} p(c_s)`; the leading `p_c` is
/// the same for every segmentation, so it changes `log Z` by [`Self::log_p_cut`] and no `α`.
/// Summed over all `2^N` segmentations, `∏_{s∈S} p(c_s) = p_c` (each candidate is
/// independently a cut with probability `p_c`, and the final segment contributes one extra
/// `p_c`): the normalised Bernoulli prior is `∏ p(c_s) / p_c`.
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "CutPriorParameters", into = "CutPriorParameters")]
pub struct CutPrior {
    p_cut: f64,
    log_p_cut: f64,
    log_not_cut: f64,
}

/// The serialised form of a [`CutPrior`]: only `p_c`, validated on deserialisation.
#[derive(Copy, Clone, Serialize, Deserialize)]
struct CutPriorParameters {
    p_cut: f64,
}

impl TryFrom<CutPriorParameters> for CutPrior {
    type Error = Error;
    fn try_from(parameters: CutPriorParameters) -> Result<Self> {
        Self::new(parameters.p_cut)
    }
}

impl From<CutPrior> for CutPriorParameters {
    fn from(prior: CutPrior) -> Self {
        Self { p_cut: prior.p_cut }
    }
}

impl CutPrior {
    /// The prior with cut probability `p_cut = p_c`.
    ///
    /// # Errors
    /// [`Error::InvalidCutProbability`] unless `0 < p_cut < 1` (NaN included).
    pub fn new(p_cut: f64) -> Result<Self> {
        if !(p_cut > 0.0 && p_cut < 1.0) {
            return Err(Error::InvalidCutProbability { p_cut });
        }
        Ok(Self {
            p_cut,
            log_p_cut: p_cut.ln(),
            log_not_cut: (-p_cut).ln_1p(),
        })
    }

    /// The prior whose cost per segment is `cost = ln((1 − p_c)/p_c)` nats, i.e.
    /// `p_c = 1/(1 + e^cost)`, with `log p_c = −ln(1 + e^cost)` and `log(1 − p_c) =
    /// −ln(1 + e^−cost)` computed without forming `p_c`, so costs far beyond the range of
    /// `f64` probabilities (`p_c < 1e-308`) stay exact in log space. [`Self::p_cut`] then
    /// reports the smallest positive normal `f64`.
    ///
    /// # Errors
    /// [`Error::InvalidCutProbability`] (with `p_c = NaN`) unless `cost` is finite.
    pub fn from_cost(cost: f64) -> Result<Self> {
        if !cost.is_finite() {
            return Err(Error::InvalidCutProbability { p_cut: f64::NAN });
        }
        // ln(1 + e^x), stable for large |x|.
        let softplus = |x: f64| {
            if x > 0.0 {
                x + (-x).exp().ln_1p()
            } else {
                x.exp().ln_1p()
            }
        };
        let log_p_cut = -softplus(cost);
        Ok(Self {
            p_cut: log_p_cut.exp().max(f64::MIN_POSITIVE),
            log_p_cut,
            log_not_cut: -softplus(-cost),
        })
    }

    /// The cut probability `p_c`.
    pub fn p_cut(&self) -> f64 {
        self.p_cut
    }

    /// `log p_c`: the constant leading factor of Eq. 8's `p(S)`. Add it to `log Z` computed
    /// with [`SegmentGraph::log_priors`] to obtain Eq. 6's `log p(τ | Θ)` exactly.
    pub fn log_p_cut(&self) -> f64 {
        self.log_p_cut
    }

    /// Eq. 8: `log p(c_s) = c_s · log(1 − p_c) + log p_c`.
    pub fn log_prior(&self, segment: Segment) -> f64 {
        segment.skipped() as f64 * self.log_not_cut + self.log_p_cut
    }
}

impl SegmentGraph {
    /// Eq. 8's `log p(c_s)` for every segment, in graph order: add it to each segment's
    /// log-likelihood to obtain the log-factors `log f(s)` of Eq. 11.
    pub fn log_priors(&self, prior: &CutPrior) -> Vec<f64> {
        self.segments()
            .iter()
            .map(|&segment| prior.log_prior(segment))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Cuts;

    #[test]
    fn log_prior_matches_eq_8_in_probability_space() {
        for p_cut in [1e-8, 0.1, 0.5, 0.9] {
            let prior = CutPrior::new(p_cut).unwrap();
            for skipped in 0..6 {
                let segment = Segment::new(2, 3 + skipped);
                let direct = ((1.0 - p_cut).powi(skipped as i32) * p_cut).ln();
                assert!((prior.log_prior(segment) - direct).abs() <= 1e-12 * direct.abs());
            }
        }
    }

    #[test]
    fn a_cost_per_segment_is_the_log_odds_of_not_cutting() {
        for p_cut in [1e-12, 0.1, 0.5, 0.9] {
            let direct = CutPrior::new(p_cut).unwrap();
            let cost = ((1.0 - p_cut) / p_cut).ln();
            let from_cost = CutPrior::from_cost(cost).unwrap();
            for skipped in 0..4 {
                let segment = Segment::new(1, 2 + skipped);
                let (a, b) = (direct.log_prior(segment), from_cost.log_prior(segment));
                assert!(
                    (a - b).abs() <= 1e-10 * a.abs().max(1.0),
                    "{p_cut}: {a} vs {b}"
                );
            }
        }
        // Far beyond f64 probabilities: log p_c = −cost to within e^−cost, log(1 − p_c) ≈ 0.
        let huge = CutPrior::from_cost(2000.0).unwrap();
        assert_eq!(huge.log_p_cut(), -2000.0);
        assert_eq!(huge.log_prior(Segment::new(0, 3)), -2000.0);
        assert!(CutPrior::from_cost(f64::NAN).is_err());
    }

    #[test]
    fn rejects_probabilities_outside_the_open_interval() {
        for p_cut in [0.0, 1.0, -0.5, 1.5, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                CutPrior::new(p_cut),
                Err(Error::InvalidCutProbability { .. })
            ));
        }
    }

    #[test]
    fn serialises_p_cut_only_and_validates_on_read() {
        let prior = CutPrior::new(0.25).unwrap();
        let text = serde_json::to_string(&prior).unwrap();
        assert_eq!(text, r#"{"p_cut":0.25}"#);
        assert_eq!(serde_json::from_str::<CutPrior>(&text).unwrap(), prior);
        assert!(serde_json::from_str::<CutPrior>(r#"{"p_cut":1.5}"#).is_err());
    }

    #[test]
    fn log_priors_follow_graph_order() {
        let graph = SegmentGraph::new(Cuts::new(10, vec![2, 4, 6]).unwrap(), None).unwrap();
        let prior = CutPrior::new(0.3).unwrap();
        let priors = graph.log_priors(&prior);
        assert_eq!(priors.len(), graph.len());
        for (k, segment) in graph.segments().iter().enumerate() {
            assert_eq!(priors[k], prior.log_prior(*segment));
        }
    }
}
