//! `cargo xtask reproduce-paper`: the paper's evaluation on the built-in tasks and on real data,
//! written up as `REPORT.md` with SVG figures.

use crate::objectives;
use crate::progress::{Stage, fit_reporter, say};
use crate::seeds::{Draw, seed_table};
use crate::tasks::{Cell, TOLERANCE, boundary_scores, prepare};
use datasets::Task;
use eval::bparhmm::BpArHmm;
use eval::metrics;
use probs::sequencing::{Execution, SequenceVia, execute};
use probs::{Fit, Params, Trajectory};
use rand::SeedableRng;
use segment_graph::Cuts;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// BP-AR-HMM segmentations with more segments per observation than this get no LOOCV.
const MAX_LOOCV_SEGMENTS: f64 = 100.0;

/// The option whose answers on the generators with exact answers the REPORT shows beside the
/// defaults' (`docs/experiments.md`, "The fine-shape likelihood in EM").
const FINE_SHAPE_OPTION: &str = "likelihood: fine-shape";

/// One method on one task.
struct Row {
    method: &'static str,
    primitives: usize,
    cuts_per_observation: f64,
    bits_per_observation: f64,
    loocv: Option<f64>,
    /// Predictive LOOCV: the held-out `log p(τ | Θ)` over the task's candidates.
    predictive: Option<f64>,
    truth: Option<TruthScores>,
    seconds: f64,
}

struct TruthScores {
    precision: f64,
    recall: f64,
    f1: f64,
    hamming: f64,
    /// The lowest Hamming distance any labelling with as many distinct labels as this one
    /// could reach ([`metrics::hamming_floor`]).
    hamming_floor: f64,
    /// The number of distinct labels of the estimate.
    labels: usize,
    nmi: f64,
    ari: f64,
}

struct Section {
    title: String,
    text: String,
    rows: Vec<Row>,
    figures: Vec<(String, String)>,
    /// The defaults' scores against the truth, where the task has one (the sensitivity
    /// table's "defaults" row reuses them instead of fitting again).
    defaults: Option<Cell>,
}

/// Per-row labels of a segmentation given as (start, end, label) with `end` inclusive and shared.
fn row_labels(len: usize, segments: &[(usize, usize, usize)]) -> Vec<usize> {
    let mut labels = vec![0; len];
    for &(start, end, label) in segments {
        for row in labels.iter_mut().take(end + 1).skip(start) {
            *row = label;
        }
    }
    labels
}

/// Ground-truth scores of estimated cuts and per-row labels against a task's truth.
fn truth_scores(task: &Task, cuts: &[Vec<usize>], labels: &[Vec<usize>]) -> Option<TruthScores> {
    let mut true_labels = Vec::new();
    let mut estimated_labels = Vec::new();
    for (demo, labels) in task.demonstrations.iter().zip(labels) {
        demo.true_cuts.as_ref()?;
        true_labels.extend(demo.sample_labels()?);
        estimated_labels.extend(labels.iter().copied());
    }
    let boundary = boundary_scores(task, cuts);
    let labels = {
        let mut distinct = estimated_labels.clone();
        distinct.sort_unstable();
        distinct.dedup();
        distinct.len()
    };
    Some(TruthScores {
        precision: boundary.precision,
        recall: boundary.recall,
        f1: boundary.f1,
        hamming: metrics::hamming_distance(&true_labels, &estimated_labels).ok()?,
        hamming_floor: metrics::hamming_floor(&true_labels, labels).ok()?,
        labels,
        nmi: metrics::normalized_mutual_information(&true_labels, &estimated_labels).ok()?,
        ari: metrics::adjusted_rand_index(&true_labels, &estimated_labels).ok()?,
    })
}

#[allow(clippy::too_many_arguments)]
fn model_row(
    method: &'static str,
    task: &Task,
    model: &probs::Model,
    params: &Params,
    trajectories: &[Trajectory],
    candidates: &[Cuts],
    seconds: f64,
    stage: &Stage,
) -> Result<Row, String> {
    let n = model.segmentations.len() as f64;
    let k = model.library.len();
    let cuts: Vec<Vec<usize>> = model.segmentations.iter().map(|s| s.cuts.clone()).collect();
    let labels: Vec<Vec<usize>> = model
        .segmentations
        .iter()
        .zip(trajectories)
        .map(|(s, t)| {
            row_labels(
                t.len(),
                &s.segments
                    .iter()
                    .map(|a| (a.start, a.end, a.primitive))
                    .collect::<Vec<_>>(),
            )
        })
        .collect();
    let (loocv, predictive) = held_out(params, trajectories, &cuts, candidates, stage, method)
        .map_err(|e| format!("{}: LOOCV: {e}", task.name))?;
    Ok(Row {
        method,
        primitives: k,
        cuts_per_observation: cuts.iter().map(Vec::len).sum::<usize>() as f64 / n,
        bits_per_observation: model
            .segmentations
            .iter()
            .map(|s| probs::encoding_bits(s.segments.len(), k))
            .sum::<f64>()
            / n,
        loocv: Some(loocv.mean),
        predictive: Some(predictive.mean),
        truth: truth_scores(task, &cuts, &labels),
        seconds,
    })
}

/// LOOCV and the predictive held-out score of `method`'s segmentations `cuts`, reporting the
/// held-out trajectories on `stage`.
fn held_out(
    params: &Params,
    trajectories: &[Trajectory],
    cuts: &[Vec<usize>],
    candidates: &[Cuts],
    stage: &Stage,
    method: &str,
) -> Result<(eval::loocv::Loocv, eval::loocv::Loocv), eval::loocv::LoocvError> {
    eval::loocv::both_with_progress(
        params,
        trajectories,
        cuts,
        candidates,
        &mut |done, total| {
            stage.report(
                Some(done as f64 / total as f64),
                format!("{method}: {done} of {total} trajectories held out"),
            )
        },
    )
}

