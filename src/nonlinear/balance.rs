//! Harmonic balance with one harmonic (the describing function) for one odd nonlinearity, and
//! for several ([`solve_several`], [`refine_several`]).
//!
//! With `y = A sin ωt`, the first harmonic of the restoring force `g(y)` is `N(A)·y`, the
//! describing function
//!
//! ```text
//! N(A) = (1/(πA)) ∫₀^{2π} g(A sin θ) sin θ dθ = (4/(πA)) ∫₀^{π/2} g(A sin θ) sin θ dθ
//! ```
//!
//! (odd g), exact here: `k (l + ¾ c₃A² + ⅝ c₅A⁴)` for a polynomial, and segment by segment
//! (`∫ (sA sin²θ + o sin θ) dθ` between the angles of the breakpoints) for a piecewise-linear
//! law; a freeplay of gap δ gives `k (1 − (2/π)(asin(δ/A) + (δ/A)√(1 − δ²/A²)))`. The
//! feedback `k y − g(y)` is then `(k − N(A)) y`, a linear system `A + b (k − N(A)) cᵀ`; a limit
//! cycle of amplitude A is where its least stable oscillatory eigenvalue `σ(A) + iω(A)` is on
//! the imaginary axis. Roots of σ over a logarithmic grid of amplitudes are bracketed and
//! bisected; a root is a stable limit cycle when σ falls through zero as A grows (a larger
//! cycle decays back to it, a smaller one grows).
//!
//! ## References
//! - A. Gelb, W. E. Vander Velde, *Multiple-Input Describing Functions and Nonlinear System
//!   Design*, McGraw-Hill, 1968, ch. 2.
//! - B. H. K. Lee, S. J. Price, Y. S. Wong, Prog. Aerospace Sci. 35 (1999) 205–334, §4
//!   (harmonic balance of the cubic-pitch section).

use nalgebra::DMatrix;
use num_complex::Complex64;
use serde::Serialize;

use super::{invalid, Feedback, ForceLaw, NonlinearError};
use crate::statespace::StateSpace;

/// Relative oddness defect `|g(y) + g(−y)|/|g(y)|` above which a law is not odd.
const ODD_RTOL: f64 = 1e-12;
/// Bisection of an amplitude root, relative.
const AMPLITUDE_RTOL: f64 = 1e-12;

/// The describing function N(A) of `law` for a spring of stiffness `k`, `A > 0`.
pub fn describing_function(law: &ForceLaw, k: f64, a: f64) -> f64 {
    if let ForceLaw::Polynomial {
        linear,
        cubic,
        quintic,
    } = law
    {
        return k * (linear + 0.75 * cubic * a * a + 0.625 * quintic * a.powi(4));
    }
    let Some(s) = law.segments(k) else {
        return f64::NAN;
    };
    // Angles of the breakpoints in (0, A), then the segments between them.
    let mut angles = vec![0.0];
    angles.extend(
        s.breakpoints
            .iter()
            .filter(|&&b| b > 0.0 && b < a)
            .map(|b| (b / a).asin()),
    );
    angles.push(std::f64::consts::FRAC_PI_2);
    let prim = |slope: f64, off: f64, th: f64| {
        slope * a * (0.5 * th - 0.25 * (2.0 * th).sin()) - off * th.cos()
    };
    let mut total = 0.0;
    for w in angles.windows(2) {
        let mid = a * (0.5 * (w[0] + w[1])).sin();
        let j = s.segment(mid);
        total += prim(s.slope[j], s.intercept[j], w[1]) - prim(s.slope[j], s.intercept[j], w[0]);
    }
    4.0 / (std::f64::consts::PI * a) * total
}

/// Whether `law` is odd (`g(−y) = −g(y)`), which one-harmonic balance about y = 0 needs.
pub fn is_odd(law: &ForceLaw, k: f64) -> bool {
    match law {
        ForceLaw::Polynomial { .. } => true,
        other => other.segments(k).is_some_and(|s| {
            let mut probes: Vec<f64> = s.breakpoints.iter().map(|b| b.abs()).collect();
            let top = probes.iter().copied().fold(1.0, f64::max);
            probes.extend([0.5 * top, 2.0 * top]);
            probes.iter().all(|&y| {
                let (p, m) = (s.force(y), s.force(-y));
                (p + m).abs() <= ODD_RTOL * p.abs().max(k * y.abs())
            })
        }),
    }
}

