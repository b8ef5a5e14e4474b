//! What a plot shows: the modes of a V-f panel, the channels of a time plot, and the units a
//! flutter engineer reads (Hz, phase within ±180°).

use crate::error::LogError;
use crate::stability::ModeTable;
use crate::system::IoMaps;

/// rad/s → Hz.
///
/// ```
/// assert!((fluttersim::plot::hz(std::f64::consts::TAU) - 1.0).abs() < 1e-15);
/// ```
pub fn hz(rad_s: f64) -> f64 {
    rad_s / std::f64::consts::TAU
}

/// A phase (degrees) wrapped to [−180°, 180°), as a Bode plot shows it unless asked to unwrap.
///
/// ```
/// use fluttersim::plot::wrap_phase_deg;
/// assert_eq!(wrap_phase_deg(-900.0), -180.0);
/// assert_eq!(wrap_phase_deg(190.0), -170.0);
/// assert_eq!(wrap_phase_deg(-45.0), -45.0);
/// ```
pub fn wrap_phase_deg(deg: f64) -> f64 {
    (deg + 180.0).rem_euclid(360.0) - 180.0
}

/// The band a default V-f panel shows reaches this factor above the highest frequency any
/// mode that crosses (flutter, or a `--g-limit`) reaches over the sweep: room for the modes
/// that coalesce with it, none for the modes far above.
pub const VF_BAND_FACTOR: f64 = 1.5;

/// The modes a V-f panel shows ([`vf_modes`]).
#[derive(Debug, Clone, PartialEq)]
pub struct VfSelection {
    /// Indices into the table's modes, in table order.
    pub shown: Vec<usize>,
    /// The top of the band (Hz); `None` when every mode is shown.
    pub band_hz: Option<f64>,
}

/// The modes that matter for the crossings found: with `crossing_modes` (the names of the
/// modes that flutter or reach a damping limit) empty, or `all`, every mode; else the crossing
/// modes and every mode whose frequency comes within the band `[0, VF_BAND_FACTOR · f_top]`
/// at some speed of the sweep, `f_top` the highest frequency (Hz) a crossing mode reaches.
pub fn vf_modes(table: &ModeTable, crossing_modes: &[&str], all: bool) -> VfSelection {
    let n = table.names.len();
    let crossing: Vec<usize> = (0..n)
        .filter(|&j| crossing_modes.contains(&table.names[j].as_str()))
        .collect();
    let frequencies = |j: usize| {
        (0..table.speeds.len())
            .map(move |i| hz(table.frequency(i, j)))
            .filter(|f| f.is_finite())
    };
    let f_top = crossing
        .iter()
        .flat_map(|&j| frequencies(j))
        .fold(f64::NEG_INFINITY, f64::max);
    if all || crossing.is_empty() || !(f_top.is_finite() && f_top > 0.0) {
        return VfSelection {
            shown: (0..n).collect(),
            band_hz: None,
        };
    }
    let band = VF_BAND_FACTOR * f_top;
    let shown: Vec<usize> = (0..n)
        .filter(|&j| crossing.contains(&j) || frequencies(j).any(|f| f <= band))
        .collect();
    VfSelection {
        band_hz: (shown.len() < n).then_some(band),
        shown,
    }
}

/// Which channels `simulate --plot` draws (`--plot-outputs`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PlotChannel {
    /// The physical outputs (every output with a unit that is not a modal coordinate: a wing's
    /// tip deflection and twist, root bending moment and torque; a section's h and θ), each on
    /// a panel of its own, then the physical loads when all of them fit in
    /// [`MAX_PHYSICAL_PANELS`] panels; a model with none (a modal table): the modal amplitudes.
    Physical,
    /// The modal amplitudes on one panel, the envelope around the critical mode's only.
    Modal,
    /// One output or load by name, on a panel of its own.
    Named(String),
}

/// Panels of the default (physical) time plot, outputs and loads together, beyond which only
/// the outputs are drawn (a section's h, θ, lift and moment: 4; its flap's 6; a wing's 7).
pub const MAX_PHYSICAL_PANELS: usize = 6;

/// `--plot-outputs LIST`: comma-separated names, `physical` and `modal`; empty entries are
/// ignored (an empty list is the default, `physical`).
pub fn parse_plot_outputs(list: &str) -> Vec<PlotChannel> {
    let out: Vec<PlotChannel> = list
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| match s {
            "physical" => PlotChannel::Physical,
            "modal" => PlotChannel::Modal,
            name => PlotChannel::Named(name.to_string()),
        })
        .collect();
    if out.is_empty() {
        vec![PlotChannel::Physical]
    } else {
        out
    }
}

