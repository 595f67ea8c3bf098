//! Leave-one-out cross-validation scores a held-out trajectory with the likelihood the library
//! was trained with: LOOCV equals a direct computation of every held-out segment with promp's
//! own per-step likelihood and projection (not the driver's scorer), for the per-step and the
//! split likelihood, with the weight `c = 1` for every segmentation.

use faer::Mat;
use probs::{Likelihood, Params, Start, Trajectory};
use probseg_eval::loocv::loocv;
use segment_graph::Cuts;

/// Six 2-D demonstrations of two alternating strokes of slightly different lengths, cut at the
/// stroke joins.
fn demonstrations() -> (Vec<Trajectory>, Vec<Vec<usize>>) {
    let mut trajectories = Vec::new();
    let mut cuts = Vec::new();
    for i in 0..6 {
        let n = 30 + 3 * i;
        let total = 3 * n - 2;
        let data = Mat::from_fn(total, 2, |t, d| {
            let stroke = t / (n - 1);
            let z = (t % (n - 1)) as f64 / (n - 1) as f64;
            let wobble = 0.01 * ((t * 7 + i * 3) % 5) as f64;
            match (stroke % 2, d) {
                (0, 0) => z + stroke as f64 + wobble,
                (0, _) => (std::f64::consts::PI * z).sin() - wobble,
                (_, 0) => stroke as f64 + 1.0 - z * z + wobble,
                (_, _) => -z + wobble,
            }
        });
        trajectories.push(Trajectory::new(format!("demo{i}"), data));
        cuts.push(vec![n - 1, 2 * (n - 1)]);
    }
    (trajectories, cuts)
}

fn log_sum_exp(values: &[f64]) -> f64 {
    let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    max + values.iter().map(|v| (v - max).exp()).sum::<f64>().ln()
}

/// Checks LOOCV under `params` against a direct computation: for every held-out trajectory,
/// the library learned on the others, and every held-out segment (relative to its first
/// sample, rows 1.. scored: the defaults are translation invariant) scored as
/// `logsumexp_k(log λ_k + c · primitive(promp_k, shape, features))`.
fn check_against_direct(
    params: &Params,
    likelihood: Likelihood,
    primitive: impl Fn(
        &probs::Library,
        &promp::Promp,
        faer::MatRef<'_, f64>,
        faer::MatRef<'_, f64>,
    ) -> f64,
) {
    let (trajectories, cuts) = demonstrations();
    let result = loocv(params, &trajectories, &cuts).unwrap();
    for held in 0..trajectories.len() {
        // The library LOOCV learns: the segments of the other trajectories, no EM.
        let others: Vec<Trajectory> = (0..trajectories.len())
            .filter(|&i| i != held)
            .map(|i| trajectories[i].clone())
            .collect();
        let other_cuts: Vec<Cuts> = (0..trajectories.len())
            .filter(|&i| i != held)
            .map(|i| Cuts::new(trajectories[i].len(), cuts[i].clone()).unwrap())
            .collect();
        let fit = params
            .clone()
            .likelihood_weight(Some(1.0))
            .max_span(Some(0))
            .max_iterations(0)
            .start(Start::AllCuts)
            .fit(&others, &other_cuts)
            .unwrap();
        let library = &fit.baseline.library;
        assert_eq!(library.scorer.likelihood, likelihood);
        assert_eq!(library.scorer.weight, 1.0);
        let data = &trajectories[held].data;
        let mut points = vec![0];
        points.extend(&cuts[held]);
        points.push(data.nrows() - 1);
        let mut expected = 0.0;
        for w in points.windows(2) {
            let (start, end) = (w[0], w[1]);
            let n = end - start + 1;
            let shape = Mat::from_fn(n, 2, |i, d| data[(start + i, d)] - data[(start, d)]);
            let features = promp::feature_matrix(&library.basis, n).unwrap();
            let terms: Vec<f64> = library
                .primitives
                .iter()
                .map(|p| {
                    p.weight.ln()
                        + library.scorer.weight
                            * primitive(library, &p.promp, shape.as_ref(), features.as_ref())
                })
                .collect();
            expected += log_sum_exp(&terms);
        }
        let got = result.per_trajectory[held];
        assert!(
            (got - expected).abs() <= 1e-9 * expected.abs().max(1.0),
            "{likelihood:?}, trajectory {held}: LOOCV {got}, direct {expected}"
        );
    }
}

#[test]
fn split_loocv_equals_the_represented_part_and_the_residual_of_the_held_out_segments() {
    let params = Params::default()
        .likelihood(Likelihood::Split)
        .prior_strength(2.0)
        .seed(3);
    check_against_direct(
        &params,
        Likelihood::Split,
        |library, promp, shape, features| {
            // ŵ by promp's projector, Φ ŵ by hand, the residual under the trained σ_r².
            let n = shape.nrows();
            let projector = promp::Projector::new(library.basis.clone(), library.ridge).unwrap();
            let w = projector.project(shape).unwrap();
            let b = features.ncols();
            let represented = Mat::from_fn(n, 2, |i, d| {
                (0..b).map(|j| features[(i, j)] * w[d * b + j]).sum::<f64>()
            });
            let noise = &library.scorer.residual_noise;
            assert_eq!(noise.len(), 2);
            let mut residual = 0.0;
            for i in 1..n {
                for d in 0..2 {
                    let r = shape[(i, d)] - represented[(i, d)];
                    residual +=
                        -0.5 * ((2.0 * std::f64::consts::PI * noise[d]).ln() + r * r / noise[d]);
                }
            }
            promp.log_likelihood(represented.as_ref(), 1..n).unwrap() + residual
        },
    );
}

#[test]
fn per_step_loocv_scores_with_the_papers_weight() {
    // A fit of these segments would use c = min(1, B/n̄) < 1; LOOCV scores with c = 1, also
    // when a weight is set.
    let (trajectories, cuts) = demonstrations();
    let fit = Params::default()
        .max_iterations(0)
        .fit(
            &trajectories,
            &trajectories
                .iter()
                .zip(&cuts)
                .map(|(t, c)| Cuts::new(t.len(), c.clone()).unwrap())
                .collect::<Vec<_>>(),
        )
        .unwrap();
    assert!(fit.likelihood_weight < 1.0, "{}", fit.likelihood_weight);
    for params in [
        Params::default().seed(3),
        Params::default().seed(3).likelihood_weight(Some(0.2)),
    ] {
        check_against_direct(&params, Likelihood::PerStep, |_, promp, shape, _| {
            promp.log_likelihood(shape, 1..shape.nrows()).unwrap()
        });
    }
}

#[test]
fn loocv_does_not_depend_on_the_likelihood_weight_setting() {
    // Segmentations with different numbers of cuts are compared under one weight, so neither
    // the automatic weight (which follows the mean segment length) nor a set one changes it.
    let (trajectories, cuts) = demonstrations();
    let reference = loocv(&Params::default().seed(3), &trajectories, &cuts).unwrap();
    for weight in [Some(0.2), Some(1.0), None] {
        let params = Params::default().seed(3).likelihood_weight(weight);
        let result = loocv(&params, &trajectories, &cuts).unwrap();
        assert_eq!(result, reference, "{weight:?}");
    }
}
