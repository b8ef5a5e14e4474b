//! The model file's `rfa` block, validated: how to fit a system's Q(k), and the fit itself.
//!
//! ## Samples
//! An analytic model (a Theodorsen section) is sampled at `k_samples` points uniformly on
//! `[0, k_max]` (default k_max = 1) plus the `exact_at` points. A tabulated model is fitted on its
//! own knots up to `k_max` (default: the whole table), the k = 0 knot of the table's rule
//! included ([`crate::aero::table`]).
//!
//! ## Lags
//! `auto` (default): n_l lags spaced geometrically between `k_lo = ¼ ω_min b/U_top` and
//! `k_hi = 8 ω_max b/U_top`, around the reduced frequencies the elastic modes sweep through over
//! the model's speed range (U_top its top speed, ω_min and ω_max the lowest and highest wind-off
//! frequencies), clamped to the sampled range; an analytic model is then sampled on
//! `[0, max(1, k_hi)]`; `k_hi` is at most 3 and the range spans at least a factor 20. Flutter sits
//! inside that range, so lags there (and not, say, at the
//! top of a table that runs to k = 10) give the fit its accuracy where it matters: over a
//! Nastran-like table the seed's rule puts the state-space flutter 6–9 % off p-k (docs/rfa.md). `seed`: the seed lecture's `γ_n = 1.7 k_max n²/(n_l + 1)²`
//! (ZAERO's default). Given `gammas` override both.
//!
//! ## Weighting
//! `relative` (default): the residual of sample m is divided by the size of the aerodynamic
//! matrix there, `r(k) = ‖L⁻¹ Q(k) L⁻ᵀ‖_F` (L the Cholesky factor of M), floored at 1e-3 of its
//! largest value. Without it the k² growth of Q at high k swamps the low-k samples where
//! flutter happens. The measure is the Frobenius norm of the mass-normalised Q, which a change of
//! coordinates `q = Φη` leaves unchanged, so the fit — and the state-space eigenvalues — do
//! not depend on the coordinates. `uniform` weighs every sample alike.

use nalgebra::DMatrix;

use crate::aero::validate_lags;
use crate::error::FitError;
use crate::system::AeroelasticSystem;

use crate::rfa::{
    default_lags, fit, fit_minimum_state, Fit, FitSettings, FitSettingsBuilder, FitWarning,
    Realization, Samples, K_DISTINCT_ATOL,
};

/// Most samples a fit may ask for (each is a QP row pair; 1e5 keeps a fit under a second).
pub const MAX_RFA_SAMPLES: usize = 100_000;

/// A fit whose largest element error exceeds this is reported with a warning by every binary
/// (text and JSON). The seed-rule fits of the shipped sections reach 1.9 % with flutter speeds
/// still within 0.2 % of the exact ones; `"bound": 0.05` on the default wing gives 67 % and
/// a flutter speed 4 % high. Above 3 % the state space's results are not to be trusted silently.
pub const FIT_ERROR_WARNING: f64 = 0.03;

/// Most lags accepted.
pub const MAX_LAGS: usize = 64;

/// The auto rule's lowest lag, as a fraction of `ω_min b/U_top`, the lowest reduced frequency
/// an elastic mode reaches in the speed range. Measured over the shipped sections (docs/rfa.md):
/// ¼ gives the lowest worst-case flutter error with 6 lags (3.6e-4 on the speed) and an impulse
/// response that improves with every lag added (½ does not: the low-k tail of C(k) needs a lag
/// below the flutter range).
pub const AUTO_LOW: f64 = 0.25;
/// The auto rule's highest lag, as a multiple of `ω_max b/U_top`: twice the highest mode's
/// reduced frequency at a quarter of the top speed, where the aerodynamic forces (∝ U²) are
/// small enough that higher k matter little.
pub const AUTO_HIGH: f64 = 8.0;
/// The auto rule's highest lag at most: above k ≈ 3 the unsteady forces are the apparent mass
/// of A2, which needs no lag (a structure stiff for its speed range would otherwise get lags
/// at k in the hundreds and none where the circulatory lag of C(k) or Sears' function is).
pub const AUTO_HIGH_CAP: f64 = 3.0;
/// The auto rule spans at least this ratio between its lowest and highest lag.
pub const AUTO_SPAN: f64 = 20.0;

/// Floor of the relative weights' denominator, as a fraction of its largest value: keeps a
/// sample where Q nearly vanishes from dominating the fit (weights stay within 1e3 of each
/// other).
const RELATIVE_WEIGHT_FLOOR: f64 = 1e-3;

/// Which rational form is fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RfaMethod {
    /// Roger's: a lag matrix per lag, n·n_l states.
    #[default]
    Roger,
    /// Karpel's minimum state: n_l states in all ([`crate::rfa::minstate`]).
    MinimumState,
}

impl RfaMethod {
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "roger" => Some(Self::Roger),
            "minimum_state" | "minimum-state" => Some(Self::MinimumState),
            _ => None,
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Self::Roger => "roger",
            Self::MinimumState => "minimum_state",
        }
    }
}

