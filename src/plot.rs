//! SVG plots (plotters): V-g / V-f diagrams and time histories.

use std::path::Path;

use plotters::prelude::*;

use crate::error::LogError;
use crate::log::write_atomically;
use crate::stability::{DivergencePoint, FlutterPoint, ModeTable};

/// One colour per mode, cycling.
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

fn plot_err(path: &Path, e: impl std::fmt::Display) -> LogError {
    LogError::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// Draws on a white SVG canvas (titled when `title` is given) and writes the file atomically.
fn svg_file(
    path: &Path,
    size: (u32, u32),
    title: Option<&str>,
    draw: impl FnOnce(&Area) -> Result<(), LogError>,
) -> Result<(), LogError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        let area = match title {
            Some(t) => root
                .titled(t, ("sans-serif", 20))
                .map_err(|e| plot_err(path, e))?,
            None => root.clone(),
        };
        draw(&area)?;
        root.present().map_err(|e| plot_err(path, e))?;
    }
    write_atomically(path, svg.as_bytes())
}

/// `[min, max]` of finite values, widened to a non-empty interval with 5 % margins.
pub fn range_of(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

/// What the damping panel of [`vg_plot`] shows.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum DampingAxis {
    /// The damping ratio ζ = −Re λ/|λ| (positive when stable).
    #[default]
    Zeta,
    /// Nastran's g = 2 Re p/Im p (negative when stable).
    NastranG,
}

/// Options of [`vg_plot`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VgOptions {
    pub damping: DampingAxis,
    /// A damping limit in Nastran's g (e.g. 0.03), drawn as a dashed line (at ζ = −g/2 on a ζ
    /// axis) with its crossings marked.
    pub g_limit: Option<f64>,
    /// The speed axis' label (e.g. `speed (m/s)`).
    pub speed_label: String,
    /// The design dive speed V_D: vertical lines at V_D and 1.15 V_D (CS-25.629).
    pub dive_speed: Option<f64>,
}

