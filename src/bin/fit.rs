//! `fit`: Roger rational-function approximation of a model's Q(k), solved with Clarabel.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{anyhow, Context};
use clap::Parser;
use serde_json::json;

use nalgebra::DMatrix;

use fluttersim::case::spec::RfaSpec;
use fluttersim::rfa::{matrix_rows, Fit, Realization};
use fluttersim::Model;

/// Fit the model's generalized aerodynamic forces with Roger's form
/// A0 + A1 s + A2 s² + Σ A(2+j) s/(s + γj), s = ik.
#[derive(Debug, Parser)]
#[command(version, allow_negative_numbers = true)]
struct Args {
    /// Model file (JSON, see docs/model-files.md).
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
    /// Weighting of the samples: relative (each by the size of Q at its k) or uniform.
    #[arg(long)]
    weighting: Option<String>,
    /// The rational form: roger (n·n_l states) or minimum_state (n_l states; docs/rfa.md).
    #[arg(long)]
    method: Option<String>,
    /// Optimize the lags (Nelder-Mead over log γ), reporting the error before and after.
    #[arg(long)]
    optimize_lags: bool,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Write the model file again with this fit's settings and lags filled in (`rfa.gammas`,
    /// `k_max`, ...), so that a good fit is reused by every binary.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn main() -> ExitCode {
    fluttersim::cli::exit(run(Args::parse()))
}

fn run(args: Args) -> anyhow::Result<()> {
    let model = fluttersim::cli::load_model(&args.model)?;
    let spec = spec_from_args(&args, &model)?;
    let fit = model.fit_rfa_with(&spec).context("rational function fit")?;
    if let Some(out) = &args.out {
        let text =
            fluttersim::io::model_file::with_fitted_rfa(&model, &spec, fit.realization.lags(), out)
                .context("the model with the fitted lags")?;
        fluttersim::log::write_atomically(out, text.as_bytes())
            .with_context(|| format!("writing {}", out.display()))?;
    }
    let text = if args.json {
        serde_json::to_string_pretty(&json_report(&model, &spec, &fit))? + "\n"
    } else {
        text_report(&model, &spec, &fit)?
    };
    fluttersim::cli::emit(&text)?;
    Ok(())
}

/// The model's RFA settings with the command line's changes.
fn spec_from_args(args: &Args, model: &Model) -> anyhow::Result<RfaSpec> {
    let mut spec = model.rfa().clone();
    if let Some(n) = args.lags {
        spec.set_lags(n).context("--lags")?;
    }
    if let Some(g) = args.gammas.clone() {
        spec.set_gammas(g).context("--gammas")?;
    }
    if let Some(k) = args.k_max {
        spec.set_k_max(k).context("--k-max")?;
    }
    if let Some(n) = args.k_samples {
        spec.set_k_samples(n).context("--k-samples")?;
    }
    if let Some(e) = args.exact_at.clone() {
        spec.set_exact_at(e).context("--exact-at")?;
    }
    if args.no_exact_at_zero {
        spec.set_exact_at_zero(false);
    }
    if let Some(b) = args.bound {
        spec.set_bound(b).context("--bound")?;
    }
    if args.optimize_lags {
        spec.set_optimize_lags(true);
    }
    if let Some(m) = &args.method {
        spec.set_method(
            fluttersim::case::spec::RfaMethod::parse(m)
                .ok_or_else(|| anyhow!("--method {m}: expected roger or minimum_state"))?,
        );
    }
    if let Some(w) = &args.weighting {
        spec.set_weighting(
            fluttersim::case::spec::Weighting::parse(w)
                .ok_or_else(|| anyhow!("--weighting {w}: expected relative or uniform"))?,
        );
    }
    if args.apparent_mass {
        let section = model.section().ok_or_else(|| {
            anyhow!("--apparent-mass: only a `section` model has a known apparent mass")
        })?;
        spec.set_fixed_a2(section.apparent_mass_a2());
    }
    Ok(spec)
}

/// Every coefficient matrix, named: Roger's A0, A1, A2 and one per lag; minimum state's A0, A1
/// and A2 (D and E are in the JSON).
fn coefficients(a: &Realization) -> Vec<(String, &DMatrix<f64>)> {
    match a.as_roger() {
        Some(roger) => roger
            .coefficients
            .iter()
            .enumerate()
            .map(|(c, m)| {
                let what = match c {
                    0 => "stiffness".to_string(),
                    1 => "damping".to_string(),
                    2 => "apparent mass".to_string(),
                    j => format!("lag {:.6}", roger.gammas[j - 3]),
                };
                (format!("A{c} ({what})"), m)
            })
            .collect(),
        None => vec![
            ("A0 (stiffness)".into(), a.a0()),
            ("A1 (damping)".into(), a.a1()),
            ("A2 (apparent mass)".into(), a.a2()),
        ],
    }
}

