//! `simulate`: time response of the RFA state-space model at one airspeed, logged to MCAP.

use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{anyhow, Context};
use clap::{Parser, ValueEnum};

use fluttersim::job::{self, InputKind, JobSettings};
use fluttersim::sim::{Gust, Integrator, MAX_SAMPLES};
use fluttersim::turbulence::{Spectrum, DEFAULT_SCALE_LENGTH_M};
use fluttersim::{plot, Model};

mod nonlinear {
    //! `simulate` on a model with a `nonlinear` block ([`fluttersim::job::nonlinear`]).

    use anyhow::{anyhow, Context};
    use fluttersim::job::nonlinear::{self as nl, NonlinearSettings};
    use fluttersim::job::{self, InputKind};
    use fluttersim::nonlinear::{Method, ADAPTIVE_RTOL};
    use fluttersim::Model;

    /// Nonlinear runs are this many times the linear default duration: a limit cycle takes
    /// tens to hundreds of periods to settle.
    const DURATION_FACTOR: f64 = 10.0;

    pub(super) fn run(args: &super::Args, model: &Model, speed: f64) -> anyhow::Result<()> {
        check_options(args)?;
        let initial = fluttersim::cli::parse_initial(&args.initial)?;
        let driven = args.input.is_some() || args.command.is_some();
        let kind = if driven {
            Some(super::input_kind(args, model, speed)?)
        } else {
            None
        };
        let impulse = impulse_of(args, model, kind.as_ref())?;
        if args.plot.is_some() {
            super::check_plot_outputs(args, model)?;
        }
        let controller = super::load_controller(args, model)?;
        let fitted = job::fit_for(model, kind.as_ref().unwrap_or(&InputKind::impulse_plunge()))
            .context("the linear model")?;
        let (duration_s, dt_s) = timing(args, model, &fitted, speed)?;
        let label = run_label(kind.as_ref(), controller.is_some());
        let out = fluttersim::cli::output_path(
            args.out.as_deref(),
            job::default_log_path(model, speed, &format!("nonlinear-{label}")),
        )?;
        let mut outputs = fluttersim::cli::Outputs::new();
        let tmp = outputs.stage(&out)?;
        let plot_tmp = args.plot.as_ref().map(|p| outputs.stage(p)).transpose()?;
        let settings = NonlinearSettings {
            speed,
            duration_s,
            dt_s,
            initial,
            impulse,
            method: match args.integrator {
                super::IntegratorArg::Exact => Method::Auto,
                super::IntegratorArg::Dopri5 => Method::Adaptive {
                    rtol: ADAPTIVE_RTOL,
                },
            },
            lco: Default::default(),
        };
        let drive = drive_of(kind.as_ref(), controller.as_ref());
        let mut report = nl::run_driven(model, &fitted, &settings, drive, None, Some(&tmp))?;
        if let (Some(path), Some(tmp)) = (&args.plot, &plot_tmp) {
            draw_plot(args, model, &report, tmp).with_context(|| {
                format!(
                    "drawing {} (neither it nor the log {} was written)",
                    path.display(),
                    out.display()
                )
            })?;
        }
        report.layout = super::stage_model_layout(&mut outputs, &out, model, &report.topics)?;
        outputs.commit()?;
        report.out = Some(out);
        if args.json {
            fluttersim::cli::emit(&(serde_json::to_string_pretty(&report)? + "\n"))?;
        } else {
            fluttersim::cli::emit(&nl::report_text(&report))?;
        }
        Ok(())
    }

    /// The options a nonlinear run refuses: `--max-amplitude`, and the gust and turbulence
    /// options without an `--input` or `--command`.
    fn check_options(args: &super::Args) -> anyhow::Result<()> {
        if (args.max_amplitude - job::DEFAULT_MAX_AMPLITUDE).abs() > 0.0 {
            return Err(anyhow!(
                "--max-amplitude (a nonlinear run stops at 1e4 times its law's scale) is not \
                 supported on a nonlinear model (--linear runs the linear model)"
            ));
        }
        let driven = args.input.is_some() || args.command.is_some();
        for (given, option) in super::gust_options(args) {
            if given && !driven {
                return Err(anyhow!(
                    "{option} applies to an --input (gust-1cos, gust-file, turbulence-*): \
                     without one a nonlinear run is a release"
                ));
            }
        }
        Ok(())
    }

    /// The impulse of an `--input impulse-*` as (the input's name, `--impulse`); the input of
    /// any other kind checked against the model.
    fn impulse_of(
        args: &super::Args,
        model: &Model,
        kind: Option<&InputKind>,
    ) -> anyhow::Result<Option<(String, f64)>> {
        Ok(match kind {
            Some(k @ InputKind::Impulse { .. }) => {
                let io = model.system().io();
                let input = job::check_input(model.system(), k)?.and_then(|i| io.input_signal(i));
                input.map(|s| (s.name.clone(), args.impulse))
            }
            Some(k) => {
                job::check_input(model.system(), k)?;
                None
            }
            None => None,
        })
    }

