//! The prepared context of a run: everything that does not change between EM iterations —
//! the preprocessed data, the segment graphs with their cut priors (Eq. 8), the projections
//! `W` of all segments (Eq. 19, each by Eq. 1; kept, or computed when a step asks for them)
//! and the segment scorer.

use crate::data::Trajectory;
use crate::error::{Error, Result};
use crate::library::Preprocessing;
use crate::params::{Likelihood, Params};
use crate::scorer::SegmentScorer;
use faer::{Mat, MatRef};
use promp::{Projector, RbfBasis, StepFeatures};
use rayon::prelude::*;
use segment_graph::{CutPrior, Cuts, Segment, SegmentGraph};
use std::collections::BTreeMap;
use std::sync::Arc;

/// With [`Extensions::learn_noise`](crate::params::Extensions::learn_noise), the learned
/// observation noise of a dimension is at least this fraction of the data's variance in that
/// dimension (keeps `Σ_y` positive for segments the basis represents exactly).
const LEARNED_NOISE_FLOOR: f64 = 1e-6;

/// The trajectories as the EM sees them: the caller's own when the preprocessing changes
/// nothing (no copy of what may be gigabytes of fleet data), otherwise the preprocessed copy.
pub(crate) enum Data<'a> {
    /// The caller's trajectories, unchanged.
    Borrowed(&'a [Trajectory]),
    /// The preprocessed copies.
    Owned(Vec<Mat<f64>>),
}

impl Data<'_> {
    /// Trajectory `t`.
    pub(crate) fn get(&self, t: usize) -> MatRef<'_, f64> {
        match self {
            Data::Borrowed(trajectories) => trajectories[t].data.as_ref(),
            Data::Owned(data) => data[t].as_ref(),
        }
    }

    /// Every trajectory, in order.
    fn all(&self) -> Vec<MatRef<'_, f64>> {
        match self {
            Data::Borrowed(trajectories) => trajectories.iter().map(|t| t.data.as_ref()).collect(),
            Data::Owned(data) => data.iter().map(Mat::as_ref).collect(),
        }
    }
}

/// `W` (Eq. 19): the projections of the segments, `D·B` weights each (dimension-major). They
/// are kept for the run, one row per global segment, when all of them fit in
/// [`limits::PROJECTION_CACHE_BYTES`](crate::limits::PROJECTION_CACHE_BYTES) or the split
/// likelihood reads them in every E-step; otherwise each step computes those it asks for
/// ([`Context::projection_rows`]), bit-identical to the kept ones (the same operator applied
/// to the same shape), so that memory does not grow with segments × weights.
pub(crate) struct Projections {
    /// `D·B`.
    pub(crate) width: usize,
    /// Row-major, segments × `width`, when kept.
    stored: Option<Vec<f64>>,
}

impl Projections {
    /// Whether the projections are kept for the run.
    #[cfg(test)]
    pub(crate) fn kept(&self) -> bool {
        self.stored.is_some()
    }

    /// The kept projection of global segment `g`.
    ///
    /// # Panics
    /// When the projections are not kept: the split likelihood always keeps them; other users
    /// go through [`Context::projection_rows`].
    pub(crate) fn stored_row(&self, g: usize) -> &[f64] {
        let stored = self.stored.as_ref().expect("projections kept");
        &stored[g * self.width..(g + 1) * self.width]
    }
}

