//! Linear structure `M q̈ + C q̇ + K q = F` in n generalized coordinates.
//!
//! The coordinates mean whatever the builder made them mean: `[h/b, θ]` for a typical section
//! ([`crate::section`]), the amplitudes of assumed modes for a wing, the normal modes of a panel-code
//! model. Nothing here knows which.
//!
//! Invariants, checked once by [`Structure::new`]: M, C, K square n×n, finite; M symmetric
//! positive definite; K symmetric positive semidefinite (zero-stiffness rigid-body modes are
//! allowed); hysteretic g finite and ≥ 0; one distinct, non-empty name per coordinate.

use nalgebra::DMatrix;

use crate::error::{LinalgError, SystemError};

/// Relative asymmetry `‖X − Xᵀ‖ / ‖X‖` accepted in M and K: round-off of a product of
/// generalized matrices (Nastran prints 7 to 16 digits; ΦᵀMΦ in double precision is
/// symmetric to ~1e-15).
pub const SYMMETRY_RTOL: f64 = 1e-8;

/// A wind-off eigenvalue `ω²` below this fraction of the largest is a rigid-body mode (ω = 0):
/// a free plunge of mass-normalised stiffness 0 computes as ±1e-13·ω_max² in double precision.
pub const RIGID_BODY_RTOL: f64 = 1e-10;

/// Linear structure in generalized coordinates, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Structure {
    mass: DMatrix<f64>,
    damping: DMatrix<f64>,
    stiffness: DMatrix<f64>,
    hysteretic_g: f64,
    /// Hysteretic damping that differs from mode to mode ([`Structure::with_modal_g`]).
    per_mode: Option<PerModeG>,
    names: Vec<String>,
    /// L⁻¹ of the mass's Cholesky factor M = L Lᵀ (exists: checked in [`Structure::new`]).
    mass_factor_inverse: DMatrix<f64>,
}

/// Hysteretic damping given per mode: the stiffness `K_g` it multiplies by i in harmonic
/// motion (`K + iK_g` for `K(1 + ig)`), the g of each coordinate's mode when given so, and the
/// largest g.
#[derive(Debug, Clone, PartialEq)]
struct PerModeG {
    k_g: DMatrix<f64>,
    by_coordinate: Option<Vec<f64>>,
    max: f64,
}

/// What a damping table tabulates (Nastran's TABDMP1 TYPE).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DampingKind {
    /// Structural damping g (TYPE G, Nastran's default).
    G,
    /// The critical damping ratio ζ, g = 2ζ (TYPE CRIT).
    Crit,
    /// The quality factor Q = 1/g (TYPE Q).
    Q,
}

impl DampingKind {
    /// `G`, `CRIT` or `Q` (any case).
    pub fn parse(text: &str) -> Option<Self> {
        match text.to_ascii_uppercase().as_str() {
            "G" => Some(Self::G),
            "CRIT" => Some(Self::Crit),
            "Q" => Some(Self::Q),
            _ => None,
        }
    }
    pub fn name(&self) -> &'static str {
        match self {
            Self::G => "G",
            Self::Crit => "CRIT",
            Self::Q => "Q",
        }
    }
}

/// Modal damping against frequency, as Nastran's TABDMP1: values at increasing frequencies
/// (Hz), linear between them. A mode outside the table's range is refused rather than
/// extrapolated.
#[derive(Debug, Clone, PartialEq)]
pub struct DampingTable {
    kind: DampingKind,
    frequency_hz: Vec<f64>,
    value: Vec<f64>,
}