    /// `--duration` and `--dt`, each defaulting to the linear model's
    /// ([`job::default_timing`]), the duration [`DURATION_FACTOR`] times longer.
    fn timing(
        args: &super::Args,
        model: &Model,
        fitted: &fluttersim::case::LinearModel,
        speed: f64,
    ) -> anyhow::Result<(f64, f64)> {
        Ok(match (args.duration, args.dt) {
            (Some(d), Some(t)) => (d, t),
            (d, t) => {
                let modes = job::modes_at(model.system(), &fitted.fit.realization, speed)?;
                let (dd, dt) = job::default_timing(&modes);
                (d.unwrap_or(DURATION_FACTOR * dd), t.unwrap_or(dt))
            }
        })
    }

    /// The run's name in the default log path: the input's, `impulse` or `release`, with
    /// `-closed` under a controller.
    fn run_label(kind: Option<&InputKind>, closed: bool) -> String {
        let label = match kind {
            Some(InputKind::Impulse { .. }) => "impulse".into(),
            Some(k) => k.name(),
            None => "release".into(),
        };
        if closed {
            format!("{label}-closed")
        } else {
            label
        }
    }

    /// What drives the nonlinear run: the input `kind` and the controller.
    fn drive_of<'a>(
        kind: Option<&'a InputKind>,
        controller: Option<&'a (fluttersim::control::Lti, String)>,
    ) -> nl::Drive<'a> {
        nl::Drive {
            gust: match kind {
                Some(InputKind::Gust(g)) => Some(g),
                _ => None,
            },
            turbulence: match kind {
                Some(InputKind::Turbulence { spectrum, seed }) => Some((spectrum, *seed)),
                _ => None,
            },
            command: match kind {
                Some(InputKind::Command { actuator, waveform }) => {
                    Some((actuator.as_str(), waveform))
                }
                _ => None,
            },
            controller: controller.map(|(k, n)| (k, n.as_str())),
        }
    }

    /// `--plot` of a nonlinear run: the time plot the linear path draws (the same panels,
    /// from `--plot-outputs`), without the linear growth envelope (a limit cycle neither grows
    /// nor decays), titled with the response's status.
    fn draw_plot(
        args: &super::Args,
        model: &Model,
        report: &nl::NonlinearReport,
        tmp: &std::path::Path,
    ) -> anyhow::Result<()> {
        let units = model.system().units();
        let mut title = format!(
            "{} at U = {} {} ({}{}), nonlinear: {}",
            model.name(),
            report.speed,
            units.speed(),
            report.input,
            if report.controller.is_some() {
                ", closed loop"
            } else {
                ""
            },
            report.lco.status.name()
        );
        if let Some(f) = report.lco.frequency_hz {
            title += &format!(" at {f:.4} Hz");
        }
        // No growth envelope: the response of a nonlinear model has no one growth rate.
        super::draw_history(
            args,
            model,
            &title,
            (&report.history_names, &report.history),
            None,
            tmp,
        )
    }
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Runs of at least this many samples have their log size estimated first, from two pilot runs
/// ([`job::estimate_log`], about 4 % extra work at this length); below it no log reaches
/// [`MAX_LOG_BYTES`] (measured 270–840 B per sample on the shipped models).
const ESTIMATE_FROM_SAMPLES: u64 = 100_000;
/// Logs estimated above this size need `--force`: 2 GB, a large Foxglove upload and a disk
/// filled by a mistyped `--dt`.
const MAX_LOG_BYTES: f64 = 2e9;

/// Runs of at least this many samples show a progress bar (on a terminal).
const PROGRESS_FROM_SAMPLES: u64 = 1_000_000;

