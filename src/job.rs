//! The `simulate` job: fit, assemble at one speed, predict, integrate, log, measure.
//!
//! Shared by the `simulate` binary and the regression tests, so that what the tests check is
//! what a user runs. Works on any [`AeroelasticSystem`]: inputs and outputs are the system's
//! named ones.

pub mod nonlinear;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use num_complex::Complex64;
use serde::Serialize;
use serde_json::json;
use thiserror::Error;

use crate::case::{CaseError, LinearModel, Trust};
use crate::error::{FitError, LogError, SimError, StabilityError, StateSpaceError, SystemError};
use crate::io::model_file::Model;
use crate::linalg::eigenvalues_real;
use crate::log::{common_metadata, McapRecorder, RecorderOptions};
use crate::rfa::{matrix_rows, Fit, Realization};
use crate::scene;
use crate::section;
use crate::sim::waveform::Waveform;
use crate::sim::{
    simulate, Excitation, Gust, Integrator, PeakTracker, Recorder, Sample, SimSettings, StopReason,
    Tee, AMPLITUDE_CAP_FACTOR,
};
use crate::statespace::{Hysteretic, StateSpace};
use crate::system::{rows_without_rates, AeroelasticSystem, InputId, Visual, WingVisual};
use crate::turbulence::filter::GustFilter;
use crate::turbulence::{statespace_response, FrequencyGrid, Spectrum};

