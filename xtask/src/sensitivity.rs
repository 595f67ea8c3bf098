//! The one-at-a-time sensitivity table (the defaults against one changed setting each, on
//! every task with ground truth), which `cargo xtask sweep` writes in full and
//! `reproduce-paper` in short, and the SVG heat maps of both.

use crate::tasks::{prepare, score};
use datasets::Task;
use plotters::prelude::*;
use probs::{Params, SegmentModel, Start, Trajectory};
use segment_graph::Cuts;
use std::fmt::Write as _;
use std::path::Path;

/// An SVG heat map of `values` (one row per entry of `rows`, one column per entry of `cols`),
/// coloured from `lo` (red) to `hi` (green), written to `path`.
pub(crate) fn heat_map(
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

/// The variants of the one-at-a-time table: the defaults, the paper taken literally, and one
/// changed setting each. `short` keeps the REPORT's rows: the paper's model and the paper
/// taken literally, and two semi-Markov variants that take well under a minute over the tasks
/// (`c = 1` and `κ = 0` keep most cuts and take several minutes each; they are in `cargo xtask
/// sweep`, and the paper-literal row shows both with the paper's model).
pub(crate) fn variants(short: bool) -> Vec<(&'static str, Params)> {
    let defaults = Params::default();
    let mut rows: Vec<(&'static str, Params, bool)> = vec![
        ("defaults", defaults.clone(), true),
        (
            "the paper's model (independent segments, G-means sizes the library)",
            defaults.clone().model(SegmentModel::Paper),
            true,
        ),
        (
            "the paper taken literally (its model, p_c 0.5, c = 1, width 1, absolute, all-cuts start)",
            defaults
                .clone()
                .model(SegmentModel::Paper)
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
            false,
        ),
        (
            "κ = 0 (p_c = 0.5, the paper)",
            defaults.clone().prior_strength(0.0),
            false,
        ),
        ("κ = 0.5", defaults.clone().prior_strength(0.5), false),
        ("κ = 2", defaults.clone().prior_strength(2.0), false),
        ("κ = 4", defaults.clone().prior_strength(4.0), false),
        ("basis width 1", defaults.clone().basis_width(1.0), false),
        ("basis width 0.7", defaults.clone().basis_width(0.7), false),
        ("6 basis functions", defaults.clone().basis_count(6), false),
        (
            "12 basis functions",
            defaults.clone().basis_count(12),
            false,
        ),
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
        ("8 restarts", defaults.clone().restarts(8), false),
        (
            "split likelihood, κ = 2",
            defaults
                .clone()
                .likelihood(probs::Likelihood::Split)
                .prior_strength(2.0),
            false,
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
            false,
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
            false,
        ),
        ("learned noise", defaults.clone().learn_noise(true), false),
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
    known: &std::collections::BTreeMap<String, crate::tasks::Cell>,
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
    for (index, (name, params)) in variants.iter().enumerate() {
        crate::progress::say(format!(
            "one change at a time, variant {} of {}: {name}",
            index + 1,
            variants.len()
        ));
        let started = std::time::Instant::now();
        let mut cells = String::new();
        let mut total = 0.0;
        let mut row = Vec::with_capacity(prepared.len());
        for (task, trajectories, cuts) in &prepared {
            let cell = match known.get(&task.name) {
                Some(cell) if *name == "defaults" => cell.clone(),
                _ => score(task, trajectories, cuts, params)?,
            };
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
        crate::progress::say(format!(
            "one change at a time, variant {} of {}: {:.0} s",
            index + 1,
            variants.len(),
            started.elapsed().as_secs_f64()
        ));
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
