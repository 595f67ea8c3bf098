//! Generators whose answer is known exactly: every demonstration carries its own candidate
//! cuts (the true cuts plus random false ones strictly inside the true segments), so the true
//! segmentation is one of the candidates' segmentations and a boundary F1 of 1 is reachable.
//!
//! Every segment is a primitive *shape*: overlapping minimum-jerk sub-movements on the
//! normalised time `[0, 1]`, scaled to the segment's duration and amplitude. Shapes are
//! displacements, so each segment starts where the previous one ended and the path is
//! continuous. A segment of `n` sample intervals starting at row `c` ends at row `c + n`, where
//! the next segment starts (the last one ends at the last row, `T − 1`).

use faer::Mat;
use probs::Trajectory;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};

use super::{SubMovement, add_noise, render};
use crate::{Demonstration, Task};

/// Sampling interval of [`unordered_primitives`], [`ordered_phases`] and [`swings_with_waits`]
/// (100 Hz).
pub const EXACT_DT: f64 = 0.01;

/// Standard deviation of the position noise (metres): 0.2 mm.
const NOISE: f64 = 2e-4;
/// Smallest distance (rows) of a false candidate to any other candidate and to the ends.
const MIN_GAP: usize = 5;

/// A primitive shape: sub-movements `(start, duration, displacement)` on the normalised time
/// `[0, 1]`, the last ending at 1.
type Shape = &'static [(f64, f64, &'static [f64])];

/// The two shapes of [`unordered_primitives`] (2-D, metres): a hook and a zigzag.
const STROKES: [Shape; 2] = [
    &[(0.0, 0.6, &[0.04, 0.015]), (0.35, 0.65, &[0.01, -0.04])],
    &[
        (0.0, 0.45, &[-0.01, 0.04]),
        (0.25, 0.5, &[-0.035, -0.01]),
        (0.55, 0.45, &[0.015, -0.02]),
    ],
];
/// Nominal lengths (sample intervals) of the [`STROKES`].
const STROKE_LENGTHS: [usize; 2] = [80, 110];

/// The four phases of [`ordered_phases`] (3-D, metres): reach, turn, lift, place.
const PHASES: [Shape; 4] = [
    &[
        (0.0, 0.7, &[0.15, 0.05, -0.05]),
        (0.4, 0.6, &[0.03, 0.04, -0.04]),
    ],
    &[
        (0.0, 0.4, &[0.0, 0.04, 0.02]),
        (0.2, 0.5, &[-0.04, 0.0, 0.02]),
        (0.5, 0.5, &[0.0, -0.05, -0.01]),
    ],
    &[
        (0.0, 0.6, &[0.0, 0.0, 0.12]),
        (0.3, 0.7, &[-0.06, 0.02, 0.02]),
    ],
    &[
        (0.0, 0.5, &[-0.08, -0.06, -0.04]),
        (0.3, 0.7, &[-0.04, -0.05, -0.07]),
    ],
];
/// Nominal lengths (sample intervals) of the [`PHASES`].
const PHASE_LENGTHS: [usize; 4] = [70, 100, 60, 120];

/// The two swings of [`swings_with_waits`] (3-D paddle position, metres): backswing, hit,
/// return to where the swing began.
const SWINGS: [Shape; 2] = [
    &[
        (0.0, 0.4, &[-0.25, 0.1, 0.05]),
        (0.3, 0.35, &[0.5, -0.05, 0.15]),
        (0.6, 0.4, &[-0.25, -0.05, -0.2]),
    ],
    &[
        (0.0, 0.35, &[0.2, -0.15, 0.0]),
        (0.25, 0.4, &[-0.45, 0.2, 0.1]),
        (0.55, 0.45, &[0.25, -0.05, -0.1]),
    ],
];
/// Nominal lengths (sample intervals) of the [`SWINGS`].
const SWING_LENGTHS: [usize; 2] = [100, 120];
/// Label of the waits in [`swings_with_waits`]; swing type `k` has label `k + 1`.
const WAIT: usize = 0;

