//! The evidence of a primitive's fine mean `η` (beyond the paper): what integrating `η_d` out
//! under the prior `η_d ~ N(0, τ_d² I)` costs a fit, so that a primitive pays for its fine
//! mean by what its segments determine of it rather than `½ ln N` per value.
//!
//! Each segment's amplitude `z` is held at its posterior under the part (mean-field
//! variational Bayes): the expected log-likelihood in `η_d` is then exactly quadratic, with
//! precision `H = Σ_i w_i E[(1 + β_d z_i)²] MᵢᵀMᵢ / vᵢ` ([`FinePart::information`]), and the
//! dimensions separate. The fit's `η₀` is taken as its maximum, as the objective takes every
//! fitted parameter at the fit; integrating `η_d` out under the prior then costs, in the
//! eigenbasis of `H` (eigenvalues `λ_j`, `e_j` the coordinates of `η₀`),
//!
//! `ℓ(η₀) − ln p(Y) = Σ_j [½ ln(1 + τ² λ_j) + ½ λ_j e_j² / (1 + τ² λ_j)]` ([`occam`]),
//!
//! exact without the amplitude at the maximum-likelihood `η₀` (the log-likelihood is then
//! quadratic in `η_d`). Two alternatives split true classes where this does not
//! (`docs/experiments.md`, "The fine means by their evidence"): the observed information
//! (smaller by the variance of the amplitude's contribution; the Laplace approximation), and
//! the slope of the log-likelihood at `η₀` (which credits each class with `η` refitted to its
//! most probable segments while the rest of the fit stays).

use super::{FinePart, Member, golden_section};
use crate::error::Error;

/// One eigendirection `u_j` of a dimension's [`FinePart::information`]: what [`occam`] needs
/// of it, for any prior variance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Direction {
    /// `λ_j ≥ 0`, the precision along `u_j`.
    pub curvature: f64,
    /// `e_j = u_jᵀ η₀`: where the part's `η_d` lies along it.
    pub position: f64,
}

