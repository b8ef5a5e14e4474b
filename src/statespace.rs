//! The linear state-space aeroelastic model at one airspeed (seed lecture 001).
//!
//! With `F = ½ρU² Q(s) q`, `s = ik = pb/U` (p the Laplace variable) and a realization
//! `Q(s) ≈ A0 + A1 s + A2 s² + D (sI − R)⁻¹ E s` ([`crate::rfa`]):
//!
//! ```text
//! M̄ q̈ + C̄ q̇ + K̄ q − ½ρU² D x_a = B_f u,         ẋ_a = (U/b) R x_a + E q̇,
//! M̄ = M − ½ρb² A2,   C̄ = C + C_g − ½ρUb A1,   K̄ = K − ½ρU² A0,
//! ```
//!
//! where the aerodynamic states are `x_a = (sI − R)⁻¹ E s q`. For Roger's form these are the
//! n·n_l lag states `x_j = s/(s + γ_j) q`, `ẋ_j = q̇ − (U/b)γ_j x_j`; for Karpel's minimum state
//! there are n_l of them. State order **`[q̇, q, x_a]`** (then the gust states):
//!
//! ```text
//!     ┌ −M̄⁻¹C̄  −M̄⁻¹K̄  ½ρU² M̄⁻¹D ┐        ┌ M̄⁻¹B_f ┐
//! A = │   I       0        0      │    B = │   0    │
//!     └   E       0     (U/b) R   ┘        └   0    ┘
//! ```
//!
//! Hysteretic damping `g` has no exact time-domain form; it enters as a viscous `C_g`
//! ([`Hysteretic`]): `gK/ω_g` at one frequency (exactly `igK` for motion at ω_g), or `g ω_i` on
//! each mass-normalised mode at its own wind-off frequency (one matrix for all modes).
//!
//! Outputs (rows of `C`, `D`), from the system's I/O maps: the displacement outputs `O q`, their
//! rates `O q̇`, and the loads `L F_aero`, where `F_aero` (all rows of Q) includes the
//! apparent-mass term `½ρb²A2 q̈`, hence the feed-through `D`.
//!
//! A gust w (positive up) with a fitted gust column `Q_G ≈ A_G0 + D_G (sI − R_G)⁻¹ E_G s` (A1 =
//! A2 = 0) adds states `z = (sI − R_G)⁻¹ E_G (w/U)`, `ż = (U/b) R_G z + E_G w/b`, and the force
//! `F_G = ½ρU (A_G0 + D_G E_G) w + ½ρU² D_G R_G z`; w is the last input.

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::error::{LinalgError, StateSpaceError};
use crate::rfa::{LagForm, Realization};
use crate::system::{AeroelasticSystem, Signal};

/// The generalized displacements `q` of a state `[q̇, q, x_a, …]` of an `n`-coordinate model
/// (`None` for a state too short): the one place outside [`StateSpace::assemble`] that knows
/// the state order, for everything that measures or draws a deformation from a state.
pub fn displacements(state: &[f64], n: usize) -> Option<&[f64]> {
    state.get(n..2 * n)
}

/// How hysteretic damping enters a time-domain model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hysteretic {
    /// Left out (also for a static root at zero frequency).
    Omit,
    /// `C_g = gK/ω`: exact for motion at ω (> 0).
    AtFrequency(f64),
    /// `C_g = g M Φ diag(ω_i) Φᵀ M`: each wind-off mode at its own frequency.
    Modal,
}

/// A linear time-invariant aeroelastic model at one airspeed: `ẋ = Ax + Bu`, `y = Cx + Du`.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    speed: f64,
    dof: usize,
    aero_states: usize,
    gust_states: usize,
    mass_inverse: DMatrix<f64>,
    /// The lag part of `A`'s first block row grouped by pole: `(time-domain pole, M̄⁻¹·½ρU²·W)`.
    poles: Vec<(f64, DMatrix<f64>)>,
    state_names: Vec<String>,
    input_names: Vec<String>,
    outputs: Vec<Signal>,
}

/// Relative size below which `M̄`'s smallest singular value makes it "singular": beyond 1e12
/// the state derivatives lose all digits.
const MASS_CONDITION_LIMIT: f64 = 1e12;

