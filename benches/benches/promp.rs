//! ProMP hot paths: projecting one 7-DoF, 60-sample segment with 10 basis functions per DoF
//! (Eq. 1), and its log-likelihood under a library of 10 primitives, per step (the paper) and
//! under the fine-shape likelihood (`probs::FineShapeModel`).
//!
//! The peer is `movement_primitives`' `ProMP.weights`, which builds the dense block-diagonal Φ
//! and a pseudo-inverse on every call (`benches/peers/run.py`; its time is in `BENCHMARKS.md`).
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use faer::Mat;
use promp::{
    FitOptions, ProjectionOperator, Projector, Promp, RbfBasis, StepFeatures, feature_matrix,
};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

const DIMS: usize = 7;
const STEPS: usize = 60;
const BASIS: usize = 10;
const PRIMITIVES: usize = 10;

fn segment(rng: &mut StdRng) -> Mat<f64> {
    let phases: Vec<f64> = (0..DIMS).map(|_| StandardNormal.sample(rng)).collect();
    Mat::from_fn(STEPS, DIMS, |t, d| {
        let z = t as f64 / (STEPS - 1) as f64;
        let noise: f64 = StandardNormal.sample(rng);
        (std::f64::consts::TAU * z + phases[d]).sin() + 0.01 * noise
    })
}

fn library(rng: &mut StdRng, projector: &Projector) -> Vec<Promp> {
    (0..PRIMITIVES)
        .map(|_| {
            let samples: Vec<Vec<f64>> = (0..20)
                .map(|_| projector.project(segment(rng).as_ref()).unwrap())
                .collect();
            let weights = Mat::from_fn(samples.len(), DIMS * BASIS, |i, k| samples[i][k]);
            let options = FitOptions::new(DIMS)
                .regularization(1e-3)
                .noise(vec![1e-3; DIMS]);
            Promp::fit(
                projector.basis().clone(),
                DIMS,
                weights.as_ref(),
                &[1.0; 20],
                &options,
            )
            .unwrap()
        })
        .collect()
}

fn projection(c: &mut Criterion) {
    let mut rng = StdRng::seed_from_u64(1);
    let basis = RbfBasis::new(BASIS, 0.5).unwrap();
    let projector = Projector::new(basis.clone(), 1e-6).unwrap();
    let segment = segment(&mut rng);
    let operator = projector.operator(STEPS).unwrap();
    let mut out = vec![0.0; DIMS * BASIS];
    let mut group = c.benchmark_group("promp_projection_7dof_60x10");
    group.bench_function("operator_cached", |b| {
        b.iter(|| {
            operator.project_into(black_box(segment.as_ref()), &mut out);
            black_box(&out);
        })
    });
    group.bench_function("projector_project_cached", |b| {
        b.iter(|| black_box(projector.project(black_box(segment.as_ref())).unwrap()))
    });
    group.bench_function("including_operator_construction", |b| {
        b.iter(|| {
            let operator = ProjectionOperator::new(&basis, STEPS, 1e-6).unwrap();
            operator.project_into(black_box(segment.as_ref()), &mut out);
            black_box(&out);
        })
    });
    group.finish();
}

fn likelihood(c: &mut Criterion) {
    let mut rng = StdRng::seed_from_u64(2);
    let projector = Projector::new(RbfBasis::new(BASIS, 0.5).unwrap(), 1e-6).unwrap();
    let primitives = library(&mut rng, &projector);
    let segment = segment(&mut rng);
    let marginals: Vec<_> = primitives
        .iter()
        .map(|p| p.marginals(STEPS).unwrap())
        .collect();
    let mut group = c.benchmark_group("promp_log_likelihood_7dof_60_under_10_primitives");
    group.bench_function("marginals_cached", |b| {
        b.iter(|| {
            let total: f64 = marginals
                .iter()
                .map(|m| m.log_likelihood(black_box(segment.as_ref()), 0..STEPS))
                .sum();
            black_box(total)
        })
    });
    group.bench_function("including_marginals", |b| {
        b.iter(|| {
            let total: f64 = primitives
                .iter()
                .map(|p| {
                    p.marginals(STEPS)
                        .unwrap()
                        .log_likelihood(black_box(segment.as_ref()), 0..STEPS)
                })
                .sum();
            black_box(total)
        })
    });
    group.finish();
}

