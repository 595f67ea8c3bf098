//! The four cut heuristics, their parameters, and their `NAME[:key=value,...]` syntax.

use crate::error::{Error, Result};
pub use crate::low_velocity::RunCut;
use crate::low_velocity::low_velocity_runs;
use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Which extrema of the speed profile [`Heuristic::VelocityExtrema`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ExtremaKind {
    /// Speed minima: pauses between point-to-point motions.
    Minima,
    /// Speed maxima: the middle of strokes.
    Maxima,
    /// Both (the paper's chair-assembly heuristic, "extrema of the velocity profile").
    Both,
}

impl ExtremaKind {
    fn name(self) -> &'static str {
        match self {
            Self::Minima => "minima",
            Self::Maxima => "maxima",
            Self::Both => "both",
        }
    }
}

/// One rule that proposes cut candidates (paper, "Defining the Cutting Points"). All
/// thresholds are scale-free: they do not change when the trajectory is scaled in space or
/// resampled in time (`dt` only sets the unit of the velocity).
///
/// `dims = None` means all columns of the trajectory; `Some(list)` the listed columns (0-based).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Heuristic {
    /// Zero crossings of the velocity, per dimension, united over the chosen dimensions
    /// (related work: zero-crossing velocity for point-to-point motions). A crossing counts
    /// only when the velocity swings from below `-hysteresis · peak` to above
    /// `+hysteresis · peak` or back, where `peak` is the dimension's largest `|velocity|`;
    /// the cut is the sample of smallest `|velocity|` between the two swings.
    ZeroVelocity {
        /// Columns to use (`None`: all).
        dims: Option<Vec<usize>>,
        /// Dead band as a fraction of the dimension's peak `|velocity|`, in `[0, 1)`
        /// (default [`Heuristic::DEFAULT_HYSTERESIS`]).
        hysteresis: f64,
    },
    /// Curvature of the path above a threshold (the paper's writing heuristic). The
    /// curvature `κ = sqrt(|v|²|a|² − (v·a)²) / |v|³` (1/length, any `D ≥ 2`) is made
    /// scale-free by multiplying with the diagonal of the path's bounding box in the chosen
    /// dims: `threshold = 10` fires where the radius of curvature is below a tenth of the
    /// diagonal. One cut per run of samples above the threshold, at the run's curvature peak.
    Curvature {
        /// Threshold on `κ · diagonal` (dimensionless, `> 0`; default
        /// [`Heuristic::DEFAULT_CURVATURE`]).
        threshold: f64,
        /// Columns of the path (`None`: all; at least two).
        dims: Option<Vec<usize>>,
    },
    /// Extrema of the speed profile `|v|` over the chosen dims (the paper's chair-assembly
    /// heuristic). An extremum counts only when the speed has moved by at least
    /// `prominence · (max speed − min speed)` since the previous opposite extremum.
    VelocityExtrema {
        /// Minima, maxima or both (default [`ExtremaKind::Both`]).
        kind: ExtremaKind,
        /// Required swing as a fraction of the speed range, in `[0, 1)` (default
        /// [`Heuristic::DEFAULT_PROMINENCE`]).
        prominence: f64,
        /// Columns to use (`None`: all).
        dims: Option<Vec<usize>>,
    },
    /// Low velocity (the paper's table-tennis heuristic): a sample is low when every chosen
    /// dimension has `|velocity| ≤ threshold · peak` (peak: that dimension's largest
    /// `|velocity|` in this trajectory). Each run of at least `min_run` low samples is cut at
    /// its middle (`(first + last) / 2`, rounded down; runs touching the first or last sample
    /// give no cut, the end point already is a cut point) or at its edges (`at`).
    LowVelocity {
        /// Fraction of each dimension's peak `|velocity|`, in `(0, 1)` (default
        /// [`Heuristic::DEFAULT_LOW_VELOCITY`]).
        threshold: f64,
        /// Shortest run in samples (`≥ 1`, default 1).
        min_run: usize,
        /// Columns to use (`None`: all).
        dims: Option<Vec<usize>>,
        /// Where a run is cut (default [`RunCut::Middle`]).
        #[serde(default)]
        at: RunCut,
    },
}

/// Valid heuristic names, in the order of the enum.
pub const HEURISTIC_NAMES: [&str; 4] = [
    "zero-velocity",
    "curvature",
    "velocity-extrema",
    "low-velocity",
];

