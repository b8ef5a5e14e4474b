//! Model files: raw JSON structs (unknown fields rejected) turned into a validated [`Model`].
//!
//! The format is documented in the README ("Model file format"). A raw struct mirrors the JSON;
//! [`Model::from_json_str`] is the one fallible constructor, after which the invariants hold:
//! every physical quantity finite and in range, the mass matrix positive definite.

use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use serde::Deserialize;

use crate::aero::theodorsen::{SectionAero, TheodorsenKind};
use crate::aero::Aero;
use crate::error::{FitError, ModelError};
use crate::rfa::{self, Fit, FitSettings, Lags, Samples};
use crate::structure::{Structure, TypicalSection};

/// A sweep of airspeeds `start, start + step, ..., <= stop` (model units, m/s or U/(b ω_θ)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedRange {
    pub start: f64,
    pub stop: f64,
    pub step: f64,
}

/// Largest number of speeds a sweep may have (a guard against `--speeds 1:1e9:1e-9`).
pub const MAX_SWEEP_SPEEDS: usize = 1_000_000;

impl SpeedRange {
    /// Validates a range: `0 < start < stop`, `step > 0`, at most [`MAX_SWEEP_SPEEDS`] points.
    ///
    /// On failure returns `(field, value, expected)` for the caller to wrap in its error type.
    pub fn new(start: f64, stop: f64, step: f64) -> Result<Self, (String, String, String)> {
        if !(start.is_finite() && start > 0.0) {
            return Err((
                "start".into(),
                format!("{start:?}"),
                "a finite speed > 0 (the aerodynamic model is singular at U = 0)".into(),
            ));
        }
        if !(stop.is_finite() && stop > start) {
            return Err((
                "stop".into(),
                format!("{stop:?}"),
                format!("a finite speed greater than start = {start}"),
            ));
        }
        if !(step.is_finite() && step > 0.0) {
            return Err((
                "step".into(),
                format!("{step:?}"),
                "a finite step > 0".into(),
            ));
        }
        let n = ((stop - start) / step).floor() + 1.0;
        if n > MAX_SWEEP_SPEEDS as f64 {
            return Err((
                "step".into(),
                format!("{step:?}"),
                format!("a step giving at most {MAX_SWEEP_SPEEDS} speeds (this one gives {n:.3e})"),
            ));
        }
        Ok(Self { start, stop, step })
    }

    /// The speeds of the sweep, `stop` included when it falls on the grid (to 1e-9 of a step).
    pub fn speeds(&self) -> Vec<f64> {
        let n = ((self.stop - self.start) / self.step + 1e-9).floor() as usize + 1;
        (0..n).map(|i| self.start + i as f64 * self.step).collect()
    }

    /// Parses `START:STOP:STEP`.
    pub fn parse(text: &str) -> Result<Self, (String, String, String)> {
        let parts: Vec<&str> = text.split(':').collect();
        let expected = "START:STOP:STEP, three numbers, e.g. 5:30:0.5".to_string();
        if parts.len() != 3 {
            return Err(("speeds".into(), text.into(), expected));
        }
        let mut v = [0.0; 3];
        for (slot, part) in v.iter_mut().zip(&parts) {
            *slot = part
                .trim()
                .parse::<f64>()
                .map_err(|_| ("speeds".to_string(), text.to_string(), expected.clone()))?;
        }
        Self::new(v[0], v[1], v[2])
    }
}

/// A validated aeroelastic model: structure, aerodynamics, air density and metadata.
#[derive(Debug, Clone)]
pub struct Model {
    /// Short identifier, used in outputs and log names.
    pub name: String,
    pub description: String,
    /// Where the numbers come from.
    pub source: String,
    /// The file it was read from (for messages and metadata).
    pub path: PathBuf,
    /// The typical-section parameters (dimensional form).
    pub section: TypicalSection,
    /// Mass, damping and stiffness in the generalized coordinates `q = [h/b, θ]`.
    pub structure: Structure,
    /// Generalized aerodynamic forces `Q(k)`.
    pub aero: Aero,
    /// Air density ρ (kg/m³ or the model's consistent unit).
    pub density: f64,
    /// The default speed sweep of the model, if the file gives one.
    pub speeds: Option<SpeedRange>,
    /// How to fit the rational function approximation (the file's `rfa` object).
    pub rfa: RfaSpec,
    /// The raw JSON text, kept for log metadata.
    pub json: String,
}

