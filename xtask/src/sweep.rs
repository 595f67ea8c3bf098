//! `cargo xtask sweep`: ProbS over a grid of the settings that matter most (strength of the cut
//! prior × covariance regularisation, for each start), on tasks with ground truth; writes
//! `SWEEP.md` with tables and SVG heat maps (issue 10's sensitivity study).

use crate::reproduce::prepare;
use datasets::Task;
use plotters::prelude::*;
use probs::{Params, Start, Trajectory};
use segment_graph::Cuts;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// ProbS's scores on one task with one set of settings.
pub(crate) struct Cell {
    pub f1: f64,
    pub precision: f64,
    pub recall: f64,
    pub cuts: f64,
    pub primitives: usize,
    pub bits_ratio: f64,
    pub log_likelihood: f64,
    pub seconds: f64,
}

/// Fits ProbS with `params` and scores it against the task's true cuts.
pub(crate) fn score(
    task: &Task,
    trajectories: &[Trajectory],
    cuts: &[Cuts],
    params: &Params,
) -> Result<Cell, String> {
    let started = Instant::now();
    let fit = params.fit(trajectories, cuts).map_err(|e| e.to_string())?;
    let seconds = started.elapsed().as_secs_f64();
    if std::env::var_os("XTASK_HISTORY").is_some() {
        eprintln!("kept start {:?}", fit.start);
        for it in &fit.history {
            eprintln!(
                "  it {:>2}: log p {:.5e}  K {:>2}  cuts {:.2}  {}",
                it.iteration,
                it.log_likelihood,
                it.primitives,
                it.active_cuts.iter().sum::<usize>() as f64 / it.active_cuts.len() as f64,
                it.note.as_deref().unwrap_or("")
            );
        }
    }
    Ok(cell(task, &fit, seconds))
}

/// The scores of a fit that took `seconds` against the task's true cuts.
pub(crate) fn cell(task: &Task, fit: &probs::Fit, seconds: f64) -> Cell {
    let boundary =
        crate::reproduce::boundary_scores(task, fit.probs.segmentations.iter().map(|s| &s.cuts));
    let bits = |m: &probs::Model| {
        m.segmentations
            .iter()
            .map(|s| probs::encoding_bits(s.segments.len(), m.library.len()))
            .sum::<f64>()
    };
    Cell {
        f1: boundary.f1,
        precision: boundary.precision,
        recall: boundary.recall,
        cuts: fit.probs.mean_cuts(),
        primitives: fit.probs.library.len(),
        bits_ratio: bits(&fit.probs) / bits(&fit.baseline).max(1.0),
        log_likelihood: fit.probs.log_likelihood(),
        seconds,
    }
}

fn heat_map(
    path: &Path,
    title: &str,
    rows: &[String],
    cols: &[String],
    values: &[Vec<f64>],
    lo: f64,
    hi: f64,
) -> Result<(), String> {
    // The label column is as wide as the longest row label (about 7 px a character).
    let left = rows
        .iter()
        .map(|r| 20 + 7 * r.chars().count() as i32)
        .max()
        .unwrap_or(0)
        .max(120);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(
            &mut svg,
            (
                left as u32 + 110 * cols.len() as u32,
                90 + 50 * rows.len() as u32,
            ),
        )
        .into_drawing_area();
        let draw = || -> Result<(), Box<dyn std::error::Error>> {
            root.fill(&WHITE)?;
            root.draw(&Text::new(title.to_string(), (10, 10), ("sans-serif", 16)))?;
            for (j, c) in cols.iter().enumerate() {
                root.draw(&Text::new(
                    c.clone(),
                    (left + 110 * j as i32 + 10, 40),
                    ("sans-serif", 12),
                ))?;
            }
            for (i, r) in rows.iter().enumerate() {
                let y = 60 + 50 * i as i32;
                root.draw(&Text::new(r.clone(), (10, y + 18), ("sans-serif", 12)))?;
                for (j, v) in values[i].iter().enumerate() {
                    let x = left + 110 * j as i32;
                    let t = ((v - lo) / (hi - lo)).clamp(0.0, 1.0);
                    let colour = RGBColor((255.0 * (1.0 - t)) as u8, (200.0 * t + 55.0) as u8, 90);
                    root.draw(&Rectangle::new(
                        [(x, y), (x + 105, y + 45)],
                        colour.filled(),
                    ))?;
                    root.draw(&Text::new(
                        format!("{v:.2}"),
                        (x + 30, y + 16),
                        ("sans-serif", 14),
                    ))?;
                }
            }
            root.present()?;
            Ok(())
        };
        draw().map_err(|e| e.to_string())?;
    }
    probs::io::write_atomic(path, svg.as_bytes()).map_err(|e| e.to_string())
}

