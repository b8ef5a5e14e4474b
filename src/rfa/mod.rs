//! Rational function approximations of sampled matrix functions `H(ik)`, and the aerodynamic
//! realization the state-space assembler uses.
//!
//! The fitters know nothing of aerodynamics: they fit any sampled complex matrix (generalized
//! forces, gust columns, tabulated panel-code data). Roger's form ([`roger`]):
//!
//! ```text
//! H(s) ≈ A0 + A1 s + A2 s² + Σ_{j=1..n_l} A_{2+j} s/(s + γ_j),   s = ik.
//! ```
//!
//! Every fit result is a [`Realization`]: the polynomial part `A0, A1, A2` and a lag part in
//! state-space form, `D (sI − R)⁻¹ E s` with R diagonal and negative ([`LagForm`]). For Roger's
//! form `D = [A3 … A_{2+n_l}]`, `R = diag(−γ_j I)`, `E = [I; …; I]`: n·n_l aerodynamic states.
//! The assembler only sees the lag form, so another realization (Karpel's minimum state, n_l
//! states in all) plugs in without touching it.

pub mod minstate;
pub mod roger;

use nalgebra::DMatrix;
use num_complex::Complex64;
use serde::Serialize;

use crate::aero::{validate_lags, RationalApprox};
use crate::error::FitError;

pub use minstate::{fit_minimum_state, MinimumState, Termination};
pub use roger::{fit, CONDITION_WARNING};

/// Two sample k closer than this (absolute) are duplicates.
pub(crate) const K_DISTINCT_ATOL: f64 = 1e-12;

/// Samples `H(ik_m)`, m = 1..M, each a `rows × cols` complex matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct Samples {
    k: Vec<f64>,
    values: Vec<DMatrix<Complex64>>,
}

impl Samples {
    /// Validates: at least one sample, every k finite, ≥ 0 and strictly increasing, every value
    /// finite and of one shape.
    pub fn new(k: Vec<f64>, values: Vec<DMatrix<Complex64>>) -> Result<Self, FitError> {
        let bad = |field: &str, value: String, expected: &str| FitError::InvalidSamples {
            field: field.into(),
            value,
            expected: expected.into(),
        };
        if k.is_empty() || k.len() != values.len() {
            return Err(bad(
                "k",
                format!(
                    "{} reduced frequencies for {} matrices",
                    k.len(),
                    values.len()
                ),
                "one or more samples, one matrix per reduced frequency",
            ));
        }
        for (i, &ki) in k.iter().enumerate() {
            if !(ki.is_finite() && ki >= 0.0) {
                return Err(bad(
                    &format!("k[{i}]"),
                    format!("{ki:?}"),
                    "a finite reduced frequency >= 0",
                ));
            }
        }
        for (i, w) in k.windows(2).enumerate() {
            if w[1] - w[0] <= K_DISTINCT_ATOL {
                return Err(bad(
                    &format!("k[{}]", i + 1),
                    w[1].to_string(),
                    &format!("reduced frequencies in increasing order, each greater than the one before ({})", w[0]),
                ));
            }
        }
        let shape = values[0].shape();
        for (i, v) in values.iter().enumerate() {
            if v.shape() != shape {
                return Err(bad(
                    &format!("values[{i}]"),
                    format!("{:?}", v.shape()),
                    &format!("the shape {shape:?} of the first sample"),
                ));
            }
            if v.iter().any(|z| !(z.re.is_finite() && z.im.is_finite())) {
                return Err(bad(
                    &format!("values[{i}]"),
                    format!("at k = {}", k[i]),
                    "finite entries",
                ));
            }
        }
        if shape.0 == 0 || shape.1 == 0 {
            return Err(bad(
                "values",
                format!("{shape:?}"),
                "a matrix with at least one element",
            ));
        }
        Ok(Self { k, values })
    }

    /// Samples `f` at each `k`.
    pub fn from_fn(k: Vec<f64>, f: impl Fn(f64) -> DMatrix<Complex64>) -> Result<Self, FitError> {
        let values = k.iter().map(|&k| f(k)).collect();
        Self::new(k, values)
    }

    pub fn k(&self) -> &[f64] {
        &self.k
    }

    pub fn values(&self) -> &[DMatrix<Complex64>] {
        &self.values
    }

    /// `(rows, cols)` of every sample.
    pub fn shape(&self) -> (usize, usize) {
        self.values[0].shape()
    }

    pub(crate) fn index_of(&self, k: f64) -> Option<usize> {
        self.k
            .iter()
            .position(|&x| (x - k).abs() <= K_DISTINCT_ATOL)
    }
}

