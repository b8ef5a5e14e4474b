//! The Goland wing: in-vacuo frequencies against beam theory, flutter against Goland's
//! published strip-theory result, determinant = p-k = state space, convergence with the number
//! of modes, growth and decay of the impulse response, and the quasi-steady lift of a slow gust.

mod common;

use std::f64::consts::PI;

use common::{model, model_edited, rel, within};
use fluttersim::stability::determinant::{determinant_flutter, DeterminantSettings};
use fluttersim::stability::pk::pk_sweep;
use fluttersim::stability::sweep::statespace_sweep;
use fluttersim::Model;

fn goland(bending: usize, torsion: usize) -> Model {
    model_edited("goland", |v| {
        v["wing"]["bending_modes"] = serde_json::json!(bending);
        v["wing"]["torsion_modes"] = serde_json::json!(torsion);
    })
}

fn determinant_first(m: &Model) -> fluttersim::stability::FlutterPoint {
    let s = m.sweep();
    determinant_flutter(m.system(), &DeterminantSettings::default())
        .unwrap()
        .into_iter()
        .find(|p| p.speed >= s.start() && p.speed <= s.stop())
        .expect("Goland's wing flutters in the sweep")
}

/// With the centre of mass on the elastic axis the assumed modes are the exact uncoupled beam
/// modes: ω_b = (β l)² √(EI/(m l⁴)) and ω_t = (2j − 1)π/(2l) √(GJ/I_α) to quadrature round-off
/// (measured 1.1e-15). Goland's coupled wing (centre of mass 10 % of chord behind the elastic
/// axis): 48.152, 95.703, 243.738 rad/s with 4 + 4 modes; with 6 + 6 modes an independent
/// Rayleigh–Ritz in numpy (trapezoid rule on 20 001 points, the textbook cosh/cos form) gives
/// the same to 6.2e-10 (the trapezoid rule's error). Published values (≈ 49–50, 96–97, 244–249
/// rad/s, from beam finite elements and other discretizations) are within 2 %; the windows
/// below allow that.
#[test]
fn in_vacuo_frequencies_are_the_beam_formulas() {
    const QUADRATURE_RTOL: f64 = 1.2e-14;
    let uncoupled = model_edited("goland", |v| {
        v["wing"]["center_of_gravity"] = serde_json::json!(0.33);
    });
    let w = match uncoupled.form() {
        fluttersim::ModelForm::Wing(w) => *w,
        _ => unreachable!(),
    };
    let modes = uncoupled.system().wind_off_modes();
    let roots = fluttersim::wing::cantilever_roots(4);
    let l = w.semi_span;
    let mut expected: Vec<(String, f64)> = roots
        .iter()
        .enumerate()
        .map(|(i, r)| {
            (
                format!("bending{}", i + 1),
                r * r * (w.ei / (w.mass_per_length * l.powi(4))).sqrt(),
            )
        })
        .chain((1..=4).map(|j| {
            (
                format!("torsion{j}"),
                (2 * j - 1) as f64 * PI / (2.0 * l) * (w.gj / w.inertia_per_length).sqrt(),
            )
        }))
        .collect();
    expected.sort_by(|a, b| a.1.total_cmp(&b.1));
    for (mode, (name, omega)) in modes.iter().zip(&expected) {
        println!(
            "{}: {:.6} rad/s, beam formula {:.6} ({name})",
            mode.name, mode.frequency, omega
        );
        assert_eq!(&mode.name, name);
        within(
            &format!("uncoupled Goland {name} vs beam formula"),
            rel(mode.frequency, *omega),
            QUADRATURE_RTOL,
        );
    }
    let coupled = model("goland");
    let f: Vec<f64> = coupled
        .system()
        .wind_off_modes()
        .iter()
        .map(|m| m.frequency)
        .collect();
    println!("Goland coupled: {f:.3?}");
    const INDEPENDENT_RTOL: f64 = 6e-9;
    let six: Vec<f64> = goland(6, 6)
        .system()
        .wind_off_modes()
        .iter()
        .map(|m| m.frequency)
        .collect();
    for (ours, numpy) in six.iter().zip([48.15225626, 95.70258221, 243.73481787]) {
        println!("6 + 6 modes: {ours:.8} rad/s, numpy {numpy:.8}");
        within(
            &format!("Goland 6 + 6 in-vacuo {numpy:.3} rad/s vs numpy"),
            rel(*ours, numpy),
            INDEPENDENT_RTOL,
        );
    }
    assert!((47.5..=50.0).contains(&f[0]), "{}", f[0]);
    assert!((95.0..=97.0).contains(&f[1]), "{}", f[1]);
    assert!((243.0..=249.0).contains(&f[2]), "{}", f[2]);
}

