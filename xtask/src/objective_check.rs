//! `cargo xtask objective-check` (issue 18): does a candidate objective rank a task's true
//! segmentation above the per-step model's answer and above the truth's own perturbations (a
//! class split in two or merged with another, two consecutive classes joined, a class divided
//! in time)? Each labelled segmentation is scored with its own parameters (fitted, or for the
//! coarse weights integrated out), so the table compares models of the data, not searches.
//! Findings: `docs/experiments.md`, "An objective check of a weight-space model".
//!
//! The candidate model (beyond the paper), per segment of `m` scored rows and output dimension
//! `d`, with translation-invariant shapes `s_d`:
//!
//! `s_d = Φ w_d + V (M η_d (1 + β_d z) + u_d) + e_d`
//!
//! - `Φ` is the primitives' basis (`B` functions), `w ~ N(μ_k, Σ_k)` over every dimension;
//! - `V` is an orthonormal basis of the part of a finer basis `F` (`B_f` functions) orthogonal
//!   to `Φ`, `M = VᵀF`: the primitive's mean shape `η_d` on the fine basis, varied in amplitude
//!   by `z ~ N(0, 1)` shared by every dimension (loading `β_d`), plus a smooth misfit `u_d ~
//!   N(0, m a_d² I)` of the primitive's own per-sample variance `a_d²`;
//! - `e_d ~ N(0, σ_d² I)` white noise, one `σ_d²` for every primitive.
//!
//! `Φ`, `V` and the rest of the segment's space are orthogonal, so the density factors exactly
//! (checked against the dense `mD × mD` Gaussian in the tests):
//!
//! `log p(s | k) = log N(ŵ | μ_k, Σ_k + σ²⊗G⁻¹) − (D/2) ln |G|`
//! `  + log N(Vᵀs | M η, diag_d(m a_d² + σ_d²) + (β ⊙ Mη)(β ⊙ Mη)ᵀ)`
//! `  + Σ_d [−((m − B − r)/2) ln 2πσ_d² − RSS_d / 2σ_d²]`
//!
//! with `G = ΦᵀΦ`, `ŵ` the least-squares weights, `r` the rank of `V` and `RSS_d` what neither
//! basis represents. What is scored in place of the first term is the coarse weights' evidence
//! with `μ_k, Σ_k` integrated out under a normal–inverse-Wishart prior centred on the pooled
//! within-class covariance (so a class of three segments cannot fit itself). It treats `ŵ` as
//! drawn from `N(μ_k, Σ_k)` with its projection noise folded into `Σ_k`, an approximation for
//! segments of different lengths; the mean projection noise added to the pooled scatter keeps
//! the prior definite when there are fewer segments than weights. The fine part, durations
//! (log-normal, in samples) and transitions are at maximum likelihood, with `½ ln N` per
//! parameter (`N` segments). Segments with fewer scored rows than `B` are not scored (their
//! `ŵ` is not determined).

use crate::tasks;
use datasets::Task;
use eval::bparhmm::ln_multivariate_gamma;
use promp::linalg::{cholesky_in_place, half_log_det, solve_lower, solve_lower_transpose};
use promp::{Basis, RbfBasis};
use std::collections::HashMap;
use std::f64::consts::PI;
use std::path::PathBuf;

/// Functions of the finer basis `F`.
const FINE_COUNT: usize = 24;
/// Width of `F`'s functions relative to their spacing (0.5 leaves a smooth remainder on fast
/// swings, which every cut then pays to remove).
const FINE_WIDTH: f64 = 1.0;

/// One segment of a labelled segmentation: trajectory, rows `start ..= end`, label.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct Seg {
    traj: usize,
    start: usize,
    end: usize,
    label: usize,
}

/// What the model needs of one segment, whatever its label.
struct Stats {
    m: usize,
    /// Least-squares weights `ŵ`, `D·B`, dimension-major.
    w: Vec<f64>,
    /// `G⁻¹`, `B × B`.
    g_inv: Vec<f64>,
    /// `ln |G|`.
    log_det_g: f64,
    /// `‖Vᵀ s_d‖²` per dimension.
    fine_energy: Vec<f64>,
    /// `MᵀM = FᵀV VᵀF` (`B_f × B_f`).
    fine_gram: Vec<f64>,
    /// `Mᵀ Vᵀ s_d` per dimension (`B_f` each).
    fine_rhs: Vec<Vec<f64>>,
    /// Rank of `Φ` over the scored rows.
    coarse_rank: usize,
    /// `r`, the rank of `V`.
    fine_rank: usize,
    /// `RSS_d`: what neither basis represents, per dimension.
    rss: Vec<f64>,
    /// Sample intervals (`end − start`): durations in samples, so that no segmentation gains or
    /// loses `ln dt` per segment by the sampling interval's unit.
    duration: f64,
}

/// Orthonormalises `columns` against `basis` and each other (modified Gram–Schmidt, twice),
/// appending those that keep more than `1e-8` of their norm; how many were appended.
fn extend_orthonormal(basis: &mut Vec<Vec<f64>>, columns: Vec<Vec<f64>>) -> usize {
    let mut added = 0;
    for mut c in columns {
        let norm0 = dot(&c, &c).sqrt();
        if norm0 == 0.0 {
            continue;
        }
        for _ in 0..2 {
            for q in basis.iter() {
                let projection = dot(q, &c);
                c.iter_mut().zip(q).for_each(|(x, y)| *x -= projection * y);
            }
        }
        let norm = dot(&c, &c).sqrt();
        if norm > 1e-8 * norm0 {
            c.iter_mut().for_each(|x| *x /= norm);
            basis.push(c);
            added += 1;
        }
    }
    added
}

/// `Σ_i a_i b_i`.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `aᵀ A b` for a row-major square `A`.
fn quad(a: &[f64], matrix: &[f64], b: &[f64]) -> f64 {
    let n = a.len();
    (0..n)
        .map(|i| a[i] * dot(&matrix[i * n..(i + 1) * n], b))
        .sum()
}

/// The bases' values at `phases`: `Φ` and `F` as columns.
fn columns(basis: &RbfBasis, phases: &[f64]) -> Vec<Vec<f64>> {
    let count = basis.count();
    let mut out = vec![vec![0.0; phases.len()]; count];
    let mut row = vec![0.0; count];
    for (i, &z) in phases.iter().enumerate() {
        basis.eval(z, &mut row);
        for (column, &value) in out.iter_mut().zip(&row) {
            column[i] = value;
        }
    }
    out
}

