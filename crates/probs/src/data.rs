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
    /// [`Error::Parse`] naming the first column that does not exist or is named twice.
    pub fn select_columns(&self, names: &[String]) -> Result<Self> {
        let mut indices = Vec::with_capacity(names.len());
        for (i, name) in names.iter().enumerate() {
            if names[..i].contains(name) {
                return Err(Error::parse(
                    &self.name,
                    None,
                    format!("column `{name}` is selected twice"),
                ));
            }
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

/// Values of larger magnitude are refused: their squares (variances, distances) would
/// overflow to infinity.
pub const MAX_MAGNITUDE: f64 = 1e100;

/// The smallest sampling interval accepted (a time column's or `--dt`).
pub const MIN_DT: f64 = 1e-9;

/// The largest sampling interval accepted.
pub const MAX_DT: f64 = 1e9;

/// Checks a sampling interval given by the user (`what` names it in the message).
///
/// # Errors
/// [`Error::Config`] unless `MIN_DT ≤ dt ≤ MAX_DT`.
pub fn check_dt(dt: f64, what: &'static str) -> Result<f64> {
    if dt.is_finite() && (MIN_DT..=MAX_DT).contains(&dt) {
        Ok(dt)
    } else {
        Err(Error::config(
            what,
            format!("{dt:e}: the sampling interval must be between {MIN_DT:e} and {MAX_DT:e}"),
        ))
    }
}

/// Expands the inputs: files are kept as given, directories are replaced by their `.csv` and
/// `.npy` entries sorted by name (special files among them are kept, to be refused by name
/// when read). Returns the paths in order.
///
/// # Errors
/// [`Error::Io`] for a path that does not exist or a directory that cannot be listed,
/// [`Error::Parse`] for a directory without data files and for a file given twice (under
/// any name: the same file would count twice).
pub fn expand_inputs(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for input in inputs {
        let meta = std::fs::metadata(input).map_err(|e| Error::io(input, e))?;
        if meta.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(input)
                .map_err(|e| Error::io(input, e))?
                .filter_map(|entry| entry.ok().map(|e| e.path()))
                .filter(|p| {
                    !p.is_dir() && matches!(extension(p).as_deref(), Some("csv") | Some("npy"))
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
    let mut seen: std::collections::BTreeMap<PathBuf, &PathBuf> = Default::default();
    for file in &files {
        let key = file.canonicalize().unwrap_or_else(|_| file.clone());
        if let Some(first) = seen.insert(key, file) {
            return Err(Error::parse(
                file,
                None,
                format!(
                    "given twice (also as {}): each demonstration must be given once",
                    first.display()
                ),
            ));
        }
    }
    Ok(files)
}

fn extension(path: &Path) -> Option<String> {
    path.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
}

/// Reads one demonstration from a `.csv` or `.npy` file (by extension), with `dt = 1` for
/// data without a time column ([`read_trajectory_with`]).
///
/// # Errors
/// As [`read_trajectory_with`].
pub fn read_trajectory(path: &Path) -> Result<Trajectory> {
    read_trajectory_with(path, None)
}

/// Reads one demonstration from a `.csv` or `.npy` file (by extension). `dt` is the sampling
/// interval of data without a time column (`.npy` files, CSV files without `t`/`time`;
/// default 1); a CSV time column must agree with it within 1 %.
///
/// # Errors
/// [`Error::NotRegularFile`] for a FIFO, device or directory, [`Error::Io`] when the file
/// cannot be read, [`Error::TooLarge`] for a file beyond [`crate::io::MAX_INPUT_BYTES`], and
/// [`Error::Parse`] naming the line and column when it is malformed (see [`parse_csv`],
/// [`parse_npy`]).
pub fn read_trajectory_with(path: &Path, dt: Option<f64>) -> Result<Trajectory> {
    read_trajectory_columns(path, dt, None)
}

/// [`read_trajectory_with`] keeping only the CSV columns named in `keep` (and the time
/// column): the others are not parsed, so a text column (a label, a frame id) beside the
/// motion does no harm. The columns kept stay in the file's order, and a name of `keep` the
/// file lacks is left to [`Trajectory::select_columns`] to report. `.npy` files are read
/// whole.
///
/// # Errors
/// As [`read_trajectory_with`].
pub fn read_trajectory_columns(
    path: &Path,
    dt: Option<f64>,
    keep: Option<&[String]>,
) -> Result<Trajectory> {
    let kind = extension(path);
    if !matches!(kind.as_deref(), Some("npy") | Some("csv")) {
        return Err(Error::parse(
            path,
            None,
            "unknown file type: expected .csv or .npy",
        ));
    }
    let bytes = crate::io::read_regular_file(path, crate::io::MAX_INPUT_BYTES)?;
    match kind.as_deref() {
        Some("npy") => parse_npy(&bytes, path, dt),
        _ => parse_csv_columns(&bytes, path, dt, keep),
    }
}

/// Parses the bytes of a CSV demonstration; `path` names it in messages and becomes its name.
///
/// One header row of distinct, non-empty column names (a first row of numbers is refused as a
/// missing header); every column is a dimension except one named `t` or `time` (any case),
/// which must be strictly increasing and uniform within 1 % and gives `dt`. Values must be
/// finite numbers of magnitude at most [`MAX_MAGNITUDE`]; at least two rows.
///
/// # Errors
/// [`Error::Parse`] naming the line (1-based, header = 1) and the column.
pub fn parse_csv(bytes: &[u8], path: &Path, dt: Option<f64>) -> Result<Trajectory> {
    parse_csv_columns(bytes, path, dt, None)
}

/// [`parse_csv`] of the columns `keep` (all when `None`) and the time column only
/// ([`read_trajectory_columns`]).
fn parse_csv_columns(
    bytes: &[u8],
    path: &Path,
    dt: Option<f64>,
    keep: Option<&[String]>,
) -> Result<Trajectory> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1;
        Error::parse(path, Some(line), "not UTF-8 text")
    })?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| Error::parse(path, Some(1), csv_message(&e)))?
        .iter()
        .map(str::to_string)
        .collect();
    if header.is_empty() || header.iter().all(|h| h.is_empty()) {
        return Err(Error::parse(path, Some(1), "empty header row"));
    }
    if header.iter().all(|h| h.parse::<f64>().is_ok()) {
        return Err(Error::parse(
            path,
            Some(1),
            format!(
                "the first row `{}` holds numbers, not column names: the file needs a header row",
                abbreviate(&header.join(","), 60)
            ),
        ));
    }
    for (i, name) in header.iter().enumerate() {
        if name.is_empty() {
            return Err(Error::parse(
                path,
                Some(1),
                format!("column {} has an empty name", i + 1),
            ));
        }
        if let Some(j) = header[..i].iter().position(|h| h == name) {
            return Err(Error::parse(
                path,
                Some(1),
                format!(
                    "column name `{}` appears twice (columns {} and {})",
                    abbreviate(name, 40),
                    j + 1,
                    i + 1
                ),
            ));
        }
    }
    let is_time = |h: &String| h.eq_ignore_ascii_case("t") || h.eq_ignore_ascii_case("time");
    let time_columns: Vec<usize> = (0..header.len()).filter(|&i| is_time(&header[i])).collect();
    if time_columns.len() > 1 {
        return Err(Error::parse(
            path,
            Some(1),
            format!(
                "two time columns, `{}` and `{}`: keep one",
                header[time_columns[0]], header[time_columns[1]]
            ),
        ));
    }
    let time_column = time_columns.first().copied();
    let kept = |i: usize| keep.is_none_or(|names| names.contains(&header[i]));
    let columns: Vec<String> = header
        .iter()
        .enumerate()
        .filter(|&(i, _)| Some(i) != time_column && kept(i))
        .map(|(_, h)| h.clone())
        .collect();
    if columns.is_empty() {
        let message = match keep {
            Some(names) => format!(
                "none of the columns selected ({}) is in the file (columns: {})",
                names.join(", "),
                header.join(", ")
            ),
            None => "no data column besides the time column".to_string(),
        };
        return Err(Error::parse(path, Some(1), message));
    }
    // Some of the selection is in the file: a name it lacks is named with the file's own data
    // columns (not only those found of the selection).
    if let Some(missing) = keep.and_then(|names| names.iter().find(|n| !header.contains(n))) {
        let data_columns: Vec<&str> = header
            .iter()
            .enumerate()
            .filter(|&(i, _)| Some(i) != time_column)
            .map(|(_, h)| h.as_str())
            .collect();
        return Err(Error::parse(
            path,
            Some(1),
            format!(
                "no column named `{missing}` (columns: {})",
                data_columns.join(", ")
            ),
        ));
    }
    let mut values = Vec::new();
    let mut times = Vec::new();
    let mut lines = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map(|p| p.line() as usize);
            Error::parse(path, line, csv_message(&e))
        })?;
        let line = record.position().map_or(0, |p| p.line() as usize);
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
            if Some(i) != time_column && !kept(i) {
                continue;
            }
            let value: f64 = field.parse().map_err(|_| {
                Error::parse(
                    path,
                    Some(line),
                    format!(
                        "column `{}`: `{}` is not a number (every column read must be \
                         numeric: --columns reads only those it names)",
                        header[i],
                        abbreviate(field, 40)
                    ),
                )
            })?;
            if !value.is_finite() {
                return Err(Error::parse(
                    path,
                    Some(line),
                    format!("column `{}`: non-finite value {field}", header[i]),
                ));
            }
            if value.abs() > MAX_MAGNITUDE {
                return Err(Error::parse(
                    path,
                    Some(line),
                    format!(
                        "column `{}`: {value:e} is beyond ±{MAX_MAGNITUDE:e} (rescale the data)",
                        header[i]
                    ),
                ));
            }
            if Some(i) == time_column {
                times.push(value);
            } else {
                values.push(value);
            }
        }
        lines.push(line);
    }
    let rows = values.len() / columns.len();
    if rows < 2 {
        return Err(Error::parse(
            path,
            None,
            format!(
                "{rows} data rows: a demonstration needs at least 2 (3 for a heuristic to find candidate cuts in it)"
            ),
        ));
    }
    let dt = match (time_column, dt) {
        (Some(_), given) => {
            let found = sampling_interval(&times)
                .map_err(|(row, message)| Error::parse(path, Some(lines[row]), message))?;
            if let Some(given) = given
                && (found - given).abs() > 0.01 * given
            {
                return Err(Error::parse(
                    path,
                    None,
                    format!("the time column's step {found} differs from --dt {given}"),
                ));
            }
            found
        }
        (None, given) => given.unwrap_or(1.0),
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

/// The csv crate's message without its own position (ours names the line).
fn csv_message(error: &csv::Error) -> String {
    match error.kind() {
        csv::ErrorKind::Utf8 { .. } => "not UTF-8 text".into(),
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => format!("{len} fields, but the header has {expected_len}"),
        _ => error.to_string(),
    }
}

/// At most `limit` characters of `text`, with `…` when cut.
fn abbreviate(text: &str, limit: usize) -> String {
    let one_line: String = text
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect();
    if one_line.chars().count() <= limit {
        one_line
    } else {
        format!("{}…", one_line.chars().take(limit).collect::<String>())
    }
}

/// The sampling interval of a time column: strictly increasing, uniform within 1 %, and
/// between [`MIN_DT`] and [`MAX_DT`]. On failure returns the 0-based data row and a message.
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
    if !(MIN_DT..=MAX_DT).contains(&dt) {
        return Err((
            1,
            format!(
                "time column step {dt:e}: the sampling interval must be between {MIN_DT:e} and {MAX_DT:e}"
            ),
        ));
    }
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

/// The element types a `.npy` demonstration may hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Element {
    Float,
    Int,
    Uint,
}

