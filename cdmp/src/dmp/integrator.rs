//! The one integrator of DMPs and CDMPs: a non-allocating `step` for online use.
//!
//! Each call of [`Integrator::step`] evaluates the acceleration at the current state (forcing term,
//! coupling, spring-damper), returns the reference at the current time, then advances the state by
//! `dt` with semi-implicit Euler (`z += dt/tau * tau_dz; x += dt/tau * z`) and the phase and goal
//! systems with their exact exponential solutions.

use crate::bounded::{self, Limits, DDXI_MAX, DXI_MAX, XI_MAX};
use crate::coupling::{Coupling, CouplingInput};
use crate::error::{check_finite, check_len, CdmpError, Result};
use crate::feasible::{self, BoundActivity, KinematicLimits};

use std::sync::Arc;

use super::lanes;
use super::phase::{PhaseCache, PhaseTable};
use super::Trajectory;
use super::{Basis, DmpConfig, DofScaling};

/// Evaluations per block of [`Integrator::run_grid`] (the forcing terms of a block are
/// computed together; about 55 kB of scratch for 7 DoFs and 50 basis functions).
pub(crate) const GRID_BLOCK: usize = 256;

/// DoFs per block of [`forcing_dots`] (two AVX2 registers, four SSE2 ones).
const LANES: usize = 8;

/// `out[i] = phi . w_i[lo..lo + phi.len()]` for every DoF at once, from the weights transposed
/// into blocks of [`LANES`] DoFs (`wt[(b * n_basis + j) * LANES + q]` = weight `j` of DoF
/// `b * LANES + q`, zero for padding). Per DoF the order of operations is that of a dot product
/// with four accumulators over chunks of four and a tail, `(a0 + a1) + (a2 + a3) + tail`:
/// vectorised across DoFs, each lane rounds exactly as the scalar loop would.
#[inline(always)]
fn forcing_dots_generic(phi: &[f64], wt: &[f64], n_basis: usize, lo: usize, out: &mut [f64]) {
    forcing_dots_scaled(phi, wt, n_basis, lo, None, out)
}

/// [`forcing_dots_generic`], each result then multiplied by `scale[i]` when given (the same
/// bits as multiplying afterwards, without storing and reloading the dot products).
#[inline(always)]
fn forcing_dots_scaled(
    phi: &[f64],
    wt: &[f64],
    n_basis: usize,
    lo: usize,
    scale: Option<&[f64]>,
    out: &mut [f64],
) {
    let len = phi.len();
    let chunks = len / 4;
    for (b, out) in out.chunks_mut(LANES).enumerate() {
        let block = &wt[b * n_basis * LANES..(b + 1) * n_basis * LANES];
        let row = |j: usize| -> &[f64; LANES] {
            block[(lo + j) * LANES..(lo + j + 1) * LANES]
                .try_into()
                .expect("a block row holds LANES values")
        };
        let mut acc = [[0.0f64; LANES]; 4];
        for c in 0..chunks {
            for (k, acc) in acc.iter_mut().enumerate() {
                let j = 4 * c + k;
                let (p, r) = (phi[j], row(j));
                for q in 0..LANES {
                    acc[q] += p * r[q];
                }
            }
        }
        let mut tail = [0.0f64; LANES];
        for (j, &p) in phi.iter().enumerate().skip(4 * chunks) {
            let r = row(j);
            for q in 0..LANES {
                tail[q] += p * r[q];
            }
        }
        match scale {
            Some(c) => {
                let c = &c[b * LANES..b * LANES + out.len()];
                for (q, (o, &c)) in out.iter_mut().zip(c).enumerate() {
                    *o = ((acc[0][q] + acc[1][q]) + (acc[2][q] + acc[3][q]) + tail[q]) * c;
                }
            }
            None => {
                for (q, o) in out.iter_mut().enumerate() {
                    *o = (acc[0][q] + acc[1][q]) + (acc[2][q] + acc[3][q]) + tail[q];
                }
            }
        }
    }
}

/// [`forcing_dots_generic`] compiled for AVX2 (no FMA: the same bits).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn forcing_dots_avx2(phi: &[f64], wt: &[f64], n_basis: usize, lo: usize, out: &mut [f64]) {
    forcing_dots_generic(phi, wt, n_basis, lo, out)
}

#[inline]
fn forcing_dots(phi: &[f64], wt: &[f64], n_basis: usize, lo: usize, out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above)
            unsafe { forcing_dots_avx2(phi, wt, n_basis, lo, out) };
            return;
        }
    }
    forcing_dots_generic(phi, wt, n_basis, lo, out)
}

/// A plain DMP's DMP-space acceleration `tau dz = a_z (b_z (g - x) - z) + f + tau^2 c`, a
/// non-finite coupling `c` taken as 0 and a non-finite result as 0.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn dmp_acceleration(az: f64, bz: f64, tau2: f64, g: f64, x: f64, z: f64, f: f64, c: f64) -> f64 {
    let c = if c.is_finite() { c } else { 0.0 };
    let a = az * (bz * (g - x) - z) + f + tau2 * c;
    if a.is_finite() {
        a
    } else {
        0.0
    }
}

/// A plain DMP's semi-implicit Euler step of `(z, x)` with acceleration `a` (`k = dt / tau`).
#[inline(always)]
fn euler_step(k: f64, a: f64, z: f64, x: f64) -> (f64, f64) {
    let zi = z + k * a;
    (zi, x + k * zi)
}

/// The sums of the windows' exponentials (the evaluations of `rows` whose activations are in
/// `args`; 0 for the others), each in index order as [`Basis::normalize_window`] sums them, four
/// windows at a time: four independent chains of additions instead of one.
fn window_sums(args: &[f64], rows: &[(usize, usize, Option<usize>)], sums: &mut [f64]) {
    let win = |r: usize| -> &[f64] {
        match rows[r] {
            (lo, hi, Some(off)) => &args[off..off + hi - lo],
            _ => &[],
        }
    };
    let m = rows.len().min(sums.len());
    let mut r = 0;
    while r + 4 <= m {
        let w = [win(r), win(r + 1), win(r + 2), win(r + 3)];
        let common = w.iter().map(|v| v.len()).min().unwrap_or(0);
        let mut acc = [0.0f64; 4];
        let (w0, w1, w2, w3) = (
            &w[0][..common],
            &w[1][..common],
            &w[2][..common],
            &w[3][..common],
        );
        for (((&a, &b), &c), &d) in w0.iter().zip(w1).zip(w2).zip(w3) {
            acc[0] += a;
            acc[1] += b;
            acc[2] += c;
            acc[3] += d;
        }
        for q in 0..4 {
            for &v in &w[q][common..] {
                acc[q] += v;
            }
            sums[r + q] = acc[q];
        }
        r += 4;
    }
    for (r, out) in sums.iter_mut().enumerate().take(m).skip(r) {
        let mut acc = 0.0;
        for &v in win(r) {
            acc += v;
        }
        *out = acc;
    }
}

