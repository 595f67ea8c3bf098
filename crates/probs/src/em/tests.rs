//! Unit tests of EM's steps against independent computations (brute-force enumeration,
//! hand-computed values, promp's own marginals).

use super::Em;
use super::context::{Context, Data, all_cuts_segmentation};
use super::m_step::{Mixture, to_shapes, weighted_covariance};
use super::starts::{perturbed, random_segmentation_weights, segmentation_weights};
use crate::data::Trajectory;
use crate::params::{Likelihood, Params};
use crate::results::Ending;
use faer::Mat;
use promp::log_sum_exp;
use promp::{Promp, RbfBasis};
use rand::SeedableRng;
use rand::rngs::StdRng;
use segment_graph::{Cuts, Segment, SegmentGraph};

/// Every segmentation of a graph, by brute force over the subsets of its candidate cuts.
pub(super) fn all_segmentations(graph: &SegmentGraph) -> Vec<Vec<Segment>> {
    let m = graph.cuts().count();
    (0..1usize << m)
        .filter_map(|mask| {
            let mut points = vec![0];
            points.extend((1..=m).filter(|i| mask >> (i - 1) & 1 == 1));
            points.push(m + 1);
            let segments: Vec<Segment> = points
                .windows(2)
                .map(|w| Segment {
                    start: w[0],
                    end: w[1],
                })
                .collect();
            segments
                .iter()
                .all(|s| graph.index(*s).is_some())
                .then_some(segments)
        })
        .collect()
}

/// Three smooth 2-D trajectories of 60 rows with 2–4 candidate cuts each, prepared with
/// `params`.
pub(super) fn small_problem(params: &Params) -> Em<'_> {
    let (trajectories, cuts) = small_trajectories();
    // The context borrows the trajectories; a test's problem lives as long as the test.
    let trajectories: &'static [Trajectory] = Vec::leak(trajectories);
    Em {
        params,
        context: Context::prepare(params, trajectories, &cuts).unwrap(),
        shapes: Default::default(),
        fine_shapes: Default::default(),
        timers: Default::default(),
        deadline: None,
    }
}

/// The library of the all-cuts segmentation.
pub(super) fn all_cuts_mixture(em: &Em<'_>) -> Mixture {
    let all: Vec<Vec<Segment>> = em
        .context
        .graphs
        .iter()
        .map(all_cuts_segmentation)
        .collect();
    let alpha = segmentation_weights(&em.context, &all);
    em.m_step(&alpha, &all, None, false, 0).unwrap()
}

/// The trajectories and candidate cuts of [`small_problem`].
pub(super) fn small_trajectories() -> (Vec<Trajectory>, Vec<Cuts>) {
    let trajectories: Vec<Trajectory> = (0..3)
        .map(|i| {
            let phase = 0.4 * i as f64;
            let data = Mat::from_fn(60, 2, |t, d| {
                let x = t as f64 / 59.0;
                if d == 0 {
                    (6.0 * x + phase).sin()
                } else {
                    (x * (3.0 + phase)).cos() * x
                }
            });
            Trajectory::new(format!("t{i}"), data)
        })
        .collect();
    let cuts: Vec<Cuts> = [vec![12, 25, 37, 48], vec![10, 30, 45], vec![20, 40]]
        .into_iter()
        .map(|c| Cuts::new(60, c).unwrap())
        .collect();
    (trajectories, cuts)
}