impl DampingTable {
    /// Validates a table: at least two points, frequencies finite, >= 0 and strictly
    /// increasing, values finite and >= 0 (> 0 for Q). `field` names it in errors.
    pub fn new(
        kind: DampingKind,
        frequency_hz: Vec<f64>,
        value: Vec<f64>,
        field: &str,
    ) -> Result<Self, SystemError> {
        if frequency_hz.len() != value.len() || frequency_hz.len() < 2 {
            return Err(SystemError::Shape {
                field: field.into(),
                found: format!("{} frequencies, {} values", frequency_hz.len(), value.len()),
                expected: "as many values as frequencies, at least two".into(),
            });
        }
        for (i, &f) in frequency_hz.iter().enumerate() {
            let after = i.checked_sub(1).map(|j| frequency_hz[j]);
            if !(f.is_finite() && f >= 0.0 && after.is_none_or(|a| f > a)) {
                return Err(SystemError::InvalidValue {
                    field: format!("{field}.frequency_hz[{i}]"),
                    value: format!("{f:?}"),
                    expected: match after {
                        Some(a) => format!("a finite frequency above the one before ({a})"),
                        None => "a finite frequency >= 0 (Hz)".into(),
                    },
                });
            }
        }
        for (i, &v) in value.iter().enumerate() {
            let ok = v.is_finite()
                && if kind == DampingKind::Q {
                    v > 0.0
                } else {
                    v >= 0.0
                };
            if !ok {
                return Err(SystemError::InvalidValue {
                    field: format!("{field}.value[{i}]"),
                    value: format!("{v:?}"),
                    expected: match kind {
                        DampingKind::Q => "a finite quality factor Q > 0".into(),
                        _ => format!("a finite damping >= 0 (TYPE {})", kind.name()),
                    },
                });
            }
        }
        Ok(Self {
            kind,
            frequency_hz,
            value,
        })
    }

    pub fn kind(&self) -> DampingKind {
        self.kind
    }
    pub fn frequency_hz(&self) -> &[f64] {
        &self.frequency_hz
    }
    pub fn value(&self) -> &[f64] {
        &self.value
    }

    /// The tabulated value at `f` Hz, linear between the points; None outside the range.
    pub fn value_at(&self, f: f64) -> Option<f64> {
        let (fs, vs) = (&self.frequency_hz, &self.value);
        if !(f >= fs[0] && f <= fs[fs.len() - 1]) {
            return None;
        }
        let i = fs.partition_point(|&x| x <= f).clamp(1, fs.len() - 1);
        let t = (f - fs[i - 1]) / (fs[i] - fs[i - 1]);
        Some(vs[i - 1] + t * (vs[i] - vs[i - 1]))
    }

    /// Structural damping g at `f` Hz (g = 2ζ for CRIT, 1/Q for Q); None outside the range.
    pub fn g_at(&self, f: f64) -> Option<f64> {
        self.value_at(f).map(|v| match self.kind {
            DampingKind::G => v,
            DampingKind::Crit => 2.0 * v,
            DampingKind::Q => 1.0 / v,
        })
    }
}

/// An undamped wind-off normal mode.
#[derive(Debug, Clone, PartialEq)]
pub struct WindOffMode {
    /// Name from the coordinate that carries most of its kinetic energy.
    pub name: String,
    /// Natural frequency (rad/s in the model's time unit); 0 for a rigid-body mode.
    pub frequency: f64,
    /// Mass-normalized shape (φᵀ M φ = 1).
    pub shape: Vec<f64>,
    /// Zero stiffness (ω² below [`RIGID_BODY_RTOL`] of the largest).
    pub rigid: bool,
    /// The coordinate with the largest share of its kinetic energy (the source of the name).
    pub dominant: usize,
}

fn is_finite(m: &DMatrix<f64>) -> bool {
    m.iter().all(|v| v.is_finite())
}

/// `‖X − Xᵀ‖_F / ‖X‖_F` (0 for the zero matrix).
fn asymmetry(m: &DMatrix<f64>) -> f64 {
    let n = m.norm();
    if n > 0.0 {
        (m - m.transpose()).norm() / n
    } else {
        0.0
    }
}

/// A field's name in messages: `name` under the prefix `field` (`modal.mass`), or alone.
type FieldName<'a> = &'a dyn Fn(&str) -> String;

