//! Using a learned library: a transition table between primitives, sampling of primitive
//! sequences, and execution of a sequence as one continuous trajectory by ProMP conditioning
//! (paper: "Writing Using the Learned Movement Primitive Library", "Chair Assembly using the
//! Learned Movement Primitives").

use crate::error::{Error, Result};
use crate::library::Library;
pub use crate::transitions::Transitions;
use faer::Mat;
use promp::{Basis, Promp, ViaPoint, feature_matrix};
use rand::Rng;

/// A via point in data units for the `index`-th primitive of a sequence, at phase `phase`.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceVia {
    /// Position in the sequence (0-based).
    pub index: usize,
    /// Phase in `[0, 1]`.
    pub phase: f64,
    /// Position in data units, one value per dimension.
    pub position: Vec<f64>,
    /// Standard deviation of the via point in data units (0 is replaced by a tiny value).
    pub std: f64,
}

impl std::str::FromStr for SequenceVia {
    type Err = Error;

    /// Parses `k:phase:x,y,...` (the CLI's `--via`): sequence index, phase in `[0, 1]`, and one
    /// finite value per dimension; the standard deviation is 0 (exact).
    ///
    /// # Errors
    /// [`Error::Config`] (`name = "via"`) naming the text and what is wrong.
    fn from_str(s: &str) -> Result<Self> {
        let bad =
            |m: String| Error::config("via", format!("`{s}`: {m} (expected k:phase:x,y,...)"));
        let parts: Vec<&str> = s.splitn(3, ':').map(str::trim).collect();
        if parts.len() != 3 {
            return Err(bad("three ':'-separated parts needed".into()));
        }
        let index = parts[0]
            .parse()
            .map_err(|_| bad(format!("`{}` is not a sequence index", parts[0])))?;
        let phase: f64 = parts[1]
            .parse()
            .map_err(|_| bad(format!("`{}` is not a phase", parts[1])))?;
        if !(0.0..=1.0).contains(&phase) {
            return Err(bad(format!("phase {phase} is outside [0, 1]")));
        }
        let position = parts[2]
            .split(',')
            .map(|v| v.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
            .collect::<Option<Vec<f64>>>()
            .ok_or_else(|| bad(format!("`{}` is not a list of finite numbers", parts[2])))?;
        Ok(Self {
            index,
            phase,
            position,
            std: 0.0,
        })
    }
}

/// Variance of an "exact" condition (a via point of standard deviation 0 and the continuity
/// conditions), relative to the primitive's observation noise `σ²_d` in the learning space. The
/// conditioned mean then misses the target by about this factor times `σ²_d / var_prior`, and a
/// conditioned sample by a standard deviation of `√(factor · σ²_d)`.
pub const EXACT_VARIANCE_FACTOR: f64 = 1e-10;

/// How to execute a sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Execution {
    /// Take each primitive's (conditioned) mean instead of sampling it.
    pub mean: bool,
    /// Multiply every covariance by this factor first (the paper widens covariances that were
    /// learned too tight before conditioning on new targets). Positive and finite.
    pub covariance_scale: f64,
    /// Also make the velocity continuous at the junctions (position always is): the next
    /// primitive is conditioned on the basis derivative of the previous one at its end.
    pub velocity_continuity: bool,
    /// `Some(L)`: make the velocity continuous only as far as that moves no position of the
    /// next primitive by more than `L` of its standard deviations (see `velocity_variance`;
    /// [`VELOCITY_SHIFT_LIMIT`] = 2 is the tested choice). `None`: exactly continuous, which
    /// can throw a primitive learned to start at rest far from its demonstrations.
    pub velocity_shift_limit: Option<f64>,
    /// Rows per primitive (at least 2); `None` uses each primitive's mean duration (rounded),
    /// or the mean over the primitives with segments for a primitive without any.
    pub rows: Option<usize>,
}

impl Default for Execution {
    fn default() -> Self {
        Self {
            mean: true,
            covariance_scale: 1.0,
            velocity_continuity: true,
            velocity_shift_limit: None,
            rows: None,
        }
    }
}

/// The result of executing a sequence: the trajectory in data units and where each primitive
/// starts.
#[derive(Debug, Clone)]
pub struct Executed {
    /// `T × D` samples in data units, one every [`Executed::dt`].
    pub trajectory: Mat<f64>,
    /// Sampling interval of `trajectory` (`library.dt` for [`execute`]).
    pub dt: f64,
    /// First row of each primitive of the sequence (the last row of one is the first of the
    /// next, so primitive `i` covers rows `starts[i] ..= starts[i + 1]`, the last one up to
    /// `T − 1`).
    pub starts: Vec<usize>,
}