#[test]
fn projections_computed_on_demand_equal_the_kept_ones() {
    for scale in [false, true] {
        let params = Params::default().scale(scale);
        let (trajectories, cuts) = small_trajectories();
        let kept = Context::prepare_within(&params, &trajectories, &cuts, u128::MAX).unwrap();
        let computed = Context::prepare_within(&params, &trajectories, &cuts, 0).unwrap();
        assert!(kept.projections.kept() && !computed.projections.kept());
        // The caller's trajectories are used as they are unless the preprocessing changes them.
        assert_eq!(matches!(kept.data, Data::Borrowed(_)), !scale);
        let all: Vec<usize> = (0..kept.lengths.len()).rev().collect();
        let (a, b) = (
            kept.projection_rows(&all).unwrap(),
            computed.projection_rows(&all).unwrap(),
        );
        assert_eq!((a.nrows(), a.ncols()), (all.len(), 2 * params.basis.count));
        for (i, &g) in all.iter().enumerate() {
            for j in 0..a.ncols() {
                assert_eq!(a[(i, j)].to_bits(), b[(i, j)].to_bits());
                assert_eq!(
                    a[(i, j)].to_bits(),
                    kept.projections.stored_row(g)[j].to_bits()
                );
            }
        }
        // So every M-step is the same.
        let on_demand = Em {
            params: &params,
            context: computed,
            shapes: Default::default(),
            fine_shapes: Default::default(),
            timers: Default::default(),
            deadline: None,
        };
        let (x, y) = (
            all_cuts_mixture(&small_problem(&params)),
            all_cuts_mixture(&on_demand),
        );
        assert_eq!(x.promps.len(), y.promps.len());
        for (p, q) in x.promps.iter().zip(&y.promps) {
            assert_eq!(p.mean(), q.mean());
        }
        assert_eq!(x.log_weights, y.log_weights);
    }
    // Learned noise needs only the residuals: they are the same without the projections kept.
    let params = Params::default().learn_noise(true);
    let (trajectories, cuts) = small_trajectories();
    let kept = Context::prepare_within(&params, &trajectories, &cuts, u128::MAX).unwrap();
    let computed = Context::prepare_within(&params, &trajectories, &cuts, 0).unwrap();
    assert!(kept.projections.kept() && !computed.projections.kept());
    let (a, b) = (kept.residuals.unwrap(), computed.residuals.unwrap());
    assert_eq!((a.nrows(), a.ncols()), (kept.lengths.len(), 2));
    for g in 0..a.nrows() {
        for d in 0..2 {
            assert_eq!(a[(g, d)].to_bits(), b[(g, d)].to_bits());
        }
    }
}

#[test]
fn a_component_without_weight_is_dropped_and_reported() {
    // The library of the all-cuts segmentation plus a component far from every segment:
    // the weighted EM-GMM of an M-step that keeps the size must drop it, and count it (the
    // notes built from the count: `builtin_tasks.rs`, on table tennis).
    let params = Params::default();
    let em = small_problem(&params);
    let (context, mixture) = (&em.context, all_cuts_mixture(&em));
    let e = em.e_step(&mixture).unwrap();
    let k = mixture.promps.len();
    let far: Vec<f64> = mixture.gmm.mean(0).iter().map(|m| m + 1e6).collect();
    let mut weights: Vec<f64> = mixture.gmm.weights().iter().map(|w| w * 0.99).collect();
    weights.push(0.01);
    let mut means: Vec<Vec<f64>> = (0..k).map(|c| mixture.gmm.mean(c).to_vec()).collect();
    means.push(far.clone());
    let mut covariances: Vec<Mat<f64>> = (0..k)
        .map(|c| mixture.gmm.covariance(c).to_owned())
        .collect();
    covariances.push(mixture.gmm.covariance(0).to_owned());
    let gmm = mixture::GaussianMixture::new(weights, means, covariances).unwrap();
    let mut promps = mixture.promps.clone();
    promps.push(
        Promp::new(
            context.basis.clone(),
            2,
            far,
            mixture.gmm.covariance(0).to_owned(),
            context.noise.clone(),
        )
        .unwrap(),
    );
    let padded = Mixture {
        promps,
        log_weights: gmm.weights().iter().map(|w| w.ln()).collect(),
        gmm,
        proposed: k + 1,
        dropped: 0,
        order: None,
        fine: None,
    };
    let next = em.m_step(&e.alpha, &e.map, Some(&padded), true, 1).unwrap();
    assert_eq!(
        (next.proposed, next.dropped, next.promps.len()),
        (k + 1, 1, k)
    );
}

