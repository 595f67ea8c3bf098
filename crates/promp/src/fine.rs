//! The part of a segment beyond a primitive's basis (beyond the paper): what a segment's `B`
//! functions `Φ` cannot represent is neither white noise nor the same for every primitive. A
//! finer basis `F` (`B_f` functions) is orthogonalised against `Φ`; `V` is an orthonormal basis
//! of what remains (rank `r`) and `M = VᵀF`. Per output dimension `d` of a segment of `m`
//! scored rows:
//!
//! `s_d = Φ w_d + V (M η_d (1 + β_d z) + u_d) + e_d`
//!
//! with the primitive's mean fine shape `η_d` (on `F`), an amplitude `z ~ N(0, 1)` shared by
//! every dimension with loading `β_d`, a smooth misfit `u_d ~ N(0, m a_d² I_r)` and white
//! noise `e_d ~ N(0, σ_d² I)`. `Φ`, `V` and the rest of the segment's space are orthogonal,
//! so the density factors exactly:
//!
//! `log p(s | k) = log N(ŵ | μ_k, Σ_k + σ²⊗G⁻¹) − (D/2) ln |G|`
//! `  + log N(Vᵀs | M η, diag_d(m a_d² + σ_d²) + (β ⊙ Mη)(β ⊙ Mη)ᵀ)`
//! `  + Σ_d [−((m − B − r)/2) ln 2πσ_d² − RSS_d / 2σ_d²]`
//!
//! with `G = ΦᵀΦ`, `ŵ` the least-squares weights and `RSS_d` what neither basis represents.
//! [`Geometry`] holds what depends only on the scored phases (one per segment length),
//! [`SegmentStats`] what a segment contributes, and [`FinePart`] the middle term's parameters:
//! its density ([`FinePart::log_density`]) and its weighted maximum-likelihood fit
//! ([`FinePart::fit`]).

use crate::basis::{Basis, RbfBasis};
use crate::linalg::{cholesky_in_place, half_log_det, solve_lower, solve_lower_transpose};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

mod evidence;
pub use evidence::{Direction, eta_occam, library_occam, occam};

/// Functions of the finer basis `F` by default.
pub const DEFAULT_FINE_COUNT: usize = 24;
/// Width of `F`'s functions relative to their spacing by default (0.5 leaves a smooth
/// remainder on fast movements, which every cut then pays to remove).
pub const DEFAULT_FINE_WIDTH: f64 = 1.0;

/// What the model needs of the scored phases of a segment, whatever its shape: `G = ΦᵀΦ`,
/// the orthonormal bases of `Φ` and of `V`, and `MᵀM`.
#[derive(Debug, Clone)]
pub struct Geometry {
    /// `m`, the scored rows.
    rows: usize,
    /// The Cholesky factor of `G + εI` (`B × B`, row-major; `ε` keeps segments shorter than
    /// the basis scorable and is negligible otherwise).
    g_chol: Vec<f64>,
    /// `G⁻¹`, `B × B`.
    g_inv: Vec<f64>,
    /// `ln |G|`.
    log_det_g: f64,
    /// The columns of `Φ` (`B` of `m` values).
    phi: Vec<Vec<f64>>,
    /// Orthonormal columns: `coarse_rank` spanning `Φ`, then `fine_rank` spanning `V`.
    ortho: Vec<Vec<f64>>,
    coarse_rank: usize,
    fine_rank: usize,
    /// `M = VᵀF`, `r` rows of `B_f`.
    map: Vec<Vec<f64>>,
    /// `MᵀM` (`B_f × B_f`, row-major).
    fine_gram: Vec<f64>,
}

/// What one segment contributes to the model, whatever its label.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentStats {
    /// Least-squares weights `ŵ`, `D·B`, dimension-major.
    pub weights: Vec<f64>,
    /// `‖Vᵀ s_d‖²` per dimension.
    pub fine_energy: Vec<f64>,
    /// `Mᵀ Vᵀ s_d` per dimension (`B_f` each, dimension-major).
    pub fine_rhs: Vec<f64>,
    /// `RSS_d`: what neither basis represents, per dimension.
    pub rss: Vec<f64>,
}

