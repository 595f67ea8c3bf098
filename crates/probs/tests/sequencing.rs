//! Using a learned library (issue 9): the transition table, sampled sequences, and executed
//! trajectories — through their via points, continuous at the junctions, inside the primitives'
//! 2σ bands where unconditioned — for hand-made and learned (also translation-invariant)
//! libraries.

mod common;

use faer::Mat;
use probseg::sequencing::{Executed, Execution, SequenceVia, Transitions, execute, execute_at};
use probseg::{
    AssignedSegment, DurationStats, Error, FORMAT_VERSION, Library, Model, Params, Preprocessing,
    Primitive, TrajectorySegmentation,
};
use promp::{Promp, RbfBasis};
use proptest::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use std::collections::BTreeMap;
use std::sync::OnceLock;

/// A via point with standard deviation 0 is reached by the conditioned mean within this
/// distance (data units).
const MEAN_VIA_TOLERANCE: f64 = 1e-8;
/// … and by a conditioned sample within this distance (its spread is `√(1e-10 σ²_d)`).
const SAMPLE_VIA_TOLERANCE: f64 = 5e-6;
/// The next primitive, extrapolated back from its first four rows (cubic), meets the junction
/// row within this distance (data units, 401 rows per primitive).
const POSITION_TOLERANCE: f64 = 1e-5;
/// Second-order one-sided velocity estimates (per row) on both sides of a junction agree within
/// this fraction of the larger one plus [`VELOCITY_FLOOR`].
const VELOCITY_RELATIVE: f64 = 0.02;
/// Absolute slack of the velocity comparison (data units per row).
const VELOCITY_FLOOR: f64 = 1e-5;
/// Rows per primitive for the precise continuity checks.
const ROWS: usize = 401;

// ----------------------------------------------------------------------------------------------
// Fixtures

fn segmentation(primitives: &[usize]) -> TrajectorySegmentation {
    TrajectorySegmentation {
        cuts: (1..primitives.len()).map(|i| i * 10).collect(),
        segments: primitives
            .iter()
            .enumerate()
            .map(|(i, &primitive)| AssignedSegment {
                start: i * 10,
                end: (i + 1) * 10,
                primitive,
            })
            .collect(),
        log_likelihood: 0.0,
    }
}

/// A 2-D library made by hand, in a scaled and shifted learning space: primitive 0 ramps up in
/// `x` and down in `y` (non-zero end velocity), primitive 1 is flat, primitive 2 (no segments)
/// bends. Weight covariance: independent `0.02` per weight plus a shared level `0.05` per
/// dimension.
fn hand_library() -> Library {
    let basis = RbfBasis::new(8, 1.0).unwrap();
    let b = basis.count();
    let ramp: Vec<f64> = (0..b).map(|i| basis.centre(i)).collect();
    let mean0: Vec<f64> = ramp
        .iter()
        .copied()
        .chain(ramp.iter().map(|c| -c))
        .collect();
    let mean1 = vec![0.0; 2 * b];
    let mean2: Vec<f64> = ramp
        .iter()
        .map(|c| c * c)
        .chain(ramp.iter().map(|c| (3.0 * c).sin()))
        .collect();
    let covariance = Mat::from_fn(2 * b, 2 * b, |i, j| {
        let same_dimension = i / b == j / b;
        (if i == j { 0.02 } else { 0.0 }) + if same_dimension { 0.05 } else { 0.0 }
    });
    let promp = |mean: Vec<f64>| {
        Promp::new(basis.clone(), 2, mean, covariance.clone(), vec![1e-4, 1e-4]).unwrap()
    };
    let segmentations = [segmentation(&[0, 1]), segmentation(&[0, 1, 0, 1])];
    Library {
        format_version: FORMAT_VERSION,
        columns: vec!["x".into(), "y".into()],
        dt: 0.01,
        preprocessing: Preprocessing {
            offset: vec![0.5, -1.0],
            scale: vec![2.0, 0.5],
        },
        basis: basis.clone(),
        ridge: 1e-6,
        scorer: probseg::SegmentScorer {
            likelihood: probseg::Likelihood::PerStep,
            weight: 1.0,
            translation_invariant: false,
            residual_noise: Vec::new(),
            fine: None,
        },
        primitives: vec![
            Primitive {
                weight: 0.5,
                promp: promp(mean0),
                duration: DurationStats::from_lengths(&[298, 302]),
            },
            Primitive {
                weight: 0.4,
                promp: promp(mean1),
                duration: DurationStats::from_lengths(&[200]),
            },
            Primitive {
                weight: 0.1,
                promp: promp(mean2),
                duration: DurationStats::default(),
            },
        ],
        transitions: Transitions::count(3, &segmentations).unwrap(),
        semi_markov: None,
        training: vec![],
        application: Default::default(),
    }
}

