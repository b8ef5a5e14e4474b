//! Roger's rational function approximation of a sampled matrix function, fitted as a
//! constrained least-squares problem solved with Clarabel.
//!
//! The fitter knows nothing of aerodynamics: it fits any sampled complex matrix `H(ik)`
//! (generalized forces, gust columns, tabulated panel-code data) with
//!
//! ```text
//! H(s) ≈ A0 + A1 s + A2 s² + Σ_{j=1..n_l} A_{2+j} s/(s + γ_j),   s = ik,
//! ```
//!
//! real coefficient matrices `A_c` and positive lags `γ_j`. With `s = ik` the basis functions
//! split into real and imaginary parts
//!
//! ```text
//! 1 → (1, 0)    s → (0, k)    s² → (−k², 0)    s/(s + γ) → (k²/(k² + γ²), kγ/(k² + γ²))
//! ```
//!
//! so each matrix element (i, j) is an independent least-squares problem `min ‖D x − y‖²` in
//! its `n_l + 3` coefficients, `D` stacking the real and imaginary rows of every sample. It is
//! posed as the QP `min ½xᵀPx + qᵀx` with `P = 2DᵀD`, `q = −2Dᵀy`; equalities (exact fit at
//! k = 0, exact fit at chosen k, fixed A1 or A2) go through Clarabel's zero cone, coefficient
//! bounds `|x_c| <= B` through the nonnegative cone.
//!
//! ## References
//! - K. L. Roger, *Airplane math modeling methods for active control design*, AGARD CP-228, 1977.
//! - S. H. Tiffany, W. M. Adams, *Nonlinear programming extensions to rational function
//!   approximation methods for unsteady aerodynamic forces*, NASA TP-2776, 1988 (constraints,
//!   exact fit at k = 0, lag optimization).
//! - P. J. Goulart, Y. Chen, *Clarabel: an interior-point solver for conic programs with
//!   quadratic objectives*, arXiv:2405.12762, 2024.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::aero::RationalApprox;
use crate::error::FitError;

use super::{
    default_lags, validate_lags, Fit, FitErrors, FitReport, FitSettings, FitStatus, FitWarning,
    LagForm, LagOptimization, Lags, Realization, Samples, SimplexStop,
};

/// `Problem::fit_all`'s result: the fit, the worst status, the elements almost solved, the iterations.
type ElementFits = (RationalApprox, FitStatus, Vec<(usize, usize)>, u32);

/// Largest accepted design-matrix condition number before a warning is added to the report
/// (after column scaling). The seed's lag rule gives about 2e2 and optimized lags about 2e3;
/// lags close together or far above k_max reach 1e5 and beyond, where the coefficients are
/// large, cancel, and are determined to five fewer digits.
pub const CONDITION_WARNING: f64 = 1e5;

/// Clarabel's gap and feasibility tolerances. The defaults (1e-8) limit recovered coefficients
/// to about 1e-7; the QPs here are small and well scaled, and 1e-12 still converges in ~10
/// interior-point iterations.
const SOLVER_TOL: f64 = 1e-12;

/// One matrix as nested rows.
pub(super) fn serialize_matrix<S: serde::Serializer>(
    m: &DMatrix<f64>,
    s: S,
) -> Result<S::Ok, S::Error> {
    use serde::Serialize;
    super::matrix_rows(m).serialize(s)
}

pub(super) fn serialize_matrices<S: serde::Serializer>(
    m: &[DMatrix<f64>],
    s: S,
) -> Result<S::Ok, S::Error> {
    let nested: Vec<Vec<Vec<f64>>> = m.iter().map(super::matrix_rows).collect();
    serde::Serialize::serialize(&nested, s)
}

/// Roger's realization of an approximation (the type lives with the aerodynamics it
/// describes, `aero`; the state-space form is the fitter's).
impl RationalApprox {
    /// The lag part as `D (sI − R)⁻¹ E s`: `D = [A3 … A_{2+n_l}]`, `R = diag(−γ_j I_cols)`,
    /// `E = [I; …; I]`, one block of `cols` states per lag.
    pub fn lag_form(&self) -> LagForm {
        let (rows, cols) = self.coefficients[0].shape();
        let nl = self.gammas.len();
        let mut d = DMatrix::zeros(rows, nl * cols);
        let mut e = DMatrix::zeros(nl * cols, cols);
        let mut r = Vec::with_capacity(nl * cols);
        for (j, &g) in self.gammas.iter().enumerate() {
            d.view_mut((0, j * cols), (rows, cols))
                .copy_from(&self.coefficients[3 + j]);
            for i in 0..cols {
                e[(j * cols + i, i)] = 1.0;
                r.push(-g);
            }
        }
        LagForm { d, r, e }
    }
}

