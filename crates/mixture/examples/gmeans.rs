//! G-means picks the number of clusters of weighted points, then the weighted EM refines the
//! Gaussian mixture (the M-step of ProbS).
//!
//! `cargo run -p probseg-mixture --example gmeans`

use faer::Mat;
use probseg_mixture::{GMeans, Init, WeightedEm};

fn main() -> Result<(), probseg_mixture::Error> {
    // Three groups of 80 points in 2-D on a deterministic jitter, every point weighted 1.
    let centres = [(0.0, 0.0), (6.0, 1.0), (2.0, 7.0)];
    let points = Mat::from_fn(240, 2, |i, j| {
        let (cx, cy) = centres[i / 80];
        let jitter = ((i * 37 + j * 11) % 23) as f64 / 23.0 - 0.5;
        (if j == 0 { cx } else { cy }) + jitter
    });
    let weights = vec![1.0; 240];
    let gmeans = GMeans::new().fit(points.as_ref(), Some(&weights))?;
    println!("G-means found {} clusters", gmeans.centers.nrows());
    let fit = WeightedEm::new().fit(points.as_ref(), &weights, Init::Labels(gmeans.labels))?;
    println!(
        "weighted EM: {} components, {} iterations, mean log-likelihood {:.3}",
        fit.model.k(),
        fit.iterations,
        fit.log_likelihood
    );
    Ok(())
}
