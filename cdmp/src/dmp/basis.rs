//! Gaussian basis functions of the forcing term (Eq. 16-17), centres evenly spaced in time.

use serde::{Deserialize, Serialize};

/// Exponents `h (s - c)^2` above the smallest one by more than this are skipped: their normalised
/// weight is below `exp(-CUTOFF) ~ 1.7e-15`.
const CUTOFF: f64 = 34.0;

/// `n` Gaussian kernels `psi_j(s) = exp(-h_j (s - c_j)^2)` over the phase `s`.
///
/// Centres `c_j = exp(-a_s j / (n - 1))` are evenly spaced in time over the demonstration;
/// widths `h_j = width_factor / (c_{j+1} - c_j)^2` (the last one repeats its neighbour's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Basis {
    centres: Vec<f64>,
    widths: Vec<f64>,
}

impl Basis {
    /// Builds `n >= 1` kernels for canonical gain `alpha_s`.
    pub fn new(n: usize, alpha_s: f64, width_factor: f64) -> Self {
        let n = n.max(1);
        let centres: Vec<f64> = if n == 1 {
            vec![(-0.5 * alpha_s).exp()]
        } else {
            (0..n)
                .map(|j| (-alpha_s * j as f64 / (n - 1) as f64).exp())
                .collect()
        };
        let widths: Vec<f64> = if n == 1 {
            vec![width_factor / (centres[0] * centres[0])]
        } else {
            let mut w: Vec<f64> = centres
                .windows(2)
                .map(|c| width_factor / ((c[1] - c[0]) * (c[1] - c[0])))
                .collect();
            w.push(w[n - 2]);
            w
        };
        Self { centres, widths }
    }

    /// The first kernel whose centre or width is degenerate in floating point (a centre that
    /// underflowed to 0, two equal centres, a width that is not finite), if any.
    pub fn degenerate_kernel(&self) -> Option<usize> {
        (0..self.len()).find(|&j| {
            !(self.centres[j] > 0.0 && self.widths[j].is_finite() && self.widths[j] > 0.0)
        })
    }

    /// Number of kernels.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// Always false (a basis has at least one kernel).
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// Centres `c_j` (length `n`).
    pub fn centres(&self) -> &[f64] {
        &self.centres
    }

    /// Widths `h_j` (length `n`).
    pub fn widths(&self) -> &[f64] {
        &self.widths
    }

    /// Writes the normalised activations `psi_j(s) / sum_k psi_k(s)` into `out` (length `n`) and
    /// returns the index range `[lo, hi)` outside which they are exactly zero. Non-allocating;
    /// numerically safe for any `s` (exponents are taken relative to the smallest one).
    #[inline]
    pub fn normalized(&self, s: f64, out: &mut [f64]) -> (usize, usize) {
        self.normalized_from(s, 0, out)
    }

    /// As [`Basis::normalized`], starting the search for the dominant kernel at `hint` (the
    /// dominant index of a nearby phase, e.g. the previous integration step): O(window) instead
    /// of O(n) when the hint is good, the same result for any hint.
    #[inline]
    pub fn normalized_from(&self, s: f64, hint: usize, out: &mut [f64]) -> (usize, usize) {
        let (lo, hi) = self.normalized_window(s, (hint, hint + 1), out);
        out[..lo].fill(0.0);
        out[hi..].fill(0.0);
        (lo, hi)
    }

    /// The window `(lo, hi)` of [`Basis::normalized_from`] and its values in `out[lo..hi]`,
    /// searched from the window `prev` of a nearby phase (the previous integration step: its
    /// bounds move by a kernel at most, so a few exponents decide the new ones); the same
    /// window and values for any `prev`. `out` outside the window is left as it was (the
    /// integrator clears only what its previous window set).
    #[inline(always)]
    pub(crate) fn normalized_window(
        &self,
        s: f64,
        prev: (usize, usize),
        out: &mut [f64],
    ) -> (usize, usize) {
        let (lo, hi, e_min) = self.find_window(s, prev);
        let win = &mut out[lo..hi];
        self.window_exponents(s, lo, hi, e_min, win);
        // the window's exponentials at once (crate::simd: vector code with AVX2, the same bits
        // either way)
        crate::simd::math::exp_batch(win);
        Self::normalize_window(win);
        (lo, hi)
    }

