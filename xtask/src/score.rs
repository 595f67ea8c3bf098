//! `cargo xtask score`: ProbS with one set of settings on every task with ground truth, one
//! line per task (boundary F1, cuts kept, library size, bits against EM-GMM, seconds). The
//! quick loop for trying a setting before a full `reproduce-paper` or `sweep`. With
//! `--synthetic`, the generators with an exact answer instead (their own candidate cuts, so
//! boundary F1 1 is reachable), over generator seeds, with per-sample label scores.

use crate::exact::ExactDraw;
use crate::tasks::{BUILT_IN, Cell, EXACT, TOLERANCE, fit_from_truth, prepare, score, truth_tasks};
use datasets::Task;
use probs::{Params, Trajectory};
use segment_graph::Cuts;
use std::path::PathBuf;

/// Settings from `spec`: inline JSON (starting with `{`) or the path of a JSON file; missing
/// fields take the defaults of [`Params`].
pub(crate) fn params_from(spec: Option<&str>) -> Result<Params, String> {
    let Some(spec) = spec else {
        return Ok(Params::default());
    };
    let text = if spec.trim_start().starts_with('{') {
        spec.to_string()
    } else {
        std::fs::read_to_string(spec).map_err(|e| format!("{spec}: {e}"))?
    };
    let params: Params = serde_json::from_str(&text).map_err(|e| format!("{spec}: {e}"))?;
    params.validate().map_err(|e| format!("{spec}: {e}"))?;
    Ok(params)
}

/// Runs ProbS with `params` on the selected tasks and prints one line per task.
pub fn run(
    data_dir: Option<PathBuf>,
    only: Option<&str>,
    params: &Params,
    oracle: bool,
    seeds: u64,
    heuristic: Option<&str>,
) -> Result<(), String> {
    if seeds == 0 {
        return Err("--seeds: at least 1".into());
    }
    let chosen = heuristic;
    let data_dir = data_dir.or_else(datasets::default_data_dir);
    println!(
        "settings: {}",
        serde_json::to_string(params).map_err(|e| e.to_string())?
    );
    let (mut means, mut drew_seeds) = (Vec::new(), false);
    for (index, (task, heuristic, add_truth)) in truth_tasks(data_dir.as_deref())
        .into_iter()
        .enumerate()
        .filter(|(_, (t, ..))| only.is_none_or(|o| t.name.contains(o)))
    {
        // A heuristic given on the command line replaces the task's, without the true cuts.
        let (heuristic, add_truth) = match chosen {
            Some(spec) => (spec, false),
            None => (heuristic, add_truth),
        };
        if chosen.is_some() {
            println!("{}: candidates from `{heuristic}`", task.name);
        }
        let (trajectories, cuts) = prepare(&task, heuristic, add_truth)?;
        let candidates =
            cuts.iter().map(|c| c.interior().len()).sum::<usize>() as f64 / cuts.len() as f64;
        let truth = crate::tasks::mean_true_cuts(&task);
        let Cell {
            f1,
            precision,
            recall,
            cuts: kept,
            primitives,
            bits_ratio,
            log_likelihood,
            objective,
            seconds,
            nmi,
            hamming,
            hamming_floor,
            shifted,
        } = score(&task, &trajectories, &cuts, params)?;
        let nmi_text = nmi.map_or(String::new(), |v| format!("  NMI {v:.3}"))
            + &hamming.map_or(String::new(), |v| format!("  Hamming {v:.3}"))
            + &hamming_floor.map_or(String::new(), |v| {
                format!(" (at least {v:.3} with that many labels)")
            });
        let shifted_text = match shifted {
            Some((f1, shift)) if shift != 0 => format!(" (shifted by {shift:+}: {f1:.3})"),
            _ => String::new(),
        };
        let contained = crate::tasks::candidate_recall(&task, &cuts).map_or(String::new(), |r| {
            format!(" ({:.0} % of the truth)", 100.0 * r)
        });
        println!(
            "{:<40} F1 {f1:.3}{shifted_text} (P {precision:.2} R {recall:.2})  cuts {kept:.1} of {candidates:.1}{contained} (truth {truth:.1})  K {primitives}{nmi_text}  bits x{bits_ratio:.2}  log p {log_likelihood:.4e}  objective {objective:.4e}  {seconds:.1} s",
            task.name
        );
        // The same task drawn from the other generator seeds.
        let mut scores = vec![f1];
        let mut nmis = vec![nmi];
        let mut objectives = vec![objective];
        let mut sizes = vec![(primitives, kept)];
        let mut oracles = Vec::new();
        if oracle {
            oracles.push(oracle_line(&task, &trajectories, &cuts, params)?);
        }
        if let Some(&(generate, _, name)) = BUILT_IN.get(index) {
            for seed in 2..=seeds {
                let drawn = generate(seed);
                if drawn.name != name || task.name != name {
                    return Err(format!(
                        "xtask: the built-in generator {index} makes {} and {}, not {name}",
                        task.name, drawn.name
                    ));
                }
                let (trajectories, cuts) = prepare(&drawn, heuristic, add_truth)?;
                let drawn_cell = score(&drawn, &trajectories, &cuts, params)?;
                scores.push(drawn_cell.f1);
                nmis.push(drawn_cell.nmi);
                objectives.push(drawn_cell.objective);
                sizes.push((drawn_cell.primitives, drawn_cell.cuts));
                if oracle {
                    oracles.push(oracle_line(&drawn, &trajectories, &cuts, params)?);
                }
            }
        }
        if scores.len() > 1 {
            let mean = scores.iter().sum::<f64>() / scores.len() as f64;
            let list: Vec<String> = scores.iter().map(|f| format!("{f:.2}")).collect();
            let nmi_text = if nmis.iter().all(Option::is_some) {
                let values: Vec<f64> = nmis.iter().flatten().copied().collect();
                let list: Vec<String> = values.iter().map(|v| format!("{v:.2}")).collect();
                format!(
                    "  NMI {}  mean {:.3}",
                    list.join(" "),
                    values.iter().sum::<f64>() / values.len() as f64
                )
            } else {
                String::new()
            };
            let objective_list: Vec<String> =
                objectives.iter().map(|o| format!("{o:.4e}")).collect();
            let k_list: Vec<String> = sizes.iter().map(|(k, _)| k.to_string()).collect();
            let cut_list: Vec<String> = sizes.iter().map(|(_, c)| format!("{c:.1}")).collect();
            println!(
                "{:<40} F1 over seeds 1..={seeds}: {}  mean {mean:.3}{nmi_text}  K {}  cuts {}  objective {}",
                "",
                list.join(" "),
                k_list.join(" "),
                cut_list.join(" "),
                objective_list.join(" ")
            );
        }
        drew_seeds |= scores.len() > 1;
        means.push(scores.iter().sum::<f64>() / scores.len() as f64);
        for (seed, lines) in oracles.iter().enumerate() {
            for line in lines {
                println!("{:<40} seed {}: {line}", "", seed + 1);
            }
        }
    }
    if means.len() > 1 {
        println!(
            "mean F1 over the tasks{}: {:.3}",
            if drew_seeds {
                " (built-in ones averaged over their seeds first)"
            } else {
                ""
            },
            means.iter().sum::<f64>() / means.len() as f64
        );
    }
    Ok(())
}