/// [`Stats`] of a segment whose scored rows are `shape[d][i]` (dimension-major) at `phases`.
fn segment_stats(
    shape: &[Vec<f64>],
    phases: &[f64],
    coarse: &RbfBasis,
    fine: &RbfBasis,
    duration: f64,
) -> Stats {
    let (b, bf, m) = (coarse.count(), fine.count(), phases.len());
    let phi = columns(coarse, phases);
    let f = columns(fine, phases);
    let mut g = vec![0.0; b * b];
    for i in 0..b {
        for j in 0..b {
            g[i * b + j] = dot(&phi[i], &phi[j]);
        }
    }
    let trace: f64 = (0..b).map(|i| g[i * b + i]).sum();
    for i in 0..b {
        // Keeps segments shorter than the basis scorable; negligible otherwise.
        g[i * b + i] += 1e-12 * trace / b as f64;
    }
    let mut g_chol = g;
    assert!(
        cholesky_in_place(&mut g_chol, b),
        "ΦᵀΦ + εI is positive definite"
    );
    let mut g_inv = vec![0.0; b * b];
    (0..b).for_each(|i| g_inv[i * b + i] = 1.0);
    solve_lower(&g_chol, b, &mut g_inv, b);
    solve_lower_transpose(&g_chol, b, &mut g_inv, b);
    let mut ortho = Vec::new();
    let coarse_rank = extend_orthonormal(&mut ortho, phi.clone());
    let fine_rank = extend_orthonormal(&mut ortho, f.clone());
    // M = VᵀF (r × B_f).
    let map: Vec<Vec<f64>> = ortho[coarse_rank..]
        .iter()
        .map(|v| f.iter().map(|column| dot(v, column)).collect())
        .collect();
    let fine_gram = (0..bf * bf)
        .map(|ij| map.iter().map(|row| row[ij / bf] * row[ij % bf]).sum())
        .collect();
    let dims = shape.len();
    let (mut w, mut fine_energy, mut fine_rhs, mut rss) = (
        vec![0.0; dims * b],
        vec![0.0; dims],
        Vec::with_capacity(dims),
        vec![0.0; dims],
    );
    for (d, s) in shape.iter().enumerate() {
        let mut rhs: Vec<f64> = phi.iter().map(|column| dot(column, s)).collect();
        solve_lower(&g_chol, b, &mut rhs, 1);
        solve_lower_transpose(&g_chol, b, &mut rhs, 1);
        w[d * b..(d + 1) * b].copy_from_slice(&rhs);
        let coarse_energy: f64 = ortho[..coarse_rank].iter().map(|q| dot(q, s).powi(2)).sum();
        let c: Vec<f64> = ortho[coarse_rank..].iter().map(|q| dot(q, s)).collect();
        fine_energy[d] = dot(&c, &c);
        fine_rhs.push(
            (0..bf)
                .map(|l| map.iter().zip(&c).map(|(row, x)| row[l] * x).sum())
                .collect(),
        );
        rss[d] = (dot(s, s) - coarse_energy - fine_energy[d]).max(0.0);
    }
    Stats {
        m,
        w,
        g_inv,
        log_det_g: 2.0 * half_log_det(&g_chol, b),
        fine_energy,
        fine_gram,
        fine_rhs,
        coarse_rank,
        fine_rank,
        rss,
        duration,
    }
}

/// [`Stats`] of rows `start ..= end` of `trajectory`: rows `1 ..` relative to row 0 are
/// scored, at the phases `t / (n − 1)`.
fn stats(
    trajectory: &probs::Trajectory,
    start: usize,
    end: usize,
    coarse: &RbfBasis,
    fine: &RbfBasis,
) -> Stats {
    let data = trajectory.data.as_ref();
    let n = end - start + 1;
    let phases: Vec<f64> = (1..n).map(|t| promp::phase(t, n)).collect();
    let shape: Vec<Vec<f64>> = (0..data.ncols())
        .map(|d| {
            (1..n)
                .map(|t| data[(start + t, d)] - data[(start, d)])
                .collect()
        })
        .collect();
    segment_stats(&shape, &phases, coarse, fine, (end - start) as f64)
}

/// The columns of the table: how the part of a segment beyond `Φ` is modelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Model {
    /// White noise (the weight-space likelihood).
    WeightSpace,
    /// A mean shape and a misfit per primitive on `V`.
    FineMean,
    /// [`Model::FineMean`] with the amplitude factor `z`.
    Amplitude,
}

const MODELS: [Model; 3] = [Model::WeightSpace, Model::FineMean, Model::Amplitude];

/// One primitive's fine part: `η_d`, `β_d` and `a_d²` per dimension.
#[derive(Debug, Clone)]
struct Fine {
    eta: Vec<Vec<f64>>,
    beta: Vec<f64>,
    a2: Vec<f64>,
}

/// `log N(Vᵀs | Mη, diag_d(m a_d² + σ_d²) + (β ⊙ Mη)(β ⊙ Mη)ᵀ)` of one segment (Woodbury on the
/// rank-one amplitude term), and the posterior mean and second moment of its `z`.
fn fine_log_density(st: &Stats, fine: &Fine, sigma2: &[f64]) -> (f64, f64, f64) {
    let r = st.fine_rank as f64;
    let (mut value, mut precision, mut numerator) = (0.0, 1.0, 0.0);
    for (d, &s2) in sigma2.iter().enumerate() {
        let v = st.m as f64 * fine.a2[d] + s2;
        let eta = &fine.eta[d];
        let mm = quad(eta, &st.fine_gram, eta);
        let ms = dot(eta, &st.fine_rhs[d]);
        let e2 = st.fine_energy[d] - 2.0 * ms + mm;
        let beta = fine.beta[d];
        precision += beta * beta * mm / v;
        numerator += beta * (ms - mm) / v;
        value += -0.5 * r * (2.0 * PI * v).ln() - 0.5 * e2 / v;
    }
    let z = numerator / precision;
    value += -0.5 * precision.ln() + 0.5 * precision * z * z;
    (value, z, z * z + 1.0 / precision)
}

/// `Σ_i [−(r_i/2) ln 2π(m_i a² + σ²) − E_i / 2(m_i a² + σ²)]` for `(m_i, r_i, E_i)` in
/// `items`: the log-likelihood of fine coefficients with residual energies `E_i` at misfit `a²`.
fn misfit_value(items: &[(f64, f64, f64)], sigma2: f64, a2: f64) -> f64 {
    items
        .iter()
        .map(|&(m, r, e)| {
            let v = m * a2 + sigma2;
            -0.5 * r * (2.0 * PI * v).ln() - 0.5 * e / v
        })
        .sum()
}

