//! The compiled core of the `probs` Python package: ProbS fits, a learned library, applying
//! it to new demonstrations and online recognition, on NumPy arrays. The Python layer
//! (`probs/__init__.py`) adds the scikit-learn style `ProbS` estimator on top.
//!
//! Every error of the Rust library becomes a `ValueError` carrying its one-line message; the
//! GIL is released while fitting, predicting and recognising.

use faer::Mat;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use probs_core::sequencing::{Execution, SequenceVia, execute_at};
use probs_core::{Params, Trajectory};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rand::SeedableRng;
use segment_graph::Cuts;
use std::path::PathBuf;

/// A Rust error as the `ValueError` Python sees, with the same one-line message.
fn value_error(error: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(error.to_string())
}

/// Copies a `(n, D)` array into trajectory `index` (named `demo{index}`) with the given
/// columns and `dt`.
fn trajectory(
    array: &PyReadonlyArray2<'_, f64>,
    index: usize,
    columns: Option<&[String]>,
    dt: f64,
) -> PyResult<Trajectory> {
    let view = array.as_array();
    let (rows, dims) = view.dim();
    let data = Mat::from_fn(rows, dims, |t, d| view[[t, d]]);
    let mut trajectory = Trajectory::new(format!("demo{index}"), data);
    trajectory.dt = dt;
    if let Some(columns) = columns {
        if columns.len() != dims {
            return Err(value_error(format!(
                "trajectory {index} ({}): {dims} columns, the library has {} [{}]",
                trajectory.name,
                columns.len(),
                columns.join(",")
            )));
        }
        trajectory.columns = columns.to_vec();
    }
    Ok(trajectory)
}

/// Candidate cuts given as integer arrays (one per demonstration; any order, duplicates
/// allowed), checked against the demonstrations' lengths.
fn given_cuts(cuts: &[Vec<usize>], trajectories: &[Trajectory]) -> PyResult<Vec<Cuts>> {
    if cuts.len() != trajectories.len() {
        return Err(value_error(format!(
            "cuts: {} lists for {} demonstrations",
            cuts.len(),
            trajectories.len()
        )));
    }
    trajectories
        .iter()
        .zip(cuts)
        .enumerate()
        .map(|(i, (t, c))| {
            Cuts::from_unsorted(t.len(), c.clone())
                .map_err(|e| value_error(format!("trajectory {i} ({}): cuts: {e}", t.name)))
        })
        .collect()
}

/// A labelled segmentation as a `(m, 3)` array of rows `start, end (inclusive), primitive`.
fn segments_array<'py>(
    py: Python<'py>,
    segmentation: &probs_core::TrajectorySegmentation,
) -> Bound<'py, PyArray2<i64>> {
    let m = segmentation.segments.len();
    let mut values = Vec::with_capacity(3 * m);
    for s in &segmentation.segments {
        values.extend([s.start as i64, s.end as i64, s.primitive as i64]);
    }
    Array2::from_shape_vec((m, 3), values)
        .expect("three values per segment")
        .into_pyarray(py)
}

/// The labelled segmentation of `(m, 3)` arrays `start, end (inclusive), primitive` (as
/// [`segments_array`] gives them), one per trajectory, as the start of
/// [`Params::fit_from_labelled`].
fn initial_segments(
    arrays: &[PyReadonlyArray2<'_, i64>],
    trajectories: &[Trajectory],
) -> PyResult<probs_core::LabelledStart> {
    let mut segments = Vec::with_capacity(arrays.len());
    for (i, array) in arrays.iter().enumerate() {
        let view = array.as_array();
        if view.ncols() != 3 {
            return Err(value_error(format!(
                "initial[{i}]: {} columns; expected 3 (start, end, primitive)",
                view.ncols()
            )));
        }
        let list = view
            .rows()
            .into_iter()
            .map(|row| {
                let value = |j: usize| {
                    usize::try_from(row[j])
                        .map_err(|_| value_error(format!("initial[{i}]: {} is negative", row[j])))
                };
                Ok(probs_core::AssignedSegment {
                    start: value(0)?,
                    end: value(1)?,
                    primitive: value(2)?,
                })
            })
            .collect::<PyResult<Vec<_>>>()?;
        segments.push(list);
    }
    probs_core::labelled_start(trajectories, &segments)
        .map_err(|e| value_error(format!("initial: {e}")))
}

/// What [`fit`] returns: the library, each demonstration's most probable segmentation as an
/// `(m, 3)` array, and the objective.
type Fitted<'py> = (Library, Vec<Bound<'py, PyArray2<i64>>>, f64);

