//! The `probs` command-line tool: `probs segment` learns a library from demonstrations,
//! `probs inspect` summarises a library file.

mod cli;

use clap::{Args, Parser, Subcommand};
use probseg::{Error, Library, Likelihood, Params, Report, SegmentModel, Start, Trajectory};
use segment_graph::Cuts;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

mod cli_values;
use cli_values::*;

#[derive(Parser)]
#[command(
    name = "probs",
    version,
    about = "Learn movement primitive libraries from unlabeled demonstrations (ProbS)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Segment demonstrations and learn a movement primitive library.
    #[command(allow_negative_numbers = true)]
    Segment(Box<SegmentArgs>),
    /// Generate new trajectories with a learned library.
    #[command(allow_negative_numbers = true)]
    Sample(SampleArgs),
    /// Segment and label new demonstrations with a learned library.
    Predict(Box<cli::predict::PredictArgs>),
    /// Online recognition: per sample, the probability of each primitive running then.
    Recognize(Box<cli::recognize::RecognizeArgs>),
    /// Print a readable summary of a library file.
    Inspect {
        /// The library (`library.json`, or `.bin` for bincode).
        library: PathBuf,
    },
}

#[derive(Args)]
struct SegmentArgs {
    /// CSV or .npy files, or directories of them (sorted by name).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Output directory, replaced whole when the run succeeds (it must be new, empty, or an
    /// earlier result folder; it may not contain an input).
    #[arg(long)]
    out: PathBuf,
    /// Sampling interval of inputs without a time column (.npy files, CSV files without
    /// `t`/`time`) [default: 1].
    #[arg(long, value_parser = parse_dt)]
    dt: Option<f64>,
    /// Memory budget of the EM, e.g. 2G or 500M; runs whose estimate exceeds it are refused
    /// with a --max-span that fits [default: half the machine's memory].
    #[arg(long, allow_hyphen_values = true, value_parser = probseg::limits::parse_size)]
    memory_limit: Option<u64>,
    /// Use only these columns (comma-separated names); the others are not read, so they may
    /// hold text.
    #[arg(long, value_delimiter = ',')]
    columns: Option<Vec<String>>,
    /// Quaternion columns `w,x,y,z` to make sign-continuous (q ≡ −q) before segmenting.
    /// Without it, groups are detected from names like qw,qx,qy,qz where unambiguous.
    #[arg(long)]
    quaternion: Vec<String>,
    /// Do not detect quaternion columns by name.
    #[arg(long)]
    no_quaternion_detection: bool,
    /// Over-segmentation heuristic NAME[:key=value,...]; repeat for a union. Names and keys:
    /// zero-velocity (hysteresis, dims), curvature (threshold, dims), velocity-extrema (kind,
    /// prominence, dims), low-velocity (threshold, min_run, dims); dims is `all` or a
    /// `;`-separated list of column indices. Default: curvature and low-velocity
    /// (low-velocity alone for 1-D data) when neither --heuristic nor --cuts is given.
    #[arg(long = "heuristic")]
    heuristics: Vec<String>,
    /// Candidate cuts as CSV `file,index` (0-based row), added to those of --heuristic; without
    /// --heuristic they are the only candidates (the default heuristics are not used). `file`
    /// is the trajectory's name in the outputs: the path as given on the command line, or for a
    /// directory input the directory joined with the file name (e.g. `demos/a.csv`).
    #[arg(long)]
    cuts: Option<PathBuf>,
    /// Start EM from this segmentation instead of --start (no restarts): CSV `file,index` (as
    /// for --cuts) of the active cuts; a file without rows starts as one segment. Cuts that are
    /// not candidates are added to them, with a warning: more candidates change n̄, and with
    /// it the likelihood weight and the cut cost. With --max-iter 0 the result scores this
    /// segmentation (a ground truth, say) under ProbS's objective.
    #[arg(long, conflicts_with_all = ["initial_segmentation", "start", "restarts"])]
    initial_cuts: Option<PathBuf>,
    /// Start the semi-Markov EM from this labelled segmentation instead of --start and
    /// --restarts: CSV `file,segment,start,end,primitive`, the `segmentation.csv` of a result
    /// (copied out of its folder and edited, say) or a ground truth written the same way.
    /// `file` is the input's name as for --cuts. Each input's segments tile it, in increasing
    /// `segment` order: the first starts at row 0, each next one at the row where the one
    /// before ends (rows 0-based, `end` inclusive, so that row is in both), the last ends at
    /// the last row. The primitives are non-negative integers naming the classes, renumbered
    /// 0, 1, … in increasing order (the mapping is printed). Its cuts are added to the
    /// candidates as for --initial-cuts. With --max-iter 0 the result is the library learned
    /// from this segmentation, its objective, and that library's own most probable
    /// segmentation (which may differ from the one given).
    #[arg(long, conflicts_with_all = ["start", "restarts"])]
    initial_segmentation: Option<PathBuf>,
    /// Settings as a JSON file: the groups of probseg::Params, e.g. {"prior": {"strength": 2},
    /// "search": {"start": "annealed"}}; missing fields take their defaults, unknown keys are
    /// refused. The options below override it.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Prior probability p_c that a candidate cut is a true cut (Eq. 8) [default: automatic,
    /// from the prior strength].
    #[arg(long = "p-cut", value_parser = parse_p_cut)]
    p_cut: Option<f64>,
    /// Without --p-cut, each segment costs κ·(D·B/2)·ln(n̄) nats, the BIC of its weights: κ this
    /// value, D data columns, B basis functions, n̄ the mean length of the segments between
    /// consecutive candidate cuts; 0 gives the paper's neutral p_c = 0.5 [default: 1].
    #[arg(long, value_parser = non_negative_f64)]
    prior_strength: Option<f64>,
    /// Width of each basis function relative to the spacing of their centres [default: 0.5].
    #[arg(long, value_parser = positive_f64)]
    basis_width: Option<f64>,
    /// Segmentation model: semi-markov (durations per primitive and transitions between
    /// primitives; the library size paid for in the objective) or paper (independent segments,
    /// the size proposed by G-means) [default: semi-markov].
    #[arg(long, value_enum)]
    model: Option<SegmentModel>,
    /// Segment likelihood: per-step (the paper's independent samples), split (per-step on
    /// what the basis represents, the rest under one residual noise; for movements separated
    /// by pauses, with --prior-strength 2) or fine-shape (the whole segment as one Gaussian:
    /// weights, each primitive's fine shape, white noise; semi-Markov model only)
    /// [default: per-step].
    #[arg(long, value_enum)]
    likelihood: Option<Likelihood>,
    /// Weight c of every segment log-likelihood: `auto` calibrates the per-step likelihood to
    /// its effective sample size, c = min(1, B/n̄); 1 is the
    /// paper [default: auto].
    #[arg(long, value_name = "auto|C")]
    likelihood_weight: Option<String>,
    /// Perturbation restarts after the starts converge: EM from the best segmentation with
    /// each candidate cut flipped with probability search.restart_flip (0.25 unless set by
    /// --params), kept when the objective rises [default: 0].
    #[arg(long, value_parser = non_negative_usize)]
    restarts: Option<usize>,
    /// Pseudo-segments n0 of a prior pulling every primitive's covariance towards that of all
    /// segments, (N_k Σ_k + n0 Σ̄)/(N_k + n0); 0 turns it off [default: 0].
    #[arg(long, value_parser = non_negative_f64)]
    covariance_prior: Option<f64>,
    /// Extra k-means++ starts of the 2-means in G-means' split test, the lowest-inertia split
    /// tested; 0 is the paper's principal-component start alone [default: 0].
    #[arg(long, value_parser = non_negative_usize)]
    gmeans_split_starts: Option<usize>,
    /// Basis functions per dimension [default: 8].
    #[arg(long, value_parser = positive_usize)]
    basis: Option<usize>,
    /// Covariance regularisation, as a fraction of the data's variance [default: 0.001].
    #[arg(long, value_parser = non_negative_f64)]
    regularization: Option<f64>,
    /// Observation noise, as a fraction of each dimension's variance [default: 0.001].
    #[arg(long, value_parser = positive_f64)]
    noise: Option<f64>,
    /// Express each segment relative to its first sample: true or false [default: true].
    #[arg(long, value_name = "BOOL")]
    translation_invariant: Option<bool>,
    /// Centre and scale every dimension to unit variance first.
    #[arg(long)]
    scale: bool,
    /// A segment may skip at most L candidate cuts (default: no limit, as in the paper). Time
    /// and memory grow with the number of segments, about N·L for N candidates instead of
    /// N²/2: with thousands of candidates per trajectory, set L to a few times the number of
    /// candidates a primitive spans.
    /// `auto`: the largest L within --memory-limit (announced; no limit when everything fits).
    #[arg(long, value_name = "L|auto", value_parser = parse_max_span)]
    max_span: Option<MaxSpan>,
    /// Maximum number of ProbS iterations [default: 30].
    #[arg(long = "max-iter", value_parser = non_negative_usize)]
    max_iter: Option<usize>,
    /// Relative tolerance on the log-likelihood [default: 1e-6].
    #[arg(long, value_parser = positive_f64)]
    tol: Option<f64>,
    /// Stop after this many seconds at the next iteration's or move's end, with the best
    /// library so far (the result then depends on the machine's speed) [default: no limit].
    #[arg(long, value_name = "SECONDS", value_parser = positive_f64)]
    time_limit: Option<f64>,
    /// Where EM starts: all-cuts (the paper), all-segments, random-segmentation, best (those
    /// three, keeping the highest objective), or annealed (deterministic annealing from
    /// all-cuts: slower, often a higher objective) [default: best].
    #[arg(long, value_enum)]
    start: Option<Start>,
    /// Seed of all random choices [default: 0].
    #[arg(long, value_parser = parse_seed)]
    seed: Option<u64>,
    /// Worker threads (results do not depend on it).
    #[arg(long, value_parser = positive_usize)]
    threads: Option<usize>,
    /// Stop after iteration 0 and report the EM-GMM baseline (all candidate cuts active).
    #[arg(long)]
    baseline: bool,
    /// No progress bar, no summary.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
struct SampleArgs {
    /// The library (`library.json`).
    #[arg(long)]
    library: PathBuf,
    /// Output directory, replaced whole when the run succeeds (it must be new, empty, or an
    /// earlier sample folder).
    #[arg(long)]
    out: PathBuf,
    /// How many trajectories (at most 1000: one file each).
    #[arg(long, default_value_t = 1, value_parser = parse_count)]
    count: usize,
    /// Primitive ids to execute in order (otherwise sampled from the transition table).
    #[arg(long, value_delimiter = ',')]
    sequence: Option<Vec<usize>>,
    /// Via point `k:phase:x,y,...`: the k-th primitive of the sequence (0-based) passes through
    /// the position (data units, one value per library column) at the phase in [0, 1].
    /// Repeatable.
    #[arg(long = "via")]
    vias: Vec<String>,
    /// Standard deviation of the via points (data units; 0 = exact).
    #[arg(long, default_value_t = 0.0, value_parser = non_negative_f64)]
    via_std: f64,
    /// Multiply the primitives' covariances by this factor before conditioning.
    #[arg(long = "scale-cov", default_value_t = 1.0, value_parser = positive_f64)]
    scale_cov: f64,
    /// Execute the conditioned means instead of samples.
    #[arg(long)]
    mean: bool,
    /// Additive smoothing of the transition table when sampling sequences.
    #[arg(long, default_value_t = 0.0, value_parser = non_negative_f64)]
    smoothing: f64,
    /// Longest sampled sequence.
    #[arg(long, default_value_t = 12, value_parser = positive_usize)]
    max_length: usize,
    /// Sampling interval of the output (default: the training data's); each primitive keeps
    /// its duration in time.
    #[arg(long, value_parser = parse_dt)]
    dt: Option<f64>,
    /// Rows per primitive (default: the primitive's mean duration).
    #[arg(long, value_parser = positive_usize)]
    rows: Option<usize>,
    /// Seed.
    #[arg(long, default_value_t = 0, value_parser = parse_seed)]
    seed: u64,
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // Help and version go to stdout as clap prints them; usage errors become one line.
        Err(error) if !error.use_stderr() => error.exit(),
        Err(error) => {
            let text = error.to_string();
            let line = text.lines().next().unwrap_or_default();
            eprintln!("probs: {line}");
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Segment(args) => segment(&args),
        Command::Sample(args) => sample(&args),
        Command::Inspect { library } => cli::inspect::inspect(&library),
        Command::Predict(args) => cli::predict::run(&args),
        Command::Recognize(args) => cli::recognize::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("probs: error: {message}");
            ExitCode::FAILURE
        }
    }
}