#[test]
fn split_likelihood_by_hand() {
    // Independent computation for every segment: the per-step density of `Φ ŵ` under each
    // primitive (promp's marginals), plus the residual `s − Φ ŵ` of the raw rows under
    // N(0, σ_r²), weighted by c and summed out over the primitives.
    let defaults = Params::default();
    let mixture = all_cuts_mixture(&small_problem(&defaults));
    let params = Params::default().likelihood(Likelihood::Split);
    let em = small_problem(&params);
    let context = &em.context;
    let e = em.e_step(&mixture).unwrap();
    let dims = 2;
    for (g, &(t, k)) in context.owner.iter().enumerate() {
        let graph = &context.graphs[t];
        let segment = graph.segments()[k];
        let (start, end) = graph.rows(segment);
        let n = end - start + 1;
        let range = context.scored(t, segment);
        let features = promp::feature_matrix(&context.basis, n).unwrap();
        let b = features.ncols();
        let w = |d: usize, j: usize| context.projections.stored_row(g)[d * b + j];
        let fit = |i: usize, d: usize| (0..b).map(|j| features[(i, j)] * w(d, j)).sum::<f64>();
        let represented = Mat::from_fn(n, dims, fit);
        let data = context.data.get(t);
        let mut residual = 0.0;
        for i in range.clone() {
            for d in 0..dims {
                let shape = data[(start + i, d)] - data[(start, d)];
                let v = context.scorer.residual_noise[d];
                let r = shape - fit(i, d);
                residual += -0.5 * ((2.0 * std::f64::consts::PI * v).ln() + r * r / v);
            }
        }
        let per_k: Vec<f64> = mixture
            .promps
            .iter()
            .zip(&mixture.log_weights)
            .map(|(p, lw)| {
                let m = p.marginals_with_features(features.as_ref()).unwrap();
                lw + context.scorer.weight
                    * (m.log_likelihood(represented.as_ref(), range.clone()) + residual)
            })
            .collect();
        let expected = log_sum_exp(&per_k);
        let got = e.log_score[g];
        assert!(
            (got - expected).abs() <= 1e-9 * expected.abs().max(1.0),
            "segment {g}: {got} vs {expected}"
        );
    }
    // σ_r² is the candidate segments' mean squared residual, at least Σ_y.
    for d in 0..dims {
        assert!(context.scorer.residual_noise[d] >= context.noise[d]);
    }
}

#[test]
fn tempered_iterations_never_lower_the_tempered_objective() {
    let params = Params::default();
    let em = small_problem(&params);
    let mixture = all_cuts_mixture(&em);
    for beta in [0.1, 0.5] {
        let e = em.tempered_e_step(&mixture, beta).unwrap();
        let first = e.total();
        let mut history = Vec::new();
        let (_, last, ending) = em
            .tempered_iterate(mixture.clone(), e, beta, &mut history, &mut |_| {})
            .unwrap();
        assert!(!history.is_empty());
        let mut previous = first;
        for record in &history {
            let noise = 1e-9 * previous.abs().max(1.0);
            assert!(
                record.log_likelihood >= previous - noise,
                "β {beta}: {history:#?}"
            );
            previous = record.log_likelihood;
        }
        // The records are the tempered objective: the last one is log Z_β of the result.
        assert!((last.total() - previous).abs() <= 1e-9 * previous.abs().max(1.0));
        // The ending agrees with the history: a stopped run's last note says so, and a
        // run cut short by the cap used every iteration.
        let stopped_event = history.last().is_some_and(|r| {
            r.events
                .iter()
                .any(|e| matches!(e, crate::results::Event::Stopped { .. }))
        });
        assert_eq!(
            stopped_event,
            ending == Ending::Stopped,
            "β {beta}: {history:#?}"
        );
        if ending == Ending::IterationCap {
            assert_eq!(history.len(), params.em.max_iterations);
        }
    }
}

