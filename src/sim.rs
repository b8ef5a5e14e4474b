//! Time integration of the state-space model, streaming every sample to a [`Recorder`].
//!
//! Two integrators:
//! - **exact**: the zero-input response is `x_{k+1} = Φ x_k` with `Φ = e^{AΔt}`; an input is
//!   interpolated linearly over each step (first-order hold), `x_{k+1} = Φx_k + Γ₀u_k +
//!   Γ₁(u_{k+1} − u_k)`, with `Φ, Γ₀, Γ₁` from one matrix exponential of
//!   `[[A, B, 0], [0, 0, I/Δt], [0, 0, 0]]·Δt`. Exact at the samples for inputs linear over a step.
//!   A step with a row of a gust table inside is held piecewise between the rows (one extra
//!   discretization per such piece). A 1-cos gust is propagated exactly instead: the state is augmented with the cosine's
//!   generator while the gust blows ([`Gust::OneMinusCosine`]).
//! - **dopri5**: ode_solvers' Dormand–Prince 5(4), restarted at every output sample so that each
//!   sample is a step end (dense output is much less accurate: measured 3e-6 at dense points against 5e-10 at step
//!   ends for rtol = atol = 1e-10) with `rtol = atol =`
//!   [`DOPRI_TOL`].
//!
//! An impulse `I` on input `i` is the initial condition `x(0+) = B_i·I` (a velocity
//! `q̇(0+) = M̄⁻¹B_f I`); a gust is the input `w(t)` (m/s, up, at the leading edge).
//!
//! A run whose amplitude `max_i w_i|y_i|` exceeds [`SimSettings::max_amplitude`] once it has
//! recorded [`SimSettings::min_record_s`] (the record a growth measurement needs), or exceeds
//! [`AMPLITUDE_CAP_FACTOR`] times the bound at any time, or stops being finite, ends with a
//! [`StopReason`]: an outcome, not an error. No sample with a non-finite number is
//! ever recorded.

use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::{DMatrix, DVector};

use crate::error::{LogError, SimError};
use crate::statespace::StateSpace;

pub mod waveform;
use waveform::Waveform;

/// Relative and absolute tolerance of Dopri5 (states are O(1e-3..1) in model units).
pub const DOPRI_TOL: f64 = 1e-10;

/// Most samples a run may have (10⁸ at 1 kHz is 28 hours; beyond that a request is a typo).
pub const MAX_SAMPLES: u64 = 100_000_000;

/// Which integrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    Exact,
    Dopri5,
}

/// A gust velocity profile w(t) at the leading edge (m/s, positive up).
#[derive(Debug, Clone, PartialEq)]
pub enum Gust {
    /// `w = (w₀/2)(1 − cos(π U t / H))` for `0 <= Ut <= 2H`, else 0 (CS/FAR 25.341).
    OneMinusCosine {
        gradient_m: f64,
        velocity_m_s: f64,
        speed: f64,
    },
    /// A table `(t, w)` with increasing t, interpolated linearly, 0 outside.
    Table { t: Vec<f64>, w: Vec<f64> },
    /// Samples `w[i]` at `t = i·dt` (a turbulence realization), interpolated linearly, 0 after
    /// the last.
    Sampled { dt: f64, w: Vec<f64> },
}

impl Gust {
    /// w(t).
    pub fn velocity(&self, t: f64) -> f64 {
        match self {
            Gust::OneMinusCosine {
                gradient_m,
                velocity_m_s,
                speed,
            } => {
                let x = speed * t;
                if (0.0..=2.0 * gradient_m).contains(&x) {
                    0.5 * velocity_m_s * (1.0 - (std::f64::consts::PI * x / gradient_m).cos())
                } else {
                    0.0
                }
            }
            Gust::Table { t: ts, w } => {
                if ts.is_empty() || t < ts[0] || t > ts[ts.len() - 1] {
                    return 0.0;
                }
                let i = ts.partition_point(|&x| x <= t).clamp(1, ts.len() - 1);
                let (t0, t1) = (ts[i - 1], ts[i]);
                if t1 > t0 {
                    // A convex combination: finite for any finite w (the difference w₁ − w₀
                    // of ±1e308 overflows).
                    let s = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
                    w[i - 1] * (1.0 - s) + w[i] * s
                } else {
                    w[i]
                }
            }
            Gust::Sampled { dt, w } => {
                let x = t / dt;
                if x.is_nan() || x < 0.0 || w.is_empty() || x > (w.len() - 1) as f64 {
                    return 0.0;
                }
                let i = (x.floor() as usize).min(w.len() - 1);
                let s = x - i as f64;
                match w.get(i + 1) {
                    Some(next) if s > 0.0 => w[i] * (1.0 - s) + next * s,
                    _ => w[i],
                }
            }
        }
    }

    /// The times in `(t0, t1)` where w(t) has a kink or a jump in a derivative (table rows, the
    /// end of a 1-cos gust): an integrator that steps across one loses its order there.
    pub fn breakpoints(&self, t0: f64, t1: f64) -> Vec<f64> {
        let inside = |t: &f64| *t > t0 && *t < t1;
        match self {
            Gust::OneMinusCosine {
                gradient_m, speed, ..
            } => [0.0, 2.0 * gradient_m / speed]
                .into_iter()
                .filter(inside)
                .collect(),
            Gust::Table { t, .. } => {
                let from = t.partition_point(|x| *x <= t0);
                t[from..].iter().take_while(|x| **x < t1).copied().collect()
            }
            Gust::Sampled { dt, w } => {
                let first = (t0 / dt).floor() as i64 + 1;
                (first..)
                    .map(|i| i as f64 * dt)
                    .take_while(|t| *t < t1)
                    .filter(|t| *t <= (w.len() as f64) * dt)
                    .collect()
            }
        }
    }

    /// [`Gust::breakpoints`] strictly inside a step `(t0, t1)`: a kink within 1e-9 of the
    /// step's length from an end is at the end (no sliver of a piece).
    pub fn breakpoints_within(&self, t0: f64, t1: f64) -> Vec<f64> {
        let eps = 1e-9 * (t1 - t0);
        self.breakpoints(t0 + eps, t1 - eps)
    }

    /// Parses a CSV gust file: one `t,w` pair per line (s, m/s), optional header line, `#`
    /// comments; times finite, >= 0 and strictly increasing; velocities finite.
    pub fn from_csv(text: &str, path: &str) -> Result<Self, SimError> {
        let (mut t, mut w) = (Vec::new(), Vec::new());
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let bad = |what: &str| SimError::GustFile {
                path: path.into(),
                line: n + 1,
                content: line.chars().take(80).collect(),
                expected: what.into(),
            };
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != 2 {
                return Err(bad("two comma-separated numbers `t,w` (s, m/s)"));
            }
            let (tv, wv) = match (fields[0].parse::<f64>(), fields[1].parse::<f64>()) {
                (Ok(a), Ok(b)) => (a, b),
                _ if t.is_empty() && n == 0 => continue, // a header line
                _ => return Err(bad("two numbers `t,w` (s, m/s)")),
            };
            if !(tv.is_finite() && tv >= 0.0) {
                return Err(bad("a finite time >= 0"));
            }
            if !wv.is_finite() {
                return Err(bad("a finite gust velocity"));
            }
            if let Some(&last) = t.last() {
                if tv <= last {
                    return Err(bad(&format!(
                        "a time greater than the previous one ({last})"
                    )));
                }
            }
            t.push(tv);
            w.push(wv);
        }
        if t.len() < 2 {
            return Err(SimError::GustFile {
                path: path.into(),
                line: 0,
                content: String::new(),
                expected: "at least two `t,w` rows".into(),
            });
        }
        Ok(Gust::Table { t, w })
    }
}

