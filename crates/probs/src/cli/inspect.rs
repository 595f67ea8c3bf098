//! `probs inspect`: a learned library in a few lines (primitives, weights, durations, where
//! each starts and ends).

use probseg::Library;
use std::path::Path;

/// Prints the library at `path`: its size, basis and columns, and one line per primitive.
pub fn inspect(path: &Path) -> Result<(), String> {
    let library = Library::load(path).map_err(|e| e.to_string())?;
    println!(
        "library {} (format version {})",
        path.display(),
        library.format_version
    );
    println!(
        "  {} primitives over {} dimensions [{}], {} basis functions per dimension (width {}), dt = {}",
        library.len(),
        library.dims(),
        library.columns.join(", "),
        library.basis.count(),
        library.basis.width(),
        library.dt
    );
    if library.scorer.translation_invariant {
        println!("  segments are relative to their first sample (translation invariant)");
    }
    println!(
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
        println!(
            "  {k:>3}  {:>7.4}  {:>8}  {:>12.1} ± {:<7.1}  ({}) -> ({})",
            primitive.weight,
            d.count,
            d.mean,
            d.std,
            point(0),
            point(1)
        );
    }
    Ok(())
}