/// What a `.npy` header says.
#[derive(Debug)]
struct NpyHeader {
    element: Element,
    size: usize,
    little_endian: bool,
    fortran: bool,
    shape: Vec<u64>,
}

/// Parses the bytes of a `.npy` demonstration (format versions 1–3); `path` names it in
/// messages and becomes its name. A 2-D array, rows are time, C or Fortran order, of
/// `float64`/`float32` or of integers (`int8`–`int64`, `uint8`–`uint64`, converted to `f64`;
/// beyond 2⁵³ the nearest `f64`). The shape is checked against the bytes present before
/// anything is allocated; missing and trailing bytes are errors. `dt` is the sampling interval
/// (default 1).
///
/// # Errors
/// [`Error::Parse`] saying what is wrong (magic, header, dtype, shape, length), naming the row
/// and column of a non-finite or too large value.
pub fn parse_npy(bytes: &[u8], path: &Path, dt: Option<f64>) -> Result<Trajectory> {
    let bad = |message: String| Error::parse(path, None, message);
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad("not a .npy file (no \\x93NUMPY magic)".into()));
    }
    let (length_bytes, header_length) = match bytes[6] {
        1 => (2, u16::from_le_bytes([bytes[8], bytes[9]]) as usize),
        2 | 3 if bytes.len() >= 12 => (
            4,
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
        ),
        version => {
            return Err(bad(format!(
                ".npy format version {version}.{} is not supported (1, 2 or 3)",
                bytes[7]
            )));
        }
    };
    let data_offset = 8 + length_bytes + header_length;
    if data_offset > bytes.len() {
        return Err(bad(format!(
            "truncated .npy header: it declares {header_length} bytes, the file has {} after the preamble",
            bytes.len() - 8 - length_bytes
        )));
    }
    let header = String::from_utf8_lossy(&bytes[8 + length_bytes..data_offset]);
    let header = parse_npy_header(&header).map_err(|reason| {
        bad(format!(
            "malformed .npy header `{}`: {reason}",
            abbreviate(header.trim(), 80)
        ))
    })?;
    if header.shape.len() != 2 {
        return Err(bad(format!(
            "expected a 2-D array (time × dimensions), got shape {:?}",
            header.shape
        )));
    }
    let (rows, dims) = (header.shape[0], header.shape[1]);
    if rows < 2 || dims == 0 {
        return Err(bad(format!(
            "shape ({rows}, {dims}): need at least 2 rows and 1 column"
        )));
    }
    let data = &bytes[data_offset..];
    let needed = rows
        .checked_mul(dims)
        .and_then(|n| n.checked_mul(header.size as u64));
    match needed {
        Some(needed) if needed == data.len() as u64 => {}
        Some(needed) if needed > data.len() as u64 => {
            return Err(bad(format!(
                "truncated: shape ({rows}, {dims}) needs {needed} bytes of data, the file holds {}",
                data.len()
            )));
        }
        Some(needed) => {
            return Err(bad(format!(
                "{} trailing bytes after the data of shape ({rows}, {dims})",
                data.len() as u64 - needed
            )));
        }
        None => {
            return Err(bad(format!(
                "shape ({rows}, {dims}) is larger than any file: the file holds {} bytes of data",
                data.len()
            )));
        }
    }
    // The shape fits in the bytes present, so these are sizes of memory we already hold.
    let (rows, dims) = (rows as usize, dims as usize);
    let value = |index: usize| -> f64 {
        let chunk = &data[index * header.size..(index + 1) * header.size];
        let mut buffer = [0u8; 8];
        if header.little_endian {
            buffer[..header.size].copy_from_slice(chunk);
        } else {
            for (b, c) in buffer[..header.size].iter_mut().zip(chunk.iter().rev()) {
                *b = *c;
            }
        }
        let raw = u64::from_le_bytes(buffer);
        match (header.element, header.size) {
            (Element::Float, 4) => f64::from(f32::from_bits(raw as u32)),
            (Element::Float, _) => f64::from_bits(raw),
            (Element::Uint, _) => raw as f64,
            (Element::Int, size) => {
                // Sign-extend from `size` bytes.
                let shift = 64 - 8 * size as u32;
                (((raw << shift) as i64) >> shift) as f64
            }
        }
    };
    let index = |t: usize, d: usize| {
        if header.fortran {
            d * rows + t
        } else {
            t * dims + d
        }
    };
    let mut values = Vec::with_capacity(rows * dims);
    for t in 0..rows {
        for d in 0..dims {
            let v = value(index(t, d));
            if !v.is_finite() || v.abs() > MAX_MAGNITUDE {
                return Err(bad(format!(
                    "row {t}, column {d} (0-based): {v:e} is not a finite value within ±{MAX_MAGNITUDE:e}"
                )));
            }
            values.push(v);
        }
    }
    let data = Mat::from_fn(rows, dims, |t, d| values[t * dims + d]);
    let columns = (0..dims).map(|d| format!("x{d}")).collect();
    Ok(Trajectory {
        name: path.display().to_string(),
        columns,
        data,
        dt: dt.unwrap_or(1.0),
    })
}

