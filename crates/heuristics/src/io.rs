//! Explicit cuts from a CSV file.

use crate::error::{Error, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// Reads explicit cuts from a CSV file with the header `file,index` (one cut a row; `index`
/// is the 0-based data row of the trajectory, as in the data sets' `segments.csv`). Returns,
/// per `file` value, its indices sorted and without duplicates.
///
/// # Errors
/// [`Error::Io`] when the file cannot be opened or is not a regular file, [`Error::Csv`] (with the line) for a missing
/// or wrong header, a row without two fields or an index that is not a non-negative integer.
pub fn read_cuts_csv(path: &Path) -> Result<BTreeMap<String, Vec<usize>>> {
    let io_error = |message: String| Error::Io {
        path: path.to_owned(),
        message,
    };
    // Only a regular file: opening a FIFO would block, a device would never end.
    let metadata = std::fs::metadata(path).map_err(|error| io_error(error.to_string()))?;
    if !metadata.is_file() {
        return Err(io_error(
            "not a regular file (a FIFO, device or folder); only regular files are read".into(),
        ));
    }
    if metadata.len() > MAX_CUTS_BYTES {
        return Err(io_error(format!(
            "{} bytes, more than the limit {MAX_CUTS_BYTES} for a cuts file",
            metadata.len()
        )));
    }
    let bytes = std::fs::read(path).map_err(|error| io_error(error.to_string()))?;
    parse_cuts_csv(&bytes, path)
}

/// The largest cuts file read: 1 GiB.
pub const MAX_CUTS_BYTES: u64 = 1 << 30;

/// Parses the bytes of a cuts file ([`read_cuts_csv`]); `path` names it in messages.
///
/// # Errors
/// [`Error::Csv`] (with the line) as for [`read_cuts_csv`].
pub fn parse_cuts_csv(bytes: &[u8], path: &Path) -> Result<BTreeMap<String, Vec<usize>>> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let csv_error = |line: u64, message: String| Error::Csv {
        path: path.to_owned(),
        line,
        message,
    };
    let headers = reader
        .headers()
        .map_err(|error| csv_error(1, error.to_string()))?
        .clone();
    if headers.len() < 2 || &headers[0] != "file" || &headers[1] != "index" {
        return Err(csv_error(
            1,
            format!(
                "expected the header `file,index`, found `{}`",
                headers.iter().collect::<Vec<_>>().join(",")
            ),
        ));
    }
    let mut cuts: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for record in reader.records() {
        let record = record.map_err(|error| {
            let line = error.position().map_or(0, |p| p.line());
            csv_error(line, error.to_string())
        })?;
        let line = record.position().map_or(0, |p| p.line());
        let index = record[1].parse::<usize>().map_err(|_| {
            csv_error(
                line,
                format!(
                    "index {:?} is not a non-negative integer (0-based row)",
                    &record[1]
                ),
            )
        })?;
        cuts.entry(record[0].to_owned()).or_default().push(index);
    }
    for indices in cuts.values_mut() {
        indices.sort_unstable();
        indices.dedup();
    }
    Ok(cuts)
}