/// The excitation of a run.
#[derive(Debug, Clone, PartialEq)]
pub enum Excitation {
    /// An impulse of `magnitude` (N·s/m or N·m·s/m) on input column `input`.
    Impulse { input: usize, magnitude: f64 },
    /// A gust on the last input column (the model must be assembled with a gust).
    Gust(Gust),
    /// A commanded signal r(t) on an input the state space does not carry: `column` is its
    /// input column of B (one entry per state) and `feedthrough` its column of D (one entry
    /// per output). What `simulate --command` integrates, the actuator command being an
    /// internal input of a loop ([`crate::control::commanded_state_space`]).
    Command {
        column: DVector<f64>,
        feedthrough: DVector<f64>,
        waveform: Waveform,
    },
}

/// A run stops when its amplitude exceeds this many times [`SimSettings::max_amplitude`], even
/// before [`SimSettings::min_record_s`]: the numbers of a linear model stay exact far beyond, but
/// no longer mean anything.
pub const AMPLITUDE_CAP_FACTOR: f64 = 100.0;

/// Settings of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSettings {
    pub duration_s: f64,
    /// Output (and exact-integrator) step.
    pub dt_s: f64,
    pub integrator: Integrator,
    /// Stop when `max_i amplitude_weights[i]·|y_i|` exceeds this, once `min_record_s` is
    /// recorded (and at [`AMPLITUDE_CAP_FACTOR`] times it regardless).
    pub max_amplitude: f64,
    /// The amplitude bound stops a run only after this time (s): the record a measurement of
    /// the growth needs (0: at once).
    pub min_record_s: f64,
    /// One weight per output (0 to ignore an output).
    pub amplitude_weights: Vec<f64>,
}

impl SimSettings {
    /// Validates durations, steps and the sample count.
    pub fn validate(&self) -> Result<u64, SimError> {
        let bad = |field: &str, value: f64, expected: &str| SimError::InvalidSetting {
            field: field.into(),
            value: format!("{value:?}"),
            expected: expected.into(),
        };
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(bad(
                "duration",
                self.duration_s,
                "a finite duration > 0 (s)",
            ));
        }
        if !(self.dt_s.is_finite() && self.dt_s > 0.0) {
            return Err(bad("dt", self.dt_s, "a finite time step > 0 (s)"));
        }
        let n = (self.duration_s / self.dt_s).round();
        if n > MAX_SAMPLES as f64 {
            return Err(bad(
                "dt",
                self.dt_s,
                &format!("a step giving at most {MAX_SAMPLES} samples (duration/dt = {n:.3e})"),
            ));
        }
        if self.dt_s > self.duration_s {
            return Err(bad("dt", self.dt_s, "a step no longer than the duration"));
        }
        if !(self.max_amplitude.is_finite() && self.max_amplitude > 0.0) {
            return Err(bad(
                "max_amplitude",
                self.max_amplitude,
                "a finite bound > 0",
            ));
        }
        if !(self.min_record_s.is_finite() && self.min_record_s >= 0.0) {
            return Err(bad(
                "min_record",
                self.min_record_s,
                "a finite time >= 0 (s)",
            ));
        }
        Ok(n as u64)
    }
}

/// Why a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum StopReason {
    /// The whole duration was integrated.
    Completed,
    /// The amplitude bound was exceeded at `t_s`.
    Diverged { t_s: f64, amplitude: f64 },
    /// A state stopped being finite at `t_s` (not recorded).
    NonFinite { t_s: f64 },
    /// Interrupted (Ctrl-C, SIGTERM) at `t_s`.
    Interrupted { t_s: f64 },
}

impl StopReason {
    /// A short name: `completed`, `diverged`, `non_finite`, `interrupted`.
    pub fn name(&self) -> &'static str {
        match self {
            StopReason::Completed => "completed",
            StopReason::Diverged { .. } => "diverged",
            StopReason::NonFinite { .. } => "non_finite",
            StopReason::Interrupted { .. } => "interrupted",
        }
    }

    /// When the run stopped early; `None` when it completed.
    pub fn time_s(&self) -> Option<f64> {
        match *self {
            StopReason::Completed => None,
            StopReason::Diverged { t_s, .. }
            | StopReason::NonFinite { t_s }
            | StopReason::Interrupted { t_s } => Some(t_s),
        }
    }
}

/// One recorded sample.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    pub t_s: f64,
    pub state: &'a [f64],
    /// `y = Cx + Du`: the system's outputs (displacements, rates, loads; [`StateSpace::outputs`]).
    pub outputs: &'a [f64],
    /// Gust velocity, for gust runs.
    pub gust_m_s: Option<f64>,
}

/// Receives the samples of a run (an observer: the simulation knows nothing of files).
pub trait Recorder {
    fn record(&mut self, sample: &Sample) -> Result<(), LogError>;
}

/// Keeps every sample in memory (for tests and small runs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MemoryRecorder {
    pub t: Vec<f64>,
    pub states: Vec<Vec<f64>>,
    pub outputs: Vec<Vec<f64>>,
    pub gust: Vec<f64>,
}

impl Recorder for MemoryRecorder {
    fn record(&mut self, s: &Sample) -> Result<(), LogError> {
        self.t.push(s.t_s);
        self.states.push(s.state.to_vec());
        self.outputs.push(s.outputs.to_vec());
        self.gust.push(s.gust_m_s.unwrap_or(0.0));
        Ok(())
    }
}

/// Sends each sample to two recorders.
pub struct Tee<'a, 'b>(pub &'a mut dyn Recorder, pub &'b mut dyn Recorder);

