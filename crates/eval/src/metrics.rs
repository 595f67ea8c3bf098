//! Ground-truth segmentation metrics and encoding lengths.
//!
//! - [`encoding_bits`]: the paper's encoding length (section "Encoding Lengths of the Different
//!   Segmentations"), `N_τ = |S_τ| · ⌈log₂ |M|⌉` (re-exported from `probs`).
//! - [`hungarian`]: exact rectangular minimum-cost assignment (shortest augmenting paths with
//!   potentials, `O(n² m)`).
//! - [`hamming_distance`]: fraction of mislabelled samples after optimal one-to-one label
//!   matching (the BP-HMM literature's convention, NPBayesHMM `calcHammingDistance`).
//! - [`boundary_scores`] (and [`boundary_scores_in_windows`] for boundaries that are intervals):
//!   boundary precision / recall / F1 within a tolerance, greedy one-to-one
//!   matching; [`best_shift_boundary_scores`] after the best constant shift of the estimate
//!   along the candidate cuts.
//! - [`normalized_mutual_information`] (arithmetic normalisation) and [`adjusted_rand_index`].
//!
//! All of them follow the reference script `shared/fixtures/metrics/seg_metrics.py` (and
//! scikit-learn's `normalized_mutual_info_score` / `adjusted_rand_score` for the last two),
//! including their conventions for degenerate inputs.
//!
//! ```
//! use probseg_eval::metrics::{boundaries_from_labels, boundary_scores, hamming_distance};
//! let truth = [0, 0, 0, 1, 1, 1, 2, 2];
//! let estimate = [7, 7, 7, 7, 3, 3, 9, 9];
//! // One sample (index 3) is mislabelled after matching 7→0, 3→1, 9→2.
//! assert!((hamming_distance(&truth, &estimate).unwrap() - 1.0 / 8.0).abs() < 1e-12);
//! let scores = boundary_scores(&boundaries_from_labels(&truth), &boundaries_from_labels(&estimate), 1);
//! assert_eq!((scores.precision, scores.recall), (1.0, 1.0));
//! ```

use std::collections::BTreeMap;

/// Errors of the metrics module.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MetricsError {
    /// The two label sequences differ in length.
    #[error("label sequences differ in length: truth has {truth} samples, estimate has {estimate}")]
    LengthMismatch {
        /// Length of the first (ground-truth) sequence.
        truth: usize,
        /// Length of the second (estimated) sequence.
        estimate: usize,
    },
    /// A metric was asked for on empty input.
    #[error("empty input: {what}")]
    Empty {
        /// What was empty.
        what: &'static str,
    },
    /// A cost matrix row has a different length from the first row.
    #[error("cost matrix row {row} has {found} columns, row 0 has {expected}")]
    RaggedMatrix {
        /// Index of the offending row.
        row: usize,
        /// Number of columns of row 0.
        expected: usize,
        /// Number of columns of the offending row.
        found: usize,
    },
    /// A cost matrix entry is NaN or infinite.
    #[error("cost matrix entry ({row}, {column}) is not finite: {value}")]
    NonFinite {
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        column: usize,
        /// The offending value.
        value: f64,
    },
    /// Per-trajectory lists of different lengths.
    #[error(
        "{truth} true, {estimate} estimated and {candidates} candidate lists: one each per trajectory"
    )]
    TrajectoryCountMismatch {
        /// Number of true boundary lists.
        truth: usize,
        /// Number of estimated cut lists.
        estimate: usize,
        /// Number of candidate lists.
        candidates: usize,
    },
    /// An estimated cut that is not one of its trajectory's candidates.
    #[error("trajectory {trajectory}: estimated cut {cut} is not a candidate")]
    NotACandidate {
        /// Index of the trajectory.
        trajectory: usize,
        /// The estimated cut.
        cut: usize,
    },
}

/// Result type of the metrics module.
pub type Result<T> = std::result::Result<T, MetricsError>;

/// The paper's encoding length of one trajectory, `N_τ = |S_τ| · ⌈log₂ |M|⌉` bits: defined in
/// `probs` beside the library it measures, re-exported here with the other metrics.
pub use probs::encoding_bits;

/// Marker in the output of [`hungarian`] for a row left without a column (only when there are
/// more rows than columns).
pub const UNASSIGNED: usize = usize::MAX;

/// Exact rectangular minimum-cost assignment: `result[row]` is the column assigned to `row`;
/// assigned columns are distinct and the total cost `Σ cost[row][result[row]]` is minimal.
///
/// With `rows ≤ columns` every row is assigned. With `rows > columns` exactly `columns` rows
/// are assigned (the set of rows that minimises the total) and the others get [`UNASSIGNED`].
/// An empty matrix gives an empty vector.
///
/// This function never fails: entries that are NaN or `+∞` are treated as forbidden (replaced by
/// a penalty larger than any total of finite entries, so they are used only when no assignment
/// avoids them), `-∞` is clamped to the most negative finite cost, and missing entries of
/// ragged rows are forbidden. Use [`try_hungarian`] to reject such input instead.
///
/// ```
/// use probseg_eval::metrics::hungarian;
/// let cost = vec![vec![4.0, 1.0, 3.0], vec![2.0, 0.0, 5.0]];
/// assert_eq!(hungarian(&cost), vec![1, 0]); // 1 + 2 = 3
/// ```
pub fn hungarian(cost: &[Vec<f64>]) -> Vec<usize> {
    let rows = cost.len();
    let columns = cost.iter().map(Vec::len).max().unwrap_or(0);
    if rows == 0 || columns == 0 {
        return vec![UNASSIGNED; rows];
    }
    let finite_max = cost
        .iter()
        .flatten()
        .filter(|v| v.is_finite())
        .fold(0.0_f64, |acc, v| acc.max(v.abs()));
    let penalty = (finite_max + 1.0) * (rows.max(columns) as f64 + 1.0) * 2.0;
    let dense: Vec<f64> = (0..rows)
        .flat_map(|row| {
            (0..columns).map(move |column| match cost[row].get(column) {
                Some(&value) if value.is_finite() => value,
                Some(&value) if value == f64::NEG_INFINITY => -finite_max,
                _ => penalty,
            })
        })
        .collect();
    assign_dense(&dense, rows, columns)
}

