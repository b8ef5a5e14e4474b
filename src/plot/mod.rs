//! SVG plots (plotters): V-g / V-f diagrams, time histories, frequency responses and curves.
//!
//! Every plot keeps its legend out of the plotting area, in a column on the right
//! ([`legend_layout`]: what does not fit is summarized as "+N more", labels are cut to the
//! column), draws each series in a colour and dash pattern of its own ([`line_style`]: 30
//! before one repeats), fills its canvas, and marks the boxes it laid out with invisible
//! `<rect data-fluttersim="legend">` / `"legend-area"` elements, so that
//! `tests/plots/check_plots.sh` can check in a browser that every text lies inside the figure
//! and every legend inside its column. Frequencies are drawn in Hz.

mod select;
mod style;

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::error::LogError;
use crate::log::write_atomically;
use crate::stability::{DivergencePoint, FlutterPoint, ModeTable};

pub use select::{
    hz, parse_plot_outputs, time_panels, vf_modes, wrap_phase_deg, Panel, PlotChannel, VfSelection,
    MAX_PHYSICAL_PANELS, VF_BAND_FACTOR,
};
pub use style::{
    fit_label, legend_layout, line_style, Dash, LegendLayout, LineStyle, CHAR_EM, DASHES,
    DISTINCT_STYLES, EMPHASIZED_WIDTH, LINE_WIDTH, PALETTE,
};