/// Real and imaginary parts of the basis at k: `[1, s, s², s/(s+γ_1), ...]`.
fn basis(k: f64, gammas: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut re = vec![1.0, 0.0, -k * k];
    let mut im = vec![0.0, k, 0.0];
    for &g in gammas {
        let d = k * k + g * g;
        re.push(k * k / d);
        im.push(k * g / d);
    }
    (re, im)
}

/// A fixed A1 or A2: of the sample shape (when the samples are known) and finite.
fn check_fixed(
    name: &str,
    m: &Option<DMatrix<f64>>,
    shape: Option<(usize, usize)>,
) -> Result<(), FitError> {
    if let Some(m) = m {
        if let Some(shape) = shape.filter(|&shape| m.shape() != shape) {
            return Err(FitError::InvalidSetting {
                field: name.into(),
                value: format!("a {:?} matrix", m.shape()),
                expected: format!("the sample shape {shape:?}"),
            });
        }
        if m.iter().any(|x| !x.is_finite()) {
            return Err(FitError::InvalidSetting {
                field: name.into(),
                value: "a non-finite entry".into(),
                expected: "finite entries".into(),
            });
        }
    }
    Ok(())
}

/// Everything validated and precomputed that one element's QP needs.
struct Problem<'a> {
    samples: &'a Samples,
    settings: &'a FitSettings,
    zero_index: Option<usize>,
    exact_index: Vec<usize>,
}

impl Problem<'_> {
    /// The weight of sample m (1 without weights).
    fn weight(&self, m: usize) -> f64 {
        self.settings.weights.as_ref().map_or(1.0, |w| w[m])
    }
}

/// Result of the QP of one element.
struct ElementFit {
    x: Vec<f64>,
    status: SolverStatus,
    iterations: u32,
}

