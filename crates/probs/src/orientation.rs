//! Orientation columns: making unit-quaternion columns sign-continuous before segmentation.
//!
//! A unit quaternion `q` and its negation `−q` represent the same rotation, and recorders
//! (motion capture, robot state publishers) switch between the two freely — often hundreds of
//! times per demonstration. A ProMP fitted to the raw components would see those switches as
//! jumps of length up to 2 that are not motion, and the segmentation would cut at them.
//! This module finds the four columns of each quaternion ([`detect_quaternion_columns`] from
//! column names, or [`parse_quaternion_spec`] from an explicit list) and flips the sign of rows
//! so that consecutive quaternions lie in the same hemisphere ([`make_continuous`]).
//!
//! Only signs change: values are never normalised, re-ordered or smoothed, so every row still
//! holds exactly the rotation it held before.
//!
//! ```
//! use faer::Mat;
//! use probseg::orientation::{detect_quaternion_columns, make_continuous};
//!
//! let names: Vec<String> = ["time", "qx", "qy", "qz", "qw"].iter().map(|s| s.to_string()).collect();
//! let groups = detect_quaternion_columns(&names);
//! assert_eq!(groups.len(), 1);
//! assert_eq!(groups[0].columns, [4, 1, 2, 3]); // (w, x, y, z)
//!
//! // Three samples of the identity rotation, the middle one recorded as −q.
//! let mut data = Mat::from_fn(3, 5, |row, column| match (row, column) {
//!     (_, 0) => row as f64,
//!     (1, 4) => -1.0,
//!     (_, 4) => 1.0,
//!     _ => 0.0,
//! });
//! let flips = make_continuous(&mut data, &groups).unwrap();
//! assert_eq!(flips, vec![1]);
//! assert_eq!(data[(1, 4)], 1.0);
//! ```

use faer::Mat;

/// Quaternions whose Euclidean norm is below this are rejected by [`make_continuous`]: their
/// sign (and rotation) is not determined by the data.
pub const MIN_QUATERNION_NORM: f64 = 1e-6;

/// A group of four columns holding one quaternion, in the order (w, x, y, z) as given.
///
/// `columns[0]` is the scalar part `w`, `columns[1..4]` the vector part `(x, y, z)`; the
/// numbers are column indices into the data matrix (and the list of column names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct QuaternionColumns {
    /// Column indices of the components `(w, x, y, z)`.
    pub columns: [usize; 4],
}

/// Errors of orientation handling. Every variant names the offending column, row or group.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OrientationError {
    /// A quaternion spec must name exactly four columns, separated by commas.
    #[error("quaternion spec {spec:?} names {found} column(s); expected four (w,x,y,z)")]
    SpecArity {
        /// The spec as given.
        spec: String,
        /// How many comma-separated entries it has.
        found: usize,
    },
    /// A column named in a quaternion spec does not exist.
    #[error("quaternion spec names column {name:?}, which is not among the data columns")]
    MissingColumn {
        /// The name that was not found.
        name: String,
    },
    /// A column named in a quaternion spec matches more than one data column.
    #[error("quaternion spec names column {name:?}, which matches {matches} data columns")]
    AmbiguousColumn {
        /// The name as given in the spec.
        name: String,
        /// How many data columns it matches.
        matches: usize,
    },
    /// The same data column appears twice in one quaternion group.
    #[error("quaternion group {group} uses column {column} twice")]
    RepeatedColumn {
        /// Index of the group (0 for a spec).
        group: usize,
        /// The repeated column index.
        column: usize,
    },
    /// Two quaternion groups share a column (a shared column would be flipped twice).
    #[error("quaternion groups {first} and {second} share column {column}")]
    OverlappingGroups {
        /// Index of the earlier group.
        first: usize,
        /// Index of the later group.
        second: usize,
        /// The shared column index.
        column: usize,
    },
    /// A group refers to a column the data matrix does not have.
    #[error(
        "quaternion group {group} refers to column {column}, but the data has {n_columns} columns"
    )]
    ColumnOutOfRange {
        /// Index of the group.
        group: usize,
        /// The out-of-range column index.
        column: usize,
        /// Number of columns of the data.
        n_columns: usize,
    },
    /// A quaternion component is NaN or infinite.
    #[error("quaternion group {group}: non-finite value {value} at row {row}, column {column}")]
    NonFinite {
        /// Index of the group.
        group: usize,
        /// Row (time step) of the value.
        row: usize,
        /// Column of the value.
        column: usize,
        /// The value itself.
        value: f64,
    },
    /// A quaternion has (near-)zero norm, so its sign and rotation are undefined.
    #[error(
        "quaternion group {group}: row {row} has norm {norm:e} (below {MIN_QUATERNION_NORM:e}), \
         not a rotation"
    )]
    ZeroNorm {
        /// Index of the group.
        group: usize,
        /// Row (time step) of the quaternion.
        row: usize,
        /// Its Euclidean norm.
        norm: f64,
    },
}

/// Which naming scheme a component was recognised under.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Scheme {
    /// Components named by the letters `w, x, y, z`.
    Letter,
    /// Components numbered `0, 1, 2, 3` after a `q`/`quat`/`quaternion` token.
    Digit,
}

