//! Tests of the `probs` command-line tool on temporary directories.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn probs() -> Command {
    Command::new(env!("CARGO_BIN_EXE_probs"))
}

/// `probs segment INPUTS --out OUT`, to which a test adds its options.
fn segment_command<I: AsRef<std::ffi::OsStr>>(
    inputs: impl IntoIterator<Item = I>,
    out: impl AsRef<std::ffi::OsStr>,
) -> Command {
    let mut command = probs();
    command.arg("segment").args(inputs).arg("--out").arg(out);
    command
}

/// The synthetic task as CSV files (`t,x,y`) and its candidates as a cuts file.
fn write_task(dir: &Path, count: usize) -> (Vec<PathBuf>, PathBuf, common::Synthetic) {
    let task = common::synthetic(count, 4, 21);
    let (files, cuts) = task.write_csv(dir, true);
    (files, cuts, task)
}

fn run_ok(command: &mut Command) -> String {
    let output = command.output().unwrap();
    assert!(
        output.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stderr).into_owned()
}

fn run_err(command: &mut Command) -> String {
    let output = command.output().unwrap();
    assert!(!output.status.success(), "unexpected success");
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert_eq!(
        stderr.trim().lines().count(),
        1,
        "not a one-line error: {stderr}"
    );
    stderr
}