/// Everything that can stop a simulate job.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum JobError {
    #[error("rational function fit")]
    Fit(#[from] FitError),
    #[error("the linear model")]
    Case(#[from] CaseError),
    #[error("eigenvalues at the requested speed")]
    Stability(#[from] StabilityError),
    #[error("state-space model")]
    StateSpace(#[from] StateSpaceError),
    #[error("simulation")]
    Sim(#[from] SimError),
    #[error("output")]
    Log(#[from] LogError),
    #[error("the system's inputs and outputs")]
    System(#[from] SystemError),
    #[error("`{field}` = {value}: expected {expected}")]
    InvalidSetting {
        field: String,
        value: String,
        expected: String,
    },
}

/// Which input an impulse drives, found through the system's I/O maps when the job runs.
#[derive(Debug, Clone, PartialEq)]
pub enum ImpulseInput {
    /// The generalized force on one coordinate ([`crate::system::IoMaps::force_input`]): a
    /// section's plunge force is the force on [`section::PLUNGE`].
    ForceOn { coordinate: usize },
    /// One input of the system it was found on ([`InputKind::impulse_on`]).
    Input(InputId),
}

impl ImpulseInput {
    /// The input this names on `system`.
    pub fn resolve(&self, system: &AeroelasticSystem) -> Result<InputId, JobError> {
        let io = system.io();
        match *self {
            ImpulseInput::ForceOn { coordinate } => Ok(io.force_input(coordinate)?),
            ImpulseInput::Input(id) => match io.input_signal(id) {
                Some(_) => Ok(id),
                None => Err(JobError::InvalidSetting {
                    field: "input".into(),
                    value: format!("input {}", id.index()),
                    expected: format!("one of the model's {} inputs", io.inputs().len()),
                }),
            },
        }
    }
}

/// What excites the system.
#[derive(Debug, Clone, PartialEq)]
pub enum InputKind {
    /// An impulse on the input `input` (one of the system's inputs); `label` is how the user
    /// asked for it (`impulse-plunge`, `impulse:mode2`).
    Impulse { input: ImpulseInput, label: String },
    /// A gust velocity w(t) (the system needs a gust column).
    Gust(Gust),
    /// Continuous turbulence: a realization of `spectrum` from `seed` (module
    /// [`crate::turbulence::filter`]), sampled at the run's step.
    Turbulence { spectrum: Spectrum, seed: u64 },
    /// A commanded deflection r(t) of the actuator `actuator` (its name, e.g. `flap`): open
    /// loop, the actuator in series; with a controller, r adds to the controller's command
    /// ([`crate::control::commanded_state_space`]).
    Command {
        actuator: String,
        waveform: Waveform,
    },
}

impl InputKind {
    /// The section's plunge-force impulse: the force on [`section::PLUNGE`].
    pub fn impulse_plunge() -> Self {
        Self::Impulse {
            input: ImpulseInput::ForceOn {
                coordinate: section::PLUNGE,
            },
            label: "impulse-plunge".into(),
        }
    }

    /// The section's pitch-moment impulse: the force on [`section::PITCH`].
    pub fn impulse_pitch() -> Self {
        Self::Impulse {
            input: ImpulseInput::ForceOn {
                coordinate: section::PITCH,
            },
            label: "impulse-pitch".into(),
        }
    }

    /// An impulse on the named input or coordinate of `system`: the input of that name, else
    /// the generalized force on the coordinate of that name
    /// ([`crate::system::IoMaps::force_input`]), else the input `<name>_force` (a wing's
    /// `tip_force` as `impulse:tip`).
    pub fn impulse_on(system: &AeroelasticSystem, name: &str) -> Result<Self, JobError> {
        let io = system.io();
        let on_coordinate = || {
            let c = system.structure().names().iter().position(|c| c == name)?;
            io.force_input(c).ok()
        };
        let input = io
            .input(name)
            .ok()
            .or_else(on_coordinate)
            .or_else(|| io.input(&format!("{name}_force")).ok())
            .ok_or_else(|| JobError::InvalidSetting {
                field: "input".into(),
                value: format!("impulse:{name}"),
                expected: format!(
                    "an impulse on one of the model's inputs or modes: {}",
                    io.inputs()
                        .iter()
                        .map(|s| s.name.strip_prefix("force:").unwrap_or(&s.name).to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            })?;
        Ok(Self::Impulse {
            input: ImpulseInput::Input(input),
            label: format!("impulse:{name}"),
        })
    }

    pub fn name(&self) -> String {
        match self {
            InputKind::Impulse { label, .. } => label.clone(),
            InputKind::Gust(Gust::OneMinusCosine { .. }) => "gust-1cos".into(),
            InputKind::Gust(Gust::Table { .. }) => "gust-file".into(),
            InputKind::Gust(Gust::Sampled { .. }) => "gust-samples".into(),
            InputKind::Turbulence { spectrum, .. } => match spectrum {
                Spectrum::VonKarman { .. } => "turbulence-vk".into(),
                Spectrum::Dryden { .. } => "turbulence-dryden".into(),
            },
            InputKind::Command { actuator, waveform } => {
                format!("command-{actuator}-{}", waveform.shape())
            }
        }
    }
}

/// Settings of a simulate job.
#[derive(Debug, Clone, PartialEq)]
pub struct JobSettings {
    pub speed: f64,
    pub input: InputKind,
    /// Impulse magnitude (in the input's unit times seconds).
    pub impulse: f64,
    pub duration_s: f64,
    pub dt_s: f64,
    pub integrator: Integrator,
    /// Divergence bound on the weighted displacement outputs (`max(|h|/b, |θ|)` for a section).
    pub max_amplitude: f64,
    /// MCAP output path.
    pub out: PathBuf,
    /// The log holds every `log_every`-th sample (and the last); `None`: [`default_log_every`].
    /// The run, its report, its growth measurement and its plots use every sample whatever
    /// this is.
    pub log_every: Option<u64>,
}

/// Default duration (s): several periods of a 1–10 Hz section (longer for slow models, see
/// [`default_timing`]).
pub const DEFAULT_DURATION_S: f64 = 5.0;
/// Default output step (s): 1 kHz (shorter for fast models, see [`default_timing`]).
pub const DEFAULT_DT_S: f64 = 1e-3;
/// Periods of the slowest structural mode a default run covers at least.
pub const DEFAULT_PERIODS: f64 = 20.0;
/// Samples per period of the fastest structural mode a default step gives at least and at
/// most (1 kHz unless that falls outside).
pub const DEFAULT_SAMPLES_PER_PERIOD: (f64, f64) = (50.0, 1000.0);
/// Default bound on the weighted displacement outputs, `max(|h|/b, |θ|)` for a section: a plunge
/// of one semichord or a pitch of one radian (57°), far outside the small angles of the linear
/// aerodynamics (stall is near 0.25 rad). A run stops past it once it has recorded
/// [`MEASURE_PERIODS`] of the critical mode, enough to measure the growth.
pub const DEFAULT_MAX_AMPLITUDE: f64 = 1.0;
/// Periods of the critical mode a run records before the amplitude bound may stop it: the
/// growth is fitted over the last 70 % of the record ([`GROWTH_FIT_FROM`]), 2.8 periods here.
pub const MEASURE_PERIODS: f64 = 4.0;
/// Time constants of a growing static root a run records before the amplitude bound may stop
/// it: ln|y| is a straight line only once the slower roots have faded.
pub const MEASURE_TIME_CONSTANTS: f64 = 10.0;

/// A structural mode's eigenvalue at the job's speed.
pub use crate::stability::sweep::CriticalMode;

/// A finished job.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JobReport {
    pub model: String,
    pub speed: f64,
    pub input: String,
    pub integrator: String,
    pub critical_mode: CriticalMode,
    /// Eigenvalues of every structural mode at this speed.
    pub modes: Vec<CriticalMode>,
    /// Re λ of the critical mode (1/s).
    pub predicted_growth_rate: f64,
    /// Growth rate measured on the simulated response (1/s, see `measured_by`), when the record
    /// allows it.
    pub measured_growth_rate: Option<f64>,
    /// `predicted_growth_rate < 0`.
    pub stable: bool,
    /// The output the growth rate was measured on (`h`, `theta`, a mode).
    pub measured_on: String,
    /// How: `matrix_pencil` (the identified pole nearest the predicted frequency; for a static
    /// root the fastest-growing real one), `peaks` (a line through the logarithm of the peaks,
    /// when the pencil finds no such pole), `log_slope` (a line through ln|y|, when it finds no
    /// growing real pole), or `none (random input)` for turbulence (forced throughout).
    pub measured_by: String,
    pub out: PathBuf,
    pub messages: u64,
    /// The topics of the log that received a message (for its layout,
    /// [`crate::cli::stage_layout`]).
    #[serde(skip)]
    pub topics: Vec<String>,
    /// The Foxglove layout written beside the log (set by the binary that commits both).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub layout: Option<PathBuf>,
    pub samples: u64,
    /// The log holds every `log_every`-th of the `samples` (and the last).
    pub log_every: u64,
    pub t_end_s: f64,
    pub stop_reason: String,
    /// Time of the stop for diverged, non-finite and interrupted runs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stop_time_s: Option<f64>,
    /// Why the run stopped, in a sentence (the amplitude reached, the record it had).
    pub stop_note: String,
    /// Set when the measured growth rate is more than [`MEASUREMENT_AGREEMENT`] from the
    /// prediction, or could not be measured: the measurement is then not to be relied on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub measurement_warning: Option<String>,
    pub rfa_max_rel_error: f64,
    /// The RFA's method, lags, aerodynamic states and largest error ([`Fit::summary`]).
    pub rfa: String,
    /// Warnings of the fits (motion and gust): a fit error above
    /// [`crate::case::spec::FIT_ERROR_WARNING`] and the like.
    pub rfa_warnings: Vec<String>,
    /// The state space against p-k, and the refinement of the fit ([`crate::case`]).
    pub trust: Trust,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gust_fit_max_rel_error: Option<f64>,
    /// Turbulence runs: the measured RMS of every output beside the prediction.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub turbulence: Option<TurbulenceStats>,
    /// Commanded-deflection runs: the command and every output's static gain from it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub command: Option<CommandReport>,
    /// Each rate or position limit of an actuator in the loop: whether, when and how long it
    /// was reached, and the largest demanded value ([`crate::control::limits`]).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub limits: Vec<crate::control::limits::LimitReport>,
    /// Decimated time histories for plots: rows `[t, y_0, y_1, ...]` over every output, and
    /// the gust velocity last when the run has a gust ([`GUST_COLUMN`]).
    #[serde(skip)]
    pub history: Vec<Vec<f64>>,
    /// Names of the outputs in `history` (after t).
    #[serde(skip)]
    pub history_names: Vec<String>,
}

/// Growth-rate measurement uses the peaks after this fraction of the run, when the lag
/// transients and the faster-decaying mode have died out.
pub const GROWTH_FIT_FROM: f64 = 0.3;
/// Points kept for plots.
const PLOT_POINTS: u64 = 4000;

/// The largest drawn deformation of a wing over a run (the first pass of a wing's simulation).
struct WingExtent<'a> {
    visual: &'a WingVisual,
    largest: f64,
}

impl Recorder for WingExtent<'_> {
    fn record(&mut self, s: &Sample) -> Result<(), LogError> {
        let n = self.visual.deflection.ncols();
        if let Some(q) = crate::statespace::displacements(s.state, n) {
            self.largest = self.largest.max(scene::wing_extent(self.visual, q));
        }
        Ok(())
    }
}

/// Collects peaks of every displacement output and a decimated history while samples stream
/// to the log.
struct Observer<'p> {
    /// `(done, total)` every [`PROGRESS_EVERY`] samples.
    progress: &'p mut dyn FnMut(u64, u64),
    total: u64,
    peaks: Vec<PeakTracker>,
    history: Vec<Vec<f64>>,
    every: u64,
    count: u64,
    /// Moments of every output and (last) the gust.
    moments: Moments,
    /// Every output at the last sample.
    last: Vec<f64>,
}

impl<'p> Observer<'p> {
    /// An observer of `total` samples of `outputs` outputs, keeping [`PLOT_POINTS`] of them.
    fn new(progress: &'p mut dyn FnMut(u64, u64), total: u64, outputs: usize) -> Self {
        Observer {
            progress,
            total,
            peaks: vec![PeakTracker::default(); outputs],
            history: Vec::new(),
            every: (total / PLOT_POINTS).max(1),
            count: 0,
            moments: Moments::default(),
            last: Vec::new(),
        }
    }
}

impl Recorder for Observer<'_> {
    fn record(&mut self, s: &Sample) -> Result<(), LogError> {
        if self.count.is_multiple_of(PROGRESS_EVERY) {
            (self.progress)(self.count, self.total);
        }
        for (p, y) in self.peaks.iter_mut().zip(s.outputs) {
            p.push(s.t_s, *y);
        }
        if self.count.is_multiple_of(self.every) {
            let mut row = Vec::with_capacity(s.outputs.len() + 1);
            row.push(s.t_s);
            row.extend_from_slice(s.outputs);
            row.extend(s.gust_m_s);
            self.history.push(row);
        }
        self.count += 1;
        self.last.clear();
        self.last.extend_from_slice(s.outputs);
        self.moments.push(
            s.outputs
                .iter()
                .copied()
                .chain(std::iter::once(s.gust_m_s.unwrap_or(0.0))),
        );
        Ok(())
    }
}

/// Most samples of a turbulence run: the realization is held in memory (8 bytes a sample, so
/// 400 MB here).
pub const MAX_TURBULENCE_SAMPLES: u64 = 50_000_000;

/// The gust of a turbulence run at `speed`: a realization of `spectrum` from `seed`, `samples`
/// samples at the run's step `dt_s` (of `duration_s`, for messages). The linear job and the
/// nonlinear one ([`nonlinear::run_driven`]) draw the same realization from the same seed.
fn turbulence_gust(
    spectrum: &Spectrum,
    seed: u64,
    (speed, duration_s, dt_s): (f64, f64, f64),
    samples: u64,
) -> Result<Gust, JobError> {
    let invalid = |field: &str, value: String, expected: &str| JobError::InvalidSetting {
        field: field.into(),
        value,
        expected: expected.into(),
    };
    if !(spectrum.sigma().is_finite() && spectrum.sigma() > 0.0) {
        return Err(invalid(
            "sigma",
            format!("{:?}", spectrum.sigma()),
            "a finite RMS gust velocity > 0 (model units)",
        ));
    }
    if !(spectrum.scale_length().is_finite() && spectrum.scale_length() > 0.0) {
        return Err(invalid(
            "scale_length",
            format!("{:?}", spectrum.scale_length()),
            "a finite turbulence scale length > 0 (model length units; CS-25: 762 m)",
        ));
    }
    if samples > MAX_TURBULENCE_SAMPLES {
        return Err(invalid(
            "duration",
            format!("{duration_s} s at dt = {dt_s} s ({samples} samples)"),
            &format!(
                "at most {MAX_TURBULENCE_SAMPLES} samples for a turbulence run (the gust is held \
                 in memory): a shorter run or a longer step"
            ),
        ));
    }
    let filter = GustFilter::new(spectrum, speed);
    let w = filter
        .realize(dt_s, samples as usize, seed)
        .map_err(StabilityError::from)?;
    Ok(Gust::Sampled { dt: dt_s, w })
}

/// The measured RMS of an output of a turbulence run beside the frequency-domain prediction.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RmsCheck {
    pub name: String,
    pub unit: String,
    /// RMS of the simulated output about its mean.
    pub rms: f64,
    /// `Ā·σ` through the RFA state space (the model integrated), [`statespace_response`].
    pub predicted: f64,
}

/// What a turbulence run measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TurbulenceStats {
    pub spectrum: &'static str,
    pub sigma: f64,
    pub scale_length: f64,
    pub seed: u64,
    /// States of the gust filter (docs/gust.md).
    pub filter_states: usize,
    /// RMS of the realized gust velocity (σ, within its statistical error).
    pub gust_rms: f64,
    /// The statistical uncertainty of an RMS over the run, relative: `√(L/(2UT))`, from the
    /// variance of a variance estimate, `2 T_int/T`, with the gust's integral time L/U (an upper
    /// estimate for the slow outputs; a lightly damped mode's own correlation adds to it).
    pub rms_relative_uncertainty: f64,
    /// Displacement outputs and loads.
    pub outputs: Vec<RmsCheck>,
}

/// Running sums for an RMS.
#[derive(Debug, Clone, Default)]
struct Moments {
    n: u64,
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
}

impl Moments {
    fn push(&mut self, values: impl Iterator<Item = f64>) {
        self.n += 1;
        for (i, v) in values.enumerate() {
            if i >= self.sum.len() {
                self.sum.push(0.0);
                self.sum_sq.push(0.0);
            }
            self.sum[i] += v;
            self.sum_sq[i] += v * v;
        }
    }

    fn rms(&self, i: usize) -> f64 {
        let n = self.n.max(1) as f64;
        let mean = self.sum.get(i).copied().unwrap_or(0.0) / n;
        (self.sum_sq.get(i).copied().unwrap_or(0.0) / n - mean * mean)
            .max(0.0)
            .sqrt()
    }
}

/// Eigenvalues of the structural modes at `speed`, tracked from low speed (named):
/// [`crate::stability::sweep::modes_at`]. [`LinearModel::modes_at`] keeps them for its
/// realization, so that a binary that asks for them (the default timing) and the job that
/// follows compute them once.
pub fn modes_at(
    system: &AeroelasticSystem,
    realization: &Realization,
    speed: f64,
) -> Result<Vec<CriticalMode>, JobError> {
    check_speed(speed)?;
    Ok(crate::stability::sweep::modes_at(
        system,
        realization,
        speed,
    )?)
}

fn check_speed(speed: f64) -> Result<(), JobError> {
    if speed.is_finite() && speed > 0.0 {
        return Ok(());
    }
    Err(JobError::InvalidSetting {
        field: "speed".into(),
        value: format!("{speed:?}"),
        expected: "a finite airspeed > 0 (model units)".into(),
    })
}

/// Default duration and step from the modes at the speed: 5 s at 1 kHz, the duration
/// lengthened to cover [`DEFAULT_PERIODS`] periods of the slowest mode and the step adjusted so
/// the fastest mode gets between 50 and 1000 samples per period ([`DEFAULT_SAMPLES_PER_PERIOD`]):
/// a nondimensional model with ω_θ = 1 has periods of about 6 time units, far from 1 kHz.
pub fn default_timing(modes: &[CriticalMode]) -> (f64, f64) {
    let tau = std::f64::consts::TAU;
    let slowest = modes
        .iter()
        .map(|m| m.frequency)
        .filter(|w| *w > 0.0)
        .fold(f64::INFINITY, f64::min);
    let fastest = modes.iter().map(|m| m.frequency).fold(0.0, f64::max);
    let duration = if slowest.is_finite() {
        DEFAULT_DURATION_S.max(DEFAULT_PERIODS * tau / slowest)
    } else {
        DEFAULT_DURATION_S
    };
    let dt = if fastest > 0.0 {
        let period = tau / fastest;
        let (lo, hi) = DEFAULT_SAMPLES_PER_PERIOD;
        DEFAULT_DT_S.clamp(period / hi, period / lo)
    } else {
        DEFAULT_DT_S
    };
    (duration, dt)
}

/// Samples per period of the fastest structural mode that a wing's log keeps at least (by
/// default, [`default_log_every`]): at 4 the log's Nyquist frequency is twice the fastest
/// mode's, so that every mode appears in the log at its own frequency (none aliased), and the
/// modes that dominate a response (a flutter mode 10-30 times slower) get 40-120 points per
/// period. Goland at 130 m/s: bending4 (1754 rad/s) at 4.2 samples per period, bending3 (the
/// least damped, ζ = 0.064 %) at 7.8, the flutter branch torsion1 at 101.
pub const LOG_SAMPLES_PER_PERIOD: f64 = 4.0;

/// Which samples of a run its log keeps by default: every sample for a section or a modal
/// model (1 kHz or faster, small), and for a wing (whose default step resolves its fastest mode
/// by 50 points, [`default_timing`], and whose outputs and 3D scene make ~0.8 kB per sample)
/// every k-th, the largest k for which k·`dt_s` is at most the fastest structural mode's period
/// over [`LOG_SAMPLES_PER_PERIOD`]. The run itself keeps its step.
pub fn default_log_every(system: &AeroelasticSystem, modes: &[CriticalMode], dt_s: f64) -> u64 {
    let fastest = modes.iter().map(|m| m.frequency).fold(0.0, f64::max);
    let wing = matches!(system.visual(), Visual::Wing(_));
    if !(wing && fastest > 0.0 && dt_s.is_finite() && dt_s > 0.0) {
        return 1;
    }
    let step = std::f64::consts::TAU / fastest / LOG_SAMPLES_PER_PERIOD;
    // A step that is already a whole multiple of dt (to rounding) keeps that multiple.
    ((step / dt_s) * (1.0 + 1e-12)).floor().clamp(1.0, 1e9) as u64
}

/// The amplitude weights of a run: the system's own (`|h|/b`, `|θ|` for a section), else 1 on
/// every displacement output; 0 on rates and loads.
fn amplitude_weights(system: &AeroelasticSystem) -> Vec<f64> {
    let io = system.io();
    let outputs = io.all_outputs(system.units());
    let mut w: Vec<f64> = outputs
        .iter()
        .map(|s| f64::from(u8::from(s.is_displacement() && io.amplitude().is_empty())))
        .collect();
    for &(i, x) in io.amplitude() {
        w[i] = x;
    }
    w
}

/// Checks that `input` applies to `system` (an impulse on one of its inputs, a gust only with
/// a gust column); returns the impulse's input.
pub fn check_input(
    system: &AeroelasticSystem,
    input: &InputKind,
) -> Result<Option<InputId>, JobError> {
    match input {
        InputKind::Impulse { input, .. } => Ok(Some(input.resolve(system)?)),
        InputKind::Command { .. } => Ok(None),
        InputKind::Gust(_) | InputKind::Turbulence { .. } => {
            if !system.has_gust() {
                return Err(JobError::InvalidSetting {
                    field: "input".into(),
                    value: input.name(),
                    expected: "an impulse: this model has no gust column (aero.gust in a modal \
                               model)"
                        .into(),
                });
            }
            Ok(None)
        }
    }
}

/// Runs the job; the MCAP log is complete under `settings.out` when this returns `Ok`.
pub fn run(
    model: &Model,
    settings: &JobSettings,
    interrupt: Option<&AtomicBool>,
) -> Result<JobReport, JobError> {
    let fitted = fit_for(model, &settings.input)?;
    run_with_progress(model, &fitted, settings, interrupt, &mut |_, _| {})
}

/// The model's linear model for a job with `input` ([`crate::case::Case::fit`]: verified against p-k and
/// refined; the gust column fitted too for a gust or turbulence input). A binary that runs
/// several jobs on one model (pilots, tuned gusts) makes it once.
pub fn fit_for(model: &Model, input: &InputKind) -> Result<LinearModel, JobError> {
    let gust = matches!(input, InputKind::Gust(_) | InputKind::Turbulence { .. });
    Ok(model.case()?.fit(gust)?)
}

/// The name of the gust velocity in [`JobReport::history_names`].
pub const GUST_COLUMN: &str = "gust w";

/// The sample counts of the two pilot runs [`estimate_log`] extrapolates from.
pub const PILOT_SAMPLES: (u64, u64) = (1000, 3000);

/// The expected size of a job's log.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LogEstimate {
    /// Samples the job asks for.
    pub samples: u64,
    /// Bytes per sample, measured between the two pilots.
    pub bytes_per_sample: f64,
    /// Bytes independent of the length (metadata, attachments, schemas, summary).
    pub fixed_bytes: f64,
    /// `fixed_bytes + bytes_per_sample · samples`: an upper bound when the run stops early.
    pub bytes: f64,
}

