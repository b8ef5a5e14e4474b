//! Line styles that never repeat within a plot, and legends that fit their column.

use plotters::style::RGBColor;

/// Ten colours (Tableau 10, the default cycle of Matplotlib), in order of use.
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// How a line is stroked: solid, or dashes of `on` pixels separated by `off` pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dash {
    Solid,
    Dashed { on: u32, off: u32 },
}

/// The dash patterns, in order of use: solid, long dashes, dots.
pub const DASHES: [Dash; 3] = [
    Dash::Solid,
    Dash::Dashed { on: 9, off: 4 },
    Dash::Dashed { on: 2, off: 3 },
];

/// Series a plot can draw before a style repeats: every colour solid, then dashed, then dotted.
pub const DISTINCT_STYLES: usize = PALETTE.len() * DASHES.len();

/// Stroke width of an ordinary series (px).
pub const LINE_WIDTH: u32 = 2;
/// Stroke width of an emphasized series (the flutter mode, px).
pub const EMPHASIZED_WIDTH: u32 = 4;

/// A series' colour, dash pattern and width.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineStyle {
    pub colour: RGBColor,
    pub dash: Dash,
    pub width: u32,
}

impl LineStyle {
    /// The same line, drawn [`EMPHASIZED_WIDTH`] wide.
    pub fn emphasized(self) -> Self {
        Self {
            width: EMPHASIZED_WIDTH,
            ..self
        }
    }
}

/// The style of the `k`-th series of a plot: colour `k mod 10`, dash pattern `k div 10`, so
/// that no two of the first [`DISTINCT_STYLES`] series look alike (beyond, they cycle).
pub fn line_style(k: usize) -> LineStyle {
    let k = k % DISTINCT_STYLES;
    LineStyle {
        colour: PALETTE[k % PALETTE.len()],
        dash: DASHES[k / PALETTE.len()],
        width: LINE_WIDTH,
    }
}

/// Font size of a legend as plotters takes it (it writes `font-size` = size / 1.24 in the SVG:
/// 12 → 9.7 px).
pub const LEGEND_FONT: u32 = 13;
/// Height of a legend row (px).
pub const LEGEND_ROW_PX: u32 = 16;
/// Padding inside a legend box and between the box and its column (px).
pub const LEGEND_PAD_PX: u32 = 6;
/// Length of a legend's line sample and the gap after it (px).
pub const LEGEND_SAMPLE_PX: u32 = 30;
/// Upper bound of the average advance of a character of the legend font, in em: measured in
/// Chromium on Debian (sans-serif = DejaVu Sans) over every legend label of the plots
/// `tests/plots/check_plots.sh` draws, the widest average was 0.603 em ("moment", 2026-12-24);
/// that check fails if a label leaves its box.
pub const CHAR_EM: f64 = 0.66;

/// How many entries a legend of `entries` rows shows in a box of `height_px` (the rest are
/// summarized by a last row "+N more"), and how many characters of a label fit in `width_px`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LegendLayout {
    /// Entries drawn.
    pub shown: usize,
    /// Entries left out, summarized by the row "+N more" (0: none, no such row).
    pub more: usize,
    /// Characters of a label that fit beside its sample ([`fit_label`]).
    pub max_chars: usize,
    /// Height of the legend's box (px).
    pub box_height_px: u32,
}

/// The layout of a legend of `entries` rows in a column `width_px` × `height_px`: all of them
/// when they fit, else as many as fit less one and the row "+N more".
pub fn legend_layout(entries: usize, width_px: u32, height_px: u32) -> LegendLayout {
    let inner = height_px.saturating_sub(4 * LEGEND_PAD_PX);
    let rows = (inner / LEGEND_ROW_PX) as usize;
    let (shown, more) = if entries <= rows {
        (entries, 0)
    } else {
        let shown = rows.saturating_sub(1);
        (shown, entries - shown)
    };
    let drawn_rows = shown + usize::from(more > 0);
    let char_px = CHAR_EM * f64::from(LEGEND_FONT) / 1.24;
    let text_px = width_px.saturating_sub(4 * LEGEND_PAD_PX + LEGEND_SAMPLE_PX);
    LegendLayout {
        shown,
        more,
        max_chars: (f64::from(text_px) / char_px).floor() as usize,
        box_height_px: drawn_rows as u32 * LEGEND_ROW_PX + 2 * LEGEND_PAD_PX,
    }
}

/// `label`, cut to `max_chars` characters with a final "…" when longer.
pub fn fit_label(label: &str, max_chars: usize) -> String {
    if label.chars().count() <= max_chars {
        label.to_string()
    } else {
        let mut s: String = label.chars().take(max_chars.saturating_sub(1)).collect();
        s.push('…');
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// No two of the first 30 series share colour and dash (issue 34: bending1 and bending3
    /// were the same blue), and every plot of up to 20 series is unique by a margin.
    #[test]
    fn styles_never_repeat_within_a_plot() {
        for n in 1..=DISTINCT_STYLES {
            let mut seen = std::collections::HashSet::new();
            for k in 0..n {
                let s = line_style(k);
                assert!(
                    seen.insert((s.colour.0, s.colour.1, s.colour.2, s.dash)),
                    "series {k} of {n} repeats a style"
                );
            }
        }
        assert_eq!(DISTINCT_STYLES, 30);
        assert_eq!(
            line_style(DISTINCT_STYLES),
            line_style(0),
            "they cycle after 30"
        );
        assert_eq!(line_style(3).emphasized().width, EMPHASIZED_WIDTH);
        assert_eq!(line_style(3).emphasized().colour, line_style(3).colour);
    }

    /// A legend shows every entry that fits; beyond, one row fewer and "+N more", never taller
    /// than its column; labels are cut to the column's width.
    #[test]
    fn legends_fit_their_column() {
        let all = legend_layout(4, 200, 400);
        assert_eq!((all.shown, all.more), (4, 0));
        assert_eq!(all.box_height_px, 4 * LEGEND_ROW_PX + 2 * LEGEND_PAD_PX);
        for h in [0, 10, 40, 100, 250, 1000] {
            for n in [0, 1, 5, 16, 40, 200] {
                let l = legend_layout(n, 200, h);
                assert_eq!(l.shown + l.more, n, "{n} entries in {h} px");
                if n > 0 && h >= 4 * LEGEND_PAD_PX + 2 * LEGEND_ROW_PX {
                    assert!(
                        l.box_height_px + 2 * LEGEND_PAD_PX <= h,
                        "{n} in {h}: {l:?}"
                    );
                }
            }
        }
        // 16 entries in a 210 px panel (the Goland simulate plot of issue 34).
        let g = legend_layout(16, 220, 210);
        assert_eq!((g.shown, g.more), (10, 6));
        assert_eq!(fit_label("bending1", 20), "bending1");
        assert_eq!(fit_label("root_bending_moment (N m)", 10), "root_bend…");
        assert_eq!(fit_label("abc", 0), "…");
        assert_eq!(fit_label("", 0), "");
    }
}
