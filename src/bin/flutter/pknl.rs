//! `flutter --method pk` at matched (density, Mach, velocity) points, as Nastran's PKNL: from
//! `--points FILE` or from the deck's FLUTTER card with method PKNL. Each point is a p-k
//! solution at its own density and speed with the QHH records of its own Mach number (a Mach
//! number not in the records is refused: they are not interpolated in Mach).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{anyhow, Context};
use serde_json::json;

use fluttersim::flutter::pknl::{solve_points, validate_points, Crossing, PknlOutcome, PknlSolver};
use fluttersim::io::f06::{
    flutter_eigenvectors_each, flutter_summary_matched, F06Condition, MatchedCondition,
};
use fluttersim::stability::eigenvector::{self, FlutterEigenvector};
use fluttersim::stability::{FlutterPoint, ModeTable};
use fluttersim::{log, plot, Model};

use super::{Args, Method};

pub(crate) use fluttersim::flutter::pknl::Triplet;

/// The matched points of this run, if it is one: `--points FILE`, or the deck's PKNL card with
/// `--method pk` and neither `--speeds` nor `--mach`/`--altitudes`.
pub(crate) fn points(args: &Args, model: &Model) -> anyhow::Result<Option<(Vec<Triplet>, String)>> {
    if let Some(path) = &args.points {
        let pts = read_points(path)?;
        return Ok(Some((pts, format!("--points {}", path.display()))));
    }
    if args.method != Method::Pk
        || args.speeds.is_some()
        || args.mach.is_some()
        || args.altitudes.is_some()
    {
        return Ok(None);
    }
    let Some(n) = model.nastran() else {
        return Ok(None);
    };
    let Some(f) = n.flutter.as_ref().filter(|f| f.method.matched()) else {
        return Ok(None);
    };
    let pts = (0..f.velocities.len())
        .map(|i| Triplet {
            density: f.density_ratios[i] * n.rhoref,
            mach: f.machs[i],
            velocity: f.velocities[i].abs(),
        })
        .collect();
    Ok(Some((
        pts,
        format!(
            "FLUTTER {} ({}) of {}",
            f.sid,
            f.method.name(),
            n.bdf.display()
        ),
    )))
}

/// A `--points` file: CSV with a header naming `density`, `mach` and `velocity` (any order,
/// `#` comments), or JSON: `[{"density": .., "mach": .., "velocity": ..}, ...]` or
/// `{"points": [...]}`; every point checked ([`validate_points`]).
pub(crate) fn read_points(path: &Path) -> anyhow::Result<Vec<Triplet>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("--points {}: cannot read it", path.display()))?;
    let at = |what: String| anyhow!("--points {}: {what}", path.display());
    let is_json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let points = if is_json {
        points_of_json(&text).map_err(at)?
    } else {
        points_of_csv(&text).map_err(at)?
    };
    validate_points(&points).map_err(|e| at(e.to_string()))?;
    Ok(points)
}

/// The points of a JSON `--points` file (what is wrong, if anything).
fn points_of_json(text: &str) -> Result<Vec<Triplet>, String> {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Raw {
        density: f64,
        mach: f64,
        velocity: f64,
    }
    #[derive(serde::Deserialize)]
    #[serde(untagged)]
    enum File {
        List(Vec<Raw>),
        Object { points: Vec<Raw> },
    }
    let file: File = serde_json::from_str(text).map_err(|e| {
        format!(
            "{e}: expected [{{\"density\": RHO, \"mach\": M, \"velocity\": V}}, ...] or \
             {{\"points\": [...]}}"
        )
    })?;
    let (File::List(raw) | File::Object { points: raw }) = file;
    Ok(raw
        .into_iter()
        .map(|r| Triplet {
            density: r.density,
            mach: r.mach,
            velocity: r.velocity,
        })
        .collect())
}

/// The points of a CSV `--points` file (what is wrong, if anything, with its line).
fn points_of_csv(text: &str) -> Result<Vec<Triplet>, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.split('#').next().unwrap_or("").trim()))
        .filter(|(_, l)| !l.is_empty());
    let (hline, header) = lines
        .next()
        .ok_or_else(|| "empty: expected a header density,mach,velocity and rows".to_string())?;
    let names: Vec<String> = header.split(',').map(|s| s.trim().to_lowercase()).collect();
    let col = |name: &str| {
        names.iter().position(|n| n == name).ok_or_else(|| {
            format!(
                "line {hline}: header {header:?} has no column {name:?}: expected the columns \
                 density, mach and velocity"
            )
        })
    };
    let (cd, cm, cv) = (col("density")?, col("mach")?, col("velocity")?);
    let mut out = Vec::new();
    for (n, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != names.len() {
            return Err(format!(
                "line {n}: {} values: expected {} (as the header)",
                cells.len(),
                names.len()
            ));
        }
        let num = |c: usize| {
            cells[c]
                .parse::<f64>()
                .map_err(|_| format!("line {n}: {} = {:?}: expected a number", names[c], cells[c]))
        };
        out.push(Triplet {
            density: num(cd)?,
            mach: num(cm)?,
            velocity: num(cv)?,
        });
    }
    Ok(out)
}

