//! Jobs on a model with a `nonlinear` block: one speed (`simulate`: the response, its MCAP log
//! and the limit-cycle measurement that replaces the linear growth check) and a speed sweep
//! (`lco`: amplitude and frequency against speed by time integration, continued from speed to
//! speed up and down, beside harmonic balance).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::DVector;
use serde::Serialize;

use super::{InputKind, JobError};
use crate::case::LinearModel;
use crate::control::Lti;
use crate::io::model_file::Model;
use crate::log::{common_metadata, McapLog, McapRecorder, RecorderOptions};
use crate::nonlinear::balance::{self, HarmonicSolution};
use crate::nonlinear::floquet::{floquet, harmonic_orbit, several_orbit, Floquet};
use crate::nonlinear::forcing::{Forcing, Generator};
use crate::nonlinear::lco::{measure, LcoMeasurement, LcoSettings, LcoStatus};
use crate::nonlinear::{integrate_forced, Feedback, Method, NonlinearRun, RunSettings, RunStop};
use crate::sim::waveform::Waveform;
use crate::sim::{Gust, Recorder, Sample};
use crate::statespace::{StateSpace, GUST_INPUT};
use crate::system::{InputId, IoMaps, SignalKind};
use crate::turbulence::Spectrum;

/// Settings of a nonlinear run at one speed.
#[derive(Debug, Clone, PartialEq)]
pub struct NonlinearSettings {
    pub speed: f64,
    pub duration_s: f64,
    pub dt_s: f64,
    /// Initial displacements `(name, value)`: a displacement output (`h`, `theta`, `beta`, a
    /// mode) or a nonlinearity's coordinate (`pitch`, …). Empty: [`default_release`].
    pub initial: Vec<(String, f64)>,
    /// An impulse `(input, magnitude)` added to the initial state (`x += B u`).
    pub impulse: Option<(String, f64)>,
    pub method: Method,
    pub lco: LcoSettings,
}

/// The default release of a nonlinear model: its first nonlinearity's coordinate at 1.5 times
/// its law's scale for a piecewise-linear law (just outside a freeplay), 0.1 times it for a
/// polynomial (a small disturbance of a cubic spring), 0.01 for a linear law.
pub fn default_release(model: &Model) -> Vec<(String, f64)> {
    model
        .nonlinearities()
        .first()
        .map(|nl| {
            let piecewise = nl.law.segments(nl.stiffness).is_some();
            let v = match nl.law.scale() {
                Some(s) if piecewise => 1.5 * s,
                Some(s) => 0.1 * s,
                None => 0.01,
            };
            vec![(nl.coordinate.clone(), v)]
        })
        .unwrap_or_default()
}

/// The feedbacks of the model's nonlinearities on `ss`.
pub fn feedbacks(model: &Model, ss: &StateSpace) -> Result<Vec<Feedback>, JobError> {
    model
        .nonlinearities()
        .iter()
        .enumerate()
        .map(|(i, nl)| Feedback::new(ss, nl).map_err(|e| nonlinear_error(i, e)))
        .collect()
}

fn nonlinear_error(i: usize, e: crate::nonlinear::NonlinearError) -> JobError {
    match e {
        crate::nonlinear::NonlinearError::Invalid {
            field,
            value,
            expected,
        } => JobError::InvalidSetting {
            field: format!("nonlinear[{i}].{field}"),
            value,
            expected,
        },
    }
}

fn run_error(e: crate::nonlinear::NonlinearError) -> JobError {
    match e {
        crate::nonlinear::NonlinearError::Invalid {
            field,
            value,
            expected,
        } => JobError::InvalidSetting {
            field,
            value,
            expected,
        },
    }
}

