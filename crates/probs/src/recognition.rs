//! Using a semi-Markov library on a new trajectory: the most probable labelled segmentation
//! and the posterior over labels (offline, [`Library::segment`]), and the filtered label
//! probabilities at every candidate cut from the data up to it (online,
//! [`Library::recognize`]), and at every sample (online, [`Library::recognize_samples`]).
//! They score segments exactly as training did (`docs/conventions.md`, "Semi-Markov model").

use crate::error::{Error, Result};
use crate::library::Library;
use crate::segmentation::{AssignedSegment, TrajectorySegmentation};
use promp::{StepMarginals, log_sum_exp_iter};
use segment_graph::{Cuts, SegmentGraph, Transitions, semi_markov};

/// The longest duration [`Library::recognize_samples`] sums over, in samples (it bounds the
/// cost; each primitive's own bound is its duration quantile at `μ + 4σ`).
pub const MAX_RUNNING_DURATION: usize = 5000;

/// Per-sample online recognition of one trajectory ([`Library::recognize_samples`]).
#[derive(Debug, Clone)]
pub struct Recognition {
    /// Number of primitives `K`.
    pub primitives: usize,
    /// `T × K`, row-major: `p(primitive k is running at t | y_0 … y_t)`, every row a
    /// distribution (zeros where no labelled segmentation explains the prefix).
    pub probabilities: Vec<f64>,
    /// The filter at the candidate cut points ([`Library::recognize`]).
    pub filtering: semi_markov::Filtering,
}

impl Recognition {
    /// Number of samples `T`.
    pub fn len(&self) -> usize {
        self.probabilities.len() / self.primitives.max(1)
    }

    /// True for a recognition of no samples (never produced).
    pub fn is_empty(&self) -> bool {
        self.probabilities.is_empty()
    }

    /// The `K` probabilities of sample `t`.
    ///
    /// # Panics
    /// When `t ≥ T`.
    pub fn at(&self, t: usize) -> &[f64] {
        &self.probabilities[t * self.primitives..(t + 1) * self.primitives]
    }

    /// The most probable running primitive at every sample (ties to the lower index).
    pub fn most_probable(&self) -> Vec<usize> {
        (0..self.len())
            .map(|t| {
                let row = self.at(t);
                (0..row.len()).fold(0, |best, k| if row[k] > row[best] { k } else { best })
            })
            .collect()
    }
}

/// The offline result of [`Library::segment`].
#[derive(Debug, Clone)]
pub struct Segmented {
    /// The most probable labelled segmentation (Viterbi); its `log_likelihood` is `log Z`.
    pub segmentation: TrajectorySegmentation,
    /// The posterior over every segment of the candidate graph and label (`γ`), the expected
    /// transitions and `log Z`.
    pub posterior: semi_markov::LabelledPosterior,
    /// The segment graph the posterior is over.
    pub graph: SegmentGraph,
}

impl Segmented {
    /// For every segment of the most probable segmentation, the posterior probability of each
    /// primitive given that the segment is in the segmentation:
    /// `p(k | s) = p(s, k) / α_s` (`γ_{s,k} / α_s`, "Semi-Markov model"), `K` values each.
    pub fn segment_probabilities(&self) -> Vec<Vec<f64>> {
        let points = self.graph.cuts().points();
        let labels = self.posterior.labels;
        self.segmentation
            .segments
            .iter()
            .map(|assigned| {
                let start = points.binary_search(&assigned.start);
                let end = points.binary_search(&assigned.end);
                let index = match (start, end) {
                    (Ok(i), Ok(j)) => self.graph.index(segment_graph::Segment::new(i, j)),
                    _ => None,
                };
                match index {
                    Some(s) if self.posterior.alpha[s] > 0.0 => self.posterior.marginals
                        [s * labels..(s + 1) * labels]
                        .iter()
                        .map(|p| p / self.posterior.alpha[s])
                        .collect(),
                    _ => vec![0.0; labels],
                }
            })
            .collect()
    }
}

impl Library {
    /// The semi-Markov model, or the error that says a paper-model library cannot do this.
    fn semi_markov_model(&self) -> Result<&crate::library::SemiMarkov> {
        self.semi_markov.as_ref().ok_or_else(|| {
            Error::config(
                "library",
                "a library of the paper's model has no durations or transitions; train with model semi-markov",
            )
        })
    }

    /// The log-factor of every (segment, primitive) of `graph` for `data` (data units):
    /// `c · log p(s | θ_k) + log p(d_s | k) − cost`, with `log A`.
    fn labelled_scores(
        &self,
        data: faer::MatRef<'_, f64>,
        graph: &SegmentGraph,
    ) -> Result<(Vec<f64>, Transitions)> {
        let model = self.semi_markov_model()?;
        let last_point = graph.point_count() - 1;
        let mut scores = Vec::with_capacity(graph.len() * self.len());
        for segment in graph.segments() {
            let (start, end) = graph.rows(*segment);
            let terms =
                self.segment_log_likelihoods(data, start, end, segment.end == last_point)?;
            let d = (end - start) as f64;
            for (term, duration) in terms.iter().zip(&model.durations) {
                scores.push(term + duration.log_probability(d) - model.segment_cost);
            }
        }
        Ok((scores, model.log_transitions()?))
    }