/// The model file's `rfa` object, validated. Defaults: 4 lags by the seed's rule, `k_max = 1`,
/// 40 samples uniformly on `[0, k_max]`, exact at k = 0, no other constraint.
#[derive(Debug, Clone, PartialEq)]
pub struct RfaSpec {
    /// Number of lags (when `gammas` is absent).
    pub lags: usize,
    /// Largest reduced frequency sampled and the scale of the lag rule.
    pub k_max: f64,
    /// Number of samples on `[0, k_max]` (the `exact_at` points are added).
    pub k_samples: usize,
    /// Explicit lags, overriding `lags`.
    pub gammas: Option<Vec<f64>>,
    pub exact_at: Vec<f64>,
    pub optimize_lags: bool,
    pub exact_at_zero: bool,
    pub bound: Option<f64>,
    /// A1 fixed to this matrix (n×n).
    pub fixed_a1: Option<DMatrix<f64>>,
    /// A2 fixed to this matrix (n×n), e.g. the apparent mass ([`section_apparent_mass_a2`]).
    pub fixed_a2: Option<DMatrix<f64>>,
}

impl Default for RfaSpec {
    fn default() -> Self {
        Self {
            lags: 4,
            k_max: 1.0,
            k_samples: 40,
            gammas: None,
            exact_at: Vec::new(),
            optimize_lags: false,
            exact_at_zero: true,
            bound: None,
            fixed_a1: None,
            fixed_a2: None,
        }
    }
}

/// Most samples a fit may ask for (each is a QP row pair; 1e5 keeps a fit under a second).
pub const MAX_RFA_SAMPLES: usize = 100_000;

impl RfaSpec {
    /// The sample grid: `k_samples` points uniformly on `[0, k_max]` plus the `exact_at` points.
    pub fn sample_k(&self) -> Vec<f64> {
        let n = self.k_samples.max(2);
        let mut k: Vec<f64> = (0..n)
            .map(|i| self.k_max * i as f64 / (n - 1) as f64)
            .collect();
        for &e in &self.exact_at {
            if !k.iter().any(|&x| (x - e).abs() <= 1e-12) {
                k.push(e);
            }
        }
        k.sort_by(f64::total_cmp);
        k
    }

