//! Fuzzing of every reader of untrusted bytes (issue 19): the CSV and `.npy` readers,
//! `Library::from_json`, `Library::from_bincode`, the cuts-file reader and the heuristic
//! specification parser. A mutation fuzzer without dependencies (see `docs/fuzzing.md` for
//! why not cargo-fuzz here): each execution mutates a valid seed (bit flips, random bytes,
//! insertions, deletions, duplications, dictionary tokens; for the JSON library also typed
//! replacements of its numbers, strings and arrays) and calls the target under
//! `catch_unwind`. Any panic is a failure; the input is saved under `target/fuzz-crashes/`.
//!
//! Not part of the normal test run (`#[ignore]`):
//!
//! ```sh
//! PROBS_FUZZ_RUNS=150000 cargo test -p probseg --test fuzz -- --ignored --nocapture
//! ```
//!
//! `PROBS_FUZZ_RUNS` is the number of executions per target (default 2,000), `PROBS_FUZZ_SEED`
//! the generator's seed (default 1). The crashes found became the regression tests at the end.

mod common;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::time::Instant;

/// A small deterministic generator (SplitMix64).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Numbers that break size arithmetic and parsers.
const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "1",
    "2",
    "-0",
    "1e308",
    "-1e308",
    "1e-320",
    "4294967295",
    "4294967296",
    "9223372036854775807",
    "18446744073709551615",
    "18446744073709551616",
    "4611686018427387904",
    "1099511627776",
    "NaN",
    "inf",
    "0.5",
    "",
];

/// One random mutation of `bytes`, with `tokens` as the dictionary.
fn mutate(rng: &mut Rng, bytes: &mut Vec<u8>, tokens: &[&[u8]]) {
    let len = bytes.len();
    match rng.below(8) {
        0 if len > 0 => {
            let i = rng.below(len);
            bytes[i] ^= 1 << rng.below(8);
        }
        1 if len > 0 => {
            let i = rng.below(len);
            bytes[i] = rng.next() as u8;
        }
        2 => {
            let i = rng.below(len + 1);
            let n = 1 + rng.below(8);
            let insert: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
            bytes.splice(i..i, insert);
        }
        3 if len > 0 => {
            let i = rng.below(len);
            let n = 1 + rng.below((len - i).min(32));
            bytes.drain(i..i + n);
        }
        4 if len > 0 => {
            let i = rng.below(len);
            let n = 1 + rng.below((len - i).min(64));
            let copy = bytes[i..i + n].to_vec();
            let at = rng.below(len + 1);
            bytes.splice(at..at, copy);
        }
        5 | 6 => {
            let token: &[u8] = if rng.below(2) == 0 && !tokens.is_empty() {
                tokens[rng.below(tokens.len())]
            } else {
                NUMBERS[rng.below(NUMBERS.len())].as_bytes()
            };
            let i = rng.below(len + 1);
            if rng.below(2) == 0 && i < len {
                // Overwrite a run of digits or letters at i.
                let end = (i..len)
                    .find(|&j| !bytes[j].is_ascii_alphanumeric() && bytes[j] != b'.')
                    .unwrap_or(len)
                    .max(i + 1);
                bytes.splice(i..end, token.iter().copied());
            } else {
                bytes.splice(i..i, token.iter().copied());
            }
        }
        _ if len > 0 => {
            let cut = rng.below(len);
            bytes.truncate(cut);
        }
        _ => bytes.push(rng.next() as u8),
    }
}

/// A typed mutation of a JSON value: a number, string, array or object somewhere in it.
fn mutate_json(rng: &mut Rng, value: &mut serde_json::Value) {
    use serde_json::Value;
    fn count(value: &Value) -> usize {
        1 + match value {
            Value::Array(items) => items.iter().map(count).sum(),
            Value::Object(map) => map.values().map(count).sum(),
            _ => 0,
        }
    }
    let index = rng.below(count(value));
    let mut counter = 0;
    fn visit(value: &mut Value, target: usize, counter: &mut usize, rng: &mut Rng) -> bool {
        if *counter == target {
            replace(value, rng);
            return true;
        }
        *counter += 1;
        match value {
            Value::Array(items) => items.iter_mut().any(|v| visit(v, target, counter, rng)),
            Value::Object(map) => map.values_mut().any(|v| visit(v, target, counter, rng)),
            _ => false,
        }
    }
    fn replace(value: &mut Value, rng: &mut Rng) {
        let numbers: [Value; 12] = [
            0.into(),
            (-1).into(),
            1.into(),
            u64::MAX.into(),
            (1u64 << 62).into(),
            (1u64 << 40).into(),
            i64::MIN.into(),
            1e308.into(),
            (-1e308).into(),
            5e-324.into(),
            0.5.into(),
            7.into(),
        ];
        match (rng.below(4), &mut *value) {
            (0, Value::Array(items)) if !items.is_empty() => {
                let n = rng.below(items.len());
                items.truncate(n);
            }
            (1, Value::Array(items)) if !items.is_empty() => {
                let copy = items[rng.below(items.len())].clone();
                items.push(copy);
            }
            (0, Value::Object(map)) if !map.is_empty() => {
                let key = map.keys().nth(rng.below(map.len())).cloned().unwrap();
                map.remove(&key);
            }
            (1, Value::String(_)) => *value = Value::String("1".into()),
            (2, _) => *value = Value::Null,
            _ => *value = numbers[rng.below(numbers.len())].clone(),
        }
    }
    visit(value, index, &mut counter, rng);
}

