//! `lco`: limit-cycle amplitude and frequency against airspeed (a bifurcation diagram) of a
//! model with a `nonlinear` block, by time integration up and down the speed range and by
//! harmonic balance ([`fluttersim::job::nonlinear::sweep`]).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{anyhow, Context};
use clap::{Parser, ValueEnum};

use fluttersim::io::model_file::SpeedRange;
use fluttersim::job::nonlinear::{self as nl, SweepSettings};
use fluttersim::job::{self, InputKind};
use fluttersim::nonlinear::{Method, ADAPTIVE_RTOL};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Sweep {
    Up,
    Down,
    Both,
}

/// Limit cycles against airspeed: time integration continued from speed to speed, and
/// harmonic balance.
#[derive(Debug, Parser)]
#[command(version, allow_negative_numbers = true)]
struct Args {
    /// Model file with a `nonlinear` block (docs/model-files.md).
    #[arg(long)]
    model: PathBuf,
    /// Speeds START:STOP:STEP (model units) [default: the model's sweep].
    #[arg(long)]
    speeds: Option<String>,
    /// Simulated time per speed (s) [default: 10 times simulate's linear default].
    #[arg(long)]
    duration: Option<f64>,
    /// Output step (s) [default: as simulate].
    #[arg(long)]
    dt: Option<f64>,
    /// Initial displacement NAME=VALUE of the first speed (and of any speed after one that
    /// decayed), repeatable [default: the first nonlinear coordinate released].
    #[arg(long = "initial", value_name = "NAME=VALUE")]
    initial: Vec<String>,
    /// Which sweeps to integrate.
    #[arg(long, value_enum, default_value_t = Sweep::Both)]
    sweep: Sweep,
    /// Leave out harmonic balance.
    #[arg(long)]
    no_harmonic_balance: bool,
    /// Integrate smooth and piecewise-linear laws alike by Dormand–Prince (rtol 1e-10).
    #[arg(long)]
    dopri5: bool,
    /// A controller (JSON, .npz or .mat; docs/control.md) closing a loop around the model's
    /// actuators: the runs, harmonic balance and the linear flutter speed are the closed
    /// loop's (actuators with rate or position limits are refused).
    #[arg(long)]
    controller: Option<PathBuf>,
    /// Write the points as CSV.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Draw amplitude against speed (SVG) with the linear flutter speed marked.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Write the points to MCAP (`/lco/points`, one message per point).
    #[arg(long)]
    mcap: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    fluttersim::cli::exit(run(Args::parse()))
}

fn run(args: Args) -> anyhow::Result<()> {
    let model = fluttersim::cli::load_model(&args.model)?;
    if model.nonlinearities().is_empty() {
        return Err(anyhow!(
            "{}: the model has no `nonlinear` block (docs/model-files.md): its response past \
             flutter grows without bound, there is no limit cycle to follow",
            args.model.display()
        ));
    }
    let range = match &args.speeds {
        Some(t) => SpeedRange::parse(t).map_err(|(f, v, e)| anyhow!("--{f} {v}: expected {e}"))?,
        None => model.sweep(),
    };
    let speeds = range.speeds();
    let initial = fluttersim::cli::parse_initial(&args.initial)?;
    let controller = load_controller(args.controller.as_deref(), &model)?;
    let fitted = job::fit_for(&model, &InputKind::impulse_plunge()).context("the linear model")?;
    let (duration_s, dt_s) = match (args.duration, args.dt) {
        (Some(d), Some(t)) => (d, t),
        (d, t) => {
            // The slowest speed's modes set the defaults.
            let modes = job::modes_at(model.system(), &fitted.fit.realization, speeds[0])?;
            let (dd, dt) = job::default_timing(&modes);
            (d.unwrap_or(10.0 * dd), t.unwrap_or(dt))
        }
    };
    let settings = SweepSettings {
        speeds,
        duration_s,
        dt_s,
        initial,
        method: if args.dopri5 {
            Method::Adaptive {
                rtol: ADAPTIVE_RTOL,
            }
        } else {
            Method::Auto
        },
        lco: Default::default(),
        up: args.sweep != Sweep::Down,
        down: args.sweep != Sweep::Up,
        harmonic_balance: !args.no_harmonic_balance,
        controller,
    };
    let report = nl::sweep(&model, &fitted, &settings, &mut |done, total| {
        if !args.json {
            eprint!("\r{done}/{total} speeds");
            if done == total {
                eprintln!();
            }
        }
    })?;
    write_files(&args, &model, &report)?;
    if args.json {
        fluttersim::cli::emit(&(serde_json::to_string_pretty(&report)? + "\n"))?;
    } else {
        fluttersim::cli::emit(&nl::sweep_text(&report))?;
    }
    Ok(())
}

/// The `--controller` file and its name, refused on a model without actuators.
fn load_controller(
    path: Option<&std::path::Path>,
    model: &fluttersim::Model,
) -> anyhow::Result<Option<(fluttersim::control::Lti, String)>> {
    let Some(path) = path else { return Ok(None) };
    let name = path.display().to_string();
    if model.actuators().is_empty() {
        return Err(anyhow!(
            "--controller {name}: the model has no actuator to command (give \
             section.flap.actuator, docs/control.md)"
        ));
    }
    let k = fluttersim::io::controller_file::read_controller(path)?;
    Ok(Some((k, name)))
}

/// `--csv`, `--plot` and `--mcap` (with its Foxglove layout), each staged and committed
/// together.
fn write_files(
    args: &Args,
    model: &fluttersim::Model,
    report: &nl::SweepReport,
) -> anyhow::Result<()> {
    let mut outputs = fluttersim::cli::Outputs::new();
    if let Some(p) = &args.csv {
        let tmp = outputs.stage(p)?;
        std::fs::write(&tmp, nl::sweep_csv(report))
            .with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(p) = &args.plot {
        let tmp = outputs.stage(p)?;
        nl::sweep_plot(report, &tmp).with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(p) = &args.mcap {
        let tmp = outputs.stage(p)?;
        let summary = nl::write_sweep_log(model, report, &tmp)?;
        fluttersim::cli::stage_layout(
            &mut outputs,
            p,
            fluttersim::log::layout::LCO,
            &summary.topics,
            &[],
        )?;
    }
    outputs.commit()?;
    Ok(())
}
