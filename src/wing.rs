//! A straight, uniform cantilever wing by Rayleigh–Ritz: one way of building an
//! [`AeroelasticSystem`] (the Goland wing is the standard case).
//!
//! Coordinates `η = [q₁ … q_nb, p₁ … p_nt]` multiply the exact uncoupled modes of a
//! clamped-free beam: bending `h(y) = Σ φ_i(y) q_i` (deflection of the elastic axis, **positive
//! down**, like the section's h) with the cantilever eigenfunctions
//!
//! ```text
//! φ_i(y) = cosh β_i y − cos β_i y − σ_i (sinh β_i y − sin β_i y),
//! σ_i = (cosh β_i l + cos β_i l)/(sinh β_i l + sin β_i l),   cos β_i l cosh β_i l = −1
//! ```
//!
//! (β_i l = 1.8751, 4.6941, 7.8548, …, normalised to `∫ φ_i² dy = l`), and torsion
//! `θ(y) = Σ ψ_j(y) p_j` (**nose-up**) with `ψ_j = sin((2j − 1)πy/2l)`. With m the mass, S = m·d
//! the static moment (d the centre of mass aft of the elastic axis), I_α the inertia about the
//! elastic axis, all per unit span:
//!
//! ```text
//! M = [[m (φφ), S (φψ)], [S (ψφ), I_α (ψψ)]],   K = diag(EI (φ″φ″), GJ (ψ′ψ′)),
//! ```
//!
//! the inertial coupling through the centre-of-mass offset; every span integral by composite
//! Gauss–Legendre quadrature. The aerodynamics are strip theory ([`crate::aero::strip`]).
//!
//! Outputs: the modal amplitudes, the tip deflection (down) and twist (nose-up), and the root
//! bending moment `−EI h″(0)` (tip up) and torque `GJ θ′(0)` (nose-up) by the mode-displacement
//! method. Loads: the generalized aerodynamic forces and the wing's total lift, aerodynamic root
//! bending moment and torque. Inputs: a generalized force on each coordinate, a tip force (down)
//! and a tip torque (nose-up).
//!
//! The cantilever functions are evaluated in a form free of the cancellation of `cosh − σ sinh`
//! (which loses every digit by the seventh mode): `cosh x − σ sinh x = e^{−x} + (1 − σ) sinh x`
//! with `1 − σ = (sin L − cos L − e^{−L})/(sinh L + sin L)`.
//!
//! ## References
//! - M. Goland, *The flutter of a uniform cantilever wing*, J. Appl. Mech. 12 (1945) A197–A208;
//!   M. Goland, Y. L. Luke, *The flutter of a uniform wing with tip weights*, J. Appl. Mech. 15
//!   (1948) 13–20.
//! - R. D. Blevins, *Formulas for Natural Frequency and Mode Shape*, 1979, table 8-1.

use std::f64::consts::PI;

use nalgebra::{DMatrix, DVector};

use crate::aero::strip::{StripAero, StripFlap, LOAD_ROWS};
use crate::aero::theodorsen::{SectionAero, TheodorsenKind};
use crate::aero::Aero;
use crate::control::{Actuator, ActuatorDynamics, ActuatorLimits};
use crate::error::SystemError;
use crate::structure::Structure;
use crate::system::{AeroelasticSystem, IoMaps, Signal, Visual, WingFlapVisual, WingVisual};
use crate::units::UnitSystem;

/// Most assumed modes of each kind (quadrature and the root finder are set up for this many).
pub const MAX_MODES: usize = 64;
/// Spanwise stations of the 3D view.
pub const VIEW_STATIONS: usize = 21;

/// A trailing-edge flap over a span range of a [`UniformWing`] (per unit span, as the section's
/// [`crate::section::Flap`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WingFlap {
    /// The span range from the root, `0 <= y0 < y1 <= semi_span`.
    pub y0: f64,
    pub y1: f64,
    /// Hinge `c` semichords aft of mid-chord (Theodorsen's c), `a < c < 1`.
    pub hinge: f64,
    /// Static moment about the hinge per unit span S_β (positive for the flap's centre of mass
    /// aft of the hinge).
    pub static_moment: f64,
    /// Inertia about the hinge per unit span I_β.
    pub inertia: f64,
    /// Hinge stiffness per unit span k_β.
    pub k_beta: f64,
    /// Viscous damping ratio of the hinge.
    pub zeta_beta: f64,
    /// The actuator moving the hinge spring's anchor, if the flap is controlled.
    pub actuator: Option<ActuatorDynamics>,
    /// Its rate and position limits (time domain only).
    pub actuator_limits: ActuatorLimits,
}