/// [`hungarian`] with validation: returns an error for ragged rows or non-finite entries.
/// An empty matrix gives an empty vector.
pub fn try_hungarian(cost: &[Vec<f64>]) -> Result<Vec<usize>> {
    let rows = cost.len();
    if rows == 0 {
        return Ok(Vec::new());
    }
    let columns = cost[0].len();
    let mut dense = Vec::with_capacity(rows * columns);
    for (row, values) in cost.iter().enumerate() {
        if values.len() != columns {
            return Err(MetricsError::RaggedMatrix {
                row,
                expected: columns,
                found: values.len(),
            });
        }
        for (column, &value) in values.iter().enumerate() {
            if !value.is_finite() {
                return Err(MetricsError::NonFinite { row, column, value });
            }
            dense.push(value);
        }
    }
    if columns == 0 {
        return Ok(vec![UNASSIGNED; rows]);
    }
    Ok(assign_dense(&dense, rows, columns))
}

/// Assignment on a dense row-major finite matrix with `rows, columns ≥ 1`.
fn assign_dense(cost: &[f64], rows: usize, columns: usize) -> Vec<usize> {
    if rows <= columns {
        shortest_augmenting_path(|row, column| cost[row * columns + column], rows, columns)
    } else {
        // Transpose: assign every column to a distinct row, then invert.
        let column_to_row =
            shortest_augmenting_path(|column, row| cost[row * columns + column], columns, rows);
        let mut result = vec![UNASSIGNED; rows];
        for (column, &row) in column_to_row.iter().enumerate() {
            result[row] = column;
        }
        result
    }
}

/// Shortest augmenting path Hungarian algorithm with dual potentials (Jonker–Volgenant style,
/// `O(n² m)`) for `n ≤ m`. Returns the column of every row.
fn shortest_augmenting_path(cost: impl Fn(usize, usize) -> f64, n: usize, m: usize) -> Vec<usize> {
    debug_assert!(n <= m);
    // 1-based internal indexing; index 0 of the columns is the virtual start.
    let mut row_potential = vec![0.0_f64; n + 1];
    let mut column_potential = vec![0.0_f64; m + 1];
    let mut row_of_column = vec![0_usize; m + 1];
    let mut previous = vec![0_usize; m + 1];
    let mut min_slack = vec![f64::INFINITY; m + 1];
    let mut visited = vec![false; m + 1];
    for row in 1..=n {
        row_of_column[0] = row;
        let mut column0 = 0_usize;
        min_slack.fill(f64::INFINITY);
        visited.fill(false);
        loop {
            visited[column0] = true;
            let row0 = row_of_column[column0];
            let mut delta = f64::INFINITY;
            let mut column1 = 0_usize;
            for column in 1..=m {
                if visited[column] {
                    continue;
                }
                let slack =
                    cost(row0 - 1, column - 1) - row_potential[row0] - column_potential[column];
                if slack < min_slack[column] {
                    min_slack[column] = slack;
                    previous[column] = column0;
                }
                if min_slack[column] < delta {
                    delta = min_slack[column];
                    column1 = column;
                }
            }
            for column in 0..=m {
                if visited[column] {
                    row_potential[row_of_column[column]] += delta;
                    column_potential[column] -= delta;
                } else {
                    min_slack[column] -= delta;
                }
            }
            column0 = column1;
            if row_of_column[column0] == 0 {
                break;
            }
        }
        // Augment along the path back to the virtual column.
        loop {
            let column1 = previous[column0];
            row_of_column[column0] = row_of_column[column1];
            column0 = column1;
            if column0 == 0 {
                break;
            }
        }
    }
    let mut result = vec![UNASSIGNED; n];
    for column in 1..=m {
        if row_of_column[column] != 0 {
            result[row_of_column[column] - 1] = column - 1;
        }
    }
    result
}

/// Contingency table of two equally long label sequences: the sorted distinct labels of `a`
/// and `b` and `counts[i][j]` = number of samples with the `i`-th label of `a` and the `j`-th of
/// `b`.
struct Contingency {
    counts: Vec<Vec<u64>>,
    samples: u64,
}

impl Contingency {
    fn new(a: &[usize], b: &[usize]) -> Result<Self> {
        check_lengths(a, b)?;
        let index_a = dense_index(a);
        let index_b = dense_index(b);
        let mut counts = vec![vec![0_u64; index_b.len()]; index_a.len()];
        for (label_a, label_b) in a.iter().zip(b) {
            counts[index_a[label_a]][index_b[label_b]] += 1;
        }
        Ok(Self {
            counts,
            samples: a.len() as u64,
        })
    }

    fn row_sums(&self) -> Vec<u64> {
        self.counts.iter().map(|row| row.iter().sum()).collect()
    }

    fn column_sums(&self) -> Vec<u64> {
        let mut sums = vec![0_u64; self.counts[0].len()];
        for row in &self.counts {
            for (sum, count) in sums.iter_mut().zip(row) {
                *sum += count;
            }
        }
        sums
    }
}

/// Both sequences non-empty and equally long.
fn check_lengths(truth: &[usize], estimate: &[usize]) -> Result<()> {
    if truth.len() != estimate.len() {
        return Err(MetricsError::LengthMismatch {
            truth: truth.len(),
            estimate: estimate.len(),
        });
    }
    if truth.is_empty() {
        return Err(MetricsError::Empty {
            what: "label sequences",
        });
    }
    Ok(())
}

/// Map every distinct label to its rank among the sorted distinct labels.
fn dense_index(labels: &[usize]) -> BTreeMap<usize, usize> {
    let mut index: BTreeMap<usize, usize> = labels.iter().map(|&label| (label, 0)).collect();
    for (rank, value) in index.values_mut().enumerate() {
        *value = rank;
    }
    index
}

/// Hungarian-matched Hamming distance: the fraction of samples whose estimated label differs
/// from the true one after the optimal one-to-one matching of estimated labels to true labels
/// (maximum total overlap, [`hungarian`]). Estimated labels left unmatched (more estimated than
/// true labels) count as errors. This is the convention of the BP-HMM literature (NPBayesHMM
/// `calcHammingDistance`) and of `seg_metrics.py`.
///
/// Errors: [`MetricsError::LengthMismatch`], [`MetricsError::Empty`].
pub fn hamming_distance(truth: &[usize], estimate: &[usize]) -> Result<f64> {
    let matched = matched_overlap(truth, estimate)?;
    Ok(1.0 - matched as f64 / truth.len() as f64)
}

