//! Actuators, controllers and closed loops (fluttersim::control); python-control checks the
//! same loops in CI (tests/python/check_control.py).

mod common;

use common::{model, rel, within};
use fluttersim::control::{
    close_loop, closed_loop_sweep, margins, plant_with_actuators, spectral_abscissa, ControlError,
    Lti,
};
use fluttersim::stability::sweep::statespace_sweep;
use fluttersim::Model;
use nalgebra::DMatrix;

fn suppression() -> Lti {
    let path = common::repo_path("models/controllers/conner_flap_suppression.json");
    Lti::from_json(&std::fs::read_to_string(path).unwrap(), "suppression").unwrap()
}

fn plant(m: &Model, fitted: &fluttersim::case::LinearModel, u: f64) -> Lti {
    let ss = fitted.state_space(m.system(), u).unwrap();
    plant_with_actuators(&Lti::from_state_space(&ss), &m.actuators()).unwrap()
}

/// With zero gain the closed loop is the open loop: its instability is the tracked open-loop
/// sweep's flutter point (two different searches, both refined to ~1e-12, which bounds their
/// difference). Measured: 8.9e-14 (speed), 2.3e-13 (frequency).
#[test]
fn a_zero_gain_loop_is_the_open_loop() {
    const SAME_RTOL: f64 = 2e-12;
    let m = model("conner_flap_ase");
    let fitted = m.case().unwrap().fit(false).unwrap();
    let speeds = m.sweep().speeds();
    let zero = suppression().scaled(0.0);
    let closed = closed_loop_sweep(&speeds, &|u| {
        Ok(close_loop(&plant(&m, &fitted, u), &zero, "zero")?.a)
    })
    .unwrap();
    let open =
        statespace_sweep(m.system(), &fitted.fit.realization, &speeds, &mut |_, _| {}).unwrap();
    let (c, o) = (closed.first_instability().unwrap(), &open.flutter[0]);
    within(
        "zero-gain loop vs open loop, speed",
        rel(c.speed, o.speed),
        SAME_RTOL,
    );
    within(
        "zero-gain loop vs open loop, frequency",
        rel(c.frequency, o.frequency),
        SAME_RTOL,
    );
    // And at any speed its spectrum is the open loop's plus the actuator's pole.
    let p = plant(&m, &fitted, 20.0);
    let a = close_loop(&p, &zero, "zero").unwrap().a;
    assert_eq!(a, p.a);
}

/// The suppression example raises the flutter speed by a stated margin: 24.172 → 27.342 m/s.
/// Measured +13.1 %; the check is that it stays above +10 %.
#[test]
fn the_suppression_example_raises_the_flutter_speed() {
    let m = model("conner_flap_ase");
    let fitted = m.case().unwrap().fit(false).unwrap();
    let speeds = m.sweep().speeds();
    let k = suppression();
    let sweep = |k: &Lti| {
        closed_loop_sweep(&speeds, &|u| {
            Ok(close_loop(&plant(&m, &fitted, u), k, "k")?.a)
        })
        .unwrap()
    };
    let (open, closed) = (sweep(&k.scaled(0.0)), sweep(&k));
    let (uo, uc) = (
        open.first_instability().unwrap().speed,
        closed.first_instability().unwrap().speed,
    );
    println!("open {uo}, closed {uc}: +{:.2} %", 100.0 * (uc / uo - 1.0));
    assert!(uc > 1.10 * uo, "{uo} -> {uc}");
    assert!(!closed.unstable_at_start());
}

