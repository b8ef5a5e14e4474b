//! Control surfaces, actuators and feedback around the aeroelastic state space
//! (aeroservoelasticity).
//!
//! Everything here works on named linear systems ([`Lti`]: `ẋ = Ax + Bu`, `y = Cx + Du` with
//! named inputs and outputs) and knows nothing of what the coordinates mean:
//!
//! - An [`Actuator`] turns a command `<name>_command` into a position `<name>_position` through
//!   first- or second-order dynamics, and drives a plant input with a gain. For a flap, the
//!   actuator moves the anchor of the hinge spring: it drives `hinge_moment` with the gain
//!   `k_β`, so the hinge moment is `k_β (β_a − β)` (the `−k_β β` part is the structure's). A
//!   stiff hinge follows its actuator; a soft one lets the air move the flap.
//! - [`plant_with_actuators`] puts the actuators in series with the state space at one speed:
//!   the open-loop plant that `export` writes for a control engineer, with the system's inputs
//!   and the actuator commands as inputs, and the system's outputs and the actuator positions as
//!   outputs.
//! - [`close_loop`] closes a controller ([`Lti`], possibly a static gain) from named plant
//!   outputs (sensors) to named plant inputs (commands), with positive feedback `u = K y` (the
//!   controller's own sign is the user's).
//! - [`closed_loop_sweep`] finds where the closed loop becomes unstable over a speed range (the
//!   largest real part of its eigenvalues changing sign, refined by bisection), and
//!   [`margins`] the gain and phase margins of a single loop broken at the actuator command.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use serde::Deserialize;

use crate::linalg::eigenvalues_real;
use crate::statespace::StateSpace;
use crate::system::Signal;

pub mod exact;
pub mod filters;
pub mod limits;

/// Errors of the control layer.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ControlError {
    /// A matrix of a controller or actuator has the wrong shape or a non-finite entry.
    #[error("{source_name}: `{field}` is {found}: expected {expected}")]
    Invalid {
        source_name: String,
        field: String,
        found: String,
        expected: String,
    },
    /// A controller names a signal the plant does not have.
    #[error(
        "{source_name}: `{field}` names {name:?}, which the plant does not have: expected one \
         of {available}"
    )]
    UnknownSignal {
        source_name: String,
        field: String,
        name: String,
        available: String,
    },
    /// The loop has an algebraic loop that cannot be solved (`I − D_K D_P` singular).
    #[error("the feedback loop is not well posed: I - D_controller * D_plant is singular")]
    IllPosed,
    /// An eigenvalue problem of the closed loop failed.
    #[error(transparent)]
    Linalg(#[from] crate::error::LinalgError),
    /// The plant could not be assembled at a speed.
    #[error("the plant at U = {speed}: {message}")]
    Plant { speed: f64, message: String },
}

/// A linear time-invariant system with named inputs and outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Lti {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
    pub inputs: Vec<String>,
    pub outputs: Vec<String>,
}

impl Lti {
    /// A system, its shapes and entries checked (`source_name` names it in errors).
    pub fn new(
        source_name: &str,
        (a, b, c, d): (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>),
        inputs: Vec<String>,
        outputs: Vec<String>,
    ) -> Result<Self, ControlError> {
        let (n, m, p) = (a.nrows(), inputs.len(), outputs.len());
        let shapes = [
            ("a", &a, (n, n)),
            ("b", &b, (n, m)),
            ("c", &c, (p, n)),
            ("d", &d, (p, m)),
        ];
        for (field, mat, want) in shapes {
            if mat.shape() != want {
                return Err(ControlError::Invalid {
                    source_name: source_name.into(),
                    field: field.into(),
                    found: format!("{} x {}", mat.nrows(), mat.ncols()),
                    expected: format!(
                        "{} x {} ({n} states, {m} inputs, {p} outputs)",
                        want.0, want.1
                    ),
                });
            }
            if let Some(v) = mat.iter().find(|v| !v.is_finite()) {
                return Err(ControlError::Invalid {
                    source_name: source_name.into(),
                    field: field.into(),
                    found: format!("an entry {v}"),
                    expected: "finite numbers".into(),
                });
            }
        }
        Ok(Self {
            a,
            b,
            c,
            d,
            inputs,
            outputs,
        })
    }

    /// The open-loop state space at one speed, with its input and output names.
    pub fn from_state_space(ss: &StateSpace) -> Self {
        Self {
            a: ss.a().clone(),
            b: ss.b().clone(),
            c: ss.c().clone(),
            d: ss.d().clone(),
            inputs: ss.input_names().to_vec(),
            outputs: ss.outputs().iter().map(|s| s.name.clone()).collect(),
        }
    }

    /// Number of states.
    pub fn states(&self) -> usize {
        self.a.nrows()
    }

    /// The same system with its outputs multiplied by `gain` (a controller's gain scaled).
    pub fn scaled(&self, gain: f64) -> Self {
        Self {
            c: &self.c * gain,
            d: &self.d * gain,
            ..self.clone()
        }
    }

    /// The frequency response `C (sI − A)⁻¹ B + D` at `s`.
    pub fn eval(&self, s: Complex64) -> Option<DMatrix<Complex64>> {
        let n = self.states();
        let d = self.d.map(|v| Complex64::new(v, 0.0));
        if n == 0 {
            return Some(d);
        }
        let m = DMatrix::<Complex64>::identity(n, n) * s - self.a.map(|v| Complex64::new(v, 0.0));
        let x = m.lu().solve(&self.b.map(|v| Complex64::new(v, 0.0)))?;
        Some(self.c.map(|v| Complex64::new(v, 0.0)) * x + d)
    }