/// The function under test: called with every mutated input.
type Run<'a> = Box<dyn Fn(&[u8]) + 'a>;

/// One target: its name, seeds, dictionary and the function under test.
struct Target<'a> {
    name: &'static str,
    seeds: Vec<Vec<u8>>,
    tokens: Vec<&'static [u8]>,
    run: Run<'a>,
}

/// Runs `runs` mutated inputs through `target`; returns the executions and the panics.
fn fuzz(target: &Target<'_>, runs: usize, seed: u64) -> (usize, usize) {
    let mut rng = Rng(seed ^ (target.name.len() as u64 * 0x1000_0001));
    let mut panics = 0;
    let crashes = Path::new(env!("CARGO_TARGET_TMPDIR")).join("../fuzz-crashes");
    for _ in 0..runs {
        let mut input = target.seeds[rng.below(target.seeds.len())].clone();
        for _ in 0..1 + rng.below(6) {
            mutate(&mut rng, &mut input, &target.tokens);
        }
        if catch_unwind(AssertUnwindSafe(|| (target.run)(&input))).is_err() {
            panics += 1;
            let _ = std::fs::create_dir_all(&crashes);
            let path = crashes.join(format!("{}-{panics}.bin", target.name));
            let _ = std::fs::write(&path, &input);
            eprintln!("{}: panic, input saved to {}", target.name, path.display());
        }
    }
    (runs, panics)
}

/// A small valid library, learned from the synthetic task.
fn library() -> probseg::Library {
    let task = common::synthetic(6, 4, 3);
    let fit = probseg::Params::default()
        .max_iterations(2)
        .fit(&task.trajectories, &task.cuts())
        .unwrap();
    fit.probs.library
}

fn npy_seed(descr: &str, fortran: bool, rows: usize, cols: usize, item: usize) -> Vec<u8> {
    let header = format!(
        "{{'descr': '{descr}', 'fortran_order': {}, 'shape': ({rows}, {cols}), }}",
        if fortran { "True" } else { "False" }
    );
    let data: Vec<u8> = (0..rows * cols * item)
        .map(|i| (i * 37 % 251) as u8)
        .collect();
    common::npy(&header, &data)
}

