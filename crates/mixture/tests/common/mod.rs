//! Shared helpers for the integration tests.
#![allow(dead_code)]

use faer::Mat;

/// Reads a headerless numeric CSV from `tests/data/` as rows.
pub fn read_rows(name: &str) -> Vec<Vec<f64>> {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_path(&path)
        .expect("open fixture");
    reader
        .records()
        .map(|r| {
            r.expect("record")
                .iter()
                .map(|v| v.trim().parse::<f64>().expect("number"))
                .collect()
        })
        .collect()
}

/// Reads a CSV as an `n × p` matrix.
pub fn read_matrix(name: &str) -> Mat<f64> {
    let rows = read_rows(name);
    Mat::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

/// Reads a one-column CSV.
pub fn read_vector(name: &str) -> Vec<f64> {
    read_rows(name).into_iter().map(|r| r[0]).collect()
}
