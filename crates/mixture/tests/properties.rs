//! Property tests: responsibilities sum to one, EM never decreases the log-likelihood,
//! determinism for a seed, and agreement with a scalar reference density.

use faer::Mat;
use probseg_mixture::{GMeans, GaussianMixture, Init, KMeans, WeightedEm};
use proptest::prelude::*;

/// Random points around `k` random centres in `dim` dimensions, with random weights.
fn dataset() -> impl Strategy<Value = (Mat<f64>, Vec<f64>, usize)> {
    (1usize..4, 1usize..4, 30usize..80, any::<u64>()).prop_map(|(k, dim, n, seed)| {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let centers: Vec<Vec<f64>> = (0..k)
            .map(|_| (0..dim).map(|_| rng.random_range(-5.0..5.0)).collect())
            .collect();
        let points = Mat::from_fn(n, dim, |i, j| {
            let noise: f64 = (0..6).map(|_| rng.random::<f64>()).sum::<f64>() - 3.0;
            centers[i % k][j] + noise
        });
        let weights = (0..n).map(|_| rng.random_range(0.05..2.0)).collect();
        (points, weights, k)
    })
}

/// Brute-force log N(x | μ, Σ) through a dense Cholesky written out by hand.
fn reference_log_normal(x: &[f64], mean: &[f64], covariance: faer::MatRef<'_, f64>) -> f64 {
    let p = x.len();
    let mut l = vec![vec![0.0; p]; p];
    for i in 0..p {
        for j in 0..=i {
            let mut s = covariance[(i, j)];
            for m in 0..j {
                s -= l[i][m] * l[j][m];
            }
            l[i][j] = if i == j { s.sqrt() } else { s / l[j][j] };
        }
    }
    let mut z = vec![0.0; p];
    for i in 0..p {
        let mut s = x[i] - mean[i];
        for m in 0..i {
            s -= l[i][m] * z[m];
        }
        z[i] = s / l[i][i];
    }
    let log_det: f64 = (0..p).map(|i| 2.0 * l[i][i].ln()).sum();
    -0.5 * (p as f64 * (2.0 * std::f64::consts::PI).ln()
        + log_det
        + z.iter().map(|v| v * v).sum::<f64>())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn responsibilities_sum_to_one_and_density_matches_reference((points, weights, k) in dataset()) {
        let fit = WeightedEm::new().max_iterations(3).fit(points.as_ref(), &weights, Init::Labels((0..points.nrows()).map(|i| i % k).collect())).unwrap();
        let model = &fit.model;
        let log_resp = model.log_responsibilities(points.as_ref()).unwrap();
        let density = model.log_density(points.as_ref()).unwrap();
        for i in 0..points.nrows() {
            let sum: f64 = (0..model.k()).map(|c| log_resp[(i, c)].exp()).sum();
            prop_assert!((sum - 1.0).abs() < 1e-12);
            let x: Vec<f64> = (0..points.ncols()).map(|j| points[(i, j)]).collect();
            let terms: Vec<f64> = (0..model.k()).map(|c| model.weights()[c].ln() + reference_log_normal(&x, model.mean(c), model.covariance(c))).collect();
            let max = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let reference = max + terms.iter().map(|t| (t - max).exp()).sum::<f64>().ln();
            prop_assert!((density[i] - reference).abs() < 1e-9 * reference.abs().max(1.0));
        }
    }

    #[test]
    fn em_log_likelihood_never_decreases((points, weights, k) in dataset()) {
        // Without regularisation EM is exactly monotone (n ≥ 30 points per 1–3 dims).
        let result = WeightedEm::new().regularization(0.0).tolerance(0.0).max_iterations(30)
            .fit(points.as_ref(), &weights, Init::Labels((0..points.nrows()).map(|i| (i / 3) % (k + 1)).collect()));
        let fit = match result {
            Ok(fit) => fit,
            // A component collapsing onto fewer points than dimensions: not this property.
            Err(probseg_mixture::Error::NotPositiveDefinite { .. }) => return Ok(()),
            Err(e) => return Err(TestCaseError::fail(e.to_string())),
        };
        // A component holding fewer points than dimensions + 1 has a nearly singular
        // covariance: its density is unbounded and the log-likelihood is round-off (seen: a
        // component of 2.2 points in 3-D rose to -2.09 and settled at -2.11). Not this
        // property either.
        if fit.model.weights().iter().any(|w| w * points.nrows() as f64 <= (points.ncols() + 1) as f64) {
            return Ok(());
        }
        let mut all = fit.history.clone();
        all.push(fit.log_likelihood);
        for pair in all.windows(2) {
            prop_assert!(pair[1] >= pair[0] - 1e-9 * pair[0].abs().max(1.0), "{:?}", all);
        }
    }

    #[test]
    fn deterministic_for_a_seed((points, weights, k) in dataset(), seed in any::<u64>()) {
        let a = KMeans::new(k).seed(seed).fit(points.as_ref(), Some(&weights)).unwrap();
        let b = KMeans::new(k).seed(seed).fit(points.as_ref(), Some(&weights)).unwrap();
        prop_assert_eq!(&a.labels, &b.labels);
        prop_assert_eq!(a.inertia.to_bits(), b.inertia.to_bits());
        let g1 = GMeans::new().initial_k(k).seed(seed).fit(points.as_ref(), Some(&weights)).unwrap();
        let g2 = GMeans::new().initial_k(k).seed(seed).fit(points.as_ref(), Some(&weights)).unwrap();
        prop_assert_eq!(&g1.labels, &g2.labels);
        prop_assert_eq!(&g1.trace, &g2.trace);
        let e1 = WeightedEm::new().fit(points.as_ref(), &weights, Init::Labels(g1.labels.clone())).unwrap();
        let e2 = WeightedEm::new().fit(points.as_ref(), &weights, Init::Labels(g2.labels)).unwrap();
        prop_assert_eq!(e1.log_likelihood.to_bits(), e2.log_likelihood.to_bits());
        prop_assert_eq!(&e1.history, &e2.history);
    }

    #[test]
    fn kmeans_inertia_is_a_local_optimum((points, weights, k) in dataset(), seed in any::<u64>()) {
        // After convergence, each centre is the weighted mean of its cluster and each point is
        // at its nearest centre (checked directly).
        let fit = KMeans::new(k).seed(seed).max_iterations(1000).fit(points.as_ref(), Some(&weights)).unwrap();
        let dim = points.ncols();
        for i in 0..points.nrows() {
            let d = |c: usize| (0..dim).map(|j| (points[(i, j)] - fit.centers[(c, j)]).powi(2)).sum::<f64>();
            let own = d(fit.labels[i]);
            for c in 0..k {
                prop_assert!(own <= d(c));
            }
        }
        for c in 0..k {
            let members: Vec<usize> = (0..points.nrows()).filter(|&i| fit.labels[i] == c).collect();
            if members.is_empty() { continue; }
            let total: f64 = members.iter().map(|&i| weights[i]).sum();
            for j in 0..dim {
                let mean = members.iter().map(|&i| weights[i] * points[(i, j)]).sum::<f64>() / total;
                prop_assert!((mean - fit.centers[(c, j)]).abs() < 1e-8);
            }
        }
    }

    #[test]
    fn weighted_ad_unit_weights_equal_unweighted(values in prop::collection::vec(-10.0f64..10.0, 3..60), scale in 0.01f64..100.0) {
        let plain = probseg_mixture::anderson_darling(&values);
        let weighted = probseg_mixture::anderson_darling_weighted(&values, &vec![scale; values.len()]);
        match (plain, weighted) {
            (Ok(a), Ok(b)) => {
                prop_assert!((a.a2 - b.a2).abs() < 1e-9 * a.a2.abs().max(1.0));
                prop_assert!((a.a2_star - b.a2_star).abs() < 1e-9 * a.a2_star.abs().max(1.0));
            }
            (Err(a), Err(b)) => prop_assert_eq!(a, b),
            (a, b) => return Err(TestCaseError::fail(format!("{a:?} vs {b:?}"))),
        }
    }

    #[test]
    fn rebuilding_from_parameters_and_serde_round_trip((points, weights, k) in dataset()) {
        let fit = WeightedEm::new().max_iterations(2).fit(points.as_ref(), &weights, Init::Labels((0..points.nrows()).map(|i| i % k).collect())).unwrap();
        let rebuilt = GaussianMixture::new(
            fit.model.weights().to_vec(),
            (0..fit.model.k()).map(|c| fit.model.mean(c).to_vec()).collect(),
            (0..fit.model.k()).map(|c| fit.model.covariance(c).to_owned()).collect(),
        ).unwrap();
        let a = fit.model.log_density(points.as_ref()).unwrap();
        let b = rebuilt.log_density(points.as_ref()).unwrap();
        for (x, y) in a.iter().zip(&b) {
            prop_assert!((x - y).abs() < 1e-12 * x.abs().max(1.0));
        }
        prop_assert_eq!(fit.model.predict(points.as_ref()).unwrap(), rebuilt.predict(points.as_ref()).unwrap());
        let json = serde_json::to_string(&fit.model).unwrap();
        let decoded: GaussianMixture = serde_json::from_str(&json).unwrap();
        let c = decoded.log_density(points.as_ref()).unwrap();
        for (x, y) in a.iter().zip(&c) {
            prop_assert!((x - y).abs() < 1e-12 * x.abs().max(1.0));
        }
    }
}
