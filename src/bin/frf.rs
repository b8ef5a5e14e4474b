//! `frf`: frequency response with exact Theodorsen aerodynamics against the RFA model, and the
//! impulse response by inverse FFT logged to MCAP on the topics of `simulate`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{anyhow, Context};
use clap::Parser;
use serde_json::json;

use fluttersim::case::LinearModel;
use fluttersim::frf::{
    align_phase_deg, exact_frf_table, fft_points, impulse_response_fft, resonances,
    unwrapped_phase_deg, FftImpulse, RfaFrf,
};
use fluttersim::job::InputKind;
use fluttersim::linalg::eigenvalues_real;
use fluttersim::log::{common_metadata, write_atomically, McapRecorder, RecorderOptions};
use fluttersim::sim::{Recorder, Sample};
use fluttersim::statespace::StateSpace;
use fluttersim::system::Visual;
use fluttersim::{job, plot, scene, Model};

/// Frequency response (exact Theodorsen and RFA) and the impulse response by inverse FFT.
#[derive(Debug, Parser)]
#[command(version, allow_negative_numbers = true)]
struct Args {
    /// Airspeed (model units); must be below the first instability.
    #[arg(long)]
    speed: f64,
    /// Model file (JSON, see docs/model-files.md).
    #[arg(long, default_value = fluttersim::DEFAULT_MODEL)]
    model: PathBuf,
    /// Impulse of the logged response: impulse-plunge | impulse-pitch (a section), or
    /// impulse:NAME on an input or mode [default: the first input].
    #[arg(long)]
    input: Option<String>,
    /// Length of the logged impulse response (s) [default: 5, or 20 periods of the slowest mode].
    #[arg(long)]
    duration: Option<f64>,
    /// Time step of the impulse response (s); the FFT resolves frequencies up to π/dt
    /// [default: 0.001, between 1/1000 and 1/50 of the fastest mode's period].
    #[arg(long)]
    dt: Option<f64>,
    /// Highest frequency of the FRF table and plot (rad/s; default 2.5 × the highest in-air
    /// frequency).
    #[arg(long)]
    omega_max: Option<f64>,
    /// Frequencies in the FRF table and plot.
    #[arg(long, default_value_t = 2000)]
    points: usize,
    /// MCAP output for the FFT impulse response (default `logs/<model>_<speed>_fft.mcap`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// FRF table: omega, then |G| and phase (deg) of every output/input pair (a section's h/F,
    /// h/M, theta/F, theta/M), exact and RFA.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Magnitude and phase plots of the FRFs against frequency in Hz, exact and RFA overlaid
    /// (SVG; magnitude log–log, phase within ±180°).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Draw the phases of --plot unwrapped along the frequency (no 360° jumps) instead of
    /// within ±180°.
    #[arg(long)]
    unwrap_phase: bool,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    fluttersim::cli::exit(run(Args::parse()))
}

/// Output/input pairs shown when a model has more than this many (the rest: each output from
/// the impulse's input).
const MAX_PAIRS: usize = 16;

