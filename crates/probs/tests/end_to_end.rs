//! End-to-end tests of the ProbS driver on demonstrations made from known primitives.

mod common;

use probseg::{Params, SegmentModel, Start};
use segment_graph::Cuts;
use std::collections::BTreeMap;

fn cuts_of(task: &common::Synthetic) -> Vec<Cuts> {
    task.cuts()
}

/// Fits `params` (seed 3) on twelve demonstrations of five segments and checks that every
/// true cut is kept, every false cut dropped (boundary F1 = 1) and three primitives learned.
fn assert_recovers_true_cuts(params: Params) -> (common::Synthetic, probseg::Fit) {
    let task = common::synthetic(12, 5, 7);
    let cuts = cuts_of(&task);
    let fit = params.seed(3).fit(&task.trajectories, &cuts).unwrap();
    for (i, segmentation) in fit.probs.segmentations.iter().enumerate() {
        assert_eq!(
            segmentation.cuts, task.true_cuts[i],
            "trajectory {i}: kept cuts differ from the true cuts"
        );
    }
    assert_eq!(fit.probs.library.len(), 3, "history: {:#?}", fit.history);
    let true_cuts: usize = task.true_cuts.iter().map(Vec::len).sum();
    assert_eq!(
        fit.probs.mean_cuts(),
        true_cuts as f64 / task.true_cuts.len() as f64
    );
    (task, fit)
}

#[test]
fn recovers_true_cuts_and_primitives() {
    let (task, fit) = assert_recovers_true_cuts(Params::default());
    // The labels agree with the truth up to a renaming.
    let mut mapping: BTreeMap<usize, usize> = BTreeMap::new();
    for (i, segmentation) in fit.probs.segmentations.iter().enumerate() {
        for (s, truth) in segmentation.segments.iter().zip(&task.labels[i]) {
            let seen = *mapping.entry(*truth).or_insert(s.primitive);
            assert_eq!(
                seen, s.primitive,
                "true primitive {truth} split over two learned primitives"
            );
        }
    }
    let distinct: std::collections::BTreeSet<_> = mapping.values().collect();
    assert_eq!(distinct.len(), 3, "two true primitives merged");
}

#[test]
fn baseline_keeps_every_candidate_cut() {
    let task = common::synthetic(6, 4, 11);
    let cuts = cuts_of(&task);
    let fit = Params::default()
        .seed(1)
        .fit(&task.trajectories, &cuts)
        .unwrap();
    for (i, segmentation) in fit.baseline.segmentations.iter().enumerate() {
        assert_eq!(segmentation.cuts, task.candidates[i]);
    }
    assert_eq!(fit.history[0].iteration, 0);
    assert_eq!(
        fit.history[0].active_cuts,
        task.candidates.iter().map(Vec::len).collect::<Vec<_>>()
    );
    assert_eq!(fit.history[0].primitives, fit.baseline.library.len());
}

/// (The paper's model; the semi-Markov model's search is tested in `semi_markov.rs`.)
#[test]
fn log_likelihood_never_decreases() {
    for start in [
        Start::AllCuts,
        Start::AllSegments,
        Start::RandomSegmentation,
        Start::Annealed,
    ] {
        let task = common::synthetic(8, 5, 5);
        let cuts = cuts_of(&task);
        let fit = Params::default()
            .model(SegmentModel::Paper)
            .start(start)
            .seed(2)
            .fit(&task.trajectories, &cuts)
            .unwrap();
        for pair in fit.history.windows(2) {
            let new_start = pair[1]
                .note
                .as_deref()
                .is_some_and(|n| n.starts_with("start:") || n.starts_with("restart "));
            // Across changes of the library size too: a size G-means proposes is accepted only
            // when it does not lower the objective. (Components the weighted EM-GMM drops are
            // the one exception, and say so: `builtin_tasks.rs` has that case.)
            let dropped = pair[1]
                .note
                .as_deref()
                .is_some_and(|n| n.contains("dropped"));
            if pair[1].iteration > 0 && !new_start && !dropped {
                let noise = 1e-9 * pair[0].log_likelihood.abs();
                assert!(
                    pair[1].log_likelihood >= pair[0].log_likelihood - noise,
                    "{start:?}: log-likelihood fell from {} to {} at iteration {}",
                    pair[0].log_likelihood,
                    pair[1].log_likelihood,
                    pair[1].iteration
                );
            }
        }
    }
}

