//! Unit tests of the semi-Markov model's steps against independent computations: the paper's
//! message passing (one primitive), hand-computed M-step values and the library cost.

use super::context::all_cuts_segmentation;
use super::semi_markov::TRANSITION_PSEUDO_COUNT;
use super::tests::{all_cuts_mixture, small_problem};
use crate::params::Params;

#[test]
fn one_primitive_is_the_paper_posterior_with_its_transitions_as_factors() {
    // With K = 1 every labelled segmentation of m segments pays log A[S,0] + (m − 1) log
    // A[0,0] + log A[0,E]: a factor log A[0,0] per segment and a constant. So the
    // semi-Markov log Z and α are the paper's message passing (segment_graph::posterior) on
    // f(s) = c log p(s|θ) + log p(d_s) + log p(c_s) + log A[0,0].
    let params = Params::default().max_primitives(Some(1));
    let em = small_problem(&params);
    let paper = all_cuts_mixture(&em);
    assert_eq!(paper.promps.len(), 1);
    let e = em.e_step(&paper).unwrap();
    let semi = em.semi_markov_start(&paper, &e, 1).unwrap();
    let order = semi.order.as_ref().unwrap();
    let es = em.e_step(&semi).unwrap();
    let a = &order.transitions;
    for (t, graph) in em.context.graphs.iter().enumerate() {
        let offset = em.context.offsets[t];
        let factors: Vec<f64> = (0..graph.len())
            .map(|s| {
                let g = offset + s;
                let d = (em.context.lengths[g] - 1) as f64;
                es.shape[g]
                    + order.durations[0].log_probability(d)
                    + em.context.log_priors[t][s]
                    + a.log_between(0, 0)
            })
            .collect();
        let reference = segment_graph::posterior(graph, &factors).unwrap();
        let expected = reference.log_z + a.log_start(0) + a.log_end(0) - a.log_between(0, 0);
        assert!(
            (es.log_z[t] - expected).abs() < 1e-9 * expected.abs().max(1.0),
            "trajectory {t}: {} vs {expected}",
            es.log_z[t]
        );
        for s in 0..graph.len() {
            assert!((es.alpha[offset + s] - reference.alpha[s]).abs() < 1e-9);
        }
    }
}

#[test]
fn label_posteriors_add_up_to_the_segment_posteriors() {
    let params = Params::default();
    let em = small_problem(&params);
    let paper = all_cuts_mixture(&em);
    let e = em.e_step(&paper).unwrap();
    let semi = em.semi_markov_start(&paper, &e, 1).unwrap();
    let es = em.e_step(&semi).unwrap();
    let step = es.semi_markov.as_ref().unwrap();
    let k = semi.promps.len();
    for g in 0..em.context.lengths.len() {
        let sum: f64 = step.gamma[g * k..(g + 1) * k].iter().sum();
        assert!((sum - es.alpha[g]).abs() < 1e-9, "segment {g}");
    }
    // Every trajectory starts once and ends once.
    let trajectories = em.context.graphs.len() as f64;
    let start: f64 = (0..k).map(|to| step.transitions[k * (k + 1) + to]).sum();
    let end: f64 = (0..k)
        .map(|from| step.transitions[from * (k + 1) + k])
        .sum();
    assert!((start - trajectories).abs() < 1e-9 && (end - trajectories).abs() < 1e-9);
    // The most probable labelled segmentation is a segmentation of each graph.
    for (t, segments) in es.map.iter().enumerate() {
        assert_eq!(segments.first().unwrap().start, 0);
        assert_eq!(
            segments.last().unwrap().end,
            em.context.graphs[t].cuts().count() + 1
        );
        assert_eq!(step.labels[t].len(), segments.len());
    }
}

