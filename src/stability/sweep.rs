//! Eigenvalues of the RFA state-space model versus airspeed, with mode tracking.
//!
//! At each speed the eigenvalues λ of `A` split into structural modes (tracked, n of them, each
//! represented by its root with `Im λ >= 0`) and aerodynamic lag roots (real, near −(U/b)γ_j).
//! Tracking starts at a speed so low that every structural root sits at its in-air frequency,
//! where each wind-off mode takes the root whose shape matches its own (MAC, optimal
//! assignment). From step to step the modes take the roots of least total cost
//! `(1 − MAC) + |λ − λ_pred|/|λ_prev|` (Hungarian method), MAC being the modal assurance
//! criterion of the generalized-coordinate shapes and `λ_pred` the linear extrapolation from
//! the previous step. Where a mode's root is not clearly better than its second choice (cost
//! ratio above [`AMBIGUITY_RATIO`]) the step is halved, up to [`MAX_HALVINGS`] times per step
//! and within a budget of [`REFINEMENT_BUDGET`] extra speeds per requested speed.
//!
//! Flutter: a structural mode's `Re λ` changes sign (refined to [`super::CROSSING_RTOL`], then
//! checked: `|Re λ| <= CROSSING_RESIDUAL·|λ|` at the returned speed, else reported as a
//! warning); modes without aerodynamic coupling and sign changes at round-off level
//! ([`super::ZETA_NOISE`]) are not flutter. Divergence: the real roots of `det(K − ½ρU²A0) = 0`
//! in the sweep's range (every one, double roots included; [`super::divergence::divergence_of`]).
//!
//! Hysteretic damping enters the sweep as one viscous matrix, `g ω_i` on each mass-normalised
//! wind-off mode ([`Hysteretic::Modal`]): one eigenproblem per speed. A crossing, though, is
//! where the damping with `gK/ω` at the mode's own frequency (iterated) changes sign, which is
//! `igK` exactly there, as in the determinant and p-k; it is looked for wherever the modal
//! damping is near zero, so the crossings do not depend on the speed grid.

use nalgebra::DMatrix;
use num_complex::Complex64;

use super::{refine_crossing, DivergencePoint, FlutterPoint, Refined, STATIC_FRACTION, ZETA_NOISE};
use crate::error::StabilityError;
use crate::linalg::{assignment, eigen_real, eigenvalues_real, FAER_ABOVE};
use crate::rfa::Realization;
use crate::statespace::{mac, mac_matrix, normalize_shape, Hysteretic, SpeedExpansion, StateSpace};
use crate::system::AeroelasticSystem;

/// A step is refined when a mode's cost exceeds this fraction of its second-best candidate's.
pub const AMBIGUITY_RATIO: f64 = 0.5;
/// Halvings allowed per requested step (the finest step is the requested one / 2¹⁰).
pub const MAX_HALVINGS: u32 = 10;
/// Extra speeds the refinement may insert, per requested speed, over the whole sweep.
pub const REFINEMENT_BUDGET: usize = 4;
/// Fixed-point iterations for the hysteretic frequency; it converges like p-k's k matching.
const HYSTERETIC_MAX_ITERATIONS: usize = 100;
/// Convergence of the hysteretic frequency (relative), as p-k's matched k.
const HYSTERETIC_RTOL: f64 = 1e-13;
/// The band (relative) in which a change of the hysteretic frequency that no longer shrinks is
/// the eigensolver's round-off, not a slow iteration. A modal model's eigenvalues are accurate to
/// about ε times the largest (ω_ref²-sized) entry, which on a wide frequency spread is above
/// HYSTERETIC_RTOL: one more step moved λ by up to 1.2e-12 |λ| on Goland's 8-mode wing and 1.3e-9
/// on its 50-mode wing (g = 0.03), where every match ran all HYSTERETIC_MAX_ITERATIONS. About 10x
/// the larger.
const HYSTERETIC_NOISE_RTOL: f64 = 1e-8;
/// Large models (more states than this, and N³ > [`CONTINUATION_ADVANTAGE`]·n⁴ for N states and
/// n modes) continue each structural root on its n×n problem ([`super::continuation`]), check
/// the roots against A's eigenvalues every [`CHECK_EVERY`] requested speeds, and solve the full
/// eigenproblem (values and vectors) only where tracking starts, at the first and the last
/// speed and where a continuation or a check fails.
pub const CONTINUATION_ABOVE: usize = crate::linalg::FAER_ABOVE;
/// Measured on Goland's wing with 50 modes: a full eigensolve (values and vectors, faer) costs
/// 1.15e-9·N³ s, continuing every root 1.4e-9·n⁴ s; continuation wins where N³/n⁴ > 1.2 (Roger's
/// 4 lags, N = 6n: 4.3; Karpel's minimum state, N ≈ 2n: 0.2, where a full solve is cheaper).
pub const CONTINUATION_ADVANTAGE: f64 = 1.2;

/// How the sweep solves its eigenproblems.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Solver {
    /// Continuation where it is cheaper ([`CONTINUATION_ADVANTAGE`]), else full solves.
    #[default]
    Auto,
    /// Continuation for any model (with the full checks).
    Continuation,
    /// A full eigensolve at every speed.
    Full,
}
/// Equal steps a step is re-tracked in when its sign change of the damping turned out to be a
/// jump between roots.
pub const JUMP_SUBSTEPS: usize = 16;
/// Re-trackings of a sweep at most (each from the first jump left).
pub const MAX_JUMP_RETRACKS: usize = 4;

/// Requested speeds between the checks of a large model's continued roots (speeds CHECK_EVERY,
/// 2·CHECK_EVERY, …; the first and the last speed are full solves): at a check the roots are
/// continued as at any speed, then confirmed against the eigenvalues of A, which also give the
/// lag roots and find an unstable untracked one (`Tracker::checked`); a check that fails is a
/// full solve (values and vectors), which re-assigns every root. Each continued step is checked
/// on its own too (shape, reach, distinct roots) and falls back to a full solve when that
/// fails. On a 1000-speed sweep of the 50-mode wing the 300-state eigenvalue computations (9
/// checks, 3 full solves) are about 13 % of the sweep's CPU time, the continued roots about half
/// (perf, 2026-12-25, docs/performance.md).
pub const CHECK_EVERY: usize = 100;
/// A check speed's continued root is confirmed by an eigenvalue of A within this fraction of its
/// size (`Tracker::checked`) plus [`CHECK_ULPS`] ε‖A‖: the full solve is accurate to about
/// ε‖A‖ (on the 50-mode wing, ‖A‖ ≈ 7e9, the continued and full roots differ by up to 2.05e-8
/// relative, tests/fast_sweep.rs): about 10× that.
pub const CHECK_RTOL: f64 = 2e-7;
/// See [`CHECK_RTOL`]: the absolute part, for roots near zero.
pub const CHECK_ULPS: f64 = 100.0;
/// A continued root is accepted when its shape correlates with the previous one at least this
/// well (MAC), and it moved from the prediction by less than [`CONTINUATION_REACH`] of its size.
const CONTINUATION_MAC: f64 = 0.8;
const CONTINUATION_REACH: f64 = 0.05;

/// One mode at one speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModePoint {
    pub speed: f64,
    pub eigenvalue: Complex64,
}

impl ModePoint {
    /// `|Im λ|` (rad/s).
    pub fn frequency(&self) -> f64 {
        self.eigenvalue.im.abs()
    }
    /// `ζ = −Re λ/|λ|`.
    pub fn damping(&self) -> f64 {
        super::damping_ratio(self.eigenvalue)
    }
}

/// A tracked structural mode.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackedMode {
    /// The wind-off mode it starts from ("plunge", "pitch", "mode3").
    pub name: String,
    /// One point per entry of [`EigenSweep::speeds`].
    pub points: Vec<ModePoint>,
    /// No aerodynamic coupling: never reported as flutter.
    pub inert: bool,
}

/// Result of a state-space stability sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct EigenSweep {
    /// Every speed evaluated and kept: the requested ones plus refinements, ascending.
    pub speeds: Vec<f64>,
    /// Whether each entry of `speeds` was requested (false: inserted by refinement).
    pub requested: Vec<bool>,
    pub modes: Vec<TrackedMode>,
    /// Aerodynamic lag roots at each speed (the eigenvalues not assigned to a mode, `Im >= 0`).
    pub lag_roots: Vec<Vec<Complex64>>,
    pub flutter: Vec<FlutterPoint>,
    pub divergence: Vec<DivergencePoint>,
    /// Steps halved to resolve ambiguous tracking.
    pub refinements: usize,
    /// Speeds where tracking stayed ambiguous (halvings or budget exhausted).
    pub ambiguous: Vec<f64>,
    /// What the user should know: crossings whose residual failed, inert modes, and
    /// [`EigenSweep::status`] unless it is `Converged`.
    pub warnings: Vec<String>,
    /// How the sweep's iterations ended.
    pub status: SweepStatus,
    /// Steps of a large model whose continuation failed and that were solved in full.
    pub continuation_fallbacks: usize,
    /// What the sweep's eigenproblems cost: a performance tripwire.
    pub statistics: SweepStatistics,
}