/// A one-harmonic limit cycle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HarmonicSolution {
    /// Amplitude of the nonlinear coordinate (first harmonic).
    pub amplitude: f64,
    /// ω (rad/s) of the cycle.
    pub omega: f64,
    /// A stable limit cycle (σ falls through zero as A grows).
    pub stable: bool,
    /// N(A)/k at the cycle.
    pub relative_stiffness: f64,
    /// First-harmonic amplitude of every output, `(name, amplitude)`.
    pub outputs: Vec<(String, f64)>,
}

/// The amplitudes in `[a_min, a_max]` where `re(a)` (the growth rate of the equivalent linear
/// system's critical root) changes sign, on `points` logarithmically spaced amplitudes, each
/// bisected to [`AMPLITUDE_RTOL`], with the sign of `re` below it (positive: the cycle there is
/// stable).
fn sign_changes(
    (a_min, a_max, points): (f64, f64, usize),
    re: impl Fn(f64) -> Result<f64, NonlinearError>,
) -> Result<Vec<(f64, f64)>, NonlinearError> {
    if !(a_min.is_finite() && a_min > 0.0 && a_max.is_finite() && a_max > a_min && points >= 2) {
        return Err(invalid(
            "amplitudes",
            format!("{a_min}..{a_max} in {points}"),
            "0 < a_min < a_max, finite, at least 2 points",
        ));
    }
    let grid: Vec<f64> = (0..points)
        .map(|i| a_min * (a_max / a_min).powf(i as f64 / (points - 1) as f64))
        .collect();
    let sig: Vec<f64> = grid.iter().map(|&a| re(a)).collect::<Result<_, _>>()?;
    let mut out = Vec::new();
    for i in 1..points {
        if sig[i - 1] == 0.0 || sig[i - 1].signum() == sig[i].signum() {
            continue;
        }
        let (mut lo, mut hi, slo) = (grid[i - 1], grid[i], sig[i - 1]);
        while hi - lo > AMPLITUDE_RTOL * hi {
            let mid = 0.5 * (lo + hi);
            if re(mid)?.signum() == slo.signum() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        out.push((0.5 * (lo + hi), slo));
    }
    Ok(out)
}

/// The least stable oscillatory eigenvalue of the equivalent linear system at amplitude `a`.
fn critical(ss: &StateSpace, f: &Feedback, a: f64) -> Result<Complex64, NonlinearError> {
    let nl = &f.nonlinearity;
    let gain = nl.stiffness - describing_function(&nl.law, nl.stiffness, a);
    let mut m = ss.a().clone();
    m.ger(gain, &f.b, &f.c, 1.0);
    let eig = crate::linalg::eigenvalues_real(&m, || format!("harmonic balance at A = {a}"))
        .map_err(|e| invalid("amplitude", a.to_string(), e.to_string()))?;
    eig.into_iter()
        .filter(|&z| crate::roots::is_upper_oscillatory(z))
        .max_by(|p, q| p.re.total_cmp(&q.re))
        .ok_or_else(|| invalid("amplitude", a.to_string(), "an oscillatory eigenvalue"))
}

/// Every one-harmonic limit cycle of `ss` with the one nonlinearity `f` whose amplitude lies
/// in `[a_min, a_max]`, searched on `points` logarithmically spaced amplitudes.
pub fn solve(
    ss: &StateSpace,
    f: &Feedback,
    a_min: f64,
    a_max: f64,
    points: usize,
) -> Result<Vec<HarmonicSolution>, NonlinearError> {
    let nl = &f.nonlinearity;
    if !is_odd(&nl.law, nl.stiffness) {
        return Err(invalid(
            "law",
            nl.law.kind(),
            "an odd restoring force (g(-y) = -g(y): no offset, symmetric breakpoints and \
             table) for one-harmonic balance about y = 0",
        ));
    }
    let mut out = Vec::new();
    for (a, slo) in sign_changes((a_min, a_max, points), |a| Ok(critical(ss, f, a)?.re))? {
        let z = critical(ss, f, a)?;
        let v = null_mode(&equivalent(ss, std::slice::from_ref(f), &[a]), z.im);
        let outputs = mode_outputs(ss, std::slice::from_ref(f), &[a], &v);
        out.push(HarmonicSolution {
            amplitude: a,
            omega: z.im,
            stable: slo > 0.0,
            relative_stiffness: describing_function(&nl.law, nl.stiffness, a) / nl.stiffness,
            outputs,
        });
    }
    Ok(out)
}

/// Samples of a period in [`refine`]'s Fourier coefficients (of the odd harmonics up to 9:
/// 64 resolve them without aliasing up to the 55th).
const SAMPLES_PER_PERIOD: usize = 64;
/// Newton's iteration of [`refine`] stops at this relative residual.
const REFINE_RTOL: f64 = 1e-11;
/// Newton steps [`refine`] and [`refine_several`] take before they give up
/// ([`RefineStop::IterationLimit`]).
pub const REFINE_MAX_ITERATIONS: usize = 50;

/// Why a harmonic-balance Newton iteration ([`refine`], [`refine_several`]) found no cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[non_exhaustive]
pub enum RefineStop {
    /// The residual was still `residual` (relative to the start's amplitude) after
    /// [`REFINE_MAX_ITERATIONS`] steps.
    IterationLimit { residual: f64 },
    /// The residual could not be evaluated at step `iteration`: `(ihωI − A)` is singular at a
    /// harmonic, or the residual is not finite.
    SingularResponse { iteration: usize },
    /// The finite-difference Jacobian is singular at step `iteration`.
    SingularJacobian { iteration: usize },
    /// The start has no nonlinearity, or not one amplitude and phase per nonlinearity.
    MismatchedStart,
}

impl std::fmt::Display for RefineStop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RefineStop::IterationLimit { residual } => write!(
                f,
                "the harmonic balance's Newton iteration stopped at its budget of \
                 {REFINE_MAX_ITERATIONS} steps with a relative residual of {residual:.2e} \
                 (> {REFINE_RTOL:.0e})"
            ),
            RefineStop::SingularResponse { iteration } => write!(
                f,
                "the harmonic-balance residual could not be evaluated at Newton step {iteration} \
                 (a singular frequency response at a harmonic)"
            ),
            RefineStop::SingularJacobian { iteration } => write!(
                f,
                "the harmonic balance's Jacobian is singular at Newton step {iteration}"
            ),
            RefineStop::MismatchedStart => f.write_str(
                "the harmonic balance's start has no nonlinearity, or not one amplitude and phase \
                 per nonlinearity",
            ),
        }
    }
}