/// A chart of [`vg_plot`]: speed against damping or frequency.
type SpeedChart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// V-g (damping ratio against speed, with the zero-damping line) above V-f (frequency against
/// speed), one colour per tracked mode, flutter points marked.
pub fn vg_plot(
    path: &Path,
    model: &str,
    method: &str,
    table: &ModeTable,
    flutter: &[FlutterPoint],
    divergence: &[DivergencePoint],
    options: &VgOptions,
) -> Result<(), LogError> {
    let crossings = options
        .g_limit
        .map(|g| (g, table.g_limit_crossings(g)))
        .unwrap_or_default();
    svg_file(path, (900, 800), None, |root| {
        let (top, bottom) = root.split_vertically(400);
        let (u0, u1) = range_of(table.speeds.iter().copied());
        let n = table.names.len();
        let series = |f: &dyn Fn(usize, usize) -> f64, j: usize| -> Vec<(f64, f64)> {
            (0..table.speeds.len())
                .map(|i| (table.speeds[i], f(i, j)))
                .collect()
        };
        let nastran = options.damping == DampingAxis::NastranG;
        let damping = |i: usize, j: usize| {
            if nastran {
                table.g_nastran(i, j)
            } else {
                table.damping(i, j)
            }
        };
        let damping_label = if nastran {
            "Nastran g = 2 Re p / Im p (< 0 stable)"
        } else {
            "damping ratio zeta (> 0 stable)"
        };
        let frequency = |i: usize, j: usize| table.frequency(i, j);
        for (area, f, label, is_damping) in [
            (
                &top,
                &damping as &dyn Fn(usize, usize) -> f64,
                damping_label,
                true,
            ),
            (
                &bottom,
                &frequency as &dyn Fn(usize, usize) -> f64,
                "frequency (rad/s)",
                false,
            ),
        ] {
            let limit_y = crossings.0;
            let limit_y = if nastran { limit_y } else { -0.5 * limit_y };
            let all = (0..n).flat_map(|j| series(f, j).into_iter().map(|p| p.1));
            let extra = if is_damping && options.g_limit.is_some() {
                limit_y
            } else {
                0.0
            };
            let (y0, y1) = range_of(all.chain([0.0, extra]));
            let title = if is_damping {
                let which = if nastran {
                    "Nastran g"
                } else {
                    "damping ratio zeta"
                };
                format!("{model}: V-g, {which} ({method})")
            } else {
                format!("{model}: V-f ({method})")
            };
            let mut chart = ChartBuilder::on(area)
                .caption(title, ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(60)
                .build_cartesian_2d(u0..u1, y0..y1)
                .map_err(|e| plot_err(path, e))?;
            chart
                .configure_mesh()
                .x_desc(if options.speed_label.is_empty() {
                    "speed"
                } else {
                    options.speed_label.as_str()
                })
                .y_desc(label)
                // no "-0.0": a tick that rounds to zero is printed as 0
                .y_label_formatter(&|v| without_negative_zero(format!("{v:.3}")))
                .draw()
                .map_err(|e| plot_err(path, e))?;
            if let Some(vd) = options.dive_speed {
                draw_dive_speeds(&mut chart, path, vd, (u0, u1), (y0, y1))?;
            }
            if is_damping && options.g_limit.is_some() {
                draw_g_limit(&mut chart, path, limit_y, &crossings, (u0, u1))?;
            }
            if is_damping {
                chart
                    .draw_series(LineSeries::new(
                        [(u0, 0.0), (u1, 0.0)],
                        BLACK.stroke_width(1),
                    ))
                    .map_err(|e| plot_err(path, e))?;
            }
            for j in 0..n {
                let colour = PALETTE[j % PALETTE.len()];
                chart
                    .draw_series(LineSeries::new(series(f, j), colour.stroke_width(2)))
                    .map_err(|e| plot_err(path, e))?
                    .label(table.names[j].clone())
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(2))
                    });
            }
            draw_flutter_and_divergence(
                &mut chart,
                path,
                flutter,
                divergence,
                is_damping,
                (u0, u1),
            )?;
            chart
                .configure_series_labels()
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()
                .map_err(|e| plot_err(path, e))?;
        }
        Ok(())
    })
}

/// Dashed vertical lines at V_D and 1.15 V_D (CS-25.629), labelled, where they fall within the
/// speed range `u`.
fn draw_dive_speeds(
    chart: &mut SpeedChart,
    path: &Path,
    vd: f64,
    (u0, u1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Result<(), LogError> {
    for (v, name) in [(vd, "V_D"), (1.15 * vd, "1.15 V_D")] {
        if v >= u0 && v <= u1 {
            chart
                .draw_series(DashedLineSeries::new(
                    [(v, y0), (v, y1)],
                    8,
                    4,
                    RGBColor(90, 90, 90).stroke_width(1),
                ))
                .map_err(|e| plot_err(path, e))?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!(" {name} {v:.4}"),
                    (v, y1),
                    ("sans-serif", 12).into_font(),
                )))
                .map_err(|e| plot_err(path, e))?;
        }
    }
    Ok(())
}

/// The damping limit as a dashed line at `limit_y` across the speed range `u`, and each
/// crossing of it (`crossings`: the limit in g and where modes rise through it) marked.
fn draw_g_limit(
    chart: &mut SpeedChart,
    path: &Path,
    limit_y: f64,
    crossings: &(f64, Vec<crate::stability::LimitCrossing>),
    (u0, u1): (f64, f64),
) -> Result<(), LogError> {
    chart
        .draw_series(DashedLineSeries::new(
            [(u0, limit_y), (u1, limit_y)],
            6,
            4,
            RGBColor(120, 120, 120).stroke_width(1),
        ))
        .map_err(|e| plot_err(path, e))?;
    chart
        .draw_series(crossings.1.iter().map(|c| {
            EmptyElement::at((c.speed, limit_y))
                + Circle::new((0, 0), 4, RGBColor(120, 120, 120).filled())
                + Text::new(
                    format!(" g = {}: {:.4}", crossings.0, c.speed),
                    (4, 4),
                    ("sans-serif", 12),
                )
        }))
        .map_err(|e| plot_err(path, e))?;
    Ok(())
}