/// How the samples are weighted in the least-squares fit (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Weighting {
    #[default]
    Relative,
    Uniform,
}

impl Weighting {
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "relative" => Some(Self::Relative),
            "uniform" => Some(Self::Uniform),
            _ => None,
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Self::Relative => "relative",
            Self::Uniform => "uniform",
        }
    }
}

/// How the lags are placed when they are not given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LagRule {
    /// Geometric over the modes' reduced frequencies (module doc).
    #[default]
    Auto,
    /// The seed lecture's (and ZAERO's) `γ_n = 1.7 k_max n²/(n_l + 1)²`.
    Seed,
}

impl LagRule {
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "auto" => Some(Self::Auto),
            "seed" => Some(Self::Seed),
            _ => None,
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Seed => "seed",
        }
    }
}

/// How to fit a system's Q(k). Defaults: 4 lags by the auto rule, k_max from it (analytic) or
/// the table's largest k, 40 samples, exact at k = 0, relative weighting, nothing else
/// constrained. The setters validate, so a spec always describes a fit that can be attempted.
#[derive(Debug, Clone, PartialEq)]
pub struct RfaSpec {
    lags: usize,
    gammas: Option<Vec<f64>>,
    lag_rule: LagRule,
    /// The top speed of the model's sweep, for the auto rule (None: 6 b ω_max).
    reference_speed: Option<f64>,
    k_max: Option<f64>,
    k_samples: usize,
    exact_at: Vec<f64>,
    optimize_lags: bool,
    exact_at_zero: bool,
    bound: Option<f64>,
    fixed_a1: Option<DMatrix<f64>>,
    fixed_a2: Option<DMatrix<f64>>,
    weighting: Weighting,
    method: RfaMethod,
    /// Samples of a table's interpolant between consecutive knots (0: the knots only).
    between_knots: usize,
    /// Verify the fit against p-k and refine it where they disagree (module `case`).
    refine: bool,
}

/// The warning for a fit whose largest error is above [`FIT_ERROR_WARNING`]; `checked`: the
/// state space was found to reproduce p-k (with this description), so only responses near the
/// worst k are in doubt.
pub fn fit_error_warning(f: &Fit, checked: Option<&str>) -> FitWarning {
    FitWarning::LargeError {
        max_rel_error: f.report.max_rel_error,
        worst_element: f.report.worst_element,
        worst_k: f.report.worst_k,
        threshold: FIT_ERROR_WARNING,
        reproduces_pk: checked.map(str::to_string),
    }
}

/// Most samples between two knots of a table.
pub const MAX_BETWEEN_KNOTS: usize = 16;

impl Default for RfaSpec {
    fn default() -> Self {
        Self {
            lags: 4,
            gammas: None,
            lag_rule: LagRule::Auto,
            reference_speed: None,
            k_max: None,
            k_samples: 40,
            exact_at: Vec::new(),
            optimize_lags: false,
            exact_at_zero: true,
            bound: None,
            fixed_a1: None,
            fixed_a2: None,
            weighting: Weighting::Relative,
            method: RfaMethod::Roger,
            between_knots: 0,
            refine: true,
        }
    }
}

fn invalid(field: &str, value: String, expected: &str) -> FitError {
    FitError::InvalidSetting {
        field: field.into(),
        value,
        expected: expected.into(),
    }
}

impl RfaSpec {
    /// Number of lags (the length of the given lags, if any).
    pub fn lags(&self) -> usize {
        self.gammas.as_ref().map_or(self.lags, Vec::len)
    }
    /// Explicit lags, if given.
    pub fn gammas(&self) -> Option<&[f64]> {
        self.gammas.as_deref()
    }
    /// The k_max set in the file or by an option (`None`: the default of the system).
    pub fn k_max_setting(&self) -> Option<f64> {
        self.k_max
    }
    pub fn k_samples(&self) -> usize {
        self.k_samples
    }
    pub fn exact_at(&self) -> &[f64] {
        &self.exact_at
    }
    pub fn exact_at_zero(&self) -> bool {
        self.exact_at_zero
    }
    pub fn optimize_lags(&self) -> bool {
        self.optimize_lags
    }
    pub fn bound(&self) -> Option<f64> {
        self.bound
    }
    pub fn fixed_a1(&self) -> Option<&DMatrix<f64>> {
        self.fixed_a1.as_ref()
    }
    pub fn fixed_a2(&self) -> Option<&DMatrix<f64>> {
        self.fixed_a2.as_ref()
    }
    pub fn weighting(&self) -> Weighting {
        self.weighting
    }
    pub fn method(&self) -> RfaMethod {
        self.method
    }
    pub fn set_method(&mut self, method: RfaMethod) {
        self.method = method;
    }
    /// Samples of a table's interpolant between consecutive knots.
    pub fn between_knots(&self) -> usize {
        self.between_knots
    }
    /// Whether the fit is verified against p-k and refined (module `case`).
    pub fn refine(&self) -> bool {
        self.refine
    }
    pub fn set_refine(&mut self, on: bool) {
        self.refine = on;
    }
    /// `n` samples of a table's interpolant between each pair of knots (the interpolation p-k
    /// uses), at most [`MAX_BETWEEN_KNOTS`].
    pub fn set_between_knots(&mut self, n: usize) -> Result<(), FitError> {
        if n > MAX_BETWEEN_KNOTS {
            return Err(invalid(
                "between_knots",
                n.to_string(),
                &format!("at most {MAX_BETWEEN_KNOTS} samples between two knots"),
            ));
        }
        self.between_knots = n;
        Ok(())
    }
    pub fn lag_rule(&self) -> LagRule {
        self.lag_rule
    }