/// A limit cycle with several harmonics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MultiHarmonic {
    /// First-harmonic amplitude of the coordinate.
    pub amplitude: f64,
    pub omega: f64,
    /// Largest |y| over the reconstructed period.
    pub peak: f64,
    /// `|Y_h|` of the odd harmonics 1, 3, 5, …
    pub harmonics: Vec<f64>,
    pub iterations: usize,
}

/// `G(iω) = c (iωI − A)⁻¹ b`: the coordinate's response to the fed-back force.
fn transfer(ss: &StateSpace, f: &Feedback, omega: f64) -> Option<Complex64> {
    let n = ss.states();
    let t = shifted(ss.a(), omega);
    let b = nalgebra::DVector::from_iterator(n, f.b.iter().map(|x| Complex64::new(*x, 0.0)));
    let z = t.lu().solve(&b)?;
    Some(f.c.iter().zip(z.iter()).map(|(c, x)| x * *c).sum())
}

/// The harmonic-balance residual of `p = [A, ω, Re Y₃, Im Y₃, …]`: `Y_h − G(ihω) Φ_h` for the
/// odd harmonics (y = Re Σ Y_h e^{ihωt}, Y₁ = A real fixes the phase; Φ_h the Fourier
/// coefficients of φ(y(t)) on [`SAMPLES_PER_PERIOD`] points).
fn residual(ss: &StateSpace, f: &Feedback, p: &[f64]) -> Option<Vec<f64>> {
    let h_count = p.len() / 2;
    let omega = p[1];
    let y_h = |h: usize| {
        if h == 0 {
            Complex64::new(p[0], 0.0)
        } else {
            Complex64::new(p[2 * h], p[2 * h + 1])
        }
    };
    let n = SAMPLES_PER_PERIOD;
    let phase = |j: usize, order: usize| {
        Complex64::from_polar(
            1.0,
            2.0 * std::f64::consts::PI * (order * j) as f64 / n as f64,
        )
    };
    let phi: Vec<f64> = (0..n)
        .map(|j| {
            let y: f64 = (0..h_count)
                .map(|h| (y_h(h) * phase(j, 2 * h + 1)).re)
                .sum();
            f.nonlinearity.feedback(y)
        })
        .collect();
    let mut out = Vec::with_capacity(p.len());
    for h in 0..h_count {
        let order = 2 * h + 1;
        let coef: Complex64 = phi
            .iter()
            .enumerate()
            .map(|(j, v)| phase(j, order).conj() * *v)
            .sum::<Complex64>()
            * (2.0 / n as f64);
        let r = y_h(h) - transfer(ss, f, order as f64 * omega)? * coef;
        out.push(r.re);
        out.push(r.im);
    }
    Some(out)
}