/// An element whose largest |Q| is below this fraction of its row's largest is measured (and,
/// in the minimum-state fit, weighted) against that floor instead of its own size. A row is
/// one generalized force (or load): an error of 1 % of the row's largest term moves that force
/// by about 1 %, whatever the size of the element it sits in, so smaller couplings and
/// structurally zero ones (orthogonal modes: Goland's bending1–bending2 coupling is 1e-13 of the
/// diagonal, quadrature round-off) are held to that, not to their own size. Measured on
/// Goland's wing with 8 minimum-state roots: with a floor of 1e-6 of the largest element
/// instead, the zero couplings, weighted 1e6 above the rest, pinned every root to the
/// bending–torsion terms: the diagonals got no lag term at all, and the fit stalled at 6 %
/// whatever the number of roots. With this floor 16 roots reach 1.1 % and the flutter speed
/// 1.8e-3 of the determinant's.
pub const ELEMENT_SCALE_FLOOR: f64 = 1e-2;

/// Below this fraction of the largest element of the whole matrix every element is measured
/// against it (rows and columns of modes without aerodynamic coupling, all zero).
pub const MATRIX_SCALE_FLOOR: f64 = 1e-6;

/// The scale of every element (row-major): its largest weighted |Q| over the samples, floored
/// at [`ELEMENT_SCALE_FLOOR`] × its row's largest and at
/// [`MATRIX_SCALE_FLOOR`] × the largest element's (1 for an all-zero matrix).
pub fn element_scales(samples: &Samples, weights: &[f64]) -> Vec<f64> {
    let (rows, cols) = samples.shape();
    let s: Vec<f64> = (0..rows * cols)
        .map(|n| {
            samples
                .values()
                .iter()
                .zip(weights)
                .map(|(v, w)| w * v[(n / cols, n % cols)].norm())
                .fold(0.0, f64::max)
        })
        .collect();
    let top = s.iter().copied().fold(0.0, f64::max);
    if top <= 0.0 {
        return vec![1.0; rows * cols];
    }
    let row_max: Vec<f64> = (0..rows)
        .map(|i| {
            s[i * cols..(i + 1) * cols]
                .iter()
                .copied()
                .fold(0.0, f64::max)
        })
        .collect();
    s.iter()
        .enumerate()
        .map(|(n, &x)| {
            let local = ELEMENT_SCALE_FLOOR * row_max[n / cols];
            x.max(local).max(MATRIX_SCALE_FLOOR * top)
        })
        .collect()
}

/// The errors of a fit against its samples: per element, the RMS over elements and samples,
/// the largest relative error, its k and its element. Errors are relative to each element's
/// largest |data| ([`element_scales`], floored). Shared by every fitting method, so their
/// reports measure alike.
#[derive(Debug, Clone, PartialEq)]
pub struct FitErrors {
    pub elements: Vec<ElementError>,
    pub rms_error: f64,
    pub max_rel_error: f64,
    pub worst_k: f64,
    pub worst_element: (usize, usize),
}

impl FitErrors {
    /// `fit(k)` evaluates the approximation at each sample's k.
    pub fn of(samples: &Samples, fit: impl Fn(f64) -> DMatrix<Complex64>) -> Self {
        let (rows, cols) = samples.shape();
        let k = samples.k();
        let fits: Vec<DMatrix<Complex64>> = k.iter().map(|&k| fit(k)).collect();
        let scales = element_scales(samples, &vec![1.0; k.len()]);
        let mut elements = Vec::with_capacity(rows * cols);
        let mut sum_sq = 0.0;
        for r in 0..rows {
            for c in 0..cols {
                let scale = scales[r * cols + c];
                let (mut worst, mut worst_k, mut sq) = (0.0, k[0], 0.0);
                for (m, &km) in k.iter().enumerate() {
                    let e = (fits[m][(r, c)] - samples.values()[m][(r, c)]).norm() / scale;
                    sq += e * e;
                    if e > worst {
                        worst = e;
                        worst_k = km;
                    }
                }
                sum_sq += sq;
                elements.push(ElementError {
                    row: r,
                    col: c,
                    max_rel_error: worst,
                    rms_error: (sq / k.len() as f64).sqrt(),
                    worst_k,
                });
            }
        }
        let worst = elements
            .iter()
            .max_by(|a, b| a.max_rel_error.total_cmp(&b.max_rel_error))
            .cloned();
        let (max_rel_error, worst_k, worst_element) = worst
            .map(|w| (w.max_rel_error, w.worst_k, (w.row, w.col)))
            .unwrap_or((0.0, 0.0, (0, 0)));
        Self {
            rms_error: (sum_sq / (k.len() * rows * cols) as f64).sqrt(),
            elements,
            max_rel_error,
            worst_k,
            worst_element,
        }
    }
}

/// How the lags are chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum Lags {
    /// `n_l` lags by the seed's rule [`default_lags`].
    Count(usize),
    /// Given lags γ_j (> 0, distinct).
    Given(Vec<f64>),
}

