//! Eigenvalues of the RFA state-space model versus airspeed, with mode tracking.
//!
//! At each speed the eigenvalues λ of `A` split into structural modes (tracked, n of them, each
//! represented by its root with `Im λ >= 0`) and aerodynamic lag roots (real, near −(U/b)γ_j).
//! Tracking starts at a speed so low that every structural root sits at its in-air frequency and
//! follows each mode by the cost `(1 − MAC) + |λ − λ_pred|/|λ_prev|`, MAC being the modal
//! assurance criterion of the generalized-coordinate shapes and `λ_pred` the linear
//! extrapolation from the previous step. Where the best candidate is not clearly better than the
//! second (cost ratio above [`AMBIGUITY_RATIO`]) the step is halved, up to
//! [`MAX_REFINEMENTS`] times. Frequency `|Im λ|`, damping ratio `ζ = −Re λ/|λ|`, `g = 2ζ`.
//!
//! Flutter: a structural mode's `Re λ` changes sign (refined to
//! [`super::CROSSING_RTOL`]); divergence: `det(K − ½ρU²A0)` changes sign (a real
//! eigenvalue through zero). With hysteretic damping each mode's `gK/ω_g` is matched to its own
//! frequency (`ω_g = Im λ`, iterated), so at a crossing it is exactly `igK`, as in the
//! determinant.

use num_complex::Complex64;

use super::{bracketed_root, DivergencePoint, FlutterPoint, CROSSING_RTOL};
use crate::error::StabilityError;
use crate::linalg::eigenvalues_real;
use crate::model::Model;
use crate::rfa::RationalApprox;
use crate::statespace::{mac, StateSpace};

/// A step is refined when the best candidate's cost exceeds this fraction of the second best's.
pub const AMBIGUITY_RATIO: f64 = 0.5;
/// Halvings allowed per requested step.
pub const MAX_REFINEMENTS: u32 = 10;
/// Fixed-point iterations for the hysteretic frequency; it converges like p-k's k matching.
const HYSTERETIC_MAX_ITERATIONS: usize = 100;
/// Convergence of the hysteretic frequency (relative), as p-k's matched k.
const HYSTERETIC_RTOL: f64 = 1e-13;
/// A root with `|Im λ|` below this fraction of the highest in-air frequency is static.
const STATIC_FRACTION: f64 = 1e-6;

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
    /// The wind-off mode it starts from ("plunge", "pitch").
    pub name: String,
    /// One point per entry of [`EigenSweep::speeds`].
    pub points: Vec<ModePoint>,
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
    /// Speeds where tracking stayed ambiguous after [`MAX_REFINEMENTS`] halvings.
    pub ambiguous: Vec<f64>,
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

struct Tracker<'a> {
    model: &'a Model,
    approx: &'a RationalApprox,
    omega_ref: f64,
    refinements: usize,
    ambiguous: Vec<f64>,
}

struct Candidate {
    lambda: Complex64,
    shape: Vec<Complex64>,
}

/// Eigenvalues with `Im >= 0` (one of each conjugate pair, the real ones once) and shapes.
fn candidates(ss: &StateSpace) -> Result<Vec<Candidate>, StabilityError> {
    let speed = ss.speed;
    let eig = eigenvalues_real(ss.a.clone(), || {
        format!("the state-space model at U = {speed:?}")
    })?;
    let scale = eig.iter().map(|z| z.norm()).fold(0.0, f64::max);
    Ok(eig
        .into_iter()
        .filter(|z| z.im >= -1e-12 * scale)
        .map(|z| {
            let z = if z.im < 0.0 {
                Complex64::new(z.re, 0.0)
            } else {
                z
            };
            Candidate {
                lambda: z,
                shape: ss.mode_shape(z),
            }
        })
        .collect())
}