    /// The segment graph of `data` over the candidate cuts `cuts`.
    fn graph_of(data: faer::MatRef<'_, f64>, cuts: &Cuts) -> Result<SegmentGraph> {
        if cuts.len() != data.nrows() {
            return Err(Error::Trajectory {
                index: 0,
                name: "trajectory".into(),
                message: format!(
                    "the cuts are for {} rows, the trajectory has {}",
                    cuts.len(),
                    data.nrows()
                ),
            });
        }
        SegmentGraph::new(cuts.clone(), None).map_err(|source| Error::Graph {
            context: "candidate cuts".into(),
            source: Box::new(source),
        })
    }

    /// Segments a new trajectory (`data` in data units, candidate cuts `cuts`) with a
    /// semi-Markov library: the most probable labelled segmentation and the posterior over
    /// segments and labels, as training's E-step computes them (the cut prior as its cost
    /// per segment, which changes no posterior).
    ///
    /// # Errors
    /// [`Error::Config`] for a library of the paper's model; [`Error::Trajectory`] for a wrong
    /// number of columns or cuts of another length; [`Error::Graph`] when no labelled
    /// segmentation has a finite score.
    pub fn segment(&self, data: faer::MatRef<'_, f64>, cuts: &Cuts) -> Result<Segmented> {
        let graph = Self::graph_of(data, cuts)?;
        let (scores, transitions) = self.labelled_scores(data, &graph)?;
        let failed = |source| Error::Graph {
            context: "semi-Markov posterior".into(),
            source: Box::new(source),
        };
        let posterior = semi_markov::posterior(&graph, &scores, &transitions).map_err(failed)?;
        let best = semi_markov::most_probable(&graph, &scores, &transitions).map_err(failed)?;
        let segments: Vec<AssignedSegment> = best
            .segments
            .iter()
            .map(|s| {
                let (start, end) = graph.rows(s.segment);
                AssignedSegment {
                    start,
                    end,
                    primitive: s.label,
                }
            })
            .collect();
        let segmentation = TrajectorySegmentation {
            cuts: best.cuts(&graph),
            segments,
            log_likelihood: posterior.log_z,
        };
        Ok(Segmented {
            segmentation,
            posterior,
            graph,
        })
    }

    /// Online recognition: at every candidate cut point `j` (rows `0`, the cuts, `T − 1`),
    /// from the samples up to it only, the probability of each primitive for the segment that
    /// ends there if a boundary is there (`boundary_label`), and for the last segment if the
    /// demonstration ended there (`final_label`) — the normalised forward messages of the
    /// semi-Markov model ([`semi_markov::filter`]). At the last cut point `final_label` is the
    /// offline posterior of the last segment's label ([`Library::segment`]).
    ///
    /// # Errors
    /// As [`Library::segment`].
    pub fn recognize(
        &self,
        data: faer::MatRef<'_, f64>,
        cuts: &Cuts,
    ) -> Result<semi_markov::Filtering> {
        let graph = Self::graph_of(data, cuts)?;
        let (scores, transitions) = self.labelled_scores(data, &graph)?;
        semi_markov::filter(&graph, &scores, &transitions).map_err(|source| Error::Graph {
            context: "semi-Markov filter".into(),
            source: Box::new(source),
        })
    }

