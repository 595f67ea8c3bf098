//! Semi-Markov E-step against the paper's: forward–backward over (cut point, label)
//! (`semi_markov::posterior`: log Z, (segment, label) marginals, expected transitions) and
//! its Viterbi, for K = 1, 4, 8 labels, next to the paper's `posterior` on the same graph —
//! 60 candidate cuts, all 1 891 segments (issue 18's speed goal: at most K times the
//! paper's E-step). The same with a maximum span L = 20 on 1 000 candidates.
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use segment_graph::{CutPrior, Cuts, SegmentGraph, Transitions, posterior, semi_markov};
use std::hint::black_box;

/// A graph with `n` candidate cuts every 5 samples and seeded log-factors: prior (p_c = 0.1)
/// plus a likelihood of about −50 per scored sample with noise, one per (segment, label).
fn setup(n: usize, max_span: Option<usize>, labels: usize) -> (SegmentGraph, Vec<f64>) {
    let cuts = Cuts::new(5 * (n + 1) + 1, (1..=n).map(|k| 5 * k).collect()).unwrap();
    let graph = SegmentGraph::new(cuts, max_span).unwrap();
    let prior = CutPrior::new(0.1).unwrap();
    let mut rng = StdRng::seed_from_u64(42);
    let mut log_scores = Vec::with_capacity(graph.len() * labels);
    for &s in graph.segments() {
        let rows = graph.scored_rows(s).len() as f64;
        for _ in 0..labels {
            log_scores.push(prior.log_prior(s) - 50.0 * rows - 10.0 * rng.random::<f64>());
        }
    }
    (graph, log_scores)
}

/// Seeded log-transitions in `[−3, 0]`.
fn transitions(labels: usize) -> Transitions {
    let mut rng = StdRng::seed_from_u64(7);
    let table = (0..(labels + 1) * (labels + 1))
        .map(|_| -3.0 * rng.random::<f64>())
        .collect();
    Transitions::new(labels, table).unwrap()
}

fn e_step(c: &mut Criterion) {
    for (name, n, max_span) in [("N=60", 60, None), ("N=1000,L=20", 1000, Some(20))] {
        let mut group = c.benchmark_group(format!("semi_markov/{name}"));
        let (graph, log_factors) = setup(n, max_span, 1);
        group.throughput(Throughput::Elements(graph.len() as u64));
        group.bench_function("paper_posterior", |b| {
            b.iter(|| posterior(black_box(&graph), black_box(&log_factors)).unwrap())
        });
        for labels in [1, 4, 8] {
            let (graph, log_scores) = setup(n, max_span, labels);
            let transitions = transitions(labels);
            group.bench_with_input(BenchmarkId::new("posterior", labels), &(), |b, _| {
                b.iter(|| {
                    semi_markov::posterior(
                        black_box(&graph),
                        black_box(&log_scores),
                        black_box(&transitions),
                    )
                    .unwrap()
                })
            });
            group.bench_with_input(BenchmarkId::new("most_probable", labels), &(), |b, _| {
                b.iter(|| {
                    semi_markov::most_probable(
                        black_box(&graph),
                        black_box(&log_scores),
                        black_box(&transitions),
                    )
                    .unwrap()
                })
            });
        }
        group.finish();
    }
}

criterion_group!(benches, e_step);
criterion_main!(benches);