/// The initial state of `initial` and `impulse` on `ss`.
pub fn initial_state(
    model: &Model,
    ss: &StateSpace,
    fbs: &[Feedback],
    initial: &[(String, f64)],
    impulse: Option<&(String, f64)>,
) -> Result<DVector<f64>, JobError> {
    let n = ss.dof();
    let displacements = displacement_rows(ss);
    let mut x = DVector::zeros(ss.states());
    for (name, value) in initial {
        if !value.is_finite() {
            return Err(JobError::InvalidSetting {
                field: "initial".into(),
                value: format!("{name}={value}"),
                expected: "a finite displacement".into(),
            });
        }
        let row: DVector<f64> = if let Some(&r) = displacements
            .iter()
            .find(|&&r| ss.outputs()[r].name == *name)
        {
            ss.c().row(r).transpose()
        } else if let Some(f) = fbs.iter().find(|f| f.nonlinearity.coordinate == *name) {
            f.c.clone()
        } else {
            return Err(JobError::InvalidSetting {
                field: "initial".into(),
                value: name.clone(),
                expected: format!(
                    "a displacement output ({}) or a nonlinear coordinate ({})",
                    displacements
                        .iter()
                        .map(|&r| ss.outputs()[r].name.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                    fbs.iter()
                        .map(|f| f.nonlinearity.coordinate.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
        };
        // The smallest change of q that sets this coordinate.
        let q = row.rows(n, n).into_owned();
        let current = row.dot(&x);
        let norm2 = q.norm_squared();
        if norm2 == 0.0 {
            continue;
        }
        let mut v = x.rows_mut(n, n);
        v.axpy((value - current) / norm2, &q, 1.0);
    }
    if let Some((input, magnitude)) = impulse {
        let j = input_column(model, ss, input).ok_or_else(|| JobError::InvalidSetting {
            field: "input".into(),
            value: input.clone(),
            expected: format!("an input of the model ({})", ss.input_names().join(", ")),
        })?;
        if !magnitude.is_finite() {
            return Err(JobError::InvalidSetting {
                field: "impulse".into(),
                value: magnitude.to_string(),
                expected: "a finite impulse".into(),
            });
        }
        x.axpy(*magnitude, &ss.b().column(j), 1.0);
    }
    Ok(x)
}

/// The rows of `ss`'s displacement outputs ([`SignalKind::Displacement`]), in order: the
/// plant's, which a closed or commanded loop keeps ahead of its own outputs.
fn displacement_rows(ss: &StateSpace) -> Vec<usize> {
    ss.outputs()
        .iter()
        .enumerate()
        .filter(|(_, s)| s.kind == SignalKind::Displacement)
        .map(|(r, _)| r)
        .collect()
}

/// The column of `ss` of the input `name`: a model input ([`IoMaps::input`], whose columns
/// come first) or the gust velocity ([`StateSpace::gust_input`]).
fn input_column(model: &Model, ss: &StateSpace, name: &str) -> Option<usize> {
    match model.system().io().input(name) {
        Ok(id) => Some(id.index()),
        Err(_) if name == GUST_INPUT => ss.gust_input(),
        Err(_) => None,
    }
}

/// Which of the displacement outputs `rows` the periods are cut on (its index in `rows`): the
/// one that reads the first nonlinear coordinate (proportional state rows), else the first.
fn reference_output(ss: &StateSpace, rows: &[usize], fbs: &[Feedback]) -> usize {
    let Some(f) = fbs.first() else { return 0 };
    rows.iter()
        .position(|&r| reads_coordinate(ss, r, f))
        .unwrap_or(0)
}

/// Whether the output `r` reads the nonlinearity's coordinate (its state row proportional to
/// the coordinate's, to 1e-12).
fn reads_coordinate(ss: &StateSpace, r: usize, f: &Feedback) -> bool {
    let fc = f.c.normalize();
    let row = ss.c().row(r).transpose();
    let norm = row.norm();
    norm > 0.0 && ((&row / norm - &fc).amax() < 1e-12 || (&row / norm + &fc).amax() < 1e-12)
}

/// The least stable oscillatory eigenvalue of the linear model, `(re, im)`.
pub fn linear_critical(ss: &StateSpace) -> Result<(f64, f64), JobError> {
    let eig = crate::linalg::eigenvalues_real(ss.a(), || {
        format!("the linear model at U = {}", ss.speed())
    })
    .map_err(crate::error::StabilityError::from)?;
    Ok(eig
        .iter()
        .filter(|&&z| crate::roots::is_upper_oscillatory(z))
        .max_by(|a, b| a.re.total_cmp(&b.re))
        .map_or((f64::NAN, 0.0), |z| (z.re, z.im)))
}

/// A finished nonlinear run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NonlinearReport {
    pub model: String,
    pub speed: f64,
    /// What started the response: `release`, `impulse:<input>`, or a gust (`gust-1cos`,
    /// `gust-file`), with any release or impulse added.
    pub input: String,
    /// The controller closing the loop around the model's actuators (its file), if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller: Option<String>,
    /// `exact` (region by region) or `dopri5`.
    pub integrator: String,
    /// `coordinate: kind` of each nonlinearity.
    pub nonlinearities: Vec<String>,
    /// Re and Im of the linear model's least stable oscillatory root (1/s, rad/s): Re > 0 is
    /// past the linear flutter speed.
    pub linear_growth_rate: f64,
    pub linear_frequency: f64,
    pub lco: LcoMeasurement,
    /// The Floquet multipliers of a settled limit cycle (none otherwise, or where the
    /// shooting failed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub floquet: Option<Floquet>,
    pub switches: usize,
    pub samples: usize,
    pub t_end_s: f64,
    /// `completed` or `diverged` (a coordinate past its divergence bound).
    pub stop_reason: String,
    /// Integrator work: matrix exponentials (exact) or right-hand sides (dopri5).
    pub work: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub out: Option<PathBuf>,
    pub messages: u64,
    /// The topics of the log that received a message (for its layout).
    #[serde(skip)]
    pub topics: Vec<String>,
    /// The Foxglove layout written beside the log (set by the binary that commits both).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub layout: Option<PathBuf>,
    /// The last state (for continuation).
    #[serde(skip)]
    pub last_state: Vec<f64>,
    /// Rows `[t, outputs…, gust w]` of at most [`HISTORY_POINTS`] samples, for a time plot.
    #[serde(skip)]
    pub history: Vec<Vec<f64>>,
    /// The names of the history's columns after t: the state space's outputs (the actuator
    /// positions of a closed loop included), then [`super::GUST_COLUMN`] with a gust.
    #[serde(skip)]
    pub history_names: Vec<String>,
}

/// Samples kept in [`NonlinearReport::history`] (as the linear job keeps for its plots).
pub const HISTORY_POINTS: usize = 4000;

/// What drives a nonlinear run besides its release: a gust, turbulence or a commanded
/// deflection (one of them at most), and a controller closing a loop around the model's
/// actuators (named by its file in errors and reports).
#[derive(Debug, Clone, Copy, Default)]
pub struct Drive<'a> {
    pub gust: Option<&'a Gust>,
    pub controller: Option<(&'a Lti, &'a str)>,
    /// Continuous turbulence: its spectrum and the seed of the realization, drawn at the run's
    /// step over its duration as the linear job draws it (the same seed, the same samples).
    pub turbulence: Option<(&'a Spectrum, u64)>,
    /// A commanded deflection r(t) of the actuator named (e.g. `flap`): the actuators in
    /// series ([`crate::control::commanded_state_space`]), the loop closed by the controller
    /// if one is given (r adds to its output).
    pub command: Option<(&'a str, &'a Waveform)>,
}

/// Relative agreement of an actuator's gain with the spring `α k` of a nonlinearity acting
/// through the input it drives, for the actuator to be the spring's anchor (a flap's actuator
/// drives `hinge_moment` with exactly `k_β`; rounding of a product is far below this).
const ANCHOR_RTOL: f64 = 1e-9;

/// The loop of `drive.controller` closed around `ss` with the model's actuators, and the
/// feedbacks carried onto it; a nonlinearity whose spring an actuator anchors (it drives the
/// nonlinearity's input, alone, with the gain `α k`) acts on the spring's deflection
/// `r·q − position`.
fn close_nonlinear_loop(
    model: &Model,
    ss: &StateSpace,
    fbs: &[Feedback],
    (controller, name): (&Lti, &str),
) -> Result<(StateSpace, Vec<Feedback>), JobError> {
    let actuators = model.actuators();
    let refuse = |expected: String| JobError::InvalidSetting {
        field: "controller".into(),
        value: name.into(),
        expected,
    };
    check_actuators(&actuators, refuse)?;
    let closed = crate::control::closed_state_space(ss, &actuators, controller, name)
        .map_err(|e| refuse(e.to_string()))?;
    let out = loop_feedbacks(model.system().io(), &actuators, fbs, &closed)?;
    Ok((closed, out))
}

/// The actuators of a loop around a nonlinear model: at least one, none with rate or position
/// limits (a saturation is itself a nonlinearity; not supported with a nonlinear structure
/// yet). `refuse` names the option.
fn check_actuators(
    actuators: &[crate::control::Actuator],
    refuse: impl Fn(String) -> JobError,
) -> Result<(), JobError> {
    if actuators.is_empty() {
        return Err(refuse(
            "a model with an actuator to command (section.flap.actuator, docs/control.md)".into(),
        ));
    }
    if let Some(a) = actuators.iter().find(|a| !a.limits.is_none()) {
        return Err(refuse(format!(
            "actuators without rate or position limits on a nonlinear model (`{}` has limits: \
             they are not supported with a nonlinear structure yet)",
            a.name
        )));
    }
    Ok(())
}

/// The loop of `drive.command` around `ss`: the actuators in series, closed by the
/// controller if given, the command an input of its own driven by its waveform
/// ([`Generator::of_waveform`], at the run's step), and the feedbacks carried onto it as
/// [`close_nonlinear_loop`] carries them.
fn command_nonlinear_loop(
    model: &Model,
    ss: &StateSpace,
    fbs: &[Feedback],
    (actuator, waveform): (&str, &Waveform),
    controller: Option<(&Lti, &str)>,
    (dt_s, duration_s): (f64, f64),
) -> Result<(StateSpace, Vec<Feedback>, Forcing), JobError> {
    let actuators = model.actuators();
    let refuse = |expected: String| JobError::InvalidSetting {
        field: "command".into(),
        value: actuator.into(),
        expected,
    };
    check_actuators(&actuators, refuse)?;
    let commanded = crate::control::commanded_state_space(ss, &actuators, controller, actuator)
        .map_err(|e| refuse(e.to_string()))?;
    let out = loop_feedbacks(model.system().io(), &actuators, fbs, &commanded.ss)?;
    let forcing = Forcing {
        column: commanded.column,
        feedthrough: commanded.feedthrough,
        signal: Generator::of_waveform(waveform, dt_s, duration_s).map_err(run_error)?,
        name: commanded.command,
    };
    Ok((commanded.ss, out, forcing))
}

/// The feedbacks `fbs` of the open loop (of the system whose maps are `io`) carried onto
/// `closed` (a loop around it through `actuators`), each anchored to the position of an
/// actuator that anchors its spring.
fn loop_feedbacks(
    io: &IoMaps,
    actuators: &[crate::control::Actuator],
    fbs: &[Feedback],
    closed: &StateSpace,
) -> Result<Vec<Feedback>, JobError> {
    let mut out = Vec::with_capacity(fbs.len());
    for (i, f) in fbs.iter().enumerate() {
        let mut g = f.carried(closed).map_err(|e| nonlinear_error(i, e))?;
        let scale = f.inputs.amax();
        for a in actuators {
            let Ok(j) = io.input(&a.drives).map(InputId::index) else {
                continue;
            };
            let alone = f
                .inputs
                .iter()
                .enumerate()
                .all(|(l, v)| l == j || v.abs() <= ANCHOR_RTOL * scale);
            let alpha = f.inputs[j];
            let spring = alpha * f.nonlinearity.stiffness;
            if !(alone && spring != 0.0 && (a.gain / spring - 1.0).abs() <= ANCHOR_RTOL) {
                continue;
            }
            if let Some(r) = closed.outputs().iter().position(|s| s.name == a.position()) {
                g = g.anchored(&closed.c().row(r).transpose());
            }
        }
        out.push(g);
    }
    Ok(out)
}

/// The response at one speed: integrated, measured, and logged to `out` when given.
pub fn run(
    model: &Model,
    fitted: &LinearModel,
    settings: &NonlinearSettings,
    x0: Option<&DVector<f64>>,
    out: Option<&Path>,
) -> Result<NonlinearReport, JobError> {
    run_driven(model, fitted, settings, Drive::default(), x0, out)
}

/// [`run`] with a gust, turbulence or a command, and a controller ([`Drive`]): the nonlinear
/// forces are fed back on the linear part, which is the closed loop of
/// [`crate::control::closed_state_space`] (plant, actuators in series, controller) when a
/// controller is given, the commanded loop of [`crate::control::commanded_state_space`] with a
/// command, and the gust (a 1-cos gust, a table, a turbulence realization) or the command is
/// one more input of it ([`crate::nonlinear::forcing`]). Driven, the response starts at rest
/// unless `settings` give a release or an impulse. `x0` is over the open loop's states (the
/// actuators and controller start at rest) or over all the states of the loop (a
/// continuation). `fitted` must hold the gust column's fit for a gust or turbulence
/// ([`super::fit_for`] with that input).
pub fn run_driven(
    model: &Model,
    fitted: &LinearModel,
    settings: &NonlinearSettings,
    drive: Drive,
    x0: Option<&DVector<f64>>,
    out: Option<&Path>,
) -> Result<NonlinearReport, JobError> {
    check_drive(settings, &drive)?;
    let open = fitted.state_space(model.system(), settings.speed)?;
    let open_fbs = feedbacks(model, &open)?;
    let realized = realize_turbulence(settings, &drive)?;
    let gust = drive.gust.or(realized.as_ref());
    let x_open = match x0 {
        Some(x) => x.clone(),
        None => start_state(model, settings, &drive, &open, &open_fbs)?,
    };
    let (ss, fbs, command) = driven_loop(model, settings, &drive, &open, &open_fbs)?;
    let x0 = loop_state(&x_open, &open, &ss)?;
    let forcing = match (gust, command) {
        (Some(g), _) => Some(gust_forcing(&ss, g)?),
        (None, c) => c,
    };
    let mut rs = RunSettings::new(settings.duration_s, settings.dt_s);
    rs.method = settings.method;
    let run = integrate_forced(&ss, &fbs, forcing.as_ref(), &x0, &rs).map_err(run_error)?;
    let outputs = run.outputs_forced(&ss, &fbs, forcing.as_ref());
    let displacements = displacement_rows(&ss);
    let reference = reference_output(&open, &displacement_rows(&open), &open_fbs);
    let lco = measure_outputs(&ss, &run, &outputs, (&displacements, reference), settings);
    let (re, im) = linear_critical(&ss)?;
    // A cycle is autonomous once the gust has passed: Floquet only then.
    let quiet_from = forcing.as_ref().map_or(0.0, |f| f.signal.quiet_from);
    let floquet = settled_floquet(&ss, &fbs, &run, &lco, settings, quiet_from);
    // The gust velocity of a gust or turbulence (a command is an output of its loop already).
    let gust_w = |i: usize| gust.and_then(|_| run.input.get(i).copied());
    let record = (&run.t[..], &run.states[..], &outputs[..]);
    let summary = out
        .map(|path| write_log(model, fitted, settings, &ss, record, &gust_w, &lco, path))
        .transpose()?;
    let (history, history_names) = thinned_history(&ss, &run.t, &outputs, gust.is_some(), &gust_w);
    let (messages, topics) = summary.map_or((0, Vec::new()), |s| (s.messages, s.topics));
    Ok(NonlinearReport {
        model: model.name().to_string(),
        speed: settings.speed,
        input: drive_name(&drive, settings.impulse.as_ref()),
        controller: drive.controller.map(|(_, n)| n.to_string()),
        integrator: run.method.to_string(),
        nonlinearities: described_nonlinearities(model),
        linear_growth_rate: re,
        linear_frequency: im,
        lco,
        floquet,
        switches: run.switches.len(),
        samples: run.t.len(),
        t_end_s: run.t.last().copied().unwrap_or(0.0),
        stop_reason: stop_reason(&run.stop).into(),
        work: run.work,
        out: out.map(Path::to_path_buf),
        messages,
        topics,
        layout: None,
        last_state: run
            .states
            .last()
            .map(|x| x.as_slice().to_vec())
            .unwrap_or_default(),
        history,
        history_names,
    })
}

/// The state a run starts from over the open loop `open`: `settings`' initial displacements
/// and impulse, or (neither given, nothing driving) the model's default release.
fn start_state(
    model: &Model,
    settings: &NonlinearSettings,
    drive: &Drive,
    open: &StateSpace,
    open_fbs: &[Feedback],
) -> Result<DVector<f64>, JobError> {
    let driven = drive.gust.is_some() || drive.turbulence.is_some() || drive.command.is_some();
    let released = settings.initial.is_empty() && settings.impulse.is_none();
    let initial = if released && !driven {
        default_release(model)
    } else {
        settings.initial.clone()
    };
    initial_state(model, open, open_fbs, &initial, settings.impulse.as_ref())
}

/// How a run stopped, as reports say it.
fn stop_reason(stop: &RunStop) -> &'static str {
    match stop {
        RunStop::Completed => "completed",
        RunStop::Diverged { .. } => "diverged",
    }
}

/// `coordinate: kind` of each nonlinearity, for reports.
fn described_nonlinearities(model: &Model) -> Vec<String> {
    model
        .nonlinearities()
        .iter()
        .map(|n| format!("{}: {}", n.coordinate, n.law.kind()))
        .collect()
}

/// The checks of [`run_driven`]'s settings that come before any work: a finite speed > 0 and
/// at most one of a gust, turbulence or a command.
fn check_drive(settings: &NonlinearSettings, drive: &Drive) -> Result<(), JobError> {
    if !(settings.speed.is_finite() && settings.speed > 0.0) {
        return Err(JobError::InvalidSetting {
            field: "speed".into(),
            value: format!("{:?}", settings.speed),
            expected: "a finite airspeed > 0 (model units)".into(),
        });
    }
    let inputs = [
        drive.gust.is_some(),
        drive.turbulence.is_some(),
        drive.command.is_some(),
    ];
    if inputs.iter().filter(|v| **v).count() > 1 {
        return Err(JobError::InvalidSetting {
            field: "input".into(),
            value: "a gust, turbulence and a command together".into(),
            expected: "one of a gust, turbulence or a command".into(),
        });
    }
    Ok(())
}

/// The turbulence realization of `drive` over the run (the linear job's: the same filter,
/// seed, step and number of samples), if it has turbulence and the run's step is valid.
fn realize_turbulence(
    settings: &NonlinearSettings,
    drive: &Drive,
) -> Result<Option<Gust>, JobError> {
    let samples = (settings.duration_s / settings.dt_s).round();
    Ok(match drive.turbulence {
        // The checks of the run's settings come first (a NaN step draws nothing).
        Some((spectrum, seed)) if samples.is_finite() && samples >= 1.0 => {
            Some(super::turbulence_gust(
                spectrum,
                seed,
                (settings.speed, settings.duration_s, settings.dt_s),
                samples as u64 + 1,
            )?)
        }
        _ => None,
    })
}

/// The linear part of a driven run and its feedbacks: the commanded loop (and the command's
/// forcing), the closed loop, or the open loop.
fn driven_loop(
    model: &Model,
    settings: &NonlinearSettings,
    drive: &Drive,
    open: &StateSpace,
    open_fbs: &[Feedback],
) -> Result<(StateSpace, Vec<Feedback>, Option<Forcing>), JobError> {
    Ok(match (drive.command, drive.controller) {
        (Some(c), k) => {
            let timing = (settings.dt_s, settings.duration_s);
            let (ss, fbs, f) = command_nonlinear_loop(model, open, open_fbs, c, k, timing)?;
            (ss, fbs, Some(f))
        }
        (None, Some(k)) => {
            let (ss, fbs) = close_nonlinear_loop(model, open, open_fbs, k)?;
            (ss, fbs, None)
        }
        (None, None) => (open.clone(), open_fbs.to_vec(), None),
    })
}

/// The start over the loop's states: `x_open` over all of them (a continuation), or over the
/// open loop's (the actuators and controller at rest).
fn loop_state(
    x_open: &DVector<f64>,
    open: &StateSpace,
    ss: &StateSpace,
) -> Result<DVector<f64>, JobError> {
    let mut x0 = DVector::zeros(ss.states());
    if x_open.len() == ss.states() {
        x0.copy_from(x_open);
    } else if x_open.len() == open.states() {
        x0.rows_mut(0, open.states()).copy_from(x_open);
    } else {
        return Err(JobError::InvalidSetting {
            field: "x0".into(),
            value: format!("{} states", x_open.len()),
            expected: format!(
                "{} states (the open loop's) or {} (the loop's)",
                open.states(),
                ss.states()
            ),
        });
    }
    Ok(x0)
}

/// The limit-cycle measurement of a run's displacement outputs (the rows `displacements`, the
/// periods cut on the `reference`-th), its initial size the largest |y| of the first tenth.
fn measure_outputs(
    ss: &StateSpace,
    run: &NonlinearRun,
    outputs: &[DVector<f64>],
    (displacements, reference): (&[usize], usize),
    settings: &NonlinearSettings,
) -> LcoMeasurement {
    let names: Vec<String> = displacements
        .iter()
        .map(|&r| ss.outputs()[r].name.clone())
        .collect();
    let series: Vec<Vec<f64>> = displacements
        .iter()
        .map(|&r| outputs.iter().map(|y| y[r]).collect())
        .collect();
    let initial_size = series[reference]
        .iter()
        .take((0.1 * series[reference].len() as f64) as usize + 1)
        .fold(0.0_f64, |m, y| m.max(y.abs()));
    let diverged = matches!(run.stop, RunStop::Diverged { .. });
    measure(
        &run.t,
        &series,
        &names,
        reference,
        initial_size,
        diverged,
        &settings.lco,
    )
}

/// At most [`HISTORY_POINTS`] rows `[t, outputs…, gust velocity]` of the run (and the last)
/// for the report, with their column names.
fn thinned_history(
    ss: &StateSpace,
    t: &[f64],
    outputs: &[DVector<f64>],
    gust: bool,
    gust_w: &dyn Fn(usize) -> Option<f64>,
) -> (Vec<Vec<f64>>, Vec<String>) {
    let every = (t.len() / HISTORY_POINTS).max(1);
    let history: Vec<Vec<f64>> = (0..t.len())
        .filter(|i| i % every == 0 || *i + 1 == t.len())
        .map(|i| {
            std::iter::once(t[i])
                .chain(outputs[i].iter().copied())
                .chain(gust_w(i))
                .collect()
        })
        .collect();
    let names: Vec<String> = ss
        .outputs()
        .iter()
        .map(|s| s.name.clone())
        .chain(gust.then(|| super::GUST_COLUMN.to_string()))
        .collect();
    (history, names)
}

/// The input a run reports: the gust's, turbulence's or command's name, `impulse:NAME`, or
/// `release`.
fn drive_name(drive: &Drive, impulse: Option<&(String, f64)>) -> String {
    match (drive, impulse) {
        (Drive { gust: Some(g), .. }, _) => InputKind::Gust((*g).clone()).name(),
        (
            Drive {
                turbulence: Some((spectrum, seed)),
                ..
            },
            _,
        ) => InputKind::Turbulence {
            spectrum: **spectrum,
            seed: *seed,
        }
        .name(),
        (
            Drive {
                command: Some((actuator, waveform)),
                ..
            },
            _,
        ) => InputKind::Command {
            actuator: actuator.to_string(),
            waveform: (*waveform).clone(),
        }
        .name(),
        (_, Some((i, _))) => format!("impulse:{i}"),
        _ => "release".into(),
    }
}

/// The gust input of `ss` (its [`GUST_INPUT`] column) driven by `gust`.
fn gust_forcing(ss: &StateSpace, gust: &Gust) -> Result<Forcing, JobError> {
    let j = ss.gust_input().ok_or_else(|| JobError::InvalidSetting {
        field: "input".into(),
        value: InputKind::Gust(gust.clone()).name(),
        expected: "a linear model fitted with its gust column (job::fit_for with a gust \
                   input; a modal model needs aero.gust)"
            .into(),
    })?;
    Ok(Forcing {
        column: ss.b().column(j).into_owned(),
        feedthrough: ss.d().column(j).into_owned(),
        signal: Generator::of_gust(gust).map_err(run_error)?,
        name: GUST_INPUT.into(),
    })
}

/// The Floquet multipliers of a settled cycle, from the last recorded state over the last
/// period (none for any other status, or where the shooting fails).
fn settled_floquet(
    ss: &StateSpace,
    fbs: &[Feedback],
    run: &crate::nonlinear::NonlinearRun,
    lco: &LcoMeasurement,
    settings: &NonlinearSettings,
    quiet_from: f64,
) -> Option<Floquet> {
    let states = &run.states;
    let period = lco.period_s.filter(|_| lco.status == LcoStatus::Settled)?;
    let t_end = run.t.last().copied().unwrap_or(0.0);
    if quiet_from > t_end - 2.0 * period {
        return None;
    }
    let k = ((period / settings.dt_s).ceil() as usize + 1).min(states.len());
    let orbit: Vec<DVector<f64>> = states[states.len() - k..].iter().rev().cloned().collect();
    floquet(ss, fbs, &orbit, period, settings.dt_s, settings.method).ok()
}

#[allow(clippy::too_many_arguments)]
fn write_log(
    model: &Model,
    fitted: &LinearModel,
    settings: &NonlinearSettings,
    ss: &StateSpace,
    (t, states, outputs): (&[f64], &[DVector<f64>], &[DVector<f64>]),
    gust_w: &dyn Fn(usize) -> Option<f64>,
    lco: &LcoMeasurement,
    path: &Path,
) -> Result<crate::log::LogSummary, JobError> {
    let mut s = BTreeMap::new();
    s.insert("speed".to_string(), settings.speed.to_string());
    s.insert("dt_s".to_string(), settings.dt_s.to_string());
    s.insert("duration_s".to_string(), settings.duration_s.to_string());
    s.insert("method".to_string(), format!("{:?}", settings.method));
    let mut metadata = common_metadata(&model.info(), s);
    let mut nl = BTreeMap::new();
    nl.insert(
        "lco".to_string(),
        serde_json::to_string(lco).unwrap_or_default(),
    );
    metadata.push(("nonlinear", nl));
    let rfa_json = super::rfa_attachment(&fitted.fit, None);
    let attachments = [(
        "rfa.json",
        "application/json",
        serde_json::to_vec_pretty(&rfa_json).unwrap_or_default(),
    )];
    let mut rec = McapRecorder::create(
        path,
        &metadata,
        &attachments,
        model.system(),
        ss,
        RecorderOptions {
            gust: gust_w(0).is_some(),
            ..RecorderOptions::default()
        },
    )?;
    for (i, ((t_s, x), y)) in t.iter().zip(states).zip(outputs).enumerate() {
        rec.record(&Sample {
            t_s: *t_s,
            state: x.as_slice(),
            outputs: y.as_slice(),
            gust_m_s: gust_w(i),
        })?;
    }
    Ok(rec.finish()?)
}

/// The report in words.
pub fn report_text(r: &NonlinearReport) -> String {
    let mut s = format!(
        "{} at U = {}: nonlinear ({}), integrated {} ({} samples to t = {} s, {} switches)\n",
        r.model,
        r.speed,
        r.nonlinearities.join(", "),
        if r.integrator == "exact" {
            "exactly region by region".to_string()
        } else {
            "by Dormand-Prince 5(4)".to_string()
        },
        r.samples,
        r.t_end_s,
        r.switches
    );
    s += &format!("input: {}", r.input);
    if let Some(c) = &r.controller {
        s += &format!("; loop closed by {c} around the actuators");
    }
    s += "\n";
    s += &format!(
        "{}: least stable root {:.6} ± {:.6}i ({})\n",
        if r.controller.is_some() {
            "linear closed loop"
        } else {
            "linear model"
        },
        r.linear_growth_rate,
        r.linear_frequency,
        if r.linear_growth_rate > 0.0 {
            "past linear flutter: the linear response would grow"
        } else {
            "below linear flutter: the linear response decays"
        }
    );
    s += &lco_text(&r.lco);
    if let Some(f) = &r.floquet {
        s += &format!(
            "Floquet multipliers (period {:.9} s after {} shooting steps, closing to {:.1e}): largest |mu| {:.6} besides the trivial one ({}), trivial |mu - 1| = {:.1e}\n",
            f.period_s,
            f.iterations,
            f.residual,
            f.max_modulus,
            if f.stable { "stable" } else { "unstable" },
            f.trivial_error
        );
    }
    if let Some(out) = &r.out {
        s += &format!("log: {} ({} messages)\n", out.display(), r.messages);
    }
    if let Some(p) = &r.layout {
        s += &format!(
            "layout: {} (Foxglove: Layouts > Import from file)\n",
            p.display()
        );
    }
    s
}

/// The measurement's lines of [`report_text`]: the status, the periods and spreads, and the
/// amplitude table.
fn lco_text(l: &LcoMeasurement) -> String {
    let mut s = format!("response: {}", l.status.name());
    if let (Some(f), Some(sa), Some(sp)) = (l.frequency_hz, l.amplitude_spread, l.period_spread) {
        s += &format!(
            " ({} periods of {} used; period-to-period spread {:.1e} in amplitude, {:.1e} in period)\n  frequency {:.6} Hz ({:.6} rad/s)\n",
            l.periods_used,
            l.reference,
            sa,
            sp,
            f,
            2.0 * std::f64::consts::PI * f
        );
    } else {
        s += "\n";
    }
    s += &format!(
        "  {:<12} {:>14} {:>14} {:>14} {:>14}\n",
        "output", "peak", "half range", "rms", "1st harmonic"
    );
    for a in &l.amplitudes {
        s += &format!(
            "  {:<12} {:>14.6e} {:>14.6e} {:>14.6e} {:>14.6e}\n",
            a.name, a.peak, a.half_range, a.rms, a.first_harmonic
        );
    }
    s
}

/// Which way a sweep runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    Up,
    Down,
}

impl Direction {
    /// `up` or `down`, as the JSON and CSV write it.
    pub fn name(self) -> &'static str {
        match self {
            Direction::Up => "up",
            Direction::Down => "down",
        }
    }
}

/// Settings of an LCO sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSettings {
    /// Increasing speeds.
    pub speeds: Vec<f64>,
    pub duration_s: f64,
    pub dt_s: f64,
    pub initial: Vec<(String, f64)>,
    pub method: Method,
    pub lco: LcoSettings,
    pub up: bool,
    pub down: bool,
    /// Also the harmonic-balance branches (every nonlinearity odd; one or several).
    pub harmonic_balance: bool,
    /// A controller (and its name: its file) closing a loop around the model's actuators: the
    /// linear part of every run, of harmonic balance and of the flutter speed is the closed
    /// loop ([`crate::control::closed_state_space`]).
    pub controller: Option<(Lti, String)>,
}

