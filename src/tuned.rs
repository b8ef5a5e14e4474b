//! Tuned discrete gusts (CS-25.341(a)): the family of 1-cos gusts of every gradient length H,
//! the peak of every output for each, the envelope and the critical H.
//!
//! The gust is `w = (U_ds/2)(1 − cos(π U t/H))` for `0 ≤ Ut ≤ 2H`, with the design gust velocity
//!
//! ```text
//! U_ds = U_ref · F_g · (H / 107 m)^(1/6)        (EAS; × √(ρ0/ρ) for the true gust velocity)
//! ```
//!
//! for H from 9 m to 107 m. `U_ref` is given or taken from the altitude by the regulation's
//! table ([`u_ref_cs25`]: 17.07 m/s EAS at sea level, linearly to 13.41 m/s at 4572 m and to
//! 6.36 m/s at 18 288 m); `F_g` (the flight profile alleviation factor of CS-25.341(a)(6)) is
//! given, 1 by default (conservative: the rule's F_g is at most 1).
//!
//! Each gust is integrated exactly (the exact integrator propagates the cosine with its
//! generator, module [`crate::sim`]) for the gust and [`SETTLE_PERIODS`] periods of the slowest
//! structural mode after it; the peak of each output is the largest |y| (the model is linear,
//! so a down gust gives the same peaks with the sign changed), refined by a parabola through
//! the samples around it. The critical H of each output is the largest peak on the grid of H,
//! refined by golden-section search between the grid's neighbours to [`H_RTOL`].
//!
//! The loads are incremental (about the 1 g flight the linear model starts from); dimensional
//! models only: lengths in m (SI) or ft (`ft-slug-s`; 9 m = 29.53 ft), the EAS of `U_ref` in
//! the model's speed unit.
//!
//! ## References
//! - EASA CS-25 Amendment 27, 25.341(a) "Discrete gust design criteria".
//! - J. R. Wright, J. E. Cooper, *Introduction to Aircraft Aeroelasticity and Loads*, 2nd ed.,
//!   Wiley, 2015, §16.3–16.4 (the tuned gust search on a flexible aircraft).

use std::collections::BTreeMap;

use nalgebra::DVector;
use serde::Serialize;

use crate::error::{LinalgError, LogError, SimError};
use crate::sim::{
    simulate, Excitation, Gust, Integrator, PeakTracker, Recorder, Sample, SimSettings,
};
use crate::statespace::StateSpace;
use crate::system::rows_without_rates;
use crate::units::UnitSystem;

/// CS-25's gradient lengths (m).
pub const H_MIN_M: f64 = 9.0;
pub const H_MAX_M: f64 = 107.0;
/// The reference gradient of the (H/107)^(1/6) law (m).
pub const H_REF_M: f64 = 107.0;
/// Gradient lengths on the default grid (every 2.45 m from 9 to 107 m).
pub const DEFAULT_GRADIENTS: usize = 41;
/// Periods of the slowest structural mode integrated after the gust has passed: the largest
/// response of a damped structure comes within the first one after the gust.
pub const SETTLE_PERIODS: f64 = 3.0;
/// Samples per period of the fastest structural mode, and per gust, at least.
pub const SAMPLES_PER_PERIOD: f64 = 100.0;
pub const SAMPLES_PER_GUST: f64 = 400.0;
/// Relative width of the bracket at which the golden-section search for the critical H stops.
pub const H_RTOL: f64 = 1e-4;
/// Sea-level density (kg/m³), for EAS → TAS.
const RHO0_SI: f64 = 1.225;
const FT_PER_M: f64 = 1.0 / 0.3048;
const RHO0_SLUG_FT3: f64 = 0.002_376_9;

