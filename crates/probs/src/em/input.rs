//! Checks of the input before any work: the trajectories, their candidate cuts, and a given
//! segmentation ([`Params::fit_from`]), each error naming the trajectory.

use crate::data::Trajectory;
use crate::error::{Error, Result};
use crate::params::Params;
use segment_graph::{Cuts, Segment};

/// Checks the trajectories and cuts before any work.
pub(crate) fn check(trajectories: &[Trajectory], cuts: &[Cuts]) -> Result<()> {
    if trajectories.is_empty() {
        return Err(Error::NoTrajectories);
    }
    let dims = trajectories[0].dims();
    let bad = |index: usize, message: String| {
        Err(Error::Trajectory {
            index,
            name: trajectories[index].name.clone(),
            message,
        })
    };
    if cuts.len() != trajectories.len() {
        return Err(Error::config(
            "cuts",
            format!(
                "{} cut lists for {} trajectories",
                cuts.len(),
                trajectories.len()
            ),
        ));
    }
    for (index, trajectory) in trajectories.iter().enumerate() {
        if trajectory.dims() == 0 {
            return bad(index, "no dimensions".into());
        }
        if trajectory.dims() != dims {
            return bad(
                index,
                format!(
                    "{} dimensions, but trajectory 0 has {dims}",
                    trajectory.dims()
                ),
            );
        }
        if trajectory.columns.len() != trajectory.dims() {
            return bad(
                index,
                format!(
                    "{} column names for {} dimensions",
                    trajectory.columns.len(),
                    trajectory.dims()
                ),
            );
        }
        if trajectory.len() < 2 {
            return bad(
                index,
                format!(
                    "{} samples: a trajectory needs at least 2",
                    trajectory.len()
                ),
            );
        }
        if !(trajectory.dt.is_finite() && trajectory.dt > 0.0) {
            return bad(
                index,
                format!("sampling interval {} is not positive", trajectory.dt),
            );
        }
        for t in 0..trajectory.len() {
            for d in 0..dims {
                if !trajectory.data[(t, d)].is_finite() {
                    return bad(
                        index,
                        format!(
                            "non-finite value at row {t}, column {}",
                            trajectory.columns[d]
                        ),
                    );
                }
            }
        }
        if cuts[index].len() != trajectory.len() {
            return bad(
                index,
                format!(
                    "cut candidates are for {} samples, the trajectory has {}",
                    cuts[index].len(),
                    trajectory.len()
                ),
            );
        }
    }
    Ok(())
}

/// The segmentations of [`Params::fit_from`]'s `initial` cuts as segments of each
/// trajectory's graph (candidate-cut indices).
pub(crate) fn given_segmentations(
    params: &Params,
    trajectories: &[Trajectory],
    cuts: &[Cuts],
    initial: &[Vec<usize>],
) -> Result<Vec<Vec<Segment>>> {
    if initial.len() != cuts.len() {
        return Err(Error::config(
            "initial",
            format!(
                "{} initial segmentations for {} trajectories",
                initial.len(),
                cuts.len()
            ),
        ));
    }
    let mut segmentations = Vec::with_capacity(initial.len());
    for (t, (active, candidates)) in initial.iter().zip(cuts).enumerate() {
        let mut points = vec![0];
        for &cut in active {
            let index =
                candidates
                    .interior()
                    .binary_search(&cut)
                    .map_err(|_| Error::Trajectory {
                        index: t,
                        name: trajectories[t].name.clone(),
                        message: format!("initial cut {cut} is not one of its candidate cuts"),
                    })?;
            if index < *points.last().expect("non-empty") {
                return Err(Error::Trajectory {
                    index: t,
                    name: trajectories[t].name.clone(),
                    message: format!("initial cuts are not strictly increasing at {cut}"),
                });
            }
            points.push(index + 1);
        }
        points.push(candidates.interior().len() + 1);
        if let Some(limit) = params.search.max_span
            && let Some(w) = points.windows(2).find(|w| w[1] - w[0] - 1 > limit)
        {
            return Err(Error::Trajectory {
                index: t,
                name: trajectories[t].name.clone(),
                message: format!(
                    "initial cuts leave a segment over {} candidate cuts (from row {} to row {}), more than the longest segment the fit enumerates, search.max_span = {limit} (--max-span; set by --max-span auto from the memory limit): raise it, or start from a segmentation with shorter segments",
                    w[1] - w[0] - 1,
                    candidates.point(w[0]),
                    candidates.point(w[1])
                ),
            });
        }
        segmentations.push(
            points
                .windows(2)
                .map(|w| Segment {
                    start: w[0],
                    end: w[1],
                })
                .collect::<Vec<_>>(),
        );
    }
    Ok(segmentations)
}

/// Checks [`Params::fit_from_labelled`]'s `labels` against the given segmentations: one list
/// per trajectory, one label per segment, and the labels exactly `0..K` for some `K` (each
/// used), so that no primitive starts without segments: that `K`.
pub(crate) fn given_labels(
    trajectories: &[Trajectory],
    segmentations: &[Vec<Segment>],
    labels: &[Vec<usize>],
) -> Result<usize> {
    if labels.len() != segmentations.len() {
        return Err(Error::config(
            "labels",
            format!(
                "{} label lists for {} trajectories",
                labels.len(),
                segmentations.len()
            ),
        ));
    }
    for (t, (segments, labels)) in segmentations.iter().zip(labels).enumerate() {
        if segments.len() != labels.len() {
            return Err(Error::Trajectory {
                index: t,
                name: trajectories[t].name.clone(),
                message: format!(
                    "{} labels for the {} segments of its initial cuts",
                    labels.len(),
                    segments.len()
                ),
            });
        }
    }
    let count: usize = labels.iter().map(Vec::len).sum();
    let mut used = vec![false; count];
    for (t, labels) in labels.iter().enumerate() {
        for &label in labels {
            if label >= count {
                return Err(Error::Trajectory {
                    index: t,
                    name: trajectories[t].name.clone(),
                    message: format!(
                        "label {label}: the labels must be 0..K, and there are only {count} segments"
                    ),
                });
            }
            used[label] = true;
        }
    }
    let k = used.iter().rposition(|&u| u).map_or(0, |k| k + 1);
    if let Some(unused) = used[..k].iter().position(|&u| !u) {
        return Err(Error::config(
            "labels",
            format!(
                "label {unused} is not used, but label {} is: the labels must be 0..K, each used",
                k - 1
            ),
        ));
    }
    Ok(k)
}
