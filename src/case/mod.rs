//! A case: an aeroelastic system, how to fit its Q(k) and the speeds it is flown at — what every
//! time-domain analysis takes — and the one path from it to a linear model at a speed.
//!
//! [`Case::fit`] fits Q(k) with the case's [`RfaSpec`], then **verifies** the fit against p-k
//! on the same (unfitted, interpolated) Q(k) and, where they disagree, **refines** it:
//!
//! 1. p-k is swept over the case's speeds (g = 0: structural damping does not enter the fit).
//!    Each p-k flutter crossing is the reference: on the neutral boundary p-k is exact for the
//!    unfitted aerodynamics.
//! 2. For each crossing, the state-space root of the same mode is continued from the p-k root
//!    ([`continue_root`]) and its own crossing found by the secant method in U: its speed and
//!    frequency must be within [`SPEED_RTOL`] and [`FREQUENCY_RTOL`] of p-k's. Along the sweep,
//!    every lightly damped mode (`|ζ| <` [`LIGHT_DAMPING`]) is compared as well
//!    ([`DAMPING_ATOL`]) against p-k's first-order form ([`PkForm::FirstOrder`], exact to O(ζ²)
//!    off the neutral boundary, where p-k's own form is not), at every verification speed (at
//!    most [`DAMPING_CHECKS`] roots; [`VERIFY_ROOTS`] of them, more than p-k's own
//!    [`VERIFY_SPEEDS`], each first-order root started from p-k's interpolated in U).
//! 3. If anything disagrees, refined fits are tried in order (each from the one before): exact
//!    at the p-k flutter reduced frequencies (the table's own interpolant there), a k range
//!    from the flutter reduced frequencies ([`K_RANGE_FACTOR`]) instead of the table's last
//!    knot, samples of the interpolant between knots, 6 then 8 lags (minimum state: 1.5 and 2
//!    times its roots), and last, from the file's settings, Roger's lags an octave apart over
//!    the whole table (exact at the flutter k). The first that agrees is used; if none does,
//!    the one whose crossings agree with the smallest damping error (else the smallest error
//!    of all, each in units of its tolerance) is used and the [`Trust`] says so with the
//!    numbers.
//!
//! Everything tried is in the [`Trust`] record that the binaries print and write to JSON. A
//! fit with `rfa.refine = false` is verified but never changed.
//!
//! [`LinearModel::state_space`] assembles the state space at a speed with the one damping
//! policy of the time domain: hysteretic damping g as an equivalent viscous damping of each
//! wind-off mode at its own frequency ([`Hysteretic::Modal`], Nastran's KDAMP = 1), so that
//! what is simulated, swept and exported is the same matrix.

use std::sync::OnceLock;

use num_complex::Complex64;
use serde::Serialize;

use crate::error::{FitError, StabilityError, StateSpaceError};
pub mod spec;

use crate::rfa::{Fit, Realization};
use crate::stability::continuation::{continue_root, continue_roots, TParts};
use crate::stability::damping_ratio;
use crate::stability::pk::{pk_sweep, PkForm, PkProblem, PkSweep};
use crate::stability::sweep::{modes_at, CriticalMode};
use crate::statespace::{Hysteretic, StateSpace};
use crate::system::AeroelasticSystem;
use spec::{fit_error_warning, RfaSpec, FIT_ERROR_WARNING};

/// Largest relative difference of a state-space flutter speed from p-k's accepted (issue 27:
/// 0.5 %).
pub const SPEED_RTOL: f64 = 0.005;
/// Largest relative difference of a flutter frequency from p-k's accepted.
pub const FREQUENCY_RTOL: f64 = 0.005;
/// Modes compared along the sweep: those with `|ζ|` below this (issue 27: 0.05), by p-k's
/// first-order form ([`PkForm::FirstOrder`]). p-k's own form evaluates Q at s = ik instead of
/// s = pb/U, an error of about a fifth of ζ (0.007 at ζ = 0.044 on `hodges_pierce`), so it is
/// not the reference off the neutral boundary; the first-order form continues Q to s = pb/U and
/// is exact to O(ζ²) (tests/pk_forms.rs: 6e-5 for |ζ| < 0.2 with Jones' exact aerodynamics).
pub const LIGHT_DAMPING: f64 = 0.05;
/// Largest damping-ratio difference accepted for a lightly damped mode along the sweep.
pub const DAMPING_ATOL: f64 = 0.002;
/// A refined k range runs to this multiple of the largest p-k flutter reduced frequency.
pub const K_RANGE_FACTOR: f64 = 10.0;
/// The p-k sweep of the verification runs over at most this many of the case's speeds (evenly
/// picked, the first and last kept): its crossings are refined to 1e-12 whatever the step, and
/// its roots, interpolated in U, start the first-order roots of the damping check; more would
/// only cost (on the default wing a p-k sweep over all 117 speeds took a quarter of `simulate
/// --speed 25`).
pub const VERIFY_SPEEDS: usize = 40;
/// The damping is compared at more speeds than the p-k sweep's where the modes × speeds stay
/// below this: a damping difference can peak between two verification speeds (`hodges_pierce_jones`: 0.0029 at U = 2.10, between checked 2.05 and
/// 2.15 when its 60 speeds were subsampled to 40). 400 keeps every speed of a section's
/// sweep (up to 200) and gives Goland with 8 modes 50.
pub const VERIFY_ROOTS: usize = 400;

