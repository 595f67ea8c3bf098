//! Typed errors for bad input, and the `NAME[:key=value,...]` syntax.

use faer::Mat;
use probseg_heuristics::{
    Candidates, Error, ExtremaKind, Heuristic, RunCut, Smoothing, merge_cuts, read_cuts_csv,
};
use proptest::prelude::*;
use segment_graph::Cuts;
use std::path::PathBuf;

fn sine(rows: usize, cols: usize) -> Mat<f64> {
    Mat::from_fn(rows, cols, |t, d| ((t + 7 * d) as f64 * 0.1).sin())
}

#[test]
fn nan_short_and_empty_trajectories_are_typed_errors() {
    let all = Candidates::new(vec![Heuristic::zero_velocity()]);
    let mut x = sine(50, 2);
    x[(17, 1)] = f64::NAN;
    assert!(matches!(
        all.find(x.as_ref(), 0.1),
        Err(Error::NonFinite {
            row: 17,
            column: 1,
            ..
        })
    ));
    x[(17, 1)] = f64::INFINITY;
    assert!(matches!(
        all.find(x.as_ref(), 0.1),
        Err(Error::NonFinite {
            row: 17,
            column: 1,
            ..
        })
    ));
    assert!(matches!(
        all.find(sine(2, 2).as_ref(), 0.1),
        Err(Error::TooShort { len: 2, min: 3, .. })
    ));
    let savitzky_golay = all.clone().smoothing(Smoothing::SavitzkyGolay {
        window: 21,
        order: 3,
    });
    assert!(matches!(
        savitzky_golay.find(sine(20, 2).as_ref(), 0.1),
        Err(Error::TooShort {
            len: 20,
            min: 21,
            ..
        })
    ));
    assert_eq!(
        all.find(Mat::<f64>::zeros(10, 0).as_ref(), 0.1),
        Err(Error::NoDimensions)
    );
    assert!(matches!(
        all.find(sine(50, 2).as_ref(), -0.1),
        Err(Error::BadParameter { .. })
    ));
}

#[test]
fn bad_parameters_are_typed_errors() {
    let x = sine(50, 2);
    let bad = [
        Heuristic::ZeroVelocity {
            dims: None,
            hysteresis: 1.0,
        },
        Heuristic::Curvature {
            threshold: 0.0,
            dims: None,
        },
        Heuristic::Curvature {
            threshold: 1.0,
            dims: Some(vec![0]),
        },
        Heuristic::VelocityExtrema {
            kind: ExtremaKind::Both,
            prominence: f64::NAN,
            dims: None,
        },
        Heuristic::LowVelocity {
            threshold: 0.0,
            min_run: 1,
            dims: None,
            at: RunCut::Middle,
        },
        Heuristic::LowVelocity {
            threshold: 0.1,
            min_run: 0,
            dims: None,
            at: RunCut::Middle,
        },
        Heuristic::LowVelocity {
            threshold: 0.1,
            min_run: 1,
            dims: Some(vec![]),
            at: RunCut::Middle,
        },
    ];
    for heuristic in bad {
        let result = Candidates::new(vec![heuristic.clone()]).find(x.as_ref(), 0.1);
        assert!(
            matches!(result, Err(Error::BadParameter { .. })),
            "{heuristic:?}: {result:?}"
        );
    }
    let out_of_range = Heuristic::ZeroVelocity {
        dims: Some(vec![0, 2]),
        hysteresis: 0.05,
    };
    assert!(matches!(
        Candidates::new(vec![out_of_range]).find(x.as_ref(), 0.1),
        Err(Error::DimensionOutOfRange {
            dim: 2,
            columns: 2,
            ..
        })
    ));
    // Curvature of a 1-D trajectory (all dims = one column).
    assert!(matches!(
        Candidates::new(vec![Heuristic::curvature()]).find(sine(50, 1).as_ref(), 0.1),
        Err(Error::BadParameter { .. })
    ));
    assert!(matches!(
        Candidates::new(vec![]).min_gap(0).find(x.as_ref(), 0.1),
        Err(Error::BadParameter { .. })
    ));
}

#[test]
fn the_cap_names_the_heuristic_and_the_remedy() {
    // A sine with period 10 samples has ~40 zero-velocity crossings in 200 samples.
    let x = Mat::from_fn(200, 1, |t, _| {
        (t as f64 * 2.0 * std::f64::consts::PI / 10.0).sin()
    });
    let candidates = Candidates::new(vec![Heuristic::zero_velocity()])
        .smoothing(Smoothing::None)
        .max_cuts(10);
    let error = candidates.find(x.as_ref(), 0.01).unwrap_err();
    let Error::TooManyCuts {
        count, len, cap, ..
    } = &error
    else {
        panic!("{error:?}");
    };
    assert_eq!((*len, *cap), (200, 10));
    assert!((38..=40).contains(count), "{count}");
    let message = error.to_string();
    assert!(
        message.starts_with(&format!(
            "heuristic zero-velocity:hysteresis=0.05,dims=all produced {count} cuts for a trajectory of 200 samples, more than the cap 10"
        )),
        "{message}"
    );
    assert!(message.contains("raise the threshold or the smoothing"));
    // With enough room it passes.
    assert!(candidates.max_cuts(40).find(x.as_ref(), 0.01).is_ok());
}