    /// The lag rule for lags that are not given (clears given lags).
    pub fn set_lag_rule(&mut self, rule: LagRule) {
        self.lag_rule = rule;
        self.gammas = None;
    }

    /// The top speed of the speed range the lags are chosen for (auto rule).
    pub fn set_reference_speed(&mut self, speed: f64) -> Result<(), FitError> {
        if !(speed.is_finite() && speed > 0.0) {
            return Err(invalid(
                "reference_speed",
                format!("{speed:?}"),
                "a finite speed > 0",
            ));
        }
        self.reference_speed = Some(speed);
        Ok(())
    }

    /// `(k_lo, k_hi)` of the auto rule on `system`, before clamping to the sampled range: from
    /// the elastic modes the aerodynamics couple (a mode without aerodynamic coupling, however
    /// stiff, does not move the lags).
    pub fn auto_range(&self, system: &AeroelasticSystem) -> (f64, f64) {
        let b = system.semichord();
        let (w_min, w_max) = coupled_frequencies(system);
        let u_top = self.reference_speed.unwrap_or(6.0 * b * w_max);
        let k_hi = (AUTO_HIGH * w_max * b / u_top).min(AUTO_HIGH_CAP);
        let k_lo = (AUTO_LOW * w_min * b / u_top).min(k_hi / AUTO_SPAN);
        (k_lo, k_hi)
    }