    /// Reads a controller file: JSON `{"inputs": [...], "outputs": [...], "gain": [[...]]}` (a
    /// static gain, outputs × inputs) or with `"a"`, `"b"`, `"c"`, `"d"` (a state space; `d`
    /// may be omitted for zero), and optionally `"filters"`: first-order low-passes on some of
    /// its inputs, put in series before it ([`filters::with_input_filters`]).
    pub fn from_json(text: &str, source_name: &str) -> Result<Self, ControlError> {
        let invalid = |field: &str, found: String, expected: &str| {
            invalid_field(source_name, field, found, expected)
        };
        let raw: RawController = serde_json::from_str(text).map_err(|e| {
            invalid(
                "(file)",
                e.to_string(),
                "a JSON controller: inputs, outputs, gain or a, b, c (, d), and optionally filters",
            )
        })?;
        let (m, p) = (raw.inputs.len(), raw.outputs.len());
        if m == 0 || p == 0 {
            return Err(invalid(
                if m == 0 { "inputs" } else { "outputs" },
                "an empty list".into(),
                "at least one signal name",
            ));
        }
        let mats = raw.matrices(source_name)?;
        let sensor_filters = match &raw.filters {
            Some(f) => filters::parse_filters(f, &raw.inputs, source_name)?,
            None => vec![],
        };
        let controller = Self::new(source_name, mats, raw.inputs, raw.outputs)?;
        Ok(filters::with_input_filters(&controller, &sensor_filters))
    }
}

/// A controller file as written ([`Lti::from_json`]).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawController {
    inputs: Vec<String>,
    outputs: Vec<String>,
    gain: Option<Vec<Vec<f64>>>,
    a: Option<Vec<Vec<f64>>>,
    b: Option<Vec<Vec<f64>>>,
    c: Option<Vec<Vec<f64>>>,
    d: Option<Vec<Vec<f64>>>,
    filters: Option<std::collections::BTreeMap<String, filters::RawFilter>>,
    #[allow(dead_code)]
    description: Option<String>,
}

/// The [`ControlError::Invalid`] of the file `source_name`.
fn invalid_field(source_name: &str, field: &str, found: String, expected: &str) -> ControlError {
    ControlError::Invalid {
        source_name: source_name.into(),
        field: field.into(),
        found,
        expected: expected.into(),
    }
}

impl RawController {
    /// `(A, B, C, D)`: of a static gain (no states, D the gain) or of a state space (D zero
    /// unless given); every row of a matrix as long as its first (or as `m` inputs, `n`
    /// states where those fix it).
    fn matrices(&self, source_name: &str) -> Result<Matrices, ControlError> {
        let (m, p) = (self.inputs.len(), self.outputs.len());
        let matrix = |field: &str, rows: &[Vec<f64>], ncols: Option<usize>| {
            let nr = rows.len();
            let nc = ncols.unwrap_or_else(|| rows.first().map_or(0, Vec::len));
            if let Some(r) = rows.iter().position(|r| r.len() != nc) {
                return Err(invalid_field(
                    source_name,
                    field,
                    format!("row {r} of length {}", rows[r].len()),
                    &format!("rows of {nc} numbers"),
                ));
            }
            Ok(DMatrix::from_fn(nr, nc, |i, j| rows[i][j]))
        };
        Ok(match (&self.gain, &self.a, &self.b, &self.c) {
            (Some(g), None, None, None) => {
                let d = matrix("gain", g, Some(m))?;
                (
                    DMatrix::zeros(0, 0),
                    DMatrix::zeros(0, m),
                    DMatrix::zeros(d.nrows(), 0),
                    d,
                )
            }
            (None, Some(a), Some(b), Some(c)) => {
                let a = matrix("a", a, None)?;
                let n = a.nrows();
                let d = match &self.d {
                    Some(d) => matrix("d", d, Some(m))?,
                    None => DMatrix::zeros(p, m),
                };
                (a, matrix("b", b, Some(m))?, matrix("c", c, Some(n))?, d)
            }
            _ => {
                return Err(invalid_field(
                    source_name,
                    "gain",
                    "neither a gain alone nor a, b and c".into(),
                    "either \"gain\" (a static controller) or \"a\", \"b\", \"c\" and \
                     optionally \"d\" (a state space)",
                ))
            }
        })
    }
}

/// `(A, B, C, D)` of a controller.
type Matrices = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

/// The dynamics of an actuator from command to position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ActuatorDynamics {
    /// `1/(τs + 1)`.
    FirstOrder { time_constant: f64 },
    /// `ω²/(s² + 2ζωs + ω²)`.
    SecondOrder { frequency: f64, damping: f64 },
    /// A user transfer function, strictly proper, as given (its DC gain is the user's):
    /// `(b₁ s^{n−1} + … + b_n)/(s^n + a₁ s^{n−1} + … + a_n)`, normalized by the leading
    /// coefficient of the denominator ([`ActuatorDynamics::transfer`]). `numerator` holds
    /// `b₁ … b_n` and `denominator` `a₁ … a_n` in their first `order` entries (zeros after).
    /// Realized in controllable canonical form (scipy's `tf2ss`), or with limits in
    /// observability canonical form, whose first state is the position and, for a relative
    /// degree r ≥ 2, the second its rate ([`Actuator::lti`]).
    Transfer {
        numerator: [f64; MAX_TRANSFER_ORDER],
        denominator: [f64; MAX_TRANSFER_ORDER],
        order: usize,
    },
}

