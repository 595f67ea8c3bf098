//! `cargo xtask objective-check` (issue 18): does a candidate objective rank a task's true
//! segmentation above the answers of the per-step and the fine-shape defaults and above the
//! truth's own perturbations (a class split in two or merged with another, two consecutive
//! classes joined, a class divided in time)? Each labelled segmentation is scored with its own
//! parameters (fitted, or for the coarse weights integrated out), so the table compares models
//! of the data, not searches.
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
//!
//! The last column adds a time warp per segment: both bases are read at `g(t / (n − 1))`, one
//! of [`WARPS`] under a uniform prior, chosen per segment as a label is (the classification
//! likelihood: `− ln |WARPS|` per segment). Each warp gives a density of the segment's
//! values, so no Jacobian enters. Findings: `docs/experiments.md`, "Time warps per segment".
//!
//! The column after it is the amplitude column with every `η_{k,d}` integrated out too, under
//! `N(0, τ_d² I)` with one `τ_d²` per dimension chosen by the evidence
//! ([`promp::fine::eta_occam`], what the fine-shape EM's objective charges since session 23),
//! in place of `½ ln N` per value of `η`. Findings: `docs/experiments.md`, "The fine means
//! by their evidence".

use crate::tasks;
use datasets::Task;
use mixture::{PooledMember, pooled_prior};
use promp::RbfBasis;
use promp::fine::{Direction, FineFit, FinePart, Geometry, Member, SegmentStats};
use std::collections::HashMap;
use std::f64::consts::PI;
use std::path::PathBuf;

/// Functions of the finer basis `F`.
const FINE_COUNT: usize = promp::fine::DEFAULT_FINE_COUNT;
/// Width of `F`'s functions relative to their spacing.
const FINE_WIDTH: f64 = promp::fine::DEFAULT_FINE_WIDTH;

/// One segment of a labelled segmentation: trajectory, rows `start ..= end`, label.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct Seg {
    traj: usize,
    start: usize,
    end: usize,
    label: usize,
}

/// What the model needs of one segment, whatever its label: its geometry, statistics and
/// duration.
struct Stats {
    geometry: Geometry,
    stats: SegmentStats,
    /// Sample intervals (`end − start`): durations in samples, so that no segmentation gains or
    /// loses `ln dt` per segment by the sampling interval's unit.
    duration: f64,
}

impl Stats {
    /// `ŵ`, `D·B`, dimension-major.
    fn w(&self) -> &[f64] {
        &self.stats.weights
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
    warped_stats(trajectory, start, end, coarse, fine, (0.0, 0.0))
}

/// The time warps `(a, b)` of [`Model::Warped`] ([`warp_phase`]): `a` moves the middle of a
/// segment by `a / 4` of its duration, `b` its first and last thirds against each other; the
/// identity first.
const WARPS: [(f64, f64); 15] = [
    (0.0, 0.0),
    (-0.5, 0.0),
    (0.5, 0.0),
    (-0.25, 0.0),
    (0.25, 0.0),
    (0.0, -0.4),
    (-0.5, -0.4),
    (0.5, -0.4),
    (-0.25, -0.4),
    (0.25, -0.4),
    (0.0, 0.4),
    (-0.5, 0.4),
    (0.5, 0.4),
    (-0.25, 0.4),
    (0.25, 0.4),
];

/// `g(z) = z + a z (1 − z) + b z (1 − z)(2z − 1)` of the warp `(a, b)`: 0 and 1 stay, and
/// for every warp of [`WARPS`] it increases (`g′ ≥ 0.1` on `[0, 1]`).
fn warp_phase(z: f64, (a, b): (f64, f64)) -> f64 {
    z + a * z * (1.0 - z) + b * z * (1.0 - z) * (2.0 * z - 1.0)
}

/// [`stats`] with both bases read at the warped phases `g_a(t / (n − 1))` ([`WARPS`]).
fn warped_stats(
    trajectory: &probs::Trajectory,
    start: usize,
    end: usize,
    coarse: &RbfBasis,
    fine: &RbfBasis,
    warp: (f64, f64),
) -> Stats {
    let data = trajectory.data.as_ref();
    let n = end - start + 1;
    let phases: Vec<f64> = (1..n)
        .map(|t| warp_phase(promp::phase(t, n), warp))
        .collect();
    let geometry = Geometry::new(coarse, fine, &phases);
    let stats = geometry.stats(data.ncols(), |i, d| {
        data[(start + 1 + i, d)] - data[(start, d)]
    });
    Stats {
        geometry,
        stats,
        duration: (end - start) as f64,
    }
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
    /// [`Model::Amplitude`] with a time warp per segment, one of [`WARPS`] under a uniform
    /// prior, chosen as the labels are (the classification likelihood, `− ln |WARPS|` per
    /// segment).
    Warped,
    /// [`Model::Amplitude`] with every `η_{k,d}` integrated out under `N(0, τ_d² I)`, one
    /// `τ_d²` per dimension shared by the primitives and chosen by the evidence (empirical
    /// Bayes, as the coarse weights' prior is): [`promp::fine::eta_occam`] in place of `½ ln N` per
    /// value of `η`.
    Evidence,
}

const MODELS: [Model; 5] = [
    Model::WeightSpace,
    Model::FineMean,
    Model::Amplitude,
    Model::Warped,
    Model::Evidence,
];

/// The segments of one class as members of weight 1 for [`FinePart::fit`].
fn fine_members<'a>(members: &[&'a Stats]) -> Vec<Member<'a>> {
    members
        .iter()
        .map(|st| Member {
            stats: &st.stats,
            geometry: &st.geometry,
            weight: 1.0,
        })
        .collect()
}

