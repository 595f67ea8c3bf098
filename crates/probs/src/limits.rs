//! Resource limits checked before the work starts: the EM's memory, estimated from the number
//! of segments of the segment graphs, against a budget (by default a fraction of the machine's
//! memory, read from `/proc/meminfo`), and the largest maximum span that fits.
//!
//! The EM keeps, for every segment of every graph, its prior, length and owner, and per
//! primitive its likelihood and responsibilities; an M-step gathers the projections `W`
//! (Eq. 19, `D·B` values) of the segments it uses, all of them in the worst case; the
//! per-segment cost is [`bytes_per_segment`]. Without a maximum span a trajectory of `N`
//! candidate cuts has `(N+1)(N+2)/2` segments, so 10⁴ candidates would need some 10⁸ segments.

use crate::error::{Error, Result};
use crate::params::Params;
use segment_graph::Cuts;

/// Fraction of the machine's memory ([`machine_memory`]) the default budget allows.
pub const DEFAULT_MEMORY_FRACTION: f64 = 0.5;

/// The budget when the machine's memory cannot be read: 4 GiB.
pub const FALLBACK_BUDGET: u64 = 4 << 30;

/// Primitives assumed for the per-primitive arrays when estimating (the library size is only
/// known after G-means; libraries are rarely larger).
pub const ASSUMED_PRIMITIVES: u128 = 16;

/// Bytes that do not depend on the number of segments (the program, the data, thread stacks).
pub const FIXED_BYTES: u128 = 64 << 20;

/// Bytes the EM may keep of the features of the segment lengths (8 bytes per row and basis
/// function), computed once for the run instead of in every E-step; lengths beyond are
/// computed when scored.
pub const FEATURE_CACHE_BYTES: u128 = 64 << 20;

/// Bytes the EM may keep of the projections `W` of all segments (`8·D·B` per segment) for the
/// run; beyond, each M-step projects the segments it uses (the split likelihood keeps them
/// whatever their size: it reads them in every E-step).
pub const PROJECTION_CACHE_BYTES: u128 = 256 << 20;

/// Estimated peak bytes per segment for `dims` columns and `basis` functions per dimension:
/// the projection row an M-step gathers and the weighted EM-GMM's copy of it (`2·D·B` values;
/// a start on all segments gathers every one), a fixed part (prior, length, owner,
/// weights, factors, the segment itself) and per assumed primitive a likelihood,
/// responsibilities and the semi-Markov messages.
pub fn bytes_per_segment(dims: usize, basis: usize) -> u128 {
    let width = dims as u128 * basis as u128;
    // Calibrated on noisy 2-D data (D·B = 16): about 1.2 KB per segment measured at 8·10⁴
    // segments, 1.9 KB at 3·10⁶ (issue 19); the estimate is 1.8 KB there.
    let fixed = 512;
    let per_primitive = 8 * 8;
    fixed + 16 * width + per_primitive * ASSUMED_PRIMITIVES
}

/// The most weights per segment (`D` columns × `B` basis functions): every primitive holds a
/// `D·B × D·B` covariance and every M-step factorises it.
pub const MAX_WEIGHTS_PER_SEGMENT: usize = 1024;

/// Checks `D·B` against [`MAX_WEIGHTS_PER_SEGMENT`].
///
/// # Errors
/// [`Error::TooLarge`] naming `--basis` and `--columns`.
pub fn check_width(dims: usize, basis: usize) -> Result<()> {
    let width = dims as u128 * basis as u128;
    if width > MAX_WEIGHTS_PER_SEGMENT as u128 {
        return Err(Error::too_large(
            format!("{dims} columns × --basis {basis}: weights per segment"),
            width,
            MAX_WEIGHTS_PER_SEGMENT as u128,
            "(each primitive holds their square as a covariance); choose fewer columns with --columns or a smaller --basis",
        ));
    }
    Ok(())
}

/// Number of segments of a graph with `n` interior candidate cuts whose segments skip at most
/// `span` of them (`None`: all segments).
pub fn graph_segments(n: usize, span: Option<usize>) -> u128 {
    let span = span.map_or(n, |l| l.min(n)) as u128;
    let starts = n as u128 + 1;
    let width = span + 1;
    (starts - width + 1) * width + width * (width - 1) / 2
}

/// What the EM would need for given candidate cuts and maximum span.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MemoryEstimate {
    /// Segments of all graphs.
    pub segments: u128,
    /// Estimated peak bytes.
    pub bytes: u128,
}