impl WingFlap {
    /// The flap's actuator: command `flap_command`, position `flap_position`, driving
    /// `force:flap` with the total hinge stiffness `k_β (y1 − y0)`.
    pub fn actuator(&self) -> Option<Actuator> {
        self.actuator.map(|dynamics| Actuator {
            name: "flap".into(),
            drives: "force:flap".into(),
            gain: self.k_beta * (self.y1 - self.y0),
            dynamics,
            limits: self.actuator_limits,
        })
    }
}

/// A uniform cantilever wing (per unit span).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UniformWing {
    /// Semi-span l.
    pub semi_span: f64,
    /// Chord c (the semichord b = c/2 is the reference of k).
    pub chord: f64,
    /// Elastic axis aft of the leading edge, fraction of chord.
    pub elastic_axis: f64,
    /// Centre of mass aft of the leading edge, fraction of chord.
    pub center_of_gravity: f64,
    /// Mass per unit span m.
    pub mass_per_length: f64,
    /// Pitch inertia per unit span about the elastic axis I_α.
    pub inertia_per_length: f64,
    /// Bending stiffness EI.
    pub ei: f64,
    /// Torsional stiffness GJ.
    pub gj: f64,
    pub bending_modes: usize,
    pub torsion_modes: usize,
    /// Hysteretic damping g.
    pub g: f64,
}

/// `β_i l` of the first `n` clamped-free bending modes: roots of `cos L + 1/cosh L = 0` (the
/// characteristic equation divided by cosh L, well scaled), by Newton from `(2i − 1)π/2`.
///
/// ```
/// let b = fluttersim::wing::cantilever_roots(3);
/// assert!((b[0] - 1.875104).abs() < 1e-6 && (b[1] - 4.694091).abs() < 1e-6 && (b[2] - 7.854757).abs() < 1e-6);
/// ```
pub fn cantilever_roots(n: usize) -> Vec<f64> {
    (1..=n)
        .map(|i| {
            let mut x = (2 * i - 1) as f64 * PI / 2.0;
            if i == 1 {
                x = 1.875;
            }
            for _ in 0..50 {
                let f = x.cos() + 1.0 / x.cosh();
                let df = -x.sin() - x.tanh() / x.cosh();
                let dx = f / df;
                x -= dx;
                if dx.abs() < 1e-15 * x {
                    break;
                }
            }
            x
        })
        .collect()
}

/// `(φ, φ″/β²)` of the clamped-free eigenfunction of root `L = βl` at `x = βy` (stable form
/// of the module doc), before normalisation.
fn cantilever(big_l: f64, x: f64) -> (f64, f64, f64) {
    let one_minus_sigma = (big_l.sin() - big_l.cos() - (-big_l).exp())
        / (big_l.sinh() + big_l.sin()).max(f64::MIN_POSITIVE);
    // (1 − σ) sinh x without overflow: sinh x / (sinh L + sin L) ≈ e^{x−L}.
    let ratio = {
        let num = (x - big_l).exp() - (-x - big_l).exp();
        let den = 1.0 - (-2.0 * big_l).exp() + 2.0 * big_l.sin() * (-big_l).exp();
        0.5 * num / (0.5 * den)
    };
    let tail = (big_l.sin() - big_l.cos() - (-big_l).exp()) * ratio;
    let sigma = 1.0 - one_minus_sigma;
    let e = (-x).exp();
    // cosh x − σ sinh x = e^{−x} + (1 − σ) sinh x; φ = that − cos x + σ sin x.
    let phi = e + tail - x.cos() + sigma * x.sin();
    // φ″/β² = e^{−x} + (1 − σ) sinh x + cos x − σ sin x (cosh″ = cosh, sinh″ = sinh).
    let d2 = e + tail + x.cos() - sigma * x.sin();
    // φ′/β = −e^{−x} + (1 − σ) cosh x + sin x + σ cos x; (1 − σ) cosh x ≈ (1 − σ) sinh x for
    // large x (the difference (1 − σ) e^{−x} is negligible there).
    let cosh_tail = {
        let num = (x - big_l).exp() + (-x - big_l).exp();
        let den = 1.0 - (-2.0 * big_l).exp() + 2.0 * big_l.sin() * (-big_l).exp();
        (big_l.sin() - big_l.cos() - (-big_l).exp()) * num / den
    };
    let d1 = -e + cosh_tail + x.sin() + sigma * x.cos();
    (phi, d1, d2)
}

/// Gauss–Legendre nodes and weights on [−1, 1] (Newton on the Legendre recurrence).
fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n.div_ceil(2) {
        let mut z = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 1 { z } else { p1 };
            let pm = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (z * pn - pm) / (z * z - 1.0);
            let dz = pn / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        x[i] = -z;
        x[n - 1 - i] = z;
        w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
        w[n - 1 - i] = w[i];
    }
    (x, w)
}