/// Flutter points (black dots, at zero damping on a damping panel, at their frequency on a
/// frequency panel) and the divergence points within the speed range `u` (red triangles at
/// zero: a static root has zero frequency and zero damping at U_D), labelled.
fn draw_flutter_and_divergence(
    chart: &mut SpeedChart,
    path: &Path,
    flutter: &[FlutterPoint],
    divergence: &[DivergencePoint],
    is_damping: bool,
    (u0, u1): (f64, f64),
) -> Result<(), LogError> {
    let marks = flutter.iter().map(|p| {
        let y = if is_damping { 0.0 } else { p.frequency };
        Circle::new((p.speed, y), 5, BLACK.filled())
    });
    chart.draw_series(marks).map_err(|e| plot_err(path, e))?;
    let labels = flutter.iter().map(|p| {
        let y = if is_damping { 0.0 } else { p.frequency };
        Text::new(
            format!(" flutter {:.4}", p.speed),
            (p.speed, y),
            ("sans-serif", 13).into_font(),
        )
    });
    chart.draw_series(labels).map_err(|e| plot_err(path, e))?;
    let inside: Vec<&DivergencePoint> = divergence
        .iter()
        .filter(|d| d.speed >= u0 && d.speed <= u1)
        .collect();
    chart
        .draw_series(
            inside
                .iter()
                .map(|d| TriangleMarker::new((d.speed, 0.0), 7, RED.filled())),
        )
        .map_err(|e| plot_err(path, e))?;
    chart
        .draw_series(inside.iter().map(|d| {
            Text::new(
                format!(" divergence {:.4}", d.speed),
                (d.speed, 0.0),
                ("sans-serif", 13).into_font().color(&RED),
            )
        }))
        .map_err(|e| plot_err(path, e))?;
    Ok(())
}

/// One panel of a [`time_plot`]: series `(name, column of the history)` on a y axis `label`.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    pub label: String,
    pub series: Vec<(String, usize)>,
    /// Draw the predicted envelope `±A e^{σt}` around each series (not for an input).
    pub envelope: bool,
}

/// How [`time_plot`] draws the responses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AmplitudeScale {
    /// The responses themselves.
    #[default]
    Linear,
    /// log10 |y|, where the envelope of a growing or decaying mode is a straight line and the
    /// first periods of a growing response are as visible as the last (inputs stay linear).
    Log,
}

/// Decades below the largest |y| a log-amplitude panel shows at most.
const LOG_DECADES: f64 = 12.0;
/// Decades below the lowest point of the envelope a log-amplitude panel shows.
const LOG_BELOW_ENVELOPE: f64 = 2.0;

/// Of the four corners of a chart, the one with the fewest of `points` (coordinates scaled to
/// [0, 1] on both axes, as drawn) in a legend-sized box (40 % of the width, 30 % of the height).
fn free_corner(points: impl Iterator<Item = (f64, f64)>) -> SeriesLabelPosition {
    let corners = [
        (SeriesLabelPosition::LowerLeft, 0.0, 0.0),
        (SeriesLabelPosition::LowerRight, 0.6, 0.0),
        (SeriesLabelPosition::UpperLeft, 0.0, 0.7),
        (SeriesLabelPosition::UpperRight, 0.6, 0.7),
    ];
    let mut count = [0usize; 4];
    for (x, y) in points {
        for (k, (_, x0, y0)) in corners.iter().enumerate() {
            if (*x0..=x0 + 0.4).contains(&x) && (*y0..=y0 + 0.3).contains(&y) {
                count[k] += 1;
            }
        }
    }
    let best = (0..4).min_by_key(|&k| count[k]).unwrap_or(0);
    corners[best].0.clone()
}

