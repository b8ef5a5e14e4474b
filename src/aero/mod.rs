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

pub mod flap;
pub mod rational;
pub mod strip;
pub mod table;
pub mod theodorsen;

use nalgebra::DMatrix;
use num_complex::Complex64;

pub use rational::{validate_lags, RationalApprox};
use strip::StripAero;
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
    /// Strip theory for a uniform wing with assumed modes (Theodorsen at every strip).
    Strip(StripAero),
    /// A rational function of Roger's form, exact at every k (a reference for the fitter and
    /// the frequency-domain methods), with an optional gust column of the same form.
    Rational {
        q: RationalApprox,
        gust: Option<RationalApprox>,
    },
    /// Another model in coordinates `q = Φ η`: `[Φᵀ Q_g Φ; Q_e Φ]` (generalized rows `Q_g`
    /// transformed, extra load rows `Q_e` only on the right), gust `[Φᵀ G_g; G_e]`.
    Transformed { inner: Box<Aero>, phi: DMatrix<f64> },
    /// Independent models side by side: Q block-diagonal, the generalized rows of every part
    /// first, then every part's extra load rows; the gust columns stacked (all parts must have
    /// one for the stack to have one).
    Stacked(Vec<Aero>),
}

impl Aero {
    /// `Q(k)` (rows × n complex); `k >= 0` (negative k gives the conjugate).
    pub fn q(&self, k: f64) -> DMatrix<Complex64> {
        match self {
            Aero::Section(s) => s.q(k),
            Aero::Table(t) => t.q().eval(k),
            Aero::Strip(s) => s.q(k),
            Aero::Rational { q, .. } => q.eval(k),
            Aero::Transformed { inner, phi } => {
                let q = inner.q(k);
                let p = phi.map(|v| Complex64::new(v, 0.0));
                let ni = inner.dof();
                let out = &q * &p;
                let g = p.transpose() * out.rows(0, ni);
                let mut full = DMatrix::zeros(g.nrows() + q.nrows() - ni, p.ncols());
                full.rows_mut(0, g.nrows()).copy_from(&g);
                let extra = q.nrows() - ni;
                if extra > 0 {
                    full.rows_mut(g.nrows(), extra)
                        .copy_from(&out.rows(ni, extra));
                }
                full
            }
            Aero::Stacked(parts) => stack(parts, |a| Some(a.q(k)), |a| a.dof())
                .unwrap_or_else(|| DMatrix::zeros(self.rows(), self.dof())),
        }
    }

    /// The gust column `Q_G(k)` (rows × 1), if the model has one.
    pub fn gust_column(&self, k: f64) -> Option<DMatrix<Complex64>> {
        match self {
            Aero::Section(s) => Some(s.gust_column(k)),
            Aero::Table(t) => t.gust().map(|g| g.eval(k)),
            Aero::Strip(s) => Some(s.gust_column(k)),
            Aero::Rational { gust, .. } => gust.as_ref().map(|g| g.eval(k)),
            Aero::Transformed { inner, phi } => {
                let g = inner.gust_column(k)?;
                let ni = inner.dof();
                let p = phi.map(|v| Complex64::new(v, 0.0));
                let top = p.transpose() * g.rows(0, ni);
                let extra = g.nrows() - ni;
                let mut full = DMatrix::zeros(top.nrows() + extra, 1);
                full.rows_mut(0, top.nrows()).copy_from(&top);
                if extra > 0 {
                    full.rows_mut(top.nrows(), extra)
                        .copy_from(&g.rows(ni, extra));
                }
                Some(full)
            }
            Aero::Stacked(parts) => stack(parts, |a| a.gust_column(k), |_| 1).map(|m| {
                // Each part's column sits in its own column of the stack: one gust drives all.
                DMatrix::from_fn(m.nrows(), 1, |i, _| m.row(i).iter().sum())
            }),
        }
    }

    /// Whether the model has a gust column.
    pub fn has_gust(&self) -> bool {
        match self {
            Aero::Section(_) => true,
            Aero::Table(t) => t.gust().is_some(),
            Aero::Strip(_) => true,
            Aero::Rational { gust, .. } => gust.is_some(),
            Aero::Transformed { inner, .. } => inner.has_gust(),
            Aero::Stacked(parts) => parts.iter().all(Aero::has_gust),
        }
    }

