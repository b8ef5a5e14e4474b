//! Karpel's minimum-state rational function approximation (ZAERO's MINSTAT):
//!
//! ```text
//! Q(s) ≈ A0 + A1 s + A2 s² + D (sI − R)⁻¹ E s,      s = ik,  R = diag(r_1 … r_nl), r_l < 0
//! ```
//!
//! with D rows × n_l and E n_l × cols: n_l aerodynamic states in all, where Roger's form needs
//! n·n_l. The roots are fixed (ZAERO's rule `r_l = −1.7 k_max (l/(n_l + 1))²`, the magnitudes of
//! Roger's seed rule, or given); D and E are found by alternating least squares (Karpel 1982,
//! Tiffany & Adams 1988): with D fixed the problem is linear in E and the polynomial part, with E
//! fixed linear in D and the polynomial part; each half-step cannot increase the error, and the
//! iteration stops when a full step lowers it by less than a relative tolerance. Alternating
//! least squares is robust but crawls along flat valleys; after a few of its iterations the
//! fit switches to Levenberg–Marquardt on D and E jointly (the same objective, Gauss–Newton
//! normal equations built from the same small Gram matrices, a damping that adapts), which
//! converges in tens of iterations where ALS needs thousands.
//!
//! The polynomial part is eliminated by projection (variable projection): every element shares
//! the same polynomial basis {1, ik, −k²} (minus the fixed terms: A0 = Q(0) when exact at k = 0,
//! a fixed A1 or A2), so with P⊥ the projector onto the complement of that basis (weighted by
//! the sample weights), the error of element (i, j) is `‖P⊥ q_ij − Φ⊥ (D_i ∘ E_j)‖ / s_ij`, Φ the
//! lag functions `ik/(ik − r_l)` and s_ij the element's largest weighted |Q| (physical,
//! per-element relative weighting as Roger's fit). Each half-step then solves n_l × n_l normal
//! equations per column (or row) from the Gram matrix `Φ⊥ᵀΦ⊥` and the projections `Φ⊥ᵀ q⊥_ij`,
//! computed once. The polynomial coefficients follow per element at the end.
//!
//! Supported constraints: exact at k = 0, fixed A1, fixed A2, and the optimization of the roots
//! (Nelder–Mead over log γ, as Roger's lag optimization, each evaluation a shortened fit).
//! Exact fits at k > 0 and coefficient bounds are Roger-only and rejected here with an error
//! that says so.
//!
//! ## References
//! - M. Karpel, "Design for active flutter suppression and gust alleviation using state-space
//!   aeroelastic modeling", *Journal of Aircraft* 19(3), 1982.
//! - S. H. Tiffany, W. M. Adams, "Nonlinear programming extensions to rational function
//!   approximation methods for unsteady aerodynamic forces", NASA TP-2776, 1988.
//! - ZONA Technology, *ZAERO Theoretical Manual*, MINSTAT.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use serde::Serialize;

use super::{
    default_lags, validate_lags, Fit, FitErrors, FitReport, FitSettings, FitStatus, FitWarning,
    LagForm, LagOptimization, Lags, Samples,
};
use crate::error::FitError;

/// Stop when an iteration lowers the objective by less than this fraction of it.
pub const MINSTATE_TOLERANCE: f64 = 1e-12;
/// Alternating least-squares iterations before the joint (Levenberg–Marquardt) refinement:
/// enough to leave the start, while ALS alone crawls through flat valleys (measured: Goland's
/// wing stalls at 20 % error after 2000 ALS iterations; LM from 30 reaches 0.2 %).
pub const MINSTATE_ALS_ITERATIONS: usize = 30;
/// Joint iterations of each fit inside the root optimization (the fit at the optimum gets the
/// full budget): enough to rank root sets, measured on the sections within 1e-6 of converged.
pub const MINSTATE_OPT_ITERATIONS: usize = 60;
/// Fits the root optimization may evaluate.
pub const MINSTATE_LAG_OPT_EVALUATIONS: usize = 200;
/// Relative spread of the simplex's objectives at which the root optimization stops (looser
/// than Roger's 1e-10: each evaluation is a shortened, iterative fit).
pub const MINSTATE_LAG_OPT_FTOL: f64 = 1e-8;
/// Above this many unknowns in D and E ((rows + cols)·n_l) the fit refines by variable
/// projection (`Projected::varpro`) instead of joint Levenberg–Marquardt. Measured
/// (2026-12-25): on the 50-mode wing (806 and 1648 unknowns with 8 and 16 roots) variable
/// projection reaches the same objective with 8 roots and a lower one with 16 (3.870e-2
/// against 3.891e-2), 5.5 and 1.9 times faster; on Goland's 8-mode wing (256 to 320 unknowns
/// with 16 to 20 roots) it stopped in worse minima than LM (12 roots 5.9e-3 against 5.1e-3)
/// and LM costs little there.
pub const VARPRO_UNKNOWNS: usize = 600;
/// A Gauss–Newton factorization is reused for the next step while that step lowers the
/// objective by at least this fraction of what the model predicts (a fresh one costs some 20
/// chord steps on the 50-mode wing).
pub const VARPRO_REUSE_RATIO: f64 = 0.5;
/// Damped trial steps per iteration before the iteration stops with
/// [`Termination::NoDescent`] (μ grows tenfold per try: 30 span 30 decades).
pub const MINSTATE_DAMPING_TRIES: usize = 30;
/// An accepted step shorter than this fraction of ‖D‖ ends the iteration
/// ([`Termination::Step`]): D no longer moves beyond round-off of its own entries.
pub const MINSTATE_STEP_TOLERANCE: f64 = 1e-13;
/// The n_l × n_l normal matrices are solved by Cholesky when every pivot `l_kk²` exceeds this
/// fraction of the largest diagonal entry, else by the eigen/singular decomposition that drops
/// directions below 1e-14 of the largest: a pivot that small means a condition number near
/// where the pseudo-inverse starts dropping (Cholesky costs a tenth of the decomposition).
pub const SPD_PIVOT_FLOOR: f64 = 1e-12;
/// Iteration budget of the Levenberg–Marquardt refinement (measured: Goland's wing converges
/// in 270 with 12 roots, 550 with 16; 20 roots need 3800).
pub const MINSTATE_MAX_ITERATIONS: usize = 1000;

/// A fitted minimum-state approximation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MinimumState {
    /// The lag magnitudes γ_l = −r_l (reduced frequency).
    pub gammas: Vec<f64>,
    /// `[A0, A1, A2]`, rows × cols.
    #[serde(serialize_with = "super::roger::serialize_matrices")]
    pub polynomial: Vec<DMatrix<f64>>,
    /// rows × n_l.
    #[serde(serialize_with = "super::roger::serialize_matrix")]
    pub d: DMatrix<f64>,
    /// n_l × cols.
    #[serde(serialize_with = "super::roger::serialize_matrix")]
    pub e: DMatrix<f64>,
    /// Alternating iterations done.
    pub iterations: usize,
    /// The normalized RMS error after each iteration.
    pub history: Vec<f64>,
    /// The start that won (`karpel`: Roger's leading singular pairs; `svd`: the data's
    /// leading directions; `fixed` when both fail), each tried with alternating steps.
    pub start: String,
    /// Why the iteration stopped.
    pub termination: Termination,
}

/// Why the minimum-state iteration stopped (serialized as its name).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Termination {
    /// The Gauss–Newton model of the last step predicted a decrease of at most
    /// [`MINSTATE_TOLERANCE`] of the objective: the gradient is zero to that tolerance in the
    /// Hessian's metric.
    Gradient,
    /// The last step lowered the objective by at most [`MINSTATE_TOLERANCE`] of it.
    CostStall,
    /// The last step was shorter than [`MINSTATE_STEP_TOLERANCE`] of ‖D‖.
    Step,
    /// No damped step lowered the objective in [`MINSTATE_DAMPING_TRIES`] tries: a minimum to
    /// round-off.
    NoDescent,
    /// The iteration budget was spent first.
    IterationLimit,
    /// Neither start could be formed (the projected Gram matrix singular): E fitted to a
    /// fixed D, nothing iterated.
    NoStart,
}

impl Termination {
    /// Whether the iteration stopped at a minimum (not at its budget, nor without a start).
    pub fn converged(self) -> bool {
        !matches!(self, Termination::IterationLimit | Termination::NoStart)
    }

    /// The stop, if any, after an accepted step from objective `before` to `after` whose
    /// model predicted a decrease `predicted`, `relative_size` long relative to ‖D‖.
    fn after_step(before: f64, after: f64, predicted: f64, relative_size: f64) -> Option<Self> {
        if predicted <= MINSTATE_TOLERANCE * before {
            Some(Termination::Gradient)
        } else if before - after <= MINSTATE_TOLERANCE * before {
            Some(Termination::CostStall)
        } else if relative_size <= MINSTATE_STEP_TOLERANCE {
            Some(Termination::Step)
        } else {
            None
        }
    }
}

impl MinimumState {
    /// `Q(s)` at a complex reduced s.
    pub fn eval_s(&self, s: Complex64) -> DMatrix<Complex64> {
        let c = |m: &DMatrix<f64>| m.map(|x| Complex64::new(x, 0.0));
        let mut q =
            c(&self.polynomial[0]) + c(&self.polynomial[1]) * s + c(&self.polynomial[2]) * (s * s);
        let nl = self.gammas.len();
        let (rows, cols) = q.shape();
        for l in 0..nl {
            let f = s / (s + self.gammas[l]);
            for i in 0..rows {
                let dil = self.d[(i, l)];
                if dil == 0.0 {
                    continue;
                }
                for j in 0..cols {
                    q[(i, j)] += f * (dil * self.e[(l, j)]);
                }
            }
        }
        q
    }