/// The mass, damping and stiffness (in that order) square, of one size, at least 1×1, finite.
fn check_matrices(
    [mass, damping, stiffness]: [&DMatrix<f64>; 3],
    f: FieldName,
) -> Result<(), SystemError> {
    let n = mass.nrows();
    if n == 0 {
        return Err(SystemError::Shape {
            field: f("mass"),
            found: "0x0".into(),
            expected: "at least one coordinate".into(),
        });
    }
    for (name, m) in [
        ("mass", mass),
        ("damping", damping),
        ("stiffness", stiffness),
    ] {
        if m.shape() != (n, n) {
            return Err(SystemError::Shape {
                field: f(name),
                found: format!("{}x{}", m.nrows(), m.ncols()),
                expected: format!("{n}x{n}, as the mass matrix"),
            });
        }
        if !is_finite(m) {
            return Err(SystemError::InvalidValue {
                field: f(name),
                value: "a non-finite entry (or entries whose products overflow)".into(),
                expected: "finite numbers in consistent units".into(),
            });
        }
    }
    Ok(())
}

/// One non-empty name per coordinate (`n`), each once.
fn check_names(names: &[String], n: usize, f: FieldName) -> Result<(), SystemError> {
    if names.len() != n {
        return Err(SystemError::Shape {
            field: f("names"),
            found: format!("{} names", names.len()),
            expected: format!("one name per coordinate ({n})"),
        });
    }
    for (i, name) in names.iter().enumerate() {
        if name.trim().is_empty() {
            return Err(SystemError::InvalidValue {
                field: f(&format!("names[{i}]")),
                value: format!("{name:?}"),
                expected: "a non-empty name".into(),
            });
        }
        if let Some(j) = names[..i].iter().position(|x| x == name) {
            return Err(SystemError::InvalidValue {
                field: f(&format!("names[{i}]")),
                value: format!("{name:?}"),
                expected: format!("distinct names (it repeats names[{j}])"),
            });
        }
    }
    Ok(())
}

/// The mass and stiffness symmetric to [`SYMMETRY_RTOL`].
fn check_symmetric([mass, stiffness]: [&DMatrix<f64>; 2], f: FieldName) -> Result<(), SystemError> {
    for (name, m) in [("mass", mass), ("stiffness", stiffness)] {
        let a = asymmetry(m);
        if a > SYMMETRY_RTOL {
            return Err(SystemError::InvalidValue {
                field: f(name),
                value: format!("a matrix with relative asymmetry {a:.3e}"),
                expected: format!("a symmetric matrix (to {SYMMETRY_RTOL:e})"),
            });
        }
    }
    Ok(())
}

/// L⁻¹ of the Cholesky factor of the (symmetrized) mass `M` = L Lᵀ: an error when `M` is not
/// positive definite.
#[allow(non_snake_case)]
fn mass_factor_inverse(M: &DMatrix<f64>, f: FieldName) -> Result<DMatrix<f64>, SystemError> {
    let L = M
        .clone()
        .cholesky()
        .ok_or_else(|| SystemError::MassNotPositiveDefinite {
            detail: format!(
                "`{}` has a pivot <= 0 in its Cholesky factorization",
                f("mass")
            ),
        })?
        .l();
    let Linv = L
        .try_inverse()
        .ok_or_else(|| SystemError::MassNotPositiveDefinite {
            detail: format!("`{}` is singular to working precision", f("mass")),
        })?;
    Ok(Linv)
}

