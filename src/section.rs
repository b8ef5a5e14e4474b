//! The typical section, pitch-plunge or with a trailing-edge flap: one way of building an
//! [`AeroelasticSystem`].
//!
//! Coordinates `q = [h/b, θ]` (h positive down, θ positive nose-up, both at the elastic axis),
//! and with a flap `q = [h/b, θ, β]` (β the flap's rotation about its hinge, trailing edge down),
//! so that the work-conjugate generalized forces are `[−L·b, M_ea, M_β]` and every entry of `M`,
//! `C`, `K` has the unit of a moment per unit span. This module is the only place that knows it:
//! the I/O maps it builds turn `q` into `h`, `θ`, `β` and the generalized forces into lift,
//! moment and hinge moment.

use nalgebra::DMatrix;

use crate::aero::theodorsen::{SectionAero, TheodorsenKind};
use crate::aero::Aero;
use crate::control::{Actuator, ActuatorDynamics, ActuatorLimits};
use crate::error::SystemError;
use crate::structure::Structure;
use crate::system::{AeroelasticSystem, IoMaps, Signal, Visual};
use crate::units::UnitSystem;

/// The section's plunge coordinate `h/b` (its generalized force the plunge force `P b`).
pub const PLUNGE: usize = 0;
/// The section's pitch coordinate `θ` (its generalized force the pitch moment).
pub const PITCH: usize = 1;
/// With a flap, the flap's rotation `β` (its generalized force the hinge moment).
pub const FLAP: usize = 2;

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
    /// A trailing-edge flap, or None for the pitch-plunge section.
    pub flap: Option<Flap>,
}

/// A trailing-edge flap of a typical section (per unit span), as Theodorsen (NACA Report 496)
/// defines it. The section's mass, static moment and inertia are the whole section's, flap
/// included, so that a locked flap is the pitch-plunge section with the same numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flap {
    /// Hinge aft of mid-chord (semichords), Theodorsen's c, `a < c < 1`.
    pub hinge: f64,
    /// Flap static moment about the hinge S_β = m·b·x_β (kg·m/m), positive for the flap's
    /// centre of mass aft of the hinge.
    pub static_moment: f64,
    /// Flap inertia about the hinge I_β (kg·m²/m).
    pub inertia: f64,
    /// Hinge stiffness k_β (N·m/rad per m).
    pub k_beta: f64,
    /// Viscous damping ratio of the uncoupled hinge spring.
    pub zeta_beta: f64,
    /// The actuator that moves the hinge spring's anchor, if the flap is controlled.
    pub actuator: Option<ActuatorDynamics>,
    /// The actuator's rate and position limits (time domain only).
    pub actuator_limits: ActuatorLimits,
}

impl Flap {
    /// Uncoupled flap frequency ω_β = √(k_β/I_β) (rad/s).
    pub fn omega_beta(&self) -> f64 {
        (self.k_beta / self.inertia).sqrt()
    }

    /// The flap's actuator, if it has one: command `flap_command`, position `flap_position`,
    /// driving `hinge_moment` with `k_β` (the hinge spring's anchor moves with the actuator, so
    /// the hinge moment is `k_β (β_a − β)`).
    pub fn actuator(&self) -> Option<Actuator> {
        self.actuator.map(|dynamics| Actuator {
            name: "flap".into(),
            drives: "hinge_moment".into(),
            gain: self.k_beta,
            dynamics,
            limits: self.actuator_limits,
        })
    }
}

