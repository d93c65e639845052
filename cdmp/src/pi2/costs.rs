//! Costs for PI²: the ball-drop task of Eq. 40-41 and a kinematic via-point task (test and
//! benchmark without a simulator).

use serde::{Deserialize, Serialize};

use super::{Rollout, RolloutCost};

/// Weights of Eq. 40-41 (defaults: the paper's).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BallDropWeights {
    /// `g_E`, on `tau^T tau`.
    pub gamma_e: f64,
    /// `g_J`, on `qdd^T qdd` (the text's "end effector accelerations" are the joint
    /// accelerations of Eq. 40).
    pub gamma_j: f64,
    /// `g_N`, on `Theta^T Theta`.
    pub gamma_n: f64,
    /// `g_D`, on `exp(|x_N - x_0|^2)`.
    pub gamma_d: f64,
    /// `g_I`, on the miss indicator.
    pub gamma_i: f64,
    /// `x_0` [m] (world frame).
    pub x0: [f64; 3],
}

impl Default for BallDropWeights {
    fn default() -> Self {
        Self {
            gamma_e: 1e-3,
            gamma_j: 1e-2,
            gamma_n: 1e-2,
            gamma_d: 1.0,
            gamma_i: 100.0,
            x0: [0.312, 0.190, 0.790],
        }
    }
}

/// Eq. 41: `g_D exp(|x_N - x_0|^2) + g_I 1_miss`.
pub fn terminal_cost(w: &BallDropWeights, x_final: [f64; 3], success: bool) -> f64 {
    let d2: f64 = x_final
        .iter()
        .zip(&w.x0)
        .map(|(a, b)| (a - b) * (a - b))
        .sum();
    w.gamma_d * d2.exp() + if success { 0.0 } else { w.gamma_i }
}

/// Eq. 40-41: per-sample cost `(g_E tau^T tau + g_J qdd^T qdd + g_N Theta^T Theta) dt` from the
/// per-sample squared norms reported by the simulator, and terminal cost
/// `g_D exp(|x_N - x_0|^2) + g_I 1_miss`.
pub fn ball_drop_cost(
    w: &BallDropWeights,
    torque_sq: &[f64],
    qdd_sq: &[f64],
    theta_norm_sq: f64,
    dt: f64,
    x_final: [f64; 3],
    success: bool,
) -> RolloutCost {
    let per_step = torque_sq
        .iter()
        .zip(qdd_sq)
        .map(|(t, a)| (w.gamma_e * t + w.gamma_j * a + w.gamma_n * theta_norm_sq) * dt)
        .collect();
    RolloutCost {
        per_step,
        terminal: terminal_cost(w, x_final, success),
        success,
    }
}

