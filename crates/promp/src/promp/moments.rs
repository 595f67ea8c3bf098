//! The per-step moments of a primitive, `y(z_t) ~ N(Φ_tᵀ μ, C_t)` with `C_t = Φ_tᵀ Σ Φ_t +
//! Σ_y` (paper, "Movement Primitive Representation", with the observation noise `Σ_y`), and
//! their Cholesky factors for the per-step likelihood (the unnumbered product before Eq. 3).
//!
//! Entry `(d, e)` of `C_t` is `φ_tᵀ Σ_{de} φ_t`, a quadratic form in the `B` features. Two
//! ways to evaluate it share one tile kernel:
//! - from any features, over the `B(B+1)/2` products `φ_b φ_c` ([`packed_blocks`]);
//! - from the features of the primitive's own [`RbfBasis`], over `2B − 1` products only
//!   ([`pair_blocks`]): for Gaussians with evenly spaced centres `c_b = b h` and one width
//!   `σ`, `ψ_b(z) ψ_c(z) = exp(−(b−c)²h²/(4σ²)) · exp(−(z − (b+c)h/2)²/σ²)`, so every product
//!   with the same `b + c = m` is a fixed multiple of the product of the pair nearest the
//!   diagonal, `φ_r φ_{m−r}` with `r = ⌊m/2⌋` (the normaliser of the basis cancels in the ratio).
//!
//! The steps are processed in tiles of [`TILE`]: the inner loops run over the steps of a tile
//! (contiguous, fixed length, so they vectorise) with one coefficient broadcast, and the
//! Cholesky factorisation runs over the steps of a tile at once too.

use faer::{Mat, MatRef};

use super::Promp;
use crate::basis::RbfBasis;
use crate::marginals::StepMarginals;

/// Steps per tile.
pub(crate) use crate::marginals::{Lanes, TILE};

/// The `B × B` blocks `Σ_{de}` (rows of dimension `d`, columns of dimension `e`) of a symmetric
/// `D·B × D·B` covariance for `e ≤ d`, in the order `(0,0), (1,0), (1,1), (2,0), …`, each
/// folded onto its packed upper triangle: `P[b,b] = Σ_{de}[b,b]` and
/// `P[b,c] = Σ_{de}[b,c] + Σ_{de}[c,b]` for `b < c` (row by row), so that
/// `φᵀ Σ_{de} φ = Σ_{b ≤ c} P[b,c] φ_b φ_c`. One column per block: `B(B+1)/2 × D(D+1)/2`.
pub(super) fn packed_blocks(covariance: MatRef<'_, f64>, dims: usize, size: usize) -> Mat<f64> {
    let triangle = size * (size + 1) / 2;
    let mut blocks = Mat::<f64>::zeros(triangle, dims * (dims + 1) / 2);
    let mut q = 0;
    for d in 0..dims {
        for e in 0..=d {
            let column = blocks.col_as_slice_mut(q);
            let mut k = 0;
            for b in 0..size {
                column[k] = covariance[(d * size + b, e * size + b)];
                k += 1;
                for c in (b + 1)..size {
                    column[k] = covariance[(d * size + b, e * size + c)]
                        + covariance[(d * size + c, e * size + b)];
                    k += 1;
                }
            }
            q += 1;
        }
    }
    blocks
}

/// [`packed_blocks`] folded onto the `2B − 1` sums `m = b + c` of an [`RbfBasis`] of width
/// `w` (in centre spacings): `T[m] = Σ_{b ≤ c, b+c=m} exp(−((c−b)² − (m mod 2))/(4w²)) P[b,c]`,
/// so that `φᵀ Σ_{de} φ = Σ_m T[m] φ_r φ_{m−r}`, `r = ⌊m/2⌋` (module docs). The exponent is
/// never positive: `c − b` has the parity of `m`. One column per block: `(2B−1) × D(D+1)/2`.
pub(super) fn pair_blocks(packed: MatRef<'_, f64>, basis: &RbfBasis) -> Mat<f64> {
    let size = basis.count();
    let width = basis.width();
    let mut blocks = Mat::<f64>::zeros(2 * size - 1, packed.ncols());
    for q in 0..packed.ncols() {
        let source = packed.col(q);
        let column = blocks.col_as_slice_mut(q);
        let mut k = 0;
        for b in 0..size {
            for c in b..size {
                let m = b + c;
                let gap = (c - b) as f64;
                let exponent = (gap * gap - (m % 2) as f64) / (4.0 * width * width);
                column[m] += (-exponent).exp() * source[k];
                k += 1;
            }
        }
    }
    blocks
}

