//! Cuts on signals with known answers land where they must, within one sample.

mod common;

use common::{assert_matches, strokes};
use faer::Mat;
use probseg_heuristics::{Candidates, ExtremaKind, Heuristic, Smoothing};
use std::f64::consts::PI;

fn find(heuristic: Heuristic, smoothing: Smoothing, x: &Mat<f64>, dt: f64) -> Vec<usize> {
    Candidates::new(vec![heuristic])
        .smoothing(smoothing)
        .find(x.as_ref(), dt)
        .unwrap()
        .interior()
        .to_vec()
}

#[test]
fn zero_velocity_of_a_sine_is_at_its_peaks() {
    // x = sin(2π t / 100): v = 0 at t = 25 + 50 k.
    let x = Mat::from_fn(400, 1, |t, _| (2.0 * PI * t as f64 / 100.0).sin());
    let cuts = find(
        Heuristic::zero_velocity(),
        Smoothing::Gaussian { sigma: 2.0 },
        &x,
        0.01,
    );
    assert_matches(&cuts, &[25, 75, 125, 175, 225, 275, 325, 375], 1);
}

#[test]
fn zero_velocity_of_a_cubic_is_at_its_stationary_points() {
    // x = s³ − 3 s on s ∈ [−2, 2] (dt = 0.01): v = 3 s² − 3 = 0 at s = ±1 → t = 100, 300.
    // Second column: a sine with zeros of velocity at t = 50, 150, 250, 350.
    let x = Mat::from_fn(401, 2, |t, d| {
        let s = -2.0 + t as f64 * 0.01;
        if d == 0 {
            s.powi(3) - 3.0 * s
        } else {
            (2.0 * PI * t as f64 / 200.0).sin()
        }
    });
    let only_cubic = Heuristic::ZeroVelocity {
        dims: Some(vec![0]),
        hysteresis: 0.05,
    };
    assert_matches(&find(only_cubic, Smoothing::None, &x, 0.01), &[100, 300], 1);
    // Union over both dims.
    assert_matches(
        &find(Heuristic::zero_velocity(), Smoothing::None, &x, 0.01),
        &[50, 100, 150, 250, 300, 350],
        1,
    );
}

fn stroke_data() -> (Mat<f64>, Vec<usize>, Vec<usize>) {
    let durations = [40, 30, 50, 35];
    let displacements = vec![
        vec![1.0, 0.0],
        vec![0.0, 0.8],
        vec![-1.2, 0.3],
        vec![0.5, -1.0],
    ];
    let (x, boundaries) = strokes(&durations, &displacements, 0);
    // Middle of each stroke (speed maximum of a minimum-jerk stroke).
    let mut start = 0;
    let middles = durations
        .iter()
        .map(|&d| {
            let middle = start + d / 2;
            start += d;
            middle
        })
        .collect();
    (x, boundaries, middles)
}

#[test]
fn speed_minima_of_minimum_jerk_strokes_are_the_boundaries() {
    let (x, boundaries, middles) = stroke_data();
    assert_eq!(boundaries, vec![40, 70, 120]);
    let minima = Heuristic::VelocityExtrema {
        kind: ExtremaKind::Minima,
        prominence: 0.1,
        dims: None,
    };
    let smoothing = Smoothing::Gaussian { sigma: 1.0 };
    assert_matches(&find(minima, smoothing.clone(), &x, 0.01), &boundaries, 1);
    let maxima = Heuristic::VelocityExtrema {
        kind: ExtremaKind::Maxima,
        prominence: 0.1,
        dims: None,
    };
    assert_matches(&find(maxima, smoothing.clone(), &x, 0.01), &middles, 1);
    let mut both: Vec<usize> = boundaries.iter().chain(&middles).copied().collect();
    both.sort_unstable();
    assert_matches(
        &find(Heuristic::velocity_extrema(), smoothing, &x, 0.01),
        &both,
        1,
    );
}

#[test]
fn curvature_of_stroke_corners_is_at_the_boundaries() {
    let (x, boundaries, _) = stroke_data();
    let cuts = find(
        Heuristic::curvature(),
        Smoothing::Gaussian { sigma: 1.0 },
        &x,
        0.01,
    );
    assert_matches(&cuts, &boundaries, 1);
}

#[test]
fn curvature_of_an_ellipse_peaks_at_the_major_axis() {
    // x = 2 cos θ, y = sin θ, θ = 4π t / 400: κ is largest (a/b² = 2) at θ = kπ, i.e.
    // t = 100, 200, 300; κ · diagonal ranges over [0.25, 2] · √20 = [1.1, 8.9].
    let x = Mat::from_fn(401, 2, |t, d| {
        let theta = 4.0 * PI * t as f64 / 400.0;
        if d == 0 {
            2.0 * theta.cos()
        } else {
            theta.sin()
        }
    });
    let curvature = Heuristic::Curvature {
        threshold: 5.0,
        dims: None,
    };
    assert_matches(
        &find(curvature, Smoothing::None, &x, 0.01),
        &[100, 200, 300],
        1,
    );
    // Above the maximum, nothing fires; below the minimum, one run spans everything.
    let too_high = Heuristic::Curvature {
        threshold: 9.5,
        dims: None,
    };
    assert!(find(too_high, Smoothing::None, &x, 0.01).is_empty());
}