/// One point of a bifurcation diagram.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LcoPoint {
    pub speed: f64,
    /// Per displacement output: half the peak-to-peak (time integration) or the first-harmonic
    /// amplitude (harmonic balance); 0 for a decayed response.
    pub amplitude: BTreeMap<String, f64>,
    /// Hz (NaN-free: 0 without periods).
    pub frequency: f64,
    /// `time_integration` or `harmonic_balance`.
    pub method: String,
    /// `up`/`down` for time integration; none for harmonic balance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub direction: Option<Direction>,
    /// A settled LCO or a decayed response (time integration); a stable branch (harmonic
    /// balance).
    pub stable: bool,
    /// The measurement's status (time integration).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub status: Option<LcoStatus>,
    /// The largest Floquet multiplier |μ| other than the trivial one of a settled cycle
    /// (time integration): below 1, stable.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub floquet_max: Option<f64>,
    /// `|μ − 1|` of its trivial multiplier: the accuracy check of the monodromy matrix.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub floquet_trivial_error: Option<f64>,
    /// Harmonic balance: how the shooting from the point's one-harmonic cycle ended,
    /// `converged` (the Floquet fields are its multipliers) or `failed: <why>` (none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shooting: Option<String>,
}

/// A bifurcation diagram.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepReport {
    pub model: String,
    /// The output the amplitudes are measured on first (the nonlinear coordinate's).
    pub reference: String,
    pub points: Vec<LcoPoint>,
    /// The lowest speed of the up sweep with a settled LCO.
    pub onset: Option<f64>,
    /// The linear model's flutter speed within the sweep (least stable root crossing zero,
    /// bisected), if any.
    pub linear_flutter_speed: Option<f64>,
    /// Speeds of the sweep, first and last, and their number.
    pub speeds: (f64, f64, usize),
    /// The controller closing the loop (its file), if any: then the flutter speed, the runs
    /// and harmonic balance are the closed loop's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller: Option<String>,
    pub warnings: Vec<String>,
}

