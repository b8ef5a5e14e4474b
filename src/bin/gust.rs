//! `gust`: the response to continuous turbulence in the frequency domain: Ā (RMS per unit RMS
//! gust velocity) and N0 (zero-crossing rate) of every output, von Kármán or Dryden spectrum.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, ValueEnum};

use fluttersim::turbulence::{analyse, Spectrum, DEFAULT_SCALE_LENGTH_M};
use fluttersim::{log, Model};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Kind {
    /// von Kármán (CS-25.341(b))
    VonKarman,
    /// Dryden (rational, also solved exactly by a Lyapunov equation)
    Dryden,
}

/// Continuous-turbulence response of a model at one airspeed (docs/gust.md).
#[derive(Debug, Parser)]
#[command(version, allow_negative_numbers = true)]
struct Args {
    /// Model file (JSON, see docs/model-files.md).
    #[arg(long, default_value = fluttersim::DEFAULT_MODEL)]
    model: PathBuf,
    /// Airspeed (model units).
    #[arg(long, allow_negative_numbers = true)]
    speed: f64,
    /// Gust-velocity spectrum.
    #[arg(long, value_enum, default_value_t = Kind::VonKarman)]
    spectrum: Kind,
    /// RMS gust velocity σ (model units; Ā is per unit of it).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    sigma: f64,
    /// Scale length L (model length units) [default: 762 m = 2500 ft].
    #[arg(long, default_value_t = DEFAULT_SCALE_LENGTH_M, allow_negative_numbers = true)]
    scale_length: f64,
    /// Write the table (output, unit, Ā exact, Ā state space, N0) to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    fluttersim::cli::exit(run(Args::parse()))
}

fn run(args: Args) -> anyhow::Result<()> {
    let model = Model::from_path(&args.model)?;
    let spectrum = match args.spectrum {
        Kind::VonKarman => Spectrum::VonKarman {
            sigma: args.sigma,
            scale_length: args.scale_length,
        },
        Kind::Dryden => Spectrum::Dryden {
            sigma: args.sigma,
            scale_length: args.scale_length,
        },
    };
    let report = analyse(&model, args.speed, spectrum).context("turbulence response")?;
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(path) = &args.csv {
        let mut s = String::from("output,unit,abar,abar_statespace,n0_hz\n");
        for (e, ss) in report.outputs.iter().zip(&report.statespace) {
            writeln!(s, "{},{},{},{},{}", e.name, e.unit, e.abar, ss.abar, e.n0)?;
        }
        log::write_atomically(path, s.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if args.json {
        return Ok(fluttersim::cli::emit(
            &(serde_json::to_string_pretty(&report)? + "\n"),
        )?);
    }
    let mut t = String::new();
    writeln!(
        t,
        "model      {} ({})",
        model.name(),
        model.path().display()
    )?;
    writeln!(
        t,
        "turbulence {} at U = {}, sigma = {}, L = {}; integrals to {:.1} rad/s",
        report.spectrum, report.speed, report.sigma, report.scale_length, report.cutoff
    )?;
    writeln!(
        t,
        "rfa        largest fit error {:.2} % (motion), {:.2} % (gust)\n",
        100.0 * report.rfa_max_rel_error,
        100.0 * report.gust_fit_max_rel_error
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
            format!("{} ({})", e.name, e.unit),
            e.abar,
            ss.abar,
            e.n0
        )?;
    }
    fluttersim::cli::emit(&t)?;
    Ok(())
}