/// The candidates used when a user gives neither heuristics nor cuts: the union of their cuts.
/// Of the heuristics measured on pen data and on robot-like data, the one choice within reach
/// of the best on both (`docs/experiments.md`, "The default heuristic").
pub const DEFAULT_HEURISTICS: [&str; 2] = ["curvature", "low-velocity"];

/// [`DEFAULT_HEURISTICS`] for data of `dims` columns: the curvature of a path needs at least
/// two, so 1-D data get `low-velocity` alone.
pub fn default_heuristics(dims: usize) -> Vec<&'static str> {
    DEFAULT_HEURISTICS
        .into_iter()
        .filter(|&name| dims >= 2 || name != "curvature")
        .collect()
}

impl Heuristic {
    /// Default dead band of [`Heuristic::ZeroVelocity`]: 5 % of the peak `|velocity|`.
    pub const DEFAULT_HYSTERESIS: f64 = 0.05;
    /// Default threshold of [`Heuristic::Curvature`] on `κ · diagonal`.
    pub const DEFAULT_CURVATURE: f64 = 20.0;
    /// Default prominence of [`Heuristic::VelocityExtrema`]: 10 % of the speed range.
    pub const DEFAULT_PROMINENCE: f64 = 0.1;
    /// Default threshold of [`Heuristic::LowVelocity`]: 10 % of each dimension's peak.
    pub const DEFAULT_LOW_VELOCITY: f64 = 0.1;

    /// Zero-velocity crossings on all dims with the default dead band.
    pub fn zero_velocity() -> Self {
        Self::ZeroVelocity {
            dims: None,
            hysteresis: Self::DEFAULT_HYSTERESIS,
        }
    }

    /// Curvature peaks on all dims with the default threshold.
    pub fn curvature() -> Self {
        Self::Curvature {
            threshold: Self::DEFAULT_CURVATURE,
            dims: None,
        }
    }

    /// Speed extrema (both kinds) on all dims with the default prominence.
    pub fn velocity_extrema() -> Self {
        Self::VelocityExtrema {
            kind: ExtremaKind::Both,
            prominence: Self::DEFAULT_PROMINENCE,
            dims: None,
        }
    }

    /// Low-velocity runs on all dims with the default threshold.
    pub fn low_velocity() -> Self {
        Self::LowVelocity {
            threshold: Self::DEFAULT_LOW_VELOCITY,
            min_run: 1,
            dims: None,
            at: RunCut::Middle,
        }
    }

