//! The `simulate` job: fit, assemble at one speed, predict, integrate, log, measure.
//!
//! Shared by the `simulate` binary and the regression tests, so that what the tests check is
//! what a user runs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use num_complex::Complex64;
use serde::Serialize;
use serde_json::json;
use thiserror::Error;

use crate::error::{FitError, LogError, SimError, StabilityError, StateSpaceError};
use crate::log::{common_metadata, McapRecorder};
use crate::model::Model;
use crate::rfa::{matrix_rows, Fit};
use crate::sim::{
    simulate, Excitation, Gust, Integrator, PeakTracker, Recorder, Sample, SimSettings, StopReason,
    Tee,
};
use crate::stability::sweep::statespace_sweep;
use crate::statespace::StateSpace;

/// Everything that can stop a simulate job.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum JobError {
    #[error("rational function fit")]
    Fit(#[from] FitError),
    #[error("eigenvalues at the requested speed")]
    Stability(#[from] StabilityError),
    #[error("state-space model")]
    StateSpace(#[from] StateSpaceError),
    #[error("simulation")]
    Sim(#[from] SimError),
    #[error("output")]
    Log(#[from] LogError),
    #[error("`{field}` = {value}: expected {expected}")]
    InvalidSetting {
        field: String,
        value: String,
        expected: String,
    },
}

/// What excites the section.
#[derive(Debug, Clone, PartialEq)]
pub enum InputKind {
    ImpulsePlunge,
    ImpulsePitch,
    Gust(Gust),
}

impl InputKind {
    pub fn name(&self) -> &'static str {
        match self {
            InputKind::ImpulsePlunge => "impulse-plunge",
            InputKind::ImpulsePitch => "impulse-pitch",
            InputKind::Gust(Gust::OneMinusCosine { .. }) => "gust-1cos",
            InputKind::Gust(Gust::Table { .. }) => "gust-file",
        }
    }
}

/// Settings of a simulate job.
#[derive(Debug, Clone, PartialEq)]
pub struct JobSettings {
    pub speed: f64,
    pub input: InputKind,
    /// Impulse magnitude (N·s/m for plunge, N·m·s/m for pitch).
    pub impulse: f64,
    pub duration_s: f64,
    pub dt_s: f64,
    pub integrator: Integrator,
    /// Divergence bound on `max(|h|/b, |θ|)`.
    pub max_amplitude: f64,
    /// MCAP output path.
    pub out: PathBuf,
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
/// Default divergence bound on `max(|h|/b, |θ|)`: a linear model means nothing long before.
pub const DEFAULT_MAX_AMPLITUDE: f64 = 100.0;

/// The least-damped structural mode at the job's speed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CriticalMode {
    pub name: String,
    pub re: f64,
    pub im: f64,
    pub frequency: f64,
    pub damping: f64,
}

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
    /// Growth rate measured from the peaks of the simulated response (1/s), when there are
    /// enough peaks.
    pub measured_growth_rate: Option<f64>,
    /// `predicted_growth_rate < 0`.
    pub stable: bool,
    /// The signal the growth rate was measured on (`h` or `theta`).
    pub measured_on: String,
    pub out: PathBuf,
    pub messages: u64,
    pub samples: u64,
    pub t_end_s: f64,
    pub stop_reason: String,
    /// Time of the stop for diverged, non-finite and interrupted runs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stop_time_s: Option<f64>,
    pub rfa_max_rel_error: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gust_fit_max_rel_error: Option<f64>,
    /// Decimated time histories for plots: `[t, h, θ, lift, moment]` rows.
    #[serde(skip)]
    pub history: Vec<[f64; 5]>,
}

/// Growth-rate measurement uses the peaks after this fraction of the run, when the lag
/// transients and the faster-decaying mode have died out.
pub const GROWTH_FIT_FROM: f64 = 0.3;
/// Points kept for plots.
const PLOT_POINTS: u64 = 4000;

/// Collects peaks and a decimated history while samples stream to the log.
struct Observer {
    h: PeakTracker,
    theta: PeakTracker,
    history: Vec<[f64; 5]>,
    every: u64,
    count: u64,
}

impl Recorder for Observer {
    fn record(&mut self, s: &Sample) -> Result<(), LogError> {
        let y = s.outputs;
        self.h.push(s.t_s, y[0]);
        self.theta.push(s.t_s, y[1]);
        if self.count % self.every == 0 {
            self.history.push([s.t_s, y[0], y[1], y[4], y[5]]);
        }
        self.count += 1;
        Ok(())
    }
}

/// Eigenvalues of the structural modes at `speed`, tracked from low speed (named), and the
/// critical one.
pub fn modes_at(model: &Model, fit: &Fit, speed: f64) -> Result<Vec<CriticalMode>, JobError> {
    const LADDER: usize = 40;
    let speeds: Vec<f64> = (1..=LADDER)
        .map(|i| speed * i as f64 / LADDER as f64)
        .collect();
    let sweep = statespace_sweep(model, &fit.approx, &speeds, &mut |_, _| {})?;
    Ok(sweep
        .modes
        .iter()
        .map(|m| {
            let p = m.points.last().expect("non-empty sweep");
            CriticalMode {
                name: m.name.clone(),
                re: p.eigenvalue.re,
                im: p.eigenvalue.im,
                frequency: p.frequency(),
                damping: p.damping(),
            }
        })
        .collect())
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

/// Runs the job; the MCAP log is complete under `settings.out` when this returns `Ok`.
pub fn run(
    model: &Model,
    settings: &JobSettings,
    interrupt: Option<&AtomicBool>,
) -> Result<JobReport, JobError> {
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
    let b = model.semichord();
    let sim_settings = SimSettings {
        duration_s: settings.duration_s,
        dt_s: settings.dt_s,
        integrator: settings.integrator,
        max_amplitude: settings.max_amplitude,
        amplitude_weights: vec![1.0 / b, 1.0, 0.0, 0.0, 0.0, 0.0],
    };
    let n_samples = sim_settings.validate()? + 1;
    let fit = model.fit_rfa()?;
    let modes = modes_at(model, &fit, settings.speed)?;
    let critical = modes
        .iter()
        .max_by(|a, b| a.re.total_cmp(&b.re))
        .cloned()
        .expect("at least one mode");
    let gust_fit = match &settings.input {
        InputKind::Gust(_) => Some(model.fit_gust(&model.rfa, &fit.approx)?),
        _ => None,
    };
    // Hysteretic damping at the critical mode's frequency (module statespace).
    let omega_g = (model.structure.hysteretic_g > 0.0 && critical.frequency > 0.0)
        .then_some(critical.frequency);
    let ss = StateSpace::assemble_with_gust(
        model,
        &fit.approx,
        gust_fit.as_ref().map(|g| &g.approx),
        settings.speed,
        omega_g,
    )?;
    // The prediction is the eigenvalue of the very model integrated with the largest real
    // part: the tracked critical mode, or a static root past divergence (which the tracked
    // oscillatory modes do not show).
    let target = Complex64::new(critical.re, critical.im);
    let eig = ss.a.clone().complex_eigenvalues();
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
    let static_root =
        top.re > nearest.re && top.im.abs() <= 1e-9 * top.norm().max(f64::MIN_POSITIVE);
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

    let excitation = match &settings.input {
        InputKind::ImpulsePlunge => Excitation::Impulse {
            input: 0,
            magnitude: settings.impulse,
        },
        InputKind::ImpulsePitch => Excitation::Impulse {
            input: 1,
            magnitude: settings.impulse,
        },
        InputKind::Gust(g) => Excitation::Gust(g.clone()),
    };

    let mut sim_meta = BTreeMap::new();
    for (k, v) in [
        ("speed", settings.speed.to_string()),
        ("input", settings.input.name().to_string()),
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
            omega_g.map_or("none".into(), |w| w.to_string()),
        ),
    ] {
        sim_meta.insert(k.to_string(), v);
    }
    let mut metadata = common_metadata(model, sim_meta);
    let mut eig_meta = BTreeMap::new();
    eig_meta.insert(
        "critical".to_string(),
        serde_json::to_string(&critical).expect("serializes"),
    );
    eig_meta.insert(
        "modes".to_string(),
        serde_json::to_string(&modes).expect("serializes"),
    );
    eig_meta.insert(
        "all".to_string(),
        serde_json::to_string(&eig.iter().map(|z| [z.re, z.im]).collect::<Vec<_>>())
            .expect("serializes"),
    );
    metadata.push(("eigenvalues", eig_meta));
    let mut rfa_json = json!({
        "normalization": "F = 1/2 rho U^2 Q(s) q, s = i k, k = omega b / U, q = [h/b, theta]",
        "gammas": fit.approx.gammas,
        "A": fit.approx.coefficients.iter().map(matrix_rows).collect::<Vec<_>>(),
        "report": fit.report,
    });
    if let Some(g) = &gust_fit {
        rfa_json["gust"] = json!({
            "normalization": "F = 1/2 rho U^2 Q_G(s) w/U, w at the leading edge",
            "gammas": g.approx.gammas,
            "A": g.approx.coefficients.iter().map(matrix_rows).collect::<Vec<_>>(),
            "report": g.report,
        });
    }
    let attachments = [(
        "rfa.json",
        "application/json",
        serde_json::to_vec_pretty(&rfa_json).expect("serializes"),
    )];
    let mut log = McapRecorder::create(
        &settings.out,
        &metadata,
        &attachments,
        b,
        model.section.a,
        model.structure.dof(),
        gust_fit.is_some(),
    )?;
    let mut observer = Observer {
        h: PeakTracker::default(),
        theta: PeakTracker::default(),
        history: Vec::new(),
        every: (n_samples / PLOT_POINTS).max(1),
        count: 0,
    };
    let outcome = {
        let mut tee = Tee(&mut log, &mut observer);
        simulate(&ss, &excitation, &sim_settings, &mut tee, interrupt)?
    };
    let summary = log.finish()?;

    // Measure on the coordinate the critical mode moves most (h/b against θ, both
    // nondimensional in q): from the peaks of an oscillation, or from ln|y| itself for a
    // static (monotonic) root.
    let shape = ss.mode_shape(predicted);
    let on_theta = shape.len() < 2 || shape[1].norm() >= shape[0].norm();
    let (tracker, measured_on, column) = if on_theta {
        (&observer.theta, "theta", 2)
    } else {
        (&observer.h, "h", 1)
    };
    let t_from = GROWTH_FIT_FROM * outcome.t_end_s;
    let measured = if static_root {
        log_slope(
            observer
                .history
                .iter()
                .filter(|r| r[0] >= t_from)
                .map(|r| (r[0], r[column])),
        )
    } else {
        tracker.growth_rate(t_from)
    };
    let stop_time_s = match outcome.stop_reason {
        StopReason::Completed => None,
        StopReason::Diverged { t_s, .. }
        | StopReason::NonFinite { t_s }
        | StopReason::Interrupted { t_s } => Some(t_s),
    };
    Ok(JobReport {
        model: model.name.clone(),
        speed: settings.speed,
        input: settings.input.name().to_string(),
        integrator: format!("{:?}", settings.integrator).to_lowercase(),
        critical_mode: CriticalMode {
            re: predicted.re,
            im: predicted.im.abs(),
            frequency: predicted.im.abs(),
            damping: crate::stability::damping_ratio(predicted),
            ..critical
        },
        modes,
        predicted_growth_rate: predicted.re,
        measured_growth_rate: measured,
        stable: predicted.re < 0.0,
        measured_on: measured_on.to_string(),
        out: summary.path,
        messages: summary.messages,
        samples: outcome.samples,
        t_end_s: outcome.t_end_s,
        stop_reason: outcome.stop_reason.name().to_string(),
        stop_time_s,
        rfa_max_rel_error: fit.report.max_rel_error,
        gust_fit_max_rel_error: gust_fit.map(|g| g.report.max_rel_error),
        history: observer.history,
    })
}

/// Least-squares slope of `ln|y|` against t (None with fewer than 4 non-zero points).
fn log_slope(points: impl Iterator<Item = (f64, f64)>) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .filter(|p| p.1 != 0.0)
        .map(|(t, y)| (t, y.abs().ln()))
        .collect();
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

/// The default log path `logs/<model>_<speed>.mcap` (speed with `.` as `p`: 25 → `25`,
/// 17.5 → `17p5`).
pub fn default_log_path(model: &Model, speed: f64) -> PathBuf {
    let s = format!("{speed}").replace('.', "p").replace('-', "m");
    Path::new("logs").join(format!("{}_{s}.mcap", model.name))
}
