//! The p-k method with frequency matching (seed lecture 001, eqs. (1) and (2)).
//!
//! At airspeed U, for each structural mode, find p and k such that
//!
//! ```text
//! (1)  det[p² M + p C_e + K − ½ρU² Q(k)] = 0
//! (2)  Im p = k U / b
//! ```
//!
//! `Q(k)` enters complex, as in the seed (Dimitriadis); `p` is the eigenvalue of the companion
//! matrix nearest to the current estimate, and k is updated until (2) holds (secant iteration on
//! `k ↦ Im p(k)·b/U − k`, fixed-point as fallback). Damping ratio `ζ = −Re p/|p|`, frequency
//! `Im p` (rad/s).
//!
//! Structural damping: viscous `C` enters as it is; hysteretic `g` as its usual p-k equivalent,
//! the viscous matrix `C_e = C + gK/ω` at the matched frequency `ω = kU/b`, which equals
//! `igK` exactly on the flutter boundary `p = iω` (so p-k and the determinant cross at the same
//! speed). At `k = 0` (a static root) the hysteretic term is dropped.
//!
//! ## Nastran's form (Hassig's)
//! [`PkForm::Nastran`] solves what MSC Nastran's PK method solves: the real and imaginary parts
//! of Q as stiffness and damping,
//!
//! ```text
//! (1')  det[p² M + p (C_e − ½ρU² (b/U) Q_I(k)/k) + K − ½ρU² Q_R(k)] = 0,
//! ```
//!
//! real matrices, so its roots come in conjugate pairs. On the flutter boundary (p = iω, k =
//! ωb/U) `p (b/U) Q_I/k = i Q_I`, so (1') is (1) and both cross at the same speed; off it the
//! damping differs (the complex form's heavily damped modes differ from Nastran's V-g by 10–20 %
//! in frequency at high speed). Use it to compare V-g curves with Nastran's. At k = 0 (a
//! static root) `Q_I/k` is taken at [`NASTRAN_K_FLOOR`].
//!
//! ## First order in the damping
//! [`PkForm::FirstOrder`] continues Q off the imaginary axis to first order, at
//! `s̄ = pb/U = σ̄ + ik`:
//!
//! ```text
//! (1'')  det[p² M + p C_e + K − ½ρU² (Q(k) + σ̄ dQ/ds(ik))] = 0,   dQ/ds = −i dQ/dk,
//! ```
//!
//! σ̄ = Re p·b/U iterated with the frequency matching (Chen's g-method, 2000, in other words).
//! Both other forms evaluate Q at s = ik and so miss the damping's own effect on Q, about a
//! fifth of ζ for a 2-DOF section; this one is right to O(ζ²). dQ/dk is the central difference
//! of the table's interpolant (or the analytic Q) over [`FIRST_ORDER_DK`].
//!
//! Rigid-body modes (zero stiffness) start from p = 0: at the first speed each mode takes the
//! root whose shape best matches its wind-off shape (MAC, optimal assignment), not the nearest.
//!
//! ## References
//! - H. J. Hassig, *An approximate true damping solution of the flutter equation by determinant
//!   iteration*, J. Aircraft 8 (1971) 885–889.
//! - G. Dimitriadis, *Introduction to Nonlinear Aeroelasticity*, Wiley, 2017, §4.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use super::{
    refine_crossing, FlutterModeShape, FlutterPoint, Refined, STATIC_FRACTION, ZETA_NOISE,
};
use crate::error::{LinalgError, StabilityError};
use crate::linalg::lu::ComplexLu;
use crate::linalg::{assignment, eigenvalues_complex, nearest, to_complex};
use crate::statespace::{mac, null_vector, try_null_vector};
use crate::system::AeroelasticSystem;

/// Convergence of frequency matching: `|Im p·b/U − k| <= tol·max(k, PK_KFLOOR)` with
/// `tol = max(PK_KTOL, PK_EPS_FACTOR·ε·ω_max/|p|)`. 1e-13 is ~500 ulps for a mode near the top
/// of the spectrum; a mode far below it (ω_θ/ω_h = 18) has its eigenvalue only to about
/// `ε·ω_max/ω` relative, and asking for more never converges.
pub const PK_KTOL: f64 = 1e-13;
/// Multiple of `ε·ω_max/|p|` the matching tolerance never goes below (measured: the matched k
/// of a mode 18× below the highest scatters by 20 ε·ω_max/ω).
const PK_EPS_FACTOR: f64 = 256.0;
/// Floor of the k scale in the test above, so a static root (k → 0) also converges.
const PK_KFLOOR: f64 = 1e-6;
/// Iterations allowed for frequency matching before `PkNotConverged`.
const PK_MAX_ITERATIONS: usize = 200;
/// Step halvings allowed when two modes converge to one root before the sweep gives up.
const PK_MAX_HALVINGS: u32 = 8;
/// Models with more coordinates than this find each p-k root from its guess by n×n inverse
/// iteration with Rayleigh shifts ([`PkProblem::nearest_eigenvalue`]) before the 2n×2n
/// eigenproblem: on Goland with 50 modes a p-k sweep then takes a few seconds instead of a
/// minute. Smaller models keep the full eigenproblem in p-k: with Rayleigh shifts on Goland's 8
/// modes two modes met on one root at 340 m/s, and a stiff uncoupled mode (a large ‖K‖ in the
/// backward error) moved a section's p-k flutter speed by 2.1e-10.
const FAST_ROOT_MIN_DOF: usize = 12;
/// Inverse iterations before falling back to the full eigenproblem.
const FAST_ROOT_ITERATIONS: usize = 40;
/// Converged: `‖T(λ)x‖ ≤ this · (|λ|²‖M‖ + |λ|‖C‖ + ‖K‖)‖x‖`, a backward error of a few ulps
/// (the full eigensolver's own is about 1e-15).
const FAST_ROOT_RESIDUAL: f64 = 1e-14;
/// Isolated: from this residual on, the shift follows λ (Rayleigh iteration, quadratic) where
/// the fixed shift converges slower than [`FAST_ROOT_KEEP_SHIFT`].
const FAST_ROOT_ISOLATED: f64 = 1e-6;
/// An isolated root keeps its shift (no new LU) while each iteration divides the residual by at
/// least 1/this: an LU of T(σ) costs about as much as n/3 solves with it (n = 50: some 16),
/// and at a rate of 0.05 the residual falls from [`FAST_ROOT_ISOLATED`] to
/// [`FAST_ROOT_RESIDUAL`] in 6 iterations of 3 products and a solve each.
const FAST_ROOT_KEEP_SHIFT: f64 = 0.05;

/// Whether two modes of a row sit on the same root (to 1e-8 of the frequency scale).
fn merged(row: &[PkRoot], omega_max: f64) -> bool {
    let tol = 1e-8 * omega_max.max(f64::MIN_POSITIVE);
    row.iter()
        .enumerate()
        .any(|(a, ra)| row[a + 1..].iter().any(|rb| (ra.p - rb.p).norm() <= tol))
}

/// One converged p-k root.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PkRoot {
    /// Eigenvalue p (1/s).
    pub p: Complex64,
    /// Matched reduced frequency k = Im(p)·b/U.
    pub k: f64,
}

impl PkRoot {
    /// Frequency Im p (rad/s).
    pub fn frequency(&self) -> f64 {
        self.p.im
    }
    /// Damping ratio ζ = −Re p/|p| (0 for p = 0).
    pub fn damping(&self) -> f64 {
        super::damping_ratio(self.p)
    }
}

/// A p-k sweep: each mode's root at each speed, and the crossings.
#[derive(Debug, Clone)]
pub struct PkSweep {
    pub speeds: Vec<f64>,
    /// Mode names, from the wind-off modes.
    pub mode_names: Vec<String>,
    /// `roots[i][j]`: mode j at speed i.
    pub roots: Vec<Vec<PkRoot>>,
    /// Zero-damping crossings, sorted by speed.
    pub flutter: Vec<FlutterPoint>,
    /// Largest matched k of the sweep (to compare with a table's range).
    pub k_max_used: f64,
    /// Things the user should know (a crossing whose residual failed, a mode without
    /// aerodynamic coupling).
    pub warnings: Vec<String>,
}

/// The p-k problem of one system. Frequencies are scaled by ω_ref (the highest wind-off
/// frequency) so that the companion matrix is O(1).
#[allow(non_snake_case)]
pub struct PkProblem<'a> {
    system: &'a AeroelasticSystem,
    form: PkForm,
    /// σ̄ of the first-order form at the current solve.
    sigma_bar: std::cell::Cell<f64>,
    M: DMatrix<Complex64>,
    /// The mass and the damping, real (they are), for [`Self::nearest_eigenvalue`]'s products.
    M_re: DMatrix<f64>,
    C_re: DMatrix<f64>,
    Minv: DMatrix<Complex64>,
    K: DMatrix<Complex64>,
    omega_ref: f64,
}