    /// The window `(lo, hi)` of phase `s` searched from `prev` (see
    /// [`Basis::normalized_window`]), and the smallest exponent.
    #[inline(always)]
    pub(crate) fn find_window(&self, s: f64, prev: (usize, usize)) -> (usize, usize, f64) {
        let n = self.centres.len();
        let hint = (prev.0 + prev.1) / 2;
        let (c, w) = (&self.centres[..n], &self.widths[..n]);
        let e = |j: usize| {
            let d = s - c[j];
            w[j] * d * d
        };
        // the exponent is unimodal in j: walk downhill from the hint
        let mut j_min = hint.min(n - 1);
        let mut e_min = e(j_min);
        while j_min + 1 < n {
            let v = e(j_min + 1);
            if v <= e_min {
                j_min += 1;
                e_min = v;
            } else {
                break;
            }
        }
        while j_min > 0 {
            let v = e(j_min - 1);
            if v < e_min {
                j_min -= 1;
                e_min = v;
            } else {
                break;
            }
        }
        // the window around the dominant kernel: the kernels whose exponents are within the
        // cutoff of its own. The exponent being unimodal, "within" holds on an interval of j
        // around j_min: each bound moves from the previous one until the test changes.
        let within = |j: usize| e(j) - e_min <= CUTOFF;
        let mut lo = prev.0.min(j_min);
        while lo > 0 && within(lo - 1) {
            lo -= 1;
        }
        while lo < j_min && !within(lo) {
            lo += 1;
        }
        let mut hi = prev.1.clamp(j_min + 1, n);
        while hi < n && within(hi) {
            hi += 1;
        }
        while hi > j_min + 1 && !within(hi - 1) {
            hi -= 1;
        }
        (lo, hi, e_min)
    }

    /// The exponents `e_min - h_j (s - c_j)^2` of the window `(lo, hi)` of phase `s` into
    /// `out[..hi - lo]`.
    #[inline]
    pub(crate) fn window_exponents(
        &self,
        s: f64,
        lo: usize,
        hi: usize,
        e_min: f64,
        out: &mut [f64],
    ) {
        for (v, e) in out[..hi - lo]
            .iter_mut()
            .zip(self.exponents(s, lo, hi, e_min))
        {
            *v = e;
        }
    }