/// At most `n` of `speeds`, evenly picked, the first and the last kept.
fn subsample(speeds: &[f64], n: usize) -> Vec<f64> {
    if speeds.len() <= n || n < 2 {
        return speeds.to_vec();
    }
    let last = speeds.len() - 1;
    // Distinct indices: `speeds` has more than n entries.
    (0..n).map(|i| speeds[i * last / (n - 1)]).collect()
}

/// The last refinement's lags run to this multiple of the fitted range's top: a lag above the
/// last sample shapes the fit there. On `dlm_free_wing` (a table to k = 10, speeds from 10 m/s
/// where bending2 is at k = 8.6) 11 lags from 0.022 to 22.9 bring the worst damping from 0.016
/// (8 lags, k_max 2.47) to 0.0010 off first-order p-k; the fit error from 0.7 % to 0.4 %.
pub const OCTAVE_TOP: f64 = 1.6;
/// Most lags of the last refinement (n states each).
pub const OCTAVE_LAGS_MAX: usize = 16;

/// [`Trust::status`] of a linear model that reproduces p-k.
pub const AGREES: &str = "agrees";
/// Roots compared along the sweep at most: every verification speed while the speeds × modes
/// stay below this, fewer speeds (evenly spread, the last kept) above it. 12 speeds instead of
/// all 40 missed `hodges_pierce_jones`'s largest difference (0.0029 at U = 2.1 between two
/// checked speeds); with [`VERIFY_ROOTS`] as large, every verification speed of a model is
/// compared unless it has more than 10 modes (the 50-mode wing: every 5th of 40).
pub const DAMPING_CHECKS: usize = 400;
/// Secant iterations for a state-space crossing, and its tolerance on U (relative).
const SECANT_ITERATIONS: usize = 40;
const SECANT_RTOL: f64 = 1e-10;

/// A system with its fit settings and the speeds it is analysed over.
#[derive(Debug, Clone)]
pub struct Case<'a> {
    system: &'a AeroelasticSystem,
    spec: RfaSpec,
    speeds: Vec<f64>,
}

/// The state-space crossing of one p-k flutter crossing.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CrossingCheck {
    pub mode: String,
    pub pk_speed: f64,
    pub pk_frequency: f64,
    /// `None` when the state-space root could not be followed to a crossing.
    pub statespace_speed: Option<f64>,
    pub statespace_frequency: Option<f64>,
}

impl CrossingCheck {
    /// Relative speed and frequency differences (infinite when not found).
    pub fn errors(&self) -> (f64, f64) {
        match (self.statespace_speed, self.statespace_frequency) {
            (Some(u), Some(w)) => (
                (u - self.pk_speed).abs() / self.pk_speed,
                (w - self.pk_frequency).abs() / self.pk_frequency.max(f64::MIN_POSITIVE),
            ),
            _ => (f64::INFINITY, f64::INFINITY),
        }
    }
    fn agrees(&self) -> bool {
        let (du, dw) = self.errors();
        du <= SPEED_RTOL && dw <= FREQUENCY_RTOL
    }
}

/// One fit tried, and how it compared with p-k.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Attempt {
    /// What was changed from the previous attempt.
    pub step: String,
    /// The fit's largest relative error (its own measure, on its samples).
    pub max_rel_error: f64,
    pub crossings: Vec<CrossingCheck>,
    /// Largest |Δζ| of a lightly damped mode along the sweep (against p-k's first-order
    /// form), with its mode and speed.
    pub worst_damping: Option<(String, f64, f64)>,
    /// Lightly damped p-k roots that no state-space root could be followed to (mode and
    /// speed): each makes the attempt disagree.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub damping_unfollowed: Vec<String>,
    /// Largest relative speed and frequency differences over the crossings.
    pub speed_error: f64,
    pub frequency_error: f64,
    pub agrees: bool,
    /// Why the fit could not be made (the step is then skipped).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failed: Option<String>,
}

/// Whether the linear model reproduces p-k, and what was done to make it so.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trust {
    /// `agrees`, `disagrees` or `not checked: …`.
    pub status: String,
    /// Every fit tried, the first the file's settings.
    pub attempts: Vec<Attempt>,
    /// The index of the attempt used.
    pub chosen: usize,
    pub warnings: Vec<String>,
    /// Lightly damped p-k roots whose first-order root was not found, so not compared.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub damping_unchecked: Vec<String>,
    /// The lowest and highest speed of the case (what the check covers).
    pub speeds: [f64; 2],
}