/// An LU of T(σ) for [`PkProblem::nearest_eigenvalue`]: faer's factorization above
/// [`FAER_LU_ABOVE`] coordinates (2.4× nalgebra's at n = 50) with the one-vector substitution
/// of [`ComplexLu`] (faer's blocked solve of one vector cost two thirds of its factorization
/// at n = 50), nalgebra's below, where faer's aligned allocations cost more than the
/// factorization.
enum TLu {
    Faer(ComplexLu),
    Small(nalgebra::LU<Complex64, nalgebra::Dyn, nalgebra::Dyn>),
}

impl TLu {
    /// The LU of T(s) = s²M + sC + K, built entry by entry straight into the factorization's
    /// matrix.
    #[allow(non_snake_case)]
    fn new(M: &DMatrix<f64>, C: &DMatrix<f64>, K: &DMatrix<Complex64>, s: Complex64) -> Self {
        let n = K.nrows();
        let s2 = s * s;
        let t = |i: usize, j: usize| s2 * M[(i, j)] + s * C[(i, j)] + K[(i, j)];
        if n > FAER_LU_ABOVE {
            Self::Faer(ComplexLu::new(faer::Mat::<Complex64>::from_fn(n, n, t)))
        } else {
            Self::Small(DMatrix::from_fn(n, n, t).lu())
        }
    }

    /// T(s)⁻¹ r, `None` where it is not finite (or the small LU is singular).
    fn solve(&self, r: &DVector<Complex64>) -> Option<DVector<Complex64>> {
        let x = match self {
            Self::Faer(lu) => DVector::from_vec(lu.solve(r.as_slice())),
            Self::Small(lu) => lu.solve(r)?,
        };
        x.iter()
            .all(|z| z.re.is_finite() && z.im.is_finite())
            .then_some(x)
    }
}

/// `m x` for a real `m` and a complex `x`: the real and imaginary parts of `x` each multiplied
/// by `m`, column by column (the order of nalgebra's product: the same sums).
fn real_mat_vec(m: &DMatrix<f64>, x: &DVector<Complex64>) -> DVector<Complex64> {
    let mut y = DVector::from_element(m.nrows(), Complex64::new(0.0, 0.0));
    for (j, col) in m.column_iter().enumerate() {
        let xj = x[j];
        for (yi, &mij) in y.iter_mut().zip(col.iter()) {
            *yi += xj * mij;
        }
    }
    y
}

/// Coordinates above which [`TLu`] is faer's.
const FAER_LU_ABOVE: usize = 8;

/// Which p-k equation is solved (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PkForm {
    /// Q(k) complex in the stiffness, eq. (1) (the seed's, Dimitriadis').
    #[default]
    Complex,
    /// Re Q as stiffness and Im Q/k as damping, eq. (1') (MSC Nastran's PK, Hassig 1971).
    Nastran,
    /// Q continued off the imaginary axis to first order, eq. (1''): damping right to O(ζ²).
    FirstOrder,
}

impl PkForm {
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "complex" => Some(Self::Complex),
            "nastran" => Some(Self::Nastran),
            "first-order" => Some(Self::FirstOrder),
            _ => None,
        }
    }
    pub fn name(&self) -> &'static str {
        match self {
            Self::Complex => "complex",
            Self::Nastran => "nastran",
            Self::FirstOrder => "first-order",
        }
    }
}

/// The first-order form's step in k for dQ/dk (central; one-sided at k < this). The table's
/// spline is smooth between knots; 1e-5 keeps round-off (Q ~ 1, ε/h ~ 1e-11) and truncation
/// (h² Q''' ~ 1e-10) both far below the damping's 1e-4.
pub const FIRST_ORDER_DK: f64 = 1e-5;
/// σ̄ iterations of the first-order form before giving up, and its convergence (the residual
/// of σ̄ = Re p·b/U, relative to |p|·b/U).
const FIRST_ORDER_ITERATIONS: usize = 60;
const FIRST_ORDER_RTOL: f64 = 1e-12;
/// Broyden iterations of the joint first-order solve before the nested one is tried instead.
const FIRST_ORDER_JOINT_ITERATIONS: usize = 30;

/// Nastran's form divides Im Q by k: at a static root (k = 0) it is taken at this k instead,
/// where `Im Q(k)/k` is its limit `d Im Q/dk (0)` to O(k²) (Im Q is odd in k).
pub const NASTRAN_K_FLOOR: f64 = 1e-6;

impl<'a> PkProblem<'a> {
    /// The complex form's problem, eq. (1).
    pub fn new(system: &'a AeroelasticSystem) -> Result<Self, StabilityError> {
        Self::with_form(system, PkForm::Complex)
    }

    /// The problem of either form.
    #[allow(non_snake_case)]
    pub fn with_form(system: &'a AeroelasticSystem, form: PkForm) -> Result<Self, StabilityError> {
        let s = system.structure();
        let Minv = s
            .mass()
            .clone()
            .try_inverse()
            .ok_or_else(|| LinalgError::Singular {
                what: "structural mass".into(),
                context: "the p-k method".into(),
            })?;
        let omega_ref = system.frequency_scale()?;
        Ok(Self {
            system,
            form,
            sigma_bar: std::cell::Cell::new(0.0),
            M: to_complex(s.mass()),
            M_re: s.mass().clone(),
            C_re: s.damping().clone(),
            Minv: to_complex(&Minv),
            K: to_complex(s.stiffness()),
            omega_ref,
        })
    }

    /// `p²M + pC_e + K − ½ρU²Q(k)` at (U, k), for shapes.
    fn matrices(&self, speed: f64, k: f64) -> (DMatrix<Complex64>, DMatrix<Complex64>) {
        let (keff, ceff) = self.matrices_real_c(speed, k);
        (keff, to_complex(&ceff))
    }

    /// [`Self::matrices`] with `C_e` real, as it is in every form (the structural damping, the
    /// hysteretic `K g/ω`, Nastran's `Im Q/k`): the same numbers, half the cost of its products.
    #[allow(non_snake_case)]
    fn matrices_real_c(&self, speed: f64, k: f64) -> (DMatrix<Complex64>, DMatrix<f64>) {
        let b = self.system.semichord();
        let q = 0.5 * self.system.density() * speed * speed;
        let omega = k * speed / b;
        let s = self.system.structure();
        let g = s.hysteretic_g();
        let mut Ceff = if omega > 0.0 && g > 0.0 {
            &self.C_re + s.stiffness() * (g / omega)
        } else if omega > 0.0 && s.hysteretic_stiffness().is_some() {
            &self.C_re + s.hysteretic_at(omega)
        } else {
            self.C_re.clone()
        };
        let Keff = match self.form {
            PkForm::Complex => &self.K - self.system.q(k) * Complex64::from(q),
            PkForm::FirstOrder => {
                let h = FIRST_ORDER_DK;
                let (lo, hi) = ((k - h).max(0.0), k + h);
                let dq_ds =
                    (self.system.q(hi) - self.system.q(lo)) * Complex64::new(0.0, -1.0 / (hi - lo));
                let qe = self.system.q(k) + dq_ds * Complex64::from(self.sigma_bar.get());
                &self.K - qe * Complex64::from(q)
            }
            PkForm::Nastran => {
                let qk = self.system.q(k);
                let qi = if k >= NASTRAN_K_FLOOR {
                    qk.map(|z| z.im / k)
                } else {
                    let q0 = self.system.q(NASTRAN_K_FLOOR);
                    q0.map(|z| z.im / NASTRAN_K_FLOOR)
                };
                Ceff -= qi * (q * b / speed);
                &self.K - qk.map(|z| Complex64::from(z.re * q))
            }
        };
        (Keff, Ceff)
    }

    /// The 2n eigenvalues p of eq. (1) at speed U with Q evaluated at k.
    #[allow(non_snake_case)]
    pub fn eigenvalues(&self, speed: f64, k: f64) -> Result<Vec<Complex64>, LinalgError> {
        let n = self.K.nrows();
        let (Keff, Ceff) = self.matrices(speed, k);
        let w = self.omega_ref;
        let mut E = DMatrix::<Complex64>::zeros(2 * n, 2 * n);
        for i in 0..n {
            E[(i, n + i)] = Complex64::new(1.0, 0.0);
        }
        E.view_mut((n, 0), (n, n))
            .copy_from(&(-(&self.Minv * Keff) / Complex64::from(w * w)));
        E.view_mut((n, n), (n, n))
            .copy_from(&(-(&self.Minv * Ceff) / Complex64::from(w)));
        let p = eigenvalues_complex(E, || format!("the p-k problem at U = {speed:?}, k = {k:?}"))?;
        Ok(p.into_iter().map(|z| z * w).collect())
    }

