//! Tests of the generators with an exact answer: determinism, ground truth and candidates
//! consistent with each other, the stated duration ranges and label structure.

use probseg_datasets::{EXACT_DT, Task, ordered_phases, swings_with_waits, unordered_primitives};

type Generator = fn(u64) -> Task;

const GENERATORS: [(Generator, &str); 3] = [
    (unordered_primitives, "unordered_primitives"),
    (ordered_phases, "ordered_phases"),
    (swings_with_waits, "swings_with_waits"),
];

/// Every segment's label and length in sample intervals (the last segment ends at the last
/// row, so it has one row more than its length).
fn segment_lengths(task: &Task) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for demo in &task.demonstrations {
        let segments = demo.true_segments().unwrap();
        let last = segments.len() - 1;
        for (index, (range, &label)) in segments
            .iter()
            .zip(demo.segment_labels.as_ref().unwrap())
            .enumerate()
        {
            out.push((label, range.len() - usize::from(index == last)));
        }
    }
    out
}

/// Every length of a label lies in `[round((1 − spread)·L), round((1 + spread)·L)]`; returns
/// the lengths relative to `L`.
fn check_lengths(
    lengths: &[(usize, usize)],
    label: usize,
    nominal: usize,
    spread: f64,
) -> Vec<f64> {
    let of_label: Vec<usize> = lengths
        .iter()
        .filter(|(l, _)| *l == label)
        .map(|&(_, n)| n)
        .collect();
    assert!(
        of_label.len() >= 8,
        "label {label}: {} segments",
        of_label.len()
    );
    let lowest = (nominal as f64 * (1.0 - spread)).round() as usize;
    let highest = (nominal as f64 * (1.0 + spread)).round() as usize;
    for &n in &of_label {
        assert!(
            (lowest..=highest).contains(&n),
            "label {label}: {n} outside {lowest}..={highest}"
        );
    }
    of_label
        .iter()
        .map(|&n| n as f64 / nominal as f64)
        .collect()
}

/// The relative lengths really spread over most of `[1 − spread, 1 + spread]`.
fn check_spread(ratios: &[f64], spread: f64) {
    let min = ratios.iter().copied().fold(f64::INFINITY, f64::min);
    let max = ratios.iter().copied().fold(0.0, f64::max);
    assert!(min < 1.0 - 0.8 * spread, "shortest {min}");
    assert!(max > 1.0 + 0.8 * spread, "longest {max}");
}

#[test]
fn deterministic_for_a_seed_and_different_across_seeds() {
    for (generate, name) in GENERATORS {
        let (a, b, c) = (generate(4), generate(4), generate(5));
        assert_eq!(a.name, name);
        assert_eq!(a.demonstrations.len(), b.demonstrations.len());
        for (x, y) in a.demonstrations.iter().zip(&b.demonstrations) {
            assert_eq!(x.trajectory.data, y.trajectory.data);
            assert_eq!(x.true_cuts, y.true_cuts);
            assert_eq!(x.segment_labels, y.segment_labels);
            assert_eq!(x.candidate_cuts, y.candidate_cuts);
        }
        let same = a
            .demonstrations
            .iter()
            .zip(&c.demonstrations)
            .all(|(x, y)| x.trajectory.data == y.trajectory.data);
        assert!(!same, "{name}: seeds 4 and 5 give the same data");
        assert_ne!(
            a.demonstrations[0].candidate_cuts, c.demonstrations[0].candidate_cuts,
            "{name}: seeds 4 and 5 give the same candidates"
        );
    }
}

#[test]
fn truth_and_candidates_are_consistent() {
    for (generate, name) in GENERATORS {
        for seed in 1..=3 {
            let task = generate(seed);
            let mut samples = 0;
            for demo in &task.demonstrations {
                let trajectory = &demo.trajectory;
                let rows = trajectory.len();
                samples += rows;
                assert_eq!(trajectory.dt, EXACT_DT);
                assert_eq!(trajectory.columns.len(), trajectory.dims());
                assert!(
                    trajectory
                        .data
                        .col_iter()
                        .all(|c| c.iter().all(|v| v.is_finite()))
                );
                let cuts = demo.true_cuts.as_ref().unwrap();
                let labels = demo.segment_labels.as_ref().unwrap();
                let candidates = demo.candidate_cuts.as_ref().unwrap();
                assert_eq!(labels.len(), cuts.len() + 1, "{name} {}", trajectory.name);
                assert!(labels.iter().all(|&l| l < task.label_names.len()));
                assert!(candidates.windows(2).all(|p| p[0] < p[1]), "{candidates:?}");
                assert!(candidates.iter().all(|&c| 0 < c && c < rows - 1));
                assert!(cuts.iter().all(|c| candidates.contains(c)), "{name}");
                // False candidates keep 5 rows from every other candidate and from the ends.
                let mut all = vec![0];
                all.extend(candidates);
                all.push(rows - 1);
                for pair in all.windows(2) {
                    assert!(pair[1] - pair[0] >= 5, "{name}: {pair:?}");
                }
                // 1–2 (swings) or exactly 2 (the others) false cuts in every true segment.
                let mut bounds = vec![0];
                bounds.extend(cuts);
                bounds.push(rows);
                for pair in bounds.windows(2) {
                    let inside = candidates
                        .iter()
                        .filter(|&&c| pair[0] < c && c < pair[1])
                        .count();
                    if name == "swings_with_waits" {
                        assert!((1..=2).contains(&inside), "{name}: {inside}");
                    } else {
                        assert_eq!(inside, 2, "{name}");
                    }
                }
                assert_eq!(demo.sample_labels().unwrap().len(), rows);
            }
            assert!(samples <= 15_000, "{name}: {samples} samples");
        }
    }
}

