//! Loaders for the real data sets in `shared/datasets` (each folder's `SOURCE.md` documents
//! origin, licence and channels).
//!
//! Every loader takes either the data set's own folder (e.g. `.../datasets/mocap6`) or the
//! `datasets` root that contains it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use faer::Mat;
use probs::Trajectory;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use crate::{Demonstration, Error, Result, Task};

/// A CSV file read into memory: header and string records.
struct Table {
    path: PathBuf,
    header: Vec<String>,
    records: Vec<csv::StringRecord>,
}

impl Table {
    fn read(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .from_reader(file);
        let csv_error = |source| Error::Csv {
            path: path.to_path_buf(),
            source,
        };
        let header = reader
            .headers()
            .map_err(csv_error)?
            .iter()
            .map(|name| name.trim().to_string())
            .collect();
        let records = reader
            .records()
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(csv_error)?;
        Ok(Self {
            path: path.to_path_buf(),
            header,
            records,
        })
    }

    fn column(&self, name: &str) -> Result<usize> {
        self.header
            .iter()
            .position(|column| column == name)
            .ok_or_else(|| Error::MissingColumn {
                path: self.path.clone(),
                column: name.to_string(),
            })
    }

    fn text(&self, row: usize, column: usize) -> &str {
        self.records[row].get(column).unwrap_or("").trim()
    }

    fn parse<T: std::str::FromStr>(&self, row: usize, column: usize) -> Result<T> {
        let value = self.text(row, column);
        value.parse().map_err(|_| Error::Parse {
            path: self.path.clone(),
            row,
            column: self.header[column].clone(),
            value: value.to_string(),
        })
    }

    fn number(&self, row: usize, column: usize) -> Result<f64> {
        let value: f64 = self.parse(row, column)?;
        if value.is_finite() {
            Ok(value)
        } else {
            Err(Error::NonFinite {
                path: self.path.clone(),
                row,
                column: self.header[column].clone(),
            })
        }
    }

    /// The named columns as a `rows × columns` matrix (checked finite).
    fn matrix(&self, columns: &[usize]) -> Result<Mat<f64>> {
        let mut values = Vec::with_capacity(self.records.len() * columns.len());
        for row in 0..self.records.len() {
            for &column in columns {
                values.push(self.number(row, column)?);
            }
        }
        let width = columns.len();
        Ok(Mat::from_fn(self.records.len(), width, |i, j| {
            values[i * width + j]
        }))
    }

    fn require_rows(&self, needed: usize) -> Result<()> {
        if self.records.len() < needed {
            return Err(Error::TooShort {
                path: self.path.clone(),
                rows: self.records.len(),
                needed,
            });
        }
        Ok(())
    }

    fn inconsistent(&self, message: String) -> Error {
        Error::Inconsistent {
            path: self.path.clone(),
            message,
        }
    }
}

/// `dir` itself if it is the data set's folder, `dir/folder` if `dir` is the datasets root.
fn resolve(dir: &Path, folder: &str) -> PathBuf {
    let nested = dir.join(folder);
    if nested.join("manifest.csv").is_file() {
        nested
    } else {
        dir.to_path_buf()
    }
}

/// Sampling interval from a time column: `(t_last - t_first) / (T - 1)`.
fn sampling_interval(table: &Table, time_column: usize) -> Result<f64> {
    let rows = table.records.len();
    table.require_rows(2)?;
    let first = table.number(0, time_column)?;
    let last = table.number(rows - 1, time_column)?;
    let dt = (last - first) / (rows - 1) as f64;
    if dt > 0.0 {
        Ok(dt)
    } else {
        Err(table.inconsistent(format!("time column does not increase ({first} .. {last})")))
    }
}

/// One labelled letter of the UCI Character Trajectories data set.
#[derive(Clone, Debug)]
pub struct Letter {
    /// The letter (`a`, `b`, ..., `z`; 20 letters occur).
    pub label: char,
    /// File name relative to the data set folder (`samples/train_NNNN.csv`).
    pub file: String,
    /// Pen positions, `T × 2` (x, y): the running sum of the stored velocities `dx`, `dy`
    /// (`x[k] = dx[0] + … + dx[k]`), in the data set's normalised units, 200 Hz.
    pub xy: Mat<f64>,
}

