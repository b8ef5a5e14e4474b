//! A small dense complex LU for the sweep's continuation: faer's partial-pivoting
//! factorization, kept in one column-major array, with forward and back substitution of our
//! own for one right-hand side at a time.
//!
//! The continuation solves with one factorization of T(σ) (n×n, n the modes: 50 on Goland's
//! wing) two to five times per root and speed, each time for one vector. faer's blocked
//! triangular solves are built for many right-hand sides: for one vector of 50 they cost about
//! two thirds of the factorization itself (perf of the 1000-speed sweep, 2026-12-25). The plain
//! column-oriented loops below do the n² multiply-adds of a solve and nothing else.
//!
//! `P A = L U` with `L` unit lower triangular and `U` upper triangular stored in one array
//! (real and imaginary parts apart: the substitutions then vectorize, 2026-12-25, issue 29);
//! `(P b)[i] = b[perm[i]]`.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::lu::partial_pivoting::factor::{lu_in_place, lu_in_place_scratch};
use faer::{Mat, Par};
use num_complex::Complex64;

/// The LU factorization of a square complex matrix.
#[derive(Debug, Clone)]
pub struct ComplexLu {
    n: usize,
    /// L below the diagonal (unit diagonal implied) and U on and above it, column-major: the
    /// real parts here, the imaginary parts in `im` (split, so that the substitutions' complex
    /// multiply-adds run as plain f64 loops the compiler vectorizes).
    re: Vec<f64>,
    im: Vec<f64>,
    /// Row `i` of `P A` is row `perm[i]` of `A`.
    perm: Vec<usize>,
}

/// `y -= l · s` on split real and imaginary parts, each entry exactly as `num_complex`'s
/// `y - l * s` (the same products and sums, in the same order: bit for bit).
#[inline]
fn axpy_neg(yr: &mut [f64], yi: &mut [f64], lr: &[f64], li: &[f64], s: Complex64) {
    for (((yr, yi), lr), li) in yr.iter_mut().zip(yi.iter_mut()).zip(lr).zip(li) {
        *yr -= lr * s.re - li * s.im;
        *yi -= lr * s.im + li * s.re;
    }
}

impl ComplexLu {
    /// Factors `a` (square; consumed). A singular matrix factors without error: its solves
    /// then return entries that are not finite, which the caller checks.
    pub fn new(mut a: Mat<Complex64>) -> Self {
        let n = a.nrows();
        assert_eq!(n, a.ncols(), "ComplexLu of a non-square matrix");
        let mut perm = vec![0usize; n];
        let mut perm_inv = vec![0usize; n];
        let mut buffer = MemBuffer::new(lu_in_place_scratch::<usize, Complex64>(
            n,
            n,
            Par::Seq,
            Default::default(),
        ));
        lu_in_place(
            a.as_mut(),
            &mut perm,
            &mut perm_inv,
            Par::Seq,
            MemStack::new(&mut buffer),
            Default::default(),
        );
        let mut re = Vec::with_capacity(n * n);
        let mut im = Vec::with_capacity(n * n);
        for j in 0..n {
            re.extend((0..n).map(|i| a[(i, j)].re));
            im.extend((0..n).map(|i| a[(i, j)].im));
        }
        Self { n, re, im, perm }
    }

    /// The order n.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Entry (i, j) of the stored factors.
    fn at(&self, i: usize, j: usize) -> Complex64 {
        let k = j * self.n + i;
        Complex64::new(self.re[k], self.im[k])
    }

    /// Rows `rows` of column `j` of the stored factors, real and imaginary parts.
    fn col(&self, j: usize, rows: std::ops::Range<usize>) -> (&[f64], &[f64]) {
        let (a, b) = (j * self.n + rows.start, j * self.n + rows.end);
        (&self.re[a..b], &self.im[a..b])
    }

    /// Solves `A x = b` (`b.len() == n`), returning x.
    pub fn solve(&self, b: &[Complex64]) -> Vec<Complex64> {
        let n = self.n;
        assert_eq!(
            b.len(),
            n,
            "ComplexLu::solve: right-hand side of the wrong length"
        );
        let mut yr: Vec<f64> = self.perm.iter().map(|&p| b[p].re).collect();
        let mut yi: Vec<f64> = self.perm.iter().map(|&p| b[p].im).collect();
        // L y = P b, column by column.
        for j in 0..n {
            let yj = Complex64::new(yr[j], yi[j]);
            let (lr, li) = self.col(j, j + 1..n);
            axpy_neg(&mut yr[j + 1..], &mut yi[j + 1..], lr, li, yj);
        }
        // U x = y, column by column from the last.
        for j in (0..n).rev() {
            let xj = Complex64::new(yr[j], yi[j]) / self.at(j, j);
            yr[j] = xj.re;
            yi[j] = xj.im;
            let (ur, ui) = self.col(j, 0..j);
            axpy_neg(&mut yr[..j], &mut yi[..j], ur, ui, xj);
        }
        yr.into_iter()
            .zip(yi)
            .map(|(r, i)| Complex64::new(r, i))
            .collect()
    }