fn params(args: &SegmentArgs) -> Result<Params, String> {
    let mut params = match &args.params {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("--params {}: {e}", path.display()))?;
            Params::from_json(&text, &format!("--params {}", path.display()))
                .map_err(|e| e.to_string())?
        }
        None => Params::default(),
    };
    /// The option's value, when given, replaces the setting.
    fn set<T: Clone>(setting: &mut T, option: Option<T>) {
        if let Some(value) = option {
            *setting = value;
        }
    }
    set(&mut params.prior.p_cut, args.p_cut.map(Some));
    set(&mut params.prior.strength, args.prior_strength);
    set(&mut params.basis.count, args.basis);
    set(&mut params.basis.width, args.basis_width);
    set(&mut params.model, args.model);
    set(&mut params.likelihood.kind, args.likelihood);
    set(&mut params.likelihood.noise, args.noise);
    set(
        &mut params.data.translation_invariant,
        args.translation_invariant,
    );
    set(&mut params.data.scale, args.scale.then_some(true));
    set(&mut params.mixture.regularization, args.regularization);
    set(&mut params.em.max_iterations, args.max_iter);
    set(&mut params.em.tolerance, args.tol);
    set(&mut params.em.time_limit, args.time_limit.map(Some));
    set(&mut params.memory_limit, args.memory_limit.map(Some));
    set(&mut params.search.start, args.start);
    if let Some(MaxSpan::Cuts(span)) = args.max_span {
        params.search.max_span = Some(span);
    }
    set(&mut params.search.restarts, args.restarts);
    set(
        &mut params.extensions.covariance_prior,
        args.covariance_prior,
    );
    set(
        &mut params.extensions.gmeans_split_starts,
        args.gmeans_split_starts,
    );
    set(&mut params.seed, args.seed);
    set(&mut params.threads, args.threads.map(Some));
    if let Some(weight) = &args.likelihood_weight {
        params.likelihood.weight = match weight.as_str() {
            "auto" => None,
            value => Some(value.parse::<f64>().map_err(|_| {
                format!("--likelihood-weight {value}: expected `auto` or a positive number")
            })?),
        };
    }
    if args.initial_segmentation.is_some() && params.model != SegmentModel::SemiMarkov {
        return Err(
            "--initial-segmentation starts the semi-Markov model; the paper's model (--model paper) has no labelled start"
                .into(),
        );
    }
    if args.baseline {
        if args.initial_cuts.is_some() {
            return Err("--baseline and --initial-cuts: choose one".into());
        }
        if args.initial_segmentation.is_some() {
            return Err("--baseline and --initial-segmentation: choose one".into());
        }
        params = params.max_iterations(0).start(Start::AllCuts);
    }
    params.validate().map_err(|e| option_message(&e))?;
    Ok(params)
}

