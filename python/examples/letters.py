"""Learn a library of letter strokes from real handwriting with probs, no Jupyter needed.

Builds three-letter words over a, u, y from the UCI Character Trajectories letters in
``../shared/datasets`` (or ``$PROBS_DATASETS``), each word one continuous pen path, fits
ProbS on half of them, segments the other half with the learned library, scores both
against the true letter boundaries, recognises one word online, and plots the primitives
with matplotlib if it is installed. Exits 0 with a message when the data are not there.

    python python/examples/letters.py [--out DIR]
"""

import argparse
import csv
import itertools
import os
import sys
import time
from pathlib import Path

import numpy as np

import probs


def data_dir():
    env = os.environ.get("PROBS_DATASETS")
    if env and Path(env).is_dir():
        return Path(env)
    here = Path(__file__).resolve().parents[2]  # the repository
    path = here.parent / "shared" / "datasets"
    return path if path.is_dir() else None


def letters(folder, wanted="auy"):
    """Pen positions (cumulative sums of dx, dy) of the training letters, by class."""
    out = {c: [] for c in wanted}
    with open(folder / "manifest.csv") as f:
        for row in csv.DictReader(f):
            if row["split"] == "train" and row["label"] in out:
                v = np.loadtxt(folder / row["file"], delimiter=",", skiprows=1, usecols=(1, 2))
                out[row["label"]].append(np.cumsum(v, axis=0))
    return out


def words(by_letter, seed=0):
    """The 27 words aaa ... yyy, each letter drawn at random and translated to continue the
    previous one (a step of their mean velocity); true cuts at each letter's first row."""
    rng = np.random.default_rng(seed)
    demos, cuts, names = [], [], []
    for word in itertools.product("auy", repeat=3):
        parts, boundaries, length = [], [], 0
        for c in word:
            letter = by_letter[c][rng.integers(len(by_letter[c]))]
            if parts:
                end, velocity = parts[-1][-1], parts[-1][-1] - parts[-1][-2]
                start_velocity = letter[1] - letter[0]
                letter = letter - letter[0] + end + 0.5 * (velocity + start_velocity)
                boundaries.append(length)
            parts.append(letter)
            length += len(letter)
        demos.append(np.concatenate(parts))
        cuts.append(boundaries)
        names.append("".join(word))
    return demos, cuts, names


def f1(truth, found, tolerance=3):
    tp = sum(any(abs(t - f) <= tolerance for f in cut) for tr, cut in zip(truth, found) for t in tr)
    n_found = sum(len(c) for c in found)
    n_true = sum(len(t) for t in truth)
    p, r = tp / max(n_found, 1), tp / max(n_true, 1)
    return 0.0 if p + r == 0 else 2 * p * r / (p + r)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="letters-out", help="where figures and the library go")
    args = parser.parse_args()
    root = data_dir()
    if root is None or not (root / "character_trajectories" / "manifest.csv").exists():
        print("letters.py: no ../shared/datasets/character_trajectories here; skipping")
        return 0
    demos, truth, names = words(letters(root / "character_trajectories"))
    train, test = slice(0, None, 2), slice(1, None, 2)
    model = probs.ProbS(heuristic="curvature", seed=0)
    started = time.perf_counter()
    model.fit(demos[train], dt=0.005)
    seconds = time.perf_counter() - started
    lib = model.library_
    fit_cuts = [list(s[1:, 0]) for s in model.segmentations_]
    predicted = model.predict(demos[test])
    test_cuts = [list(s[1:, 0]) for s in predicted]
    print(f"{len(lib)} primitives from {len(demos[train])} words in {seconds:.1f} s")
    print(f"boundary F1 (±3 rows): fit {f1(truth[train], fit_cuts):.3f}, "
          f"held out {f1(truth[test], test_cuts):.3f}")
    p = lib.recognize(demos[1])
    print(f"online, word {names[1]}: running primitive per 20 samples",
          p.argmax(axis=1)[::20].tolist())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    lib.save(out / "library.json")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no figure")
        return 0
    fig, axes = plt.subplots(1, len(lib), figsize=(3 * len(lib), 3), squeeze=False)
    for k, ax in enumerate(axes[0]):
        mean = lib.primitive(k).mean_trajectory(100)
        std = np.sqrt(lib.primitive(k).var_trajectory(100))
        ax.plot(mean[:, 0], mean[:, 1], color=f"C{k}")
        ax.fill_between(mean[:, 0], mean[:, 1] - 2 * std[:, 1], mean[:, 1] + 2 * std[:, 1],
                        color=f"C{k}", alpha=0.2)
        ax.set_title(f"primitive {k}")
        ax.set_aspect("equal", adjustable="datalim")
    fig.tight_layout()
    fig.savefig(out / "primitives.png", dpi=100)
    print(f"figure: {out / 'primitives.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
