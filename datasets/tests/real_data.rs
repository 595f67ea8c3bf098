//! Loaders against the real files in `shared/datasets` (skipped with a note if absent). The
//! expected numbers come from the data sets' `SOURCE.md`, manifests and raw CSV text.

use std::path::{Path, PathBuf};

use probseg_datasets::{
    Error, character_trajectories, default_data_dir, fda, idiap_letters, mocap6, mocap6_120hz,
    real_letter_words, real_letter_words_with,
};

fn data_dir() -> Option<PathBuf> {
    let dir = default_data_dir();
    if dir.is_none() {
        eprintln!("note: shared/datasets not found, real-data test skipped");
    }
    dir
}

#[test]
fn character_trajectories_positions_are_cumulative_sums() {
    let Some(dir) = data_dir() else { return };
    let letters = character_trajectories(&dir).unwrap();
    assert_eq!(letters.len(), 1429);
    let count = |c: char| letters.iter().filter(|l| l.label == c).count();
    // Counts from SOURCE.md.
    assert_eq!(
        (count('a'), count('u'), count('y'), count('e')),
        (83, 64, 68, 96)
    );
    let first = &letters[0];
    assert_eq!(
        (first.label, first.file.as_str()),
        ('b', "samples/train_0001.csv")
    );
    assert_eq!(first.xy.nrows(), 134); // manifest active_length
    // Rows 0 and 1 of train_0001.csv: dx = 0.0895969503, 0.114810117; dy = 0.0633170722, 0.0801925544.
    assert!((first.xy[(0, 0)] - 0.0895969503).abs() < 1e-12);
    assert!((first.xy[(1, 0)] - (0.0895969503 + 0.114810117)).abs() < 1e-12);
    assert!((first.xy[(1, 1)] - (0.0633170722 + 0.0801925544)).abs() < 1e-12);
    // The folder itself works as well as the datasets root.
    let again = character_trajectories(&dir.join("character_trajectories")).unwrap();
    assert_eq!(again.len(), 1429);
}

#[test]
fn real_letter_words_are_continuous_with_cuts_at_joins() {
    let Some(dir) = data_dir() else { return };
    let letters = character_trajectories(&dir).unwrap();
    let task = real_letter_words(&dir, 4).unwrap();
    assert_eq!(task.demonstrations.len(), 27);
    assert_eq!(task.label_names, ["a", "u", "y"]);
    let again = real_letter_words(&dir, 4).unwrap();
    let other = real_letter_words(&dir, 5).unwrap();
    let mut differs = false;
    for ((demo, same), different) in task
        .demonstrations
        .iter()
        .zip(&again.demonstrations)
        .zip(&other.demonstrations)
    {
        assert_eq!(demo.trajectory.data, same.trajectory.data);
        differs |= demo.trajectory.data != different.trajectory.data;
        assert_eq!(demo.trajectory.dt, 0.005);
        let cuts = demo.true_cuts.as_ref().unwrap();
        assert_eq!(cuts.len(), 2);
        let labels: Vec<usize> = demo
            .trajectory
            .name
            .chars()
            .map(|c| "auy".find(c).unwrap())
            .collect();
        assert_eq!(demo.segment_labels.as_ref().unwrap(), &labels);
        let data = &demo.trajectory.data;
        let step = |i: usize| {
            ((data[(i, 0)] - data[(i - 1, 0)]).powi(2) + (data[(i, 1)] - data[(i - 1, 1)]).powi(2))
                .sqrt()
        };
        let max_step = (1..data.nrows()).map(step).fold(0.0, f64::max);
        // Every letter segment (after its connecting stroke) is a translated real letter of its
        // class: its increments equal that letter's increments exactly.
        for (k, range) in demo.true_segments().unwrap().iter().enumerate() {
            let class = ['a', 'u', 'y'][labels[k]];
            let matches = letters.iter().filter(|l| l.label == class).any(|letter| {
                let n = letter.xy.nrows();
                let tail = if k < 2 { 6 } else { 0 };
                n + tail == range.len()
                    && (1..n).all(|t| {
                        (0..2).all(|d| {
                            let ours = data[(range.start + t, d)] - data[(range.start + t - 1, d)];
                            let theirs = letter.xy[(t, d)] - letter.xy[(t - 1, d)];
                            (ours - theirs).abs() < 1e-9
                        })
                    })
            });
            assert!(
                matches,
                "{} segment {k} is not a real '{class}'",
                demo.trajectory.name
            );
        }
        // Joins are not jumps: no step around a cut exceeds the largest step anywhere else by much.
        for &cut in cuts {
            assert!(
                step(cut) <= max_step && step(cut) < 3.0 * (1..cut).map(step).fold(0.0, f64::max)
            );
        }
    }
    assert!(differs);
    // Without connecting strokes the word is exactly three letters long.
    let bare = real_letter_words_with(&dir, 4, 0).unwrap();
    for (demo, connected) in bare.demonstrations.iter().zip(&task.demonstrations) {
        assert_eq!(
            demo.trajectory.data.nrows() + 12,
            connected.trajectory.data.nrows()
        );
    }
}

