//! `cargo xtask <task>`: project tasks.
//!
//! - `reproduce-paper [--quick] [--data-dir DIR] [--out DIR]`: ProbS, the EM-GMM baseline and
//!   BP-AR-HMM on the built-in tasks and the real data, written up as `REPORT.md` with figures.
//! - `sweep [--quick] [--data-dir DIR] [--out DIR]`: sensitivity of ProbS to the prior, the
//!   regularisation and the start, written up as `SWEEP.md` with heat maps.
//! - `score [--only NAME] [--params JSON|FILE] [--seeds N] [--oracle] [--synthetic]
//!   [--heuristic SPEC]`: ProbS
//!   with one set of settings on every task with ground truth, one line per task (the built-in
//!   ones also over generator seeds 1..=N); `--synthetic`: the generators with an exact answer
//!   over seeds 1..=N (default 5) instead.
//!
//! - `objective-check [--seeds N] [--only NAME] [--data-dir DIR]`: does a candidate objective
//!   beyond the paper rank the true segmentation above the per-step and fine-shape answers
//!   and the truth's perturbations (issue 18; `docs/experiments.md`, "An objective check of a weight-space
//!   model")? The generators and built-in tasks for seeds 1..=N, then the real data.
//!
//! - `scale [--demonstrations 100,1000,10000] [--model paper|semi-markov]`: ProbS at fleet
//!   scale, each size in its own process: time by step, peak memory, CPU use, the fitted
//!   exponent of the cost in demonstrations (`BENCHMARKS.md` has the figures).
//!
//! One file per task (`reproduce.rs`, `score.rs`, `sweep.rs`, `objective_check.rs`); what they
//! share lives in `tasks.rs` (the task table, candidate cuts, the scoring of one fit),
//! `sensitivity.rs` (the one-at-a-time table and the heat maps), `seeds.rs` (the generator-seed
//! table) and `objectives.rs` (objectives compared up to rounding). The task
//! files import from those, never from each other.

mod exact;
mod objective_check;
mod objectives;
mod progress;
mod reproduce;
mod scale;
mod score;
mod seeds;
mod sensitivity;
mod sweep;
mod tasks;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "xtask", about = "probs project tasks")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Run the paper's evaluation on the built-in tasks and the real data; write REPORT.md.
    ReproducePaper {
        /// A smoke run for CI (small tasks, few iterations; about a minute on 2 cores).
        #[arg(long)]
        quick: bool,
        /// Real motion data (default: ../shared/datasets when it exists).
        #[arg(long)]
        data_dir: Option<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Only the tasks whose name contains this text.
        #[arg(long)]
        only: Option<String>,
    },
    /// ProbS with one set of settings on every task with ground truth, one line per task.
    Score {
        /// Settings as inline JSON (`{"prior": {"p_cut": 1e-8}}`) or a JSON file; missing fields take
        /// the defaults.
        #[arg(long)]
        params: Option<String>,
        /// Only the tasks whose name contains this text.
        #[arg(long)]
        only: Option<String>,
        /// Also score the true segmentation (snapped to the candidates) under ProbS's
        /// objective, and EM started from it.
        #[arg(long)]
        oracle: bool,
        /// Also draw the built-in tasks from generator seeds 2..=N and report their mean F1
        /// (a setting tuned on seed 1 alone is tuned on one draw) [default: 1; with
        /// --synthetic: 5, seeds 1..=N].
        #[arg(long)]
        seeds: Option<u64>,
        /// Instead of the usual tasks, the generators with an exact answer (their own candidate
        /// cuts): boundary F1, label NMI and Hamming distance, library size per seed.
        #[arg(long)]
        synthetic: bool,
        /// Real motion data (default: ../shared/datasets when it exists).
        #[arg(long)]
        data_dir: Option<PathBuf>,
        /// Candidate cuts from this heuristic on every task instead of the task's own (and
        /// without the true boundaries the real-letter task adds); several joined by `+`, e.g.
        /// `curvature+velocity-extrema:kind=minima`.
        #[arg(long)]
        heuristic: Option<String>,
    },
    /// ProbS at fleet scale: demonstrations of `--samples` × `--dims` with `--candidates`
    /// candidate cuts, EM from all cuts for one iteration with K ≤ `--primitives`; each size
    /// in its own process (time by step, peak memory, CPU use).
    Scale {
        /// Numbers of demonstrations, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "100,1000")]
        demonstrations: Vec<usize>,
        #[command(flatten)]
        shape: scale::Shape,
        /// Internal: run one size and print its measurements as JSON.
        #[arg(long, hide = true)]
        child: Option<usize>,
        /// Write every size's demonstrations, candidate cuts and Rust fit results to
        /// `DIR/n<N>/` (for `benches/peers/numpy_probs.py`) instead of the table.
        #[arg(long, value_name = "DIR")]
        export: Option<PathBuf>,
    },
    /// A candidate objective (a weight-space likelihood with each primitive's own fine mean,
    /// amplitude and misfit) on the true segmentation, the per-step and fine-shape answers and
    /// the truth's perturbations, one table per task.
    ObjectiveCheck {
        /// Generator seeds 1..=N.
        #[arg(long, default_value = "1")]
        seeds: u64,
        /// Only the tasks whose name contains this text.
        #[arg(long)]
        only: Option<String>,
        /// Real motion data (default: ../shared/datasets when it exists).
        #[arg(long)]
        data_dir: Option<PathBuf>,
    },
    /// ProbS over a grid of prior strength × regularisation × start; write SWEEP.md.
    Sweep {
        /// A small grid on a few demonstrations.
        #[arg(long)]
        quick: bool,
        /// Real motion data (default: ../shared/datasets when it exists).
        #[arg(long)]
        data_dir: Option<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    progress::start_ticker();
    let result = match cli.task {
        Task::ReproducePaper {
            quick,
            data_dir,
            out,
            only,
        } => reproduce::run(quick, data_dir, &out, only.as_deref()),
        Task::Score {
            params,
            only,
            oracle,
            seeds,
            synthetic,
            data_dir,
            heuristic,
        } => score::params_from(params.as_deref()).and_then(|p| {
            if synthetic {
                score::run_synthetic(&p, oracle, seeds.unwrap_or(5))
            } else {
                score::run(
                    data_dir,
                    only.as_deref(),
                    &p,
                    oracle,
                    seeds.unwrap_or(1),
                    heuristic.as_deref(),
                )
            }
        }),
        Task::ObjectiveCheck {
            seeds,
            only,
            data_dir,
        } => objective_check::run(seeds, only.as_deref(), data_dir),
        Task::Sweep {
            quick,
            data_dir,
            out,
        } => sweep::run(quick, data_dir, &out),
        Task::Scale {
            demonstrations,
            shape,
            child,
            export,
        } => match (child, export) {
            (_, Some(dir)) => scale::export(&demonstrations, &shape, &dir),
            (Some(n), None) => scale::child(n, &shape),
            (None, None) => scale::run(&demonstrations, &shape),
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("xtask: error: {message}");
            ExitCode::FAILURE
        }
    }
}
