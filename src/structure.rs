//! Structural mass, damping and stiffness in generalized coordinates.
//!
//! The typical section uses `q = [h/b, θ]` (h positive down, θ positive nose-up, both about the
//! elastic axis), so that the work-conjugate generalized forces are `[-L·b, M_ea]` and every
//! entry of `M`, `C`, `K` has the unit of a moment (N·m per unit span for `K`).

use nalgebra::{DMatrix, SymmetricEigen};

use crate::error::LinalgError;

/// Dimensional typical-section parameters (per unit span).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TypicalSection {
    /// Semichord b (m).
    pub semichord: f64,
    /// Elastic axis aft of mid-chord (semichords).
    pub a: f64,
    /// Mass per unit span m (kg/m).
    pub mass: f64,
    /// Static moment about the elastic axis S = m·b·x_θ (kg·m/m), positive for the centre of
    /// mass aft of the elastic axis.
    pub static_moment: f64,
    /// Pitch inertia about the elastic axis I_θ (kg·m²/m).
    pub inertia: f64,
    /// Plunge stiffness k_h (N/m per m).
    pub k_h: f64,
    /// Pitch stiffness k_θ (N·m/rad per m).
    pub k_theta: f64,
    /// Viscous damping ratio of the uncoupled plunge spring.
    pub zeta_h: f64,
    /// Viscous damping ratio of the uncoupled pitch spring.
    pub zeta_theta: f64,
    /// Hysteretic (Nastran-style) structural damping: stiffness `K(1 + ig)`.
    pub g: f64,
}

impl TypicalSection {
    /// Centre of mass aft of the elastic axis, x_θ = S/(m b) (semichords).
    pub fn x_theta(&self) -> f64 {
        self.static_moment / (self.mass * self.semichord)
    }

    /// Squared radius of gyration r² = I/(m b²).
    pub fn r2(&self) -> f64 {
        self.inertia / (self.mass * self.semichord * self.semichord)
    }

    /// Uncoupled plunge frequency ω_h = √(k_h/m) (rad/s).
    pub fn omega_h(&self) -> f64 {
        (self.k_h / self.mass).sqrt()
    }

    /// Uncoupled pitch frequency ω_θ = √(k_θ/I) (rad/s).
    pub fn omega_theta(&self) -> f64 {
        (self.k_theta / self.inertia).sqrt()
    }

    /// Mass ratio μ = m/(πρb²).
    pub fn mass_ratio(&self, density: f64) -> f64 {
        self.mass / (std::f64::consts::PI * density * self.semichord * self.semichord)
    }

    /// `M`, `C`, `K` in `q = [h/b, θ]`:
    ///
    /// ```text
    /// M = [[m b², S b], [S b, I]],  K = diag(k_h b², k_θ),
    /// C = diag(2 ζ_h √(k_h m) b², 2 ζ_θ √(k_θ I))
    /// ```
    #[allow(non_snake_case)]
    pub fn structure(&self) -> Structure {
        let b = self.semichord;
        let M = DMatrix::from_row_slice(
            2,
            2,
            &[
                self.mass * b * b,
                self.static_moment * b,
                self.static_moment * b,
                self.inertia,
            ],
        );
        let K = DMatrix::from_row_slice(2, 2, &[self.k_h * b * b, 0.0, 0.0, self.k_theta]);
        let C = DMatrix::from_row_slice(
            2,
            2,
            &[
                2.0 * self.zeta_h * (self.k_h * self.mass).sqrt() * b * b,
                0.0,
                0.0,
                2.0 * self.zeta_theta * (self.k_theta * self.inertia).sqrt(),
            ],
        );
        Structure {
            mass: M,
            damping: C,
            stiffness: K,
            hysteretic_g: self.g,
            dof_names: vec!["plunge".into(), "pitch".into()],
        }
    }
}

/// Linear structure `M q̈ + C q̇ + K q = F` in n generalized coordinates, with optional
/// hysteretic damping `g` (stiffness `K(1 + ig)` in harmonic motion).
#[derive(Debug, Clone, PartialEq)]
pub struct Structure {
    pub mass: DMatrix<f64>,
    pub damping: DMatrix<f64>,
    pub stiffness: DMatrix<f64>,
    pub hysteretic_g: f64,
    /// One name per coordinate ("plunge", "pitch", or "mode1", ...).
    pub dof_names: Vec<String>,
}

/// An undamped wind-off normal mode.
#[derive(Debug, Clone, PartialEq)]
pub struct WindOffMode {
    /// Name from the coordinate that carries most of its kinetic energy.
    pub name: String,
    /// Natural frequency (rad/s).
    pub frequency: f64,
    /// Mass-normalized shape (φᵀ M φ = 1).
    pub shape: Vec<f64>,
}

impl Structure {
    /// Number of degrees of freedom n.
    pub fn dof(&self) -> usize {
        self.mass.nrows()
    }

    /// Undamped normal modes of `K φ = ω² M φ`, sorted by frequency, each named after the
    /// coordinate with the largest share of its kinetic energy (`φ_i (Mφ)_i`); a repeated name
    /// gets a suffix `_2`, `_3`.
    #[allow(non_snake_case)]
    pub fn wind_off_modes(&self) -> Result<Vec<WindOffMode>, LinalgError> {
        let n = self.dof();
        if self
            .mass
            .iter()
            .chain(self.stiffness.iter())
            .any(|v| !v.is_finite())
        {
            return Err(LinalgError::EigenNotConverged {
                size: n,
                context: "the wind-off modes (a mass or stiffness entry is not finite)".into(),
            });
        }
        let L = self
            .mass
            .clone()
            .cholesky()
            .ok_or_else(|| LinalgError::Singular {
                what: "structural mass (not positive definite)".into(),
                context: "the wind-off modes".into(),
            })?
            .l();
        let Linv = L
            .clone()
            .try_inverse()
            .ok_or_else(|| LinalgError::Singular {
                what: "structural mass".into(),
                context: "the wind-off modes".into(),
            })?;
        let Ks = &Linv * &self.stiffness * Linv.transpose();
        let Ks = (&Ks + Ks.transpose()) * 0.5;
        let eig = SymmetricEigen::try_new(Ks, f64::EPSILON, 1000 * n.max(1)).ok_or_else(|| {
            LinalgError::EigenNotConverged {
                size: n,
                context: "the wind-off modes".into(),
            }
        })?;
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
            let base = self.dof_names[dominant].clone();
            let count = modes
                .iter()
                .filter(|m| m.name == base || m.name.starts_with(&format!("{base}_")))
                .count();
            let name = if count == 0 {
                base
            } else {
                format!("{base}_{}", count + 1)
            };
            modes.push(WindOffMode {
                name,
                frequency: eig.eigenvalues[i].max(0.0).sqrt(),
                shape: phi.iter().copied().collect(),
            });
        }
        Ok(modes)
    }
}