/// Checks the execution settings, the sequence and the via points against the library.
fn check_execution(
    library: &Library,
    sequence: &[usize],
    vias: &[SequenceVia],
    execution: &Execution,
) -> Result<()> {
    let dims = library.dims();
    if !(execution.covariance_scale.is_finite() && execution.covariance_scale > 0.0) {
        return Err(Error::config(
            "covariance_scale",
            format!("{} is not positive", execution.covariance_scale),
        ));
    }
    if let Some(limit) = execution.velocity_shift_limit
        && !(limit.is_finite() && limit > 0.0)
    {
        return Err(Error::config(
            "velocity_shift_limit",
            format!("{limit} is not positive"),
        ));
    }
    if let Some(rows) = execution.rows
        && rows < 2
    {
        return Err(Error::config(
            "rows",
            format!("{rows} rows per primitive; at least 2 needed"),
        ));
    }
    if sequence.is_empty() {
        return Err(Error::config("sequence", "empty sequence"));
    }
    if let Some((i, &k)) = sequence
        .iter()
        .enumerate()
        .find(|&(_, &k)| k >= library.len())
    {
        return Err(Error::config(
            "sequence",
            format!(
                "entry {i}: primitive {k} is not in the library of {}",
                library.len()
            ),
        ));
    }
    for (i, via) in vias.iter().enumerate() {
        if via.index >= sequence.len() {
            return Err(Error::config(
                "via",
                format!(
                    "via point {i}: sequence index {} but the sequence has {} primitives",
                    via.index,
                    sequence.len()
                ),
            ));
        }
        if via.position.len() != dims {
            return Err(Error::config(
                "via",
                format!(
                    "via point {i}: {} values for {dims} dimensions",
                    via.position.len()
                ),
            ));
        }
        if !(via.phase.is_finite() && (0.0..=1.0).contains(&via.phase)) {
            return Err(Error::config(
                "via",
                format!("via point {i}: phase {} is outside [0, 1]", via.phase),
            ));
        }
        if via.position.iter().any(|x| !x.is_finite()) {
            return Err(Error::config(
                "via",
                format!("via point {i}: non-finite position"),
            ));
        }
        if !(via.std.is_finite() && via.std >= 0.0) {
            return Err(Error::config(
                "via",
                format!("via point {i}: standard deviation {} is not ≥ 0", via.std),
            ));
        }
    }
    Ok(())
}

/// Longest trajectory [`execute_at`] produces (rows); longer requests are refused.
pub const MAX_ROWS: usize = 1_000_000;

/// Rows of each primitive of the sequence at sampling interval `dt`: a primitive whose segments
/// have `m` rows on average at `library.dt` lasts `(m − 1) · library.dt`, so it gets
/// `round((m − 1) · library.dt / dt) + 1` rows (at least 2).
fn rows_per_primitive(
    library: &Library,
    sequence: &[usize],
    execution: &Execution,
    dt: f64,
) -> Result<Vec<usize>> {
    if let Some(rows) = execution.rows {
        return Ok(vec![rows; sequence.len()]);
    }
    let known: Vec<f64> = library
        .primitives
        .iter()
        .filter(|p| p.duration.count > 0 && p.duration.mean.is_finite())
        .map(|p| p.duration.mean)
        .collect();
    let fallback = (!known.is_empty()).then(|| known.iter().sum::<f64>() / known.len() as f64);
    sequence
        .iter()
        .map(|&k| {
            let duration = &library.primitives[k].duration;
            let mean = if duration.count > 0 && duration.mean.is_finite() {
                Some(duration.mean)
            } else {
                fallback
            };
            mean.map(|m| {
                let steps = ((m - 1.0).max(1.0) * library.dt / dt).round();
                (steps as usize).saturating_add(1).max(2)
            })
            .ok_or_else(|| {
                Error::config(
                    "rows",
                    "no primitive of the library has duration statistics; give the rows",
                )
            })
        })
        .collect()
}

/// How far, in standard deviations of the position, the velocity condition at a junction may
/// move any position of the next primitive with [`Execution::velocity_shift_limit`]: the
/// tested choice.
pub const VELOCITY_SHIFT_LIMIT: f64 = 2.0;