impl Recorder for Tee<'_, '_> {
    fn record(&mut self, s: &Sample) -> Result<(), LogError> {
        self.0.record(s)?;
        self.1.record(s)
    }
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOutcome {
    pub samples: u64,
    pub t_end_s: f64,
    pub stop_reason: StopReason,
}

/// `Φ, Γ₀, Γ₁` of the first-order-hold discretization (module doc).
///
/// `Φ = e^{AΔt}`, `Γ₀ = ∫₀^Δt e^{Aσ}dσ B`, `Γ₁ = (1/Δt)∫₀^Δt e^{Aσ}(Δt − σ)dσ B`. For `A = 0`:
/// `Φ = I`, `Γ₀ = BΔt`, `Γ₁ = BΔt/2` (the trapezoid of a linear input).
///
/// ```
/// use nalgebra::DMatrix;
/// let (phi, g0, g1) = fluttersim::sim::discretize(&DMatrix::zeros(1, 1), &DMatrix::from_element(1, 1, 2.0), 0.1);
/// assert!((phi[(0, 0)] - 1.0).abs() < 1e-15);
/// assert!((g0[(0, 0)] - 0.2).abs() < 1e-15 && (g1[(0, 0)] - 0.1).abs() < 1e-15);
/// ```
///
/// ## References
/// - G. F. Franklin, J. D. Powell, M. Workman, *Digital Control of Dynamic Systems*, 3rd ed.,
///   1998, §6.3 (triangle-hold equivalent); C. Van Loan, *Computing integrals involving the
///   matrix exponential*, IEEE TAC 23 (1978).
#[allow(non_snake_case)]
pub fn discretize(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt: f64,
) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut big = DMatrix::<f64>::zeros(n + 2 * m, n + 2 * m);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    big.view_mut((0, n), (n, m)).copy_from(&(b * dt));
    for i in 0..m {
        big[(n + i, n + m + i)] = 1.0;
    }
    let e = big.exp();
    let Phi = e.view((0, 0), (n, n)).into_owned();
    let G0 = e.view((0, n), (n, m)).into_owned();
    let G1 = e.view((0, n + m), (n, m)).into_owned();
    (Phi, G0, G1)
}

/// The inputs of a run over time: the gust on the state space's last column, or a command on
/// one extra column after the state space's own.
struct Forcing<'a> {
    /// Inputs of the state space (the gust is the last of them).
    ni: usize,
    gust: Option<&'a Gust>,
    command: Option<&'a Waveform>,
}

impl Forcing<'_> {
    /// Columns of the input vector: the state space's, and the command's.
    fn width(&self) -> usize {
        self.ni + usize::from(self.command.is_some())
    }

    /// True when some input is not identically zero.
    fn active(&self) -> bool {
        self.gust.is_some() || self.command.is_some()
    }

    /// The input at `t` on the piece `[a, b]` of a step: `t` clamped to it, the command's value
    /// after a jump at `a` and before one at `b` (the gust is continuous).
    fn on_piece(&self, t: f64, (a, b): (f64, f64), u: &mut DVector<f64>) {
        let t = t.clamp(a, b);
        if let Some(g) = self.gust {
            u[self.ni - 1] = g.velocity(t);
        }
        if let Some(c) = self.command {
            u[self.ni] = if t >= b { c.left_value(b) } else { c.value(t) };
        }
    }

    /// The input vector on a piece (allocating).
    fn u(&self, t: f64, piece: (f64, f64)) -> DVector<f64> {
        let mut u = DVector::zeros(self.width());
        self.on_piece(t, piece, &mut u);
        u
    }

    /// The pieces of the step `(t0, t1)` between the inputs' kinks and jumps. A breakpoint
    /// within 1e-9 of the step's length of an end is that end: the piece then ends (or starts)
    /// at the breakpoint itself, so that a jump at a sample time whose product `k·dt` rounds
    /// past it is on the right side.
    fn pieces(&self, t0: f64, t1: f64) -> Vec<(f64, f64)> {
        let eps = 1e-9 * (t1 - t0);
        let mut inner = self
            .gust
            .map_or_else(Vec::new, |g| g.breakpoints_within(t0, t1));
        let (mut start, mut end) = (t0, t1);
        if let Some(c) = self.command {
            inner.extend(c.breakpoints_within(t0, t1));
            if let Some(b) = c.breakpoints(t0 - eps, t0 + eps).first() {
                start = *b;
            }
            if let Some(b) = c.breakpoints(t1 - eps, t1 + eps).first() {
                end = *b;
            }
            inner.sort_by(f64::total_cmp);
        }
        let mut out = Vec::with_capacity(inner.len() + 1);
        let mut from = start;
        for to in inner.into_iter().chain([end]) {
            out.push((from, to));
            from = to;
        }
        out
    }

    /// The value at the sample time `t` of a step of length `dt` (after a jump within 1e-9 of
    /// the step there), for the outputs `y = Cx + Du`.
    fn at_sample(&self, t: f64, dt: f64) -> DVector<f64> {
        let eps = 1e-9 * dt;
        let at = self
            .command
            .and_then(|c| c.breakpoints(t - eps, t + eps).first().copied())
            .unwrap_or(t);
        self.u(at, (at, f64::INFINITY))
    }
}

struct Rhs<'a> {
    a: &'a DMatrix<f64>,
    b: &'a DMatrix<f64>,
    forcing: &'a Forcing<'a>,
    piece: (f64, f64),
    u: std::cell::RefCell<DVector<f64>>,
    bounds: &'a [BoundedState],
}

impl ode_solvers::System<f64, DVector<f64>> for Rhs<'_> {
    fn system(&self, t: f64, y: &DVector<f64>, dy: &mut DVector<f64>) {
        dy.gemv(1.0, self.a, y, 0.0);
        if self.forcing.active() {
            let mut u = self.u.borrow_mut();
            self.forcing.on_piece(t, self.piece, &mut u);
            for (j, v) in u.iter().enumerate() {
                if *v != 0.0 {
                    dy.axpy(*v, &self.b.column(j), 1.0);
                }
            }
        }
        for bound in self.bounds {
            bound.limit(y, dy);
        }
    }
}

/// A state whose rate and value are bounded (an actuator's position with its rate and position
/// limits). See [`simulate_bounded`].
///
/// - Without `rate_state` (a first-order actuator): `ẋ_i = clamp(ẋ_i,d, ±max_rate)`, and
///   `ẋ_i = 0` at `±max_value` when the demanded rate `ẋ_i,d` (the linear model's) points
///   outward; after every step `x_i` is clamped to `±max_value`.
/// - With `rate_state = j`, the state that is `x_i`'s time derivative (a second-order
///   actuator's `(δ, δ̇)`, `ẋ_i = x_j`): the rate limit holds `x_j` at `±max_rate` (`ẋ_j = 0`
///   while the demanded `ẋ_j,d` points outward); the value limit is a hard stop: at
///   `±max_value` with `x_j` pointing outward, `x_j` is set to 0 (clamped after every step),
///   and `ẋ_i = ẋ_j = 0` while `ẋ_j,d` points outward. Both are released when the demanded
///   acceleration points back inside.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundedState {
    /// Index in the state vector.
    pub state: usize,
    pub max_value: Option<f64>,
    pub max_rate: Option<f64>,
    /// The demanded value is `x_i + lead·ẋ_i,d + lead_rate·ẋ_j,d` (for a first-order actuator
    /// of time constant τ, `lead = τ`, `lead_rate = 0`; for a second-order one of frequency ω
    /// and damping ζ, `lead = 2ζ/ω`, `lead_rate = 1/ω²`: its input, the position it is asked to
    /// reach).
    pub lead: f64,
    /// The state that is this one's time derivative, if it is a state (second order).
    pub rate_state: Option<usize>,
    /// See `lead`.
    pub lead_rate: f64,
}