#[test]
fn low_velocity_cuts_the_middle_of_each_rest() {
    // Strokes of equal duration and equal |displacement| per dim, so the low-velocity run
    // around each rest is symmetric about the rest's middle.
    let durations = [40, 40, 40];
    let displacements = vec![vec![1.0, 0.5], vec![-1.0, 0.5], vec![1.0, -0.5]];
    let (x, boundaries) = strokes(&durations, &displacements, 11);
    // Rest runs: [40, 51] and [91, 102]: middles 45 and 96 (rounded down).
    assert_eq!(boundaries, vec![40, 51, 91, 102]);
    for smoothing in [Smoothing::None, Smoothing::Gaussian { sigma: 2.0 }] {
        let cuts = find(Heuristic::low_velocity(), smoothing, &x, 0.01);
        assert_matches(&cuts, &[45, 96], 1);
    }
}

#[test]
fn low_velocity_at_edges_brackets_each_rest() {
    // The same strokes: each rest is a low-velocity run that starts in the slow end of the
    // stroke before it and ends in the slow start of the stroke after it; its edges bracket
    // the rest symmetrically, around the middle cut of `at=middle`.
    let durations = [40, 40, 40];
    let displacements = vec![vec![1.0, 0.5], vec![-1.0, 0.5], vec![1.0, -0.5]];
    let (x, _) = strokes(&durations, &displacements, 11);
    let edges: Heuristic = "low-velocity:at=edges".parse().unwrap();
    assert_eq!(
        edges.to_string(),
        "low-velocity:threshold=0.1,min_run=1,dims=all,at=edges"
    );
    let cuts = find(edges, Smoothing::None, &x, 0.01);
    // The data also start and end at rest: the inner edges of those runs come first and last.
    assert_eq!(cuts.len(), 6, "{cuts:?}");
    assert!(cuts[0] < 10 && cuts[5] > 130, "{cuts:?}");
    for (pair, (rest, middle)) in cuts[1..5].chunks(2).zip([((40, 51), 45), ((91, 102), 96)]) {
        let (first, last) = (pair[0], pair[1]);
        assert!(
            first <= rest.0 && last >= rest.1,
            "{pair:?} around {rest:?}"
        );
        assert!(
            rest.0 - first <= 8 && last - rest.1 <= 8,
            "{pair:?} around {rest:?}"
        );
        assert!(
            ((first + last) / 2).abs_diff(middle) <= 1,
            "{pair:?}: middle {middle}"
        );
    }
    // Runs touching the ends give their inner edge only: a trajectory that starts and ends
    // at rest has one cut where it starts moving and one where it stops.
    let n = 120;
    let still = Mat::from_fn(n, 1, |t, _| {
        let z = ((t as f64 - 30.0) / 60.0).clamp(0.0, 1.0);
        z * z * z * (10.0 - 15.0 * z + 6.0 * z * z)
    });
    let cuts = find(
        "low-velocity:at=edges".parse().unwrap(),
        Smoothing::None,
        &still,
        0.01,
    );
    assert_eq!(cuts.len(), 2, "{cuts:?}");
    assert!(
        cuts[0] >= 30 && cuts[0] < 45 && cuts[1] > 75 && cuts[1] <= 90,
        "{cuts:?}"
    );
    // Unknown placements are named.
    let err = "low-velocity:at=sides".parse::<Heuristic>().unwrap_err();
    assert!(err.to_string().contains("middle, edges"), "{err}");
}

#[test]
fn thresholds_are_scale_free() {
    // Scaling space by 1000 and time by 7 changes no cut of any heuristic.
    let (x, _, _) = stroke_data();
    let scaled = Mat::from_fn(x.nrows(), x.ncols(), |t, d| 1000.0 * x[(t, d)]);
    let all = Candidates::new(vec![
        Heuristic::zero_velocity(),
        Heuristic::curvature(),
        Heuristic::velocity_extrema(),
        Heuristic::low_velocity(),
    ]);
    for heuristic in all.heuristics() {
        let one = Candidates::new(vec![heuristic.clone()]);
        assert_eq!(
            one.find(x.as_ref(), 0.01).unwrap(),
            one.find(scaled.as_ref(), 0.07).unwrap(),
            "{heuristic}"
        );
    }
}

#[test]
fn union_then_min_gap_keeps_the_earliest() {
    // Zero-velocity of the sine at 25, 75, ...; a second dim with peaks 2 samples later.
    let x = Mat::from_fn(200, 2, |t, d| {
        let shift = if d == 0 { 0.0 } else { 2.0 };
        (2.0 * PI * (t as f64 - shift) / 100.0).sin()
    });
    let candidates = Candidates::new(vec![Heuristic::zero_velocity()]).smoothing(Smoothing::None);
    assert_eq!(
        candidates
            .clone()
            .min_gap(1)
            .find(x.as_ref(), 0.01)
            .unwrap()
            .interior(),
        &[25, 27, 75, 77, 125, 127, 175, 177]
    );
    assert_eq!(
        candidates
            .min_gap(3)
            .find(x.as_ref(), 0.01)
            .unwrap()
            .interior(),
        &[25, 75, 125, 175]
    );
}

#[test]
fn exact_rests_are_cut_in_their_middle_by_every_heuristic() {
    // Without smoothing the velocity is exactly zero during the rests [40, 51] and [91, 102]:
    // ties resolve to the middle of the plateau (45 and 96), for every heuristic.
    let durations = [40, 40, 40];
    let displacements = vec![vec![1.0, 0.5], vec![-0.5, 1.0], vec![1.0, -0.5]];
    let (x, _) = strokes(&durations, &displacements, 11);
    let minima = Heuristic::VelocityExtrema {
        kind: ExtremaKind::Minima,
        prominence: 0.1,
        dims: None,
    };
    for heuristic in [minima, Heuristic::curvature(), Heuristic::low_velocity()] {
        let cuts = find(heuristic.clone(), Smoothing::None, &x, 0.01);
        assert_matches(&cuts, &[45, 96], 1);
    }
}