/// Settings of a fit. `Default`: 4 lags by the rule for `k_max = 1`, exact at k = 0, nothing
/// else constrained, no lag optimization, uniform weights.
#[derive(Debug, Clone, PartialEq)]
pub struct FitSettings {
    pub lags: Lags,
    /// Largest reduced frequency of interest, for the lag rule.
    pub k_max: f64,
    /// `A0 = H(0)` exactly (needs a sample at k = 0). On by default (Tiffany & Adams).
    pub exact_at_zero: bool,
    /// Reduced frequencies (> 0, each one of the samples) where real and imaginary parts are
    /// matched exactly.
    pub exact_at: Vec<f64>,
    /// Fixed A1 (e.g. aerodynamic damping from theory).
    pub fixed_a1: Option<DMatrix<f64>>,
    /// Fixed A2 (e.g. apparent mass from theory).
    pub fixed_a2: Option<DMatrix<f64>>,
    /// Bound `|A_c(i, j)| <= bound` on every coefficient that no equality fixes (all but A0
    /// when `exact_at_zero`, and a fixed A1 or A2), to tame ill-conditioned lag sets.
    pub bound: Option<f64>,
    /// Optimize the lags (Nelder–Mead over log γ) starting from the chosen ones.
    pub optimize_lags: bool,
    /// One weight per sample (`None`: all 1): the least-squares residual of sample m is scaled
    /// by `weights[m]`, so `1/|H(k_m)|` makes the error relative.
    pub weights: Option<Vec<f64>>,
}

impl Default for FitSettings {
    fn default() -> Self {
        Self {
            lags: Lags::Count(4),
            k_max: 1.0,
            exact_at_zero: true,
            exact_at: Vec::new(),
            fixed_a1: None,
            fixed_a2: None,
            bound: None,
            optimize_lags: false,
            weights: None,
        }
    }
}

impl FitSettings {
    /// A builder from [`FitSettings::default`] whose `build` validates the settings once
    /// (Clarabel's `DefaultSettingsBuilder` style).
    ///
    /// ```
    /// use fluttersim::rfa::{FitSettings, Lags};
    /// let s = FitSettings::builder().gammas(vec![0.1, 0.4]).k_max(0.8).build().unwrap();
    /// assert_eq!(s.lags, Lags::Given(vec![0.1, 0.4]));
    /// // A lag count that the minimum-state form lacks (no roots) is refused at build time.
    /// assert!(FitSettings::builder().lag_count(0).build_minimum_state().is_err());
    /// ```
    pub fn builder() -> FitSettingsBuilder<'static> {
        FitSettingsBuilder {
            settings: FitSettings::default(),
            samples: None,
        }
    }
}

/// Builds [`FitSettings`] and validates them in one step: [`Self::build`] by the rules of
/// Roger's fit ([`fit`]), [`Self::build_minimum_state`] by those of the minimum-state fit
/// ([`fit_minimum_state`]), which refuses what that form lacks (exact fits at k > 0, a
/// coefficient bound). Given the samples to be fitted ([`Self::samples`]) they check
/// everything the fit would (weights per sample, exact points among the samples, fixed
/// matrices of their shape, enough equations); without, what does not depend on them. The
/// refusals are the fits' own, with their messages.
#[derive(Debug, Clone)]
pub struct FitSettingsBuilder<'a> {
    settings: FitSettings,
    samples: Option<&'a Samples>,
}

impl<'a> FitSettingsBuilder<'a> {
    /// How the lags are chosen.
    pub fn lags(mut self, lags: Lags) -> Self {
        self.settings.lags = lags;
        self
    }
    /// `n` lags by the rule [`default_lags`].
    pub fn lag_count(self, n: usize) -> Self {
        self.lags(Lags::Count(n))
    }
    /// Given lags (> 0, distinct).
    pub fn gammas(self, gammas: Vec<f64>) -> Self {
        self.lags(Lags::Given(gammas))
    }
    /// Largest reduced frequency of interest (finite, > 0).
    pub fn k_max(mut self, k_max: f64) -> Self {
        self.settings.k_max = k_max;
        self
    }
    /// `A0 = H(0)` exactly (needs a sample at k = 0).
    pub fn exact_at_zero(mut self, on: bool) -> Self {
        self.settings.exact_at_zero = on;
        self
    }
    /// Reduced frequencies (> 0, distinct, each one of the samples) matched exactly.
    pub fn exact_at(mut self, k: Vec<f64>) -> Self {
        self.settings.exact_at = k;
        self
    }
    /// A fixed A1 (finite, of the sample shape).
    pub fn fixed_a1(mut self, a1: Option<DMatrix<f64>>) -> Self {
        self.settings.fixed_a1 = a1;
        self
    }
    /// A fixed A2 (finite, of the sample shape).
    pub fn fixed_a2(mut self, a2: Option<DMatrix<f64>>) -> Self {
        self.settings.fixed_a2 = a2;
        self
    }
    /// A bound on every free coefficient (finite, > 0).
    pub fn bound(mut self, bound: Option<f64>) -> Self {
        self.settings.bound = bound;
        self
    }
    /// Optimize the lags from the chosen ones.
    pub fn optimize_lags(mut self, on: bool) -> Self {
        self.settings.optimize_lags = on;
        self
    }
    /// One weight per sample (finite, > 0); `None`: all 1.
    pub fn weights(mut self, weights: Option<Vec<f64>>) -> Self {
        self.settings.weights = weights;
        self
    }
    /// The samples the settings will fit, to check them against.
    pub fn samples<'b>(self, samples: &'b Samples) -> FitSettingsBuilder<'b> {
        FitSettingsBuilder {
            settings: self.settings,
            samples: Some(samples),
        }
    }

    /// The settings, checked by Roger's fit's rules.
    pub fn build(self) -> Result<FitSettings, FitError> {
        roger::validate(self.samples, &self.settings)?;
        Ok(self.settings)
    }

    /// The settings, checked by the minimum-state fit's rules (1 to 64 roots, no exact fits at
    /// k > 0, no coefficient bound).
    pub fn build_minimum_state(self) -> Result<FitSettings, FitError> {
        let roots = minstate::checked_roots(&self.settings)?;
        if let Some(samples) = self.samples {
            minstate::checked_weights(samples, &self.settings, roots.len())?;
        }
        Ok(self.settings)
    }
}

