//! Unit tests of the fine-shape likelihood in the semi-Markov EM against independent
//! computations: the coarse term from the mixture's own densities, the remainder from a thin
//! SVD of both bases.

use super::tests::{all_cuts_mixture, small_problem};
use crate::params::{Likelihood, Params};
use faer::Mat;
use promp::Basis;
use promp::fine::{DEFAULT_FINE_COUNT, DEFAULT_FINE_WIDTH};
use std::f64::consts::PI;

#[test]
fn fine_scores_are_the_coarse_density_plus_the_fine_part_plus_the_remainder() {
    let params = Params::default().likelihood(Likelihood::FineShape);
    let em = small_problem(&params);
    let paper = all_cuts_mixture(&em);
    let e = em.e_step(&paper).unwrap();
    let semi = em.semi_markov_start(&paper, &e, 1).unwrap();
    let fine = semi.fine.as_ref().expect("a fine-shape library");
    let es = em.e_step(&semi).unwrap();
    let context = &em.context;
    let k_count = semi.promps.len();
    let dims = context.dims();
    let fine_basis = promp::RbfBasis::new(DEFAULT_FINE_COUNT, DEFAULT_FINE_WIDTH).unwrap();
    let b = context.basis.count();
    for g in (0..context.lengths.len()).step_by(3) {
        let (t, k) = context.owner[g];
        let segment = context.graphs[t].segments()[k];
        let (start, _) = context.graphs[t].rows(segment);
        let range = context.scored(t, segment);
        let n = context.lengths[g];
        let m = range.len();
        let data = context.data.get(t);
        let shape = Mat::from_fn(m, dims, |i, d| {
            context.scorer.shape_at(data, start, range.start + i, d)
        });
        // Both bases at the scored phases.
        let mut row = vec![0.0; b.max(DEFAULT_FINE_COUNT)];
        let mut phi = Mat::zeros(m, b);
        let mut both = Mat::zeros(m, b + DEFAULT_FINE_COUNT);
        for i in 0..m {
            let z = promp::phase(range.start + i, n);
            context.basis.eval(z, &mut row[..b]);
            for j in 0..b {
                phi[(i, j)] = row[j];
                both[(i, j)] = row[j];
            }
            fine_basis.eval(z, &mut row[..DEFAULT_FINE_COUNT]);
            for j in 0..DEFAULT_FINE_COUNT {
                both[(i, b + j)] = row[j];
            }
        }
        // ŵ by least squares through a thin SVD of Φ.
        let svd = phi.thin_svd().unwrap();
        let coefficients = svd.U().transpose() * &shape;
        let w = Mat::from_fn(1, dims * b, |_, j| {
            let (d, i) = (j / b, j % b);
            (0..b)
                .map(|l| svd.V()[(i, l)] * coefficients[(l, d)] / svd.S()[l])
                .sum::<f64>()
        });
        let log_density = semi.gmm.log_density(w.as_ref()).unwrap()[0];
        let log_resp = semi.gmm.log_responsibilities(w.as_ref()).unwrap();
        // The remainder: what neither basis represents, and the Jacobian `−(D/2) ln |ΦᵀΦ|`.
        let svd_both = both.thin_svd().unwrap();
        let largest = svd_both.S()[0];
        let rank = (0..(b + DEFAULT_FINE_COUNT).min(m))
            .filter(|&i| svd_both.S()[i] > 1e-8 * largest)
            .count();
        let u = svd_both.U().subcols(0, rank);
        let residual = &shape - u * (u.transpose() * &shape);
        let log_det_g: f64 = (0..b).map(|l| 2.0 * svd.S()[l].ln()).sum();
        let remainder: f64 = (0..dims)
            .map(|d| {
                let rss: f64 = (0..m).map(|i| residual[(i, d)].powi(2)).sum();
                let s2 = fine.noise[d];
                -0.5 * (m - rank) as f64 * (2.0 * PI * s2).ln() - 0.5 * rss / s2
            })
            .sum::<f64>()
            - 0.5 * dims as f64 * log_det_g;
        let member = em.context.fine.as_ref().unwrap().member_of(g);
        for k in 0..k_count {
            let coarse = log_resp[(0, k)] + log_density - semi.gmm.weights()[k].ln();
            let fine_term = fine.parts[k]
                .log_density(member.stats, member.geometry, &fine.noise)
                .0;
            let expected = coarse + fine_term + remainder;
            let got = es.shape[g * k_count + k];
            assert!(
                (got - expected).abs() < 1e-6 * expected.abs().max(1.0),
                "segment {g}, primitive {k}: {got} against {expected}"
            );
        }
    }
}

