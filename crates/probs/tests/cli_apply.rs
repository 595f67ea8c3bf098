//! Tests of `probs predict` and `probs recognize`: a library applied to its own training files
//! reproduces `probs segment`'s segmentation exactly, with the heuristic the library stores;
//! recognition writes one row per sample; errors are one line.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn probs() -> Command {
    Command::new(env!("CARGO_BIN_EXE_probs"))
}

/// The synthetic task as CSV files (`t,x,y`) and its candidates as a cuts file.
fn write_task(dir: &Path, count: usize) -> (Vec<PathBuf>, PathBuf) {
    common::synthetic(count, 4, 21).write_csv(dir, true)
}

fn run(command: &mut Command) -> std::process::Output {
    let output = command.output().unwrap();
    assert!(
        output.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

/// `probs segment FILES --heuristic curvature [EXTRA] --quiet --out OUT`, which must succeed.
fn segment_with_curvature(files: &[PathBuf], extra: &[&str], out: &Path) {
    run(probs()
        .arg("segment")
        .args(files)
        .args(["--heuristic", "curvature"])
        .args(extra)
        .args(["--quiet", "--out"])
        .arg(out));
}

/// The synthetic task of 6 demonstrations in `dir` and `probs segment`'s result on it with
/// `curvature` candidates in `dir/trained`: the files and that folder.
fn trained_on_curvature(dir: &Path) -> (Vec<PathBuf>, PathBuf) {
    let (files, _) = write_task(dir, 6);
    let trained = dir.join("trained");
    segment_with_curvature(&files, &[], &trained);
    (files, trained)
}

/// `probs predict --library LIBRARY FILES --quiet --out OUT`, which must succeed.
fn predict_with(library: &Path, files: &[PathBuf], out: &Path) {
    run(probs()
        .arg("predict")
        .arg("--library")
        .arg(library)
        .args(files)
        .arg("--quiet")
        .arg("--out")
        .arg(out));
}

fn one_line_error(command: &mut Command) -> String {
    let output = command.output().unwrap();
    assert!(!output.status.success(), "unexpected success");
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    stderr
}

#[test]
fn predict_on_the_training_files_reproduces_segment() {
    let dir = tempfile::tempdir().unwrap();
    let (files, trained) = trained_on_curvature(dir.path());
    let library = trained.join("library.json");
    let stored = probseg::Library::load(&library).unwrap();
    assert_eq!(stored.application.heuristics, vec!["curvature".to_string()]);
    let predicted = dir.path().join("predicted");
    predict_with(&library, &files, &predicted);
    let expected = std::fs::read_to_string(trained.join("segmentation.csv")).unwrap();
    let found = std::fs::read_to_string(predicted.join("segmentation.csv")).unwrap();
    assert_eq!(found, expected);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(predicted.join("report.json")).unwrap())
            .unwrap();
    let demonstrations = report["demonstrations"].as_array().unwrap();
    assert_eq!(demonstrations.len(), files.len());
    for demo in demonstrations {
        assert!(demo["log_likelihood"].as_f64().unwrap().is_finite());
        for segment in demo["segments"].as_array().unwrap() {
            let p: Vec<f64> = segment["probabilities"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            assert_eq!(p.len(), stored.len());
            assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-9, "{p:?}");
        }
    }
    assert!(predicted.join("plots/primitives.svg").exists());
    assert!(predicted.join("plots/trajectory_000_demo00.svg").exists());
}

#[test]
fn predict_never_replaces_a_segment_result() {
    let dir = tempfile::tempdir().unwrap();
    let (files, trained) = trained_on_curvature(dir.path());
    let library = trained.join("library.json");
    let before = std::fs::read(&library).unwrap();
    // Into the folder the library is in, and into a copy of it.
    let copy = dir.path().join("copy");
    std::fs::create_dir(&copy).unwrap();
    for entry in ["library.json", "report.json", "segmentation.csv"] {
        std::fs::copy(trained.join(entry), copy.join(entry)).unwrap();
    }
    for out in [&trained, &copy] {
        let error = one_line_error(
            probs()
                .arg("predict")
                .arg("--library")
                .arg(&library)
                .args(&files)
                .arg("--out")
                .arg(out),
        );
        // The library's own folder holds an input; the copy is a `segment` result.
        let reason = if out == &trained {
            "contains the input"
        } else {
            "`probs segment` result"
        };
        assert!(error.contains("library.json"), "{error}");
        assert!(error.contains(reason), "{error}");
        assert_eq!(std::fs::read(out.join("library.json")).unwrap(), before);
    }
    // An earlier predict result is replaced.
    let predicted = dir.path().join("predicted");
    predict_with(&library, &files, &predicted);
    predict_with(&library, &files[..2], &predicted);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(predicted.join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["demonstrations"].as_array().unwrap().len(), 2);
}

#[test]
fn output_to_a_closed_pipe_ends_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let (files, trained) = trained_on_curvature(dir.path());
    // A long demonstration (its CSV on stdout far beyond a pipe's buffer): the first one's
    // motion repeated, on an even time column.
    let text = std::fs::read_to_string(&files[0]).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let dt: f64 = rows[1][0].parse::<f64>().unwrap() - rows[0][0].parse::<f64>().unwrap();
    let mut long = format!("{header}\n");
    for (i, row) in rows.iter().cycle().take(rows.len() * 12).enumerate() {
        long.push_str(&format!("{},{}\n", i as f64 * dt, row[1..].join(",")));
    }
    let long_file = dir.path().join("long.csv");
    std::fs::write(&long_file, long).unwrap();
    for command in [
        vec!["recognize", "--library", "LIBRARY", "FILE"],
        vec!["inspect", "LIBRARY"],
    ] {
        let mut child = probs()
            .args(command.iter().map(|&a| match a {
                "LIBRARY" => trained.join("library.json").into_os_string(),
                "FILE" => long_file.clone().into_os_string(),
                other => other.into(),
            }))
            .env("RUST_BACKTRACE", "1")
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // The reader goes away before reading anything.
        drop(child.stdout.take());
        let output = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(output.status.success(), "{command:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{command:?}: {stderr}");
    }
}

