//! `exp`, `expm1` and `tanh` without library calls, in a scalar and an AVX2 form that give the
//! same bits: the bound's `tanh` (7 per step) and the basis activations' `exp` (about 13 per step)
//! are most of a rollout's time, and the AVX2 form does four at once.
//!
//! `x = k ln2 + r` (Cody-Waite with a two-part `ln2`, `k` rounded to nearest even by the
//! `1.5 * 2^52` trick, `|r| <= ln2 / 2`); `expm1(r) = r p(r)` with the Taylor polynomial `p` of
//! degree 12 (truncation below 1e-17 relative), evaluated by Estrin's scheme; `2^k` built from
//! its bits. `exp(x) = 2^k (1 + expm1(r))`, `expm1(x) = 2^k expm1(r) + (2^k - 1)`. Plain
//! multiplies and adds in one fixed order, no fused multiply-add: both forms round alike, so the
//! AVX2 path (taken when the CPU has AVX2) never changes a result. Accuracy: within 3 ulp of the
//! library functions (tests in `bounded` and `dmp::basis`).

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

/// [`tanh_capped`] of every element of `xs` into `out` (the shorter length).
#[inline]
pub fn tanh_capped_batch(xs: &[f64], out: &mut [f64], cap: f64) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above)
            unsafe { avx2::tanh_capped_batch(xs, out, cap) };
            return;
        }
    }
    for (o, &x) in out.iter_mut().zip(xs) {
        *o = tanh_capped(x, cap);
    }
}

