//! `flutter --mach M --altitudes A:B:STEP`: matched points (ISA density and the speed M·a(h)
//! at each altitude, as Nastran's PKNL pairs them) and the matched flutter altitude.

use std::fmt::Write as _;

use anyhow::{anyhow, Context};
use serde_json::json;

use fluttersim::flutter::matched::{
    matched_table, AltitudePoint as Point, MatchedPoints, MatchedSweep,
};
use fluttersim::flutter::FlutterError;
use fluttersim::io::f06::F06Condition;
use fluttersim::stability::FlutterPoint;
use fluttersim::{Model, SpeedRange};

use super::{Args, Method};

/// The matched points of a run and how the binary names them.
struct Matched<'a> {
    model: &'a Model,
    method: Method,
    mach: f64,
    points: MatchedPoints<'a>,
}

impl Matched<'_> {
    fn fit(&self) -> Option<&fluttersim::case::LinearModel> {
        match self.points.sweep {
            MatchedSweep::StateSpace(f) => Some(f),
            MatchedSweep::Pk(_) => None,
        }
    }
}

pub(crate) fn run(args: &Args, model: &Model) -> anyhow::Result<()> {
    let (mach, text) = check_args(args)?;
    let altitudes = parse_altitudes(text)?;
    let grid = match &args.speeds {
        Some(t) => SpeedRange::parse(t)
            .map_err(|(f, v, e)| anyhow!("--speeds: {f} = {v}: expected {e}"))?,
        None => model.sweep(),
    };
    let fit = match args.method {
        Method::Statespace => {
            let mut spec = model.rfa().clone();
            if let Some(n) = args.lags {
                spec.set_lags(n).context("--lags")?;
            }
            // Verified over the grid swept (as the plain sweep is).
            Some(
                fluttersim::case::Case::new(model.system(), spec, grid.speeds())?
                    .fit(false)
                    .context("the linear model")?,
            )
        }
        _ => None,
    };
    let m = Matched {
        model,
        method: args.method,
        mach,
        points: MatchedPoints {
            system: model.system(),
            sweep: match &fit {
                Some(f) => MatchedSweep::StateSpace(f),
                None => MatchedSweep::Pk(args.pk_form.form()),
            },
            mach,
            grid: grid.speeds(),
        },
    };
    let points: Vec<Point> = altitudes
        .iter()
        .map(|&h| m.points.at(h))
        .collect::<Result<_, _>>()
        .map_err(cli_error)?;
    let crossing = m.points.matched_flutter(&points).map_err(cli_error)?;
    let warnings = warnings(&m, &points);
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let eigenvectors = match &crossing {
        Some((p, f)) => m.points.eigenvectors(p, f)?,
        None => Vec::new(),
    };
    let written = write_outputs(args, &m, &points, crossing.as_ref(), &eigenvectors);
    let text = if args.json {
        let mut report = json_report(&m, &points, crossing.as_ref(), &warnings);
        report["flutter_eigenvectors"] = json!(eigenvectors);
        serde_json::to_string_pretty(&report)? + "\n"
    } else {
        let mut text = text_report(&m, &points, crossing.as_ref())?;
        super::eigenvector_lines(&mut text, &eigenvectors)?;
        text
    };
    fluttersim::cli::emit(&text)?;
    written?;
    Ok(())
}

/// The library's error in the words of the options: the altitude is `--altitudes`'s, the Mach
/// number `--mach`'s, and a speed grid that ends too low is `--speeds`'.
fn cli_error(e: FlutterError) -> anyhow::Error {
    match e {
        FlutterError::Altitude { altitude, unit } => anyhow!(
            "--altitudes: {altitude}: expected 0 to 20 km in the model's length unit ({unit})"
        ),
        FlutterError::Mach { error } => anyhow!("--mach: {error}"),
        FlutterError::MatchedBracket { altitude } => anyhow!(
            "refining the matched flutter point: at h = {altitude} the sweep neither flutters \
             below M·a(h) nor reaches it; give --speeds up to a higher speed"
        ),
        other => other.into(),
    }
}

