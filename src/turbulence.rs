//! Continuous turbulence in the frequency domain (CS-25.341(b), Nastran's RANDPS/TABRNDG):
//! the RMS response per unit RMS gust velocity Ā and the zero-crossing rate N0 of every output.
//!
//! Spectra of the vertical gust velocity, one-sided, in Ω = ω/U (rad/m), integrating to σ²:
//!
//! ```text
//! von Kármán  Φ(Ω) = σ² (L/π) [1 + (8/3)(1.339 L Ω)²] / [1 + (1.339 L Ω)²]^(11/6)
//! Dryden      Φ(Ω) = σ² (L/π) (1 + 3 L²Ω²) / (1 + L²Ω²)²
//! ```
//!
//! and in ω, `Φ_w(ω) = Φ(ω/U)/U`. For an output y with gust FRF `H_y(ω)` (per unit gust
//! velocity), `σ_y² = ∫₀^∞ |H_y|² Φ_w dω`, `Ā = σ_y/σ` and `N0 = (1/2π) √(∫ω²|H_y|²Φ_w / ∫|H_y|²Φ_w)`
//! (Hz). Three routes:
//!
//! - **exact**: the exact gust FRF `q = H(ω)⁻¹ ½ρU² Q_G(k)/U` (displacement outputs `O q`, loads
//!   `L ½ρU² (Q q + Q_G/U)`), integrated by adaptive Gauss–Kronrod quadrature
//!   ([`adaptive_moments`]) on panels split at every lightly damped root of the state space;
//! - **state space**: the RFA model's gust FRF `C (iωI − A)⁻¹ b_g + d_g` by one diagonalization
//!   ([`crate::frf::RfaFrf`]), on the same panels;
//! - **Lyapunov** (Dryden only, exact in the state space): the model augmented with the Dryden
//!   filter `(1 + √3 a s)/(1 + a s)²`, a = L/U, driven by white noise of intensity σ² a; the
//!   steady covariance X solves `A X + X Aᵀ + B W Bᵀ = 0`; `σ_y² = c X cᵀ`, and for outputs with
//!   no white-noise feedthrough `σ_ẏ² = c A X Aᵀ cᵀ`.
//!
//! The quadrature places its panel ends at each oscillatory root λ of the state space, at
//! `Im λ ± k|Re λ|` for k = 1, 4, 16 (its half-power band and flanks) and at `Im λ` itself, on
//! a geometric ladder of octaves over the whole range, and at the spectrum's corner U/L; each
//! panel is integrated by the 15-point Kronrod rule in ln ω with its embedded 7-point Gauss
//! rule as the error estimate, and the panel of largest relative error (over every output's
//! m0 and m2) is halved until the sum of the estimates is below [`QUADRATURE_RTOL`] of each
//! integral. A mode of ζ = 0.06 % (Goland's third bending mode at 130 m/s) has a half-power
//! band of 1.3e-3 of its frequency: a fixed grid of 1e-3 spacing put N0 2.5 % off.
//!
//! The integrals stop at [`FrequencyGrid`]'s top (20× the highest structural frequency): loads
//! with a direct gust feedthrough have `N0` that grows with the cutoff (their `ω²Φ` tail does
//! not decay fast enough, Dryden's not at all), which is why certification practice states a
//! cutoff; Ā converges.
//!
//! ## References
//! - EASA CS-25, AMC 25.341 (continuous turbulence: von Kármán spectrum, L = 2500 ft).
//! - J. R. Wright, J. E. Cooper, *Introduction to Aircraft Aeroelasticity and Loads*, 2nd ed.,
//!   Wiley, 2015, ch. 16 (Ā, N0, Dryden filter).
//! - D. H. Hoblit, *Gust Loads on Aircraft*, AIAA, 1988.

pub mod filter;

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use serde::Serialize;

use crate::error::LinalgError;
use crate::frf::dynamic_stiffness;
use crate::linalg::{eigen_real, to_complex};
use crate::statespace::StateSpace;
use crate::system::{rows_without_rates, AeroelasticSystem};

/// CS-25's scale length, 2500 ft.
pub const DEFAULT_SCALE_LENGTH_M: f64 = 762.0;

/// A gust-velocity spectrum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Spectrum {
    VonKarman { sigma: f64, scale_length: f64 },
    Dryden { sigma: f64, scale_length: f64 },
}

impl Spectrum {
    pub fn sigma(&self) -> f64 {
        match *self {
            Spectrum::VonKarman { sigma, .. } | Spectrum::Dryden { sigma, .. } => sigma,
        }
    }

    pub fn scale_length(&self) -> f64 {
        match *self {
            Spectrum::VonKarman { scale_length, .. } | Spectrum::Dryden { scale_length, .. } => {
                scale_length
            }
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Spectrum::VonKarman { .. } => "von-karman",
            Spectrum::Dryden { .. } => "dryden",
        }
    }

    /// `Φ(Ω)`, one-sided, Ω in rad per unit length.
    pub fn phi_spatial(&self, big_omega: f64) -> f64 {
        let (s, l) = (self.sigma(), self.scale_length());
        match self {
            Spectrum::VonKarman { .. } => {
                let x = (1.339 * l * big_omega).powi(2);
                s * s * (l / std::f64::consts::PI) * (1.0 + 8.0 / 3.0 * x)
                    / (1.0 + x).powf(11.0 / 6.0)
            }
            Spectrum::Dryden { .. } => {
                let x = (l * big_omega).powi(2);
                s * s * (l / std::f64::consts::PI) * (1.0 + 3.0 * x) / ((1.0 + x) * (1.0 + x))
            }
        }
    }

    /// `Φ_w(ω) = Φ(ω/U)/U`, one-sided in ω (rad/s).
    pub fn phi(&self, omega: f64, speed: f64) -> f64 {
        self.phi_spatial(omega / speed) / speed
    }
}

/// The frequencies the integrals are evaluated on: `points` logarithmically spaced from
/// `min(1e-4 ω_low, 1e-3 U/L)` (below the structure and the spectrum's corner U/L) to
/// `20 ω_high` (ω_low, ω_high: the lowest and highest wind-off frequencies), plus 0.
#[derive(Debug, Clone, PartialEq)]
pub struct FrequencyGrid {
    pub omega: Vec<f64>,
}

/// Points of the default grid: 1e-3 relative spacing over the 5.3 decades, enough to resolve a
/// mode of 1 % damping (half-power width 2 %) with 20 points.
pub const GRID_POINTS: usize = 12_000;