#[test]
fn tempered_posterior_is_the_enumerated_posterior_to_the_power_beta() {
    // Independent computation: every segmentation S of each trajectory enumerated, with
    // weight exp(β Σ_{s∈S} (log p(s|Θ) + log p(c_s))), normalised by brute force.
    let params = Params::default();
    let em = small_problem(&params);
    let (context, mixture) = (&em.context, all_cuts_mixture(&em));
    let untempered = em.e_step(&mixture).unwrap();
    for beta in [0.05, 0.3, 1.0] {
        let e = em.tempered_e_step(&mixture, beta).unwrap();
        assert_eq!(e.log_score, untempered.log_score);
        assert_eq!(e.map, untempered.map);
        for (t, graph) in context.graphs.iter().enumerate() {
            let offset = context.offsets[t];
            let factor = |s: &Segment| {
                let k = graph.index(*s).unwrap();
                e.log_score[offset + k] + context.log_priors[t][k]
            };
            let segmentations = all_segmentations(graph);
            let weights: Vec<f64> = segmentations
                .iter()
                .map(|s| beta * s.iter().map(factor).sum::<f64>())
                .collect();
            let log_z = log_sum_exp(&weights);
            assert!((e.log_z[t] - log_z).abs() < 1e-9 * log_z.abs().max(1.0));
            for (k, segment) in graph.segments().iter().enumerate() {
                let expected: f64 = segmentations
                    .iter()
                    .zip(&weights)
                    .filter(|(s, _)| s.contains(segment))
                    .map(|(_, w)| (w - log_z).exp())
                    .sum();
                let got = e.alpha[offset + k];
                assert!(
                    (got - expected).abs() < 1e-9,
                    "β {beta}, {segment:?}: {got} vs {expected}"
                );
            }
            // The most probable segmentation does not depend on β > 0.
            let best = segmentations
                .iter()
                .zip(&weights)
                .max_by(|a, b| a.1.total_cmp(b.1))
                .unwrap()
                .0;
            assert_eq!(&e.map[t], best);
        }
    }
}

#[test]
fn weighted_covariance_by_hand() {
    // Points (0, 0), (2, 0), (0, 4) with weights 1, 1, 2: mean (0.5, 2); the covariance
    // is Σ w (x − x̄)(x − x̄)ᵀ / 4.
    let points = Mat::from_fn(3, 2, |i, j| [[0.0, 0.0], [2.0, 0.0], [0.0, 4.0]][i][j]);
    let c = weighted_covariance(&points, &[1.0, 1.0, 2.0]);
    let expected = [[0.75, -1.0], [-1.0, 4.0]];
    for (i, row) in expected.iter().enumerate() {
        for (j, &value) in row.iter().enumerate() {
            assert!((c[(i, j)] - value).abs() < 1e-12, "{i},{j}: {}", c[(i, j)]);
        }
    }
}

#[test]
fn random_segmentation_weights_are_segment_frequencies() {
    // Independent computation: the fraction of the 2^m equally likely segmentations that
    // contain each segment.
    let graph = SegmentGraph::new(Cuts::new(40, vec![5, 11, 20, 26, 33]).unwrap(), None).unwrap();
    let alpha = random_segmentation_weights(std::slice::from_ref(&graph)).unwrap();
    let all = all_segmentations(&graph);
    assert_eq!(all.len(), 32);
    for (k, segment) in graph.segments().iter().enumerate() {
        let count = all.iter().filter(|s| s.contains(segment)).count();
        let expected = count as f64 / all.len() as f64;
        assert!(
            (alpha[k] - expected).abs() < 1e-12,
            "{segment:?}: {} vs {expected}",
            alpha[k]
        );
    }
}

#[test]
fn perturbed_segmentations_are_segmentations_of_the_graph() {
    // With every cut flipped, the perturbation is the complement of the active cuts; with
    // a maximum span, the cuts at the span limit are added back.
    let cuts = Cuts::new(60, vec![5, 11, 20, 26, 33, 40, 47, 52]).unwrap();
    let free = SegmentGraph::new(cuts.clone(), None).unwrap();
    let start = vec![Segment { start: 0, end: 2 }, Segment { start: 2, end: 9 }];
    let mut rng = StdRng::seed_from_u64(1);
    let flipped = perturbed(&free, &start, 1.0, &mut rng);
    let ends: Vec<usize> = flipped.iter().map(|s| s.end).collect();
    assert_eq!(ends, vec![1, 3, 4, 5, 6, 7, 8, 9]);
    let limited = SegmentGraph::new(cuts, Some(2)).unwrap();
    let whole = vec![Segment { start: 0, end: 9 }];
    let mut rng = StdRng::seed_from_u64(2);
    for flip in [0.01, 0.3, 1.0] {
        for _ in 0..50 {
            let p = perturbed(&limited, &whole, flip, &mut rng);
            assert_eq!(p.first().unwrap().start, 0);
            assert_eq!(p.last().unwrap().end, 9);
            assert!(p.windows(2).all(|w| w[0].end == w[1].start));
            assert!(p.iter().all(|s| limited.index(*s).is_some()), "{p:?}");
        }
    }
}

