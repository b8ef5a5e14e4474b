//! A nonlinear structure in a closed loop and under a gust (issue 31, docs/nonlinear.md): the
//! nonlinearity is a force fed back on the linear part, which is the closed loop of
//! control::closed_state_space with the gust as one more input. With the nonlinearity inactive
//! (a stiffening far outside the motion, or no gap) every run is the linear simulator's on the
//! same state space; a freeplay LCO in a closed loop runs and is reported; simulate --plot
//! draws a nonlinear run; what is not supported is refused.

mod common;

use common::{model, model_edited, within};
use fluttersim::control::{closed_state_space, Lti};
use fluttersim::job::nonlinear::{run_driven, Drive, NonlinearReport, NonlinearSettings};
use fluttersim::job::{self, InputKind};
use fluttersim::nonlinear::lco::LcoStatus;
use fluttersim::nonlinear::Method;
use fluttersim::sim::{simulate, Excitation, Gust, Integrator, MemoryRecorder, SimSettings};
use fluttersim::statespace::StateSpace;
use fluttersim::Model;
use serde_json::json;

/// Nonlinear run (exact, region by region, in the region that holds the motion) against the
/// linear simulator (exact, first-order hold; the 1-cos gust by its generator in both):
/// measured 3.1e-16 (open loop, 1-cos), 4.4e-15 (open loop, a table with rows inside steps),
/// 1.5e-15 (closed loop, 1-cos), 0 (closed loop, release) of the largest output.
const EXACT_TOL: f64 = 5e-14;
/// Dopri5 at rtol 1e-10 against the exact linear run: measured 7.4e-10 (open loop) to 4.8e-9
/// (closed loop, gap 0) of the largest output.
const ADAPTIVE_TOL: f64 = 5e-8;

