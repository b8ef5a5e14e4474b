//! Static divergence: `(K − ½ρU² Q(0)) q = 0`.

use nalgebra::DMatrix;

use super::DivergencePoint;
use crate::error::{LinalgError, StabilityError};
use crate::linalg::eigenvalues_real;
use crate::model::Model;

/// Relative size of an imaginary part below which an eigenvalue of `K⁻¹·½ρQ(0)` is taken as
/// real: round-off of a Schur decomposition is a few ulps times the matrix norm.
const REAL_ROOT_RTOL: f64 = 1e-9;

/// All static divergence speeds: `U² = 1/e` for each real positive eigenvalue `e` of
/// `K⁻¹ · ½ρ Re Q(0)`, sorted ascending. Independent of the speed sweep.
///
/// For the typical section this is the closed form `U_D² = k_θ / (2πρb²(½ + a))`
/// (no divergence when the elastic axis is at or ahead of the quarter chord, `a <= −½`).
///
/// ```
/// let m = fluttersim::Model::from_json_str(r#"{"name": "s", "section": {"semichord": 1.0,
///     "a": -0.2, "x_theta": 0.1, "mass_ratio": 20.0, "r2": 0.24, "omega_h": 0.4,
///     "omega_theta": 1.0}, "air": {"density": 1.0}, "aero": {"theodorsen": "exact"}}"#, "hp.json").unwrap();
/// let d = fluttersim::stability::divergence::divergence_speeds(&m).unwrap();
/// let k_theta = m.section.k_theta; // μπρb²·r²b²·ω_θ² = 20π·0.24
/// let closed = (k_theta / (2.0 * std::f64::consts::PI * 0.3)).sqrt(); // √8 = 2.828…
/// assert!((d[0].speed - closed).abs() < 1e-12 && (closed - 8f64.sqrt()).abs() < 1e-12);
/// ```
///
/// ## References
/// - Hodges & Pierce (2011) §3.1 (divergence of a typical section).
#[allow(non_snake_case)]
pub fn divergence_speeds(model: &Model) -> Result<Vec<DivergencePoint>, StabilityError> {
    let K = &model.structure.stiffness;
    let Kinv = K
        .clone()
        .try_inverse()
        .ok_or_else(|| LinalgError::Singular {
            what: "structural stiffness".into(),
            context: "the static divergence problem".into(),
        })?;
    let q0: DMatrix<f64> = model.aero.q(0.0).map(|z| z.re);
    let m = Kinv * q0 * (0.5 * model.density);
    let scale = m.norm().max(f64::MIN_POSITIVE);
    let mut out: Vec<DivergencePoint> =
        eigenvalues_real(m, || "the static divergence problem".into())?
            .into_iter()
            .filter(|e| e.re > 0.0 && e.im.abs() <= REAL_ROOT_RTOL * scale && e.re > 1e-14 * scale)
            .map(|e| DivergencePoint {
                speed: 1.0 / e.re.sqrt(),
            })
            .collect();
    out.sort_by(|a, b| a.speed.total_cmp(&b.speed));
    Ok(out)
}