    /// The exponents of [`Basis::window_exponents`], one per kernel of `lo..hi`.
    #[inline(always)]
    fn exponents(
        &self,
        s: f64,
        lo: usize,
        hi: usize,
        e_min: f64,
    ) -> impl Iterator<Item = f64> + '_ {
        let (c, w) = (&self.centres[lo..hi], &self.widths[lo..hi]);
        c.iter().zip(w).map(move |(&c, &w)| {
            let d = s - c;
            e_min - w * d * d
        })
    }

    /// [`Basis::window_exponents`] appended to `out` (no zeros written first).
    #[inline]
    pub(crate) fn push_window_exponents(
        &self,
        s: f64,
        lo: usize,
        hi: usize,
        e_min: f64,
        out: &mut Vec<f64>,
    ) {
        out.extend(self.exponents(s, lo, hi, e_min));
    }

    /// The window's normalised activations from its exponentials (in place), summed in index
    /// order.
    #[inline]
    pub(crate) fn normalize_window(win: &mut [f64]) {
        let mut sum = 0.0;
        for v in win.iter() {
            sum += *v;
        }
        Self::scale_window(win, sum);
    }

    /// The rest of [`Basis::normalize_window`] once the window's `sum` is known.
    #[inline]
    pub(crate) fn scale_window(win: &mut [f64], sum: f64) {
        let inv = 1.0 / sum;
        for v in win.iter_mut() {
            *v *= inv;
        }
    }

    /// Unnormalised activations `psi_j(s)` (used by locally weighted regression), into `out`.
    pub fn raw(&self, s: f64, out: &mut [f64]) {
        for (j, o) in out.iter_mut().enumerate() {
            let d = s - self.centres[j];
            *o = (-self.widths[j] * d * d).exp();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalized_sums_to_one_and_matches_direct() {
        let b = Basis::new(50, 25.0 / 3.0, 1.0);
        let mut out = vec![0.0; 50];
        let mut raw = vec![0.0; 50];
        for k in 0..=1000 {
            let s = (k as f64 / 1000.0).powi(3);
            b.normalized(s, &mut out);
            let sum: f64 = out.iter().sum();
            assert!((sum - 1.0).abs() < 1e-12, "s={s} sum={sum}");
            b.raw(s, &mut raw);
            let rs: f64 = raw.iter().sum();
            if rs > 1e-200 {
                for j in 0..50 {
                    assert!(
                        (out[j] - raw[j] / rs).abs() < 1e-12,
                        "s={s} j={j} {} {}",
                        out[j],
                        raw[j] / rs
                    );
                }
            }
        }
    }

    #[test]
    fn any_hint_gives_the_same_activations() {
        let b = Basis::new(50, 25.0 / 3.0, 1.0);
        let (mut a, mut c) = (vec![0.0; 50], vec![0.0; 50]);
        for k in 0..=400 {
            let s = (k as f64 / 400.0).powi(4);
            let r0 = b.normalized(s, &mut a);
            for hint in [0, 7, 25, 49, 1000] {
                let r1 = b.normalized_from(s, hint, &mut c);
                assert_eq!(r0, r1, "s={s} hint={hint}");
                for (x, y) in a.iter().zip(&c) {
                    assert!((x - y).abs() < 1e-15, "s={s} hint={hint}");
                }
            }
        }
    }

    #[test]
    fn any_previous_window_gives_the_same_window_and_values() {
        for (nb, width) in [(50, 1.0), (7, 0.3), (120, 2.5), (2, 1.0), (1, 1.0)] {
            let b = Basis::new(nb, 25.0 / 3.0, width);
            let (mut a, mut c) = (vec![0.0; nb], vec![0.0; nb]);
            let mut prev = (0, 0);
            for k in 0..=600 {
                let s = (k as f64 / 600.0).powi(3);
                for p in [
                    prev,
                    (0, 0),
                    (0, nb),
                    (nb, nb),
                    (nb / 2, nb / 2 + 1),
                    (3, 1),
                ] {
                    // the search for the dominant kernel starts at the middle of `prev` (near
                    // s = 0 all exponents are equal to rounding, and the start decides which
                    // of them counts as the smallest)
                    let r0 = b.normalized_from(s, (p.0 + p.1) / 2, &mut a);
                    c.fill(f64::NAN);
                    let r1 = b.normalized_window(s, p, &mut c);
                    assert_eq!(r0, r1, "nb={nb} s={s} prev={p:?}");
                    for j in r1.0..r1.1 {
                        assert_eq!(a[j].to_bits(), c[j].to_bits(), "nb={nb} s={s} j={j}");
                    }
                    if p == prev {
                        prev = r0;
                    }
                }
            }
        }
    }

    #[test]
    fn centres_evenly_spaced_in_time() {
        let a = 25.0 / 3.0;
        let b = Basis::new(11, a, 1.0);
        for (j, c) in b.centres().iter().enumerate() {
            let t = -c.ln() / a;
            assert!((t - j as f64 / 10.0).abs() < 1e-12);
        }
    }
}
