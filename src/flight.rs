//! Flight conditions: airspeeds as TAS, EAS, knots or Mach, converted to the true airspeed in
//! model units that the aeroelastic system uses. The aerodynamics are incompressible: a Mach
//! number only fixes the speed (through the ISA speed of sound at the altitude).
//!
//! EAS = TAS·√(ρ/ρ0) (ρ0 the ISA sea-level density); 1 kt = 1852/3600 m/s = 1.687 81 ft/s.

use serde::Serialize;

use crate::atmosphere::{isa, sea_level_density, FT};
use crate::units::UnitSystem;

/// m/s per knot (exact).
pub const M_S_PER_KNOT: f64 = 1852.0 / 3600.0;

/// How a speed is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SpeedKind {
    /// True airspeed in the model's speed unit.
    Tas,
    /// Equivalent airspeed in the model's speed unit.
    Eas,
    /// True airspeed in knots.
    Ktas,
    /// Equivalent airspeed in knots.
    Keas,
    /// Mach number (needs the altitude's speed of sound).
    Mach,
}

impl SpeedKind {
    pub fn name(self) -> &'static str {
        match self {
            SpeedKind::Tas => "TAS",
            SpeedKind::Eas => "EAS",
            SpeedKind::Ktas => "KTAS",
            SpeedKind::Keas => "KEAS",
            SpeedKind::Mach => "Mach",
        }
    }
}

/// Why a speed cannot be converted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FlightError {
    #[error(
        "speeds as {kind} need a dimensional model (SI or ft-slug-s units); this one is \
         nondimensional: give true airspeeds in its own unit"
    )]
    Nondimensional { kind: &'static str },
    #[error(
        "speeds as Mach need the speed of sound: give --altitude (0 to 20 km in the model's \
         length unit)"
    )]
    NoAltitude,
    #[error("altitude {value}: expected 0 to 20 km (in the model's length unit)")]
    Altitude { value: f64 },
}

/// The air a speed is flown in: density (model units) and, when known, the altitude (model
/// length unit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Air {
    pub units: UnitSystem,
    pub density: f64,
    pub altitude: Option<f64>,
}

impl Air {
    /// Model speed units per knot.
    fn per_knot(&self) -> Result<f64, FlightError> {
        match self.units {
            UnitSystem::Si => Ok(M_S_PER_KNOT),
            UnitSystem::FtSlugS => Ok(M_S_PER_KNOT / FT),
            UnitSystem::Nondimensional => Err(FlightError::Nondimensional { kind: "knots" }),
        }
    }

    /// √(ρ0/ρ): TAS per EAS.
    fn tas_per_eas(&self, kind: &'static str) -> Result<f64, FlightError> {
        let rho0 = sea_level_density(self.units).ok_or(FlightError::Nondimensional { kind })?;
        Ok((rho0 / self.density).sqrt())
    }

    /// The speed of sound at the altitude (model speed unit).
    pub fn speed_of_sound(&self) -> Result<f64, FlightError> {
        let h = self.altitude.ok_or(FlightError::NoAltitude)?;
        let (h_m, to_model) = match self.units {
            UnitSystem::Si => (h, 1.0),
            UnitSystem::FtSlugS => (h * FT, 1.0 / FT),
            UnitSystem::Nondimensional => return Err(FlightError::Nondimensional { kind: "Mach" }),
        };
        isa(h_m)
            .map(|a| a.speed_of_sound * to_model)
            .ok_or(FlightError::Altitude { value: h })
    }

    /// The true airspeed (model units) of `value` given as `kind`.
    pub fn to_tas(&self, kind: SpeedKind, value: f64) -> Result<f64, FlightError> {
        Ok(match kind {
            SpeedKind::Tas => value,
            SpeedKind::Eas => value * self.tas_per_eas("EAS")?,
            SpeedKind::Ktas => value * self.per_knot()?,
            SpeedKind::Keas => value * self.per_knot()? * self.tas_per_eas("KEAS")?,
            SpeedKind::Mach => value * self.speed_of_sound()?,
        })
    }