/// Refines a one-harmonic limit cycle with the odd harmonics up to `2·harmonics − 1` by
/// Newton's method on the harmonic-balance residual (a finite-difference Jacobian), from the
/// one-harmonic `start`; `Err` says why the iteration found no cycle.
pub fn refine(
    ss: &StateSpace,
    f: &Feedback,
    start: &HarmonicSolution,
    harmonics: usize,
) -> Result<MultiHarmonic, RefineStop> {
    let m = 2 * harmonics.max(1);
    let mut p = vec![0.0; m];
    p[0] = start.amplitude;
    p[1] = start.omega;
    let scale = start.amplitude;
    let mut norm = f64::INFINITY;
    for it in 0..REFINE_MAX_ITERATIONS {
        let r = residual(ss, f, &p).ok_or(RefineStop::SingularResponse { iteration: it })?;
        norm = r.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm <= REFINE_RTOL * scale {
            let harm: Vec<f64> = (0..harmonics)
                .map(|h| {
                    if h == 0 {
                        p[0].abs()
                    } else {
                        p[2 * h].hypot(p[2 * h + 1])
                    }
                })
                .collect();
            let peak = (0..720)
                .map(|j| {
                    let th = 2.0 * std::f64::consts::PI * j as f64 / 720.0;
                    let mut y = p[0] * th.cos();
                    for h in 1..harmonics {
                        let z = Complex64::new(p[2 * h], p[2 * h + 1])
                            * Complex64::from_polar(1.0, (2 * h + 1) as f64 * th);
                        y += z.re;
                    }
                    y.abs()
                })
                .fold(0.0, f64::max);
            return Ok(MultiHarmonic {
                amplitude: p[0].abs(),
                omega: p[1],
                peak,
                harmonics: harm,
                iterations: it,
            });
        }
        newton_step(&mut p, r, scale, |q| residual(ss, f, q), it)?;
    }
    Err(RefineStop::IterationLimit {
        residual: norm / scale,
    })
}

