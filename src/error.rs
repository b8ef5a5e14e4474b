//! Typed errors, one enum per failure domain.
//!
//! Bad input is always an `Err` carrying the field, the value and what was expected; a
//! physical outcome (flutter, divergence, a diverging simulation) is a value, never an error.

use std::path::PathBuf;
use thiserror::Error;

/// Errors from reading and validating a model file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ModelError {
    /// The file could not be read (missing, a directory, no permission).
    #[error("{path}: cannot read the model file")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The JSON is malformed, has an unknown field, a missing required field or a wrong type.
    /// serde_json's message (in the source) names the field, line and column.
    #[error("{path}: invalid model file")]
    Parse {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    /// A field has a value outside its valid range.
    #[error("{path}: `{field}` = {value}: expected {expected}")]
    InvalidField {
        path: PathBuf,
        field: String,
        value: String,
        expected: String,
    },
    /// A field needed by the chosen form is absent.
    #[error("{path}: `{field}` is missing: expected {expected}")]
    MissingField {
        path: PathBuf,
        field: String,
        expected: String,
    },
    /// The section mixes the nondimensional and the dimensional form.
    #[error(
        "{path}: `section` mixes the nondimensional field `{nondimensional}` with the dimensional \
         field `{dimensional}`: use one form (see docs/model-files.md)"
    )]
    MixedForms {
        path: PathBuf,
        nondimensional: String,
        dimensional: String,
    },
    /// The mass matrix is not positive definite.
    #[error("{path}: the mass matrix is not positive definite: {detail}: expected {expected}")]
    MassNotPositiveDefinite {
        path: PathBuf,
        detail: String,
        expected: String,
    },
    /// An OUTPUT4 file the model refers to cannot be read or does not hold what the field
    /// asks for (`problem` names the OP4 file, record and column).
    #[error("{path}: `{field}`: {problem}")]
    Op4 {
        path: PathBuf,
        field: String,
        problem: String,
    },
    /// The Nastran bulk data deck of `nastran.bdf` cannot be read or lacks what the model
    /// needs (the source names the file, line, card and field).
    #[error("{path}: `nastran.bdf`")]
    Bdf {
        path: PathBuf,
        #[source]
        source: Box<BdfError>,
    },
    /// The model cannot be written as a `modal` model file without losing `lost`
    /// (`export --format model`).
    #[error("{path}: cannot export `{field}` as a modal model file without losing {lost}")]
    NotExportable {
        path: PathBuf,
        field: String,
        lost: String,
    },
    /// The parts of the file do not make a valid aeroelastic system (the source says which
    /// field and why).
    #[error("{path}")]
    System {
        path: PathBuf,
        #[source]
        source: SystemError,
    },
}

/// What can go wrong reading a deck.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BdfError {
    /// A file of the deck cannot be read.
    #[error("{}: cannot read the bulk data file{}", file.display(), included_from(.from))]
    Read {
        file: PathBuf,
        /// `(file, line)` of the INCLUDE that names it.
        from: Option<(PathBuf, usize)>,
        #[source]
        source: std::io::Error,
    },
    /// A field has a value the card does not accept.
    #[error("{}:{line}: {field} = {value:?}: expected {expected}", file.display())]
    Field {
        file: PathBuf,
        line: usize,
        /// The card and the field's name in Nastran's Quick Reference Guide (e.g.
        /// `AERO REFC`, `MKAERO1 M2`).
        field: String,
        value: String,
        expected: String,
    },
    /// A card or line that does not fit the format (a continuation with no card, an INCLUDE
    /// without a path, a free-field line with too many fields, ...).
    #[error("{}:{line}: {problem}", file.display())]
    Format {
        file: PathBuf,
        line: usize,
        problem: String,
    },
    /// A card the run needs is absent, or a card refers to one that is absent.
    #[error("{}: {problem}", file.display())]
    Missing { file: PathBuf, problem: String },
}