/// The maximum-likelihood fine part of one primitive from its segments `members` (without
/// `amplitude`, `β = 0`): its log-likelihood.
fn fit_fine(members: &[&Stats], sigma2: &[f64], amplitude: bool) -> f64 {
    let members = fine_members(members);
    let settings = FineFit {
        amplitude,
        ..FineFit::default()
    };
    FinePart::fit(&members, sigma2, None, settings).0
}

/// The maximum-likelihood fine part of one primitive with the amplitude: its log-likelihood
/// and its [`FinePart::information_spectra`].
fn fit_fine_spectrum(members: &[&Stats], sigma2: &[f64]) -> (f64, Vec<Vec<Direction>>) {
    let members = fine_members(members);
    let (log_lik, part) = FinePart::fit(&members, sigma2, None, FineFit::default());
    let spectra = part
        .information_spectra(&members, sigma2)
        .expect("the fine fit of finite segments is finite");
    (log_lik, spectra)
}

/// `Σ_k log p(Ŵ_k)`: every class's coarse weights by their evidence under the shared
/// empirical-Bayes prior of [`pooled_prior`]; the total and its `f`.
fn coarse_evidence(classes: &[Vec<&Stats>], sigma2: &[f64]) -> (f64, f64) {
    let members: Vec<Vec<PooledMember<'_>>> = classes
        .iter()
        .map(|class| {
            class
                .iter()
                .map(|s| PooledMember {
                    point: s.w(),
                    g_inv: s.geometry.g_inv(),
                    weight: 1.0,
                })
                .collect()
        })
        .collect();
    let chosen = pooled_prior(&members, sigma2)
        .expect("the pooled scatter plus the projection noise is definite");
    (chosen.evidence, chosen.factor)
}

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
/// likelihood (`N` segments) — under [`Model::Evidence`] the fine means by their Occam factors
/// instead ([`promp::fine::eta_occam`]); `None` when a segment has fewer scored rows than the
/// basis has functions.
fn score(
    segmentation: &[Seg],
    cache: &HashMap<(usize, usize, usize), Stats>,
    warped: &HashMap<(usize, usize, usize), Vec<Stats>>,
    model: Model,
) -> Option<Scored> {
    if segmentation.iter().any(|s| {
        let st = &cache[&(s.traj, s.start, s.end)];
        st.geometry.coarse_rank() * st.stats.rss.len() < st.w().len()
    }) {
        return None;
    }
    if model == Model::Warped {
        return score_warped(segmentation, cache, warped);
    }
    let get = |s: &Seg| &cache[&(s.traj, s.start, s.end)];
    score_with(segmentation, cache, model, &get)
}

/// The remainder's rows of a segment (with what `V` carries unless `with_fine`) and its
/// energy in dimension `d`.
fn free_rows(st: &Stats, with_fine: bool) -> f64 {
    let g = &st.geometry;
    (g.rows() - g.coarse_rank() - if with_fine { g.fine_rank() } else { 0 }) as f64
}