/// The (symmetrized) stiffness `K` positive semidefinite in mass-normalised coordinates
/// (`Linv` = L⁻¹ of the mass's Cholesky factor): eigenvalues of L⁻¹KL⁻ᵀ ≥ −tol·max.
#[allow(non_snake_case)]
fn check_semidefinite(
    Linv: &DMatrix<f64>,
    K: &DMatrix<f64>,
    f: FieldName,
) -> Result<(), SystemError> {
    let Ks = Linv * K * Linv.transpose();
    let Ks = (&Ks + Ks.transpose()) * 0.5;
    let eig = crate::linalg::symmetric_eigen(Ks, || "the stiffness check".into())?.eigenvalues;
    let top = eig.iter().map(|v| v.abs()).fold(0.0, f64::max);
    if let Some(i) = eig
        .iter()
        .position(|&v| v < -RIGID_BODY_RTOL * top.max(f64::MIN_POSITIVE))
    {
        return Err(SystemError::InvalidValue {
            field: f("stiffness"),
            value: format!(
                "a matrix with the negative eigenvalue {:.6e} (mass-normalised)",
                eig[i]
            ),
            expected:
                "a positive semidefinite stiffness (zero for rigid-body modes, never negative)"
                    .into(),
        });
    }
    Ok(())
}

impl Structure {
    /// Validates and builds a structure. `field` prefixes the field names in messages (e.g.
    /// `modal` gives `modal.mass`).
    #[allow(non_snake_case)]
    pub fn new(
        mass: DMatrix<f64>,
        damping: DMatrix<f64>,
        stiffness: DMatrix<f64>,
        hysteretic_g: f64,
        names: Vec<String>,
        field: &str,
    ) -> Result<Self, SystemError> {
        let f = |name: &str| {
            if field.is_empty() {
                name.to_string()
            } else {
                format!("{field}.{name}")
            }
        };
        check_matrices([&mass, &damping, &stiffness], &f)?;
        check_names(&names, mass.nrows(), &f)?;
        if !(hysteretic_g.is_finite() && hysteretic_g >= 0.0) {
            return Err(SystemError::InvalidValue {
                field: f("g"),
                value: format!("{hysteretic_g:?}"),
                expected: "a finite hysteretic damping >= 0".into(),
            });
        }
        check_symmetric([&mass, &stiffness], &f)?;
        let M = (&mass + mass.transpose()) * 0.5;
        let K = (&stiffness + stiffness.transpose()) * 0.5;
        let Linv = mass_factor_inverse(&M, &f)?;
        check_semidefinite(&Linv, &K, &f)?;
        Ok(Self {
            mass: M,
            damping,
            stiffness: K,
            hysteretic_g,
            per_mode: None,
            names,
            mass_factor_inverse: Linv,
        })
    }

    /// L⁻¹ of the mass's Cholesky factor M = L Lᵀ: `L⁻¹ A L⁻ᵀ` is A in mass-normalised
    /// coordinates. Always exists (a mass that has none is refused by [`Structure::new`]).
    pub fn mass_factor_inverse(&self) -> &DMatrix<f64> {
        &self.mass_factor_inverse
    }

    /// Number of degrees of freedom n.
    pub fn dof(&self) -> usize {
        self.mass.nrows()
    }

    pub fn mass(&self) -> &DMatrix<f64> {
        &self.mass
    }

    pub fn damping(&self) -> &DMatrix<f64> {
        &self.damping
    }

    pub fn stiffness(&self) -> &DMatrix<f64> {
        &self.stiffness
    }

    /// Hysteretic (Nastran-style) structural damping g: stiffness `K(1 + ig)` in harmonic motion.
    /// 0 when the damping is given per mode ([`Self::hysteretic_stiffness`]).
    pub fn hysteretic_g(&self) -> f64 {
        self.hysteretic_g
    }

    /// Whether there is hysteretic damping (uniform or per mode).
    pub fn has_hysteretic_damping(&self) -> bool {
        self.hysteretic_g > 0.0 || self.per_mode.is_some()
    }

    /// The largest hysteretic g of any mode (the uniform g, or the largest per-mode one).
    pub fn hysteretic_g_max(&self) -> f64 {
        self.per_mode.as_ref().map_or(self.hysteretic_g, |p| p.max)
    }

