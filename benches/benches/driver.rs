//! ProbS end to end: `Params::fit` on the built-in writing task (27 words, curvature
//! candidates), with the defaults (three starts) and with one start, the cost of the starts;
//! and with the defaults on the built-in table-tennis task (its waits' edges as candidates),
//! where the per-step marginals of long segments in 7 dimensions dominate.

use criterion::{Criterion, criterion_group, criterion_main};
use probs::{Params, Start, Trajectory};
use segment_graph::Cuts;
use std::hint::black_box;

fn writing() -> (Vec<Trajectory>, Vec<Cuts>) {
    task(datasets::writing(1), "curvature")
}

/// The demonstrations of `task` and their candidate cuts by the heuristic `spec`.
fn task(task: datasets::Task, spec: &str) -> (Vec<Trajectory>, Vec<Cuts>) {
    let finder = heuristics::Candidates::new(vec![spec.parse().expect("valid spec")]);
    let mut trajectories = Vec::new();
    let mut cuts = Vec::new();
    for demo in &task.demonstrations {
        let t = demo.trajectory.clone();
        cuts.push(finder.find(t.data.as_ref(), t.dt).expect("candidates"));
        trajectories.push(t);
    }
    (trajectories, cuts)
}

fn fit(c: &mut Criterion) {
    let (trajectories, cuts) = writing();
    let mut group = c.benchmark_group("fit_writing_27_words");
    group.sample_size(10);
    group.bench_function("defaults_three_starts", |b| {
        b.iter(|| black_box(Params::default().fit(&trajectories, &cuts).expect("fit")));
    });
    group.bench_function("random_segmentation_start_only", |b| {
        let params = Params::default().start(Start::RandomSegmentation);
        b.iter(|| black_box(params.fit(&trajectories, &cuts).expect("fit")));
    });
    group.finish();
}

fn fit_table_tennis(c: &mut Criterion) {
    let (trajectories, cuts) = task(
        datasets::table_tennis(1),
        "low-velocity:threshold=0.03,at=edges",
    );
    let mut group = c.benchmark_group("fit_table_tennis");
    group.sample_size(10);
    group.bench_function("defaults", |b| {
        b.iter(|| black_box(Params::default().fit(&trajectories, &cuts).expect("fit")));
    });
    group.finish();
}

criterion_group!(benches, fit, fit_table_tennis);
criterion_main!(benches);
