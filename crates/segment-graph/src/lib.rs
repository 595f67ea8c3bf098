//! Cut candidates, segment enumeration and exact log-space message passing over all
//! segmentations of a trajectory — the E-step of ProbS (paper: "Expectation Step",
//! Eqs. 11–18, Figures 3–5).
//!
//! A trajectory of `T` samples with candidate cuts `c_1 < … < c_N` ([`Cuts`]) has the cut
//! points `c_0 = 0 < c_1 < … < c_N < c_{N+1} = T − 1`. A [`Segment`] `s_{i,j}` runs from cut
//! point `i` to cut point `j`; a segmentation is a chain of segments from `0` to `N + 1`
//! (`2^N` of them). The [`SegmentGraph`] holds all `|A| = (N+1)(N+2)/2` segments, or, with a
//! maximum span `L` (beyond the paper), only those that skip at most `L` candidate cuts,
//! which makes every pass linear in `N`.
//!
//! Given one log-factor `log f(s) = log p(c_s) + log p(s | Θ)` per segment (prior of Eq. 8
//! from [`CutPrior`], likelihood from the caller), [`posterior`] computes `log Z` and every
//! `α_s` of Eq. 12 by forward–backward message passing in log space (O(|A|)), checking that
//! `log Z` agrees forwards and backwards; [`most_probable`] is the max-product (Viterbi)
//! segmentation `S*` of Algorithm 1; [`sample`] draws segmentations from the posterior.
//! [`reference::enumerate`] evaluates Eq. 11 by brute force, for tests.
//!
//! [`semi_markov`] (beyond the paper, issue 18) labels every segment with a primitive and
//! adds log-transitions between consecutive labels: forward–backward over (cut point,
//! label) gives `log Z`, the (segment, label) marginals and the expected transition counts,
//! Viterbi the most probable labelled segmentation, the normalised forward messages the
//! online filter; [`reference::enumerate_labelled`] is its brute force.
//!
//! # Example
//! ```
//! use probseg_segment_graph::{posterior, most_probable, Cuts, CutPrior, SegmentGraph};
//!
//! // 10 samples, candidate cuts at samples 3 and 6.
//! let graph = SegmentGraph::new(Cuts::new(10, vec![3, 6])?, None)?;
//! assert_eq!(graph.len(), 6); // s01 s02 s03 s12 s13 s23
//! let prior = CutPrior::new(0.5)?;
//! // log f(s) = log p(c_s) + log p(s | Θ); here a made-up likelihood that prefers s_{0,2}.
//! let log_factors: Vec<f64> = graph
//!     .segments()
//!     .iter()
//!     .map(|&s| prior.log_prior(s) + if (s.start, s.end) == (0, 2) { 5.0 } else { -1.0 })
//!     .collect();
//! let result = posterior(&graph, &log_factors)?;
//! // Every sample is covered by exactly one segment of any segmentation: the α of the
//! // segments scoring sample 4 sum to one.
//! let covering: f64 = graph
//!     .segments()
//!     .iter()
//!     .zip(&result.alpha)
//!     .filter(|(s, _)| graph.scored_rows(**s).contains(&4))
//!     .map(|(_, alpha)| alpha)
//!     .sum();
//! assert!((covering - 1.0).abs() < 1e-12);
//! let best = most_probable(&graph, &log_factors)?;
//! assert_eq!(best.cuts(&graph), vec![6]); // s_{0,2} then s_{2,3}
//! # Ok::<(), probseg_segment_graph::Error>(())
//! ```

mod cuts;
mod error;
mod graph;
mod messages;
mod prior;
pub mod reference;
pub mod semi_markov;

pub use cuts::Cuts;
pub use error::{Error, Result};
pub use graph::{MAX_SEGMENTS, Segment, SegmentGraph};
pub use messages::{
    LOG_Z_RELATIVE_TOLERANCE, Posterior, Segmentation, most_probable, posterior, sample,
};
pub use prior::CutPrior;
pub use semi_markov::{
    Filtering, LabelledPosterior, LabelledSegment, LabelledSegmentation, Transitions,
};

// The crates whose types the public API uses, so that users need no matching versions.
pub use rand;