/// How a sweep's iterations ended (in the manner of argmin's `TerminationStatus`): a numerical
/// outcome, not an error. The continuation's own non-convergence is no status: a root that does
/// not converge is solved in full ([`EigenSweep::continuation_fallbacks`]). Its `Display` is the
/// warning the sweep lists in [`EigenSweep::warnings`] (nothing is listed for `Converged`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[non_exhaustive]
pub enum SweepStatus {
    /// Every iteration converged.
    #[default]
    Converged,
    /// Hysteretic frequency matches (gK/ω at the mode's own ω, iterated) that stopped at
    /// their cap unconverged: their roots are the last iterate, their damping approximate.
    HystereticUnconverged {
        /// Matches that stopped unconverged.
        matches: usize,
        /// The steps each was allowed.
        cap: usize,
        /// The highest speed of one (model units).
        highest_speed: f64,
    },
}

impl SweepStatus {
    /// The warning to list, None when everything converged.
    pub fn warning(&self) -> Option<String> {
        match self {
            SweepStatus::Converged => None,
            other => Some(other.to_string()),
        }
    }
}

impl std::fmt::Display for SweepStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SweepStatus::Converged => write!(f, "every iteration of the sweep converged"),
            SweepStatus::HystereticUnconverged {
                matches,
                cap,
                highest_speed,
            } => write!(
                f,
                "{matches} hysteretic frequency match(es) did not converge within {cap} steps \
                 (the highest at U = {highest_speed}); their roots are the last iterate, and \
                 their damping is approximate"
            ),
        }
    }
}

/// Counts of a sweep's eigenproblems.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct SweepStatistics {
    /// Full eigensolves of `A` (every root).
    pub full_solves: usize,
    /// Roots continued on their n×n problem ([`super::continuation`]).
    pub continued_roots: usize,
    /// Their iterations in all.
    pub continuation_iterations: usize,
    /// LU factorizations of T(σ) for them (the others used one kept from an earlier speed).
    pub factorizations: usize,
    /// Check speeds whose continued roots A's eigenvalues (values only) confirmed.
    pub checks: usize,
}

#[derive(Debug, Clone)]
struct ModeState {
    lambda: Complex64,
    shape: Vec<Complex64>,
    /// dλ/dU from the previous step.
    slope: Complex64,
}

#[derive(Debug, Clone)]
struct State {
    speed: f64,
    modes: Vec<ModeState>,
    lag_roots: Vec<Complex64>,
}

struct Candidate {
    lambda: Complex64,
    shape: Vec<Complex64>,
}

/// Each root's start `(σ, x₀)`: its prediction `predicted[i]` with the `extrapolated` shape
/// when there is one, else `from`'s.
fn start_pairs<'s>(
    from: &'s State,
    predicted: &[Complex64],
    extrapolated: Option<&'s [Vec<Complex64>]>,
) -> Vec<(Complex64, &'s [Complex64])> {
    match extrapolated {
        Some(shapes) => predicted
            .iter()
            .zip(shapes)
            .map(|(&p, x)| (p, x.as_slice()))
            .collect(),
        None => from
            .modes
            .iter()
            .zip(predicted)
            .map(|(m, &p)| (p, m.shape.as_slice()))
            .collect(),
    }
}

/// The state space of `system` with `realization` at `speed`, its errors as the stability
/// analysis reports them.
pub(super) fn assemble(
    system: &AeroelasticSystem,
    realization: &Realization,
    speed: f64,
    h: Hysteretic,
) -> Result<StateSpace, StabilityError> {
    StateSpace::assemble(system, realization, None, speed, h).map_err(|e| as_stability(e, speed))
}

/// A state-space error at `speed` as the stability analysis reports it.
fn as_stability(e: crate::error::StateSpaceError, speed: f64) -> StabilityError {
    match e {
        crate::error::StateSpaceError::Linalg(l) => StabilityError::Linalg(l),
        other => StabilityError::InvalidSetting {
            field: "speed".into(),
            value: speed.to_string(),
            expected: other.to_string(),
        },
    }
}

/// Parts a continued step's roots are shared among (each part's roots continued together,
/// [`super::continuation::continue_roots`], the parts on rayon's pool); fixed, so that the
/// results do not depend on the machine's thread count.
pub const CONTINUATION_THREADS: usize = 2;
/// Fewer roots than this are continued on the calling thread alone.
const PARALLEL_ROOTS: usize = 8;

/// Every root of `starts` continued on `parts` with the factorizations `factors` kept from the
/// last speed ([`super::continuation::continue_roots_keeping`]; replaced by the ones to keep),
/// in [`CONTINUATION_THREADS`] contiguous chunks, run on rayon's pool (its threads are kept
/// from step to step: a thread spawned per step cost page faults and unmaps, about 8 % of the
/// 1000-speed sweep's CPU time, perf 2026-12-25).
fn continue_in_parallel(
    parts: &super::continuation::TParts,
    starts: &[(Complex64, &[Complex64])],
    factors: &mut [Option<super::continuation::Factor>],
    floor: f64,
) -> Vec<Option<super::continuation::Continued>> {
    use super::continuation::continue_roots_keeping;
    if starts.len() < PARALLEL_ROOTS {
        return continue_roots_keeping(parts, starts, factors, floor);
    }
    use rayon::prelude::*;
    let chunk = starts.len().div_ceil(CONTINUATION_THREADS);
    let parts_out: Vec<Vec<Option<super::continuation::Continued>>> = starts
        .par_chunks(chunk)
        .zip(factors.par_chunks_mut(chunk))
        .map(|(c, f)| continue_roots_keeping(parts, c, f, floor))
        .collect();
    parts_out.into_iter().flatten().collect()
}

/// dλ/dU from the step `from → lambda` over `du`; a step too small to carry a slope (below
/// 1e-9 of the speed: round-off in λ would become an absurd prediction) keeps the previous one.
fn slope(lambda: Complex64, from: &ModeState, du: f64, speed: f64) -> Complex64 {
    if du.abs() > 1e-9 * speed.abs() {
        (lambda - from.lambda) / du
    } else {
        from.slope
    }
}

/// The candidate each mode of `from` takes at the step of `du` (one per mode, distinct): the
/// least total cost `(1 − MAC) + |λ − λ_pred|/max(|λ_prev|, floor)` (Hungarian method), and
/// whether any mode's cost exceeds [`AMBIGUITY_RATIO`] of its second-best candidate's.
fn assign_roots(from: &State, cands: &[Candidate], du: f64, floor: f64) -> (Vec<usize>, bool) {
    let nm = from.modes.len();
    let predicted: Vec<Complex64> = from.modes.iter().map(|m| m.lambda + m.slope * du).collect();
    let macs = mac_matrix(
        from.modes.iter().map(|m| m.shape.as_slice()),
        cands.iter().map(|c| c.shape.as_slice()),
    );
    let cost = DMatrix::from_fn(nm, cands.len(), |i, j| {
        let m = &from.modes[i];
        (1.0 - macs[(i, j)]) + (cands[j].lambda - predicted[i]).norm() / m.lambda.norm().max(floor)
    });
    let pick = assignment(&cost);
    let mut ambiguous = false;
    for (i, &j) in pick.iter().enumerate() {
        let second = (0..cands.len())
            .filter(|&c| c != j)
            .map(|c| cost[(i, c)])
            .fold(f64::INFINITY, f64::min);
        if second.is_finite() && cost[(i, j)] > AMBIGUITY_RATIO * second {
            ambiguous = true;
        }
    }
    (pick, ambiguous)
}

/// A complex pair that reaches the real axis splits into two real roots, both equally good
/// continuations (an exceptional point, not an ambiguity to refine): the mode follows the more
/// unstable one, so that its damping shows a static instability. Updates `modes`, `pick` and
/// `taken` (roots `|Im λ| <= static_fraction` are real); whether any mode split. `(du, speed)`:
/// the step, for the slopes.
fn follow_splits(
    from: &State,
    cands: &[Candidate],
    modes: &mut [ModeState],
    pick: &mut [usize],
    taken: &mut [bool],
    static_fraction: f64,
    (du, speed): (f64, f64),
) -> bool {
    let is_static = |z: Complex64| z.im.abs() <= static_fraction;
    let mut split = false;
    for (i, mode) in modes.iter_mut().enumerate() {
        let prev = from.modes[i].lambda;
        if !is_static(mode.lambda) || is_static(prev) {
            continue;
        }
        split = true;
        let reach = 2.0 * prev.im.abs() + (mode.lambda - prev).norm();
        let partner = (0..cands.len())
            .filter(|&c| {
                !taken[c]
                    && is_static(cands[c].lambda)
                    && cands[c].lambda.re > mode.lambda.re
                    && (cands[c].lambda - mode.lambda).norm() <= reach
            })
            .max_by(|&a, &b| cands[a].lambda.re.total_cmp(&cands[b].lambda.re));
        if let Some(c) = partner {
            taken[pick[i]] = false;
            taken[c] = true;
            pick[i] = c;
            mode.lambda = cands[c].lambda;
            mode.shape = cands[c].shape.clone();
            mode.slope = slope(mode.lambda, &from.modes[i], du, speed);
        }
    }
    split
}

