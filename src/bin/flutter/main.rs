//! `flutter`: flutter and divergence speeds of a model by the RFA state-space eigenvalues, the
//! p-k method or the classical flutter determinant.

use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{anyhow, Context};
use clap::{Parser, ValueEnum};
use serde_json::json;

use fluttersim::flight::{Air, SpeedKind};
use fluttersim::flutter::margin::dive_margin;
use fluttersim::flutter::outcome::{
    determinant_outcome, pk_outcome, statespace_outcome, static_divergence, Detail, ExcludedPoint,
    MethodOutcome,
};
use fluttersim::io::f06::{
    flutter_eigenvectors as f06_eigenvectors, flutter_summary, F06Condition,
};
use fluttersim::stability::determinant::DeterminantSettings;
use fluttersim::stability::eigenvector::{self, FlutterEigenvector};
use fluttersim::stability::pk::flutter_mode_shapes;
use fluttersim::stability::{DivergencePoint, FlutterPoint, ModeTable};
use fluttersim::system::Visual;
use fluttersim::units::UnitSystem;
use fluttersim::{log, plot, Model, SpeedRange};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum DampingArg {
    /// damping ratio ζ = −Re λ/|λ|
    Zeta,
    /// Nastran's g = 2 Re p / Im p
    G,
}

impl From<DampingArg> for plot::DampingAxis {
    fn from(d: DampingArg) -> Self {
        match d {
            DampingArg::Zeta => Self::Zeta,
            DampingArg::G => Self::NastranG,
        }
    }
}

/// The p-k equation (module stability::pk).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PkFormArg {
    /// Q(k) complex in the stiffness (Dimitriadis' p-k)
    Complex,
    /// Re Q as stiffness, Im Q/k as damping: MSC Nastran's PK (Hassig), for V-g curves that
    /// compare with Nastran's
    Nastran,
    /// Q continued off the imaginary axis to first order (the g-method): damping right to
    /// O(ζ²)
    FirstOrder,
}