    /// The heuristic's name in the specification syntax.
    pub fn name(&self) -> &'static str {
        match self {
            Self::ZeroVelocity { .. } => HEURISTIC_NAMES[0],
            Self::Curvature { .. } => HEURISTIC_NAMES[1],
            Self::VelocityExtrema { .. } => HEURISTIC_NAMES[2],
            Self::LowVelocity { .. } => HEURISTIC_NAMES[3],
        }
    }

    fn dims(&self) -> &Option<Vec<usize>> {
        match self {
            Self::ZeroVelocity { dims, .. }
            | Self::Curvature { dims, .. }
            | Self::VelocityExtrema { dims, .. }
            | Self::LowVelocity { dims, .. } => dims,
        }
    }

    /// Checks the parameters (ranges only; dims are checked against a trajectory in
    /// [`Heuristic::resolve_dims`]).
    ///
    /// # Errors
    /// [`Error::BadParameter`] naming the parameter and its valid range.
    pub fn validate(&self) -> Result<()> {
        let fraction = |name: &str, value: f64, zero_ok: bool| {
            let ok = value.is_finite() && value < 1.0 && (value > 0.0 || zero_ok && value == 0.0);
            if ok {
                Ok(())
            } else {
                let expected = if zero_ok {
                    "a fraction in [0, 1)"
                } else {
                    "a fraction in (0, 1)"
                };
                Err(Error::bad_parameter(self.name(), name, value, expected))
            }
        };
        match *self {
            Self::ZeroVelocity { hysteresis, .. } => fraction("hysteresis", hysteresis, true)?,
            Self::Curvature { threshold, .. } => {
                if !(threshold.is_finite() && threshold > 0.0) {
                    return Err(Error::bad_parameter(
                        self.name(),
                        "threshold",
                        threshold,
                        "a finite curvature x bounding-box diagonal > 0",
                    ));
                }
            }
            Self::VelocityExtrema { prominence, .. } => fraction("prominence", prominence, true)?,
            Self::LowVelocity {
                threshold, min_run, ..
            } => {
                fraction("threshold", threshold, false)?;
                if min_run == 0 {
                    return Err(Error::bad_parameter(
                        self.name(),
                        "min_run",
                        min_run,
                        "a number of samples >= 1",
                    ));
                }
            }
        }
        if let Some(dims) = self.dims() {
            if dims.is_empty() {
                return Err(Error::bad_parameter(
                    self.name(),
                    "dims",
                    "(empty)",
                    "at least one column index",
                ));
            }
            let mut sorted = dims.clone();
            sorted.sort_unstable();
            sorted.dedup();
            if sorted.len() < dims.len() {
                return Err(Error::bad_parameter(
                    self.name(),
                    "dims",
                    format_dims(&Some(dims.clone())),
                    "distinct column indices",
                ));
            }
            if matches!(self, Self::Curvature { .. }) && dims.len() < 2 {
                return Err(Error::bad_parameter(
                    self.name(),
                    "dims",
                    format_dims(&Some(dims.clone())),
                    "at least two columns (curvature of a path needs D >= 2)",
                ));
            }
        }
        Ok(())
    }

    /// The columns this heuristic uses in a trajectory of `columns` columns.
    ///
    /// # Errors
    /// [`Error::DimensionOutOfRange`] for a listed column that does not exist,
    /// [`Error::BadParameter`] for curvature on fewer than two columns.
    pub fn resolve_dims(&self, columns: usize) -> Result<Vec<usize>> {
        let dims = match self.dims() {
            None => (0..columns).collect::<Vec<_>>(),
            Some(list) => {
                for &dim in list {
                    if dim >= columns {
                        return Err(Error::DimensionOutOfRange {
                            context: self.name().to_owned(),
                            dim,
                            columns,
                        });
                    }
                }
                list.clone()
            }
        };
        if matches!(self, Self::Curvature { .. }) && dims.len() < 2 {
            return Err(Error::bad_parameter(
                self.name(),
                "dims",
                format_dims(self.dims()),
                "at least two columns (curvature of a path needs D >= 2)",
            ));
        }
        Ok(dims)
    }

    /// Raw candidate indices (unsorted, may touch the ends) from the trajectory, its velocity
    /// and (for curvature) its second derivative.
    pub(crate) fn detect(
        &self,
        trajectory: MatRef<'_, f64>,
        velocity: MatRef<'_, f64>,
        acceleration: Option<MatRef<'_, f64>>,
    ) -> Result<Vec<usize>> {
        let dims = self.resolve_dims(velocity.ncols())?;
        Ok(match *self {
            Self::ZeroVelocity { hysteresis, .. } => {
                let mut cuts = Vec::new();
                let mut column = vec![0.0; velocity.nrows()];
                for &dim in &dims {
                    for (t, v) in column.iter_mut().enumerate() {
                        *v = velocity[(t, dim)];
                    }
                    zero_crossings(&column, hysteresis, &mut cuts);
                }
                cuts
            }
            Self::Curvature { threshold, .. } => {
                let acceleration =
                    acceleration.expect("curvature is always given the second derivative");
                let scaled = scaled_curvature(trajectory, velocity, acceleration, &dims);
                threshold_peaks(&scaled, threshold)
            }
            Self::VelocityExtrema {
                kind, prominence, ..
            } => {
                let speed = speed(velocity, &dims);
                speed_extrema(&speed, prominence, kind)
            }
            Self::LowVelocity {
                threshold,
                min_run,
                at,
                ..
            } => low_velocity_runs(velocity, &dims, threshold, min_run, at),
        })
    }

    /// Whether [`Heuristic::detect`] needs the second derivative.
    pub(crate) fn needs_acceleration(&self) -> bool {
        matches!(self, Self::Curvature { .. })
    }
}

