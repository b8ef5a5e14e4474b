//! The aeroelastic system: the one validated, physics-level object every analysis takes.
//!
//! ```text
//! AeroelasticSystem = structure (M, C, K, g, names)
//!                   + aerodynamics (Theodorsen section | table of Q(k) | strip wing), gust column
//!                   + density ρ, reference semichord b (k = ωb/U)
//!                   + I/O maps: outputs y = O q, inputs F = B_f u, loads y_L = L F_aero (named)
//! ```
//!
//! Builders ([`crate::section`], the modal and wing forms of the model file) make one; nothing
//! below knows what the coordinates mean. The I/O maps say it: a typical section's outputs are
//! `h = b q₀` and `θ = q₁`, its loads `L = −F₀/b`, `M = F₁`; a modal model's outputs are its
//! modal coordinates and its loads the generalized aerodynamic forces.
//!
//! The state-space outputs are, in order: the displacement outputs `O q`, their rates `O q̇`
//! (named `<name>_dot`), then the loads `L F_aero` (F_aero over all rows of Q, the apparent-mass
//! force included): all that the output layer reads to log them.

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::aero::Aero;
use crate::error::{LinalgError, SystemError};
use crate::structure::{Structure, WindOffMode};
use crate::units::UnitSystem;

/// A named channel (an output, input or load) with its unit and what it is.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Signal {
    pub name: String,
    pub unit: String,
    /// What the channel is, set by [`IoMaps`] from the maps themselves (not from the name);
    /// [`SignalKind::Other`] until then. Not written to reports.
    #[serde(skip)]
    pub kind: SignalKind,
}

impl Signal {
    /// A channel of kind [`SignalKind::Other`] ([`IoMaps::new`] sets its maps' kinds).
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            unit: unit.into(),
            kind: SignalKind::Other,
        }
    }

    /// Whether this is a displacement output `O q`.
    pub fn is_displacement(&self) -> bool {
        self.kind == SignalKind::Displacement
    }

    /// Whether this is the rate `O q̇` of a displacement output.
    pub fn is_rate(&self) -> bool {
        matches!(self.kind, SignalKind::Rate { .. })
    }
}

/// What a [`Signal`] of a system's I/O maps is: how analyses address outputs and inputs,
/// instead of by their names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum SignalKind {
    /// A displacement output, a row of `O q`.
    Displacement,
    /// The rate `O q̇` of the displacement output `of` (its index among the outputs).
    Rate { of: usize },
    /// A load, a row of `L F_aero`.
    Load,
    /// An input whose column of `B_f` acts on the coordinate `coordinate` alone: the
    /// generalized force on that coordinate (a section's plunge force, a modal model's
    /// `force:<mode>`).
    Force { coordinate: usize },
    /// An input acting on several coordinates (a wing's tip force on each bending mode).
    Combined,
    /// A channel that is not one of a system's maps (a closed loop's actuator positions).
    Other,
}

/// An input of a system, found through its [`IoMaps`] ([`IoMaps::input`],
/// [`IoMaps::force_input`]): its column of `B_f` and of the state space's `B`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct InputId(usize);

impl InputId {
    /// The input's index among the system's inputs.
    pub fn index(self) -> usize {
        self.0
    }
}

/// Where a state space puts the outputs of maps with `displacements` displacement outputs, in
/// the order of [`IoMaps::all_outputs`]: the displacements, their rates, the loads. What the
/// output layer indexes, so that nothing repeats the order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputRows {
    displacements: usize,
}

impl OutputRows {
    /// The rows of maps with `displacements` displacement outputs.
    pub fn new(displacements: usize) -> Self {
        Self { displacements }
    }
    /// The row of displacement output `i`.
    pub fn displacement(self, i: usize) -> usize {
        i
    }
    /// The row of the rate of displacement output `i`.
    pub fn rate(self, i: usize) -> usize {
        self.displacements + i
    }
    /// The row of load `j`.
    pub fn load(self, j: usize) -> usize {
        2 * self.displacements + j
    }
}