/// `U_ref` (m/s EAS) at altitude `h` (m) by CS-25.341(a)(5)(i); None outside 0…18 288 m.
///
/// ```
/// use fluttersim::tuned::u_ref_cs25;
/// assert_eq!(u_ref_cs25(0.0), Some(17.07));
/// assert!((u_ref_cs25(4572.0).unwrap() - 13.41).abs() < 1e-12);
/// assert!((u_ref_cs25(18288.0).unwrap() - 6.36).abs() < 1e-12);
/// assert_eq!(u_ref_cs25(-1.0), None);
/// ```
pub fn u_ref_cs25(altitude_m: f64) -> Option<f64> {
    let table = [(0.0, 17.07), (4572.0, 13.41), (18288.0, 6.36)];
    if !(0.0..=18288.0).contains(&altitude_m) {
        return None;
    }
    let i = if altitude_m <= table[1].0 { 0 } else { 1 };
    let ((h0, u0), (h1, u1)) = (table[i], table[i + 1]);
    Some(u0 + (u1 - u0) * (altitude_m - h0) / (h1 - h0))
}

/// How the family is defined, in the model's units.
#[derive(Debug, Clone, PartialEq)]
pub struct TunedSettings {
    /// Airspeed (TAS, model units).
    pub speed: f64,
    /// Gradient lengths H (model length units), increasing.
    pub gradients: Vec<f64>,
    /// `U_ref` (EAS, model speed units).
    pub u_ref: f64,
    /// Flight profile alleviation factor F_g (0 < F_g ≤ 1).
    pub fg: f64,
    /// `√(ρ0/ρ)`: true gust velocity per EAS.
    pub tas_per_eas: f64,
    /// The 107 m of the (H/107)^(1/6) law in model length units.
    pub h_ref: f64,
    pub integrator: Integrator,
    /// Refine the critical H of each output by golden-section search.
    pub refine: bool,
}

impl TunedSettings {
    /// CS-25's family for a model in `units` with density `rho`: H from 9 to 107 m on
    /// [`DEFAULT_GRADIENTS`] points, U_ref given (model speed units, EAS) or from `altitude`
    /// (model length units) by [`u_ref_cs25`].
    pub fn cs25(
        units: UnitSystem,
        rho: f64,
        speed: f64,
        u_ref: Option<f64>,
        altitude: Option<f64>,
        fg: f64,
    ) -> Result<Self, TunedError> {
        let (length, rho0) =
            match units {
                UnitSystem::Si => (1.0, RHO0_SI),
                UnitSystem::FtSlugS => (FT_PER_M, RHO0_SLUG_FT3),
                UnitSystem::Nondimensional => return Err(invalid(
                    "units",
                    "nondimensional".into(),
                    "a dimensional model (SI or ft-slug-s): CS-25's gust lengths and velocities \
                     are in metres",
                )),
            };
        let u_ref = match (u_ref, altitude) {
            (Some(_), Some(_)) => {
                return Err(invalid(
                    "u_ref",
                    "given with an altitude".into(),
                    "either U_ref or the altitude it is taken from, not both",
                ))
            }
            (Some(u), None) => u,
            (None, alt) => {
                let alt_model = alt.unwrap_or(0.0);
                let u = u_ref_cs25(alt_model / length).ok_or_else(|| {
                    invalid(
                        "altitude",
                        format!("{alt_model:?}"),
                        &format!(
                            "an altitude from 0 to 18288 m ({} {}) for CS-25's U_ref",
                            18288.0 * length,
                            units.length()
                        ),
                    )
                })?;
                u * length
            }
        };
        let (lo, hi) = (H_MIN_M * length, H_MAX_M * length);
        let n = DEFAULT_GRADIENTS;
        let settings = Self {
            speed,
            gradients: (0..n)
                .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
                .collect(),
            u_ref,
            fg,
            tas_per_eas: (rho0 / rho).sqrt(),
            h_ref: H_REF_M * length,
            integrator: Integrator::Exact,
            refine: true,
        };
        settings.validate()?;
        Ok(settings)
    }

    /// The design gust velocity (TAS) of gradient `h`.
    pub fn u_ds(&self, h: f64) -> f64 {
        self.u_ref * self.fg * (h / self.h_ref).powf(1.0 / 6.0) * self.tas_per_eas
    }

