//! The learned movement primitive library and its files (JSON and bincode, with a format
//! version; loading re-checks shapes and positive-definiteness).

use crate::duration::Duration;
use crate::error::{Error, Result};
use crate::io::write_atomic;
use crate::scorer::{Likelihood, Projected, SegmentScorer};
use crate::transitions::Transitions;
use promp::log_sum_exp;
use promp::{Projector, Promp, RbfBasis};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Version of the library file format written by this crate. Files of another version are
/// refused with a message that names both versions. Version 2 stores the segment scorer
/// ([`Library::scorer`]), which version 1 lacked; version 3 the semi-Markov model
/// ([`Library::semi_markov`]); version 4 how new demonstrations are prepared and cut
/// ([`Library::application`]); version 5 the fine-shape model of the scorer
/// ([`SegmentScorer::fine`]).
pub const FORMAT_VERSION: u32 = 5;

/// The largest library file read: 1 GiB (a library of 100 primitives over 1,000 weights each
/// takes about 0.2 GB as JSON).
pub const MAX_LIBRARY_BYTES: u64 = 1 << 30;

/// What the semi-Markov model adds to a library ([`SegmentModel::SemiMarkov`]): each
/// primitive's duration and the transitions between primitives, as the E-step scores them.
///
/// [`SegmentModel::SemiMarkov`]: crate::SegmentModel::SemiMarkov
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SemiMarkov {
    /// The transition probabilities `A`, `(K+1) × (K+1)` row-major with START row and END
    /// column `K`: `A[k', k]` the probability that a `k'`-segment is followed by a
    /// `k`-segment (or by the end); every row sums to one (the START → END entry is 0).
    pub transitions: Vec<f64>,
    /// The duration of every primitive, in library order.
    pub durations: Vec<Duration>,
    /// The cut prior's cost per segment in nats that training used
    /// ([`Params::segment_cost`](crate::Params::segment_cost)).
    pub segment_cost: f64,
}

impl SemiMarkov {
    /// `log A` as the semi-Markov inference takes it.
    ///
    /// # Errors
    /// [`Error::Config`] naming an entry that is not a probability, [`Error::Graph`] when the
    /// table is not `(K+1)²` entries.
    pub fn log_transitions(&self) -> Result<segment_graph::Transitions> {
        let labels = self.durations.len();
        let width = labels + 1;
        if let Some(i) = self
            .transitions
            .iter()
            .position(|p| !(0.0..=1.0).contains(p))
        {
            return Err(Error::config(
                "semi_markov.transitions",
                format!(
                    "entry [{}, {}] = {} is not a probability",
                    i / width,
                    i % width,
                    self.transitions[i]
                ),
            ));
        }
        segment_graph::Transitions::new(labels, self.transitions.iter().map(|p| p.ln()).collect())
            .map_err(|source| Error::Graph {
                context: "semi-Markov transitions".into(),
                source: Box::new(source),
            })
    }
}

/// How the training demonstrations were prepared and cut, so that new ones are treated alike
/// (library format version 4).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Application {
    /// The heuristics (`NAME[:key=value,...]`, [`heuristics::Heuristic`]'s syntax) whose union
    /// gave the training data's candidate cuts. Empty when the cuts were given (by a file or a
    /// program): new demonstrations then need their cuts given too.
    pub heuristics: Vec<String>,
    /// The quaternion column groups `(w, x, y, z)`, by name, made sign-continuous (`q ≡ −q`)
    /// before learning.
    pub quaternions: Vec<[String; 4]>,
}

impl Application {
    /// Checks that every heuristic parses and every quaternion column is one of `columns`.
    ///
    /// # Errors
    /// A one-line message naming the heuristic or column at fault.
    pub fn check(&self, columns: &[String]) -> std::result::Result<(), String> {
        for spec in &self.heuristics {
            let heuristic = spec
                .parse::<heuristics::Heuristic>()
                .map_err(|e| format!("heuristic `{spec}`: {e}"))?;
            heuristic
                .resolve_dims(columns.len())
                .map_err(|e| format!("heuristic `{spec}`: {e}"))?;
        }
        for group in &self.quaternions {
            crate::orientation::parse_quaternion_spec(&group.join(","), columns)
                .map_err(|e| format!("quaternion group {}: {e}", group.join(",")))?;
        }
        Ok(())
    }
}

/// How the data were transformed before learning: `x' = (x − offset) / scale` per dimension.
/// Primitives live in the transformed space; [`Preprocessing::restore`] maps back.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Preprocessing {
    /// Per-dimension offset.
    pub offset: Vec<f64>,
    /// Per-dimension scale (positive).
    pub scale: Vec<f64>,
}