/// Two primitives in random order (paper's question: does ProbS find primitives without a
/// sequence to lean on?). 12 demonstrations of 3–5 segments, each drawn i.i.d. and uniformly
/// from two 2-D strokes (columns `x`, `y`, metres, 100 Hz): a hook of 2 and a zigzag of 3
/// overlapping sub-movements. A segment of stroke `k` lasts `round(L_k · f)` sample intervals
/// with `L = [80, 110]` and `f` uniform in `[0.85, 1.15]`; its amplitude varies by a factor
/// uniform in `[0.9, 1.1]`; positions get 0.2 mm of noise.
///
/// Ground truth: the joins; `label_names = ["hook", "zigzag"]`. Candidates
/// (`candidate_cuts`): the true cuts and exactly two false cuts inside every true segment,
/// each at least 5 rows from any other candidate and from the ends. Deterministic for a seed.
pub fn unordered_primitives(seed: u64) -> Task {
    let mut rng = StdRng::seed_from_u64(seed);
    let demonstrations = (0..12)
        .map(|index| {
            let count = rng.random_range(3..=5);
            let labels: Vec<usize> = (0..count).map(|_| rng.random_range(0..2)).collect();
            let segments = labels
                .iter()
                .map(|&label| {
                    let length = varied(STROKE_LENGTHS[label], 0.15, &mut rng);
                    let amplitude = rng.random_range(0.9..=1.1);
                    (length, scaled(STROKES[label], amplitude))
                })
                .collect::<Vec<_>>();
            let name = format!("unordered_{:02}", index + 1);
            demonstration(name, &["x", "y"], &segments, labels, 2..=2, &mut rng)
        })
        .collect();
    Task {
        name: "unordered_primitives".into(),
        demonstrations,
        label_names: vec!["hook".into(), "zigzag".into()],
    }
}

/// Four phases in a fixed order A → B → C → D (reach, turn, lift, place; 3-D, columns `x`,
/// `y`, `z`, metres, 100 Hz), 10 demonstrations. Phase `k` lasts `round(L_k · f)` sample
/// intervals with `L = [70, 100, 60, 120]` and `f` uniform in `[0.75, 1.25]`, drawn
/// independently per phase; amplitudes vary by a factor uniform in `[0.9, 1.1]`; 0.2 mm of
/// noise.
///
/// Ground truth: the three phase changes, labels always `0, 1, 2, 3` (`label_names = ["reach",
/// "turn", "lift", "place"]`). Candidates: the true cuts and exactly two false cuts inside
/// every phase (at least 5 rows from any other candidate). Deterministic for a seed.
pub fn ordered_phases(seed: u64) -> Task {
    let mut rng = StdRng::seed_from_u64(seed);
    let demonstrations = (0..10)
        .map(|index| {
            let segments = (0..PHASES.len())
                .map(|phase| {
                    let length = varied(PHASE_LENGTHS[phase], 0.25, &mut rng);
                    let amplitude = rng.random_range(0.9..=1.1);
                    (length, scaled(PHASES[phase], amplitude))
                })
                .collect::<Vec<_>>();
            let name = format!("phases_{:02}", index + 1);
            let labels = (0..PHASES.len()).collect();
            demonstration(name, &["x", "y", "z"], &segments, labels, 2..=2, &mut rng)
        })
        .collect();
    Task {
        name: "ordered_phases".into(),
        demonstrations,
        label_names: vec!["reach".into(), "turn".into(), "lift".into(), "place".into()],
    }
}

/// Swings between waits, like table tennis (3-D paddle position, columns `x`, `y`, `z`,
/// metres, 100 Hz): 12 demonstrations, each wait, swing, wait, …, wait with 2–4 swings. A wait
/// lasts a uniform 50–120 sample intervals and drifts slowly (one sub-movement of about 3 mm
/// per axis); a swing is a forehand or a backhand (fair coin), three overlapping sub-movements
/// (backswing, hit, return) of `round(L_k · f)` sample intervals with `L = [100, 120]` and `f`
/// uniform in `[0.85, 1.15]`, amplitude factor uniform in `[0.9, 1.1]`; 0.2 mm of noise.
///
/// Ground truth: every swing's start and end; `label_names = ["wait", "forehand",
/// "backhand"]` (the waits are one primitive). Candidates: the true cuts and one or two false
/// cuts inside every segment (at least 5 rows from any other candidate). Deterministic for a
/// seed.
pub fn swings_with_waits(seed: u64) -> Task {
    let mut rng = StdRng::seed_from_u64(seed);
    let drift = Normal::new(0.0, 0.003).expect("valid standard deviation");
    let demonstrations = (0..12)
        .map(|index| {
            let swings = rng.random_range(2..=4);
            let mut labels = vec![WAIT];
            for _ in 0..swings {
                labels.push(rng.random_range(0..2) + 1);
                labels.push(WAIT);
            }
            let segments = labels
                .iter()
                .map(|&label| {
                    if label == WAIT {
                        let length = rng.random_range(50..=120);
                        let displacement = (0..3).map(|_| drift.sample(&mut rng)).collect();
                        (length, vec![(0.0, 1.0, displacement)])
                    } else {
                        let length = varied(SWING_LENGTHS[label - 1], 0.15, &mut rng);
                        let amplitude = rng.random_range(0.9..=1.1);
                        (length, scaled(SWINGS[label - 1], amplitude))
                    }
                })
                .collect::<Vec<_>>();
            let name = format!("swings_{:02}", index + 1);
            demonstration(name, &["x", "y", "z"], &segments, labels, 1..=2, &mut rng)
        })
        .collect();
    Task {
        name: "swings_with_waits".into(),
        demonstrations,
        label_names: vec!["wait".into(), "forehand".into(), "backhand".into()],
    }
}