    fn validate(&self) -> Result<(), TunedError> {
        let positive = |field: &str, v: f64, expected: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(field, format!("{v:?}"), expected))
            }
        };
        positive("speed", self.speed, "a finite airspeed > 0 (model units)")?;
        positive(
            "u_ref",
            self.u_ref,
            "a finite reference gust velocity > 0 (EAS)",
        )?;
        positive("tas_per_eas", self.tas_per_eas, "a finite √(ρ0/ρ) > 0")?;
        positive("h_ref", self.h_ref, "a finite reference gradient > 0")?;
        if !(self.fg.is_finite() && self.fg > 0.0 && self.fg <= 1.0) {
            return Err(invalid(
                "fg",
                format!("{:?}", self.fg),
                "a flight profile alleviation factor 0 < F_g <= 1",
            ));
        }
        if self.gradients.is_empty()
            || self.gradients.iter().any(|h| !(h.is_finite() && *h > 0.0))
            || self.gradients.windows(2).any(|w| w[1] <= w[0])
        {
            return Err(invalid(
                "gradients",
                format!("{:?}", self.gradients),
                "increasing, finite gradient lengths H > 0",
            ));
        }
        Ok(())
    }
}

/// What can stop a tuned gust search.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TunedError {
    #[error("`{field}` = {value}: expected {expected}")]
    InvalidSetting {
        field: String,
        value: String,
        expected: String,
    },
    #[error("rational function fit")]
    Fit(#[from] crate::error::FitError),
    #[error("state-space model")]
    StateSpace(#[from] crate::error::StateSpaceError),
    #[error("simulation")]
    Sim(#[from] SimError),
    #[error(transparent)]
    Linalg(#[from] LinalgError),
    /// The gust state space could not be set up.
    #[error(transparent)]
    Setup(#[from] crate::turbulence::TurbulenceError),
}

fn invalid(field: &str, value: String, expected: &str) -> TunedError {
    TunedError::InvalidSetting {
        field: field.into(),
        value,
        expected: expected.into(),
    }
}

/// One gust of the family.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TunedCase {
    /// Gradient length (model length units).
    #[serde(rename = "H")]
    pub h: f64,
    /// Design gust velocity (TAS, model speed units).
    pub u_ds: f64,
    /// Largest |y| of every output.
    pub peaks: BTreeMap<String, f64>,
    /// The run's duration and step (s): the gust, then [`SETTLE_PERIODS`] periods of the slowest
    /// mode; [`SAMPLES_PER_PERIOD`] of the fastest and [`SAMPLES_PER_GUST`] at least.
    pub duration_s: f64,
    pub dt_s: f64,
}

/// The critical gust of one output.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CriticalGust {
    #[serde(rename = "H")]
    pub h: f64,
    pub peak: f64,
    pub u_ds: f64,
    /// Simulations the refinement took (0 without refinement).
    pub evaluations: usize,
}

/// The `gust --tuned` report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TunedReport {
    pub model: String,
    pub speed: f64,
    pub u_ref: f64,
    pub fg: f64,
    pub tas_per_eas: f64,
    /// Outputs in order, with units.
    pub outputs: Vec<(String, String)>,
    pub cases: Vec<TunedCase>,
    pub critical: BTreeMap<String, CriticalGust>,
    pub rfa_max_rel_error: f64,
    pub gust_fit_max_rel_error: f64,
    /// The state space against p-k ([`crate::case::Trust`]).
    pub trust: crate::case::Trust,
    pub warnings: Vec<String>,
}

/// The largest |y| of every output of a run, refined by a parabola at interior peaks.
struct Peaks {
    outputs: Vec<usize>,
    trackers: Vec<PeakTracker>,
    raw: Vec<f64>,
}

impl Recorder for Peaks {
    fn record(&mut self, s: &Sample) -> Result<(), LogError> {
        for ((o, t), r) in self
            .outputs
            .iter()
            .zip(&mut self.trackers)
            .zip(&mut self.raw)
        {
            let y = s.outputs[*o];
            t.push(s.t_s, y);
            *r = r.max(y.abs());
        }
        Ok(())
    }
}

impl Peaks {
    fn largest(&self) -> Vec<f64> {
        self.trackers
            .iter()
            .zip(&self.raw)
            .map(|(t, r)| t.peaks.iter().map(|p| p.1).fold(*r, f64::max))
            .collect()
    }
}

/// One gust run of the family: the peaks of `outputs`.
struct Runner<'a> {
    ss: &'a StateSpace,
    outputs: Vec<usize>,
    settings: &'a TunedSettings,
    /// Slowest and fastest structural frequencies (rad/s) at the speed.
    slowest: f64,
    fastest: f64,
    evaluations: usize,
}