/// The `a² ≥ 0` that maximises [`misfit_value`] (golden section on `ln a²`, and `a² = 0`), and
/// the maximum.
fn best_misfit(items: &[(f64, f64, f64)], sigma2: f64) -> (f64, f64) {
    let value = |a2: f64| misfit_value(items, sigma2, a2);
    let at = |x: f64| value(sigma2 * x.exp());
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    let (mut lo, mut hi) = ((1e-10f64).ln(), (1e10f64).ln());
    let (mut x1, mut x2) = (hi - ratio * (hi - lo), lo + ratio * (hi - lo));
    let (mut f1, mut f2) = (at(x1), at(x2));
    for _ in 0..120 {
        if f1 < f2 {
            (lo, x1, f1) = (x1, x2, f2);
            x2 = lo + ratio * (hi - lo);
            f2 = at(x2);
        } else {
            (hi, x2, f2) = (x2, x1, f1);
            x1 = hi - ratio * (hi - lo);
            f1 = at(x1);
        }
    }
    let a2 = sigma2 * (0.5 * (lo + hi)).exp();
    let (inside, zero) = (value(a2), value(0.0));
    if zero >= inside {
        (0.0, zero)
    } else {
        (a2, inside)
    }
}

/// The maximum-likelihood fine part of one primitive from its segments `members` (EM over the
/// amplitude `z`; without `amplitude`, `β = 0`): its log-likelihood and parameters.
fn fit_fine(members: &[&Stats], sigma2: &[f64], amplitude: bool) -> (f64, Fine) {
    let dims = sigma2.len();
    let bf = members[0].fine_gram.len().isqrt();
    let mut fine = Fine {
        eta: vec![vec![0.0; bf]; dims],
        beta: vec![if amplitude { 0.1 } else { 0.0 }; dims],
        a2: vec![0.0; dims],
    };
    let mut last = f64::NEG_INFINITY;
    for iteration in 0..500 {
        let scored: Vec<(f64, f64, f64)> = members
            .iter()
            .map(|st| fine_log_density(st, &fine, sigma2))
            .collect();
        let log_lik: f64 = scored.iter().map(|s| s.0).sum();
        if iteration > 1 && (log_lik - last).abs() <= 1e-10 * log_lik.abs().max(1.0) {
            return (log_lik, fine);
        }
        last = log_lik;
        for d in 0..dims {
            // η given β and the posterior: Σ_i E[(1 + βz)²] MᵀM η / v_i = Σ_i E[1 + βz] Mᵀc / v_i.
            let beta = fine.beta[d];
            let mut normal = vec![0.0; bf * bf];
            let mut rhs = vec![0.0; bf];
            for (st, &(_, z, z2)) in members.iter().zip(&scored) {
                let v = st.m as f64 * fine.a2[d] + sigma2[d];
                let (first, second) = (1.0 + beta * z, 1.0 + 2.0 * beta * z + beta * beta * z2);
                normal
                    .iter_mut()
                    .zip(&st.fine_gram)
                    .for_each(|(a, g)| *a += second * g / v);
                rhs.iter_mut()
                    .zip(&st.fine_rhs[d])
                    .for_each(|(a, c)| *a += first * c / v);
            }
            let trace: f64 = (0..bf).map(|i| normal[i * bf + i]).sum();
            (0..bf).for_each(|i| normal[i * bf + i] += 1e-12 * trace / bf as f64);
            // Without a fine part (every `r_i = 0`) `η` stays 0: nothing depends on it.
            if trace > 0.0 && cholesky_in_place(&mut normal, bf) {
                solve_lower(&normal, bf, &mut rhs, 1);
                solve_lower_transpose(&normal, bf, &mut rhs, 1);
                fine.eta[d] = rhs;
            }
            // `‖Mη‖²` and `ηᵀMᵀc` of every member, for β and a².
            let eta = &fine.eta[d];
            let moments: Vec<(f64, f64)> = members
                .iter()
                .map(|st| (quad(eta, &st.fine_gram, eta), dot(eta, &st.fine_rhs[d])))
                .collect();
            // β given η: least squares of the residual on z Mη (not in the first iteration,
            // whose z were all 0 with η = 0).
            if amplitude && iteration > 0 {
                let (mut num, mut den) = (0.0, 0.0);
                for ((st, &(_, z, z2)), &(mm, ms)) in members.iter().zip(&scored).zip(&moments) {
                    let v = st.m as f64 * fine.a2[d] + sigma2[d];
                    num += z * (ms - mm) / v;
                    den += z2 * mm / v;
                }
                fine.beta[d] = if den > 0.0 { num / den } else { 0.0 };
            }
            // a² given η, β: the expected residual energies.
            let beta = fine.beta[d];
            let energies: Vec<(f64, f64, f64)> = members
                .iter()
                .zip(&scored)
                .zip(&moments)
                .map(|((st, &(_, z, z2)), &(mm, ms))| {
                    let first = 1.0 + beta * z;
                    let second = 1.0 + 2.0 * beta * z + beta * beta * z2;
                    let e2 = st.fine_energy[d] - 2.0 * first * ms + second * mm;
                    (st.m as f64, st.fine_rank as f64, e2.max(0.0))
                })
                .collect();
            fine.a2[d] = best_misfit(&energies, sigma2[d]).0;
        }
    }
    // Not converged within the cap: the log-likelihood of the parameters returned.
    let log_lik = members
        .iter()
        .map(|st| fine_log_density(st, &fine, sigma2).0)
        .sum();
    (log_lik, fine)
}

/// `ln |A|` of a symmetric positive definite `p × p` matrix (Cholesky).
fn ln_det(matrix: &[f64], p: usize) -> f64 {
    let mut c = matrix.to_vec();
    assert!(cholesky_in_place(&mut c, p), "positive definite");
    2.0 * half_log_det(&c, p)
}

/// A normal–inverse-Wishart prior over `p` dimensions: `μ | Σ ~ N(μ₀, Σ/κ₀)`, `Σ ~ IW(Ψ₀, ν₀)`.
struct Niw {
    mu0: Vec<f64>,
    kappa0: f64,
    psi0: Vec<f64>,
    nu0: f64,
}

/// `log p(x_1 … x_n)` of `points` under the prior, `μ` and `Σ` integrated out.
fn niw_log_evidence(points: &[&[f64]], prior: &Niw) -> f64 {
    let p = prior.mu0.len();
    let n = points.len() as f64;
    let mut mean = vec![0.0; p];
    for x in points {
        mean.iter_mut().zip(*x).for_each(|(m, v)| *m += v / n);
    }
    let (kn, nun) = (prior.kappa0 + n, prior.nu0 + n);
    let mut psin = prior.psi0.clone();
    for x in points {
        for i in 0..p {
            for j in 0..p {
                psin[i * p + j] += (x[i] - mean[i]) * (x[j] - mean[j]);
            }
        }
    }
    for i in 0..p {
        for j in 0..p {
            psin[i * p + j] +=
                prior.kappa0 * n / kn * (mean[i] - prior.mu0[i]) * (mean[j] - prior.mu0[j]);
        }
    }
    -0.5 * n * p as f64 * PI.ln() + ln_multivariate_gamma(nun / 2.0, p)
        - ln_multivariate_gamma(prior.nu0 / 2.0, p)
        + 0.5 * prior.nu0 * ln_det(&prior.psi0, p)
        - 0.5 * nun * ln_det(&psin, p)
        + 0.5 * p as f64 * (prior.kappa0 / kn).ln()
}

