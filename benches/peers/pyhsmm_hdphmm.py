"""Peer timing for benches/benches/bparhmm.rs (`bparhmm/sar_5x400_ar*_50_sweeps`): Gibbs sweeps
of pyhsmm's weak-limit sticky HDP-HMM on the same fixture (`shared/fixtures/hdp/sar_5x400.csv`,
5 sequences × 400 steps, 2-D), one BLAS thread, with the settings of
`shared/fixtures/hdp/run_pyhsmm_arhmm.py` (α = γ = 4, κ = 50, 10 states, uniform initial
state).

pyhsmm's autoregressive observations live in the separate package `autoregressive` (PyPI
0.1.1), whose setup.py is Python 2 only (`from urllib import urlretrieve`) and does not install
on Python 3.11; when it cannot be imported the sweep is of the sticky HDP-HMM with Gaussian
emissions (`pybasicbayes.distributions.Gaussian`, NIW prior) instead: the same message passing
and state sampling per sweep, not the AR likelihood and its matrix-normal resampling.

pyhsmm 0.1.7 imports `scipy.misc.logsumexp`, removed in SciPy 1.3 (no SciPy that old installs
on Python 3.11): it is pointed at `scipy.special.logsumexp` before the import.

Usage:  OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 \\
        python pyhsmm_hdphmm.py FIXTURE_CSV [--sweeps 50] [--json OUT]
"""
import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import time
import warnings
from importlib.metadata import version

import numpy as np
import scipy.misc
import scipy.special

scipy.misc.logsumexp = scipy.special.logsumexp  # removed from scipy.misc in SciPy 1.3
warnings.simplefilter("ignore")
import pyhsmm  # noqa: E402
import pyhsmm.basic.distributions as distributions  # noqa: E402


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("fixture")
    parser.add_argument("--sweeps", type=int, default=50)
    parser.add_argument("--json")
    args = parser.parse_args()
    table = np.loadtxt(args.fixture, delimiter=",", skiprows=1)
    sequences = [table[table[:, 0] == n][:, 3:5] for n in range(int(table[:, 0].max()) + 1)]
    dims, states = 2, 10
    np.random.seed(0)
    try:
        import autoregressive.distributions as ar  # noqa: F401
        import autoregressive.models as ar_models
        observations = [ar.AutoRegression(nu_0=dims + 2, S_0=0.01 * np.eye(dims), M_0=np.zeros((dims, dims)),
                                          K_0=np.eye(dims), affine=False) for _ in range(states)]
        model = ar_models.ARWeakLimitStickyHDPHMM(alpha=4.0, gamma=4.0, kappa=50.0, init_state_distn="uniform",
                                                  obs_distns=observations)
        kind = "sticky HDP-AR(1)-HMM (autoregressive)"
    except ImportError:
        observations = [distributions.Gaussian(mu_0=np.zeros(dims), sigma_0=np.eye(dims), kappa_0=0.25,
                                               nu_0=dims + 2) for _ in range(states)]
        model = pyhsmm.models.WeakLimitStickyHDPHMM(alpha=4.0, gamma=4.0, kappa=50.0, init_state_distn="uniform",
                                                    obs_distns=observations)
        kind = "sticky HDP-HMM, Gaussian emissions (the AR package does not install)"
    for x in sequences:
        model.add_data(x)
    model.resample_model()  # warm-up sweep
    started = time.perf_counter()
    for _ in range(args.sweeps):
        model.resample_model()
    per_sweep = (time.perf_counter() - started) / args.sweeps
    used = len(np.unique(np.concatenate([s.stateseq for s in model.states_list])))
    print(f"pyhsmm {version('pyhsmm')}, numpy {np.__version__}: {kind}, {len(sequences)} × {len(sequences[0])} "
          f"steps: {per_sweep * 1e3:.2f} ms per Gibbs sweep over {args.sweeps} sweeps ({used} states used)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"sweep_seconds": per_sweep, "kind": kind, "version": version("pyhsmm"),
                       "numpy": np.__version__, "states_used": int(used)}, f)


if __name__ == "__main__":
    main()