impl StateSpace {
    /// Assembles the model of `system` at `speed` from a realization of its Q(k) (and of its
    /// gust column, when `gust` is given).
    #[allow(non_snake_case)]
    pub fn assemble(
        system: &AeroelasticSystem,
        motion: &Realization,
        gust: Option<&Realization>,
        speed: f64,
        hysteretic: Hysteretic,
    ) -> Result<Self, StateSpaceError> {
        if !(speed.is_finite() && speed > 0.0) {
            return Err(StateSpaceError::InvalidSpeed { speed });
        }
        check_shapes(system, motion, gust)?;
        let s = system.structure();
        let n = s.dof();
        let b = system.semichord();
        let qd = 0.5 * system.density() * speed * speed;
        let C = structural_damping(system, hysteretic)?;
        let top = |m: &DMatrix<f64>| m.rows(0, n).into_owned();
        let (A0, A1, A2) = (motion.a0(), motion.a1(), motion.a2());
        let Minv = aeroelastic_mass_inverse(system, A2, speed)?;
        let lag = motion.lag_form();
        let na = lag.states();
        let (glag, ga0) = match gust {
            Some(g) => (Some(g.lag_form()), Some(g.a0().clone())),
            None => (None, None),
        };
        let ng = glag.as_ref().map_or(0, |g| g.states());
        let gust_lag = glag.as_ref().zip(ga0.as_ref());
        let (Fx, Fu) = aero_force(system, (A0, A1, &lag), gust_lag, speed);
        let (A, B) = state_equations(
            system,
            (&Minv, &C),
            (&Fx, &Fu),
            (&lag, glag.as_ref()),
            speed,
        );

        let (Cy, D) = output_maps(system, A2, &A, &B, &Fx, &Fu);

        let poles = motion
            .pole_groups()
            .into_iter()
            .map(|(r, w)| (speed / b * r, &Minv * top(&w) * qd))
            .collect();
        let io = system.io();
        let (state_names, input_names) = names(system, na, ng, gust.is_some());
        Ok(Self {
            a: A,
            b: B,
            c: Cy,
            d: D,
            speed,
            dof: n,
            aero_states: na,
            gust_states: ng,
            mass_inverse: Minv,
            poles,
            state_names,
            input_names,
            outputs: io.all_outputs(system.units()),
        })
    }

    /// This model with a loop closed around it (e.g. actuators and a controller,
    /// [`crate::control::closed_state_space`]): `a`, `b`, `c`, `d` are the closed loop's, whose
    /// states are this model's followed by `extra_states` and whose outputs are this model's
    /// followed by `extra_outputs`, over this model's inputs. The structural bookkeeping (the
    /// coordinates, the aerodynamic and gust states, [`Self::t_matrix`]) stays the open loop's.
    pub fn with_loop(
        &self,
        (a, b, c, d): (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>),
        extra_states: Vec<String>,
        extra_outputs: Vec<Signal>,
    ) -> Result<Self, StateSpaceError> {
        let ns = self.states() + extra_states.len();
        let no = self.outputs.len() + extra_outputs.len();
        let ni = self.b.ncols();
        for (what, m, want) in [
            ("closed-loop A", &a, (ns, ns)),
            ("closed-loop B", &b, (ns, ni)),
            ("closed-loop C", &c, (no, ns)),
            ("closed-loop D", &d, (no, ni)),
        ] {
            if m.shape() != want {
                return Err(StateSpaceError::ShapeMismatch {
                    what: what.into(),
                    found: format!("{} x {}", m.nrows(), m.ncols()),
                    expected: format!("{} x {}", want.0, want.1),
                });
            }
        }
        let mut state_names = self.state_names.clone();
        state_names.extend(extra_states);
        let mut outputs = self.outputs.clone();
        outputs.extend(extra_outputs);
        Ok(Self {
            a,
            b,
            c,
            d,
            state_names,
            outputs,
            ..self.clone()
        })
    }

    /// `A` (states × states).
    pub fn a(&self) -> &DMatrix<f64> {
        &self.a
    }
    /// `B` (states × inputs): the system's inputs, then the gust velocity if assembled with one.
    pub fn b(&self) -> &DMatrix<f64> {
        &self.b
    }
    /// `C` (outputs × states).
    pub fn c(&self) -> &DMatrix<f64> {
        &self.c
    }
    /// `D` (outputs × inputs).
    pub fn d(&self) -> &DMatrix<f64> {
        &self.d
    }
    /// Airspeed U.
    pub fn speed(&self) -> f64 {
        self.speed
    }
    /// Degrees of freedom n.
    pub fn dof(&self) -> usize {
        self.dof
    }
    /// Aerodynamic (lag) states.
    pub fn aero_states(&self) -> usize {
        self.aero_states
    }
    /// Gust states.
    pub fn gust_states(&self) -> usize {
        self.gust_states
    }
    /// Number of states `2n + n_a + n_g`.
    pub fn states(&self) -> usize {
        self.a.nrows()
    }
    /// `M̄⁻¹` (`q̇(0+) = M̄⁻¹ B_f · impulse`).
    pub fn mass_inverse(&self) -> &DMatrix<f64> {
        &self.mass_inverse
    }
    pub fn state_names(&self) -> &[String] {
        &self.state_names
    }
    pub fn input_names(&self) -> &[String] {
        &self.input_names
    }
    /// The column of the gust velocity ([`GUST_INPUT`]), when assembled with a gust column.
    pub fn gust_input(&self) -> Option<usize> {
        self.input_names.iter().position(|n| n == GUST_INPUT)
    }
    /// The output signals, in the order of the rows of C.
    pub fn outputs(&self) -> &[Signal] {
        &self.outputs
    }
    /// The lag part of `A`'s first block row grouped by pole: `(p, W_p)` with `p = (U/b) r` the
    /// time-domain pole and `W_p = M̄⁻¹·½ρU²·D_p E_p` (n × n).
    pub fn pole_groups(&self) -> &[(f64, DMatrix<f64>)] {
        &self.poles
    }

