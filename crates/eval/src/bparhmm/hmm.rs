//! Forward algorithm and backward-filtering / forward-sampling for one sequence's
//! feature-constrained HMM (Fox et al. 2014, Sec. 4.1–4.2).
//!
//! Emissions arrive scaled: `emissions[t·k + a] = exp(ln p(y_t | θ_a) − offsets[t])`, with
//! each row's largest entry not far below 1, so that the recursions can run in probability
//! space with per-step normalisation; the log-likelihood is `Σ_t (ln c_t + offsets[t])`.

use rand::{Rng, RngExt};

/// `ln p(y_{0..n} | π, θ)` by the scaled forward recursion
/// `α_t(b) = e_t(b) Σ_a α_{t−1}(a) π_{ab}`; `−∞` if the data are impossible under the model.
/// `transition` is row-major `k × k` (rows sum to one), `initial` has length `k`.
pub(crate) fn forward_log_likelihood(
    emissions: &[f64],
    offsets: &[f64],
    k: usize,
    transition: &[f64],
    initial: &[f64],
    buffer: &mut Vec<f64>,
) -> f64 {
    let n = offsets.len();
    if n == 0 {
        return 0.0;
    }
    buffer.clear();
    buffer.resize(2 * k, 0.0);
    let (mut current, mut next) = buffer.split_at_mut(k);
    // Σ_t ln c_t is accumulated as a running product, taking one logarithm per ~1e±150.
    let mut log_likelihood: f64 = offsets.iter().sum();
    let mut product = 1.0f64;
    let mut scale = 0.0;
    for a in 0..k {
        current[a] = initial[a] * emissions[a];
        scale += current[a];
    }
    if !(scale > 0.0 && scale.is_finite()) {
        return f64::NEG_INFINITY;
    }
    product *= scale;
    let inverse = 1.0 / scale;
    current.iter_mut().for_each(|v| *v *= inverse);
    for t in 1..n {
        next.fill(0.0);
        for (a, &weight) in current.iter().enumerate() {
            let row = &transition[a * k..(a + 1) * k];
            for (value, p) in next.iter_mut().zip(row) {
                *value += weight * p;
            }
        }
        let row = &emissions[t * k..(t + 1) * k];
        let mut scale = 0.0;
        for (value, e) in next.iter_mut().zip(row) {
            *value *= e;
            scale += *value;
        }
        if !(scale > 0.0 && scale.is_finite()) {
            return f64::NEG_INFINITY;
        }
        product *= scale;
        if !(1e-150..=1e150).contains(&product) {
            log_likelihood += product.ln();
            product = 1.0;
        }
        let inverse = 1.0 / scale;
        next.iter_mut().for_each(|v| *v *= inverse);
        std::mem::swap(&mut current, &mut next);
    }
    log_likelihood += product.ln();
    log_likelihood
}

/// Samples `z ~ p(z | y, π, θ)` exactly: backward messages
/// `β_t(a) = Σ_b π_{ab} e_{t+1}(b) β_{t+1}(b)` (normalised per step), then forward sampling
/// `z_0 ∝ π_0 e_0 β_0`, `z_t ∝ π_{z_{t−1}·} e_t β_t`. Writes state indices `0..k` into `states`
/// and returns `ln p(y | π, θ)` (`−∞` if the data are impossible).
#[allow(clippy::too_many_arguments)]
pub(crate) fn backward_filter_forward_sample<R: Rng + ?Sized>(
    emissions: &[f64],
    offsets: &[f64],
    k: usize,
    transition: &[f64],
    initial: &[f64],
    messages: &mut Vec<f64>,
    states: &mut [usize],
    rng: &mut R,
) -> f64 {
    let n = offsets.len();
    if n == 0 {
        return 0.0;
    }
    messages.clear();
    messages.resize(n * k, 0.0);
    let mut log_likelihood: f64 = offsets.iter().sum();
    let mut product = 1.0f64;
    messages[(n - 1) * k..].fill(1.0);
    let mut weighted = vec![0.0; k];
    for t in (0..n - 1).rev() {
        for b in 0..k {
            weighted[b] = emissions[(t + 1) * k + b] * messages[(t + 1) * k + b];
        }
        let mut scale = 0.0;
        for a in 0..k {
            let row = &transition[a * k..(a + 1) * k];
            let value: f64 = row.iter().zip(&weighted).map(|(p, w)| p * w).sum();
            messages[t * k + a] = value;
            scale += value;
        }
        if !(scale > 0.0 && scale.is_finite()) {
            states.fill(0);
            return f64::NEG_INFINITY;
        }
        product *= scale;
        if !(1e-150..=1e150).contains(&product) {
            log_likelihood += product.ln();
            product = 1.0;
        }
        let inverse = 1.0 / scale;
        messages[t * k..(t + 1) * k]
            .iter_mut()
            .for_each(|v| *v *= inverse);
    }
    for a in 0..k {
        weighted[a] = initial[a] * emissions[a] * messages[a];
    }
    let total: f64 = weighted.iter().sum();
    if !(total > 0.0 && total.is_finite()) {
        states.fill(0);
        return f64::NEG_INFINITY;
    }
    log_likelihood += (product * total).ln();
    states[0] = sample_index(&weighted, total, rng);
    for t in 1..n {
        let previous = states[t - 1];
        let row = &transition[previous * k..(previous + 1) * k];
        let mut total = 0.0;
        for b in 0..k {
            weighted[b] = row[b] * emissions[t * k + b] * messages[t * k + b];
            total += weighted[b];
        }
        states[t] = sample_index(&weighted, total, rng);
    }
    log_likelihood
}

