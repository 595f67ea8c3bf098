//! G-means (Hamerly & Elkan 2003): k-means that splits clusters until each looks Gaussian.

use faer::{Mat, MatRef, Side};
use rand::SeedableRng;
use rand::rngs::StdRng;

use crate::anderson_darling::{anderson_darling, anderson_darling_weighted};
use crate::data::{Points, points_from};
use crate::error::{Error, Result};
use crate::kmeans::{kmeans_plus_plus, lloyd, resolve_weights};

/// G-means parameters (builder); `fit` checks them.
///
/// The procedure (the reference `run_gmeans.py` of the fixtures): start from `initial_k`
/// centres (default 1: the mean; more are seeded by k-means++ from `seed`). Each round runs
/// Lloyd on all points from the current centres, then tests every cluster in order: its
/// principal component `v` with eigenvalue `λ` (sample covariance) gives the two children
/// `c ± sqrt(2λ/π) v`, refined by 2-means on the cluster (optionally the best of that and
/// [`GMeans::split_starts`] k-means++ starts); the cluster's points are projected
/// onto the line joining the children, `x·(c₁−c₂)/‖c₁−c₂‖²`, and the Anderson–Darling
/// statistic `A*²` of the projections is compared with `critical_value`. A cluster splits
/// into the two children when `A*² > critical_value` (and `max_k` allows); otherwise it keeps
/// its centre. Children replace their parent in place, so the order of the centres is
/// deterministic. Rounds stop when no cluster splits; the result is that last round's Lloyd
/// centres and labels. Every cluster is tested again in every round.
///
/// Clusters with fewer than `min_cluster_size` points (never fewer than 2), or whose points
/// are identical or project to a single value, or whose 2-means leaves a child without
/// weight, are kept without a test. `K` never exceeds the number of points with positive weight.
///
/// **Sample weights** (optional, finite, `≥ 0`): Lloyd uses weighted means, the principal
/// component comes from the weighted covariance (reliability weights, `ddof = 1` for equal
/// weights), and the test is [`anderson_darling_weighted`]: the weighted empirical CDF with
/// Kish's effective size `(Σw)²/Σw²` as `n`. Points with zero weight take part in nothing but
/// receive a label. Cluster sizes count points with positive weight.
#[derive(Clone, Debug)]
pub struct GMeans {
    critical_value: f64,
    min_cluster_size: usize,
    max_k: Option<usize>,
    initial_k: usize,
    seed: u64,
    max_iterations: usize,
    tolerance: f64,
    split_starts: usize,
}

/// One Anderson–Darling split test.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SplitTest {
    /// Points (with positive weight) in the tested cluster.
    pub cluster_size: usize,
    /// `A*²` of the projections.
    pub a2_star: f64,
    /// Whether the cluster was split.
    pub split: bool,
}

/// Result of [`GMeans::fit`].
#[derive(Clone, Debug)]
pub struct GMeansFit {
    /// Centres, `k × p`.
    pub centers: Mat<f64>,
    /// Nearest centre of every point.
    pub labels: Vec<usize>,
    /// Every test in the order it was made (round by round, cluster by cluster).
    pub trace: Vec<SplitTest>,
    /// Number of rounds.
    pub rounds: usize,
}

impl Default for GMeans {
    fn default() -> Self {
        Self::new()
    }
}

impl GMeans {
    /// Critical value 1.8692 (α = 0.0001), minimum cluster size 8, no maximum `k`, start
    /// from one centre, seed 0, Lloyd with at most 1000 iterations and tolerance 1e-10, and
    /// the split test's 2-means from the principal-component start only.
    pub fn new() -> Self {
        GMeans {
            critical_value: 1.8692,
            min_cluster_size: 8,
            max_k: None,
            initial_k: 1,
            seed: 0,
            max_iterations: 1000,
            tolerance: 1e-10,
            split_starts: 0,
        }
    }
    /// Split when `A*²` exceeds this (finite, > 0).
    pub fn critical_value(mut self, critical_value: f64) -> Self {
        self.critical_value = critical_value;
        self
    }
    /// Clusters with fewer points are not tested.
    pub fn min_cluster_size(mut self, size: usize) -> Self {
        self.min_cluster_size = size;
        self
    }
    /// Never more than this many clusters (≥ `initial_k`).
    pub fn max_k(mut self, max_k: Option<usize>) -> Self {
        self.max_k = max_k;
        self
    }
    /// Number of initial centres (≥ 1).
    pub fn initial_k(mut self, k: usize) -> Self {
        self.initial_k = k;
        self
    }
    /// Seed of the k-means++ seeding (of the initial centres when `initial_k > 1`, and of the
    /// split test's extra starts, [`GMeans::split_starts`]).
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
    /// Maximum Lloyd iterations per k-means run (≥ 1).
    pub fn max_iterations(mut self, max_iterations: usize) -> Self {
        self.max_iterations = max_iterations;
        self
    }
    /// Lloyd stops when no centre coordinate moves by this much.
    pub fn tolerance(mut self, tolerance: f64) -> Self {
        self.tolerance = tolerance;
        self
    }
    /// The split test's 2-means also runs from this many k-means++ starts, and the partition
    /// with the lowest weighted inertia `Σ w ‖x − c‖²` is tested (the principal-component start
    /// wins ties). Lloyd from the principal-component start can end in a worse local optimum,
    /// whose projections look Gaussian although a better split does not
    /// (`tests/data/split_starts.py`). 0 (the default) is Hamerly & Elkan's procedure, which
    /// the reference fixtures follow. The starts are seeded from [`GMeans::seed`], the round
    /// and the cluster, so the result is deterministic.
    pub fn split_starts(mut self, starts: usize) -> Self {
        self.split_starts = starts;
        self
    }