/// The inputs `--input` accepts, for messages.
const INPUTS: &str = "impulse-plunge, impulse-pitch (a section), impulse:NAME (an input or mode \
                      of the model), gust-1cos, gust-file, turbulence-vk, turbulence-dryden";

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum IntegratorArg {
    /// Matrix exponential, first-order hold on inputs.
    Exact,
    /// ode_solvers' Dormand-Prince 5(4), rtol = atol = 1e-10.
    Dopri5,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PlotScaleArg {
    Linear,
    Log,
}

/// Impulse or gust response of a model at one airspeed, written to an MCAP log for Foxglove.
#[derive(Debug, Parser)]
#[command(version, allow_negative_numbers = true)]
struct Args {
    /// Airspeed (model units: m/s, or U/(b ω_θ) for a nondimensional model).
    #[arg(long)]
    speed: f64,
    /// A controller (JSON, .npz or .mat; docs/control.md) closing a loop around the model's actuators: the
    /// response is the closed loop's, and the actuator positions are logged on
    /// `/<prefix>/control`.
    #[arg(long)]
    controller: Option<PathBuf>,
    /// A commanded deflection ACTUATOR=SHAPE:key=value,... instead of --input, e.g.
    /// `flap=step:amplitude=1deg`, `flap=doublet:amplitude=0.01,duration=0.1`,
    /// `flap=sine:amplitude=0.5deg,frequency=6`, `flap=chirp:amplitude=0.5deg,from=1,to=10,duration=5`
    /// (pulse, start=T0 too; docs/control.md). Open loop the actuator is in series; with
    /// --controller the command adds to the controller's. The command and the actuator
    /// position are logged on `/<prefix>/control`.
    #[arg(long, value_name = "ACTUATOR=SHAPE")]
    command: Option<String>,
    /// Model file (JSON, see docs/model-files.md).
    #[arg(long, default_value = fluttersim::DEFAULT_MODEL)]
    model: PathBuf,
    /// Simulated time (s) [default: 5, or 20 periods of the slowest mode if longer].
    #[arg(long)]
    duration: Option<f64>,
    /// Output step (s) [default: 0.001, between 1/1000 and 1/50 of the fastest mode's period].
    #[arg(long)]
    dt: Option<f64>,
    /// Log every Nth sample (and the last); 1 logs every sample. The run, its report, growth
    /// measurement and --plot use every sample [default: 1; for a wing, 4 samples per period
    /// of the fastest structural mode, docs/logs.md].
    #[arg(long)]
    log_every: Option<u64>,
    /// Excitation: impulse-plunge | impulse-pitch (a section); impulse:NAME on an input or mode
    /// of the model (e.g. impulse:mode2); gust-1cos (--gust-length, --gust-velocity); gust-file
    /// (--gust-file); turbulence-vk | turbulence-dryden (--sigma, --scale-length, --seed)
    /// [default: impulse-plunge for a section, else an impulse on the first mode].
    #[arg(long)]
    input: Option<String>,
    /// Impulse magnitude (N·s/m or N·m·s/m).
    #[arg(long, default_value_t = 1.0)]
    impulse: f64,
    /// 1-cosine gust gradient length H (m; the gust lasts 2H of travel). Default: 10 semichords.
    #[arg(long)]
    gust_length: Option<f64>,
    /// 1-cosine gust design velocity (m/s, up). Default: 1 % of the airspeed (0.01 rad).
    #[arg(long)]
    gust_velocity: Option<f64>,
    /// Gust velocity history, CSV rows `t,w` (s, m/s).
    #[arg(long)]
    gust_file: Option<PathBuf>,
    /// Turbulence: RMS gust velocity σ (model units) [default: 1].
    #[arg(long)]
    sigma: Option<f64>,
    /// Turbulence: scale length L (model length units) [default: 762 m = 2500 ft].
    #[arg(long)]
    scale_length: Option<f64>,
    /// Turbulence: seed of the random gust (the same seed gives the same gust) [default: 1].
    #[arg(long)]
    seed: Option<u64>,
    /// Air density (model units) instead of the model's.
    #[arg(long)]
    density: Option<f64>,
    /// Altitude (model length units, 0 to 20 km): the ISA density instead of the model's.
    #[arg(long)]
    altitude: Option<f64>,
    /// Integrator.
    #[arg(long, value_enum, default_value_t = IntegratorArg::Exact)]
    integrator: IntegratorArg,
    /// Stop when max(|h|/b, |θ|) exceeds this, far outside the linear range, once 4 periods of
    /// the critical mode are recorded to measure the growth (at 100 times it regardless); a
    /// diverging run is an outcome, not an error.
    #[arg(long, default_value_t = job::DEFAULT_MAX_AMPLITUDE)]
    max_amplitude: f64,
    /// MCAP output (default `logs/<model>_<speed>_<input>.mcap`, e.g. logs/wind_tunnel_wing_25_impulse-plunge.mcap).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also draw the response against time (SVG): the physical outputs (a section's h, θ, lift
    /// and moment; a wing's tip deflection and twist, root bending moment and torque) with the
    /// critical mode's predicted envelope.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// The channels of --plot, comma-separated: `physical` (the default), `modal` (the modal
    /// amplitudes, the envelope around the critical mode's) or output and load names (e.g.
    /// `tip_twist,lift`).
    #[arg(long, default_value = "physical")]
    plot_outputs: String,
    /// The responses of --plot: linear, or log (log10 |y|, where the envelope of a growing
    /// mode is a straight line and its first periods are visible).
    #[arg(long, value_enum, default_value_t = PlotScaleArg::Linear)]
    plot_scale: PlotScaleArg,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
    /// Write a log estimated larger than 2 GB (without it such a run is refused before it
    /// starts).
    #[arg(long)]
    force: bool,
    /// Nonlinear models: an initial displacement NAME=VALUE of a displacement output (h,
    /// theta, beta, a mode) or a nonlinear coordinate (pitch, flap, ...), repeatable [default:
    /// the first nonlinear coordinate released, docs/nonlinear.md]; an --input impulse adds to it.
    #[arg(long = "initial", value_name = "NAME=VALUE")]
    initial: Vec<String>,
    /// Run the linear model of a model file with a `nonlinear` block (the block ignored).
    #[arg(long)]
    linear: bool,
}

fn main() -> ExitCode {
    let result = run(Args::parse());
    // An interrupted run has finished its log; say so in the exit code, as shells do.
    if result.is_ok() && INTERRUPTED.load(Ordering::Relaxed) {
        return ExitCode::from(130);
    }
    fluttersim::cli::exit(result)
}

fn positive(name: &str, v: f64, unit: &str) -> anyhow::Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(anyhow!(
            "--{name} {v}: expected a finite number > 0 ({unit})"
        ))
    }
}

