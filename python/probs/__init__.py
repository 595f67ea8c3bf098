"""Movement primitive libraries by Probabilistic Segmentation (ProbS).

Lioutikov, Neumann, Maeda, Peters, "Learning Movement Primitive Libraries through
Probabilistic Segmentation" (Algorithm 1), with the semi-Markov model of the probs
project (``docs/conventions.md``). A heuristic over-segments every demonstration; EM then
prunes the false cuts while it learns a library of Probabilistic Movement Primitives
(ProMPs), each a Gaussian over basis weights ``w ~ N(mu_k, Sigma_k)`` (Eq. 2) whose
trajectory at phase ``z`` is ``y(z) ~ N(Phi(z)^T mu_k, Phi(z)^T Sigma_k Phi(z) + Sigma_y)``.

Example::

    import numpy as np, probs
    model = probs.ProbS(heuristic="curvature", seed=0)
    model.fit(demos)                 # list of (n_i, D) float arrays
    segs = model.predict(new)        # list of (m_i, 3) int arrays: start, end, primitive
    lib = model.library_
    lib.save("lib.json"); lib = probs.Library.load("lib.json")
    p = lib.recognize(stream)        # (n, K), forward messages only

Errors are ``ValueError`` with the one-line messages of the Rust library and the ``probs``
command-line tool.
"""

from __future__ import annotations

import json

import numpy as np

from ._probs import DEFAULT_HEURISTICS, Library, Primitive, default_params_json
from ._probs import default_heuristics as _default_heuristics
from ._probs import fit as _fit

__all__ = ["ProbS", "Library", "Primitive", "DEFAULT_HEURISTICS"]

_DEFAULTS = json.loads(default_params_json())


def _settings(params):
    """The nested settings JSON of ``probseg::Params`` from flat keyword arguments.

    A keyword is a top-level setting (``seed``, ``model``, ``threads``), a group given as a
    dict (``prior={"strength": 2}``), or a field name that belongs to exactly one group
    (``strength=2`` sets ``prior.strength``; ``max_iterations=10`` sets
    ``em.max_iterations``). Unknown or ambiguous names are a ``ValueError``.
    """
    settings = {}
    for key, value in params.items():
        if key in _DEFAULTS and isinstance(_DEFAULTS[key], dict):
            if not isinstance(value, dict):
                raise ValueError(f"setting {key}: a group, give it as a dict of its fields")
            settings.setdefault(key, {}).update(value)
        elif key in _DEFAULTS:
            settings[key] = value
        else:
            groups = [g for g, v in _DEFAULTS.items() if isinstance(v, dict) and key in v]
            if not groups:
                raise ValueError(f"unknown setting `{key}`")
            if len(groups) > 1:
                raise ValueError(
                    f"setting `{key}` is in groups {', '.join(groups)}: give it as "
                    f"{groups[0]}={{'{key}': ...}}"
                )
            settings.setdefault(groups[0], {})[key] = value
    return settings


def _float_arrays(demos, what="demos"):
    if isinstance(demos, np.ndarray):
        raise ValueError(f"{what}: a list of (n_i, D) arrays, not one array")
    out = []
    for i, d in enumerate(demos):
        a = np.ascontiguousarray(d, dtype=np.float64)
        if a.ndim != 2:
            raise ValueError(f"{what}[{i}]: shape {a.shape}, expected (n, D)")
        out.append(a)
    return out


def _segment_arrays(initial, count):
    if initial is None:
        return None
    if isinstance(initial, np.ndarray):
        raise ValueError("initial: a list of (m_i, 3) arrays, not one array")
    out = []
    for i, s in enumerate(initial):
        raw = np.asarray(s)
        if raw.dtype.kind not in "iu" and not (
            raw.dtype.kind == "f" and np.all(np.isfinite(raw)) and np.all(raw == np.round(raw))
        ):
            raise ValueError(f"initial[{i}]: the rows must be integers, got {raw.dtype}")
        a = np.ascontiguousarray(raw, dtype=np.int64)
        if a.ndim != 2 or a.shape[1] != 3:
            raise ValueError(
                f"initial[{i}]: shape {a.shape}, expected (m, 3): start, end, primitive"
            )
        out.append(a)
    if len(out) != count:
        raise ValueError(f"initial: {len(out)} segmentations for {count} demonstrations")
    return out


def _cut_lists(cuts):
    if cuts is None:
        return None
    return [[int(c) for c in np.asarray(cut).ravel()] for cut in cuts]