/// A tick label with the decimals the axis span `span` needs (three significant digits of it),
/// and no "-0.0".
fn tick(v: f64, span: f64) -> String {
    let decimals = if span > 0.0 && span.is_finite() {
        (2.0 - span.log10().floor()).clamp(0.0, 12.0) as usize
    } else {
        3
    };
    without_negative_zero(format!("{v:.decimals$}"))
}

/// `s` (a formatted number), or "0" when it rounds to zero ("-0.0" and "0.000" alike).
fn without_negative_zero(s: String) -> String {
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        "0".to_string()
    } else {
        s
    }
}

/// Time histories (rows `[t, ...]`), one panel each, every response series with the envelope
/// `±A e^{σt}` of the predicted growth rate σ, A = max_t |y(t)| e^{−σt} (the envelope touches
/// the response from outside), and a legend in the corner the response leaves free (upper left
/// when it grows, upper right when it decays; below the envelope on a log scale).
pub fn time_plot(
    path: &Path,
    title: &str,
    time_label: &str,
    panels: &[Panel],
    history: &[Vec<f64>],
    sigma: f64,
    scale: AmplitudeScale,
) -> Result<(), LogError> {
    let height = (250 * panels.len().max(1)) as u32;
    svg_file(path, (900, height.max(300)), Some(title), |root| {
        let areas = root.split_evenly((panels.len().max(1), 1));
        let (t0, t1) = range_of(history.iter().map(|r| r[0]));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            let log = scale == AmplitudeScale::Log && panel.envelope;
            let amp = |col: usize| {
                history
                    .iter()
                    .map(|r| r[col].abs() * (-sigma * r[0]).exp())
                    .filter(|v| v.is_finite())
                    .fold(0.0, f64::max)
            };
            let largest = panel
                .series
                .iter()
                .flat_map(|s| history.iter().map(move |r| r[s.1].abs()))
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max);
            // A log panel reaches LOG_DECADES below the response's largest value, and no
            // further than LOG_BELOW_ENVELOPE below the lowest point of its envelope (the zero
            // crossings dip to the floor).
            let lowest_envelope = panel
                .series
                .iter()
                .map(|s| {
                    let a = amp(s.1);
                    a * (sigma * t0.max(0.0)).exp().min((sigma * t1).exp())
                })
                .filter(|v| *v > 0.0 && v.is_finite())
                .fold(f64::INFINITY, f64::min);
            let floor = (largest * 10f64.powf(-LOG_DECADES))
                .max(lowest_envelope * 10f64.powf(-LOG_BELOW_ENVELOPE))
                .min(largest);
            // The value drawn: y, or log10 |y| clipped LOG_DECADES below the largest.
            let shown = |v: f64| {
                if log {
                    v.abs().max(floor).max(f64::MIN_POSITIVE).log10()
                } else {
                    v
                }
            };
            let envs: Vec<Vec<(f64, f64)>> = if panel.envelope {
                panel
                    .series
                    .iter()
                    .map(|s| {
                        let a = amp(s.1);
                        history
                            .iter()
                            .map(|r| (r[0], a * (sigma * r[0]).exp()))
                            .collect()
                    })
                    .collect()
            } else {
                vec![Vec::new(); panel.series.len()]
            };
            let (y0, y1) = range_of(
                panel
                    .series
                    .iter()
                    .flat_map(|s| history.iter().map(move |r| shown(r[s.1])))
                    .chain(envs.iter().flatten().flat_map(|e| {
                        if log {
                            vec![shown(e.1)]
                        } else {
                            vec![e.1, -e.1]
                        }
                    })),
            );
            let label = if log {
                format!("log10 |{}|", panel.label)
            } else {
                panel.label.clone()
            };
            let mut chart = ChartBuilder::on(area)
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(70)
                .build_cartesian_2d(t0..t1, y0..y1)
                .map_err(|e| plot_err(path, e))?;
            chart
                .configure_mesh()
                .x_desc(time_label)
                .y_desc(label.as_str())
                .y_label_formatter(&|v| tick(*v, y1 - y0))
                .draw()
                .map_err(|e| plot_err(path, e))?;
            for (k, (name, col)) in panel.series.iter().enumerate() {
                let colour = PALETTE[k % PALETTE.len()];
                chart
                    .draw_series(LineSeries::new(
                        history.iter().map(|r| (r[0], shown(r[*col]))),
                        colour.stroke_width(1),
                    ))
                    .map_err(|e| plot_err(path, e))?
                    .label(name.clone())
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(2))
                    });
                if !panel.envelope {
                    continue;
                }
                let signs: &[f64] = if log { &[1.0] } else { &[1.0, -1.0] };
                for (j, sign) in signs.iter().enumerate() {
                    let drawn = chart
                        .draw_series(LineSeries::new(
                            envs[k].iter().map(|e| (e.0, shown(sign * e.1))),
                            colour.mix(0.4).stroke_width(1),
                        ))
                        .map_err(|e| plot_err(path, e))?;
                    if j == 0 {
                        drawn
                            .label(format!(
                                "{name}: predicted envelope {}A e^(σt), σ = {sigma:.4}",
                                if log { "" } else { "±" }
                            ))
                            .legend(move |(x, y)| {
                                PathElement::new(
                                    [(x, y), (x + 18, y)],
                                    colour.mix(0.4).stroke_width(2),
                                )
                            });
                    }
                }
            }
            chart
                .configure_series_labels()
                .position(match (log, sigma > 0.0) {
                    (false, true) => SeriesLabelPosition::UpperLeft,
                    (false, false) => SeriesLabelPosition::UpperRight,
                    // Only the zero crossings dip far below the envelope.
                    (true, true) => SeriesLabelPosition::LowerRight,
                    (true, false) => SeriesLabelPosition::LowerLeft,
                })
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()
                .map_err(|e| plot_err(path, e))?;
        }
        Ok(())
    })
}