/// Eq. 40-41 from what a simulator reports at its own sample period (e.g. the sim bridge's
/// `ExecuteRollout` reply): the squared torque and acceleration norms at `sample_dt` [s] are
/// integrated into the bins of the policy's trajectory samples (`n_samples` at `traj_dt`), so that
/// PI² sees one immediate cost per trajectory sample; samples after the trajectory's end (the
/// settling of the ball) fall into the last bin.
#[allow(clippy::too_many_arguments)]
pub fn ball_drop_cost_resampled(
    w: &BallDropWeights,
    sample_dt: f64,
    torque_sq: &[f64],
    qdd_sq: &[f64],
    theta_norm_sq: f64,
    n_samples: usize,
    traj_dt: f64,
    x_final: [f64; 3],
    success: bool,
) -> RolloutCost {
    let mut per_step = vec![0.0; n_samples];
    if n_samples > 0 && traj_dt > 0.0 && sample_dt > 0.0 {
        for (k, (t, a)) in torque_sq.iter().zip(qdd_sq).enumerate() {
            // + 1e-9: sample k at exactly a bin edge belongs to that bin despite rounding
            let bin = ((k as f64 * sample_dt / traj_dt + 1e-9) as usize).min(n_samples - 1);
            let v = (w.gamma_e * t + w.gamma_j * a) * sample_dt;
            if v.is_finite() {
                per_step[bin] += v;
            } else {
                per_step[bin] += 1e12;
            }
        }
        // the parameter norm term of Eq. 40 over the trajectory's duration
        for p in &mut per_step {
            *p += w.gamma_n * theta_norm_sq * traj_dt;
        }
    }
    RolloutCost {
        per_step,
        terminal: terminal_cost(w, x_final, success),
        success,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resampling_keeps_the_integral_and_paper_weights() {
        let w = BallDropWeights::default();
        assert_eq!(
            (w.gamma_e, w.gamma_j, w.gamma_n, w.gamma_d, w.gamma_i),
            (1e-3, 1e-2, 1e-2, 1.0, 100.0)
        );
        // 1 kHz simulator samples over 2.5 s (2 s trajectory + 0.5 s settling), policy at 10 ms
        let n = 2500;
        let tq = vec![4.0; n];
        let qa = vec![9.0; n];
        let c = ball_drop_cost_resampled(&w, 1e-3, &tq, &qa, 0.0, 201, 1e-2, w.x0, true);
        assert_eq!(c.per_step.len(), 201);
        let total: f64 = c.per_step.iter().sum();
        let expected = (1e-3 * 4.0 + 1e-2 * 9.0) * 2.5;
        assert!((total - expected).abs() < 1e-9, "{total} vs {expected}");
        // terminal: exp(0) and no miss penalty; a miss adds g_I
        assert!((c.terminal - 1.0).abs() < 1e-15);
        let m = ball_drop_cost_resampled(
            &w,
            1e-3,
            &tq,
            &qa,
            0.0,
            201,
            1e-2,
            [0.312, 0.190, 0.690],
            false,
        );
        assert!((m.terminal - (0.01f64.exp() + 100.0)).abs() < 1e-12);
        assert!(!m.success);
        // the direct form agrees when the periods match
        let d = ball_drop_cost(&w, &tq[..201], &qa[..201], 2.0, 1e-2, w.x0, true);
        let r =
            ball_drop_cost_resampled(&w, 1e-2, &tq[..201], &qa[..201], 2.0, 201, 1e-2, w.x0, true);
        for (a, b) in d.per_step.iter().zip(&r.per_step) {
            assert!((a - b).abs() < 1e-12);
        }
    }
}

/// Pass through `via` (joint space) at time `t_via`: cost `weight * |y(t_via) - via|^2` at that
/// sample plus `acc_weight * |ddy|^2 dt` everywhere; success when the miss is below `tolerance`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViaPointTask {
    /// The via point (length `n_dofs`).
    pub via: Vec<f64>,
    /// When [s].
    pub t_via: f64,
    /// Weight of the squared miss.
    pub weight: f64,
    /// Weight of the squared accelerations.
    pub acc_weight: f64,
    /// Success radius.
    pub tolerance: f64,
}

impl ViaPointTask {
    /// Distance from the via point at `t_via`.
    pub fn miss(&self, r: &Rollout) -> f64 {
        let tr = &r.trajectory;
        let k = tr
            .times
            .iter()
            .position(|&t| t >= self.t_via - 1e-12)
            .unwrap_or(tr.len().saturating_sub(1));
        tr.position(k)
            .iter()
            .zip(&self.via)
            .map(|(y, v)| (y - v) * (y - v))
            .sum::<f64>()
            .sqrt()
    }

    /// Scores one rollout.
    pub fn cost(&self, r: &Rollout) -> RolloutCost {
        let tr = &r.trajectory;
        let dt = if tr.len() > 1 {
            tr.times[1] - tr.times[0]
        } else {
            1.0
        };
        let n = tr.n_dofs;
        let k_via = tr
            .times
            .iter()
            .position(|&t| t >= self.t_via - 1e-12)
            .unwrap_or(tr.len().saturating_sub(1));
        let miss = self.miss(r);
        let per_step = (0..tr.len())
            .map(|k| {
                let a: f64 = tr.accelerations[k * n..(k + 1) * n]
                    .iter()
                    .map(|x| x * x)
                    .sum();
                self.acc_weight * a * dt
                    + if k == k_via {
                        self.weight * miss * miss
                    } else {
                        0.0
                    }
            })
            .collect();
        RolloutCost {
            per_step,
            terminal: 0.0,
            success: miss < self.tolerance,
        }
    }
}