#[test]
fn m_step_on_a_labelled_segmentation_is_the_closed_form() {
    // γ one-hot on the all-cuts segmentation, labels alternating 0, 1, 0, ...: each ProMP's
    // mean is the mean of its segments' projections, each duration the mean and (prior-
    // smoothed) spread of ln d, the transitions (counts + pseudo-count) / row total.
    let params = Params::default();
    let em = small_problem(&params);
    let context = &em.context;
    let total = context.lengths.len();
    let mut gamma = vec![0.0; total * 2];
    let mut counts = vec![0.0; 9];
    let mut members: [Vec<usize>; 2] = [Vec::new(), Vec::new()];
    for (t, graph) in context.graphs.iter().enumerate() {
        let mut from = 2;
        for (i, segment) in all_cuts_segmentation(graph).into_iter().enumerate() {
            let g = context.global(t, segment);
            let label = i % 2;
            gamma[g * 2 + label] = 1.0;
            members[label].push(g);
            counts[from * 3 + label] += 1.0;
            from = label;
        }
        counts[from * 3 + 2] += 1.0;
    }
    let mixture = em.semi_markov_m_step(&gamma, &counts, 2, 0, None).unwrap();
    let order = mixture.order.as_ref().unwrap();
    let width = context.projections.width;
    for (k, rows) in members.iter().enumerate() {
        let n = rows.len() as f64;
        for j in 0..width {
            let mean = rows
                .iter()
                .map(|&g| context.projections.stored_row(g)[j])
                .sum::<f64>()
                / n;
            assert!((mixture.promps[k].mean()[j] - mean).abs() < 1e-12);
        }
        let logs: Vec<f64> = rows
            .iter()
            .map(|&g| ((context.lengths[g] - 1) as f64).ln())
            .collect();
        let mu = logs.iter().sum::<f64>() / n;
        let spread: f64 = logs.iter().map(|x| (x - mu).powi(2)).sum();
        let sigma = ((spread + 0.25) / (n + 1.0)).sqrt();
        assert!((order.durations[k].log_mean - mu).abs() < 1e-12);
        assert!((order.durations[k].log_std - sigma).abs() < 1e-12);
        assert!((mixture.log_weights[k].exp() - n / total_of(&members)).abs() < 1e-12);
    }
    let a = TRANSITION_PSEUDO_COUNT;
    for from in 0..2 {
        let row: f64 = (0..3).map(|to| counts[from * 3 + to] + a).sum();
        for to in 0..2 {
            let p = (counts[from * 3 + to] + a) / row;
            assert!((order.transitions.log_between(from, to) - p.ln()).abs() < 1e-12);
        }
        let end = (counts[from * 3 + 2] + a) / row;
        assert!((order.transitions.log_end(from) - end.ln()).abs() < 1e-12);
    }
    let start_row: f64 = (0..2).map(|to| counts[6 + to] + a).sum();
    for to in 0..2 {
        let p = (counts[6 + to] + a) / start_row;
        assert!((order.transitions.log_start(to) - p.ln()).abs() < 1e-12);
    }
    // A primitive without weight is dropped, with its row and column of the counts.
    let mut one = gamma.clone();
    for g in 0..total {
        one[g * 2] += one[g * 2 + 1];
        one[g * 2 + 1] = 0.0;
    }
    let dropped = em.semi_markov_m_step(&one, &counts, 2, 0, None).unwrap();
    assert_eq!((dropped.promps.len(), dropped.dropped), (1, 1));
    // So is one whose weight is spread below the floor on every segment, although it adds
    // up to more than the floor (it has no segment to be estimated from).
    for g in 0..total {
        one[g * 2 + 1] = 0.5 * super::m_step::ALPHA_FLOOR;
    }
    assert!(0.5 * super::m_step::ALPHA_FLOOR * total as f64 > super::m_step::ALPHA_FLOOR);
    let spread = em.semi_markov_m_step(&one, &counts, 2, 0, None).unwrap();
    assert_eq!((spread.promps.len(), spread.dropped), (1, 1));
    // The BIC cost by hand: P = K (DB + D(D+1)/2 (2B − 1) + 2) + K² + K − 1 over ln N.
    let e = em.e_step(&mixture).unwrap();
    let (d, b) = (2.0, params.basis.count as f64);
    let p = 2.0 * (d * b + d * (d + 1.0) / 2.0 * (2.0 * b - 1.0) + 2.0) + 4.0 + 2.0 - 1.0;
    let segments: usize = e.map.iter().map(Vec::len).sum();
    let expected = 0.5 * p * (segments as f64).ln();
    assert!((em.library_cost(&mixture, &e) - expected).abs() < 1e-9);
}

fn total_of(members: &[Vec<usize>; 2]) -> f64 {
    (members[0].len() + members[1].len()) as f64
}