fn run(args: Args) -> anyhow::Result<()> {
    check_args(&args)?;
    let model = fluttersim::cli::load_model(&args.model)?;
    let system = model.system();
    let speed = args.speed;
    let io = system.io();
    let (kind, input) = impulse_input(&model, args.input.as_deref())?;
    let at = LinearAt::new(&model, &args, input)?;
    // The FRF tables and the impulse response are independent: side by side (each computed
    // alone, so the results are those of one thread; the tables' error is reported first).
    let (tables, fft) = fluttersim::parallel::join(
        || Tables::new(&args, system, &at, input),
        || impulse_response_fft(system, speed, input, at.duration, at.dt, at.sigma),
    );
    let tables = tables?;
    let fft = fft.context("impulse response by inverse FFT")?;
    let LinearAt {
        fitted,
        modes,
        ss,
        sigma,
        duration,
        dt,
    } = at;
    let fit = &fitted.fit;

    let out = log_path(&args, &model, &kind)?;
    // The log, the CSV and the plot are staged and renamed together at the end: one that
    // fails leaves none of the others behind.
    let mut outputs = fluttersim::cli::Outputs::new();
    let settings = fft_settings(speed, &kind, dt, duration, fft.points);
    let summary = write_fft_log(
        &outputs.stage(&out)?,
        &common_metadata(&model.info(), settings),
        &ss,
        &fft,
        system,
    )?;

    let (peaks, other_maxima) = peaks(&tables.omegas, &tables.pairs, &tables.exact, &modes)?;
    let impulses = load_impulses(&ss, &fft, io);
    stage_tables(&args, &mut outputs, &model, &fitted, &tables)?;
    let layout = fluttersim::cli::stage_layout(
        &mut outputs,
        &out,
        fluttersim::log::layout::Template::of(system.visual()),
        &summary.topics,
        &[],
    )?;
    outputs.commit()?;
    let fit_warnings = fit.report.warnings.iter().map(ToString::to_string);
    for w in fit_warnings.chain(fitted.trust.warnings.iter().cloned()) {
        eprintln!("warning: {w}");
    }
    let results = Results {
        speed,
        sigma,
        modes,
        fft_points: fft.points,
        record_s: fft.points as f64 * fft.dt_s,
        impulses,
        peaks,
        other_maxima,
        out,
        messages: summary.messages,
        layout,
    };
    let text = if args.json {
        serde_json::to_string_pretty(&json_report(&model, &fitted, &results))? + "\n"
    } else {
        text_report(&model, &fitted, &results)?
    };
    fluttersim::cli::emit(&text)?;
    Ok(())
}

/// The log's path: `--out`, or the simulate log's default name with `_fft` before `.mcap`.
fn log_path(args: &Args, model: &Model, kind: &InputKind) -> anyhow::Result<PathBuf> {
    fluttersim::cli::output_path(
        args.out.as_deref(),
        PathBuf::from(format!(
            "{}_fft.mcap",
            job::default_log_path(model, args.speed, &kind.name())
                .with_extension("")
                .display()
        )),
    )
    .map_err(Into::into)
}

/// The loads' impulse c·δ(t) at t = 0 (the apparent-mass reaction), beside the samples, by
/// name.
fn load_impulses(ss: &StateSpace, fft: &FftImpulse, io: &fluttersim::system::IoMaps) -> JsonMap {
    ss.outputs()
        .iter()
        .zip(&fft.impulses)
        .filter(|(o, _)| io.loads().iter().any(|l| l.name == o.name))
        .map(|(o, c)| (o.name.clone(), json!(c)))
        .collect()
}

/// The linear model at the speed: the verified fit, the modes there, the state space, its
/// largest real part and the FFT's duration and step (checked before anything else is
/// computed).
struct LinearAt {
    fitted: LinearModel,
    modes: Vec<job::CriticalMode>,
    ss: StateSpace,
    sigma: f64,
    duration: f64,
    dt: f64,
}

impl LinearAt {
    fn new(model: &Model, args: &Args, input: usize) -> anyhow::Result<Self> {
        let system = model.system();
        let speed = args.speed;
        let fitted = model.case()?.fit(false).context("the linear model")?;
        let modes = job::modes_at(system, &fitted.fit.realization, speed)
            .context("eigenvalues at the speed")?;
        // The one time-domain model ([`fluttersim::case`]), as in `simulate` and `export`.
        let ss = fitted.state_space(system, speed)?;
        let sigma = eigenvalues_real(ss.a(), || format!("the state-space model at U = {speed}"))?
            .iter()
            .map(|z| z.re)
            .fold(f64::NEG_INFINITY, f64::max);
        // The FFT's settings are checked before the FRF tables are computed.
        let (dd, dt) = job::default_timing(&modes);
        let (duration, dt) = (args.duration.unwrap_or(dd), args.dt.unwrap_or(dt));
        fft_points(system, speed, input, duration, dt, sigma)
            .context("impulse response by inverse FFT")?;
        Ok(Self {
            fitted,
            modes,
            ss,
            sigma,
            duration,
            dt,
        })
    }
}

/// The FRF tables: the frequencies, the pairs shown (indexing the compact tables) with their
/// units, and the exact and RFA FRFs of those pairs at each frequency.
struct Tables {
    omegas: Vec<f64>,
    pairs: Pairs,
    units: Vec<String>,
    /// Whether each pair's output is physical (has a unit).
    plot_units: Vec<bool>,
    exact: Vec<nalgebra::DMatrix<num_complex::Complex64>>,
    rfa: Vec<nalgebra::DMatrix<num_complex::Complex64>>,
}