/// Sampling interval of the Character Trajectories data (200 Hz).
pub const CHARACTER_TRAJECTORIES_DT: f64 = 0.005;

/// The labelled letters (`train_*.csv`, 1429 of them) of UCI Character Trajectories, in
/// manifest order. Positions are the cumulative sum of `dx`, `dy`; the stored CSVs hold only the
/// non-zero (active) part of each sample, so there is no padding to drop (the manifest's
/// `active_length` is checked against the file).
///
/// `dir` is `shared/datasets/character_trajectories` or `shared/datasets`.
pub fn character_trajectories(dir: &Path) -> Result<Vec<Letter>> {
    let dir = resolve(dir, "character_trajectories");
    let manifest = Table::read(&dir.join("manifest.csv"))?;
    let file_column = manifest.column("file")?;
    let split_column = manifest.column("split")?;
    let label_column = manifest.column("label")?;
    let length_column = manifest.column("active_length")?;
    let mut letters = Vec::new();
    for row in 0..manifest.records.len() {
        if manifest.text(row, split_column) != "train" {
            continue;
        }
        let label_text = manifest.text(row, label_column);
        let mut chars = label_text.chars();
        let label = match (chars.next(), chars.next()) {
            (Some(label), None) if label.is_ascii_lowercase() => label,
            _ => {
                return Err(Error::Parse {
                    path: manifest.path.clone(),
                    row,
                    column: "label".into(),
                    value: label_text.into(),
                });
            }
        };
        let file = manifest.text(row, file_column).to_string();
        let expected_length: usize = manifest.parse(row, length_column)?;
        let table = Table::read(&dir.join(&file))?;
        table.require_rows(2)?;
        if table.records.len() != expected_length {
            return Err(table.inconsistent(format!(
                "{} rows, manifest says active_length {expected_length}",
                table.records.len()
            )));
        }
        let velocity = table.matrix(&[table.column("dx")?, table.column("dy")?])?;
        let mut xy = Mat::<f64>::zeros(velocity.nrows(), 2);
        let (mut x, mut y) = (0.0, 0.0);
        for t in 0..velocity.nrows() {
            x += velocity[(t, 0)];
            y += velocity[(t, 1)];
            xy[(t, 0)] = x;
            xy[(t, 1)] = y;
        }
        letters.push(Letter { label, file, xy });
    }
    Ok(letters)
}

/// [`real_letter_words_with`] with a connecting stroke of 6 samples (30 ms) between letters.
pub fn real_letter_words(dir: &Path, seed: u64) -> Result<Task> {
    real_letter_words_with(dir, seed, 6)
}

