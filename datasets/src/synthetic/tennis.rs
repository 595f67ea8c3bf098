//! The table tennis task: forehand and backhand swings of a 7-DoF arm between waiting periods.

use probs::Trajectory;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};

use super::{SubMovement, add_noise, interior_index, interior_windows, render, samples_until};
use crate::{Demonstration, Task};

/// Sampling interval of the table tennis task (100 Hz, as in the paper).
pub const TENNIS_DT: f64 = 0.01;

/// Label indices of [`table_tennis`].
const WAIT: usize = 0;
const FOREHAND: usize = 1;
const BACKHAND: usize = 2;

/// Rest posture of the arm (radians).
const REST: [f64; 7] = [0.0, 0.4, 0.0, 1.6, 0.0, 0.3, 0.0];
/// Backswing and follow-through poses relative to rest.
const FOREHAND_POSES: [[f64; 7]; 2] = [
    [0.6, -0.1, 0.3, -0.4, 0.5, 0.2, -0.3],
    [-0.7, 0.2, -0.4, 0.3, -0.6, -0.3, 0.4],
];
const BACKHAND_POSES: [[f64; 7]; 2] = [
    [-0.7, 0.05, -0.5, -0.3, -0.9, -0.1, 0.5],
    [0.6, 0.15, 0.4, 0.2, 0.7, 0.3, -0.4],
];

/// The built-in table tennis task (paper, "Robot Table Tennis"): 16 demonstrations of a 7-DoF
/// arm (columns `joint_1` … `joint_7`, radians, 100 Hz) returning balls, with 20 forehand and
/// 26 backhand swings distributed in random order over the demonstrations (2–4 swings each).
/// Every demonstration starts and ends with a waiting period; waits have random lengths
/// (1.2–3.2 s) and drift slowly (a few hundredths of a radian), swings are three overlapping
/// sub-movements (backswing, hit and follow-through, return) of about 1.2 s with per-swing
/// variation of amplitude, pose and timing. Noise: 1 mrad per joint.
///
/// Ground truth: segments alternate wait / swing; `label_names = ["wait", "forehand",
/// "backhand"]`. Cuts are at the start and end of every swing; each cut's window
/// (`true_cut_windows`) runs from the swing's start while its first sub-movement is below 5 %
/// of its peak speed (and to its end from where the last one falls below it): a cut there
/// separates the same wait and swing. Deterministic for a seed.
pub fn table_tennis(seed: u64) -> Task {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut swings: Vec<usize> = std::iter::repeat_n(FOREHAND, 20)
        .chain(std::iter::repeat_n(BACKHAND, 26))
        .collect();
    swings.shuffle(&mut rng);
    // 16 demonstrations with 2–4 swings each, 46 in total.
    let mut counts = [2_usize; 16];
    let mut extra = swings.len() - counts.iter().sum::<usize>();
    while extra > 0 {
        let index = rng.random_range(0..counts.len());
        if counts[index] < 4 {
            counts[index] += 1;
            extra -= 1;
        }
    }
    let mut demonstrations = Vec::with_capacity(16);
    let mut next = 0;
    for (index, &count) in counts.iter().enumerate() {
        let kinds = &swings[next..next + count];
        next += count;
        demonstrations.push(demonstration(index, kinds, &mut rng));
    }
    Task {
        name: "table_tennis".into(),
        demonstrations,
        label_names: vec!["wait".into(), "forehand".into(), "backhand".into()],
    }
}

/// [`table_tennis`] with the ground truth the paper's table tennis experiment asks for: one
/// segment per swing, the waiting periods split at their middle between the neighbouring
/// swings (the first and last waits belong to the first and last swing), and each true cut's
/// window (`true_cut_windows`) is its whole wait: a cut anywhere in it separates the same two
/// swings. The middle of the wait is where our "all joints below a velocity threshold"
/// heuristic puts its cuts, so a wait cannot be a segment of its own. (The paper reports four
/// primitives, forehand, backhand and two waiting ones: its candidates allowed waits as
/// segments; [`table_tennis`] has waits as segments of their own, with one label.) `label_names = ["forehand", "backhand"]`.
pub fn table_tennis_swings(seed: u64) -> Task {
    let mut task = table_tennis(seed);
    for demo in &mut task.demonstrations {
        let cuts = demo.true_cuts.take().unwrap_or_default();
        let labels = demo.segment_labels.take().unwrap_or_default();
        // Segments alternate wait, swing, wait, …, wait: wait k (k ≥ 1) spans
        // cuts[2k-1] ..= cuts[2k] for the interior waits.
        let interior_waits = labels.len().saturating_sub(1) / 2;
        let middles = (1..interior_waits)
            .map(|k| (cuts[2 * k - 1] + cuts[2 * k]) / 2)
            .collect();
        let waits = (1..interior_waits)
            .map(|k| (cuts[2 * k - 1], cuts[2 * k]))
            .collect();
        let swings = labels
            .iter()
            .filter(|&&l| l != WAIT)
            .map(|&l| l - FOREHAND)
            .collect();
        demo.true_cuts = Some(middles);
        demo.true_cut_windows = Some(waits);
        demo.segment_labels = Some(swings);
    }
    task.name = "table_tennis".into();
    task.label_names = vec!["forehand".into(), "backhand".into()];
    task
}