/// Runs the sweep and writes `out/SWEEP.md`.
pub fn run(quick: bool, data_dir: Option<PathBuf>, out: &Path) -> Result<(), String> {
    std::fs::create_dir_all(out.join("figures")).map_err(|e| format!("{}: {e}", out.display()))?;
    let data_dir = data_dir.or_else(datasets::default_data_dir);
    // Loaded once: the grid runs on two of them, the one-at-a-time table on all.
    let all = crate::score::truth_tasks(data_dir.as_deref());
    let mut tasks: Vec<(Task, &str, bool)> = all
        .iter()
        .filter(|(t, ..)| t.name == "writing" || t.name == "real_letter_words")
        .cloned()
        .collect();
    // Prior strength κ: 0 is the paper's neutral p_c = 0.5, 1 the default (BIC per segment).
    let priors: Vec<f64> = if quick {
        vec![0.0, 1.0]
    } else {
        vec![0.0, 0.5, 1.0, 2.0, 4.0]
    };
    let regularizations: Vec<f64> = if quick {
        vec![1e-3]
    } else {
        vec![3e-4, 1e-3, 3e-3, 1e-2]
    };
    let starts = [Start::AllCuts, Start::Best];
    let mut report = format!(
        "# ProbS sensitivity sweep\n\nGenerated by `cargo xtask sweep`. Rows: prior strength κ (each segment costs κ·(D·B/2)·ln n̄ nats; κ = 0 is the paper's neutral p_c = 0.5); columns: covariance regularisation (fraction of the data variance). Boundary F1 at ±3 rows; bits relative to the EM-GMM baseline (lower is better).\n\n",
    );
    for (task, heuristic, add_truth) in &mut tasks {
        if quick {
            task.demonstrations.truncate(9);
        }
        let (trajectories, cuts) = prepare(task, heuristic, *add_truth)?;
        for start in starts {
            eprintln!("xtask: sweep {} ({start:?})", task.name);
            let _ = writeln!(
                report,
                "## {} — start {start:?}\n\n| κ \\ reg | {} |\n|---|{}",
                task.name,
                regularizations
                    .iter()
                    .map(|r| format!("{r:e}"))
                    .collect::<Vec<_>>()
                    .join(" | "),
                "---|".repeat(regularizations.len())
            );
            let mut f1 = Vec::new();
            let mut ratio = Vec::new();
            for &p in &priors {
                let mut line = format!("| {p} |");
                let (mut f1_row, mut ratio_row) = (Vec::new(), Vec::new());
                for &r in &regularizations {
                    let params = Params::default()
                        .prior_strength(p)
                        .regularization(r)
                        .start(start)
                        .max_iterations(if quick { 5 } else { 30 });
                    let cell = score(task, &trajectories, &cuts, &params)?;
                    let _ = write!(
                        line,
                        " F1 {:.2} (R {:.2}), {:.1} cuts, K {}, bits ×{:.2}, log p {:.3e}, {:.0} s |",
                        cell.f1,
                        cell.recall,
                        cell.cuts,
                        cell.primitives,
                        cell.bits_ratio,
                        cell.log_likelihood,
                        cell.seconds
                    );
                    f1_row.push(cell.f1);
                    ratio_row.push(cell.bits_ratio);
                }
                let _ = writeln!(report, "{line}");
                f1.push(f1_row);
                ratio.push(ratio_row);
            }
            let slug = format!(
                "{}_{start:?}",
                task.name
                    .to_lowercase()
                    .replace(|c: char| !c.is_ascii_alphanumeric(), "_")
            );
            let rows: Vec<String> = priors.iter().map(|p| format!("κ {p}")).collect();
            let cols: Vec<String> = regularizations
                .iter()
                .map(|r| format!("reg {r:e}"))
                .collect();
            heat_map(
                &out.join("figures").join(format!("sweep_{slug}_f1.svg")),
                &format!("{} ({start:?}): boundary F1", task.name),
                &rows,
                &cols,
                &f1,
                0.0,
                1.0,
            )?;
            heat_map(
                &out.join("figures").join(format!("sweep_{slug}_bits.svg")),
                &format!("{} ({start:?}): bits / EM-GMM bits", task.name),
                &rows,
                &cols,
                &ratio,
                1.0,
                0.0,
            )?;
            let _ = writeln!(
                report,
                "\n![F1](figures/sweep_{slug}_f1.svg) ![bits](figures/sweep_{slug}_bits.svg)\n"
            );
        }
    }
    if !quick {
        report.push_str(&one_at_a_time(
            &all,
            &variants(false),
            &out.join("figures").join("sweep_one_at_a_time_f1.svg"),
        )?);
    }
    probs::io::write_atomic(&out.join("SWEEP.md"), report.as_bytes()).map_err(|e| e.to_string())?;
    eprintln!("xtask: wrote {}", out.join("SWEEP.md").display());
    Ok(())
}