/// A primitive fitted to 20 noisy sine segments of `steps × dims`, `basis` functions per DoF.
fn fitted_primitive(rng: &mut StdRng, dims: usize, basis: usize, steps: usize) -> Promp {
    let projector = Projector::new(RbfBasis::new(basis, 0.5).unwrap(), 1e-6).unwrap();
    let samples: Vec<Vec<f64>> = (0..20)
        .map(|_| {
            let phases: Vec<f64> = (0..dims).map(|_| StandardNormal.sample(rng)).collect();
            let segment = Mat::from_fn(steps, dims, |t, d| {
                let z = t as f64 / (steps - 1) as f64;
                let noise: f64 = StandardNormal.sample(rng);
                (std::f64::consts::TAU * z + phases[d]).sin() + 0.01 * noise
            });
            projector.project(segment.as_ref()).unwrap()
        })
        .collect();
    let weights = Mat::from_fn(samples.len(), dims * basis, |i, k| samples[i][k]);
    let options = FitOptions::new(dims)
        .regularization(1e-3)
        .noise(vec![1e-3; dims]);
    Promp::fit(
        projector.basis().clone(),
        dims,
        weights.as_ref(),
        &[1.0; 20],
        &options,
    )
    .unwrap()
}

/// `Promp::marginals(n)` alone (feature matrix, means, step covariances, Cholesky factors), at
/// the handwriting shape of the ProbS E-step (D = 2, B = 8, n = 700) and the 7-DoF shape
/// (D = 7, B = 10, n = 60).
fn marginals(c: &mut Criterion) {
    let mut rng = StdRng::seed_from_u64(3);
    let mut group = c.benchmark_group("promp_marginals");
    for (dims, basis, steps) in [(2, 8, 700), (7, 10, 60)] {
        let primitive = fitted_primitive(&mut rng, dims, basis, steps);
        group.bench_function(format!("d{dims}_b{basis}_n{steps}"), |b| {
            b.iter(|| black_box(primitive.marginals(black_box(steps)).unwrap()))
        });
        // The E-step's path: one set of features per length, shared by all primitives (the
        // basis' own features, 2B − 1 products).
        let own = StepFeatures::new(primitive.basis(), steps).unwrap();
        group.bench_function(format!("d{dims}_b{basis}_n{steps}_shared_features"), |b| {
            b.iter(|| black_box(primitive.marginals_at(black_box(&own)).unwrap()))
        });
        // Any features: all B(B+1)/2 products.
        let features = feature_matrix(primitive.basis(), steps).unwrap();
        group.bench_function(format!("d{dims}_b{basis}_n{steps}_any_features"), |b| {
            b.iter(|| {
                black_box(
                    primitive
                        .marginals_with_features(black_box(features.as_ref()))
                        .unwrap(),
                )
            })
        });
    }
    group.finish();
}

/// The fine-shape likelihood of the same segment under the same 10 primitives: what an E-step
/// pays per segment (its statistics are computed once per run and `‖Mη‖²` once per geometry,
/// so only `FineShapeModel::log_densities_given`), with the statistics (what applying a
/// library pays, the geometry of the length cached), and without the geometry's energies
/// cached. Compare with `marginals_cached` above.
fn fine_shape(c: &mut Criterion) {
    let mut rng = StdRng::seed_from_u64(2);
    let basis = RbfBasis::new(BASIS, 0.5).unwrap();
    let projector = Projector::new(basis.clone(), 1e-6).unwrap();
    let primitives = library(&mut rng, &projector);
    let segment = segment(&mut rng);
    let fine_basis = RbfBasis::new(
        promp::fine::DEFAULT_FINE_COUNT,
        promp::fine::DEFAULT_FINE_WIDTH,
    )
    .unwrap();
    let bf = fine_basis.count();
    let model = probs::FineShapeModel {
        basis: fine_basis,
        parts: (0..PRIMITIVES)
            .map(|_| promp::fine::FinePart {
                eta: (0..DIMS * bf)
                    .map(|_| {
                        let x: f64 = StandardNormal.sample(&mut rng);
                        0.01 * x
                    })
                    .collect(),
                beta: vec![0.1; DIMS],
                a2: vec![1e-4; DIMS],
            })
            .collect(),
        noise: vec![1e-3; DIMS],
    };
    let geometry = model.geometry(&basis, STEPS, 0..STEPS);
    let stats = geometry.stats(DIMS, |i, d| segment[(i, d)]);
    let energies = model.mean_energies(&geometry);
    let mut out = vec![0.0; PRIMITIVES];
    let mut group = c.benchmark_group("fine_shape_log_likelihood_7dof_60_under_10_primitives");
    group.bench_function("statistics_cached", |b| {
        b.iter(|| {
            model
                .log_densities_given(
                    &primitives,
                    black_box(&stats),
                    &geometry,
                    &energies,
                    &mut out,
                )
                .unwrap();
            black_box(&out);
        })
    });
    group.bench_function("including_statistics", |b| {
        b.iter(|| {
            let stats = geometry.stats(DIMS, |i, d| black_box(&segment)[(i, d)]);
            model
                .log_densities_given(&primitives, &stats, &geometry, &energies, &mut out)
                .unwrap();
            black_box(&out);
        })
    });
    group.bench_function("statistics_cached_energies_not", |b| {
        b.iter(|| {
            model
                .log_densities(&primitives, black_box(&stats), &geometry, &mut out)
                .unwrap();
            black_box(&out);
        })
    });
    group.finish();
}