    /// The matrix `T(λ) = λ²I − λR₀ − R₁ − Σ_p λ/(λ − p) W_p` (n × n) whose null vectors are the
    /// generalized-coordinate parts of the eigenvectors of `A` (the motion states; gust states do
    /// not feed back): `q̈ = R₀q̇ + R₁q + lag terms` is `A`'s first block row.
    pub fn t_matrix(&self, lambda: Complex64) -> DMatrix<Complex64> {
        let n = self.dof;
        let mut t = DMatrix::<Complex64>::zeros(n, n);
        for i in 0..n {
            t[(i, i)] = lambda * lambda;
        }
        for i in 0..n {
            for k in 0..n {
                t[(i, k)] -= lambda * self.a[(i, k)] + self.a[(i, n + k)];
            }
        }
        for (p, w) in &self.poles {
            let f = lambda / (lambda - p);
            for i in 0..n {
                for k in 0..n {
                    t[(i, k)] -= f * w[(i, k)];
                }
            }
        }
        t
    }

    /// The generalized-coordinate part `q` of the eigenvector of eigenvalue λ: the null vector
    /// of [`StateSpace::t_matrix`], unit length with its largest entry real and positive.
    pub fn mode_shape(&self, lambda: Complex64) -> Vec<Complex64> {
        null_vector(self.t_matrix(lambda))
    }
}

/// The first block row of `A` (the motion's `q̈ = R₀q̇ + R₁q + Σ_p W_p x_p`) as polynomials in the
/// airspeed U, for one realization: `M̄ = M − ½ρb²A2` does not depend on U, so
///
/// ```text
/// R₀(U) = −M̄⁻¹(C + C_g) + U · ½ρb M̄⁻¹A1,    R₁(U) = −M̄⁻¹K + U² · ½ρ M̄⁻¹A0,
/// W_p(U) = U² · ½ρ M̄⁻¹W_p,                     p(U) = (U/b) r_p,
/// ```
///
/// and `A(U) = A₀ + U A₁ + U² A₂` for a fixed realization. A sweep builds this once and
/// evaluates the n×n parts at each speed in O(n²) instead of assembling the whole state space
/// (O(n·N) products, an SVD of M̄ and the output maps). Hysteretic damping `gK/ω` is
/// `(g/ω)·(−M̄⁻¹K)` in R₀, so any [`Hysteretic`] treatment is evaluated from the same parts.
/// The parts equal [`StateSpace::assemble`]'s to round-off (a test: 1e-14 relative).
#[derive(Debug, Clone)]
pub struct SpeedExpansion {
    dof: usize,
    semichord: f64,
    g: f64,
    /// −M̄⁻¹C (viscous damping only).
    damping: DMatrix<f64>,
    /// −M̄⁻¹C_modal (the hysteretic damping of every wind-off mode at its own frequency), when g > 0.
    modal: Option<DMatrix<f64>>,
    /// −M̄⁻¹K_g, hysteretic damping given per mode ([`Structure::hysteretic_stiffness`]).
    hysteretic_stiffness: Option<DMatrix<f64>>,
    /// ½ρb M̄⁻¹A1 (per unit U).
    aero_damping: DMatrix<f64>,
    /// −M̄⁻¹K.
    stiffness: DMatrix<f64>,
    /// ½ρ M̄⁻¹A0 (per unit U²).
    aero_stiffness: DMatrix<f64>,
    /// (r_p, ½ρ M̄⁻¹W_p per unit U²) per distinct reduced pole.
    poles: Vec<(f64, DMatrix<f64>)>,
    /// The lag states: ½ρ M̄⁻¹D per unit U² (n × n_a), E (n_a × n) and the reduced poles r.
    lag_d: DMatrix<f64>,
    lag_e: DMatrix<f64>,
    lag_r: Vec<f64>,
}

impl SpeedExpansion {
    /// The expansion of `system` with the realization `motion` (its errors those of
    /// [`StateSpace::assemble`]: the shapes, a singular M̄).
    #[allow(non_snake_case)]
    pub fn new(system: &AeroelasticSystem, motion: &Realization) -> Result<Self, StateSpaceError> {
        check_shapes(system, motion, None)?;
        let s = system.structure();
        let n = s.dof();
        let (b, rho) = (system.semichord(), system.density());
        let top = |m: &DMatrix<f64>| m.rows(0, n).into_owned();
        let Minv = aeroelastic_mass_inverse(system, motion.a2(), 1.0)?;
        let g = s.hysteretic_g();
        let lag = motion.lag_form();
        Ok(Self {
            lag_d: &Minv * top(&lag.d) * (0.5 * rho),
            lag_e: lag.e,
            lag_r: lag.r,
            dof: n,
            semichord: b,
            g,
            damping: -(&Minv * s.damping()),
            modal: s
                .has_hysteretic_damping()
                .then(|| -(&Minv * system.hysteretic_modal_damping())),
            hysteretic_stiffness: s.hysteretic_stiffness().map(|k_g| -(&Minv * k_g)),
            aero_damping: &Minv * top(motion.a1()) * (0.5 * rho * b),
            stiffness: -(&Minv * s.stiffness()),
            aero_stiffness: &Minv * top(motion.a0()) * (0.5 * rho),
            poles: motion
                .pole_groups()
                .into_iter()
                .map(|(r, w)| (r, &Minv * top(&w) * (0.5 * rho)))
                .collect(),
        })
    }

