//! Times one weighted EM iteration (100 000 points, 70 dims, K = 10) and G-means on 5 000
//! such points, with the same data and start as `benches/benches/mixture.rs`. A fallback for
//! when the workspace's bench crate does not build:
//! `cargo run --release -p probs-mixture --example em_timing`.
use std::time::Instant;

use faer::Mat;
use mixture::{GMeans, GaussianMixture, WeightedEm};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

const DIM: usize = 70;
const K: usize = 10;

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

fn main() -> mixture::Result<()> {
    let (points, weights, centers) = data(100_000, 7);
    let means = centers
        .iter()
        .map(|m| m.iter().map(|v| v + 0.5).collect())
        .collect();
    let start = GaussianMixture::new(
        vec![1.0 / K as f64; K],
        means,
        vec![Mat::identity(DIM, DIM); K],
    )?;
    let em = WeightedEm::new();
    let mut times = Vec::new();
    for _ in 0..5 {
        let t = Instant::now();
        let step = em.step(points.as_ref(), &weights, &start)?;
        times.push(t.elapsed().as_secs_f64());
        assert_eq!(step.model.k(), K);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "one EM iteration n=100000 p=70 K=10: best {:.1} ms, median {:.1} ms",
        times[0] * 1e3,
        times[2] * 1e3
    );
    let (small, small_weights, _) = data(5_000, 11);
    let t = Instant::now();
    let fit = GMeans::new().fit(small.as_ref(), Some(&small_weights))?;
    println!(
        "G-means n=5000 p=70: {:.1} ms, K = {}",
        t.elapsed().as_secs_f64() * 1e3,
        fit.centers.nrows()
    );
    Ok(())
}