    /// Hysteretic damping given per mode: `K_g = M Φ diag(g_i ω_i²) Φᵀ M`, the imaginary
    /// stiffness of harmonic motion (`K + iK_g`; a uniform g is `gK`, [`Self::hysteretic_g`],
    /// and this is `None`).
    pub fn hysteretic_stiffness(&self) -> Option<&DMatrix<f64>> {
        self.per_mode.as_ref().map(|p| &p.k_g)
    }

    /// The per-coordinate g of [`Self::with_modal_g`] (`None` for a uniform g).
    pub fn modal_g(&self) -> Option<&[f64]> {
        self.per_mode
            .as_ref()
            .and_then(|p| p.by_coordinate.as_deref())
    }

    /// The viscous equivalent of the hysteretic damping at frequency ω (> 0): `gK/ω`, or
    /// `K_g/ω` per mode (zero without hysteretic damping).
    pub fn hysteretic_at(&self, omega: f64) -> DMatrix<f64> {
        match &self.per_mode {
            Some(p) => &p.k_g * (1.0 / omega),
            None => &self.stiffness * (self.hysteretic_g / omega),
        }
    }

    /// Hysteretic damping per mode, as a modal model gives it (Nastran's g per mode, e.g.
    /// from TABDMP1 at each mode's frequency): `g[i]` acts on the wind-off mode whose kinetic
    /// energy is mostly coordinate i (as `modal.zeta`), `K_g = M Φ diag(g_i ω_i²) Φᵀ M`. Equal
    /// values are the uniform g (exactly: the same structure as [`Self::new`] with that g).
    /// Replaces any hysteretic g the structure had.
    pub fn with_modal_g(&self, g: &[f64], field: &str) -> Result<Self, SystemError> {
        let n = self.dof();
        if g.len() != n {
            return Err(SystemError::Shape {
                field: field.into(),
                found: format!("{} values", g.len()),
                expected: format!("one hysteretic damping g per mode ({n})"),
            });
        }
        for (i, &x) in g.iter().enumerate() {
            if !(x.is_finite() && x >= 0.0) {
                return Err(SystemError::InvalidValue {
                    field: format!("{field}[{i}]"),
                    value: format!("{x:?}"),
                    expected: "a finite hysteretic damping g >= 0".into(),
                });
            }
        }
        let modes = self.wind_off_modes()?;
        let by_mode: Vec<f64> = modes.iter().map(|m| g[m.dominant]).collect();
        Ok(self.with_wind_off_g(&modes, &by_mode, Some(g.to_vec())))
    }

    /// Hysteretic damping per mode from a table against frequency (Nastran's TABDMP1): each
    /// elastic wind-off mode takes the table's g at its frequency (Hz; rigid-body modes have no
    /// stiffness to damp). A mode outside the table's frequencies is an error naming it.
    pub fn with_damping_table(
        &self,
        table: &DampingTable,
        field: &str,
    ) -> Result<Self, SystemError> {
        let modes = self.wind_off_modes()?;
        let mut by_mode = Vec::with_capacity(modes.len());
        for m in &modes {
            if m.rigid {
                by_mode.push(0.0);
                continue;
            }
            let f = m.frequency / std::f64::consts::TAU;
            let g = table.g_at(f).ok_or_else(|| SystemError::InvalidValue {
                field: field.into(),
                value: format!(
                    "a table from {} to {} Hz",
                    table.frequency_hz[0],
                    table.frequency_hz[table.frequency_hz.len() - 1]
                ),
                expected: format!(
                    "a table that covers every mode's frequency: mode `{}` is at {f} Hz (not \
                     extrapolated)",
                    m.name
                ),
            })?;
            by_mode.push(g);
        }
        // the per-coordinate list when each coordinate is one mode's (a modal model's modes)
        let mut by_coordinate = vec![f64::NAN; self.dof()];
        for (m, g) in modes.iter().zip(&by_mode) {
            by_coordinate[m.dominant] = *g;
        }
        let by_coordinate = by_coordinate
            .iter()
            .all(|g| !g.is_nan())
            .then_some(by_coordinate);
        Ok(self.with_wind_off_g(&modes, &by_mode, by_coordinate))
    }

