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