    /// Degrees of freedom n.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// `R₀(U)`, `R₁(U)` and the pole groups `(p, W_p)` at `speed` with hysteretic damping as
    /// `hysteretic` treats it (the parts of [`StateSpace::t_matrix`]).
    #[allow(clippy::type_complexity)]
    pub fn parts(
        &self,
        speed: f64,
        hysteretic: Hysteretic,
    ) -> Result<(DMatrix<f64>, DMatrix<f64>, Vec<(f64, DMatrix<f64>)>), StateSpaceError> {
        if !(speed.is_finite() && speed > 0.0) {
            return Err(StateSpaceError::InvalidSpeed { speed });
        }
        let mut r0 = &self.damping + &self.aero_damping * speed;
        if self.g > 0.0 || self.hysteretic_stiffness.is_some() {
            match hysteretic {
                Hysteretic::Omit => {}
                Hysteretic::AtFrequency(w) => {
                    if !(w.is_finite() && w > 0.0) {
                        return Err(StateSpaceError::InvalidHystereticFrequency { frequency: w });
                    }
                    match &self.hysteretic_stiffness {
                        Some(k_g) => r0 += k_g * (1.0 / w),
                        None => r0 += &self.stiffness * (self.g / w),
                    }
                }
                Hysteretic::Modal => {
                    if let Some(m) = &self.modal {
                        r0 += m;
                    }
                }
            }
        }
        let u2 = speed * speed;
        let r1 = &self.stiffness + &self.aero_stiffness * u2;
        let poles = self
            .poles
            .iter()
            .map(|(r, w)| (speed / self.semichord * r, w * u2))
            .collect();
        Ok((r0, r1, poles))
    }

    /// The motion states' `A(U)` (states `[q̇, q, x_a]`, no gust), from the parts: equal to
    /// [`StateSpace::assemble`]'s to round-off.
    pub fn a(&self, speed: f64, hysteretic: Hysteretic) -> Result<DMatrix<f64>, StateSpaceError> {
        let (r0, r1, _) = self.parts(speed, hysteretic)?;
        let n = self.dof;
        let na = self.lag_r.len();
        let mut a = DMatrix::<f64>::zeros(2 * n + na, 2 * n + na);
        a.view_mut((0, 0), (n, n)).copy_from(&r0);
        a.view_mut((0, n), (n, n)).copy_from(&r1);
        a.view_mut((0, 2 * n), (n, na))
            .copy_from(&(&self.lag_d * (speed * speed)));
        for i in 0..n {
            a[(n + i, i)] = 1.0;
        }
        a.view_mut((2 * n, 0), (na, n)).copy_from(&self.lag_e);
        for (i, &r) in self.lag_r.iter().enumerate() {
            a[(2 * n + i, 2 * n + i)] = speed / self.semichord * r;
        }
        Ok(a)
    }
}

/// The realizations' shapes against the model's Q: (rows, n) for the motion, (rows, 1) for the
/// gust column.
fn check_shapes(
    system: &AeroelasticSystem,
    motion: &Realization,
    gust: Option<&Realization>,
) -> Result<(), StateSpaceError> {
    let n = system.structure().dof();
    let rows = system.aero().rows();
    if motion.shape() != (rows, n) {
        return Err(StateSpaceError::ShapeMismatch {
            what: "the rational approximation".into(),
            found: format!("{:?}", motion.shape()),
            expected: format!("({rows}, {n}), the rows and columns of the model's Q"),
        });
    }
    if let Some(g) = gust {
        if g.shape() != (rows, 1) {
            return Err(StateSpaceError::ShapeMismatch {
                what: "the gust approximation".into(),
                found: format!("{:?}", g.shape()),
                expected: format!("({rows}, 1), a column of the model's Q rows"),
            });
        }
    }
    Ok(())
}