/// The lowest [`hamming_distance`] any estimate with at most `labels` distinct labels can
/// reach against `truth`: `1 − (n₁ + … + n_labels) / n`, with `n₁ ≥ n₂ ≥ …` the sizes of the
/// true classes. A one-to-one matching pairs at most `labels` true classes with estimated
/// labels, so at most their samples agree; labelling those classes exactly and the rest with
/// any of their labels reaches it. It says whether a library of that size could meet a goal
/// on Hamming distance at all, whatever its segmentation.
///
/// Errors: [`MetricsError::Empty`] when `truth` is empty.
pub fn hamming_floor(truth: &[usize], labels: usize) -> Result<f64> {
    if truth.is_empty() {
        return Err(MetricsError::Empty {
            what: "label sequences",
        });
    }
    let mut sizes: Vec<usize> = truth
        .iter()
        .fold(BTreeMap::<usize, usize>::new(), |mut counts, &label| {
            *counts.entry(label).or_default() += 1;
            counts
        })
        .into_values()
        .collect();
    sizes.sort_unstable_by(|a, b| b.cmp(a));
    let covered: usize = sizes.iter().take(labels).sum();
    Ok(1.0 - covered as f64 / truth.len() as f64)
}

/// The optimal one-to-one matching of estimated labels to true labels used by
/// [`hamming_distance`]: pairs `(estimated label, true label)`, sorted by estimated label.
/// Estimated labels without a partner are absent.
pub fn label_matching(truth: &[usize], estimate: &[usize]) -> Result<Vec<(usize, usize)>> {
    check_lengths(truth, estimate)?;
    let table = Contingency::new(estimate, truth)?;
    let estimate_labels: Vec<usize> = dense_index(estimate).into_keys().collect();
    let truth_labels: Vec<usize> = dense_index(truth).into_keys().collect();
    let assignment = overlap_assignment(&table);
    Ok(assignment
        .iter()
        .enumerate()
        .filter(|&(_, &column)| column != UNASSIGNED)
        .map(|(row, &column)| (estimate_labels[row], truth_labels[column]))
        .collect())
}

fn overlap_assignment(table: &Contingency) -> Vec<usize> {
    let cost: Vec<Vec<f64>> = table
        .counts
        .iter()
        .map(|row| row.iter().map(|&count| -(count as f64)).collect())
        .collect();
    hungarian(&cost)
}

fn matched_overlap(truth: &[usize], estimate: &[usize]) -> Result<u64> {
    check_lengths(truth, estimate)?;
    let table = Contingency::new(estimate, truth)?;
    let assignment = overlap_assignment(&table);
    Ok(assignment
        .iter()
        .enumerate()
        .filter(|&(_, &column)| column != UNASSIGNED)
        .map(|(row, &column)| table.counts[row][column])
        .sum())
}

/// Boundary precision, recall and F1 (see [`boundary_scores`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundaryScores {
    /// Matched estimated boundaries / estimated boundaries.
    pub precision: f64,
    /// Matched true boundaries / true boundaries.
    pub recall: f64,
    /// Harmonic mean of precision and recall (0 when both are 0).
    pub f1: f64,
}

/// Boundary precision / recall / F1 of estimated cut indices against true ones, exactly as
/// `seg_metrics.py` (`boundary_prf`) defines them: true boundaries are visited in increasing
/// order, each is matched to the nearest still unused estimated boundary with
/// `|b_true − b_est| ≤ tolerance` (ties to the smaller index); every match is a true positive.
///
/// `precision = tp / |estimate|` (1 if there are neither estimated nor true boundaries, 0 if
/// only the estimate is empty), `recall = tp / |truth|` (1 if there are no true boundaries),
/// `f1 = 2PR / (P + R)` (0 if `P + R = 0`). Both inputs are treated as sets (sorted, duplicates
/// removed).
pub fn boundary_scores(truth: &[usize], estimate: &[usize], tolerance: usize) -> BoundaryScores {
    let windows: Vec<(usize, usize)> = truth.iter().map(|&b| (b, b)).collect();
    boundary_scores_in_windows(&windows, estimate, tolerance)
}

/// Distance of row `b` to the window of rows `[lo, hi]`: `max(lo − b, b − hi, 0)` (`lo ≤ hi`).
pub fn window_distance((lo, hi): (usize, usize), b: usize) -> usize {
    lo.saturating_sub(b).max(b.saturating_sub(hi))
}

/// [`boundary_scores`] for true boundaries that are intervals of rows rather than single rows,
/// such as a pause between two movements, in which every cut is equally right: an estimated
/// boundary `b` is within the tolerance of the window `[lo, hi]` when its distance to it
/// ([`window_distance`]) is at most `tolerance`. Windows are visited in increasing order of
/// `(lo, hi)`; each is matched to the nearest still unused estimated boundary (ties to the
/// smaller index), exactly as [`boundary_scores`] does for windows of one row, which it calls.
/// Windows with `lo > hi` are read as `[hi, lo]`; duplicates count once.
pub fn boundary_scores_in_windows(
    windows: &[(usize, usize)],
    estimate: &[usize],
    tolerance: usize,
) -> BoundaryScores {
    let mut truth: Vec<(usize, usize)> = windows
        .iter()
        .map(|&(lo, hi)| (lo.min(hi), lo.max(hi)))
        .collect();
    truth.sort_unstable();
    truth.dedup();
    let mut estimate = estimate.to_vec();
    estimate.sort_unstable();
    estimate.dedup();
    let mut used = vec![false; estimate.len()];
    let mut true_positives = 0_usize;
    for &window in &truth {
        let best = estimate
            .iter()
            .enumerate()
            .filter(|&(index, &candidate)| {
                !used[index] && window_distance(window, candidate) <= tolerance
            })
            .min_by_key(|&(_, &candidate)| (window_distance(window, candidate), candidate));
        if let Some((index, _)) = best {
            used[index] = true;
            true_positives += 1;
        }
    }
    let precision = if estimate.is_empty() {
        if truth.is_empty() { 1.0 } else { 0.0 }
    } else {
        true_positives as f64 / estimate.len() as f64
    };
    let recall = if truth.is_empty() {
        1.0
    } else {
        true_positives as f64 / truth.len() as f64
    };
    let f1 = if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    BoundaryScores {
        precision,
        recall,
        f1,
    }
}

/// [`BoundaryScores`] after the best constant shift of the estimate along the candidates (see
/// [`best_shift_boundary_scores`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShiftedBoundaryScores {
    /// The scores of the shifted estimate.
    pub scores: BoundaryScores,
    /// The shift, in candidate positions (negative: earlier).
    pub shift: isize,
}