    /// The fitter settings.
    pub fn fit_settings(&self) -> FitSettings {
        FitSettings {
            lags: match &self.gammas {
                Some(g) => Lags::Given(g.clone()),
                None => Lags::Count(self.lags),
            },
            k_max: self.k_max,
            exact_at_zero: self.exact_at_zero,
            exact_at: self.exact_at.clone(),
            fixed_a1: self.fixed_a1.clone(),
            fixed_a2: self.fixed_a2.clone(),
            bound: self.bound,
            optimize_lags: self.optimize_lags,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    source: String,
    section: RawSection,
    air: RawAir,
    aero: RawAero,
    #[serde(default)]
    speeds: Option<RawSpeeds>,
    #[serde(default)]
    rfa: Option<RawRfa>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRfa {
    lags: Option<usize>,
    k_max: Option<f64>,
    k_samples: Option<usize>,
    gammas: Option<Vec<f64>>,
    #[serde(default)]
    exact_at: Vec<f64>,
    #[serde(default)]
    optimize_lags: bool,
    exact_at_zero: Option<bool>,
    bound: Option<f64>,
    fixed_a1: Option<Vec<Vec<f64>>>,
    fixed_a2: Option<Vec<Vec<f64>>>,
    #[serde(default)]
    apparent_mass_a2: bool,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawSection {
    semichord: Option<f64>,
    a: Option<f64>,
    // nondimensional form
    x_theta: Option<f64>,
    mass_ratio: Option<f64>,
    r2: Option<f64>,
    omega_h: Option<f64>,
    omega_theta: Option<f64>,
    // dimensional form
    mass: Option<f64>,
    static_moment: Option<f64>,
    inertia: Option<f64>,
    k_h: Option<f64>,
    k_theta: Option<f64>,
    // damping, either form
    zeta_h: Option<f64>,
    zeta_theta: Option<f64>,
    g: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAir {
    density: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAero {
    theodorsen: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpeeds {
    start: f64,
    stop: f64,
    step: f64,
}

/// Field checks that carry the file path into the error.
struct Checker<'a> {
    path: &'a Path,
}

impl Checker<'_> {
    fn invalid(&self, field: &str, value: f64, expected: &str) -> ModelError {
        ModelError::InvalidField {
            path: self.path.to_path_buf(),
            field: field.to_string(),
            value: format!("{value:?}"),
            expected: expected.to_string(),
        }
    }

    fn invalid_text(&self, field: &str, value: String, expected: &str) -> ModelError {
        ModelError::InvalidField {
            path: self.path.to_path_buf(),
            field: field.to_string(),
            value,
            expected: expected.to_string(),
        }
    }

    fn required(&self, field: &str, value: Option<f64>, expected: &str) -> Result<f64, ModelError> {
        value.ok_or_else(|| ModelError::MissingField {
            path: self.path.to_path_buf(),
            field: field.to_string(),
            expected: expected.to_string(),
        })
    }

    /// Finite and strictly positive.
    fn positive(&self, field: &str, value: f64, unit: &str) -> Result<f64, ModelError> {
        if value.is_finite() && value > 0.0 {
            Ok(value)
        } else {
            Err(self.invalid(field, value, &format!("a finite number > 0 ({unit})")))
        }
    }

    /// Finite and not negative.
    fn non_negative(&self, field: &str, value: f64, unit: &str) -> Result<f64, ModelError> {
        if value.is_finite() && value >= 0.0 {
            Ok(value)
        } else {
            Err(self.invalid(field, value, &format!("a finite number >= 0 ({unit})")))
        }
    }

    fn finite(&self, field: &str, value: f64, unit: &str) -> Result<f64, ModelError> {
        if value.is_finite() {
            Ok(value)
        } else {
            Err(self.invalid(field, value, &format!("a finite number ({unit})")))
        }
    }
}

impl Model {
    /// Reads and validates a model file.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json_str(&text, path)
    }

    /// Parses and validates model JSON; `path` is used in messages only.
    pub fn from_json_str(text: &str, path: impl AsRef<Path>) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let raw: RawModel = serde_json::from_str(text).map_err(|source| ModelError::Parse {
            path: path.to_path_buf(),
            source,
        })?;
        let check = Checker { path };
        if raw.name.trim().is_empty() {
            return Err(ModelError::InvalidField {
                path: path.to_path_buf(),
                field: "name".into(),
                value: format!("{:?}", raw.name),
                expected: "a non-empty name".into(),
            });
        }
        let density = check.positive("air.density", raw.air.density, "kg/m^3")?;
        let section = section_from_raw(&check, &raw.section, density)?;
        let kind = match raw.aero.theodorsen.as_str() {
            "exact" => TheodorsenKind::Exact,
            "jones" => TheodorsenKind::Jones,
            other => {
                return Err(ModelError::InvalidField {
                    path: path.to_path_buf(),
                    field: "aero.theodorsen".into(),
                    value: format!("{other:?}"),
                    expected:
                        "\"exact\" (Hankel functions) or \"jones\" (R. T. Jones' two-lag form)"
                            .into(),
                })
            }
        };
        let speeds = match raw.speeds {
            None => None,
            Some(s) => Some(SpeedRange::new(s.start, s.stop, s.step).map_err(
                |(field, value, expected)| ModelError::InvalidField {
                    path: path.to_path_buf(),
                    field: format!("speeds.{field}"),
                    value,
                    expected,
                },
            )?),
        };
        let rfa = match raw.rfa {
            None => RfaSpec::default(),
            Some(r) => rfa_from_raw(&check, r, &section)?,
        };
        let structure = section.structure();
        let finite = |m: &DMatrix<f64>| m.iter().all(|v| v.is_finite());
        if !(finite(&structure.mass) && finite(&structure.stiffness) && finite(&structure.damping))
        {
            return Err(ModelError::InvalidField {
                path: path.to_path_buf(),
                field: "section".into(),
                value: "values whose products overflow (e.g. k_h * semichord^2)".into(),
                expected: "magnitudes that keep M, C and K finite (use consistent units)".into(),
            });
        }
        let aero = Aero::Section(SectionAero::new(section.semichord, section.a, kind));
        Ok(Self {
            name: raw.name,
            description: raw.description,
            source: raw.source,
            path: path.to_path_buf(),
            section,
            structure,
            aero,
            density,
            speeds,
            rfa,
            json: text.to_string(),
        })
    }

    /// Inputs to generalized forces (n × 2): a plunge force (N/m, positive down, along h) and a
    /// pitch moment (N·m/m, nose-up) give `F = [P·b, M]` in `q = [h/b, θ]`.
    pub fn input_map(&self) -> DMatrix<f64> {
        let b = self.semichord();
        DMatrix::from_row_slice(2, 2, &[b, 0.0, 0.0, 1.0])
    }

    /// Generalized coordinates to physical displacements (2 × n): `[h, θ] = [b·q0, q1]`.
    pub fn output_map(&self) -> DMatrix<f64> {
        self.input_map().transpose()
    }

    /// Generalized aerodynamic forces to loads (2 × n): lift `L = −F_h/b` (positive up) and
    /// moment `M_ea = F_θ` (nose-up).
    pub fn load_map(&self) -> DMatrix<f64> {
        let b = self.semichord();
        DMatrix::from_row_slice(2, 2, &[-1.0 / b, 0.0, 0.0, 1.0])
    }

    /// Samples `Q(k)` on the `rfa` grid.
    pub fn rfa_samples(&self, spec: &RfaSpec) -> Result<Samples, FitError> {
        Samples::from_fn(spec.sample_k(), |k| self.aero.q(k))
    }

    /// Fits the model's `Q(k)` with its `rfa` settings.
    pub fn fit_rfa(&self) -> Result<Fit, FitError> {
        self.fit_rfa_with(&self.rfa)
    }

    /// Fits the model's `Q(k)` with other `rfa` settings.
    pub fn fit_rfa_with(&self, spec: &RfaSpec) -> Result<Fit, FitError> {
        rfa::fit(&self.rfa_samples(spec)?, &spec.fit_settings())
    }

    /// Fits the gust column `Q_G(k)` with the lags of `motion` (the same states' time scales),
    /// `A1 = A2 = 0` (no gust-rate inputs) and an exact fit at k = 0 (the quasi-steady lift).
    pub fn fit_gust(
        &self,
        spec: &RfaSpec,
        motion: &crate::rfa::RationalApprox,
    ) -> Result<Fit, FitError> {
        let samples = Samples::from_fn(spec.sample_k(), |k| self.aero.gust_column(k))?;
        let n = self.structure.dof();
        let settings = FitSettings {
            lags: Lags::Given(motion.gammas.clone()),
            k_max: spec.k_max,
            exact_at_zero: true,
            exact_at: Vec::new(),
            fixed_a1: Some(DMatrix::zeros(n, 1)),
            fixed_a2: Some(DMatrix::zeros(n, 1)),
            bound: None,
            optimize_lags: false,
        };
        rfa::fit(&samples, &settings)
    }

    /// The reference semichord `b` that defines `k = ωb/U`.
    pub fn semichord(&self) -> f64 {
        self.aero.semichord()
    }

    /// The model's speed sweep, or a default `[0.05, 6] × b·ω_max` in 200 steps, which covers
    /// the flutter speeds of classical sections (U_F/(bω_θ) of about 1.5 to 4).
    pub fn sweep(&self) -> SpeedRange {
        if let Some(s) = self.speeds {
            return s;
        }
        let omega_max = self
            .structure
            .wind_off_modes()
            .map(|m| m.iter().map(|m| m.frequency).fold(0.0, f64::max))
            .unwrap_or(1.0);
        let stop = 6.0 * self.semichord() * omega_max;
        SpeedRange {
            start: stop / 120.0,
            stop,
            step: stop / 120.0,
        }
    }
}

const NONDIMENSIONAL: [&str; 5] = ["x_theta", "mass_ratio", "r2", "omega_h", "omega_theta"];
const DIMENSIONAL: [&str; 5] = ["mass", "static_moment", "inertia", "k_h", "k_theta"];

fn section_from_raw(
    check: &Checker,
    raw: &RawSection,
    density: f64,
) -> Result<TypicalSection, ModelError> {
    let nd = [
        raw.x_theta,
        raw.mass_ratio,
        raw.r2,
        raw.omega_h,
        raw.omega_theta,
    ];
    let dim = [
        raw.mass,
        raw.static_moment,
        raw.inertia,
        raw.k_h,
        raw.k_theta,
    ];
    let first_nd = nd.iter().position(Option::is_some);
    let first_dim = dim.iter().position(Option::is_some);
    let b = check.positive(
        "section.semichord",
        check.required("section.semichord", raw.semichord, "the semichord b (m)")?,
        "m",
    )?;
    let a = check.finite(
        "section.a",
        check.required(
            "section.a",
            raw.a,
            "the elastic axis position aft of mid-chord (semichords)",
        )?,
        "semichords",
    )?;
    if !(-1.0..=1.0).contains(&a) {
        return Err(check.invalid(
            "section.a",
            a,
            "an elastic axis on the chord, -1 <= a <= 1 (semichords aft of mid-chord)",
        ));
    }
    let zeta_h = check.non_negative("section.zeta_h", raw.zeta_h.unwrap_or(0.0), "ratio")?;
    let zeta_theta =
        check.non_negative("section.zeta_theta", raw.zeta_theta.unwrap_or(0.0), "ratio")?;
    let g = check.non_negative("section.g", raw.g.unwrap_or(0.0), "hysteretic damping")?;

    let (mass, static_moment, inertia, k_h, k_theta) = match (first_nd, first_dim) {
        (Some(i), Some(j)) => {
            return Err(ModelError::MixedForms {
                path: check.path.to_path_buf(),
                nondimensional: format!("section.{}", NONDIMENSIONAL[i]),
                dimensional: format!("section.{}", DIMENSIONAL[j]),
            })
        }
        (Some(_), None) => {
            let need = |i: usize, what: &str| {
                check.required(&format!("section.{}", NONDIMENSIONAL[i]), nd[i], what)
            };
            let x_theta = check.finite(
                "section.x_theta",
                need(0, "centre of mass aft of the elastic axis (semichords)")?,
                "semichords",
            )?;
            let mu = check.positive(
                "section.mass_ratio",
                need(1, "the mass ratio m/(pi rho b^2)")?,
                "dimensionless",
            )?;
            let r2 = check.positive(
                "section.r2",
                need(2, "squared radius of gyration about the elastic axis")?,
                "semichords^2",
            )?;
            let omega_h = check.positive(
                "section.omega_h",
                need(3, "the uncoupled plunge frequency (rad/s)")?,
                "rad/s",
            )?;
            let omega_theta = check.positive(
                "section.omega_theta",
                need(4, "the uncoupled pitch frequency (rad/s)")?,
                "rad/s",
            )?;
            if r2 <= x_theta * x_theta {
                return Err(ModelError::MassNotPositiveDefinite {
                    path: check.path.to_path_buf(),
                    detail: format!(
                        "section.r2 = {r2} <= section.x_theta^2 = {}",
                        x_theta * x_theta
                    ),
                    expected: "r2 > x_theta^2 (radius of gyration about the elastic axis larger \
                               than the offset of the centre of mass)"
                        .into(),
                });
            }
            let m = mu * std::f64::consts::PI * density * b * b;
            let inertia = m * b * b * r2;
            (
                m,
                m * b * x_theta,
                inertia,
                m * omega_h * omega_h,
                inertia * omega_theta * omega_theta,
            )
        }
        (None, _) => {
            let need = |i: usize, what: &str| {
                check.required(&format!("section.{}", DIMENSIONAL[i]), dim[i], what)
            };
            let m = check.positive(
                "section.mass",
                need(0, "mass per unit span (kg/m)")?,
                "kg/m",
            )?;
            let s = check.finite(
                "section.static_moment",
                need(
                    1,
                    "static moment m b x_theta about the elastic axis (kg m/m)",
                )?,
                "kg m/m",
            )?;
            let inertia = check.positive(
                "section.inertia",
                need(2, "pitch inertia about the elastic axis (kg m^2/m)")?,
                "kg m^2/m",
            )?;
            let k_h = check.positive(
                "section.k_h",
                need(3, "plunge stiffness (N/m per m)")?,
                "N/m/m",
            )?;
            let k_theta = check.positive(
                "section.k_theta",
                need(4, "pitch stiffness (N m/rad per m)")?,
                "N m/rad/m",
            )?;
            if m * inertia <= s * s {
                return Err(ModelError::MassNotPositiveDefinite {
                    path: check.path.to_path_buf(),
                    detail: format!(
                        "section.mass * section.inertia = {} <= section.static_moment^2 = {}",
                        m * inertia,
                        s * s
                    ),
                    expected: "mass * inertia > static_moment^2".into(),
                });
            }
            (m, s, inertia, k_h, k_theta)
        }
    };
    Ok(TypicalSection {
        semichord: b,
        a,
        mass,
        static_moment,
        inertia,
        k_h,
        k_theta,
        zeta_h,
        zeta_theta,
        g,
    })
}

/// The apparent-mass A2 of a section: as k → ∞, Q → 2πb²k²[[1, −a], [−a, ⅛ + a²]] and
/// s² = −k², so A2 = −2πb²[[1, −a], [−a, ⅛ + a²]].
pub fn section_apparent_mass_a2(section: &TypicalSection) -> DMatrix<f64> {
    let (b, a) = (section.semichord, section.a);
    DMatrix::from_row_slice(2, 2, &[1.0, -a, -a, 0.125 + a * a])
        * (-2.0 * std::f64::consts::PI * b * b)
}

fn matrix_from_raw(
    check: &Checker,
    field: &str,
    rows: &[Vec<f64>],
    n: usize,
) -> Result<DMatrix<f64>, ModelError> {
    if rows.len() != n || rows.iter().any(|r| r.len() != n) {
        return Err(check.invalid_text(
            field,
            format!(
                "{} rows of lengths {:?}",
                rows.len(),
                rows.iter().map(Vec::len).collect::<Vec<_>>()
            ),
            &format!("a {n}x{n} matrix as nested rows"),
        ));
    }
    for (i, r) in rows.iter().enumerate() {
        for (j, v) in r.iter().enumerate() {
            check.finite(&format!("{field}[{i}][{j}]"), *v, "coefficient")?;
        }
    }
    Ok(DMatrix::from_fn(n, n, |i, j| rows[i][j]))
}

fn rfa_from_raw(
    check: &Checker,
    raw: RawRfa,
    section: &TypicalSection,
) -> Result<RfaSpec, ModelError> {
    let d = RfaSpec::default();
    let k_max = check.positive(
        "rfa.k_max",
        raw.k_max.unwrap_or(d.k_max),
        "reduced frequency",
    )?;
    let k_samples = raw.k_samples.unwrap_or(d.k_samples);
    if !(2..=MAX_RFA_SAMPLES).contains(&k_samples) {
        return Err(check.invalid_text(
            "rfa.k_samples",
            k_samples.to_string(),
            &format!("between 2 and {MAX_RFA_SAMPLES} samples"),
        ));
    }
    let lags = match (&raw.gammas, raw.lags) {
        (Some(g), Some(n)) if g.len() != n => {
            return Err(check.invalid_text(
                "rfa.lags",
                n.to_string(),
                &format!("the number of rfa.gammas ({}) or no `lags`", g.len()),
            ))
        }
        (Some(g), _) => g.len(),
        (None, Some(n)) => n,
        (None, None) => d.lags,
    };
    if lags > 64 {
        return Err(check.invalid_text("rfa.lags", lags.to_string(), "at most 64 lags"));
    }
    if let Some(g) = &raw.gammas {
        rfa::validate_lags(g).map_err(|e| match e {
            FitError::InvalidSetting {
                field,
                value,
                expected,
            } => check.invalid_text(&format!("rfa.{field}"), value, &expected),
            other => check.invalid_text("rfa.gammas", format!("{g:?}"), &other.to_string()),
        })?;
    }
    for (i, &k) in raw.exact_at.iter().enumerate() {
        if !(k.is_finite() && k > 0.0 && k <= k_max) {
            return Err(check.invalid(
                &format!("rfa.exact_at[{i}]"),
                k,
                "a reduced frequency with 0 < k <= rfa.k_max (k = 0 is exact_at_zero)",
            ));
        }
    }
    if let Some(b) = raw.bound {
        check.positive("rfa.bound", b, "coefficient bound")?;
    }
    let n = 2;
    let fixed_a1 = raw
        .fixed_a1
        .as_deref()
        .map(|m| matrix_from_raw(check, "rfa.fixed_a1", m, n))
        .transpose()?;
    let fixed_a2 = match (raw.fixed_a2.as_deref(), raw.apparent_mass_a2) {
        (Some(_), true) => {
            return Err(check.invalid_text(
                "rfa.apparent_mass_a2",
                "true".into(),
                "either rfa.fixed_a2 or rfa.apparent_mass_a2, not both",
            ))
        }
        (Some(m), false) => Some(matrix_from_raw(check, "rfa.fixed_a2", m, n)?),
        (None, true) => Some(section_apparent_mass_a2(section)),
        (None, false) => None,
    };
    Ok(RfaSpec {
        lags,
        k_max,
        k_samples,
        gammas: raw.gammas,
        exact_at: raw.exact_at,
        optimize_lags: raw.optimize_lags,
        exact_at_zero: raw.exact_at_zero.unwrap_or(true),
        bound: raw.bound,
        fixed_a1,
        fixed_a2,
    })
}