/// The rows of `outputs` (a state space's, [`crate::statespace::StateSpace::outputs`]) that
/// are not rates: the displacement outputs, the loads and any loop outputs.
pub fn rows_without_rates(outputs: &[Signal]) -> Vec<usize> {
    (0..outputs.len())
        .filter(|&i| !outputs[i].is_rate())
        .collect()
}

/// The named maps between the coordinates and the physical world.
#[derive(Debug, Clone, PartialEq)]
pub struct IoMaps {
    outputs: Vec<Signal>,
    output_map: DMatrix<f64>,
    inputs: Vec<Signal>,
    input_map: DMatrix<f64>,
    loads: Vec<Signal>,
    load_map: DMatrix<f64>,
    /// Two outputs whose largest absolute value bounds a simulation (`|h|/b`, `|θ|`): (output
    /// index, weight).
    amplitude: Vec<(usize, f64)>,
}

impl IoMaps {
    /// Builds the maps; shapes are checked against the structure and aerodynamics by
    /// [`AeroelasticSystem::new`].
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        outputs: Vec<Signal>,
        output_map: DMatrix<f64>,
        inputs: Vec<Signal>,
        input_map: DMatrix<f64>,
        loads: Vec<Signal>,
        load_map: DMatrix<f64>,
        amplitude: Vec<(usize, f64)>,
    ) -> Self {
        Self {
            outputs,
            output_map,
            inputs,
            input_map,
            loads,
            load_map,
            amplitude,
        }
        .with_kinds()
    }

    /// The maps with each signal's [`SignalKind`] read from them: outputs displacements, loads
    /// loads, an input a [`SignalKind::Force`] on the one coordinate its column of `B_f`
    /// touches, else [`SignalKind::Combined`].
    fn with_kinds(mut self) -> Self {
        for s in &mut self.outputs {
            s.kind = SignalKind::Displacement;
        }
        for s in &mut self.loads {
            s.kind = SignalKind::Load;
        }
        let map = &self.input_map;
        for (j, s) in self.inputs.iter_mut().enumerate() {
            // The builders write exact zeros off the coordinates an input acts on.
            let touched: Vec<usize> = if j < map.ncols() {
                (0..map.nrows())
                    .filter(|&i| map[(i, j)].abs() > 0.0)
                    .collect()
            } else {
                Vec::new()
            };
            s.kind = match touched.as_slice() {
                [coordinate] => SignalKind::Force {
                    coordinate: *coordinate,
                },
                _ => SignalKind::Combined,
            };
        }
        self
    }

    /// The default maps of a model in modal coordinates: outputs the coordinates themselves,
    /// inputs a generalized force on each, loads the generalized aerodynamic forces (and any
    /// extra load rows, named by `extra`).
    pub fn modal(names: &[String], rows: usize, extra: &[Signal], units: UnitSystem) -> Self {
        let n = names.len();
        let outputs = names.iter().map(|m| Signal::new(m.clone(), "")).collect();
        let inputs = names
            .iter()
            .map(|m| Signal::new(format!("force:{m}"), units.force()))
            .collect();
        let mut loads: Vec<Signal> = names
            .iter()
            .map(|m| Signal::new(format!("F_{m}"), units.force()))
            .collect();
        loads.extend(extra.iter().cloned());
        Self::new(
            outputs,
            DMatrix::identity(n, n),
            inputs,
            DMatrix::identity(n, n),
            loads,
            DMatrix::identity(rows.max(n), rows.max(n)),
            Vec::new(),
        )
    }

    pub fn outputs(&self) -> &[Signal] {
        &self.outputs
    }
    /// `O` (outputs × n).
    pub fn output_map(&self) -> &DMatrix<f64> {
        &self.output_map
    }
    pub fn inputs(&self) -> &[Signal] {
        &self.inputs
    }
    /// `B_f` (n × inputs).
    pub fn input_map(&self) -> &DMatrix<f64> {
        &self.input_map
    }
    pub fn loads(&self) -> &[Signal] {
        &self.loads
    }
    /// `L` (loads × rows of Q).
    pub fn load_map(&self) -> &DMatrix<f64> {
        &self.load_map
    }
    /// Outputs bounding a simulation's amplitude, with weights (empty: every displacement
    /// output, weight 1).
    pub fn amplitude(&self) -> &[(usize, f64)] {
        &self.amplitude
    }

    /// Every state-space output signal: displacements, rates, loads.
    pub fn all_outputs(&self, units: UnitSystem) -> Vec<Signal> {
        let mut out = self.outputs.clone();
        out.extend(self.outputs.iter().enumerate().map(|(of, s)| Signal {
            name: format!("{}_dot", s.name),
            unit: if s.unit.is_empty() {
                format!("1/{}", units.time())
            } else {
                format!("{}/{}", s.unit, units.time())
            },
            kind: SignalKind::Rate { of },
        }));
        out.extend(self.loads.iter().cloned());
        out
    }

    /// Index of the input named `name`.
    pub fn input_index(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|s| s.name == name)
    }

    /// The input named `name`.
    pub fn input(&self, name: &str) -> Result<InputId, SystemError> {
        self.input_index(name)
            .map(InputId)
            .ok_or_else(|| SystemError::InvalidValue {
                field: "input".into(),
                value: name.into(),
                expected: format!("one of the model's inputs: {}", self.input_names()),
            })
    }

    /// The generalized force on `coordinate` alone (the first input whose column of `B_f`
    /// touches that coordinate only, [`SignalKind::Force`]).
    pub fn force_input(&self, coordinate: usize) -> Result<InputId, SystemError> {
        self.inputs
            .iter()
            .position(|s| s.kind == SignalKind::Force { coordinate })
            .map(InputId)
            .ok_or_else(|| SystemError::InvalidValue {
                field: "input".into(),
                value: format!("a force on coordinate {coordinate}"),
                expected: format!(
                    "an input acting on that coordinate alone; the model's inputs: {}",
                    self.input_names()
                ),
            })
    }

    /// The signal of the input `id` (`None` for a handle from a system with more inputs).
    pub fn input_signal(&self, id: InputId) -> Option<&Signal> {
        self.inputs.get(id.0)
    }

    fn input_names(&self) -> String {
        self.inputs
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// What a model looks like in Foxglove's 3D panel.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Visual {
    /// Nothing to draw.
    None,
    /// A typical section: a plate of chord 2b, its elastic axis `a` semichords aft of
    /// mid-chord; plunge output 0 (down), pitch output 1 (nose-up); with a flap hinged `hinge`
    /// semichords aft of mid-chord, its rotation output 2 (trailing edge down).
    Section {
        semichord: f64,
        a: f64,
        hinge: Option<f64>,
    },
    /// A straight wing: stations along the span with deflection (down) and twist (nose-up) as
    /// rows over the coordinates.
    Wing(WingVisual),
}

