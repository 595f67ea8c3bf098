//! E-step benchmarks: posterior α (forward–backward, Eqs. 12–18) and the most probable
//! segmentation (Viterbi) for N = 11 candidate cuts (the paper's letters, all 78 segments),
//! N = 100 (all 5 151 segments) and N = 10 000 with a maximum span L = 20 (210 021 segments).
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use segment_graph::{CutPrior, Cuts, SegmentGraph, most_probable, posterior, sample};
use std::hint::black_box;

/// A graph with `n` candidate cuts every 5 samples and seeded log-factors: prior (p_c = 0.1)
/// plus a likelihood of about −50 per scored sample with noise.
fn setup(n: usize, max_span: Option<usize>) -> (SegmentGraph, Vec<f64>) {
    let cuts = Cuts::new(5 * (n + 1) + 1, (1..=n).map(|k| 5 * k).collect()).unwrap();
    let graph = SegmentGraph::new(cuts, max_span).unwrap();
    let prior = CutPrior::new(0.1).unwrap();
    let mut rng = StdRng::seed_from_u64(42);
    let log_factors = graph
        .segments()
        .iter()
        .map(|&s| {
            let rows = graph.scored_rows(s).len() as f64;
            prior.log_prior(s) - 50.0 * rows - 10.0 * rng.random::<f64>()
        })
        .collect();
    (graph, log_factors)
}

fn e_step(c: &mut Criterion) {
    let cases = [
        ("N=11", 11, None),
        ("N=100", 100, None),
        ("N=10000,L=20", 10_000, Some(20)),
    ];
    let mut group = c.benchmark_group("segment_graph");
    for (name, n, max_span) in cases {
        let (graph, log_factors) = setup(n, max_span);
        group.throughput(Throughput::Elements(graph.len() as u64));
        group.bench_with_input(BenchmarkId::new("posterior", name), &(), |b, _| {
            b.iter(|| posterior(black_box(&graph), black_box(&log_factors)).unwrap())
        });
        group.bench_with_input(BenchmarkId::new("most_probable", name), &(), |b, _| {
            b.iter(|| most_probable(black_box(&graph), black_box(&log_factors)).unwrap())
        });
        let mut rng = StdRng::seed_from_u64(7);
        group.bench_with_input(BenchmarkId::new("sample", name), &(), |b, _| {
            b.iter(|| sample(black_box(&graph), black_box(&log_factors), &mut rng).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, e_step);
criterion_main!(benches);
