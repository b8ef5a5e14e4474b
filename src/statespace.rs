//! The (n_l + 2)·n-state aeroelastic model of Roger's approximation (seed lecture 001).
//!
//! With `F = ½ρU² Q(s) q`, `s = ik = pb/U` (p the Laplace variable in 1/s) and
//! `Q(s) ≈ A0 + A1 s + A2 s² + Σ A_{2+j} s/(s + γ_j)`:
//!
//! ```text
//! M̄ q̈ + C̄ q̇ + K̄ q + Σ Ā_j x_j = B_f u,        ẋ_j = q̇ − (U/b) γ_j x_j,
//! M̄ = M − ½ρb² A2,   C̄ = C + C_g − ½ρUb A1,   K̄ = K − ½ρU² A0,   Ā_j = −½ρU² A_{2+j},
//! ```
//!
//! where the lag state `x_j = p/(p + Uγ_j/b) q` (so `½ρU² A_{2+j} x_j` is the lag force) and
//! `B_f` maps the inputs (external plunge force, pitch moment) to generalized forces. State
//! order **`[q̇, q, x_1, …, x_nl]`**:
//!
//! ```text
//!     ┌ −M̄⁻¹C̄  −M̄⁻¹K̄  −M̄⁻¹Ā_1 … −M̄⁻¹Ā_nl ┐        ┌ M̄⁻¹B_f ┐
//! A = │   I       0       0     …    0      │    B = │   0    │
//!     │   I       0   −(U/b)γ_1 …    0      │        │   0    │
//!     └   I       0       0     … −(U/b)γ_nl┘        └   0    ┘
//! ```
//!
//! Hysteretic damping `g` has no exact time-domain form; it enters as the viscous
//! `C_g = gK/ω_g` at a chosen frequency ω_g (the same equivalent the p-k method uses), which is
//! `igK` exactly for motion at ω_g. The stability sweep matches ω_g to each mode's own frequency;
//! a simulation uses the critical mode's frequency at its speed.
//!
//! Outputs (rows of `C`, `D`): h (m, positive down), θ (rad, nose-up), ḣ, θ̇, lift L (positive
//! up) and moment M_ea (nose-up), per unit span; the aerodynamic force includes the apparent-mass
//! term `½ρb²A2 q̈`, hence the feed-through `D`.

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::error::{LinalgError, StateSpaceError};
use crate::model::Model;
use crate::rfa::RationalApprox;

/// Names of the outputs, in the order of the rows of `C`.
pub const OUTPUT_NAMES: [&str; 6] = ["h", "theta", "h_dot", "theta_dot", "lift", "moment"];
/// Names of the inputs, in the order of the columns of `B` (the gust column only with a gust).
pub const INPUT_NAMES: [&str; 3] = ["plunge_force", "pitch_moment", "gust_velocity"];

/// A linear time-invariant aeroelastic model at one airspeed: `ẋ = Ax + Bu`, `y = Cx + Du`.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
    /// Airspeed U.
    pub speed: f64,
    /// Degrees of freedom n.
    pub dof: usize,
    /// Lags n_l.
    pub lags: usize,
    /// `M̄⁻¹`, kept for impulse initial conditions (`q̇(0+) = M̄⁻¹ B_f · impulse`).
    pub mass_inverse: DMatrix<f64>,
}

/// Relative size below which `M̄`'s smallest singular value makes it "singular": beyond 1e12
/// the state derivatives lose all digits.
const MASS_CONDITION_LIMIT: f64 = 1e12;

impl StateSpace {
    /// Number of states `(n_l + 2)·n`.
    pub fn states(&self) -> usize {
        self.a.nrows()
    }

    /// Assembles the model at `speed` from the structure of `model` and a fitted `approx` of its
    /// `Q(k)`. `hysteretic_frequency` is ω_g of the module doc (> 0; ignored when g = 0;
    /// `None` leaves hysteretic damping out, as for a static root at zero frequency).
    pub fn assemble(
        model: &Model,
        approx: &RationalApprox,
        speed: f64,
        hysteretic_frequency: Option<f64>,
    ) -> Result<Self, StateSpaceError> {
        Self::assemble_with_gust(model, approx, None, speed, hysteretic_frequency)
    }

