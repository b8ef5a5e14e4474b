//! `export --format model` of models with control surfaces (src/io/model_export.rs): the
//! exported `modal` model file carries the surfaces, their actuators and the `rfa` block, so
//! that it gives the source's open-loop (actuators in series) and closed-loop flutter speeds and
//! closed-loop eigenvalues; what it cannot carry is refused, naming what would be lost.

mod common;

use common::{model, model_edited, rel, within};
use fluttersim::aero::table::Interpolation;
use fluttersim::case::LinearModel;
use fluttersim::control::{close_loop, closed_loop_sweep, plant_with_actuators, Lti};
use fluttersim::io::model_export::model_as_modal;
use fluttersim::Model;
use num_complex::Complex64;
use serde_json::{json, Map, Value};

/// The same model through two files: equal matrices, so equal answers up to the round-off of
/// the sweep's bisection (to 1e-12) and the eigensolver. Measured 0 (speeds, frequencies and
/// eigenvalues) for every kind below; 1e-11 is the bisection's resolution with room.
const SAME_RTOL: f64 = 1e-11;

fn header(name: &str) -> Map<String, Value> {
    let mut h = Map::new();
    h.insert("name".into(), json!(name));
    h
}

/// An actuator's dynamics, gain and limits (what it drives is named by the form: a section's
/// `hinge_moment`, a table's `force:flap`).
fn actuator(
    m: &Model,
) -> (
    f64,
    fluttersim::control::ActuatorDynamics,
    fluttersim::control::ActuatorLimits,
) {
    let a = &m.actuators()[0];
    (a.gain, a.dynamics, a.limits)
}

fn load(v: &Value) -> Model {
    Model::from_json_str(&v.to_string(), "exported.json")
        .unwrap_or_else(|e| panic!("the exported model must load: {e}"))
}

fn controller(text: &str) -> Lti {
    Lti::from_json(text, "controller").unwrap()
}

fn shipped_controller(name: &str) -> Lti {
    let path = common::repo_path(&format!("models/controllers/{name}.json"));
    controller(&std::fs::read_to_string(path).unwrap())
}

/// What a model answers with a controller: the open loop's first instability (actuators in
/// series, no feedback), the closed loop's, and the closed loop's eigenvalues at `speed`
/// (sorted by imaginary, then real part).
struct Answers {
    open: Option<(f64, f64)>,
    closed: Option<(f64, f64)>,
    eigenvalues: Vec<Complex64>,
}

fn answers(m: &Model, fit: &LinearModel, k: &Lti, speed: f64) -> Answers {
    let speeds = m.sweep().speeds();
    let plant = |u: f64| {
        let ss = fit.state_space(m.system(), u).unwrap();
        plant_with_actuators(&Lti::from_state_space(&ss), &m.actuators()).unwrap()
    };
    let first = |closed: bool| {
        let sweep = closed_loop_sweep(&speeds, &|u| {
            let p = plant(u);
            Ok(if closed {
                close_loop(&p, k, "k")?.a
            } else {
                p.a
            })
        })
        .unwrap();
        sweep.first_instability().map(|c| (c.speed, c.frequency))
    };
    let a = close_loop(&plant(speed), k, "k").unwrap().a;
    let mut eigenvalues =
        fluttersim::linalg::eigenvalues_real(&a, || "closed loop".into()).unwrap();
    eigenvalues.sort_by(|x, y| x.im.total_cmp(&y.im).then(x.re.total_cmp(&y.re)));
    Answers {
        open: first(false),
        closed: first(true),
        eigenvalues,
    }
}

/// Checks two models' answers against each other to `rtol` (eigenvalues relative to the
/// spectral radius), printing each measurement.
fn compare(what: &str, a: &Answers, b: &Answers, rtol: f64) {
    compare_flutter(what, a, b, rtol);
    assert_eq!(a.eigenvalues.len(), b.eigenvalues.len());
    let radius = b.eigenvalues.iter().map(|z| z.norm()).fold(0.0, f64::max);
    let worst = a
        .eigenvalues
        .iter()
        .zip(&b.eigenvalues)
        .map(|(x, y)| (x - y).norm() / radius)
        .fold(0.0, f64::max);
    within(&format!("{what}: closed-loop eigenvalues"), worst, rtol);
}