/// Fits ProbS (Algorithm 1) on `demos`; the candidate cuts are the union of the heuristics'
/// (`NAME[:key=value,...]`), the given `cuts` and those of `initial`. With `initial` (a
/// labelled segmentation per demonstration) the semi-Markov EM starts from it
/// ([`Params::fit_from_labelled`]). Returns the library and the most probable segmentations
/// as `(m, 3)` arrays, and the objective the fit maximised ([`probs_core::Fit::objective`]).
/// Releases the GIL while fitting.
#[pyfunction]
#[pyo3(signature = (demos, cuts, params_json, heuristics, dt, verbose, initial=None))]
#[allow(clippy::too_many_arguments)]
fn fit<'py>(
    py: Python<'py>,
    demos: Vec<PyReadonlyArray2<'py, f64>>,
    cuts: Option<Vec<Vec<usize>>>,
    params_json: &str,
    heuristics: Vec<String>,
    dt: f64,
    verbose: bool,
    initial: Option<Vec<PyReadonlyArray2<'py, i64>>>,
) -> PyResult<Fitted<'py>> {
    let params = Params::from_json(params_json, "ProbS(...)").map_err(value_error)?;
    params.validate().map_err(value_error)?;
    let trajectories = demos
        .iter()
        .enumerate()
        .map(|(i, a)| trajectory(a, i, None, dt))
        .collect::<PyResult<Vec<_>>>()?;
    let parsed = heuristics
        .iter()
        .map(|spec| {
            spec.parse::<heuristics::Heuristic>()
                .map_err(|e| value_error(format!("heuristic {spec}: {e}")))
        })
        .collect::<PyResult<Vec<_>>>()?;
    let given = cuts
        .as_ref()
        .map(|c| given_cuts(c, &trajectories))
        .transpose()?;
    let start = initial
        .as_ref()
        .map(|arrays| initial_segments(arrays, &trajectories))
        .transpose()?;
    let fitted = py.detach(|| {
        let finder = heuristics::Candidates::new(parsed);
        let mut candidates = Vec::with_capacity(trajectories.len());
        for (i, t) in trajectories.iter().enumerate() {
            let found = if finder.heuristics().is_empty() {
                Cuts::new(t.len(), Vec::new()).map_err(|e| format!("trajectory {i}: {e}"))?
            } else {
                finder
                    .find(t.data.as_ref(), t.dt)
                    .map_err(|e| format!("trajectory {i} ({}): {e}", t.name))?
            };
            let found = match &given {
                Some(given) => heuristics::merge_cuts(&found, given[i].interior())
                    .map_err(|e| format!("trajectory {i} ({}): cuts: {e}", t.name))?,
                None => found,
            };
            candidates.push(match &start {
                Some(start) => heuristics::merge_cuts(&found, &start.cuts[i])
                    .map_err(|e| format!("trajectory {i} ({}): initial: {e}", t.name))?,
                None => found,
            });
        }
        let mut progress = |it: &probs_core::Iteration| {
            if verbose {
                let beta = it
                    .tempered
                    .map(|b| format!(" (annealing at β = {b})"))
                    .unwrap_or_default();
                eprintln!(
                    "probs: iteration {}{beta}: {} primitives, log p = {:.6e}",
                    it.iteration, it.primitives, it.log_likelihood
                );
            }
        };
        match &start {
            Some(start) => params.fit_from_labelled_with_progress(
                &trajectories,
                &candidates,
                &start.cuts,
                &start.labels,
                &mut progress,
            ),
            None => params.fit_with_progress(&trajectories, &candidates, &mut progress),
        }
        .map_err(|e| e.to_string())
    });
    let mut fit = fitted.map_err(value_error)?;
    fit.probs.library.application = probs_core::Application {
        heuristics,
        quaternions: Vec::new(),
    };
    if verbose {
        eprintln!(
            "probs: {} primitives, {:.2} s",
            fit.probs.library.len(),
            fit.seconds
        );
    }
    let segmentations = fit
        .probs
        .segmentations
        .iter()
        .map(|s| segments_array(py, s))
        .collect();
    Ok((
        Library {
            inner: fit.probs.library,
        },
        segmentations,
        fit.objective,
    ))
}

/// The heuristics used for data of `dims` columns when neither heuristics nor cuts are given
/// (`heuristics::default_heuristics`, as the command-line tool).
#[pyfunction]
fn default_heuristics(dims: usize) -> Vec<&'static str> {
    heuristics::default_heuristics(dims)
}