/// The gain margin is the factor on the controller's gain at which the closed loop at that
/// speed loses stability: the margin (from the loop's frequency response) against a bisection
/// on the closed-loop eigenvalues (another route). Measured: 2.9e-13 (each side bisected to
/// 1e-12 or better).
#[test]
fn the_gain_margin_is_the_destabilizing_gain() {
    const ROUTES_RTOL: f64 = 3e-12;
    let m = model("conner_flap_ase");
    let fitted = m.case().unwrap().fit(false).unwrap();
    let u = 20.0;
    let p = plant(&m, &fitted, u);
    let k = suppression();
    let w_ref = m.system().frequency_scale().unwrap();
    let mg = margins(&p, &k, "k", (1e-3 * w_ref, 1e3 * w_ref), 4000).unwrap();
    assert_eq!(mg.open_loop_unstable, 0);
    let smallest = mg
        .gain
        .iter()
        .map(|g| g.1)
        .filter(|g| *g > 1.0)
        .fold(f64::INFINITY, f64::min);
    let abscissa = |g: f64| spectral_abscissa(&close_loop(&p, &k.scaled(g), "k").unwrap().a);
    let (mut lo, mut hi) = (1.0, 1.0);
    while abscissa(hi).unwrap().0 < 0.0 {
        hi *= 1.1;
    }
    while hi - lo > 1e-13 * hi {
        let mid = 0.5 * (lo + hi);
        if abscissa(mid).unwrap().0 < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    println!("gain margin {smallest}, destabilizing gain {hi}");
    within(
        "gain margin vs destabilizing gain",
        rel(smallest, hi),
        ROUTES_RTOL,
    );
}

/// Closing a loop in two steps (one single-sensor gain, then the other) equals closing the
/// two-sensor gain at once. Measured: equal to round-off (1e-12 of the largest entry).
#[test]
fn a_two_sensor_gain_is_the_sum_of_its_parts() {
    let m = model("conner_flap_ase");
    let fitted = m.case().unwrap().fit(false).unwrap();
    let p = plant(&m, &fitted, 22.0);
    let k = suppression();
    let one = |i: usize| {
        Lti::new(
            "part",
            (
                DMatrix::zeros(0, 0),
                DMatrix::zeros(0, 1),
                DMatrix::zeros(1, 0),
                DMatrix::from_element(1, 1, k.d[(0, i)]),
            ),
            vec![k.inputs[i].clone()],
            k.outputs.clone(),
        )
        .unwrap()
    };
    let both = close_loop(&p, &k, "k").unwrap();
    let stepwise = close_loop(&close_loop(&p, &one(0), "a").unwrap(), &one(1), "b").unwrap();
    let e = (&both.a - &stepwise.a).abs().max();
    assert!(e <= 1e-12 * both.a.abs().max(), "{e}");
}

#[test]
fn bad_controllers_are_refused_with_the_field() {
    let m = model("conner_flap_ase");
    let fitted = m.case().unwrap().fit(false).unwrap();
    let p = plant(&m, &fitted, 20.0);
    let cases = [
        (
            r#"{"inputs": ["theta"], "outputs": ["flap_command"], "gain": [[1, 2]]}"#,
            "gain",
        ),
        (
            r#"{"inputs": [], "outputs": ["flap_command"], "gain": [[]]}"#,
            "inputs",
        ),
        (
            r#"{"inputs": ["theta"], "outputs": ["flap_command"]}"#,
            "gain",
        ),
        (
            r#"{"inputs": ["theta"], "outputs": ["flap_command"], "gian": [[1]]}"#,
            "gian",
        ),
        (
            r#"{"inputs": ["theta"], "outputs": ["flap_command"], "a": [[1, 0]], "b": [[1]], "c": [[1]]}"#,
            "a",
        ),
    ];
    for (text, field) in cases {
        let e = Lti::from_json(text, "k.json").unwrap_err().to_string();
        assert!(e.contains(field) && e.contains("k.json"), "{text}: {e}");
    }
    // NaN cannot be written in JSON; a huge exponent overflows to a parse error.
    assert!(Lti::from_json(
        r#"{"inputs": ["theta"], "outputs": ["flap_command"], "gain": [[1e999]]}"#,
        "k.json"
    )
    .is_err());
    // Names the plant does not have are listed against what it has.
    let typo = Lti::from_json(
        r#"{"inputs": ["teta"], "outputs": ["flap_command"], "gain": [[1]]}"#,
        "k.json",
    )
    .unwrap();
    let e = close_loop(&p, &typo, "k.json").unwrap_err();
    assert!(matches!(e, ControlError::UnknownSignal { .. }));
    let msg = e.to_string();
    assert!(msg.contains("\"teta\"") && msg.contains("theta_dot") && msg.contains("inputs"));
    let wrong_out = Lti::from_json(
        r#"{"inputs": ["theta"], "outputs": ["flap"], "gain": [[1]]}"#,
        "k.json",
    )
    .unwrap();
    let msg = close_loop(&p, &wrong_out, "k.json")
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("flap_command") && msg.contains("outputs"),
        "{msg}"
    );
}

