"""Peer timing for benches/benches/mixture.rs: scikit-learn's GaussianMixture, one thread.

Same kind of data as the Rust bench (100 000 points, 70 dims, K = 10 centres with
coordinates N(0, 3^2), unit noise) and the same start (true centres + 0.5, identity
covariances, equal weights). scikit-learn has no sample weights, so it runs unweighted; the
Rust side runs weighted, which costs the same.

Reports
  * `one EM iteration`: GaussianMixture._e_step + _m_step on an initialised model — the same
    work as `WeightedEm::step` (E-step, then M-step with full covariances);
  * `fit(max_iter=1)`: the public call with weights_init/means_init/precisions_init
    (it also runs an initialisation M-step and a final E-step, so it is about two iterations).

Usage:  OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 python sklearn_gmm.py [rust_ms] [--json OUT]
If the Rust figure (ms per iteration, from `cargo bench -p probs-benches --bench mixture`) is
given, the ratio sklearn / Rust is printed; `--json OUT` writes the figures (for run.py).
"""
import os
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")
import json, sys, time, warnings
import numpy as np
from sklearn.mixture import GaussianMixture
from sklearn.exceptions import ConvergenceWarning

N, DIM, K = 100_000, 70, 10
rng = np.random.default_rng(7)
centers = 3.0 * rng.standard_normal((K, DIM))
labels = rng.integers(0, K, N)
X = centers[labels] + rng.standard_normal((N, DIM))
weights0 = np.full(K, 1.0 / K)
means0 = centers + 0.5
precisions0 = np.stack([np.eye(DIM)] * K)

def best_of(f, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter(); f(); times.append(time.perf_counter() - t)
    return min(times), float(np.median(times))

warnings.simplefilter("ignore", ConvergenceWarning)
gmm = GaussianMixture(K, covariance_type="full", max_iter=1, tol=0.0, reg_covar=1e-6,
                      weights_init=weights0, means_init=means0, precisions_init=precisions0,
                      init_params="random_from_data", random_state=0)
gmm.fit(X)  # sets up the fitted attributes

def one_iteration():
    gmm.weights_, gmm.means_ = weights0.copy(), means0.copy()
    gmm.precisions_cholesky_ = precisions0.copy()
    _, log_resp = gmm._e_step(X)
    gmm._m_step(X, log_resp)

def public_fit():
    GaussianMixture(K, covariance_type="full", max_iter=1, tol=0.0, reg_covar=1e-6,
                    weights_init=weights0, means_init=means0, precisions_init=precisions0,
                    init_params="random_from_data", random_state=0).fit(X)

best, median = best_of(one_iteration, 7)
fit_best, fit_median = best_of(public_fit, 3)
import sklearn, threadpoolctl
print(f"scikit-learn {sklearn.__version__}, numpy {np.__version__}, BLAS: "
      + ", ".join(f"{i['internal_api']} {i.get('num_threads')} thread(s)" for i in threadpoolctl.threadpool_info()))
print(f"one EM iteration (E+M), n={N} p={DIM} K={K}: best {best*1e3:.1f} ms, median {median*1e3:.1f} ms")
print(f"fit(max_iter=1) incl. init M-step and final E-step: best {fit_best*1e3:.1f} ms, median {fit_median*1e3:.1f} ms")
args = sys.argv[1:]
json_out = None
if "--json" in args:
    json_out = args[args.index("--json") + 1]
    del args[args.index("--json"):args.index("--json") + 2]
if json_out:
    with open(json_out, "w") as f:
        json.dump({"iteration_best_seconds": best, "iteration_median_seconds": median,
                   "fit_best_seconds": fit_best, "fit_median_seconds": fit_median,
                   "version": sklearn.__version__, "numpy": np.__version__}, f)
if args:
    rust = float(args[0])
    print(f"Rust WeightedEm::step: {rust:.1f} ms  ->  scikit-learn / Rust = {best*1e3/rust:.2f}x")