/// The seed lecture's lag rule `γ_n = 1.7 k_max n²/(n_l + 1)²`, n = 1..n_l.
///
/// ```
/// let g = fluttersim::rfa::default_lags(4, 1.0);
/// assert!((g[3] - 1.7 * 16.0 / 25.0).abs() < 1e-15);
/// ```
pub fn default_lags(n_lags: usize, k_max: f64) -> Vec<f64> {
    let d = ((n_lags + 1) * (n_lags + 1)) as f64;
    (1..=n_lags)
        .map(|n| 1.7 * k_max * (n * n) as f64 / d)
        .collect()
}

/// A matrix as nested rows (for JSON).
pub fn matrix_rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

/// The error of one element of the fit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ElementError {
    pub row: usize,
    pub col: usize,
    /// `max_k |fit − data| / max_k |data|` (the denominator floored: [`ELEMENT_SCALE_FLOOR`]).
    pub max_rel_error: f64,
    /// `sqrt(mean_k |fit − data|²) / max_k |data|` (floored likewise).
    pub rms_error: f64,
    /// The sample k of the largest error.
    pub worst_k: f64,
}

/// Before and after a lag optimization.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LagOptimization {
    pub gammas_before: Vec<f64>,
    /// The objective (weighted RMS error of the constrained fit) with the starting lags.
    pub objective_before: f64,
    /// The objective with the lags the optimizer found (which are kept only if better).
    pub objective_after: f64,
    /// Whether the optimized lags were kept.
    pub improved: bool,
    /// Objective evaluations (each one QP per element).
    pub evaluations: usize,
    /// How the simplex stopped (not in the JSON report, which predates it).
    #[serde(skip)]
    pub stop: SimplexStop,
}

/// How a Nelder–Mead search of the lags (or minimum-state roots) ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[non_exhaustive]
pub enum SimplexStop {
    /// The simplex's values agree to the search's relative tolerance.
    Converged,
    /// The evaluation budget ran out before they did (the best vertex so far is returned).
    EvaluationLimit,
    /// No vertex was feasible when the budget ran out: the start is returned, unimproved.
    NoFeasiblePoint,
}

/// How a fit's solver ended (serialized as its name).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum FitStatus {
    /// Clarabel solved every element to its full tolerances.
    Solved,
    /// Clarabel stopped within its reduced tolerances on at least one element (warned).
    AlmostSolved,
    /// The minimum-state iteration converged (why: `MinimumState::termination`, one of
    /// `Gradient`, `CostStall`, `Step`, `NoDescent`).
    Converged,
    /// The minimum-state iteration stopped at its budget or found no start (warned; which:
    /// `MinimumState::termination`, `IterationLimit` or `NoStart`).
    MaxIterations,
}

impl std::fmt::Display for FitStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        std::fmt::Debug::fmt(self, f)
    }
}

/// Something a fit warns of. `Display` is the warning's text, and a report serializes each
/// warning as that text.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum FitWarning {
    /// Clarabel stopped at `AlmostSolved` on `elements` elements, the first `first`.
    AlmostSolved {
        elements: usize,
        first: (usize, usize),
    },
    /// The column-scaled design matrix's condition number is above
    /// [`roger::CONDITION_WARNING`].
    IllConditioned { condition_number: f64 },
    /// The minimum-state iteration stopped at its budget of `iterations`
    /// ([`minstate::Termination::IterationLimit`]).
    MinimumStateBudget { iterations: usize },
    /// The minimum-state fit found no start ([`minstate::Termination::NoStart`]).
    MinimumStateNoStart,
    /// The largest error `max_rel_error` (element `worst_element` at `worst_k`) is above
    /// `threshold`; `reproduces_pk` says what the p-k verification found the state space
    /// reproduces, when it did.
    LargeError {
        max_rel_error: f64,
        worst_element: (usize, usize),
        worst_k: f64,
        threshold: f64,
        reproduces_pk: Option<String>,
    },
}