#[test]
fn bad_actuators_are_refused_with_the_field() {
    for (actuator, field) in [
        (
            r#"{"time_constant": -0.01}"#,
            "section.flap.actuator.time_constant",
        ),
        (
            r#"{"time_constant": 0.01, "frequency": 100}"#,
            "section.flap.actuator",
        ),
        (r#"{"frequency": 100}"#, "section.flap.actuator"),
        (
            r#"{"frequency": 100, "damping": 0}"#,
            "section.flap.actuator.damping",
        ),
        (r#"{"tau": 0.01}"#, "tau"),
    ] {
        let text = std::fs::read_to_string(common::repo_path("models/conner_flap.json")).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["section"]["flap"]["actuator"] = serde_json::from_str(actuator).unwrap();
        let err = Model::from_json_str(&v.to_string(), "bad.json").unwrap_err();
        // The whole chain, as the binaries print it (a serde error is the source).
        let mut e = err.to_string();
        let mut source = std::error::Error::source(&err);
        while let Some(s) = source {
            e += &format!(": {s}");
            source = s.source();
        }
        assert!(e.contains(field), "{actuator}: {e}");
    }
}

/// The closed-loop impulse response (`simulate --controller`): at 26 m/s, between the open- and
/// closed-loop flutter speeds, the open loop grows and the closed loop decays, each at the rate
/// of its own least-damped root, measured from the logged response. Measured: 3.4e-11 (closed)
/// and 4.8e-13 (open) relative.
#[test]
fn the_closed_loop_response_decays_where_the_open_loop_grows() {
    use fluttersim::job::{self, InputKind, JobSettings};
    const PENCIL_RTOL: f64 = 5e-10;
    let m = model("conner_flap_ase");
    let fitted = job::fit_for(&m, &InputKind::impulse_plunge()).unwrap();
    let dir = std::env::temp_dir().join(format!("fluttersim-control-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let settings = |out: &str| JobSettings {
        speed: 26.0,
        input: InputKind::impulse_plunge(),
        impulse: 1e-3,
        duration_s: 5.0,
        dt_s: 1e-3,
        log_every: None,
        integrator: fluttersim::sim::Integrator::Exact,
        max_amplitude: 1.0,
        out: dir.join(out),
    };
    let open =
        job::run_with_progress(&m, &fitted, &settings("open.mcap"), None, &mut |_, _| {}).unwrap();
    let k = suppression();
    let closed = job::run_closed_loop(
        &m,
        &fitted,
        &settings("closed.mcap"),
        (&k, "suppression"),
        None,
        &mut |_, _| {},
    )
    .unwrap();
    for (what, r, grows) in [("open", &open, true), ("closed", &closed, false)] {
        let measured = r.measured_growth_rate.unwrap();
        println!(
            "{what}: predicted {} measured {measured}",
            r.predicted_growth_rate
        );
        assert_eq!(measured > 0.0, grows, "{what}");
        within(
            &format!("{what} loop at 26 m/s: measured vs predicted growth"),
            rel(measured, r.predicted_growth_rate),
            PENCIL_RTOL,
        );
    }
    // The closed loop's predicted rate is its own least-damped oscillatory eigenvalue.
    let ss = fitted.state_space(m.system(), 26.0).unwrap();
    let cl = fluttersim::control::closed_state_space(&ss, &m.actuators(), &k, "k").unwrap();
    let (re, _) = spectral_abscissa(cl.a()).unwrap();
    assert!(
        (closed.predicted_growth_rate - re).abs() <= 1e-9 * re.abs(),
        "{re}"
    );
    // The actuator position is recorded with the response.
    assert_eq!(closed.history_names.last().unwrap(), "flap_position");
    let _ = std::fs::remove_dir_all(&dir);
}