/// Parses the Python dict literal of a `.npy` header: `descr`, `fortran_order`, `shape`.
fn parse_npy_header(text: &str) -> std::result::Result<NpyHeader, String> {
    let body = text.trim_end_matches(['\n', ' ', '\0']).trim();
    let body = body
        .strip_prefix('{')
        .and_then(|b| b.strip_suffix('}'))
        .ok_or("not a {…} dictionary")?;
    let mut cursor = body.trim_start();
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    while !cursor.is_empty() {
        let (key, rest) = python_string(cursor).ok_or("expected a quoted key")?;
        let rest = rest
            .trim_start()
            .strip_prefix(':')
            .ok_or_else(|| format!("expected `:` after '{key}'"))?
            .trim_start();
        cursor = match key.as_str() {
            "descr" => {
                let (value, rest) = python_string(rest).ok_or(
                    "descr is not a quoted type string (structured dtypes are not supported)",
                )?;
                descr = Some(value);
                rest
            }
            "fortran_order" => {
                let (value, rest) = if let Some(rest) = rest.strip_prefix("True") {
                    (true, rest)
                } else if let Some(rest) = rest.strip_prefix("False") {
                    (false, rest)
                } else {
                    return Err("fortran_order is not True or False".into());
                };
                fortran = Some(value);
                rest
            }
            "shape" => {
                let inner = rest.strip_prefix('(').ok_or("shape is not a tuple")?;
                let close = inner.find(')').ok_or("shape tuple is not closed")?;
                let mut dims = Vec::new();
                for part in inner[..close].split(',') {
                    let part = part.trim();
                    if part.is_empty() {
                        continue;
                    }
                    let n = part.trim_end_matches('L').parse::<u64>().map_err(|_| {
                        format!("shape entry `{}` is not a size", abbreviate(part, 24))
                    })?;
                    dims.push(n);
                }
                shape = Some(dims);
                &inner[close + 1..]
            }
            other => return Err(format!("unknown key '{}'", abbreviate(other, 24))),
        };
        cursor = cursor.trim_start();
        match cursor.strip_prefix(',') {
            Some(rest) => cursor = rest.trim_start(),
            None if cursor.is_empty() => {}
            None => return Err(format!("unexpected `{}`", abbreviate(cursor, 24))),
        }
    }
    let descr = descr.ok_or("no descr")?;
    let fortran = fortran.ok_or("no fortran_order")?;
    let shape = shape.ok_or("no shape")?;
    let unsupported = || {
        format!(
            "dtype '{}' is not supported: expected float64, float32 or an integer type",
            abbreviate(&descr, 16)
        )
    };
    let mut chars = descr.chars();
    let little_endian = match chars.next() {
        Some('<') | Some('|') => true,
        Some('=') => cfg!(target_endian = "little"),
        Some('>') => false,
        _ => return Err(unsupported()),
    };
    let element = match chars.next() {
        Some('f') => Element::Float,
        Some('i') => Element::Int,
        Some('u') => Element::Uint,
        _ => return Err(unsupported()),
    };
    let size: usize = chars.as_str().parse().map_err(|_| unsupported())?;
    let valid = match element {
        Element::Float => matches!(size, 4 | 8),
        Element::Int | Element::Uint => matches!(size, 1 | 2 | 4 | 8),
    };
    if !valid {
        return Err(unsupported());
    }
    Ok(NpyHeader {
        element,
        size,
        little_endian,
        fortran,
        shape,
    })
}