/// One Newton step `p ← p − J⁻¹ r` on the harmonic-balance unknowns (`p[1]` the frequency), the
/// Jacobian by forward differences of `residual` (steps 1e-7 of `scale`, or of the frequency);
/// `Err` when a residual or the solve of step `iteration` fails.
fn newton_step(
    p: &mut [f64],
    r: Vec<f64>,
    scale: f64,
    residual: impl Fn(&[f64]) -> Option<Vec<f64>>,
    iteration: usize,
) -> Result<(), RefineStop> {
    let m = p.len();
    let mut jac = DMatrix::<f64>::zeros(m, m);
    for k in 0..m {
        let step = 1e-7 * if k == 1 { p[1].abs() } else { scale };
        let mut q = p.to_vec();
        q[k] += step;
        let rq = residual(&q).ok_or(RefineStop::SingularResponse { iteration })?;
        for i in 0..m {
            jac[(i, k)] = (rq[i] - r[i]) / step;
        }
    }
    let dp = jac
        .lu()
        .solve(&nalgebra::DVector::from_vec(r))
        .ok_or(RefineStop::SingularJacobian { iteration })?;
    for k in 0..m {
        p[k] -= dp[k];
    }
    Ok(())
}

// ---- several nonlinearities ------------------------------------------------------------------

/// A one-harmonic limit cycle of several nonlinearities: `y_i = Re(Y_i e^{iωt})`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeveralSolution {
    /// `|Y_i|`, the first-harmonic amplitude of each nonlinearity's coordinate.
    pub amplitudes: Vec<f64>,
    /// `arg(Y_i / Y_0)` (rad): each coordinate's phase against the first's.
    pub phases: Vec<f64>,
    pub omega: f64,
    /// σ falls through zero as the first amplitude grows (as [`HarmonicSolution::stable`]).
    pub stable: bool,
    /// First-harmonic amplitude of every output, `(name, amplitude)` (as
    /// [`HarmonicSolution::outputs`]).
    pub outputs: Vec<(String, f64)>,
}

/// The fixed point of the amplitudes converges to this, relative (the mode's ratios from the
/// SVD null vector are good to about 1e-12 of the largest entry; measured changes of 1.6e-12
/// between sweeps of a converged point at large amplitudes).
const SEVERAL_RTOL: f64 = 1e-10;
/// At most this many fixed-point sweeps per amplitude.
const SEVERAL_SWEEPS: usize = 400;
/// Each sweep moves the amplitudes this fraction of the way to the mode's.
const SEVERAL_RELAXATION: f64 = 0.5;

/// The equivalent linear system `A + Σ b_i (k_i − N_i(a_i)) c_iᵀ`.
pub(crate) fn equivalent(ss: &StateSpace, fbs: &[Feedback], amps: &[f64]) -> DMatrix<f64> {
    let mut m = ss.a().clone();
    for (f, &a) in fbs.iter().zip(amps) {
        let nl = &f.nonlinearity;
        let gain = nl.stiffness - describing_function(&nl.law, nl.stiffness, a);
        m.ger(gain, &f.b, &f.c, 1.0);
    }
    m
}

/// The least stable oscillatory eigenvalue of `m` and its eigenvector.
fn critical_mode(
    m: &DMatrix<f64>,
    what: impl Fn() -> String,
) -> Result<(Complex64, Vec<Complex64>), NonlinearError> {
    let eig = crate::linalg::eigenvalues_real(m, &what)
        .map_err(|e| invalid("amplitude", what(), e.to_string()))?;
    let z = eig
        .into_iter()
        .filter(|&z| crate::roots::is_upper_oscillatory(z))
        .max_by(|p, q| p.re.total_cmp(&q.re))
        .ok_or_else(|| invalid("amplitude", what(), "an oscillatory eigenvalue"))?;
    Ok((z, null_mode(m, z.im)))
}

/// The eigenvector of `m` at the eigenvalue `iω` (the null vector of `iωI − m`).
pub(crate) fn null_mode(m: &DMatrix<f64>, omega: f64) -> Vec<Complex64> {
    crate::statespace::null_vector(shifted(m, omega))
}

/// `iωI − m`, complex: the one matrix behind the transfers and the null mode.
fn shifted(m: &DMatrix<f64>, omega: f64) -> DMatrix<Complex64> {
    let n = m.nrows();
    DMatrix::from_fn(n, n, |r, c| {
        let d = if r == c {
            Complex64::new(0.0, omega)
        } else {
            Complex64::new(0.0, 0.0)
        };
        d - Complex64::new(m[(r, c)], 0.0)
    })
}

