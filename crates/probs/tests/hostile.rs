//! Hostile input and resource limits (issue 19): every case a hostile user tried gets a
//! one-line error that names the file, row, column, field or flag, fast, and leaves the
//! output folder exactly as it was.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn probs() -> Command {
    Command::new(env!("CARGO_BIN_EXE_probs"))
}

/// Every file under `dir` (relative path → bytes).
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut files = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(folder) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&folder) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            let Ok(kind) = entry.file_type() else {
                continue;
            };
            if kind.is_dir() {
                stack.push(path);
            } else if kind.is_file() {
                // Only regular files: reading a test's FIFO would block.
                let bytes = std::fs::read(&path).unwrap_or_default();
                files.insert(path.strip_prefix(dir).unwrap().to_path_buf(), bytes);
            }
        }
    }
    files
}

/// A scene: a folder with a small task as CSV files and an old result folder `out`.
struct Scene {
    dir: tempfile::TempDir,
    files: Vec<PathBuf>,
    cuts: PathBuf,
    out: PathBuf,
}

impl Scene {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let (files, cuts_path) = common::synthetic(3, 4, 21).write_csv(dir.path(), true);
        let out = dir.path().join("out");
        std::fs::create_dir_all(out.join("plots")).unwrap();
        std::fs::write(out.join("report.json"), b"{\"old\": true}").unwrap();
        std::fs::write(out.join("library.json"), b"old library").unwrap();
        std::fs::write(out.join("plots/trajectory_009_old.svg"), b"<svg/>").unwrap();
        Self {
            dir,
            files,
            cuts: cuts_path,
            out,
        }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn write(&self, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
        let path = self.path(name);
        std::fs::write(&path, bytes).unwrap();
        path
    }

    /// `probs segment INPUTS --out OUT --quiet` plus `extra`.
    fn segment(&self, inputs: &[&Path], extra: &[&str]) -> Command {
        let mut command = probs();
        command
            .arg("segment")
            .args(inputs)
            .arg("--out")
            .arg(&self.out)
            .arg("--quiet")
            .args(extra);
        command
    }

    /// Runs `command`, expecting a one-line error containing every one of `needles`, within
    /// `seconds`, with the output folder and the scene's other files unchanged.
    fn refuses(&self, command: &mut Command, needles: &[&str], seconds: u64) -> String {
        let before = snapshot(self.dir.path());
        let started = Instant::now();
        let output = run_with_timeout(command, Duration::from_secs(seconds));
        let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
        assert!(!output.status.success(), "unexpected success: {stderr}");
        assert!(
            started.elapsed() < Duration::from_secs(seconds),
            "took {:?}",
            started.elapsed()
        );
        assert_eq!(
            stderr.trim().lines().count(),
            1,
            "not a one-line error: {stderr}"
        );
        assert!(
            !stderr.contains("panicked"),
            "a panic, not an error: {stderr}"
        );
        for needle in needles {
            assert!(stderr.contains(needle), "`{needle}` missing from: {stderr}");
        }
        assert_eq!(
            snapshot(self.dir.path()),
            before,
            "the folder changed: {stderr}"
        );
        stderr
    }
}