impl BoundedState {
    /// A first-order bound (no rate state).
    pub fn first_order(
        state: usize,
        max_value: Option<f64>,
        max_rate: Option<f64>,
        lead: f64,
    ) -> Self {
        Self {
            state,
            max_value,
            max_rate,
            lead,
            rate_state: None,
            lead_rate: 0.0,
        }
    }

    /// Whether the hard stop holds the value `x` with the rate `v` and the demanded
    /// acceleration `a` (a rate state), within `margin` of the stop.
    fn stopped(&self, x: f64, v: f64, a: f64, margin: f64) -> bool {
        self.max_value.is_some_and(|p| {
            x.abs() >= p * (1.0 - margin) && (v * x > 0.0 || (v == 0.0 && a * x > 0.0))
        })
    }

    /// Whether the rate state `v` is held at its limit with the demanded acceleration `a`.
    fn rate_held(&self, v: f64, a: f64, margin: f64) -> bool {
        self.max_rate
            .is_some_and(|r| v.abs() >= r * (1.0 - margin) && a * v > 0.0)
    }

    /// The limits applied to the derivative `dy` at the state `y`.
    fn limit(&self, y: &DVector<f64>, dy: &mut DVector<f64>) {
        let i = self.state;
        match self.rate_state {
            None => {
                let (x, mut d) = (y[i], dy[i]);
                if let Some(r) = self.max_rate {
                    d = d.clamp(-r, r);
                }
                if let Some(p) = self.max_value {
                    if x.abs() >= p && d * x > 0.0 {
                        d = 0.0;
                    }
                }
                dy[i] = d;
            }
            Some(j) => {
                if self.rate_held(y[j], dy[j], 0.0) {
                    dy[j] = 0.0;
                }
                if self.stopped(y[i], y[j], dy[j], 0.0) {
                    dy[i] = 0.0;
                    dy[j] = 0.0;
                }
            }
        }
    }

    /// The state clamped to the bounds (after a step).
    fn project(&self, y: &mut DVector<f64>) {
        let i = self.state;
        if let Some(j) = self.rate_state {
            if let Some(r) = self.max_rate {
                y[j] = y[j].clamp(-r, r);
            }
            if let Some(p) = self.max_value {
                if y[i].abs() >= p && y[j] * y[i] > 0.0 {
                    y[j] = 0.0;
                }
            }
        }
        if let Some(p) = self.max_value {
            y[i] = y[i].clamp(-p, p);
        }
    }
}

/// What a bound did over a run: for each of its two limits, whether and when it was active.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BoundActivity {
    /// The rate limit: first sample time it was active, samples active, largest |demanded rate|.
    pub rate: LimitActivity,
    /// The value limit: the same, with the largest |demanded value| (`x + lead·ẋ_d`).
    pub value: LimitActivity,
}

/// One limit's activity over a run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LimitActivity {
    /// First sample time at which it was active (s).
    pub first_s: Option<f64>,
    /// Samples at which it was active.
    pub samples: u64,
    /// The largest |demanded| value over the run (rate or value).
    pub peak_demanded: f64,
}

impl LimitActivity {
    fn push(&mut self, t: f64, active: bool, demanded: f64) {
        self.peak_demanded = self.peak_demanded.max(demanded.abs());
        if active {
            self.samples += 1;
            self.first_s.get_or_insert(t);
        }
    }
}

/// Relative margin at which a value counts as at its bound (the projection puts it exactly
/// there; an adaptive step may stop a hair short).
const AT_BOUND: f64 = 1e-9;

/// One integrator step `x(t_{k−1}) → x(t_k)` for sample k.
type StepFn<'a> = dyn FnMut(u64, &mut DVector<f64>) -> Result<(), SimError> + 'a;

/// Integrates `ss` under `excitation`, recording the sample at t = 0 and every `dt` after it.
/// `interrupt`, when set (e.g. by a Ctrl-C handler), ends the run cleanly at the next sample.
pub fn simulate(
    ss: &StateSpace,
    excitation: &Excitation,
    settings: &SimSettings,
    recorder: &mut dyn Recorder,
    interrupt: Option<&AtomicBool>,
) -> Result<SimOutcome, SimError> {
    run(ss, excitation, settings, recorder, interrupt, &[]).map(|(o, _)| o)
}

/// [`simulate`] with `bounds` on some states (saturation: a nonlinear element), and what each
/// bound did. The run is Dopri5's whatever `settings.integrator` (the rate limit makes the
/// right-hand side non-smooth, the value limit discontinuous: the adaptive step shortens there),
/// restarted at every sample and every jump of the input, the bounded values clamped after
/// every piece. With no bound ever active the response is the linear Dopri5 run's (the
/// clamps do nothing).
pub fn simulate_bounded(
    ss: &StateSpace,
    excitation: &Excitation,
    settings: &SimSettings,
    recorder: &mut dyn Recorder,
    interrupt: Option<&AtomicBool>,
    bounds: &[BoundedState],
) -> Result<(SimOutcome, Vec<BoundActivity>), SimError> {
    if let Some(b) = bounds
        .iter()
        .find(|b| b.state.max(b.rate_state.unwrap_or(0)) >= ss.states())
    {
        return Err(SimError::InvalidSetting {
            field: "bounds".into(),
            value: b.state.to_string(),
            expected: format!("a state index < {}", ss.states()),
        });
    }
    let settings = SimSettings {
        integrator: Integrator::Dopri5,
        ..settings.clone()
    };
    run(ss, excitation, &settings, recorder, interrupt, bounds)
}

/// The one integration loop: the initial state and forcing from `excitation`, every sample
/// emitted ([`emit_sample`]), stopped by the amplitude bound, a non-finite value or
/// `interrupt`.
fn run(
    ss: &StateSpace,
    excitation: &Excitation,
    settings: &SimSettings,
    recorder: &mut dyn Recorder,
    interrupt: Option<&AtomicBool>,
    bounds: &[BoundedState],
) -> Result<(SimOutcome, Vec<BoundActivity>), SimError> {
    let n_steps = settings.validate()?;
    let no = ss.c().nrows();
    if settings.amplitude_weights.len() != no {
        return Err(SimError::InvalidSetting {
            field: "amplitude_weights".into(),
            value: settings.amplitude_weights.len().to_string(),
            expected: format!("one weight per output ({no})"),
        });
    }
    let mut x = DVector::<f64>::zeros(ss.states());
    let (forcing, extended) = forcing_of(ss, excitation, &mut x)?;
    let (b, d) = match &extended {
        Some((b, d)) => (b, d),
        None => (ss.b(), ss.d()),
    };
    let dt = settings.dt_s;
    let mut y = DVector::<f64>::zeros(no);
    let mut activity = vec![BoundActivity::default(); bounds.len()];
    let mut emit = |k: u64, x: &DVector<f64>, recorder: &mut dyn Recorder| {
        let run = Emitter {
            ss,
            b,
            d,
            forcing: &forcing,
            settings,
            bounds,
        };
        emit_sample(&run, k, x, &mut y, &mut activity, recorder)
    };
    let finish = |k: u64, reason: StopReason| SimOutcome {
        samples: k + 1,
        t_end_s: k as f64 * dt,
        stop_reason: reason,
    };
    if let Some(r) = emit(0, &x, recorder)? {
        let k = if matches!(r, StopReason::NonFinite { .. }) {
            0
        } else {
            1
        };
        let outcome = SimOutcome {
            samples: k,
            t_end_s: 0.0,
            stop_reason: r,
        };
        return Ok((outcome, activity));
    }
    // One step x(t_{k-1}) -> x(t_k) of the chosen integrator.
    let mut step = stepper(ss, b, &forcing, settings.integrator, dt, bounds);
    let mut outcome = finish(n_steps, StopReason::Completed);
    for k in 1..=n_steps {
        if interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
            let t_s = (k - 1) as f64 * dt;
            outcome = finish(k - 1, StopReason::Interrupted { t_s });
            break;
        }
        step(k, &mut x)?;
        if let Some(r) = emit(k, &x, recorder)? {
            // A non-finite state is not recorded: the last sample is the previous one.
            let last = if matches!(r, StopReason::NonFinite { .. }) {
                k - 1
            } else {
                k
            };
            outcome = finish(last, r);
            break;
        }
    }
    Ok((outcome, activity))
}