/// Goland (1945) and Goland & Luke (1948), strip theory at sea level: 137.2 m/s at 70.7 rad/s. Ours,
/// exact Theodorsen on every strip, 4 + 4 modes: 136.95 m/s at 70.02 rad/s (0.18 %, 0.96 %). Goland's own numbers came from a two-term Galerkin solution of the
/// exact beam equations read off a determinant chart; the 2 % of the issue bounds the difference.
#[test]
fn goland_flutter_is_the_published_strip_theory_result() {
    const PUBLISHED_RTOL: f64 = 0.02;
    let m = model("goland");
    let d = determinant_first(&m);
    println!(
        "Goland: U_F = {:.4} m/s ({:.2} % from 137.2), omega_F = {:.4} rad/s ({:.2} % from 70.7), mode {}",
        d.speed,
        100.0 * rel(d.speed, 137.2),
        d.frequency,
        100.0 * rel(d.frequency, 70.7),
        d.mode
    );
    within(
        "Goland flutter speed vs 137.2 m/s (Goland 1945)",
        rel(d.speed, 137.2),
        PUBLISHED_RTOL,
    );
    within(
        "Goland flutter frequency vs 70.7 rad/s (Goland 1945)",
        rel(d.frequency, 70.7),
        PUBLISHED_RTOL,
    );
}

/// Determinant and p-k on the wing agree to their refinement (measured 3.4e-13), the state space
/// with the default fit within the fit error (measured 1.1e-3 speed, 5e-4 frequency), and the
/// fit passes the state-space-against-p-k check; at sea level and at ρ = 1.02.
#[test]
fn determinant_pk_and_state_space_agree_on_the_wing() {
    for name in ["goland", "goland_rho102"] {
        routes_agree_on(name);
    }
}

fn routes_agree_on(name: &str) {
    const ROUTES_RTOL: f64 = 1e-12;
    const FIT_RTOL: f64 = 1e-2;
    let m = model(name);
    let d = determinant_first(&m);
    let speeds = m.sweep().speeds();
    let p = pk_sweep(m.system(), &speeds).unwrap().flutter[0].clone();
    let fit = m.fit_rfa().unwrap();
    let s = statespace_sweep(m.system(), &fit.realization, &speeds, &mut |_, _| {}).unwrap();
    let f = s.flutter[0].clone();
    println!(
        "Goland: determinant {:.10}, p-k {:.10} ({:.1e}), state space {:.6} ({:.1e}, frequency {:.1e}); fit {:.2} %",
        d.speed,
        p.speed,
        rel(p.speed, d.speed),
        f.speed,
        rel(f.speed, d.speed),
        rel(f.frequency, d.frequency),
        100.0 * fit.report.max_rel_error
    );
    within(
        &format!("{name} p-k vs determinant, speed"),
        rel(p.speed, d.speed),
        ROUTES_RTOL,
    );
    within(
        &format!("{name} p-k vs determinant, frequency"),
        rel(p.frequency, d.frequency),
        ROUTES_RTOL,
    );
    within(
        &format!("{name} state space vs determinant, speed"),
        rel(f.speed, d.speed),
        FIT_RTOL,
    );
    within(
        &format!("{name} state space vs determinant, frequency"),
        rel(f.frequency, d.frequency),
        FIT_RTOL,
    );
    assert_eq!(f.mode, p.mode);
    let c = fluttersim::stability::check::statespace_against_pk(m.system(), &fit.realization, &s)
        .unwrap();
    assert!(fluttersim::stability::check::warnings(&c).is_empty());
}

/// Convergence with the number of assumed modes (the README's table): against 16 + 16 modes the
/// flutter speed of 1 + 1 modes is 1.1e-3 low, 2 + 2 modes 6.4e-6, 4 + 4 (the shipped model)
/// 1.3e-7.
#[test]
fn flutter_converges_with_the_number_of_modes() {
    const TWO_MODES_RTOL: f64 = 6e-5;
    const FOUR_MODES_RTOL: f64 = 1.5e-6;
    let reference = determinant_first(&goland(16, 16));
    for (nb, nt) in [(1, 1), (2, 2), (4, 4), (8, 8)] {
        let d = determinant_first(&goland(nb, nt));
        println!(
            "{nb} + {nt} modes: U_F = {:.6} m/s ({:+.2e}), omega_F = {:.6} rad/s ({:+.2e})",
            d.speed,
            (d.speed - reference.speed) / reference.speed,
            d.frequency,
            (d.frequency - reference.frequency) / reference.frequency
        );
        let what = format!("Goland {nb} + {nt} modes vs 16 + 16, flutter speed");
        match nb {
            2 => within(&what, rel(d.speed, reference.speed), TWO_MODES_RTOL),
            n if n >= 4 => within(&what, rel(d.speed, reference.speed), FOUR_MODES_RTOL),
            _ => {}
        }
    }
}

