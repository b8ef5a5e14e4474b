//! Static divergence: `(K − ½ρU² A0) q = 0` with `A0 = Re Q(0)` (or a realization's A0).

use nalgebra::DMatrix;

use super::DivergencePoint;
use crate::error::{LinalgError, StabilityError};
use crate::linalg::{eigenvalues_real, generalized_eigenvalues};
use crate::system::AeroelasticSystem;

/// Relative size of an imaginary part below which an eigenvalue is taken as real: round-off of
/// a Schur decomposition is a few ulps times the matrix norm.
const REAL_ROOT_RTOL: f64 = 1e-9;

/// A generalized eigenvalue pair `(α, β)` with both below this fraction of its pencil's norms
/// is undetermined (a singular pencil: a rigid-body mode without aerodynamic stiffness).
const SINGULAR_PENCIL_RTOL: f64 = 1e-10;

/// All static divergence speeds of `system`: `U² = 1/μ` for each real positive eigenvalue μ of
/// `½ρ A0 v = μ K v`, `A0 = Re Q(0)`, sorted ascending. Independent of any speed sweep.
///
/// For the typical section this is the closed form `U_D² = k_θ / (2πρb²(½ + a))`
/// (no divergence when the elastic axis is at or ahead of the quarter chord, `a <= −½`).
///
/// ```
/// let m = fluttersim::Model::from_json_str(r#"{"name": "s", "section": {"semichord": 1.0,
///     "a": -0.2, "x_theta": 0.1, "mass_ratio": 20.0, "r2": 0.24, "omega_h": 0.4,
///     "omega_theta": 1.0}, "air": {"density": 1.0}, "aero": {"theodorsen": "exact"}}"#, "hp.json").unwrap();
/// let d = fluttersim::stability::divergence::divergence_speeds(m.system()).unwrap();
/// let k_theta = m.section().unwrap().k_theta; // μπρb²·r²b²·ω_θ² = 20π·0.24
/// let closed = (k_theta / (2.0 * std::f64::consts::PI * 0.3)).sqrt(); // √8 = 2.828…
/// assert!((d[0].speed - closed).abs() < 1e-12 && (closed - 8f64.sqrt()).abs() < 1e-12);
/// ```
///
/// ## References
/// - Hodges & Pierce (2011) §3.1 (divergence of a typical section).
pub fn divergence_speeds(
    system: &AeroelasticSystem,
) -> Result<Vec<DivergencePoint>, StabilityError> {
    divergence_of(
        system.structure().stiffness(),
        &system.q0(),
        system.density(),
    )
}

/// Divergence speeds of `K − ½ρU² A0`: every real positive μ of the pencil `(½ρA0, K)`, as
/// `U = 1/√μ`, ascending (a double root appears twice). With K invertible the eigenvalues of
/// `K⁻¹·½ρA0`; with rigid-body modes (K singular) the generalized eigenvalues, dropping the
/// infinite ones (a rigid mode with aerodynamic stiffness: U = 0) and the undetermined ones (a
/// rigid mode without).
#[allow(non_snake_case)]
pub fn divergence_of(
    K: &DMatrix<f64>,
    A0: &DMatrix<f64>,
    density: f64,
) -> Result<Vec<DivergencePoint>, StabilityError> {
    let A = A0 * (0.5 * density);
    let n = K.nrows();
    let ctx = || "the static divergence problem".to_string();
    if A.iter().chain(K.iter()).any(|v| !v.is_finite()) {
        return Err(LinalgError::EigenNotConverged {
            size: n,
            context: format!("{} (a non-finite entry)", ctx()),
        }
        .into());
    }
    let kinv = {
        let sv = K.clone().singular_values();
        let (smax, smin) = (sv.max(), sv.min());
        (smin > 1e-12 * smax)
            .then(|| K.clone().try_inverse())
            .flatten()
    };
    let mu: Vec<f64> = match kinv {
        Some(Kinv) => {
            let m = Kinv * &A;
            let scale = m.norm().max(f64::MIN_POSITIVE);
            eigenvalues_real(&m, ctx)?
                .into_iter()
                .filter(|e| e.im.abs() <= REAL_ROOT_RTOL * scale && e.re > 1e-14 * scale)
                .map(|e| e.re)
                .collect()
        }
        None => {
            if n == 0 {
                return Err(LinalgError::Singular {
                    what: "structural stiffness".into(),
                    context: ctx(),
                }
                .into());
            }
            let (na, nk) = (
                A.norm().max(f64::MIN_POSITIVE),
                K.norm().max(f64::MIN_POSITIVE),
            );
            generalized_eigenvalues(&A, K, ctx)?
                .into_iter()
                .filter(|(a, b)| {
                    a.norm() > SINGULAR_PENCIL_RTOL * na || b.norm() > SINGULAR_PENCIL_RTOL * nk
                })
                .filter(|(_, b)| b.norm() > SINGULAR_PENCIL_RTOL * nk)
                .map(|(a, b)| a / b)
                .filter(|l| {
                    l.im.abs() <= REAL_ROOT_RTOL * l.norm().max(f64::MIN_POSITIVE) && l.re > 0.0
                })
                .map(|l| l.re)
                .collect()
        }
    };
    let mut out: Vec<DivergencePoint> = mu
        .into_iter()
        .map(|m| DivergencePoint {
            speed: 1.0 / m.sqrt(),
        })
        .collect();
    out.sort_by(|a, b| a.speed.total_cmp(&b.speed));
    Ok(out)
}