    /// The root of eq. (1) at (U, k) nearest `near`, by inverse iteration on the companion
    /// matrix `E` with n×n solves (`(E − σI)⁻¹[a; b]` is `u = −T(σ)⁻¹(M b + (C + σM) a)`,
    /// `v = a + σu`, with T(σ) = σ²M + σC + K), a fixed shift σ = `near` until the root is
    /// isolated (which converges to the eigenvalue nearest σ, the one [`Self::eigenvalues`]'s
    /// `nearest` picks), then (`rayleigh`) Rayleigh shifts to the last digit wherever the fixed
    /// shift converges slower than [`FAST_ROOT_KEEP_SHIFT`] an iteration. `None` when it
    /// does not converge in [`FAST_ROOT_ITERATIONS`] (the caller then solves the 2n×2n
    /// eigenproblem).
    #[allow(non_snake_case)]
    fn nearest_eigenvalue(
        &self,
        speed: f64,
        k: f64,
        near: Complex64,
        rayleigh: bool,
    ) -> Option<Complex64> {
        let n = self.K.nrows();
        let (Keff, Ceff) = self.matrices_real_c(speed, k);
        let M = &self.M_re;
        let norms = (M.norm(), Ceff.norm(), Keff.norm());
        let scale = |l: Complex64| l.norm_sqr() * norms.0 + l.norm() * norms.1 + norms.2;
        let factor = |s: Complex64| TLu::new(M, &Ceff, &Keff, s);
        // M and C_e are real: their products with a complex vector as two real ones.
        let real_times = |m: &DMatrix<f64>, x: &DVector<Complex64>| real_mat_vec(m, x);
        let solve = |lu: &TLu, r: &DVector<Complex64>| lu.solve(r);
        let mut sigma = near;
        let mut lu = factor(sigma);
        let mut a = DVector::from_fn(n, |i, _| Complex64::new(1.0, 0.1 * (i as f64 + 1.0)));
        let mut b = DVector::from_fn(n, |i, _| a[i] * sigma);
        // M a, C a and M b of the current iterate: the right-hand side of the next solve and
        // the residual share them (three products with n×n matrices per iteration).
        let mut ma = real_times(M, &a);
        let mut ca = real_times(&Ceff, &a);
        let mut mb = &ma * sigma;
        let mut polishing = false;
        let mut last_residual = f64::INFINITY;
        for _ in 0..FAST_ROOT_ITERATIONS {
            // −(M b + (C + σM) a)
            let rhs = -(&mb + &ca + &ma * sigma);
            let u = solve(&lu, &rhs)?;
            let v = &a + &u * sigma;
            let zz = a.norm_squared() + b.norm_squared();
            let zw = a.dotc(&u) + b.dotc(&v);
            if zw.norm() == 0.0 {
                return None;
            }
            let lambda = sigma + Complex64::from(zz) / zw;
            let norm = (u.norm_squared() + v.norm_squared()).sqrt();
            if !(norm.is_finite() && norm > 0.0 && lambda.re.is_finite() && lambda.im.is_finite()) {
                return None;
            }
            let inv = Complex64::from(1.0 / norm);
            // The new a = u/‖·‖, b = (a + σu)/‖·‖, so M b = (M a_old)/‖·‖ + σ M a.
            let ma_old = ma;
            (a, b) = (u * inv, v * inv);
            ma = real_times(M, &a);
            ca = real_times(&Ceff, &a);
            mb = ma_old * inv + &ma * sigma;
            let ka = &Keff * &a;
            let residual =
                (&ma * (lambda * lambda) + &ca * lambda + ka).norm() / (scale(lambda) * a.norm());
            if residual <= FAST_ROOT_RESIDUAL {
                return Some(lambda);
            }
            if rayleigh && (polishing || residual <= FAST_ROOT_ISOLATED) {
                polishing = true;
                // The fixed shift converges linearly at |λ − σ|/|λ₂ − σ|: while that rate is
                // below FAST_ROOT_KEEP_SHIFT a few more solves are cheaper than a new LU.
                if residual > FAST_ROOT_KEEP_SHIFT * last_residual {
                    sigma = lambda;
                    lu = factor(sigma);
                }
            }
            last_residual = residual;
        }
        None
    }

    /// The shape (generalized coordinates) of root p at (U, k).
    #[allow(non_snake_case)]
    pub fn shape(&self, speed: f64, k: f64, p: Complex64) -> Vec<Complex64> {
        let (Keff, Ceff) = self.matrices(speed, k);
        let m = to_complex(self.system.structure().mass());
        null_vector(m * (p * p) + Ceff * p + Keff)
    }

    /// [`Self::shape`], or `None` where the matrix has no null vector to find (non-finite
    /// entries), instead of [`null_vector`]'s fallback e₀: for a caller that must not start
    /// from a made-up shape.
    #[allow(non_snake_case)]
    pub fn try_shape(&self, speed: f64, k: f64, p: Complex64) -> Option<Vec<Complex64>> {
        let (Keff, Ceff) = self.matrices(speed, k);
        let m = to_complex(self.system.structure().mass());
        try_null_vector(m * (p * p) + Ceff * p + Keff)
    }

    /// Frequency matching for one mode from the estimate `guess`.
    pub fn solve(
        &self,
        speed: f64,
        guess: Complex64,
        mode: &str,
    ) -> Result<PkRoot, StabilityError> {
        let fast = self.K.nrows() > FAST_ROOT_MIN_DOF;
        let once = |guess: Complex64| self.match_frequency(speed, guess, mode, fast);
        if self.form != PkForm::FirstOrder {
            return once(guess);
        }
        if let Some(root) = self.first_order_joint(speed, guess) {
            return Ok(root);
        }
        // σ̄ = Re p(σ̄)·b/U around the frequency matching: the residual r(σ̄) = Re p·b/U − σ̄
        // is zeroed by the secant method from the fixed-point step (which alone contracts only
        // like ζ, and diverges for a heavily damped root at low speed).
        let b_over_u = self.system.semichord() / speed;
        let at = |sigma: f64, near: Complex64| {
            self.sigma_bar.set(sigma);
            once(near).map(|r| (r, r.p.re * b_over_u - sigma))
        };
        let mut s0 = guess.re * b_over_u;
        let (mut r0, mut g0) = at(s0, guess)?;
        let mut s1 = s0 + g0;
        let mut g_last = g0;
        for _ in 0..FIRST_ORDER_ITERATIONS {
            let (r1, g1) = at(s1, r0.p)?;
            if g1.abs() <= FIRST_ORDER_RTOL * r1.p.norm() * b_over_u {
                return Ok(r1);
            }
            let secant = s1 - g1 * (s1 - s0) / (g1 - g0);
            let next = if secant.is_finite() { secant } else { s1 + g1 };
            (s0, g0, r0) = (s1, g1, r1);
            g_last = g1;
            s1 = next;
        }
        Err(StabilityError::PkFirstOrderNotConverged {
            mode: mode.into(),
            speed,
            iterations: FIRST_ORDER_ITERATIONS,
            residual: g_last,
        })
    }

    /// [`Self::solve`]'s frequency matching of the complex or Nastran form with the full
    /// 2n×2n eigenproblem at every k, whatever the size of the model: the reference that the
    /// fast path of large models (n×n inverse iteration, above `FAST_ROOT_MIN_DOF` = 12
    /// coordinates) is checked against (tests/pk_fast_path.rs). The first-order form iterates σ̄
    /// around this and is not offered here.
    pub fn solve_full(
        &self,
        speed: f64,
        guess: Complex64,
        mode: &str,
    ) -> Result<PkRoot, StabilityError> {
        if self.form == PkForm::FirstOrder {
            return Err(StabilityError::InvalidSetting {
                field: "form".into(),
                value: self.form.name().into(),
                expected: "the complex or Nastran form (the first-order form iterates σ̄ around \
                           frequency matching)"
                    .into(),
            });
        }
        self.match_frequency(speed, guess, mode, false)
    }

    /// Frequency matching from `guess` with the eigenvalue nearest the last iterate picked at
    /// every k, by n×n inverse iteration when `fast` (else the full 2n×2n eigenproblem).
    fn match_frequency(
        &self,
        speed: f64,
        guess: Complex64,
        mode: &str,
        fast: bool,
    ) -> Result<PkRoot, StabilityError> {
        self.solve_with(
            speed,
            guess,
            mode,
            &|eigs: &[Complex64], near: Complex64| nearest(eigs, near).unwrap_or(0),
            PK_MAX_ITERATIONS,
            fast,
        )
    }

