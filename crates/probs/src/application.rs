//! Applying a learned library to a new demonstration (scikit-learn's `predict`): the library
//! prepares the demonstration as its training data were prepared (its columns, its quaternion
//! groups made sign-continuous), finds candidate cuts with the heuristics that cut the
//! training data, and segments it with [`Library::segment`] — the most probable labelled
//! segmentation `argmax_{(s,k)} log f` of the semi-Markov model (`docs/conventions.md`,
//! "Semi-Markov model") and its posterior.

use crate::data::Trajectory;
use crate::error::{Error, Result};
pub use crate::library::Application;
use crate::library::Library;
use crate::orientation::{make_continuous, parse_quaternion_spec};
use crate::recognition::{Recognition, Segmented};
use segment_graph::Cuts;

impl Library {
    /// The trajectory as training saw it: the library's columns in the library's order
    /// (selected by name), its quaternion groups made sign-continuous. `index` names the
    /// trajectory in errors.
    ///
    /// # Errors
    /// [`Error::Trajectory`] naming a missing column or a quaternion group that cannot be made
    /// continuous.
    pub fn prepare(&self, trajectory: &Trajectory, index: usize) -> Result<Trajectory> {
        let bad = |message: String| Error::Trajectory {
            index,
            name: trajectory.name.clone(),
            message,
        };
        let mut prepared = if trajectory.columns == self.columns {
            trajectory.clone()
        } else {
            match self
                .columns
                .iter()
                .find(|c| !trajectory.columns.contains(c))
            {
                Some(missing) => {
                    return Err(bad(format!(
                        "no column `{missing}`: the library is over [{}], the trajectory has [{}]",
                        self.columns.join(","),
                        trajectory.columns.join(",")
                    )));
                }
                None => trajectory.select_columns(&self.columns)?,
            }
        };
        if !self.application.quaternions.is_empty() {
            let groups = self
                .application
                .quaternions
                .iter()
                .map(|g| parse_quaternion_spec(&g.join(","), &self.columns))
                .collect::<std::result::Result<Vec<_>, _>>()
                .map_err(|e| bad(e.to_string()))?;
            make_continuous(&mut prepared.data, &groups).map_err(|e| bad(e.to_string()))?;
        }
        Ok(prepared)
    }

    /// The candidate cuts of a prepared trajectory ([`Library::prepare`]) by the library's
    /// heuristics, the union of each one's cuts ([`heuristics::Candidates::find`]).
    ///
    /// # Errors
    /// [`Error::Config`] when the library stores no heuristic (its training cuts were given);
    /// [`Error::Heuristic`] when a heuristic fails on the trajectory.
    pub fn candidates(&self, trajectory: &Trajectory, index: usize) -> Result<Cuts> {
        if self.application.heuristics.is_empty() {
            return Err(Error::config(
                "heuristic",
                "the library stores no heuristic (its training cuts were given): give the candidate cuts",
            ));
        }
        let parsed = self
            .application
            .heuristics
            .iter()
            .map(|spec| spec.parse::<heuristics::Heuristic>())
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|source| Error::Heuristic {
                index,
                name: trajectory.name.clone(),
                source: Box::new(source),
            })?;
        heuristics::Candidates::new(parsed)
            .find(trajectory.data.as_ref(), trajectory.dt)
            .map_err(|source| Error::Heuristic {
                index,
                name: trajectory.name.clone(),
                source: Box::new(source),
            })
    }

    /// Segments a new demonstration as training would have: [`Library::prepare`], candidate
    /// cuts from `cuts` when given (for the prepared trajectory's rows) or else from the
    /// library's heuristics ([`Library::candidates`]), then [`Library::segment`]. Returns the
    /// candidate cuts with the result.
    ///
    /// # Errors
    /// As [`Library::prepare`], [`Library::candidates`] and [`Library::segment`], naming the
    /// trajectory.
    pub fn predict(
        &self,
        trajectory: &Trajectory,
        index: usize,
        cuts: Option<&Cuts>,
    ) -> Result<(Cuts, Segmented)> {
        let prepared = self.prepare(trajectory, index)?;
        let cuts = match cuts {
            Some(cuts) => cuts.clone(),
            None => self.candidates(&prepared, index)?,
        };
        let segmented = self
            .segment(prepared.data.as_ref(), &cuts)
            .map_err(|e| name(e, index, &trajectory.name))?;
        Ok((cuts, segmented))
    }

    /// Online recognition of a new demonstration ([`Library::recognize_samples`]) after
    /// [`Library::prepare`] and with candidate cuts as for [`Library::predict`].
    ///
    /// # Errors
    /// As [`Library::predict`].
    pub fn recognize_trajectory(
        &self,
        trajectory: &Trajectory,
        index: usize,
        cuts: Option<&Cuts>,
    ) -> Result<(Cuts, Recognition)> {
        let prepared = self.prepare(trajectory, index)?;
        let cuts = match cuts {
            Some(cuts) => cuts.clone(),
            None => self.candidates(&prepared, index)?,
        };
        let recognition = self
            .recognize_samples(prepared.data.as_ref(), &cuts)
            .map_err(|e| name(e, index, &trajectory.name))?;
        Ok((cuts, recognition))
    }
}

/// Puts the trajectory's index and name into an error about "the trajectory".
fn name(error: Error, index: usize, trajectory: &str) -> Error {
    match error {
        Error::Trajectory { message, .. } => Error::Trajectory {
            index,
            name: trajectory.to_string(),
            message,
        },
        Error::Graph { context, source } => Error::Graph {
            context: format!("trajectory {index} ({trajectory}): {context}"),
            source,
        },
        other => other,
    }
}