/// The forcing of `excitation` (an impulse is added to the initial state `x` instead), and a
/// command's `B` and `D` extended by its column.
#[allow(clippy::type_complexity)]
fn forcing_of<'e>(
    ss: &StateSpace,
    excitation: &'e Excitation,
    x: &mut DVector<f64>,
) -> Result<(Forcing<'e>, Option<(DMatrix<f64>, DMatrix<f64>)>), SimError> {
    let ni = ss.b().ncols();
    let forcing = |gust, command| Forcing { ni, gust, command };
    Ok(match excitation {
        Excitation::Impulse { input, magnitude } => {
            if *input >= ni {
                return Err(SimError::InvalidSetting {
                    field: "input".into(),
                    value: input.to_string(),
                    expected: format!("an input column < {ni}"),
                });
            }
            if !magnitude.is_finite() {
                return Err(SimError::InvalidSetting {
                    field: "impulse".into(),
                    value: format!("{magnitude:?}"),
                    expected: "a finite impulse".into(),
                });
            }
            x.axpy(*magnitude, &ss.b().column(*input), 0.0);
            (forcing(None, None), None)
        }
        Excitation::Gust(g) => (forcing(Some(g), None), None),
        Excitation::Command {
            column,
            feedthrough,
            waveform,
        } => {
            let extended = command_matrices(ss, column, feedthrough)?;
            (forcing(None, Some(waveform)), Some(extended))
        }
    })
}

/// `[B column]` and `[D feedthrough]`: the state space's input matrices with a command's
/// column, checked (one finite entry per state and per output).
fn command_matrices(
    ss: &StateSpace,
    column: &DVector<f64>,
    feedthrough: &DVector<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>), SimError> {
    let (ns, ni, no) = (ss.states(), ss.b().ncols(), ss.c().nrows());
    if column.len() != ns || feedthrough.len() != no {
        return Err(SimError::InvalidSetting {
            field: "command".into(),
            value: format!("columns of {} and {}", column.len(), feedthrough.len()),
            expected: format!("one entry per state ({ns}) and per output ({no})"),
        });
    }
    if let Some(v) = column
        .iter()
        .chain(feedthrough.iter())
        .find(|v| !v.is_finite())
    {
        return Err(SimError::InvalidSetting {
            field: "command".into(),
            value: format!("an entry {v}"),
            expected: "finite input columns".into(),
        });
    }
    let mut b = DMatrix::zeros(ns, ni + 1);
    b.columns_mut(0, ni).copy_from(ss.b());
    b.column_mut(ni).copy_from(column);
    let mut d = DMatrix::zeros(no, ni + 1);
    d.columns_mut(0, ni).copy_from(ss.d());
    d.column_mut(ni).copy_from(feedthrough);
    Ok((b, d))
}

/// What [`emit_sample`] reads: the model (with a command's `b`, `d`), its forcing, the
/// settings and the bounded states.
struct Emitter<'a> {
    ss: &'a StateSpace,
    b: &'a DMatrix<f64>,
    d: &'a DMatrix<f64>,
    forcing: &'a Forcing<'a>,
    settings: &'a SimSettings,
    bounds: &'a [BoundedState],
}

/// Sample `k`: the outputs `y = Cx + Du`, the limits' activity, the record; a reason to stop
/// (a non-finite value, the amplitude bound) if there is one.
fn emit_sample(
    run: &Emitter,
    k: u64,
    x: &DVector<f64>,
    y: &mut DVector<f64>,
    activity: &mut [BoundActivity],
    recorder: &mut dyn Recorder,
) -> Result<Option<StopReason>, SimError> {
    let (settings, forcing) = (run.settings, run.forcing);
    let dt = settings.dt_s;
    let t = k as f64 * dt;
    y.gemv(1.0, run.ss.c(), x, 0.0);
    let u = forcing.active().then(|| forcing.at_sample(t, dt));
    if let Some(u) = &u {
        y.gemv(1.0, run.d, u, 1.0);
    }
    for (bound, act) in run.bounds.iter().zip(activity.iter_mut()) {
        track_bound(run, bound, act, (t, x, u.as_ref()));
    }
    if x.iter().chain(y.iter()).any(|v| !v.is_finite()) {
        return Ok(Some(StopReason::NonFinite { t_s: t }));
    }
    let amplitude = y
        .iter()
        .zip(&settings.amplitude_weights)
        .map(|(v, w)| (v * w).abs())
        .fold(0.0, f64::max);
    recorder.record(&Sample {
        t_s: t,
        state: x.as_slice(),
        outputs: y.as_slice(),
        gust_m_s: forcing.gust.map(|g| g.velocity(t)),
    })?;
    if amplitude > settings.max_amplitude * AMPLITUDE_CAP_FACTOR
        || (amplitude > settings.max_amplitude && t >= settings.min_record_s)
    {
        return Ok(Some(StopReason::Diverged { t_s: t, amplitude }));
    }
    Ok(None)
}

/// One sample of a bounded state's activity at `t`: whether its rate and value limits hold
/// it, and what the free motion demands.
fn track_bound(
    run: &Emitter,
    bound: &BoundedState,
    act: &mut BoundActivity,
    (t, x, u): (f64, &DVector<f64>, Option<&DVector<f64>>),
) {
    let rate_of = |i: usize| {
        let mut d = (run.ss.a().row(i) * x)[0];
        if let Some(u) = u {
            d += (run.b.row(i) * u)[0];
        }
        d
    };
    let i = bound.state;
    let demanded = rate_of(i);
    let v = x[i];
    match bound.rate_state {
        None => {
            act.rate.push(
                t,
                bound.max_rate.is_some_and(|r| demanded.abs() > r),
                demanded,
            );
            act.value.push(
                t,
                bound
                    .max_value
                    .is_some_and(|p| v.abs() >= p * (1.0 - AT_BOUND) && demanded * v > 0.0),
                v + bound.lead * demanded,
            );
        }
        Some(j) => {
            // the rate is a state: its peak is the rate reached
            let accel = rate_of(j);
            act.rate
                .push(t, bound.rate_held(x[j], accel, AT_BOUND), x[j]);
            act.value.push(
                t,
                bound.stopped(v, x[j], accel, AT_BOUND),
                v + bound.lead * demanded + bound.lead_rate * accel,
            );
        }
    }
}