/// The input of `--input` and the options that go with it: an option that does not apply to
/// the chosen input is an error, not silently ignored.
fn input_kind(args: &Args, model: &Model, speed: f64) -> anyhow::Result<InputKind> {
    if let Some(text) = &args.command {
        return command_kind(args, model, text);
    }
    let system = model.system();
    let default_input = if model.section().is_some() {
        "impulse-plunge".to_string()
    } else {
        format!("impulse:{}", system.structure().names()[0])
    };
    let input_text = args.input.clone().unwrap_or(default_input);
    check_input_options(args, &input_text)?;
    match input_text.as_str() {
        "impulse-plunge" | "impulse-pitch" if model.section().is_none() => Err(anyhow!(
            "--input {input_text}: expected impulse:NAME for a model that is not a section \
             (its inputs: {})",
            system
                .io()
                .inputs()
                .iter()
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )),
        "impulse-plunge" => Ok(InputKind::impulse_plunge()),
        "impulse-pitch" => Ok(InputKind::impulse_pitch()),
        "gust-1cos" => one_minus_cosine(args, model.semichord(), speed),
        "turbulence-vk" | "turbulence-dryden" => turbulence(args, &input_text),
        "gust-file" => gust_file(args),
        other => match other.strip_prefix("impulse:") {
            Some(name) => Ok(InputKind::impulse_on(system, name)?),
            None => Err(anyhow!("--input {other}: expected one of {INPUTS}")),
        },
    }
}

/// Options that do not apply to the input `input_text` are errors, not silently ignored.
fn check_input_options(args: &Args, input_text: &str) -> anyhow::Result<()> {
    for (given, option, needs) in [
        (args.gust_length.is_some(), "--gust-length", "gust-1cos"),
        (args.gust_velocity.is_some(), "--gust-velocity", "gust-1cos"),
        (args.gust_file.is_some(), "--gust-file", "gust-file"),
        (args.sigma.is_some(), "--sigma", "turbulence-*"),
        (
            args.scale_length.is_some(),
            "--scale-length",
            "turbulence-*",
        ),
        (args.seed.is_some(), "--seed", "turbulence-*"),
    ] {
        let applies = match needs.strip_suffix('*') {
            Some(prefix) => input_text.starts_with(prefix),
            None => input_text == needs,
        };
        if given && !applies {
            return Err(anyhow!(
                "{option} applies to --input {needs} only (the input is {input_text})"
            ));
        }
    }
    Ok(())
}

/// `--input gust-1cos`: `--gust-length` (default 10 semichords `b`) and `--gust-velocity`
/// (default 1 % of `speed`).
fn one_minus_cosine(args: &Args, b: f64, speed: f64) -> anyhow::Result<InputKind> {
    Ok(InputKind::Gust(Gust::OneMinusCosine {
        gradient_m: positive("gust-length", args.gust_length.unwrap_or(10.0 * b), "m")?,
        velocity_m_s: match args.gust_velocity {
            Some(w) if w.is_finite() => w,
            Some(w) => {
                return Err(anyhow!(
                    "--gust-velocity {w}: expected a finite velocity (m/s)"
                ))
            }
            None => 0.01 * speed,
        },
        speed,
    }))
}

/// `--input turbulence-vk` or `turbulence-dryden` (`input_text`): `--sigma`, `--scale-length`,
/// `--seed`.
fn turbulence(args: &Args, input_text: &str) -> anyhow::Result<InputKind> {
    let sigma = positive("sigma", args.sigma.unwrap_or(1.0), "model units")?;
    let scale_length = positive(
        "scale-length",
        args.scale_length.unwrap_or(DEFAULT_SCALE_LENGTH_M),
        "model length units",
    )?;
    Ok(InputKind::Turbulence {
        spectrum: if input_text == "turbulence-vk" {
            Spectrum::VonKarman {
                sigma,
                scale_length,
            }
        } else {
            Spectrum::Dryden {
                sigma,
                scale_length,
            }
        },
        seed: args.seed.unwrap_or(1),
    })
}

/// `--input gust-file`: the gust of `--gust-file FILE.csv`.
fn gust_file(args: &Args) -> anyhow::Result<InputKind> {
    let path = args
        .gust_file
        .as_ref()
        .ok_or_else(|| anyhow!("--input gust-file needs --gust-file FILE.csv"))?;
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the gust file", path.display()))?;
    Ok(InputKind::Gust(Gust::from_csv(
        &text,
        &path.display().to_string(),
    )?))
}

