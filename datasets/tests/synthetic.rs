//! Tests of the built-in generators: shapes, determinism, ground-truth consistency and the
//! properties the paper's experiments rely on.

use faer::Mat;
use probs::Trajectory;
use probseg_datasets::{Demonstration, Task, chair_assembly, table_tennis, writing};

/// Per-sample speed by central differences.
fn speed(data: &Mat<f64>, dt: f64) -> Vec<f64> {
    let rows = data.nrows();
    (0..rows)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(rows - 1));
            let squared: f64 = (0..data.ncols())
                .map(|j| (data[(b, j)] - data[(a, j)]).powi(2))
                .sum();
            squared.sqrt() / ((b - a) as f64 * dt)
        })
        .collect()
}

/// Moving average with a window of `2w + 1` samples.
fn smooth(values: &[f64], w: usize) -> Vec<f64> {
    (0..values.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(w), (i + w + 1).min(values.len()));
            values[a..b].iter().sum::<f64>() / (b - a) as f64
        })
        .collect()
}

/// Interior points that are the minimum of `values` over `i − h ..= i + h` (first occurrence)
/// and lie below `fraction` of the maximum.
fn deep_minima(values: &[f64], h: usize, fraction: f64) -> usize {
    let max = values.iter().copied().fold(0.0, f64::max);
    (h..values.len().saturating_sub(h))
        .filter(|&i| {
            let window = &values[i - h..=i + h];
            let smallest = window.iter().copied().fold(f64::INFINITY, f64::min);
            values[i] == smallest && window.iter().position(|&v| v == smallest) == Some(h)
        })
        .filter(|&i| values[i] < fraction * max)
        .count()
}

/// Path length of rows `range` of a 2-D trajectory.
fn path_length(data: &Mat<f64>, range: std::ops::Range<usize>) -> f64 {
    (range.start + 1..range.end)
        .map(|i| {
            ((data[(i, 0)] - data[(i - 1, 0)]).powi(2) + (data[(i, 1)] - data[(i - 1, 1)]).powi(2))
                .sqrt()
        })
        .sum()
}

fn check_ground_truth(task: &Task) {
    for demo in &task.demonstrations {
        let rows = demo.trajectory.data.nrows();
        assert_eq!(
            demo.trajectory.columns.len(),
            demo.trajectory.data.ncols(),
            "{}",
            demo.trajectory.name
        );
        for j in 0..demo.trajectory.data.ncols() {
            for i in 0..rows {
                assert!(demo.trajectory.data[(i, j)].is_finite());
            }
        }
        let cuts = demo
            .true_cuts
            .as_ref()
            .expect("generators have ground truth");
        let labels = demo
            .segment_labels
            .as_ref()
            .expect("generators have labels");
        assert_eq!(labels.len(), cuts.len() + 1, "{}", demo.trajectory.name);
        assert!(
            cuts.windows(2).all(|pair| pair[0] < pair[1]),
            "{}",
            demo.trajectory.name
        );
        assert!(
            cuts.iter().all(|&c| c > 0 && c < rows - 1),
            "{}",
            demo.trajectory.name
        );
        assert!(labels.iter().all(|&l| l < task.label_names.len()));
        let windows = demo.true_windows().unwrap();
        assert_eq!(windows.len(), cuts.len(), "{}", demo.trajectory.name);
        for (&(first, last), &cut) in windows.iter().zip(cuts) {
            assert!(
                first <= cut && cut <= last,
                "{}: {cut} outside its window",
                demo.trajectory.name
            );
        }
        assert!(
            windows.windows(2).all(|pair| pair[0].1 < pair[1].0),
            "{}: windows overlap",
            demo.trajectory.name
        );
        let per_sample = demo.sample_labels().unwrap();
        assert_eq!(per_sample.len(), rows);
        let segments = demo.true_segments().unwrap();
        for (range, &label) in segments.iter().zip(labels) {
            assert!(per_sample[range.clone()].iter().all(|&l| l == label));
        }
    }
}