/// One state of a sweep's [`History`]: its speed, roots and shapes.
#[derive(Debug, Clone)]
struct Snapshot {
    speed: f64,
    lambdas: Vec<Complex64>,
    shapes: Vec<Vec<Complex64>>,
}

impl Snapshot {
    fn of(s: &State) -> Self {
        Self {
            speed: s.speed,
            lambdas: s.modes.iter().map(|m| m.lambda).collect(),
            shapes: s.modes.iter().map(|m| m.shape.clone()).collect(),
        }
    }

    /// Whether it is the state `s` (its speed and roots bit for bit).
    fn is(&self, s: &State) -> bool {
        let same = |a: Complex64, b: Complex64| {
            a.re.to_bits() == b.re.to_bits() && a.im.to_bits() == b.im.to_bits()
        };
        self.speed.to_bits() == s.speed.to_bits()
            && self.lambdas.len() == s.modes.len()
            && self
                .lambdas
                .iter()
                .zip(&s.modes)
                .all(|(&a, m)| same(a, m.lambda))
    }
}

/// States a [`History`] keeps: the last two give the shapes' differences.
const HISTORY_STATES: usize = 2;
/// The shapes are extrapolated over a step at most this many times the last one, and from a
/// last step at most this many times the new one: beyond, the difference of a short step would
/// be amplified into a poor start (after a step halved for the tracking or the 16 short steps
/// of a re-tracking), and the previous shape serves as before.
const PREDICTOR_STEP_RATIO: f64 = 2.0;

/// The last states of a sweep, each the step from the one before (oldest first), from which a
/// continued step's start shapes are extrapolated ([`History::shapes`]).
#[derive(Debug, Default)]
struct History {
    chain: Vec<Snapshot>,
}

impl History {
    /// Records the step `from → to`: the chain is cut back to `from` (a halved or refined step
    /// leaves from an earlier state; a state not in it starts the chain afresh).
    fn record(&mut self, from: &State, to: &State) {
        while self.chain.last().is_some_and(|s| !s.is(from)) {
            self.chain.pop();
        }
        if self.chain.is_empty() {
            self.chain.push(Snapshot::of(from));
        }
        self.chain.push(Snapshot::of(to));
        if self.chain.len() > HISTORY_STATES {
            self.chain.remove(0);
        }
    }

    /// The start shape of each root at `speed` from `from` (the chain's last state), extrapolated
    /// linearly from the last two states' shapes, `x₀ + (x₀ − e^{iφ}x₁)(U − U₀)/(U₀ − U₁)`, the
    /// older one turned to the newer one's phase first (`e^{iφ} = x₁ᴴx₀/|x₁ᴴx₀|`: each shape is
    /// normalized on its own largest entry). The shape's error in the step is then second order
    /// in it instead of first, which the residual inverse iteration needs fewer iterations to
    /// remove. None when `from` is not the chain's last state or the steps differ too much in
    /// length ([`PREDICTOR_STEP_RATIO`]): the previous shapes serve.
    fn shapes(&self, from: &State, speed: f64) -> Option<Vec<Vec<Complex64>>> {
        let k = self.chain.len();
        if k < 2 || !self.chain[k - 1].is(from) {
            return None;
        }
        let (p0, p1) = (&self.chain[k - 1], &self.chain[k - 2]);
        let (du, last) = (speed - p0.speed, p0.speed - p1.speed);
        let r = du / last;
        let similar = last.abs() > 1e-9 * speed.abs()
            && r > 0.0
            && r <= PREDICTOR_STEP_RATIO
            && 1.0 / r <= PREDICTOR_STEP_RATIO;
        if !similar {
            return None;
        }
        let shapes = p0
            .shapes
            .iter()
            .zip(&p1.shapes)
            .map(|(x0, x1)| {
                let d: Complex64 = x1.iter().zip(x0).map(|(a, b)| a.conj() * b).sum();
                let dn = d.norm();
                if x0.len() != x1.len() || !(dn.is_finite() && dn > 0.0) {
                    return x0.clone();
                }
                let phase = d / dn;
                x0.iter()
                    .zip(x1)
                    .map(|(&a, &b)| a + (a - phase * b) * r)
                    .collect()
            })
            .collect();
        Some(shapes)
    }
}

struct Tracker<'a> {
    system: &'a AeroelasticSystem,
    realization: &'a Realization,
    omega_ref: f64,
    hysteretic: bool,
    refinements: usize,
    budget: usize,
    ambiguous: Vec<f64>,
    /// Continue roots instead of solving every eigenproblem (large models).
    continued: bool,
    /// A continued step is a check: its roots confirmed by A's eigenvalues ([`Tracker::checked`]).
    check: bool,
    /// Continuations that failed and fell back to the full solve.
    fallbacks: std::cell::Cell<usize>,
    /// Steps taken matching hysteretic frequencies ([`Tracker::matched`]).
    hysteretic_steps: std::cell::Cell<usize>,
    /// Steps a hysteretic match may take (HYSTERETIC_MAX_ITERATIONS; less in tests).
    hysteretic_cap: usize,
    /// Hysteretic matches that reached the cap unconverged, and the highest speed of one.
    unconverged: std::cell::Cell<(usize, f64)>,
    /// A(U) as a polynomial in U (large models: the continued steps and the full solves).
    expansion: std::cell::OnceCell<SpeedExpansion>,
    statistics: std::cell::Cell<SweepStatistics>,
    /// An untracked (aerodynamic) root was unstable at the last full solve: solve in full until
    /// one finds none.
    critical_lag: std::cell::Cell<bool>,
    /// Whether a continued step may use the factorizations kept from the last one: while
    /// marching along the sweep ([`Track::advance`]), not for the crossings' refinement.
    keep: std::cell::Cell<bool>,
    /// The factorization of T kept for each mode (continued steps while `keep`).
    factors: std::cell::RefCell<Vec<Option<super::continuation::Factor>>>,
    /// Continued steps start from [`History::shapes`]' extrapolated shapes (large models'
    /// sweeps; else from the previous shapes).
    predict: bool,
    /// The last steps' states, for the predictor.
    history: std::cell::RefCell<History>,
}

impl<'a> Tracker<'a> {
    /// A tracker of `system`'s roots with `realization`, allowed `budget` extra speeds.
    fn new(
        system: &'a AeroelasticSystem,
        realization: &'a Realization,
        budget: usize,
    ) -> Result<Self, StabilityError> {
        Ok(Tracker {
            system,
            realization,
            omega_ref: system.frequency_scale()?,
            hysteretic: system.structure().has_hysteretic_damping(),
            refinements: 0,
            budget,
            ambiguous: Vec::new(),
            continued: false,
            check: false,
            fallbacks: std::cell::Cell::new(0),
            hysteretic_steps: std::cell::Cell::new(0),
            hysteretic_cap: HYSTERETIC_MAX_ITERATIONS,
            unconverged: std::cell::Cell::new((0, 0.0)),
            expansion: std::cell::OnceCell::new(),
            statistics: std::cell::Cell::new(SweepStatistics::default()),
            critical_lag: std::cell::Cell::new(false),
            keep: std::cell::Cell::new(false),
            factors: std::cell::RefCell::new(Vec::new()),
            predict: false,
            history: std::cell::RefCell::new(History::default()),
        })
    }

    /// The speed expansion of A, built on first use.
    fn expansion(&self, speed: f64) -> Result<&SpeedExpansion, StabilityError> {
        if let Some(e) = self.expansion.get() {
            return Ok(e);
        }
        let e = SpeedExpansion::new(self.system, self.realization)
            .map_err(|e| as_stability(e, speed))?;
        Ok(self.expansion.get_or_init(|| e))
    }

    fn count(&self, f: impl FnOnce(&mut SweepStatistics)) {
        let mut s = self.statistics.get();
        f(&mut s);
        self.statistics.set(s);
    }

    fn assemble(&self, speed: f64, h: Hysteretic) -> Result<StateSpace, StabilityError> {
        assemble(self.system, self.realization, speed, h)
    }

    /// The sweep's own hysteretic treatment: one matrix for all modes.
    fn sweep_hysteresis(&self) -> Hysteretic {
        if self.hysteretic {
            Hysteretic::Modal
        } else {
            Hysteretic::Omit
        }
    }