/// The flutter points alone (two different fits have different lag roots: their eigenvalues
/// do not pair).
fn compare_flutter(what: &str, a: &Answers, b: &Answers, rtol: f64) {
    for (which, x, y) in [("open", a.open, b.open), ("closed", a.closed, b.closed)] {
        let (Some(x), Some(y)) = (x, y) else {
            panic!("{what}: {which} loop: {x:?} against {y:?}");
        };
        within(
            &format!("{what}: {which}-loop flutter speed"),
            rel(x.0, y.0),
            rtol,
        );
        within(
            &format!("{what}: {which}-loop frequency"),
            rel(x.1, y.1),
            rtol,
        );
    }
}

/// A `modal.controls` table (models/conner_flap_table_ase.json) exported at its own knots is
/// the same model: structure and actuator bit for bit, the `rfa` block carried (5 lags), and
/// open- and closed-loop flutter (models/controllers/conner_flap_table_suppression.json) and
/// the closed-loop eigenvalues at 20 m/s those of the source (measured: 0).
#[test]
fn a_control_column_table_exports_to_itself() {
    let source = model("conner_flap_table_ase");
    let k = source.system().aero().table_k().unwrap().to_vec();
    let v = model_as_modal(&source, &k, header("exported"), false).unwrap();
    assert_eq!(
        v["modal"]["controls"][0]["actuator"],
        json!({"time_constant": 0.005})
    );
    assert_eq!(v["rfa"]["lags"], json!(5));
    let exported = load(&v);
    assert_eq!(source.system().structure(), exported.system().structure());
    assert_eq!(source.actuators(), exported.actuators());
    let ks = shipped_controller("conner_flap_table_suppression");
    let fit_s = source.case().unwrap().fit(false).unwrap();
    let fit_e = exported.case().unwrap().fit(false).unwrap();
    let (a, b) = (
        answers(&exported, &fit_e, &ks, 20.0),
        answers(&source, &fit_s, &ks, 20.0),
    );
    println!(
        "exported table: open loop {:?}, closed loop {:?}",
        a.open, a.closed
    );
    compare(
        "table exported at its knots vs the table",
        &a,
        &b,
        SAME_RTOL,
    );
}

/// A section with a flap and an actuator (models/conner_flap_ase.json) becomes a modal model
/// with the flap as a control surface (column and hinge row 2, inertia and coupling from the
/// section's mass matrix, the actuator as given). Its answers are those of the section with its
/// aerodynamics tabulated at the same k and fitted with the exported `rfa` (measured: 0): the
/// export adds nothing to the tabulation. Against the section's own analytic aerodynamics and
/// fit the flutter points differ by the two fits (measured 7.5e-4 open-loop speed, 1.3e-4 its
/// frequency, 4.2e-4 closed-loop speed, 7.4e-4 its frequency, as tests/control_columns.rs
/// finds): tolerance 1e-2.
#[test]
fn a_flap_section_exports_as_a_control_surface() {
    const FIT_RTOL: f64 = 1e-2;
    let source = model("conner_flap_ase");
    let mut k = vec![0.001];
    k.extend((2..=60).map(|i| 3.0 * (i as f64 / 60.0).powi(2)));
    let v = model_as_modal(&source, &k, header("exported"), false).unwrap();
    let c = &v["modal"]["controls"][0];
    assert_eq!(
        (
            c["name"].clone(),
            c["column"].clone(),
            c["hinge_row"].clone()
        ),
        (json!("flap"), json!(2), json!(2))
    );
    let exported = load(&v);
    assert_eq!(
        source.system().structure().mass(),
        exported.system().structure().mass()
    );
    assert_eq!(actuator(&source), actuator(&exported));
    let tabulated = source.with_system(
        source
            .system()
            .tabulated(&k, Interpolation::Spline)
            .unwrap(),
    );
    let k_section = shipped_controller("conner_flap_suppression");
    let k_modal = shipped_controller("conner_flap_table_suppression");
    let fit_e = exported.case().unwrap().fit(false).unwrap();
    let fit_t = tabulated
        .case_with(exported.rfa().clone())
        .unwrap()
        .fit(false)
        .unwrap();
    let fit_s = source.case().unwrap().fit(false).unwrap();
    let e = answers(&exported, &fit_e, &k_modal, 20.0);
    compare(
        "section exported vs the section tabulated at the same k",
        &e,
        &answers(&tabulated, &fit_t, &k_section, 20.0),
        SAME_RTOL,
    );
    compare_flutter(
        "section exported vs the section (analytic)",
        &e,
        &answers(&source, &fit_s, &k_section, 20.0),
        FIT_RTOL,
    );
}

