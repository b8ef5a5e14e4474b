//! Dense linear-algebra helpers, with failures as typed errors. Every eigenvalue computation of
//! the crate goes through here, with an iteration cap: nalgebra's Schur form for small matrices
//! (fastest below ~100 states, measured 14 µs at 12 states against faer's 41 µs), faer above
//! (1.8× nalgebra at 300 states, and eigenvectors) and whenever nalgebra's iteration does not
//! converge within its cap (it has no exceptional shifts: a state-space matrix at vanishing
//! speed, whose lag roots cluster n-fold near zero, stalls it at 24 states and more).
//! Complex matrices up to that size go to a lean Hessenberg QR of our own (`linalg/hqr.rs`: the
//! eigenvalues only, no allocation per iteration), which p-k's small companion matrices call
//! hundreds of times per sweep; real-valued ones stay with nalgebra (see
//! [`eigenvalues_complex`]).

use faer::Mat;
use nalgebra::{DMatrix, Schur};
use num_complex::Complex64;

use crate::error::LinalgError;

mod hqr;
pub mod lu;

/// Schur iterations allowed per eigenvalue before the solver is declared not converged
/// (LAPACK's xHSEQR uses 30 per eigenvalue; twice that leaves room for clustered roots).
const SCHUR_ITERATIONS_PER_EIGENVALUE: usize = 60;

/// Matrices larger than this go to faer (measured crossover of the two, eigenvalues only).
pub const FAER_ABOVE: usize = 96;

fn non_finite(size: usize, context: String) -> LinalgError {
    LinalgError::EigenNotConverged {
        size,
        context: format!("{context} (the matrix has a non-finite entry)"),
    }
}

/// Eigenvalues of a complex square matrix.
pub fn eigenvalues_complex(
    m: DMatrix<Complex64>,
    context: impl Fn() -> String,
) -> Result<Vec<Complex64>, LinalgError> {
    let n = m.nrows();
    if n == 0 {
        // nalgebra's Schur form indexes out of bounds on an empty matrix.
        return Ok(Vec::new());
    }
    if m.iter().any(|z| !(z.re.is_finite() && z.im.is_finite())) {
        return Err(non_finite(n, context()));
    }
    let faer = |m: &DMatrix<Complex64>| {
        let f = Mat::<Complex64>::from_fn(n, n, |i, j| m[(i, j)]);
        f.eigenvalues().map_err(|_| LinalgError::EigenNotConverged {
            size: n,
            context: context(),
        })
    };
    if n > FAER_ABOVE {
        return faer(&m);
    }
    if m.iter().all(|z| z.im == 0.0) {
        // A real matrix (p-k at k = 0, where a root turns static; Nastran's PK form) stays
        // with nalgebra's complex Schur form, as before the Hessenberg QR below: p-k's
        // continuation through a divergence picks among the static roots by their round-off
        // (the QR leaves Im = ±1e-15 where nalgebra has 0, and HA145A c.g. 45 % then warned
        // of a jump between roots; nalgebra's real Schur form instead put the DLM plate's two
        // modes on one root at 279 m/s), so that choice is left exactly as it was.
        return match Schur::try_new(
            m.clone(),
            f64::EPSILON,
            SCHUR_ITERATIONS_PER_EIGENVALUE * n.max(1),
        ) {
            Some(schur) => {
                let (_, t) = schur.unpack();
                Ok((0..n).map(|i| t[(i, i)]).collect())
            }
            None => faer(&m),
        };
    }
    match hqr::eigenvalues(
        m.as_slice().to_vec(),
        n,
        SCHUR_ITERATIONS_PER_EIGENVALUE * n,
    ) {
        Some(values) => Ok(values),
        None => faer(&m),
    }
}

/// Eigenvalues of a real square matrix, as complex numbers.
pub fn eigenvalues_real(
    m: &DMatrix<f64>,
    context: impl Fn() -> String,
) -> Result<Vec<Complex64>, LinalgError> {
    let n = m.nrows();
    if n == 0 {
        // nalgebra's Schur form indexes out of bounds on an empty matrix.
        return Ok(Vec::new());
    }
    if m.iter().any(|z| !z.is_finite()) {
        return Err(non_finite(n, context()));
    }
    let faer = || {
        let f = Mat::<f64>::from_fn(n, n, |i, j| m[(i, j)]);
        f.eigenvalues().map_err(|_| LinalgError::EigenNotConverged {
            size: n,
            context: context(),
        })
    };
    if n > FAER_ABOVE {
        return faer();
    }
    match Schur::try_new(
        m.clone(),
        f64::EPSILON,
        SCHUR_ITERATIONS_PER_EIGENVALUE * n.max(1),
    ) {
        Some(schur) => Ok(schur.complex_eigenvalues().iter().copied().collect()),
        None => faer(),
    }
}