    /// As [`StateSpace::assemble`], with a gust input when `gust` (a fit of the gust column
    /// `Q_G(k)`, n×1, with `A1 = A2 = 0`) is given. Writing the gust lag terms with the states
    /// `z_j = (Uγ_j/b)/(p + Uγ_j/b)·(w/U)`, so that no gust rate is needed,
    ///
    /// ```text
    /// F_G = ½ρU (A_G0 + Σ A_G,2+j) w − ½ρU² Σ A_G,2+j z_j,     ż_j = (Uγ_j/b)(w/U − z_j),
    /// ```
    ///
    /// appended after the motion states; the input `gust_velocity` (m/s, up, at the leading
    /// edge) is the last column of `B`.
    #[allow(non_snake_case)]
    pub fn assemble_with_gust(
        model: &Model,
        approx: &RationalApprox,
        gust: Option<&RationalApprox>,
        speed: f64,
        hysteretic_frequency: Option<f64>,
    ) -> Result<Self, StateSpaceError> {
        if !(speed.is_finite() && speed > 0.0) {
            return Err(StateSpaceError::InvalidSpeed { speed });
        }
        let s = &model.structure;
        let n = s.dof();
        if approx.coefficients.len() < 3 || approx.coefficients[0].shape() != (n, n) {
            return Err(StateSpaceError::ShapeMismatch {
                expected: n,
                found: approx.coefficients.first().map_or(0, |m| m.nrows()),
            });
        }
        if let Some(g) = gust {
            if g.coefficients.len() < 3 || g.coefficients[0].shape() != (n, 1) {
                return Err(StateSpaceError::ShapeMismatch {
                    expected: n,
                    found: g.coefficients.first().map_or(0, |m| m.nrows()),
                });
            }
        }
        let nl = approx.n_lags();
        let ng = gust.map_or(0, |g| g.n_lags());
        let b = model.semichord();
        let rho = model.density;
        let qd = 0.5 * rho * speed * speed;
        let mut C = s.damping.clone();
        if let (true, Some(w)) = (s.hysteretic_g > 0.0, hysteretic_frequency) {
            if !(w.is_finite() && w > 0.0) {
                return Err(StateSpaceError::InvalidHystereticFrequency { frequency: w });
            }
            C += &s.stiffness * (s.hysteretic_g / w);
        }
        let Mbar = &s.mass - approx.a(2) * (0.5 * rho * b * b);
        let sv = Mbar.clone().singular_values();
        let (smax, smin) = (sv.max(), sv.min());
        if !(smin > 0.0 && smax / smin < MASS_CONDITION_LIMIT) {
            return Err(StateSpaceError::Linalg(LinalgError::Singular {
                what: format!(
                    "aeroelastic mass M - ½ρb²A2 (condition number {:.3e})",
                    smax / smin.max(f64::MIN_POSITIVE)
                ),
                context: format!("U = {speed:?}"),
            }));
        }
        let Minv = Mbar.try_inverse().ok_or_else(|| LinalgError::Singular {
            what: "aeroelastic mass M - ½ρb²A2".into(),
            context: format!("U = {speed:?}"),
        })?;
        let nm = (nl + 2) * n;
        let ns = nm + ng;
        let Bf = model.input_map();
        let ni = Bf.ncols() + usize::from(gust.is_some());

        // Generalized aerodynamic force as a row block over [state | input]:
        // F_aero = ½ρUbA1 q̇ + ½ρU²A0 q + Σ ½ρU²A_{2+j} x_j + F_G (without the A2 q̈ term).
        let mut Fx = DMatrix::<f64>::zeros(n, ns);
        let mut Fu = DMatrix::<f64>::zeros(n, ni);
        Fx.view_mut((0, 0), (n, n))
            .copy_from(&(approx.a(1) * (0.5 * rho * speed * b)));
        Fx.view_mut((0, n), (n, n)).copy_from(&(approx.a(0) * qd));
        for j in 0..nl {
            Fx.view_mut((0, (2 + j) * n), (n, n))
                .copy_from(&(approx.a(3 + j) * qd));
        }
        if let Some(g) = gust {
            let mut direct = g.a(0).clone();
            for j in 0..ng {
                direct += g.a(3 + j);
                Fx.view_mut((0, nm + j), (n, 1))
                    .copy_from(&(g.a(3 + j) * (-qd)));
            }
            Fu.view_mut((0, ni - 1), (n, 1))
                .copy_from(&(direct * (0.5 * rho * speed)));
        }

        // M̄ q̈ = B_f u − C q̇ − K q + F_aero, i.e. the first block row is
        // M̄⁻¹[−C̄, −K̄, −Ā_1 … | gust] and M̄⁻¹[B_f | gust direct].
        let mut A = DMatrix::<f64>::zeros(ns, ns);
        let mut B = DMatrix::<f64>::zeros(ns, ni);
        let mut rhs = Fx.clone();
        {
            let mut v = rhs.view_mut((0, 0), (n, n));
            v -= &C;
        }
        {
            let mut v = rhs.view_mut((0, n), (n, n));
            v -= &s.stiffness;
        }
        A.view_mut((0, 0), (n, ns)).copy_from(&(&Minv * &rhs));
        let mut rhs_u = Fu.clone();
        {
            let mut v = rhs_u.view_mut((0, 0), (n, Bf.ncols()));
            v += &Bf;
        }
        B.view_mut((0, 0), (n, ni)).copy_from(&(&Minv * &rhs_u));
        for i in 0..n {
            A[(n + i, i)] = 1.0;
            for j in 0..nl {
                let r = (2 + j) * n + i;
                A[(r, i)] = 1.0;
                A[(r, r)] = -speed / b * approx.gammas[j];
            }
        }
        if let Some(g) = gust {
            for j in 0..ng {
                A[(nm + j, nm + j)] = -speed / b * g.gammas[j];
                B[(nm + j, ni - 1)] = g.gammas[j] / b;
            }
        }

        // Outputs: physical displacements and rates, then loads L = −F_h/b, M = F_θ with the
        // apparent-mass term ½ρb²A2 q̈ included (q̈ = first block row of A and B).
        let out = model.output_map();
        let no = out.nrows();
        let mut Cy = DMatrix::<f64>::zeros(2 * no + 2, ns);
        Cy.view_mut((0, n), (no, n)).copy_from(&out);
        Cy.view_mut((no, 0), (no, n)).copy_from(&out);
        let app = approx.a(2) * (0.5 * rho * b * b);
        let loads = model.load_map();
        let Ftot_x = &app * A.view((0, 0), (n, ns)) + &Fx;
        let Ftot_u = &app * B.view((0, 0), (n, ni)) + &Fu;
        Cy.view_mut((2 * no, 0), (2, ns))
            .copy_from(&(&loads * Ftot_x));
        let mut D = DMatrix::<f64>::zeros(2 * no + 2, ni);
        D.view_mut((2 * no, 0), (2, ni))
            .copy_from(&(&loads * Ftot_u));
        Ok(Self {
            a: A,
            b: B,
            c: Cy,
            d: D,
            speed,
            dof: n,
            lags: nl,
            mass_inverse: Minv,
        })
    }

