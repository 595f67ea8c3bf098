"""A NumPy ProbS: the same algorithm as the Rust `paper` model of `cargo xtask scale`, for the
side-by-side benchmark of issue 22 (`benches/peers/run.py`).

It reads what `cargo xtask scale --demonstrations N --export DIR` wrote into `DIR/n<N>/`
(`demonstrations.csv`, `cuts.csv`, `rust.json`), runs

    Params::default().model(Paper).start(AllCuts).max_iterations(1).max_primitives(Some(K))

on it — iteration 0 (the EM-GMM baseline: every candidate cut active), then one ProbS
iteration (M-step from the E-step's weights, E-step) with the size rules of
`crates/probs/src/em/iterate.rs` — times it, and checks the result against the Rust fit's.

What is the same as the Rust code, step by step (file names under `crates/`):

* preparation (`probs/src/em/context.rs`): the per-dimension variance of all rows, the noise
  `Σ_y = 1e-3 · var`, the regularisation `1e-3 · mean var`, the likelihood weight `c = min(1,
  B / n̄)`, the cut prior's cost `(D·B/2) ln n̄` per segment (Eq. 8, `segment-graph/src/prior.rs`),
  every segment of every graph (all pairs of cut points, start-major), translation-invariant
  shapes (each segment relative to its first sample, rows `1..n` scored), and the projection
  of every segment (Eq. 1, Eq. 19) by the ridge operator `R⁻¹ Q₁ᵀ` of the QR factorisation of
  `[Φ; √ε I]` (`promp/src/projection.rs`), one batched product per segment length;
* the E-step (`probs/src/em/e_step.rs`, `probs/src/scorer.rs`, `promp/src/marginals.rs`,
  `promp/src/promp/moments.rs`): for every segment length and primitive, the per-step means
  `Φ_tᵀ μ` and covariances `C_t = Φ_tᵀ Σ Φ_t + Σ_y` from the `2B − 1` products of the basis
  (the same identity as `pair_blocks`), their Cholesky factors (Cholesky–Banachiewicz,
  vectorised over all steps and primitives at once: `np.linalg.cholesky` on millions of 7 × 7
  matrices is several times slower, see `--lapack-cholesky`), `c · Σ_t log N(s_t | Φ_tᵀ μ,
  C_t)` of every segment (the quadratic forms of all segments of one length under all
  primitives as two matrix products: `Σ_t sᵀ C⁻¹ s` and `Σ_t μᵀ C⁻¹ s`), `log p(s|Θ)` by
  log-sum-exp (Eq. 4), and per trajectory the log-space forward–backward over the cut points
  (Eqs. 11–18, `segment-graph/src/messages.rs`: `α_s`, `log Z`) and the most probable
  segmentation, vectorised over the trajectories;
* the M-step (`probs/src/em/m_step.rs`, `mixture/src/{gmeans,kmeans,anderson_darling,em}.rs`):
  G-means (Hamerly & Elkan; deterministic with the defaults: one start at the mean, the
  principal-component split, Lloyd to a shift below 1e-10, the Anderson–Darling A*² against
  1.8692, clusters of at least 4, at most K) on the projections of the current most probable
  segmentation, the nearest-centre labelling of the segments with `α > 1e-9` (or, when G-means
  keeps the current size, the current model), then the weighted EM-GMM (Eqs. 20–22) with
  full covariances, `r I` added, tolerance 1e-6 on the weighted mean log-likelihood, at most
  200 iterations, components of weight share ≤ 1e-10 dropped; every primitive is `N(μ_k, Σ_k)`
  with the noise `Σ_y`;
* the loop (`probs/src/em/iterate.rs`, `mod.rs`): a size G-means proposes is accepted only if
  it does not lower `Σ log Z` (else the M-step is redone at the current size), and an M-step
  at the current size that lowers it keeps the previous library.

So nothing is taken from the Rust run but its input: the rounds (the library sizes, the
number of EM-GMM iterations, which G-means splits happen) come out the same because the
algorithm is deterministic and the same; the script checks that they did (`K` of every
iteration, `Σ log Z`, every trajectory's `log Z`, the most probable cuts, the libraries'
weights and means, and `log p(s|Θ)` and `α_s` of every segment of the first trajectories,
each to a stated tolerance) and says so. The Rust fit does not report its EM-GMM iteration
counts, so those are printed here but not compared. What is not done the same way: sums run
in another order (round-off), the quadratic forms are expanded (`sᵀPs − 2μᵀPs + μᵀPμ`, exact
in arithmetic), and only the default settings of `cargo xtask scale` (translation-invariant,
unscaled data, per-step likelihood, no span limit, no extensions) are implemented.

Usage:  OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 \\
        python numpy_probs.py DIR/n20 [--repeats R] [--json OUT] [--lapack-cholesky]
"""
import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import sys
import time

import numpy as np
from scipy.linalg import solve_triangular
from scipy.special import log_ndtr