    /// The eigenvalue of eq. (1) (of this form, at the current σ̄) at (U, k) nearest `near`, for
    /// the joint first-order solve, whose `near` is the last iterate: by inverse iteration when
    /// it converges (Rayleigh shifts above [`FAST_ROOT_MIN_DOF`] coordinates as in p-k, a fixed
    /// shift below, which converges to the eigenvalue nearest it and no other), else from the
    /// full eigenproblem.
    fn root_near(&self, speed: f64, k: f64, near: Complex64) -> Result<Complex64, LinalgError> {
        let rayleigh = self.K.nrows() > FAST_ROOT_MIN_DOF;
        if let Some(p) = self.nearest_eigenvalue(speed, k, near, rayleigh) {
            return Ok(p);
        }
        let eigs = self.eigenvalues(speed, k)?;
        Ok(eigs[nearest(&eigs, near).unwrap_or(0)])
    }

    /// The first-order root from `guess`, with σ̄ and k iterated together: x = (σ̄, k) solves
    /// F(x) = p(x)·b/U − (σ̄ + ik) = 0 by Broyden's method (its Jacobian starts at −I, the
    /// fixed-point step, and is updated from each step). Every iteration is one eigenvalue,
    /// where the nested iteration (a frequency matching for each σ̄) takes five to ten. `None`
    /// (the caller then nests) for a root without an oscillatory guess, or one that does not
    /// converge in [`FIRST_ORDER_JOINT_ITERATIONS`].
    fn first_order_joint(&self, speed: f64, guess: Complex64) -> Option<PkRoot> {
        let b_over_u = self.system.semichord() / speed;
        let k_floor = PK_EPS_FACTOR * f64::EPSILON * self.omega_ref * b_over_u;
        let mut x = [guess.re * b_over_u, guess.im * b_over_u];
        if !(x[1] > PK_KFLOOR && x[0].is_finite() && x[1].is_finite()) {
            return None;
        }
        let residual = |x: [f64; 2], near: Complex64| -> Option<(Complex64, [f64; 2])> {
            self.sigma_bar.set(x[0]);
            let p = self.root_near(speed, x[1], near).ok()?;
            let f = [p.re * b_over_u - x[0], p.im * b_over_u - x[1]];
            (f[0].is_finite() && f[1].is_finite()).then_some((p, f))
        };
        let (mut p, mut f) = residual(x, guess)?;
        // The Jacobian estimate, row-major.
        let mut j: [[f64; 2]; 2] = [[-1.0, 0.0], [0.0, -1.0]];
        for _ in 0..FIRST_ORDER_JOINT_ITERATIONS {
            let k_tol = PK_KTOL.max(PK_EPS_FACTOR * f64::EPSILON * self.omega_ref / p.norm());
            if f[0].abs() <= FIRST_ORDER_RTOL * p.norm() * b_over_u
                && f[1].abs() <= k_tol * x[1].max(PK_KFLOOR) + k_floor
            {
                return Some(PkRoot {
                    p,
                    k: p.im * b_over_u,
                });
            }
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if !(det.is_finite() && det != 0.0) {
                return None;
            }
            let dx = [
                -(j[1][1] * f[0] - j[0][1] * f[1]) / det,
                -(-j[1][0] * f[0] + j[0][0] * f[1]) / det,
            ];
            let next = [x[0] + dx[0], x[1] + dx[1]];
            if next[1].is_nan() || next[1] <= 0.0 {
                return None;
            }
            let (p1, f1) = residual(next, p)?;
            let dx2 = dx[0] * dx[0] + dx[1] * dx[1];
            if dx2 == 0.0 {
                return None;
            }
            for (r, row) in j.iter_mut().enumerate() {
                let miss = f1[r] - f[r] - (row[0] * dx[0] + row[1] * dx[1]);
                row[0] += miss * dx[0] / dx2;
                row[1] += miss * dx[1] / dx2;
            }
            (x, p, f) = (next, p1, f1);
        }
        None
    }

    /// Frequency matching, choosing the root among the eigenvalues with `pick`, within
    /// `max_iterations`.
    fn solve_with(
        &self,
        speed: f64,
        guess: Complex64,
        mode: &str,
        pick: &dyn Fn(&[Complex64], Complex64) -> usize,
        max_iterations: usize,
        fast: bool,
    ) -> Result<PkRoot, StabilityError> {
        let b = self.system.semichord();
        let eval = |k: f64, near: Complex64| -> Result<(Complex64, f64), StabilityError> {
            let fast = if fast {
                self.nearest_eigenvalue(speed, k, near, true)
            } else {
                None
            };
            let p = match fast {
                Some(p) => p,
                None => {
                    let eigs = self.eigenvalues(speed, k)?;
                    eigs[pick(&eigs, near)]
                }
            };
            Ok((p, p.im.max(0.0) * b / speed))
        };
        // Relative to k, with an absolute floor: the k-equivalent of the eigenvalue's round-off
        // (a static root, k → 0, is known only that well).
        let k_floor = PK_EPS_FACTOR * f64::EPSILON * self.omega_ref * b / speed;
        let converged = |k: f64, kt: f64, p: Complex64| {
            let tol =
                PK_KTOL.max(PK_EPS_FACTOR * f64::EPSILON * self.omega_ref / p.norm().max(1e-300));
            (kt - k).abs() <= tol * k.max(PK_KFLOOR) + k_floor
        };
        // g(k) = Im p(k)·b/U − k = 0 ([`Matching`]).
        let mut k = guess.im.max(0.0) * b / speed;
        let (mut p, mut kt) = eval(k, guess)?;
        let mut m = Matching::default();
        for _ in 0..max_iterations {
            if converged(k, kt, p) {
                return Ok(PkRoot { p, k: kt });
            }
            let g = kt - k;
            m.record(k, g);
            // g < 0 again and again without a bracket: the root may have become real; k = 0
            // either is the solution (Im p = 0 there) or closes a bracket.
            if m.descending == 3 {
                let (p0, kt0) = eval(0.0, p)?;
                if converged(0.0, kt0, p0) {
                    return Ok(PkRoot { p: p0, k: kt0 });
                }
                m.pos = Some((0.0, kt0));
            }
            // A bracket narrower than the attainable accuracy: g jumps there (two roots trade
            // places as the nearest; at k → 0 the matched root is static to round-off).
            if let (Some((a, _)), Some((c, _))) = (m.pos, m.neg) {
                if (a - c).abs() <= PK_KTOL * a.max(c) + k_floor {
                    return Ok(PkRoot { p, k: kt.max(0.0) });
                }
            }
            let (next, p2, kt2) = m.step(k, g, kt, p, &eval)?;
            m.prev = Some((k, g));
            (k, kt, p) = (next, kt2, p2);
        }
        let k1 = k;
        Err(StabilityError::PkNotConverged {
            mode: mode.into(),
            speed,
            iterations: max_iterations,
            reduced_frequency: k1,
        })
    }

    /// The candidates of wind-off mode `m` at the first speed of a sweep (the roots with
    /// `Im p >= 0` at its wind-off reduced frequency `k`) and the cost of each:
    /// `(1 − MAC) + |p − iω|/ω_ref` against its wind-off shape and frequency. With `every`
    /// false only the costs that can be the smallest are computed, the others left at
    /// infinity: `1 − MAC >= 0`, so a candidate whose distance alone is above the smallest cost
    /// found (plus [`FIRST_ROW_MAC_ROUNDING`]) cannot be picked, and its shape (an n×n null
    /// vector) is not computed. `every` is for a mode that shares its k with another (rigid-body
    /// modes), whose costs enter an assignment.
    fn first_row_candidates(
        &self,
        speed: f64,
        k: f64,
        m: &crate::structure::WindOffMode,
        every: bool,
    ) -> Result<(Vec<Complex64>, Vec<f64>), StabilityError> {
        let eigs = self.eigenvalues(speed, k)?;
        let cands: Vec<Complex64> = eigs
            .into_iter()
            .filter(|p| p.im >= -1e-12 * self.omega_ref)
            .collect();
        let phi: Vec<Complex64> = m.shape.iter().map(|&v| Complex64::new(v, 0.0)).collect();
        // The matrices at (U, k) once for all the candidates' shapes ([`Self::shape`]'s).
        let (keff, ceff) = self.matrices(speed, k);
        let mass = &self.M;
        let distance =
            |p: Complex64| (p - Complex64::new(0.0, m.frequency)).norm() / self.omega_ref;
        let cost = |p: Complex64| {
            let s = null_vector(mass * (p * p) + &ceff * p + &keff);
            (1.0 - mac(&phi, &s)) + distance(p)
        };
        if every {
            let costs = cands.iter().map(|&p| cost(p)).collect();
            return Ok((cands, costs));
        }
        let mut order: Vec<usize> = (0..cands.len()).collect();
        order.sort_by(|&a, &b| distance(cands[a]).total_cmp(&distance(cands[b])));
        let mut costs = vec![f64::INFINITY; cands.len()];
        let mut best = f64::INFINITY;
        for i in order {
            if distance(cands[i]) > best + FIRST_ROW_MAC_ROUNDING {
                break;
            }
            costs[i] = cost(cands[i]);
            best = best.min(costs[i]);
        }
        Ok((cands, costs))
    }
}