fn plot_err(path: &Path, e: impl std::fmt::Display) -> LogError {
    LogError::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// A box a plot laid out, in canvas pixels `(x0, y0, x1, y1)`, written into the SVG as an
/// invisible `<rect data-fluttersim="ROLE">` for the layout check.
#[derive(Debug, Clone, PartialEq)]
struct Mark {
    role: &'static str,
    rect: (i32, i32, i32, i32),
}

/// The pixel box of a drawing area on the canvas.
fn area_rect(area: &Area) -> (i32, i32, i32, i32) {
    let (x, y) = area.get_base_pixel();
    let (w, h) = area.dim_in_pixel();
    (x, y, x + w as i32, y + h as i32)
}

/// Font size of tick labels and axis descriptions (plotters' size; 14 → 11.3 px in the SVG).
const AXIS_FONT: u32 = 15;

/// Height of a figure's title row (px).
const TITLE_PX: u32 = 36;

/// Draws on a white SVG canvas (titled when `title` is given), adds the layout marks the
/// drawing returns and writes the file atomically.
fn svg_file(
    path: &Path,
    size: (u32, u32),
    title: Option<&str>,
    draw: impl FnOnce(&Area) -> Result<Vec<Mark>, LogError>,
) -> Result<(), LogError> {
    let mut svg = String::new();
    let marks = {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        let area = match title {
            Some(t) => {
                let (head, body) = root.split_vertically(TITLE_PX);
                head.draw(&Text::new(
                    t.to_string(),
                    (12, (TITLE_PX / 2) as i32),
                    TextStyle::from(("sans-serif", 20).into_font())
                        .pos(Pos::new(HPos::Left, VPos::Center)),
                ))
                .map_err(|e| plot_err(path, e))?;
                body
            }
            None => root.clone(),
        };
        let marks = draw(&area)?;
        root.present().map_err(|e| plot_err(path, e))?;
        marks
    };
    let rects: String = marks
        .iter()
        .map(|m| {
            let (x0, y0, x1, y1) = m.rect;
            format!(
                "<rect data-fluttersim=\"{}\" x=\"{x0}\" y=\"{y0}\" width=\"{}\" height=\"{}\" \
                 fill=\"none\" stroke=\"none\"/>\n",
                m.role,
                x1 - x0,
                y1 - y0
            )
        })
        .collect();
    if let Some(end) = svg.rfind("</svg>") {
        svg.insert_str(end, &rects);
    }
    write_atomically(path, svg.as_bytes())
}

/// A legend row: a line sample in `style` and its label, or (`style` None) a line of text.
#[derive(Debug, Clone, PartialEq)]
struct LegendEntry {
    label: String,
    style: Option<LineStyle>,
}

impl LegendEntry {
    fn line(label: impl Into<String>, style: LineStyle) -> Self {
        Self {
            label: label.into(),
            style: Some(style),
        }
    }
    fn text(label: impl Into<String>) -> Self {
        Self {
            label: label.into(),
            style: None,
        }
    }
}

/// The segments of a dashed line from `(x0, y)` of length `len` in `dash`.
fn dash_segments(x0: i32, y: i32, len: i32, dash: Dash) -> Vec<[(i32, i32); 2]> {
    match dash {
        Dash::Solid => vec![[(x0, y), (x0 + len, y)]],
        Dash::Dashed { on, off } => {
            let (on, off) = (on as i32, off as i32);
            (0..)
                .map(|k| x0 + k * (on + off))
                .take_while(|x| *x < x0 + len)
                .map(|x| [(x, y), ((x + on).min(x0 + len), y)])
                .collect()
        }
    }
}

/// A legend in the column `area`: a framed box at its top, as many rows as fit
/// ([`legend_layout`]), each label cut to the column's width. Returns the layout marks.
fn draw_legend(area: &Area, entries: &[LegendEntry], path: &Path) -> Result<Vec<Mark>, LogError> {
    use style::{LEGEND_FONT, LEGEND_PAD_PX, LEGEND_ROW_PX, LEGEND_SAMPLE_PX};
    let (w, h) = area.dim_in_pixel();
    let layout = legend_layout(entries.len(), w, h);
    let pad = LEGEND_PAD_PX as i32;
    let (bx0, by0) = (pad, pad);
    let (bx1, by1) = (w as i32 - pad, pad + layout.box_height_px as i32);
    let mut marks = vec![Mark {
        role: "legend-area",
        rect: area_rect(area),
    }];
    if entries.is_empty() {
        return Ok(marks);
    }
    area.draw(&Rectangle::new([(bx0, by0), (bx1, by1)], WHITE.filled()))
        .map_err(|e| plot_err(path, e))?;
    area.draw(&Rectangle::new(
        [(bx0, by0), (bx1, by1)],
        RGBColor(150, 150, 150).stroke_width(1),
    ))
    .map_err(|e| plot_err(path, e))?;
    let font = TextStyle::from(("sans-serif", LEGEND_FONT).into_font())
        .pos(Pos::new(HPos::Left, VPos::Center));
    let more = (layout.more > 0).then(|| LegendEntry::text(format!("+{} more", layout.more)));
    let rows = entries[..layout.shown].iter().chain(more.as_ref());
    for (r, entry) in rows.enumerate() {
        let y = by0 + pad + (r as i32) * LEGEND_ROW_PX as i32 + LEGEND_ROW_PX as i32 / 2;
        let x = bx0 + pad;
        let text_x = match &entry.style {
            Some(s) => {
                let sample = LEGEND_SAMPLE_PX as i32 - 6;
                for seg in dash_segments(x, y, sample, s.dash) {
                    area.draw(&PathElement::new(
                        seg.to_vec(),
                        s.colour.stroke_width(s.width.min(3)),
                    ))
                    .map_err(|e| plot_err(path, e))?;
                }
                x + LEGEND_SAMPLE_PX as i32
            }
            None => x,
        };
        let max_chars = if entry.style.is_some() {
            layout.max_chars
        } else {
            layout.max_chars + (LEGEND_SAMPLE_PX as f64 / (CHAR_EM * 13.0 / 1.24)) as usize
        };
        area.draw(&Text::new(
            fit_label(&entry.label, max_chars),
            (text_x, y),
            font.clone(),
        ))
        .map_err(|e| plot_err(path, e))?;
    }
    let (ax, ay) = area.get_base_pixel();
    marks.push(Mark {
        role: "legend",
        rect: (ax + bx0, ay + by0, ax + bx1, ay + by1),
    });
    Ok(marks)
}

/// Draws the polylines `segments` on `chart` in `style` (dashes in pixels along the line).
fn draw_line<'a, 'b, CT>(
    chart: &mut ChartContext<'a, SVGBackend<'b>, CT>,
    segments: Vec<Vec<CT::From>>,
    style: LineStyle,
    path: &Path,
) -> Result<(), LogError>
where
    CT: CoordTranslate,
    CT::From: Clone + 'static,
{
    let shape = style.colour.stroke_width(style.width);
    for seg in segments {
        if seg.len() < 2 {
            continue;
        }
        match style.dash {
            Dash::Solid => chart
                .draw_series(LineSeries::new(seg, shape))
                .map(|_| ())
                .map_err(|e| plot_err(path, e))?,
            Dash::Dashed { on, off } => chart
                .draw_series(DashedLineSeries::new(seg, on, off, shape))
                .map(|_| ())
                .map_err(|e| plot_err(path, e))?,
        }
    }
    Ok(())
}

/// A label's anchor beside a point at the fraction `at` of the x axis: to the right of the
/// point on the left half, to its left on the right half (so that it stays in the figure).
fn beside(at: f64, v: VPos) -> Pos {
    Pos::new(if at > 0.5 { HPos::Right } else { HPos::Left }, v)
}

/// `label` padded by a space on the side of the point.
fn padded(label: &str, at: f64) -> String {
    if at > 0.5 {
        format!("{label} ")
    } else {
        format!(" {label}")
    }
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

/// A tick of a logarithmic axis: three significant digits, trailing zeros dropped, exponent
/// notation outside 10⁻³…10⁴.
fn log_tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !a.is_finite() {
        return format!("{v}");
    }
    if !(1e-3..1e4).contains(&a) {
        return format!("{v:.1e}");
    }
    let decimals = (2.0 - a.log10().floor()).clamp(0.0, 6.0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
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
    /// Every mode on the V-f panel, not only those of the crossings' band ([`vf_modes`]).
    pub all_modes: bool,
}

/// A chart of [`vg_plot`] (speed against damping or frequency) or [`time_plot`] (time against a
/// value): two linear axes.
type SpeedChart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Canvas of [`vg_plot`] (px) and the width of its legend column.
const VG_SIZE: (u32, u32) = (1100, 860);
const VG_LEGEND_PX: u32 = 210;

/// V-g (damping against speed, with the zero-damping line) above V-f (frequency in Hz against
/// speed), one style per tracked mode ([`line_style`]), the modes that cross emphasized, the
/// crossings marked and labelled with their mode, one legend beside both. The V-f panel shows
/// the modes of the crossings' band ([`vf_modes`]) unless `options.all_modes`.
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
    let crossing_modes: Vec<&str> = flutter
        .iter()
        .map(|p| p.mode.as_str())
        .chain(crossings.1.iter().map(|c| c.mode.as_str()))
        .collect();
    let selection = vf_modes(table, &crossing_modes, options.all_modes);
    let styles: Vec<LineStyle> = (0..table.names.len())
        .map(|j| {
            let s = line_style(j);
            if crossing_modes.contains(&table.names[j].as_str()) {
                s.emphasized()
            } else {
                s
            }
        })
        .collect();
    let vg = Vg {
        path,
        model,
        method,
        table,
        flutter,
        divergence,
        options,
        crossings,
        selection,
        styles,
    };
    svg_file(path, VG_SIZE, None, |root| {
        let (plots, legend) = root.split_horizontally(VG_SIZE.0 - VG_LEGEND_PX);
        let (top, bottom) = plots.split_vertically(VG_SIZE.1 / 2);
        vg.panel(&top, true)?;
        vg.panel(&bottom, false)?;
        draw_legend(&legend, &vg.legend(), path)
    })
}

/// What [`vg_plot`] draws, shared by its two panels and its legend.
struct Vg<'a> {
    path: &'a Path,
    model: &'a str,
    method: &'a str,
    table: &'a ModeTable,
    flutter: &'a [FlutterPoint],
    divergence: &'a [DivergencePoint],
    options: &'a VgOptions,
    /// The damping limit (g) and its crossings (none without one).
    crossings: (f64, Vec<crate::stability::LimitCrossing>),
    selection: VfSelection,
    styles: Vec<LineStyle>,
}

