//! Built-in tasks (seeded generators mimicking the ProbS paper's experiments) and loaders for
//! real motion data.
//!
//! A [`Task`] is a set of [`Demonstration`]s sharing their columns. A demonstration is a
//! [`probs::Trajectory`] (a `faer::Mat<f64>` with one row per time step and one column per
//! dimension, its column names and sampling interval) with optional ground truth: the true
//! cuts (interior sample indices where a new segment starts) and one label per true segment.
//!
//! Generators (section "Experiments" of Lioutikov et al., *Learning Movement Primitive
//! Libraries through Probabilistic Segmentation*):
//! - [`writing`]: the 27 three-letter words over `a`, `u`, `y`, each one continuous 2-D pen path
//!   ("Setup of the Real Robot Writing Task"), with the context effects the paper reports;
//! - [`chair_assembly`]: 6 demonstrations of 4 phases in 7-D (position + unit quaternion);
//! - [`table_tennis`]: 16 demonstrations, 7 joints at 100 Hz, 20 forehand and 26 backhand swings
//!   between waiting periods.
//!
//! Generators with an exact answer (each demonstration carries its candidate cuts, the true
//! cuts plus random false ones inside the true segments, so a boundary F1 of 1 is reachable):
//! - [`unordered_primitives`]: two 2-D strokes in random order;
//! - [`ordered_phases`]: four 3-D phases in a fixed order with independently varying durations;
//! - [`swings_with_waits`]: forehand and backhand swings between slowly drifting waits.
//!
//! Loaders for the real data sets in `shared/datasets` (see [`default_data_dir`]):
//! [`character_trajectories`] (UCI letters), [`real_letter_words`] (the 27 words composed of
//! real letters, with true cuts), [`mocap6`] (CMU exercise routines with action labels),
//! [`fda`] (Ramsay's cursive "fda"), [`idiap_letters`] (Idiap 2-D capital letters).
//!
//! ```
//! let task = probseg_datasets::writing(7);
//! assert_eq!(task.demonstrations.len(), 27);
//! let word = &task.demonstrations[0];
//! assert_eq!(word.trajectory.name, "aaa");
//! assert_eq!(word.trajectory.dims(), 2);
//! let cuts = word.true_cuts.as_ref().unwrap();
//! assert_eq!(cuts.len(), 2); // two letter joins
//! let labels = word.sample_labels().unwrap();
//! assert_eq!(labels.len(), word.trajectory.len());
//! assert_eq!(task.label_names[labels[0]], "a");
//! ```

mod error;
mod loaders;
mod synthetic;

use std::path::PathBuf;

use probs::Trajectory;

pub use error::{Error, Result};
pub use loaders::{
    CHARACTER_TRAJECTORIES_DT, Letter, character_trajectories, fda, idiap_letters, mocap6,
    mocap6_120hz, real_letter_words, real_letter_words_with,
};
pub use synthetic::{
    CHAIR_DT, EXACT_DT, TENNIS_DT, WRITING_DT, WRITING_TAILS, chair_assembly, ordered_phases,
    swings_with_waits, table_tennis, table_tennis_swings, unordered_primitives, writing,
    writing_tail_variants,
};

/// One recorded (or generated) demonstration: the trajectory ProbS segments, with the ground
/// truth where it is known.
#[derive(Clone, Debug)]
pub struct Demonstration {
    /// The samples (`T` rows of time × `D` columns), their column names, the sampling interval
    /// in seconds and an identifier as the name (word, file stem, ...).
    pub trajectory: Trajectory,
    /// Ground-truth boundaries, if known: sample indices where a new segment starts, strictly
    /// increasing and strictly inside `(0, T-1)`. `Some(vec![])` means "one segment".
    pub true_cuts: Option<Vec<usize>>,
    /// Where a true boundary is a pause or a wait, the rows `(first, last)` of it, one per
    /// entry of `true_cuts` (which lies inside): a cut anywhere in it is equally right, and
    /// boundary scores count it (`eval::metrics::boundary_scores_in_windows`). `None`: every
    /// true cut is a single row.
    pub true_cut_windows: Option<Vec<(usize, usize)>>,
    /// One label per true segment (`true_cuts.len() + 1` of them), indices into
    /// [`Task::label_names`]. Consecutive segments may share a label (e.g. the word "aaa").
    pub segment_labels: Option<Vec<usize>>,
    /// Candidate cuts the generator knows (for a generator with an exact answer: every true cut
    /// plus false ones), sample indices strictly inside `(0, T-1)` and strictly increasing.
    /// `None`: find candidates with a heuristic.
    pub candidate_cuts: Option<Vec<usize>>,
}

