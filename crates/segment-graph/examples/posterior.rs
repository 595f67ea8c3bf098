//! The posterior over all segmentations of one trajectory with three candidate cuts: the
//! weight `α` of every possible segment (Eq. 12) and the most probable segmentation.
//!
//! `cargo run -p probseg-segment-graph --example posterior`

use probseg_segment_graph::{CutPrior, Cuts, SegmentGraph, most_probable, posterior};

fn main() -> Result<(), probseg_segment_graph::Error> {
    // 40 samples, candidate cuts at 10, 20 and 30; the "true" segments are 0–20 and 20–39.
    let graph = SegmentGraph::new(Cuts::new(40, vec![10, 20, 30])?, None)?;
    let points = [0, 10, 20, 30, 39];
    let prior = CutPrior::new(0.5)?;
    // A made-up likelihood: a segment scores well when it neither crosses sample 20 nor
    // stops short of a true boundary.
    let log_factors: Vec<f64> = graph
        .segments()
        .iter()
        .map(|&s| {
            let (a, b) = (points[s.start], points[s.end]);
            let fits = (a, b) == (0, 20) || (a, b) == (20, 39);
            prior.log_prior(s) + if fits { 8.0 } else { 0.0 }
        })
        .collect();
    let result = posterior(&graph, &log_factors)?;
    println!("log Z = {:.3}", result.log_z);
    for (segment, alpha) in graph.segments().iter().zip(&result.alpha) {
        println!(
            "segment {:2}..{:2}: alpha = {alpha:.3}",
            points[segment.start], points[segment.end]
        );
    }
    let best = most_probable(&graph, &log_factors)?;
    println!("most probable cuts: {:?}", best.cuts(&graph));
    Ok(())
}