impl Vg<'_> {
    fn nastran(&self) -> bool {
        self.options.damping == DampingAxis::NastranG
    }

    /// The panel's value of mode `j` at speed `i`: its damping (ζ or g) or its frequency (Hz).
    fn value(&self, is_damping: bool, i: usize, j: usize) -> f64 {
        let table = self.table;
        match (is_damping, self.nastran()) {
            (true, true) => table.g_nastran(i, j),
            (true, false) => table.damping(i, j),
            (false, _) => hz(table.frequency(i, j)),
        }
    }

    /// Mode `j`'s finite points (speed, value) on the panel.
    fn series(&self, is_damping: bool, j: usize) -> Vec<(f64, f64)> {
        let table = self.table;
        (0..table.speeds.len())
            .map(|i| (table.speeds[i], self.value(is_damping, i, j)))
            .filter(|p| p.1.is_finite())
            .collect()
    }

    /// The panel's title.
    fn title(&self, is_damping: bool) -> String {
        let (model, method) = (self.model, self.method);
        if is_damping {
            let which = if self.nastran() {
                "Nastran g"
            } else {
                "damping ratio zeta"
            };
            format!("{model}: V-g, {which} ({method})")
        } else {
            match self.selection.band_hz {
                Some(b) => format!("{model}: V-f ({method}), the modes below {b:.1} Hz"),
                None => format!("{model}: V-f ({method})"),
            }
        }
    }

    /// The panel's value axis over `modes`: the damping's range with zero and the damping
    /// limit `limit_y` (if any), or the frequency's from zero, as a V-f diagram is read.
    fn y_range(&self, is_damping: bool, modes: &[usize], limit_y: f64) -> (f64, f64) {
        let ys = modes
            .iter()
            .flat_map(|&j| self.series(is_damping, j).into_iter().map(|p| p.1));
        if is_damping {
            let extra = if self.options.g_limit.is_some() {
                limit_y
            } else {
                0.0
            };
            range_of(ys.chain([0.0, extra]))
        } else {
            let top = ys.fold(0.0, f64::max);
            (0.0, if top > 0.0 { 1.05 * top } else { 1.0 })
        }
    }

    /// The V-g panel (`is_damping`: every mode, the zero line, the damping limit) or the V-f
    /// panel (the selected modes, from zero frequency).
    fn panel(&self, area: &Area, is_damping: bool) -> Result<(), LogError> {
        let (path, options) = (self.path, self.options);
        let nastran = self.nastran();
        let label = match (is_damping, nastran) {
            (true, true) => "Nastran g = 2 Re p / Im p (< 0 stable)",
            (true, false) => "damping ratio zeta (> 0 stable)",
            (false, _) => "frequency (Hz)",
        };
        let all: Vec<usize> = (0..self.table.names.len()).collect();
        let modes = if is_damping {
            &all
        } else {
            &self.selection.shown
        };
        let (u0, u1) = range_of(self.table.speeds.iter().copied());
        let limit_y = self.crossings.0;
        let limit_y = if nastran { limit_y } else { -0.5 * limit_y };
        let (y0, y1) = self.y_range(is_damping, modes, limit_y);
        let mut chart = ChartBuilder::on(area)
            .caption(self.title(is_damping), ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(70)
            .build_cartesian_2d(u0..u1, y0..y1)
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .label_style(("sans-serif", AXIS_FONT))
            .axis_desc_style(("sans-serif", AXIS_FONT))
            .x_desc(if options.speed_label.is_empty() {
                "speed"
            } else {
                options.speed_label.as_str()
            })
            .y_desc(label)
            // no "-0.0": a tick that rounds to zero is printed as 0
            .y_label_formatter(&|v| tick(*v, y1 - y0))
            .x_label_formatter(&|v| tick(*v, u1 - u0))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        if let Some(vd) = options.dive_speed {
            draw_dive_speeds(&mut chart, path, vd, (u0, u1), (y0, y1))?;
        }
        if is_damping && options.g_limit.is_some() {
            draw_g_limit(&mut chart, path, limit_y, &self.crossings, (u0, u1))?;
        }
        if is_damping {
            chart
                .draw_series(LineSeries::new(
                    [(u0, 0.0), (u1, 0.0)],
                    BLACK.stroke_width(1),
                ))
                .map_err(|e| plot_err(path, e))?;
        }
        // The crossing modes last, on top.
        let mut order: Vec<usize> = modes.clone();
        order.sort_by_key(|&j| self.styles[j].width);
        for &j in &order {
            draw_line(
                &mut chart,
                vec![self.series(is_damping, j)],
                self.styles[j],
                path,
            )?;
        }
        draw_flutter_and_divergence(
            &mut chart,
            path,
            self.flutter,
            self.divergence,
            is_damping,
            (u0, u1),
        )
    }

    /// One entry per mode (flutter modes marked), and a note of the modes V-f leaves out.
    fn legend(&self) -> Vec<LegendEntry> {
        let n = self.table.names.len();
        let mut entries: Vec<LegendEntry> = (0..n)
            .map(|j| {
                let name = &self.table.names[j];
                let label = if self.flutter.iter().any(|p| &p.mode == name) {
                    format!("{name} (flutter)")
                } else {
                    name.clone()
                };
                LegendEntry::line(label, self.styles[j])
            })
            .collect();
        if let Some(b) = self.selection.band_hz {
            let hidden = n - self.selection.shown.len();
            entries.push(LegendEntry::text(""));
            entries.push(LegendEntry::text(format!(
                "V-f: {hidden} mode{} above",
                if hidden == 1 { "" } else { "s" }
            )));
            entries.push(LegendEntry::text(format!("{b:.1} Hz not drawn")));
            entries.push(LegendEntry::text("(--plot-all-modes)"));
        }
        entries
    }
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
    for (k, (v, name)) in [(vd, "V_D"), (1.15 * vd, "1.15 V_D")]
        .into_iter()
        .enumerate()
    {
        if v >= u0 && v <= u1 {
            chart
                .draw_series(DashedLineSeries::new(
                    [(v, y0), (v, y1)],
                    8,
                    4,
                    RGBColor(90, 90, 90).stroke_width(1),
                ))
                .map_err(|e| plot_err(path, e))?;
            let at = (v - u0) / (u1 - u0);
            // The second label one row lower: the two lines are close.
            let y = y1 - (k as f64) * 0.06 * (y1 - y0);
            chart
                .draw_series(std::iter::once(Text::new(
                    padded(&format!("{name} {v:.4}"), at),
                    (v, y),
                    TextStyle::from(("sans-serif", 12).into_font()).pos(beside(at, VPos::Top)),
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
            let at = (c.speed - u0) / (u1 - u0);
            EmptyElement::at((c.speed, limit_y))
                + Circle::new((0, 0), 4, RGBColor(120, 120, 120).filled())
                + Text::new(
                    padded(
                        &format!("{}: g = {}: {:.4}", c.mode, crossings.0, c.speed),
                        at,
                    ),
                    (0, 4),
                    TextStyle::from(("sans-serif", 12).into_font()).pos(beside(at, VPos::Top)),
                )
        }))
        .map_err(|e| plot_err(path, e))?;
    Ok(())
}

/// Flutter points (black dots, at zero damping on a damping panel, at their frequency in Hz on
/// a frequency panel) labelled with their mode, and the divergence points within the speed
/// range `u` (red triangles at zero: a static root has zero frequency and zero damping at
/// U_D), labelled.
fn draw_flutter_and_divergence(
    chart: &mut SpeedChart,
    path: &Path,
    flutter: &[FlutterPoint],
    divergence: &[DivergencePoint],
    is_damping: bool,
    (u0, u1): (f64, f64),
) -> Result<(), LogError> {
    for p in flutter {
        let y = if is_damping { 0.0 } else { hz(p.frequency) };
        let at = (p.speed - u0) / (u1 - u0);
        let label = if is_damping {
            format!("{}: flutter {:.4}", p.mode, p.speed)
        } else {
            format!(
                "{}: flutter {:.4}, {:.3} Hz",
                p.mode,
                p.speed,
                hz(p.frequency)
            )
        };
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((p.speed, y))
                    + Circle::new((0, 0), 5, BLACK.filled())
                    + Text::new(
                        padded(&label, at),
                        (0, -4),
                        TextStyle::from(("sans-serif", 13).into_font())
                            .pos(beside(at, VPos::Bottom)),
                    ),
            ))
            .map_err(|e| plot_err(path, e))?;
    }
    for d in divergence.iter().filter(|d| d.speed >= u0 && d.speed <= u1) {
        let at = (d.speed - u0) / (u1 - u0);
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((d.speed, 0.0))
                    + TriangleMarker::new((0, 0), 7, RED.filled())
                    + Text::new(
                        padded(&format!("divergence {:.4}", d.speed), at),
                        (0, 6),
                        ("sans-serif", 13)
                            .into_font()
                            .color(&RED)
                            .pos(beside(at, VPos::Top)),
                    ),
            ))
            .map_err(|e| plot_err(path, e))?;
    }
    Ok(())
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