/// Everything that does not change between iterations. Segments are numbered globally: the
/// segments of trajectory `t` are `offsets[t] ..` in the order of its graph.
pub(crate) struct Context<'a> {
    /// The preprocessed trajectories.
    pub(crate) data: Data<'a>,
    /// One segment graph per trajectory.
    pub(crate) graphs: Vec<SegmentGraph>,
    /// `log p(c_s)` (Eq. 8) of every segment of every graph.
    pub(crate) log_priors: Vec<Vec<f64>>,
    /// First global segment index of each trajectory.
    pub(crate) offsets: Vec<usize>,
    /// (trajectory, local segment index) of each global segment.
    pub(crate) owner: Vec<(usize, usize)>,
    /// Shape length (rows) of every global segment.
    pub(crate) lengths: Vec<usize>,
    /// Global segment indices grouped by shape length.
    pub(crate) by_length: Vec<(usize, Vec<usize>)>,
    /// The features of the lengths of `by_length` (same order), computed once for the run:
    /// every E-step scores every length under new primitives, and the features depend only
    /// on the basis and the length. The shortest lengths are kept, up to
    /// [`limits::FEATURE_CACHE_BYTES`](crate::limits::FEATURE_CACHE_BYTES); the others
    /// (`None`) are computed when scored.
    pub(crate) length_features: Vec<Option<Arc<StepFeatures>>>,
    /// Number of scored rows of every global segment.
    pub(crate) scored_counts: Vec<usize>,
    /// `W` (Eq. 19): the projection of every global segment.
    pub(crate) projections: Projections,
    /// Projects segments (Eq. 1) with the run's basis and ridge, when the projections are not
    /// kept (its operators, one per length, are then cached for the run).
    projector: Option<Projector>,
    /// Squared residuals `Σ_t (s_{t,d} − φ_tᵀ w_d)²` of every global segment's projection over
    /// its scored rows, per dimension (segments × D): what the basis cannot represent. Only for
    /// the users: learned noise and the split likelihood.
    pub(crate) residuals: Option<Mat<f64>>,
    /// `Σ_t log N(r_t | 0, σ_r²)` of every global segment's residual (split likelihood only):
    /// fixed for the run, so computed once here rather than in every E-step.
    pub(crate) residual_log_density: Vec<f64>,
    /// The basis of every primitive.
    pub(crate) basis: RbfBasis,
    /// `Σ_y` per dimension.
    pub(crate) noise: Vec<f64>,
    /// Lower bound of the learned noise, per dimension.
    pub(crate) noise_floor: Vec<f64>,
    /// Features at `max(B, 2)` evenly spaced phases: maps weights to mean shapes for G-means.
    pub(crate) shape_features: Mat<f64>,
    /// The covariance regularisation in data units.
    pub(crate) regularization: f64,
    /// How the data were transformed.
    pub(crate) preprocessing: Preprocessing,
    /// How every segment is scored (likelihood, weight `c`, scored rows).
    pub(crate) scorer: SegmentScorer,
    /// The cut prior's cost per segment in nats ([`Params::segment_cost`]).
    pub(crate) segment_cost: f64,
    /// The fine-shape likelihood's geometries and segment statistics, when it is used.
    pub(crate) fine: Option<super::fine::FineContext>,
}

