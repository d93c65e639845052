//! The pure pieces of a PI² update: probabilities from costs (Eq. 35), the projection `M_t`
//! (Eq. 35's projected noise) and the time average of Eq. 36.

/// Maps costs of K rollouts to probabilities `exp(-h (S - min) / (max - min))`, normalised.
/// All-equal (or non-finite spread) costs give uniform probabilities.
///
/// # Examples
/// ```
/// let p = cdmp::pi2::costs_to_weights(&[1.0, 1.0, 1.0], 10.0);
/// assert!(p.iter().all(|&w| (w - 1.0 / 3.0).abs() < 1e-15));
/// let p = cdmp::pi2::costs_to_weights(&[0.0, 1.0], 10.0);
/// assert!(p[0] > 0.99);
/// ```
pub fn costs_to_weights(costs: &[f64], h: f64) -> Vec<f64> {
    let k = costs.len();
    if k == 0 {
        return Vec::new();
    }
    let finite = |c: f64| if c.is_finite() { c } else { f64::MAX };
    let lo = costs
        .iter()
        .copied()
        .map(finite)
        .fold(f64::INFINITY, f64::min);
    let hi = costs
        .iter()
        .copied()
        .map(finite)
        .fold(f64::NEG_INFINITY, f64::max);
    let spread = hi - lo;
    if !(spread.is_finite() && spread > 0.0) {
        return vec![1.0 / k as f64; k];
    }
    let w: Vec<f64> = costs
        .iter()
        .map(|&c| (-h * (finite(c) - lo) / spread).exp())
        .collect();
    let sum: f64 = w.iter().sum();
    w.into_iter().map(|x| x / sum).collect()
}

/// The projection of Eq. 34 with `R = r I`: `M eps = g (g^T eps) / (g^T g)`, written into `out`.
/// `g` is the basis vector of one DoF at one step (any positive scaling of it gives the same M).
pub fn project(g: &[f64], eps: &[f64], out: &mut [f64]) {
    let gg: f64 = g.iter().map(|x| x * x).sum();
    if gg <= f64::MIN_POSITIVE {
        out.fill(0.0);
        return;
    }
    let ge: f64 = g.iter().zip(eps).map(|(a, b)| a * b).sum();
    for (o, &gi) in out.iter_mut().zip(g) {
        *o = gi * ge / gg;
    }
}

/// The time averaging of Eq. 36 for one DoF: `dTheta_j = sum_i (N - i) psi_ji dTheta_ij /
/// sum_i (N - i) psi_ji`. `per_step[i]` is `dTheta_i` (length `n_basis`), `psi[i]` the
/// activations at step `i`; `n_total` is N (the index `i` of `per_step[i]` is `steps[i]`).
pub fn time_average(
    per_step: &[Vec<f64>],
    psi: &[Vec<f64>],
    steps: &[usize],
    n_total: usize,
) -> Vec<f64> {
    let nb = per_step.first().map_or(0, Vec::len);
    let mut num = vec![0.0; nb];
    let mut den = vec![0.0; nb];
    for ((d, p), &i) in per_step.iter().zip(psi).zip(steps) {
        let w = n_total.saturating_sub(i) as f64;
        for j in 0..nb {
            num[j] += w * p[j] * d[j];
            den[j] += w * p[j];
        }
    }
    num.iter()
        .zip(&den)
        .map(|(n, d)| if *d > 1e-300 { n / d } else { 0.0 })
        .collect()
}