impl FrequencyGrid {
    pub fn for_system(
        system: &AeroelasticSystem,
        speed: f64,
        scale_length: f64,
    ) -> Result<Self, LinalgError> {
        let w: Vec<f64> = system
            .structure()
            .wind_off_modes()?
            .iter()
            .map(|m| m.frequency)
            .filter(|w| *w > 0.0)
            .collect();
        let lo = w.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = w.iter().copied().fold(0.0, f64::max);
        let (lo, hi) = if lo.is_finite() && hi > 0.0 {
            (lo, hi)
        } else {
            (1.0, 1.0)
        };
        let corner = speed / scale_length;
        let from = if corner.is_finite() && corner > 0.0 {
            (1e-4 * lo).min(1e-3 * corner)
        } else {
            1e-4 * lo
        };
        Ok(Self::log(from, 20.0 * hi, GRID_POINTS))
    }

    pub fn log(from: f64, to: f64, points: usize) -> Self {
        let (a, b) = (from.ln(), to.ln());
        let mut omega = vec![0.0];
        omega.extend((0..points).map(|i| (a + (b - a) * i as f64 / (points - 1) as f64).exp()));
        Self { omega }
    }
}

/// One output's response to the turbulence.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TurbulenceOutput {
    pub name: String,
    pub unit: String,
    /// σ_y/σ_w (output units per unit of gust velocity).
    pub abar: f64,
    /// Zero-crossing rate (Hz).
    pub n0: f64,
}

impl TurbulenceOutput {
    /// Output `o` of the state space, named and with its unit, with its Ā and N0.
    fn of(ss: &StateSpace, o: usize, abar: f64, n0: f64) -> Self {
        let signal = &ss.outputs()[o];
        Self {
            name: signal.name.clone(),
            unit: signal.unit.clone(),
            abar,
            n0,
        }
    }
}

/// `(Ā, N0)` of a response FRF sampled on `grid`.
fn cvec(v: &DVector<f64>) -> DVector<Complex64> {
    v.map(|x| Complex64::new(x, 0.0))
}

fn integrate(grid: &FrequencyGrid, h2: &[f64], spectrum: &Spectrum, speed: f64) -> (f64, f64) {
    let (mut m0, mut m2) = (0.0, 0.0);
    for i in 1..grid.omega.len() {
        let (w0, w1) = (grid.omega[i - 1], grid.omega[i]);
        let f = |j: usize, w: f64| h2[j] * spectrum.phi(w, speed);
        let (a, b) = (f(i - 1, w0), f(i, w1));
        m0 += 0.5 * (a + b) * (w1 - w0);
        m2 += 0.5 * (a * w0 * w0 + b * w1 * w1) * (w1 - w0);
    }
    let sigma = spectrum.sigma();
    let abar = m0.max(0.0).sqrt() / sigma;
    let n0 = if m0 > 0.0 {
        (m2 / m0).sqrt() / std::f64::consts::TAU
    } else {
        0.0
    };
    (abar, n0)
}

/// The outputs the turbulence report covers, in the state space's output order: the
/// displacement outputs and the loads (not the rates).
fn reported(ss: &StateSpace) -> Vec<usize> {
    rows_without_rates(ss.outputs())
}

/// What the exact FRFs at ω share: the gust column of Q at |k| (conjugated for ω < 0, as
/// Q(−k) = conj Q(k)), the dynamic pressure, and the solve of the dynamic stiffness H(ω).
struct ExactGust<'a> {
    system: &'a AeroelasticSystem,
    speed: f64,
    omega: f64,
    /// The reduced frequency ωb/U (negative for ω < 0).
    k: f64,
    /// The gust column of Q(k) (a one-column matrix), conjugated for k < 0.
    qg: DMatrix<Complex64>,
    q_dyn: f64,
}

impl<'a> ExactGust<'a> {
    /// `None` when the aerodynamics have no gust column.
    fn new(system: &'a AeroelasticSystem, speed: f64, omega: f64) -> Option<Self> {
        let k = omega * system.semichord() / speed;
        let qg = system.aero().gust_column(k.abs())?;
        let qg = if k < 0.0 { qg.map(|z| z.conj()) } else { qg };
        let q_dyn = 0.5 * system.density() * speed * speed;
        Some(Self {
            system,
            speed,
            omega,
            k,
            qg,
            q_dyn,
        })
    }

    /// The gust's generalized force per unit gust velocity, `q_dyn Q_g / U` (n rows).
    fn force(&self) -> DMatrix<Complex64> {
        self.qg.rows(0, self.system.dof()) * Complex64::from(self.q_dyn / self.speed)
    }

    /// `H(ω)⁻¹ rhs`; `what` names the FRF in the error.
    fn solve(
        &self,
        rhs: &DMatrix<Complex64>,
        what: &str,
    ) -> Result<DMatrix<Complex64>, LinalgError> {
        let h = dynamic_stiffness(self.system, self.speed, self.omega);
        h.lu().solve(rhs).ok_or_else(|| LinalgError::Singular {
            what: "dynamic stiffness H(ω)".into(),
            context: format!("ω = {:?}, U = {:?} ({what})", self.omega, self.speed),
        })
    }

    /// The loads `L q_dyn (Q q + [0 … Q_g/U])` of the responses `q`, the gust's own force added
    /// to column `gust` (the gust response's).
    fn loads(&self, q: &DMatrix<Complex64>, gust: usize) -> DMatrix<Complex64> {
        let k = self.k;
        let mut aero = self
            .system
            .q_full(k.abs())
            .map(|z| if k < 0.0 { z.conj() } else { z })
            * q;
        let mut gust_col = aero.column_mut(gust);
        gust_col += &self.qg * Complex64::from(1.0 / self.speed);
        to_complex(self.system.io().load_map()) * (aero * Complex64::from(self.q_dyn))
    }
}

/// The exact gust FRF at ω of every reported output (displacements `O q`, then loads).
pub fn exact_gust_frf(
    system: &AeroelasticSystem,
    speed: f64,
    omega: f64,
) -> Result<Option<DVector<Complex64>>, LinalgError> {
    let Some(gust) = ExactGust::new(system, speed, omega) else {
        return Ok(None);
    };
    let q = gust.solve(&gust.force(), "gust FRF")?;
    let disp = to_complex(system.io().output_map()) * &q;
    let loads = gust.loads(&q, 0);
    let mut out = DVector::zeros(disp.nrows() + loads.nrows());
    out.rows_mut(0, disp.nrows()).copy_from(&disp.column(0));
    out.rows_mut(disp.nrows(), loads.nrows())
        .copy_from(&loads.column(0));
    Ok(Some(out))
}