    /// The generalized-coordinate part `q` of the eigenvector of eigenvalue λ: the null vector
    /// of `λ²M̄ + λC̄ + K̄ + Σ Ā_j λ/(λ + Uγ_j/b)`, computed from `A`'s first block row as the
    /// right singular vector of the smallest singular value. Normalized to unit length with
    /// its largest entry real and positive.
    pub fn mode_shape(&self, lambda: Complex64) -> Vec<Complex64> {
        let n = self.dof;
        // First block row of A: q̈ = R0 q̇ + R1 q + Σ Rj x_j, with q̇ = λq, x_j = λ/(λ + a_j) q.
        let mut d = DMatrix::<Complex64>::zeros(n, n);
        for i in 0..n {
            d[(i, i)] = lambda * lambda;
        }
        let r0 = self.a.view((0, 0), (n, n));
        let r1 = self.a.view((0, n), (n, n));
        for i in 0..n {
            for k in 0..n {
                d[(i, k)] -= lambda * r0[(i, k)] + r1[(i, k)];
            }
        }
        for j in 0..self.lags {
            let aj = -self.a[((2 + j) * n, (2 + j) * n)];
            let f = lambda / (lambda + aj);
            let rj = self.a.view((0, (2 + j) * n), (n, n));
            for i in 0..n {
                for k in 0..n {
                    d[(i, k)] -= f * rj[(i, k)];
                }
            }
        }
        null_vector(d)
    }
}

