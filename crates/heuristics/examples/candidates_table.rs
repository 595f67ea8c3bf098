//! Candidates per trajectory for every heuristic with its defaults, on the real data in the
//! directory given as the first argument (else `PROBS_DATASETS`, else `shared/datasets`
//! beside the workspace): the CMU mocap6
//! exercise routines at 10 fps (with the recall of the labelled action boundaries within
//! ±2 rows) and the 20 cursive "fda" words.
//!
//! `cargo run -p probseg-heuristics --example candidates_table [DATASETS_DIR] [SPEC ...]`
//! (extra `SPEC`s, e.g. `curvature:threshold=40`, are evaluated after the defaults; the
//! environment variable `SIGMA` replaces the default smoothing by a Gaussian of that σ.)

use faer::{Mat, MatRef};
use probseg_heuristics::{Candidates, Heuristic, Smoothing};
use std::collections::BTreeMap;
use std::error::Error;
use std::path::{Path, PathBuf};

/// A file's name and its rows as a matrix: the time column `t` first, then the samples.
type CsvFile = (String, Mat<f64>);

/// The samples of a file's rows (rows = time), without the `t` column.
fn samples(rows: &Mat<f64>) -> MatRef<'_, f64> {
    rows.as_ref().subcols(1, rows.ncols() - 1)
}

/// The sampling interval: the step of the `t` column between the first two rows.
fn dt(rows: &Mat<f64>) -> f64 {
    rows[(1, 0)] - rows[(0, 0)]
}

fn read_file(path: &Path) -> Result<CsvFile, Box<dyn Error>> {
    let mut reader = csv::Reader::from_path(path)?;
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for record in reader.records() {
        let record = record?;
        let row = record
            .iter()
            .map(str::parse::<f64>)
            .collect::<Result<Vec<_>, _>>()?;
        rows.push(row);
    }
    if rows.len() < 2 {
        return Err(format!("{}: fewer than 2 rows", path.display()).into());
    }
    let matrix = Mat::from_fn(rows.len(), rows[0].len(), |t, j| rows[t][j]);
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    Ok((name, matrix))
}

fn read_dir(dir: &Path) -> Result<Vec<CsvFile>, Box<dyn Error>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)?
        .map(|entry| entry.map(|e| e.path()))
        .collect::<Result<_, _>>()?;
    paths.retain(|p| p.extension().is_some_and(|e| e == "csv"));
    paths.sort();
    paths.iter().map(|p| read_file(p)).collect()
}

/// Interior boundaries (segment starts > 0) per file name of mocap6's `segments.csv`.
fn read_boundaries(path: &Path) -> Result<BTreeMap<String, Vec<usize>>, Box<dyn Error>> {
    let mut reader = csv::Reader::from_path(path)?;
    let mut boundaries: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for record in reader.records() {
        let record = record?;
        let file = Path::new(&record[0])
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        let start: usize = record[1].parse()?;
        let entry = boundaries.entry(file).or_default();
        if start > 0 {
            entry.push(start);
        }
    }
    Ok(boundaries)
}

/// Crate default smoothing, or Gaussian with `sigma` from the environment variable `SIGMA`.
fn smoothing() -> Smoothing {
    std::env::var("SIGMA")
        .ok()
        .and_then(|s| s.parse().ok())
        .map_or_else(Smoothing::default, |sigma| Smoothing::Gaussian { sigma })
}

fn report(
    title: &str,
    files: &[CsvFile],
    boundaries: Option<&BTreeMap<String, Vec<usize>>>,
    heuristics: &[Heuristic],
) -> Result<(), Box<dyn Error>> {
    println!("\n## {title}\n");
    let names: Vec<&str> = files.iter().map(|(name, _)| name.as_str()).collect();
    let recall_header = if boundaries.is_some() {
        " recall ±2 |"
    } else {
        ""
    };
    println!(
        "| heuristic (defaults) | {} | mean | min-max |{recall_header}",
        names.join(" | ")
    );
    println!(
        "|---|{}---|{}",
        "---|".repeat(names.len() + 1),
        if boundaries.is_some() { "---|" } else { "" }
    );
    for heuristic in heuristics {
        let candidates = Candidates::new(vec![heuristic.clone()]).smoothing(smoothing());
        let mut counts = Vec::new();
        let (mut hit, mut total) = (0usize, 0usize);
        let started = std::time::Instant::now();
        let mut all_cuts = Vec::with_capacity(files.len());
        for (_, rows) in files {
            all_cuts.push(candidates.find(samples(rows), dt(rows))?);
        }
        let elapsed = started.elapsed();
        let sample_count: usize = files.iter().map(|(_, rows)| rows.nrows()).sum();
        eprintln!(
            "{heuristic}: {} trajectories, {sample_count} samples in {:.2} ms",
            files.len(),
            elapsed.as_secs_f64() * 1e3
        );
        for ((name, _), cuts) in files.iter().zip(&all_cuts) {
            counts.push(cuts.count());
            if let Some(truth) = boundaries.and_then(|b| b.get(name)) {
                for &boundary in truth {
                    total += 1;
                    if cuts.interior().iter().any(|&c| c.abs_diff(boundary) <= 2) {
                        hit += 1;
                    }
                }
            }
        }
        let mean = counts.iter().sum::<usize>() as f64 / counts.len() as f64;
        let range = format!(
            "{}-{}",
            counts.iter().min().unwrap(),
            counts.iter().max().unwrap()
        );
        let counts: Vec<String> = counts.iter().map(usize::to_string).collect();
        let recall = if boundaries.is_some() {
            format!(" {hit}/{total} = {:.2} |", hit as f64 / total as f64)
        } else {
            String::new()
        };
        println!(
            "| `{heuristic}` | {} | {mean:.1} | {range} |{recall}",
            counts.join(" | ")
        );
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn Error>> {
    let mut args = std::env::args().skip(1);
    // The data directory: the first argument, else `PROBS_DATASETS`, else `shared/datasets`
    // beside the workspace (where the project keeps it).
    let root = args
        .next()
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("PROBS_DATASETS").map(PathBuf::from))
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/datasets"));
    if !root.join("mocap6").is_dir() {
        return Err(format!(
            "no real data under {}: give the datasets directory as the first argument",
            root.display()
        )
        .into());
    }
    let mut heuristics = vec![
        Heuristic::zero_velocity(),
        Heuristic::curvature(),
        Heuristic::velocity_extrema(),
        Heuristic::low_velocity(),
    ];
    for spec in args {
        heuristics.push(spec.parse()?);
    }
    let mocap = read_dir(&root.join("mocap6/fps10"))?;
    let boundaries = read_boundaries(&root.join("mocap6/segments.csv"))?;
    let rows: Vec<String> = mocap
        .iter()
        .map(|(name, rows)| format!("{name} {}", rows.nrows()))
        .collect();
    println!(
        "smoothing: {:?} (crate default: Gaussian sigma = 2 samples; env SIGMA overrides), min_gap = 3 samples",
        smoothing()
    );
    println!("mocap6 fps10 (file rows): {}", rows.join(", "));
    report(
        "mocap6, 10 fps, 12 joint channels (true boundaries within ±2 rows)",
        &mocap,
        Some(&boundaries),
        &heuristics,
    )?;
    let handwriting = read_dir(&root.join("fda_handwriting/replications"))?;
    report(
        "fda cursive words, 1401 samples, x-y pen tip",
        &handwriting,
        None,
        &heuristics,
    )?;
    Ok(())
}