/// The exact FRF at ω of every output of the state space, in its order (`O q`, `iω O q`, the
/// loads `L F_aero`), from every input (the system's, then the gust velocity): outputs ×
/// (inputs + 1). `None` when the aerodynamics have no gust column. Its gust column's
/// displacement and load rows are [`exact_gust_frf`]'s.
pub fn exact_plant_frf(
    system: &AeroelasticSystem,
    speed: f64,
    omega: f64,
) -> Result<Option<DMatrix<Complex64>>, LinalgError> {
    let Some(gust) = ExactGust::new(system, speed, omega) else {
        return Ok(None);
    };
    let (n, io) = (system.dof(), system.io());
    let m = io.input_map().ncols();
    let mut rhs = DMatrix::<Complex64>::zeros(n, m + 1);
    rhs.columns_mut(0, m).copy_from(&to_complex(io.input_map()));
    rhs.column_mut(m).copy_from(&gust.force());
    let q = gust.solve(&rhs, "plant FRF")?;
    let disp = to_complex(io.output_map()) * &q;
    let rates = &disp * Complex64::new(0.0, omega);
    let loads = gust.loads(&q, m);
    let (nd, nl) = (disp.nrows(), loads.nrows());
    let mut out = DMatrix::zeros(2 * nd + nl, m + 1);
    out.rows_mut(0, nd).copy_from(&disp);
    out.rows_mut(nd, nd).copy_from(&rates);
    out.rows_mut(2 * nd, nl).copy_from(&loads);
    Ok(Some(out))
}

/// The state-space model's gust FRF at ω, every output (the gust velocity is the last input).
pub fn statespace_gust_frf(ss: &StateSpace, omega: f64) -> Result<DVector<Complex64>, LinalgError> {
    let n = ss.states();
    let g = ss.b().ncols() - 1;
    let m = DMatrix::<Complex64>::identity(n, n) * Complex64::new(0.0, omega) - to_complex(ss.a());
    let b = cvec(&ss.b().column(g).into_owned());
    let x = m.lu().solve(&b).ok_or_else(|| LinalgError::Singular {
        what: "iωI − A".into(),
        context: format!("ω = {omega:?} (gust FRF)"),
    })?;
    Ok(to_complex(ss.c()) * x + cvec(&ss.d().column(g).into_owned()))
}

/// Ā and N0 of every displacement output and load by the exact gust FRF. `None` when the
/// aerodynamics have no gust column.
pub fn exact_response(
    system: &AeroelasticSystem,
    ss: &StateSpace,
    speed: f64,
    spectrum: &Spectrum,
    grid: &FrequencyGrid,
) -> Result<Option<Vec<TurbulenceOutput>>, LinalgError> {
    let outputs = reported(ss);
    let mut h2 = vec![vec![0.0; grid.omega.len()]; outputs.len()];
    for (i, &w) in grid.omega.iter().enumerate() {
        let Some(h) = exact_gust_frf(system, speed, w)? else {
            return Ok(None);
        };
        for (j, v) in h.iter().enumerate() {
            h2[j][i] = v.norm_sqr();
        }
    }
    Ok(Some(summarize(ss, &outputs, &h2, grid, spectrum, speed)))
}

/// The same through the RFA state space (assembled with a gust realization), its FRF by one
/// diagonalization ([`crate::frf::RfaFrf`]).
pub fn statespace_response(
    ss: &StateSpace,
    speed: f64,
    spectrum: &Spectrum,
    grid: &FrequencyGrid,
) -> Result<Vec<TurbulenceOutput>, LinalgError> {
    let outputs = reported(ss);
    let mut h2 = vec![vec![0.0; grid.omega.len()]; outputs.len()];
    // One diagonalization for every frequency instead of a dense LU of iωI − A at each.
    let frf = crate::frf::RfaFrf::selected(ss, outputs.clone(), vec![ss.b().ncols() - 1]);
    for (i, &w) in grid.omega.iter().enumerate() {
        let h = frf.at(w)?;
        for (j, v) in h.column(0).iter().enumerate() {
            h2[j][i] = v.norm_sqr();
        }
    }
    Ok(summarize(ss, &outputs, &h2, grid, spectrum, speed))
}

fn summarize(
    ss: &StateSpace,
    outputs: &[usize],
    h2: &[Vec<f64>],
    grid: &FrequencyGrid,
    spectrum: &Spectrum,
    speed: f64,
) -> Vec<TurbulenceOutput> {
    outputs
        .iter()
        .zip(h2)
        .map(|(&o, h)| {
            let (abar, n0) = integrate(grid, h, spectrum, speed);
            TurbulenceOutput::of(ss, o, abar, n0)
        })
        .collect()
}

/// Relative error the adaptive quadrature aims at, on every output's `∫|H|²Φ` and
/// `∫ω²|H|²Φ`: far below the fits' errors (1e-3) and Lyapunov's agreement tests (1e-4), above
/// the round-off of a sum of some thousand panels.
pub const QUADRATURE_RTOL: f64 = 1e-7;
/// Panels the quadrature may use before it stops and reports the tolerance it reached.
pub const MAX_PANELS: usize = 20_000;
/// Roots this much damped or more (ζ) get no panel ends of their own: their band is wide.
const BREAK_DAMPING: f64 = 0.3;

/// How the adaptive quadrature went.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quadrature {
    /// The tolerance asked for.
    pub rtol: f64,
    /// The largest estimated relative error reached (≤ `rtol` unless the panels ran out).
    pub achieved: f64,
    /// Panels used and integrand evaluations.
    pub panels: usize,
    pub evaluations: usize,
}

/// Gauss–Kronrod 7–15 on [−1, 1]: the Kronrod nodes ±x (x = 0 last), their weights, and the
/// Gauss weights of the odd-indexed nodes (the 7-point rule).
const GK_X: [f64; 8] = [
    0.991_455_371_120_812_6,
    0.949_107_912_342_758_5,
    0.864_864_423_359_769_1,
    0.741_531_185_599_394_4,
    0.586_087_235_467_691_1,
    0.405_845_151_377_397_2,
    0.207_784_955_007_898_5,
    0.0,
];
const GK_WK: [f64; 8] = [
    0.022_935_322_010_529_22,
    0.063_092_092_629_978_55,
    0.104_790_010_322_250_2,
    0.140_653_259_715_525_9,
    0.169_004_726_639_267_9,
    0.190_350_578_064_785_4,
    0.204_432_940_075_298_9,
    0.209_482_141_084_727_8,
];
const GK_WG: [f64; 4] = [
    0.129_484_966_168_869_7,
    0.279_705_391_489_276_7,
    0.381_830_050_505_118_9,
    0.417_959_183_673_469_4,
];

/// One panel: its ends (in ln ω, or in ω for the first from 0) and its m0, m2 per output with
/// their error estimates.
struct Panel {
    a: f64,
    b: f64,
    linear: bool,
    m: Vec<f64>,
    e: Vec<f64>,
}