impl Preprocessing {
    /// The identity transformation for `dims` dimensions.
    pub fn identity(dims: usize) -> Self {
        Self {
            offset: vec![0.0; dims],
            scale: vec![1.0; dims],
        }
    }

    /// Maps a value of dimension `d` from the learning space back to data units.
    pub fn restore(&self, d: usize, value: f64) -> f64 {
        value * self.scale[d] + self.offset[d]
    }

    /// Maps a value of dimension `d` from data units to the learning space.
    pub fn apply(&self, d: usize, value: f64) -> f64 {
        (value - self.offset[d]) / self.scale[d]
    }
}

/// Duration statistics of a primitive over the segments assigned to it in the most probable
/// segmentations, in samples (rows `c_i ..= c_j`, so a segment of `n` rows lasts `(n − 1)·dt`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DurationStats {
    /// Number of segments.
    pub count: usize,
    /// Mean number of rows.
    pub mean: f64,
    /// Standard deviation of the number of rows (0 for fewer than two segments).
    pub std: f64,
    /// Shortest segment.
    pub min: usize,
    /// Longest segment.
    pub max: usize,
}

impl DurationStats {
    /// Statistics of a list of segment lengths (rows).
    pub fn from_lengths(lengths: &[usize]) -> Self {
        if lengths.is_empty() {
            return Self::default();
        }
        let count = lengths.len();
        let mean = lengths.iter().sum::<usize>() as f64 / count as f64;
        let var = if count > 1 {
            lengths
                .iter()
                .map(|&n| (n as f64 - mean).powi(2))
                .sum::<f64>()
                / (count - 1) as f64
        } else {
            0.0
        };
        Self {
            count,
            mean,
            std: var.sqrt(),
            min: *lengths.iter().min().unwrap_or(&0),
            max: *lengths.iter().max().unwrap_or(&0),
        }
    }
}

/// One movement primitive `m_k` of the library: its mixing weight `λ_k` (Eq. 4) and its ProMP
/// `N(w | μ_k, Σ_k)` (Eq. 2).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Primitive {
    /// Mixing weight `λ_k`.
    pub weight: f64,
    /// The ProMP.
    pub promp: Promp,
    /// Durations of its segments.
    pub duration: DurationStats,
}

/// A learned movement primitive library `M` with everything needed to use it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Library {
    /// File format version ([`FORMAT_VERSION`]).
    pub format_version: u32,
    /// Names of the dimensions.
    pub columns: Vec<String>,
    /// Sampling interval of the training data.
    pub dt: f64,
    /// Preprocessing applied before learning.
    pub preprocessing: Preprocessing,
    /// Basis of every primitive.
    pub basis: RbfBasis,
    /// Ridge `ε` of the projection (Eq. 1).
    pub ridge: f64,
    /// How a segment is scored under the primitives: the likelihood the library was trained
    /// with, its weight `c`, and which rows count.
    pub scorer: SegmentScorer,
    /// The primitives.
    pub primitives: Vec<Primitive>,
    /// Transitions between primitives in the most probable segmentations of the training data.
    pub transitions: Transitions,
    /// Durations and transition probabilities of the semi-Markov model; `None` for a library
    /// of the paper's model.
    pub semi_markov: Option<SemiMarkov>,
    /// Names of the training demonstrations (file paths for loaded data), for plots.
    pub training: Vec<String>,
    /// How the training data were prepared and cut, to treat new demonstrations alike
    /// ([`Library::predict`]).
    pub application: Application,
}

impl Library {
    /// Number of primitives `|M|`.
    pub fn len(&self) -> usize {
        self.primitives.len()
    }

    /// True for a library without primitives (never produced by ProbS).
    pub fn is_empty(&self) -> bool {
        self.primitives.is_empty()
    }

    /// Number of dimensions `D`.
    pub fn dims(&self) -> usize {
        self.columns.len()
    }