/// What the fine-shape E-step computes per primitive for every segment and per geometry, the
/// two ways: the coarse terms `log N(ŵ | μ_k, Σ_k)` of 512 segments' weights under one of the
/// 10 primitives, one vector solve per segment (`Promp::weight_log_density`) against one
/// triangular solve with 512 right-hand sides (`Promp::weight_log_densities`); and `‖M η‖²` of
/// the 10 primitives' fine parts in one geometry, one quadratic form per primitive and
/// dimension (`FinePart::mean_energies`) against one matrix product
/// (`FinePart::mean_energies_of`).
fn fine_shape_batched(c: &mut Criterion) {
    const SEGMENTS: usize = 512;
    let mut rng = StdRng::seed_from_u64(4);
    let basis = RbfBasis::new(BASIS, 0.5).unwrap();
    let projector = Projector::new(basis.clone(), 1e-6).unwrap();
    let primitives = library(&mut rng, &projector);
    let size = primitives[0].mean().len();
    let weights = Mat::from_fn(size, SEGMENTS, |i, _| {
        let x: f64 = StandardNormal.sample(&mut rng);
        primitives[0].mean()[i] + 0.1 * x
    });
    let columns: Vec<Vec<f64>> = (0..SEGMENTS)
        .map(|j| (0..size).map(|i| weights[(i, j)]).collect())
        .collect();
    let mut group = c.benchmark_group("fine_shape_coarse_terms_7dof_512_segments");
    group.bench_function("one_solve_per_segment", |b| {
        b.iter(|| {
            let values: Vec<f64> = columns
                .iter()
                .map(|w| primitives[0].weight_log_density(black_box(w)).unwrap())
                .collect();
            black_box(values);
        })
    });
    group.bench_function("one_solve_for_all", |b| {
        b.iter(|| {
            black_box(
                primitives[0]
                    .weight_log_densities(black_box(weights.as_ref()))
                    .unwrap(),
            );
        })
    });
    group.finish();

    let fine_basis = RbfBasis::new(
        promp::fine::DEFAULT_FINE_COUNT,
        promp::fine::DEFAULT_FINE_WIDTH,
    )
    .unwrap();
    let bf = fine_basis.count();
    let parts: Vec<promp::fine::FinePart> = (0..PRIMITIVES)
        .map(|_| promp::fine::FinePart {
            eta: (0..DIMS * bf)
                .map(|_| StandardNormal.sample(&mut rng))
                .collect(),
            beta: vec![0.1; DIMS],
            a2: vec![1e-4; DIMS],
        })
        .collect();
    let geometry = promp::fine::Geometry::of_rows(&basis, &fine_basis, STEPS, 1..STEPS);
    let refs: Vec<&promp::fine::FinePart> = parts.iter().collect();
    let mut group = c.benchmark_group("fine_shape_mean_energies_7dof_10_primitives");
    group.bench_function("quadratic_forms", |b| {
        b.iter(|| {
            let energies: Vec<Vec<f64>> = parts
                .iter()
                .map(|part| part.mean_energies(black_box(&geometry)))
                .collect();
            black_box(energies);
        })
    });
    group.bench_function("one_matrix_product", |b| {
        b.iter(|| {
            black_box(promp::fine::FinePart::mean_energies_of(
                &refs,
                black_box(&geometry),
            ));
        })
    });
    group.finish();
}

criterion_group!(
    benches,
    projection,
    likelihood,
    marginals,
    fine_shape,
    fine_shape_batched
);
criterion_main!(benches);