#[test]
fn shapes_are_the_mean_trajectories_at_fixed_phases() {
    // Independent computation: `Promp::mean_trajectory` evaluates `Φ μ` itself.
    let basis = RbfBasis::new(5, 1.0).unwrap();
    let (dims, b) = (3, 5);
    let weights = Mat::from_fn(2, dims * b, |i, j| ((i * 7 + j * 3) % 11) as f64 - 5.0);
    let features = promp::feature_matrix(&basis, b).unwrap();
    let shapes = to_shapes(weights.as_ref(), &features);
    for i in 0..2 {
        let mean: Vec<f64> = (0..dims * b).map(|j| weights[(i, j)]).collect();
        let identity = Mat::from_fn(dims * b, dims * b, |r, c| f64::from(u8::from(r == c)));
        let promp = Promp::new(basis.clone(), dims, mean, identity, vec![1.0; dims]).unwrap();
        let trajectory = promp.mean_trajectory(b).unwrap();
        for m in 0..b {
            for d in 0..dims {
                let got = shapes[(i, d * b + m)];
                assert!(
                    (got - trajectory[(m, d)]).abs() < 1e-12,
                    "{got} vs {}",
                    trajectory[(m, d)]
                );
            }
        }
    }
}

#[test]
fn a_segment_that_cannot_be_projected_is_an_error_naming_the_trajectory() {
    // Candidates 2 rows apart with no ridge: 3-row segments for 8 basis functions.
    let (trajectories, _) = small_trajectories();
    let cuts: Vec<Cuts> = (0..3)
        .map(|_| Cuts::new(60, vec![2, 30]).unwrap())
        .collect();
    let err = Params::default()
        .ridge(0.0)
        .fit(&trajectories, &cuts)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("t0") && err.contains("cannot be projected"),
        "{err}"
    );
}

#[test]
fn training_and_the_library_score_every_segment_alike() {
    // The one scorer: log p(s|Θ) of the E-step equals Library::segment_log_likelihood on the
    // raw rows, for both likelihoods, with and without translation invariance and scaling,
    // also for the library read back from its JSON file.
    let (trajectories, _) = small_trajectories();
    for params in [
        Params::default(),
        Params::default().likelihood(Likelihood::Split),
        Params::default().translation_invariant(false).scale(true),
        Params::default()
            .likelihood(Likelihood::Split)
            .translation_invariant(false),
    ] {
        let em = small_problem(&params);
        let mixture = all_cuts_mixture(&em);
        let e = em.e_step(&mixture).unwrap();
        let model = em.model(&trajectories, &mixture, &e);
        let json = model.library.to_json();
        let back = crate::Library::from_json(json.as_bytes(), std::path::Path::new("m")).unwrap();
        for (g, &(t, k)) in em.context.owner.iter().enumerate() {
            let graph = &em.context.graphs[t];
            let segment = graph.segments()[k];
            let (start, end) = graph.rows(segment);
            let last = segment.end == graph.cuts().count() + 1;
            for library in [&model.library, &back] {
                let got = library
                    .segment_log_likelihood(trajectories[t].data.as_ref(), start, end, last)
                    .unwrap();
                let expected = e.log_score[g];
                assert!(
                    (got - expected).abs() <= 1e-9 * expected.abs().max(1.0),
                    "{params:?}: segment {g}: library {got}, training {expected}"
                );
            }
        }
    }
}

#[test]
fn the_profile_counts_every_step_and_fits_in_the_run() {
    let (trajectories, cuts) = small_trajectories();
    for model in [crate::SegmentModel::Paper, crate::SegmentModel::SemiMarkov] {
        let params = Params::default().model(model).max_iterations(3);
        let fit = params.fit(&trajectories, &cuts).unwrap();
        let profile = fit.profile;
        // Iteration 0 alone is one M-step (the baseline library) and one E-step, and every
        // later iteration of the kept run has at least one of each.
        let iterations = fit.history.len();
        assert!(profile.e_steps >= iterations, "{profile:?}, {iterations}");
        assert!(profile.m_steps >= iterations, "{profile:?}, {iterations}");
        let timed = profile.prepare_seconds + profile.e_step_seconds + profile.m_step_seconds;
        assert!(
            profile.prepare_seconds > 0.0
                && profile.e_step_seconds > 0.0
                && profile.m_step_seconds > 0.0
        );
        assert!(timed <= fit.seconds, "{timed} > {}", fit.seconds);
    }
    // The same counts for the same run: the profile is not shared between fits.
    let params = Params::default()
        .model(crate::SegmentModel::Paper)
        .max_iterations(3);
    let a = params.fit(&trajectories, &cuts).unwrap().profile;
    let b = params.fit(&trajectories, &cuts).unwrap().profile;
    assert_eq!((a.e_steps, a.m_steps), (b.e_steps, b.m_steps));
}

