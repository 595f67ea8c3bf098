//! `cargo xtask scale`: ProbS at fleet scale (issue 22's shape: demonstrations of 1,000
//! samples × 7 DoF with 20 candidate cuts each, the library capped at K = 10, EM from all
//! cuts for one iteration), each size in a fresh process so that its peak memory is its own.
//!
//! The generator: every demonstration is five segments of about 200 samples, each a draw of
//! one of ten ProMP-like shapes (eight Gaussian bumps per dimension with fixed random weights,
//! amplitude uniform in 0.9–1.1, continuous with the previous segment) plus white noise of
//! 1e-3; its candidates are the four true boundaries and sixteen random cuts at least five
//! samples from any other.
//!
//! `--export DIR` writes, for every size, the generated demonstrations and candidate cuts
//! (plain CSV) and the Rust fit's results (`rust.json`: the settings, the objective of every
//! iteration, each trajectory's `log Z`, the libraries' weights and means, the most probable
//! cuts, and `log p(s|Θ)` and `α_s` of every segment of the first trajectories under the final
//! library) into `DIR/n<N>/`, so that another implementation can be run on the same input and
//! checked against this one (`benches/peers/numpy_probs.py`).

use probs::faer::Mat;
use probs::rand::rngs::StdRng;
use probs::rand::{RngExt, SeedableRng};
use probs::{Params, SegmentModel, Start, Trajectory};
use segment_graph::{CutPrior, Cuts, SegmentGraph};
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

/// What one size's run measured (one JSON line from the child process).
struct Measured {
    demonstrations: usize,
    seconds: f64,
    prepare: f64,
    iteration0: f64,
    iteration1: Option<f64>,
    e_step: f64,
    e_steps: usize,
    m_step: f64,
    m_steps: usize,
    peak_mb: f64,
    primitives: usize,
    /// Scored rows summed over every candidate segment (one E-step scores each once per
    /// primitive).
    scored_rows: f64,
    cpu_seconds: f64,
}

/// The shape of a demonstration, the library cap, the model and the seed (`cargo xtask scale`
/// options).
#[derive(clap::Args)]
pub struct Shape {
    /// Samples per demonstration.
    #[arg(long, default_value_t = 1000)]
    pub samples: usize,
    /// Degrees of freedom.
    #[arg(long, default_value_t = 7)]
    pub dims: usize,
    /// Interior candidate cuts per demonstration.
    #[arg(long, default_value_t = 20)]
    pub candidates: usize,
    /// Library size cap (and number of generating shapes).
    #[arg(long, default_value_t = 10)]
    pub primitives: usize,
    /// `paper` or `semi-markov`.
    #[arg(long, default_value = "paper", value_parser = parse_model)]
    pub model: SegmentModel,
    /// Generator seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads of the fit (default: as many as cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// `mixture.em_tolerance` of the fit (default: the library's default).
    #[arg(long)]
    pub em_tolerance: Option<f64>,
}

/// The model named by `--model`.
fn parse_model(name: &str) -> Result<SegmentModel, String> {
    match name {
        "paper" => Ok(SegmentModel::Paper),
        "semi-markov" => Ok(SegmentModel::SemiMarkov),
        other => Err(format!("paper or semi-markov, not {other:?}")),
    }
}

