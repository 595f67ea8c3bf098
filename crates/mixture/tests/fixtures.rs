//! Tests against the reference values of `/work/shared/fixtures` (copied into `tests/data`).

mod common;

use common::{read_matrix, read_vector};
use faer::Mat;
use probseg_mixture::{
    GMeans, GaussianMixture, Init, WeightedEm, anderson_darling, anderson_darling_weighted,
};

#[test]
fn anderson_darling_matches_scipy() {
    // ad_check.py: A² (ddof = 1, equals scipy.stats.anderson(x).statistic) and A*².
    let cases = [
        ("ad_1to10.csv", 0.141109247860, 0.162275635039),
        ("ad_normal20.csv", 0.386494218874, 0.439637173969),
        ("ad_bimodal100.csv", 5.084916683366, 5.275601058992),
    ];
    for (file, a2, a2_star) in cases {
        let sample = read_vector(file);
        let result = anderson_darling(&sample).unwrap();
        assert_eq!(result.n, sample.len());
        assert!(
            (result.a2 - a2).abs() < 1e-9,
            "{file}: {} vs {a2}",
            result.a2
        );
        assert!(
            (result.a2_star - a2_star).abs() < 1e-9,
            "{file}: {} vs {a2_star}",
            result.a2_star
        );
        // The weighted statistic with unit weights is the same number.
        let weighted = anderson_darling_weighted(&sample, &vec![1.0; sample.len()]).unwrap();
        assert!(
            (weighted.a2 - a2).abs() < 1e-9,
            "{file} weighted: {}",
            weighted.a2
        );
        assert!((weighted.a2_star - a2_star).abs() < 1e-9);
    }
}

fn sorted_centers(centers: &Mat<f64>) -> Vec<Vec<f64>> {
    let mut rows: Vec<Vec<f64>> = (0..centers.nrows())
        .map(|i| (0..centers.ncols()).map(|j| centers[(i, j)]).collect())
        .collect();
    rows.sort_by(|a, b| a[0].total_cmp(&b[0]));
    rows
}

#[test]
fn gmeans_blobs3_matches_reference_run() {
    let points = read_matrix("blobs3.csv");
    let fit = GMeans::new().fit(points.as_ref(), None).unwrap();
    // run_gmeans.out: K = 3, centres (rounded to 6 decimals by the script).
    let expected = [
        [0.003992, 0.001329],
        [4.049273, 6.849634],
        [7.96427, -0.02532],
    ];
    let centers = sorted_centers(&fit.centers);
    assert_eq!(centers.len(), 3);
    for (c, e) in centers.iter().zip(&expected) {
        for j in 0..2 {
            assert!((c[j] - e[j]).abs() <= 5e-7 + 1e-12, "{c:?} vs {e:?}");
        }
    }
    let mut sizes = [0usize; 3];
    fit.labels.iter().for_each(|&l| sizes[l] += 1);
    assert_eq!(sizes, [100, 100, 100]);
    // The A*² trace, in the reference's order (rounded to 6 decimals).
    let trace: Vec<(usize, f64, bool)> = fit
        .trace
        .iter()
        .map(|t| (t.cluster_size, t.a2_star, t.split))
        .collect();
    let expected_trace = [
        (300, 29.264639, true),
        (200, 16.727511, true),
        (100, 0.340802, false),
        (100, 0.664392, false),
        (100, 0.345043, false),
        (100, 0.340802, false),
    ];
    assert_eq!(trace.len(), expected_trace.len(), "{trace:?}");
    for (t, e) in trace.iter().zip(&expected_trace) {
        assert_eq!(t.0, e.0, "{trace:?}");
        assert!((t.1 - e.1).abs() <= 5e-7 + 1e-12, "{trace:?}");
        assert_eq!(t.2, e.2);
    }
    assert_eq!(fit.rounds, 3);
}

