//! # fluttersim
//!
//! Aeroelastic flutter analysis of pitch-plunge sections (and, by design, n-coordinate modal
//! models) in the frequency and time domains.
//!
//! ## Brief overview
//! - [`Model`]: a validated model file (structure, aerodynamics, air density).
//! - [`Structure`]: `M q̈ + C q̇ + K q = F` in generalized coordinates.
//! - [`aero::Aero`]: generalized aerodynamic forces `F = ½ρU² Q(k) q`, k = ωb/U;
//!   [`aero::theodorsen`] for the typical section.
//! - [`stability`]: the frequency-domain references: flutter determinant
//!   ([`stability::determinant`]), p-k ([`stability::pk`]), static divergence.
//!
//! Conventions: h positive down, θ positive nose-up, lift positive up, `q = [h/b, θ]`.

#![deny(clippy::float_cmp)]

pub mod aero;
pub mod cli;
pub mod error;
pub mod frf;
pub mod job;
pub mod linalg;
pub mod log;
pub mod model;
pub mod plot;
pub mod rfa;
pub mod sim;
pub mod stability;
pub mod statespace;
pub mod structure;

pub use error::{
    FitError, LinalgError, LogError, ModelError, SimError, StabilityError, StateSpaceError,
};
pub use model::{Model, SpeedRange};
pub use structure::{Structure, TypicalSection};

/// The default model, relative to the repository root.
pub const DEFAULT_MODEL: &str = "models/wind_tunnel_wing.json";