    /// Eigenvalues with `Im >= 0` (one of each conjugate pair, the real ones once) of A at
    /// `speed` and their generalized-coordinate shapes: null vectors of T(λ) for small models,
    /// faer's eigenvectors (their q block) for large ones, whose A is evaluated from the
    /// [`SpeedExpansion`] instead of assembled.
    fn candidates(&self, speed: f64, h: Hysteretic) -> Result<Vec<Candidate>, StabilityError> {
        self.count(|s| s.full_solves += 1);
        let ctx = || format!("the state-space model at U = {speed:?}");
        let n = self.system.dof();
        let small = 2 * n + self.realization.aero_states() <= FAER_ABOVE;
        let ss = if small {
            Some(self.assemble(speed, h)?)
        } else {
            None
        };
        let (values, vectors) = match &ss {
            Some(ss) => (eigenvalues_real(ss.a(), ctx)?, None),
            None => {
                let a = self
                    .expansion(speed)?
                    .a(speed, h)
                    .map_err(|e| as_stability(e, speed))?;
                let (v, u) = eigen_real(&a, ctx)?;
                (v, Some(u))
            }
        };
        let scale = values.iter().map(|z| z.norm()).fold(0.0, f64::max);
        let mut out = Vec::with_capacity(values.len() / 2 + 1);
        for (i, z) in values.iter().enumerate() {
            if z.im < -1e-12 * scale {
                continue;
            }
            let z = if z.im < 0.0 {
                Complex64::new(z.re, 0.0)
            } else {
                *z
            };
            let shape = match (&vectors, &ss) {
                (Some(u), _) => normalize_shape((0..n).map(|r| u[(n + r, i)]).collect(), n),
                (None, Some(ss)) => ss.mode_shape(z),
                (None, None) => unreachable!("a small model's state space is assembled"),
            };
            out.push(Candidate { lambda: z, shape });
        }
        Ok(out)
    }

    /// Evaluates `speed` continuing from `from` with hysteretic treatment `h`; returns the new
    /// state and whether the assignment was ambiguous. Large models continue each root and fall
    /// back to the full solve when that fails.
    fn step(
        &self,
        from: &State,
        speed: f64,
        h: Hysteretic,
    ) -> Result<(State, bool), StabilityError> {
        let out = self.step_solved(from, speed, h)?;
        if self.predict {
            self.history.borrow_mut().record(from, &out.0);
        }
        Ok(out)
    }

    /// [`Tracker::step`] without the record of the predictor's history.
    fn step_solved(
        &self,
        from: &State,
        speed: f64,
        h: Hysteretic,
    ) -> Result<(State, bool), StabilityError> {
        if self.continued && !self.critical_lag.get() {
            if let Some(s) = self.step_continued(from, speed, h)? {
                if !self.check {
                    return Ok((s, false));
                }
                if let Some(s) = self.checked(s, speed, h)? {
                    return Ok((s, false));
                }
            }
            self.fallbacks.set(self.fallbacks.get() + 1);
        }
        self.step_full(from, speed, h)
    }

    /// A continued step `s` at a check speed, against the eigenvalues of A (values only, which
    /// cost about half a solve with vectors): every continued root must be one of them (within
    /// [`CHECK_RTOL`] of its size, plus [`CHECK_ULPS`] ε‖A‖, the full solve's own accuracy),
    /// no two roots the same one. The others are the lag roots, and an unstable one makes the
    /// following steps full solves, as after [`Tracker::step_full`]. None when the check fails
    /// (the caller then solves in full, re-assigning every root).
    fn checked(
        &self,
        mut s: State,
        speed: f64,
        h: Hysteretic,
    ) -> Result<Option<State>, StabilityError> {
        self.count(|c| c.checks += 1);
        let a = self
            .expansion(speed)?
            .a(speed, h)
            .map_err(|e| as_stability(e, speed))?;
        let ctx = || format!("the state-space model at U = {speed:?} (a check)");
        let all = eigenvalues_real(&a, ctx)?;
        let scale = all.iter().map(|z| z.norm()).fold(0.0, f64::max);
        // One of each conjugate pair, as `candidates`.
        let values: Vec<Complex64> = all
            .into_iter()
            .filter(|z| z.im >= -1e-12 * scale)
            .map(|z| if z.im < 0.0 { z.conj() } else { z })
            .collect();
        let slack = CHECK_ULPS * f64::EPSILON * a.norm();
        let mut taken = vec![false; values.len()];
        for m in &s.modes {
            let Some(j) = crate::linalg::nearest(&values, m.lambda) else {
                return Ok(None);
            };
            if taken[j] || (values[j] - m.lambda).norm() > CHECK_RTOL * m.lambda.norm() + slack {
                return Ok(None);
            }
            taken[j] = true;
        }
        s.lag_roots = (0..values.len())
            .filter(|&j| !taken[j])
            .map(|j| values[j])
            .collect();
        self.critical_lag
            .set(s.lag_roots.iter().any(|z| z.re > 1e-12 * scale));
        Ok(Some(s))
    }

    /// Every tracked root continued on its n×n problem from its prediction; None when one does
    /// not converge, lands far from its prediction, changes shape or meets another.
    fn step_continued(
        &self,
        from: &State,
        speed: f64,
        h: Hysteretic,
    ) -> Result<Option<State>, StabilityError> {
        let du = speed - from.speed;
        let parts = super::continuation::TParts::from_expansion(self.expansion(speed)?, speed, h)
            .map_err(|e| as_stability(e, speed))?;
        let floor = 1e-3 * self.omega_ref;
        let predicted: Vec<Complex64> =
            from.modes.iter().map(|m| m.lambda + m.slope * du).collect();
        // The shapes extrapolated from the last two states where the history has them (a
        // quadratic prediction of λ as well was measured not to pay: docs/performance.md).
        let extrapolated = if self.predict {
            self.history.borrow().shapes(from, speed)
        } else {
            None
        };
        let starts = start_pairs(from, &predicted, extrapolated.as_deref());
        let continued = if self.keep.get() {
            let mut factors = self.factors.borrow_mut();
            factors.resize(starts.len(), None);
            continue_in_parallel(&parts, &starts, &mut factors, floor)
        } else {
            continue_in_parallel(&parts, &starts, &mut vec![None; starts.len()], floor)
        };
        // A refused step is solved in full, which may assign the roots afresh: nothing kept.
        let refuse = || {
            self.factors.borrow_mut().clear();
            Ok(None)
        };
        let mut modes: Vec<ModeState> = Vec::with_capacity(from.modes.len());
        for ((m, &predicted), c) in from.modes.iter().zip(&predicted).zip(continued) {
            self.count(|s| {
                s.continued_roots += 1;
                s.continuation_iterations += c
                    .as_ref()
                    .map_or(super::continuation::MAX_ITERATIONS, |c| c.iterations);
                s.factorizations += c.as_ref().map_or(1, |c| usize::from(c.factored));
            });
            let Some(c) = c else {
                return refuse();
            };
            let size = m.lambda.norm().max(floor);
            if (c.lambda - predicted).norm() > CONTINUATION_REACH * size
                || mac(&c.shape, &m.shape) < CONTINUATION_MAC
            {
                return refuse();
            }
            // A real root stays real (its conjugate pair would be the same root).
            let lambda = if c.lambda.im < 0.0 {
                c.lambda.conj()
            } else {
                c.lambda
            };
            modes.push(ModeState {
                lambda,
                shape: c.shape,
                slope: slope(lambda, m, du, speed),
            });
        }
        let tol = 1e-8 * self.omega_ref;
        for (i, a) in modes.iter().enumerate() {
            if modes[i + 1..]
                .iter()
                .any(|b| (a.lambda - b.lambda).norm() <= tol)
            {
                return refuse();
            }
        }
        Ok(Some(State {
            speed,
            modes,
            lag_roots: Vec::new(),
        }))
    }

