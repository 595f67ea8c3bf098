//! Degenerate inputs: typed errors or documented behaviour.

use faer::Mat;
use probseg_mixture::{Error, GMeans, GaussianMixture, Init, KMeans, WeightedEm};

fn two_groups(n: usize) -> Mat<f64> {
    Mat::from_fn(n, 2, |i, j| {
        let base = if i % 2 == 0 { 0.0 } else { 6.0 };
        base + (((i * 31 + j * 17) % 23) as f64 / 23.0 - 0.5)
    })
}

#[test]
fn fewer_points_than_dimensions() {
    // 4 points in 6 dimensions: singular sample covariance.
    let points = Mat::from_fn(4, 6, |i, j| ((i * 7 + j * 3) % 5) as f64);
    let weights = [1.0; 4];
    // Without regularisation: a typed error naming the component.
    let error = WeightedEm::new()
        .regularization(0.0)
        .fit(points.as_ref(), &weights, Init::Labels(vec![0; 4]))
        .unwrap_err();
    assert_eq!(error, Error::NotPositiveDefinite { component: 0 });
    // With it (the default 1e-6): a valid model whose covariance is the rank-deficient sample
    // covariance plus r·I (checked against a direct computation).
    let fit = WeightedEm::new()
        .regularization(1e-3)
        .max_iterations(1)
        .fit(points.as_ref(), &weights, Init::Labels(vec![0; 4]))
        .unwrap();
    let covariance = fit.model.covariance(0);
    for a in 0..6 {
        let mean_a = (0..4).map(|i| points[(i, a)]).sum::<f64>() / 4.0;
        for b in 0..6 {
            let mean_b = (0..4).map(|i| points[(i, b)]).sum::<f64>() / 4.0;
            let direct = (0..4)
                .map(|i| (points[(i, a)] - mean_a) * (points[(i, b)] - mean_b))
                .sum::<f64>()
                / 4.0
                + if a == b { 1e-3 } else { 0.0 };
            assert!((covariance[(a, b)] - direct).abs() < 1e-12);
        }
    }
}

#[test]
fn identical_points() {
    let points = Mat::from_fn(10, 3, |_, j| j as f64 + 0.5);
    let weights = [1.0; 10];
    let error = WeightedEm::new()
        .regularization(0.0)
        .fit(points.as_ref(), &weights, Init::Labels(vec![0; 10]))
        .unwrap_err();
    assert_eq!(error, Error::NotPositiveDefinite { component: 0 });
    let fit = WeightedEm::new()
        .fit(points.as_ref(), &weights, Init::Labels(vec![0; 10]))
        .unwrap();
    // Covariance exactly r·I, mean exactly the point.
    for a in 0..3 {
        assert_eq!(fit.model.mean(0)[a], a as f64 + 0.5);
        for b in 0..3 {
            assert_eq!(
                fit.model.covariance(0)[(a, b)],
                if a == b { 1e-6 } else { 0.0 }
            );
        }
    }
    // G-means does not split identical points.
    let g = GMeans::new().fit(points.as_ref(), None).unwrap();
    assert_eq!(g.centers.nrows(), 1);
    assert!(g.trace.is_empty());
}

#[test]
fn bad_weights() {
    let points = two_groups(20);
    let labels = Init::Labels((0..20).map(|i| i % 2).collect());
    let mut weights = vec![1.0; 20];
    weights[3] = -0.5;
    assert_eq!(
        WeightedEm::new()
            .fit(points.as_ref(), &weights, labels.clone())
            .unwrap_err(),
        Error::InvalidWeight {
            index: 3,
            value: -0.5
        }
    );
    weights[3] = f64::NAN;
    assert!(matches!(
        WeightedEm::new().fit(points.as_ref(), &weights, labels.clone()),
        Err(Error::InvalidWeight { index: 3, .. })
    ));
    assert_eq!(
        WeightedEm::new()
            .fit(points.as_ref(), &[0.0; 20], labels.clone())
            .unwrap_err(),
        Error::ZeroTotalWeight
    );
    assert!(matches!(
        WeightedEm::new().fit(points.as_ref(), &[1.0; 19], labels.clone()),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        GMeans::new().fit(points.as_ref(), Some(&[-1.0; 20])),
        Err(Error::InvalidWeight { index: 0, .. })
    ));
}

#[test]
fn zero_weight_label_is_a_dropped_component() {
    let points = two_groups(20);
    // Component 2 only owns points of weight zero; component 3 owns nothing.
    let mut labels: Vec<usize> = (0..20).map(|i| i % 2).collect();
    labels[4] = 2;
    labels[6] = 2;
    let mut weights = vec![1.0; 20];
    weights[4] = 0.0;
    weights[6] = 0.0;
    labels[0] = 4;
    let fit = WeightedEm::new()
        .fit(points.as_ref(), &weights, Init::Labels(labels))
        .unwrap();
    assert_eq!(fit.dropped, vec![2, 3]);
    assert_eq!(fit.model.k(), 3);
    assert!(
        fit.model
            .weights()
            .iter()
            .all(|w| w.is_finite() && *w > 0.0)
    );
}