/// The step `x(t_{k−1}) → x(t_k)` of `integrator` for `ss` (with the input matrix `b`, the
/// state space's or extended by a command's column) under `forcing` (module doc).
fn stepper<'a>(
    ss: &'a StateSpace,
    b: &'a DMatrix<f64>,
    forcing: &'a Forcing<'a>,
    integrator: Integrator,
    dt: f64,
    bounds: &'a [BoundedState],
) -> Box<StepFn<'a>> {
    match integrator {
        Integrator::Exact if matches!(forcing.gust, Some(Gust::OneMinusCosine { .. })) => {
            let Some(Gust::OneMinusCosine {
                gradient_m,
                velocity_m_s,
                speed,
            }) = forcing.gust
            else {
                unreachable!("matched above")
            };
            let mut p = CosineGust::new(ss, *gradient_m, *velocity_m_s, *speed, dt);
            Box::new(move |k, x| {
                p.step(k, x);
                Ok(())
            })
        }
        Integrator::Exact => exact_stepper(ss, b, forcing, dt),
        Integrator::Dopri5 => Box::new(move |k, x| {
            let (t0, t1) = ((k - 1) as f64 * dt, k as f64 * dt);
            // restarted at every kink of the inputs inside the step, so that each piece is
            // smooth
            let pieces = if forcing.active() {
                forcing.pieces(t0, t1)
            } else {
                vec![(t0, t1)]
            };
            for piece in pieces {
                if bounds.is_empty() {
                    dopri5_piece(ss.a(), b, (forcing, bounds), piece, x)?;
                } else {
                    bounded_piece(ss.a(), b, (forcing, bounds), piece, x)?;
                }
            }
            Ok(())
        }),
    }
}

/// The exact step of [`stepper`] for any forcing but a 1-cos gust: the matrix exponential
/// with a first-order hold of the input over the step, or over each piece of it between the
/// input's kinks and jumps.
fn exact_stepper<'a>(
    ss: &'a StateSpace,
    b: &'a DMatrix<f64>,
    forcing: &'a Forcing<'a>,
    dt: f64,
) -> Box<StepFn<'a>> {
    let ns = ss.states();
    #[allow(non_snake_case)]
    let (Phi, G0, G1) = discretize(ss.a(), b, dt);
    let mut next = DVector::<f64>::zeros(ns);
    Box::new(move |k, x| {
        let (t0, t1) = ((k - 1) as f64 * dt, k as f64 * dt);
        if !forcing.active() {
            next.gemv(1.0, &Phi, x, 0.0);
            std::mem::swap(x, &mut next);
            return Ok(());
        }
        let pieces = forcing.pieces(t0, t1);
        if let [piece] = pieces[..] {
            let u0 = forcing.u(piece.0, piece);
            let u1 = forcing.u(piece.1, piece);
            next.gemv(1.0, &Phi, x, 0.0);
            next.gemv(1.0, &G0, &u0, 1.0);
            next.gemv(1.0, &G1, &(&u1 - &u0), 1.0);
            std::mem::swap(x, &mut next);
            return Ok(());
        }
        // kinks or jumps inside the step (gust table rows between samples, a
        // command's jump): the hold over each piece, with its own (rarely needed)
        // discretization
        for piece in pieces {
            let (phi, g0, g1) = discretize(ss.a(), b, piece.1 - piece.0);
            let u0 = forcing.u(piece.0, piece);
            let u1 = forcing.u(piece.1, piece);
            next.gemv(1.0, &phi, x, 0.0);
            next.gemv(1.0, &g0, &u0, 1.0);
            next.gemv(1.0, &g1, &(&u1 - &u0), 1.0);
            std::mem::swap(x, &mut next);
        }
        Ok(())
    })
}

/// Which limit of each bound is active at `t` on `piece`: `(rate, value)` with the rate's
/// sign (−1, 0, 1) and whether the value is held at its stop.
fn bound_modes(
    (a, b): (&DMatrix<f64>, &DMatrix<f64>),
    (forcing, bounds): (&Forcing, &[BoundedState]),
    piece: (f64, f64),
    t: f64,
    x: &DVector<f64>,
) -> Vec<(i8, bool)> {
    let u = forcing.active().then(|| forcing.u(t, piece));
    bounds
        .iter()
        .map(|bound| {
            let i = bound.state;
            let rate_of = |i: usize| {
                let mut d = (a.row(i) * x)[0];
                if let Some(u) = &u {
                    d += (b.row(i) * u)[0];
                }
                d
            };
            if let Some(j) = bound.rate_state {
                let accel = rate_of(j);
                let rate = if bound.rate_held(x[j], accel, AT_BOUND) {
                    x[j].signum() as i8
                } else {
                    0
                };
                return (rate, bound.stopped(x[i], x[j], accel, AT_BOUND));
            }
            let d = rate_of(i);
            let rate = match bound.max_rate {
                Some(r) if d > r => 1,
                Some(r) if d < -r => -1,
                _ => 0,
            };
            let v = x[i];
            let held = bound
                .max_value
                .is_some_and(|p| v.abs() >= p * (1.0 - AT_BOUND) && d * v > 0.0);
            (rate, held)
        })
        .collect()
}

/// Most switches of the bounds located within one piece before the rest of it is taken whole
/// (a chattering stop).
const MAX_SWITCHES_PER_PIECE: usize = 64;