#[test]
fn gmeans_blobs_overlap4_and_uniform400() {
    // run_gmeans2.out: reference HE2003 at 1.8692: K = 4 (sizes 150/153/147/150) and
    // K = 4 (98/99/113/90); at 1.0348: K = 5 and K = 10.
    for (file, k, sizes, k_loose) in [
        ("blobs_overlap4.csv", 4, [147, 150, 150, 153], 5),
        ("uniform400.csv", 4, [90, 98, 99, 113], 10),
    ] {
        let points = read_matrix(file);
        let fit = GMeans::new()
            .min_cluster_size(2)
            .fit(points.as_ref(), None)
            .unwrap();
        assert_eq!(fit.centers.nrows(), k, "{file}");
        let mut counts = vec![0usize; k];
        fit.labels.iter().for_each(|&l| counts[l] += 1);
        counts.sort_unstable();
        assert_eq!(counts, sizes, "{file}");
        let loose = GMeans::new()
            .min_cluster_size(2)
            .critical_value(1.0348)
            .fit(points.as_ref(), None)
            .unwrap();
        assert_eq!(loose.centers.nrows(), k_loose, "{file} at 1.0348");
    }
}

#[test]
fn gmeans_split_starts_find_the_lower_inertia_split() {
    // split_starts.py (scikit-learn's KMeans, scipy): Lloyd from the principal-component start
    // ends at a split of 61 / 84 points, inertia 2500.566862, A*² 1.134616 (no split at
    // 1.8692); the best of 20 k-means++ starts at 25 / 120, inertia 2263.723359, A*² 27.584103.
    let points = read_matrix("split_starts.csv");
    let hamerly = GMeans::new()
        .max_k(Some(2))
        .fit(points.as_ref(), None)
        .unwrap();
    assert_eq!(hamerly.trace.len(), 1);
    assert!(
        (hamerly.trace[0].a2_star - 1.134616).abs() < 1e-5,
        "{:?}",
        hamerly.trace
    );
    assert!(!hamerly.trace[0].split);
    assert_eq!(hamerly.centers.nrows(), 1);
    let best = GMeans::new()
        .max_k(Some(2))
        .split_starts(10)
        .fit(points.as_ref(), None)
        .unwrap();
    assert!(
        (best.trace[0].a2_star - 27.584103).abs() < 1e-5,
        "{:?}",
        best.trace
    );
    assert!(best.trace[0].split);
    let mut sizes = [0usize; 2];
    best.labels.iter().for_each(|&l| sizes[l] += 1);
    sizes.sort_unstable();
    assert_eq!(sizes, [25, 120]);
    // Another seed draws other starts and finds the same best split; with sample weights
    // (all 2) the same partition too.
    for (seed, weights) in [(5, None), (0, Some(vec![2.0; points.nrows()]))] {
        let again = GMeans::new()
            .max_k(Some(2))
            .split_starts(10)
            .seed(seed)
            .fit(points.as_ref(), weights.as_deref())
            .unwrap();
        assert!(again.trace[0].split);
        let same = again.labels.iter().zip(&best.labels).all(|(a, b)| a == b)
            || again.labels.iter().zip(&best.labels).all(|(a, b)| a != b);
        assert!(same, "seed {seed}");
    }
}

fn wem_start() -> GaussianMixture {
    GaussianMixture::new(
        vec![0.5, 0.5],
        vec![vec![0.5, 0.5], vec![3.0, 0.0]],
        vec![Mat::identity(2, 2), Mat::identity(2, 2)],
    )
    .unwrap()
}

fn assert_reference_model(model: &GaussianMixture, tolerance: f64) {
    // check_dup.py (tol = 1e-10), equal to scikit-learn on repeated rows; printed to 8 decimals.
    let weights = [0.58653645, 0.41346355];
    let means = [[-0.0507883, -0.09290979], [4.08416097, 1.34549421]];
    let covariances = [
        [[1.13709448, -0.06736592], [-0.06736592, 1.24056974]],
        [[0.23945276, -0.01078861], [-0.01078861, 1.75831908]],
    ];
    assert_eq!(model.k(), 2);
    for k in 0..2 {
        assert!(
            (model.weights()[k] - weights[k]).abs() < tolerance,
            "weight {k}: {}",
            model.weights()[k]
        );
        for a in 0..2 {
            assert!(
                (model.mean(k)[a] - means[k][a]).abs() < tolerance,
                "mean {k}: {:?}",
                model.mean(k)
            );
            for b in 0..2 {
                let value = model.covariance(k)[(a, b)];
                assert!(
                    (value - covariances[k][a][b]).abs() < tolerance,
                    "cov {k} ({a},{b}): {value}"
                );
            }
        }
    }
}