/// ProbS fitted once per process on a small synthetic task.
fn fitted(translation_invariant: bool) -> &'static Model {
    static PLAIN: OnceLock<Model> = OnceLock::new();
    static RELATIVE: OnceLock<Model> = OnceLock::new();
    let cell = if translation_invariant {
        &RELATIVE
    } else {
        &PLAIN
    };
    cell.get_or_init(|| {
        let task = common::synthetic(6, 3, 21);
        let cuts = task.cuts();
        Params::default()
            .seed(2)
            .translation_invariant(translation_invariant)
            .fit(&task.trajectories, &cuts)
            .unwrap()
            .probs
    })
}

fn via(index: usize, phase: f64, position: &[f64]) -> SequenceVia {
    SequenceVia {
        index,
        phase,
        position: position.to_vec(),
        std: 0.0,
    }
}

fn execution(mean: bool, rows: Option<usize>) -> Execution {
    Execution {
        mean,
        rows,
        ..Execution::default()
    }
}

/// Row of a via point when every primitive has `rows` rows.
fn via_row(via: &SequenceVia, rows: usize) -> usize {
    let row = via.phase * (rows - 1) as f64;
    assert!((row - row.round()).abs() < 1e-9, "via phase not on a row");
    via.index * (rows - 1) + row.round() as usize
}

fn assert_through_vias(executed: &Executed, vias: &[SequenceVia], rows: usize, tolerance: f64) {
    for v in vias {
        let t = via_row(v, rows);
        for (d, &target) in v.position.iter().enumerate() {
            let got = executed.trajectory[(t, d)];
            assert!(
                (got - target).abs() <= tolerance,
                "via {v:?}: row {t} dimension {d} is {got}, wanted {target} ± {tolerance}"
            );
        }
    }
}

/// Velocity per row at row `j` estimated from rows `j−2 ..= j` and from rows `j ..= j+2`.
fn one_sided_velocities(m: &Mat<f64>, j: usize, d: usize) -> (f64, f64) {
    let left = (3.0 * m[(j, d)] - 4.0 * m[(j - 1, d)] + m[(j - 2, d)]) / 2.0;
    let right = (-3.0 * m[(j, d)] + 4.0 * m[(j + 1, d)] - m[(j + 2, d)]) / 2.0;
    (left, right)
}

/// Largest velocity mismatch at the junctions, relative to the tolerance (≤ 1 passes), and the
/// position check of every junction.
fn junction_velocity_error(executed: &Executed) -> f64 {
    let m = &executed.trajectory;
    let mut worst: f64 = 0.0;
    for &j in &executed.starts[1..] {
        for d in 0..m.ncols() {
            let (left, right) = one_sided_velocities(m, j, d);
            let allowed = VELOCITY_RELATIVE * left.abs().max(right.abs()) + VELOCITY_FLOOR;
            worst = worst.max((left - right).abs() / allowed);
        }
    }
    worst
}

fn assert_continuous(executed: &Executed, velocity: bool) {
    let m = &executed.trajectory;
    for &j in &executed.starts[1..] {
        for d in 0..m.ncols() {
            let back =
                4.0 * m[(j + 1, d)] - 6.0 * m[(j + 2, d)] + 4.0 * m[(j + 3, d)] - m[(j + 4, d)];
            assert!(
                (back - m[(j, d)]).abs() <= POSITION_TOLERANCE,
                "junction row {j}, dimension {d}: the next primitive starts at {back}, the \
                 previous ends at {}",
                m[(j, d)]
            );
        }
    }
    if velocity {
        let error = junction_velocity_error(executed);
        assert!(error <= 1.0, "velocity mismatch {error} × tolerance");
    }
}

fn config_name(result: Result<impl std::fmt::Debug, Error>) -> &'static str {
    match result {
        Err(Error::Config { name, .. }) => name,
        other => panic!("expected a configuration error, got {other:?}"),
    }
}

// ----------------------------------------------------------------------------------------------
// The transition table

