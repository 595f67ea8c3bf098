//! Combining heuristics: union, minimum gap, cap; explicit cuts.

use crate::derivative::{Smoothing, check_dt, check_trajectory, derivative_unchecked};
use crate::error::{Error, Result};
use crate::heuristic::{Heuristic, second_derivative};
use faer::MatRef;
use segment_graph::Cuts;
use serde::{Deserialize, Serialize};

/// Builder for the candidate cuts `C_τ` of a trajectory: the union of several heuristics,
/// thinned to a minimum gap and checked against a cap.
///
/// ```
/// use probseg_heuristics::{Candidates, Heuristic, Smoothing};
/// let candidates = Candidates::new(vec![Heuristic::zero_velocity()])
///     .min_gap(3)
///     .max_cuts(50)
///     .smoothing(Smoothing::Gaussian { sigma: 1.5 });
/// // x = sin(t): zero velocity at t = π/2 (sample 157 of dt = 0.01).
/// let x = faer::Mat::from_fn(300, 1, |t, _| (t as f64 * 0.01).sin());
/// assert_eq!(candidates.find(x.as_ref(), 0.01).unwrap().interior(), &[157]);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidates {
    heuristics: Vec<Heuristic>,
    min_gap: usize,
    max_cuts: Option<usize>,
    smoothing: Smoothing,
}

impl Candidates {
    /// Default [`Candidates::min_gap`]: 3 samples.
    pub const DEFAULT_MIN_GAP: usize = 3;

    /// The union of `heuristics` (none: no cuts), with [`Candidates::DEFAULT_MIN_GAP`], no
    /// cap and [`Smoothing::default`] (Gaussian, σ = 2 samples).
    pub fn new(heuristics: Vec<Heuristic>) -> Self {
        Self {
            heuristics,
            min_gap: Self::DEFAULT_MIN_GAP,
            max_cuts: None,
            smoothing: Smoothing::default(),
        }
    }

    /// Minimum distance in samples between consecutive cut points, end points included
    /// (`≥ 1`; 1 only removes duplicates). Cuts are scanned in increasing order and a cut
    /// survives when it is at least `min_gap` after the previous surviving cut point (the
    /// first sample counts as one) and at least `min_gap` before the last sample: the
    /// **earliest cut of a close group survives**. Every raw candidate therefore lies within
    /// `min_gap − 1` samples of a surviving cut point.
    pub fn min_gap(mut self, min_gap: usize) -> Self {
        self.min_gap = min_gap;
        self
    }

    /// Largest number of interior cuts any single heuristic, and their union, may produce;
    /// more is an [`Error::TooManyCuts`] (a sign of noise: raise the threshold or the
    /// smoothing). ProbS's cost is quadratic in the number of cuts.
    pub fn max_cuts(mut self, max_cuts: usize) -> Self {
        self.max_cuts = Some(max_cuts);
        self
    }

    /// Smoothing of the derivative estimates shared by all heuristics.
    pub fn smoothing(mut self, smoothing: Smoothing) -> Self {
        self.smoothing = smoothing;
        self
    }

    /// The heuristics.
    pub fn heuristics(&self) -> &[Heuristic] {
        &self.heuristics
    }

    /// Checks every parameter.
    ///
    /// # Errors
    /// [`Error::BadParameter`] for a bad heuristic parameter, smoothing or `min_gap = 0`.
    pub fn validate(&self) -> Result<()> {
        if self.min_gap == 0 {
            return Err(Error::bad_parameter(
                "candidates",
                "min_gap",
                0,
                "a number of samples >= 1",
            ));
        }
        self.smoothing.validate()?;
        for heuristic in &self.heuristics {
            heuristic.validate()?;
        }
        Ok(())
    }

    /// Candidate cuts of `trajectory` (`T` rows = time, `D` columns) sampled every `dt`: the
    /// union of every heuristic's cuts, then the minimum-gap merge, then the cap check.
    ///
    /// # Errors
    /// [`Error::BadParameter`] (parameters, `dt`), [`Error::NoDimensions`],
    /// [`Error::TooShort`] (fewer than 3 samples or fewer than the smoothing window),
    /// [`Error::NonFinite`], [`Error::DimensionOutOfRange`], [`Error::TooManyCuts`].
    pub fn find(&self, trajectory: MatRef<'_, f64>, dt: f64) -> Result<Cuts> {
        let per_heuristic = self.find_each(trajectory, dt)?;
        let len = trajectory.nrows();
        let union: Vec<usize> = per_heuristic
            .iter()
            .flat_map(|cuts| cuts.interior().iter().copied())
            .collect();
        let union = Cuts::from_unsorted(len, union)?;
        let merged = enforce_min_gap(&union, self.min_gap)?;
        if let Some(cap) = self.max_cuts
            && merged.count() > cap
        {
            return Err(Error::TooManyCuts {
                heuristic: format!(
                    "union of [{}]",
                    self.heuristics
                        .iter()
                        .map(Heuristic::to_string)
                        .collect::<Vec<_>>()
                        .join(" + ")
                ),
                count: merged.count(),
                len,
                cap,
            });
        }
        Ok(merged)
    }