impl std::fmt::Display for FitWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FitWarning::AlmostSolved { elements, first } => write!(
                f,
                "Clarabel stopped at AlmostSolved (its reduced tolerances) on {elements} \
                 element(s), first ({}, {}): the fit's constraints hold only to those tolerances",
                first.0, first.1
            ),
            FitWarning::IllConditioned { condition_number } => write!(
                f,
                "the design matrix is ill-conditioned (condition number {condition_number:.2e} > \
                 {:.0e}): lags close together or far above k_max; the coefficients may be large \
                 and cancel",
                roger::CONDITION_WARNING
            ),
            FitWarning::MinimumStateBudget { iterations } => write!(
                f,
                "the minimum-state iteration stopped at its budget of {iterations} iterations \
                 before converging to {:.0e}",
                minstate::MINSTATE_TOLERANCE
            ),
            FitWarning::MinimumStateNoStart => f.write_str(
                "the minimum-state fit found no start (the projected lag functions are \
                 singular): E is fitted to a fixed D, nothing was iterated",
            ),
            FitWarning::LargeError {
                max_rel_error,
                worst_element: (r, c),
                worst_k,
                threshold,
                reproduces_pk,
            } => {
                write!(
                    f,
                    "the RFA fit's largest error is {:.1} % (element ({r}, {c}) at k = \
                     {worst_k:.4}), above the {:.0} % this program trusts",
                    100.0 * max_rel_error,
                    100.0 * threshold
                )?;
                match reproduces_pk {
                    None => f.write_str(
                        ": the state space's flutter speeds and responses can be off by as \
                         much (check with --method pk; try more lags, a k_max that covers the \
                         modes, no coefficient bound)",
                    ),
                    Some(how) => write!(
                        f,
                        "; the state space reproduces p-k ({how}), but responses at reduced \
                         frequencies near k = {worst_k:.4} can be off by as much"
                    ),
                }
            }
        }
    }
}

impl Serialize for FitWarning {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// What a fit reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitReport {
    /// Which form: `roger` or `minimum_state`.
    pub method: String,
    /// Clarabel's status (the worst over elements; `Solved` when all solved), or the
    /// minimum-state iteration's.
    pub status: FitStatus,
    /// Interior-point iterations, the most over elements.
    pub iterations: u32,
    /// Largest [`ElementError::max_rel_error`].
    pub max_rel_error: f64,
    /// RMS over elements and samples of the normalized error.
    pub rms_error: f64,
    /// The sample k of the largest relative error.
    pub worst_k: f64,
    /// The element of the largest relative error `(row, col)`.
    pub worst_element: (usize, usize),
    /// How the lags were chosen (empty when the caller gave them to the fitter directly).
    #[serde(skip_serializing_if = "String::is_empty")]
    pub lag_choice: String,
    pub elements: Vec<ElementError>,
    /// Condition number of the column-scaled design matrix.
    pub condition_number: f64,
    /// What the fit warns of (serialized as each warning's text).
    pub warnings: Vec<FitWarning>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lag_optimization: Option<LagOptimization>,
}

/// A fit: the realization and its report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fit {
    pub realization: Realization,
    pub report: FitReport,
}

impl Fit {
    /// One line for the binaries' reports: method, lags, aerodynamic states and the largest
    /// error with its element and k.
    pub fn summary(&self) -> String {
        format!(
            "{}, {} lags ({} aerodynamic states), largest fit error {:.2} % (element {:?} at k = {:.4})",
            self.realization.method(),
            self.realization.n_lags(),
            self.realization.aero_states(),
            100.0 * self.report.max_rel_error,
            self.report.worst_element,
            self.report.worst_k
        )
    }
}

/// The lag part of a realization in state-space form: `Q_lag(s) = D (sI − R)⁻¹ E s`, with
/// `R = diag(r)`, every `r_i < 0` (reduced: the time-domain pole is `(U/b) r_i`).
#[derive(Debug, Clone, PartialEq)]
pub struct LagForm {
    /// rows × n_a.
    pub d: DMatrix<f64>,
    /// n_a diagonal entries of R, all negative.
    pub r: Vec<f64>,
    /// n_a × cols.
    pub e: DMatrix<f64>,
}

impl LagForm {
    /// Number of aerodynamic states n_a.
    pub fn states(&self) -> usize {
        self.r.len()
    }

