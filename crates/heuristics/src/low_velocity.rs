//! [`Heuristic::LowVelocity`](crate::Heuristic::LowVelocity): runs of samples whose velocity
//! is low in every chosen dimension, cut at their middle or at their edges.

use faer::MatRef;
use serde::{Deserialize, Serialize};

/// Where [`Heuristic::LowVelocity`] cuts a run of low-velocity samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum RunCut {
    /// One cut at the middle of the run: the rest splits the movements around it.
    #[default]
    Middle,
    /// A cut at each edge of the run (its first and last sample): the rest is a segment of
    /// its own (the paper's table-tennis library had waiting primitives). A run touching the
    /// first or last sample gives only its inner edge.
    Edges,
}

impl RunCut {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Self::Middle => "middle",
            Self::Edges => "edges",
        }
    }
}

/// The cuts of every run of at least `min_run` samples where all dims are below
/// `threshold · peak`: its middle (runs touching either end excluded) or its interior edges.
pub(crate) fn low_velocity_runs(
    velocity: MatRef<'_, f64>,
    dims: &[usize],
    threshold: f64,
    min_run: usize,
    at: RunCut,
) -> Vec<usize> {
    let rows = velocity.nrows();
    let limits: Vec<f64> = dims
        .iter()
        .map(|&dim| threshold * (0..rows).fold(0.0_f64, |m, t| m.max(velocity[(t, dim)].abs())))
        .collect();
    let is_low = |t: usize| {
        dims.iter()
            .zip(&limits)
            .all(|(&dim, &limit)| velocity[(t, dim)].abs() <= limit)
    };
    let mut cuts = Vec::new();
    let mut cut = |first: usize, last: usize| {
        if last + 1 - first < min_run {
            return;
        }
        match at {
            RunCut::Middle => {
                if first > 0 && last + 1 < rows {
                    cuts.push((first + last) / 2);
                }
            }
            RunCut::Edges => {
                // Only interior samples are cuts; a one-sample run is one cut.
                let interior = |x: usize| x > 0 && x + 1 < rows;
                if interior(first) {
                    cuts.push(first);
                }
                if interior(last) && last != first {
                    cuts.push(last);
                }
            }
        }
    };
    let mut start: Option<usize> = None;
    for t in 0..rows {
        match (is_low(t), start) {
            (true, None) => start = Some(t),
            (false, Some(first)) => {
                cut(first, t - 1);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(first) = start {
        cut(first, rows - 1);
    }
    cuts
}