    /// Checks the format version, the shapes, the mixing weights and every ProMP (finite,
    /// positive-definite covariance, positive noise).
    ///
    /// # Errors
    /// [`Error::Library`] saying what is wrong (`path` is only used in the message).
    pub fn validate(&self, path: &Path) -> Result<()> {
        let fail = |message: String| {
            Err(Error::Library {
                path: path.to_path_buf(),
                message,
            })
        };
        if self.format_version != FORMAT_VERSION {
            return fail(format!(
                "format version {} is not supported (this build reads version {FORMAT_VERSION})",
                self.format_version
            ));
        }
        let dims = self.columns.len();
        if dims == 0 {
            return fail("no columns".into());
        }
        if self.primitives.is_empty() {
            return fail("no primitives".into());
        }
        if self.preprocessing.offset.len() != dims || self.preprocessing.scale.len() != dims {
            return fail(format!(
                "preprocessing has {} offsets and {} scales for {dims} columns",
                self.preprocessing.offset.len(),
                self.preprocessing.scale.len()
            ));
        }
        if self
            .preprocessing
            .scale
            .iter()
            .any(|s| !(s.is_finite() && *s > 0.0))
            || self.preprocessing.offset.iter().any(|o| !o.is_finite())
        {
            return fail("preprocessing has a non-finite offset or a non-positive scale".into());
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return fail(format!("sampling interval {} is not positive", self.dt));
        }
        if !(self.ridge.is_finite() && self.ridge >= 0.0) {
            return fail(format!("projection ridge {} is negative", self.ridge));
        }
        let scorer = &self.scorer;
        if !(scorer.weight.is_finite() && scorer.weight > 0.0) {
            return fail(format!(
                "scorer weight c = {} is not positive",
                scorer.weight
            ));
        }
        let split = scorer.likelihood == Likelihood::Split;
        let expected = if split { dims } else { 0 };
        if scorer.residual_noise.len() != expected
            || scorer
                .residual_noise
                .iter()
                .any(|v| !(v.is_finite() && *v > 0.0))
        {
            return fail(format!(
                "scorer has {} residual noise values (positive, finite), the {:?} likelihood needs {expected}",
                scorer.residual_noise.len(),
                scorer.likelihood
            ));
        }
        match (scorer.likelihood, &scorer.fine) {
            (Likelihood::FineShape, None) => {
                return fail("the fine-shape likelihood's scorer has no fine-shape model".into());
            }
            (Likelihood::FineShape, Some(model)) => {
                if let Err(message) = model.check(self.primitives.len(), dims) {
                    return fail(message);
                }
            }
            (other, Some(_)) => {
                return fail(format!(
                    "the {other:?} likelihood's scorer holds a fine-shape model"
                ));
            }
            (_, None) => {}
        }
        let mut total = 0.0;
        for (k, primitive) in self.primitives.iter().enumerate() {
            if !(primitive.weight.is_finite() && primitive.weight >= 0.0) {
                return fail(format!(
                    "primitive {k}: mixing weight {} is not a probability",
                    primitive.weight
                ));
            }
            total += primitive.weight;
            let promp = &primitive.promp;
            if promp.dims() != dims {
                return fail(format!(
                    "primitive {k}: {} dimensions, but the library has {dims} columns",
                    promp.dims()
                ));
            }
            if promp.basis() != &self.basis {
                return fail(format!(
                    "primitive {k}: its basis differs from the library's"
                ));
            }
            // Re-run the ProMP's own checks: shapes, finiteness, positive-definiteness.
            if let Err(e) = Promp::new(
                promp.basis().clone(),
                dims,
                promp.mean().to_vec(),
                promp.covariance().to_owned(),
                promp.noise().to_vec(),
            ) {
                return fail(format!("primitive {k}: {e}"));
            }
        }
        let size = self.primitives.len() + 1;
        if self.transitions.primitives != self.primitives.len()
            || self.transitions.counts.len() != size * size
        {
            return fail(format!(
                "transition table is for {} primitives with {} counts; the library has {} primitives, which need {} counts",
                self.transitions.primitives,
                self.transitions.counts.len(),
                self.primitives.len(),
                size * size
            ));
        }
        if self
            .transitions
            .counts
            .iter()
            .any(|c| !(c.is_finite() && *c >= 0.0))
        {
            return fail("transition table holds a negative or non-finite count".into());
        }
        if (total - 1.0).abs() > 1e-6 {
            return fail(format!("mixing weights sum to {total}, not 1"));
        }
        if let Err(message) = self.application.check(&self.columns) {
            return fail(message);
        }
        if let Some(model) = &self.semi_markov {
            let k = self.primitives.len();
            if model.transitions.len() != (k + 1) * (k + 1) || model.durations.len() != k {
                return fail(format!(
                    "semi-Markov model has {} transition entries and {} durations, a library of {k} primitives needs {} and {k}",
                    model.transitions.len(),
                    model.durations.len(),
                    (k + 1) * (k + 1)
                ));
            }
            if !model.segment_cost.is_finite() {
                return fail(format!(
                    "semi-Markov cost per segment {} is not finite",
                    model.segment_cost
                ));
            }
            if let Err(e) = model.log_transitions() {
                return fail(format!("{e}"));
            }
            if let Some(row) = (0..=k).find(|&row| {
                let sum: f64 = model.transitions[row * (k + 1)..(row + 1) * (k + 1)]
                    .iter()
                    .sum();
                (sum - 1.0).abs() > 1e-6
            }) {
                return fail(format!(
                    "semi-Markov transitions: row {row} does not sum to 1"
                ));
            }
            if let Some((index, duration)) = model.durations.iter().enumerate().find(|(_, d)| {
                !(d.log_mean.is_finite() && d.log_std.is_finite() && d.log_std > 0.0)
            }) {
                return fail(format!(
                    "primitive {index}: duration ln d ~ N({}, {}²) is not a distribution",
                    duration.log_mean, duration.log_std
                ));
            }
        }
        Ok(())
    }