    /// `g[i]` on wind-off mode i (equal values: the uniform g exactly).
    fn with_wind_off_g(
        &self,
        modes: &[WindOffMode],
        g: &[f64],
        by_coordinate: Option<Vec<f64>>,
    ) -> Self {
        let mut s = self.clone();
        s.per_mode = None;
        let elastic: Vec<f64> = modes
            .iter()
            .zip(g)
            .filter(|(m, _)| !m.rigid)
            .map(|(_, g)| *g)
            .collect();
        if let Some(&first) = elastic.first() {
            // exactly equal values are the scalar g, bit for bit (the point of the test)
            #[allow(clippy::float_cmp)]
            let uniform = elastic.iter().all(|&x| x == first);
            if uniform {
                s.hysteretic_g = first;
                return s;
            }
        }
        s.hysteretic_g = 0.0;
        s.per_mode = Some(PerModeG {
            k_g: self.modal_matrix(modes, |i, m| g[i] * m.frequency * m.frequency),
            by_coordinate,
            max: g.iter().copied().fold(0.0, f64::max),
        });
        s
    }

    /// One name per coordinate.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The same structure without hysteretic damping (g = 0).
    pub fn without_hysteretic_damping(&self) -> Self {
        let mut s = self.clone();
        s.hysteretic_g = 0.0;
        s.per_mode = None;
        s
    }

    /// The same structure with viscous damping from modal damping ratios ζ_i added:
    /// `C += M Φ diag(2ζ_i ω_i) Φᵀ M` with Φ the mass-normalised wind-off modes (ζ_i of a
    /// rigid-body mode has no effect). `zeta` has one ratio per coordinate: each wind-off mode
    /// takes the ratio of its dominant coordinate (for modal coordinates, its own).
    pub fn with_modal_damping(&self, zeta: &[f64], field: &str) -> Result<Self, SystemError> {
        let n = self.dof();
        if zeta.len() != n {
            return Err(SystemError::Shape {
                field: field.into(),
                found: format!("{} ratios", zeta.len()),
                expected: format!("one damping ratio per mode ({n})"),
            });
        }
        for (i, &z) in zeta.iter().enumerate() {
            if !(z.is_finite() && z >= 0.0) {
                return Err(SystemError::InvalidValue {
                    field: format!("{field}[{i}]"),
                    value: format!("{z:?}"),
                    expected: "a finite damping ratio >= 0".into(),
                });
            }
        }
        let modes = self.wind_off_modes()?;
        let c = self.modal_matrix(&modes, |_, m| 2.0 * zeta[m.dominant] * m.frequency);
        let mut s = self.clone();
        s.damping += c;
        Ok(s)
    }

    /// `M Φ diag(d_i) Φᵀ M`: the matrix that acts as `d_i` on mass-normalised mode i.
    pub fn modal_matrix(
        &self,
        modes: &[WindOffMode],
        d: impl Fn(usize, &WindOffMode) -> f64,
    ) -> DMatrix<f64> {
        let n = self.dof();
        let mut out = DMatrix::zeros(n, n);
        for (i, m) in modes.iter().enumerate() {
            let phi = nalgebra::DVector::from_column_slice(&m.shape);
            let mphi = &self.mass * &phi;
            out += &mphi * mphi.transpose() * d(i, m);
        }
        out
    }