/// The integrand of [`adaptive_moments`]: `h2` weighted by the spectrum, counted.
struct Integrand<'a, E> {
    spectrum: &'a Spectrum,
    speed: f64,
    h2: &'a mut dyn FnMut(f64) -> Result<Option<Vec<f64>>, E>,
    evaluations: usize,
}

impl<E> Integrand<'_, E> {
    /// The 2·outputs values `[|H|²Φ…, ω²|H|²Φ…]` at ω.
    fn at(&mut self, w: f64) -> Result<Option<Vec<f64>>, E> {
        self.evaluations += 1;
        Ok((self.h2)(w)?.map(|h| {
            let phi = self.spectrum.phi(w, self.speed);
            let m0: Vec<f64> = h.iter().map(|v| v * phi).collect();
            let m2: Vec<f64> = m0.iter().map(|v| v * w * w).collect();
            [m0, m2].concat()
        }))
    }

    /// The Gauss–Kronrod (7, 15) panel over `[a, b]` (in ω if `linear`, else in ln ω), with
    /// the difference of the two rules as its error estimate; None to stop.
    fn panel(&mut self, a: f64, b: f64, linear: bool) -> Result<Option<Panel>, E> {
        let (c, h) = (0.5 * (a + b), 0.5 * (b - a));
        let mut k: Vec<f64> = Vec::new();
        let mut g: Vec<f64> = Vec::new();
        for (i, &x) in GK_X.iter().enumerate() {
            let nodes: &[f64] = if x == 0.0 { &[0.0] } else { &[-x, x] };
            for &t in nodes {
                let u = c + h * t;
                let (w, jac) = if linear { (u, 1.0) } else { (u.exp(), u.exp()) };
                let Some(v) = self.at(w)? else {
                    return Ok(None);
                };
                if k.is_empty() {
                    k = vec![0.0; v.len()];
                    g = vec![0.0; v.len()];
                }
                for (j, &f) in v.iter().enumerate() {
                    k[j] += GK_WK[i] * f * jac * h;
                    if i % 2 == 1 {
                        g[j] += GK_WG[i / 2] * f * jac * h;
                    }
                }
            }
        }
        let e = k.iter().zip(&g).map(|(a, b)| (a - b).abs()).collect();
        Ok(Some(Panel {
            a,
            b,
            linear,
            m: k,
            e,
        }))
    }
}

/// The magnitude of every component's integral over `panels` (at least the smallest positive
/// number, so that relative errors are defined).
fn panel_totals(panels: &[Panel], components: usize) -> Vec<f64> {
    (0..components)
        .map(|j| {
            panels
                .iter()
                .map(|p| p.m[j])
                .sum::<f64>()
                .abs()
                .max(f64::MIN_POSITIVE)
        })
        .collect()
}

/// (m0, m2) of the integrals over `panels`: the first half of the components, then the second.
fn panel_moments(panels: &[Panel], components: usize) -> (Vec<f64>, Vec<f64>) {
    let n = components / 2;
    let sum = |j: usize| panels.iter().map(|p| p.m[j]).sum();
    (
        (0..n).map(sum).collect(),
        (n..components).map(sum).collect(),
    )
}

/// `∫|H_j|²Φ dω` and `∫ω²|H_j|²Φ dω` of every output j over `[0, ends.last]`, panels split at
/// `ends` (ascending, > 0) and refined adaptively (module doc). `h2(ω)` gives `|H_j(ω)|²` of
/// every output, None to stop (no gust column). Returns (m0, m2) and the quadrature's record.
#[allow(clippy::type_complexity)]
pub fn adaptive_moments<E>(
    ends: &[f64],
    spectrum: &Spectrum,
    speed: f64,
    rtol: f64,
    h2: &mut dyn FnMut(f64) -> Result<Option<Vec<f64>>, E>,
) -> Result<Option<(Vec<f64>, Vec<f64>, Quadrature)>, E> {
    let mut f = Integrand {
        spectrum,
        speed,
        h2,
        evaluations: 0,
    };
    let mut panels = Vec::new();
    let Some(first) = ends.first().copied() else {
        return Ok(None);
    };
    let Some(p) = f.panel(0.0, first, true)? else {
        return Ok(None);
    };
    panels.push(p);
    for w in ends.windows(2) {
        let Some(p) = f.panel(w[0].ln(), w[1].ln(), false)? else {
            return Ok(None);
        };
        panels.push(p);
    }
    let components = panels[0].m.len();
    loop {
        let total = panel_totals(&panels, components);
        let error: Vec<f64> = (0..components)
            .map(|j| panels.iter().map(|p| p.e[j]).sum::<f64>() / total[j])
            .collect();
        let achieved = error.iter().copied().fold(0.0, f64::max);
        if achieved <= rtol || panels.len() >= MAX_PANELS {
            let (m0, m2) = panel_moments(&panels, components);
            let record = Quadrature {
                rtol,
                achieved,
                panels: panels.len(),
                evaluations: f.evaluations,
            };
            return Ok(Some((m0, m2, record)));
        }
        let score = |p: &Panel| {
            (0..components)
                .map(|j| p.e[j] / total[j])
                .fold(0.0, f64::max)
        };
        let worst = (0..panels.len())
            .max_by(|&i, &j| score(&panels[i]).total_cmp(&score(&panels[j])))
            .unwrap_or(0);
        let p = panels.swap_remove(worst);
        let mid = 0.5 * (p.a + p.b);
        for (a, b) in [(p.a, mid), (mid, p.b)] {
            let Some(q) = f.panel(a, b, p.linear)? else {
                return Ok(None);
            };
            panels.push(q);
        }
    }
}

/// The panel ends of the module doc for `ss` at `speed`: from the bottom of
/// [`FrequencyGrid::for_system`] to its top, octaves, U/L, and each oscillatory root's
/// `Im λ` and `Im λ ± k|Re λ|` (k = 1, 4, 16).
pub fn panel_ends(
    system: &AeroelasticSystem,
    ss: &StateSpace,
    speed: f64,
    scale_length: f64,
) -> Result<Vec<f64>, LinalgError> {
    let grid = FrequencyGrid::for_system(system, speed, scale_length)?;
    let (lo, hi) = (grid.omega[1], grid.omega[grid.omega.len() - 1]);
    let mut ends = vec![lo, hi];
    let mut w = lo;
    while w < hi {
        ends.push(w);
        w *= 2.0;
    }
    ends.push(speed / scale_length);
    let eig =
        crate::linalg::eigenvalues_real(ss.a(), || format!("the state space at U = {speed}"))?;
    for z in eig.iter().filter(|z| z.im > 0.0) {
        if crate::stability::damping_ratio(*z).abs() >= BREAK_DAMPING {
            continue;
        }
        let s = z.re.abs();
        ends.push(z.im);
        for k in [1.0, 4.0, 16.0] {
            ends.push(z.im - k * s);
            ends.push(z.im + k * s);
        }
    }
    let mut ends: Vec<f64> = ends
        .into_iter()
        .filter(|w| w.is_finite() && *w >= lo && *w <= hi)
        .collect();
    ends.sort_by(f64::total_cmp);
    ends.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * b.abs());
    Ok(ends)
}