impl<'a> Context<'a> {
    /// A scorer for the segments of `by_length[index]` under `promps`, from the run's
    /// features of that length when they are kept ([`Context::length_features`]).
    pub(crate) fn length_scorer<'s>(
        &'s self,
        index: usize,
        promps: impl IntoIterator<Item = &'s promp::Promp>,
    ) -> Result<crate::scorer::LengthScorer<'s>> {
        match &self.length_features[index] {
            Some(features) => self.scorer.at_length_with(promps, Arc::clone(features)),
            None => self
                .scorer
                .at_length(promps, &self.basis, self.by_length[index].0),
        }
    }

    /// Preprocesses the data, builds the graphs and priors, checks that every segment can be
    /// projected (Eq. 1), and projects them all (Eq. 19) when the projections are kept
    /// ([`Projections`]: when they fit in
    /// [`limits::PROJECTION_CACHE_BYTES`](crate::limits::PROJECTION_CACHE_BYTES)). The input
    /// has been checked.
    pub(crate) fn prepare(
        params: &Params,
        trajectories: &'a [Trajectory],
        cuts: &[Cuts],
    ) -> Result<Context<'a>> {
        Self::prepare_within(
            params,
            trajectories,
            cuts,
            crate::limits::PROJECTION_CACHE_BYTES,
        )
    }

    /// [`Context::prepare`], keeping the projections when they fit in `projection_bytes`.
    pub(crate) fn prepare_within(
        params: &Params,
        trajectories: &'a [Trajectory],
        cuts: &[Cuts],
        projection_bytes: u128,
    ) -> Result<Context<'a>> {
        let dims = trajectories[0].dims();
        let preprocessing = preprocessing(params, trajectories);
        let data = if preprocessing == Preprocessing::identity(dims) {
            Data::Borrowed(trajectories)
        } else {
            Data::Owned(
                trajectories
                    .iter()
                    .map(|t| {
                        Mat::from_fn(t.len(), dims, |i, d| preprocessing.apply(d, t.data[(i, d)]))
                    })
                    .collect(),
            )
        };
        let variance = per_dimension_moments(&data.all()).1;
        let mean_variance = variance.iter().sum::<f64>() / dims as f64;
        // Each dimension's variance, kept above a tiny fraction of the mean one (a constant
        // dimension would otherwise get zero noise).
        let floored: Vec<f64> = variance
            .iter()
            .map(|v| v.max(1e-12 * mean_variance.max(1e-300)))
            .collect();
        let noise: Vec<f64> = floored
            .iter()
            .map(|v| params.likelihood.noise * v)
            .collect();
        let noise_floor: Vec<f64> = floored.iter().map(|v| LEARNED_NOISE_FLOOR * v).collect();
        let regularization = params.mixture.regularization * mean_variance.max(1e-300);
        // Settings are relative to the data's variance; their product must still be a number.
        if !regularization.is_finite() {
            return Err(Error::config(
                "mixture.regularization",
                format!(
                    "{:e} × the data's mean variance {mean_variance:e} is not a finite number",
                    params.mixture.regularization
                ),
            ));
        }
        if let Some(d) = noise.iter().position(|v| !v.is_finite()) {
            return Err(Error::config(
                "likelihood.noise",
                format!(
                    "{:e} × the variance {:e} of dimension {d} is not a finite number",
                    params.likelihood.noise, floored[d]
                ),
            ));
        }

        let samples: usize = trajectories.iter().map(Trajectory::len).sum();
        let candidate_segments: usize = cuts.iter().map(|c| c.interior().len() + 1).sum();
        let mean_segment_length = samples as f64 / candidate_segments as f64;
        let segment_cost = params.segment_cost(dims, mean_segment_length);
        let mut graphs = Vec::with_capacity(cuts.len());
        for (index, (trajectory, cut)) in trajectories.iter().zip(cuts).enumerate() {
            let graph =
                SegmentGraph::new(cut.clone(), params.search.max_span).map_err(|source| {
                    Error::Cuts {
                        index,
                        name: trajectory.name.clone(),
                        source: Box::new(source),
                    }
                })?;
            graphs.push(graph);
        }
        let log_priors = log_priors(&graphs, segment_cost)?;
        let mut offsets = Vec::with_capacity(graphs.len());
        let mut owner = Vec::new();
        let mut lengths = Vec::new();
        for (t, graph) in graphs.iter().enumerate() {
            offsets.push(owner.len());
            for (k, segment) in graph.segments().iter().enumerate() {
                let (start, end) = graph.rows(*segment);
                owner.push((t, k));
                lengths.push(end - start + 1);
            }
        }
        let promp_error = |context: String| {
            move |source| Error::Promp {
                context,
                source: Box::new(source),
            }
        };
        let basis = RbfBasis::new(params.basis.count, params.basis.width)
            .map_err(promp_error("basis".into()))?;
        let projector = Projector::new(basis.clone(), params.basis.ridge)
            .map_err(promp_error("projection".into()))?;
        let width = dims * params.basis.count;
        let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for (g, &n) in lengths.iter().enumerate() {
            groups.entry(n).or_default().push(g);
        }
        let split = params.likelihood.kind == Likelihood::Split;
        // The fine-shape likelihood scores the semi-Markov EM ([`super::fine`]); the paper
        // model's starts before it score per step.
        let fine_shape = params.likelihood.kind == Likelihood::FineShape;
        let mut scorer = SegmentScorer {
            likelihood: if fine_shape {
                Likelihood::PerStep
            } else {
                params.likelihood.kind
            },
            weight: params.effective_likelihood_weight(mean_segment_length),
            translation_invariant: params.data.translation_invariant,
            residual_noise: Vec::new(),
            fine: None,
        };
        // The features of every segment length, once per length, for the projection residuals
        // (only their users need them).
        let mut residual_features: BTreeMap<usize, Mat<f64>> = BTreeMap::new();
        let want_residuals = params.extensions.learn_noise || split;
        if want_residuals {
            for &n in groups.keys() {
                let features = promp::feature_matrix(&basis, n)
                    .map_err(promp_error(format!("features of length {n}")))?;
                residual_features.insert(n, features);
            }
        }
        let scored_counts: Vec<usize> = owner
            .iter()
            .map(|&(t, k)| scored(&scorer, &graphs[t], graphs[t].segments()[k]).len())
            .collect();
        // Every length first, so that an unprojectable segment is named the same way whatever
        // is kept and however the threads run.
        check_projectable(trajectories, &graphs, &owner, &projector, &groups)?;
        // The split likelihood reads the projections in every E-step.
        let keep = split || owner.len() as u128 * width as u128 * 8 <= projection_bytes;
        let (projections, residuals) = if keep || want_residuals {
            project_all(
                trajectories,
                &data,
                &graphs,
                &owner,
                &projector,
                &scorer,
                &residual_features,
                keep,
            )?
        } else {
            (None, None)
        };
        // The projector's operators (one per length) are needed later only to project on demand.
        let projector = (!keep).then_some(projector);
        // σ_r² of the split likelihood: the mean squared residual of the segments between
        // consecutive candidate cuts, at least the observation noise.
        if split {
            let residuals = residuals.as_ref().expect("kept for the split likelihood");
            let mut sums = vec![0.0; dims];
            let mut count = 0usize;
            for (t, graph) in graphs.iter().enumerate() {
                for segment in all_cuts_segmentation(graph) {
                    let g = offsets[t] + graph.index(segment).expect("segment of this graph");
                    for (sum, r) in sums.iter_mut().zip(&residuals[g * dims..(g + 1) * dims]) {
                        *sum += r;
                    }
                    count += scored_counts[g];
                }
            }
            scorer.residual_noise = noise
                .iter()
                .zip(&sums)
                .map(|(v, sum)| v.max(sum / count.max(1) as f64))
                .collect();
        }
        let residual_log_density: Vec<f64> = match (&residuals, split) {
            (Some(residuals), true) => residuals
                .chunks(dims)
                .zip(&scored_counts)
                .map(|(squared, &count)| scorer.residual_log_density(squared, count))
                .collect(),
            _ => Vec::new(),
        };
        let residuals = residuals.map(|r| Mat::from_fn(owner.len(), dims, |g, d| r[g * dims + d]));
        let projections = Projections {
            width,
            stored: projections,
        };
        let by_length: Vec<(usize, Vec<usize>)> = groups.into_iter().collect();
        let length_features = cached_features(&basis, &by_length)?;
        let shape_features = promp::feature_matrix(&basis, params.basis.count.max(2))
            .map_err(promp_error("shape features".into()))?;
        let mut context = Context {
            data,
            graphs,
            log_priors,
            offsets,
            owner,
            lengths,
            length_features,
            by_length,
            scored_counts,
            projections,
            projector,
            residuals,
            residual_log_density,
            basis,
            noise,
            noise_floor,
            shape_features,
            regularization,
            preprocessing,
            scorer,
            segment_cost,
            fine: None,
        };
        if fine_shape {
            let fine = super::fine::FineContext::prepare(&context)?;
            if let Some(index) = fine.unsegmentable(&context) {
                return Err(Error::Trajectory {
                    index,
                    name: trajectories[index].name.clone(),
                    message: format!(
                        "{} rows, and no segmentation of it into segments with enough scored rows for the {} basis functions: the fine-shape likelihood scores none",
                        trajectories[index].len(),
                        params.basis.count
                    ),
                });
            }
            context.fine = Some(fine);
        }
        Ok(context)
    }

    /// The global index of `segment` of trajectory `t`.
    pub(crate) fn global(&self, t: usize, segment: Segment) -> usize {
        self.offsets[t]
            + self.graphs[t]
                .index(segment)
                .expect("segment of this graph")
    }

    /// The scored rows of `segment` of trajectory `t`.
    pub(crate) fn scored(&self, t: usize, segment: Segment) -> std::ops::Range<usize> {
        scored(&self.scorer, &self.graphs[t], segment)
    }

    /// Number of dimensions `D`.
    pub(crate) fn dims(&self) -> usize {
        self.data.get(0).ncols()
    }

    /// The projections `W` (Eq. 19) of the global segments `globals`, one row each: the kept
    /// rows, or computed now in parallel ([`Projections`]).
    pub(crate) fn projection_rows(&self, globals: &[usize]) -> Result<Mat<f64>> {
        let width = self.projections.width;
        if let Some(stored) = &self.projections.stored {
            return Ok(Mat::from_fn(globals.len(), width, |i, j| {
                stored[globals[i] * width + j]
            }));
        }
        // In chunks, so that the row-major buffer stays small next to the matrix.
        // (Small in tests, so that the chunk loop runs on a small problem.)
        const CHUNK: usize = if cfg!(test) { 5 } else { 4096 };
        let projector = self
            .projector
            .as_ref()
            .expect("kept when projecting on demand");
        let mut out = Mat::zeros(globals.len(), width);
        let mut rows = vec![0.0; CHUNK.min(globals.len()) * width];
        for (index, chunk) in globals.chunks(CHUNK).enumerate() {
            rows.par_chunks_mut(width)
                .zip(chunk.par_iter())
                .try_for_each(|(row, &g)| -> Result<()> {
                    let (t, k) = self.owner[g];
                    let graph = &self.graphs[t];
                    project_segment(
                        self.data.get(t),
                        graph,
                        graph.segments()[k],
                        projector,
                        &self.scorer,
                        row,
                        |_, _| {},
                    )
                    .map_err(|(start, end, source)| Error::Promp {
                        context: format!("projection of rows {start}..={end} of trajectory {t}"),
                        source: Box::new(source),
                    })
                })?;
            let first = index * CHUNK;
            for (i, row) in rows.chunks(width).take(chunk.len()).enumerate() {
                for (j, &value) in row.iter().enumerate() {
                    out[(first + i, j)] = value;
                }
            }
        }
        Ok(out)
    }
}

