//! One step of the integrator: the activations, the forcing terms, the joint state and the
//! coupling at the current state, the accelerations, and the advance of the state, the goal and
//! the phase (with the velocity and acceleration limits of [`crate::feasible`] when set). Every
//! method is inlined into the kernels that [`crate::simd::dispatch`] compiles.

use super::Integrator;
use crate::bounded::{self, DDXI_MAX, DXI_MAX, XI_MAX};
use crate::coupling::{Coupling, CouplingInput};
use crate::feasible;
use crate::simd::{forcing, lanes};

/// A plain DMP's DMP-space acceleration `tau dz = a_z (b_z (g - x) - z) + f + tau^2 c`, a
/// non-finite coupling `c` taken as 0 and a non-finite result as 0.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn dmp_acceleration(
    az: f64,
    bz: f64,
    tau2: f64,
    g: f64,
    x: f64,
    z: f64,
    f: f64,
    c: f64,
) -> f64 {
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
pub(super) fn euler_step(k: f64, a: f64, z: f64, x: f64) -> (f64, f64) {
    let zi = z + k * a;
    (zi, x + k * zi)
}

impl Integrator {
    /// The normalised activations at the current phase into `phi`; returns the window.
    #[inline(always)]
    pub(super) fn activations(&mut self) -> (usize, usize) {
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

    /// Evaluates accelerations at the current state into `acc` (DMP space) and the joint-space
    /// outputs. For a CDMP `tanh(xi)` is computed once per DoF and reused (Eq. 27-29 and the
    /// inverse Jacobian of the coupling term). The forcing terms come first: they depend on the
    /// phase only, so their long chain (exponentials, normalisation, dot products) starts at once
    /// and the state's (`tanh`, Jacobian) runs beside it.
    #[inline(always)]
    pub(super) fn evaluate<C: Coupling + ?Sized>(&mut self, coupling: &mut C) {
        self.evaluate_state(coupling);
        self.accelerations();
    }

    /// [`Self::evaluate`] up to the accelerations: the forcing terms into `acc`, the joint state,
    /// the coupling.
    #[inline(always)]
    pub(super) fn evaluate_state<C: Coupling + ?Sized>(&mut self, coupling: &mut C) {
        let (lo, hi) = self.activations();
        self.forcing(lo, hi);
        self.joint_state();
        self.couple(coupling);
    }

    /// Whether a step of `dt` can take [`Self::accelerate_and_advance`]: a CDMP without
    /// velocity and acceleration limits, a usable `dt`.
    #[inline(always)]
    pub(super) fn fused_step(&self, dt: f64) -> bool {
        self.limits.is_some() && self.kin.is_none() && dt.is_finite() && dt > 0.0
    }

    /// The scalars of a CDMP's accelerations (`tau^2`, `1 / tau`, `1 / tau^2`, the cap on `a`).
    #[inline(always)]
    pub(super) fn accel_consts(&self) -> lanes::AccelConsts {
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
    /// when given, else in the integrator's own.
    #[inline(always)]
    pub(super) fn accelerate_and_advance(&mut self, dt: f64, acc: Option<&mut [f64]>) {
        let n = self.np;
        let k = dt / self.tau;
        let consts = self.accel_consts();
        let caps = self.caps(k);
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
        let ddy = &mut self.ddy[..n];
        let (z, x) = (&mut self.z[..n], &mut self.x[..n]);
        lanes::accelerate_and_advance(&i, consts, caps, acc, ddy, z, x);
        self.advance_clocks(dt, k);
    }

    /// The caps of a CDMP's step by `k = dt / tau`.
    #[inline(always)]
    pub(super) fn caps(&self, k: f64) -> lanes::Caps {
        lanes::Caps {
            k,
            z_max: DXI_MAX * self.tau,
            xi_max: XI_MAX,
        }
    }

    /// [`Self::accelerations`] then [`Self::advance`] of a plain DMP in one pass over the DoFs,
    /// the forcing terms read from `f` (the same values; `acc` is left as it was).
    #[inline(always)]
    pub(super) fn dmp_accelerate_and_advance(&mut self, f: &[f64], dt: f64) {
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
    #[inline(always)]
    pub(super) fn joint_state(&mut self) {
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
    pub(super) fn couple<C: Coupling + ?Sized>(&mut self, coupling: &mut C) {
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
    pub(super) fn refresh_transposed_weights(&mut self) {
        if !self.weights_t_valid || self.weights_written {
            forcing::transpose_weights(&self.weights, self.n, self.n_basis, &mut self.weights_t);
            self.weights_t_valid = true;
            self.weights_written = false;
        }
    }

    /// The forcing terms `s k (phi . w)` of the current phase (activations in `phi[lo..hi]`),
    /// into `acc`.
    #[inline(always)]
    pub(super) fn forcing(&mut self, lo: usize, hi: usize) {
        let (n, nb) = (self.n, self.n_basis);
        if self.weights_written {
            // written since the last step (maybe at every step): the row-major weights
            let (phi, w) = (&self.phi[lo..hi], &self.weights[..n * nb]);
            for (i, f) in self.acc[..n].iter_mut().enumerate() {
                *f = forcing::dot(phi, &w[i * nb + lo..i * nb + hi]);
            }
            self.weights_written = false;
            self.weights_t_valid = false;
        } else {
            self.refresh_transposed_weights();
            // a CDMP's padding DoFs too (zero weights): whole vectors for the lanes, written as
            // vectors
            let m = if self.limits.is_some() { self.np } else { n };
            forcing::forcing_dots(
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
    pub(super) fn accelerations(&mut self) {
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

    /// [`Self::step`]'s evaluation and advance.
    #[inline(always)]
    pub(super) fn step_state<C: Coupling + ?Sized>(&mut self, dt: f64, coupling: &mut C) {
        self.evaluate_state(coupling);
        if self.fused_step(dt) {
            self.accelerate_and_advance(dt, None);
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
    pub(super) fn advance(&mut self, dt: f64) {
        let n = if self.limits.is_some() {
            self.np
        } else {
            self.n
        };
        let k = dt / self.tau;
        let caps = self.caps(k);
        let (acc, z, x) = (&self.acc[..n], &mut self.z[..n], &mut self.x[..n]);
        if self.limits.is_some() {
            lanes::advance(caps, acc, z, x);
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
    pub(super) fn advance_clocks(&mut self, dt: f64, k: f64) {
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
    pub(super) fn update_decay(&mut self, dt: f64, k: f64) {
        if dt != self.decay.0 {
            self.decay = (dt, (-self.alpha_g * k).exp(), (-self.alpha_s * k).exp());
        }
    }

    /// The rest of [`Self::advance_clocks`] after the goal system: phase, time, the table's step.
    #[inline(always)]
    pub(super) fn advance_phase(&mut self, dt: f64) {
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

    /// Sets DoF `i` to the joint position `y` and velocity `v` (limits' centre and half range
    /// `(o, d)`), mapped to exogenous space: `xi = atanh((y - o) / d)`, `dxi` from `v` through the
    /// (floored) Jacobian, capped at `z_max`.
    #[inline(always)]
    fn set_joint_state(&mut self, i: usize, y: f64, v: f64, (o, d): (f64, f64), z_max: f64) {
        let x = bounded::atanh_capped((y - o) / d);
        let t = bounded::tanh_capped(x);
        let j = (d * (1.0 - t * t)).max(bounded::jacobian_floor(d));
        self.x[i] = x;
        self.th[i] = t;
        self.z[i] = (self.tau * v / j).clamp(-z_max, z_max);
    }

    /// [`Self::advance`] with the velocity and acceleration limits (crate::feasible): the step is
    /// kept per DoF when it already satisfies them, else the DoF's next velocity is projected onto
    /// the admissible interval, its position integrated with it and the state mapped back.
    pub(super) fn advance_limited(&mut self, dt: f64) {
        let (Some(k), Some(l)) = (self.kin.take(), self.limits.take()) else {
            self.advance(dt);
            return;
        };
        // the reported state of this step: y, dy, ddy (evaluate ran)
        self.advance(dt);
        let mut limited = false;
        let z_max = DXI_MAX * self.tau;
        // tanh of every advanced state at once (the next evaluation's, where the step stands)
        crate::simd::math::tanh_slice(&self.x, &mut self.th, XI_MAX);
        for i in 0..self.n {
            let (o, d) = (l.centre(i), l.half_range(i));
            let (lo_lim, hi_lim) = (l.lower()[i], l.upper()[i]);
            let (y, v, a) = (self.y[i], self.dy[i], self.ddy[i]);
            let t1 = self.th[i];
            let y1 = (d * t1 + o).clamp(lo_lim, hi_lim);
            let v1 = d * (1.0 - t1 * t1) * self.z[i] * self.inv_tau;
            let (vm, am) = (k.v_max()[i], k.a_max()[i]);
            let band = k.braking_band(lo_lim, hi_lim);
            // the step in joint space, y' = y + dt v' (crate::feasible): in exogenous space the
            // position would run ahead of y + dt v' by dt^2 d tanh(xi) (1 - tanh^2(xi)) dxi^2,
            // which a controller interpolating (y, v) samples turns into accelerations beyond
            // a_max (three times that term at every sample, measured in preempt.sh)
            // (deep in the tanh's saturation, |tanh| > 0.999, the exogenous step is kept: there a
            // rounding of y is a large change of xi, and the speed is small)
            let conditioned = 1.0 - t1 * t1 > 2e-3;
            let y_js = if conditioned { y + dt * v1 } else { y1 };
            if feasible::step_is_feasible((y, v, a), (y_js, v1), band, vm, am, dt) {
                if y_js != y1 {
                    self.set_joint_state(i, y_js, v1, (o, d), z_max);
                }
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
            self.set_joint_state(i, y + dt * v_new, v_new, (o, d), z_max);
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
}