/// (Ā, N0) from the moments m0, m2.
fn from_moments(m0: f64, m2: f64, sigma: f64) -> (f64, f64) {
    let abar = m0.max(0.0).sqrt() / sigma;
    let n0 = if m0 > 0.0 {
        (m2 / m0).max(0.0).sqrt() / std::f64::consts::TAU
    } else {
        0.0
    };
    (abar, n0)
}

/// Ā and N0 of every displacement output and load by the exact gust FRF, integrated
/// adaptively to `rtol` ([`adaptive_moments`] on [`panel_ends`]). `None` when the aerodynamics
/// have no gust column.
pub fn exact_response_adaptive(
    system: &AeroelasticSystem,
    ss: &StateSpace,
    speed: f64,
    spectrum: &Spectrum,
    rtol: f64,
) -> Result<Option<(Vec<TurbulenceOutput>, Quadrature)>, LinalgError> {
    let ends = panel_ends(system, ss, speed, spectrum.scale_length())?;
    let mut h2 = |w: f64| -> Result<Option<Vec<f64>>, LinalgError> {
        Ok(exact_gust_frf(system, speed, w)?.map(|h| h.iter().map(|v| v.norm_sqr()).collect()))
    };
    let Some((m0, m2, q)) = adaptive_moments(&ends, spectrum, speed, rtol, &mut h2)? else {
        return Ok(None);
    };
    Ok(Some((outputs_from(ss, &m0, &m2, spectrum.sigma()), q)))
}

/// The same through the RFA state space (assembled with a gust realization), its FRF by one
/// diagonalization ([`crate::frf::RfaFrf`], with its LU fallback).
pub fn statespace_response_adaptive(
    system: &AeroelasticSystem,
    ss: &StateSpace,
    speed: f64,
    spectrum: &Spectrum,
    rtol: f64,
) -> Result<(Vec<TurbulenceOutput>, Quadrature), LinalgError> {
    let ends = panel_ends(system, ss, speed, spectrum.scale_length())?;
    let frf = crate::frf::RfaFrf::selected(ss, reported(ss), vec![ss.b().ncols() - 1]);
    let mut h2 = |w: f64| -> Result<Option<Vec<f64>>, LinalgError> {
        let g = frf.at(w)?;
        Ok(Some(g.column(0).iter().map(|v| v.norm_sqr()).collect()))
    };
    let (m0, m2, q) = adaptive_moments(&ends, spectrum, speed, rtol, &mut h2)?.unwrap_or((
        Vec::new(),
        Vec::new(),
        Quadrature {
            rtol,
            achieved: 0.0,
            panels: 0,
            evaluations: 0,
        },
    ));
    Ok((outputs_from(ss, &m0, &m2, spectrum.sigma()), q))
}

/// The reported outputs of `ss` with their (Ā, N0) from the moments.
fn outputs_from(ss: &StateSpace, m0: &[f64], m2: &[f64], sigma: f64) -> Vec<TurbulenceOutput> {
    reported(ss)
        .iter()
        .zip(m0.iter().zip(m2))
        .map(|(&o, (&a, &b))| {
            let (abar, n0) = from_moments(a, b, sigma);
            TurbulenceOutput::of(ss, o, abar, n0)
        })
        .collect()
}

/// `P X + X Qᵀ` as a matrix on column-major `vec(X)`: `I ⊗ P + Q ⊗ I`.
fn kron_sum(p: &DMatrix<f64>, q: &DMatrix<f64>) -> DMatrix<f64> {
    let (np, nq) = (p.nrows(), q.nrows());
    DMatrix::from_fn(np * nq, np * nq, |r, c| {
        let (i, j) = (r % np, r / np);
        let (k, l) = (c % np, c / np);
        let mut v = 0.0;
        if j == l {
            v += p[(i, k)];
        }
        if i == k {
            v += q[(j, l)];
        }
        v
    })
}

/// The state space augmented with the Dryden filter `(1 + √3 a s)/(1 + a s)²`, a = L/U, in
/// controllable form (x1' = x2, x2' = −x1/a² − 2 x2/a + n/a², w = x1 + √3 a x2).
struct DrydenAugmented {
    /// The augmented matrix, (n + 2)².
    a: DMatrix<f64>,
    /// The white noise's input column.
    b: DVector<f64>,
    /// w = cf[0] x1 + cf[1] x2.
    cf: [f64; 2],
    /// The state space's own states.
    n: usize,
}

impl DrydenAugmented {
    fn new(ss: &StateSpace, a_f: f64) -> Self {
        let n = ss.states();
        let g = ss.b().ncols() - 1;
        let na = n + 2;
        let mut a = DMatrix::zeros(na, na);
        a.view_mut((0, 0), (n, n)).copy_from(ss.a());
        let bg = ss.b().column(g).into_owned();
        let cf = [1.0, 3f64.sqrt() * a_f];
        for i in 0..n {
            a[(i, n)] = bg[i] * cf[0];
            a[(i, n + 1)] = bg[i] * cf[1];
        }
        a[(n, n + 1)] = 1.0;
        a[(n + 1, n)] = -1.0 / (a_f * a_f);
        a[(n + 1, n + 1)] = -2.0 / a_f;
        let mut b = DVector::zeros(na);
        b[n + 1] = 1.0 / (a_f * a_f);
        DrydenAugmented { a, b, cf, n }
    }