/// Boundary scores ([`boundary_scores_in_windows`], pooled over trajectories) after moving
/// every estimated cut by the same number `s` of candidate positions, `|s| ≤ max_shift`, with
/// the `s` of the highest F1 (ties: smallest `|s|`, then negative first; `s = 0` is the strict
/// score). For estimates whose cuts are consistently one candidate early or late (the joins of
/// the writing task, where a letter's lead-in or exit stroke can go to either letter).
///
/// One entry per trajectory in `truth` (windows `(first, last)`), `estimate` (cuts, each one of
/// the trajectory's candidates) and `candidates` (its candidate cuts). A cut shifted past the
/// first or last candidate of its trajectory stays an estimated boundary that matches nothing.
/// Trajectories never match each other's boundaries.
///
/// Errors: [`MetricsError::TrajectoryCountMismatch`], [`MetricsError::NotACandidate`].
pub fn best_shift_boundary_scores(
    truth: &[Vec<(usize, usize)>],
    estimate: &[Vec<usize>],
    candidates: &[Vec<usize>],
    tolerance: usize,
    max_shift: usize,
) -> Result<ShiftedBoundaryScores> {
    if truth.len() != estimate.len() || truth.len() != candidates.len() {
        return Err(MetricsError::TrajectoryCountMismatch {
            truth: truth.len(),
            estimate: estimate.len(),
            candidates: candidates.len(),
        });
    }
    // Every estimated cut as the index of its candidate, per trajectory.
    let mut positions = Vec::with_capacity(estimate.len());
    for (trajectory, (cuts, options)) in estimate.iter().zip(candidates).enumerate() {
        let mut sorted = options.clone();
        sorted.sort_unstable();
        sorted.dedup();
        let mut indices: Vec<usize> = cuts
            .iter()
            .map(|&cut| {
                sorted
                    .binary_search(&cut)
                    .map_err(|_| MetricsError::NotACandidate { trajectory, cut })
            })
            .collect::<Result<_>>()?;
        indices.sort_unstable();
        indices.dedup();
        positions.push((sorted, indices));
    }
    // Trajectories laid end to end, further apart than any tolerance can bridge.
    let mut offsets = Vec::with_capacity(truth.len());
    let mut offset = 0;
    for (windows, (sorted, _)) in truth.iter().zip(&positions) {
        offsets.push(offset);
        let last = windows
            .iter()
            .map(|&(a, b)| a.max(b))
            .chain(sorted.last().copied())
            .max()
            .unwrap_or(0);
        offset += last + 2 * tolerance + 2;
    }
    let windows: Vec<(usize, usize)> = truth
        .iter()
        .zip(&offsets)
        .flat_map(|(windows, &offset)| windows.iter().map(move |&(a, b)| (a + offset, b + offset)))
        .collect();
    let estimated = positions
        .iter()
        .map(|(_, indices)| indices.len())
        .sum::<usize>();
    let max_shift = max_shift.min(isize::MAX as usize) as isize;
    let mut shifts: Vec<isize> = (-max_shift..=max_shift).collect();
    shifts.sort_by_key(|&s| (s.unsigned_abs(), s > 0));
    let mut best: Option<ShiftedBoundaryScores> = None;
    for shift in shifts {
        let shifted: Vec<usize> = positions
            .iter()
            .zip(&offsets)
            .flat_map(|((sorted, indices), &offset)| {
                indices.iter().filter_map(move |&index| {
                    let moved = index.checked_add_signed(shift)?;
                    sorted.get(moved).map(|&cut| cut + offset)
                })
            })
            .collect();
        let mut scores = boundary_scores_in_windows(&windows, &shifted, tolerance);
        // Cuts shifted off their trajectory's candidates still count as estimated boundaries.
        if shifted.len() < estimated {
            scores.precision *= shifted.len() as f64 / estimated as f64;
            let sum = scores.precision + scores.recall;
            scores.f1 = if sum > 0.0 {
                2.0 * scores.precision * scores.recall / sum
            } else {
                0.0
            };
        }
        if best.is_none_or(|b| scores.f1 > b.scores.f1) {
            best = Some(ShiftedBoundaryScores { scores, shift });
        }
    }
    Ok(best.expect("the shifts include 0"))
}

/// Boundaries of a per-sample label sequence: every index `i ≥ 1` with
/// `labels[i] != labels[i-1]` (the first sample of each new segment), as in `seg_metrics.py`.
pub fn boundaries_from_labels(labels: &[usize]) -> Vec<usize> {
    labels
        .windows(2)
        .enumerate()
        .filter(|(_, pair)| pair[0] != pair[1])
        .map(|(index, _)| index + 1)
        .collect()
}

/// Entropy (nats) of a distribution given by counts summing to `total`.
fn entropy(counts: &[u64], total: u64) -> f64 {
    let total = total as f64;
    counts
        .iter()
        .filter(|&&count| count > 0)
        .map(|&count| {
            let p = count as f64 / total;
            -p * p.ln()
        })
        .sum()
}

/// Normalised mutual information with arithmetic normalisation,
/// `NMI = I(a; b) / ((H(a) + H(b)) / 2)`, the default of scikit-learn's
/// `normalized_mutual_info_score` used by `seg_metrics.py`. Symmetric and invariant under
/// relabelling.
///
/// Degenerate cases as in scikit-learn: if both sequences have a single label the result is 1;
/// otherwise, if the mutual information is 0 (e.g. one sequence is constant) the result is 0.
///
/// Errors: [`MetricsError::LengthMismatch`], [`MetricsError::Empty`].
pub fn normalized_mutual_information(a: &[usize], b: &[usize]) -> Result<f64> {
    let table = Contingency::new(a, b)?;
    let rows = table.row_sums();
    let columns = table.column_sums();
    if rows.len() == 1 && columns.len() == 1 {
        return Ok(1.0);
    }
    let n = table.samples as f64;
    let mut mutual_information = 0.0;
    for (i, row) in table.counts.iter().enumerate() {
        for (j, &count) in row.iter().enumerate() {
            if count > 0 {
                let count = count as f64;
                mutual_information +=
                    count / n * (count * n / (rows[i] as f64 * columns[j] as f64)).ln();
            }
        }
    }
    let mutual_information = mutual_information.max(0.0);
    if mutual_information == 0.0 {
        return Ok(0.0);
    }
    let normaliser = 0.5 * (entropy(&rows, table.samples) + entropy(&columns, table.samples));
    Ok((mutual_information / normaliser).min(1.0))
}

