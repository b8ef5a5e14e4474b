//! Structural nonlinearities (fluttersim::nonlinear): the model file's `nonlinear` block and its
//! bad input, the route of the feedback (a linear "nonlinearity" is the linear model with another
//! spring), the exact and adaptive integrators against each other and against a converged
//! reference, the limit cycle of the cubic-pitch section of Lee, Price & Wong (1999) by time
//! integration against harmonic balance, and the scaling laws (pure cubic A ∝ β^(−1/2), freeplay
//! A ∝ δ).

mod common;

use common::{model, model_edited, rel, within};
use fluttersim::nonlinear::balance;
use fluttersim::nonlinear::lco::{measure, LcoSettings, LcoStatus};
use fluttersim::nonlinear::{
    integrate, Feedback, ForceLaw, Method, NonlinearRun, Nonlinearity, RunSettings,
};
use fluttersim::statespace::StateSpace;
use fluttersim::Model;
use nalgebra::DVector;
use serde_json::json;

fn state_space(m: &Model, speed: f64) -> StateSpace {
    let fitted = m.case().unwrap().fit(false).unwrap();
    fitted.state_space(m.system(), speed).unwrap()
}

fn feedbacks(m: &Model, ss: &StateSpace) -> Vec<Feedback> {
    m.nonlinearities()
        .iter()
        .map(|nl| Feedback::new(ss, nl).unwrap())
        .collect()
}

/// A state at rest with coordinate `i` displaced by `q0`.
fn released(ss: &StateSpace, i: usize, q0: f64) -> DVector<f64> {
    let mut x = DVector::zeros(ss.states());
    x[ss.dof() + i] = q0;
    x
}

fn with_nonlinear(name: &str, block: serde_json::Value) -> Model {
    model_edited(name, |v| {
        v["nonlinear"] = block;
    })
}

fn load_error(name: &str, block: serde_json::Value) -> String {
    let text = std::fs::read_to_string(common::repo_path(&format!("models/{name}.json"))).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["nonlinear"] = block;
    match Model::from_json_str(&v.to_string(), "bad.json") {
        Ok(_) => panic!("the block must be refused"),
        Err(e) => {
            let mut s = e.to_string();
            let mut src = std::error::Error::source(&e);
            while let Some(c) = src {
                s.push_str(&format!(": {c}"));
                src = c.source();
            }
            s
        }
    }
}

fn coordinate(ss: &StateSpace, f: &Feedback, run: &NonlinearRun) -> Vec<f64> {
    let _ = ss;
    run.states.iter().map(|x| f.y(x)).collect()
}

#[test]
fn the_block_resolves_section_coordinates_and_their_springs() {
    let m = with_nonlinear(
        "conner_flap",
        json!([
            {"coordinate": "flap", "kind": "freeplay", "gap": 0.037},
            {"coordinate": "plunge", "kind": "polynomial", "cubic": 10.0},
            {"row": [0.0, 1.0, 0.5], "stiffness": 40.0, "kind": "piecewise_linear",
             "breakpoints": [-0.01, 0.02], "slopes": [1.0, 0.5, 2.0]}
        ]),
    );
    let nl = m.nonlinearities();
    assert_eq!(nl.len(), 3);
    let s = m.section().unwrap();
    assert_eq!(nl[0].row, vec![0.0, 0.0, 1.0]);
    assert_eq!(nl[0].stiffness, s.flap.unwrap().k_beta);
    assert_eq!(nl[1].row, vec![s.semichord, 0.0, 0.0]);
    assert_eq!(nl[1].stiffness, s.k_h);
    assert_eq!(nl[2].coordinate, "row");
    assert_eq!(nl[2].stiffness, 40.0);
    // Continuous, through the origin: g(0.02) = 40·0.5·0.02, then slope 80.
    let g = |y: f64| nl[2].law.force(40.0, y);
    assert!(g(0.0).abs() < 1e-15);
    assert!((g(0.02) - 0.4).abs() < 1e-14);
    assert!((g(0.03) - 1.2).abs() < 1e-14);
    assert!((g(-0.02) + 0.6).abs() < 1e-14);
    // A modal model's coordinate by name, with the modal stiffness.
    let m = with_nonlinear(
        "goland",
        json!([{"coordinate": "torsion1", "kind": "polynomial", "cubic": 1.0}]),
    );
    let names = m.system().structure().names();
    let j = names.iter().position(|n| n == "torsion1").unwrap();
    assert_eq!(m.nonlinearities()[0].row[j], 1.0);
    assert_eq!(
        m.nonlinearities()[0].stiffness,
        m.system().structure().stiffness()[(j, j)]
    );
}