/// The deformed planform of a straight wing.
#[derive(Debug, Clone, PartialEq)]
pub struct WingVisual {
    /// Spanwise stations y from the root.
    pub stations: Vec<f64>,
    /// Chord.
    pub chord: f64,
    /// Elastic axis aft of the leading edge.
    pub elastic_axis: f64,
    /// Deflection (positive down) at each station (stations × n).
    pub deflection: DMatrix<f64>,
    /// Twist (nose-up) at each station (stations × n).
    pub twist: DMatrix<f64>,
    /// A trailing-edge flap drawn rotating about its hinge, if the wing has one.
    pub flap: Option<WingFlapVisual>,
}

/// A wing's trailing-edge flap in the 3D view: the planform aft of the hinge between `y0` and
/// `y1`, rotated (trailing edge down) by the coordinate `coordinate`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WingFlapVisual {
    /// The span range from the root (stations of the view fall on both ends).
    pub y0: f64,
    pub y1: f64,
    /// The hinge line aft of the leading edge.
    pub hinge: f64,
    /// The coordinate that is the flap's rotation β (trailing edge down).
    pub coordinate: usize,
}

/// A validated aeroelastic system.
#[derive(Debug, Clone, PartialEq)]
pub struct AeroelasticSystem {
    name: String,
    structure: Structure,
    aero: Aero,
    density: f64,
    semichord: f64,
    io: IoMaps,
    units: UnitSystem,
    visual: Visual,
    wind_off: Vec<WindOffMode>,
    hysteretic_modal: DMatrix<f64>,
}