/// A Python string literal (`'…'` or `"…"`, no escapes) at the start of `text`, and the rest.
fn python_string(text: &str) -> Option<(String, &str)> {
    let quote = text.chars().next().filter(|c| *c == '\'' || *c == '"')?;
    let rest = &text[1..];
    let end = rest.find(quote)?;
    Some((rest[..end].to_string(), &rest[end + 1..]))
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

    /// Columns left out are not parsed: a text column beside the motion is read past when the
    /// motion's columns are named, and still refused (by line and column) when it is read.
    #[test]
    fn only_the_selected_columns_are_parsed() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("labelled.csv");
        std::fs::write(
            &path,
            "time,label,x,y\n0,pen,1,2\n0.1,up,3,4\n0.2,pen,5,6\n",
        )
        .unwrap();
        let message = read_trajectory(&path).unwrap_err().to_string();
        assert!(
            message.contains("line 2") && message.contains("`label`") && message.contains("pen"),
            "{message}"
        );
        let names = ["y".to_string(), "x".to_string()];
        let read = read_trajectory_columns(&path, None, Some(&names)).unwrap();
        assert_eq!(read.columns, vec!["x", "y"], "the file's order");
        assert!((read.dt - 0.1).abs() < 1e-12);
        assert_eq!(read.data[(2, 0)], 5.0);
        assert_eq!(read.data[(1, 1)], 4.0);
        let ordered = read.select_columns(&names).unwrap();
        assert_eq!(ordered.data[(2, 0)], 6.0);
        let missing = ["z".to_string()];
        let message = read_trajectory_columns(&path, None, Some(&missing))
            .unwrap_err()
            .to_string();
        assert!(
            message.contains("none of the columns selected (z)") && message.contains("label"),
            "{message}"
        );
        // One of two names missing: named, with all of the file's data columns.
        for selection in [["x", "z"], ["z", "y"]] {
            let names = selection.map(String::from);
            let message = read_trajectory_columns(&path, None, Some(&names))
                .unwrap_err()
                .to_string();
            assert!(
                message.contains("no column named `z` (columns: label, x, y)"),
                "{message}"
            );
        }
    }

    #[test]
    fn csv_errors_name_the_row() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.csv");
        std::fs::write(&path, "x,y\n1,2\n3,oops\n").unwrap();
        let message = read_trajectory(&path).unwrap_err().to_string();
        assert!(
            message.contains("line 3") && message.contains("oops"),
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
