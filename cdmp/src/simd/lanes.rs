//! The bounded (CDMP) per-DoF arithmetic of [`crate::dmp::Integrator`] (Eq. 27-29, the capped
//! semi-implicit Euler step, the forcing scale), one form each: a function of one DoF, applied to
//! chunks of four DoFs. Selects in place of branches and a clamp without `f64::clamp`'s
//! argument check keep a chunk straight-line code, which the AVX2 copy of
//! [`super::dispatch`] turns into vector instructions; the baseline copy computes the same
//! values. The slices are the integrator's per-DoF arrays, padded to a multiple of four with
//! zeros that stay zeros (`Integrator::np`), so a CDMP's chunks are whole; any other length
//! works too (the last DoFs one at a time).

use crate::bounded::JACOBIAN_FLOOR;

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

/// The scalars of [`accelerations`] and [`accelerate_and_advance`].
#[derive(Clone, Copy)]
pub(crate) struct AccelConsts {
    pub alpha_z: f64,
    pub beta_z: f64,
    pub tau2: f64,
    pub inv_tau: f64,
    pub inv_tau2: f64,
    pub a_max: f64,
}

/// The caps of [`advance`]: `k = dt / tau`, `|z| <= z_max`, `|x| <= xi_max`.
#[derive(Clone, Copy)]
pub(crate) struct Caps {
    pub k: f64,
    pub z_max: f64,
    pub xi_max: f64,
}

/// `v` clamped to `[lo, hi]` as `f64::clamp` computes it (`lo` where `v < lo`, then `hi` where
/// `v > hi`; a NaN stays NaN), without its check of the bounds (a branch that would split a
/// chunk's straight-line code).
#[inline(always)]
fn clamp(v: f64, lo: f64, hi: f64) -> f64 {
    let v = pick(v < lo, lo, v);
    pick(v > hi, hi, v)
}

/// `if m { a } else { b }` as bit operations: both sides are computed, no branch splits the
/// chunk's straight-line code (which the vectoriser then takes four lanes at a time).
#[inline(always)]
fn pick(m: bool, a: f64, b: f64) -> f64 {
    let m = (m as u64).wrapping_neg();
    f64::from_bits((a.to_bits() & m) | (b.to_bits() & !m))
}

/// `v.is_finite()` on the bits (no branch).
#[inline(always)]
fn finite(v: f64) -> bool {
    (v.to_bits() & 0x7fff_ffff_ffff_ffff) < 0x7ff0_0000_0000_0000
}

/// `j = d (1 - t^2)`, `y = clamp(d t + o)`, `dy = j (z / tau)` of one DoF.
#[inline(always)]
fn joint1(t: f64, d: f64, o: f64, lo: f64, hi: f64, z: f64, inv_tau: f64) -> (f64, f64, f64) {
    let j = d * (1.0 - t * t);
    (j, clamp(d * t + o, lo, hi), j * (z * inv_tau))
}

/// `bounded::joint_acc_to_exogenous_with_jacobian` as a select: `c / max(j, floor)`, 0 when
/// that or `c` is not finite, `c` itself when it is zero.
#[inline(always)]
fn exogenous1(j: f64, d: f64, c: f64) -> f64 {
    let floor = d * JACOBIAN_FLOOR;
    // f64::max(j, floor), floor for a NaN j
    let v = c / pick(j > floor, j, floor);
    let v = pick(finite(v) & finite(c), v, 0.0);
    pick(c == 0.0, c, v)
}

/// One DoF's DMP-space acceleration `a = a_z (b_z (g - x) - z) + f + tau^2 c` (0 when not
/// finite, clamped to `+-a_max`) and Eq. 29's joint acceleration, from the forcing term `f`, the
/// coupling already in exogenous space `c`, `d`, the Jacobian `j`, the state and `t = tanh(x)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn accel1(
    k: &AccelConsts,
    f: f64,
    c: f64,
    d: f64,
    j: f64,
    x: f64,
    z: f64,
    g: f64,
    t: f64,
) -> (f64, f64) {
    let a = k.alpha_z * (k.beta_z * (g - x) - z) + f + k.tau2 * c;
    let a = pick(finite(a), a, 0.0);
    let a = clamp(a, -k.a_max, k.a_max);
    // Eq. 29
    let dxi = z * k.inv_tau;
    let ddxi = a * k.inv_tau2;
    (a, j * ddxi - 2.0 * d * t * (1.0 - t * t) * dxi * dxi)
}