/// One piece with bounded states: Dopri5 from one switch of a limit to the next, each switch
/// located by bisection in time (to 1e-12 of the piece) and the integration restarted there, so
/// that no Dopri5 step straddles a kink of the right-hand side (its error estimate does not see
/// one: measured 1.5e-8 rad of error at a rate limit's release inside a 1 ms step, against
/// 2.2e-12 with the switch located, tests/control.rs).
fn bounded_piece(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    (forcing, bounds): (&Forcing, &[BoundedState]),
    piece: (f64, f64),
    x: &mut DVector<f64>,
) -> Result<(), SimError> {
    let project = |y: &mut DVector<f64>| {
        for bound in bounds {
            bound.project(y);
        }
    };
    let modes = |t: f64, y: &DVector<f64>| bound_modes((a, b), (forcing, bounds), piece, t, y);
    let run = |from: f64, to: f64, y: &mut DVector<f64>| -> Result<(), SimError> {
        dopri5_piece(a, b, (forcing, bounds), (from, to), y)?;
        project(y);
        Ok(())
    };
    let (mut from, end) = piece;
    let resolution = 1e-12 * (piece.1 - piece.0);
    for _ in 0..MAX_SWITCHES_PER_PIECE {
        if from >= end {
            return Ok(());
        }
        let m0 = modes(from, x);
        let mut trial = x.clone();
        run(from, end, &mut trial)?;
        if modes(end, &trial) == m0 {
            *x = trial;
            return Ok(());
        }
        let (mut lo, mut hi) = (from, end);
        while hi - lo > resolution {
            let mid = 0.5 * (lo + hi);
            let mut y = x.clone();
            run(from, mid, &mut y)?;
            if modes(mid, &y) == m0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        run(from, hi, x)?;
        from = hi;
    }
    if from < end {
        run(from, end, x)?;
    }
    Ok(())
}

/// Integrates `x` over one piece `(t0, t1)` of a step (no kink inside) with Dopri5.
fn dopri5_piece(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    (forcing, bounds): (&Forcing, &[BoundedState]),
    (t0, t1): (f64, f64),
    x: &mut DVector<f64>,
) -> Result<(), SimError> {
    let rhs = Rhs {
        a,
        b,
        forcing,
        piece: (t0, t1),
        u: std::cell::RefCell::new(DVector::zeros(forcing.width())),
        bounds,
    };
    let mut solver = ode_solvers::Dopri5::from_param(
        rhs,
        t0,
        t1,
        0.0,
        x.clone(),
        DOPRI_TOL,
        DOPRI_TOL,
        0.9,
        0.04,
        0.2,
        10.0,
        t1 - t0,
        0.0,
        100_000,
        1000,
        ode_solvers::dop_shared::OutputType::Sparse,
    );
    solver.integrate().map_err(|e| SimError::Integration {
        t_s: t0,
        message: e.to_string(),
    })?;
    *x = solver
        .y_out()
        .last()
        .cloned()
        .ok_or(SimError::Integration {
            t_s: t0,
            message: "no output".into(),
        })?;
    Ok(())
}

/// The exact propagation of a 1-cos gust: while it blows, the state is augmented with the
/// gust's generator `g = (cos Ωt, sin Ωt, 1)`, `ġ = Ω (−sin, cos, 0)`, `w = (w₀/2)(g₃ − g₁)`,
/// so one matrix exponential of the augmented system is exact (no hold on the input); the step
/// in which the gust ends (at `2H/U`, where w = ẇ = 0) is split there; after it, `Φ = e^{AΔt}`.
struct CosineGust {
    /// `e^{A_g Δt}` of the augmented system, and the plain `e^{AΔt}`.
    phi_gust: DMatrix<f64>,
    phi: DMatrix<f64>,
    /// The step `k` in which the gust ends, with the two partial propagators.
    split: (u64, DMatrix<f64>, DMatrix<f64>),
    /// Augmented state `(x, g)` while the gust blows.
    y: DVector<f64>,
    next: DVector<f64>,
    n: usize,
}

impl CosineGust {
    fn new(ss: &StateSpace, gradient: f64, w0: f64, speed: f64, dt: f64) -> Self {
        let n = ss.states();
        let omega = std::f64::consts::PI * speed / gradient;
        let t_end = 2.0 * gradient / speed;
        let mut a = DMatrix::zeros(n + 3, n + 3);
        a.view_mut((0, 0), (n, n)).copy_from(ss.a());
        let bg = ss.b().column(ss.b().ncols() - 1);
        for i in 0..n {
            a[(i, n)] = -0.5 * w0 * bg[i];
            a[(i, n + 2)] = 0.5 * w0 * bg[i];
        }
        a[(n, n + 1)] = -omega;
        a[(n + 1, n)] = omega;
        let k_end = (t_end / dt).ceil().max(1.0);
        let before = t_end - (k_end - 1.0) * dt;
        let mut y = DVector::zeros(n + 3);
        y[n] = 1.0;
        y[n + 2] = 1.0;
        Self {
            phi_gust: (&a * dt).exp(),
            phi: (ss.a() * dt).exp(),
            split: (
                k_end as u64,
                (&a * before).exp(),
                (ss.a() * (dt - before)).exp(),
            ),
            y,
            next: DVector::zeros(n + 3),
            n,
        }
    }

    /// `x(t_{k−1}) → x(t_k)`; `x` is the system's part of the augmented state.
    fn step(&mut self, k: u64, x: &mut DVector<f64>) {
        let (k_end, ref phi_before, ref phi_after) = self.split;
        match k.cmp(&k_end) {
            std::cmp::Ordering::Less => {
                self.next.gemv(1.0, &self.phi_gust, &self.y, 0.0);
                std::mem::swap(&mut self.y, &mut self.next);
                x.copy_from(&self.y.rows(0, self.n));
            }
            std::cmp::Ordering::Equal => {
                self.next.gemv(1.0, phi_before, &self.y, 0.0);
                let at_end = self.next.rows(0, self.n).into_owned();
                x.gemv(1.0, phi_after, &at_end, 0.0);
            }
            std::cmp::Ordering::Greater => {
                self.next.rows_mut(0, self.n).gemv(1.0, &self.phi, x, 0.0);
                x.copy_from(&self.next.rows(0, self.n));
            }
        }
    }
}

/// Peaks of a sampled signal found online: local maxima of `|y|` refined by a parabola through
/// the three samples around each, so memory grows with the number of peaks, not of samples.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PeakTracker {
    prev: [(f64, f64); 2],
    seen: usize,
    /// `(t, |y|)` of each peak.
    pub peaks: Vec<(f64, f64)>,
}

impl PeakTracker {
    pub fn push(&mut self, t: f64, y: f64) {
        let y = y.abs();
        if self.seen >= 2 {
            let [(t0, y0), (t1, y1)] = self.prev;
            if y1 > y0 && y1 >= y && y1 > 0.0 {
                // Parabola through (t0, y0), (t1, y1), (t, y): vertex.
                let h = t1 - t0;
                let denom = y0 - 2.0 * y1 + y;
                let (tp, yp) = if denom < 0.0 {
                    let d = 0.5 * (y0 - y) / denom;
                    (t1 + d * h, y1 - 0.25 * (y0 - y) * d)
                } else {
                    (t1, y1)
                };
                self.peaks.push((tp, yp));
            }
        }
        self.prev = [self.prev[1], (t, y)];
        self.seen += 1;
    }

    /// Growth rate σ (1/s) of `|y| ~ e^{σt}` from a least-squares line through `ln(peak)`
    /// over the peaks with `t >= t_from`; `None` with fewer than 4 such peaks.
    ///
    /// ```
    /// let mut p = fluttersim::sim::PeakTracker::default();
    /// for i in 0..20_000 {
    ///     let t = i as f64 * 1e-3;
    ///     p.push(t, (-0.3 * t).exp() * (7.0 * t).cos());
    /// }
    /// assert!((p.growth_rate(2.0).unwrap() + 0.3).abs() < 1e-4);
    /// ```
    pub fn growth_rate(&self, t_from: f64) -> Option<f64> {
        let pts: Vec<(f64, f64)> = self
            .peaks
            .iter()
            .filter(|p| p.0 >= t_from && p.1 > 0.0)
            .map(|&(t, y)| (t, y.ln()))
            .collect();
        least_squares_slope(&pts)
    }
}

