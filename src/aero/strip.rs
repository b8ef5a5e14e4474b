//! Strip theory for a straight, uniform wing: Theodorsen's section Q(k) at every strip,
//! integrated over the span with assumed mode shapes.
//!
//! Coordinates `η = [q₁ … q_nb, p₁ … p_nt]`: bending amplitudes (deflection `h(y) = Σ φ_i(y)
//! q_i`, positive down, in the model's length unit) and torsion amplitudes (twist `θ(y) = Σ
//! ψ_j(y) p_j`, nose-up, rad). Each strip carries the section's forces `[−L b, M_ea] = ½ρU²
//! Q_s(k) [h/b, θ]` (see [`super::theodorsen`]); by virtual work the generalized forces are
//! `F_qi = ∫ −L φ_i dy`, `F_pj = ∫ M_ea ψ_j dy`, so with the overlap integrals `(φφ)_ik = ∫ φ_i
//! φ_k dy` etc.
//!
//! ```text
//! Q = [[Q_hh/b² (φφ), Q_hθ/b (φψ)], [Q_θh/b (ψφ), Q_θθ (ψψ)]],
//! ```
//!
//! followed by three **load rows** (aerodynamic loads of the whole wing, not generalized
//! forces): the total lift `∫ L dy` (up), its root bending moment `∫ y L dy` (tip up) and the
//! torque about the elastic axis `∫ M_ea dy` (nose-up). A spanwise-uniform vertical gust w (up)
//! gives `Q_G = [G_h/b ∫φ_i; G_θ ∫ψ_j; load rows]` from the section's gust column `[G_h, G_θ]`.
//! The wing is analytic at every k: no table.
//!
//! ## A trailing-edge flap over part of the span
//! With a [`StripFlap`] (hinge `c` semichords aft of mid-chord, over `y₀ ≤ y ≤ y₁`, rotating
//! rigidly by β, trailing edge down) the coordinates are `[q, p, β]` and each strip of the flap
//! carries the flap section's 3×3 forces `[−L b, M_ea, M_β]` ([`super::flap`]). The plain blocks
//! are unchanged (the flap section's plunge-pitch block is the section's), and with the flap
//! integrals `(φ)_f = ∫_{y₀}^{y₁} φ_i dy`, `(ψ)_f`, the flap's span `l_f = y₁ − y₀`:
//!
//! ```text
//! Q_qβ = Q_hβ/b (φ)_f,  Q_pβ = Q_θβ (ψ)_f,  Q_βq = Q_βh/b (φ)_f,  Q_βp = Q_βθ (ψ)_f,  Q_ββ = Q_ββ l_f,
//! ```
//!
//! and the load rows gain the flap's lift `−Q_hβ/b l_f`, root bending `−Q_hβ/b ∫_f y dy` and
//! torque `Q_θβ l_f`; the gust column gains the flap row `G_β l_f`.
//!
//! ## References
//! - R. L. Bisplinghoff, H. Ashley, R. L. Halfman, *Aeroelasticity*, 1955, §9.2 (strip theory
//!   with assumed modes).
//! - M. Goland, *The flutter of a uniform cantilever wing*, J. Appl. Mech. 12 (1945) A197–A208.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use super::theodorsen::SectionAero;

/// Names of the load rows, in order.
pub const LOAD_ROWS: [&str; 3] = ["lift", "aero_root_bending", "aero_torque"];

/// Strip-theory aerodynamics of a uniform wing (module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct StripAero {
    section: SectionAero,
    /// ∫ φ_i φ_k, ∫ φ_i ψ_l, ∫ ψ_j ψ_l.
    phi_phi: DMatrix<f64>,
    phi_psi: DMatrix<f64>,
    psi_psi: DMatrix<f64>,
    /// ∫ φ_i, ∫ ψ_j, ∫ y φ_i, ∫ y ψ_j.
    int_phi: DVector<f64>,
    int_psi: DVector<f64>,
    int_y_phi: DVector<f64>,
    int_y_psi: DVector<f64>,
    span: f64,
    /// Boxed: the flap's integrals would make every `Aero` as large as a flapped wing.
    flap: Option<Box<StripFlap>>,
}

/// A trailing-edge flap over a span range of the wing (module doc): the flap section's
/// aerodynamics and the span integrals of the mode shapes over the flap.
#[derive(Debug, Clone, PartialEq)]
pub struct StripFlap {
    /// The section with its flap (`SectionAero::with_flap`).
    pub section: SectionAero,
    /// ∫_{y₀}^{y₁} φ_i dy and ∫_{y₀}^{y₁} ψ_j dy.
    pub int_phi: DVector<f64>,
    pub int_psi: DVector<f64>,
    /// The flap's span `y₁ − y₀` and `∫_{y₀}^{y₁} y dy`.
    pub length: f64,
    pub int_y: f64,
}