LN_2PI = np.log(2.0 * np.pi)
# `ALPHA_FLOOR` of `probs/src/em/m_step.rs`: segments with α at or below it are left out of
# the M-step's weighted EM-GMM.
ALPHA_FLOOR = 1e-9
# `NORMALISER_EPSILON` of `promp/src/basis.rs`.
NORMALISER_EPSILON = 1e-10
# `WeightedEm::min_component_weight` default (`mixture/src/em.rs`).
MIN_COMPONENT_WEIGHT = 1e-10
# G-means' Lloyd settings (`mixture/src/gmeans.rs` defaults).
LLOYD_TOLERANCE = 1e-10
LLOYD_MAX_ITERATIONS = 1000
# Steps of per-step marginals factorised at once in the E-step (bounds its memory).
STEP_CHUNK = 2048


class Timer:
    """Wall-clock seconds by phase."""

    def __init__(self):
        self.seconds = {}
        self.counts = {}

    def add(self, name, seconds):
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds
        self.counts[name] = self.counts.get(name, 0) + 1


# ---------------------------------------------------------------- basis and projection (Eq. 1)


def features(count, width, n):
    """`n × B` normalised Gaussian RBF features at `z_t = t/(n−1)` (`promp/src/basis.rs`)."""
    centres = np.arange(count) / (count - 1) if count > 1 else np.array([0.5])
    spacing = 1.0 / (count - 1) if count > 1 else 1.0
    sigma = width * spacing
    z = np.arange(n) / (n - 1)
    g = np.exp(-((z[:, None] - centres[None, :]) ** 2) * (0.5 / (sigma * sigma)))
    return g * (1.0 / (g.sum(axis=1, keepdims=True) + NORMALISER_EPSILON))


def projection_operator(phi, ridge):
    """`P = (ΦᵀΦ + εI)⁻¹ Φᵀ` (`B × n`) from the QR factorisation of `[Φ; √ε I]`."""
    n, count = phi.shape
    stacked = np.vstack([phi, np.sqrt(ridge) * np.eye(count)])
    q, r = np.linalg.qr(stacked)
    return solve_triangular(r, q[:n].T, lower=False)