/// Runs every size in `sizes` in its own process and prints the table.
pub fn run(sizes: &[usize], shape: &Shape) -> Result<(), String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot find xtask itself: {e}"))?;
    println!(
        "scale: {} samples × {} DoF, {} candidate cuts per demonstration, K ≤ {}, model {:?}, EM from all cuts for one iteration; {} cores, load {}",
        shape.samples,
        shape.dims,
        shape.candidates,
        shape.primitives,
        shape.model,
        std::thread::available_parallelism().map_or(1, |n| n.get()),
        load_average()
    );
    let mut rows = Vec::new();
    for &n in sizes {
        eprintln!("xtask: scale: {n} demonstrations ...");
        let mut command = Command::new(&exe);
        command.args([
            "scale",
            "--child",
            &n.to_string(),
            "--samples",
            &shape.samples.to_string(),
            "--dims",
            &shape.dims.to_string(),
            "--candidates",
            &shape.candidates.to_string(),
            "--primitives",
            &shape.primitives.to_string(),
            "--model",
            model_name(shape.model),
            "--seed",
            &shape.seed.to_string(),
        ]);
        if let Some(threads) = shape.threads {
            command.args(["--threads", &threads.to_string()]);
        }
        if let Some(tolerance) = shape.em_tolerance {
            command.args(["--em-tolerance", &tolerance.to_string()]);
        }
        let output = command
            .output()
            .map_err(|e| format!("cannot run the child for {n} demonstrations: {e}"))?;
        if !output.status.success() {
            return Err(format!(
                "the run with {n} demonstrations failed: {}",
                String::from_utf8_lossy(&output.stderr)
            ));
        }
        let line = String::from_utf8_lossy(&output.stdout);
        let measured = parse(line.trim())
            .ok_or_else(|| format!("unreadable child output for {n} demonstrations: {line}"))?;
        print_row(&measured, shape);
        rows.push(measured);
    }
    if rows.len() >= 2 {
        let fit = |f: &dyn Fn(&Measured) -> f64| {
            exponent(
                &rows
                    .iter()
                    .map(|m| (m.demonstrations as f64, f(m)))
                    .collect::<Vec<_>>(),
            )
        };
        println!(
            "fitted exponent of cost in demonstrations (log-log least squares): total {:.2}, E-steps {:.2}, M-steps {:.2}, peak memory {:.2}",
            fit(&|m| m.seconds),
            fit(&|m| m.e_step),
            fit(&|m| m.m_step),
            fit(&|m| m.peak_mb)
        );
    }
    Ok(())
}

fn print_row(m: &Measured, shape: &Shape) {
    // Flops of one scored row under one primitive in `StepMarginals::log_likelihood`: the
    // difference (D), the forward substitution (D(D−1) multiply-adds as flops, D divisions)
    // and the squared norm (2D): D² + 2D.
    let d = shape.dims as f64;
    let flops_per_row = d * d + 2.0 * d;
    let per_e_step = m.e_step / m.e_steps.max(1) as f64;
    let gflops = m.scored_rows * m.primitives as f64 * flops_per_row / per_e_step / 1e9;
    println!(
        "{:>6} demonstrations: total {:>7.1} s (prepare {:.1}, iteration 0 {:.1}, iteration 1 {}), E-steps {:.1} s in {}, M-steps {:.1} s in {}, K {}, peak {:.0} MB, CPU {:.0} % , segment scores ≈ {:.1} GFLOP/s",
        m.demonstrations,
        m.seconds,
        m.prepare,
        m.iteration0,
        m.iteration1
            .map_or_else(|| "—".to_string(), |s| format!("{s:.1}")),
        m.e_step,
        m.e_steps,
        m.m_step,
        m.m_steps,
        m.primitives,
        m.peak_mb,
        100.0 * m.cpu_seconds / m.seconds.max(1e-9),
        gflops
    );
}

/// The child: generates `n` demonstrations, fits, prints one JSON line.
pub fn child(n: usize, shape: &Shape) -> Result<(), String> {
    let (trajectories, cuts) = generate(n, shape)?;
    let scored_rows: f64 = cuts
        .iter()
        .map(|c| {
            let mut points = vec![0];
            points.extend_from_slice(c.interior());
            points.push(shape.samples - 1);
            let mut sum = 0.0;
            for i in 0..points.len() {
                for j in i + 1..points.len() {
                    // Translation invariant segments score every row but the first.
                    sum += (points[j] - points[i]) as f64;
                }
            }
            sum
        })
        .sum();
    let params = params(shape);
    let cpu = cpu_seconds();
    let fit = params
        .fit(&trajectories, &cuts)
        .map_err(|e| e.to_string())?;
    let cpu = cpu_seconds() - cpu;
    let profile = fit.profile;
    let json = serde_json::json!({
        "demonstrations": n,
        "seconds": fit.seconds,
        "prepare": profile.prepare_seconds,
        "iteration0": fit.history[0].seconds,
        "iteration1": fit.history.get(1).map(|h| h.seconds),
        "e_step": profile.e_step_seconds,
        "e_steps": profile.e_steps,
        "m_step": profile.m_step_seconds,
        "m_steps": profile.m_steps,
        "peak_mb": peak_memory_mb(),
        "primitives": fit.probs.library.len(),
        "scored_rows": scored_rows,
        "cpu_seconds": cpu,
    });
    println!("{json}");
    Ok(())
}