/// Unit null vector of a (nearly) singular complex matrix, phase-normalized.
fn null_vector(d: DMatrix<Complex64>) -> Vec<Complex64> {
    let n = d.nrows();
    let v: Vec<Complex64> = if n == 1 {
        vec![Complex64::new(1.0, 0.0)]
    } else if n == 2 {
        // For 2×2 a null vector is (−d01, d00) or (−d11, d10): take the larger.
        let a = [-d[(0, 1)], d[(0, 0)]];
        let b = [-d[(1, 1)], d[(1, 0)]];
        let na = a[0].norm_sqr() + a[1].norm_sqr();
        let nb = b[0].norm_sqr() + b[1].norm_sqr();
        if na >= nb {
            a.to_vec()
        } else {
            b.to_vec()
        }
    } else {
        let svd = d.svd(false, true);
        let vt = svd.v_t.expect("requested");
        let i = (0..n)
            .min_by(|&a, &b| svd.singular_values[a].total_cmp(&svd.singular_values[b]))
            .unwrap_or(0);
        vt.row(i).iter().map(|z| z.conj()).collect()
    };
    let norm = v.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
    if !(norm.is_finite() && norm > 0.0) {
        let mut e = vec![Complex64::new(0.0, 0.0); n];
        e[0] = Complex64::new(1.0, 0.0);
        return e;
    }
    let big = v
        .iter()
        .copied()
        .max_by(|a, b| a.norm().total_cmp(&b.norm()))
        .unwrap_or(Complex64::new(1.0, 0.0));
    let phase = big.conj() / big.norm();
    v.iter().map(|z| z * phase / norm).collect()
}

/// Modal assurance criterion `|aᴴb|² / (|a|²|b|²)` of two complex shapes: 1 for parallel
/// shapes (whatever their complex scale), 0 for orthogonal ones.
///
/// ```
/// use num_complex::Complex64 as C;
/// use fluttersim::statespace::mac;
/// let a = [C::new(1.0, 0.0), C::new(0.0, 2.0)];
/// let b = [C::new(0.0, 3.0), C::new(-6.0, 0.0)]; // 3i·a
/// assert!((mac(&a, &b) - 1.0).abs() < 1e-15);
/// assert!(mac(&a, &[C::new(2.0, 0.0), C::new(0.0, 1.0)]) < 1.0);
/// ```
///
/// ## References
/// - R. J. Allemang, D. L. Brown, *A correlation coefficient for modal vector analysis*, 1st
///   IMAC, 1982.
pub fn mac(a: &[Complex64], b: &[Complex64]) -> f64 {
    let dot: Complex64 = a.iter().zip(b).map(|(x, y)| x.conj() * y).sum();
    let na: f64 = a.iter().map(|z| z.norm_sqr()).sum();
    let nb: f64 = b.iter().map(|z| z.norm_sqr()).sum();
    if na > 0.0 && nb > 0.0 {
        dot.norm_sqr() / (na * nb)
    } else {
        0.0
    }
}