fn included_from(from: &Option<(PathBuf, usize)>) -> String {
    match from {
        Some((f, l)) => format!(" (INCLUDE at {}:{l})", f.display()),
        None => String::new(),
    }
}

/// Errors from building an aeroelastic system (structure, aerodynamics, I/O maps) out of its
/// parts: wrong shapes, values out of range, a mass matrix that is not positive definite.
/// `field` names the offending part as the builder calls it (e.g. `modal.stiffness`).
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum SystemError {
    /// A matrix or list has the wrong size.
    #[error("`{field}` is {found}: expected {expected}")]
    Shape {
        field: String,
        found: String,
        expected: String,
    },
    /// A value is out of range.
    #[error("`{field}` = {value}: expected {expected}")]
    InvalidValue {
        field: String,
        value: String,
        expected: String,
    },
    /// The mass matrix is not positive definite.
    #[error("the mass matrix is not positive definite: {detail}")]
    MassNotPositiveDefinite { detail: String },
    /// A linear algebra step failed while building (e.g. the wind-off modes).
    #[error(transparent)]
    Linalg(#[from] LinalgError),
}

/// Errors from the linear algebra kernels.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum LinalgError {
    /// A matrix that must be inverted is singular to working precision.
    #[error("the {what} matrix is singular (or nearly so) at {context}")]
    Singular { what: String, context: String },
    /// The Schur iteration did not converge.
    #[error("the eigenvalue solver did not converge for a {size}x{size} matrix at {context}")]
    EigenNotConverged { size: usize, context: String },
}

/// Errors from the frequency-domain stability analyses (determinant, p-k, state space).
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum StabilityError {
    /// An analysis setting is out of range.
    #[error("`{field}` = {value}: expected {expected}")]
    InvalidSetting {
        field: String,
        value: String,
        expected: String,
    },
    /// A linear algebra step failed.
    #[error(transparent)]
    Linalg(#[from] LinalgError),
    /// Two p-k modes kept converging to one root even with a much finer step.
    #[error(
        "p-k: two modes converge to the same root at speed {speed:?} even after halving the step \
         {step} eight times: use a finer --speeds step or --method statespace"
    )]
    PkBranchesMerged { speed: f64, step: f64 },
    /// The p-k frequency matching did not converge.
    #[error(
        "p-k frequency matching did not converge for mode `{mode}` at speed {speed:?} after \
         {iterations} iterations (last reduced frequency {reduced_frequency})"
    )]
    PkNotConverged {
        mode: String,
        speed: f64,
        iterations: usize,
        reduced_frequency: f64,
    },
    /// The first-order form's σ̄ = Re p·b/U iteration did not converge.
    #[error(
        "p-k (first-order form): sigma-bar = Re p b/U did not converge for mode `{mode}` at \
         speed {speed:?} after {iterations} iterations (last residual {residual:e}); the root \
         is too damped for a first-order continuation of Q(k)"
    )]
    PkFirstOrderNotConverged {
        mode: String,
        speed: f64,
        iterations: usize,
        residual: f64,
    },
    /// A flutter matrix had no null vector (non-finite entries).
    #[error(
        "no flutter mode shape at U = {speed:?}, omega = {frequency:?}: the flutter matrix has \
         non-finite entries"
    )]
    NoModeShape { speed: f64, frequency: f64 },
}

