//! Unit systems: a model declares one, and every label, header and summary takes its unit names
//! from it.
//!
//! fluttersim never converts units: a model's numbers are used as they are, and the unit system
//! only names them. Three systems are known:
//!
//! | system | length | mass | force | time | speed | frequency |
//! |---|---|---|---|---|---|---|
//! | `SI` (default) | m | kg | N | s | m/s | rad/s (and Hz) |
//! | `ft-slug-s` | ft | slug | lbf | s | ft/s | rad/s (and Hz) |
//! | `nondimensional` | b | m_ref | F_ref | 1/w_ref | b·w_ref | w_ref |
//!
//! A nondimensional model (Hodges–Pierce: b = 1, ω_θ = 1, ρ = 1) reads speeds as U/(b ω_ref) and
//! frequencies as ω/ω_ref; it has no Hz.

use serde::Serialize;

/// The unit system a model's numbers are in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum UnitSystem {
    /// Metre, kilogram, newton, second.
    #[default]
    Si,
    /// Foot, slug, pound-force, second (Nastran's classic examples).
    FtSlugS,
    /// Lengths in semichords, times in 1/ω_ref.
    Nondimensional,
}

impl UnitSystem {
    /// Every accepted model-file spelling, for messages.
    pub const NAMES: &'static str = "\"SI\", \"ft-slug-s\" or \"nondimensional\"";

    /// Parses the model file's `units` (case-insensitive; `imperial` for `ft-slug-s`).
    pub fn parse(text: &str) -> Option<Self> {
        match text.to_ascii_lowercase().as_str() {
            "si" => Some(Self::Si),
            "ft-slug-s" | "imperial" => Some(Self::FtSlugS),
            "nondimensional" => Some(Self::Nondimensional),
            _ => None,
        }
    }

    /// The model-file name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Si => "SI",
            Self::FtSlugS => "ft-slug-s",
            Self::Nondimensional => "nondimensional",
        }
    }

    pub fn length(&self) -> &'static str {
        match self {
            Self::Si => "m",
            Self::FtSlugS => "ft",
            Self::Nondimensional => "b",
        }
    }

    pub fn mass(&self) -> &'static str {
        match self {
            Self::Si => "kg",
            Self::FtSlugS => "slug",
            Self::Nondimensional => "m_ref",
        }
    }

    pub fn force(&self) -> &'static str {
        match self {
            Self::Si => "N",
            Self::FtSlugS => "lbf",
            Self::Nondimensional => "F_ref",
        }
    }

    pub fn time(&self) -> &'static str {
        match self {
            Self::Nondimensional => "1/w_ref",
            _ => "s",
        }
    }

    pub fn speed(&self) -> &'static str {
        match self {
            Self::Si => "m/s",
            Self::FtSlugS => "ft/s",
            Self::Nondimensional => "b w_ref",
        }
    }

    /// Circular frequency.
    pub fn frequency(&self) -> &'static str {
        match self {
            Self::Nondimensional => "w_ref",
            _ => "rad/s",
        }
    }

    /// Growth rates (Re λ).
    pub fn rate(&self) -> &'static str {
        match self {
            Self::Nondimensional => "w_ref",
            _ => "1/s",
        }
    }

    pub fn density(&self) -> &'static str {
        match self {
            Self::Si => "kg/m^3",
            Self::FtSlugS => "slug/ft^3",
            Self::Nondimensional => "rho_ref",
        }
    }

    /// Whether frequencies also make sense in Hz (not for a nondimensional model).
    pub fn has_hz(&self) -> bool {
        !matches!(self, Self::Nondimensional)
    }

    /// Force per unit span (`N/m`), for a typical section's loads.
    pub fn force_per_span(&self) -> String {
        format!("{}/{}", self.force(), self.length())
    }

    /// Moment (`N m`).
    pub fn moment(&self) -> String {
        format!("{} {}", self.force(), self.length())
    }

    /// Moment per unit span (`N m/m`).
    pub fn moment_per_span(&self) -> String {
        format!("{} {}/{}", self.force(), self.length(), self.length())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_parses_back() {
        for u in [
            UnitSystem::Si,
            UnitSystem::FtSlugS,
            UnitSystem::Nondimensional,
        ] {
            assert_eq!(UnitSystem::parse(u.name()), Some(u));
        }
        assert_eq!(UnitSystem::parse("imperial"), Some(UnitSystem::FtSlugS));
        assert_eq!(UnitSystem::parse("furlongs"), None);
        assert!(!UnitSystem::Nondimensional.has_hz() && UnitSystem::Si.has_hz());
        assert_eq!(UnitSystem::FtSlugS.moment_per_span(), "lbf ft/ft");
    }
}