#[test]
fn a_fit_beyond_its_memory_budget_refuses_before_allocating() {
    let (trajectories, cuts) = small_trajectories();
    let estimate = crate::limits::estimate(&Params::default(), 2, &cuts, None);
    // One byte short of the estimate: refused, with the estimate and the budget.
    let tight = u64::try_from(estimate.bytes - 1).unwrap();
    let error = Params::default()
        .memory_limit(Some(tight))
        .fit(&trajectories, &cuts)
        .unwrap_err();
    match error {
        crate::Error::Memory {
            segments,
            estimate: bytes,
            budget,
            ..
        } => {
            assert_eq!(segments, estimate.segments);
            assert_eq!(bytes, estimate.bytes);
            assert_eq!(budget, u128::from(tight));
        }
        other => panic!("expected a memory error, got {other}"),
    }
    // The estimate itself fits.
    let exact = u64::try_from(estimate.bytes).unwrap();
    Params::default()
        .memory_limit(Some(exact))
        .max_iterations(1)
        .fit(&trajectories, &cuts)
        .unwrap();
    assert!(Params::default().memory_limit(Some(0)).validate().is_err());
}

#[test]
fn a_panic_in_a_worker_is_returned_as_an_error() {
    use rayon::prelude::*;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let result: crate::Result<usize> = pool.install(|| {
        super::caught(|| {
            Ok((0..64usize)
                .into_par_iter()
                .map(|i| {
                    assert!(i != 37, "allocation of {i} bytes failed");
                    i
                })
                .sum())
        })
    });
    match result {
        Err(crate::Error::Worker { message }) => {
            assert_eq!(message, "allocation of 37 bytes failed");
        }
        other => panic!("expected a worker error, got {other:?}"),
    }
    // Without a panic the value passes through.
    assert_eq!(super::caught(|| Ok(3)).unwrap(), 3);
}

#[test]
fn a_time_limit_ends_the_fit_with_the_best_library_so_far() {
    let (trajectories, cuts) = small_trajectories();
    for model in [crate::SegmentModel::SemiMarkov, crate::SegmentModel::Paper] {
        let params = Params::default().model(model);
        // A limit that is over before the first iteration: the first start's library, no
        // iteration after it, and the ending says why.
        let stopped = params
            .clone()
            .time_limit(Some(1e-9))
            .fit(&trajectories, &cuts)
            .unwrap();
        assert_eq!(stopped.ending, Ending::TimeLimit, "{model:?}");
        // Iteration 0, and for the semi-Markov model the record of its stage's first
        // library; no M-step after them.
        let expected = if model == crate::SegmentModel::SemiMarkov {
            2
        } else {
            1
        };
        assert_eq!(
            stopped.history.len(),
            expected,
            "{model:?}: {:?}",
            stopped.history
        );
        assert_eq!(stopped.probs.segmentations.len(), trajectories.len());
        // A limit that is never reached changes nothing.
        let free = params.clone().fit(&trajectories, &cuts).unwrap();
        let generous = params
            .clone()
            .time_limit(Some(1e6))
            .fit(&trajectories, &cuts)
            .unwrap();
        assert_eq!(free.objective, generous.objective, "{model:?}");
        assert_eq!(free.ending, generous.ending, "{model:?}");
        assert_ne!(free.ending, Ending::TimeLimit);
        let cuts_of = |fit: &crate::Fit| -> Vec<Vec<usize>> {
            fit.probs
                .segmentations
                .iter()
                .map(|s| s.cuts.clone())
                .collect()
        };
        assert_eq!(cuts_of(&free), cuts_of(&generous), "{model:?}");
    }
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let error = Params::default()
            .time_limit(Some(bad))
            .validate()
            .unwrap_err();
        assert!(error.to_string().contains("em.time_limit"), "{error}");
    }
}