    /// The lag part in state-space form: D, R = −γ, E as fitted.
    pub fn lag_form(&self) -> LagForm {
        LagForm {
            d: self.d.clone(),
            r: self.gammas.iter().map(|g| -g).collect(),
            e: self.e.clone(),
        }
    }
}

/// Real 2·nk vectors of a complex sample sequence: (Re, Im) per sample, times its weight.
fn stacked(values: impl Iterator<Item = Complex64>, w: &[f64]) -> DVector<f64> {
    let v: Vec<f64> = values
        .zip(w)
        .flat_map(|(z, &w)| [w * z.re, w * z.im])
        .collect();
    DVector::from_vec(v)
}

/// Solves the symmetric n × n system `a x = b` (SVD, tolerant of a singular direction).
fn solve_small(a: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    let scale = a.diagonal().amax().max(f64::MIN_POSITIVE);
    a.clone()
        .svd(true, true)
        .solve(b, 1e-14 * scale)
        .unwrap_or_else(|_| DVector::zeros(b.len()))
}

/// Whether the Cholesky factor `l` of `a` has every pivot `l_kk²` above [`SPD_PIVOT_FLOOR`] of
/// `a`'s largest diagonal entry.
fn pivots_hold(a: &DMatrix<f64>, l: &DMatrix<f64>) -> bool {
    let top = a.diagonal().amax();
    (0..a.nrows()).all(|k| l[(k, k)] * l[(k, k)] > SPD_PIVOT_FLOOR * top)
}

/// Solves the symmetric positive semi-definite `a x = b`: by Cholesky when its pivots hold
/// ([`pivots_hold`]), else as [`solve_small`].
fn solve_spd(a: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    if let Some(ch) = a.clone().cholesky() {
        if pivots_hold(a, &ch.l()) {
            return ch.solve(b);
        }
    }
    solve_small(a, b)
}

/// A factor W of the pseudo-inverse of the symmetric positive semi-definite `a`, `a⁺ = W Wᵀ`:
/// `L⁻ᵀ` of its Cholesky factor when the pivots hold ([`pivots_hold`]), else `V Λ^{-1/2}` of its
/// eigendecomposition with the directions of λ below 1e-14 of the largest dropped (as the
/// pseudo-inverse of [`solve_small`] drops them).
fn spd_factor(a: DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    if let Some(ch) = a.clone().cholesky() {
        let l = ch.l();
        if pivots_hold(&a, &l) {
            if let Some(inverse) = l.solve_lower_triangular(&DMatrix::identity(n, n)) {
                return inverse.transpose();
            }
        }
    }
    let eig = a.symmetric_eigen();
    let top = eig.eigenvalues.amax();
    let mut w = DMatrix::zeros(n, n);
    for (k, &lambda) in eig.eigenvalues.iter().enumerate() {
        if lambda > 1e-14 * top && lambda > 0.0 {
            w.set_column(k, &(eig.eigenvectors.column(k) / lambda.sqrt()));
        }
    }
    w
}

/// D row-major (row i's n_l entries contiguous), for the inner loops; E's column-major storage
/// already keeps each column contiguous.
fn rows_of(d: &DMatrix<f64>) -> Vec<f64> {
    d.transpose().as_slice().to_vec()
}

/// Fits the minimum-state form to `samples` with the lags of `settings` as roots.
pub fn fit_minimum_state(samples: &Samples, settings: &FitSettings) -> Result<Fit, FitError> {
    let gammas = checked_roots(settings)?;
    let (mut approx, before) = fit_roots(
        samples,
        settings,
        gammas.clone(),
        MINSTATE_MAX_ITERATIONS,
        Projected::levenberg_marquardt,
        None,
    )?;
    let mut lag_optimization = None;
    if settings.optimize_lags {
        let (best, evaluations, stop) = optimize_roots(samples, settings, &gammas)?;
        let (candidate, after) = fit_roots(
            samples,
            settings,
            best,
            MINSTATE_MAX_ITERATIONS,
            Projected::levenberg_marquardt,
            None,
        )?;
        // Keep the starting roots if the optimizer found nothing better.
        let improved = after < before;
        if improved {
            approx = candidate;
        }
        lag_optimization = Some(LagOptimization {
            gammas_before: gammas,
            objective_before: before,
            objective_after: after,
            improved,
            evaluations,
            stop,
        });
    }
    let mut report = report(samples, &approx);
    report.lag_optimization = lag_optimization;
    Ok(Fit {
        realization: super::Realization::MinimumState(approx),
        report,
    })
}

/// The roots of `settings` after checking the settings the minimum-state fit supports (a
/// finite k_max > 0, no exact fits at k > 0, no coefficient bound, 1 to 64 roots).
pub(super) fn checked_roots(settings: &FitSettings) -> Result<Vec<f64>, FitError> {
    let invalid = |field: &str, value: String, expected: &str| FitError::InvalidSetting {
        field: field.into(),
        value,
        expected: expected.into(),
    };
    if !(settings.k_max.is_finite() && settings.k_max > 0.0) {
        return Err(invalid(
            "k_max",
            format!("{:?}", settings.k_max),
            "a finite reduced frequency > 0",
        ));
    }
    if !settings.exact_at.is_empty() {
        return Err(invalid(
            "exact_at",
            format!("{:?}", settings.exact_at),
            "no exact fits at k > 0 with method minimum_state (use method roger)",
        ));
    }
    if settings.bound.is_some() {
        return Err(invalid(
            "bound",
            format!("{:?}", settings.bound),
            "no coefficient bound with method minimum_state (use method roger)",
        ));
    }
    let gammas = match &settings.lags {
        Lags::Count(n) if *n == 0 || *n > 64 => {
            return Err(invalid(
                "lags",
                n.to_string(),
                "1 to 64 roots for minimum_state",
            ));
        }
        Lags::Count(n) => default_lags(*n, settings.k_max),
        Lags::Given(g) if g.is_empty() => {
            return Err(invalid(
                "gammas",
                "[]".into(),
                "at least one root for minimum_state",
            ));
        }
        Lags::Given(g) => g.clone(),
    };
    validate_lags(&gammas)?;
    Ok(gammas)
}

/// Nelder–Mead over log γ of the minimum-state fit's RMS objective (each evaluation a fit
/// with [`MINSTATE_OPT_ITERATIONS`] joint iterations), within Roger's bounds (γ in
/// [1e-3, 10]·k_max, 1 % apart): the best roots, sorted, and the evaluations done. Each
/// evaluation after the first starts from the D of the best roots so far (a warm start: the
/// simplex moves the roots a little, D's column l stays root l's), not from the two cold
/// starts; the fit at the optimum is made afresh by the caller.
fn optimize_roots(
    samples: &Samples,
    settings: &FitSettings,
    start: &[f64],
) -> Result<(Vec<f64>, usize, super::SimplexStop), FitError> {
    let mut best: Option<(f64, DMatrix<f64>)> = None;
    super::roger::optimize_log_lags(
        start,
        settings.k_max,
        MINSTATE_LAG_OPT_EVALUATIONS,
        MINSTATE_LAG_OPT_FTOL,
        |g| {
            let warm = best.as_ref().map(|(_, d)| d);
            let (fit, objective) = fit_roots(
                samples,
                settings,
                g.to_vec(),
                MINSTATE_OPT_ITERATIONS,
                Projected::levenberg_marquardt,
                warm,
            )?;
            if best.as_ref().is_none_or(|(b, _)| objective < *b) {
                best = Some((objective, fit.d));
            }
            Ok(objective)
        },
    )
}

/// How D and E are refined after the alternating steps: iterations done and why they
/// stopped ([`Projected::varpro`]; the tests compare it with the joint Levenberg–Marquardt
/// of the fit before it).
type Refine = fn(
    &Projected,
    &mut DMatrix<f64>,
    &mut DMatrix<f64>,
    &mut Vec<f64>,
    usize,
) -> (usize, Termination);

/// The minimum-state fit with the roots `gammas` and a budget of `budget` iterations of
/// `refine`, from both starts or from `warm` (a D of the same shape): the approximation and
/// its RMS objective (the weighted, element-scaled error).
fn fit_roots(
    samples: &Samples,
    settings: &FitSettings,
    gammas: Vec<f64>,
    budget: usize,
    refine: Refine,
    warm: Option<&DMatrix<f64>>,
) -> Result<(MinimumState, f64), FitError> {
    let nl = gammas.len();
    let (w, zero) = checked_weights(samples, settings, nl)?;
    let basis = PolynomialBasis::new(samples.k(), settings, &w);
    let q0 = zero.map(|z| samples.values()[z].map(|v| v.re));
    let (problem, total) = Projected::new(samples, settings, &gammas, &basis, q0.as_ref(), &w);
    let warm = warm.filter(|d| d.shape() == (problem.rows, nl));
    let Start {
        name: start,
        mut d,
        mut e,
        history,
        iterations,
        termination,
        ..
    } = best_start(
        &problem, samples, settings, &gammas, total, budget, refine, warm,
    );
    let objective = problem.rms(problem.objective(&d, &e));
    // Balanced D and E for the state space.
    balance(&mut d, &mut e);
    let polynomial = basis.coefficients(samples, settings, q0.as_ref(), &w, &gammas, &d, &e);
    let approx = MinimumState {
        gammas,
        polynomial,
        d,
        e,
        iterations,
        history,
        start: start.into(),
        termination,
    };
    Ok((approx, objective))
}