/// The estimate for `cuts` (one per trajectory) with `dims` columns, the basis and worker
/// threads of `params` (each thread keeps [`promp::KEPT_BYTES_PER_THREAD`]) and the maximum
/// span `span`.
pub fn estimate(
    params: &Params,
    dims: usize,
    cuts: &[Cuts],
    span: Option<usize>,
) -> MemoryEstimate {
    let segments: u128 = cuts
        .iter()
        .map(|c| graph_segments(c.interior().len(), span))
        .sum();
    // Each worker thread keeps the buffers of the per-step marginals it built last.
    let threads = params.threads.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    MemoryEstimate {
        segments,
        bytes: FIXED_BYTES
            + FEATURE_CACHE_BYTES
            + threads as u128 * promp::KEPT_BYTES_PER_THREAD as u128
            + segments * bytes_per_segment(dims, params.basis.count)
            + if params.likelihood.kind == crate::Likelihood::FineShape {
                segments * fine_bytes_per_segment(dims, params.basis.count)
            } else {
                0
            },
    }
}

/// What the fine-shape likelihood keeps of every segment for the run
/// (`promp::fine::SegmentStats`: `ŵ`, `Mᵀ Vᵀ s_d` on the finer basis, two energies per
/// dimension, the vectors' headers) and its geometry's index.
pub fn fine_bytes_per_segment(dims: usize, basis: usize) -> u128 {
    let values = dims as u128 * (basis as u128 + promp::fine::DEFAULT_FINE_COUNT as u128 + 2);
    8 * values + 4 * 24 + 8
}

/// The largest maximum span whose estimate fits in `budget` bytes, `None` when not even
/// span 0 (consecutive cuts only) fits.
pub fn largest_span_within(
    params: &Params,
    dims: usize,
    cuts: &[Cuts],
    budget: u128,
) -> Option<usize> {
    let most = cuts.iter().map(|c| c.interior().len()).max().unwrap_or(0);
    let fits = |span: usize| estimate(params, dims, cuts, Some(span)).bytes <= budget;
    if !fits(0) {
        return None;
    }
    // The estimate grows with the span: the largest span that fits, by bisection.
    let (mut low, mut high) = (0, most);
    while low < high {
        let middle = low + (high - low).div_ceil(2);
        if fits(middle) {
            low = middle;
        } else {
            high = middle - 1;
        }
    }
    Some(low)
}

/// Checks the estimate of `params.search.max_span` against `budget` bytes.
///
/// # Errors
/// [`Error::Memory`] with the estimate, the budget and the largest `--max-span` that fits.
pub fn check_memory(
    params: &Params,
    dims: usize,
    cuts: &[Cuts],
    budget: u128,
) -> Result<MemoryEstimate> {
    let span = params.search.max_span;
    let found = estimate(params, dims, cuts, span);
    if found.bytes <= budget {
        return Ok(found);
    }
    Err(Error::Memory {
        segments: found.segments,
        estimate: found.bytes,
        budget,
        suggestion: largest_span_within(params, dims, cuts, budget),
    })
}

/// The machine's memory in bytes (`MemTotal` of `/proc/meminfo`), when it can be read.
pub fn machine_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    meminfo_total(&text)
}

/// `MemTotal` of a `/proc/meminfo` text, in bytes.
fn meminfo_total(text: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let mut words = line.split_whitespace().skip(1);
    let value: u64 = words.next()?.parse().ok()?;
    match words.next() {
        Some("kB") | None => value.checked_mul(1024),
        Some(_) => None,
    }
}

/// The default budget: [`DEFAULT_MEMORY_FRACTION`] of [`machine_memory`], or
/// [`FALLBACK_BUDGET`].
pub fn default_budget() -> u64 {
    machine_memory()
        .map(|total| (total as f64 * DEFAULT_MEMORY_FRACTION) as u64)
        .unwrap_or(FALLBACK_BUDGET)
}

/// Parses a size: bytes, or a number with a suffix `K`, `M`, `G`, `T` (powers of 1024,
/// optionally followed by `B` or `iB`), e.g. `2G`, `512MiB`, `1.5G`.
///
/// # Errors
/// A message saying what is expected.
pub fn parse_size(text: &str) -> std::result::Result<u64, String> {
    let trimmed = text.trim();
    let split = trimmed
        .find(|c: char| c.is_ascii_alphabetic())
        .unwrap_or(trimmed.len());
    let (number, unit) = trimmed.split_at(split);
    let factor: u64 = match unit.to_ascii_uppercase().as_str() {
        "" | "B" => 1,
        "K" | "KB" | "KIB" => 1 << 10,
        "M" | "MB" | "MIB" => 1 << 20,
        "G" | "GB" | "GIB" => 1 << 30,
        "T" | "TB" | "TIB" => 1 << 40,
        _ => {
            return Err(format!(
                "`{text}`: unknown unit `{unit}` (use K, M, G or T)"
            ));
        }
    };
    let value: f64 = number
        .trim()
        .parse()
        .map_err(|_| format!("`{text}`: expected a size such as 2G, 512M or 1000000"))?;
    let bytes = value * factor as f64;
    if !(bytes.is_finite() && bytes >= 1.0 && bytes < u64::MAX as f64) {
        return Err(format!(
            "`{text}`: a size must be at least 1 byte and below 16 EiB"
        ));
    }
    Ok(bytes as u64)
}