fn demonstration(index: usize, kinds: &[usize], rng: &mut StdRng) -> Demonstration {
    let drift = Normal::new(0.0, 0.012).expect("valid");
    let pose_jitter = Normal::new(0.0, 0.05).expect("valid");
    let start: Vec<f64> = REST.iter().map(|&q| q + drift.sample(rng)).collect();
    let mut current = start.clone();
    let mut movements = Vec::new();
    let mut time = 0.0;
    let mut cut_times = Vec::new();
    // Each true cut's window in seconds: where the arm moves at under `ONSET` of the swing's
    // first (or last) sub-movement's peak speed, next to the swing's start (or end).
    let mut windows = Vec::new();
    let onset = onset_fraction(ONSET);
    let mut labels = Vec::new();
    let mut wait = |time: &mut f64, current: &mut Vec<f64>, rng: &mut StdRng| {
        let duration = rng.random_range(1.2..3.2);
        let target: Vec<f64> = REST.iter().map(|&q| q + drift.sample(rng)).collect();
        let displacement: Vec<f64> = target
            .iter()
            .zip(current.iter())
            .map(|(t, c)| t - c)
            .collect();
        movements.push(SubMovement {
            start: *time,
            duration,
            displacement,
        });
        *current = target;
        *time += duration;
    };
    let mut swing_movements = Vec::new();
    for &kind in kinds {
        wait(&mut time, &mut current, rng);
        labels.push(WAIT);
        cut_times.push(time);
        let swing_start = time;
        let poses = if kind == FOREHAND {
            FOREHAND_POSES
        } else {
            BACKHAND_POSES
        };
        let amplitude = rng.random_range(0.85..1.15);
        let targets: Vec<Vec<f64>> = vec![
            (0..7)
                .map(|j| REST[j] + amplitude * poses[0][j] + pose_jitter.sample(rng))
                .collect(),
            (0..7)
                .map(|j| REST[j] + amplitude * poses[1][j] + pose_jitter.sample(rng))
                .collect(),
            (0..7).map(|j| REST[j] + drift.sample(rng)).collect(),
        ];
        let durations = [
            rng.random_range(0.35..0.5),
            rng.random_range(0.25..0.35),
            rng.random_range(0.5..0.7),
        ];
        let mut t = time;
        let mut end: f64 = time;
        for (target, duration) in targets.iter().zip(durations) {
            let displacement: Vec<f64> = target.iter().zip(&current).map(|(a, b)| a - b).collect();
            swing_movements.push(SubMovement {
                start: t,
                duration,
                displacement,
            });
            end = end.max(t + duration);
            t += 0.75 * duration;
            current = target.clone();
        }
        labels.push(kind);
        cut_times.push(end);
        windows.push((swing_start, swing_start + onset * durations[0]));
        windows.push((end - onset * durations[2], end));
        time = end;
    }
    wait(&mut time, &mut current, rng);
    labels.push(WAIT);
    movements.extend(swing_movements);
    let samples = samples_until(time, TENNIS_DT);
    let mut data = render(&start, &movements, samples, TENNIS_DT);
    add_noise(&mut data, 1e-3, rng);
    Demonstration {
        trajectory: Trajectory {
            name: format!("tennis_{:02}", index + 1),
            columns: (1..=7).map(|j| format!("joint_{j}")).collect(),
            data,
            dt: TENNIS_DT,
        },
        true_cuts: Some(
            cut_times
                .iter()
                .map(|&t| interior_index(t, TENNIS_DT, samples))
                .collect(),
        ),
        true_cut_windows: Some(interior_windows(&windows, TENNIS_DT, samples)),
        segment_labels: Some(labels),
        candidate_cuts: None,
    }
}

/// Speed, as a fraction of the sub-movement's peak, below which the arm counts as still at a
/// swing's start or end ([`table_tennis`]'s cut windows).
const ONSET: f64 = 0.05;

/// The fraction `τ` of a minimum-jerk sub-movement's duration at its start (and, by symmetry,
/// its end) during which its speed is below `fraction` of its peak: the speed profile is
/// `30 τ² (1 − τ)²` with peak `15/8` at `τ = 1/2`, so `τ (1 − τ) = sqrt(fraction / 16)`.
fn onset_fraction(fraction: f64) -> f64 {
    let product = (fraction / 16.0).sqrt();
    0.5 * (1.0 - (1.0 - 4.0 * product).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_onset_is_where_minimum_jerk_speed_reaches_the_fraction() {
        let speed = |t: f64| 30.0 * t * t * (1.0 - t) * (1.0 - t);
        for fraction in [0.01, 0.05, 0.2] {
            let tau = onset_fraction(fraction);
            assert!(tau > 0.0 && tau < 0.5);
            assert!(
                (speed(tau) / speed(0.5) - fraction).abs() < 1e-12,
                "{fraction}"
            );
        }
    }

    #[test]
    fn every_true_cut_lies_in_its_window_at_the_swing_side() {
        let task = table_tennis(1);
        for demo in &task.demonstrations {
            let cuts = demo.true_cuts.as_ref().unwrap();
            let windows = demo.true_cut_windows.as_ref().unwrap();
            assert_eq!(cuts.len(), windows.len());
            for (i, (&cut, &(first, last))) in cuts.iter().zip(windows).enumerate() {
                assert!(
                    first <= cut && cut <= last,
                    "{cut} outside {first}..={last}"
                );
                // A swing's start window opens at its cut, its end window closes at it.
                if i % 2 == 0 {
                    assert_eq!(first, cut);
                } else {
                    assert_eq!(last, cut);
                }
                assert!(last - first <= 5, "a window of {} rows", last - first);
            }
        }
    }
}