/// Largest order (degree of the denominator) of a transfer-function actuator.
pub const MAX_TRANSFER_ORDER: usize = 4;

/// Why a transfer function was refused: the field (`numerator` or `denominator`), what it was,
/// what was expected.
pub type TransferRefusal = (&'static str, String, String);

impl ActuatorDynamics {
    /// The first n Markov parameters `h₁ … h_n` of a transfer function of order n,
    /// `G(s) = Σ h_k s^{−k}`: `h_k = b_k − Σ_{i<k} a_i h_{k−i}` (zeros after the order; for a
    /// first- or second-order actuator, those of its transfer function). The first nonzero one
    /// is `h_r`, r the relative degree.
    pub fn markov_parameters(&self) -> [f64; MAX_TRANSFER_ORDER] {
        let mut h = [0.0; MAX_TRANSFER_ORDER];
        match *self {
            Self::FirstOrder { time_constant } => h[0] = 1.0 / time_constant,
            Self::SecondOrder { frequency, .. } => h[1] = frequency * frequency,
            Self::Transfer {
                numerator: b,
                denominator: a,
                order: n,
            } => {
                for k in 0..n {
                    h[k] = b[k] - (0..k).map(|i| a[i] * h[k - 1 - i]).sum::<f64>();
                }
            }
        }
        h
    }

    /// The relative degree (the denominator's degree less the numerator's): 1 for a first-order
    /// actuator, 2 for a second-order one.
    pub fn relative_degree(&self) -> usize {
        match *self {
            Self::FirstOrder { .. } => 1,
            Self::SecondOrder { .. } => 2,
            Self::Transfer {
                numerator: b,
                order: n,
                ..
            } => 1 + b[..n].iter().position(|c| *c != 0.0).unwrap_or(n - 1),
        }
    }

    /// A transfer-function actuator from its `numerator` and `denominator` in descending powers
    /// of s. Refused: an empty list, a non-finite coefficient, a leading zero of the
    /// denominator, a numerator of degree ≥ the denominator's (not strictly proper: the
    /// actuator has no feed-through), a denominator of degree 0 or above
    /// [`MAX_TRANSFER_ORDER`].
    pub fn transfer(numerator: &[f64], denominator: &[f64]) -> Result<Self, TransferRefusal> {
        let list = |v: &[f64]| format!("{v:?}");
        for (field, v) in [("numerator", numerator), ("denominator", denominator)] {
            if v.is_empty() {
                return Err((
                    field,
                    "an empty list".into(),
                    "coefficients in descending powers of s".into(),
                ));
            }
            if v.iter().any(|c| !c.is_finite()) {
                return Err((field, list(v), "finite coefficients".into()));
            }
        }
        if denominator[0] == 0.0 {
            return Err((
                "denominator",
                list(denominator),
                "a nonzero leading coefficient (descending powers of s, no leading zeros)".into(),
            ));
        }
        let n = denominator.len() - 1;
        // Leading zeros of the numerator do not count in its degree.
        let num = &numerator[numerator
            .iter()
            .position(|c| *c != 0.0)
            .unwrap_or(numerator.len())..];
        if n == 0 || n > MAX_TRANSFER_ORDER {
            return Err((
                "denominator",
                list(denominator),
                format!("a polynomial of degree 1 to {MAX_TRANSFER_ORDER}"),
            ));
        }
        if num.len() > n {
            return Err((
                "numerator",
                list(numerator),
                format!(
                    "a degree below the denominator's ({n}): a strictly proper transfer function \
                     (an actuator has no feed-through)"
                ),
            ));
        }
        let lead = denominator[0];
        let mut a = [0.0; MAX_TRANSFER_ORDER];
        let mut b = [0.0; MAX_TRANSFER_ORDER];
        for i in 0..n {
            a[i] = denominator[i + 1] / lead;
        }
        for (i, c) in num.iter().enumerate() {
            b[n - num.len() + i] = c / lead;
        }
        Ok(Self::Transfer {
            numerator: b,
            denominator: a,
            order: n,
        })
    }
}

/// Rate and position limits of an actuator (none by default). They are not in any linear
/// analysis (the flutter sweep, the margins, the export): the time domain enforces them as
/// saturation ([`limits`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorLimits {
    /// Largest |position| (rad for a flap): a hard stop.
    pub max_position: Option<f64>,
    /// Largest |rate| of the position (rad/s for a flap).
    pub max_rate: Option<f64>,
}

impl ActuatorLimits {
    /// True when neither limit is given.
    pub fn is_none(&self) -> bool {
        self.max_position.is_none() && self.max_rate.is_none()
    }
}

/// An actuator: `<name>_command` → `<name>_position`, driving the plant input `drives` with
/// `gain` per unit position (for a flap, `hinge_moment` with `k_β`).
#[derive(Debug, Clone, PartialEq)]
pub struct Actuator {
    pub name: String,
    pub drives: String,
    pub gain: f64,
    pub dynamics: ActuatorDynamics,
    /// Rate and position limits, enforced in the time domain only.
    pub limits: ActuatorLimits,
}

impl Actuator {
    /// Name of its command input.
    pub fn command(&self) -> String {
        format!("{}_command", self.name)
    }
    /// Name of its position output.
    pub fn position(&self) -> String {
        format!("{}_position", self.name)
    }

