//! Candidate cuts of every heuristic on a generated pen path: three minimum-jerk strokes in
//! 2-D (right, up, right again) with corners at samples 60 and 120, sampled at 100 Hz.
//!
//! `cargo run -p probseg-heuristics --example pen_path`

use faer::Mat;
use probseg_heuristics::{Candidates, Heuristic};

fn main() -> Result<(), probseg_heuristics::Error> {
    let jerk = |z: f64| z * z * z * (10.0 - 15.0 * z + 6.0 * z * z);
    let path = Mat::from_fn(181, 2, |t, d| {
        let stroke = (t / 60).min(2);
        let z = (t - 60 * stroke) as f64 / 60.0;
        let z = if t == 180 { 1.0 } else { z };
        // Completed strokes, then the running one.
        let (done_x, done_y) = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)][stroke];
        let (dx, dy) = [(1.0, 0.0), (0.0, 1.0), (1.0, 0.0)][stroke];
        let wobble = 0.002 * ((7 * t + 3 * d) as f64).sin();
        wobble
            + if d == 0 {
                done_x + dx * jerk(z)
            } else {
                done_y + dy * jerk(z)
            }
    });
    for heuristic in [
        Heuristic::velocity_extrema(),
        "velocity-extrema:kind=minima".parse()?,
        Heuristic::curvature(),
        Heuristic::zero_velocity(),
        Heuristic::low_velocity(),
    ] {
        let cuts = Candidates::new(vec![heuristic.clone()]).find(path.as_ref(), 0.01)?;
        println!("{heuristic}: {:?}", cuts.interior());
    }
    Ok(())
}
