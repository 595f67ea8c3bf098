//! Benchmarks of the M-step (crate `mixture`): one weighted EM iteration on 100 000 points in
//! 70 dimensions with K = 10, and G-means on 5 000 such points. The peer is
//! `benches/peers/sklearn_gmm.py` (scikit-learn, same kind of data and start, one thread).
use criterion::{Criterion, criterion_group, criterion_main};
use faer::Mat;
use mixture::{GMeans, GaussianMixture, WeightedEm};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use std::hint::black_box;

const DIM: usize = 70;
const K: usize = 10;

/// `n` points around `K` centres (coordinates N(0, 3²)), unit-variance noise, and
/// weights uniform in (0, 1); also returns the centres.
fn data(n: usize, seed: u64) -> (Mat<f64>, Vec<f64>, Vec<Vec<f64>>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let centers: Vec<Vec<f64>> = (0..K)
        .map(|_| {
            (0..DIM)
                .map(|_| {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    3.0 * z
                })
                .collect()
        })
        .collect();
    let labels: Vec<usize> = (0..n).map(|_| rng.random_range(0..K)).collect();
    let mut points = Mat::<f64>::zeros(n, DIM);
    for i in 0..n {
        for j in 0..DIM {
            let noise: f64 = StandardNormal.sample(&mut rng);
            points[(i, j)] = centers[labels[i]][j] + noise;
        }
    }
    let weights = (0..n).map(|_| rng.random_range(0.0..1.0)).collect();
    (points, weights, centers)
}

fn em_iteration(c: &mut Criterion) {
    let (points, weights, centers) = data(100_000, 7);
    // Start: the true centres shifted by 0.5, identity covariances, equal weights.
    let means = centers
        .iter()
        .map(|m| m.iter().map(|v| v + 0.5).collect())
        .collect();
    let start = GaussianMixture::new(
        vec![1.0 / K as f64; K],
        means,
        vec![Mat::identity(DIM, DIM); K],
    )
    .expect("valid start");
    let em = WeightedEm::new();
    let mut group = c.benchmark_group("mixture");
    group.sample_size(10);
    group.bench_function("em_iteration_n100000_p70_k10", |b| {
        b.iter(|| black_box(em.step(points.as_ref(), &weights, &start).expect("step")))
    });
    let (small, small_weights, _) = data(5_000, 11);
    group.bench_function("gmeans_n5000_p70", |b| {
        b.iter(|| {
            black_box(
                GMeans::new()
                    .fit(small.as_ref(), Some(&small_weights))
                    .expect("gmeans"),
            )
        })
    });
    group.finish();
}

criterion_group!(benches, em_iteration);
criterion_main!(benches);