impl Trust {
    /// A warning for an analysis at `speed` outside the speeds the check covered (`None`
    /// inside): there the fit's flutter and damping were not compared with p-k.
    pub fn outside(&self, speed: f64) -> Option<String> {
        let [lo, hi] = self.speeds;
        // Relative slack for a speed given in other units and converted back.
        const SLACK: f64 = 1e-9;
        let inside = speed >= lo * (1.0 - SLACK) && speed <= hi * (1.0 + SLACK);
        (!inside && self.status == AGREES).then(|| {
            format!(
                "speed {speed} is outside the speeds the fit was checked against p-k over \
                 ({lo} to {hi}, the model's `speeds`): widen them to cover it"
            )
        })
    }

    /// One line for the text reports.
    pub fn summary(&self) -> String {
        let Some(a) = self.attempts.get(self.chosen) else {
            return format!("p-k check: {}", self.status);
        };
        let steps: Vec<&str> = self.attempts[1..=self.chosen]
            .iter()
            .map(|a| a.step.as_str())
            .collect();
        format!(
            "p-k check: {} (flutter speed within {:.3} %, frequency within {:.3} % of p-k at {} \
             crossing(s){}){}",
            self.status,
            100.0 * a.speed_error,
            100.0 * a.frequency_error,
            a.crossings.len(),
            a.worst_damping
                .as_ref()
                .map(|(m, u, d)| format!(", damping within {d:.4} (`{m}` at U = {u:.4})"))
                .unwrap_or_default(),
            if steps.is_empty() {
                String::new()
            } else {
                format!("; refined: {}", steps.join(", "))
            }
        )
    }
}

/// The fits a case uses, with their trust record.
#[derive(Debug, Clone)]
pub struct LinearModel {
    pub fit: Fit,
    /// The gust column's fit, when asked for.
    pub gust_fit: Option<Fit>,
    /// The spec of the fit used (the case's, or its refinement).
    pub spec: RfaSpec,
    pub trust: Trust,
    /// The last [`Self::modes_at`]: its speed (bits), the realization it was computed for
    /// and the modes.
    modes: OnceLock<(u64, Realization, Vec<CriticalMode>)>,
}

impl LinearModel {
    /// The structural modes at `speed` with this model's realization on `system` (the system it
    /// was fitted for): [`crate::stability::sweep::modes_at`], a
    /// [`MODES_LADDER`](crate::stability::sweep::MODES_LADDER)-speed
    /// state-space sweep, kept for the first speed asked and returned again for it while the
    /// realization is the same (`simulate` wants them for its default timing and again in the
    /// job; on a 300-state wing the ladder is most of the run's set-up).
    pub fn modes_at(
        &self,
        system: &AeroelasticSystem,
        speed: f64,
    ) -> Result<Vec<CriticalMode>, StabilityError> {
        if let Some((bits, realization, modes)) = self.modes.get() {
            if *bits == speed.to_bits() && *realization == self.fit.realization {
                return Ok(modes.clone());
            }
        }
        let modes = modes_at(system, &self.fit.realization, speed)?;
        // Kept only the first time (a second speed is computed afresh each time it is asked).
        let _ = self
            .modes
            .set((speed.to_bits(), self.fit.realization.clone(), modes.clone()));
        Ok(modes)
    }

    /// The time-domain damping policy (module doc).
    pub fn hysteretic(system: &AeroelasticSystem) -> Hysteretic {
        if system.structure().has_hysteretic_damping() {
            Hysteretic::Modal
        } else {
            Hysteretic::Omit
        }
    }

    /// The state space at `speed` (with the gust states when the gust was fitted).
    pub fn state_space(
        &self,
        system: &AeroelasticSystem,
        speed: f64,
    ) -> Result<StateSpace, StateSpaceError> {
        StateSpace::assemble(
            system,
            &self.fit.realization,
            self.gust_fit.as_ref().map(|g| &g.realization),
            speed,
            Self::hysteretic(system),
        )
    }
}