fn same_data(a: &Demonstration, b: &Demonstration) -> bool {
    a.trajectory.data == b.trajectory.data
        && a.true_cuts == b.true_cuts
        && a.segment_labels == b.segment_labels
}

#[test]
fn writing_has_all_words_with_letter_labels() {
    let task = writing(3);
    assert_eq!(task.label_names, ["a", "u", "y"]);
    assert_eq!(task.demonstrations.len(), 27);
    check_ground_truth(&task);
    let mut names: Vec<&str> = task
        .demonstrations
        .iter()
        .map(|d| d.trajectory.name.as_str())
        .collect();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), 27);
    let (mut cuts_total, mut cuts_at_speed_dip) = (0, 0);
    for demo in &task.demonstrations {
        assert_eq!(demo.trajectory.data.ncols(), 2);
        assert_eq!(demo.trajectory.dt, 0.01);
        assert_eq!(demo.true_cuts.as_ref().unwrap().len(), 2);
        let from_name: Vec<usize> = demo
            .trajectory
            .name
            .chars()
            .map(|c| "auy".find(c).unwrap())
            .collect();
        assert_eq!(demo.segment_labels.as_ref().unwrap(), &from_name);
        // One continuous pen path: no jump larger than 1.5 cm between samples at 100 Hz.
        for i in 1..demo.trajectory.data.nrows() {
            let step = ((demo.trajectory.data[(i, 0)] - demo.trajectory.data[(i - 1, 0)]).powi(2)
                + (demo.trajectory.data[(i, 1)] - demo.trajectory.data[(i - 1, 1)]).powi(2))
            .sqrt();
            assert!(step < 0.015, "{} step {step} at {i}", demo.trajectory.name);
        }
        // Letters consist of several strokes: the smoothed speed has many deep minima.
        let minima = deep_minima(
            &smooth(&speed(&demo.trajectory.data, demo.trajectory.dt), 2),
            3,
            0.7,
        );
        assert!(
            (10..60).contains(&minima),
            "{}: {minima} speed minima",
            demo.trajectory.name
        );
        // The joins are where the tail reaches the top of the next letter and turns: high on the
        // page and (nearly always) at the slowest sample within ±12 samples.
        let rows = demo.trajectory.data.nrows();
        let mean_y = (0..rows).map(|i| demo.trajectory.data[(i, 1)]).sum::<f64>() / rows as f64;
        let v = smooth(&speed(&demo.trajectory.data, demo.trajectory.dt), 2);
        for &cut in demo.true_cuts.as_ref().unwrap() {
            assert!(
                demo.trajectory.data[(cut, 1)] > mean_y,
                "{}: cut {cut} is low",
                demo.trajectory.name
            );
            let slowest = (cut - 12..=cut + 12)
                .min_by(|&a, &b| v[a].total_cmp(&v[b]))
                .unwrap();
            cuts_total += 1;
            cuts_at_speed_dip += usize::from(slowest.abs_diff(cut) <= 3);
        }
        // Each letter takes a reasonable share of the word.
        for range in demo.true_segments().unwrap() {
            assert!(range.len() > 40, "{}: {range:?}", demo.trajectory.name);
        }
    }
    assert!(
        cuts_at_speed_dip * 20 >= cuts_total * 19,
        "{cuts_at_speed_dip} of {cuts_total} cuts at a speed dip"
    );
}

#[test]
fn writing_tail_before_a_is_longer() {
    let task = writing(11);
    let first_letter_length = |name: &str| -> f64 {
        let demo = task
            .demonstrations
            .iter()
            .find(|d| d.trajectory.name == name)
            .unwrap();
        path_length(
            &demo.trajectory.data,
            demo.true_segments().unwrap()[0].clone(),
        )
    };
    // "u" followed by "a" vs "u" followed by "u": same first letter, longer exit tail.
    let before_a: f64 = ["uaa", "uau", "uay"]
        .iter()
        .map(|w| first_letter_length(w))
        .sum();
    let before_u: f64 = ["uua", "uuu", "uuy"]
        .iter()
        .map(|w| first_letter_length(w))
        .sum();
    assert!(before_a > before_u * 1.05, "{before_a} vs {before_u}");
}