#[test]
fn transition_table_of_known_segmentations_is_exact() {
    // Start = end = state 3.
    let segmentations = [
        segmentation(&[0, 1, 0]),
        segmentation(&[0, 2]),
        segmentation(&[2]),
        segmentation(&[]),
    ];
    let table = Transitions::count(3, &segmentations).unwrap();
    #[rustfmt::skip]
    let expected = [
        // to: 0    1    2    end
        [0.0, 1.0, 1.0, 1.0], // from 0
        [1.0, 0.0, 0.0, 0.0], // from 1
        [0.0, 0.0, 0.0, 2.0], // from 2
        [2.0, 0.0, 1.0, 0.0], // from start
    ];
    assert_eq!(table.primitives, 3);
    for (from, row) in expected.iter().enumerate() {
        for (to, &count) in row.iter().enumerate() {
            assert_eq!(table.get(from, to), count, "{from} → {to}");
        }
    }
    // Probabilities, by hand.
    let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
    let third = 1.0 / 3.0;
    assert!(close(
        &table.probabilities(0, 0.0).unwrap(),
        &[0.0, third, third, third]
    ));
    assert!(close(
        &table.probabilities(3, 0.0).unwrap(),
        &[2.0 * third, 0.0, third, 0.0]
    ));
    // Smoothing 1: the start row is (3, 1, 2, 0) / 6, row 1 is (2, 1, 1, 1) / 5.
    assert!(close(
        &table.probabilities(3, 1.0).unwrap(),
        &[0.5, 1.0 / 6.0, third, 0.0]
    ));
    assert!(close(
        &table.probabilities(1, 1.0).unwrap(),
        &[0.4, 0.2, 0.2, 0.2]
    ));
    for smoothing in [0.0, 0.1, 1.0, 7.5] {
        for from in 0..=3 {
            let p = table.probabilities(from, smoothing).unwrap();
            assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            assert!(p.iter().all(|&x| x >= 0.0));
            assert_eq!(
                p[3] == 0.0,
                from == 3 || table.get(from, 3) + smoothing == 0.0
            );
        }
    }
    // A primitive never seen has no way out without smoothing, a uniform one with it.
    let wider = Transitions::count(4, &segmentations).unwrap();
    assert_eq!(wider.probabilities(3, 0.0).unwrap(), vec![0.0; 5]);
    assert_eq!(wider.probabilities(3, 2.0).unwrap(), vec![0.2; 5]);
    // Bad input.
    assert_eq!(
        config_name(Transitions::count(2, &segmentations)),
        "segmentation"
    );
    assert_eq!(config_name(table.probabilities(4, 0.0)), "transitions");
    assert_eq!(config_name(table.probabilities(0, -1.0)), "smoothing");
    assert_eq!(config_name(table.probabilities(0, f64::NAN)), "smoothing");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Flow conservation: every occurrence of a primitive has one transition in and one out, and
    /// every non-empty segmentation one start and one end; rows with counts sum to 1.
    #[test]
    fn transition_counts_conserve_flow(
        sequences in prop::collection::vec(prop::collection::vec(0usize..4, 0..7), 0..12),
        smoothing in 0.0f64..3.0,
    ) {
        let segmentations: Vec<_> = sequences.iter().map(|s| segmentation(s)).collect();
        let table = Transitions::count(4, &segmentations).unwrap();
        let out = |from: usize| (0..=4).map(|to| table.get(from, to)).sum::<f64>();
        let into = |to: usize| (0..=4).map(|from| table.get(from, to)).sum::<f64>();
        let nonempty = sequences.iter().filter(|s| !s.is_empty()).count() as f64;
        prop_assert_eq!(out(4), nonempty);
        prop_assert_eq!(into(4), nonempty);
        prop_assert_eq!(table.get(4, 4), 0.0);
        for k in 0..4 {
            let occurrences = sequences.iter().flatten().filter(|&&p| p == k).count() as f64;
            prop_assert_eq!(out(k), occurrences);
            prop_assert_eq!(into(k), occurrences);
        }
        for from in 0..=4 {
            for s in [0.0, smoothing] {
                let p = table.probabilities(from, s).unwrap();
                let total: f64 = p.iter().sum();
                if out(from) + s > 0.0 {
                    prop_assert!((total - 1.0).abs() < 1e-12);
                } else {
                    prop_assert_eq!(total, 0.0);
                }
            }
        }
    }
}

/// Probability of `sequence` under the table (start → … → end), brute force.
fn sequence_probability(table: &Transitions, sequence: &[usize], smoothing: f64) -> f64 {
    let k = table.primitives;
    let mut state = k;
    let mut p = 1.0;
    for &next in sequence.iter().chain(std::iter::once(&k)) {
        p *= table.probabilities(state, smoothing).unwrap()[next];
        state = next;
    }
    p
}

fn all_sequences(k: usize, max_length: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let mut frontier: Vec<Vec<usize>> = vec![vec![]];
    for _ in 0..max_length {
        frontier = frontier
            .iter()
            .flat_map(|s| {
                (0..k).map(move |j| {
                    let mut s = s.clone();
                    s.push(j);
                    s
                })
            })
            .collect();
        out.extend(frontier.iter().cloned());
    }
    out
}

