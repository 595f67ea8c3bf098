//! Weighted k-means (Lloyd's algorithm) with k-means++ seeding.

use faer::{Mat, MatRef};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;

use crate::data::{Points, check_weights, points_from, squared_distance};
use crate::error::{Error, Result};

/// Weighted k-means parameters (builder). `fit` checks them.
///
/// Lloyd iterations alternate nearest-centre assignment (ties go to the lowest index) and
/// weighted means; a cluster that receives no weight keeps its centre. Iteration stops when no
/// centre coordinate moves by `tolerance` or more, or after `max_iterations`; labels are then
/// recomputed for the final centres. Seeding is k-means++ (first centre drawn with
/// probability ∝ `w`, the next ones ∝ `w · D²`) from `StdRng::seed_from_u64(seed)`; if all
/// remaining `D²` are zero (fewer distinct points than `k`) the centre is drawn ∝ `w`, so the
/// result has duplicate centres and empty clusters.
#[derive(Clone, Debug)]
pub struct KMeans {
    k: usize,
    seed: u64,
    max_iterations: usize,
    tolerance: f64,
}

/// Result of [`KMeans::fit`].
#[derive(Clone, Debug)]
pub struct KMeansFit {
    /// Centres, `k × p`.
    pub centers: Mat<f64>,
    /// Index of the nearest centre for every point (also points of weight zero).
    pub labels: Vec<usize>,
    /// `Σ_i w_i ‖x_i − c_{label_i}‖²`.
    pub inertia: f64,
    /// Lloyd iterations run.
    pub iterations: usize,
}

impl KMeans {
    /// `k` clusters; seed 0, at most 300 iterations, tolerance 1e-10.
    pub fn new(k: usize) -> Self {
        KMeans {
            k,
            seed: 0,
            max_iterations: 300,
            tolerance: 1e-10,
        }
    }
    /// Seed of the k-means++ sampling.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
    /// Maximum number of Lloyd iterations (≥ 1).
    pub fn max_iterations(mut self, max_iterations: usize) -> Self {
        self.max_iterations = max_iterations;
        self
    }
    /// Stop when the largest change of a centre coordinate is below this (≥ 0).
    pub fn tolerance(mut self, tolerance: f64) -> Self {
        self.tolerance = tolerance;
        self
    }

    fn check(&self) -> Result<()> {
        if self.k == 0 {
            return Err(Error::InvalidParameter {
                name: "k",
                reason: "must be at least 1".into(),
            });
        }
        check_lloyd(self.max_iterations, self.tolerance)
    }

    /// Clusters the rows of `points` (n × p) with optional sample weights (default all one).
    ///
    /// Errors: bad parameters, empty or non-finite points, bad weights, and
    /// [`Error::TooManyComponents`] when `k` exceeds the number of points with positive weight.
    pub fn fit(&self, points: MatRef<'_, f64>, weights: Option<&[f64]>) -> Result<KMeansFit> {
        self.check()?;
        let points = points_from(points)?;
        let weights = resolve_weights(weights, points.n)?;
        let positive = weights.iter().filter(|w| **w > 0.0).count();
        if self.k > positive {
            return Err(Error::TooManyComponents {
                k: self.k,
                n: positive,
            });
        }
        let mut rng = StdRng::seed_from_u64(self.seed);
        let centers = kmeans_plus_plus(&points, &weights, self.k, &mut rng);
        let result = lloyd(
            &points,
            &weights,
            centers,
            self.tolerance,
            self.max_iterations,
        );
        Ok(result.into_fit(points.dim))
    }

    /// Lloyd iterations from given initial centres (`k × p`), no seeding.
    pub fn fit_from_centers(
        &self,
        points: MatRef<'_, f64>,
        weights: Option<&[f64]>,
        centers: MatRef<'_, f64>,
    ) -> Result<KMeansFit> {
        check_lloyd(self.max_iterations, self.tolerance)?;
        let points = points_from(points)?;
        let weights = resolve_weights(weights, points.n)?;
        if centers.ncols() != points.dim {
            return Err(Error::DimensionMismatch {
                what: "centers (columns)",
                expected: points.dim,
                found: centers.ncols(),
            });
        }
        let centers = points_from(centers).map_err(|error| match error {
            Error::NonFinite { row, column, .. } => Error::NonFinite {
                what: "centers",
                row,
                column,
            },
            Error::Empty { .. } => Error::Empty { what: "centers" },
            other => other,
        })?;
        let result = lloyd(
            &points,
            &weights,
            centers.values,
            self.tolerance,
            self.max_iterations,
        );
        Ok(result.into_fit(points.dim))
    }
}

