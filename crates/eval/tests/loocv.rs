//! Leave-one-out cross-validation against a computation by hand.

use faer::Mat;
use probs::{Params, Trajectory};

/// Sample variance (ddof = 1) of one column.
fn variance(values: &[f64]) -> f64 {
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (values.len() - 1) as f64
}

/// With one segment per trajectory, the library learned without `τ` is a single ProMP whose
/// mean is the other trajectory's projection and whose covariance is the regularisation `r·I`;
/// the held-out score is then a sum of 1-D Gaussian log-densities that we write out by hand,
/// unweighted (LOOCV scores every segmentation with `c = 1`; a fit of these segments would
/// use `c = min(1, B/n̄) = 8/30`).
#[test]
fn two_single_segment_trajectories_by_hand() {
    let n = 30;
    let make = |scale: f64, name: &str| {
        let values: Vec<f64> = (0..n)
            .map(|t| scale * (t as f64 / (n - 1) as f64 * 3.0).sin())
            .collect();
        Trajectory::new(name, Mat::from_fn(n, 1, |t, _| values[t]))
    };
    let trajectories = vec![make(1.0, "a"), make(1.3, "b")];
    // Absolute segments: the hand computation below scores every row against the mean.
    let params = Params::default().translation_invariant(false);
    let result = probseg_eval::loocv::loocv(&params, &trajectories, &[vec![], vec![]]).unwrap();

    let basis = promp::RbfBasis::new(params.basis.count, params.basis.width).unwrap();
    let projector = promp::Projector::new(basis.clone(), params.basis.ridge).unwrap();
    for held in 0..2 {
        let other = &trajectories[1 - held];
        let other_values: Vec<f64> = (0..n).map(|t| other.data[(t, 0)]).collect();
        let var = variance(&other_values);
        let r = params.mixture.regularization * var;
        let noise = params.likelihood.noise * var;
        let w = projector.project(other.data.as_ref()).unwrap();
        let mut expected = 0.0;
        let mut phi = vec![0.0; params.basis.count];
        for t in 0..n {
            promp::Basis::eval(&basis, t as f64 / (n - 1) as f64, &mut phi);
            let mean: f64 = phi.iter().zip(&w).map(|(p, w)| p * w).sum();
            let step_var = r * phi.iter().map(|p| p * p).sum::<f64>() + noise;
            let x = trajectories[held].data[(t, 0)];
            expected += -0.5
                * ((2.0 * std::f64::consts::PI * step_var).ln() + (x - mean).powi(2) / step_var);
        }
        let got = result.per_trajectory[held];
        assert!(
            (got - expected).abs() <= 1e-6 * expected.abs().max(1.0),
            "held out {held}: {got} vs {expected}"
        );
    }
    let mean = (result.per_trajectory[0] + result.per_trajectory[1]) / 2.0;
    assert!((result.mean - mean).abs() < 1e-12);
}

#[test]
fn bad_input_is_refused() {
    let t = Trajectory::new("a", Mat::from_fn(10, 1, |i, _| i as f64));
    assert!(
        probseg_eval::loocv::loocv(&Params::default(), std::slice::from_ref(&t), &[vec![]])
            .is_err()
    );
    let err = probseg_eval::loocv::loocv(
        &Params::default(),
        &[t.clone(), t.clone()],
        &[vec![], vec![20]],
    )
    .unwrap_err();
    assert!(err.to_string().contains("trajectory 1"), "{err}");
    // The fine-shape likelihood is refused by name rather than scored per step.
    let err = probseg_eval::loocv::loocv(
        &Params::default().likelihood(probs::Likelihood::FineShape),
        &[t.clone(), t.clone()],
        &[vec![], vec![]],
    )
    .unwrap_err();
    assert!(err.to_string().contains("fine-shape"), "{err}");
}

