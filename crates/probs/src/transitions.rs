//! The transition table of a library: how often one primitive follows another in the most
//! probable segmentations, with a start and an end state.

use crate::error::{Error, Result};
use crate::segmentation::TrajectorySegmentation;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

/// Transition counts between primitives with a start and an end state, counted from the most
/// probable segmentations. Row `K` is the start state, column `K` the end state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transitions {
    /// Number of primitives `K`.
    pub primitives: usize,
    /// `(K + 1) × (K + 1)` counts, row-major: `counts[from * (K + 1) + to]`, where `from = K`
    /// is the start state and `to = K` the end state.
    pub counts: Vec<f64>,
}

impl Transitions {
    /// Counts the transitions of the given segmentations (primitive ids must be `< primitives`).
    ///
    /// # Errors
    /// [`Error::Config`] when a segmentation names a primitive outside the library.
    pub fn count(primitives: usize, segmentations: &[TrajectorySegmentation]) -> Result<Self> {
        let mut table = Self::empty(primitives);
        for (t, segmentation) in segmentations.iter().enumerate() {
            if let Some(segment) = segmentation
                .segments
                .iter()
                .find(|s| s.primitive >= primitives)
            {
                return Err(Error::config(
                    "segmentation",
                    format!(
                        "trajectory {t} uses primitive {} of a library of {primitives}",
                        segment.primitive
                    ),
                ));
            }
            table.add_sequence(segmentation.segments.iter().map(|s| s.primitive));
        }
        Ok(table)
    }

    /// A table of `primitives` primitives without counts.
    pub(crate) fn empty(primitives: usize) -> Self {
        Self {
            primitives,
            counts: vec![0.0; (primitives + 1) * (primitives + 1)],
        }
    }

    /// Counts one sequence of primitives (each `< K`) from the start state to the end state;
    /// an empty sequence counts nothing.
    pub(crate) fn add_sequence(&mut self, sequence: impl IntoIterator<Item = usize>) {
        let size = self.primitives + 1;
        let mut from = self.primitives;
        for to in sequence {
            self.counts[from * size + to] += 1.0;
            from = to;
        }
        if from != self.primitives {
            self.counts[from * size + self.primitives] += 1.0;
        }
    }

    /// The count of `from → to` (`from = K` is the start, `to = K` the end).
    ///
    /// # Panics
    /// When `from` or `to` is greater than `K`.
    pub fn get(&self, from: usize, to: usize) -> f64 {
        self.counts[from * (self.primitives + 1) + to]
    }

    /// Transition probabilities out of `from` (`from = K` is the start state) with additive
    /// smoothing `smoothing ≥ 0` on every entry: `p(to | from) = (n_{from,to} + smoothing) /
    /// Σ_to (n_{from,to} + smoothing)`. The start never goes straight to the end (that entry is
    /// 0, smoothed or not), so the start row sums over the `K` primitives only. A row without
    /// counts and without smoothing (a primitive never seen) is all zeros.
    ///
    /// # Errors
    /// [`Error::Config`] for `from > K` or a negative or non-finite `smoothing`.
    pub fn probabilities(&self, from: usize, smoothing: f64) -> Result<Vec<f64>> {
        check_smoothing(smoothing)?;
        if from > self.primitives {
            return Err(Error::config(
                "transitions",
                format!(
                    "state {from} is neither a primitive of {} nor the start",
                    self.primitives
                ),
            ));
        }
        let mut row = self.weights(from, smoothing);
        let total: f64 = row.iter().sum();
        if total > 0.0 {
            row.iter_mut().for_each(|p| *p /= total);
        }
        Ok(row)
    }

    /// Unnormalised smoothed row `from` (no checks).
    fn weights(&self, from: usize, smoothing: f64) -> Vec<f64> {
        let size = self.primitives + 1;
        (0..size)
            .map(|to| {
                if from == self.primitives && to == self.primitives {
                    0.0
                } else {
                    self.get(from, to) + smoothing
                }
            })
            .collect()
    }

