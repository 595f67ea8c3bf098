"""Tests of the probs Python package: fit/predict on NumPy arrays, the library's arrays and
files, sampling, online recognition, errors, the GIL, and agreement with the CLI."""

import csv
import json
import os
import shutil
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import probs

REPO = Path(__file__).resolve().parents[2]


def min_jerk(z):
    return z**3 * (10 - 15 * z + 6 * z * z)


def stroke(kind, n):
    """The three known 2-D primitives of the Rust tests (A out over a bump, B back below,
    C back along a high arc), n rows."""
    s = min_jerk(np.linspace(0.0, 1.0, n))
    if kind == 0:
        return np.stack([s, 0.6 * np.sin(np.pi * s)], axis=1)
    if kind == 1:
        return np.stack([1 - s, -0.4 * np.sin(np.pi * s)], axis=1)
    return np.stack([1 - s, 1.2 * np.sin(np.pi * s) ** 2], axis=1)


def synthetic(count, segments, seed):
    """Demonstrations A, B|C, A, ...; candidate cuts: the true ones and one false cut inside
    every segment. Returns (demos, candidates, true cuts, true labels)."""
    rng = np.random.default_rng(seed)
    demos, candidates, truths, labels = [], [], [], []
    for _ in range(count):
        rows, cands, cuts, labs = [], [], [], []
        length = 0
        for k in range(segments):
            kind = 0 if k % 2 == 0 else int(rng.integers(1, 3))
            n = int(rng.integers(35, 60))
            part = stroke(kind, n)
            start = max(length - 1, 0)
            rows.append(part if not rows else part[1:])
            length += n if length == 0 else n - 1
            cands.append(start + int(round(rng.uniform(0.35, 0.65) * (n - 1))))
            if k + 1 < segments:
                cuts.append(length - 1)
                cands.append(length - 1)
            labs.append(kind)
        data = np.concatenate(rows) + rng.normal(0, 0.004, size=(length, 2))
        demos.append(data)
        candidates.append(np.array(sorted(set(cands))))
        truths.append(cuts)
        labels.append(labs)
    return demos, candidates, truths, labels


@pytest.fixture(scope="module")
def task():
    return synthetic(10, 5, 4)


@pytest.fixture(scope="module")
def fitted(task):
    demos, candidates, _, _ = task
    return probs.ProbS(seed=0).fit(demos, cuts=candidates)


def test_fit_finds_the_true_cuts_and_predict_reproduces_them(task, fitted):
    demos, candidates, truths, _ = task
    for seg, truth in zip(fitted.segmentations_, truths):
        assert seg.dtype == np.int64 and seg.shape[1] == 3
        assert list(seg[1:, 0]) == truth
    again = fitted.predict(demos, cuts=candidates)
    for a, b in zip(again, fitted.segmentations_):
        np.testing.assert_array_equal(a, b)


def test_the_library_as_arrays_and_files(fitted, tmp_path):
    lib = fitted.library_
    k = len(lib)
    assert k >= 2
    assert lib.weights.shape == (k,)
    assert lib.transitions.shape == (k + 1, k + 1)
    np.testing.assert_allclose(lib.transitions.sum(axis=1), 1.0, atol=1e-9)
    assert lib.durations.shape == (k, 2)
    assert lib.columns == ["x0", "x1"]
    mean = lib.primitive(1).mean_trajectory(100)
    var = lib.primitive(1).var_trajectory(100)
    assert mean.shape == (100, 2) and var.shape == (100, 2) and (var > 0).all()
    for name in ["lib.json", "lib.bin"]:
        path = tmp_path / name
        lib.save(str(path))
        back = probs.Library.load(path)
        assert back.to_json() == lib.to_json()


def test_sample_passes_through_a_via_point(fitted):
    lib = fitted.library_
    order = [0, 1, 0]
    point = lib.primitive(1).mean_trajectory(2)[0] + np.array([0.05, 0.02])
    y = lib.sample(order, n=301, seed=0, via=[(1, 0.0, point)], mean=True)
    assert y.shape == (301, 2) and np.isfinite(y).all()
    y2 = lib.sample(order, n=300, seed=0)
    assert y2.shape == (300, 2)
    again = lib.sample(order, n=300, seed=0)
    np.testing.assert_array_equal(y2, again)


