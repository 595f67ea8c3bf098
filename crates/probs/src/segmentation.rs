//! A most probable segmentation `S*` of one trajectory, each segment with its primitive.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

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

/// The largest segmentation file read ([`read_segmentation_csv`]): 1 GiB.
pub const MAX_SEGMENTATION_BYTES: u64 = 1 << 30;

/// Reads a labelled segmentation in the form [`crate::segmentation_csv`] writes
/// (`segmentation.csv` of a result; a ground truth can be written the same way): a header that
/// begins `file,segment,start,end,primitive` (further columns are ignored), then one row per
/// segment, the segments of each file in increasing `segment` order (0, 1, … as written, or
/// with gaps left by an edit). One list per name of `names`, in that order, for
/// [`labelled_start`].
///
/// # Errors
/// [`Error::NotRegularFile`], [`Error::TooLarge`] (beyond [`MAX_SEGMENTATION_BYTES`]) or
/// [`Error::Io`] when the file cannot be read; [`Error::Parse`] naming the line for a wrong
/// header, a field that is not a non-negative integer (or beyond `usize`), a file that is not
/// one of `names`, a segment out of order or a name without segments.
pub fn read_segmentation_csv(path: &Path, names: &[String]) -> Result<Vec<Vec<AssignedSegment>>> {
    let bytes = crate::io::read_regular_file(path, MAX_SEGMENTATION_BYTES)?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(bytes.as_slice());
    let expected = ["file", "segment", "start", "end", "primitive"];
    let headers = reader
        .headers()
        .map_err(|e| Error::parse(path, Some(1), e.to_string()))?
        .clone();
    if headers.len() < expected.len() || headers.iter().zip(expected).any(|(h, e)| h != e) {
        return Err(Error::parse(
            path,
            Some(1),
            format!(
                "expected a header beginning `{}`, found `{}`",
                expected.join(","),
                headers.iter().collect::<Vec<_>>().join(",")
            ),
        ));
    }
    let index: std::collections::HashMap<&str, usize> = names
        .iter()
        .enumerate()
        .map(|(i, n)| (n.as_str(), i))
        .collect();
    let mut out = vec![Vec::new(); names.len()];
    // The `segment` number of each file's row before, for the order check.
    let mut last: Vec<Option<usize>> = vec![None; names.len()];
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map(|p| p.line() as usize);
            Error::parse(path, line, e.to_string())
        })?;
        let line = record.position().map(|p| p.line() as usize);
        let number = |column: usize| -> Result<usize> {
            record[column].parse::<usize>().map_err(|e| {
                let what = match e.kind() {
                    std::num::IntErrorKind::PosOverflow => "is out of range",
                    _ => "is not a non-negative integer",
                };
                Error::parse(
                    path,
                    line,
                    format!("{} `{}` {what}", expected[column], &record[column]),
                )
            })
        };
        let Some(&t) = index.get(&record[0]) else {
            return Err(Error::parse(
                path,
                line,
                format!(
                    "file `{}` is not one of the inputs, which are named as given on the command line (e.g. `{}`)",
                    &record[0],
                    names.first().map_or("", String::as_str)
                ),
            ));
        };
        let segment = number(1)?;
        if let Some(before) = last[t]
            && segment <= before
        {
            return Err(Error::parse(
                path,
                line,
                format!(
                    "segment {segment} of `{}` after its segment {before}: each file's segments in increasing order",
                    &record[0]
                ),
            ));
        }
        last[t] = Some(segment);
        out[t].push(AssignedSegment {
            start: number(2)?,
            end: number(3)?,
            primitive: number(4)?,
        });
    }
    if let Some(t) = out.iter().position(Vec::is_empty) {
        return Err(Error::parse(
            path,
            None,
            format!(
                "no segments for `{}`: every input needs its segments",
                names[t]
            ),
        ));
    }
    Ok(out)
}

/// A labelled segmentation as the start of [`crate::Params::fit_from_labelled`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LabelledStart {
    /// Per trajectory its interior cuts.
    pub cuts: Vec<Vec<usize>>,
    /// Per trajectory the label of each of its segments, `0..K − 1`.
    pub labels: Vec<Vec<usize>>,
    /// The primitive given for each label: label `k` is the `k`-th smallest.
    pub primitives: Vec<usize>,
}

