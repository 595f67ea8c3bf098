//! Value parsers of the `probs` command line (a module of the binary, `src/main.rs`): every
//! numeric flag accepts negative numbers and answers with its own range.

use probseg::{Params, Trajectory};
use segment_graph::Cuts;
use std::path::Path;

/// `--max-span`: a number of candidate cuts, or the largest within the memory budget.
#[derive(Clone, Copy, Debug)]
pub(crate) enum MaxSpan {
    /// At most this many candidate cuts skipped.
    Cuts(usize),
    /// The largest span within the memory budget.
    Auto,
}

/// The most `probs sample --count` writes (one file each).
pub(crate) const MAX_SAMPLE_COUNT: usize = 1000;

/// A number as the user typed it, with a message naming what is expected.
pub(crate) fn number(text: &str, expected: &str) -> Result<f64, String> {
    let value: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a number; expected {expected}"))?;
    if !value.is_finite() {
        return Err(format!("`{text}` is not finite; expected {expected}"));
    }
    if value != 0.0 && !value.is_normal() {
        return Err(format!(
            "`{text}` is below the smallest normal number ({:e}); expected {expected}",
            f64::MIN_POSITIVE
        ));
    }
    Ok(value)
}

pub(crate) fn positive_f64(text: &str) -> Result<f64, String> {
    let expected = "a positive number";
    match number(text, expected)? {
        v if v > 0.0 => Ok(v),
        v => Err(format!("{v} is not positive; expected {expected}")),
    }
}

pub(crate) fn non_negative_f64(text: &str) -> Result<f64, String> {
    let expected = "a number of at least 0";
    match number(text, expected)? {
        v if v >= 0.0 => Ok(v),
        v => Err(format!("{v} is negative; expected {expected}")),
    }
}

pub(crate) fn parse_p_cut(text: &str) -> Result<f64, String> {
    let expected = "a probability strictly between 0 and 1";
    match number(text, expected)? {
        v if v > 0.0 && v < 1.0 && 1.0 - v >= f64::EPSILON => Ok(v),
        v => Err(format!("{v} is not {expected}")),
    }
}

pub(crate) fn parse_dt(text: &str) -> Result<f64, String> {
    let dt = positive_f64(text)?;
    probseg::data::check_dt(dt, "dt").map_err(|_| {
        format!(
            "{dt} is outside [{}, {}] (seconds per row)",
            probseg::data::MIN_DT,
            probseg::data::MAX_DT
        )
    })
}

/// An integer of at least `min`, with a message naming the range.
pub(crate) fn integer(text: &str, min: u64, max: u64) -> Result<u64, String> {
    let range = if max == u64::MAX {
        format!("an integer of at least {min}")
    } else {
        format!("an integer from {min} to {max}")
    };
    let value: i128 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not an integer; expected {range}"))?;
    if value < i128::from(min) || value > i128::from(max) {
        return Err(format!("{value} is out of range; expected {range}"));
    }
    Ok(value as u64)
}

pub(crate) fn non_negative_usize(text: &str) -> Result<usize, String> {
    integer(text, 0, usize::MAX as u64).map(|v| v as usize)
}

pub(crate) fn positive_usize(text: &str) -> Result<usize, String> {
    integer(text, 1, usize::MAX as u64).map(|v| v as usize)
}

pub(crate) fn parse_seed(text: &str) -> Result<u64, String> {
    integer(text, 0, u64::MAX)
}

pub(crate) fn parse_count(text: &str) -> Result<usize, String> {
    integer(text, 1, MAX_SAMPLE_COUNT as u64).map(|v| v as usize)
}

pub(crate) fn parse_max_span(text: &str) -> Result<MaxSpan, String> {
    if text.trim() == "auto" {
        return Ok(MaxSpan::Auto);
    }
    non_negative_usize(text)
        .map(MaxSpan::Cuts)
        .map_err(|e| format!("{e}, or `auto`"))
}

/// Refuses, before any work, an output folder that the result folder may not replace
/// whole: one that is, or contains, one of the files the run reads, or a folder of other
/// files than a result's `markers` ([`probseg::io::ResultFolder::check`]).
pub(crate) fn check_out(out: &Path, inputs: &[&Path], markers: &[&str]) -> Result<(), String> {
    for input in inputs {
        if probseg::io::is_within(input, out) {
            return Err(format!(
                "--out {}: it contains the input {}, and the result folder is replaced whole; choose another folder",
                out.display(),
                input.display()
            ));
        }
    }
    probseg::io::ResultFolder::check(out, markers).map_err(|e| e.to_string())
}

/// Checks the EM's memory estimate against [`Params::memory_limit`] (`--memory-limit`) and
/// applies `--max-span auto` (`auto`), announcing the span unless `quiet`. The fit checks the
/// same budget again before it allocates.
pub(crate) fn check_memory(
    auto: bool,
    quiet: bool,
    params: &mut Params,
    trajectories: &[Trajectory],
    cuts: &[Cuts],
) -> Result<(), String> {
    use probseg::limits;
    let dims = trajectories.first().map_or(0, Trajectory::dims);
    let budget = params.memory_limit.unwrap_or_else(limits::default_budget);
    let announcement =
        limits::fit_in_memory(params, dims, cuts, budget, auto).map_err(|e| e.to_string())?;
    if let (Some(announcement), false) = (announcement, quiet) {
        eprintln!("probs: {announcement}");
    }
    Ok(())
}
