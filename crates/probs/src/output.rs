//! The files `probs segment` writes: `segmentation.csv` and `report.json`.

use crate::results::{Fit, Model};
use serde::Serialize;
use std::collections::BTreeMap;

/// Encoding length of one trajectory (paper, "Encoding Lengths of the Different
/// Segmentations"): `N_τ = |S_τ| · ⌈log₂ |M|⌉` bits, with `|S_τ|` = `segments` the number of
/// segments of its segmentation and `|M|` = `library_size` the number of primitives.
///
/// The formula is followed literally: a library of one primitive needs `⌈log₂ 1⌉ = 0` bits
/// per segment, so the encoding length is 0 whatever the number of segments. An empty library
/// counts as one primitive.
///
/// ```
/// assert_eq!(probseg::encoding_bits(4, 6), 12.0); // 4 segments, 6 primitives: 4 · 3 bits
/// assert_eq!(probseg::encoding_bits(5, 1), 0.0);
/// ```
pub fn encoding_bits(segments: usize, library_size: usize) -> f64 {
    if library_size <= 1 {
        return 0.0;
    }
    let bits_per_segment = (library_size as f64).log2().ceil();
    segments as f64 * bits_per_segment
}

/// `segmentation.csv`: header `file,segment,start,end,primitive`, one row per segment of the
/// most probable segmentation; `end` is inclusive and consecutive segments share the cut row.
pub fn segmentation_csv(names: &[String], model: &Model) -> String {
    let mut out = String::from("file,segment,start,end,primitive\n");
    for (name, segmentation) in names.iter().zip(&model.segmentations) {
        for (k, s) in segmentation.segments.iter().enumerate() {
            out.push_str(&format!(
                "{},{k},{},{},{}\n",
                csv_field(name),
                s.start,
                s.end,
                s.primitive
            ));
        }
    }
    out
}

fn csv_field(value: &str) -> String {
    if value.contains([',', '"', '\n']) {
        format!("\"{}\"", value.replace('"', "\"\""))
    } else {
        value.to_string()
    }
}