    /// Solves `Aᴴ z = v` (`v.len() == n`), returning z: `Uᴴ w = v`, `Lᴴ u = w`, `z = Pᵀ u`.
    pub fn solve_adjoint(&self, v: &[Complex64]) -> Vec<Complex64> {
        let n = self.n;
        assert_eq!(
            v.len(),
            n,
            "ComplexLu::solve_adjoint: right-hand side of the wrong length"
        );
        let mut w = v.to_vec();
        // Uᴴ w = v: row j of Uᴴ is column j of U, conjugated.
        for j in 0..n {
            let s: Complex64 = (0..j).map(|i| self.at(i, j).conj() * w[i]).sum();
            w[j] = (w[j] - s) / self.at(j, j).conj();
        }
        // Lᴴ u = w, from the last row.
        for j in (0..n).rev() {
            let s: Complex64 = (j + 1..n).map(|i| self.at(i, j).conj() * w[i]).sum();
            w[j] -= s;
        }
        let mut z = vec![Complex64::new(0.0, 0.0); n];
        for (i, &p) in self.perm.iter().enumerate() {
            z[p] = w[i];
        }
        z
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::linalg::solvers::Solve;

    /// A deterministic complex matrix with entries in [-1, 1] (an LCG), made to need pivoting
    /// by a small leading diagonal.
    fn matrix(n: usize, seed: u64) -> Mat<Complex64> {
        let mut s = seed;
        let mut next = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut m = Mat::<Complex64>::from_fn(n, n, |_, _| Complex64::new(next(), next()));
        m[(0, 0)] *= 1e-6;
        m
    }

    /// Both solves leave residuals at round-off (‖A x − b‖ ≤ 1e-13 ‖A‖ ‖x‖; measured 2e-16 ×
    /// n-ish) and equal faer's own solves to 1e-12 (relative; measured 1e-15), on sizes from
    /// 1 to 60.
    #[test]
    fn solves_equal_faers_and_leave_round_off_residuals() {
        const RESIDUAL_RTOL: f64 = 1e-13;
        const FAER_RTOL: f64 = 1e-12;
        for (k, n) in [1usize, 2, 3, 7, 24, 50, 60].into_iter().enumerate() {
            let a = matrix(n, 17 + k as u64);
            let b: Vec<Complex64> = (0..n)
                .map(|i| Complex64::new(i as f64 - 1.5, 0.5 + i as f64 * 0.25))
                .collect();
            let lu = ComplexLu::new(a.clone());
            assert_eq!(lu.n(), n);
            let norm = |v: &[Complex64]| v.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
            let an = a.norm_l2();
            let bm = Mat::<Complex64>::from_fn(n, 1, |i, _| b[i]);
            let fl = a.partial_piv_lu();
            for adjoint in [false, true] {
                let (x, reference) = if adjoint {
                    (lu.solve_adjoint(&b), fl.solve_adjoint(&bm))
                } else {
                    (lu.solve(&b), fl.solve(&bm))
                };
                let xm = Mat::<Complex64>::from_fn(n, 1, |i, _| x[i]);
                let ax = if adjoint { a.adjoint() * &xm } else { &a * &xm };
                let r: Vec<Complex64> = (0..n).map(|i| ax[(i, 0)] - b[i]).collect();
                assert!(
                    norm(&r) <= RESIDUAL_RTOL * an * norm(&x),
                    "n = {n}, adjoint {adjoint}: residual {:.2e}",
                    norm(&r) / (an * norm(&x))
                );
                let d: Vec<Complex64> = (0..n).map(|i| x[i] - reference[(i, 0)]).collect();
                assert!(
                    norm(&d) <= FAER_RTOL * norm(&x),
                    "n = {n}, adjoint {adjoint}: {:.2e} from faer",
                    norm(&d) / norm(&x)
                );
            }
        }
    }

    /// A singular matrix factors; its solve is not finite (what the continuation checks).
    #[test]
    fn a_singular_matrix_gives_non_finite_solves() {
        let a = Mat::<Complex64>::zeros(3, 3);
        let lu = ComplexLu::new(a);
        let x = lu.solve(&[Complex64::new(1.0, 0.0); 3]);
        assert!(x.iter().any(|z| !(z.re.is_finite() && z.im.is_finite())));
    }
}