#[test]
fn segments_join_continuously() {
    for (generate, name) in GENERATORS {
        let task = generate(2);
        for demo in &task.demonstrations {
            let data = &demo.trajectory.data;
            for &cut in demo.true_cuts.as_ref().unwrap() {
                for d in 0..data.ncols() {
                    // 0.2 mm of noise: a jump would be centimetres.
                    let step = (data[(cut, d)] - data[(cut - 1, d)]).abs();
                    assert!(step < 3e-3, "{name}: step {step} at {cut}");
                }
            }
        }
    }
}

#[test]
fn unordered_primitives_mix_both_strokes_in_varying_order_and_length() {
    let task = unordered_primitives(1);
    assert_eq!(task.demonstrations.len(), 12);
    assert_eq!(task.label_names, ["hook", "zigzag"]);
    let mut sequences = std::collections::BTreeSet::new();
    for demo in &task.demonstrations {
        let labels = demo.segment_labels.clone().unwrap();
        assert!((3..=5).contains(&labels.len()));
        sequences.insert(labels);
    }
    assert!(sequences.len() >= 6, "orders hardly vary: {sequences:?}");
    let lengths = segment_lengths(&task);
    let mut ratios = check_lengths(&lengths, 0, 80, 0.15);
    ratios.extend(check_lengths(&lengths, 1, 110, 0.15));
    check_spread(&ratios, 0.15);
}

#[test]
fn ordered_phases_are_always_a_b_c_d_with_independent_durations() {
    let mut ratios = Vec::new();
    for seed in 1..=3 {
        let task = ordered_phases(seed);
        assert_eq!(task.demonstrations.len(), 10);
        assert_eq!(task.label_names.len(), 4);
        for demo in &task.demonstrations {
            assert_eq!(demo.segment_labels.as_deref(), Some(&[0, 1, 2, 3][..]));
        }
        let lengths = segment_lengths(&task);
        for (phase, nominal) in [70, 100, 60, 120].into_iter().enumerate() {
            ratios.extend(check_lengths(&lengths, phase, nominal, 0.25));
        }
    }
    check_spread(&ratios, 0.25);
}

#[test]
fn swings_with_waits_alternate_and_start_and_end_waiting() {
    let mut ratios = Vec::new();
    for seed in 1..=3 {
        let task = swings_with_waits(seed);
        assert_eq!(task.demonstrations.len(), 12);
        assert_eq!(task.label_names, ["wait", "forehand", "backhand"]);
        for demo in &task.demonstrations {
            let labels = demo.segment_labels.as_ref().unwrap();
            assert_eq!((labels[0], labels[labels.len() - 1]), (0, 0));
            for (index, &label) in labels.iter().enumerate() {
                assert_eq!(label == 0, index % 2 == 0, "{labels:?}");
            }
            assert!((2..=4).contains(&(labels.len() / 2)));
        }
        let lengths = segment_lengths(&task);
        let waits: Vec<usize> = lengths
            .iter()
            .filter(|(l, _)| *l == 0)
            .map(|&(_, n)| n)
            .collect();
        assert!(waits.iter().all(|n| (50..=120).contains(n)), "{waits:?}");
        ratios.extend(check_lengths(&lengths, 1, 100, 0.15));
        ratios.extend(check_lengths(&lengths, 2, 120, 0.15));
    }
    check_spread(&ratios, 0.15);
}

#[test]
fn waits_are_near_stationary_and_swings_are_not() {
    let task = swings_with_waits(1);
    for demo in &task.demonstrations {
        let data = &demo.trajectory.data;
        for (range, &label) in demo
            .true_segments()
            .unwrap()
            .iter()
            .zip(demo.segment_labels.as_ref().unwrap())
        {
            let extent = (0..data.ncols())
                .map(|d| {
                    let values = range.clone().map(|i| data[(i, d)]);
                    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                        (a.min(v), b.max(v))
                    });
                    hi - lo
                })
                .fold(0.0, f64::max);
            if label == 0 {
                assert!(extent < 0.03, "wait moves {extent} m");
            } else {
                assert!(extent > 0.15, "swing moves only {extent} m");
            }
        }
    }
}