impl PkFormArg {
    fn form(self) -> fluttersim::stability::pk::PkForm {
        use fluttersim::stability::pk::PkForm;
        match self {
            Self::Complex => PkForm::Complex,
            Self::Nastran => PkForm::Nastran,
            Self::FirstOrder => PkForm::FirstOrder,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SpeedAsArg {
    Tas,
    Eas,
    Ktas,
    Keas,
    Mach,
}

impl SpeedAsArg {
    fn kind(self) -> SpeedKind {
        match self {
            SpeedAsArg::Tas => SpeedKind::Tas,
            SpeedAsArg::Eas => SpeedKind::Eas,
            SpeedAsArg::Ktas => SpeedKind::Ktas,
            SpeedAsArg::Keas => SpeedKind::Keas,
            SpeedAsArg::Mach => SpeedKind::Mach,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Method {
    /// Eigenvalues of the RFA state-space model, tracked over the sweep.
    Statespace,
    /// p-k method with frequency matching over the speed sweep.
    Pk,
    /// Classical flutter determinant (harmonic motion, every crossing in the k range).
    Determinant,
    /// Nastran's K method (the V-g method) at the reduced frequencies of the deck's FLUTTER
    /// card (method K or KE).
    K,
}

impl Args {
    /// What computed the sweep, for the F06's title block.
    fn computed_by(&self) -> String {
        match self.method {
            Method::Statespace => "the RFA state-space sweep".into(),
            Method::Pk => format!("p-k ({} form)", self.pk_form.form().name()),
            Method::Determinant => "the flutter determinant".into(),
            Method::K => "the K method".into(),
        }
    }
}

impl Method {
    fn name(self) -> &'static str {
        match self {
            Method::Statespace => "statespace",
            Method::Pk => "pk",
            Method::Determinant => "determinant",
            Method::K => "k",
        }
    }
}

/// Flutter and divergence speeds of an aeroelastic model.
#[derive(Debug, Parser)]
#[command(version, allow_negative_numbers = true)]
struct Args {
    /// Model file (JSON, see docs/model-files.md).
    #[arg(long, default_value = fluttersim::DEFAULT_MODEL)]
    model: PathBuf,
    /// Analysis method.
    #[arg(long, value_enum, default_value_t = Method::Statespace)]
    method: Method,
    /// Speed sweep START:STOP:STEP in model units (default: the model's `speeds`), read as
    /// --speed-as says.
    #[arg(long)]
    speeds: Option<String>,
    /// What --speeds gives: tas (true airspeed, model units), eas (equivalent airspeed, model
    /// units), ktas, keas (knots) or mach (with --altitude). The analysis runs in true airspeed;
    /// flutter and divergence speeds are reported in every form the model's units allow.
    #[arg(long, value_enum, default_value_t = SpeedAsArg::Tas)]
    speed_as: SpeedAsArg,
    /// Reduced-frequency range KMIN:KMAX searched by the determinant (default 0.002:10).
    #[arg(long)]
    k_range: Option<String>,
    /// Number of RFA lags for the state-space method (default: the model's `rfa`).
    #[arg(long)]
    lags: Option<usize>,
    /// The p-k equation for --method pk: complex, or nastran (MSC Nastran's PK: the same
    /// crossings, Nastran's subcritical damping).
    #[arg(long, value_enum, default_value_t = PkFormArg::Complex)]
    pk_form: PkFormArg,
    /// Write the V-g table (speed, mode, frequency, damping, g, re, im) to this CSV file.
    #[arg(long)]
    vg: Option<PathBuf>,
    /// Draw V-g and V-f plots to this SVG file.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// The damping the V-g plot shows: zeta (the damping ratio, > 0 stable) or g (Nastran's
    /// g = 2 Re p / Im p, < 0 stable).
    #[arg(long, value_enum, default_value_t = DampingArg::Zeta)]
    damping: DampingArg,
    /// Draw every mode on the V-f plot (by default only the modes within 1.5 × the highest
    /// frequency a crossing mode reaches, when there is a crossing: docs/plots.md).
    #[arg(long)]
    plot_all_modes: bool,
    /// Air density (model units) instead of the model's.
    #[arg(long)]
    density: Option<f64>,
    /// Altitude (model length units, 0 to 20 km): the ISA density instead of the model's.
    #[arg(long)]
    altitude: Option<f64>,
    /// A damping limit in Nastran's g (e.g. 0.03, the structural damping available): the speed
    /// where each mode's g rises through it is reported, and drawn on the plot.
    #[arg(long)]
    g_limit: Option<f64>,
    /// Write the sweep to this MCAP file (one /flutter/modes message per speed).
    #[arg(long)]
    mcap: Option<PathBuf>,
    /// Write the sweep as Nastran FLUTTER SUMMARY tables (F06, method PK) to this file, for
    /// pyNastran and other F06 readers, with the flutter eigenvectors after them
    /// (docs/nastran.md).
    #[arg(long)]
    f06: Option<PathBuf>,
    /// Write the flutter eigenvector of every crossing (each coordinate's re, im, magnitude,
    /// phase; largest component 1.0) to this CSV file.
    #[arg(long)]
    eigenvectors: Option<PathBuf>,
    /// Matched points at this Mach number (with --altitudes): at each altitude the ISA density
    /// and the speed M·a(h), as Nastran's PKNL pairs them; the aerodynamics stay incompressible
    /// (the Mach number fixes the speed only). Reports every mode's damping at each point and
    /// the altitude where the matched points reach flutter.
    #[arg(long)]
    mach: Option<f64>,
    /// Altitudes START:STOP:STEP of the matched points (model length units, 0 to 20 km).
    #[arg(long)]
    altitudes: Option<String>,
    /// A controller (JSON, .npz or .mat; docs/control.md) closing a loop from named outputs to the model's
    /// actuator commands: the open- and closed-loop stability over the sweep (--method
    /// statespace).
    #[arg(long)]
    controller: Option<PathBuf>,
    /// With --controller: the closed-loop flutter speed for the controller's gain scaled by
    /// each of START:STOP:STEP (a negative start, `--gains -1:1:0.5`, reverses the loop).
    #[arg(long, allow_hyphen_values = true)]
    gains: Option<String>,
    /// With --controller (one sensor, one command): the gain and phase margins at this speed.
    #[arg(long)]
    margins_at: Option<f64>,
    /// Matched (density, Mach, velocity) points, as Nastran's PKNL, from a CSV file (a header
    /// naming density, mach, velocity) or JSON ([{"density": .., "mach": .., "velocity": ..}]);
    /// with --method pk. Each point uses the QHH records of its Mach number (docs/cli.md).
    #[arg(long)]
    points: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Print one JSON object on stdout instead of tables.
    #[arg(long)]
    json: bool,
}

mod combinations;
mod control;
mod kmethod;
mod matched;
mod pknl;

fn main() -> ExitCode {
    fluttersim::cli::exit(run(Args::parse()))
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

/// What a method produced.
struct Outcome {
    flutter: Vec<FlutterPoint>,
    divergence: Vec<DivergencePoint>,
    table: Option<ModeTable>,
    extra: serde_json::Value,
    /// Notes for the report (facts, not warnings).
    notes: Vec<String>,
    /// The fit's summary line, for the state space.
    rfa_line: Option<String>,
    /// The method's warnings (printed on stderr and in the JSON `warnings` with the others).
    warnings: Vec<String>,
    /// The eigenvector of every oscillatory crossing (largest component 1.0).
    eigenvectors: Vec<FlutterEigenvector>,
}

impl Outcome {
    /// The report's view of a method's outcome: its own results as JSON (`extra`), the fit's
    /// summary line and the closed loop's lines (as notes); `controller`: the controller's name.
    fn of(m: MethodOutcome, controller: Option<String>) -> Outcome {
        let mut warnings = m.warnings;
        let (extra, rfa_line, mut notes) = match &m.detail {
            Detail::Pk => (json!({}), None, Vec::new()),
            Detail::Determinant {
                settings,
                k_branches,
                excluded,
            } => {
                warnings.extend(excluded.iter().map(k_range_warning));
                (
                    json!({"k_range": [settings.k_min, settings.k_max], "k_branches": k_branches}),
                    None,
                    Vec::new(),
                )
            }
            Detail::StateSpace(d) => statespace_extra(d, controller.as_deref()),
        };
        notes.extend(m.notes);
        Outcome {
            flutter: m.flutter,
            divergence: m.divergence,
            table: m.table,
            extra,
            notes,
            rfa_line,
            warnings,
            eigenvectors: m.eigenvectors,
        }
    }
}

/// The warning for a flutter point `--k-range` leaves out.
fn k_range_warning(e: &ExcludedPoint) -> String {
    format!(
        "--k-range {}:{} excludes a flutter point: U = {:.6} at k = {:.6} (mode {}), \
         found over {}:{}",
        e.k_range.0,
        e.k_range.1,
        e.point.speed,
        e.point.reduced_frequency,
        e.point.mode,
        e.searched.0,
        e.searched.1
    )
}

/// The state space's results as JSON, its fit's summary line and the closed loop's lines.
fn statespace_extra(
    d: &fluttersim::flutter::outcome::StateSpaceDetail,
    controller: Option<&str>,
) -> (serde_json::Value, Option<String>, Vec<String>) {
    let (fitted, result) = (&d.fitted, &d.sweep);
    let fit = &fitted.fit;
    // Aerodynamic (real) roots at each speed of the sweep, apart from the modes.
    let lag_roots: Vec<Vec<f64>> = result
        .lag_roots
        .iter()
        .map(|r| r.iter().map(|z| z.re).collect())
        .collect();
    let (control, lines) = match (&d.closed_loop, controller) {
        (Some(c), Some(name)) => control::report(c, name),
        _ => (json!({}), Vec::new()),
    };
    let extra = json!({
        "rfa": {"method": fit.realization.method(), "gammas": fit.realization.lags(),
                "aero_states": fit.realization.aero_states(),
                "max_rel_error": fit.report.max_rel_error,
                "worst_element": fit.report.worst_element, "worst_k": fit.report.worst_k,
                "warnings": fit.report.warnings},
        "trust": fitted.trust,
        "refinements": result.refinements,
        "continuation_fallbacks": result.continuation_fallbacks,
        "sweep_statistics": result.statistics,
        "pk_check": d.pk_check,
        "ambiguous_speeds": result.ambiguous,
        "lag_roots": lag_roots,
        "control": control,
    });
    let rfa_line = format!(
        "rfa     {}\ncheck   {}",
        fit.summary(),
        fitted.trust.summary()
    );
    (extra, Some(rfa_line), lines)
}

/// Everything the report of one run is made of.
struct Report<'a> {
    args: &'a Args,
    model: &'a Model,
    /// What `--density`/`--altitude` did to the model's air, if anything.
    air: Option<String>,
    flight: Air,
    sweep: SpeedRange,
    /// Where the speeds come from when not a START:STOP:STEP range (the deck's FLUTTER card).
    speeds_from: Option<String>,
    outcome: Outcome,
    warnings: Vec<String>,
    dive: Option<serde_json::Value>,
}

fn run(args: Args) -> anyhow::Result<()> {
    let model = Model::from_path(&args.model)?;
    let mut warnings: Vec<String> = model.warnings().to_vec();
    if args.method == Method::K {
        return kmethod::run(&args, &model, warnings);
    }
    if let Some((points, source)) = pknl::points(&args, &model)? {
        return pknl::run(&args, &model, points, source, warnings);
    }
    if args.mach.is_some() || args.altitudes.is_some() {
        for w in &warnings {
            eprintln!("warning: {w}");
        }
        return matched::run(&args, &model);
    }
    if let Some(f) = model.nastran().and_then(|n| n.flutter.as_ref()) {
        if f.method.matched() && args.speeds.is_none() {
            warnings.push(format!(
                "FLUTTER {} is {}: its matched points run with --method pk; this run sweeps \
                 the model's speeds at its density",
                f.sid,
                f.method.name()
            ));
        }
    }
    if let Some(loops) = combinations::of(&args, &model)? {
        return combinations::run(&args, &model, loops, warnings);
    }
    let a = analyse(&args, &model, (args.density, args.altitude), &mut warnings)?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    // Every requested file is written to a temporary first and renamed only when all are
    // written: a failing one leaves none of the others behind. The results are printed either
    // way; the failure is then the error.
    let written = write_outputs(&args, &a.model, &a.outcome);
    let report = Report {
        args: &args,
        model: &a.model,
        air: a.air,
        flight: a.flight,
        sweep: a.sweep,
        speeds_from: a.speeds_from,
        outcome: a.outcome,
        warnings,
        dive: a.dive,
    };
    let text = if args.json {
        serde_json::to_string_pretty(&json_report(&report))? + "\n"
    } else {
        text_report(&report)?
    };
    fluttersim::cli::emit(&text)?;
    written
}

/// One sweep and what it ran at: the model at its density, the flight condition, the speeds.
struct Analysis {
    model: Model,
    /// What the density given did to the model's air, if anything.
    air: Option<String>,
    flight: Air,
    sweep: SpeedRange,
    speeds_from: Option<String>,
    outcome: Outcome,
    dive: Option<serde_json::Value>,
}

/// The sweep of `model` by the method asked for, at the density `air` = (`--density`,
/// `--altitude`) gives (the model's own when both are `None`); its warnings are added to
/// `warnings`.
fn analyse(
    args: &Args,
    model: &Model,
    air: (Option<f64>, Option<f64>),
    warnings: &mut Vec<String>,
) -> anyhow::Result<Analysis> {
    let (model, air) = fluttersim::cli::with_air(model, air.0, air.1)?;
    let flight = Air {
        units: model.system().units(),
        density: model.system().density(),
        altitude: args.altitude,
    };
    let (sweep, speeds, speeds_from) = speed_sweep(args, &flight, &model)?;
    check_options(args)?;
    warnings.extend(sweep.warnings());
    let system = model.system();
    let divergence = static_divergence(system)?;
    let method = match args.method {
        Method::Determinant => {
            let settings = match &args.k_range {
                Some(t) => parse_k_range(t)?,
                None => DeterminantSettings::default(),
            };
            let range = (sweep.start(), sweep.stop());
            determinant_outcome(system, &settings, args.k_range.is_some(), range, divergence)?
        }
        Method::Pk => pk_outcome(system, &speeds, args.pk_form.form(), divergence)?,
        Method::Statespace => statespace(args, &model, &speeds)?,
        Method::K => return Err(anyhow!("--method k runs on its own (kmethod::run)")),
    };
    let outcome = Outcome::of(
        method,
        args.controller.as_ref().map(|p| p.display().to_string()),
    );
    warnings.extend(outcome.warnings.iter().cloned());
    // The CS-25.629 margin, as the JSON's `dive_speed` object (which the text report reads).
    let dive = match model.dive_speed() {
        Some(v_d) => Some(json!(dive_margin(
            v_d,
            &outcome.flutter,
            &outcome.divergence
        )?)),
        None => None,
    };
    Ok(Analysis {
        model,
        air,
        flight,
        sweep,
        speeds_from,
        outcome,
        dive,
    })
}

/// The speeds to sweep: `--speeds` in the form `--speed-as` names, as TAS; or the model's
/// own (its `speeds`, else its deck's FLUTTER velocities, else the default). The range (for
/// reports), the speeds, and where they come from when they are the deck's list.
fn speed_sweep(
    args: &Args,
    flight: &Air,
    model: &Model,
) -> anyhow::Result<(SpeedRange, Vec<f64>, Option<String>)> {
    if let (None, Some(list), Some(n)) = (&args.speeds, model.listed_speeds(), model.nastran()) {
        if args.speed_as != SpeedAsArg::Tas {
            return Err(anyhow!(
                "--speed-as applies to --speeds (the deck's FLUTTER velocities are true \
                 airspeeds)"
            ));
        }
        let sid = n.flutter.as_ref().map_or(0, |f| f.sid);
        return Ok((
            model.sweep(),
            list.to_vec(),
            Some(format!(
                "the velocities of FLUTTER {sid} in {}",
                n.bdf.display()
            )),
        ));
    }
    let range = range_sweep(args, flight, model)?;
    Ok((range, range.speeds(), None))
}

fn range_sweep(args: &Args, flight: &Air, model: &Model) -> anyhow::Result<SpeedRange> {
    match &args.speeds {
        Some(text) => {
            let given = SpeedRange::parse(text).map_err(|(field, value, expected)| {
                anyhow!("--speeds: {field} = {value}: expected {expected}")
            })?;
            // Every form is proportional to TAS at one altitude.
            let tas_per_unit = flight
                .to_tas(args.speed_as.kind(), 1.0)
                .map_err(|e| anyhow!("--speed-as {}: {e}", args.speed_as.kind().name()))?;
            SpeedRange::new(
                given.start() * tas_per_unit,
                given.stop() * tas_per_unit,
                given.step() * tas_per_unit,
            )
            .map_err(|(field, value, expected)| {
                anyhow!("--speeds (as TAS): {field} = {value}: expected {expected}")
            })
        }
        None if args.speed_as != SpeedAsArg::Tas => Err(anyhow!(
            "--speed-as applies to --speeds (the model's own sweep is in true airspeed)"
        )),
        None => Ok(model.sweep()),
    }
}

/// Options that do not apply to the method asked for, or out of range, refused before anything
/// is computed.
fn check_options(args: &Args) -> anyhow::Result<()> {
    if args.method == Method::Determinant
        && (args.vg.is_some()
            || args.plot.is_some()
            || args.mcap.is_some()
            || args.f06.is_some()
            || args.g_limit.is_some())
    {
        return Err(anyhow!(
            "--vg, --plot, --mcap, --f06 and --g-limit need a speed sweep: use --method \
             statespace or pk"
        ));
    }
    if let Some(g) = args.g_limit {
        if !(g.is_finite() && g.abs() < 1.0) {
            return Err(anyhow!(
                "--g-limit {g}: expected a finite damping limit in Nastran's g, |g| < 1 (e.g. \
                 0.03)"
            ));
        }
    }
    if args.damping != DampingArg::Zeta && args.plot.is_none() {
        return Err(anyhow!("--damping applies to --plot only"));
    }
    if args.plot_all_modes && args.plot.is_none() {
        return Err(anyhow!("--plot-all-modes applies to --plot only"));
    }
    if args.pk_form != PkFormArg::Complex && args.method != Method::Pk {
        return Err(anyhow!("--pk-form applies to --method pk only"));
    }
    if args.lags.is_some() && args.method != Method::Statespace {
        return Err(anyhow!("--lags applies to --method statespace only"));
    }
    if (args.controller.is_some() || args.gains.is_some() || args.margins_at.is_some())
        && args.method != Method::Statespace
    {
        return Err(anyhow!(
            "--controller, --gains and --margins-at need the state space: --method statespace"
        ));
    }
    if (args.gains.is_some() || args.margins_at.is_some()) && args.controller.is_none() {
        return Err(anyhow!("--gains and --margins-at need --controller FILE"));
    }
    if args.k_range.is_some() && args.method != Method::Determinant {
        return Err(anyhow!("--k-range applies to --method determinant only"));
    }
    Ok(())
}

/// The RFA fit (with `--lags`) and the state-space sweep, checked against p-k, with the closed
/// loop of `--controller`.
fn statespace(args: &Args, model: &Model, speeds: &[f64]) -> anyhow::Result<MethodOutcome> {
    let mut spec = model.rfa().clone();
    if let Some(n) = args.lags {
        spec.set_lags(n).context("--lags")?;
    }
    let closed = control::settings(args, model).context("closed loop")?;
    let bar = progress_bar(speeds.len(), args.quiet);
    let outcome = statespace_outcome(
        model.system(),
        spec,
        speeds,
        closed.as_ref(),
        &mut |i, _| {
            if let Some(b) = &bar {
                b.set_position(i as u64);
            }
        },
    );
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    Ok(outcome?)
}

/// `--json`: the points, the method's own results and, for a sweep, every speed's modes.
fn json_report(r: &Report) -> serde_json::Value {
    let (args, outcome, flight) = (r.args, &r.outcome, &r.flight);
    let mut out = json!({
        "model": r.model.name(),
        "method": args.method.name(),
        "pk_form": (args.method == Method::Pk).then(|| args.pk_form.form().name()),
        "speed_range": {"start": r.sweep.start(), "stop": r.sweep.stop(), "step": r.sweep.step()},
        "speeds_from": r.speeds_from,
        "flutter": outcome.flutter,
        "divergence": outcome.divergence,
    });
    let mut extra = outcome.extra.clone();
    let lag_roots = extra.as_object_mut().and_then(|m| m.remove("lag_roots"));
    if let (Some(map), serde_json::Value::Object(extra)) = (out.as_object_mut(), extra) {
        map.extend(extra);
    }
    out["density"] = json!(r.model.system().density());
    out["flight"] = json!({
        "speed_as": args.speed_as.kind(),
        "altitude": args.altitude,
        "speed_of_sound": flight.speed_of_sound().ok(),
    });
    for key in ["flutter", "divergence"] {
        if let Some(points) = out[key].as_array_mut() {
            for p in points {
                if let Some(u) = p["speed"].as_f64() {
                    p["speed_forms"] = json!(flight.forms(u));
                }
            }
        }
    }
    out["flutter_eigenvectors"] = json!(outcome.eigenvectors);
    out["warnings"] = json!(r.warnings);
    out["notes"] = json!(outcome.notes);
    if let Some(m) = &r.dive {
        out["dive_speed"] = m.clone();
    }
    if let (Some(g), Some(t)) = (args.g_limit, &outcome.table) {
        out["damping_limit"] = json!({"g": g, "crossings": t.g_limit_crossings(g)});
    }
    if let Some(t) = &outcome.table {
        out["sweep"] = (0..t.speeds.len())
            .map(|i| {
                let modes: Vec<_> = (0..t.names.len())
                    .map(|j| {
                        json!({
                            "name": t.names[j], "frequency": t.frequency(i, j),
                            "damping": t.damping(i, j),
                            "re": t.eigenvalues[i][j].re, "im": t.eigenvalues[i][j].im,
                        })
                    })
                    .collect();
                let mut entry = json!({"speed": t.speeds[i], "modes": modes});
                if let Some(roots) = lag_roots.as_ref().and_then(|r| r.get(i)) {
                    entry["lag_roots"] = roots.clone();
                }
                entry
            })
            .collect();
    }
    out
}

/// The text report: the table of every mode at every speed, the points, the margin and the
/// damping limit.
fn text_report(r: &Report) -> anyhow::Result<String> {
    let (args, model, outcome) = (r.args, r.model, &r.outcome);
    let units = model.system().units();
    let mut text = String::new();
    writeln!(
        text,
        "model   {} ({})",
        model.name(),
        model.path().display()
    )?;
    writeln!(text, "method  {}", args.method.name())?;
    if let Some(from) = &r.speeds_from {
        writeln!(text, "speeds  {from}")?;
    }
    if let Some(a) = &r.air {
        writeln!(text, "air     {a}")?;
    }
    if let Some(line) = &outcome.rfa_line {
        writeln!(text, "{line}")?;
    }
    if let Some(t) = &outcome.table {
        table_lines(&mut text, t, units)?;
    }
    print_points(
        &mut text,
        &outcome.flutter,
        &outcome.divergence,
        &r.sweep,
        args.method,
        &r.flight,
    )?;
    eigenvector_lines(&mut text, &outcome.eigenvectors)?;
    for n in &outcome.notes {
        writeln!(text, "note    {n}")?;
    }
    if let Some(m) = &r.dive {
        margin_line(&mut text, m, units)?;
    }
    if let (Some(g), Some(t)) = (args.g_limit, &outcome.table) {
        damping_limit_lines(&mut text, g, t, units)?;
    }
    Ok(text)
}

/// Every mode's frequency and damping ratio at every speed of the sweep.
fn table_lines(text: &mut String, t: &ModeTable, units: UnitSystem) -> std::fmt::Result {
    write!(text, "\n{:>10}", "speed")?;
    for n in &t.names {
        write!(
            text,
            "  {:>12} {:>10}",
            format!("{n} f {}", units.frequency()),
            "zeta"
        )?;
    }
    writeln!(text)?;
    for i in 0..t.speeds.len() {
        write!(text, "{:>10.4}", t.speeds[i])?;
        for j in 0..t.names.len() {
            write!(
                text,
                "  {:>12.5} {:>10.5}",
                t.frequency(i, j),
                t.damping(i, j)
            )?;
        }
        writeln!(text)?;
    }
    Ok(())
}

/// The CS-25.629 margin line, from the JSON's `dive_speed` object (so that V_D prints as the
/// JSON prints it).
fn margin_line(text: &mut String, m: &serde_json::Value, units: UnitSystem) -> std::fmt::Result {
    let speed = units.speed();
    write!(
        text,
        "margin  V_D = {} {speed}, 1.15 V_D = {:.4} {speed}: ",
        m["v_d"], m["v_d_115"]
    )?;
    match m["first_instability"].as_f64() {
        Some(u) => writeln!(
            text,
            "the first instability ({u:.4} {speed}) is {:+.1} % from V_D, {}",
            100.0 * m["margin"].as_f64().unwrap_or(f64::NAN),
            if m["clear"] == true {
                "clear of 1.15 V_D"
            } else {
                "INSIDE 1.15 V_D"
            }
        ),
        None => writeln!(text, "no instability in the sweep"),
    }
}

/// Where each mode's Nastran g reaches the limit `g` in the sweep.
fn damping_limit_lines(
    text: &mut String,
    g: f64,
    t: &ModeTable,
    units: UnitSystem,
) -> std::fmt::Result {
    let crossings = t.g_limit_crossings(g);
    writeln!(
        text,
        "damping limit g = {g} (Nastran's g = 2 Re p/Im p) reached in the sweep:{}",
        if crossings.is_empty() { " none" } else { "" }
    )?;
    for c in &crossings {
        writeln!(
            text,
            "  U = {:.8} {}  omega = {:.8} {}  mode {}",
            c.speed,
            units.speed(),
            c.frequency,
            units.frequency(),
            c.mode
        )?;
    }
    Ok(())
}

/// The requested files (--vg, --plot, --f06, --mcap), all or none ([`fluttersim::cli::Outputs`]).
fn write_outputs(args: &Args, model: &Model, outcome: &Outcome) -> anyhow::Result<()> {
    let system = model.system();
    let mut outputs = fluttersim::cli::Outputs::new();
    if let Some(table) = &outcome.table {
        if let Some(path) = &args.vg {
            let tmp = outputs.stage(path)?;
            log::write_atomically(&tmp, table.to_csv().as_bytes())
                .with_context(|| format!("writing the V-g table {}", path.display()))?;
        }
        if let Some(path) = &args.plot {
            let tmp = outputs.stage(path)?;
            plot::vg_plot(
                &tmp,
                model.name(),
                args.method.name(),
                table,
                &outcome.flutter,
                &outcome.divergence,
                &plot::VgOptions {
                    damping: args.damping.into(),
                    g_limit: args.g_limit,
                    speed_label: format!("speed ({})", system.units().speed()),
                    dive_speed: model.dive_speed(),
                    all_modes: args.plot_all_modes,
                },
            )
            .with_context(|| format!("drawing {}", path.display()))?;
        }
        if let Some(path) = &args.f06 {
            // The Mach number of the model's QHH records, the density over the deck's RHOREF.
            let condition = F06Condition {
                semichord: system.semichord(),
                mach: model.op4_machs().map_or(0.0, |m| m.0),
                density_ratio: model.nastran().map_or(1.0, |n| system.density() / n.rhoref),
            };
            let tmp = outputs.stage(path)?;
            let text = flutter_summary(table, model.name(), &args.computed_by(), &condition)
                + &f06_eigenvectors(&outcome.eigenvectors, &table.names, &condition);
            log::write_atomically(&tmp, text.as_bytes())
                .with_context(|| format!("writing the flutter summary {}", path.display()))?;
        }
        if let Some(path) = &args.mcap {
            let shapes = if matches!(system.visual(), Visual::Wing(_)) {
                flutter_mode_shapes(system, &outcome.flutter).context("flutter mode shapes")?
            } else {
                Vec::new()
            };
            let sweep = log::SweepLog {
                method: args.method.name(),
                table,
                flutter: &outcome.flutter,
                divergence: &outcome.divergence,
                shapes: &shapes,
            };
            let tmp = outputs.stage(path)?;
            let summary = log::write_sweep_mcap(&tmp, &model.info(), model.system(), &sweep)
                .with_context(|| format!("writing {}", path.display()))?;
            fluttersim::cli::stage_layout(
                &mut outputs,
                path,
                fluttersim::log::layout::Template::of(system.visual()),
                &summary.topics,
                &table.names,
            )?;
        }
    }
    if let Some(path) = &args.eigenvectors {
        let tmp = outputs.stage(path)?;
        log::write_atomically(&tmp, eigenvector::to_csv(&outcome.eigenvectors).as_bytes())
            .with_context(|| format!("writing the flutter eigenvectors {}", path.display()))?;
    }
    outputs.commit()?;
    Ok(())
}

fn progress_bar(len: usize, quiet: bool) -> Option<indicatif::ProgressBar> {
    if quiet || !std::io::stderr().is_terminal() || len < 200 {
        return None;
    }
    let bar = indicatif::ProgressBar::new(len as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} speeds {elapsed}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    Some(bar)
}

fn print_points(
    text: &mut String,
    flutter: &[FlutterPoint],
    divergence: &[DivergencePoint],
    sweep: &SpeedRange,
    method: Method,
    flight: &Air,
) -> std::fmt::Result {
    let units = flight.units;
    // The other forms of a speed (EAS, knots, Mach), on a line of their own when there are any.
    let forms = |text: &mut String, u: f64| -> std::fmt::Result {
        let f = flight.forms(u).to_string();
        if f.is_empty() {
            Ok(())
        } else {
            writeln!(text, "      = {f}")
        }
    };
    let hz = |w: f64| {
        if units.has_hz() {
            format!(" ({:.6} Hz)", w / std::f64::consts::TAU)
        } else {
            String::new()
        }
    };
    writeln!(
        text,
        "\nflutter (damping crosses zero) in {}..{} {} (TAS):",
        short(sweep.start()),
        short(sweep.stop()),
        units.speed()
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
            "  U = {:.8} {}  omega = {:.8} {}{}  k = {:.6}  mode {}{}",
            p.speed,
            units.speed(),
            p.frequency,
            units.frequency(),
            hz(p.frequency),
            p.reduced_frequency,
            p.mode,
            dir
        )?;
        forms(text, p.speed)?;
    }
    let scope = if method == Method::Statespace {
        "in the sweep"
    } else {
        "static, all speeds"
    };
    writeln!(text, "divergence ({scope}):")?;
    if divergence.is_empty() {
        writeln!(text, "  none")?;
    }
    for d in divergence {
        writeln!(text, "  U = {:.8} {}", d.speed, units.speed())?;
        forms(text, d.speed)?;
    }
    Ok(())
}

/// Components of a flutter eigenvector below this magnitude (the largest being 1) are left out
/// of the text report (not of the JSON, the CSV or the F06).
const EIGENVECTOR_TEXT_FLOOR: f64 = 0.01;

/// The flutter eigenvectors, one line per crossing: each coordinate's magnitude and phase.
fn eigenvector_lines(text: &mut String, vectors: &[FlutterEigenvector]) -> std::fmt::Result {
    if vectors.is_empty() {
        return Ok(());
    }
    writeln!(
        text,
        "flutter eigenvectors (largest component 1.0; magnitude/phase in degrees, components \
         below {EIGENVECTOR_TEXT_FLOOR} left out):"
    )?;
    for e in vectors {
        write!(text, "  U = {:.8}  mode {}:", e.point.speed, e.point.mode)?;
        for c in e
            .components
            .iter()
            .filter(|c| c.magnitude >= EIGENVECTOR_TEXT_FLOOR)
        {
            write!(
                text,
                "  {} {:.6}/{:.2}",
                c.coordinate, c.magnitude, c.phase_deg
            )?;
        }
        writeln!(text)?;
    }
    Ok(())
}

/// A number with at most six decimals and no trailing zeros (`196.405847`, `10`).
fn short(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}