/// The fit's own warnings and its check against p-k (at the model's density) first, then each
/// altitude's.
fn warnings(m: &Matched, points: &[Point]) -> Vec<String> {
    m.fit()
        .into_iter()
        .flat_map(|f| {
            f.fit
                .report
                .warnings
                .iter()
                .map(ToString::to_string)
                .chain(f.trust.warnings.iter().cloned())
        })
        .chain(points.iter().flat_map(|p| {
            p.warnings
                .iter()
                .map(move |w| format!("at h = {}: {w}", p.altitude))
        }))
        .collect()
}

/// --vg, --plot, --f06, --eigenvectors: a row per altitude at its matched speed (Nastran's
/// PKNL layout), the matched flutter point and its eigenvector.
fn write_outputs(
    args: &Args,
    m: &Matched,
    points: &[Point],
    crossing: Option<&(Point, FlutterPoint)>,
    eigenvectors: &[fluttersim::stability::eigenvector::FlutterEigenvector],
) -> anyhow::Result<()> {
    let triplets: Vec<super::pknl::Triplet> = points
        .iter()
        .map(|p| super::pknl::Triplet {
            density: p.density,
            mach: m.mach,
            velocity: p.tas,
        })
        .collect();
    let flutter: Vec<FlutterPoint> = crossing
        .iter()
        .map(|(p, f)| FlutterPoint {
            speed: p.tas,
            ..f.clone()
        })
        .collect();
    let conditions = vec![
        F06Condition {
            semichord: m.model.system().semichord(),
            mach: m.mach,
            density_ratio: crossing.map_or(1.0, |(p, _)| p.density
                / super::pknl::reference_density(m.model)),
        };
        eigenvectors.len()
    ];
    super::pknl::write_outputs(
        args,
        m.model,
        &triplets,
        &matched_table(points),
        &flutter,
        eigenvectors,
        &conditions,
    )
}

/// `--mach` and `--altitudes`, which go together, and the options that do not apply to
/// matched points refused.
fn check_args(args: &Args) -> anyhow::Result<(f64, &str)> {
    let (Some(mach), Some(text)) = (args.mach, &args.altitudes) else {
        return Err(anyhow!(
            "--mach and --altitudes go together: matched points at Mach M over altitudes \
             START:STOP:STEP"
        ));
    };
    if !(mach.is_finite() && mach > 0.0) {
        return Err(anyhow!("--mach {mach}: expected a Mach number > 0"));
    }
    for (given, name) in [
        (args.altitude.is_some(), "--altitude"),
        (args.density.is_some(), "--density"),
        (args.speed_as != super::SpeedAsArg::Tas, "--speed-as"),
        (args.mcap.is_some(), "--mcap"),
        (args.g_limit.is_some(), "--g-limit"),
        (args.points.is_some(), "--points"),
        (args.k_range.is_some(), "--k-range"),
    ] {
        if given {
            return Err(anyhow!(
                "{name} does not apply to matched points (--mach with --altitudes sets the \
                 density and speed of each point)"
            ));
        }
    }
    if args.method == Method::Determinant {
        return Err(anyhow!(
            "matched points need a speed sweep at each altitude: use --method statespace or pk"
        ));
    }
    Ok((mach, text))
}

/// `--json`: every altitude's point and the matched flutter point.
fn json_report(
    m: &Matched,
    points: &[Point],
    crossing: Option<&(Point, FlutterPoint)>,
    warnings: &[String],
) -> serde_json::Value {
    let forms = |p: &Point| m.points.air(p.altitude, p.density).forms(p.tas);
    let rows: Vec<serde_json::Value> = points
        .iter()
        .map(|p| {
            let i = p.row();
            json!({
                "altitude": p.altitude, "density": p.density, "speed_forms": forms(p),
                "modes": (0..p.table.names.len()).map(|j| json!({
                    "name": p.table.names[j], "frequency": p.table.frequency(i, j),
                    "damping": p.table.damping(i, j), "g": p.table.g_nastran(i, j),
                })).collect::<Vec<_>>(),
                "flutter_speed": p.flutter.as_ref().map(|f| f.speed),
                "margin": p.margin(),
            })
        })
        .collect();
    json!({
        "model": m.model.name(),
        "method": m.method.name(),
        "mach": m.mach,
        "points": rows,
        "rfa": m.fit().map(|f| json!({
            "method": f.fit.realization.method(), "gammas": f.fit.realization.lags(),
            "aero_states": f.fit.realization.aero_states(),
            "max_rel_error": f.fit.report.max_rel_error,
            "worst_element": f.fit.report.worst_element, "worst_k": f.fit.report.worst_k,
            "warnings": f.fit.report.warnings,
        })),
        "trust": m.fit().map(|f| &f.trust),
        "warnings": warnings,
        "matched_flutter": crossing.as_ref().map(|(p, f)| json!({
            "altitude": p.altitude, "density": p.density, "speed_forms": forms(p),
            "frequency": f.frequency, "mode": f.mode,
        })),
    })
}