/// Width of a time plot's canvas and of its legend column (px); height of a panel.
const TIME_WIDTH_PX: u32 = 1100;
const TIME_LEGEND_PX: u32 = 240;
const TIME_PANEL_PX: u32 = 220;

/// Colour of the predicted envelope.
const ENVELOPE: RGBColor = RGBColor(70, 70, 70);

/// The critical mode a [`time_plot`]'s envelopes belong to: its name and growth rate σ (1/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Critical<'a> {
    pub name: &'a str,
    pub sigma: f64,
}

/// Time histories (rows `[t, ...]`), one panel each, a legend beside each panel; around the
/// series a panel asks for ([`Panel::envelopes`]), the envelope `±A e^{σt}` of the critical
/// mode's growth rate σ, A = max_t |y(t)| e^{−σt} (the envelope touches the response from
/// outside).
pub fn time_plot(
    path: &Path,
    title: &str,
    time_label: &str,
    panels: &[Panel],
    history: &[Vec<f64>],
    critical: Critical,
    scale: AmplitudeScale,
) -> Result<(), LogError> {
    let height = TITLE_PX + TIME_PANEL_PX * panels.len().max(1) as u32;
    svg_file(path, (TIME_WIDTH_PX, height), Some(title), |root| {
        let areas = root.split_evenly((panels.len().max(1), 1));
        let plot = TimePlot {
            path,
            time_label,
            history,
            critical,
            scale,
            t: range_of(history.iter().map(|r| r[0])),
        };
        let mut marks = Vec::new();
        for (panel, area) in panels.iter().zip(areas.iter()) {
            marks.extend(plot.panel(panel, area)?);
        }
        Ok(marks)
    })
}

/// What [`time_plot`]'s panels share.
struct TimePlot<'a> {
    path: &'a Path,
    time_label: &'a str,
    history: &'a [Vec<f64>],
    critical: Critical<'a>,
    scale: AmplitudeScale,
    /// The time range.
    t: (f64, f64),
}

