//! # fluttersim
//!
//! Aeroelastic flutter analysis in the frequency and time domains, for typical sections and
//! n-coordinate modal models.
//!
//! ## Brief overview
//! - [`Model`]: a validated model file (`section` or `modal` form), which builds an
//!   [`AeroelasticSystem`]: structure ([`Structure`]: `M q̈ + C q̇ + K q = F`), aerodynamics
//!   ([`aero::Aero`]: `F = ½ρU² Q(k) q`, k = ωb/U; Theodorsen's section or a table), air density,
//!   reference semichord and named I/O maps. Every analysis takes the system.
//! - [`rfa`] → [`rfa::Realization`]: Roger's approximation of any sampled `H(ik)`, a
//!   least-squares QP solved with Clarabel, with exact-fit and bound constraints.
//! - [`statespace::StateSpace`]: the (n_l + 2)·n-state model at an airspeed (plus gust states).
//! - [`stability`]: eigenvalues versus airspeed with mode tracking
//!   ([`stability::sweep::statespace_sweep`]) and the frequency-domain references: the flutter
//!   determinant ([`stability::determinant`]), p-k ([`stability::pk`]), static divergence.
//! - [`sim::simulate`]: exact or Dopri5 integration streaming to a [`sim::Recorder`];
//!   [`log::McapRecorder`] writes MCAP for Foxglove; [`job::run`] is the `simulate` job.
//! - [`frf`]: exact and RFA frequency responses; the impulse response by inverse FFT.
//!
//! The pipeline is model file → system → rfa → statespace → sim / stability → log; nothing
//! below [`AeroelasticSystem`] knows what the coordinates mean (the section's builder,
//! [`section`], is the only place that knows h and θ).
//!
//! Section conventions: h positive down, θ positive nose-up, lift positive up, `q = [h/b, θ]`,
//! `F = ½ρU² Q(k) q` with k = ωb/U on the semichord.
//!
//! ```
//! // The default wing flutters between 15 and 25 m/s (state space, 4 lags).
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/wind_tunnel_wing.json");
//! let model = fluttersim::Model::from_path(path).unwrap();
//! let fit = model.fit_rfa().unwrap();
//! let speeds: Vec<f64> = (1..=30).map(f64::from).collect();
//! let sweep = fluttersim::stability::sweep::statespace_sweep(model.system(), &fit.realization, &speeds, &mut |_, _| {}).unwrap();
//! assert!((15.0..25.0).contains(&sweep.flutter[0].speed));
//! ```

#![deny(clippy::float_cmp)]

pub mod aero;
pub mod atmosphere;
pub mod case;
pub mod cli;
pub mod control;
pub mod error;
pub mod files;
pub mod flight;
pub mod flutter;
pub mod frf;
pub mod ident;
pub mod io;
pub mod job;
pub mod linalg;
pub mod log;
pub mod nonlinear;
pub mod parallel;
pub mod plot;
pub mod rfa;
pub mod roots;
pub mod scene;
pub mod section;
pub mod sim;
pub mod stability;
pub mod statespace;
pub mod structure;
pub mod system;
pub mod tuned;
pub mod turbulence;
pub mod units;
pub mod wing;

pub use case::spec::RfaSpec;
pub use error::{
    FitError, LinalgError, LogError, ModelError, SimError, StabilityError, StateSpaceError,
    SystemError,
};
pub use io::model_file::{Model, ModelForm, SpeedRange};
pub use section::{Flap, TypicalSection};
pub use structure::Structure;
pub use system::AeroelasticSystem;
pub use units::UnitSystem;

/// The default model, relative to the repository root.
pub const DEFAULT_MODEL: &str = "models/wind_tunnel_wing.json";
