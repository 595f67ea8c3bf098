//! ProbS with its defaults on the built-in tasks: the invariants of the EM driver on data
//! where the library size changes.

use probs::{Params, SegmentModel, Start, Trajectory, encoding_bits};
use segment_graph::Cuts;

fn writing() -> (Vec<Trajectory>, Vec<Cuts>) {
    prepared(&datasets::writing(1), "curvature")
}

fn prepared(task: &datasets::Task, heuristic: &str) -> (Vec<Trajectory>, Vec<Cuts>) {
    let finder = heuristics::Candidates::new(vec![heuristic.parse().unwrap()]);
    let mut trajectories = Vec::new();
    let mut cuts = Vec::new();
    for demo in &task.demonstrations {
        let t = demo.trajectory.clone();
        cuts.push(finder.find(t.data.as_ref(), t.dt).unwrap());
        trajectories.push(t);
    }
    (trajectories, cuts)
}

/// The second record of `pair` does not have a lower objective than the first.
fn assert_not_lower(pair: &[probs::Iteration], history: &[probs::Iteration]) {
    let noise = 1e-9 * pair[0].log_likelihood.abs();
    assert!(
        pair[1].log_likelihood >= pair[0].log_likelihood - noise,
        "objective fell at iteration {}: {history:#?}",
        pair[1].iteration
    );
}

#[test]
fn objective_never_falls_and_the_library_is_more_compact_than_em_gmm() {
    // The paper's model, whose library size G-means proposes.
    let (trajectories, cuts) = writing();
    let fit = Params::default()
        .model(SegmentModel::Paper)
        .fit(&trajectories, &cuts)
        .unwrap();
    let mut changes = 0;
    for pair in fit.history.windows(2) {
        let note = pair[1].note.as_deref().unwrap_or("");
        if note.starts_with("start:") {
            continue;
        }
        if pair[0].primitives != pair[1].primitives || note.contains("G-means proposed") {
            changes += 1;
        }
        assert_not_lower(pair, &fit.history);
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

#[test]
fn components_the_em_gmm_drops_are_reported() {
    // Table tennis from the all-segments start: after G-means' proposal is rejected, the
    // M-step at the current size loses two components whose weight vanishes (8 -> 6). The
    // history must say so: every record's size is the one its note gives, and the objective
    // falls only where the note says components were dropped. (A regression test of a real
    // case: should the numerics change so that nothing is dropped here, find another.)
    let (trajectories, cuts) = prepared(&datasets::table_tennis_swings(1), "low-velocity");
    let fit = Params::default()
        .model(SegmentModel::Paper)
        .start(Start::AllSegments)
        .fit(&trajectories, &cuts)
        .unwrap();
    let mut dropped = 0;
    for pair in fit.history.windows(2).skip(1) {
        let note = pair[1].note.as_deref().unwrap_or("");
        if note.contains("dropped") {
            dropped += 1;
            let expected = format!(
                "{} -> {}: the weighted EM-GMM dropped {} components",
                pair[0].primitives,
                pair[1].primitives,
                pair[0].primitives - pair[1].primitives
            );
            assert!(note.contains(&expected), "{note}");
            assert!(!note.contains("kept"), "{note}");
            continue;
        }
        let kept = note
            .split("kept ")
            .nth(1)
            .and_then(|k| k.split(|c: char| !c.is_ascii_digit()).next())
            .and_then(|k| k.parse::<usize>().ok());
        if let Some(kept) = kept {
            assert_eq!(kept, pair[1].primitives, "{note}");
        }
        assert_not_lower(pair, &fit.history);
    }
    assert!(dropped > 0, "no component was dropped: {:#?}", fit.history);
    // The fit says how the kept run ended, in agreement with its last note.
    let last = fit
        .history
        .last()
        .and_then(|r| r.note.as_deref())
        .unwrap_or("");
    assert_eq!(
        fit.ending == probs::Ending::Stopped,
        last.contains("stopped:"),
        "{:?}: {last}",
        fit.ending
    );
}
