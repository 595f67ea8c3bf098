//! The writing task: the 27 three-letter words over `a`, `u`, `y` as continuous 2-D pen paths.

use probs::Trajectory;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};

use super::{SubMovement, add_noise, interior_index, render, samples_until};
use crate::loaders::all_words;
use crate::{Demonstration, Task};

/// Sampling interval of the writing task (100 Hz).
pub const WRITING_DT: f64 = 0.01;

/// x-height of the letters in metres (whiteboard writing).
const X_HEIGHT: f64 = 0.08;
/// Horizontal gap (in x-heights) between a letter's corpus end and the next letter's frame.
const GAP: f64 = 0.15;
/// Next sub-movement starts after this fraction of the previous one's duration.
const OVERLAP: f64 = 0.6;
/// Rest before the first and after the last sub-movement, seconds.
const REST: f64 = 0.05;

const A: usize = 0;
const U: usize = 1;
#[cfg(test)]
const Y: usize = 2;

/// Where the corpus of a letter starts, in its frame (x-height units, baseline at y = 0).
/// An "a" starts at the top right of its bowl, so it is reached by a longer tail.
fn corpus_start(letter: usize) -> [f64; 2] {
    match letter {
        A => [0.8, 0.95],
        _ => [0.0, 0.9],
    }
}

/// Via points of a letter's corpus after its start, in its frame. The "y" closes its
/// descender loop differently when an "a" follows.
fn corpus(letter: usize, next: Option<usize>) -> Vec<[f64; 2]> {
    match letter {
        A => vec![
            [0.4, 1.02],
            [0.05, 0.6],
            [0.25, 0.05],
            [0.65, 0.2],
            [0.85, 0.9],
            [0.88, 0.15],
            [1.05, 0.0],
        ],
        U => vec![
            [0.05, 0.2],
            [0.3, 0.0],
            [0.6, 0.25],
            [0.7, 0.9],
            [0.72, 0.2],
            [0.9, 0.0],
        ],
        _ => {
            let mut points = vec![
                [0.05, 0.25],
                [0.3, 0.02],
                [0.6, 0.3],
                [0.7, 0.92],
                [0.66, -0.5],
                [0.45, -1.1],
                [0.2, -0.9],
            ];
            if next == Some(A) {
                points.extend([[0.75, -0.15], [1.15, 0.15]]);
            } else {
                points.extend([[0.6, -0.35], [0.9, 0.05]]);
            }
            points
        }
    }
}

/// The built-in writing task (paper, "Setup of the Real Robot Writing Task"): all 27
/// three-letter words over the alphabet `a`, `u`, `y`, in lexicographic order (`aaa`, `aau`,
/// …, `yyy`), each written as ONE continuous 2-D pen path (columns `x`, `y`, metres, 100 Hz).
///
/// Every letter is a corpus of 6–9 overlapping minimum-jerk strokes through via points plus an
/// exit tail to the next letter, so it has several high-curvature points inside. The context
/// effects the paper reports are built in: an "a" begins further right than "u" or "y", so the
/// tail of a letter followed by an "a" is longer; a "y" closes its loop differently before an
/// "a". Per word, the size (±10 %), slant, rotation (±3°), speed (0.85–1.2), stroke timing and
/// via points vary, and positions get 0.1 mm of noise.
///
/// Ground truth: the true cuts are the two letter joins (the sample where the tail of one
/// letter reaches the start of the next letter's corpus); `segment_labels` are the letters,
/// 0 = `a`, 1 = `u`, 2 = `y` (`label_names = ["a", "u", "y"]`). Deterministic for a seed.
pub fn writing(seed: u64) -> Task {
    let mut rng = StdRng::seed_from_u64(seed);
    let demonstrations = all_words()
        .into_iter()
        .map(|word| write_word(&word, &mut rng))
        .collect();
    Task {
        name: "writing".into(),
        demonstrations,
        label_names: vec!["a".into(), "u".into(), "y".into()],
    }
}

/// The kinds of tail [`writing`] gives a letter, by what follows it (see `word_via_points`):
/// before `u` or `y`, before `a` (longer, since an `a` starts at the top right of its bowl), and
/// after the word's last letter.
pub const WRITING_TAILS: [&str; 3] = ["before u or y", "before a", "last"];

/// `task` (made by [`writing`]) with every letter segment labelled by its letter *and* its
/// tail instead of its letter alone: label `3 · letter + tail`, `tail` the index in
/// [`WRITING_TAILS`] (a `y` before an `a` also closes its loop differently; a word's first
/// letter also starts from rest). These are the nine combinations of letter and tail the
/// generator draws; labelled so, the true cuts show what a library of whole letters that keeps
/// the tails apart scores. Demonstrations without segment labels are left
/// as they are.
pub fn writing_tail_variants(task: &Task) -> Task {
    let mut variants = task.clone();
    for demo in &mut variants.demonstrations {
        if let Some(letters) = demo.segment_labels.as_mut() {
            let next: Vec<Option<usize>> = (0..letters.len())
                .map(|i| letters.get(i + 1).copied())
                .collect();
            for (letter, next) in letters.iter_mut().zip(next) {
                let tail = match next {
                    None => 2,
                    Some(A) => 1,
                    Some(_) => 0,
                };
                *letter = 3 * *letter + tail;
            }
        }
    }
    variants.label_names = task
        .label_names
        .iter()
        .flat_map(|letter| WRITING_TAILS.map(|tail| format!("{letter} {tail}")))
        .collect();
    variants
}

