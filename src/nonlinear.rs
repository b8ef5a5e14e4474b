//! Structural nonlinearities in the time domain (issue 31): freeplay, piecewise-linear,
//! polynomial and tabulated restoring forces on structural coordinates, integrated exactly
//! region by region where the force is piecewise linear and adaptively where it is smooth;
//! limit-cycle measurement ([`lco`]) and harmonic balance ([`balance`]).
//!
//! A nonlinearity acts on one coordinate `y = r·q`, a row `r` over the generalized
//! coordinates q (a section's plunge h, pitch θ or flap β, a mode, or any combination), where
//! the linear model has a spring of stiffness k. Its restoring force law `g(y)`
//! ([`ForceLaw`]) replaces the spring's `k y`. The linear aeroelastic state space keeps its
//! spring; the difference
//!
//! ```text
//! φ(y) = k y − g(y)
//! ```
//!
//! is fed back as a generalized force `rᵀ φ(y)` through the inputs that act on the coordinate
//! (the input combination u with `B_f u = rᵀ`, so that a flap's is `hinge_moment`, a mode's
//! its generalized force): `ẋ = A x + b φ(c x)`, `y_out = C x + d φ(c x)` with `b = B u`,
//! `d = D u` and `c` the state row of `r·q` ([`Feedback`]).
//!
//! A freeplay of half-width δ about an offset y₀ is `g(y) = k (y − y₀ ∓ δ)` outside the dead
//! band `|y − y₀| ≤ δ` and 0 inside. In each region of a piecewise-linear law the system is
//! linear and affine (`ẋ = (A + b s c) x + b o`) and is propagated exactly by the matrix
//! exponential of its augmented matrix ([`exact`]); a step that crosses a breakpoint is split
//! at the crossing, located by a safeguarded Newton iteration on the exact propagator to
//! [`SWITCH_RTOL`] of the step, so every switching time and the state there are exact to
//! that accuracy (Hénon's method reaches the same point by a change of variable). Smooth
//! (polynomial) laws are integrated by Dormand–Prince 5(4) with error control ([`adaptive`]).
//! A measured limit cycle's stability is its Floquet multipliers ([`floquet`]).
//!
//! ## References
//! - M. D. Conner, D. M. Tang, E. H. Dowell, L. N. Virgin, *Nonlinear behavior of a typical
//!   airfoil section with control surface freeplay*, J. Fluids Struct. 11 (1997) 89–109.
//! - B. H. K. Lee, S. J. Price, Y. S. Wong, *Nonlinear aeroelastic analysis of airfoils:
//!   bifurcation and chaos*, Prog. Aerospace Sci. 35 (1999) 205–334.
//! - M. Hénon, *On the numerical computation of Poincaré maps*, Physica D 5 (1982) 412–414.

pub mod adaptive;
pub mod balance;
pub mod exact;
pub mod floquet;
pub mod forcing;
pub mod lco;

use nalgebra::{DMatrix, DVector};

use crate::statespace::StateSpace;

/// Accuracy of a switching time, relative to the output step.
pub const SWITCH_RTOL: f64 = 1e-13;

/// Most boundary crossings within one output step before the step is refused as too long.
pub const MAX_SWITCHES_PER_STEP: usize = 64;

/// Default relative (and, times the initial state's size, absolute) tolerance of the adaptive
/// integrator: its state after 1 s agrees with a run at 1e-12 to 2e-9 (tests/nonlinear.rs).
pub const ADAPTIVE_RTOL: f64 = 1e-10;

/// Relative residual of `B_f u = rᵀ` below which an input combination acts on a coordinate
/// (the input maps are exact small integers and semichords: 1e-12 is far above their rounding).
pub const INPUT_RESIDUAL: f64 = 1e-10;

/// Errors of a nonlinear model or run: bad settings, named by field, value and expectation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NonlinearError {
    #[error("`{field}` = {value}: expected {expected}")]
    Invalid {
        field: String,
        value: String,
        expected: String,
    },
}

fn invalid(field: &str, value: impl Into<String>, expected: impl Into<String>) -> NonlinearError {
    NonlinearError::Invalid {
        field: field.into(),
        value: value.into(),
        expected: expected.into(),
    }
}