/// The candidate of least cost for `mode`, and whether the choice is ambiguous.
fn best_candidate(
    mode: &ModeState,
    predicted: Complex64,
    cands: &[Candidate],
    floor: f64,
) -> (usize, bool) {
    let mut costs: Vec<(f64, usize)> = cands
        .iter()
        .enumerate()
        .map(|(j, c)| (cost(mode, predicted, c, floor), j))
        .collect();
    costs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let ambiguous = costs.len() > 1 && costs[0].0 > AMBIGUITY_RATIO * costs[1].0;
    (costs[0].1, ambiguous)
}

fn cost(mode: &ModeState, predicted: Complex64, c: &Candidate, floor: f64) -> f64 {
    (1.0 - mac(&mode.shape, &c.shape))
        + (c.lambda - predicted).norm() / mode.lambda.norm().max(floor)
}

impl Tracker<'_> {
    fn assemble(&self, speed: f64, omega_g: Option<f64>) -> Result<StateSpace, StabilityError> {
        StateSpace::assemble(self.model, self.approx, speed, omega_g).map_err(|e| match e {
            crate::error::StateSpaceError::Linalg(l) => StabilityError::Linalg(l),
            other => StabilityError::InvalidSetting {
                field: "speed".into(),
                value: speed.to_string(),
                expected: other.to_string(),
            },
        })
    }

    /// Evaluates `speed` continuing from `from`; returns the new state and whether the
    /// assignment was ambiguous.
    fn step(&self, from: &State, speed: f64) -> Result<(State, bool), StabilityError> {
        let du = speed - from.speed;
        let floor = 1e-3 * self.omega_ref;
        let predicted: Vec<Complex64> =
            from.modes.iter().map(|m| m.lambda + m.slope * du).collect();
        let hysteretic = self.model.structure.hysteretic_g > 0.0;
        let mut ambiguous = vec![false; from.modes.len()];
        let mut modes = Vec::with_capacity(from.modes.len());
        let mut used: Vec<Complex64> = Vec::new();
        let mut all_candidates: Vec<Candidate> = Vec::new();
        if !hysteretic {
            let cands = candidates(&self.assemble(speed, None)?)?;
            // Greedy assignment by cost over all (mode, candidate) pairs.
            let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
            for (i, m) in from.modes.iter().enumerate() {
                let mut costs: Vec<(f64, usize)> = cands
                    .iter()
                    .enumerate()
                    .map(|(j, c)| (cost(m, predicted[i], c, floor), j))
                    .collect();
                costs.sort_by(|a, b| a.0.total_cmp(&b.0));
                if costs.len() > 1 && costs[0].0 > AMBIGUITY_RATIO * costs[1].0 {
                    ambiguous[i] = true;
                }
                pairs.extend(costs.into_iter().map(|(c, j)| (c, i, j)));
            }
            pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut pick = vec![usize::MAX; from.modes.len()];
            let mut taken = vec![false; cands.len()];
            for (_, i, j) in pairs {
                if pick[i] == usize::MAX && !taken[j] {
                    pick[i] = j;
                    taken[j] = true;
                }
            }
            for (i, &j) in pick.iter().enumerate() {
                let c = &cands[j];
                modes.push(ModeState {
                    lambda: c.lambda,
                    shape: c.shape.clone(),
                    slope: if du != 0.0 {
                        (c.lambda - from.modes[i].lambda) / du
                    } else {
                        from.modes[i].slope
                    },
                });
                used.push(c.lambda);
            }
            all_candidates = cands;
        } else {
            let static_root = |w: f64| w <= STATIC_FRACTION * self.omega_ref;
            for (i, m) in from.modes.iter().enumerate() {
                let mut w = predicted[i].im.abs();
                let mut result = None;
                for _ in 0..HYSTERETIC_MAX_ITERATIONS {
                    let omega_g = (!static_root(w)).then_some(w);
                    let cands = candidates(&self.assemble(speed, omega_g)?)?;
                    let (best, amb) = best_candidate(m, predicted[i], &cands, floor);
                    let w_new = cands[best].lambda.im.abs();
                    let done = (w_new - w).abs() <= HYSTERETIC_RTOL * w.max(floor)
                        || (static_root(w) && static_root(w_new));
                    w = w_new;
                    result = Some((best, amb, cands));
                    if done {
                        break;
                    }
                }
                let (best, amb, cands) = result.expect("at least one iteration");
                ambiguous[i] = amb;
                let c = &cands[best];
                modes.push(ModeState {
                    lambda: c.lambda,
                    shape: c.shape.clone(),
                    slope: if du != 0.0 {
                        (c.lambda - m.lambda) / du
                    } else {
                        m.slope
                    },
                });
                used.push(c.lambda);
                if i == 0 {
                    all_candidates = cands;
                }
            }
        }
        // A complex pair that reaches the real axis splits into two real roots, both equally
        // good continuations (an exceptional point, not an ambiguity to refine): the mode
        // follows the more unstable one, so that its damping shows a static instability.
        let is_static = |z: Complex64| z.im.abs() <= STATIC_FRACTION * self.omega_ref;
        for (i, mode) in modes.iter_mut().enumerate() {
            let prev = from.modes[i].lambda;
            if !is_static(mode.lambda) || is_static(prev) {
                continue;
            }
            ambiguous[i] = false;
            let reach = 2.0 * prev.im.abs() + (mode.lambda - prev).norm();
            let partner = all_candidates
                .iter()
                .filter(|c| {
                    is_static(c.lambda)
                        && c.lambda.re > mode.lambda.re
                        && (c.lambda - mode.lambda).norm() <= reach
                        && !used
                            .iter()
                            .any(|u| (u - c.lambda).norm() <= 1e-12 * c.lambda.norm())
                })
                .max_by(|a, b| a.lambda.re.total_cmp(&b.lambda.re));
            if let Some(c) = partner {
                if let Some(u) = used.iter_mut().find(|u| **u == mode.lambda) {
                    *u = c.lambda;
                }
                mode.lambda = c.lambda;
                mode.shape = c.shape.clone();
                mode.slope = if du != 0.0 {
                    (c.lambda - prev) / du
                } else {
                    mode.slope
                };
            }
        }
        let ambiguous = ambiguous.iter().any(|a| *a);
        let lag_roots = all_candidates
            .iter()
            .map(|c| c.lambda)
            .filter(|z| {
                !used
                    .iter()
                    .any(|u| (u - z).norm() <= 1e-9 * z.norm().max(floor))
            })
            .collect();
        Ok((
            State {
                speed,
                modes,
                lag_roots,
            },
            ambiguous,
        ))
    }

    /// Advances from `from` to `speed`, halving the step while the tracking is ambiguous.
    fn advance(
        &mut self,
        from: &State,
        speed: f64,
        depth: u32,
    ) -> Result<Vec<State>, StabilityError> {
        let (next, ambiguous) = self.step(from, speed)?;
        if !ambiguous {
            return Ok(vec![next]);
        }
        if depth >= MAX_REFINEMENTS {
            self.ambiguous.push(speed);
            return Ok(vec![next]);
        }
        self.refinements += 1;
        let mid = 0.5 * (from.speed + speed);
        let mut out = self.advance(from, mid, depth + 1)?;
        let last = out.last().cloned().expect("non-empty");
        out.extend(self.advance(&last, speed, depth + 1)?);
        Ok(out)
    }
}

