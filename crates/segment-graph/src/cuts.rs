//! Validated cut candidates of one trajectory.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// The candidate cuts `C_τ` of one trajectory of `len` samples: strictly increasing sample
/// indices inside `(0, len - 1)`. The end points `c_0 = 0` and `c_{N+1} = len - 1` are implicit.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Cuts {
    len: usize,
    interior: Vec<usize>,
}

impl Cuts {
    /// Validates `interior` for a trajectory of `len` samples.
    ///
    /// # Errors
    /// [`Error::TooShort`] when `len < 2`, [`Error::Unsorted`] for a duplicate or decreasing cut,
    /// [`Error::OutOfRange`] for a cut at `0`, at `len - 1` or beyond.
    pub fn new(len: usize, interior: Vec<usize>) -> Result<Self> {
        if len < 2 {
            return Err(Error::TooShort { len });
        }
        for (position, &cut) in interior.iter().enumerate() {
            if cut == 0 || cut >= len - 1 {
                return Err(Error::OutOfRange {
                    position,
                    cut,
                    max: len.saturating_sub(2),
                    len,
                });
            }
            if position > 0 && interior[position - 1] >= cut {
                return Err(Error::Unsorted {
                    position,
                    cut,
                    previous: interior[position - 1],
                });
            }
        }
        Ok(Self { len, interior })
    }

    /// Cuts from any list of indices: sorts, removes duplicates and drops indices that are not
    /// strictly inside the trajectory. For heuristics whose raw output needs cleaning.
    ///
    /// # Errors
    /// [`Error::TooShort`] when `len < 2`.
    pub fn from_unsorted(len: usize, mut indices: Vec<usize>) -> Result<Self> {
        if len < 2 {
            return Err(Error::TooShort { len });
        }
        indices.retain(|&c| c > 0 && c < len - 1);
        indices.sort_unstable();
        indices.dedup();
        Ok(Self {
            len,
            interior: indices,
        })
    }

    /// Number of samples `T` of the trajectory.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always false: a valid trajectory has at least two samples.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The interior candidate cuts `c_1 < … < c_N`.
    pub fn interior(&self) -> &[usize] {
        &self.interior
    }

    /// Number of interior candidates `N`.
    pub fn count(&self) -> usize {
        self.interior.len()
    }

    /// Cut point `k` of `c_0 = 0, c_1, …, c_N, c_{N+1} = len - 1` (`0 ≤ k ≤ N + 1`).
    ///
    /// # Panics
    /// When `k > N + 1`.
    pub fn point(&self, k: usize) -> usize {
        if k == 0 {
            0
        } else if k <= self.interior.len() {
            self.interior[k - 1]
        } else {
            assert!(k == self.interior.len() + 1, "cut point {k} out of range");
            self.len - 1
        }
    }

    /// All cut points including both end points: `[0, c_1, …, c_N, len - 1]`.
    pub fn points(&self) -> Vec<usize> {
        let mut points = Vec::with_capacity(self.interior.len() + 2);
        points.push(0);
        points.extend_from_slice(&self.interior);
        points.push(self.len - 1);
        points
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn valid_cuts_and_points() {
        let cuts = Cuts::new(10, vec![2, 5, 8]).unwrap();
        assert_eq!(cuts.points(), vec![0, 2, 5, 8, 9]);
        assert_eq!(cuts.point(0), 0);
        assert_eq!(cuts.point(4), 9);
        assert_eq!(cuts.count(), 3);
    }

    #[test]
    fn rejects_bad_cuts() {
        assert_eq!(Cuts::new(1, vec![]), Err(Error::TooShort { len: 1 }));
        assert!(matches!(
            Cuts::new(10, vec![0]),
            Err(Error::OutOfRange { cut: 0, .. })
        ));
        assert!(matches!(
            Cuts::new(10, vec![9]),
            Err(Error::OutOfRange { cut: 9, .. })
        ));
        assert!(matches!(
            Cuts::new(10, vec![3, 3]),
            Err(Error::Unsorted { position: 1, .. })
        ));
        assert!(matches!(
            Cuts::new(10, vec![5, 3]),
            Err(Error::Unsorted { .. })
        ));
    }

    #[test]
    fn from_unsorted_cleans() {
        let cuts = Cuts::from_unsorted(10, vec![8, 0, 3, 3, 9, 12]).unwrap();
        assert_eq!(cuts.interior(), &[3, 8]);
    }
}