/// Magnitude (log scale) and phase (degrees) of FRFs, exact and RFA overlaid, one row per
/// pair `(name, output row, input column)`; `exact[i]`, `rfa[i]` are the FRF matrices at
/// `omegas[i]`.
pub fn frf_plot(
    path: &Path,
    title: &str,
    omegas: &[f64],
    pairs: &[(String, usize, usize)],
    units: &[String],
    exact: &[nalgebra::DMatrix<num_complex::Complex64>],
    rfa: &[nalgebra::DMatrix<num_complex::Complex64>],
) -> Result<(), LogError> {
    let height = (275 * pairs.len().max(1)) as u32;
    svg_file(path, (1100, height.max(300)), Some(title), |root| {
        let panels = root.split_evenly((pairs.len().max(1), 2));
        let (w0, w1) = (
            omegas.first().copied().unwrap_or(0.0),
            omegas.last().copied().unwrap_or(1.0),
        );
        for (p, (name, r, c)) in pairs.iter().enumerate() {
            let (r, c) = (*r, *c);
            let mag = |g: &[nalgebra::DMatrix<num_complex::Complex64>]| -> Vec<(f64, f64)> {
                omegas
                    .iter()
                    .zip(g)
                    .map(|(w, m)| (*w, m[(r, c)].norm().max(f64::MIN_POSITIVE)))
                    .collect()
            };
            // Unwrapped: a phase passing −180° continues instead of jumping to +180°.
            let phase = |g: &[nalgebra::DMatrix<num_complex::Complex64>]| -> Vec<(f64, f64)> {
                omegas
                    .iter()
                    .copied()
                    .zip(crate::frf::unwrapped_phase_deg(g.iter().map(|m| m[(r, c)])))
                    .collect()
            };
            let unit = units.get(p).filter(|u| !u.is_empty());
            let (me, mr) = (mag(exact), mag(rfa));
            let largest = me
                .iter()
                .enumerate()
                .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
                .map_or(0, |(i, _)| i);
            let hi = me
                .iter()
                .chain(&mr)
                .map(|p| p.1)
                .fold(0.0, f64::max)
                .max(f64::MIN_POSITIVE);
            // A zero of the FRF (e.g. θ/F at ω = 0 with the elastic axis at the quarter chord)
            // would stretch a log axis over hundreds of decades: show six below the maximum.
            let lo = me
                .iter()
                .chain(&mr)
                .map(|p| p.1)
                .fold(f64::INFINITY, f64::min)
                .max(hi * 1e-6);
            let mut chart = ChartBuilder::on(&panels[2 * p])
                .caption(
                    match unit {
                        Some(u) => format!("|{name}| ({u})"),
                        None => format!("|{name}|"),
                    },
                    ("sans-serif", 14),
                )
                .margin(6)
                .x_label_area_size(28)
                .y_label_area_size(70)
                .build_cartesian_2d(w0..w1, (lo * 0.8..hi * 1.25).log_scale())
                .map_err(|e| plot_err(path, e))?;
            chart
                .configure_mesh()
                .x_desc("omega (rad/s)")
                .y_desc(unit.map_or("magnitude".to_string(), |u| format!("magnitude ({u})")))
                .y_labels(6)
                .y_label_formatter(&|v| format!("{v:.1e}"))
                .draw()
                .map_err(|e| plot_err(path, e))?;
            chart
                .draw_series(LineSeries::new(me.clone(), PALETTE[0].stroke_width(2)))
                .map_err(|e| plot_err(path, e))?
                .label("exact Theodorsen")
                .legend(|(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], PALETTE[0].stroke_width(2))
                });
            chart
                .draw_series(LineSeries::new(mr.clone(), PALETTE[1].stroke_width(1)))
                .map_err(|e| plot_err(path, e))?
                .label("RFA state space")
                .legend(|(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], PALETTE[1].stroke_width(1))
                });
            // The corner the curves leave free (log magnitude, as drawn).
            let corner = free_corner(me.iter().chain(&mr).map(|q| {
                (
                    (q.0 - w0) / (w1 - w0),
                    (q.1 / (lo * 0.8)).log10() / (1.5625 * hi / lo).log10(),
                )
            }));
            chart
                .configure_series_labels()
                .position(corner)
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()
                .map_err(|e| plot_err(path, e))?;
            let (pe, mut pr) = (phase(exact), phase(rfa));
            let mut shifted: Vec<f64> = pr.iter().map(|q| q.1).collect();
            crate::frf::align_phase_deg(
                &pe.iter().map(|q| q.1).collect::<Vec<_>>(),
                &mut shifted,
                largest,
            );
            pr.iter_mut().zip(shifted).for_each(|(q, v)| q.1 = v);
            let (p0, p1) = range_of(pe.iter().chain(&pr).map(|q| q.1));
            let mut chart = ChartBuilder::on(&panels[2 * p + 1])
                .caption(
                    format!("phase of {name} (deg, unwrapped)"),
                    ("sans-serif", 14),
                )
                .margin(6)
                .x_label_area_size(28)
                .y_label_area_size(50)
                .build_cartesian_2d(w0..w1, p0..p1)
                .map_err(|e| plot_err(path, e))?;
            chart
                .configure_mesh()
                .x_desc("omega (rad/s)")
                .y_desc("phase (deg)")
                .y_label_formatter(&|v| tick(*v, p1 - p0))
                .draw()
                .map_err(|e| plot_err(path, e))?;
            chart
                .draw_series(LineSeries::new(pe, PALETTE[0].stroke_width(2)))
                .map_err(|e| plot_err(path, e))?;
            chart
                .draw_series(LineSeries::new(pr, PALETTE[1].stroke_width(1)))
                .map_err(|e| plot_err(path, e))?;
        }
        Ok(())
    })
}