impl Problem<'_> {
    /// The QP of element (r, c) with the given lags: the objective ([`Self::objective_of`]),
    /// the constraints ([`Self::constraints_of`]), solved by Clarabel.
    #[allow(non_snake_case)]
    fn solve_element(&self, gammas: &[f64], r: usize, c: usize) -> Result<ElementFit, FitError> {
        let (P, q) = self.objective_of(gammas, r, c);
        let (A, b, cones) = self.constraints_of(gammas, r, c);
        let settings = DefaultSettings {
            verbose: false,
            tol_gap_abs: SOLVER_TOL,
            tol_gap_rel: SOLVER_TOL,
            tol_feas: SOLVER_TOL,
            ..DefaultSettings::default()
        };
        let mut solver = DefaultSolver::new(&P, &q, &A, &b, &cones, settings)
            .map_err(|e| FitError::SolverSetup { source: e })?;
        solver.solve();
        Ok(ElementFit {
            x: solver.solution.x.clone(),
            status: solver.solution.status,
            iterations: solver.solution.iterations,
        })
    }

    /// The least-squares objective of element (r, c) as the QP's `P = 2DᵀD` (upper triangle)
    /// and `q = −2Dᵀy`, D the weighted design matrix of the basis at the samples.
    #[allow(non_snake_case)]
    fn objective_of(&self, gammas: &[f64], r: usize, c: usize) -> (CscMatrix<f64>, Vec<f64>) {
        let nc = gammas.len() + 3;
        let s = self.samples;
        // Design matrix rows and data, real then imaginary per sample (the imaginary row of
        // k = 0 is identically zero and is skipped).
        let mut rows: Vec<Vec<f64>> = Vec::with_capacity(2 * s.k().len());
        let mut y: Vec<f64> = Vec::with_capacity(2 * s.k().len());
        for (m, &k) in s.k().iter().enumerate() {
            let (re, im) = basis(k, gammas);
            let h = s.values()[m][(r, c)];
            let w = self.weight(m);
            rows.push(re.iter().map(|v| v * w).collect());
            y.push(h.re * w);
            if k > 0.0 {
                rows.push(im.iter().map(|v| v * w).collect());
                y.push(h.im * w);
            }
        }
        // P = 2 DᵀD (upper triangle), q = −2 Dᵀy.
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..nc {
            for j in i..nc {
                let v: f64 = rows.iter().map(|row| row[i] * row[j]).sum();
                pi.push(i);
                pj.push(j);
                pv.push(2.0 * v);
            }
        }
        let P = CscMatrix::new_from_triplets(nc, nc, pi, pj, pv);
        let q: Vec<f64> = (0..nc)
            .map(|i| {
                -2.0 * rows
                    .iter()
                    .zip(&y)
                    .map(|(row, yi)| row[i] * yi)
                    .sum::<f64>()
            })
            .collect();
        (P, q)
    }

    /// The constraints of element (r, c): equalities (zero cone: exact at k = 0 and at the
    /// chosen k, fixed A1 or A2) then bounds (nonnegative cone), as `A x + s = b`.
    #[allow(non_snake_case)]
    fn constraints_of(
        &self,
        gammas: &[f64],
        r: usize,
        c: usize,
    ) -> (CscMatrix<f64>, Vec<f64>, Vec<SupportedConeT<f64>>) {
        let nc = gammas.len() + 3;
        let s = self.samples;
        let mut a_rows: Vec<Vec<f64>> = Vec::new();
        let mut b: Vec<f64> = Vec::new();
        let unit = |i: usize| {
            let mut e = vec![0.0; nc];
            e[i] = 1.0;
            e
        };
        if let Some(m0) = self.zero_index {
            a_rows.push(unit(0));
            b.push(s.values()[m0][(r, c)].re);
        }
        for &m in &self.exact_index {
            let (re, im) = basis(s.k()[m], gammas);
            let h = s.values()[m][(r, c)];
            a_rows.push(re);
            b.push(h.re);
            a_rows.push(im);
            b.push(h.im);
        }
        for (idx, fixed) in [(1, &self.settings.fixed_a1), (2, &self.settings.fixed_a2)] {
            if let Some(f) = fixed {
                a_rows.push(unit(idx));
                b.push(f[(r, c)]);
            }
        }
        let n_eq = a_rows.len();
        if let Some(bound) = self.settings.bound {
            let fixed = [
                self.zero_index.is_some(),
                self.settings.fixed_a1.is_some(),
                self.settings.fixed_a2.is_some(),
            ];
            for i in (0..nc).filter(|&i| i >= 3 || !fixed[i]) {
                a_rows.push(unit(i));
                b.push(bound);
                let mut e = vec![0.0; nc];
                e[i] = -1.0;
                a_rows.push(e);
                b.push(bound);
            }
        }
        let n_ineq = a_rows.len() - n_eq;
        let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
        for (i, row) in a_rows.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                if v != 0.0 {
                    ai.push(i);
                    aj.push(j);
                    av.push(v);
                }
            }
        }
        let A = CscMatrix::new_from_triplets(a_rows.len(), nc, ai, aj, av);
        let mut cones = Vec::new();
        if n_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(n_eq));
        }
        if n_ineq > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(n_ineq));
        }
        (A, b, cones)
    }

    /// Fits every element with the given lags; `Err` if an element does not solve.
    /// Returns the fit, the worst status, the elements Clarabel only almost solved and the
    /// most iterations.
    fn fit_all(&self, gammas: &[f64]) -> Result<ElementFits, FitError> {
        let (rows, cols) = self.samples.shape();
        let nc = gammas.len() + 3;
        let mut coefficients = vec![DMatrix::<f64>::zeros(rows, cols); nc];
        let mut iterations = 0;
        let mut status = FitStatus::Solved;
        let mut almost = Vec::new();
        for r in 0..rows {
            for c in 0..cols {
                let e = self.solve_element(gammas, r, c)?;
                match e.status {
                    SolverStatus::Solved => {}
                    SolverStatus::AlmostSolved => {
                        status = FitStatus::AlmostSolved;
                        almost.push((r, c));
                    }
                    other => {
                        return Err(FitError::NotSolved {
                            row: r,
                            col: c,
                            status: other,
                            iterations: e.iterations,
                        })
                    }
                }
                iterations = iterations.max(e.iterations);
                if e.x.iter().any(|x| !x.is_finite()) {
                    return Err(FitError::NonFinite { row: r, col: c });
                }
                for (i, x) in e.x.iter().enumerate() {
                    coefficients[i][(r, c)] = *x;
                }
            }
        }
        Ok((
            RationalApprox {
                gammas: gammas.to_vec(),
                coefficients,
            },
            status,
            almost,
            iterations,
        ))
    }

    /// The weighted least-squares objective the lag optimizer minimizes: the RMS over elements
    /// and samples of `w_m |fit − data|`, each element normalized by its largest `w_m |data|`
    /// (the plain normalized RMS error when the weights are uniform).
    fn objective(&self, approx: &RationalApprox) -> f64 {
        let s = self.samples;
        let (rows, cols) = s.shape();
        let fits: Vec<DMatrix<Complex64>> = s.k().iter().map(|&k| approx.eval(k)).collect();
        let mut sum_sq = 0.0;
        for r in 0..rows {
            for c in 0..cols {
                let scale = (0..s.k().len())
                    .map(|m| self.weight(m) * s.values()[m][(r, c)].norm())
                    .fold(0.0, f64::max);
                let scale = if scale > 0.0 { scale } else { 1.0 };
                for (m, fit) in fits.iter().enumerate() {
                    let e = self.weight(m) * (fit[(r, c)] - s.values()[m][(r, c)]).norm() / scale;
                    sum_sq += e * e;
                }
            }
        }
        (sum_sq / (s.k().len() * rows * cols) as f64).sqrt()
    }

    /// Condition number of the column-scaled design matrix (the same for every element).
    fn condition_number(&self, gammas: &[f64]) -> f64 {
        let nc = gammas.len() + 3;
        let mut rows: Vec<Vec<f64>> = Vec::new();
        for (m, &k) in self.samples.k().iter().enumerate() {
            let (re, im) = basis(k, gammas);
            let w = self.weight(m);
            rows.push(re.iter().map(|v| v * w).collect());
            if k > 0.0 {
                rows.push(im.iter().map(|v| v * w).collect());
            }
        }
        let mut d = DMatrix::from_fn(rows.len(), nc, |i, j| rows[i][j]);
        for j in 0..nc {
            let n = d.column(j).norm();
            if n > 0.0 {
                d.column_mut(j).unscale_mut(n);
            }
        }
        let sv = d.singular_values();
        let max = sv.iter().copied().fold(0.0, f64::max);
        let min = sv.iter().copied().fold(f64::INFINITY, f64::min);
        if min > 0.0 {
            max / min
        } else {
            f64::INFINITY
        }
    }
}

