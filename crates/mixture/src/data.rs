//! Input validation and the internal point layout (one point per contiguous column).

use faer::MatRef;

use crate::error::{Error, Result};

/// Points stored column by column: `p` values of point `i` at `values[i*p .. (i+1)*p]`.
#[derive(Clone, Debug)]
pub(crate) struct Points {
    pub dim: usize,
    pub n: usize,
    pub values: Vec<f64>,
}

impl Points {
    /// Point `i` as a slice.
    #[inline]
    pub fn point(&self, i: usize) -> &[f64] {
        &self.values[i * self.dim..(i + 1) * self.dim]
    }

    /// Copies the selected points.
    pub fn select(&self, indices: &[usize]) -> Points {
        let mut values = Vec::with_capacity(indices.len() * self.dim);
        for &i in indices {
            values.extend_from_slice(self.point(i));
        }
        Points {
            dim: self.dim,
            n: indices.len(),
            values,
        }
    }
}

/// Checks `points` (n × p, n ≥ 1, p ≥ 1, all finite) and transposes them into [`Points`].
pub(crate) fn points_from(points: MatRef<'_, f64>) -> Result<Points> {
    let (n, dim) = (points.nrows(), points.ncols());
    if n == 0 {
        return Err(Error::Empty { what: "points" });
    }
    if dim == 0 {
        return Err(Error::DimensionMismatch {
            what: "points (columns)",
            expected: 1,
            found: 0,
        });
    }
    let mut values = vec![0.0; n * dim];
    for column in 0..dim {
        for row in 0..n {
            let value = points[(row, column)];
            if !value.is_finite() {
                return Err(Error::NonFinite {
                    what: "points",
                    row,
                    column,
                });
            }
            values[row * dim + column] = value;
        }
    }
    Ok(Points { dim, n, values })
}

/// Checks sample weights (length n, finite, ≥ 0, positive total) and returns their sum.
pub(crate) fn check_weights(weights: &[f64], n: usize) -> Result<f64> {
    if weights.len() != n {
        return Err(Error::DimensionMismatch {
            what: "weights",
            expected: n,
            found: weights.len(),
        });
    }
    let mut total = 0.0;
    for (index, &value) in weights.iter().enumerate() {
        if !value.is_finite() || value < 0.0 {
            return Err(Error::InvalidWeight { index, value });
        }
        total += value;
    }
    if total <= 0.0 {
        return Err(Error::ZeroTotalWeight);
    }
    Ok(total)
}

/// Squared Euclidean distance.
#[inline]
pub(crate) fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}
