//! Scores an estimated segmentation against the truth: boundary precision, recall and F1
//! within a tolerance, and the label agreement (Hamming distance after matching, NMI, ARI).
//!
//! `cargo run -p probseg-eval --example metrics`

use probseg_eval::metrics;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // 30 samples; truth: labels 0, 1, 0 with cuts at 10 and 20. The estimate finds the first
    // cut two samples late, misses nothing, adds a false cut at 25 and names the labels 5, 7, 5, 9.
    let truth: Vec<usize> = (0..30)
        .map(|t| usize::from((10..20).contains(&t)))
        .collect();
    let estimate: Vec<usize> = (0..30)
        .map(|t| match t {
            0..12 => 5,
            12..20 => 7,
            20..25 => 5,
            _ => 9,
        })
        .collect();
    let scores = metrics::boundary_scores(
        &metrics::boundaries_from_labels(&truth),
        &metrics::boundaries_from_labels(&estimate),
        3,
    );
    println!(
        "boundaries within ±3 samples: precision {:.2}, recall {:.2}, F1 {:.2}",
        scores.precision, scores.recall, scores.f1
    );
    println!(
        "Hamming distance {:.3}, NMI {:.3}, ARI {:.3}",
        metrics::hamming_distance(&truth, &estimate)?,
        metrics::normalized_mutual_information(&truth, &estimate)?,
        metrics::adjusted_rand_index(&truth, &estimate)?
    );
    Ok(())
}