    /// Its dynamics as a system (strictly proper: no feed-through). A first-order actuator's
    /// state is its position, a second-order one's (δ, δ̇).
    ///
    /// A transfer function of order n without limits is realized in controllable canonical
    /// form, as scipy's `tf2ss`: `A` with `−a₁ … −a_n` in its first row and ones below the
    /// diagonal, `B = e₁`, `C = [b₁ … b_n]`. With rate or position limits, whose states must be
    /// the position and its rate, in observability canonical form (Kailath 1980, §2.1):
    /// `y = z₁`, `ż_k = z_{k+1} + h_k u` for k < n, `ż_n = −a_n z₁ − … − a₁ z_n + h_n u`, with
    /// the Markov parameters h ([`ActuatorDynamics::markov_parameters`]). So the first state is
    /// the position, and with a relative degree r ≥ 2 (h₁ = … = h_{r−1} = 0) the first r states
    /// are the position and its first r − 1 derivatives: the limits act on them as on a
    /// second-order actuator's ([`limits`]). There `1/(τs + 1)` and `ω²/(s² + 2ζωs + ω²)` are
    /// the first- and second-order actuators' matrices. (The observability form is the less
    /// accurate of the two where the Markov parameters are large: 1.0e-13 against 2.8e-16
    /// relative on tests/control_transfer.rs's third-order example, hence the controllable
    /// form where limits do not need it.)
    ///
    /// ## References
    ///
    /// T. Kailath, *Linear Systems*, Prentice-Hall, 1980, §2.1 (the observability canonical
    /// form and the Markov parameters).
    pub fn lti(&self) -> Lti {
        let (a, b, c) = match self.dynamics {
            ActuatorDynamics::FirstOrder { time_constant: t } => (
                DMatrix::from_element(1, 1, -1.0 / t),
                DMatrix::from_element(1, 1, 1.0 / t),
                DMatrix::from_element(1, 1, 1.0),
            ),
            ActuatorDynamics::SecondOrder {
                frequency: w,
                damping: z,
            } => (
                DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w * w, -2.0 * z * w]),
                DMatrix::from_row_slice(2, 1, &[0.0, w * w]),
                DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
            ),
            ActuatorDynamics::Transfer {
                numerator: b,
                denominator: a,
                order: n,
            } if self.limits.is_none() => (
                DMatrix::from_fn(n, n, |i, j| {
                    if i == 0 {
                        -a[j]
                    } else {
                        f64::from(u8::from(j + 1 == i))
                    }
                }),
                DMatrix::from_fn(n, 1, |i, _| f64::from(u8::from(i == 0))),
                DMatrix::from_fn(1, n, |_, j| b[j]),
            ),
            ActuatorDynamics::Transfer {
                denominator: a,
                order: n,
                ..
            } => {
                let h = self.dynamics.markov_parameters();
                (
                    DMatrix::from_fn(n, n, |i, j| {
                        if i + 1 == n {
                            -a[n - 1 - j]
                        } else {
                            f64::from(u8::from(j == i + 1))
                        }
                    }),
                    DMatrix::from_fn(n, 1, |i, _| h[i]),
                    DMatrix::from_fn(1, n, |_, j| f64::from(u8::from(j == 0))),
                )
            }
        };
        Lti {
            a,
            b,
            c,
            d: DMatrix::zeros(1, 1),
            inputs: vec![self.command()],
            outputs: vec![self.position()],
        }
    }
}

/// The plant outputs the controller reads (its `inputs`) and the plant inputs it drives (its
/// `outputs`), as indices into the plant's `outs` and `ins`.
pub(crate) fn loop_channels(
    controller: &Lti,
    (ins, outs): (&[String], &[String]),
    source_name: &str,
) -> Result<(Vec<usize>, Vec<usize>), ControlError> {
    let sensors = controller
        .inputs
        .iter()
        .map(|n| index_of(outs, n, source_name, "inputs"))
        .collect::<Result<_, _>>()?;
    let commands = controller
        .outputs
        .iter()
        .map(|n| index_of(ins, n, source_name, "outputs"))
        .collect::<Result<_, _>>()?;
    Ok((sensors, commands))
}

fn index_of(
    names: &[String],
    name: &str,
    source_name: &str,
    field: &str,
) -> Result<usize, ControlError> {
    names
        .iter()
        .position(|n| n == name)
        .ok_or_else(|| ControlError::UnknownSignal {
            source_name: source_name.into(),
            field: field.into(),
            name: name.into(),
            available: names.join(", "),
        })
}

/// The plant with its actuators in series: states `[x, x_act…]`, inputs the plant's then every
/// actuator's command, outputs the plant's then every actuator's position.
pub fn plant_with_actuators(plant: &Lti, actuators: &[Actuator]) -> Result<Lti, ControlError> {
    let mut out = plant.clone();
    for act in actuators {
        let drive = index_of(&out.inputs, &act.drives, &act.name, "drives")?;
        let a_lti = act.lti();
        let (n, na) = (out.states(), a_lti.states());
        let (m, p) = (out.inputs.len(), out.outputs.len());
        let mut a = DMatrix::zeros(n + na, n + na);
        a.view_mut((0, 0), (n, n)).copy_from(&out.a);
        // The position drives the plant input: B e_drive gain C_act.
        let coupling = out.b.column(drive) * (act.gain) * &a_lti.c;
        a.view_mut((0, n), (n, na)).copy_from(&coupling);
        a.view_mut((n, n), (na, na)).copy_from(&a_lti.a);
        let mut b = DMatrix::zeros(n + na, m + 1);
        b.view_mut((0, 0), (n, m)).copy_from(&out.b);
        b.view_mut((n, m), (na, 1)).copy_from(&a_lti.b);
        let mut c = DMatrix::zeros(p + 1, n + na);
        c.view_mut((0, 0), (p, n)).copy_from(&out.c);
        let feed = out.d.column(drive) * (act.gain) * &a_lti.c;
        c.view_mut((0, n), (p, na)).copy_from(&feed);
        c.view_mut((p, n), (1, na)).copy_from(&a_lti.c);
        let mut d = DMatrix::zeros(p + 1, m + 1);
        d.view_mut((0, 0), (p, m)).copy_from(&out.d);
        let mut inputs = out.inputs.clone();
        inputs.push(act.command());
        let mut outputs = out.outputs.clone();
        outputs.push(act.position());
        out = Lti {
            a,
            b,
            c,
            d,
            inputs,
            outputs,
        };
    }
    Ok(out)
}