fn bparhmm_row(
    task: &Task,
    trajectories: &[Trajectory],
    candidates: &[Cuts],
    params: &Params,
    sampler: &BpArHmm,
) -> Result<Row, String> {
    let stage = Stage::new(format!("{}: BP-AR-HMM sampler", task.name));
    // On standardised velocities, as the paper (and Niekum et al.) used it.
    let velocities: Vec<faer::Mat<f64>> = trajectories
        .iter()
        .map(|t| {
            faer::Mat::from_fn(t.len() - 1, t.dims(), |i, d| {
                (t.data[(i + 1, d)] - t.data[(i, d)]) / t.dt
            })
        })
        .collect();
    let dims = velocities[0].ncols();
    let count: usize = velocities.iter().map(|v| v.nrows()).sum();
    let mut scale = vec![0.0; dims];
    for v in &velocities {
        for i in 0..v.nrows() {
            for (d, s) in scale.iter_mut().enumerate() {
                *s += v[(i, d)] * v[(i, d)];
            }
        }
    }
    let scale: Vec<f64> = scale
        .iter()
        .map(|s| (s / count as f64).sqrt().max(1e-12))
        .collect();
    let standardised: Vec<faer::Mat<f64>> = velocities
        .iter()
        .map(|v| faer::Mat::from_fn(v.nrows(), dims, |i, d| v[(i, d)] / scale[d]))
        .collect();
    let started = Instant::now();
    let fit = sampler
        .fit_with_progress(&standardised, &|done, total| {
            stage.report(
                Some(done as f64 / total as f64),
                format!("sweep {done} of {total} (all chains)"),
            )
        })
        .map_err(|e| format!("{}: BP-AR-HMM: {e}", task.name))?;
    let seconds = started.elapsed().as_secs_f64();
    drop(stage);
    let mut cuts = Vec::new();
    let mut labels = Vec::new();
    let mut segments = 0usize;
    for (t, sequence) in fit.labels.iter().enumerate() {
        // Velocity row i lies between samples i and i+1: label sample i+1 with it, sample 0 with row 0.
        let mut rows = Vec::with_capacity(trajectories[t].len());
        rows.push(sequence[0]);
        rows.extend(sequence.iter().copied());
        let c: Vec<usize> = (1..rows.len() - 1)
            .filter(|&i| rows[i] != rows[i - 1])
            .collect();
        segments += c.len() + 1;
        cuts.push(c);
        labels.push(rows);
    }
    let used: std::collections::BTreeSet<usize> = fit.labels.iter().flatten().copied().collect();
    let n = trajectories.len() as f64;
    // A ProMP library over hundreds of tiny segments per observation costs minutes and says
    // little: leave the LOOCV out there (the report says so).
    let (loocv, predictive) = if segments as f64 / n <= MAX_LOOCV_SEGMENTS {
        let stage = Stage::new(format!(
            "{}: LOOCV of BP-AR-HMM's {:.0} segments per observation",
            task.name,
            segments as f64 / n
        ));
        let scores = held_out(params, trajectories, &cuts, candidates, &stage, "BP-AR-HMM");
        match scores {
            Ok((loocv, predictive)) => (Some(loocv.mean), Some(predictive.mean)),
            // BP-AR-HMM's segments can be too short for a ProMP library: said, and left out.
            Err(e) => {
                say(format!(
                    "  {}: no LOOCV for BP-AR-HMM's segments: {e}",
                    task.name
                ));
                (None, None)
            }
        }
    } else {
        say(format!(
            "  {}: no LOOCV for BP-AR-HMM ({:.0} segments per observation, more than {MAX_LOOCV_SEGMENTS})",
            task.name,
            segments as f64 / n
        ));
        (None, None)
    };
    Ok(Row {
        method: "BP-AR-HMM",
        primitives: used.len(),
        cuts_per_observation: cuts.iter().map(Vec::len).sum::<usize>() as f64 / n,
        bits_per_observation: probs::encoding_bits(segments, used.len()) / n,
        loocv,
        predictive,
        truth: truth_scores(task, &cuts, &labels),
        seconds,
    })
}

fn save(out: &Path, name: &str, svg: &str) -> Result<String, String> {
    let path = out.join("figures").join(name);
    probs::io::write_atomic(&path, svg.as_bytes()).map_err(|e| e.to_string())?;
    Ok(format!("figures/{name}"))
}

/// ProbS, EM-GMM and BP-AR-HMM on one task.
fn evaluate(
    task: &Task,
    heuristic: &str,
    add_true_cuts: bool,
    params: &Params,
    sampler: &BpArHmm,
    out: &Path,
) -> Result<(Section, Fit, Vec<Trajectory>, Option<Draw>), String> {
    let (trajectories, cuts) = prepare(task, heuristic, add_true_cuts)?;
    let recall = crate::tasks::candidate_recall(task, &cuts);
    let stage = Stage::new(format!(
        "{}: ProbS fit of {} demonstrations, {:.1} candidate cuts each",
        task.name,
        trajectories.len(),
        cuts.iter().map(|c| c.interior().len()).sum::<usize>() as f64 / cuts.len().max(1) as f64
    ));
    let fit = params
        .fit_with_progress(&trajectories, &cuts, &mut fit_reporter(&stage, params))
        .map_err(|e| format!("{}: {e}", task.name))?;
    let seconds = stage.seconds();
    drop(stage);
    let stage = Stage::new(format!("{}: LOOCV of ProbS and EM-GMM", task.name));
    let mut rows = vec![
        model_row(
            "ProbS",
            task,
            &fit.probs,
            params,
            &trajectories,
            &cuts,
            seconds,
            &stage,
        )?,
        model_row(
            "EM-GMM",
            task,
            &fit.baseline,
            params,
            &trajectories,
            &cuts,
            fit.history[0].seconds,
            &stage,
        )?,
    ];
    drop(stage);
    rows.push(bparhmm_row(task, &trajectories, &cuts, params, sampler)?);
    let slug = task
        .name
        .to_lowercase()
        .replace(|c: char| !c.is_ascii_alphanumeric(), "_");
    let mut figures = vec![
        (
            "active cuts and library size per iteration (Fig. 7a)".to_string(),
            save(
                out,
                &format!("{slug}_iterations.svg"),
                &probs::plots::history_svg(&fit.history),
            )?,
        ),
        (
            "primitives: mean ± 2σ over their segments (Fig. 8)".to_string(),
            save(
                out,
                &format!("{slug}_primitives.svg"),
                &probs::plots::primitives_svg(&trajectories, &fit.probs),
            )?,
        ),
    ];
    for i in 0..trajectories.len().min(2) {
        let svg = probs::plots::trajectory_svg(&trajectories[i], &fit.candidates[i], &fit.probs, i);
        figures.push((
            format!("{}: segmentation (Fig. 9)", trajectories[i].name),
            save(out, &format!("{slug}_trajectory_{i}.svg"), &svg)?,
        ));
    }
    let candidates =
        fit.candidates.iter().map(Vec::len).sum::<usize>() as f64 / trajectories.len() as f64;
    let mut text = format!(
        "{} demonstrations, {} dimensions; heuristic `{heuristic}`{}: {candidates:.1} candidate cuts per demonstration",
        trajectories.len(),
        trajectories[0].dims(),
        if add_true_cuts {
            " plus the true boundaries"
        } else {
            ""
        },
    );
    if let Some(recall) = recall {
        let _ = write!(
            text,
            ", containing {:.0} % of the true boundaries (±{TOLERANCE} rows)",
            100.0 * recall
        );
    }
    let _ = write!(
        text,
        ". ProbS kept the start `{:?}` after {} iterations.",
        fit.start,
        fit.history.len() - 1
    );
    if let Some(shifted) = crate::tasks::shifted_scores_of(task, &fit) {
        let _ = write!(
            text,
            " ProbS's boundary F1 after the best constant shift of its cuts along the candidates (at most {} positions; issue 18 accepts a consistent shift of the joins): {:.2} (shift {:+}).",
            crate::tasks::MAX_SHIFT,
            shifted.scores.f1,
            shifted.shift
        );
    }
    let mut defaults = None;
    let draw = if task.demonstrations.iter().all(|d| d.true_cuts.is_some()) {
        // Is the gap to the truth in the search or in the model? Score the true segmentation
        // (snapped to the candidates) under the same objective, and see where a stronger
        // search ends.
        let draw = Draw::new(
            task,
            &trajectories,
            &cuts,
            params,
            crate::tasks::cell(task, &fit, seconds),
        )?;
        defaults = Some(draw.defaults.clone());
        let (found, true_one) = (draw.defaults.objective, draw.truth.objective);
        let from_truth = true_one.max(draw.after.objective);
        let _ = write!(
            text,
            " Under the objective ProbS maximises (`Fit::objective`), the true segmentation (its cuts snapped to the nearest candidate; a library of {} that G-means sizes from its segments) scores {true_one:.4e}, EM started from it {:.4e} (boundary F1 {:.2}), and ProbS's answer {found:.4e}: {}",
            draw.truth_primitives,
            draw.after.objective,
            draw.after.f1,
            if objectives::same(found, from_truth) {
                "the objective scores the answer and the best from the truth the same (within rounding)."
            } else if from_truth > found {
                "EM from the truth scores higher, so the defaults' search stopped short of it here (a stronger search can go past both, further from the truth: `docs/experiments.md`, \"Merge and join moves\")."
            } else {
                "the objective prefers ProbS's answer, so a better search alone would not find the truth (with this way of sizing the library)."
            }
        );
        let annealed = &draw.annealed;
        let annealed_objective = annealed.objective;
        let _ = write!(
            text,
            " A stronger search, deterministic annealing (`--start annealed`), reaches {annealed_objective:.4e} ({}) with boundary F1 {:.2}, {:.1} cuts per demonstration and {} primitives{}.",
            objectives::against_both(annealed_objective, found, true_one),
            annealed.f1,
            annealed.cuts,
            annealed.primitives,
            if draw.annealed_stopped {
                "; that library is not a fixed point of EM (its next M-step would lower the objective, so EM stopped there)"
            } else {
                ""
            }
        );
        if task.name == "writing" {
            let _ = write!(
                text,
                "{}",
                tail_variants_sentence(task, &trajectories, &cuts, params, true_one)?
            );
        }
        Some(draw)
    } else {
        None
    };
    Ok((
        Section {
            title: task.name.clone(),
            text,
            rows,
            figures,
            defaults,
        },
        fit,
        trajectories,
        draw,
    ))
}