    /// The lag part grouped by distinct pole: `Σ_p s/(s − r_p) W_p` with `W_p = D_p E_p`, the
    /// columns of D and rows of E that share the pole r_p. Evaluating this costs one n×n matrix
    /// per distinct pole instead of a product through all states.
    pub fn pole_groups(&self) -> Vec<(f64, DMatrix<f64>)> {
        let mut groups: Vec<(f64, DMatrix<f64>)> = Vec::new();
        for (i, &r) in self.r.iter().enumerate() {
            let w = self.d.column(i) * self.e.row(i);
            // Poles are copied from the same lag, so equal ones are bit-identical.
            match groups.iter_mut().find(|g| g.0.to_bits() == r.to_bits()) {
                Some(g) => g.1 += w,
                None => groups.push((r, w)),
            }
        }
        groups
    }
}

/// A fitted aerodynamic realization.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "method", rename_all = "snake_case")]
#[non_exhaustive]
pub enum Realization {
    /// Roger's form: n·n_l lag states.
    Roger(RationalApprox),
    /// Karpel's minimum-state form: n_l lag states in all.
    MinimumState(MinimumState),
}

impl Realization {
    /// `A0` (rows × cols).
    pub fn a0(&self) -> &DMatrix<f64> {
        match self {
            Realization::Roger(r) => r.a(0),
            Realization::MinimumState(m) => &m.polynomial[0],
        }
    }
    /// `A1`.
    pub fn a1(&self) -> &DMatrix<f64> {
        match self {
            Realization::Roger(r) => r.a(1),
            Realization::MinimumState(m) => &m.polynomial[1],
        }
    }
    /// `A2`.
    pub fn a2(&self) -> &DMatrix<f64> {
        match self {
            Realization::Roger(r) => r.a(2),
            Realization::MinimumState(m) => &m.polynomial[2],
        }
    }

    /// The lags γ_j (reduced frequencies).
    pub fn lags(&self) -> &[f64] {
        match self {
            Realization::Roger(r) => &r.gammas,
            Realization::MinimumState(m) => &m.gammas,
        }
    }

    /// Number of lags n_l.
    pub fn n_lags(&self) -> usize {
        self.lags().len()
    }

    /// `(rows, cols)` of the approximated matrix.
    pub fn shape(&self) -> (usize, usize) {
        self.a0().shape()
    }

    /// The lag part in state-space form.
    pub fn lag_form(&self) -> LagForm {
        match self {
            Realization::Roger(r) => r.lag_form(),
            Realization::MinimumState(m) => m.lag_form(),
        }
    }

    /// The lag part grouped by distinct pole, `(r_p, W_p = D_p E_p)` ([`LagForm::pole_groups`]);
    /// for Roger's form directly `(−γ_j, A_{2+j})`.
    pub fn pole_groups(&self) -> Vec<(f64, DMatrix<f64>)> {
        match self {
            Realization::Roger(r) => r
                .gammas
                .iter()
                .enumerate()
                .map(|(j, &g)| (-g, r.a(3 + j).clone()))
                .collect(),
            Realization::MinimumState(m) => m.lag_form().pole_groups(),
        }
    }

    /// Number of aerodynamic states the realization needs.
    pub fn aero_states(&self) -> usize {
        match self {
            Realization::Roger(r) => r.gammas.len() * r.a(0).ncols(),
            Realization::MinimumState(m) => m.gammas.len(),
        }
    }