/// Goland's wing with `wing.flap` and an actuator (tests/wing_flap.rs' flap, 30-80 % of the
/// span) exports as a modal model whose flap is a control surface; with a controller from the
/// flap and the first torsion mode, its answers are the wing's tabulated at the same k
/// (measured: 0).
#[test]
fn a_wing_flap_exports_as_a_control_surface() {
    let source = model_edited("goland", |v| {
        v["wing"]["flap"] = json!({
            "y0": 0.3 * 6.096, "y1": 0.8 * 6.096, "hinge": 0.2,
            "static_moment": 0.3, "inertia": 0.2, "k_beta": 8.0e3, "zeta_beta": 0.01,
            "actuator": {"frequency": 150.0, "damping": 0.7, "max_rate": 2.0}
        });
    });
    let k = [
        0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0, 1.5, 2.0, 3.0,
    ];
    let v = model_as_modal(&source, &k, header("exported"), false).unwrap();
    assert_eq!(
        v["modal"]["controls"][0]["actuator"],
        json!({"frequency": 150.0, "damping": 0.7, "max_rate": 2.0})
    );
    let exported = load(&v);
    assert_eq!(source.actuators(), exported.actuators());
    let tabulated = source.with_system(
        source
            .system()
            .tabulated(&k, Interpolation::Spline)
            .unwrap(),
    );
    let kk = controller(
        r#"{"inputs": ["flap", "torsion1_dot"], "outputs": ["flap_command"],
            "gain": [[-0.5, 0.002]]}"#,
    );
    let fit_e = exported.case().unwrap().fit(false).unwrap();
    let fit_t = tabulated
        .case_with(exported.rfa().clone())
        .unwrap()
        .fit(false)
        .unwrap();
    compare(
        "wing exported vs the wing tabulated at the same k",
        &answers(&exported, &fit_e, &kk, 120.0),
        &answers(&tabulated, &fit_t, &kk, 120.0),
        SAME_RTOL,
    );
}

/// A transfer-function actuator is written as the normalized coefficients it holds, and read
/// back as the same actuator, bit for bit.
#[test]
fn a_transfer_function_actuator_is_written_as_it_is_held() {
    let source = model_edited("conner_flap_ase", |v| {
        v["section"]["flap"]["actuator"] =
            json!({"numerator": [3.0, 2.0e4], "denominator": [1.0e-2, 3.0, 1.5e3, 1.0e4]});
    });
    let v = model_as_modal(&source, &[0.0, 0.1, 0.5, 1.0], header("exported"), false).unwrap();
    assert_eq!(actuator(&source), actuator(&load(&v)));
}

fn refusal(m: &Model, modal_coordinates: bool) -> String {
    model_as_modal(m, &[0.0, 0.5, 1.0], header("exported"), modal_coordinates)
        .map(|_| ())
        .unwrap_err()
        .to_string()
}

/// What a modal model file cannot carry is refused, naming it: control surfaces in the
/// wind-off modes, a nonlinear block, a surface coupled to the modes by stiffness.
#[test]
fn what_cannot_be_exported_is_refused_naming_it() {
    let e = refusal(&model("conner_flap_ase"), true);
    assert!(
        e.contains("`--modal-coordinates`") && e.contains("\"flap\""),
        "{e}"
    );
    let e = refusal(&model("conner_flap_freeplay"), false);
    assert!(
        e.contains("`nonlinear`") && e.contains("1 structural nonlinearities"),
        "{e}"
    );
    // The flap mixed with the pitch (the coordinate keeps its name): a stiffness coupling.
    let m = model("conner_flap_ase");
    let mut phi = nalgebra::DMatrix::identity(3, 3);
    phi[(1, 2)] = 0.1;
    let names = m.system().structure().names().to_vec();
    let mixed = m.with_system(m.system().transformed(&phi, names).unwrap());
    let e = refusal(&mixed, false);
    assert!(
        e.contains("`stiffness [2, 1]`") && e.contains("\"flap\" with \"pitch\""),
        "{e}"
    );
    // Without surfaces, --modal-coordinates still works.
    model_as_modal(&model("conner_flap"), &[0.0, 0.5, 1.0], header("x"), true).unwrap();
}