/// The cuts and labels of `segments` (one list per trajectory, e.g. from
/// [`read_segmentation_csv`] or a previous result's segmentations) for
/// [`crate::Params::fit_from_labelled`]. Each list must tile its trajectory: the first segment
/// starts at row 0, each next one where the one before ended, the last ends at the last row,
/// and every segment spans at least one interval. The primitives given are any non-negative
/// integers naming the classes; they are renumbered `0, 1, …, K − 1` in increasing order
/// ([`LabelledStart::primitives`]).
///
/// # Errors
/// [`Error::Config`] when there is not one list per trajectory, [`Error::Trajectory`] naming
/// the trajectory and segment that breaks the tiling.
pub fn labelled_start(
    trajectories: &[crate::Trajectory],
    segments: &[Vec<AssignedSegment>],
) -> Result<LabelledStart> {
    if segments.len() != trajectories.len() {
        return Err(Error::config(
            "initial segmentation",
            format!(
                "{} segment lists for {} trajectories",
                segments.len(),
                trajectories.len()
            ),
        ));
    }
    let mut primitives: Vec<usize> = segments.iter().flatten().map(|s| s.primitive).collect();
    primitives.sort_unstable();
    primitives.dedup();
    let mut cuts = Vec::with_capacity(segments.len());
    let mut labels = Vec::with_capacity(segments.len());
    for (t, (trajectory, list)) in trajectories.iter().zip(segments).enumerate() {
        let fail = |message: String| Error::Trajectory {
            index: t,
            name: trajectory.name.clone(),
            message,
        };
        let last = trajectory.len().saturating_sub(1);
        let mut at = 0;
        // Rows of the trajectory count from 0, as in `segmentation.csv`.
        for s in list {
            if s.start != at {
                let expected = if at == 0 {
                    "row 0, the first row".to_string()
                } else {
                    format!("row {at}, where the segment before ends")
                };
                return Err(fail(format!(
                    "an initial segment starts at row {} where {expected} (rows count from 0): the segments must tile the trajectory",
                    s.start
                )));
            }
            if s.end <= s.start || s.end > last {
                return Err(fail(format!(
                    "the initial segment that starts at row {} ends at row {}: it must end after its start and at most at the last row {last}",
                    s.start, s.end
                )));
            }
            at = s.end;
        }
        if at != last || list.is_empty() {
            return Err(fail(format!(
                "the initial segments end at row {at}, not at the last row {last}"
            )));
        }
        cuts.push(list[..list.len() - 1].iter().map(|s| s.end).collect());
        labels.push(
            list.iter()
                .map(|s| {
                    primitives
                        .binary_search(&s.primitive)
                        .expect("every primitive given is listed")
                })
                .collect(),
        );
    }
    Ok(LabelledStart {
        cuts,
        labels,
        primitives,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn segments(rows: &[(usize, usize, usize)]) -> Vec<AssignedSegment> {
        rows.iter()
            .map(|&(start, end, primitive)| AssignedSegment {
                start,
                end,
                primitive,
            })
            .collect()
    }

    fn trajectory(name: &str, rows: usize) -> crate::Trajectory {
        crate::Trajectory::new(name, faer::Mat::zeros(rows, 1))
    }

    /// Cuts are the inner segment ends, and the primitives given become `0..K` in increasing
    /// order across every trajectory.
    #[test]
    fn a_labelled_start_has_the_inner_ends_as_cuts_and_renumbered_labels() {
        let trajectories = [trajectory("a", 31), trajectory("b", 21)];
        let given = [
            segments(&[(0, 10, 7), (10, 30, 3)]),
            segments(&[(0, 5, 12), (5, 12, 7), (12, 20, 7)]),
        ];
        let start = labelled_start(&trajectories, &given).unwrap();
        assert_eq!(start.cuts, vec![vec![10], vec![5, 12]]);
        assert_eq!(start.labels, vec![vec![1, 0], vec![2, 1, 1]]);
        assert_eq!(start.primitives, vec![3, 7, 12]);
        // One segment over the whole trajectory has no cut.
        let whole = labelled_start(&trajectories[..1], &[segments(&[(0, 30, 4)])]).unwrap();
        assert_eq!(whole.cuts, vec![Vec::<usize>::new()]);
        assert_eq!(whole.labels, vec![vec![0]]);
    }

    #[test]
    fn a_labelled_start_that_does_not_tile_its_trajectory_is_refused_by_name() {
        let trajectories = [trajectory("walk", 31)];
        for (rows, expected) in [
            (vec![(0, 10, 0), (11, 30, 1)], "starts at row 11"),
            (vec![(0, 10, 0), (10, 10, 1), (10, 30, 0)], "ends at row 10"),
            (vec![(0, 10, 0), (10, 31, 1)], "ends at row 31"),
            (vec![(0, 10, 0), (10, 29, 1)], "not at the last row 30"),
            (vec![], "not at the last row 30"),
        ] {
            let message = labelled_start(&trajectories, &[segments(&rows)])
                .unwrap_err()
                .to_string();
            assert!(
                message.contains("walk") && message.contains(expected),
                "{rows:?}: {message}"
            );
        }
        let message = labelled_start(&trajectories, &[]).unwrap_err().to_string();
        assert!(message.contains("0 segment lists for 1"), "{message}");
    }
}