/// The predictive held-out score is Eq. 6 summed by brute force: every subset of the held-out
/// trajectory's candidate cuts, each with its Bernoulli prior, times the product of its
/// segments' `p(s | Θ)` under the library learned from the other trajectories.
#[test]
fn predictive_loocv_is_the_sum_over_every_segmentation() {
    use segment_graph::Cuts;
    let n = 25;
    let make = |i: usize| {
        let total = 2 * n - 1 + i;
        let data = Mat::from_fn(total, 2, |t, d| {
            let z = t as f64 / (total - 1) as f64;
            let wobble = 0.01 * ((t * 7 + i * 3) % 5) as f64;
            if d == 0 {
                (3.0 * z).sin() + wobble
            } else {
                z * z - wobble + 0.1 * i as f64
            }
        });
        Trajectory::new(format!("demo{i}"), data)
    };
    let trajectories: Vec<Trajectory> = (0..3).map(make).collect();
    let cuts: Vec<Vec<usize>> = trajectories.iter().map(|t| vec![t.len() / 2]).collect();
    let candidates: Vec<Cuts> = trajectories
        .iter()
        .map(|t| {
            let m = t.len();
            Cuts::new(m, vec![m / 5, m / 2, 3 * m / 4, m - 4]).unwrap()
        })
        .collect();
    let params = Params::default();
    let result = probseg_eval::loocv::predictive_loocv_with_progress(
        &params,
        &trajectories,
        &cuts,
        &candidates,
        &mut |_, _| {},
    )
    .unwrap();
    let samples: usize = trajectories.iter().map(Trajectory::len).sum();
    let p_cut = params.effective_p_cut(2, samples as f64 / (3 * 5) as f64);
    for held in 0..3 {
        // The library the score uses: learned on the others' segments, as LOOCV learns it.
        let others: Vec<Trajectory> = (0..3)
            .filter(|&i| i != held)
            .map(|i| trajectories[i].clone())
            .collect();
        let other_cuts: Vec<Cuts> = (0..3)
            .filter(|&i| i != held)
            .map(|i| Cuts::new(trajectories[i].len(), cuts[i].clone()).unwrap())
            .collect();
        let library = params
            .clone()
            .likelihood_weight(Some(1.0))
            .max_span(Some(0))
            .max_iterations(0)
            .start(probs::Start::AllCuts)
            .fit(&others, &other_cuts)
            .unwrap()
            .baseline
            .library;
        let interior = candidates[held].interior().to_vec();
        let m = trajectories[held].len();
        let data = trajectories[held].data.as_ref();
        let mut terms = Vec::new();
        for mask in 0..1u32 << interior.len() {
            let mut points = vec![0];
            let mut log_prior = 0.0;
            for (bit, &cut) in interior.iter().enumerate() {
                if mask & (1 << bit) != 0 {
                    points.push(cut);
                    log_prior += p_cut.ln();
                } else {
                    log_prior += (1.0 - p_cut).ln();
                }
            }
            points.push(m - 1);
            let mut log_p = log_prior;
            for k in 0..points.len() - 1 {
                let last = k + 2 == points.len();
                log_p += library
                    .segment_log_likelihood(data, points[k], points[k + 1], last)
                    .unwrap();
            }
            terms.push(log_p);
        }
        let max = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let expected = max + terms.iter().map(|v| (v - max).exp()).sum::<f64>().ln();
        let got = result.per_trajectory[held];
        assert!(
            (got - expected).abs() <= 1e-9 * expected.abs().max(1.0),
            "held out {held}: {got} vs {expected}"
        );
    }
    // Candidates that do not fit the trajectories are refused, naming the trajectory.
    let mut wrong = candidates.clone();
    wrong[1] = Cuts::new(10, vec![5]).unwrap();
    let err = probseg_eval::loocv::predictive_loocv_with_progress(
        &params,
        &trajectories,
        &cuts,
        &wrong,
        &mut |_, _| {},
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            probseg_eval::loocv::LoocvError::Segmentation { index: 1, .. }
        ),
        "{err}"
    );
}