/// The free polynomial terms' basis (weighted, stacked Re/Im: 1, ik, −k² less the fixed
/// ones) and its QR factors.
struct PolynomialBasis {
    /// Which of A0, A1, A2 each basis column is.
    which: Vec<usize>,
    /// The orthonormal basis U of the columns and their R factor.
    u: DMatrix<f64>,
    r: DMatrix<f64>,
}

impl PolynomialBasis {
    fn new(k: &[f64], settings: &FitSettings, w: &[f64]) -> Self {
        let unit = |f: &dyn Fn(f64) -> Complex64| stacked(k.iter().map(|&k| f(k)), w);
        let mut columns: Vec<(usize, DVector<f64>)> = Vec::new();
        if !settings.exact_at_zero {
            columns.push((0, unit(&|_| Complex64::new(1.0, 0.0))));
        }
        if settings.fixed_a1.is_none() {
            columns.push((1, unit(&|k| Complex64::new(0.0, k))));
        }
        if settings.fixed_a2.is_none() {
            columns.push((2, unit(&|k| Complex64::new(-k * k, 0.0))));
        }
        // By elements, not `from_columns`: with A0, A1 and A2 all fixed there are no columns.
        let p = DMatrix::from_fn(2 * k.len(), columns.len(), |r, c| columns[c].1[r]);
        let qr = p.qr();
        PolynomialBasis {
            which: columns.iter().map(|(which, _)| *which).collect(),
            u: qr.q(),
            r: qr.r(),
        }
    }

    /// `x − U Uᵀ x`: the part of x outside the polynomial basis.
    fn project(&self, x: &DVector<f64>) -> DVector<f64> {
        x - &self.u * (self.u.transpose() * x)
    }

    /// The weighted, stacked lag functions `φ_l(k) = ik/(ik + γ_l)` (one column per root).
    fn lag_functions(k: &[f64], gammas: &[f64], w: &[f64]) -> DMatrix<f64> {
        DMatrix::from_columns(
            &gammas
                .iter()
                .map(|&g| {
                    stacked(
                        k.iter()
                            .map(|&k| Complex64::new(0.0, k) / Complex64::new(g, k)),
                        w,
                    )
                })
                .collect::<Vec<_>>(),
        )
    }

    /// `[A0, A1, A2]` for the lag part D, E with roots `gammas`: the fixed terms as set, the free ones per element
    /// by least squares, `P p = q − Φ x` (`R p = Uᵀ(q − Φ x)`).
    #[allow(clippy::too_many_arguments)]
    fn coefficients(
        &self,
        samples: &Samples,
        settings: &FitSettings,
        q0: Option<&DMatrix<f64>>,
        w: &[f64],
        gammas: &[f64],
        d: &DMatrix<f64>,
        e: &DMatrix<f64>,
    ) -> Vec<DMatrix<f64>> {
        let (rows, cols) = samples.shape();
        let nl = d.ncols();
        let phi = Self::lag_functions(samples.k(), gammas, w);
        let mut polynomial = vec![DMatrix::zeros(rows, cols); 3];
        if let (Some(q0), true) = (q0, settings.exact_at_zero) {
            polynomial[0] = q0.clone();
        }
        if let Some(a1) = &settings.fixed_a1 {
            polynomial[1] = a1.clone();
        }
        if let Some(a2) = &settings.fixed_a2 {
            polynomial[2] = a2.clone();
        }
        for i in 0..rows {
            for j in 0..cols {
                let q = stacked(free_part(samples, settings, q0, i, j).into_iter(), w);
                let x = DVector::from_fn(nl, |l, _| d[(i, l)] * e[(l, j)]);
                let rhs = self.u.transpose() * (q - &phi * x);
                let coef = self
                    .r
                    .clone()
                    .solve_upper_triangular(&rhs)
                    .unwrap_or_else(|| DVector::zeros(rhs.len()));
                for (n, which) in self.which.iter().enumerate() {
                    polynomial[*which][(i, j)] = coef[n];
                }
            }
        }
        polynomial
    }
}

impl Projected {
    /// The projected problem of `samples` with the roots `gammas` (module doc), and the total
    /// `Σ s⁻² ‖q⊥‖²` (the objective of D = 0).
    fn new(
        samples: &Samples,
        settings: &FitSettings,
        gammas: &[f64],
        basis: &PolynomialBasis,
        q0: Option<&DMatrix<f64>>,
        w: &[f64],
    ) -> (Self, f64) {
        let nk = samples.k().len();
        let (rows, cols) = samples.shape();
        let nl = gammas.len();
        let phi = PolynomialBasis::lag_functions(samples.k(), gammas, w);
        let phi_p = DMatrix::from_columns(
            &(0..nl)
                .map(|l| basis.project(&phi.column(l).into_owned()))
                .collect::<Vec<_>>(),
        );
        let gram = phi_p.transpose() * &phi_p;
        // Element data minus the fixed parts, projected; c_ij = Φ⊥ᵀ q⊥_ij; scales s_ij.
        let mut qn2 = Vec::with_capacity(rows * cols);
        let mut c: Vec<DVector<f64>> = Vec::with_capacity(rows * cols);
        let mut inv_s2 = vec![0.0; rows * cols];
        let scales = super::element_scales(samples, w);
        let mut total = 0.0;
        for i in 0..rows {
            for j in 0..cols {
                let q = stacked(free_part(samples, settings, q0, i, j).into_iter(), w);
                let scale = scales[i * cols + j];
                let s2 = 1.0 / (scale * scale);
                let qpi = basis.project(&q);
                total += s2 * qpi.norm_squared();
                c.push(phi_p.transpose() * &qpi);
                qn2.push(qpi.norm_squared());
                inv_s2[i * cols + j] = s2;
            }
        }
        let problem = Projected {
            rows,
            cols,
            nl,
            gf: gram.as_slice().to_vec(),
            gram,
            cf: c.iter().flat_map(|c| c.iter().copied()).collect(),
            c,
            qn2,
            inv_s2,
            norm: (rows * cols * nk) as f64,
        };
        (problem, total)
    }
}

/// The sample weights (all 1 when none are given) and the index of the sample at k = 0, after
/// checking the weights, the fixed matrices and that there are enough equations for `nl`
/// roots and the free polynomial terms.
pub(super) fn checked_weights(
    samples: &Samples,
    settings: &FitSettings,
    nl: usize,
) -> Result<(Vec<f64>, Option<usize>), FitError> {
    let invalid = |field: &str, value: String, expected: &str| FitError::InvalidSetting {
        field: field.into(),
        value,
        expected: expected.into(),
    };
    let k = samples.k();
    let nk = k.len();
    let (rows, cols) = samples.shape();
    let w: Vec<f64> = settings.weights.clone().unwrap_or_else(|| vec![1.0; nk]);
    if w.len() != nk || w.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(invalid(
            "weights",
            format!("{} weights", w.len()),
            &format!("{nk} finite positive weights, one per sample"),
        ));
    }
    let zero = k.iter().position(|&k| k == 0.0);
    if settings.exact_at_zero && zero.is_none() {
        return Err(invalid(
            "exact_at_zero",
            "true".into(),
            "a sample at k = 0 (the fit matches A0 = Q(0) there)",
        ));
    }
    for (name, m) in [
        ("fixed_a1", &settings.fixed_a1),
        ("fixed_a2", &settings.fixed_a2),
    ] {
        if let Some(m) = m {
            if m.shape() != (rows, cols) || m.iter().any(|x| !x.is_finite()) {
                return Err(invalid(
                    name,
                    format!("{}x{}", m.nrows(), m.ncols()),
                    &format!("a finite {rows}x{cols} matrix"),
                ));
            }
        }
    }
    let free_poly = usize::from(!settings.exact_at_zero)
        + usize::from(settings.fixed_a1.is_none())
        + usize::from(settings.fixed_a2.is_none());
    let equations = 2 * nk - usize::from(zero.is_some());
    if equations < free_poly + nl {
        return Err(FitError::TooFewSamples {
            equations,
            unknowns: free_poly + nl,
        });
    }

    Ok((w, zero))
}

/// Both starts, each followed by alternating steps: the better one, then `budget` iterations
/// of `refine`. A problem with more than [`VARPRO_UNKNOWNS`] unknowns in D and E instead gets
/// Karpel's start from the projected least squares ([`karpel_start_projected`]) and variable
/// projection after the alternating steps of each start, the better result kept: the `svd`
/// start first, then Karpel's against it ([`Projected::varpro`]: its refinement stops
/// once its last step's rate could not bring it down to the `svd` result within its budget).
/// `warm` (a D from nearby roots) replaces both starts. Both starts fail only when the projected Gram
/// matrix is singular (and Roger's fit with it); E from a fixed D then still fits what it can.
#[allow(clippy::too_many_arguments)]
fn best_start(
    problem: &Projected,
    samples: &Samples,
    settings: &FitSettings,
    gammas: &[f64],
    total: f64,
    budget: usize,
    refine: Refine,
    warm: Option<&DMatrix<f64>>,
) -> Start {
    let large = (problem.rows + problem.cols) * problem.nl > VARPRO_UNKNOWNS;
    let starts: Vec<(&'static str, Option<DMatrix<f64>>)> = match warm {
        Some(d) => vec![("warm", Some(d.clone()))],
        // The start that won on the 50-mode wing with 8 to 16 roots first, so that the other's
        // refinement can stop early ([`Projected::varpro`]).
        None if large => vec![
            ("svd", problem.svd_start()),
            ("karpel", karpel_start_projected(problem)),
        ],
        None => vec![
            (
                "karpel",
                karpel_start(samples, settings, gammas, problem.rows),
            ),
            ("svd", problem.svd_start()),
        ],
    };
    let mut best: Option<Start> = None;
    for (name, d0) in starts {
        let Some(mut d) = d0 else { continue };
        let mut e = DMatrix::zeros(problem.nl, problem.cols);
        let mut history = Vec::new();
        let mut iterations = problem.alternate(&mut d, &mut e, total, &mut history);
        let mut termination = Termination::IterationLimit;
        if large {
            let rival = best.as_ref().map(|b| b.objective);
            let (refined, why) = problem.varpro(&mut d, &mut e, &mut history, budget, rival);
            iterations += refined;
            termination = why;
        }
        let objective = problem.objective(&d, &e);
        if best.as_ref().is_none_or(|b| objective < b.objective) {
            best = Some(Start {
                name,
                objective,
                d,
                e,
                history,
                iterations,
                termination,
            });
        }
    }
    if !large {
        if let Some(b) = best.as_mut() {
            let (refined, why) = refine(problem, &mut b.d, &mut b.e, &mut b.history, budget);
            b.iterations += refined;
            b.termination = why;
            b.objective = problem.objective(&b.d, &b.e);
        }
    }
    best.unwrap_or_else(|| problem.fixed_start())
}