    /// The stationary covariance X of the augmented state for white noise of `intensity`.
    /// The filter's double pole makes the augmented matrix defective: solve by blocks.
    /// X = [[X11, X12], [X12ᵀ, X22]], A = [[A, G], [0, F]], B = [0; b_f]:
    ///   F X22 + X22 Fᵀ + b_f W b_fᵀ = 0          (2×2, by Kronecker)
    ///   A X12 + X12 Fᵀ + G X22 = 0               (Sylvester, by Kronecker, 2n unknowns)
    ///   A X11 + X11 Aᵀ + G X12ᵀ + X12 Gᵀ = 0     (Lyapunov, A diagonalized)
    fn covariance(
        &self,
        ss: &StateSpace,
        intensity: f64,
        speed: f64,
    ) -> Result<DMatrix<f64>, LinalgError> {
        let n = self.n;
        let f = self.a.view((n, n), (2, 2)).into_owned();
        let gm = self.a.view((0, n), (n, 2)).into_owned();
        let bf = self.b.rows(n, 2).into_owned();
        let singular = |what: &str| LinalgError::Singular {
            what: what.into(),
            context: format!("the Dryden Lyapunov equation at U = {speed}"),
        };
        let rhs22 = -(&bf * bf.transpose()) * intensity;
        let x22v = kron_sum(&f, &f)
            .lu()
            .solve(&DVector::from_column_slice(rhs22.as_slice()))
            .ok_or_else(|| singular("filter covariance"))?;
        let x22 = DMatrix::from_column_slice(2, 2, x22v.as_slice());
        let rhs12 = -(&gm * &x22);
        let x12v = kron_sum(ss.a(), &f)
            .lu()
            .solve(&DVector::from_column_slice(rhs12.as_slice()))
            .ok_or_else(|| singular("state-filter cross covariance"))?;
        let x12 = DMatrix::from_column_slice(n, 2, x12v.as_slice());
        let q = &gm * x12.transpose() + &x12 * gm.transpose();
        let (lambda, v) = eigen_real(ss.a(), || format!("the state space at U = {speed}"))?;
        let vinv = v
            .clone()
            .try_inverse()
            .ok_or_else(|| singular("eigenvector"))?;
        let qm = &vinv * to_complex(&q) * vinv.adjoint();
        let mut y = DMatrix::<Complex64>::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                y[(i, j)] = -qm[(i, j)] / (lambda[i] + lambda[j].conj());
            }
        }
        let x11 = (&v * y * v.adjoint()).map(|z| z.re);
        let mut x = DMatrix::zeros(n + 2, n + 2);
        x.view_mut((0, 0), (n, n)).copy_from(&x11);
        x.view_mut((0, n), (n, 2)).copy_from(&x12);
        x.view_mut((n, 0), (2, n)).copy_from(&x12.transpose());
        x.view_mut((n, n), (2, 2)).copy_from(&x22);
        Ok(x)
    }

    /// Ā and N0 of output `o` from the covariance `x` (N0 NaN where the output has a
    /// white-noise feedthrough).
    fn output(&self, ss: &StateSpace, x: &DMatrix<f64>, o: usize, sigma: f64) -> TurbulenceOutput {
        let n = self.n;
        let dg = ss.d().column(ss.b().ncols() - 1);
        let mut c = DVector::zeros(n + 2);
        for s in 0..n {
            c[s] = ss.c()[(o, s)];
        }
        c[n] = dg[o] * self.cf[0];
        c[n + 1] = dg[o] * self.cf[1];
        let var = (c.transpose() * x * &c)[(0, 0)];
        let feedthrough = (c.transpose() * &self.b)[(0, 0)];
        let n0 = if feedthrough.abs() > 1e-12 * c.norm() * self.b.norm() {
            f64::NAN
        } else {
            let ca = self.a.transpose() * &c;
            let var_rate = (ca.transpose() * x * &ca)[(0, 0)];
            (var_rate / var).max(0.0).sqrt() / std::f64::consts::TAU
        };
        TurbulenceOutput::of(ss, o, var.max(0.0).sqrt() / sigma, n0)
    }
}

/// Dryden turbulence through the state space exactly: Ā (and N0 where the output has no
/// white-noise feedthrough, else NaN) from the Lyapunov equation of the model augmented with
/// the Dryden filter.
pub fn dryden_lyapunov(
    ss: &StateSpace,
    speed: f64,
    sigma: f64,
    scale_length: f64,
) -> Result<Vec<TurbulenceOutput>, LinalgError> {
    let a_f = scale_length / speed;
    let augmented = DrydenAugmented::new(ss, a_f);
    let x = augmented.covariance(ss, sigma * sigma * a_f, speed)?;
    Ok(reported(ss)
        .iter()
        .map(|&o| augmented.output(ss, &x, o, sigma))
        .collect())
}