/// Options that do not apply to matched points, refused.
fn check_args(args: &Args) -> anyhow::Result<()> {
    if args.method != Method::Pk {
        return Err(anyhow!(
            "matched (density, Mach, velocity) points are solved by p-k, as Nastran's PKNL: \
             add --method pk"
        ));
    }
    for (given, name) in [
        (args.speeds.is_some(), "--speeds"),
        (args.density.is_some(), "--density"),
        (args.altitude.is_some(), "--altitude"),
        (args.speed_as != super::SpeedAsArg::Tas, "--speed-as"),
        (args.mach.is_some(), "--mach"),
        (args.altitudes.is_some(), "--altitudes"),
        (args.mcap.is_some(), "--mcap"),
        (args.g_limit.is_some(), "--g-limit"),
        (args.k_range.is_some(), "--k-range"),
        (args.lags.is_some(), "--lags"),
    ] {
        if given {
            return Err(anyhow!(
                "{name} does not apply to matched (density, Mach, velocity) points (--points or \
                 the deck's PKNL card give the density and speed of each point)"
            ));
        }
    }
    Ok(())
}

pub(crate) fn run(
    args: &Args,
    model: &Model,
    points: Vec<Triplet>,
    source: String,
    mut warnings: Vec<String>,
) -> anyhow::Result<()> {
    check_args(args)?;
    let mach_free = model.op4_machs().is_none();
    if mach_free {
        warnings.push(
            "the model's Q(k) are not OP4 records of several Mach numbers: the points' Mach \
             numbers label them only"
                .into(),
        );
    }
    let mut solver = PknlSolver::new(
        model.system().clone(),
        model.op4_machs().map_or(0.0, |m| m.0),
        mach_free,
        args.pk_form.form(),
        Box::new(|mach| Ok(model.at_mach(mach)?.system().clone())),
    );
    let outcome = solve_points(&mut solver, &points)?;
    warnings.extend(outcome.warnings.iter().cloned());
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let rhoref = reference_density(model);
    let conditions: Vec<F06Condition> = outcome
        .conditions
        .iter()
        .map(|c| F06Condition {
            semichord: c.semichord,
            mach: c.mach,
            density_ratio: c.density / rhoref,
        })
        .collect();
    let written = write_outputs(
        args,
        model,
        &points,
        &outcome.table,
        &outcome.flutter,
        &outcome.eigenvectors,
        &conditions,
    );
    let text = if args.json {
        serde_json::to_string_pretty(&json_report(
            args, model, &source, &points, &outcome, &warnings,
        ))? + "\n"
    } else {
        text_report(
            model,
            &source,
            &points,
            &outcome.table,
            &outcome.crossings,
            &outcome.eigenvectors,
        )?
    };
    fluttersim::cli::emit(&text)?;
    written
}

/// `--json`: every point's modes, the crossings and their eigenvectors.
fn json_report(
    args: &Args,
    model: &Model,
    source: &str,
    points: &[Triplet],
    o: &PknlOutcome,
    warnings: &[String],
) -> serde_json::Value {
    let (table, ks, names) = (&o.table, &o.ks, &o.table.names);
    let rows: Vec<serde_json::Value> = points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            json!({
                "density": p.density, "mach": p.mach, "velocity": p.velocity,
                "modes": (0..names.len()).map(|j| json!({
                    "name": names[j], "frequency": table.frequency(i, j),
                    "damping": table.damping(i, j), "g": table.g_nastran(i, j),
                    "k": ks[i][j],
                    "re": table.eigenvalues[i][j].re, "im": table.eigenvalues[i][j].im,
                })).collect::<Vec<_>>(),
            })
        })
        .collect();
    json!({
        "model": model.name(),
        "method": "pk",
        "pk_form": args.pk_form.form().name(),
        "matched_points": source,
        "points": rows,
        "flutter": o.crossings,
        "flutter_eigenvectors": o.eigenvectors,
        "warnings": warnings,
    })
}

/// The density an F06's DENSITY RATIO refers to: the deck's RHOREF, else the model file's.
pub(crate) fn reference_density(model: &Model) -> f64 {
    model
        .nastran()
        .map_or(model.system().density(), |n| n.rhoref)
}