/// Appends `src` to `v` with a few vector moves instead of a call to `memcpy` (the state of one
/// sample is a handful of values: the call would cost more than the copy).
#[inline(always)]
fn extend_short(v: &mut Vec<f64>, src: &[f64]) {
    let n = src.len();
    v.reserve(n);
    let len = v.len();
    let dst = &mut v.spare_capacity_mut()[..n];
    let copy4 = |dst: &mut [std::mem::MaybeUninit<f64>], i: usize| {
        let a: [f64; 4] = src[i..i + 4].try_into().expect("four values");
        for (d, a) in dst[i..i + 4].iter_mut().zip(a) {
            d.write(a);
        }
    };
    if n >= 4 {
        // chunks of four, the last one overlapping the one before
        let mut i = 0;
        while i + 4 < n {
            copy4(dst, i);
            i += 4;
        }
        copy4(dst, n - 4);
    } else {
        for (d, &a) in dst.iter_mut().zip(src) {
            d.write(a);
        }
    }
    // SAFETY: the `n` values after `len` are within the capacity reserved above and were all
    // written just above
    unsafe { v.set_len(len + n) };
}

/// The weights (row-major `n x n_basis`) in the blocked transposed layout of [`forcing_dots`].
fn transpose_weights(w: &[f64], n: usize, n_basis: usize, wt: &mut Vec<f64>) {
    wt.clear();
    wt.resize(n.div_ceil(LANES) * n_basis * LANES, 0.0);
    for j in 0..n_basis {
        transpose_column(w, n, n_basis, j, wt);
    }
}

/// Column `j` (weight `j` of every DoF) of [`transpose_weights`].
#[inline]
fn transpose_column(w: &[f64], n: usize, n_basis: usize, j: usize, wt: &mut [f64]) {
    for i in 0..n {
        wt[((i / LANES) * n_basis + j) * LANES + i % LANES] = w[i * n_basis + j];
    }
}

/// The dot product of one DoF in the order [`forcing_dots`] reproduces: four accumulators over
/// chunks of four, then the tail.
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// The reference at one instant. All slices have length `n_dofs`; joint space.
#[derive(Debug, Clone, Copy)]
pub struct StepOutput<'a> {
    /// Time since the start [s].
    pub t: f64,
    /// Phase `s` of the canonical system.
    pub s: f64,
    /// Positions [rad]; inside the limits for a CDMP.
    pub y: &'a [f64],
    /// Velocities [rad/s].
    pub dy: &'a [f64],
    /// Accelerations [rad/s^2].
    pub ddy: &'a [f64],
}

/// Integrates one DMP or CDMP from a start towards a (possibly moving) goal.
///
/// Built by [`super::Primitive::integrator`]. State lives in the DMP space (`y` or `xi`); inputs and
/// outputs are in joint space.
#[derive(Debug, Clone)]
pub struct Integrator {
    n: usize,
    // length of the per-DoF arrays below (state, goal, scales, limits, scratch and outputs): `n`
    // rounded up to a multiple of four, the DoFs past `n` zeros that stay zeros (every term of
    // theirs is 0), so that `lanes` covers them with whole vectors; outside the integrator only
    // `[..n]` is ever seen
    np: usize,
    alpha_z: f64,
    beta_z: f64,
    alpha_g: f64,
    alpha_s: f64,
    tau: f64,
    basis: Basis,
    n_basis: usize,
    weights: Vec<f64>,
    // the weights as forcing_dots reads them, valid when `weights_t_valid`. A step right after
    // `weights_mut` (a learner writing noisy weights at every step, Eq. 32) uses the row-major
    // weights with the scalar dot product instead (the same bits); the first step after one
    // without a write transposes them again
    weights_t: Vec<f64>,
    weights_t_valid: bool,
    weights_written: bool,
    // forcing scale k = k_fixed + (g - x0) * k_inv_amp (branch-free DofScaling::factor)
    k_fixed: Vec<f64>,
    k_inv_amp: Vec<f64>,
    inv_tau: f64,
    limits: Option<Limits>,
    // of the limits (empty for a DMP): centre o, half range d, the limits padded to `np` with
    // zeros; d (1 - tanh^2 xi) of this step
    centre: Vec<f64>,
    half: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    jac: Vec<f64>,
    boundary: crate::bounded::BoundaryPolicy,
    // state (DMP space)
    t: f64,
    s: f64,
    x: Vec<f64>,
    z: Vec<f64>,
    g: Vec<f64>,
    g0: Vec<f64>,
    x0: Vec<f64>,
    // scratch and outputs
    phi: Vec<f64>,
    acc: Vec<f64>,
    cpl: Vec<f64>,
    th: Vec<f64>,
    window: (usize, usize),
    // (dt, exp(-a_g dt / tau), exp(-a_s dt / tau)) of the last step
    decay: (f64, f64, f64),
    y: Vec<f64>,
    dy: Vec<f64>,
    ddy: Vec<f64>,
    // velocity and acceleration limits (crate::feasible) and how often they acted
    kin: Option<KinematicLimits>,
    activity: BoundActivity,
    // the activations of a fixed grid: used while every step so far had the table's dt
    phase_cache: Option<PhaseCache>,
    table: Option<Arc<PhaseTable>>,
    step_k: usize,
    // th holds tanh(x) of the current state already (advance_limited computed it)
    th_current: bool,
}

