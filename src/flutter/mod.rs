//! What the `flutter` command computes, as plain outcomes: one analysis level above
//! [`crate::stability`] and [`crate::control`], below the binary that parses the options and
//! formats the reports.
//!
//! Each method of a constant-density sweep gives a [`outcome::MethodOutcome`] (state space,
//! p-k, determinant: [`outcome`]); the K method at a card's reduced frequencies
//! ([`kmethod`]); matched points, at altitudes ([`matched`]) or as Nastran's PKNL
//! (density, Mach, velocity) triplets ([`pknl`]); a card's (density, Mach) combinations
//! ([`combinations`]); the closed loop of a controller ([`closed_loop`]); the CS-25.629 margin
//! against the dive speed ([`margin`]); and the warnings of a run of several analyses said once
//! each ([`gather_warnings`]).
//!
//! Nothing here knows the model file, prints or writes files: the functions take an
//! [`AeroelasticSystem`](crate::AeroelasticSystem), a fitted [`crate::case::LinearModel`] and
//! settings, and return structs; a failure is a [`FlutterError`] in the library's words (an
//! altitude, a Mach number, a speed grid), which the binary words with its options.

pub mod closed_loop;
pub mod combinations;
pub mod kmethod;
pub mod margin;
pub mod matched;
pub mod outcome;
pub mod pknl;
mod warnings;

pub use warnings::gather_warnings;

use crate::case::CaseError;
use crate::control::ControlError;
use crate::error::{LinalgError, StabilityError, StateSpaceError, SystemError};
use crate::flight::FlightError;

/// An error of the `flutter` command's analyses. The variants that wrap a lower layer's error
/// are transparent; [`FlutterError::During`] says which step failed, its source why.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FlutterError {
    /// A step of an analysis failed (`during`: "p-k sweep", "flutter eigenvectors", …).
    #[error("{during}")]
    During {
        during: String,
        #[source]
        source: Box<FlutterError>,
    },
    /// A setting out of its range.
    #[error("{field} = {value}: expected {expected}")]
    InvalidSetting {
        field: String,
        value: String,
        expected: String,
    },
    /// An altitude of matched points outside the standard atmosphere's table.
    #[error(
        "altitude {altitude}: expected 0 to 20 km in the model's length unit ({unit}) \
         (the standard atmosphere's table)"
    )]
    Altitude { altitude: f64, unit: String },
    /// The Mach number of matched points gives no true airspeed at an altitude.
    #[error("the matched points' Mach number: {error}")]
    Mach { error: FlightError },
    /// Bisecting the matched flutter altitude met an altitude whose sweep says nothing: the
    /// speed grid ends below M·a(h) and no flutter point is found on it.
    #[error(
        "refining the matched flutter point: at h = {altitude} the sweep neither flutters below \
         M·a(h) nor reaches it (the speed grid ends too low)"
    )]
    MatchedBracket { altitude: f64 },
    /// The matched flutter altitude's sweep repeated without its flutter point.
    #[error("the matched flutter point at h = {altitude} lost its flutter on a repeated sweep")]
    MatchedFlutterLost { altitude: f64 },
    #[error(transparent)]
    Stability(#[from] StabilityError),
    #[error(transparent)]
    Case(#[from] CaseError),
    #[error(transparent)]
    Control(#[from] ControlError),
    #[error(transparent)]
    StateSpace(#[from] StateSpaceError),
    #[error(transparent)]
    Linalg(#[from] LinalgError),
    #[error(transparent)]
    System(#[from] SystemError),
    /// The caller's system at a Mach number (its QHH records) could not be made.
    #[error(transparent)]
    SystemAtMach(Box<dyn std::error::Error + Send + Sync>),
}

/// `result.during("p-k sweep")`: the error, if any, as a [`FlutterError::During`].
pub(crate) trait During<T> {
    fn during(self, what: impl Into<String>) -> Result<T, FlutterError>;
}

impl<T, E: Into<FlutterError>> During<T> for Result<T, E> {
    fn during(self, what: impl Into<String>) -> Result<T, FlutterError> {
        self.map_err(|e| FlutterError::During {
            during: what.into(),
            source: Box::new(e.into()),
        })
    }
}

/// Two values of a card's list closer than this (relative) are one: the tolerance the model
/// file's Mach numbers are matched with (a list written 0.8 and 0.80000000001 is one value).
pub const SAME_VALUE_RTOL: f64 = 1e-9;

/// Whether two values of a card's list are one (to [`SAME_VALUE_RTOL`], absolute below 1).
pub fn same_value(a: f64, b: f64) -> bool {
    (a - b).abs() <= SAME_VALUE_RTOL * a.abs().max(b.abs()).max(1.0)
}

/// The values of a list, each once (by [`same_value`]), in the order listed.
pub fn distinct(values: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for &v in values {
        if !out.iter().any(|&x| same_value(x, v)) {
            out.push(v);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A repeated value once, the first spelling kept; the boundary of "one value" at
    /// SAME_VALUE_RTOL (absolute below 1, relative above).
    #[test]
    fn distinct_keeps_the_first_of_each_value() {
        assert_eq!(distinct(&[0.8, 0.5, 0.8 + 1e-12, 0.5]), vec![0.8, 0.5]);
        assert!(distinct(&[]).is_empty());
        assert!(same_value(0.0, 0.9e-9) && !same_value(0.0, 1.1e-9));
        assert!(same_value(1000.0, 1000.0 + 0.9e-6) && !same_value(1000.0, 1000.0 + 1.1e-6));
        assert!(!same_value(f64::NAN, f64::NAN));
    }

    /// A step's error reads as anyhow's context did: the step, then the cause.
    #[test]
    fn during_chains_the_step_and_its_cause() {
        let e: Result<(), StabilityError> = Err(StabilityError::InvalidSetting {
            field: "k_min".into(),
            value: "0".into(),
            expected: "a finite reduced frequency > 0".into(),
        });
        let e = e.during("flutter determinant").unwrap_err();
        assert_eq!(e.to_string(), "flutter determinant");
        let cause = std::error::Error::source(&e).unwrap().to_string();
        assert_eq!(
            cause,
            "`k_min` = 0: expected a finite reduced frequency > 0"
        );
    }
}
