//! A most probable segmentation `S*` of one trajectory, each segment with its primitive.

use serde::{Deserialize, Serialize};

/// One segment of a most probable segmentation with the primitive that explains it best.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct AssignedSegment {
    /// First row (0-based, inclusive).
    pub start: usize,
    /// Last row (inclusive; the next segment starts here).
    pub end: usize,
    /// Index of the primitive in the library.
    pub primitive: usize,
}

/// The most probable segmentation `S*` of one trajectory under the final library.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectorySegmentation {
    /// Active interior cuts (rows).
    pub cuts: Vec<usize>,
    /// Its segments in order.
    pub segments: Vec<AssignedSegment>,
    /// `log Z` of the trajectory (Eq. 11's normaliser): `log p(τ | Θ)` (Eq. 6) up to the
    /// constant `log p_c` of the cut prior, which does not depend on the library.
    pub log_likelihood: f64,
}
