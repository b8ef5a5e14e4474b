//! Sensor filters of a controller (`"filters"` in the controller file, fluttersim::control::
//! filters); python-control checks the same filtered loop in CI
//! (`check_sensor_filters` in tests/python/check_control.py).

mod common;

use common::{model, within};
use fluttersim::control::{
    close_loop, closed_loop_sweep, closed_state_space, margins, plant_with_actuators,
    spectral_abscissa, ControlError, Lti,
};
use fluttersim::linalg::eigenvalues_real;
use nalgebra::DMatrix;
use num_complex::Complex64;

/// The suppression controller (`-1.5 θ + 0.4 ḣ`), with `filters` (a JSON object) if given.
fn suppression(filters: Option<serde_json::Value>) -> Lti {
    let path = common::repo_path("models/controllers/conner_flap_suppression.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    if let Some(f) = filters {
        v["filters"] = f;
    }
    Lti::from_json(&v.to_string(), "suppression").unwrap()
}

fn plant(m: &fluttersim::Model, fitted: &fluttersim::case::LinearModel, u: f64) -> Lti {
    let ss = fitted.state_space(m.system(), u).unwrap();
    plant_with_actuators(&Lti::from_state_space(&ss), &m.actuators()).unwrap()
}

const TAU_THETA: f64 = 0.004;

fn filters() -> serde_json::Value {
    serde_json::json!({"theta": {"time_constant": TAU_THETA}, "h_dot": {"corner_hz": 30.0}})
}

/// A filtered static gain is `K / (τs + 1)` per sensor, and `corner_hz` is `τ = 1/(2π f_c)`.
/// Measured: 1.8e-16 of |K F| against the hand-written product at 5 frequencies.
#[test]
fn a_filtered_gain_is_the_gain_times_the_low_pass() {
    const TF_RTOL: f64 = 1e-14;
    let (k, kf) = (suppression(None), suppression(Some(filters())));
    assert_eq!(kf.states(), 2);
    let tau_h = 1.0 / (std::f64::consts::TAU * 30.0);
    assert_eq!(kf.a[(1, 1)], -1.0 / tau_h);
    assert_eq!(kf.a[(0, 0)], -1.0 / TAU_THETA);
    let mut worst: f64 = 0.0;
    for w in [0.0, 3.0, 40.0, 250.0, 4000.0] {
        let s = Complex64::new(0.0, w);
        let (g, gf) = (k.eval(s).unwrap(), kf.eval(s).unwrap());
        let by_hand = [
            g[(0, 0)] / (s * TAU_THETA + 1.0),
            g[(0, 1)] / (s * tau_h + 1.0),
        ];
        for j in 0..2 {
            worst = worst.max((gf[(0, j)] - by_hand[j]).norm() / by_hand[j].norm());
        }
    }
    println!("filtered gain vs K/(tau s + 1): {worst:.2e}");
    within("filtered gain vs K/(tau s + 1)", worst, TF_RTOL);
}

/// With zero gain, the filtered closed loop is the open loop plus the filter poles: its matrix
/// is block lower triangular with the open loop's matrix (bit for bit) and `−1/τ` on the
/// filters' diagonal, so its spectrum is the open loop's and `−1/τ`. Eigenvalues: measured
/// 1.0e-14 of the spectral radius (the two spectra, each computed by the general solver).
#[test]
fn a_zero_gain_filtered_loop_is_the_open_loop_plus_the_filter_poles() {
    const SPECTRUM_RTOL: f64 = 1e-13;
    let m = model("conner_flap_ase");
    let fitted = m.case().unwrap().fit(false).unwrap();
    let p = plant(&m, &fitted, 20.0);
    let zero = suppression(Some(filters())).scaled(0.0);
    let a = close_loop(&p, &zero, "zero").unwrap().a;
    let n = p.states();
    assert_eq!(a.nrows(), n + 2);
    assert_eq!(a.view((0, 0), (n, n)), p.a);
    assert!(a.view((0, n), (n, 2)).iter().all(|v| *v == 0.0));
    let tau_h = 1.0 / (std::f64::consts::TAU * 30.0);
    assert_eq!(a[(n, n)], -1.0 / TAU_THETA);
    assert_eq!(a[(n + 1, n + 1)], -1.0 / tau_h);
    let mut expected = eigenvalues_real(&p.a, || "open".into()).unwrap();
    expected.push(Complex64::new(-1.0 / TAU_THETA, 0.0));
    expected.push(Complex64::new(-1.0 / tau_h, 0.0));
    let mut got = eigenvalues_real(&a, || "closed".into()).unwrap();
    let radius = expected.iter().map(|v| v.norm()).fold(0.0, f64::max);
    let mut worst: f64 = 0.0;
    for e in &expected {
        let (i, d) = got
            .iter()
            .enumerate()
            .map(|(i, g)| (i, (g - e).norm()))
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .unwrap();
        worst = worst.max(d / radius);
        got.swap_remove(i);
    }
    println!("zero-gain filtered loop vs open loop + filter poles: {worst:.2e}");
    within("zero-gain spectrum", worst, SPECTRUM_RTOL);
}