/// The options that shape an `--input` (a gust or turbulence), and whether each was given.
fn gust_options(args: &Args) -> [(bool, &'static str); 6] {
    [
        (args.gust_length.is_some(), "--gust-length"),
        (args.gust_velocity.is_some(), "--gust-velocity"),
        (args.gust_file.is_some(), "--gust-file"),
        (args.sigma.is_some(), "--sigma"),
        (args.scale_length.is_some(), "--scale-length"),
        (args.seed.is_some(), "--seed"),
    ]
}

/// `--command ACTUATOR=SHAPE`: the actuator must be the model's, and no --input option goes
/// with it.
fn command_kind(args: &Args, model: &Model, text: &str) -> anyhow::Result<InputKind> {
    let input = [(args.input.is_some(), "--input")];
    let impulse = [((args.impulse - 1.0).abs() > 0.0, "--impulse")];
    for (given, option) in input.into_iter().chain(gust_options(args)).chain(impulse) {
        if given {
            return Err(anyhow!(
                "--command {text}: {option} does not go with it (the command is the input)"
            ));
        }
    }
    let actuators: Vec<String> = model.actuators().iter().map(|a| a.name.clone()).collect();
    let (actuator, shape) = text.split_once('=').ok_or_else(|| {
        anyhow!(
            "--command {text}: expected ACTUATOR=SHAPE, e.g. flap=step:amplitude=1deg (the \
             model's actuators: {})",
            if actuators.is_empty() {
                "none".to_string()
            } else {
                actuators.join(", ")
            }
        )
    })?;
    let actuator = actuator.trim();
    let actuator = actuator.strip_suffix("_command").unwrap_or(actuator);
    if !actuators.iter().any(|a| a == actuator) {
        return Err(anyhow!(
            "--command {text}: the model has no actuator {actuator:?}: {}",
            if actuators.is_empty() {
                "it has none (give section.flap.actuator, docs/control.md)".to_string()
            } else {
                format!("expected one of {}", actuators.join(", "))
            }
        ));
    }
    let waveform = fluttersim::sim::waveform::Waveform::parse(shape)
        .with_context(|| format!("--command {text}"))?;
    Ok(InputKind::Command {
        actuator: actuator.to_string(),
        waveform,
    })
}

fn run(args: Args) -> anyhow::Result<()> {
    // First, so that a signal at any time after start finishes the log instead of killing.
    ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::Relaxed))
        .context("installing the Ctrl-C handler")?;
    let model = fluttersim::cli::load_model(&args.model)?;
    let (model, air) = fluttersim::cli::with_air(&model, args.density, args.altitude)?;
    let system = model.system();
    let speed = positive(
        "speed",
        args.speed,
        "airspeed in model units; U = 0 has no aerodynamics",
    )?;
    if !model.nonlinearities().is_empty() && !args.linear {
        return nonlinear::run(&args, &model, speed);
    }
    if !args.initial.is_empty() {
        return Err(anyhow!(
            "--initial applies to a model with a `nonlinear` block (run without --linear)"
        ));
    }
    let input = input_kind(&args, &model, speed)?;
    job::check_input(system, &input)?;
    let out = fluttersim::cli::output_path(
        args.out.as_deref(),
        job::default_log_path(&model, speed, &input.name()),
    )?;
    let fitted = job::fit_for(&model, &input).context("the linear model")?;
    let settings = job_settings(&args, &model, &fitted, speed, input)?;
    let estimate = log_estimate(&args, &model, &fitted, &settings, &out)?;
    // The log and the plot are written to temporaries and renamed together at the end: a plot
    // that cannot be drawn leaves no log behind (and the summary is still printed).
    let mut outputs = fluttersim::cli::Outputs::new();
    let settings = JobSettings {
        out: outputs.stage(&out)?,
        ..settings
    };
    let plot_tmp = args.plot.as_ref().map(|p| outputs.stage(p)).transpose()?;
    if args.plot.is_some() {
        check_plot_outputs(&args, &model)?;
    }
    let controller = load_controller(&args, &model)?;
    let mut report = run_job(&model, &fitted, &settings, controller.as_ref())?;
    report.out = out.clone();
    let written = write_files(&args, &model, &mut report, plot_tmp.as_deref(), outputs);
    for w in report
        .rfa_warnings
        .iter()
        .chain(&report.measurement_warning)
    {
        eprintln!("warning: {w}");
    }
    if args.json {
        let mut value = serde_json::to_value(&report)?;
        if let Some(e) = &estimate {
            value["log_estimate"] = serde_json::to_value(e)?;
        }
        fluttersim::cli::emit(&(serde_json::to_string_pretty(&value)? + "\n"))?;
        return written;
    }
    let text = text_report(
        &args,
        &model,
        air.as_deref(),
        &settings,
        &report,
        written.is_ok(),
    )?;
    fluttersim::cli::emit(&text)?;
    written
}

/// The linear job (closed around `controller` when given) with a progress bar, stopped by
/// Ctrl-C ([`INTERRUPTED`]).
fn run_job(
    model: &Model,
    fitted: &fluttersim::case::LinearModel,
    settings: &JobSettings,
    controller: Option<&(fluttersim::control::Lti, String)>,
) -> anyhow::Result<job::JobReport> {
    let bar = progress_bar((settings.duration_s / settings.dt_s).round() + 1.0);
    let mut on_progress = |done: u64, _: u64| {
        if let Some(b) = &bar {
            b.set_position(done);
        }
    };
    let report = match controller {
        Some((k, name)) => job::run_closed_loop(
            model,
            fitted,
            settings,
            (k, name),
            Some(&INTERRUPTED),
            &mut on_progress,
        ),
        None => job::run_with_progress(
            model,
            fitted,
            settings,
            Some(&INTERRUPTED),
            &mut on_progress,
        ),
    };
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    Ok(report?)
}