impl Section {
    /// The row of `method` (`ProbS`, `EM-GMM`, `BP-AR-HMM`), if the section has one.
    fn row(&self, method: &str) -> Option<&Row> {
        self.rows.iter().find(|r| r.method == method)
    }
}

/// How a goal is marked in the REPORT.
fn mark(ok: bool) -> &'static str {
    if ok { "met" } else { "**not met**" }
}

/// Why writing's NMI goal is hard for the objective: the true cuts labelled by letter and tail
/// ([`datasets::writing_tail_variants`]) scored beside the letters' `letters_objective`, and the
/// NMI of that labelling against the letters, which caps every library of whole letters that
/// keeps the tails apart.
fn tail_variants_sentence(
    task: &Task,
    trajectories: &[Trajectory],
    cuts: &[Cuts],
    params: &Params,
    letters_objective: f64,
) -> Result<String, String> {
    let variants = datasets::writing_tail_variants(task);
    let fit = crate::tasks::fit_from_truth(&variants, trajectories, cuts, params, 0)?;
    let per_sample = |task: &Task| -> Option<Vec<usize>> {
        let mut all = Vec::new();
        for demo in &task.demonstrations {
            all.extend(demo.sample_labels()?);
        }
        Some(all)
    };
    let (Some(letters), Some(tails)) = (per_sample(task), per_sample(&variants)) else {
        return Ok(String::new());
    };
    let nmi =
        metrics::normalized_mutual_information(&letters, &tails).map_err(|e| e.to_string())?;
    Ok(format!(
        " Labelled by letter *and* tail instead (each letter is drawn with one of three tails: {}; `datasets::writing_tail_variants`), the true cuts score {:.4e} with {} primitives, {} the letters' {letters_objective:.4e}. This labelling of whole letters, or any finer one, agrees with the letters at NMI {nmi:.2} at most, so a library of whole letters that keeps the tails apart cannot reach the goal's NMI 0.8 (`docs/experiments.md`, \"Writing: the generator's context variants\").",
        datasets::WRITING_TAILS.join(", "),
        fit.objective,
        fit.probs.library.len(),
        objectives::relative_word(fit.objective, letters_objective),
    ))
}

/// The issues' goals, one row each. Issue 18's quality goals on the built-in tasks, judged on
/// the mean over generator seeds 1–3 when `seeds` has them (the full run), on seed 1 otherwise:
/// writing label NMI ≥ 0.8, chair assembly and table tennis boundary F1 ≥ 0.95 with 4
/// primitives; fewer bits than EM-GMM on the built-in tasks; the real-letter goal; mocap6's
/// Hamming distance at or below BP-AR-HMM's; and on the generators with exact answers (`exact`)
/// the exact answer on every draw, reaching EM from the truth. A goal whose task did not run, or
/// lacks the rows it needs, gets a row that says so. `full` is false for `--quick` and `--only`
/// runs, whose settings or task list differ.
fn goals(
    sections: &[Section],
    full: bool,
    seeds: Option<&crate::seeds::SeedSummary>,
    exact: &[crate::exact::ExactSummary],
) -> String {
    let by_title = |title: &str| sections.iter().find(|s| s.title == title);
    let mut text = format!(
        "## Goals at a glance\n\nThe issues' goals, from the sections below{}.\n\n| goal | task | ProbS | reference | |\n|---|---|---|---|---|\n",
        if full {
            " (defaults; the built-in tasks' quality goals over generator seeds 1–3, from the seed table further down; their bits from seed 1)"
        } else {
            " of this smoke run (`--quick` or `--only`: not the defaults' full evaluation; built-in tasks drawn with seed 1 only)"
        }
    );
    let not_run = "not run, or without the rows it needs";
    for (generate, _, title) in crate::tasks::BUILT_IN {
        let drawn = seeds.and_then(|s| s.get(title));
        let pair = by_title(title).and_then(|s| Some((s.row("ProbS")?, s.row("EM-GMM")?)));
        let true_k = crate::exact::true_primitives(&generate(1));
        text.push_str(&quality_goal(title, pair.map(|(p, _)| p), drawn, true_k));
        let Some((probs, baseline)) = pair else {
            let _ = writeln!(text, "| fewer bits than EM-GMM | {title} | | | {not_run} |");
            continue;
        };
        let (bits, reference) = (probs.bits_per_observation, baseline.bits_per_observation);
        let verdict = match (bits < reference, bits == 0.0, reference == 0.0) {
            (true, true, _) => "met: ProbS's library has one primitive, 0 bits",
            (true, false, _) => "met",
            // Issue 18: bits are compared only where EM-GMM's library has two primitives or
            // more (one primitive needs no bits to name).
            (false, true, true) => {
                "not compared: both libraries have one primitive, 0 bits (compared only where EM-GMM's has two or more)"
            }
            (false, _, true) => {
                "not compared: EM-GMM's library has one primitive, 0 bits (compared only where it has two or more)"
            }
            (false, _, false) => "**not met**",
        };
        let _ = writeln!(
            text,
            "| fewer bits than EM-GMM | {title} | {bits:.1} | {reference:.1} | {verdict} |"
        );
    }
    let goal = "recall ≥ 0.95, ≤ 4 cuts, ≤ 1/3 of EM-GMM's bits";
    match by_title("real_letter_words").and_then(LettersGoal::of) {
        Some(g) => {
            let _ = writeln!(
                text,
                "| {goal} | real_letter_words | recall {:.2}, {:.1} cuts, {:.2} × EM-GMM's bits | 0.95, 4, 0.33 | {} |",
                g.recall,
                g.cuts,
                g.ratio,
                mark(g.met())
            );
        }
        None => {
            let _ = writeln!(text, "| {goal} | real_letter_words | | | {not_run} |");
        }
    }
    let scores = |s: &Section, method: &str| {
        s.row(method)
            .and_then(|r| r.truth.as_ref())
            .map(|t| (t.f1, t.hamming, t.hamming_floor, t.labels))
    };
    let goal = "Hamming distance ≤ BP-AR-HMM's";
    match by_title("mocap6").and_then(|s| Some((scores(s, "ProbS")?, scores(s, "BP-AR-HMM")?))) {
        Some(((f1, hamming, floor, labels), (bp_f1, bp_hamming, _, _))) => {
            // Whether the library's size alone rules the goal out: no labelling with that
            // many labels goes below the floor.
            let size = if floor > bp_hamming {
                format!("; no labelling with {labels} labels goes below {floor:.2}")
            } else {
                String::new()
            };
            let _ = writeln!(
                text,
                "| {goal} | mocap6 | Hamming {hamming:.2} (F1 {f1:.2}, {labels} labels{size}) | Hamming {bp_hamming:.2} (F1 {bp_f1:.2}) | {} |",
                mark(hamming <= bp_hamming)
            );
        }
        None => {
            let _ = writeln!(text, "| {goal} | mocap6 | | | {not_run} |");
        }
    }
    let goal = "boundary F1 ≥ 0.99, the true K and consistent labels on every draw";
    let reach = "the answer reaches EM from the truth";
    if exact.is_empty() {
        for (_, name) in crate::tasks::EXACT {
            let _ = writeln!(text, "| {goal} | {name} | | | {not_run} |");
        }
    }
    for summary in exact {
        // An option's rows say so: the goal is the defaults', the option shows what it reaches.
        let with = summary
            .option
            .map_or(String::new(), |o| format!(" (option `{o}`)"));
        for &(name, exact, reached, draws) in &summary.rows {
            let _ = writeln!(
                text,
                "| {goal}{with} | {name} | {exact} of {draws} draws | {draws} of {draws} | {} |",
                mark(exact == draws)
            );
            let _ = writeln!(
                text,
                "| {reach}{with} | {name} | {reached} of {draws} draws | {draws} of {draws} | {} |",
                mark(reached == draws)
            );
        }
    }
    text.push('\n');
    text
}