/// Fits `samples` with Roger's form under `settings`.
///
/// ```
/// use fluttersim::rfa::{fit, FitSettings, Lags, Samples};
/// use nalgebra::DMatrix;
/// use num_complex::Complex64;
/// // H(s) = 2 + 0.5 s + 3 s/(s + 0.2) is recovered exactly with the lag 0.2.
/// let h = |k: f64| {
///     let s = Complex64::new(0.0, k);
///     DMatrix::from_element(1, 1, 2.0 + 0.5 * s + 3.0 * s / (s + 0.2))
/// };
/// let samples = Samples::from_fn((0..20).map(|i| i as f64 * 0.05).collect(), h).unwrap();
/// let f = fit(&samples, &FitSettings { lags: Lags::Given(vec![0.2]), ..FitSettings::default() }).unwrap();
/// let a = f.realization.as_roger().unwrap();
/// assert!((a.a(0)[(0, 0)] - 2.0).abs() < 1e-9 && (a.a(3)[(0, 0)] - 3.0).abs() < 1e-9);
/// assert_eq!(f.report.status, fluttersim::rfa::FitStatus::Solved);
/// ```
pub fn fit(samples: &Samples, settings: &FitSettings) -> Result<Fit, FitError> {
    let gammas = checked_lags(Some(samples), settings)?;
    let (zero_index, exact_index) = exact_indices(Some(samples), settings)?;
    check_counts(samples, settings, gammas.len(), zero_index, &exact_index)?;
    let problem = Problem {
        samples,
        settings,
        zero_index,
        exact_index,
    };
    let (gammas, lag_optimization) = if settings.optimize_lags && !gammas.is_empty() {
        let (gammas, o) = optimized_lags(&problem, gammas, settings.k_max)?;
        (gammas, Some(o))
    } else {
        (gammas, None)
    };
    let (approx, status, almost, iterations) = problem.fit_all(&gammas)?;
    let FitErrors {
        elements,
        rms_error,
        max_rel_error,
        worst_k,
        worst_element,
    } = FitErrors::of(samples, |k| approx.eval(k));
    let condition_number = problem.condition_number(&gammas);
    let mut warnings = Vec::new();
    if let [first, ..] = almost.as_slice() {
        warnings.push(FitWarning::AlmostSolved {
            elements: almost.len(),
            first: *first,
        });
    }
    if condition_number > CONDITION_WARNING {
        warnings.push(FitWarning::IllConditioned { condition_number });
    }
    Ok(Fit {
        realization: Realization::Roger(approx),
        report: FitReport {
            method: "roger".into(),
            status,
            iterations,
            max_rel_error,
            rms_error,
            worst_k,
            worst_element,
            lag_choice: String::new(),
            elements,
            condition_number,
            warnings,
            lag_optimization,
        },
    })
}