#[test]
fn generators_are_deterministic_for_a_seed() {
    for (a, b, c) in [
        (writing(5), writing(5), writing(6)),
        (chair_assembly(5), chair_assembly(5), chair_assembly(6)),
        (table_tennis(5), table_tennis(5), table_tennis(6)),
    ] {
        assert_eq!(a.demonstrations.len(), b.demonstrations.len());
        for (x, y) in a.demonstrations.iter().zip(&b.demonstrations) {
            assert!(same_data(x, y), "{}", x.trajectory.name);
        }
        assert!(
            a.demonstrations
                .iter()
                .zip(&c.demonstrations)
                .any(|(x, y)| !same_data(x, y))
        );
    }
}

#[test]
fn chair_assembly_has_four_phases_and_unit_quaternions() {
    let task = chair_assembly(1);
    assert_eq!(task.demonstrations.len(), 6);
    assert_eq!(task.label_names.len(), 4);
    check_ground_truth(&task);
    let mut first_phase_share = Vec::new();
    for demo in &task.demonstrations {
        assert_eq!(
            demo.trajectory.columns,
            ["x", "y", "z", "qw", "qx", "qy", "qz"]
        );
        assert_eq!(demo.segment_labels.as_ref().unwrap(), &[0, 1, 2, 3]);
        let rows = demo.trajectory.data.nrows();
        assert!(demo.trajectory.data[(0, 3)] > 0.0);
        for i in 0..rows {
            let norm: f64 = (3..7)
                .map(|j| demo.trajectory.data[(i, j)].powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(
                (norm - 1.0).abs() < 1e-12,
                "{} row {i}: |q| = {norm}",
                demo.trajectory.name
            );
            if i > 0 {
                let dot: f64 = (3..7)
                    .map(|j| demo.trajectory.data[(i, j)] * demo.trajectory.data[(i - 1, j)])
                    .sum();
                assert!(
                    dot > 0.99,
                    "{} row {i}: sign flip or jump ({dot})",
                    demo.trajectory.name
                );
            }
        }
        // The hand pauses at phase boundaries: position speed there is far below the peak.
        let position = Mat::from_fn(rows, 3, |i, j| demo.trajectory.data[(i, j)]);
        let v = smooth(&speed(&position, demo.trajectory.dt), 5);
        let peak = v.iter().copied().fold(0.0, f64::max);
        for &cut in demo.true_cuts.as_ref().unwrap() {
            assert!(
                v[cut] < 0.15 * peak,
                "{}: speed {} at cut {cut}",
                demo.trajectory.name,
                v[cut]
            );
        }
        // Via points: the speed has several deep interior minima (phase pauses + via points).
        let minima = deep_minima(&v, 10, 0.7);
        assert!(
            (5..40).contains(&minima),
            "{}: {minima}",
            demo.trajectory.name
        );
        let segments = demo.true_segments().unwrap();
        first_phase_share.push(segments[0].len() as f64 / rows as f64);
    }
    let (min, max) = first_phase_share
        .iter()
        .fold((f64::INFINITY, 0.0_f64), |(lo, hi), &s| {
            (lo.min(s), hi.max(s))
        });
    assert!(
        max > 1.15 * min,
        "relative phase durations should vary: {first_phase_share:?}"
    );
}

#[test]
fn table_tennis_matches_the_paper_counts() {
    let task = table_tennis(2);
    assert_eq!(task.label_names, ["wait", "forehand", "backhand"]);
    assert_eq!(task.demonstrations.len(), 16);
    check_ground_truth(&task);
    let (mut forehands, mut backhands, mut seconds) = (0, 0, 0.0);
    for demo in &task.demonstrations {
        assert_eq!(demo.trajectory.data.ncols(), 7);
        assert_eq!(demo.trajectory.dt, 0.01);
        let labels = demo.segment_labels.as_ref().unwrap();
        assert_eq!(labels.first(), Some(&0));
        assert_eq!(labels.last(), Some(&0));
        for (k, &label) in labels.iter().enumerate() {
            assert_eq!(
                label == 0,
                k % 2 == 0,
                "{}: waits and swings alternate",
                demo.trajectory.name
            );
        }
        forehands += labels.iter().filter(|&&l| l == 1).count();
        backhands += labels.iter().filter(|&&l| l == 2).count();
        seconds += demo.trajectory.data.nrows() as f64 * demo.trajectory.dt;
        let swings = labels.iter().filter(|&&l| l != 0).count();
        assert!((2..=4).contains(&swings));
        for (range, &label) in demo.true_segments().unwrap().iter().zip(labels) {
            // Joint range covered within the segment.
            let spread = (0..7)
                .map(|j| {
                    let values = range.clone().map(|i| demo.trajectory.data[(i, j)]);
                    let (lo, hi) = values
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                            (lo.min(v), hi.max(v))
                        });
                    hi - lo
                })
                .fold(0.0, f64::max);
            if label == 0 {
                assert!(
                    spread < 0.15,
                    "{}: wait moves {spread} rad",
                    demo.trajectory.name
                );
                assert!(range.len() >= 100, "waits last at least a second");
            } else {
                assert!(
                    spread > 0.6,
                    "{}: swing moves only {spread} rad",
                    demo.trajectory.name
                );
            }
        }
    }
    assert_eq!((forehands, backhands), (20, 26));
    assert!((150.0..260.0).contains(&seconds), "{seconds} s in total");
}