/// The size of the log `settings` would write, from two short pilot runs of the same job
/// ([`PILOT_SAMPLES`] samples, logged to a temporary directory beside `settings.out` and
/// deleted): compression makes the size per sample depend on the model, its outputs and its
/// scene, so it is measured rather than modelled.
pub fn estimate_log(
    model: &Model,
    fitted: &LinearModel,
    settings: &JobSettings,
) -> Result<LogEstimate, JobError> {
    let samples = (settings.duration_s / settings.dt_s).round() as u64 + 1;
    let dir = settings
        .out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let tmp = tempfile::Builder::new()
        .prefix(".fluttersim-pilot.")
        .tempdir_in(dir)
        .map_err(|source| LogError::Create {
            path: dir.to_path_buf(),
            source,
        })?;
    let pilot = |n: u64| -> Result<(u64, f64), JobError> {
        let s = JobSettings {
            duration_s: (n.min(samples) - 1).max(1) as f64 * settings.dt_s,
            out: tmp.path().join(format!("pilot_{n}.mcap")),
            ..settings.clone()
        };
        let r = run_with_progress(model, fitted, &s, None, &mut |_, _| {})?;
        let bytes = std::fs::metadata(&r.out)
            .map_err(|source| LogError::Create {
                path: r.out.clone(),
                source,
            })?
            .len();
        Ok((r.samples, bytes as f64))
    };
    let (n1, b1) = pilot(PILOT_SAMPLES.0)?;
    let (n2, b2) = pilot(PILOT_SAMPLES.1)?;
    let (per, fixed) = if n2 > n1 {
        let per = (b2 - b1) / (n2 - n1) as f64;
        (per, (b1 - per * n1 as f64).max(0.0))
    } else {
        (b2 / n2.max(1) as f64, 0.0)
    };
    Ok(LogEstimate {
        samples,
        bytes_per_sample: per,
        fixed_bytes: fixed,
        bytes: fixed + per * samples as f64,
    })
}