#[test]
fn mocap6_ground_truth_from_segments_csv() {
    let Some(dir) = data_dir() else { return };
    let task = mocap6(&dir).unwrap();
    assert_eq!(task.label_names.len(), 12);
    assert_eq!(task.label_names[0], "JumpJack");
    assert_eq!(task.label_names[11], "ToeTouchTwoHands");
    let names: Vec<&str> = task
        .demonstrations
        .iter()
        .map(|d| d.trajectory.name.as_str())
        .collect();
    assert_eq!(
        names,
        ["13_29", "13_30", "13_31", "14_06", "14_14", "14_20"]
    );
    let rows: Vec<usize> = task
        .demonstrations
        .iter()
        .map(|d| d.trajectory.data.nrows())
        .collect();
    assert_eq!(rows, [382, 205, 251, 446, 387, 387]);
    let segments: usize = task
        .demonstrations
        .iter()
        .map(|d| d.segment_labels.as_ref().unwrap().len())
        .sum();
    // fps10 rows of segments.csv: 6 + 5 + 7 + 8 + 6 + 6 (the other 30 of its 68 rows are fps120).
    assert_eq!(segments, 38);
    let first = &task.demonstrations[0];
    assert_eq!(first.trajectory.data.ncols(), 12);
    assert_eq!(first.trajectory.columns[0], "root.ty");
    assert!((first.trajectory.dt - 0.1).abs() < 1e-9);
    assert!((first.trajectory.data[(0, 0)] - -0.697724747).abs() < 1e-12);
    // segments.csv rows of 13_29: starts 0, 38, 100, 159, 224, 316; actions 1, 6, 5, 10, 4, 3.
    assert_eq!(first.true_cuts.as_ref().unwrap(), &[38, 100, 159, 224, 316]);
    assert_eq!(first.segment_labels.as_ref().unwrap(), &[0, 5, 4, 9, 3, 2]);
    for demo in &task.demonstrations {
        let labels = demo.sample_labels().unwrap();
        let boundaries: Vec<usize> = (1..labels.len())
            .filter(|&i| labels[i] != labels[i - 1])
            .collect();
        assert_eq!(&boundaries, demo.true_cuts.as_ref().unwrap());
    }
    let high = mocap6_120hz(&dir.join("mocap6")).unwrap();
    assert_eq!(high.demonstrations.len(), 5);
    assert_eq!(high.demonstrations[0].trajectory.data.ncols(), 62);
    assert_eq!(high.demonstrations[0].trajectory.data.nrows(), 4592);
    assert!((high.demonstrations[0].trajectory.dt - 1.0 / 120.0).abs() < 1e-9);
    assert_eq!(high.demonstrations[0].true_cuts.as_ref().unwrap().len(), 5);
}

#[test]
fn fda_and_idiap_letters() {
    let Some(dir) = data_dir() else { return };
    let task = fda(&dir).unwrap();
    assert_eq!(task.demonstrations.len(), 20);
    for demo in &task.demonstrations {
        assert_eq!(
            (demo.trajectory.data.nrows(), demo.trajectory.data.ncols()),
            (1401, 2)
        );
        assert!((demo.trajectory.dt - 2.3 / 1400.0).abs() < 1e-12);
        assert!(demo.true_cuts.is_none() && demo.segment_labels.is_none());
    }
    let first = &task.demonstrations[0];
    assert_eq!(first.trajectory.name, "fda_01");
    assert_eq!(
        (first.trajectory.data[(0, 0)], first.trajectory.data[(0, 1)]),
        (-0.0316, -0.0076)
    );

    let letters = idiap_letters(&dir).unwrap();
    assert_eq!(letters.demonstrations.len(), 340);
    assert_eq!(letters.label_names.len(), 26);
    let first = &letters.demonstrations[0];
    assert_eq!(first.trajectory.name, "A_01");
    assert_eq!(
        (first.trajectory.data.nrows(), first.trajectory.data.ncols()),
        (200, 2)
    );
    assert!((first.trajectory.dt - 0.01).abs() < 1e-12);
    assert!((first.trajectory.data[(0, 0)] - -0.257826888).abs() < 1e-12);
    assert_eq!(first.true_cuts.as_deref(), Some(&[][..]));
    assert_eq!(first.segment_labels.as_deref(), Some(&[0][..]));
    let last = letters.demonstrations.last().unwrap();
    assert_eq!(last.segment_labels.as_deref(), Some(&[25][..]));
}

/// A scratch folder with an fda-like manifest and one data file.
fn scratch(name: &str, data: &str, rows: usize) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("probs-datasets-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("manifest.csv"),
        format!("file,label,replication,n_samples\nrec.csv,fda,1,{rows}\n"),
    )
    .unwrap();
    std::fs::write(dir.join("rec.csv"), data).unwrap();
    dir
}

#[test]
fn bad_files_give_typed_errors() {
    let missing = Path::new("/nonexistent/probs/datasets");
    assert!(matches!(fda(missing), Err(Error::Io { .. })));
    assert!(matches!(mocap6(missing), Err(Error::Io { .. })));

    let dir = scratch("parse", "t,x,y\n0,1,2\n0.1,abc,2\n", 2);
    match fda(&dir) {
        Err(Error::Parse {
            row, column, value, ..
        }) => {
            assert_eq!((row, column.as_str(), value.as_str()), (1, "x", "abc"));
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
    let dir = scratch("nan", "t,x,y\n0,1,2\n0.1,NaN,2\n", 2);
    assert!(matches!(fda(&dir), Err(Error::NonFinite { row: 1, .. })));
    let dir = scratch("rows", "t,x,y\n0,1,2\n0.1,1,2\n", 3);
    assert!(matches!(fda(&dir), Err(Error::Inconsistent { .. })));
    let dir = scratch("column", "t,x,z\n0,1,2\n0.1,1,2\n", 2);
    assert!(matches!(fda(&dir), Err(Error::MissingColumn { .. })));
    let dir = scratch("short", "t,x,y\n0,1,2\n", 1);
    assert!(matches!(fda(&dir), Err(Error::TooShort { .. })));
}