/// The error of a segment that cannot be projected (Eq. 1): shorter than the basis with no
/// ridge.
fn unprojectable(
    trajectories: &[Trajectory],
    t: usize,
    start: usize,
    end: usize,
    source: promp::Error,
) -> Error {
    Error::Trajectory {
        index: t,
        name: trajectories[t].name.clone(),
        message: format!(
            "the segment of rows {start}..={end} cannot be projected (raise basis.ridge above 0 or use fewer basis functions): {source}"
        ),
    }
}

/// The projections (row-major, when kept) and squared residuals (row-major, when wanted) of
/// [`project_all`].
type WeightsAndResiduals = (Option<Vec<f64>>, Option<Vec<f64>>);

/// Eq. 19: `W = {v(s) : s ∈ A_τ, τ ∈ T}`, the projection (Eq. 1) of every segment of every
/// trajectory, in global segment order (`owner`), each of its shape as the scorer sees it
/// ([`SegmentScorer::with_shape`]), row-major (`D·B` weights per segment) when `keep`; with
/// the features of its length in `residual_features`, also its squared residuals (segments ×
/// `D`, row-major).
#[allow(clippy::too_many_arguments)]
fn project_all(
    trajectories: &[Trajectory],
    data: &Data<'_>,
    graphs: &[SegmentGraph],
    owner: &[(usize, usize)],
    projector: &Projector,
    scorer: &SegmentScorer,
    residual_features: &BTreeMap<usize, Mat<f64>>,
    keep: bool,
) -> Result<WeightsAndResiduals> {
    let dims = data.get(0).ncols();
    let width = projector.basis().count() * dims;
    let mut weights = keep.then(|| vec![0.0; owner.len() * width]);
    let mut residuals = (!residual_features.is_empty()).then(|| vec![0.0; owner.len() * dims]);
    let project = |(t, k): (usize, usize), w: &mut [f64], residual: Option<&mut [f64]>| {
        let graph = &graphs[t];
        let segment = graph.segments()[k];
        project_segment(
            data.get(t),
            graph,
            segment,
            projector,
            scorer,
            w,
            |shape, w| {
                let features = residual_features.get(&shape.nrows());
                if let (Some(features), Some(residual)) = (features, residual) {
                    residual.copy_from_slice(&SegmentScorer::squared_residuals(
                        features.as_ref(),
                        shape,
                        w,
                        scored(scorer, graph, segment),
                    ));
                }
            },
        )
        .map_err(|(start, end, source)| unprojectable(trajectories, t, start, end, source))
    };
    match (&mut weights, &mut residuals) {
        (Some(weights), Some(residuals)) => weights
            .par_chunks_mut(width)
            .zip(residuals.par_chunks_mut(dims))
            .zip(owner.par_iter())
            .try_for_each(|((w, r), &segment)| project(segment, w, Some(r)))?,
        (Some(weights), None) => weights
            .par_chunks_mut(width)
            .zip(owner.par_iter())
            .try_for_each(|(w, &segment)| project(segment, w, None))?,
        // Only the residuals are wanted: each projection in a scratch row.
        (None, Some(residuals)) => residuals
            .par_chunks_mut(dims)
            .zip(owner.par_iter())
            .try_for_each_init(
                || vec![0.0; width],
                |w, (r, &segment)| project(segment, w, Some(r)),
            )?,
        (None, None) => {}
    }
    Ok((weights, residuals))
}

