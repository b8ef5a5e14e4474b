//! Small dense linear-algebra helpers over nalgebra, with failures as typed errors.

use nalgebra::{DMatrix, Schur};
use num_complex::Complex64;

use crate::error::LinalgError;

/// Schur iterations allowed per eigenvalue before the solver is declared not converged
/// (LAPACK's xHSEQR uses 30 per eigenvalue; twice that leaves room for clustered roots).
const SCHUR_ITERATIONS_PER_EIGENVALUE: usize = 60;

/// Eigenvalues of a complex square matrix (complex Schur form).
pub fn eigenvalues_complex(
    m: DMatrix<Complex64>,
    context: impl Fn() -> String,
) -> Result<Vec<Complex64>, LinalgError> {
    let n = m.nrows();
    if m.iter().any(|z| !(z.re.is_finite() && z.im.is_finite())) {
        return Err(LinalgError::EigenNotConverged {
            size: n,
            context: format!("{} (the matrix has a non-finite entry)", context()),
        });
    }
    let schur = Schur::try_new(m, f64::EPSILON, SCHUR_ITERATIONS_PER_EIGENVALUE * n.max(1))
        .ok_or_else(|| LinalgError::EigenNotConverged {
            size: n,
            context: context(),
        })?;
    let (_, t) = schur.unpack();
    Ok((0..n).map(|i| t[(i, i)]).collect())
}

/// Eigenvalues of a real square matrix (real Schur form), as complex numbers.
pub fn eigenvalues_real(
    m: DMatrix<f64>,
    context: impl Fn() -> String,
) -> Result<Vec<Complex64>, LinalgError> {
    let n = m.nrows();
    if m.iter().any(|z| !z.is_finite()) {
        return Err(LinalgError::EigenNotConverged {
            size: n,
            context: format!("{} (the matrix has a non-finite entry)", context()),
        });
    }
    let schur = Schur::try_new(m, f64::EPSILON, SCHUR_ITERATIONS_PER_EIGENVALUE * n.max(1))
        .ok_or_else(|| LinalgError::EigenNotConverged {
            size: n,
            context: context(),
        })?;
    Ok(schur.complex_eigenvalues().iter().copied().collect())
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