/// The first-harmonic amplitude of every output of the mode `v` of the equivalent system
/// (nonlinearities `fbs` at the amplitudes `amps`), scaled so that the first coordinate's is
/// `amps[0]`: `y = C v + Σ_i (k_i − N_i(a_i)) d_i (c_i v)`.
fn mode_outputs(
    ss: &StateSpace,
    fbs: &[Feedback],
    amps: &[f64],
    v: &[Complex64],
) -> Vec<(String, f64)> {
    let read = |f: &Feedback| -> Complex64 { f.c.iter().zip(v).map(|(c, x)| x * *c).sum() };
    let scale = amps[0] / read(&fbs[0]).norm().max(f64::MIN_POSITIVE);
    let fed: Vec<(f64, Complex64)> = fbs
        .iter()
        .zip(amps)
        .map(|(f, &a)| {
            let nl = &f.nonlinearity;
            let gain = nl.stiffness - describing_function(&nl.law, nl.stiffness, a);
            (gain, read(f))
        })
        .collect();
    ss.outputs()
        .iter()
        .enumerate()
        .map(|(r, s)| {
            let cx: Complex64 = ss.c().row(r).iter().zip(v).map(|(c, x)| x * *c).sum();
            let y = fbs
                .iter()
                .zip(&fed)
                .fold(cx, |y, (f, (gain, cv))| y + cv * (gain * f.d[r]));
            (s.name.clone(), y.norm() * scale)
        })
        .collect()
}

/// With the first coordinate's amplitude `a0`: the other amplitudes and phases as the
/// critical mode of the equivalent system distributes them, found by fixed-point iteration
/// (each sweep sets `|Y_i| = a0 |c_i v| / |c_0 v|` from the mode v of the system with the
/// last amplitudes), and that mode's eigenvalue.
fn several_critical(
    ss: &StateSpace,
    fbs: &[Feedback],
    a0: f64,
) -> Result<(Complex64, Vec<f64>, Vec<f64>), NonlinearError> {
    let read = |v: &[Complex64], f: &Feedback| -> Complex64 {
        f.c.iter().zip(v.iter()).map(|(c, x)| x * *c).sum()
    };
    let what = || format!("harmonic balance at A = {a0}");
    // Start with every coordinate at the same fraction of its law's scale as the first.
    let scale = |f: &Feedback| f.nonlinearity.law.scale().unwrap_or(1.0);
    let amps0 = a0 / scale(&fbs[0]);
    let mut amps: Vec<f64> = fbs.iter().map(|f| amps0 * scale(f)).collect();
    amps[0] = a0;
    for _ in 0..SEVERAL_SWEEPS {
        let (z, v) = critical_mode(&equivalent(ss, fbs, &amps), what)?;
        let y0 = read(&v, &fbs[0]);
        if y0.norm() == 0.0 {
            return Err(invalid(
                "amplitude",
                what(),
                "a mode that moves the first coordinate",
            ));
        }
        // The first stays a0 exactly (its ratio to itself rounds).
        let next: Vec<f64> = fbs
            .iter()
            .enumerate()
            .map(|(i, f)| {
                if i == 0 {
                    a0
                } else {
                    a0 * read(&v, f).norm() / y0.norm()
                }
            })
            .collect();
        let change = next
            .iter()
            .zip(&amps)
            .map(|(n, a)| (n - a).abs() / n.abs().max(f64::MIN_POSITIVE))
            .fold(0.0, f64::max);
        if change <= SEVERAL_RTOL {
            amps = next;
            let phases = fbs.iter().map(|f| (read(&v, f) / y0).arg()).collect();
            return Ok((z, amps, phases));
        }
        // Relaxed: the plain map overshoots where a law stiffens fast with its amplitude.
        for (a, n) in amps.iter_mut().zip(&next) {
            *a = SEVERAL_RELAXATION * n + (1.0 - SEVERAL_RELAXATION) * *a;
        }
    }
    Err(invalid(
        "amplitude",
        what(),
        format!("amplitudes of the other coordinates converging within {SEVERAL_SWEEPS} sweeps"),
    ))
}