impl Demonstration {
    /// The true boundaries as windows of rows: [`Demonstration::true_cut_windows`], or every
    /// true cut as a window of one row. `None` without ground truth.
    pub fn true_windows(&self) -> Option<Vec<(usize, usize)>> {
        let cuts = self.true_cuts.as_ref()?;
        Some(match &self.true_cut_windows {
            Some(windows) => windows.clone(),
            None => cuts.iter().map(|&c| (c, c)).collect(),
        })
    }

    /// The true segments as half-open row ranges `start..end` (they tile `0..T`), if the true
    /// cuts are known.
    pub fn true_segments(&self) -> Option<Vec<std::ops::Range<usize>>> {
        let cuts = self.true_cuts.as_ref()?;
        let mut bounds = Vec::with_capacity(cuts.len() + 2);
        bounds.push(0);
        bounds.extend(cuts.iter().copied());
        bounds.push(self.trajectory.len());
        Some(bounds.windows(2).map(|pair| pair[0]..pair[1]).collect())
    }

    /// Per-sample ground-truth label: row `t` gets the label of the true segment containing it
    /// (segment `i` covers rows `c_i .. c_{i+1}` with `c_0 = 0` and the last ending at `T`).
    /// `None` if cuts or labels are unknown or their counts disagree.
    ///
    /// Note that `boundaries_from_labels(sample_labels)` recovers `true_cuts` only where
    /// neighbouring segments have different labels.
    pub fn sample_labels(&self) -> Option<Vec<usize>> {
        let labels = self.segment_labels.as_ref()?;
        let segments = self.true_segments()?;
        if labels.len() != segments.len() {
            return None;
        }
        let mut per_sample = Vec::with_capacity(self.trajectory.len());
        for (range, &label) in segments.iter().zip(labels) {
            per_sample.extend(std::iter::repeat_n(label, range.len()));
        }
        Some(per_sample)
    }
}

/// A set of demonstrations of one task, with the names of the ground-truth labels.
#[derive(Clone, Debug)]
pub struct Task {
    /// Task name.
    pub name: String,
    /// The demonstrations (all with the same columns).
    pub demonstrations: Vec<Demonstration>,
    /// Names of the ground-truth segment labels (empty if there is no ground truth).
    pub label_names: Vec<String>,
}

impl Task {
    /// The demonstrations' trajectories (copies), as [`probs::Params::fit`] takes them.
    pub fn trajectories(&self) -> Vec<Trajectory> {
        self.demonstrations
            .iter()
            .map(|demo| demo.trajectory.clone())
            .collect()
    }
}

/// The real data directory `shared/datasets`: the environment variable `PROBS_DATASETS` if it
/// names an existing directory, otherwise `CARGO_MANIFEST_DIR/../../shared/datasets` (that is,
/// `../shared/datasets` relative to the workspace root) if it exists, otherwise `None`.
pub fn default_data_dir() -> Option<PathBuf> {
    let from_environment = std::env::var_os("PROBS_DATASETS")
        .map(PathBuf::from)
        .filter(|dir| dir.is_dir());
    if from_environment.is_some() {
        return from_environment;
    }
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("..")
        .join("shared")
        .join("datasets");
    dir.is_dir().then_some(dir)
}