/// The variance of the velocity condition at the start of `promp`, one per dimension, for the
/// wanted velocity `wanted` (per unit phase) and the limit `L`: `exact` where the gap `Δv` to
/// the primitive's own mean start velocity is within `L σ_v` (`σ_v²` its start-velocity
/// variance), otherwise `σ_v |Δv| / L − σ_v²`. Conditioning on an observation of variance `R` moves the position
/// at any phase by `Cov(y, v) Δv / (σ_v² + R) ≤ σ_y σ_v |Δv| / (σ_v² + R)`, which this `R`
/// keeps within `L σ_y`. An exact condition instead moves it by up to
/// `σ_y |Δv| / σ_v`: that flung executed chair assemblies metres away from the
/// demonstrations where a primitive learned to start at rest followed one that ends moving.
fn velocity_variance(promp: &Promp, wanted: &[f64], exact: &[f64], limit: f64) -> Vec<f64> {
    let basis = promp.basis();
    let size = basis.count();
    let mut derivative = vec![0.0; size];
    basis.deriv(0.0, &mut derivative);
    let covariance = promp.covariance();
    (0..promp.dims())
        .map(|d| {
            let block = d * size;
            let own: f64 = (0..size)
                .map(|b| promp.mean()[block + b] * derivative[b])
                .sum();
            let mut spread = 0.0;
            for b in 0..size {
                for c in 0..size {
                    spread += derivative[b] * covariance[(block + b, block + c)] * derivative[c];
                }
            }
            let sigma = spread.max(0.0).sqrt();
            let gap = (wanted[d] - own).abs();
            (sigma * gap / limit - spread).max(exact[d])
        })
        .collect()
}

/// Executes `sequence` as one continuous trajectory at the library's sampling interval (paper:
/// using the learned library by ProMP conditioning). For each primitive in turn:
///
/// 1. its covariance is multiplied by `execution.covariance_scale`;
/// 2. it is conditioned (Bayesian update, [`Promp::condition`]) at phase 0 on the previous
///    primitive's end position with the variance [`EXACT_VARIANCE_FACTOR`]` · σ²_d` and, with
///    `velocity_continuity`, on its end velocity (the basis derivative at phase 1, rescaled
///    from per-phase to per-row units and back, so that primitives of different row counts
///    join smoothly), with that tiny variance, or with [`Execution::velocity_shift_limit`]
///    only as far as that moves no position by more than the limit in standard deviations; and
///    on the via points that name it, with their standard deviation (or the tiny variance for
///    `std = 0`);
/// 3. its conditioned mean weights, or a weight sample `w ~ N(μ', Σ')` (no observation noise),
///    give `y_t = Φ_tᵀ w` for `t = 0 .. n−1`, phase `t / (n − 1)`.
///
/// A via point at phase 0 of a later primitive is the previous primitive's end, so it is moved
/// there (phase 1 of sequence index − 1) instead of contradicting the continuity condition.
/// For a translation-invariant library each primitive is executed relative to the previous
/// end; the first one relative to its via point at phase 0 if there is one, otherwise relative
/// to the preprocessing offset (the origin of the learning space).
///
/// # Errors
/// [`Error::Config`] for an empty sequence, an unknown primitive, a via point of the wrong
/// dimension, index, phase, position or standard deviation, a bad covariance scale or row
/// count; [`Error::Promp`] when conditioning fails (e.g. contradicting exact via points at
/// nearly the same phase).
pub fn execute<R: Rng + ?Sized>(
    library: &Library,
    sequence: &[usize],
    vias: &[SequenceVia],
    execution: &Execution,
    rng: &mut R,
) -> Result<Executed> {
    execute_at(library, sequence, vias, execution, library.dt, rng)
}