/// How one panel of [`time_plot`] draws its values: linear or log, and the envelopes of the
/// series it asks for (series index, `(t, A e^{σt})`).
struct TimeScale {
    log: bool,
    /// The lowest |y| a log panel shows.
    floor: f64,
    envs: Vec<(usize, Vec<(f64, f64)>)>,
}

impl TimeScale {
    /// The value drawn: y, or log10 |y| clipped at the floor.
    fn shown(&self, v: f64) -> f64 {
        if self.log {
            v.abs().max(self.floor).max(f64::MIN_POSITIVE).log10()
        } else {
            v
        }
    }
}

impl TimePlot<'_> {
    /// The panel's scale and envelopes (A = max_t |y(t)| e^{−σt}).
    fn scale_of(&self, panel: &Panel) -> TimeScale {
        let (history, sigma) = (self.history, self.critical.sigma);
        let (t0, t1) = self.t;
        let log = self.scale == AmplitudeScale::Log && panel.response;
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
        let enveloped: Vec<usize> = panel
            .envelopes
            .iter()
            .copied()
            .filter(|&k| k < panel.series.len() && panel.response)
            .collect();
        // A log panel reaches LOG_DECADES below the response's largest value, and no
        // further than LOG_BELOW_ENVELOPE below the lowest point of its envelope (the zero
        // crossings dip to the floor).
        let lowest_envelope = enveloped
            .iter()
            .map(|&k| {
                let a = amp(panel.series[k].1);
                a * (sigma * t0.max(0.0)).exp().min((sigma * t1).exp())
            })
            .filter(|v| *v > 0.0 && v.is_finite())
            .fold(f64::INFINITY, f64::min);
        let floor = (largest * 10f64.powf(-LOG_DECADES))
            .max(lowest_envelope * 10f64.powf(-LOG_BELOW_ENVELOPE))
            .min(largest);
        let envs = enveloped
            .iter()
            .map(|&k| {
                let a = amp(panel.series[k].1);
                (
                    k,
                    history
                        .iter()
                        .map(|r| (r[0], a * (sigma * r[0]).exp()))
                        .collect(),
                )
            })
            .collect();
        TimeScale { log, floor, envs }
    }

    /// One panel: its series, the envelopes it asks for, its legend.
    fn panel(&self, panel: &Panel, area: &Area) -> Result<Vec<Mark>, LogError> {
        let (path, history) = (self.path, self.history);
        let (t0, t1) = self.t;
        let (plot_area, legend) = area.split_horizontally(TIME_WIDTH_PX - TIME_LEGEND_PX);
        let sc = self.scale_of(panel);
        let log = sc.log;
        let shown = |v: f64| sc.shown(v);
        let (y0, y1) = range_of(
            panel
                .series
                .iter()
                .flat_map(|s| history.iter().map(move |r| shown(r[s.1])))
                .chain(sc.envs.iter().flat_map(|e| &e.1).flat_map(|e| {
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
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(8)
            .x_label_area_size(46)
            .y_label_area_size(80)
            .build_cartesian_2d(t0..t1, y0..y1)
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .label_style(("sans-serif", AXIS_FONT))
            .axis_desc_style(("sans-serif", AXIS_FONT))
            .x_desc(self.time_label)
            .y_desc(fit_label(&label, 30))
            .y_label_formatter(&|v| tick(*v, y1 - y0))
            .x_label_formatter(&|v| tick(*v, t1 - t0))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        let entries = self.draw_series(&mut chart, panel, &sc)?;
        draw_legend(&legend, &entries, path)
    }

    /// The panel's series and envelopes drawn; their legend entries.
    fn draw_series(
        &self,
        chart: &mut SpeedChart,
        panel: &Panel,
        sc: &TimeScale,
    ) -> Result<Vec<LegendEntry>, LogError> {
        let (path, history) = (self.path, self.history);
        let mut entries = Vec::new();
        for (k, (name, col)) in panel.series.iter().enumerate() {
            let style = LineStyle {
                width: 1,
                ..line_style(k)
            };
            draw_line(
                chart,
                vec![history.iter().map(|r| (r[0], sc.shown(r[*col]))).collect()],
                style,
                path,
            )?;
            entries.push(LegendEntry::line(
                name.clone(),
                LineStyle { width: 2, ..style },
            ));
        }
        let envelope_style = LineStyle {
            colour: ENVELOPE,
            dash: Dash::Dashed { on: 6, off: 3 },
            width: 1,
        };
        let signs: &[f64] = if sc.log { &[1.0] } else { &[1.0, -1.0] };
        for (_, env) in &sc.envs {
            for sign in signs {
                draw_line(
                    chart,
                    vec![env.iter().map(|e| (e.0, sc.shown(sign * e.1))).collect()],
                    envelope_style,
                    path,
                )?;
            }
        }
        if !sc.envs.is_empty() {
            entries.push(LegendEntry::line(
                format!("envelope {}A e^(σt)", if sc.log { "" } else { "±" }),
                envelope_style,
            ));
            entries.push(LegendEntry::text(format!(
                "of {}, σ = {:.4}",
                self.critical.name, self.critical.sigma
            )));
        }
        Ok(entries)
    }
}

/// Width of an FRF plot's canvas and of its legend column (px); height of a row.
const FRF_WIDTH_PX: u32 = 1200;
const FRF_LEGEND_PX: u32 = 190;
const FRF_ROW_PX: u32 = 240;

/// How [`frf_plot`] draws phases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PhaseDisplay {
    /// Wrapped to [−180°, 180°) ([`wrap_phase_deg`]), the line broken at each wrap.
    #[default]
    Wrapped,
    /// Unwrapped along ω, the RFA's aligned to the exact one at the largest response.
    Unwrapped,
}

/// Magnitude (log–log) and phase (degrees) of FRFs against frequency in Hz (log), exact and
/// RFA overlaid, one row per pair `(name, output row, input column)`; `exact[i]`, `rfa[i]` are
/// the FRF matrices at `omegas[i]` (rad/s; ω = 0, which a log axis cannot show, is left out).
#[allow(clippy::too_many_arguments)]
pub fn frf_plot(
    path: &Path,
    title: &str,
    omegas: &[f64],
    pairs: &[(String, usize, usize)],
    units: &[String],
    exact: &[nalgebra::DMatrix<num_complex::Complex64>],
    rfa: &[nalgebra::DMatrix<num_complex::Complex64>],
    phases: PhaseDisplay,
) -> Result<(), LogError> {
    let rows = pairs.len().max(1);
    let height = TITLE_PX + FRF_ROW_PX * rows as u32;
    let exact_style = LineStyle {
        width: 2,
        ..line_style(0)
    };
    let rfa_style = LineStyle {
        width: 1,
        ..line_style(13)
    };
    svg_file(path, (FRF_WIDTH_PX, height), Some(title), |root| {
        let (plots, legend) = root.split_horizontally(FRF_WIDTH_PX - FRF_LEGEND_PX);
        let panels = plots.split_evenly((rows, 2));
        let shown: Vec<usize> = (0..omegas.len())
            .filter(|&i| omegas[i] > 0.0 && omegas[i].is_finite())
            .collect();
        let f_hz: Vec<f64> = shown.iter().map(|&i| hz(omegas[i])).collect();
        let (f0, f1) = match (f_hz.first(), f_hz.last()) {
            (Some(a), Some(b)) if b > a => (*a, *b),
            _ => (0.1, 1.0),
        };
        let frf = Frf {
            path,
            shown,
            f_hz,
            f: (f0, f1),
            exact,
            rfa,
            styles: (exact_style, rfa_style),
            phases,
        };
        for (p, (name, r, c)) in pairs.iter().enumerate() {
            let unit = units.get(p).filter(|u| !u.is_empty());
            frf.magnitude_panel(&panels[2 * p], name, unit, (*r, *c))?;
            frf.phase_panel(&panels[2 * p + 1], name, (*r, *c))?;
        }
        draw_legend(
            &legend,
            &[
                LegendEntry::line("exact", exact_style),
                LegendEntry::line("RFA state space", rfa_style),
                LegendEntry::text(""),
                LegendEntry::text(match phases {
                    PhaseDisplay::Wrapped => "phase within ±180°",
                    PhaseDisplay::Unwrapped => "phase unwrapped",
                }),
            ],
            path,
        )
    })
}

type Responses = [nalgebra::DMatrix<num_complex::Complex64>];

/// What [`frf_plot`]'s panels share: the frequencies shown (positive and finite) in Hz and
/// their range, the exact and RFA responses, their styles.
struct Frf<'a> {
    path: &'a Path,
    /// Indices of the frequencies shown, and those frequencies in Hz.
    shown: Vec<usize>,
    f_hz: Vec<f64>,
    f: (f64, f64),
    exact: &'a Responses,
    rfa: &'a Responses,
    styles: (LineStyle, LineStyle),
    phases: PhaseDisplay,
}

impl Frf<'_> {
    /// `|g[(r, c)]|` at the frequencies shown (at least the smallest positive number).
    fn magnitude(&self, g: &Responses, (r, c): (usize, usize)) -> Vec<(f64, f64)> {
        self.shown
            .iter()
            .zip(&self.f_hz)
            .map(|(&i, f)| (*f, g[i][(r, c)].norm().max(f64::MIN_POSITIVE)))
            .collect()
    }

    /// The phase of `g[(r, c)]` (deg) at the frequencies shown, unwrapped: a phase passing
    /// −180° continues instead of jumping to +180°.
    fn unwrapped(&self, g: &Responses, (r, c): (usize, usize)) -> Vec<f64> {
        let all = crate::frf::unwrapped_phase_deg(g.iter().map(|m| m[(r, c)]));
        self.shown.iter().map(|&i| all[i]).collect()
    }

    /// The magnitude of the pair `rc` on a log-log panel, exact and RFA.
    fn magnitude_panel(
        &self,
        area: &Area,
        name: &str,
        unit: Option<&String>,
        rc: (usize, usize),
    ) -> Result<(), LogError> {
        let path = self.path;
        let (f0, f1) = self.f;
        let (me, mr) = (self.magnitude(self.exact, rc), self.magnitude(self.rfa, rc));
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
        let mut chart = ChartBuilder::on(area)
            .caption(
                fit_label(
                    &match unit {
                        Some(u) => format!("|{name}| ({u})"),
                        None => format!("|{name}|"),
                    },
                    62,
                ),
                ("sans-serif", 14),
            )
            .margin(6)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d((f0..f1).log_scale(), (lo * 0.8..hi * 1.25).log_scale())
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .label_style(("sans-serif", AXIS_FONT))
            .axis_desc_style(("sans-serif", AXIS_FONT))
            .x_desc("frequency (Hz)")
            .y_desc("magnitude")
            .y_labels(6)
            .y_label_formatter(&|v| format!("{v:.1e}"))
            .x_label_formatter(&|v| log_tick(*v))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        draw_line(&mut chart, vec![me], self.styles.0, path)?;
        draw_line(&mut chart, vec![mr], self.styles.1, path)
    }

    /// The phase's curve: one segment unwrapped, or within ±180° with a new segment at each
    /// wrap (no vertical line across the panel).
    fn segments(&self, values: &[f64]) -> Vec<Vec<(f64, f64)>> {
        let f_hz = &self.f_hz;
        match self.phases {
            PhaseDisplay::Unwrapped => {
                vec![f_hz.iter().copied().zip(values.iter().copied()).collect()]
            }
            PhaseDisplay::Wrapped => {
                let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
                let mut last: Option<f64> = None;
                for (f, v) in f_hz.iter().zip(values) {
                    let w = wrap_phase_deg(*v);
                    if last.is_some_and(|l| (w - l).abs() > 180.0) {
                        out.push(Vec::new());
                    }
                    if let Some(s) = out.last_mut() {
                        s.push((*f, w));
                    }
                    last = Some(w);
                }
                out
            }
        }
    }

    /// The phase of the pair `rc`, the RFA's aligned with the exact one's at the exact
    /// response's largest magnitude.
    fn phase_panel(&self, area: &Area, name: &str, rc: (usize, usize)) -> Result<(), LogError> {
        let path = self.path;
        let (f0, f1) = self.f;
        let (r, c) = rc;
        let (pe, mut pr) = (self.unwrapped(self.exact, rc), self.unwrapped(self.rfa, rc));
        let exact = self.exact;
        let shown = &self.shown;
        let largest = (0..shown.len())
            .max_by(|&a, &b| {
                exact[shown[a]][(r, c)]
                    .norm()
                    .total_cmp(&exact[shown[b]][(r, c)].norm())
            })
            .unwrap_or(0);
        crate::frf::align_phase_deg(&pe, &mut pr, largest);
        let (se, sr) = (self.segments(&pe), self.segments(&pr));
        let (p0, p1) = match self.phases {
            PhaseDisplay::Wrapped => (-190.0, 190.0),
            PhaseDisplay::Unwrapped => range_of(pe.iter().chain(&pr).copied()),
        };
        let mut chart = ChartBuilder::on(area)
            .caption(
                fit_label(
                    &format!(
                        "phase of {name} (deg, {})",
                        match self.phases {
                            PhaseDisplay::Wrapped => "wrapped",
                            PhaseDisplay::Unwrapped => "unwrapped",
                        }
                    ),
                    62,
                ),
                ("sans-serif", 14),
            )
            .margin(6)
            .x_label_area_size(44)
            .y_label_area_size(60)
            .build_cartesian_2d((f0..f1).log_scale(), p0..p1)
            .map_err(|e| plot_err(path, e))?;
        let mut mesh = chart.configure_mesh();
        mesh.x_desc("frequency (Hz)")
            .y_desc("phase (deg)")
            .label_style(("sans-serif", AXIS_FONT))
            .axis_desc_style(("sans-serif", AXIS_FONT))
            .x_label_formatter(&|v| log_tick(*v));
        let wrapped_ticks = |v: &f64| format!("{v:.0}");
        let unwrapped_ticks = |v: &f64| tick(*v, p1 - p0);
        match self.phases {
            PhaseDisplay::Wrapped => mesh.y_labels(9).y_label_formatter(&wrapped_ticks),
            PhaseDisplay::Unwrapped => mesh.y_label_formatter(&unwrapped_ticks),
        };
        mesh.draw().map_err(|e| plot_err(path, e))?;
        draw_line(&mut chart, se, self.styles.0, path)?;
        draw_line(&mut chart, sr, self.styles.1, path)
    }
}