/// The Foxglove layout of a simulation log of `model` with `topics`, staged beside `log`.
fn stage_model_layout(
    outputs: &mut fluttersim::cli::Outputs,
    log: &std::path::Path,
    model: &Model,
    topics: &[String],
) -> Result<Option<std::path::PathBuf>, fluttersim::cli::OutputError> {
    fluttersim::cli::stage_layout(
        outputs,
        log,
        fluttersim::log::layout::Template::of(model.system().visual()),
        topics,
        &[],
    )
}

/// The plot (drawn to `plot_tmp`) and the Foxglove layout staged, then every staged file
/// renamed into place: a plot that cannot be drawn leaves none behind.
fn write_files(
    args: &Args,
    model: &Model,
    report: &mut job::JobReport,
    plot_tmp: Option<&std::path::Path>,
    mut outputs: fluttersim::cli::Outputs,
) -> anyhow::Result<()> {
    let out = report.out.clone();
    let written = match (&args.plot, plot_tmp) {
        (Some(path), Some(tmp)) => draw_plot(args, model, report, tmp).with_context(|| {
            format!(
                "drawing {} (neither it nor the log {} was written)",
                path.display(),
                out.display()
            )
        }),
        _ => Ok(()),
    };
    written.and_then(|()| {
        report.layout = stage_model_layout(&mut outputs, &out, model, &report.topics)?;
        Ok(outputs.commit().map(|_| ())?)
    })
}

/// The job's settings from the options; an unset duration or step comes from the modes at
/// `speed` ([`job::default_timing`]).
fn job_settings(
    args: &Args,
    model: &Model,
    fitted: &fluttersim::case::LinearModel,
    speed: f64,
    input: InputKind,
) -> anyhow::Result<JobSettings> {
    let (duration_s, dt_s) = match (args.duration, args.dt) {
        (Some(d), Some(t)) => (d, t),
        (d, t) => {
            let modes = fitted.modes_at(model.system(), speed)?;
            let (dd, dt) = job::default_timing(&modes);
            (d.unwrap_or(dd), t.unwrap_or(dt))
        }
    };
    Ok(JobSettings {
        speed,
        input,
        impulse: args.impulse,
        duration_s,
        dt_s,
        log_every: args.log_every,
        integrator: match args.integrator {
            IntegratorArg::Exact => Integrator::Exact,
            IntegratorArg::Dopri5 => Integrator::Dopri5,
        },
        max_amplitude: args.max_amplitude,
        out: PathBuf::new(),
    })
}

/// Long runs: the log's size first, and a refusal above [`MAX_LOG_BYTES`] unless `--force`.
/// Beyond the simulator's own sample limit the run is refused by its validation, with its
/// message, so no estimate is made there.
fn log_estimate(
    args: &Args,
    model: &Model,
    fitted: &fluttersim::case::LinearModel,
    settings: &JobSettings,
    out: &std::path::Path,
) -> anyhow::Result<Option<job::LogEstimate>> {
    let requested = (settings.duration_s / settings.dt_s).round() + 1.0;
    if !(requested >= ESTIMATE_FROM_SAMPLES as f64 && requested <= MAX_SAMPLES as f64) {
        return Ok(None);
    }
    let probe = JobSettings {
        out: out.to_path_buf(),
        ..settings.clone()
    };
    let e = job::estimate_log(model, fitted, &probe).context("estimating the log size")?;
    if e.bytes > MAX_LOG_BYTES && !args.force {
        return Err(anyhow!(
            "--duration {} s at --dt {} s: {} samples make a log of about {:.2} GB ({:.0} B per \
             sample, measured on two short pilot runs), above the {:.0} GB limit: pass --force \
             to write it, or use a longer --dt or a shorter --duration",
            settings.duration_s,
            settings.dt_s,
            e.samples,
            e.bytes / 1e9,
            e.bytes_per_sample,
            MAX_LOG_BYTES / 1e9
        ));
    }
    if !args.json {
        eprintln!(
            "log estimate: {:.1} MB ({} samples at {:.0} B per sample)",
            e.bytes / 1e6,
            e.samples,
            e.bytes_per_sample
        );
    }
    Ok(Some(e))
}