/// The text report: a row per altitude and the matched flutter point.
fn text_report(
    m: &Matched,
    points: &[Point],
    crossing: Option<&(Point, FlutterPoint)>,
) -> anyhow::Result<String> {
    let (model, mach) = (m.model, m.mach);
    let units = model.system().units();
    let forms = |p: &Point| m.points.air(p.altitude, p.density).forms(p.tas);
    let mut t = String::new();
    writeln!(t, "model   {} ({})", model.name(), model.path().display())?;
    writeln!(t, "method  {}", m.method.name())?;
    if let Some(f) = m.fit() {
        writeln!(t, "rfa     {}", f.fit.summary())?;
        writeln!(t, "check   {} (at the model's density)", f.trust.summary())?;
    }
    writeln!(
        t,
        "matched points at Mach {mach}: ISA density and TAS = M·a(h) at each altitude \
         (incompressible aerodynamics: the Mach number fixes the speed only)"
    )?;
    write!(
        t,
        "\n{:>10} {:>12} {:>10} {:>10}",
        format!("h ({})", units.length()),
        "density",
        "TAS",
        "KEAS"
    )?;
    if let Some(p) = points.first() {
        for n in &p.table.names {
            write!(t, "  {:>12} {:>9}", format!("{n} f"), "zeta")?;
        }
    }
    writeln!(t, "  {:>10} {:>8}", "U_F(h)", "margin")?;
    for p in points {
        let i = p.row();
        write!(
            t,
            "{:>10.1} {:>12.6e} {:>10.4} {:>10.3}",
            p.altitude,
            p.density,
            p.tas,
            forms(p).keas.unwrap_or(f64::NAN)
        )?;
        for j in 0..p.table.names.len() {
            write!(
                t,
                "  {:>12.5} {:>9.5}",
                p.table.frequency(i, j),
                p.table.damping(i, j)
            )?;
        }
        match (&p.flutter, p.margin()) {
            (Some(f), Some(g)) => writeln!(t, "  {:>10.4} {:>+7.1}%", f.speed, 100.0 * g)?,
            _ => writeln!(t, "  {:>10} {:>8}", "none", "")?,
        }
    }
    match crossing {
        Some((p, f)) => writeln!(
            t,
            "\nmatched flutter at h = {:.2} {}: TAS {:.4} {} ({}), omega = {:.6} {}, mode {}",
            p.altitude,
            units.length(),
            p.tas,
            units.speed(),
            forms(p),
            f.frequency,
            units.frequency(),
            f.mode
        )?,
        None => writeln!(
            t,
            "\nmatched flutter: none in these altitudes (the margin keeps its sign)"
        )?,
    }
    Ok(t)
}

/// Most matched points a `--altitudes` range may give.
const MAX_ALTITUDES: usize = 10_000;

/// `START:STOP:STEP` with 0 ≤ START < STOP and STEP > 0 (STOP included when on the grid).
fn parse_altitudes(text: &str) -> anyhow::Result<Vec<f64>> {
    let bad = || {
        anyhow!(
            "--altitudes {text:?}: expected START:STOP:STEP, three numbers with 0 <= START < STOP \
             and STEP > 0 giving at most {MAX_ALTITUDES} altitudes"
        )
    };
    let v: Vec<f64> = text
        .split(':')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    let [a, b, step] = v[..] else {
        return Err(bad());
    };
    if !(a.is_finite() && b.is_finite() && step.is_finite() && 0.0 <= a && a < b && step > 0.0) {
        return Err(bad());
    }
    let n = ((b - a) / step + 1e-9).floor() + 1.0;
    if n > MAX_ALTITUDES as f64 {
        return Err(bad());
    }
    Ok((0..n as usize).map(|i| a + i as f64 * step).collect())
}
