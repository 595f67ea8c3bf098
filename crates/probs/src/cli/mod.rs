//! The subcommands that apply a learned library to new demonstrations: `probs predict`
//! (segment and label them offline) and `probs recognize` (online, per sample).

pub mod inspect;
pub mod predict;
pub mod recognize;

use clap::Args;
use probseg::{Library, Trajectory};
use segment_graph::Cuts;
use std::path::{Path, PathBuf};

/// How a library's new demonstrations get their candidate cuts (shared by both subcommands).
#[derive(Args)]
pub struct CutOptions {
    /// Over-segmentation heuristic NAME[:key=value,...] (repeatable; as for `probs segment`)
    /// instead of the heuristics stored in the library.
    #[arg(long = "heuristic")]
    pub heuristics: Vec<String>,
    /// Extra candidate cuts as CSV `file,index` (0-based rows), added to the heuristics'; with
    /// no heuristic (given or stored), the only candidates.
    #[arg(long)]
    pub cuts: Option<PathBuf>,
}

impl CutOptions {
    /// The files read besides the demonstrations: the library and `--cuts`.
    pub fn read_with<'a>(&'a self, library: &'a Path, inputs: &'a [PathBuf]) -> Vec<&'a Path> {
        inputs
            .iter()
            .map(PathBuf::as_path)
            .chain([library])
            .chain(self.cuts.as_deref())
            .collect()
    }
}

/// Reads the inputs (files or directories, as `probs segment` does) and prepares each one as
/// the library's training data were ([`Library::prepare`]).
pub fn load(library: &Library, inputs: &[PathBuf]) -> Result<Vec<Trajectory>, String> {
    let files = probseg::expand_inputs(inputs).map_err(|e| e.to_string())?;
    files
        .iter()
        .enumerate()
        .map(|(index, file)| {
            // Only the library's columns are read: others may be anything.
            let trajectory = probseg::read_trajectory_columns(file, None, Some(&library.columns))
                .map_err(|e| e.to_string())?;
            library
                .prepare(&trajectory, index)
                .map_err(|e| e.to_string())
        })
        .collect()
}

/// The candidate cuts of every (prepared) trajectory: the given heuristics or else the
/// library's, plus the cuts of `--cuts`. With `strict`, a `--cuts` file may name only inputs
/// (as for `probs segment`); otherwise the rows of other files are ignored (one stream out of
/// a training cuts file).
pub fn candidates(
    library: &Library,
    options: &CutOptions,
    trajectories: &[Trajectory],
    strict: bool,
) -> Result<Vec<Cuts>, String> {
    let mut library = library.clone();
    if !options.heuristics.is_empty() {
        for spec in &options.heuristics {
            spec.parse::<heuristics::Heuristic>()
                .map_err(|e| format!("--heuristic {spec}: {e}"))?;
        }
        library.application.heuristics = options.heuristics.clone();
    }
    let explicit = match &options.cuts {
        Some(path) => Some((path, cuts_file("--cuts", path, trajectories, strict)?)),
        None => None,
    };
    let stored = !library.application.heuristics.is_empty();
    if !stored && explicit.is_none() {
        return Err(
            "the library stores no heuristic (its training cuts were given): give --heuristic or --cuts"
                .into(),
        );
    }
    let mut all = Vec::with_capacity(trajectories.len());
    for (index, trajectory) in trajectories.iter().enumerate() {
        let cuts = if stored {
            library
                .candidates(trajectory, index)
                .map_err(|e| e.to_string())?
        } else {
            Cuts::new(trajectory.len(), Vec::new())
                .map_err(|e| format!("{}: {e}", trajectory.name))?
        };
        all.push(match &explicit {
            Some((path, lists)) => heuristics::merge_cuts(&cuts, &lists[index])
                .map_err(|e| format!("--cuts {}: {e}", path.display()))?,
            None => cuts,
        });
    }
    Ok(all)
}

/// Reads a `file,index` CSV of cuts given by option `flag`; every cut must lie strictly inside
/// its trajectory, and with `strict` every file must be an input. One sorted list per
/// trajectory.
pub fn cuts_file(
    flag: &str,
    path: &Path,
    trajectories: &[Trajectory],
    strict: bool,
) -> Result<Vec<Vec<usize>>, String> {
    let map = heuristics::read_cuts_csv(path).map_err(|e| format!("{flag}: {e}"))?;
    if let Some(name) = map
        .keys()
        .find(|name| strict && !trajectories.iter().any(|t| &t.name == *name))
    {
        return Err(format!(
            "{flag} {}: file `{name}` is not one of the inputs",
            path.display()
        ));
    }
    trajectories
        .iter()
        .map(|trajectory| {
            let cuts = map.get(&trajectory.name).cloned().unwrap_or_default();
            match cuts.iter().find(|&&c| c == 0 || c + 1 >= trajectory.len()) {
                Some(bad) => Err(format!(
                    "{flag} {}: cut {bad} for {} is not strictly inside its {} rows",
                    path.display(),
                    trajectory.name,
                    trajectory.len()
                )),
                None => Ok(cuts),
            }
        })
        .collect()
}

