//! The state space against p-k: a check that the rational fit has not moved the answer.
//!
//! On the neutral boundary (Re p = 0) p-k is exact for the unfitted aerodynamics, and the
//! state space is exact for the fitted ones; off it, p-k is itself an approximation. So the
//! check compares them where both mean the same thing:
//! - at every state-space flutter crossing, p-k solved for that mode at that speed (from the
//!   crossing's frequency) must be neutral: its damping ratio within [`ZETA_TOL`] of 0 and its
//!   frequency within [`FREQUENCY_RTOL`];
//! - at a few speeds of the sweep, every lightly damped mode (`|ζ| <` [`LIGHT_DAMPING`]) must
//!   have the same damping and frequency by both, to the same tolerances. With hysteretic
//!   damping both are taken without it (g = 0): off the neutral boundary g has no one
//!   time-domain meaning (the sweep's modal viscous form, `gK/ω` at the mode's own frequency and
//!   p-k's `igK` give different dampings: on HA145A at 170 ft/s ζ = −0.0087, −0.0039 and −0.0009),
//!   and the fit, which this checks, does not depend on g.
//!
//! A disagreement is a warning with the mode, the speed and both answers: the fit (its lags,
//! its k range) needs attention.

use num_complex::Complex64;
use serde::Serialize;

use super::damping_ratio;
use super::pk::PkProblem;
use super::sweep::EigenSweep;
use crate::error::StabilityError;
use crate::linalg::eigenvalues_real;
use crate::rfa::Realization;
use crate::statespace::Hysteretic;
use crate::system::AeroelasticSystem;

/// Largest damping-ratio difference accepted (g = 2ζ differs by 0.01, what a V-g plot
/// resolves).
pub const ZETA_TOL: f64 = 0.005;
/// Largest relative frequency difference accepted.
pub const FREQUENCY_RTOL: f64 = 0.02;
/// Modes more damped than this are not compared off the boundary: p-k evaluates Q at
/// s = ik instead of s = pb/U and its damping is then itself off, by about a fifth of ζ
/// (measured: ζ = 0.044 by the state space, 0.037 by p-k, for hodges_pierce at U = 2.1).
pub const LIGHT_DAMPING: f64 = 0.01;
/// Speeds of the sweep compared besides the crossings (fractions of its range).
const CHECK_FRACTIONS: [f64; 3] = [0.4, 0.7, 1.0];

/// One comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PkComparison {
    pub speed: f64,
    pub mode: String,
    /// `flutter` (at a state-space crossing) or `sweep` (a lightly damped mode).
    pub kind: String,
    pub statespace_damping: f64,
    pub statespace_frequency: f64,
    pub pk_damping: f64,
    pub pk_frequency: f64,
    /// Within the tolerances.
    pub agrees: bool,
}

/// The comparisons of the module doc for a state-space `sweep` of `system` with `realization`.
pub fn statespace_against_pk(
    system: &AeroelasticSystem,
    realization: &Realization,
    sweep: &EigenSweep,
) -> Result<Vec<PkComparison>, StabilityError> {
    let problem = PkProblem::new(system)?;
    // With hysteretic damping, the same system without it and its p-k problem.
    let bare_system =
        (system.structure().has_hysteretic_damping()).then(|| system.without_hysteretic_damping());
    let bare = bare_system
        .as_ref()
        .map(|b| PkProblem::new(b).map(|p| (b, p)))
        .transpose()?;
    let mut out = Vec::new();
    for f in &sweep.flutter {
        out.push(compare(
            &problem,
            f.speed,
            &f.mode,
            "flutter",
            Complex64::new(0.0, f.frequency),
        )?);
    }
    let n = sweep.speeds.len();
    if n > 0 {
        let (lo, hi) = (sweep.speeds[0], sweep.speeds[n - 1]);
        for frac in CHECK_FRACTIONS {
            let target = lo + frac * (hi - lo);
            let i = (0..n)
                .min_by(|&a, &b| {
                    (sweep.speeds[a] - target)
                        .abs()
                        .total_cmp(&(sweep.speeds[b] - target).abs())
                })
                .unwrap_or(0);
            let bare = bare.as_ref().map(|(b, p)| (*b, p));
            out.extend(sweep_comparisons(&problem, bare, realization, sweep, i)?);
        }
    }
    Ok(out)
}

/// p-k solved for `mode` at `speed` from the state-space root `l`, compared with it.
fn compare(
    problem: &PkProblem,
    speed: f64,
    mode: &str,
    kind: &str,
    l: Complex64,
) -> Result<PkComparison, StabilityError> {
    let r = problem.solve(speed, Complex64::new(l.re, l.im.abs()), mode)?;
    let (zs, zp) = (damping_ratio(l), r.damping());
    let (ws, wp) = (l.im.abs(), r.frequency());
    let agrees = (zs - zp).abs() <= ZETA_TOL
        && (ws - wp).abs() <= FREQUENCY_RTOL * ws.max(f64::MIN_POSITIVE);
    Ok(PkComparison {
        speed,
        mode: mode.into(),
        kind: kind.into(),
        statespace_damping: zs,
        statespace_frequency: ws,
        pk_damping: zp,
        pk_frequency: wp,
        agrees,
    })
}

/// The comparisons of the lightly damped modes at the sweep's speed `i`: with `bare` (the
/// system without hysteretic damping and its p-k problem) the state-space roots of the same
/// fit without g, the one nearest each mode; else the sweep's own roots.
fn sweep_comparisons(
    problem: &PkProblem,
    bare: Option<(&AeroelasticSystem, &PkProblem)>,
    realization: &Realization,
    sweep: &EigenSweep,
    i: usize,
) -> Result<Vec<PkComparison>, StabilityError> {
    let u = sweep.speeds[i];
    // Without g: the oscillatory state-space roots of the same fit, the one nearest each
    // mode.
    let roots = if let Some((bare, _)) = bare {
        let ss = super::sweep::assemble(bare, realization, u, Hysteretic::Omit)?;
        eigenvalues_real(ss.a(), || format!("the state space at U = {u}, g = 0"))?
    } else {
        Vec::new()
    };
    let mut out = Vec::new();
    for m in &sweep.modes {
        let p = m.points[i];
        if m.inert || p.frequency() <= 0.0 {
            continue;
        }
        let (l, kind, problem) = if let Some((_, bare_problem)) = bare {
            let at = Complex64::new(p.eigenvalue.re, p.frequency());
            let Some(&l) = roots
                .iter()
                .filter(|l| l.im > 0.0)
                .min_by(|a, b| (**a - at).norm().total_cmp(&(**b - at).norm()))
            else {
                continue;
            };
            (l, "sweep, g = 0", bare_problem)
        } else {
            (p.eigenvalue, "sweep", problem)
        };
        if damping_ratio(l).abs() >= LIGHT_DAMPING {
            continue;
        }
        out.push(compare(problem, u, &m.name, kind, l)?);
    }
    Ok(out)
}

/// Warnings for the comparisons that disagree.
pub fn warnings(comparisons: &[PkComparison]) -> Vec<String> {
    comparisons
        .iter()
        .filter(|c| !c.agrees)
        .map(|c| {
            format!(
                "the state space and p-k disagree for `{}` at U = {:.6} ({}): damping {:+.4} vs \
                 {:+.4}, frequency {:.5} vs {:.5}; the RFA fit may need more lags or another k \
                 range (fit --lags, rfa.k_max)",
                c.mode,
                c.speed,
                c.kind,
                c.statespace_damping,
                c.pk_damping,
                c.statespace_frequency,
                c.pk_frequency
            )
        })
        .collect()
}
