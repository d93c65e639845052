//! The block rollout of a whole grid ([`Integrator::run_grid`]): the forcing terms of a block of
//! evaluations first, then the state one step at a time.

use super::Integrator;
use crate::coupling::Coupling;
use crate::dmp::{Basis, Trajectory};
use crate::simd::{self, forcing};

/// Evaluations per block of [`Integrator::run_grid`] (the forcing terms of a block are
/// computed together; about 55 kB of scratch for 7 DoFs and 50 basis functions).
pub(crate) const GRID_BLOCK: usize = 256;

impl Integrator {
    /// Runs a whole rollout on a fixed step: `steps * substeps` steps of `h`, then one more
    /// evaluation (as [`Self::current`]), pushing every `substeps`-th reference into `tr` at
    /// `sample_dt` apart. The same references, bit for bit, as those calls one at a time
    /// (`Primitive::run_substeps` made them so before), computed in two passes per block of
    /// [`GRID_BLOCK`] evaluations: first the forcing terms of the whole block (the phase and
    /// goal systems do not depend on the state, so their activations, exponentials and dot
    /// products are independent of each other and pipeline), then the state one step at a
    /// time. Consumes the integrator (its activations are not kept).
    ///
    /// Compiled for the CPU's instruction set by [`simd::dispatch`] (the loops over DoFs and
    /// kernels then take four values at a time with AVX2): the same bits either way.
    pub(crate) fn run_grid<C: Coupling + ?Sized>(
        self,
        h: f64,
        steps: usize,
        substeps: usize,
        sample_dt: f64,
        coupling: &mut C,
        tr: &mut Trajectory,
    ) {
        simd::dispatch(Grid {
            it: self,
            h,
            steps,
            substeps,
            sample_dt,
            coupling,
            tr,
        })
    }

    /// [`Self::run_grid`]'s body (inlined into the kernel [`Grid`]).
    #[inline(always)]
    fn run_grid_body<C: Coupling + ?Sized>(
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
            simd::math::exp_slice(&mut args);
            forcing::window_sums(&args, &rows, &mut sums[..m]);
            self.refresh_transposed_weights();
            let nb = self.n_basis;
            for (r, &(lo, hi, off)) in rows.iter().enumerate() {
                let f = &mut forcing[r * np..(r + 1) * np];
                let sc = Some(&scale[r * np..(r + 1) * np]);
                match off {
                    Some(off) => {
                        let win = &mut args[off..off + hi - lo];
                        Basis::scale_window(win, sums[r]);
                        forcing::forcing_dots_scaled(win, &self.weights_t, nb, lo, sc, f);
                    }
                    None => {
                        let t = self.table.as_ref().expect("rows from the table have one");
                        let (_, _, v) = t.row(self.step_k + r);
                        forcing::forcing_dots_scaled(v, &self.weights_t, nb, lo, sc, f);
                    }
                }
            }
            // pass 2: the state
            for r in 0..m {
                let e = e0 + r;
                let f = &mut forcing[r * np..(r + 1) * np];
                self.joint_state();
                self.couple(coupling);
                if e < total && self.limits.is_none() {
                    self.dmp_accelerate_and_advance(f, h);
                } else if e < total && self.fused_step(h) {
                    // the forcing terms become the accelerations in place
                    self.accelerate_and_advance(h, Some(f));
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
                    simd::extend_short(&mut tr.positions, &self.y[..n]);
                    simd::extend_short(&mut tr.velocities, &self.dy[..n]);
                    simd::extend_short(&mut tr.accelerations, &self.ddy[..n]);
                }
            }
            self.window = window;
            e0 += m;
        }
        tr.bound_activity = self.activity;
    }
}

/// [`Integrator::run_grid`] as a kernel of [`simd::dispatch`].
struct Grid<'a, C: ?Sized> {
    it: Integrator,
    h: f64,
    steps: usize,
    substeps: usize,
    sample_dt: f64,
    coupling: &'a mut C,
    tr: &'a mut Trajectory,
}

impl<C: Coupling + ?Sized> simd::Kernel for Grid<'_, C> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let Grid {
            it,
            h,
            steps,
            substeps,
            sample_dt,
            coupling,
            tr,
        } = self;
        it.run_grid_body(h, steps, substeps, sample_dt, coupling, tr)
    }
}
