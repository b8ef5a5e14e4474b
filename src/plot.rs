//! SVG plots (plotters): V-g / V-f diagrams and time histories.

use std::path::Path;

use plotters::prelude::*;

use crate::error::LogError;
use crate::log::write_atomically;
use crate::stability::{FlutterPoint, ModeTable};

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

/// V-g (damping ratio against speed, with the zero-damping line) above V-f (frequency against
/// speed), one colour per tracked mode, flutter points marked.
pub fn vg_plot(
    path: &Path,
    model: &str,
    method: &str,
    table: &ModeTable,
    flutter: &[FlutterPoint],
) -> Result<(), LogError> {
    svg_file(path, (900, 800), None, |root| {
        let (top, bottom) = root.split_vertically(400);
        let (u0, u1) = range_of(table.speeds.iter().copied());
        let n = table.names.len();
        let series = |f: &dyn Fn(usize, usize) -> f64, j: usize| -> Vec<(f64, f64)> {
            (0..table.speeds.len())
                .map(|i| (table.speeds[i], f(i, j)))
                .collect()
        };
        let damping = |i: usize, j: usize| table.damping(i, j);
        let frequency = |i: usize, j: usize| table.frequency(i, j);
        for (area, f, label, is_damping) in [
            (
                &top,
                &damping as &dyn Fn(usize, usize) -> f64,
                "damping ratio zeta",
                true,
            ),
            (
                &bottom,
                &frequency as &dyn Fn(usize, usize) -> f64,
                "frequency (rad/s)",
                false,
            ),
        ] {
            let all = (0..n).flat_map(|j| series(f, j).into_iter().map(|p| p.1));
            let (y0, y1) = range_of(all.chain(std::iter::once(0.0)));
            let title = if is_damping {
                format!("{model}: V-g ({method})")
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
                .x_desc("speed")
                .y_desc(label)
                .draw()
                .map_err(|e| plot_err(path, e))?;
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
            let marks = flutter.iter().map(|p| {
                let y = if is_damping { 0.0 } else { p.frequency };
                Circle::new((p.speed, y), 5, BLACK.filled())
            });
            chart.draw_series(marks).map_err(|e| plot_err(path, e))?;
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

/// Time histories of h, θ, lift and moment (rows `[t, h, θ, L, M]`), each with the envelope
/// `±A e^{σt}` of the predicted growth rate σ, A = max_t |y(t)| e^{−σt} (the envelope touches
/// the response from outside).
pub fn time_plot(
    path: &Path,
    title: &str,
    history: &[[f64; 5]],
    sigma: f64,
) -> Result<(), LogError> {
    svg_file(path, (900, 1000), Some(title), |root| {
        let panels = root.split_evenly((4, 1));
        let labels = [
            "h (m, down)",
            "theta (rad, nose-up)",
            "lift (N/m, up)",
            "moment (N m/m, nose-up)",
        ];
        let (t0, t1) = range_of(history.iter().map(|r| r[0]));
        for (p, area) in panels.iter().enumerate() {
            let col = p + 1;
            let amp = history
                .iter()
                .map(|r| r[col].abs() * (-sigma * r[0]).exp())
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max);
            let env: Vec<(f64, f64)> = history
                .iter()
                .map(|r| (r[0], amp * (sigma * r[0]).exp()))
                .collect();
            let (y0, y1) = range_of(
                history
                    .iter()
                    .map(|r| r[col])
                    .chain(env.iter().map(|e| e.1))
                    .chain(env.iter().map(|e| -e.1)),
            );
            let mut chart = ChartBuilder::on(area)
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(70)
                .build_cartesian_2d(t0..t1, y0..y1)
                .map_err(|e| plot_err(path, e))?;
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc(labels[p])
                .draw()
                .map_err(|e| plot_err(path, e))?;
            chart
                .draw_series(LineSeries::new(
                    history.iter().map(|r| (r[0], r[col])),
                    PALETTE[0].stroke_width(1),
                ))
                .map_err(|e| plot_err(path, e))?;
            for sign in [1.0, -1.0] {
                chart
                    .draw_series(LineSeries::new(
                        env.iter().map(|e| (e.0, sign * e.1)),
                        PALETTE[1].stroke_width(1),
                    ))
                    .map_err(|e| plot_err(path, e))?;
            }
        }
        Ok(())
    })
}

/// Magnitude (log scale) and phase (degrees) of the four FRFs, exact and RFA overlaid:
/// rows h/F, h/M, θ/F, θ/M. `exact[i]`, `rfa[i]` are the 2×2 FRFs at `omegas[i]`.
pub fn frf_plot(
    path: &Path,
    title: &str,
    omegas: &[f64],
    exact: &[nalgebra::DMatrix<num_complex::Complex64>],
    rfa: &[nalgebra::DMatrix<num_complex::Complex64>],
) -> Result<(), LogError> {
    svg_file(path, (1100, 1100), Some(title), |root| {
        let panels = root.split_evenly((4, 2));
        let names = [
            "h / plunge force",
            "h / pitch moment",
            "theta / plunge force",
            "theta / pitch moment",
        ];
        let (w0, w1) = (
            omegas.first().copied().unwrap_or(0.0),
            omegas.last().copied().unwrap_or(1.0),
        );
        for (p, name) in names.iter().enumerate() {
            let (r, c) = (p / 2, p % 2);
            let mag = |g: &[nalgebra::DMatrix<num_complex::Complex64>]| -> Vec<(f64, f64)> {
                omegas
                    .iter()
                    .zip(g)
                    .map(|(w, m)| (*w, m[(r, c)].norm().max(f64::MIN_POSITIVE)))
                    .collect()
            };
            let phase = |g: &[nalgebra::DMatrix<num_complex::Complex64>]| -> Vec<(f64, f64)> {
                omegas
                    .iter()
                    .zip(g)
                    .map(|(w, m)| (*w, m[(r, c)].arg().to_degrees()))
                    .collect()
            };
            let (me, mr) = (mag(exact), mag(rfa));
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
                .caption(format!("|{name}|"), ("sans-serif", 14))
                .margin(6)
                .x_label_area_size(28)
                .y_label_area_size(70)
                .build_cartesian_2d(w0..w1, (lo * 0.8..hi * 1.25).log_scale())
                .map_err(|e| plot_err(path, e))?;
            chart
                .configure_mesh()
                .x_desc("omega (rad/s)")
                .y_labels(6)
                .y_label_formatter(&|v| format!("{v:.1e}"))
                .draw()
                .map_err(|e| plot_err(path, e))?;
            chart
                .draw_series(LineSeries::new(me, PALETTE[0].stroke_width(2)))
                .map_err(|e| plot_err(path, e))?
                .label("exact Theodorsen")
                .legend(|(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], PALETTE[0].stroke_width(2))
                });
            chart
                .draw_series(LineSeries::new(mr, PALETTE[1].stroke_width(1)))
                .map_err(|e| plot_err(path, e))?
                .label("RFA state space")
                .legend(|(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], PALETTE[1].stroke_width(1))
                });
            chart
                .configure_series_labels()
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()
                .map_err(|e| plot_err(path, e))?;
            let mut chart = ChartBuilder::on(&panels[2 * p + 1])
                .caption(format!("phase of {name} (deg)"), ("sans-serif", 14))
                .margin(6)
                .x_label_area_size(28)
                .y_label_area_size(50)
                .build_cartesian_2d(w0..w1, -180.0..180.0)
                .map_err(|e| plot_err(path, e))?;
            chart
                .configure_mesh()
                .x_desc("omega (rad/s)")
                .draw()
                .map_err(|e| plot_err(path, e))?;
            chart
                .draw_series(LineSeries::new(phase(exact), PALETTE[0].stroke_width(2)))
                .map_err(|e| plot_err(path, e))?;
            chart
                .draw_series(LineSeries::new(phase(rfa), PALETTE[1].stroke_width(1)))
                .map_err(|e| plot_err(path, e))?;
        }
        Ok(())
    })
}