    /// The viscous equivalent of hysteretic damping, one value per mode: `C_g = g M Φ diag(ω_i)
    /// Φᵀ M` acts on mass-normalised mode i as `g ω_i` (its `g K/ω` at its own wind-off
    /// frequency). Zero when g = 0. One matrix for all modes, so that a stability sweep solves
    /// one eigenproblem per speed.
    pub fn hysteretic_modal_damping(&self) -> Result<DMatrix<f64>, LinalgError> {
        let n = self.dof();
        if let Some(p) = &self.per_mode {
            // each mode's own g, φᵀ K_g φ / ω² (mass-normalised φ), times ω
            let modes = self.wind_off_modes()?;
            return Ok(self.modal_matrix(&modes, |_, m| {
                if m.frequency > 0.0 {
                    let phi = nalgebra::DVector::from_column_slice(&m.shape);
                    (phi.transpose() * &p.k_g * &phi)[(0, 0)] / m.frequency
                } else {
                    0.0
                }
            }));
        }
        if self.hysteretic_g <= 0.0 {
            return Ok(DMatrix::zeros(n, n));
        }
        let modes = self.wind_off_modes()?;
        Ok(self.modal_matrix(&modes, |_, m| self.hysteretic_g * m.frequency))
    }

    /// The structure in coordinates `q = Φ η`: `ΦᵀMΦ`, `ΦᵀCΦ`, `ΦᵀKΦ`, with new names.
    pub fn transformed(&self, phi: &DMatrix<f64>, names: Vec<String>) -> Result<Self, SystemError> {
        let t = |m: &DMatrix<f64>| phi.transpose() * m * phi;
        let mut s = Self::new(
            t(&self.mass),
            t(&self.damping),
            t(&self.stiffness),
            self.hysteretic_g,
            names,
            "",
        )?;
        s.per_mode = self.per_mode.as_ref().map(|p| PerModeG {
            k_g: t(&p.k_g),
            by_coordinate: None,
            max: p.max,
        });
        Ok(s)
    }

    /// Undamped normal modes of `K φ = ω² M φ`, sorted by frequency (rigid-body modes first),
    /// each named after the coordinate with the largest share of its kinetic energy
    /// (`φ_i (Mφ)_i`); a repeated name gets a suffix `_2`, `_3`.
    #[allow(non_snake_case)]
    pub fn wind_off_modes(&self) -> Result<Vec<WindOffMode>, LinalgError> {
        let n = self.dof();
        let Linv = &self.mass_factor_inverse;
        let Ks = Linv * &self.stiffness * Linv.transpose();
        let Ks = (&Ks + Ks.transpose()) * 0.5;
        let eig = crate::linalg::symmetric_eigen(Ks, || "the wind-off modes".into())?;
        let top = eig.eigenvalues.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
        let mut modes: Vec<WindOffMode> = Vec::with_capacity(n);
        for &i in &order {
            let phi = Linv.transpose() * eig.eigenvectors.column(i);
            let mphi = &self.mass * &phi;
            let dominant = (0..n)
                .max_by(|&a, &b| {
                    (phi[a] * mphi[a])
                        .abs()
                        .total_cmp(&(phi[b] * mphi[b]).abs())
                })
                .unwrap_or(0);
            // Sign convention: the dominant entry positive.
            let sign = if phi[dominant] < 0.0 { -1.0 } else { 1.0 };
            let base = self.names[dominant].clone();
            let count = modes
                .iter()
                .filter(|m| m.name == base || m.name.starts_with(&format!("{base}_")))
                .count();
            let name = if count == 0 {
                base
            } else {
                format!("{base}_{}", count + 1)
            };
            let w2 = eig.eigenvalues[i];
            let rigid = w2 <= RIGID_BODY_RTOL * top;
            modes.push(WindOffMode {
                name,
                frequency: if rigid { 0.0 } else { w2.sqrt() },
                shape: phi.iter().map(|v| v * sign).collect(),
                rigid,
                dominant,
            });
        }
        Ok(modes)
    }
}