impl Runner<'_> {
    /// Duration and step of the run of gradient `h` ([`TunedCase::duration_s`]).
    fn timing(&self, h: f64) -> (f64, f64) {
        let t_gust = 2.0 * h / self.settings.speed;
        let tau = std::f64::consts::TAU;
        let duration = t_gust + SETTLE_PERIODS * tau / self.slowest;
        let dt = (tau / self.fastest / SAMPLES_PER_PERIOD).min(t_gust / SAMPLES_PER_GUST);
        (duration, dt)
    }

    fn peaks(&mut self, h: f64) -> Result<Vec<f64>, TunedError> {
        let u = self.settings.speed;
        let (duration, dt) = self.timing(h);
        let sim = SimSettings {
            duration_s: duration,
            dt_s: dt,
            integrator: self.settings.integrator,
            max_amplitude: f64::MAX,
            min_record_s: 0.0,
            amplitude_weights: vec![0.0; self.ss.c().nrows()],
        };
        let mut rec = Peaks {
            outputs: self.outputs.clone(),
            trackers: vec![PeakTracker::default(); self.outputs.len()],
            raw: vec![0.0; self.outputs.len()],
        };
        let gust = Gust::OneMinusCosine {
            gradient_m: h,
            velocity_m_s: self.settings.u_ds(h),
            speed: u,
        };
        simulate(self.ss, &Excitation::Gust(gust), &sim, &mut rec, None)?;
        self.evaluations += 1;
        Ok(rec.largest())
    }
}

/// The tuned gust family of `case` (module doc).
pub fn tuned_family(
    case: &crate::case::Case,
    settings: &TunedSettings,
) -> Result<TunedReport, TunedError> {
    settings.validate()?;
    let system = case.system();
    let crate::turbulence::GustStateSpace {
        fit,
        gust,
        ss,
        eig,
        warnings,
        trust,
    } = crate::turbulence::gust_state_space(
        case,
        settings.speed,
        "the peaks grow with the length of the run and mean nothing",
    )?;
    let (slowest, fastest) = oscillation_band(system, &eig)?;
    let outputs = rows_without_rates(ss.outputs());
    let names: Vec<String> = outputs
        .iter()
        .map(|&i| ss.outputs()[i].name.clone())
        .collect();
    let mut runner = Runner {
        ss: &ss,
        outputs: outputs.clone(),
        settings,
        slowest,
        fastest,
        evaluations: 0,
    };
    let (cases, table) = family_cases(&mut runner, &names)?;
    let critical = critical_gusts(&mut runner, &names, &table)?;
    Ok(TunedReport {
        model: system.name().to_string(),
        speed: settings.speed,
        u_ref: settings.u_ref,
        fg: settings.fg,
        tas_per_eas: settings.tas_per_eas,
        outputs: outputs
            .iter()
            .map(|&i| (ss.outputs()[i].name.clone(), ss.outputs()[i].unit.clone()))
            .collect(),
        cases,
        critical,
        rfa_max_rel_error: fit.report.max_rel_error,
        gust_fit_max_rel_error: gust.report.max_rel_error,
        trust,
        warnings,
    })
}