    /// Samples a sequence of one to `max_length` primitives from the start state to the end
    /// state of the (smoothed) table, conditioned on ending within `max_length`: a sequence
    /// `k_1 … k_L` has probability `p(k_1 | start) Π p(k_{i+1} | k_i) p(end | k_L)` divided by
    /// the probability of all sequences of at most `max_length` primitives. Sequences are never
    /// cut off, so with `smoothing = 0` every transition of a sample, the start and the end
    /// included, was seen in the data. Deterministic for a seeded `rng` (one uniform draw per
    /// step).
    ///
    /// # Errors
    /// [`Error::Config`] for `max_length = 0`, a negative or non-finite `smoothing`, or when no
    /// sequence of at most `max_length` primitives goes from the start to the end (e.g. an
    /// empty table without smoothing).
    pub fn sample_sequence<R: Rng + ?Sized>(
        &self,
        rng: &mut R,
        smoothing: f64,
        max_length: usize,
    ) -> Result<Vec<usize>> {
        check_smoothing(smoothing)?;
        if max_length == 0 {
            return Err(Error::config("max_length", "must be at least 1"));
        }
        let k = self.primitives;
        let rows: Vec<Vec<f64>> = (0..=k)
            .map(|from| {
                let mut row = self.weights(from, smoothing);
                let total: f64 = row.iter().sum();
                if total > 0.0 {
                    row.iter_mut().for_each(|p| *p /= total);
                }
                row
            })
            .collect();
        // finish[r][s]: probability that primitive s reaches the end after at most r more
        // primitives: finish[0][s] = p(end | s), finish[r][s] = p(end | s) + Σ_j p(j | s)
        // finish[r−1][j].
        let mut finish: Vec<Vec<f64>> = Vec::with_capacity(max_length);
        finish.push((0..k).map(|s| rows[s][k]).collect());
        for r in 1..max_length {
            let previous = &finish[r - 1];
            let next = (0..k)
                .map(|s| rows[s][k] + (0..k).map(|j| rows[s][j] * previous[j]).sum::<f64>())
                .collect();
            finish.push(next);
        }
        let mut sequence = Vec::with_capacity(max_length);
        let mut state = k;
        loop {
            // Primitives that may still be appended: max_length − len; after appending one,
            // max_length − len − 1 remain for finish[..].
            let remaining = max_length - sequence.len();
            let mut choices = vec![0.0; k + 1];
            if remaining > 0 {
                for (j, choice) in choices.iter_mut().enumerate().take(k) {
                    *choice = rows[state][j] * finish[remaining - 1][j];
                }
            }
            if state < k {
                choices[k] = rows[state][k];
            }
            let total: f64 = choices.iter().sum();
            if !(total > 0.0 && total.is_finite()) {
                return Err(Error::config(
                    "transitions",
                    format!(
                        "no sequence of at most {max_length} primitives leads from the start to \
                         the end of the transition table (use smoothing > 0 or a longer \
                         max_length)"
                    ),
                ));
            }
            let u: f64 = rng.random::<f64>() * total;
            let mut next = None;
            let mut acc = 0.0;
            for (j, &c) in choices.iter().enumerate() {
                if c > 0.0 {
                    acc += c;
                    next = Some(j);
                    if u < acc {
                        break;
                    }
                }
            }
            // `total > 0` guarantees a positive choice.
            let next = next.unwrap_or(k);
            if next == k {
                return Ok(sequence);
            }
            sequence.push(next);
            state = next;
        }
    }
}

fn check_smoothing(smoothing: f64) -> Result<()> {
    if smoothing.is_finite() && smoothing >= 0.0 {
        Ok(())
    } else {
        Err(Error::config(
            "smoothing",
            format!("{smoothing} is not a non-negative number"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segmentation::AssignedSegment;
    use rand::SeedableRng;

    fn segmentation(primitives: &[usize]) -> TrajectorySegmentation {
        TrajectorySegmentation {
            cuts: vec![],
            segments: primitives
                .iter()
                .enumerate()
                .map(|(i, &primitive)| AssignedSegment {
                    start: i,
                    end: i + 1,
                    primitive,
                })
                .collect(),
            log_likelihood: 0.0,
        }
    }

    #[test]
    fn a_length_limit_of_one_keeps_only_primitives_that_start_and_end() {
        // 0 starts and ends alone; 1 only starts (followed by 2), 2 only ends.
        let table = Transitions::count(3, &[segmentation(&[0]), segmentation(&[1, 2])]).unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(1);
        for _ in 0..200 {
            assert_eq!(table.sample_sequence(&mut rng, 0.0, 1).unwrap(), vec![0]);
        }
        let mut seen_long = false;
        for _ in 0..200 {
            let s = table.sample_sequence(&mut rng, 0.0, 2).unwrap();
            assert!(s == vec![0] || s == vec![1, 2], "{s:?}");
            seen_long |= s.len() == 2;
        }
        assert!(seen_long);
    }

    #[test]
    fn smoothed_rows_never_go_from_start_to_end() {
        let table = Transitions::count(2, &[segmentation(&[0, 1])]).unwrap();
        assert_eq!(table.weights(2, 1.0), vec![2.0, 1.0, 0.0]);
        assert_eq!(table.weights(1, 0.5), vec![0.5, 0.5, 1.5]);
    }
}
