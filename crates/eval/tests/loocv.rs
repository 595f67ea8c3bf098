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
}