impl AeroelasticSystem {
    /// Checks that the parts fit together: Q is rows × n with rows ≥ n, O is outputs × n, B_f is
    /// n × inputs, L is loads × rows; names match the maps; ρ > 0, b > 0; the amplitude bound
    /// refers to outputs that exist.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: impl Into<String>,
        structure: Structure,
        aero: Aero,
        density: f64,
        semichord: f64,
        io: IoMaps,
        units: UnitSystem,
        visual: Visual,
    ) -> Result<Self, SystemError> {
        check_parts(&structure, &aero, density, semichord)?;
        check_maps(&io, structure.dof(), aero.rows())?;
        let wind_off = structure.wind_off_modes()?;
        let hysteretic_modal = structure.hysteretic_modal_damping()?;
        Ok(Self {
            name: name.into(),
            structure,
            aero,
            density,
            semichord,
            io,
            units,
            visual,
            wind_off,
            hysteretic_modal,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }
    pub fn structure(&self) -> &Structure {
        &self.structure
    }
    pub fn aero(&self) -> &Aero {
        &self.aero
    }
    /// Air density ρ.
    pub fn density(&self) -> f64 {
        self.density
    }
    /// Reference semichord b (k = ωb/U).
    pub fn semichord(&self) -> f64 {
        self.semichord
    }
    pub fn io(&self) -> &IoMaps {
        &self.io
    }
    pub fn units(&self) -> UnitSystem {
        self.units
    }
    pub fn visual(&self) -> &Visual {
        &self.visual
    }
    /// Number of generalized coordinates n.
    pub fn dof(&self) -> usize {
        self.structure.dof()
    }
    /// The wind-off modes (computed once).
    pub fn wind_off_modes(&self) -> &[WindOffMode] {
        &self.wind_off
    }
    /// Highest wind-off frequency (a frequency scale; 0 only if every mode is rigid).
    pub fn omega_max(&self) -> f64 {
        self.wind_off
            .iter()
            .map(|m| m.frequency)
            .fold(0.0, f64::max)
    }
    /// The hysteretic damping as one viscous matrix, `g ω_i` on each mass-normalised mode
    /// ([`Structure::hysteretic_modal_damping`]).
    pub fn hysteretic_modal_damping(&self) -> &DMatrix<f64> {
        &self.hysteretic_modal
    }

    /// The same system without hysteretic damping (g = 0): what a rational fit of Q(k) is
    /// checked on, since g does not enter it.
    pub fn without_hysteretic_damping(&self) -> Self {
        let mut s = self.clone();
        s.structure = s.structure.without_hysteretic_damping();
        s.hysteretic_modal = DMatrix::zeros(s.hysteretic_modal.nrows(), s.hysteretic_modal.ncols());
        s
    }

    /// The same system at another air density.
    pub fn with_density(&self, density: f64) -> Result<Self, SystemError> {
        if !(density.is_finite() && density > 0.0) {
            return Err(SystemError::InvalidValue {
                field: "density".into(),
                value: format!("{density:?}"),
                expected: "a finite density > 0".into(),
            });
        }
        let mut s = self.clone();
        s.density = density;
        Ok(s)
    }

    /// A system in modal coordinates with the default modal I/O maps ([`IoMaps::modal`]):
    /// outputs the coordinates, inputs a force on each, loads the generalized aerodynamic forces
    /// and any extra load rows (named by `extra`).
    pub fn modal(
        name: impl Into<String>,
        structure: Structure,
        aero: Aero,
        density: f64,
        semichord: f64,
        extra: &[Signal],
        units: UnitSystem,
    ) -> Result<Self, SystemError> {
        let rows = aero.rows();
        if rows != structure.dof() + extra.len() {
            return Err(SystemError::Shape {
                field: "aero".into(),
                found: format!("{rows} rows"),
                expected: format!(
                    "{} rows: one per mode and one per named load row",
                    structure.dof() + extra.len()
                ),
            });
        }
        let io = IoMaps::modal(structure.names(), rows, extra, units);
        Self::new(
            name,
            structure,
            aero,
            density,
            semichord,
            io,
            units,
            Visual::None,
        )
    }

    /// The same physics in coordinates `q = Φ η` (Φ n × n invertible, the new coordinates
    /// named `names`): `ΦᵀMΦ`, `ΦᵀCΦ`, `ΦᵀKΦ`, `Q' = [Φᵀ Q_g Φ; Q_e Φ]`, outputs `O Φ`, inputs
    /// `Φᵀ B_f`, loads `L [Φ⁻ᵀ 0; 0 I]`: every physical output is unchanged.
    pub fn transformed(&self, phi: &DMatrix<f64>, names: Vec<String>) -> Result<Self, SystemError> {
        let n = self.dof();
        if phi.shape() != (n, n) {
            return Err(SystemError::Shape {
                field: "phi".into(),
                found: format!("{}x{}", phi.nrows(), phi.ncols()),
                expected: format!("{n}x{n}"),
            });
        }
        let inv_t = phi
            .clone()
            .try_inverse()
            .ok_or_else(|| SystemError::InvalidValue {
                field: "phi".into(),
                value: "a singular matrix".into(),
                expected: "an invertible change of coordinates".into(),
            })?
            .transpose();
        let structure = self.structure.transformed(phi, names)?;
        let rows = self.aero.rows();
        let mut block = DMatrix::identity(rows, rows);
        block.view_mut((0, 0), (n, n)).copy_from(&inv_t);
        let io = IoMaps {
            output_map: self.io.output_map() * phi,
            input_map: phi.transpose() * self.io.input_map(),
            load_map: self.io.load_map() * block,
            ..self.io.clone()
        }
        .with_kinds();
        let aero = Aero::Transformed {
            inner: Box::new(self.aero.clone()),
            phi: phi.clone(),
        };
        Self::new(
            self.name.clone(),
            structure,
            aero,
            self.density,
            self.semichord,
            io,
            self.units,
            self.visual.clone(),
        )
    }

    /// Independent systems as one (same density, semichord and units): block-diagonal
    /// structure and aerodynamics, coordinates named `<system>.<coordinate>`, modal I/O maps.
    pub fn stacked(
        name: impl Into<String>,
        parts: &[AeroelasticSystem],
    ) -> Result<Self, SystemError> {
        let first = parts.first().ok_or_else(|| SystemError::Shape {
            field: "parts".into(),
            found: "no systems".into(),
            expected: "at least one system".into(),
        })?;
        check_stackable(parts, first)?;
        let n: usize = parts.iter().map(|p| p.dof()).sum();
        let block = |f: &dyn Fn(&Structure) -> &DMatrix<f64>| {
            let mut m = DMatrix::zeros(n, n);
            let mut o = 0;
            for p in parts {
                let d = p.dof();
                m.view_mut((o, o), (d, d)).copy_from(f(&p.structure));
                o += d;
            }
            m
        };
        let g = first.structure.hysteretic_g();
        let names: Vec<String> = parts
            .iter()
            .flat_map(|p| {
                p.structure
                    .names()
                    .iter()
                    .map(move |c| format!("{}.{c}", p.name))
            })
            .collect();
        let structure = Structure::new(
            block(&|s| s.mass()),
            block(&|s| s.damping()),
            block(&|s| s.stiffness()),
            g,
            names,
            "",
        )?;
        let aero = Aero::Stacked(parts.iter().map(|p| p.aero.clone()).collect());
        let extra: Vec<Signal> = parts
            .iter()
            .flat_map(|p| {
                let d = p.dof();
                (d..p.aero.rows()).map(move |r| Signal::new(format!("{}.row{r}", p.name), ""))
            })
            .collect();
        Self::modal(
            name,
            structure,
            aero,
            first.density,
            first.semichord,
            &extra,
            first.units,
        )
    }

    /// The same system with its aerodynamics replaced by a table of its own Q(k) (and gust
    /// column) at the knots `k`: what a panel code would hand over.
    pub fn tabulated(
        &self,
        k: &[f64],
        interpolation: crate::aero::table::Interpolation,
    ) -> Result<Self, SystemError> {
        use crate::aero::table::{AeroTable, Tabulated};
        let q = Tabulated::new(
            k.to_vec(),
            k.iter().map(|&k| self.aero.q(k)).collect(),
            interpolation,
            "table",
        )?;
        let gust = if self.aero.has_gust() {
            let values: Vec<DMatrix<Complex64>> = k
                .iter()
                .map(|&k| {
                    self.aero
                        .gust_column(k)
                        .unwrap_or_else(|| DMatrix::zeros(self.aero.rows(), 1))
                })
                .collect();
            Some(Tabulated::new(k.to_vec(), values, interpolation, "gust")?)
        } else {
            None
        };
        let mut s = self.clone();
        s.aero = Aero::Table(AeroTable::new(q, gust)?);
        Ok(s)
    }

    /// The generalized aerodynamic forces `Q(k)` (n × n).
    pub fn q(&self, k: f64) -> DMatrix<Complex64> {
        let n = self.dof();
        let q = self.aero.q(k);
        if q.nrows() == n {
            q
        } else {
            q.rows(0, n).into_owned()
        }
    }

    /// Every row of the aerodynamic matrix (generalized forces, then load rows).
    pub fn q_full(&self, k: f64) -> DMatrix<Complex64> {
        self.aero.q(k)
    }

    /// `Re Q(0)`: the steady aerodynamic stiffness (n × n).
    pub fn q0(&self) -> DMatrix<f64> {
        self.q(0.0).map(|z| z.re)
    }

    /// Checks that an aerodynamic model exists for the analysis of a gust.
    pub fn has_gust(&self) -> bool {
        self.aero.has_gust()
    }

    /// Modes without aerodynamic coupling: wind-off modes whose row and column of `Q` (in the
    /// mode's own shape) stay below [`AERO_INERT_RTOL`] of `‖Q‖` at every k of `k_probe`. Their
    /// damping is the structural one at every speed, and its zero crossings are round-off, not
    /// flutter.
    pub fn aero_inert_modes(&self, k_probe: &[f64]) -> Vec<bool> {
        let modes = &self.wind_off;
        let mut inert = vec![true; modes.len()];
        for &k in k_probe {
            let q = self.q(k);
            let scale = q.norm().max(f64::MIN_POSITIVE);
            for (i, m) in modes.iter().enumerate() {
                let phi = DMatrix::from_column_slice(m.shape.len(), 1, &m.shape)
                    .map(|v| Complex64::new(v, 0.0));
                let col = (&q * &phi).norm();
                let row = (phi.transpose() * &q).norm();
                // Shapes are mass-normalised: scale by the shape's own size.
                let size = phi.norm().max(f64::MIN_POSITIVE);
                if (col + row) / size > AERO_INERT_RTOL * scale {
                    inert[i] = false;
                }
            }
        }
        inert
    }

    /// Wind-off frequencies and a check that at least one mode is elastic, for analyses that
    /// need a frequency scale.
    pub fn frequency_scale(&self) -> Result<f64, LinalgError> {
        let w = self.omega_max();
        if w.is_finite() && w > 0.0 {
            Ok(w)
        } else {
            Err(LinalgError::Singular {
                what: "structural stiffness (no elastic mode)".into(),
                context: "the frequency scale of the analysis".into(),
            })
        }
    }
}

/// Parts can be stacked with `first`: the same density, semichord and units, and one
/// hysteretic g (no per-mode g).
fn check_stackable(
    parts: &[AeroelasticSystem],
    first: &AeroelasticSystem,
) -> Result<(), SystemError> {
    for p in parts {
        let same = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs());
        if !same(p.density, first.density)
            || !same(p.semichord, first.semichord)
            || p.units != first.units
        {
            return Err(SystemError::InvalidValue {
                field: format!("parts ({})", p.name),
                value: format!("density {}, semichord {}", p.density, p.semichord),
                expected: format!(
                    "the density {} and semichord {} of the first part",
                    first.density, first.semichord
                ),
            });
        }
    }
    let g = first.structure.hysteretic_g();
    if parts.iter().any(|p| {
        (p.structure.hysteretic_g() - g).abs() > 0.0 || p.structure.hysteretic_stiffness().is_some()
    }) {
        return Err(SystemError::InvalidValue {
            field: "parts".into(),
            value: "different hysteretic damping".into(),
            expected: "one hysteretic g for the whole structure".into(),
        });
    }
    Ok(())
}

