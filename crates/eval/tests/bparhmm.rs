//! End-to-end checks of the BP-AR-HMM baseline on the switching-AR fixture and on mocap6.

use faer::Mat;
use probseg_eval::bparhmm::{BpArHmm, Error};
use std::path::Path;

/// A copy of `shared/fixtures/hdp/sar_5x400.csv` (see `tests/data/hdp/SOURCE.md`).
const SAR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/hdp/sar_5x400.csv");
const MOCAP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../shared/datasets/mocap6"
);

/// Sequences and true labels of `sar_5x400.csv` (columns seq, t, z_true, x0, x1).
fn load_sar() -> (Vec<Mat<f64>>, Vec<Vec<usize>>) {
    let mut reader = csv::Reader::from_path(SAR).expect("sar fixture");
    let mut rows: Vec<Vec<Vec<f64>>> = Vec::new();
    let mut truth: Vec<Vec<usize>> = Vec::new();
    for record in reader.records() {
        let record = record.unwrap();
        let seq: usize = record[0].parse().unwrap();
        if rows.len() <= seq {
            rows.resize(seq + 1, Vec::new());
            truth.resize(seq + 1, Vec::new());
        }
        truth[seq].push(record[2].parse().unwrap());
        rows[seq].push(vec![record[3].parse().unwrap(), record[4].parse().unwrap()]);
    }
    let sequences = rows
        .iter()
        .map(|r| Mat::from_fn(r.len(), 2, |t, j| r[t][j]))
        .collect();
    (sequences, truth)
}

/// Hungarian-matched Hamming distance, as in the BP-HMM literature (`probseg_eval::metrics`, which is
/// tested against the fixture values 0.083333 and 0.33).
fn hamming(truth: &[usize], estimate: &[usize]) -> f64 {
    probseg_eval::metrics::hamming_distance(truth, estimate)
        .expect("labels of equal, non-zero length")
}

fn sar_check(sweeps: usize, chains: usize, seed: u64) {
    let (sequences, truth) = load_sar();
    let fit = BpArHmm::new()
        .ar_order(1)
        .sweeps(sweeps)
        .chains(chains)
        .seed(seed)
        .fit(&sequences)
        .unwrap();
    let truth_all: Vec<usize> = truth.concat();
    let estimate_all: Vec<usize> = fit.labels.concat();
    let distance = hamming(&truth_all, &estimate_all);
    println!(
        "sar: seed {seed} sweeps {sweeps} chains {chains}: features {} Hamming {distance:.4} log p {:.1} \
         (chain {}, sweep {}) {:.2} s = {:.3} ms/sweep/chain; α {:.2} κ {:.1} γ {:.2} c {:.2}; \
         birth acc {:.3} flip acc {:.3}",
        fit.features,
        fit.log_probability,
        fit.best_chain,
        fit.best_sweep,
        fit.seconds,
        1000.0 * fit.seconds / (sweeps * chains) as f64,
        fit.alpha,
        fit.kappa,
        fit.gamma,
        fit.concentration,
        fit.birth_acceptance,
        fit.flip_acceptance
    );
    assert_eq!(fit.labels.len(), 5);
    assert!(fit.labels.iter().all(|l| l.len() == 400));
    assert_eq!(fit.trace.len(), sweeps);
    assert!(fit.trace.iter().cloned().fold(f64::NEG_INFINITY, f64::max) <= fit.log_probability);
    assert_eq!(fit.features, 3, "behaviours recovered");
    assert!(distance <= 0.05, "Hamming {distance}");
}

#[test]
fn sar_fixture_recovers_three_behaviours() {
    sar_check(300, 2, 1);
}

#[test]
#[ignore = "longer runs of the same check, other seeds"]
fn sar_fixture_long_run() {
    for seed in 2..6 {
        sar_check(300, 2, seed);
    }
    sar_check(2000, 4, 1);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let (sequences, _) = load_sar();
    let short: Vec<Mat<f64>> = sequences
        .iter()
        .map(|s| Mat::from_fn(150, 2, |t, j| s[(t, j)]))
        .collect();
    let model = BpArHmm::new().sweeps(15).chains(3).seed(7);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| model.fit(&short).unwrap())
    };
    let (one, two) = (run(1), run(3));
    assert_eq!(one.labels, two.labels);
    assert_eq!(one.trace, two.trace);
    assert_eq!(one.log_probability, two.log_probability);
    let other = BpArHmm::new()
        .sweeps(15)
        .chains(3)
        .seed(8)
        .fit(&short)
        .unwrap();
    assert_ne!(one.trace, other.trace, "the seed matters");
}