    /// A true airspeed (model units) in every form this air allows.
    pub fn forms(&self, tas: f64) -> SpeedForms {
        let eas = self.tas_per_eas("EAS").ok().map(|r| tas / r);
        let knot = self.per_knot().ok();
        SpeedForms {
            tas,
            eas,
            ktas: knot.map(|k| tas / k),
            keas: knot.zip(eas).map(|(k, e)| e / k),
            mach: self.speed_of_sound().ok().map(|a| tas / a),
        }
    }
}

/// One airspeed as TAS (model units), EAS (model units), KTAS, KEAS and Mach, where the model's
/// units and the altitude define them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpeedForms {
    pub tas: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eas: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ktas: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub keas: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mach: Option<f64>,
}

impl std::fmt::Display for SpeedForms {
    /// `EAS 120.1, 233.5 KTAS, 233.4 KEAS, Mach 0.353` (the forms that exist).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut parts = Vec::new();
        if let Some(v) = self.eas {
            parts.push(format!("EAS {v:.4}"));
        }
        if let Some(v) = self.ktas {
            parts.push(format!("{v:.2} KTAS"));
        }
        if let Some(v) = self.keas {
            parts.push(format!("{v:.2} KEAS"));
        }
        if let Some(v) = self.mach {
            parts.push(format!("Mach {v:.4}"));
        }
        f.write_str(&parts.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At sea level EAS is TAS; 100 kt is 51.4444 m/s and 168.781 ft/s; Mach 1 at sea level is
    /// 340.294 m/s (ISA); at 10 000 m (ρ = 0.41351 kg/m³) EAS = TAS·0.58101; a round trip
    /// through every form is the identity.
    #[test]
    fn conversions_match_the_definitions() {
        const RTOL: f64 = 1e-12;
        let sl = Air {
            units: UnitSystem::Si,
            density: 1.225,
            altitude: Some(0.0),
        };
        assert!((sl.to_tas(SpeedKind::Eas, 100.0).unwrap() - 100.0).abs() < 1e-12);
        assert!((sl.to_tas(SpeedKind::Ktas, 100.0).unwrap() - 51.444_444_444_444).abs() < 1e-9);
        assert!((sl.to_tas(SpeedKind::Mach, 1.0).unwrap() - 340.294).abs() < 1e-3);
        let ft = Air {
            units: UnitSystem::FtSlugS,
            density: 0.002_376_9,
            altitude: None,
        };
        assert!((ft.to_tas(SpeedKind::Ktas, 100.0).unwrap() - 168.781).abs() < 1e-3);
        assert_eq!(
            ft.to_tas(SpeedKind::Mach, 0.5),
            Err(FlightError::NoAltitude)
        );
        let high = isa(10_000.0).unwrap();
        let air = Air {
            units: UnitSystem::Si,
            density: high.density,
            altitude: Some(10_000.0),
        };
        let tas = air.to_tas(SpeedKind::Eas, 100.0).unwrap();
        assert!((100.0 / tas - (high.density / 1.225).sqrt()).abs() < RTOL);
        let forms = air.forms(tas);
        for (kind, v) in [
            (SpeedKind::Eas, forms.eas.unwrap()),
            (SpeedKind::Ktas, forms.ktas.unwrap()),
            (SpeedKind::Keas, forms.keas.unwrap()),
            (SpeedKind::Mach, forms.mach.unwrap()),
        ] {
            assert!(
                (air.to_tas(kind, v).unwrap() / tas - 1.0).abs() < RTOL,
                "{kind:?}"
            );
        }
        let nd = Air {
            units: UnitSystem::Nondimensional,
            density: 1.0,
            altitude: None,
        };
        assert!(matches!(
            nd.to_tas(SpeedKind::Keas, 1.0),
            Err(FlightError::Nondimensional { .. })
        ));
        assert_eq!(nd.forms(2.0).to_string(), "");
    }
}