/// `Q` is rows × n with rows ≥ n; ρ > 0, b > 0.
fn check_parts(
    structure: &Structure,
    aero: &Aero,
    density: f64,
    semichord: f64,
) -> Result<(), SystemError> {
    let n = structure.dof();
    let shape = |field: &str, found: (usize, usize), expected: String| SystemError::Shape {
        field: field.into(),
        found: format!("{}x{}", found.0, found.1),
        expected,
    };
    if aero.dof() != n {
        return Err(shape(
            "aero",
            (aero.rows(), aero.dof()),
            format!("{n} columns, one per structural coordinate"),
        ));
    }
    let rows = aero.rows();
    if rows < n {
        return Err(shape(
            "aero",
            (rows, n),
            format!("at least {n} rows (the generalized forces, then any load rows)"),
        ));
    }
    for (field, value) in [("air.density", density), ("semichord", semichord)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(SystemError::InvalidValue {
                field: field.into(),
                value: format!("{value:?}"),
                expected: "a finite number > 0".into(),
            });
        }
    }
    Ok(())
}

/// O is outputs × n, B_f is n × inputs, L is loads × rows, all finite; the amplitude bound
/// refers to outputs that exist.
fn check_maps(io: &IoMaps, n: usize, rows: usize) -> Result<(), SystemError> {
    let shape = |field: &str, found: (usize, usize), expected: String| SystemError::Shape {
        field: field.into(),
        found: format!("{}x{}", found.0, found.1),
        expected,
    };
    let no = io.outputs.len();
    if io.output_map.shape() != (no, n) {
        return Err(shape("outputs", io.output_map.shape(), format!("{no}x{n}")));
    }
    let ni = io.inputs.len();
    if io.input_map.shape() != (n, ni) {
        return Err(shape("inputs", io.input_map.shape(), format!("{n}x{ni}")));
    }
    let nl = io.loads.len();
    if io.load_map.shape() != (nl, rows) {
        return Err(shape("loads", io.load_map.shape(), format!("{nl}x{rows}")));
    }
    for m in [&io.output_map, &io.input_map, &io.load_map] {
        if m.iter().any(|v| !v.is_finite()) {
            return Err(SystemError::InvalidValue {
                field: "io".into(),
                value: "a non-finite map entry".into(),
                expected: "finite maps".into(),
            });
        }
    }
    if let Some(&(i, _)) = io.amplitude.iter().find(|(i, _)| *i >= no) {
        return Err(SystemError::InvalidValue {
            field: "amplitude".into(),
            value: format!("output {i}"),
            expected: format!("a displacement output index < {no}"),
        });
    }
    Ok(())
}