fn remainder_energy(st: &Stats, d: usize, with_fine: bool) -> f64 {
    st.stats.rss[d]
        + if with_fine {
            0.0
        } else {
            st.stats.fine_energy[d]
        }
}

/// `σ²` of the remainder at maximum likelihood: its energy per row in each dimension.
fn remainder_noise<'a>(
    segmentation: &[Seg],
    get: &dyn Fn(&Seg) -> &'a Stats,
    with_fine: bool,
) -> Vec<f64> {
    let dims = get(&segmentation[0]).stats.rss.len();
    let white_dims: f64 = segmentation
        .iter()
        .map(|s| free_rows(get(s), with_fine))
        .sum();
    (0..dims)
        .map(|d| {
            let total: f64 = segmentation
                .iter()
                .map(|s| remainder_energy(get(s), d, with_fine))
                .sum();
            (total / white_dims.max(1.0)).max(1e-14)
        })
        .collect()
}

/// [`score`] with each segment's statistics from `get` (its warp chosen).
fn score_with<'a>(
    segmentation: &[Seg],
    cache: &HashMap<(usize, usize, usize), Stats>,
    model: Model,
    get: &dyn Fn(&Seg) -> &'a Stats,
) -> Option<Scored> {
    let mut labels: Vec<usize> = segmentation.iter().map(|s| s.label).collect();
    labels.sort_unstable();
    labels.dedup();
    let dims = get(&segmentation[0]).stats.rss.len();
    let with_fine = model != Model::WeightSpace;
    let sigma2 = remainder_noise(segmentation, get, with_fine);
    let mut shape = 0.0;
    for s in segmentation {
        let st = get(s);
        shape -= 0.5 * dims as f64 * st.geometry.log_det_g();
        for (d, &s2) in sigma2.iter().enumerate() {
            shape += -0.5 * free_rows(st, with_fine) * (2.0 * PI * s2).ln()
                - 0.5 * remainder_energy(st, d, with_fine) / s2;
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
    if model == Model::Evidence {
        let (fits, spectra): (Vec<f64>, Vec<Vec<Vec<Direction>>>) = classes
            .iter()
            .map(|members| fit_fine_spectrum(members, &sigma2))
            .unzip();
        shape += fits.iter().sum::<f64>() - promp::fine::library_occam(&spectra);
        // β and a² per primitive and dimension; τ² per dimension.
        parameters += 2.0 * dims as f64 * classes.len() as f64 + dims as f64;
    } else if with_fine {
        for members in &classes {
            let rank = members
                .iter()
                .map(|st| st.geometry.fine_rank())
                .max()
                .unwrap_or(0) as f64;
            let amplitude = matches!(model, Model::Amplitude | Model::Warped);
            parameters += dims as f64 * (1.0 + rank + if amplitude { 1.0 } else { 0.0 });
            shape += fit_fine(members, &sigma2, amplitude);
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

/// [`Model::Warped`]: from the identity, three rounds of choosing every segment's warp by its
/// density under its class (the coarse weights by the class's evidence with the segment's
/// warped `ŵ` in place of its current one, under the current shared prior; the fine part and
/// remainder under the class's current fit and `σ²`), then the segmentation scored as
/// [`Model::Amplitude`] at the chosen warps, minus `N ln |WARPS|`.
fn score_warped(
    segmentation: &[Seg],
    cache: &HashMap<(usize, usize, usize), Stats>,
    warped: &HashMap<(usize, usize, usize), Vec<Stats>>,
) -> Option<Scored> {
    let key = |s: &Seg| (s.traj, s.start, s.end);
    let mut choice = vec![0_usize; segmentation.len()];
    let index: HashMap<(usize, usize, usize), usize> = segmentation
        .iter()
        .enumerate()
        .map(|(i, s)| (key(s), i))
        .collect();
    let mut labels: Vec<usize> = segmentation.iter().map(|s| s.label).collect();
    labels.sort_unstable();
    labels.dedup();
    let classes: Vec<Vec<usize>> = labels
        .iter()
        .map(|&l| {
            (0..segmentation.len())
                .filter(|&i| segmentation[i].label == l)
                .collect()
        })
        .collect();
    for _ in 0..3 {
        let at = |i: usize| &warped[&key(&segmentation[i])][choice[i]];
        let get = |s: &Seg| at(index[&key(s)]);
        let sigma2 = remainder_noise(segmentation, &get, true);
        let members: Vec<Vec<PooledMember<'_>>> = classes
            .iter()
            .map(|class| {
                class
                    .iter()
                    .map(|&i| PooledMember {
                        point: at(i).w(),
                        g_inv: at(i).geometry.g_inv(),
                        weight: 1.0,
                    })
                    .collect()
            })
            .collect();
        let prior = pooled_prior(&members, &sigma2).ok()?.prior;
        let mut next = choice.clone();
        for class in &classes {
            let fine_members: Vec<Member<'_>> = class
                .iter()
                .map(|&i| Member {
                    stats: &at(i).stats,
                    geometry: &at(i).geometry,
                    weight: 1.0,
                })
                .collect();
            let settings = FineFit {
                amplitude: true,
                ..FineFit::default()
            };
            let fine = FinePart::fit(&fine_members, &sigma2, None, settings).1;
            for &i in class {
                let mut best = (f64::NEG_INFINITY, choice[i]);
                for (a, st) in warped[&key(&segmentation[i])].iter().enumerate() {
                    if !st.geometry.determines_weights() {
                        continue;
                    }
                    let points = class.iter().map(|&j| {
                        let w = if j == i { st.w() } else { at(j).w() };
                        (w, 1.0)
                    });
                    let Ok(coarse) = prior.log_evidence(points) else {
                        continue;
                    };
                    let value = coarse
                        + fine.log_density(&st.stats, &st.geometry, &sigma2).0
                        + st.stats.remainder_log_density(&st.geometry, &sigma2);
                    if value > best.0 + 1e-9 * value.abs() {
                        best = (value, a);
                    }
                }
                next[i] = best.1;
            }
        }
        if next == choice {
            break;
        }
        choice = next;
    }
    let at = |i: usize| &warped[&key(&segmentation[i])][choice[i]];
    let get = |s: &Seg| at(index[&key(s)]);
    let mut scored = score_with(segmentation, cache, Model::Warped, &get)?;
    let penalty = segmentation.len() as f64 * (WARPS.len() as f64).ln();
    scored.total -= penalty;
    scored.shape -= penalty;
    Some(scored)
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
/// its weights and divided at the middle of every segment, every pair of classes merged,
/// every pair of classes that follow each other at least twice joined (each occurrence one
/// segment of a new class), and every class split by the class that follows it (a primitive
/// per context, as where a movement's end depends on the next one).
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
        let w = |i: usize| cache[&(truth[i].traj, truth[i].start, truth[i].end)].w();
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
    // Every class split by what follows its segments (the next segment's class, or the
    // demonstration's end): a library of one primitive per context.
    let context: Vec<Seg> = truth
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let next = truth
                .get(i + 1)
                .filter(|n| n.traj == s.traj)
                .map_or(k, |n| n.label);
            Seg {
                label: s.label * (k + 1) + next,
                ..*s
            }
        })
        .collect();
    out.push(("split by the next class".to_string(), compact(context)));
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
        out.extend(segments_between(t, cuts, labels, trajectory.len()));
    }
    Ok(out)
}

/// The segments of trajectory `traj` (`len` rows) between its interior `cuts`, labelled
/// `labels` (one more than the cuts).
fn segments_between<'a>(
    traj: usize,
    cuts: &'a [usize],
    labels: &'a [usize],
    len: usize,
) -> impl Iterator<Item = Seg> + 'a {
    let bounds = std::iter::once(0)
        .chain(cuts.iter().copied())
        .chain(std::iter::once(len - 1));
    bounds
        .clone()
        .zip(bounds.skip(1))
        .zip(labels)
        .map(move |((start, end), &label)| Seg {
            traj,
            start,
            end,
            label,
        })
}