/// A restoring force law `g(y)` of a coordinate whose linear spring is k.
#[derive(Debug, Clone, PartialEq)]
pub enum ForceLaw {
    /// A dead band of half-width `gap` (≥ 0) about `offset`: `g = k (y − offset ∓ gap)`
    /// outside, 0 inside. With `|offset| > gap` the spring is preloaded at y = 0.
    Freeplay { gap: f64, offset: f64 },
    /// Continuous, `g(0) = 0`, slope `k·slopes[j]` between `breakpoints[j−1]` and
    /// `breakpoints[j]` (strictly increasing; `slopes` has one more entry). A freeplay is
    /// `[−δ, δ]`, `[1, 0, 1]`; a bilinear spring `[y₁]`, `[1, s]`.
    PiecewiseLinear {
        breakpoints: Vec<f64>,
        slopes: Vec<f64>,
    },
    /// `g = k (linear·y + cubic·y³ + quintic·y⁵)`: coefficients relative to the linear spring
    /// (cubic in 1/unit², as Lee, Price & Wong's β: `M = K_α (α + β α³)`).
    Polynomial {
        linear: f64,
        cubic: f64,
        quintic: f64,
    },
    /// `g` interpolated linearly in a table of `displacement` (strictly increasing, ≥ 2 points)
    /// and `force` (absolute, in the input's units), extrapolated with the end slopes.
    Tabulated {
        displacement: Vec<f64>,
        force: Vec<f64>,
    },
}

/// A piecewise-linear force `g(y) = slope[j]·y + intercept[j]` on segment j, the segments
/// separated by `breakpoints` (segment 0 below the first, the last above the last).
#[derive(Debug, Clone, PartialEq)]
pub struct Segments {
    pub breakpoints: Vec<f64>,
    pub slope: Vec<f64>,
    pub intercept: Vec<f64>,
}

impl Segments {
    /// The segment of `y` (a breakpoint belongs to the segment below it).
    pub fn segment(&self, y: f64) -> usize {
        self.breakpoints.iter().take_while(|&&b| y > b).count()
    }
    /// `g(y)`.
    pub fn force(&self, y: f64) -> f64 {
        let j = self.segment(y);
        self.slope[j] * y + self.intercept[j]
    }
}

fn all_finite(field: &str, v: &[f64]) -> Result<(), NonlinearError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(invalid(
            &format!("{field}[{i}]"),
            format!("{:?}", v[i]),
            "a finite number",
        )),
        None => Ok(()),
    }
}

fn increasing(field: &str, v: &[f64]) -> Result<(), NonlinearError> {
    all_finite(field, v)?;
    match v.windows(2).position(|w| w[1] <= w[0]) {
        Some(i) => Err(invalid(
            &format!("{field}[{}]", i + 1),
            format!("{:?} after {:?}", v[i + 1], v[i]),
            "strictly increasing values",
        )),
        None => Ok(()),
    }
}