/// The closed loop of `plant` with `controller` (positive feedback: the controller's outputs
/// are added to the plant inputs they name, its inputs are the plant outputs they name). States
/// `[x_plant, x_controller]`; inputs and outputs the plant's.
pub fn close_loop(plant: &Lti, controller: &Lti, source_name: &str) -> Result<Lti, ControlError> {
    let sensors: Vec<usize> = controller
        .inputs
        .iter()
        .map(|s| index_of(&plant.outputs, s, source_name, "inputs"))
        .collect::<Result<_, _>>()?;
    let commands: Vec<usize> = controller
        .outputs
        .iter()
        .map(|s| index_of(&plant.inputs, s, source_name, "outputs"))
        .collect::<Result<_, _>>()?;
    let (n, nk) = (plant.states(), controller.states());
    let (m, p) = (plant.inputs.len(), plant.outputs.len());
    let select = |rows: &[usize], width: usize| {
        DMatrix::from_fn(rows.len(), width, |i, j| f64::from(u8::from(rows[i] == j)))
    };
    let s = select(&sensors, p); // sensors × plant outputs
    let e = select(&commands, m).transpose(); // plant inputs × commands
                                              // c = W (D_K S C x + C_K x_K + D_K S D u), W = (I − D_K S D E)⁻¹.
    let sd = &s * &plant.d;
    let w_inv = DMatrix::identity(commands.len(), commands.len()) - &controller.d * &sd * &e;
    let w = w_inv.try_inverse().ok_or(ControlError::IllPosed)?;
    let c_x = &w * &controller.d * &s * &plant.c;
    let c_k = &w * &controller.c;
    let c_u = &w * &controller.d * &sd;
    let be = &plant.b * &e;
    let mut a = DMatrix::zeros(n + nk, n + nk);
    a.view_mut((0, 0), (n, n))
        .copy_from(&(&plant.a + &be * &c_x));
    a.view_mut((0, n), (n, nk)).copy_from(&(&be * &c_k));
    let sde = &sd * &e;
    a.view_mut((n, 0), (nk, n))
        .copy_from(&(&controller.b * (&s * &plant.c + &sde * &c_x)));
    a.view_mut((n, n), (nk, nk))
        .copy_from(&(&controller.a + &controller.b * &sde * &c_k));
    let mut b = DMatrix::zeros(n + nk, m);
    b.view_mut((0, 0), (n, m))
        .copy_from(&(&plant.b + &be * &c_u));
    b.view_mut((n, 0), (nk, m))
        .copy_from(&(&controller.b * (&sd + &sde * &c_u)));
    let de = &plant.d * &e;
    let mut c = DMatrix::zeros(p, n + nk);
    c.view_mut((0, 0), (p, n))
        .copy_from(&(&plant.c + &de * &c_x));
    c.view_mut((0, n), (p, nk)).copy_from(&(&de * &c_k));
    let d = &plant.d + &de * &c_u;
    Ok(Lti {
        a,
        b,
        c,
        d,
        inputs: plant.inputs.clone(),
        outputs: plant.outputs.clone(),
    })
}

/// The closed loop of [`closed_state_space`] in the frequency domain, at `s = iω`, around any
/// plant given by its frequency response: `plant` (outputs × inputs, named by `outputs` and
/// `inputs`) with `actuators` in series ([`plant_with_actuators`]: inputs the plant's then the
/// commands, outputs the plant's then the positions) and `controller` closing the loop with
/// positive feedback. With `y = P r + P E c` and `c = K(iω) S y`, the closed loop is
/// `y = (I − P E K S)⁻¹ P r`. Returns (outputs + positions) × the plant's inputs: for the exact
/// aerodynamics' plant, the closed loop without a rational fit.
///
/// A zero-gain controller gives `P` itself (the solve is of the identity).
pub fn closed_loop_frf(
    plant: &DMatrix<Complex64>,
    (inputs, outputs): (&[String], &[String]),
    actuators: &[Actuator],
    controller: &Lti,
    source_name: &str,
    omega: f64,
) -> Result<DMatrix<Complex64>, ControlError> {
    let s = Complex64::new(0.0, omega);
    let singular = |what: &str| {
        ControlError::Linalg(crate::error::LinalgError::Singular {
            what: what.into(),
            context: format!("s = {s} (closed-loop frequency response, {source_name})"),
        })
    };
    let (p, ins, outs) = frf_with_actuators(plant, (inputs, outputs), actuators, omega)?;
    let (sensors, commands) = loop_channels(controller, (&ins, &outs), source_name)?;
    let k = controller
        .eval(s)
        .ok_or_else(|| singular("the controller's sI − A"))?;
    let pek = p.select_columns(&commands) * k; // outputs × sensors
    let no = outs.len();
    let mut lhs = DMatrix::<Complex64>::identity(no, no);
    for (j, &row) in sensors.iter().enumerate() {
        for i in 0..no {
            lhs[(i, row)] -= pek[(i, j)];
        }
    }
    let cols: Vec<usize> = (0..inputs.len()).collect();
    lhs.lu()
        .solve(&p.select_columns(&cols))
        .ok_or_else(|| singular("I − P E K S"))
}