/// What can stop a turbulence analysis.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TurbulenceError {
    #[error("`{field}` = {value}: expected {expected}")]
    InvalidSetting {
        field: String,
        value: String,
        expected: String,
    },
    #[error("rational function fit")]
    Fit(#[from] crate::error::FitError),
    #[error("the linear model")]
    Case(#[from] crate::case::CaseError),
    #[error("state-space model")]
    StateSpace(#[from] crate::error::StateSpaceError),
    #[error(transparent)]
    Linalg(#[from] LinalgError),
    #[error("the closed loop")]
    Control(#[from] crate::control::ControlError),
}

/// A loop closed around a model's actuators for [`analyse_closed_loop`]: the actuators (from
/// the model), the controller and its name (for errors).
#[derive(Debug, Clone, Copy)]
pub struct ClosedLoop<'a> {
    pub actuators: &'a [crate::control::Actuator],
    pub controller: &'a crate::control::Lti,
    pub source_name: &'a str,
}

/// The `gust` report: Ā and N0 of every output by the exact FRF (the answer), the RFA state
/// space, and for Dryden the Lyapunov equation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TurbulenceReport {
    pub model: String,
    pub speed: f64,
    pub spectrum: &'static str,
    pub sigma: f64,
    pub scale_length: f64,
    /// Upper limit of the frequency integrals (rad/s).
    pub cutoff: f64,
    /// By the exact gust FRF.
    pub outputs: Vec<TurbulenceOutput>,
    /// By the RFA state space's gust FRF.
    pub statespace: Vec<TurbulenceOutput>,
    /// Dryden only: by the Lyapunov equation of the state space (N0 `null` where the output has
    /// a direct gust feedthrough: infinite for Dryden).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lyapunov: Option<Vec<TurbulenceOutput>>,
    /// The adaptive quadratures of the exact (None without a gust column) and state-space
    /// routes.
    pub exact_quadrature: Option<Quadrature>,
    pub statespace_quadrature: Quadrature,
    pub rfa_max_rel_error: f64,
    pub gust_fit_max_rel_error: f64,
    /// The state space against p-k ([`crate::case::Trust`]).
    pub trust: crate::case::Trust,
    pub warnings: Vec<String>,
    /// The controller closing the loop (its file), if any: every route is the closed loop's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller: Option<String>,
    /// The PSD `|H_y|²Φ_w` of every output by the exact FRF on [`PSD_PLOT_POINTS`] frequencies
    /// (for plots; per rad/s, output units² per rad/s).
    #[serde(skip)]
    pub psd: Vec<(String, Vec<(f64, f64)>)>,
}

/// Frequencies of the PSD curves of a report.
pub const PSD_PLOT_POINTS: usize = 600;

/// A model's RFA state space at one speed with its gust column (hysteretic damping in modal
/// form), the fits, the eigenvalues, and the fits' warnings with one for an unstable speed
/// (`unstable`: what that means for the analysis) — the common start of the gust analyses.
pub struct GustStateSpace {
    pub fit: crate::rfa::Fit,
    pub gust: crate::rfa::Fit,
    pub ss: StateSpace,
    pub eig: Vec<Complex64>,
    pub warnings: Vec<String>,
    /// The state space against p-k ([`crate::case::Trust`]).
    pub trust: crate::case::Trust,
}

/// [`GustStateSpace`] of `case` at `speed` (its verified linear model, [`crate::case`]); an
/// error for a model without a gust column.
pub fn gust_state_space(
    case: &crate::case::Case,
    speed: f64,
    unstable: &str,
) -> Result<GustStateSpace, TurbulenceError> {
    let system = case.system();
    if !system.has_gust() {
        return Err(TurbulenceError::InvalidSetting {
            field: "model".into(),
            value: system.name().into(),
            expected: "aerodynamics with a gust column (a section, a wing, or aero.gust in a \
                       modal model)"
                .into(),
        });
    }
    let fitted = case.fit(true)?;
    let ss = fitted.state_space(system, speed)?;
    let crate::case::LinearModel {
        fit,
        gust_fit,
        trust,
        ..
    } = fitted;
    let gust = gust_fit.ok_or_else(|| TurbulenceError::InvalidSetting {
        field: "model".into(),
        value: system.name().into(),
        expected: "a gust column that can be fitted".into(),
    })?;
    let eig =
        crate::linalg::eigenvalues_real(ss.a(), || format!("the state space at U = {speed}"))?;
    let mut warnings: Vec<String> = fit
        .report
        .warnings
        .iter()
        .chain(&gust.report.warnings)
        .map(ToString::to_string)
        .chain(trust.warnings.iter().cloned())
        .chain(trust.outside(speed))
        .collect();
    if let Some(z) = eig.iter().find(|z| z.re >= 0.0) {
        warnings.push(format!(
            "the model is unstable at U = {speed} (eigenvalue {:.4} {:+.4}i): {unstable}",
            z.re, z.im
        ));
    }
    Ok(GustStateSpace {
        fit,
        gust,
        ss,
        eig,
        warnings,
        trust,
    })
}

/// Ā and N0 of every output of `case` at `speed` in `spectrum` turbulence, by every route.
pub fn analyse(
    case: &crate::case::Case,
    speed: f64,
    spectrum: Spectrum,
) -> Result<TurbulenceReport, TurbulenceError> {
    analyse_with(case, speed, spectrum, None)
}

/// [`analyse`] of the closed loop: the state space is [`crate::control::closed_state_space`]
/// (outputs the model's, then the actuator positions), the "exact" route the exact
/// aerodynamics' plant ([`exact_plant_frf`]) closed in the frequency domain
/// ([`crate::control::closed_loop_frf`]), and for Dryden the Lyapunov equation of the closed
/// loop's state space. A zero-gain controller gives the open loop's numbers (to round-off: the
/// closed loop's matrix holds the actuators' states too).
pub fn analyse_closed_loop(
    case: &crate::case::Case,
    speed: f64,
    spectrum: Spectrum,
    closed: ClosedLoop<'_>,
) -> Result<TurbulenceReport, TurbulenceError> {
    analyse_with(case, speed, spectrum, Some(closed))
}

/// The settings a turbulence analysis refuses: a speed, σ and scale length that are not
/// finite and positive.
fn check_settings(speed: f64, spectrum: &Spectrum) -> Result<(), TurbulenceError> {
    let invalid = |field: &str, value: f64, expected: &str| TurbulenceError::InvalidSetting {
        field: field.into(),
        value: format!("{value:?}"),
        expected: expected.into(),
    };
    if !(speed.is_finite() && speed > 0.0) {
        return Err(invalid(
            "speed",
            speed,
            "a finite airspeed > 0 (model units)",
        ));
    }
    if !(spectrum.sigma().is_finite() && spectrum.sigma() > 0.0) {
        return Err(invalid(
            "sigma",
            spectrum.sigma(),
            "a finite RMS gust velocity > 0",
        ));
    }
    if !(spectrum.scale_length().is_finite() && spectrum.scale_length() > 0.0) {
        return Err(invalid(
            "scale_length",
            spectrum.scale_length(),
            "a finite turbulence scale length > 0 (model length units; CS-25: 762 m)",
        ));
    }
    Ok(())
}

const UNSTABLE: &str =
    "a random response has no steady state; the numbers below are not meaningful";

/// The state space the routes analyse: the open loop's, or the loop closed by `closed`, whose
/// stability then replaces the open loop's in `warnings` (`eig`: the open loop's eigenvalues).
fn analysed_state_space(
    open_ss: &StateSpace,
    closed: Option<ClosedLoop<'_>>,
    eig: &[Complex64],
    speed: f64,
    warnings: &mut Vec<String>,
) -> Result<StateSpace, TurbulenceError> {
    let Some(l) = closed else {
        return Ok(open_ss.clone());
    };
    let ss = crate::control::closed_state_space(open_ss, l.actuators, l.controller, l.source_name)?;
    // What matters is the closed loop's stability, not the open loop's.
    if eig.iter().any(|z| z.re >= 0.0) {
        warnings.pop();
    }
    let closed_eig =
        crate::linalg::eigenvalues_real(ss.a(), || format!("the closed loop at U = {speed}"))?;
    if let Some(z) = closed_eig.iter().find(|z| z.re >= 0.0) {
        warnings.push(format!(
            "the closed loop is unstable at U = {speed} (eigenvalue {:.4} {:+.4}i): {UNSTABLE}",
            z.re, z.im
        ));
    }
    Ok(ss)
}

/// A warning for each route whose quadrature stopped short of its tolerance.
fn quadrature_warnings(
    exact: Option<Quadrature>,
    statespace: Quadrature,
    warnings: &mut Vec<String>,
) {
    for (route, q) in [("exact", exact), ("state-space", Some(statespace))] {
        if let Some(q) = q.filter(|q| q.achieved > q.rtol) {
            warnings.push(format!(
                "the {route} quadrature stopped at {} panels with an estimated relative error of \
                 {:.1e} (asked {:.0e})",
                q.panels, q.achieved, q.rtol
            ));
        }
    }
}

/// The PSD `|H_y|²Φ_w` of every reported output of `ss` on [`PSD_PLOT_POINTS`] frequencies
/// spanning `grid`, by the exact gust FRF `gust_frf`.
#[allow(clippy::type_complexity)]
fn psd_curves(
    ss: &StateSpace,
    grid: &FrequencyGrid,
    spectrum: &Spectrum,
    speed: f64,
    gust_frf: &dyn Fn(f64) -> Result<Option<DVector<Complex64>>, TurbulenceError>,
) -> Result<Vec<(String, Vec<(f64, f64)>)>, TurbulenceError> {
    let plot_grid = FrequencyGrid::log(
        grid.omega[1],
        grid.omega[grid.omega.len() - 1],
        PSD_PLOT_POINTS,
    );
    let mut psd: Vec<(String, Vec<(f64, f64)>)> = reported(ss)
        .iter()
        .map(|&o| {
            (
                ss.outputs()[o].name.clone(),
                Vec::with_capacity(PSD_PLOT_POINTS),
            )
        })
        .collect();
    for &w in &plot_grid.omega[1..] {
        if let Some(h) = gust_frf(w)? {
            for (curve, v) in psd.iter_mut().zip(h.iter()) {
                curve.1.push((w, v.norm_sqr() * spectrum.phi(w, speed)));
            }
        }
    }
    Ok(psd)
}

/// Ā and N0 of every reported output by the exact gust FRF `gust_frf` (none without a gust
/// column), with the adaptive quadrature's record.
#[allow(clippy::type_complexity)]
fn exact_route(
    ss: &StateSpace,
    ends: &[f64],
    spectrum: &Spectrum,
    speed: f64,
    gust_frf: &dyn Fn(f64) -> Result<Option<DVector<Complex64>>, TurbulenceError>,
) -> Result<(Vec<TurbulenceOutput>, Option<Quadrature>), TurbulenceError> {
    let mut h2 = |w: f64| -> Result<Option<Vec<f64>>, TurbulenceError> {
        Ok(gust_frf(w)?.map(|h| h.iter().map(|v| v.norm_sqr()).collect()))
    };
    Ok(
        match adaptive_moments(ends, spectrum, speed, QUADRATURE_RTOL, &mut h2)? {
            Some((m0, m2, q)) => (outputs_from(ss, &m0, &m2, spectrum.sigma()), Some(q)),
            None => (Vec::new(), None),
        },
    )
}

fn analyse_with(
    case: &crate::case::Case,
    speed: f64,
    spectrum: Spectrum,
    closed: Option<ClosedLoop<'_>>,
) -> Result<TurbulenceReport, TurbulenceError> {
    check_settings(speed, &spectrum)?;
    let system = case.system();
    let GustStateSpace {
        fit,
        gust,
        ss: open_ss,
        mut warnings,
        trust,
        eig,
    } = gust_state_space(case, speed, UNSTABLE)?;
    let ss = analysed_state_space(&open_ss, closed, &eig, speed, &mut warnings)?;
    let rows = reported(&ss);
    // The exact gust FRF of the reported outputs, open or closed loop.
    let gust_frf = |w: f64| -> Result<Option<DVector<Complex64>>, TurbulenceError> {
        let Some(l) = closed else {
            return Ok(exact_gust_frf(system, speed, w)?);
        };
        let Some(p) = exact_plant_frf(system, speed, w)? else {
            return Ok(None);
        };
        let outputs: Vec<String> = open_ss.outputs().iter().map(|o| o.name.clone()).collect();
        let y = crate::control::closed_loop_frf(
            &p,
            (open_ss.input_names(), &outputs),
            l.actuators,
            l.controller,
            l.source_name,
            w,
        )?;
        let g = y.ncols() - 1;
        Ok(Some(DVector::from_iterator(
            rows.len(),
            rows.iter().map(|&r| y[(r, g)]),
        )))
    };
    let grid = FrequencyGrid::for_system(system, speed, spectrum.scale_length())?;
    let ends = panel_ends(system, &ss, speed, spectrum.scale_length())?;
    let (outputs, exact_quadrature) = exact_route(&ss, &ends, &spectrum, speed, &gust_frf)?;
    let (statespace, statespace_quadrature) =
        statespace_response_adaptive(system, &ss, speed, &spectrum, QUADRATURE_RTOL)?;
    quadrature_warnings(exact_quadrature, statespace_quadrature, &mut warnings);
    let lyapunov = match spectrum {
        Spectrum::Dryden {
            sigma,
            scale_length,
        } => Some(dryden_lyapunov(&ss, speed, sigma, scale_length)?),
        Spectrum::VonKarman { .. } => None,
    };
    let psd = psd_curves(&ss, &grid, &spectrum, speed, &gust_frf)?;
    Ok(TurbulenceReport {
        psd,
        model: system.name().to_string(),
        speed,
        spectrum: spectrum.name(),
        sigma: spectrum.sigma(),
        scale_length: spectrum.scale_length(),
        cutoff: grid.omega.last().copied().unwrap_or(0.0),
        outputs,
        statespace,
        lyapunov,
        exact_quadrature,
        statespace_quadrature,
        rfa_max_rel_error: fit.report.max_rel_error,
        gust_fit_max_rel_error: gust.report.max_rel_error,
        trust,
        warnings,
        controller: closed.map(|l| l.source_name.to_string()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both spectra integrate to σ² over Ω (the definition of σ); von Kármán's tail ∝ Ω^(-5/3)
    /// is integrated analytically beyond the grid.
    #[test]
    fn spectra_integrate_to_sigma_squared() {
        for s in [
            Spectrum::Dryden {
                sigma: 2.0,
                scale_length: 762.0,
            },
            Spectrum::VonKarman {
                sigma: 2.0,
                scale_length: 762.0,
            },
        ] {
            let (lo, hi, n) = (1e-9f64, 1e3f64, 200_000);
            let mut sum = 0.0;
            let mut prev = (0.0, s.phi_spatial(0.0));
            for i in 0..=n {
                let w = (lo.ln() + (hi.ln() - lo.ln()) * i as f64 / n as f64).exp();
                let f = s.phi_spatial(w);
                sum += 0.5 * (prev.1 + f) * (w - prev.0);
                prev = (w, f);
            }
            // tail: Φ ≈ c Ω^-p beyond hi, ∫ = Φ(hi) hi/(p − 1)
            let p = match s {
                Spectrum::Dryden { .. } => 2.0,
                Spectrum::VonKarman { .. } => 5.0 / 3.0,
            };
            sum += s.phi_spatial(hi) * hi / (p - 1.0);
            assert!((sum / 4.0 - 1.0).abs() < 1e-4, "{}: {sum}", s.name());
        }
    }
}