    /// `log p(s | Θ) = logsumexp_k(log λ_k + c · log p(s | θ_k))` (Eq. 4) of the rows
    /// `start ..= end` of a trajectory in data units ([`Library::segment_log_likelihoods`]).
    ///
    /// # Errors
    /// As [`Library::segment_log_likelihoods`].
    pub fn segment_log_likelihood(
        &self,
        data: faer::MatRef<'_, f64>,
        start: usize,
        end: usize,
        last: bool,
    ) -> Result<f64> {
        let terms = self.segment_log_likelihoods(data, start, end, last)?;
        let weighted: Vec<f64> = self
            .primitives
            .iter()
            .zip(&terms)
            .map(|(p, t)| p.weight.ln() + t)
            .collect();
        Ok(log_sum_exp(&weighted))
    }

    /// `c · log p(s | θ_k)` of every primitive `k` (Eq. 3, weighted by `c`) for the rows
    /// `start ..= end` of a trajectory in data units, scored by the library's
    /// [`SegmentScorer`] exactly as in training (`last` marks the trajectory's final segment,
    /// whose end row is its own).
    ///
    /// # Errors
    /// [`Error::Trajectory`] for a wrong number of columns or rows out of range, and
    /// [`Error::Promp`] when the likelihood cannot be computed.
    pub fn segment_log_likelihoods(
        &self,
        data: faer::MatRef<'_, f64>,
        start: usize,
        end: usize,
        last: bool,
    ) -> Result<Vec<f64>> {
        let bad = |message: String| Error::Trajectory {
            index: 0,
            name: "segment".into(),
            message,
        };
        if data.ncols() != self.dims() {
            return Err(bad(format!(
                "{} columns, the library has {}",
                data.ncols(),
                self.dims()
            )));
        }
        if start >= end || end >= data.nrows() {
            return Err(bad(format!(
                "rows {start}..={end} are not a segment of {} rows",
                data.nrows()
            )));
        }
        let pre = &self.preprocessing;
        let scaled = faer::Mat::from_fn(end - start + 1, self.dims(), |i, d| {
            pre.apply(d, data[(start + i, d)])
        });
        let n = scaled.nrows();
        let scorer = &self.scorer;
        let range = scorer.scored_rows(n, last);
        let zeros = vec![0.0; self.len()];
        let at_length =
            scorer.at_length(self.primitives.iter().map(|p| &p.promp), &self.basis, n)?;
        let mut terms = vec![0.0; self.len()];
        scorer.with_shape(scaled.as_ref(), 0, n - 1, |shape| {
            let projection = if scorer.likelihood == Likelihood::Split {
                let failed = |source| Error::Promp {
                    context: "projection".into(),
                    source: Box::new(source),
                };
                let projector = Projector::new(self.basis.clone(), self.ridge).map_err(failed)?;
                let weights = projector.project(shape).map_err(failed)?;
                let squared = SegmentScorer::squared_residuals(
                    at_length.features(),
                    shape,
                    &weights,
                    range.clone(),
                );
                let density = scorer.residual_log_density(&squared, range.len());
                Some((weights, density))
            } else {
                None
            };
            at_length.score(
                shape,
                range.clone(),
                projection.as_ref().map(|(weights, density)| Projected {
                    weights,
                    residual_log_density: *density,
                }),
                &zeros,
                &mut terms,
            )
        })?;
        Ok(terms)
    }