/// A mode is aerodynamically inert when its coupling with Q is below this fraction of `‖Q‖`:
/// exactly zero rows give 0 and a table printed with 7 significant digits (OUTPUT4's
/// `1P,5E16.9` has 10, Nastran's F06 7) leaves noise of 1e-7 relative; any coupling that
/// matters to flutter is orders of magnitude above 1e-6.
pub const AERO_INERT_RTOL: f64 = 1e-6;

#[cfg(test)]
mod tests {
    use super::*;

    /// Two coordinates; inputs a force on each and one acting on both; two loads.
    fn maps() -> IoMaps {
        IoMaps::new(
            vec![Signal::new("x", "m"), Signal::new("y", "rad")],
            DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 1.0]),
            vec![
                Signal::new("push", "N"),
                Signal::new("twist", "N m"),
                Signal::new("both", "N"),
            ],
            DMatrix::from_row_slice(2, 3, &[2.0, 0.0, 1.0, 0.0, 1.0, -0.5]),
            vec![Signal::new("lift", "N"), Signal::new("moment", "N m")],
            DMatrix::identity(2, 2),
            Vec::new(),
        )
    }

    #[test]
    fn kinds_come_from_the_maps_not_the_names() {
        let io = maps();
        let kinds: Vec<SignalKind> = io.inputs().iter().map(|s| s.kind).collect();
        assert_eq!(
            kinds,
            [
                SignalKind::Force { coordinate: 0 },
                SignalKind::Force { coordinate: 1 },
                SignalKind::Combined
            ]
        );
        let all = io.all_outputs(UnitSystem::Si);
        let kinds: Vec<SignalKind> = all.iter().map(|s| s.kind).collect();
        assert_eq!(
            kinds,
            [
                SignalKind::Displacement,
                SignalKind::Displacement,
                SignalKind::Rate { of: 0 },
                SignalKind::Rate { of: 1 },
                SignalKind::Load,
                SignalKind::Load
            ]
        );
        assert_eq!(rows_without_rates(&all), [0, 1, 4, 5]);
        // An output not from the maps (a loop's) is kept.
        let mut with_loop = all.clone();
        with_loop.push(Signal::new("flap_position", "rad"));
        assert_eq!(rows_without_rates(&with_loop), [0, 1, 4, 5, 6]);
    }

    #[test]
    fn inputs_are_found_by_coordinate_and_by_name() {
        let io = maps();
        assert_eq!(io.force_input(0).unwrap().index(), 0);
        assert_eq!(io.force_input(1).unwrap().index(), 1);
        assert_eq!(io.input("both").unwrap().index(), 2);
        let id = io.input("twist").unwrap();
        assert_eq!(io.input_signal(id).unwrap().name, "twist");
    }

    #[test]
    fn a_missing_input_is_a_typed_error_naming_it() {
        let io = maps();
        match io.force_input(2) {
            Err(SystemError::InvalidValue {
                field,
                value,
                expected,
            }) => {
                assert_eq!(field, "input");
                assert_eq!(value, "a force on coordinate 2");
                assert!(expected.contains("push, twist, both"), "{expected}");
            }
            other => panic!("expected InvalidValue, got {other:?}"),
        }
        match io.input("pull") {
            Err(SystemError::InvalidValue { field, value, .. }) => {
                assert_eq!((field.as_str(), value.as_str()), ("input", "pull"));
            }
            other => panic!("expected InvalidValue, got {other:?}"),
        }
        // A handle from a system with more inputs is not this one's.
        assert!(io.input_signal(InputId(3)).is_none());
    }

    #[test]
    fn a_modal_models_inputs_are_the_force_on_each_mode() {
        let names = vec!["bend".to_string(), "twist".to_string()];
        let io = IoMaps::modal(&names, 2, &[], UnitSystem::Si);
        for (c, name) in names.iter().enumerate() {
            let id = io.force_input(c).unwrap();
            assert_eq!(io.input_signal(id).unwrap().name, format!("force:{name}"));
        }
    }
}