/// `Σ_k log p(Ŵ_k)`: every class's coarse weights by their evidence under a normal–inverse-
/// Wishart prior with `μ₀` the mean of all weights, `κ₀ = 0.01` and `Ψ₀ / (ν₀ − p − 1)` the
/// pooled within-class covariance plus the mean projection noise `σ²⊗G⁻¹`; `ν₀ = p + 1 + f`
/// with `f` from a grid, the one of the highest total (type-II maximum likelihood over the
/// grid); the total and that `f`.
fn coarse_evidence(classes: &[Vec<&Stats>], sigma2: &[f64]) -> (f64, f64) {
    let dims = sigma2.len();
    let p = classes[0][0].w.len();
    let b = p / dims;
    let all: Vec<&Stats> = classes.iter().flatten().copied().collect();
    let total = all.len() as f64;
    let mut mu0 = vec![0.0; p];
    for s in &all {
        mu0.iter_mut().zip(&s.w).for_each(|(m, w)| *m += w / total);
    }
    let mut pooled = vec![0.0; p * p];
    for class in classes {
        let n = class.len() as f64;
        let mut mean = vec![0.0; p];
        for s in class {
            mean.iter_mut().zip(&s.w).for_each(|(m, w)| *m += w / n);
        }
        for s in class {
            for i in 0..p {
                for j in 0..p {
                    pooled[i * p + j] += (s.w[i] - mean[i]) * (s.w[j] - mean[j]) / total;
                }
            }
        }
    }
    for s in &all {
        for (d, &s2) in sigma2.iter().enumerate() {
            for i in 0..b {
                for j in 0..b {
                    pooled[(d * b + i) * p + d * b + j] += s2 * s.g_inv[i * b + j] / total;
                }
            }
        }
    }
    PRIOR_FACTORS
        .iter()
        .map(|&f| {
            let prior = Niw {
                mu0: mu0.clone(),
                kappa0: 0.01,
                psi0: pooled.iter().map(|v| v * f).collect(),
                nu0: p as f64 + 1.0 + f,
            };
            let evidence = classes
                .iter()
                .map(|class| {
                    let points: Vec<&[f64]> = class.iter().map(|s| s.w.as_slice()).collect();
                    niw_log_evidence(&points, &prior)
                })
                .sum::<f64>();
            (evidence, f)
        })
        .fold(
            (f64::NEG_INFINITY, f64::NAN),
            |a, b| if b.0 > a.0 { b } else { a },
        )
}

/// The grid of [`coarse_evidence`]'s `f = ν₀ − p − 1`: how many pseudo-segments' worth of the
/// pooled covariance the prior holds.
const PRIOR_FACTORS: [f64; 8] = [1.0, 2.0, 5.0, 20.0, 100.0, 500.0, 2000.0, 10000.0];

/// The objective of a labelled segmentation under one model, and its parts.
struct Scored {
    total: f64,
    shape: f64,
    semi_markov: f64,
    cost: f64,
    /// The `f` of [`coarse_evidence`]'s prior.
    prior_factor: f64,
}

/// Log-normal durations in samples (log-variance at least `1e-4`) and transitions (start,
/// between, end), both at their maximum likelihood; the transitions' counts are smoothed by a
/// pseudo-count of 0.1 so that no probability is 0.
fn semi_markov(
    segmentation: &[Seg],
    labels: &[usize],
    cache: &HashMap<(usize, usize, usize), Stats>,
) -> f64 {
    let k = labels.len();
    let index = |label: usize| labels.iter().position(|&l| l == label).expect("a label");
    let mut value = 0.0;
    for &l in labels {
        let logs: Vec<f64> = segmentation
            .iter()
            .filter(|s| s.label == l)
            .map(|s| cache[&(s.traj, s.start, s.end)].duration.ln())
            .collect();
        let mean = logs.iter().sum::<f64>() / logs.len() as f64;
        let var =
            (logs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / logs.len() as f64).max(1e-4);
        value += logs
            .iter()
            .map(|x| -0.5 * ((2.0 * PI * var).ln() + (x - mean).powi(2) / var) - x)
            .sum::<f64>();
    }
    let alpha = 0.1;
    let mut starts = vec![alpha; k];
    let mut moves = vec![vec![alpha; k + 1]; k];
    let trajectories = segmentation.iter().map(|s| s.traj + 1).max().unwrap_or(0);
    for t in 0..trajectories {
        let segs: Vec<&Seg> = segmentation.iter().filter(|s| s.traj == t).collect();
        if let (Some(first), Some(last)) = (segs.first(), segs.last()) {
            starts[index(first.label)] += 1.0;
            moves[index(last.label)][k] += 1.0;
        }
        for pair in segs.windows(2) {
            moves[index(pair[0].label)][index(pair[1].label)] += 1.0;
        }
    }
    let log_prob = |counts: &[f64]| -> f64 {
        let total: f64 = counts.iter().sum();
        counts.iter().map(|&c| (c - alpha) * (c / total).ln()).sum()
    };
    value + log_prob(&starts) + moves.iter().map(|row| log_prob(row)).sum::<f64>()
}

/// The objective of `segmentation` under `model`: the shapes' log-likelihood (coarse evidence,
/// fine part, remainder) plus [`semi_markov`], minus `½ ln N` per parameter fitted by maximum
/// likelihood (`N` segments); `None` when a segment has fewer scored rows than the basis has
/// functions.
fn score(
    segmentation: &[Seg],
    cache: &HashMap<(usize, usize, usize), Stats>,
    model: Model,
) -> Option<Scored> {
    let get = |s: &Seg| &cache[&(s.traj, s.start, s.end)];
    if segmentation.iter().any(|s| {
        let st = get(s);
        st.coarse_rank * st.rss.len() < st.w.len()
    }) {
        return None;
    }
    let mut labels: Vec<usize> = segmentation.iter().map(|s| s.label).collect();
    labels.sort_unstable();
    labels.dedup();
    let dims = get(&segmentation[0]).rss.len();
    let with_fine = model != Model::WeightSpace;
    // The remainder (with what `V` carries when it is not modelled): σ² and its density.
    let free =
        |st: &Stats| (st.m - st.coarse_rank - if with_fine { st.fine_rank } else { 0 }) as f64;
    let rss = |st: &Stats, d: usize| st.rss[d] + if with_fine { 0.0 } else { st.fine_energy[d] };
    let white_dims: f64 = segmentation.iter().map(|s| free(get(s))).sum();
    let sigma2: Vec<f64> = (0..dims)
        .map(|d| {
            let total: f64 = segmentation.iter().map(|s| rss(get(s), d)).sum();
            (total / white_dims.max(1.0)).max(1e-14)
        })
        .collect();
    let mut shape = 0.0;
    for s in segmentation {
        let st = get(s);
        shape -= 0.5 * dims as f64 * st.log_det_g;
        for (d, &s2) in sigma2.iter().enumerate() {
            shape += -0.5 * free(st) * (2.0 * PI * s2).ln() - 0.5 * rss(st, d) / s2;
        }
    }
    let classes: Vec<Vec<&Stats>> = labels
        .iter()
        .map(|&l| {
            segmentation
                .iter()
                .filter(|s| s.label == l)
                .map(get)
                .collect()
        })
        .collect();
    let (coarse, prior_factor) = coarse_evidence(&classes, &sigma2);
    shape += coarse;
    let mut parameters = 0.0;
    if with_fine {
        for members in &classes {
            let rank = members.iter().map(|st| st.fine_rank).max().unwrap_or(0) as f64;
            let amplitude = model == Model::Amplitude;
            parameters += dims as f64 * (1.0 + rank + if amplitude { 1.0 } else { 0.0 });
            shape += fit_fine(members, &sigma2, amplitude).0;
        }
    }
    let semi_markov = semi_markov(segmentation, &labels, cache);
    let k = labels.len() as f64;
    // Durations (2 per primitive), transitions with the end (K + 1 probabilities summing to 1
    // per primitive), starts, and σ².
    parameters += 2.0 * k + k * k + (k - 1.0) + dims as f64;
    let cost = 0.5 * (segmentation.len() as f64).ln() * parameters;
    Some(Scored {
        total: shape + semi_markov - cost,
        shape,
        semi_markov,
        cost,
        prior_factor,
    })
}