/// The structure's viscous damping plus its hysteretic damping as `hysteretic` treats it.
fn structural_damping(
    system: &AeroelasticSystem,
    hysteretic: Hysteretic,
) -> Result<DMatrix<f64>, StateSpaceError> {
    let s = system.structure();
    let mut c = s.damping().clone();
    if s.has_hysteretic_damping() {
        match hysteretic {
            Hysteretic::Omit => {}
            Hysteretic::AtFrequency(w) => {
                if !(w.is_finite() && w > 0.0) {
                    return Err(StateSpaceError::InvalidHystereticFrequency { frequency: w });
                }
                c += s.hysteretic_at(w);
            }
            Hysteretic::Modal => c += system.hysteretic_modal_damping(),
        }
    }
    Ok(c)
}

/// `(M − ½ρb²A2)⁻¹` (the structural rows of `a2`), refused when not finite or when its
/// condition number reaches [`MASS_CONDITION_LIMIT`].
fn aeroelastic_mass_inverse(
    system: &AeroelasticSystem,
    a2: &DMatrix<f64>,
    speed: f64,
) -> Result<DMatrix<f64>, StateSpaceError> {
    let s = system.structure();
    let (b, rho) = (system.semichord(), system.density());
    let m_bar = s.mass() - a2.rows(0, s.dof()) * (0.5 * rho * b * b);
    if m_bar.iter().any(|v| !v.is_finite()) {
        return Err(StateSpaceError::Linalg(LinalgError::Singular {
            what: "aeroelastic mass M - ½ρb²A2 (a non-finite entry)".into(),
            context: format!("U = {speed:?}"),
        }));
    }
    let sv = m_bar.clone().singular_values();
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
    Ok(m_bar.try_inverse().ok_or_else(|| LinalgError::Singular {
        what: "aeroelastic mass M - ½ρb²A2".into(),
        context: format!("U = {speed:?}"),
    })?)
}

/// The output maps `(C, D)` of the state space `(a, b)`: `O q`, `O q̇`, then the loads
/// `L (½ρb²A2 q̈ + F)` from the aerodynamic force over [state | input] without its `A2 q̈`
/// term (`fx`, `fu`, all of Q's rows).
#[allow(non_snake_case)]
fn output_maps(
    system: &AeroelasticSystem,
    a2: &DMatrix<f64>,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    fx: &DMatrix<f64>,
    fu: &DMatrix<f64>,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = system.structure().dof();
    let (ns, ni) = (a.ncols(), b.ncols());
    let io = system.io();
    let O = io.output_map();
    let no = O.nrows();
    let nl = io.loads().len();
    let mut c = DMatrix::<f64>::zeros(2 * no + nl, ns);
    c.view_mut((0, n), (no, n)).copy_from(O);
    c.view_mut((no, 0), (no, n)).copy_from(O);
    let semichord = system.semichord();
    let app = a2 * (0.5 * system.density() * semichord * semichord);
    let L = io.load_map();
    let f_x = &app * a.view((0, 0), (n, ns)) + fx;
    let f_u = &app * b.view((0, 0), (n, ni)) + fu;
    c.view_mut((2 * no, 0), (nl, ns)).copy_from(&(L * f_x));
    let mut d = DMatrix::<f64>::zeros(2 * no + nl, ni);
    d.view_mut((2 * no, 0), (nl, ni)).copy_from(&(L * f_u));
    (c, d)
}

/// The aerodynamic force on all rows of Q, without the `A2 q̈` term, over `[state | input]`:
/// `F = ½ρUbA1 q̇ + ½ρU²A0 q + ½ρU² D x_a + F_G`, with the gust column's
/// `F_G = ½ρU (A_G0 + D_G E_G) w + ½ρU² D_G R_G z` when `gust` = (its lag form, `A_G0`).
#[allow(non_snake_case)]
fn aero_force(
    system: &AeroelasticSystem,
    (A0, A1, lag): (&DMatrix<f64>, &DMatrix<f64>, &LagForm),
    gust: Option<(&LagForm, &DMatrix<f64>)>,
    speed: f64,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = system.structure().dof();
    let rows = system.aero().rows();
    let b = system.semichord();
    let rho = system.density();
    let qd = 0.5 * rho * speed * speed;
    let na = lag.states();
    let ng = gust.map_or(0, |(g, _)| g.states());
    let nm = 2 * n + na;
    let ns = nm + ng;
    let ni = system.io().input_map().ncols() + usize::from(gust.is_some());
    let mut Fx = DMatrix::<f64>::zeros(rows, ns);
    let mut Fu = DMatrix::<f64>::zeros(rows, ni);
    Fx.view_mut((0, 0), (rows, n))
        .copy_from(&(A1 * (0.5 * rho * speed * b)));
    Fx.view_mut((0, n), (rows, n)).copy_from(&(A0 * qd));
    Fx.view_mut((0, 2 * n), (rows, na))
        .copy_from(&(&lag.d * qd));
    if let Some((g, a0)) = gust {
        // ½ρU (A_G0 + D_G E_G) w and ½ρU² D_G R_G z.
        let direct = a0 + &g.d * &g.e;
        Fu.view_mut((0, ni - 1), (rows, 1))
            .copy_from(&(direct * (0.5 * rho * speed)));
        let dr = &g.d * DMatrix::from_diagonal(&nalgebra::DVector::from_vec(g.r.clone()));
        Fx.view_mut((0, nm), (rows, ng)).copy_from(&(dr * qd));
    }
    (Fx, Fu)
}