/// Element (i, j) of every sample minus the fixed polynomial terms (A0 = Q(0) when exact at
/// k = 0, a fixed A1 or A2).
fn free_part(
    samples: &Samples,
    settings: &FitSettings,
    q0: Option<&DMatrix<f64>>,
    i: usize,
    j: usize,
) -> Vec<Complex64> {
    samples
        .values()
        .iter()
        .zip(samples.k())
        .map(|(v, &k)| {
            let mut z = v[(i, j)];
            if settings.exact_at_zero {
                z -= q0.map_or(0.0, |q| q[(i, j)]);
            }
            if let Some(a1) = &settings.fixed_a1 {
                z -= Complex64::new(0.0, k) * a1[(i, j)];
            }
            if let Some(a2) = &settings.fixed_a2 {
                z -= Complex64::new(-k * k, 0.0) * a2[(i, j)];
            }
            z
        })
        .collect()
}

/// A start of the iteration after its alternating steps.
struct Start {
    name: &'static str,
    objective: f64,
    d: DMatrix<f64>,
    e: DMatrix<f64>,
    history: Vec<f64>,
    iterations: usize,
    termination: Termination,
}

/// Karpel's start: root l gets the leading singular pair of Roger's lag matrix `A_{2+l}` fitted
/// with the same roots (`None` when that fit fails).
fn karpel_start(
    samples: &Samples,
    settings: &FitSettings,
    gammas: &[f64],
    rows: usize,
) -> Option<DMatrix<f64>> {
    let roger_settings = FitSettings {
        lags: Lags::Given(gammas.to_vec()),
        optimize_lags: false,
        ..settings.clone()
    };
    let roger = super::fit(samples, &roger_settings).ok()?;
    let r = roger.realization.as_roger()?;
    let mut d = DMatrix::zeros(rows, gammas.len());
    for l in 0..gammas.len() {
        let svd = r.a(3 + l).clone().svd(true, false);
        let (u, &sigma) = (svd.u.as_ref()?, svd.singular_values.get(0)?);
        d.set_column(l, &(u.column(0) * sigma.sqrt()));
    }
    Some(d)
}

/// Karpel's start as [`karpel_start`] without Clarabel, for the large problems: Roger's fit
/// with the same roots, weights and fixed terms is the unconstrained least squares
/// of the projected problem, element by element: `x_ij = G⁺ c_ij` (`A_{2+l}[i, j] = x_ij[l]`),
/// what Roger's fit (Clarabel, the same equalities) returns to its solver tolerance. `None`
/// when its SVD fails.
// Root l indexes both the coefficient vectors and D's columns.
#[allow(clippy::needless_range_loop)]
fn karpel_start_projected(problem: &Projected) -> Option<DMatrix<f64>> {
    let (rows, cols, nl) = (problem.rows, problem.cols, problem.nl);
    let scale = problem.gram.diagonal().amax().max(f64::MIN_POSITIVE);
    let svd = problem.gram.clone().svd(true, true);
    let x = problem
        .c
        .iter()
        .map(|c| svd.solve(c, 1e-14 * scale).ok())
        .collect::<Option<Vec<DVector<f64>>>>()?;
    let mut d = DMatrix::zeros(rows, nl);
    for l in 0..nl {
        let a = DMatrix::from_fn(rows, cols, |i, j| x[problem.at(i, j)][l]);
        let svd = a.svd(true, false);
        let (u, &sigma) = (svd.u.as_ref()?, svd.singular_values.get(0)?);
        d.set_column(l, &(u.column(0) * sigma.sqrt()));
    }
    Some(d)
}

/// The projected problem (module doc): per element (i, j), row-major, the squared norm of the
/// projected data `‖q⊥‖²`, its lag correlations `c = Φ⊥ᵀ q⊥` and its weight `s⁻²`, with the
/// Gram matrix `G = Φ⊥ᵀ Φ⊥` of the projected lag functions. The objective of (D, E) is
/// `Σ s⁻² ‖q⊥ − Φ⊥ x‖² = Σ s⁻² (‖q⊥‖² − 2 xᵀc + xᵀG x)`, x = D_i ∘ E_j.
struct Projected {
    rows: usize,
    cols: usize,
    nl: usize,
    gram: DMatrix<f64>,
    /// G's entries (symmetric, so row- or column-major alike).
    gf: Vec<f64>,
    c: Vec<DVector<f64>>,
    /// The c_ij one after another (element-major), for the inner loops.
    cf: Vec<f64>,
    qn2: Vec<f64>,
    inv_s2: Vec<f64>,
    /// Elements × samples, to report the objective as an RMS.
    norm: f64,
}

impl Projected {
    fn at(&self, i: usize, j: usize) -> usize {
        i * self.cols + j
    }

    fn x(&self, d: &DMatrix<f64>, e: &DMatrix<f64>, i: usize, j: usize) -> DVector<f64> {
        DVector::from_fn(self.nl, |l, _| d[(i, l)] * e[(l, j)])
    }

    /// Element n's lag correlations `c_n` as a slice.
    fn c_of(&self, n: usize) -> &[f64] {
        &self.cf[n * self.nl..(n + 1) * self.nl]
    }

    /// Every element's lag coefficients `X = [x_n]` (n_l × elements, column n = (i, j)
    /// row-major, `x_ij = D_i ∘ E_j` of D row-major `dr` and E's columns `ec`) and `G X`, one
    /// matrix product.
    fn lag_products(&self, dr: &[f64], ec: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
        let nl = self.nl;
        let mut x = DMatrix::zeros(nl, self.rows * self.cols);
        for (n, xn) in x.as_mut_slice().chunks_exact_mut(nl).enumerate() {
            let (i, j) = (n / self.cols, n % self.cols);
            let (di, ej) = (&dr[i * nl..(i + 1) * nl], &ec[j * nl..(j + 1) * nl]);
            for ((x, d), e) in xn.iter_mut().zip(di).zip(ej) {
                *x = d * e;
            }
        }
        let gx = &self.gram * &x;
        (x, gx)
    }

    /// `Σ s⁻² (‖q⊥‖² − 2 xᵀc + xᵀG x)` over the elements, x = D_i ∘ E_j.
    fn objective(&self, d: &DMatrix<f64>, e: &DMatrix<f64>) -> f64 {
        let nl = self.nl;
        let (x, gx) = self.lag_products(&rows_of(d), e.as_slice());
        x.as_slice()
            .chunks_exact(nl)
            .zip(gx.as_slice().chunks_exact(nl))
            .zip(self.cf.chunks_exact(nl))
            .enumerate()
            .map(|(n, ((x, gx), c))| {
                let r2: f64 = self.qn2[n]
                    + x.iter()
                        .zip(gx)
                        .zip(c)
                        .map(|((x, gx), c)| x * (gx - 2.0 * c))
                        .sum::<f64>();
                self.inv_s2[n] * r2.max(0.0)
            })
            .sum()
    }

    fn rms(&self, objective: f64) -> f64 {
        (objective / self.norm).sqrt()
    }

    /// The last resort when neither start can be formed: a fixed D and its optimal E.
    fn fixed_start(&self) -> Start {
        let d = DMatrix::from_fn(self.rows, self.nl, |i, l| {
            1.0 + 0.5 * (1.3 * i as f64 + 2.1 * l as f64 + 0.7).sin()
        });
        let mut e = DMatrix::zeros(self.nl, self.cols);
        self.e_step(&d, &mut e);
        Start {
            name: "fixed",
            objective: self.objective(&d, &e),
            d,
            e,
            history: Vec::new(),
            iterations: 0,
            termination: Termination::NoStart,
        }
    }

    /// The start from the data alone: D's columns are the leading left singular vectors of
    /// the rows' weighted lag correlations `[L⁻¹c_i1 … L⁻¹c_i,cols] / s` (G = L Lᵀ), i.e. the
    /// directions in which the rows need lag terms most, taken in turn when there are more
    /// roots than rows. Unlike Karpel's start it does not leave a row without lag terms when
    /// the lag matrices are full rank (a strip-theory wing's diagonal Theodorsen terms).
    fn svd_start(&self) -> Option<DMatrix<f64>> {
        let (rows, cols, nl) = (self.rows, self.cols, self.nl);
        let l = self.gram.clone().cholesky()?.l();
        let mut y = DMatrix::zeros(rows, cols * nl);
        for i in 0..rows {
            for j in 0..cols {
                let n = self.at(i, j);
                let z = l.solve_lower_triangular(&self.c[n])?;
                let s = self.inv_s2[n].sqrt();
                for m in 0..nl {
                    y[(i, j * nl + m)] = s * z[m];
                }
            }
        }
        let svd = y.svd(true, false);
        let u = svd.u?;
        let rank = svd
            .singular_values
            .iter()
            .take_while(|&&s| s > 1e-12 * svd.singular_values[0])
            .count()
            .max(1);
        Some(DMatrix::from_fn(rows, nl, |i, m| {
            u[(i, m % rank)] * svd.singular_values[m % rank].sqrt()
        }))
    }