#[test]
fn bad_nonlinear_blocks_are_refused_with_the_field() {
    for (block, needles) in [
        (
            json!([{"coordinate": "flap", "kind": "freeplay", "gap": -0.01}]),
            vec!["nonlinear[0].gap", "-0.01", ">= 0"],
        ),
        (
            json!([{"coordinate": "flap", "kind": "tabulated",
                    "displacement": [-1.0, 0.5, 0.2], "force": [0.0, 0.0, 0.0]}]),
            vec!["nonlinear[0].displacement[2]", "increasing"],
        ),
        (
            json!([{"coordinate": "aileron", "kind": "freeplay", "gap": 0.01}]),
            vec![
                "nonlinear[0].coordinate",
                "aileron",
                "plunge",
                "pitch",
                "flap",
            ],
        ),
        (
            json!([{"coordinate": "pitch", "kind": "piecewise_linear",
                    "breakpoints": [-0.1, 0.1], "slopes": [1.0, 0.0]}]),
            vec!["nonlinear[0].slopes", "2 slopes for 2 breakpoints", "3"],
        ),
        (
            json!([{"coordinate": "pitch", "kind": "cubic", "cubic": 1.0}]),
            vec!["nonlinear[0].kind", "polynomial"],
        ),
        (
            json!([{"coordinate": "pitch", "kind": "freeplay", "gap": 0.1, "cubic": 1.0}]),
            vec!["nonlinear[0].cubic", "`gap`, `offset`"],
        ),
        (
            json!([{"row": [0.0, 1.0, 0.0], "kind": "freeplay", "gap": 0.1}]),
            vec!["nonlinear[0].stiffness", "row"],
        ),
        (
            json!([{"row": [0.0, 1.0], "stiffness": 1.0, "kind": "freeplay", "gap": 0.1}]),
            vec!["nonlinear[0].row", "2 entries", "3"],
        ),
        (
            json!([{"kind": "freeplay", "gap": 0.1}]),
            vec!["nonlinear[0].coordinate", "missing"],
        ),
        (
            json!([{"coordinate": "pitch", "kind": "freeplay"}]),
            vec!["nonlinear[0].gap", "missing"],
        ),
        (
            json!([{"coordinate": "pitch", "kind": "freeplay", "gap": 0.1, "gpa": 1}]),
            vec!["gpa"],
        ),
        (
            json!([{"coordinate": "pitch", "kind": "polynomial", "cubic": 1.0, "stiffness": -3.0}]),
            vec!["nonlinear[0].stiffness", "-3.0", "> 0"],
        ),
    ] {
        let e = load_error("conner_flap", block.clone());
        for n in &needles {
            assert!(e.contains(n), "{block}: `{n}` not in: {e}");
        }
    }
    // No flap, no flap coordinate.
    let e = load_error(
        "wind_tunnel_wing",
        json!([{"coordinate": "flap", "kind": "freeplay", "gap": 0.01}]),
    );
    assert!(e.contains("`plunge` or `pitch`"), "{e}");
}