/// [`execute`] at another sampling interval `dt`: each primitive keeps its duration in time
/// (its mean duration `(m − 1) · library.dt`, see [`Execution::rows`]) and is sampled every
/// `dt`, i.e. at `round((m − 1) · library.dt / dt) + 1` rows. With `execution.rows` given, every
/// primitive has that many rows and lasts `(rows − 1) · dt`.
///
/// # Errors
/// Those of [`execute`], and [`Error::Config`] (`name = "dt"`) unless `dt` is positive and
/// finite.
pub fn execute_at<R: Rng + ?Sized>(
    library: &Library,
    sequence: &[usize],
    vias: &[SequenceVia],
    execution: &Execution,
    dt: f64,
    rng: &mut R,
) -> Result<Executed> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(Error::config(
            "dt",
            format!("sampling interval {dt} is not positive"),
        ));
    }
    check_execution(library, sequence, vias, execution)?;
    let dims = library.dims();
    let lengths = rows_per_primitive(library, sequence, execution, dt)?;
    let total: usize = lengths.iter().fold(0usize, |a, &n| a.saturating_add(n));
    if total > MAX_ROWS {
        return Err(Error::config(
            "rows",
            format!(
                "the sequence would have {total} rows, more than {MAX_ROWS}; use a larger dt or fewer rows"
            ),
        ));
    }
    // A via at phase 0 of a later primitive belongs to the end of the previous one.
    let vias: Vec<SequenceVia> = vias
        .iter()
        .map(|v| {
            let mut v = v.clone();
            if v.index > 0 && v.phase == 0.0 {
                v.index -= 1;
                v.phase = 1.0;
            }
            v
        })
        .collect();
    let pre = &library.preprocessing;
    let translation = library.scorer.translation_invariant;
    let total_rows = lengths.iter().map(|n| n - 1).sum::<usize>() + 1;
    let mut rows = Mat::<f64>::zeros(total_rows, dims);
    let mut starts = Vec::with_capacity(sequence.len());
    let mut next_row: usize = 0;
    // End of the previous primitive in the learning space (absolute), and its velocity per row.
    let mut previous: Option<(Vec<f64>, Vec<f64>)> = None;
    for (position, (&k, &n)) in sequence.iter().zip(&lengths).enumerate() {
        let context = |what: &str| format!("{what} primitive {k} (sequence position {position})");
        let mut promp: Promp = library.primitives[k].promp.clone();
        if execution.covariance_scale != 1.0 {
            promp = promp
                .scale_covariance(execution.covariance_scale)
                .map_err(|source| Error::Promp {
                    context: context("scaling"),
                    source: Box::new(source),
                })?;
        }
        let exact: Vec<f64> = promp
            .noise()
            .iter()
            .map(|s| EXACT_VARIANCE_FACTOR * s)
            .collect();
        let diagonal = |v: &[f64]| Mat::from_fn(dims, dims, |i, j| if i == j { v[i] } else { 0.0 });
        // Origin of the relative coordinates of a translation-invariant primitive.
        let origin: Vec<f64> = match (&previous, translation) {
            (Some((end, _)), true) => end.clone(),
            (None, true) => vias
                .iter()
                .find(|v| v.index == position && v.phase == 0.0)
                .map(|v| (0..dims).map(|d| pre.apply(d, v.position[d])).collect())
                .unwrap_or_else(|| vec![0.0; dims]),
            _ => vec![0.0; dims],
        };
        let mut conditions = Vec::new();
        if let Some((end, velocity)) = &previous {
            let value: Vec<f64> = (0..dims).map(|d| end[d] - origin[d]).collect();
            conditions.push(ViaPoint::position(0.0, value, diagonal(&exact)));
            if execution.velocity_continuity {
                let per_phase: Vec<f64> = velocity.iter().map(|v| v * (n - 1) as f64).collect();
                let variance = match execution.velocity_shift_limit {
                    Some(limit) => velocity_variance(&promp, &per_phase, &exact, limit),
                    None => exact.clone(),
                };
                conditions.push(ViaPoint::velocity(0.0, per_phase, diagonal(&variance)));
            }
        }
        for via in vias.iter().filter(|v| v.index == position) {
            let value: Vec<f64> = (0..dims)
                .map(|d| pre.apply(d, via.position[d]) - origin[d])
                .collect();
            let variance: Vec<f64> = (0..dims)
                .map(|d| {
                    let s = via.std / pre.scale[d];
                    (s * s).max(exact[d])
                })
                .collect();
            conditions.push(ViaPoint::position(via.phase, value, diagonal(&variance)));
        }
        if !conditions.is_empty() {
            promp = promp
                .condition(&conditions)
                .map_err(|source| Error::Promp {
                    context: context("conditioning"),
                    source: Box::new(source),
                })?;
        }
        let weights: Vec<f64> = if execution.mean {
            promp.mean().to_vec()
        } else {
            let sample = promp.sample_weights(rng, 1);
            (0..sample.ncols()).map(|j| sample[(0, j)]).collect()
        };
        let basis = promp.basis();
        let size = basis.count();
        let features = feature_matrix(basis, n).map_err(|source| Error::Promp {
            context: context("executing"),
            source: Box::new(source),
        })?;
        let first = if position == 0 { 0 } else { 1 };
        starts.push(next_row.saturating_sub(1));
        for t in first..n {
            for d in 0..dims {
                let value: f64 = (0..size)
                    .map(|b| features[(t, b)] * weights[d * size + b])
                    .sum();
                rows[(next_row, d)] = value + origin[d];
            }
            next_row += 1;
        }
        let mut derivative = vec![0.0; size];
        basis.deriv(1.0, &mut derivative);
        let end: Vec<f64> = (0..dims).map(|d| rows[(next_row - 1, d)]).collect();
        let velocity: Vec<f64> = (0..dims)
            .map(|d| {
                let per_phase: f64 = (0..size)
                    .map(|b| derivative[b] * weights[d * size + b])
                    .sum();
                per_phase / (n - 1) as f64
            })
            .collect();
        previous = Some((end, velocity));
    }
    let trajectory = Mat::from_fn(total_rows, dims, |t, d| pre.restore(d, rows[(t, d)]));
    Ok(Executed {
        trajectory,
        dt,
        starts,
    })
}