/// A setting refused: `field = value`, with what was expected.
fn invalid(field: &str, value: String, expected: &str) -> FitError {
    FitError::InvalidSetting {
        field: field.into(),
        value,
        expected: expected.into(),
    }
}

/// Roger's checks of `settings` ([`super::FitSettingsBuilder::build`]): all of [`fit`]'s when
/// the samples are given, those that do not depend on them otherwise.
pub(super) fn validate(samples: Option<&Samples>, settings: &FitSettings) -> Result<(), FitError> {
    let gammas = checked_lags(samples, settings)?;
    let (zero_index, exact_index) = exact_indices(samples, settings)?;
    if let Some(samples) = samples {
        check_counts(samples, settings, gammas.len(), zero_index, &exact_index)?;
    }
    Ok(())
}

/// The settings checked (against the samples, when given); the lags to fit with (given, or
/// [`default_lags`] for a count).
fn checked_lags(samples: Option<&Samples>, settings: &FitSettings) -> Result<Vec<f64>, FitError> {
    if !(settings.k_max.is_finite() && settings.k_max > 0.0) {
        return Err(invalid(
            "k_max",
            format!("{:?}", settings.k_max),
            "a finite reduced frequency > 0",
        ));
    }
    let gammas = match &settings.lags {
        Lags::Count(n) if *n > 64 => {
            return Err(invalid("lags", n.to_string(), "at most 64 lags"));
        }
        Lags::Count(n) => default_lags(*n, settings.k_max),
        Lags::Given(g) => g.clone(),
    };
    validate_lags(&gammas)?;
    if let Some(b) = settings.bound {
        if !(b.is_finite() && b > 0.0) {
            return Err(invalid(
                "bound",
                format!("{b:?}"),
                "a finite coefficient bound > 0",
            ));
        }
    }
    if let Some(w) = &settings.weights {
        if let Some(n) = samples.map(|s| s.k().len()).filter(|&n| w.len() != n) {
            return Err(invalid(
                "weights",
                format!("{} weights", w.len()),
                &format!("one weight per sample ({n})"),
            ));
        }
        if let Some(i) = w.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(invalid(
                &format!("weights[{i}]"),
                format!("{:?}", w[i]),
                "a finite weight > 0",
            ));
        }
    }
    let shape = samples.map(Samples::shape);
    check_fixed("fixed_a1", &settings.fixed_a1, shape)?;
    check_fixed("fixed_a2", &settings.fixed_a2, shape)?;
    Ok(gammas)
}

/// The samples held exact: k = 0 (when `exact_at_zero`) and each of `exact_at`, which must be
/// distinct sampled reduced frequencies > 0. Without the samples, only that each of
/// `exact_at` is > 0 and distinct (and no indices).
fn exact_indices(
    samples: Option<&Samples>,
    settings: &FitSettings,
) -> Result<(Option<usize>, Vec<usize>), FitError> {
    let Some(samples) = samples else {
        for (i, &k) in settings.exact_at.iter().enumerate() {
            exact_point(i, k)?;
            let seen = &settings.exact_at[..i];
            if seen
                .iter()
                .any(|&x| (x - k).abs() <= super::K_DISTINCT_ATOL)
            {
                return Err(invalid(
                    &format!("exact_at[{i}]"),
                    format!("{k:?}"),
                    "distinct reduced frequencies",
                ));
            }
        }
        return Ok((None, Vec::new()));
    };
    let zero_index = if settings.exact_at_zero {
        Some(samples.index_of(0.0).ok_or_else(|| {
            invalid(
                "exact_at_zero",
                "true".into(),
                "a sample at k = 0 (or exact_at_zero = false)",
            )
        })?)
    } else {
        None
    };
    let mut exact_index = Vec::new();
    for (i, &k) in settings.exact_at.iter().enumerate() {
        exact_point(i, k)?;
        let m = samples.index_of(k).ok_or_else(|| {
            invalid(
                &format!("exact_at[{i}]"),
                format!("{k:?}"),
                "one of the sampled reduced frequencies",
            )
        })?;
        if exact_index.contains(&m) {
            return Err(invalid(
                &format!("exact_at[{i}]"),
                format!("{k:?}"),
                "distinct reduced frequencies",
            ));
        }
        exact_index.push(m);
    }
    Ok((zero_index, exact_index))
}