class ProbS:
    """The ProbS estimator (Algorithm 1), scikit-learn style.

    Parameters
    ----------
    heuristic : str or list of str, optional
        Over-segmentation heuristics ``NAME[:key=value,...]`` (``zero-velocity``,
        ``curvature``, ``velocity-extrema``, ``low-velocity``); the union of their cuts are
        the candidates. Default ``curvature`` and ``low-velocity`` (``DEFAULT_HEURISTICS``;
        ``low-velocity`` alone for 1-D data) when ``fit`` gets no ``cuts``.
    verbose : bool
        Print one line per EM iteration to standard error.
    **params
        Any field of ``probseg::Params`` (see ``_settings``): e.g. ``seed=0``,
        ``model="semi-markov"``, ``strength=1`` (the cut prior: each segment costs
        ``kappa (D B / 2) ln n_bar`` nats, the log-odds of Eq. 8), ``count=8`` (basis
        functions), ``start="best"``, ``max_iterations=30``.

    Attributes
    ----------
    library_ : Library
        The learned library, after ``fit``.
    segmentations_ : list of ndarray
        The most probable labelled segmentation of each training demonstration,
        ``(m_i, 3)`` arrays ``start, end (inclusive), primitive``.
    objective_ : float
        The objective the fit maximised, which ranks libraries and segmentations (for the
        semi-Markov model the integrated completed likelihood minus the library's cost;
        with ``initial`` and ``max_iterations=0``, that of the library learned from it), as
        ``report.json``'s ``objective``.
    """

    def __init__(self, heuristic=None, verbose=False, **params):
        if isinstance(heuristic, str):
            heuristic = [heuristic]
        self.heuristic = None if heuristic is None else list(heuristic)
        self.verbose = bool(verbose)
        self.params = dict(params)
        self._settings = json.dumps(_settings(self.params))

    def get_params(self, deep=True):
        """The constructor's arguments (scikit-learn convention)."""
        return {"heuristic": self.heuristic, "verbose": self.verbose, **self.params}

    def fit(self, demos, cuts=None, dt=1.0, initial=None):
        """Learn a library and segment ``demos``.

        The E-step weighs every possible segment by exact message passing over all
        segmentations (Eqs. 11-18; semi-Markov: over segmentations and labellings, each
        scored ``sum_i [c log p(s_i | theta_k_i) + log p(d_i | k_i)] + log A``); the M-step
        refits the ProMPs from the posterior (Eqs. 20-22). The GIL is released meanwhile.

        Parameters
        ----------
        demos : list of (n_i, D) float arrays
        cuts : list of int arrays, optional
            Candidate cuts (rows strictly inside each demonstration), added to the
            heuristic's.
        dt : float
            Sampling interval (the heuristics' derivatives use it).
        initial : list of (m_i, 3) int arrays, optional
            A labelled segmentation to start from instead of the default starts (no
            restarts; semi-Markov model only): per demonstration the rows ``start, end
            (inclusive), primitive`` tiling it, as ``segmentations_`` and ``predict`` give
            them (a ground truth, or an edited result): each segment starts at the row where
            the one before ends. The primitives are non-negative integers naming the
            classes, renumbered ``0, 1, ...`` in increasing order; the cuts are added to the
            candidates. With ``max_iterations=0`` the result is the library learned from
            this segmentation and that library's own most probable segmentations.

        Returns
        -------
        self
        """
        arrays = _float_arrays(demos)
        start = _segment_arrays(initial, len(arrays))
        heuristics = self.heuristic
        if heuristics is None:
            dims = arrays[0].shape[1] if arrays else 2
            heuristics = [] if cuts is not None else _default_heuristics(dims)
        library, segmentations, objective = _fit(
            arrays,
            _cut_lists(cuts),
            self._settings,
            heuristics,
            float(dt),
            self.verbose,
            start,
        )
        self.library_ = library
        self.segmentations_ = segmentations
        self.objective_ = objective
        return self

    def predict(self, demos, cuts=None):
        """The most probable labelled segmentation of each demonstration under the learned
        library (semi-Markov Viterbi), candidate cuts from the library's heuristics or
        ``cuts``: a list of ``(m_i, 3)`` int arrays ``start, end (inclusive), primitive``.
        """
        return self._library().predict(_float_arrays(demos), _cut_lists(cuts))

    def fit_predict(self, demos, cuts=None, dt=1.0, initial=None):
        """``fit`` and return ``segmentations_``."""
        return self.fit(demos, cuts=cuts, dt=dt, initial=initial).segmentations_

    def _library(self):
        library = getattr(self, "library_", None)
        if library is None:
            raise ValueError("ProbS: not fitted; call fit first")
        return library
