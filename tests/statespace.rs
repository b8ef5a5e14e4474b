//! The RFA state-space model and its eigenvalues versus airspeed, against the frequency-domain
//! references (determinant, p-k) and closed forms.

mod common;

use common::{model, rel, within, SHIPPED_MODELS};
use fluttersim::rfa::Realization;
use fluttersim::stability::determinant::{determinant_flutter, DeterminantSettings};
use fluttersim::stability::divergence::divergence_speeds;
use fluttersim::stability::pk::pk_sweep;
use fluttersim::stability::sweep::{statespace_sweep, EigenSweep};
use fluttersim::statespace::StateSpace;
use fluttersim::{Model, StateSpaceError};
use nalgebra::DMatrix;

fn sweep(m: &Model, approx: &Realization) -> EigenSweep {
    statespace_sweep(m.system(), approx, &m.sweep().speeds(), &mut |_, _| {}).unwrap()
}

fn first_determinant_flutter(m: &Model) -> fluttersim::stability::FlutterPoint {
    let s = m.sweep();
    determinant_flutter(m.system(), &DeterminantSettings::default())
        .unwrap()
        .into_iter()
        .find(|p| p.speed >= s.start() && p.speed <= s.stop())
        .unwrap()
}

/// As U → 0 the structural eigenvalues are the in-air ones, ±iω with ω² the roots of
/// det(K − ω²M̄), M̄ = M − ½ρb²A2 (closed form: a quadratic in ω² for the 2-DOF section).
/// The aerodynamic damping and stiffness are O(U/(bω)) = O(1e-7) at U = 1e-7·bω_θ.
/// Measured: at most 6.8e-9 (hodges_pierce's plunge).
#[test]
fn vanishing_speed_gives_the_in_air_eigenvalues() {
    const SMALL_U_RTOL: f64 = 7e-8;
    for name in ["hodges_pierce", "wind_tunnel_wing", "dimitriadis_dn"] {
        let m = model(name);
        let fit = m.fit_rfa().unwrap();
        let b = m.semichord();
        let mbar = m.system().structure().mass()
            - fit.realization.a2() * (0.5 * m.system().density() * b * b);
        let k = &m.system().structure().stiffness();
        // det(K − w²M̄) = a w⁴ − c w² + d = 0.
        let a = mbar[(0, 0)] * mbar[(1, 1)] - mbar[(0, 1)] * mbar[(1, 0)];
        let c = k[(0, 0)] * mbar[(1, 1)] + k[(1, 1)] * mbar[(0, 0)];
        let d = k[(0, 0)] * k[(1, 1)];
        let disc = (c * c - 4.0 * a * d).sqrt();
        let w2 = [(c - disc) / (2.0 * a), (c + disc) / (2.0 * a)];
        let u = 1e-7 * b * m.section().unwrap().omega_theta();
        let ss = StateSpace::assemble(
            m.system(),
            &fit.realization,
            None,
            u,
            fluttersim::statespace::Hysteretic::Omit,
        )
        .unwrap();
        let eig = ss.a().clone().complex_eigenvalues();
        for w2 in w2 {
            let w = w2.sqrt();
            let nearest = eig
                .iter()
                .map(|z| (z.im - w).abs() + z.re.abs())
                .fold(f64::INFINITY, f64::min);
            within(
                &format!("{name}: state space at U -> 0 vs in-air w = {w:.6}"),
                nearest / w,
                SMALL_U_RTOL,
            );
        }
        assert_eq!(ss.states(), (4 + 2) * 2);
    }
}

/// The seed's C(k) is exactly Roger's form with lags 0.0455 and 0.3, so the state-space model
/// is the same physics as the determinant: the flutter speed and frequency agree to the
/// refinement tolerances, for the pitch-plunge section and the section with a flap (whose flap
/// columns carry C(k) the same way). Measured: 1.4e-15 on both (2-DOF); 3.4e-14 in speed and
/// 1.4e-14 in frequency (conner_flap with Jones' C(k)), both refined to 1e-12 or better.
#[test]
fn jones_statespace_equals_the_determinant() {
    const SAME_PHYSICS_RTOL: f64 = 1e-13;
    let flap_jones = common::model_edited("conner_flap", |v| {
        v["aero"]["theodorsen"] = "jones".into();
    });
    for (name, m) in [
        ("hodges_pierce_jones", model("hodges_pierce_jones")),
        ("conner_flap (jones)", flap_jones),
    ] {
        let mut spec = m.rfa().clone();
        spec.set_gammas(vec![0.0455, 0.3]).unwrap();
        let fit = m.fit_rfa_with(&spec).unwrap();
        let s = sweep(&m, &fit.realization);
        let d = first_determinant_flutter(&m);
        let f = &s.flutter[0];
        println!(
            "{name}: state space U = {:.12} w = {:.12}; determinant U = {:.12} w = {:.12}",
            f.speed, f.frequency, d.speed, d.frequency
        );
        within(
            &format!("{name} Jones lags: state space vs determinant, speed"),
            rel(f.speed, d.speed),
            SAME_PHYSICS_RTOL,
        );
        within(
            &format!("{name} Jones lags: state space vs determinant, frequency"),
            rel(f.frequency, d.frequency),
            SAME_PHYSICS_RTOL,
        );
        assert_eq!(f.onset, Some(true));
    }
}