#[test]
fn sampled_sequences_follow_the_table_within_the_length_limit() {
    // 0 ↔ 1 cycles; only 0 ends; 2 is never seen.
    let table = Transitions::count(
        3,
        &[
            segmentation(&[0, 1, 0]),
            segmentation(&[0]),
            segmentation(&[0, 1, 0, 1, 0]),
            segmentation(&[1, 0]),
        ],
    )
    .unwrap();
    let max_length = 4;
    let draws = 20_000;
    let mut rng = StdRng::seed_from_u64(9);
    let mut frequencies: BTreeMap<Vec<usize>, usize> = BTreeMap::new();
    for _ in 0..draws {
        let sequence = table.sample_sequence(&mut rng, 0.0, max_length).unwrap();
        assert!(!sequence.is_empty() && sequence.len() <= max_length);
        let mut state = 3;
        for &next in sequence.iter().chain(std::iter::once(&3)) {
            assert!(
                table.get(state, next) > 0.0,
                "{sequence:?}: unseen transition {state} → {next}"
            );
            state = next;
        }
        *frequencies.entry(sequence).or_default() += 1;
    }
    // Against the brute-force distribution of all sequences of at most max_length primitives.
    let candidates = all_sequences(3, max_length);
    let total: f64 = candidates
        .iter()
        .map(|s| sequence_probability(&table, s, 0.0))
        .sum();
    for s in &candidates {
        let p = sequence_probability(&table, s, 0.0) / total;
        let seen = *frequencies.get(s).unwrap_or(&0) as f64 / draws as f64;
        let sigma = (p * (1.0 - p) / draws as f64).sqrt();
        assert!(
            (seen - p).abs() <= 4.0 * sigma + 1e-12,
            "{s:?}: frequency {seen}, probability {p}"
        );
    }
    // With smoothing every primitive shows up, still within the limit, matching brute force.
    let smoothing = 0.5;
    let mut rng = StdRng::seed_from_u64(10);
    let mut frequencies: BTreeMap<Vec<usize>, usize> = BTreeMap::new();
    for _ in 0..draws {
        let sequence = table
            .sample_sequence(&mut rng, smoothing, max_length)
            .unwrap();
        assert!(!sequence.is_empty() && sequence.len() <= max_length);
        *frequencies.entry(sequence).or_default() += 1;
    }
    assert!(frequencies.keys().any(|s| s.contains(&2)));
    let total: f64 = candidates
        .iter()
        .map(|s| sequence_probability(&table, s, smoothing))
        .sum();
    for s in &candidates {
        let p = sequence_probability(&table, s, smoothing) / total;
        let seen = *frequencies.get(s).unwrap_or(&0) as f64 / draws as f64;
        let sigma = (p * (1.0 - p) / draws as f64).sqrt();
        assert!((seen - p).abs() <= 4.0 * sigma + 1e-12, "{s:?}");
    }
}

#[test]
fn sequence_sampling_is_deterministic_and_checked() {
    let library = hand_library();
    let draw = |seed: u64| -> Vec<Vec<usize>> {
        let mut rng = StdRng::seed_from_u64(seed);
        (0..50)
            .map(|_| {
                library
                    .transitions
                    .sample_sequence(&mut rng, 0.2, 8)
                    .unwrap()
            })
            .collect()
    };
    assert_eq!(draw(3), draw(3));
    assert_ne!(draw(3), draw(4));
    let mut rng = StdRng::seed_from_u64(0);
    let empty = Transitions::count(2, &[]).unwrap();
    assert_eq!(
        config_name(empty.sample_sequence(&mut rng, 0.0, 5)),
        "transitions"
    );
    assert!(empty.sample_sequence(&mut rng, 1.0, 5).is_ok());
    // Every sequence seen is three long: none fits in two.
    let long = Transitions::count(3, &[segmentation(&[0, 1, 2])]).unwrap();
    assert_eq!(
        config_name(long.sample_sequence(&mut rng, 0.0, 2)),
        "transitions"
    );
    assert_eq!(
        long.sample_sequence(&mut rng, 0.0, 3).unwrap(),
        vec![0, 1, 2]
    );
    assert_eq!(
        config_name(long.sample_sequence(&mut rng, 0.0, 0)),
        "max_length"
    );
    assert_eq!(
        config_name(long.sample_sequence(&mut rng, -0.5, 3)),
        "smoothing"
    );
}

#[test]
fn learned_table_counts_the_most_probable_segmentations() {
    let model = fitted(false);
    let library = &model.library;
    let k = library.len();
    assert!(k >= 2, "the synthetic task has three primitives");
    let mut counts = vec![vec![0.0; k + 1]; k + 1];
    for s in &model.segmentations {
        let mut from = k;
        for segment in &s.segments {
            counts[from][segment.primitive] += 1.0;
            from = segment.primitive;
        }
        counts[from][k] += 1.0;
    }
    for (from, row) in counts.iter().enumerate() {
        for (to, &c) in row.iter().enumerate() {
            assert_eq!(library.transitions.get(from, to), c, "{from} → {to}");
        }
    }
    // Sampled sequences of the learned table use seen transitions only, and execute
    // continuously.
    let mut rng = StdRng::seed_from_u64(5);
    for _ in 0..20 {
        let sequence = library
            .transitions
            .sample_sequence(&mut rng, 0.0, 6)
            .unwrap();
        let mut state = k;
        for &next in sequence.iter().chain(std::iter::once(&k)) {
            assert!(library.transitions.get(state, next) > 0.0);
            state = next;
        }
        if sequence.len() > 1 {
            let executed = execute(
                library,
                &sequence,
                &[],
                &execution(false, Some(ROWS)),
                &mut rng,
            )
            .unwrap();
            assert_continuous(&executed, true);
        }
    }
}

// ----------------------------------------------------------------------------------------------
// Via points: parsing and checking

