//! The per-step likelihood of many segments of one length at once.
//!
//! Every segment of `n` rows shares the per-step means `Φ_tᵀ μ` and Cholesky factors `L_t` of
//! [`StepMarginals`], so [`StepMarginals::log_likelihood_batch`] whitens row `t` of up to
//! [`BATCH_LANES`] segments with one pass over `L_t`, one segment per vector lane. Each lane
//! performs exactly the operations of [`StepMarginals::log_likelihood`] in the same order
//! (no fused multiply-adds), so a batch's values equal the one-segment path's bit for bit.

use std::ops::Range;

use faer::MatRef;

use crate::marginals::StepMarginals;

/// Segments per [`SegmentBatch`].
pub const BATCH_LANES: usize = 16;

/// One value per segment of a batch.
type Lanes = [f64; BATCH_LANES];

/// The rows of up to [`BATCH_LANES`] segments of `len` rows and `dims` columns, interleaved
/// (row `t`, column `d`, segment `m` at `(t · dims + d) · BATCH_LANES + m`).
#[derive(Clone, Debug)]
pub struct SegmentBatch {
    len: usize,
    dims: usize,
    count: usize,
    values: Vec<Lanes>,
}

impl SegmentBatch {
    /// An empty batch for segments of `len` rows and `dims` columns.
    pub fn new(len: usize, dims: usize) -> SegmentBatch {
        SegmentBatch {
            len,
            dims,
            count: 0,
            values: vec![[0.0; BATCH_LANES]; len * dims],
        }
    }

    /// Rows per segment.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the batch holds no segment.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Columns per segment.
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// Segments in the batch.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Whether the batch holds [`BATCH_LANES`] segments.
    pub fn is_full(&self) -> bool {
        self.count == BATCH_LANES
    }

    /// Empties the batch (the lanes keep their old values, which are never read).
    pub fn clear(&mut self) {
        self.count = 0;
    }

    /// Adds a segment whose value at row `t`, column `d` is `value(t, d)`.
    ///
    /// # Panics
    /// If the batch is full.
    pub fn push(&mut self, value: impl Fn(usize, usize) -> f64) {
        assert!(!self.is_full(), "a batch holds {BATCH_LANES} segments");
        let m = self.count;
        for t in 0..self.len {
            for d in 0..self.dims {
                self.values[t * self.dims + d][m] = value(t, d);
            }
        }
        self.count += 1;
    }

    /// Adds the segment of rows `start .. start + len()` of `data` (`dims()` columns), each
    /// value taken relative to the segment's first row when `relative`: the values of
    /// [`SegmentBatch::push`] with `|t, d| data[(start + t, d)] - data[(start, d)]` (or
    /// `data[(start + t, d)]`), bit for bit, read a column at a time.
    ///
    /// # Panics
    /// If the batch is full, `data` has not `dims()` columns, or the rows pass its end.
    pub fn push_rows(&mut self, data: MatRef<'_, f64>, start: usize, relative: bool) {
        assert!(!self.is_full(), "a batch holds {BATCH_LANES} segments");
        assert_eq!(data.ncols(), self.dims, "columns");
        assert!(start + self.len <= data.nrows(), "rows past the data");
        let (m, dims, len) = (self.count, self.dims, self.len);
        for d in 0..dims {
            let column = data.col(d);
            let base = column[start];
            let mut store = |t: usize, x: f64| {
                self.values[t * dims + d][m] = if relative { x - base } else { x };
            };
            match column.try_as_col_major() {
                Some(contiguous) => {
                    for (t, &x) in contiguous.as_slice()[start..start + len].iter().enumerate() {
                        store(t, x);
                    }
                }
                None => (0..len).for_each(|t| store(t, column[start + t])),
            }
        }
        self.count += 1;
    }
}

impl StepMarginals {
    /// [`StepMarginals::log_likelihood`] of every segment of `batch` over the rows `scored`,
    /// into `out[m]` for segment `m` (the first [`SegmentBatch::count`] entries; the others
    /// are left alone). Equal bit for bit to scoring each segment alone.
    ///
    /// # Panics
    /// If the batch is not `len() × dims()`, `scored` is not inside `0..len()`, or `out` is
    /// shorter than the batch.
    pub fn log_likelihood_batch(
        &self,
        batch: &SegmentBatch,
        scored: Range<usize>,
        out: &mut [f64],
    ) {
        assert_eq!(
            (batch.len, batch.dims),
            (self.len(), self.dims()),
            "batch shape"
        );
        assert!(scored.start <= scored.end && scored.end <= self.len());
        assert!(out.len() >= batch.count);
        let totals = pulp::Arch::new().dispatch(BatchKernel {
            marginals: self,
            batch,
            scored,
        });
        out[..batch.count].copy_from_slice(&totals[..batch.count]);
    }
}

/// [`StepMarginals::log_likelihood_batch`] as an operation `pulp` compiles once per
/// instruction set (the lanes vectorise; the arithmetic stays unfused).
struct BatchKernel<'a> {
    marginals: &'a StepMarginals,
    batch: &'a SegmentBatch,
    scored: Range<usize>,
}

impl pulp::WithSimd for BatchKernel<'_> {
    type Output = Lanes;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Lanes {
        let BatchKernel {
            marginals,
            batch,
            scored,
        } = self;
        let dims = marginals.dims();
        let mut whitened = vec![[0.0; BATCH_LANES]; dims];
        let mut totals = [0.0; BATCH_LANES];
        for t in scored {
            let mean = marginals.mean(t);
            let lower = marginals.cholesky(t);
            let inverse_diagonal = marginals.inverse_diagonal(t);
            let rows = &batch.values[t * dims..(t + 1) * dims];
            let mut quadratic = [0.0; BATCH_LANES];
            for i in 0..dims {
                let mut value = [0.0; BATCH_LANES];
                for m in 0..BATCH_LANES {
                    value[m] = rows[i][m] - mean[i];
                }
                for (k, w) in whitened.iter().enumerate().take(i) {
                    let l = lower[i * dims + k];
                    for m in 0..BATCH_LANES {
                        value[m] -= l * w[m];
                    }
                }
                let scale = inverse_diagonal[i];
                for m in 0..BATCH_LANES {
                    value[m] *= scale;
                    quadratic[m] += value[m] * value[m];
                }
                whitened[i] = value;
            }
            let normaliser = marginals.log_normaliser(t);
            for m in 0..BATCH_LANES {
                totals[m] += normaliser - 0.5 * quadratic[m];
            }
        }
        totals
    }
}