/// A frequency response with the names of its inputs and outputs: `(P, inputs, outputs)`.
pub(crate) type NamedResponse = (DMatrix<Complex64>, Vec<String>, Vec<String>);

/// The frequency response `plant` (outputs × inputs, named) at `s = iω` with `actuators` in
/// series, as [`plant_with_actuators`] orders it: inputs the plant's then the commands, outputs
/// the plant's then the positions.
pub(crate) fn frf_with_actuators(
    plant: &DMatrix<Complex64>,
    (inputs, outputs): (&[String], &[String]),
    actuators: &[Actuator],
    omega: f64,
) -> Result<NamedResponse, ControlError> {
    let s = Complex64::new(0.0, omega);
    if plant.shape() != (outputs.len(), inputs.len()) {
        return Err(ControlError::Invalid {
            source_name: "the plant's frequency response".into(),
            field: "shape".into(),
            found: format!("{} x {}", plant.nrows(), plant.ncols()),
            expected: format!(
                "{} outputs x {} inputs, as many as it has names",
                outputs.len(),
                inputs.len()
            ),
        });
    }
    let mut p = plant.clone();
    let mut ins = inputs.to_vec();
    let mut outs = outputs.to_vec();
    for act in actuators {
        let drive = index_of(&ins, &act.drives, &act.name, "drives")?;
        let g = act.lti().eval(s).ok_or_else(|| {
            ControlError::Linalg(crate::error::LinalgError::Singular {
                what: "the actuator's sI − A".into(),
                context: format!("s = {s} (actuator {})", act.name),
            })
        })?[(0, 0)];
        let (r, c) = p.shape();
        let mut q = DMatrix::zeros(r + 1, c + 1);
        q.view_mut((0, 0), (r, c)).copy_from(&p);
        let column = p.column(drive) * (g * act.gain);
        q.view_mut((0, c), (r, 1)).copy_from(&column);
        q[(r, c)] = g;
        p = q;
        ins.push(act.command());
        outs.push(act.position());
    }
    Ok((p, ins, outs))
}

/// Where a closed loop's stability changes along a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct StabilityChange {
    /// Speed, refined to [`CHANGE_RTOL`].
    pub speed: f64,
    /// Frequency of the critical root there (rad/s; 0 for a real root, divergence).
    pub frequency: f64,
    /// True where it becomes unstable with increasing speed, false where it recovers.
    pub onset: bool,
}

/// Relative speed tolerance of [`closed_loop_sweep`]'s bisection.
pub const CHANGE_RTOL: f64 = 1e-12;

/// Roots smaller than this fraction of the largest root's modulus are zero (rigid-body roots),
/// not instabilities: a double zero root of a free model computes at ~1e-8 of the spectrum.
const ZERO_ROOT: f64 = 1e-7;

/// The stability of `a(U)` (the closed-loop matrix) over `speeds`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoopSweep {
    /// The speeds, and at each the largest real part of a nonzero root and its frequency.
    pub abscissa: Vec<(f64, f64, f64)>,
    /// Every change of sign of the abscissa, refined.
    pub changes: Vec<StabilityChange>,
}

impl ClosedLoopSweep {
    /// The first speed at which the loop becomes unstable, if any.
    pub fn first_instability(&self) -> Option<&StabilityChange> {
        self.changes.iter().find(|c| c.onset)
    }
    /// True when the loop is already unstable at the first speed.
    pub fn unstable_at_start(&self) -> bool {
        self.abscissa.first().is_some_and(|p| p.1 > 0.0)
    }
}

/// The largest real part of a nonzero eigenvalue of `a` and the |imaginary part| of that root.
pub fn spectral_abscissa(a: &DMatrix<f64>) -> Result<(f64, f64), ControlError> {
    let values = eigenvalues_real(a, || "the closed-loop system".to_string())?;
    let scale = values.iter().map(|v| v.norm()).fold(0.0, f64::max);
    Ok(values
        .iter()
        .filter(|v| v.norm() > ZERO_ROOT * scale)
        .map(|v| (v.re, v.im.abs()))
        .fold((f64::NEG_INFINITY, 0.0), |best, v| {
            if v.0 > best.0 {
                v
            } else {
                best
            }
        }))
}