/// Zero crossings with a dead band `±hysteresis · peak`; pushes the cut sample of each: the
/// sample of smallest `|v|` from the last sample on the old side to the first on the new side.
fn zero_crossings(velocity: &[f64], hysteresis: f64, cuts: &mut Vec<usize>) {
    let peak = velocity.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    if peak == 0.0 {
        return;
    }
    let band = hysteresis * peak;
    let mut sign = 0_i8;
    let mut last_out = 0_usize;
    for (t, &v) in velocity.iter().enumerate() {
        let side = if v > band {
            1
        } else if v < -band {
            -1
        } else {
            0
        };
        if side == 0 {
            continue;
        }
        if sign != 0 && side != sign {
            let mut best = last_out;
            for k in last_out..=t {
                if velocity[k].abs() < velocity[best].abs() {
                    best = k;
                }
            }
            cuts.push(plateau_middle_until(velocity, best, t, f64::abs));
        }
        sign = side;
        last_out = t;
    }
}

/// `κ · diagonal` at every sample of the path in `dims`.
fn scaled_curvature(
    trajectory: MatRef<'_, f64>,
    velocity: MatRef<'_, f64>,
    acceleration: MatRef<'_, f64>,
    dims: &[usize],
) -> Vec<f64> {
    let rows = trajectory.nrows();
    let mut diagonal_squared = 0.0;
    for &dim in dims {
        let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
        for t in 0..rows {
            low = low.min(trajectory[(t, dim)]);
            high = high.max(trajectory[(t, dim)]);
        }
        diagonal_squared += (high - low).powi(2);
    }
    let diagonal = diagonal_squared.sqrt();
    let mut peak_speed_squared = 0.0_f64;
    let mut values = vec![0.0; rows];
    for t in 0..rows {
        let (mut vv, mut aa, mut va) = (0.0, 0.0, 0.0);
        for &dim in dims {
            let (v, a) = (velocity[(t, dim)], acceleration[(t, dim)]);
            vv += v * v;
            aa += a * a;
            va += v * a;
        }
        peak_speed_squared = peak_speed_squared.max(vv);
        // |v × a|² = |v|²|a|² − (v·a)² (Lagrange's identity, any dimension).
        let cross_squared = (vv * aa - va * va).max(0.0);
        values[t] = if vv > 0.0 {
            cross_squared.sqrt() / (vv * vv.sqrt()) * diagonal
        } else {
            f64::INFINITY
        };
    }
    if peak_speed_squared == 0.0 || diagonal == 0.0 {
        // A path that does not move has no shape.
        return vec![0.0; rows];
    }
    values
}

/// One index per maximal run of `values > threshold`: the run's largest value (first on ties).
fn threshold_peaks(values: &[f64], threshold: f64) -> Vec<usize> {
    let mut cuts = Vec::new();
    let mut best: Option<usize> = None;
    for (t, &value) in values.iter().enumerate() {
        if value > threshold {
            match best {
                Some(b) if values[b] >= value => {}
                _ => best = Some(t),
            }
        } else if let Some(b) = best.take() {
            cuts.push(plateau_middle(values, b, |v| v));
        }
    }
    if let Some(b) = best {
        cuts.push(plateau_middle(values, b, |v| v));
    }
    cuts
}

/// Middle of the run of consecutive samples from `first` on whose `key` equals `key(values[first])`
/// (exact ties, e.g. a rest where the velocity is exactly zero): `(first + last) / 2`.
fn plateau_middle(values: &[f64], first: usize, key: impl Fn(f64) -> f64) -> usize {
    plateau_middle_until(values, first, values.len() - 1, key)
}

/// [`plateau_middle`] with the plateau ending at `limit` at the latest.
fn plateau_middle_until(
    values: &[f64],
    first: usize,
    limit: usize,
    key: impl Fn(f64) -> f64,
) -> usize {
    let target = key(values[first]);
    let mut last = first;
    while last < limit && key(values[last + 1]) == target {
        last += 1;
    }
    (first + last) / 2
}

