//! `gust`: gust loads at one airspeed. By default the response to continuous turbulence in the
//! frequency domain: Ā (RMS per unit RMS gust velocity) and N0 (zero-crossing rate) of every
//! output, von Kármán or Dryden spectrum. With `--tuned`, the CS-25.341(a) family of 1-cos
//! gusts: the peak of every output for each gradient length, the envelope and the critical H.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{anyhow, Context};
use clap::{Parser, ValueEnum};

use fluttersim::job::{self, InputKind, JobSettings};
use fluttersim::plot::{self, CurvePanel};
use fluttersim::sim::{Gust, Integrator};
use fluttersim::tuned::{tuned_family, TunedReport, TunedSettings};
use fluttersim::turbulence::{
    analyse, analyse_closed_loop, ClosedLoop, Spectrum, TurbulenceReport, DEFAULT_SCALE_LENGTH_M,
};
use fluttersim::{log, Model};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Kind {
    /// von Kármán (CS-25.341(b))
    VonKarman,
    /// Dryden (rational, also solved exactly by a Lyapunov equation)
    Dryden,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum IntegratorArg {
    /// Matrix exponential, exact for the 1-cos gust.
    Exact,
    /// ode_solvers' Dormand-Prince 5(4), rtol = atol = 1e-10.
    Dopri5,
}

/// Gust loads of a model at one airspeed: continuous turbulence (default) or the tuned 1-cos
/// gust family (--tuned). See docs/gust.md.
#[derive(Debug, Parser)]
#[command(version, allow_negative_numbers = true)]
struct Args {
    /// Model file (JSON, see docs/model-files.md).
    #[arg(long, default_value = fluttersim::DEFAULT_MODEL)]
    model: PathBuf,
    /// Airspeed (TAS, model units).
    #[arg(long)]
    speed: f64,
    /// Turbulence: the gust-velocity spectrum.
    #[arg(long, value_enum)]
    spectrum: Option<Kind>,
    /// Turbulence: RMS gust velocity σ (model units; Ā is per unit of it) [default: 1].
    #[arg(long)]
    sigma: Option<f64>,
    /// Turbulence: scale length L (model length units) [default: 762 m = 2500 ft].
    #[arg(long)]
    scale_length: Option<f64>,
    /// The CS-25.341(a) tuned discrete gust family instead of turbulence.
    #[arg(long)]
    tuned: bool,
    /// Tuned: reference gust velocity U_ref (EAS, model speed units) [default: from --altitude].
    #[arg(long)]
    u_ref: Option<f64>,
    /// Altitude (model length units, 0 to 20 km): the ISA density instead of the model's, and
    /// for --tuned CS-25's U_ref at that altitude [default: the model's density; U_ref at 0].
    #[arg(long)]
    altitude: Option<f64>,
    /// Air density (model units) instead of the model's.
    #[arg(long)]
    density: Option<f64>,
    /// Tuned: flight profile alleviation factor F_g, 0 < F_g <= 1 [default: 1, conservative].
    #[arg(long)]
    fg: Option<f64>,
    /// Tuned: gradient lengths H as FROM:TO:COUNT (model length units) [default: CS-25's 9 m
    /// to 107 m on 41 points].
    #[arg(long)]
    gradients: Option<String>,
    /// Tuned: integrator.
    #[arg(long, value_enum)]
    integrator: Option<IntegratorArg>,
    /// Tuned: write the simulate log (MCAP) of every gust of the family into this directory.
    #[arg(long)]
    log_dir: Option<PathBuf>,
    /// Write the table to this CSV file (turbulence: output, unit, Ā exact, Ā state space, N0;
    /// tuned: H, U_ds, the peak of every output).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Draw the PSD of every output (turbulence) or the peak of every output against H (tuned)
    /// (SVG).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Turbulence: a controller (JSON, .npz or .mat; docs/control.md) closing a loop around the
    /// model's actuators: Ā and N0 of the closed loop (the actuator positions too).
    #[arg(long)]
    controller: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// `name (unit)`, or `name` for a unitless output (a modal coordinate).
fn label(name: &str, unit: &str) -> String {
    if unit.is_empty() {
        name.to_string()
    } else {
        format!("{name} ({unit})")
    }
}

fn main() -> ExitCode {
    fluttersim::cli::exit(run(Args::parse()))
}

fn run(args: Args) -> anyhow::Result<()> {
    let model = fluttersim::cli::load_model(&args.model)?;
    let (model, air) = fluttersim::cli::with_air(&model, args.density, args.altitude)?;
    // Options of the other analysis are errors, not silently ignored.
    let turbulence_only = [
        (args.spectrum.is_some(), "--spectrum"),
        (args.sigma.is_some(), "--sigma"),
        (args.scale_length.is_some(), "--scale-length"),
        (args.controller.is_some(), "--controller"),
    ];
    let tuned_only = [
        (args.u_ref.is_some(), "--u-ref"),
        (args.fg.is_some(), "--fg"),
        (args.gradients.is_some(), "--gradients"),
        (args.integrator.is_some(), "--integrator"),
        (args.log_dir.is_some(), "--log-dir"),
    ];
    let (wrong, analysis) = if args.tuned {
        (
            &turbulence_only[..],
            "continuous turbulence (without --tuned)",
        )
    } else {
        (&tuned_only[..], "--tuned")
    };
    if let Some((_, option)) = wrong.iter().find(|(given, _)| *given) {
        return Err(anyhow!("{option} applies to {analysis} only"));
    }
    let air = air.map(|a| format!("air        {a}\n")).unwrap_or_default();
    if args.tuned {
        run_tuned(&args, &model, &air)
    } else {
        run_turbulence(&args, &model, &air)
    }
}

/// Writes the CSV beside the staged files and commits them all ([`fluttersim::cli::Outputs`]:
/// a failing one leaves none behind), then prints; a failure is reported after the results.
fn write_outputs(
    args: &Args,
    mut outputs: fluttersim::cli::Outputs,
    staged: anyhow::Result<()>,
    csv: String,
    text: String,
    json: String,
) -> anyhow::Result<()> {
    let written = staged.and_then(|()| {
        if let Some(path) = &args.csv {
            let tmp = outputs.stage(path)?;
            log::write_atomically(&tmp, csv.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
        }
        Ok(outputs.commit().map(|_| ())?)
    });
    fluttersim::cli::emit(&if args.json { json } else { text })?;
    written
}

fn run_turbulence(args: &Args, model: &Model, air: &str) -> anyhow::Result<()> {
    let report = turbulence_report(args, model)?;
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    let mut outputs = fluttersim::cli::Outputs::new();
    let staged = match &args.plot {
        Some(path) => outputs
            .stage(path)
            .map_err(anyhow::Error::from)
            .and_then(|tmp| {
                psd_plot(&tmp, model, &report)
                    .with_context(|| format!("drawing {}", path.display()))
            }),
        None => Ok(()),
    };
    let csv = turbulence_csv(&report)?;
    let t = turbulence_text(args, model, air, &report, staged.is_ok())?;
    let json = serde_json::to_string_pretty(&report)? + "\n";
    write_outputs(args, outputs, staged, csv, t, json)
}

/// The turbulence response of `--spectrum` (`--sigma`, `--scale-length`) at `--speed`, open
/// loop or closed by `--controller`.
fn turbulence_report(args: &Args, model: &Model) -> anyhow::Result<TurbulenceReport> {
    let sigma = args.sigma.unwrap_or(1.0);
    let scale_length = args.scale_length.unwrap_or(DEFAULT_SCALE_LENGTH_M);
    let spectrum = match args.spectrum.unwrap_or(Kind::VonKarman) {
        Kind::VonKarman => Spectrum::VonKarman {
            sigma,
            scale_length,
        },
        Kind::Dryden => Spectrum::Dryden {
            sigma,
            scale_length,
        },
    };
    match &args.controller {
        None => analyse(&model.case()?, args.speed, spectrum),
        Some(path) => {
            let controller = fluttersim::io::controller_file::read_controller(path)?;
            let actuators = model.actuators();
            if actuators.is_empty() {
                return Err(anyhow!(
                    "--controller {}: the model has no actuator to command (give \
                     section.flap.actuator, docs/control.md)",
                    path.display()
                ));
            }
            let name = path.display().to_string();
            let closed = ClosedLoop {
                actuators: &actuators,
                controller: &controller,
                source_name: &name,
            };
            analyse_closed_loop(&model.case()?, args.speed, spectrum, closed)
        }
    }
    .context("turbulence response")
}

/// `--csv`: a row per output, its Abar exact and by the state space, and N0.
fn turbulence_csv(report: &TurbulenceReport) -> anyhow::Result<String> {
    let mut csv = String::from("output,unit,abar,abar_statespace,n0_hz\n");
    for (e, ss) in report.outputs.iter().zip(&report.statespace) {
        writeln!(csv, "{},{},{},{},{}", e.name, e.unit, e.abar, ss.abar, e.n0)?;
    }
    Ok(csv)
}

/// The report's `rfa` and `check` lines: the fits' largest errors (motion, gust) and the
/// verification's summary.
fn fit_lines(t: &mut String, motion: f64, gust: f64, check: &str) -> std::fmt::Result {
    writeln!(
        t,
        "rfa        largest fit error {:.2} % (motion), {:.2} % (gust)\ncheck      {check}\n",
        100.0 * motion,
        100.0 * gust,
    )
}

/// The text report; `plotted`: the plot was drawn.
fn turbulence_text(
    args: &Args,
    model: &Model,
    air: &str,
    report: &TurbulenceReport,
    plotted: bool,
) -> anyhow::Result<String> {
    let mut t = String::new();
    writeln!(
        t,
        "model      {} ({})",
        model.name(),
        model.path().display()
    )?;
    t.push_str(air);
    if let Some(c) = &report.controller {
        writeln!(
            t,
            "controller {c}: closed loop (exact: the exact aerodynamics' plant closed in the \
             frequency domain; RFA: the closed loop's state space)"
        )?;
    }
    writeln!(
        t,
        "turbulence {} at U = {}, sigma = {}, L = {}; integrals to {:.1} rad/s",
        report.spectrum, report.speed, report.sigma, report.scale_length, report.cutoff
    )?;
    let q = &report.statespace_quadrature;
    writeln!(
        t,
        "quadrature adaptive to {:.0e}: {}state space {:.1e} reached ({} panels)",
        q.rtol,
        report
            .exact_quadrature
            .map(|e| format!("exact {:.1e} ({} panels), ", e.achieved, e.panels))
            .unwrap_or_default(),
        q.achieved,
        q.panels
    )?;
    fit_lines(
        &mut t,
        report.rfa_max_rel_error,
        report.gust_fit_max_rel_error,
        &report.trust.summary(),
    )?;
    writeln!(
        t,
        "{:<24} {:>14} {:>14} {:>10}",
        "output", "Abar exact", "Abar RFA", "N0 (Hz)"
    )?;
    for (e, ss) in report.outputs.iter().zip(&report.statespace) {
        writeln!(
            t,
            "{:<24} {:>14.6e} {:>14.6e} {:>10.4}",
            label(&e.name, &e.unit),
            e.abar,
            ss.abar,
            e.n0
        )?;
    }
    if let (Some(p), true) = (&args.plot, plotted) {
        writeln!(t, "\nplot       {}", p.display())?;
    }
    Ok(t)
}

/// The PSD of every output, log–log, one panel per output.
fn psd_plot(path: &Path, model: &Model, r: &TurbulenceReport) -> anyhow::Result<()> {
    let units = model.system().units();
    let panels: Vec<CurvePanel> = r
        .psd
        .iter()
        .zip(&r.outputs)
        .map(|((name, pts), o)| CurvePanel {
            y_label: format!("PSD of {name} (({})²·s/rad)", o.unit),
            curves: vec![(format!("{name}, exact FRF"), pts.clone())],
            markers: Vec::new(),
        })
        .collect();
    let title = format!(
        "{}: {} turbulence at U = {} {}, sigma = {}, L = {}",
        model.name(),
        r.spectrum,
        r.speed,
        units.speed(),
        r.sigma,
        r.scale_length
    );
    plot::curves_plot(
        path,
        &title,
        &format!("omega ({})", units.frequency()),
        &panels,
        true,
        true,
    )?;
    Ok(())
}

/// `FROM:TO:COUNT` → COUNT evenly spaced values.
fn parse_gradients(text: &str) -> anyhow::Result<Vec<f64>> {
    let bad = || {
        anyhow!(
            "--gradients {text}: expected FROM:TO:COUNT with 0 < FROM < TO and COUNT >= 2 \
             (e.g. 9:107:41)"
        )
    };
    let parts: Vec<&str> = text.split(':').collect();
    let [a, b, n] = parts[..] else {
        return Err(bad());
    };
    let (a, b, n): (f64, f64, usize) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if !(a.is_finite() && b.is_finite() && a > 0.0 && b > a && n >= 2) {
        return Err(bad());
    }
    Ok((0..n)
        .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
        .collect())
}

fn run_tuned(args: &Args, model: &Model, air: &str) -> anyhow::Result<()> {
    let settings = tuned_settings(args, model)?;
    let report = tuned_family(&model.case()?, &settings).context("tuned gust family")?;
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    let mut outputs = fluttersim::cli::Outputs::new();
    let staged = (|| -> anyhow::Result<()> {
        if let Some(dir) = &args.log_dir {
            log_family(dir, model, &settings, &report, &mut outputs)?;
        }
        if let Some(path) = &args.plot {
            let tmp = outputs.stage(path)?;
            tuned_plot(&tmp, model, &report)
                .with_context(|| format!("drawing {}", path.display()))?;
        }
        Ok(())
    })();
    let csv = tuned_csv(&report)?;
    let t = tuned_text(args, model, air, (&settings, &report), staged.is_ok())?;
    let json = serde_json::to_string_pretty(&report)? + "\n";
    write_outputs(args, outputs, staged, csv, t, json)
}

/// The CS-25.341(a) family's settings from the options.
fn tuned_settings(args: &Args, model: &Model) -> anyhow::Result<TunedSettings> {
    let system = model.system();
    let mut settings = TunedSettings::cs25(
        system.units(),
        system.density(),
        args.speed,
        args.u_ref,
        args.altitude,
        args.fg.unwrap_or(1.0),
    )
    .context("tuned gust settings")?;
    if let Some(g) = &args.gradients {
        settings.gradients = parse_gradients(g)?;
    }
    settings.integrator = match args.integrator {
        Some(IntegratorArg::Dopri5) => Integrator::Dopri5,
        _ => Integrator::Exact,
    };
    Ok(settings)
}

/// `--csv`: a row per gust gradient H, its design velocity and every output's peak.
fn tuned_csv(report: &TunedReport) -> anyhow::Result<String> {
    let names: Vec<&str> = report.outputs.iter().map(|(n, _)| n.as_str()).collect();
    let mut csv = format!("H,u_ds,{}\n", names.join(","));
    for c in &report.cases {
        write!(csv, "{},{}", c.h, c.u_ds)?;
        for n in &names {
            write!(csv, ",{}", c.peaks[*n])?;
        }
        csv.push('\n');
    }
    Ok(csv)
}

/// The text report; `staged`: the plot and logs were written.
fn tuned_text(
    args: &Args,
    model: &Model,
    air: &str,
    (settings, report): (&TunedSettings, &TunedReport),
    staged: bool,
) -> anyhow::Result<String> {
    let units = model.system().units();
    let mut t = String::new();
    writeln!(
        t,
        "model      {} ({})",
        model.name(),
        model.path().display()
    )?;
    t.push_str(air);
    writeln!(
        t,
        "tuned gust CS-25.341(a) at U = {} {}: U_ref = {} {} EAS, F_g = {}, TAS/EAS = {:.4}, \
         H from {} to {} {} ({} gusts)",
        report.speed,
        units.speed(),
        report.u_ref,
        units.speed(),
        report.fg,
        report.tas_per_eas,
        settings.gradients[0],
        settings.gradients[settings.gradients.len() - 1],
        units.length(),
        report.cases.len()
    )?;
    fit_lines(
        &mut t,
        report.rfa_max_rel_error,
        report.gust_fit_max_rel_error,
        &report.trust.summary(),
    )?;
    writeln!(
        t,
        "{:<24} {:>14} {:>12} {:>12}",
        "output (critical gust)",
        "peak",
        format!("H ({})", units.length()),
        format!("U_ds ({})", units.speed())
    )?;
    for (name, unit) in &report.outputs {
        let c = &report.critical[name];
        writeln!(
            t,
            "{:<24} {:>14.6e} {:>12.4} {:>12.4}",
            label(name, unit),
            c.peak,
            c.h,
            c.u_ds
        )?;
    }
    if let (Some(p), true) = (&args.plot, staged) {
        writeln!(t, "\nplot       {}", p.display())?;
    }
    if let (Some(d), true) = (&args.log_dir, staged) {
        writeln!(
            t,
            "logs       {} ({} runs)",
            d.display(),
            report.cases.len()
        )?;
    }
    Ok(t)
}

/// The peak of every output against H, one panel per output, the critical gust marked.
fn tuned_plot(path: &Path, model: &Model, r: &TunedReport) -> anyhow::Result<()> {
    let units = model.system().units();
    let panels: Vec<CurvePanel> = r
        .outputs
        .iter()
        .map(|(name, unit)| {
            let c = &r.critical[name];
            CurvePanel {
                y_label: format!("peak {}", label(name, unit)),
                curves: vec![(
                    name.clone(),
                    r.cases.iter().map(|k| (k.h, k.peaks[name])).collect(),
                )],
                markers: vec![(c.h, c.peak, format!("critical H = {:.4}", c.h))],
            }
        })
        .collect();
    let title = format!(
        "{}: tuned 1-cos gusts at U = {} {}, U_ref = {} EAS, F_g = {}",
        model.name(),
        r.speed,
        units.speed(),
        r.u_ref,
        r.fg
    );
    plot::curves_plot(
        path,
        &title,
        &format!("gradient length H ({})", units.length()),
        &panels,
        false,
        false,
    )?;
    Ok(())
}

/// One `simulate` log per gust of the family: `DIR/<model>_<speed>_tuned-H<H>.mcap`.
fn log_family(
    dir: &Path,
    model: &Model,
    settings: &TunedSettings,
    report: &TunedReport,
    outputs: &mut fluttersim::cli::Outputs,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for c in &report.cases {
        let (duration_s, dt_s) = (c.duration_s, c.dt_s);
        let name = format!("{:.3}", c.h).replace('.', "p");
        let log = dir.join(format!(
            "{}_{}_tuned-H{name}.mcap",
            model.name(),
            format!("{}", settings.speed).replace('.', "p")
        ));
        let s = JobSettings {
            speed: settings.speed,
            input: InputKind::Gust(Gust::OneMinusCosine {
                gradient_m: c.h,
                velocity_m_s: c.u_ds,
                speed: settings.speed,
            }),
            impulse: 1.0,
            duration_s,
            dt_s,
            log_every: None,
            integrator: settings.integrator,
            max_amplitude: f64::MAX,
            out: outputs.stage(&log)?,
        };
        let report =
            job::run(model, &s, None).with_context(|| format!("logging the gust H = {}", c.h))?;
        fluttersim::cli::stage_layout(
            outputs,
            &log,
            fluttersim::log::layout::Template::of(model.system().visual()),
            &report.topics,
            &[],
        )?;
    }
    Ok(())
}