    /// The normal equations of one column of E (D fixed) or one row of D (E fixed): `a =
    /// G ∘ Σ_k s_k⁻² f_k f_kᵀ`, `b = Σ_k s_k⁻² f_k ∘ c_k` over the elements `n_k` of that column
    /// (or row), `f_k` the fixed factor's row of D (or column of E), given row-major.
    fn normal_equations(
        &self,
        fixed: &[f64],
        elements: impl Iterator<Item = (usize, usize)>,
    ) -> (DMatrix<f64>, DVector<f64>) {
        let nl = self.nl;
        let mut m = vec![0.0; nl * nl];
        let mut b = DVector::zeros(nl);
        for (k, n) in elements {
            let s2 = self.inv_s2[n];
            let f = &fixed[k * nl..(k + 1) * nl];
            let c = self.c_of(n);
            for l in 0..nl {
                let sf = s2 * f[l];
                b[l] += sf * c[l];
                let row = &mut m[l * nl..(l + 1) * nl];
                for q in l..nl {
                    row[q] += sf * f[q];
                }
            }
        }
        let a = DMatrix::from_fn(nl, nl, |l, q| {
            let (lo, hi) = (l.min(q), l.max(q));
            self.gf[l * nl + q] * m[lo * nl + hi]
        });
        (a, b)
    }

    /// With D fixed, the optimal E column by column (n_l × n_l normal equations each).
    fn e_step(&self, d: &DMatrix<f64>, e: &mut DMatrix<f64>) {
        let dr = rows_of(d);
        for j in 0..self.cols {
            let (a, b) = self.normal_equations(&dr, (0..self.rows).map(|i| (i, self.at(i, j))));
            e.set_column(j, &solve_spd(&a, &b));
        }
    }

    /// With E fixed, the optimal D row by row.
    fn d_step(&self, d: &mut DMatrix<f64>, e: &DMatrix<f64>) {
        let ec = e.as_slice().to_vec();
        for i in 0..self.rows {
            let (a, b) = self.normal_equations(&ec, (0..self.cols).map(|j| (j, self.at(i, j))));
            d.set_row(i, &solve_spd(&a, &b).transpose());
        }
    }

    /// Up to [`MINSTATE_ALS_ITERATIONS`] alternating steps (E, then D) from `d`; returns the
    /// iterations done, the RMS after each in `history`.
    fn alternate(
        &self,
        d: &mut DMatrix<f64>,
        e: &mut DMatrix<f64>,
        total: f64,
        history: &mut Vec<f64>,
    ) -> usize {
        let mut previous = f64::INFINITY;
        let mut iterations = 0;
        while iterations < MINSTATE_ALS_ITERATIONS {
            iterations += 1;
            self.e_step(d, e);
            self.d_step(d, e);
            balance(d, e);
            let now = self.objective(d, e);
            history.push(self.rms(now));
            if previous - now <= MINSTATE_TOLERANCE * previous.min(total).max(f64::MIN_POSITIVE) {
                break;
            }
            previous = now;
        }
        iterations
    }

    /// With D fixed, the optimal E (the linear unknowns eliminated exactly, as
    /// [`Self::e_step`]) and, per column j, a factor `W_j` of the pseudo-inverse of the normal
    /// matrix, `A_j⁺ = W_j W_jᵀ` ([`spd_factor`]).
    fn eliminate(&self, d: &DMatrix<f64>) -> (DMatrix<f64>, Vec<DMatrix<f64>>) {
        let dr = rows_of(d);
        let mut e = DMatrix::zeros(self.nl, self.cols);
        let mut ws = Vec::with_capacity(self.cols);
        for j in 0..self.cols {
            let (a, b) = self.normal_equations(&dr, (0..self.rows).map(|i| (i, self.at(i, j))));
            let w = spd_factor(a);
            e.set_column(j, &(&w * (w.transpose() * b)));
            ws.push(w);
        }
        (e, ws)
    }

    /// The gradient of F/2 in D at (D, E) (rows × n_l, row-major: `∂/∂D_il = Σ_j s⁻² E_lj
    /// (G x_ij − c_ij)_l`), E being E(D) (so that it is also the gradient of f).
    fn gradient_d(&self, d: &DMatrix<f64>, e: &DMatrix<f64>) -> Vec<f64> {
        let nl = self.nl;
        let ec = e.as_slice();
        let (_, gx) = self.lag_products(&rows_of(d), ec);
        let mut g = vec![0.0; self.rows * nl];
        for (n, (gx, c)) in gx
            .as_slice()
            .chunks_exact(nl)
            .zip(self.cf.chunks_exact(nl))
            .enumerate()
        {
            let (i, j) = (n / self.cols, n % self.cols);
            let s2 = self.inv_s2[n];
            let ej = &ec[j * nl..(j + 1) * nl];
            for (((gi, e), gx), c) in g[i * nl..(i + 1) * nl].iter_mut().zip(ej).zip(gx).zip(c) {
                *gi += s2 * e * (gx - c);
            }
        }
        g
    }

    /// The Gauss–Newton Hessian of the reduced objective at (D, E(D)), lower triangle: the
    /// Schur complement `H_DD − Σ_j B_j A_j⁺ B_jᵀ` of the joint Gauss–Newton matrix over E's
    /// block-diagonal part (`B_j = JᵀJ` between D and column j of E, `A_j⁺ = W_j W_jᵀ`), one
    /// matrix product of the stacked `B_j W_j`.
    fn reduced_hessian(
        &self,
        d: &DMatrix<f64>,
        e: &DMatrix<f64>,
        ws: &[DMatrix<f64>],
    ) -> faer::Mat<f64> {
        use faer::linalg::matmul::triangular::{matmul, BlockStructure};
        let (rows, cols, nl) = (self.rows, self.cols, self.nl);
        let nd = rows * nl;
        let mut s = faer::Mat::<f64>::zeros(nd, nd);
        let mut b = faer::Mat::<f64>::zeros(nd, nl);
        let mut c = faer::Mat::<f64>::zeros(nd, cols * nl);
        for (j, wj) in ws.iter().enumerate() {
            for i in 0..rows {
                let s2 = self.inv_s2[self.at(i, j)];
                for l in 0..nl {
                    let el = s2 * e[(l, j)];
                    for m in 0..nl {
                        let gl = el * self.gram[(l, m)];
                        s[(i * nl + l, i * nl + m)] += gl * e[(m, j)];
                        b[(i * nl + l, m)] = gl * d[(i, m)];
                    }
                }
            }
            let w = faer::Mat::<f64>::from_fn(nl, nl, |r, k| wj[(r, k)]);
            faer::linalg::matmul::matmul(
                c.as_mut().subcols_mut(j * nl, nl),
                faer::Accum::Replace,
                b.as_ref(),
                w.as_ref(),
                1.0,
                faer::Par::Seq,
            );
        }
        matmul(
            s.as_mut(),
            BlockStructure::TriangularLower,
            faer::Accum::Add,
            c.as_ref(),
            BlockStructure::Rectangular,
            c.as_ref().transpose(),
            BlockStructure::Rectangular,
            -1.0,
            faer::Par::Seq,
        );
        s
    }

    /// A fresh [`Factor`] at (D, E(D)) with the factors `ws`: the reduced Hessian with the
    /// gauge penalty, the damping scales (the diagonal, floored at 1e-30 of its largest entry:
    /// the gauge directions have no curvature, the floor keeps the damped matrix definite
    /// there), factored with damping `mu`.
    fn fresh_factor(
        &self,
        d: &DMatrix<f64>,
        e: &DMatrix<f64>,
        ws: &[DMatrix<f64>],
        mu: f64,
    ) -> Factor {
        let mut s = self.reduced_hessian(d, e, ws);
        gauge_penalty(&mut s, d);
        let nd = s.nrows();
        let scale = (0..nd).map(|u| s[(u, u)].abs()).fold(0.0, f64::max);
        let lam = (0..nd)
            .map(|u| s[(u, u)].max(1e-30 * scale).max(f64::MIN_POSITIVE))
            .collect();
        let mut factor = Factor { s, lam, llt: None };
        factor.refactor(mu);
        factor
    }

    /// D moved by `step` (rows × n_l, row-major), its E(D) and factors, and the objective there.
    fn trial(
        &self,
        d: &DMatrix<f64>,
        step: &[f64],
    ) -> (DMatrix<f64>, DMatrix<f64>, Vec<DMatrix<f64>>, f64) {
        let nl = self.nl;
        let d_new = DMatrix::from_fn(self.rows, nl, |i, l| d[(i, l)] + step[i * nl + l]);
        let (e_new, ws_new) = self.eliminate(&d_new);
        let trial = self.objective(&d_new, &e_new);
        (d_new, e_new, ws_new, trial)
    }

