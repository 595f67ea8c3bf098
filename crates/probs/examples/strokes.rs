//! ProbS on six over-segmented demonstrations of the same two strokes (a rise, then a fall):
//! the false cuts in the middle of each stroke are pruned, and the library's primitives are
//! printed with the most probable segmentation of every demonstration.
//!
//! `cargo run -p probseg --example strokes`

use faer::Mat;
use probseg::{Params, Trajectory};
use segment_graph::Cuts;

/// A minimum-jerk rise then fall of `n` samples each, with a little wobble so that the
/// demonstrations differ.
fn demonstration(n: usize, wobble: f64) -> Trajectory {
    let jerk = |z: f64| z * z * z * (10.0 - 15.0 * z + 6.0 * z * z);
    let values: Vec<f64> = (0..2 * n - 1)
        .map(|t| {
            let (up, z) = if t < n {
                (true, t as f64 / (n - 1) as f64)
            } else {
                (false, (t - n + 1) as f64 / (n - 1) as f64)
            };
            let s = jerk(z) + wobble * (7.0 * z).sin() * z * (1.0 - z);
            if up { s } else { 1.0 - s }
        })
        .collect();
    Trajectory::new(
        format!("demo{n}"),
        Mat::from_fn(values.len(), 1, |t, _| values[t]),
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let demonstrations: Vec<Trajectory> = [40, 50, 60, 45, 55, 48]
        .iter()
        .enumerate()
        .map(|(i, &n)| demonstration(n, 0.02 * i as f64))
        .collect();
    // Candidate cuts: the true one between the strokes and a false one inside each stroke.
    let cuts: Vec<Cuts> = demonstrations
        .iter()
        .map(|d| {
            let n = d.len().div_ceil(2);
            Cuts::new(d.len(), vec![n / 2, n - 1, n - 1 + n / 2])
        })
        .collect::<Result<_, _>>()?;
    let fit = Params::default().seed(1).fit(&demonstrations, &cuts)?;
    println!(
        "{} primitives after {} iterations ({:?})",
        fit.probs.library.len(),
        fit.history.len() - 1,
        fit.ending
    );
    for (primitive, p) in fit.probs.library.primitives.iter().enumerate() {
        println!(
            "primitive {primitive}: weight {:.2}, {} segments of {:.1} rows on average",
            p.weight, p.duration.count, p.duration.mean
        );
    }
    for (demo, segmentation) in demonstrations.iter().zip(&fit.probs.segmentations) {
        let labels: Vec<String> = segmentation
            .segments
            .iter()
            .map(|s| format!("{}..={}: {}", s.start, s.end, s.primitive))
            .collect();
        println!(
            "{}: cuts {:?} [{}]",
            demo.name,
            segmentation.cuts,
            labels.join(", ")
        );
    }
    Ok(())
}