/// The iterates of [`PkProblem::solve_with`]'s frequency matching, g(k) = Im p(k)·b/U − k = 0.
/// A bracket [k with g > 0, k with g < 0], once found, is refined by the Illinois secant.
/// Before that, a secant step from the last two iterates where it reduces |g|, else the
/// classical fixed-point step k ← Im p·b/U: that one converges (to k = 0 for a root that has
/// become real, g < 0 for every k > 0), the secant makes it fast and never wanders along a
/// flat, noisy g.
#[derive(Default)]
struct Matching {
    /// (k, g) with g > 0 and with g < 0.
    pos: Option<(f64, f64)>,
    neg: Option<(f64, f64)>,
    /// The iterate before.
    prev: Option<(f64, f64)>,
    /// The sign of the last g.
    side: i8,
    /// Iterates in a row with g < 0 and no bracket.
    descending: usize,
}

/// The root and matched k at a trial k from a nearby root (`solve_with`'s `eval`).
type MatchEval<'e> = dyn Fn(f64, Complex64) -> Result<(Complex64, f64), StabilityError> + 'e;

impl Matching {
    /// Takes g = g(k) into the bracket (halving the other end's g when the same side comes
    /// twice: Illinois) and the count of descents.
    fn record(&mut self, k: f64, g: f64) {
        if g > 0.0 {
            if self.side == 1 {
                if let Some(n) = self.neg.as_mut() {
                    n.1 *= 0.5;
                }
            }
            self.pos = Some((k, g));
            self.side = 1;
        } else {
            if self.side == -1 {
                if let Some(q) = self.pos.as_mut() {
                    q.1 *= 0.5;
                }
            }
            self.neg = Some((k, g));
            self.side = -1;
        }
        self.descending = if self.pos.is_none() && g < 0.0 {
            self.descending + 1
        } else {
            0
        };
    }

    /// The next iterate (k, p, matched k) from k with g and its matched `kt` and root `p`.
    fn step(
        &self,
        k: f64,
        g: f64,
        kt: f64,
        p: Complex64,
        eval: &MatchEval,
    ) -> Result<(f64, Complex64, f64), StabilityError> {
        if let (Some((a, ga)), Some((c, gc))) = (self.pos, self.neg) {
            let x = a - ga * (c - a) / (gc - ga);
            let x = if x.is_finite() && x > a.min(c) && x < a.max(c) {
                x
            } else {
                0.5 * (a + c)
            };
            let (p2, kt2) = eval(x, p)?;
            return Ok((x, p2, kt2));
        }
        let secant = self.prev.and_then(|(k0, g0)| {
            let x = k - g * (k - k0) / (g - g0);
            (x.is_finite() && x >= 0.0).then_some(x)
        });
        if let Some(x) = secant {
            let (p2, kt2) = eval(x, p)?;
            if (kt2 - x).abs() < g.abs() {
                return Ok((x, p2, kt2));
            }
        }
        let x = kt.max(0.0);
        let (p2, kt2) = eval(x, p)?;
        Ok((x, p2, kt2))
    }
}

/// How far below 0 rounding can put `1 − MAC` (MAC ≤ 1 by Cauchy–Schwarz; its rounding is
/// some n·ε, 1e-14 for 50 coordinates): the margin of [`PkProblem::first_row_candidates`]'s
/// bound, 100 times that.
const FIRST_ROW_MAC_ROUNDING: f64 = 1e-12;

/// The roots of every wind-off mode at the first speed of a sweep: each mode takes the root
/// whose shape matches its wind-off shape (MAC, optimal assignment over the roots with
/// `Im p >= 0`), then matches frequency from there. Above [`PARALLEL_ROWS_ABOVE`] modes the
/// candidates are found on two threads (contiguous halves, each mode alone with its own
/// problem: the same candidates as on one thread).
fn first_row(problems: &mut [PkProblem; 2], speed: f64) -> Result<Vec<PkRoot>, StabilityError> {
    let system = problems[0].system;
    let modes = system.wind_off_modes();
    let b = system.semichord();
    let ks: Vec<f64> = modes.iter().map(|m| m.frequency * b / speed).collect();
    // A mode that shares its k with another, bit for bit (rigid-body modes all have k = 0).
    let shared: Vec<bool> = (0..modes.len())
        .map(|j| (0..modes.len()).any(|i| i != j && ks[i].to_bits() == ks[j].to_bits()))
        .collect();
    type Candidates = Vec<(Vec<Complex64>, Vec<f64>)>;
    let find = |p: &PkProblem, from: usize, to: usize| -> Result<Candidates, StabilityError> {
        (from..to)
            .map(|j| p.first_row_candidates(speed, ks[j], &modes[j], shared[j]))
            .collect()
    };
    let guesses: Candidates = if modes.len() <= PARALLEL_ROWS_ABOVE {
        find(&problems[0], 0, modes.len())?
    } else {
        let half = modes.len().div_ceil(2);
        let [p0, p1] = &mut *problems;
        let find = &find;
        let (a, c) =
            crate::parallel::join(|| find(p0, 0, half), move || find(p1, half, modes.len()));
        let mut all = a?;
        all.extend(c?);
        all
    };
    let pick = first_row_picks(&guesses, &ks);
    let starts: Vec<Complex64> = modes
        .iter()
        .enumerate()
        .map(|(j, m)| {
            guesses[j]
                .0
                .get(pick[j])
                .copied()
                .unwrap_or(Complex64::new(0.0, m.frequency))
        })
        .collect();
    solve_row(problems, modes, speed, &starts)
}

/// Each mode's candidate of [`first_row`]: its cheapest; modes that share a candidate set (the
/// same k, as rigid-body modes all at k = 0) take distinct ones by an optimal assignment.
fn first_row_picks(guesses: &[(Vec<Complex64>, Vec<f64>)], ks: &[f64]) -> Vec<usize> {
    let mut pick: Vec<usize> = guesses
        .iter()
        .map(|(_, cost)| {
            (0..cost.len())
                .min_by(|&a, &b| cost[a].total_cmp(&cost[b]))
                .unwrap_or(0)
        })
        .collect();
    let mut done = vec![false; ks.len()];
    for j in 0..ks.len() {
        if done[j] {
            continue;
        }
        // The same k, bit for bit (rigid-body modes all have k = 0).
        let group: Vec<usize> = (j..ks.len())
            .filter(|&i| ks[i].to_bits() == ks[j].to_bits())
            .collect();
        for &i in &group {
            done[i] = true;
        }
        let ncand = guesses[j].0.len();
        if group.len() > 1 && group.len() <= ncand {
            let cost = DMatrix::from_fn(group.len(), ncand, |r, c| guesses[group[r]].1[c]);
            for (r, c) in assignment(&cost).into_iter().enumerate() {
                pick[group[r]] = c;
            }
        }
    }
    pick
}

/// Checks a sweep: non-empty, finite, > 0, strictly increasing.
pub(crate) fn validate_speeds(speeds: &[f64]) -> Result<(), StabilityError> {
    if speeds.is_empty() {
        return Err(StabilityError::InvalidSetting {
            field: "speeds".into(),
            value: "[]".into(),
            expected: "at least one speed".into(),
        });
    }
    for w in speeds.windows(2) {
        if !(w[1].is_finite() && w[1] > w[0]) {
            return Err(StabilityError::InvalidSetting {
                field: "speeds".into(),
                value: format!("{} after {}", w[1], w[0]),
                expected: "strictly increasing speeds".into(),
            });
        }
    }
    if !(speeds[0].is_finite() && speeds[0] > 0.0) {
        return Err(StabilityError::InvalidSetting {
            field: "speeds".into(),
            value: speeds[0].to_string(),
            expected: "finite speeds > 0".into(),
        });
    }
    Ok(())
}

/// The flutter mode at a crossing: the null vector of the flutter matrix at p = iω and
/// k = ωb/U (generalized coordinates, complex: amplitudes and phases of the neutral
/// oscillation), from the frequency domain, whatever method found the point.
pub fn flutter_mode_shape(
    system: &AeroelasticSystem,
    point: &FlutterPoint,
) -> Result<Vec<Complex64>, StabilityError> {
    try_null_vector(flutter_matrix(system, point)?).ok_or(StabilityError::NoModeShape {
        speed: point.speed,
        frequency: point.frequency,
    })
}