/// The slowest and fastest oscillation of a model at the gust's speed: its upper oscillatory
/// roots and its wind-off frequencies, which set each gust's run length and step.
fn oscillation_band(
    system: &crate::system::AeroelasticSystem,
    eig: &[num_complex::Complex64],
) -> Result<(f64, f64), TunedError> {
    let wind_off: Vec<f64> = system
        .structure()
        .wind_off_modes()?
        .iter()
        .map(|m| m.frequency)
        .filter(|w| *w > 0.0)
        .collect();
    let oscillating: Vec<f64> = eig
        .iter()
        .filter(|&&z| crate::roots::is_upper_oscillatory(z))
        .map(|z| z.im)
        .chain(wind_off)
        .collect();
    let slowest = oscillating.iter().copied().fold(f64::INFINITY, f64::min);
    let fastest = oscillating.iter().copied().fold(0.0, f64::max);
    if !(slowest.is_finite() && fastest > 0.0) {
        return Err(invalid(
            "model",
            system.name().into(),
            "at least one oscillating structural mode",
        ));
    }
    Ok((slowest, fastest))
}

/// Every gradient of the family run once: the cases of the report and the table of peaks
/// (gradient × output) the critical gusts are picked from.
fn family_cases(
    runner: &mut Runner<'_>,
    names: &[String],
) -> Result<(Vec<TunedCase>, Vec<Vec<f64>>), TunedError> {
    let settings = runner.settings;
    let mut cases = Vec::with_capacity(settings.gradients.len());
    let mut table = Vec::with_capacity(settings.gradients.len());
    for &h in &settings.gradients {
        let p = runner.peaks(h)?;
        let (duration_s, dt_s) = runner.timing(h);
        cases.push(TunedCase {
            h,
            u_ds: settings.u_ds(h),
            peaks: names.iter().cloned().zip(p.iter().copied()).collect(),
            duration_s,
            dt_s,
        });
        table.push(p);
    }
    Ok((cases, table))
}

/// The critical gust of every output: the family's largest peak, refined by a golden-section
/// search between its neighbours unless it lies at an end of the range.
fn critical_gusts(
    runner: &mut Runner<'_>,
    names: &[String],
    table: &[Vec<f64>],
) -> Result<BTreeMap<String, CriticalGust>, TunedError> {
    let settings = runner.settings;
    let mut critical = BTreeMap::new();
    for (j, name) in names.iter().enumerate() {
        let best = (0..table.len())
            .max_by(|&a, &b| table[a][j].total_cmp(&table[b][j]))
            .unwrap_or(0);
        let g = &settings.gradients;
        let (mut h, mut peak, before) = (g[best], table[best][j], runner.evaluations);
        // a maximum at an end of the range is the critical gust of the range: no refinement
        if settings.refine && best > 0 && best + 1 < g.len() {
            let lo = g[best.saturating_sub(1)];
            let hi = g[(best + 1).min(g.len() - 1)];
            let (hr, pr) = golden_max(lo, hi, |x| Ok(runner.peaks(x)?[j]))?;
            if pr > peak {
                (h, peak) = (hr, pr);
            }
        }
        critical.insert(
            name.clone(),
            CriticalGust {
                h,
                peak,
                u_ds: settings.u_ds(h),
                evaluations: runner.evaluations - before,
            },
        );
    }
    Ok(critical)
}

/// The maximum of `f` on `[lo, hi]` by golden-section search to [`H_RTOL`] of the bracket's
/// upper end: `(x, f(x))`.
fn golden_max(
    mut lo: f64,
    mut hi: f64,
    mut f: impl FnMut(f64) -> Result<f64, TunedError>,
) -> Result<(f64, f64), TunedError> {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut x1 = hi - r * (hi - lo);
    let mut x2 = lo + r * (hi - lo);
    let (mut f1, mut f2) = (f(x1)?, f(x2)?);
    while hi - lo > H_RTOL * hi {
        if f1 >= f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - r * (hi - lo);
            f1 = f(x1)?;
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + r * (hi - lo);
            f2 = f(x2)?;
        }
    }
    Ok(if f1 >= f2 { (x1, f1) } else { (x2, f2) })
}

/// The quasi-steady response to a uniform gust w: the static solution `y = G(0)·w` of every
/// output, by the exact gust FRF at ω = 0 ([`crate::turbulence::exact_gust_frf`]); the limit of
/// the peaks of a long gust.
pub fn quasi_steady_gain(
    system: &crate::system::AeroelasticSystem,
    speed: f64,
) -> Result<Option<DVector<f64>>, LinalgError> {
    Ok(crate::turbulence::exact_gust_frf(system, speed, 0.0)?.map(|h| h.map(|z| z.re)))
}