/// Samples between two calls of a job's progress callback.
pub const PROGRESS_EVERY: u64 = 10_000;

/// [`run`], calling `progress(done, total)` (samples of the logged pass) every
/// [`PROGRESS_EVERY`] samples, for a progress bar.
pub fn run_with_progress(
    model: &Model,
    fitted: &LinearModel,
    settings: &JobSettings,
    interrupt: Option<&AtomicBool>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<JobReport, JobError> {
    run_job(model, fitted, settings, None, interrupt, progress)
}

/// [`run_with_progress`] with a loop closed around the model: its actuators in series and
/// `controller` (named `source_name` in errors) feeding them back
/// ([`crate::control::closed_state_space`]). The response, the growth predicted and measured,
/// and the log are the closed loop's; the log also records the actuator positions.
pub fn run_closed_loop(
    model: &Model,
    fitted: &LinearModel,
    settings: &JobSettings,
    (controller, source_name): (&crate::control::Lti, &str),
    interrupt: Option<&AtomicBool>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<JobReport, JobError> {
    run_job(
        model,
        fitted,
        settings,
        Some((controller, source_name)),
        interrupt,
        progress,
    )
}

/// The job, in steps: the settings checked, the linear model (and any loop around it), the
/// prediction, one integration to the log and the observer, the measurement, the report.
fn run_job(
    model: &Model,
    fitted: &LinearModel,
    settings: &JobSettings,
    controller: Option<(&crate::control::Lti, &str)>,
    interrupt: Option<&AtomicBool>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<JobReport, JobError> {
    let system = model.system();
    check_job(settings)?;
    let mut sim_settings = sim_settings(system, settings);
    let n_samples = sim_settings.validate()? + 1;
    // Before the fit: a wrong input is refused at once.
    check_input(system, &settings.input)?;
    let mut linear = linear_model(model, fitted, settings)?;
    let open_states = linear.ss.states();
    let command = loop_around(model, &mut linear, settings, controller)?;
    // A loop's actuator positions (and a command) are outputs too, outside the amplitude bound.
    sim_settings
        .amplitude_weights
        .resize(linear.ss.c().nrows(), 0.0);
    let prediction = predict(&linear.ss, linear.critical.clone(), settings.speed)?;
    let unit = RecordUnit::of(prediction.predicted, prediction.static_root);
    // The amplitude bound stops a free response only once its growth can be measured.
    if !matches!(settings.input, InputKind::Turbulence { .. }) {
        sim_settings.min_record_s = unit.needed_s();
    }
    let command_report = command
        .as_ref()
        .map(|c| command_report(&linear.ss, c, controller.is_some()));
    let excitation = match command {
        Some(c) => c,
        None => excitation(system, settings, n_samples)?,
    };
    let view_scale = wing_view_scale(system, &linear.ss, &excitation, &sim_settings, interrupt)?;
    let log_every = settings
        .log_every
        .unwrap_or_else(|| default_log_every(system, &linear.modes, settings.dt_s));
    let mut log = open_log(
        model,
        settings,
        &linear,
        (&prediction.critical, &prediction.eig),
        view_scale,
        log_every,
    )?;
    let mut observer = Observer::new(progress, n_samples, system.io().outputs().len());
    // Actuator limits, where the actuators are in the loop (a command or a controller).
    let in_loop = command_report.is_some() || controller.is_some();
    let bounds = actuator_bounds(model, open_states, in_loop)?;
    let run = (&linear.ss, &excitation, &sim_settings);
    let (outcome, limits) = integrate(run, &mut log, &mut observer, interrupt, &bounds)?;
    let summary = log.finish()?;
    let job = (system, settings, &sim_settings);
    let growth = growth_of(job, &linear.ss, &observer, &prediction, outcome.t_end_s);
    let turbulence = turbulence_of(job, &linear.ss, &observer.moments, outcome.t_end_s)?;
    let record = RunRecord {
        prediction,
        unit,
        growth,
        outcome,
        summary,
        log_every,
        limited: !bounds.is_empty(),
        limits,
        turbulence,
        command: command_report,
        history: observer.history,
        last: observer.last,
    };
    Ok(job_report(model, settings, &linear, &sim_settings, record))
}

/// The integration settings of `settings`: the amplitude bound weighs the system's outputs;
/// the time recorded before it may stop a run is set once the growth is predicted.
fn sim_settings(system: &AeroelasticSystem, settings: &JobSettings) -> SimSettings {
    SimSettings {
        duration_s: settings.duration_s,
        dt_s: settings.dt_s,
        integrator: settings.integrator,
        max_amplitude: settings.max_amplitude,
        min_record_s: 0.0,
        amplitude_weights: amplitude_weights(system),
    }
}

/// The statistics of a turbulence run (`None` for any other input) over its `duration` s.
fn turbulence_of(
    (system, settings, _): (&AeroelasticSystem, &JobSettings, &SimSettings),
    ss: &StateSpace,
    moments: &Moments,
    duration: f64,
) -> Result<Option<TurbulenceStats>, JobError> {
    Ok(match &settings.input {
        InputKind::Turbulence { spectrum, seed } => Some(turbulence_stats(
            system,
            ss,
            settings.speed,
            spectrum,
            *seed,
            moments,
            duration,
        )?),
        _ => None,
    })
}

/// Closes the loop around `linear` (a controller) or builds the commanded plant (a command
/// input): the command's excitation, if any.
fn loop_around(
    model: &Model,
    linear: &mut Linear,
    settings: &JobSettings,
    controller: Option<(&crate::control::Lti, &str)>,
) -> Result<Option<Excitation>, JobError> {
    if let InputKind::Command { actuator, waveform } = &settings.input {
        let commanded = command_the_loop(model, linear, controller, actuator)?;
        return Ok(Some(Excitation::Command {
            column: commanded.column,
            feedthrough: commanded.feedthrough,
            waveform: waveform.clone(),
        }));
    }
    if let Some((k, name)) = controller {
        // A turbulence run's statistics are then checked against the closed loop's state
        // space (`turbulence_stats` takes `linear.ss`).
        close_the_loop(model, linear, k, name)?;
    }
    Ok(None)
}

/// The actuators' rate and position limits as bounded states after the open loop's
/// `open_states`, when the actuators are `in_loop` (none otherwise).
fn actuator_bounds(
    model: &Model,
    open_states: usize,
    in_loop: bool,
) -> Result<Vec<(String, crate::sim::BoundedState)>, JobError> {
    if !in_loop {
        return Ok(vec![]);
    }
    crate::control::limits::bounded_states(&model.actuators(), open_states).map_err(|e| {
        JobError::InvalidSetting {
            field: "actuator".into(),
            value: "limits".into(),
            expected: e.to_string(),
        }
    })
}

/// One integration to the log and the observer: bounded (Dopri5 with saturation) when there
/// are `bounds`, with the limits' reports.
fn integrate(
    (ss, excitation, sim_settings): (&StateSpace, &Excitation, &SimSettings),
    log: &mut McapRecorder,
    observer: &mut Observer,
    interrupt: Option<&AtomicBool>,
    bounds: &[(String, crate::sim::BoundedState)],
) -> Result<
    (
        crate::sim::SimOutcome,
        Vec<crate::control::limits::LimitReport>,
    ),
    JobError,
> {
    let mut tee = Tee(log, observer);
    if bounds.is_empty() {
        let o = simulate(ss, excitation, sim_settings, &mut tee, interrupt)?;
        return Ok((o, vec![]));
    }
    let states: Vec<_> = bounds.iter().map(|(_, b)| b.clone()).collect();
    let (o, activity) =
        crate::sim::simulate_bounded(ss, excitation, sim_settings, &mut tee, interrupt, &states)?;
    let limits =
        crate::control::limits::limit_reports(bounds, &activity, o.samples, sim_settings.dt_s);
    Ok((o, limits))
}

/// The growth measurement of a run that ended at `t_end_s`, given its prediction.
fn growth_of(
    (system, settings, sim_settings): (&AeroelasticSystem, &JobSettings, &SimSettings),
    ss: &StateSpace,
    observer: &Observer,
    p: &Prediction,
    t_end_s: f64,
) -> Growth {
    measure_growth(
        ss,
        system,
        &sim_settings.amplitude_weights,
        observer,
        Measurement {
            predicted: p.predicted,
            static_root: p.static_root,
            random: matches!(settings.input, InputKind::Turbulence { .. }),
            forced: forced_throughout(&settings.input),
            t_end_s,
        },
    )
}

/// What a run produced, for [`job_report`].
struct RunRecord {
    prediction: Prediction,
    unit: RecordUnit,
    growth: Growth,
    outcome: crate::sim::SimOutcome,
    summary: crate::log::LogSummary,
    log_every: u64,
    /// Integrated with actuator limits.
    limited: bool,
    limits: Vec<crate::control::limits::LimitReport>,
    turbulence: Option<TurbulenceStats>,
    command: Option<CommandReport>,
    history: Vec<Vec<f64>>,
    last: Vec<f64>,
}

/// The report of a finished run.
fn job_report(
    model: &Model,
    settings: &JobSettings,
    linear: &Linear,
    sim_settings: &SimSettings,
    r: RunRecord,
) -> JobReport {
    let predicted = r.prediction.predicted;
    let forced = forced_throughout(&settings.input);
    let random = matches!(settings.input, InputKind::Turbulence { .. });
    JobReport {
        model: model.name().to_string(),
        speed: settings.speed,
        input: settings.input.name(),
        integrator: if r.limited {
            "dopri5 (actuator limits)".into()
        } else {
            format!("{:?}", settings.integrator).to_lowercase()
        },
        critical_mode: CriticalMode {
            re: predicted.re,
            im: predicted.im.abs(),
            frequency: predicted.im.abs(),
            damping: crate::stability::damping_ratio(predicted),
            ..r.prediction.critical
        },
        modes: linear.modes.clone(),
        predicted_growth_rate: predicted.re,
        measured_growth_rate: r.growth.rate,
        stable: predicted.re < 0.0,
        measured_on: r.growth.on,
        measured_by: r.growth.by.to_string(),
        out: r.summary.path,
        messages: r.summary.messages,
        topics: r.summary.topics,
        layout: None,
        samples: r.outcome.samples,
        log_every: r.log_every,
        t_end_s: r.outcome.t_end_s,
        stop_reason: r.outcome.stop_reason.name().to_string(),
        stop_time_s: r.outcome.stop_reason.time_s(),
        stop_note: stop_note(&r.outcome.stop_reason, sim_settings, &r.unit),
        measurement_warning: measurement_warning(
            r.growth.rate,
            predicted,
            r.outcome.t_end_s,
            sim_settings.min_record_s,
            random || forced,
        ),
        rfa_max_rel_error: linear.fit.report.max_rel_error,
        rfa: linear.fit.summary(),
        rfa_warnings: rfa_warnings(linear),
        gust_fit_max_rel_error: linear.gust_fit.as_ref().map(|g| g.report.max_rel_error),
        trust: linear.trust.clone(),
        turbulence: r.turbulence,
        limits: r.limits,
        command: r.command.map(|mut c| {
            for (o, last) in c.outputs.iter_mut().zip(&r.last) {
                o.last = *last;
            }
            c
        }),
        history: r.history,
        history_names: linear
            .ss
            .outputs()
            .iter()
            .map(|s| s.name.clone())
            .chain(linear.gust_fit.is_some().then(|| GUST_COLUMN.to_string()))
            .collect(),
    }
}

/// Every warning of the fits and of the trust check, in that order.
fn rfa_warnings(linear: &Linear) -> Vec<String> {
    let fit = linear.fit.report.warnings.iter().map(ToString::to_string);
    let gust = linear
        .gust_fit
        .iter()
        .flat_map(|g| g.report.warnings.iter().map(ToString::to_string));
    fit.chain(linear.trust.warnings.iter().cloned())
        .chain(gust)
        .collect()
}

/// Replaces the job's open-loop state space by the closed loop, and its critical mode by the
/// closed loop's least damped oscillatory root (what the response grows or decays with).
fn close_the_loop(
    model: &Model,
    linear: &mut Linear,
    controller: &crate::control::Lti,
    name: &str,
) -> Result<(), JobError> {
    let closed =
        crate::control::closed_state_space(&linear.ss, &model.actuators(), controller, name)
            .map_err(|e| JobError::InvalidSetting {
                field: "controller".into(),
                value: name.into(),
                expected: e.to_string(),
            })?;
    adopt_closed_loop(linear, closed)
}

/// Replaces the job's state space by the model with its actuators in series and the command
/// of `actuator` as an input of its own, the loop closed by `controller` if given
/// ([`crate::control::commanded_state_space`]); returns the command's columns.
fn command_the_loop(
    model: &Model,
    linear: &mut Linear,
    controller: Option<(&crate::control::Lti, &str)>,
    actuator: &str,
) -> Result<crate::control::CommandedStateSpace, JobError> {
    let actuators = model.actuators();
    if !actuators
        .iter()
        .any(|a| a.name == actuator || a.command() == actuator)
    {
        return Err(JobError::InvalidSetting {
            field: "command".into(),
            value: actuator.into(),
            expected: if actuators.is_empty() {
                "a model with an actuator to command (section.flap.actuator, docs/control.md)"
                    .into()
            } else {
                format!(
                    "one of the model's actuators: {}",
                    actuators
                        .iter()
                        .map(|a| a.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            },
        });
    }
    let commanded =
        crate::control::commanded_state_space(&linear.ss, &actuators, controller, actuator)
            .map_err(|e| JobError::InvalidSetting {
                field: "controller".into(),
                value: controller.map_or("(none)", |c| c.1).into(),
                expected: e.to_string(),
            })?;
    if controller.is_some() {
        adopt_closed_loop(linear, commanded.ss.clone())?;
    } else {
        linear.ss = commanded.ss.clone();
    }
    Ok(commanded)
}

/// Takes `closed` as the job's state space, and its least damped oscillatory root as the
/// critical mode.
fn adopt_closed_loop(linear: &mut Linear, closed: StateSpace) -> Result<(), JobError> {
    let eig = eigenvalues_real(closed.a(), || "the closed loop".to_string())
        .map_err(StabilityError::from)?;
    if let Some(top) = eig
        .iter()
        .filter(|&&z| crate::roots::is_oscillatory(z))
        .max_by(|a, b| a.re.total_cmp(&b.re))
    {
        linear.critical = CriticalMode {
            name: format!("closed loop ({})", linear.critical.name),
            re: top.re,
            im: top.im.abs(),
            frequency: top.im.abs(),
            damping: crate::stability::damping_ratio(*top),
        };
    }
    linear.ss = closed;
    Ok(())
}

/// What a commanded-deflection run reports: the command, and every output's static gain from
/// it with its value at the end of the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CommandReport {
    /// The command input, `<actuator>_command`.
    pub command: String,
    /// The signal, in a sentence ([`Waveform::describe`]).
    pub waveform: String,
    /// Its shape (`step`, `pulse`, ...) and amplitude (rad).
    pub shape: String,
    pub amplitude: f64,
    /// With a controller: the command adds to the controller's output.
    pub closed_loop: bool,
    /// Every output of the run (the model's, the actuator positions, the command).
    pub outputs: Vec<CommandOutput>,
}

/// One output of a commanded run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CommandOutput {
    pub name: String,
    /// `G(0) = D − C A⁻¹ b` from the command (per radian); `None` where A is singular (a free
    /// model's rigid-body roots) or the loop is unstable (no steady state to reach).
    pub static_gain: Option<f64>,
    /// The value at the last sample.
    pub last: f64,
}

/// The static gains of every output of `ss` from the command of `c`.
fn command_report(ss: &StateSpace, c: &Excitation, closed_loop: bool) -> CommandReport {
    let Excitation::Command {
        column,
        feedthrough,
        waveform,
    } = c
    else {
        unreachable!("called with a command")
    };
    let stable = eigenvalues_real(ss.a(), String::new)
        .map(|e| e.iter().all(|z| z.re < 0.0))
        .unwrap_or(false);
    let gain = stable
        .then(|| ss.a().clone().lu().solve(column))
        .flatten()
        .map(|x| feedthrough - ss.c() * x);
    CommandReport {
        command: ss
            .outputs()
            .last()
            .map(|s| s.name.clone())
            .unwrap_or_default(),
        waveform: waveform.describe(),
        shape: waveform.shape().into(),
        amplitude: waveform.amplitude(),
        closed_loop,
        outputs: ss
            .outputs()
            .iter()
            .enumerate()
            .map(|(i, s)| CommandOutput {
                name: s.name.clone(),
                static_gain: gain.as_ref().map(|g| g[i]),
                last: f64::NAN,
            })
            .collect(),
    }
}

/// True for an input that forces the response to the end (a sine, a chirp: no free decay to
/// measure a growth rate on).
fn forced_throughout(input: &InputKind) -> bool {
    matches!(input, InputKind::Command { waveform, .. } if !waveform.piecewise_constant())
}

/// The settings a job checks before anything is computed.
fn check_job(settings: &JobSettings) -> Result<(), JobError> {
    if !(settings.speed.is_finite() && settings.speed > 0.0) {
        return Err(JobError::InvalidSetting {
            field: "speed".into(),
            value: format!("{:?}", settings.speed),
            expected: "a finite airspeed > 0 (model units)".into(),
        });
    }
    if !(settings.impulse.is_finite() && settings.impulse != 0.0) {
        return Err(JobError::InvalidSetting {
            field: "impulse".into(),
            value: format!("{:?}", settings.impulse),
            expected: "a finite, non-zero impulse".into(),
        });
    }
    if settings.log_every == Some(0) {
        return Err(JobError::InvalidSetting {
            field: "log_every".into(),
            value: "0".into(),
            expected: "a whole number of samples >= 1 (1 logs every sample)".into(),
        });
    }
    Ok(())
}

/// The linear model a job integrates, with what it was made from.
struct Linear {
    fit: Fit,
    trust: Trust,
    /// The gust columns' fit, for a gust or turbulence input.
    gust_fit: Option<Fit>,
    /// The structural modes at the job's speed, named.
    modes: Vec<CriticalMode>,
    /// The tracked mode with the largest real part.
    critical: CriticalMode,
    hysteretic: Hysteretic,
    ss: StateSpace,
}

/// The fits, the modes at the job's speed and the state space assembled there (with hysteretic
/// damping at the critical mode's frequency, module statespace).
fn linear_model(
    model: &Model,
    fitted: &LinearModel,
    settings: &JobSettings,
) -> Result<Linear, JobError> {
    let system = model.system();
    let fit = fitted.fit.clone();
    check_speed(settings.speed)?;
    let modes = fitted.modes_at(system, settings.speed)?;
    let critical = modes
        .iter()
        .max_by(|a, b| a.re.total_cmp(&b.re))
        .cloned()
        .ok_or_else(|| JobError::InvalidSetting {
            field: "model".into(),
            value: system.name().into(),
            expected: "at least one structural mode".into(),
        })?;
    let gust_fit = match &settings.input {
        InputKind::Gust(_) | InputKind::Turbulence { .. } => match &fitted.gust_fit {
            Some(g) => Some(g.clone()),
            None => Some(fitted.spec.fit_gust(system, &fit.realization)?),
        },
        InputKind::Impulse { .. } | InputKind::Command { .. } => None,
    };
    let hysteretic = LinearModel::hysteretic(system);
    let ss = StateSpace::assemble(
        system,
        &fit.realization,
        gust_fit.as_ref().map(|g| &g.realization),
        settings.speed,
        hysteretic,
    )?;
    let mut trust = fitted.trust.clone();
    trust.warnings.extend(trust.outside(settings.speed));
    Ok(Linear {
        fit,
        trust,
        gust_fit,
        modes,
        critical,
        hysteretic,
        ss,
    })
}

/// The job's MCAP log, created with its metadata and the fits as an attachment.
fn open_log(
    model: &Model,
    settings: &JobSettings,
    linear: &Linear,
    (critical, eig): (&CriticalMode, &[Complex64]),
    view_scale: Option<f64>,
    log_every: u64,
) -> Result<McapRecorder, JobError> {
    let mut metadata = job_metadata(
        model,
        settings,
        linear.hysteretic,
        critical,
        &linear.modes,
        eig,
        view_scale,
    );
    if let Some((_, m)) = metadata.iter_mut().find(|(k, _)| *k == "settings") {
        m.insert("log_every".into(), log_every.to_string());
        m.insert(
            "log_dt_s".into(),
            (log_every as f64 * settings.dt_s).to_string(),
        );
    }
    let rfa_json = rfa_attachment(&linear.fit, linear.gust_fit.as_ref());
    let attachments = [(
        "rfa.json",
        "application/json",
        serde_json::to_vec_pretty(&rfa_json).unwrap_or_default(),
    )];
    Ok(McapRecorder::create(
        &settings.out,
        &metadata,
        &attachments,
        model.system(),
        &linear.ss,
        RecorderOptions {
            gust: linear.gust_fit.is_some(),
            view_scale,
            log_every,
            ..RecorderOptions::default()
        },
    )?)
}

/// The job's input as the simulator takes it.
fn excitation(
    system: &AeroelasticSystem,
    settings: &JobSettings,
    n_samples: u64,
) -> Result<Excitation, JobError> {
    Ok(match &settings.input {
        InputKind::Gust(g) => Excitation::Gust(g.clone()),
        InputKind::Turbulence { spectrum, seed } => {
            let run = (settings.speed, settings.duration_s, settings.dt_s);
            Excitation::Gust(turbulence_gust(spectrum, *seed, run, n_samples)?)
        }
        InputKind::Impulse { input, .. } => Excitation::Impulse {
            input: input.resolve(system)?.index(),
            magnitude: settings.impulse,
        },
        InputKind::Command { actuator, .. } => {
            return Err(JobError::InvalidSetting {
                field: "command".into(),
                value: actuator.clone(),
                expected: "a command run's state space (the job builds it)".into(),
            })
        }
    })
}

/// A wing is drawn with its deformation exaggerated: a first pass finds the largest one.
fn wing_view_scale(
    system: &AeroelasticSystem,
    ss: &StateSpace,
    excitation: &Excitation,
    sim_settings: &SimSettings,
    interrupt: Option<&AtomicBool>,
) -> Result<Option<f64>, JobError> {
    Ok(match system.visual() {
        Visual::Wing(v) => {
            let mut extent = WingExtent {
                visual: v,
                largest: 0.0,
            };
            simulate(ss, excitation, sim_settings, &mut extent, interrupt)?;
            Some(scene::view_scale(v, extent.largest))
        }
        _ => None,
    })
}

/// The eigenvalue a run is predicted to grow or decay with, and how it was chosen.
struct Prediction {
    /// Every eigenvalue of the state space.
    eig: Vec<Complex64>,
    predicted: Complex64,
    critical: CriticalMode,
    /// The prediction is a real root growing past divergence.
    static_root: bool,
}

/// The prediction is the eigenvalue of the very model integrated with the largest real part:
/// the tracked critical mode, or a static root past divergence (which the tracked oscillatory
/// modes do not show).
fn predict(ss: &StateSpace, critical: CriticalMode, speed: f64) -> Result<Prediction, JobError> {
    let target = Complex64::new(critical.re, critical.im);
    let eig = eigenvalues_real(ss.a(), || format!("the state-space model at U = {speed}"))
        .map_err(StabilityError::from)?;
    let nearest = eig
        .iter()
        .copied()
        .min_by(|a, b| (a - target).norm().total_cmp(&(b - target).norm()))
        .unwrap_or(target);
    let top = eig
        .iter()
        .copied()
        .max_by(|a, b| a.re.total_cmp(&b.re))
        .unwrap_or(target);
    // A real root above the critical oscillation is a static instability only if it grows; a
    // stable one (an aerodynamic lag root, decaying slowly) is not divergence, and the
    // critical oscillation is still what the response is measured on.
    let static_root = top.re > nearest.re.max(0.0) && crate::roots::is_real(top, top.norm());
    let (predicted, critical) = if static_root {
        (
            top,
            CriticalMode {
                name: "divergence (static root)".into(),
                ..critical
            },
        )
    } else {
        (nearest, critical)
    };
    Ok(Prediction {
        eig,
        predicted,
        critical,
        static_root,
    })
}

/// What the growth measurement needs to know about the run.
struct Measurement {
    predicted: Complex64,
    static_root: bool,
    /// A random input: nothing to measure.
    random: bool,
    /// An input that forces the response throughout (a sine, a chirp): no free response.
    forced: bool,
    t_end_s: f64,
}

/// A measured growth rate, the output it was measured on and how.
struct Growth {
    rate: Option<f64>,
    on: String,
    by: &'static str,
}

/// Measures the growth rate on the displacement output the critical mode moves most (weighted
/// as the amplitude bound weighs them): by the matrix pencil (or the peaks) of an oscillation,
/// from ln|y| itself for a static (monotonic) root, not at all for a random response (forced
/// throughout: no free decay).
fn measure_growth(
    ss: &StateSpace,
    system: &AeroelasticSystem,
    weights: &[f64],
    observer: &Observer,
    m: Measurement,
) -> Growth {
    let shape = ss.mode_shape(m.predicted);
    let o = system.io().output_map();
    let displacements = system.io().outputs();
    let column = (0..displacements.len())
        .filter(|&i| displacements[i].is_displacement())
        .max_by(|&a, &b| {
            let size = |i: usize| {
                let s: Complex64 = (0..shape.len()).map(|j| shape[j] * o[(i, j)]).sum();
                s.norm() * weights[i].abs().max(f64::MIN_POSITIVE)
            };
            size(a).total_cmp(&size(b))
        })
        .unwrap_or(0);
    let on = displacements[column].name.clone();
    let t_from = GROWTH_FIT_FROM * m.t_end_s;
    let (rate, by) = if m.random {
        (None, "none (random input)")
    } else if m.forced {
        (None, "none (forced input)")
    } else {
        // The pencil separates the slower roots that bend a line through the peaks or ln|y|;
        // those lines are the fallbacks when it finds no such pole.
        let pencil = pencil_growth(
            &observer.history,
            column + 1,
            t_from,
            m.predicted,
            m.static_root,
            ss.states(),
        );
        match (pencil, m.static_root) {
            (Some(g), _) => (Some(g), "matrix_pencil"),
            (None, true) => (
                log_slope(
                    observer
                        .history
                        .iter()
                        .filter(|r| r[0] >= t_from)
                        .map(|r| (r[0], r[column + 1])),
                ),
                "log_slope",
            ),
            (None, false) => (observer.peaks[column].growth_rate(t_from), "peaks"),
        }
    };
    Growth { rate, on, by }
}

/// A measured growth rate this far from the prediction, relative to the larger of |Re λ| and
/// 1 % of |λ|, is reported as unreliable: the measurement agrees to 1e-4 or better on a record of
/// [`MEASURE_PERIODS`] periods (tests/simulate.rs); several per cent means the record was too
/// short or held other roots of the same rate.
pub const MEASUREMENT_AGREEMENT: f64 = 0.02;

/// Why the measured growth is not to be relied on, if it is not.
fn measurement_warning(
    measured: Option<f64>,
    predicted: Complex64,
    t_end_s: f64,
    min_record_s: f64,
    random: bool,
) -> Option<String> {
    if random {
        return None;
    }
    let short = if t_end_s < min_record_s {
        format!(
            " The record ({t_end_s:.4} s) is shorter than the {min_record_s:.4} s the \
             measurement wants."
        )
    } else {
        String::new()
    };
    let Some(m) = measured else {
        return Some(format!(
            "the growth rate could not be measured on this record.{short}"
        ));
    };
    let scale = predicted.re.abs().max(0.01 * predicted.norm());
    let off = (m - predicted.re).abs() / scale;
    (off > MEASUREMENT_AGREEMENT).then(|| {
        format!(
            "the measured growth rate {m:.6} 1/s is {:.1} % from the predicted {:.6} 1/s: the \
             measurement is unreliable here (a short record, or other roots of about the same \
             rate in the response).{short}",
            100.0 * off,
            predicted.re
        )
    })
}

/// Why a run stopped, for the summary.
fn stop_note(reason: &StopReason, settings: &SimSettings, unit: &RecordUnit) -> String {
    let bound = settings.max_amplitude;
    match *reason {
        StopReason::Completed => "the whole duration was integrated".into(),
        StopReason::NonFinite { .. } => {
            "the state stopped being finite (not recorded); the last sample is the one before"
                .into()
        }
        StopReason::Interrupted { .. } => "interrupted; the log holds every sample before".into(),
        StopReason::Diverged { t_s, amplitude } => {
            let periods = format!("{:.1} {}", t_s * unit.per_second, unit.name);
            if t_s >= settings.min_record_s {
                format!(
                    "the amplitude (the largest weighted displacement, max(|h|/b, |θ|) for a \
                     section) reached {amplitude:.6}, past the bound {bound}: far outside the \
                     linear range, with {periods} recorded, enough to measure the growth"
                )
            } else {
                format!(
                    "the amplitude reached {amplitude:.4}, {AMPLITUDE_CAP_FACTOR} times the bound \
                     {bound}, after only {periods} (the growth measurement wants \
                     {}): the response grows too fast for the measurement; a \
                     smaller impulse or gust gives it more record",
                    unit.wanted
                )
            }
        }
    }
}

/// What the growth measurement of the critical root counts its record in: periods of an
/// oscillation ([`MEASURE_PERIODS`] wanted) or time constants of a static root
/// ([`MEASURE_TIME_CONSTANTS`] wanted).
struct RecordUnit {
    per_second: f64,
    wanted: f64,
    name: &'static str,
}

impl RecordUnit {
    fn of(predicted: Complex64, static_root: bool) -> Self {
        if static_root {
            Self {
                per_second: predicted.re.abs(),
                wanted: MEASURE_TIME_CONSTANTS,
                name: "time constants of the static root",
            }
        } else {
            Self {
                per_second: predicted.im.abs() / std::f64::consts::TAU,
                wanted: MEASURE_PERIODS,
                name: "periods of the critical mode",
            }
        }
    }

    /// The record the measurement needs (s; 0 when the root sets no time scale).
    fn needed_s(&self) -> f64 {
        let t = self.wanted / self.per_second;
        if t.is_finite() {
            t
        } else {
            0.0
        }
    }
}

/// The RMS of every displacement output and load of a turbulence run beside `Ā·σ` of the state
/// space.
fn turbulence_stats(
    system: &AeroelasticSystem,
    ss: &StateSpace,
    speed: f64,
    spectrum: &Spectrum,
    seed: u64,
    moments: &Moments,
    duration: f64,
) -> Result<TurbulenceStats, JobError> {
    let grid = FrequencyGrid::for_system(system, speed, spectrum.scale_length())
        .map_err(StabilityError::from)?;
    let predicted =
        statespace_response(ss, speed, spectrum, &grid).map_err(StabilityError::from)?;
    // `statespace_response` reports the rows that are not rates, in order.
    let outputs = predicted
        .iter()
        .zip(rows_without_rates(ss.outputs()))
        .map(|(p, i)| RmsCheck {
            name: p.name.clone(),
            unit: p.unit.clone(),
            rms: moments.rms(i),
            predicted: p.abar * spectrum.sigma(),
        })
        .collect();
    Ok(TurbulenceStats {
        spectrum: spectrum.name(),
        sigma: spectrum.sigma(),
        scale_length: spectrum.scale_length(),
        seed,
        filter_states: GustFilter::new(spectrum, speed).states(),
        gust_rms: moments.rms(ss.outputs().len()),
        rms_relative_uncertainty: (spectrum.scale_length() / (2.0 * speed * duration)).sqrt(),
        outputs,
    })
}

/// The metadata records of a simulate log (`view` for a wing's drawn deformation scale).
fn job_metadata(
    model: &Model,
    settings: &JobSettings,
    hysteretic: Hysteretic,
    critical: &CriticalMode,
    modes: &[CriticalMode],
    eig: &[Complex64],
    view_scale: Option<f64>,
) -> Vec<(&'static str, BTreeMap<String, String>)> {
    let mut sim_meta = BTreeMap::new();
    for (k, v) in [
        ("speed", settings.speed.to_string()),
        ("input", settings.input.name()),
        ("impulse", settings.impulse.to_string()),
        ("duration_s", settings.duration_s.to_string()),
        ("dt_s", settings.dt_s.to_string()),
        (
            "integrator",
            format!("{:?}", settings.integrator).to_lowercase(),
        ),
        ("max_amplitude", settings.max_amplitude.to_string()),
        (
            "hysteretic_frequency",
            match hysteretic {
                Hysteretic::AtFrequency(w) => w.to_string(),
                Hysteretic::Modal => "each wind-off mode's own (g as modal viscous damping)".into(),
                Hysteretic::Omit => "none".into(),
            },
        ),
    ] {
        sim_meta.insert(k.to_string(), v);
    }
    if let InputKind::Command { actuator, waveform } = &settings.input {
        sim_meta.insert("command_actuator".into(), actuator.clone());
        sim_meta.insert("command".into(), waveform.describe());
    }
    if let InputKind::Turbulence { spectrum, seed } = &settings.input {
        for (k, v) in [
            ("spectrum", spectrum.name().to_string()),
            ("sigma", spectrum.sigma().to_string()),
            ("scale_length", spectrum.scale_length().to_string()),
            ("seed", seed.to_string()),
        ] {
            sim_meta.insert(k.to_string(), v);
        }
    }
    let mut metadata = common_metadata(&model.info(), sim_meta);
    let mut eig_meta = BTreeMap::new();
    eig_meta.insert(
        "critical".to_string(),
        serde_json::to_string(critical).unwrap_or_default(),
    );
    eig_meta.insert(
        "modes".to_string(),
        serde_json::to_string(modes).unwrap_or_default(),
    );
    eig_meta.insert(
        "all".to_string(),
        serde_json::to_string(&eig.iter().map(|z| [z.re, z.im]).collect::<Vec<_>>())
            .unwrap_or_default(),
    );
    metadata.push(("eigenvalues", eig_meta));
    if let Some(scale) = view_scale {
        let mut view = BTreeMap::new();
        view.insert("deformation_scale".to_string(), scale.to_string());
        view.insert(
            "note".to_string(),
            "/scene draws the wing's deflection and twist multiplied by deformation_scale".into(),
        );
        metadata.push(("view", view));
    }
    metadata
}

/// The `rfa.json` attachment: lags, coefficient matrices and fit reports.
pub fn rfa_attachment(fit: &Fit, gust: Option<&Fit>) -> serde_json::Value {
    let describe = |f: &Fit| {
        let mut v = json!({
            "method": f.realization.method(),
            "gammas": f.realization.lags(),
            "report": f.report,
        });
        if let Some(r) = f.realization.as_roger() {
            v["A"] = json!(r.coefficients.iter().map(matrix_rows).collect::<Vec<_>>());
        }
        v
    };
    let mut out = describe(fit);
    out["normalization"] = json!("F = 1/2 rho U^2 Q(s) q, s = i k, k = omega b / U");
    if let Some(g) = gust {
        out["gust"] = describe(g);
        out["gust"]["normalization"] = json!("F = 1/2 rho U^2 Q_G(s) w/U, w at the leading edge");
    }
    out
}

/// Samples the matrix pencil is given (of the history after `t_from`, evenly spaced): enough
/// for ten or more per period of the critical mode in a default run, few enough that the SVD
/// costs milliseconds.
const PENCIL_SAMPLES: usize = 240;
/// Exponentials identified (at most): the structural pairs and the slow lag roots that remain
/// after 30 % of the run.
const PENCIL_ORDER: usize = 16;

/// The growth rate of the critical mode identified from column `col` of the history after
/// `t_from` by the matrix pencil: Re of the identified pole nearest the predicted one in
/// frequency (folded into the decimated samples' band, within 5 % + 1 % of Nyquist), for a
/// static root the fastest-growing real pole; or None.
fn pencil_growth(
    history: &[Vec<f64>],
    col: usize,
    t_from: f64,
    predicted: Complex64,
    static_root: bool,
    states: usize,
) -> Option<f64> {
    let rows: Vec<&Vec<f64>> = history.iter().filter(|r| r[0] >= t_from).collect();
    if rows.len() < 2 {
        return None;
    }
    let stride = rows.len().div_ceil(PENCIL_SAMPLES).max(1);
    let picked: Vec<&Vec<f64>> = rows.iter().step_by(stride).copied().collect();
    let dt = picked.get(1)?[0] - picked[0][0];
    let y: Vec<f64> = picked.iter().map(|r| r[col]).collect();
    let order = PENCIL_ORDER.min(states).max(2);
    // A mode above the Nyquist frequency of the decimated samples appears folded into
    // [0, π/dt]; its Re λ is unaffected. Match the folded frequency.
    let nyquist = std::f64::consts::PI / dt;
    let w = (predicted.im.abs() + nyquist).rem_euclid(2.0 * nyquist) - nyquist;
    let w = w.abs();
    let tol = 0.05 * w + 0.01 * nyquist;
    let poles = crate::ident::matrix_pencil(&y, dt, order);
    if static_root {
        // A static root: the fastest-growing real pole (the slower ones are the other roots).
        return poles
            .into_iter()
            .filter(|l| l.im.abs() <= tol && l.re > 0.0)
            .map(|l| l.re)
            .max_by(f64::total_cmp);
    }
    poles
        .into_iter()
        .filter(|l| l.im >= 0.0 && (l.im - w).abs() <= tol)
        .min_by(|a, b| (a.im - w).abs().total_cmp(&(b.im - w).abs()))
        .map(|l| l.re)
}

/// Least-squares slope of `ln|y|` against t (None with fewer than 4 non-zero points).
fn log_slope(points: impl Iterator<Item = (f64, f64)>) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .filter(|p| p.1 != 0.0)
        .map(|(t, y)| (t, y.abs().ln()))
        .collect();
    crate::sim::least_squares_slope(&pts)
}

/// The default log path `logs/<model>_<speed>_<input>.mcap` (speed with `.` as `p`: 25 →
/// `25`, 17.5 → `17p5`; `:` in the input as `-`).
pub fn default_log_path(model: &Model, speed: f64, input: &str) -> PathBuf {
    let s = format!("{speed}").replace('.', "p").replace('-', "m");
    let input = input.replace([':', '/', ' '], "-");
    Path::new("logs").join(format!("{}_{s}_{input}.mcap", model.name()))
}