/// `A` and `B` of the state equations: `M̄ q̈ = B_f u − C q̇ − K q + F` (the top n rows of the
/// force `F` = (`Fx`, `Fu`)), `d/dt q = q̇`, and the lag states `ẋ_a = (U/b) R x_a + E q̇` (and
/// the gust's `ż = (U/b) R_G z + E_G w / b`).
#[allow(non_snake_case)]
fn state_equations(
    system: &AeroelasticSystem,
    (Minv, C): (&DMatrix<f64>, &DMatrix<f64>),
    (Fx, Fu): (&DMatrix<f64>, &DMatrix<f64>),
    (lag, glag): (&LagForm, Option<&LagForm>),
    speed: f64,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let s = system.structure();
    let n = s.dof();
    let b = system.semichord();
    let (ns, ni) = (Fx.ncols(), Fu.ncols());
    let nm = 2 * n + lag.states();
    let na = lag.states();
    let Bf = system.io().input_map();
    let nf = Bf.ncols();
    let top = |m: &DMatrix<f64>| m.rows(0, n).into_owned();
    let mut A = DMatrix::<f64>::zeros(ns, ns);
    let mut B = DMatrix::<f64>::zeros(ns, ni);
    let mut rhs = top(Fx);
    {
        let mut v = rhs.view_mut((0, 0), (n, n));
        v -= C;
    }
    {
        let mut v = rhs.view_mut((0, n), (n, n));
        v -= s.stiffness();
    }
    A.view_mut((0, 0), (n, ns)).copy_from(&(Minv * &rhs));
    let mut rhs_u = top(Fu);
    {
        let mut v = rhs_u.view_mut((0, 0), (n, nf));
        v += Bf;
    }
    B.view_mut((0, 0), (n, ni)).copy_from(&(Minv * &rhs_u));
    for i in 0..n {
        A[(n + i, i)] = 1.0;
    }
    A.view_mut((2 * n, 0), (na, n)).copy_from(&lag.e);
    for (i, &r) in lag.r.iter().enumerate() {
        A[(2 * n + i, 2 * n + i)] = speed / b * r;
    }
    if let Some(g) = glag {
        for (i, &r) in g.r.iter().enumerate() {
            A[(nm + i, nm + i)] = speed / b * r;
            B[(nm + i, ni - 1)] = g.e[(i, 0)] / b;
        }
    }
    (A, B)
}

/// The names of the states (q̇, q, `aero` lag states, `gust` gust states) and of the inputs
/// (the model's, then the gust velocity when there is a gust column).
fn names(
    system: &AeroelasticSystem,
    aero: usize,
    gust: usize,
    gust_column: bool,
) -> (Vec<String>, Vec<String>) {
    let names = system.structure().names();
    let mut states: Vec<String> = names.iter().map(|m| format!("{m}_dot")).collect();
    states.extend(names.iter().cloned());
    states.extend((0..aero).map(|i| format!("aero_{i}")));
    states.extend((0..gust).map(|i| format!("gust_{i}")));
    let mut inputs: Vec<String> = system
        .io()
        .inputs()
        .iter()
        .map(|s| s.name.clone())
        .collect();
    if gust_column {
        inputs.push(GUST_INPUT.into());
    }
    (states, inputs)
}

/// The name of the gust velocity's input, after the model's when the state space has a gust
/// column ([`StateSpace::gust_input`]).
pub const GUST_INPUT: &str = "gust_velocity";

/// Matrices above this size take their null vector by inverse iteration, not by an SVD.
pub const NULL_VECTOR_SVD_MAX: usize = 12;
/// Inverse iteration's null vector is accepted when `‖D v‖ <= NULL_VECTOR_RESIDUAL·‖D‖_F`
/// (unit v): D is then singular to far below any MAC's resolution (a root's T(λ) at its
/// converged λ leaves about 1e-15); else the SVD decides.
pub const NULL_VECTOR_RESIDUAL: f64 = 1e-9;

/// Unit null vector of a (nearly) singular complex matrix, phase-normalized: the right singular
/// vector of the smallest singular value (closed form for 1×1 and 2×2). Above
/// [`NULL_VECTOR_SVD_MAX`] rows, two steps of inverse iteration (one LU, O(n³/3) against the
/// SVD's ~20n³), which for a nearly singular D is the same vector to O(σ_min/σ₂); the SVD when
/// its residual is above [`NULL_VECTOR_RESIDUAL`].
///
/// A matrix with non-finite entries has none: this returns the unit vector e₀ then (a start
/// for iterations that check their own convergence); [`try_null_vector`] says so instead.
pub fn null_vector(d: DMatrix<Complex64>) -> Vec<Complex64> {
    let n = d.nrows();
    try_null_vector(d).unwrap_or_else(|| normalize_shape(Vec::new(), n))
}