/// A segment's sub-movements on the normalised time: `(start, duration, displacement)`.
type Movements = Vec<(f64, f64, Vec<f64>)>;

/// `nominal · f` rounded, `f` uniform in `[1 − spread, 1 + spread]`.
fn varied(nominal: usize, spread: f64, rng: &mut StdRng) -> usize {
    (nominal as f64 * rng.random_range(1.0 - spread..=1.0 + spread)).round() as usize
}

/// The shape's sub-movements with every displacement scaled by `amplitude`.
fn scaled(shape: Shape, amplitude: f64) -> Movements {
    shape
        .iter()
        .map(|&(start, duration, displacement)| {
            let displacement = displacement.iter().map(|d| amplitude * d).collect();
            (start, duration, displacement)
        })
        .collect()
}

/// Renders `segments` (length in sample intervals, movements) back to back from the origin,
/// adds noise and draws `false_cuts` false candidates inside every segment.
fn demonstration(
    name: String,
    columns: &[&str],
    segments: &[(usize, Movements)],
    labels: Vec<usize>,
    false_cuts: std::ops::RangeInclusive<usize>,
    rng: &mut StdRng,
) -> Demonstration {
    let mut movements = Vec::new();
    let mut bounds = vec![0];
    for (length, parts) in segments {
        let start = *bounds.last().expect("bounds start with 0");
        let (origin, duration) = (start as f64 * EXACT_DT, *length as f64 * EXACT_DT);
        movements.extend(parts.iter().map(|(at, lasting, displacement)| SubMovement {
            start: origin + at * duration,
            duration: lasting * duration,
            displacement: displacement.clone(),
        }));
        bounds.push(start + length);
    }
    let samples = bounds.last().expect("bounds start with 0") + 1;
    let mut data: Mat<f64> = render(&vec![0.0; columns.len()], &movements, samples, EXACT_DT);
    add_noise(&mut data, NOISE, rng);
    let mut candidates = Vec::new();
    for (index, pair) in bounds.windows(2).enumerate() {
        if index > 0 {
            candidates.push(pair[0]);
        }
        let count = rng.random_range(false_cuts.clone());
        candidates.extend(false_candidates(pair[0], pair[1], count, rng));
    }
    let true_cuts = bounds[1..bounds.len() - 1].to_vec();
    Demonstration {
        trajectory: Trajectory {
            name,
            columns: columns.iter().map(|c| c.to_string()).collect(),
            data,
            dt: EXACT_DT,
        },
        true_cuts: Some(true_cuts),
        true_cut_windows: None,
        segment_labels: Some(labels),
        candidate_cuts: Some(candidates),
    }
}

/// `count` increasing rows in `start + MIN_GAP ..= end − MIN_GAP`, pairwise at least `MIN_GAP`
/// apart (rejection sampling; the segments are long enough for it to end quickly).
fn false_candidates(start: usize, end: usize, count: usize, rng: &mut StdRng) -> Vec<usize> {
    assert!(
        end >= start + (count + 1) * MIN_GAP,
        "segment {start}..{end} too short for {count} false cuts"
    );
    loop {
        let mut rows: Vec<usize> = (0..count)
            .map(|_| rng.random_range(start + MIN_GAP..=end - MIN_GAP))
            .collect();
        rows.sort_unstable();
        if rows.windows(2).all(|pair| pair[1] >= pair[0] + MIN_GAP) {
            return rows;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_end_at_one_and_swings_return() {
        for shape in STROKES.iter().chain(&PHASES).chain(&SWINGS) {
            let end = shape.iter().map(|(s, d, _)| s + d).fold(0.0, f64::max);
            assert!((end - 1.0).abs() < 1e-12, "shape ends at {end}");
            assert_eq!(shape[0].0, 0.0);
        }
        for shape in SWINGS {
            for d in 0..3 {
                let net: f64 = shape.iter().map(|(_, _, x)| x[d]).sum();
                assert!(net.abs() < 1e-12, "swing does not return: {net}");
            }
        }
    }

    #[test]
    fn false_candidates_keep_their_distance() {
        let mut rng = StdRng::seed_from_u64(3);
        for _ in 0..200 {
            let rows = false_candidates(40, 80, 2, &mut rng);
            assert_eq!(rows.len(), 2);
            assert!(rows[0] >= 45 && rows[1] <= 75 && rows[1] >= rows[0] + MIN_GAP);
        }
    }
}
