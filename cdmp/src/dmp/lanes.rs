//! The bounded (CDMP) per-DoF arithmetic of [`super::Integrator`], four DoFs at a time with AVX2.
//!
//! Each function is the integrator's scalar loop, lane for lane: the same operations in the same
//! order without fused multiply-adds, comparisons and blends in place of branches (the same
//! results; a NaN for a NaN, whose payload may differ and which the integrator maps to 0), so a
//! CDMP's references do not depend on the CPU. The slices are the integrator's padded per-DoF
//! arrays (a multiple of four long; the padding lanes hold zeros and stay zeros, see
//! `Integrator::np`): vectors cover DoFs `0..4, 4..8, ...`, every load of a value reads exactly
//! what one store wrote, so it is forwarded from that store (a vector that overlaps two earlier
//! ones is not, and waits for both to reach the cache). Used on CPUs with AVX2 for lengths that are a nonzero
//! multiple of four; the scalar forms (`scalar`, the reference the tests compare with) serve the
//! rest.
//!
//! Why: the scalar loops and the `tanh` batch in between them made a CDMP step cost 1.4-1.5x a DMP
//! step; the `tanh` results now stay in registers (a masked store does not forward to the loads
//! that read it) and the Eq. 28/29 arithmetic takes two instructions per operation for 7 DoFs.

/// Inputs of [`joint_state`] (slices of length `n`).
pub(crate) struct JointStateIn<'a> {
    pub x: &'a [f64],
    pub z: &'a [f64],
    pub centre: &'a [f64],
    pub half: &'a [f64],
    pub lower: &'a [f64],
    pub upper: &'a [f64],
}

/// Outputs of [`joint_state`] (slices of length `n`).
pub(crate) struct JointStateOut<'a> {
    pub th: &'a mut [f64],
    pub jac: &'a mut [f64],
    pub y: &'a mut [f64],
    pub dy: &'a mut [f64],
}

/// The inputs of [`accelerations`] and [`accelerate_and_advance`] besides the state `x`, `z`
/// (slices of length `n`).
pub(crate) struct AccelIn<'a> {
    pub g: &'a [f64],
    pub cpl: &'a [f64],
    pub half: &'a [f64],
    pub th: &'a [f64],
    pub jac: &'a [f64],
}

/// The scalars of [`accelerations`] and [`accelerate_and_advance`] (kept out of the input structs,
/// whose fields the callee might read with one wide load from the caller's narrow stores, which
/// stalls store forwarding).
#[derive(Clone, Copy)]
pub(crate) struct AccelConsts {
    pub alpha_z: f64,
    pub beta_z: f64,
    pub tau2: f64,
    pub inv_tau: f64,
    pub inv_tau2: f64,
    pub a_max: f64,
}

/// True when a length fits the AVX2 forms: a nonzero multiple of four.
#[inline(always)]
fn whole_vectors(n: usize) -> bool {
    n >= 4 && n % 4 == 0
}

/// True when the AVX2 forms apply: slices of [`whole_vectors`] on a CPU with AVX2.
#[inline(always)]
fn avx2_for(n: usize) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        whole_vectors(n) && std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = n;
        false
    }
}

/// `th = tanh(x)` (unless `th_current`: `th` holds it already and is only read),
/// `jac = d (1 - th^2)`, `y = clamp(d th + o)`, `dy = jac (z / tau)`.
#[inline(always)]
pub(crate) fn joint_state(
    i: &JointStateIn<'_>,
    inv_tau: f64,
    th_current: bool,
    o: &mut JointStateOut<'_>,
) {
    #[cfg(target_arch = "x86_64")]
    if avx2_for(i.x.len()) {
        // SAFETY: the CPU has AVX2 and whole vectors (checked just above); lengths are asserted
        // inside
        unsafe { avx2::joint_state(i, inv_tau, th_current, o) };
        return;
    }
    scalar::joint_state(i, inv_tau, th_current, o);
}

/// The DMP-space accelerations into `acc` (holding the forcing terms on entry) and Eq. 29's
/// joint accelerations into `ddy`.
#[inline(always)]
pub(crate) fn accelerations(
    i: &AccelIn<'_>,
    x: &[f64],
    z: &[f64],
    k: AccelConsts,
    acc: &mut [f64],
    ddy: &mut [f64],
) {
    #[cfg(target_arch = "x86_64")]
    if avx2_for(acc.len()) {
        // SAFETY: as in joint_state
        unsafe { avx2::accelerations(i, x, z, &k, acc, ddy) };
        return;
    }
    scalar::accelerations(i, x, z, k, acc, ddy);
}