    /// Online recognition at every sample: from the samples `y_0 … y_t` only, the probability
    /// that primitive `k` is running at `t`. The running segment started at a candidate cut
    /// `c_i ≤ t` (or at row 0) and lasts `d ≥ t − c_i` samples, unknown; with the forward
    /// messages `F[i, k']` ([`semi_markov::filter`]) of the segmentations of `y_0 … y_{c_i}`,
    ///
    /// `p(k running at t | y_{0..t}) ∝ Σ_i [Σ_{k'} F[i, k'] A[k', k]] · Σ_{d ≥ t − c_i} p(d | k)
    /// · Π_{r = c_i}^{t} N(y_r | φ(z_r)ᵀ μ_k, φ(z_r)ᵀ Σ_k φ(z_r) + Σ_y)^c`
    ///
    /// with `A[START, k]` for `i = 0`, the phase `z_r = (r − c_i) / d` and the weight `c` of the
    /// library's scorer: the per-step likelihood (the product before Eq. 3) of the segment's
    /// first `t − c_i + 1` rows if it lasts `d`, relative to its first sample when the library
    /// is translation invariant (whose first row is then not scored). The split and
    /// fine-shape likelihoods score running segments per step too (their projections need the
    /// whole segment). `d` runs
    /// up to each primitive's `exp(μ_k + 4σ_k)` (at most [`MAX_RUNNING_DURATION`]). At the
    /// last sample the stream has ended: there the row is the filter of the last segment's
    /// label, [`semi_markov::Filtering::final_label_at`] of the last cut point, which equals
    /// the offline posterior ([`Library::segment`]).
    ///
    /// The candidate cuts are the caller's: a heuristic run on the whole stream may have used
    /// a few samples after a cut to place it (its derivative window).
    ///
    /// Cost: `O(N · d_max² · K · D²)` for `N` candidate cuts.
    ///
    /// # Errors
    /// As [`Library::segment`]; [`Error::Promp`] when a primitive's marginals cannot be
    /// computed at some length.
    pub fn recognize_samples(
        &self,
        data: faer::MatRef<'_, f64>,
        cuts: &Cuts,
    ) -> Result<Recognition> {
        let filtering = self.recognize(data, cuts)?;
        let model = self.semi_markov_model()?;
        let transitions = model.log_transitions()?;
        let labels = self.len();
        let rows = data.nrows();
        let dims = self.dims();
        let points = cuts.count() + 2;
        // The log-weight of a segment of label k starting at each cut point but the last.
        let starts: Vec<(usize, Vec<f64>)> = (0..points - 1)
            .map(|j| {
                let entering = (0..labels)
                    .map(|k| {
                        if j == 0 {
                            transitions.log_start(k)
                        } else {
                            log_sum_exp_iter((0..labels).map(|from| {
                                filtering.log_forward[j * labels + from]
                                    + transitions.log_between(from, k)
                            }))
                        }
                    })
                    .collect();
                (cuts.point(j), entering)
            })
            .collect();
        let longest: Vec<usize> = model
            .durations
            .iter()
            .map(|d| {
                let bound = (d.log_mean + 4.0 * d.log_std).exp().ceil();
                if bound.is_finite() {
                    (bound as usize).clamp(2, MAX_RUNNING_DURATION)
                } else {
                    MAX_RUNNING_DURATION
                }
            })
            .collect();
        let d_max = longest.iter().copied().max().unwrap_or(2);
        let pre = &self.preprocessing;
        let scaled = faer::Mat::from_fn(rows, dims, |t, d| pre.apply(d, data[(t, d)]));
        let scorer = &self.scorer;
        let c = scorer.weight;
        let mut running = vec![f64::NEG_INFINITY; rows * labels];
        let failed = |n: usize| {
            move |source: promp::Error| Error::Promp {
                context: format!("marginals of length {n}"),
                source: Box::new(source),
            }
        };
        for d in 1..=d_max {
            let n = d + 1;
            let active: Vec<usize> = (0..labels).filter(|&k| d <= longest[k]).collect();
            let features = promp::feature_matrix(&self.basis, n).map_err(failed(n))?;
            let marginals: Vec<Option<StepMarginals>> = (0..labels)
                .map(|k| {
                    if active.contains(&k) {
                        self.primitives[k]
                            .promp
                            .marginals_with_features(features.as_ref())
                            .map(Some)
                    } else {
                        Ok(None)
                    }
                })
                .collect::<std::result::Result<_, _>>()
                .map_err(failed(n))?;
            for (start, entering) in &starts {
                let start = *start;
                let last = (start + d).min(rows - 1);
                let shape = faer::Mat::from_fn(n, dims, |i, col| {
                    let r = start + i;
                    if r >= rows {
                        0.0
                    } else if scorer.translation_invariant {
                        scaled[(r, col)] - scaled[(start, col)]
                    } else {
                        scaled[(r, col)]
                    }
                });
                for &k in &active {
                    let Some(marginal) = &marginals[k] else {
                        continue;
                    };
                    let mut total = entering[k] + model.durations[k].log_probability(d as f64)
                        - model.segment_cost;
                    if total == f64::NEG_INFINITY {
                        continue;
                    }
                    for i in 0..=last - start {
                        if i > 0 || !scorer.translation_invariant {
                            total += c * marginal.log_likelihood(shape.as_ref(), i..i + 1);
                        }
                        let cell = &mut running[(start + i) * labels + k];
                        *cell = log_add(*cell, total);
                    }
                }
            }
        }
        let mut probabilities = Vec::with_capacity(rows * labels);
        for t in 0..rows {
            if t + 1 == rows {
                probabilities.extend_from_slice(filtering.final_label_at(points - 1));
                continue;
            }
            let row = &running[t * labels..(t + 1) * labels];
            let total = log_sum_exp_iter(row.iter().copied());
            if total.is_finite() {
                probabilities.extend(row.iter().map(|v| (v - total).exp()));
            } else {
                probabilities.extend(std::iter::repeat_n(0.0, labels));
            }
        }
        Ok(Recognition {
            primitives: labels,
            probabilities,
            filtering,
        })
    }
}

/// `log(e^a + e^b)`.
fn log_add(a: f64, b: f64) -> f64 {
    let (high, low) = if a > b { (a, b) } else { (b, a) };
    if low == f64::NEG_INFINITY {
        high
    } else {
        high + (low - high).exp().ln_1p()
    }
}