#[test]
fn segment_writes_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let (files, cuts, task) = write_task(dir.path(), 6);
    let out = dir.path().join("out");
    let summary = run_ok(segment_command(&files, &out).arg("--cuts").arg(&cuts));
    assert!(summary.contains("primitives"), "{summary}");

    let csv = std::fs::read_to_string(out.join("segmentation.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("file,segment,start,end,primitive"));
    // Segments of each file tile it: first starts at 0, consecutive share the cut row, last ends at T-1.
    for (i, file) in files.iter().enumerate() {
        let name = file.display().to_string();
        let rows: Vec<Vec<usize>> = csv
            .lines()
            .skip(1)
            .filter(|l| l.starts_with(&format!("{name},")))
            .map(|l| {
                l.rsplitn(4, ',')
                    .take(3)
                    .map(|v| v.parse().unwrap())
                    .collect::<Vec<usize>>()
            })
            .map(|mut v| {
                v.reverse();
                v
            })
            .collect();
        assert!(!rows.is_empty());
        assert_eq!(rows[0][0], 0);
        assert_eq!(rows.last().unwrap()[1], task.trajectories[i].len() - 1);
        for pair in rows.windows(2) {
            assert_eq!(pair[0][1], pair[1][0]);
        }
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let k = report["primitives"].as_u64().unwrap();
    assert!(k >= 1);
    let iterations = report["iterations"].as_array().unwrap();
    assert!(!iterations.is_empty());
    assert!(iterations[0]["log_likelihood"].is_f64());
    assert_eq!(
        iterations[0]["active_cuts"][files[0].display().to_string()]
            .as_u64()
            .unwrap() as usize,
        task.candidates[0].len()
    );
    assert!(report["encoding_bits"][files[0].display().to_string()].is_f64());
    assert!(report["seconds"].is_f64());
    // The one file given beside the demonstrations is recorded.
    assert_eq!(
        report["files"],
        serde_json::json!({ "--cuts": cuts.display().to_string() })
    );
    // How EM ended agrees with the last iteration's note.
    let stopped = iterations
        .last()
        .unwrap()
        .get("note")
        .and_then(|n| n.as_str())
        .is_some_and(|n| n.contains("stopped:"));
    let ending = report["ending"].as_str().unwrap();
    assert!(
        ["converged", "stopped", "iteration-cap"].contains(&ending),
        "{ending}"
    );
    assert_eq!(ending == "stopped", stopped, "{report:#}");
    let library = probseg::Library::load(&out.join("library.json")).unwrap();
    assert_eq!(library.len() as u64, k);
    assert_eq!(library.columns, vec!["x", "y"]);
    for plot in [
        "primitives.svg",
        "iterations.svg",
        "trajectory_000_demo00.svg",
    ] {
        let svg = std::fs::read_to_string(out.join("plots").join(plot)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("</svg>") && svg.contains("<polyline"),
            "{plot}"
        );
    }
    let inspect = probs()
        .arg("inspect")
        .arg(out.join("library.json"))
        .output()
        .unwrap();
    assert!(inspect.status.success());
    let text = String::from_utf8_lossy(&inspect.stdout);
    assert!(
        text.contains(&format!("{k} primitives over 2 dimensions")),
        "{text}"
    );
}

#[test]
fn baseline_keeps_every_cut_and_directories_are_read_sorted() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    std::fs::create_dir(&data).unwrap();
    let (_, _, task) = write_task(&data, 4);
    // The cuts file names files as given on the command line: here inside the directory.
    let cuts = dir.path().join("cuts.csv");
    let mut text = String::from("file,index\n");
    for (i, c) in task.candidates.iter().enumerate() {
        for c in c {
            text.push_str(&format!(
                "{},{c}\n",
                data.join(format!("demo{i:02}.csv")).display()
            ));
        }
    }
    std::fs::write(&cuts, text).unwrap();
    std::fs::remove_file(data.join("cuts.csv")).unwrap();
    let out = dir.path().join("out");
    run_ok(
        segment_command([&data], &out)
            .arg("--cuts")
            .arg(&cuts)
            .args(["--baseline", "--quiet"]),
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["iterations"].as_array().unwrap().len(), 1);
    assert_eq!(report["ending"].as_str(), Some("no-iterations"));
    // No objective of ProbS ranks the baseline.
    assert!(report["objective"].is_null(), "{}", report["objective"]);
    for (i, c) in task.candidates.iter().enumerate() {
        let name = data.join(format!("demo{i:02}.csv")).display().to_string();
        assert_eq!(
            report["active_cuts"][&name].as_u64().unwrap() as usize,
            c.len()
        );
    }
}

#[test]
fn npy_input_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let task = common::synthetic(4, 3, 2);
    let mut files = Vec::new();
    for (i, trajectory) in task.trajectories.iter().enumerate() {
        let path = dir.path().join(format!("d{i}.npy"));
        let (rows, cols) = (trajectory.len(), 2);
        let header =
            format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
        let mut header = header.into_bytes();
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(b' ');
        }
        header.push(b'\n');
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
        bytes.extend_from_slice(&header);
        for t in 0..rows {
            for d in 0..cols {
                bytes.extend_from_slice(&trajectory.data[(t, d)].to_le_bytes());
            }
        }
        std::fs::write(&path, bytes).unwrap();
        files.push(path);
    }
    let loaded = probseg::read_trajectory(&files[0]).unwrap();
    assert_eq!(loaded.len(), task.trajectories[0].len());
    assert_eq!(loaded.data[(3, 1)], task.trajectories[0].data[(3, 1)]);
    let out = dir.path().join("out");
    run_ok(segment_command(&files, &out).args(["--heuristic", "velocity-extrema", "--quiet"]));
    assert!(out.join("library.json").exists());
}

#[test]
fn same_files_for_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let (files, cuts, _) = write_task(dir.path(), 5);
    let mut outputs = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("out{threads}"));
        run_ok(
            segment_command(&files, &out)
                .arg("--cuts")
                .arg(&cuts)
                .args(["--threads", threads, "--seed", "5", "--quiet"]),
        );
        outputs.push(out);
    }
    for name in ["library.json", "segmentation.csv"] {
        assert_eq!(
            std::fs::read(outputs[0].join(name)).unwrap(),
            std::fs::read(outputs[1].join(name)).unwrap(),
            "{name}"
        );
    }
}