/// [`accelerations`] then [`advance`] by `k = dt / tau`, in one pass over the DoFs (the step
/// of a CDMP without velocity and acceleration limits).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn accelerate_and_advance(
    i: &AccelIn<'_>,
    c: AccelConsts,
    k: f64,
    z_max: f64,
    xi_max: f64,
    acc: &mut [f64],
    ddy: &mut [f64],
    z: &mut [f64],
    x: &mut [f64],
) {
    #[cfg(target_arch = "x86_64")]
    if avx2_for(acc.len()) {
        // SAFETY: as in joint_state
        unsafe { avx2::accelerate_and_advance(i, &c, k, z_max, xi_max, acc, ddy, z, x) };
        return;
    }
    scalar::accelerations(i, x, z, c, acc, ddy);
    scalar::advance(k, z_max, xi_max, acc, z, x);
}

/// [`joint_state`] for a caller compiled for AVX2: the vector form inlined into it.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) unsafe fn joint_state_avx2(
    i: &JointStateIn<'_>,
    inv_tau: f64,
    th_current: bool,
    o: &mut JointStateOut<'_>,
) {
    if whole_vectors(i.x.len()) {
        // SAFETY: the CPU has AVX2 (the caller's contract), whole vectors; lengths asserted inside
        unsafe { avx2::joint_state_body(i, inv_tau, th_current, o) };
    } else {
        scalar::joint_state(i, inv_tau, th_current, o);
    }
}

/// [`accelerate_and_advance`] for a caller compiled for AVX2: the vector form inlined into it.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn accelerate_and_advance_avx2(
    i: &AccelIn<'_>,
    c: AccelConsts,
    k: f64,
    z_max: f64,
    xi_max: f64,
    acc: &mut [f64],
    ddy: &mut [f64],
    z: &mut [f64],
    x: &mut [f64],
) {
    if whole_vectors(acc.len()) {
        // SAFETY: as in joint_state_avx2
        unsafe { avx2::accelerate_and_advance_body(i, &c, k, z_max, xi_max, acc, ddy, z, x) };
    } else {
        scalar::accelerations(i, x, z, c, acc, ddy);
        scalar::advance(k, z_max, xi_max, acc, z, x);
    }
}

/// Semi-implicit Euler in exogenous space with the caps: `z += k acc` then `x += k z`, `z`
/// clamped to `+-z_max`, `x` to `+-xi_max` (the velocity then not pointing further out).
#[inline(always)]
pub(crate) fn advance(k: f64, z_max: f64, xi_max: f64, acc: &[f64], z: &mut [f64], x: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if avx2_for(acc.len()) {
        // SAFETY: as in joint_state
        unsafe { avx2::advance(k, z_max, xi_max, acc, z, x) };
        return;
    }
    scalar::advance(k, z_max, xi_max, acc, z, x);
}

/// The forcing terms' scale: `f *= s (k_fixed + (g - x0) k_inv_amp)` (the dot products in `f`
/// on entry). Written as vectors, the next step's vector loads of `f` are forwarded from these
/// stores (from a DoF's scalar stores they are not).
#[inline(always)]
pub(crate) fn scale_forcing(s: f64, g: &[f64], x0: &[f64], kf: &[f64], ka: &[f64], f: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if avx2_for(f.len()) {
        // SAFETY: as in joint_state
        unsafe { avx2::scale_forcing(s, g, x0, kf, ka, f) };
        return;
    }
    scalar::scale_forcing(s, g, x0, kf, ka, f);
}

/// [`scale_forcing`] for a caller compiled for AVX2: the vector form inlined into it.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) unsafe fn scale_forcing_avx2(
    s: f64,
    g: &[f64],
    x0: &[f64],
    kf: &[f64],
    ka: &[f64],
    f: &mut [f64],
) {
    if whole_vectors(f.len()) {
        // SAFETY: as in joint_state_avx2
        unsafe { avx2::scale_forcing_body(s, g, x0, kf, ka, f) };
    } else {
        scalar::scale_forcing(s, g, x0, kf, ka, f);
    }
}

/// The reference forms, one DoF at a time (any CPU, any `n`).
mod scalar {
    use super::{AccelConsts, AccelIn, JointStateIn, JointStateOut};
    use crate::bounded;