/// `L⁻¹ K L⁻ᵀ` (symmetrized), or None if L is singular.
#[allow(non_snake_case)]
/// The Schur complement of the last `extra` coordinates of the symmetric `mass`, one at a
/// time: for each appended coordinate d (in order), `M_dd − m_dᵀ M_0⁻¹ m_d` with `M_0` the
/// block of the coordinates before it and `m_d` its coupling with them. The matrix is positive
/// definite iff `M_0` of the first coordinates is and every one of these is > 0; the index (from
/// 0 among the appended) and value of the first that is not, or `None`. How a flap or a control
/// surface whose inertial coupling makes the mass indefinite is named by its own field.
pub fn first_indefinite_appended(mass: &DMatrix<f64>, extra: usize) -> Option<(usize, f64)> {
    let n = mass.nrows();
    for i in 0..extra {
        let d = n - extra + i;
        let m0 = mass.view((0, 0), (d, d)).into_owned();
        let md = mass.view((0, d), (d, 1)).into_owned();
        let schur = match m0.cholesky() {
            Some(ch) => mass[(d, d)] - (md.transpose() * ch.solve(&md))[(0, 0)],
            None => return None,
        };
        if !(schur.is_finite() && schur > 0.0) {
            return Some((i, schur));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("q{i}")).collect()
    }

    #[test]
    fn rigid_body_modes_come_first_with_zero_frequency() {
        let m = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![2.0, 1.0, 3.0]));
        let k = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.0, 4.0, 0.0]));
        let s = Structure::new(m, DMatrix::zeros(3, 3), k, 0.0, names(3), "").unwrap();
        let modes = s.wind_off_modes().unwrap();
        assert!(modes[0].rigid && modes[1].rigid && !modes[2].rigid);
        assert!(modes[0].frequency.abs() < f64::MIN_POSITIVE);
        assert!((modes[2].frequency - 2.0).abs() < 1e-14);
        assert_eq!(modes[2].name, "q1");
    }

    #[test]
    fn bad_matrices_are_errors_naming_the_field() {
        let i2 = DMatrix::<f64>::identity(2, 2);
        let neg = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let e = Structure::new(i2.clone(), i2.clone(), neg, 0.0, names(2), "modal").unwrap_err();
        assert!(e.to_string().contains("modal.stiffness"), "{e}");
        let asym = DMatrix::from_row_slice(2, 2, &[1.0, 0.5, 0.0, 1.0]);
        let e = Structure::new(asym, i2.clone(), i2.clone(), 0.0, names(2), "modal").unwrap_err();
        assert!(e.to_string().contains("modal.mass") && e.to_string().contains("symmetric"));
        let e = Structure::new(neg_def(), i2.clone(), i2.clone(), 0.0, names(2), "m").unwrap_err();
        assert!(matches!(e, SystemError::MassNotPositiveDefinite { .. }));
        let e = Structure::new(
            i2.clone(),
            i2.clone(),
            i2.clone(),
            0.0,
            vec!["a".into(), "a".into()],
            "m",
        )
        .unwrap_err();
        assert!(e.to_string().contains("distinct"));
        let e = Structure::new(
            i2.clone(),
            DMatrix::zeros(3, 3),
            i2,
            f64::NAN,
            names(2),
            "m",
        )
        .unwrap_err();
        assert!(e.to_string().contains("m.damping"));
    }

    fn neg_def() -> DMatrix<f64> {
        DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0])
    }

    #[test]
    fn modal_damping_gives_the_ratio_of_each_mode() {
        let m = DMatrix::from_row_slice(2, 2, &[2.0, 0.3, 0.3, 1.0]);
        let k = DMatrix::from_row_slice(2, 2, &[8.0, -1.0, -1.0, 9.0]);
        let s = Structure::new(m, DMatrix::zeros(2, 2), k, 0.0, names(2), "")
            .unwrap()
            .with_modal_damping(&[0.01, 0.05], "zeta")
            .unwrap();
        for mode in s.wind_off_modes().unwrap().iter() {
            let phi = nalgebra::DVector::from_column_slice(&mode.shape);
            let c = (phi.transpose() * s.damping() * &phi)[(0, 0)];
            let zeta = c / (2.0 * mode.frequency);
            assert!((zeta - [0.01, 0.05][mode.dominant]).abs() < 1e-14, "{zeta}");
        }
    }
}