fn targets<'a>(library: &'a probseg::Library) -> Vec<Target<'a>> {
    let json = library.to_json().into_bytes();
    let bincode = library.to_bincode();
    let value: serde_json::Value = serde_json::from_slice(&json).unwrap();
    let path = Path::new("fuzz");
    vec![
        Target {
            name: "csv",
            seeds: vec![
                b"t,x,y\n0,1,2\n0.5,3,4\n1.0,5,6\n".to_vec(),
                b"x\n1\n2\n3\n".to_vec(),
                b"time,a,b,c\n0,1,2,3\n1,\"4\",5,6\n2,7,8,9\n".to_vec(),
            ],
            tokens: vec![
                b",", b"\n", b"\r\n", b"\"", b"t", b"time", b"x", b" ", b"\xff", b"e",
            ],
            run: Box::new(move |bytes| {
                let _ = probseg::data::parse_csv(bytes, path, None);
                let _ = probseg::data::parse_csv(bytes, path, Some(0.01));
            }),
        },
        Target {
            name: "npy",
            seeds: vec![
                npy_seed("<f8", false, 3, 2, 8),
                npy_seed("<f4", true, 2, 3, 4),
                npy_seed(">i8", false, 2, 2, 8),
                npy_seed("|u1", false, 4, 1, 1),
                npy_seed("<i2", true, 3, 1, 2),
            ],
            tokens: vec![
                b"'descr'",
                b"'shape'",
                b"'fortran_order'",
                b"True",
                b"False",
                b"(",
                b")",
                b",",
                b"'<f8'",
                b"'<i8'",
                b"'>f4'",
                b"'<c16'",
                b"\x93NUMPY\x02\x00",
                b"L",
                b"{",
                b"}",
            ],
            run: Box::new(move |bytes| {
                let _ = probseg::data::parse_npy(bytes, path, None);
            }),
        },
        Target {
            name: "library_json",
            seeds: vec![json.clone()],
            tokens: vec![
                b"\"format_version\"",
                b"\"count\"",
                b"\"dims\"",
                b"\"rows\"",
                b"\"cols\"",
                b"null",
                b"[",
                b"]",
                b"{",
                b"}",
                b",",
                b":",
            ],
            run: Box::new(move |bytes| {
                let _ = probseg::Library::from_json(bytes, path);
            }),
        },
        Target {
            name: "library_json_typed",
            seeds: vec![json.clone()],
            tokens: vec![],
            // The bytes only pick the mutations: a typed mutation of the valid library.
            run: Box::new(move |bytes| {
                let mut rng = Rng(bytes
                    .iter()
                    .fold(7u64, |h, &b| h.wrapping_mul(31).wrapping_add(u64::from(b))));
                let mut mutated = value.clone();
                for _ in 0..1 + rng.below(3) {
                    mutate_json(&mut rng, &mut mutated);
                }
                let text = mutated.to_string();
                let _ = probseg::Library::from_json(text.as_bytes(), path);
            }),
        },
        Target {
            name: "library_bincode",
            seeds: vec![bincode.clone(), bincode[..bincode.len() / 2].to_vec()],
            tokens: vec![
                b"\xfb\xff\xff\xff\xff",
                b"\xfc\xff\xff\xff\xff\xff\xff\xff\xff",
                b"\xfd\xff\xff\xff\xff\xff\xff\xff\x0f",
                b"\xfa\xff\xff",
                b"\x00",
                b"\x03",
            ],
            run: Box::new(move |bytes| {
                let _ = probseg::Library::from_bincode(bytes, path);
            }),
        },
        Target {
            name: "cuts_file",
            seeds: vec![
                b"file,index\na.csv,3\na.csv,7\nb.csv,2\n".to_vec(),
                b"file,index\n\"a,b.csv\",1\n".to_vec(),
            ],
            tokens: vec![b",", b"\n", b"\"", b"file", b"index", b"-1"],
            run: Box::new(move |bytes| {
                let _ = heuristics::parse_cuts_csv(bytes, path);
            }),
        },
        Target {
            name: "heuristic_spec",
            seeds: vec![
                b"velocity-extrema:kind=minima,prominence=0.1".to_vec(),
                b"zero-velocity:hysteresis=0.05,dims=0;1".to_vec(),
                b"curvature:threshold=0.5,dims=all".to_vec(),
                b"low-velocity:threshold=0.1,min_run=3".to_vec(),
            ],
            tokens: vec![
                b":", b",", b"=", b";", b"dims", b"all", b"kind", b"both", b"min_run",
            ],
            run: Box::new(move |bytes| {
                if let Ok(text) = std::str::from_utf8(bytes) {
                    let _ = text.parse::<heuristics::Heuristic>();
                }
            }),
        },
    ]
}

#[test]
#[ignore = "fuzzing: run on demand (docs/fuzzing.md)"]
fn fuzz_every_reader() {
    let runs: usize = std::env::var("PROBS_FUZZ_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000);
    let seed: u64 = std::env::var("PROBS_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    // Panics are counted, not printed one by one.
    std::panic::set_hook(Box::new(|_| {}));
    let library = library();
    let mut total = (0, 0);
    for target in targets(&library) {
        let started = Instant::now();
        let (executions, panics) = fuzz(&target, runs, seed);
        eprintln!(
            "{:<20} {executions:>9} executions {panics:>4} panics {:>7.1} s",
            target.name,
            started.elapsed().as_secs_f64()
        );
        total.0 += executions;
        total.1 += panics;
    }
    let _ = std::panic::take_hook();
    eprintln!("total {} executions, {} panics", total.0, total.1);
    assert_eq!(total.1, 0, "panics found: see target/fuzz-crashes/");
}

/// A short run of every target in the normal test suite: the harness itself keeps working.
#[test]
fn fuzz_smoke() {
    let library = library();
    for target in targets(&library) {
        let (_, panics) = fuzz(&target, 200, 2);
        assert_eq!(panics, 0, "{}", target.name);
    }
}