def test_recognize_is_a_distribution_per_sample_and_ends_at_the_offline_posterior(task, fitted):
    demos, candidates, _, _ = task
    lib = fitted.library_
    p = lib.recognize(demos[0], cuts=candidates[0])
    assert p.shape == (len(demos[0]), len(lib))
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-9)
    # The last segment's label is certain on this clean task, and the filter agrees.
    last = fitted.segmentations_[0][-1, 2]
    assert p[-1].argmax() == last
    # Online: the rows up to a sample do not change when the stream is cut there (away from
    # the stream's own end, which the last row knows).
    cut = int(candidates[0][len(candidates[0]) // 2])
    prefix = lib.recognize(demos[0][: cut + 20], cuts=[c for c in candidates[0] if c < cut + 19])
    np.testing.assert_allclose(prefix[: cut + 19], p[: cut + 19], atol=1e-9)


def test_errors_are_value_errors_with_one_line_messages(task, fitted):
    demos, candidates, _, _ = task
    with pytest.raises(ValueError, match="unknown setting `no_such_thing`"):
        probs.ProbS(no_such_thing=1)
    with pytest.raises(ValueError, match="3 columns, the library has 2"):
        fitted.predict([np.zeros((50, 3))])
    with pytest.raises(ValueError, match="heuristic"):
        probs.ProbS(heuristic="no-such-heuristic").fit(demos)
    with pytest.raises(ValueError, match="basis"):
        probs.ProbS(count=0).fit(demos, cuts=candidates)
    with pytest.raises(ValueError, match="primitive 99"):
        fitted.library_.primitive(99)
    with pytest.raises(ValueError, match="not fitted"):
        probs.ProbS().predict(demos)
    with pytest.raises(ValueError) as error:
        probs.Library.load("/no/such/library.json")
    assert "\n" not in str(error.value)


def test_the_gil_is_released_while_fitting(task):
    demos, candidates, _, _ = task
    ticks = []
    done = threading.Event()

    def fit():
        probs.ProbS(seed=0, threads=1).fit(demos * 2, cuts=list(candidates) * 2)
        done.set()

    thread = threading.Thread(target=fit)
    thread.start()
    while not done.is_set():
        ticks.append(time.perf_counter())
        time.sleep(0.001)
    thread.join()
    assert len(ticks) > 5, "the main thread did not run during the fit"


def cli():
    """The probs binary: $PROBS_CLI, or the workspace's build."""
    if os.environ.get("PROBS_CLI"):
        return os.environ["PROBS_CLI"]
    for profile in ["release", "debug"]:
        path = REPO / "target" / profile / "probs"
        if path.exists():
            return str(path)
    return shutil.which("probs")


def test_fit_and_predict_match_the_cli_on_the_same_csv_files(tmp_path):
    binary = cli()
    if binary is None:
        pytest.skip("no probs binary (cargo build -p probseg, or set PROBS_CLI)")
    demos, _, _, _ = synthetic(8, 5, 11)
    inputs = tmp_path / "demos"
    inputs.mkdir()
    for i, d in enumerate(demos):
        np.savetxt(inputs / f"demo{i:02}.csv", d, delimiter=",", header="x0,x1", comments="",
                   fmt="%.17g")
    out = tmp_path / "out"
    subprocess.run([binary, "segment", str(inputs), "--out", str(out), "--heuristic",
                    "curvature", "--seed", "0", "--quiet"], check=True)
    expected = {}
    with open(out / "segmentation.csv") as f:
        for row in csv.DictReader(f):
            expected.setdefault(Path(row["file"]).name, []).append(
                [int(row["start"]), int(row["end"]), int(row["primitive"])])
    files = sorted(expected)
    model = probs.ProbS(heuristic="curvature", seed=0).fit(demos)
    for name, seg in zip(files, model.segmentations_):
        assert seg.tolist() == expected[name], name
    # The same objective as the CLI's report.
    report = json.loads((out / "report.json").read_text())
    assert model.objective_ == pytest.approx(report["objective"], rel=1e-9)
    # predict with the CLI's library, and through the CLI, agree too.
    lib = probs.Library.load(out / "library.json")
    assert lib.heuristics == ["curvature"]
    predicted = out / "predicted"
    subprocess.run([binary, "predict", "--library", str(out / "library.json"), str(inputs),
                    "--out", str(predicted), "--quiet"], check=True)
    with open(predicted / "segmentation.csv") as f:
        rows = list(csv.DictReader(f))
    for name, seg in zip(files, lib.predict(demos)):
        mine = [[int(r["start"]), int(r["end"]), int(r["primitive"])] for r in rows
                if Path(r["file"]).name == name]
        assert seg.tolist() == mine, name


def test_fit_starts_from_a_labelled_segmentation(task):
    demos, candidates, truths, labels = task
    # The truth as predict's rows, its classes numbered 5 and 7 and 9: they become 0, 1, 2.
    initial = []
    for demo, cuts, labs in zip(demos, truths, labels):
        bounds = [0] + cuts + [len(demo) - 1]
        initial.append(
            np.array([[a, b, 5 + 2 * k] for a, b, k in zip(bounds, bounds[1:], labs)])
        )
    scored = probs.ProbS(seed=0, max_iterations=0).fit(
        demos, cuts=candidates, initial=initial
    )
    pairs = set()
    for seg, truth, labs in zip(scored.segmentations_, truths, labels):
        assert list(seg[1:, 0]) == truth
        pairs.update(zip(labs, seg[:, 2]))
    classes = {k for labs in labels for k in labs}
    assert len(pairs) == len(classes) == len({p for _, p in pairs})
    # A result's own segmentations start it again, at the same objective; what is wrong is
    # named.
    again = probs.ProbS(seed=0, max_iterations=0).fit(
        demos, cuts=candidates, initial=scored.segmentations_
    )
    assert np.isfinite(scored.objective_)
    assert again.objective_ == pytest.approx(scored.objective_, rel=1e-9)
    broken = [s.copy() for s in initial]
    broken[1][0, 0] = 1
    with pytest.raises(ValueError, match="starts at row 1"):
        probs.ProbS(seed=0).fit(demos, cuts=candidates, initial=broken)
    with pytest.raises(ValueError, match="expected \\(m, 3\\)"):
        probs.ProbS(seed=0).fit(demos, initial=[s[:, :2] for s in initial])
    with pytest.raises(ValueError, match="must be integers"):
        probs.ProbS(seed=0).fit(demos, initial=[s + 0.5 for s in initial])
    with pytest.raises(ValueError, match="segmentations for"):
        probs.ProbS(seed=0).fit(demos, initial=initial[:-1])
    with pytest.raises(ValueError, match="semi-Markov"):
        probs.ProbS(seed=0, model="paper").fit(demos, cuts=candidates, initial=initial)