/// Issue 18's quality goal of a built-in task, one table row: writing label NMI ≥ 0.8, chair
/// assembly and table tennis boundary F1 ≥ 0.95 with the true number of primitives `true_k`
/// (the task's distinct labels: chair assembly's four phases; table tennis's wait, forehand and
/// backhand — the paper's library had two waiting primitives, its data two kinds of wait, ours
/// one). Judged on the mean over the draws of the seed table (`drawn`, seeds 1–3) when there are
/// any, else on the section's seed-1 row `probs`, and said so.
fn quality_goal(
    title: &str,
    probs: Option<&Row>,
    drawn: Option<&Vec<Cell>>,
    true_k: usize,
) -> String {
    let list = |values: &[String]| values.join(", ");
    if title == "writing" {
        let goal = "label NMI ≥ 0.8";
        let nmis: Option<Vec<f64>> = drawn.and_then(|cells| cells.iter().map(|c| c.nmi).collect());
        return match (nmis, probs.and_then(|p| p.truth.as_ref())) {
            (Some(nmis), _) if !nmis.is_empty() => {
                let mean = nmis.iter().sum::<f64>() / nmis.len() as f64;
                let each: Vec<String> = nmis.iter().map(|v| format!("{v:.2}")).collect();
                format!(
                    "| {goal} | {title} | {mean:.2} over seeds 1–3 ({}) | 0.8 | {} |\n",
                    list(&each),
                    mark(mean >= 0.8)
                )
            }
            (_, Some(t)) => format!(
                "| {goal} | {title} | {:.2} (seed 1) | 0.8 | {} |\n",
                t.nmi,
                mark(t.nmi >= 0.8)
            ),
            _ => format!("| {goal} | {title} | | | not run, or without the rows it needs |\n"),
        };
    }
    let goal = format!("boundary F1 ≥ 0.95 with {true_k} primitives");
    match (drawn.filter(|c| !c.is_empty()), probs) {
        (Some(cells), _) => {
            let mean = cells.iter().map(|c| c.f1).sum::<f64>() / cells.len() as f64;
            let f1s: Vec<String> = cells.iter().map(|c| format!("{:.2}", c.f1)).collect();
            let ks: Vec<String> = cells.iter().map(|c| c.primitives.to_string()).collect();
            format!(
                "| {goal} | {title} | F1 {mean:.2} over seeds 1–3 ({}), K {} | 0.95, K {true_k} | {} |\n",
                list(&f1s),
                list(&ks),
                mark(mean >= 0.95 && cells.iter().all(|c| c.primitives == true_k))
            )
        }
        (None, Some(row)) if row.truth.is_some() => {
            let f1 = row.truth.as_ref().map_or(0.0, |t| t.f1);
            format!(
                "| {goal} | {title} | F1 {f1:.2}, K {} (seed 1) | 0.95, K {true_k} | {} |\n",
                row.primitives,
                mark(f1 >= 0.95 && row.primitives == true_k)
            )
        }
        _ => format!("| {goal} | {title} | | | not run, or without the rows it needs |\n"),
    }
}

/// Issue 10's goal on the real-letter words: letter boundaries kept (recall ≥ 0.95), at most
/// 4 cuts per word, and at most a third of EM-GMM's encoding bits.
struct LettersGoal {
    recall: f64,
    cuts: f64,
    bits: f64,
    baseline_bits: f64,
    /// `bits / baseline_bits` (infinite when EM-GMM needs no bits).
    ratio: f64,
}

impl LettersGoal {
    /// From the section's ProbS and EM-GMM rows; `None` without them or without ground truth.
    fn of(section: &Section) -> Option<Self> {
        let (probs, baseline) = (section.row("ProbS")?, section.row("EM-GMM")?);
        let (bits, baseline_bits) = (probs.bits_per_observation, baseline.bits_per_observation);
        Some(Self {
            recall: probs.truth.as_ref()?.recall,
            cuts: probs.cuts_per_observation,
            bits,
            baseline_bits,
            ratio: if baseline_bits > 0.0 {
                bits / baseline_bits
            } else {
                f64::INFINITY
            },
        })
    }

    fn recall_met(&self) -> bool {
        self.recall >= 0.95
    }

    fn cuts_met(&self) -> bool {
        self.cuts <= 4.0
    }

    fn bits_met(&self) -> bool {
        self.ratio <= 1.0 / 3.0
    }

    fn met(&self) -> bool {
        self.recall_met() && self.cuts_met() && self.bits_met()
    }