fn check_lloyd(max_iterations: usize, tolerance: f64) -> Result<()> {
    if max_iterations == 0 {
        return Err(Error::InvalidParameter {
            name: "max_iterations",
            reason: "must be at least 1".into(),
        });
    }
    if !tolerance.is_finite() || tolerance < 0.0 {
        return Err(Error::InvalidParameter {
            name: "tolerance",
            reason: format!("must be finite and >= 0, got {tolerance}"),
        });
    }
    Ok(())
}

pub(crate) fn resolve_weights(weights: Option<&[f64]>, n: usize) -> Result<Vec<f64>> {
    match weights {
        Some(weights) => {
            check_weights(weights, n)?;
            Ok(weights.to_vec())
        }
        None => Ok(vec![1.0; n]),
    }
}

/// Internal result of Lloyd's algorithm; centres stored point-wise (`k` slices of `p`).
pub(crate) struct Lloyd {
    pub centers: Vec<f64>,
    pub labels: Vec<usize>,
    pub inertia: f64,
    pub iterations: usize,
}

impl Lloyd {
    fn into_fit(self, dim: usize) -> KMeansFit {
        let k = self.centers.len() / dim;
        KMeansFit {
            centers: Mat::from_fn(k, dim, |i, j| self.centers[i * dim + j]),
            labels: self.labels,
            inertia: self.inertia,
            iterations: self.iterations,
        }
    }
}

/// Nearest centre of every point (lowest index on ties) and the weighted inertia.
///
/// The points are labelled in parallel when there are many (each label is computed alone);
/// the inertia is summed in point order, so nothing depends on the number of threads.
pub(crate) fn assign(
    points: &Points,
    weights: &[f64],
    centers: &[f64],
    labels: &mut [usize],
) -> f64 {
    /// Fewer points than this are labelled on the calling thread.
    const PARALLEL: usize = 4096;
    let dim = points.dim;
    let k = centers.len() / dim;
    let nearest = |i: usize| {
        let x = points.point(i);
        let mut best = 0;
        let mut best_distance = f64::INFINITY;
        for c in 0..k {
            let distance = squared_distance(x, &centers[c * dim..(c + 1) * dim]);
            if distance < best_distance {
                best_distance = distance;
                best = c;
            }
        }
        (best, best_distance)
    };
    let found: Vec<(usize, f64)> = if points.n >= PARALLEL {
        (0..points.n).into_par_iter().map(nearest).collect()
    } else {
        (0..points.n).map(nearest).collect()
    };
    let mut inertia = 0.0;
    for (i, (label, distance)) in found.into_iter().enumerate() {
        labels[i] = label;
        inertia += weights[i] * distance;
    }
    inertia
}

/// Lloyd's algorithm from `centers` (k slices of p values).
pub(crate) fn lloyd(
    points: &Points,
    weights: &[f64],
    mut centers: Vec<f64>,
    tolerance: f64,
    max_iterations: usize,
) -> Lloyd {
    let dim = points.dim;
    let k = centers.len() / dim;
    let mut labels = vec![0; points.n];
    let mut sums = vec![0.0; k * dim];
    let mut totals = vec![0.0; k];
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        assign(points, weights, &centers, &mut labels);
        sums.iter_mut().for_each(|v| *v = 0.0);
        totals.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..points.n {
            let w = weights[i];
            if w == 0.0 {
                continue;
            }
            let c = labels[i];
            totals[c] += w;
            for (s, x) in sums[c * dim..(c + 1) * dim].iter_mut().zip(points.point(i)) {
                *s += w * x;
            }
        }
        let mut shift: f64 = 0.0;
        for c in 0..k {
            if totals[c] > 0.0 {
                for j in 0..dim {
                    let updated = sums[c * dim + j] / totals[c];
                    shift = shift.max((updated - centers[c * dim + j]).abs());
                    centers[c * dim + j] = updated;
                }
            }
        }
        if shift < tolerance {
            break;
        }
    }
    let inertia = assign(points, weights, &centers, &mut labels);
    Lloyd {
        centers,
        labels,
        inertia,
        iterations,
    }
}

