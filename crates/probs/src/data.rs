//! Demonstrations: the [`Trajectory`] type and readers for CSV and `.npy` files.
//!
//! CSV: one header row; every numeric column is a dimension except a column named `t` or
//! `time`, which gives the sampling interval (it must be strictly increasing and uniform within
//! 1 %). `.npy`: a 2-D array of `f64` or `f32`, rows are time (C or Fortran order).

use crate::error::{Error, Result};
use faer::Mat;
use std::path::{Path, PathBuf};

/// One demonstration `τ`: `T × D` samples (rows are time) with column names and the sampling
/// interval `dt` (seconds, or 1 when the data carries no time).
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// A name for messages and output files (the file path as given, for loaded data).
    pub name: String,
    /// One name per dimension.
    pub columns: Vec<String>,
    /// The samples, `T × D`.
    pub data: Mat<f64>,
    /// Sampling interval.
    pub dt: f64,
}

impl Trajectory {
    /// A trajectory from a matrix, with columns named `x0, x1, …` and `dt = 1`.
    pub fn new(name: impl Into<String>, data: Mat<f64>) -> Self {
        let columns = (0..data.ncols()).map(|d| format!("x{d}")).collect();
        Self {
            name: name.into(),
            columns,
            data,
            dt: 1.0,
        }
    }

    /// Number of samples `T`.
    pub fn len(&self) -> usize {
        self.data.nrows()
    }

    /// True when the trajectory has no samples.
    pub fn is_empty(&self) -> bool {
        self.data.nrows() == 0
    }

    /// Number of dimensions `D`.
    pub fn dims(&self) -> usize {
        self.data.ncols()
    }

    /// Keeps only the named columns, in the given order.
    ///
    /// # Errors
    /// [`Error::Parse`] naming the first column that does not exist.
    pub fn select_columns(&self, names: &[String]) -> Result<Self> {
        let mut indices = Vec::with_capacity(names.len());
        for name in names {
            match self.columns.iter().position(|c| c == name) {
                Some(i) => indices.push(i),
                None => {
                    return Err(Error::parse(
                        &self.name,
                        None,
                        format!(
                            "no column named `{name}` (columns: {})",
                            self.columns.join(", ")
                        ),
                    ));
                }
            }
        }
        let data = Mat::from_fn(self.len(), indices.len(), |t, d| self.data[(t, indices[d])]);
        Ok(Self {
            name: self.name.clone(),
            columns: names.to_vec(),
            data,
            dt: self.dt,
        })
    }
}

/// Expands the inputs: files are kept as given, directories are replaced by their `.csv` and
/// `.npy` files sorted by name. Returns the paths in order.
///
/// # Errors
/// [`Error::Io`] for a path that does not exist or a directory that cannot be listed, and
/// [`Error::Parse`] for a directory without data files.
pub fn expand_inputs(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for input in inputs {
        let meta = std::fs::metadata(input).map_err(|e| Error::io(input, e))?;
        if meta.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(input)
                .map_err(|e| Error::io(input, e))?
                .filter_map(|entry| entry.ok().map(|e| e.path()))
                .filter(|p| {
                    p.is_file() && matches!(extension(p).as_deref(), Some("csv") | Some("npy"))
                })
                .collect();
            if found.is_empty() {
                return Err(Error::parse(
                    input,
                    None,
                    "directory holds no .csv or .npy files",
                ));
            }
            found.sort();
            files.extend(found);
        } else {
            files.push(input.clone());
        }
    }
    Ok(files)
}

fn extension(path: &Path) -> Option<String> {
    path.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
}

/// Reads one demonstration from a `.csv` or `.npy` file (by extension).
///
/// # Errors
/// [`Error::Io`] when the file cannot be read, [`Error::Parse`] naming the row or column when
/// it is malformed (non-numeric or non-finite values, ragged rows, fewer than two rows, no data
/// column, a non-uniform time column).
pub fn read_trajectory(path: &Path) -> Result<Trajectory> {
    match extension(path).as_deref() {
        Some("npy") => read_npy(path),
        Some("csv") => read_csv(path),
        _ => Err(Error::parse(
            path,
            None,
            "unknown file type: expected .csv or .npy",
        )),
    }
}

fn read_csv(path: &Path) -> Result<Trajectory> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| Error::parse(path, Some(1), e.to_string()))?
        .iter()
        .map(str::to_string)
        .collect();
    if header.is_empty() || header.iter().all(|h| h.is_empty()) {
        return Err(Error::parse(path, Some(1), "empty header row"));
    }
    let time_column = header
        .iter()
        .position(|h| h.eq_ignore_ascii_case("t") || h.eq_ignore_ascii_case("time"));
    let columns: Vec<String> = header
        .iter()
        .enumerate()
        .filter(|(i, _)| Some(*i) != time_column)
        .map(|(_, h)| h.clone())
        .collect();
    if columns.is_empty() {
        return Err(Error::parse(
            path,
            Some(1),
            "no data column besides the time column",
        ));
    }
    let mut values = Vec::new();
    let mut times = Vec::new();
    for (k, record) in reader.records().enumerate() {
        let line = k + 2;
        let record = record.map_err(|e| Error::parse(path, Some(line), e.to_string()))?;
        if record.len() != header.len() {
            return Err(Error::parse(
                path,
                Some(line),
                format!(
                    "{} fields, but the header has {}",
                    record.len(),
                    header.len()
                ),
            ));
        }
        for (i, field) in record.iter().enumerate() {
            let value: f64 = field.parse().map_err(|_| {
                Error::parse(
                    path,
                    Some(line),
                    format!("column `{}`: `{field}` is not a number", header[i]),
                )
            })?;
            if !value.is_finite() {
                return Err(Error::parse(
                    path,
                    Some(line),
                    format!("column `{}`: non-finite value {field}", header[i]),
                ));
            }
            if Some(i) == time_column {
                times.push(value);
            } else {
                values.push(value);
            }
        }
    }
    let rows = values.len() / columns.len();
    if rows < 2 {
        return Err(Error::parse(
            path,
            None,
            format!("{rows} data rows: a demonstration needs at least 2"),
        ));
    }
    let dt = match time_column {
        Some(_) => sampling_interval(&times)
            .map_err(|(row, message)| Error::parse(path, Some(row + 2), message))?,
        None => 1.0,
    };
    let dims = columns.len();
    let data = Mat::from_fn(rows, dims, |t, d| values[t * dims + d]);
    Ok(Trajectory {
        name: path.display().to_string(),
        columns,
        data,
        dt,
    })
}