/// The 27 three-letter words over `a`, `u`, `y` (in the order `aaa`, `aau`, …, `yyy`) composed
/// from real labelled letters of UCI Character Trajectories: for every word and letter a
/// letter of that class is drawn at random (seeded; no letter is used twice within the task
/// while unused ones remain), and the letters are joined into ONE continuous pen path at
/// 200 Hz.
///
/// Joining: each letter is translated so that it continues where the previous one ended. The
/// pen is usually still moving at the end of a recorded letter, so between two letters a
/// smooth connecting stroke of `connect_samples` samples is inserted: a cubic Hermite curve
/// from the last sample of one letter (with its end velocity) to the first sample of the next
/// (with its start velocity), spanning `connect_samples + 1` sampling intervals. With
/// `connect_samples = 0` the next letter starts one step after the previous end, displaced by
/// the mean of the two velocities. The connecting stroke belongs to the preceding letter (its
/// exit tail); the true cut is the first sample of the next letter. Labels: 0 = `a`, 1 = `u`,
/// 2 = `y`.
pub fn real_letter_words_with(dir: &Path, seed: u64, connect_samples: usize) -> Result<Task> {
    let folder = resolve(dir, "character_trajectories");
    let letters = character_trajectories(&folder)?;
    let alphabet = ['a', 'u', 'y'];
    let pools: Vec<Vec<&Letter>> = alphabet
        .iter()
        .map(|&label| letters.iter().filter(|l| l.label == label).collect())
        .collect();
    for (pool, label) in pools.iter().zip(alphabet) {
        if pool.is_empty() {
            return Err(Error::Inconsistent {
                path: folder.join("manifest.csv"),
                message: format!("no labelled letter `{label}`"),
            });
        }
    }
    let mut rng = StdRng::seed_from_u64(seed);
    // Draw without replacement from each pool (refilled when exhausted).
    let mut remaining: Vec<Vec<usize>> = pools.iter().map(|p| (0..p.len()).collect()).collect();
    let mut draw = |class: usize, rng: &mut StdRng| -> usize {
        if remaining[class].is_empty() {
            remaining[class] = (0..pools[class].len()).collect();
        }
        let position = rng.random_range(0..remaining[class].len());
        remaining[class].swap_remove(position)
    };
    let mut demonstrations = Vec::with_capacity(27);
    for word in all_words() {
        let chosen: Vec<&Letter> = word
            .iter()
            .map(|&class| {
                let index = draw(class, &mut rng);
                pools[class][index]
            })
            .collect();
        let (data, cuts) = join_letters(&chosen, connect_samples);
        let name: String = word.iter().map(|&class| alphabet[class]).collect();
        demonstrations.push(Demonstration {
            trajectory: Trajectory {
                name,
                columns: vec!["x".into(), "y".into()],
                data,
                dt: CHARACTER_TRAJECTORIES_DT,
            },
            true_cuts: Some(cuts),
            true_cut_windows: None,
            segment_labels: Some(word.to_vec()),
            candidate_cuts: None,
        });
    }
    Ok(Task {
        name: "real_letter_words".into(),
        demonstrations,
        label_names: alphabet.iter().map(|c| c.to_string()).collect(),
    })
}

/// The 27 words over {0, 1, 2} in lexicographic order.
pub(crate) fn all_words() -> Vec<[usize; 3]> {
    let mut words = Vec::with_capacity(27);
    for first in 0..3 {
        for second in 0..3 {
            for third in 0..3 {
                words.push([first, second, third]);
            }
        }
    }
    words
}

/// Concatenate letters into one pen path; returns the path and the index of each letter's
/// first sample (except the first letter's).
fn join_letters(letters: &[&Letter], connect_samples: usize) -> (Mat<f64>, Vec<usize>) {
    let mut points: Vec<[f64; 2]> = Vec::new();
    let mut cuts = Vec::new();
    for (index, letter) in letters.iter().enumerate() {
        let xy = &letter.xy;
        let rows = xy.nrows();
        let row = |t: usize| [xy[(t, 0)], xy[(t, 1)]];
        let start_velocity = {
            let (a, b) = (row(0), row(1));
            [b[0] - a[0], b[1] - a[1]]
        };
        let offset = if index == 0 {
            [0.0, 0.0]
        } else {
            let previous_end = *points.last().expect("previous letter has samples");
            let end_velocity = {
                let n = points.len();
                let (a, b) = (points[n - 2], points[n - 1]);
                [b[0] - a[0], b[1] - a[1]]
            };
            let steps = (connect_samples + 1) as f64;
            let target = [
                previous_end[0] + steps * 0.5 * (end_velocity[0] + start_velocity[0]),
                previous_end[1] + steps * 0.5 * (end_velocity[1] + start_velocity[1]),
            ];
            for k in 1..=connect_samples {
                let s = k as f64 / steps;
                let (h00, h10, h01, h11) = (
                    2.0 * s * s * s - 3.0 * s * s + 1.0,
                    s * s * s - 2.0 * s * s + s,
                    -2.0 * s * s * s + 3.0 * s * s,
                    s * s * s - s * s,
                );
                let point = [0, 1].map(|d| {
                    h00 * previous_end[d]
                        + h10 * steps * end_velocity[d]
                        + h01 * target[d]
                        + h11 * steps * start_velocity[d]
                });
                points.push(point);
            }
            cuts.push(points.len());
            let first = row(0);
            [target[0] - first[0], target[1] - first[1]]
        };
        for t in 0..rows {
            let p = row(t);
            points.push([p[0] + offset[0], p[1] + offset[1]]);
        }
    }
    let data = Mat::from_fn(points.len(), 2, |i, j| points[i][j]);
    (data, cuts)
}

