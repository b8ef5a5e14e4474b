//! The pitch-plunge typical section: one way of building an [`AeroelasticSystem`].
//!
//! Coordinates `q = [h/b, θ]` (h positive down, θ positive nose-up, both at the elastic axis) so
//! that the work-conjugate generalized forces are `[−L·b, M_ea]` and every entry of `M`, `C`, `K`
//! has the unit of a moment per unit span. This module is the only place that knows it: the
//! I/O maps it builds turn `q` into `h`, `θ` and the generalized forces into lift and moment.

use nalgebra::DMatrix;

use crate::aero::theodorsen::{SectionAero, TheodorsenKind};
use crate::aero::Aero;
use crate::error::SystemError;
use crate::structure::Structure;
use crate::system::{AeroelasticSystem, IoMaps, Signal, Topic, TopicLayout, Visual};
use crate::units::UnitSystem;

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
    pub fn structure(&self) -> Result<Structure, SystemError> {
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
        Structure::new(
            M,
            C,
            K,
            self.g,
            vec!["plunge".into(), "pitch".into()],
            "section",
        )
    }

    /// The apparent-mass A2 of the section: as k → ∞, Q → 2πb²k²[[1, −a], [−a, ⅛ + a²]] and
    /// s² = −k², so A2 = −2πb²[[1, −a], [−a, ⅛ + a²]].
    pub fn apparent_mass_a2(&self) -> DMatrix<f64> {
        let (b, a) = (self.semichord, self.a);
        DMatrix::from_row_slice(2, 2, &[1.0, -a, -a, 0.125 + a * a])
            * (-2.0 * std::f64::consts::PI * b * b)
    }

    /// The section's I/O maps: outputs `h = b q₀` (down) and `θ = q₁` (nose-up); inputs a
    /// plunge force P (down) and a pitch moment M (nose-up), `F = [P b, M]`; loads lift
    /// `L = −F₀/b` (up) and moment `M_ea = F₁` (nose-up); topics `/section/state`
    /// `{t, h, theta, h_dot, theta_dot}` and `/section/loads` `{t, lift, moment}`; the amplitude
    /// bound on `max(|h|/b, |θ|)`.
    pub fn io_maps(&self, units: UnitSystem) -> IoMaps {
        let b = self.semichord;
        let field = |pairs: &[(&str, usize)]| {
            TopicLayout::Fields(pairs.iter().map(|(n, i)| ((*n).to_string(), *i)).collect())
        };
        IoMaps::new(
            vec![
                Signal::new("h", units.length()),
                Signal::new("theta", "rad"),
            ],
            DMatrix::from_row_slice(2, 2, &[b, 0.0, 0.0, 1.0]),
            vec![
                Signal::new("plunge_force", units.force_per_span()),
                Signal::new("pitch_moment", units.moment_per_span()),
            ],
            DMatrix::from_row_slice(2, 2, &[b, 0.0, 0.0, 1.0]),
            vec![
                Signal::new("lift", units.force_per_span()),
                Signal::new("moment", units.moment_per_span()),
            ],
            DMatrix::from_row_slice(2, 2, &[-1.0 / b, 0.0, 0.0, 1.0]),
            vec![
                Topic {
                    topic: "/section/state".into(),
                    schema: "fluttersim.SectionState".into(),
                    layout: field(&[("h", 0), ("theta", 1), ("h_dot", 2), ("theta_dot", 3)]),
                },
                Topic {
                    topic: "/section/loads".into(),
                    schema: "fluttersim.SectionLoads".into(),
                    layout: field(&[("lift", 4), ("moment", 5)]),
                },
            ],
            vec![(0, 1.0 / b), (1, 1.0)],
        )
    }

    /// The aeroelastic system of this section with Theodorsen aerodynamics.
    pub fn system(
        &self,
        name: &str,
        kind: TheodorsenKind,
        density: f64,
        units: UnitSystem,
    ) -> Result<AeroelasticSystem, SystemError> {
        AeroelasticSystem::new(
            name,
            self.structure()?,
            Aero::Section(SectionAero::new(self.semichord, self.a, kind)),
            density,
            self.semichord,
            self.io_maps(units),
            units,
            Visual::Section {
                semichord: self.semichord,
                a: self.a,
            },
            "section",
        )
    }
}