#[test]
fn identical_results_for_one_and_two_threads() {
    let task = common::synthetic(6, 4, 9);
    let cuts = cuts_of(&task);
    let one = Params::default()
        .seed(4)
        .threads(Some(1))
        .fit(&task.trajectories, &cuts)
        .unwrap();
    let two = Params::default()
        .seed(4)
        .threads(Some(2))
        .fit(&task.trajectories, &cuts)
        .unwrap();
    assert_eq!(one.probs.segmentations, two.probs.segmentations);
    assert_eq!(one.probs.library.to_json(), two.probs.library.to_json());
    let strip = |h: &[probseg::Iteration]| {
        h.iter()
            .map(|i| {
                (
                    i.log_likelihood.to_bits(),
                    i.primitives,
                    i.active_cuts.clone(),
                )
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&one.history), strip(&two.history));
}

#[test]
fn library_files_round_trip_and_are_checked() {
    let task = common::synthetic(6, 3, 13);
    let cuts = cuts_of(&task);
    let fit = Params::default().fit(&task.trajectories, &cuts).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let library = &fit.probs.library;
    for name in ["lib.json", "lib.bin"] {
        let path = dir.path().join(name);
        library.save(&path).unwrap();
        let back = probseg::Library::load(&path).unwrap();
        assert!(
            back.to_json() == library.to_json(),
            "{name}: the library changed in a round trip"
        );
    }
    // A future version is refused with both versions named.
    let mut value: serde_json::Value = serde_json::from_str(&library.to_json()).unwrap();
    value["format_version"] = serde_json::json!(99);
    let err =
        probseg::Library::from_json(value.to_string().as_bytes(), std::path::Path::new("x.json"))
            .unwrap_err();
    assert!(
        err.to_string().contains("99")
            && err
                .to_string()
                .contains(&format!("version {}", probseg::FORMAT_VERSION)),
        "{err}"
    );
    // A version-1 file (before the scorer was stored) is refused the same way.
    value["format_version"] = serde_json::json!(1);
    let err =
        probseg::Library::from_json(value.to_string().as_bytes(), std::path::Path::new("x.json"))
            .unwrap_err();
    assert!(err.to_string().contains("version 1"), "{err}");
    // A scorer that cannot score is refused.
    let mut broken = library.clone();
    broken.scorer.weight = -1.0;
    let err = broken.validate(std::path::Path::new("mem")).unwrap_err();
    assert!(err.to_string().contains("scorer weight"), "{err}");
    let mut broken = library.clone();
    broken.scorer.likelihood = probseg::Likelihood::Split;
    let err = broken.validate(std::path::Path::new("mem")).unwrap_err();
    assert!(err.to_string().contains("residual noise"), "{err}");
    // Mixing weights that are not a distribution are refused.
    let mut broken = library.clone();
    broken.primitives[0].weight += 1.0;
    let err = broken
        .validate(std::path::Path::new("mem"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("sum to"), "{err}");
    // Garbage is refused, not panicked on.
    assert!(probseg::Library::from_bincode(b"garbage", std::path::Path::new("x.bin")).is_err());
    assert!(probseg::Library::from_json(b"{", std::path::Path::new("x.json")).is_err());
}

#[test]
fn bad_input_is_named() {
    let task = common::synthetic(3, 3, 1);
    let cuts = cuts_of(&task);
    let params = Params::default();
    assert!(matches!(
        params.fit(&[], &[]),
        Err(probseg::Error::NoTrajectories)
    ));
    let mut bad = task.trajectories.clone();
    bad[1].data[(5, 0)] = f64::NAN;
    let err = params.fit(&bad, &cuts).unwrap_err().to_string();
    assert!(
        err.contains("trajectory 1") && err.contains("row 5"),
        "{err}"
    );
    let err = params
        .fit(&task.trajectories, &cuts[..2])
        .unwrap_err()
        .to_string();
    assert!(err.contains("2 cut lists for 3 trajectories"), "{err}");
    let mut mismatched = task.trajectories.clone();
    mismatched[2] = probseg::Trajectory::new("flat", faer::Mat::zeros(mismatched[2].len(), 3));
    let err = params.fit(&mismatched, &cuts).unwrap_err().to_string();
    assert!(
        err.contains("trajectory 2") && err.contains("3 dimensions"),
        "{err}"
    );
    let wrong_length = vec![cuts[0].clone(), cuts[0].clone(), cuts[2].clone()];
    if task.trajectories[1].len() != task.trajectories[0].len() {
        let err = params
            .fit(&task.trajectories, &wrong_length)
            .unwrap_err()
            .to_string();
        assert!(err.contains("trajectory 1"), "{err}");
    }
}

#[test]
fn likelihood_weight_multiplies_the_segment_log_likelihood() {
    // One trajectory without candidate cuts has one segmentation and one primitive, so its
    // objective is `c · log p(s | θ)` plus the prior of its only segment: linear in `c`.
    let task = common::synthetic(1, 3, 4);
    let cuts = vec![Cuts::new(task.trajectories[0].len(), vec![]).unwrap()];
    let objective = |c: f64| {
        let fit = Params::default()
            .likelihood_weight(Some(c))
            .max_iterations(0)
            .fit_from(&task.trajectories, &cuts, &[vec![]])
            .unwrap();
        assert_eq!(fit.likelihood_weight, c);
        fit.probs.log_likelihood()
    };
    let (a, b, d) = (objective(0.25), objective(0.5), objective(1.0));
    assert!(b != a, "the weight has no effect");
    assert!(
        ((d - b) - 2.0 * (b - a)).abs() < 1e-9 * d.abs().max(1.0),
        "not linear in c: {a} {b} {d}"
    );
}

#[test]
fn restarts_never_lower_the_objective_and_do_not_depend_on_threads() {
    // Restarts replace the best run only by a better one; the perturbations are seeded.
    let task = common::synthetic(8, 5, 11);
    let cuts = cuts_of(&task);
    let objective = |fit: &probseg::Fit| fit.history.last().unwrap().log_likelihood;
    let plain = Params::default()
        .seed(5)
        .fit(&task.trajectories, &cuts)
        .unwrap();
    let restarted = |threads| {
        Params::default()
            .seed(5)
            .restarts(4)
            .restart_flip(0.4)
            .threads(Some(threads))
            .fit(&task.trajectories, &cuts)
            .unwrap()
    };
    let (one, two) = (restarted(1), restarted(2));
    assert!(objective(&one) >= objective(&plain) - 1e-9 * objective(&plain).abs());
    // The kept run says whether it came from a restart, and which.
    let first = one.history[1].note.as_deref().unwrap_or("");
    match one.restart {
        Some(round) => assert!(
            first.starts_with(&format!("restart {round} of 4")),
            "{first}"
        ),
        None => assert!(first.starts_with("start:"), "{first}"),
    }
    assert_eq!(one.restart, two.restart);
    assert_eq!(one.probs.segmentations, two.probs.segmentations);
    assert_eq!(objective(&one).to_bits(), objective(&two).to_bits());
}

#[test]
fn restarts_escape_a_start_that_merges_true_segments() {
    // From the all-segments start alone, EM merges true segments at width 0.5 (one cut per
    // trajectory); restarts from that answer find the true cuts, whose objective is higher.
    let task = common::synthetic(12, 5, 7);
    let cuts = cuts_of(&task);
    let alone = Params::default()
        .model(SegmentModel::Paper)
        .start(Start::AllSegments)
        .seed(3)
        .fit(&task.trajectories, &cuts)
        .unwrap();
    let kept: usize = alone.probs.segmentations.iter().map(|s| s.cuts.len()).sum();
    assert!(
        kept < 48,
        "the all-segments start alone found the true cuts"
    );
    let (_, fit) = assert_recovers_true_cuts(
        Params::default()
            .model(SegmentModel::Paper)
            .start(Start::AllSegments)
            .restarts(8),
    );
    assert!(
        fit.history
            .iter()
            .any(|i| i.note.as_deref().is_some_and(|n| n.starts_with("restart ")))
    );
}

#[test]
fn annealing_escapes_the_fixed_point_of_every_other_start() {
    // Six segments per demonstration: all three starts (hence `Best`) end at fixed points
    // that keep no true segmentation; annealing from the all-cuts start finds all twelve, at
    // a higher objective.
    let task = common::synthetic(12, 6, 3);
    let cuts = cuts_of(&task);
    let fit = |start| {
        Params::default()
            .model(SegmentModel::Paper)
            .start(start)
            .seed(3)
            .fit(&task.trajectories, &cuts)
            .unwrap()
    };
    let exact = |fit: &probseg::Fit| {
        fit.probs
            .segmentations
            .iter()
            .zip(&task.true_cuts)
            .filter(|(s, t)| &s.cuts == *t)
            .count()
    };
    let best = fit(Start::Best);
    assert_eq!(exact(&best), 0, "the best of three found the true cuts");
    let annealed = fit(Start::Annealed);
    assert_eq!(exact(&annealed), 12);
    assert_eq!(annealed.probs.library.len(), 3);
    assert_eq!(annealed.start, Start::Annealed);
    assert!(annealed.probs.log_likelihood() > best.probs.log_likelihood());
    let note = annealed.history[1].note.as_deref().unwrap_or_default();
    assert!(note.starts_with("start: deterministic annealing"), "{note}");
    // Every stage ran: no stage was stopped before its first iteration.
    assert!(!note.contains(": 0 iterations"), "{note}");
}

#[test]
fn annealing_does_not_depend_on_threads_and_needs_iterations() {
    let task = common::synthetic(6, 4, 9);
    let cuts = cuts_of(&task);
    let run = |threads, iterations| {
        Params::default()
            .start(Start::Annealed)
            .seed(4)
            .threads(Some(threads))
            .max_iterations(iterations)
            .fit(&task.trajectories, &cuts)
            .unwrap()
    };
    let (one, two) = (run(1, 30), run(2, 30));
    assert_eq!(one.probs.segmentations, two.probs.segmentations);
    // Progress sees the tempered iterations, marked; the history does not hold them.
    let mut seen = Vec::new();
    let fit = Params::default()
        .start(Start::Annealed)
        .seed(4)
        .fit_with_progress(&task.trajectories, &cuts, &mut |i| {
            // The field and the note say the same.
            let marked = i
                .note
                .as_deref()
                .is_some_and(|n| n.starts_with("annealing at β"));
            assert_eq!(i.tempered.is_some(), marked, "{i:?}");
            seen.push(i.note.clone())
        })
        .unwrap();
    let tempered = |n: &Option<String>| {
        n.as_deref()
            .is_some_and(|n| n.starts_with("annealing at β"))
    };
    assert!(seen.iter().any(tempered));
    assert!(!fit.history.iter().any(|i| tempered(&i.note)));
    assert!(fit.history.iter().all(|i| i.tempered.is_none()));
    assert_eq!(
        seen.iter().filter(|n| !tempered(n)).count(),
        fit.history.len()
    );
    assert_eq!(one.probs.library.to_json(), two.probs.library.to_json());
    // Without iterations there is nothing to anneal: the all-cuts start, as for `Best`.
    assert_eq!(run(2, 0).start, Start::AllCuts);
}

#[test]
fn split_likelihood_keeps_every_true_cut() {
    // The split likelihood scores what the basis misses under the candidate segments' residual
    // noise, which on this nearly noise-free task is the observation noise: it keeps every
    // true cut but also some false ones inside true segments (its documented weakness on
    // smooth data).
    let task = common::synthetic(12, 5, 7);
    let cuts = cuts_of(&task);
    let fit = Params::default()
        .model(SegmentModel::Paper)
        .likelihood(probseg::Likelihood::Split)
        .prior_strength(2.0)
        .seed(3)
        .fit(&task.trajectories, &cuts)
        .unwrap();
    let (mut kept, mut truth) = (0, 0);
    for (segmentation, true_cuts) in fit.probs.segmentations.iter().zip(&task.true_cuts) {
        for cut in true_cuts {
            assert!(
                segmentation.cuts.contains(cut),
                "{:?} misses {cut}",
                segmentation.cuts
            );
        }
        kept += segmentation.cuts.len();
        truth += true_cuts.len();
    }
    assert!(kept > truth, "no false cut: update the documented weakness");
}

#[test]
fn learned_noise_is_the_mean_squared_projection_residual() {
    // Independent computation: project every true segment by dense least squares (normal
    // equations with the same ridge, solved by Cholesky) and average the squared residuals per
    // true primitive. On this task the learned library maps one-to-one onto the true
    // primitives, so every learned noise must be one of those averages.
    use faer::linalg::solvers::Solve;
    let task = common::synthetic(12, 5, 7);
    let cuts = cuts_of(&task);
    let params = Params::default()
        .model(SegmentModel::Paper)
        .learn_noise(true)
        .translation_invariant(false)
        .max_iterations(0);
    let fit = params
        .fit_from(&task.trajectories, &cuts, &task.true_cuts)
        .unwrap();
    assert_eq!(fit.start, Start::Given);
    let basis = promp::RbfBasis::new(params.basis.count, params.basis.width).unwrap();
    let mut sums = [[0.0_f64; 2]; 3];
    let mut counts = [0.0_f64; 3];
    for (i, trajectory) in task.trajectories.iter().enumerate() {
        let mut points = vec![0];
        points.extend(&task.true_cuts[i]);
        points.push(trajectory.len() - 1);
        for (k, pair) in points.windows(2).enumerate() {
            let n = pair[1] - pair[0] + 1;
            let features = promp::feature_matrix(&basis, n).unwrap();
            let mut gram = features.transpose() * &features;
            for b in 0..params.basis.count {
                gram[(b, b)] += params.basis.ridge;
            }
            let shape = trajectory.data.subrows(pair[0], n).to_owned();
            let weights = gram
                .llt(faer::Side::Lower)
                .unwrap()
                .solve(features.transpose() * &shape);
            let residual = &shape - &features * &weights;
            // Each sample is scored once: the last row belongs to the next segment, except
            // at the end of the trajectory.
            let scored = if k + 2 == points.len() { n } else { n - 1 };
            let label = task.labels[i][k];
            for d in 0..2 {
                sums[label][d] += (0..scored).map(|t| residual[(t, d)].powi(2)).sum::<f64>();
            }
            counts[label] += scored as f64;
        }
    }
    let expected: Vec<[f64; 2]> = (0..3)
        .map(|l| [sums[l][0] / counts[l], sums[l][1] / counts[l]])
        .collect();
    assert_eq!(fit.probs.library.len(), 3);
    for primitive in &fit.probs.library.primitives {
        let noise = primitive.promp.noise();
        assert!(
            expected
                .iter()
                .any(|e| (0..2).all(|d| (noise[d] - e[d]).abs() <= 1e-6 * e[d])),
            "learned noise {noise:?} is none of the per-primitive residuals {expected:?}"
        );
    }
    // Without learning, the noise is the configured fraction of the data variance.
    let fixed = Params::default()
        .model(SegmentModel::Paper)
        .translation_invariant(false)
        .max_iterations(0)
        .fit_from(&task.trajectories, &cuts, &task.true_cuts)
        .unwrap();
    let configured = fixed.probs.library.primitives[0].promp.noise()[0];
    assert!(
        expected
            .iter()
            .all(|e| (e[0] / configured - 1.0).abs() > 0.1)
    );
}

#[test]
fn fit_from_checks_the_initial_cuts() {
    let task = common::synthetic(4, 3, 5);
    let cuts = cuts_of(&task);
    let mut initial = task.true_cuts.clone();
    let after = initial[2].last().unwrap() + 1;
    initial[2].push(after);
    match Params::default().fit_from(&task.trajectories, &cuts, &initial) {
        Err(probseg::Error::Trajectory { index, message, .. }) => {
            assert_eq!(index, 2);
            assert!(
                message.contains("not one of its candidate cuts"),
                "{message}"
            );
        }
        other => panic!("expected a trajectory error, got {other:?}"),
    }
    let mut reversed = task.true_cuts.clone();
    reversed[1].reverse();
    assert!(matches!(
        Params::default().fit_from(&task.trajectories, &cuts, &reversed),
        Err(probseg::Error::Trajectory { index: 1, .. })
    ));
    assert!(matches!(
        Params::default().fit_from(&task.trajectories, &cuts, &initial[..2]),
        Err(probseg::Error::Config { .. })
    ));
    // A segment over exactly max_span candidate cuts is allowed: every true segment skips the
    // one false candidate inside it.
    assert!(
        Params::default()
            .max_span(Some(1))
            .max_iterations(0)
            .fit_from(&task.trajectories, &cuts, &task.true_cuts)
            .is_ok()
    );
    // No cuts at all leave segments longer than a maximum span allows.
    let none = vec![Vec::new(); cuts.len()];
    match Params::default()
        .max_span(Some(1))
        .fit_from(&task.trajectories, &cuts, &none)
    {
        Err(probseg::Error::Trajectory { index, message, .. }) => {
            assert_eq!(index, 0);
            assert!(message.contains("max_span = 1"), "{message}");
        }
        other => panic!("expected a trajectory error, got {other:?}"),
    }
}

#[test]
fn library_penalty_keeps_the_true_primitives() {
    // The BIC cost of the library does not stop ProbS from finding the three primitives and
    // the true cuts.
    assert_recovers_true_cuts(Params::default().library_penalty(true));
}

#[test]
fn covariance_prior_pulls_every_primitive_to_the_pooled_covariance() {
    // With n0 far above every primitive's segment count, (N_k Σ_k + n0 Σ̄)/(N_k + n0) is Σ̄
    // for every primitive; without it the primitives' covariances differ.
    let task = common::synthetic(8, 5, 5);
    let cuts = cuts_of(&task);
    let covariances = |n0: f64| {
        let fit = Params::default()
            .model(SegmentModel::Paper)
            .covariance_prior(n0)
            .max_iterations(0)
            .fit_from(&task.trajectories, &cuts, &task.true_cuts)
            .unwrap();
        fit.probs
            .library
            .primitives
            .iter()
            .map(|p| p.promp.covariance().to_owned())
            .collect::<Vec<_>>()
    };
    let spread = |c: &[faer::Mat<f64>]| {
        let scale = c[0].norm_l2();
        c.iter()
            .map(|x| (x - &c[0]).norm_l2() / scale)
            .fold(0.0_f64, f64::max)
    };
    let free = covariances(0.0);
    assert!(free.len() > 1);
    assert!(spread(&free) > 0.1, "primitives already share a covariance");
    let pooled = covariances(1e12);
    assert_eq!(pooled.len(), free.len());
    assert!(spread(&pooled) < 1e-6, "spread {}", spread(&pooled));
}

#[test]
fn fine_shape_recovers_true_cuts_and_primitives_and_segments_new_demonstrations() {
    // The fine-shape likelihood on the semi-Markov model: every true cut, no false one,
    // three primitives.
    let params = Params::default().likelihood(probseg::Likelihood::FineShape);
    let (task, fit) = assert_recovers_true_cuts(params.clone());
    let library = &fit.probs.library;
    assert_eq!(library.scorer.likelihood, probseg::Likelihood::FineShape);
    // Applied to new demonstrations of the same primitives, the library finds their true
    // cuts with the labels training gave the same primitives.
    let training_label: BTreeMap<usize, usize> = fit
        .probs
        .segmentations
        .iter()
        .zip(&task.labels)
        .flat_map(|(s, labels)| {
            labels
                .iter()
                .zip(&s.segments)
                .map(|(&l, a)| (l, a.primitive))
        })
        .collect();
    let new = common::synthetic(4, 5, 99);
    for ((trajectory, cuts), (truth, labels)) in new
        .trajectories
        .iter()
        .zip(new.cuts())
        .zip(new.true_cuts.iter().zip(&new.labels))
    {
        let segmented = library.segment(trajectory.data.as_ref(), &cuts).unwrap();
        assert_eq!(&segmented.segmentation.cuts, truth, "{}", trajectory.name);
        for (segment, label) in segmented.segmentation.segments.iter().zip(labels) {
            assert_eq!(
                segment.primitive, training_label[label],
                "{}",
                trajectory.name
            );
        }
    }
    // It needs the semi-Markov model.
    let error = params
        .model(SegmentModel::Paper)
        .fit(&task.trajectories, &cuts_of(&task))
        .unwrap_err();
    assert!(error.to_string().contains("semi-Markov"), "{error}");
}

#[test]
fn the_best_start_anneals_with_the_fine_shape_likelihood_only() {
    // Tempered iterations reach the progress callback, marked: the best start runs the
    // annealed start too under the fine-shape likelihood, not under the per-step one.
    let task = common::synthetic(6, 3, 2);
    let cuts = cuts_of(&task);
    for (likelihood, anneals) in [
        (probseg::Likelihood::PerStep, false),
        (probseg::Likelihood::FineShape, true),
    ] {
        let mut tempered = 0;
        let fit = Params::default()
            .likelihood(likelihood)
            .fit_with_progress(&task.trajectories, &cuts, &mut |record| {
                if record.tempered.is_some() {
                    tempered += 1;
                }
            })
            .unwrap();
        assert_eq!(tempered > 0, anneals, "{likelihood:?}: {tempered}");
        assert!(fit.history.iter().all(|r| r.tempered.is_none()));
    }
}
