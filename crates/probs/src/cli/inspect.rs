//! `probs inspect`: a learned library in a few lines (primitives, weights, durations, where
//! each starts and ends).

use probseg::Library;
use std::fmt::Write as _;
use std::path::Path;

/// Prints the library at `path`: its size, basis and columns, and one line per primitive.
pub fn inspect(path: &Path) -> Result<(), String> {
    let library = Library::load(path).map_err(|e| e.to_string())?;
    let mut text = String::new();
    let _ = writeln!(
        text,
        "library {} (format version {})",
        path.display(),
        library.format_version
    );
    let _ = writeln!(
        text,
        "  {} primitives over {} dimensions [{}], {} basis functions per dimension (width {}), dt = {}",
        library.len(),
        library.dims(),
        library.columns.join(", "),
        library.basis.count(),
        library.basis.width(),
        library.dt
    );
    if library.scorer.translation_invariant {
        text.push_str("  segments are relative to their first sample (translation invariant)\n");
    }
    let _ = writeln!(
        text,
        "  {:>3}  {:>7}  {:>8}  {:>22}  mean start -> end",
        "k", "weight", "segments", "duration rows (±sd)"
    );
    for (k, primitive) in library.primitives.iter().enumerate() {
        let d = &primitive.duration;
        let mean = primitive
            .promp
            .mean_trajectory(2)
            .map_err(|e| e.to_string())?;
        let point = |row: usize| {
            (0..library.dims())
                .map(|c| format!("{:.3}", library.preprocessing.restore(c, mean[(row, c)])))
                .collect::<Vec<_>>()
                .join(",")
        };
        let _ = writeln!(
            text,
            "  {k:>3}  {:>7.4}  {:>8}  {:>12.1} ± {:<7.1}  ({}) -> ({})",
            primitive.weight,
            d.count,
            d.mean,
            d.std,
            point(0),
            point(1)
        );
    }
    super::print_stdout(&text)
}