    /// Serialises to pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a library always serialises")
    }

    /// Serialises to bincode (standard configuration).
    pub fn to_bincode(&self) -> Vec<u8> {
        bincode::serde::encode_to_vec(self, bincode::config::standard())
            .expect("a library always serialises")
    }

    /// Writes the library atomically: bincode when the extension is `.bin` or `.bincode`,
    /// JSON otherwise.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn save(&self, path: &Path) -> Result<()> {
        if is_bincode(path) {
            write_atomic(path, &self.to_bincode())
        } else {
            write_atomic(path, self.to_json().as_bytes())
        }
    }

    /// Reads and validates a library file (bincode for `.bin`/`.bincode`, JSON otherwise) of
    /// at most [`MAX_LIBRARY_BYTES`].
    ///
    /// # Errors
    /// [`Error::Io`] when unreadable, [`Error::NotRegularFile`] for a FIFO or device,
    /// [`Error::TooLarge`] beyond the size limit, [`Error::Library`] when malformed or invalid.
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = crate::io::read_regular_file(path, MAX_LIBRARY_BYTES)?;
        let library = if is_bincode(path) {
            Self::from_bincode(&bytes, path)?
        } else {
            Self::from_json(&bytes, path)?
        };
        Ok(library)
    }

    /// Parses and validates JSON bytes.
    ///
    /// # Errors
    /// [`Error::Library`] when malformed or invalid.
    pub fn from_json(bytes: &[u8], path: &Path) -> Result<Self> {
        // Check the version first so that a future file gets the right message.
        let value: serde_json::Value =
            serde_json::from_slice(bytes).map_err(|e| Error::Library {
                path: path.to_path_buf(),
                message: format!("not JSON: {e}"),
            })?;
        let refuse = |message: String| Error::Library {
            path: path.to_path_buf(),
            message,
        };
        match value.get("format_version") {
            Some(serde_json::Value::Number(v)) if v.as_u64() == Some(u64::from(FORMAT_VERSION)) => {
            }
            Some(serde_json::Value::Number(v))
                if v.as_u64().is_some_and(|v| v < u64::from(FORMAT_VERSION)) =>
            {
                return Err(refuse(format!(
                    "format version {v} is not supported (this build reads version {FORMAT_VERSION}; learn it again with this build)"
                )));
            }
            Some(serde_json::Value::Number(v)) => {
                return Err(refuse(format!(
                    "format version {v} is not supported (this build reads version {FORMAT_VERSION})"
                )));
            }
            Some(other) => {
                return Err(refuse(format!(
                    "format_version is {other}, not a number (this build reads version {FORMAT_VERSION})"
                )));
            }
            None if !value.is_object() => {
                return Err(refuse("not a library: the JSON is not an object".into()));
            }
            None => return Err(refuse("no format_version field".into())),
        }
        let library: Self = serde_json::from_value(value).map_err(|e| Error::Library {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        library.validate(path)?;
        Ok(library)
    }

    /// Parses and validates bincode bytes.
    ///
    /// # Errors
    /// [`Error::Library`] when malformed or invalid.
    pub fn from_bincode(bytes: &[u8], path: &Path) -> Result<Self> {
        let refuse = |message: String| Error::Library {
            path: path.to_path_buf(),
            message,
        };
        let (library, used): (Self, usize) =
            decode_bounded(bytes).map_err(|e| refuse(format!("not a bincode library: {e}")))?;
        if used != bytes.len() {
            return Err(refuse(format!(
                "{} trailing bytes after the library's {used}",
                bytes.len() - used
            )));
        }
        library.validate(path)?;
        Ok(library)
    }
}

/// Decodes bincode with a byte limit proportional to the input: every length in the file is
/// checked against it before anything is allocated, so a few bytes claiming a string of 2⁶⁰
/// bytes get an error, not an allocation. The limit is the first of 4 KiB · 16ⁱ at least 64
/// times the input (a decoded value takes at most 8 bytes of memory per encoded byte, plus
/// the containers' own size); beyond 16 GiB the input is refused.
fn decode_bounded<T: serde::de::DeserializeOwned>(
    bytes: &[u8],
) -> std::result::Result<(T, usize), String> {
    use bincode::config::standard;
    use bincode::serde::decode_from_slice;
    let need = (bytes.len() as u128).saturating_mul(64);
    macro_rules! ladder {
        ($($limit:literal),*) => {
            $(
                if need <= $limit {
                    return decode_from_slice(bytes, standard().with_limit::<$limit>())
                        .map_err(|e| e.to_string());
                }
            )*
        };
    }
    ladder!(
        4096,
        65536,
        1048576,
        16777216,
        268435456,
        4294967296,
        68719476736
    );
    Err(format!("{} bytes are too many for a library", bytes.len()))
}

fn is_bincode(path: &Path) -> bool {
    matches!(
        path.extension().and_then(|e| e.to_str()),
        Some("bin") | Some("bincode")
    )
}