/// Why a case could not make its linear model.
#[derive(Debug, thiserror::Error)]
pub enum CaseError {
    #[error(transparent)]
    Fit(#[from] FitError),
    #[error(transparent)]
    Stability(#[from] StabilityError),
    #[error("`speeds` is empty: expected at least one airspeed > 0 to verify the fit over")]
    NoSpeeds,
}

impl<'a> Case<'a> {
    pub fn new(
        system: &'a AeroelasticSystem,
        spec: RfaSpec,
        speeds: Vec<f64>,
    ) -> Result<Self, CaseError> {
        if speeds.is_empty() {
            return Err(CaseError::NoSpeeds);
        }
        Ok(Self {
            system,
            spec,
            speeds,
        })
    }

    pub fn system(&self) -> &AeroelasticSystem {
        self.system
    }
    pub fn spec(&self) -> &RfaSpec {
        &self.spec
    }
    pub fn speeds(&self) -> &[f64] {
        &self.speeds
    }

    /// The verified (and where needed refined) fit of the motion columns, and of the gust
    /// column with the same lags when `gust` (module doc).
    pub fn fit(&self, gust: bool) -> Result<LinearModel, CaseError> {
        let (fit, spec, mut trust) = self.verified_fit()?;
        let lo = self.speeds.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = self
            .speeds
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        trust.speeds = [lo, hi];
        let gust_fit = if gust {
            Some(spec.fit_gust(self.system, &fit.realization)?)
        } else {
            None
        };
        Ok(LinearModel {
            fit,
            gust_fit,
            spec,
            trust,
            modes: OnceLock::new(),
        })
    }

    fn verified_fit(&self) -> Result<(Fit, RfaSpec, Trust), CaseError> {
        let bare = self.system.without_hysteretic_damping();
        let n = self.system.structure().mass().nrows().max(1);
        let checked = subsample(&self.speeds, VERIFY_SPEEDS.max(VERIFY_ROOTS / n));
        // The first fit and the p-k sweep are independent: side by side on two threads (each
        // computed alone, so the results are those of one thread; the fit's error is reported
        // first, as when it ran first).
        let (first, pk) = crate::parallel::join(
            || self.spec.fit_unwarned(self.system),
            || pk_sweep(&bare, &subsample(&self.speeds, VERIFY_SPEEDS)),
        );
        let first = first?;
        let pk = match pk {
            Ok(pk) => pk,
            Err(e) => {
                let trust = not_checked(format!("p-k over the case's speeds failed: {e}"));
                return Ok((with_fit_warning(first, &trust), self.spec.clone(), trust));
            }
        };
        let reference = Reference::new(&bare, &pk, &checked)?;
        let mut attempts = vec![reference.attempt("the file's settings", &first)];
        // The fit of each attempt, `None` for one that could not be made.
        let mut fits = vec![Some((first, self.spec.clone()))];
        if !attempts[0].agrees && self.spec.refine() {
            let mut spec = self.spec.clone();
            for (step, next) in refinements(&spec, self.system, &pk) {
                spec = match next {
                    Ok(s) => s,
                    Err(e) => {
                        attempts.push(failed(step, e));
                        fits.push(None);
                        continue;
                    }
                };
                match spec.fit_unwarned(self.system) {
                    Ok(f) => {
                        attempts.push(reference.attempt(&step, &f));
                        fits.push(Some((f, spec.clone())));
                    }
                    Err(e) => {
                        attempts.push(failed(step, e));
                        fits.push(None);
                    }
                }
                if attempts.last().is_some_and(|a| a.agrees) {
                    break;
                }
            }
        }
        let trust = judge(attempts, self.spec.refine(), reference.unchecked);
        // The chosen attempt produced a fit (`judge` picks among those; the first always does).
        let Some((fit, spec)) = fits.swap_remove(trust.chosen) else {
            unreachable!("judge chooses an attempt that produced a fit")
        };
        Ok((with_fit_warning(fit, &trust), spec, trust))
    }
}

/// `fit` with its fit-error warning when its largest error is above [`FIT_ERROR_WARNING`],
/// worded by what the verification found: a fit that reproduces p-k is wrong elsewhere only.
fn with_fit_warning(mut fit: Fit, trust: &Trust) -> Fit {
    if fit.report.max_rel_error > FIT_ERROR_WARNING {
        let how = "flutter and the lightly damped modes; the fit's error lies elsewhere";
        let checked = (trust.status == AGREES).then_some(how);
        let warning = fit_error_warning(&fit, checked);
        fit.report.warnings.push(warning);
    }
    fit
}

fn not_checked(reason: String) -> Trust {
    Trust {
        status: format!("not checked: {reason}"),
        attempts: Vec::new(),
        chosen: 0,
        warnings: vec![format!(
            "the state space was not checked against p-k ({reason}): its flutter speeds may be \
             off by as much as the fit's error"
        )],
        damping_unchecked: Vec::new(),
        speeds: [f64::NAN; 2],
    }
}

fn failed(step: String, e: FitError) -> Attempt {
    Attempt {
        step,
        max_rel_error: f64::NAN,
        crossings: Vec::new(),
        worst_damping: None,
        damping_unfollowed: Vec::new(),
        speed_error: f64::INFINITY,
        frequency_error: f64::INFINITY,
        agrees: false,
        failed: Some(e.to_string()),
    }
}

/// The record, choosing the attempt used: the first that agrees, else the one with the
/// smallest error (among those that produced a fit), the file's when refinement is off.
fn judge(attempts: Vec<Attempt>, refine: bool, damping_unchecked: Vec<String>) -> Trust {
    let chosen = if refine { choose(&attempts) } else { 0 };
    let a = &attempts[chosen];
    let mut warnings = Vec::new();
    let status = if a.agrees {
        AGREES.to_string()
    } else {
        warnings.push(disagreement(a, attempts.len(), refine));
        "disagrees".to_string()
    };
    if let [one, rest @ ..] = damping_unchecked.as_slice() {
        warnings.push(format!(
            "the damping of {} lightly damped p-k root(s) was not compared: p-k's first-order \
             form did not converge there (first: {one})",
            rest.len() + 1
        ));
    }
    Trust {
        status,
        attempts,
        chosen,
        warnings,
        damping_unchecked,
        speeds: [f64::NAN; 2],
    }
}

/// The attempt [`judge`] uses when refining: the first that agrees, else (the flutter points
/// first) the smallest damping error among attempts whose crossings agree, else the smallest
/// error in all, among those that produced a fit.
fn choose(attempts: &[Attempt]) -> usize {
    let made = |a: &Attempt| a.failed.is_none();
    // Each difference in units of its tolerance; a root not followed counts as infinite.
    let error = |a: &Attempt| {
        let damping = match (&a.worst_damping, a.damping_unfollowed.is_empty()) {
            (_, false) => f64::INFINITY,
            (Some(w), true) => w.2 / DAMPING_ATOL,
            (None, true) => 0.0,
        };
        (a.speed_error / SPEED_RTOL)
            .max(a.frequency_error / FREQUENCY_RTOL)
            .max(damping)
    };
    let crossings_agree =
        |a: &Attempt| made(a) && a.speed_error <= SPEED_RTOL && a.frequency_error <= FREQUENCY_RTOL;
    let first_agreeing = attempts.iter().position(|a| made(a) && a.agrees);
    first_agreeing
        .or_else(|| {
            (0..attempts.len())
                .filter(|&i| crossings_agree(&attempts[i]))
                .min_by(|&i, &j| error(&attempts[i]).total_cmp(&error(&attempts[j])))
        })
        .or_else(|| {
            (0..attempts.len())
                .filter(|&i| made(&attempts[i]))
                .min_by(|&i, &j| error(&attempts[i]).total_cmp(&error(&attempts[j])))
        })
        .unwrap_or(0)
}

/// The warning of a chosen attempt `a` that does not reproduce p-k, after `tried` attempts.
fn disagreement(a: &Attempt, tried: usize, refine: bool) -> String {
    format!(
        "the state space does NOT reproduce p-k: flutter speed {:.3} % and frequency {:.3} % \
         off (tolerances {:.1} %, {:.1} %){}{}{}; its flutter speeds and responses are not to \
         be trusted to better than that (use --method pk for flutter, or set rfa.lags / \
         rfa.k_max / rfa.exact_at)",
        100.0 * a.speed_error,
        100.0 * a.frequency_error,
        100.0 * SPEED_RTOL,
        100.0 * FREQUENCY_RTOL,
        a.worst_damping
            .as_ref()
            .map(|(m, u, d)| format!(
                ", damping of `{m}` at U = {u:.4} off by {d:.4} (tolerance {DAMPING_ATOL})"
            ))
            .unwrap_or_default(),
        match a.damping_unfollowed.as_slice() {
            [] => String::new(),
            [one, rest @ ..] => format!(
                ", {} lightly damped p-k root(s) with no state-space root near (first: {one})",
                rest.len() + 1
            ),
        },
        if refine {
            format!(" after {} refinement(s)", tried - 1)
        } else {
            " (rfa.refine = false)".to_string()
        }
    )
}

/// One refinement: a change to a spec.
type Step = Box<dyn Fn(&mut RfaSpec) -> Result<(), FitError>>;

/// The refinement steps of the module doc, each the spec after it (or why it cannot be made).
fn refinements(
    base: &RfaSpec,
    system: &AeroelasticSystem,
    pk: &PkSweep,
) -> Vec<(String, Result<RfaSpec, FitError>)> {
    let k_table = base.k_max(system);
    let ks = flutter_ks(base, pk, k_table);
    let mut steps = fit_steps(base, system, &ks, k_table);
    steps.extend(octave_step(base, system, &ks, k_table));
    let mut spec = base.clone();
    steps
        .into_iter()
        .map(|(label, apply)| {
            let r = apply(&mut spec).map(|()| spec.clone());
            (label, r)
        })
        .collect()
}

/// p-k's flutter reduced frequencies within the table (`k_table`), ascending and distinct, at
/// most as many as the fit can be exact at.
fn flutter_ks(base: &RfaSpec, pk: &PkSweep, k_table: f64) -> Vec<f64> {
    let mut ks: Vec<f64> = pk
        .flutter
        .iter()
        .map(|f| f.reduced_frequency)
        .filter(|&k| k > 0.0 && k <= k_table)
        .collect();
    ks.sort_by(f64::total_cmp);
    ks.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * b.abs());
    // Each exact point takes two of the lags + 3 coefficients of an element; keep one free.
    ks.truncate(base.lags().div_ceil(2));
    ks
}

/// The steps before the last, each from the one before: exact at the flutter `ks`, the k range
/// from them, samples between knots, more lags.
fn fit_steps(
    base: &RfaSpec,
    system: &AeroelasticSystem,
    ks: &[f64],
    k_table: f64,
) -> Vec<(String, Step)> {
    let k_top = ks.last().copied();
    let mut steps: Vec<(String, Step)> = Vec::new();
    if !ks.is_empty() && base.method() == spec::RfaMethod::Roger {
        let label = format!("exact at the p-k flutter k = {ks:?}");
        let ks = ks.to_vec();
        steps.push((label, Box::new(move |s| s.set_exact_at(ks.clone()))));
    }
    if let Some(k) = k_top.map(|k| K_RANGE_FACTOR * k).filter(|&k| k < k_table) {
        steps.push((
            format!("k_max = {k:.4} ({K_RANGE_FACTOR} x the largest flutter k)"),
            Box::new(move |s| s.set_k_max(k)),
        ));
    }
    if system.aero().table_k().is_some() {
        steps.push((
            "3 samples of the table's interpolant between knots".into(),
            Box::new(|s| s.set_between_knots(3)),
        ));
    }
    // Roger's 6 and 8 lags; minimum state's roots by half and then twice (its roots are
    // shared by all elements: 8 on the DLM plate put torsion's damping 0.0035 off, 12 0.0011).
    let n_l = base.lags();
    let more: Vec<usize> = match base.method() {
        spec::RfaMethod::Roger => vec![6, 8],
        spec::RfaMethod::MinimumState => vec![n_l + n_l.div_ceil(2), 2 * n_l],
    };
    for n in more.into_iter().filter(|&n| n > n_l && n <= spec::MAX_LAGS) {
        let what = match base.method() {
            spec::RfaMethod::Roger => "lags",
            spec::RfaMethod::MinimumState => "roots",
        };
        steps.push((format!("{n} {what}"), Box::new(move |s| s.set_lags(n))));
    }
    steps
}

/// The last step: Roger's lags an octave apart over the whole table, from the file's settings
/// (exact at the flutter `ks`); `None` for minimum state or where [`octave_lags`] gives none.
fn octave_step(
    base: &RfaSpec,
    system: &AeroelasticSystem,
    ks: &[f64],
    k_table: f64,
) -> Option<(String, Step)> {
    // Over the whole table, whatever k_max the file set: a k range that stops below the
    // reduced frequencies the modes reach leaves their damping unfitted.
    let k_whole = system.aero().k_max().unwrap_or(k_table).max(k_table);
    // Roger's only: minimum state's roots spread so (11 on `dlm_free_wing`) fit to 21 %.
    if base.method() != spec::RfaMethod::Roger {
        return None;
    }
    let g = octave_lags(base, system, k_whole)?;
    let label = format!(
        "{} lags an octave apart ({:.4} .. {:.4}) over k up to {k_whole}{}, from the \
         file's settings",
        g.len(),
        g[0],
        g[g.len() - 1],
        if ks.is_empty() {
            ""
        } else {
            ", exact at the flutter k"
        }
    );
    let (from, ks) = (base.clone(), ks.to_vec());
    Some((
        label,
        Box::new(move |s| {
            *s = from.clone();
            if k_whole > k_table {
                s.set_k_max(k_whole)?;
            }
            if !ks.is_empty() {
                s.set_exact_at(ks.clone())?;
            }
            s.set_gammas(g.clone())
        }),
    ))
}

/// Lags an octave apart from the auto rule's lowest until one reaches [`OCTAVE_TOP`] × the
/// top of the fitted range (at most [`OCTAVE_LAGS_MAX`]); `None` when that is no more than 8
/// lags (the step before).
fn octave_lags(base: &RfaSpec, system: &AeroelasticSystem, k_top: f64) -> Option<Vec<f64>> {
    let (lo, hi) = base.auto_range(system);
    let lo = lo.min(hi.min(k_top) / spec::AUTO_SPAN);
    let top = OCTAVE_TOP * k_top;
    if !(lo > 0.0 && top > lo) {
        return None;
    }
    let n = ((top / lo).log2().ceil() as usize + 1).min(OCTAVE_LAGS_MAX);
    (n > 8).then(|| (0..n).map(|i| lo * 2f64.powi(i as i32)).collect())
}

/// A root of the damping check: its row in the checked speeds, the speed, the mode and its
/// start (p-k's root interpolated in U).
type DampingTask<'p> = (usize, f64, &'p str, Complex64);