/// Flutter speed error of the 4-lag RFA (auto lags, sampled to k = 1 at least) against the
/// exact-Theodorsen determinant. Measured: speed at most 1.6e-3 (ha145a_cg37), frequency at most
/// 4.0e-3 (dimitriadis_book, which flutters at k = 0.064). The bounds are 3× and 2.5× that: the
/// fit's accuracy, not round-off, so a change of the fit moves them. If a model flutters below
/// its first lag, a fit cannot follow C(k) there: the shipped rfa block must then cover k_F
/// (checked below; the seed's rule put dimitriadis_book's first lag above its k_F).
#[test]
fn four_lag_statespace_is_close_to_the_references_for_every_model() {
    const SPEED_RTOL: f64 = 0.005;
    const FREQUENCY_RTOL: f64 = 0.01;
    for name in SHIPPED_MODELS {
        let m = model(name);
        let d = first_determinant_flutter(&m);
        let mut spec = m.rfa().clone();
        spec.set_lags(4).unwrap();
        spec.set_k_max(1.0).unwrap();
        let fit = m.fit_rfa_with(&spec).unwrap();
        let f = sweep(&m, &fit.realization).flutter[0].clone();
        let (eu, ew) = (rel(f.speed, d.speed), rel(f.frequency, d.frequency));
        println!(
            "{name:>20}: k_max = 1: U error {:.3} %, w error {:.3} % (k_F = {:.3})",
            100.0 * eu,
            100.0 * ew,
            d.reduced_frequency
        );
        within(
            &format!("{name} 4-lag state space vs determinant, speed"),
            eu,
            SPEED_RTOL,
        );
        if d.reduced_frequency >= fit.realization.lags()[0] {
            within(
                &format!("{name} 4-lag state space vs determinant, frequency"),
                ew,
                FREQUENCY_RTOL,
            );
        } else {
            // Below the lag range: the shipped rfa block must cover it.
            let own = m.fit_rfa().unwrap();
            let g = sweep(&m, &own.realization).flutter[0].clone();
            let (gu, gw) = (rel(g.speed, d.speed), rel(g.frequency, d.frequency));
            println!(
                "{name:>20}: shipped k_max = {}: U error {:.3} %, w error {:.3} %",
                m.rfa().k_max(m.system()),
                100.0 * gu,
                100.0 * gw
            );
            assert!(
                d.reduced_frequency >= own.realization.lags()[0],
                "{name}: the shipped rfa must cover k_F"
            );
            within(
                &format!("{name} shipped fit vs determinant, speed"),
                gu,
                SPEED_RTOL,
            );
            within(
                &format!("{name} shipped fit vs determinant, frequency"),
                gw,
                FREQUENCY_RTOL,
            );
        }
    }
}

/// Divergence of the state-space model is det(K − ½ρU²A0) = 0; with A0 = Q(0) exactly it is the
/// static divergence (closed form for the section) to the refinement tolerance.
#[test]
fn statespace_divergence_is_the_static_one() {
    // Measured: 1.3e-16 (both refine det(K − ½ρU²A0) with A0 = Q(0) exactly).
    const DIVERGENCE_RTOL: f64 = 2e-15;
    for name in ["hodges_pierce", "ha145a_cg37"] {
        let m = model(name);
        let fit = m.fit_rfa().unwrap();
        let s = sweep(&m, &fit.realization);
        let stat = divergence_speeds(m.system()).unwrap();
        println!("{name}: state space {:?} static {:?}", s.divergence, stat);
        assert_eq!(s.divergence.len(), 1);
        within(
            &format!("{name} state-space vs static divergence"),
            rel(s.divergence[0].speed, stat[0].speed),
            DIVERGENCE_RTOL,
        );
    }
}