/// The Fourier transform `W(ω) = ∫ w(t) e^{−iωt} dt` of the 1-cos gust of gradient `h` and
/// velocity `w0` at airspeed `u`: `(w0/2)(1 − e^{−iωT}) Ω² / (iω(Ω² − ω²))`, `T = 2h/u`,
/// `Ω = 2π/T` (its limits at ω = 0 and ω = Ω taken exactly).
pub fn one_minus_cosine_transform(h: f64, w0: f64, u: f64, omega: f64) -> num_complex::Complex64 {
    use num_complex::Complex64;
    let t = 2.0 * h / u;
    let big = std::f64::consts::TAU / t;
    let eps = 1e-7 * big;
    if omega.abs() < eps {
        return Complex64::from(0.5 * w0 * t);
    }
    if (omega.abs() - big).abs() < eps {
        return Complex64::from(-0.25 * w0 * t);
    }
    let i = Complex64::i();
    0.5 * w0 * (1.0 - (-i * omega * t).exp()) * big * big
        / (i * omega * (big * big - omega * omega))
}

/// The response of every output ([`crate::turbulence::exact_gust_frf`]'s order) to the 1-cos
/// gust by the exact frequency response — an independent route to the time domain's peaks;
/// [`frequency_domain_peaks_with`] of the exact gust FRF.
pub fn frequency_domain_peaks(
    system: &crate::system::AeroelasticSystem,
    speed: f64,
    h: f64,
    w0: f64,
    dt: f64,
    samples: usize,
) -> Result<Option<Vec<f64>>, LinalgError> {
    frequency_domain_peaks_with(
        |omega| crate::turbulence::exact_gust_frf(system, speed, omega),
        speed,
        h,
        w0,
        dt,
        samples,
    )
}

