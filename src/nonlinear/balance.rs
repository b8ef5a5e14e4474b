//! Harmonic balance with one harmonic (the describing function) for one odd nonlinearity.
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

/// The least stable oscillatory eigenvalue of the equivalent linear system at amplitude `a`.
fn critical(ss: &StateSpace, f: &Feedback, a: f64) -> Result<Complex64, NonlinearError> {
    let nl = &f.nonlinearity;
    let gain = nl.stiffness - describing_function(&nl.law, nl.stiffness, a);
    let mut m = ss.a().clone();
    m.ger(gain, &f.b, &f.c, 1.0);
    let eig = crate::linalg::eigenvalues_real(&m, || format!("harmonic balance at A = {a}"))
        .map_err(|e| invalid("amplitude", a.to_string(), e.to_string()))?;
    eig.into_iter()
        .filter(|z| z.im > 1e-9 * z.norm())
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
    let sig: Vec<f64> = grid
        .iter()
        .map(|&a| critical(ss, f, a).map(|z| z.re))
        .collect::<Result<_, _>>()?;
    let mut out = Vec::new();
    for i in 1..points {
        if sig[i - 1] == 0.0 || sig[i - 1].signum() == sig[i].signum() {
            continue;
        }
        let (mut lo, mut hi, slo) = (grid[i - 1], grid[i], sig[i - 1]);
        while hi - lo > AMPLITUDE_RTOL * hi {
            let mid = 0.5 * (lo + hi);
            let s = critical(ss, f, mid)?.re;
            if s.signum() == slo.signum() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let a = 0.5 * (lo + hi);
        let z = critical(ss, f, a)?;
        let gain = nl.stiffness - describing_function(&nl.law, nl.stiffness, a);
        let mut m = ss.a().clone();
        m.ger(gain, &f.b, &f.c, 1.0);
        let n = m.nrows();
        let t = DMatrix::from_fn(n, n, |r, c| {
            let d = if r == c {
                Complex64::new(0.0, z.im)
            } else {
                Complex64::new(0.0, 0.0)
            };
            d - Complex64::new(m[(r, c)], 0.0)
        });
        let v = crate::statespace::null_vector(t);
        let cv: Complex64 = f.c.iter().zip(&v).map(|(c, x)| x * *c).sum();
        let scale = a / cv.norm().max(f64::MIN_POSITIVE);
        let outputs = ss
            .outputs()
            .iter()
            .enumerate()
            .map(|(r, s)| {
                let cx: Complex64 = ss.c().row(r).iter().zip(&v).map(|(c, x)| x * *c).sum();
                let y = cx + cv * (gain * f.d[r]);
                (s.name.clone(), y.norm() * scale)
            })
            .collect();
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
    let t = DMatrix::from_fn(n, n, |r, c| {
        let d = if r == c {
            Complex64::new(0.0, omega)
        } else {
            Complex64::new(0.0, 0.0)
        };
        d - Complex64::new(ss.a()[(r, c)], 0.0)
    });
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
/// one-harmonic `start`. `None` when the iteration does not converge.
pub fn refine(
    ss: &StateSpace,
    f: &Feedback,
    start: &HarmonicSolution,
    harmonics: usize,
) -> Option<MultiHarmonic> {
    let m = 2 * harmonics.max(1);
    let mut p = vec![0.0; m];
    p[0] = start.amplitude;
    p[1] = start.omega;
    let scale = start.amplitude;
    for it in 0..50 {
        let r = residual(ss, f, &p)?;
        let norm = r.iter().map(|x| x * x).sum::<f64>().sqrt();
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
            return Some(MultiHarmonic {
                amplitude: p[0].abs(),
                omega: p[1],
                peak,
                harmonics: harm,
                iterations: it,
            });
        }
        let mut jac = DMatrix::<f64>::zeros(m, m);
        for k in 0..m {
            let step = 1e-7 * if k == 1 { p[1].abs() } else { scale };
            let mut q = p.clone();
            q[k] += step;
            let rq = residual(ss, f, &q)?;
            for i in 0..m {
                jac[(i, k)] = (rq[i] - r[i]) / step;
            }
        }
        let dp = jac.lu().solve(&nalgebra::DVector::from_vec(r))?;
        for k in 0..m {
            p[k] -= dp[k];
        }
    }
    None
}