/// One panel of [`curves_plot`]: named `(x, y)` curves and labelled markers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CurvePanel {
    pub y_label: String,
    pub curves: Vec<(String, Vec<(f64, f64)>)>,
    /// `(x, y, label)`: a point drawn as a circle with its label beside it.
    pub markers: Vec<(f64, f64, String)>,
}

/// Width of a curves plot's canvas and of its legend column (px); height of a panel.
const CURVES_WIDTH_PX: u32 = 1100;
const CURVES_LEGEND_PX: u32 = 240;
const CURVES_PANEL_PX: u32 = 240;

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
    let height = TITLE_PX + CURVES_PANEL_PX * panels.len().max(1) as u32;
    svg_file(path, (CURVES_WIDTH_PX, height), Some(title), |root| {
        let areas = root.split_evenly((panels.len().max(1), 1));
        let curves = Curves {
            path,
            x_label,
            x: curves_x_range(panels, log_x),
            log: (log_x, log_y),
        };
        let mut marks = Vec::new();
        for (panel, area) in panels.iter().zip(areas.iter()) {
            marks.extend(curves.panel(panel, area)?);
        }
        Ok(marks)
    })
}

/// Whether a log axis (or any axis) can show `v`: finite, and > 0 on a log axis.
fn curve_shown(v: f64, log: bool) -> bool {
    v.is_finite() && (!log || v > 0.0)
}

