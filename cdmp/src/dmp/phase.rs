//! Basis activations on a fixed time grid, computed once and shared by every rollout on it.
//!
//! The phase of a rollout with step `dt` and temporal scaling `tau` is `s_k = e^k` with
//! `e = exp(-a_s dt / tau)`, whatever the weights, start, goal, noise or coupling. PI² rolls out
//! thousands of times on one grid, and the node's cached planner replans on the same grid: the
//! normalised activations of each step are the same every time. A [`PhaseTable`] holds them; an
//! [`super::Integrator`] that steps with the table's `dt` reads them instead of evaluating the
//! kernels, bit for bit the same values.

use std::sync::{Arc, Mutex};

use super::Basis;

/// Grids longer than this are not tabulated (memory: about 100 bytes per step).
pub const MAX_TABLE_STEPS: usize = 200_000;

/// The normalised activations at `s_k`, `k = 0..len`, of one (basis, `a_s`, `tau`, `dt`) grid.
#[derive(Debug)]
pub struct PhaseTable {
    dt: f64,
    tau: f64,
    alpha_s: f64,
    basis: Basis,
    /// Per step: `(lo, hi, offset)`; the row's values are `vals[offset..offset + hi - lo]`.
    rows: Vec<(u32, u32, u32)>,
    vals: Vec<f64>,
}

impl PhaseTable {
    /// Tabulates `n_steps + 1` phases (`k = 0..=n_steps`), with the integrator's own arithmetic
    /// (`s_0 = 1`, `s_{k+1} = s_k * exp(-a_s (dt / tau))`).
    pub fn new(basis: &Basis, alpha_s: f64, tau: f64, dt: f64, n_steps: usize) -> Self {
        let nb = basis.len();
        let es = (-alpha_s * (dt / tau)).exp();
        let mut rows = Vec::with_capacity(n_steps + 1);
        let mut vals = Vec::new();
        let mut phi = vec![0.0; nb];
        let mut s = 1.0;
        let mut window = (0, 0);
        for _ in 0..=n_steps {
            let (lo, hi) = basis.normalized_window(s, window, &mut phi);
            window = (lo, hi);
            rows.push((lo as u32, hi as u32, vals.len() as u32));
            vals.extend_from_slice(&phi[lo..hi]);
            s *= es;
        }
        Self {
            dt,
            tau,
            alpha_s,
            basis: basis.clone(),
            rows,
            vals,
        }
    }

    /// Steps tabulated (rows).
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Never true (a table has the phase at `k = 0`).
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The step of this grid [s].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// True when this table serves a grid of `n_steps` steps of `dt` at `tau` and `alpha_s`
    /// for exactly these kernels (centres and widths).
    pub fn serves(&self, basis: &Basis, alpha_s: f64, tau: f64, dt: f64, n_steps: usize) -> bool {
        self.basis == *basis
            && self.alpha_s == alpha_s
            && self.tau == tau
            && self.dt == dt
            && self.rows.len() > n_steps
    }

    /// Row `k`: `(lo, hi, values)` with `values.len() == hi - lo`.
    #[inline]
    pub fn row(&self, k: usize) -> (usize, usize, &[f64]) {
        let (lo, hi, off) = self.rows[k];
        let (lo, hi, off) = (lo as usize, hi as usize, off as usize);
        (lo, hi, &self.vals[off..off + hi - lo])
    }
}

/// The grid a rollout asked for, and the table once a grid is asked for twice in a row.
#[derive(Debug, Default)]
struct Slot {
    last: Option<(usize, u64, u64, u64, usize)>,
    table: Option<Arc<PhaseTable>>,
}

/// The primitive's last table, shared by its clones (and their integrators).
#[derive(Debug, Clone, Default)]
pub struct PhaseCache(Arc<Mutex<Slot>>);

impl PhaseCache {
    /// The table for this grid: the cached one if it serves it; a new one (then cached) when
    /// the previous request was for the same grid (a one-off rollout does not pay for a table);
    /// else `None`. Always `None` for grids longer than [`MAX_TABLE_STEPS`].
    pub fn get(
        &self,
        basis: &Basis,
        alpha_s: f64,
        tau: f64,
        dt: f64,
        n_steps: usize,
    ) -> Option<Arc<PhaseTable>> {
        if n_steps > MAX_TABLE_STEPS || !(dt.is_finite() && dt > 0.0) {
            return None;
        }
        let mut slot = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(t) = slot.table.as_ref() {
            if t.serves(basis, alpha_s, tau, dt, n_steps) {
                return Some(t.clone());
            }
        }
        let key = (
            basis.len(),
            alpha_s.to_bits(),
            tau.to_bits(),
            dt.to_bits(),
            n_steps,
        );
        if slot.last != Some(key) {
            slot.last = Some(key);
            return None;
        }
        let t = Arc::new(PhaseTable::new(basis, alpha_s, tau, dt, n_steps));
        slot.table = Some(t.clone());
        Some(t)
    }
}

/// Caches are not part of a primitive's value.
impl PartialEq for PhaseCache {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}