/// One way of reading a column name as `prefix + component + suffix`.
struct Reading {
    scheme: Scheme,
    /// Lower-cased text before the component.
    prefix: String,
    /// Lower-cased text after the component.
    suffix: String,
    /// `Some(0..4)` for w, x, y, z; `None` for a number other than 0–3 in digit position
    /// (e.g. `q4`), which makes the whole prefix/suffix family ambiguous.
    component: Option<usize>,
}

/// Whether there is a token boundary between the adjacent characters `a` and `b`:
/// a non-alphanumeric character on either side, a letter↔digit change, or a lower→upper case
/// change (camelCase).
fn is_boundary(a: char, b: char) -> bool {
    !a.is_alphanumeric()
        || !b.is_alphanumeric()
        || a.is_alphabetic() != b.is_alphabetic()
        || (a.is_lowercase() && b.is_uppercase())
}

/// Splits a name into tokens: maximal alphanumeric runs without internal boundaries.
/// Returns `(start, end)` character ranges.
fn tokens(chars: &[char]) -> Vec<(usize, usize)> {
    let mut result = Vec::new();
    let mut start = None;
    for (index, &character) in chars.iter().enumerate() {
        if !character.is_alphanumeric() {
            if let Some(begin) = start.take() {
                result.push((begin, index));
            }
            continue;
        }
        match start {
            None => start = Some(index),
            Some(begin) if is_boundary(chars[index - 1], character) => {
                result.push((begin, index));
                start = Some(index);
            }
            Some(_) => {}
        }
    }
    if let Some(begin) = start {
        result.push((begin, chars.len()));
    }
    result
}

/// Index of `w, x, y, z` (case-insensitive), or `None`.
fn letter_component(character: char) -> Option<usize> {
    match character.to_ascii_lowercase() {
        'w' => Some(0),
        'x' => Some(1),
        'y' => Some(2),
        'z' => Some(3),
        _ => None,
    }
}

fn lowercase(chars: &[char]) -> String {
    chars.iter().flat_map(|c| c.to_lowercase()).collect()
}

/// All readings of one (trimmed) column name. See [`detect_quaternion_columns`] for the rules.
fn readings(name: &str) -> Vec<Reading> {
    let chars: Vec<char> = name.trim().chars().collect();
    let tokens = tokens(&chars);
    let mut result = Vec::new();
    for (token_index, &(start, end)) in tokens.iter().enumerate() {
        let token = &chars[start..end];
        // Letter scheme: a one-letter token `w`, or a two-letter token `qw`.
        let letter_at = match token {
            [letter] => letter_component(*letter).map(|component| (start, component)),
            [q, letter] if q.eq_ignore_ascii_case(&'q') => {
                letter_component(*letter).map(|component| (start + 1, component))
            }
            _ => None,
        };
        if let Some((position, component)) = letter_at {
            result.push(Reading {
                scheme: Scheme::Letter,
                prefix: lowercase(&chars[..position]),
                suffix: lowercase(&chars[position + 1..]),
                component: Some(component),
            });
        }
        // Digit scheme: a number token right after a `q`/`quat`/`quaternion` token.
        if token.iter().all(char::is_ascii_digit) && token_index > 0 {
            let (marker_start, marker_end) = tokens[token_index - 1];
            let marker = lowercase(&chars[marker_start..marker_end]);
            if matches!(marker.as_str(), "q" | "quat" | "quaternion") {
                let component = match token {
                    ['0'] => Some(0),
                    ['1'] => Some(1),
                    ['2'] => Some(2),
                    ['3'] => Some(3),
                    _ => None,
                };
                result.push(Reading {
                    scheme: Scheme::Digit,
                    prefix: lowercase(&chars[..start]),
                    suffix: lowercase(&chars[end..]),
                    component,
                });
            }
        }
    }
    result
}