/// Mode shapes sampled at quadrature points of [0, l].
struct Shapes {
    y: Vec<f64>,
    w: Vec<f64>,
    /// φ_i, φ_i″ (nb × points).
    phi: DMatrix<f64>,
    phi2: DMatrix<f64>,
    /// ψ_j, ψ_j′ (nt × points).
    psi: DMatrix<f64>,
    psi1: DMatrix<f64>,
    beta: Vec<f64>,
    /// Normalisation of φ_i (∫ φ² = l).
    scale: Vec<f64>,
}

impl UniformWing {
    /// Semichord b = c/2.
    pub fn semichord(&self) -> f64 {
        0.5 * self.chord
    }

    /// Elastic axis aft of mid-chord in semichords: a = 2·(x_ea − ½).
    pub fn a(&self) -> f64 {
        2.0 * (self.elastic_axis - 0.5)
    }

    /// Centre of mass aft of the elastic axis (length).
    pub fn cg_offset(&self) -> f64 {
        (self.center_of_gravity - self.elastic_axis) * self.chord
    }

    fn validate(&self) -> Result<(), SystemError> {
        let bad = |field: &str, value: f64, expected: &str| SystemError::InvalidValue {
            field: format!("wing.{field}"),
            value: format!("{value:?}"),
            expected: expected.into(),
        };
        for (f, v) in [
            ("semi_span", self.semi_span),
            ("chord", self.chord),
            ("mass_per_length", self.mass_per_length),
            ("inertia_per_length", self.inertia_per_length),
            ("ei", self.ei),
            ("gj", self.gj),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(f, v, "a finite number > 0"));
            }
        }
        for (f, v) in [
            ("elastic_axis", self.elastic_axis),
            ("center_of_gravity", self.center_of_gravity),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(bad(
                    f,
                    v,
                    "a fraction of the chord from the leading edge, 0 to 1",
                ));
            }
        }
        if !(self.g.is_finite() && self.g >= 0.0) {
            return Err(bad("g", self.g, "a finite hysteretic damping >= 0"));
        }
        for (f, n) in [
            ("bending_modes", self.bending_modes),
            ("torsion_modes", self.torsion_modes),
        ] {
            if !(1..=MAX_MODES).contains(&n) {
                return Err(SystemError::InvalidValue {
                    field: format!("wing.{f}"),
                    value: n.to_string(),
                    expected: format!("between 1 and {MAX_MODES} modes"),
                });
            }
        }
        let s = self.mass_per_length * self.cg_offset();
        if self.mass_per_length * self.inertia_per_length <= s * s {
            return Err(SystemError::MassNotPositiveDefinite {
                detail: format!(
                    "wing.mass_per_length * wing.inertia_per_length = {} <= (m d)^2 = {} (d the \
                     centre of mass behind the elastic axis): expected an inertia about the elastic \
                     axis larger than m d^2",
                    self.mass_per_length * self.inertia_per_length,
                    s * s
                ),
            });
        }
        Ok(())
    }

    fn shapes(&self) -> Shapes {
        let (nb, nt) = (self.bending_modes, self.torsion_modes);
        let l = self.semi_span;
        // Panels: at least 4 per half wave of the highest mode, 8 Gauss points each.
        let panels = 4 * nb.max(nt) + 8;
        let (gx, gw) = gauss_legendre(8);
        let h = l / panels as f64;
        let mut y = Vec::with_capacity(panels * 8);
        let mut w = Vec::with_capacity(panels * 8);
        for p in 0..panels {
            for (x, wt) in gx.iter().zip(&gw) {
                y.push(h * (p as f64 + 0.5 * (x + 1.0)));
                w.push(0.5 * h * wt);
            }
        }
        let beta: Vec<f64> = cantilever_roots(nb).iter().map(|r| r / l).collect();
        let np = y.len();
        let mut phi = DMatrix::zeros(nb, np);
        let mut phi2 = DMatrix::zeros(nb, np);
        let mut scale = vec![1.0; nb];
        for i in 0..nb {
            let big_l = beta[i] * l;
            for (k, &yk) in y.iter().enumerate() {
                let (f, _, d2) = cantilever(big_l, beta[i] * yk);
                phi[(i, k)] = f;
                phi2[(i, k)] = d2 * beta[i] * beta[i];
            }
            let norm: f64 = (0..np).map(|k| w[k] * phi[(i, k)].powi(2)).sum();
            scale[i] = (l / norm).sqrt();
            for k in 0..np {
                phi[(i, k)] *= scale[i];
                phi2[(i, k)] *= scale[i];
            }
        }
        let mut psi = DMatrix::zeros(nt, np);
        let mut psi1 = DMatrix::zeros(nt, np);
        for j in 0..nt {
            let a = (2 * j + 1) as f64 * PI / (2.0 * l);
            for (k, &yk) in y.iter().enumerate() {
                psi[(j, k)] = (a * yk).sin();
                psi1[(j, k)] = a * (a * yk).cos();
            }
        }
        Shapes {
            y,
            w,
            phi,
            phi2,
            psi,
            psi1,
            beta,
            scale,
        }
    }

    /// φ_i at y (normalised) and φ_i″(y), φ_i'(y).
    fn phi_at(&self, s: &Shapes, i: usize, y: f64) -> (f64, f64, f64) {
        let big_l = s.beta[i] * self.semi_span;
        let (f, d1, d2) = cantilever(big_l, s.beta[i] * y);
        (
            f * s.scale[i],
            d1 * s.beta[i] * s.scale[i],
            d2 * s.beta[i] * s.beta[i] * s.scale[i],
        )
    }

    fn psi_at(&self, j: usize, y: f64) -> (f64, f64) {
        let a = (2 * j + 1) as f64 * PI / (2.0 * self.semi_span);
        ((a * y).sin(), a * (a * y).cos())
    }

    /// The names of the coordinates: `bending1 …`, `torsion1 …`.
    pub fn names(&self) -> Vec<String> {
        (1..=self.bending_modes)
            .map(|i| format!("bending{i}"))
            .chain((1..=self.torsion_modes).map(|j| format!("torsion{j}")))
            .collect()
    }

    /// The aeroelastic system: Rayleigh–Ritz structure, strip aerodynamics with `kind`, the I/O
    /// maps of the module doc, and the 3D view.
    #[allow(non_snake_case)]
    pub fn system(
        &self,
        name: &str,
        kind: TheodorsenKind,
        density: f64,
        units: UnitSystem,
        zeta: Option<&[f64]>,
    ) -> Result<AeroelasticSystem, SystemError> {
        self.validate()?;
        let (nb, nt) = (self.bending_modes, self.torsion_modes);
        let n = nb + nt;
        let s = self.shapes();
        let np = s.y.len();
        let integral = |f: &dyn Fn(usize) -> f64| (0..np).map(|k| s.w[k] * f(k)).sum::<f64>();
        let phi_phi = DMatrix::from_fn(nb, nb, |i, k| integral(&|p| s.phi[(i, p)] * s.phi[(k, p)]));
        let phi_psi = DMatrix::from_fn(nb, nt, |i, j| integral(&|p| s.phi[(i, p)] * s.psi[(j, p)]));
        let psi_psi = DMatrix::from_fn(nt, nt, |j, l| integral(&|p| s.psi[(j, p)] * s.psi[(l, p)]));
        let phi2_phi2 = DMatrix::from_fn(nb, nb, |i, k| {
            integral(&|p| s.phi2[(i, p)] * s.phi2[(k, p)])
        });
        let psi1_psi1 = DMatrix::from_fn(nt, nt, |j, l| {
            integral(&|p| s.psi1[(j, p)] * s.psi1[(l, p)])
        });
        let (m, ia) = (self.mass_per_length, self.inertia_per_length);
        let sm = m * self.cg_offset();
        let mut M = DMatrix::zeros(n, n);
        M.view_mut((0, 0), (nb, nb)).copy_from(&(&phi_phi * m));
        M.view_mut((0, nb), (nb, nt)).copy_from(&(&phi_psi * sm));
        M.view_mut((nb, 0), (nt, nb))
            .copy_from(&(phi_psi.transpose() * sm));
        M.view_mut((nb, nb), (nt, nt)).copy_from(&(&psi_psi * ia));
        let mut K = DMatrix::zeros(n, n);
        K.view_mut((0, 0), (nb, nb))
            .copy_from(&(&phi2_phi2 * self.ei));
        K.view_mut((nb, nb), (nt, nt))
            .copy_from(&(&psi1_psi1 * self.gj));
        // Quadrature round-off makes M and K symmetric to ~1e-15; symmetrize exactly.
        let M = (&M + M.transpose()) * 0.5;
        let K = (&K + K.transpose()) * 0.5;
        let mut structure =
            Structure::new(M, DMatrix::zeros(n, n), K, self.g, self.names(), "wing")?;
        if let Some(z) = zeta {
            structure = structure.with_modal_damping(z, "wing.zeta")?;
        }
        let aero = self.strip_aero(&s, kind, phi_phi, phi_psi, psi_psi);
        let b = self.semichord();
        let io = self.io_maps(&s, units, &self.names());
        AeroelasticSystem::new(
            name,
            structure,
            Aero::Strip(aero),
            density,
            b,
            io,
            units,
            Visual::Wing(self.visual(&s, n, None)),
        )
    }

    /// The wing with a trailing-edge flap ([`WingFlap`]): coordinates `[q, p, β]`, the flap
    /// rotating rigidly over its span range. As for the section's flap, the wing's mass and
    /// inertia are the whole wing's, flap included, so that a locked flap is the plain wing:
    ///
    /// ```text
    /// M_qβ = S_β (φ)_f,  M_pβ = (I_β + b(c − a)S_β) (ψ)_f,  M_ββ = I_β l_f,  K_ββ = k_β l_f,
    /// C_ββ = 2 ζ_β √(K_ββ M_ββ)
    /// ```
    ///
    /// (per unit span S_β, I_β about the hinge and k_β; `(φ)_f`, `(ψ)_f` the mode shapes'
    /// integrals over the flap, `l_f` its span). The aerodynamics are [`Self::flap_aero`]'s; the
    /// flap adds the output `flap` (β, trailing edge down), the input `force:flap` (an applied
    /// hinge moment) and the load `F_flap` (the aerodynamic hinge moment); the 3D view draws the
    /// flap rotating about its hinge.
    #[allow(non_snake_case)]
    pub fn system_with_flap(
        &self,
        name: &str,
        kind: TheodorsenKind,
        density: f64,
        units: UnitSystem,
        zeta: Option<&[f64]>,
        flap: &WingFlap,
    ) -> Result<AeroelasticSystem, SystemError> {
        let plain = self.system(name, kind, density, units, zeta)?;
        let aero = self.flap_aero(kind, flap.y0, flap.y1, flap.hinge)?;
        check_flap(flap)?;
        let f = aero.flap().expect("flap_aero gives a flap");
        let structure = self.structure_with_flap(plain.structure(), f, flap)?;
        let names = structure.names().to_vec();
        let n = self.bending_modes + self.torsion_modes;
        let s = self.shapes();
        let io = self.io_maps(&s, units, &names);
        AeroelasticSystem::new(
            name,
            structure,
            Aero::Strip(aero),
            density,
            self.semichord(),
            io,
            units,
            Visual::Wing(self.visual(&s, n + 1, Some(flap))),
        )
    }

    /// The plain wing's structure with the flap's rotation β appended as the last coordinate:
    /// its inertia and coupling with the modes over the flap's span `f`, its hinge spring and
    /// damper.
    #[allow(non_snake_case)]
    fn structure_with_flap(
        &self,
        st: &Structure,
        f: &StripFlap,
        flap: &WingFlap,
    ) -> Result<Structure, SystemError> {
        let (nb, nt) = (self.bending_modes, self.torsion_modes);
        let n = nb + nt;
        let grow = |m: &DMatrix<f64>| {
            let mut g = DMatrix::zeros(n + 1, n + 1);
            g.view_mut((0, 0), (n, n)).copy_from(m);
            g
        };
        let (mut M, mut C, mut K) = (grow(st.mass()), grow(st.damping()), grow(st.stiffness()));
        let b = self.semichord();
        let coupling = flap.inertia + b * (flap.hinge - self.a()) * flap.static_moment;
        for i in 0..nb {
            M[(i, n)] = flap.static_moment * f.int_phi[i];
            M[(n, i)] = M[(i, n)];
        }
        for j in 0..nt {
            M[(nb + j, n)] = coupling * f.int_psi[j];
            M[(n, nb + j)] = M[(nb + j, n)];
        }
        M[(n, n)] = flap.inertia * f.length;
        K[(n, n)] = flap.k_beta * f.length;
        C[(n, n)] = 2.0 * flap.zeta_beta * (K[(n, n)] * M[(n, n)]).sqrt();
        if let Some((_, schur)) = crate::structure::first_indefinite_appended(&M, 1) {
            return Err(SystemError::InvalidValue {
                field: "wing.flap.static_moment".into(),
                value: format!(
                    "{:?} with wing.flap.inertia = {:?}",
                    flap.static_moment, flap.inertia
                ),
                expected: format!(
                    "a flap whose inertia about the hinge exceeds its inertial coupling with \
                     the modes, M_bb - m_bT M^-1 m_b > 0, so that the mass matrix is positive \
                     definite (here {schur:.6e})"
                ),
            });
        }
        let mut names = self.names();
        names.push("flap".into());
        Structure::new(M, C, K, self.g, names, "wing")
    }

    /// The strip aerodynamics from the overlap integrals.
    fn strip_aero(
        &self,
        s: &Shapes,
        kind: TheodorsenKind,
        phi_phi: DMatrix<f64>,
        phi_psi: DMatrix<f64>,
        psi_psi: DMatrix<f64>,
    ) -> StripAero {
        let (nb, nt) = (self.bending_modes, self.torsion_modes);
        let np = s.y.len();
        let integral = |f: &dyn Fn(usize) -> f64| (0..np).map(|k| s.w[k] * f(k)).sum::<f64>();
        let vec_of = |f: &dyn Fn(usize, usize) -> f64, rows: usize| {
            DVector::from_fn(rows, |r, _| integral(&|p| f(r, p)))
        };
        let int_phi = vec_of(&|i, p| s.phi[(i, p)], nb);
        let int_psi = vec_of(&|j, p| s.psi[(j, p)], nt);
        let int_y_phi = vec_of(&|i, p| s.y[p] * s.phi[(i, p)], nb);
        let int_y_psi = vec_of(&|j, p| s.y[p] * s.psi[(j, p)], nt);
        let section = SectionAero::new(self.semichord(), self.a(), kind);
        StripAero::new(
            section,
            phi_phi,
            phi_psi,
            psi_psi,
            int_phi,
            int_psi,
            int_y_phi,
            int_y_psi,
            self.semi_span,
        )
    }

    /// The bending shapes `φ_i(y)` (normalised, `∫ φ_i² = l`) and torsion shapes `ψ_j(y)` at
    /// one spanwise station.
    pub fn mode_shapes_at(&self, y: f64) -> (Vec<f64>, Vec<f64>) {
        let s = self.shapes();
        (
            (0..self.bending_modes)
                .map(|i| self.phi_at(&s, i, y).0)
                .collect(),
            (0..self.torsion_modes)
                .map(|j| self.psi_at(j, y).0)
                .collect(),
        )
    }

    /// The strip aerodynamics of the wing with a trailing-edge flap hinged `hinge` semichords
    /// aft of mid-chord over `y0 ≤ y ≤ y1` ([`crate::aero::strip`]): the coordinates `[q, p,
    /// β]`. The flap integrals are Gauss–Legendre over the flap's own span (8 points on each of
    /// as many panels as the wing's quadrature has over the whole span).
    ///
    /// Only the aerodynamics: the flap's structure (inertia, hinge spring, actuator) and the
    /// system around it are not built yet.
    pub fn flap_aero(
        &self,
        kind: TheodorsenKind,
        y0: f64,
        y1: f64,
        hinge: f64,
    ) -> Result<StripAero, SystemError> {
        self.validate()?;
        let l = self.semi_span;
        if !(y0.is_finite() && y0 >= 0.0 && y0 < l) {
            return Err(SystemError::InvalidValue {
                field: "wing.flap.y0".into(),
                value: format!("{y0:?}"),
                expected: format!("a spanwise station from the root, 0 <= y0 < {l}"),
            });
        }
        if !(y1.is_finite() && y1 > y0 && y1 <= l) {
            return Err(SystemError::InvalidValue {
                field: "wing.flap.y1".into(),
                value: format!("{y1:?}"),
                expected: format!("a spanwise station with y0 = {y0} < y1 <= {l}"),
            });
        }
        let a = self.a();
        if !(hinge.is_finite() && hinge > a && hinge < 1.0) {
            return Err(SystemError::InvalidValue {
                field: "wing.flap.hinge".into(),
                value: format!("{hinge:?}"),
                expected: format!(
                    "a hinge aft of the elastic axis and ahead of the trailing edge: {a} < c < 1 \
                     semichords aft of mid-chord"
                ),
            });
        }
        let s = self.shapes();
        let (nb, nt) = (self.bending_modes, self.torsion_modes);
        let np = s.y.len();
        let integral = |f: &dyn Fn(usize) -> f64| (0..np).map(|k| s.w[k] * f(k)).sum::<f64>();
        let phi_phi = DMatrix::from_fn(nb, nb, |i, k| integral(&|p| s.phi[(i, p)] * s.phi[(k, p)]));
        let phi_psi = DMatrix::from_fn(nb, nt, |i, j| integral(&|p| s.phi[(i, p)] * s.psi[(j, p)]));
        let psi_psi = DMatrix::from_fn(nt, nt, |j, m| integral(&|p| s.psi[(j, p)] * s.psi[(m, p)]));
        let plain = self.strip_aero(&s, kind, phi_phi, phi_psi, psi_psi);
        let panels = np / 8;
        let (gx, gw) = gauss_legendre(8);
        let h = (y1 - y0) / panels as f64;
        let (mut int_phi, mut int_psi) = (DVector::zeros(nb), DVector::zeros(nt));
        for p in 0..panels {
            for (x, wt) in gx.iter().zip(&gw) {
                let y = y0 + h * (p as f64 + 0.5 * (x + 1.0));
                let w = 0.5 * h * wt;
                for i in 0..nb {
                    int_phi[i] += w * self.phi_at(&s, i, y).0;
                }
                for j in 0..nt {
                    int_psi[j] += w * self.psi_at(j, y).0;
                }
            }
        }
        Ok(plain.with_flap(StripFlap {
            section: SectionAero::new(self.semichord(), a, kind).with_flap(hinge),
            int_phi,
            int_psi,
            length: y1 - y0,
            int_y: 0.5 * (y1 * y1 - y0 * y0),
        }))
    }

    /// The I/O maps over the coordinates `names` (the modes, then a flap's β if any).
    #[allow(non_snake_case)]
    fn io_maps(&self, s: &Shapes, units: UnitSystem, names: &[String]) -> IoMaps {
        let n = names.len();
        let (O, outputs) = self.outputs(s, units, names);
        let (B, inputs) = self.inputs(s, units, names);
        // Loads: generalized forces, then the wing's lift, root bending and torque.
        let rows = n + LOAD_ROWS.len();
        let mut loads: Vec<Signal> = names
            .iter()
            .map(|m| Signal::new(format!("F_{m}"), ""))
            .collect();
        loads.push(Signal::new("lift", units.force()));
        loads.push(Signal::new("aero_root_bending", units.moment()));
        loads.push(Signal::new("aero_torque", units.moment()));
        IoMaps::new(
            outputs,
            O,
            inputs,
            B,
            loads,
            DMatrix::identity(rows, rows),
            vec![(n, 1.0 / self.semichord()), (n + 1, 1.0)],
        )
    }

    /// Outputs `O` (n + 4 × n) and their signals: the coordinates, tip deflection and twist,
    /// root bending moment and torque.
    #[allow(non_snake_case)]
    fn outputs(
        &self,
        s: &Shapes,
        units: UnitSystem,
        names: &[String],
    ) -> (DMatrix<f64>, Vec<Signal>) {
        let (nb, nt) = (self.bending_modes, self.torsion_modes);
        let n = names.len();
        let mut O = DMatrix::zeros(n + 4, n);
        O.view_mut((0, 0), (n, n)).fill_with_identity();
        O.view_mut((n, 0), (2, n)).copy_from(&self.tip_shapes(s, n));
        for i in 0..nb {
            let (_, _, root2) = self.phi_at(s, i, 0.0);
            O[(n + 2, i)] = -self.ei * root2;
        }
        for j in 0..nt {
            let (_, root1) = self.psi_at(j, 0.0);
            O[(n + 3, nb + j)] = self.gj * root1;
        }
        let mut outputs: Vec<Signal> = names.iter().map(|m| Signal::new(m.clone(), "")).collect();
        outputs.push(Signal::new("tip_deflection", units.length()));
        outputs.push(Signal::new("tip_twist", "rad"));
        outputs.push(Signal::new("root_bending_moment", units.moment()));
        outputs.push(Signal::new("root_torque", units.moment()));
        (O, outputs)
    }

    /// The tip deflection (row 0) and tip twist (row 1) of each of the `n` coordinates' shapes
    /// (zero for a coordinate that is neither a bending nor a torsion mode, as a flap's).
    fn tip_shapes(&self, s: &Shapes, n: usize) -> DMatrix<f64> {
        let (nb, nt) = (self.bending_modes, self.torsion_modes);
        let l = self.semi_span;
        let mut tip = DMatrix::zeros(2, n);
        for i in 0..nb {
            tip[(0, i)] = self.phi_at(s, i, l).0;
        }
        for j in 0..nt {
            tip[(1, nb + j)] = self.psi_at(j, l).0;
        }
        tip
    }

    /// Inputs `B_f` (n × n + 2) and their signals: a generalized force on each coordinate, a
    /// tip force (down) and tip torque.
    #[allow(non_snake_case)]
    fn inputs(
        &self,
        s: &Shapes,
        units: UnitSystem,
        names: &[String],
    ) -> (DMatrix<f64>, Vec<Signal>) {
        let n = names.len();
        let mut B = DMatrix::zeros(n, n + 2);
        B.view_mut((0, 0), (n, n)).fill_with_identity();
        // A tip force does work on each mode through the mode's tip deflection (reciprocity):
        // the tip columns are the tip outputs' rows, transposed.
        B.view_mut((0, n), (n, 2))
            .copy_from(&self.tip_shapes(s, n).transpose());
        let mut inputs: Vec<Signal> = names
            .iter()
            .map(|m| Signal::new(format!("force:{m}"), units.force()))
            .collect();
        inputs.push(Signal::new("tip_force", units.force()));
        inputs.push(Signal::new("tip_torque", units.moment()));
        (B, inputs)
    }

    /// The 3D view over `n` coordinates: stations evenly along the span, and with a flap (the
    /// last coordinate, whose deflection and twist columns are zero) the stations at its ends.
    fn visual(&self, s: &Shapes, n: usize, flap: Option<&WingFlap>) -> WingVisual {
        let nb = self.bending_modes;
        let mut stations: Vec<f64> = (0..VIEW_STATIONS)
            .map(|i| self.semi_span * i as f64 / (VIEW_STATIONS - 1) as f64)
            .collect();
        let flap = flap.map(|f| {
            stations.extend([f.y0, f.y1]);
            stations.sort_by(f64::total_cmp);
            // A flap end within round-off of an even station is that station.
            let close = 1e-9 * self.semi_span;
            stations.dedup_by(|b, a| (*b - *a).abs() <= close);
            WingFlapVisual {
                y0: f.y0,
                y1: f.y1,
                hinge: (1.0 + f.hinge) * self.semichord(),
                coordinate: n - 1,
            }
        });
        let deflection = DMatrix::from_fn(stations.len(), n, |r, c| {
            if c < nb {
                self.phi_at(s, c, stations[r]).0
            } else {
                0.0
            }
        });
        let twist = DMatrix::from_fn(stations.len(), n, |r, c| {
            if c >= nb && c < nb + self.torsion_modes {
                self.psi_at(c - nb, stations[r]).0
            } else {
                0.0
            }
        });
        WingVisual {
            stations,
            chord: self.chord,
            elastic_axis: self.elastic_axis * self.chord,
            deflection,
            twist,
            flap,
        }
    }
}