/// The truth the search can reach: [`tasks::snapped_truth`], the segmentation `score
/// --oracle` starts from (every true cut moved to the nearest candidate within the tolerance
/// of its window).
fn truth_on_candidates(
    task: &Task,
    trajectories: &[probs::Trajectory],
    cuts: &[segment_graph::Cuts],
) -> Result<Vec<Seg>, String> {
    let (kept, labels) = tasks::snapped_truth(task, cuts);
    let labels = labels.ok_or(format!("{}: no labelled ground truth", task.name))?;
    Ok(kept
        .iter()
        .zip(&labels)
        .zip(trajectories)
        .enumerate()
        .flat_map(|(t, ((cuts, labels), trajectory))| {
            segments_between(t, cuts, labels, trajectory.len())
        })
        .collect())
}

/// The labelled segments of a fit's most probable segmentations.
fn labelled_segments(fit: &probs::Fit) -> Vec<Seg> {
    fit.probs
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
        .collect()
}

/// Scores `task` (candidates from `heuristic`, plus the true cuts when `add_truth`) and prints
/// its table: the truth's objective under every model, and every other segmentation's
/// difference from it: the truth on the candidates, the per-step and the fine-shape defaults'
/// answers (what the search finds under each likelihood) and the truth's perturbations.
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
    let answer = labelled_segments(&fit);
    let mut fine_params = probs::Params::default();
    fine_params.likelihood.kind = probs::Likelihood::FineShape;
    let fine_fit = fine_params
        .fit(&trajectories, &cuts)
        .map_err(|e| format!("{}: {e}", task.name))?;
    let fine_answer = labelled_segments(&fine_fit);
    let mut cache = HashMap::new();
    let on_candidates = truth_on_candidates(task, &trajectories, &cuts)?;
    for s in truth
        .iter()
        .chain(&on_candidates)
        .chain(&answer)
        .chain(&fine_answer)
    {
        cache
            .entry((s.traj, s.start, s.end))
            .or_insert_with(|| make(s.traj, s.start, s.end));
    }
    let mut rows = vec![
        ("truth".to_string(), compact(truth.clone())),
        (
            "truth on the candidates".to_string(),
            compact(on_candidates),
        ),
        ("per-step answer".to_string(), compact(answer)),
        ("fine-shape answer".to_string(), compact(fine_answer)),
    ];
    rows.extend(perturbations(&truth, &mut cache, &make));
    let warped: HashMap<(usize, usize, usize), Vec<Stats>> = cache
        .keys()
        .map(|&(t, start, end)| {
            let all = WARPS
                .iter()
                .map(|&a| warped_stats(&trajectories[t], start, end, &coarse, &fine, a))
                .collect();
            ((t, start, end), all)
        })
        .collect();
    let scores: Vec<Vec<Option<Scored>>> = rows
        .iter()
        .map(|(_, seg)| {
            MODELS
                .iter()
                .map(|&m| score(seg, &cache, &warped, m))
                .collect()
        })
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
         amplitude (shape, semi-Markov, cost) | warped | η by its evidence (shape, cost) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    // The amplitude column carries the parts of its objective.
    let last = MODELS
        .iter()
        .position(|&m| m == Model::Amplitude)
        .expect("the amplitude column");
    let warped_column = MODELS
        .iter()
        .position(|&m| m == Model::Warped)
        .expect("the warped column");
    let evidence_column = MODELS
        .iter()
        .position(|&m| m == Model::Evidence)
        .expect("the evidence column");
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
        let evidence_parts = row[evidence_column].as_ref().map_or(String::new(), |s| {
            format!(" ({:.0}, {:.0})", s.shape, s.cost)
        });
        println!(
            "| {name} | {k} | {cuts:.1} | {} | {} | {}{parts} | {} | {}{evidence_parts} |",
            cell(0),
            cell(1),
            cell(last),
            cell(warped_column),
            cell(evidence_column)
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
    // The rows above the exact truth (row 0), and above the truth on the candidates (row 1,
    // the best the search can reach of it).
    let above = |i: usize, reference: usize| -> Vec<&str> {
        let Some(bar) = scores[reference][i].as_ref().map(|s| s.total) else {
            return Vec::new();
        };
        rows.iter()
            .zip(&scores)
            .enumerate()
            .filter(|&(r, (_, row))| {
                r > reference
                    && row[i]
                        .as_ref()
                        .is_some_and(|s| s.total > bar + 1e-9 * s.total.abs())
            })
            .map(|(_, ((name, _), _))| name.as_str())
            .collect()
    };
    for (i, model) in MODELS.iter().enumerate() {
        let exact = above(i, 0);
        let reachable = above(i, 1);
        println!(
            "{model:?} (the truth's prior factor f = {}): {}; the truth on the candidates: {}",
            truth_scores[i].prior_factor,
            if exact.is_empty() {
                "the truth scores at least every other segmentation".to_string()
            } else {
                format!("above the truth: {}", exact.join(", "))
            },
            if reachable.is_empty() {
                "at least every other row below it".to_string()
            } else {
                format!("below {}", reachable.join(", "))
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
    use promp::Basis;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    /// Every warp keeps the ends of a segment and runs forwards, and a segment drawn on the
    /// coarse basis at warped phases is represented exactly under that warp only.
    #[test]
    fn warps_are_monotone_and_read_the_bases_at_the_warped_phases() {
        for &warp in &WARPS {
            assert!(
                warp_phase(0.0, warp).abs() < 1e-15 && (warp_phase(1.0, warp) - 1.0).abs() < 1e-15
            );
            for i in 0..1000 {
                let (z0, z1) = (i as f64 / 1000.0, (i + 1) as f64 / 1000.0);
                let slope = (warp_phase(z1, warp) - warp_phase(z0, warp)) / (z1 - z0);
                assert!(slope > 0.09, "{warp:?} at {z0}: {slope}");
            }
        }
        let coarse = RbfBasis::new(8, 0.5).unwrap();
        let fine = RbfBasis::new(24, 1.0).unwrap();
        let phi = |z: f64| {
            let mut out = vec![0.0; 8];
            coarse.eval(z, &mut out);
            out
        };
        // Scores are of the shape relative to the first row: the first weight makes the
        // drawn shape start at 0, so that it lies in the basis' span.
        let mut weights = [0.0, -1.0, 0.5, 2.0, -0.7, 0.1, 1.2, -0.4];
        let at_zero = phi(0.0);
        weights[0] = -(1..8).map(|b| weights[b] * at_zero[b]).sum::<f64>() / at_zero[0];
        let n = 151;
        let drawn = WARPS[7];
        let data = faer::Mat::from_fn(n, 1, |t, _| {
            let z = warp_phase(promp::phase(t, n), drawn);
            weights.iter().zip(phi(z)).map(|(w, f)| w * f).sum::<f64>()
        });
        let trajectory = probs::Trajectory::new("drawn", data);
        let residual = |warp| {
            let st = warped_stats(&trajectory, 0, n - 1, &coarse, &fine, warp);
            st.stats.rss[0] + st.stats.fine_energy[0]
        };
        let exact = residual(drawn);
        assert!(exact < 1e-16, "{exact}");
        for &warp in WARPS.iter().filter(|&&w| w != drawn) {
            assert!(residual(warp) > 1e6 * exact.max(1e-22), "{warp:?}");
        }
    }

    /// The segments between a trajectory's cuts run from its first row to its last, each
    /// starting where the previous ended, with their labels in order.
    #[test]
    fn segments_between_the_cuts_tile_the_trajectory() {
        let segs: Vec<Seg> = segments_between(1, &[3, 7], &[2, 0, 1], 11).collect();
        let expected = [(0, 3, 2), (3, 7, 0), (7, 10, 1)].map(|(start, end, label)| Seg {
            traj: 1,
            start,
            end,
            label,
        });
        assert_eq!(segs, expected);
        assert_eq!(segments_between(0, &[], &[4], 5).count(), 1);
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
        assert!(
            alternatives
                .iter()
                .any(|(n, _)| n == "split by the next class")
        );
        for (name, segmentation) in &alternatives {
            for t in 0..3 {
                let segs: Vec<&Seg> = segmentation.iter().filter(|s| s.traj == t).collect();
                assert_eq!(segs[0].start, 0, "{name}");
                assert_eq!(segs.last().unwrap().end, 120, "{name}");
                assert!(segs.windows(2).all(|w| w[0].end == w[1].start), "{name}");
            }
            // A split or divide adds a class and a merge removes one; a join adds one and
            // removes those it absorbs every occurrence of; the split by the next class has
            // one per (class, next class or end) that occurs: 0→1, 0→2, 0→end, 1→0, 1→end,
            // 2→1, 2→end.
            let k = segmentation.iter().map(|s| s.label).max().unwrap() + 1;
            if name == "split by the next class" {
                assert_eq!(k, 7, "{name}");
            } else if name.starts_with("merge") {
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
}