/// The default settings (`probs.Params`) as JSON, for the keyword arguments of `ProbS`.
#[pyfunction]
fn default_params_json() -> String {
    serde_json::to_string(&Params::default()).expect("settings serialise")
}

/// A learned movement primitive library `M`: its primitives (ProMPs, Eq. 2), their
/// durations and the transitions between them (the semi-Markov model), and how new
/// demonstrations are prepared and cut.
#[pyclass(module = "probs._probs")]
#[derive(Clone)]
pub struct Library {
    inner: probs_core::Library,
}

#[pymethods]
impl Library {
    /// Reads and validates a library file (`.json`, or bincode for `.bin`).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        probs_core::Library::load(&path)
            .map(|inner| Self { inner })
            .map_err(value_error)
    }

    /// Writes the library (JSON, or bincode for `.bin`), atomically.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.inner.save(&path).map_err(value_error)
    }

    /// The library as JSON text (the file format).
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Library({} primitives over [{}], dt={})",
            self.inner.len(),
            self.inner.columns.join(", "),
            self.inner.dt
        )
    }

    /// Names of the dimensions.
    #[getter]
    fn columns(&self) -> Vec<String> {
        self.inner.columns.clone()
    }

    /// Sampling interval of the training data.
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.dt
    }

    /// The heuristics that cut the training data (and cut new demonstrations).
    #[getter]
    fn heuristics(&self) -> Vec<String> {
        self.inner.application.heuristics.clone()
    }

    /// Mixing weights `λ_k` (Eq. 4), shape `(K,)`.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let w: Vec<f64> = self.inner.primitives.iter().map(|p| p.weight).collect();
        w.into_pyarray(py)
    }

    /// Transition probabilities `A`, shape `(K+1, K+1)`: row/column `K` is START/END,
    /// `A[k', k]` the probability that a `k'`-segment is followed by a `k`-segment. `None`
    /// for a library of the paper's model.
    #[getter]
    fn transitions<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        let model = self.inner.semi_markov.as_ref()?;
        let width = self.inner.len() + 1;
        Array2::from_shape_vec((width, width), model.transitions.clone())
            .ok()
            .map(|a| a.into_pyarray(py))
    }

    /// Durations `ln d ~ N(μ_k, σ_k²)` in samples, shape `(K, 2)`: columns `μ_k, σ_k`.
    /// `None` for a library of the paper's model.
    #[getter]
    fn durations<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        let model = self.inner.semi_markov.as_ref()?;
        let values: Vec<f64> = model
            .durations
            .iter()
            .flat_map(|d| [d.log_mean, d.log_std])
            .collect();
        Array2::from_shape_vec((model.durations.len(), 2), values)
            .ok()
            .map(|a| a.into_pyarray(py))
    }

    /// Every primitive, in library order.
    #[getter]
    fn primitives(&self) -> Vec<Primitive> {
        (0..self.inner.len())
            .map(|k| self.make_primitive(k))
            .collect()
    }

    /// Primitive `k`.
    fn primitive(&self, k: usize) -> PyResult<Primitive> {
        if k >= self.inner.len() {
            return Err(value_error(format!(
                "primitive {k}: the library has {} primitives",
                self.inner.len()
            )));
        }
        Ok(self.make_primitive(k))
    }

    /// The most probable labelled segmentation of each demonstration under the library
    /// (semi-Markov Viterbi), as `(m, 3)` arrays `start, end, primitive`. Candidate cuts from
    /// the library's heuristics, or `cuts`.
    #[pyo3(signature = (demos, cuts = None))]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        demos: Vec<PyReadonlyArray2<'py, f64>>,
        cuts: Option<Vec<Vec<usize>>>,
    ) -> PyResult<Vec<Bound<'py, PyArray2<i64>>>> {
        let (segmentations, _) = self.predict_all(py, demos, cuts)?;
        Ok(segmentations
            .iter()
            .map(|s| segments_array(py, s))
            .collect())
    }

    /// `log Z` of each demonstration under the library: the log-sum over all its labelled
    /// segmentations (Eq. 11's normaliser, semi-Markov), shape `(N,)`.
    #[pyo3(signature = (demos, cuts = None))]
    fn log_likelihood<'py>(
        &self,
        py: Python<'py>,
        demos: Vec<PyReadonlyArray2<'py, f64>>,
        cuts: Option<Vec<Vec<usize>>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (segmentations, _) = self.predict_all(py, demos, cuts)?;
        let values: Vec<f64> = segmentations.iter().map(|s| s.log_likelihood).collect();
        Ok(values.into_pyarray(py))
    }

    /// Online recognition: shape `(n, K)`, row `t` the probability of each primitive running
    /// at `t` from the samples up to `t` only (forward messages, no look-ahead).
    #[pyo3(signature = (stream, cuts = None))]
    fn recognize<'py>(
        &self,
        py: Python<'py>,
        stream: PyReadonlyArray2<'py, f64>,
        cuts: Option<Vec<usize>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let t = trajectory(&stream, 0, Some(&self.inner.columns), self.inner.dt)?;
        let cuts = cuts
            .map(|c| given_cuts(&[c], std::slice::from_ref(&t)))
            .transpose()?
            .map(|mut c| c.remove(0));
        let library = &self.inner;
        let recognition = py
            .detach(|| library.recognize_trajectory(&t, 0, cuts.as_ref()))
            .map_err(value_error)?
            .1;
        Ok(Array2::from_shape_vec(
            (recognition.len(), recognition.primitives),
            recognition.probabilities,
        )
        .expect("T × K")
        .into_pyarray(py))
    }

    /// Executes primitives `order` as one continuous trajectory (each conditioned on the
    /// previous one's end and on the via points), shape `(n, D)` in data units. `n` samples
    /// in all (default: each primitive its mean duration); `via` is a list of
    /// `(position in order, phase in [0, 1], point)`; `mean=True` takes the conditioned
    /// means instead of samples.
    #[pyo3(signature = (order, n = None, seed = 0, via = None, mean = false))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        order: Vec<usize>,
        n: Option<usize>,
        seed: u64,
        via: Option<Vec<(usize, f64, PyReadonlyArray1<'py, f64>)>>,
        mean: bool,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let vias: Vec<SequenceVia> = via
            .unwrap_or_default()
            .iter()
            .map(|(index, phase, point)| SequenceVia {
                index: *index,
                phase: *phase,
                position: point.as_array().to_vec(),
                std: 0.0,
            })
            .collect();
        let parts = order.len().max(1);
        let rows = n.map(|n| (n.saturating_sub(1)).div_ceil(parts) + 1);
        let execution = Execution {
            mean,
            rows: rows.map(|r| r.max(2)),
            ..Execution::default()
        };
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let executed = execute_at(
            &self.inner,
            &order,
            &vias,
            &execution,
            self.inner.dt,
            &mut rng,
        )
        .map_err(value_error)?;
        let data = match n {
            Some(n) if n >= 2 && executed.trajectory.nrows() != n => {
                resample(&executed.trajectory, n)
            }
            _ => executed.trajectory,
        };
        let (r, d) = (data.nrows(), data.ncols());
        let values: Vec<f64> = (0..r)
            .flat_map(|t| (0..d).map(move |c| (t, c)))
            .map(|(t, c)| data[(t, c)])
            .collect();
        Ok(Array2::from_shape_vec((r, d), values)
            .expect("rows × columns")
            .into_pyarray(py))
    }
}