/// Bisection of the linear flutter speed to this relative accuracy.
const FLUTTER_RTOL: f64 = 1e-9;

/// The linear flutter speed between the sweep's speeds (Re of the least stable oscillatory
/// root crossing zero upward, bisected).
pub fn linear_flutter_speed(
    model: &Model,
    fitted: &LinearModel,
    speeds: &[f64],
) -> Result<Option<f64>, JobError> {
    loop_flutter_speed(model, fitted, speeds, None)
}

/// [`linear_flutter_speed`] of the loop closed by `controller` around the model's actuators
/// (the open loop without one).
pub fn loop_flutter_speed(
    model: &Model,
    fitted: &LinearModel,
    speeds: &[f64],
    controller: Option<(&Lti, &str)>,
) -> Result<Option<f64>, JobError> {
    let re = |u: f64| -> Result<f64, JobError> {
        Ok(linear_critical(&linear_part(model, fitted, u, controller)?.0)?.0)
    };
    let mut prev: Option<(f64, f64)> = None;
    for &u in speeds {
        let r = re(u)?;
        if let Some((u0, r0)) = prev {
            if r0 < 0.0 && r >= 0.0 {
                let (mut lo, mut hi) = (u0, u);
                while hi - lo > FLUTTER_RTOL * hi {
                    let mid = 0.5 * (lo + hi);
                    if re(mid)? < 0.0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                return Ok(Some(0.5 * (lo + hi)));
            }
        }
        prev = Some((u, r));
    }
    Ok(None)
}

/// The linear part of a nonlinear run at `speed` and the feedbacks on it: the open loop, or
/// the loop closed by `controller` (`crate::control::closed_state_space`, the feedbacks
/// carried onto it and anchored as in [`run_driven`]).
pub fn linear_part(
    model: &Model,
    fitted: &LinearModel,
    speed: f64,
    controller: Option<(&Lti, &str)>,
) -> Result<(StateSpace, Vec<Feedback>), JobError> {
    let open = fitted.state_space(model.system(), speed)?;
    let fbs = feedbacks(model, &open)?;
    match controller {
        Some(k) => close_nonlinear_loop(model, &open, &fbs, k),
        None => Ok((open, fbs)),
    }
}

/// The bifurcation diagram over `settings.speeds`: time integration up (each speed from the
/// last state of the one below, re-released when that one decayed) and down, and harmonic
/// balance at each speed.
pub fn sweep(
    model: &Model,
    fitted: &LinearModel,
    settings: &SweepSettings,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<SweepReport, JobError> {
    if model.nonlinearities().is_empty() {
        return Err(JobError::InvalidSetting {
            field: "model".into(),
            value: model.name().into(),
            expected: "a model with a `nonlinear` block (docs/model-files.md)".into(),
        });
    }
    let speeds = &settings.speeds;
    if speeds.is_empty() || speeds.windows(2).any(|w| w[1] <= w[0]) {
        return Err(JobError::InvalidSetting {
            field: "speeds".into(),
            value: format!("{} speeds", speeds.len()),
            expected: "increasing speeds, at least one".into(),
        });
    }
    let controller = settings.controller.as_ref().map(|(k, n)| (k, n.as_str()));
    let mut points = Vec::new();
    let mut reference = String::new();
    let total = (usize::from(settings.up) + usize::from(settings.down)) * speeds.len();
    let mut count = (0, total);
    let mut sweeps = Vec::new();
    if settings.up {
        sweeps.push((speeds.clone(), Direction::Up));
    }
    if settings.down {
        sweeps.push((speeds.iter().rev().copied().collect(), Direction::Down));
    }
    let continued = ContinuedSweep {
        model,
        fitted,
        settings,
        controller,
    };
    for (order, dir) in sweeps {
        reference = continued.run(&order, dir, &mut points, &mut count, progress)?;
    }
    let mut warnings = Vec::new();
    if settings.harmonic_balance {
        let integration = (settings.dt_s, settings.method);
        match harmonic_points(model, fitted, speeds, integration, controller) {
            Ok(p) => {
                warnings.extend(shooting_warning(&p, &reference));
                points.extend(p)
            }
            Err(e) => warnings.push(format!("no harmonic balance: {e}")),
        }
    }
    let onset = points
        .iter()
        .filter(|p| p.direction == Some(Direction::Up) && p.status == Some(LcoStatus::Settled))
        .map(|p| p.speed)
        .reduce(f64::min);
    if onset.is_none() && points.iter().any(|p| p.direction.is_some()) {
        warnings.push(format!(
            "no settled limit cycle between U = {} and {}: every response decayed, diverged or did not settle (see each point's status)",
            speeds[0],
            speeds[speeds.len() - 1]
        ));
    }
    Ok(SweepReport {
        model: model.name().to_string(),
        reference,
        points,
        onset,
        linear_flutter_speed: loop_flutter_speed(model, fitted, speeds, controller)?,
        speeds: (speeds[0], speeds[speeds.len() - 1], speeds.len()),
        controller: controller.map(|(_, n)| n.to_string()),
        warnings,
    })
}

/// The time integration of one sweep: what every speed's run shares.
struct ContinuedSweep<'a> {
    model: &'a Model,
    fitted: &'a LinearModel,
    settings: &'a SweepSettings,
    controller: Option<(&'a Lti, &'a str)>,
}

impl ContinuedSweep<'_> {
    /// Integrates `order` (the direction `dir`), each speed from the last state of the one
    /// before unless that one decayed or diverged (then released again), pushing one point per
    /// speed and counting `done` of `total` in `count`. Returns the reference output's name
    /// (empty without speeds).
    fn run(
        &self,
        order: &[f64],
        dir: Direction,
        points: &mut Vec<LcoPoint>,
        count: &mut (usize, usize),
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<String, JobError> {
        let settings = self.settings;
        let mut reference = String::new();
        let mut last: Option<DVector<f64>> = None;
        for &u in order {
            let s = NonlinearSettings {
                speed: u,
                duration_s: settings.duration_s,
                dt_s: settings.dt_s,
                initial: settings.initial.clone(),
                impulse: None,
                method: settings.method,
                lco: settings.lco,
            };
            let drive = Drive {
                controller: self.controller,
                ..Drive::default()
            };
            let r = run_driven(self.model, self.fitted, &s, drive, last.as_ref(), None)?;
            reference = r.lco.reference.clone();
            // Continue from this state unless it decayed or diverged (then release again).
            last = match r.lco.status {
                LcoStatus::Decayed | LcoStatus::Diverged => None,
                _ => Some(DVector::from_vec(r.last_state.clone())),
            };
            points.push(integrated_point(u, dir, &r));
            count.0 += 1;
            progress(count.0, count.1);
        }
        Ok(reference)
    }
}

/// The point of a time-integration run at `speed`.
fn integrated_point(speed: f64, dir: Direction, r: &NonlinearReport) -> LcoPoint {
    let decayed = r.lco.status == LcoStatus::Decayed;
    LcoPoint {
        speed,
        amplitude: r
            .lco
            .amplitudes
            .iter()
            .map(|a| (a.name.clone(), if decayed { 0.0 } else { a.half_range }))
            .collect(),
        frequency: r.lco.frequency_hz.unwrap_or(0.0),
        method: "time_integration".into(),
        direction: Some(dir),
        stable: matches!(r.lco.status, LcoStatus::Settled | LcoStatus::Decayed),
        status: Some(r.lco.status),
        floquet_max: r.floquet.as_ref().map(|f| f.max_modulus),
        floquet_trivial_error: r.floquet.as_ref().map(|f| f.trivial_error),
        shooting: None,
    }
}

/// The warning listing the harmonic-balance points whose shooting did not converge (each by
/// its speed and `reference` amplitude), if any.
fn shooting_warning(points: &[LcoPoint], reference: &str) -> Option<String> {
    let failed: Vec<String> = points
        .iter()
        .filter(|q| q.floquet_max.is_none())
        .map(|q| {
            format!(
                "U = {} ({:.4e})",
                q.speed,
                q.amplitude.get(reference).copied().unwrap_or(0.0)
            )
        })
        .collect();
    (!failed.is_empty()).then(|| {
        format!(
            "the shooting from harmonic balance did not converge at {} (no Floquet \
             multipliers there; the stability is the describing function's slope)",
            failed.join(", ")
        )
    })
}

/// Samples of the one-harmonic cycle given to the shooting as its orbit (they set each
/// state's amplitude for the phase condition and the differences).
const HARMONIC_ORBIT_SAMPLES: usize = 64;

/// Harmonic-balance points at each speed: amplitudes from 1e-3 to 1e2 times the (first)
/// law's scale (a freeplay's from just above its gap), each refined with the harmonics 1, 3, 5
/// (kept at one harmonic where the refinement does not converge), and shot from its
/// one-harmonic cycle ([`harmonic_orbit`], [`several_orbit`]) to the periodic orbit of the
/// time-domain model, integrated with `(dt, method)` as the sweep's runs are: its Floquet
/// multipliers where the shooting converges. One odd nonlinearity ([`balance::solve`]) or
/// several, every one odd ([`balance::solve_several`]). With a controller, all of it on the
/// closed loop.
fn harmonic_points(
    model: &Model,
    fitted: &LinearModel,
    speeds: &[f64],
    integration: (f64, Method),
    controller: Option<(&Lti, &str)>,
) -> Result<Vec<LcoPoint>, JobError> {
    let Some(first) = model.nonlinearities().first() else {
        return Err(JobError::InvalidSetting {
            field: "nonlinear".into(),
            value: "0 nonlinearities".into(),
            expected: "at least one nonlinearity for harmonic balance".into(),
        });
    };
    let scale = first.law.scale().unwrap_or(1.0);
    let mut out = Vec::new();
    for &u in speeds {
        let (ss, fbs) = linear_part(model, fitted, u, controller)?;
        let displacements = displacement_rows(&ss);
        let cycles = if fbs.len() == 1 {
            one_law_cycles(&ss, &fbs[0], scale, &displacements)?
        } else {
            several_law_cycles(&ss, &fbs, scale, &displacements)?
        };
        for c in cycles {
            let period = 2.0 * std::f64::consts::PI / c.start_omega;
            let shot = floquet(&ss, &fbs, &c.orbit, period, integration.0, integration.1);
            out.push(LcoPoint {
                speed: u,
                amplitude: c.amplitude,
                frequency: c.omega / (2.0 * std::f64::consts::PI),
                method: "harmonic_balance".into(),
                direction: None,
                stable: c.stable,
                status: None,
                floquet_max: shot.as_ref().ok().map(|f| f.max_modulus),
                floquet_trivial_error: shot.as_ref().ok().map(|f| f.trivial_error),
                shooting: Some(match &shot {
                    Ok(_) => "converged".into(),
                    Err(e) => format!("failed: {e}"),
                }),
            });
        }
    }
    Ok(out)
}

/// A harmonic-balance cycle at one speed, before the shooting.
struct BalancedCycle {
    /// Per displacement output, the refined first-harmonic amplitude.
    amplitude: BTreeMap<String, f64>,
    /// The refined ω (rad/s).
    omega: f64,
    /// The one-harmonic ω: the shooting's start.
    start_omega: f64,
    stable: bool,
    /// The one-harmonic cycle as states: the shooting's start.
    orbit: Vec<DVector<f64>>,
}

/// Harmonics of [`balance::refine`] and [`balance::refine_several`]: 1, 3, 5.
const REFINED_HARMONICS: usize = 3;
/// Amplitudes searched by harmonic balance, relative to the (first) law's scale.
const BALANCE_RANGE: (f64, f64, usize) = (1e-3, 1e2, 300);

/// One odd law: the other outputs' amplitudes are the one-harmonic shape scaled by the
/// refinement of the coordinate's.
fn one_law_cycles(
    ss: &StateSpace,
    f: &Feedback,
    scale: f64,
    displacements: &[usize],
) -> Result<Vec<BalancedCycle>, JobError> {
    let (lo, hi, points) = BALANCE_RANGE;
    let sols: Vec<HarmonicSolution> =
        balance::solve(ss, f, lo * scale, hi * scale, points).map_err(run_error)?;
    Ok(sols
        .into_iter()
        .map(|h| {
            let (amp, omega) = balance::refine(ss, f, &h, REFINED_HARMONICS)
                .map_or((h.amplitude, h.omega), |m| (m.amplitude, m.omega));
            let ratio = amp / h.amplitude;
            BalancedCycle {
                amplitude: displacements
                    .iter()
                    .map(|&r| (h.outputs[r].0.clone(), h.outputs[r].1 * ratio))
                    .collect(),
                omega,
                start_omega: h.omega,
                stable: h.stable,
                orbit: harmonic_orbit(ss, f, &h, HARMONIC_ORBIT_SAMPLES),
            }
        })
        .collect())
}

/// Several odd laws: an output that reads a nonlinear coordinate gets that coordinate's
/// refined amplitude; the others the one-harmonic shape scaled by the refinement of the first
/// coordinate's.
fn several_law_cycles(
    ss: &StateSpace,
    fbs: &[Feedback],
    scale: f64,
    displacements: &[usize],
) -> Result<Vec<BalancedCycle>, JobError> {
    let (lo, hi, points) = BALANCE_RANGE;
    let sols =
        balance::solve_several(ss, fbs, lo * scale, hi * scale, points).map_err(run_error)?;
    Ok(sols
        .into_iter()
        .map(|s| {
            let refined = balance::refine_several(ss, fbs, &s, REFINED_HARMONICS);
            let (amps, omega) = refined
                .as_ref()
                .map_or((s.amplitudes.clone(), s.omega), |m| {
                    (m.amplitudes.clone(), m.omega)
                });
            let ratio = |i: usize| amps[i] / s.amplitudes[i];
            let amplitude = displacements
                .iter()
                .map(|&r| {
                    let (n, a) = &s.outputs[r];
                    let i = (0..fbs.len())
                        .find(|&i| reads_coordinate(ss, r, &fbs[i]))
                        .unwrap_or(0);
                    (n.clone(), a * ratio(i))
                })
                .collect();
            BalancedCycle {
                amplitude,
                omega,
                start_omega: s.omega,
                stable: s.stable,
                orbit: several_orbit(ss, fbs, &s, HARMONIC_ORBIT_SAMPLES),
            }
        })
        .collect())
}

/// The sweep as CSV: `speed,method,direction,stable,status,frequency_hz,floquet_max,
/// floquet_trivial_error,<amplitude per output>` (the Floquet cells empty where there is none).
pub fn sweep_csv(r: &SweepReport) -> String {
    let names: Vec<String> = r
        .points
        .first()
        .map(|p| p.amplitude.keys().cloned().collect())
        .unwrap_or_default();
    let mut s = format!(
        "speed,method,direction,stable,status,frequency_hz,floquet_max,floquet_trivial_error,{}\n",
        names
            .iter()
            .map(|n| format!("amplitude_{n}"))
            .collect::<Vec<_>>()
            .join(",")
    );
    for p in &r.points {
        s += &format!(
            "{},{},{},{},{},{},{},{},{}\n",
            p.speed,
            p.method,
            p.direction.map_or("", Direction::name),
            p.stable,
            p.status.map_or("", |st| st.name()),
            p.frequency,
            p.floquet_max.map(|v| v.to_string()).unwrap_or_default(),
            p.floquet_trivial_error
                .map(|v| v.to_string())
                .unwrap_or_default(),
            names
                .iter()
                // A point without this output's amplitude leaves its cell empty, not 0.
                .map(|n| p.amplitude.get(n).map(f64::to_string).unwrap_or_default())
                .collect::<Vec<_>>()
                .join(",")
        );
    }
    s
}

/// The sweep in words.
pub fn sweep_text(r: &SweepReport) -> String {
    let mut s = format!(
        "{}: limit cycles from U = {} to {} ({} speeds), amplitude of {} (half peak-to-peak; harmonic balance: first harmonic)\n",
        r.model, r.speeds.0, r.speeds.1, r.speeds.2, r.reference
    );
    s += &format!(
        "  {:>10} {:<17} {:<5} {:<12} {:>14} {:>12} {:>11}\n",
        "speed", "method", "dir", "status", "amplitude", "freq (Hz)", "floquet max"
    );
    for p in &r.points {
        s += &format!(
            "  {:>10.4} {:<17} {:<5} {:<12} {:>14.6e} {:>12.6} {:>11}\n",
            p.speed,
            p.method,
            p.direction.map_or("", Direction::name),
            p.status
                .map_or(if p.stable { "stable" } else { "unstable" }, |st| st.name()),
            p.amplitude.get(&r.reference).copied().unwrap_or(0.0),
            p.frequency,
            p.floquet_max.map_or(String::new(), |v| format!("{v:.6}"))
        );
    }
    if let Some(c) = &r.controller {
        s += &format!("loop closed by {c} around the actuators\n");
    }
    match r.linear_flutter_speed {
        Some(u) if r.controller.is_some() => {
            s += &format!("linear flutter speed (closed loop): {u:.6}\n")
        }
        Some(u) => s += &format!("linear flutter speed: {u:.6}\n"),
        None => s += "linear flutter speed: not within the sweep\n",
    }
    match r.onset {
        Some(u) => s += &format!("LCO onset (up sweep): U = {u}\n"),
        None => s += "LCO onset: none in the sweep\n",
    }
    for w in &r.warnings {
        s += &format!("warning: {w}\n");
    }
    s
}

/// The bifurcation diagram as an SVG ([`crate::plot::lco_plot`]): the reference output's
/// amplitude and the frequency against speed, time integration up and down and harmonic
/// balance's stable and unstable branches (diverged points left out), the linear flutter speed
/// marked.
pub fn sweep_plot(r: &SweepReport, path: &Path) -> Result<(), JobError> {
    let names = [
        ("up", "time integration, up"),
        ("down", "time integration, down"),
        ("harmonic_balance_stable", "harmonic balance, stable"),
        ("harmonic_balance_unstable", "harmonic balance, unstable"),
    ];
    let series: Vec<crate::plot::LcoSeries> = names
        .iter()
        .filter_map(|(key, label)| {
            let mut points: Vec<(f64, f64, f64)> = r
                .points
                .iter()
                // A diverged run's amplitude is where it stopped, not a cycle: left out.
                .filter(|p| series(p) == *key && p.status != Some(LcoStatus::Diverged))
                .map(|p| {
                    (
                        p.speed,
                        p.amplitude.get(&r.reference).copied().unwrap_or(0.0),
                        p.frequency,
                    )
                })
                .collect();
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            (!points.is_empty()).then(|| crate::plot::LcoSeries {
                name: label.to_string(),
                points,
            })
        })
        .collect();
    crate::plot::lco_plot(
        path,
        &format!("{}: limit cycles", r.model),
        "airspeed",
        &format!("{} amplitude", r.reference),
        &series,
        r.linear_flutter_speed,
    )?;
    Ok(())
}

/// The series a point belongs to in the log: `up`, `down` (time integration) or
/// `harmonic_balance_stable` / `harmonic_balance_unstable`.
fn series(p: &LcoPoint) -> &'static str {
    match (p.direction, p.stable) {
        (Some(d), _) => d.name(),
        (None, true) => "harmonic_balance_stable",
        (None, false) => "harmonic_balance_unstable",
    }
}

