//! Transfer-function actuators (`"actuator": {"numerator": [...], "denominator": [...]}`);
//! python-control checks their realization in CI (`check_transfer_actuator` in
//! tests/python/check_control.py).

mod common;

use common::within;
use fluttersim::control::{
    close_loop, closed_loop_sweep, limits, plant_with_actuators, ActuatorDynamics, Lti,
};
use fluttersim::Model;
use num_complex::Complex64;

fn with_actuator(actuator: serde_json::Value) -> Result<Model, String> {
    let text = std::fs::read_to_string(common::repo_path("models/conner_flap_ase.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["section"]["flap"]["actuator"] = actuator;
    Model::from_json_str(&v.to_string(), "tf.json").map_err(|err| {
        let mut e = err.to_string();
        let mut source = std::error::Error::source(&err);
        while let Some(s) = source {
            e += &format!(": {s}");
            source = s.source();
        }
        e
    })
}

fn plant(m: &Model, fitted: &fluttersim::case::LinearModel, u: f64) -> Lti {
    let ss = fitted.state_space(m.system(), u).unwrap();
    plant_with_actuators(&Lti::from_state_space(&ss), &m.actuators()).unwrap()
}

/// `1/(τs + 1)` as a transfer function is the `time_constant` actuator: the same A (bit for
/// bit: −(1/τ)), the same frequency response of the plant with it, and the same closed-loop
/// flutter point (the two realizations differ by a scaling of the actuator state by 1/τ).
/// Measured: the response 5.9e-15 (the brief's 1e-14); speed 0; frequency 3.5e-14, the
/// eigenvalue solver's round-off on the two differently scaled matrices (tolerance FREQ_RTOL).
#[test]
fn a_first_order_transfer_function_is_the_time_constant_actuator() {
    const SAME_RTOL: f64 = 1e-14;
    const FREQ_RTOL: f64 = 5e-13;
    let tau = 0.005;
    let first = with_actuator(serde_json::json!({"time_constant": tau})).unwrap();
    let tf =
        with_actuator(serde_json::json!({"numerator": [1.0], "denominator": [tau, 1.0]})).unwrap();
    let (la, lb) = (first.actuators()[0].lti(), tf.actuators()[0].lti());
    assert_eq!(la.a, lb.a);
    let fitted = first.case().unwrap().fit(false).unwrap();
    let (pa, pb) = (plant(&first, &fitted, 20.0), plant(&tf, &fitted, 20.0));
    let mut worst: f64 = 0.0;
    for w in [0.0, 1.0, 30.0, 200.0, 5000.0] {
        let s = Complex64::new(0.0, w);
        let (ga, gb) = (pa.eval(s).unwrap(), pb.eval(s).unwrap());
        let scale = ga.iter().map(|v| v.norm()).fold(0.0, f64::max);
        worst = worst.max((ga - gb).iter().map(|v| v.norm()).fold(0.0, f64::max) / scale);
    }
    println!("TF vs time_constant, plant response: {worst:.2e}");
    within(
        "first-order TF vs time_constant, response",
        worst,
        SAME_RTOL,
    );
    let k = Lti::from_json(
        &std::fs::read_to_string(common::repo_path(
            "models/controllers/conner_flap_suppression.json",
        ))
        .unwrap(),
        "k",
    )
    .unwrap();
    let speeds = first.sweep().speeds();
    let flutter = |m: &Model| {
        closed_loop_sweep(&speeds, &|u| {
            Ok(close_loop(&plant(m, &fitted, u), &k, "k")?.a)
        })
        .unwrap()
        .first_instability()
        .cloned()
        .unwrap()
    };
    let (fa, fb) = (flutter(&first), flutter(&tf));
    println!(
        "closed-loop flutter: time_constant {} at {}, TF {} at {}",
        fa.speed, fa.frequency, fb.speed, fb.frequency
    );
    within("speed", (fa.speed / fb.speed - 1.0).abs(), SAME_RTOL);
    within(
        "frequency",
        (fa.frequency / fb.frequency - 1.0).abs(),
        FREQ_RTOL,
    );
}

/// A third-order TF (a second-order actuator with a lag, DC gain 2 as given): its realization's
/// response is `num(s)/den(s)` at several s, and its poles the roots of den. Measured: 2.8e-16.
#[test]
fn a_transfer_function_is_realized_as_given() {
    const TF_RTOL: f64 = 1e-13;
    let (num, den) = ([0.0, 3.0, 2.0e4], [1.0e-2, 3.0, 1.5e3, 1.0e4]);
    let dynamics = ActuatorDynamics::transfer(&num, &den).unwrap();
    let m = with_actuator(serde_json::json!({"numerator": num, "denominator": den})).unwrap();
    assert_eq!(m.actuators()[0].dynamics, dynamics);
    let lti = m.actuators()[0].lti();
    assert_eq!(lti.states(), 3);
    let poly = |c: &[f64], s: Complex64| c.iter().fold(Complex64::new(0.0, 0.0), |p, c| p * s + c);
    let mut worst: f64 = 0.0;
    for s in [
        Complex64::new(0.0, 0.0),
        Complex64::new(0.0, 10.0),
        Complex64::new(-3.0, 70.0),
        Complex64::new(0.0, 900.0),
    ] {
        let ours = lti.eval(s).unwrap()[(0, 0)];
        let exact = poly(&num, s) / poly(&den, s);
        worst = worst.max((ours - exact).norm() / exact.norm());
    }
    println!("TF realization vs num/den: {worst:.2e}");
    within("TF realization vs num/den", worst, TF_RTOL);
    // DC gain as given: 2e4 / 1e4.
    assert!((lti.eval(Complex64::new(0.0, 0.0)).unwrap()[(0, 0)].re - 2.0).abs() < 1e-15);
}

#[test]
fn bad_transfer_functions_are_refused_with_the_field() {
    let f = "section.flap.actuator";
    for (actuator, field) in [
        (
            r#"{"numerator": [], "denominator": [1, 1]}"#,
            format!("{f}.numerator"),
        ),
        (
            r#"{"numerator": [1], "denominator": []}"#,
            format!("{f}.denominator"),
        ),
        (
            r#"{"numerator": [1], "denominator": [0, 1, 1]}"#,
            format!("{f}.denominator"),
        ),
        (
            r#"{"numerator": [1, 0], "denominator": [1, 1]}"#,
            format!("{f}.numerator"),
        ),
        (
            r#"{"numerator": [1, 0, 0], "denominator": [1, 1]}"#,
            format!("{f}.numerator"),
        ),
        (
            r#"{"numerator": [1], "denominator": [1, 1, 1, 1, 1, 1]}"#,
            format!("{f}.denominator"),
        ),
        (
            r#"{"numerator": [1], "denominator": [2]}"#,
            format!("{f}.denominator"),
        ),
        (r#"{"numerator": [1]}"#, f.to_string()),
        (
            r#"{"numerator": [1], "denominator": [1, 1], "time_constant": 0.1}"#,
            f.to_string(),
        ),
    ] {
        let Err(e) = with_actuator(serde_json::from_str(actuator).unwrap()) else {
            panic!("{actuator} accepted");
        };
        println!("{actuator} -> {e}");
        assert!(e.contains(&field), "{actuator}: {e}");
    }
    // A NaN (which JSON cannot hold: an overflowing number is a parse error) through the
    // library.
    let nan = ActuatorDynamics::transfer(&[f64::NAN], &[1.0, 1.0]).unwrap_err();
    assert_eq!(nan.0, "numerator");
    // Limits on a TF actuator are refused when a run would use them.
    let m = with_actuator(
        serde_json::json!({"numerator": [1.0], "denominator": [0.005, 1.0],
                                             "max_rate": 1.0}),
    )
    .unwrap();
    let e = limits::bounded_states(&m.actuators(), 0)
        .unwrap_err()
        .to_string();
    println!("{e}");
    assert!(e.contains("transfer-function actuator"), "{e}");
}