/// The start `probs segment` was given: the labelled segmentation of
/// `--initial-segmentation` (`labelled`) or the cuts of `--initial-cuts` (`cuts`); unless
/// `quiet`, says how the given primitives were renumbered.
pub fn initial_start(
    labelled: Option<&Path>,
    cuts: Option<&Path>,
    trajectories: &[Trajectory],
    quiet: bool,
) -> Result<InitialStart, String> {
    if let Some(path) = labelled {
        let names: Vec<String> = trajectories.iter().map(|t| t.name.clone()).collect();
        let start = probseg::read_segmentation_csv(path, &names)
            .and_then(|segments| probseg::labelled_start(trajectories, &segments))
            .map_err(|e| format!("--initial-segmentation: {e}"))?;
        if !quiet && start.primitives.iter().enumerate().any(|(k, &p)| k != p) {
            let pairs: Vec<String> = start
                .primitives
                .iter()
                .enumerate()
                .map(|(k, p)| format!("{p} → {k}"))
                .collect();
            eprintln!(
                "probs: --initial-segmentation: its primitives are renumbered {}",
                pairs.join(", ")
            );
        }
        return Ok(InitialStart::Labelled(start));
    }
    Ok(match cuts {
        Some(path) => InitialStart::Cuts(cuts_file("--initial-cuts", path, trajectories, true)?),
        None => InitialStart::Default,
    })
}

/// Where `probs segment` starts EM ([`initial_start`]).
pub enum InitialStart {
    /// The settings' start (`--start`).
    Default,
    /// The active interior cuts of every trajectory (`--initial-cuts`).
    Cuts(Vec<Vec<usize>>),
    /// A labelled segmentation (`--initial-segmentation`).
    Labelled(probseg::LabelledStart),
}

impl InitialStart {
    /// The initial cuts of every trajectory, if a start was given.
    pub fn cuts(&self) -> Option<&[Vec<usize>]> {
        match self {
            InitialStart::Default => None,
            InitialStart::Cuts(cuts) => Some(cuts),
            InitialStart::Labelled(start) => Some(&start.cuts),
        }
    }

    /// The option that gave the start.
    pub fn flag(&self) -> &'static str {
        match self {
            InitialStart::Labelled(_) => "--initial-segmentation",
            _ => "--initial-cuts",
        }
    }
}

/// Adds `lists` (one per trajectory, from the file `path` of option `flag`) to the candidate
/// cuts `all`; returns how many of them were not candidates before.
pub fn add_cuts(
    all: &mut [Cuts],
    lists: &[Vec<usize>],
    flag: &str,
    path: &Path,
) -> Result<usize, String> {
    let mut added = 0;
    for (cuts, extra) in all.iter_mut().zip(lists) {
        added += extra
            .iter()
            .filter(|c| cuts.interior().binary_search(c).is_err())
            .count();
        *cuts = heuristics::merge_cuts(cuts, extra)
            .map_err(|e| format!("{flag} {}: {e}", path.display()))?;
    }
    Ok(added)
}

/// The file stem of a trajectory's name, for output file names.
pub fn stem(trajectory: &Trajectory) -> String {
    Path::new(&trajectory.name)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Writes `bytes` to `path` atomically, the error as a one-line message.
pub fn write(path: &Path, bytes: &[u8]) -> Result<(), String> {
    probseg::io::write_atomic(path, bytes).map_err(|e| e.to_string())
}

/// Prints `text` to standard output. A reader that closed the pipe early (`probs recognize …
/// | head`) wanted no more: that ends the output quietly instead of a panic.
///
/// # Errors
/// Any other write error, named.
pub fn print_stdout(text: &str) -> Result<(), String> {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    match stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
    {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(format!("standard output: {e}"))
        }
        _ => Ok(()),
    }
}

/// What `probs segment` stores in its library for applying it later: the heuristics that cut
/// the training data (`curvature` and `low-velocity`, or `low-velocity` alone for 1-D data,
/// when neither heuristics nor cuts were given, as `segment` does), and the quaternion groups
/// it made continuous (given by `--quaternion`, or detected from `columns` unless
/// `no_detection`), by column name.
pub fn application(
    heuristics: &[String],
    cuts_given: bool,
    quaternion: &[String],
    no_detection: bool,
    columns: &[String],
) -> probseg::Application {
    use probseg::orientation::{detect_quaternion_columns, parse_quaternion_spec};
    let heuristics = if heuristics.is_empty() && !cuts_given {
        crate::default_heuristics(columns.len())
    } else {
        heuristics.to_vec()
    };
    let groups = if !quaternion.is_empty() {
        quaternion
            .iter()
            .filter_map(|spec| parse_quaternion_spec(spec, columns).ok())
            .collect()
    } else if no_detection {
        Vec::new()
    } else {
        detect_quaternion_columns(columns)
    };
    probseg::Application {
        heuristics,
        quaternions: groups
            .iter()
            .map(|g| g.columns.map(|c| columns[c].clone()))
            .collect(),
    }
}