/// Finds quaternion groups from column names where the names are unambiguous.
///
/// Names are trimmed and compared case-insensitively. Each name is split into tokens at
/// non-alphanumeric characters (`_ . - / :` …), letter↔digit changes and camelCase
/// (`quatW` → `quat`, `W`). A name is read as `prefix + component + suffix` when
/// - **letters**: a token is exactly one of `w, x, y, z`, or `q` followed by one of them
///   (`qw`, `rot_qw`, `QW`); the component is the letter, the `q` belongs to the prefix.
///   Examples: `qw qx qy qz`, `quat_w …`, `orientation.w …`, `rot_qw …`, `hand_W …`,
///   `w_hand …`, `qw1 … qw2 …`;
/// - **numbers**: a token `0, 1, 2, 3` (scalar first: `0 = w`, `1 = x`, `2 = y`, `3 = z`)
///   directly after a token `q`, `quat` or `quaternion`: `q0 … q3`, `quat_0 …`, `ee_q0 …`.
///
/// Names with the same scheme, prefix and suffix form a family; a family is a group when it
/// holds each of the four components exactly once. It is **not** reported (no guess is made)
/// when
/// - a component appears in more than one column (e.g. `qw` and `QW`, or a duplicated name);
/// - a numbered family has any other number (`q0 … q6` are joint angles, and `q1 … q4` leave
///   the scalar's position open), so only exactly `q0, q1, q2, q3` qualify;
/// - the prefix and suffix together contain no letter or digit (bare `w, x, y, z` or
///   `_x, …` could be anything);
/// - a column would belong to two complete families (both are dropped);
/// - any component is missing (e.g. only `qx, qy, qz`).
///
/// Columns other than the four may be anywhere and in any order. Groups are returned in
/// `(w, x, y, z)` order of their columns, sorted by their smallest column index. A name-based
/// rule can be fooled (a four-joint robot with angles `q0 … q3`); use
/// [`parse_quaternion_spec`] to name the columns explicitly.
pub fn detect_quaternion_columns(names: &[String]) -> Vec<QuaternionColumns> {
    use std::collections::BTreeMap;

    /// Columns for each component, plus whether the family is already ambiguous.
    #[derive(Default)]
    struct Family {
        components: [Vec<usize>; 4],
        poisoned: bool,
    }

    let mut families: BTreeMap<(Scheme, String, String), Family> = BTreeMap::new();
    for (column, name) in names.iter().enumerate() {
        for reading in readings(name) {
            let family = families
                .entry((reading.scheme, reading.prefix, reading.suffix))
                .or_default();
            match reading.component {
                Some(component) => family.components[component].push(column),
                None => family.poisoned = true,
            }
        }
    }

    let has_content = |text: &str| text.chars().any(char::is_alphanumeric);
    let mut candidates: Vec<QuaternionColumns> = families
        .into_iter()
        .filter(|((_, prefix, suffix), family)| {
            !family.poisoned
                && (has_content(prefix) || has_content(suffix))
                && family.components.iter().all(|columns| columns.len() == 1)
        })
        .map(|(_, family)| QuaternionColumns {
            columns: family.components.map(|columns| columns[0]),
        })
        .collect();

    // Drop every candidate that shares a column with another one.
    let mut uses = vec![0_usize; names.len()];
    for candidate in &candidates {
        for &column in &candidate.columns {
            uses[column] += 1;
        }
    }
    candidates.retain(|candidate| candidate.columns.iter().all(|&column| uses[column] == 1));
    candidates.sort_by_key(|candidate| candidate.columns.iter().copied().min());
    candidates
}

/// Parses an explicit spec naming the four columns of one quaternion, in `(w, x, y, z)` order,
/// separated by commas: `"qw,qx,qy,qz"`.
///
/// Each entry is trimmed and matched against the (trimmed) column names: an exact match is
/// preferred; otherwise a case-insensitive match is used. Errors: not exactly four entries
/// ([`OrientationError::SpecArity`]), a name matching no column
/// ([`OrientationError::MissingColumn`], naming it), a name matching several columns
/// ([`OrientationError::AmbiguousColumn`]), or the same column twice
/// ([`OrientationError::RepeatedColumn`]).
pub fn parse_quaternion_spec(
    spec: &str,
    names: &[String],
) -> Result<QuaternionColumns, OrientationError> {
    let entries: Vec<&str> = spec.split(',').map(str::trim).collect();
    if entries.len() != 4 || entries.iter().any(|entry| entry.is_empty()) {
        let found = entries.iter().filter(|entry| !entry.is_empty()).count();
        return Err(OrientationError::SpecArity {
            spec: spec.to_string(),
            found,
        });
    }
    let mut columns = [0_usize; 4];
    for (slot, entry) in entries.iter().enumerate() {
        let exact: Vec<usize> = (0..names.len())
            .filter(|&column| names[column].trim() == *entry)
            .collect();
        let matches = if exact.is_empty() {
            let wanted = entry.to_lowercase();
            (0..names.len())
                .filter(|&column| names[column].trim().to_lowercase() == wanted)
                .collect()
        } else {
            exact
        };
        columns[slot] = match matches.as_slice() {
            [] => {
                return Err(OrientationError::MissingColumn {
                    name: entry.to_string(),
                });
            }
            [column] => *column,
            _ => {
                return Err(OrientationError::AmbiguousColumn {
                    name: entry.to_string(),
                    matches: matches.len(),
                });
            }
        };
        if columns[..slot].contains(&columns[slot]) {
            return Err(OrientationError::RepeatedColumn {
                group: 0,
                column: columns[slot],
            });
        }
    }
    Ok(QuaternionColumns { columns })
}