fn text_report(
    model: &Model,
    source: &str,
    points: &[Triplet],
    table: &ModeTable,
    crossings: &[Crossing],
    eigenvectors: &[FlutterEigenvector],
) -> anyhow::Result<String> {
    let units = model.system().units();
    let mut t = String::new();
    writeln!(t, "model   {} ({})", model.name(), model.path().display())?;
    writeln!(
        t,
        "method  pk at matched (density, Mach, velocity) points: {source}"
    )?;
    write!(
        t,
        "\n{:>5} {:>12} {:>7} {:>10}",
        "point", "density", "Mach", "velocity"
    )?;
    for n in &table.names {
        write!(
            t,
            "  {:>12} {:>10}",
            format!("{n} f {}", units.frequency()),
            "zeta"
        )?;
    }
    writeln!(t)?;
    for (i, p) in points.iter().enumerate() {
        write!(
            t,
            "{:>5} {:>12.6e} {:>7.4} {:>10.4}",
            i + 1,
            p.density,
            p.mach,
            p.velocity
        )?;
        for j in 0..table.names.len() {
            write!(
                t,
                "  {:>12.5} {:>10.5}",
                table.frequency(i, j),
                table.damping(i, j)
            )?;
        }
        writeln!(t)?;
    }
    writeln!(t, "\nflutter (damping changes sign between points):")?;
    if crossings.is_empty() {
        writeln!(t, "  none")?;
    }
    for c in crossings {
        writeln!(
            t,
            "  between points {} and {}: V = {:.8} {}, density {:.6e}, Mach {:.4}, omega = \
             {:.8} {}, k = {:.6}, mode {}{} ({})",
            c.between[0],
            c.between[1],
            c.velocity,
            units.speed(),
            c.density,
            c.mach,
            c.frequency,
            units.frequency(),
            c.reduced_frequency,
            c.mode,
            if c.onset {
                "  becomes unstable"
            } else {
                "  becomes stable again"
            },
            c.refined
        )?;
    }
    super::eigenvector_lines(&mut t, eigenvectors)?;
    Ok(t)
}

/// --vg (the V-g CSV with each row's density and Mach number first), --plot, --f06 (the
/// PKNL layout, then a page per flutter eigenvector, each with its condition) and
/// --eigenvectors of matched points (`table` has a row per point), all or none.
pub(crate) fn write_outputs(
    args: &Args,
    model: &Model,
    points: &[Triplet],
    table: &ModeTable,
    flutter: &[FlutterPoint],
    eigenvectors: &[FlutterEigenvector],
    conditions: &[F06Condition],
) -> anyhow::Result<()> {
    let system = model.system();
    let mut outputs = fluttersim::cli::Outputs::new();
    if let Some(path) = &args.vg {
        let csv = table.to_csv();
        let mut lines = csv.lines();
        let mut s = format!("point,density,mach,{}\n", lines.next().unwrap_or(""));
        let n = table.names.len();
        for (r, line) in lines.enumerate() {
            let p = points[r / n];
            s.push_str(&format!("{},{},{},{line}\n", r / n + 1, p.density, p.mach));
        }
        let tmp = outputs.stage(path)?;
        log::write_atomically(&tmp, s.as_bytes())
            .with_context(|| format!("writing the V-g table {}", path.display()))?;
    }
    if let Some(path) = &args.plot {
        let tmp = outputs.stage(path)?;
        plot::vg_plot(
            &tmp,
            model.name(),
            &format!("{}, matched points", args.method.name()),
            table,
            flutter,
            &[],
            &plot::VgOptions {
                damping: args.damping.into(),
                g_limit: None,
                speed_label: format!("velocity of the point ({})", system.units().speed()),
                dive_speed: model.dive_speed(),
                all_modes: args.plot_all_modes,
            },
        )
        .with_context(|| format!("drawing {}", path.display()))?;
    }
    if let Some(path) = &args.f06 {
        let condition = MatchedCondition {
            semichord: system.semichord(),
            densities: points.iter().map(|p| p.density).collect(),
            machs: points.iter().map(|p| p.mach).collect(),
        };
        let tmp = outputs.stage(path)?;
        let computed_by = format!("{} at matched points", args.computed_by());
        let text = flutter_summary_matched(table, model.name(), &computed_by, &condition)
            + &flutter_eigenvectors_each(eigenvectors, &table.names, conditions);
        log::write_atomically(&tmp, text.as_bytes())
            .with_context(|| format!("writing the flutter summary {}", path.display()))?;
    }
    if let Some(path) = &args.eigenvectors {
        let tmp = outputs.stage(path)?;
        log::write_atomically(&tmp, eigenvector::to_csv(eigenvectors).as_bytes())
            .with_context(|| format!("writing the flutter eigenvectors {}", path.display()))?;
    }
    outputs.commit()?;
    Ok(())
}