impl TypicalSection {
    /// The coordinate named `name` (`plunge`: h, positive down, in length units; `pitch`: θ,
    /// rad; `flap`: β, rad) as a row over the section's coordinates `q = [h/b, θ, β]`, with
    /// its spring (k_h, k_θ, k_β); `None` for another name or `flap` without a flap.
    pub fn coordinate(&self, name: &str) -> Option<(Vec<f64>, f64)> {
        let n = if self.flap.is_some() { 3 } else { 2 };
        let unit = |i: usize, v: f64| {
            let mut r = vec![0.0; n];
            r[i] = v;
            r
        };
        match name {
            "plunge" => Some((unit(PLUNGE, self.semichord), self.k_h)),
            "pitch" => Some((unit(PITCH, 1.0), self.k_theta)),
            "flap" => self.flap.as_ref().map(|f| (unit(FLAP, 1.0), f.k_beta)),
            _ => None,
        }
    }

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
    ///
    /// With a flap (the flap's displacement is `h + (x − ab)θ + (x − cb)β`):
    ///
    /// ```text
    /// M = [[m b², S b, S_β b], [S b, I, I_β + b(c − a)S_β], [S_β b, I_β + b(c − a)S_β, I_β]],
    /// K = diag(k_h b², k_θ, k_β),  C = diag(…, 2 ζ_β √(k_β I_β))
    /// ```
    #[allow(non_snake_case)]
    pub fn structure(&self) -> Result<Structure, SystemError> {
        if let Some(flap) = &self.flap {
            return self.flap_structure(flap);
        }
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

    #[allow(non_snake_case)]
    fn flap_structure(&self, f: &Flap) -> Result<Structure, SystemError> {
        let b = self.semichord;
        let coupling = f.inertia + b * (f.hinge - self.a) * f.static_moment;
        let M = DMatrix::from_row_slice(
            3,
            3,
            &[
                self.mass * b * b,
                self.static_moment * b,
                f.static_moment * b,
                self.static_moment * b,
                self.inertia,
                coupling,
                f.static_moment * b,
                coupling,
                f.inertia,
            ],
        );
        let K = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
            self.k_h * b * b,
            self.k_theta,
            f.k_beta,
        ]));
        let C = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
            2.0 * self.zeta_h * (self.k_h * self.mass).sqrt() * b * b,
            2.0 * self.zeta_theta * (self.k_theta * self.inertia).sqrt(),
            2.0 * f.zeta_beta * (f.k_beta * f.inertia).sqrt(),
        ]));
        if let Some((_, schur)) = crate::structure::first_indefinite_appended(&M, 1) {
            return Err(SystemError::InvalidValue {
                field: "section.flap.static_moment".into(),
                value: format!(
                    "{:?} with section.flap.inertia = {:?} (x_beta and r2_beta in the \
                     nondimensional form)",
                    f.static_moment, f.inertia
                ),
                expected: format!(
                    "a flap whose inertia about the hinge exceeds its inertial coupling with \
                     plunge and pitch, I_beta - m_betaT M^-1 m_beta > 0, so that the mass matrix \
                     is positive definite (here {schur:.6e})"
                ),
            });
        }
        Structure::new(
            M,
            C,
            K,
            self.g,
            vec!["plunge".into(), "pitch".into(), "flap".into()],
            "section",
        )
    }

    /// The apparent-mass A2 of the section: as k → ∞, Q → 2πb²k²[[1, −a], [−a, ⅛ + a²]] and
    /// s² = −k², so A2 = −2πb²[[1, −a], [−a, ⅛ + a²]].
    /// With a flap, the k² terms of [`crate::aero::flap::flap_q_hat`] (s² = −k²).
    pub fn apparent_mass_a2(&self) -> DMatrix<f64> {
        let (b, a) = (self.semichord, self.a);
        if let Some(f) = &self.flap {
            // Q̂(k) at large k is dominated by its k² terms: −Q̂/k² → A2/(2πb²) as the
            // circulatory terms (O(k)) vanish relative to them. Read them off exactly: the
            // k² coefficients do not involve C(k).
            let t = crate::aero::flap::t_functions(f.hinge, a);
            let pi = std::f64::consts::PI;
            let c = f.hinge;
            let k2 = [
                [1.0, -a, -t[1] / pi],
                [-a, 0.125 + a * a, -(t[7] + (c - a) * t[1]) / pi],
                [-t[1] / pi, 2.0 * t[13] / pi, -t[3] / (pi * pi)],
            ];
            return DMatrix::from_fn(3, 3, |i, j| -2.0 * pi * b * b * k2[i][j]);
        }
        DMatrix::from_row_slice(2, 2, &[1.0, -a, -a, 0.125 + a * a])
            * (-2.0 * std::f64::consts::PI * b * b)
    }

    /// The section's I/O maps: outputs `h = b q₀` (down) and `θ = q₁` (nose-up); inputs a
    /// plunge force P (down) and a pitch moment M (nose-up), `F = [P b, M]`; loads lift
    /// `L = −F₀/b` (up) and moment `M_ea = F₁` (nose-up); the amplitude bound on
    /// `max(|h|/b, |θ|)`.
    ///
    /// With a flap: a third output `beta` (trailing edge down), input `hinge_moment` (an applied
    /// moment about the hinge) and load `hinge_moment` (the aerodynamic one).
    pub fn io_maps(&self, units: UnitSystem) -> IoMaps {
        if self.flap.is_some() {
            return self.flap_io_maps(units);
        }
        let b = self.semichord;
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
            vec![(PLUNGE, 1.0 / b), (PITCH, 1.0)],
        )
    }

    fn flap_io_maps(&self, units: UnitSystem) -> IoMaps {
        let b = self.semichord;
        let diag = |d: [f64; 3]| DMatrix::from_diagonal(&nalgebra::DVector::from_vec(d.to_vec()));
        IoMaps::new(
            vec![
                Signal::new("h", units.length()),
                Signal::new("theta", "rad"),
                Signal::new("beta", "rad"),
            ],
            diag([b, 1.0, 1.0]),
            vec![
                Signal::new("plunge_force", units.force_per_span()),
                Signal::new("pitch_moment", units.moment_per_span()),
                Signal::new("hinge_moment", units.moment_per_span()),
            ],
            diag([b, 1.0, 1.0]),
            vec![
                Signal::new("lift", units.force_per_span()),
                Signal::new("moment", units.moment_per_span()),
                Signal::new("hinge_moment", units.moment_per_span()),
            ],
            diag([-1.0 / b, 1.0, 1.0]),
            vec![(PLUNGE, 1.0 / b), (PITCH, 1.0), (FLAP, 1.0)],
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
            Aero::Section(match &self.flap {
                Some(f) => SectionAero::new(self.semichord, self.a, kind).with_flap(f.hinge),
                None => SectionAero::new(self.semichord, self.a, kind),
            }),
            density,
            self.semichord,
            self.io_maps(units),
            units,
            Visual::Section {
                semichord: self.semichord,
                a: self.a,
                hinge: self.flap.as_ref().map(|f| f.hinge),
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::system::SignalKind;

    fn section(flap: Option<Flap>) -> TypicalSection {
        TypicalSection {
            semichord: 0.5,
            a: -0.4,
            mass: 10.0,
            static_moment: 1.0,
            inertia: 0.5,
            k_h: 1e4,
            k_theta: 1e3,
            zeta_h: 0.0,
            zeta_theta: 0.0,
            g: 0.0,
            flap,
        }
    }

    /// The typed route (the force on a coordinate, read from `B_f`) finds the inputs the
    /// section names: the plunge force on [`PLUNGE`], the pitch moment on [`PITCH`], the hinge
    /// moment on [`FLAP`].
    #[test]
    fn the_force_on_each_coordinate_is_the_named_input() {
        let flap = Flap {
            hinge: 0.6,
            static_moment: 0.01,
            inertia: 0.001,
            k_beta: 50.0,
            zeta_beta: 0.0,
            actuator: None,
            actuator_limits: ActuatorLimits::default(),
        };
        for (s, expected) in [
            (section(None), &["plunge_force", "pitch_moment"][..]),
            (
                section(Some(flap)),
                &["plunge_force", "pitch_moment", "hinge_moment"][..],
            ),
        ] {
            let io = s.io_maps(UnitSystem::Si);
            for (coordinate, name) in [PLUNGE, PITCH, FLAP].iter().zip(expected) {
                let id = io.force_input(*coordinate).unwrap();
                assert_eq!(io.input_signal(id).unwrap().name, *name);
            }
            assert_eq!(io.inputs().len(), expected.len());
            assert!(io.force_input(expected.len()).is_err());
            assert!(io
                .outputs()
                .iter()
                .all(|o| o.kind == SignalKind::Displacement));
        }
    }

    /// In coordinates that mix plunge and pitch no input acts on one coordinate alone: the
    /// kinds are read again from the transformed `B_f`.
    #[test]
    fn mixed_coordinates_have_no_single_coordinate_force() {
        let system = section(None)
            .system("s", TheodorsenKind::Exact, 1.225, UnitSystem::Si)
            .unwrap();
        let phi = DMatrix::from_row_slice(2, 2, &[1.0, 0.5, -0.3, 1.0]);
        let mixed = system
            .transformed(&phi, vec!["eta1".into(), "eta2".into()])
            .unwrap();
        assert!(mixed.io().force_input(PLUNGE).is_err());
        assert!(mixed
            .io()
            .inputs()
            .iter()
            .all(|s| s.kind == SignalKind::Combined));
        assert!(mixed.io().input("plunge_force").is_ok());
    }
}