/// One panel of a [`super::time_plot`]: series `(name, column of the history)` on a y axis
/// `label`.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    pub label: String,
    pub series: Vec<(String, usize)>,
    /// Whether the panel shows responses (a log amplitude scale applies) and not an input.
    pub response: bool,
    /// The series (indices into `series`) drawn with the critical mode's predicted envelope.
    pub envelopes: Vec<usize>,
}

/// The panels of a time plot of the channels `which`, from the system's I/O maps, its mode
/// names and the history's columns (`history_names[i]` is column `1 + i`): the gust first
/// when there is one (what the structure responds to), then the channels asked for. The
/// envelope of the critical mode (`critical`) goes around each physical response and, on a
/// modal panel, around that mode's amplitude only.
pub fn time_panels(
    io: &IoMaps,
    modes: &[String],
    history_names: &[String],
    which: &[PlotChannel],
    critical: &str,
    gust: Option<(&str, &str)>,
) -> Result<Vec<Panel>, LogError> {
    let ch = Channels {
        io,
        modes,
        history_names,
        critical,
    };
    let mut panels: Vec<Panel> = Vec::new();
    if let Some((name, unit)) = gust {
        if let Some(c) = ch.column(name) {
            panels.push(Panel {
                label: axis_label(name, unit),
                series: vec![(name.to_string(), c)],
                response: false,
                envelopes: Vec::new(),
            });
        }
    }
    for channel in which {
        let add: Vec<Panel> = match channel {
            PlotChannel::Physical => ch.physical_panels(),
            PlotChannel::Modal => ch.modal().into_iter().collect(),
            PlotChannel::Named(name) => vec![ch.named(name)?],
        };
        for p in add {
            if !panels.contains(&p) {
                panels.push(p);
            }
        }
    }
    Ok(panels)
}

/// `name (unit)`, or `name` without a unit.
fn axis_label(name: &str, unit: &str) -> String {
    if unit.is_empty() {
        name.to_string()
    } else {
        format!("{name} ({unit})")
    }
}

/// What [`time_panels`] chooses from.
struct Channels<'a> {
    io: &'a IoMaps,
    modes: &'a [String],
    history_names: &'a [String],
    critical: &'a str,
}