/// The design card's regression on the wing: the impulse response to a tip force decays at 0.9
/// U_F and grows at 1.1 U_F, at the rate of the critical eigenvalue (identified by the matrix
/// pencil from the tip deflection, the third bending mode folded into the decimated samples'
/// band at 0.9 U_F; measured within 4.4e-12). 1.1 U_F is also the speed at which a step of 4e-16
/// m/s in the ladder once gave the tracker an absurd slope and scrambled every mode.
#[test]
fn impulse_response_grows_above_and_decays_below_flutter() {
    use fluttersim::job::{self, InputKind, JobSettings};
    const GROWTH_RTOL: f64 = 5e-11;
    let m = model("goland");
    let fit = m.fit_rfa().unwrap();
    let uf = statespace_sweep(
        m.system(),
        &fit.realization,
        &m.sweep().speeds(),
        &mut |_, _| {},
    )
    .unwrap()
    .flutter[0]
        .speed;
    let dir = std::env::temp_dir().join(format!("fluttersim-wing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (factor, grows) in [(0.9, false), (1.1, true)] {
        let speed = factor * uf;
        let period = 2.0 * PI / 70.0;
        let s = JobSettings {
            speed,
            input: InputKind::impulse_on(m.system(), "tip_force").unwrap(),
            impulse: 10.0,
            duration_s: 40.0 * period,
            dt_s: period / 100.0,
            log_every: None,
            integrator: fluttersim::sim::Integrator::Exact,
            max_amplitude: job::DEFAULT_MAX_AMPLITUDE,
            out: dir.join(format!("goland_{factor}.mcap")),
        };
        let r = job::run(&m, &s, None).unwrap();
        let measured = r.measured_growth_rate.unwrap();
        println!(
            "Goland at {factor} U_F = {speed:.3}: predicted {:+.6}, measured {measured:+.6} ({}, on {}, {:.1e})",
            r.predicted_growth_rate,
            r.measured_by,
            r.measured_on,
            rel(measured, r.predicted_growth_rate)
        );
        assert_eq!(r.stable, !grows);
        // Below flutter the least damped mode is the third bending mode (929 rad/s, its
        // aerodynamic damping small against its frequency), above it the fluttering torsion.
        assert_eq!(
            r.critical_mode.name,
            if grows { "torsion1" } else { "bending3" }
        );
        within(
            &format!("Goland at {factor} U_F: measured vs predicted growth rate"),
            rel(measured, r.predicted_growth_rate),
            GROWTH_RTOL,
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A spanwise-uniform gust that rises over 2000 semichords is quasi-steady: the wing's lift at
/// the gust's peak is the static aeroelastic lift, solved independently from the exact Q(0)
/// of the strip theory (not the fit): `(K − qQ₀)η = q Q_G0 w/U`, `L = q(Q₀,L η + Q_G0,L w/U)`.
/// Measured 2.5e-4 (the unsteady lag at k = πb/H ≈ 0.0016). At 60 m/s the wing's twist raises
/// the lift 4.9 % above the rigid wing's 2πρUb·w·l, which is checked too (the elastic effect is
/// there).
#[test]
fn slow_gust_gives_the_static_aeroelastic_lift() {
    use fluttersim::sim::{simulate, Excitation, Gust, Integrator, MemoryRecorder, SimSettings};
    use fluttersim::statespace::{Hysteretic, StateSpace};
    use nalgebra::DMatrix;
    const QUASI_STEADY_RTOL: f64 = 3e-3;
    let m = model("goland");
    let s = m.system();
    let (u, w0, b) = (60.0, 0.6, m.semichord());
    let fit = m.fit_rfa().unwrap();
    let gust = m.fit_gust(m.rfa(), &fit.realization).unwrap();
    let ss = StateSpace::assemble(
        s,
        &fit.realization,
        Some(&gust.realization),
        u,
        Hysteretic::Omit,
    )
    .unwrap();
    let h = 1000.0 * b;
    let settings = SimSettings {
        duration_s: 2.0 * h / u,
        dt_s: 2e-3,
        integrator: Integrator::Exact,
        max_amplitude: 1e9,
        min_record_s: 0.0,
        amplitude_weights: vec![0.0; ss.outputs().len()],
    };
    let mut rec = MemoryRecorder::default();
    let g = Gust::OneMinusCosine {
        gradient_m: h,
        velocity_m_s: w0,
        speed: u,
    };
    simulate(&ss, &Excitation::Gust(g), &settings, &mut rec, None).unwrap();
    let lift_col = ss.outputs().iter().position(|o| o.name == "lift").unwrap();
    let peak = rec
        .outputs
        .iter()
        .map(|y| y[lift_col])
        .fold(f64::NEG_INFINITY, f64::max);
    // The static aeroelastic solution from the exact aerodynamics.
    let n = s.dof();
    let q = 0.5 * s.density() * u * u;
    let q0 = s.q_full(0.0).map(|z| z.re);
    let g0 = s.aero().gust_column(0.0).unwrap().map(|z| z.re);
    let kbar = s.structure().stiffness() - q0.rows(0, n) * q;
    let rhs = g0.rows(0, n) * (q * w0 / u);
    let eta = kbar.lu().solve(&rhs.into_owned()).unwrap();
    let row = n; // the lift row
    let lift = q * ((q0.row(row) * &eta)[(0, 0)] + g0[(row, 0)] * w0 / u);
    let rigid = 2.0 * PI * s.density() * u * b * w0 * 6.096;
    println!(
        "slow gust on Goland at {u} m/s: peak lift {peak:.3} N, static aeroelastic {lift:.3} N ({:.1e}), rigid {rigid:.3} N",
        rel(peak, lift)
    );
    within(
        "Goland slow gust: peak lift vs static aeroelastic lift",
        rel(peak, lift),
        QUASI_STEADY_RTOL,
    );
    assert!(
        lift > 1.03 * rigid && lift < 1.07 * rigid,
        "{lift} vs rigid {rigid}"
    );
    let _: DMatrix<f64> = eta;
}

/// The continuation of roots (large models) against a full eigensolve at every speed: Goland
/// with 25 + 25 modes and 4 lags (300 states) over 40 speeds through flutter, and the default
/// section forced to continue. Same crossings and eigenvalues, to the full solve's accuracy: a
/// 300-state matrix whose highest mode is at 85 000 rad/s has ‖A‖ ≈ 7e9, so its eigenvalues come
/// out of a QR iteration to ε‖A‖ ≈ 1.6e-6 absolute, 1e-8 relative for the modes near 100 rad/s
/// (measured 1.3e-8 on the eigenvalues, 1.7e-9 on the flutter speed); the continuation solves
/// the n×n problem, scaled to each root.
#[test]
fn continuation_equals_full_solves() {
    use fluttersim::stability::sweep::{statespace_sweep_with, Solver};
    const SAME_RTOL: f64 = 1.5e-7;
    const CROSSING_RTOL: f64 = 2e-8;
    let big = goland(25, 25);
    let fit = big.fit_rfa().unwrap();
    assert_eq!(2 * 50 + fit.realization.aero_states(), 300);
    let speeds: Vec<f64> = (0..40).map(|i| 120.0 + i as f64).collect();
    let small = model("wind_tunnel_wing");
    let small_fit = small.fit_rfa().unwrap();
    for (m, f, speeds) in [
        (&big, &fit, speeds),
        (&small, &small_fit, small.sweep().speeds()),
    ] {
        let a = statespace_sweep_with(
            m.system(),
            &f.realization,
            &speeds,
            Solver::Continuation,
            &mut |_, _| {},
        )
        .unwrap();
        let b = statespace_sweep_with(
            m.system(),
            &f.realization,
            &speeds,
            Solver::Full,
            &mut |_, _| {},
        )
        .unwrap();
        let mut worst: f64 = 0.0;
        for (ma, mb) in a.modes.iter().zip(&b.modes) {
            assert_eq!(ma.name, mb.name);
            for (pa, pb) in ma.points.iter().zip(&mb.points) {
                if (pa.speed - pb.speed).abs() < 1e-12 {
                    worst =
                        worst.max((pa.eigenvalue - pb.eigenvalue).norm() / pb.eigenvalue.norm());
                }
            }
        }
        println!(
            "{}: continuation vs full: eigenvalues {worst:.1e}, flutter {:?} vs {:?} ({} fallbacks)",
            m.name(),
            a.flutter.iter().map(|p| p.speed).collect::<Vec<_>>(),
            b.flutter.iter().map(|p| p.speed).collect::<Vec<_>>(),
            a.continuation_fallbacks
        );
        within(
            &format!("{}: continuation vs full eigensolve, eigenvalues", m.name()),
            worst,
            SAME_RTOL,
        );
        assert_eq!(a.flutter.len(), b.flutter.len());
        for (p, q) in a.flutter.iter().zip(&b.flutter) {
            within(
                &format!("{}: continuation vs full, crossing {}", m.name(), p.mode),
                rel(p.speed, q.speed),
                CROSSING_RTOL,
            );
            assert_eq!(p.mode, q.mode);
        }
    }
}