/// Sweeps `a(U)` over `speeds` (ascending) and refines each sign change of the spectral
/// abscissa by bisection.
pub fn closed_loop_sweep(
    speeds: &[f64],
    a: &dyn Fn(f64) -> Result<DMatrix<f64>, ControlError>,
) -> Result<ClosedLoopSweep, ControlError> {
    let mut abscissa = Vec::with_capacity(speeds.len());
    for &u in speeds {
        let (re, im) = spectral_abscissa(&a(u)?)?;
        abscissa.push((u, re, im));
    }
    let mut changes = vec![];
    for pair in abscissa.windows(2) {
        let ((u0, r0, _), (u1, r1, _)) = (pair[0], pair[1]);
        if (r0 > 0.0) == (r1 > 0.0) {
            continue;
        }
        let (mut lo, mut hi) = (u0, u1);
        let mut at = (0.0, 0.0);
        while (hi - lo) > CHANGE_RTOL * hi {
            let mid = 0.5 * (lo + hi);
            at = spectral_abscissa(&a(mid)?)?;
            if (at.0 > 0.0) == (r0 > 0.0) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        changes.push(StabilityChange {
            speed: 0.5 * (lo + hi),
            frequency: at.1,
            onset: r1 > 0.0,
        });
    }
    Ok(ClosedLoopSweep { abscissa, changes })
}

/// Gain and phase margins of a single loop.
#[derive(Debug, Clone, PartialEq)]
pub struct Margins {
    /// Gain margins (as factors, >1 means the gain can grow by that much) at each phase
    /// crossover frequency (rad/s) where the loop's phase is −180°.
    pub gain: Vec<(f64, f64)>,
    /// Phase margins (degrees) at each gain crossover frequency (rad/s) where |L| = 1.
    pub phase: Vec<(f64, f64)>,
    /// Unstable poles of the open loop (the margins' classical reading needs none: with some,
    /// read the Nyquist plot).
    pub open_loop_unstable: usize,
}

/// The margins of the loop `L(s) = −K(s) G(s)` broken at the single command of `controller`:
/// `G` from that command to the controller's sensors (any number) through `plant`, and positive
/// feedback `u = K y` so that the closed loop's characteristic equation is `1 + L = 0`.
/// Frequencies searched from `omega.0` to `omega.1` (rad/s) on `points` logarithmic points,
/// each crossing refined by bisection.
pub fn margins(
    plant: &Lti,
    controller: &Lti,
    source_name: &str,
    omega: (f64, f64),
    points: usize,
) -> Result<Margins, ControlError> {
    let broken = BrokenLoop::new(plant, controller, source_name)?;
    let at = |w: f64| broken.at(w).unwrap_or(Complex64::new(f64::NAN, f64::NAN));
    let (w0, w1) = omega;
    let grid: Vec<f64> = (0..points)
        .map(|i| w0 * (w1 / w0).powf(i as f64 / (points - 1).max(1) as f64))
        .collect();
    let values: Vec<Complex64> = grid.iter().map(|&w| at(w)).collect();
    let mut out = Margins {
        gain: vec![],
        phase: vec![],
        open_loop_unstable: unstable_poles(plant, controller)?,
    };
    // At ω = 0 the loop is real: a negative static loop gain is a phase crossover there (the
    // gain at which the loop would diverge statically).
    if let Some(l0) = broken.at(0.0) {
        if l0.re < 0.0 && l0.im.abs() <= 1e-12 * l0.norm() {
            out.gain.push((0.0, 1.0 / l0.norm()));
        }
    }
    for i in 1..grid.len() {
        let (l0, l1) = (values[i - 1], values[i]);
        // Phase crossover: Im L changes sign on the negative real axis.
        if (l0.im > 0.0) != (l1.im > 0.0) && l0.re < 0.0 && l1.re < 0.0 {
            let w = bisect_log(grid[i - 1], grid[i], &|w| at(w).im);
            out.gain.push((w, 1.0 / at(w).norm()));
        }
        // Gain crossover: |L| = 1.
        if (l0.norm() > 1.0) != (l1.norm() > 1.0) {
            let w = bisect_log(grid[i - 1], grid[i], &|w| at(w).norm() - 1.0);
            // Phase margins in (−180, 180].
            let mut phase = 180.0 + at(w).arg().to_degrees();
            if phase > 180.0 {
                phase -= 360.0;
            }
            out.phase.push((w, phase));
        }
    }
    Ok(out)
}

/// The loop broken at the controller's single command: `L(iω) = −K(iω) G(iω)` over the
/// controller's sensors (positive feedback, [`close_loop`]'s convention).
struct BrokenLoop<'a> {
    plant: &'a Lti,
    controller: &'a Lti,
    /// The plant outputs the controller reads, in its input order.
    sensors: Vec<usize>,
    /// The plant input the command drives.
    command: usize,
}

impl<'a> BrokenLoop<'a> {
    fn new(plant: &'a Lti, controller: &'a Lti, source_name: &str) -> Result<Self, ControlError> {
        if controller.outputs.len() != 1 {
            return Err(ControlError::Invalid {
                source_name: source_name.into(),
                field: "outputs".into(),
                found: format!("{} outputs", controller.outputs.len()),
                expected: "a single command (the loop is broken there) for gain and phase margins"
                    .into(),
            });
        }
        let sensors: Vec<usize> = controller
            .inputs
            .iter()
            .map(|s| index_of(&plant.outputs, s, source_name, "inputs"))
            .collect::<Result<_, _>>()?;
        let command = index_of(
            &plant.inputs,
            &controller.outputs[0],
            source_name,
            "outputs",
        )?;
        Ok(Self {
            plant,
            controller,
            sensors,
            command,
        })
    }

    /// `L(iω)`, `None` where either transfer function is singular.
    fn at(&self, w: f64) -> Option<Complex64> {
        let s = Complex64::new(0.0, w);
        let g = self.plant.eval(s)?;
        let k = self.controller.eval(s)?;
        let kg: Complex64 = self
            .sensors
            .iter()
            .enumerate()
            .map(|(i, &y)| k[(0, i)] * g[(y, self.command)])
            .sum();
        Some(-kg)
    }
}

