//! `flutter`: flutter and divergence speeds of a model by the determinant or p-k method.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{anyhow, Context};
use clap::{Parser, ValueEnum};
use serde_json::json;

use fluttersim::stability::determinant::{determinant_flutter, DeterminantSettings};
use fluttersim::stability::divergence::divergence_speeds;
use fluttersim::stability::pk::pk_sweep;
use fluttersim::stability::{DivergencePoint, FlutterPoint};
use fluttersim::{Model, SpeedRange};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Method {
    /// Classical flutter determinant (harmonic motion, every crossing in the k range).
    Determinant,
    /// p-k method with frequency matching over the speed sweep.
    Pk,
}

impl Method {
    fn name(self) -> &'static str {
        match self {
            Method::Determinant => "determinant",
            Method::Pk => "pk",
        }
    }
}

/// Flutter and divergence speeds of an aeroelastic model.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Model file (JSON, see README "Model file format").
    #[arg(long, default_value = fluttersim::DEFAULT_MODEL)]
    model: PathBuf,
    /// Analysis method.
    #[arg(long, value_enum, default_value_t = Method::Pk)]
    method: Method,
    /// Speed sweep START:STOP:STEP in model units (default: the model's `speeds`).
    #[arg(long)]
    speeds: Option<String>,
    /// Reduced-frequency range KMIN:KMAX searched by the determinant (default 0.002:10).
    #[arg(long)]
    k_range: Option<String>,
    /// Print one JSON object on stdout instead of tables.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn parse_k_range(text: &str) -> anyhow::Result<DeterminantSettings> {
    let bad =
        || anyhow!("--k-range {text:?}: expected KMIN:KMAX, two numbers with 0 < KMIN < KMAX");
    let (a, b) = text.split_once(':').ok_or_else(bad)?;
    let k_min: f64 = a.trim().parse().map_err(|_| bad())?;
    let k_max: f64 = b.trim().parse().map_err(|_| bad())?;
    Ok(DeterminantSettings {
        k_min,
        k_max,
        ..DeterminantSettings::default()
    })
}

fn run(args: Args) -> anyhow::Result<()> {
    let model = Model::from_path(&args.model)?;
    let sweep = match &args.speeds {
        Some(text) => SpeedRange::parse(text).map_err(|(field, value, expected)| {
            anyhow!("--speeds: {field} = {value}: expected {expected}")
        })?,
        None => model.sweep(),
    };
    let divergence = divergence_speeds(&model).context("static divergence")?;
    let (flutter, table) = match args.method {
        Method::Determinant => {
            let settings = match &args.k_range {
                Some(t) => parse_k_range(t)?,
                None => DeterminantSettings::default(),
            };
            let all = determinant_flutter(&model, &settings).context("flutter determinant")?;
            let inside: Vec<FlutterPoint> = all
                .into_iter()
                .filter(|p| p.speed >= sweep.start && p.speed <= sweep.stop)
                .collect();
            (inside, None)
        }
        Method::Pk => {
            let result = pk_sweep(&model, &sweep.speeds()).context("p-k sweep")?;
            (result.flutter.clone(), Some(result))
        }
    };
    if args.json {
        let mut out = json!({
            "model": model.name,
            "method": args.method.name(),
            "speed_range": {"start": sweep.start, "stop": sweep.stop, "step": sweep.step},
            "flutter": flutter,
            "divergence": divergence,
        });
        if let Some(t) = &table {
            out["sweep"] = t
                .speeds
                .iter()
                .zip(&t.roots)
                .map(|(u, row)| {
                    json!({"speed": u, "modes": row.iter().zip(&t.mode_names).map(|(r, n)| json!({
                        "name": n, "frequency": r.frequency(), "damping": r.damping(),
                        "reduced_frequency": r.k, "re": r.p.re, "im": r.p.im,
                    })).collect::<Vec<_>>()})
                })
                .collect();
        }
        return emit(&(serde_json::to_string_pretty(&out)? + "\n"));
    }
    let mut text = String::new();
    writeln!(text, "model   {} ({})", model.name, model.path.display())?;
    writeln!(text, "method  {}", args.method.name())?;
    if let Some(t) = &table {
        write!(text, "\n{:>10}", "speed")?;
        for n in &t.mode_names {
            write!(text, "  {:>12} {:>10}", format!("{n} f rad/s"), "zeta")?;
        }
        writeln!(text)?;
        for (u, row) in t.speeds.iter().zip(&t.roots) {
            write!(text, "{u:>10.4}")?;
            for r in row {
                write!(text, "  {:>12.5} {:>10.5}", r.frequency(), r.damping())?;
            }
            writeln!(text)?;
        }
    }
    print_points(&mut text, &flutter, &divergence, &sweep)?;
    emit(&text)
}

fn print_points(
    text: &mut String,
    flutter: &[FlutterPoint],
    divergence: &[DivergencePoint],
    sweep: &SpeedRange,
) -> std::fmt::Result {
    writeln!(
        text,
        "\nflutter (damping crosses zero) in {}..{}:",
        sweep.start, sweep.stop
    )?;
    if flutter.is_empty() {
        writeln!(text, "  none")?;
    }
    for p in flutter {
        let dir = match p.onset {
            Some(true) => "  becomes unstable",
            Some(false) => "  becomes stable again",
            None => "",
        };
        writeln!(
            text,
            "  U = {:.8}  omega = {:.8} rad/s  k = {:.6}  mode {}{}",
            p.speed, p.frequency, p.reduced_frequency, p.mode, dir
        )?;
    }
    writeln!(text, "divergence (static, all speeds):")?;
    if divergence.is_empty() {
        writeln!(text, "  none")?;
    }
    for d in divergence {
        writeln!(text, "  U = {:.8}", d.speed)?;
    }
    Ok(())
}

/// Writes to stdout; a closed pipe (`flutter | head`) is not an error.
fn emit(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
    }
}
