//! `exp`, `expm1` and `tanh` without library calls: the bound's `tanh` (7 per step) and the basis
//! activations' `exp` (about 13 per step) are most of a rollout's time.
//!
//! `x = k ln2 + r` (Cody-Waite with a two-part `ln2`, `k` rounded to nearest even by the
//! `1.5 * 2^52` trick, `|r| <= ln2 / 2`); `expm1(r) = r p(r)` with the Taylor polynomial `p` of
//! degree 12 (truncation below 1e-17 relative), evaluated by Estrin's scheme; `2^k` built from
//! its bits. `exp(x) = 2^k (1 + expm1(r))`, `expm1(x) = 2^k expm1(r) + (2^k - 1)`. Plain
//! multiplies and adds in one fixed order, no fused multiply-add, no branches: the four-wide forms
//! ([`exp4`], [`tanh4`]) are the scalar function lane by lane, which the AVX2 copy of
//! [`super::dispatch`] vectorises. Accuracy: within 3 ulp of the library functions (tests here,
//! in `bounded` and in `dmp::basis`).

/// `ln 2` to 32 bits (fdlibm's `ln2_hi`: `k * LN2_HI` is exact for `|k| < 2^20`).
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
/// The rest of `ln 2` (fdlibm's `ln2_lo`).
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// `1 / ln 2`.
const INV_LN2: f64 = f64::from_bits(0x3ff7_1547_652b_82fe);
/// `1.5 * 2^52`: adding and subtracting it rounds to an integer (ties to even).
const MAGIC: f64 = 6_755_399_441_055_744.0;
/// Largest `|x|` of [`exp_batch`] (arguments are clamped to it: `2^k` stays a normal number).
pub const EXP_ARG_MAX: f64 = 700.0;
/// `1 / (j + 1)!`, `j = 0..=12`: `expm1(r) / r = sum_j C[j] r^j`.
const C: [f64; 13] = [
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
    1.0 / 6_227_020_800.0,
];

/// `min`/`max` as `minpd`/`maxpd` compute them (the second operand when unordered).
#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else {
        b
    }
}

#[inline(always)]
fn max(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

/// `(2^k, expm1(r))` of `x = k ln2 + r`.
#[inline(always)]
fn reduce(x: f64) -> (f64, f64) {
    let kt = x * INV_LN2 + MAGIC;
    let k = kt - MAGIC;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let (r2, ma) = (r * r, |a: f64, b: f64, x: f64| a + b * x);
    let (r4, q0, q1, q2) = (
        r2 * r2,
        ma(C[0], C[1], r),
        ma(C[2], C[3], r),
        ma(C[4], C[5], r),
    );
    let (r8, q3, q4, q5) = (
        r4 * r4,
        ma(C[6], C[7], r),
        ma(C[8], C[9], r),
        ma(C[10], C[11], r),
    );
    let (s0, s1, s2) = (ma(q0, q1, r2), ma(q2, q3, r2), ma(q4, q5, r2));
    let (u0, u1) = (ma(s0, s1, r4), ma(s2, C[12], r4));
    let em = r * ma(u0, u1, r8);
    let kb = (kt.to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64);
    let two_k = f64::from_bits((kb.wrapping_add(1023) << 52) as u64);
    (two_k, em)
}

/// `tanh(xi)` with `xi` clamped to `[-cap, cap]` (`cap <= 350`), as `e / (e + 2)`,
/// `e = expm1(2 xi)`.
#[inline(always)]
pub fn tanh_capped(xi: f64, cap: f64) -> f64 {
    let (two_k, em) = reduce(2.0 * min(max(xi, -cap), cap));
    let e = two_k * em + (two_k - 1.0);
    e / (e + 2.0)
}

/// `exp(x)` with `x` clamped to `[-EXP_ARG_MAX, EXP_ARG_MAX]`.
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    let (two_k, em) = reduce(min(max(x, -EXP_ARG_MAX), EXP_ARG_MAX));
    two_k * (1.0 + em)
}

/// [`exp`] of four values.
#[inline(always)]
pub(crate) fn exp4(x: [f64; 4]) -> [f64; 4] {
    let mut r = [0.0; 4];
    for q in 0..4 {
        r[q] = exp(x[q]);
    }
    r
}

/// [`tanh_capped`] of four values.
#[inline(always)]
pub(crate) fn tanh4(x: [f64; 4], cap: f64) -> [f64; 4] {
    let mut r = [0.0; 4];
    for q in 0..4 {
        r[q] = tanh_capped(x[q], cap);
    }
    r
}

/// `f` of the last `r < 4` values of a slice, through a zero-padded chunk (the padding lanes'
/// results are dropped).
#[inline(always)]
fn tail4(src: &[f64], dst: &mut [f64], f: impl Fn([f64; 4]) -> [f64; 4]) {
    let mut v = [0.0; 4];
    v[..src.len()].copy_from_slice(src);
    let r = f(v);
    dst.copy_from_slice(&r[..dst.len()]);
}