/// Labels of the CMU mocap6 actions, from `actions.csv` (`action_id` 1-based).
fn mocap_actions(dir: &Path) -> Result<Vec<String>> {
    let table = Table::read(&dir.join("actions.csv"))?;
    let id_column = table.column("action_id")?;
    let name_column = table.column("action")?;
    let mut names = vec![String::new(); table.records.len()];
    for row in 0..table.records.len() {
        let id: usize = table.parse(row, id_column)?;
        if id == 0 || id > names.len() || !names[id - 1].is_empty() {
            return Err(table.inconsistent(format!(
                "action ids must be 1..={} once each, found {id}",
                names.len()
            )));
        }
        names[id - 1] = table.text(row, name_column).to_string();
    }
    Ok(names)
}

fn mocap(dir: &Path, rate_hz: u32, task_name: &str) -> Result<Task> {
    let dir = resolve(dir, "mocap6");
    let label_names = mocap_actions(&dir)?;
    let manifest = Table::read(&dir.join("manifest.csv"))?;
    let segments = Table::read(&dir.join("segments.csv"))?;
    let seg_file = segments.column("file")?;
    let seg_start = segments.column("start_index")?;
    let seg_end = segments.column("end_index")?;
    let seg_action = segments.column("action_id")?;
    let mut by_file: HashMap<String, Vec<(usize, usize, usize)>> = HashMap::new();
    for row in 0..segments.records.len() {
        let start: usize = segments.parse(row, seg_start)?;
        let end: usize = segments.parse(row, seg_end)?;
        let action: usize = segments.parse(row, seg_action)?;
        if action == 0 || action > label_names.len() {
            return Err(segments.inconsistent(format!("row {row}: unknown action_id {action}")));
        }
        by_file
            .entry(segments.text(row, seg_file).to_string())
            .or_default()
            .push((start, end, action - 1));
    }
    let file_column = manifest.column("file")?;
    let rate_column = manifest.column("rate_hz")?;
    let frames_column = manifest.column("n_frames")?;
    let sequence_column = manifest.column("sequence")?;
    let mut demonstrations = Vec::new();
    for row in 0..manifest.records.len() {
        let rate: u32 = manifest.parse(row, rate_column)?;
        if rate != rate_hz {
            continue;
        }
        let file = manifest.text(row, file_column).to_string();
        let frames: usize = manifest.parse(row, frames_column)?;
        let table = Table::read(&dir.join(&file))?;
        if table.records.len() != frames {
            return Err(table.inconsistent(format!(
                "{} rows, manifest says {frames}",
                table.records.len()
            )));
        }
        let time = table.column("t")?;
        let dt = sampling_interval(&table, time)?;
        let data_columns: Vec<usize> = (0..table.header.len()).filter(|&c| c != time).collect();
        let data = table.matrix(&data_columns)?;
        let mut runs = by_file.remove(&file).unwrap_or_default();
        runs.sort_unstable();
        let (true_cuts, segment_labels) = if runs.is_empty() {
            (None, None)
        } else {
            let mut expected_start = 0;
            for &(start, end, _) in &runs {
                if start != expected_start || end <= start {
                    return Err(segments.inconsistent(format!(
                        "segments of {file} do not tile 0..{frames} (segment {start}..{end})"
                    )));
                }
                expected_start = end;
            }
            if expected_start != frames {
                return Err(segments.inconsistent(format!(
                    "segments of {file} end at {expected_start}, the file has {frames} rows"
                )));
            }
            (
                Some(runs.iter().skip(1).map(|&(start, _, _)| start).collect()),
                Some(runs.iter().map(|&(_, _, label)| label).collect()),
            )
        };
        demonstrations.push(Demonstration {
            trajectory: Trajectory {
                name: manifest.text(row, sequence_column).to_string(),
                columns: data_columns
                    .iter()
                    .map(|&c| table.header[c].clone())
                    .collect(),
                data,
                dt,
            },
            true_cuts,
            true_cut_windows: None,
            segment_labels,
            candidate_cuts: None,
        });
    }
    if demonstrations.is_empty() {
        return Err(manifest.inconsistent(format!("no sequence at {rate_hz} Hz")));
    }
    Ok(Task {
        name: task_name.into(),
        demonstrations,
        label_names,
    })
}