/// Names the command-line option of a settings error.
fn option_message(error: &Error) -> String {
    match error {
        Error::Config { name, message } => {
            let flag = match *name {
                "prior.p_cut" => "--p-cut",
                "prior.strength" => "--prior-strength",
                "basis.count" => "--basis",
                "basis.width" => "--basis-width",
                "likelihood.noise" => "--noise",
                "likelihood.weight" => "--likelihood-weight",
                "mixture.regularization" => "--regularization",
                "em.max_iterations" => "--max-iter",
                "em.tolerance" => "--tol",
                "em.time_limit" => "--time-limit",
                "search.restarts" => "--restarts",
                "search.max_span" => "--max-span",
                "seed" => "--seed",
                "extensions.covariance_prior" => "--covariance-prior",
                "threads" => "--threads",
                _ => name,
            };
            format!("{flag}: {message}")
        }
        other => other.to_string(),
    }
}

fn load(args: &SegmentArgs) -> Result<Vec<Trajectory>, String> {
    let files = probseg::expand_inputs(&args.inputs).map_err(|e| e.to_string())?;
    let mut trajectories = Vec::with_capacity(files.len());
    let selected: Option<Vec<String>> = (args.columns.as_ref())
        .map(|columns| columns.iter().map(|c| c.trim().to_string()).collect());
    for file in &files {
        let mut trajectory = probseg::read_trajectory_columns(file, args.dt, selected.as_deref())
            .map_err(|e| e.to_string())?;
        if let Some(columns) = &selected {
            trajectory = trajectory
                .select_columns(columns)
                .map_err(|e| e.to_string())?;
        }
        fix_quaternions(args, &mut trajectory)?;
        if let Some(first) = trajectories.first() {
            let first: &Trajectory = first;
            if first.columns != trajectory.columns {
                return Err(format!(
                    "{}: columns [{}] differ from those of {} [{}]",
                    trajectory.name,
                    trajectory.columns.join(","),
                    first.name,
                    first.columns.join(",")
                ));
            }
        }
        trajectories.push(trajectory);
    }
    Ok(trajectories)
}

