//! Behaviour pinned across refactorings: fixed small fits, one per branch of the driver, compared
//! with a stored expected file (`tests/fixtures/regression.json`) to 1e-9.
//!
//! The expected file holds the libraries, segmentations and histories (without timings) of the
//! ProbS run and of the EM-GMM baseline. Only the keys of the expected file are compared, so a
//! field added to a result type does not break the pin; a changed value does. A deliberate
//! change of behaviour re-blesses the file with `PROBS_BLESS=1 cargo test -p probseg --test
//! regression` and says why in its commit.

mod common;

use probseg::{Fit, Likelihood, Params, SegmentModel, Start};
use serde_json::{Value, json};
use std::path::PathBuf;

const TOLERANCE: f64 = 1e-9;

fn fixture() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/regression.json")
}

/// The pinned settings: the defaults and every option's own branch of the driver.
fn variants() -> Vec<(&'static str, Params)> {
    // The pin is of the paper's model, which the semi-Markov model starts from.
    let base = Params::default()
        .model(SegmentModel::Paper)
        .seed(5)
        .max_iterations(12);
    vec![
        ("defaults", base.clone()),
        ("all-cuts", base.clone().start(Start::AllCuts)),
        ("annealed", base.clone().start(Start::Annealed)),
        (
            "split",
            base.clone()
                .likelihood(Likelihood::Split)
                .prior_strength(2.0),
        ),
        ("learn-noise", base.clone().learn_noise(true)),
        (
            "shapes-and-penalty",
            base.clone().gmeans_on_shapes(true).library_penalty(true),
        ),
        ("covariance-prior", base.clone().covariance_prior(20.0)),
        ("split-starts", base.clone().gmeans_split_starts(4)),
        ("restarts", base.clone().restarts(2).start(Start::AllCuts)),
        (
            "no-scale-variant",
            base.clone()
                .scale(true)
                .translation_invariant(false)
                .max_span(Some(3))
                .likelihood_weight(Some(0.5)),
        ),
    ]
}

fn model_json(model: &probseg::Model) -> Value {
    json!({
        "library": serde_json::to_value(&model.library).unwrap(),
        "segmentations": serde_json::to_value(&model.segmentations).unwrap(),
    })
}

fn fit_json(fit: &Fit) -> Value {
    let history: Vec<Value> = fit
        .history
        .iter()
        .map(|r| {
            json!({
                "iteration": r.iteration,
                "log_likelihood": r.log_likelihood,
                "primitives": r.primitives,
                "active_cuts": r.active_cuts,
                "note": r.note,
            })
        })
        .collect();
    json!({
        "probs": model_json(&fit.probs),
        "baseline": model_json(&fit.baseline),
        "history": history,
        "start": serde_json::to_value(fit.start).unwrap(),
        "restart": fit.restart,
        "ending": serde_json::to_value(fit.ending).unwrap(),
        "likelihood_weight": fit.likelihood_weight,
        "segment_cost": fit.segment_cost,
        "objective": fit.objective,
    })
}

fn actual() -> Value {
    let task = common::synthetic(8, 4, 21);
    let cuts = task.cuts();
    let mut out = serde_json::Map::new();
    for (name, params) in variants() {
        let fit = params.fit(&task.trajectories, &cuts).unwrap();
        out.insert(name.into(), fit_json(&fit));
    }
    // The semi-Markov defaults (EM, then the search over library sizes), and a restart.
    for (name, params) in [
        ("semi-markov", Params::default().seed(5).max_iterations(12)),
        (
            "semi-markov-restarts",
            Params::default()
                .seed(5)
                .max_iterations(12)
                .restarts(1)
                .start(Start::AllCuts),
        ),
    ] {
        let fit = params.fit(&task.trajectories, &cuts).unwrap();
        out.insert(name.into(), fit_json(&fit));
    }
    // A given segmentation scored without EM, and EM from it.
    for (name, iterations) in [("given-scored", 0), ("given-em", 12)] {
        let fit = Params::default()
            .model(SegmentModel::Paper)
            .seed(5)
            .max_iterations(iterations)
            .fit_from(&task.trajectories, &cuts, &task.true_cuts)
            .unwrap();
        out.insert(name.into(), fit_json(&fit));
    }
    Value::Object(out)
}

/// Every key of `expected` is in `actual` with the same value (numbers to [`TOLERANCE`],
/// relative to their size); the first difference is returned with its path.
fn compare(path: &str, expected: &Value, actual: &Value) -> Result<(), String> {
    match (expected, actual) {
        (Value::Object(e), Value::Object(a)) => {
            for (key, value) in e {
                let Some(other) = a.get(key) else {
                    return Err(format!("{path}.{key}: missing"));
                };
                compare(&format!("{path}.{key}"), value, other)?;
            }
            Ok(())
        }
        (Value::Array(e), Value::Array(a)) => {
            if e.len() != a.len() {
                return Err(format!("{path}: {} entries, expected {}", a.len(), e.len()));
            }
            for (i, (x, y)) in e.iter().zip(a).enumerate() {
                compare(&format!("{path}[{i}]"), x, y)?;
            }
            Ok(())
        }
        (Value::Number(e), Value::Number(a)) => {
            let (x, y) = (e.as_f64().unwrap(), a.as_f64().unwrap());
            if (x - y).abs() <= TOLERANCE * x.abs().max(1.0) {
                Ok(())
            } else {
                Err(format!("{path}: {y}, expected {x}"))
            }
        }
        _ if expected == actual => Ok(()),
        _ => Err(format!("{path}: {actual}, expected {expected}")),
    }
}

#[test]
fn fits_match_the_pinned_results() {
    let actual = actual();
    if std::env::var_os("PROBS_BLESS").is_some() {
        std::fs::create_dir_all(fixture().parent().unwrap()).unwrap();
        std::fs::write(
            fixture(),
            serde_json::to_string_pretty(&actual).unwrap() + "\n",
        )
        .unwrap();
        return;
    }
    let expected: Value = serde_json::from_str(
        &std::fs::read_to_string(fixture()).expect("the pinned results are in the repository"),
    )
    .unwrap();
    if let Err(difference) = compare("", &expected, &actual) {
        panic!("behaviour changed at {difference}");
    }
}

#[test]
fn the_comparison_sees_a_change() {
    let expected = json!({"a": [1.0, {"b": "x"}], "c": 2.0});
    assert!(
        compare(
            "",
            &expected,
            &json!({"a": [1.0, {"b": "x"}], "c": 2.0, "d": 0})
        )
        .is_ok()
    );
    assert!(compare("", &expected, &json!({"a": [1.0, {"b": "y"}], "c": 2.0})).is_err());
    assert!(compare("", &expected, &json!({"a": [1.0], "c": 2.0})).is_err());
    assert!(
        compare(
            "",
            &expected,
            &json!({"a": [1.0, {"b": "x"}], "c": 2.0 + 1e-6})
        )
        .is_err()
    );
    assert!(
        compare(
            "",
            &expected,
            &json!({"a": [1.0, {"b": "x"}], "c": 2.0 + 1e-12})
        )
        .is_ok()
    );
    assert!(compare("", &expected, &json!({"a": [1.0, {"b": "x"}]})).is_err());
}