/// The sampling interval of a time column: strictly increasing and uniform within 1 %.
/// On failure returns the 0-based data row and a message.
fn sampling_interval(times: &[f64]) -> std::result::Result<f64, (usize, String)> {
    for k in 1..times.len() {
        if times[k] <= times[k - 1] {
            return Err((
                k,
                format!(
                    "time column is not strictly increasing ({} after {})",
                    times[k],
                    times[k - 1]
                ),
            ));
        }
    }
    let dt = (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64;
    for k in 1..times.len() {
        let step = times[k] - times[k - 1];
        if (step - dt).abs() > 0.01 * dt {
            return Err((
                k,
                format!(
                    "time column is not uniformly sampled: step {step} where the mean step is {dt}"
                ),
            ));
        }
    }
    Ok(dt)
}

fn read_npy(path: &Path) -> Result<Trajectory> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let npy = npyz::NpyFile::new(&bytes[..])
        .map_err(|e| Error::parse(path, None, format!("not a .npy file: {e}")))?;
    let shape = npy.shape().to_vec();
    if shape.len() != 2 {
        return Err(Error::parse(
            path,
            None,
            format!("expected a 2-D array (time × dimensions), got shape {shape:?}"),
        ));
    }
    let (rows, dims) = (shape[0] as usize, shape[1] as usize);
    if rows < 2 || dims == 0 {
        return Err(Error::parse(
            path,
            None,
            format!("shape {shape:?}: need at least 2 rows and 1 column"),
        ));
    }
    let fortran = matches!(npy.order(), npyz::Order::Fortran);
    let flat: Vec<f64> = match npy.try_data::<f64>() {
        Ok(reader) => reader
            .collect::<std::io::Result<Vec<f64>>>()
            .map_err(|e| Error::parse(path, None, e.to_string()))?,
        Err(npy) => match npy.try_data::<f32>() {
            Ok(reader) => reader
                .collect::<std::io::Result<Vec<f32>>>()
                .map_err(|e| Error::parse(path, None, e.to_string()))?
                .into_iter()
                .map(f64::from)
                .collect(),
            Err(npy) => {
                return Err(Error::parse(
                    path,
                    None,
                    format!(
                        "unsupported dtype {:?}: expected float64 or float32",
                        npy.dtype()
                    ),
                ));
            }
        },
    };
    let at = |t: usize, d: usize| {
        if fortran {
            flat[d * rows + t]
        } else {
            flat[t * dims + d]
        }
    };
    for t in 0..rows {
        for d in 0..dims {
            if !at(t, d).is_finite() {
                return Err(Error::parse(
                    path,
                    Some(t),
                    format!("non-finite value at row {t}, column {d} (0-based)"),
                ));
            }
        }
    }
    let data = Mat::from_fn(rows, dims, at);
    let columns = (0..dims).map(|d| format!("x{d}")).collect();
    Ok(Trajectory {
        name: path.display().to_string(),
        columns,
        data,
        dt: 1.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_with_time_column() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.csv");
        std::fs::write(&path, "t,x,y\n0,1,2\n0.5,3,4\n1.0,5,6\n").unwrap();
        let traj = read_trajectory(&path).unwrap();
        assert_eq!(traj.columns, vec!["x", "y"]);
        assert_eq!(traj.len(), 3);
        assert!((traj.dt - 0.5).abs() < 1e-12);
        assert_eq!(traj.data[(2, 1)], 6.0);
    }

    #[test]
    fn csv_errors_name_the_row() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.csv");
        std::fs::write(&path, "x,y\n1,2\n3,oops\n").unwrap();
        let message = read_trajectory(&path).unwrap_err().to_string();
        assert!(
            message.contains("row 3") && message.contains("oops"),
            "{message}"
        );
        std::fs::write(&path, "x,y\n1,2\n3,NaN\n").unwrap();
        assert!(
            read_trajectory(&path)
                .unwrap_err()
                .to_string()
                .contains("non-finite")
        );
        std::fs::write(&path, "x,y\n1,2\n").unwrap();
        assert!(
            read_trajectory(&path)
                .unwrap_err()
                .to_string()
                .contains("at least 2")
        );
        std::fs::write(&path, "t,x\n0,1\n1,2\n1,3\n").unwrap();
        assert!(
            read_trajectory(&path)
                .unwrap_err()
                .to_string()
                .contains("strictly increasing")
        );
    }
}