/// Adjusted Rand index (Hubert & Arabie 1985), as scikit-learn's `adjusted_rand_score`:
/// `ARI = (Σ_ij C(n_ij,2) − E) / (½(Σ_i C(a_i,2) + Σ_j C(b_j,2)) − E)` with
/// `E = Σ_i C(a_i,2) Σ_j C(b_j,2) / C(n,2)`. 1 for identical partitions (up to relabelling),
/// about 0 for independent ones, can be negative. When the denominator vanishes (both
/// partitions trivial in the same way: one cluster each, or all singletons) the result is 1,
/// as in scikit-learn.
///
/// Errors: [`MetricsError::LengthMismatch`], [`MetricsError::Empty`].
pub fn adjusted_rand_index(a: &[usize], b: &[usize]) -> Result<f64> {
    let table = Contingency::new(a, b)?;
    let pairs = |count: u64| count as f64 * (count as f64 - 1.0) / 2.0;
    let index: f64 = table.counts.iter().flatten().map(|&c| pairs(c)).sum();
    let sum_rows: f64 = table.row_sums().into_iter().map(pairs).sum();
    let sum_columns: f64 = table.column_sums().into_iter().map(pairs).sum();
    let total_pairs = pairs(table.samples);
    if total_pairs == 0.0 {
        return Ok(1.0);
    }
    let expected = sum_rows * sum_columns / total_pairs;
    let maximum = 0.5 * (sum_rows + sum_columns);
    let denominator = maximum - expected;
    if denominator == 0.0 {
        return Ok(1.0);
    }
    Ok((index - expected) / denominator)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// `z_true`, `z_est` of `seg_metrics.py`.
    fn fixture() -> (Vec<usize>, Vec<usize>) {
        let mut truth = vec![0; 30];
        truth.extend([1; 40]);
        truth.extend([2; 30]);
        truth.extend([0; 20]);
        let mut estimate = vec![5; 28];
        estimate.extend([7; 45]);
        estimate.extend([9; 27]);
        estimate.extend([5; 15]);
        estimate.extend([3; 5]);
        (truth, estimate)
    }

    fn close(a: f64, b: f64, tolerance: f64) -> bool {
        (a - b).abs() <= tolerance
    }

    #[test]
    fn fixture_hamming_matches_reference() {
        let (truth, estimate) = fixture();
        let h = hamming_distance(&truth, &estimate).unwrap();
        assert!(close(h, 0.083333, 5e-7), "{h}");
        // Reference mapping: 5→0, 7→1, 9→2 (3 unmatched).
        assert_eq!(
            label_matching(&truth, &estimate).unwrap(),
            vec![(5, 0), (7, 1), (9, 2)]
        );
        let mut truth = vec![1; 50];
        truth.extend([2; 50]);
        let mut estimate = vec![5; 33];
        estimate.extend([10; 33]);
        estimate.extend([11; 34]);
        let h = hamming_distance(&truth, &estimate).unwrap();
        assert!(close(h, 0.33, 1e-12), "{h}");
    }

    #[test]
    fn fixture_boundaries_match_reference() {
        let (truth, estimate) = fixture();
        let bt = boundaries_from_labels(&truth);
        let be = boundaries_from_labels(&estimate);
        assert_eq!(bt, vec![30, 70, 100]);
        assert_eq!(be, vec![28, 73, 100, 115]);
        let s = boundary_scores(&bt, &be, 2);
        assert!(close(s.precision, 0.5, 1e-12));
        assert!(close(s.recall, 2.0 / 3.0, 1e-12));
        assert!(close(s.f1, 0.571, 5e-4), "{s:?}");
        for tolerance in [3, 5] {
            let s = boundary_scores(&bt, &be, tolerance);
            assert!(close(s.precision, 0.75, 1e-12));
            assert!(close(s.recall, 1.0, 1e-12));
            assert!(close(s.f1, 0.857, 5e-4), "{s:?}");
        }
    }

    #[test]
    fn fixture_nmi_ari_match_reference() {
        let (truth, estimate) = fixture();
        let nmi = normalized_mutual_information(&truth, &estimate).unwrap();
        assert!(close(nmi, 0.805468, 5e-7), "{nmi}");
        let ari = adjusted_rand_index(&truth, &estimate).unwrap();
        assert!(close(ari, 0.810366, 5e-7), "{ari}");
    }

    #[test]
    fn boundary_degenerate_cases() {
        let s = boundary_scores(&[], &[], 2);
        assert_eq!((s.precision, s.recall, s.f1), (1.0, 1.0, 1.0));
        let s = boundary_scores(&[10], &[], 2);
        assert_eq!((s.precision, s.recall, s.f1), (0.0, 0.0, 0.0));
        let s = boundary_scores(&[], &[10], 2);
        assert_eq!((s.precision, s.recall), (0.0, 1.0));
        // Greedy one-to-one: one estimate cannot serve two true boundaries.
        let s = boundary_scores(&[10, 11], &[10], 2);
        assert_eq!((s.precision, s.recall), (1.0, 0.5));
        // Ties go to the smaller estimated index.
        let s = boundary_scores(&[10, 13], &[9, 11], 2);
        assert_eq!((s.precision, s.recall), (1.0, 1.0));
    }

    #[test]
    fn boundary_windows_by_hand() {
        // Every row of a window is a true boundary; the tolerance extends it on both sides.
        let s = boundary_scores_in_windows(&[(100, 130)], &[95, 115, 140], 3);
        assert_eq!((s.precision, s.recall), (1.0 / 3.0, 1.0));
        assert_eq!(
            boundary_scores_in_windows(&[(100, 130)], &[97], 3).recall,
            1.0
        );
        assert_eq!(
            boundary_scores_in_windows(&[(100, 130)], &[96, 134], 3).recall,
            0.0
        );
        // One estimate serves one window; windows are visited in order.
        let s = boundary_scores_in_windows(&[(22, 30), (10, 20)], &[21], 3);
        assert_eq!((s.precision, s.recall), (1.0, 0.5));
        // The nearest estimate wins, inside the window before one at its edge.
        let s = boundary_scores_in_windows(&[(10, 20), (24, 26)], &[18, 22], 3);
        assert_eq!((s.precision, s.recall), (1.0, 1.0));
        // Reversed bounds are read as an interval; windows of one row are boundary_scores.
        assert_eq!(
            boundary_scores_in_windows(&[(130, 100)], &[115], 0).recall,
            1.0
        );
        let truth = [10, 13, 40];
        let estimate = [9, 11, 38, 60];
        let windows: Vec<(usize, usize)> = truth.iter().map(|&b| (b, b)).collect();
        assert_eq!(
            boundary_scores_in_windows(&windows, &estimate, 2),
            boundary_scores(&truth, &estimate, 2)
        );
    }

    #[test]
    fn errors_are_typed() {
        assert_eq!(
            hamming_distance(&[0, 1], &[0]),
            Err(MetricsError::LengthMismatch {
                truth: 2,
                estimate: 1
            })
        );
        assert!(matches!(
            normalized_mutual_information(&[], &[]),
            Err(MetricsError::Empty { .. })
        ));
        assert!(matches!(
            hamming_floor(&[], 3),
            Err(MetricsError::Empty { .. })
        ));
        assert!(matches!(
            adjusted_rand_index(&[1], &[1, 2]),
            Err(MetricsError::LengthMismatch { .. })
        ));
        assert!(matches!(
            try_hungarian(&[vec![1.0, 2.0], vec![1.0]]),
            Err(MetricsError::RaggedMatrix { row: 1, .. })
        ));
        assert!(matches!(
            try_hungarian(&[vec![1.0, f64::NAN]]),
            Err(MetricsError::NonFinite {
                row: 0,
                column: 1,
                ..
            })
        ));
    }

    #[test]
    fn hungarian_handles_degenerate_shapes_and_bad_entries() {
        assert!(hungarian(&[]).is_empty());
        assert_eq!(hungarian(&[vec![], vec![]]), vec![UNASSIGNED, UNASSIGNED]);
        // More rows than columns: the cheapest row gets the only column.
        assert_eq!(
            hungarian(&[vec![3.0], vec![1.0], vec![2.0]]),
            vec![UNASSIGNED, 0, UNASSIGNED]
        );
        // NaN is avoided whenever possible.
        assert_eq!(
            hungarian(&[vec![f64::NAN, 5.0], vec![0.0, 1.0]]),
            vec![1, 0]
        );
        // Ragged: missing entry forbidden.
        assert_eq!(hungarian(&[vec![0.0], vec![0.0, 7.0]]), vec![0, 1]);
    }

    /// Minimum total cost over all injective maps from the smaller side to the larger, by brute
    /// force over permutations.
    fn brute_force_min(cost: &[Vec<f64>]) -> f64 {
        let rows = cost.len();
        let columns = cost[0].len();
        fn recurse(
            cost: &[Vec<f64>],
            transpose: bool,
            depth: usize,
            used: &mut Vec<bool>,
            total: f64,
            best: &mut f64,
        ) {
            let (n, m) = if transpose {
                (cost[0].len(), cost.len())
            } else {
                (cost.len(), cost[0].len())
            };
            if depth == n {
                *best = best.min(total);
                return;
            }
            for j in 0..m {
                if !used[j] {
                    used[j] = true;
                    let c = if transpose {
                        cost[j][depth]
                    } else {
                        cost[depth][j]
                    };
                    recurse(cost, transpose, depth + 1, used, total + c, best);
                    used[j] = false;
                }
            }
        }
        let transpose = rows > columns;
        let mut best = f64::INFINITY;
        let mut used = vec![false; rows.max(columns)];
        recurse(cost, transpose, 0, &mut used, 0.0, &mut best);
        best
    }

    fn matrix() -> impl Strategy<Value = Vec<Vec<f64>>> {
        (1_usize..=6, 1_usize..=6).prop_flat_map(|(rows, columns)| {
            prop::collection::vec(
                prop::collection::vec(
                    prop_oneof![(-50_i32..50).prop_map(f64::from), -100.0..100.0_f64],
                    columns,
                ),
                rows,
            )
        })
    }

    fn labels(max_label: usize) -> impl Strategy<Value = (Vec<usize>, Vec<usize>)> {
        (1_usize..60).prop_flat_map(move |n| {
            (
                prop::collection::vec(0..max_label, n),
                prop::collection::vec(0..max_label, n),
            )
        })
    }

    /// ARI from the pair-confusion counts, enumerating all pairs (scikit-learn's formulation).
    fn pair_counting_ari(a: &[usize], b: &[usize]) -> f64 {
        let (mut tp, mut fp, mut fn_, mut tn) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
        for i in 0..a.len() {
            for j in (i + 1)..a.len() {
                match (a[i] == a[j], b[i] == b[j]) {
                    (true, true) => tp += 1.0,
                    (false, true) => fp += 1.0,
                    (true, false) => fn_ += 1.0,
                    (false, false) => tn += 1.0,
                }
            }
        }
        if fn_ == 0.0 && fp == 0.0 {
            return 1.0;
        }
        2.0 * (tp * tn - fn_ * fp) / ((tp + fn_) * (fn_ + tn) + (tp + fp) * (fp + tn))
    }

    /// NMI via `I = H(a) + H(b) − H(a, b)` with per-sample counting in hash maps.
    fn entropy_route_nmi(a: &[usize], b: &[usize]) -> f64 {
        use std::collections::HashMap;
        let h = |keys: Vec<(usize, usize)>| {
            let mut counts: HashMap<(usize, usize), f64> = HashMap::new();
            for key in keys {
                *counts.entry(key).or_default() += 1.0;
            }
            let n = a.len() as f64;
            (
                counts.len(),
                counts
                    .values()
                    .map(|c| -(c / n) * (c / n).ln())
                    .sum::<f64>(),
            )
        };
        let (ka, ha) = h(a.iter().map(|&x| (x, 0)).collect());
        let (kb, hb) = h(b.iter().map(|&x| (x, 0)).collect());
        let (_, hab) = h(a.iter().zip(b).map(|(&x, &y)| (x, y)).collect());
        if ka == 1 && kb == 1 {
            return 1.0;
        }
        let mi = ha + hb - hab;
        if mi <= 1e-15 {
            return 0.0;
        }
        mi / (0.5 * (ha + hb))
    }

    /// Hamming distance by brute force over all injective label maps.
    fn brute_force_hamming(truth: &[usize], estimate: &[usize]) -> f64 {
        let truth_labels: Vec<usize> = dense_index(truth).into_keys().collect();
        let estimate_labels: Vec<usize> = dense_index(estimate).into_keys().collect();
        let cost: Vec<Vec<f64>> = estimate_labels
            .iter()
            .map(|&e| {
                truth_labels
                    .iter()
                    .map(|&t| {
                        -(truth
                            .iter()
                            .zip(estimate)
                            .filter(|&(&x, &y)| x == t && y == e)
                            .count() as f64)
                    })
                    .collect()
            })
            .collect();
        1.0 + brute_force_min(&cost) / truth.len() as f64
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        #[test]
        fn hungarian_equals_brute_force(cost in matrix()) {
            let assignment = hungarian(&cost);
            let checked = try_hungarian(&cost).unwrap();
            prop_assert_eq!(&assignment, &checked);
            let rows = cost.len();
            let columns = cost[0].len();
            prop_assert_eq!(assignment.len(), rows);
            let assigned: Vec<usize> = assignment.iter().copied().filter(|&c| c != UNASSIGNED).collect();
            prop_assert_eq!(assigned.len(), rows.min(columns));
            let mut distinct = assigned.clone();
            distinct.sort_unstable();
            distinct.dedup();
            prop_assert_eq!(distinct.len(), assigned.len());
            let total: f64 = assignment
                .iter()
                .enumerate()
                .filter(|&(_, &c)| c != UNASSIGNED)
                .map(|(r, &c)| cost[r][c])
                .sum();
            let best = brute_force_min(&cost);
            prop_assert!((total - best).abs() <= 1e-9 * (1.0 + best.abs()), "{} vs {}", total, best);
        }

        #[test]
        fn hamming_floor_is_the_least_distance_of_any_estimate(
            truth in proptest::collection::vec(0_usize..4, 1..7),
            labels in 0_usize..5,
        ) {
            // Every estimate of `truth.len()` samples with labels in `0..labels`.
            let n = truth.len();
            let mut least = 1.0_f64;
            if labels > 0 {
                let mut estimate = vec![0_usize; n];
                loop {
                    least = least.min(hamming_distance(&truth, &estimate).unwrap());
                    let Some(i) = estimate.iter().position(|&x| x + 1 < labels) else {
                        break;
                    };
                    estimate[i] += 1;
                    estimate[..i].iter_mut().for_each(|x| *x = 0);
                }
            }
            let floor = hamming_floor(&truth, labels).unwrap();
            prop_assert!((floor - least).abs() < 1e-12, "floor {} against {}", floor, least);
        }

        #[test]
        fn hamming_equals_brute_force((truth, estimate) in labels(5)) {
            let h = hamming_distance(&truth, &estimate).unwrap();
            prop_assert!((h - brute_force_hamming(&truth, &estimate)).abs() < 1e-12);
            prop_assert!((0.0..=1.0).contains(&h));
        }

        #[test]
        fn ari_equals_pair_counting((a, b) in labels(4)) {
            let ari = adjusted_rand_index(&a, &b).unwrap();
            prop_assert!((ari - pair_counting_ari(&a, &b)).abs() < 1e-10, "{} vs {}", ari, pair_counting_ari(&a, &b));
        }

        #[test]
        fn nmi_equals_entropy_route((a, b) in labels(4)) {
            let nmi = normalized_mutual_information(&a, &b).unwrap();
            prop_assert!((nmi - entropy_route_nmi(&a, &b)).abs() < 1e-9);
            prop_assert!((0.0..=1.0).contains(&nmi));
        }

        #[test]
        fn invariant_under_label_permutation(
            (a, b) in labels(5),
            permutation in Just((0..5_usize).collect::<Vec<_>>()).prop_shuffle(),
            offset in 0_usize..1000,
        ) {
            let relabelled: Vec<usize> = b.iter().map(|&x| permutation[x] * 7 + offset).collect();
            let nmi = normalized_mutual_information(&a, &b).unwrap();
            let ari = adjusted_rand_index(&a, &b).unwrap();
            let h = hamming_distance(&a, &b).unwrap();
            prop_assert!((nmi - normalized_mutual_information(&a, &relabelled).unwrap()).abs() < 1e-12);
            prop_assert!((ari - adjusted_rand_index(&a, &relabelled).unwrap()).abs() < 1e-12);
            prop_assert!((h - hamming_distance(&a, &relabelled).unwrap()).abs() < 1e-12);
            // Symmetry.
            prop_assert!((nmi - normalized_mutual_information(&b, &a).unwrap()).abs() < 1e-12);
            prop_assert!((ari - adjusted_rand_index(&b, &a).unwrap()).abs() < 1e-12);
        }

        #[test]
        fn perfect_agreement((a, _) in labels(5), permutation in Just((0..5_usize).collect::<Vec<_>>()).prop_shuffle()) {
            let relabelled: Vec<usize> = a.iter().map(|&x| permutation[x] + 100).collect();
            prop_assert!(hamming_distance(&a, &relabelled).unwrap().abs() < 1e-12);
            prop_assert!((adjusted_rand_index(&a, &relabelled).unwrap() - 1.0).abs() < 1e-12);
            prop_assert!((normalized_mutual_information(&a, &relabelled).unwrap() - 1.0).abs() < 1e-12);
            let cuts = boundaries_from_labels(&a);
            let s = boundary_scores(&cuts, &boundaries_from_labels(&relabelled), 0);
            prop_assert_eq!((s.precision, s.recall, s.f1), (1.0, 1.0, 1.0));
        }

        #[test]
        fn boundary_scores_are_bounded_and_symmetric(
            truth in prop::collection::vec(0_usize..200, 0..12),
            estimate in prop::collection::vec(0_usize..200, 0..12),
            tolerance in 0_usize..10,
        ) {
            let s = boundary_scores(&truth, &estimate, tolerance);
            prop_assert!((0.0..=1.0).contains(&s.precision));
            prop_assert!((0.0..=1.0).contains(&s.recall));
            prop_assert!((0.0..=1.0).contains(&s.f1));
            // tp counted from either side is the same number of matches: P·|E| = R·|T|.
            let mut t = truth.clone(); t.sort_unstable(); t.dedup();
            let mut e = estimate.clone(); e.sort_unstable(); e.dedup();
            if !t.is_empty() && !e.is_empty() {
                prop_assert!((s.precision * e.len() as f64 - s.recall * t.len() as f64).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn best_shift_recovers_a_constant_shift_by_hand() {
        // Candidates 10, 20, …, 90 in one trajectory; true cuts at 20 and 50 (windows of one
        // row, and one of the pause 68..72).
        let candidates = vec![(1..10).map(|k| 10 * k).collect::<Vec<usize>>()];
        let truth = vec![vec![(20, 20), (50, 50), (68, 72)]];
        // The estimate is one candidate late everywhere.
        let late = vec![vec![30, 60, 80]];
        let strict = best_shift_boundary_scores(&truth, &late, &candidates, 3, 0).unwrap();
        assert_eq!(strict.shift, 0);
        assert_eq!(strict.scores.f1, 0.0);
        let windows: Vec<(usize, usize)> = truth[0].clone();
        assert_eq!(
            strict.scores,
            boundary_scores_in_windows(&windows, &late[0], 3)
        );
        let shifted = best_shift_boundary_scores(&truth, &late, &candidates, 3, 2).unwrap();
        assert_eq!(shifted.shift, -1);
        assert_eq!(shifted.scores.f1, 1.0);
        // A right estimate keeps shift 0 (ties go to the smallest shift).
        let right = vec![vec![20, 50, 70]];
        let kept = best_shift_boundary_scores(&truth, &right, &candidates, 3, 2).unwrap();
        assert_eq!((kept.shift, kept.scores.f1), (0, 1.0));
        // Shifted two late and off the end: 90 → beyond; it still counts as estimated.
        let two_late = vec![vec![40, 70, 90]];
        let best = best_shift_boundary_scores(&truth, &two_late, &candidates, 3, 2).unwrap();
        assert_eq!(best.shift, -2);
        assert_eq!(best.scores.f1, 1.0);
        let off =
            best_shift_boundary_scores(&truth, &[vec![70, 80, 90]], &candidates, 3, 1).unwrap();
        // Shift 0: 70 matches the pause, P = R = 1/3. Shift −1 (60, 70, 80): the same. Shift +1
        // (80, 90 and one off the end, still counted): nothing matches. The tie keeps 0.
        assert_eq!(off.shift, 0);
        assert!((off.scores.f1 - 1.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn best_shift_keeps_trajectories_apart_and_checks_inputs() {
        // Two trajectories; the second's cut shifted back one candidate would be row 5 of the
        // second trajectory, near the first trajectory's true cut only if they were merged.
        let candidates = vec![vec![5, 15], vec![5, 15]];
        let truth = vec![vec![(5, 5)], vec![(5, 5)]];
        let estimate = vec![vec![15], vec![15]];
        let best = best_shift_boundary_scores(&truth, &estimate, &candidates, 2, 1).unwrap();
        assert_eq!((best.shift, best.scores.f1), (-1, 1.0));
        let strict = best_shift_boundary_scores(&truth, &estimate, &candidates, 2, 0).unwrap();
        assert_eq!(strict.scores.f1, 0.0);
        assert_eq!(
            best_shift_boundary_scores(&truth, &[vec![7], vec![]], &candidates, 2, 1),
            Err(MetricsError::NotACandidate {
                trajectory: 0,
                cut: 7
            })
        );
        assert!(matches!(
            best_shift_boundary_scores(&truth, &estimate[..1], &candidates, 2, 1),
            Err(MetricsError::TrajectoryCountMismatch { .. })
        ));
    }

    /// Brute force: every shift applied by hand, each trajectory scored on its own and the
    /// matches counted.
    fn brute_force_best_f1(
        truth: &[Vec<(usize, usize)>],
        estimate: &[Vec<usize>],
        candidates: &[Vec<usize>],
        tolerance: usize,
        max_shift: usize,
    ) -> f64 {
        let mut best = 0.0_f64;
        for shift in -(max_shift as isize)..=max_shift as isize {
            let (mut matched, mut estimated, mut total_truth) = (0.0, 0, 0);
            for ((windows, cuts), options) in truth.iter().zip(estimate).zip(candidates) {
                let moved: Vec<usize> = cuts
                    .iter()
                    .filter_map(|cut| {
                        let index = options.iter().position(|c| c == cut).unwrap() as isize;
                        options.get(usize::try_from(index + shift).ok()?).copied()
                    })
                    .collect();
                let s = boundary_scores_in_windows(windows, &moved, tolerance);
                matched += s.recall * windows.len() as f64;
                estimated += cuts.len();
                total_truth += windows.len();
            }
            let precision = if estimated == 0 {
                if total_truth == 0 { 1.0 } else { 0.0 }
            } else {
                matched / estimated as f64
            };
            let recall = if total_truth == 0 {
                1.0
            } else {
                matched / total_truth as f64
            };
            let f1 = if precision + recall > 0.0 {
                2.0 * precision * recall / (precision + recall)
            } else {
                0.0
            };
            best = best.max(f1);
        }
        best
    }

    proptest! {
        #[test]
        fn best_shift_equals_brute_force(
            layout in prop::collection::vec(
                (
                    prop::collection::btree_set(1_usize..100, 1..10),
                    prop::collection::btree_set(1_usize..100, 1..5),
                    prop::collection::vec(any::<prop::sample::Index>(), 0..6),
                ),
                1..4,
            ),
            tolerance in 0_usize..4,
            max_shift in 0_usize..3,
        ) {
            let mut truth = Vec::new();
            let mut estimate = Vec::new();
            let mut candidates = Vec::new();
            for (options, cuts, picks) in layout {
                let options: Vec<usize> = options.into_iter().collect();
                let mut chosen: Vec<usize> = picks.iter().map(|p| options[p.index(options.len())]).collect();
                chosen.sort_unstable();
                chosen.dedup();
                truth.push(cuts.into_iter().map(|c| (c, c)).collect::<Vec<_>>());
                estimate.push(chosen);
                candidates.push(options);
            }
            let fast = best_shift_boundary_scores(&truth, &estimate, &candidates, tolerance, max_shift).unwrap();
            let slow = brute_force_best_f1(&truth, &estimate, &candidates, tolerance, max_shift);
            prop_assert!((fast.scores.f1 - slow).abs() < 1e-12, "{} vs {}", fast.scores.f1, slow);
            let strict = best_shift_boundary_scores(&truth, &estimate, &candidates, tolerance, 0).unwrap();
            prop_assert!(fast.scores.f1 >= strict.scores.f1);
        }
    }

    #[test]
    fn boundaries_from_labels_examples() {
        assert!(boundaries_from_labels(&[]).is_empty());
        assert!(boundaries_from_labels(&[3]).is_empty());
        assert_eq!(boundaries_from_labels(&[1, 1, 2, 2, 1, 3]), vec![2, 4, 5]);
    }
}
