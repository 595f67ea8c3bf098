//! Serde helper for `faer::Mat<f64>`: stored as `{ rows, cols, data }` with `data` row-major.
//!
//! Use as `#[serde(with = "probseg_promp::serde_mat")]` on a `Mat<f64>` field.

use faer::Mat;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

#[derive(Serialize, Deserialize)]
struct MatParts {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

/// Serializes `matrix` as `{ rows, cols, data }`, `data` row-major.
pub fn serialize<S: Serializer>(matrix: &Mat<f64>, serializer: S) -> Result<S::Ok, S::Error> {
    let mut data = Vec::with_capacity(matrix.nrows() * matrix.ncols());
    for row in 0..matrix.nrows() {
        for column in 0..matrix.ncols() {
            data.push(matrix[(row, column)]);
        }
    }
    MatParts {
        rows: matrix.nrows(),
        cols: matrix.ncols(),
        data,
    }
    .serialize(serializer)
}

/// Deserializes what [`serialize`] wrote; rejects `data` whose length is not `rows · cols`.
pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Mat<f64>, D::Error> {
    let parts = MatParts::deserialize(deserializer)?;
    let expected = parts.rows.checked_mul(parts.cols);
    if expected != Some(parts.data.len()) {
        return Err(serde::de::Error::custom(format!(
            "matrix of shape {}×{} needs {} entries, found {}",
            parts.rows,
            parts.cols,
            parts.rows.saturating_mul(parts.cols),
            parts.data.len()
        )));
    }
    Ok(Mat::from_fn(parts.rows, parts.cols, |row, column| {
        parts.data[row * parts.cols + column]
    }))
}

#[cfg(test)]
mod tests {
    use faer::Mat;
    use serde::{Deserialize, Serialize};

    #[derive(Serialize, Deserialize, PartialEq, Debug)]
    struct Holder {
        #[serde(with = "super")]
        matrix: Mat<f64>,
    }

    #[test]
    fn round_trip_and_row_major_layout() {
        let holder = Holder {
            matrix: Mat::from_fn(2, 3, |i, j| (10 * i + j) as f64),
        };
        let text = serde_json::to_string(&holder).unwrap();
        assert_eq!(
            text,
            r#"{"matrix":{"rows":2,"cols":3,"data":[0.0,1.0,2.0,10.0,11.0,12.0]}}"#
        );
        let back: Holder = serde_json::from_str(&text).unwrap();
        assert_eq!(back, holder);
        let bad = r#"{"matrix":{"rows":2,"cols":3,"data":[0.0]}}"#;
        assert!(serde_json::from_str::<Holder>(bad).is_err());
    }
}