impl Library {
    fn make_primitive(&self, k: usize) -> Primitive {
        let library = &self.inner;
        Primitive {
            index: k,
            weight: library.primitives[k].weight,
            promp: library.primitives[k].promp.clone(),
            preprocessing: library.preprocessing.clone(),
            duration: library
                .semi_markov
                .as_ref()
                .map(|m| (m.durations[k].log_mean, m.durations[k].log_std)),
        }
    }

    /// [`probs_core::Library::predict`] of every demonstration, the GIL released.
    fn predict_all(
        &self,
        py: Python<'_>,
        demos: Vec<PyReadonlyArray2<'_, f64>>,
        cuts: Option<Vec<Vec<usize>>>,
    ) -> PyResult<(Vec<probs_core::TrajectorySegmentation>, Vec<Cuts>)> {
        let library = &self.inner;
        let trajectories = demos
            .iter()
            .enumerate()
            .map(|(i, a)| trajectory(a, i, Some(&library.columns), library.dt))
            .collect::<PyResult<Vec<_>>>()?;
        let given = cuts
            .as_ref()
            .map(|c| given_cuts(c, &trajectories))
            .transpose()?;
        py.detach(|| {
            let mut segmentations = Vec::with_capacity(trajectories.len());
            let mut all = Vec::with_capacity(trajectories.len());
            for (i, t) in trajectories.iter().enumerate() {
                let (cuts, segmented) = library.predict(t, i, given.as_ref().map(|g| &g[i]))?;
                segmentations.push(segmented.segmentation);
                all.push(cuts);
            }
            Ok((segmentations, all))
        })
        .map_err(|e: probs_core::Error| value_error(e))
    }
}