/// Relabels `segmentation` with consecutive labels from 0 in order of first appearance, so
/// that `K` is the largest label plus one.
fn compact(mut segmentation: Vec<Seg>) -> Vec<Seg> {
    let mut seen: Vec<usize> = Vec::new();
    for s in &mut segmentation {
        let i = match seen.iter().position(|&l| l == s.label) {
            Some(i) => i,
            None => {
                seen.push(s.label);
                seen.len() - 1
            }
        };
        s.label = i;
    }
    segmentation
}

/// The truth's perturbations: every class of at least 4 segments split in two by 2-means on
/// its weights and divided at the middle of every segment, every pair of classes merged, and
/// every pair of classes that follow each other at least twice joined (each occurrence one
/// segment of a new class).
fn perturbations(
    truth: &[Seg],
    cache: &mut HashMap<(usize, usize, usize), Stats>,
    make: &dyn Fn(usize, usize, usize) -> Stats,
) -> Vec<(String, Vec<Seg>)> {
    let k = truth.iter().map(|s| s.label).max().map_or(0, |m| m + 1);
    let mut out = Vec::new();
    for class in 0..k {
        let members: Vec<usize> = (0..truth.len())
            .filter(|&i| truth[i].label == class)
            .collect();
        if members.len() < 4 {
            continue;
        }
        let w = |i: usize| &cache[&(truth[i].traj, truth[i].start, truth[i].end)].w;
        let dist =
            |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>();
        // 2-means from the farthest pair.
        let (mut ca, mut cb) = (w(members[0]), w(members[0]));
        let mut best = -1.0;
        for &i in &members {
            for &j in &members {
                let dd = dist(w(i), w(j));
                if dd > best {
                    best = dd;
                    (ca, cb) = (w(i), w(j));
                }
            }
        }
        let points = faer::Mat::from_fn(members.len(), ca.len(), |r, c| w(members[r])[c]);
        let centers = faer::Mat::from_fn(2, ca.len(), |r, c| if r == 0 { ca[c] } else { cb[c] });
        // Lloyd's iterations fail only on non-finite weights; then there is no split (and the
        // class is still divided below).
        let assign: Vec<bool> = mixture::KMeans::new(2)
            .fit_from_centers(points.as_ref(), None, centers.as_ref())
            .map(|fit| fit.labels.iter().map(|&l| l == 1).collect())
            .unwrap_or_default();
        let mut split = truth.to_vec();
        for (a, &i) in assign.iter().zip(&members) {
            if *a {
                split[i].label = k;
            }
        }
        let moved = assign.iter().filter(|&&a| a).count();
        if moved > 0 && moved < assign.len() {
            // The halves' sizes: a half of one or two segments fits its fine mean exactly.
            let name = format!("split {class} ({} + {moved})", assign.len() - moved);
            out.push((name, compact(split)));
        }
        // Divide every segment of the class at its middle row.
        let mut divided = Vec::new();
        for s in truth {
            if s.label == class && s.end - s.start >= 8 {
                let middle = (s.start + s.end) / 2;
                divided.push(Seg { end: middle, ..*s });
                divided.push(Seg {
                    start: middle,
                    label: k,
                    ..*s
                });
            } else {
                divided.push(*s);
            }
        }
        out.push((format!("divide {class}"), compact(divided)));
    }
    for a in 0..k {
        for b in a + 1..k {
            let merged = truth
                .iter()
                .map(|s| Seg {
                    label: if s.label == b { a } else { s.label },
                    ..*s
                })
                .collect();
            out.push((format!("merge {a}+{b}"), compact(merged)));
        }
    }
    for a in 0..k {
        for b in 0..k {
            let mut joined = Vec::new();
            let mut count = 0;
            let mut i = 0;
            while i < truth.len() {
                let s = truth[i];
                if i + 1 < truth.len()
                    && s.label == a
                    && truth[i + 1].label == b
                    && truth[i + 1].traj == s.traj
                {
                    joined.push(Seg {
                        end: truth[i + 1].end,
                        label: k + a * k + b,
                        ..s
                    });
                    count += 1;
                    i += 2;
                } else {
                    joined.push(s);
                    i += 1;
                }
            }
            if count >= 2 {
                out.push((format!("join {a}→{b}"), compact(joined)));
            }
        }
    }
    for (_, segmentation) in &out {
        for s in segmentation {
            cache
                .entry((s.traj, s.start, s.end))
                .or_insert_with(|| make(s.traj, s.start, s.end));
        }
    }
    out
}

/// The true labelled segmentation of a task (its true cuts, not snapped to candidates).
fn truth_of(task: &Task, trajectories: &[probs::Trajectory]) -> Result<Vec<Seg>, String> {
    let mut out = Vec::new();
    for (t, (demo, trajectory)) in task.demonstrations.iter().zip(trajectories).enumerate() {
        let name = &trajectory.name;
        let (Some(cuts), Some(labels)) = (&demo.true_cuts, &demo.segment_labels) else {
            return Err(format!(
                "{}: {name} has no labelled ground truth",
                task.name
            ));
        };
        if labels.len() != cuts.len() + 1 {
            return Err(format!(
                "{}: {name} has {} true cuts and {} segment labels",
                task.name,
                cuts.len(),
                labels.len()
            ));
        }
        let mut bounds = vec![0];
        bounds.extend(cuts);
        bounds.push(trajectory.len() - 1);
        for (pair, &label) in bounds.windows(2).zip(labels) {
            out.push(Seg {
                traj: t,
                start: pair[0],
                end: pair[1],
                label,
            });
        }
    }
    Ok(out)
}