#[test]
fn weighted_em_matches_reference_at_tol_1e10() {
    let points = read_matrix("wem_X.csv");
    let weights = read_vector("wem_w.csv");
    let fit = WeightedEm::new()
        .tolerance(1e-10)
        .max_iterations(1000)
        .regularization(1e-6)
        .fit(points.as_ref(), &weights, Init::Model(wem_start()))
        .unwrap();
    assert!(fit.converged);
    assert_eq!(fit.iterations, 9);
    // The reference prints parameters to 8 decimals: compare to half a unit of the last digit.
    assert_reference_model(&fit.model, 5e-9 + 1e-12);
    // lb of the reference (the E-step of the last iteration) and of the returned model.
    assert!((fit.history.last().unwrap() - (-3.4328637041)).abs() < 1e-8);
    assert!((fit.log_likelihood - (-3.4328637041)).abs() < 1e-8);
    assert!(fit.dropped.is_empty());
    // The reported log-likelihood is the weighted mean of log_density of the model.
    let density = fit.model.log_density(points.as_ref()).unwrap();
    let total: f64 = weights.iter().sum();
    let mean: f64 = density
        .iter()
        .zip(&weights)
        .map(|(d, w)| d * w)
        .sum::<f64>()
        / total;
    assert!((mean - fit.log_likelihood).abs() < 1e-13);
}

#[test]
fn weighted_em_matches_reference_at_tol_1e3() {
    let points = read_matrix("wem_X.csv");
    let weights = read_vector("wem_w.csv");
    let fit = WeightedEm::new()
        .tolerance(1e-3)
        .max_iterations(1000)
        .fit(points.as_ref(), &weights, Init::Model(wem_start()))
        .unwrap();
    assert!(fit.converged);
    assert_eq!(fit.iterations, 6);
    // The reference's lb is that of the model entering the last iteration.
    assert!(
        (fit.history.last().unwrap() - (-3.4328637223)).abs() < 1e-8,
        "{:?}",
        fit.history
    );
    assert!(fit.log_likelihood >= *fit.history.last().unwrap());
    // Only the iteration count and lb are listed for this run; its model is 6 iterations
    // from the tol 1e-10 one, so it agrees only loosely.
    assert_reference_model(&fit.model, 1e-4);
}

#[test]
fn weighted_em_equals_unweighted_em_on_repeated_rows() {
    let points = read_matrix("wem_X.csv");
    let weights = read_vector("wem_w.csv");
    let mut rows = Vec::new();
    for (i, &w) in weights.iter().enumerate() {
        for _ in 0..(w as usize) {
            rows.push(i);
        }
    }
    let repeated = Mat::from_fn(rows.len(), 2, |i, j| points[(rows[i], j)]);
    let em = WeightedEm::new().tolerance(1e-10).max_iterations(1000);
    let weighted = em
        .fit(points.as_ref(), &weights, Init::Model(wem_start()))
        .unwrap();
    let plain = em
        .fit(
            repeated.as_ref(),
            &vec![1.0; rows.len()],
            Init::Model(wem_start()),
        )
        .unwrap();
    assert_eq!(weighted.iterations, plain.iterations);
    assert!((weighted.log_likelihood - plain.log_likelihood).abs() < 1e-12);
    for k in 0..2 {
        assert!((weighted.model.weights()[k] - plain.model.weights()[k]).abs() < 1e-12);
        for a in 0..2 {
            assert!((weighted.model.mean(k)[a] - plain.model.mean(k)[a]).abs() < 1e-12);
            for b in 0..2 {
                assert!(
                    (weighted.model.covariance(k)[(a, b)] - plain.model.covariance(k)[(a, b)])
                        .abs()
                        < 1e-12
                );
            }
        }
    }
    // Zero weights are ignored: appending zero-weight junk rows changes nothing.
    let extended = Mat::from_fn(points.nrows() + 3, 2, |i, j| {
        if i < points.nrows() {
            points[(i, j)]
        } else {
            1e3 * (i + j) as f64
        }
    });
    let mut extended_weights = weights.clone();
    extended_weights.extend([0.0; 3]);
    let with_zeros = em
        .fit(
            extended.as_ref(),
            &extended_weights,
            Init::Model(wem_start()),
        )
        .unwrap();
    assert_eq!(with_zeros.iterations, weighted.iterations);
    assert!((with_zeros.log_likelihood - weighted.log_likelihood).abs() < 1e-14);
}