/// The roots the damping check compares at `checked` ([`Reference::new`]): every checked speed,
/// or every `stride`-th where that would be more than [`DAMPING_CHECKS`] roots, from the last,
/// each lightly damped oscillatory mode with its start.
fn damping_tasks<'p>(pk: &'p PkSweep, checked: &[f64]) -> Vec<DampingTask<'p>> {
    let n = checked.len();
    let stride = (n * pk.mode_names.len()).div_ceil(DAMPING_CHECKS).max(1);
    let last = pk.speeds.len().saturating_sub(1);
    let mut tasks: Vec<DampingTask> = Vec::new();
    for i in (0..n).rev().step_by(stride) {
        let u = checked[i];
        // The sweep's interval [j, j1] around u (u is within the sweep: the same ends).
        let j = pk
            .speeds
            .partition_point(|&s| s <= u)
            .saturating_sub(1)
            .min(last);
        let j1 = (j + 1).min(last);
        let t = if j1 > j {
            (u - pk.speeds[j]) / (pk.speeds[j1] - pk.speeds[j])
        } else {
            0.0
        };
        for (m, mode) in pk.mode_names.iter().enumerate() {
            let (p0, p1) = (pk.roots[j][m].p, pk.roots[j1][m].p);
            let guess = p0 + (p1 - p0) * t;
            // p-k's ζ is within a fifth of the first-order one: a margin of 1.5.
            if guess.im <= 0.0 || damping_ratio(guess).abs() >= 1.5 * LIGHT_DAMPING {
                continue;
            }
            tasks.push((i, u, mode, guess));
        }
    }
    tasks
}