impl ForceLaw {
    /// Checks the law's parameters (field names are the model file's).
    pub fn validate(&self) -> Result<(), NonlinearError> {
        match self {
            ForceLaw::Freeplay { gap, offset } => {
                if !(gap.is_finite() && *gap >= 0.0) {
                    return Err(invalid(
                        "gap",
                        format!("{gap:?}"),
                        "a finite half-width >= 0 (the coordinate's unit)",
                    ));
                }
                if !offset.is_finite() {
                    return Err(invalid("offset", format!("{offset:?}"), "a finite number"));
                }
            }
            ForceLaw::PiecewiseLinear {
                breakpoints,
                slopes,
            } => {
                increasing("breakpoints", breakpoints)?;
                all_finite("slopes", slopes)?;
                if slopes.len() != breakpoints.len() + 1 {
                    return Err(invalid(
                        "slopes",
                        format!(
                            "{} slopes for {} breakpoints",
                            slopes.len(),
                            breakpoints.len()
                        ),
                        format!(
                            "one slope more than breakpoints ({})",
                            breakpoints.len() + 1
                        ),
                    ));
                }
            }
            ForceLaw::Polynomial {
                linear,
                cubic,
                quintic,
            } => {
                for (f, v) in [("linear", linear), ("cubic", cubic), ("quintic", quintic)] {
                    if !v.is_finite() {
                        return Err(invalid(f, format!("{v:?}"), "a finite coefficient"));
                    }
                }
            }
            ForceLaw::Tabulated {
                displacement,
                force,
            } => {
                if displacement.len() < 2 {
                    return Err(invalid(
                        "displacement",
                        format!("{} points", displacement.len()),
                        "at least 2 points",
                    ));
                }
                increasing("displacement", displacement)?;
                all_finite("force", force)?;
                if force.len() != displacement.len() {
                    return Err(invalid(
                        "force",
                        format!("{} values", force.len()),
                        format!("one per displacement ({})", displacement.len()),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The law as segments, for a spring of stiffness `k`, when it is piecewise linear (every
    /// kind but a polynomial with a cubic or quintic term).
    pub fn segments(&self, k: f64) -> Option<Segments> {
        match self {
            ForceLaw::Freeplay { gap, offset } => {
                if *gap == 0.0 {
                    Some(Segments {
                        breakpoints: vec![],
                        slope: vec![k],
                        intercept: vec![-k * offset],
                    })
                } else {
                    Some(Segments {
                        breakpoints: vec![offset - gap, offset + gap],
                        slope: vec![k, 0.0, k],
                        intercept: vec![-k * (offset - gap), 0.0, -k * (offset + gap)],
                    })
                }
            }
            ForceLaw::PiecewiseLinear {
                breakpoints,
                slopes,
            } => {
                let slope: Vec<f64> = slopes.iter().map(|s| k * s).collect();
                // The segment holding y = 0 passes through the origin; continuity fixes the rest.
                let j0 = breakpoints.iter().take_while(|&&b| 0.0 > b).count();
                let mut intercept = vec![0.0; slope.len()];
                for j in j0 + 1..slope.len() {
                    let b = breakpoints[j - 1];
                    let g = slope[j - 1] * b + intercept[j - 1];
                    intercept[j] = g - slope[j] * b;
                }
                for j in (0..j0).rev() {
                    let b = breakpoints[j];
                    let g = slope[j + 1] * b + intercept[j + 1];
                    intercept[j] = g - slope[j] * b;
                }
                Some(Segments {
                    breakpoints: breakpoints.clone(),
                    slope,
                    intercept,
                })
            }
            ForceLaw::Polynomial {
                linear,
                cubic,
                quintic,
            } => (*cubic == 0.0 && *quintic == 0.0).then(|| Segments {
                breakpoints: vec![],
                slope: vec![k * linear],
                intercept: vec![0.0],
            }),
            ForceLaw::Tabulated {
                displacement,
                force,
            } => {
                let n = displacement.len();
                let slope_of =
                    |i: usize| (force[i + 1] - force[i]) / (displacement[i + 1] - displacement[i]);
                // Segments: below the table (first slope), each interval, above (last slope).
                let mut slope = vec![slope_of(0)];
                let mut intercept = vec![force[0] - slope_of(0) * displacement[0]];
                for i in 0..n - 1 {
                    let s = slope_of(i);
                    slope.push(s);
                    intercept.push(force[i] - s * displacement[i]);
                }
                slope.push(slope_of(n - 2));
                intercept.push(force[n - 1] - slope_of(n - 2) * displacement[n - 1]);
                Some(Segments {
                    breakpoints: displacement.clone(),
                    slope,
                    intercept,
                })
            }
        }
    }

    /// `g(y)` for a spring of stiffness `k`.
    pub fn force(&self, k: f64, y: f64) -> f64 {
        match self {
            ForceLaw::Polynomial {
                linear,
                cubic,
                quintic,
            } => {
                let y2 = y * y;
                k * y * (linear + y2 * (cubic + y2 * quintic))
            }
            other => other.segments(k).map_or(f64::NAN, |s: Segments| s.force(y)),
        }
    }

    /// A short name: `freeplay`, `piecewise_linear`, `polynomial`, `tabulated`.
    pub fn kind(&self) -> &'static str {
        match self {
            ForceLaw::Freeplay { .. } => "freeplay",
            ForceLaw::PiecewiseLinear { .. } => "piecewise_linear",
            ForceLaw::Polynomial { .. } => "polynomial",
            ForceLaw::Tabulated { .. } => "tabulated",
        }
    }

    /// A length scale of the law (the coordinate's unit): the largest breakpoint or table
    /// displacement, the gap, or for a polynomial `|cubic|^(−1/2)` (where the cubic term equals
    /// the linear one); `None` for a linear law.
    pub fn scale(&self) -> Option<f64> {
        match self {
            ForceLaw::Freeplay { gap, offset } => {
                (*gap > 0.0 || *offset != 0.0).then(|| gap.max(offset.abs()))
            }
            ForceLaw::PiecewiseLinear { breakpoints, .. } => {
                breakpoints.iter().map(|b| b.abs()).reduce(f64::max)
            }
            ForceLaw::Tabulated { displacement, .. } => {
                displacement.iter().map(|b| b.abs()).reduce(f64::max)
            }
            ForceLaw::Polynomial { cubic, quintic, .. } => {
                if *cubic != 0.0 {
                    Some(cubic.abs().powf(-0.5))
                } else if *quintic != 0.0 {
                    Some(quintic.abs().powf(-0.25))
                } else {
                    None
                }
            }
        }
    }
}

/// A nonlinear restoring force on the coordinate `y = row·q`.
#[derive(Debug, Clone, PartialEq)]
pub struct Nonlinearity {
    /// What the coordinate is (`pitch`, `flap`, a mode's name, `row`), for reports.
    pub coordinate: String,
    /// `r` over the generalized coordinates q.
    pub row: Vec<f64>,
    /// The linear model's spring k on y (force per unit y).
    pub stiffness: f64,
    pub law: ForceLaw,
}

impl Nonlinearity {
    /// A validated nonlinearity.
    pub fn new(
        coordinate: impl Into<String>,
        row: Vec<f64>,
        stiffness: f64,
        law: ForceLaw,
    ) -> Result<Self, NonlinearError> {
        all_finite("row", &row)?;
        if row.iter().all(|r| *r == 0.0) {
            return Err(invalid(
                "row",
                format!("{row:?}"),
                "a row with a non-zero entry",
            ));
        }
        if !(stiffness.is_finite() && stiffness > 0.0) {
            return Err(invalid(
                "stiffness",
                format!("{stiffness:?}"),
                "a finite spring stiffness > 0 (force per unit of the coordinate)",
            ));
        }
        law.validate()?;
        Ok(Self {
            coordinate: coordinate.into(),
            row,
            stiffness,
            law,
        })
    }

    /// The feedback `φ(y) = k y − g(y)`.
    pub fn feedback(&self, y: f64) -> f64 {
        self.stiffness * y - self.law.force(self.stiffness, y)
    }
}

/// A nonlinearity resolved against a state space: `ẋ += b φ(c·x)`, outputs `+= d φ(c·x)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Feedback {
    pub c: DVector<f64>,
    pub b: DVector<f64>,
    pub d: DVector<f64>,
    /// The input combination u the force goes through (`b = B u`, `d = D u`), one entry per
    /// input of the state space it was resolved against.
    pub inputs: DVector<f64>,
    pub nonlinearity: Nonlinearity,
}

impl Feedback {
    /// Resolves `nl` against `ss`: `c` reads `row·q` from the state, `u` solves `B_f u = rowᵀ`
    /// over the state space's force inputs (the gust velocity excluded), `b = B u`, `d = D u`.
    pub fn new(ss: &StateSpace, nl: &Nonlinearity) -> Result<Self, NonlinearError> {
        let n = ss.dof();
        if nl.row.len() != n {
            return Err(invalid(
                "row",
                format!("{} entries", nl.row.len()),
                format!("one per generalized coordinate ({n})"),
            ));
        }
        let mut c = DVector::zeros(ss.states());
        for (i, r) in nl.row.iter().enumerate() {
            c[n + i] = *r;
        }
        let cols: Vec<usize> = ss
            .input_names()
            .iter()
            .enumerate()
            .filter(|(_, s)| s.as_str() != crate::statespace::GUST_INPUT)
            .map(|(j, _)| j)
            .collect();
        // M̄⁻¹ B_f u = M̄⁻¹ rᵀ over the force inputs (the top block of B is M̄⁻¹ B_f).
        let bf = DMatrix::from_fn(n, cols.len(), |i, j| ss.b()[(i, cols[j])]);
        let target = ss.mass_inverse() * DVector::from_column_slice(&nl.row);
        let svd = bf.clone().svd(true, true);
        let u = svd
            .solve(&target, 1e-12 * svd.singular_values.max())
            .map_err(|e| invalid("row", format!("{:?}", nl.row), e.to_string()))?;
        let residual = (&bf * &u - &target).norm() / target.norm().max(f64::MIN_POSITIVE);
        if residual.is_nan() || residual > INPUT_RESIDUAL {
            return Err(invalid(
                "coordinate",
                nl.coordinate.clone(),
                format!(
                    "a coordinate the model's inputs act on ({}; residual {residual:.1e})",
                    ss.input_names().join(", ")
                ),
            ));
        }
        let mut inputs = DVector::zeros(ss.b().ncols());
        for (j, &col) in cols.iter().enumerate() {
            inputs[col] = u[j];
        }
        Ok(Self {
            c,
            b: ss.b() * &inputs,
            d: ss.d() * &inputs,
            inputs,
            nonlinearity: nl.clone(),
        })
    }

    /// This feedback (resolved against an open-loop state space) carried onto `closed`, a
    /// state space with the same inputs whose first states are the open loop's (a loop closed
    /// around it, [`crate::control::closed_state_space`]): the force goes through the same
    /// input combination, now `b = B_closed u`, `d = D_closed u`, so the controller sees it as
    /// it sees any force on that input; `c` reads the same coordinate (zeros on the added
    /// states).
    pub fn carried(&self, closed: &StateSpace) -> Result<Self, NonlinearError> {
        if closed.b().ncols() != self.inputs.len() || closed.states() < self.c.len() {
            return Err(invalid(
                "feedback",
                self.nonlinearity.coordinate.clone(),
                format!(
                    "a state space with the same {} inputs and at least {} states (a loop \
                     closed around the one it was resolved against)",
                    self.inputs.len(),
                    self.c.len()
                ),
            ));
        }
        let mut c = DVector::zeros(closed.states());
        c.rows_mut(0, self.c.len()).copy_from(&self.c);
        Ok(Self {
            c,
            b: closed.b() * &self.inputs,
            d: closed.d() * &self.inputs,
            inputs: self.inputs.clone(),
            nonlinearity: self.nonlinearity.clone(),
        })
    }

    /// The coordinate measured from a moving anchor: `y = r·q − a`, `a = row·x` (an actuator
    /// that moves the spring's anchor: the spring's deflection is what the law acts on).
    pub fn anchored(mut self, row: &DVector<f64>) -> Self {
        if row.len() == self.c.len() {
            self.c -= row;
        }
        self
    }

    /// Feeds `k y − g(y)` of the output `output` back through the input `input` of `ss` (the
    /// first step's freeplay API).
    pub fn on_signals(
        ss: &StateSpace,
        output: &str,
        input: &str,
        nl: Nonlinearity,
    ) -> Result<Self, NonlinearError> {
        let out = ss
            .outputs()
            .iter()
            .position(|s| s.name == output)
            .ok_or_else(|| invalid("output", output, "an output of the state space"))?;
        let inp = ss
            .input_names()
            .iter()
            .position(|s| s == input)
            .ok_or_else(|| invalid("input", input, "an input of the state space"))?;
        if ss.d()[(out, inp)] != 0.0 {
            return Err(invalid(
                "output",
                output,
                "an output without feed-through from the input (a displacement)",
            ));
        }
        let mut inputs = DVector::zeros(ss.b().ncols());
        inputs[inp] = 1.0;
        Ok(Self {
            c: ss.c().row(out).transpose(),
            b: ss.b().column(inp).into_owned(),
            d: ss.d().column(inp).into_owned(),
            inputs,
            nonlinearity: nl,
        })
    }

    /// The coordinate's value in state `x`.
    pub fn y(&self, x: &DVector<f64>) -> f64 {
        self.c.dot(x)
    }
}

/// How a nonlinear run integrates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Exact region by region when every law is piecewise linear, else adaptive at
    /// [`ADAPTIVE_RTOL`].
    Auto,
    /// Region by region (every law must be piecewise linear).
    Exact,
    /// Dormand–Prince 5(4) at this relative tolerance.
    Adaptive { rtol: f64 },
}

/// Settings of a nonlinear run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSettings {
    pub duration_s: f64,
    /// Output step.
    pub dt_s: f64,
    pub method: Method,
    /// Stop when a nonlinear coordinate exceeds this many times its law's scale (or, for a
    /// linear law, its initial value's size): the response has diverged.
    pub divergence_factor: f64,
}

impl RunSettings {
    /// `duration_s`, `dt_s`, the default method and a divergence factor of 1e4.
    pub fn new(duration_s: f64, dt_s: f64) -> Self {
        Self {
            duration_s,
            dt_s,
            method: Method::Auto,
            divergence_factor: DIVERGENCE_FACTOR,
        }
    }
}

/// Default [`RunSettings::divergence_factor`]: an LCO of a freeplay or a hardening spring is
/// a few to a few tens of its scale; ten thousand is a diverged response.
pub const DIVERGENCE_FACTOR: f64 = 1e4;

/// A switch of a piecewise-linear nonlinearity from one segment to the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Switch {
    pub t_s: f64,
    /// Which nonlinearity (index into the feedbacks).
    pub nonlinearity: usize,
    /// Its coordinate at the switch (on the breakpoint).
    pub y: f64,
    /// The segment entered.
    pub segment: usize,
}

/// Why a nonlinear run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RunStop {
    Completed,
    /// A coordinate passed [`RunSettings::divergence_factor`] times its scale at `t_s`.
    Diverged {
        t_s: f64,
    },
}

/// A nonlinear run: the state at t = 0, dt, 2dt, … and every switch.
#[derive(Debug, Clone, PartialEq)]
pub struct NonlinearRun {
    pub t: Vec<f64>,
    pub states: Vec<DVector<f64>>,
    pub switches: Vec<Switch>,
    /// `exact` or `dopri5`.
    pub method: &'static str,
    pub stop: RunStop,
    /// Right-hand-side evaluations (adaptive) or matrix exponentials (exact).
    pub work: u64,
    /// The input `w` at every sample (empty without a [`forcing::Forcing`]).
    pub input: Vec<f64>,
}

impl NonlinearRun {
    /// A run of `method` at t = 0 from `x0`, and the state it integrates: `x0`, or with
    /// `forcing` the augmented `[x0; z0]` of the input's generator (its first input recorded).
    pub(crate) fn start(
        x0: &DVector<f64>,
        method: &'static str,
        forcing: Option<&forcing::Forcing>,
    ) -> (Self, DVector<f64>) {
        let mut run = NonlinearRun {
            t: vec![0.0],
            states: vec![x0.clone()],
            switches: vec![],
            method,
            stop: RunStop::Completed,
            work: 0,
            input: vec![],
        };
        let x = match forcing {
            Some(f) => {
                let n = x0.len();
                let mut x = DVector::zeros(n + f.signal.order());
                x.rows_mut(0, n).copy_from(x0);
                x.rows_mut(n, f.signal.order()).copy_from(&f.signal.z0);
                run.input.push(f.signal.h.dot(&f.signal.z0));
                x
            }
            None => x0.clone(),
        };
        (run, x)
    }

