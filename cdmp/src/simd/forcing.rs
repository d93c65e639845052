//! The forcing term's kernels: the dot products of the activations with every DoF's weights,
//! vectorised across DoFs (blocks of [`LANES`] DoFs from transposed weights), the row-major dot
//! product they reproduce, and the grid rollout's window sums. Plain code, inlined into the
//! integrator's dispatched kernels ([`super::dispatch`]).

/// DoFs per block of [`forcing_dots`] (two AVX2 registers, four SSE2 ones).
pub(crate) const LANES: usize = 8;

/// `out[i] = phi . w_i[lo..lo + phi.len()]` for every DoF at once, from the weights transposed
/// into blocks of [`LANES`] DoFs (`wt[(b * n_basis + j) * LANES + q]` = weight `j` of DoF
/// `b * LANES + q`, zero for padding). Per DoF the order of operations is that of a dot product
/// with four accumulators over chunks of four and a tail, `(a0 + a1) + (a2 + a3) + tail`:
/// vectorised across DoFs, each lane rounds exactly as the scalar loop would.
#[inline(always)]
pub(crate) fn forcing_dots(phi: &[f64], wt: &[f64], n_basis: usize, lo: usize, out: &mut [f64]) {
    forcing_dots_scaled(phi, wt, n_basis, lo, None, out)
}

/// [`forcing_dots`], each result then multiplied by `scale[i]` when given (the same
/// bits as multiplying afterwards, without storing and reloading the dot products).
#[inline(always)]
pub(crate) fn forcing_dots_scaled(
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

/// The sums of the windows' exponentials (the evaluations of `rows` whose activations are in
/// `args`; 0 for the others), each in index order as `Basis::normalize_window` sums them, four
/// windows at a time: four independent chains of additions instead of one.
#[inline]
pub(crate) fn window_sums(args: &[f64], rows: &[(usize, usize, Option<usize>)], sums: &mut [f64]) {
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

/// The weights (row-major `n x n_basis`) in the blocked transposed layout of [`forcing_dots`].
pub(crate) fn transpose_weights(w: &[f64], n: usize, n_basis: usize, wt: &mut Vec<f64>) {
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
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// [`forcing_dots`] as a kernel, to run it on both paths of the dispatch.
    struct Dots<'a> {
        phi: &'a [f64],
        wt: &'a [f64],
        nb: usize,
        lo: usize,
        out: &'a mut [f64],
    }

    impl crate::simd::Kernel for Dots<'_> {
        type Output = ();
        #[inline(always)]
        fn run(self) {
            forcing_dots(self.phi, self.wt, self.nb, self.lo, self.out)
        }
    }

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
                    crate::dmp::Basis::scale_window(&mut scaled, sums[k]);
                    crate::dmp::Basis::normalize_window(&mut win);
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
                        let k = Dots {
                            phi: &phi,
                            wt: &wt,
                            nb,
                            lo,
                            out: &mut a,
                        };
                        crate::simd::dispatch(k);
                        crate::simd::with_scalar(|| {
                            crate::simd::dispatch(Dots {
                                phi: &phi,
                                wt: &wt,
                                nb,
                                lo,
                                out: &mut b,
                            })
                        });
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
}
