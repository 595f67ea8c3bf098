//! BP-AR-HMM sampler speed on the switching-AR fixture (`shared/fixtures/hdp/sar_5x400.csv`,
//! 5 sequences × 400 steps, 2-D): one chain of 50 sweeps per iteration, so the time per sweep
//! is the reported time / 50 (pyhsmm's sticky HDP-AR-HMM: ≈ 12 ms per sweep).
use criterion::{Criterion, criterion_group, criterion_main};
use eval::bparhmm::BpArHmm;
use faer::Mat;
use std::hint::black_box;

const SAR: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../shared/fixtures/hdp/sar_5x400.csv"
);

/// Columns seq, t, z_true, x0, x1.
fn load_sar() -> Vec<Mat<f64>> {
    let text = std::fs::read_to_string(SAR).expect("sar fixture");
    let mut rows: Vec<Vec<[f64; 2]>> = Vec::new();
    for line in text.lines().skip(1) {
        let fields: Vec<&str> = line.split(',').collect();
        let seq: usize = fields[0].parse().expect("sequence index");
        if rows.len() <= seq {
            rows.resize(seq + 1, Vec::new());
        }
        rows[seq].push([
            fields[3].parse().expect("x0"),
            fields[4].parse().expect("x1"),
        ]);
    }
    rows.iter()
        .map(|r| Mat::from_fn(r.len(), 2, |t, j| r[t][j]))
        .collect()
}

fn bparhmm(c: &mut Criterion) {
    let sequences = load_sar();
    let mut group = c.benchmark_group("bparhmm");
    group.sample_size(10);
    for order in [1, 2] {
        let model = BpArHmm::new().ar_order(order).sweeps(50).chains(1).seed(1);
        group.bench_function(format!("sar_5x400_ar{order}_50_sweeps"), |b| {
            b.iter(|| model.fit(black_box(&sequences)).expect("fit"))
        });
    }
    group.finish();
}

criterion_group!(benches, bparhmm);
criterion_main!(benches);