    /// The lags this spec gives on `system`, and how they were chosen (for reports).
    pub fn lags_for(&self, system: &AeroelasticSystem) -> (Vec<f64>, String) {
        if let Some(g) = &self.gammas {
            return (g.clone(), "given".into());
        }
        let n = self.lags;
        let k_max = self.k_max(system);
        match self.lag_rule {
            LagRule::Seed => (
                default_lags(n, k_max),
                format!("{n} by the seed rule 1.7 k_max n^2/(n_l + 1)^2, k_max = {k_max}"),
            ),
            LagRule::Auto => {
                let (lo, hi) = self.auto_range(system);
                let hi = hi.min(k_max);
                let lo = lo.min(hi / AUTO_SPAN).max(hi * 1e-3);
                let g: Vec<f64> = match n {
                    0 => Vec::new(),
                    1 => vec![(lo * hi).sqrt()],
                    _ => (0..n)
                        .map(|i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64))
                        .collect(),
                };
                (
                    g,
                    format!(
                        "{n} geometric in [{lo:.4}, {hi:.4}] around the reduced frequencies of the \
                         modes (w_min b/(4 U_top) .. 8 w_max b/U_top, U_top = {:.6})",
                        self.reference_speed
                            .unwrap_or(6.0 * system.semichord() * coupled_frequencies(system).1)
                    ),
                )
            }
        }
    }

    /// `n` lags by the seed's rule (clears given lags).
    pub fn set_lags(&mut self, n: usize) -> Result<(), FitError> {
        if n > MAX_LAGS {
            return Err(invalid(
                "lags",
                n.to_string(),
                &format!("at most {MAX_LAGS} lags"),
            ));
        }
        self.lags = n;
        self.gammas = None;
        Ok(())
    }

    /// Explicit lags (positive, distinct).
    pub fn set_gammas(&mut self, gammas: Vec<f64>) -> Result<(), FitError> {
        validate_lags(&gammas)?;
        if gammas.len() > MAX_LAGS {
            return Err(invalid(
                "gammas",
                gammas.len().to_string(),
                &format!("at most {MAX_LAGS} lags"),
            ));
        }
        self.lags = gammas.len();
        self.gammas = Some(gammas);
        Ok(())
    }

    pub fn set_k_max(&mut self, k_max: f64) -> Result<(), FitError> {
        if !(k_max.is_finite() && k_max > 0.0) {
            return Err(invalid(
                "k_max",
                format!("{k_max:?}"),
                "a finite reduced frequency > 0",
            ));
        }
        self.k_max = Some(k_max);
        Ok(())
    }

    pub fn set_k_samples(&mut self, n: usize) -> Result<(), FitError> {
        if !(2..=MAX_RFA_SAMPLES).contains(&n) {
            return Err(invalid(
                "k_samples",
                n.to_string(),
                &format!("between 2 and {MAX_RFA_SAMPLES} samples"),
            ));
        }
        self.k_samples = n;
        Ok(())
    }

    /// Reduced frequencies matched exactly (each > 0; checked against k_max when fitting).
    pub fn set_exact_at(&mut self, k: Vec<f64>) -> Result<(), FitError> {
        for (i, &x) in k.iter().enumerate() {
            if !(x.is_finite() && x > 0.0) {
                return Err(invalid(
                    &format!("exact_at[{i}]"),
                    format!("{x:?}"),
                    "a reduced frequency > 0 (k = 0 is exact_at_zero)",
                ));
            }
        }
        self.exact_at = k;
        Ok(())
    }

    pub fn set_exact_at_zero(&mut self, on: bool) {
        self.exact_at_zero = on;
    }

    pub fn set_optimize_lags(&mut self, on: bool) {
        self.optimize_lags = on;
    }

    pub fn set_bound(&mut self, bound: f64) -> Result<(), FitError> {
        if !(bound.is_finite() && bound > 0.0) {
            return Err(invalid(
                "bound",
                format!("{bound:?}"),
                "a finite coefficient bound > 0",
            ));
        }
        self.bound = Some(bound);
        Ok(())
    }

    /// Fixes A2 (rows × n of the system; checked when fitting).
    pub fn set_fixed_a1(&mut self, a1: DMatrix<f64>) {
        self.fixed_a1 = Some(a1);
    }
    pub fn set_fixed_a2(&mut self, a2: DMatrix<f64>) {
        self.fixed_a2 = Some(a2);
    }

    pub fn set_weighting(&mut self, w: Weighting) {
        self.weighting = w;
    }

    /// The k_max this spec uses on `system`: the setting, else the largest knot of a table, else
    /// (analytic) `max(1, k_hi)` of the auto rule, or 1 for the seed rule and given lags.
    pub fn k_max(&self, system: &AeroelasticSystem) -> f64 {
        if let Some(k) = self.k_max {
            return k;
        }
        if let Some(k) = system.aero().k_max() {
            return k;
        }
        match (self.lag_rule, &self.gammas) {
            (LagRule::Auto, None) => self.auto_range(system).1.max(1.0),
            _ => 1.0,
        }
    }

    /// The sample grid on `system` (module doc).
    pub fn sample_k(&self, system: &AeroelasticSystem) -> Vec<f64> {
        let k_max = self.k_max(system);
        match system.aero().table_k() {
            Some(knots) => self.table_grid(knots, k_max),
            None => self.uniform_grid(k_max),
        }
    }

    /// A table's knots up to `k_max`, `between_knots` points of its interpolant in each
    /// interval, and the `exact_at` points.
    fn table_grid(&self, knots: &[f64], k_max: f64) -> Vec<f64> {
        let inside: Vec<f64> = knots
            .iter()
            .copied()
            .filter(|&k| k <= k_max * (1.0 + 1e-12))
            .collect();
        let m = self.between_knots;
        let mut k: Vec<f64> = inside.clone();
        for w in inside.windows(2) {
            k.extend((1..=m).map(|j| w[0] + (w[1] - w[0]) * j as f64 / (m + 1) as f64));
        }
        self.with_exact_points(k)
    }

    fn with_exact_points(&self, mut k: Vec<f64>) -> Vec<f64> {
        for &e in &self.exact_at {
            if !k.iter().any(|&x| (x - e).abs() <= K_DISTINCT_ATOL) {
                k.push(e);
            }
        }
        k.sort_by(f64::total_cmp);
        k
    }

    fn uniform_grid(&self, k_max: f64) -> Vec<f64> {
        let n = self.k_samples.max(2);
        self.with_exact_points((0..n).map(|i| k_max * i as f64 / (n - 1) as f64).collect())
    }

    /// The fitter settings on `system` (weights for the given samples), validated by the rules
    /// of the spec's method ([`FitSettingsBuilder::build`], `build_minimum_state`).
    pub fn fit_settings(
        &self,
        system: &AeroelasticSystem,
        k: &[f64],
    ) -> Result<FitSettings, FitError> {
        self.build(self.settings_builder(system, k))
    }

    /// The fitter settings on `system`, to be validated (weights for the samples at `k`).
    fn settings_builder(
        &self,
        system: &AeroelasticSystem,
        k: &[f64],
    ) -> FitSettingsBuilder<'static> {
        FitSettings::builder()
            .gammas(self.lags_for(system).0)
            .k_max(self.k_max(system))
            .exact_at_zero(self.exact_at_zero)
            .exact_at(self.exact_at.clone())
            .fixed_a1(self.fixed_a1.clone())
            .fixed_a2(self.fixed_a2.clone())
            .bound(self.bound)
            .optimize_lags(self.optimize_lags)
            .weights(match self.weighting {
                Weighting::Uniform => None,
                Weighting::Relative => Some(relative_weights(system, k)),
            })
    }

    /// `builder` validated by the rules of the spec's method.
    fn build(&self, builder: FitSettingsBuilder) -> Result<FitSettings, FitError> {
        match self.method {
            RfaMethod::Roger => builder.build(),
            RfaMethod::MinimumState => builder.build_minimum_state(),
        }
    }

    /// Fits the Q(k) of `system` (all rows: generalized forces and load rows), with the fit-error
    /// warning ([`fit_error_warning`]) when its largest error is above [`FIT_ERROR_WARNING`].
    pub fn fit(&self, system: &AeroelasticSystem) -> Result<Fit, FitError> {
        let mut f = self.fit_unwarned(system)?;
        if f.report.max_rel_error > FIT_ERROR_WARNING {
            f.report.warnings.push(fit_error_warning(&f, None));
        }
        Ok(f)
    }

    /// [`Self::fit`] without the fit-error warning: the case words it once it knows whether the
    /// fit reproduces p-k.
    pub(super) fn fit_unwarned(&self, system: &AeroelasticSystem) -> Result<Fit, FitError> {
        let k_max = self.k_max(system);
        for (i, &e) in self.exact_at.iter().enumerate() {
            if e > k_max * (1.0 + 1e-12) {
                return Err(invalid(
                    &format!("exact_at[{i}]"),
                    format!("{e:?}"),
                    &format!("a reduced frequency with 0 < k <= k_max = {k_max}"),
                ));
            }
        }
        let k = self.sample_k(system);
        let samples = Samples::from_fn(k.clone(), |k| system.q_full(k))?;
        let settings = self.build(self.settings_builder(system, &k).samples(&samples))?;
        let mut f = match self.method {
            RfaMethod::Roger => fit(&samples, &settings)?,
            RfaMethod::MinimumState => fit_minimum_state(&samples, &settings)?,
        };
        let (_, choice) = self.lags_for(system);
        f.report.lag_choice = match &f.report.lag_optimization {
            Some(o) if o.improved => format!("{choice}, then optimized"),
            _ => choice,
        };
        Ok(f)
    }

    /// Fits the gust column `Q_G(k)` of `system` with the lags of `motion` (the same states'
    /// time scales), `A1 = A2 = 0` (no gust-rate inputs) and an exact fit at k = 0 (the
    /// quasi-steady lift), uniformly weighted (|Q_G| decays at high k, like Sears' function).
    pub fn fit_gust(
        &self,
        system: &AeroelasticSystem,
        motion: &Realization,
    ) -> Result<Fit, FitError> {
        let rows = system.aero().rows();
        if !system.has_gust() {
            return Err(invalid(
                "gust",
                "a model without a gust column".into(),
                "aerodynamics with a gust column (aero.gust in a modal model)",
            ));
        }
        let k_max = self.k_max(system);
        let k: Vec<f64> = match system.aero().gust_table_k() {
            Some(knots) => knots
                .iter()
                .copied()
                .filter(|&k| k <= k_max * (1.0 + 1e-12))
                .collect(),
            None => self.uniform_grid(k_max),
        };
        let samples = Samples::from_fn(k, |k| {
            system
                .aero()
                .gust_column(k)
                .unwrap_or_else(|| DMatrix::zeros(rows, 1))
        })?;
        let settings = FitSettings::builder()
            .gammas(motion.lags().to_vec())
            .k_max(k_max)
            .exact_at_zero(true)
            .fixed_a1(Some(DMatrix::zeros(rows, 1)))
            .fixed_a2(Some(DMatrix::zeros(rows, 1)))
            .samples(&samples)
            .build()?;
        fit(&samples, &settings)
    }
}