/// The first-order p-k root of each task with its shape, `None` for one that is not lightly
/// damped, or why it could not be found (named).
fn first_order_points(
    system: &AeroelasticSystem,
    tasks: &[DampingTask],
) -> Result<Vec<Option<Result<DampingPoint, String>>>, StabilityError> {
    let b = system.semichord();
    let first = PkProblem::with_form(system, PkForm::FirstOrder)?;
    let mut out = Vec::with_capacity(tasks.len());
    for &(i, u, mode, guess) in tasks {
        out.push(match first.solve(u, guess, mode) {
            Ok(r) if r.damping().abs() < LIGHT_DAMPING && r.p.im > 0.0 => {
                match first.try_shape(u, r.p.im * b / u, r.p) {
                    Some(shape) => Some(Ok(DampingPoint {
                        row: i,
                        mode: mode.to_string(),
                        speed: u,
                        p: r.p,
                        shape,
                    })),
                    None => Some(Err(format!("`{mode}` at U = {u:.4}: no mode shape"))),
                }
            }
            Ok(_) => None,
            Err(e) => Some(Err(format!("`{mode}` at U = {u:.4}: {e}"))),
        });
    }
    Ok(out)
}

/// p-k's answers on the g-free system, against which fits are measured.
struct Reference<'s> {
    system: &'s AeroelasticSystem,
    pk: &'s PkSweep,
    problem: PkProblem<'s>,
    /// The lightly damped roots along the sweep, by p-k's first-order form.
    damped: Vec<DampingPoint>,
    /// The lightly damped roots whose first-order root could not be found (not compared).
    unchecked: Vec<String>,
}