/// One iteration in `report.json`.
#[derive(Debug, Serialize)]
pub struct ReportIteration {
    /// Iteration number (0 = EM-GMM baseline).
    pub iteration: usize,
    /// `Σ_τ log p(τ | Θ)`.
    pub log_likelihood: f64,
    /// Library size.
    pub primitives: usize,
    /// Active cuts per file.
    pub active_cuts: BTreeMap<String, usize>,
    /// Seconds.
    pub seconds: f64,
    /// What changed the library size or stopped the run (typed).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<crate::results::Event>,
    /// The iteration in words.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// `report.json`.
#[derive(Debug, Serialize)]
pub struct Report {
    /// Method that produced the library (`probs` or `em-gmm`).
    pub method: String,
    /// Library size `K`.
    pub primitives: usize,
    /// Per-iteration history.
    pub iterations: Vec<ReportIteration>,
    /// Encoding bits per file.
    pub encoding_bits: BTreeMap<String, f64>,
    /// Candidate cuts per file.
    pub candidate_cuts: BTreeMap<String, usize>,
    /// Active cuts per file in the result.
    pub active_cuts: BTreeMap<String, usize>,
    /// `Σ_τ log p(τ | Θ)` of the result.
    pub log_likelihood: f64,
    /// The objective the run maximised ([`Fit::objective`]: for the semi-Markov model the
    /// integrated completed likelihood minus the library's cost), the number to compare
    /// libraries and segmentations by (with `--max-iter 0`, that of the library learned from
    /// the segmentation given); `None` for the EM-GMM baseline, which no objective of ProbS
    /// ranks.
    pub objective: Option<f64>,
    /// Which start ProbS kept.
    pub start: String,
    /// The restart round whose run was kept, if any.
    pub restart: Option<usize>,
    /// How the kept run's EM ended: `converged`, `stopped` (an M-step would have lowered the
    /// objective), `iteration-cap`, or `no-iterations` (the EM-GMM baseline, `--max-iter 0`).
    pub ending: crate::Ending,
    /// The weight `c` of every segment log-likelihood (`log_likelihood` is `c`-weighted).
    pub likelihood_weight: f64,
    /// The cut prior's cost per segment in nats.
    pub segment_cost: f64,
    /// Total seconds.
    pub seconds: f64,
    /// The settings.
    pub params: crate::Params,
    /// The files given beside the demonstrations, by option (`--cuts`, `--initial-cuts`,
    /// `--initial-segmentation`), as given on the command line.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub files: BTreeMap<String, String>,
}

impl Report {
    /// The report of a fit; `baseline_only` reports the EM-GMM baseline (iteration 0).
    pub fn new(names: &[String], fit: &Fit, params: &crate::Params, baseline_only: bool) -> Self {
        let model = if baseline_only {
            &fit.baseline
        } else {
            &fit.probs
        };
        let k = model.library.len();
        let per_file = |f: &dyn Fn(usize) -> f64| -> BTreeMap<String, f64> {
            names
                .iter()
                .enumerate()
                .map(|(i, n)| (n.clone(), f(i)))
                .collect()
        };
        let as_count = |m: BTreeMap<String, f64>| -> BTreeMap<String, usize> {
            m.into_iter().map(|(n, v)| (n, v as usize)).collect()
        };
        let history = if baseline_only {
            &fit.history[..1]
        } else {
            &fit.history[..]
        };
        Self {
            method: if baseline_only {
                "em-gmm".into()
            } else {
                "probs".into()
            },
            primitives: k,
            iterations: history
                .iter()
                .map(|it| ReportIteration {
                    iteration: it.iteration,
                    log_likelihood: it.log_likelihood,
                    primitives: it.primitives,
                    active_cuts: names
                        .iter()
                        .cloned()
                        .zip(it.active_cuts.iter().copied())
                        .collect(),
                    seconds: it.seconds,
                    events: it.events.clone(),
                    note: it.note.clone(),
                })
                .collect(),
            encoding_bits: per_file(&|i| encoding_bits(model.segmentations[i].segments.len(), k)),
            candidate_cuts: as_count(per_file(&|i| fit.candidates[i].len() as f64)),
            active_cuts: as_count(per_file(&|i| model.segmentations[i].cuts.len() as f64)),
            log_likelihood: model.log_likelihood(),
            objective: (!baseline_only).then_some(fit.objective),
            start: serde_json::to_value(fit.start)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default(),
            restart: fit.restart,
            ending: if baseline_only {
                crate::Ending::NoIterations
            } else {
                fit.ending
            },
            likelihood_weight: fit.likelihood_weight,
            segment_cost: fit.segment_cost,
            seconds: fit.seconds,
            params: params.clone(),
            files: BTreeMap::new(),
        }
    }

    /// The report with the files given by option ([`Report::files`]); an option without a
    /// file is left out.
    #[must_use]
    pub fn with_files<'a>(
        mut self,
        files: impl IntoIterator<Item = (&'a str, Option<&'a std::path::Path>)>,
    ) -> Self {
        for (option, path) in files {
            if let Some(path) = path {
                self.files
                    .insert(option.to_string(), path.display().to_string());
            }
        }
        self
    }

    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a report always serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encoding_bits_follow_the_paper() {
        // 6 primitives need 3 bits per segment; 5 segments -> 15 bits (the paper's ProbS figure).
        assert_eq!(encoding_bits(5, 6), 15.0);
        assert_eq!(encoding_bits(12, 16), 48.0);
        assert_eq!(encoding_bits(12, 17), 60.0);
        assert_eq!(encoding_bits(4, 1), 0.0);
        assert_eq!(encoding_bits(4, 2), 4.0);
        assert_eq!(encoding_bits(16, 8), 48.0);
        assert_eq!(encoding_bits(0, 6), 0.0);
        assert_eq!(encoding_bits(4, 0), 0.0);
        // ⌈log₂ |M|⌉ is the smallest b with 2^b ≥ |M|, counted in integers.
        for library_size in 1..2000_usize {
            let bits = (0..usize::BITS)
                .find(|&b| 1_usize << b >= library_size)
                .unwrap();
            assert_eq!(
                encoding_bits(3, library_size),
                3.0 * f64::from(bits),
                "{library_size}"
            );
        }
    }

    #[test]
    fn csv_fields_are_quoted_when_needed() {
        assert_eq!(csv_field("a.csv"), "a.csv");
        assert_eq!(csv_field("a,b.csv"), "\"a,b.csv\"");
    }
}