/// The sweep for Foxglove's plot panels, read against log time as `flutter --mcap`'s sweeps
/// are: one `/lco/summary` message at log time 0 (model, reference output, onset, linear
/// flutter speed), then one `/lco/points` message per point at log time = its speed (points in
/// order of speed), the point with `series` (`up`, `down`, `harmonic_balance_stable`,
/// `harmonic_balance_unstable`) and `reference_amplitude` (the reference output's amplitude,
/// whatever the model calls it); and the same message again on `/lco/<series>`, one topic per
/// series present, and on `/lco/floquet` for the settled cycles (those with Floquet
/// multipliers), which the layout plots (a path resolves on a topic's messages, so a series
/// needs its own topic rather than a filter on `/lco/points`).
pub fn write_sweep_log(
    model: &Model,
    r: &SweepReport,
    path: &Path,
) -> Result<crate::log::LogSummary, JobError> {
    let mut settings = BTreeMap::new();
    settings.insert("reference".to_string(), r.reference.clone());
    let metadata = common_metadata(&model.info(), settings);
    let mut log = McapLog::create(path, &metadata, &[])?;
    let (summary_schema, schema) = sweep_schemas(r);
    let summary = log.channel("/lco/summary", "fluttersim.LcoSummary", &summary_schema)?;
    let first = sweep_summary(r);
    log.write(summary, 0.0, &first)?;
    let ch = log.channel("/lco/points", "fluttersim.LcoPoint", &schema)?;
    let mut points: Vec<&LcoPoint> = r.points.iter().collect();
    points.sort_by(|a, b| a.speed.total_cmp(&b.speed));
    let mut by_series = BTreeMap::new();
    for p in &points {
        if !by_series.contains_key(series(p)) {
            let c = log.channel(
                &format!("/lco/{}", series(p)),
                "fluttersim.LcoPoint",
                &schema,
            )?;
            by_series.insert(series(p), c);
        }
    }
    let floquet = if points.iter().any(|p| p.floquet_max.is_some()) {
        Some(log.channel("/lco/floquet", "fluttersim.LcoPoint", &schema)?)
    } else {
        None
    };
    for p in points {
        let mut v = serde_json::to_value(p).unwrap_or_default();
        if let Some(o) = v.as_object_mut() {
            o.insert("series".into(), series(p).into());
            o.insert(
                "reference_amplitude".into(),
                p.amplitude.get(&r.reference).copied().unwrap_or(0.0).into(),
            );
        }
        log.write(ch, p.speed, &v)?;
        log.write(by_series[series(p)], p.speed, &v)?;
        if let (Some(c), Some(_)) = (floquet, p.floquet_max) {
            log.write(c, p.speed, &v)?;
        }
    }
    Ok(log.finish()?)
}

