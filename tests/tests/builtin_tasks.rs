//! ProbS with its defaults on the built-in writing task: the invariants of the EM driver on
//! data where the library size changes.

use probs::{Params, Trajectory, encoding_bits};
use segment_graph::Cuts;

fn writing() -> (Vec<Trajectory>, Vec<Cuts>) {
    let task = datasets::writing(1);
    let finder = heuristics::Candidates::new(vec!["curvature".parse().unwrap()]);
    let mut trajectories = Vec::new();
    let mut cuts = Vec::new();
    for demo in &task.demonstrations {
        let mut t = Trajectory::new(demo.name.clone(), demo.data.clone());
        t.dt = demo.dt;
        cuts.push(finder.find(t.data.as_ref(), t.dt).unwrap());
        trajectories.push(t);
    }
    (trajectories, cuts)
}

#[test]
fn objective_never_falls_and_the_library_is_more_compact_than_em_gmm() {
    let (trajectories, cuts) = writing();
    let fit = Params::default().fit(&trajectories, &cuts).unwrap();
    let mut changes = 0;
    for pair in fit.history.windows(2) {
        let note = pair[1].note.as_deref().unwrap_or("");
        if note.starts_with("start:") {
            continue;
        }
        if pair[0].primitives != pair[1].primitives || note.contains("G-means proposed") {
            changes += 1;
        }
        let noise = 1e-9 * pair[0].log_likelihood.abs();
        assert!(
            pair[1].log_likelihood >= pair[0].log_likelihood - noise,
            "objective fell at iteration {}: {:#?}",
            pair[1].iteration,
            fit.history
        );
    }
    assert!(
        changes > 0,
        "the test should exercise a change of the library size: {:#?}",
        fit.history
    );
    let bits = |m: &probs::Model| -> f64 {
        m.segmentations
            .iter()
            .map(|s| encoding_bits(s.segments.len(), m.library.len()))
            .sum()
    };
    assert!(bits(&fit.probs) < bits(&fit.baseline));
    // Fewer active cuts than candidates in every word.
    for (s, c) in fit.probs.segmentations.iter().zip(&cuts) {
        assert!(s.cuts.len() < c.interior().len());
    }
}