/// A byte count for messages: `1.5 GiB`, `12 MiB`, `800 B`.
pub fn human_bytes(bytes: u128) -> String {
    crate::error::human_bytes(bytes)
}

/// Checks `D·B` ([`check_width`]) and the memory estimate against `budget` bytes before the
/// EM. With `auto`, sets `params.search.max_span` to the largest span that fits (`None` when
/// every segment fits) and returns a sentence announcing it when a limit was applied.
///
/// # Errors
/// [`Error::TooLarge`] from [`check_width`], [`Error::Memory`] from [`check_memory`].
pub fn fit_in_memory(
    params: &mut Params,
    dims: usize,
    cuts: &[Cuts],
    budget: u64,
    auto: bool,
) -> Result<Option<String>> {
    check_width(dims, params.basis.count)?;
    let budget = u128::from(budget);
    let mut announcement = None;
    if auto {
        let most = cuts.iter().map(|c| c.interior().len()).max().unwrap_or(0);
        match largest_span_within(params, dims, cuts, budget) {
            Some(span) if span >= most => params.search.max_span = None,
            Some(span) => {
                params.search.max_span = Some(span);
                let found = estimate(params, dims, cuts, Some(span));
                announcement = Some(format!(
                    "--max-span auto: {span} (segments skip at most {span} of up to {most} candidate cuts; {} segments, about {} of the {} budget)",
                    found.segments,
                    human_bytes(found.bytes),
                    human_bytes(budget)
                ));
            }
            None => {}
        }
    }
    check_memory(params, dims, cuts, budget)?;
    Ok(announcement)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fine_shape_likelihood_counts_its_statistics() {
        let cuts = vec![Cuts::new(200, (1..40).map(|i| 5 * i).collect()).unwrap(); 3];
        let per_step = Params::default();
        let fine = per_step.clone().likelihood(crate::Likelihood::FineShape);
        let (a, b) = (
            estimate(&per_step, 2, &cuts, None),
            estimate(&fine, 2, &cuts, None),
        );
        // ŵ (16), the fine right-hand sides (48) and two energies (4) per segment.
        assert_eq!(fine_bytes_per_segment(2, 8), 8 * 68 + 104);
        assert_eq!(b.bytes - a.bytes, a.segments * fine_bytes_per_segment(2, 8));
    }

    #[test]
    fn segment_counts_match_the_graphs() {
        for n in [0, 1, 2, 5, 30] {
            for span in [None, Some(0), Some(1), Some(3), Some(100)] {
                let cuts = Cuts::new(n + 10, (1..=n).collect()).unwrap();
                let graph = segment_graph::SegmentGraph::new(cuts, span).unwrap();
                assert_eq!(
                    graph_segments(n, span),
                    graph.segments().len() as u128,
                    "{n} {span:?}"
                );
            }
        }
    }

    #[test]
    fn dense_candidates_are_refused_with_a_span_that_fits() {
        let params = Params::default();
        let cuts = vec![Cuts::new(20_002, (1..=10_000).map(|c| 2 * c).collect()).unwrap()];
        let budget = 2u128 << 30;
        let error = check_memory(&params, 2, &cuts, budget).unwrap_err();
        let Error::Memory { suggestion, .. } = &error else {
            panic!("{error}");
        };
        let span = suggestion.unwrap();
        assert!(span > 10 && span < 10_000, "{span}");
        assert!(estimate(&params, 2, &cuts, Some(span)).bytes <= budget);
        assert!(estimate(&params, 2, &cuts, Some(span + 1)).bytes > budget);
        let message = error.to_string();
        assert!(message.contains("--max-span") && message.contains("--memory-limit"));
    }

    #[test]
    fn sizes_parse() {
        assert_eq!(parse_size("2G").unwrap(), 2 << 30);
        assert_eq!(parse_size("512MiB").unwrap(), 512 << 20);
        assert_eq!(parse_size("1000").unwrap(), 1000);
        assert!(parse_size("-1G").is_err());
        assert!(parse_size("lots").is_err());
        assert!(parse_size("2X").is_err());
        assert_eq!(
            meminfo_total("MemTotal:       24000000 kB\nMemFree: 1 kB\n"),
            Some(24_000_000 * 1024)
        );
        assert_eq!(human_bytes(3 << 30), "3.0 GiB");
    }
}