/// `exact_at[i] = k` is a reduced frequency > 0.
fn exact_point(i: usize, k: f64) -> Result<(), FitError> {
    if k.is_finite() && k > 0.0 {
        Ok(())
    } else {
        Err(invalid(
            &format!("exact_at[{i}]"),
            format!("{k:?}"),
            "a reduced frequency > 0 (k = 0 is exact_at_zero)",
        ))
    }
}

/// Enough equations for the coefficients of each element, and no more equality constraints
/// than coefficients.
fn check_counts(
    samples: &Samples,
    settings: &FitSettings,
    lags: usize,
    zero_index: Option<usize>,
    exact_index: &[usize],
) -> Result<(), FitError> {
    let unknowns = lags + 3;
    let equations: usize = samples
        .k()
        .iter()
        .map(|&k| if k > 0.0 { 2 } else { 1 })
        .sum();
    if equations < unknowns {
        return Err(FitError::TooFewSamples {
            equations,
            unknowns,
        });
    }
    let equalities = zero_index.map_or(0, |_| 1)
        + 2 * exact_index.len()
        + usize::from(settings.fixed_a1.is_some())
        + usize::from(settings.fixed_a2.is_some());
    if equalities > unknowns {
        return Err(invalid(
            "exact_at",
            format!("{equalities} equality constraints"),
            &format!("at most {unknowns} (the number of coefficients per element)"),
        ));
    }

    Ok(())
}

/// The lags after Nelder–Mead from `gammas`, and what it did; the starting lags are kept if
/// the optimizer found nothing better (from an infeasible start, or one at a local minimum).
fn optimized_lags(
    problem: &Problem,
    gammas: Vec<f64>,
    k_max: f64,
) -> Result<(Vec<f64>, LagOptimization), FitError> {
    let before = objective_of(problem, &gammas)?;
    let (best, evaluations, stop) = optimize_lags(problem, &gammas, k_max)?;
    let after = objective_of(problem, &best)?;
    let improved = after < before;
    let chosen = if improved { best } else { gammas.clone() };
    Ok((
        chosen,
        LagOptimization {
            gammas_before: gammas,
            objective_before: before,
            objective_after: after,
            improved,
            evaluations,
            stop,
        },
    ))
}

fn objective_of(problem: &Problem, gammas: &[f64]) -> Result<f64, FitError> {
    let (approx, _, _, _) = problem.fit_all(gammas)?;
    Ok(problem.objective(&approx))
}

/// Objective evaluations allowed to the lag optimizer.
const LAG_OPT_MAX_EVALUATIONS: usize = 400;
/// Relative spread of the simplex objective values at which Nelder–Mead stops.
const LAG_OPT_FTOL: f64 = 1e-10;

/// Nelder–Mead over `log γ`, minimizing the RMS error of the constrained fit. Lags are kept in
/// `[1e-3, 10]·k_max` and at least 1 % apart (outside: objective +∞).
///
/// ## References
/// - J. A. Nelder, R. Mead, *A simplex method for function minimization*, Comput. J. 7 (1965).
fn optimize_lags(
    problem: &Problem,
    start: &[f64],
    k_max: f64,
) -> Result<(Vec<f64>, usize, SimplexStop), FitError> {
    optimize_log_lags(
        start,
        k_max,
        LAG_OPT_MAX_EVALUATIONS,
        LAG_OPT_FTOL,
        |g| match objective_of(problem, g) {
            Ok(v) => Ok(v),
            Err(FitError::NotSolved { .. }) => Ok(f64::INFINITY),
            Err(e) => Err(e),
        },
    )
}

/// Nelder–Mead over `log γ` of `objective` (given the lags) from `start`, within
/// `[1e-3, 10]·k_max` and with lags at least 1 % apart (outside: +∞, not evaluated): the best
/// lags, sorted, the evaluations done and how the simplex stopped. Shared by Roger's lag
/// optimization and the minimum-state root optimization.
pub(crate) fn optimize_log_lags(
    start: &[f64],
    k_max: f64,
    max_evaluations: usize,
    ftol: f64,
    mut objective: impl FnMut(&[f64]) -> Result<f64, FitError>,
) -> Result<(Vec<f64>, usize, SimplexStop), FitError> {
    let evaluations = std::cell::Cell::new(0usize);
    let bounded = |x: &[f64]| -> Result<f64, FitError> {
        evaluations.set(evaluations.get() + 1);
        let g: Vec<f64> = x.iter().map(|v| v.exp()).collect();
        if g.iter()
            .any(|&v| !(1e-3 * k_max..=10.0 * k_max).contains(&v))
        {
            return Ok(f64::INFINITY);
        }
        let mut sorted = g.clone();
        sorted.sort_by(f64::total_cmp);
        if sorted.windows(2).any(|w| w[1] < 1.01 * w[0]) {
            return Ok(f64::INFINITY);
        }
        objective(&g)
    };
    let x0: Vec<f64> = start.iter().map(|g| g.ln()).collect();
    let (best, _, stop) = nelder_mead(
        bounded,
        &x0,
        NelderMead {
            step: 0.3,
            max_evaluations,
            ftol,
        },
        &evaluations,
    )?;
    let mut g: Vec<f64> = best.iter().map(|v| v.exp()).collect();
    g.sort_by(f64::total_cmp);
    Ok((g, evaluations.get(), stop))
}