/// The flutter matrix at a crossing, `D = −ω²M + iω C_e + K − ½ρU² Q(k)` with p = iω and
/// k = ωb/U (hysteretic g as `gK/ω`, i.e. `igK`): singular at a crossing, its null vector the
/// flutter eigenvector ([`super::eigenvector`]).
pub fn flutter_matrix(
    system: &AeroelasticSystem,
    point: &FlutterPoint,
) -> Result<DMatrix<Complex64>, StabilityError> {
    let problem = PkProblem::new(system)?;
    let k = point.frequency * system.semichord() / point.speed;
    let p = Complex64::new(0.0, point.frequency);
    let (keff, ceff) = problem.matrices(point.speed, k);
    let m = to_complex(system.structure().mass());
    Ok(m * (p * p) + ceff * p + keff)
}

/// The shapes of the flutter points where a mode becomes unstable (or may: the determinant
/// does not tell), skipping zero-frequency points.
pub fn flutter_mode_shapes(
    system: &AeroelasticSystem,
    points: &[FlutterPoint],
) -> Result<Vec<FlutterModeShape>, StabilityError> {
    points
        .iter()
        .filter(|p| p.onset != Some(false) && p.frequency > 0.0)
        .map(|p| {
            Ok(FlutterModeShape {
                point: p.clone(),
                shape: flutter_mode_shape(system, p)?,
            })
        })
        .collect()
}

/// Speeds of the p-k sweep that follows the modes from wind-off to a point in
/// [`name_by_continuation`].
pub const CONTINUATION_SPEEDS: usize = 100;

/// The names of `points` (zero-damping points found by a method that does not follow modes
/// in speed, such as the flutter determinant, whose branches are followed in k and named at
/// the largest k) as p-k and the state-space sweep name them: after the wind-off mode whose p-k
/// branch, followed in speed from U/100 to the point's speed, reaches the point (the root
/// nearest iω there). Returns the renamed points.
pub fn name_by_continuation(
    system: &AeroelasticSystem,
    points: &[FlutterPoint],
) -> Result<Vec<FlutterPoint>, StabilityError> {
    points
        .iter()
        .map(|p| {
            let speeds: Vec<f64> = (1..=CONTINUATION_SPEEDS)
                .map(|i| p.speed * i as f64 / CONTINUATION_SPEEDS as f64)
                .collect();
            let sweep = pk_sweep(system, &speeds)?;
            let at = Complex64::new(0.0, p.frequency);
            let name = sweep
                .roots
                .last()
                .and_then(|row| {
                    row.iter()
                        .enumerate()
                        .min_by(|a, b| (a.1.p - at).norm().total_cmp(&(b.1.p - at).norm()))
                })
                .map(|(j, _)| sweep.mode_names[j].clone())
                .unwrap_or_else(|| p.mode.clone());
            Ok(FlutterPoint {
                mode: name,
                ..p.clone()
            })
        })
        .collect()
}

/// Rows of more modes than this are solved on two threads.
const PARALLEL_ROWS_ABOVE: usize = 12;

/// A warning per mode whose reported root is no root of the flutter equation: at k = 0 with
/// Im p < 0 (the lower half of a pair that is oscillatory at k = 0), which k = max(Im p, 0)·b/U
/// takes for a fixed point. Past a divergence the continuation can end there (HA145A c.g. 45 %
/// above 220 ft/s); a static-root rule that moves such a root to its conjugate's branch fixes
/// HA145A but makes other sweeps merge two modes (the DLM plate at 279 m/s), so for now the rows
/// are kept and said to be wrong.
fn unmatched_warnings(
    speeds: &[f64],
    roots: &[Vec<PkRoot>],
    names: &[String],
    omega_max: f64,
) -> Vec<String> {
    let unmatched = |r: &PkRoot| r.k == 0.0 && r.p.im < -STATIC_FRACTION * omega_max;
    (0..names.len())
        .filter_map(|j| {
            let at: Vec<usize> = (0..roots.len())
                .filter(|&i| unmatched(&roots[i][j]))
                .collect();
            let (&first, &last) = (at.first()?, at.last()?);
            Some(format!(
                "p-k: mode `{}` has no matched root at {} speed(s) from U = {} to {} (at k = 0 \
                 its root is p = {:.5} {:+.5}i, the lower half of an oscillatory pair, not a \
                 root of the flutter equation): those rows are not p-k's answer; use --method \
                 statespace there",
                names[j],
                at.len(),
                speeds[first],
                speeds[last],
                roots[first][j].p.re,
                roots[first][j].p.im
            ))
        })
        .collect()
}

/// The row at `u1` by marching from the row `from` at `u0` in 2, 4, … sub-steps (not
/// recorded) until no two modes share a root, at most [`PK_MAX_HALVINGS`] times.
fn march(
    problems: &mut [PkProblem; 2],
    modes: &[crate::structure::WindOffMode],
    (u0, u1): (f64, f64),
    from: &[PkRoot],
    omega_max: f64,
) -> Result<Vec<PkRoot>, StabilityError> {
    for halvings in 1..=PK_MAX_HALVINGS {
        let n = 1usize << halvings;
        let mut prev: Vec<Complex64> = from.iter().map(|r| r.p).collect();
        let mut row = Vec::new();
        for m in 1..=n {
            let um = u0 + (u1 - u0) * m as f64 / n as f64;
            row = solve_row(problems, modes, um, &prev)?;
            prev = row.iter().map(|r| r.p).collect();
        }
        if !merged(&row, omega_max) {
            return Ok(row);
        }
    }
    Err(StabilityError::PkBranchesMerged {
        speed: u1,
        step: u1 - u0,
    })
}

/// One row of a p-k sweep: every mode at `u` from its guess. The modes are independent: large
/// models solve them on two threads (contiguous halves, each with its own problem: the same
/// roots as on one thread).
fn solve_row(
    problems: &mut [PkProblem; 2],
    modes: &[crate::structure::WindOffMode],
    u: f64,
    guesses: &[Complex64],
) -> Result<Vec<PkRoot>, StabilityError> {
    let one = move |p: &PkProblem, ms: &[crate::structure::WindOffMode], gs: &[Complex64]| {
        ms.iter()
            .zip(gs)
            .map(|(mode, g)| p.solve(u, *g, &mode.name))
            .collect::<Result<Vec<_>, _>>()
    };
    if modes.len() <= PARALLEL_ROWS_ABOVE {
        return one(&problems[0], modes, guesses);
    }
    let half = modes.len().div_ceil(2);
    let (m0, m1) = modes.split_at(half);
    let (g0, g1) = guesses.split_at(half);
    let [p0, p1] = problems;
    let (a, b) = crate::parallel::join(|| one(p0, m0, g0), move || one(p1, m1, g1));
    let mut row = a?;
    row.extend(b?);
    Ok(row)
}

/// p-k over the given speeds (ascending, > 0), each mode continued from the previous speed,
/// with every zero crossing of a damping refined to [`CROSSING_RTOL`](super::CROSSING_RTOL) and checked.
pub fn pk_sweep(system: &AeroelasticSystem, speeds: &[f64]) -> Result<PkSweep, StabilityError> {
    pk_sweep_with(system, speeds, PkForm::Complex)
}

/// [`pk_sweep`] of either form (module doc).
pub fn pk_sweep_with(
    system: &AeroelasticSystem,
    speeds: &[f64],
    form: PkForm,
) -> Result<PkSweep, StabilityError> {
    validate_speeds(speeds)?;
    // One problem per thread of a row (its first-order σ̄ is per solve, so not shared).
    let mut problems = [
        PkProblem::with_form(system, form)?,
        PkProblem::with_form(system, form)?,
    ];
    let modes = system.wind_off_modes();
    let omega_max = system.omega_max();
    let names: Vec<String> = modes.iter().map(|m| m.name.clone()).collect();
    let inert = system.aero_inert_modes(&inert_probe(system));
    // From wind-off, whatever the first requested speed: the ladder's rows are not recorded.
    let ladder = wind_off_ladder(system, speeds[0]);
    let all: Vec<f64> = ladder.iter().chain(speeds).copied().collect();
    let mut roots = sweep_rows(&mut problems, &all)?;
    let roots = roots.split_off(ladder.len());
    let speeds = &all[ladder.len()..];
    let (mut flutter, mut warnings) =
        sweep_crossings(&problems[0], speeds, &roots, &names, &inert)?;
    for (j, _) in inert.iter().enumerate().filter(|x| *x.1) {
        warnings.push(format!(
            "mode `{}` has no aerodynamic coupling: its damping is the structural one and no \
             crossing of it is flutter",
            names[j]
        ));
    }
    warnings.extend(unmatched_warnings(speeds, &roots, &names, omega_max));
    flutter.sort_by(|a, b| a.speed.total_cmp(&b.speed));
    let k_max_used = roots.iter().flatten().map(|r| r.k).fold(0.0, f64::max);
    warnings.extend(extrapolation_warnings(system, &flutter));
    warnings.extend(onset_warnings(speeds, &roots, &names, &inert));
    Ok(PkSweep {
        speeds: speeds.to_vec(),
        mode_names: names,
        roots,
        flutter,
        k_max_used,
        warnings,
    })
}