/// Mode identities through the HA145A sweep, where the two branches approach: the state-space
/// tracking (eigenvector correlation) and the p-k continuation (frequency matching) are
/// independent; at every speed each state-space eigenvalue must be nearer (in the complex
/// plane) to the p-k root of the same name than to any other. A tolerance on the difference
/// would test p-k rather than tracking: p-k's root of a heavily damped mode is itself
/// approximate (6 % off in frequency for HA145A's plunge branch at ζ = 0.27, more past
/// flutter, where the two branches even cross in frequency). The same branch must flutter.
#[test]
fn tracking_keeps_identities_through_ha145a() {
    for name in [
        "ha145a_cg45",
        "ha145a_cg37",
        "hodges_pierce",
        "wind_tunnel_wing",
    ] {
        let m = model(name);
        let fit = m.fit_rfa().unwrap();
        let s = sweep(&m, &fit.realization);
        let speeds: Vec<f64> = s.speeds.clone();
        let pk = pk_sweep(m.system(), &speeds).unwrap();
        println!(
            "{name}: {} speeds, {} refinements, ambiguous at {:?}",
            s.speeds.len(),
            s.refinements,
            s.ambiguous
        );
        for (j, mode) in s.modes.iter().enumerate() {
            assert_eq!(mode.name, pk.mode_names[j]);
            for (i, p) in mode.points.iter().enumerate() {
                // Past divergence static roots have no frequency to compare.
                if pk.roots[i].iter().any(|r| r.k < 1e-6) || p.frequency() < 1e-6 {
                    continue;
                }
                let own = (p.eigenvalue - pk.roots[i][j].p).norm();
                for (o, other) in pk.roots[i].iter().enumerate() {
                    if o != j {
                        let d = (p.eigenvalue - other.p).norm();
                        assert!(
                            own < d,
                            "{name} {} at U = {}: own {own} other {d}",
                            mode.name,
                            p.speed
                        );
                    }
                }
            }
        }
        let f = &s.flutter[0];
        assert_eq!(f.mode, pk.flutter[0].mode, "{name}");
        assert!(s.ambiguous.is_empty(), "{name}");
    }
}

/// Lag roots are reported apart: n·n_l of them, real at every speed, negative below the
/// divergence speed (past it, the real root that crossed zero at divergence is one of them:
/// with lag states the static instability can arrive through an aerodynamic root), and at low
/// speed (U below half the flutter speed, where the aerodynamic coupling is weak) each within
/// 25 % of one of the poles −(U/b)γ_j.
#[test]
fn lag_roots_are_real_and_near_the_lags() {
    const LOW_SPEED_SHIFT: f64 = 0.25;
    let m = model("hodges_pierce");
    let fit = m.fit_rfa().unwrap();
    let s = sweep(&m, &fit.realization);
    let b = m.semichord();
    let u_f = s.flutter[0].speed;
    let u_d = s.divergence[0].speed;
    for (i, &u) in s.speeds.iter().enumerate() {
        let roots = &s.lag_roots[i];
        assert!(roots.iter().filter(|r| r.re > 0.0).count() <= usize::from(u > u_d));
        assert_eq!(
            roots.len(),
            fit.realization.n_lags() * m.system().structure().dof(),
            "at U = {u}"
        );
        for r in roots {
            assert!(r.im.abs() < 1e-9, "U = {u}: {r}");
            assert!(r.re < 0.0 || u > u_d, "U = {u}: {r}");
            let near = fit.realization.lags().iter().any(|g| {
                let pole = -u / b * g;
                (r.re - pole).abs() < LOW_SPEED_SHIFT * pole.abs()
            });
            assert!(
                near || u > 0.5 * u_f,
                "U = {u}: lag root {r} not near any -(U/b)gamma"
            );
        }
    }
}

