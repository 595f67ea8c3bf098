//! Library assembly: the [`Library`] and the most probable segmentations of a mixture and
//! its E-step, with each segment labelled by its most probable primitive.

use super::Em;
use super::e_step::EStep;
use super::m_step::Mixture;
use crate::application::Application;
use crate::data::Trajectory;
use crate::library::{DurationStats, FORMAT_VERSION, Library, Primitive, SemiMarkov};
use crate::results::{AssignedSegment, Model, TrajectorySegmentation};
use crate::scorer::{Likelihood, SegmentScorer};
use crate::transitions::Transitions;

impl Em<'_> {
    /// The library and segmentations of a mixture and its E-step.
    pub(crate) fn model(&self, trajectories: &[Trajectory], mixture: &Mixture, e: &EStep) -> Model {
        let context = &self.context;
        let mut lengths: Vec<Vec<usize>> = vec![Vec::new(); mixture.promps.len()];
        let mut segmentations = Vec::with_capacity(e.map.len());
        for (t, segments) in e.map.iter().enumerate() {
            let graph = &context.graphs[t];
            let mut assigned = Vec::with_capacity(segments.len());
            for (i, segment) in segments.iter().enumerate() {
                let g = context.global(t, *segment);
                let (start, end) = graph.rows(*segment);
                // The semi-Markov model labels the most probable segmentation jointly
                // (Viterbi); the paper's model by each segment's best primitive.
                let primitive = match &e.semi_markov {
                    Some(step) => step.labels[t][i],
                    None => e.best[g],
                };
                lengths[primitive].push(end - start + 1);
                assigned.push(AssignedSegment {
                    start,
                    end,
                    primitive,
                });
            }
            let cuts = assigned.iter().skip(1).map(|s| s.start).collect();
            segmentations.push(TrajectorySegmentation {
                cuts,
                segments: assigned,
                log_likelihood: e.log_z[t],
            });
        }
        let primitives = mixture
            .promps
            .iter()
            .zip(mixture.gmm.weights())
            .zip(&lengths)
            .map(|((promp, &weight), lengths)| Primitive {
                weight,
                promp: promp.clone(),
                duration: DurationStats::from_lengths(lengths),
            })
            .collect();
        let library = Library {
            format_version: FORMAT_VERSION,
            columns: trajectories[0].columns.clone(),
            dt: trajectories[0].dt,
            preprocessing: context.preprocessing.clone(),
            basis: context.basis.clone(),
            ridge: self.params.basis.ridge,
            scorer: SegmentScorer {
                likelihood: if mixture.fine.is_some() {
                    Likelihood::FineShape
                } else {
                    context.scorer.likelihood
                },
                // The fine-shape EM scores with `c = 1` ([`super::fine`]).
                weight: if mixture.fine.is_some() {
                    1.0
                } else {
                    context.scorer.weight
                },
                fine: mixture.fine.clone(),
                ..context.scorer.clone()
            },
            transitions: Transitions::count(mixture.promps.len(), &segmentations)
                .expect("primitive ids come from this mixture"),
            semi_markov: mixture.order.as_ref().map(|order| SemiMarkov {
                transitions: order
                    .transitions
                    .log_table()
                    .iter()
                    .map(|v| v.exp())
                    .collect(),
                durations: order.durations.clone(),
                segment_cost: self.segment_cost_of(mixture),
            }),
            training: trajectories.iter().map(|t| t.name.clone()).collect(),
            application: Application::default(),
            primitives,
        };
        Model {
            library,
            segmentations,
        }
    }
}
