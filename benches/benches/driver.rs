//! ProbS end to end: `Params::fit` on the built-in writing task (27 words, curvature
//! candidates), with the defaults (three starts) and with one start, the cost of the starts.

use criterion::{Criterion, criterion_group, criterion_main};
use probs::{Params, Start, Trajectory};
use segment_graph::Cuts;
use std::hint::black_box;

fn writing() -> (Vec<Trajectory>, Vec<Cuts>) {
    let task = datasets::writing(1);
    let finder = heuristics::Candidates::new(vec!["curvature".parse().expect("valid spec")]);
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

criterion_group!(benches, fit);
criterion_main!(benches);