#[test]
fn via_points_parse_and_reject_bad_text() {
    let v: SequenceVia = "1:0.5:0.25,-3".parse().unwrap();
    assert_eq!(v, via(1, 0.5, &[0.25, -3.0]));
    let v: SequenceVia = " 2 : 1 : 4 ".parse().unwrap();
    assert_eq!(v, via(2, 1.0, &[4.0]));
    let v: SequenceVia = "0:0:1e-3, 2, 3".parse().unwrap();
    assert_eq!(v, via(0, 0.0, &[1e-3, 2.0, 3.0]));
    for bad in [
        "",
        "1",
        "1:0.5",
        "a:0.5:1",
        "-1:0.5:1",
        "1.5:0.5:1",
        "1:x:1",
        "1:1.5:1",
        "1:-0.1:1",
        "1:nan:1",
        "1:0.5:",
        "1:0.5:1,,2",
        "1:0.5:inf",
        "1:0.5:1:2",
        "1:0.5:x",
    ] {
        assert_eq!(
            config_name(bad.parse::<SequenceVia>()),
            "via",
            "`{bad}` accepted"
        );
    }
}

#[test]
fn execute_rejects_bad_input_with_typed_errors() {
    let library = hand_library();
    let mut rng = StdRng::seed_from_u64(0);
    let fine = Execution::default();
    let mut run = |sequence: &[usize], vias: &[SequenceVia], execution: &Execution| {
        execute(&library, sequence, vias, execution, &mut rng)
    };
    assert!(run(&[0, 1], &[], &fine).is_ok());
    assert_eq!(config_name(run(&[], &[], &fine)), "sequence");
    assert_eq!(config_name(run(&[0, 3], &[], &fine)), "sequence");
    assert_eq!(
        config_name(run(&[0, 1], &[via(0, 0.5, &[1.0])], &fine)),
        "via"
    );
    assert_eq!(
        config_name(run(&[0, 1], &[via(0, 0.5, &[1.0, 2.0, 3.0])], &fine)),
        "via"
    );
    assert_eq!(
        config_name(run(&[0, 1], &[via(2, 0.5, &[1.0, 2.0])], &fine)),
        "via"
    );
    assert_eq!(
        config_name(run(&[0, 1], &[via(0, 1.5, &[1.0, 2.0])], &fine)),
        "via"
    );
    assert_eq!(
        config_name(run(&[0, 1], &[via(0, f64::NAN, &[1.0, 2.0])], &fine)),
        "via"
    );
    assert_eq!(
        config_name(run(&[0, 1], &[via(0, 0.5, &[f64::NAN, 2.0])], &fine)),
        "via"
    );
    let mut spread = via(0, 0.5, &[1.0, 2.0]);
    spread.std = -1.0;
    assert_eq!(config_name(run(&[0, 1], &[spread], &fine)), "via");
    for scale in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let bad = Execution {
            covariance_scale: scale,
            ..Execution::default()
        };
        assert_eq!(config_name(run(&[0], &[], &bad)), "covariance_scale");
    }
    // Without any duration statistics the rows must be given.
    let mut unknown = library.clone();
    for primitive in &mut unknown.primitives {
        primitive.duration = DurationStats::default();
    }
    assert_eq!(
        config_name(execute(
            &unknown,
            &[0],
            &[],
            &execution(true, None),
            &mut StdRng::seed_from_u64(0)
        )),
        "rows"
    );
    assert!(
        execute(
            &unknown,
            &[0],
            &[],
            &execution(true, Some(9)),
            &mut StdRng::seed_from_u64(0)
        )
        .is_ok()
    );
    for rows in [0, 1] {
        assert_eq!(
            config_name(run(&[0], &[], &execution(true, Some(rows)))),
            "rows"
        );
    }
}

// ----------------------------------------------------------------------------------------------
// Execution

#[test]
fn durations_come_from_the_duration_statistics() {
    let library = hand_library();
    let mut rng = StdRng::seed_from_u64(0);
    let executed = execute(&library, &[0, 1, 2], &[], &execution(true, None), &mut rng).unwrap();
    // 300 rows, 200 rows, and the mean 250 for the primitive without segments; junction rows
    // are shared.
    assert_eq!(executed.starts, vec![0, 299, 498]);
    assert_eq!(executed.trajectory.nrows(), 300 + 199 + 249);
    assert_eq!(executed.trajectory.ncols(), 2);
    // Primitives of different lengths still join with the same velocity per row.
    assert_continuous(&executed, true);
    assert_eq!(executed.dt, library.dt);
    // At a quarter of the sampling interval each primitive keeps its duration in time: 4 × 299
    // + 1, 4 × 199 + 1 and 4 × 249 + 1 rows, and traces the same path.
    let fine = execute_at(
        &library,
        &[0, 1, 2],
        &[],
        &execution(true, None),
        library.dt / 4.0,
        &mut rng,
    )
    .unwrap();
    assert_eq!(fine.dt, library.dt / 4.0);
    assert_eq!(fine.starts, vec![0, 1196, 1992]);
    assert_eq!(fine.trajectory.nrows(), 1992 + 996 + 1);
    for t in 0..executed.trajectory.nrows() {
        for d in 0..2 {
            let (a, b) = (executed.trajectory[(t, d)], fine.trajectory[(4 * t, d)]);
            assert!((a - b).abs() < 1e-9, "row {t}: {a} vs {b}");
        }
    }
    assert_continuous(&fine, true);
    for dt in [0.0, -1.0, f64::NAN] {
        assert_eq!(
            config_name(execute_at(
                &library,
                &[0],
                &[],
                &execution(true, None),
                dt,
                &mut rng
            )),
            "dt"
        );
    }
}