/// `|v|` over `dims` at every sample.
fn speed(velocity: MatRef<'_, f64>, dims: &[usize]) -> Vec<f64> {
    (0..velocity.nrows())
        .map(|t| {
            dims.iter()
                .map(|&dim| velocity[(t, dim)].powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect()
}

/// Alternating extrema of `speed` whose swing to the previous opposite extremum is at least
/// `prominence · (max − min)` (peak detection with a dead band, O(T)).
fn speed_extrema(speed: &[f64], prominence: f64, kind: ExtremaKind) -> Vec<usize> {
    let (low, high) = speed
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &s| {
            (l.min(s), h.max(s))
        });
    let delta = prominence * (high - low);
    if high - low <= 0.0 {
        return Vec::new();
    }
    let want_minima = kind != ExtremaKind::Maxima;
    let want_maxima = kind != ExtremaKind::Minima;
    let mut cuts = Vec::new();
    // direction: 0 undecided, 1 rising (looking for a maximum), -1 falling (looking for a min).
    let mut direction = 0_i8;
    let (mut max_at, mut min_at) = (0_usize, 0_usize);
    for (t, &s) in speed.iter().enumerate() {
        if s > speed[max_at] {
            max_at = t;
        }
        if s < speed[min_at] {
            min_at = t;
        }
        match direction {
            1 => {
                if s < speed[max_at] - delta || (delta == 0.0 && s < speed[max_at]) {
                    if want_maxima {
                        cuts.push(plateau_middle(speed, max_at, |v| v));
                    }
                    direction = -1;
                    min_at = t;
                }
            }
            -1 => {
                if s > speed[min_at] + delta || (delta == 0.0 && s > speed[min_at]) {
                    if want_minima {
                        cuts.push(plateau_middle(speed, min_at, |v| v));
                    }
                    direction = 1;
                    max_at = t;
                }
            }
            _ => {
                if s > speed[min_at] + delta && min_at < t {
                    if want_minima {
                        cuts.push(plateau_middle(speed, min_at, |v| v));
                    }
                    direction = 1;
                    max_at = t;
                } else if s < speed[max_at] - delta && max_at < t {
                    if want_maxima {
                        cuts.push(plateau_middle(speed, max_at, |v| v));
                    }
                    direction = -1;
                    min_at = t;
                }
            }
        }
    }
    cuts
}

fn format_dims(dims: &Option<Vec<usize>>) -> String {
    match dims {
        None => "all".to_owned(),
        Some(list) => list
            .iter()
            .map(usize::to_string)
            .collect::<Vec<_>>()
            .join(";"),
    }
}

impl fmt::Display for Heuristic {
    /// `NAME:key=value,...` with every parameter, parseable by [`Heuristic::from_str`].
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ZeroVelocity { dims, hysteresis } => write!(
                f,
                "zero-velocity:hysteresis={hysteresis},dims={}",
                format_dims(dims)
            ),
            Self::Curvature { threshold, dims } => write!(
                f,
                "curvature:threshold={threshold},dims={}",
                format_dims(dims)
            ),
            Self::VelocityExtrema {
                kind,
                prominence,
                dims,
            } => write!(
                f,
                "velocity-extrema:kind={},prominence={prominence},dims={}",
                kind.name(),
                format_dims(dims)
            ),
            Self::LowVelocity {
                threshold,
                min_run,
                dims,
                at,
            } => write!(
                f,
                "low-velocity:threshold={threshold},min_run={min_run},dims={},at={}",
                format_dims(dims),
                at.name()
            ),
        }
    }
}

fn valid_keys(heuristic: &Heuristic) -> &'static [&'static str] {
    match heuristic {
        Heuristic::ZeroVelocity { .. } => &["hysteresis", "dims"],
        Heuristic::Curvature { .. } => &["threshold", "dims"],
        Heuristic::VelocityExtrema { .. } => &["kind", "prominence", "dims"],
        Heuristic::LowVelocity { .. } => &["threshold", "min_run", "dims", "at"],
    }
}

fn parse_f64(heuristic: &str, key: &str, value: &str, expected: &str) -> Result<f64> {
    value
        .trim()
        .parse::<f64>()
        .map_err(|_| Error::bad_parameter(heuristic, key, value, expected))
}

fn parse_dims(heuristic: &str, value: &str) -> Result<Option<Vec<usize>>> {
    let value = value.trim();
    if value.eq_ignore_ascii_case("all") {
        return Ok(None);
    }
    value
        .split(';')
        .map(|part| {
            part.trim().parse::<usize>().map_err(|_| {
                Error::bad_parameter(
                    heuristic,
                    "dims",
                    value,
                    "`all` or 0-based column indices separated by ';' (e.g. dims=0;2)",
                )
            })
        })
        .collect::<Result<Vec<_>>>()
        .map(Some)
}

impl FromStr for Heuristic {
    type Err = Error;