/// Eigenvalues of the RFA state-space model of `model` with `approx` over `speeds` (ascending,
/// positive), tracked, with flutter and divergence points. `progress(i, n)` is called after each
/// requested speed.
pub fn statespace_sweep(
    model: &Model,
    approx: &RationalApprox,
    speeds: &[f64],
    progress: &mut dyn FnMut(usize, usize),
) -> Result<EigenSweep, StabilityError> {
    super::pk::validate_speeds(speeds)?;
    let wind_off = model.structure.wind_off_modes()?;
    let names: Vec<String> = wind_off.iter().map(|m| m.name.clone()).collect();
    let omega_ref = wind_off.iter().map(|m| m.frequency).fold(0.0, f64::max);
    let mut tracker = Tracker {
        model,
        approx,
        omega_ref,
        refinements: 0,
        ambiguous: Vec::new(),
    };
    // Start where the lag roots are tiny and each structural root is at its in-air frequency:
    // pick the n candidates with the largest Im λ, in increasing frequency = wind-off order.
    let b = model.semichord();
    let u0 = (1e-4 * b * omega_ref).min(0.5 * speeds[0]);
    let start_state = {
        let hysteretic = model.structure.hysteretic_g > 0.0;
        let ss = tracker.assemble(u0, hysteretic.then_some(wind_off[0].frequency))?;
        let mut c = candidates(&ss)?;
        c.sort_by(|a, b| b.lambda.im.total_cmp(&a.lambda.im));
        c.truncate(names.len());
        c.reverse();
        State {
            speed: u0,
            modes: c
                .into_iter()
                .map(|c| ModeState {
                    lambda: c.lambda,
                    shape: c.shape,
                    slope: Complex64::new(0.0, 0.0),
                })
                .collect(),
            lag_roots: Vec::new(),
        }
    };
    // Ladder up to the first requested speed (geometric, not recorded).
    let mut state = start_state;
    let ladder = 24;
    for i in 1..=ladder {
        let u = u0 * (speeds[0] / u0).powf(i as f64 / ladder as f64);
        if u >= speeds[0] {
            break;
        }
        state = tracker.advance(&state, u, 0)?.pop().expect("non-empty");
    }
    let mut states: Vec<State> = Vec::with_capacity(speeds.len());
    let mut requested = Vec::with_capacity(speeds.len());
    for (i, &u) in speeds.iter().enumerate() {
        let seq = tracker.advance(&state, u, 0)?;
        let count = seq.len();
        for (j, s) in seq.into_iter().enumerate() {
            requested.push(j + 1 == count);
            states.push(s);
        }
        state = states.last().cloned().expect("non-empty");
        progress(i + 1, speeds.len());
    }

    // Flutter: sign changes of Re λ of a tracked mode between consecutive kept speeds.
    let mut flutter = Vec::new();
    for (m, name) in names.iter().enumerate() {
        for w in states.windows(2) {
            let (l0, l1) = (w[0].modes[m].lambda, w[1].modes[m].lambda);
            if (l0.re > 0.0) == (l1.re > 0.0) {
                continue;
            }
            let left = &w[0];
            let at = |u: f64| -> Result<Complex64, StabilityError> {
                // Tracking from the left end of the bracket, one modes' root.
                let (s, _) = tracker.step(left, u)?;
                Ok(s.modes[m].lambda)
            };
            let u = bracketed_root(
                |u| at(u).map(|l| l.re),
                w[0].speed,
                l0.re,
                w[1].speed,
                l1.re,
                CROSSING_RTOL,
            )?;
            let l = at(u)?;
            if l.im.abs() <= STATIC_FRACTION * omega_ref {
                continue; // a real root through zero: divergence, found below
            }
            flutter.push(FlutterPoint {
                speed: u,
                frequency: l.im.abs(),
                reduced_frequency: l.im.abs() * b / u,
                mode: name.clone(),
                onset: Some(l1.re > 0.0),
            });
        }
    }
    flutter.sort_by(|a, b| a.speed.total_cmp(&b.speed));

    // Divergence: det(K − ½ρU²A0) through zero.
    let det = |u: f64| -> f64 {
        (&model.structure.stiffness - approx.a(0) * (0.5 * model.density * u * u)).determinant()
    };
    let mut divergence = Vec::new();
    for w in states.windows(2) {
        let (d0, d1) = (det(w[0].speed), det(w[1].speed));
        if (d0 > 0.0) != (d1 > 0.0) {
            let u = bracketed_root(
                |u| Ok::<f64, StabilityError>(det(u)),
                w[0].speed,
                d0,
                w[1].speed,
                d1,
                CROSSING_RTOL,
            )?;
            divergence.push(DivergencePoint { speed: u });
        }
    }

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
    })
}