/// One DoF's capped semi-implicit Euler step: `z += k a` then `x += k z`, `z` clamped to
/// `+-z_max`, `x` to `+-xi_max` with the velocity then not pointing further out (`min(z, 0)` /
/// `max(z, 0)` as `minpd` / `maxpd` compute them: 0 unless `z < 0` / `z > 0`, for -0 and NaN too).
#[inline(always)]
fn advance1(c: Caps, z: f64, x: f64, a: f64) -> (f64, f64) {
    let zu = z + c.k * a;
    let xi = x + c.k * zu;
    let zi = clamp(zu, -c.z_max, c.z_max);
    let (over, under) = (xi > c.xi_max, xi < -c.xi_max);
    let zi = pick(
        over,
        pick(zi < 0.0, zi, 0.0),
        pick(under, pick(zi > 0.0, zi, 0.0), zi),
    );
    let xi = pick(over, c.xi_max, pick(under, -c.xi_max, xi));
    (zi, xi)
}

/// Four values of `s` from `at`.
#[inline(always)]
fn ld(s: &[f64], at: usize) -> [f64; 4] {
    s[at..at + 4].try_into().expect("four values")
}

/// Stores four values into `s` from `at`.
#[inline(always)]
fn st(s: &mut [f64], at: usize, v: [f64; 4]) {
    s[at..at + 4].copy_from_slice(&v);
}