impl FinePart {
    /// Per dimension the precision of the expected log-likelihood in `η_d` with each
    /// segment's amplitude at its posterior under this part (the module's `H`, `B_f × B_f`,
    /// row-major): `H = Σ_i w_i E[(1 + β_d z_i)²] MᵢᵀMᵢ / (mᵢ a_d² + σ_d²)`. Without an
    /// amplitude (`β = 0`) it is minus the log-likelihood's Hessian.
    pub fn information(&self, members: &[Member<'_>], sigma2: &[f64]) -> Vec<Vec<f64>> {
        let bf = members.first().map_or(0, |x| x.geometry.fine_count());
        let mut out = vec![vec![0.0; bf * bf]; sigma2.len()];
        for x in members {
            let (_, z, z2) = self.log_density(x.stats, x.geometry, sigma2);
            for (d, hessian) in out.iter_mut().enumerate() {
                let beta = self.beta[d];
                let v = x.geometry.rows as f64 * self.a2[d] + sigma2[d];
                let scale = x.weight * (1.0 + 2.0 * beta * z + beta * beta * z2) / v;
                hessian
                    .iter_mut()
                    .zip(&x.geometry.fine_gram)
                    .for_each(|(h, g)| *h += scale * g);
            }
        }
        out
    }

    /// Per dimension, the eigendirections of [`FinePart::information`] as [`Direction`]s.
    ///
    /// # Errors
    /// [`Error::NonFinite`] when the information is not finite, and
    /// [`Error::NotPositiveDefinite`] (naming the dimension) when its eigendecomposition fails.
    pub fn information_spectra(
        &self,
        members: &[Member<'_>],
        sigma2: &[f64],
    ) -> Result<Vec<Vec<Direction>>, Error> {
        let infos = self.information(members, sigma2);
        infos
            .iter()
            .enumerate()
            .map(|(d, hessian)| {
                if let Some((i, &value)) = hessian.iter().enumerate().find(|(_, v)| !v.is_finite())
                {
                    return Err(Error::NonFinite {
                        what: "the fine mean's information",
                        row: d,
                        column: i,
                        value,
                    });
                }
                let bf = hessian.len().isqrt();
                if bf == 0 {
                    return Ok(Vec::new());
                }
                let matrix = faer::Mat::from_fn(bf, bf, |i, j| {
                    0.5 * (hessian[i * bf + j] + hessian[j * bf + i])
                });
                let eigen = matrix.self_adjoint_eigen(faer::Side::Lower).map_err(|_| {
                    Error::NotPositiveDefinite {
                        what: "the fine mean's information",
                        index: Some(d),
                    }
                })?;
                let eta = &self.eta[d * bf..(d + 1) * bf];
                Ok((0..bf)
                    .map(|j| {
                        let u = eigen.U().col(j);
                        Direction {
                            curvature: eigen.S()[j].max(0.0),
                            position: (0..bf).map(|i| u[i] * eta[i]).sum(),
                        }
                    })
                    .collect())
            })
            .collect()
    }
}

/// `ℓ(η₀) − ln p(Y)` of one dimension for the prior variance `tau2` (the module's equation):
/// what integrating `η_d` out of a fit at `η₀` costs. A direction the segments say little
/// about (`τ² λ_j ≪ 1`) costs almost nothing; a well-determined one about
/// `½ ln(τ² λ_j) + e_j² / 2τ²`.
pub fn occam(spectrum: &[Direction], tau2: f64) -> f64 {
    spectrum
        .iter()
        .map(|direction| {
            let (curvature, position) = (direction.curvature, direction.position);
            0.5 * (tau2 * curvature).ln_1p()
                + 0.5 * curvature * position * position / (1.0 + tau2 * curvature)
        })
        .sum()
}

/// The least total [`occam`] of several primitives' spectra in one dimension over the prior
/// variance `τ²` they share (empirical Bayes), and that `τ²`: a grid over `ln τ²` in steps of
/// 0.25 across 24 decades around the mean `e_j²` of the directions with information, refined
/// by golden section between the best point's neighbours to a width of 1e-8 (each direction's
/// cost has one minimum, at `τ² = e_j² − 1/λ_j` or at 0). No direction with information:
/// cost 0 at `τ² = 1`.
pub fn eta_occam(spectra: &[&[Direction]]) -> (f64, f64) {
    let total = |ln_tau2: f64| -> f64 { spectra.iter().map(|s| occam(s, ln_tau2.exp())).sum() };
    let (sum, count) = spectra
        .iter()
        .flat_map(|s| s.iter())
        .filter(|direction| direction.curvature > 0.0)
        .fold((0.0_f64, 0.0_f64), |(sum, count), direction| {
            (sum + direction.position * direction.position, count + 1.0)
        });
    if count == 0.0 {
        return (total(0.0), 1.0);
    }
    let centre = (sum / count).max(f64::MIN_POSITIVE).ln();
    let span = 12.0 * std::f64::consts::LN_10;
    let steps = (2.0 * span / 0.25) as usize;
    let grid: Vec<f64> = (0..=steps)
        .map(|i| centre - span + i as f64 * 0.25)
        .collect();
    let values: Vec<f64> = grid.iter().map(|&x| total(x)).collect();
    let best = (0..grid.len())
        .min_by(|&a, &b| values[a].total_cmp(&values[b]))
        .expect("a grid");
    let (lo, hi) = (
        grid[best.saturating_sub(1)],
        grid[(best + 1).min(grid.len() - 1)],
    );
    let x = golden_section(|x| -total(x), lo, hi, 1e-8);
    let refined = total(x);
    if refined <= values[best] {
        (refined, x.exp())
    } else {
        (values[best], grid[best].exp())
    }
}

/// The fine means' total cost of a library: [`eta_occam`] of every dimension, each with its
/// own prior variance shared by the primitives. `spectra` holds per primitive its
/// [`FinePart::information_spectra`] (one spectrum per dimension).
pub fn library_occam(spectra: &[Vec<Vec<Direction>>]) -> f64 {
    let dims = spectra.first().map_or(0, Vec::len);
    (0..dims)
        .map(|d| {
            let of_d: Vec<&[Direction]> = spectra.iter().map(|s| s[d].as_slice()).collect();
            eta_occam(&of_d).0
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::super::{Geometry, SegmentStats, basis_columns, dot};
    use super::*;
    use crate::basis::RbfBasis;
    use crate::linalg::{cholesky_in_place, half_log_det, solve_lower};
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};
    use std::f64::consts::PI;

    /// The tests' coarse basis (4 functions) and finer basis (8).
    fn bases() -> (RbfBasis, RbfBasis) {
        (
            RbfBasis::new(4, 0.5).unwrap(),
            RbfBasis::new(8, 1.0).unwrap(),
        )
    }

    /// Segments of two dimensions drawn with a gain on a fine shape, their values per
    /// dimension, geometries and statistics.
    fn segments(
        rng: &mut StdRng,
        count: usize,
        coarse: &RbfBasis,
        fine: &RbfBasis,
    ) -> Vec<(Vec<Vec<f64>>, Geometry, SegmentStats)> {
        let bf = fine.count();
        let shapes: [Vec<f64>; 2] = [
            (0..bf).map(|j| (j as f64 * 0.7).cos()).collect(),
            (0..bf).map(|j| (j as f64 * 0.4).sin()).collect(),
        ];
        (0..count)
            .map(|_| {
                let m = rng.random_range(25..45);
                let phases: Vec<f64> = (1..=m).map(|t| t as f64 / m as f64).collect();
                let geometry = Geometry::new(coarse, fine, &phases);
                let f = basis_columns(fine, &phases);
                let gain = 1.0 + 0.3 * rng.random_range(-1.0..1.0);
                let values: Vec<Vec<f64>> = shapes
                    .iter()
                    .map(|shape| {
                        (0..m)
                            .map(|i| {
                                gain * (0..bf).map(|j| f[j][i] * shape[j]).sum::<f64>()
                                    + 0.05 * rng.random_range(-1.0..1.0)
                            })
                            .collect()
                    })
                    .collect();
                let stats = geometry.stats(2, |i, d| values[d][i]);
                (values, geometry, stats)
            })
            .collect()
    }

    fn members(
        items: &[(Vec<Vec<f64>>, Geometry, SegmentStats)],
        weight: impl Fn(usize) -> f64,
    ) -> Vec<Member<'_>> {
        items
            .iter()
            .enumerate()
            .map(|(i, (_, geometry, stats))| Member {
                stats,
                geometry,
                weight: weight(i),
            })
            .collect()
    }

    /// With an amplitude, away from the maximum and with weights, `H` is minus the Hessian of
    /// the expected log-likelihood with the amplitudes' posteriors held at `η₀`'s, written out
    /// from the segments' energies and the rows of `M` (central differences).
    #[test]
    fn the_information_is_the_expected_precision_with_an_amplitude() {
        let mut rng = StdRng::seed_from_u64(21);
        let (coarse, fine) = bases();
        let items = segments(&mut rng, 6, &coarse, &fine);
        let all = members(&items, |i| 0.5 + 0.25 * i as f64);
        let sigma2 = [2e-4, 5e-4];
        let bf = fine.count();
        let part = FinePart {
            eta: (0..2 * bf).map(|_| rng.random_range(-1.0..1.0)).collect(),
            beta: vec![0.4, -0.3],
            a2: vec![3e-5, 1e-5],
        };
        // The amplitudes' posterior moments at η₀, held fixed.
        let moments: Vec<(f64, f64)> = all
            .iter()
            .map(|x| {
                let (_, z, z2) = part.log_density(x.stats, x.geometry, &sigma2);
                (z, z2)
            })
            .collect();
        let expected = |p: &FinePart, d: usize| -> f64 {
            all.iter()
                .zip(&moments)
                .map(|(x, &(z, z2))| {
                    let v = x.geometry.rows as f64 * p.a2[d] + sigma2[d];
                    let eta = &p.eta[d * bf..(d + 1) * bf];
                    let first = 1.0 + p.beta[d] * z;
                    let second = 1.0 + 2.0 * p.beta[d] * z + p.beta[d] * p.beta[d] * z2;
                    let along = dot(eta, &x.stats.fine_rhs[d * bf..(d + 1) * bf]);
                    let energy: f64 = x.geometry.map.iter().map(|row| dot(row, eta).powi(2)).sum();
                    x.weight * -(x.stats.fine_energy[d] - 2.0 * first * along + second * energy)
                        / (2.0 * v)
                })
                .sum()
        };
        let infos = part.information(&all, &sigma2);
        for (d, hessian) in infos.iter().enumerate() {
            let scale = hessian.iter().fold(0.0_f64, |m, &v| m.max(v.abs()));
            let h = 1e-3 / scale.sqrt();
            let shifted = |steps: &[(usize, f64)]| {
                let mut p = part.clone();
                for &(i, step) in steps {
                    p.eta[d * bf + i] += step;
                }
                expected(&p, d)
            };
            for i in 0..bf {
                for j in 0..bf {
                    let second = (shifted(&[(i, h), (j, h)])
                        - shifted(&[(i, h), (j, -h)])
                        - shifted(&[(i, -h), (j, h)])
                        + shifted(&[(i, -h), (j, -h)]))
                        / (4.0 * h * h);
                    assert!(
                        (-second - hessian[i * bf + j]).abs() < 1e-6 * scale,
                        "dimension {d}, ({i}, {j}): {} against {}",
                        -second,
                        hessian[i * bf + j]
                    );
                }
            }
        }
    }

    /// Without an amplitude, at the maximum-likelihood `η₀`, the log-likelihood minus
    /// [`occam`] is the exact log evidence with `η_d ~ N(0, τ_d² I)` integrated out: per
    /// dimension the dense Gaussian of every segment's fine coordinates `cᵢ = Vᵢᵀsᵢ` stacked,
    /// covariance `τ² M Mᵀ + diag(mᵢ a² + σ²)`. And [`eta_occam`] finds the least cost over
    /// `τ²`.
    #[test]
    fn occam_is_the_exact_evidence_of_eta_without_an_amplitude() {
        let mut rng = StdRng::seed_from_u64(14);
        let (coarse, fine) = bases();
        let items = segments(&mut rng, 5, &coarse, &fine);
        let all = members(&items, |_| 1.0);
        let sigma2 = [2e-4, 6e-4];
        let bf = fine.count();
        let mut part = FinePart {
            eta: vec![0.0; 2 * bf],
            beta: vec![0.0, 0.0],
            a2: vec![3e-5, 1e-5],
        };
        // η̂_d from the normal equations H η = Σᵢ Mᵢᵀcᵢ / vᵢ by the pseudo-inverse (the
        // directions of F within Φ's span are in H's null space).
        for (d, hessian) in part.information(&all, &sigma2).iter().enumerate() {
            let rhs: Vec<f64> = (0..bf)
                .map(|j| {
                    all.iter()
                        .map(|x| {
                            x.stats.fine_rhs[d * bf + j]
                                / (x.geometry.rows as f64 * part.a2[d] + sigma2[d])
                        })
                        .sum()
                })
                .collect();
            let eigen = faer::Mat::from_fn(bf, bf, |i, j| hessian[i * bf + j])
                .self_adjoint_eigen(faer::Side::Lower)
                .unwrap();
            let largest = eigen.S()[bf - 1];
            for i in 0..bf {
                part.eta[d * bf + i] = (0..bf)
                    .filter(|&j| eigen.S()[j] > 1e-10 * largest)
                    .map(|j| {
                        let u = eigen.U().col(j);
                        let along: f64 = (0..bf).map(|l| u[l] * rhs[l]).sum();
                        u[i] * along / eigen.S()[j]
                    })
                    .sum();
            }
        }
        let fit: f64 = all
            .iter()
            .map(|x| part.log_density(x.stats, x.geometry, &sigma2).0)
            .sum();
        let spectra = part.information_spectra(&all, &sigma2).unwrap();
        let taus = [0.01, 1.0, 30.0];
        for (tau2, tau2_other) in taus.iter().zip(taus.iter().rev()) {
            let mut dense = 0.0;
            for (d, &tau2) in [*tau2, *tau2_other].iter().enumerate() {
                // Every segment's fine coordinates from its values, with the rows of its M.
                let (mut c, mut rows_of_m, mut variances) = (Vec::new(), Vec::new(), Vec::new());
                for (values, geometry, _) in &items {
                    let v = geometry.rows as f64 * part.a2[d] + sigma2[d];
                    for (q, row) in geometry.ortho[geometry.coarse_rank..]
                        .iter()
                        .zip(&geometry.map)
                    {
                        c.push(dot(q, &values[d]));
                        rows_of_m.push(row.clone());
                        variances.push(v);
                    }
                }
                let n = c.len();
                let mut cov = vec![0.0; n * n];
                for i in 0..n {
                    for j in 0..n {
                        cov[i * n + j] = tau2 * dot(&rows_of_m[i], &rows_of_m[j]);
                    }
                    cov[i * n + i] += variances[i];
                }
                assert!(cholesky_in_place(&mut cov, n));
                let mut x = c.clone();
                solve_lower(&cov, n, &mut x, 1);
                dense += -0.5 * (n as f64 * (2.0 * PI).ln() + dot(&x, &x)) - half_log_det(&cov, n);
            }
            let factored = fit - occam(&spectra[0], *tau2) - occam(&spectra[1], *tau2_other);
            assert!(
                (dense - factored).abs() < 1e-8 * dense.abs().max(1.0),
                "τ² {tau2}, {tau2_other}: dense {dense}, fit − occam {factored}"
            );
        }
        // The shared τ² is the grid's best, refined.
        let other = part.information_spectra(&all[..2], &sigma2).unwrap();
        let both = [spectra[0].as_slice(), other[0].as_slice()];
        let (least, tau2) = eta_occam(&both);
        let at = |t: f64| occam(&spectra[0], t) + occam(&other[0], t);
        assert!((at(tau2) - least).abs() < 1e-9 * least.abs().max(1.0));
        for i in 0..400 {
            let t = 1e-6 * 1.05f64.powi(i);
            assert!(least <= at(t) + 1e-9 * least.abs().max(1.0), "τ² {t}");
        }
        assert_eq!(eta_occam(&[]), (0.0, 1.0));
    }

    /// A NaN in a segment's statistics is a typed error, not a cost.
    #[test]
    fn a_non_finite_information_is_an_error() {
        let mut rng = StdRng::seed_from_u64(5);
        let (coarse, fine) = bases();
        let mut items = segments(&mut rng, 3, &coarse, &fine);
        items[1].2.fine_rhs[fine.count() + 2] = f64::NAN;
        let all = members(&items, |_| 1.0);
        let part = FinePart {
            eta: vec![0.1; 2 * fine.count()],
            beta: vec![0.0, 0.0],
            a2: vec![1e-5, 1e-5],
        };
        match part.information_spectra(&all, &[2e-4, 2e-4]) {
            Err(Error::NonFinite { .. }) => {}
            other => panic!("expected a non-finite error, got {other:?}"),
        }
    }

    #[test]
    fn the_library_cost_gives_each_dimension_its_own_prior_variance() {
        // Two primitives, two dimensions on very different scales: one τ² per dimension
        // costs less than any shared by both, and the total is the dimensions' own searches.
        let direction = |curvature, position| Direction {
            curvature,
            position,
        };
        let spectra = vec![
            vec![
                vec![direction(50.0, 0.3), direction(2.0, -0.1)],
                vec![direction(40.0, 30.0)],
            ],
            vec![
                vec![direction(80.0, -0.2)],
                vec![direction(10.0, 25.0), direction(0.0, 4.0)],
            ],
        ];
        let per_dimension: Vec<(f64, f64)> = (0..2)
            .map(|d| {
                let of_d: Vec<&[Direction]> = spectra
                    .iter()
                    .map(|s: &Vec<Vec<Direction>>| s[d].as_slice())
                    .collect();
                eta_occam(&of_d)
            })
            .collect();
        let total = library_occam(&spectra);
        assert_eq!(total, per_dimension[0].0 + per_dimension[1].0);
        let shared = |tau2: f64| -> f64 {
            spectra
                .iter()
                .flat_map(|s| s.iter())
                .map(|spectrum| occam(spectrum, tau2))
                .sum()
        };
        for tau2 in [per_dimension[0].1, per_dimension[1].1, 1.0] {
            assert!(
                total < shared(tau2),
                "τ² {tau2}: {total} ≥ {}",
                shared(tau2)
            );
        }
        assert_eq!(library_occam(&[]), 0.0);
    }
}
