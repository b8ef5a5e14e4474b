//! Theodorsen's function and the section's generalized aerodynamic forces Q(k).

mod common;

use std::f64::consts::PI;

use approx::assert_relative_eq;
use fluttersim::aero::theodorsen::{
    theodorsen_exact, theodorsen_jones, SectionAero, TheodorsenKind,
};

/// The tables give C(k) to four decimals: half a unit of the last digit.
const TABLE_TOL: f64 = 5e-5;
/// Round-off of a few products of O(1) numbers.
const ROUNDOFF: f64 = 1e-12;

/// F(k) and G(k), C = F + iG: Bisplinghoff, Ashley & Halfman, *Aeroelasticity* (1955),
/// table 5-1 (at k = 0.1, C ≈ 0.8319 − 0.1723i).
const TABLE: [(f64, f64, f64); 6] = [
    (0.05, 0.9090, -0.1306),
    (0.1, 0.8319, -0.1723),
    (0.2, 0.7276, -0.1886),
    (0.3, 0.6650, -0.1793),
    (0.5, 0.5979, -0.1507),
    (1.0, 0.5394, -0.1003),
];

#[test]
fn exact_c_matches_the_published_table() {
    for (k, f, g) in TABLE {
        let c = theodorsen_exact(k);
        assert!((c.re - f).abs() <= TABLE_TOL, "F({k}) = {} vs {f}", c.re);
        assert!((c.im - g).abs() <= TABLE_TOL, "G({k}) = {} vs {g}", c.im);
    }
}

#[test]
fn c_limits_at_zero_and_infinity() {
    for kind in [TheodorsenKind::Exact, TheodorsenKind::Jones] {
        let c0 = kind.c(0.0);
        assert_relative_eq!(c0.re, 1.0, epsilon = ROUNDOFF);
        assert!(c0.im.abs() <= ROUNDOFF);
        // G(k) ~ -1/(8k) and F(k) - 1/2 ~ 1/(8k^2)... at k = 1e6 both are below 1e-6.
        let cinf = kind.c(1e6);
        assert!((cinf.re - 0.5).abs() < 1e-6, "{kind:?}: {cinf}");
        assert!(cinf.im.abs() < 1e-6, "{kind:?}: {cinf}");
        // Continuity at k -> 0: no 0/0 trouble just above zero.
        let c_small = kind.c(1e-10);
        assert!(
            (c_small - c0).norm() < 1e-8,
            "{kind:?}: C(1e-10) = {c_small}"
        );
    }
}

/// C(−k) = conj C(k) for both forms, real and imaginary parts (C is the transform of a real
/// indicial response).
#[test]
fn negative_frequency_is_the_conjugate() {
    for kind in [TheodorsenKind::Exact, TheodorsenKind::Jones] {
        for k in [0.01, 0.3, 4.0] {
            let d = (kind.c(-k) - kind.c(k).conj()).norm();
            common::within(&format!("{kind:?}: |C(-{k}) - conj C({k})|"), d, ROUNDOFF);
        }
    }
}

/// R. T. Jones' approximation is within 2.5 % of the exact function over the k range of
/// flutter (its known accuracy; e.g. Bisplinghoff et al. §5-6). Measured maximum: 2.34 %.
#[test]
fn jones_is_close_to_exact() {
    const JONES_TOL: f64 = 0.025;
    let mut worst: f64 = 0.0;
    for i in 0..=200 {
        let k = 2.0 * i as f64 / 200.0;
        let e = theodorsen_exact(k);
        worst = worst.max((theodorsen_jones(k) - e).norm() / e.norm());
    }
    common::within("Jones vs exact C(k) on [0, 2]", worst, JONES_TOL);
}