#[test]
fn parse_errors_list_the_valid_choices() {
    let error = "curvy".parse::<Heuristic>().unwrap_err();
    assert!(matches!(error, Error::UnknownHeuristic { .. }));
    assert!(
        error
            .to_string()
            .contains("zero-velocity, curvature, velocity-extrema, low-velocity")
    );
    let error = "curvature:treshold=3".parse::<Heuristic>().unwrap_err();
    assert!(matches!(error, Error::UnknownKey { .. }));
    assert!(error.to_string().contains("threshold, dims"));
    assert!(matches!(
        "velocity-extrema:kind=minimum".parse::<Heuristic>(),
        Err(Error::BadParameter { .. })
    ));
    assert!(matches!(
        "curvature:threshold=abc".parse::<Heuristic>(),
        Err(Error::BadParameter { .. })
    ));
    assert!(matches!(
        "curvature:threshold=-1".parse::<Heuristic>(),
        Err(Error::BadParameter { .. })
    ));
    assert!(matches!(
        "zero-velocity:dims=0;x".parse::<Heuristic>(),
        Err(Error::BadParameter { .. })
    ));
    assert!(matches!(
        "zero-velocity:dims=1;1".parse::<Heuristic>(),
        Err(Error::BadParameter { .. })
    ));
    assert!(matches!(
        "zero-velocity:dims".parse::<Heuristic>(),
        Err(Error::MalformedSpec { .. })
    ));
}

#[test]
fn specs_parse_to_the_documented_values() {
    assert_eq!(
        "curvature:threshold=2.5".parse::<Heuristic>().unwrap(),
        Heuristic::Curvature {
            threshold: 2.5,
            dims: None
        }
    );
    assert_eq!(
        "velocity-extrema:kind=minima".parse::<Heuristic>().unwrap(),
        Heuristic::VelocityExtrema {
            kind: ExtremaKind::Minima,
            prominence: Heuristic::DEFAULT_PROMINENCE,
            dims: None
        }
    );
    assert_eq!(
        "zero-velocity:dims=0;2".parse::<Heuristic>().unwrap(),
        Heuristic::ZeroVelocity {
            dims: Some(vec![0, 2]),
            hysteresis: Heuristic::DEFAULT_HYSTERESIS
        }
    );
    assert_eq!(
        "low-velocity".parse::<Heuristic>().unwrap(),
        Heuristic::low_velocity()
    );
}

fn heuristic_strategy() -> impl Strategy<Value = Heuristic> {
    let dims = prop::option::of(
        prop::collection::btree_set(0usize..20, 2..5).prop_map(|set| set.into_iter().collect()),
    );
    let kind = prop_oneof![
        Just(ExtremaKind::Minima),
        Just(ExtremaKind::Maxima),
        Just(ExtremaKind::Both)
    ];
    prop_oneof![
        (dims.clone(), 0.0f64..0.99)
            .prop_map(|(dims, hysteresis)| Heuristic::ZeroVelocity { dims, hysteresis }),
        (1e-6f64..1e6, dims.clone())
            .prop_map(|(threshold, dims)| Heuristic::Curvature { threshold, dims }),
        (kind, 0.0f64..0.99, dims.clone()).prop_map(|(kind, prominence, dims)| {
            Heuristic::VelocityExtrema {
                kind,
                prominence,
                dims,
            }
        }),
        (1e-6f64..0.99, 1usize..50, dims, any::<bool>()).prop_map(
            |(threshold, min_run, dims, edges)| Heuristic::LowVelocity {
                threshold,
                min_run,
                dims,
                at: if edges { RunCut::Edges } else { RunCut::Middle },
            }
        ),
    ]
}

proptest! {
    #[test]
    fn display_round_trips_through_from_str(heuristic in heuristic_strategy()) {
        let text = heuristic.to_string();
        prop_assert_eq!(text.parse::<Heuristic>().unwrap(), heuristic);
    }
}

fn temp_file(name: &str, contents: &str) -> PathBuf {
    let path = std::env::temp_dir().join(format!(
        "probs-heuristics-{}-{name}.csv",
        std::process::id()
    ));
    std::fs::write(&path, contents).unwrap();
    path
}

#[test]
fn explicit_cuts_from_a_file() {
    let path = temp_file("good", "file,index\na.csv,12\nb.csv,3\na.csv,5\na.csv,12\n");
    let cuts = read_cuts_csv(&path).unwrap();
    assert_eq!(cuts["a.csv"], vec![5, 12]);
    assert_eq!(cuts["b.csv"], vec![3]);
    let merged = merge_cuts(&Cuts::new(20, vec![4, 12]).unwrap(), &cuts["a.csv"]).unwrap();
    assert_eq!(merged.interior(), &[4, 5, 12]);
    assert!(matches!(
        merge_cuts(&Cuts::new(20, vec![4]).unwrap(), &[19]),
        Err(Error::Cuts(_))
    ));
    std::fs::remove_file(path).unwrap();
}

#[test]
fn unreadable_cut_files_name_the_file_and_the_line() {
    let missing = std::env::temp_dir().join("probs-heuristics-does-not-exist.csv");
    match read_cuts_csv(&missing) {
        Err(Error::Io { path, .. }) => assert_eq!(path, missing),
        other => panic!("{other:?}"),
    }
    let header = temp_file("header", "name,row\na.csv,3\n");
    assert!(matches!(
        read_cuts_csv(&header),
        Err(Error::Csv { line: 1, .. })
    ));
    let bad_index = temp_file("index", "file,index\na.csv,3\na.csv,-4\n");
    match read_cuts_csv(&bad_index) {
        Err(error @ Error::Csv { line: 3, .. }) => {
            let message = error.to_string();
            assert!(
                message.contains("bad_index") || message.contains("index"),
                "{message}"
            );
            assert!(
                message.contains(&bad_index.display().to_string()),
                "{message}"
            );
        }
        other => panic!("{other:?}"),
    }
    let short_row = temp_file("short", "file,index\na.csv\n");
    assert!(matches!(
        read_cuts_csv(&short_row),
        Err(Error::Csv { line: 2, .. })
    ));
    for path in [header, bad_index, short_row] {
        std::fs::remove_file(path).unwrap();
    }
}