#[test]
fn bad_input_is_a_typed_error() {
    let good = Mat::from_fn(20, 2, |t, j| (t as f64 * 0.3 + j as f64).sin());
    let model = BpArHmm::new().sweeps(2).chains(1);
    assert!(matches!(model.fit(&[]), Err(Error::NoSequences)));
    let mut nan = good.clone();
    nan[(4, 1)] = f64::NAN;
    assert!(matches!(
        model.fit(&[good.clone(), nan]),
        Err(Error::NonFinite {
            sequence: 1,
            row: 4,
            column: 1
        })
    ));
    let wide = Mat::from_fn(20, 3, |t, j| (t * j) as f64);
    assert!(matches!(
        model.fit(&[good.clone(), wide]),
        Err(Error::DimensionMismatch {
            sequence: 1,
            expected: 2,
            found: 3
        })
    ));
    let short = Mat::from_fn(3, 2, |t, j| (t + j) as f64);
    assert!(matches!(
        model.clone().ar_order(2).fit(&[short]),
        Err(Error::TooShort {
            sequence: 0,
            length: 3,
            needed: 4
        })
    ));
    let constant = Mat::from_fn(20, 2, |t, _| t as f64);
    assert!(matches!(model.fit(&[constant]), Err(Error::SingularData)));
    for bad in [
        model.clone().sweeps(0),
        model.clone().chains(0),
        model.clone().ar_order(0),
        model.clone().kappa_prior(-1.0, 1.0),
        model.clone().alpha_prior(1.0, f64::NAN),
        model.clone().noise_scale(0.0),
        model.clone().degrees_of_freedom(0.5),
        model.clone().birth_window(1),
    ] {
        assert!(matches!(
            bad.fit(std::slice::from_ref(&good)),
            Err(Error::InvalidParameter { .. })
        ));
    }
}

/// Reads one mocap6 10 fps file (first column t, then 12 channels).
fn load_mocap(file: &Path) -> Mat<f64> {
    let mut reader = csv::Reader::from_path(file).unwrap();
    let rows: Vec<Vec<f64>> = reader
        .records()
        .map(|r| {
            r.unwrap()
                .iter()
                .skip(1)
                .map(|v| v.parse().unwrap())
                .collect()
        })
        .collect();
    Mat::from_fn(rows.len(), rows[0].len(), |t, j| rows[t][j])
}

/// mocap6 at 10 fps against `segments.csv` (Fox et al. 2014's six-sequence exercise set):
/// prints the Hamming distance; run with `--ignored --nocapture`.
#[test]
#[ignore = "mocap6 run for the report (about a minute)"]
fn mocap6_hamming() {
    let files = ["13_29", "13_30", "13_31", "14_06", "14_14", "14_20"];
    let sequences: Vec<Mat<f64>> = files
        .iter()
        .map(|f| load_mocap(&Path::new(MOCAP).join(format!("fps10/{f}.csv"))))
        .collect();
    let mut truth: Vec<Vec<usize>> = sequences
        .iter()
        .map(|s| vec![usize::MAX; s.nrows()])
        .collect();
    let mut reader = csv::Reader::from_path(Path::new(MOCAP).join("segments.csv")).unwrap();
    for record in reader.records() {
        let record = record.unwrap();
        let Some(name) = record[0].strip_prefix("fps10/") else {
            continue; // the fps120 rows
        };
        let name = name.trim_end_matches(".csv");
        let index = files.iter().position(|f| *f == name).unwrap();
        let (start, end): (usize, usize) = (record[1].parse().unwrap(), record[2].parse().unwrap());
        let action: usize = record[5].parse().unwrap();
        for label in &mut truth[index][start..end] {
            *label = action;
        }
    }
    assert!(
        truth.iter().flatten().all(|&l| l != usize::MAX),
        "segments cover every row"
    );
    let sweeps: usize = std::env::var("MOCAP_SWEEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000);
    let chains: usize = std::env::var("MOCAP_CHAINS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(4);
    for (name, velocity) in [("positions (as Fox et al.)", false), ("velocities", true)] {
        let input: Vec<Mat<f64>> = if velocity {
            sequences
                .iter()
                .map(probseg_eval::bparhmm::differences)
                .collect()
        } else {
            sequences.clone()
        };
        let fit = BpArHmm::new()
            .ar_order(1)
            .sweeps(sweeps)
            .chains(chains)
            .seed(1)
            .fit(&input)
            .unwrap();
        // Velocity labels are one shorter: label the first row like the second.
        let estimate: Vec<usize> = fit
            .labels
            .iter()
            .flat_map(|l| {
                let mut l = l.clone();
                if velocity {
                    l.insert(0, l[0]);
                }
                l
            })
            .collect();
        let distance = hamming(&truth.concat(), &estimate);
        println!(
            "mocap6 {name}: AR(1), {sweeps} sweeps × {chains} chains, seed 1: features {} \
             Hamming {distance:.4}, log p {:.1}, {:.1} s ({:.2} ms/sweep/chain)",
            fit.features,
            fit.log_probability,
            fit.seconds,
            1000.0 * fit.seconds / (sweeps * chains) as f64
        );
        assert!(distance < 1.0);
    }
}

/// Time per sweep on the fixture, one chain (run with `--ignored --nocapture`; compare the
/// CPU time reported by the shell on a loaded machine).
#[test]
#[ignore = "timing for the report"]
fn sar_time_per_sweep() {
    let (sequences, _) = load_sar();
    let sweeps = 1000;
    let fit = BpArHmm::new()
        .sweeps(sweeps)
        .chains(1)
        .seed(1)
        .fit(&sequences)
        .unwrap();
    println!(
        "sar: {sweeps} sweeps, 1 chain: {:.3} s wall = {:.3} ms/sweep, features {}",
        fit.seconds,
        1000.0 * fit.seconds / sweeps as f64,
        fit.features
    );
}
