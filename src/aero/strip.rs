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
        }
    }

    pub fn bending(&self) -> usize {
        self.phi_phi.nrows()
    }

    pub fn torsion(&self) -> usize {
        self.psi_psi.nrows()
    }

    /// Generalized coordinates n = bending + torsion.
    pub fn dof(&self) -> usize {
        self.bending() + self.torsion()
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
        let (nb, nt) = (self.bending(), self.torsion());
        let n = nb + nt;
        let b = self.section.semichord;
        let s = self.section.q(k);
        let (hh, ht, th, tt) = (s[(0, 0)] / (b * b), s[(0, 1)] / b, s[(1, 0)] / b, s[(1, 1)]);
        let c = |m: &DMatrix<f64>, f: Complex64| m.map(|v| f * v);
        let mut q = DMatrix::zeros(n + LOAD_ROWS.len(), n);
        q.view_mut((0, 0), (nb, nb))
            .copy_from(&c(&self.phi_phi, hh));
        q.view_mut((0, nb), (nb, nt))
            .copy_from(&c(&self.phi_psi, ht));
        q.view_mut((nb, 0), (nt, nb))
            .copy_from(&c(&self.phi_psi.transpose(), th));
        q.view_mut((nb, nb), (nt, nt))
            .copy_from(&c(&self.psi_psi, tt));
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
        q
    }
}