impl StripAero {
    /// From the section's aerodynamics and the span integrals of the mode shapes.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        section: SectionAero,
        phi_phi: DMatrix<f64>,
        phi_psi: DMatrix<f64>,
        psi_psi: DMatrix<f64>,
        int_phi: DVector<f64>,
        int_psi: DVector<f64>,
        int_y_phi: DVector<f64>,
        int_y_psi: DVector<f64>,
        span: f64,
    ) -> Self {
        Self {
            section,
            phi_phi,
            phi_psi,
            psi_psi,
            int_phi,
            int_psi,
            int_y_phi,
            int_y_psi,
            span,
            flap: None,
        }
    }

    /// The same wing with a trailing-edge flap (module doc): one more coordinate β.
    pub fn with_flap(self, flap: StripFlap) -> Self {
        Self {
            flap: Some(Box::new(flap)),
            ..self
        }
    }

    /// The flap, if the wing has one.
    pub fn flap(&self) -> Option<&StripFlap> {
        self.flap.as_deref()
    }

    pub fn bending(&self) -> usize {
        self.phi_phi.nrows()
    }

    pub fn torsion(&self) -> usize {
        self.psi_psi.nrows()
    }

    /// Generalized coordinates n = bending + torsion (+ 1 with a flap).
    pub fn dof(&self) -> usize {
        self.bending() + self.torsion() + usize::from(self.flap.is_some())
    }

    /// n generalized rows and the three load rows.
    pub fn rows(&self) -> usize {
        self.dof() + LOAD_ROWS.len()
    }

    pub fn section(&self) -> &SectionAero {
        &self.section
    }

    /// Q(k) (rows × n).
    pub fn q(&self, k: f64) -> DMatrix<Complex64> {
        let plain = self.plain_q(k);
        let Some(f) = &self.flap else {
            return plain;
        };
        let (nb, nt) = (self.bending(), self.torsion());
        let n = nb + nt;
        let b = self.section.semichord;
        let s = f.section.q(k);
        let (hb, tb, bh, bt, bb) = (
            s[(0, 2)] / b,
            s[(1, 2)],
            s[(2, 0)] / b,
            s[(2, 1)],
            s[(2, 2)],
        );
        let mut q = DMatrix::zeros(n + 1 + LOAD_ROWS.len(), n + 1);
        q.view_mut((0, 0), (n, n))
            .copy_from(&plain.view((0, 0), (n, n)));
        q.view_mut((n + 1, 0), (LOAD_ROWS.len(), n))
            .copy_from(&plain.view((n, 0), (LOAD_ROWS.len(), n)));
        for i in 0..nb {
            q[(i, n)] = hb * f.int_phi[i];
            q[(n, i)] = bh * f.int_phi[i];
        }
        for j in 0..nt {
            q[(nb + j, n)] = tb * f.int_psi[j];
            q[(n, nb + j)] = bt * f.int_psi[j];
        }
        q[(n, n)] = bb * f.length;
        q[(n + 1, n)] = -hb * f.length;
        q[(n + 2, n)] = -hb * f.int_y;
        q[(n + 3, n)] = tb * f.length;
        q
    }

    /// Q(k) of the wing without its flap.
    fn plain_q(&self, k: f64) -> DMatrix<Complex64> {
        let (nb, nt) = (self.bending(), self.torsion());
        let n = nb + nt;
        let b = self.section.semichord;
        let s = self.section.q(k);
        let (hh, ht, th, tt) = (s[(0, 0)] / (b * b), s[(0, 1)] / b, s[(1, 0)] / b, s[(1, 1)]);
        // Built in place, block by block (one allocation, no transposed copy of (φψ)): the same
        // products as scaling each overlap matrix.
        let mut q = DMatrix::zeros(n + LOAD_ROWS.len(), n);
        for j in 0..nb {
            for i in 0..nb {
                q[(i, j)] = hh * self.phi_phi[(i, j)];
            }
            for i in 0..nt {
                q[(nb + i, j)] = th * self.phi_psi[(j, i)];
            }
        }
        for j in 0..nt {
            for i in 0..nb {
                q[(i, nb + j)] = ht * self.phi_psi[(i, j)];
            }
            for i in 0..nt {
                q[(nb + i, nb + j)] = tt * self.psi_psi[(i, j)];
            }
        }
        // Lift L = −(F_h)/b per strip, F_h = ½ρU²(Q_hh h/b + Q_hθ θ).
        for i in 0..nb {
            q[(n, i)] = -hh * self.int_phi[i];
            q[(n + 1, i)] = -hh * self.int_y_phi[i];
            q[(n + 2, i)] = th * self.int_phi[i];
        }
        for j in 0..nt {
            q[(n, nb + j)] = -ht * self.int_psi[j];
            q[(n + 1, nb + j)] = -ht * self.int_y_psi[j];
            q[(n + 2, nb + j)] = tt * self.int_psi[j];
        }
        q
    }

    /// The gust column (rows × 1) of a spanwise-uniform gust.
    pub fn gust_column(&self, k: f64) -> DMatrix<Complex64> {
        let (nb, nt) = (self.bending(), self.torsion());
        let n = nb + nt;
        let b = self.section.semichord;
        let g = self.section.gust_column(k);
        let (gh, gt) = (g[(0, 0)] / b, g[(1, 0)]);
        let mut q = DMatrix::zeros(n + LOAD_ROWS.len(), 1);
        for i in 0..nb {
            q[(i, 0)] = gh * self.int_phi[i];
        }
        for j in 0..nt {
            q[(nb + j, 0)] = gt * self.int_psi[j];
        }
        let l = self.span;
        q[(n, 0)] = -gh * l;
        q[(n + 1, 0)] = -gh * 0.5 * l * l;
        q[(n + 2, 0)] = gt * l;
        let Some(f) = &self.flap else {
            return q;
        };
        let mut out = DMatrix::zeros(n + 1 + LOAD_ROWS.len(), 1);
        out.view_mut((0, 0), (n, 1))
            .copy_from(&q.view((0, 0), (n, 1)));
        out[(n, 0)] = f.section.gust_column(k)[(2, 0)] * f.length;
        out.view_mut((n + 1, 0), (LOAD_ROWS.len(), 1))
            .copy_from(&q.view((n, 0), (LOAD_ROWS.len(), 1)));
        out
    }
}