/// A first-order p-k root along the sweep, with its shape, that the state space must match.
struct DampingPoint {
    /// The index of its speed in the sweep.
    row: usize,
    mode: String,
    speed: f64,
    p: Complex64,
    shape: Vec<Complex64>,
}

impl<'s> Reference<'s> {
    /// The reference of `pk` (a sweep over [`VERIFY_SPEEDS`] of the case's speeds), with the
    /// first-order roots of its lightly damped modes at `checked` (more of the case's speeds,
    /// the same first and last): each started from p-k's root of its mode interpolated in U
    /// between the two sweep speeds around it.
    fn new(
        system: &'s AeroelasticSystem,
        pk: &'s PkSweep,
        checked: &[f64],
    ) -> Result<Self, StabilityError> {
        let tasks = damping_tasks(pk, checked);
        // Each root alone (a problem per thread: the first-order σ̄ is per solve), so the two
        // halves on two threads give what one thread would, in the same order.
        let solve = |tasks: &[DampingTask]| first_order_points(system, tasks);
        let (lower, upper) = tasks.split_at(tasks.len().div_ceil(2));
        let (a, c) = crate::parallel::join(|| solve(lower), || solve(upper));
        let (mut damped, mut unchecked) = (Vec::new(), Vec::new());
        for outcome in a?.into_iter().chain(c?).flatten() {
            match outcome {
                Ok(d) => damped.push(d),
                Err(e) => unchecked.push(e),
            }
        }
        Ok(Self {
            system,
            pk,
            problem: PkProblem::new(system)?,
            damped,
            unchecked,
        })
    }

