//! Construction checks, serde round trips, thread-safety markers.

mod common;

use common::random_promp;
use faer::Mat;
use probseg_promp::{Error, FitOptions, Projector, Promp, RbfBasis, StepMarginals, ViaPoint};

#[test]
fn types_are_send_and_sync() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Promp>();
    assert_send_sync::<Projector>();
    assert_send_sync::<StepMarginals>();
    assert_send_sync::<RbfBasis>();
    assert_send_sync::<probseg_promp::ProjectionOperator>();
    assert_send_sync::<Error>();
}

#[test]
fn construction_validates_everything() {
    let basis = RbfBasis::new(2, 0.5).unwrap();
    let identity = |n: usize| Mat::<f64>::from_fn(n, n, |i, j| if i == j { 1.0 } else { 0.0 });
    let new = |dims, mean: Vec<f64>, cov: Mat<f64>, noise: Vec<f64>| {
        Promp::new(basis.clone(), dims, mean, cov, noise)
    };
    assert!(new(2, vec![0.0; 4], identity(4), vec![0.1, 0.1]).is_ok());
    assert!(matches!(
        new(0, vec![], identity(0), vec![]),
        Err(Error::ZeroDimensions { .. })
    ));
    assert!(matches!(
        new(2, vec![0.0; 3], identity(4), vec![0.1, 0.1]),
        Err(Error::DimensionMismatch { what: "mean", .. })
    ));
    assert!(matches!(
        new(
            2,
            vec![0.0, f64::NAN, 0.0, 0.0],
            identity(4),
            vec![0.1, 0.1]
        ),
        Err(Error::NonFinite { row: 1, .. })
    ));
    assert!(matches!(
        new(2, vec![0.0; 4], identity(3), vec![0.1, 0.1]),
        Err(Error::DimensionMismatch { .. })
    ));
    let mut nan = identity(4);
    nan[(2, 1)] = f64::NAN;
    assert!(matches!(
        new(2, vec![0.0; 4], nan, vec![0.1, 0.1]),
        Err(Error::NonFinite {
            row: 2,
            column: 1,
            ..
        })
    ));
    let mut asymmetric = identity(4);
    asymmetric[(0, 3)] = 0.5;
    assert!(matches!(
        new(2, vec![0.0; 4], asymmetric, vec![0.1, 0.1]),
        Err(Error::NotPositiveDefinite { .. })
    ));
    let mut indefinite = identity(4);
    indefinite[(0, 1)] = 2.0;
    indefinite[(1, 0)] = 2.0;
    assert!(matches!(
        new(2, vec![0.0; 4], indefinite, vec![0.1, 0.1]),
        Err(Error::NotPositiveDefinite { .. })
    ));
    let singular = Mat::<f64>::from_fn(4, 4, |_, _| 1.0);
    assert!(matches!(
        new(2, vec![0.0; 4], singular, vec![0.1, 0.1]),
        Err(Error::NotPositiveDefinite { .. })
    ));
    for value in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            new(2, vec![0.0; 4], identity(4), vec![0.1, value]),
            Err(Error::InvalidNoise { dimension: 1, .. })
        ));
    }
    assert!(matches!(
        new(2, vec![0.0; 4], identity(4), vec![0.1]),
        Err(Error::DimensionMismatch { what: "noise", .. })
    ));
}

#[test]
fn serde_round_trips() {
    let promp = random_promp(51, 3, 4);
    let text = serde_json::to_string(&promp).unwrap();
    let back: Promp = serde_json::from_str(&text).unwrap();
    // serde_json's default float parser may be off by one ulp, so compare to 1e-15 relative.
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-15 * a.abs().max(b.abs());
    assert_eq!((back.basis(), back.dims()), (promp.basis(), promp.dims()));
    assert!(
        back.mean()
            .iter()
            .zip(promp.mean())
            .all(|(a, b)| close(*a, *b))
    );
    assert!(
        back.noise()
            .iter()
            .zip(promp.noise())
            .all(|(a, b)| close(*a, *b))
    );
    let size = promp.mean().len();
    for i in 0..size {
        for j in 0..size {
            assert!(close(back.covariance()[(i, j)], promp.covariance()[(i, j)]));
        }
    }
    let basis = RbfBasis::new(7, 0.25).unwrap();
    let back: RbfBasis = serde_json::from_str(&serde_json::to_string(&basis).unwrap()).unwrap();
    assert_eq!(back, basis);
    assert_eq!(RbfBasis::default(), RbfBasis::new(10, 0.5).unwrap());
    let options = FitOptions::new(2).regularization(0.3);
    let back: FitOptions = serde_json::from_str(&serde_json::to_string(&options).unwrap()).unwrap();
    assert_eq!(back, options);
    let via = ViaPoint::velocity(
        0.2,
        vec![1.0, 2.0],
        Mat::from_fn(2, 2, |i, j| (i + j) as f64),
    );
    let back: ViaPoint = serde_json::from_str(&serde_json::to_string(&via).unwrap()).unwrap();
    assert_eq!(back, via);
    // Deserialization validates.
    assert!(serde_json::from_str::<RbfBasis>(r#"{"count":0,"width":1.0}"#).is_err());
    assert!(serde_json::from_str::<RbfBasis>(r#"{"count":3,"width":-1.0}"#).is_err());
    let not_pd = r#"{"basis":{"count":1,"width":1.0},"dims":1,"mean":[0.0],"covariance":{"rows":1,"cols":1,"data":[-1.0]},"noise":[0.1]}"#;
    assert!(serde_json::from_str::<Promp>(not_pd).is_err());
    let ok = not_pd.replace("[-1.0]", "[1.0]");
    assert!(serde_json::from_str::<Promp>(&ok).is_ok());
    let bad_noise = ok.replace("\"noise\":[0.1]", "\"noise\":[0.0]");
    assert!(serde_json::from_str::<Promp>(&bad_noise).is_err());
}
