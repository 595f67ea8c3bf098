//! Learn a ProMP from a few demonstrations in one call, read its mean and spread over time,
//! and condition it on a new end point.
//!
//! `cargo run -p probseg-promp --example imitate`

use faer::Mat;
use probseg_promp::{FitOptions, Promp, RbfBasis, ViaPoint};

fn main() -> Result<(), probseg_promp::Error> {
    // Five demonstrations of a 2-D reaching motion lasting 1.5 s, sampled at 100 Hz with
    // different durations (the phase makes them comparable).
    let demonstrations: Vec<Mat<f64>> = (0..5)
        .map(|i| {
            let n = 120 + 15 * i;
            let lift = 0.05 * i as f64;
            Mat::from_fn(n, 2, |t, d| {
                let z = t as f64 / (n - 1) as f64;
                if d == 0 {
                    z
                } else {
                    lift + (std::f64::consts::PI * z).sin()
                }
            })
        })
        .collect();
    let views: Vec<_> = demonstrations.iter().map(|d| d.as_ref()).collect();
    let primitive = Promp::imitate(
        RbfBasis::new(8, 0.5)?,
        &views,
        &FitOptions::new(2).regularization(1e-6),
    )?;
    let duration = 1.5;
    println!("time    mean x  mean y  std y");
    for i in 0..=5 {
        let t = duration * i as f64 / 5.0;
        let mean = primitive.mean_at_time(t, duration)?;
        let var = primitive.var_at_time(t, duration)?;
        println!(
            "{t:4.2} s  {:6.3}  {:6.3}  {:5.3}",
            mean[0],
            mean[1],
            var[1].sqrt()
        );
    }
    // A new goal: end at (1.0, 0.5), almost exactly.
    let goal = ViaPoint::position_with_variances(1.0, &[1.0, 0.5], &[1e-8, 1e-8]);
    let conditioned = primitive.condition(&[goal])?;
    let end = conditioned.mean_at(1.0);
    println!("conditioned end: ({:.3}, {:.3})", end[0], end[1]);
    Ok(())
}