/// The x range of [`curves_plot`]'s panels.
fn curves_x_range(panels: &[CurvePanel], log_x: bool) -> (f64, f64) {
    let all_x = panels
        .iter()
        .flat_map(|p| p.curves.iter().flat_map(|c| c.1.iter().map(|q| q.0)))
        .filter(|x| curve_shown(*x, log_x));
    if log_x {
        let (lo, hi) = all_x.fold((f64::INFINITY, 0.0f64), |a, x| (a.0.min(x), a.1.max(x)));
        if lo.is_finite() && hi > lo {
            (lo, hi)
        } else {
            (1.0, 10.0)
        }
    } else {
        range_of(all_x)
    }
}

/// What [`curves_plot`]'s panels share.
struct Curves<'a> {
    path: &'a Path,
    x_label: &'a str,
    x: (f64, f64),
    /// Logarithmic x, y.
    log: (bool, bool),
}

impl Curves<'_> {
    /// One panel on the axes its scales ask for, and its legend.
    fn panel(&self, panel: &CurvePanel, area: &Area) -> Result<Vec<Mark>, LogError> {
        let (path, x_label) = (self.path, self.x_label);
        let ((x0, x1), (log_x, log_y)) = (self.x, self.log);
        let (plot_area, legend) = area.split_horizontally(CURVES_WIDTH_PX - CURVES_LEGEND_PX);
        let ys = panel
            .curves
            .iter()
            .flat_map(|c| c.1.iter().map(|q| q.1))
            .chain(panel.markers.iter().map(|m| m.1))
            .filter(|y| curve_shown(*y, log_y));
        let mut chart = ChartBuilder::on(&plot_area);
        chart.margin(8).x_label_area_size(46).y_label_area_size(80);
        macro_rules! draw {
            ($chart:expr, $xf:expr, $yf:expr) => {{
                let mut chart = $chart.map_err(|e| plot_err(path, e))?;
                chart
                    .configure_mesh()
                    .label_style(("sans-serif", AXIS_FONT))
                    .axis_desc_style(("sans-serif", AXIS_FONT))
                    .x_desc(x_label)
                    .y_desc(fit_label(&panel.y_label, 34))
                    .x_label_formatter(&$xf)
                    .y_label_formatter(&$yf)
                    .draw()
                    .map_err(|e| plot_err(path, e))?;
                self.draw_curves(&mut chart, panel)?;
            }};
        }
        let lin_tick = |v: &f64| tick(*v, x1 - x0);
        let log_ticks = |v: &f64| log_tick(*v);
        if log_y {
            let (lo, hi) = ys.fold((f64::INFINITY, 0.0f64), |a, y| (a.0.min(y), a.1.max(y)));
            let (lo, hi) = if lo.is_finite() && hi > lo {
                (lo / 1.5, hi * 1.5)
            } else {
                (1e-3, 1.0)
            };
            if log_x {
                draw!(
                    chart.build_cartesian_2d((x0..x1).log_scale(), (lo..hi).log_scale()),
                    log_ticks,
                    log_ticks
                );
            } else {
                draw!(
                    chart.build_cartesian_2d(x0..x1, (lo..hi).log_scale()),
                    lin_tick,
                    log_ticks
                );
            }
        } else {
            let (lo, hi) = range_of(ys.chain([0.0]));
            let y_tick = |v: &f64| tick(*v, hi - lo);
            if log_x {
                draw!(
                    chart.build_cartesian_2d((x0..x1).log_scale(), lo..hi),
                    log_ticks,
                    y_tick
                );
            } else {
                draw!(chart.build_cartesian_2d(x0..x1, lo..hi), lin_tick, y_tick);
            }
        }
        let entries: Vec<LegendEntry> = panel
            .curves
            .iter()
            .enumerate()
            .map(|(k, (name, _))| LegendEntry::line(name.clone(), line_style(k)))
            .collect();
        draw_legend(&legend, &entries, path)
    }

    /// The panel's curves (the points its axes can show) and its markers, labelled.
    fn draw_curves<CT>(
        &self,
        chart: &mut ChartContext<SVGBackend, CT>,
        panel: &CurvePanel,
    ) -> Result<(), LogError>
    where
        CT: CoordTranslate<From = (f64, f64)>,
    {
        let path = self.path;
        let ((x0, x1), (log_x, log_y)) = (self.x, self.log);
        for (k, (_, pts)) in panel.curves.iter().enumerate() {
            let kept: Vec<(f64, f64)> = pts
                .iter()
                .copied()
                .filter(|q| curve_shown(q.0, log_x) && curve_shown(q.1, log_y))
                .collect();
            draw_line(chart, vec![kept], line_style(k), path)?;
        }
        for (x, y, label) in &panel.markers {
            if curve_shown(*x, log_x) && curve_shown(*y, log_y) {
                let at = if log_x {
                    (x / x0).ln() / (x1 / x0).ln()
                } else {
                    (x - x0) / (x1 - x0)
                };
                chart
                    .draw_series(std::iter::once(
                        EmptyElement::at((*x, *y))
                            + Circle::new((0, 0), 4, BLACK.filled())
                            + Text::new(
                                padded(label, at),
                                (0, -6),
                                TextStyle::from(("sans-serif", 13).into_font())
                                    .pos(beside(at, VPos::Bottom)),
                            ),
                    ))
                    .map_err(|e| plot_err(path, e))?;
            }
        }
        Ok(())
    }
}