/// The variants of the one-at-a-time table: the defaults, the paper taken literally, and one
/// changed setting each. `short` keeps the rows that explain the defaults (for the REPORT).
pub(crate) fn variants(short: bool) -> Vec<(&'static str, Params)> {
    let defaults = Params::default();
    let mut rows: Vec<(&'static str, Params, bool)> = vec![
        ("defaults", defaults.clone(), true),
        (
            "the paper taken literally (p_c 0.5, c = 1, width 1, absolute, all-cuts start)",
            defaults
                .clone()
                .prior_strength(0.0)
                .likelihood_weight(Some(1.0))
                .basis_width(1.0)
                .translation_invariant(false)
                .start(Start::AllCuts),
            true,
        ),
        (
            "likelihood weight c = 1 (not calibrated)",
            defaults.clone().likelihood_weight(Some(1.0)),
            true,
        ),
        (
            "κ = 0 (p_c = 0.5, the paper)",
            defaults.clone().prior_strength(0.0),
            true,
        ),
        ("κ = 0.5", defaults.clone().prior_strength(0.5), false),
        ("κ = 2", defaults.clone().prior_strength(2.0), true),
        ("κ = 4", defaults.clone().prior_strength(4.0), false),
        ("basis width 1", defaults.clone().basis_width(1.0), true),
        ("basis width 0.7", defaults.clone().basis_width(0.7), false),
        ("6 basis functions", defaults.clone().basis_count(6), false),
        ("12 basis functions", defaults.clone().basis_count(12), true),
        ("noise 1e-2", defaults.clone().noise(1e-2), false),
        (
            "regularisation 1e-2",
            defaults.clone().regularization(1e-2),
            false,
        ),
        (
            "absolute segments",
            defaults.clone().translation_invariant(false),
            true,
        ),
        (
            "start all-cuts only (the paper)",
            defaults.clone().start(Start::AllCuts),
            true,
        ),
        (
            "start all-segments only",
            defaults.clone().start(Start::AllSegments),
            false,
        ),
        (
            "start random-segmentation only",
            defaults.clone().start(Start::RandomSegmentation),
            false,
        ),
        (
            "start annealed (deterministic annealing)",
            defaults.clone().start(Start::Annealed),
            false,
        ),
        ("8 restarts", defaults.clone().restarts(8), true),
        (
            "split likelihood, κ = 2",
            defaults
                .clone()
                .likelihood(probs::Likelihood::Split)
                .prior_strength(2.0),
            true,
        ),
        (
            "covariance prior n₀ = 50",
            defaults.clone().covariance_prior(50.0),
            false,
        ),
        (
            "covariance prior n₀ = 50, critical value 0.752 (α = 0.05)",
            defaults
                .clone()
                .covariance_prior(50.0)
                .critical_value(0.752),
            true,
        ),
        (
            "G-means split test from the best of 10 2-means",
            defaults.clone().gmeans_split_starts(10),
            false,
        ),
        (
            "G-means on mean shapes",
            defaults.clone().gmeans_on_shapes(true),
            false,
        ),
        (
            "BIC cost of the library",
            defaults.clone().library_penalty(true),
            true,
        ),
        ("learned noise", defaults.clone().learn_noise(true), false),
        (
            "joint likelihood, κ = 0",
            defaults
                .clone()
                .likelihood(probs::Likelihood::Joint)
                .prior_strength(0.0),
            false,
        ),
    ];
    rows.retain(|(.., keep)| !short || *keep);
    rows.into_iter()
        .map(|(name, params, _)| (name, params))
        .collect()
}