/// Runs a command, killing it after `limit` (a hang fails the test instead of blocking it).
fn run_with_timeout(command: &mut Command, limit: Duration) -> Output {
    let mut child = command
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            let output = child.wait_with_output().unwrap();
            panic!(
                "still running after {limit:?}: {}",
                String::from_utf8_lossy(&output.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn f64_bytes(values: impl IntoIterator<Item = f64>) -> Vec<u8> {
    values.into_iter().flat_map(f64::to_le_bytes).collect()
}

#[test]
fn npy_headers_that_lie_about_their_size_are_refused() {
    let scene = Scene::new();
    for (name, shape, needle) in [
        (
            "huge.npy",
            "(4611686018427387904, 4)",
            "larger than any file",
        ),
        (
            "square.npy",
            "(1099511627776, 1099511627776)",
            "larger than any file",
        ),
        ("short.npy", "(100, 2)", "truncated"),
    ] {
        let path = scene.write(
            name,
            common::npy(
                &format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}"),
                &f64_bytes([1.0, 2.0, 3.0, 4.0]),
            ),
        );
        scene.refuses(&mut scene.segment(&[&path], &[]), &[name, needle], 10);
    }
    // Trailing bytes after the data.
    let path = scene.write(
        "long.npy",
        common::npy(
            "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 1), }",
            &f64_bytes([1.0, 2.0, 3.0]),
        ),
    );
    scene.refuses(
        &mut scene.segment(&[&path], &[]),
        &["long.npy", "8 trailing bytes"],
        10,
    );
    // A header that is not a dict: one line, not a parser dump.
    let path = scene.write("bad.npy", common::npy("{'descr': '<f8', 'shape': [[[", &[]));
    scene.refuses(
        &mut scene.segment(&[&path], &[]),
        &["bad.npy", "malformed .npy header"],
        10,
    );
    // A complex dtype: named in one line.
    let path = scene.write(
        "complex.npy",
        common::npy(
            "{'descr': '<c16', 'fortran_order': False, 'shape': (2, 1), }",
            &[0; 32],
        ),
    );
    scene.refuses(
        &mut scene.segment(&[&path], &[]),
        &["complex.npy", "'<c16' is not supported"],
        10,
    );
}

#[test]
fn integer_npy_is_converted_and_dt_is_a_flag() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ints.npy");
    let values: Vec<i64> = vec![-3, 7, 1 << 40, 5, 0, -1];
    let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(
        &path,
        common::npy(
            "{'descr': '<i8', 'fortran_order': False, 'shape': (3, 2), }",
            &data,
        ),
    )
    .unwrap();
    let trajectory = probseg::read_trajectory_with(&path, Some(0.01)).unwrap();
    assert_eq!(trajectory.data[(0, 0)], -3.0);
    assert_eq!(trajectory.data[(1, 0)], (1u64 << 40) as f64);
    assert_eq!(trajectory.data[(2, 1)], -1.0);
    assert_eq!(trajectory.dt, 0.01);
    // Big-endian uint16 in Fortran order: columns first.
    let data: Vec<u8> = [1u16, 2, 3, 4]
        .iter()
        .flat_map(|v| v.to_be_bytes())
        .collect();
    std::fs::write(
        &path,
        common::npy(
            "{'descr': '>u2', 'fortran_order': True, 'shape': (2, 2), }",
            &data,
        ),
    )
    .unwrap();
    let trajectory = probseg::read_trajectory(&path).unwrap();
    assert_eq!(trajectory.data[(0, 1)], 3.0);
    assert_eq!(trajectory.data[(1, 0)], 2.0);
    assert_eq!(trajectory.dt, 1.0);
}

#[test]
fn npy_reader_agrees_with_npyz() {
    // An independent writer: npyz's.
    use npyz::WriterBuilder;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.npy");
    let values: Vec<f32> = (0..12).map(|v| v as f32 * 0.5 - 2.0).collect();
    let mut bytes = Vec::new();
    {
        let mut writer = npyz::WriteOptions::<f32>::new()
            .default_dtype()
            .shape(&[4, 3])
            .writer(&mut bytes)
            .begin_nd()
            .unwrap();
        writer.extend(values.iter().copied()).unwrap();
        writer.finish().unwrap();
    }
    std::fs::write(&path, &bytes).unwrap();
    let trajectory = probseg::read_trajectory(&path).unwrap();
    for t in 0..4 {
        for d in 0..3 {
            assert_eq!(trajectory.data[(t, d)], f64::from(values[t * 3 + d]));
        }
    }
}

#[test]
fn csv_files_that_used_to_be_accepted_silently_are_refused() {
    let scene = Scene::new();
    for (name, text, needles) in [
        (
            "dup.csv",
            "x,x\n1,2\n3,4\n",
            vec!["dup.csv", "line 1", "`x` appears twice"],
        ),
        (
            "empty.csv",
            "x,,y\n1,2,3\n3,4,5\n",
            vec!["empty.csv", "column 2 has an empty name"],
        ),
        (
            "times.csv",
            "t,x,time\n0,1,0\n1,2,1\n",
            vec!["times.csv", "two time columns"],
        ),
        (
            "noheader.csv",
            "1,2\n3,4\n5,6\n",
            vec!["noheader.csv", "needs a header row"],
        ),
        (
            "tiny_dt.csv",
            "t,x\n0,1\n1e-320,2\n2e-320,3\n",
            vec!["tiny_dt.csv", "sampling interval must be between"],
        ),
        (
            "huge.csv",
            "x,y\n1,2\n1e308,3\n4,5\n",
            vec!["huge.csv", "line 3", "column `x`", "beyond"],
        ),
    ] {
        let path = scene.write(name, text);
        scene.refuses(&mut scene.segment(&[&path], &[]), &needles, 10);
    }
    let path = scene.write("real_binary.csv", b"x,y\n1,2\n\xff\xfe,3\n");
    scene.refuses(
        &mut scene.segment(&[&path], &[]),
        &["real_binary.csv", "line 3", "not UTF-8"],
        10,
    );
    let file = scene.files[0].as_path();
    scene.refuses(
        &mut scene.segment(&[file], &["--columns", "x,x"]),
        &["`x` is selected twice"],
        10,
    );
    scene.refuses(
        &mut scene.segment(&[file, file], &[]),
        &["demo00.csv", "given twice"],
        10,
    );
    let params = scene.write("params.json", r#"{"prior": {"strenght": 2}}"#);
    let mut command = scene.segment(&[file], &["--params"]);
    command.arg(&params);
    scene.refuses(&mut command, &["params.json", "strenght"], 10);
}

#[test]
fn numeric_flags_take_negative_numbers_and_name_their_range() {
    let scene = Scene::new();
    let file = scene.files[0].as_path();
    for (flags, needles) in [
        (vec!["--tol", "-1"], vec!["--tol", "not positive"]),
        (vec!["--seed", "-1"], vec!["--seed", "out of range"]),
        (vec!["--dt", "-1"], vec!["--dt", "not positive"]),
        (vec!["--dt", "1e-320"], vec!["--dt", "smallest normal"]),
        (vec!["--max-iter", "-3"], vec!["--max-iter", "at least 0"]),
        (vec!["--basis", "0"], vec!["--basis", "at least 1"]),
        (
            vec!["--p-cut", "1e-320"],
            vec!["--p-cut", "smallest normal"],
        ),
        (
            vec!["--p-cut", "1"],
            vec!["--p-cut", "strictly between 0 and 1"],
        ),
        (vec!["--noise", "inf"], vec!["--noise", "not finite"]),
        (vec!["--max-span", "-1"], vec!["--max-span", "or `auto`"]),
        (vec!["--memory-limit", "-1G"], vec!["--memory-limit"]),
        (
            vec!["--time-limit", "-3"],
            vec!["--time-limit", "not positive"],
        ),
    ] {
        scene.refuses(&mut scene.segment(&[file], &flags), &needles, 10);
    }
}

#[test]
fn settings_whose_product_with_the_data_overflows_are_refused_by_flag() {
    let scene = Scene::new();
    // Data of variance about 1e6: a relative setting of 1e308 is finite, its product is not.
    let rows: String = (0..60)
        .map(|i| format!("{i},{}\n", 1000.0 * (f64::from(i) * 0.3).sin()))
        .collect();
    let file = scene.write("large.csv", format!("t,x\n{rows}"));
    for flag in ["--regularization", "--noise"] {
        scene.refuses(
            &mut scene.segment(&[file.as_path()], &[flag, "1e308"]),
            &[flag, "not a finite number"],
            10,
        );
    }
}

#[test]
fn sizes_beyond_the_limits_are_refused_before_allocating() {
    let scene = Scene::new();
    let files: Vec<&Path> = scene.files.iter().map(PathBuf::as_path).collect();
    let mut command = scene.segment(&files, &["--basis", "100000", "--cuts"]);
    command.arg(&scene.cuts);
    scene.refuses(
        &mut command,
        &["--basis 100000", "weights per segment", "limit 1024"],
        20,
    );
    // 1,000 columns × 300 rows: refused at once, not a 300-second run.
    let mut text: String = (0..1000).map(|c| format!("c{c},")).collect();
    text.pop();
    text.push('\n');
    for t in 0..300 {
        let row: Vec<String> = (0..1000)
            .map(|c| format!("{}", ((t * 7 + c * 13) % 101) as f64 * 0.01))
            .collect();
        text.push_str(&row.join(","));
        text.push('\n');
    }
    let wide = scene.write("wide.csv", text);
    scene.refuses(
        &mut scene.segment(&[&wide], &[]),
        &["1000 columns × --basis 8", "--columns"],
        30,
    );
}

/// One trajectory of 20,002 rows with 10⁴ candidate cuts.
fn dense_scene(scene: &Scene) -> (PathBuf, PathBuf) {
    let mut text = String::from("x,y\n");
    let mut cuts = String::from("file,index\n");
    let path = scene.path("dense.csv");
    for t in 0..20_002 {
        let z = t as f64 * 0.05;
        text.push_str(&format!("{},{}\n", z.sin(), (1.3 * z).cos()));
    }
    for c in 1..=10_000 {
        cuts.push_str(&format!("{},{}\n", path.display(), 2 * c));
    }
    std::fs::write(&path, text).unwrap();
    (path, scene.write("dense_cuts.csv", cuts))
}

#[test]
fn ten_thousand_candidates_are_refused_with_a_span_that_fits() {
    let scene = Scene::new();
    let (path, cuts) = dense_scene(&scene);
    let mut command = scene.segment(&[&path], &["--memory-limit", "2G", "--cuts"]);
    command.arg(&cuts);
    let message = scene.refuses(
        &mut command,
        &["50015001 segments", "--max-span", "fits", "--memory-limit"],
        60,
    );
    assert!(message.contains("budget of 2.0 GiB"), "{message}");
}

#[test]
fn a_memory_limit_in_the_settings_file_is_the_budget() {
    let scene = Scene::new();
    let file = scene.files[0].as_path();
    let settings = scene.write("limit.json", r#"{"memory_limit": 1000}"#);
    let settings = settings.to_str().unwrap();
    let message = scene.refuses(
        &mut scene.segment(&[file], &["--params", settings]),
        &["budget of 1000 B", "--max-span"],
        10,
    );
    // The flag overrides the file, as for every other setting.
    scene.refuses(
        &mut scene.segment(&[file], &["--params", settings, "--memory-limit", "2000"]),
        &["budget of 2.0 KiB"],
        10,
    );
    assert!(message.contains("segments would need"), "{message}");
}

#[test]
fn special_files_are_refused_by_name() {
    let scene = Scene::new();
    let fifo = scene.path("pipe.csv");
    let made = Command::new("mkfifo").arg(&fifo).status();
    if !made.is_ok_and(|s| s.success()) {
        eprintln!("mkfifo unavailable: skipped");
        return;
    }
    scene.refuses(
        &mut scene.segment(&[&fifo], &[]),
        &["pipe.csv", "a FIFO, not a regular file"],
        10,
    );
    let mut command = scene.segment(&[scene.files[0].as_path()], &["--cuts"]);
    command.arg(&fifo);
    scene.refuses(&mut command, &["pipe.csv", "not a regular file"], 10);
    scene.refuses(probs().arg("inspect").arg(&fifo), &["pipe.csv", "FIFO"], 10);
    scene.refuses(
        &mut scene.segment(&[Path::new("/dev/zero")], &[]),
        &["unknown file type"],
        10,
    );
}

#[test]
fn an_output_folder_holding_an_input_is_refused() {
    let scene = Scene::new();
    // --out equal to the folder of the inputs.
    let mut command = probs();
    command
        .arg("segment")
        .args(&scene.files)
        .arg("--out")
        .arg(scene.dir.path())
        .arg("--quiet");
    scene.refuses(&mut command, &["--out", "contains the input"], 10);
    // An input inside --out.
    let inside = scene.out.join("plots/demo.csv");
    std::fs::copy(&scene.files[0], &inside).unwrap();
    scene.refuses(
        &mut scene.segment(&[&inside], &[]),
        &["contains the input", "demo.csv"],
        10,
    );
    // The cuts file inside --out.
    let cuts = scene.out.join("cuts.csv");
    std::fs::copy(&scene.cuts, &cuts).unwrap();
    let files: Vec<&Path> = scene.files.iter().map(PathBuf::as_path).collect();
    let mut command = scene.segment(&files, &["--cuts"]);
    command.arg(&cuts);
    scene.refuses(&mut command, &["contains the input", "cuts.csv"], 10);
    // A folder of other files is never replaced.
    let other = scene.path("documents");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("thesis.tex"), b"precious").unwrap();
    let mut command = probs();
    command
        .arg("segment")
        .args(&scene.files)
        .arg("--cuts")
        .arg(&scene.cuts)
        .arg("--out")
        .arg(&other)
        .arg("--quiet");
    scene.refuses(&mut command, &["documents", "choose a new folder"], 30);
}

#[test]
fn a_result_replaces_the_old_folder_whole_and_sample_refuses_absurd_counts() {
    let scene = Scene::new();
    let mut command = scene.segment(
        &scene.files.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
        &["--baseline", "--cuts"],
    );
    command.arg(&scene.cuts);
    let output = run_with_timeout(&mut command, Duration::from_secs(120));
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let after = snapshot(&scene.out);
    assert!(
        !after.contains_key(Path::new("plots/trajectory_009_old.svg")),
        "an old plot survived"
    );
    assert!(after.contains_key(Path::new("segmentation.csv")));
    let hidden: Vec<_> = std::fs::read_dir(scene.dir.path())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "temporary folders left: {hidden:?}");
    let library = scene.out.join("library.json");
    let samples = scene.path("samples");
    for (count, needle) in [
        ("100000", "from 1 to 1000"),
        ("1e11", "not an integer"),
        ("4611686018427387904", "from 1 to 1000"),
        ("-1", "from 1 to 1000"),
    ] {
        let mut command = probs();
        command
            .arg("sample")
            .arg("--library")
            .arg(&library)
            .arg("--out")
            .arg(&samples)
            .args(["--count", count]);
        scene.refuses(&mut command, &["--count", needle], 10);
    }
    // A library whose training list names a FIFO: sample does not block on it.
    let fifo = scene.path("training.csv");
    if Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success())
    {
        let text = std::fs::read_to_string(&library).unwrap();
        let mut value: serde_json::Value = serde_json::from_str(&text).unwrap();
        value["training"] = serde_json::json!([fifo.display().to_string()]);
        let planted = scene.write("planted.json", value.to_string());
        let mut command = probs();
        command
            .arg("sample")
            .arg("--library")
            .arg(&planted)
            .arg("--out")
            .arg(&samples);
        let output = run_with_timeout(&mut command, Duration::from_secs(20));
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        assert!(samples.join("samples.svg").exists());
    }
}