fn controller() -> (Lti, String) {
    let path = common::repo_path("models/controllers/conner_flap_suppression.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let name = path.display().to_string();
    (Lti::from_json(&text, &name).unwrap(), name)
}

/// The closed-loop freeplay model with its flap law replaced by `law` (a JSON object).
fn with_law(law: serde_json::Value) -> Model {
    model_edited("conner_flap_ase_freeplay", |v| {
        let mut nl = json!({"coordinate": "flap"});
        for (k, x) in law.as_object().unwrap() {
            nl[k] = x.clone();
        }
        v["nonlinear"] = json!([nl]);
    })
}

/// A stiffening to twice the hinge spring beyond ±10 rad: never reached, so the run is linear,
/// through the region machinery with real breakpoints.
fn inactive() -> Model {
    with_law(
        json!({"kind": "piecewise_linear", "breakpoints": [-10.0, 10.0], "slopes": [2.0, 1.0, 2.0]}),
    )
}

fn gust(speed: f64) -> Gust {
    Gust::OneMinusCosine {
        gradient_m: 1.5,
        velocity_m_s: 0.3,
        speed,
    }
}

fn settings(speed: f64, method: Method, initial: Vec<(String, f64)>) -> NonlinearSettings {
    NonlinearSettings {
        speed,
        duration_s: 2.0,
        dt_s: 1e-3,
        initial,
        impulse: None,
        method,
        lco: Default::default(),
    }
}

/// The linear simulator's response on `ss` from `x0` to `excitation`: rows of outputs.
fn linear(ss: &StateSpace, excitation: &Excitation, x0: Option<&[f64]>) -> Vec<Vec<f64>> {
    let s = SimSettings {
        duration_s: 2.0,
        dt_s: 1e-3,
        integrator: Integrator::Exact,
        max_amplitude: 1e9,
        min_record_s: 0.0,
        amplitude_weights: vec![0.0; ss.c().nrows()],
    };
    let mut rec = MemoryRecorder::default();
    match x0 {
        None => {
            simulate(ss, excitation, &s, &mut rec, None).unwrap();
        }
        Some(x) => {
            // A release is the free response from x0: the exact propagator of A, sampled.
            let phi = (ss.a() * s.dt_s).exp();
            let mut x = nalgebra::DVector::from_column_slice(x);
            for _ in 0..=2000 {
                rec.outputs.push((ss.c() * &x).as_slice().to_vec());
                x = &phi * x;
            }
        }
    }
    rec.outputs
}

/// Largest difference of the report's history from `reference`, over the largest output.
fn difference(report: &NonlinearReport, reference: &[Vec<f64>]) -> f64 {
    assert_eq!(report.history.len(), reference.len(), "every sample kept");
    let (mut diff, mut size) = (0.0_f64, 0.0_f64);
    for (row, y) in report.history.iter().zip(reference) {
        for (a, b) in row[1..].iter().zip(y) {
            diff = diff.max((a - b).abs());
            size = size.max(b.abs());
        }
    }
    diff / size
}

#[test]
fn an_inactive_nonlinearity_under_a_gust_is_the_linear_gust_response() {
    let m = inactive();
    let speed = 15.0;
    // A table whose rows fall inside output steps (the runs split the steps there).
    let table = Gust::Table {
        t: vec![0.0123, 0.2501, 0.6004, 0.9],
        w: vec![0.0, 0.3, -0.1, 0.0],
    };
    let fitted = job::fit_for(&m, &InputKind::Gust(gust(speed))).unwrap();
    let ss = fitted.state_space(m.system(), speed).unwrap();
    for (g, name) in [(gust(speed), "gust-1cos"), (table, "gust-file")] {
        let reference = linear(&ss, &Excitation::Gust(g.clone()), None);
        let drive = Drive {
            gust: Some(&g),
            controller: None,
        };
        for (method, tol, what) in [
            (Method::Auto, EXACT_TOL, "exact"),
            (Method::Adaptive { rtol: 1e-10 }, ADAPTIVE_TOL, "dopri5"),
        ] {
            let s = settings(speed, method, vec![]);
            let r = run_driven(&m, &fitted, &s, drive, None, None).unwrap();
            assert_eq!(r.input, name);
            assert_eq!(r.switches, 0, "the stiffening is never reached");
            within(
                &format!("inactive nonlinearity, {name}, {what} vs the linear simulator"),
                difference(&r, &reference),
                tol,
            );
        }
    }
}

#[test]
fn an_inactive_nonlinearity_in_a_closed_loop_is_the_linear_closed_loop() {
    let (k, name) = controller();
    let speed = 20.0;
    let g = gust(speed);
    for m in [
        inactive(),
        with_law(json!({"kind": "freeplay", "gap": 0.0})),
    ] {
        let fitted = job::fit_for(&m, &InputKind::Gust(g.clone())).unwrap();
        let open = fitted.state_space(m.system(), speed).unwrap();
        let closed = closed_state_space(&open, &m.actuators(), &k, &name).unwrap();
        // Under the gust, from rest.
        let reference = linear(&closed, &Excitation::Gust(g.clone()), None);
        let drive = Drive {
            gust: Some(&g),
            controller: Some((&k, &name)),
        };
        for (method, tol, what) in [
            (Method::Auto, EXACT_TOL, "exact"),
            (Method::Adaptive { rtol: 1e-10 }, ADAPTIVE_TOL, "dopri5"),
        ] {
            let r = run_driven(
                &m,
                &fitted,
                &settings(speed, method, vec![]),
                drive,
                None,
                None,
            )
            .unwrap();
            assert_eq!(r.controller.as_deref(), Some(name.as_str()));
            // The closed loop's outputs: the plant's, then the actuator position.
            assert!(r.history_names.iter().any(|n| n == "flap_position"));
            within(
                &format!("inactive nonlinearity, closed loop + 1-cos gust, {what} vs linear"),
                difference(&r, &reference),
                tol,
            );
        }
        // Released (θ = 0.02), no gust.
        let release = vec![("theta".to_string(), 0.02)];
        let r = run_driven(
            &m,
            &fitted,
            &settings(speed, Method::Auto, release),
            Drive {
                gust: None,
                controller: Some((&k, &name)),
            },
            None,
            None,
        )
        .unwrap();
        let mut x0 = vec![0.0; closed.states()];
        let theta = open.dof() + 1;
        x0[theta] = 0.02;
        let reference = linear(&closed, &Excitation::Gust(g.clone()), Some(&x0));
        within(
            "inactive nonlinearity, closed loop, release, exact vs the linear propagator",
            difference(&r, &reference),
            EXACT_TOL,
        );
    }
}

#[test]
fn a_freeplay_lco_in_the_closed_loop_is_measured() {
    let m = model("conner_flap_ase_freeplay");
    let (k, name) = controller();
    let fitted = job::fit_for(&m, &InputKind::impulse_plunge()).unwrap();
    let mut s = settings(18.0, Method::Auto, vec![]);
    s.duration_s = 50.0;
    let open = run_driven(&m, &fitted, &s, Drive::default(), None, None).unwrap();
    let closed = run_driven(
        &m,
        &fitted,
        &s,
        Drive {
            gust: None,
            controller: Some((&k, &name)),
        },
        None,
        None,
    )
    .unwrap();
    for (what, r) in [("open", &open), ("closed", &closed)] {
        assert_eq!(r.lco.status, LcoStatus::Settled, "{what} loop");
        let f = r.floquet.as_ref().expect("a settled cycle has multipliers");
        within(
            &format!("{what}-loop freeplay LCO at 18 m/s: trivial Floquet |mu - 1|"),
            f.trivial_error,
            1e-7,
        );
        let beta = r.lco.amplitudes.iter().find(|a| a.name == "beta").unwrap();
        println!(
            "{what} loop at 18 m/s: beta {:.6} rad half range ({:.4} gap), {:.4} Hz, largest |mu| {:.6}",
            beta.half_range,
            beta.half_range / 0.037,
            r.lco.frequency_hz.unwrap(),
            f.max_modulus
        );
    }
    // The suppression controller (designed on the linear flutter) does not suppress the
    // freeplay cycle at 18 m/s: measured beta 1.805 gap closed vs 1.794 gap open, 10.89 vs
    // 11.26 Hz.
    let amp = |r: &NonlinearReport| {
        r.lco
            .amplitudes
            .iter()
            .find(|a| a.name == "beta")
            .unwrap()
            .half_range
    };
    assert!(amp(&closed) > 0.5 * amp(&open));
    // The loop changes the cycle: the frequency moves by more than its measurement spread.
    let (fo, fc) = (
        open.lco.frequency_hz.unwrap(),
        closed.lco.frequency_hz.unwrap(),
    );
    assert!((fo - fc).abs() > 1e-2 * fo, "open {fo} Hz, closed {fc} Hz");
}

fn bin(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_simulate"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

#[test]
fn simulate_plots_a_closed_loop_freeplay_gust_response() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("nl.svg");
    let out = dir.path().join("nl.mcap");
    let o = bin(&[
        "--model",
        "models/conner_flap_ase_freeplay.json",
        "--speed",
        "15",
        "--input",
        "gust-1cos",
        "--gust-length",
        "1.5",
        "--gust-velocity",
        "0.3",
        "--duration",
        "3",
        "--controller",
        "models/controllers/conner_flap_suppression.json",
        "--out",
        out.to_str().unwrap(),
        "--plot",
        svg.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["input"], "gust-1cos");
    assert!(v["controller"]
        .as_str()
        .unwrap()
        .ends_with("conner_flap_suppression.json"));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"));
    for label in ["gust w", "beta", "closed loop", "nonlinear"] {
        assert!(text.contains(label), "the plot shows {label}");
    }
    assert!(out.exists());
}

#[test]
fn what_a_nonlinear_run_does_not_support_is_refused() {
    let cases: [(&[&str], &str); 3] = [
        (
            &["--command", "flap=step:amplitude=1deg"],
            "--command (a commanded deflection",
        ),
        (
            &["--input", "turbulence-vk"],
            "turbulence on a nonlinear model",
        ),
        (&["--sigma", "1"], "--sigma (turbulence) is not supported"),
    ];
    for (extra, expected) in cases {
        let mut args = vec![
            "--model",
            "models/conner_flap_ase_freeplay.json",
            "--speed",
            "15",
        ];
        args.extend_from_slice(extra);
        let o = bin(&args);
        assert!(!o.status.success(), "{extra:?} must be refused");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(expected), "{extra:?}: {err}");
    }
    // A controller on a model without actuators.
    let o = bin(&[
        "--model",
        "models/conner_flap_freeplay.json",
        "--speed",
        "15",
        "--controller",
        "models/controllers/conner_flap_suppression.json",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no actuator"));
    // A controller through an actuator with a rate limit: not supported with a nonlinear
    // structure yet, so refused, naming the controller and the limited actuator.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("limited.json");
    let text =
        std::fs::read_to_string(common::repo_path("models/conner_flap_ase_freeplay.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["section"]["flap"]["actuator"]["max_rate"] = json!(1.0);
    std::fs::write(&path, v.to_string()).unwrap();
    let o = bin(&[
        "--model",
        path.to_str().unwrap(),
        "--speed",
        "15",
        "--controller",
        "models/controllers/conner_flap_suppression.json",
    ]);
    assert!(!o.status.success(), "a limited actuator must be refused");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("`controller`")
            && err.contains("conner_flap_suppression.json")
            && err.contains("has limits"),
        "{err}"
    );
}