#[test]
fn bad_input_gives_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (files, cuts, task) = write_task(dir.path(), 3);
    let out = dir.path().join("out");
    let segment = || {
        let mut c = probs();
        c.arg("segment").arg("--out").arg(&out).arg("--quiet");
        c
    };
    let message = run_err(segment().arg(dir.path().join("missing.csv")));
    assert!(message.contains("missing.csv"), "{message}");

    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "x,y\n1,2\n3,NaN\n4,5\n").unwrap();
    let message = run_err(segment().arg(&bad));
    assert!(
        message.contains("bad.csv") && message.contains("line 3"),
        "{message}"
    );

    let message = run_err(segment().args(&files).args(["--heuristic", "nonsense"]));
    assert!(message.contains("--heuristic nonsense"), "{message}");

    let message = run_err(
        segment()
            .args(&files)
            .arg("--cuts")
            .arg(&cuts)
            .args(["--p-cut", "2"]),
    );
    assert!(message.contains("--p-cut"), "{message}");

    let far = dir.path().join("far.csv");
    std::fs::write(
        &far,
        format!(
            "file,index\n{},{}\n",
            files[0].display(),
            task.trajectories[0].len() + 5
        ),
    )
    .unwrap();
    let message = run_err(segment().args(&files).arg("--cuts").arg(&far));
    assert!(
        message.contains("far.csv") && message.contains("not strictly inside"),
        "{message}"
    );

    let stranger = dir.path().join("stranger.csv");
    std::fs::write(&stranger, "file,index\nnobody.csv,3\n").unwrap();
    let message = run_err(segment().args(&files).arg("--cuts").arg(&stranger));
    assert!(message.contains("nobody.csv"), "{message}");

    let other = dir.path().join("other.csv");
    std::fs::write(&other, "a,b,c\n1,2,3\n4,5,6\n7,8,9\n").unwrap();
    let message = run_err(segment().arg(&files[0]).arg(&other));
    assert!(
        message.contains("other.csv") && message.contains("differ"),
        "{message}"
    );

    let message = run_err(
        segment()
            .args(&files)
            .arg("--cuts")
            .arg(&cuts)
            .args(["--quaternion", "x,y,z,w"]),
    );
    assert!(
        message.contains("--quaternion") && message.contains('z'),
        "{message}"
    );

    let message = run_err(probs().arg("inspect").arg(&cuts));
    assert!(message.contains("cuts.csv"), "{message}");
}

#[test]
fn sample_writes_trajectories_through_via_points() {
    let dir = tempfile::tempdir().unwrap();
    let (files, cuts, _) = write_task(dir.path(), 6);
    let out = dir.path().join("out");
    run_ok(
        segment_command(&files, &out)
            .arg("--cuts")
            .arg(&cuts)
            .arg("--quiet"),
    );
    let library = out.join("library.json");
    let samples = dir.path().join("samples");
    run_ok(
        probs()
            .arg("sample")
            .arg("--library")
            .arg(&library)
            .arg("--out")
            .arg(&samples)
            .args([
                "--sequence",
                "0,0",
                "--via",
                "1:1:0.25,0.5",
                "--mean",
                "--count",
                "2",
            ]),
    );
    for i in 0..2 {
        let text = std::fs::read_to_string(samples.join(format!("sample_{i:03}.csv"))).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("t,x,y"));
        let last: Vec<f64> = text
            .lines()
            .last()
            .unwrap()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        assert!(
            (last[1] - 0.25).abs() < 1e-6 && (last[2] - 0.5).abs() < 1e-6,
            "end {last:?} misses the via point"
        );
    }
    let svg = std::fs::read_to_string(samples.join("samples.svg")).unwrap();
    assert!(svg.contains("<polyline"));
    // Sequences sampled from the transition table work too.
    run_ok(
        probs()
            .arg("sample")
            .arg("--library")
            .arg(&library)
            .arg("--out")
            .arg(&samples)
            .args(["--count", "3", "--seed", "2"]),
    );
    let message = run_err(
        probs()
            .arg("sample")
            .arg("--library")
            .arg(&library)
            .arg("--out")
            .arg(&samples)
            .args(["--via", "0:2:1,1"]),
    );
    assert!(message.contains("--via"), "{message}");
    let message = run_err(
        probs()
            .arg("sample")
            .arg("--library")
            .arg(&library)
            .arg("--out")
            .arg(&samples)
            .args(["--sequence", "99"]),
    );
    assert!(message.contains("99"), "{message}");
}