/// The values of `basis` at `phases`, one column (of `phases.len()` values) per function.
pub fn basis_columns(basis: &RbfBasis, phases: &[f64]) -> Vec<Vec<f64>> {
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

/// `Σ_i a_i b_i`.
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `aᵀ A b` for a row-major square `A`.
fn quad(a: &[f64], matrix: &[f64], b: &[f64]) -> f64 {
    let n = a.len();
    (0..n)
        .map(|i| a[i] * dot(&matrix[i * n..(i + 1) * n], b))
        .sum()
}

/// Orthonormalises `columns` against `basis` and each other (modified Gram–Schmidt, twice),
/// appending those that keep more than `1e-8` of their norm; how many were appended.
fn extend_orthonormal(basis: &mut Vec<Vec<f64>>, columns: &[Vec<f64>]) -> usize {
    let mut added = 0;
    for column in columns {
        let mut c = column.clone();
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

impl Geometry {
    /// The geometry of the scored `phases` of a segment under the primitives' basis `coarse`
    /// and the finer basis `fine`.
    pub fn new(coarse: &RbfBasis, fine: &RbfBasis, phases: &[f64]) -> Geometry {
        let b = coarse.count();
        let bf = fine.count();
        let phi = basis_columns(coarse, phases);
        let f = basis_columns(fine, phases);
        let mut g = vec![0.0; b * b];
        for i in 0..b {
            for j in 0..b {
                g[i * b + j] = dot(&phi[i], &phi[j]);
            }
        }
        let trace: f64 = (0..b).map(|i| g[i * b + i]).sum();
        let epsilon = if trace > 0.0 {
            1e-12 * trace / b as f64
        } else {
            1e-300
        };
        for i in 0..b {
            g[i * b + i] += epsilon;
        }
        let mut g_chol = g;
        let definite = cholesky_in_place(&mut g_chol, b);
        debug_assert!(definite, "ΦᵀΦ + εI is positive definite");
        let mut g_inv = vec![0.0; b * b];
        (0..b).for_each(|i| g_inv[i * b + i] = 1.0);
        solve_lower(&g_chol, b, &mut g_inv, b);
        solve_lower_transpose(&g_chol, b, &mut g_inv, b);
        let mut ortho = Vec::new();
        let coarse_rank = extend_orthonormal(&mut ortho, &phi);
        let fine_rank = extend_orthonormal(&mut ortho, &f);
        let map: Vec<Vec<f64>> = ortho[coarse_rank..]
            .iter()
            .map(|v| f.iter().map(|column| dot(v, column)).collect())
            .collect();
        let fine_gram = (0..bf * bf)
            .map(|ij| map.iter().map(|row| row[ij / bf] * row[ij % bf]).sum())
            .collect();
        Geometry {
            rows: phases.len(),
            log_det_g: 2.0 * half_log_det(&g_chol, b),
            g_chol,
            g_inv,
            phi,
            ortho,
            coarse_rank,
            fine_rank,
            map,
            fine_gram,
        }
    }

    /// The geometry of rows `scored` of a segment of `n` rows, at their phases `t / (n − 1)`
    /// ([`crate::phase`]): [`Geometry::new`] at those phases.
    pub fn of_rows(
        coarse: &RbfBasis,
        fine: &RbfBasis,
        n: usize,
        scored: std::ops::Range<usize>,
    ) -> Geometry {
        let phases: Vec<f64> = scored.map(|t| crate::phase(t, n)).collect();
        Geometry::new(coarse, fine, &phases)
    }

    /// `m`, the scored rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// `G⁻¹ = (ΦᵀΦ)⁻¹`, `B × B` row-major: `σ_d² G⁻¹` is the covariance of `ŵ_d` under white
    /// noise.
    pub fn g_inv(&self) -> &[f64] {
        &self.g_inv
    }

    /// `ln |ΦᵀΦ|`: `−(D/2) ln |G|` is the Jacobian from the coefficients of `Φ`'s orthonormal
    /// basis to the weights.
    pub fn log_det_g(&self) -> f64 {
        self.log_det_g
    }

    /// The rank of `Φ` over the scored rows.
    pub fn coarse_rank(&self) -> usize {
        self.coarse_rank
    }

    /// Whether the scored rows determine the segment's weights: `Φ` has full column rank `B`
    /// over them. Otherwise `ΦᵀΦ` is singular, the factorisation of the segment's density
    /// through its least-squares weights `ŵ` does not hold (its Jacobian `−(D/2) ln |ΦᵀΦ|`
    /// grows without bound as `ΦᵀΦ` loses rank), and a fine-shape model cannot score it.
    pub fn determines_weights(&self) -> bool {
        self.coarse_rank == self.phi.len()
    }

    /// `r`, the rank of `V`.
    pub fn fine_rank(&self) -> usize {
        self.fine_rank
    }

    /// The rows left to white noise alone, `m − rank Φ − r`.
    pub fn free_rows(&self) -> usize {
        self.rows - self.coarse_rank - self.fine_rank
    }

    /// The functions of the finer basis, `B_f`.
    pub fn fine_count(&self) -> usize {
        self.fine_gram.len().isqrt()
    }

    /// The [`SegmentStats`] of a segment whose scored rows are `shape(i, d)` (row `i` of
    /// [`Geometry::rows`], dimension `d` of `dims`).
    pub fn stats(&self, dims: usize, shape: impl Fn(usize, usize) -> f64) -> SegmentStats {
        let b = self.phi.len();
        let bf = self.fine_count();
        let mut out = SegmentStats {
            weights: vec![0.0; dims * b],
            fine_energy: vec![0.0; dims],
            fine_rhs: vec![0.0; dims * bf],
            rss: vec![0.0; dims],
        };
        let mut s = vec![0.0; self.rows];
        for d in 0..dims {
            s.iter_mut().enumerate().for_each(|(i, x)| *x = shape(i, d));
            let mut rhs: Vec<f64> = self.phi.iter().map(|column| dot(column, &s)).collect();
            solve_lower(&self.g_chol, b, &mut rhs, 1);
            solve_lower_transpose(&self.g_chol, b, &mut rhs, 1);
            out.weights[d * b..(d + 1) * b].copy_from_slice(&rhs);
            let coarse_energy: f64 = self.ortho[..self.coarse_rank]
                .iter()
                .map(|q| dot(q, &s).powi(2))
                .sum();
            let c: Vec<f64> = self.ortho[self.coarse_rank..]
                .iter()
                .map(|q| dot(q, &s))
                .collect();
            out.fine_energy[d] = dot(&c, &c);
            for (l, value) in out.fine_rhs[d * bf..(d + 1) * bf].iter_mut().enumerate() {
                *value = self.map.iter().zip(&c).map(|(row, x)| row[l] * x).sum();
            }
            out.rss[d] = (dot(&s, &s) - coarse_energy - out.fine_energy[d]).max(0.0);
        }
        out
    }
}

impl SegmentStats {
    /// `Σ_d [−((m − B − r)/2) ln 2πσ_d² − RSS_d / 2σ_d²] − (D/2) ln |G|`: the density of what
    /// neither basis represents, with the Jacobian of the weights (the first and last terms
    /// of the factorised density, the same under every primitive).
    pub fn remainder_log_density(&self, geometry: &Geometry, sigma2: &[f64]) -> f64 {
        let free = geometry.free_rows() as f64;
        sigma2
            .iter()
            .zip(&self.rss)
            .map(|(&s2, &rss)| -0.5 * free * (2.0 * PI * s2).ln() - 0.5 * rss / s2)
            .sum::<f64>()
            - 0.5 * sigma2.len() as f64 * geometry.log_det_g
    }
}

/// One primitive's fine part: `η_d` (`B_f` each), `β_d` and `a_d²` per dimension.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FinePart {
    /// `η`, dimension-major, `D·B_f`.
    pub eta: Vec<f64>,
    /// `β_d`: the amplitude loading.
    pub beta: Vec<f64>,
    /// `a_d²`: the misfit variance per sample.
    pub a2: Vec<f64>,
}

/// A segment in [`FinePart::fit`]: its statistics, its geometry and its weight.
#[derive(Debug, Clone, Copy)]
pub struct Member<'a> {
    /// The segment's statistics.
    pub stats: &'a SegmentStats,
    /// The geometry of its scored rows.
    pub geometry: &'a Geometry,
    /// Its weight (e.g. its posterior probability under the primitive).
    pub weight: f64,
}

/// `Σ_i w_i [−(r_i/2) ln 2π(m_i a² + σ²) − E_i / 2(m_i a² + σ²)]` for `(w_i, m_i, r_i, E_i)`
/// in `items`: the weighted log-likelihood of fine coefficients with residual energies `E_i`
/// at misfit `a²`.
pub fn misfit_value(items: &[(f64, f64, f64, f64)], sigma2: f64, a2: f64) -> f64 {
    items
        .iter()
        .map(|&(w, m, r, e)| {
            let v = m * a2 + sigma2;
            w * (-0.5 * r * (2.0 * PI * v).ln() - 0.5 * e / v)
        })
        .sum()
}

/// The `a² ≥ 0` that maximises [`misfit_value`] (golden section on `ln a²` over `σ² · [1e-10,
/// 1e10]` to a width of 1e-10, and `a² = 0`), and the maximum. The value has one maximum in
/// `a²` when every segment has the same `m`; otherwise the search finds a local one.
pub fn best_misfit(items: &[(f64, f64, f64, f64)], sigma2: f64) -> (f64, f64) {
    // Items of the same `(m, r)` share `v`: summed first (weights, and weighted energies as
    // their weighted mean), the value needs one logarithm per group, not per item.
    let mut groups = MisfitGroups::default();
    let group_of: Vec<usize> = items.iter().map(|&(_, m, r, _)| groups.of(m, r)).collect();
    groups.search(
        items
            .iter()
            .zip(&group_of)
            .map(|(&(w, _, _, e), &g)| (g, w, e)),
        sigma2,
    )
}

/// The `(m, r)` groups of [`best_misfit`]'s items, in order of first appearance: what
/// [`FinePart::fit`] computes once for all its iterations rather than in every search.
#[derive(Debug, Default)]
struct MisfitGroups {
    keys: Vec<(f64, f64)>,
    index: std::collections::HashMap<(u64, u64), usize>,
}

impl MisfitGroups {
    /// The group of an item with `(m, r)`, a new one at the end for a new pair.
    fn of(&mut self, m: f64, r: f64) -> usize {
        let keys = &mut self.keys;
        *self
            .index
            .entry((m.to_bits(), r.to_bits()))
            .or_insert_with(|| {
                keys.push((m, r));
                keys.len() - 1
            })
    }

    /// [`best_misfit`] of the items `(group, w, E)`, summed per group in their order.
    fn search(&self, items: impl Iterator<Item = (usize, f64, f64)>, sigma2: f64) -> (f64, f64) {
        let mut sums = vec![(0.0, 0.0); self.keys.len()];
        for (g, w, e) in items {
            sums[g].0 += w;
            sums[g].1 += w * e;
        }
        let grouped: Vec<(f64, f64, f64, f64)> = self
            .keys
            .iter()
            .zip(&sums)
            .filter(|(_, (w, _))| *w != 0.0)
            .map(|(&(m, r), &(w, we))| (w, m, r, we / w))
            .collect();
        golden_misfit(&grouped, sigma2)
    }
}

/// The middle of the bracket that golden-section search for a maximum of `f` on `[lo, hi]`
/// narrows to a width of `width` (one maximum inside, or a local one).
fn golden_section(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, width: f64) -> f64 {
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (hi - ratio * (hi - lo), lo + ratio * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    while hi - lo > width {
        if f1 < f2 {
            (lo, x1, f1) = (x1, x2, f2);
            x2 = lo + ratio * (hi - lo);
            f2 = f(x2);
        } else {
            (hi, x2, f2) = (x2, x1, f1);
            x1 = hi - ratio * (hi - lo);
            f1 = f(x1);
        }
    }
    0.5 * (lo + hi)
}

/// The search of [`best_misfit`] over items already grouped by `(m, r)`.
fn golden_misfit(items: &[(f64, f64, f64, f64)], sigma2: f64) -> (f64, f64) {
    let value = |a2: f64| misfit_value(items, sigma2, a2);
    let at = |x: f64| value(sigma2 * x.exp());
    // Down to a width of 1e-10 in `ln a²` (56 steps from 46): `a²` to a relative 1e-10,
    // beyond which the value, flat at its maximum, no longer changes.
    let x = golden_section(at, (1e-10f64).ln(), (1e10f64).ln(), 1e-10);
    let a2 = sigma2 * x.exp();
    let (inside, zero) = (value(a2), value(0.0));
    if zero >= inside {
        (0.0, zero)
    } else {
        (a2, inside)
    }
}

/// The settings of [`FinePart::fit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FineFit {
    /// Fit the amplitude loading `β` (otherwise `β = 0`).
    pub amplitude: bool,
    /// The most EM iterations over the amplitude `z`.
    pub max_iterations: usize,
    /// Stop when the log-likelihood changes by at most this, relative.
    pub tolerance: f64,
}

impl Default for FineFit {
    fn default() -> Self {
        FineFit {
            amplitude: true,
            max_iterations: 500,
            tolerance: 1e-10,
        }
    }
}

impl FinePart {
    /// The fine part that says nothing: `η = 0`, `β = 0`, `a² = 0` (the rest of the segment
    /// beyond `Φ` is white noise).
    pub fn zero(dims: usize, fine_count: usize) -> FinePart {
        FinePart {
            eta: vec![0.0; dims * fine_count],
            beta: vec![0.0; dims],
            a2: vec![0.0; dims],
        }
    }

    /// `‖M η_d‖² = η_dᵀ MᵀM η_d` per dimension `d`: all that [`FinePart::log_density`] needs
    /// of the geometry besides the segment, the same for every segment of that geometry.
    pub fn mean_energies(&self, geometry: &Geometry) -> Vec<f64> {
        let bf = geometry.fine_count();
        (0..self.beta.len())
            .map(|d| {
                let eta = &self.eta[d * bf..(d + 1) * bf];
                quad(eta, &geometry.fine_gram, eta)
            })
            .collect()
    }

    /// [`FinePart::mean_energies`] of every part of `parts` in one geometry, `[part][d]`: the
    /// columns `η_{k,d}` side by side as `H` (`B_f × K·D`), one matrix product `G H` with the
    /// geometry's `G = MᵀM`, then `η_{k,d}ᵀ (G H)_{k,d}` per column. The same values to
    /// rounding, at the speed of a matrix product rather than `K·D` scalar quadratic forms.
    pub fn mean_energies_of(parts: &[&FinePart], geometry: &Geometry) -> Vec<Vec<f64>> {
        use faer::linalg::matmul::matmul;
        use faer::{Accum, Mat, MatRef, Par};
        let bf = geometry.fine_count();
        let dims = parts.first().map_or(0, |part| part.beta.len());
        if bf == 0 || parts.is_empty() || dims == 0 {
            return parts
                .iter()
                .map(|part| vec![0.0; part.beta.len()])
                .collect();
        }
        let columns = Mat::from_fn(bf, parts.len() * dims, |i, j| {
            parts[j / dims].eta[(j % dims) * bf + i]
        });
        let gram = MatRef::from_row_major_slice(&geometry.fine_gram, bf, bf);
        let mut product = Mat::zeros(bf, parts.len() * dims);
        matmul(
            product.as_mut(),
            Accum::Replace,
            gram,
            columns.as_ref(),
            1.0,
            Par::Seq,
        );
        (0..parts.len())
            .map(|k| {
                (0..dims)
                    .map(|d| {
                        let j = k * dims + d;
                        (0..bf).map(|i| columns[(i, j)] * product[(i, j)]).sum()
                    })
                    .collect()
            })
            .collect()
    }

    /// `log N(Vᵀs | Mη, diag_d(m a_d² + σ_d²) + (β ⊙ Mη)(β ⊙ Mη)ᵀ)` of one segment (the
    /// middle term of the factorised density; Woodbury and the determinant lemma on the
    /// rank-one amplitude term), and the posterior mean and second moment of its `z`.
    pub fn log_density(
        &self,
        stats: &SegmentStats,
        geometry: &Geometry,
        sigma2: &[f64],
    ) -> (f64, f64, f64) {
        self.log_density_given(stats, geometry, sigma2, &self.mean_energies(geometry))
    }

    /// [`FinePart::log_density`] with the geometry's [`FinePart::mean_energies`] given (to
    /// compute them once per geometry rather than once per segment).
    pub fn log_density_given(
        &self,
        stats: &SegmentStats,
        geometry: &Geometry,
        sigma2: &[f64],
        mean_energies: &[f64],
    ) -> (f64, f64, f64) {
        let r = geometry.fine_rank as f64;
        let bf = geometry.fine_count();
        let (mut value, mut precision, mut numerator) = (0.0, 1.0, 0.0);
        for (d, &s2) in sigma2.iter().enumerate() {
            let v = geometry.rows as f64 * self.a2[d] + s2;
            let eta = &self.eta[d * bf..(d + 1) * bf];
            let mm = mean_energies[d];
            let ms = dot(eta, &stats.fine_rhs[d * bf..(d + 1) * bf]);
            let e2 = stats.fine_energy[d] - 2.0 * ms + mm;
            let beta = self.beta[d];
            precision += beta * beta * mm / v;
            numerator += beta * (ms - mm) / v;
            value += -0.5 * r * (2.0 * PI * v).ln() - 0.5 * e2 / v;
        }
        let z = numerator / precision;
        value += -0.5 * precision.ln() + 0.5 * precision * z * z;
        (value, z, z * z + 1.0 / precision)
    }

    /// The fine part of highest weighted log-likelihood `Σ_i w_i log N(Vᵀs_i | …)` over
    /// `members`, by EM over the amplitudes `z` (η, then β, then a², per dimension), from
    /// `start` (or from [`FinePart::zero`] with `β = 0.1` when fitting the amplitude): the
    /// weighted log-likelihood of the parameters returned, and those parameters. Every
    /// iteration raises the log-likelihood (a generalised EM), so a warm start with few
    /// iterations is an M-step of an outer EM.
    pub fn fit(
        members: &[Member<'_>],
        sigma2: &[f64],
        start: Option<FinePart>,
        settings: FineFit,
    ) -> (f64, FinePart) {
        let dims = sigma2.len();
        let Some(first) = members.first() else {
            return (0.0, start.unwrap_or_else(|| FinePart::zero(dims, 0)));
        };
        let bf = first.geometry.fine_count();
        // The z of the default start (η = 0) are all 0 and say nothing about β.
        let mut fresh_beta = start.is_none();
        let mut fine = start.unwrap_or_else(|| {
            let mut zero = FinePart::zero(dims, bf);
            if settings.amplitude {
                zero.beta.iter_mut().for_each(|b| *b = 0.1);
            }
            zero
        });
        if !settings.amplitude {
            fine.beta.iter_mut().for_each(|b| *b = 0.0);
        }
        // The members' geometries, in order of first appearance (deterministic): what depends
        // only on the geometry is computed once per geometry.
        let mut geometries: Vec<&Geometry> = Vec::new();
        let mut group_of = Vec::with_capacity(members.len());
        {
            let mut index: std::collections::HashMap<*const Geometry, usize> =
                std::collections::HashMap::new();
            for x in members {
                let group = *index
                    .entry(x.geometry as *const Geometry)
                    .or_insert_with(|| {
                        geometries.push(x.geometry);
                        geometries.len() - 1
                    });
                group_of.push(group);
            }
        }
        // The misfit search's `(m, r)` group of each geometry, once for every iteration (the
        // geometries are in the members' order of first appearance, so are the groups).
        let mut misfit_groups = MisfitGroups::default();
        let misfit_group_of_geometry: Vec<usize> = geometries
            .iter()
            .map(|g| misfit_groups.of(g.rows as f64, g.fine_rank as f64))
            .collect();
        // `‖M η_d‖²` per geometry and dimension, kept up to date as each `η_d` changes.
        let mut energies: Vec<Vec<f64>> =
            geometries.iter().map(|g| fine.mean_energies(g)).collect();
        let weighted = |fine: &FinePart, energies: &[Vec<f64>]| -> Vec<(f64, f64, f64)> {
            members
                .iter()
                .zip(&group_of)
                .map(|(x, &g)| fine.log_density_given(x.stats, x.geometry, sigma2, &energies[g]))
                .collect()
        };
        let total = |scored: &[(f64, f64, f64)]| -> f64 {
            members
                .iter()
                .zip(scored)
                .map(|(x, s)| x.weight * s.0)
                .sum()
        };
        let mut last = f64::NEG_INFINITY;
        for iteration in 0..settings.max_iterations {
            let scored = weighted(&fine, &energies);
            let log_lik = total(&scored);
            if iteration > 1
                && (log_lik - last).abs() <= settings.tolerance * log_lik.abs().max(1.0)
            {
                return (log_lik, fine);
            }
            last = log_lik;
            for d in 0..dims {
                // η given β and the posterior: Σ_i w_i E[(1 + βz)²] MᵀM η / v_i
                //   = Σ_i w_i E[1 + βz] Mᵀc / v_i.
                let beta = fine.beta[d];
                let mut rhs = vec![0.0; bf];
                // Σ_i second_i MᵢᵀMᵢ, summed per geometry first.
                let mut per_geometry = vec![0.0; geometries.len()];
                for ((x, &(_, z, z2)), &g) in members.iter().zip(&scored).zip(&group_of) {
                    let v = x.geometry.rows as f64 * fine.a2[d] + sigma2[d];
                    let first = x.weight * (1.0 + beta * z) / v;
                    per_geometry[g] += x.weight * (1.0 + 2.0 * beta * z + beta * beta * z2) / v;
                    rhs.iter_mut()
                        .zip(&x.stats.fine_rhs[d * bf..(d + 1) * bf])
                        .for_each(|(a, c)| *a += first * c);
                }
                let mut normal = vec![0.0; bf * bf];
                for (geometry, &second) in geometries.iter().zip(&per_geometry) {
                    normal
                        .iter_mut()
                        .zip(&geometry.fine_gram)
                        .for_each(|(a, g)| *a += second * g);
                }
                let trace: f64 = (0..bf).map(|i| normal[i * bf + i]).sum();
                (0..bf).for_each(|i| normal[i * bf + i] += 1e-12 * trace / bf as f64);
                // Without a fine part (every `r_i = 0`) `η` stays: nothing depends on it.
                if trace > 0.0 && cholesky_in_place(&mut normal, bf) {
                    solve_lower(&normal, bf, &mut rhs, 1);
                    solve_lower_transpose(&normal, bf, &mut rhs, 1);
                    fine.eta[d * bf..(d + 1) * bf].copy_from_slice(&rhs);
                }
                // `‖Mη‖²` and `ηᵀMᵀc` of every member, for β and a².
                let eta = &fine.eta[d * bf..(d + 1) * bf];
                let norms: Vec<f64> = geometries
                    .iter()
                    .map(|g| quad(eta, &g.fine_gram, eta))
                    .collect();
                for (energy, &norm) in energies.iter_mut().zip(&norms) {
                    energy[d] = norm;
                }
                let moments: Vec<(f64, f64)> = members
                    .iter()
                    .zip(&group_of)
                    .map(|(x, &g)| (norms[g], dot(eta, &x.stats.fine_rhs[d * bf..(d + 1) * bf])))
                    .collect();
                // β given η: weighted least squares of the residual on z Mη (not while the
                // z are those of η = 0, all 0).
                if settings.amplitude && !fresh_beta {
                    let (mut num, mut den) = (0.0, 0.0);
                    for ((x, &(_, z, z2)), &(mm, ms)) in members.iter().zip(&scored).zip(&moments) {
                        let v = x.geometry.rows as f64 * fine.a2[d] + sigma2[d];
                        num += x.weight * z * (ms - mm) / v;
                        den += x.weight * z2 * mm / v;
                    }
                    fine.beta[d] = if den > 0.0 { num / den } else { 0.0 };
                }
                // a² given η, β: the expected residual energies.
                let beta = fine.beta[d];
                let residuals = members
                    .iter()
                    .zip(&scored)
                    .zip(&moments)
                    .zip(&group_of)
                    .map(|(((x, &(_, z, z2)), &(mm, ms)), &g)| {
                        let first = 1.0 + beta * z;
                        let second = 1.0 + 2.0 * beta * z + beta * beta * z2;
                        let e2 = x.stats.fine_energy[d] - 2.0 * first * ms + second * mm;
                        (misfit_group_of_geometry[g], x.weight, e2.max(0.0))
                    });
                fine.a2[d] = misfit_groups.search(residuals, sigma2[d]).0;
            }
            fresh_beta = false;
        }
        // Not converged within the cap: the log-likelihood of the parameters returned.
        let log_lik = total(&weighted(&fine, &energies));
        (log_lik, fine)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn fewer_rows_than_functions_do_not_determine_the_weights() {
        let coarse = RbfBasis::new(8, 0.5).unwrap();
        let fine = RbfBasis::new(DEFAULT_FINE_COUNT, DEFAULT_FINE_WIDTH).unwrap();
        for (rows, determined) in [(2, false), (5, false), (7, false), (20, true), (60, true)] {
            let geometry = Geometry::of_rows(&coarse, &fine, rows + 1, 1..rows + 1);
            assert_eq!(geometry.rows(), rows);
            assert_eq!(geometry.determines_weights(), determined, "{rows} rows");
            assert_eq!(geometry.coarse_rank() == 8, determined, "{rows} rows");
        }
    }

    fn random_shape(dims: usize, m: usize, rng: &mut StdRng) -> Vec<Vec<f64>> {
        (0..dims)
            .map(|_| (0..m).map(|_| rng.random_range(-1.0..1.0)).collect())
            .collect()
    }

    /// The factorised density of one segment equals the dense Gaussian of all its `m·D`
    /// values with the same parameters.
    #[test]
    fn mean_energies_of_several_parts_are_the_norms_of_m_eta() {
        let mut rng = StdRng::seed_from_u64(8);
        let dims = 3;
        let coarse = RbfBasis::new(5, 0.5).unwrap();
        let fine = RbfBasis::new(11, 1.0).unwrap();
        let bf = fine.count();
        let phases: Vec<f64> = (1..=40).map(|t| t as f64 / 40.0).collect();
        let geometry = Geometry::new(&coarse, &fine, &phases);
        let parts: Vec<FinePart> = (0..4)
            .map(|_| FinePart {
                eta: (0..dims * bf)
                    .map(|_| rng.random_range(-1.0..1.0))
                    .collect(),
                beta: vec![0.0; dims],
                a2: vec![0.0; dims],
            })
            .collect();
        let refs: Vec<&FinePart> = parts.iter().collect();
        let many = FinePart::mean_energies_of(&refs, &geometry);
        for (part, energies) in parts.iter().zip(&many) {
            for d in 0..dims {
                // ‖M η_d‖² from the rows of M directly, not through MᵀM.
                let eta = &part.eta[d * bf..(d + 1) * bf];
                let expected: f64 = geometry.map.iter().map(|row| dot(row, eta).powi(2)).sum();
                assert!(
                    (energies[d] - expected).abs() < 1e-10 * (1.0 + expected),
                    "{} vs {expected}",
                    energies[d]
                );
                assert!(
                    (energies[d] - part.mean_energies(&geometry)[d]).abs()
                        < 1e-10 * (1.0 + expected)
                );
            }
        }
        assert!(FinePart::mean_energies_of(&[], &geometry).is_empty());
    }

    #[test]
    fn the_factorised_density_equals_the_dense_gaussian() {
        let mut rng = StdRng::seed_from_u64(3);
        let (dims, m) = (2, 45);
        let coarse = RbfBasis::new(5, 0.5).unwrap();
        let fine = RbfBasis::new(9, 1.0).unwrap();
        let (b, bf) = (coarse.count(), fine.count());
        let phases: Vec<f64> = (1..=m).map(|t| t as f64 / m as f64).collect();
        let shape = random_shape(dims, m, &mut rng);
        let geometry = Geometry::new(&coarse, &fine, &phases);
        let st = geometry.stats(dims, |i, d| shape[d][i]);
        let p = dims * b;
        let mu: Vec<f64> = (0..p).map(|_| rng.random_range(-1.0..1.0)).collect();
        let factor = Mat::from_fn(p, p, |_, _| rng.random_range(-0.5..0.5));
        let sigma = &factor * factor.transpose();
        let sigma2 = [0.3, 0.5];
        let params = FinePart {
            eta: (0..dims * bf)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect(),
            beta: vec![0.4, -0.7],
            a2: vec![0.02, 0.005],
        };
        // Factorised: coarse Gaussian, fine part, remainder with the Jacobian.
        let mut cov = vec![0.0; p * p];
        for i in 0..p {
            for j in 0..p {
                cov[i * p + j] = sigma[(i, j)];
            }
        }
        for (d, &s2) in sigma2.iter().enumerate() {
            for i in 0..b {
                for j in 0..b {
                    cov[(d * b + i) * p + d * b + j] += s2 * geometry.g_inv()[i * b + j];
                }
            }
        }
        let mut chol = cov.clone();
        assert!(cholesky_in_place(&mut chol, p));
        let mut r: Vec<f64> = st.weights.iter().zip(&mu).map(|(w, m)| w - m).collect();
        solve_lower(&chol, p, &mut r, 1);
        let coarse_part =
            -0.5 * (p as f64 * (2.0 * PI).ln() + dot(&r, &r)) - half_log_det(&chol, p);
        let factorised = coarse_part
            + params.log_density(&st, &geometry, &sigma2).0
            + st.remainder_log_density(&geometry, &sigma2);
        // Dense: mean Φμ_d + F⊥η_d, covariance ΦΣΦᵀ + (β ⊙ F⊥η)(β ⊙ F⊥η)ᵀ + m a² P_V + σ² I.
        let (phi_columns, f_columns) = (
            basis_columns(&coarse, &phases),
            basis_columns(&fine, &phases),
        );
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
        assert_eq!(kept.len(), geometry.fine_rank());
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
                let fine_mean: f64 = (0..bf)
                    .map(|j| f_perp[(i, j)] * params.eta[d * bf + j])
                    .sum();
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

    /// The misfit search finds the maximum of a fine grid, and `a² = 0` when the energies are
    /// below the noise.
    #[test]
    fn the_misfit_search_finds_the_grid_maximum() {
        let items = [
            (1.0, 40.0, 10.0, 3.0),
            (0.5, 60.0, 12.0, 8.0),
            (2.0, 30.0, 9.0, 1.5),
        ];
        let sigma2 = 0.01;
        let (a2, best) = best_misfit(&items, sigma2);
        let value = |a2: f64| misfit_value(&items, sigma2, a2);
        let grid = (0..20_000)
            .map(|i| value(1e-6 * 1.001f64.powi(i)))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(best >= grid - 1e-9 && a2 > 0.0);
        assert!((value(a2) - best).abs() < 1e-12);
        let quiet = [(1.0, 40.0, 10.0, 0.05), (1.0, 60.0, 12.0, 0.08)];
        assert_eq!(best_misfit(&quiet, sigma2).0, 0.0);
        // Items of the same length and rank are summed before the search: the same maximum
        // as the items one by one.
        let repeated: Vec<(f64, f64, f64, f64)> = (0..30)
            .map(|i| {
                let (m, r) = [(40.0, 10.0), (60.0, 12.0)][i % 2];
                (0.5 + (i % 3) as f64, m, r, 1.0 + 0.3 * i as f64)
            })
            .collect();
        let (a2, best) = best_misfit(&repeated, sigma2);
        let direct = misfit_value(&repeated, sigma2, a2);
        assert!(
            (direct - best).abs() < 1e-9 * best.abs(),
            "{direct} against {best}"
        );
        let grid = (0..20_000)
            .map(|i| misfit_value(&repeated, sigma2, 1e-6 * 1.001f64.powi(i)))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(best >= grid - 1e-9 * grid.abs());
    }

    /// Segments drawn from the model with gains varying by ±10 %, their statistics.
    fn amplitude_members(rng: &mut StdRng, count: usize) -> Vec<(Geometry, SegmentStats)> {
        let coarse = RbfBasis::new(4, 0.5).unwrap();
        let fine = RbfBasis::new(10, 1.0).unwrap();
        let bf = fine.count();
        let template: Vec<f64> = (0..bf).map(|j| (j as f64 * 0.9).sin()).collect();
        (0..count)
            .map(|_| {
                let m = rng.random_range(40..60);
                let phases: Vec<f64> = (1..=m).map(|t| t as f64 / m as f64).collect();
                let gain = 1.0 + 0.2 * (rng.random_range(0.0..1.0) - 0.5);
                let f = basis_columns(&fine, &phases);
                let shape: Vec<f64> = (0..m)
                    .map(|i| {
                        gain * (0..bf).map(|j| template[j] * f[j][i]).sum::<f64>()
                            + 1e-3 * rng.random_range(-1.0..1.0)
                    })
                    .collect();
                let geometry = Geometry::new(&coarse, &fine, &phases);
                let stats = geometry.stats(1, |i, _| shape[i]);
                (geometry, stats)
            })
            .collect()
    }

    fn members(
        items: &[(Geometry, SegmentStats)],
        weight: impl Fn(usize) -> f64,
    ) -> Vec<Member<'_>> {
        items
            .iter()
            .enumerate()
            .map(|(i, (geometry, stats))| Member {
                stats,
                geometry,
                weight: weight(i),
            })
            .collect()
    }

    /// The fit of the fine part recovers the amplitude loading of segments drawn from the
    /// model, and the amplitude raises the log-likelihood over `β = 0`.
    #[test]
    fn the_fine_fit_recovers_an_amplitude() {
        let mut rng = StdRng::seed_from_u64(11);
        let items = amplitude_members(&mut rng, 30);
        let all = members(&items, |_| 1.0);
        let sigma2 = [1e-6 / 3.0];
        let amplitude = FineFit::default();
        let (with, params) = FinePart::fit(&all, &sigma2, None, amplitude);
        let flat = FineFit {
            amplitude: false,
            ..amplitude
        };
        let (without, _) = FinePart::fit(&all, &sigma2, None, flat);
        // The gains vary by ±10 %: a loading of about 0.058 of the mean, either sign.
        assert!(with > without + 100.0, "{with} against {without}");
        assert!(
            (params.beta[0].abs() - 0.2 / 12f64.sqrt()).abs() < 0.02,
            "{:?}",
            params.beta
        );
        // The log-likelihood returned is that of the parameters returned.
        let direct: f64 = all
            .iter()
            .map(|x| params.log_density(x.stats, x.geometry, &sigma2).0)
            .sum();
        assert!((direct - with).abs() < 1e-9 * with.abs());
    }

    /// A weight of 2 is the member counted twice, a weight of 0 leaves it out; a warm start
    /// with one iteration does not lower the weighted log-likelihood.
    #[test]
    fn weights_count_members_and_warm_starts_climb() {
        let mut rng = StdRng::seed_from_u64(12);
        let items = amplitude_members(&mut rng, 12);
        let sigma2 = [1e-6 / 3.0];
        let settings = FineFit::default();
        let weighted = members(&items, |i| match i {
            0 => 2.0,
            1 => 0.0,
            _ => 1.0,
        });
        let mut repeated = members(&items, |_| 1.0);
        repeated.remove(1);
        repeated.push(repeated[0]);
        let (a, pa) = FinePart::fit(&weighted, &sigma2, None, settings);
        let (b, pb) = FinePart::fit(&repeated, &sigma2, None, settings);
        assert!((a - b).abs() < 1e-6 * a.abs(), "{a} against {b}");
        assert!((pa.beta[0] - pb.beta[0]).abs() < 1e-6, "{pa:?} {pb:?}");
        let short = FineFit {
            max_iterations: 3,
            ..settings
        };
        let (first, start) = FinePart::fit(&weighted, &sigma2, None, short);
        let one = FineFit {
            max_iterations: 1,
            ..settings
        };
        let (next, _) = FinePart::fit(&weighted, &sigma2, Some(start), one);
        assert!(next >= first - 1e-9 * first.abs(), "{next} below {first}");
    }
}