/// Makes quaternion columns sign-continuous: the groups named by `--quaternion`, else those
/// detected from the column names (unless `--no-quaternion-detection`).
fn fix_quaternions(args: &SegmentArgs, trajectory: &mut Trajectory) -> Result<(), String> {
    use probseg::orientation::{detect_quaternion_columns, make_continuous, parse_quaternion_spec};
    let groups = if args.quaternion.is_empty() {
        if args.no_quaternion_detection {
            Vec::new()
        } else {
            detect_quaternion_columns(&trajectory.columns)
        }
    } else {
        args.quaternion
            .iter()
            .map(|spec| {
                parse_quaternion_spec(spec, &trajectory.columns)
                    .map_err(|e| format!("--quaternion {spec}: {}: {e}", trajectory.name))
            })
            .collect::<Result<Vec<_>, _>>()?
    };
    if !groups.is_empty() {
        make_continuous(&mut trajectory.data, &groups)
            .map_err(|e| format!("{}: {e}", trajectory.name))?;
    }
    Ok(())
}

/// The candidate cuts of every trajectory: the heuristics', plus those of --cuts and of the
/// given start `initial` (--initial-cuts or --initial-segmentation).
fn candidates(
    args: &SegmentArgs,
    trajectories: &[Trajectory],
    initial: &cli::InitialStart,
) -> Result<Vec<Cuts>, String> {
    let mut specs = args.heuristics.clone();
    if specs.is_empty() && args.cuts.is_none() {
        specs.extend(default_heuristics(trajectories[0].dims()));
    }
    let parsed = specs
        .iter()
        .map(|s| {
            s.parse::<heuristics::Heuristic>()
                .map_err(|e| format!("--heuristic {s}: {e}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let explicit = match &args.cuts {
        Some(path) => Some((path, cli::cuts_file("--cuts", path, trajectories, true)?)),
        None => None,
    };
    let finder = heuristics::Candidates::new(parsed.clone());
    let mut all = Vec::with_capacity(trajectories.len());
    for trajectory in trajectories {
        all.push(if parsed.is_empty() {
            Cuts::new(trajectory.len(), Vec::new())
                .map_err(|e| format!("{}: {e}", trajectory.name))?
        } else {
            finder
                .find(trajectory.data.as_ref(), trajectory.dt)
                .map_err(|e| format!("{}: {e}", trajectory.name))?
        });
    }
    if let Some((path, explicit)) = &explicit {
        cli::add_cuts(&mut all, explicit, "--cuts", path)?;
    }
    // The two options conflict: at most one file gave the start.
    let path = args
        .initial_cuts
        .as_ref()
        .or(args.initial_segmentation.as_ref());
    if let (Some(lists), Some(path)) = (initial.cuts(), path) {
        let flag = initial.flag();
        let added = cli::add_cuts(&mut all, lists, flag, path)?;
        if added > 0 && !args.quiet {
            eprintln!(
                "probs: {flag} {}: {added} cuts were not candidates and were added to them (this changes n̄, the likelihood weight and the cut cost)",
                path.display()
            );
        }
    }
    Ok(all)
}

/// [`heuristics::default_heuristics`] as specifications.
fn default_heuristics(dims: usize) -> Vec<String> {
    heuristics::default_heuristics(dims)
        .into_iter()
        .map(str::to_string)
        .collect()
}

fn segment(args: &SegmentArgs) -> Result<(), String> {
    let mut params = params(args)?;
    let files = [
        &args.cuts,
        &args.initial_cuts,
        &args.initial_segmentation,
        &args.params,
    ];
    let read: Vec<&Path> = args
        .inputs
        .iter()
        .chain(files.into_iter().flatten())
        .map(PathBuf::as_path)
        .collect();
    check_out(&args.out, &read, RESULT_MARKERS)?;
    let trajectories = load(args)?;
    let initial = cli::initial_start(
        args.initial_segmentation.as_deref(),
        args.initial_cuts.as_deref(),
        &trajectories,
        args.quiet,
    )?;
    let cuts = candidates(args, &trajectories, &initial)?;
    let auto = matches!(args.max_span, Some(MaxSpan::Auto));
    check_memory(auto, args.quiet, &mut params, &trajectories, &cuts)?;
    let params = params;
    let bar = if args.quiet || !std::io::stderr().is_terminal() {
        indicatif::ProgressBar::hidden()
    } else {
        let bar = indicatif::ProgressBar::new(params.em.max_iterations as u64 + 1);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} {prefix} iteration {pos}/{len} [{elapsed}] {msg}",
            )
            .expect("valid template"),
        );
        // Visible from the start: projecting every segment and the EM-GMM baseline come
        // before the first record.
        bar.set_prefix("EM-GMM baseline,");
        bar.set_message(format!(
            "projecting the segments of {} trajectories, then G-means and the weighted EM-GMM",
            trajectories.len()
        ));
        bar.enable_steady_tick(std::time::Duration::from_millis(250));
        bar
    };
    let mut run = probseg::progress::FitProgress::new(&params, initial.cuts().is_some());
    let mut on_iteration = |it: &probseg::Iteration| {
        let cuts = it.active_cuts.iter().sum::<usize>() as f64 / it.active_cuts.len().max(1) as f64;
        // The tempered iterations of `--start annealed` count from 0 at every β and carry the
        // tempered objective: shown as such, without moving the bar.
        if let Some(beta) = it.tempered {
            bar.set_message(format!(
                "annealing at β = {beta}: {} primitives, {cuts:.1} cuts/trajectory, tempered log p = {:.4e}",
                it.primitives, it.log_likelihood
            ));
            return;
        }
        run.update(it);
        bar.set_prefix(format!("{},", run.describe()));
        let position = it.iteration as u64 + 1;
        if position > bar.length().unwrap_or(0) {
            bar.set_length(position);
        }
        bar.set_position(position);
        bar.set_message(format!(
            "{} primitives, {cuts:.1} cuts/trajectory, log p = {:.4e}",
            it.primitives, it.log_likelihood
        ));
    };
    let mut fit = match &initial {
        cli::InitialStart::Labelled(start) => params.fit_from_labelled_with_progress(
            &trajectories,
            &cuts,
            &start.cuts,
            &start.labels,
            &mut on_iteration,
        ),
        cli::InitialStart::Cuts(initial) => {
            params.fit_from_with_progress(&trajectories, &cuts, initial, &mut on_iteration)
        }
        cli::InitialStart::Default => {
            params.fit_with_progress(&trajectories, &cuts, &mut on_iteration)
        }
    }
    .map_err(|e| option_message(&e))?;
    bar.finish_and_clear();
    fit.probs.library.application = cli::application(
        &args.heuristics,
        args.cuts.is_some(),
        &args.quaternion,
        args.no_quaternion_detection,
        &trajectories[0].columns,
    );
    fit.baseline.library.application = fit.probs.library.application.clone();
    let baseline_only = args.baseline;
    let given = [
        ("--cuts", args.cuts.as_deref()),
        ("--initial-cuts", args.initial_cuts.as_deref()),
        (
            "--initial-segmentation",
            args.initial_segmentation.as_deref(),
        ),
    ];
    let names: Vec<String> = trajectories.iter().map(|t| t.name.clone()).collect();
    let report = Report::new(&names, &fit, &params, baseline_only).with_files(given);
    write_outputs(&args.out, &trajectories, &fit, &report, baseline_only)?;
    if !args.quiet {
        let model = if baseline_only {
            &fit.baseline
        } else {
            &fit.probs
        };
        let n = trajectories.len() as f64;
        let kept: usize = model.segmentations.iter().map(|s| s.cuts.len()).sum();
        let candidates: usize = fit.candidates.iter().map(Vec::len).sum();
        let bits = |m: &probseg::Model| {
            m.segmentations
                .iter()
                .map(|s| probseg::encoding_bits(s.segments.len(), m.library.len()))
                .sum::<f64>()
                / n
        };
        let objective = if baseline_only {
            String::new()
        } else {
            format!(", objective {:.6e}", fit.objective)
        };
        eprintln!(
            "probs: {} trajectories, {} primitives, {:.1} of {:.1} cuts kept per trajectory, {:.1} bits per trajectory (EM-GMM {:.1}){objective}, {:.2} s -> {}",
            trajectories.len(),
            model.library.len(),
            kept as f64 / n,
            candidates as f64 / n,
            bits(model),
            bits(&fit.baseline),
            fit.seconds,
            args.out.display()
        );
        if !baseline_only {
            match fit.ending {
                probseg::Ending::Stopped => eprintln!(
                    "probs: EM stopped where its next M-step would lower the objective; the library is not a fixed point of EM (report.json, last iteration)"
                ),
                probseg::Ending::TimeLimit => eprintln!(
                    "probs: the time limit (--time-limit {} s) ran out; the library is the best found by then and depends on this machine's speed",
                    params.em.time_limit.unwrap_or(0.0)
                ),
                probseg::Ending::IterationCap => eprintln!(
                    "probs: EM did not converge in --max-iter {}; raise it to continue",
                    params.em.max_iterations
                ),
                _ => {}
            }
        }
    }
    Ok(())
}