    /// The full eigenproblem at `speed`, its roots assigned to the modes of `from`
    /// ([`assign_roots`], then [`follow_splits`]); the roots left are the lag roots.
    fn step_full(
        &self,
        from: &State,
        speed: f64,
        h: Hysteretic,
    ) -> Result<(State, bool), StabilityError> {
        let du = speed - from.speed;
        // The roots are assigned afresh: no factorization kept for a mode carries over.
        self.factors.borrow_mut().clear();
        let cands = self.candidates(speed, h)?;
        let nm = from.modes.len();
        if cands.len() < nm {
            return Err(StabilityError::InvalidSetting {
                field: "speed".into(),
                value: speed.to_string(),
                expected: format!(
                    "{nm} structural roots (found {} roots with Im >= 0)",
                    cands.len()
                ),
            });
        }
        let floor = 1e-3 * self.omega_ref;
        let (mut pick, ambiguous) = assign_roots(from, &cands, du, floor);
        let mut taken = vec![false; cands.len()];
        for &j in &pick {
            taken[j] = true;
        }
        let mut modes: Vec<ModeState> = pick
            .iter()
            .zip(&from.modes)
            .map(|(&j, m)| ModeState {
                lambda: cands[j].lambda,
                shape: cands[j].shape.clone(),
                slope: slope(cands[j].lambda, m, du, speed),
            })
            .collect();
        let static_fraction = STATIC_FRACTION * self.omega_ref;
        let split = follow_splits(
            from,
            &cands,
            &mut modes,
            &mut pick,
            &mut taken,
            static_fraction,
            (du, speed),
        );
        let lag_roots: Vec<Complex64> = (0..cands.len())
            .filter(|&c| !taken[c])
            .map(|c| cands[c].lambda)
            .collect();
        // An unstable untracked root is critical: continuation would not see it, so the
        // following steps are solved in full until a full solve finds none.
        // (Round-off: A's eigenvalues are accurate to about 1e-16 of the largest, whose 1e-12
        // is the threshold that `candidates` already uses for conjugate pairs.)
        let scale = cands.iter().map(|c| c.lambda.norm()).fold(0.0, f64::max);
        self.critical_lag
            .set(lag_roots.iter().any(|z| z.re > 1e-12 * scale));
        Ok((
            State {
                speed,
                modes,
                lag_roots,
            },
            ambiguous && !split,
        ))
    }

    /// Advances from `from` to `target`, halving the step while the tracking is ambiguous (at
    /// most [`MAX_HALVINGS`] deep, within the budget); returns the states, the target last.
    fn advance(&mut self, from: &State, target: f64) -> Result<Vec<State>, StabilityError> {
        let min_step = (target - from.speed).abs() / f64::from(1u32 << MAX_HALVINGS);
        let h = self.sweep_hysteresis();
        let mut stack = vec![target];
        let mut out = Vec::new();
        let mut current = from.clone();
        while let Some(&u) = stack.last() {
            let (next, ambiguous) = self.step(&current, u, h)?;
            let half = 0.5 * (u - current.speed);
            if ambiguous && half.abs() >= min_step && self.refinements < self.budget {
                self.refinements += 1;
                stack.push(current.speed + half);
                continue;
            }
            if ambiguous {
                self.ambiguous.push(u);
            }
            stack.pop();
            current = next.clone();
            out.push(next);
        }
        Ok(out)
    }

    /// λ of mode `m` at `speed` from `left` with hysteretic damping matched to its own
    /// frequency (`gK/ω`, ω = |Im λ| iterated); without hysteretic damping, the plain step.
    fn matched(&self, left: &State, speed: f64, m: usize) -> Result<Complex64, StabilityError> {
        if !self.hysteretic {
            return Ok(self.step(left, speed, Hysteretic::Omit)?.0.modes[m].lambda);
        }
        let floor = 1e-3 * self.omega_ref;
        let static_root = |w: f64| w <= STATIC_FRACTION * self.omega_ref;
        let mut w = left.modes[m].lambda.im.abs();
        let mut lambda = left.modes[m].lambda;
        let mut last_change = f64::INFINITY;
        for step in 1..=self.hysteretic_cap {
            let h = if static_root(w) {
                Hysteretic::Omit
            } else {
                Hysteretic::AtFrequency(w)
            };
            lambda = self.step(left, speed, h)?.0.modes[m].lambda;
            self.hysteretic_steps.set(self.hysteretic_steps.get() + 1);
            let w_new = lambda.im.abs();
            let (change, scale) = ((w_new - w).abs(), w.max(floor));
            // A contracting iteration's change shrinks every step until it reaches round-off.
            let at_round_off = change >= last_change && change <= HYSTERETIC_NOISE_RTOL * scale;
            let done = change <= HYSTERETIC_RTOL * scale
                || at_round_off
                || (static_root(w) && static_root(w_new));
            w = w_new;
            last_change = change;
            if done {
                break;
            }
            if step == self.hysteretic_cap {
                let (count, top) = self.unconverged.get();
                self.unconverged.set((count + 1, top.max(speed)));
            }
        }
        Ok(lambda)
    }

    /// How the hysteretic matches so far ended ([`SweepStatus`]).
    fn status(&self) -> SweepStatus {
        let (matches, highest_speed) = self.unconverged.get();
        if matches == 0 {
            SweepStatus::Converged
        } else {
            SweepStatus::HystereticUnconverged {
                matches,
                cap: self.hysteretic_cap,
                highest_speed,
            }
        }
    }
}

/// A structural mode's eigenvalue at one speed, named: what [`modes_at`] returns.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CriticalMode {
    pub name: String,
    pub re: f64,
    pub im: f64,
    /// `|Im λ|` (rad/s).
    pub frequency: f64,
    /// `ζ = −Re λ/|λ|`.
    pub damping: f64,
}

/// Speeds of the ladder [`modes_at`] tracks the structural roots along: U/40, 2U/40, ..., U.
pub const MODES_LADDER: usize = 40;

/// The structural modes' eigenvalues at `speed` (finite, > 0), named, tracked from low speed
/// along [`MODES_LADDER`] speeds of a [`statespace_sweep`].
pub fn modes_at(
    system: &AeroelasticSystem,
    realization: &Realization,
    speed: f64,
) -> Result<Vec<CriticalMode>, StabilityError> {
    if !(speed.is_finite() && speed > 0.0) {
        return Err(StabilityError::InvalidSetting {
            field: "speed".into(),
            value: format!("{speed:?}"),
            expected: "a finite airspeed > 0 (model units)".into(),
        });
    }
    let speeds: Vec<f64> = (1..=MODES_LADDER)
        .map(|i| speed * i as f64 / MODES_LADDER as f64)
        .collect();
    let sweep = statespace_sweep(system, realization, &speeds, &mut |_, _| {})?;
    Ok(sweep
        .modes
        .iter()
        .filter_map(|m| {
            let p = m.points.last()?;
            Some(CriticalMode {
                name: m.name.clone(),
                re: p.eigenvalue.re,
                im: p.eigenvalue.im,
                frequency: p.frequency(),
                damping: p.damping(),
            })
        })
        .collect())
}

/// Eigenvalues of the RFA state-space model of `system` with `realization` over `speeds`
/// (ascending, positive), tracked, with flutter and divergence points. `progress(i, n)` is
/// called after each requested speed.
pub fn statespace_sweep(
    system: &AeroelasticSystem,
    realization: &Realization,
    speeds: &[f64],
    progress: &mut dyn FnMut(usize, usize),
) -> Result<EigenSweep, StabilityError> {
    statespace_sweep_with(system, realization, speeds, Solver::Auto, progress)
}