#[test]
fn mean_execution_passes_through_vias_and_joins_smoothly() {
    let library = hand_library();
    let mut rng = StdRng::seed_from_u64(0);
    let vias = [
        via(0, 0.0, &[0.3, -0.8]),
        via(0, 0.5, &[1.5, -1.2]),
        via(1, 1.0, &[2.0, -0.5]),
        via(2, 0.25, &[0.0, -1.0]),
        via(3, 1.0, &[1.0, -2.0]),
    ];
    let executed = execute(
        &library,
        &[0, 1, 0, 2],
        &vias,
        &execution(true, Some(ROWS)),
        &mut rng,
    )
    .unwrap();
    assert_eq!(executed.starts, vec![0, 400, 800, 1200]);
    assert_eq!(executed.trajectory.nrows(), 1601);
    assert_through_vias(&executed, &vias, ROWS, MEAN_VIA_TOLERANCE);
    assert_continuous(&executed, true);
    // The velocity check can fail: without velocity continuity the ramp runs into the flat
    // primitive with a kink.
    let kinked = execute(
        &library,
        &[0, 1],
        &[],
        &Execution {
            velocity_continuity: false,
            ..execution(true, Some(ROWS))
        },
        &mut rng,
    )
    .unwrap();
    assert_continuous(&kinked, false);
    assert!(junction_velocity_error(&kinked) > 10.0);
    let smooth = execute(
        &library,
        &[0, 1],
        &[],
        &execution(true, Some(ROWS)),
        &mut rng,
    )
    .unwrap();
    assert_continuous(&smooth, true);
    // The unconditioned first primitive is its own mean, in data units.
    let mean = library.primitives[0].promp.mean_trajectory(ROWS).unwrap();
    let pre = &library.preprocessing;
    for t in 0..ROWS {
        for d in 0..2 {
            let expected = pre.restore(d, mean[(t, d)]);
            assert!((smooth.trajectory[(t, d)] - expected).abs() < 1e-12);
        }
    }
}

#[test]
fn a_via_at_the_start_of_a_later_primitive_is_the_previous_end() {
    let library = hand_library();
    let mut rng = StdRng::seed_from_u64(0);
    let run = |vias: &[SequenceVia], rng: &mut StdRng| {
        execute(&library, &[0, 1], vias, &execution(true, Some(ROWS)), rng).unwrap()
    };
    let a = run(&[via(1, 0.0, &[2.0, -2.0])], &mut rng);
    let b = run(&[via(0, 1.0, &[2.0, -2.0])], &mut rng);
    assert_eq!(a.trajectory, b.trajectory);
    assert_through_vias(&a, &[via(1, 0.0, &[2.0, -2.0])], ROWS, MEAN_VIA_TOLERANCE);
    assert_continuous(&a, true);
}

#[test]
fn sampled_execution_passes_through_exact_vias_and_is_seeded() {
    let library = hand_library();
    let vias = [
        via(0, 0.25, &[0.9, -0.9]),
        via(1, 0.5, &[1.0, -1.5]),
        via(2, 1.0, &[0.0, 0.0]),
    ];
    let settings = execution(false, Some(ROWS));
    let mut first_rows = Vec::new();
    for seed in 0..10 {
        let mut rng = StdRng::seed_from_u64(seed);
        let executed = execute(&library, &[0, 1, 1], &vias, &settings, &mut rng).unwrap();
        assert_through_vias(&executed, &vias, ROWS, SAMPLE_VIA_TOLERANCE);
        assert_continuous(&executed, true);
        let mut again = StdRng::seed_from_u64(seed);
        let repeat = execute(&library, &[0, 1, 1], &vias, &settings, &mut again).unwrap();
        assert_eq!(executed.trajectory, repeat.trajectory);
        first_rows.push(executed.trajectory[(0, 0)]);
    }
    // Samples differ between seeds.
    first_rows.sort_by(f64::total_cmp);
    first_rows.dedup();
    assert_eq!(first_rows.len(), 10);
    // Via points with a spread are reached only approximately.
    let mut loose = via(0, 0.5, &[3.0, -3.0]);
    loose.std = 0.5;
    let mut rng = StdRng::seed_from_u64(1);
    let executed = execute(&library, &[0], &[loose.clone()], &settings, &mut rng).unwrap();
    let t = via_row(&loose, ROWS);
    assert!((executed.trajectory[(t, 0)] - 3.0).abs() > SAMPLE_VIA_TOLERANCE);
}