/// Which products of the features the step covariances are evaluated from.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Products {
    /// `φ_b φ_c` for `b ≤ c`, with [`packed_blocks`]: any features.
    Outer,
    /// `φ_r φ_{m−r}` for `m = 0..2B−1`, with [`pair_blocks`]: the features of the primitive's
    /// own basis only.
    Pairs,
}

impl Promp {
    /// Calls `visit(start, len, means, covariances)` for every tile of [`TILE`] steps of the
    /// `n × B` `features`: `means[d][i] = (Φ_tᵀ μ)_d` and, with `products`,
    /// `covariances[q(d, e)][i] = (C_t)_{de}` for `e ≤ d`, `q(d, e) = d(d+1)/2 + e`, for the
    /// steps `t = start + i`, `i < len` (lanes past `len` hold zero features).
    #[inline(always)]
    fn for_each_tile<const FUSED: bool>(
        &self,
        features: MatRef<'_, f64>,
        products: Option<Products>,
        mut visit: impl FnMut(usize, usize, &[Lanes], &[Lanes]),
    ) {
        let (n, size, dims) = (features.nrows(), self.basis.count(), self.dims);
        let (blocks, count) = match products {
            None => (None, 0),
            Some(Products::Outer) => (Some(self.step_blocks.as_ref()), size * (size + 1) / 2),
            Some(Products::Pairs) => (Some(self.pair_blocks.as_ref()), 2 * size - 1),
        };
        let lower = dims * (dims + 1) / 2;
        let mut phi = vec![[0.0f64; TILE]; size];
        let mut terms = vec![[0.0f64; TILE]; count];
        let mut means = vec![[0.0f64; TILE]; dims];
        let mut covariances = vec![[0.0f64; TILE]; if blocks.is_some() { lower } else { 0 }];
        for start in (0..n).step_by(TILE) {
            let len = TILE.min(n - start);
            for (b, tile) in phi.iter_mut().enumerate() {
                let column = features.col(b);
                match column.try_as_col_major() {
                    Some(contiguous) if len == TILE => {
                        tile.copy_from_slice(&contiguous.as_slice()[start..start + TILE]);
                    }
                    _ => {
                        for (i, slot) in tile.iter_mut().enumerate() {
                            *slot = if i < len { column[start + i] } else { 0.0 };
                        }
                    }
                }
            }
            for (weights, slot) in self.mean.chunks_exact(size).zip(means.iter_mut()) {
                let mut acc = [0.0f64; TILE];
                for (&weight, tile) in weights.iter().zip(&phi) {
                    for (a, &p) in acc.iter_mut().zip(tile) {
                        *a = multiply_add::<FUSED>(weight, p, *a);
                    }
                }
                *slot = acc;
            }
            if let Some(blocks) = blocks {
                match products {
                    Some(Products::Pairs) => {
                        for (m, slot) in terms.iter_mut().enumerate() {
                            let (b, c) = (m / 2, m - m / 2);
                            for ((o, &x), &y) in slot.iter_mut().zip(&phi[b]).zip(&phi[c]) {
                                *o = x * y;
                            }
                        }
                    }
                    _ => {
                        let mut slots = terms.iter_mut();
                        for (b, tile_b) in phi.iter().enumerate() {
                            // `phi[b..]` first: zip stops on it without consuming an extra slot.
                            for (tile_c, slot) in phi[b..].iter().zip(slots.by_ref()) {
                                for ((o, &x), &y) in slot.iter_mut().zip(tile_b).zip(tile_c) {
                                    *o = x * y;
                                }
                            }
                        }
                    }
                }
                let mut q = 0;
                for d in 0..dims {
                    for e in 0..=d {
                        // A local accumulator, so that it stays in registers.
                        let mut acc = [0.0f64; TILE];
                        for (&weight, tile) in blocks.col(q).iter().zip(&terms) {
                            for (a, &u) in acc.iter_mut().zip(tile) {
                                *a = multiply_add::<FUSED>(weight, u, *a);
                            }
                        }
                        if d == e {
                            let noise = self.noise[d];
                            for a in acc.iter_mut() {
                                *a += noise;
                            }
                        }
                        covariances[q] = acc;
                        q += 1;
                    }
                }
            }
            visit(start, len, &means, &covariances);
        }
    }