    fn attempt(&self, step: &str, fit: &Fit) -> Attempt {
        let r = &fit.realization;
        let crossings: Vec<CrossingCheck> = self
            .pk
            .flutter
            .iter()
            .map(|f| self.crossing(r, &f.mode, f.speed, f.frequency))
            .collect();
        let (speed_error, frequency_error) = crossings
            .iter()
            .map(CrossingCheck::errors)
            .fold((0.0, 0.0), |(a, b), (u, w)| {
                (f64::max(a, u), f64::max(b, w))
            });
        let (worst_damping, damping_unfollowed) = self.worst_damping(r);
        // A root the state space has not got is a disagreement, not a root skipped.
        let agrees = crossings.iter().all(CrossingCheck::agrees)
            && worst_damping.as_ref().is_none_or(|w| w.2 <= DAMPING_ATOL)
            && damping_unfollowed.is_empty();
        Attempt {
            step: step.into(),
            max_rel_error: fit.report.max_rel_error,
            crossings,
            worst_damping,
            damping_unfollowed,
            speed_error,
            frequency_error,
            agrees,
            failed: None,
        }
    }

    /// The state-space root at `speed` continued from `sigma` with the p-k shape.
    fn root(&self, r: &Realization, speed: f64, sigma: Complex64) -> Option<Complex64> {
        let ss = StateSpace::assemble(self.system, r, None, speed, Hysteretic::Omit).ok()?;
        let b = self.system.semichord();
        let k = sigma.im.abs() * b / speed;
        let x0 = self.problem.try_shape(speed, k, sigma)?;
        continue_root(&TParts::new(&ss), sigma, &x0).map(|c| c.lambda)
    }

    /// The state-space crossing near p-k's at (`speed`, `frequency`), by the secant method on
    /// Re λ(U) of the continued root.
    fn crossing(&self, r: &Realization, mode: &str, speed: f64, frequency: f64) -> CrossingCheck {
        let mut out = CrossingCheck {
            mode: mode.into(),
            pk_speed: speed,
            pk_frequency: frequency,
            statespace_speed: None,
            statespace_frequency: None,
        };
        let Some(l0) = self.root(r, speed, Complex64::new(0.0, frequency)) else {
            return out;
        };
        let (mut u0, mut f0, mut l) = (speed, l0.re, l0);
        let mut u1 = speed * (1.0 + 1e-3);
        for _ in 0..SECANT_ITERATIONS {
            let Some(l1) = self.root(r, u1, l) else {
                return out;
            };
            l = l1;
            if (u1 - u0).abs() <= SECANT_RTOL * u1 || l1.re == 0.0 {
                out.statespace_speed = Some(u1);
                out.statespace_frequency = Some(l1.im.abs());
                return out;
            }
            let slope = (l1.re - f0) / (u1 - u0);
            if !(slope.is_finite() && slope != 0.0) {
                return out;
            }
            let next = u1 - l1.re / slope;
            // Keep the iterate within a factor 2 of p-k's speed: a root that does not cross
            // nearby is a disagreement, not a crossing elsewhere.
            if !(next.is_finite() && next > 0.5 * speed && next < 2.0 * speed) {
                return out;
            }
            (u0, f0, u1) = (u1, l1.re, next);
        }
        out
    }

    /// The largest |Δζ| of a lightly damped mode along the sweep against p-k's first-order
    /// roots, and the roots the state space could not be followed to (named).
    fn worst_damping(&self, r: &Realization) -> (Option<(String, f64, f64)>, Vec<String>) {
        let mut worst: Option<(String, f64, f64)> = None;
        let mut unfollowed = Vec::new();
        for group in self.damped.chunk_by(|a, b| a.row == b.row) {
            let speed = group[0].speed;
            let followed = match StateSpace::assemble(self.system, r, None, speed, Hysteretic::Omit)
            {
                Ok(ss) => {
                    let starts: Vec<(Complex64, &[Complex64])> =
                        group.iter().map(|d| (d.p, &d.shape[..])).collect();
                    continue_roots(&TParts::new(&ss), &starts)
                }
                Err(_) => vec![None; group.len()],
            };
            for (d, c) in group.iter().zip(followed) {
                let Some(c) = c else {
                    unfollowed.push(format!("`{}` at U = {speed:.4}", d.mode));
                    continue;
                };
                let e = (damping_ratio(c.lambda) - damping_ratio(d.p)).abs();
                if worst.as_ref().is_none_or(|w| e > w.2) {
                    worst = Some((d.mode.clone(), speed, e));
                }
            }
        }
        (worst, unfollowed)
    }
}

#[cfg(test)]
pub(crate) mod fixtures;