/// Samples of one unconditioned primitive: the fraction outside mean ± 2σ of the step
/// covariances, and the sample variance of each row against `C_t − Σ_y` (scaled).
fn band_statistics(library: &Library, k: usize, scale: f64, seeds: u64) -> (f64, f64) {
    let rows = 50;
    let primitive = &library.primitives[k].promp;
    let pre = &library.preprocessing;
    let mean = primitive.mean_trajectory(rows).unwrap();
    let covariances = primitive.step_covariances(rows).unwrap();
    let dims = library.dims();
    let mut outside = 0usize;
    let mut sum = Mat::<f64>::zeros(rows, dims);
    let mut squares = Mat::<f64>::zeros(rows, dims);
    let settings = Execution {
        covariance_scale: scale,
        ..execution(false, Some(rows))
    };
    for seed in 0..seeds {
        let mut rng = StdRng::seed_from_u64(seed);
        let executed = execute(library, &[k], &[], &settings, &mut rng).unwrap();
        for t in 0..rows {
            for d in 0..dims {
                let y = pre.apply(d, executed.trajectory[(t, d)]);
                let deviation = y - mean[(t, d)];
                if deviation.abs() > 2.0 * covariances[t][(d, d)].sqrt() {
                    outside += 1;
                }
                sum[(t, d)] += deviation;
                squares[(t, d)] += deviation * deviation;
            }
        }
    }
    let n = seeds as f64;
    let mut worst_ratio: f64 = 0.0;
    for t in 0..rows {
        for d in 0..dims {
            let variance = (squares[(t, d)] - sum[(t, d)].powi(2) / n) / (n - 1.0);
            let expected = scale * (covariances[t][(d, d)] - primitive.noise()[d]);
            worst_ratio = worst_ratio.max((variance / expected - 1.0).abs());
        }
    }
    (outside as f64 / (n * (rows * dims) as f64), worst_ratio)
}

#[test]
fn unconditioned_samples_stay_in_the_two_sigma_band() {
    for translation in [false, true] {
        let library = &fitted(translation).library;
        for k in 0..library.len() {
            let (outside, ratio) = band_statistics(library, k, 1.0, 2000);
            // Noise-free samples have less variance than the step covariance (which includes
            // Σ_y), so the expected fraction is at most P(|z| > 2) = 4.55 %.
            assert!(
                outside <= 0.05,
                "primitive {k}: {outside} of the samples outside 2σ"
            );
            // The spread is the primitive's, not zero: per-row variances within 15 % of
            // Φᵀ Σ Φ (2000 samples: relative standard error 3 %).
            assert!(ratio < 0.15, "primitive {k}: variance off by {ratio}");
        }
    }
    // Covariance scaling widens the samples by the factor.
    let library = &fitted(false).library;
    let (_, ratio) = band_statistics(library, 0, 4.0, 2000);
    assert!(ratio < 0.15, "scaled variance off by {ratio}");
}

#[test]
fn learned_libraries_execute_through_vias_continuously() {
    for translation in [false, true] {
        let model = fitted(translation);
        let library = &model.library;
        assert_eq!(library.scorer.translation_invariant, translation);
        // The first three primitives of the first demonstration, in order.
        let sequence: Vec<usize> = model.segmentations[0]
            .segments
            .iter()
            .map(|s| s.primitive)
            .collect();
        let last = sequence.len() - 1;
        let vias = [
            via(0, 0.0, &[0.05, 0.02]),
            via(0, 0.5, &[0.6, 0.5]),
            via(last, 1.0, &[1.1, -0.1]),
        ];
        for mean in [true, false] {
            for seed in 0..3 {
                let mut rng = StdRng::seed_from_u64(seed);
                let executed = execute(
                    library,
                    &sequence,
                    &vias,
                    &execution(mean, Some(ROWS)),
                    &mut rng,
                )
                .unwrap();
                let tolerance = if mean {
                    MEAN_VIA_TOLERANCE
                } else {
                    SAMPLE_VIA_TOLERANCE
                };
                assert_through_vias(&executed, &vias, ROWS, tolerance);
                assert_continuous(&executed, true);
            }
        }
        // Without vias, a translation-invariant library still joins its primitives.
        let mut rng = StdRng::seed_from_u64(7);
        let executed = execute(
            library,
            &sequence,
            &[],
            &execution(false, Some(ROWS)),
            &mut rng,
        )
        .unwrap();
        assert_continuous(&executed, true);
    }
}

// ----------------------------------------------------------------------------------------------
// The figure