/// Settings of [`nelder_mead`].
#[derive(Debug, Clone, Copy)]
struct NelderMead {
    /// Offset of the initial simplex's vertices from the start, along each axis.
    step: f64,
    /// Evaluations (counted by the objective itself into the `Cell`) before it stops.
    max_evaluations: usize,
    /// Relative spread of the simplex's values at which it stops.
    ftol: f64,
}

/// The Nelder–Mead simplex method (reflection 1, expansion 2, contractions ½, shrink ½)
/// minimizing `objective` from `x0`: the best vertex, its value and how it stopped. An
/// infinite value marks an infeasible point; the method moves away from it (from an infeasible
/// start it returns the start, with an infinite value and [`SimplexStop::NoFeasiblePoint`],
/// when no vertex becomes feasible).
fn nelder_mead<E>(
    mut objective: impl FnMut(&[f64]) -> Result<f64, E>,
    x0: &[f64],
    settings: NelderMead,
    evaluations: &std::cell::Cell<usize>,
) -> Result<(Vec<f64>, f64, SimplexStop), E> {
    let n = x0.len();
    let mut simplex: Vec<Vec<f64>> = vec![x0.to_vec()];
    for i in 0..n {
        let mut x = x0.to_vec();
        x[i] += settings.step;
        simplex.push(x);
    }
    let mut values: Vec<f64> = Vec::with_capacity(n + 1);
    for x in &simplex {
        values.push(objective(x)?);
    }
    let mut stop = SimplexStop::EvaluationLimit;
    while evaluations.get() < settings.max_evaluations {
        let mut order: Vec<usize> = (0..=n).collect();
        order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
        simplex = order.iter().map(|&i| simplex[i].clone()).collect();
        values = order.iter().map(|&i| values[i]).collect();
        let (best, worst) = (values[0], values[n]);
        if worst.is_finite() && (worst - best) <= settings.ftol * best.abs().max(f64::MIN_POSITIVE)
        {
            stop = SimplexStop::Converged;
            break;
        }
        let centroid: Vec<f64> = (0..n)
            .map(|d| simplex[..n].iter().map(|x| x[d]).sum::<f64>() / n as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            (0..n)
                .map(|d| centroid[d] + t * (simplex[n][d] - centroid[d]))
                .collect()
        };
        let xr = along(-1.0);
        let fr = objective(&xr)?;
        if fr < values[0] {
            let xe = along(-2.0);
            let fe = objective(&xe)?;
            if fe < fr {
                simplex[n] = xe;
                values[n] = fe;
            } else {
                simplex[n] = xr;
                values[n] = fr;
            }
        } else if fr < values[n - 1] {
            simplex[n] = xr;
            values[n] = fr;
        } else {
            let xc = if fr < values[n] {
                along(-0.5)
            } else {
                along(0.5)
            };
            let fc = objective(&xc)?;
            if fc < values[n].min(fr) {
                simplex[n] = xc;
                values[n] = fc;
            } else {
                for i in 1..=n {
                    let shrunk: Vec<f64> = (0..n)
                        .map(|d| simplex[0][d] + 0.5 * (simplex[i][d] - simplex[0][d]))
                        .collect();
                    values[i] = objective(&shrunk)?;
                    simplex[i] = shrunk;
                }
            }
        }
    }
    let best = (0..=n)
        .min_by(|&a, &b| values[a].total_cmp(&values[b]))
        .unwrap_or(0);
    let stop = unless_infeasible(stop, values[best]);
    Ok((simplex[best].clone(), values[best], stop))
}