/// `--json`: the fit's settings, report and coefficients.
fn json_report(model: &Model, spec: &RfaSpec, fit: &Fit) -> serde_json::Value {
    let system = model.system();
    let (a, r) = (&fit.realization, &fit.report);
    let k = spec.sample_k(system);
    let coefficients = coefficients(a);
    json!({
        "model": model.name(),
        "method": a.method(),
        "aero_states": a.aero_states(),
        "k_max": spec.k_max(system),
        "k_samples": k.len(),
        "weighting": spec.weighting().name(),
        "gammas": a.lags(),
        "lag_choice": r.lag_choice,
        "max_rel_error": r.max_rel_error,
        "rms_error": r.rms_error,
        "worst_k": r.worst_k,
        "worst_element": r.worst_element,
        "status": r.status,
        "iterations": r.iterations,
        "condition_number": r.condition_number,
        "warnings": r.warnings,
        "elements": r.elements,
        "lag_optimization": r.lag_optimization,
        "A": coefficients.iter().map(|(_, m)| matrix_rows(m)).collect::<Vec<_>>(),
        // Minimum state: D (rows × n_l), E (n_l × cols), the start and the error history.
        "minimum_state": a.as_minimum_state().map(|m| json!({
            "D": matrix_rows(&m.d),
            "E": matrix_rows(&m.e),
            "start": m.start,
            "history": m.history,
        })),
    })
}

/// The text report: the settings, the errors of every element and the coefficients.
fn text_report(model: &Model, spec: &RfaSpec, fit: &Fit) -> anyhow::Result<String> {
    let system = model.system();
    let (a, r) = (&fit.realization, &fit.report);
    let k = spec.sample_k(system);
    let mut t = String::new();
    writeln!(
        t,
        "model      {} ({})",
        model.name(),
        model.path().display()
    )?;
    writeln!(t, "aero       {}", system.aero().describe())?;
    writeln!(
        t,
        "samples    {} on [0, {:.4}]   exact at k = 0: {}   exact at: {:?}   weighting: {}",
        k.len(),
        spec.k_max(system),
        spec.exact_at_zero(),
        spec.exact_at(),
        spec.weighting().name()
    )?;
    writeln!(t, "lags       {}: {:?}", r.lag_choice, a.lags())?;
    if let Some(o) = &r.lag_optimization {
        writeln!(
            t,
            "optimized  from {:?}: objective {:.4e} -> {:.4e} ({} evaluations){}",
            o.gammas_before,
            o.objective_before,
            o.objective_after,
            o.evaluations,
            if o.improved {
                ""
            } else {
                ", not better: starting lags kept"
            }
        )?;
    }
    writeln!(
        t,
        "status     {} ({} iterations, worst element)",
        r.status, r.iterations
    )?;
    match a.as_minimum_state() {
        Some(m) => writeln!(
            t,
            "iteration  from the {} start: objective (weighted RMS) {:.4e} after the first step, {:.4e} at the end",
            m.start,
            m.history.first().copied().unwrap_or(f64::NAN),
            m.history.last().copied().unwrap_or(f64::NAN)
        )?,
        None => writeln!(t, "condition  {:.3e}", r.condition_number)?,
    }
    writeln!(
        t,
        "error      max relative {:.4e} (element {:?} at k = {}), rms {:.4e}",
        r.max_rel_error, r.worst_element, r.worst_k, r.rms_error
    )?;
    writeln!(t, "\nelement   max rel error   rms error    worst k")?;
    for e in &r.elements {
        writeln!(
            t,
            "({}, {})    {:>12.4e}  {:>10.4e}  {:>9.4}",
            e.row, e.col, e.max_rel_error, e.rms_error, e.worst_k
        )?;
    }
    for (what, m) in &coefficients(a) {
        writeln!(t, "\n{what}")?;
        for row in matrix_rows(m) {
            let cells: Vec<String> = row.iter().map(|x| format!("{x:>15.7e}")).collect();
            writeln!(t, "  {}", cells.join(" "))?;
        }
    }
    for w in &r.warnings {
        writeln!(t, "warning: {w}")?;
    }
    Ok(t)
}