/// Files of which one marks a folder as an earlier `probs segment` result.
const RESULT_MARKERS: &[&str] = &["report.json", "library.json"];

fn write_outputs(
    out: &Path,
    trajectories: &[Trajectory],
    fit: &probseg::Fit,
    report: &Report,
    baseline_only: bool,
) -> Result<(), String> {
    // Everything is written into a fresh folder beside `out`, then moved into place at once.
    let folder = probseg::io::ResultFolder::new(out, RESULT_MARKERS).map_err(|e| e.to_string())?;
    let staging = folder.path().to_path_buf();
    let out = staging.as_path();
    let plots = out.join("plots");
    std::fs::create_dir_all(&plots).map_err(|e| format!("{}: {e}", plots.display()))?;
    let model = if baseline_only {
        &fit.baseline
    } else {
        &fit.probs
    };
    let names: Vec<String> = trajectories.iter().map(|t| t.name.clone()).collect();
    let write = |path: PathBuf, bytes: &[u8]| {
        probseg::io::write_atomic(&path, bytes).map_err(|e| e.to_string())
    };
    model
        .library
        .save(&out.join("library.json"))
        .map_err(|e| e.to_string())?;
    write(
        out.join("segmentation.csv"),
        probseg::segmentation_csv(&names, model).as_bytes(),
    )?;
    write(out.join("report.json"), report.to_json().as_bytes())?;
    for (i, trajectory) in trajectories.iter().enumerate() {
        let stem = Path::new(&trajectory.name)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let svg = probseg::plots::trajectory_svg(trajectory, &fit.candidates[i], model, i);
        write(
            plots.join(format!("trajectory_{i:03}_{stem}.svg")),
            svg.as_bytes(),
        )?;
    }
    write(
        plots.join("primitives.svg"),
        probseg::plots::primitives_svg(trajectories, model).as_bytes(),
    )?;
    let history = if baseline_only {
        &fit.history[..1]
    } else {
        &fit.history[..]
    };
    write(
        plots.join("iterations.svg"),
        probseg::plots::history_svg(history).as_bytes(),
    )?;
    folder.commit().map_err(|e| e.to_string())
}