/// JSON has no NaN: the library refuses one wherever a number goes.
#[test]
fn nan_parameters_are_refused() {
    let bad = [
        ForceLaw::Freeplay {
            gap: f64::NAN,
            offset: 0.0,
        },
        ForceLaw::Freeplay {
            gap: 0.1,
            offset: f64::NAN,
        },
        ForceLaw::Polynomial {
            linear: 1.0,
            cubic: f64::NAN,
            quintic: 0.0,
        },
        ForceLaw::PiecewiseLinear {
            breakpoints: vec![f64::NAN],
            slopes: vec![1.0, 0.0],
        },
        ForceLaw::Tabulated {
            displacement: vec![0.0, 1.0],
            force: vec![0.0, f64::NAN],
        },
    ];
    for law in bad {
        let e = Nonlinearity::new("pitch", vec![0.0, 1.0], 1.0, law.clone())
            .unwrap_err()
            .to_string();
        assert!(e.contains("NaN"), "{law:?}: {e}");
    }
    let e = Nonlinearity::new(
        "pitch",
        vec![0.0, f64::NAN],
        1.0,
        ForceLaw::Polynomial {
            linear: 1.0,
            cubic: 0.0,
            quintic: 0.0,
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("row[1]"), "{e}");
}

/// A piecewise-linear law with one slope s on pitch is the linear model with k_θ·s: the exact
/// run equals the linear state space of that model (through the row, the spring and the
/// inputs of the route). Measured: 3.4e-14 (pitch) and 1.4e-14 (plunge) of the release over 2 s.
#[test]
fn one_slope_is_the_linear_model_with_that_spring() {
    const ROUTE_RTOL: f64 = 1e-12;
    for (coord, field, i) in [("pitch", "k_theta", 1), ("plunge", "k_h", 0)] {
        let s = 0.6;
        let nl = with_nonlinear(
            "wind_tunnel_wing",
            json!([{"coordinate": coord, "kind": "piecewise_linear", "breakpoints": [], "slopes": [s]}]),
        );
        let k0 = nl.section().unwrap();
        let k = if i == 1 { k0.k_theta } else { k0.k_h };
        let soft = model_edited("wind_tunnel_wing", |v| {
            v["section"][field] = json!(k * s);
        });
        let speed = 12.0;
        // The same fit for both (the case refines each model's fit against its own p-k).
        let fitted = nl.case().unwrap().fit(false).unwrap();
        let ss = fitted.state_space(nl.system(), speed).unwrap();
        let ss_soft = fitted.state_space(soft.system(), speed).unwrap();
        let fb = feedbacks(&nl, &ss);
        let x0 = released(&ss, 1, 0.05);
        let run = integrate(&ss, &fb, &x0, &RunSettings::new(2.0, 1e-3)).unwrap();
        let (phi, _, _) = fluttersim::sim::discretize(ss_soft.a(), ss_soft.b(), 1e-3);
        let mut x = x0.clone();
        let mut worst: f64 = 0.0;
        for xs in run.states.iter().skip(1) {
            x = &phi * &x;
            worst = worst.max((xs - &x).amax() / x0.amax());
        }
        within(
            &format!("{coord}: one slope vs the linear model with that spring"),
            worst,
            ROUTE_RTOL,
        );
    }
}

/// A table of a freeplay (end slopes k) is that freeplay: the same segments, the same run.
/// Measured: 1.3e-12 (the extra breakpoints split steps: rounding).
#[test]
fn a_tabulated_freeplay_is_the_freeplay() {
    const SAME_RTOL: f64 = 1e-11;
    let d = 0.037;
    let fp = with_nonlinear(
        "conner_flap",
        json!([{"coordinate": "flap", "kind": "freeplay", "gap": d}]),
    );
    let k = fp.section().unwrap().flap.unwrap().k_beta;
    let tab = with_nonlinear(
        "conner_flap",
        json!([{"coordinate": "flap", "kind": "tabulated",
                "displacement": [-2.0 * d, -d, d, 2.0 * d], "force": [-k * d, 0.0, 0.0, k * d]}]),
    );
    let ss = state_space(&fp, 15.0);
    let x0 = released(&ss, 2, 3.0 * d);
    let a = integrate(&ss, &feedbacks(&fp, &ss), &x0, &RunSettings::new(1.0, 1e-3)).unwrap();
    let b = integrate(
        &ss,
        &feedbacks(&tab, &ss),
        &x0,
        &RunSettings::new(1.0, 1e-3),
    )
    .unwrap();
    assert!(a.switches.len() > 10);
    // The table has two more breakpoints (±2δ) where nothing changes.
    let worst = a
        .states
        .iter()
        .zip(&b.states)
        .map(|(p, q)| (p - q).amax() / x0.amax())
        .fold(0.0, f64::max);
    within("tabulated freeplay vs freeplay", worst, SAME_RTOL);
}

/// A polynomial of degree 1 (linear = 0.5) is piecewise linear: the adaptive integrator (at
/// 1e-10, restarted at each 1 ms sample) against the exact propagation of the same law.
/// Measured: 1.8e-9 of the largest state over 5 s (2.2e-9 at rtol 1e-6 and 1e-8, where the
/// 1 ms step bounds the error; 1.8e-11 at 1e-12).
#[test]
fn the_adaptive_integrator_agrees_with_the_exact_one_on_a_linear_law() {
    const ADAPTIVE_VS_EXACT: f64 = 2e-8;
    let m = with_nonlinear(
        "wind_tunnel_wing",
        json!([{"coordinate": "pitch", "kind": "polynomial", "linear": 0.5}]),
    );
    let ss = state_space(&m, 15.0);
    let fb = feedbacks(&m, &ss);
    let x0 = released(&ss, 1, 0.05);
    let mut s = RunSettings::new(5.0, 1e-3);
    s.method = Method::Exact;
    let exact = integrate(&ss, &fb, &x0, &s).unwrap();
    s.method = Method::Adaptive { rtol: 1e-10 };
    let adaptive = integrate(&ss, &fb, &x0, &s).unwrap();
    assert_eq!(exact.method, "exact");
    assert_eq!(adaptive.method, "dopri5");
    let largest = exact.states.iter().map(|x| x.amax()).fold(0.0, f64::max);
    let worst = exact
        .states
        .iter()
        .zip(&adaptive.states)
        .map(|(p, q)| (p - q).amax() / largest)
        .fold(0.0, f64::max);
    within(
        "polynomial degree 1: Dopri5 vs exact",
        worst,
        ADAPTIVE_VS_EXACT,
    );
    // A cubic has no exact path.
    let m = with_nonlinear(
        "wind_tunnel_wing",
        json!([{"coordinate": "pitch", "kind": "polynomial", "cubic": 3.0}]),
    );
    s.method = Method::Exact;
    let e = integrate(&ss, &feedbacks(&m, &ss), &x0, &s)
        .unwrap_err()
        .to_string();
    assert!(e.contains("piecewise-linear"), "{e}");
}

/// The cubic section's LCO with the default tolerance against a converged reference (1e-12).
/// Measured: 3.0e-9 of the largest state after 200 nondimensional time units.
#[test]
fn the_cubic_run_is_converged() {
    const CONVERGED_RTOL: f64 = 1e-7;
    let m = model("lee_price_wong_cubic");
    let ss = state_space(&m, 7.0);
    let fb = feedbacks(&m, &ss);
    let x0 = released(&ss, 1, 0.1);
    let mut s = RunSettings::new(200.0, 0.05);
    let default = integrate(&ss, &fb, &x0, &s).unwrap();
    s.method = Method::Adaptive { rtol: 1e-12 };
    let tight = integrate(&ss, &fb, &x0, &s).unwrap();
    let scale = tight.states.iter().map(|x| x.amax()).fold(0.0, f64::max);
    let e = (default.states.last().unwrap() - tight.states.last().unwrap()).amax() / scale;
    within("cubic LCO: rtol 1e-10 vs 1e-12", e, CONVERGED_RTOL);
}

struct Lco {
    amplitude: f64,
    omega: f64,
    status: LcoStatus,
    spread: f64,
}

/// The settled pitch LCO of `m` at `speed` by time integration (long enough to settle).
fn pitch_lco(m: &Model, speed: f64, theta0: f64, duration: f64, dt: f64) -> Lco {
    let ss = state_space(m, speed);
    let fb = feedbacks(m, &ss);
    let x0 = released(&ss, 1, theta0);
    let run = integrate(&ss, &fb, &x0, &RunSettings::new(duration, dt)).unwrap();
    let theta = coordinate(&ss, &fb[0], &run);
    let meas = measure(
        &run.t,
        std::slice::from_ref(&theta),
        &["theta".to_string()],
        0,
        theta0,
        false,
        &LcoSettings {
            from_fraction: 0.8,
            ..LcoSettings::default()
        },
    );
    Lco {
        amplitude: meas.amplitudes[0].first_harmonic,
        omega: meas
            .frequency_hz
            .map_or(0.0, |f| 2.0 * std::f64::consts::PI * f),
        status: meas.status,
        spread: meas.amplitude_spread.unwrap_or(f64::NAN),
    }
}

/// Above the linear flutter speed the hardening cubic pitch spring bounds the flutter in a
/// limit cycle. Against the first harmonic of the settled pitch response, harmonic balance
/// with the odd harmonics 1, 3, 5 is within 2.5e-8, 9.0e-7 and 4.7e-5 in amplitude at
/// U* = 6.5, 7, 8 (frequency 1e-6 … 4e-5); the describing function alone (one harmonic)
/// within 0.70 %, 2.4 % and 6.0 % (the third harmonic it leaves out grows with the amplitude:
/// |Y3|/|Y1| = 1.3 %, 4.2 %, 9.4 %).
#[test]
fn harmonic_balance_predicts_the_cubic_lco() {
    const HB_AMPLITUDE_RTOL: f64 = 5e-4;
    const HB_FREQUENCY_RTOL: f64 = 5e-4;
    const ONE_HARMONIC_RTOL: f64 = 0.1;
    let m = model("lee_price_wong_cubic");
    for speed in [6.5, 7.0, 8.0] {
        let ti = pitch_lco(&m, speed, 0.05, 1500.0, 0.05);
        assert_eq!(
            ti.status,
            LcoStatus::Settled,
            "U* = {speed}: spread {}",
            ti.spread
        );
        let ss = state_space(&m, speed);
        let fb = feedbacks(&m, &ss);
        let hb = balance::solve(&ss, &fb[0], 1e-3, 3.0, 200).unwrap();
        assert_eq!(hb.len(), 1, "{hb:?}");
        assert!(hb[0].stable);
        println!(
            "U* = {speed}: time integration {:.6} rad at {:.5}, harmonic balance {:.6} at {:.5}",
            ti.amplitude, ti.omega, hb[0].amplitude, hb[0].omega
        );
        let multi = balance::refine(&ss, &fb[0], &hb[0], 3).unwrap();
        println!(
            "  with harmonics 1, 3, 5: {:.6} rad at {:.5} (|Y3|/|Y1| = {:.2e}, {} iterations)",
            multi.amplitude,
            multi.omega,
            multi.harmonics[1] / multi.harmonics[0],
            multi.iterations
        );
        println!(
            "  one harmonic off by {:.2e}, three by {:.2e}",
            rel(hb[0].amplitude, ti.amplitude),
            rel(multi.amplitude, ti.amplitude)
        );
        assert!(rel(hb[0].amplitude, ti.amplitude) < ONE_HARMONIC_RTOL);
        within(
            &format!("cubic LCO amplitude at U* = {speed}: HB (1, 3, 5) vs time integration"),
            rel(multi.amplitude, ti.amplitude),
            HB_AMPLITUDE_RTOL,
        );
        within(
            &format!("cubic LCO frequency at U* = {speed}: HB vs time integration"),
            rel(multi.omega, ti.omega),
            HB_FREQUENCY_RTOL,
        );
    }
}

/// Below the linear flutter speed a hardening cubic decays (a supercritical Hopf bifurcation:
/// no LCO below flutter), and harmonic balance finds none.
#[test]
fn below_flutter_the_hardening_cubic_decays() {
    let m = model("lee_price_wong_cubic");
    let ti = pitch_lco(&m, 5.5, 0.2, 1500.0, 0.05);
    assert_eq!(ti.status, LcoStatus::Decayed);
    let ss = state_space(&m, 5.5);
    let hb = balance::solve(&ss, &feedbacks(&m, &ss)[0], 1e-3, 3.0, 200).unwrap();
    assert!(hb.is_empty(), "{hb:?}");
}

/// For a pure cubic `k(α + βα³)` the amplitude scales as β^(−1/2): α/√β... exactly, since
/// `y = z/√β` maps one model onto the other. Measured: 0 (β = 3 and 12: the factor √4 = 2 is
/// exact in floating point, and the tolerances scale with the law's scale too).
#[test]
fn the_pure_cubic_amplitude_scales_as_beta_to_the_minus_half() {
    const SCALING_RTOL: f64 = 1e-6;
    let a = pitch_lco(&model("lee_price_wong_cubic"), 7.0, 0.05, 1000.0, 0.05);
    let beta = 12.0;
    let m = model_edited("lee_price_wong_cubic", |v| {
        v["nonlinear"][0]["cubic"] = json!(beta);
    });
    // The same initial condition in scaled units: θ0/√(β/3).
    let b = pitch_lco(&m, 7.0, 0.05 / (beta / 3.0_f64).sqrt(), 1000.0, 0.05);
    let scaled = b.amplitude * (beta / 3.0_f64).sqrt();
    within(
        "pure cubic: A·√β invariant",
        rel(scaled, a.amplitude),
        SCALING_RTOL,
    );
}

/// A freeplay's LCO amplitude is proportional to its gap (the model is homogeneous of degree
/// one in (δ, x)): Conner's section at 18 m/s, δ and 2.5δ, releases scaled alike. Measured:
/// 7.4e-16.
#[test]
fn the_freeplay_amplitude_scales_with_the_gap() {
    const SCALING_RTOL: f64 = 1e-9;
    let amp = |gap: f64| {
        let m = with_nonlinear(
            "conner_flap",
            json!([{"coordinate": "flap", "kind": "freeplay", "gap": gap}]),
        );
        let ss = state_space(&m, 18.0);
        let fb = feedbacks(&m, &ss);
        let x0 = released(&ss, 2, 1.5 * gap);
        let run = integrate(&ss, &fb, &x0, &RunSettings::new(12.0, 1e-3)).unwrap();
        let beta = coordinate(&ss, &fb[0], &run);
        let meas = measure(
            &run.t,
            std::slice::from_ref(&beta),
            &["beta".into()],
            0,
            1.5 * gap,
            false,
            &LcoSettings::default(),
        );
        assert_eq!(meas.status, LcoStatus::Settled, "{meas:?}");
        meas.amplitude()
    };
    let (a, b) = (amp(0.01), amp(0.025));
    println!("freeplay LCO: {:.6} gaps", a / 0.01);
    within(
        "freeplay LCO amplitude / gap",
        rel(b / 0.025, a / 0.01),
        SCALING_RTOL,
    );
}

/// A freeplay on a mode of a 48-state model (Goland's wing, 8 modes, 4 lags): the exact
/// switching against Dopri5 at 1e-12, blind to the switches, over 0.5 s at 130 m/s (near
/// flutter). Measured: 2.2e-10 of the largest state, 20 switches.
#[test]
fn many_states_freeplay_on_a_mode_agrees_with_dopri5() {
    const MANY_STATES_RTOL: f64 = 2e-9;
    let m = with_nonlinear(
        "goland",
        json!([{"coordinate": "torsion1", "kind": "freeplay", "gap": 0.002}]),
    );
    let ss = state_space(&m, 130.0);
    assert!(ss.states() >= 40);
    let fb = feedbacks(&m, &ss);
    let j = m
        .system()
        .structure()
        .names()
        .iter()
        .position(|n| n == "torsion1")
        .unwrap();
    let x0 = released(&ss, j, 0.01);
    let mut s = RunSettings::new(0.5, 1e-3);
    let exact = integrate(&ss, &fb, &x0, &s).unwrap();
    s.method = Method::Adaptive { rtol: 1e-12 };
    let adaptive = integrate(&ss, &fb, &x0, &s).unwrap();
    let largest = exact.states.iter().map(|x| x.amax()).fold(0.0, f64::max);
    let worst = exact
        .states
        .iter()
        .zip(&adaptive.states)
        .map(|(p, q)| (p - q).amax() / largest)
        .fold(0.0, f64::max);
    println!(
        "{} switches on {} states",
        exact.switches.len(),
        ss.states()
    );
    assert!(exact.switches.len() > 4);
    within(
        "Goland torsion1 freeplay: exact vs Dopri5",
        worst,
        MANY_STATES_RTOL,
    );
}

/// The switching times and states do not depend on the output step: Conner's freeplay over
/// 1 s at dt = 1 ms and 0.1 ms (ten times as many steps, each switch bracketed differently).
/// Measured: times within 4.6e-15 s (46 switches), the states within 2.2e-13 of the largest.
#[test]
fn switching_times_do_not_depend_on_the_step() {
    const TIME_TOL_S: f64 = 1e-12;
    const STATE_RTOL: f64 = 1e-11;
    let m = with_nonlinear(
        "conner_flap",
        json!([{"coordinate": "flap", "kind": "freeplay", "gap": 0.037}]),
    );
    let ss = state_space(&m, 15.0);
    let fb = feedbacks(&m, &ss);
    let x0 = released(&ss, 2, 3.0 * 0.037);
    let coarse = integrate(&ss, &fb, &x0, &RunSettings::new(1.0, 1e-3)).unwrap();
    let fine = integrate(&ss, &fb, &x0, &RunSettings::new(1.0, 1e-4)).unwrap();
    assert_eq!(coarse.switches.len(), fine.switches.len());
    assert!(coarse.switches.len() > 20);
    let dt = coarse
        .switches
        .iter()
        .zip(&fine.switches)
        .map(|(a, b)| (a.t_s - b.t_s).abs())
        .fold(0.0, f64::max);
    let largest = coarse.states.iter().map(|x| x.amax()).fold(0.0, f64::max);
    // The states at the common samples (every 10th fine one).
    let dx = coarse
        .states
        .iter()
        .zip(fine.states.iter().step_by(10))
        .map(|(a, b)| (a - b).amax() / largest)
        .fold(0.0, f64::max);
    println!("{} switches", coarse.switches.len());
    within("switching times, dt = 1 ms vs 0.1 ms (s)", dt, TIME_TOL_S);
    within("states, dt = 1 ms vs 0.1 ms", dx, STATE_RTOL);
}

/// The describing function of a freeplay computed segment by segment equals the closed form
/// `k (1 − (2/π)(asin(δ/A) + (δ/A)√(1 − δ²/A²)))`, and a cubic's is `k(1 + ¾βA²)`.
/// Measured: 2.0e-16 (freeplay), 0 (cubic).
#[test]
fn describing_functions_match_their_closed_forms() {
    const DF_RTOL: f64 = 1e-13;
    let (k, d) = (3.9, 0.037);
    let fp = ForceLaw::Freeplay {
        gap: d,
        offset: 0.0,
    };
    let mut worst: f64 = 0.0;
    for a in [1.0001 * d, 1.5 * d, 3.0 * d, 30.0 * d] {
        let r = d / a;
        let closed = k * (1.0 - 2.0 / std::f64::consts::PI * (r.asin() + r * (1.0 - r * r).sqrt()));
        worst = worst.max((balance::describing_function(&fp, k, a) - closed).abs() / k);
    }
    assert!(balance::describing_function(&fp, k, 0.5 * d).abs() < 1e-15 * k);
    within("freeplay describing function", worst, DF_RTOL);
    let cubic = ForceLaw::Polynomial {
        linear: 1.0,
        cubic: 3.0,
        quintic: 0.0,
    };
    let e = rel(
        balance::describing_function(&cubic, k, 0.3),
        k * (1.0 + 0.75 * 3.0 * 0.09),
    );
    within("cubic describing function", e, DF_RTOL);
    // An offset freeplay is not odd: harmonic balance refuses it.
    assert!(!balance::is_odd(
        &ForceLaw::Freeplay {
            gap: d,
            offset: 0.01
        },
        k
    ));
}

/// The freeplay's limit cycle on Conner's section: harmonic balance refined with the harmonics
/// 1, 3, 5 against the first harmonic of β by exact time integration, at 14, 18 and 22 m/s.
/// Measured: 2.0e-4, 3.9e-4, 2.9e-4 in amplitude, ≤ 2.4e-4 in frequency (one harmonic alone:
/// 2.5–2.7 %; the kinks of the law put energy in every odd harmonic).
#[test]
fn harmonic_balance_predicts_the_freeplay_lco() {
    const FREEPLAY_HB_RTOL: f64 = 4e-3;
    let m = model("conner_flap_freeplay");
    let gap = 0.037;
    for u in [14.0, 18.0, 22.0] {
        let ss = state_space(&m, u);
        let fb = feedbacks(&m, &ss);
        let x0 = released(&ss, 2, 1.5 * gap);
        let run = integrate(&ss, &fb, &x0, &RunSettings::new(30.0, 1e-3)).unwrap();
        let beta = coordinate(&ss, &fb[0], &run);
        let meas = measure(
            &run.t,
            std::slice::from_ref(&beta),
            &["beta".into()],
            0,
            1.5 * gap,
            false,
            &LcoSettings::default(),
        );
        assert_eq!(meas.status, LcoStatus::Settled, "{meas:?}");
        let ti = meas.amplitudes[0].first_harmonic;
        let ti_omega = 2.0 * std::f64::consts::PI * meas.frequency_hz.unwrap();
        let hb = balance::solve(&ss, &fb[0], 1.0001 * gap, 100.0 * gap, 300).unwrap();
        let stable: Vec<_> = hb.iter().filter(|h| h.stable).collect();
        assert_eq!(stable.len(), 1, "{hb:?}");
        let multi = balance::refine(&ss, &fb[0], stable[0], 3).unwrap();
        println!(
            "U = {u}: time integration {ti:.6} at {ti_omega:.4}; HB one harmonic {:.6}, three {:.6} at {:.4}",
            stable[0].amplitude, multi.amplitude, multi.omega
        );
        within(
            &format!("freeplay LCO at {u} m/s: HB (1, 3, 5) vs time integration"),
            rel(multi.amplitude, ti),
            FREEPLAY_HB_RTOL,
        );
        within(
            &format!("freeplay LCO frequency at {u} m/s"),
            rel(multi.omega, ti_omega),
            FREEPLAY_HB_RTOL,
        );
    }
}