    /// Parses `NAME[:key=value,key=value]`; missing keys take their defaults, `dims` is `all`
    /// or a `;`-separated list. Names and keys are listed in the errors.
    fn from_str(spec: &str) -> Result<Self> {
        let (name, parameters) = match spec.split_once(':') {
            Some((name, rest)) => (name.trim(), Some(rest)),
            None => (spec.trim(), None),
        };
        let mut heuristic = match name {
            "zero-velocity" => Self::zero_velocity(),
            "curvature" => Self::curvature(),
            "velocity-extrema" => Self::velocity_extrema(),
            "low-velocity" => Self::low_velocity(),
            _ => {
                return Err(Error::UnknownHeuristic {
                    name: name.to_owned(),
                    valid: HEURISTIC_NAMES.join(", "),
                });
            }
        };
        let owner = heuristic.name();
        for pair in parameters.into_iter().flat_map(|p| p.split(',')) {
            let pair = pair.trim();
            if pair.is_empty() {
                continue;
            }
            let Some((key, value)) = pair.split_once('=') else {
                return Err(Error::MalformedSpec {
                    spec: spec.to_owned(),
                    reason: format!("parameter {pair:?} is not key=value"),
                });
            };
            let (key, value) = (key.trim(), value.trim());
            let valid = valid_keys(&heuristic).join(", ");
            let unknown = || Error::UnknownKey {
                heuristic: owner.to_owned(),
                key: key.to_owned(),
                valid,
            };
            match (&mut heuristic, key) {
                (Self::ZeroVelocity { dims, .. }, "dims")
                | (Self::Curvature { dims, .. }, "dims")
                | (Self::VelocityExtrema { dims, .. }, "dims")
                | (Self::LowVelocity { dims, .. }, "dims") => *dims = parse_dims(owner, value)?,
                (Self::ZeroVelocity { hysteresis, .. }, "hysteresis") => {
                    *hysteresis = parse_f64(owner, key, value, "a fraction in [0, 1)")?
                }
                (Self::Curvature { threshold, .. }, "threshold") => {
                    *threshold = parse_f64(owner, key, value, "a number > 0")?
                }
                (Self::VelocityExtrema { prominence, .. }, "prominence") => {
                    *prominence = parse_f64(owner, key, value, "a fraction in [0, 1)")?
                }
                (Self::VelocityExtrema { kind, .. }, "kind") => {
                    *kind = match value {
                        "minima" => ExtremaKind::Minima,
                        "maxima" => ExtremaKind::Maxima,
                        "both" => ExtremaKind::Both,
                        _ => {
                            return Err(Error::bad_parameter(
                                owner,
                                "kind",
                                value,
                                "one of minima, maxima, both",
                            ));
                        }
                    }
                }
                (Self::LowVelocity { threshold, .. }, "threshold") => {
                    *threshold = parse_f64(owner, key, value, "a fraction in (0, 1)")?
                }
                (Self::LowVelocity { at, .. }, "at") => {
                    *at = match value {
                        "middle" => RunCut::Middle,
                        "edges" => RunCut::Edges,
                        _ => {
                            return Err(Error::bad_parameter(
                                owner,
                                "at",
                                value,
                                "one of middle, edges",
                            ));
                        }
                    }
                }
                (Self::LowVelocity { min_run, .. }, "min_run") => {
                    *min_run = value.parse().map_err(|_| {
                        Error::bad_parameter(owner, key, value, "a number of samples >= 1")
                    })?
                }
                _ => return Err(unknown()),
            }
        }
        heuristic.validate()?;
        Ok(heuristic)
    }
}