/// Every one-harmonic limit cycle of `ss` with the nonlinearities `fbs` (each odd) whose first
/// coordinate's amplitude lies in `[a_min, a_max]` (on `points` logarithmically spaced
/// amplitudes): the equivalent system `A + Σ b_i (k_i − N_i(A_i)) c_iᵀ` with its critical
/// eigenvalue on the imaginary axis, the other amplitudes `A_i` those of its mode (a fixed
/// point). One nonlinearity is [`solve`].
///
/// ## References
/// - A. Gelb, W. E. Vander Velde, *Multiple-Input Describing Functions and Nonlinear System
///   Design*, McGraw-Hill, 1968, ch. 5 (several nonlinearities, sinusoidal inputs of one
///   frequency).
pub fn solve_several(
    ss: &StateSpace,
    fbs: &[Feedback],
    a_min: f64,
    a_max: f64,
    points: usize,
) -> Result<Vec<SeveralSolution>, NonlinearError> {
    if fbs.is_empty() {
        return Err(invalid("nonlinear", "none", "at least one nonlinearity"));
    }
    for f in fbs {
        let nl = &f.nonlinearity;
        if !is_odd(&nl.law, nl.stiffness) {
            return Err(invalid(
                "law",
                format!("{} ({})", nl.law.kind(), nl.coordinate),
                "odd restoring forces (g(-y) = -g(y)) for one-harmonic balance about y = 0",
            ));
        }
    }
    let mut out = Vec::new();
    let re = |a: f64| Ok(several_critical(ss, fbs, a)?.0.re);
    for (a, slo) in sign_changes((a_min, a_max, points), re)? {
        let (z, amplitudes, phases) = several_critical(ss, fbs, a)?;
        let v = null_mode(&equivalent(ss, fbs, &amplitudes), z.im);
        let outputs = mode_outputs(ss, fbs, &amplitudes, &v);
        out.push(SeveralSolution {
            amplitudes,
            phases,
            omega: z.im,
            stable: slo > 0.0,
            outputs,
        });
    }
    Ok(out)
}

/// `G_ij(iω) = c_i (iωI − A)⁻¹ b_j` for every pair.
fn transfers(ss: &StateSpace, fbs: &[Feedback], omega: f64) -> Option<DMatrix<Complex64>> {
    let n = ss.states();
    let t = shifted(ss.a(), omega);
    let lu = t.lu();
    let mut g = DMatrix::zeros(fbs.len(), fbs.len());
    for (j, fj) in fbs.iter().enumerate() {
        let b = nalgebra::DVector::from_iterator(n, fj.b.iter().map(|x| Complex64::new(*x, 0.0)));
        let z = lu.solve(&b)?;
        for (i, fi) in fbs.iter().enumerate() {
            g[(i, j)] = fi.c.iter().zip(z.iter()).map(|(c, x)| x * *c).sum();
        }
    }
    Some(g)
}

/// The harmonics `Y[i][h]` (coordinate i, odd harmonic 2h + 1) of the parameters of
/// [`residual_several`]: `p = [Y₀₀ (real: the phase), ω, Re, Im of every other Y]`.
fn unpack(p: &[f64], m: usize, harmonics: usize) -> Vec<Vec<Complex64>> {
    (0..m)
        .map(|i| {
            (0..harmonics)
                .map(|h| {
                    if i == 0 && h == 0 {
                        Complex64::new(p[0], 0.0)
                    } else {
                        let k = 2 * (i * harmonics + h);
                        Complex64::new(p[k], p[k + 1])
                    }
                })
                .collect()
        })
        .collect()
}

