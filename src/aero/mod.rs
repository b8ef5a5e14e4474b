//! Generalized aerodynamic forces `Q(k)` in harmonic motion.
//!
//! Normalization, for every aerodynamic model: the generalized force on the coordinates `q` in
//! harmonic motion `q̄ e^{iωt}` is
//!
//! ```text
//! F = ½ ρ U² Q(k) q̄,     k = ω b / U,
//! ```
//!
//! with `b` the reference semichord. For the typical section `q = [h/b, θ]` and
//! `F = [-L·b, M_ea]` (see [`theodorsen`]).

pub mod theodorsen;

use nalgebra::DMatrix;
use num_complex::Complex64;

use theodorsen::SectionAero;

/// The aerodynamic models `fluttersim` knows. A new model is a new file in `aero/` and a new
/// variant here, never a branch inside the analyses.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Aero {
    /// Theodorsen's strip theory for a pitch-plunge typical section.
    Section(SectionAero),
}

impl Aero {
    /// `Q(k)` (n×n complex) in the normalization of this module; `k >= 0`, exact at `k = 0`.
    pub fn q(&self, k: f64) -> DMatrix<Complex64> {
        match self {
            Aero::Section(s) => s.q(k),
        }
    }

    /// Gust column `Q_G(k)` (n×1): `F = ½ρU² Q_G(k) (w/U)` for a vertical gust w at the
    /// leading edge (see [`SectionAero::gust_column`]).
    pub fn gust_column(&self, k: f64) -> DMatrix<Complex64> {
        match self {
            Aero::Section(s) => s.gust_column(k),
        }
    }

    /// Reference semichord `b` defining `k = ωb/U`.
    pub fn semichord(&self) -> f64 {
        match self {
            Aero::Section(s) => s.semichord,
        }
    }

    /// Number of generalized coordinates.
    pub fn dof(&self) -> usize {
        match self {
            Aero::Section(_) => 2,
        }
    }
}