/// The flap's own numbers: inertia and hinge stiffness > 0, a finite static moment, a damping
/// ratio ≥ 0.
fn check_flap(flap: &WingFlap) -> Result<(), SystemError> {
    let bad = |field: &str, value: f64, expected: &str| SystemError::InvalidValue {
        field: format!("wing.flap.{field}"),
        value: format!("{value:?}"),
        expected: expected.into(),
    };
    for (field, v) in [("inertia", flap.inertia), ("k_beta", flap.k_beta)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(field, v, "a finite number > 0 (per unit span)"));
        }
    }
    if !flap.static_moment.is_finite() {
        return Err(bad("static_moment", flap.static_moment, "a finite number"));
    }
    if !(flap.zeta_beta.is_finite() && flap.zeta_beta >= 0.0) {
        return Err(bad(
            "zeta_beta",
            flap.zeta_beta,
            "a finite damping ratio >= 0",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        let (x, w) = gauss_legendre(8);
        for p in 0..16 {
            let exact = if p % 2 == 0 {
                2.0 / (p + 1) as f64
            } else {
                0.0
            };
            let q: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(p)).sum();
            assert!((q - exact).abs() < 1e-14, "x^{p}: {q} vs {exact}");
        }
    }

    /// The stable cantilever functions satisfy the boundary conditions (φ(0) = φ′(0) = 0,
    /// φ″(l) = 0) for every mode up to the 40th (the naive form has lost all digits by the 7th),
    /// and the modes are orthogonal.
    #[test]
    fn cantilever_modes_are_clamped_free_and_orthogonal() {
        let w = UniformWing {
            semi_span: 2.0,
            chord: 1.0,
            elastic_axis: 0.4,
            center_of_gravity: 0.4,
            mass_per_length: 1.0,
            inertia_per_length: 1.0,
            ei: 1.0,
            gj: 1.0,
            bending_modes: 40,
            torsion_modes: 1,
            g: 0.0,
        };
        let s = w.shapes();
        for i in 0..40 {
            let (p0, d0, _) = w.phi_at(&s, i, 0.0);
            let (_, _, dd_tip) = w.phi_at(&s, i, 2.0);
            let beta = s.beta[i];
            assert!(
                p0.abs() < 1e-12 && (d0 / beta).abs() < 1e-12,
                "mode {}: {p0} {d0}",
                i + 1
            );
            assert!(
                (dd_tip / (beta * beta)).abs() < 1e-9,
                "mode {}: {dd_tip}",
                i + 1
            );
        }
        let np = s.y.len();
        for i in 0..40 {
            for k in 0..i {
                let o: f64 = (0..np)
                    .map(|p| s.w[p] * s.phi[(i, p)] * s.phi[(k, p)])
                    .sum();
                assert!(o.abs() < 1e-10, "({i}, {k}): {o}");
            }
        }
    }
}