/// The root of `f` in `[a, b]` (a sign change) by bisection in log ω, to 1e-12 relative.
fn bisect_log(a: f64, b: f64, f: &dyn Fn(f64) -> f64) -> f64 {
    let (mut lo, mut hi) = (a, b);
    let flo = f(lo) > 0.0;
    for _ in 0..100 {
        let mid = (lo * hi).sqrt();
        if (f(mid) > 0.0) == flo {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-12 * hi {
            break;
        }
    }
    (lo * hi).sqrt()
}

/// Unstable open-loop poles: the plant's and the controller's.
fn unstable_poles(plant: &Lti, controller: &Lti) -> Result<usize, ControlError> {
    let count = |v: &[Complex64]| v.iter().filter(|v| v.re > 0.0).count();
    Ok(
        count(&eigenvalues_real(&plant.a, || "the open loop".into())?)
            + eigenvalues_real(&controller.a, || "the controller".into())
                .map(|v| count(&v))
                .unwrap_or(0),
    )
}

/// The state space `ss` with `actuators` in series and `controller` closing the loop, over
/// `ss`'s own inputs (the actuator commands are internal; the gust, if any, stays the last
/// input): states `[x, x_actuators, x_controller]`, outputs `ss`'s then the actuator positions.
/// What `simulate --controller` integrates.
pub fn closed_state_space(
    ss: &StateSpace,
    actuators: &[Actuator],
    controller: &Lti,
    source_name: &str,
) -> Result<StateSpace, ControlError> {
    let plant = plant_with_actuators(&Lti::from_state_space(ss), actuators)?;
    let closed = close_loop(&plant, controller, source_name)?;
    loop_state_space(ss, actuators, controller.states(), closed, vec![])
}

/// `ss` with `actuators` in series, open loop or with `controller` (and its name) closing the
/// loop, and the command of the actuator `actuator` (its name, e.g. `flap`) as an input of its
/// own: what `simulate --command` integrates.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandedStateSpace {
    /// Over `ss`'s inputs; states `[x, x_actuators, x_controller]`, outputs `ss`'s, then the
    /// actuator positions, then the command `<actuator>_command` itself (C = 0, D = 1).
    pub ss: StateSpace,
    /// The command's column of B (one entry per state).
    pub column: DVector<f64>,
    /// The command's column of D (one entry per output).
    pub feedthrough: DVector<f64>,
    /// The command's name, `<actuator>_command`.
    pub command: String,
}

/// [`CommandedStateSpace`] of `ss`: the plant with its actuators in series
/// ([`plant_with_actuators`]), closed by `controller` if given ([`close_loop`]: the controller's
/// output adds to the external command), with the command of `actuator` kept as an input.
/// An actuator the model does not have is an error listing those it has.
pub fn commanded_state_space(
    ss: &StateSpace,
    actuators: &[Actuator],
    controller: Option<(&Lti, &str)>,
    actuator: &str,
) -> Result<CommandedStateSpace, ControlError> {
    let names: Vec<String> = actuators.iter().map(|a| a.name.clone()).collect();
    let which = actuators
        .iter()
        .position(|a| a.name == actuator || a.command() == actuator)
        .ok_or_else(|| ControlError::UnknownSignal {
            source_name: "--command".into(),
            field: "actuator".into(),
            name: actuator.into(),
            available: if names.is_empty() {
                "none: the model has no actuator (section.flap.actuator)".into()
            } else {
                names.join(", ")
            },
        })?;
    let plant = plant_with_actuators(&Lti::from_state_space(ss), actuators)?;
    let (closed, nk) = match controller {
        Some((k, name)) => (close_loop(&plant, k, name)?, k.states()),
        None => (plant, 0),
    };
    let input = ss.b().ncols() + which;
    let command = actuators[which].command();
    let column = closed.b.column(input).into_owned();
    let mut feedthrough = closed.d.column(input).into_owned();
    let extended = loop_state_space(
        ss,
        actuators,
        nk,
        closed,
        vec![Signal::new(command.clone(), "rad")],
    )?;
    // the command output: y = r
    let no = extended.c().nrows();
    feedthrough = feedthrough.push(1.0);
    debug_assert_eq!(feedthrough.len(), no);
    Ok(CommandedStateSpace {
        ss: extended,
        column,
        feedthrough,
        command,
    })
}

/// The loop `closed` (over the plant's inputs: `ss`'s, then the actuator commands) as a
/// [`StateSpace`] over `ss`'s inputs, with the actuator positions and then `more` outputs
/// (rows of zeros in C and D) after `ss`'s.
fn loop_state_space(
    ss: &StateSpace,
    actuators: &[Actuator],
    controller_states: usize,
    closed: Lti,
    more: Vec<Signal>,
) -> Result<StateSpace, ControlError> {
    let ni = ss.b().ncols();
    let mut extra_states: Vec<String> = actuators
        .iter()
        .flat_map(|a| (0..a.lti().states()).map(move |i| format!("{}_actuator_{i}", a.name)))
        .collect();
    extra_states.extend((0..controller_states).map(|i| format!("controller_{i}")));
    let mut extra_outputs: Vec<Signal> = actuators
        .iter()
        .map(|a| Signal::new(a.position(), "rad"))
        .collect();
    let (ns, extra) = (closed.a.nrows(), more.len());
    extra_outputs.extend(more);
    let (c, d) = if extra == 0 {
        (closed.c, closed.d.columns(0, ni).into_owned())
    } else {
        let p = closed.c.nrows();
        let mut c = DMatrix::zeros(p + extra, ns);
        c.rows_mut(0, p).copy_from(&closed.c);
        let mut d = DMatrix::zeros(p + extra, ni);
        d.rows_mut(0, p).copy_from(&closed.d.columns(0, ni));
        (c, d)
    };
    ss.with_loop(
        (closed.a, closed.b.columns(0, ni).into_owned(), c, d),
        extra_states,
        extra_outputs,
    )
    .map_err(|e| ControlError::Plant {
        speed: ss.speed(),
        message: e.to_string(),
    })
}