    /// The line under the section, goal by goal.
    fn line(&self) -> String {
        format!(
            "Goal on the real-letter words (defaults): recall {:.2} ≥ 0.95 {}; {:.1} cuts per word ≤ 4 {}; bits {:.1} = {:.2} × EM-GMM's {:.1} ≤ 1/3 {}.\n",
            self.recall,
            mark(self.recall_met()),
            self.cuts,
            mark(self.cuts_met()),
            self.bits,
            self.ratio,
            self.baseline_bits,
            mark(self.bits_met()),
        )
    }
}

fn table(section: &Section) -> String {
    let mut s = String::from(
        "| method | primitives | active cuts / obs. | bits / obs. | LOOCV (nats / obs.) | held-out log p(τ\\|Θ) (nats / obs.) | boundary P / R / F1 | Hamming | NMI | ARI | seconds |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for row in &section.rows {
        let truth = row.truth.as_ref().map_or("— | — | — | —".to_string(), |t| {
            format!(
                "{:.2} / {:.2} / {:.2} | {:.3} | {:.3} | {:.3}",
                t.precision, t.recall, t.f1, t.hamming, t.nmi, t.ari
            )
        });
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} | {:.1} | {} | {} | {truth} | {:.2} |",
            row.method,
            row.primitives,
            row.cuts_per_observation,
            row.bits_per_observation,
            row.loocv.map_or("—".into(), |l| format!("{l:.1}")),
            row.predictive.map_or("—".into(), |l| format!("{l:.1}")),
            row.seconds
        );
    }
    s
}