/// The filtered closed loop's flutter point against an independent route: at the reported
/// speed and frequency the single-loop characteristic equation `1 − Σ K_j F_j(iω) G_j(iω) = 0`
/// holds, with `F_j = 1/(iωτ_j + 1)` written by hand and `G` the unfiltered plant's frequency
/// response. Measured |1 + L| = 4.4e-12 (the speed bisected to 1e-12). With these filters the
/// closed-loop flutter speed is 29.723 m/s at 27.25 rad/s (27.342 m/s at 32.96 rad/s
/// unfiltered): the filters' lag changes the loop, which the margins see too.
#[test]
fn the_filtered_flutter_point_solves_the_characteristic_equation() {
    const CHAR_TOL: f64 = 5e-11;
    let m = model("conner_flap_ase");
    let fitted = m.case().unwrap().fit(false).unwrap();
    let speeds = m.sweep().speeds();
    let kf = suppression(Some(filters()));
    let sweep = |k: &Lti| {
        closed_loop_sweep(&speeds, &|u| {
            Ok(close_loop(&plant(&m, &fitted, u), k, "k")?.a)
        })
        .unwrap()
        .first_instability()
        .cloned()
        .unwrap()
    };
    let (plain, filtered) = (sweep(&suppression(None)), sweep(&kf));
    println!(
        "closed-loop flutter: unfiltered {:.8} m/s at {:.6} rad/s, filtered {:.8} m/s at {:.6} rad/s",
        plain.speed, plain.frequency, filtered.speed, filtered.frequency
    );
    assert!(filtered.frequency > 0.0 && filtered.speed != plain.speed);
    let p = plant(&m, &fitted, filtered.speed);
    let s = Complex64::new(0.0, filtered.frequency);
    let g = p.eval(s).unwrap();
    let command = p.inputs.iter().position(|i| i == "flap_command").unwrap();
    let tau_h = 1.0 / (std::f64::consts::TAU * 30.0);
    let mut kfg = Complex64::new(0.0, 0.0);
    for (sensor, gain, tau) in [("theta", -1.5, TAU_THETA), ("h_dot", 0.4, tau_h)] {
        let y = p.outputs.iter().position(|o| o == sensor).unwrap();
        kfg += gain * g[(y, command)] / (s * tau + 1.0);
    }
    let residual = (Complex64::new(1.0, 0.0) - kfg).norm();
    println!("|1 + L(i omega_f)| = {residual:.2e}");
    within(
        "characteristic equation at the flutter point",
        residual,
        CHAR_TOL,
    );
    // The margins see the filter: the smallest gain margin > 1 at 20 m/s is the gain at which
    // the filtered loop becomes unstable there.
    let p20 = plant(&m, &fitted, 20.0);
    let w_ref = m.system().frequency_scale().unwrap();
    let mg = margins(&p20, &kf, "k", (1e-3 * w_ref, 1e3 * w_ref), 4000).unwrap();
    let smallest = mg
        .gain
        .iter()
        .map(|g| g.1)
        .filter(|g| *g > 1.0)
        .fold(f64::INFINITY, f64::min);
    let unstable = |g: f64| {
        spectral_abscissa(&close_loop(&p20, &kf.scaled(g), "k").unwrap().a)
            .unwrap()
            .0
            > 0.0
    };
    // Measured: stable at 0.999 and unstable at 1.001 of the margin.
    assert!(
        !unstable(smallest * 0.999) && unstable(smallest * 1.001),
        "{smallest}"
    );
}

/// `simulate --controller` integrates the filtered loop: its state space has the filter states.
#[test]
fn the_closed_state_space_carries_the_filter_states() {
    let m = model("conner_flap_ase");
    let fitted = m.case().unwrap().fit(false).unwrap();
    let ss = fitted.state_space(m.system(), 20.0).unwrap();
    let plain = closed_state_space(&ss, &m.actuators(), &suppression(None), "k").unwrap();
    let filtered =
        closed_state_space(&ss, &m.actuators(), &suppression(Some(filters())), "k").unwrap();
    assert_eq!(filtered.a().nrows(), plain.a().nrows() + 2);
}

#[test]
fn bad_filters_are_refused_with_the_field() {
    let base = r#""inputs": ["theta"], "outputs": ["flap_command"], "gain": [[1.0]]"#;
    let cases = [
        (r#"{"beta": {"corner_hz": 30}}"#, "filters.beta"),
        (r#"{"theta": {"corner_hz": 0}}"#, "filters.theta.corner_hz"),
        (r#"{"theta": {"corner_hz": -3}}"#, "filters.theta.corner_hz"),
        (
            r#"{"theta": {"time_constant": 0}}"#,
            "filters.theta.time_constant",
        ),
        (
            r#"{"theta": {"time_constant": -0.1}}"#,
            "filters.theta.time_constant",
        ),
        (r#"{"theta": {"time_constant": 1e999}}"#, "(file)"),
        (r#"{"theta": {}}"#, "filters.theta"),
        (
            r#"{"theta": {"corner_hz": 3, "time_constant": 0.1}}"#,
            "filters.theta",
        ),
        (r#"{"theta": {"corner": 3}}"#, "(file)"),
    ];
    for (filters, field) in cases {
        let text = format!(r#"{{{base}, "filters": {filters}}}"#);
        let e = Lti::from_json(&text, "k.json").unwrap_err();
        let msg = e.to_string();
        println!("{filters} -> {msg}");
        assert!(msg.contains(&format!("`{field}`")), "{msg}");
        assert!(matches!(e, ControlError::Invalid { .. }), "{e:?}");
    }
    // No filters, or an empty object, leaves the controller as it was.
    let plain = Lti::from_json(&format!("{{{base}}}"), "k").unwrap();
    let empty = Lti::from_json(&format!(r#"{{{base}, "filters": {{}}}}"#), "k").unwrap();
    assert_eq!(plain, empty);
    assert_eq!(plain.a, DMatrix::<f64>::zeros(0, 0));
}
