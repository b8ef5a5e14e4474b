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
//! - [`rfa::fit`] → [`rfa::RationalApprox`]: Roger's approximation of any sampled `H(ik)`,
//!   a least-squares QP solved with Clarabel, with exact-fit and bound constraints.
//! - [`statespace::StateSpace`]: the (n_l + 2)·n-state model at an airspeed (plus gust states).
//! - [`stability`]: eigenvalues versus airspeed with mode tracking
//!   ([`stability::sweep::statespace_sweep`]) and the frequency-domain references: the flutter
//!   determinant ([`stability::determinant`]), p-k ([`stability::pk`]), static divergence.
//! - [`sim::simulate`]: exact or Dopri5 integration streaming to a [`sim::Recorder`];
//!   [`log::McapRecorder`] writes MCAP for Foxglove; [`job::run`] is the `simulate` job.
//! - [`frf`]: exact-Theodorsen and RFA frequency responses; the impulse response by inverse FFT.
//!
//! The pipeline is aero → rfa → statespace → sim / stability → log; every layer below
//! [`Model`] works in n generalized coordinates.
//!
//! Conventions: h positive down, θ positive nose-up, lift positive up, `q = [h/b, θ]`,
//! `F = ½ρU² Q(k) q` with k = ωb/U on the semichord.
//!
//! ```
//! // The default wing flutters between 15 and 25 m/s (state space, 4 lags).
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/wind_tunnel_wing.json");
//! let model = fluttersim::Model::from_path(path).unwrap();
//! let fit = model.fit_rfa().unwrap();
//! let speeds: Vec<f64> = (1..=30).map(f64::from).collect();
//! let sweep = fluttersim::stability::sweep::statespace_sweep(&model, &fit.approx, &speeds, &mut |_, _| {}).unwrap();
//! assert!((15.0..25.0).contains(&sweep.flutter[0].speed));
//! ```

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