    /// Variable projection (Golub & Pereyra; Kaufman's Gauss–Newton form): minimizes the
    /// reduced objective `f(D) = min_E F(D, E)`, E eliminated exactly at every D
    /// ([`Self::eliminate`]), with Gauss–Newton steps on D alone: rows·n_l unknowns instead
    /// of (rows + cols)·n_l, the Hessian the Schur complement over E's block-diagonal part
    /// ([`Self::reduced_hessian`]). Damped as Levenberg–Marquardt (μ·diag, a step kept only
    /// if it lowers f), Cholesky by faer. The factorization is reused for the following steps
    /// while each still gives at least [`VARPRO_REUSE_RATIO`] of the decrease its model
    /// predicts (a chord step costs a gradient and an elimination, O(rows·cols·n_l²), where a
    /// new Hessian costs a product of (rows·n_l)²·cols·n_l); a fresh one is made when a step
    /// falls short. f does not change when D's columns are scaled (E rescales), which the
    /// gauge penalty and the damping regularize and [`balance_with`] removes before each
    /// fresh Hessian. Returns the iterations (accepted or final steps) and why it stopped
    /// ([`Termination`], judged on steps with a fresh Hessian).
    ///
    /// With a `rival` objective (another start's result), after every
    /// accepted step the refinement stops when the objective is still above the rival by more
    /// than that step's decrease times the iterations left, i.e. when at its present rate it
    /// could not reach the rival within its budget (returned as
    /// [`Termination::IterationLimit`]; such a start ends above its rival and is discarded).
    /// Measured on the 50-mode wing (2026-12-25): Karpel's start, behind the `svd` start's
    /// result, crawled through chord steps to the 1000-iteration budget with 12 and 16 roots
    /// (half of the 16-root fit's CPU) and still lost; with 24 roots it wins and is not
    /// stopped (docs/performance.md).
    ///
    /// ## References
    /// - G. H. Golub, V. Pereyra, "Separable nonlinear least squares: the variable projection
    ///   method and its applications", *Inverse Problems* 19(2), 2003.
    /// - L. Kaufman, "A variable projection method for solving separable nonlinear least
    ///   squares problems", *BIT* 15, 1975.
    fn varpro(
        &self,
        d: &mut DMatrix<f64>,
        e: &mut DMatrix<f64>,
        history: &mut Vec<f64>,
        budget: usize,
        rival: Option<f64>,
    ) -> (usize, Termination) {
        let behind = |before: f64, now: f64, iterations: usize| {
            rival.is_some_and(|r| now - r > (before - now) * (budget - iterations) as f64)
        };
        let (e0, mut ws) = self.eliminate(d);
        *e = e0;
        let mut now = self.objective(d, e);
        let mut mu = 1e-3;
        // The factor of the damped reduced Hessian at an earlier D, while it is still good.
        let mut factor: Option<Factor> = None;
        let mut iterations = 0;
        while iterations < budget {
            iterations += 1;
            let mut g = self.gradient_d(d, e);
            if let Some(f) = &factor {
                let step = f.solve(&g);
                let (d_new, e_new, ws_new, trial) = self.trial(d, &step);
                // The damped model's decrease of F: −2(gᵀδ + ½δᵀ(H + μΛ)δ) = −gᵀδ.
                let predicted = -dot(&g, &step);
                if trial.is_finite() && trial < now && now - trial >= VARPRO_REUSE_RATIO * predicted
                {
                    let before = now;
                    (*d, *e, ws, now) = (d_new, e_new, ws_new, trial);
                    history.push(self.rms(now));
                    if behind(before, now, iterations) {
                        break;
                    }
                    continue;
                }
            }
            // A fresh Hessian, in D's balanced scaling.
            balance_with(d, e, &mut ws);
            g = self.gradient_d(d, e);
            let mut f = self.fresh_factor(d, e, &ws, mu);
            let mut stop = Some(Termination::NoDescent);
            let before = now;
            for _ in 0..MINSTATE_DAMPING_TRIES {
                // A matrix not positive definite by round-off is treated as a step that does
                // not descend: more damping.
                if f.llt.is_some() {
                    let step = f.solve(&g);
                    let (d_new, e_new, ws_new, trial) = self.trial(d, &step);
                    if trial.is_finite() && trial < now {
                        let size = dot(&step, &step).sqrt() / d.norm();
                        stop = Termination::after_step(now, trial, -dot(&g, &step), size);
                        (*d, *e, ws, now) = (d_new, e_new, ws_new, trial);
                        mu = (mu / 3.0).max(1e-12);
                        break;
                    }
                }
                mu *= 10.0;
                f.refactor(mu);
            }
            factor = Some(f);
            history.push(self.rms(now));
            if let Some(t) = stop {
                balance_with(d, e, &mut ws);
                return (iterations, t);
            }
            if behind(before, now, iterations) {
                break;
            }
        }
        balance_with(d, e, &mut ws);
        (iterations, Termination::IterationLimit)
    }

    /// Levenberg–Marquardt on x = (D row-major, E row-major): Gauss–Newton normal equations
    /// `JᵀJ δ = −Jᵀr` from the Gram matrix, damped by μ·diag(JᵀJ), solved by Cholesky (faer).
    /// Returns the iterations done and why it stopped ([`Termination::CostStall`] at
    /// [`MINSTATE_TOLERANCE`]). The refinement of problems up to [`VARPRO_UNKNOWNS`] unknowns, and the tests'
    /// reference for [`Self::varpro`].
    fn levenberg_marquardt(
        &self,
        d: &mut DMatrix<f64>,
        e: &mut DMatrix<f64>,
        history: &mut Vec<f64>,
        budget: usize,
    ) -> (usize, Termination) {
        let (rows, cols, nl) = (self.rows, self.cols, self.nl);
        let nd = rows * nl;
        let unknowns = nd + nl * cols;
        let di = |i: usize, l: usize| i * nl + l;
        let ei = |l: usize, j: usize| nd + l * cols + j;
        let mut mu = 1e-3;
        let mut now = self.objective(d, e);
        let mut iterations = 0;
        while iterations < budget {
            iterations += 1;
            let mut jtj = faer::Mat::<f64>::zeros(unknowns, unknowns);
            let mut g = DVector::<f64>::zeros(unknowns);
            for i in 0..rows {
                for j in 0..cols {
                    let n = self.at(i, j);
                    let s2 = self.inv_s2[n];
                    let x = self.x(d, e, i, j);
                    // ρ = c − G x: the gradient of ½‖q⊥ − Φ⊥x‖² in x is −ρ.
                    let rho = &self.c[n] - &self.gram * &x;
                    for l in 0..nl {
                        g[di(i, l)] -= s2 * e[(l, j)] * rho[l];
                        g[ei(l, j)] -= s2 * d[(i, l)] * rho[l];
                        for m in 0..nl {
                            let gl = s2 * self.gram[(l, m)];
                            jtj[(di(i, l), di(i, m))] += gl * e[(l, j)] * e[(m, j)];
                            jtj[(ei(l, j), ei(m, j))] += gl * d[(i, l)] * d[(i, m)];
                            jtj[(di(i, l), ei(m, j))] += gl * e[(l, j)] * d[(i, m)];
                            jtj[(ei(m, j), di(i, l))] += gl * e[(l, j)] * d[(i, m)];
                        }
                    }
                }
            }
            let rhs = faer::Mat::<f64>::from_fn(unknowns, 1, |u, _| -g[u]);
            let mut accepted = false;
            let mut converged = false;
            for _ in 0..MINSTATE_DAMPING_TRIES {
                let mut a = jtj.clone();
                for u in 0..unknowns {
                    // At least mu·1e-30 ≥ 1e-42 (mu ≥ 1e-12): positive without a further term.
                    a[(u, u)] += mu * jtj[(u, u)].max(1e-30);
                }
                // A step that cannot be solved (the damped matrix not positive definite by
                // round-off) is rejected like one that does not descend: more damping.
                if let Ok(llt) = a.llt(faer::Side::Lower) {
                    let step = faer::linalg::solvers::Solve::solve(&llt, &rhs);
                    let d_new = DMatrix::from_fn(rows, nl, |i, l| d[(i, l)] + step[(di(i, l), 0)]);
                    let e_new = DMatrix::from_fn(nl, cols, |l, j| e[(l, j)] + step[(ei(l, j), 0)]);
                    let trial = self.objective(&d_new, &e_new);
                    if trial.is_finite() && trial < now {
                        converged = now - trial <= MINSTATE_TOLERANCE * now;
                        *d = d_new;
                        *e = e_new;
                        mu = (mu / 3.0).max(1e-12);
                        now = trial;
                        accepted = true;
                        break;
                    }
                }
                mu *= 10.0;
            }
            history.push(self.rms(now));
            if !accepted {
                return (iterations, Termination::NoDescent);
            }
            if converged {
                return (iterations, Termination::CostStall);
            }
        }
        (iterations, Termination::IterationLimit)
    }
}

/// A factored damped reduced Hessian of variable projection ([`Projected::fresh_factor`]):
/// the damped matrix is `s + μ diag(λ)`.
struct Factor {
    /// The reduced Hessian with the gauge penalty (lower triangle).
    s: faer::Mat<f64>,
    /// The damping scales λ.
    lam: Vec<f64>,
    /// The Cholesky factor at the last damping (`None`: not positive definite by round-off).
    llt: Option<faer::linalg::solvers::Llt<f64>>,
}

impl Factor {
    /// Factors `s + μ diag(λ)` afresh.
    fn refactor(&mut self, mu: f64) {
        let mut a = self.s.clone();
        for (u, &lam) in self.lam.iter().enumerate() {
            a[(u, u)] += mu * lam;
        }
        self.llt = a.llt(faer::Side::Lower).ok();
    }