/// [`exp`] of every element of `v`, in place.
#[inline]
pub fn exp_batch(v: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above)
            unsafe { avx2::exp_batch(v) };
            return;
        }
    }
    for x in v {
        *x = exp(*x);
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2 {
    use super::{C, EXP_ARG_MAX, INV_LN2, LN2_HI, LN2_LO, MAGIC};
    use std::arch::x86_64::*;

    /// [`super::reduce`], four at a time.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn reduce(x: __m256d) -> (__m256d, __m256d) {
        let c = |j: usize| _mm256_set1_pd(C[j]);
        let ma = |a: __m256d, b: __m256d, x: __m256d| _mm256_add_pd(a, _mm256_mul_pd(b, x));
        let kt = _mm256_add_pd(
            _mm256_mul_pd(x, _mm256_set1_pd(INV_LN2)),
            _mm256_set1_pd(MAGIC),
        );
        let k = _mm256_sub_pd(kt, _mm256_set1_pd(MAGIC));
        let r = _mm256_sub_pd(
            _mm256_sub_pd(x, _mm256_mul_pd(k, _mm256_set1_pd(LN2_HI))),
            _mm256_mul_pd(k, _mm256_set1_pd(LN2_LO)),
        );
        let r2 = _mm256_mul_pd(r, r);
        let r4 = _mm256_mul_pd(r2, r2);
        let r8 = _mm256_mul_pd(r4, r4);
        let (q0, q1, q2) = (ma(c(0), c(1), r), ma(c(2), c(3), r), ma(c(4), c(5), r));
        let (q3, q4, q5) = (ma(c(6), c(7), r), ma(c(8), c(9), r), ma(c(10), c(11), r));
        let (s0, s1, s2) = (ma(q0, q1, r2), ma(q2, q3, r2), ma(q4, q5, r2));
        let (u0, u1) = (ma(s0, s1, r4), ma(s2, c(12), r4));
        let em = _mm256_mul_pd(r, ma(u0, u1, r8));
        let kb = _mm256_sub_epi64(
            _mm256_castpd_si256(kt),
            _mm256_set1_epi64x(MAGIC.to_bits() as i64),
        );
        let two_k = _mm256_castsi256_pd(_mm256_slli_epi64(
            _mm256_add_epi64(kb, _mm256_set1_epi64x(1023)),
            52,
        ));
        (two_k, em)
    }

    /// The lanes `0..r` (`1 <= r <= 3`) of a masked load or store (the sign bit set), without the
    /// round trip through a buffer (whose narrow stores and wide load stall store forwarding).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn tail_mask(r: usize) -> __m256i {
        let on = |k: usize| if k < r { -1i64 } else { 0 };
        _mm256_setr_epi64x(on(0), on(1), on(2), on(3))
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn clamp(x: __m256d, m: f64) -> __m256d {
        _mm256_min_pd(_mm256_max_pd(x, _mm256_set1_pd(-m)), _mm256_set1_pd(m))
    }

    /// [`super::tanh_capped`], four at a time.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn tanh4(xi: __m256d, cap: f64) -> __m256d {
        let (two_k, em) = reduce(_mm256_mul_pd(_mm256_set1_pd(2.0), clamp(xi, cap)));
        let e = _mm256_add_pd(
            _mm256_mul_pd(two_k, em),
            _mm256_sub_pd(two_k, _mm256_set1_pd(1.0)),
        );
        _mm256_div_pd(e, _mm256_add_pd(e, _mm256_set1_pd(2.0)))
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn exp4(x: __m256d) -> __m256d {
        let (two_k, em) = reduce(clamp(x, EXP_ARG_MAX));
        _mm256_mul_pd(two_k, _mm256_add_pd(_mm256_set1_pd(1.0), em))
    }

    /// # Safety
    /// The CPU must support AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn tanh_capped_batch(xs: &[f64], out: &mut [f64], cap: f64) {
        let n = xs.len().min(out.len());
        let mut i = 0;
        while i + 4 <= n {
            // SAFETY: i + 4 <= n <= both lengths
            unsafe {
                let v = tanh4(_mm256_loadu_pd(xs.as_ptr().add(i)), cap);
                _mm256_storeu_pd(out.as_mut_ptr().add(i), v);
            }
            i += 4;
        }
        if i < n && n >= 4 {
            // the last four again, overlapping: the lanes done twice get the same bits, and a
            // plain store (unlike a masked one) forwards to the loads that read the results
            // SAFETY: n - 4 + 4 = n <= both lengths
            unsafe {
                let v = tanh4(_mm256_loadu_pd(xs.as_ptr().add(n - 4)), cap);
                _mm256_storeu_pd(out.as_mut_ptr().add(n - 4), v);
            }
        } else if i < n {
            let m = tail_mask(n - i);
            // SAFETY: the mask enables lanes i..n only, inside both slices
            unsafe {
                let v = tanh4(_mm256_maskload_pd(xs.as_ptr().add(i), m), cap);
                _mm256_maskstore_pd(out.as_mut_ptr().add(i), m, v);
            }
        }
    }

    /// # Safety
    /// The CPU must support AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn exp_batch(v: &mut [f64]) {
        let n = v.len();
        // in place: the overlapping last four (see below) are read before anything is written
        // SAFETY: n >= 4 makes n - 4..n inside the slice
        let last =
            (n >= 4 && n % 4 != 0).then(|| unsafe { _mm256_loadu_pd(v.as_ptr().add(n - 4)) });
        let mut i = 0;
        while i + 4 <= n {
            // SAFETY: i + 4 <= n
            unsafe {
                let x = exp4(_mm256_loadu_pd(v.as_ptr().add(i)));
                _mm256_storeu_pd(v.as_mut_ptr().add(i), x);
            }
            i += 4;
        }
        if let Some(x) = last {
            // the lanes done twice get the same bits; a plain store forwards to the loads that
            // read the results (a masked one does not)
            // SAFETY: as above
            unsafe { _mm256_storeu_pd(v.as_mut_ptr().add(n - 4), exp4(x)) };
        } else if i < n {
            let m = tail_mask(n - i);
            // SAFETY: the mask enables lanes i..n only, inside the slice
            unsafe {
                let x = exp4(_mm256_maskload_pd(v.as_ptr().add(i), m));
                _mm256_maskstore_pd(v.as_mut_ptr().add(i), m, x);
            }
        }
    }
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
    fn exp_is_within_3_ulp_and_the_batch_gives_the_same_bits() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        for n in [1usize, 2, 4, 5, 13, 16] {
            for round in 0..10_000 {
                let scale = [80.0, 1.0, 1e-8, 1400.0][round % 4];
                let xs: Vec<f64> = (0..n).map(|_| xorshift(&mut seed) * scale).collect();
                let mut v = xs.clone();
                exp_batch(&mut v);
                for (x, e) in xs.iter().zip(&v) {
                    assert_eq!(e.to_bits(), exp(*x).to_bits(), "x = {x:e}");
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
}