    /// Per-step means `Φ_tᵀ μ` (`n × D`, row-major) and, if `with_covariances`, covariances
    /// `C_t = Φ_tᵀ Σ Φ_t + Σ_y` (`n` blocks `D × D`, row-major; else empty) from any `n × B`
    /// features (the `B(B+1)/2` products).
    pub(super) fn step_moments(
        &self,
        features: MatRef<'_, f64>,
        with_covariances: bool,
    ) -> (Vec<f64>, Vec<f64>) {
        let (n, dims) = (features.nrows(), self.dims);
        let mut means = vec![0.0; n * dims];
        let mut covariances = vec![0.0; if with_covariances { n * dims * dims } else { 0 }];
        let products = with_covariances.then_some(Products::Outer);
        self.for_each_tile::<false>(
            features,
            products,
            |start, len, tile_means, tile_covariances| {
                for i in 0..len {
                    let t = start + i;
                    for (d, lanes) in tile_means.iter().enumerate() {
                        means[t * dims + d] = lanes[i];
                    }
                    if with_covariances {
                        let block = &mut covariances[t * dims * dims..(t + 1) * dims * dims];
                        let mut q = 0;
                        for d in 0..dims {
                            for e in 0..=d {
                                block[d * dims + e] = tile_covariances[q][i];
                                block[e * dims + d] = tile_covariances[q][i];
                                q += 1;
                            }
                        }
                    }
                }
            },
        );
        (means, covariances)
    }

    /// The [`StepMarginals`] of the `n × B` `features` ([`StepMarginals::build`] factorises
    /// the covariances a tile at a time), with fused multiply-adds and the widest vectors the
    /// CPU has (AVX2 and FMA on x86-64, through `pulp`'s dispatch), else portable code.
    /// [`Products::Pairs`] only for features of the primitive's own basis.
    ///
    /// # Errors
    /// The first step whose covariance is not (numerically) positive definite.
    pub(super) fn step_marginals(
        &self,
        features: MatRef<'_, f64>,
        products: Products,
    ) -> std::result::Result<StepMarginals, usize> {
        pulp::Arch::new().dispatch(Kernel {
            promp: self,
            features,
            products,
        })
    }

    /// [`Self::step_marginals`] with (`FUSED`) or without fused multiply-adds.
    #[inline(always)]
    fn step_marginals_with<const FUSED: bool>(
        &self,
        features: MatRef<'_, f64>,
        products: Products,
    ) -> std::result::Result<StepMarginals, usize> {
        let mut builder = StepMarginals::build(self.dims, features.nrows());
        let mut failed: Option<usize> = None;
        self.for_each_tile::<FUSED>(
            features,
            Some(products),
            |start, len, means, covariances| {
                if failed.is_none() {
                    failed = builder.push::<FUSED>(start, len, means, covariances).err();
                }
            },
        );
        match failed {
            Some(t) => Err(t),
            None => Ok(builder.finish()),
        }
    }
}

/// [`Promp::step_marginals`] as an operation `pulp` compiles once per instruction set.
struct Kernel<'a> {
    promp: &'a Promp,
    features: MatRef<'a, f64>,
    products: Products,
}

impl pulp::WithSimd for Kernel<'_> {
    type Output = std::result::Result<StepMarginals, usize>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
        // Every vector instruction set pulp dispatches to has fused multiply-add.
        if S::IS_SCALAR {
            self.promp
                .step_marginals_with::<false>(self.features, self.products)
        } else {
            self.promp
                .step_marginals_with::<true>(self.features, self.products)
        }
    }
}

/// `w · u + a`, rounded once when `FUSED`.
#[inline(always)]
pub(crate) fn multiply_add<const FUSED: bool>(w: f64, u: f64, a: f64) -> f64 {
    if FUSED { w.mul_add(u, a) } else { a + w * u }
}