/// [`null_vector`], or `None` for a matrix with non-finite entries (or an SVD that failed),
/// where [`null_vector`] falls back to e₀.
pub fn try_null_vector(d: DMatrix<Complex64>) -> Option<Vec<Complex64>> {
    let n = d.nrows();
    if d.iter().any(|z| !(z.re.is_finite() && z.im.is_finite())) {
        return None;
    }
    if n > NULL_VECTOR_SVD_MAX {
        if let Some(v) = inverse_iteration_null_vector(&d) {
            return Some(normalize_shape(v, n));
        }
    }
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
        match svd.v_t {
            Some(vt) => {
                let i = (0..n)
                    .min_by(|&a, &b| svd.singular_values[a].total_cmp(&svd.singular_values[b]))
                    .unwrap_or(0);
                vt.row(i).iter().map(|z| z.conj()).collect()
            }
            None => return None,
        }
    };
    Some(normalize_shape(v, n))
}

/// [`null_vector`] by two inverse-iteration steps from a fixed start; None when a step is not
/// finite or the residual is above [`NULL_VECTOR_RESIDUAL`].
fn inverse_iteration_null_vector(d: &DMatrix<Complex64>) -> Option<Vec<Complex64>> {
    use faer::linalg::solvers::Solve;
    let n = d.nrows();
    let lu = faer::Mat::<Complex64>::from_fn(n, n, |i, j| d[(i, j)]).partial_piv_lu();
    // A start with a component along any vector (fixed, so the result is reproducible).
    let mut x =
        faer::Mat::<Complex64>::from_fn(n, 1, |i, _| Complex64::new(1.0, 0.1 * (i as f64 + 1.0)));
    for _ in 0..2 {
        x = lu.solve(&x);
        let norm = (0..n).map(|i| x[(i, 0)].norm_sqr()).sum::<f64>().sqrt();
        if !(norm.is_finite() && norm > 0.0) {
            return None;
        }
        for i in 0..n {
            x[(i, 0)] /= norm;
        }
    }
    let v: Vec<Complex64> = (0..n).map(|i| x[(i, 0)]).collect();
    let residual = (d * nalgebra::DVector::from_column_slice(&v)).norm();
    (residual <= NULL_VECTOR_RESIDUAL * d.norm()).then_some(v)
}