/// Scores `task` (candidates from `heuristic`, plus the true cuts when `add_truth`) and prints
/// its table: the truth's objective under every model, and every other segmentation's
/// difference from it.
fn check(task: &Task, heuristic: &str, add_truth: bool) -> Result<(), String> {
    let (trajectories, cuts) = tasks::prepare(task, heuristic, add_truth)?;
    let params = probs::Params::default();
    let coarse =
        RbfBasis::new(params.basis.count, params.basis.width).map_err(|e| e.to_string())?;
    let fine = RbfBasis::new(FINE_COUNT, FINE_WIDTH).map_err(|e| e.to_string())?;
    let make =
        |t: usize, start: usize, end: usize| stats(&trajectories[t], start, end, &coarse, &fine);
    let truth = truth_of(task, &trajectories)?;
    let fit = params
        .fit(&trajectories, &cuts)
        .map_err(|e| format!("{}: {e}", task.name))?;
    let answer: Vec<Seg> = fit
        .probs
        .segmentations
        .iter()
        .enumerate()
        .flat_map(|(t, s)| {
            s.segments.iter().map(move |a| Seg {
                traj: t,
                start: a.start,
                end: a.end,
                label: a.primitive,
            })
        })
        .collect();
    let mut cache = HashMap::new();
    for s in truth.iter().chain(&answer) {
        cache
            .entry((s.traj, s.start, s.end))
            .or_insert_with(|| make(s.traj, s.start, s.end));
    }
    let mut rows = vec![
        ("truth".to_string(), compact(truth.clone())),
        ("per-step answer".to_string(), compact(answer)),
    ];
    rows.extend(perturbations(&truth, &mut cache, &make));
    let scores: Vec<Vec<Option<Scored>>> = rows
        .iter()
        .map(|(_, seg)| MODELS.iter().map(|&m| score(seg, &cache, m)).collect())
        .collect();
    let truth_scores: Vec<&Scored> = scores[0]
        .iter()
        .map(|s| {
            s.as_ref().ok_or(format!(
                "{}: a true segment is shorter than the basis",
                task.name
            ))
        })
        .collect::<Result<_, _>>()?;
    let demos = trajectories.len() as f64;
    println!(
        "\n{} (the per-step answer's objective under its own model: {:.4e})",
        task.name, fit.objective
    );
    println!(
        "| segmentation | K | cuts per demonstration | weight space | fine mean | fine mean and \
         amplitude (shape, semi-Markov, cost) |"
    );
    println!("|---|---|---|---|---|---|");
    let last = MODELS.len() - 1;
    for ((name, seg), row) in rows.iter().zip(&scores) {
        let k = seg.iter().map(|s| s.label).max().map_or(0, |m| m + 1);
        let cuts = (seg.len() as f64 - demos) / demos;
        let cell = |i: usize| match &row[i] {
            None => "not scored".to_string(),
            Some(s) if name == "truth" => format!("{:.4e}", s.total),
            Some(s) => format!("{:+.0}", s.total - truth_scores[i].total),
        };
        let parts = row[last].as_ref().map_or(String::new(), |s| {
            format!(" ({:.0}, {:.0}, {:.0})", s.shape, s.semi_markov, s.cost)
        });
        println!(
            "| {name} | {k} | {cuts:.1} | {} | {} | {}{parts} |",
            cell(0),
            cell(1),
            cell(last)
        );
    }
    let unscored: Vec<&str> = rows
        .iter()
        .zip(&scores)
        .filter(|(_, row)| row[0].is_none())
        .map(|((name, _), _)| name.as_str())
        .collect();
    if !unscored.is_empty() {
        println!(
            "not scored (a segment with fewer scored rows than the basis has functions): {}",
            unscored.join(", ")
        );
    }
    for (i, model) in MODELS.iter().enumerate() {
        let truth = truth_scores[i];
        let above: Vec<&str> = rows
            .iter()
            .zip(&scores)
            .skip(1)
            .filter(|(_, row)| {
                row[i]
                    .as_ref()
                    .is_some_and(|s| s.total > truth.total + 1e-9 * s.total.abs())
            })
            .map(|((name, _), _)| name.as_str())
            .collect();
        println!(
            "{model:?} (the truth's prior factor f = {}): {}",
            truth.prior_factor,
            if above.is_empty() {
                "the truth scores at least every other segmentation".to_string()
            } else {
                format!("above the truth: {}", above.join(", "))
            }
        );
    }
    Ok(())
}

