//! Over-segmentation heuristics: zero-velocity, curvature, velocity extrema, low velocity.
//!
//! ProbS (paper, section "Defining the Cutting Points") only *removes* cuts: it needs an
//! initial candidate set `C_τ` per trajectory that contains every true cut. This crate
//! produces that set as a validated [`segment_graph::Cuts`] from a trajectory
//! (`faer::MatRef`, `T` rows = time × `D` columns) sampled every `dt`.
//!
//! - [`derivative`]: velocity from sampled data, with [`Smoothing`] (none, Gaussian,
//!   Savitzky–Golay) so that noise does not explode the cut count.
//! - [`Heuristic`]: the paper's rules — curvature above a threshold (writing), extrema of the
//!   speed profile (chair assembly), all joints below a velocity threshold (table tennis) —
//!   and zero-crossing velocity (related work). Parsed from / printed as
//!   `NAME[:key=value,...]`, e.g. `curvature:threshold=20`, `velocity-extrema:kind=minima`,
//!   `zero-velocity:dims=0;2`.
//! - [`Candidates`]: union of heuristics → minimum gap (earliest of a close group survives)
//!   → cap ([`Error::TooManyCuts`] when a heuristic over-fires).
//! - [`read_cuts_csv`] and [`merge_cuts`]: explicit cuts from a `file,index` CSV.
//!
//! # Parameters and their units
//! Every threshold is scale-free: scaling space or resampling time changes no cut (`dt` only
//! sets the velocity's unit). Smoothing and `min_gap` are in **samples**.
//!
//! | heuristic | parameter | unit | default |
//! |---|---|---|---|
//! | `zero-velocity` | `hysteresis` | fraction of the dimension's peak \|velocity\| (dead band) | 0.05 |
//! | `curvature` | `threshold` | curvature × bounding-box diagonal of the path (20: radius of curvature below 1/20 of the diagonal) | 20 |
//! | `velocity-extrema` | `kind` | `minima`, `maxima`, `both` | `both` |
//! | `velocity-extrema` | `prominence` | fraction of the speed range (max − min) | 0.1 |
//! | `low-velocity` | `threshold` | fraction of each dimension's peak \|velocity\| | 0.1 |
//! | `low-velocity` | `min_run` | samples | 1 |
//! | all | `dims` | `all` or 0-based columns separated by `;` | `all` |
//! | [`Candidates`] | `min_gap` / `smoothing` / `max_cuts` | samples / σ in samples / cuts | 3 / Gaussian σ = 2 / none |
//!
//! # Which heuristic for which data
//! For point-to-point motions (minimum-jerk strokes) use `velocity-extrema:kind=minima`, which
//! the property test shows catches every stroke boundary within 4 samples under noise.
//! Curvature is the most noise-sensitive heuristic: smooth densely sampled data more (a larger
//! Gaussian σ). Action boundaries of motion capture (changes of exercise) are not kinematic
//! events: every repetition fires the heuristics, so use explicit cuts or many candidates. The
//! measured candidate counts and recalls on the real data are in `docs/experiments.md`,
//! "Candidate heuristics on the real data" (`cargo run -p probseg-heuristics --example
//! candidates_table` makes them).
//!
//! # Example
//! ```
//! use faer::Mat;
//! use probseg_heuristics::{Candidates, Heuristic, Smoothing, merge_cuts};
//!
//! // Two minimum-jerk strokes in 2-D meeting at sample 50 (a corner, speed zero there).
//! let profile = |s: f64| s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
//! let x = Mat::from_fn(101, 2, |t, d| {
//!     let (first, second) = (profile((t.min(50)) as f64 / 50.0), profile((t.max(50) - 50) as f64 / 50.0));
//!     if d == 0 { first } else { second }
//! });
//! let candidates = Candidates::new(vec![
//!     "velocity-extrema:kind=minima".parse::<Heuristic>()?,
//!     Heuristic::curvature(),
//! ])
//! .min_gap(3)
//! .max_cuts(20)
//! .smoothing(Smoothing::Gaussian { sigma: 1.0 });
//! let cuts = candidates.find(x.as_ref(), 0.01)?;
//! assert_eq!(cuts.interior(), &[50]);
//! // Explicit cuts, e.g. from `read_cuts_csv`, are added without a minimum gap.
//! assert_eq!(merge_cuts(&cuts, &[20])?.interior(), &[20, 50]);
//! # Ok::<(), probseg_heuristics::Error>(())
//! ```

mod candidates;
mod derivative;
mod error;
mod heuristic;
mod io;
mod low_velocity;

pub use candidates::{Candidates, enforce_min_gap, merge_cuts};
pub use derivative::{Smoothing, derivative};
pub use error::{Error, Result};
pub use heuristic::{
    DEFAULT_HEURISTICS, ExtremaKind, HEURISTIC_NAMES, Heuristic, RunCut, default_heuristics,
};
pub use io::{MAX_CUTS_BYTES, parse_cuts_csv, read_cuts_csv};

// The crates whose types the public API uses, so that users need no matching versions.
pub use faer;
pub use segment_graph;