/// The settings of every run: `model`, EM from all cuts for one iteration, `K ≤ primitives`.
fn params(shape: &Shape) -> Params {
    let params = Params::default()
        .model(shape.model)
        .start(Start::AllCuts)
        .max_iterations(1)
        .max_primitives(Some(shape.primitives))
        .threads(shape.threads);
    match shape.em_tolerance {
        Some(tolerance) => params.em_tolerance(tolerance),
        None => params,
    }
}

/// Trajectories whose every segment's `log p(s|Θ)` and `α_s` `--export` writes.
const CHECKED_TRAJECTORIES: usize = 3;

/// `--export DIR`: for every size, the generated input and the Rust fit's results in
/// `DIR/n<N>/` (`demonstrations.csv`: every demonstration's rows in turn, one column per
/// dimension; `cuts.csv`: one line of interior candidate cuts per demonstration; `rust.json`).
pub fn export(sizes: &[usize], shape: &Shape, dir: &Path) -> Result<(), String> {
    for &n in sizes {
        let out = dir.join(format!("n{n}"));
        std::fs::create_dir_all(&out)
            .map_err(|e| format!("cannot create {}: {e}", out.display()))?;
        let (trajectories, cuts) = generate(n, shape)?;
        let write = |name: &str, text: String| {
            let path = out.join(name);
            std::fs::write(&path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))
        };
        let mut text = String::new();
        let header: Vec<String> = (0..shape.dims).map(|d| format!("x{d}")).collect();
        text.push_str(&header.join(","));
        text.push('\n');
        for trajectory in &trajectories {
            for i in 0..trajectory.len() {
                for d in 0..shape.dims {
                    if d > 0 {
                        text.push(',');
                    }
                    // `{}` of an f64 is the shortest text that reads back to the same value.
                    let _ = write!(text, "{}", trajectory.data[(i, d)]);
                }
                text.push('\n');
            }
        }
        write("demonstrations.csv", text)?;
        let cut_lines: Vec<String> = cuts
            .iter()
            .map(|c| {
                c.interior()
                    .iter()
                    .map(usize::to_string)
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect();
        write("cuts.csv", cut_lines.join("\n") + "\n")?;
        let params = params(shape);
        let fit = params
            .fit(&trajectories, &cuts)
            .map_err(|e| e.to_string())?;
        let library_json = |model: &probs::Model| {
            serde_json::json!({
                "weights": model.library.primitives.iter().map(|p| p.weight).collect::<Vec<_>>(),
                "means": model.library.primitives.iter().map(|p| p.promp.mean().to_vec()).collect::<Vec<_>>(),
                "log_z": model.segmentations.iter().map(|s| s.log_likelihood).collect::<Vec<_>>(),
                "map_cuts": model.segmentations.iter().map(|s| s.cuts.clone()).collect::<Vec<_>>(),
                "map_primitives": model.segmentations.iter().map(|s| s.segments.iter().map(|a| a.primitive).collect::<Vec<_>>()).collect::<Vec<_>>(),
            })
        };
        // `log p(s|Θ)` (Eq. 4) and `α_s` (Eq. 12) of every segment of the first trajectories
        // under the final library, from the public API: the library's scorer and the message
        // passing over the segment graph with the cut prior of the fit.
        let prior = CutPrior::from_cost(fit.segment_cost).map_err(|e| e.to_string())?;
        let library = &fit.probs.library;
        let mut checked = Vec::new();
        for (t, (trajectory, cut)) in trajectories
            .iter()
            .zip(&cuts)
            .enumerate()
            .take(CHECKED_TRAJECTORIES)
        {
            let graph = SegmentGraph::new(cut.clone(), None).map_err(|e| e.to_string())?;
            let last = graph.point_count() - 1;
            let mut log_p = Vec::with_capacity(graph.len());
            let mut rows = Vec::with_capacity(graph.len());
            for segment in graph.segments() {
                let (start, end) = graph.rows(*segment);
                log_p.push(
                    library
                        .segment_log_likelihood(
                            trajectory.data.as_ref(),
                            start,
                            end,
                            segment.end == last,
                        )
                        .map_err(|e| e.to_string())?,
                );
                rows.push([start, end]);
            }
            let factors: Vec<f64> = log_p
                .iter()
                .zip(graph.log_priors(&prior))
                .map(|(l, p)| l + p)
                .collect();
            let posterior =
                segment_graph::posterior(&graph, &factors).map_err(|e| e.to_string())?;
            checked.push(serde_json::json!({
                "trajectory": t,
                "rows": rows,
                "log_p": log_p,
                "alpha": posterior.alpha,
                "log_z": posterior.log_z,
            }));
        }
        let json = serde_json::json!({
            "demonstrations": n,
            "samples": shape.samples,
            "dims": shape.dims,
            "candidates": shape.candidates,
            "primitives": shape.primitives,
            "seed": shape.seed,
            "model": model_name(shape.model),
            "threads": shape.threads,
            "params": {
                "basis_count": params.basis.count,
                "basis_width": params.basis.width,
                "ridge": params.basis.ridge,
                "noise": params.likelihood.noise,
                "likelihood_weight": params.likelihood.weight,
                "translation_invariant": params.data.translation_invariant,
                "scale": params.data.scale,
                "prior_strength": params.prior.strength,
                "p_cut": params.prior.p_cut,
                "critical_value": params.mixture.critical_value,
                "min_cluster_size": params.mixture.min_cluster_size,
                "max_primitives": params.mixture.max_primitives,
                "regularization": params.mixture.regularization,
                "em_tolerance": params.mixture.em_tolerance,
                "em_max_iterations": params.mixture.em_max_iterations,
                "tolerance": params.em.tolerance,
                "max_iterations": params.em.max_iterations,
                "seed": params.seed,
            },
            "likelihood_weight": fit.likelihood_weight,
            "segment_cost": fit.segment_cost,
            "objective": fit.objective,
            "ending": fit.ending,
            "seconds": fit.seconds,
            "profile": fit.profile,
            "history": fit.history,
            "baseline": library_json(&fit.baseline),
            "final": library_json(&fit.probs),
            "checked_segments": checked,
        });
        write("rust.json", json.to_string())?;
        println!(
            "scale: exported {n} demonstrations to {} (fit {:.1} s, objective {:.9e}, K {})",
            out.display(),
            fit.seconds,
            fit.objective,
            fit.probs.library.len()
        );
    }
    Ok(())
}

fn parse(line: &str) -> Option<Measured> {
    let v: serde_json::Value = serde_json::from_str(line).ok()?;
    let f = |k: &str| v.get(k).and_then(serde_json::Value::as_f64);
    Some(Measured {
        demonstrations: f("demonstrations")? as usize,
        seconds: f("seconds")?,
        prepare: f("prepare")?,
        iteration0: f("iteration0")?,
        iteration1: f("iteration1"),
        e_step: f("e_step")?,
        e_steps: f("e_steps")? as usize,
        m_step: f("m_step")?,
        m_steps: f("m_steps")? as usize,
        peak_mb: f("peak_mb")?,
        primitives: f("primitives")? as usize,
        scored_rows: f("scored_rows")?,
        cpu_seconds: f("cpu_seconds")?,
    })
}

/// `n` demonstrations of the generator's shape, and their candidate cuts.
fn generate(n: usize, shape: &Shape) -> Result<(Vec<Trajectory>, Vec<Cuts>), String> {
    const SEGMENTS: usize = 5;
    const BUMPS: usize = 8;
    if shape.samples < SEGMENTS * 40 || shape.candidates < SEGMENTS - 1 {
        return Err(format!(
            "the generator needs at least {} samples and {} candidates",
            SEGMENTS * 40,
            SEGMENTS - 1
        ));
    }
    let mut rng = StdRng::seed_from_u64(shape.seed);
    // The shapes: per primitive and dimension, BUMPS weights of Gaussian bumps on [0, 1].
    let shapes: Vec<Vec<f64>> = (0..shape.primitives)
        .map(|_| {
            (0..shape.dims * BUMPS)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect()
        })
        .collect();
    let bump = |weights: &[f64], d: usize, z: f64| -> f64 {
        (0..BUMPS)
            .map(|b| {
                let centre = b as f64 / (BUMPS - 1) as f64;
                weights[d * BUMPS + b] * (-0.5 * ((z - centre) / 0.12).powi(2)).exp()
            })
            .sum::<f64>()
    };
    let mut trajectories = Vec::with_capacity(n);
    let mut all_cuts = Vec::with_capacity(n);
    for index in 0..n {
        // True boundaries near every fifth of the demonstration.
        let mut bounds = vec![0];
        for s in 1..SEGMENTS {
            let centre = s * (shape.samples - 1) / SEGMENTS;
            let jitter = shape.samples / (SEGMENTS * 5);
            bounds.push(rng.random_range(centre - jitter..=centre + jitter));
        }
        bounds.push(shape.samples - 1);
        let mut data = Mat::<f64>::zeros(shape.samples, shape.dims);
        let mut origin = vec![0.0; shape.dims];
        for s in 0..SEGMENTS {
            let weights = &shapes[rng.random_range(0..shape.primitives)];
            let amplitude = rng.random_range(0.9..1.1);
            let (start, end) = (bounds[s], bounds[s + 1]);
            let first: Vec<f64> = (0..shape.dims).map(|d| bump(weights, d, 0.0)).collect();
            for t in start..=end {
                let z = (t - start) as f64 / (end - start) as f64;
                for d in 0..shape.dims {
                    data[(t, d)] = origin[d] + amplitude * (bump(weights, d, z) - first[d]);
                }
            }
            origin = (0..shape.dims).map(|d| data[(end, d)]).collect();
        }
        for t in 0..shape.samples {
            for d in 0..shape.dims {
                data[(t, d)] += 1e-3 * (rng.random::<f64>() - 0.5) * 3.46;
            }
        }
        let mut interior: Vec<usize> = bounds[1..SEGMENTS].to_vec();
        let mut attempts = 0;
        while interior.len() < shape.candidates && attempts < 100_000 {
            attempts += 1;
            let c = rng.random_range(5..shape.samples - 5);
            if interior.iter().all(|&o| o.abs_diff(c) >= 5) {
                interior.push(c);
            }
        }
        interior.sort_unstable();
        let cuts = Cuts::new(shape.samples, interior).map_err(|e| e.to_string())?;
        trajectories.push(Trajectory::new(format!("demo_{index:05}"), data));
        all_cuts.push(cuts);
    }
    Ok((trajectories, all_cuts))
}

/// The slope of `ln y` on `ln x` by least squares.
fn exponent(points: &[(f64, f64)]) -> f64 {
    let logs: Vec<(f64, f64)> = points
        .iter()
        .map(|&(x, y)| (x.ln(), y.max(1e-12).ln()))
        .collect();
    let n = logs.len() as f64;
    let (mx, my) = (
        logs.iter().map(|p| p.0).sum::<f64>() / n,
        logs.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = logs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = logs.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

/// This process's peak resident memory (`VmHWM` of `/proc/self/status`), in MB.
fn peak_memory_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// User + system CPU seconds of this process so far (`/proc/self/stat`, clock ticks of 100 Hz).
fn cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            // The fields after the command name in parentheses; utime and stime are 14 and 15.
            let rest = s.rsplit_once(')')?.1;
            let fields: Vec<&str> = rest.split_whitespace().collect();
            let utime: f64 = fields.get(11)?.parse().ok()?;
            let stime: f64 = fields.get(12)?.parse().ok()?;
            Some((utime + stime) / 100.0)
        })
        .unwrap_or(f64::NAN)
}

/// The one-minute load average, as text.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "unknown".into())
}

/// The `--model` value of `model`.
fn model_name(model: SegmentModel) -> &'static str {
    match model {
        SegmentModel::Paper => "paper",
        _ => "semi-markov",
    }
}
