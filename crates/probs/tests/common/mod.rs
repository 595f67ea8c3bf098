//! Synthetic demonstrations made from known primitives, shared by the integration tests.
#![allow(dead_code)]

use faer::Mat;
use probseg::Trajectory;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use segment_graph::Cuts;

/// Minimum-jerk profile s(z) on [0, 1].
pub fn min_jerk(z: f64) -> f64 {
    z * z * z * (10.0 - 15.0 * z + 6.0 * z * z)
}

/// The three known primitives in 2-D, as functions of the phase: A goes from (0, 0) to (1, 0)
/// over a bump, B returns straight below, C returns along a high arc.
pub fn primitive(kind: usize, z: f64) -> [f64; 2] {
    let s = min_jerk(z);
    match kind {
        0 => [s, 0.6 * (std::f64::consts::PI * s).sin()],
        1 => [1.0 - s, -0.4 * (std::f64::consts::PI * s).sin()],
        _ => [1.0 - s, 1.2 * (std::f64::consts::PI * s).sin().powi(2)],
    }
}

/// A synthetic task: demonstrations, their true interior cuts, their true labels, and the
/// candidate cuts (the true ones plus one false cut inside every segment).
pub struct Synthetic {
    pub trajectories: Vec<Trajectory>,
    pub true_cuts: Vec<Vec<usize>>,
    pub labels: Vec<Vec<usize>>,
    pub candidates: Vec<Vec<usize>>,
}

impl Synthetic {
    /// Writes the demonstrations as CSV files `demoNN.csv` in `dir` (`t,x,y` at 100 Hz with
    /// `with_time`, else `x,y`) and their candidates as a cuts file `cuts.csv` (`file,index`),
    /// as a user would give them to `probs`.
    pub fn write_csv(
        &self,
        dir: &std::path::Path,
        with_time: bool,
    ) -> (Vec<std::path::PathBuf>, std::path::PathBuf) {
        let mut files = Vec::new();
        let mut cuts = String::from("file,index\n");
        for (i, trajectory) in self.trajectories.iter().enumerate() {
            let path = dir.join(format!("demo{i:02}.csv"));
            let mut text = String::from(if with_time { "t,x,y\n" } else { "x,y\n" });
            for t in 0..trajectory.len() {
                if with_time {
                    text.push_str(&format!("{},", t as f64 * 0.01));
                }
                text.push_str(&format!(
                    "{},{}\n",
                    trajectory.data[(t, 0)],
                    trajectory.data[(t, 1)]
                ));
            }
            std::fs::write(&path, text).unwrap();
            for c in &self.candidates[i] {
                cuts.push_str(&format!("{},{c}\n", path.display()));
            }
            files.push(path);
        }
        let cuts_path = dir.join("cuts.csv");
        std::fs::write(&cuts_path, cuts).unwrap();
        (files, cuts_path)
    }

    /// The candidate cuts of every trajectory, validated.
    #[allow(dead_code)] // not every test file uses it
    pub fn cuts(&self) -> Vec<Cuts> {
        self.trajectories
            .iter()
            .zip(&self.candidates)
            .map(|(t, c)| Cuts::new(t.len(), c.clone()).unwrap())
            .collect()
    }
}

/// `count` demonstrations of `segments` primitives each (A, then B or C at random, then A, …).
pub fn synthetic(count: usize, segments: usize, seed: u64) -> Synthetic {
    let mut rng = StdRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 0.004).unwrap();
    let mut out = Synthetic {
        trajectories: vec![],
        true_cuts: vec![],
        labels: vec![],
        candidates: vec![],
    };
    for index in 0..count {
        let mut rows: Vec<[f64; 2]> = Vec::new();
        let mut cuts = Vec::new();
        let mut candidates = Vec::new();
        let mut labels = Vec::new();
        for k in 0..segments {
            let kind = if k % 2 == 0 {
                0
            } else {
                rng.random_range(1..3)
            };
            let n: usize = rng.random_range(35..60);
            let start = rows.len().saturating_sub(1);
            let first = if rows.is_empty() { 0 } else { 1 };
            for t in first..n {
                rows.push(primitive(kind, t as f64 / (n - 1) as f64));
            }
            let fraction: f64 = rng.random_range(0.35..0.65);
            candidates.push(start + (fraction * (n - 1) as f64).round() as usize);
            if k + 1 < segments {
                cuts.push(rows.len() - 1);
                candidates.push(rows.len() - 1);
            }
            labels.push(kind);
        }
        let data = Mat::from_fn(rows.len(), 2, |t, d| rows[t][d] + noise.sample(&mut rng));
        let mut trajectory = Trajectory::new(format!("demo{index:02}"), data);
        trajectory.columns = vec!["x".into(), "y".into()];
        trajectory.dt = 0.01;
        out.trajectories.push(trajectory);
        out.true_cuts.push(cuts);
        out.labels.push(labels);
        out.candidates.push(candidates);
    }
    out
}

/// A version-1 `.npy` file: `header` is the dict literal, `data` the raw bytes after it.
pub fn npy(header: &str, data: &[u8]) -> Vec<u8> {
    let mut header = header.as_bytes().to_vec();
    while !(10 + header.len() + 1).is_multiple_of(64) {
        header.push(b' ');
    }
    header.push(b'\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(&header);
    bytes.extend_from_slice(data);
    bytes
}