/// The pen's via points for a word (word frame, x-height units) and, for each letter join, the
/// index of the via point where the next letter's corpus starts.
fn word_via_points(word: &[usize]) -> (Vec<[f64; 2]>, Vec<usize>) {
    let mut points = Vec::new();
    let mut joins = Vec::new();
    let mut origin = 0.0;
    for (position, &letter) in word.iter().enumerate() {
        let next = word.get(position + 1).copied();
        if position == 0 {
            let start = corpus_start(letter);
            points.push([origin + start[0], start[1]]);
        }
        for [x, y] in corpus(letter, next) {
            points.push([origin + x, y]);
        }
        let end = *points.last().expect("corpus has points");
        match next {
            Some(next_letter) => {
                let next_origin = end[0] + GAP;
                let start = corpus_start(next_letter);
                let via = if next_letter == A {
                    [end[0] + 0.4, 0.3]
                } else {
                    [end[0] + 0.1, 0.4]
                };
                points.push(via);
                points.push([next_origin + start[0], start[1]]);
                joins.push(points.len() - 1);
                origin = next_origin;
            }
            None => points.push([end[0] + 0.3, 0.35]),
        }
    }
    (points, joins)
}

fn write_word(word: &[usize; 3], rng: &mut StdRng) -> Demonstration {
    let (points, joins) = word_via_points(word);
    let jitter = Normal::new(0.0, 0.03).expect("valid");
    let size = X_HEIGHT * rng.random_range(0.9..1.1);
    let slant = rng.random_range(0.15..0.35);
    let angle = rng.random_range(-3.0_f64..3.0).to_radians();
    let speed = rng.random_range(0.85..1.2);
    let offset = [rng.random_range(0.0..0.1), rng.random_range(0.0..0.1)];
    let (sin, cos) = angle.sin_cos();
    let transform = |[x, y]: [f64; 2]| {
        let sheared = [x + slant * y, y];
        [
            offset[0] + size * (cos * sheared[0] - sin * sheared[1]),
            offset[1] + size * (sin * sheared[0] + cos * sheared[1]),
        ]
    };
    let jittered: Vec<[f64; 2]> = points
        .iter()
        .map(|&[x, y]| [x + jitter.sample(rng), y + jitter.sample(rng)])
        .collect();
    let world: Vec<[f64; 2]> = jittered.iter().map(|&p| transform(p)).collect();
    let mut movements = Vec::with_capacity(world.len() - 1);
    let mut start = REST;
    for k in 1..world.len() {
        let (from, to) = (jittered[k - 1], jittered[k]);
        let distance = ((to[0] - from[0]).powi(2) + (to[1] - from[1]).powi(2)).sqrt();
        let duration = speed * (0.09 + 0.14 * distance) * rng.random_range(0.9..1.1);
        movements.push(SubMovement {
            start,
            duration,
            displacement: vec![world[k][0] - world[k - 1][0], world[k][1] - world[k - 1][1]],
        });
        start += OVERLAP * duration;
    }
    let end = movements.iter().map(SubMovement::end).fold(0.0, f64::max) + REST;
    let samples = samples_until(end, WRITING_DT);
    let mut data = render(&world[0], &movements, samples, WRITING_DT);
    add_noise(&mut data, 1e-4, rng);
    // The join is where the tail's last stroke (ending at via point `j`) hands over to the next
    // corpus: the middle of the two strokes' overlap.
    let true_cuts = joins
        .iter()
        .map(|&j| {
            let tail = &movements[j - 1];
            interior_index(
                tail.start + 0.5 * (1.0 + OVERLAP) * tail.duration,
                WRITING_DT,
                samples,
            )
        })
        .collect();
    Demonstration {
        trajectory: Trajectory {
            name: word.iter().map(|&l| ['a', 'u', 'y'][l]).collect(),
            columns: vec!["x".into(), "y".into()],
            data,
            dt: WRITING_DT,
        },
        true_cuts: Some(true_cuts),
        true_cut_windows: None,
        segment_labels: Some(word.to_vec()),
        candidate_cuts: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn via_points_have_context_effects() {
        // "a" is preceded by a longer tail than "u": the join point lies further right.
        let (points_a, joins_a) = word_via_points(&[U, A, U]);
        let (points_u, joins_u) = word_via_points(&[U, U, U]);
        assert!(points_a[joins_a[0]][0] > points_u[joins_u[0]][0] + 0.5);
        // "y" before "a" ends its corpus differently.
        assert_ne!(corpus(Y, Some(A)), corpus(Y, Some(U)));
        assert_eq!(corpus(Y, Some(U)), corpus(Y, None));
        assert_eq!(joins_a.len(), 2);
    }

    #[test]
    fn tail_variants_refine_the_letters_by_what_follows() {
        let task = writing(1);
        let variants = writing_tail_variants(&task);
        let mut seen = std::collections::BTreeSet::new();
        for (demo, relabelled) in task.demonstrations.iter().zip(&variants.demonstrations) {
            let letters = demo.segment_labels.as_ref().expect("letters");
            let tails = relabelled.segment_labels.as_ref().expect("variants");
            assert_eq!(letters.len(), tails.len());
            for (i, (&letter, &variant)) in letters.iter().zip(tails).enumerate() {
                assert_eq!(variant / 3, letter, "{}", demo.trajectory.name);
                let expected = match letters.get(i + 1) {
                    None => "last",
                    Some(&A) => "before a",
                    Some(_) => "before u or y",
                };
                assert_eq!(WRITING_TAILS[variant % 3], expected);
                assert_eq!(
                    variants.label_names[variant],
                    format!("{} {expected}", task.label_names[letter])
                );
                seen.insert(variant);
            }
            assert_eq!(demo.true_cuts, relabelled.true_cuts);
        }
        // The 27 words hold every letter with every tail.
        assert_eq!(seen.len(), 9);
    }
}