#[test]
fn recognize_writes_one_row_per_sample_and_a_figure() {
    let dir = tempfile::tempdir().unwrap();
    let (files, cuts) = write_task(dir.path(), 6);
    let trained = dir.path().join("trained");
    run(probs()
        .arg("segment")
        .args(&files)
        .arg("--cuts")
        .arg(&cuts)
        .args(["--quiet", "--out"])
        .arg(&trained));
    let library = trained.join("library.json");
    // The library's cuts were given: a new demonstration needs them too.
    let error = one_line_error(
        probs()
            .arg("recognize")
            .arg("--library")
            .arg(&library)
            .arg(&files[0]),
    );
    assert!(error.contains("--heuristic or --cuts"), "{error}");
    let output = run(probs()
        .arg("recognize")
        .arg("--library")
        .arg(&library)
        .arg(&files[0])
        .arg("--cuts")
        .arg(&cuts));
    let csv = String::from_utf8(output.stdout).unwrap();
    let rows = std::fs::read_to_string(&files[0]).unwrap().lines().count() - 1;
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("row,time,primitive_0"), "{header}");
    let body: Vec<&str> = lines.collect();
    assert_eq!(body.len(), rows);
    for line in &body {
        let values: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        let p = &values[2..values.len() - 1];
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-9, "{line}");
    }
    let out = dir.path().join("online");
    run(probs()
        .arg("recognize")
        .arg("--library")
        .arg(&library)
        .arg(&files[1])
        .arg("--cuts")
        .arg(&cuts)
        .arg("--out")
        .arg(&out));
    assert!(out.join("recognition.csv").exists());
    let svg = std::fs::read_to_string(out.join("recognition.svg")).unwrap();
    assert!(svg.contains("<svg"), "{svg}");
    // Neither predict nor recognize writes into a folder of other files: it is refused
    // whole, and the files stay.
    let notes = dir.path().join("notes");
    std::fs::create_dir(&notes).unwrap();
    std::fs::write(notes.join("notes.txt"), "mine").unwrap();
    for (command, inputs) in [("predict", &files[..]), ("recognize", &files[1..2])] {
        let error = one_line_error(
            probs()
                .arg(command)
                .arg("--library")
                .arg(&library)
                .args(inputs)
                .arg("--cuts")
                .arg(&cuts)
                .arg("--out")
                .arg(&notes),
        );
        assert!(error.contains("notes"), "{command}: {error}");
        let kept: Vec<_> = std::fs::read_dir(&notes).unwrap().collect();
        assert_eq!(kept.len(), 1, "{command}");
        assert_eq!(
            std::fs::read_to_string(notes.join("notes.txt")).unwrap(),
            "mine"
        );
    }
    // The training result holds `report.json`, so it passes for a result folder: writing a
    // prediction there would delete the library it reads, and is refused.
    for command in ["predict", "recognize"] {
        let error = one_line_error(
            probs()
                .arg(command)
                .arg("--library")
                .arg(&library)
                .arg(&files[1])
                .arg("--out")
                .arg(&trained),
        );
        assert!(error.contains("contains the input"), "{command}: {error}");
        assert!(library.exists(), "{command}");
    }
    // An earlier recognition folder is replaced whole.
    run(probs()
        .arg("recognize")
        .arg("--library")
        .arg(&library)
        .arg(&files[2])
        .arg("--cuts")
        .arg(&cuts)
        .arg("--out")
        .arg(&out));
    assert!(out.join("recognition.svg").exists());
    // A library of another format version is refused with both versions named.
    let text = std::fs::read_to_string(&library).unwrap();
    let old = dir.path().join("old.json");
    std::fs::write(
        &old,
        text.replace("\"format_version\": 5", "\"format_version\": 4"),
    )
    .unwrap();
    let error = one_line_error(
        probs()
            .arg("predict")
            .arg("--library")
            .arg(&old)
            .arg(&files[0])
            .arg("--out")
            .arg(dir.path().join("x")),
    );
    assert!(
        error.contains("version 4") && error.contains("version 5"),
        "{error}"
    );
}

