//! The REPORT's section "Built-in tasks over generator seeds", and the [`Draw`] it shares with
//! the task sections: one draw of a task under ProbS's objective, the true segmentation beside
//! the answers of the defaults and of the annealed start.

use crate::progress::say;
use crate::tasks::{BUILT_IN, Cell, boundary_scores, cell, fit_from_truth, prepare, score};
use datasets::Task;
use probs::{Fit, Params, Trajectory};
use segment_graph::Cuts;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::time::Instant;

/// The objective and boundary F1 of one fit's most probable segmentations.
#[derive(Clone, Copy)]
pub(crate) struct Scored {
    pub(crate) objective: f64,
    pub(crate) f1: f64,
}

impl Scored {
    fn of(task: &Task, fit: &Fit) -> Self {
        Self {
            objective: fit.objective,
            f1: boundary_scores(task, fit.probs.segmentations.iter().map(|s| &s.cuts)).f1,
        }
    }
}

/// One draw of a task with ground truth under ProbS's objective: the true segmentation (no
/// EM), EM started from it, and the answers of the defaults and of the annealed start.
pub(crate) struct Draw {
    pub(crate) truth: Scored,
    /// EM (the defaults' iterations and library moves) started from the true segmentation.
    pub(crate) after: Scored,
    pub(crate) truth_primitives: usize,
    pub(crate) defaults: Cell,
    pub(crate) annealed: Cell,
    pub(crate) annealed_stopped: bool,
}

impl Draw {
    /// The truth's score and the annealed answer, beside the defaults' answer `defaults`.
    pub(crate) fn new(
        task: &Task,
        trajectories: &[Trajectory],
        cuts: &[Cuts],
        params: &Params,
        defaults: Cell,
    ) -> Result<Self, String> {
        let truth = fit_from_truth(task, trajectories, cuts, params, 0)?;
        let after = fit_from_truth(task, trajectories, cuts, params, params.em.max_iterations)
            .map_err(|e| format!("{}: EM from the truth: {e}", task.name))?;
        let started = Instant::now();
        let stage = crate::progress::Stage::new(format!("{}: annealed start", task.name));
        let annealing = params.clone().start(probs::Start::Annealed);
        let annealed = annealing
            .fit_with_progress(
                trajectories,
                cuts,
                &mut crate::progress::fit_reporter(&stage, &annealing),
            )
            .map_err(|e| format!("{}: annealed search: {e}", task.name))?;
        drop(stage);
        Ok(Self {
            truth: Scored::of(task, &truth),
            after: Scored::of(task, &after),
            truth_primitives: truth.probs.library.len(),
            defaults,
            annealed: cell(task, &annealed, started.elapsed().as_secs_f64()),
            annealed_stopped: annealed.ending == probs::Ending::Stopped,
        })
    }
}

/// Generator seeds of the built-in tasks in [`seed_table`] (seed 1 is the one of the sections).
const SEEDS: [u64; 3] = [1, 2, 3];

/// Boundary F1 (cuts kept per demonstration, library size) of the defaults and of the annealed
/// start on the built-in tasks generated with each of [`SEEDS`]: how much of a task's score is
/// its draw. A second table puts the objective of the true segmentation beside both answers'
/// on every draw: where an answer scores above the truth, the objective, not the search, is
/// what keeps ProbS from the truth.
pub(crate) fn seed_table(
    params: &Params,
    seed_one: &mut BTreeMap<String, Draw>,
) -> Result<(String, SeedSummary), String> {
    let mut summary = SeedSummary::new();
    let mut text = String::from(
        "## Built-in tasks over generator seeds\n\nBoundary F1 (cuts kept per demonstration, library size) with the task drawn from each generator seed; the sections above use seed 1.\n\n| task | settings |",
    );
    for seed in SEEDS {
        let _ = write!(text, " seed {seed} |");
    }
    text.push_str(" mean F1 |\n|---|---|");
    text.push_str(&"---|".repeat(SEEDS.len() + 1));
    text.push('\n');
    let mut objectives = String::from(
        "Under the objective ProbS maximises (`Fit::objective`: for the semi-Markov model the log-probability of the most probable labelled segmentations minus the library's BIC cost), on every draw: the true segmentation (cuts snapped to the nearest candidate, a library that G-means sizes from its segments, no EM), EM started from it, and the answers of the defaults and of the annealed start, each with the boundary F1 of its most probable segmentation in brackets. Where an answer below F1 0.95 scores above both columns from the truth, a better search would not find the truth: the objective prefers something else.\n\n| task | seed | truth | EM from the truth | defaults | annealed | highest |\n|---|---|---|---|---|---|---|\n",
    );
    for (generate, heuristic, _) in BUILT_IN {
        let mut draws = Vec::with_capacity(SEEDS.len());
        for seed in SEEDS {
            let task = generate(seed);
            say(format!(
                "generator seeds: {} drawn with seed {seed}",
                task.name
            ));
            let (trajectories, cuts) = prepare(&task, heuristic, false)?;
            // Seed 1's draw is the one the sections made.
            let reused = if seed == 1 {
                seed_one.remove(&task.name)
            } else {
                None
            };
            let draw = match reused {
                Some(draw) => draw,
                None => {
                    let defaults = score(&task, &trajectories, &cuts, params)
                        .map_err(|e| format!("{} seed {seed}: {e}", task.name))?;
                    Draw::new(&task, &trajectories, &cuts, params, defaults)?
                }
            };
            draws.push((task.name, draw));
        }
        let name = &draws[0].0;
        summary.insert(
            name.clone(),
            draws.iter().map(|(_, d)| d.defaults.clone()).collect(),
        );
        for (label, pick) in [
            ("defaults", (|d: &Draw| &d.defaults) as fn(&Draw) -> &Cell),
            ("start annealed", |d: &Draw| &d.annealed),
        ] {
            let _ = write!(text, "| {name} | {label} |");
            for (_, draw) in &draws {
                let cell = pick(draw);
                let _ = write!(
                    text,
                    " {:.2} ({:.1}, {}) |",
                    cell.f1, cell.cuts, cell.primitives
                );
            }
            let mean = draws.iter().map(|(_, d)| pick(d).f1).sum::<f64>() / SEEDS.len() as f64;
            let _ = writeln!(text, " {mean:.2} |");
        }
        for (seed, (name, draw)) in SEEDS.iter().zip(&draws) {
            let after = &draw.after;
            let (defaults, annealed) = (&draw.defaults, &draw.annealed);
            let truth_best = draw.truth.objective.max(after.objective);
            let highest = if crate::objectives::at_least(
                truth_best,
                defaults.objective.max(annealed.objective),
            ) {
                "from the truth"
            } else if crate::objectives::at_least(defaults.objective, annealed.objective) {
                "defaults"
            } else {
                "annealed"
            };
            let _ = writeln!(
                objectives,
                "| {name} | {seed} | {:.4e} ({:.2}) | {:.4e} ({:.2}) | {:.4e} ({:.2}) | {:.4e} ({:.2}) | {highest} |",
                draw.truth.objective,
                draw.truth.f1,
                after.objective,
                after.f1,
                defaults.objective,
                defaults.f1,
                annealed.objective,
                annealed.f1
            );
        }
    }
    text.push('\n');
    text.push_str(&objectives);
    text.push('\n');
    Ok((text, summary))
}

/// The defaults' scores on every draw of each built-in task ([`SEEDS`] in order), by task.
pub(crate) type SeedSummary = BTreeMap<String, Vec<Cell>>;
