//! Generalized aerodynamic forces `Q(k)` in harmonic motion.
//!
//! Normalization, for every aerodynamic model: the generalized force on the coordinates `q` in
//! harmonic motion `q̄ e^{iωt}` is
//!
//! ```text
//! F = ½ ρ U² Q(k) q̄,     k = ω b / U,
//! ```
//!
//! with `b` the reference semichord (Nastran's QHH with `q_dyn = ½ρU²` and `k = ω(REFC/2)/V`).
//!
//! A provider's matrix has `rows >= n` rows: the n generalized forces first, then any extra
//! **load rows** (e.g. a wing's total lift) that are aerodynamic loads but not generalized
//! forces. The extra rows are fitted with the same lags and recovered as outputs; they never
//! enter the equations of motion. A gust column `Q_G(k)` (rows × 1) gives the force of a vertical
//! gust w: `F = ½ρU² Q_G(k) (w/U)`.

pub mod table;
pub mod theodorsen;

use nalgebra::DMatrix;
use num_complex::Complex64;

use table::AeroTable;
use theodorsen::SectionAero;

/// The aerodynamic models `fluttersim` knows. A new model is a new file in `aero/` and a new
/// variant here, never a branch inside the analyses.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Aero {
    /// Theodorsen's strip theory for a pitch-plunge typical section (2 coordinates).
    Section(SectionAero),
    /// A table of `Q(k)` (and optionally `Q_G(k)`), interpolated.
    Table(AeroTable),
}

impl Aero {
    /// `Q(k)` (rows × n complex); `k >= 0` (negative k gives the conjugate).
    pub fn q(&self, k: f64) -> DMatrix<Complex64> {
        match self {
            Aero::Section(s) => s.q(k),
            Aero::Table(t) => t.q().eval(k),
        }
    }

    /// The gust column `Q_G(k)` (rows × 1), if the model has one.
    pub fn gust_column(&self, k: f64) -> Option<DMatrix<Complex64>> {
        match self {
            Aero::Section(s) => Some(s.gust_column(k)),
            Aero::Table(t) => t.gust().map(|g| g.eval(k)),
        }
    }

    /// Whether the model has a gust column.
    pub fn has_gust(&self) -> bool {
        match self {
            Aero::Section(_) => true,
            Aero::Table(t) => t.gust().is_some(),
        }
    }

    /// Number of generalized coordinates n (columns of Q).
    pub fn dof(&self) -> usize {
        match self {
            Aero::Section(_) => 2,
            Aero::Table(t) => t.q().shape().1,
        }
    }

    /// Rows of Q: n generalized forces, then the extra load rows.
    pub fn rows(&self) -> usize {
        match self {
            Aero::Section(_) => 2,
            Aero::Table(t) => t.q().shape().0,
        }
    }

    /// The tabulated knots of Q (the fit uses these samples), or None for an analytic model.
    pub fn table_k(&self) -> Option<&[f64]> {
        match self {
            Aero::Table(t) => Some(t.q().k()),
            _ => None,
        }
    }

    /// The tabulated knots of the gust column, or None.
    pub fn gust_table_k(&self) -> Option<&[f64]> {
        match self {
            Aero::Table(t) => t.gust().map(|g| g.k()),
            _ => None,
        }
    }

    /// Largest k at which the model is known (a table's last knot), or None (any k).
    pub fn k_max(&self) -> Option<f64> {
        match self {
            Aero::Table(t) => Some(t.q().k_max()),
            _ => None,
        }
    }

    /// A short description for reports (`theodorsen (exact)`, `table, 15 k, spline`).
    pub fn describe(&self) -> String {
        match self {
            Aero::Section(s) => format!("Theodorsen section, C(k) {}", s.kind.as_str()),
            Aero::Table(t) => format!(
                "table of {} reduced frequencies up to k = {}{}, {} interpolation",
                t.q().k().len() - usize::from(t.q().added_zero()),
                t.q().k_max(),
                if t.q().added_zero() {
                    " (Q(0) = Re Q(k_1) added)"
                } else {
                    ""
                },
                t.q().interpolation().name()
            ),
        }
    }
}