/// Every mode's root at each of `speeds`, each continued from the speeds before (linear
/// extrapolation in speed), marching in finer sub-steps where two modes meet on one root.
fn sweep_rows(
    problems: &mut [PkProblem; 2],
    speeds: &[f64],
) -> Result<Vec<Vec<PkRoot>>, StabilityError> {
    let system = problems[0].system;
    let modes = system.wind_off_modes();
    let omega_max = system.omega_max();
    let mut roots: Vec<Vec<PkRoot>> = Vec::with_capacity(speeds.len());
    for (i, &u) in speeds.iter().enumerate() {
        let mut row = if i == 0 {
            first_row(problems, u)?
        } else {
            let guesses: Vec<Complex64> = (0..modes.len())
                .map(|j| match i {
                    1 => roots[0][j].p,
                    _ => {
                        // Linear extrapolation in speed keeps branches apart where they approach.
                        let (a, b) = (roots[i - 2][j].p, roots[i - 1][j].p);
                        let t = (u - speeds[i - 1]) / (speeds[i - 1] - speeds[i - 2]);
                        b + (b - a) * t
                    }
                })
                .collect();
            solve_row(problems, modes, u, &guesses)?
        };
        // Two modes matched to one root: the step was too coarse for the continuation. March
        // from the previous speed in finer sub-steps (not recorded) to keep the branches apart.
        if i == 0 && merged(&row, omega_max) {
            return Err(StabilityError::PkBranchesMerged { speed: u, step: u });
        }
        if i > 0 && merged(&row, omega_max) {
            let (u0, from) = (speeds[i - 1], &roots[i - 1]);
            row = march(problems, modes, (u0, u), from, omega_max)?;
        }
        roots.push(row);
    }
    Ok(roots)
}

/// The zero-damping crossings of the sweep's `roots` (modes not `inert`), each refined, and
/// the warnings of those that jump.
fn sweep_crossings(
    problem: &PkProblem,
    speeds: &[f64],
    roots: &[Vec<PkRoot>],
    names: &[String],
    inert: &[bool],
) -> Result<(Vec<FlutterPoint>, Vec<String>), StabilityError> {
    let omega_max = problem.system.omega_max();
    let mut flutter = Vec::new();
    let mut warnings = Vec::new();
    for j in 0..names.len() {
        if inert[j] {
            continue;
        }
        for i in 1..speeds.len() {
            let (r0, r1) = (roots[i - 1][j], roots[i][j]);
            if (r0.p.re > 0.0) == (r1.p.re > 0.0)
                || r0.damping().abs().max(r1.damping().abs()) <= ZETA_NOISE
            {
                continue;
            }
            let (u0, u1) = (speeds[i - 1], speeds[i]);
            let root = |u: f64| -> Result<(Complex64, f64), StabilityError> {
                let t = (u - u0) / (u1 - u0);
                let r = problem.solve(u, r0.p + (r1.p - r0.p) * t, &names[j])?;
                // A matched root has Im p >= 0; one below zero has gone real (static).
                Ok((Complex64::new(r.p.re, r.p.im.max(0.0)), r.k))
            };
            let ends = ((u0, r0.p.re), (u1, r1.p.re));
            match refine_crossing("p-k", &names[j], ends.0, ends.1, omega_max, root)?.1 {
                Refined::Flutter(point) => flutter.push(point),
                Refined::Static => {} // divergence, reported by the static analysis
                Refined::Jump(warning) => warnings.push(warning),
            }
        }
    }
    Ok((flutter, warnings))
}

/// Speeds from near wind-off up to (not including) `first`, at which a sweep that starts at
/// `first` is continued before it records anything: each mode is then found where it is still
/// near its wind-off root (k = [`LADDER_K`] for the lowest mode) and followed in speed to the
/// first requested one, so a sweep may start past a coalescence (a short sweep around a flutter
/// point, matched points at altitude) without two modes meeting on one root. Empty when `first`
/// is already that low.
///
/// The aerodynamic perturbation of a mode grows as 1/k², so the ladder starts where the
/// *lowest* elastic mode (above [`STATIC_FRACTION`] of the highest) has k = [`LADDER_K`]:
/// started where only the highest mode did, Goland's wing (8 modes, ω from 49 to 1500 rad/s)
/// had no ladder below 130 m/s and its bending and torsion modes met on one root there.
fn wind_off_ladder(system: &AeroelasticSystem, first: f64) -> Vec<f64> {
    let omega_max = system.omega_max();
    let omega_low = system
        .wind_off_modes()
        .iter()
        .map(|m| m.frequency)
        .filter(|&w| w > STATIC_FRACTION * omega_max)
        .fold(omega_max, f64::min);
    let low = system.semichord() * omega_low / LADDER_K;
    if !(low > 0.0 && first > 2.0 * low) {
        return Vec::new();
    }
    let ratio = first / low;
    // As many steps as keep them LADDER_STEP_RATIO apart, at most LADDER_STEPS.
    let steps = ((ratio.ln() / LADDER_STEP_RATIO.ln()).ceil() as usize).clamp(1, LADDER_STEPS);
    (0..steps)
        .map(|i| low * ratio.powf(i as f64 / steps as f64))
        .collect()
}

/// The ladder starts where the lowest elastic wind-off mode has this reduced frequency (the
/// aerodynamic forces a small perturbation of every mode).
const LADDER_K: f64 = 20.0;
/// Geometric steps of the ladder at most (each may be halved like any other step).
const LADDER_STEPS: usize = 40;
/// Speed ratio of two steps of the ladder at most: a ladder that spans less than
/// 1.1^[`LADDER_STEPS`] takes fewer steps (Goland's wing from 2.24 m/s to a sweep's first 5 m/s:
/// 9 instead of 40, which were half the rows of the verification's p-k sweep of the 50-mode
/// wing). 40 steps to 130 m/s, as the matched points of Goland's wing at altitude climb, are
/// 1.107 apart.
const LADDER_STEP_RATIO: f64 = 1.1;

