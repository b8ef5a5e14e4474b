//! A matrix function of Roger's rational form, `Q(s) = A0 + A1 s + A2 s² + Σ_j A_{2+j} s/(s + γ_j)`
//! (s = ik): what a model may give as its aerodynamics (`Aero::Rational`) and what Roger's fit
//! (`rfa`) returns. The type lives here, with the aerodynamics; the fitters build it.

use nalgebra::DMatrix;
use num_complex::Complex64;
use serde::Serialize;

use crate::error::FitError;

/// Two lags closer than this (relative) are "duplicates": their columns are nearly parallel.
const LAG_DISTINCT_RTOL: f64 = 1e-6;

/// A fitted Roger approximation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RationalApprox {
    /// Lags γ_j (in reduced frequency).
    pub gammas: Vec<f64>,
    /// `[A0, A1, A2, A3, ..., A_{2+n_l}]`, each `rows × cols`.
    #[serde(serialize_with = "serialize_matrices")]
    pub coefficients: Vec<DMatrix<f64>>,
}

/// The matrices as nested rows (for JSON).
fn serialize_matrices<S: serde::Serializer>(m: &[DMatrix<f64>], s: S) -> Result<S::Ok, S::Error> {
    let nested: Vec<Vec<Vec<f64>>> = m
        .iter()
        .map(|m| {
            (0..m.nrows())
                .map(|i| m.row(i).iter().copied().collect())
                .collect()
        })
        .collect();
    nested.serialize(s)
}

impl RationalApprox {
    /// Validates: lags positive and distinct, `n_l + 3` coefficient matrices of one shape, all
    /// finite.
    pub fn new(gammas: Vec<f64>, coefficients: Vec<DMatrix<f64>>) -> Result<Self, FitError> {
        validate_lags(&gammas)?;
        let bad = |value: String, expected: String| FitError::InvalidSetting {
            field: "coefficients".into(),
            value,
            expected,
        };
        if coefficients.len() != gammas.len() + 3 {
            return Err(bad(
                format!("{} matrices", coefficients.len()),
                format!("A0, A1, A2 and one per lag ({})", gammas.len() + 3),
            ));
        }
        let shape = coefficients[0].shape();
        if shape.0 == 0 || shape.1 == 0 || coefficients.iter().any(|c| c.shape() != shape) {
            return Err(bad(
                "matrices of different shapes".into(),
                "one shape".into(),
            ));
        }
        if coefficients
            .iter()
            .any(|c| c.iter().any(|v| !v.is_finite()))
        {
            return Err(bad(
                "a non-finite coefficient".into(),
                "finite coefficients".into(),
            ));
        }
        Ok(Self {
            gammas,
            coefficients,
        })
    }

    /// Number of lags n_l.
    pub fn n_lags(&self) -> usize {
        self.gammas.len()
    }

    /// `A0`, `A1`, `A2`.
    pub fn a(&self, c: usize) -> &DMatrix<f64> {
        &self.coefficients[c]
    }

    /// Evaluates the approximation at `s` (complex Laplace variable in reduced form).
    pub fn eval_s(&self, s: Complex64) -> DMatrix<Complex64> {
        let mut out = self.coefficients[0].map(|x| Complex64::new(x, 0.0));
        let basis = std::iter::once(s)
            .chain(std::iter::once(s * s))
            .chain(self.gammas.iter().map(|&g| s / (s + g)));
        for (c, phi) in basis.enumerate() {
            out += self.coefficients[c + 1].map(|x| Complex64::new(x, 0.0)) * phi;
        }
        out
    }

    /// Evaluates at `s = ik`.
    pub fn eval(&self, k: f64) -> DMatrix<Complex64> {
        self.eval_s(Complex64::new(0.0, k))
    }
}

/// Checks that every lag is finite and positive and that no two are equal.
pub fn validate_lags(gammas: &[f64]) -> Result<(), FitError> {
    for (j, &g) in gammas.iter().enumerate() {
        if !(g.is_finite() && g > 0.0) {
            return Err(FitError::InvalidSetting {
                field: format!("gammas[{j}]"),
                value: format!("{g:?}"),
                expected: "a finite lag > 0 (a lag <= 0 is an unstable or static pole)".into(),
            });
        }
    }
    for i in 0..gammas.len() {
        for j in 0..i {
            if (gammas[i] - gammas[j]).abs() <= LAG_DISTINCT_RTOL * gammas[i].max(gammas[j]) {
                return Err(FitError::InvalidSetting {
                    field: format!("gammas[{i}]"),
                    value: gammas[i].to_string(),
                    expected: format!("distinct lags (it repeats gammas[{j}] = {})", gammas[j]),
                });
            }
        }
    }
    Ok(())
}