/// Second derivative helper: derivative of the velocity with the same smoothing.
pub(crate) fn second_derivative(
    velocity: MatRef<'_, f64>,
    dt: f64,
    smoothing: &crate::Smoothing,
) -> Mat<f64> {
    crate::derivative::derivative_unchecked(velocity, dt, smoothing)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_heuristics_drop_curvature_for_one_column_and_parse() {
        assert_eq!(default_heuristics(1), ["low-velocity"]);
        for dims in [2, 7] {
            assert_eq!(default_heuristics(dims), DEFAULT_HEURISTICS);
        }
        for name in DEFAULT_HEURISTICS {
            let parsed: Heuristic = name.parse().unwrap();
            assert_eq!(parsed.name(), name);
        }
    }

    #[test]
    fn curvature_formula_matches_closed_forms() {
        // Ellipse x = a cos θ, y = b sin θ: κ = ab / (a² sin²θ + b² cos²θ)^{3/2}; bounding-box
        // diagonal 2 √(a² + b²). Exact derivatives in, so only the formula is tested.
        let (a, b, n) = (3.0, 1.0, 200);
        let theta = |t: usize| t as f64 * 2.0 * std::f64::consts::PI / n as f64;
        let path = Mat::from_fn(n + 1, 2, |t, d| {
            if d == 0 {
                a * theta(t).cos()
            } else {
                b * theta(t).sin()
            }
        });
        let velocity = Mat::from_fn(n + 1, 2, |t, d| {
            if d == 0 {
                -a * theta(t).sin()
            } else {
                b * theta(t).cos()
            }
        });
        let acceleration = Mat::from_fn(n + 1, 2, |t, d| -path[(t, d)]);
        let scaled = scaled_curvature(
            path.as_ref(),
            velocity.as_ref(),
            acceleration.as_ref(),
            &[0, 1],
        );
        let diagonal = 2.0 * (a * a + b * b).sqrt();
        for t in 0..=n {
            let (s, c) = theta(t).sin_cos();
            let kappa = a * b / (a * a * s * s + b * b * c * c).powf(1.5);
            assert!((scaled[t] - kappa * diagonal).abs() < 1e-9 * kappa * diagonal);
        }
        // Helix (r cos θ, r sin θ, h θ) over θ ∈ [0, 2π]: κ = r / (r² + h²).
        let (r, h) = (2.0, 0.5);
        let path = Mat::from_fn(n + 1, 3, |t, d| match d {
            0 => r * theta(t).cos(),
            1 => r * theta(t).sin(),
            _ => h * theta(t),
        });
        let velocity = Mat::from_fn(n + 1, 3, |t, d| match d {
            0 => -r * theta(t).sin(),
            1 => r * theta(t).cos(),
            _ => h,
        });
        let acceleration = Mat::from_fn(n + 1, 3, |t, d| match d {
            0 => -r * theta(t).cos(),
            1 => -r * theta(t).sin(),
            _ => 0.0,
        });
        let scaled = scaled_curvature(
            path.as_ref(),
            velocity.as_ref(),
            acceleration.as_ref(),
            &[0, 1, 2],
        );
        let diagonal = (16.0 + 16.0 + (h * 2.0 * std::f64::consts::PI).powi(2)).sqrt();
        for value in scaled {
            assert!((value - r / (r * r + h * h) * diagonal).abs() < 1e-9);
        }
    }

    #[test]
    fn speed_extrema_alternate_and_respect_the_prominence() {
        // Hand-made profile: max 5 at 2, min 1 at 4, small bump (1.5 at 5) below the
        // prominence, max 4 at 7, min 0 at 9. The start (a minimum, sample 0) is reported
        // too and dropped later as an end point.
        let speed = [0.0, 3.0, 5.0, 2.0, 1.0, 1.5, 1.2, 4.0, 2.0, 0.0, 2.0];
        assert_eq!(
            speed_extrema(&speed, 0.2, ExtremaKind::Both),
            vec![0, 2, 4, 7, 9]
        );
        assert_eq!(
            speed_extrema(&speed, 0.2, ExtremaKind::Minima),
            vec![0, 4, 9]
        );
        assert_eq!(speed_extrema(&speed, 0.2, ExtremaKind::Maxima), vec![2, 7]);
        // Prominence 0: every strict local extremum.
        assert_eq!(
            speed_extrema(&speed, 0.0, ExtremaKind::Both),
            vec![0, 2, 4, 5, 6, 7, 9]
        );
    }

    #[test]
    fn threshold_peaks_take_one_peak_per_run() {
        let values = [0.0, 2.0, 3.0, 2.5, 0.5, 4.0, 0.0, 1.5, 1.5];
        assert_eq!(threshold_peaks(&values, 1.0), vec![2, 5, 7]);
    }

    #[test]
    fn zero_crossings_respect_the_dead_band() {
        // Peak |v| = 1; band 0.2. The wiggle 0.1 / -0.1 around sample 5 is inside the band.
        let v = [1.0, 0.5, -0.5, -1.0, -0.1, 0.1, -0.1, -0.8, 0.0, 0.9];
        let mut cuts = Vec::new();
        zero_crossings(&v, 0.2, &mut cuts);
        assert_eq!(cuts, vec![1, 8]);
        let mut cuts = Vec::new();
        zero_crossings(&v, 0.0, &mut cuts);
        assert_eq!(cuts, vec![1, 4, 5, 8]);
    }
}