/// Index drawn with probability `weights[i] / total`.
pub(crate) fn sample_index<R: Rng + ?Sized>(weights: &[f64], total: f64, rng: &mut R) -> usize {
    let mut u = rng.random::<f64>() * total;
    for (i, w) in weights.iter().enumerate() {
        u -= w;
        if u < 0.0 {
            return i;
        }
    }
    weights.iter().rposition(|&w| w > 0.0).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use promp::log_sum_exp;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    struct Problem {
        n: usize,
        k: usize,
        log_emissions: Vec<f64>,
        transition: Vec<f64>,
        initial: Vec<f64>,
    }

    fn problem(n: usize, k: usize, seed: u64, spread: f64) -> Problem {
        let mut rng = StdRng::seed_from_u64(seed);
        let log_emissions = (0..n * k)
            .map(|_| -spread * rng.random::<f64>() - 500.0)
            .collect();
        let mut transition: Vec<f64> = (0..k * k).map(|_| rng.random::<f64>() + 0.05).collect();
        for a in 0..k {
            let sum: f64 = transition[a * k..(a + 1) * k].iter().sum();
            transition[a * k..(a + 1) * k]
                .iter_mut()
                .for_each(|v| *v /= sum);
        }
        let mut initial: Vec<f64> = (0..k).map(|_| rng.random::<f64>() + 0.1).collect();
        let sum: f64 = initial.iter().sum();
        initial.iter_mut().for_each(|v| *v /= sum);
        Problem {
            n,
            k,
            log_emissions,
            transition,
            initial,
        }
    }

    fn scaled(p: &Problem) -> (Vec<f64>, Vec<f64>) {
        let mut emissions = vec![0.0; p.n * p.k];
        let mut offsets = vec![0.0; p.n];
        for t in 0..p.n {
            let row = &p.log_emissions[t * p.k..(t + 1) * p.k];
            let max = row.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            offsets[t] = max;
            for a in 0..p.k {
                emissions[t * p.k + a] = (row[a] - max).exp();
            }
        }
        (emissions, offsets)
    }

    /// Log joint `ln p(z, y)` of one explicit state sequence.
    fn log_joint(p: &Problem, z: &[usize]) -> f64 {
        let mut value = p.initial[z[0]].ln() + p.log_emissions[z[0]];
        for t in 1..p.n {
            value += p.transition[z[t - 1] * p.k + z[t]].ln() + p.log_emissions[t * p.k + z[t]];
        }
        value
    }

    fn all_sequences(n: usize, k: usize) -> Vec<Vec<usize>> {
        (0..k.pow(n as u32))
            .map(|mut code| {
                (0..n)
                    .map(|_| {
                        let s = code % k;
                        code /= k;
                        s
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn forward_matches_brute_force_over_all_state_sequences() {
        for &(n, k, spread) in &[(1, 3, 5.0), (5, 3, 40.0), (6, 2, 300.0), (4, 4, 1.0)] {
            let p = problem(n, k, (n * 10 + k) as u64, spread);
            let (emissions, offsets) = scaled(&p);
            let joints: Vec<f64> = all_sequences(n, k)
                .iter()
                .map(|z| log_joint(&p, z))
                .collect();
            let brute = log_sum_exp(&joints);
            let mut buffer = Vec::new();
            let forward = forward_log_likelihood(
                &emissions,
                &offsets,
                k,
                &p.transition,
                &p.initial,
                &mut buffer,
            );
            assert!((forward - brute).abs() < 1e-9, "{forward} vs {brute}");
            let mut states = vec![0; n];
            let mut messages = Vec::new();
            let mut rng = StdRng::seed_from_u64(1);
            let backward = backward_filter_forward_sample(
                &emissions,
                &offsets,
                k,
                &p.transition,
                &p.initial,
                &mut messages,
                &mut states,
                &mut rng,
            );
            assert!((backward - brute).abs() < 1e-9, "{backward} vs {brute}");
        }
    }

    #[test]
    fn sampled_state_sequences_follow_the_exact_posterior() {
        let p = problem(4, 2, 3, 2.0);
        let (emissions, offsets) = scaled(&p);
        let sequences = all_sequences(p.n, p.k);
        let joints: Vec<f64> = sequences.iter().map(|z| log_joint(&p, z)).collect();
        let log_z = log_sum_exp(&joints);
        let draws = 40_000;
        let mut counts = vec![0usize; sequences.len()];
        let mut rng = StdRng::seed_from_u64(42);
        let mut states = vec![0; p.n];
        let mut messages = Vec::new();
        for _ in 0..draws {
            backward_filter_forward_sample(
                &emissions,
                &offsets,
                p.k,
                &p.transition,
                &p.initial,
                &mut messages,
                &mut states,
                &mut rng,
            );
            let code: usize = states.iter().rev().fold(0, |acc, &s| acc * p.k + s);
            counts[code] += 1;
        }
        for (code, joint) in joints.iter().enumerate() {
            let probability = (joint - log_z).exp();
            let expected = probability * draws as f64;
            let sd = (draws as f64 * probability * (1.0 - probability)).sqrt();
            assert!(
                (counts[code] as f64 - expected).abs() < 4.5 * sd + 1.0,
                "sequence {code}: {} vs {expected}",
                counts[code]
            );
        }
    }

    #[test]
    fn impossible_data_give_minus_infinity() {
        let emissions = vec![0.0, 0.0, 1.0, 1.0];
        let offsets = vec![0.0, 0.0];
        let transition = vec![0.5, 0.5, 0.5, 0.5];
        let initial = vec![0.5, 0.5];
        let mut buffer = Vec::new();
        let value =
            forward_log_likelihood(&emissions, &offsets, 2, &transition, &initial, &mut buffer);
        assert_eq!(value, f64::NEG_INFINITY);
    }
}