/// A crossing at a reduced frequency beyond a table's last knot uses extrapolated Q(k): the
/// answer is then only as good as the extrapolation (and a semichord that is the reference chord
/// instead of REFC/2 puts every k a factor 2 off).
fn extrapolation_warnings(system: &AeroelasticSystem, flutter: &[FlutterPoint]) -> Vec<String> {
    let Some(top) = system.aero().table_k().and_then(|k| k.last().copied()) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    if let Some(k1) = system.aero().table_zero_from() {
        out.push(format!(
            "the table starts at k = {k1}, not 0: Q(0) is taken as Re Q({k1}) (what static \
             divergence and the RFA's exact fit at k = 0 use), an error of O(k) there; tabulate \
             k = 0 (or as small a k as the panel code allows) if divergence matters"
        ));
    }
    if let Some(knots) = system.aero().table_k() {
        let imaginary = knots
            .iter()
            .filter(|&&k| k > 0.0)
            .map(|&k| system.q(k).iter().map(|z| z.im.abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        if imaginary <= 0.0 && knots.iter().any(|&k| k > 0.0) {
            out.push(
                "every tabulated Q(k) is real (no imaginary part at any k > 0): the table has no \
                 aerodynamic damping, which a QHH written without its imaginary parts (a wrong \
                 OUTPUT4 form, or real-only records) gives; flutter found from it is not physical"
                    .to_string(),
            );
        }
    }
    out.extend(
        flutter
            .iter()
            .filter(|f| f.reduced_frequency > top * (1.0 + 1e-9))
            .map(|f| {
                format!(
                "p-k: the crossing of `{}` at U = {:.6} is at k = {:.4}, beyond the table's last \
                 knot k = {top}: Q(k) there is extrapolated, and the crossing is only as good as \
                 the extrapolation (check the table's range and the semichord, b = REFC/2 in \
                 Nastran's terms)",
                f.mode, f.speed, f.reduced_frequency
            )
            }),
    );
    out
}

/// A mode already unstable at the sweep's first speed crossed below it: no crossing in the
/// sweep shows it, so it is said.
fn onset_warnings(
    speeds: &[f64],
    roots: &[Vec<PkRoot>],
    names: &[String],
    inert: &[bool],
) -> Vec<String> {
    let Some(first) = roots.first() else {
        return Vec::new();
    };
    first
        .iter()
        .enumerate()
        .filter(|(j, r)| !inert[*j] && r.p.re > 0.0 && r.damping().abs() > ZETA_NOISE)
        .map(|(j, r)| {
            format!(
                "p-k: mode `{}` is already unstable at the first speed U = {} (damping {:+.5}): \
                 it crosses below the sweep, which cannot show where (start the sweep lower)",
                names[j],
                speeds[0],
                r.damping()
            )
        })
        .collect()
}

/// Reduced frequencies at which aerodynamic coupling is probed (inside a table's range).
pub(crate) fn inert_probe(system: &AeroelasticSystem) -> Vec<f64> {
    let top = system.aero().k_max().unwrap_or(1.0);
    [0.0, 0.05, 0.2, 0.5, 1.0].iter().map(|f| f * top).collect()
}

/// The wind-off modes without aerodynamic coupling at [`inert_probe`]'s reduced frequencies,
/// by name: their branches stay exactly real, their Im ω is round-off, and no crossing of
/// theirs is flutter (the determinant and the K method skip them).
pub(crate) fn inert_mode_names(system: &AeroelasticSystem) -> Vec<String> {
    let inert = system.aero_inert_modes(&inert_probe(system));
    system
        .wind_off_modes()
        .iter()
        .zip(&inert)
        .filter(|(_, i)| **i)
        .map(|(m, _)| m.name.clone())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::case::fixtures::section;

    /// `real_mat_vec` is the complex product with the real matrix promoted, bit for bit (the
    /// same products in nalgebra's column order, only the multiplications by zero dropped):
    /// p-k's roots depend on it being so.
    #[test]
    fn real_mat_vec_is_nalgebras_product_bit_for_bit() {
        let mut uniform = crate::linalg::uniform_sequence(0x9e37_79b9_7f4a_7c15);
        let mut next = || uniform() - 0.5;
        for (rows, cols) in [(1, 1), (3, 5), (12, 12), (50, 50)] {
            let m = DMatrix::from_fn(rows, cols, |_, _| next() * 1e3);
            let x = DVector::from_fn(cols, |_, _| Complex64::new(next(), next() * 1e-4));
            let ours = real_mat_vec(&m, &x);
            let nalgebra = m.map(|v| Complex64::new(v, 0.0)) * &x;
            for (a, b) in ours.iter().zip(nalgebra.iter()) {
                assert_eq!(
                    (a.re.to_bits(), a.im.to_bits()),
                    (b.re.to_bits(), b.im.to_bits()),
                    "{rows}×{cols}: {a} vs {b}"
                );
            }
        }
    }

    /// Nastran's form crosses where the complex form does (at p = iω the two equations are
    /// one), and off the boundary it is a different answer: on the default section at 15 m/s
    /// the dampings differ (measured: 3.5e-4 at most, in ζ; compared at 1e-4).
    /// Its matrices are real, so the conjugate of a root is a root.
    #[test]
    fn nastrans_form_crosses_where_the_complex_form_does() {
        let m = section();
        let speeds: Vec<f64> = (1..=40).map(f64::from).collect();
        let c = pk_sweep_with(m.system(), &speeds, PkForm::Complex).unwrap();
        let n = pk_sweep_with(m.system(), &speeds, PkForm::Nastran).unwrap();
        assert!(!c.flutter.is_empty());
        assert_eq!(c.flutter.len(), n.flutter.len());
        for (a, b) in c.flutter.iter().zip(&n.flutter) {
            assert!((a.speed - b.speed).abs() <= 1e-9 * a.speed, "{a:?} {b:?}");
            assert!((a.frequency - b.frequency).abs() <= 1e-9 * a.frequency);
        }
        let i = 14; // U = 15 m/s
        let most = (0..c.mode_names.len())
            .map(|j| (c.roots[i][j].damping() - n.roots[i][j].damping()).abs())
            .fold(0.0, f64::max);
        eprintln!("largest damping difference at 15 m/s: {most:.4}");
        assert!(most > 1e-4, "{most}");
        let problem = PkProblem::with_form(m.system(), PkForm::Nastran).unwrap();
        let r = n.roots[i][0];
        let eig = problem.eigenvalues(15.0, r.k).unwrap();
        let near = |z: Complex64| {
            eig.iter()
                .map(|e| (e - z).norm())
                .fold(f64::INFINITY, f64::min)
        };
        assert!(near(r.p.conj()) <= 1e-9 * r.p.norm());
    }

    /// A sweep of one speed is continued from wind-off like any other: on Goland's wing at
    /// 130 m/s (below flutter, 136.95 m/s) each mode keeps its own root, the roots of the
    /// sweep 120, 130 at 130 (measured 1.1e-13 apart). The ladder used to start where only the
    /// highest mode (1500 rad/s) was near wind-off, i.e. not at all below 130 m/s, and bending1
    /// took torsion1's root, unnoticed.
    #[test]
    fn one_speed_is_continued_from_wind_off_on_a_wide_band_of_modes() {
        const SAME_ROOT_RTOL: f64 = 1e-12;
        let text =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/goland.json"))
                .unwrap();
        let m = crate::Model::from_json_str(&text, "goland.json").unwrap();
        let one = pk_sweep(m.system(), &[130.0]).unwrap();
        let two = pk_sweep(m.system(), &[120.0, 130.0]).unwrap();
        assert!(!merged(&one.roots[0], m.system().omega_max()));
        let worst = one.roots[0]
            .iter()
            .zip(&two.roots[1])
            .map(|(a, b)| (a.p - b.p).norm() / b.p.norm())
            .fold(0.0, f64::max);
        eprintln!("one speed against a sweep at 130 m/s: {worst:.1e}");
        assert!(worst <= SAME_ROOT_RTOL, "{worst}");
    }

    /// The ladder to a sweep's first speed: steps at most [`LADDER_STEP_RATIO`] apart, at most
    /// [`LADDER_STEPS`] of them, from where the lowest mode has k = [`LADDER_K`]: on Goland's
    /// wing (lowest mode 49 rad/s, b = 0.9144 m: from 2.24 m/s) 9 steps to 5 m/s, 40 to 130 m/s
    /// (1.107 apart), none to 4 m/s (less than twice the start).
    #[test]
    fn the_ladder_takes_steps_at_most_ten_per_cent_apart() {
        let text =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/goland.json"))
                .unwrap();
        let m = crate::Model::from_json_str(&text, "goland.json").unwrap();
        let ratios = |first: f64| {
            let l = wind_off_ladder(m.system(), first);
            let mut r: Vec<f64> = l.windows(2).map(|w| w[1] / w[0]).collect();
            if let Some(last) = l.last() {
                r.push(first / last);
            }
            (l.len(), r.into_iter().fold(0.0, f64::max))
        };
        let (n, worst) = ratios(5.0);
        assert_eq!(n, 9);
        assert!(worst <= LADDER_STEP_RATIO, "{worst}");
        let (n, worst) = ratios(130.0);
        assert_eq!(n, LADDER_STEPS);
        assert!(worst <= 1.11, "{worst}");
        assert_eq!(ratios(4.0).0, 0);
    }

    /// Frequency matching that runs out of iterations is `PkNotConverged`, naming the mode,
    /// the speed, the budget and the last k; the same start converges within the default
    /// budget, to a root whose frequency matches its k (g = Im p·b/U − k = 0).
    #[test]
    fn frequency_matching_out_of_iterations_is_an_error_naming_the_mode() {
        let m = section();
        let problem = PkProblem::new(m.system()).unwrap();
        let speed = 20.0;
        // Twice the uncoupled pitch frequency: far from the pitch root's match at 20 m/s.
        let guess = Complex64::new(0.0, 2.0 * (37.3f64 / 0.0135).sqrt());
        let nearest_root = |eigs: &[Complex64], near: Complex64| nearest(eigs, near).unwrap_or(0);
        let e = problem
            .solve_with(speed, guess, "pitch", &nearest_root, 1, false)
            .unwrap_err();
        match &e {
            StabilityError::PkNotConverged {
                mode,
                speed: u,
                iterations,
                reduced_frequency,
            } => {
                assert_eq!((mode.as_str(), *u, *iterations), ("pitch", speed, 1));
                assert!(reduced_frequency.is_finite() && *reduced_frequency > 0.0);
            }
            other => panic!("{other:?}"),
        }
        let text = e.to_string();
        assert!(
            text.contains("`pitch`") && text.contains("did not converge"),
            "{text}"
        );
        let root = problem
            .solve_with(
                speed,
                guess,
                "pitch",
                &nearest_root,
                PK_MAX_ITERATIONS,
                false,
            )
            .unwrap();
        let b = m.system().semichord();
        assert!(
            (root.p.im * b / speed - root.k).abs() <= 1e-12 * root.k,
            "{root:?}"
        );
    }
}