/// k-means++ seeding (weighted D² sampling).
pub(crate) fn kmeans_plus_plus(
    points: &Points,
    weights: &[f64],
    k: usize,
    rng: &mut StdRng,
) -> Vec<f64> {
    let dim = points.dim;
    let mut centers = Vec::with_capacity(k * dim);
    let first = sample_index(weights, rng);
    centers.extend_from_slice(points.point(first));
    let mut nearest: Vec<f64> = (0..points.n)
        .map(|i| squared_distance(points.point(i), points.point(first)))
        .collect();
    let mut scores = vec![0.0; points.n];
    for _ in 1..k {
        for i in 0..points.n {
            scores[i] = weights[i] * nearest[i];
        }
        let next = if scores.iter().sum::<f64>() > 0.0 {
            sample_index(&scores, rng)
        } else {
            sample_index(weights, rng)
        };
        let center = points.point(next).to_vec();
        for i in 0..points.n {
            nearest[i] = nearest[i].min(squared_distance(points.point(i), &center));
        }
        centers.extend_from_slice(&center);
    }
    centers
}

/// Draws an index with probability ∝ `scores` (non-negative, positive sum).
fn sample_index(scores: &[f64], rng: &mut StdRng) -> usize {
    let total: f64 = scores.iter().sum();
    let target = rng.random::<f64>() * total;
    let mut cumulative = 0.0;
    let mut last_positive = 0;
    for (i, &s) in scores.iter().enumerate() {
        if s > 0.0 {
            cumulative += s;
            last_positive = i;
            if cumulative > target {
                return i;
            }
        }
    }
    last_positive
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Mat<f64> {
        // Two tight groups around (0,0) and (10,10).
        Mat::from_fn(8, 2, |i, j| {
            let base = if i < 4 { 0.0 } else { 10.0 };
            base + 0.1 * ((i % 4) as f64) + 0.05 * j as f64
        })
    }

    #[test]
    fn two_groups_brute_force() {
        let points = grid();
        let fit = KMeans::new(2).seed(3).fit(points.as_ref(), None).unwrap();
        // Brute force over all 2^8 labellings: minimal inertia.
        let mut best = f64::INFINITY;
        for mask in 1u32..255 {
            let mut inertia = 0.0;
            for group in [0, 1] {
                let members: Vec<usize> = (0..8).filter(|i| ((mask >> i) & 1) == group).collect();
                for j in 0..2 {
                    let mean =
                        members.iter().map(|&i| points[(i, j)]).sum::<f64>() / members.len() as f64;
                    inertia += members
                        .iter()
                        .map(|&i| (points[(i, j)] - mean).powi(2))
                        .sum::<f64>();
                }
            }
            best = best.min(inertia);
        }
        assert!((fit.inertia - best).abs() < 1e-12);
        assert_eq!(fit.labels[0..4], [fit.labels[0]; 4]);
        assert_eq!(fit.labels[4..8], [fit.labels[4]; 4]);
        assert_ne!(fit.labels[0], fit.labels[4]);
    }

    #[test]
    fn weights_are_means_weights() {
        let points = Mat::from_fn(3, 1, |i, _| i as f64);
        let fit = KMeans::new(1)
            .fit(points.as_ref(), Some(&[1.0, 0.0, 3.0]))
            .unwrap();
        assert!((fit.centers[(0, 0)] - 1.5).abs() < 1e-15);
        assert!((fit.inertia - (1.5f64.powi(2) + 3.0 * 0.25)).abs() < 1e-12);
    }

    #[test]
    fn degenerate_inputs() {
        let points = grid();
        assert!(matches!(
            KMeans::new(9).fit(points.as_ref(), None),
            Err(Error::TooManyComponents { k: 9, n: 8 })
        ));
        assert!(matches!(
            KMeans::new(0).fit(points.as_ref(), None),
            Err(Error::InvalidParameter { .. })
        ));
        let mut bad = grid();
        bad[(2, 1)] = f64::NAN;
        assert!(matches!(
            KMeans::new(2).fit(bad.as_ref(), None),
            Err(Error::NonFinite {
                row: 2,
                column: 1,
                ..
            })
        ));
        let w = [1.0, 1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0];
        assert!(matches!(
            KMeans::new(2).fit(points.as_ref(), Some(&w)),
            Err(Error::InvalidWeight { index: 2, .. })
        ));
        assert!(matches!(
            KMeans::new(2).fit(points.as_ref(), Some(&[0.0; 8])),
            Err(Error::ZeroTotalWeight)
        ));
        // Identical points: documented behaviour, duplicate centres, zero inertia.
        let same = Mat::from_fn(5, 3, |_, j| j as f64);
        let fit = KMeans::new(3).fit(same.as_ref(), None).unwrap();
        assert_eq!(fit.inertia, 0.0);
        for c in 0..3 {
            for j in 0..3 {
                assert_eq!(fit.centers[(c, j)], j as f64);
            }
        }
    }
}