/// Eigenvalues and right eigenvectors (columns) of a real square matrix (faer).
pub fn eigen_real(
    m: &DMatrix<f64>,
    context: impl Fn() -> String,
) -> Result<(Vec<Complex64>, DMatrix<Complex64>), LinalgError> {
    let n = m.nrows();
    if m.iter().any(|z| !z.is_finite()) {
        return Err(non_finite(n, context()));
    }
    let f = Mat::<f64>::from_fn(n, n, |i, j| m[(i, j)]);
    let e = f.eigen().map_err(|_| LinalgError::EigenNotConverged {
        size: n,
        context: context(),
    })?;
    let s = e.S();
    let u = e.U();
    let values = (0..n).map(|i| s[i]).collect();
    let vectors = DMatrix::from_fn(n, n, |i, j| u[(i, j)]);
    Ok((values, vectors))
}

/// The order of the pencil `(A, B)`, or the error for a non-finite entry of either.
fn finite_pencil(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    context: &impl Fn() -> String,
) -> Result<usize, LinalgError> {
    let n = a.nrows();
    if a.iter().chain(b.iter()).any(|z| !z.is_finite()) {
        return Err(non_finite(n, context()));
    }
    Ok(n)
}

/// Generalized eigenvalues of the real pencil `(A, B)`: pairs `(α, β)` with
/// `det(β A − α B) = 0`, so λ = α/β (β = 0: an infinite eigenvalue). faer's QZ.
pub fn generalized_eigenvalues(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    context: impl Fn() -> String,
) -> Result<Vec<(Complex64, Complex64)>, LinalgError> {
    let n = finite_pencil(a, b, &context)?;
    let fa = Mat::<f64>::from_fn(n, n, |i, j| a[(i, j)]);
    let fb = Mat::<f64>::from_fn(n, n, |i, j| b[(i, j)]);
    let g = fa
        .generalized_eigen(&fb)
        .map_err(|_| LinalgError::EigenNotConverged {
            size: n,
            context: context(),
        })?;
    let (sa, sb) = (g.S_a(), g.S_b());
    Ok((0..n).map(|i| (sa[i], sb[i])).collect())
}

/// Relative singular value of `A/‖A‖ − λ B/‖B‖`, at a random λ, below which the pencil is
/// rank-deficient there: its normal rank is below n, the pencil is singular. Round-off of the
/// SVD is a few ε; a regular pencil's smallest singular value at a random λ is far above this.
const NORMAL_RANK_RTOL: f64 = 1e-10;

/// Two perturbed pencils share an eigenvalue (one of the regular part) when the chordal distance
/// of their pairs is below this. Measured: up to 1.5e-15 for the true pairs of the rigid-mode
/// pencils of the divergence tests, 0.71 for the random ones; 1e-8 leaves room for a true
/// eigenvalue that a perturbation makes ill-conditioned.
const SAME_EIGENVALUE_CHORDAL: f64 = 1e-8;

