//! A `kill -9` at any moment leaves the result folder either the complete old one or the
//! complete new one (issue 19): `probs segment` is killed at random moments, several times.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

/// Every file under `dir` (relative path → bytes).
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut files = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(folder) = stack.pop() {
        for entry in std::fs::read_dir(&folder).into_iter().flatten().flatten() {
            let path = entry.path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let bytes = std::fs::read(&path).unwrap();
                files.insert(path.strip_prefix(dir).unwrap().to_path_buf(), bytes);
            }
        }
    }
    files
}

/// True when `files` is a complete result: the file names of `reference` (a complete result
/// of the same inputs), a report that parses and a library that loads.
fn complete(files: &BTreeMap<PathBuf, Vec<u8>>, reference: &BTreeMap<PathBuf, Vec<u8>>) -> bool {
    let names = |m: &BTreeMap<PathBuf, Vec<u8>>| m.keys().cloned().collect::<Vec<_>>();
    if names(files) != names(reference) {
        return false;
    }
    let report: Option<serde_json::Value> =
        serde_json::from_slice(&files[Path::new("report.json")]).ok();
    let library =
        probseg::Library::from_json(&files[Path::new("library.json")], Path::new("library.json"));
    report.is_some_and(|r| r.get("method").is_some()) && library.is_ok()
}

#[test]
fn a_kill_at_any_moment_leaves_the_old_or_the_new_folder() {
    let dir = tempfile::tempdir().unwrap();
    let (files, cuts_path) = common::synthetic(3, 4, 5).write_csv(dir.path(), false);
    let out = dir.path().join("out");
    let command = |seed: u64| {
        let mut command = Command::new(env!("CARGO_BIN_EXE_probs"));
        command
            .arg("segment")
            .args(&files)
            .arg("--cuts")
            .arg(&cuts_path)
            .arg("--out")
            .arg(&out)
            .args(["--baseline", "--quiet", "--seed", &seed.to_string()])
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        command
    };
    // A first complete result, and how long a run takes.
    let started = Instant::now();
    assert!(command(0).status().unwrap().success());
    let full = started.elapsed();
    let reference = snapshot(&out);
    assert!(complete(&reference, &reference));
    let mut current = reference.clone();

    // Kill moments from a fixed generator: spread over the run, half of them near its end
    // (where the folder is written and moved into place).
    let mut state = 0x9e37_79b9_7f4a_7c15_u64;
    let mut uniform = || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut old, mut new, mut finished) = (0, 0, 0);
    let kills = 20;
    for round in 0..kills {
        let fraction = if round % 2 == 0 {
            uniform() * 1.1
        } else {
            0.75 + 0.4 * uniform()
        };
        let delay = full.mul_f64(fraction);
        let mut child = command(round + 1).spawn().unwrap();
        std::thread::sleep(delay);
        let exited = child.try_wait().unwrap().is_some();
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        let after = snapshot(&out);
        if exited {
            finished += 1;
        }
        if after == current {
            old += 1;
        } else {
            assert!(
                complete(&after, &reference),
                "round {round} (killed at {delay:?} of {full:?}): a partial folder: {:?}",
                after.keys().collect::<Vec<_>>()
            );
            new += 1;
            current = after;
        }
        // Nothing but hidden temporary folders may be left beside the result.
        for entry in std::fs::read_dir(dir.path()).unwrap().flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            assert!(
                name.starts_with('.')
                    || name == "out"
                    || name == "cuts.csv"
                    || name.starts_with("demo"),
                "left behind: {name}"
            );
        }
    }
    eprintln!(
        "{kills} kills (run {full:?}): {old} left the old folder, {new} the new one ({finished} had finished)"
    );
}
