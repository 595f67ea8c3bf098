"""Peer timing for benches/benches/mixture.rs (`mixture/gmeans_n5000_p70`): pyclustering's
G-means on the same kind of data (5 000 points in 70 dimensions around K = 10 centres with
coordinates N(0, 3²), unit noise), one BLAS thread.

pyclustering's G-means is Hamerly & Elkan's with its own choices: each split is the best of
`repeat = 3` k-means++ 2-means (the Rust one: one principal-component start), the
Anderson–Darling test at scipy's 1 % critical value (Rust: A*² > 1.8692, α = 0.0001), k-means
tolerance 0.001, and no sample weights (the Rust bench is weighted, which costs the same). On
this data it keeps splitting (it ends with about 2 000 clusters of 5 000 points), so it is
timed as it comes (C++ core, `ccore=True`, the default; once: it takes tens of seconds) and with
`k_max = 10` (the number of true centres; C++ core and its Python code), which stops it there.

Usage:  OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 \\
        python pyclustering_gmeans.py [--json OUT] [--repeats R]
"""
import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import time
from importlib.metadata import version

import numpy as np
from pyclustering.cluster.gmeans import gmeans

N, DIM, K = 5_000, 70, 10


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--json")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rng = np.random.default_rng(11)
    centers = 3.0 * rng.standard_normal((K, DIM))
    labels = rng.integers(0, K, N)
    points = centers[labels] + rng.standard_normal((N, DIM))
    data = points.tolist()
    out = {"version": version("pyclustering"), "numpy": np.__version__}
    runs = (("ccore", True, {}, 1), ("ccore_kmax10", True, {"k_max": K}, args.repeats),
            ("python_kmax10", False, {"k_max": K}, args.repeats))
    for name, ccore, extra, repeats in runs:
        times, found = [], []
        for _ in range(repeats):
            started = time.perf_counter()
            result = gmeans(data, k_init=1, ccore=ccore, random_state=0, **extra).process()
            times.append(time.perf_counter() - started)
            found.append(len(result.get_centers()))
        out[name] = {"best_seconds": min(times), "median_seconds": float(np.median(times)), "k": found}
        what = ("C++ core" if ccore else "Python") + (f", k_max {extra['k_max']}" if extra else ", no k_max")
        print(f"pyclustering {out['version']} G-means ({what}), n={N} p={DIM}: "
              f"best {min(times) * 1e3:.1f} ms, median {np.median(times) * 1e3:.1f} ms "
              f"over {repeats}, K found {found}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f)


if __name__ == "__main__":
    main()
