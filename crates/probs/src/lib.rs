//! Probabilistic Segmentation (ProbS): learn a library of movement primitives from unlabeled
//! demonstrations while segmenting them (Lioutikov, Neumann, Maeda, Peters, "Learning Movement
//! Primitive Libraries through Probabilistic Segmentation", Algorithm 1).
//!
//! Each demonstration is over-segmented by a heuristic ([`heuristics`]); ProbS then alternates
//! an E-step — the posterior weight `α_s` of every possible segment by exact message passing
//! over all segmentations ([`segment_graph`], Eqs. 11–18) — with an M-step — G-means and a
//! weighted EM for Gaussian mixtures ([`mixture`], Eqs. 20–22) over the ProMP projections of all
//! segments ([`promp`], Eq. 1–2). False cuts lose their weight; what remains is the most
//! probable segmentation `S*` and a compact library.
//!
//! ```
//! use faer::Mat;
//! use probseg::{Params, Trajectory};
//! use segment_graph::Cuts;
//!
//! // Two demonstrations of the same two strokes (a rise, then a fall), cut in the middle of
//! // each stroke too: the heuristic over-segmented them.
//! let stroke = |n: usize, up: bool| (0..n).map(move |t| {
//!     let z = t as f64 / (n - 1) as f64;
//!     let s = z * z * z * (10.0 - 15.0 * z + 6.0 * z * z); // minimum jerk
//!     if up { s } else { 1.0 - s }
//! });
//! let make = |n: usize| {
//!     let values: Vec<f64> = stroke(n, true).chain(stroke(n, false).skip(1)).collect();
//!     Trajectory::new(format!("demo{n}"), Mat::from_fn(values.len(), 1, |t, _| values[t]))
//! };
//! let demos: Vec<Trajectory> = [40, 50, 60, 45, 55, 48].iter().map(|&n| make(n)).collect();
//! let cuts: Vec<Cuts> = demos
//!     .iter()
//!     .map(|d| {
//!         let n = (d.len() + 1) / 2;
//!         Cuts::new(d.len(), vec![n / 2, n - 1, n - 1 + n / 2]).unwrap()
//!     })
//!     .collect();
//! let fit = Params::default().seed(1).fit(&demos, &cuts).unwrap();
//! assert!(fit.probs.library.len() >= 1);
//! assert_eq!(fit.probs.segmentations.len(), demos.len());
//! ```

pub mod application;
pub mod data;
pub mod duration;
mod em;
pub mod error;
pub mod io;
pub mod library;
pub mod limits;
pub mod orientation;
pub mod output;
pub mod params;
#[cfg(feature = "plots")]
pub mod plots;
pub mod progress;
pub mod recognition;
#[cfg(feature = "plots")]
pub mod recognition_plot;
pub mod results;
pub mod scorer;
pub mod segmentation;
pub mod sequencing;
pub mod transitions;

pub use data::{
    Trajectory, expand_inputs, read_trajectory, read_trajectory_columns, read_trajectory_with,
};
pub use duration::Duration;
pub use error::{Error, Result};
pub use library::{
    Application, DurationStats, FORMAT_VERSION, Library, Preprocessing, Primitive, SemiMarkov,
};
pub use output::{Report, encoding_bits, segmentation_csv};
pub use params::{ANNEALING_SCHEDULE, Likelihood, Params, SegmentModel, Start};
pub use recognition::{Recognition, Segmented};
pub use results::{
    AssignedSegment, Ending, Event, Fit, Iteration, LibraryMove, Model, Profile,
    TrajectorySegmentation,
};
pub use scorer::{FineShapeModel, SegmentScorer};
pub use segmentation::{LabelledStart, labelled_start, read_segmentation_csv};

// The crates whose types the public API takes and returns, so that a user needs no matching
// versions of their own: `probs::faer::Mat`, `probs::rand::SeedableRng`, `probs::promp::Promp`,
// `probs::segment_graph::Cuts`, ...
pub use faer;
pub use heuristics;
pub use mixture;
pub use promp;
pub use rand;
pub use segment_graph;