#[test]
fn a_failed_write_leaves_the_old_folder_and_no_temporary() {
    let scene = Scene::new();
    // A trajectory whose plot file name is too long for the file system: the run fails while
    // writing, after the EM.
    let long = scene.path(&format!("{}.csv", "d".repeat(245)));
    std::fs::copy(&scene.files[0], &long).unwrap();
    let mut cuts = std::fs::read_to_string(&scene.cuts).unwrap();
    cuts = cuts.replace(
        &scene.files[0].display().to_string(),
        &long.display().to_string(),
    );
    let cuts_path = scene.write("long_cuts.csv", cuts);
    let mut command = scene.segment(
        &[&long, &scene.files[1], &scene.files[2]],
        &["--baseline", "--cuts"],
    );
    command.arg(&cuts_path);
    scene.refuses(&mut command, &["trajectory_000_ddd"], 120);
}

/// A small valid library, learned from the synthetic task.
fn small_library() -> probseg::Library {
    let task = common::synthetic(6, 4, 3);
    probseg::Params::default()
        .max_iterations(1)
        .fit(&task.trajectories, &task.cuts())
        .unwrap()
        .probs
        .library
}

#[test]
fn library_files_that_lie_are_refused_with_the_field() {
    let library = small_library();
    let path = Path::new("lib.json");
    let refuse = |bytes: &[u8], needle: &str| {
        let error = probseg::Library::from_json(bytes, path).unwrap_err();
        assert!(matches!(error, probseg::Error::Library { .. }), "{error}");
        let message = error.to_string();
        assert!(
            message.contains(needle),
            "`{needle}` missing from: {message}"
        );
    };
    let value: serde_json::Value = serde_json::from_str(&library.to_json()).unwrap();
    let with = |key: &str, v: serde_json::Value| {
        let mut changed = value.clone();
        changed[key] = v;
        changed.to_string().into_bytes()
    };
    refuse(
        &with("format_version", serde_json::json!("1")),
        "format_version is \"1\", not a number",
    );
    refuse(
        &with("ridge", serde_json::json!(-1)),
        "ridge -1 is negative",
    );
    let mut transitions = value.clone();
    transitions["transitions"]["counts"]
        .as_array_mut()
        .unwrap()
        .pop();
    let k = library.len();
    refuse(
        transitions.to_string().as_bytes(),
        &format!("which need {} counts", (k + 1) * (k + 1)),
    );
    refuse(b"[1, 2]", "not an object");

    // Bincode: trailing bytes, and a 13-byte file claiming a string of 2^60 bytes.
    let bytes = library.to_bincode();
    assert!(probseg::Library::from_bincode(&bytes, Path::new("lib.bin")).is_ok());
    let mut longer = bytes.clone();
    longer.extend_from_slice(b"xyz");
    let message = probseg::Library::from_bincode(&longer, Path::new("lib.bin"))
        .unwrap_err()
        .to_string();
    assert!(message.contains("3 trailing bytes"), "{message}");
    let mut lie = vec![3u8, 1, 0xfd];
    lie.extend_from_slice(&(1u64 << 60).to_le_bytes());
    lie.extend_from_slice(&[0, 0]);
    assert_eq!(lie.len(), 13);
    let message = probseg::Library::from_bincode(&lie, Path::new("lie.bin"))
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("lie.bin") && message.contains("not a bincode library"),
        "{message}"
    );
    // The same through `probs inspect`, with the folder unchanged.
    let scene = Scene::new();
    let file = scene.write("lie.bin", &lie);
    scene.refuses(
        probs().arg("inspect").arg(&file),
        &["lie.bin", "not a bincode library"],
        10,
    );
}