    /// The outputs `C x + Σ d φ(c x)` of every sample.
    pub fn outputs(&self, ss: &StateSpace, feedbacks: &[Feedback]) -> Vec<DVector<f64>> {
        self.outputs_forced(ss, feedbacks, None)
    }

    /// The outputs `C x + Σ d φ(c x) + d_w w` of every sample of a run with `forcing`.
    pub fn outputs_forced(
        &self,
        ss: &StateSpace,
        feedbacks: &[Feedback],
        forcing: Option<&forcing::Forcing>,
    ) -> Vec<DVector<f64>> {
        self.states
            .iter()
            .enumerate()
            .map(|(i, x)| {
                let mut y = ss.c() * x;
                for f in feedbacks {
                    y.axpy(f.nonlinearity.feedback(f.y(x)), &f.d, 1.0);
                }
                if let (Some(f), Some(w)) = (forcing, self.input.get(i)) {
                    y.axpy(*w, &f.feedthrough, 1.0);
                }
                y
            })
            .collect()
    }
}

fn check_run(
    ss: &StateSpace,
    feedbacks: &[Feedback],
    x0: &DVector<f64>,
    settings: &RunSettings,
) -> Result<usize, NonlinearError> {
    let (dt, duration) = (settings.dt_s, settings.duration_s);
    if !(dt.is_finite() && dt > 0.0 && duration.is_finite() && duration >= dt) {
        return Err(invalid(
            "dt",
            format!("{dt} (duration {duration})"),
            "0 < dt <= duration, finite (s)",
        ));
    }
    if duration / dt > crate::sim::MAX_SAMPLES as f64 {
        return Err(invalid(
            "dt",
            format!("{dt} (duration {duration})"),
            format!("at most {} samples", crate::sim::MAX_SAMPLES),
        ));
    }
    if x0.len() != ss.states() || x0.iter().any(|v| !v.is_finite()) {
        return Err(invalid(
            "x0",
            format!("{} states", x0.len()),
            format!("{} finite states", ss.states()),
        ));
    }
    if !(settings.divergence_factor.is_finite() && settings.divergence_factor > 1.0) {
        return Err(invalid(
            "divergence_factor",
            format!("{:?}", settings.divergence_factor),
            "a finite factor > 1",
        ));
    }
    for f in feedbacks {
        if f.c.len() != ss.states() || f.b.len() != ss.states() {
            return Err(invalid(
                "feedback",
                f.nonlinearity.coordinate.clone(),
                "a feedback resolved against this state space",
            ));
        }
    }
    Ok((duration / dt).round() as usize)
}

/// The bound past which a run has diverged: per coordinate, the factor times its law's scale
/// (or its initial size, or 1).
fn divergence_bounds(feedbacks: &[Feedback], x0: &DVector<f64>, factor: f64) -> Vec<f64> {
    feedbacks
        .iter()
        .map(|f| {
            let s = f.nonlinearity.law.scale().unwrap_or(0.0).max(f.y(x0).abs());
            factor * if s > 0.0 { s } else { 1.0 }
        })
        .collect()
}

/// Integrates the free response of `ss` with `feedbacks` from `x0`.
pub fn integrate(
    ss: &StateSpace,
    feedbacks: &[Feedback],
    x0: &DVector<f64>,
    settings: &RunSettings,
) -> Result<NonlinearRun, NonlinearError> {
    integrate_forced(ss, feedbacks, None, x0, settings)
}

/// Integrates the response of `ss` with `feedbacks` from `x0` to the input `forcing` (none:
/// the free response), exactly region by region or adaptively as [`integrate`] does, over
/// the state augmented with the input's generator ([`forcing`]).
pub fn integrate_forced(
    ss: &StateSpace,
    feedbacks: &[Feedback],
    forcing: Option<&forcing::Forcing>,
    x0: &DVector<f64>,
    settings: &RunSettings,
) -> Result<NonlinearRun, NonlinearError> {
    let steps = check_run(ss, feedbacks, x0, settings)?;
    if let Some(f) = forcing {
        let m = f.signal.order();
        let shapes_ok = f.column.len() == ss.states()
            && f.feedthrough.len() == ss.c().nrows()
            && f.signal.g.shape() == (m, m)
            && f.signal.h.len() == m;
        if !shapes_ok {
            return Err(invalid(
                "forcing",
                f.name.clone(),
                format!(
                    "an input column of this state space ({} states, {} outputs) and a square \
                     generator",
                    ss.states(),
                    ss.c().nrows()
                ),
            ));
        }
    }
    let bounds = divergence_bounds(feedbacks, x0, settings.divergence_factor);
    let piecewise: Option<Vec<Segments>> = feedbacks
        .iter()
        .map(|f| f.nonlinearity.law.segments(f.nonlinearity.stiffness))
        .collect();
    match (settings.method, piecewise) {
        (Method::Auto | Method::Exact, Some(segs)) => exact::run(
            ss,
            feedbacks,
            &segs,
            forcing,
            x0,
            steps,
            settings.dt_s,
            &bounds,
        ),
        (Method::Exact, None) => Err(invalid(
            "method",
            "exact",
            "piecewise-linear laws only (a polynomial with a cubic or quintic term needs the \
             adaptive integrator)",
        )),
        (Method::Auto, None) => adaptive::run(
            ss,
            feedbacks,
            forcing,
            x0,
            steps,
            settings.dt_s,
            ADAPTIVE_RTOL,
            &bounds,
        ),
        (Method::Adaptive { rtol }, _) => {
            if !(rtol.is_finite() && rtol > 0.0 && rtol < 1e-2) {
                return Err(invalid(
                    "rtol",
                    format!("{rtol:?}"),
                    "a relative tolerance in (0, 1e-2)",
                ));
            }
            adaptive::run(
                ss,
                feedbacks,
                forcing,
                x0,
                steps,
                settings.dt_s,
                rtol,
                &bounds,
            )
        }
    }
}

/// A freeplay in the spring of one coordinate, between a named output and input (the first
/// step's API; [`Nonlinearity`] with [`ForceLaw::Freeplay`] is the general one).
#[derive(Debug, Clone, PartialEq)]
pub struct Freeplay {
    /// Output of the state space that measures the coordinate (e.g. `beta`).
    pub output: String,
    /// Input of the state space that acts on it (e.g. `hinge_moment`).
    pub input: String,
    /// The spring's stiffness k (the linear model's), in input units per output unit.
    pub stiffness: f64,
    /// Half-width δ of the dead band (output units), ≥ 0.
    pub gap: f64,
}

/// A freeplay run: the state at t = 0, dt, 2dt, … and every switching time with its region
/// change.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeplayRun {
    pub t: Vec<f64>,
    pub states: Vec<DVector<f64>>,
    /// `(t, y, region after)`, region −1, 0 (in the gap) or +1.
    pub switches: Vec<(f64, f64, i8)>,
}