/// CMU mocap6 at 10 fps: 6 exercise routines, 12 channels (`fps10/*.csv`, the BP-AR-HMM
/// papers' data), `dt = 0.1 s`, with true cuts and action labels from `segments.csv`
/// (row indices, exclusive end; labels are `action_id − 1` into the 12 names of
/// `actions.csv`).
pub fn mocap6(dir: &Path) -> Result<Task> {
    mocap(dir, 10, "mocap6")
}

/// CMU mocap6 at 120 Hz: 5 routines (14_06 is missing), all 62 degrees of freedom, raw values
/// (`fps120/*.csv`), with the same ground truth as [`mocap6`] at frame resolution.
pub fn mocap6_120hz(dir: &Path) -> Result<Task> {
    mocap(dir, 120, "mocap6_120hz")
}

/// Load every file listed in a manifest as a 2-D demonstration with the given columns.
fn manifest_demos(
    dir: &Path,
    columns: &[&str],
    mut label_of: impl FnMut(&Table, usize) -> Result<Option<usize>>,
) -> Result<Vec<Demonstration>> {
    let manifest = Table::read(&dir.join("manifest.csv"))?;
    let file_column = manifest.column("file")?;
    let samples_column = manifest.column("n_samples")?;
    let mut demonstrations = Vec::with_capacity(manifest.records.len());
    for row in 0..manifest.records.len() {
        let file = manifest.text(row, file_column).to_string();
        let samples: usize = manifest.parse(row, samples_column)?;
        let table = Table::read(&dir.join(&file))?;
        if table.records.len() != samples {
            return Err(table.inconsistent(format!(
                "{} rows, manifest says {samples}",
                table.records.len()
            )));
        }
        let dt = sampling_interval(&table, table.column("t")?)?;
        let indices = columns
            .iter()
            .map(|name| table.column(name))
            .collect::<Result<Vec<_>>>()?;
        let data = table.matrix(&indices)?;
        let label = label_of(&manifest, row)?;
        let name = Path::new(&file)
            .file_stem()
            .map(|stem| stem.to_string_lossy().into_owned())
            .unwrap_or(file.clone());
        demonstrations.push(Demonstration {
            trajectory: Trajectory {
                name,
                columns: columns.iter().map(|c| c.to_string()).collect(),
                data,
                dt,
            },
            true_cuts: label.map(|_| Vec::new()),
            true_cut_windows: None,
            segment_labels: label.map(|label| vec![label]),
            candidate_cuts: None,
        });
    }
    Ok(demonstrations)
}

/// Ramsay's cursive "fda", 20 replications × 1401 samples of (x, y) in metres,
/// `dt = 2.3/1400 s`. No ground truth (`true_cuts = None`).
pub fn fda(dir: &Path) -> Result<Task> {
    let dir = resolve(dir, "fda_handwriting");
    let demonstrations = manifest_demos(&dir, &["x", "y"], |_, _| Ok(None))?;
    Ok(Task {
        name: "fda".into(),
        demonstrations,
        label_names: Vec::new(),
    })
}

/// Idiap 2-D capital letters: 340 demonstrations × 200 samples of (x, y), `dt = 0.01 s`.
/// Each demonstration is one segment (`true_cuts = Some(vec![])`) labelled by its letter
/// (`label_names = ["A", …, "Z"]`).
pub fn idiap_letters(dir: &Path) -> Result<Task> {
    let dir = resolve(dir, "idiap_2dletters");
    let label_names: Vec<String> = ('A'..='Z').map(|c| c.to_string()).collect();
    let label_column = {
        let manifest = Table::read(&dir.join("manifest.csv"))?;
        manifest.column("label")?
    };
    let demonstrations = manifest_demos(&dir, &["x", "y"], |manifest, row| {
        let text = manifest.text(row, label_column);
        label_names
            .iter()
            .position(|name| name == text)
            .map(Some)
            .ok_or_else(|| Error::Parse {
                path: manifest.path.clone(),
                row,
                column: "label".into(),
                value: text.into(),
            })
    })?;
    Ok(Task {
        name: "idiap_letters".into(),
        demonstrations,
        label_names,
    })
}