/// Errors from the rational-function fitter.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FitError {
    /// A fit setting is out of range.
    #[error("rfa.{field} = {value}: expected {expected}")]
    InvalidSetting {
        field: String,
        value: String,
        expected: String,
    },
    /// The samples are unusable.
    #[error("samples: {field} = {value}: expected {expected}")]
    InvalidSamples {
        field: String,
        value: String,
        expected: String,
    },
    /// Fewer real equations than unknown coefficients per element.
    #[error(
        "too few samples: {equations} real equations for {unknowns} coefficients per element; \
         expected at least as many equations (more k samples or fewer lags)"
    )]
    TooFewSamples { equations: usize, unknowns: usize },
    /// Clarabel rejected the problem data.
    #[error("the QP solver rejected the fit problem")]
    SolverSetup {
        #[source]
        source: clarabel::solver::SolverError,
    },
    /// The fitted coefficients are not finite (data whose magnitudes overflow the fit).
    #[error(
        "the fit of element ({row}, {col}) has non-finite coefficients: expected data of \
         magnitudes whose squares stay finite (use consistent units)"
    )]
    NonFinite { row: usize, col: usize },
    /// Clarabel did not solve the QP of one element (its status is kept).
    #[error(
        "the fit of element ({row}, {col}) did not solve: Clarabel status {status:?} after \
         {iterations} iterations (contradictory constraints, e.g. a bound below |Q(0)|?)"
    )]
    NotSolved {
        row: usize,
        col: usize,
        status: clarabel::solver::SolverStatus,
        iterations: u32,
    },
}

/// Errors from assembling the state-space model.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum StateSpaceError {
    #[error("airspeed U = {speed:?}: expected a finite speed > 0")]
    InvalidSpeed { speed: f64 },
    #[error(
        "hysteretic damping needs a frequency for its viscous equivalent gK/w; got w = \
         {frequency}: expected a finite frequency > 0 (rad/s)"
    )]
    InvalidHystereticFrequency { frequency: f64 },
    #[error("{what} is {found}: expected {expected}")]
    ShapeMismatch {
        what: String,
        found: String,
        expected: String,
    },
    #[error(transparent)]
    Linalg(#[from] LinalgError),
}

/// Errors from writing logs and output files.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum LogError {
    /// The output file cannot be created (missing directory, no permission, a directory).
    #[error("cannot create {path} (does the directory exist and is it writable?)")]
    Create {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Writing or finishing the file failed.
    #[error("cannot write {path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("MCAP error while writing {path}")]
    Mcap {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    /// A message would carry NaN or infinity (serde_json would write `null`).
    #[error("message on {topic} at t = {t_s} s has a non-finite number in `{field}`: refusing to write null")]
    NonFinite {
        topic: String,
        t_s: f64,
        field: String,
    },
    /// Message times must not decrease.
    #[error(
        "message on {topic} at t = {t_s} s is earlier than the previous message ({previous_s} s)"
    )]
    TimeOrder {
        topic: String,
        t_s: f64,
        previous_s: f64,
    },
    /// Drawing a plot failed.
    #[error("cannot draw the plot {path}: {message}")]
    Plot { path: PathBuf, message: String },
    /// `--plot-outputs` names a channel the model does not have.
    #[error(
        "--plot-outputs: no output or load `{name}` in this model: expected `physical`, \
         `modal` or one of {available}"
    )]
    UnknownPlotChannel { name: String, available: String },
    /// A channel's schema or message cannot be written as Foxglove reads it.
    #[error("channel {topic}: {problem}")]
    Schema { topic: String, problem: String },
    /// A Foxglove layout cannot be cut to a log.
    #[error("layout {file}: {problem}")]
    Layout { file: String, problem: String },
}

/// Errors from time integration.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SimError {
    /// A setting is out of range.
    #[error("`{field}` = {value}: expected {expected}")]
    InvalidSetting {
        field: String,
        value: String,
        expected: String,
    },
    /// A gust file has a bad row.
    #[error("{path}, line {line}: {content:?}: expected {expected}")]
    GustFile {
        path: String,
        line: usize,
        content: String,
        expected: String,
    },
    /// The Runge-Kutta integrator failed.
    #[error("the Dopri5 integrator failed at t = {t_s} s: {message}")]
    Integration { t_s: f64, message: String },
    /// The recorder failed (the log could not be written).
    #[error(transparent)]
    Log(#[from] LogError),
}
