"""Times a ProbS fit through Python against the `probs segment` command on the same data.

Writes a synthetic task (the pytest suite's strokes) as CSV files, then alternates runs of
the CLI (wall time of the whole command, and the fit's own `seconds` from its report.json)
and of `probs.ProbS.fit` (wall time), and prints the minimum and median of each.

    python python/examples/timing.py --cli target/release/probs [--runs 5] [--count 40]
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import probs

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_probs import synthetic  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cli", required=True, help="the probs binary (a release build)")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--count", type=int, default=40, help="demonstrations")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    demos, _, _, _ = synthetic(args.count, 5, 3)
    cli_wall, cli_fit, python = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        inputs = Path(tmp) / "demos"
        inputs.mkdir()
        for i, d in enumerate(demos):
            np.savetxt(inputs / f"demo{i:03}.csv", d, delimiter=",", header="x0,x1",
                       comments="", fmt="%.17g")
        for run in range(args.runs):
            out = Path(tmp) / f"out{run}"
            started = time.perf_counter()
            subprocess.run([args.cli, "segment", str(inputs), "--out", str(out), "--heuristic",
                            "curvature", "--threads", str(args.threads), "--quiet"], check=True)
            cli_wall.append(time.perf_counter() - started)
            cli_fit.append(json.loads((out / "report.json").read_text())["seconds"])
            started = time.perf_counter()
            model = probs.ProbS(heuristic="curvature", threads=args.threads).fit(demos)
            python.append(time.perf_counter() - started)
        expected = (Path(tmp) / "out0" / "segmentation.csv").read_text().splitlines()[1:]
        cuts = sum(len(s) for s in model.segmentations_)
        assert cuts == len(expected), "Python and the CLI segment differently"
    for name, values in [("CLI, whole command", cli_wall), ("CLI, fit (report.json)", cli_fit),
                         ("Python fit", python)]:
        print(f"{name:24} min {min(values):.3f} s, median {statistics.median(values):.3f} s")
    ratio = min(python) / min(cli_fit)
    print(f"Python / CLI fit: {ratio:.3f} (minimum over {args.runs} runs each)")


if __name__ == "__main__":
    main()