#[test]
fn sample_refuses_absurd_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let (files, cuts, _) = write_task(dir.path(), 6);
    let out = dir.path().join("out");
    run_ok(
        segment_command(&files, &out)
            .arg("--cuts")
            .arg(&cuts)
            .arg("--quiet"),
    );
    let library = out.join("library.json");
    let samples = dir.path().join("samples");
    let message = run_err(
        probs()
            .arg("sample")
            .arg("--library")
            .arg(&library)
            .arg("--out")
            .arg(&samples)
            .args(["--dt", "1e-9"]),
    );
    assert!(
        message.contains("rows") && message.contains("larger dt"),
        "{message}"
    );
}

#[test]
fn help_states_the_library_defaults() {
    // The defaults printed by `probs segment --help` are those of `Params::default()`.
    let output = probs().args(["segment", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&output.stdout);
    let params = probseg::Params::default();
    for (flag, value) in [
        ("prior-strength", format!("{}", params.prior.strength)),
        ("basis-width", format!("{}", params.basis.width)),
        ("basis", format!("{}", params.basis.count)),
        (
            "regularization",
            format!("{}", params.mixture.regularization),
        ),
        ("noise", format!("{}", params.likelihood.noise)),
        ("max-iter", format!("{}", params.em.max_iterations)),
        ("tol", format!("{:e}", params.em.tolerance)),
        ("seed", format!("{}", params.seed)),
        (
            "gmeans-split-starts",
            format!("{}", params.extensions.gmeans_split_starts),
        ),
    ] {
        let section = help
            .split(&format!("--{flag} <"))
            .nth(1)
            .unwrap_or_default();
        let line = section.split("\n  -").next().unwrap_or_default();
        assert!(
            line.contains(&format!("[default: {value}]")),
            "--{flag}: {line}"
        );
    }
}

/// The help a user reads names no Rust items as intra-doc links (`[`Type::item`]`), which
/// mean nothing on a command line.
#[test]
fn help_has_no_rust_doc_links() {
    for command in [
        vec!["--help"],
        vec!["segment", "--help"],
        vec!["sample", "--help"],
        vec!["inspect", "--help"],
        vec!["predict", "--help"],
        vec!["recognize", "--help"],
    ] {
        let output = probs().args(&command).output().unwrap();
        assert!(output.status.success(), "{command:?}");
        let help = String::from_utf8_lossy(&output.stdout);
        assert!(!help.is_empty(), "{command:?}");
        assert!(!help.contains("[`"), "{command:?}: {help}");
    }
}

#[test]
fn settings_file_is_read_and_flags_override_it() {
    let dir = tempfile::tempdir().unwrap();
    let (files, cuts, _) = write_task(dir.path(), 4);
    // No iterations and the paper's start.
    let settings = dir.path().join("settings.json");
    std::fs::write(
        &settings,
        r#"{"em": {"max_iterations": 0}, "search": {"start": "all-cuts"}}"#,
    )
    .unwrap();
    let out = dir.path().join("out");
    run_ok(
        segment_command(&files, &out)
            .arg("--cuts")
            .arg(&cuts)
            .arg("--params")
            .arg(&settings)
            .arg("--quiet"),
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    // Only iteration 0 ran, and the semi-Markov model's first library was made from it.
    let iterations = report["iterations"].as_array().unwrap();
    assert_eq!(iterations.len(), 2, "{iterations:?}");
    assert!(
        iterations[1]["note"]
            .as_str()
            .unwrap()
            .starts_with("start: semi-Markov model"),
        "{iterations:?}"
    );
    // The calibrated likelihood weight is min(1, B/n̄) and is reported.
    let c = report["likelihood_weight"].as_f64().unwrap();
    assert!(c > 0.0 && c <= 1.0, "{c}");
    // A misspelt key is refused by name, not ignored.
    let misspelt = dir.path().join("misspelt.json");
    std::fs::write(&misspelt, r#"{"no_such_key": 1}"#).unwrap();
    let message = run_err(
        segment_command(&files, dir.path().join("never"))
            .arg("--cuts")
            .arg(&cuts)
            .arg("--params")
            .arg(&misspelt),
    );
    assert!(
        message.contains("no_such_key") && message.contains("misspelt.json"),
        "{message}"
    );
    // A flag wins over the file.
    let again = dir.path().join("again");
    run_ok(
        segment_command(&files, &again)
            .arg("--cuts")
            .arg(&cuts)
            .arg("--params")
            .arg(&settings)
            .args(["--max-iter", "3", "--quiet"]),
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(again.join("report.json")).unwrap()).unwrap();
    assert!(report["iterations"].as_array().unwrap().len() > 1);
    // One iteration of the paper's model is too few to converge here: report.json and the
    // CLI say so.
    let capped = dir.path().join("capped");
    let stderr = run_ok(
        segment_command(&files, &capped)
            .arg("--cuts")
            .arg(&cuts)
            .args([
                "--model",
                "paper",
                "--max-iter",
                "1",
                "--gmeans-split-starts",
                "3",
            ]),
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(capped.join("report.json")).unwrap())
            .unwrap();
    assert_eq!(
        report["ending"].as_str(),
        Some("iteration-cap"),
        "{report:#}"
    );
    assert_eq!(
        report["params"]["extensions"]["gmeans_split_starts"].as_u64(),
        Some(3)
    );
    assert!(
        stderr.contains("did not converge in --max-iter 1"),
        "{stderr}"
    );
    // --likelihood-weight sets c; a bad value is named.
    let weighted = dir.path().join("weighted");
    run_ok(
        segment_command(&files, &weighted)
            .arg("--cuts")
            .arg(&cuts)
            .args(["--likelihood-weight", "0.25", "--restarts", "1", "--quiet"]),
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(weighted.join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["likelihood_weight"].as_f64(), Some(0.25));
    assert_eq!(report["params"]["search"]["restarts"].as_u64(), Some(1));
    for bad in ["none", "0"] {
        let message = run_err(
            segment_command(&files, dir.path().join("bad")).args(["--likelihood-weight", bad]),
        );
        assert!(message.contains("--likelihood-weight"), "{message}");
    }
    // A malformed file is named.
    std::fs::write(&settings, r#"{"em": {"max_iterations": "many"}}"#).unwrap();
    let message = run_err(
        segment_command(&files, dir.path().join("bad"))
            .arg("--params")
            .arg(&settings),
    );
    assert!(message.contains("settings.json"), "{message}");
}

#[test]
fn initial_cuts_start_em_and_score_a_segmentation() {
    let dir = tempfile::tempdir().unwrap();
    let (files, _, task) = write_task(dir.path(), 6);
    let mut initial = String::from("file,index\n");
    for (file, true_cuts) in files.iter().zip(&task.true_cuts) {
        for c in true_cuts {
            initial.push_str(&format!("{},{c}\n", file.display()));
        }
    }
    let initial_path = dir.path().join("initial.csv");
    std::fs::write(&initial_path, initial).unwrap();
    // Candidates without the true cuts: --initial-cuts adds them back, and says so.
    let mut false_only = String::from("file,index\n");
    for ((file, candidates), true_cuts) in files.iter().zip(&task.candidates).zip(&task.true_cuts) {
        for c in candidates.iter().filter(|c| !true_cuts.contains(c)) {
            false_only.push_str(&format!("{},{c}\n", file.display()));
        }
    }
    let false_path = dir.path().join("false.csv");
    std::fs::write(&false_path, false_only).unwrap();
    // Without iterations: the library learned on the given (true) segmentation, which is a
    // fixed point here, so its most probable segmentation keeps exactly the true cuts.
    let out = dir.path().join("scored");
    let stderr = run_ok(
        segment_command(&files, &out)
            .arg("--cuts")
            .arg(&false_path)
            .arg("--initial-cuts")
            .arg(&initial_path)
            .args(["--max-iter", "0"]),
    );
    let added: usize = task.true_cuts.iter().map(Vec::len).sum();
    assert!(
        stderr.contains(&format!("{added} cuts were not candidates")),
        "{stderr}"
    );
    // Scoring without EM is not a run that failed to converge.
    assert!(!stderr.contains("did not converge"), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["start"].as_str(), Some("given"));
    assert_eq!(report["ending"].as_str(), Some("no-iterations"));
    let csv = std::fs::read_to_string(out.join("segmentation.csv")).unwrap();
    for (file, true_cuts) in files.iter().zip(&task.true_cuts) {
        let name = file.display().to_string();
        // Every segment but the first starts at a kept cut.
        let kept: Vec<usize> = csv
            .lines()
            .skip(1)
            .filter(|l| l.starts_with(&format!("{name},")))
            .map(|l| l.split(',').nth(2).unwrap().parse::<usize>().unwrap())
            .filter(|&start| start > 0)
            .collect();
        assert_eq!(&kept, true_cuts, "{name}");
    }
    // An unknown file, and --baseline with it, are one-line errors naming the option.
    std::fs::write(&initial_path, "file,index\nnowhere.csv,10\n").unwrap();
    let message = run_err(
        segment_command(&files, dir.path().join("bad"))
            .arg("--initial-cuts")
            .arg(&initial_path),
    );
    assert!(
        message.contains("--initial-cuts") && message.contains("nowhere.csv"),
        "{message}"
    );
    let message = run_err(
        segment_command(&files, dir.path().join("bad"))
            .arg("--initial-cuts")
            .arg(&initial_path)
            .arg("--baseline"),
    );
    assert!(message.contains("--initial-cuts"), "{message}");
}

#[test]
fn an_initial_segmentation_starts_em_from_its_labels() {
    let dir = tempfile::tempdir().unwrap();
    let (files, _, task) = write_task(dir.path(), 6);
    // The truth in `segmentation.csv`'s form, its classes numbered 10 and up: they become
    // 0..K.
    let write = |name: &str, body: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, body).unwrap();
        path
    };
    let mut truth = String::from("file,segment,start,end,primitive\n");
    for (t, file) in files.iter().enumerate() {
        let n = task.trajectories[t].len();
        let mut bounds = vec![0];
        bounds.extend(&task.true_cuts[t]);
        bounds.push(n - 1);
        for (i, pair) in bounds.windows(2).enumerate() {
            truth.push_str(&format!(
                "{},{i},{},{},{}\n",
                file.display(),
                pair[0],
                pair[1],
                10 * (task.labels[t][i] + 1)
            ));
        }
    }
    let initial = write("truth.csv", &truth);
    let out = dir.path().join("scored");
    let stderr = run_ok(
        segment_command(&files, &out)
            .arg("--initial-segmentation")
            .arg(&initial)
            .args(["--max-iter", "0"]),
    );
    assert!(stderr.contains("renumbered 10 → 0, 20 → 1"), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["ending"].as_str(), Some("no-iterations"));
    // The report names the start it was given, and only that file.
    let given = report["files"].as_object().unwrap();
    assert_eq!(given.len(), 1, "{given:?}");
    assert_eq!(
        given["--initial-segmentation"].as_str(),
        Some(initial.display().to_string().as_str())
    );
    // The library learned on the true classes keeps them: every true segment, with one
    // primitive per true class.
    let csv = std::fs::read_to_string(out.join("segmentation.csv")).unwrap();
    let mut pairs = std::collections::BTreeSet::new();
    for (t, file) in files.iter().enumerate() {
        let name = file.display().to_string();
        let rows: Vec<Vec<usize>> = csv
            .lines()
            .skip(1)
            .filter(|l| l.starts_with(&format!("{name},")))
            .map(|l| l.split(',').skip(2).map(|x| x.parse().unwrap()).collect())
            .collect();
        let starts: Vec<usize> = rows.iter().skip(1).map(|r| r[0]).collect();
        assert_eq!(&starts, &task.true_cuts[t], "{name}");
        for (row, &label) in rows.iter().zip(&task.labels[t]) {
            pairs.insert((label, row[2]));
        }
    }
    let classes: std::collections::BTreeSet<usize> =
        task.labels.iter().flatten().copied().collect();
    let primitives: std::collections::BTreeSet<usize> = pairs.iter().map(|p| p.1).collect();
    assert!(classes.len() > 1);
    assert_eq!(pairs.len(), classes.len(), "{pairs:?}");
    assert_eq!(primitives.len(), classes.len(), "{pairs:?}");
    // The report gives the segmentation's objective: below `log p` (the most probable
    // labelling's score is part of the sum over all of them, and the library is paid for),
    // and the same when a result's own segmentation.csv (here the truth's) starts it again.
    let objective = report["objective"].as_f64().expect("an objective");
    let log_p = report["log_likelihood"].as_f64().unwrap();
    assert!(
        objective.is_finite() && objective < log_p,
        "{objective} {log_p}"
    );
    let again = dir.path().join("again");
    run_ok(
        segment_command(&files, &again)
            .arg("--initial-segmentation")
            .arg(out.join("segmentation.csv"))
            .args(["--max-iter", "0"]),
    );
    let report_again: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(again.join("report.json")).unwrap()).unwrap();
    let objective_again = report_again["objective"].as_f64().unwrap();
    assert!(
        (objective_again - objective).abs() <= 1e-9 * objective.abs(),
        "{objective_again} {objective}"
    );
    // What is wrong is named: the option, the file or line, the trajectory.
    let first = files[0].display().to_string();
    let cases = [
        ("header.csv", "file,start,end\n".to_string(), "header"),
        (
            "order.csv",
            truth.replacen(&format!("{first},0,"), &format!("{first},1,"), 1),
            "segment 1",
        ),
        (
            "gap.csv",
            truth.replacen(&format!("{first},0,0,"), &format!("{first},0,1,"), 1),
            "starts at row 1",
        ),
        (
            "unknown.csv",
            format!("{truth}nowhere.csv,0,0,10,1\n"),
            "nowhere.csv",
        ),
        (
            "missing.csv",
            truth
                .lines()
                .filter(|l| !l.starts_with(&format!("{first},")))
                .map(|l| format!("{l}\n"))
                .collect(),
            "no segments",
        ),
        (
            "number.csv",
            truth.replacen(",10\n", ",ten\n", 1),
            "not a non-negative integer",
        ),
    ];
    for (name, body, expected) in cases {
        let message = run_err(
            segment_command(&files, dir.path().join("bad"))
                .arg("--initial-segmentation")
                .arg(write(name, &body)),
        );
        assert!(
            message.contains("--initial-segmentation") && message.contains(expected),
            "{name}: {message}"
        );
    }
    // Gaps in the segment column (an edit removed a row) are accepted: every segment of
    // the first file renumbered 0, 2, 4, …
    let mut gaps = String::from("file,segment,start,end,primitive\n");
    for line in truth.lines().skip(1) {
        let mut fields: Vec<String> = line.split(',').map(str::to_string).collect();
        let segment: usize = fields[1].parse().unwrap();
        fields[1] = (2 * segment).to_string();
        gaps.push_str(&(fields.join(",") + "\n"));
    }
    run_ok(
        segment_command(&files, dir.path().join("gaps"))
            .arg("--initial-segmentation")
            .arg(write("gaps.csv", &gaps))
            .args(["--max-iter", "0"]),
    );
    // More classes than the limit, and the paper's model, are refused by name.
    let limit = write("limit.json", r#"{"mixture": {"max_primitives": 1}}"#);
    let message = run_err(
        segment_command(&files, dir.path().join("bad"))
            .arg("--initial-segmentation")
            .arg(&initial)
            .arg("--params")
            .arg(&limit)
            .arg("--quiet"),
    );
    assert!(
        message.contains("max_primitives") && message.contains("more than the limit of 1"),
        "{message}"
    );
    let message = run_err(
        segment_command(&files, dir.path().join("bad"))
            .arg("--initial-segmentation")
            .arg(&initial)
            .args(["--model", "paper"]),
    );
    assert!(
        message.contains("--initial-segmentation") && message.contains("--model paper"),
        "{message}"
    );
    // A given start has no --start or restarts: the flags are refused, not recorded unused.
    for other in [
        vec!["--baseline"],
        vec!["--initial-cuts", "x.csv"],
        vec!["--restarts", "2"],
        vec!["--start", "annealed"],
    ] {
        let message = run_err(
            segment_command(&files, dir.path().join("bad"))
                .arg("--initial-segmentation")
                .arg(&initial)
                .args(&other),
        );
        assert!(message.contains("--initial-segmentation"), "{message}");
    }
}