/// Makes each quaternion group sign-continuous along time, in place.
///
/// Rows are time steps. For every group and every row `t ≥ 1`, after rows `0..t` have been
/// fixed: if `⟨q_t, q_{t−1}⟩ < 0` then `q_t ← −q_t`. Row 0 keeps its sign, so the result is
/// the continuous path through the first sample (a tie `⟨q_t, q_{t−1}⟩ = 0` keeps the sign).
/// Returns the number of rows flipped, per group.
///
/// Only signs change — nothing is normalised; rows whose norm is far from 1 are accepted and
/// keep their norm (the rotation `q/|q|` of every row is unchanged). Columns outside the groups
/// are untouched.
///
/// All input is checked before anything is changed, so on error `data` is unchanged. Errors:
/// a group column out of range ([`OrientationError::ColumnOutOfRange`]), a column used twice
/// within a group or by two groups ([`OrientationError::RepeatedColumn`],
/// [`OrientationError::OverlappingGroups`]), a NaN or infinite component
/// ([`OrientationError::NonFinite`], naming row and column) or a quaternion of norm below
/// [`MIN_QUATERNION_NORM`] ([`OrientationError::ZeroNorm`], naming the row).
pub fn make_continuous(
    data: &mut Mat<f64>,
    groups: &[QuaternionColumns],
) -> Result<Vec<usize>, OrientationError> {
    let n_rows = data.nrows();
    let n_columns = data.ncols();
    let mut owner: Vec<Option<usize>> = vec![None; n_columns];
    for (group_index, group) in groups.iter().enumerate() {
        for &column in &group.columns {
            if column >= n_columns {
                return Err(OrientationError::ColumnOutOfRange {
                    group: group_index,
                    column,
                    n_columns,
                });
            }
            match owner[column] {
                Some(first) if first == group_index => {
                    return Err(OrientationError::RepeatedColumn {
                        group: group_index,
                        column,
                    });
                }
                Some(first) => {
                    return Err(OrientationError::OverlappingGroups {
                        first,
                        second: group_index,
                        column,
                    });
                }
                None => owner[column] = Some(group_index),
            }
        }
    }
    for (group_index, group) in groups.iter().enumerate() {
        for row in 0..n_rows {
            let mut norm_squared = 0.0;
            for &column in &group.columns {
                let value = data[(row, column)];
                if !value.is_finite() {
                    return Err(OrientationError::NonFinite {
                        group: group_index,
                        row,
                        column,
                        value,
                    });
                }
                norm_squared += value * value;
            }
            let norm = norm_squared.sqrt();
            if norm < MIN_QUATERNION_NORM {
                return Err(OrientationError::ZeroNorm {
                    group: group_index,
                    row,
                    norm,
                });
            }
        }
    }

    let mut flips = Vec::with_capacity(groups.len());
    for group in groups {
        let [w, x, y, z] = group.columns;
        let mut count = 0;
        if n_rows > 0 {
            let mut previous = [data[(0, w)], data[(0, x)], data[(0, y)], data[(0, z)]];
            for row in 1..n_rows {
                let mut current = [
                    data[(row, w)],
                    data[(row, x)],
                    data[(row, y)],
                    data[(row, z)],
                ];
                let dot: f64 = (0..4).map(|k| current[k] * previous[k]).sum();
                if dot < 0.0 {
                    for (k, &column) in group.columns.iter().enumerate() {
                        current[k] = -current[k];
                        data[(row, column)] = current[k];
                    }
                    count += 1;
                }
                previous = current;
            }
        }
        flips.push(count);
    }
    Ok(flips)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn names(list: &[&str]) -> Vec<String> {
        list.iter().map(|name| name.to_string()).collect()
    }

    fn group(columns: [usize; 4]) -> QuaternionColumns {
        QuaternionColumns { columns }
    }

    /// Hamilton product `a ⊗ b`, components (w, x, y, z).
    fn multiply(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
        [
            a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
            a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
            a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
            a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
        ]
    }

    /// Unit quaternion of a rotation by `angle` about the unit `axis`.
    fn axis_angle(axis: [f64; 3], angle: f64) -> [f64; 4] {
        let (sin, cos) = (angle / 2.0).sin_cos();
        [cos, axis[0] * sin, axis[1] * sin, axis[2] * sin]
    }

    fn normalise3(v: [f64; 3]) -> [f64; 3] {
        let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        [v[0] / norm, v[1] / norm, v[2] / norm]
    }

    fn dot(a: [f64; 4], b: [f64; 4]) -> f64 {
        (0..4).map(|k| a[k] * b[k]).sum()
    }

    /// Rotation matrix of `q / |q|` (standard formula; sign-invariant since it is quadratic).
    fn rotation_matrix(q: [f64; 4]) -> [[f64; 3]; 3] {
        let n = dot(q, q);
        let [w, x, y, z] = q;
        let s = 2.0 / n;
        [
            [
                1.0 - s * (y * y + z * z),
                s * (x * y - w * z),
                s * (x * z + w * y),
            ],
            [
                s * (x * y + w * z),
                1.0 - s * (x * x + z * z),
                s * (y * z - w * x),
            ],
            [
                s * (x * z - w * y),
                s * (y * z + w * x),
                1.0 - s * (x * x + y * y),
            ],
        ]
    }

    /// A smooth path: a start orientation composed with two simultaneous axis-angle sweeps.
    /// Consecutive samples differ by a rotation of at most `rate_1 + rate_2` (< π), so their
    /// dot product is positive; the path itself wraps through `−q` regions when long.
    fn smooth_path(
        length: usize,
        start: [f64; 4],
        axis_1: [f64; 3],
        rate_1: f64,
        axis_2: [f64; 3],
        rate_2: f64,
    ) -> Vec<[f64; 4]> {
        let start_norm = dot(start, start).sqrt();
        let start = start.map(|c| c / start_norm);
        (0..length)
            .map(|t| {
                let t = t as f64;
                multiply(
                    multiply(start, axis_angle(axis_1, rate_1 * t)),
                    axis_angle(axis_2, rate_2 * t),
                )
            })
            .collect()
    }

    /// Data matrix: column 0 is time, the quaternion sits at `columns` (w, x, y, z), any other
    /// column holds a recognisable filler.
    fn to_matrix(path: &[[f64; 4]], n_columns: usize, columns: [usize; 4]) -> Mat<f64> {
        Mat::from_fn(path.len(), n_columns, |row, column| {
            match columns.iter().position(|&c| c == column) {
                Some(k) => path[row][k],
                None => row as f64 * 0.5 - column as f64,
            }
        })
    }

    fn row_of(data: &Mat<f64>, row: usize, columns: [usize; 4]) -> [f64; 4] {
        columns.map(|column| data[(row, column)])
    }

    // ---------------------------------------------------------------- make_continuous

    #[test]
    fn identity_with_one_flip_is_restored() {
        let path = vec![[1.0, 0.0, 0.0, 0.0]; 5];
        let mut data = to_matrix(&path, 4, [0, 1, 2, 3]);
        for column in 0..4 {
            data[(2, column)] = -data[(2, column)];
        }
        let flips = make_continuous(&mut data, &[group([0, 1, 2, 3])]).unwrap();
        assert_eq!(flips, vec![1]);
        for row in 0..5 {
            assert_eq!(row_of(&data, row, [0, 1, 2, 3]), [1.0, 0.0, 0.0, 0.0]);
        }
    }

    #[test]
    fn flipped_first_row_sets_the_global_sign() {
        let axis = normalise3([1.0, 2.0, -0.5]);
        let path: Vec<[f64; 4]> = (0..50).map(|t| axis_angle(axis, 0.3 * t as f64)).collect();
        let mut data = to_matrix(&path, 4, [0, 1, 2, 3]);
        for column in 0..4 {
            data[(0, column)] = -data[(0, column)];
        }
        let flips = make_continuous(&mut data, &[group([0, 1, 2, 3])]).unwrap();
        // Every row but the first disagrees with the (negated) first row.
        assert_eq!(flips, vec![49]);
        for (row, q) in path.iter().enumerate() {
            assert_eq!(row_of(&data, row, [0, 1, 2, 3]), q.map(|c| -c));
        }
    }

    #[test]
    fn long_sweep_without_flips_is_untouched() {
        // 0.2 rad per step for 100 steps: the path itself crosses w = 0 and reaches −q(0)
        // continuously; nothing may be flipped.
        let axis = normalise3([0.0, 1.0, 1.0]);
        let path: Vec<[f64; 4]> = (0..100).map(|t| axis_angle(axis, 0.2 * t as f64)).collect();
        assert!(path[99][0] < -0.5);
        let mut data = to_matrix(&path, 6, [5, 1, 3, 0]);
        let original = data.clone();
        let flips = make_continuous(&mut data, &[group([5, 1, 3, 0])]).unwrap();
        assert_eq!(flips, vec![0]);
        assert_eq!(data, original);
    }

    #[test]
    fn non_unit_norm_is_kept_only_sign_changes() {
        let mut data = Mat::from_fn(3, 4, |row, column| match (row, column) {
            (0, 0) => 3.0,
            (1, 0) => -0.5,
            (1, 1) => 0.1,
            (2, 0) => 2.0,
            (2, 2) => 0.2,
            _ => 0.0,
        });
        let flips = make_continuous(&mut data, &[group([0, 1, 2, 3])]).unwrap();
        assert_eq!(flips, vec![1]);
        assert_eq!(row_of(&data, 0, [0, 1, 2, 3]), [3.0, 0.0, 0.0, 0.0]);
        assert_eq!(row_of(&data, 1, [0, 1, 2, 3]), [0.5, -0.1, 0.0, 0.0]);
        assert_eq!(row_of(&data, 2, [0, 1, 2, 3]), [2.0, 0.0, 0.2, 0.0]);
    }

    #[test]
    fn empty_and_single_row_data_have_no_flips() {
        let mut empty = Mat::<f64>::zeros(0, 4);
        assert_eq!(
            make_continuous(&mut empty, &[group([0, 1, 2, 3])]).unwrap(),
            vec![0]
        );
        let mut single = Mat::from_fn(1, 4, |_, column| if column == 0 { -1.0 } else { 0.0 });
        assert_eq!(
            make_continuous(&mut single, &[group([0, 1, 2, 3])]).unwrap(),
            vec![0]
        );
        assert_eq!(single[(0, 0)], -1.0);
        let mut no_groups = Mat::<f64>::zeros(3, 2);
        assert_eq!(
            make_continuous(&mut no_groups, &[]).unwrap(),
            Vec::<usize>::new()
        );
    }

    #[test]
    fn nan_is_a_typed_error_naming_the_row_and_data_is_unchanged() {
        let path = vec![[0.0, 1.0, 0.0, 0.0]; 6];
        let mut data = to_matrix(&path, 8, [4, 5, 6, 7]);
        data[(1, 4)] = -data[(1, 4)];
        data[(1, 5)] = -data[(1, 5)];
        data[(3, 6)] = f64::NAN;
        let before = data.clone();
        let groups = [group([0, 1, 2, 3]), group([4, 5, 6, 7])];
        match make_continuous(&mut data, &groups) {
            Err(OrientationError::NonFinite {
                group, row, column, ..
            }) => assert_eq!((group, row, column), (1, 3, 6)),
            other => panic!("expected NonFinite, got {other:?}"),
        }
        // Row 1 would have been flipped: checking happens before any change.
        for row in 0..6 {
            for column in 0..8 {
                assert!(
                    data[(row, column)] == before[(row, column)]
                        || (data[(row, column)].is_nan() && before[(row, column)].is_nan())
                );
            }
        }
        data[(3, 6)] = f64::INFINITY;
        assert!(matches!(
            make_continuous(&mut data, &groups),
            Err(OrientationError::NonFinite {
                row: 3,
                column: 6,
                ..
            })
        ));
    }

    #[test]
    fn zero_quaternion_is_a_typed_error_naming_the_row() {
        let path = vec![[0.5, 0.5, 0.5, 0.5]; 4];
        let mut data = to_matrix(&path, 4, [0, 1, 2, 3]);
        for column in 0..4 {
            data[(2, column)] = 0.0;
        }
        match make_continuous(&mut data, &[group([0, 1, 2, 3])]) {
            Err(OrientationError::ZeroNorm { group, row, norm }) => {
                assert_eq!((group, row), (0, 2));
                assert_eq!(norm, 0.0);
            }
            other => panic!("expected ZeroNorm, got {other:?}"),
        }
        // Near zero counts too; just above the threshold is accepted.
        data[(2, 0)] = 0.5 * MIN_QUATERNION_NORM;
        assert!(matches!(
            make_continuous(&mut data, &[group([0, 1, 2, 3])]),
            Err(OrientationError::ZeroNorm { row: 2, .. })
        ));
        data[(2, 0)] = 2.0 * MIN_QUATERNION_NORM;
        assert!(make_continuous(&mut data, &[group([0, 1, 2, 3])]).is_ok());
    }

    #[test]
    fn bad_groups_are_typed_errors() {
        let mut data = Mat::from_fn(3, 8, |_, column| if column % 4 == 0 { 1.0 } else { 0.0 });
        assert!(matches!(
            make_continuous(&mut data, &[group([0, 1, 2, 8])]),
            Err(OrientationError::ColumnOutOfRange {
                group: 0,
                column: 8,
                n_columns: 8
            })
        ));
        assert!(matches!(
            make_continuous(&mut data, &[group([0, 1, 1, 3])]),
            Err(OrientationError::RepeatedColumn {
                group: 0,
                column: 1
            })
        ));
        assert!(matches!(
            make_continuous(&mut data, &[group([0, 1, 2, 3]), group([4, 5, 6, 3])]),
            Err(OrientationError::OverlappingGroups {
                first: 0,
                second: 1,
                column: 3
            })
        ));
    }

    /// Strategy: a unit axis from a non-degenerate 3-vector.
    fn axis() -> impl Strategy<Value = [f64; 3]> {
        (-1.0..1.0_f64, -1.0..1.0_f64, -1.0..1.0_f64)
            .prop_filter("axis must not be tiny", |(a, b, c)| {
                a * a + b * b + c * c > 0.01
            })
            .prop_map(|(a, b, c)| normalise3([a, b, c]))
    }

    /// Strategy: a start quaternion (normalised later).
    fn start() -> impl Strategy<Value = [f64; 4]> {
        (-1.0..1.0_f64, -1.0..1.0_f64, -1.0..1.0_f64, -1.0..1.0_f64)
            .prop_filter("start must not be tiny", |(a, b, c, d)| {
                a * a + b * b + c * c + d * d > 0.01
            })
            .prop_map(|(a, b, c, d)| [a, b, c, d])
    }

    proptest! {
        /// Random sign flips injected into a smooth path (two groups, among other columns) are
        /// undone exactly, up to the first row's sign; flip counts match; the rotation of every
        /// row is unchanged; no consecutive pair has a negative dot product afterwards.
        #[test]
        fn injected_flips_are_undone(
            length in 2_usize..300,
            start_1 in start(),
            start_2 in start(),
            axis_1 in axis(),
            axis_2 in axis(),
            rate_1 in 0.0..1.2_f64,
            rate_2 in 0.0..1.2_f64,
            signs_1 in proptest::collection::vec(any::<bool>(), 300),
            signs_2 in proptest::collection::vec(any::<bool>(), 300),
        ) {
            let path_1 = smooth_path(length, start_1, axis_1, rate_1, axis_2, rate_2);
            let path_2 = smooth_path(length, start_2, axis_2, rate_2 * 0.5, axis_1, rate_1);
            for path in [&path_1, &path_2] {
                for t in 1..length {
                    prop_assume!(dot(path[t], path[t - 1]) > 1e-9);
                }
            }
            let columns_1 = [2, 7, 4, 5];
            let columns_2 = [9, 1, 3, 8];
            let mut data = Mat::from_fn(length, 10, |row, column| {
                if let Some(k) = columns_1.iter().position(|&c| c == column) {
                    path_1[row][k] * if signs_1[row] { -1.0 } else { 1.0 }
                } else if let Some(k) = columns_2.iter().position(|&c| c == column) {
                    path_2[row][k] * if signs_2[row] { -1.0 } else { 1.0 }
                } else {
                    row as f64 - 3.0 * column as f64
                }
            });
            let input = data.clone();
            let groups = [group(columns_1), group(columns_2)];
            let flips = make_continuous(&mut data, &groups).unwrap();

            for (index, (path, signs, columns)) in
                [(&path_1, &signs_1, columns_1), (&path_2, &signs_2, columns_2)].into_iter().enumerate()
            {
                // Expected count: rows whose injected sign differs from row 0's.
                let expected = (1..length).filter(|&t| signs[t] != signs[0]).count();
                prop_assert_eq!(flips[index], expected);
                let global = if signs[0] { -1.0 } else { 1.0 };
                for row in 0..length {
                    let output = row_of(&data, row, columns);
                    let restored = path[row].map(|c| c * global);
                    prop_assert_eq!(output, restored, "row {}", row);
                    let before = row_of(&input, row, columns);
                    prop_assert!(output == before || output == before.map(|c| -c));
                    let (r_out, r_in) = (rotation_matrix(output), rotation_matrix(before));
                    for i in 0..3 {
                        for j in 0..3 {
                            prop_assert!((r_out[i][j] - r_in[i][j]).abs() < 1e-12);
                        }
                    }
                    if row > 0 {
                        prop_assert!(dot(output, row_of(&data, row - 1, columns)) >= 0.0);
                    }
                }
            }
            for row in 0..length {
                for column in [0, 6] {
                    prop_assert_eq!(data[(row, column)], input[(row, column)]);
                }
            }
        }

        /// On arbitrary (non-smooth, non-unit) quaternions: afterwards no consecutive pair has a
        /// negative dot product, every row is ±(its input), and the flip count equals the
        /// number of rows whose sign changed.
        #[test]
        fn arbitrary_rows_become_sign_continuous(
            rows in proptest::collection::vec(start(), 1..200),
            scales in proptest::collection::vec(0.1..10.0_f64, 200),
        ) {
            let path: Vec<[f64; 4]> = rows
                .iter()
                .zip(&scales)
                .map(|(q, &scale)| q.map(|c| c * scale))
                .collect();
            let mut data = to_matrix(&path, 4, [3, 0, 2, 1]);
            let flips = make_continuous(&mut data, &[group([3, 0, 2, 1])]).unwrap();
            let mut changed = 0;
            for (row, q) in path.iter().enumerate() {
                let output = row_of(&data, row, [3, 0, 2, 1]);
                if output == q.map(|c| -c) && output != *q {
                    changed += 1;
                } else {
                    prop_assert_eq!(output, *q);
                }
                if row > 0 {
                    prop_assert!(dot(output, row_of(&data, row - 1, [3, 0, 2, 1])) >= 0.0);
                }
            }
            prop_assert_eq!(row_of(&data, 0, [3, 0, 2, 1]), path[0]);
            prop_assert_eq!(flips, vec![changed]);
        }
    }

    // ---------------------------------------------------------------- detection

    #[test]
    fn detects_qw_qx_qy_qz_among_other_columns_in_any_order() {
        let list = names(&["time", "x", "y", "z", "qz", "qx", "qw", "qy", "gripper"]);
        assert_eq!(detect_quaternion_columns(&list), vec![group([6, 5, 7, 4])]);
    }

    #[test]
    fn detects_the_documented_naming_patterns() {
        let cases: &[(&[&str], [usize; 4])] = &[
            (&["qw", "qx", "qy", "qz"], [0, 1, 2, 3]),
            (&["QX", "QY", "QZ", "QW"], [3, 0, 1, 2]),
            (&["quat_w", "quat_x", "quat_y", "quat_z"], [0, 1, 2, 3]),
            (&["q0", "q1", "q2", "q3"], [0, 1, 2, 3]),
            (&["quat_3", "quat_2", "quat_1", "quat_0"], [3, 2, 1, 0]),
            (&["ee_q1", "ee_q0", "ee_q3", "ee_q2"], [1, 0, 3, 2]),
            (
                &[
                    "orientation.x",
                    "orientation.y",
                    "orientation.z",
                    "orientation.w",
                ],
                [3, 0, 1, 2],
            ),
            (&["rot_qw", "rot_qx", "rot_qy", "rot_qz"], [0, 1, 2, 3]),
            (&["Hand_W", "Hand_X", "Hand_Y", "Hand_Z"], [0, 1, 2, 3]),
            (&["w_hand", "x_hand", "y_hand", "z_hand"], [0, 1, 2, 3]),
            (&["quatW", "quatX", "quatY", "quatZ"], [0, 1, 2, 3]),
            (&[" qw ", "qx", "qy ", "  qz"], [0, 1, 2, 3]),
            (
                &[
                    "pose/orientation/w",
                    "pose/orientation/x",
                    "pose/orientation/y",
                    "pose/orientation/z",
                ],
                [0, 1, 2, 3],
            ),
        ];
        for (list, expected) in cases {
            assert_eq!(
                detect_quaternion_columns(&names(list)),
                vec![group(*expected)],
                "names {list:?}"
            );
        }
    }

    #[test]
    fn detects_two_groups_sorted_by_first_column() {
        let list = names(&[
            "t", "right_qx", "left_qw", "left_qx", "left_qy", "left_qz", "right_qy", "right_qz",
            "right_qw",
        ]);
        assert_eq!(
            detect_quaternion_columns(&list),
            vec![group([8, 1, 6, 7]), group([2, 3, 4, 5])]
        );
        let numbered = names(&["qw1", "qx1", "qy1", "qz1", "qw2", "qx2", "qy2", "qz2"]);
        assert_eq!(
            detect_quaternion_columns(&numbered),
            vec![group([0, 1, 2, 3]), group([4, 5, 6, 7])]
        );
        // A position next to the quaternion: x, y, z alone never form a group.
        let pose = names(&["x", "y", "z", "qx", "qy", "qz", "qw"]);
        assert_eq!(detect_quaternion_columns(&pose), vec![group([6, 3, 4, 5])]);
    }

    #[test]
    fn ambiguous_or_incomplete_names_give_nothing() {
        let cases: &[&[&str]] = &[
            &["qx", "qy", "qz"],                           // incomplete
            &["qw", "qx", "qy", "qz", "QW"],               // duplicated component
            &["qw", "qx", "qy", "qz", "qw"],               // duplicated name
            &["w", "x", "y", "z"],                         // no prefix or suffix
            &["_w", "_x", "_y", "_z"],                     // only a separator
            &["q0", "q1", "q2", "q3", "q4", "q5", "q6"],   // joint angles
            &["q1", "q2", "q3", "q4"],                     // scalar position unknown
            &["joint_0", "joint_1", "joint_2", "joint_3"], // no quaternion marker
            &["0", "1", "2", "3"],                         // bare numbers
            &["pos_x", "pos_y", "pos_z"],                  // a position
            &["handw", "handx", "handy", "handz"],         // no token boundary
            &["qwa", "qxa", "qya", "qza"],                 // not a component token
            &["quat_w", "quat_x", "quat_y", "rot_z"],      // mixed prefixes
            &[],
        ];
        for list in cases {
            assert_eq!(
                detect_quaternion_columns(&names(list)),
                vec![],
                "names {list:?}"
            );
        }
    }

    #[test]
    fn a_column_claimed_by_two_families_drops_both() {
        // `a_w_x` reads as (prefix "a_", w, suffix "_x") and (prefix "a_w_", x, suffix ""):
        // it completes both the family `a_?_x` and the family `a_w_?`.
        let list = names(&[
            "a_w_x", "a_x_x", "a_y_x", "a_z_x", "a_w_w", "a_w_y", "a_w_z",
        ]);
        assert_eq!(detect_quaternion_columns(&list), vec![]);
        // Without the shared column, the remaining complete family is found.
        let list = names(&["a_w_x", "a_x_x", "a_y_x", "a_z_x", "b_w_y", "b_w_z"]);
        assert_eq!(detect_quaternion_columns(&list), vec![group([0, 1, 2, 3])]);
    }

    /// Strategy: filler names that contain no quaternion reading.
    fn filler() -> impl Strategy<Value = String> {
        proptest::sample::select(vec![
            "time", "x", "y", "z", "vx", "gripper", "joint_0", "force_y", "w", "pos_x",
        ])
        .prop_map(str::to_string)
    }

    proptest! {
        /// `qw, qx, qy, qz` shuffled among filler columns are found with the right mapping.
        #[test]
        fn detection_is_order_independent(
            fillers in proptest::collection::vec(filler(), 0..8),
            order in Just(vec![0_usize, 1, 2, 3]).prop_shuffle(),
            positions in proptest::collection::vec(any::<proptest::sample::Index>(), 4),
            uppercase in any::<bool>(),
        ) {
            let mut list = fillers;
            let components = ["qw", "qx", "qy", "qz"];
            for (k, index) in order.iter().zip(&positions) {
                let name = if uppercase { components[*k].to_uppercase() } else { components[*k].to_string() };
                let at = index.index(list.len() + 1);
                list.insert(at, name);
            }
            let found = detect_quaternion_columns(&list);
            prop_assert_eq!(found.len(), 1);
            for (k, &column) in found[0].columns.iter().enumerate() {
                prop_assert_eq!(list[column].to_lowercase(), components[k]);
            }
        }
    }

    // ---------------------------------------------------------------- spec

    #[test]
    fn spec_maps_names_to_columns() {
        let list = names(&["t", "QX", "qy", "qz", "qw", "Qw"]);
        assert_eq!(
            parse_quaternion_spec("qw, QX ,qy,qz", &list).unwrap(),
            group([4, 1, 2, 3])
        );
        // Case-insensitive fallback when there is no exact match.
        assert_eq!(
            parse_quaternion_spec("Qw,qx,QY,Qz", &list).unwrap(),
            group([5, 1, 2, 3])
        );
    }

    #[test]
    fn spec_errors_are_typed_and_name_the_column() {
        let list = names(&["t", "qw", "qx", "qy", "qz", "a", "A"]);
        match parse_quaternion_spec("qw,qx,qy,qq", &list) {
            Err(OrientationError::MissingColumn { name }) => assert_eq!(name, "qq"),
            other => panic!("expected MissingColumn, got {other:?}"),
        }
        let message = parse_quaternion_spec("qw,qx,qy,qq", &list)
            .unwrap_err()
            .to_string();
        assert!(message.contains("\"qq\""), "{message}");
        assert!(matches!(
            parse_quaternion_spec("qw,qx,qy", &list),
            Err(OrientationError::SpecArity { found: 3, .. })
        ));
        assert!(matches!(
            parse_quaternion_spec("qw,qx,,qy,qz", &list),
            Err(OrientationError::SpecArity { found: 4, .. })
        ));
        assert!(matches!(
            parse_quaternion_spec("qw,qx,qy,qz,t", &list),
            Err(OrientationError::SpecArity { found: 5, .. })
        ));
        assert!(matches!(
            parse_quaternion_spec("qw,qx,qw,qz", &list),
            Err(OrientationError::RepeatedColumn { column: 1, .. })
        ));
        assert!(matches!(
            parse_quaternion_spec("qw,qx,qy,a", &list).map(|g| g.columns[3]),
            Ok(5)
        ));
        let duplicated = names(&["qw", "qx", "qy", "qz", "qz"]);
        assert!(matches!(
            parse_quaternion_spec("qw,qx,qy,qz", &duplicated),
            Err(OrientationError::AmbiguousColumn { matches: 2, .. })
        ));
        let mixed_case = names(&["qw", "qx", "qy", "QZ", "Qz"]);
        assert!(matches!(
            parse_quaternion_spec("qw,qx,qy,qz", &mixed_case),
            Err(OrientationError::AmbiguousColumn { matches: 2, .. })
        ));
    }
}
