//! `probs recognize`: online recognition of one demonstration with a learned library
//! ([`probseg::Library::recognize_samples`]): per sample, the probability of each primitive
//! running then, from the samples up to it only.

use super::CutOptions;
use clap::Args;
use probseg::Library;
use std::fmt::Write as _;
use std::path::PathBuf;

/// The arguments of `probs recognize`.
#[derive(Args)]
pub struct RecognizeArgs {
    /// The library (`library.json`, or `.bin`).
    #[arg(long)]
    pub library: PathBuf,
    /// One CSV or .npy file.
    pub input: PathBuf,
    /// Output directory for `recognition.csv` and `recognition.svg`, replaced whole when the
    /// run succeeds (it must be new, empty, or an earlier recognition folder); without it the
    /// CSV goes to standard output.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Where the candidate cuts come from.
    #[command(flatten)]
    pub cuts: CutOptions,
}

/// The file that marks a folder as an earlier `probs recognize --out` result.
const MARKERS: &[&str] = &["recognition.csv"];

/// Runs `probs recognize`.
pub fn run(args: &RecognizeArgs) -> Result<(), String> {
    // Written whole or not at all, and never over a folder of other files (refused before any
    // work).
    if let Some(out) = &args.out {
        let inputs = std::slice::from_ref(&args.input);
        crate::cli_values::check_out(out, &args.cuts.read_with(&args.library, inputs), MARKERS)?;
    }
    let library = Library::load(&args.library).map_err(|e| e.to_string())?;
    if args.input.is_dir() {
        return Err(format!(
            "{}: is a directory; recognize takes one demonstration",
            args.input.display()
        ));
    }
    let trajectories = super::load(&library, std::slice::from_ref(&args.input))?;
    let cuts = super::candidates(&library, &args.cuts, &trajectories, false)?;
    let trajectory = &trajectories[0];
    let (_, recognition) = library
        .recognize_trajectory(trajectory, 0, Some(&cuts[0]))
        .map_err(|e| e.to_string())?;
    let mut csv = String::from("row,time");
    for k in 0..recognition.primitives {
        let _ = write!(csv, ",primitive_{k}");
    }
    csv.push_str(",most_probable\n");
    let best = recognition.most_probable();
    for (t, label) in best.iter().enumerate() {
        let _ = write!(csv, "{t},{}", t as f64 * trajectory.dt);
        for p in recognition.at(t) {
            let _ = write!(csv, ",{p}");
        }
        let _ = writeln!(csv, ",{label}");
    }
    match &args.out {
        None => super::print_stdout(&csv)?,
        Some(out) => {
            let folder = probseg::io::ResultFolder::new(out, MARKERS).map_err(|e| e.to_string())?;
            let staging = folder.path();
            super::write(&staging.join("recognition.csv"), csv.as_bytes())?;
            let svg = probseg::recognition_plot::recognition_svg(
                trajectory,
                cuts[0].interior(),
                &recognition,
            );
            super::write(&staging.join("recognition.svg"), svg.as_bytes())?;
            folder.commit().map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}