#[test]
fn samples_figure_has_one_polyline_per_executed_primitive() {
    use plotters::style::{Color, Palette, Palette99};
    let library = hand_library();
    let mut rng = StdRng::seed_from_u64(0);
    let sequences = vec![vec![0, 1, 0], vec![1], vec![2, 1]];
    let samples: Vec<Executed> = sequences
        .iter()
        .map(|s| execute(&library, s, &[], &execution(true, Some(30)), &mut rng).unwrap())
        .collect();
    let hex = |k: usize| {
        let c = Palette99::pick(k).to_rgba();
        format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
    };
    let check = |svg: &str, demonstrations: usize| {
        assert!(svg.trim_start().starts_with("<svg"));
        assert!(svg.trim_end().ends_with("</svg>"));
        assert_eq!(svg.matches("<svg").count(), 1);
        let polylines: Vec<&str> = svg.split("<polyline").skip(1).collect();
        let of = |k: usize| {
            polylines
                .iter()
                .filter(|p| p.to_uppercase().contains(&hex(k)))
                .count()
        };
        assert_eq!((of(0), of(1), of(2)), (2, 3, 1));
        let grey = polylines
            .iter()
            .filter(|p| p.to_uppercase().contains("#C8C8C8"))
            .count();
        // Every generated trajectory has its panel over the demonstrations.
        assert_eq!(grey, demonstrations * sequences.len());
    };
    check(
        &probseg::plots::samples_svg(&[], &samples, &sequences, library.dt),
        0,
    );
    let task = common::synthetic(2, 3, 1);
    check(
        &probseg::plots::samples_svg(&task.trajectories, &samples, &sequences, library.dt),
        2,
    );
    // 1-D samples are drawn over time; mismatched inputs do not panic.
    let one_dimensional: Vec<Executed> = samples
        .iter()
        .map(|s| Executed {
            trajectory: Mat::from_fn(s.trajectory.nrows(), 1, |t, _| s.trajectory[(t, 0)]),
            dt: s.dt,
            starts: s.starts.clone(),
        })
        .collect();
    let svg = probseg::plots::samples_svg(&[], &one_dimensional, &sequences, library.dt);
    check(&svg, 0);
    let svg = probseg::plots::samples_svg(&task.trajectories, &one_dimensional, &[vec![]], 0.0);
    assert!(svg.trim_end().ends_with("</svg>"));
}

/// A primitive learned to start at rest (its first weights barely vary, so its start velocity
/// is pinned) after one that ends moving: exact velocity continuity would throw the second
/// primitive far outside its own band (the chair assembly's "new order", x from −2 to 4 for
/// demonstrations within 0 … 0.5); the softened condition keeps every row within
/// `VELOCITY_SHIFT_LIMIT` standard deviations of the primitive's mean, plus a little for the
/// position condition.
#[test]
fn a_primitive_that_starts_at_rest_stays_in_its_band_after_a_moving_one() {
    let mut library = hand_library();
    let basis = library.basis.clone();
    let b = basis.count();
    // Weight variance 1e-8 for the first two weights of each dimension, 0.05 for the rest.
    let tight = Mat::from_fn(2 * b, 2 * b, |i, j| {
        if i != j {
            0.0
        } else if i % b < 2 {
            1e-8
        } else {
            0.05
        }
    });
    let resting = Promp::new(basis.clone(), 2, vec![0.0; 2 * b], tight, vec![1e-4, 1e-4]).unwrap();
    library.primitives[1].promp = resting.clone();
    // Each primitive relative to where the previous one ended, as learned libraries are.
    library.scorer.translation_invariant = true;
    let mut rng = StdRng::seed_from_u64(0);
    let limited = Execution {
        velocity_shift_limit: Some(probseg::sequencing::VELOCITY_SHIFT_LIMIT),
        ..execution(true, Some(ROWS))
    };
    let executed = execute(&library, &[0, 1], &[], &limited, &mut rng).unwrap();
    assert_continuous(&executed, false);
    // The second primitive in the learning space, relative to where the first ended.
    let pre = &library.preprocessing;
    let start = executed.starts[1];
    let means = resting.mean_trajectory(ROWS).unwrap();
    let covariances = resting.step_covariances(ROWS).unwrap();
    let end: Vec<f64> = (0..2)
        .map(|d| pre.apply(d, executed.trajectory[(start, d)]))
        .collect();
    let mut worst: f64 = 0.0;
    for t in 0..ROWS {
        for d in 0..2 {
            let y = pre.apply(d, executed.trajectory[(start + t, d)]) - end[d];
            let sigma = covariances[t][(d, d)].sqrt();
            worst = worst.max((y - means[(t, d)]).abs() / sigma);
        }
    }
    assert!(
        worst <= probseg::sequencing::VELOCITY_SHIFT_LIMIT + 0.5,
        "{worst} σ from the primitive's mean"
    );
    // The exact condition, by hand, is what this guards against: many σ away.
    let ramp = &library.primitives[0].promp;
    let mut derivative = vec![0.0; b];
    promp::Basis::deriv(&basis, 1.0, &mut derivative);
    let velocity: Vec<f64> = (0..2)
        .map(|d| (0..b).map(|k| derivative[k] * ramp.mean()[d * b + k]).sum())
        .collect();
    let exact = resting
        .condition(&[
            promp::ViaPoint::position_with_variances(0.0, &[0.0, 0.0], &[1e-14, 1e-14]),
            promp::ViaPoint::velocity_with_variances(0.0, &velocity, &[1e-14, 1e-14]),
        ])
        .unwrap()
        .mean_trajectory(ROWS)
        .unwrap();
    let flung = (0..ROWS)
        .flat_map(|t| (0..2).map(move |d| (t, d)))
        .map(|(t, d)| (exact[(t, d)] - means[(t, d)]).abs() / covariances[t][(d, d)].sqrt())
        .fold(0.0, f64::max);
    assert!(flung > 10.0, "the exact condition moved it only {flung} σ");
}