    /// The method's name (`roger`, `minimum_state`).
    pub fn method(&self) -> &'static str {
        match self {
            Realization::Roger(_) => "roger",
            Realization::MinimumState(_) => "minimum_state",
        }
    }

    /// Evaluates the approximation at `s` (complex, reduced).
    pub fn eval_s(&self, s: Complex64) -> DMatrix<Complex64> {
        match self {
            Realization::Roger(r) => r.eval_s(s),
            Realization::MinimumState(m) => m.eval_s(s),
        }
    }

    /// Evaluates at `s = ik`.
    pub fn eval(&self, k: f64) -> DMatrix<Complex64> {
        self.eval_s(Complex64::new(0.0, k))
    }

    /// The Roger coefficients, if it is Roger's form.
    pub fn as_roger(&self) -> Option<&RationalApprox> {
        match self {
            Realization::Roger(r) => Some(r),
            Realization::MinimumState(_) => None,
        }
    }

    /// The minimum-state approximation, if that is the form.
    pub fn as_minimum_state(&self) -> Option<&MinimumState> {
        match self {
            Realization::MinimumState(m) => Some(m),
            Realization::Roger(_) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each element is measured against its own largest |H|, floored at 1 % of its row's
    /// largest and at 1e-6 of the matrix's largest: a structurally zero coupling is held to
    /// the forces of its row, and an all-zero row (an uncoupled mode) to the whole matrix.
    #[test]
    fn element_scales_floor_at_the_row_and_at_the_matrix() {
        let h = DMatrix::from_row_slice(3, 2, &[4.0, 1e-13, 0.5, 0.02, 0.0, 0.0]);
        let samples = Samples::from_fn(vec![0.0, 1.0], |k| {
            h.map(|x| Complex64::new(x * (1.0 + k), 0.0))
        })
        .unwrap();
        let s = element_scales(&samples, &[1.0, 1.0]);
        let expected = [8.0, 0.08, 1.0, 0.04, 8e-6, 8e-6];
        for (n, (a, b)) in s.iter().zip(expected).enumerate() {
            assert!((a - b).abs() <= 1e-15 * b, "element {n}: {a} vs {b}");
        }
        let zero = Samples::from_fn(vec![0.0], |_| DMatrix::zeros(2, 2)).unwrap();
        assert_eq!(element_scales(&zero, &[1.0]), vec![1.0; 4]);
    }

    /// Each warning's text is the one the fitters wrote before it was typed (the format
    /// strings copied from the code it replaced), and it serializes as that text.
    #[test]
    fn fit_warnings_read_as_the_old_text() {
        let (n, first, cond, iterations) = (3, (1, 2), 2.5e7, 1000);
        let cases = [
            (
                FitWarning::AlmostSolved { elements: n, first },
                format!(
                    "Clarabel stopped at AlmostSolved (its reduced tolerances) on {} element(s), first \
                     ({}, {}): the fit's constraints hold only to those tolerances",
                    n, first.0, first.1
                ),
            ),
            (
                FitWarning::IllConditioned { condition_number: cond },
                format!(
                    "the design matrix is ill-conditioned (condition number {cond:.2e} > \
                     {CONDITION_WARNING:.0e}): lags close together or far above k_max; the coefficients \
                     may be large and cancel"
                ),
            ),
            (
                FitWarning::MinimumStateBudget { iterations },
                format!(
                    "the minimum-state iteration stopped at its budget of {iterations} iterations \
                     before converging to {:.0e}",
                    minstate::MINSTATE_TOLERANCE
                ),
            ),
            (
                FitWarning::MinimumStateNoStart,
                "the minimum-state fit found no start (the projected lag functions are singular): \
                 E is fitted to a fixed D, nothing was iterated"
                    .to_string(),
            ),
        ];
        let (e, (r, c), k, limit) = (0.0734, (0, 1), 0.41234, 0.05);
        let head = format!(
            "the RFA fit's largest error is {:.1} % (element ({r}, {c}) at k = {:.4}), above the {:.0} % \
             this program trusts",
            100.0 * e,
            k,
            100.0 * limit
        );
        let large = |how: Option<&str>| FitWarning::LargeError {
            max_rel_error: e,
            worst_element: (r, c),
            worst_k: k,
            threshold: limit,
            reproduces_pk: how.map(str::to_string),
        };
        let large_cases = [
            (
                large(None),
                format!(
                    "{head}: the state space's flutter speeds and responses can be off by as much (check \
                     with --method pk; try more lags, a k_max that covers the modes, no coefficient bound)"
                ),
            ),
            (
                large(Some("flutter")),
                format!(
                    "{head}; the state space reproduces p-k (flutter), but responses at reduced frequencies \
                     near k = {k:.4} can be off by as much"
                ),
            ),
        ];
        for (w, text) in cases.into_iter().chain(large_cases) {
            assert_eq!(w.to_string(), text);
            assert_eq!(
                serde_json::to_string(&w).unwrap(),
                serde_json::to_string(&text).unwrap()
            );
        }
    }

    /// A 1×1 function sampled at k = 0, 0.1, …, 0.9 (10 samples, 19 real equations).
    fn ten_samples() -> Samples {
        Samples::from_fn((0..10).map(|i| 0.1 * i as f64).collect(), |k| {
            let s = Complex64::new(0.0, k);
            DMatrix::from_element(1, 1, 1.0 + s / (s + 0.3))
        })
        .unwrap()
    }

    /// The field a refusal names.
    fn field_of(r: Result<FitSettings, FitError>) -> String {
        match r {
            Err(FitError::InvalidSetting { field, .. }) => field,
            Err(FitError::TooFewSamples { .. }) => "too few samples".into(),
            other => panic!("expected a refusal, got {other:?}"),
        }
    }

    /// Every refusal of Roger's fit at the builder, at its boundary: the builder with the
    /// samples refuses by the same field and the same message as [`fit`] does with those
    /// settings (the independent route), and the last valid value passes.
    #[test]
    fn the_builder_refuses_what_roger_refuses() {
        let samples = ten_samples();
        let b = FitSettings::builder;
        let nan = f64::NAN;
        let cases: Vec<(FitSettingsBuilder, &str)> = vec![
            (b().k_max(0.0), "k_max"),
            (b().k_max(nan), "k_max"),
            (b().k_max(f64::INFINITY), "k_max"),
            (b().lag_count(65), "lags"),
            (b().gammas(vec![0.1, 0.0]), "gammas[1]"),
            (b().gammas(vec![0.1, 0.1]), "gammas[1]"),
            (b().bound(Some(0.0)), "bound"),
            (b().bound(Some(nan)), "bound"),
            (b().weights(Some(vec![1.0; 9])), "weights"),
            (
                b().weights(Some([vec![1.0; 9], vec![0.0]].concat())),
                "weights[9]",
            ),
            (b().exact_at(vec![0.0]), "exact_at[0]"),
            (b().exact_at(vec![0.55]), "exact_at[0]"),
            (b().exact_at(vec![0.5, 0.5]), "exact_at[1]"),
            (b().exact_at(vec![0.2, 0.4, 0.6, 0.8]), "exact_at"),
            (b().lag_count(17), "too few samples"),
            (b().fixed_a1(Some(DMatrix::zeros(2, 1))), "fixed_a1"),
            (
                b().fixed_a2(Some(DMatrix::from_element(1, 1, nan))),
                "fixed_a2",
            ),
        ];
        for (builder, field) in cases {
            let settings = builder.settings.clone();
            let at_fit = fit(&samples, &settings).unwrap_err().to_string();
            let built = builder.samples(&samples).build();
            let message = built.as_ref().map(|_| ()).unwrap_err().to_string();
            assert_eq!(message, at_fit, "{field}");
            assert_eq!(field_of(built), field);
        }
        let no_zero = Samples::from_fn(vec![0.1, 0.2, 0.3, 0.4], |_| DMatrix::identity(1, 1));
        assert_eq!(
            field_of(b().lag_count(1).samples(&no_zero.unwrap()).build()),
            "exact_at_zero"
        );
        // The last valid values pass, with and without the samples.
        let edge = || {
            b().k_max(f64::MIN_POSITIVE)
                .gammas(vec![0.1, 0.2])
                .bound(Some(f64::MIN_POSITIVE))
                .weights(Some(vec![f64::MIN_POSITIVE; 10]))
                .exact_at(vec![0.2])
                .fixed_a1(Some(DMatrix::zeros(1, 1)))
        };
        assert!(edge().build().is_ok());
        assert!(edge().samples(&samples).build().is_ok());
        assert!(b().lag_count(64).build().is_ok());
        assert!(b().lag_count(8).samples(&samples).build().is_ok());
    }

    /// Without the samples the builder refuses what does not depend on them and leaves the
    /// rest (weights per sample, exact points among the samples, shapes) to the fit.
    #[test]
    fn without_samples_the_builder_checks_what_it_can() {
        let b = FitSettings::builder;
        assert_eq!(
            field_of(b().exact_at(vec![0.5, 0.5]).build()),
            "exact_at[1]"
        );
        assert_eq!(
            field_of(b().weights(Some(vec![1.0, -1.0])).build()),
            "weights[1]"
        );
        let nan = DMatrix::from_element(1, 1, f64::NAN);
        assert_eq!(field_of(b().fixed_a2(Some(nan)).build()), "fixed_a2");
        assert!(b().exact_at(vec![0.55]).build().is_ok());
        assert!(b().weights(Some(vec![1.0; 3])).build().is_ok());
        assert!(b().fixed_a1(Some(DMatrix::zeros(2, 1))).build().is_ok());
        assert!(b().exact_at_zero(true).build().is_ok());
    }

    /// The minimum-state form refuses, at the builder, the options it lacks, with the fit's
    /// messages (checked against `fit_minimum_state` itself).
    #[test]
    fn the_minimum_state_builder_refuses_what_that_form_lacks() {
        let samples = ten_samples();
        let b = FitSettings::builder;
        let cases: Vec<(FitSettingsBuilder, &str)> = vec![
            (b().lag_count(2).exact_at(vec![0.5]), "exact_at"),
            (b().lag_count(2).bound(Some(1.0)), "bound"),
            (b().lag_count(0), "lags"),
            (b().lag_count(65), "lags"),
            (b().gammas(Vec::new()), "gammas"),
            (b().lag_count(2).k_max(0.0), "k_max"),
            (b().lag_count(2).weights(Some(vec![1.0; 9])), "weights"),
            (b().lag_count(18), "too few samples"),
        ];
        for (builder, field) in cases {
            let at_fit = fit_minimum_state(&samples, &builder.settings)
                .unwrap_err()
                .to_string();
            let built = builder.samples(&samples).build_minimum_state();
            let message = built.as_ref().map(|_| ()).unwrap_err().to_string();
            assert_eq!(message, at_fit, "{field}");
            assert_eq!(field_of(built), field);
        }
        // Roger's builder takes what minimum state refuses.
        assert!(b()
            .lag_count(2)
            .exact_at(vec![0.5])
            .bound(Some(1.0))
            .build()
            .is_ok());
        assert!(b().lag_count(1).build_minimum_state().is_ok());
        assert!(b().lag_count(64).build_minimum_state().is_ok());
    }
}
