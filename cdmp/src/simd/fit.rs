//! The forcing fit's kernels: the ridge normal equations accumulated over the design matrix's
//! windows, and the residual of a fit. Plain code run through [`super::dispatch`]: per element
//! the same operations in the same order on both paths, so the AVX2 copy gives the scalar
//! copy's bits (`fit_paths_agree_bit_for_bit` below).

/// The design matrix of the fit, one row per sample, each nonzero on a window of consecutive
/// basis functions only: row `i` holds `vals[off[i]..off[i + 1]]` from column `lo[i]`.
pub(crate) struct Rows {
    /// First nonzero column of every row.
    pub lo: Vec<usize>,
    /// Offsets of every row's values in `vals` (`rows + 1` entries).
    pub off: Vec<usize>,
    /// The rows' values, one after the other.
    pub vals: Vec<f64>,
}

impl Rows {
    /// Row `i`: its first column and its values.
    #[inline(always)]
    pub fn row(&self, i: usize) -> (usize, &[f64]) {
        (self.lo[i], &self.vals[self.off[i]..self.off[i + 1]])
    }
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.lo.len()
    }
}

/// `Phi^T Phi` (row-major, `nb x nb`) and `Phi^T f_d` for every DoF (`bf[d * nb + j]`).
struct Normal<'a> {
    rows: &'a Rows,
    f: &'a [Vec<f64>],
    nb: usize,
    af: &'a mut [f64],
    bf: &'a mut [f64],
}

impl super::Kernel for Normal<'_> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let Normal {
            rows,
            f,
            nb,
            af,
            bf,
        } = self;
        for i in 0..rows.len() {
            let (lo, vals) = rows.row(i);
            let m = vals.len();
            // the upper triangle only: element (p, q) gets v_p v_q, the same product as (q, p)
            for p in 0..m {
                let vp = vals[p];
                let start = (lo + p) * nb + lo + p;
                let row = &mut af[start..start + m - p];
                for (a, &vq) in row.iter_mut().zip(&vals[p..]) {
                    *a += vp * vq;
                }
            }
            for (d, fd) in f.iter().enumerate() {
                let fi = fd[i];
                let b = &mut bf[d * nb + lo..d * nb + lo + m];
                for (b, &v) in b.iter_mut().zip(vals) {
                    *b += v * fi;
                }
            }
        }
        // the lower triangle: the same sums, in the same order
        for p in 0..nb {
            for q in 0..p {
                af[p * nb + q] = af[q * nb + p];
            }
        }
    }
}

/// Accumulates the normal equations of `rows` against the targets `f[dof][sample]` into `af`
/// (`nb x nb`, zeroed) and `bf` (`f.len() x nb`, zeroed), at the CPU's level.
pub(crate) fn normal_equations(
    rows: &Rows,
    f: &[Vec<f64>],
    nb: usize,
    af: &mut [f64],
    bf: &mut [f64],
) {
    super::dispatch(Normal {
        rows,
        f,
        nb,
        af,
        bf,
    })
}

/// The sum of squared residuals `sum_i (Phi_i . w_d - f_d[i])^2` of every DoF.
struct Residuals<'a> {
    rows: &'a Rows,
    f: &'a [Vec<f64>],
    /// Weights transposed into blocks of four DoFs: `wt[(b * nb + j) * 4 + q]` = weight `j` of
    /// DoF `4 b + q` (0 for padding).
    wt: &'a [f64],
    nb: usize,
    out: &'a mut [f64],
}

impl super::Kernel for Residuals<'_> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let Residuals {
            rows,
            f,
            wt,
            nb,
            out,
        } = self;
        out.fill(0.0);
        for (b, out) in out.chunks_mut(4).enumerate() {
            let block = &wt[b * nb * 4..(b + 1) * nb * 4];
            let fb = &f[b * 4..b * 4 + out.len()];
            let mut ss = [0.0f64; 4];
            for i in 0..rows.len() {
                let (lo, vals) = rows.row(i);
                // four DoFs' dot products at once, each summed in column order
                let mut pred = [0.0f64; 4];
                for (j, &v) in vals.iter().enumerate() {
                    let w: &[f64; 4] = block[(lo + j) * 4..(lo + j + 1) * 4]
                        .try_into()
                        .expect("a block row holds four values");
                    for q in 0..4 {
                        pred[q] += v * w[q];
                    }
                }
                for (q, fd) in fb.iter().enumerate() {
                    let r = pred[q] - fd[i];
                    ss[q] += r * r;
                }
            }
            out.copy_from_slice(&ss[..out.len()]);
        }
    }
}