/// The forcing terms' scale: `f *= s (k_fixed + (g - x0) k_inv_amp)` (the dot products in `f`
/// on entry).
#[inline(always)]
pub(crate) fn scale_forcing(s: f64, g: &[f64], x0: &[f64], kf: &[f64], ka: &[f64], f: &mut [f64]) {
    let n = f.len();
    let (g, x0, kf, ka) = (&g[..n], &x0[..n], &kf[..n], &ka[..n]);
    let one = |q: usize, v: f64| v * (s * (kf[q] + (g[q] - x0[q]) * ka[q]));
    let whole = n - n % 4;
    for at in (0..whole).step_by(4) {
        let v = ld(f, at);
        let mut r = [0.0; 4];
        for q in 0..4 {
            r[q] = one(at + q, v[q]);
        }
        st(f, at, r);
    }
    for (q, v) in f.iter_mut().enumerate().skip(whole) {
        *v = one(q, *v);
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
    let n = i.x.len();
    let (x, z, c, d) = (i.x, &i.z[..n], &i.centre[..n], &i.half[..n]);
    let (lower, upper) = (&i.lower[..n], &i.upper[..n]);
    let (th, jac) = (&mut o.th[..n], &mut o.jac[..n]);
    let (y, dy) = (&mut o.y[..n], &mut o.dy[..n]);
    let cap = crate::bounded::XI_MAX;
    let whole = n - n % 4;
    for at in (0..whole).step_by(4) {
        let t = if th_current {
            ld(th, at)
        } else {
            let t = super::math::tanh4(ld(x, at), cap);
            st(th, at, t);
            t
        };
        let (d4, c4, z4) = (ld(d, at), ld(c, at), ld(z, at));
        let (lo4, hi4) = (ld(lower, at), ld(upper, at));
        let (mut j4, mut y4, mut v4) = ([0.0; 4], [0.0; 4], [0.0; 4]);
        for q in 0..4 {
            (j4[q], y4[q], v4[q]) = joint1(t[q], d4[q], c4[q], lo4[q], hi4[q], z4[q], inv_tau);
        }
        st(jac, at, j4);
        st(y, at, y4);
        st(dy, at, v4);
    }
    if !th_current {
        super::math::tanh_slice(&x[whole..], &mut th[whole..], cap);
    }
    for k in whole..n {
        (jac[k], y[k], dy[k]) = joint1(th[k], d[k], c[k], lower[k], upper[k], z[k], inv_tau);
    }
}

/// The coupling terms of four DoFs in exogenous space; without the divisions when all four are
/// zero (the uncoupled step).
#[inline(always)]
fn exogenous4(j: [f64; 4], d: [f64; 4], c: [f64; 4]) -> [f64; 4] {
    // `&`, not `&&` or `==` on the arrays: one test, not four branches
    if (c[0] == 0.0) & (c[1] == 0.0) & (c[2] == 0.0) & (c[3] == 0.0) {
        c
    } else {
        let mut r = [0.0; 4];
        for q in 0..4 {
            r[q] = exogenous1(j[q], d[q], c[q]);
        }
        r
    }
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
    let n = acc.len();
    let (x, z, g, cpl) = (&x[..n], &z[..n], &i.g[..n], &i.cpl[..n]);
    let (d, th, jac, ddy) = (&i.half[..n], &i.th[..n], &i.jac[..n], &mut ddy[..n]);
    let whole = n - n % 4;
    for at in (0..whole).step_by(4) {
        let (j4, d4) = (ld(jac, at), ld(d, at));
        let c4 = exogenous4(j4, d4, ld(cpl, at));
        let f4 = ld(acc, at);
        let (x4, z4, g4, t4) = (ld(x, at), ld(z, at), ld(g, at), ld(th, at));
        let (mut a4, mut dd4) = ([0.0; 4], [0.0; 4]);
        for q in 0..4 {
            (a4[q], dd4[q]) = accel1(&k, f4[q], c4[q], d4[q], j4[q], x4[q], z4[q], g4[q], t4[q]);
        }
        st(acc, at, a4);
        st(ddy, at, dd4);
    }
    for m in whole..n {
        let c = exogenous1(jac[m], d[m], cpl[m]);
        (acc[m], ddy[m]) = accel1(&k, acc[m], c, d[m], jac[m], x[m], z[m], g[m], th[m]);
    }
}

/// Semi-implicit Euler in exogenous space with the caps ([`advance1`] of every DoF).
#[inline(always)]
pub(crate) fn advance(c: Caps, acc: &[f64], z: &mut [f64], x: &mut [f64]) {
    let n = acc.len();
    let (z, x) = (&mut z[..n], &mut x[..n]);
    let whole = n - n % 4;
    for at in (0..whole).step_by(4) {
        let (z4, x4, a4) = (ld(z, at), ld(x, at), ld(acc, at));
        let (mut zn, mut xn) = ([0.0; 4], [0.0; 4]);
        for q in 0..4 {
            (zn[q], xn[q]) = advance1(c, z4[q], x4[q], a4[q]);
        }
        st(z, at, zn);
        st(x, at, xn);
    }
    for q in whole..n {
        (z[q], x[q]) = advance1(c, z[q], x[q], acc[q]);
    }
}

/// [`accelerations`] then [`advance`], in one pass over the DoFs (the step of a CDMP without
/// velocity and acceleration limits; the same values).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn accelerate_and_advance(
    i: &AccelIn<'_>,
    k: AccelConsts,
    caps: Caps,
    acc: &mut [f64],
    ddy: &mut [f64],
    z: &mut [f64],
    x: &mut [f64],
) {
    let n = acc.len();
    let (g, cpl, d) = (&i.g[..n], &i.cpl[..n], &i.half[..n]);
    let (th, jac) = (&i.th[..n], &i.jac[..n]);
    let (ddy, z, x) = (&mut ddy[..n], &mut z[..n], &mut x[..n]);
    let whole = n - n % 4;
    for at in (0..whole).step_by(4) {
        let (j4, d4) = (ld(jac, at), ld(d, at));
        let c4 = exogenous4(j4, d4, ld(cpl, at));
        let (f4, z4, x4, g4, t4) = (ld(acc, at), ld(z, at), ld(x, at), ld(g, at), ld(th, at));
        let (mut a4, mut dd4, mut zn, mut xn) = ([0.0; 4], [0.0; 4], [0.0; 4], [0.0; 4]);
        for q in 0..4 {
            (a4[q], dd4[q]) = accel1(&k, f4[q], c4[q], d4[q], j4[q], x4[q], z4[q], g4[q], t4[q]);
            (zn[q], xn[q]) = advance1(caps, z4[q], x4[q], a4[q]);
        }
        st(acc, at, a4);
        st(ddy, at, dd4);
        st(z, at, zn);
        st(x, at, xn);
    }
    for m in whole..n {
        let c = exogenous1(jac[m], d[m], cpl[m]);
        let (a, dd) = accel1(&k, acc[m], c, d[m], jac[m], x[m], z[m], g[m], th[m]);
        (acc[m], ddy[m]) = (a, dd);
        (z[m], x[m]) = advance1(caps, z[m], x[m], a);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bounded;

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

    /// The same bits, a NaN's sign and payload aside (which operand's NaN an operation passes
    /// on is the compiler's choice; the integrator maps any NaN to 0).
    fn same_bits(a: &[f64], b: &[f64], what: &str, n: usize) {
        assert_eq!(a.len(), b.len());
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

    /// The reference: the integrator's per-DoF formulas written as plain branches, with the
    /// library's own `tanh_capped`, `f64::clamp` and `joint_acc_to_exogenous_with_jacobian`.
    struct Reference;

    impl Reference {
        #[allow(clippy::too_many_arguments)]
        fn step(
            x: &[f64],
            z: &[f64],
            (c, d, lo, hi): (&[f64], &[f64], &[f64], &[f64]),
            g: &[f64],
            cpl: &[f64],
            f: &[f64],
            k: AccelConsts,
            caps: Caps,
        ) -> [Vec<f64>; 8] {
            let n = x.len();
            let mut out: [Vec<f64>; 8] = Default::default();
            for q in 0..n {
                let t = bounded::tanh_capped(x[q]);
                let j = d[q] * (1.0 - t * t);
                let y = (d[q] * t + c[q]).clamp(lo[q], hi[q]);
                let dy = j * (z[q] * k.inv_tau);
                let cx = bounded::joint_acc_to_exogenous_with_jacobian(j, d[q], cpl[q]);
                let mut a = k.alpha_z * (k.beta_z * (g[q] - x[q]) - z[q]) + f[q] + k.tau2 * cx;
                if !a.is_finite() {
                    a = 0.0;
                }
                let a = a.clamp(-k.a_max, k.a_max);
                let (dxi, ddxi) = (z[q] * k.inv_tau, a * k.inv_tau2);
                let ddy = j * ddxi - 2.0 * d[q] * t * (1.0 - t * t) * dxi * dxi;
                let zu = z[q] + caps.k * a;
                let mut xi = x[q] + caps.k * zu;
                let mut zi = zu.clamp(-caps.z_max, caps.z_max);
                if xi > caps.xi_max {
                    xi = caps.xi_max;
                    zi = if zi < 0.0 { zi } else { 0.0 };
                } else if xi < -caps.xi_max {
                    xi = -caps.xi_max;
                    zi = if zi > 0.0 { zi } else { 0.0 };
                }
                for (v, o) in [t, j, y, dy, a, ddy, zi, xi]
                    .into_iter()
                    .zip(out.iter_mut())
                {
                    o.push(v);
                }
            }
            out
        }
    }

    /// Every lane function, separately and fused, on both paths of the dispatch, against the
    /// plain per-DoF reference, for every length 1..=13 (whole chunks and tails) and hostile
    /// values (NaN, infinities, 1e300, -0, states past the cap).
    #[test]
    fn the_lanes_give_the_bits_of_the_per_dof_reference_on_both_paths() {
        eprintln!("simd level of this run: {}", crate::simd::level().name());
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let k = AccelConsts {
            alpha_z: 25.0,
            beta_z: 6.25,
            tau2: 0.49,
            inv_tau: 1.0 / 0.7,
            inv_tau2: 1.0 / 0.49,
            a_max: 1e5,
        };
        let caps = Caps {
            k: 2e-3,
            z_max: 50.0,
            xi_max: 15.0,
        };
        struct Lanes<'a> {
            x: &'a [f64],
            z: &'a [f64],
            lim: (&'a [f64], &'a [f64], &'a [f64], &'a [f64]),
            g: &'a [f64],
            cpl: &'a [f64],
            f: &'a [f64],
            k: AccelConsts,
            caps: Caps,
        }
        impl crate::simd::Kernel for &Lanes<'_> {
            type Output = [Vec<f64>; 10];
            #[inline(always)]
            fn run(self) -> [Vec<f64>; 10] {
                let n = self.x.len();
                let (c, d, lo, hi) = self.lim;
                let (mut th, mut jac, mut y, mut dy) =
                    (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
                let input = JointStateIn {
                    x: self.x,
                    z: self.z,
                    centre: c,
                    half: d,
                    lower: lo,
                    upper: hi,
                };
                let mut o = JointStateOut {
                    th: &mut th,
                    jac: &mut jac,
                    y: &mut y,
                    dy: &mut dy,
                };
                joint_state(&input, self.k.inv_tau, false, &mut o);
                let ai = AccelIn {
                    g: self.g,
                    cpl: self.cpl,
                    half: d,
                    th: &th,
                    jac: &jac,
                };
                let (mut acc, mut ddy) = (self.f.to_vec(), vec![0.0; n]);
                accelerations(&ai, self.x, self.z, self.k, &mut acc, &mut ddy);
                let (mut z, mut x) = (self.z.to_vec(), self.x.to_vec());
                advance(self.caps, &acc, &mut z, &mut x);
                let (mut af, mut ddf, mut zf, mut xf) = (
                    self.f.to_vec(),
                    vec![0.0; n],
                    self.z.to_vec(),
                    self.x.to_vec(),
                );
                accelerate_and_advance(&ai, self.k, self.caps, &mut af, &mut ddf, &mut zf, &mut xf);
                same_bits(&acc, &af, "fused acc", n);
                same_bits(&ddy, &ddf, "fused ddy", n);
                same_bits(&z, &zf, "fused z", n);
                same_bits(&x, &xf, "fused x", n);
                let mut fs = self.f.to_vec();
                scale_forcing(0.3, self.g, self.x, c, d, &mut fs);
                [th, jac, y, dy, acc, ddy, z, x, fs, vec![]]
            }
        }
        for round in 0..6000 {
            let n = 1 + round % 13;
            let mut v =
                |scale: f64| -> Vec<f64> { (0..n).map(|_| value(&mut seed, scale)).collect() };
            let (x, z, cpl, f, g) = (v(40.0), v(40.0), v(1e3), v(1e4), v(40.0));
            // limits: finite, lower < upper, as Limits guarantees
            let lower: Vec<f64> = (0..n).map(|q| -1.0 - 0.1 * q as f64).collect();
            let upper: Vec<f64> = (0..n).map(|q| 0.5 + 0.2 * q as f64).collect();
            let c: Vec<f64> = lower
                .iter()
                .zip(&upper)
                .map(|(l, u)| 0.5 * (l + u))
                .collect();
            let d: Vec<f64> = lower
                .iter()
                .zip(&upper)
                .map(|(l, u)| 0.5 * (u - l))
                .collect();
            let lanes = Lanes {
                x: &x,
                z: &z,
                lim: (&c, &d, &lower, &upper),
                g: &g,
                cpl: &cpl,
                f: &f,
                k,
                caps,
            };
            let want = Reference::step(&x, &z, lanes.lim, &g, &cpl, &f, k, caps);
            let fast = crate::simd::dispatch(&lanes);
            let scalar = crate::simd::with_scalar(|| crate::simd::dispatch(&lanes));
            let names = ["th", "jac", "y", "dy", "acc", "ddy", "z", "x"];
            for (q, what) in names.iter().enumerate() {
                same_bits(&fast[q], &want[q], what, n);
                same_bits(&scalar[q], &want[q], what, n);
            }
            let fs: Vec<f64> = (0..n)
                .map(|q| f[q] * (0.3 * (c[q] + (g[q] - x[q]) * d[q])))
                .collect();
            same_bits(&fast[8], &fs, "scaled f", n);
            same_bits(&scalar[8], &fs, "scaled f", n);
        }
    }

    #[test]
    fn a_capped_state_stops_with_a_positive_zero_velocity() {
        // -0 velocities at a state past the cap (either side) become +0; outward ones 0, inward
        // ones are kept
        let x = [20.0, -20.0, 20.0, -20.0, 20.0, 0.0, 0.0, 0.0];
        let z = [-0.0, -0.0, 1.0, -1.0, -3.0, 0.0, 0.0, 0.0];
        let acc = [-0.0, -0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let caps = Caps {
            k: 1e-3,
            z_max: 50.0,
            xi_max: 15.0,
        };
        let (mut zs, mut xs) = (z, x);
        advance(caps, &acc, &mut zs, &mut xs);
        assert_eq!(xs[..5], [15.0, -15.0, 15.0, -15.0, 15.0]);
        for (q, v) in zs[..4].iter().enumerate() {
            assert_eq!(v.to_bits(), 0.0f64.to_bits(), "z[{q}] = {v:e}");
        }
        assert_eq!(zs[4], -3.0);
    }
}
