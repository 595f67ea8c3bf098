//! The chair assembly task: 6 demonstrations × 4 phases of wrist motion in 7-D.

use faer::Mat;
use probs::Trajectory;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};

use super::{
    SubMovement, add_noise, interior_index, interior_windows, minimum_jerk, render, samples_until,
};
use crate::{Demonstration, Task};

/// Sampling interval of the chair assembly task (100 Hz).
pub const CHAIR_DT: f64 = 0.01;

/// Unit quaternion `[w, x, y, z]`.
type Quaternion = [f64; 4];

fn multiply(a: Quaternion, b: Quaternion) -> Quaternion {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

fn dot(a: Quaternion, b: Quaternion) -> f64 {
    a.iter().zip(&b).map(|(x, y)| x * y).sum()
}

fn normalised(q: Quaternion) -> Quaternion {
    let norm = dot(q, q).sqrt();
    q.map(|c| c / norm)
}

/// Rotation by `angle` (radians) about the unit axis `axis`.
fn axis_angle(axis: [f64; 3], angle: f64) -> Quaternion {
    let norm = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let (sin, cos) = (0.5 * angle).sin_cos();
    [
        cos,
        sin * axis[0] / norm,
        sin * axis[1] / norm,
        sin * axis[2] / norm,
    ]
}

/// Spherical linear interpolation along the shorter arc (`b` is flipped into `a`'s hemisphere).
fn slerp(a: Quaternion, b: Quaternion, s: f64) -> Quaternion {
    let mut b = b;
    let mut cosine = dot(a, b);
    if cosine < 0.0 {
        b = b.map(|c| -c);
        cosine = -cosine;
    }
    if cosine > 0.9995 {
        return normalised([0, 1, 2, 3].map(|i| a[i] + s * (b[i] - a[i])));
    }
    let theta = cosine.acos();
    let (wa, wb) = (
        ((1.0 - s) * theta).sin() / theta.sin(),
        (s * theta).sin() / theta.sin(),
    );
    normalised([0, 1, 2, 3].map(|i| wa * a[i] + wb * b[i]))
}

/// Small random rotation (each axis-angle component ~ N(0, std)).
fn random_rotation(rng: &mut StdRng, std: f64) -> Quaternion {
    let normal = Normal::new(0.0, std).expect("valid");
    let v = [normal.sample(rng), normal.sample(rng), normal.sample(rng)];
    let angle = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if angle < 1e-12 {
        [1.0, 0.0, 0.0, 0.0]
    } else {
        axis_angle(v, angle)
    }
}

/// The built-in chair assembly task (paper, "Setup of the Real Robot Chair Assembly Task"):
/// 6 demonstrations of a human wrist (columns `x, y, z, qw, qx, qy, qz`; metres and a unit
/// quaternion; 100 Hz), each with the 4 phases of the paper: 0 = approach and pick up a leg,
/// 1 = show the leg tip to the camera, 2 = approach the seat and insert the leg, 3 = return
/// home (`label_names` in this order).
///
/// Each phase is a point-to-point motion through one or two via points (overlapping
/// minimum-jerk sub-movements, so the speed profile has several interior extrema), with a
/// short pause (gripper action) between phases; the orientation is interpolated by slerp along
/// the phase with a minimum-jerk profile. Legs and holes differ between demonstrations
/// (different combinations), and every phase has its own random time scale (0.7–1.4), so the
/// phases' relative durations vary. Noise: 0.2 mm on positions, 1e-3 on quaternion components
/// (then renormalised). Quaternions have unit norm and no sign flips (consecutive samples have
/// a positive dot product; `qw > 0` at the start).
///
/// Ground truth: the 3 phase boundaries, each in the middle of the pause between two phases;
/// `true_cut_windows` are the pauses, in which any cut is an equally right boundary.
/// Deterministic for a seed.
pub fn chair_assembly(seed: u64) -> Task {
    let mut rng = StdRng::seed_from_u64(seed);
    let demonstrations = (0..6).map(|index| demonstration(index, &mut rng)).collect();
    Task {
        name: "chair_assembly".into(),
        demonstrations,
        label_names: vec![
            "approach_and_pick_leg".into(),
            "show_leg_to_camera".into(),
            "approach_and_insert".into(),
            "return_home".into(),
        ],
    }
}

fn demonstration(index: usize, rng: &mut StdRng) -> Demonstration {
    let jitter = Normal::new(0.0, 0.01).expect("valid");
    let jittered = |p: [f64; 3], rng: &mut StdRng| p.map(|c| c + jitter.sample(rng));
    // Scene: home above the table edge, legs lying on the table, a camera, four seat holes.
    let home = jittered([0.0, -0.3, 0.35], rng);
    let leg_index = index % 4;
    let hole_index = [2, 0, 3, 1, 1, 2][index];
    let leg = jittered(
        [
            0.35 + 0.05 * leg_index as f64,
            -0.25 + 0.12 * leg_index as f64,
            0.03,
        ],
        rng,
    );
    let camera = jittered([0.1, 0.35, 0.45], rng);
    let hole = {
        let dx = if hole_index % 2 == 0 { -0.06 } else { 0.06 };
        let dy = if hole_index < 2 { -0.06 } else { 0.06 };
        jittered([0.45 + dx, 0.15 + dy, 0.12], rng)
    };
    let add = |p: [f64; 3], d: [f64; 3]| [p[0] + d[0], p[1] + d[1], p[2] + d[2]];
    let midpoint = |a: [f64; 3], b: [f64; 3], lift: f64| {
        [
            0.5 * (a[0] + b[0]),
            0.5 * (a[1] + b[1]),
            0.5 * (a[2] + b[2]) + lift,
        ]
    };
    // Via points of each phase, ending at the phase's goal.
    let above_leg = add(leg, [0.0, 0.0, 0.12]);
    let above_hole = add(hole, [0.0, 0.0, 0.12]);
    let phases: [Vec<[f64; 3]>; 4] = [
        vec![midpoint(home, above_leg, 0.08), above_leg, leg],
        vec![add(leg, [0.0, 0.0, 0.15]), camera],
        vec![midpoint(camera, above_hole, 0.05), above_hole, hole],
        vec![add(hole, [0.0, 0.0, 0.1]), home],
    ];
    // Orientation at the end of each phase (home orientation: palm down).
    let base = axis_angle([1.0, 0.0, 0.0], std::f64::consts::PI * 0.9);
    let wobble = random_rotation(rng, 0.04);
    let start_orientation = normalised(multiply(base, wobble));
    let goals: [Quaternion; 4] = [
        multiply(
            base,
            axis_angle([0.0, 0.0, 1.0], 0.4 + 0.25 * leg_index as f64),
        ),
        multiply(
            base,
            multiply(
                axis_angle([1.0, 0.0, 0.0], -1.1),
                axis_angle([0.0, 0.0, 1.0], 0.5),
            ),
        ),
        multiply(
            base,
            multiply(
                axis_angle([0.0, 1.0, 0.0], 0.2),
                axis_angle([0.0, 0.0, 1.0], -0.3 + 0.2 * hole_index as f64),
            ),
        ),
        base,
    ]
    .map(|q| normalised(multiply(q, random_rotation(rng, 0.04))));

    let mut movements = Vec::new();
    // (start, end, start orientation, end orientation) of every phase's rotation.
    let mut rotations: Vec<(f64, f64, Quaternion, Quaternion)> = Vec::new();
    let mut cut_times = Vec::new();
    let mut pauses = Vec::new();
    let mut time = 0.3 * rng.random_range(0.8..1.2);
    let mut current = home;
    let mut orientation = start_orientation;
    for (phase, via_points) in phases.iter().enumerate() {
        let scale = rng.random_range(0.7..1.4);
        let phase_start = time;
        let mut phase_end: f64 = time;
        for &target in via_points {
            let displacement = [0, 1, 2].map(|d| target[d] - current[d]);
            let distance = displacement.iter().map(|c| c * c).sum::<f64>().sqrt();
            let duration = scale * (0.35 + 1.6 * distance) * rng.random_range(0.9..1.1);
            movements.push(SubMovement {
                start: time,
                duration,
                displacement: displacement.to_vec(),
            });
            phase_end = phase_end.max(time + duration);
            time += 0.65 * duration;
            current = target;
        }
        let goal = goals[phase];
        rotations.push((phase_start, phase_end, orientation, goal));
        orientation = goal;
        let pause = rng.random_range(0.1..0.3);
        if phase < 3 {
            cut_times.push(phase_end + 0.5 * pause);
            pauses.push((phase_end, phase_end + pause));
        }
        time = phase_end + pause;
    }
    let end = time + 0.1;
    let samples = samples_until(end, CHAIR_DT);
    let positions = render(&home, &movements, samples, CHAIR_DT);
    let mut data = Mat::<f64>::zeros(samples, 7);
    let quaternion_noise = Normal::new(0.0, 1e-3).expect("valid");
    let mut previous: Option<Quaternion> = None;
    for i in 0..samples {
        let t = i as f64 * CHAIR_DT;
        for d in 0..3 {
            data[(i, d)] = positions[(i, d)];
        }
        // The active phase rotation (or the last goal reached).
        let mut q = rotations[0].2;
        for &(start, stop, from, to) in &rotations {
            if t >= start {
                q = slerp(from, to, minimum_jerk((t - start) / (stop - start)));
            }
        }
        let mut q = normalised(q.map(|c| c + quaternion_noise.sample(rng)));
        let reference = previous.unwrap_or([1.0, 0.0, 0.0, 0.0]);
        if dot(q, reference) < 0.0 {
            q = q.map(|c| -c);
        }
        previous = Some(q);
        for d in 0..4 {
            data[(i, 3 + d)] = q[d];
        }
    }
    let mut position_block = Mat::<f64>::zeros(samples, 3);
    add_noise(&mut position_block, 2e-4, rng);
    for i in 0..samples {
        for d in 0..3 {
            data[(i, d)] += position_block[(i, d)];
        }
    }
    Demonstration {
        trajectory: Trajectory {
            name: format!("chair_{:02}", index + 1),
            columns: ["x", "y", "z", "qw", "qx", "qy", "qz"]
                .map(String::from)
                .to_vec(),
            data,
            dt: CHAIR_DT,
        },
        true_cuts: Some(
            cut_times
                .iter()
                .map(|&t| interior_index(t, CHAIR_DT, samples))
                .collect(),
        ),
        true_cut_windows: Some(interior_windows(&pauses, CHAIR_DT, samples)),
        segment_labels: Some(vec![0, 1, 2, 3]),
        candidate_cuts: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_helpers_against_closed_forms() {
        // Two quarter turns about z make a half turn.
        let quarter = axis_angle([0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2);
        let half = multiply(quarter, quarter);
        let expected = axis_angle([0.0, 0.0, 1.0], std::f64::consts::PI);
        for i in 0..4 {
            assert!((half[i] - expected[i]).abs() < 1e-12);
        }
        // slerp half way between identity and a rotation by θ is a rotation by θ/2.
        let q = axis_angle([1.0, 2.0, 2.0], 1.2);
        let mid = slerp([1.0, 0.0, 0.0, 0.0], q, 0.5);
        let expected = axis_angle([1.0, 2.0, 2.0], 0.6);
        for i in 0..4 {
            assert!((mid[i] - expected[i]).abs() < 1e-12);
        }
        // slerp takes the short way even if the target has the other sign.
        let flipped = q.map(|c| -c);
        let mid2 = slerp([1.0, 0.0, 0.0, 0.0], flipped, 0.5);
        for i in 0..4 {
            assert!((mid2[i] - expected[i]).abs() < 1e-12);
        }
    }
}