def pair_terms(phi):
    """The `2B − 1` products `φ_{⌊m/2⌋} φ_{m−⌊m/2⌋}` of every step (`n × (2B−1)`)."""
    count = phi.shape[1]
    m = np.arange(2 * count - 1)
    return phi[:, m // 2] * phi[:, m - m // 2]


# ---------------------------------------------------------------- the prepared context


class Context:
    """Everything that does not change between iterations (`probs/src/em/context.rs`)."""

    def __init__(self, data, cuts, settings):
        self.settings = settings
        p = settings
        assert p["translation_invariant"] and not p["scale"], "only the defaults are implemented"
        assert p["p_cut"] is None and p["likelihood_weight"] is None
        self.data = data  # (T, S, D)
        trajectories, samples, dims = data.shape
        self.dims = dims
        self.count = p["basis_count"]
        flat = data.reshape(-1, dims)
        variance = flat.var(axis=0, ddof=1)
        mean_variance = variance.mean()
        floored = np.maximum(variance, 1e-12 * max(mean_variance, 1e-300))
        self.noise = p["noise"] * floored
        self.regularization = p["regularization"] * max(mean_variance, 1e-300)
        candidate_segments = sum(len(c) + 1 for c in cuts)
        mean_length = trajectories * samples / candidate_segments
        self.segment_cost = p["prior_strength"] * 0.5 * dims * self.count * np.log(max(mean_length, 1.0))
        self.weight = min(1.0, self.count / max(mean_length, 1.0))
        # CutPrior::from_cost: log p_c = −softplus(cost), log(1 − p_c) = −softplus(−cost).
        cost = self.segment_cost
        self.log_p_cut = -(cost + np.log1p(np.exp(-cost)))
        self.log_not_cut = -np.log1p(np.exp(-cost))

        # Every segment of every graph, trajectory-major, then start-major (the Rust order).
        owner, start_point, end_point, start_row, end_row = [], [], [], [], []
        self.points = []
        self.offsets = []
        for t, interior in enumerate(cuts):
            points = np.array([0, *interior, samples - 1])
            self.points.append(points)
            self.offsets.append(len(owner))
            for i in range(len(points) - 1):
                for j in range(i + 1, len(points)):
                    owner.append(t)
                    start_point.append(i)
                    end_point.append(j)
                    start_row.append(points[i])
                    end_row.append(points[j])
        self.owner = np.array(owner)
        self.start_point = np.array(start_point)
        self.end_point = np.array(end_point)
        self.start_row = np.array(start_row)
        self.end_row = np.array(end_row)
        self.lengths = self.end_row - self.start_row + 1
        self.log_priors = (self.end_point - self.start_point - 1) * self.log_not_cut + self.log_p_cut
        # Segments grouped by length, ascending.
        order = np.argsort(self.lengths, kind="stable")
        unique, first = np.unique(self.lengths[order], return_index=True)
        bounds = list(first) + [len(order)]
        self.by_length = [(int(n), order[bounds[i]:bounds[i + 1]]) for i, n in enumerate(unique)]
        # The features and pair products of every length, once per run (as the Rust feature
        # cache), stacked: the steps of length n are rows `step_offset[n] ..`.
        phis, offsets, total = [], {}, 0
        for n, _ in self.by_length:
            offsets[n] = total
            phis.append(features(self.count, p["basis_width"], n))
            total += n
        self.step_offset = offsets
        self.step_features = np.vstack(phis)
        self.step_features_t = np.ascontiguousarray(self.step_features.T)
        self.step_pairs_t = np.ascontiguousarray(pair_terms(self.step_features).T)
        # Eq. 19: the projection of every segment.
        self.projections = np.empty((len(self.owner), dims * self.count))
        for n, members in self.by_length:
            operator = projection_operator(self.step_features[offsets[n]:offsets[n] + n], p["ridge"])
            shapes = self.shapes(members, n)  # (m, D, n)
            self.projections[members] = (shapes @ operator.T).reshape(len(members), -1)
        # Packed lower-triangle indices of a D × D matrix, q(d, e) = d(d+1)/2 + e for e ≤ d.
        self.tri_d, self.tri_e = np.tril_indices(dims)
        self.diagonal = np.array([d * (d + 1) // 2 + d for d in range(dims)])

    def shapes(self, members, n):
        """The translation-invariant shapes of segments `members` (all of `n` rows), laid out
        `m × D × n`: each segment relative to its first sample."""
        windows = np.lib.stride_tricks.sliding_window_view(self.data, n, axis=1)  # (T, S−n+1, D, n)
        x = windows[self.owner[members], self.start_row[members]]
        return x - x[:, :, :1]

    def global_index(self, t, i, j):
        """The global index of segment `(i, j)` of trajectory `t` (start-major graph order)."""
        p = len(self.points[t])
        return self.offsets[t] + i * (2 * p - i - 1) // 2 + (j - i - 1)


# ---------------------------------------------------------------- primitives


class Mixture:
    """A library: the weighted EM-GMM's mixture over weights and its primitives' parts."""

    def __init__(self, weights, means, covariances, factors):
        self.weights = weights          # (K,)
        self.means = means              # (K, DB)
        self.covariances = covariances  # (K, DB, DB), r I included
        self.factors = factors          # (K, DB, DB) lower Cholesky factors

    @property
    def k(self):
        return len(self.weights)


def pair_blocks(covariances, dims, count, width):
    """`Σ_k` folded onto the `2B − 1` pair products (`promp/src/promp/moments.rs`):
    `C_t[d, e] = Σ_m ψ_m(t) · blocks[m, q(d, e)]`, returned as `(2B−1, K, D(D+1)/2)`."""
    k = covariances.shape[0]
    blocks4 = covariances.reshape(k, dims, count, dims, count)  # [k, d, b, e, c]
    tri_d, tri_e = np.tril_indices(dims)
    out = np.zeros((2 * count - 1, k, len(tri_d)))
    for b in range(count):
        for c in range(b, count):
            m = b + c
            gap = c - b
            factor = np.exp(-(gap * gap - (m % 2)) / (4.0 * width * width))
            if b == c:
                source = blocks4[:, tri_d, b, tri_e, b]
            else:
                source = blocks4[:, tri_d, b, tri_e, c] + blocks4[:, tri_d, c, tri_e, b]
            out[m] += factor * source
    return out


def packed_cholesky(c, dims, diagonal):
    """Cholesky–Banachiewicz of many symmetric `D × D` matrices at once: `c` is `(D(D+1)/2,
    ...)` (packed lower triangles, one matrix per trailing index); returns the packed factors,
    the reciprocals of their diagonals `(D, ...)` and `ln det` of every matrix."""
    q = lambda d, e: d * (d + 1) // 2 + e  # noqa: E731
    lower = np.empty_like(c)
    inverse = np.empty((dims,) + c.shape[1:])
    for i in range(dims):
        for j in range(i + 1):
            value = c[q(i, j)].copy()
            for k in range(j):
                value -= lower[q(i, k)] * lower[q(j, k)]
            if i == j:
                if not np.all(value > 0.0):
                    raise np.linalg.LinAlgError("a step covariance is not positive definite")
                root = np.sqrt(value)
                lower[q(i, i)] = root
                inverse[i] = 1.0 / root
            else:
                lower[q(i, j)] = value * inverse[j]
    log_det = 2.0 * np.log(lower[diagonal]).sum(axis=0)
    return lower, inverse, log_det


def packed_precision(lower, inverse, dims):
    """`P = C⁻¹ = L⁻ᵀ L⁻¹` of packed factors: packed lower triangle of `P`."""
    q = lambda d, e: d * (d + 1) // 2 + e  # noqa: E731
    # L⁻¹ by forward substitution, column by column.
    inv = np.empty_like(lower)
    for j in range(dims):
        inv[q(j, j)] = inverse[j]
        for i in range(j + 1, dims):
            value = lower[q(i, j)] * inv[q(j, j)]
            for k in range(j + 1, i):
                value = value + lower[q(i, k)] * inv[q(k, j)]
            inv[q(i, j)] = -value * inverse[i]
    precision = np.empty_like(lower)
    for d in range(dims):
        for e in range(d + 1):
            # P[d, e] = Σ_{i ≥ d} L⁻¹[i, d] L⁻¹[i, e].
            value = inv[q(d, d)] * inv[q(d, e)]
            for i in range(d + 1, dims):
                value = value + inv[q(i, d)] * inv[q(i, e)]
            precision[q(d, e)] = value
    return precision


def lapack_cholesky(c, dims, tri_d, tri_e):
    """As `packed_cholesky` + `packed_precision`, through `np.linalg.cholesky` / `inv` on
    stacked matrices (for comparison; slower)."""
    shape = c.shape[1:]
    full = np.zeros(shape + (dims, dims))
    full[..., tri_d, tri_e] = np.moveaxis(c, 0, -1)
    full[..., tri_e, tri_d] = np.moveaxis(c, 0, -1)
    lower = np.linalg.cholesky(full)
    log_det = 2.0 * np.log(np.diagonal(lower, axis1=-2, axis2=-1)).sum(axis=-1)
    inv = np.linalg.inv(lower)
    precision = np.einsum("...id,...ie->...de", inv, inv)
    return np.moveaxis(precision[..., tri_d, tri_e], -1, 0), log_det


# ---------------------------------------------------------------- E-step (Eqs. 4, 11–18)


def log_sum_exp(values, axis):
    top = np.max(values, axis=axis, keepdims=True)
    safe = np.where(np.isfinite(top), top, 0.0)
    out = np.log(np.sum(np.exp(values - safe), axis=axis, keepdims=True)) + safe
    return np.squeeze(out, axis=axis)


class EStep:
    def __init__(self, alpha, map_segments, best, log_score, log_z):
        self.alpha = alpha
        self.map = map_segments  # per trajectory: list of global segment indices
        self.best = best
        self.log_score = log_score
        self.log_z = log_z

    def total(self):
        return float(self.log_z.sum())


def shape_scores(context, mixture, lapack=False):
    """`c · log p(s | θ_k)` of every segment and primitive (`G × K`), by segment length."""
    dims, count = context.dims, context.count
    k = mixture.k
    width = context.settings["basis_width"]
    packed = len(context.tri_d)
    # Σ_k on the pair products, `(L·K) × (2B−1)`, so that one product gives C_t packed as
    # `(L, K, steps)`; the means Φ_tᵀ μ_k likewise as `(D, K, steps)`.
    blocks = pair_blocks(mixture.covariances, dims, count, width).transpose(2, 1, 0).reshape(packed * k, -1)
    mean_weights = mixture.means.reshape(k, dims, count).transpose(1, 0, 2).reshape(dims * k, count)
    off_diagonal = np.where(context.tri_d == context.tri_e, 1.0, 2.0)
    q = lambda d, e: d * (d + 1) // 2 + e if e <= d else e * (e + 1) // 2 + d  # noqa: E731
    iu, ju = context.tri_d, context.tri_e
    scores = np.empty((len(context.owner), k))
    c = context.weight
    lengths = context.by_length
    index = 0
    while index < len(lengths):
        # A chunk of lengths whose steps are factorised together.
        chunk = [lengths[index]]
        steps = lengths[index][0]
        index += 1
        while index < len(lengths) and steps + lengths[index][0] <= STEP_CHUNK:
            chunk.append(lengths[index])
            steps += lengths[index][0]
            index += 1
        first = context.step_offset[chunk[0][0]]
        rows = slice(first, first + steps)
        # C_t of every step and primitive, packed: (L, K, steps).
        cov = (blocks @ context.step_pairs_t[:, rows]).reshape(packed, k, steps)
        cov[context.diagonal] += context.noise[:, None, None]
        means = (mean_weights @ context.step_features_t[:, rows]).reshape(dims, k, steps)
        if lapack:
            precision, log_det = lapack_cholesky(cov, dims, context.tri_d, context.tri_e)
        else:
            lower, inverse, log_det = packed_cholesky(cov, dims, context.diagonal)
            precision = packed_precision(lower, inverse, dims)
        log_norm = -0.5 * (dims * LN_2PI + log_det)  # (K, steps)
        # h = P μ and μᵀ P μ of every step and primitive.
        h = np.zeros((dims, k, steps))
        for d in range(dims):
            for e in range(dims):
                h[d] += precision[q(d, e)] * means[e]
        mean_quadratic = (h * means).sum(axis=0)
        weighted = precision * off_diagonal[:, None, None]
        local = 0
        for n, members in chunk:
            t0, t1 = local + 1, local + n  # scored rows 1..n of this length
            local += n
            shapes = context.shapes(members, n)[:, :, 1:]  # (m, D, n−1)
            # Σ_t sᵀ P s over the packed products s_d s_e, and Σ_t (P μ)ᵀ s: two matrix
            # products over (entry, step) for all segments of this length and all primitives.
            products = shapes[:, iu] * shapes[:, ju]  # (m, L, n−1)
            quadratic = np.tensordot(weighted[:, :, t0:t1], products, axes=([0, 2], [1, 2]))
            quadratic -= 2.0 * np.tensordot(h[:, :, t0:t1], shapes, axes=([0, 2], [1, 2]))
            quadratic += mean_quadratic[:, t0:t1].sum(axis=1)[:, None]
            value = log_norm[:, t0:t1].sum(axis=1)[:, None] - 0.5 * quadratic
            scores[members] = c * value.T
    return scores


def posteriors(context, factors):
    """`α_s`, `log Z` and the most probable segmentation of every trajectory by log-space
    message passing over the cut points (`segment-graph/src/messages.rs`), vectorised over
    the trajectories with the same number of cut points."""
    total = len(context.owner)
    alpha = np.empty(total)
    log_z = np.empty(len(context.points))
    maps = [None] * len(context.points)
    groups = {}
    for t, points in enumerate(context.points):
        groups.setdefault(len(points), []).append(t)
    for p, members in groups.items():
        members = np.array(members)
        i, j = np.triu_indices(p, 1)  # start-major, the graph order
        index = np.array([context.offsets[t] for t in members])[:, None] + np.arange(len(i))[None, :]
        f = np.full((len(members), p, p), -np.inf)
        f[:, i, j] = factors[index]
        forward = np.zeros((len(members), p))
        best = np.zeros((len(members), p))
        come_from = np.zeros((len(members), p), dtype=int)
        for end in range(1, p):
            terms = forward[:, :end] + f[:, :end, end]
            forward[:, end] = log_sum_exp(terms, axis=1)
            scores = best[:, :end] + f[:, :end, end]
            come_from[:, end] = np.argmax(scores, axis=1)
            best[:, end] = scores[np.arange(len(members)), come_from[:, end]]
        backward = np.zeros((len(members), p))
        for start in range(p - 2, -1, -1):
            backward[:, start] = log_sum_exp(f[:, start, start + 1:] + backward[:, start + 1:], axis=1)
        z = forward[:, p - 1]
        # The consistency check of `posterior` (relative 1e-9 of the largest magnitude).
        scale = 1.0 + np.abs(f[:, i, j]).max(axis=1) + np.maximum(np.abs(forward).max(axis=1),
                                                                   np.abs(backward).max(axis=1))
        if not np.all(np.abs(z - backward[:, 0]) <= 1e-9 * scale):
            raise ArithmeticError("forward and backward log Z disagree")
        log_z[members] = z
        alpha[index] = np.minimum(np.exp(forward[:, i] + f[:, i, j] + backward[:, j] - z[:, None]), 1.0)
        for row, t in enumerate(members):
            segments = []
            end = p - 1
            while end > 0:
                start = come_from[row, end]
                segments.append(context.global_index(t, start, end))
                end = start
            maps[t] = segments[::-1]
    return alpha, maps, log_z


def e_step(context, mixture, timer, lapack=False):
    started = time.perf_counter()
    shape = shape_scores(context, mixture, lapack)
    per_k = np.log(mixture.weights)[None, :] + shape
    log_score = log_sum_exp(per_k, axis=1)
    best = np.argmax(per_k, axis=1)
    alpha, maps, log_z = posteriors(context, log_score + context.log_priors)
    timer.add("e_step", time.perf_counter() - started)
    return EStep(alpha, maps, best, log_score, log_z)


# ---------------------------------------------------------------- G-means (Hamerly & Elkan)


def assign(points, centers):
    """Nearest centre of every point (first of equal ones) and the squared distances."""
    distances = ((points[:, None, :] - centers[None, :, :]) ** 2).sum(axis=2)
    labels = np.argmin(distances, axis=1)
    return labels, distances[np.arange(len(points)), labels]


def lloyd(points, weights, centers):
    """Weighted Lloyd iterations until the largest centre shift is below the tolerance
    (`mixture/src/kmeans.rs`): centres, labels, inertia."""
    centers = centers.copy()
    k = len(centers)
    for _ in range(LLOYD_MAX_ITERATIONS):
        labels, _ = assign(points, centers)
        onehot = (labels[:, None] == np.arange(k)[None, :]) * weights[:, None]
        totals = onehot.sum(axis=0)
        sums = onehot.T @ points
        keep = totals > 0.0
        updated = centers.copy()
        updated[keep] = sums[keep] / totals[keep, None]
        shift = np.max(np.abs(updated - centers)) if keep.any() else 0.0
        centers = updated
        if shift < LLOYD_TOLERANCE:
            break
    labels, distances = assign(points, centers)
    return centers, labels, float((weights * distances).sum())


def anderson_darling_star(sample):
    """A*² of the Anderson–Darling test with estimated mean and variance (Stephens' factor),
    `None` for a degenerate sample (`mixture/src/anderson_darling.rs`)."""
    n = len(sample)
    if n < 2:
        return None
    mean = sample.mean()
    std = np.sqrt(((sample - mean) ** 2).sum() / (n - 1))
    if not (std > 0.0 and np.isfinite(std)):
        return None
    z = (np.sort(sample) - mean) / std
    i = np.arange(n)
    total = ((2.0 * i + 1.0) / n * (log_ndtr(z) + log_ndtr(-z[::-1]))).sum()
    a2 = -n - total
    return a2 * (1.0 + 4.0 / n - 25.0 / (n * n))


def split_test(cluster, weights):
    """The principal-component 2-means split of a cluster and A*² of its projections."""
    v1 = weights.sum()
    v2 = (weights * weights).sum()
    denominator = v1 - v2 / v1
    if not denominator > 0.0:
        return None
    center = (weights[:, None] * cluster).sum(axis=0) / v1
    centred = cluster - center
    covariance = (centred * weights[:, None]).T @ centred / denominator
    values, vectors = np.linalg.eigh(covariance)
    lam = values[-1]
    if not (np.isfinite(lam) and lam > 0.0):
        return None
    vector = vectors[:, -1]
    sign = -1.0 if vector[np.argmax(np.abs(vector))] < 0.0 else 1.0
    offset = np.sqrt(2.0 * lam / np.pi)
    initial = np.vstack([center + sign * offset * vector, center - sign * offset * vector])
    children, labels, _ = lloyd(cluster, weights, initial)
    first_weight = weights[labels == 0].sum()
    if first_weight <= 0.0 or first_weight >= v1:
        return None
    direction = children[0] - children[1]
    norm = (direction * direction).sum()
    if not (np.isfinite(norm) and norm > 0.0):
        return None
    statistic = anderson_darling_star(cluster @ direction / norm)
    if statistic is None:
        return None
    return statistic, children


def gmeans(points, critical_value, min_cluster_size, max_k):
    """G-means from one centre (`mixture/src/gmeans.rs`, unweighted): the centres."""
    n, dim = points.shape
    weights = np.ones(n)
    max_k = min(max_k if max_k is not None else n, n)
    min_size = max(min_cluster_size, 2)
    centers = points.mean(axis=0, keepdims=True)
    while True:
        centers, labels, _ = lloyd(points, weights, centers)
        k = len(centers)
        following = []
        count = 0
        for j in range(k):
            members = np.flatnonzero(labels == j)
            remaining = k - j - 1
            test = None
            if len(members) >= min_size and count + 2 + remaining <= max_k:
                test = split_test(points[members], weights[members])
            if test is not None and test[0] > critical_value:
                following.extend(test[1])
                count += 2
            else:
                following.append(centers[j])
                count += 1
        if count == k:
            return centers
        centers = np.array(following)


# ---------------------------------------------------------------- weighted EM-GMM (Eqs. 20–22)


def gmm_m_step(points, joint, total, regularization):
    """Weights, means, covariances and factors from weighted responsibilities `α β` (n × K);
    components of weight share ≤ 1e-10 are dropped (their columns are not returned)."""
    nk = joint.sum(axis=0)
    kept = np.flatnonzero(~(np.isnan(nk) | (nk <= MIN_COMPONENT_WEIGHT * total)))
    dim = points.shape[1]
    means = (joint[:, kept].T @ points) / nk[kept, None]
    covariances = np.empty((len(kept), dim, dim))
    for slot, k in enumerate(kept):
        centred = points - means[slot]
        covariances[slot] = (centred * joint[:, k:k + 1]).T @ centred / nk[k]
        covariances[slot] += regularization * np.eye(dim)
    factors = np.linalg.cholesky(covariances)
    return Mixture(nk[kept] / nk[kept].sum(), means, covariances, factors), kept


def gmm_e_step(mixture, points, weights):
    """Weighted responsibilities `α β` (n × K) and the weighted mean log-likelihood."""
    dim = points.shape[1]
    joint = np.empty((len(points), mixture.k))
    for k in range(mixture.k):
        factor = mixture.factors[k]
        z = solve_triangular(factor, (points - mixture.means[k]).T, lower=True, check_finite=False)
        constant = np.log(mixture.weights[k]) - np.log(np.diagonal(factor)).sum() - 0.5 * dim * LN_2PI
        joint[:, k] = constant - 0.5 * (z * z).sum(axis=0)
    norm = log_sum_exp(joint, axis=1)
    log_likelihood = (weights * norm).sum() / weights.sum()
    return weights[:, None] * np.exp(joint - norm[:, None]), log_likelihood


def weighted_em(points, weights, init, settings, regularization):
    """`WeightedEm::fit` (`mixture/src/em.rs`): `init` is `("labels", labels)` or
    `("model", mixture)`. Returns the mixture, the number of components dropped and the
    number of E+M iterations."""
    keep = weights > 0.0
    points, weights = points[keep], weights[keep]
    total = weights.sum()
    dropped = 0
    if init[0] == "labels":
        labels = init[1][keep]
        k = int(init[1].max()) + 1
        joint = np.zeros((len(points), k))
        joint[np.arange(len(points)), labels] = weights
        model, kept = gmm_m_step(points, joint, total, regularization)
        dropped += k - len(kept)
    else:
        model = init[1]
    previous = -np.inf
    iterations = 0
    while iterations < settings["em_max_iterations"]:
        iterations += 1
        joint, log_likelihood = gmm_e_step(model, points, weights)
        k = model.k
        model, kept = gmm_m_step(points, joint, total, regularization)
        dropped += k - len(kept)
        if abs(log_likelihood - previous) < settings["em_tolerance"]:
            break
        previous = log_likelihood
    gmm_e_step(model, points, weights)  # the fit's final log-likelihood, as the Rust fit computes it
    return model, dropped, iterations


# ---------------------------------------------------------------- M-step and the loop


def m_step(context, alpha, maps, current, keep_size, timer, log):
    """The M-step of `probs/src/em/m_step.rs`: (mixture, proposed size, dropped)."""
    started = time.perf_counter()
    settings = context.settings
    map_rows = np.array([g for segments in maps for g in segments])
    active = np.flatnonzero(alpha > ALPHA_FLOOR)
    points = context.projections[active]
    weights = alpha[active]
    if current is not None and keep_size:
        init, proposed = ("model", current), current.k
    else:
        g_started = time.perf_counter()
        centers = gmeans(context.projections[map_rows], settings["critical_value"],
                         settings["min_cluster_size"], settings["max_primitives"])
        timer.add("gmeans", time.perf_counter() - g_started)
        proposed = len(centers)
        if current is not None and current.k == proposed:
            init = ("model", current)
        else:
            labels, _ = assign(points, centers)
            init = ("labels", labels)
    e_started = time.perf_counter()
    mixture, dropped, iterations = weighted_em(points, weights, init, settings, context.regularization)
    timer.add("em_gmm", time.perf_counter() - e_started)
    log.append({"gmeans_k": proposed, "em_gmm_iterations": iterations, "dropped": dropped,
                "active_segments": int(len(active)), "init": init[0]})
    timer.add("m_step", time.perf_counter() - started)
    return mixture, proposed, dropped


def fit(context, timer, lapack=False):
    """Iteration 0 (the EM-GMM baseline) and `max_iterations` ProbS iterations."""
    started = time.perf_counter()
    settings = context.settings
    log = []
    all_cuts = [[context.global_index(t, i, i + 1) for i in range(len(points) - 1)]
                for t, points in enumerate(context.points)]
    alpha0 = np.zeros(len(context.owner))
    alpha0[[g for segments in all_cuts for g in segments]] = 1.0
    mixture, _, _ = m_step(context, alpha0, all_cuts, None, False, timer, log)
    e = e_step(context, mixture, timer, lapack)
    history = [{"iteration": 0, "log_likelihood": e.total(), "primitives": mixture.k,
                "active_cuts": sum(len(s) - 1 for s in e.map), "seconds": time.perf_counter() - started}]
    baseline = (mixture, e)
    for _ in range(settings["max_iterations"]):
        iteration_started = time.perf_counter()
        previous = e.total()
        noise = 1e-9 * max(abs(previous), 1.0)
        current = mixture.k
        next_mixture, proposed, _ = m_step(context, e.alpha, e.map, mixture, False, timer, log)
        next_e = e_step(context, next_mixture, timer, lapack)
        accepted = False
        events = []
        if proposed != current:
            if next_e.total() - previous >= -noise:
                accepted = True
                events.append(f"size {current} -> {next_mixture.k} (proposed {proposed})")
            else:
                events.append(f"proposal {proposed} rejected")
                next_mixture, _, _ = m_step(context, e.alpha, e.map, mixture, True, timer, log)
                next_e = e_step(context, next_mixture, timer, lapack)
        same_size = next_mixture.k == current
        if not accepted and same_size and next_e.total() < previous - noise:
            events.append("stopped")
            history.append({"iteration": len(history), "log_likelihood": e.total(), "primitives": mixture.k,
                            "active_cuts": sum(len(s) - 1 for s in e.map),
                            "seconds": time.perf_counter() - iteration_started, "events": events})
            break
        stable = same_size and next_e.map == e.map
        small = abs(next_e.total() - previous) <= settings["tolerance"] * max(abs(previous), 1.0)
        mixture, e = next_mixture, next_e
        history.append({"iteration": len(history), "log_likelihood": e.total(), "primitives": mixture.k,
                        "active_cuts": sum(len(s) - 1 for s in e.map),
                        "seconds": time.perf_counter() - iteration_started, "events": events})
        if stable and small:
            break
    timer.add("fit", time.perf_counter() - started)
    return mixture, e, baseline, history, log


# ---------------------------------------------------------------- the check against Rust


def map_cuts(context, e):
    return [[int(context.start_row[g]) for g in segments[1:]] for segments in e.map]


def compare(context, rust, mixture, e, baseline, history):
    """Every quantity the Rust fit exported against this fit's, with its tolerance."""
    checks = []

    def check(name, ok, detail):
        checks.append({"check": name, "ok": bool(ok), "detail": detail})

    def relative(a, b):
        return abs(a - b) / max(abs(b), 1.0)

    rust_history = rust["history"]
    check("iterations", len(history) == len(rust_history), f"{len(history)} vs Rust {len(rust_history)}")
    for ours, theirs in zip(history, rust_history):
        it = ours["iteration"]
        check(f"K at iteration {it}", ours["primitives"] == theirs["primitives"],
              f"{ours['primitives']} vs Rust {theirs['primitives']}")
        r = relative(ours["log_likelihood"], theirs["log_likelihood"])
        check(f"Σ log Z at iteration {it} (rel. 1e-8)", r <= 1e-8,
              f"{ours['log_likelihood']:.12e} vs Rust {theirs['log_likelihood']:.12e} (rel. {r:.1e})")
    for name, (ours_mixture, ours_e), theirs in (("baseline", baseline, rust["baseline"]),
                                                 ("final", (mixture, e), rust["final"])):
        z = np.array(theirs["log_z"])
        diff = np.max(np.abs(ours_e.log_z - z) / np.maximum(np.abs(z), 1.0))
        check(f"{name}: log Z of every trajectory (rel. 1e-8)", diff <= 1e-8, f"max rel. diff {diff:.1e}")
        if ours_mixture.k == len(theirs["weights"]):
            w = np.abs(ours_mixture.weights - np.array(theirs["weights"])).max()
            m = np.abs(ours_mixture.means - np.array(theirs["means"])).max()
            scale = np.abs(np.array(theirs["means"])).max()
            check(f"{name}: library weights (abs. 1e-8) and means (rel. 1e-7)", w <= 1e-8 and m <= 1e-7 * scale,
                  f"max |Δλ| {w:.1e}, max |Δμ| {m:.1e} (|μ| ≤ {scale:.2g})")
    ours_cuts = map_cuts(context, e)
    same = sum(a == b for a, b in zip(ours_cuts, rust["final"]["map_cuts"]))
    check("final most probable cuts (exact)", same == len(ours_cuts), f"{same} of {len(ours_cuts)} trajectories identical")
    ours_labels = [[int(e.best[g]) for g in segments] for segments in e.map]
    same = sum(a == b for a, b in zip(ours_labels, rust["final"]["map_primitives"]))
    check("final primitive of every most probable segment (exact)", same == len(ours_labels),
          f"{same} of {len(ours_labels)} trajectories identical")
    worst_p = worst_alpha = 0.0
    segments = 0
    for item in rust["checked_segments"]:
        t = item["trajectory"]
        index = context.offsets[t] + np.arange(len(item["log_p"]))
        rows = np.array(item["rows"])
        assert np.all(rows[:, 0] == context.start_row[index]) and np.all(rows[:, 1] == context.end_row[index])
        log_p = np.array(item["log_p"])
        worst_p = max(worst_p, np.max(np.abs(e.log_score[index] - log_p) / np.maximum(np.abs(log_p), 1.0)))
        worst_alpha = max(worst_alpha, np.max(np.abs(e.alpha[index] - np.array(item["alpha"]))))
        segments += len(index)
    check(f"log p(s|Θ) of all {segments} segments of the first {len(rust['checked_segments'])} trajectories (rel. 1e-8)",
          worst_p <= 1e-8, f"max rel. diff {worst_p:.1e}")
    check("α_s of the same segments (abs. 1e-6)", worst_alpha <= 1e-6, f"max |Δα| {worst_alpha:.1e}")
    return checks


def load(directory):
    with open(os.path.join(directory, "rust.json")) as f:
        rust = json.load(f)
    n, samples, dims = rust["demonstrations"], rust["samples"], rust["dims"]
    data = np.loadtxt(os.path.join(directory, "demonstrations.csv"), delimiter=",", skiprows=1)
    data = data.reshape(n, samples, dims)
    with open(os.path.join(directory, "cuts.csv")) as f:
        cuts = [[int(v) for v in line.split(",") if v] for line in f.read().splitlines()]
    assert len(cuts) == n
    return data, cuts, rust


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("directory", help="a DIR/n<N> folder of `cargo xtask scale --export DIR`")
    parser.add_argument("--repeats", type=int, default=1, help="timed fits (the best is reported)")
    parser.add_argument("--json", help="write the measurements and checks here")
    parser.add_argument("--lapack-cholesky", action="store_true",
                        help="factorise the step covariances with np.linalg.cholesky/inv instead")
    args = parser.parse_args()
    data, cuts, rust = load(args.directory)
    settings = rust["params"]
    assert rust["model"] == "paper"
    best = None
    for _ in range(args.repeats):
        timer = Timer()
        started = time.perf_counter()
        context = Context(data, cuts, settings)
        prepare = time.perf_counter() - started
        mixture, e, baseline, history, log = fit(context, timer, args.lapack_cholesky)
        seconds = time.perf_counter() - started
        if best is None or seconds < best["seconds"]:
            best = {"seconds": seconds, "prepare": prepare, "timer": timer, "history": history, "log": log,
                    "result": (mixture, e, baseline)}
    mixture, e, baseline = best["result"]
    history = best["history"]
    timer = best["timer"]
    checks = compare(context, rust, mixture, e, baseline, history)
    import scipy
    print(f"numpy {np.__version__}, scipy {scipy.__version__}, Python {sys.version.split()[0]}; "
          f"{rust['demonstrations']} demonstrations × {rust['samples']} samples × {rust['dims']} DoF, "
          f"{len(context.owner)} segments, {len(context.by_length)} distinct lengths"
          + (", step covariances by np.linalg.cholesky" if args.lapack_cholesky else ""))
    print(f"  fit {best['seconds']:.2f} s (best of {args.repeats}): prepare {best['prepare']:.2f}, "
          f"iteration 0 {history[0]['seconds']:.2f}, iteration 1 {history[1]['seconds'] if len(history) > 1 else float('nan'):.2f}; "
          f"E-steps {timer.seconds.get('e_step', 0):.2f} s in {timer.counts.get('e_step', 0)}, "
          f"M-steps {timer.seconds.get('m_step', 0):.2f} s in {timer.counts.get('m_step', 0)} "
          f"(G-means {timer.seconds.get('gmeans', 0):.2f}, EM-GMM {timer.seconds.get('em_gmm', 0):.2f})")
    for entry in best["log"]:
        print(f"  M-step: G-means K {entry['gmeans_k']}, EM-GMM from {entry['init']} on {entry['active_segments']} segments, "
              f"{entry['em_gmm_iterations']} iterations, {entry['dropped']} dropped")
    ok = all(c["ok"] for c in checks)
    print(f"  agreement with the Rust fit: {'all checks pass' if ok else 'SOME CHECKS FAIL'}")
    for c in checks:
        print(f"    [{'ok' if c['ok'] else 'FAIL'}] {c['check']}: {c['detail']}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"seconds": best["seconds"], "prepare": best["prepare"], "phases": timer.seconds,
                       "counts": timer.counts, "history": history, "m_steps": best["log"], "checks": checks,
                       "agree": ok, "numpy": np.__version__, "scipy": scipy.__version__}, f, indent=1)


if __name__ == "__main__":
    main()