/// [`statespace_sweep`] with a choice of [`Solver`].
pub fn statespace_sweep_with(
    system: &AeroelasticSystem,
    realization: &Realization,
    speeds: &[f64],
    solver: Solver,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<EigenSweep, StabilityError> {
    let budget = REFINEMENT_BUDGET * speeds.len().max(50);
    sweep_within(system, realization, speeds, solver, budget, progress)
}

/// [`statespace_sweep_with`] allowed `budget` extra speeds for ambiguous steps.
fn sweep_within(
    system: &AeroelasticSystem,
    realization: &Realization,
    speeds: &[f64],
    solver: Solver,
    budget: usize,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<EigenSweep, StabilityError> {
    super::pk::validate_speeds(speeds)?;
    let names: Vec<String> = system
        .wind_off_modes()
        .iter()
        .map(|m| m.name.clone())
        .collect();
    let mut tracker = Tracker::new(system, realization, budget)?;
    let large = continues(
        solver,
        2 * system.dof() + realization.aero_states(),
        system.dof(),
    );
    tracker.predict = large;
    let (track, inert) = march_and_inert(&mut tracker, large, speeds, progress);
    let mut track = track?;
    let (flutter, mut warnings) =
        crossings_retracked(&mut tracker, &mut track, large, (&names, &inert), speeds)?;
    tracker.continued = large;
    for (name, _) in names.iter().zip(&inert).filter(|(_, &inert)| inert) {
        warnings.push(format!(
            "mode `{name}` has no aerodynamic coupling: its damping is the structural one and \
             no crossing of it is flutter"
        ));
    }
    let n = system.dof();
    let a0 = realization.a0().rows(0, n).into_owned();
    let (lo, hi) = (speeds[0], speeds[speeds.len() - 1]);
    let divergence =
        super::divergence::divergence_of(system.structure().stiffness(), &a0, system.density())?
            .into_iter()
            .filter(|d| d.speed >= lo && d.speed <= hi)
            .collect();
    let status = tracker.status();
    warnings.extend(status.warning());
    let Track { states, requested } = track;
    let modes = names
        .iter()
        .enumerate()
        .map(|(m, name)| TrackedMode {
            name: name.clone(),
            points: states
                .iter()
                .map(|s| ModePoint {
                    speed: s.speed,
                    eigenvalue: s.modes[m].lambda,
                })
                .collect(),
            inert: inert[m],
        })
        .collect();
    Ok(EigenSweep {
        speeds: states.iter().map(|s| s.speed).collect(),
        requested,
        modes,
        lag_roots: states.iter().map(|s| s.lag_roots.clone()).collect(),
        flutter,
        divergence,
        refinements: tracker.refinements,
        ambiguous: tracker.ambiguous,
        warnings,
        status,
        continuation_fallbacks: tracker.fallbacks.get(),
        statistics: tracker.statistics.get(),
    })
}

/// [`march`] and the modes without aerodynamic coupling (`aero_inert_modes`), which only the
/// crossings want: a large model's are found on a thread of their own while the sweep marches
/// (Q(k) at five k, 6–9 % of the 50-mode wing's sweep, docs/performance.md).
fn march_and_inert(
    tracker: &mut Tracker,
    large: bool,
    speeds: &[f64],
    progress: &mut dyn FnMut(usize, usize),
) -> (Result<Track, StabilityError>, Vec<bool>) {
    let system = tracker.system;
    let probe = super::pk::inert_probe(system);
    let inert_modes = || system.aero_inert_modes(&probe);
    if large {
        crate::parallel::join(|| march(tracker, large, speeds, progress), inert_modes)
    } else {
        (march(tracker, large, speeds, progress), inert_modes())
    }
}

/// Tracks every requested speed of `speeds` from the first state. Large models (`large`):
/// continued, checked against A's eigenvalues every [`CHECK_EVERY`] speeds, with a full solve
/// at the first (where a root at zero, a free wing's rigid body, may need the full solve's
/// assignment by shape) and at the last.
fn march(
    tracker: &mut Tracker,
    large: bool,
    speeds: &[f64],
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Track, StabilityError> {
    tracker.continued = large;
    let mut state = first_state(tracker, speeds[0])?;
    let mut track = Track::default();
    for (i, &u) in speeds.iter().enumerate() {
        tracker.continued = large && i != 0 && i + 1 != speeds.len();
        tracker.check = i % CHECK_EVERY == 0;
        track.advance(tracker, &mut state, u, true)?;
        progress(i + 1, speeds.len());
    }
    tracker.check = false;
    Ok(track)
}

/// The crossings of `track` (modes `names`, those `inert` left out) and their warnings. A sign
/// change that does not refine to a crossing is a jump between roots: the step was too coarse
/// for the tracking. It is tracked again from the step's start in [`JUMP_SUBSTEPS`] equal
/// steps, then on through the rest of `speeds` (at most [`MAX_JUMP_RETRACKS`] times).
fn crossings_retracked(
    tracker: &mut Tracker,
    track: &mut Track,
    large: bool,
    (names, inert): (&[String], &[bool]),
    speeds: &[f64],
) -> Result<(Vec<FlutterPoint>, Vec<String>), StabilityError> {
    let mut retracks = 0;
    loop {
        tracker.continued = large;
        let found = crossings(tracker, &track.states, names, inert)?;
        let Some(&i) = found.jumps.first() else {
            return Ok((found.flutter, found.warnings));
        };
        if retracks == MAX_JUMP_RETRACKS {
            return Ok((found.flutter, found.warnings));
        }
        retracks += 1;
        track.retrack(tracker, large, i, speeds)?;
    }
}

/// Whether a sweep of a model with `states` states and `dof` modes continues its eigenpairs
/// from speed to speed instead of solving each in full.
fn continues(solver: Solver, states: usize, dof: usize) -> bool {
    match solver {
        Solver::Auto => {
            states > CONTINUATION_ABOVE
                && (states as f64).powi(3) > CONTINUATION_ADVANTAGE * (dof as f64).powi(4)
        }
        Solver::Continuation => true,
        Solver::Full => false,
    }
}

/// The state at `first` (the sweep's first speed, not recorded), tracked from where the lag
/// roots are tiny and each structural root is at its in-air frequency: there each wind-off mode
/// takes the root whose shape is most like its own (and whose frequency is nearest), by an
/// optimal assignment; then a geometric ladder up to `first`.
fn first_state(tracker: &mut Tracker, first: f64) -> Result<State, StabilityError> {
    let system = tracker.system;
    let wind_off = system.wind_off_modes();
    let omega_ref = tracker.omega_ref;
    let u0 = (1e-4 * system.semichord() * omega_ref).min(0.5 * first);
    let c = tracker.candidates(u0, tracker.sweep_hysteresis())?;
    if c.len() < wind_off.len() {
        return Err(StabilityError::InvalidSetting {
            field: "speed".into(),
            value: u0.to_string(),
            expected: format!("{} structural roots at vanishing speed", wind_off.len()),
        });
    }
    let cost = DMatrix::from_fn(wind_off.len(), c.len(), |i, j| {
        let phi: Vec<Complex64> = wind_off[i]
            .shape
            .iter()
            .map(|&v| Complex64::new(v, 0.0))
            .collect();
        (1.0 - mac(&phi, &c[j].shape))
            + (c[j].lambda - Complex64::new(0.0, wind_off[i].frequency)).norm() / omega_ref
    });
    let mut state = State {
        speed: u0,
        modes: assignment(&cost)
            .iter()
            .map(|&j| ModeState {
                lambda: c[j].lambda,
                shape: c[j].shape.clone(),
                slope: Complex64::new(0.0, 0.0),
            })
            .collect(),
        lag_roots: Vec::new(),
    };
    const LADDER: usize = 24;
    for i in 1..=LADDER {
        let u = u0 * (first / u0).powf(i as f64 / LADDER as f64);
        if u >= first * (1.0 - 1e-6) {
            break;
        }
        if let Some(s) = tracker.advance(&state, u)?.pop() {
            state = s;
        }
    }
    Ok(state)
}

/// The speeds a sweep has tracked, each marked when it is a requested speed (not a step the
/// tracker added).
#[derive(Default)]
struct Track {
    states: Vec<State>,
    requested: Vec<bool>,
}

impl Track {
    /// Tracks from `state` to `u` (through any steps the tracker adds), the last marked
    /// requested when `asked`; `state` becomes the last one.
    fn advance(
        &mut self,
        tracker: &mut Tracker,
        state: &mut State,
        u: f64,
        asked: bool,
    ) -> Result<(), StabilityError> {
        tracker.keep.set(true);
        let seq = tracker.advance(state, u);
        tracker.keep.set(false);
        let seq = seq?;
        let count = seq.len();
        for (k, s) in seq.into_iter().enumerate() {
            self.requested.push(k + 1 == count && asked);
            self.states.push(s);
        }
        if let Some(s) = self.states.last() {
            *state = s.clone();
        }
        Ok(())
    }

    /// Tracks again from state `i` to the next in [`JUMP_SUBSTEPS`] equal steps, then on through
    /// the rest of `speeds`.
    fn retrack(
        &mut self,
        tracker: &mut Tracker,
        large: bool,
        i: usize,
        speeds: &[f64],
    ) -> Result<(), StabilityError> {
        let (from, to) = (self.states[i].clone(), self.states[i + 1].speed);
        let to_requested = self.requested[i + 1];
        self.states.truncate(i + 1);
        self.requested.truncate(i + 1);
        let mut state = from.clone();
        let rest = speeds.iter().copied().filter(|&u| u > to * (1.0 + 1e-12));
        let fine = (1..=JUMP_SUBSTEPS)
            .map(|j| from.speed + (to - from.speed) * j as f64 / JUMP_SUBSTEPS as f64);
        for (j, u) in fine.chain(rest).enumerate() {
            tracker.continued = large && j % CHECK_EVERY != 0;
            let asked = match (j + 1).cmp(&JUMP_SUBSTEPS) {
                std::cmp::Ordering::Less => false,
                std::cmp::Ordering::Equal => to_requested,
                std::cmp::Ordering::Greater => true,
            };
            self.advance(tracker, &mut state, u, asked)?;
        }
        Ok(())
    }
}

/// Sign changes of `Re λ` of each coupled mode between consecutive kept speeds, refined and
/// checked.
fn crossings(
    tracker: &Tracker,
    states: &[State],
    names: &[String],
    inert: &[bool],
) -> Result<Crossings, StabilityError> {
    let omega_ref = tracker.omega_ref;
    let b = tracker.system.semichord();
    let mut flutter = Vec::new();
    let mut warnings = Vec::new();
    let mut jumps = Vec::new();
    for (m, name) in names.iter().enumerate() {
        if inert[m] {
            continue;
        }
        let changes = if tracker.hysteretic {
            matched_sign_changes(tracker, states, m)?
        } else {
            modal_sign_changes(states, m)
        };
        for (i, f0, f1) in changes {
            let (s0, s1) = (&states[i], &states[i + 1]);
            let (l0, l1) = (s0.modes[m].lambda, s1.modes[m].lambda);
            if l0.im.abs().max(l1.im.abs()) <= STATIC_FRACTION * omega_ref {
                continue; // a real root through zero: divergence, found from the pencil
            }
            let root = |u: f64| tracker.matched(s0, u, m).map(|l| (l, l.im.abs() * b / u));
            let ends = ((s0.speed, f0), (s1.speed, f1));
            let (u, refined) = refine_crossing("the sweep", name, ends.0, ends.1, omega_ref, root)?;
            if flutter
                .iter()
                .any(|p: &FlutterPoint| p.mode == *name && (p.speed - u).abs() <= 1e-9 * u)
            {
                continue; // the neighbouring interval's sign change found the same crossing
            }
            match refined {
                Refined::Flutter(point) => flutter.push(point),
                Refined::Static => {}
                Refined::Jump(warning) => {
                    warnings.push(warning);
                    jumps.push(i);
                }
            }
        }
    }
    flutter.sort_by(|a, b| a.speed.total_cmp(&b.speed));
    jumps.sort_unstable();
    Ok(Crossings {
        flutter,
        warnings,
        jumps,
    })
}

/// The steps `i` (with Re λ at both ends) where mode `m`'s damping changes sign, without
/// hysteretic damping (the sweep's own roots).
fn modal_sign_changes(states: &[State], m: usize) -> Vec<(usize, f64, f64)> {
    states
        .windows(2)
        .enumerate()
        .filter_map(|(i, w)| {
            let (l0, l1) = (w[0].modes[m].lambda, w[1].modes[m].lambda);
            let zeta = super::damping_ratio(l0)
                .abs()
                .max(super::damping_ratio(l1).abs());
            ((l0.re > 0.0) != (l1.re > 0.0) && zeta > ZETA_NOISE).then_some((i, l0.re, l1.re))
        })
        .collect()
}

/// With hysteretic damping a crossing is where the *matched* damping (gK/ω at the mode's own
/// frequency, exactly p-k's and the determinant's igK there) changes sign, whatever the grid:
/// the sweep's modal form (`g ω_i` on each wind-off mode) differs from it by
/// `g/2 · |ω_i/ω − ω/ω_i|`-ish, so the matched damping is computed at every speed where the
/// modal damping ratio is within [`MATCHED_WINDOW`]`· g` of zero (and at its neighbours);
/// elsewhere both have the same sign. Sign changes of the modal form alone (which once made
/// the crossings depend on the grid: HA145A flutters at 169.41 ft/s on the default grid, and
/// not at all on 150:190:0.25) are not crossings.
fn matched_sign_changes(
    tracker: &Tracker,
    states: &[State],
    m: usize,
) -> Result<Vec<(usize, f64, f64)>, StabilityError> {
    let g = tracker.system.structure().hysteretic_g_max();
    let near: Vec<bool> = states
        .iter()
        .map(|s| super::damping_ratio(s.modes[m].lambda).abs() <= MATCHED_WINDOW * g)
        .collect();
    let mut re: Vec<Option<f64>> = vec![None; states.len()];
    for i in 0..states.len() {
        let wanted = near[i] || (i > 0 && near[i - 1]) || near.get(i + 1).copied().unwrap_or(false);
        if wanted {
            re[i] = Some(tracker.matched(&states[i], states[i].speed, m)?.re);
        }
    }
    Ok((0..states.len().saturating_sub(1))
        .filter_map(|i| match (re[i], re[i + 1]) {
            (Some(a), Some(b)) if (a > 0.0) != (b > 0.0) => Some((i, a, b)),
            _ => None,
        })
        .collect())
}

/// Modal damping ratios within this multiple of g of zero are matched ([`matched_sign_changes`]):
/// a mode at twice or half its wind-off frequency has a modal hysteretic ζ of g or g/4 against
/// the matched g/2, a difference below g; 2 leaves a factor 2.
const MATCHED_WINDOW: f64 = 2.0;

/// What [`crossings`] found: the crossings, the warnings, and the indices `i` of the steps
/// `states[i] → states[i + 1]` whose sign change was a jump between roots.
struct Crossings {
    flutter: Vec<FlutterPoint>,
    warnings: Vec<String>,
    jumps: Vec<usize>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coarse(name: &str) -> (crate::Model, Vec<f64>) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("models")
            .join(format!("{name}.json"));
        let model = crate::Model::from_path(&path).expect("a shipped model");
        let speeds: Vec<f64> = (0..10).map(|i| 1.0 + 40.0 * i as f64).collect();
        (model, speeds)
    }

    /// A state at `speed` of one mode with the shape `e^{iθ}(a + U b)` (a, b real) and a root
    /// that tells the states apart.
    fn linear_shape_state(speed: f64, theta: f64) -> State {
        let (a, b) = ([1.0, -0.5, 0.25], [0.1, 0.3, -0.2]);
        let turn = Complex64::from_polar(1.0, theta);
        State {
            speed,
            modes: vec![ModeState {
                lambda: Complex64::new(-speed, 10.0 + speed),
                shape: (0..3).map(|i| turn * (a[i] + speed * b[i])).collect(),
                slope: Complex64::new(0.0, 0.0),
            }],
            lag_roots: Vec::new(),
        }
    }

    /// The history's shapes: a shape linear in U whose phase turns arbitrarily from state to
    /// state is extrapolated exactly (to round-off) in the newest state's phase; a halved step
    /// cuts the chain back to the state it leaves from; a step more than PREDICTOR_STEP_RATIO
    /// times the last one, or from a state not in the chain, gets no extrapolation.
    #[test]
    fn the_history_extrapolates_shapes_in_phase() {
        const ROUND_OFF: f64 = 1e-14;
        let close = |x: &[Complex64], y: &[Complex64]| {
            x.iter().zip(y).all(|(p, q)| (p - q).norm() <= ROUND_OFF)
        };
        let (s0, s1) = (linear_shape_state(1.0, 0.3), linear_shape_state(1.2, -2.0));
        let mut h = History::default();
        h.record(&s0, &s1);
        let want = linear_shape_state(1.4, -2.0);
        let got = h.shapes(&s1, 1.4).expect("two states");
        assert!(close(&got[0], &want.modes[0].shape), "{got:?}");
        // Without the phase turned, the extrapolation would be far off.
        assert!(!close(&s1.modes[0].shape, &want.modes[0].shape));
        assert!(h
            .shapes(&s1, 1.2 + 0.2 * PREDICTOR_STEP_RATIO * 1.01)
            .is_none());
        assert!(h.shapes(&s0, 1.4).is_none(), "not the chain's last state");
        // A halved step: 1.0 → 1.2 refused, 1.0 → 1.1 taken; the next extrapolates from 1.0.
        let half = linear_shape_state(1.1, 1.0);
        h.record(&s0, &half);
        let got = h.shapes(&half, 1.2).expect("the chain cut back to 1.0");
        assert!(close(&got[0], &linear_shape_state(1.2, 1.0).modes[0].shape));
        // A state from elsewhere starts the chain afresh: nothing to extrapolate from.
        let other = linear_shape_state(5.0, 0.0);
        h.record(&other, &s1);
        assert!(
            h.shapes(&s1, 1.4).is_none(),
            "s1 reached from 5.0: a backward step"
        );
    }

    /// A sweep 40 m/s apart on Dimitriadis' wing has ambiguous steps, which the default budget
    /// refines (6 extra speeds, nothing left ambiguous). With no budget the same sweep still
    /// finishes: the steps are taken unrefined and listed as ambiguous, and the crossings found
    /// are still refined and checked (the same flutter speed, to the refinement's 1e-12).
    #[test]
    fn an_exhausted_refinement_budget_is_reported_not_fatal() {
        let (model, speeds) = coarse("dimitriadis_book");
        let fit = model.fit_rfa().unwrap();
        let full = sweep_within(
            model.system(),
            &fit.realization,
            &speeds,
            Solver::Auto,
            REFINEMENT_BUDGET * 50,
            &mut |_, _| {},
        )
        .unwrap();
        assert!(
            full.refinements > 0 && full.ambiguous.is_empty(),
            "{full:?}"
        );
        let none = sweep_within(
            model.system(),
            &fit.realization,
            &speeds,
            Solver::Auto,
            0,
            &mut |_, _| {},
        )
        .unwrap();
        assert_eq!(none.refinements, 0);
        assert!(!none.ambiguous.is_empty());
        let (a, b) = (&full.flutter[0], &none.flutter[0]);
        assert!((a.speed / b.speed - 1.0).abs() < 1e-10, "{a:?} vs {b:?}");
    }

    /// Matching a mode's hysteretic frequency (g K/ω at its own ω) is a fixed-point iteration
    /// that contracts fast (g = 0.03). From the state at half the sweep's top speed, each mode's
    /// match at 1 % above stops after a few steps, on a fixed point: one more step at its own
    /// frequency moves λ by round-off. On HA145A (2 DOF) that is 1e-15; on Goland's wing, with
    /// g = 0.03 added, the eigensolver's round-off is larger (see HYSTERETIC_NOISE_RTOL), and
    /// before the match stopped at round-off, each of the 50-mode wing's matches ran all 100 steps.
    #[test]
    fn hysteretic_matching_stops_once_converged() {
        let (ha145a, _) = coarse("ha145a_cg45");
        // Steps and residuals: twice and about 10x those measured (7 and 1.6e-15).
        matching_converges(&ha145a, 1, 14, 2e-14);
        // 8 and 8.1e-13 measured (18 steps and 1.2e-12 before the round-off stop).
        matching_converges(&wing_with_g("goland"), 1, 16, 8e-12);
        // Every 7th mode (8 of 50): 9 and 4.4e-10 measured (100 steps each before).
        matching_converges(&wing_with_g("goland_50modes"), 7, 18, 5e-9);
    }

    /// A shipped wing model with hysteretic damping g = 0.03.
    fn wing_with_g(name: &str) -> crate::Model {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("models")
            .join(format!("{name}.json"));
        let mut model: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        model["wing"]["g"] = serde_json::Value::from(0.03);
        crate::Model::from_json_str(&model.to_string(), &path).unwrap()
    }

    /// Every `every`-th mode's hysteretic match at 1.01 U (U half the sweep's top) takes at most
    /// `max_steps` (of HYSTERETIC_MAX_ITERATIONS) and ends on a fixed point to `rtol`.
    fn matching_converges(model: &crate::Model, every: usize, max_steps: usize, rtol: f64) {
        let fit = model.fit_rfa().unwrap();
        let mut tracker = Tracker::new(model.system(), &fit.realization, 0).unwrap();
        assert!(tracker.hysteretic);
        let u = 0.5 * model.sweep().stop();
        let state = first_state(&mut tracker, u).unwrap();
        let (mut most, mut worst) = (0, 0.0_f64);
        for m in (0..state.modes.len()).step_by(every) {
            tracker.hysteretic_steps.set(0);
            let lambda = tracker.matched(&state, 1.01 * u, m).unwrap();
            let steps = tracker.hysteretic_steps.get();
            most = most.max(steps);
            if lambda.im.abs() <= STATIC_FRACTION * tracker.omega_ref {
                continue; // a static root: no hysteretic damping to match
            }
            let again = tracker
                .step(&state, 1.01 * u, Hysteretic::AtFrequency(lambda.im.abs()))
                .unwrap()
                .0
                .modes[m]
                .lambda;
            worst = worst.max((again - lambda).norm() / lambda.norm());
        }
        eprintln!(
            "{}: hysteretic matching: at most {most} steps, fixed-point residual {worst:.2e}",
            model.name()
        );
        assert!(most <= max_steps, "{}: {most} steps", model.name());
        assert!(worst <= rtol, "{}: {worst:.2e}", model.name());
        assert_eq!(tracker.status(), SweepStatus::Converged, "{}", model.name());
    }

    /// A hysteretic match that reaches its cap unconverged is counted, and the sweep says so
    /// (HA145A with CG 45 %, the cap cut to 1 step: every match of an oscillatory mode stops
    /// there).
    #[test]
    fn an_unconverged_hysteretic_match_is_reported() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/ha145a_cg45.json");
        let model = crate::Model::from_path(&path).unwrap();
        let fit = model.fit_rfa().unwrap();
        let mut tracker = Tracker::new(model.system(), &fit.realization, 0).unwrap();
        assert!(tracker.hysteretic);
        let u = 0.5 * model.sweep().stop();
        let state = first_state(&mut tracker, u).unwrap();
        tracker.hysteretic_cap = 1;
        for m in 0..state.modes.len() {
            tracker.matched(&state, 1.01 * u, m).unwrap();
        }
        let (count, top) = tracker.unconverged.get();
        assert_eq!(count, state.modes.len());
        assert_eq!(top.to_bits(), (1.01 * u).to_bits(), "{top}"); // the very speed matched
        let status = tracker.status();
        assert_eq!(
            status,
            SweepStatus::HystereticUnconverged {
                matches: count,
                cap: 1,
                highest_speed: top
            }
        );
        // The warning is the status's text, byte for byte the one the sweep listed as a string
        // before it had a status (the binaries' output is unchanged).
        let w = status.warning().unwrap();
        assert_eq!(
            w,
            format!(
                "{count} hysteretic frequency match(es) did not converge within 1 steps (the \
                 highest at U = {top}); their roots are the last iterate, and their damping is \
                 approximate"
            )
        );
    }

    /// The solver rule: Roger's 50-mode wing (300 states) continues; a minimum-state model of 60
    /// modes (120 states, N³/n⁴ = 0.11 < 1.2) and anything up to CONTINUATION_ABOVE states solve
    /// in full; an explicit choice is obeyed.
    #[test]
    fn large_models_continue_where_it_pays() {
        assert!(continues(Solver::Auto, 300, 50));
        assert!(!continues(Solver::Auto, 120, 60));
        assert!(!continues(Solver::Auto, CONTINUATION_ABOVE, 1));
        assert!(continues(Solver::Auto, CONTINUATION_ABOVE + 1, 1));
        assert!(continues(Solver::Continuation, 12, 2));
        assert!(!continues(Solver::Full, 300, 50));
    }

    /// A continued root that lands farther than CONTINUATION_REACH of its size from its
    /// prediction is refused (the step falls back to the full solve), even when it is the same
    /// root with the same shape: a prediction that far off means the step was too long for the
    /// slope. Goland's wing at half its sweep, 0.1 % steps: with each prediction right every root
    /// is accepted; with one prediction moved by twice the reach (Newton still returns to the
    /// root, same shape) the step is refused.
    #[test]
    fn a_continued_root_far_from_its_prediction_is_refused() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/goland.json");
        let model = crate::Model::from_path(&path).unwrap();
        let fit = model.fit_rfa().unwrap();
        let mut tracker = Tracker::new(model.system(), &fit.realization, 0).unwrap();
        let h = tracker.sweep_hysteresis();
        let u = 0.5 * model.sweep().stop();
        let state = first_state(&mut tracker, u).unwrap();
        let (next, _) = tracker.step(&state, 1.001 * u, h).unwrap();
        let (to, du) = (1.002 * u, 0.001 * u);
        assert!(tracker.step_continued(&next, to, h).unwrap().is_some());
        for m in 0..next.modes.len() {
            let mut off = next.clone();
            let size = off.modes[m].lambda.norm().max(1e-3 * tracker.omega_ref);
            off.modes[m].slope += Complex64::new(2.0 * CONTINUATION_REACH * size / du, 0.0);
            assert!(
                tracker.step_continued(&off, to, h).unwrap().is_none(),
                "mode {m}"
            );
        }
    }

    /// A sign change whose refinement fails its residual is a jump between roots, not flutter:
    /// a sweep of Dimitriadis' wing 8 m/s apart (10 % of its range), with no budget to refine
    /// ambiguous steps, tracked plunge onto another root between 48.8 and 56.8 m/s (the
    /// refinement left Re λ = 7.2 1/s) and reported a warning instead of the flutter at 50.18
    /// m/s. The step is now tracked again in JUMP_SUBSTEPS equal steps, and the coarse sweep finds
    /// the fine sweep's flutter point (the model's own 0.5 m/s grid) to the refinement's 1e-12.
    #[test]
    fn a_jump_between_roots_is_tracked_again_finer() {
        const SAME_RTOL: f64 = 1e-10;
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/dimitriadis_book.json");
        let model = crate::Model::from_path(&path).unwrap();
        let fit = model.fit_rfa().unwrap();
        let top = model.sweep().stop();
        let coarse: Vec<f64> = (0..)
            .map(|i| 0.01 * top + 0.1 * top * i as f64)
            .take_while(|u| *u <= 2.0 * top)
            .collect();
        let run = |speeds: &[f64], budget: usize| {
            sweep_within(
                model.system(),
                &fit.realization,
                speeds,
                Solver::Auto,
                budget,
                &mut |_, _| {},
            )
            .unwrap()
        };
        let starved = run(&coarse, 0);
        assert!(starved.warnings.is_empty(), "{:?}", starved.warnings);
        let fine = run(&model.sweep().speeds(), REFINEMENT_BUDGET * 50);
        let (a, b) = (&starved.flutter[0], &fine.flutter[0]);
        assert_eq!(a.mode, b.mode);
        assert!(
            (a.speed / b.speed - 1.0).abs() < SAME_RTOL,
            "{a:?} vs {b:?}"
        );
        // The requested speeds are still the ones asked for.
        let asked: Vec<f64> = starved
            .speeds
            .iter()
            .zip(&starved.requested)
            .filter(|(_, r)| **r)
            .map(|(u, _)| *u)
            .collect();
        assert_eq!(asked, coarse);
    }
}