/// The JSON schemas of the sweep log's summary and of its points (one number per amplitude
/// output of the first point).
fn sweep_schemas(r: &SweepReport) -> (serde_json::Value, serde_json::Value) {
    let mut amplitude = serde_json::Map::new();
    for k in r
        .points
        .first()
        .map(|p| p.amplitude.keys().cloned().collect::<Vec<_>>())
        .unwrap_or_default()
    {
        amplitude.insert(k, serde_json::json!({"type": "number"}));
    }
    let summary_schema = serde_json::json!({
        "title": "fluttersim.LcoSummary",
        "type": "object",
        "properties": {
            "model": {"type": "string"},
            "reference": {"type": "string"},
            "onset": {"type": "number"},
            "linear_flutter_speed": {"type": "number"},
            "points": {"type": "integer"}
        },
        "required": ["model", "reference", "points"]
    });
    let schema = serde_json::json!({
        "title": "fluttersim.LcoPoint",
        "type": "object",
        "properties": {
            "speed": {"type": "number"},
            "frequency": {"type": "number"},
            "method": {"type": "string"},
            "direction": {"type": "string"},
            "series": {"type": "string"},
            "stable": {"type": "boolean"},
            "status": {"type": "string"},
            "reference_amplitude": {"type": "number"},
            "floquet_max": {"type": "number"},
            "floquet_trivial_error": {"type": "number"},
            "amplitude": {"type": "object", "properties": amplitude}
        },
        "required": ["speed", "frequency", "method", "series", "stable", "reference_amplitude", "amplitude"]
    });
    (summary_schema, schema)
}

/// The sweep log's summary message: the onset and the flutter speed only where there are (a
/// field has one type).
fn sweep_summary(r: &SweepReport) -> serde_json::Value {
    let mut first = serde_json::json!({
        "model": r.model,
        "reference": r.reference,
        "points": r.points.len(),
    });
    for (key, value) in [
        ("onset", r.onset),
        ("linear_flutter_speed", r.linear_flutter_speed),
    ] {
        if let (Some(v), Some(o)) = (value, first.as_object_mut()) {
            o.insert(key.into(), v.into());
        }
    }
    first
}