#[test]
fn nan_and_shapes() {
    let mut points = two_groups(20);
    points[(7, 1)] = f64::NAN;
    let labels = Init::Labels((0..20).map(|i| i % 2).collect());
    assert_eq!(
        WeightedEm::new()
            .fit(points.as_ref(), &[1.0; 20], labels.clone())
            .unwrap_err(),
        Error::NonFinite {
            what: "points",
            row: 7,
            column: 1
        }
    );
    points[(7, 1)] = f64::INFINITY;
    assert!(matches!(
        GMeans::new().fit(points.as_ref(), None),
        Err(Error::NonFinite {
            row: 7,
            column: 1,
            ..
        })
    ));
    let empty = Mat::<f64>::zeros(0, 2);
    assert!(matches!(
        KMeans::new(1).fit(empty.as_ref(), None),
        Err(Error::Empty { .. })
    ));
    let model =
        GaussianMixture::new(vec![1.0], vec![vec![0.0; 3]], vec![Mat::identity(3, 3)]).unwrap();
    assert!(matches!(
        model.log_density(two_groups(4).as_ref()),
        Err(Error::DimensionMismatch {
            expected: 3,
            found: 2,
            ..
        })
    ));
    assert!(matches!(
        WeightedEm::new().fit(two_groups(4).as_ref(), &[1.0; 4], Init::Model(model)),
        Err(Error::DimensionMismatch { .. })
    ));
    let responsibilities = Mat::from_fn(20, 2, |i, k| if k == 0 { -0.1 } else { i as f64 });
    assert!(matches!(
        WeightedEm::new().fit(
            two_groups(20).as_ref(),
            &[1.0; 20],
            Init::Responsibilities(responsibilities)
        ),
        Err(Error::InvalidResponsibility {
            row: 0,
            component: 0,
            ..
        })
    ));
}

#[test]
fn k_larger_than_n() {
    let points = two_groups(5);
    assert_eq!(
        KMeans::new(6).fit(points.as_ref(), None).unwrap_err(),
        Error::TooManyComponents { k: 6, n: 5 }
    );
    // Only points with positive weight count.
    assert_eq!(
        KMeans::new(3)
            .fit(points.as_ref(), Some(&[1.0, 1.0, 0.0, 0.0, 0.0]))
            .unwrap_err(),
        Error::TooManyComponents { k: 3, n: 2 }
    );
    assert_eq!(
        WeightedEm::new()
            .fit(
                points.as_ref(),
                &[1.0; 5],
                Init::Labels(vec![0, 1, 2, 3, 9])
            )
            .unwrap_err(),
        Error::TooManyComponents { k: 10, n: 5 }
    );
    assert!(matches!(
        GMeans::new().initial_k(6).fit(points.as_ref(), None),
        Err(Error::TooManyComponents { .. })
    ));
}

#[test]
fn invalid_models_and_parameters() {
    let eye = Mat::<f64>::identity(2, 2);
    assert!(matches!(
        GaussianMixture::new(
            vec![0.5, 0.6],
            vec![vec![0.0; 2]; 2],
            vec![eye.clone(), eye.clone()]
        ),
        Err(Error::InvalidMixtureWeights { .. })
    ));
    assert!(matches!(
        GaussianMixture::new(
            vec![1.5, -0.5],
            vec![vec![0.0; 2]; 2],
            vec![eye.clone(), eye.clone()]
        ),
        Err(Error::InvalidMixtureWeights { .. })
    ));
    let singular = Mat::from_fn(2, 2, |_, _| 1.0);
    assert_eq!(
        GaussianMixture::new(vec![1.0], vec![vec![0.0; 2]], vec![singular]).unwrap_err(),
        Error::NotPositiveDefinite { component: 0 }
    );
    let asymmetric = Mat::from_fn(2, 2, |i, j| {
        if i == j {
            2.0
        } else if i > j {
            0.5
        } else {
            0.1
        }
    });
    assert_eq!(
        GaussianMixture::new(vec![1.0], vec![vec![0.0; 2]], vec![asymmetric]).unwrap_err(),
        Error::NotSymmetric { component: 0 }
    );
    let points = two_groups(10);
    let labels = Init::Labels(vec![0; 10]);
    for em in [
        WeightedEm::new().tolerance(-1.0),
        WeightedEm::new().max_iterations(0),
        WeightedEm::new().regularization(f64::NAN),
    ] {
        assert!(matches!(
            em.fit(points.as_ref(), &[1.0; 10], labels.clone()),
            Err(Error::InvalidParameter { .. })
        ));
    }
    assert!(matches!(
        GMeans::new().critical_value(0.0).fit(points.as_ref(), None),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        GMeans::new()
            .initial_k(3)
            .max_k(Some(2))
            .fit(points.as_ref(), None),
        Err(Error::InvalidParameter { .. })
    ));
}

#[test]
fn gmeans_max_k_is_respected() {
    let points = Mat::from_fn(400, 2, |i, j| {
        (((i * 7919 + j * 104729) % 1000) as f64) / 100.0
    });
    let free = GMeans::new().fit(points.as_ref(), None).unwrap();
    assert!(free.centers.nrows() > 2);
    let capped = GMeans::new()
        .max_k(Some(2))
        .fit(points.as_ref(), None)
        .unwrap();
    assert_eq!(capped.centers.nrows(), 2);
}