/// Issue 9's demonstrations: new words from the writing library, chair assembly in a new order.
fn usage(
    writing: Option<&(Fit, Vec<Trajectory>)>,
    chair: Option<(&Task, &Fit)>,
    out: &Path,
) -> Result<String, String> {
    let mut text = String::new();
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    // Velocity continuity only as far as it keeps every primitive within 2σ of its band.
    let limited = Execution {
        velocity_shift_limit: Some(probs::sequencing::VELOCITY_SHIFT_LIMIT),
        ..Execution::default()
    };
    if let Some((fit, trajectories)) = writing {
        let library = &fit.probs.library;
        let mut samples = Vec::new();
        let mut sequences = Vec::new();
        let seen: std::collections::BTreeSet<Vec<usize>> = fit
            .probs
            .segmentations
            .iter()
            .map(|s| s.segments.iter().map(|a| a.primitive).collect())
            .collect();
        let mut attempts = 0;
        while samples.len() < 4 && attempts < 200 {
            attempts += 1;
            let sequence = library
                .transitions
                .sample_sequence(&mut rng, 0.0, 12)
                .map_err(|e| e.to_string())?;
            if sequence.is_empty() || seen.contains(&sequence) || sequences.contains(&sequence) {
                continue;
            }
            let executed =
                execute(library, &sequence, &[], &limited, &mut rng).map_err(|e| e.to_string())?;
            samples.push(executed);
            sequences.push(sequence);
        }
        let path = save(
            out,
            "writing_new_words.svg",
            &probs::plots::samples_svg(trajectories, &samples, &sequences, library.dt),
        )?;
        let _ = writeln!(
            text,
            "**Writing.** {} new primitive sequences sampled from the learned transition table (only transitions seen in the data), none of them the sequence of a training word: {}. Each primitive is conditioned at its start on the previous end (position and velocity). ![new words]({path})\n",
            sequences.len(),
            sequences
                .iter()
                .map(|s| format!(
                    "`{}`",
                    s.iter().map(usize::to_string).collect::<Vec<_>>().join(",")
                ))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if let Some((task, fit)) = chair {
        // Which primitive explains each phase most often.
        let library = &fit.probs.library;
        let phases = task.label_names.len();
        let mut votes = vec![vec![0usize; library.len()]; phases];
        for (demo, segmentation) in task.demonstrations.iter().zip(&fit.probs.segmentations) {
            let Some(rows) = demo.sample_labels() else {
                continue;
            };
            for s in &segmentation.segments {
                votes[rows[(s.start + s.end) / 2]][s.primitive] += 1;
            }
        }
        let phase_primitive: Vec<usize> = votes
            .iter()
            .map(|v| {
                v.iter()
                    .enumerate()
                    .max_by_key(|(_, c)| **c)
                    .map_or(0, |(k, _)| k)
            })
            .collect();
        let order: Vec<usize> = if phases >= 4 {
            vec![0, 2, 1, 3]
        } else {
            (0..phases).collect()
        };
        let sequence: Vec<usize> = order.iter().map(|&p| phase_primitive[p]).collect();
        // New targets: the end of the first primitive moved by 5 cm along x, and the start of the
        // whole motion at the demonstrations' mean start.
        let first = &task.demonstrations[0].trajectory.data;
        let dims = first.ncols();
        let mean_start: Vec<f64> = (0..dims)
            .map(|d| {
                task.demonstrations
                    .iter()
                    .map(|demo| demo.trajectory.data[(0, d)])
                    .sum::<f64>()
                    / task.demonstrations.len() as f64
            })
            .collect();
        // Where the first primitive ends when started at the same place: the target is that
        // end moved, not the end of a run from the learning space's origin (whose gap to the
        // mean start the exact conditions would have to bridge within one primitive).
        let start_only = [SequenceVia {
            index: 0,
            phase: 0.0,
            position: mean_start.clone(),
            std: 0.0,
        }];
        let probe = execute(library, &sequence, &start_only, &limited, &mut rng)
            .map_err(|e| e.to_string())?;
        let mut target: Vec<f64> = (0..dims)
            .map(|d| probe.trajectory[(probe.starts.get(1).copied().unwrap_or(0), d)])
            .collect();
        target[0] += 0.05;
        let vias = vec![
            SequenceVia {
                index: 0,
                phase: 0.0,
                position: mean_start.clone(),
                std: 0.0,
            },
            SequenceVia {
                index: 0,
                phase: 1.0,
                position: target.clone(),
                std: 0.0,
            },
        ];
        let execution = Execution {
            covariance_scale: 4.0,
            ..limited.clone()
        };
        let executed =
            execute(library, &sequence, &vias, &execution, &mut rng).map_err(|e| e.to_string())?;
        let at = |row: usize| {
            (0..dims)
                .map(|d| executed.trajectory[(row, d)])
                .collect::<Vec<f64>>()
        };
        let distance = |a: &[f64], b: &[f64]| {
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let start_error = distance(&at(0), &mean_start);
        let target_error = distance(&at(executed.starts.get(1).copied().unwrap_or(0)), &target);
        let path = save(
            out,
            "chair_new_order.svg",
            &probs::plots::samples_svg(
                &task.trajectories(),
                &[executed],
                std::slice::from_ref(&sequence),
                library.dt,
            ),
        )?;
        let _ = writeln!(
            text,
            "**Chair assembly in a new order.** Phases {:?} ({}) executed with primitives {:?}, covariances scaled by 4, the start conditioned on the demonstrations' mean start and the first primitive's end on a target moved 5 cm along x: distance to the start {start_error:.2e}, to the new target {target_error:.2e} (data units). ![chair]({path})\n",
            order,
            order
                .iter()
                .map(|&p| task.label_names.get(p).cloned().unwrap_or_default())
                .collect::<Vec<_>>()
                .join(" → "),
            sequence
        );
    }
    Ok(text)
}

/// Runs everything and writes `out/REPORT.md`.
pub fn run(
    quick: bool,
    data_dir: Option<PathBuf>,
    out: &Path,
    only: Option<&str>,
) -> Result<(), String> {
    let selected = |name: &str| only.is_none_or(|o| name.contains(o));
    let clock = Instant::now();
    std::fs::create_dir_all(out.join("figures")).map_err(|e| format!("{}: {e}", out.display()))?;
    let data_dir = data_dir.or_else(datasets::default_data_dir);
    let params = if quick {
        Params::default().max_iterations(5)
    } else {
        Params::default()
    };
    let sampler = if quick {
        BpArHmm::new().sweeps(20).chains(1)
    } else {
        BpArHmm::new().sweeps(300).chains(2)
    };
    let mut sections = Vec::new();
    // Seed 1's draws of the built-in tasks, made by the sections, for the seed table.
    let mut seed_one = BTreeMap::new();
    let mut writing_fit = None;
    let mut chair = None;

    let (mut tasks, missing) = crate::tasks::tasks(data_dir.as_deref(), true);
    if quick {
        // Smoke run: a few demonstrations of each task.
        for (task, ..) in &mut tasks {
            let keep = if task.name == "writing"
                || task.name == "chair_assembly"
                || task.name == "table_tennis"
            {
                6
            } else {
                4
            };
            task.demonstrations.truncate(keep);
        }
    }
    // What will not run comes first, before minutes of work.
    for m in &missing {
        say(format!("not run: {m}"));
    }
    let names: Vec<&str> = tasks
        .iter()
        .filter(|(t, ..)| selected(&t.name))
        .map(|(t, ..)| t.name.as_str())
        .collect();
    say(format!(
        "reproduce-paper{}: {} tasks ({}), each ProbS, LOOCV, BP-AR-HMM{}; then the usage figures{}. {}",
        if quick { " --quick" } else { "" },
        names.len(),
        names.join(", "),
        if quick {
            ""
        } else {
            " and the truth under the objective"
        },
        if quick || only.is_some() {
            ""
        } else {
            ", the generator-seed table and the sensitivity table"
        },
        if quick {
            "About 1.5 minutes on 2 cores."
        } else {
            "About 25 minutes on 2 idle cores (most of it the annealed start on table tennis); progress lines below."
        }
    ));
    for (task, heuristic, add_truth) in tasks.iter().filter(|(t, ..)| selected(&t.name)) {
        say(format!(
            "{} ({:.0} s so far) ...",
            task.name,
            clock.elapsed().as_secs_f64()
        ));
        let (section, fit, trajectories, draw) =
            evaluate(task, heuristic, *add_truth, &params, &sampler, out)?;
        // The seed table draws the built-in tasks as the sections do (seed 1, the heuristic's
        // candidates alone, every demonstration), so it can reuse these.
        if let Some(draw) = draw
            && !quick
            && !*add_truth
            && crate::tasks::BUILT_IN
                .iter()
                .any(|&(.., name)| name == task.name)
        {
            seed_one.insert(task.name.clone(), draw);
        }
        sections.push(section);
        if task.name == "writing" {
            writing_fit = Some((fit, trajectories));
        } else if task.name == "chair_assembly" {
            chair = Some((task.clone(), fit));
        }
    }
    let stage = Stage::new("usage: new words and the chair in a new order");
    let usage = usage(
        writing_fit.as_ref(),
        chair.as_ref().map(|(t, f)| (t, f)),
        out,
    )?;
    drop(stage);

    let sensitivity = if quick || only.is_some() {
        "## Sensitivity: one change at a time\n\nNot run by `--quick` or `--only`; the full run and `cargo xtask sweep` (more variants, and heat maps over κ × regularisation) include it.\n\n".to_string()
    } else {
        say("sensitivity ...");
        let tasks = crate::tasks::truth_tasks(data_dir.as_deref());
        // The sections fitted the defaults on these tasks already.
        let known: BTreeMap<String, Cell> = sections
            .iter()
            .filter_map(|s| Some((s.title.clone(), s.defaults.clone()?)))
            .collect();
        let table = crate::sensitivity::one_at_a_time(
            &tasks,
            &crate::sensitivity::variants(true),
            &out.join("figures").join("sensitivity_f1.svg"),
            &known,
        )?;
        format!(
            "## Sensitivity: one change at a time\n\nWhy the defaults are what they are (`docs/experiments.md`, \"Defaults, and why\"): ProbS with the defaults and with one setting changed, on every task with ground truth. `cargo xtask sweep` adds more variants (among them `c = 1`, `κ = 0` and `κ = 2` with the semi-Markov model, 12 basis functions, 8 restarts, the split likelihood: up to several minutes each, so not here) and heat maps over κ × regularisation.\n\n{}",
            table.trim_start_matches("## One change at a time\n\n")
        )
    };

    let (seeds, seed_summary) = if quick || only.is_some() {
        (
            "## Built-in tasks over generator seeds\n\nNot run by `--quick` or `--only`.\n\n"
                .to_string(),
            None,
        )
    } else {
        say("generator seeds ...");
        let (text, summary) = seed_table(&params, &mut seed_one)?;
        (text, Some(summary))
    };
    // The generators with exact answers: 5 draws each (one in a smoke run), with the run's
    // settings and with the fine-shape likelihood (the option that finds the phases the
    // per-step likelihood misses: `docs/experiments.md`), each under its own objective.
    let (exact, exact_summaries) =
        if only.is_none_or(|o| crate::tasks::EXACT.iter().any(|(_, name)| name.contains(o))) {
            say("generators with exact answers ...");
            let draws = if quick { 1 } else { 5 };
            let (mut text, summary) = crate::exact::section(&params, draws, None)?;
            let mut summaries = vec![summary];
            if params.likelihood.kind != probs::Likelihood::FineShape {
                let mut fine = params.clone();
                fine.likelihood.kind = probs::Likelihood::FineShape;
                let (more, summary) = crate::exact::section(&fine, draws, Some(FINE_SHAPE_OPTION))?;
                text.push_str(&more);
                summaries.push(summary);
            }
            (text, summaries)
        } else {
            (
                "## Generators with exact answers\n\nNot run by `--only`.\n\n".to_string(),
                Vec::new(),
            )
        };

    let seconds = clock.elapsed().as_secs_f64();
    let mut report = String::new();
    let _ = writeln!(report, "# ProbS: reproduction of the paper's evaluation\n");
    let _ = writeln!(
        report,
        "Generated by `cargo xtask reproduce-paper{}` in {seconds:.0} s. Settings: the defaults of `probseg::Params` (no per-task flags){}. Boundary scores use a tolerance of ±{TOLERANCE} rows around each true cut, or around its pause or wait where the task marks one (chair assembly, table tennis: any cut inside it is right); Hamming distance is per row after Hungarian matching of labels. LOOCV is the mean held-out `Σ log p(s|Θ)` per observation in our units (not comparable with the paper's numbers), every method's segments scored with the likelihood weight `c = 1` (the calibrated `c = B/n̄` follows each segmentation's mean segment length and would put methods with different numbers of cuts on different scales). LOOCV scores a held-out trajectory's own segments, so a method's cuts are given to it for free, and more cuts raise it (`docs/experiments.md`, \"LOOCV order\"); it is left out (—) for BP-AR-HMM segmentations of more than {MAX_LOOCV_SEGMENTS} segments per observation. The held-out `log p(τ|Θ)` does not give the cuts: the same library scores the held-out demonstration summed over every segmentation of the task's candidate cuts (Eq. 6 with the library's mixture weights, `c = 1` and training's cut prior, normalised), the same candidates for every method, so it compares the libraries that each method's segments teach, not their numbers of cuts.\n",
        if quick { " --quick" } else { "" },
        if quick {
            ", at most 5 iterations and 6 demonstrations per task (smoke run)"
        } else {
            ""
        }
    );
    let _ = writeln!(
        report,
        "The paper (writing task): ProbS reduced 11 candidate cuts to about 4 per word, needing 15 bits per word against 48 for EM-GMM and 113 for BP-AR-HMM; LOOCV 9272 (ProbS) vs 1021 (EM-GMM) and 4610 (BP-AR-HMM) in its units.\n"
    );
    report.push_str(&goals(
        &sections,
        !quick && only.is_none(),
        seed_summary.as_ref(),
        &exact_summaries,
    ));
    for section in &sections {
        let _ = writeln!(
            report,
            "## {}\n\n{}\n\n{}",
            section.title,
            section.text,
            table(section)
        );
        for (caption, path) in &section.figures {
            let _ = writeln!(report, "- [{caption}]({path})");
        }
        let _ = writeln!(report);
        for row in &section.rows {
            // Issue 18's boundary goal is the phase tasks' (writing's is its labels).
            let phases = ["chair_assembly", "table_tennis"].contains(&section.title.as_str());
            if let (Some(t), "ProbS", true) = (&row.truth, row.method, phases)
                && t.f1 < 0.95
            {
                let _ = writeln!(
                    report,
                    "> ProbS's boundary F1 here is {:.2}, below the 0.95 goal.\n",
                    t.f1
                );
            }
        }
        if section.title == "real_letter_words"
            && let Some(goal) = LettersGoal::of(section)
        {
            let _ = writeln!(report, "{}", goal.line());
        }
    }
    report.push_str(&exact);
    report.push_str(&seeds);
    report.push_str(&sensitivity);
    let _ = writeln!(report, "## Using the learned libraries\n\n{usage}");
    if !missing.is_empty() {
        let _ = writeln!(report, "## Not run\n");
        for m in &missing {
            let _ = writeln!(report, "- {m}");
        }
    }
    if !quick && seconds > 600.0 {
        let _ = writeln!(
            report,
            "\n> This run took {seconds:.0} s, more than the 10-minute goal."
        );
    }
    probs::io::write_atomic(&out.join("REPORT.md"), report.as_bytes())
        .map_err(|e| e.to_string())?;
    say(format!(
        "wrote {} in {seconds:.1} s",
        out.join("REPORT.md").display()
    ));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(method: &'static str, bits: f64, f1: Option<f64>) -> Row {
        Row {
            method,
            primitives: 1,
            cuts_per_observation: 1.0,
            bits_per_observation: bits,
            loocv: None,
            predictive: None,
            truth: f1.map(|f1| TruthScores {
                precision: f1,
                recall: f1,
                f1,
                hamming: 0.5,
                hamming_floor: 0.25,
                labels: 2,
                nmi: 0.0,
                ari: 0.0,
            }),
            seconds: 0.0,
        }
    }

    fn section(title: &str, rows: Vec<Row>) -> Section {
        Section {
            title: title.into(),
            text: String::new(),
            rows,
            figures: Vec::new(),
            defaults: None,
        }
    }

    #[test]
    fn goals_mark_each_line_from_the_rows() {
        let sections = [
            section(
                "writing",
                vec![
                    row("ProbS", 10.0, Some(0.96)),
                    row("EM-GMM", 20.0, Some(0.4)),
                ],
            ),
            section(
                "chair_assembly",
                vec![row("ProbS", 4.0, Some(0.5)), row("EM-GMM", 0.0, Some(0.3))],
            ),
            section(
                "table_tennis",
                vec![row("ProbS", 0.0, Some(0.5)), row("EM-GMM", 0.0, Some(0.3))],
            ),
            section(
                "real_letter_words",
                vec![
                    row("ProbS", 10.0, Some(0.97)),
                    row("EM-GMM", 40.0, Some(0.3)),
                ],
            ),
        ];
        let text = goals(&sections, true, None, &[]);
        let line = |start: &str| {
            text.lines()
                .find(|l| l.starts_with(start))
                .unwrap_or_else(|| panic!("no line {start}: {text}"))
                .to_string()
        };
        // Without the seed table, seed 1's row is judged and said to be.
        assert!(line("| label NMI ≥ 0.8 | writing | 0.00 (seed 1)").ends_with("| **not met** |"));
        assert!(line("| fewer bits than EM-GMM | writing | 10.0 | 20.0").ends_with("| met |"));
        assert!(
            line("| boundary F1 ≥ 0.95 with 4 primitives | chair_assembly | F1 0.50, K 1 (seed 1)")
                .contains("**not met**")
        );
        // Bits are not judged against an EM-GMM library of one primitive (issue 18).
        let chair_bits = line("| fewer bits than EM-GMM | chair_assembly");
        assert!(chair_bits.contains("not compared: EM-GMM's library has one primitive"));
        assert!(!chair_bits.contains("not met"), "{chair_bits}");
        assert!(
            line("| fewer bits than EM-GMM | table_tennis").contains("both libraries have one")
        );
        // Recall 0.97, one cut per word, a quarter of EM-GMM's bits.
        assert!(line("| recall ≥ 0.95").ends_with("| met |"), "{text}");
        // Mocap and the generators did not run: said, not left out.
        assert!(line("| Hamming distance ≤ BP-AR-HMM's | mocap6").contains("not run"));
        for (_, name) in crate::tasks::EXACT {
            assert!(
                text.lines()
                    .any(|l| l.contains(&format!("| {name} |")) && l.contains("not run")),
                "{name}: {text}"
            );
        }
        // With the seed table: the mean over the draws, and every draw's library size.
        let cell = |f1: f64, primitives: usize, nmi: f64| Cell {
            f1,
            precision: f1,
            recall: f1,
            cuts: 3.0,
            primitives,
            bits_ratio: 0.5,
            log_likelihood: 0.0,
            objective: 0.0,
            seconds: 0.0,
            nmi: Some(nmi),
            hamming: None,
            hamming_floor: None,
            shifted: None,
        };
        let mut drawn = crate::seeds::SeedSummary::new();
        drawn.insert(
            "writing".into(),
            vec![cell(0.5, 3, 0.9), cell(0.5, 3, 0.8), cell(0.5, 3, 0.75)],
        );
        drawn.insert(
            "chair_assembly".into(),
            vec![cell(1.0, 4, 0.9), cell(0.96, 4, 0.9), cell(0.95, 4, 0.9)],
        );
        drawn.insert(
            "table_tennis".into(),
            vec![cell(1.0, 4, 0.9), cell(1.0, 3, 0.9), cell(1.0, 4, 0.9)],
        );
        let exact = [
            crate::exact::ExactSummary {
                option: None,
                rows: vec![("ordered_phases", 5, 5, 5), ("swings_with_waits", 4, 5, 5)],
            },
            crate::exact::ExactSummary {
                option: Some(FINE_SHAPE_OPTION),
                rows: vec![("swings_with_waits", 5, 5, 5)],
            },
        ];
        let text = goals(&sections, true, Some(&drawn), &exact);
        let line = |start: &str| {
            text.lines()
                .find(|l| l.starts_with(start))
                .unwrap_or_else(|| panic!("no line {start}: {text}"))
                .to_string()
        };
        assert!(
            line("| label NMI ≥ 0.8 | writing | 0.82 over seeds 1–3 (0.90, 0.80, 0.75)")
                .ends_with("| met |")
        );
        assert!(
            line("| boundary F1 ≥ 0.95 with 4 primitives | chair_assembly | F1 0.97")
                .ends_with("| met |")
        );
        // One draw with 3 primitives misses the goal, whatever the F1.
        assert!(
            line("| boundary F1 ≥ 0.95 with 3 primitives | table_tennis | F1 1.00 over seeds 1–3 (1.00, 1.00, 1.00), K 4, 3, 4")
                .ends_with("| **not met** |")
        );
        assert!(line("| boundary F1 ≥ 0.99, the true K and consistent labels on every draw | ordered_phases | 5 of 5").ends_with("| met |"));
        assert!(line("| boundary F1 ≥ 0.99, the true K and consistent labels on every draw | swings_with_waits | 4 of 5").ends_with("| **not met** |"));
        assert!(
            line("| the answer reaches EM from the truth | swings_with_waits | 5 of 5")
                .ends_with("| met |")
        );
        // The option's rows are its own, named, and judged alike.
        assert!(
            line("| boundary F1 ≥ 0.99, the true K and consistent labels on every draw (option `likelihood: fine-shape`) | swings_with_waits | 5 of 5")
                .ends_with("| met |")
        );
        assert_eq!(text.matches("(option `likelihood: fine-shape`)").count(), 2);
        // A library of one primitive needs no bits: fewer than EM-GMM's, and said why.
        let one = [section(
            "writing",
            vec![row("ProbS", 0.0, Some(0.5)), row("EM-GMM", 20.0, Some(0.4))],
        )];
        let text = goals(&one, false, None, &[]);
        assert!(text.contains("| fewer bits than EM-GMM | writing | 0.0 | 20.0 | met: ProbS's library has one primitive"), "{text}");
        assert!(text.contains("smoke run"));
        for title in ["chair_assembly", "table_tennis", "real_letter_words"] {
            assert!(
                text.lines()
                    .any(|l| l.contains(&format!("| {title} |")) && l.contains("not run")),
                "{title}: {text}"
            );
        }
        // Equal bits are not fewer.
        let equal = [section(
            "writing",
            vec![
                row("ProbS", 20.0, Some(0.5)),
                row("EM-GMM", 20.0, Some(0.4)),
            ],
        )];
        assert!(goals(&equal, true, None, &[]).contains("| 20.0 | 20.0 | **not met** |"));
    }

    #[test]
    fn writing_names_the_objective_of_its_tail_variants_and_their_nmi() {
        let task = datasets::writing(1);
        let (trajectories, cuts) = crate::tasks::prepare(&task, "curvature", false).unwrap();
        let sentence =
            tail_variants_sentence(&task, &trajectories, &cuts, &Params::default(), 0.0).unwrap();
        assert!(sentence.contains("with 9 primitives, "), "{sentence}");
        // A refinement of the letters shares all their information: NMI = 2 H(L) / (H(L) +
        // H(V)), from the samples' counts per letter and per variant.
        let variants = datasets::writing_tail_variants(&task);
        let entropy = |task: &Task| {
            let mut counts = std::collections::BTreeMap::<usize, f64>::new();
            for demo in &task.demonstrations {
                for label in demo.sample_labels().unwrap() {
                    *counts.entry(label).or_default() += 1.0;
                }
            }
            let n: f64 = counts.values().sum();
            -counts.values().map(|c| c / n * (c / n).ln()).sum::<f64>()
        };
        let (letters, tails) = (entropy(&task), entropy(&variants));
        let nmi = 2.0 * letters / (letters + tails);
        assert!(
            sentence.contains(&format!("at NMI {nmi:.2} at most")),
            "{nmi}: {sentence}"
        );
    }

    #[test]
    fn the_mocap_goal_says_when_the_library_size_rules_it_out() {
        let mocap = |hamming: f64, floor: f64, labels: usize| {
            let mut probs = row("ProbS", 10.0, Some(0.2));
            let truth = probs.truth.as_mut().expect("scores");
            (truth.hamming, truth.hamming_floor, truth.labels) = (hamming, floor, labels);
            let mut bp = row("BP-AR-HMM", 10.0, Some(0.3));
            bp.truth.as_mut().expect("scores").hamming = 0.33;
            [section("mocap6", vec![probs, bp])]
        };
        let line = |text: String| {
            text.lines()
                .find(|l| l.starts_with("| Hamming distance ≤ BP-AR-HMM's | mocap6"))
                .unwrap_or_else(|| panic!("no mocap6 line: {text}"))
                .to_string()
        };
        let ruled_out = line(goals(&mocap(0.74, 0.62, 2), true, None, &[]));
        assert!(
            ruled_out.contains("Hamming 0.74 (F1 0.20, 2 labels; no labelling with 2 labels goes below 0.62) | Hamming 0.33"),
            "{ruled_out}"
        );
        assert!(ruled_out.ends_with("| **not met** |"), "{ruled_out}");
        // A size that could reach the reference is not said to rule it out.
        let reachable = line(goals(&mocap(0.5, 0.25, 5), true, None, &[]));
        assert!(reachable.contains("(F1 0.20, 5 labels) |"), "{reachable}");
        let met = line(goals(&mocap(0.3, 0.25, 5), true, None, &[]));
        assert!(met.ends_with("| met |"), "{met}");
    }

    #[test]
    fn the_letters_goal_is_judged_line_by_line() {
        let words = |recall: f64, cuts: f64, bits: f64| {
            let mut probs = row("ProbS", bits, Some(recall));
            probs.cuts_per_observation = cuts;
            section(
                "real_letter_words",
                vec![probs, row("EM-GMM", 30.0, Some(0.2))],
            )
        };
        let met = LettersGoal::of(&words(0.96, 3.5, 9.0)).unwrap();
        assert!(met.met());
        assert!(!met.line().contains("not met"), "{}", met.line());
        for (recall, cuts, bits, failing) in [
            (0.94, 3.5, 9.0, "≥ 0.95 **not met**"),
            (0.96, 4.5, 9.0, "≤ 4 **not met**"),
            (0.96, 3.5, 10.5, "≤ 1/3 **not met**"),
        ] {
            let goal = LettersGoal::of(&words(recall, cuts, bits)).unwrap();
            assert!(!goal.met());
            assert!(goal.line().contains(failing), "{}", goal.line());
        }
        // Without ground truth there is nothing to judge.
        let mut blind = words(0.96, 3.5, 9.0);
        blind.rows[0].truth = None;
        assert!(LettersGoal::of(&blind).is_none());
    }
}