/// `cargo xtask objective-check`: the check on the exact generators and the built-in tasks for
/// generator seeds `1 ..= seeds`, then on the real data with ground truth under `data_dir`
/// (default `../shared/datasets`; missing data is reported and left out), restricted to the
/// tasks whose name contains `only`.
pub(crate) fn run(seeds: u64, only: Option<&str>, data_dir: Option<PathBuf>) -> Result<(), String> {
    let wanted = |name: &str| only.is_none_or(|o| name.contains(o));
    for seed in 1..=seeds {
        let exact = tasks::EXACT
            .iter()
            .map(|&(generate, name)| (generate, name, "curvature"));
        let built_in = tasks::BUILT_IN
            .iter()
            .map(|&(generate, heuristic, name)| (generate, name, heuristic));
        for (generate, name, heuristic) in exact.chain(built_in) {
            if wanted(name) {
                let mut task = generate(seed);
                task.name = format!("{name}, seed {seed}");
                check(&task, heuristic, false)?;
            }
        }
    }
    let data_dir = data_dir.or_else(datasets::default_data_dir);
    // The real data: what `truth_tasks` lists after the built-in tasks.
    for (task, heuristic, add_truth) in tasks::truth_tasks(data_dir.as_deref())
        .into_iter()
        .skip(tasks::BUILT_IN.len())
    {
        if wanted(&task.name) {
            check(&task, heuristic, add_truth)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};
    use statrs::function::gamma::ln_gamma;

    fn random_shape(dims: usize, m: usize, rng: &mut StdRng) -> Vec<Vec<f64>> {
        (0..dims)
            .map(|_| (0..m).map(|_| rng.random_range(-1.0..1.0)).collect())
            .collect()
    }

    /// The factorised density of one segment equals the dense Gaussian of all its `m·D`
    /// values with the same parameters.
    #[test]
    fn the_factorised_density_equals_the_dense_gaussian() {
        let mut rng = StdRng::seed_from_u64(3);
        let (dims, m) = (2, 45);
        let coarse = RbfBasis::new(5, 0.5).unwrap();
        let fine = RbfBasis::new(9, 1.0).unwrap();
        let (b, bf) = (coarse.count(), fine.count());
        let phases: Vec<f64> = (1..=m).map(|t| t as f64 / m as f64).collect();
        let shape = random_shape(dims, m, &mut rng);
        let st = segment_stats(&shape, &phases, &coarse, &fine, 1.0);
        let p = dims * b;
        let mu: Vec<f64> = (0..p).map(|_| rng.random_range(-1.0..1.0)).collect();
        let factor = Mat::from_fn(p, p, |_, _| rng.random_range(-0.5..0.5));
        let sigma = &factor * factor.transpose();
        let sigma2 = [0.3, 0.5];
        let params = Fine {
            eta: (0..dims)
                .map(|_| (0..bf).map(|_| rng.random_range(-1.0..1.0)).collect())
                .collect(),
            beta: vec![0.4, -0.7],
            a2: vec![0.02, 0.005],
        };
        // Factorised: coarse Gaussian, Jacobian, fine part, remainder.
        let mut cov = vec![0.0; p * p];
        for i in 0..p {
            for j in 0..p {
                cov[i * p + j] = sigma[(i, j)];
            }
        }
        for (d, &s2) in sigma2.iter().enumerate() {
            for i in 0..b {
                for j in 0..b {
                    cov[(d * b + i) * p + d * b + j] += s2 * st.g_inv[i * b + j];
                }
            }
        }
        let mut chol = cov.clone();
        assert!(cholesky_in_place(&mut chol, p));
        let mut r: Vec<f64> = st.w.iter().zip(&mu).map(|(w, m)| w - m).collect();
        solve_lower(&chol, p, &mut r, 1);
        let coarse_part = -0.5 * (p as f64 * (2.0 * PI).ln() + dot(&r, &r))
            - half_log_det(&chol, p)
            - 0.5 * dims as f64 * st.log_det_g;
        let free = (st.m - st.coarse_rank - st.fine_rank) as f64;
        let white: f64 = sigma2
            .iter()
            .enumerate()
            .map(|(d, &s2)| -0.5 * free * (2.0 * PI * s2).ln() - 0.5 * st.rss[d] / s2)
            .sum();
        let factorised = coarse_part + fine_log_density(&st, &params, &sigma2).0 + white;
        // Dense: mean Φμ_d + F⊥η_d, covariance ΦΣΦᵀ + (β ⊙ F⊥η)(β ⊙ F⊥η)ᵀ + m a² P_V + σ² I.
        let (phi_columns, f_columns) = (columns(&coarse, &phases), columns(&fine, &phases));
        let phi = Mat::from_fn(m, b, |i, j| phi_columns[j][i]);
        let f = Mat::from_fn(m, bf, |i, j| f_columns[j][i]);
        // The projector onto Φ's columns from its thin SVD (Φ has full rank here).
        let phi_svd = phi.thin_svd().unwrap();
        let u = phi_svd.U();
        let hat = u * u.transpose();
        let f_perp = (Mat::<f64>::identity(m, m) - &hat) * &f;
        // The projector onto the columns of F⊥ from its thin SVD.
        let svd = f_perp.thin_svd().unwrap();
        let largest = svd.S()[0];
        let kept: Vec<usize> = (0..bf).filter(|&i| svd.S()[i] > 1e-8 * largest).collect();
        assert_eq!(kept.len(), st.fine_rank);
        let projector = Mat::from_fn(m, m, |i, j| {
            kept.iter()
                .map(|&k| svd.U()[(i, k)] * svd.U()[(j, k)])
                .sum::<f64>()
        });
        let n = m * dims;
        let mut mean = vec![0.0; n];
        let mut amplitude = vec![0.0; n];
        for d in 0..dims {
            for i in 0..m {
                let coarse_mean: f64 = (0..b).map(|j| phi[(i, j)] * mu[d * b + j]).sum();
                let fine_mean: f64 = (0..bf).map(|j| f_perp[(i, j)] * params.eta[d][j]).sum();
                mean[d * m + i] = coarse_mean + fine_mean;
                amplitude[d * m + i] = params.beta[d] * fine_mean;
            }
        }
        let mut dense = vec![0.0; n * n];
        for d in 0..dims {
            for e in 0..dims {
                let block = &phi * sigma.as_ref().submatrix(d * b, e * b, b, b) * phi.transpose();
                for i in 0..m {
                    for j in 0..m {
                        let mut v = block[(i, j)] + amplitude[d * m + i] * amplitude[e * m + j];
                        if d == e {
                            v += m as f64 * params.a2[d] * projector[(i, j)];
                            if i == j {
                                v += sigma2[d];
                            }
                        }
                        dense[(d * m + i) * n + e * m + j] = v;
                    }
                }
            }
        }
        let mut dense_chol = dense;
        assert!(cholesky_in_place(&mut dense_chol, n));
        let mut x: Vec<f64> = (0..n).map(|k| shape[k / m][k % m] - mean[k]).collect();
        solve_lower(&dense_chol, n, &mut x, 1);
        let direct =
            -0.5 * (n as f64 * (2.0 * PI).ln() + dot(&x, &x)) - half_log_det(&dense_chol, n);
        assert!(
            (factorised - direct).abs() < 1e-7 * direct.abs().max(1.0),
            "factorised {factorised}, dense {direct}"
        );
    }

    /// Log-density of the multivariate Student-t `t_ν(μ, S)` at `x`.
    fn student_t(x: &[f64], mu: &[f64], scale: &[f64], nu: f64) -> f64 {
        let p = x.len();
        let mut chol = scale.to_vec();
        assert!(cholesky_in_place(&mut chol, p));
        let mut r: Vec<f64> = x.iter().zip(mu).map(|(a, b)| a - b).collect();
        solve_lower(&chol, p, &mut r, 1);
        ln_gamma((nu + p as f64) / 2.0)
            - ln_gamma(nu / 2.0)
            - 0.5 * p as f64 * (nu * PI).ln()
            - half_log_det(&chol, p)
            - 0.5 * (nu + p as f64) * (1.0 + dot(&r, &r) / nu).ln()
    }

    /// The evidence equals the product of the posterior predictives (Student-t), one point
    /// after the other.
    #[test]
    fn the_evidence_is_the_chain_of_predictives() {
        let mut rng = StdRng::seed_from_u64(5);
        let p = 3;
        let points: Vec<Vec<f64>> = (0..6)
            .map(|_| (0..p).map(|_| rng.random_range(-2.0..2.0)).collect())
            .collect();
        let prior = Niw {
            mu0: vec![0.3, -0.2, 0.1],
            kappa0: 0.5,
            psi0: vec![2.0, 0.3, 0.0, 0.3, 1.5, 0.2, 0.0, 0.2, 1.0],
            nu0: p as f64 + 2.5,
        };
        let mut chain = 0.0;
        for n in 0..points.len() {
            // The posterior after the first n points.
            let seen = &points[..n];
            let count = n as f64;
            let mut mean = vec![0.0; p];
            for x in seen {
                mean.iter_mut().zip(x).for_each(|(m, v)| *m += v / count);
            }
            let (kn, nun) = (prior.kappa0 + count, prior.nu0 + count);
            let mun: Vec<f64> = (0..p)
                .map(|i| {
                    if n == 0 {
                        prior.mu0[i]
                    } else {
                        (prior.kappa0 * prior.mu0[i] + count * mean[i]) / kn
                    }
                })
                .collect();
            let mut psin = prior.psi0.clone();
            for x in seen {
                for i in 0..p {
                    for j in 0..p {
                        psin[i * p + j] += (x[i] - mean[i]) * (x[j] - mean[j]);
                    }
                }
            }
            if n > 0 {
                for i in 0..p {
                    for j in 0..p {
                        psin[i * p + j] += prior.kappa0 * count / kn
                            * (mean[i] - prior.mu0[i])
                            * (mean[j] - prior.mu0[j]);
                    }
                }
            }
            let dof = nun - p as f64 + 1.0;
            let scale: Vec<f64> = psin.iter().map(|v| v * (kn + 1.0) / (kn * dof)).collect();
            chain += student_t(&points[n], &mun, &scale, dof);
        }
        let refs: Vec<&[f64]> = points.iter().map(Vec::as_slice).collect();
        let evidence = niw_log_evidence(&refs, &prior);
        assert!(
            (evidence - chain).abs() < 1e-9 * chain.abs(),
            "{evidence} against {chain}"
        );
    }

    /// Every perturbation of a truth tiles each trajectory as the truth does (same first and
    /// last rows, each segment starting where the previous ended), with the `K` it should have.
    #[test]
    fn perturbations_tile_the_trajectories() {
        let coarse = RbfBasis::new(3, 0.5).unwrap();
        let fine = RbfBasis::new(5, 1.0).unwrap();
        let mut rng = StdRng::seed_from_u64(2);
        let trajectories: Vec<probs::Trajectory> = (0..3)
            .map(|_| {
                let data = Mat::from_fn(121, 2, |_, _| rng.random_range(-1.0..1.0));
                probs::Trajectory::new("random", data)
            })
            .collect();
        let labels = [[0, 1, 0, 2], [1, 0, 2, 1], [0, 2, 1, 0]];
        let truth: Vec<Seg> = labels
            .iter()
            .enumerate()
            .flat_map(|(t, l)| {
                l.iter().enumerate().map(move |(i, &label)| Seg {
                    traj: t,
                    start: 30 * i,
                    end: 30 * (i + 1),
                    label,
                })
            })
            .collect();
        let make = |t: usize, start: usize, end: usize| {
            stats(&trajectories[t], start, end, &coarse, &fine)
        };
        let mut cache = HashMap::new();
        for s in &truth {
            cache.insert((s.traj, s.start, s.end), make(s.traj, s.start, s.end));
        }
        let alternatives = perturbations(&truth, &mut cache, &make);
        assert!(alternatives.iter().any(|(n, _)| n.starts_with("split")));
        assert!(alternatives.iter().any(|(n, _)| n.starts_with("join")));
        for (name, segmentation) in &alternatives {
            for t in 0..3 {
                let segs: Vec<&Seg> = segmentation.iter().filter(|s| s.traj == t).collect();
                assert_eq!(segs[0].start, 0, "{name}");
                assert_eq!(segs.last().unwrap().end, 120, "{name}");
                assert!(segs.windows(2).all(|w| w[0].end == w[1].start), "{name}");
            }
            // A split or divide adds a class and a merge removes one; a join adds one and
            // removes those it absorbs every occurrence of.
            let k = segmentation.iter().map(|s| s.label).max().unwrap() + 1;
            if name.starts_with("merge") {
                assert_eq!(k, 2, "{name}");
            } else if name.starts_with("join") {
                assert!((2..=4).contains(&k), "{name}: K {k}");
            } else {
                assert_eq!(k, 4, "{name}");
            }
            assert!(
                segmentation
                    .iter()
                    .all(|s| cache.contains_key(&(s.traj, s.start, s.end)))
            );
        }
    }

    /// The misfit search finds the maximum of a fine grid, and `a² = 0` when the energies are
    /// below the noise.
    #[test]
    fn the_misfit_search_finds_the_grid_maximum() {
        let items = [(40.0, 10.0, 3.0), (60.0, 12.0, 8.0), (30.0, 9.0, 1.5)];
        let sigma2 = 0.01;
        let (a2, best) = best_misfit(&items, sigma2);
        let value = |a2: f64| misfit_value(&items, sigma2, a2);
        let grid = (0..20_000)
            .map(|i| value(1e-6 * 1.001f64.powi(i)))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(best >= grid - 1e-9 && a2 > 0.0);
        assert!((value(a2) - best).abs() < 1e-12);
        let quiet = [(40.0, 10.0, 0.05), (60.0, 12.0, 0.08)];
        assert_eq!(best_misfit(&quiet, sigma2).0, 0.0);
    }

    /// The fit of the fine part raises its log-likelihood above the starting parameters and
    /// recovers the amplitude loading of segments drawn from the model.
    #[test]
    fn the_fine_fit_recovers_an_amplitude() {
        let mut rng = StdRng::seed_from_u64(11);
        let coarse = RbfBasis::new(4, 0.5).unwrap();
        let fine = RbfBasis::new(10, 1.0).unwrap();
        let bf = fine.count();
        let template: Vec<f64> = (0..bf).map(|j| (j as f64 * 0.9).sin()).collect();
        let members: Vec<Stats> = (0..30)
            .map(|_| {
                let m = rng.random_range(40..60);
                let phases: Vec<f64> = (1..=m).map(|t| t as f64 / m as f64).collect();
                let gain = 1.0 + 0.2 * (rng.random_range(0.0..1.0) - 0.5);
                let f = columns(&fine, &phases);
                let shape = vec![
                    (0..m)
                        .map(|i| {
                            gain * (0..bf).map(|j| template[j] * f[j][i]).sum::<f64>()
                                + 1e-3 * rng.random_range(-1.0..1.0)
                        })
                        .collect(),
                ];
                segment_stats(&shape, &phases, &coarse, &fine, 1.0)
            })
            .collect();
        let refs: Vec<&Stats> = members.iter().collect();
        let sigma2 = [1e-6 / 3.0];
        let (with, params) = fit_fine(&refs, &sigma2, true);
        let (without, _) = fit_fine(&refs, &sigma2, false);
        // The gains vary by ±10 %: a loading of about 0.058 of the mean, either sign.
        assert!(with > without + 100.0, "{with} against {without}");
        assert!(
            (params.beta[0].abs() - 0.2 / 12f64.sqrt()).abs() < 0.02,
            "{:?}",
            params.beta
        );
    }
}