#[test]
fn sample_labels_expand_segments() {
    let demo = Demonstration {
        trajectory: Trajectory {
            name: "toy".into(),
            columns: vec!["x".into()],
            data: Mat::zeros(6, 1),
            dt: 1.0,
        },
        true_cuts: Some(vec![2, 5]),
        true_cut_windows: None,
        segment_labels: Some(vec![4, 1, 4]),
        candidate_cuts: None,
    };
    assert_eq!(demo.sample_labels().unwrap(), vec![4, 4, 1, 1, 1, 4]);
    // Without windows, every true cut is a window of one row.
    assert_eq!(demo.true_windows().unwrap(), vec![(2, 2), (5, 5)]);
    let mismatched = Demonstration {
        segment_labels: Some(vec![1]),
        ..demo.clone()
    };
    assert!(mismatched.sample_labels().is_none());
    let unknown = Demonstration {
        true_cuts: None,
        ..demo
    };
    assert!(unknown.sample_labels().is_none());
}

#[test]
fn table_tennis_swings_cut_in_the_middle_of_waits() {
    let waits = table_tennis(3);
    let swings = probseg_datasets::table_tennis_swings(3);
    assert_eq!(swings.label_names, ["forehand", "backhand"]);
    for (w, s) in waits.demonstrations.iter().zip(&swings.demonstrations) {
        let wait_cuts = w.true_cuts.as_ref().unwrap();
        let swing_cuts = s.true_cuts.as_ref().unwrap();
        let wait_labels = w.segment_labels.as_ref().unwrap();
        let swing_labels = s.segment_labels.as_ref().unwrap();
        let kinds: Vec<usize> = wait_labels
            .iter()
            .filter(|&&l| l != 0)
            .map(|&l| l - 1)
            .collect();
        assert_eq!(swing_labels, &kinds);
        assert_eq!(swing_cuts.len(), kinds.len() - 1);
        for (k, &c) in swing_cuts.iter().enumerate() {
            // Between the end of swing k and the start of swing k + 1.
            assert!(
                c > wait_cuts[2 * k + 1] && c < wait_cuts[2 * k + 2],
                "{}: cut {c}",
                s.trajectory.name
            );
        }
        assert_eq!(s.sample_labels().unwrap().len(), s.trajectory.data.nrows());
        // Each cut's window is its whole wait.
        let windows = s.true_cut_windows.as_ref().unwrap();
        for (k, &window) in windows.iter().enumerate() {
            assert_eq!(window, (wait_cuts[2 * k + 1], wait_cuts[2 * k + 2]));
        }
    }
    check_ground_truth(&swings);
}