/// [`exp`] of every element of `v`, in place, four at a time (inlined: vector code inside a
/// dispatched kernel). The same bits as [`exp`] element by element.
#[inline(always)]
pub(crate) fn exp_slice(v: &mut [f64]) {
    let n = v.len();
    // a ragged tail of a slice of four or more: the last four again, overlapping (the lanes done
    // twice get the same bits; read before anything is written, as the operation is in place)
    let last: Option<[f64; 4]> = (n >= 4 && n % 4 != 0).then(|| {
        v[n - 4..]
            .try_into()
            .expect("the last four values of a slice of four or more")
    });
    let mut chunks = v.chunks_exact_mut(4);
    for c in chunks.by_ref() {
        let r = exp4([c[0], c[1], c[2], c[3]]);
        c.copy_from_slice(&r);
    }
    let rest = chunks.into_remainder();
    match last {
        Some(x) => {
            let r = exp4(x);
            v[n - 4..].copy_from_slice(&r);
        }
        None if !rest.is_empty() => {
            let src: [f64; 4] = {
                let mut s = [0.0; 4];
                s[..rest.len()].copy_from_slice(rest);
                s
            };
            let r = exp4(src);
            let m = rest.len();
            rest.copy_from_slice(&r[..m]);
        }
        None => {}
    }
}

/// [`tanh_capped`] of every element of `xs` into `out` (the shorter length), four at a time
/// (inlined: vector code inside a dispatched kernel).
#[inline(always)]
pub(crate) fn tanh_slice(xs: &[f64], out: &mut [f64], cap: f64) {
    let n = xs.len().min(out.len());
    let (xs, out) = (&xs[..n], &mut out[..n]);
    let whole = n - n % 4;
    for (o, x) in out[..whole].chunks_exact_mut(4).zip(xs.chunks_exact(4)) {
        o.copy_from_slice(&tanh4([x[0], x[1], x[2], x[3]], cap));
    }
    if whole < n {
        tail4(&xs[whole..], &mut out[whole..], |v| tanh4(v, cap));
    }
}

/// [`exp_slice`] at the CPU's level ([`super::dispatch`]).
struct ExpBatch<'a>(&'a mut [f64]);

impl super::Kernel for ExpBatch<'_> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        exp_slice(self.0)
    }
}

/// [`tanh_slice`] at the CPU's level ([`super::dispatch`]).
struct TanhBatch<'a>(&'a [f64], &'a mut [f64], f64);

impl super::Kernel for TanhBatch<'_> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        tanh_slice(self.0, self.1, self.2)
    }
}

/// [`tanh_capped`] of every element of `xs` into `out` (the shorter length).
#[inline]
pub fn tanh_capped_batch(xs: &[f64], out: &mut [f64], cap: f64) {
    super::dispatch(TanhBatch(xs, out, cap))
}

/// [`exp`] of every element of `v`, in place.
#[inline]
pub fn exp_batch(v: &mut [f64]) {
    super::dispatch(ExpBatch(v))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn xorshift(seed: &mut u64) -> f64 {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        (*seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }

    #[test]
    fn exp_is_within_3_ulp_and_the_batch_gives_the_same_bits_on_both_paths() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        for n in [1usize, 2, 3, 4, 5, 7, 13, 16] {
            for round in 0..10_000 {
                let scale = [80.0, 1.0, 1e-8, 1400.0][round % 4];
                let xs: Vec<f64> = (0..n).map(|_| xorshift(&mut seed) * scale).collect();
                let mut v = xs.clone();
                exp_batch(&mut v);
                let mut s = xs.clone();
                crate::simd::with_scalar(|| exp_batch(&mut s));
                for ((x, e), es) in xs.iter().zip(&v).zip(&s) {
                    assert_eq!(e.to_bits(), exp(*x).to_bits(), "x = {x:e}");
                    assert_eq!(e.to_bits(), es.to_bits(), "scalar path, x = {x:e}");
                    let r = x.clamp(-EXP_ARG_MAX, EXP_ARG_MAX).exp();
                    assert!(
                        (e - r).abs() <= 3.0 * f64::EPSILON * r,
                        "x = {x:e}: {e:e} vs {r:e}"
                    );
                }
            }
        }
        assert_eq!(exp(0.0), 1.0);
    }

    #[test]
    fn the_tanh_batch_gives_the_scalar_bits_on_both_paths_for_any_length() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        for n in 0..12usize {
            for _ in 0..2000 {
                let xs: Vec<f64> = (0..n).map(|_| xorshift(&mut seed) * 60.0).collect();
                let (mut v, mut s) = (vec![9.0; n], vec![9.0; n]);
                tanh_capped_batch(&xs, &mut v, 15.0);
                crate::simd::with_scalar(|| tanh_capped_batch(&xs, &mut s, 15.0));
                for ((x, a), b) in xs.iter().zip(&v).zip(&s) {
                    assert_eq!(a.to_bits(), tanh_capped(*x, 15.0).to_bits(), "x = {x:e}");
                    assert_eq!(a.to_bits(), b.to_bits(), "scalar path, x = {x:e}");
                }
            }
        }
    }
}