    #[inline(always)]
    pub(super) fn scale_forcing(
        s: f64,
        g: &[f64],
        x0: &[f64],
        kf: &[f64],
        ka: &[f64],
        f: &mut [f64],
    ) {
        let n = f.len();
        let (g, x0, kf, ka) = (&g[..n], &x0[..n], &kf[..n], &ka[..n]);
        for (i, v) in f.iter_mut().enumerate() {
            *v *= s * (kf[i] + (g[i] - x0[i]) * ka[i]);
        }
    }

    #[inline(always)]
    pub(super) fn joint_state(
        i: &JointStateIn<'_>,
        inv_tau: f64,
        th_current: bool,
        o: &mut JointStateOut<'_>,
    ) {
        let n = i.x.len();
        if !th_current {
            bounded::tanh_capped_batch(i.x, o.th);
        }
        let (c, d, lower, upper, z) = (
            &i.centre[..n],
            &i.half[..n],
            &i.lower[..n],
            &i.upper[..n],
            &i.z[..n],
        );
        let (th, jac, y, dy) = (&o.th[..n], &mut o.jac[..n], &mut o.y[..n], &mut o.dy[..n]);
        for k in 0..n {
            let t = th[k];
            let j = d[k] * (1.0 - t * t);
            jac[k] = j;
            y[k] = (d[k] * t + c[k]).clamp(lower[k], upper[k]);
            dy[k] = j * (z[k] * inv_tau);
        }
    }

    #[inline(always)]
    pub(super) fn accelerations(
        i: &AccelIn<'_>,
        x: &[f64],
        z: &[f64],
        k: AccelConsts,
        acc: &mut [f64],
        ddy: &mut [f64],
    ) {
        let n = acc.len();
        let (x, z, g, cpl) = (&x[..n], &z[..n], &i.g[..n], &i.cpl[..n]);
        let (d, th, jac, ddy) = (&i.half[..n], &i.th[..n], &i.jac[..n], &mut ddy[..n]);
        let (az, bz, tau2, a_max) = (k.alpha_z, k.beta_z, k.tau2, k.a_max);
        for q in 0..n {
            let c = bounded::joint_acc_to_exogenous_with_jacobian(jac[q], d[q], cpl[q]);
            let mut a = az * (bz * (g[q] - x[q]) - z[q]) + acc[q] + tau2 * c;
            if !a.is_finite() {
                a = 0.0;
            }
            let a = a.clamp(-a_max, a_max);
            acc[q] = a;
            // Eq. 29
            let t = th[q];
            let dxi = z[q] * k.inv_tau;
            let ddxi = a * k.inv_tau2;
            ddy[q] = jac[q] * ddxi - 2.0 * d[q] * t * (1.0 - t * t) * dxi * dxi;
        }
    }