/// `Y_ih − Σ_j G_ij(i(2h+1)ω) Φ_jh` for every coordinate and odd harmonic (Φ_jh the Fourier
/// coefficients of φ_j(y_j(t)) on [`SAMPLES_PER_PERIOD`] points).
// The indices (coordinate i, harmonic h) address Y, G, Φ and the residual together.
#[allow(clippy::needless_range_loop)]
fn residual_several(
    fbs: &[Feedback],
    ss: &StateSpace,
    p: &[f64],
    harmonics: usize,
) -> Option<Vec<f64>> {
    let m = fbs.len();
    let omega = p[1];
    let y = unpack(p, m, harmonics);
    let n = SAMPLES_PER_PERIOD;
    let phase = |j: usize, order: usize| {
        Complex64::from_polar(
            1.0,
            2.0 * std::f64::consts::PI * (order * j) as f64 / n as f64,
        )
    };
    let phi: Vec<Vec<f64>> = (0..m)
        .map(|i| {
            (0..n)
                .map(|j| {
                    let yi: f64 = (0..harmonics)
                        .map(|h| (y[i][h] * phase(j, 2 * h + 1)).re)
                        .sum();
                    fbs[i].nonlinearity.feedback(yi)
                })
                .collect()
        })
        .collect();
    let mut out = vec![0.0; 2 * m * harmonics];
    for h in 0..harmonics {
        let order = 2 * h + 1;
        let coef: Vec<Complex64> = phi
            .iter()
            .map(|ph| {
                ph.iter()
                    .enumerate()
                    .map(|(j, v)| phase(j, order).conj() * *v)
                    .sum::<Complex64>()
                    * (2.0 / n as f64)
            })
            .collect();
        let g = transfers(ss, fbs, order as f64 * omega)?;
        for i in 0..m {
            let fed: Complex64 = (0..m).map(|j| g[(i, j)] * coef[j]).sum();
            let r = y[i][h] - fed;
            let k = 2 * (i * harmonics + h);
            out[k] = r.re;
            out[k + 1] = r.im;
        }
    }
    Some(out)
}

/// A limit cycle of several nonlinearities with several harmonics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeveralHarmonics {
    /// The first-harmonic amplitude `|Y_i1|` of each coordinate.
    pub amplitudes: Vec<f64>,
    pub omega: f64,
    /// `|Y_ih|` of each coordinate's odd harmonics 1, 3, 5, …
    pub harmonics: Vec<Vec<f64>>,
    pub iterations: usize,
}

/// Refines a one-harmonic cycle of several nonlinearities ([`solve_several`]) with the odd
/// harmonics up to `2·harmonics − 1` of every coordinate, by Newton's method on the residual
/// `Y_ih − Σ_j G_ij(i(2h+1)ω) Φ_jh` (a finite-difference Jacobian; the first coordinate's first
/// harmonic real fixes the phase); `Err` says why the iteration found no cycle.
pub fn refine_several(
    ss: &StateSpace,
    fbs: &[Feedback],
    start: &SeveralSolution,
    harmonics: usize,
) -> Result<SeveralHarmonics, RefineStop> {
    let (m, harmonics) = (fbs.len(), harmonics.max(1));
    if m == 0 || start.amplitudes.len() != m || start.phases.len() != m {
        return Err(RefineStop::MismatchedStart);
    }
    let size = 2 * m * harmonics;
    let mut p = vec![0.0; size];
    for i in 0..m {
        let y = Complex64::from_polar(start.amplitudes[i], start.phases[i]);
        let k = 2 * i * harmonics;
        p[k] = y.re;
        p[k + 1] = y.im;
    }
    p[0] = start.amplitudes[0];
    p[1] = start.omega;
    let scale = start.amplitudes.iter().copied().fold(0.0, f64::max);
    let mut norm = f64::INFINITY;
    for it in 0..REFINE_MAX_ITERATIONS {
        let r = residual_several(fbs, ss, &p, harmonics)
            .ok_or(RefineStop::SingularResponse { iteration: it })?;
        norm = r.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm <= REFINE_RTOL * scale {
            let y = unpack(&p, m, harmonics);
            return Ok(SeveralHarmonics {
                amplitudes: y.iter().map(|yi| yi[0].norm()).collect(),
                omega: p[1],
                harmonics: y
                    .iter()
                    .map(|yi| yi.iter().map(|v| v.norm()).collect())
                    .collect(),
                iterations: it,
            });
        }
        newton_step(
            &mut p,
            r,
            scale,
            |q| residual_several(fbs, ss, q, harmonics),
            it,
        )?;
    }
    Err(RefineStop::IterationLimit {
        residual: norm / scale,
    })
}
