//! Cut candidates, segment enumeration and exact log-space message passing over all
//! segmentations of a trajectory (paper: "Expectation Step", Eqs. 11–18, Figures 3–5).
//!
//! This file currently holds the validated cut type; the graph lands with its issue.

mod cuts;
mod error;

pub use cuts::Cuts;
pub use error::{Error, Result};