/// `stop`, or [`SimplexStop::NoFeasiblePoint`] when the best value found is infinite.
fn unless_infeasible(stop: SimplexStop, best: f64) -> SimplexStop {
    if best.is_infinite() {
        SimplexStop::NoFeasiblePoint
    } else {
        stop
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    const SETTINGS: NelderMead = NelderMead {
        step: 0.3,
        max_evaluations: 400,
        ftol: 1e-12,
    };

    fn quadratic(x: &[f64]) -> f64 {
        1.0 + (x[0] - 2.0).powi(2) + 10.0 * (x[1] + 1.0).powi(2)
    }

    /// A quadratic bowl: the minimum (2, −1) to 5e-6 (measured 4.4e-7), in the 106 evaluations it
    /// took when measured
    /// (so that a broken contraction or expansion, which still converges but slower, is seen).
    #[test]
    fn nelder_mead_finds_the_minimum_of_a_bowl() {
        const X_TOL: f64 = 5e-6;
        let count = Cell::new(0);
        let (x, f, stop) = nelder_mead(
            |x: &[f64]| -> Result<f64, ()> {
                count.set(count.get() + 1);
                Ok(quadratic(x))
            },
            &[0.0, 0.0],
            SETTINGS,
            &count,
        )
        .unwrap();
        println!("minimum {x:?}, f = {f}, {} evaluations", count.get());
        assert!(
            (x[0] - 2.0).abs() < X_TOL && (x[1] + 1.0).abs() < X_TOL,
            "{x:?}"
        );
        assert!((f - 1.0).abs() < 1e-10);
        assert_eq!(stop, SimplexStop::Converged);
        assert!(count.get() <= MEASURED_EVALUATIONS + 10, "{}", count.get());
    }
    /// Evaluations the bowl took (measured).
    const MEASURED_EVALUATIONS: usize = 106;

    /// An infinite value marks an infeasible point: from an infeasible start the simplex moves
    /// to the feasible side and finds the minimum there; with nothing feasible it returns the
    /// start, infinite, after its budget.
    #[test]
    fn nelder_mead_leaves_an_infeasible_start() {
        let count = Cell::new(0);
        let feasible = |x: &[f64]| -> Result<f64, ()> {
            count.set(count.get() + 1);
            Ok(if x[0] < 0.0 {
                f64::INFINITY
            } else {
                quadratic(x)
            })
        };
        let (x, f, stop) = nelder_mead(feasible, &[-0.1, 0.0], SETTINGS, &count).unwrap();
        assert_eq!(stop, SimplexStop::Converged);
        assert!(
            (x[0] - 2.0).abs() < 1e-4 && (x[1] + 1.0).abs() < 1e-4,
            "{x:?} {f}"
        );
        let count = Cell::new(0);
        let nowhere = |_: &[f64]| -> Result<f64, ()> {
            count.set(count.get() + 1);
            Ok(f64::INFINITY)
        };
        let (x, f, stop) = nelder_mead(nowhere, &[0.5, 0.5], SETTINGS, &count).unwrap();
        assert_eq!(stop, SimplexStop::NoFeasiblePoint);
        assert_eq!(x, vec![0.5, 0.5]);
        assert!(f.is_infinite());
        assert!(count.get() >= SETTINGS.max_evaluations);
    }

    /// A budget too small for the bowl ends at the limit, with the best vertex so far (finite);
    /// one evaluation more than the bowl needed (measured) converges.
    #[test]
    fn nelder_mead_says_when_its_budget_ran_out() {
        for (budget, want) in [
            (20, SimplexStop::EvaluationLimit),
            (MEASURED_EVALUATIONS + 10, SimplexStop::Converged),
        ] {
            let count = Cell::new(0);
            let (_, f, stop) = nelder_mead(
                |x: &[f64]| -> Result<f64, ()> {
                    count.set(count.get() + 1);
                    Ok(quadratic(x))
                },
                &[0.0, 0.0],
                NelderMead {
                    max_evaluations: budget,
                    ..SETTINGS
                },
                &count,
            )
            .unwrap();
            assert_eq!(stop, want, "budget {budget}");
            assert!(f.is_finite());
        }
    }

    /// An error of the objective stops the method and is returned.
    #[test]
    fn nelder_mead_passes_errors_on() {
        let count = Cell::new(0);
        let failing = |x: &[f64]| -> Result<f64, &'static str> {
            count.set(count.get() + 1);
            if count.get() > 5 {
                Err("objective failed")
            } else {
                Ok(quadratic(x))
            }
        };
        assert_eq!(
            nelder_mead(failing, &[0.0, 0.0], SETTINGS, &count).unwrap_err(),
            "objective failed"
        );
    }
}