fn sample(args: &SampleArgs) -> Result<(), String> {
    use probseg::sequencing::{Execution, SequenceVia, execute_at};
    use rand::SeedableRng;
    check_out(&args.out, &[args.library.as_path()], &["samples.svg"])?;
    let library = Library::load(&args.library).map_err(|e| e.to_string())?;
    if !(args.scale_cov.is_finite() && args.scale_cov > 0.0) {
        return Err(format!("--scale-cov {}: must be positive", args.scale_cov));
    }
    if !(args.smoothing.is_finite() && args.smoothing >= 0.0) {
        return Err(format!(
            "--smoothing {}: must be non-negative",
            args.smoothing
        ));
    }
    if !(args.via_std.is_finite() && args.via_std >= 0.0) {
        return Err(format!("--via-std {}: must be non-negative", args.via_std));
    }
    let mut vias = Vec::with_capacity(args.vias.len());
    for text in &args.vias {
        let mut via: SequenceVia = text.parse().map_err(|e: Error| format!("--via: {e}"))?;
        via.std = args.via_std;
        vias.push(via);
    }
    let execution = Execution {
        mean: args.mean,
        covariance_scale: args.scale_cov,
        velocity_continuity: true,
        velocity_shift_limit: None,
        rows: args.rows,
    };
    let mut rng = rand::rngs::StdRng::seed_from_u64(args.seed);
    let mut samples = Vec::with_capacity(args.count);
    let mut sequences = Vec::with_capacity(args.count);
    for _ in 0..args.count {
        let sequence = match &args.sequence {
            Some(s) => s.clone(),
            None => library
                .transitions
                .sample_sequence(&mut rng, args.smoothing, args.max_length)
                .map_err(|e| e.to_string())?,
        };
        let dt = args.dt.unwrap_or(library.dt);
        let executed = execute_at(&library, &sequence, &vias, &execution, dt, &mut rng)
            .map_err(|e| e.to_string())?;
        samples.push(executed);
        sequences.push(sequence);
    }
    let folder =
        probseg::io::ResultFolder::new(&args.out, &["samples.svg"]).map_err(|e| e.to_string())?;
    for (i, (executed, sequence)) in samples.iter().zip(&sequences).enumerate() {
        let mut text = format!("t,{}\n", library.columns.join(","));
        for t in 0..executed.trajectory.nrows() {
            text.push_str(&format!("{}", t as f64 * executed.dt));
            for d in 0..library.dims() {
                text.push_str(&format!(",{}", executed.trajectory[(t, d)]));
            }
            text.push('\n');
        }
        let name = format!("sample_{i:03}.csv");
        probseg::io::write_atomic(&folder.path().join(&name), text.as_bytes())
            .map_err(|e| e.to_string())?;
        let ids: Vec<String> = sequence.iter().map(usize::to_string).collect();
        let shown = args.out.join(&name);
        eprintln!("{}: primitives {}", shown.display(), ids.join(","));
    }
    // The training demonstrations, where they can still be read, as grey context.
    let demonstrations: Vec<Trajectory> = library
        .training
        .iter()
        .filter_map(|name| probseg::read_trajectory(Path::new(name)).ok())
        .filter_map(|t| t.select_columns(&library.columns).ok())
        .collect();
    let svg = probseg::plots::samples_svg(&demonstrations, &samples, &sequences, library.dt);
    probseg::io::write_atomic(&folder.path().join("samples.svg"), svg.as_bytes())
        .map_err(|e| e.to_string())?;
    folder.commit().map_err(|e| e.to_string())
}