/// The defaults against one change at a time ([`variants`]), on every task with ground truth:
/// boundary F1, cuts kept per trajectory, library size and bits against EM-GMM per task, and
/// the mean F1; with a heat map of the F1 per variant and task written to `figure`.
pub(crate) fn one_at_a_time(
    tasks: &[(Task, &str, bool)],
    variants: &[(&str, Params)],
    figure: &Path,
) -> Result<String, String> {
    let prepared: Vec<(&Task, Vec<Trajectory>, Vec<Cuts>)> = tasks
        .iter()
        .map(|(task, heuristic, add_truth)| {
            prepare(task, heuristic, *add_truth).map(|(t, c)| (task, t, c))
        })
        .collect::<Result<_, _>>()?;
    let mut text = String::from(
        "## One change at a time\n\nEach row changes one setting of the defaults. Per task: boundary F1 / cuts kept per trajectory / library size / bits ÷ EM-GMM bits.\n\n| variant | mean F1 |",
    );
    for (task, ..) in &prepared {
        let _ = write!(text, " {} |", task.name);
    }
    let _ = writeln!(text, "\n|---|---|{}", "---|".repeat(prepared.len()));
    let mut f1 = Vec::with_capacity(variants.len());
    for (name, params) in variants {
        eprintln!("xtask: sweep, {name}");
        let mut cells = String::new();
        let mut total = 0.0;
        let mut row = Vec::with_capacity(prepared.len());
        for (task, trajectories, cuts) in &prepared {
            let cell = score(task, trajectories, cuts, params)?;
            total += cell.f1;
            row.push(cell.f1);
            let _ = write!(
                cells,
                " {:.2} / {:.1} / {} / {:.2} |",
                cell.f1, cell.cuts, cell.primitives, cell.bits_ratio
            );
        }
        let _ = writeln!(
            text,
            "| {name} | {:.3} |{cells}",
            total / prepared.len() as f64
        );
        f1.push(row);
    }
    let rows: Vec<String> = variants.iter().map(|(name, _)| short_name(name)).collect();
    let cols: Vec<String> = prepared.iter().map(|(t, ..)| t.name.clone()).collect();
    heat_map(
        figure,
        "boundary F1, one change at a time",
        &rows,
        &cols,
        &f1,
        0.0,
        1.0,
    )?;
    let name = figure
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let _ = writeln!(text, "\n![F1 per variant and task](figures/{name})\n");
    Ok(text)
}

/// A variant's name up to its first parenthesis, for the heat map's rows.
fn short_name(name: &str) -> String {
    name.split(" (").next().unwrap_or(name).to_string()
}