/// The library's Jones C(k) has the seed's lags: it equals the pole-residue form
/// `½ + r₁/(s + 0.0455) + r₂/(s + 0.3)`, s = ik, with the residues of the seed's numerator
/// `N(s) = 0.01365 + 0.2808 s + s²/2` at those poles, to round-off at every k from 1e-3 to 2e4;
/// a rational function of this degree equal to it there has exactly these poles.
#[test]
fn jones_has_the_lags_of_the_seed() {
    use num_complex::Complex64;
    const POLE_FORM_RTOL: f64 = 1e-14;
    let n = |s: f64| 0.01365 + 0.2808 * s + 0.5 * s * s;
    let (p1, p2) = (0.0455, 0.3);
    let (r1, r2) = (n(-p1) / (p2 - p1), n(-p2) / (p1 - p2));
    let mut worst: f64 = 0.0;
    for i in 0..=400 {
        let k = 1e-3 * 1.025f64.powi(i);
        let s = Complex64::new(0.0, k);
        let pole_form = 0.5 + r1 / (s + p1) + r2 / (s + p2);
        worst = worst.max((theodorsen_jones(k) - pole_form).norm());
    }
    // Measured: 5.6e-16.
    common::within("Jones C(k) vs its pole-residue form", worst, POLE_FORM_RTOL);
}

/// Steady limit: lift 2πρU²bθ, up for nose-up θ, acting at the quarter chord
/// (M_ea = b(½ + a)L), and no force from a steady plunge displacement.
#[test]
fn steady_lift_and_moment() {
    let (rho, u, b, a, theta) = (1.225, 20.0, 0.4, -0.3, 0.01);
    for kind in [TheodorsenKind::Exact, TheodorsenKind::Jones] {
        let q = SectionAero::new(b, a, kind).q(0.0);
        let dyn_p = 0.5 * rho * u * u;
        let lift = -(dyn_p * q[(0, 1)].re * theta) / b; // F_h = -L b
        let moment = dyn_p * q[(1, 1)].re * theta;
        assert_relative_eq!(
            lift,
            2.0 * PI * rho * u * u * b * theta,
            max_relative = ROUNDOFF
        );
        assert_relative_eq!(moment, b * (0.5 + a) * lift, max_relative = ROUNDOFF);
        assert!(lift > 0.0);
        assert!(q[(0, 0)].norm() < ROUNDOFF && q[(1, 0)].norm() < ROUNDOFF);
        for z in q.iter() {
            assert!(z.re.is_finite() && z.im.is_finite());
        }
    }
}

/// High-frequency limit: Q/k² tends to the (negative) apparent-mass matrix, which must be
/// symmetric and positive definite: πρb⁴ [[1, −a], [−a, ⅛ + a²]] in q = [h/b, θ].
#[test]
fn apparent_mass_limit_is_symmetric_positive_definite() {
    let (b, a) = (0.7, 0.15);
    let k = 1e6;
    let q = SectionAero::new(b, a, TheodorsenKind::Exact).q(k);
    let m = q.map(|z| z.re / (k * k) / (2.0 * PI * b * b));
    // Circulatory terms are O(1/k) relative: 1e-5 is well above them at k = 1e6.
    const LIMIT_TOL: f64 = 1e-5;
    assert_relative_eq!(m[(0, 0)], 1.0, epsilon = LIMIT_TOL);
    assert_relative_eq!(m[(0, 1)], -a, epsilon = LIMIT_TOL);
    assert_relative_eq!(m[(1, 0)], -a, epsilon = LIMIT_TOL);
    assert_relative_eq!(m[(1, 1)], 0.125 + a * a, epsilon = LIMIT_TOL);
    assert!(m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)] > 0.0);
}

/// Quasi-steady plunge: a plunge velocity ḣ is an angle of attack ḣ/U, so for small k the
/// lift is 2πρUbḣ: Q̂_hh ≈ −2ik (Q = 2πb²Q̂).
#[test]
fn quasi_steady_plunge_damping() {
    let k = 1e-6;
    let q = SectionAero::new(1.0, 0.0, TheodorsenKind::Exact).q(k);
    assert_relative_eq!(q[(0, 0)].im / (2.0 * PI), -2.0 * k, max_relative = 1e-4);
}