/// The relative weights of the module doc at the sample k.
#[allow(non_snake_case)]
pub fn relative_weights(system: &AeroelasticSystem, k: &[f64]) -> Vec<f64> {
    let Linv = system
        .structure()
        .mass_factor_inverse()
        .map(|v| num_complex::Complex64::new(v, 0.0));
    let size: Vec<f64> = k
        .iter()
        .map(|&k| (&Linv * system.q(k) * Linv.transpose()).norm())
        .collect();
    let top = size.iter().copied().fold(0.0, f64::max);
    let floor = (RELATIVE_WEIGHT_FLOOR * top).max(f64::MIN_POSITIVE);
    size.iter().map(|s| 1.0 / s.max(floor)).collect()
}

/// The lowest and highest wind-off frequencies of the elastic modes with aerodynamic coupling
/// (all elastic modes if none is coupled).
fn coupled_frequencies(system: &AeroelasticSystem) -> (f64, f64) {
    let modes = system.wind_off_modes();
    let inert = system.aero_inert_modes(&crate::stability::pk::inert_probe(system));
    let elastic = |m: &&crate::structure::WindOffMode| !m.rigid && m.frequency > 0.0;
    let coupled: Vec<f64> = modes
        .iter()
        .zip(&inert)
        .filter(|(m, i)| !**i && elastic(m))
        .map(|(m, _)| m.frequency)
        .collect();
    let all: Vec<f64> = modes.iter().filter(elastic).map(|m| m.frequency).collect();
    let pick = if coupled.is_empty() { &all } else { &coupled };
    let w_max = pick
        .iter()
        .copied()
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    let w_min = pick
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
        .min(w_max);
    (w_min, w_max)
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // grids and settings are copies or exact binary fractions: exactness is the rule
mod tests {
    //! The fitting rules of the module doc on small systems whose numbers are known in closed
    //! form: a two-mode modal model `M = I`, `K = diag(ω1², ω2²)` with a tabulated Q, and the
    //! wind-tunnel section for the analytic (Theodorsen) branch.

    use super::*;
    use crate::case::fixtures::section;
    use crate::rfa::Lags;

    /// The rules are exact arithmetic on the wind-off frequencies, which come from an
    /// eigensolution of `K` against `M`: a 2 × 2 solve whose round-off is a few machine
    /// epsilons (2.2e-16; not measured separately: every test here passes at 1e-12, and a
    /// changed rule moves the numbers by 1e-3 or more), so 1e-12 lets round-off through and
    /// no change of rule.
    const RULE_RTOL: f64 = 1e-12;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= RULE_RTOL * a.abs().max(b.abs())
    }

    fn all_close(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| close(*x, *y) || (x - y).abs() < 1e-300)
    }

    /// A two-mode modal model, semichord 0.5, linear interpolation, Q tabulated at
    /// k = 0, 0.5, 1, 2 as `diag(q1(k), q2(k))` (real).
    fn modal(mass: [f64; 2], stiffness: [f64; 2], q1: [f64; 4], q2: [f64; 4]) -> crate::Model {
        let diag = |a: f64, b: f64| format!("[[{a:?}, 0.0], [0.0, {b:?}]]");
        let real: Vec<String> = (0..4).map(|i| diag(q1[i], q2[i])).collect();
        let imag: Vec<String> = (0..4).map(|_| diag(0.0, 0.0)).collect();
        let json = format!(
            r#"{{"name": "m", "modal": {{"mass": [{:?}, {:?}], "stiffness": [{:?}, {:?}]}},
            "air": {{"density": 1.0}}, "aero": {{"semichord": 0.5, "interpolation": "linear",
            "table": {{"k": [0.0, 0.5, 1.0, 2.0], "real": [{}], "imag": [{}]}}}}}}"#,
            mass[0],
            mass[1],
            stiffness[0],
            stiffness[1],
            real.join(", "),
            imag.join(", ")
        );
        crate::Model::from_json_str(&json, "m.json").unwrap()
    }

    /// ω = 10 and 20 rad/s, both modes loaded by the air.
    fn two_modes() -> crate::Model {
        modal(
            [1.0, 1.0],
            [100.0, 400.0],
            [-1.0, -1.5, -2.0, -3.0],
            [-1.0, -2.0, -3.0, -4.0],
        )
    }

    fn with_speed(u_top: f64) -> RfaSpec {
        let mut s = RfaSpec::default();
        s.set_reference_speed(u_top).unwrap();
        s
    }

    /// k_hi = 8 ω_max b/U_top, k_lo = ω_min b/(4 U_top): with b = 0.5, ω = 10 and 20,
    /// U_top = 50: (0.025, 1.6).
    #[test]
    fn auto_range_spans_the_modes_reduced_frequencies() {
        let m = two_modes();
        let (lo, hi) = with_speed(50.0).auto_range(m.system());
        assert!(close(lo, 0.025) && close(hi, 1.6), "{lo} {hi}");
        // No reference speed: U_top = 6 b ω_max = 60.
        let (lo, hi) = RfaSpec::default().auto_range(m.system());
        assert!(
            close(lo, 0.25 * 10.0 * 0.5 / 60.0) && close(hi, 8.0 / 6.0),
            "{lo} {hi}"
        );
    }

    /// At a low top speed k_hi is capped at 3 and the span of 20 then sets k_lo (3/20).
    #[test]
    fn auto_range_caps_at_three_and_spans_twenty() {
        let (lo, hi) = with_speed(1.0).auto_range(two_modes().system());
        assert!(
            close(hi, AUTO_HIGH_CAP) && close(lo, AUTO_HIGH_CAP / AUTO_SPAN),
            "{lo} {hi}"
        );
    }

    /// A mode the air does not load does not move the lags however stiff it is; with no mode
    /// loaded, every elastic mode counts.
    #[test]
    fn auto_range_ignores_modes_without_aerodynamic_coupling() {
        let zero = [0.0; 4];
        let inert = modal([1.0, 1.0], [100.0, 1e6], [-1.0, -1.5, -2.0, -3.0], zero);
        let (lo, hi) = with_speed(50.0).auto_range(inert.system());
        assert!(close(lo, 0.025) && close(hi, 0.8), "{lo} {hi}");
        let none = modal([1.0, 1.0], [100.0, 400.0], zero, zero);
        let (lo, hi) = with_speed(50.0).auto_range(none.system());
        assert!(close(lo, 0.025) && close(hi, 1.6), "{lo} {hi}");
    }

    /// Auto lags are geometric from k_lo to k_hi: 0.025 · 4^i for 4 lags (ratio 64).
    #[test]
    fn auto_lags_are_geometric_between_the_ends() {
        let m = two_modes();
        let mut s = with_speed(50.0);
        let (g, how) = s.lags_for(m.system());
        assert!(all_close(&g, &[0.025, 0.1, 0.4, 1.6]), "{g:?}");
        assert!(how.starts_with("4 geometric in [0.0250, 1.6000]"), "{how}");
        s.set_lags(1).unwrap();
        let (g, _) = s.lags_for(m.system());
        assert!(all_close(&g, &[(0.025_f64 * 1.6).sqrt()]), "{g:?}");
        s.set_lags(0).unwrap();
        assert!(s.lags_for(m.system()).0.is_empty());
    }

    /// The auto lags are clamped to the sampled range: k_hi to the table's k_max (2), k_lo to
    /// k_hi/20 and to at least k_hi/1000.
    #[test]
    fn auto_lags_are_clamped_to_the_sampled_range() {
        let mut s = with_speed(1.0);
        s.set_lags(2).unwrap();
        let (g, _) = s.lags_for(two_modes().system());
        assert!(all_close(&g, &[0.1, 2.0]), "{g:?}");
        // ω_min/ω_max = 0.025: k_lo = 1.25e-3 would be below k_hi/1000 = 1.6e-3.
        let wide = modal(
            [1.0, 1.0],
            [0.25, 400.0],
            [-1.0, -1.5, -2.0, -3.0],
            [-1.0; 4],
        );
        let mut s = with_speed(50.0);
        s.set_lags(2).unwrap();
        let (g, _) = s.lags_for(wide.system());
        assert!(all_close(&g, &[1.6e-3, 1.6]), "{g:?}");
    }

    /// The seed rule γ_n = 1.7 k_max n²/(n_l + 1)² on the table's k_max = 2, and given lags
    /// as given; a lag rule clears given lags but keeps their number.
    #[test]
    fn seed_and_given_lags() {
        let m = two_modes();
        let mut s = RfaSpec::default();
        s.set_lags(3).unwrap();
        s.set_lag_rule(LagRule::Seed);
        let (g, how) = s.lags_for(m.system());
        assert!(all_close(&g, &[0.2125, 0.85, 1.9125]), "{g:?}");
        assert!(
            how.contains("seed rule") && how.contains("k_max = 2"),
            "{how}"
        );
        s.set_gammas(vec![0.3, 0.7]).unwrap();
        assert_eq!(
            s.lags_for(m.system()),
            (vec![0.3, 0.7], "given".to_string())
        );
        s.set_lag_rule(LagRule::Seed);
        let (g, _) = s.lags_for(m.system());
        assert!(
            all_close(&g, &[1.7 * 2.0 / 9.0, 1.7 * 2.0 * 4.0 / 9.0]),
            "{g:?}"
        );
    }

    /// k_max: the setting, else a table's largest knot, else (analytic) max(1, k_hi) of the
    /// auto rule, or 1 for the seed rule and given lags.
    #[test]
    fn k_max_rule() {
        let table = two_modes();
        let mut s = with_speed(1.0);
        assert_eq!(s.k_max(table.system()), 2.0);
        s.set_k_max(0.5).unwrap();
        assert_eq!(s.k_max(table.system()), 0.5);
        let sec = section();
        // A low top speed: k_hi capped at 3. A very high one: k_hi far below 1.
        assert!(close(with_speed(1e-3).k_max(sec.system()), 3.0));
        assert_eq!(with_speed(1e6).k_max(sec.system()), 1.0);
        let mut seed = with_speed(1e-3);
        seed.set_lag_rule(LagRule::Seed);
        assert_eq!(seed.k_max(sec.system()), 1.0);
        let mut given = with_speed(1e-3);
        given.set_gammas(vec![0.2]).unwrap();
        assert_eq!(given.k_max(sec.system()), 1.0);
    }

    /// An analytic model: `k_samples` points uniformly on [0, k_max], the `exact_at` points
    /// added once (a point already on the grid is not repeated), sorted.
    #[test]
    fn analytic_samples_are_uniform_plus_exact_points() {
        let sec = section();
        let mut s = RfaSpec::default();
        s.set_k_max(2.0).unwrap();
        s.set_k_samples(5).unwrap();
        assert_eq!(s.sample_k(sec.system()), vec![0.0, 0.5, 1.0, 1.5, 2.0]);
        s.set_exact_at(vec![1.0, 0.3]).unwrap();
        assert_eq!(s.sample_k(sec.system()), vec![0.0, 0.3, 0.5, 1.0, 1.5, 2.0]);
        s.set_k_samples(2).unwrap();
        s.set_exact_at(vec![]).unwrap();
        assert_eq!(s.sample_k(sec.system()), vec![0.0, 2.0]);
    }

    /// A table: its knots up to k_max (a knot within 1e-12 of k_max relative counts as
    /// inside), `between_knots` points in each interval, and the `exact_at` points.
    #[test]
    fn table_samples_are_its_knots_up_to_k_max() {
        let m = two_modes();
        let mut s = RfaSpec::default();
        assert_eq!(s.sample_k(m.system()), vec![0.0, 0.5, 1.0, 2.0]);
        s.set_k_max(1.0 - 1e-13).unwrap();
        assert_eq!(s.sample_k(m.system()), vec![0.0, 0.5, 1.0]);
        s.set_k_max(0.999).unwrap();
        assert_eq!(s.sample_k(m.system()), vec![0.0, 0.5]);
        s.set_k_max(1.0).unwrap();
        s.set_between_knots(1).unwrap();
        assert_eq!(s.sample_k(m.system()), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        s.set_exact_at(vec![0.6]).unwrap();
        assert_eq!(s.sample_k(m.system()), vec![0.0, 0.25, 0.5, 0.6, 0.75, 1.0]);
    }

    /// Relative weights are 1/‖L⁻¹ Q L⁻ᵀ‖_F floored at 1e-3 of the largest: with M = I and
    /// Q = diag(c, c), 1/(c√2); the k = 0 sample (c = 1e-5) sits on the floor.
    #[test]
    fn relative_weights_follow_the_size_of_q() {
        let c = [1e-5, 1.0, 2.0, 4.0];
        let m = modal([1.0, 1.0], [100.0, 400.0], c, c);
        let k = [0.0, 0.5, 1.0, 2.0];
        let w = relative_weights(m.system(), &k);
        let top = 4.0 * 2f64.sqrt();
        let expected = [
            1.0 / (RELATIVE_WEIGHT_FLOOR * top),
            1.0 / 2f64.sqrt(),
            1.0 / (2.0 * 2f64.sqrt()),
            1.0 / top,
        ];
        assert!(all_close(&w, &expected), "{w:?}");
    }

    /// The weights do not depend on the coordinates: M = diag(4, 1) with Q = diag(4c, c) is
    /// M = I with Q = diag(c, c) in the coordinates (2 q1, q2).
    #[test]
    fn relative_weights_are_mass_normalised() {
        let c = [0.5, 1.0, 2.0, 4.0];
        let k = [0.0, 0.5, 1.0, 2.0];
        let unit = modal([1.0, 1.0], [100.0, 400.0], c, c);
        let scaled = modal([4.0, 1.0], [400.0, 400.0], c.map(|x| 4.0 * x), c);
        let (a, b) = (
            relative_weights(unit.system(), &k),
            relative_weights(scaled.system(), &k),
        );
        assert!(all_close(&a, &b), "{a:?} {b:?}");
    }

    /// The fitter's settings: the spec's lags and k_max, relative weights per sample or none
    /// (uniform).
    #[test]
    fn fit_settings_carry_the_rules() {
        let m = two_modes();
        let mut s = with_speed(50.0);
        let k = s.sample_k(m.system());
        let f = s.fit_settings(m.system(), &k).unwrap();
        assert!(matches!(&f.lags, Lags::Given(g) if all_close(g, &[0.025, 0.1, 0.4, 1.6])));
        assert_eq!(f.k_max, 2.0);
        assert_eq!(f.weights.map(|w| w.len()), Some(4));
        s.set_weighting(Weighting::Uniform);
        assert!(s.fit_settings(m.system(), &k).unwrap().weights.is_none());
    }

    /// An exact point above k_max is refused when fitting, by name.
    #[test]
    fn exact_points_above_k_max_are_refused() {
        let m = two_modes();
        let mut s = RfaSpec::default();
        s.set_exact_at(vec![1.0, 2.5]).unwrap();
        match s.fit(m.system()) {
            Err(FitError::InvalidSetting {
                field,
                value,
                expected,
            }) => {
                assert_eq!(field, "exact_at[1]");
                assert_eq!(value, "2.5");
                assert_eq!(expected, "a reduced frequency with 0 < k <= k_max = 2");
            }
            other => panic!("{other:?}"),
        }
    }

    fn refused(r: Result<(), FitError>, want: &str) {
        match r {
            Err(FitError::InvalidSetting { field, .. }) => assert_eq!(field, want),
            other => panic!("expected a refusal of {want}, got {other:?}"),
        }
    }

    /// The setters' boundaries: the last valid value passes, the first invalid one is refused
    /// by name.
    #[test]
    fn setters_refuse_at_their_boundaries() {
        let mut s = RfaSpec::default();
        assert!(s.set_lags(MAX_LAGS).is_ok());
        refused(s.set_lags(MAX_LAGS + 1), "lags");
        assert!(s.set_k_samples(2).is_ok() && s.set_k_samples(MAX_RFA_SAMPLES).is_ok());
        refused(s.set_k_samples(1), "k_samples");
        refused(s.set_k_samples(MAX_RFA_SAMPLES + 1), "k_samples");
        assert!(s.set_between_knots(MAX_BETWEEN_KNOTS).is_ok());
        refused(s.set_between_knots(MAX_BETWEEN_KNOTS + 1), "between_knots");
        assert!(s.set_k_max(f64::MIN_POSITIVE).is_ok());
        refused(s.set_k_max(0.0), "k_max");
        refused(s.set_k_max(f64::NAN), "k_max");
        refused(s.set_k_max(f64::INFINITY), "k_max");
        refused(s.set_bound(0.0), "bound");
        refused(s.set_reference_speed(0.0), "reference_speed");
        refused(s.set_exact_at(vec![0.5, 0.0]), "exact_at[1]");
        refused(s.set_gammas(vec![0.1, 0.0]), "gammas[1]");
        let many: Vec<f64> = (1..=MAX_LAGS + 1).map(|i| i as f64).collect();
        refused(s.set_gammas(many), "gammas");
        assert!(s
            .set_gammas((1..=MAX_LAGS).map(|i| i as f64).collect())
            .is_ok());
    }
}