/// The segments (`start,end,primitive`) of every file of a `segmentation.csv`, in order.
fn segments_of(csv: &str) -> Vec<String> {
    csv.lines()
        .skip(1)
        .map(|line| line.splitn(3, ',').nth(2).unwrap().to_string())
        .collect()
}

#[test]
fn columns_select_the_motion_beside_text_and_predict_reads_the_library_s() {
    let dir = tempfile::tempdir().unwrap();
    let (files, _) = write_task(dir.path(), 6);
    // The same motion, with a text column first and the two columns swapped.
    let noted = dir.path().join("noted");
    std::fs::create_dir(&noted).unwrap();
    let noted_files: Vec<PathBuf> = files
        .iter()
        .map(|file| {
            let text = std::fs::read_to_string(file).unwrap();
            let mut out = String::from("t,note,y,x\n");
            for line in text.lines().skip(1) {
                let v: Vec<&str> = line.split(',').collect();
                out.push_str(&format!("{},gripper open,{},{}\n", v[0], v[2], v[1]));
            }
            let path = noted.join(file.file_name().unwrap());
            std::fs::write(&path, out).unwrap();
            path
        })
        .collect();
    let plain = dir.path().join("plain");
    segment_with_curvature(&files, &[], &plain);
    let selected = dir.path().join("selected");
    segment_with_curvature(&noted_files, &["--columns", "x,y"], &selected);
    let plain_csv = std::fs::read_to_string(plain.join("segmentation.csv")).unwrap();
    let selected_csv = std::fs::read_to_string(selected.join("segmentation.csv")).unwrap();
    assert!(!segments_of(&plain_csv).is_empty());
    assert_eq!(segments_of(&selected_csv), segments_of(&plain_csv));
    let library = selected.join("library.json");
    assert_eq!(
        probseg::Library::load(&library).unwrap().columns,
        vec!["x", "y"]
    );
    // Without `--columns` the text column is read as motion, and refused by name.
    let error = one_line_error(
        probs()
            .arg("segment")
            .args(&noted_files)
            .args(["--quiet", "--out"])
            .arg(dir.path().join("refused")),
    );
    assert!(error.contains("note"), "{error}");
    // `predict` takes the library's columns from the noted files, by name.
    let predicted = dir.path().join("predicted");
    predict_with(&library, &noted_files, &predicted);
    let predicted_csv = std::fs::read_to_string(predicted.join("segmentation.csv")).unwrap();
    assert_eq!(segments_of(&predicted_csv), segments_of(&selected_csv));
}