impl Channels<'_> {
    /// The history's column of the channel `name`.
    fn column(&self, name: &str) -> Option<usize> {
        self.history_names
            .iter()
            .position(|n| n == name)
            .map(|i| 1 + i)
    }

    /// Whether `name` is a mode's amplitude or generalized force.
    fn is_modal(&self, name: &str) -> bool {
        self.modes
            .iter()
            .any(|m| name == m || name.strip_prefix("F_") == Some(m.as_str()))
    }

    /// A panel of the one channel `name`, with the envelope.
    fn single(&self, name: &str, unit: &str) -> Option<Panel> {
        self.column(name).map(|c| Panel {
            label: axis_label(name, unit),
            series: vec![(name.to_string(), c)],
            response: true,
            envelopes: vec![0],
        })
    }

    /// A panel per physical (with a unit, not modal) signal of `list`.
    fn physical(&self, list: &[crate::system::Signal]) -> Vec<Panel> {
        list.iter()
            .filter(|s| !s.unit.is_empty() && !self.is_modal(&s.name))
            .filter_map(|s| self.single(&s.name, &s.unit))
            .collect()
    }

    /// The physical outputs, and the loads too if they fit; the modal amplitudes without any.
    fn physical_panels(&self) -> Vec<Panel> {
        let outputs = self.physical(self.io.outputs());
        let loads = self.physical(self.io.loads());
        if outputs.is_empty() {
            self.modal().into_iter().collect()
        } else if outputs.len() + loads.len() <= MAX_PHYSICAL_PANELS {
            outputs.into_iter().chain(loads).collect()
        } else {
            outputs
        }
    }

    /// The modal amplitudes on one panel, the critical mode's with the envelope.
    fn modal(&self) -> Option<Panel> {
        let series: Vec<(String, usize)> = self
            .modes
            .iter()
            .filter_map(|m| self.column(m).map(|c| (m.clone(), c)))
            .collect();
        (!series.is_empty()).then(|| Panel {
            label: "modal amplitudes q".into(),
            envelopes: series
                .iter()
                .position(|s| s.0 == self.critical)
                .into_iter()
                .collect(),
            series,
            response: true,
        })
    }

    /// The output or load `name`, or the error listing those the history has.
    fn named(&self, name: &str) -> Result<Panel, LogError> {
        let io = self.io;
        let unit = io
            .outputs()
            .iter()
            .chain(io.loads())
            .find(|s| s.name == name)
            .map(|s| s.unit.as_str());
        unit.and_then(|u| self.single(name, u)).ok_or_else(|| {
            let available: Vec<&str> = io
                .outputs()
                .iter()
                .chain(io.loads())
                .map(|s| s.name.as_str())
                .filter(|n| self.column(n).is_some())
                .collect();
            LogError::UnknownPlotChannel {
                name: name.to_string(),
                available: available.join(", "),
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_complex::Complex64;

    fn table(freqs_rad_s: &[[f64; 3]]) -> ModeTable {
        ModeTable {
            speeds: (0..freqs_rad_s.len()).map(|i| 10.0 * i as f64).collect(),
            names: vec!["bending1".into(), "torsion1".into(), "bending2".into()],
            eigenvalues: freqs_rad_s
                .iter()
                .map(|row| row.iter().map(|w| Complex64::new(-0.1, *w)).collect())
                .collect(),
        }
    }

    /// The V-f band: the crossing mode's highest frequency × 1.5; a mode that enters the band
    /// at any speed is shown; with no crossing, or `--plot-all-modes`, all are.
    #[test]
    fn the_vf_panel_shows_the_modes_of_the_crossings() {
        // Goland-like: bending1 ~ 49 rad/s, torsion1 87 → 70 (the flutter mode), bending2 ~ 300.
        let t = table(&[
            [49.0, 87.0, 310.0],
            [52.0, 78.0, 305.0],
            [60.0, 70.0, 300.0],
        ]);
        let s = vf_modes(&t, &["torsion1"], false);
        assert_eq!(s.shown, vec![0, 1]);
        let band = s.band_hz.unwrap();
        assert!(
            (band - 1.5 * 87.0 / std::f64::consts::TAU).abs() < 1e-12,
            "{band}"
        );
        assert_eq!(vf_modes(&t, &["torsion1"], true).shown, vec![0, 1, 2]);
        assert_eq!(vf_modes(&t, &["torsion1"], true).band_hz, None);
        assert_eq!(vf_modes(&t, &[], false).shown, vec![0, 1, 2]);
        assert_eq!(vf_modes(&t, &["no such mode"], false).band_hz, None);
        // bending2 falls into the band at the last speed: shown.
        let t = table(&[
            [49.0, 87.0, 310.0],
            [52.0, 78.0, 200.0],
            [60.0, 70.0, 130.0],
        ]);
        assert_eq!(vf_modes(&t, &["torsion1"], false).shown, vec![0, 1, 2]);
        assert_eq!(vf_modes(&t, &["torsion1"], false).band_hz, None);
        // A crossing of the highest mode shows everything below it.
        let t = table(&[[49.0, 87.0, 310.0]]);
        assert_eq!(vf_modes(&t, &["bending2"], false).shown, vec![0, 1, 2]);
    }

    #[test]
    fn phases_wrap_to_plus_minus_180_and_hz_is_rad_s_over_two_pi() {
        for (deg, wrapped) in [
            (0.0, 0.0),
            (179.0, 179.0),
            (180.0, -180.0),
            (-180.0, -180.0),
            (-181.0, 179.0),
            (-900.0, -180.0),
            (725.0, 5.0),
            (-359.5, 0.5),
        ] {
            let w = wrap_phase_deg(deg);
            assert!(
                (w - wrapped).abs() < 1e-12,
                "{deg} → {w}, expected {wrapped}"
            );
        }
        assert!(wrap_phase_deg(f64::NAN).is_nan());
        assert!((hz(2.0 * std::f64::consts::PI * 11.14) - 11.14).abs() < 1e-12);
    }

    #[test]
    fn plot_outputs_lists() {
        use PlotChannel::*;
        assert_eq!(parse_plot_outputs(""), vec![Physical]);
        assert_eq!(parse_plot_outputs(" , "), vec![Physical]);
        assert_eq!(
            parse_plot_outputs("modal, tip_twist,physical"),
            vec![Modal, Named("tip_twist".into()), Physical]
        );
    }
}