/// A progress bar on stderr for long runs (a terminal only; --json and pipes stay clean).
///
/// `samples` is the requested count as a float: a `--dt` of 0 (refused by the job, which runs
/// after this) makes it infinite, and no bar is drawn for a count that is not finite.
fn progress_bar(samples: f64) -> Option<indicatif::ProgressBar> {
    let wanted = samples.is_finite() && samples >= PROGRESS_FROM_SAMPLES as f64;
    (std::io::stderr().is_terminal() && wanted).then(|| {
        // Finite and at least PROGRESS_FROM_SAMPLES: the cast saturates at u64::MAX at worst.
        let bar = indicatif::ProgressBar::new(samples as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {percent}% of {len} samples {elapsed}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    })
}

/// `--controller FILE`: the controller and its name, refused on a model without actuators.
fn load_controller(
    args: &Args,
    model: &Model,
) -> anyhow::Result<Option<(fluttersim::control::Lti, String)>> {
    let Some(path) = &args.controller else {
        return Ok(None);
    };
    let name = path.display().to_string();
    if model.actuators().is_empty() {
        return Err(anyhow::anyhow!(
            "--controller {name}: the model has no actuator to command (give \
             section.flap.actuator, docs/control.md)"
        ));
    }
    Ok(Some((
        fluttersim::io::controller_file::read_controller(path)?,
        name,
    )))
}

/// `--plot-outputs`: a name the model lacks fails before the run, not after it.
fn check_plot_outputs(args: &Args, model: &Model) -> anyhow::Result<()> {
    let system = model.system();
    let names: Vec<String> = system
        .io()
        .all_outputs(system.units())
        .into_iter()
        .map(|s| s.name)
        .collect();
    plot::time_panels(
        system.io(),
        system.structure().names(),
        &names,
        &plot::parse_plot_outputs(&args.plot_outputs),
        "",
        None,
    )?;
    Ok(())
}

/// `--plot`: the response's history, drawn to `tmp`.
fn draw_plot(
    args: &Args,
    model: &Model,
    report: &job::JobReport,
    tmp: &std::path::Path,
) -> anyhow::Result<()> {
    let units = model.system().units();
    let title = format!(
        "{} at U = {} {} ({}), predicted growth rate {:.4} {}",
        model.name(),
        report.speed,
        units.speed(),
        report.input,
        report.predicted_growth_rate,
        units.rate()
    );
    draw_history(
        args,
        model,
        &title,
        (&report.history_names, &report.history),
        Some(plot::Critical {
            name: &report.critical_mode.name,
            sigma: report.predicted_growth_rate,
        }),
        tmp,
    )
}

/// The time plot of a run's `(names, history)` under `title`, to `tmp`: with the growth
/// envelope of `critical` where there is one (a linear run), without any otherwise.
fn draw_history(
    args: &Args,
    model: &Model,
    title: &str,
    (names, history): (&[String], &[Vec<f64>]),
    critical: Option<plot::Critical>,
    tmp: &std::path::Path,
) -> anyhow::Result<()> {
    let system = model.system();
    let units = system.units();
    let enveloped = critical.is_some();
    let critical = critical.unwrap_or(plot::Critical {
        name: "",
        sigma: 0.0,
    });
    let mut panels = plot::time_panels(
        system.io(),
        system.structure().names(),
        names,
        &plot::parse_plot_outputs(&args.plot_outputs),
        critical.name,
        Some((job::GUST_COLUMN, units.speed())),
    )?;
    if !enveloped {
        for p in &mut panels {
            p.envelopes.clear();
        }
    }
    Ok(plot::time_plot(
        tmp,
        title,
        &format!("t ({})", units.time()),
        &panels,
        history,
        critical,
        match args.plot_scale {
            PlotScaleArg::Linear => plot::AmplitudeScale::Linear,
            PlotScaleArg::Log => plot::AmplitudeScale::Log,
        },
    )?)
}

/// The text report; `written` is whether every output was written.
fn text_report(
    args: &Args,
    model: &Model,
    air: Option<&str>,
    settings: &JobSettings,
    report: &job::JobReport,
    written: bool,
) -> anyhow::Result<String> {
    let mut t = String::new();
    run_lines(&mut t, model, air, settings, report)?;
    growth_lines(&mut t, report)?;
    if let Some(tb) = &report.turbulence {
        t.push_str(&turbulence_lines(tb, settings.speed * report.t_end_s)?);
    }
    if let Some(c) = &report.command {
        t.push_str(&command_lines(c)?);
    }
    limit_lines(&mut t, &report.limits)?;
    stop_lines(&mut t, report)?;
    if written {
        file_lines(&mut t, args, settings, report)?;
    } else {
        writeln!(t, "log        not written: an output failed (below)")?;
    }
    Ok(t)
}

/// What ran: the model, speed, air, input and integrator; the modes, the fit and its check.
fn run_lines(
    t: &mut String,
    model: &Model,
    air: Option<&str>,
    settings: &JobSettings,
    report: &job::JobReport,
) -> std::fmt::Result {
    let system = model.system();
    let speed = settings.speed;
    writeln!(
        t,
        "model      {} ({})",
        model.name(),
        model.path().display()
    )?;
    writeln!(t, "speed      {speed} {}", system.units().speed())?;
    if let Some(a) = air {
        writeln!(t, "air        {a}")?;
    }
    writeln!(
        t,
        "input      {}; {} integrator, dt = {:.6} s, duration {:.6} s",
        report.input, report.integrator, settings.dt_s, settings.duration_s
    )?;
    for m in &report.modes {
        writeln!(
            t,
            "mode       {:<8} lambda = {:+.6} {:+.6}i 1/s  (zeta = {:+.5}, {:.4} rad/s = {:.4} Hz)",
            m.name,
            m.re,
            m.im,
            m.damping,
            m.frequency,
            m.frequency / std::f64::consts::TAU
        )?;
    }
    writeln!(t, "rfa        {}", report.rfa)?;
    writeln!(t, "check      {}", report.trust.summary())
}

/// The critical mode's verdict and its growth rate, predicted and measured (or why not).
fn growth_lines(t: &mut String, report: &job::JobReport) -> std::fmt::Result {
    let c = &report.critical_mode;
    let verdict = if report.stable { "decays" } else { "GROWS" };
    let measured = report.measured_growth_rate.map_or_else(
        || {
            if report.turbulence.is_some() {
                "not measured (a random response has no free decay)".to_string()
            } else if report.measured_by == "none (forced input)" {
                "not measured (the command forces the response to the end)".to_string()
            } else {
                "not measurable (fewer than 4 peaks)".to_string()
            }
        },
        |g| {
            let how = match report.measured_by.as_str() {
                "matrix_pencil" => "the matrix pencil of",
                "log_slope" => "the slope of ln|y| of",
                _ => "the peaks of",
            };
            format!("{g:.6} 1/s ({how} {})", report.measured_on)
        },
    );
    writeln!(t, "critical   {}: the response {verdict}", c.name)?;
    writeln!(
        t,
        "growth     predicted {:.6} 1/s, measured {measured}",
        report.predicted_growth_rate
    )
}

/// Each actuator limit: when it was first reached and for how long, or never.
fn limit_lines(
    t: &mut String,
    limits: &[fluttersim::control::limits::LimitReport],
) -> std::fmt::Result {
    for l in limits {
        let unit = if l.limit == "max_rate" {
            "rad/s"
        } else {
            "rad"
        };
        match l.first_s {
            Some(first) => writeln!(
                t,
                "limit      {} {} = {} {unit}: REACHED at t = {first:.6} s, saturated {:.6} s \
                 ({:.2} % of the run); peak demanded {:.6} {unit}",
                l.actuator,
                l.limit,
                l.value,
                l.saturated_s,
                100.0 * l.fraction,
                l.peak_demanded
            )?,
            None => writeln!(
                t,
                "limit      {} {} = {} {unit}: never reached (peak demanded {:.6} {unit})",
                l.actuator, l.limit, l.value, l.peak_demanded
            )?,
        }
    }
    Ok(())
}

/// Why and when the run stopped.
fn stop_lines(t: &mut String, report: &job::JobReport) -> std::fmt::Result {
    match report.stop_time_s {
        None => writeln!(
            t,
            "stop       {} at t = {:.6} s ({} samples)",
            report.stop_reason, report.t_end_s, report.samples
        )?,
        Some(ts) => writeln!(
            t,
            "stop       {} at t = {ts:.6} s ({} samples)",
            report.stop_reason, report.samples
        )?,
    }
    writeln!(t, "           ({})", report.stop_note)
}

/// The files written: the log (and its decimation), the layout, the plot.
fn file_lines(
    t: &mut String,
    args: &Args,
    settings: &JobSettings,
    report: &job::JobReport,
) -> std::fmt::Result {
    writeln!(
        t,
        "log        {} ({} messages{})",
        report.out.display(),
        report.messages,
        if report.log_every > 1 {
            format!(
                "; every {}th sample: {:.0} Hz",
                report.log_every,
                1.0 / (report.log_every as f64 * settings.dt_s)
            )
        } else {
            String::new()
        }
    )?;
    if let Some(p) = &report.layout {
        writeln!(
            t,
            "layout     {} (Foxglove: Layouts > Import from file)",
            p.display()
        )?;
    }
    if let Some(p) = &args.plot {
        writeln!(t, "plot       {}", p.display())?;
    }
    Ok(())
}

/// The command lines: the signal, and for a step every output's settled value `G(0)·A` beside
/// its value at the end of the run.
fn command_lines(c: &job::CommandReport) -> anyhow::Result<String> {
    let mut t = String::new();
    writeln!(
        t,
        "command    {}: {} ({})",
        c.command,
        c.waveform,
        if c.closed_loop {
            "closed loop: added to the controller's command"
        } else {
            "open loop: the actuator in series, no feedback"
        }
    )?;
    if c.shape == "step" {
        for o in &c.outputs {
            match o.static_gain {
                Some(g) => writeln!(
                    t,
                    "steady     {:<16} G(0)*A = {:+.9e}  at the end {:+.9e}",
                    o.name,
                    g * c.amplitude,
                    o.last
                )?,
                None => writeln!(
                    t,
                    "steady     {:<16} no steady state (unstable or free)  at the end {:+.9e}",
                    o.name, o.last
                )?,
            }
        }
    }
    Ok(t)
}

/// The turbulence lines: the spectrum, the RMS's uncertainty over the `distance` flown and each
/// output's RMS against Ā·σ.
fn turbulence_lines(tb: &job::TurbulenceStats, distance: f64) -> anyhow::Result<String> {
    let mut t = String::new();
    writeln!(
        t,
        "turbulence {} sigma = {}, L = {}, seed {} ({}-state filter); gust RMS {:.6}",
        tb.spectrum, tb.sigma, tb.scale_length, tb.seed, tb.filter_states, tb.gust_rms
    )?;
    writeln!(
        t,
        "statistics the run holds {:.1} scale lengths of gust: an RMS is uncertain by about \
         {:.0} % (sqrt(L/(2UT)); longer runs converge)",
        distance / tb.scale_length,
        100.0 * tb.rms_relative_uncertainty
    )?;
    for o in &tb.outputs {
        writeln!(
            t,
            "rms        {:<16} {:.6e} {}  (Abar*sigma {:.6e}, ratio {:.4})",
            o.name,
            o.rms,
            o.unit,
            o.predicted,
            o.rms / o.predicted
        )?;
    }
    Ok(t)
}