/// Projects (Eq. 1) `segment` of `graph`, rows of `data`, into `w`, its shape as the scorer
/// sees it ([`SegmentScorer::with_shape`]); `also` then sees the shape and the projection.
/// The one way every projection of a run is made, kept or computed on demand, so that both
/// are the same bit for bit.
///
/// # Errors
/// The segment's first and last rows and why it cannot be projected.
fn project_segment(
    data: MatRef<'_, f64>,
    graph: &SegmentGraph,
    segment: Segment,
    projector: &Projector,
    scorer: &SegmentScorer,
    w: &mut [f64],
    also: impl FnOnce(MatRef<'_, f64>, &[f64]),
) -> std::result::Result<(), (usize, usize, promp::Error)> {
    let (start, end) = graph.rows(segment);
    let operator = projector
        .operator(end - start + 1)
        .map_err(|source| (start, end, source))?;
    scorer.with_shape(data, start, end, |shape| {
        operator.project_into(shape, w);
        also(shape, w);
    });
    Ok(())
}

/// Checks that every segment length of `groups` can be projected (Eq. 1), naming a segment
/// of the first length that cannot.
fn check_projectable(
    trajectories: &[Trajectory],
    graphs: &[SegmentGraph],
    owner: &[(usize, usize)],
    projector: &Projector,
    groups: &BTreeMap<usize, Vec<usize>>,
) -> Result<()> {
    for (&n, members) in groups {
        if let Err(source) = projector.operator(n) {
            let (t, k) = owner[members[0]];
            let (start, end) = graphs[t].rows(graphs[t].segments()[k]);
            return Err(unprojectable(trajectories, t, start, end, source));
        }
    }
    Ok(())
}

/// The scored rows of `segment` of `graph`.
fn scored(
    scorer: &SegmentScorer,
    graph: &SegmentGraph,
    segment: Segment,
) -> std::ops::Range<usize> {
    let (start, end) = graph.rows(segment);
    scorer.scored_rows(end - start + 1, segment.end == graph.cuts().count() + 1)
}

/// `log p(c_s)` (Eq. 8) of every segment of every graph for the `p_c` whose cost per segment
/// is `cost = ln((1 − p_c)/p_c)` nats ([`CutPrior::from_cost`]).
fn log_priors(graphs: &[SegmentGraph], cost: f64) -> Result<Vec<Vec<f64>>> {
    let prior = CutPrior::from_cost(cost).map_err(|source| Error::Graph {
        context: "cut prior".into(),
        source: Box::new(source),
    })?;
    Ok(graphs.iter().map(|g| g.log_priors(&prior)).collect())
}

/// The optional per-dimension scaling (`x' = (x − mean) / std`).
fn preprocessing(params: &Params, trajectories: &[Trajectory]) -> Preprocessing {
    let dims = trajectories[0].dims();
    let mut pre = Preprocessing::identity(dims);
    if params.data.scale {
        let raw: Vec<MatRef<'_, f64>> = trajectories.iter().map(|t| t.data.as_ref()).collect();
        let (mean, variance) = per_dimension_moments(&raw);
        for d in 0..dims {
            pre.offset[d] = mean[d];
            pre.scale[d] = if variance[d] > 0.0 {
                variance[d].sqrt()
            } else {
                1.0
            };
        }
    }
    pre
}

/// The segmentation with every candidate cut active.
pub(crate) fn all_cuts_segmentation(graph: &SegmentGraph) -> Vec<Segment> {
    (0..=graph.cuts().count())
        .map(|i| Segment {
            start: i,
            end: i + 1,
        })
        .collect()
}

/// Mean and (unbiased) variance of every dimension over all rows of all trajectories.
fn per_dimension_moments(data: &[MatRef<'_, f64>]) -> (Vec<f64>, Vec<f64>) {
    let dims = data[0].ncols();
    let count: usize = data.iter().map(|m| m.nrows()).sum();
    let mut mean = vec![0.0; dims];
    for m in data {
        for i in 0..m.nrows() {
            for d in 0..dims {
                mean[d] += m[(i, d)];
            }
        }
    }
    mean.iter_mut().for_each(|v| *v /= count as f64);
    let mut variance = vec![0.0; dims];
    for m in data {
        for i in 0..m.nrows() {
            for d in 0..dims {
                variance[d] += (m[(i, d)] - mean[d]).powi(2);
            }
        }
    }
    variance
        .iter_mut()
        .for_each(|v| *v /= count.saturating_sub(1).max(1) as f64);
    (mean, variance)
}

/// The features of the shortest lengths of `by_length` whose total size stays within
/// [`limits::FEATURE_CACHE_BYTES`](crate::limits::FEATURE_CACHE_BYTES), `None` for the rest.
fn cached_features(
    basis: &RbfBasis,
    by_length: &[(usize, Vec<usize>)],
) -> Result<Vec<Option<Arc<StepFeatures>>>> {
    let bytes_per_row = 8 * basis.count() as u128;
    let mut total = 0u128;
    let kept = by_length
        .iter()
        .take_while(|(n, _)| {
            total += *n as u128 * bytes_per_row;
            total <= crate::limits::FEATURE_CACHE_BYTES
        })
        .count();
    by_length
        .par_iter()
        .enumerate()
        .map(|(i, (n, _))| {
            if i >= kept {
                return Ok(None);
            }
            StepFeatures::new(basis, *n)
                .map(|f| Some(Arc::new(f)))
                .map_err(|source| Error::Promp {
                    context: format!("features of length {n}"),
                    source: Box::new(source),
                })
        })
        .collect()
}