impl Integrator {
    /// Internal constructor: start and goal already in DMP space and validated.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        cfg: &DmpConfig,
        basis: Basis,
        weights: Vec<f64>,
        scaling: Vec<DofScaling>,
        limits: Option<Limits>,
        x_start: Vec<f64>,
        x_goal: Vec<f64>,
        tau: f64,
    ) -> Self {
        let n = x_start.len();
        let np = n.next_multiple_of(4);
        let pad = |mut v: Vec<f64>| {
            v.resize(np, 0.0);
            v
        };
        let n_basis = basis.len();
        let (k_fixed, k_inv_amp): (Vec<f64>, Vec<f64>) = scaling
            .iter()
            .map(|s| match *s {
                DofScaling::Amplitude { amplitude } => (0.0, 1.0 / amplitude),
                DofScaling::Fixed => (1.0, 0.0),
            })
            .unzip();
        let (centre, half, lower, upper, jac) = match &limits {
            Some(l) => {
                let (c, h): (Vec<f64>, Vec<f64>) =
                    (0..n).map(|i| (l.centre(i), l.half_range(i))).unzip();
                let (lo, hi) = (l.lower().to_vec(), l.upper().to_vec());
                (pad(c), pad(h), pad(lo), pad(hi), vec![0.0; np])
            }
            None => Default::default(),
        };
        Self {
            k_fixed: pad(k_fixed),
            k_inv_amp: pad(k_inv_amp),
            inv_tau: 1.0 / tau,
            centre,
            half,
            lower,
            upper,
            jac,
            n,
            np,
            alpha_z: cfg.alpha_z,
            beta_z: cfg.beta_z,
            alpha_g: cfg.alpha_g,
            alpha_s: cfg.alpha_s,
            tau,
            basis,
            n_basis,
            weights_t: {
                let mut wt = Vec::new();
                transpose_weights(&weights, n, n_basis, &mut wt);
                wt
            },
            weights_t_valid: true,
            weights_written: false,
            weights,
            limits,
            boundary: cfg.boundary,
            t: 0.0,
            s: 1.0,
            z: vec![0.0; np],
            g: pad(x_goal.clone()),
            g0: pad(x_goal),
            x0: pad(x_start.clone()),
            x: pad(x_start),
            phi: vec![0.0; n_basis],
            acc: vec![0.0; np],
            cpl: vec![0.0; np],
            th: vec![0.0; np],
            window: (0, 0),
            decay: (f64::NAN, 1.0, 1.0),
            y: vec![0.0; np],
            dy: vec![0.0; np],
            ddy: vec![0.0; np],
            kin: None,
            activity: BoundActivity::default(),
            phase_cache: None,
            table: None,
            step_k: 0,
            th_current: false,
        }
    }

    /// The primitive's activation cache (set by the primitive that builds this integrator).
    pub(crate) fn set_phase_cache(&mut self, cache: PhaseCache) {
        self.phase_cache = Some(cache);
    }

    /// Declares that the next `n_steps` steps all take `dt`: from the start of the integration,
    /// the basis activations are then read from the primitive's [`PhaseTable`] of this grid
    /// (built on first use and shared by every later rollout on it) instead of being evaluated;
    /// the values are the same bit for bit. Has no effect after the first step, for grids above
    /// [`super::MAX_TABLE_STEPS`] steps, or for an integrator not made by a primitive. A step
    /// with another `dt` ends the use of the table.
    pub fn prepare_grid(&mut self, dt: f64, n_steps: usize) {
        if self.step_k != 0 || self.t != 0.0 {
            return;
        }
        if let Some(c) = &self.phase_cache {
            self.table = c.get(&self.basis, self.alpha_s, self.tau, dt, n_steps);
        }
    }

    /// Uses `table` for the activations from the start. A table of other kernels, `a_s` or
    /// `tau` is ignored (returns false), as is any table after the first step.
    pub fn set_phase_table(&mut self, table: Arc<PhaseTable>) -> bool {
        let ok = self.step_k == 0
            && self.t == 0.0
            && table.serves(&self.basis, self.alpha_s, self.tau, table.dt(), 0);
        if ok {
            self.table = Some(table);
        }
        ok
    }

    /// The normalised activations at the current phase into `phi`; returns the window.
    #[inline(always)]
    fn activations(&mut self) -> (usize, usize) {
        if let Some(tab) = &self.table {
            if self.step_k < tab.len() {
                let (lo, hi, v) = tab.row(self.step_k);
                let (plo, phi_) = self.window;
                // zeros outside the window, as Basis::normalized writes them
                for j in plo..phi_.min(self.n_basis) {
                    if j < lo || j >= hi {
                        self.phi[j] = 0.0;
                    }
                }
                if plo == 0 && phi_ == 0 {
                    self.phi.fill(0.0);
                }
                self.phi[lo..hi].copy_from_slice(v);
                self.window = (lo, hi);
                return (lo, hi);
            }
        }
        let (plo, phi_) = self.window;
        let (lo, hi) = self
            .basis
            .normalized_window(self.s, self.window, &mut self.phi);
        // zeros outside the window, as Basis::normalized writes them (only the previous window
        // can hold other values)
        for j in plo..phi_.min(self.n_basis) {
            if j < lo || j >= hi {
                self.phi[j] = 0.0;
            }
        }
        self.window = (lo, hi);
        (lo, hi)
    }

    /// Sets (or clears) the velocity and acceleration limits of this CDMP's steps
    /// ([`crate::feasible`]).
    ///
    /// # Errors
    /// [`CdmpError::SizeMismatch`] for another length, [`CdmpError::InvalidModel`] for a plain
    /// DMP.
    pub fn set_kinematic_limits(&mut self, kin: Option<KinematicLimits>) -> Result<()> {
        if let Some(k) = &kin {
            check_len("kinematic_limits", k.n_dofs(), self.n)?;
            if self.limits.is_none() {
                return Err(CdmpError::InvalidModel {
                    source_name: "integrator".into(),
                    reason: "kinematic limits need position limits (a CDMP)".into(),
                });
            }
        }
        self.kin = kin;
        Ok(())
    }

    /// The velocity and acceleration limits, if set.
    pub fn kinematic_limits(&self) -> Option<&KinematicLimits> {
        self.kin.as_ref()
    }

    /// How often the kinematic limits changed a step so far.
    pub fn bound_activity(&self) -> BoundActivity {
        self.activity
    }

    /// Number of degrees of freedom.
    pub fn n_dofs(&self) -> usize {
        self.n
    }

    /// Time since the start [s].
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Current phase `s`.
    pub fn phase(&self) -> f64 {
        self.s
    }

    /// Temporal scaling `tau` [s].
    pub fn tau(&self) -> f64 {
        self.tau
    }

    /// The limits of a CDMP (`None` for a plain DMP).
    pub fn limits(&self) -> Option<&Limits> {
        self.limits.as_ref()
    }

    /// Forcing weights, row-major `n_dofs x n_basis`, in DMP space. Writable so that a learner can
    /// add per-step exploration noise (Eq. 32) between steps.
    pub fn weights_mut(&mut self) -> &mut [f64] {
        self.weights_written = true;
        &mut self.weights
    }

    /// Forcing weights, row-major `n_dofs x n_basis`.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Normalised basis activations of the last evaluated step (length `n_basis`); the basis
    /// vector `g_t` of Eq. 24 is these times `s * k`.
    pub fn last_activations(&self) -> &[f64] {
        &self.phi
    }

    /// The DMP-space state `(x, tau*dx, g)` (length `n_dofs` each): `x` is `xi` for a CDMP.
    pub fn dmp_state(&self) -> (&[f64], &[f64], &[f64]) {
        let n = self.n;
        (&self.x[..n], &self.z[..n], &self.g[..n])
    }

    /// Sets a new goal (joint space, length `n_dofs`) while moving; the goal state relaxes to it
    /// through the goal system (Eq. 14). For a CDMP the goal must lie inside the limits (or is
    /// pulled inside by the configured boundary policy; the adjusted goal is returned).
    pub fn set_goal(&mut self, goal: &[f64]) -> Result<Vec<Option<f64>>> {
        check_len("goal", goal.len(), self.n)?;
        check_finite("goal", goal)?;
        let mut mapped = vec![0.0; self.n];
        let mut adjusted = vec![None; self.n];
        for i in 0..self.n {
            match &self.limits {
                Some(l) => {
                    let (xi, adj) = l.to_exogenous("goal", i, goal[i], self.boundary)?;
                    mapped[i] = xi;
                    adjusted[i] = adj;
                }
                None => mapped[i] = goal[i],
            }
        }
        self.g0[..self.n].copy_from_slice(&mapped);
        Ok(adjusted)
    }

    /// Sets the goal target directly in DMP space (length `n_dofs`, finite; `|xi| <= XI_MAX` is
    /// enforced by capping). Used by learners that explore the goal in exogenous space (Eq. 33).
    pub fn set_goal_dmp_space(&mut self, goal: &[f64]) -> Result<()> {
        check_len("goal", goal.len(), self.n)?;
        check_finite("goal", goal)?;
        for (g0, &v) in self.g0.iter_mut().zip(goal) {
            *g0 = if self.limits.is_some() {
                v.clamp(-XI_MAX, XI_MAX)
            } else {
                v
            };
        }
        Ok(())
    }

    /// Evaluates accelerations at the current state into `acc` (DMP space) and the joint-space
    /// outputs. For a CDMP `tanh(xi)` is computed once per DoF and reused (Eq. 27-29 and the
    /// inverse Jacobian of the coupling term). The forcing terms come first: they depend on the
    /// phase only, so their long chain (exponentials, normalisation, dot products) starts at once
    /// and the state's (`tanh`, Jacobian) runs beside it.
    #[inline(always)]
    fn evaluate<C: Coupling + ?Sized>(&mut self, coupling: &mut C) {
        self.evaluate_state(coupling);
        self.accelerations();
    }

    /// [`Self::evaluate`] up to the accelerations: the forcing terms into `acc`, the joint state,
    /// the coupling.
    #[inline(always)]
    fn evaluate_state<C: Coupling + ?Sized>(&mut self, coupling: &mut C) {
        // SAFETY: without AVX2 nothing assumes the CPU has it
        unsafe { self.evaluate_state_with::<false, C>(coupling) };
    }

    /// [`Self::evaluate_state`]; `AVX2` as in [`Self::joint_state_with`].
    ///
    /// # Safety
    /// With `AVX2`, the CPU must support AVX2 (it runs the vector forms without checking).
    #[inline(always)]
    unsafe fn evaluate_state_with<const AVX2: bool, C: Coupling + ?Sized>(
        &mut self,
        coupling: &mut C,
    ) {
        let (lo, hi) = self.activations();
        // SAFETY: this function's contract
        unsafe { self.forcing_with::<AVX2>(lo, hi) };
        // SAFETY: this function's contract
        unsafe { self.joint_state_with::<AVX2>() };
        self.couple(coupling);
    }

    /// Whether a step of `dt` can take [`Self::accelerate_and_advance_with`]: a CDMP without
    /// velocity and acceleration limits, a usable `dt`.
    #[inline(always)]
    fn fused_step(&self, dt: f64) -> bool {
        self.limits.is_some() && self.kin.is_none() && dt.is_finite() && dt > 0.0
    }

    /// The scalars of a CDMP's accelerations (`tau^2`, `1 / tau`, `1 / tau^2`, the cap on `a`).
    #[inline(always)]
    fn accel_consts(&self) -> lanes::AccelConsts {
        let tau2 = self.tau * self.tau;
        let inv_tau = self.inv_tau;
        lanes::AccelConsts {
            alpha_z: self.alpha_z,
            beta_z: self.beta_z,
            tau2,
            inv_tau,
            inv_tau2: inv_tau * inv_tau,
            a_max: DDXI_MAX * tau2,
        }
    }

    /// [`Self::accelerations`] then [`Self::advance`] of a CDMP without kinematic limits, in one
    /// pass over the DoFs (the same values), the forcing terms (then the accelerations) in `acc`
    /// when given, else in the integrator's own; `AVX2` as in [`Self::joint_state_with`].
    ///
    /// # Safety
    /// With `AVX2`, the CPU must support AVX2 (it runs the vector forms without checking).
    #[inline(always)]
    unsafe fn accelerate_and_advance_with<const AVX2: bool>(
        &mut self,
        dt: f64,
        acc: Option<&mut [f64]>,
    ) {
        let n = self.np;
        let k = dt / self.tau;
        let consts = self.accel_consts();
        let acc = match acc {
            Some(a) => &mut a[..n],
            None => &mut self.acc[..n],
        };
        let i = lanes::AccelIn {
            g: &self.g[..n],
            cpl: &self.cpl[..n],
            half: &self.half[..n],
            th: &self.th[..n],
            jac: &self.jac[..n],
        };
        let (z_max, ddy) = (DXI_MAX * self.tau, &mut self.ddy[..n]);
        let (z, x) = (&mut self.z[..n], &mut self.x[..n]);
        #[cfg(target_arch = "x86_64")]
        if AVX2 {
            // SAFETY: this function's contract
            unsafe {
                lanes::accelerate_and_advance_avx2(&i, consts, k, z_max, XI_MAX, acc, ddy, z, x)
            };
        } else {
            lanes::accelerate_and_advance(&i, consts, k, z_max, XI_MAX, acc, ddy, z, x);
        }
        #[cfg(not(target_arch = "x86_64"))]
        lanes::accelerate_and_advance(&i, consts, k, z_max, XI_MAX, acc, ddy, z, x);
        self.advance_clocks(dt, k);
    }

    /// [`Self::accelerations`] then [`Self::advance`] of a plain DMP in one pass over the DoFs,
    /// the forcing terms read from `f` (the same values; `acc` is left as it was).
    #[inline(always)]
    fn dmp_accelerate_and_advance(&mut self, f: &[f64], dt: f64) {
        let n = self.n;
        let k = dt / self.tau;
        self.update_decay(dt, k);
        let eg = self.decay.1;
        let tau2 = self.tau * self.tau;
        let inv_tau2 = self.inv_tau * self.inv_tau;
        let (az, bz) = (self.alpha_z, self.beta_z);
        let (f, cpl, g0) = (&f[..n], &self.cpl[..n], &self.g0[..n]);
        let (x, z, g) = (&mut self.x[..n], &mut self.z[..n], &mut self.g[..n]);
        let ddy = &mut self.ddy[..n];
        for i in 0..n {
            let a = dmp_acceleration(az, bz, tau2, g[i], x[i], z[i], f[i], cpl[i]);
            ddy[i] = a * inv_tau2;
            (z[i], x[i]) = euler_step(k, a, z[i], x[i]);
            g[i] = g0[i] + (g[i] - g0[i]) * eg;
        }
        self.advance_phase(dt);
    }

    /// Joint-space position and velocity (and the Jacobian `d (1 - tanh^2 xi)` of a CDMP) of
    /// the current state: what the coupling term sees.
    /// `AVX2`: the vector form inlined, for the callers compiled for AVX2 (`true` comes only from
    /// `step_state_avx2` and `run_grid_avx2`, through `step_state_with` and `run_grid_generic`).
    ///
    /// # Safety
    /// With `AVX2`, the CPU must support AVX2 (it runs the vector forms without checking).
    #[inline(always)]
    unsafe fn joint_state_with<const AVX2: bool>(&mut self) {
        let (n, np) = (self.n, self.np);
        let inv_tau = self.inv_tau;
        if self.limits.is_some() {
            let n = np;
            let i = lanes::JointStateIn {
                x: &self.x[..n],
                z: &self.z[..n],
                centre: &self.centre[..n],
                half: &self.half[..n],
                lower: &self.lower[..n],
                upper: &self.upper[..n],
            };
            let mut o = lanes::JointStateOut {
                th: &mut self.th[..n],
                jac: &mut self.jac[..n],
                y: &mut self.y[..n],
                dy: &mut self.dy[..n],
            };
            #[cfg(target_arch = "x86_64")]
            if AVX2 {
                // SAFETY: this function's contract
                unsafe { lanes::joint_state_avx2(&i, inv_tau, self.th_current, &mut o) };
            } else {
                lanes::joint_state(&i, inv_tau, self.th_current, &mut o);
            }
            #[cfg(not(target_arch = "x86_64"))]
            lanes::joint_state(&i, inv_tau, self.th_current, &mut o);
            self.th_current = false;
        } else {
            let (x, z) = (&self.x[..n], &self.z[..n]);
            let (y, dy) = (&mut self.y[..n], &mut self.dy[..n]);
            for i in 0..n {
                y[i] = x[i];
                dy[i] = z[i] * inv_tau;
            }
        }
    }

    /// The coupling term's joint accelerations at the current state, into `cpl`.
    #[inline(always)]
    fn couple<C: Coupling + ?Sized>(&mut self, coupling: &mut C) {
        let n = self.n;
        let input = CouplingInput {
            t: self.t,
            s: self.s,
            q: &self.y[..n],
            dq: &self.dy[..n],
        };
        coupling.joint_acceleration(&input, &mut self.cpl[..n]);
    }

    /// Makes `weights_t` usable by [`forcing_dots`] (after writes through `weights_mut`).
    #[inline(always)]
    fn refresh_transposed_weights(&mut self) {
        if !self.weights_t_valid || self.weights_written {
            transpose_weights(&self.weights, self.n, self.n_basis, &mut self.weights_t);
            self.weights_t_valid = true;
            self.weights_written = false;
        }
    }

    /// The forcing terms `s k (phi . w)` of the current phase (activations in `phi[lo..hi]`),
    /// into `acc`; `AVX2` as in [`Self::joint_state_with`].
    ///
    /// # Safety
    /// With `AVX2`, the CPU must support AVX2 (it runs the vector forms without checking).
    #[inline(always)]
    unsafe fn forcing_with<const AVX2: bool>(&mut self, lo: usize, hi: usize) {
        let (n, nb) = (self.n, self.n_basis);
        if self.weights_written {
            // written since the last step (maybe at every step): the row-major weights
            let (phi, w) = (&self.phi[lo..hi], &self.weights[..n * nb]);
            for (i, f) in self.acc[..n].iter_mut().enumerate() {
                *f = dot(phi, &w[i * nb + lo..i * nb + hi]);
            }
            self.weights_written = false;
            self.weights_t_valid = false;
        } else {
            self.refresh_transposed_weights();
            // a CDMP's padding DoFs too (zero weights): whole vectors for the lanes, written as
            // vectors
            let m = if self.limits.is_some() { self.np } else { n };
            forcing_dots(
                &self.phi[lo..hi],
                &self.weights_t,
                nb,
                lo,
                &mut self.acc[..m],
            );
        }
        if self.limits.is_some() {
            // vector stores, which the bounded accelerations' vector loads are forwarded from
            let n = self.np;
            let (g, x0) = (&self.g[..n], &self.x0[..n]);
            let (kf, ka) = (&self.k_fixed[..n], &self.k_inv_amp[..n]);
            let f = &mut self.acc[..n];
            #[cfg(target_arch = "x86_64")]
            if AVX2 {
                // SAFETY: this function's contract
                unsafe { lanes::scale_forcing_avx2(self.s, g, x0, kf, ka, f) };
            } else {
                lanes::scale_forcing(self.s, g, x0, kf, ka, f);
            }
            #[cfg(not(target_arch = "x86_64"))]
            lanes::scale_forcing(self.s, g, x0, kf, ka, f);
        } else {
            let (g, x0) = (&self.g[..n], &self.x0[..n]);
            let (kf, ka) = (&self.k_fixed[..n], &self.k_inv_amp[..n]);
            let s = self.s;
            for (i, f) in self.acc[..n].iter_mut().enumerate() {
                *f *= s * (kf[i] + (g[i] - x0[i]) * ka[i]);
            }
        }
    }

    /// The DMP-space accelerations into `acc` (holding the forcing terms) and the joint-space
    /// ones into `ddy`: `tau dz = a_z (b_z (g - x) - z) + f + tau^2 c`, Eq. 29 for a CDMP.
    #[inline(always)]
    fn accelerations(&mut self) {
        // a CDMP's run through `lanes` over the padded arrays
        let n = if self.limits.is_some() {
            self.np
        } else {
            self.n
        };
        let tau = self.tau;
        let tau2 = tau * tau;
        let inv_tau = self.inv_tau;
        let inv_tau2 = inv_tau * inv_tau;
        let (az, bz) = (self.alpha_z, self.beta_z);
        let (x, z, g, cpl) = (&self.x[..n], &self.z[..n], &self.g[..n], &self.cpl[..n]);
        let consts = self.accel_consts();
        let (acc, ddy) = (&mut self.acc[..n], &mut self.ddy[..n]);
        if self.limits.is_some() {
            let input = lanes::AccelIn {
                g,
                cpl,
                half: &self.half[..n],
                th: &self.th[..n],
                jac: &self.jac[..n],
            };
            lanes::accelerations(&input, x, z, consts, acc, ddy);
        } else {
            for i in 0..n {
                let a = dmp_acceleration(az, bz, tau2, g[i], x[i], z[i], acc[i], cpl[i]);
                acc[i] = a;
                ddy[i] = a * inv_tau2;
            }
        }
    }

    /// Runs a whole rollout on a fixed step: `steps * substeps` steps of `h`, then one more
    /// evaluation (as [`Self::current`]), pushing every `substeps`-th reference into `tr` at
    /// `sample_dt` apart. The same references, bit for bit, as those calls one at a time
    /// (`Primitive::run_substeps` made them so before), computed in two passes per block of
    /// [`GRID_BLOCK`] evaluations: first the forcing terms of the whole block (the phase and
    /// goal systems do not depend on the state, so their activations, exponentials and dot
    /// products are independent of each other and pipeline), then the state one step at a
    /// time. Consumes the integrator (its activations are not kept).
    ///
    /// Compiled for AVX2 too when the CPU has it (the loops over DoFs and kernels then take
    /// four values at a time): the same bits, as no multiplication and addition are fused.
    pub(crate) fn run_grid<C: Coupling + ?Sized>(
        self,
        h: f64,
        steps: usize,
        substeps: usize,
        sample_dt: f64,
        coupling: &mut C,
        tr: &mut Trajectory,
    ) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above)
                unsafe { self.run_grid_avx2(h, steps, substeps, sample_dt, coupling, tr) };
                return;
            }
        }
        // SAFETY: without AVX2 nothing assumes the CPU has it
        unsafe { self.run_grid_generic::<false, C>(h, steps, substeps, sample_dt, coupling, tr) }
    }

    /// [`Self::run_grid_generic`] compiled for AVX2 (no FMA: the same bits).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_grid_avx2<C: Coupling + ?Sized>(
        self,
        h: f64,
        steps: usize,
        substeps: usize,
        sample_dt: f64,
        coupling: &mut C,
        tr: &mut Trajectory,
    ) {
        // SAFETY: the CPU supports AVX2 (this function's contract)
        unsafe { self.run_grid_generic::<true, C>(h, steps, substeps, sample_dt, coupling, tr) }
    }

    /// [`Self::run_grid`] for any CPU; `AVX2` as in [`Self::joint_state_with`].
    ///
    /// # Safety
    /// With `AVX2`, the CPU must support AVX2 (it runs the vector forms without checking).
    #[inline(always)]
    unsafe fn run_grid_generic<const AVX2: bool, C: Coupling + ?Sized>(
        mut self,
        h: f64,
        steps: usize,
        substeps: usize,
        sample_dt: f64,
        coupling: &mut C,
        tr: &mut Trajectory,
    ) {
        let n = self.n;
        let np = if self.limits.is_some() { self.np } else { n };
        let total = steps * substeps;
        let k = h / self.tau;
        let (eg, es) = ((-self.alpha_g * k).exp(), (-self.alpha_s * k).exp());
        // a CDMP's rows of `np` (the padding DoFs' forcing terms and scales zero), as the lanes
        // read them
        let mut forcing = vec![0.0; GRID_BLOCK * np];
        let mut scale = vec![0.0; GRID_BLOCK * np];
        let mut args: Vec<f64> = Vec::new();
        let mut sums = vec![0.0; GRID_BLOCK];
        // per evaluation: window and where its activations are (None: the phase table)
        let mut rows: Vec<(usize, usize, Option<usize>)> = Vec::with_capacity(GRID_BLOCK);
        let mut g = self.g.clone();
        let (mut sample, mut sub) = (0usize, 0usize);
        let mut e0 = 0;
        while e0 <= total {
            let m = GRID_BLOCK.min(total + 1 - e0);
            // pass 1: the forcing terms of evaluations e0..e0 + m
            rows.clear();
            args.clear();
            let (mut s, mut window, mut step_k) = (self.s, self.window, self.step_k);
            let mut table = self.table.clone();
            g.copy_from_slice(&self.g);
            let g = &mut g[..n];
            let (kf, ka) = (&self.k_fixed[..n], &self.k_inv_amp[..n]);
            let (x0, g0) = (&self.x0[..n], &self.g0[..n]);
            for r in 0..m {
                match table.as_ref().filter(|t| step_k < t.len()) {
                    Some(t) => {
                        let (lo, hi, _) = t.row(step_k);
                        rows.push((lo, hi, None));
                        window = (lo, hi);
                    }
                    None => {
                        let (lo, hi, e_min) = self.basis.find_window(s, window);
                        let off = args.len();
                        self.basis
                            .push_window_exponents(s, lo, hi, e_min, &mut args);
                        rows.push((lo, hi, Some(off)));
                        window = (lo, hi);
                    }
                }
                let sc = &mut scale[r * np..r * np + n];
                for i in 0..n {
                    sc[i] = s * (kf[i] + (g[i] - x0[i]) * ka[i]);
                }
                // the advance that follows this evaluation (none after the last)
                if e0 + r < total {
                    for i in 0..n {
                        g[i] = g0[i] + (g[i] - g0[i]) * eg;
                    }
                    s *= es;
                    if let Some(t) = &table {
                        if h == t.dt() {
                            step_k += 1;
                        } else {
                            table = None;
                        }
                    }
                }
            }
            crate::fastmath::exp_batch(&mut args);
            window_sums(&args, &rows, &mut sums[..m]);
            self.refresh_transposed_weights();
            let nb = self.n_basis;
            for (r, &(lo, hi, off)) in rows.iter().enumerate() {
                let f = &mut forcing[r * np..(r + 1) * np];
                // (the generic form inlined here: compiled for AVX2 with this loop)
                let sc = Some(&scale[r * np..(r + 1) * np]);
                match off {
                    Some(off) => {
                        let win = &mut args[off..off + hi - lo];
                        Basis::scale_window(win, sums[r]);
                        forcing_dots_scaled(win, &self.weights_t, nb, lo, sc, f);
                    }
                    None => {
                        let t = self.table.as_ref().expect("rows from the table have one");
                        let (_, _, v) = t.row(self.step_k + r);
                        forcing_dots_scaled(v, &self.weights_t, nb, lo, sc, f);
                    }
                }
            }
            // pass 2: the state
            for r in 0..m {
                let e = e0 + r;
                let f = &mut forcing[r * np..(r + 1) * np];
                // SAFETY: this function's contract
                unsafe { self.joint_state_with::<AVX2>() };
                self.couple(coupling);
                if e < total && self.limits.is_none() {
                    self.dmp_accelerate_and_advance(f, h);
                } else if e < total && self.fused_step(h) {
                    // the forcing terms become the accelerations in place
                    // SAFETY: this function's contract
                    unsafe { self.accelerate_and_advance_with::<AVX2>(h, Some(f)) };
                } else {
                    self.acc[..np].copy_from_slice(f);
                    self.accelerations();
                    if e < total {
                        if self.kin.is_some() {
                            self.advance_limited(h);
                        } else {
                            self.advance(h);
                        }
                    } else if let Some(kl) = &self.kin {
                        for (a, &mx) in self.ddy.iter_mut().zip(kl.a_max()) {
                            *a = a.clamp(-mx, mx);
                        }
                    }
                }
                // e is sample `sample` and `sub` steps after it (no division per step)
                let sampled = sub == 0;
                sub += 1;
                if sub == substeps {
                    sub = 0;
                }
                if sampled {
                    tr.times.push(sample as f64 * sample_dt);
                    sample += 1;
                    extend_short(&mut tr.positions, &self.y[..n]);
                    extend_short(&mut tr.velocities, &self.dy[..n]);
                    extend_short(&mut tr.accelerations, &self.ddy[..n]);
                }
            }
            self.window = window;
            e0 += m;
        }
        tr.bound_activity = self.activity;
    }

    /// The reference at the current time (evaluating the coupling), without advancing.
    pub fn current<C: Coupling + ?Sized>(&mut self, coupling: &mut C) -> StepOutput<'_> {
        self.evaluate(coupling);
        if let Some(k) = &self.kin {
            // no step follows: the reported acceleration is only kept inside its bound
            for (a, &m) in self.ddy.iter_mut().zip(k.a_max()) {
                *a = a.clamp(-m, m);
            }
        }
        let n = self.n;
        StepOutput {
            t: self.t,
            s: self.s,
            y: &self.y[..n],
            dy: &self.dy[..n],
            ddy: &self.ddy[..n],
        }
    }

    /// Returns the reference at the current time, then advances the state by `dt` [s].
    ///
    /// Non-allocating. A non-finite or non-positive `dt` does not advance the state.
    pub fn step<C: Coupling + ?Sized>(&mut self, dt: f64, coupling: &mut C) -> StepOutput<'_> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above)
                unsafe { self.step_state_avx2(dt, coupling) };
                return self.step_output(dt);
            }
        }
        self.step_state(dt, coupling);
        self.step_output(dt)
    }

    /// [`Self::step_state`] compiled for AVX2 (no FMA: the same bits), the vector forms of
    /// [`lanes`] inlined into it.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn step_state_avx2<C: Coupling + ?Sized>(&mut self, dt: f64, coupling: &mut C) {
        // SAFETY: the CPU supports AVX2 (this function's contract)
        unsafe { self.step_state_with::<true, C>(dt, coupling) }
    }

    /// What [`Self::step`] returns after its state update.
    #[inline(always)]
    fn step_output(&self, dt: f64) -> StepOutput<'_> {
        StepOutput {
            t: self.t - if dt.is_finite() && dt > 0.0 { dt } else { 0.0 },
            s: self.s,
            y: &self.y[..self.n],
            dy: &self.dy[..self.n],
            ddy: &self.ddy[..self.n],
        }
    }

    /// [`Self::step`]'s evaluation and advance.
    #[inline(always)]
    fn step_state<C: Coupling + ?Sized>(&mut self, dt: f64, coupling: &mut C) {
        // SAFETY: without AVX2 nothing assumes the CPU has it
        unsafe { self.step_state_with::<false, C>(dt, coupling) }
    }

    /// [`Self::step_state`]; `AVX2` as in [`Self::joint_state_with`].
    ///
    /// # Safety
    /// With `AVX2`, the CPU must support AVX2 (it runs the vector forms without checking).
    #[inline(always)]
    unsafe fn step_state_with<const AVX2: bool, C: Coupling + ?Sized>(
        &mut self,
        dt: f64,
        coupling: &mut C,
    ) {
        // SAFETY (both calls): this function's contract
        unsafe { self.evaluate_state_with::<AVX2, C>(coupling) };
        if self.fused_step(dt) {
            unsafe { self.accelerate_and_advance_with::<AVX2>(dt, None) };
        } else {
            self.accelerations();
            if dt.is_finite() && dt > 0.0 {
                if self.kin.is_some() {
                    self.advance_limited(dt);
                } else {
                    self.advance(dt);
                }
            }
        }
    }

    #[inline]
    fn advance(&mut self, dt: f64) {
        let n = if self.limits.is_some() {
            self.np
        } else {
            self.n
        };
        let k = dt / self.tau;
        let (acc, z, x) = (&self.acc[..n], &mut self.z[..n], &mut self.x[..n]);
        if self.limits.is_some() {
            lanes::advance(k, DXI_MAX * self.tau, XI_MAX, acc, z, x);
        } else {
            for i in 0..n {
                (z[i], x[i]) = euler_step(k, acc[i], z[i], x[i]);
            }
        }
        self.advance_clocks(dt, k);
    }

    /// The rest of [`Self::advance`] after the state: goal and phase systems, time, the table's
    /// step (`k = dt / tau`).
    #[inline(always)]
    fn advance_clocks(&mut self, dt: f64, k: f64) {
        self.update_decay(dt, k);
        let eg = self.decay.1;
        for i in 0..self.n {
            self.g[i] = self.g0[i] + (self.g[i] - self.g0[i]) * eg;
        }
        self.advance_phase(dt);
    }

    /// The goal and phase systems' factors for a step of `dt` (`k = dt / tau`), kept from the
    /// last step when `dt` is the same.
    #[inline(always)]
    fn update_decay(&mut self, dt: f64, k: f64) {
        if dt != self.decay.0 {
            self.decay = (dt, (-self.alpha_g * k).exp(), (-self.alpha_s * k).exp());
        }
    }

    /// The rest of [`Self::advance_clocks`] after the goal system: phase, time, the table's step.
    #[inline(always)]
    fn advance_phase(&mut self, dt: f64) {
        self.s *= self.decay.2;
        self.t += dt;
        if let Some(tab) = &self.table {
            if dt == tab.dt() {
                self.step_k += 1;
            } else {
                // off the grid from here on
                self.table = None;
            }
        }
    }

    /// [`Self::advance`] with the velocity and acceleration limits (crate::feasible): the step is
    /// kept per DoF when it already satisfies them, else the DoF's next velocity is projected onto
    /// the admissible interval, its position integrated with it and the state mapped back.
    fn advance_limited(&mut self, dt: f64) {
        let (Some(k), Some(l)) = (self.kin.take(), self.limits.take()) else {
            self.advance(dt);
            return;
        };
        // the reported state of this step: y, dy, ddy (evaluate ran)
        self.advance(dt);
        let mut limited = false;
        let z_max = DXI_MAX * self.tau;
        // tanh of every advanced state at once (the next evaluation's, where the step stands)
        bounded::tanh_capped_batch(&self.x, &mut self.th);
        for i in 0..self.n {
            let (o, d) = (l.centre(i), l.half_range(i));
            let (lo_lim, hi_lim) = (l.lower()[i], l.upper()[i]);
            let (y, v, a) = (self.y[i], self.dy[i], self.ddy[i]);
            let t1 = self.th[i];
            let y1 = (d * t1 + o).clamp(lo_lim, hi_lim);
            let v1 = d * (1.0 - t1 * t1) * self.z[i] * self.inv_tau;
            let (vm, am) = (k.v_max()[i], k.a_max()[i]);
            let band = k.braking_band(lo_lim, hi_lim);
            if feasible::step_is_feasible((y, v, a), (y1, v1), band, vm, am, dt) {
                continue;
            }
            limited = true;
            let (lo, hi) = feasible::admissible_velocity(y, v, band, vm, am, dt);
            let wanted = v + dt * a.clamp(-am, am);
            let v_new = if lo <= hi {
                wanted.clamp(lo, hi)
            } else {
                // rounding emptied the interval: decelerate towards rest
                v - v.signum() * v.abs().min(am * dt * 0.999_999)
            };
            let y_new = y + dt * v_new;
            let x_new = bounded::atanh_capped((y_new - o) / d);
            let t = bounded::tanh_capped(x_new);
            let j = (d * (1.0 - t * t)).max(bounded::jacobian_floor(d));
            self.x[i] = x_new;
            self.th[i] = t;
            self.z[i] = (self.tau * v_new / j).clamp(-z_max, z_max);
            self.ddy[i] = (v_new - v) / dt;
        }
        self.th_current = true;
        self.activity.steps += 1;
        if limited {
            self.activity.limited_steps += 1;
        }
        self.kin = Some(k);
        self.limits = Some(l);
    }

    /// Checks that a dt is usable; names the field otherwise.
    pub fn check_dt(dt: f64) -> Result<()> {
        if dt.is_finite() && dt > 0.0 {
            Ok(())
        } else {
            Err(CdmpError::InvalidParameter {
                field: "dt".into(),
                value: dt,
                reason: "must be finite and > 0".into(),
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_sums_give_the_bits_of_the_sequential_sums() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut r = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for case in 0..400 {
            let m = 1 + (r() * 37.0) as usize;
            let (mut args, mut rows) = (Vec::new(), Vec::new());
            for _ in 0..m {
                if r() < 0.2 {
                    rows.push((0, 3, None));
                    continue;
                }
                let lo = (r() * 20.0) as usize;
                let len = (r() * 15.0) as usize;
                rows.push((lo, lo + len, Some(args.len())));
                // exponentials of all magnitudes, underflowed ones (0) and subnormals among them
                args.extend((0..len).map(|_| (-800.0 * r() * r()).exp()));
            }
            let mut sums = vec![f64::NAN; m];
            window_sums(&args, &rows, &mut sums);
            for (k, &(lo, hi, off)) in rows.iter().enumerate() {
                let mut want = 0.0;
                if let Some(off) = off {
                    let mut win = args[off..off + hi - lo].to_vec();
                    for v in &win {
                        want += *v;
                    }
                    // and normalize_window divides by that sum
                    let mut scaled = win.clone();
                    Basis::scale_window(&mut scaled, sums[k]);
                    Basis::normalize_window(&mut win);
                    assert!(win
                        .iter()
                        .zip(&scaled)
                        .all(|(a, b)| a.to_bits() == b.to_bits()));
                }
                assert_eq!(sums[k].to_bits(), want.to_bits(), "case {case} row {k}");
            }
        }
    }

    #[test]
    fn extend_short_appends_like_extend_from_slice() {
        for n in 0..=21 {
            for before in [0usize, 1, 5] {
                let src: Vec<f64> = (0..n).map(|i| i as f64 * 1.5 - 3.0).collect();
                let mut a: Vec<f64> = (0..before).map(|i| -(i as f64)).collect();
                let mut b = a.clone();
                // no capacity reserved: extend_short reserves itself
                a.shrink_to_fit();
                extend_short(&mut a, &src);
                b.extend_from_slice(&src);
                assert_eq!(a, b, "n={n} before={before}");
            }
        }
    }

    #[test]
    fn forcing_dots_give_the_bits_of_the_scalar_dot_product_for_any_size() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut r = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for n in 1..=19 {
            for nb in [1usize, 2, 5, 13, 50] {
                let w: Vec<f64> = (0..n * nb).map(|_| r() * 1e3).collect();
                let mut wt = Vec::new();
                transpose_weights(&w, n, nb, &mut wt);
                for lo in 0..nb {
                    for hi in lo + 1..=nb {
                        let phi: Vec<f64> = (lo..hi).map(|_| r()).collect();
                        let (mut a, mut b) = (vec![f64::NAN; n], vec![f64::NAN; n]);
                        forcing_dots(&phi, &wt, nb, lo, &mut a);
                        forcing_dots_generic(&phi, &wt, nb, lo, &mut b);
                        for i in 0..n {
                            let want = dot(&phi, &w[i * nb + lo..i * nb + hi]);
                            assert_eq!(a[i].to_bits(), want.to_bits(), "n={n} nb={nb} {lo}..{hi}");
                            assert_eq!(b[i].to_bits(), want.to_bits(), "n={n} nb={nb} {lo}..{hi}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn weights_written_between_steps_are_used_by_the_next_step() {
        let cfg = DmpConfig::with_basis(8);
        let basis = Basis::new(8, cfg.alpha_s, cfg.width_factor);
        let scaling = vec![DofScaling::Fixed; 3];
        let mk = |w: Vec<f64>| {
            let (b, sc) = (basis.clone(), scaling.clone());
            Integrator::new(&cfg, b, w, sc, None, vec![0.0; 3], vec![1.0; 3], 1.0)
        };
        let mut a = mk(vec![0.0; 24]);
        let mut b = mk(vec![0.0; 24]);
        let mut c = mk(vec![0.0; 24]);
        let w2: Vec<f64> = (0..24).map(|k| (k as f64 - 11.0) * 37.0).collect();
        for k in 0..300 {
            if k == 100 || (150..170).contains(&k) || k % 7 == 0 {
                // one through weights_mut (the row-major path on the next step, then the
                // transposition again), one with the new weights' transposition at once
                let w: Vec<f64> = w2
                    .iter()
                    .map(|v| v * (1.0 + 0.01 * (k % 5) as f64))
                    .collect();
                a.weights_mut().copy_from_slice(&w);
                b.weights = w.clone();
                transpose_weights(&w, 3, 8, &mut b.weights_t);
            }
            let ya = a.step(1e-3, &mut crate::coupling::NoCoupling).y.to_vec();
            let yb = b.step(1e-3, &mut crate::coupling::NoCoupling).y.to_vec();
            assert_eq!(ya, yb, "step {k}");
            c.step(1e-3, &mut crate::coupling::NoCoupling);
        }
        // and the new weights did act
        let d = a.dmp_state().0.iter().zip(c.dmp_state().0);
        assert!(d.map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) > 1e-3);
    }

    /// The padding DoFs (`n..np`) of every per-DoF array are +0 and stay +0 through steps of
    /// every kind (fused, kinematic limits, weight writes, couplings that are huge, infinite or
    /// NaN, a non-finite dt) and rollouts, and no output shows them.
    #[test]
    fn padding_dofs_stay_zero_and_never_show() {
        use crate::coupling::{ConstantCoupling, NoCoupling};
        let cfg = DmpConfig::with_basis(9);
        for n in 1..=9usize {
            for (bounded, kin) in [(false, false), (true, false), (true, true)] {
                let basis = Basis::new(9, cfg.alpha_s, cfg.width_factor);
                let w: Vec<f64> = (0..9 * n)
                    .map(|k| ((k * 37) % 23) as f64 * 400.0 - 4e3)
                    .collect();
                let limits = bounded
                    .then(|| Limits::new(vec![-1.0 - 0.1 * n as f64; n], vec![1.3; n]).unwrap());
                let scaling = (0..n)
                    .map(|i| match i % 2 {
                        0 => DofScaling::Fixed,
                        _ => DofScaling::Amplitude { amplitude: 0.7 },
                    })
                    .collect();
                let x0: Vec<f64> = (0..n).map(|i| 0.3 - 0.1 * i as f64).collect();
                let g: Vec<f64> = (0..n).map(|i| -0.2 + 0.15 * i as f64).collect();
                let mut it = Integrator::new(&cfg, basis, w, scaling, limits, x0, g, 0.8);
                if kin {
                    let k = KinematicLimits::new(vec![0.5; n], vec![4.0; n]).unwrap();
                    it.set_kinematic_limits(Some(k)).unwrap();
                }
                let np = it.np;
                assert_eq!(np % 4, 0);
                let pads = |it: &Integrator| {
                    let mut all = vec![&it.x, &it.z, &it.g, &it.g0, &it.x0, &it.acc, &it.cpl];
                    all.extend([&it.th, &it.y, &it.dy, &it.ddy, &it.k_fixed, &it.k_inv_amp]);
                    if bounded {
                        all.extend([&it.centre, &it.half, &it.lower, &it.upper, &it.jac]);
                    }
                    for (a, v) in all.iter().enumerate() {
                        assert_eq!(v.len(), np, "array {a}, n = {n}");
                        for (q, p) in v[n..].iter().enumerate() {
                            assert_eq!(p.to_bits(), 0, "array {a}, padding DoF {q} of n = {n}");
                        }
                    }
                };
                let hostile = [1e300, f64::INFINITY, f64::NAN, -1e4, 0.0];
                for k in 0..400 {
                    if k % 53 == 5 {
                        for v in it.weights_mut() {
                            *v *= -1.5;
                        }
                    }
                    let dt = if k % 97 == 41 { f64::NAN } else { 1e-3 };
                    let out = if k % 3 == 0 {
                        it.step(dt, &mut NoCoupling)
                    } else {
                        let c = (0..n).map(|i| hostile[(i + k) % hostile.len()]).collect();
                        it.step(dt, &mut ConstantCoupling::new(c))
                    };
                    assert!(out.y.len() == n && out.dy.len() == n && out.ddy.len() == n);
                    if k % 50 == 0 {
                        pads(&it);
                    }
                }
                pads(&it);
                let (x, z, gs) = it.dmp_state();
                assert!(x.len() == n && z.len() == n && gs.len() == n);
                it.set_goal(&vec![0.1; n]).unwrap();
                pads(&it);
                let mut tr = Trajectory::default();
                it.run_grid(
                    1e-3,
                    300,
                    1,
                    1e-3,
                    &mut ConstantCoupling::new(vec![1e5; n]),
                    &mut tr,
                );
                assert_eq!(tr.positions.len(), 301 * n);
            }
        }
    }
}
