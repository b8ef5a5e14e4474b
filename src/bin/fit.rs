//! `fit`: Roger rational-function approximation of a model's Q(k), solved with Clarabel.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{anyhow, Context};
use clap::Parser;
use serde_json::json;

use fluttersim::rfa::matrix_rows;
use fluttersim::Model;

/// Fit the model's generalized aerodynamic forces with Roger's form
/// A0 + A1 s + A2 s² + Σ A(2+j) s/(s + γj), s = ik.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Model file (JSON, see README).
    #[arg(long, default_value = fluttersim::DEFAULT_MODEL)]
    model: PathBuf,
    /// Number of lags, placed by γn = 1.7 k_max n²/(nl + 1)² (default: the model's `rfa.lags`).
    #[arg(long, conflicts_with = "gammas")]
    lags: Option<usize>,
    /// Explicit lags, comma-separated (e.g. 0.0455,0.3).
    #[arg(long, value_delimiter = ',')]
    gammas: Option<Vec<f64>>,
    /// Largest reduced frequency sampled (default: the model's `rfa.k_max`, else 1).
    #[arg(long)]
    k_max: Option<f64>,
    /// Number of samples on [0, k_max] (default: the model's `rfa.k_samples`, else 40).
    #[arg(long)]
    k_samples: Option<usize>,
    /// Reduced frequencies matched exactly, comma-separated.
    #[arg(long, value_delimiter = ',')]
    exact_at: Option<Vec<f64>>,
    /// Do not force A0 = Q(0).
    #[arg(long)]
    no_exact_at_zero: bool,
    /// Bound |A(i,j)| <= BOUND on every coefficient.
    #[arg(long)]
    bound: Option<f64>,
    /// Fix A2 to the section's apparent mass -2πb²[[1, -a], [-a, 1/8 + a²]].
    #[arg(long)]
    apparent_mass: bool,
    /// Optimize the lags (Nelder-Mead over log γ), reporting the error before and after.
    #[arg(long)]
    optimize_lags: bool,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    fluttersim::cli::exit(run(Args::parse()))
}

fn run(args: Args) -> anyhow::Result<()> {
    let model = Model::from_path(&args.model)?;
    let mut spec = model.rfa.clone();
    if let Some(n) = args.lags {
        spec.lags = n;
        spec.gammas = None;
    }
    if let Some(g) = args.gammas {
        spec.lags = g.len();
        spec.gammas = Some(g);
    }
    if let Some(k) = args.k_max {
        if !(k.is_finite() && k > 0.0) {
            return Err(anyhow!(
                "--k-max {k}: expected a finite reduced frequency > 0"
            ));
        }
        spec.k_max = k;
    }
    if let Some(n) = args.k_samples {
        if !(2..=fluttersim::model::MAX_RFA_SAMPLES).contains(&n) {
            return Err(anyhow!(
                "--k-samples {n}: expected between 2 and {}",
                fluttersim::model::MAX_RFA_SAMPLES
            ));
        }
        spec.k_samples = n;
    }
    if let Some(e) = args.exact_at {
        spec.exact_at = e;
    }
    if args.no_exact_at_zero {
        spec.exact_at_zero = false;
    }
    if args.bound.is_some() {
        spec.bound = args.bound;
    }
    spec.optimize_lags |= args.optimize_lags;
    if args.apparent_mass {
        spec.fixed_a2 = Some(fluttersim::model::section_apparent_mass_a2(&model.section));
    }
    let fit = model.fit_rfa_with(&spec).context("rational function fit")?;
    let (a, r) = (&fit.approx, &fit.report);
    if args.json {
        let out = json!({
            "model": model.name,
            "k_max": spec.k_max,
            "k_samples": spec.sample_k().len(),
            "gammas": a.gammas,
            "max_rel_error": r.max_rel_error,
            "rms_error": r.rms_error,
            "worst_k": r.worst_k,
            "status": r.status,
            "iterations": r.iterations,
            "condition_number": r.condition_number,
            "warnings": r.warnings,
            "elements": r.elements,
            "lag_optimization": r.lag_optimization,
            "A": a.coefficients.iter().map(matrix_rows).collect::<Vec<_>>(),
        });
        return Ok(fluttersim::cli::emit(
            &(serde_json::to_string_pretty(&out)? + "\n"),
        )?);
    }
    let mut t = String::new();
    writeln!(t, "model      {} ({})", model.name, model.path.display())?;
    writeln!(
        t,
        "samples    {} on [0, {}]   exact at k = 0: {}   exact at: {:?}",
        spec.sample_k().len(),
        spec.k_max,
        spec.exact_at_zero,
        spec.exact_at
    )?;
    writeln!(t, "lags       {:?}", a.gammas)?;
    if let Some(o) = &r.lag_optimization {
        writeln!(
            t,
            "optimized  from {:?}: rms error {:.4e} -> {:.4e} ({} evaluations)",
            o.gammas_before, o.rms_error_before, o.rms_error_after, o.evaluations
        )?;
    }
    writeln!(
        t,
        "status     {} ({} iterations, worst element)",
        r.status, r.iterations
    )?;
    writeln!(t, "condition  {:.3e}", r.condition_number)?;
    writeln!(
        t,
        "error      max relative {:.4e} (at k = {}), rms {:.4e}",
        r.max_rel_error, r.worst_k, r.rms_error
    )?;
    writeln!(t, "\nelement   max rel error   rms error    worst k")?;
    for e in &r.elements {
        writeln!(
            t,
            "({}, {})    {:>12.4e}  {:>10.4e}  {:>9.4}",
            e.row, e.col, e.max_rel_error, e.rms_error, e.worst_k
        )?;
    }
    for (c, m) in a.coefficients.iter().enumerate() {
        let what = match c {
            0 => "stiffness".to_string(),
            1 => "damping".to_string(),
            2 => "apparent mass".to_string(),
            j => format!("lag {:.6}", a.gammas[j - 3]),
        };
        writeln!(t, "\nA{c} ({what})")?;
        for row in matrix_rows(m) {
            let cells: Vec<String> = row.iter().map(|x| format!("{x:>15.7e}")).collect();
            writeln!(t, "  {}", cells.join(" "))?;
        }
    }
    for w in &r.warnings {
        writeln!(t, "warning: {w}")?;
    }
    fluttersim::cli::emit(&t)?;
    Ok(())
}