#[test]
fn a_fine_shape_library_scores_every_segment_as_training_did() {
    // The one scorer: the fine-shape E-step's `log p(s | θ_k)` equals the assembled library's
    // `segment_log_likelihoods` on the raw rows, with and without translation invariance,
    // also for the library read back from JSON and bincode; a library whose fine-shape model
    // does not fit its primitives is refused.
    let (trajectories, _) = super::tests::small_trajectories();
    for params in [
        Params::default().likelihood(Likelihood::FineShape),
        Params::default()
            .likelihood(Likelihood::FineShape)
            .translation_invariant(false)
            .scale(true),
    ] {
        let em = small_problem(&params);
        let paper = all_cuts_mixture(&em);
        let e = em.e_step(&paper).unwrap();
        let semi = em.semi_markov_start(&paper, &e, 1).unwrap();
        let es = em.e_step(&semi).unwrap();
        let library = em.model(&trajectories, &semi, &es).library;
        assert_eq!(library.scorer.likelihood, Likelihood::FineShape);
        let path = std::path::Path::new("m");
        let from_json = crate::Library::from_json(library.to_json().as_bytes(), path).unwrap();
        let from_bincode = crate::Library::from_bincode(&library.to_bincode(), path).unwrap();
        let k_count = semi.promps.len();
        for (g, &(t, k)) in em.context.owner.iter().enumerate().step_by(2) {
            let graph = &em.context.graphs[t];
            let segment = graph.segments()[k];
            let (start, end) = graph.rows(segment);
            let last = segment.end == graph.cuts().count() + 1;
            for library in [&library, &from_json, &from_bincode] {
                let got = library
                    .segment_log_likelihoods(trajectories[t].data.as_ref(), start, end, last)
                    .unwrap();
                for (k, got) in got.iter().enumerate() {
                    let expected = es.shape[g * k_count + k];
                    assert!(
                        (got - expected).abs() <= 1e-9 * expected.abs().max(1.0),
                        "{params:?}: segment {g}, primitive {k}: library {got}, training {expected}"
                    );
                }
            }
        }
        let mut broken = library.clone();
        broken.scorer.fine.as_mut().unwrap().parts.pop();
        let error = crate::Library::from_json(broken.to_json().as_bytes(), path).unwrap_err();
        assert!(error.to_string().contains("fine parts"), "{error}");
        let mut broken = library.clone();
        broken.scorer.fine = None;
        let error = crate::Library::from_json(broken.to_json().as_bytes(), path).unwrap_err();
        assert!(error.to_string().contains("no fine-shape model"), "{error}");
        let mut broken = library.clone();
        broken.scorer.fine.as_mut().unwrap().basis = promp::RbfBasis::new(5000, 1.0).unwrap();
        let error = crate::Library::from_json(broken.to_json().as_bytes(), path).unwrap_err();
        assert!(error.to_string().contains("5000 functions"), "{error}");
        let mut broken = library.clone();
        broken.scorer.fine.as_mut().unwrap().noise[0] = f64::NAN;
        assert!(crate::Library::from_bincode(&broken.to_bincode(), path).is_err());
    }
}

/// The scores cached by (primitive, fine part, noise) are bit for bit those a fresh EM
/// computes: after one primitive's fine part changes, its column is scored anew and the
/// others are reused.
#[test]
fn cached_fine_scores_are_those_of_a_fresh_scoring() {
    let params = Params::default().likelihood(Likelihood::FineShape);
    let em = small_problem(&params);
    let paper = all_cuts_mixture(&em);
    let e = em.e_step(&paper).unwrap();
    let mut semi = em.semi_markov_start(&paper, &e, 1).unwrap();
    // The scores read only the primitives and their fine parts: a second primitive, a copy
    // of the first with its misfit halved.
    semi.promps.push(semi.promps[0].clone());
    let fine = semi.fine.as_mut().unwrap();
    let mut second = fine.parts[0].clone();
    second.a2.iter_mut().for_each(|v| *v *= 0.5);
    fine.parts.push(second);
    let k_count = semi.promps.len();
    let first = em.fine_scores(&semi, semi.fine.as_ref().unwrap()).unwrap();
    let mut changed = semi.clone();
    changed.fine.as_mut().unwrap().parts[0]
        .a2
        .iter_mut()
        .for_each(|v| *v *= 2.0);
    let cached = em
        .fine_scores(&changed, changed.fine.as_ref().unwrap())
        .unwrap();
    let fresh = small_problem(&params)
        .fine_scores(&changed, changed.fine.as_ref().unwrap())
        .unwrap();
    assert_eq!(cached, fresh);
    for (g, (now, before)) in cached
        .chunks(k_count)
        .zip(first.chunks(k_count))
        .enumerate()
    {
        assert_eq!(now[1..], before[1..], "segment {g}: an unchanged primitive");
        if now[0].is_finite() {
            assert_ne!(now[0], before[0], "segment {g}: the changed primitive");
        }
    }
}