/// Unit length, largest entry real and positive; the first unit vector if `v` is zero or not
/// finite.
pub fn normalize_shape(v: Vec<Complex64>, n: usize) -> Vec<Complex64> {
    let norm = v.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
    if v.len() != n || !(norm.is_finite() && norm > 0.0) {
        let mut e = vec![Complex64::new(0.0, 0.0); n];
        if n > 0 {
            e[0] = Complex64::new(1.0, 0.0);
        }
        return e;
    }
    let big = v
        .iter()
        .copied()
        .max_by(|a, b| a.norm_sqr().total_cmp(&b.norm_sqr()))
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

/// The [`mac`] of every pair: `out[(i, j)] = mac(a[i], b[j])`, with each norm computed once and
/// the dot products as one matrix product `Aᴴ B` (faer; a sweep step of the 50-mode wing compares 50
/// modes with 54 candidates: 2700 MACs).
pub fn mac_matrix<'s>(
    a: impl ExactSizeIterator<Item = &'s [Complex64]>,
    b: impl ExactSizeIterator<Item = &'s [Complex64]>,
) -> DMatrix<f64> {
    let gather = |shapes: Vec<&'s [Complex64]>| {
        let n = shapes.first().map_or(0, |s| s.len());
        let m = faer::Mat::<Complex64>::from_fn(n, shapes.len(), |r, c| {
            shapes[c].get(r).copied().unwrap_or_default()
        });
        let norms: Vec<f64> = shapes
            .iter()
            .map(|s| s.iter().map(|z| z.norm_sqr()).sum())
            .collect();
        (m, norms)
    };
    let (a, na) = gather(a.collect());
    let (b, nb) = gather(b.collect());
    if a.nrows() != b.nrows() {
        return DMatrix::zeros(na.len(), nb.len());
    }
    // faer's product: nalgebra's generic complex product took 0.9 ms for 50 × 54 MACs.
    let dots = a.adjoint() * b;
    DMatrix::from_fn(na.len(), nb.len(), |i, j| {
        if na[i] > 0.0 && nb[j] > 0.0 {
            dots[(i, j)].norm_sqr() / (na[i] * nb[j])
        } else {
            0.0
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    /// The MAC matrix is the pairwise MAC (to round-off), including a zero shape.
    #[test]
    fn mac_matrix_is_the_pairwise_mac() {
        let c = |re: f64, im: f64| Complex64::new(re, im);
        let a = [
            vec![c(1.0, 0.0), c(0.0, 2.0)],
            vec![c(0.3, -1.0), c(2.0, 0.5)],
        ];
        let b = [
            vec![c(0.0, 3.0), c(-6.0, 0.0)],
            vec![c(0.0, 0.0), c(0.0, 0.0)],
            vec![c(1.0, 1.0), c(-0.5, 0.25)],
        ];
        let m = mac_matrix(a.iter().map(Vec::as_slice), b.iter().map(Vec::as_slice));
        for i in 0..2 {
            for j in 0..3 {
                assert!((m[(i, j)] - mac(&a[i], &b[j])).abs() <= 1e-15, "{i} {j}");
            }
        }
        assert!((m[(0, 0)] - 1.0).abs() <= 1e-15);
    }

    fn check(d: DMatrix<Complex64>, residual: f64) {
        let n = d.nrows();
        let v = null_vector(d.clone());
        let x = DVector::from_vec(v.clone());
        let norm = x.norm();
        assert!((norm - 1.0).abs() < 1e-14, "norm {norm}");
        let big = v
            .iter()
            .max_by(|a, b| a.norm().total_cmp(&b.norm()))
            .unwrap();
        assert!(big.im.abs() < 1e-15 && big.re > 0.0, "{big}");
        let r = (&d * &x).norm() / d.norm().max(1.0);
        assert!(r < residual, "{n}×{n}: residual {r}");
    }

    /// The null vector of singular 1×1, 2×2 (both rows' candidates) and 3×3 complex matrices:
    /// unit length, largest entry real positive, `D v = 0` to round-off; a matrix with a NaN
    /// gives the first unit vector.
    #[test]
    fn null_vectors() {
        let c = |re: f64, im: f64| Complex64::new(re, im);
        check(DMatrix::from_element(1, 1, c(0.0, 0.0)), 1e-15);
        check(
            DMatrix::from_row_slice(2, 2, &[c(1.0, 2.0), c(2.0, 4.0), c(0.5, 1.0), c(1.0, 2.0)]),
            1e-15,
        );
        // first row zero: the second row's candidate
        check(
            DMatrix::from_row_slice(2, 2, &[c(0.0, 0.0), c(0.0, 0.0), c(3.0, -1.0), c(1.0, 1.0)]),
            1e-15,
        );
        let u = DVector::from_vec(vec![c(1.0, 0.5), c(-2.0, 0.0), c(0.3, 1.0)]);
        let w = DVector::from_vec(vec![c(0.2, -1.0), c(1.0, 1.0), c(2.0, 0.0)]);
        let u2 = DVector::from_vec(vec![c(0.0, 1.0), c(1.0, 0.0), c(1.0, -1.0)]);
        let w2 = DVector::from_vec(vec![c(1.0, 0.0), c(0.0, 2.0), c(-1.0, 0.5)]);
        // rank 2
        check(&u * w.transpose() + &u2 * w2.transpose(), 1e-14);
        let mut bad = DMatrix::from_element(3, 3, c(1.0, 0.0));
        bad[(1, 2)] = c(f64::NAN, 0.0);
        assert!(
            try_null_vector(bad.clone()).is_none(),
            "no null vector is a None"
        );
        let e = null_vector(bad);
        assert_eq!(e, vec![c(1.0, 0.0), c(0.0, 0.0), c(0.0, 0.0)]);
    }

    /// Above NULL_VECTOR_SVD_MAX rows the null vector comes from inverse iteration: on a
    /// singular 30×30 complex matrix (rank 29) it is the SVD's (MAC 1 to 1e-14; measured
    /// 1e-16), with D v = 0 to round-off; a matrix far from singular falls back to the SVD (its
    /// smallest singular vector, the one the SVD branch returns).
    #[test]
    fn large_null_vectors_by_inverse_iteration() {
        let n = 30;
        // Pseudo-random entries in [−1, 1) (a trigonometric pattern would be of low rank).
        let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
        let mut c = |_: usize, _: usize, _: f64| Complex64::new(next(), next());
        let u = DMatrix::from_fn(n, n - 1, |i, j| c(i, j, 0.37));
        let w = DMatrix::from_fn(n - 1, n, |i, j| c(i, j, 0.91));
        let d = &u * &w;
        check(d.clone(), 1e-13);
        let svd = d.clone().svd(false, true);
        let i = (0..n)
            .min_by(|&a, &b| svd.singular_values[a].total_cmp(&svd.singular_values[b]))
            .unwrap();
        let reference: Vec<Complex64> = svd.v_t.unwrap().row(i).iter().map(|z| z.conj()).collect();
        let m = mac(&null_vector(d), &reference);
        assert!((m - 1.0).abs() < 1e-14, "MAC {m}");
        // Not singular: the SVD's answer.
        let regular = DMatrix::from_fn(n, n, |i, j| {
            c(i, j, 0.53)
                + if i == j {
                    Complex64::new(10.0, 0.0)
                } else {
                    Complex64::new(0.0, 0.0)
                }
        });
        assert!(inverse_iteration_null_vector(&regular).is_none());
        check(regular.clone(), 10.0);
    }
}