/// The sum of squared residuals of every DoF of the weights `w` (row-major `nd x nb`), at the
/// CPU's level.
pub(crate) fn squared_residuals(rows: &Rows, f: &[Vec<f64>], w: &[f64], nb: usize) -> Vec<f64> {
    let nd = f.len();
    let blocks = nd.div_ceil(4);
    let mut wt = vec![0.0; blocks * nb * 4];
    for d in 0..nd {
        let (b, q) = (d / 4, d % 4);
        for j in 0..nb {
            wt[(b * nb + j) * 4 + q] = w[d * nb + j];
        }
    }
    let mut out = vec![0.0; nd];
    super::dispatch(Residuals {
        rows,
        f,
        wt: &wt,
        nb,
        out: &mut out,
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(nb: usize, ns: usize, seed: &mut u64) -> (Rows, Vec<Vec<f64>>) {
        let mut next = || {
            *seed ^= *seed << 13;
            *seed ^= *seed >> 7;
            *seed ^= *seed << 17;
            (*seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (mut lo, mut off, mut vals) = (Vec::new(), vec![0], Vec::new());
        for i in 0..ns {
            let l = (i * nb / ns).min(nb - 1);
            let m = (3 + i % 9).min(nb - l);
            lo.push(l);
            vals.extend((0..m).map(|_| next()));
            off.push(vals.len());
        }
        let f = (0..3).map(|_| (0..ns).map(|_| next()).collect()).collect();
        (Rows { lo, off, vals }, f)
    }

    #[test]
    fn the_normal_equations_are_the_dense_products() {
        let (nb, ns) = (12, 80);
        let (r, f) = rows(nb, ns, &mut 7);
        let (mut af, mut bf) = (vec![0.0; nb * nb], vec![0.0; 3 * nb]);
        normal_equations(&r, &f, nb, &mut af, &mut bf);
        let mut dense = vec![0.0; ns * nb];
        for i in 0..ns {
            let (lo, v) = r.row(i);
            dense[i * nb + lo..i * nb + lo + v.len()].copy_from_slice(v);
        }
        for p in 0..nb {
            for q in 0..nb {
                let a: f64 = (0..ns).map(|i| dense[i * nb + p] * dense[i * nb + q]).sum();
                assert!((af[p * nb + q] - a).abs() < 1e-12, "({p}, {q})");
            }
            for (d, fd) in f.iter().enumerate() {
                let b: f64 = (0..ns).map(|i| dense[i * nb + p] * fd[i]).sum();
                assert!((bf[d * nb + p] - b).abs() < 1e-12);
            }
        }
        let w: Vec<f64> = (0..3 * nb).map(|k| (k as f64 * 0.37).sin()).collect();
        let ss = squared_residuals(&r, &f, &w, nb);
        for d in 0..3 {
            let s: f64 = (0..ns)
                .map(|i| {
                    let p: f64 = (0..nb).map(|j| dense[i * nb + j] * w[d * nb + j]).sum();
                    (p - f[d][i]).powi(2)
                })
                .sum();
            assert!((ss[d] - s).abs() < 1e-12 * s.max(1.0));
        }
    }

    #[test]
    fn fit_paths_agree_bit_for_bit() {
        let nb = 50;
        let (r, f) = rows(nb, 2001, &mut 99);
        let run = || {
            let (mut af, mut bf) = (vec![0.0; nb * nb], vec![0.0; 3 * nb]);
            normal_equations(&r, &f, nb, &mut af, &mut bf);
            let w: Vec<f64> = bf.iter().map(|b| b * 1e-3).collect();
            (af, bf, squared_residuals(&r, &f, &w, nb))
        };
        let fast = run();
        let scalar = crate::simd::with_scalar(run);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&fast.0), bits(&scalar.0));
        assert_eq!(bits(&fast.1), bits(&scalar.1));
        assert_eq!(bits(&fast.2), bits(&scalar.2));
    }
}