/// Integrates the free response of `ss` (its inputs at zero) from `x0` for `duration` with the
/// freeplay `fp`, recording every `dt` and every switch.
pub fn simulate_freeplay(
    ss: &StateSpace,
    fp: &Freeplay,
    x0: &DVector<f64>,
    duration: f64,
    dt: f64,
) -> Result<FreeplayRun, NonlinearError> {
    let nl = Nonlinearity {
        coordinate: fp.output.clone(),
        row: vec![],
        stiffness: fp.stiffness,
        law: ForceLaw::Freeplay {
            gap: fp.gap,
            offset: 0.0,
        },
    };
    if !(fp.stiffness.is_finite() && fp.stiffness > 0.0) {
        return Err(invalid(
            "stiffness",
            fp.stiffness.to_string(),
            "a finite stiffness > 0",
        ));
    }
    nl.law.validate()?;
    let f = Feedback::on_signals(ss, &fp.output, &fp.input, nl)?;
    let mut settings = RunSettings::new(duration, dt);
    settings.method = Method::Exact;
    settings.divergence_factor = f64::MAX;
    let run = integrate(ss, std::slice::from_ref(&f), x0, &settings)?;
    Ok(FreeplayRun {
        t: run.t,
        states: run.states,
        switches: run
            .switches
            .iter()
            .map(|s| {
                let region = if fp.gap == 0.0 {
                    0
                } else {
                    s.segment as i8 - 1
                };
                (s.t_s, s.y, region)
            })
            .collect(),
    })
}