    fn check(&self) -> Result<()> {
        if !self.critical_value.is_finite() || self.critical_value <= 0.0 {
            return Err(Error::InvalidParameter {
                name: "critical_value",
                reason: format!("must be finite and > 0, got {}", self.critical_value),
            });
        }
        if self.initial_k == 0 {
            return Err(Error::InvalidParameter {
                name: "initial_k",
                reason: "must be at least 1".into(),
            });
        }
        if let Some(max_k) = self.max_k
            && max_k < self.initial_k
        {
            return Err(Error::InvalidParameter {
                name: "max_k",
                reason: format!("{max_k} is below initial_k {}", self.initial_k),
            });
        }
        if self.max_iterations == 0 {
            return Err(Error::InvalidParameter {
                name: "max_iterations",
                reason: "must be at least 1".into(),
            });
        }
        if !self.tolerance.is_finite() || self.tolerance < 0.0 {
            return Err(Error::InvalidParameter {
                name: "tolerance",
                reason: format!("must be finite and >= 0, got {}", self.tolerance),
            });
        }
        Ok(())
    }

    /// Runs G-means on the rows of `points` (n × p), optionally weighted.
    pub fn fit(&self, points: MatRef<'_, f64>, weights: Option<&[f64]>) -> Result<GMeansFit> {
        self.check()?;
        let points = points_from(points)?;
        let unweighted = weights.is_none();
        let weights = resolve_weights(weights, points.n)?;
        let positive = weights.iter().filter(|w| **w > 0.0).count();
        if self.initial_k > positive {
            return Err(Error::TooManyComponents {
                k: self.initial_k,
                n: positive,
            });
        }
        let dim = points.dim;
        let mut centers = if self.initial_k == 1 {
            weighted_mean(&points, &weights, &(0..points.n).collect::<Vec<_>>())
        } else {
            kmeans_plus_plus(
                &points,
                &weights,
                self.initial_k,
                &mut StdRng::seed_from_u64(self.seed),
            )
        };
        // Never more clusters than points with positive weight.
        let max_k = self
            .max_k
            .unwrap_or(usize::MAX)
            .min(positive.max(self.initial_k));
        let min_size = self.min_cluster_size.max(2);
        let mut trace = Vec::new();
        let mut rounds = 0;
        loop {
            rounds += 1;
            let result = lloyd(
                &points,
                &weights,
                centers,
                self.tolerance,
                self.max_iterations,
            );
            let k = result.centers.len() / dim;
            let mut members: Vec<Vec<usize>> = vec![Vec::new(); k];
            for i in 0..points.n {
                if weights[i] > 0.0 {
                    members[result.labels[i]].push(i);
                }
            }
            let mut next: Vec<f64> = Vec::with_capacity(2 * k * dim);
            let mut count = 0;
            for (j, indices) in members.iter().enumerate() {
                let parent = &result.centers[j * dim..(j + 1) * dim];
                let remaining = k - j - 1;
                let test = if indices.len() >= min_size && count + 2 + remaining <= max_k {
                    self.split_test(&points, &weights, indices, unweighted, rounds)
                } else {
                    None
                };
                match test {
                    Some((a2_star, children)) => {
                        let split = a2_star > self.critical_value;
                        trace.push(SplitTest {
                            cluster_size: indices.len(),
                            a2_star,
                            split,
                        });
                        if split {
                            next.extend_from_slice(&children);
                            count += 2;
                        } else {
                            next.extend_from_slice(parent);
                            count += 1;
                        }
                    }
                    None => {
                        next.extend_from_slice(parent);
                        count += 1;
                    }
                }
            }
            if count == k {
                let centers = Mat::from_fn(k, dim, |i, j| result.centers[i * dim + j]);
                return Ok(GMeansFit {
                    centers,
                    labels: result.labels,
                    trace,
                    rounds,
                });
            }
            centers = next;
        }
    }

