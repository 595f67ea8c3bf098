#!/usr/bin/env python3
"""probs beside its peers, in one go on one machine (issue 22): each peer in its own virtual
environment from PyPI (`benches/peers/requirements/*.txt`, under `target/peers-venv/`, which
git ignores), one BLAS thread (OMP_NUM_THREADS = OPENBLAS_NUM_THREADS = MKL_NUM_THREADS = 1),
then a table of times and ratios.

| peer | probs side |
|---|---|
| movement_primitives `ProMP.weights` (7 DoF, 60 samples, 10 RBFs) | `cargo bench --bench promp` projection |
| scikit-learn `GaussianMixture`, one EM iteration (100 000 × 70, K 10) | `--bench mixture` `em_iteration` |
| pyclustering G-means (5 000 × 70) | `--bench mixture` `gmeans` |
| pyhsmm sticky HDP-HMM Gibbs sweep (sar 5 × 400) | `--bench bparhmm` (per sweep) |
| a NumPy ProbS of the same algorithm (`numpy_probs.py`) | `cargo xtask scale --child N` at N = 20, 100 on the same input |

probs runs with its default threads (both cores here) and again with one (`RAYON_NUM_THREADS=1`
for the criterion benches, `--threads 1` for the fit); the ratios are peer time / probs time.

Usage:  python3 benches/peers/run.py [--skip-build] [--quick]
Needs: python3 with venv and pip, cargo; for pyhsmm, Debian's libeigen3-dev (else skipped).
"""
import argparse
import glob
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
VENVS = os.path.join(ROOT, "target", "peers-venv")
DATA = os.path.join(ROOT, "target", "peers-data")
RESULTS = os.path.join(ROOT, "target", "peers-results")
CRITERION = os.path.join(ROOT, "target", "criterion")
FIXTURE = os.path.join(ROOT, "..", "shared", "fixtures", "hdp", "sar_5x400.csv")
EIGEN = "/usr/include/eigen3/Eigen"
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def log(message):
    print(f"[run.py {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


def run(command, env=None, check=True, capture=True, cwd=ROOT):
    full_env = dict(os.environ)
    full_env.update(ONE_THREAD)
    full_env.update(env or {})
    result = subprocess.run(command, cwd=cwd, env=full_env, text=True,
                            stdout=subprocess.PIPE if capture else None,
                            stderr=subprocess.STDOUT if capture else None)
    if check and result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed ({result.returncode}):\n{result.stdout}")
    return result


# ---------------------------------------------------------------- virtual environments


def python_of(name):
    return os.path.join(VENVS, name, "bin", "python")


def make_venv(name):
    """The venv `name` from `requirements/name.txt`, rebuilt when the file changed. Returns
    None when ready, else the reason it could not be made."""
    requirements = os.path.join(HERE, "requirements", f"{name}.txt")
    with open(requirements, "rb") as f:
        stamp = hashlib.sha256(f.read()).hexdigest()
    stamp_path = os.path.join(VENVS, name, ".requirements-sha256")
    if os.path.exists(stamp_path) and open(stamp_path).read() == stamp:
        return None
    if name == "pyhsmm" and not os.path.isdir(EIGEN):
        return f"needs Eigen headers at {EIGEN} (Debian: apt-get install libeigen3-dev)"
    log(f"creating the venv {name}")
    shutil.rmtree(os.path.join(VENVS, name), ignore_errors=True)
    run([sys.executable, "-m", "venv", os.path.join(VENVS, name)])
    pip = [python_of(name), "-m", "pip", "install", "-q"]
    run(pip + ["-r", requirements])
    if name == "pyhsmm":
        reason = build_pyhsmm(pip)
        if reason:
            return reason
    with open(stamp_path, "w") as f:
        f.write(stamp)
    return None


def build_pyhsmm(pip):
    """pyhsmm 0.1.7 and pybasicbayes 0.2.2 from their PyPI sources. pyhsmm's setup.py downloads
    Eigen 3.2.6 from bitbucket.org unless `deps/Eigen` exists, so pip cannot build it as it
    comes here: its unpacked source (kept by `--no-clean` after that failure) gets `deps/Eigen`
    linked to Debian's Eigen and is installed from there. Also tries `autoregressive` (pyhsmm's
    AR observations) and records why it fails."""
    attempt = run(pip + ["--no-deps", "--no-build-isolation", "--no-clean", "pyhsmm==0.1.7"], check=False)
    found = re.search(r"(/tmp/pip-install-[^/\s]+/pyhsmm_[0-9a-f]+)", attempt.stdout)
    error = next((line.strip() for line in attempt.stdout.splitlines() if "URLError" in line or "gaierror" in line),
                 "" if attempt.returncode == 0 else attempt.stdout.strip().splitlines()[-1])
    with open(os.path.join(VENVS, "pyhsmm", "pyhsmm-install.txt"), "w") as f:
        f.write((error or "installed as it comes") + "\n")
    if attempt.returncode == 0:
        pass
    elif not found:
        return "pyhsmm 0.1.7 did not unpack: " + attempt.stdout.strip().splitlines()[-1]
    else:
        source = os.path.join(VENVS, "pyhsmm-src")
        shutil.rmtree(source, ignore_errors=True)
        shutil.copytree(found.group(1), source, symlinks=True)
        shutil.rmtree(os.path.dirname(found.group(1)), ignore_errors=True)
        os.makedirs(os.path.join(source, "deps"), exist_ok=True)
        link = os.path.join(source, "deps", "Eigen")
        if not os.path.lexists(link):
            os.symlink(EIGEN, link)
        built = run(pip + ["--no-deps", "--no-build-isolation", source], check=False)
        if built.returncode != 0:
            return "pyhsmm 0.1.7 did not build: " + built.stdout.strip().splitlines()[-1]
    built = run(pip + ["--no-deps", "--no-build-isolation", "pybasicbayes==0.2.2"], check=False)
    if built.returncode != 0:
        return "pybasicbayes 0.2.2 did not build: " + built.stdout.strip().splitlines()[-1]
    ar = run(pip + ["--no-deps", "--no-build-isolation", "autoregressive==0.1.1"], check=False)
    error = next((line.strip() for line in ar.stdout.splitlines() if "Error:" in line), ar.stdout.strip()[-200:])
    with open(os.path.join(VENVS, "pyhsmm", "autoregressive-install.txt"), "w") as f:
        f.write("installed\n" if ar.returncode == 0 else error + "\n")
    for stale in glob.glob("/tmp/pip-install-*/autoregressive_*"):
        shutil.rmtree(os.path.dirname(stale), ignore_errors=True)
    return None


# ---------------------------------------------------------------- Rust


def criterion(bench, filters, threads=None, quick=False):
    """Runs one criterion bench binary (its benchmarks matching `filters`) and returns the
    median (ns) of every benchmark it ran, keyed `group/function` (criterion prints the name on
    the line of its `time:` or on the line before it)."""
    args = ["cargo", "bench", "-q", "-p", "probs-benches", "--bench", bench, "--",
            "--noplot", "--warm-up-time", "1", "--measurement-time", "2" if quick else "4"] + filters
    env = {"RAYON_NUM_THREADS": str(threads)} if threads else {}
    output = run(args, env=env).stdout
    medians = {}
    previous = ""
    for line in output.splitlines():
        if "time:" in line and not line.startswith("Benchmarking"):
            head = line.split("time:")[0].strip()
            name = head if "/" in head else previous.strip()
            with open(os.path.join(CRITERION, *name.split("/"), "new", "estimates.json")) as f:
                medians[name] = json.load(f)["median"]["point_estimate"]
        if line.strip():
            previous = line
    if not medians:
        raise RuntimeError(f"no criterion result in:\n{output}")
    return medians


def rust_fit(n, threads, repeats):
    """Best `Fit::seconds` (and its breakdown) of `cargo xtask scale --child n` over `repeats`."""
    exe = os.path.join(ROOT, "target", "release", "xtask")
    best = None
    for _ in range(repeats):
        args = [exe, "scale", "--child", str(n)] + (["--threads", str(threads)] if threads else [])
        line = run(args).stdout.strip().splitlines()[-1]
        measured = json.loads(line)
        if best is None or measured["seconds"] < best["seconds"]:
            best = measured
    return best


# ---------------------------------------------------------------- the table


def fmt_time(seconds):
    if seconds is None:
        return "—"
    if seconds >= 1.0:
        return f"{seconds:.2f} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds * 1e6:.1f} µs"


def ratio(peer, ours):
    if peer is None or ours is None or ours <= 0:
        return "—"
    return f"{peer / ours:.1f}×"


def lscpu():
    try:
        text = run(["lscpu"]).stdout
    except (RuntimeError, FileNotFoundError):
        return "unknown CPU"
    field = lambda key: next((l.split(":", 1)[1].strip() for l in text.splitlines() if l.startswith(key)), "?")  # noqa: E731
    return (f"{field('Model name')} (family {field('CPU family')}, model {field('Model:')}), "
            f"{field('CPU(s)')} CPUs, L3 {field('L3 cache')}")


def load():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def main():
    parser = argparse.ArgumentParser(description="probs beside its peers")
    parser.add_argument("--skip-build", action="store_true", help="do not build the Rust binaries first")
    parser.add_argument("--quick", action="store_true", help="shorter measurements (a smoke run)")
    args = parser.parse_args()
    started = time.time()
    os.makedirs(RESULTS, exist_ok=True)
    notes = []
    machine = lscpu()
    load_start = load()
    log(f"{machine}; load {load_start}")

    # The environments.
    unavailable = {}
    for name in ("numpy_probs", "movement_primitives", "sklearn", "pyclustering", "pyhsmm"):
        reason = make_venv(name)
        if reason:
            unavailable[name] = reason
            notes.append(f"{name}: not run, {reason}")
    setup_seconds = time.time() - started

    # The Rust side.
    if not args.skip_build:
        log("building xtask and the criterion benches")
        run(["cargo", "build", "-q", "--release", "-p", "xtask"])
        run(["cargo", "bench", "-q", "-p", "probs-benches", "--no-run"])
    measure_started = time.time()
    rust = {}
    log("criterion: promp projection")
    rust.update(criterion("promp", ["promp_projection"], quick=args.quick))
    for threads in (None, 1):
        label = "" if threads is None else "@1"
        log(f"criterion: mixture (threads {threads or 'default'})")
        for key, value in criterion("mixture", [], threads, args.quick).items():
            rust[key + label] = value
        log(f"criterion: bparhmm (threads {threads or 'default'})")
        for key, value in criterion("bparhmm", [], threads, args.quick).items():
            rust[key + label] = value

    # The peers.
    peers = {}

    def peer(name, script, extra=()):
        if name in unavailable:
            return None
        out = os.path.join(RESULTS, f"{name}.json")
        log(f"peer {name}")
        result = run([python_of(name), os.path.join(HERE, script), *extra, "--json", out], check=False)
        print(result.stdout.strip())
        if result.returncode != 0:
            notes.append(f"{name}: failed: {result.stdout.strip().splitlines()[-1]}")
            return None
        with open(out) as f:
            peers[name] = json.load(f)
        return peers[name]

    peer("movement_primitives", "movement_primitives_promp.py")
    em_ms = rust.get("mixture/em_iteration_n100000_p70_k10")
    peer("sklearn", "sklearn_gmm.py", [f"{em_ms / 1e6:.3f}"] if em_ms else [])
    peer("pyclustering", "pyclustering_gmeans.py")
    if os.path.exists(FIXTURE):
        peer("pyhsmm", "pyhsmm_hdphmm.py", [FIXTURE])
    else:
        notes.append(f"pyhsmm: not run, no fixture at {FIXTURE}")
    pyhsmm_note = os.path.join(VENVS, "pyhsmm", "pyhsmm-install.txt")
    if os.path.exists(pyhsmm_note):
        with open(pyhsmm_note) as f:
            text = f.read().strip()
        if text != "installed as it comes":
            notes.append("pyhsmm 0.1.7 does not build from PyPI as it comes: its setup.py downloads Eigen 3.2.6 "
                         f"from bitbucket.org ({text}); built from its PyPI source with deps/Eigen linked to "
                         "Debian's Eigen, against NumPy 1.23.5 and SciPy 1.10.1 (pybasicbayes needs "
                         "numpy.core.umath_tests; scipy.misc.logsumexp pointed at scipy.special's)")
    ar_note = os.path.join(VENVS, "pyhsmm", "autoregressive-install.txt")
    if os.path.exists(ar_note):
        with open(ar_note) as f:
            text = f.read().strip()
        if text != "installed":
            notes.append(f"autoregressive 0.1.1 (pyhsmm's AR observations) does not install: {text}")

    # The NumPy ProbS on the inputs of `cargo xtask scale`.
    sizes = [20, 100]
    log("exporting the scale inputs and the Rust results")
    export = run([os.path.join(ROOT, "target", "release", "xtask"), "scale", "--demonstrations",
                  ",".join(map(str, sizes)), "--export", DATA]).stdout
    print(export.strip())
    probs_fits = {}
    for n in sizes:
        for threads in (None, 1):
            log(f"Rust fit, {n} demonstrations, threads {threads or 'default'}")
            probs_fits[(n, threads)] = rust_fit(n, threads, 2 if args.quick else 3)
        if "numpy_probs" in unavailable:
            continue
        out = os.path.join(RESULTS, f"numpy_probs_n{n}.json")
        log(f"NumPy ProbS, {n} demonstrations")
        result = run([python_of("numpy_probs"), os.path.join(HERE, "numpy_probs.py"), os.path.join(DATA, f"n{n}"),
                      "--repeats", "1" if args.quick else "2", "--json", out], check=False)
        print(result.stdout.strip())
        if result.returncode == 0:
            with open(out) as f:
                peers[f"numpy_probs_n{n}"] = json.load(f)
        else:
            notes.append(f"numpy_probs at {n}: failed: {result.stdout.strip().splitlines()[-1]}")

    # The table.
    rows = []

    def row(what, peer_name, peer_seconds, ours, ours_one):
        rows.append((what, peer_name, fmt_time(peer_seconds), fmt_time(ours), fmt_time(ours_one),
                     ratio(peer_seconds, ours), ratio(peer_seconds, ours_one)))

    ns = lambda key: rust[key] * 1e-9 if key in rust else None  # noqa: E731
    mp = peers.get("movement_primitives")
    if mp:
        mp_name = f"movement_primitives {mp['version']} `ProMP.weights`"
        built = ns("promp_projection_7dof_60x10/including_operator_construction")
        cached = ns("promp_projection_7dof_60x10/operator_cached")
        row("ProMP projection, 7 DoF × 60 samples, 10 RBFs (probs: operator built in the call)", mp_name,
            mp["best_seconds"], built, built)
        row("ProMP projection, same (probs: operator cached per length, as the E-step uses it)", mp_name,
            mp["best_seconds"], cached, cached)
    sk = peers.get("sklearn")
    if sk:
        row("one EM iteration (E+M), 100 000 × 70, K 10, full covariances (scikit-learn unweighted: it has no "
            "sample weights; probs weighted)", f"scikit-learn {sk['version']}",
            sk["iteration_best_seconds"], ns("mixture/em_iteration_n100000_p70_k10"),
            ns("mixture/em_iteration_n100000_p70_k10@1"))
    pc = peers.get("pyclustering")
    if pc:
        name = f"pyclustering {pc['version']}"
        ours, ours_one = ns("mixture/gmeans_n5000_p70"), ns("mixture/gmeans_n5000_p70@1")
        row(f"G-means, 5 000 × 70 (pyclustering C++ core, no k_max: K {pc['ccore']['k'][0]})", name,
            pc["ccore"]["best_seconds"], ours, ours_one)
        row(f"G-means, same (pyclustering C++ core, k_max 10: K {pc['ccore_kmax10']['k'][0]})", name,
            pc["ccore_kmax10"]["best_seconds"], ours, ours_one)
        row(f"G-means, same (pyclustering Python, k_max 10: K {pc['python_kmax10']['k'][0]})", name,
            pc["python_kmax10"]["best_seconds"], ours, ours_one)
    ph = peers.get("pyhsmm")
    if ph:
        for order in (1, 2):
            key = f"bparhmm/sar_5x400_ar{order}_50_sweeps"
            ours = ns(key) / 50 if key in rust else None
            ours_one = ns(key + "@1") / 50 if key + "@1" in rust else None
            row(f"one Gibbs sweep, sar 5 × 400 (probs: BP-AR({order})-HMM; pyhsmm: {ph['kind']})",
                f"pyhsmm {ph['version']}", ph["sweep_seconds"], ours, ours_one)
    for n in sizes:
        ours, ours_one = probs_fits[(n, None)], probs_fits[(n, 1)]
        numpy = peers.get(f"numpy_probs_n{n}")
        row(f"ProbS fit, {n} demonstrations × 1 000 × 7, 20 cuts, K ≤ 10, iterations 0 and 1",
            "NumPy ProbS (numpy_probs.py)" + ("" if numpy is None or numpy["agree"] else ", DISAGREES"),
            numpy["seconds"] if numpy else None, ours["seconds"], ours_one["seconds"])

    print()
    print(f"Machine: {machine}; load (1, 5, 15 min) {load_start} at the start, {load()} at the end; "
          f"setup {setup_seconds:.0f} s, measurements {time.time() - measure_started:.0f} s, "
          f"total {time.time() - started:.0f} s")
    print()
    print("| what | peer | peer time | probs (default threads) | probs (1 thread) | peer / probs | peer / probs, 1 thread |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    print()
    for n in sizes:
        numpy = peers.get(f"numpy_probs_n{n}")
        ours, ours_one = probs_fits[(n, None)], probs_fits[(n, 1)]
        parts = [f"ProbS at {n}: Rust (default threads) prepare {ours['prepare']:.2f} s, E-steps {ours['e_step']:.2f} s,"
                 f" M-steps {ours['m_step']:.2f} s; Rust (1 thread) E-steps {ours_one['e_step']:.2f} s,"
                 f" M-steps {ours_one['m_step']:.2f} s"]
        if numpy:
            phases = numpy["phases"]
            parts.append(f"NumPy prepare {numpy['prepare']:.2f} s, E-steps {phases.get('e_step', 0):.2f} s,"
                         f" M-steps {phases.get('m_step', 0):.2f} s (G-means {phases.get('gmeans', 0):.2f},"
                         f" EM-GMM {phases.get('em_gmm', 0):.2f}); EM-GMM iterations "
                         + ", ".join(str(m["em_gmm_iterations"]) for m in numpy["m_steps"])
                         + f"; agreement: {'all ' + str(len(numpy['checks'])) + ' checks pass' if numpy['agree'] else 'FAILED'}")
        print("- " + "; ".join(parts))
    for note in notes:
        print(f"- {note}")


if __name__ == "__main__":
    main()
