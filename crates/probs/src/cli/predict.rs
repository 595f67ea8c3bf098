//! `probs predict`: segment and label new demonstrations with a learned library
//! ([`probseg::Library::segment`]), as `probs segment` writes its results.

use super::CutOptions;
use clap::Args;
use probseg::{Library, Model, TrajectorySegmentation};
use serde_json::json;
use std::path::PathBuf;

/// The arguments of `probs predict`.
#[derive(Args)]
pub struct PredictArgs {
    /// The library (`library.json`, or `.bin`).
    #[arg(long)]
    pub library: PathBuf,
    /// CSV or .npy files, or directories of them (sorted by name).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Output directory, replaced whole when the run succeeds: it must be new, empty, or an
    /// earlier `predict` result (holding `report.json`); never a `segment` result, whose
    /// library it would delete.
    #[arg(long)]
    pub out: PathBuf,
    /// Where the candidate cuts come from.
    #[command(flatten)]
    pub cuts: CutOptions,
    /// No summary.
    #[arg(long)]
    pub quiet: bool,
}

/// The file that marks a folder as an earlier `probs predict` result.
const MARKERS: &[&str] = &["report.json"];

/// Runs `probs predict`: writes `segmentation.csv`, `report.json` and `plots/` to `--out`.
pub fn run(args: &PredictArgs) -> Result<(), String> {
    // Written whole or not at all, and never over a folder of other files (refused before any
    // work).
    crate::cli_values::check_out(
        &args.out,
        &args.cuts.read_with(&args.library, &args.inputs),
        MARKERS,
    )?;
    // A `segment` result holds `report.json` too, and its library: replacing it whole would
    // delete the library (perhaps the one given as `--library`).
    let library_file = args.out.join("library.json");
    if library_file.exists() {
        return Err(format!(
            "--out {}: it holds library.json, a `probs segment` result, which predict would replace whole; choose another folder",
            args.out.display()
        ));
    }
    let library = Library::load(&args.library).map_err(|e| e.to_string())?;
    let trajectories = super::load(&library, &args.inputs)?;
    let cuts = super::candidates(&library, &args.cuts, &trajectories, true)?;
    let mut segmentations: Vec<TrajectorySegmentation> = Vec::with_capacity(trajectories.len());
    let mut demonstrations = Vec::with_capacity(trajectories.len());
    for (index, (trajectory, cuts)) in trajectories.iter().zip(&cuts).enumerate() {
        let (_, segmented) = library
            .predict(trajectory, index, Some(cuts))
            .map_err(|e| e.to_string())?;
        let probabilities = segmented.segment_probabilities();
        let segments: Vec<_> = segmented
            .segmentation
            .segments
            .iter()
            .zip(&probabilities)
            .map(|(s, p)| {
                json!({"start": s.start, "end": s.end, "primitive": s.primitive, "probabilities": p})
            })
            .collect();
        demonstrations.push(json!({
            "file": trajectory.name,
            "rows": trajectory.len(),
            "log_likelihood": segmented.segmentation.log_likelihood,
            "candidates": cuts.interior(),
            "cuts": segmented.segmentation.cuts,
            "segments": segments,
        }));
        segmentations.push(segmented.segmentation);
    }
    let names: Vec<String> = trajectories.iter().map(|t| t.name.clone()).collect();
    let model = Model {
        library,
        segmentations,
    };
    let folder = probseg::io::ResultFolder::new(&args.out, MARKERS).map_err(|e| e.to_string())?;
    let staging = folder.path().to_path_buf();
    let plots = staging.join("plots");
    std::fs::create_dir_all(&plots).map_err(|e| format!("{}: {e}", plots.display()))?;
    super::write(
        &staging.join("segmentation.csv"),
        probseg::segmentation_csv(&names, &model).as_bytes(),
    )?;
    let report = json!({
        "library": args.library.display().to_string(),
        "heuristics": if args.cuts.heuristics.is_empty() { &model.library.application.heuristics } else { &args.cuts.heuristics },
        "log_likelihood": model.segmentations.iter().map(|s| s.log_likelihood).sum::<f64>(),
        "demonstrations": demonstrations,
    });
    super::write(
        &staging.join("report.json"),
        serde_json::to_string_pretty(&report)
            .map_err(|e| e.to_string())?
            .as_bytes(),
    )?;
    for (i, trajectory) in trajectories.iter().enumerate() {
        let svg = probseg::plots::trajectory_svg(trajectory, cuts[i].interior(), &model, i);
        super::write(
            &plots.join(format!("trajectory_{i:03}_{}.svg", super::stem(trajectory))),
            svg.as_bytes(),
        )?;
    }
    super::write(
        &plots.join("primitives.svg"),
        probseg::plots::primitives_svg(&trajectories, &model).as_bytes(),
    )?;
    folder.commit().map_err(|e| e.to_string())?;
    if !args.quiet {
        let segments: usize = model.segmentations.iter().map(|s| s.segments.len()).sum();
        eprintln!(
            "probs: {} trajectories, {segments} segments, log-likelihood {:.4e} -> {}",
            trajectories.len(),
            report["log_likelihood"].as_f64().unwrap_or(f64::NAN),
            args.out.display()
        );
    }
    Ok(())
}
