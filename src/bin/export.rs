//! `export`: a model's matrices for other tools: the state space at one speed (JSON, NumPy
//! `.npz`, MATLAB `.mat`), or the model itself as a `modal` model file with a Q(k) table.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{anyhow, Context};
use clap::{Parser, ValueEnum};

use fluttersim::io::export::{self, ExportFormat};
use fluttersim::io::model_export::model_as_modal;
use fluttersim::log;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Format {
    /// The state space at --speed as JSON (A, B, C, D, names, RFA, M, C, K, Q table).
    Json,
    /// The same as a NumPy .npz archive (numpy.load).
    Npz,
    /// The same as a MATLAB level-5 .mat file (scipy.io.loadmat, MATLAB load).
    Mat,
    /// The same as a Nastran OUTPUT4 file (ASCII): A, B, C, D, MHH, BHH, KHH, one QHH record per
    /// k of --k, KLIST, EIGRE, EIGIM (pyNastran's read_op4)
    Op4,
    /// The same as a binary OP4 file (Fortran unformatted records, little-endian, double)
    Op4Binary,
    /// The model as a `modal` model file: M, C, K and Q(k) tabulated at --k (in mass-normalised
    /// wind-off modes with --modal-coordinates), with its control surfaces and actuators
    /// (`modal.controls`) and its `rfa` block.
    Model,
}

/// Export a model's state space at one airspeed, or the model as a modal table.
#[derive(Debug, Parser)]
#[command(version, allow_negative_numbers = true)]
struct Args {
    /// Model file (JSON, see docs/model-files.md).
    #[arg(long, default_value = fluttersim::DEFAULT_MODEL)]
    model: PathBuf,
    /// Airspeed of the state space (model units); not used by --format model.
    #[arg(long)]
    speed: Option<f64>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Json)]
    format: Format,
    /// Output file.
    #[arg(long)]
    out: PathBuf,
    /// Reduced frequencies of the Q(k) table (--format model, and the Q table of the other
    /// formats), comma-separated [default: Nastran-like 0.001, 0.01 … 10].
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    k: Option<Vec<f64>>,
    /// Write --format model in the mass-normalised wind-off modes (M = I, K = diag(ω²)), as
    /// Nastran's MHH, KHH, QHH come.
    #[arg(long)]
    modal_coordinates: bool,
}

fn main() -> ExitCode {
    fluttersim::cli::exit(run(Args::parse()))
}

/// Nastran-like reduced frequencies: dense where flutter is, a few up to 10.
const DEFAULT_K: [f64; 18] = [
    0.001, 0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0, 1.5, 2.0, 3.0, 5.0, 7.0, 10.0,
];

fn run(args: Args) -> anyhow::Result<()> {
    let model = fluttersim::cli::load_model(&args.model)?;
    let k = args.k.clone().unwrap_or_else(|| DEFAULT_K.to_vec());
    if let Some((i, v)) = k
        .iter()
        .enumerate()
        .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
    {
        return Err(anyhow!(
            "--k[{i}] = {v}: expected finite reduced frequencies >= 0"
        ));
    }
    if k.windows(2).any(|w| w[1] <= w[0]) {
        return Err(anyhow!(
            "--k: expected strictly increasing reduced frequencies"
        ));
    }
    let out = fluttersim::cli::output_path(Some(&args.out), args.out.clone())?;
    match args.format {
        Format::Model => {
            if args.speed.is_some() {
                return Err(anyhow!(
                    "--speed does not apply to --format model (a model has no speed)"
                ));
            }
            let mut header = serde_json::Map::new();
            header.insert("name".into(), format!("{}_modal", model.name()).into());
            header.insert(
                "description".into(),
                format!(
                    "{} written as a modal table by fluttersim export ({} reduced frequencies{})",
                    model.name(),
                    k.len(),
                    if args.modal_coordinates {
                        ", mass-normalised wind-off modes"
                    } else {
                        ""
                    }
                )
                .into(),
            );
            header.insert(
                "source".into(),
                format!("{} ({})", model.source(), model.path().display()).into(),
            );
            let v = model_as_modal(&model, &k, header, args.modal_coordinates)?;
            let text = serde_json::to_string_pretty(&v)? + "\n";
            log::write_atomically(&out, text.as_bytes())
                .with_context(|| format!("writing {}", out.display()))?;
        }
        f => {
            let speed = args.speed.ok_or_else(|| {
                anyhow!("--format {f:?} needs --speed U (the state space is at one airspeed)")
            })?;
            let format = match f {
                Format::Json => ExportFormat::Json,
                Format::Npz => ExportFormat::Npz,
                Format::Op4 => ExportFormat::Op4,
                Format::Op4Binary => ExportFormat::Op4Binary,
                _ => ExportFormat::Mat,
            };
            let trust = export::export(&model, speed, &k, format, &out)?;
            for w in &trust.warnings {
                eprintln!("warning: {w}");
            }
            fluttersim::cli::emit(&format!("check {}\n", trust.summary()))?;
        }
    }
    fluttersim::cli::emit(&format!("wrote {}\n", out.display()))?;
    Ok(())
}