    #[inline(always)]
    pub(super) fn advance(
        k: f64,
        z_max: f64,
        xi_max: f64,
        acc: &[f64],
        z: &mut [f64],
        x: &mut [f64],
    ) {
        let n = acc.len();
        let (z, x) = (&mut z[..n], &mut x[..n]);
        for q in 0..n {
            let zu = z[q] + k * acc[q];
            let mut xi = x[q] + k * zu;
            let mut zi = zu.clamp(-z_max, z_max);
            // past the cap: x on it and z not pointing further out. Written as minpd / maxpd
            // compute `min(z, 0)` / `max(z, 0)` (0 unless z < 0 / z > 0: for -0 and NaN too), not
            // as f64::min / max, whose sign of a zero result is unspecified
            if xi > xi_max {
                xi = xi_max;
                zi = if zi < 0.0 { zi } else { 0.0 };
            } else if xi < -xi_max {
                xi = -xi_max;
                zi = if zi > 0.0 { zi } else { 0.0 };
            }
            z[q] = zi;
            x[q] = xi;
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{AccelConsts, AccelIn, JointStateIn, JointStateOut};
    use crate::fastmath::avx2::tanh4;
    use std::arch::x86_64::*;

    /// Start of every vector of `n` lanes (`n` a nonzero multiple of four, asserted):
    /// `0, 4, ..., n - 4`.
    #[inline(always)]
    fn starts(n: usize) -> std::iter::StepBy<std::ops::Range<usize>> {
        assert!(n >= 4 && n % 4 == 0, "whole vectors: {n} lanes");
        (0..n).step_by(4)
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn ld(s: &[f64], at: usize) -> __m256d {
        debug_assert!(at + 4 <= s.len());
        // SAFETY: callers keep at + 4 <= s.len()
        unsafe { _mm256_loadu_pd(s.as_ptr().add(at)) }
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn st(s: &mut [f64], at: usize, v: __m256d) {
        debug_assert!(at + 4 <= s.len());
        // SAFETY: callers keep at + 4 <= s.len()
        unsafe { _mm256_storeu_pd(s.as_mut_ptr().add(at), v) }
    }

    /// `f64::clamp(v, lo, hi)` lane by lane: `lo` where `v < lo`, then `hi` where `v > hi`
    /// (a NaN stays NaN, as with `clamp`).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn clamp(v: __m256d, lo: __m256d, hi: __m256d) -> __m256d {
        let v = _mm256_blendv_pd(v, lo, _mm256_cmp_pd::<_CMP_LT_OQ>(v, lo));
        _mm256_blendv_pd(v, hi, _mm256_cmp_pd::<_CMP_GT_OQ>(v, hi))
    }

    /// All-ones lanes where `v` is finite (`|v| < inf`; false for NaN).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn finite(v: __m256d) -> __m256d {
        let abs = _mm256_andnot_pd(_mm256_set1_pd(-0.0), v);
        _mm256_cmp_pd::<_CMP_LT_OQ>(abs, _mm256_set1_pd(f64::INFINITY))
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn scale_forcing(
        s: f64,
        g: &[f64],
        x0: &[f64],
        kf: &[f64],
        ka: &[f64],
        f: &mut [f64],
    ) {
        // SAFETY: this function is compiled for AVX2 (its callers check the CPU)
        unsafe { scale_forcing_body(s, g, x0, kf, ka, f) }
    }

    /// [`scale_forcing`]'s body, inlined into its AVX2 callers (see [`joint_state_body`]).
    ///
    /// # Safety
    /// As for [`joint_state_body`].
    #[inline(always)]
    pub(super) unsafe fn scale_forcing_body(
        s: f64,
        g: &[f64],
        x0: &[f64],
        kf: &[f64],
        ka: &[f64],
        f: &mut [f64],
    ) {
        let n = f.len();
        assert!(g.len() >= n && x0.len() >= n && kf.len() >= n && ka.len() >= n);
        let sv = _mm256_set1_pd(s);
        for at in starts(n) {
            // SAFETY: every start leaves four lanes inside the slices (asserted lengths)
            unsafe {
                let v = ld(f, at);
                let k = _mm256_add_pd(
                    ld(kf, at),
                    _mm256_mul_pd(_mm256_sub_pd(ld(g, at), ld(x0, at)), ld(ka, at)),
                );
                st(f, at, _mm256_mul_pd(v, _mm256_mul_pd(sv, k)));
            }
        }
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn joint_state(
        i: &JointStateIn<'_>,
        inv_tau: f64,
        th_current: bool,
        o: &mut JointStateOut<'_>,
    ) {
        // SAFETY: this function is compiled for AVX2 (its callers check the CPU)
        unsafe { joint_state_body(i, inv_tau, th_current, o) }
    }

    /// [`joint_state`]'s body, inlined into its AVX2 callers (a `#[target_feature]` function is
    /// only a hint to inline, which the step did not take).
    ///
    /// # Safety
    /// The CPU must support AVX2; the caller should be compiled for it (else every intrinsic is a
    /// call).
    #[inline(always)]
    pub(super) unsafe fn joint_state_body(
        i: &JointStateIn<'_>,
        inv_tau: f64,
        th_current: bool,
        o: &mut JointStateOut<'_>,
    ) {
        let n = i.x.len();
        for s in [i.z, i.centre, i.half, i.lower, i.upper] {
            assert_eq!(s.len(), n);
        }
        assert!(o.th.len() == n && o.jac.len() == n && o.y.len() == n && o.dy.len() == n);
        let one = _mm256_set1_pd(1.0);
        let inv_tau = _mm256_set1_pd(inv_tau);
        let cap = crate::bounded::XI_MAX;
        for at in starts(n) {
            // SAFETY: every start leaves four lanes inside the slices (asserted lengths)
            unsafe {
                let t = if th_current {
                    ld(o.th, at)
                } else {
                    let t = tanh4(ld(i.x, at), cap);
                    st(o.th, at, t);
                    t
                };
                let d = ld(i.half, at);
                // j = d (1 - t t); y = clamp(d t + o); dy = j (z inv_tau)
                let j = _mm256_mul_pd(d, _mm256_sub_pd(one, _mm256_mul_pd(t, t)));
                st(o.jac, at, j);
                let y = _mm256_add_pd(_mm256_mul_pd(d, t), ld(i.centre, at));
                st(o.y, at, clamp(y, ld(i.lower, at), ld(i.upper, at)));
                let dy = _mm256_mul_pd(j, _mm256_mul_pd(ld(i.z, at), inv_tau));
                st(o.dy, at, dy);
            }
        }
    }

    /// The constants of [`accel4`], broadcast once.
    struct AccelV {
        az: __m256d,
        bz: __m256d,
        tau2: __m256d,
        inv_tau: __m256d,
        inv_tau2: __m256d,
        a_hi: __m256d,
        a_lo: __m256d,
    }

    impl AccelV {
        #[inline]
        #[target_feature(enable = "avx2")]
        fn new(k: &AccelConsts) -> Self {
            Self {
                az: _mm256_set1_pd(k.alpha_z),
                bz: _mm256_set1_pd(k.beta_z),
                tau2: _mm256_set1_pd(k.tau2),
                inv_tau: _mm256_set1_pd(k.inv_tau),
                inv_tau2: _mm256_set1_pd(k.inv_tau2),
                a_hi: _mm256_set1_pd(k.a_max),
                a_lo: _mm256_set1_pd(-k.a_max),
            }
        }
    }

    /// One vector of the DMP-space acceleration and Eq. 29 (`scalar::accelerations`, lane for
    /// lane): `(a, ddy)` from the forcing term `f`, the coupling `cpl`, `d`, the Jacobian `j`,
    /// the state `x`, `z`, the goal `g` and `t = tanh(x)`.
    #[inline]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    fn accel4(
        c: &AccelV,
        f: __m256d,
        cpl: __m256d,
        d: __m256d,
        j: __m256d,
        x: __m256d,
        z: __m256d,
        g: __m256d,
        t: __m256d,
    ) -> (__m256d, __m256d) {
        let (zero, one, two) = (
            _mm256_setzero_pd(),
            _mm256_set1_pd(1.0),
            _mm256_set1_pd(2.0),
        );
        // bounded::joint_acc_to_exogenous_with_jacobian, lane by lane
        let is_zero = _mm256_cmp_pd::<_CMP_EQ_OQ>(cpl, zero);
        let cx = if _mm256_movemask_pd(is_zero) == 0b1111 {
            // uncoupled: a zero maps to itself, without the division
            cpl
        } else {
            let floor = _mm256_mul_pd(d, _mm256_set1_pd(crate::bounded::JACOBIAN_FLOOR));
            // f64::max(j, floor) is floor for a NaN j, as maxpd's second operand
            let v = _mm256_div_pd(cpl, _mm256_max_pd(j, floor));
            let v = _mm256_and_pd(v, finite(v));
            let v = _mm256_and_pd(v, finite(cpl));
            _mm256_blendv_pd(v, cpl, is_zero)
        };
        // a = a_z (b_z (g - x) - z) + f + tau^2 c; 0 if not finite; clamped
        let spring = _mm256_mul_pd(
            c.az,
            _mm256_sub_pd(_mm256_mul_pd(c.bz, _mm256_sub_pd(g, x)), z),
        );
        let a = _mm256_add_pd(_mm256_add_pd(spring, f), _mm256_mul_pd(c.tau2, cx));
        let a = _mm256_and_pd(a, finite(a));
        let a = clamp(a, c.a_lo, c.a_hi);
        // Eq. 29: jac ddxi - 2 d t (1 - t t) dxi dxi
        let dxi = _mm256_mul_pd(z, c.inv_tau);
        let ddxi = _mm256_mul_pd(a, c.inv_tau2);
        let curv = _mm256_mul_pd(
            _mm256_mul_pd(
                _mm256_mul_pd(_mm256_mul_pd(two, d), t),
                _mm256_sub_pd(one, _mm256_mul_pd(t, t)),
            ),
            dxi,
        );
        let dd = _mm256_sub_pd(_mm256_mul_pd(j, ddxi), _mm256_mul_pd(curv, dxi));
        (a, dd)
    }

    /// One vector of the capped semi-implicit Euler step (`scalar::advance`, lane for lane):
    /// the next `(z, x)` from `z0`, `x0` and the acceleration `a`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn advance4(
        k: f64,
        z_max: f64,
        xi_max: f64,
        z0: __m256d,
        x0: __m256d,
        a: __m256d,
    ) -> (__m256d, __m256d) {
        let kv = _mm256_set1_pd(k);
        let (z_hi, z_lo) = (_mm256_set1_pd(z_max), _mm256_set1_pd(-z_max));
        let (x_hi, x_lo) = (_mm256_set1_pd(xi_max), _mm256_set1_pd(-xi_max));
        let zero = _mm256_setzero_pd();
        let zu = _mm256_add_pd(z0, _mm256_mul_pd(kv, a));
        let xi = _mm256_add_pd(x0, _mm256_mul_pd(kv, zu));
        let zi = clamp(zu, z_lo, z_hi);
        // past the cap: x on it and z not pointing further out (minpd / maxpd give their
        // second operand, 0, unless z < 0 / z > 0; the scalar form says the same)
        let over = _mm256_cmp_pd::<_CMP_GT_OQ>(xi, x_hi);
        let under = _mm256_cmp_pd::<_CMP_LT_OQ>(xi, x_lo);
        let zi = _mm256_blendv_pd(zi, _mm256_min_pd(zi, zero), over);
        let zi = _mm256_blendv_pd(zi, _mm256_max_pd(zi, zero), under);
        let xi = _mm256_blendv_pd(xi, x_hi, over);
        let xi = _mm256_blendv_pd(xi, x_lo, under);
        (zi, xi)
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn accelerations(
        i: &AccelIn<'_>,
        x: &[f64],
        z: &[f64],
        k: &AccelConsts,
        acc: &mut [f64],
        ddy: &mut [f64],
    ) {
        let n = acc.len();
        for s in [x, z, i.g, i.cpl, i.half, i.th, i.jac] {
            assert_eq!(s.len(), n);
        }
        assert_eq!(ddy.len(), n);
        let c = AccelV::new(k);
        for at in starts(n) {
            // SAFETY: every start leaves four lanes inside the slices (asserted lengths)
            unsafe {
                let (a, dd) = accel4(
                    &c,
                    ld(acc, at),
                    ld(i.cpl, at),
                    ld(i.half, at),
                    ld(i.jac, at),
                    ld(x, at),
                    ld(z, at),
                    ld(i.g, at),
                    ld(i.th, at),
                );
                st(acc, at, a);
                st(ddy, at, dd);
            }
        }
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn advance(
        k: f64,
        z_max: f64,
        xi_max: f64,
        acc: &[f64],
        z: &mut [f64],
        x: &mut [f64],
    ) {
        let n = acc.len();
        assert!(z.len() == n && x.len() == n);
        for at in starts(n) {
            // SAFETY: every start leaves four lanes inside the slices (asserted lengths)
            unsafe {
                let (zi, xi) = advance4(k, z_max, xi_max, ld(z, at), ld(x, at), ld(acc, at));
                st(z, at, zi);
                st(x, at, xi);
            }
        }
    }

    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn accelerate_and_advance(
        i: &AccelIn<'_>,
        c: &AccelConsts,
        k: f64,
        z_max: f64,
        xi_max: f64,
        acc: &mut [f64],
        ddy: &mut [f64],
        z: &mut [f64],
        x: &mut [f64],
    ) {
        // SAFETY: this function is compiled for AVX2 (its callers check the CPU)
        unsafe { accelerate_and_advance_body(i, c, k, z_max, xi_max, acc, ddy, z, x) }
    }

    /// [`accelerate_and_advance`]'s body, inlined into its AVX2 callers (see
    /// [`joint_state_body`]).
    ///
    /// # Safety
    /// As for [`joint_state_body`].
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn accelerate_and_advance_body(
        i: &AccelIn<'_>,
        c: &AccelConsts,
        k: f64,
        z_max: f64,
        xi_max: f64,
        acc: &mut [f64],
        ddy: &mut [f64],
        z: &mut [f64],
        x: &mut [f64],
    ) {
        let n = acc.len();
        assert!(ddy.len() == n && z.len() == n && x.len() == n);
        for s in [i.g, i.cpl, i.half, i.th, i.jac] {
            assert_eq!(s.len(), n);
        }
        let cv = AccelV::new(c);
        for at in starts(n) {
            // SAFETY: every start leaves four lanes inside the slices (asserted lengths)
            unsafe {
                let (f, z0, x0) = (ld(acc, at), ld(z, at), ld(x, at));
                let (a, dd) = accel4(
                    &cv,
                    f,
                    ld(i.cpl, at),
                    ld(i.half, at),
                    ld(i.jac, at),
                    x0,
                    z0,
                    ld(i.g, at),
                    ld(i.th, at),
                );
                st(acc, at, a);
                st(ddy, at, dd);
                let (zi, xi) = advance4(k, z_max, xi_max, z0, x0, a);
                st(z, at, zi);
                st(x, at, xi);
            }
        }
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;

    fn xorshift(seed: &mut u64) -> u64 {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        *seed
    }

    /// A value of one of the kinds the integrator can meet, hostile ones included.
    fn value(seed: &mut u64, scale: f64) -> f64 {
        let r = xorshift(seed);
        let u = (r >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        match r % 16 {
            0 => 0.0,
            1 => -0.0,
            2 => f64::NAN,
            3 => f64::INFINITY,
            4 => f64::NEG_INFINITY,
            5 => u * 1e300,
            6 => u * 1e-300,
            7 => 15.0 + u,
            8 => -15.0 + u,
            _ => u * scale,
        }
    }

    /// The same bits, a NaN's sign and payload aside (which operand's NaN an operation passes on
    /// is the compiler's choice of operand order; the integrator maps any NaN to 0).
    fn same_bits(a: &[f64], b: &[f64], what: &str, n: usize) {
        for (k, (p, q)) in a.iter().zip(b).enumerate() {
            if p.is_nan() && q.is_nan() {
                continue;
            }
            assert_eq!(
                p.to_bits(),
                q.to_bits(),
                "{what}[{k}] of {n}: {p:e} vs {q:e}"
            );
        }
    }

    #[test]
    fn the_avx2_forms_give_the_bits_of_the_scalar_ones() {
        if !avx2_for(4) {
            return;
        }
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        for round in 0..4000 {
            // whole vectors, as the integrator pads its arrays (each lane is independent of the others)
            let n = 4 * (1 + round % 5);
            let mut v =
                |scale: f64| -> Vec<f64> { (0..n).map(|_| value(&mut seed, scale)).collect() };
            let (x, z, cpl, acc0) = (v(40.0), v(40.0), v(1e3), v(1e4));
            let g = v(40.0);
            // limits: finite, lower < upper, as Limits guarantees
            let lower: Vec<f64> = (0..n).map(|k| -1.0 - 0.1 * k as f64).collect();
            let upper: Vec<f64> = (0..n).map(|k| 0.5 + 0.2 * k as f64).collect();
            let centre: Vec<f64> = lower
                .iter()
                .zip(&upper)
                .map(|(l, u)| 0.5 * (l + u))
                .collect();
            let half: Vec<f64> = lower
                .iter()
                .zip(&upper)
                .map(|(l, u)| 0.5 * (u - l))
                .collect();
            let th_current = round % 3 == 0;
            let th0: Vec<f64> = (0..n).map(|k| ((k as f64) * 0.37 - 1.0).tanh()).collect();
            let input = JointStateIn {
                x: &x,
                z: &z,
                centre: &centre,
                half: &half,
                lower: &lower,
                upper: &upper,
            };
            let mut outs: Vec<[Vec<f64>; 4]> = Vec::new();
            for vector in [false, true] {
                let (mut th, mut jac, mut y, mut dy) =
                    (th0.clone(), vec![0.0; n], vec![0.0; n], vec![0.0; n]);
                let mut o = JointStateOut {
                    th: &mut th,
                    jac: &mut jac,
                    y: &mut y,
                    dy: &mut dy,
                };
                if vector {
                    // SAFETY: avx2_for(n) holds (checked at the top, whole vectors)
                    unsafe { avx2::joint_state(&input, 0.7, th_current, &mut o) };
                } else {
                    scalar::joint_state(&input, 0.7, th_current, &mut o);
                }
                outs.push([th, jac, y, dy]);
            }
            for (k, what) in ["th", "jac", "y", "dy"].iter().enumerate() {
                same_bits(&outs[0][k], &outs[1][k], what, n);
            }
            let [th, jac, _, _] = &outs[0];
            let ai = AccelIn {
                g: &g,
                cpl: &cpl,
                half: &half,
                th,
                jac,
            };
            let kc = AccelConsts {
                alpha_z: 25.0,
                beta_z: 6.25,
                tau2: 0.49,
                inv_tau: 1.0 / 0.7,
                inv_tau2: 1.0 / 0.49,
                a_max: 1e5,
            };
            let (mut acc_s, mut ddy_s) = (acc0.clone(), vec![0.0; n]);
            scalar::accelerations(&ai, &x, &z, kc, &mut acc_s, &mut ddy_s);
            let (mut acc_v, mut ddy_v) = (acc0.clone(), vec![0.0; n]);
            // SAFETY: as above
            unsafe { avx2::accelerations(&ai, &x, &z, &kc, &mut acc_v, &mut ddy_v) };
            same_bits(&acc_s, &acc_v, "acc", n);
            same_bits(&ddy_s, &ddy_v, "ddy", n);
            let (mut zs, mut xs) = (z.clone(), x.clone());
            scalar::advance(2e-3, 50.0, 15.0, &acc_s, &mut zs, &mut xs);
            let (mut zv, mut xv) = (z.clone(), x.clone());
            // SAFETY: as above
            unsafe { avx2::advance(2e-3, 50.0, 15.0, &acc_s, &mut zv, &mut xv) };
            same_bits(&zs, &zv, "z", n);
            same_bits(&xs, &xv, "x", n);
            // both in one pass, as a step without kinematic limits takes them
            let (mut acc_f, mut ddy_f, mut zf, mut xf) =
                (acc0.clone(), vec![0.0; n], z.clone(), x.clone());
            // SAFETY: as above
            unsafe {
                avx2::accelerate_and_advance(
                    &ai, &kc, 2e-3, 50.0, 15.0, &mut acc_f, &mut ddy_f, &mut zf, &mut xf,
                )
            };
            same_bits(&acc_s, &acc_f, "fused acc", n);
            same_bits(&ddy_s, &ddy_f, "fused ddy", n);
            same_bits(&zs, &zf, "fused z", n);
            same_bits(&xs, &xf, "fused x", n);
            // the forcing scale (kf, ka as DofScaling gives them: 1, 0 or 0, 1 / amplitude)
            let kf: Vec<f64> = (0..n).map(|k| (k % 2) as f64).collect();
            let ka: Vec<f64> = (0..n)
                .map(|k| {
                    if k % 2 == 0 {
                        1.0 / (0.3 + k as f64)
                    } else {
                        0.0
                    }
                })
                .collect();
            let s_phase = value(&mut seed, 1.0).abs();
            let (mut fs, mut fv) = (acc0.clone(), acc0.clone());
            scalar::scale_forcing(s_phase, &g, &x, &kf, &ka, &mut fs);
            // SAFETY: as above
            unsafe { avx2::scale_forcing(s_phase, &g, &x, &kf, &ka, &mut fv) };
            same_bits(&fs, &fv, "f", n);
        }
    }

    #[test]
    fn a_capped_state_stops_with_the_same_zero_velocity_in_both_forms() {
        if !avx2_for(4) {
            return;
        }
        // -0 velocities at a state past the cap (either side) become +0 in both; outward ones 0,
        // inward ones are kept
        let x = [20.0, -20.0, 20.0, -20.0, 20.0, 0.0, 0.0, 0.0];
        let z = [-0.0, -0.0, 1.0, -1.0, -3.0, 0.0, 0.0, 0.0];
        let acc = [-0.0, -0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let (mut zs, mut xs) = (z, x);
        scalar::advance(1e-3, 50.0, 15.0, &acc, &mut zs, &mut xs);
        let (mut zv, mut xv) = (z, x);
        // SAFETY: AVX2 present (checked above), whole vectors (8)
        unsafe { avx2::advance(1e-3, 50.0, 15.0, &acc, &mut zv, &mut xv) };
        same_bits(&zs, &zv, "z", 8);
        same_bits(&xs, &xv, "x", 8);
        assert_eq!(xs[..5], [15.0, -15.0, 15.0, -15.0, 15.0]);
        for (q, v) in zs[..4].iter().enumerate() {
            assert_eq!(v.to_bits(), 0.0f64.to_bits(), "z[{q}] = {v:e}");
        }
        assert_eq!(zs[4], -3.0);
    }

    #[test]
    fn fewer_than_four_dofs_take_the_scalar_forms() {
        assert!(!avx2_for(3));
        let x = [0.3, -20.0, 1.0];
        let (c, d) = ([0.0; 3], [2.0; 3]);
        let (lo, hi) = ([-2.0; 3], [2.0; 3]);
        let input = JointStateIn {
            x: &x,
            z: &[1.0; 3],
            centre: &c,
            half: &d,
            lower: &lo,
            upper: &hi,
        };
        let (mut th, mut jac, mut y, mut dy) = ([0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3]);
        joint_state(
            &input,
            1.0,
            false,
            &mut JointStateOut {
                th: &mut th,
                jac: &mut jac,
                y: &mut y,
                dy: &mut dy,
            },
        );
        for k in 0..3 {
            assert_eq!(th[k], crate::bounded::tanh_capped(x[k]));
            assert!(y[k] >= -2.0 && y[k] <= 2.0);
        }
    }
}