/// One series of a bifurcation diagram (`lco --plot`): `(speed, amplitude, frequency)` points,
/// in order of speed.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LcoSeries {
    pub name: String,
    pub points: Vec<(f64, f64, f64)>,
}

/// A bifurcation diagram in the style of the other plots ([`curves_plot`]): limit-cycle
/// amplitude and, below it, frequency against airspeed, one curve per series (time
/// integration up and down, harmonic balance's stable and unstable branches), the linear
/// flutter speed marked on the speed axis of the amplitude panel.
pub fn lco_plot(
    path: &Path,
    title: &str,
    speed_label: &str,
    amplitude_label: &str,
    series: &[LcoSeries],
    linear_flutter_speed: Option<f64>,
) -> Result<(), LogError> {
    let amplitude = CurvePanel {
        y_label: amplitude_label.to_string(),
        curves: series
            .iter()
            .map(|s| {
                (
                    s.name.clone(),
                    s.points.iter().map(|p| (p.0, p.1)).collect(),
                )
            })
            .collect(),
        markers: linear_flutter_speed
            .map(|u| (u, 0.0, format!("linear flutter {u:.4}")))
            .into_iter()
            .collect(),
    };
    let frequency = CurvePanel {
        y_label: "frequency (Hz)".to_string(),
        curves: series
            .iter()
            .map(|s| {
                (
                    s.name.clone(),
                    // A decayed point has no frequency: left out, not drawn at 0.
                    s.points
                        .iter()
                        .filter(|p| p.2 > 0.0)
                        .map(|p| (p.0, p.2))
                        .collect(),
                )
            })
            .collect(),
        markers: vec![],
    };
    curves_plot(
        path,
        title,
        speed_label,
        &[amplitude, frequency],
        false,
        false,
    )
}