impl Tables {
    fn new(
        args: &Args,
        system: &fluttersim::system::AeroelasticSystem,
        at: &LinearAt,
        input: usize,
    ) -> anyhow::Result<Self> {
        let (speed, io) = (args.speed, system.io());
        let omega_max = args.omega_max.unwrap_or_else(|| {
            2.5 * at
                .modes
                .iter()
                .map(|m| m.frequency)
                .fold(0.0, f64::max)
                .max(1e-9)
        });
        let omegas: Vec<f64> = (0..args.points)
            .map(|i| omega_max * i as f64 / (args.points - 1) as f64)
            .collect();
        // Only the entries of the pairs shown are computed (a 50-mode wing has 50 × 52 entries,
        // of which 54 are shown): `pairs` indexes the compact tables, `units` were taken before.
        let pairs = frf_pairs(io, input);
        let units: Vec<String> = pairs
            .iter()
            .map(|(_, r, c)| frf_unit(&io.outputs()[*r].unit, &io.inputs()[*c].unit))
            .collect();
        let plot_units: Vec<bool> = pairs
            .iter()
            .map(|(_, r, _)| !io.outputs()[*r].unit.is_empty())
            .collect();
        let (rows, cols, pairs) = compact(pairs);
        let exact = exact_frf_table(system, speed, &omegas, &rows, &cols)?;
        let rfa_model = RfaFrf::selected(&at.ss, rows, cols);
        let rfa: Vec<_> = omegas
            .iter()
            .map(|&w| rfa_model.at(w))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            omegas,
            pairs,
            units,
            plot_units,
            exact,
            rfa,
        })
    }
}

/// The log's settings metadata.
fn fft_settings(
    speed: f64,
    kind: &InputKind,
    dt: f64,
    duration: f64,
    points: usize,
) -> BTreeMap<String, String> {
    let mut settings = BTreeMap::new();
    settings.insert("speed".to_string(), speed.to_string());
    settings.insert(
        "method".to_string(),
        "inverse FFT of the exact FRF".to_string(),
    );
    settings.insert("input".to_string(), kind.name());
    settings.insert("dt_s".to_string(), dt.to_string());
    settings.insert("duration_s".to_string(), duration.to_string());
    settings.insert("fft_points".to_string(), points.to_string());
    settings
}