#[test]
fn assembly_rejects_bad_input() {
    use fluttersim::aero::RationalApprox;
    use fluttersim::rfa::Realization;
    use fluttersim::statespace::Hysteretic;
    let m = model("hodges_pierce");
    let fit = m.fit_rfa().unwrap();
    for u in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            StateSpace::assemble(m.system(), &fit.realization, None, u, Hysteretic::Omit),
            Err(StateSpaceError::InvalidSpeed { .. })
        ));
    }
    let roger = fit.realization.as_roger().unwrap();
    // A2 that cancels the structural mass: M̄ = M − ½ρb²A2 singular.
    let mut c = roger.coefficients.clone();
    c[2] = m.system().structure().mass() * (2.0 / (m.system().density() * m.semichord().powi(2)));
    let bad = Realization::Roger(RationalApprox::new(roger.gammas.clone(), c).unwrap());
    let e = StateSpace::assemble(m.system(), &bad, None, 1.0, Hysteretic::Omit).unwrap_err();
    assert!(e.to_string().contains("singular"), "{e}");
    let wrong = Realization::Roger(
        RationalApprox::new(
            roger.gammas.clone(),
            vec![DMatrix::zeros(3, 3); roger.gammas.len() + 3],
        )
        .unwrap(),
    );
    assert!(matches!(
        StateSpace::assemble(m.system(), &wrong, None, 1.0, Hysteretic::Omit),
        Err(StateSpaceError::ShapeMismatch { .. })
    ));
    let g = model("ha145a_cg45");
    let gfit = g.fit_rfa().unwrap();
    assert!(matches!(
        StateSpace::assemble(
            g.system(),
            &gfit.realization,
            None,
            100.0,
            Hysteretic::AtFrequency(0.0)
        ),
        Err(StateSpaceError::InvalidHystereticFrequency { .. })
    ));
}

/// Every shipped model sweeps with finite eigenvalues, every requested speed kept, and no
/// tracking ambiguity left.
#[test]
fn every_model_has_a_finite_tracked_sweep() {
    for name in SHIPPED_MODELS {
        let m = model(name);
        let fit = m.fit_rfa().unwrap();
        let s = sweep(&m, &fit.realization);
        assert_eq!(
            s.requested.iter().filter(|r| **r).count(),
            m.sweep().speeds().len()
        );
        for mode in &s.modes {
            assert!(mode
                .points
                .iter()
                .all(|p| p.eigenvalue.re.is_finite() && p.eigenvalue.im.is_finite()));
        }
    }
}

/// Numerical safety: a matrix with a non-finite entry is reported as an eigenvalue failure,
/// never answered with NaN eigenvalues.
#[test]
fn eigen_solver_failures_are_reported() {
    let mut a = DMatrix::<f64>::identity(4, 4);
    a[(1, 2)] = f64::NAN;
    let e = fluttersim::linalg::eigenvalues_real(&a, || "a test matrix".into()).unwrap_err();
    assert!(
        e.to_string().contains("did not converge") && e.to_string().contains("non-finite"),
        "{e}"
    );
}

/// With hysteretic damping the sweep solves one eigenproblem per speed (the modal viscous
/// equivalent), so the lag roots are that problem's non-structural roots: n·n_l of them at every
/// speed (before, each mode had its own problem and a structural root leaked into the lag
/// roots: 9 instead of 8 for ha145a_cg45).
#[test]
fn hysteretic_sweep_reports_exactly_the_lag_roots() {
    for name in ["ha145a_cg45", "ha145a_cg37"] {
        let m = model(name);
        let fit = m.fit_rfa().unwrap();
        let s = sweep(&m, &fit.realization);
        let expected = fit.realization.aero_states();
        assert_eq!(expected, 8);
        for (i, roots) in s.lag_roots.iter().enumerate() {
            assert_eq!(roots.len(), expected, "{name} at U = {}", s.speeds[i]);
        }
    }
}

/// A refined crossing is checked: at the returned speed |Re λ| is round-off. Measured: at most
/// 1.9e-14 of |λ| (dimitriadis_dn); the sweep's own check (CROSSING_RESIDUAL, 1e-8) only warns.
#[test]
fn refined_crossings_are_neutral() {
    const NEUTRAL_RTOL: f64 = 2e-13;
    use fluttersim::statespace::Hysteretic;
    for name in SHIPPED_MODELS {
        let m = model(name);
        let fit = m.fit_rfa().unwrap();
        let s = sweep(&m, &fit.realization);
        for f in &s.flutter {
            let h = if m.system().structure().hysteretic_g() > 0.0 {
                Hysteretic::AtFrequency(f.frequency)
            } else {
                Hysteretic::Omit
            };
            let ss = StateSpace::assemble(m.system(), &fit.realization, None, f.speed, h).unwrap();
            let eig = fluttersim::linalg::eigenvalues_real(ss.a(), String::new).unwrap();
            let nearest = eig
                .iter()
                .min_by(|a, b| {
                    (a.im - f.frequency)
                        .abs()
                        .total_cmp(&(b.im - f.frequency).abs())
                })
                .unwrap();
            within(
                &format!("{name} |Re λ|/|λ| at the refined crossing {:.6}", f.speed),
                nearest.re.abs() / nearest.norm(),
                NEUTRAL_RTOL,
            );
        }
    }
}