/// One panel of [`curves_plot`]: named `(x, y)` curves and labelled markers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CurvePanel {
    pub y_label: String,
    pub curves: Vec<(String, Vec<(f64, f64)>)>,
    /// `(x, y, label)`: a point drawn as a circle with its label beside it.
    pub markers: Vec<(f64, f64, String)>,
}

/// Curves against a common x, one panel per [`CurvePanel`], logarithmic axes on request (the
/// PSD plots of `gust`: log–log; the peak-against-H plots of `gust --tuned`: linear). Points
/// that a log axis cannot show (≤ 0) are left out.
pub fn curves_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[CurvePanel],
    log_x: bool,
    log_y: bool,
) -> Result<(), LogError> {
    let height = (260 * panels.len().max(1)) as u32;
    let shown = |v: f64, log: bool| v.is_finite() && (!log || v > 0.0);
    svg_file(path, (900, height.max(300)), Some(title), |root| {
        let areas = root.split_evenly((panels.len().max(1), 1));
        let all_x = panels
            .iter()
            .flat_map(|p| p.curves.iter().flat_map(|c| c.1.iter().map(|q| q.0)))
            .filter(|x| shown(*x, log_x));
        let (x0, x1) = if log_x {
            let (lo, hi) = all_x.fold((f64::INFINITY, 0.0f64), |a, x| (a.0.min(x), a.1.max(x)));
            if lo.is_finite() && hi > lo {
                (lo, hi)
            } else {
                (1.0, 10.0)
            }
        } else {
            range_of(all_x)
        };
        for (panel, area) in panels.iter().zip(areas.iter()) {
            let ys = panel
                .curves
                .iter()
                .flat_map(|c| c.1.iter().map(|q| q.1))
                .chain(panel.markers.iter().map(|m| m.1))
                .filter(|y| shown(*y, log_y));
            let mut chart = ChartBuilder::on(area);
            chart.margin(8).x_label_area_size(30).y_label_area_size(80);
            macro_rules! draw {
                ($chart:expr) => {{
                    let mut chart = $chart.map_err(|e| plot_err(path, e))?;
                    chart
                        .configure_mesh()
                        .x_desc(x_label)
                        .y_desc(panel.y_label.as_str())
                        .draw()
                        .map_err(|e| plot_err(path, e))?;
                    for (k, (name, pts)) in panel.curves.iter().enumerate() {
                        let colour = PALETTE[k % PALETTE.len()];
                        chart
                            .draw_series(LineSeries::new(
                                pts.iter()
                                    .copied()
                                    .filter(|q| shown(q.0, log_x) && shown(q.1, log_y)),
                                colour.stroke_width(2),
                            ))
                            .map_err(|e| plot_err(path, e))?
                            .label(name.clone())
                            .legend(move |(x, y)| {
                                PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(2))
                            });
                    }
                    for (x, y, label) in &panel.markers {
                        if shown(*x, log_x) && shown(*y, log_y) {
                            chart
                                .draw_series(std::iter::once(
                                    EmptyElement::at((*x, *y))
                                        + Circle::new((0, 0), 4, BLACK.filled())
                                        + Text::new(label.clone(), (6, -14), ("sans-serif", 13)),
                                ))
                                .map_err(|e| plot_err(path, e))?;
                        }
                    }
                    chart
                        .configure_series_labels()
                        .position(SeriesLabelPosition::UpperRight)
                        .border_style(BLACK)
                        .background_style(WHITE.mix(0.8))
                        .draw()
                        .map_err(|e| plot_err(path, e))?;
                }};
            }
            if log_y {
                let (lo, hi) = ys.fold((f64::INFINITY, 0.0f64), |a, y| (a.0.min(y), a.1.max(y)));
                let (lo, hi) = if lo.is_finite() && hi > lo {
                    (lo / 1.5, hi * 1.5)
                } else {
                    (1e-3, 1.0)
                };
                if log_x {
                    draw!(chart.build_cartesian_2d((x0..x1).log_scale(), (lo..hi).log_scale()));
                } else {
                    draw!(chart.build_cartesian_2d(x0..x1, (lo..hi).log_scale()));
                }
            } else {
                let (lo, hi) = range_of(ys.chain([0.0]));
                if log_x {
                    draw!(chart.build_cartesian_2d((x0..x1).log_scale(), lo..hi));
                } else {
                    draw!(chart.build_cartesian_2d(x0..x1, lo..hi));
                }
            }
        }
        Ok(())
    })
}