    /// `A*²` of one cluster and its two children (`2p` values), or `None` if it cannot be tested.
    fn split_test(
        &self,
        points: &Points,
        weights: &[f64],
        indices: &[usize],
        unweighted: bool,
        round: usize,
    ) -> Option<(f64, Vec<f64>)> {
        let dim = points.dim;
        let cluster = points.select(indices);
        let cluster_weights: Vec<f64> = indices.iter().map(|&i| weights[i]).collect();
        let all: Vec<usize> = (0..cluster.n).collect();
        let center = weighted_mean(&cluster, &cluster_weights, &all);
        // Weighted sample covariance (reliability weights; ddof = 1 for unit weights).
        let v1: f64 = cluster_weights.iter().sum();
        let v2: f64 = cluster_weights.iter().map(|w| w * w).sum();
        let denominator = v1 - v2 / v1;
        if denominator.is_nan() || denominator <= 0.0 {
            return None;
        }
        let mut covariance = Mat::<f64>::zeros(dim, dim);
        for i in 0..cluster.n {
            let x = cluster.point(i);
            let w = cluster_weights[i];
            for b in 0..dim {
                let db = w * (x[b] - center[b]);
                for a in b..dim {
                    covariance[(a, b)] += db * (x[a] - center[a]);
                }
            }
        }
        for b in 0..dim {
            for a in b..dim {
                let value = covariance[(a, b)] / denominator;
                covariance[(a, b)] = value;
                covariance[(b, a)] = value;
            }
        }
        let eigen = covariance.self_adjoint_eigen(Side::Lower).ok()?;
        let lambda = eigen.S()[dim - 1];
        if !lambda.is_finite() || lambda <= 0.0 {
            return None;
        }
        let vector = eigen.U().col(dim - 1);
        // Sign convention: the largest-magnitude component is positive (the test is symmetric;
        // only the order of the two children depends on it).
        let mut pivot = 0;
        for a in 1..dim {
            if vector[a].abs() > vector[pivot].abs() {
                pivot = a;
            }
        }
        let sign = if vector[pivot] < 0.0 { -1.0 } else { 1.0 };
        let offset = (2.0 * lambda / std::f64::consts::PI).sqrt();
        let mut initial = Vec::with_capacity(2 * dim);
        initial.extend((0..dim).map(|a| center[a] + sign * offset * vector[a]));
        initial.extend((0..dim).map(|a| center[a] - sign * offset * vector[a]));
        let mut two_means = lloyd(
            &cluster,
            &cluster_weights,
            initial,
            self.tolerance,
            self.max_iterations,
        );
        if self.split_starts > 0 {
            // One stream per (seed, round, cluster): the cluster is named by its first point.
            let stream = ((round as u64) << 32) ^ indices[0] as u64;
            let mut rng =
                StdRng::seed_from_u64(self.seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15));
            for _ in 0..self.split_starts {
                let start = kmeans_plus_plus(&cluster, &cluster_weights, 2, &mut rng);
                let candidate = lloyd(
                    &cluster,
                    &cluster_weights,
                    start,
                    self.tolerance,
                    self.max_iterations,
                );
                if candidate.inertia < two_means.inertia {
                    two_means = candidate;
                }
            }
        }
        // A child without weight would add an empty centre and the same cluster would be
        // tested again in the next round: no split.
        let first_weight: f64 = (0..cluster.n)
            .filter(|&i| two_means.labels[i] == 0)
            .map(|i| cluster_weights[i])
            .sum();
        if first_weight <= 0.0 || first_weight >= v1 {
            return None;
        }
        let children = two_means.centers;
        let direction: Vec<f64> = (0..dim).map(|a| children[a] - children[dim + a]).collect();
        let norm: f64 = direction.iter().map(|d| d * d).sum();
        if !norm.is_finite() || norm <= 0.0 {
            return None;
        }
        let projections: Vec<f64> = (0..cluster.n)
            .map(|i| {
                cluster
                    .point(i)
                    .iter()
                    .zip(&direction)
                    .map(|(x, d)| x * d)
                    .sum::<f64>()
                    / norm
            })
            .collect();
        let statistic = if unweighted {
            anderson_darling(&projections)
        } else {
            anderson_darling_weighted(&projections, &cluster_weights)
        };
        statistic.ok().map(|s| (s.a2_star, children))
    }
}

/// Weighted mean of the selected points.
fn weighted_mean(points: &Points, weights: &[f64], indices: &[usize]) -> Vec<f64> {
    let mut mean = vec![0.0; points.dim];
    let mut total = 0.0;
    for &i in indices {
        let w = weights[i];
        if w > 0.0 {
            total += w;
            for (m, x) in mean.iter_mut().zip(points.point(i)) {
                *m += w * x;
            }
        }
    }
    mean.iter_mut().for_each(|m| *m /= total);
    mean
}