/// `--csv` and `--plot`, staged in `outputs`.
fn stage_tables(
    args: &Args,
    outputs: &mut fluttersim::cli::Outputs,
    model: &Model,
    fitted: &LinearModel,
    t: &Tables,
) -> anyhow::Result<()> {
    let speed = args.speed;
    let fit = &fitted.fit;
    let (omegas, pairs, units, plot_units) = (&t.omegas, &t.pairs, &t.units, &t.plot_units);
    let (exact, rfa) = (&t.exact, &t.rfa);
    if let Some(path) = &args.csv {
        let s = csv_table(omegas, pairs, exact, rfa)?;
        let tmp = outputs.stage(path)?;
        write_atomically(&tmp, s.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &args.plot {
        let title = format!(
            "{} at U = {speed}: FRF, exact and {}-lag RFA",
            model.name(),
            fit.realization.n_lags()
        );
        let tmp = outputs.stage(path)?;
        // The physical outputs (with a unit) first, the modal coordinates after them.
        let mut order: Vec<usize> = (0..pairs.len()).collect();
        order.sort_by_key(|&i| !plot_units[i]);
        let shown: Vec<_> = order.iter().map(|&i| pairs[i].clone()).collect();
        let shown_units: Vec<String> = order.iter().map(|&i| units[i].clone()).collect();
        plot::frf_plot(
            &tmp,
            &title,
            omegas,
            &shown,
            &shown_units,
            exact,
            rfa,
            if args.unwrap_phase {
                plot::PhaseDisplay::Unwrapped
            } else {
                plot::PhaseDisplay::Wrapped
            },
        )
        .with_context(|| format!("drawing {}", path.display()))?;
    }
    Ok(())
}

/// The options checked before the model is read.
fn check_args(args: &Args) -> anyhow::Result<()> {
    let speed = args.speed;
    if !(speed.is_finite() && speed > 0.0) {
        return Err(anyhow!(
            "--speed {speed}: expected a finite airspeed > 0 (model units)"
        ));
    }
    if !(2..=1_000_000).contains(&args.points) {
        return Err(anyhow!(
            "--points {}: expected between 2 and 1000000",
            args.points
        ));
    }
    if let Some(w) = args.omega_max {
        if !(w.is_finite() && w > 0.0) {
            return Err(anyhow!(
                "--omega-max {w}: expected a finite frequency > 0 (rad/s)"
            ));
        }
    }
    Ok(())
}

/// The impulse response's samples into the MCAP log at `path`.
fn write_fft_log(
    path: &std::path::Path,
    metadata: &[(&str, BTreeMap<String, String>)],
    ss: &StateSpace,
    fft: &FftImpulse,
    system: &fluttersim::system::AeroelasticSystem,
) -> anyhow::Result<fluttersim::log::LogSummary> {
    let mut log = McapRecorder::create(
        path,
        metadata,
        &[],
        system,
        ss,
        RecorderOptions {
            gust: false,
            aero_states: Some(false),
            // Every sample: the FFT's own step.
            log_every: 1,
            view_scale: match system.visual() {
                Visual::Wing(v) => Some(scene::wing_view_scale(
                    v,
                    fft.outputs.iter().map(|y| y.as_slice()),
                )),
                _ => None,
            },
        },
    )?;
    for (i, y) in fft.outputs.iter().enumerate() {
        log.record(&Sample {
            t_s: i as f64 * fft.dt_s,
            state: &[],
            outputs: y,
            gust_m_s: None,
        })?;
    }
    Ok(log.finish()?)
}

/// Each pair's peaks of the exact FRF at the structural modes (named after them), and its other
/// local maxima apart.
fn peaks(
    omegas: &[f64],
    pairs: &[(String, usize, usize)],
    exact: &[nalgebra::DMatrix<num_complex::Complex64>],
    modes: &[job::CriticalMode],
) -> anyhow::Result<(JsonMap, JsonMap)> {
    let mode_bands: Vec<(String, f64, f64)> = modes
        .iter()
        .map(|m| (m.name.clone(), m.frequency, m.damping))
        .collect();
    let mut peaks = serde_json::Map::new();
    let mut other_maxima = serde_json::Map::new();
    for (name, r, c) in pairs {
        let mag: Vec<f64> = exact.iter().map(|g| g[(*r, *c)].norm()).collect();
        let (found, others) = resonances(omegas, &mag, &mode_bands);
        peaks.insert(name.clone(), serde_json::to_value(&found)?);
        other_maxima.insert(
            name.clone(),
            others
                .iter()
                .map(|(w, m)| json!({"frequency": w, "magnitude": m}))
                .collect(),
        );
    }
    Ok((peaks, other_maxima))
}

type JsonMap = serde_json::Map<String, serde_json::Value>;

/// What `frf` reports.
struct Results {
    speed: f64,
    /// The state space's largest real part (1/s).
    sigma: f64,
    modes: Vec<job::CriticalMode>,
    fft_points: usize,
    record_s: f64,
    /// The loads' impulse c·δ(t) at t = 0, by name.
    impulses: JsonMap,
    peaks: JsonMap,
    other_maxima: JsonMap,
    out: PathBuf,
    messages: u64,
    /// The Foxglove layout written beside the log.
    layout: Option<PathBuf>,
}

/// `--json`: the modes, the peaks and the log.
fn json_report(model: &Model, fitted: &LinearModel, r: &Results) -> serde_json::Value {
    let fit = &fitted.fit;
    json!({
        "model": model.name(),
        "speed": r.speed,
        "critical_growth_rate": r.sigma,
        "modes": r.modes,
        "fft_points": r.fft_points,
        "impulses_at_t0": r.impulses,
        "record_s": r.record_s,
        "peaks": r.peaks,
        "other_maxima": r.other_maxima,
        "out": r.out,
        "messages": r.messages,
        "layout": r.layout,
        "rfa": {"method": fit.realization.method(), "gammas": fit.realization.lags(),
                "aero_states": fit.realization.aero_states(),
                "max_rel_error": fit.report.max_rel_error, "warnings": fit.report.warnings},
        "trust": fitted.trust,
    })
}

/// The text report.
fn text_report(model: &Model, fitted: &LinearModel, r: &Results) -> anyhow::Result<String> {
    let fit = &fitted.fit;
    let mut t = String::new();
    writeln!(
        t,
        "model      {} ({})",
        model.name(),
        model.path().display()
    )?;
    writeln!(t, "rfa        {} (the RFA curves)", fit.summary())?;
    writeln!(t, "check      {}", fitted.trust.summary())?;
    writeln!(
        t,
        "speed      {} (model units), critical growth rate {:.6} 1/s",
        r.speed, r.sigma
    )?;
    for m in &r.modes {
        writeln!(
            t,
            "mode       {:<8} {:.5} rad/s, zeta {:+.5}",
            m.name, m.frequency, m.damping
        )?;
    }
    t.push_str(&peak_lines(&r.peaks, &r.other_maxima)?);
    writeln!(
        t,
        "fft        {} points, record {} s; t = 0 is the limit t -> 0+",
        r.fft_points, r.record_s
    )?;
    let loads: Vec<String> = model
        .system()
        .io()
        .loads()
        .iter()
        .filter_map(|l| {
            let c = r.impulses.get(&l.name)?.as_f64()?;
            Some(format!("{} {c:.6e} {}·s", l.name, l.unit))
        })
        .collect();
    if !loads.is_empty() {
        writeln!(
            t,
            "impulse    at t = 0 the loads also carry c·δ(t), the apparent-mass reaction to the \
             impulsive input, which no sample holds: {}",
            loads.join(", ")
        )?;
    }
    writeln!(
        t,
        "log        {} ({} messages)",
        r.out.display(),
        r.messages
    )?;
    if let Some(p) = &r.layout {
        writeln!(
            t,
            "layout     {} (Foxglove: Layouts > Import from file)",
            p.display()
        )?;
    }
    Ok(t)
}

/// The impulse of the logged response (`--input`; default: a section's plunge, else the first
/// input) and its index among the system's inputs.
fn impulse_input(model: &Model, asked: Option<&str>) -> anyhow::Result<(InputKind, usize)> {
    let system = model.system();
    let io = system.io();
    let input_text = asked
        .map(str::to_string)
        .unwrap_or_else(|| match model.section() {
            Some(_) => "impulse-plunge".into(),
            None => format!("impulse:{}", io.inputs()[0].name),
        });
    let kind = match input_text.as_str() {
        "impulse-plunge" if model.section().is_some() => InputKind::impulse_plunge(),
        "impulse-pitch" if model.section().is_some() => InputKind::impulse_pitch(),
        other => match other.strip_prefix("impulse:") {
            Some(name) => InputKind::impulse_on(system, name)?,
            None => {
                return Err(anyhow!(
                    "--input {other}: expected impulse-plunge, impulse-pitch (a section) or \
                     impulse:NAME"
                ))
            }
        },
    };
    let input = match &kind {
        InputKind::Impulse { input, .. } => input.resolve(system).map_or(0, |i| i.index()),
        InputKind::Gust(_) | InputKind::Turbulence { .. } | InputKind::Command { .. } => 0,
    };
    Ok((kind, input))
}

/// The output/input pairs tabulated and plotted: all of them up to [`MAX_PAIRS`], else every
/// output from the impulse's input. Each is (`output/input`, row, column).
fn frf_pairs(io: &fluttersim::system::IoMaps, input: usize) -> Vec<(String, usize, usize)> {
    let (no, ni) = (io.outputs().len(), io.inputs().len());
    let name = |r: usize, c: usize| format!("{}/{}", io.outputs()[r].name, io.inputs()[c].name);
    if no * ni <= MAX_PAIRS {
        (0..no)
            .flat_map(|r| (0..ni).map(move |c| (r, c)))
            .map(|(r, c)| (name(r, c), r, c))
            .collect()
    } else {
        (0..no).map(|r| (name(r, input), r, input)).collect()
    }
}

/// The distinct outputs and inputs of `pairs`, and the pairs with their indices into them.
type Pairs = Vec<(String, usize, usize)>;
fn compact(pairs: Pairs) -> (Vec<usize>, Vec<usize>, Pairs) {
    let mut rows: Vec<usize> = pairs.iter().map(|p| p.1).collect();
    let mut cols: Vec<usize> = pairs.iter().map(|p| p.2).collect();
    rows.sort_unstable();
    rows.dedup();
    cols.sort_unstable();
    cols.dedup();
    let at = |v: &[usize], x: usize| v.binary_search(&x).unwrap_or(0);
    let pairs = pairs
        .into_iter()
        .map(|(name, r, c)| (name, at(&rows, r), at(&cols, c)))
        .collect();
    (rows, cols, pairs)
}

/// The FRF table: `omega`, then magnitude and phase (deg, unwrapped along ω; the RFA's aligned
/// to the exact one at the largest response) of every pair, exact and RFA.
fn csv_table(
    omegas: &[f64],
    pairs: &[(String, usize, usize)],
    exact: &[nalgebra::DMatrix<num_complex::Complex64>],
    rfa: &[nalgebra::DMatrix<num_complex::Complex64>],
) -> anyhow::Result<String> {
    let mut s = String::from("omega");
    for (n, _, _) in pairs {
        write!(
            s,
            ",{n}_exact_mag,{n}_exact_phase_deg,{n}_rfa_mag,{n}_rfa_phase_deg"
        )?;
    }
    s.push('\n');
    // Phases unwrapped along ω (no 360° jumps), as a Bode plot shows them.
    let phases: Vec<(Vec<f64>, Vec<f64>)> = pairs
        .iter()
        .map(|(_, r, c)| {
            let pe = unwrapped_phase_deg(exact.iter().map(|g| g[(*r, *c)]));
            let mut pa = unwrapped_phase_deg(rfa.iter().map(|g| g[(*r, *c)]));
            let largest = (0..exact.len())
                .max_by(|&a, &b| {
                    exact[a][(*r, *c)]
                        .norm()
                        .total_cmp(&exact[b][(*r, *c)].norm())
                })
                .unwrap_or(0);
            align_phase_deg(&pe, &mut pa, largest);
            (pe, pa)
        })
        .collect();
    for (i, w) in omegas.iter().enumerate() {
        write!(s, "{w}")?;
        for ((_, r, c), (pe, pa)) in pairs.iter().zip(&phases) {
            let (e, a) = (exact[i][(*r, *c)], rfa[i][(*r, *c)]);
            write!(s, ",{},{},{},{}", e.norm(), pe[i], a.norm(), pa[i])?;
        }
        s.push('\n');
    }
    Ok(s)
}

/// The report's `peaks` lines: the resonances of every pair, named after their modes, and the
/// other local maxima apart.
fn peak_lines(
    table_peaks: &serde_json::Map<String, serde_json::Value>,
    other_maxima: &serde_json::Map<String, serde_json::Value>,
) -> anyhow::Result<String> {
    let mut t = String::new();
    for (name, pk) in table_peaks {
        let list: Vec<String> = pk
            .as_array()
            .into_iter()
            .flatten()
            .map(|p| {
                format!(
                    "{:.4} rad/s ({})",
                    p["frequency"].as_f64().unwrap_or(f64::NAN),
                    p["mode"].as_str().unwrap_or("?")
                )
            })
            .collect();
        let others: Vec<String> = other_maxima[name]
            .as_array()
            .into_iter()
            .flatten()
            .map(|p| format!("{:.4}", p["frequency"].as_f64().unwrap_or(f64::NAN)))
            .collect();
        writeln!(
            t,
            "peaks      |{name}|: {}{}",
            if list.is_empty() {
                "none at a mode".to_string()
            } else {
                list.join(", ")
            },
            if others.is_empty() {
                String::new()
            } else {
                format!(
                    "; other maxima {} rad/s (not at a mode: beside a zero of this FRF)",
                    others.join(", ")
                )
            }
        )?;
    }
    Ok(t)
}

/// The unit of an FRF output/input, e.g. `m/N` for h per plunge force (N per m of span:
/// `m/(N/m)`); empty when either is unitless.
fn frf_unit(output: &str, input: &str) -> String {
    match (output.is_empty(), input.is_empty()) {
        (true, true) => String::new(),
        (false, true) => output.to_string(),
        (true, false) => format!("1/({input})"),
        (false, false) if input.contains('/') || input.contains(' ') => {
            format!("{output}/({input})")
        }
        (false, false) => format!("{output}/{input}"),
    }
}
