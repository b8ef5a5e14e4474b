//! The ICAO/ISO International Standard Atmosphere up to 20 km: temperature, pressure, density
//! and speed of sound at a geopotential altitude, and equivalent airspeed.
//!
//! Troposphere (0–11 km): `T = T0 − L h`, `p = p0 (T/T0)^(g0/(L R))`; lower stratosphere
//! (11–20 km): `T = 216.65 K`, `p = p11 exp(−g0 (h − 11 km)/(R T))`; `ρ = p/(R T)`,
//! `a = √(γ R T)`, with T0 = 288.15 K, p0 = 101 325 Pa, L = 6.5 K/km, g0 = 9.806 65 m/s²,
//! R = 287.052 87 J/(kg K), γ = 1.4.
//!
//! ## References
//! - ISO 2533:1975, *Standard Atmosphere*; ICAO Doc 7488/3, *Manual of the ICAO Standard
//!   Atmosphere*, 3rd ed., 1993.

use crate::units::UnitSystem;

const T0: f64 = 288.15;
const P0: f64 = 101_325.0;
const LAPSE: f64 = 0.0065;
const G0: f64 = 9.806_65;
const R: f64 = 287.052_87;
const GAMMA: f64 = 1.4;
const H_TROPOPAUSE: f64 = 11_000.0;
/// The highest altitude covered (m).
pub const H_MAX_M: f64 = 20_000.0;
/// Sea-level density (kg/m³).
pub const RHO0: f64 = 1.225;
/// kg/m³ in slug/ft³.
const SLUG_FT3_PER_KG_M3: f64 = 0.001_940_320_3;
/// Metres per foot (exact).
pub(crate) const FT: f64 = 0.3048;

/// The atmosphere at one altitude (SI).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Atmosphere {
    pub altitude_m: f64,
    pub temperature_k: f64,
    pub pressure_pa: f64,
    pub density: f64,
    pub speed_of_sound: f64,
}

/// The ISA at `altitude_m` (geopotential, 0 to 20 000 m); None outside.
///
/// ```
/// let a = fluttersim::atmosphere::isa(0.0).unwrap();
/// assert!((a.density - 1.225).abs() < 1e-4 && (a.speed_of_sound - 340.294).abs() < 1e-3);
/// assert!(fluttersim::atmosphere::isa(25_000.0).is_none());
/// ```
pub fn isa(altitude_m: f64) -> Option<Atmosphere> {
    if !(0.0..=H_MAX_M).contains(&altitude_m) {
        return None;
    }
    let (t, p) = if altitude_m <= H_TROPOPAUSE {
        let t = T0 - LAPSE * altitude_m;
        (t, P0 * (t / T0).powf(G0 / (LAPSE * R)))
    } else {
        let t11 = T0 - LAPSE * H_TROPOPAUSE;
        let p11 = P0 * (t11 / T0).powf(G0 / (LAPSE * R));
        (
            t11,
            p11 * (-G0 * (altitude_m - H_TROPOPAUSE) / (R * t11)).exp(),
        )
    };
    Some(Atmosphere {
        altitude_m,
        temperature_k: t,
        pressure_pa: p,
        density: p / (R * t),
        speed_of_sound: (GAMMA * R * t).sqrt(),
    })
}

/// The ISA density at `altitude` given in the length unit of `units` (m or ft), in the
/// density unit of `units` (kg/m³ or slug/ft³); None outside 0–20 km or for a nondimensional
/// model (no physical altitude).
pub fn isa_density(units: UnitSystem, altitude: f64) -> Option<f64> {
    match units {
        UnitSystem::Si => isa(altitude).map(|a| a.density),
        UnitSystem::FtSlugS => isa(altitude * FT).map(|a| a.density * SLUG_FT3_PER_KG_M3),
        UnitSystem::Nondimensional => None,
    }
}

/// Sea-level density in the unit of `units` (None for a nondimensional model).
pub fn sea_level_density(units: UnitSystem) -> Option<f64> {
    match units {
        UnitSystem::Si => Some(RHO0),
        UnitSystem::FtSlugS => Some(RHO0 * SLUG_FT3_PER_KG_M3),
        UnitSystem::Nondimensional => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the ISA table (ICAO Doc 7488/3; ISO 2533) at 0, 5, 11 and 20 km: pressure within
    /// 3e-6 (2.4e-6 measured at 20 km: the table's rounding and its R*/M constants), density
    /// within 2e-5 of the table's digits, speed of sound within 1 mm/s.
    #[test]
    fn matches_the_standard_table() {
        // (h m, T K, p Pa, ρ kg/m³, a m/s)
        for (h, t, p, rho, a) in [
            (0.0, 288.15, 101_325.0, 1.225_0, 340.294),
            (5_000.0, 255.65, 54_019.9, 0.736_116, 320.529),
            (11_000.0, 216.65, 22_632.06, 0.363_918, 295.070),
            (20_000.0, 216.65, 5_474.89, 0.088_034_6, 295.070),
        ] {
            let s = isa(h).unwrap();
            assert!(
                (s.temperature_k - t).abs() < 1e-9,
                "{h}: T {}",
                s.temperature_k
            );
            assert!(
                (s.pressure_pa / p - 1.0).abs() < 3e-6,
                "{h}: p {}",
                s.pressure_pa
            );
            assert!(
                (s.density / rho - 1.0).abs() < 2e-5,
                "{h}: rho {}",
                s.density
            );
            assert!(
                (s.speed_of_sound - a).abs() < 1e-3,
                "{h}: a {}",
                s.speed_of_sound
            );
        }
        assert!(isa(-1.0).is_none() && isa(20_001.0).is_none() && isa(f64::NAN).is_none());
        let ft = isa_density(UnitSystem::FtSlugS, 0.0).unwrap();
        assert!((ft - 0.002_376_9).abs() < 1e-7, "{ft}");
        assert!(isa_density(UnitSystem::Nondimensional, 0.0).is_none());
    }
}