/// Linear interpolation of `data`'s rows onto `n` equally spaced rows (same first and last).
fn resample(data: &Mat<f64>, n: usize) -> Mat<f64> {
    let rows = data.nrows();
    Mat::from_fn(n, data.ncols(), |i, d| {
        let x = i as f64 * (rows - 1) as f64 / (n - 1) as f64;
        let lo = (x.floor() as usize).min(rows - 1);
        let hi = (lo + 1).min(rows - 1);
        let w = x - lo as f64;
        data[(lo, d)] * (1.0 - w) + data[(hi, d)] * w
    })
}

/// One movement primitive: a ProMP `N(w | μ_k, Σ_k)` over the basis weights (Eq. 2), whose
/// trajectory distribution at phase `z` is `y(z) ~ N(Φ(z)ᵀ μ_k, Φ(z)ᵀ Σ_k Φ(z) + Σ_y)`.
#[pyclass(module = "probs._probs")]
#[derive(Clone)]
pub struct Primitive {
    index: usize,
    weight: f64,
    promp: promp::Promp,
    preprocessing: probs_core::Preprocessing,
    duration: Option<(f64, f64)>,
}

#[pymethods]
impl Primitive {
    fn __repr__(&self) -> String {
        format!(
            "Primitive({}, weight={:.4}, dims={})",
            self.index,
            self.weight,
            self.promp.dims()
        )
    }

    /// Its index in the library.
    #[getter]
    fn index(&self) -> usize {
        self.index
    }

    /// Mixing weight `λ_k` (Eq. 4).
    #[getter]
    fn weight(&self) -> f64 {
        self.weight
    }

    /// `(μ_k, σ_k)` of `ln d` (duration `d` in samples), or `None` (paper model).
    #[getter]
    fn duration(&self) -> Option<(f64, f64)> {
        self.duration
    }

    /// `μ_k`, the mean weights, shape `(D·B,)`, dimension-major (learning space).
    #[getter]
    fn mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.promp.mean().to_vec().into_pyarray(py)
    }

    /// `Σ_k`, the weight covariance, shape `(D·B, D·B)` (learning space).
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let c = self.promp.covariance();
        let n = c.nrows();
        let values: Vec<f64> = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|(i, j)| c[(i, j)])
            .collect();
        Array2::from_shape_vec((n, n), values)
            .expect("square")
            .into_pyarray(py)
    }

    /// The mean trajectory `Φ(z_t)ᵀ μ_k` at `n` equally spaced phases, shape `(n, D)`, in
    /// data units (relative to the segment's first sample for a translation-invariant
    /// library).
    fn mean_trajectory<'py>(
        &self,
        py: Python<'py>,
        n: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let mean = self.promp.mean_trajectory(n).map_err(value_error)?;
        let d = mean.ncols();
        let pre = &self.preprocessing;
        let values: Vec<f64> = (0..n)
            .flat_map(|t| (0..d).map(move |c| (t, c)))
            .map(|(t, c)| pre.restore(c, mean[(t, c)]))
            .collect();
        Ok(Array2::from_shape_vec((n, d), values)
            .expect("n × D")
            .into_pyarray(py))
    }

    /// The per-step variances, the diagonal of `Φ(z_t)ᵀ Σ_k Φ(z_t) + Σ_y`, at `n` equally
    /// spaced phases, shape `(n, D)`, in data units squared.
    fn var_trajectory<'py>(
        &self,
        py: Python<'py>,
        n: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let steps = self.promp.step_covariances(n).map_err(value_error)?;
        let d = self.promp.dims();
        let pre = &self.preprocessing;
        let values: Vec<f64> = steps
            .iter()
            .flat_map(|c| (0..d).map(move |i| c[(i, i)] * pre.scale[i] * pre.scale[i]))
            .collect();
        Ok(Array2::from_shape_vec((n, d), values)
            .expect("n × D")
            .into_pyarray(py))
    }
}

/// The compiled module `probs._probs`.
#[pymodule]
fn _probs(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(default_params_json, m)?)?;
    m.add_function(wrap_pyfunction!(default_heuristics, m)?)?;
    m.add(
        "DEFAULT_HEURISTICS",
        heuristics::DEFAULT_HEURISTICS.to_vec(),
    )?;
    m.add_class::<Library>()?;
    m.add_class::<Primitive>()?;
    Ok(())
}