    /// The damped Gauss–Newton step `−(s + μ diag(λ))⁻¹ g` (zero without a factor).
    fn solve(&self, g: &[f64]) -> Vec<f64> {
        let Some(llt) = &self.llt else {
            return vec![0.0; g.len()];
        };
        let rhs = faer::Mat::<f64>::from_fn(g.len(), 1, |u, _| -g[u]);
        let x = faer::linalg::solvers::Solve::solve(llt, &rhs);
        (0..g.len()).map(|u| x[(u, 0)]).collect()
    }
}

/// `aᵀb`.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(a, b)| a * b).sum()
}

/// Adds `τ_l v_l v_lᵀ` to the lower triangle of the reduced Hessian `s` for every root l,
/// `v_l` the scaling of D's column l (`v_l = D_:l ⊗ e_l`), along which f is constant: the
/// Hessian has no curvature there, and a factor kept for later steps would send them along it.
/// τ_l makes the added eigenvalue the mean of that column's diagonal entries. A fresh step is
/// unchanged (its gradient is orthogonal to every `v_l`).
fn gauge_penalty(s: &mut faer::Mat<f64>, d: &DMatrix<f64>) {
    let (rows, nl) = d.shape();
    for l in 0..nl {
        let norm2 = d.column(l).norm_squared();
        if norm2 <= 0.0 {
            continue;
        }
        let mean: f64 = (0..rows).map(|i| s[(i * nl + l, i * nl + l)]).sum::<f64>() / rows as f64;
        let tau = mean / norm2;
        for i in 0..rows {
            for k in 0..=i {
                s[(i * nl + l, k * nl + l)] += tau * d[(i, l)] * d[(k, l)];
            }
        }
    }
}

/// [`balance`], with the factors `W_j` of [`Projected::eliminate`] scaled to the new D (each
/// A_j becomes S A_j S, so W_j becomes S⁻¹ W_j).
fn balance_with(d: &mut DMatrix<f64>, e: &mut DMatrix<f64>, ws: &mut [DMatrix<f64>]) {
    for l in 0..d.ncols() {
        let (dn, en) = (d.column(l).norm(), e.row(l).norm());
        if dn > 0.0 && en > 0.0 {
            let f = (en / dn).sqrt();
            d.column_mut(l).scale_mut(f);
            e.row_mut(l).scale_mut(1.0 / f);
            for w in ws.iter_mut() {
                w.row_mut(l).scale_mut(1.0 / f);
            }
        }
    }
}

/// Balances the scale freedom `D S, S⁻¹ E` (equal norms of D's column and E's row per root).
fn balance(d: &mut DMatrix<f64>, e: &mut DMatrix<f64>) {
    for l in 0..d.ncols() {
        let (dn, en) = (d.column(l).norm(), e.row(l).norm());
        if dn > 0.0 && en > 0.0 {
            let f = (en / dn).sqrt();
            d.column_mut(l).scale_mut(f);
            e.row_mut(l).scale_mut(1.0 / f);
        }
    }
}