/// The largest |y| of every output of a gust FRF `frf(ω)` (per unit gust velocity) under the
/// 1-cos gust: `y(t) = (1/2π) ∫ H(ω) W(ω) e^{iωt} dω` by an inverse FFT of `samples` points at
/// `dt` (the window `samples·dt` must hold the response's decay: it wraps around), each refined
/// by a parabola at its sample. None when `frf` is.
pub fn frequency_domain_peaks_with(
    mut frf: impl FnMut(f64) -> Result<Option<DVector<num_complex::Complex64>>, LinalgError>,
    speed: f64,
    h: f64,
    w0: f64,
    dt: f64,
    samples: usize,
) -> Result<Option<Vec<f64>>, LinalgError> {
    use num_complex::Complex64;
    let n = samples;
    let half = n / 2 + 1;
    let d_omega = std::f64::consts::TAU / (n as f64 * dt);
    // half spectra of the real responses (0 … n/2)
    let mut spectra: Vec<Vec<Complex64>> = Vec::new();
    for k in 0..half {
        let omega = k as f64 * d_omega;
        let Some(frf) = frf(omega)? else {
            return Ok(None);
        };
        let w = one_minus_cosine_transform(h, w0, speed, omega);
        if spectra.is_empty() {
            spectra = vec![vec![Complex64::new(0.0, 0.0); half]; frf.len()];
        }
        for (s, f) in spectra.iter_mut().zip(frf.iter()) {
            s[k] = f * w;
        }
    }
    let inverse = realfft::RealFftPlanner::<f64>::new().plan_fft_inverse(n);
    let mut y = inverse.make_output_vec();
    let mut peaks = Vec::with_capacity(spectra.len());
    for mut s in spectra {
        // the 0 and Nyquist bins of a real signal are real
        s[0].im = 0.0;
        s[half - 1].im = 0.0;
        inverse
            .process(&mut s, &mut y)
            .map_err(|e| LinalgError::Singular {
                what: "inverse real FFT".into(),
                context: e.to_string(),
            })?;
        // y_n = (1/(N dt)) Σ_k Y_k e^{iω_k t_n}
        y.iter_mut().for_each(|v| *v /= n as f64 * dt);
        let (mut best, mut at) = (0.0f64, 0usize);
        for (i, v) in y.iter().enumerate() {
            if v.abs() > best {
                (best, at) = (v.abs(), i);
            }
        }
        if at > 0 && at + 1 < n {
            let (a, b, c) = (y[at - 1].abs(), y[at].abs(), y[at + 1].abs());
            let curvature = a - 2.0 * b + c;
            if curvature < 0.0 {
                best = b - (a - c) * (a - c) / (8.0 * curvature);
            }
        }
        peaks.push(best);
    }
    Ok(Some(peaks))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed-form transform equals a quadrature of the gust, at ω = 0, Ω and elsewhere.
    #[test]
    fn transform_of_the_gust() {
        let (h, w0, u) = (3.0, 2.0, 20.0);
        let t = 2.0 * h / u;
        let big = std::f64::consts::TAU / t;
        for omega in [0.0, 0.3 * big, big, 2.7 * big, 1e-9] {
            let n = 20000;
            let mut q = num_complex::Complex64::new(0.0, 0.0);
            for i in 0..n {
                let x = (i as f64 + 0.5) * t / n as f64;
                let w = 0.5 * w0 * (1.0 - (big * x).cos());
                q += w * num_complex::Complex64::new(0.0, -omega * x).exp() * (t / n as f64);
            }
            let c = one_minus_cosine_transform(h, w0, u, omega);
            assert!(
                (c - q).norm() < 1e-8 * q.norm().max(1e-3),
                "{omega}: {c} vs {q}"
            );
        }
    }

    /// Golden section finds the vertex of a parabola to the stated tolerance.
    #[test]
    fn golden_section_finds_a_maximum() {
        let (x, fx) = golden_max(1.0, 3.0, |x| Ok(-(x - 2.2f64).powi(2) + 5.0)).unwrap();
        assert!((x - 2.2).abs() < 3.0 * H_RTOL, "{x}");
        assert!((fx - 5.0).abs() < 1e-7);
        // a maximum at the bracket's end
        let (x, _) = golden_max(1.0, 3.0, Ok).unwrap();
        assert!((x - 3.0).abs() < 3.0 * H_RTOL, "{x}");
    }

    /// U_ds = U_ref F_g (H/107)^(1/6) at the ends of the range, and its EAS → TAS factor.
    #[test]
    fn design_gust_velocity() {
        let s = TunedSettings::cs25(UnitSystem::Si, 0.5, 200.0, None, Some(4572.0), 0.8).unwrap();
        assert!((s.u_ref - 13.41).abs() < 1e-12);
        let tas = (1.225f64 / 0.5).sqrt();
        assert!((s.u_ds(107.0) - 13.41 * 0.8 * tas).abs() < 1e-12);
        assert!((s.u_ds(9.0) - 13.41 * 0.8 * tas * (9.0f64 / 107.0).powf(1.0 / 6.0)).abs() < 1e-12);
        assert_eq!((s.gradients[0], *s.gradients.last().unwrap()), (9.0, 107.0));
        let ft = TunedSettings::cs25(UnitSystem::FtSlugS, RHO0_SLUG_FT3, 600.0, None, None, 1.0)
            .unwrap();
        assert!((ft.u_ref - 17.07 / 0.3048).abs() < 1e-9);
        assert!((ft.h_ref - 107.0 / 0.3048).abs() < 1e-9);
        for (fg, alt, u) in [(0.0, None, None), (1.5, None, None), (1.0, Some(2e4), None)] {
            assert!(TunedSettings::cs25(UnitSystem::Si, 1.2, 100.0, u, alt, fg).is_err());
        }
        assert!(
            TunedSettings::cs25(UnitSystem::Si, 1.2, 100.0, Some(10.0), Some(0.0), 1.0).is_err()
        );
        assert!(
            TunedSettings::cs25(UnitSystem::Nondimensional, 1.0, 1.0, None, None, 1.0).is_err()
        );
    }
}
