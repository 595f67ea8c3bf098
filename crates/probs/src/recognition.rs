//! Using a semi-Markov library on a new trajectory: the most probable labelled segmentation
//! and the posterior over labels (offline, [`Library::segment`]), and the filtered label
//! probabilities at every candidate cut from the data up to it (online,
//! [`Library::recognize`]). Both score segments exactly as training did
//! (`docs/conventions.md`, "Semi-Markov model").

use crate::error::{Error, Result};
use crate::library::Library;
use crate::segmentation::{AssignedSegment, TrajectorySegmentation};
use segment_graph::{Cuts, SegmentGraph, Transitions, semi_markov};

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

impl Library {
    /// The log-factor of every (segment, primitive) of `graph` for `data` (data units):
    /// `c · log p(s | θ_k) + log p(d_s | k) − cost`, with `log A`.
    fn labelled_scores(
        &self,
        data: faer::MatRef<'_, f64>,
        graph: &SegmentGraph,
    ) -> Result<(Vec<f64>, Transitions)> {
        let model = self.semi_markov.as_ref().ok_or_else(|| {
            Error::config(
                "library",
                "a library of the paper's model has no durations or transitions; train with model semi-markov",
            )
        })?;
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
}