/// Generalized eigenvalue pairs `(α, β)` of the regular part of the real pencil `(A, B)`, which
/// may be singular (`det(A − λB) ≡ 0`: e.g. a rigid mode with neither stiffness nor
/// aerodynamic stiffness). QZ of a singular pencil returns arbitrary values for every pair, not
/// only for the undetermined ones (faer gives β = 0 for all four pairs of a 4×4 pencil with one
/// zero row and column). With normal rank `n − k < n`, the rank-completing perturbation
/// `(A + ‖A‖ U D_A Vᵀ, B + ‖B‖ U D_B Vᵀ)`, `U`, `V` of `k` random columns, is regular and keeps
/// every eigenvalue of the regular part exactly; its other `k + …` eigenvalues depend on `U`,
/// `V`, `D`. The pairs common to two independent perturbations are the regular part's. A
/// regular pencil goes to QZ directly ([`generalized_eigenvalues`]).
///
/// ## References
/// - M. E. Hochstenbach, C. Mehl, B. Plestenjak, *Solving singular generalized eigenvalue
///   problems by a rank-completing perturbation*, SIAM J. Matrix Anal. Appl. 40(3), 2019.
pub fn regular_generalized_eigenvalues(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    context: impl Fn() -> String,
) -> Result<Vec<(Complex64, Complex64)>, LinalgError> {
    let n = finite_pencil(a, b, &context)?;
    let (na, nb) = (a.norm(), b.norm());
    if n == 0 || na == 0.0 || nb == 0.0 {
        // A zero matrix: every pair is (0, β) or (α, 0) or undetermined; QZ says which.
        return generalized_eigenvalues(a, b, context);
    }
    let (a, b) = (a / na, b / nb);
    let mut rng = 0x9e37_79b9_7f4a_7c15_u64;
    let mut next = move || {
        rng ^= rng >> 12;
        rng ^= rng << 25;
        rng ^= rng >> 27;
        (rng.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let rank = (0..2)
        .map(|_| {
            let sv = (&a - &b * (1.0 + next())).singular_values();
            let top = sv.max();
            sv.iter().filter(|s| **s > NORMAL_RANK_RTOL * top).count()
        })
        .max()
        .unwrap_or(n);
    let unscale = |(x, y): (Complex64, Complex64)| (x * na, y * nb);
    if rank == n {
        return Ok(generalized_eigenvalues(&a, &b, context)?
            .into_iter()
            .map(unscale)
            .collect());
    }
    let k = n - rank;
    let mut perturbed = || {
        let u = DMatrix::from_fn(n, k, |_, _| next());
        let v = DMatrix::from_fn(n, k, |_, _| next());
        let da = DMatrix::from_fn(k, k, |i, j| if i == j { next() } else { 0.0 });
        let db = DMatrix::from_fn(k, k, |i, j| if i == j { next() } else { 0.0 });
        generalized_eigenvalues(
            &(&a + &u * da * v.transpose()),
            &(&b + &u * db * v.transpose()),
            &context,
        )
    };
    let (first, second) = (perturbed()?, perturbed()?);
    let chordal = |(x1, y1): (Complex64, Complex64), (x2, y2): (Complex64, Complex64)| {
        let scale = (x1.norm_sqr() + y1.norm_sqr()).sqrt() * (x2.norm_sqr() + y2.norm_sqr()).sqrt();
        (x1 * y2 - x2 * y1).norm() / scale.max(f64::MIN_POSITIVE)
    };
    let mut used = vec![false; second.len()];
    let mut out = Vec::new();
    for p in first {
        let best = (0..second.len())
            .filter(|j| !used[*j])
            .map(|j| (j, chordal(p, second[j])))
            .min_by(|x, y| x.1.total_cmp(&y.1));
        if let Some((j, d)) = best {
            if d < SAME_EIGENVALUE_CHORDAL {
                used[j] = true;
                out.push(unscale(p));
            }
        }
    }
    Ok(out)
}

/// Eigenvalues and eigenvectors of a real symmetric matrix (nalgebra's symmetric QR, capped at
/// 1000 iterations per eigenvalue).
pub fn symmetric_eigen(
    m: DMatrix<f64>,
    context: impl Fn() -> String,
) -> Result<nalgebra::SymmetricEigen<f64, nalgebra::Dyn>, LinalgError> {
    let n = m.nrows();
    if m.iter().any(|z| !z.is_finite()) {
        return Err(non_finite(n, context()));
    }
    nalgebra::SymmetricEigen::try_new(m, f64::EPSILON, 1000 * n.max(1)).ok_or_else(|| {
        LinalgError::EigenNotConverged {
            size: n,
            context: context(),
        }
    })
}

/// Inverse of a complex matrix by LU, or `Singular`.
pub fn inverse_complex(
    m: DMatrix<Complex64>,
    what: &str,
    context: impl Fn() -> String,
) -> Result<DMatrix<Complex64>, LinalgError> {
    m.try_inverse().ok_or_else(|| LinalgError::Singular {
        what: what.into(),
        context: context(),
    })
}

/// Lifts a real matrix to complex.
pub fn to_complex(m: &DMatrix<f64>) -> DMatrix<Complex64> {
    m.map(|x| Complex64::new(x, 0.0))
}

/// Index of the value in `candidates` nearest to `target` (None if empty).
pub fn nearest(candidates: &[Complex64], target: Complex64) -> Option<usize> {
    (0..candidates.len()).min_by(|&i, &j| {
        (candidates[i] - target)
            .norm()
            .total_cmp(&(candidates[j] - target).norm())
    })
}

/// The assignment of rows to distinct columns that minimizes the total cost (rows ≤ columns):
/// `result[i]` is the column of row i. Non-finite costs are treated as very large. The
/// shortest-augmenting-path form of the Hungarian method, O(rows²·cols).
///
/// ```
/// use nalgebra::DMatrix;
/// // The greedy choice (row 0 takes column 0 at cost 1) costs 1 + 10; the optimum is 2 + 2.
/// let cost = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 10.0]);
/// assert_eq!(fluttersim::linalg::assignment(&cost), vec![1, 0]);
/// ```
///
/// ## References
/// - H. W. Kuhn, *The Hungarian method for the assignment problem*, Naval Res. Logist. Q. 2
///   (1955); R. Jonker, A. Volgenant, *A shortest augmenting path algorithm for dense and sparse
///   linear assignment problems*, Computing 38 (1987) 325–340.
pub fn assignment(cost: &DMatrix<f64>) -> Vec<usize> {
    let (n, m) = cost.shape();
    if n == 0 {
        return Vec::new();
    }
    assert!(n <= m, "assignment needs rows <= columns");
    let big = cost
        .iter()
        .filter(|v| v.is_finite())
        .fold(1.0f64, |a, v| a.max(v.abs()))
        * 1e6;
    let c = |i: usize, j: usize| {
        let v = cost[(i, j)];
        if v.is_finite() {
            v
        } else {
            big
        }
    };
    // 1-based potentials u (rows), v (columns); p[j] = row assigned to column j (0 = none).
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; m + 1];
    let mut p = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0;
        let mut minv = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0;
            for j in 1..=m {
                if !used[j] {
                    let cur = c(i0 - 1, j - 1) - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut out = vec![0; n];
    for j in 1..=m {
        if p[j] != 0 {
            out[p[j] - 1] = j - 1;
        }
    }
    out
}

/// A reproducible sequence of numbers in [0, 1) (xorshift64 from `seed`, 53 bits), for the
/// unit tests' random matrices.
#[cfg(test)]
pub(crate) fn uniform_sequence(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force over all injective maps of rows to columns.
    fn brute(cost: &DMatrix<f64>) -> f64 {
        fn rec(cost: &DMatrix<f64>, i: usize, used: &mut Vec<bool>) -> f64 {
            if i == cost.nrows() {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for j in 0..cost.ncols() {
                if !used[j] {
                    used[j] = true;
                    best = best.min(cost[(i, j)] + rec(cost, i + 1, used));
                    used[j] = false;
                }
            }
            best
        }
        rec(cost, 0, &mut vec![false; cost.ncols()])
    }

    #[test]
    fn assignment_is_optimal_on_random_matrices() {
        let mut rnd = uniform_sequence(0x9e37_79b9_7f4a_7c15);
        for (n, m) in [(1, 1), (2, 3), (3, 3), (4, 6), (5, 5), (6, 7)] {
            for _ in 0..20 {
                let cost = DMatrix::from_fn(n, m, |_, _| rnd());
                let a = assignment(&cost);
                let total: f64 = a.iter().enumerate().map(|(i, &j)| cost[(i, j)]).sum();
                let mut cols = a.clone();
                cols.sort_unstable();
                cols.dedup();
                assert_eq!(cols.len(), n, "distinct columns");
                assert!((total - brute(&cost)).abs() < 1e-12, "{n}x{m}");
            }
        }
    }

    #[test]
    fn non_finite_costs_are_avoided() {
        let cost = DMatrix::from_row_slice(2, 2, &[f64::NAN, 1.0, 1.0, f64::INFINITY]);
        assert_eq!(assignment(&cost), vec![1, 0]);
    }

    #[test]
    fn faer_and_nalgebra_agree_on_eigenvalues() {
        let n = FAER_ABOVE + 4;
        let mut uniform = uniform_sequence(0x2545_f491_4f6c_dd1d);
        let m = DMatrix::from_fn(n, n, |_, _| uniform() - 0.5);
        let mut fa = eigenvalues_real(&m, String::new).unwrap();
        let schur = Schur::try_new(m.clone(), f64::EPSILON, 60 * n).expect("converges");
        let mut na: Vec<Complex64> = schur.complex_eigenvalues().iter().copied().collect();
        let key = |z: &Complex64| {
            (z.re * 1e6).round() as i64 * 1_000_000_000 + (z.im * 1e6).round() as i64
        };
        fa.sort_by_key(key);
        na.sort_by_key(key);
        let scale = m.norm();
        for (a, b) in fa.iter().zip(&na) {
            assert!((a - b).norm() < 1e-9 * scale, "{a} {b}");
        }
        let (vals, vecs) = eigen_real(&m, String::new).unwrap();
        let mc = to_complex(&m);
        for (i, l) in vals.iter().enumerate() {
            let v = vecs.column(i);
            assert!((&mc * v - v * *l).norm() < 1e-9 * scale * v.norm());
        }
    }

    #[test]
    fn generalized_eigenvalues_of_a_diagonal_pencil() {
        let a = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![2.0, 3.0, 0.0]));
        let b = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 0.0, 4.0]));
        let mut l: Vec<(f64, f64)> = generalized_eigenvalues(&a, &b, String::new)
            .unwrap()
            .iter()
            .map(|(al, be)| (al.norm(), be.norm()))
            .collect();
        l.sort_by(|x, y| x.0.total_cmp(&y.0));
        // λ = 0 (0/4), 2 (2/1), ∞ (3/0): compare α/β ratios scale-free.
        assert!(l[0].0 < 1e-14 * l[0].1);
        assert!((l[1].0 / l[1].1 - 2.0).abs() < 1e-14);
        assert!(l[2].1 < 1e-14 * l[2].0);
    }
}