/// Slope of the least-squares line through `(x, y)` points; `None` with fewer than 4 points or
/// all x equal.
///
/// ```
/// let pts: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, 3.0 - 0.5 * i as f64)).collect();
/// assert!((fluttersim::sim::least_squares_slope(&pts).unwrap() + 0.5).abs() < 1e-14);
/// assert!(fluttersim::sim::least_squares_slope(&pts[..3]).is_none());
/// ```
pub fn least_squares_slope(pts: &[(f64, f64)]) -> Option<f64> {
    if pts.len() < 4 {
        return None;
    }
    let n = pts.len() as f64;
    let mt = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mt) * (p.0 - mt)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mt) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

#[cfg(test)]
// the interpolated values below are exact in binary floating point
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    /// A step as long as the duration is one step (two samples); a step a hair longer is
    /// refused, naming `dt`.
    #[test]
    fn a_step_may_equal_the_duration_but_not_exceed_it() {
        let settings = |dt_s: f64| SimSettings {
            duration_s: 0.5,
            dt_s,
            integrator: Integrator::Exact,
            max_amplitude: 1.0,
            min_record_s: 0.0,
            amplitude_weights: vec![1.0],
        };
        assert_eq!(settings(0.5).validate().unwrap(), 1);
        let longer = 0.5 * (1.0 + f64::EPSILON);
        match settings(longer).validate() {
            Err(SimError::InvalidSetting { field, .. }) => assert_eq!(field, "dt"),
            other => panic!("{other:?}"),
        }
    }

    /// The vertex of the parabola through three samples: exact for a parabola (to round-off),
    /// and for a cosine sampled 16 times a period within 5e-4 of its amplitude (the parabola's
    /// O(h⁴) error: 3.5e-4 measured, against up to 1.9e-2 for the bare largest sample) and 2e-3
    /// of a period in time.
    #[test]
    fn peak_tracker_refines_by_the_parabola_vertex() {
        let mut p = PeakTracker::default();
        for i in 0..5 {
            let t = 0.3 * i as f64;
            p.push(t, 2.0 - (t - 0.5).powi(2));
        }
        assert_eq!(p.peaks.len(), 1);
        let (t, y) = p.peaks[0];
        assert!(
            (t - 0.5).abs() < 1e-14 && (y - 2.0).abs() < 1e-14,
            "{t} {y}"
        );

        let mut p = PeakTracker::default();
        let period = 1.0;
        let h = period / 16.0;
        for i in 0..64 {
            // offset so that no sample falls on a peak
            let t = (i as f64 + 0.37) * h;
            p.push(t, (std::f64::consts::TAU * t / period).cos());
        }
        assert!(p.peaks.len() >= 6);
        for (t, y) in &p.peaks {
            let nearest = (t / (0.5 * period)).round() * 0.5 * period;
            assert!((y - 1.0).abs() < 5e-4, "{y}");
            assert!((t - nearest).abs() < 2e-3 * period, "{t}");
        }
        // a monotonic signal has no peak
        let mut p = PeakTracker::default();
        (0..10).for_each(|i| p.push(i as f64, i as f64));
        assert!(p.peaks.is_empty());
    }

    /// The least-squares slope: exact on a line, the mean slope of symmetric noise, None with
    /// fewer than 4 points or all x equal.
    #[test]
    fn least_squares_line() {
        let pts: Vec<(f64, f64)> = (0..8)
            .map(|i| {
                let x = i as f64;
                (x, 1.0 + 2.5 * x + if i % 2 == 0 { 0.1 } else { -0.1 })
            })
            .collect();
        // alternating ±0.1 about the line: the slope moves by 0.1·Σ(x−x̄)(±1)/Σ(x−x̄)² = −0.2/7·…
        let s = least_squares_slope(&pts).unwrap();
        let mx = 3.5;
        let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
        let shift: f64 = pts
            .iter()
            .enumerate()
            .map(|(i, p)| (p.0 - mx) * if i % 2 == 0 { 0.1 } else { -0.1 })
            .sum::<f64>()
            / sxx;
        assert!((s - (2.5 + shift)).abs() < 1e-14, "{s}");
        assert!(least_squares_slope(&[(1.0, 0.0), (1.0, 1.0), (1.0, 2.0), (1.0, 3.0)]).is_none());
        assert!(least_squares_slope(&pts[..3]).is_none());
    }

    /// A gust table is linear between its rows and 0 outside them, also where its first and
    /// last velocities are not 0 (cargo-mutants found `||` → `&&` in the outside test surviving:
    /// every table in the tests started and ended at 0).
    #[test]
    fn gust_table_is_zero_outside_its_rows() {
        let g = Gust::Table {
            t: vec![1.0, 2.0, 4.0],
            w: vec![3.0, -1.0, 5.0],
        };
        assert_eq!(g.velocity(0.5), 0.0);
        assert_eq!(g.velocity(4.5), 0.0);
        assert_eq!(g.velocity(1.0), 3.0);
        assert_eq!(g.velocity(1.5), 1.0);
        assert_eq!(g.velocity(3.0), 2.0);
        assert_eq!(g.velocity(4.0), 5.0);
        assert_eq!(g.breakpoints(0.0, 5.0), vec![1.0, 2.0, 4.0]);
        assert_eq!(g.breakpoints(1.0, 4.0), vec![2.0]);
        let empty = Gust::Table {
            t: vec![],
            w: vec![],
        };
        assert_eq!(empty.velocity(0.0), 0.0);
    }

    /// A sampled gust is linear between its samples and 0 outside them; its kinks are its
    /// samples, a 1-cos gust's its start and end.
    #[test]
    fn sampled_gust_and_breakpoints() {
        let g = Gust::Sampled {
            dt: 0.5,
            w: vec![0.0, 2.0, -1.0],
        };
        assert_eq!(g.velocity(0.25), 1.0);
        assert_eq!(g.velocity(0.75), 0.5);
        assert_eq!(g.velocity(1.0), -1.0);
        assert_eq!(g.velocity(1.01), 0.0);
        assert_eq!(g.velocity(-0.1), 0.0);
        assert_eq!(g.velocity(f64::NAN), 0.0);
        assert_eq!(g.breakpoints(0.2, 1.2), vec![0.5, 1.0]);
        let c = Gust::OneMinusCosine {
            gradient_m: 2.0,
            velocity_m_s: 1.0,
            speed: 10.0,
        };
        assert_eq!(c.breakpoints_within(0.3, 0.5), vec![0.4]);
        assert!(c.breakpoints_within(0.4, 0.5).is_empty());
        // 1 − cos: zero at both ends, the full velocity at the middle
        assert_eq!(c.velocity(0.0), 0.0);
        assert!((c.velocity(0.2) - 1.0).abs() < 1e-15);
        assert!(c.velocity(0.4).abs() < 1e-15);
    }
}
