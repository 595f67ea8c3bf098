"""Peer timing for benches/benches/promp.rs (`promp_projection_7dof_60x10`): the weight
projection of one 7-DoF, 60-sample segment onto 10 RBFs per DoF with movement_primitives'
`ProMP.weights` (DFKI, Python; ridge regression through the dense block-diagonal Φ and a
pseudo-inverse on every call), one BLAS thread.

The segment is of the same kind as the Rust bench's (`sin(2π z + phase_d) + 0.01 noise`);
`ProMP.weights` rebuilds its features on every call, so its peer in the Rust bench is
`including_operator_construction` (the others reuse a cached operator).

Usage:  OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 \\
        python movement_primitives_promp.py [--json OUT]
"""
import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import time
from importlib.metadata import version

import numpy as np
from movement_primitives.promp import ProMP

DIMS, STEPS, BASIS = 7, 60, 10


def per_call(f, seconds=1.0, rounds=5):
    """Best and median over `rounds` of the mean time of one call, each round ≥ `seconds`/rounds."""
    f()
    calls = 1
    while True:
        started = time.perf_counter()
        for _ in range(calls):
            f()
        elapsed = time.perf_counter() - started
        if elapsed > seconds / rounds:
            break
        calls *= 2
    times = []
    for _ in range(rounds):
        started = time.perf_counter()
        for _ in range(calls):
            f()
        times.append((time.perf_counter() - started) / calls)
    return min(times), float(np.median(times))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--json")
    args = parser.parse_args()
    rng = np.random.default_rng(1)
    z = np.linspace(0.0, 1.0, STEPS)
    phases = rng.standard_normal(DIMS)
    segment = np.sin(2.0 * np.pi * z[:, None] + phases[None, :]) + 0.01 * rng.standard_normal((STEPS, DIMS))
    promp = ProMP(n_dims=DIMS, n_weights_per_dim=BASIS)
    # `weights` normalises its time argument in place, so every call gets its own copy.
    best, median = per_call(lambda: promp.weights(z.copy(), segment))
    weights = promp.weights(z.copy(), segment)
    reconstruction = promp.trajectory_from_weights(z.copy(), weights)
    error = float(np.sqrt(np.mean((reconstruction - segment) ** 2)))
    print(f"movement_primitives {version('movement_primitives')}, numpy {np.__version__}: "
          f"ProMP.weights of one {DIMS}-DoF {STEPS}-sample segment, {BASIS} RBFs per DoF: "
          f"best {best * 1e6:.1f} µs, median {median * 1e6:.1f} µs (reconstruction RMS {error:.1e})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"best_seconds": best, "median_seconds": median,
                       "version": version("movement_primitives"), "numpy": np.__version__}, f)


if __name__ == "__main__":
    main()