    /// Number of generalized coordinates n (columns of Q).
    pub fn dof(&self) -> usize {
        match self {
            Aero::Section(s) => s.dof(),
            Aero::Table(t) => t.q().shape().1,
            Aero::Strip(s) => s.dof(),
            Aero::Rational { q, .. } => q.a(0).ncols(),
            Aero::Transformed { phi, .. } => phi.ncols(),
            Aero::Stacked(parts) => parts.iter().map(Aero::dof).sum(),
        }
    }

    /// Rows of Q: n generalized forces, then the extra load rows.
    pub fn rows(&self) -> usize {
        match self {
            Aero::Section(s) => s.dof(),
            Aero::Table(t) => t.q().shape().0,
            Aero::Strip(s) => s.rows(),
            Aero::Rational { q, .. } => q.a(0).nrows(),
            Aero::Transformed { inner, phi } => phi.ncols() + inner.rows() - inner.dof(),
            Aero::Stacked(parts) => parts.iter().map(Aero::rows).sum(),
        }
    }

    /// The tabulated knots of Q (the fit uses these samples), or None for an analytic model.
    pub fn table_k(&self) -> Option<&[f64]> {
        match self {
            Aero::Table(t) => Some(t.q().k()),
            Aero::Transformed { inner, .. } => inner.table_k(),
            _ => None,
        }
    }

    /// The tabulated knots of the gust column, or None.
    pub fn gust_table_k(&self) -> Option<&[f64]> {
        match self {
            Aero::Table(t) => t.gust().map(|g| g.k()),
            Aero::Transformed { inner, .. } => inner.gust_table_k(),
            _ => None,
        }
    }

    /// A table whose k = 0 knot was added by the rule `Q(0) = Re Q(k₁)` ([`table`]): its first
    /// tabulated k; None otherwise.
    pub fn table_zero_from(&self) -> Option<f64> {
        match self {
            Aero::Table(t) if t.q().added_zero() => t.q().k().get(1).copied(),
            Aero::Transformed { inner, .. } => inner.table_zero_from(),
            _ => None,
        }
    }

    /// Largest k at which the model is known (a table's last knot), or None (any k).
    pub fn k_max(&self) -> Option<f64> {
        match self {
            Aero::Table(t) => Some(t.q().k_max()),
            Aero::Transformed { inner, .. } => inner.k_max(),
            _ => None,
        }
    }

    /// A short description for reports (`theodorsen (exact)`, `table, 15 k, spline`).
    pub fn describe(&self) -> String {
        match self {
            Aero::Section(s) => match s.hinge {
                Some(c) => format!(
                    "Theodorsen section with a flap hinged at c = {c}, C(k) {}",
                    s.kind.as_str()
                ),
                None => format!("Theodorsen section, C(k) {}", s.kind.as_str()),
            },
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
            Aero::Strip(s) => format!(
                "strip theory over {} bending and {} torsion modes, C(k) {}",
                s.bending(),
                s.torsion(),
                s.section().kind.as_str()
            ),
            Aero::Rational { q, .. } => format!("rational function, {} lags", q.n_lags()),
            Aero::Transformed { inner, .. } => format!("{} in other coordinates", inner.describe()),
            Aero::Stacked(parts) => format!(
                "stack of {}",
                parts
                    .iter()
                    .map(Aero::describe)
                    .collect::<Vec<_>>()
                    .join(" | ")
            ),
        }
    }
}

/// Stacks the matrices `f(part)` (rows × cols(part)) of every part: generalized rows of each
/// part in a block diagonal, then each part's extra rows under its own columns. None if a
/// part has none.
fn stack(
    parts: &[Aero],
    f: impl Fn(&Aero) -> Option<DMatrix<Complex64>>,
    cols: impl Fn(&Aero) -> usize,
) -> Option<DMatrix<Complex64>> {
    let mats: Vec<DMatrix<Complex64>> = parts.iter().map(&f).collect::<Option<_>>()?;
    let n: usize = parts.iter().map(Aero::dof).sum();
    let rows: usize = parts.iter().map(Aero::rows).sum();
    let ncols: usize = parts.iter().map(&cols).sum();
    let mut out = DMatrix::zeros(rows, ncols);
    let (mut r_gen, mut r_extra, mut c) = (0, n, 0);
    for (part, m) in parts.iter().zip(&mats) {
        let (ni, ci) = (part.dof(), cols(part));
        let extra = part.rows() - ni;
        out.view_mut((r_gen, c), (ni, ci)).copy_from(&m.rows(0, ni));
        if extra > 0 {
            out.view_mut((r_extra, c), (extra, ci))
                .copy_from(&m.rows(ni, extra));
        }
        r_gen += ni;
        r_extra += extra;
        c += ci;
    }
    Some(out)
}
