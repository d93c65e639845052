//! Branch-free `exp`, `expm1` and `tanh` for the hot loops (basis activations, the bound of
//! Eq. 20). Plain arithmetic and integer bit operations only, so loops over DoFs or kernels
//! vectorise on any x86-64 (SSE2) target. Accuracy: a few ulp, checked against `std` in the tests
//! over the whole range used.

/// `1.5 * 2^52`: adding it rounds a double of magnitude < 2^51 to an integer (ties to even) and
/// leaves that integer in the low bits of the sum.
const ROUND: f64 = 6_755_399_441_055_744.0;
const LOG2E: f64 = std::f64::consts::LOG2_E;
// ln 2 split so that k * LN2_HI is exact for |k| < 2^20
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000); // fdlibm's ln2_hi
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76); // ln 2 - ln2_hi

/// `exp(r) - 1` for `|r| <= ln2 / 2`: Taylor to degree 14 (truncation below 3e-19 relative),
/// written as `r + r^2 q(r)` so that small `r` keeps its full relative accuracy.
#[inline(always)]
fn expm1_reduced(r: f64) -> f64 {
    // 1/n! for n = 14 down to 2
    const C: [f64; 13] = [
        1.0 / 87_178_291_200.0,
        1.0 / 6_227_020_800.0,
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        1.0 / 2.0,
    ];
    let mut q = C[0];
    for c in &C[1..] {
        q = q * r + c;
    }
    r + r * r * q
}

/// `(k, r)` with `x = k ln2 + r`, `|r| <= ln2 / 2` (about), `k` as a double; `|x| < 700`.
#[inline(always)]
fn reduce(x: f64) -> (f64, f64) {
    let k = (x * LOG2E + ROUND) - ROUND;
    (k, (x - k * LN2_HI) - k * LN2_LO)
}

/// `2^k` for an integral double `k` in [-1022, 1023].
#[inline(always)]
fn pow2(k: f64) -> f64 {
    // k + ROUND holds k in its low bits (two's complement within the 52-bit mantissa)
    let bits = (k + ROUND).to_bits().wrapping_sub(ROUND.to_bits());
    f64::from_bits((bits.wrapping_add(1023)) << 52)
}

/// `exp(x)` for `x` in `[-700, 700]` (the callers clamp).
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    let (k, r) = reduce(x);
    pow2(k) * (1.0 + expm1_reduced(r))
}

/// `exp(x) - 1` for `x` in `[-700, 700]`, accurate relative to the result for small `x`.
#[inline(always)]
pub fn expm1(x: f64) -> f64 {
    let (k, r) = reduce(x);
    let p = pow2(k);
    // k = 0: exactly expm1_reduced(r); otherwise |result| > 0.29, no cancellation
    p * expm1_reduced(r) + (p - 1.0)
}

/// `tanh(x)` for `|x| <= 350` as `expm1(2x) / (expm1(2x) + 2)`.
#[inline(always)]
pub fn tanh(x: f64) -> f64 {
    let e = expm1(2.0 * x);
    e / (e + 2.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        ((a - b) / b.abs().max(f64::MIN_POSITIVE)).abs() / f64::EPSILON
    }

    #[test]
    fn exp_expm1_tanh_match_std() {
        let mut worst = (0.0f64, 0.0f64, 0.0f64);
        for i in -200_000..=200_000 {
            let x = i as f64 * 3.5e-3; // [-700, 700]
            worst.0 = worst.0.max(ulps(exp(x), x.exp()));
            worst.1 = worst.1.max(ulps(expm1(x), x.exp_m1()));
            if x.abs() <= 40.0 {
                // absolute error for tanh (its use: a position d tanh + o)
                worst.2 = worst.2.max((tanh(x) - x.tanh()).abs() / f64::EPSILON);
            }
        }
        for x in [
            1e-300, 1e-30, 1e-12, 1e-6, 0.1, 0.3465, 0.3466, 0.35, 0.69, 1.0,
        ] {
            for x in [x, -x] {
                worst.0 = worst.0.max(ulps(exp(x), x.exp()));
                worst.1 = worst.1.max(ulps(expm1(x), x.exp_m1()));
                assert!(ulps(tanh(x), x.tanh()) < 4.0, "tanh({x})");
            }
        }
        assert!(worst.0 < 4.0 && worst.1 < 4.0 && worst.2 < 2.0, "{worst:?}");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(expm1(0.0), 0.0);
        assert_eq!(tanh(0.0), 0.0);
        assert!(tanh(15.0) < 1.0 && tanh(-15.0) > -1.0);
        assert_eq!(tanh(350.0), 1.0);
    }
}