/// The objective of the true segmentation of `task` (snapped to the nearest candidate within
/// the tolerance): a library learned on it, before and after EM, one line each.
fn oracle_line(
    task: &Task,
    trajectories: &[Trajectory],
    cuts: &[Cuts],
    params: &Params,
) -> Result<Vec<String>, String> {
    let describe = |what: &str, iterations: usize, fit: &probs::Fit| {
        let scores = crate::tasks::cell(task, fit, 0.0);
        format!(
            "from {what}, {iterations:>2} iterations: F1 {:.3}  K {}{}  MAP cuts {:.1}  log p {:.4e}  objective {:.4e}",
            scores.f1,
            fit.probs.library.len(),
            scores
                .nmi
                .map_or(String::new(), |v| format!("  NMI {v:.3}")),
            fit.probs.mean_cuts(),
            fit.probs.log_likelihood(),
            fit.objective
        )
    };
    let mut lines = Vec::new();
    for iterations in [0, params.em.max_iterations] {
        let fit = fit_from_truth(task, trajectories, cuts, params, iterations)?;
        lines.push(describe("truth", iterations, &fit));
    }
    Ok(lines)
}

/// Runs ProbS with `params` on the generators with an exact answer ([`EXACT`]) for seeds
/// `1..=seeds` and prints per task and seed: boundary F1 (tolerance [`TOLERANCE`]), cuts kept
/// against the truth, library size against the number of true labels, per-sample label NMI and
/// Hungarian Hamming distance, the objective `log p`; with `oracle`, also the objective of the
/// truth and of EM started from it, and whether the answer reaches the latter. Then a mean line
/// per task.
pub fn run_synthetic(params: &Params, oracle: bool, seeds: u64) -> Result<(), String> {
    if seeds == 0 {
        return Err("--seeds: at least 1".into());
    }
    println!(
        "settings: {}  (boundary tolerance {TOLERANCE} rows)",
        serde_json::to_string(params).map_err(|e| e.to_string())?
    );
    for (generate, name) in EXACT {
        let mut rows: Vec<[f64; 4]> = Vec::new();
        let mut reached = 0;
        for seed in 1..=seeds {
            let draw = ExactDraw::new(generate, name, seed, params, oracle)?;
            let mut line = format!(
                "{name:<21} seed {seed}: F1 {:.3}  cuts {:.2} (truth {:.2})  K {} (truth {})  NMI {:.3}  Hamming {:.3}  log p {:.5e}  {:.1} s",
                draw.f1,
                draw.cuts,
                draw.true_cuts,
                draw.primitives,
                draw.true_primitives,
                draw.nmi,
                draw.hamming,
                draw.log_likelihood,
                draw.seconds
            );
            // Compared by the objective the search maximises (for the semi-Markov model it
            // includes the library's cost), not by log p.
            if let (Some((truth, em)), Some(reaches)) = (draw.truth, draw.reaches()) {
                reached += usize::from(reaches);
                line += &format!(
                    "\n{:<29} objective: answer {:.5e}  truth {truth:.5e}  EM from truth {em:.5e}  answer {}",
                    "",
                    draw.answer,
                    if reaches { "reaches it" } else { "BELOW it" }
                );
            }
            println!("{line}");
            rows.push([draw.f1, draw.nmi, draw.hamming, draw.primitives as f64]);
        }
        let mean = |column: usize| rows.iter().map(|r| r[column]).sum::<f64>() / rows.len() as f64;
        println!(
            "{name:<21} mean over seeds 1..={seeds}: F1 {:.3}  NMI {:.3}  Hamming {:.3}  K {:.1}{}",
            mean(0),
            mean(1),
            mean(2),
            mean(3),
            if oracle {
                format!("  answer reaches EM from truth {reached}/{seeds}")
            } else {
                String::new()
            }
        );
    }
    Ok(())
}