/// Element errors as Roger's report computes them (relative to each element's largest |Q|).
fn report(samples: &Samples, approx: &MinimumState) -> FitReport {
    let e = FitErrors::of(samples, |k| approx.eval_s(Complex64::new(0.0, k)));
    let iterations = approx.iterations;
    let mut warnings = Vec::new();
    match approx.termination {
        Termination::IterationLimit => warnings.push(FitWarning::MinimumStateBudget { iterations }),
        Termination::NoStart => warnings.push(FitWarning::MinimumStateNoStart),
        _ => {}
    }
    FitReport {
        method: "minimum_state".into(),
        status: if approx.termination.converged() {
            FitStatus::Converged
        } else {
            FitStatus::MaxIterations
        },
        iterations: iterations as u32,
        max_rel_error: e.max_rel_error,
        rms_error: e.rms_error,
        worst_k: e.worst_k,
        worst_element: e.worst_element,
        lag_choice: String::new(),
        elements: e.elements,
        condition_number: 0.0,
        warnings,
        lag_optimization: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Data exactly of minimum-state form: 3 rows, 2 columns, 3 roots.
    fn exact_data() -> (MinimumState, Samples) {
        let truth = MinimumState {
            gammas: vec![0.1, 0.4, 1.3],
            polynomial: vec![
                DMatrix::from_row_slice(3, 2, &[1.0, -0.5, 0.3, 2.0, -1.0, 0.7]),
                DMatrix::from_row_slice(3, 2, &[0.2, 0.1, -0.4, 0.3, 0.05, -0.2]),
                DMatrix::from_row_slice(3, 2, &[-0.3, 0.02, 0.1, -0.25, 0.0, 0.15]),
            ],
            d: DMatrix::from_row_slice(3, 3, &[1.0, 0.5, -0.2, 0.3, -1.0, 0.4, 0.8, 0.2, 1.1]),
            e: DMatrix::from_row_slice(3, 2, &[0.6, -0.3, 0.2, 0.9, -0.5, 0.4]),
            iterations: 0,
            history: Vec::new(),
            start: String::new(),
            termination: Termination::Gradient,
        };
        let k: Vec<f64> = (0..30).map(|i| 2.0 * i as f64 / 29.0).collect();
        let samples = Samples::from_fn(k, |k| truth.eval_s(Complex64::new(0.0, k))).unwrap();
        (truth, samples)
    }

    /// Two real equations per complex sample, less one at k = 0 when A0 is exact there: 3
    /// samples give 5, too few for 5 lags and A1, A2 (7 unknowns), enough to try 3 lags.
    #[test]
    fn too_few_samples_are_counted_and_refused() {
        let (truth, _) = exact_data();
        let samples = Samples::from_fn(vec![0.0, 0.5, 1.0], |k| {
            truth.eval_s(Complex64::new(0.0, k))
        })
        .unwrap();
        let settings = |lags: Vec<f64>| FitSettings {
            lags: Lags::Given(lags),
            k_max: 2.0,
            ..FitSettings::default()
        };
        let e = fit_minimum_state(&samples, &settings(vec![0.1, 0.2, 0.4, 0.8, 1.6])).unwrap_err();
        assert!(
            matches!(
                e,
                FitError::TooFewSamples {
                    equations: 5,
                    unknowns: 7
                }
            ),
            "{e}"
        );
        let r = fit_minimum_state(&samples, &settings(vec![0.1, 0.4, 1.3]));
        assert!(
            !matches!(r, Err(FitError::TooFewSamples { .. })),
            "{:?}",
            r.err()
        );
    }

    /// Data that minimum state with four roots cannot represent (6 × 5 elements: four roots'
    /// minimum-state terms plus a full-rank lag term at a fifth root and one at k_max), its
    /// settings and the four roots.
    fn inexact_data() -> (Samples, FitSettings, Vec<f64>) {
        let (rows, cols) = (6, 5);
        let f = |a: f64, b: f64| (1.7 * a + 0.9 * b + 0.3).sin() + 0.2 * (a - b).cos();
        let gammas = [0.08, 0.3, 0.9, 1.8];
        let d = DMatrix::from_fn(rows, 4, |i, l| f(i as f64, 3.0 * l as f64));
        let e = DMatrix::from_fn(4, cols, |l, j| f(2.0 * l as f64 + 1.0, j as f64));
        let a0 = DMatrix::from_fn(rows, cols, |i, j| f(i as f64 + 0.5, 2.0 * j as f64));
        let a1 = DMatrix::from_fn(rows, cols, |i, j| 0.3 * f(j as f64, i as f64));
        let extra = [
            (
                0.5,
                DMatrix::from_fn(rows, cols, |i, j| 0.2 * f(i as f64 * j as f64, 1.0)),
            ),
            (
                2.0,
                DMatrix::from_fn(rows, cols, |i, j| 0.1 * f(j as f64, 0.5 * i as f64)),
            ),
        ];
        let k: Vec<f64> = (0..40).map(|i| 2.0 * i as f64 / 39.0).collect();
        let samples = Samples::from_fn(k, |k| {
            let s = Complex64::new(0.0, k);
            let c = |m: &DMatrix<f64>| m.map(|x| Complex64::new(x, 0.0));
            let mut q = c(&a0) + c(&a1) * s;
            for (l, &g) in gammas.iter().enumerate() {
                let de = d.column(l) * e.row(l);
                q += c(&de) * (s / (s + g));
            }
            for (g, m) in &extra {
                q += c(m) * (s / (s + *g));
            }
            q
        })
        .unwrap();
        let settings = FitSettings {
            lags: Lags::Given(gammas.to_vec()),
            k_max: 2.0,
            ..FitSettings::default()
        };
        (samples, settings, gammas.to_vec())
    }

    /// The projected problem of `samples` with the roots `gammas`, as [`fit_roots`] makes it.
    fn projected(samples: &Samples, settings: &FitSettings, gammas: &[f64]) -> Projected {
        let (w, zero) = checked_weights(samples, settings, gammas.len()).unwrap();
        let basis = PolynomialBasis::new(samples.k(), settings, &w);
        let q0 = zero.map(|z| samples.values()[z].map(|v| v.re));
        Projected::new(samples, settings, gammas, &basis, q0.as_ref(), &w).0
    }

    /// A D away from the optimum of [`inexact_data`] (6 rows, 4 roots).
    fn away_d() -> DMatrix<f64> {
        DMatrix::from_fn(6, 4, |i, l| 0.6 + (0.9 * i as f64 - 1.3 * l as f64).sin())
    }

    /// The variable-projection gradient is the reduced objective's: `f(D) = F(D, E(D))`, E
    /// eliminated exactly, differenced centrally in each of D's 24 entries (step 1e-6 of the
    /// entry's size), against `2 ∇(F/2)` of [`Projected::gradient_d`] (one matrix product
    /// with G for all elements). Measured (2026-12-25): largest difference 1.6e-8 of the
    /// largest gradient entry (the differences' round-off); held to about 10× that.
    #[test]
    fn the_reduced_gradient_matches_finite_differences() {
        const GRADIENT_RTOL: f64 = 2e-7;
        let (samples, settings, gammas) = inexact_data();
        let problem = projected(&samples, &settings, &gammas);
        let d = away_d();
        let f = |d: &DMatrix<f64>| problem.objective(d, &problem.eliminate(d).0);
        let (e, _) = problem.eliminate(&d);
        let g = problem.gradient_d(&d, &e);
        let top = g.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let mut worst = 0.0_f64;
        for i in 0..d.nrows() {
            for l in 0..d.ncols() {
                let h = 1e-6 * d[(i, l)].abs().max(1e-3);
                let (mut up, mut down) = (d.clone(), d.clone());
                up[(i, l)] += h;
                down[(i, l)] -= h;
                let fd = (f(&up) - f(&down)) / (2.0 * h);
                worst = worst.max((fd - 2.0 * g[i * d.ncols() + l]).abs() / (2.0 * top));
            }
        }
        println!("gradient: largest difference {worst:.1e} of the largest entry");
        assert!(top > 0.0);
        assert!(worst < GRADIENT_RTOL, "{worst:e}");
    }

    /// Variable projection racing a rival objective ([`Projected::varpro`] with `rival`, as
    /// Karpel's start races the `svd` start's result on large problems): a rival the start
    /// reaches (its own minimum plus 1e-9 of it) never stops it, the same iterations and the
    /// same D bit for bit as alone; a rival it cannot reach (half its minimum: the data are
    /// not of minimum-state form with these roots, so no D gets there) stops it before it
    /// converges, above the rival, reported as the iteration limit.
    #[test]
    fn a_start_that_cannot_reach_its_rival_stops_early() {
        let (samples, settings, gammas) = inexact_data();
        let problem = projected(&samples, &settings, &gammas);
        let run = |rival: Option<f64>| {
            let mut d = away_d();
            let mut e = DMatrix::zeros(gammas.len(), problem.cols);
            let mut history = Vec::new();
            let (iterations, why) = problem.varpro(&mut d, &mut e, &mut history, 1000, rival);
            (problem.objective(&d, &e), iterations, why, d)
        };
        let (alone, n_alone, why_alone, d_alone) = run(None);
        assert!(why_alone.converged(), "{why_alone:?}");
        let (reached, n_reached, why_reached, d_reached) = run(Some(alone * (1.0 + 1e-9)));
        assert_eq!((n_reached, why_reached), (n_alone, why_alone));
        assert_eq!(reached.to_bits(), alone.to_bits());
        assert_eq!(d_reached, d_alone);
        let (stopped, n_stopped, why_stopped, _) = run(Some(0.5 * alone));
        println!(
            "alone: {alone:.6e} in {n_alone} iterations ({why_alone:?}); against half of it: \
             {stopped:.6e} in {n_stopped} ({why_stopped:?})"
        );
        assert_eq!(why_stopped, Termination::IterationLimit);
        assert!(n_stopped < n_alone, "{n_stopped} {n_alone}");
        assert!(stopped > 0.5 * alone);
    }

    /// Data that is exactly of minimum-state form is recovered.
    #[test]
    fn exact_minimum_state_data_is_recovered() {
        let (truth, samples) = exact_data();
        let settings = FitSettings {
            lags: Lags::Given(truth.gammas.clone()),
            k_max: 2.0,
            ..FitSettings::default()
        };
        let f = fit_minimum_state(&samples, &settings).unwrap();
        println!(
            "{} iterations, error {:.2e}",
            f.report.iterations, f.report.max_rel_error
        );
        assert!(f.report.max_rel_error < 1e-8, "{:?}", f.report);
    }

    /// Variable projection (the fit's path) and the joint Levenberg–Marquardt it replaced
    /// (kept here as the slow reference) converge to the same D and E for fixed roots, on data
    /// that minimum state with those roots cannot represent (6 × 5 elements: four roots'
    /// minimum-state terms plus a full-rank lag term at a fifth root and one at k_max). The
    /// gauge-free quantities are compared: the objective and each root's rank-one lag matrix
    /// `D_:l E_l:`. Measured (2026-12-25): objectives 4.3e-12 apart (variable projection's the
    /// lower, in 65 iterations against LM's 192), lag matrices 2.7e-6 of the largest apart (both
    /// stop at a relative decrease of 1e-12 in a flat valley); held to about 10× that.
    #[test]
    fn variable_projection_finds_the_minimum_of_joint_levenberg_marquardt() {
        const OBJECTIVE_RTOL: f64 = 5e-11;
        const LAG_MATRIX_RTOL: f64 = 3e-5;
        let (samples, settings, gammas) = inexact_data();
        let fit = |refine: Refine| {
            fit_roots(&samples, &settings, gammas.to_vec(), 100_000, refine, None).unwrap()
        };
        let (fast, fast_objective) = fit(|p, d, e, h, b| p.varpro(d, e, h, b, None));
        let (slow, slow_objective) = fit(Projected::levenberg_marquardt);
        println!(
            "terminations: {:?}, {:?}",
            fast.termination, slow.termination
        );
        assert!(fast.termination.converged() && slow.termination.converged());
        let lag = |m: &MinimumState, l: usize| m.d.column(l) * m.e.row(l);
        let largest = (0..4).map(|l| lag(&slow, l).amax()).fold(0.0, f64::max);
        let worst = (0..4)
            .map(|l| (lag(&fast, l) - lag(&slow, l)).amax() / largest)
            .fold(0.0, f64::max);
        let objective = (fast_objective - slow_objective).abs() / slow_objective;
        println!(
            "objective {fast_objective:.15e} (varpro, {} iterations) vs {slow_objective:.15e} \
             (LM, {} iterations): {objective:.1e}; lag matrices {worst:.1e}",
            fast.iterations, slow.iterations
        );
        assert!(objective < OBJECTIVE_RTOL, "{objective:e}");
        assert!(worst < LAG_MATRIX_RTOL, "{worst:e}");
        assert!(fast_objective <= slow_objective * (1.0 + 1e-14));
    }

    /// A1 and A2 fixed to the data's own are kept exactly and the fit still recovers the data;
    /// a fixed matrix that is not finite, or of the wrong shape, is refused by name.
    #[test]
    fn fixed_a1_and_a2_hold_and_bad_ones_are_refused() {
        let (truth, samples) = exact_data();
        let (a1, a2) = (&truth.polynomial[1], &truth.polynomial[2]);
        let settings = FitSettings {
            lags: Lags::Given(truth.gammas.clone()),
            k_max: 2.0,
            fixed_a1: Some(a1.clone()),
            fixed_a2: Some(a2.clone()),
            ..FitSettings::default()
        };
        let f = fit_minimum_state(&samples, &settings).unwrap();
        assert_eq!(f.realization.a1(), a1);
        assert_eq!(f.realization.a2(), a2);
        assert!(f.report.max_rel_error < 1e-8, "{:?}", f.report);
        let mut nan = a1.clone();
        nan[(1, 0)] = f64::NAN;
        for (bad, field) in [
            (
                FitSettings {
                    fixed_a1: Some(nan),
                    ..settings.clone()
                },
                "fixed_a1",
            ),
            (
                FitSettings {
                    fixed_a2: Some(DMatrix::zeros(2, 2)),
                    ..settings.clone()
                },
                "fixed_a2",
            ),
        ] {
            match fit_minimum_state(&samples, &bad) {
                Err(e @ FitError::InvalidSetting { .. }) => {
                    assert!(e.to_string().contains(field), "{e}")
                }
                other => panic!("{field}: {other:?}"),
            }
        }
    }

    /// The termination is typed and honest: a budget too small to converge ends with
    /// `IterationLimit` (status `MaxIterations`, warned); with the full budget the same fit
    /// converges and names why. Both refinements (joint and variable projection) are checked.
    #[test]
    fn a_short_budget_is_reported_as_the_iteration_limit() {
        let (truth, samples) = exact_data();
        let settings = FitSettings {
            lags: Lags::Given(truth.gammas.clone()),
            k_max: 2.0,
            ..FitSettings::default()
        };
        // A start away from the optimum, so that one refinement step cannot finish.
        let warm = DMatrix::from_fn(3, 3, |i, l| 0.7 + (1.1 * i as f64 - 0.6 * l as f64).sin());
        for refine in [Projected::levenberg_marquardt as Refine, |p, d, e, h, b| {
            p.varpro(d, e, h, b, None)
        }] {
            let fit = |budget| {
                fit_roots(
                    &samples,
                    &settings,
                    truth.gammas.clone(),
                    budget,
                    refine,
                    Some(&warm),
                )
                .unwrap()
                .0
            };
            let short = fit(1);
            assert_eq!(short.termination, Termination::IterationLimit);
            let r = report(&samples, &short);
            assert_eq!(r.status, FitStatus::MaxIterations);
            assert!(
                r.warnings
                    .iter()
                    .any(|w| matches!(w, FitWarning::MinimumStateBudget { .. })),
                "{:?}",
                r.warnings
            );
            let full = fit(MINSTATE_MAX_ITERATIONS);
            println!(
                "{:?} after {} iterations",
                full.termination, full.iterations
            );
            assert!(full.termination.converged(), "{:?}", full.termination);
            assert_eq!(report(&samples, &full).status, FitStatus::Converged);
        }
    }
}