    /// Each heuristic's own cuts (sorted, deduplicated, end points dropped, no minimum gap),
    /// in the order of the heuristics; the cap applies to each.
    ///
    /// # Errors
    /// As [`Candidates::find`].
    pub fn find_each(&self, trajectory: MatRef<'_, f64>, dt: f64) -> Result<Vec<Cuts>> {
        self.validate()?;
        check_dt(dt)?;
        let min_len = match self.smoothing {
            Smoothing::SavitzkyGolay { window, .. } => window.max(3),
            _ => 3,
        };
        check_trajectory(trajectory, min_len, "a cut candidate")?;
        let len = trajectory.nrows();
        let velocity = derivative_unchecked(trajectory, dt, &self.smoothing);
        let acceleration = self
            .heuristics
            .iter()
            .any(Heuristic::needs_acceleration)
            .then(|| second_derivative(velocity.as_ref(), dt, &self.smoothing));
        let mut all = Vec::with_capacity(self.heuristics.len());
        for heuristic in &self.heuristics {
            let raw = heuristic.detect(
                trajectory,
                velocity.as_ref(),
                acceleration.as_ref().map(|a| a.as_ref()),
            )?;
            let cuts = Cuts::from_unsorted(len, raw)?;
            if let Some(cap) = self.max_cuts
                && cuts.count() > cap
            {
                return Err(Error::TooManyCuts {
                    heuristic: heuristic.to_string(),
                    count: cuts.count(),
                    len,
                    cap,
                });
            }
            all.push(cuts);
        }
        Ok(all)
    }
}

/// Thins `cuts` so that consecutive cut points (end points included) are at least `min_gap`
/// samples apart, keeping the earliest cut of each close group (see [`Candidates::min_gap`]).
///
/// # Errors
/// [`Error::BadParameter`] for `min_gap = 0`.
pub fn enforce_min_gap(cuts: &Cuts, min_gap: usize) -> Result<Cuts> {
    if min_gap == 0 {
        return Err(Error::bad_parameter(
            "min-gap merge",
            "min_gap",
            0,
            "a number of samples >= 1",
        ));
    }
    let last = cuts.len() - 1;
    let mut kept = Vec::with_capacity(cuts.count());
    let mut previous = 0_usize;
    for &cut in cuts.interior() {
        if cut - previous >= min_gap && last - cut >= min_gap {
            kept.push(cut);
            previous = cut;
        }
    }
    Ok(Cuts::new(cuts.len(), kept)?)
}

/// The union of `cuts` with explicit cuts `extra` (any order, duplicates allowed), e.g. from
/// [`crate::read_cuts_csv`]. No minimum gap is applied: explicit cuts are the user's word.
///
/// # Errors
/// [`Error::Cuts`] (out of range) for an explicit cut at `0`, at `len − 1` or beyond.
pub fn merge_cuts(cuts: &Cuts, extra: &[usize]) -> Result<Cuts> {
    let mut sorted = extra.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    // Validates the range of every explicit cut.
    Cuts::new(cuts.len(), sorted.clone())?;
    let mut all = cuts.interior().to_vec();
    all.extend_from_slice(&sorted);
    Ok(Cuts::from_unsorted(cuts.len(), all)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn min_gap_spacing_and_coverage(
            len in 3usize..200,
            raw in prop::collection::vec(0usize..200, 0..40),
            min_gap in 1usize..10,
        ) {
            let cuts = Cuts::from_unsorted(len, raw).unwrap();
            let kept = enforce_min_gap(&cuts, min_gap).unwrap();
            let points = kept.points();
            for pair in points.windows(2).take(points.len().saturating_sub(2)) {
                prop_assert!(pair[1] - pair[0] >= min_gap);
            }
            if let [.., previous, last] = points[..] && kept.count() > 0 {
                prop_assert!(last - previous >= min_gap);
            }
            for &cut in cuts.interior() {
                let nearest = points.iter().map(|p| p.abs_diff(cut)).min().unwrap();
                prop_assert!(nearest < min_gap, "cut {} nearest {}", cut, nearest);
            }
            // Every survivor is an original cut.
            for cut in kept.interior() {
                prop_assert!(cuts.interior().contains(cut));
            }
        }
    }

    #[test]
    fn min_gap_keeps_the_earliest_of_a_group() {
        let cuts = Cuts::new(30, vec![2, 5, 6, 7, 12, 27, 28]).unwrap();
        assert_eq!(enforce_min_gap(&cuts, 3).unwrap().interior(), &[5, 12]);
        assert_eq!(enforce_min_gap(&cuts, 1).unwrap(), cuts);
    }
}
