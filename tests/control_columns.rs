//! Control-surface columns in modal tables (`modal.controls`, src/io/control_columns.rs): the
//! flap section tabulated as two modes plus a control column and a hinge-moment row must be the
//! section's own actuated-flap model, by the JSON table and by OP4 alike.

mod common;

use common::{model, rel, within};
use fluttersim::control::{close_loop, closed_loop_sweep, plant_with_actuators, Lti};
use fluttersim::io::op4::{self, Op4Matrix};
use fluttersim::stability::pk::pk_sweep;
use fluttersim::stability::sweep::statespace_sweep;
use fluttersim::Model;
use nalgebra::DMatrix;
use num_complex::Complex64;
use serde_json::{json, Value};

/// The knots of the tabulated section: 0.001 (as Nastran decks start) to 3, denser at low k.
fn knots() -> Vec<f64> {
    let mut k = vec![0.001];
    k.extend((2..=60).map(|i| 3.0 * (i as f64 / 60.0).powi(2)));
    k
}

/// `rows × cols` of `m` as JSON nested lists (real or imaginary parts).
fn parts(m: &DMatrix<Complex64>, im: bool) -> Value {
    json!((0..m.nrows())
        .map(|r| (0..m.ncols())
            .map(|c| if im { m[(r, c)].im } else { m[(r, c)].re })
            .collect::<Vec<_>>())
        .collect::<Vec<_>>())
}

/// The section `m` (with a flap) as a modal model: modes `plunge` (h/b) and `pitch`, the flap a
/// control surface in table column `column` with its hinge moment in row 2, Q(k) and the gust
/// column tabulated at `k`. The control column of the table is Q's third column, the others
/// the modes' in order.
fn as_table(m: &Model, k: &[f64], column: usize) -> Value {
    let s = m.system();
    let st = s.structure();
    let (mm, c, kk) = (st.mass(), st.damping(), st.stiffness());
    let block = |x: &DMatrix<f64>| json!([[x[(0, 0)], x[(0, 1)]], [x[(1, 0)], x[(1, 1)]]]);
    let mut cols: Vec<usize> = vec![0, 1];
    cols.insert(column, 2);
    let q: Vec<DMatrix<Complex64>> = k
        .iter()
        .map(|&k| {
            let q = s.q_full(k);
            DMatrix::from_fn(3, 3, |r, j| q[(r, cols[j])])
        })
        .collect();
    let g: Vec<DMatrix<Complex64>> = k
        .iter()
        .map(|&k| s.aero().gust_column(k).unwrap())
        .collect();
    let column_lists = |im: bool| {
        json!(g
            .iter()
            .map(|g| (0..3)
                .map(|r| if im { g[(r, 0)].im } else { g[(r, 0)].re })
                .collect::<Vec<_>>())
            .collect::<Vec<_>>())
    };
    let speeds = m.sweep();
    json!({
        "name": "conner_flap_table",
        "modal": {
            "names": ["plunge", "pitch"],
            "mass": block(mm), "damping": block(c), "stiffness": block(kk),
            "controls": [{
                "name": "flap", "column": column, "hinge_row": 2,
                "inertia": mm[(2, 2)], "coupling": [mm[(0, 2)], mm[(1, 2)]],
                "stiffness": kk[(2, 2)], "damping": c[(2, 2)],
                "actuator": {"time_constant": 0.005}
            }]
        },
        "air": {"density": s.density()},
        "aero": {
            "semichord": s.semichord(),
            "table": {
                "k": k,
                "real": q.iter().map(|q| parts(q, false)).collect::<Vec<_>>(),
                "imag": q.iter().map(|q| parts(q, true)).collect::<Vec<_>>()
            },
            "gust": {"k": k, "real": column_lists(false), "imag": column_lists(true)}
        },
        "speeds": {"start": speeds.start(), "stop": speeds.stop(), "step": speeds.step()},
        "rfa": {"lags": 5}
    })
}

/// An error with its causes, as the binaries print it.
fn chain(e: &dyn std::error::Error) -> String {
    let mut out = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        out.push_str(&format!(": {s}"));
        source = s.source();
    }
    out
}

fn load(v: &Value, name: &str) -> Model {
    Model::from_json_str(&v.to_string(), name).unwrap_or_else(|e| panic!("{}", chain(&e)))
}

fn load_err(v: &Value) -> String {
    chain(
        &Model::from_json_str(&v.to_string(), "bad.json")
            .map(|_| ())
            .unwrap_err(),
    )
}

/// The suppression controller of the section (θ, ḣ) in the modal coordinates (pitch, plunge =
/// h/b): the plunge-rate gain times b.
fn controllers(b: f64) -> (Lti, Lti) {
    let text = std::fs::read_to_string(common::repo_path(
        "models/controllers/conner_flap_suppression.json",
    ))
    .unwrap();
    let section = Lti::from_json(&text, "suppression").unwrap();
    let modal = Lti::from_json(
        &json!({"inputs": ["pitch", "plunge_dot"], "outputs": ["flap_command"],
                "gain": [[section.d[(0, 0)], section.d[(0, 1)] * b]]})
        .to_string(),
        "suppression (modal)",
    )
    .unwrap();
    (section, modal)
}

/// The closed loop's first instability over the model's sweep.
fn closed_flutter(
    m: &Model,
    fitted: &fluttersim::case::LinearModel,
    k: &Lti,
) -> fluttersim::control::StabilityChange {
    let speeds = m.sweep().speeds();
    let sweep = closed_loop_sweep(&speeds, &|u| {
        let ss = fitted.state_space(m.system(), u).unwrap();
        let p = plant_with_actuators(&Lti::from_state_space(&ss), &m.actuators()).unwrap();
        Ok(close_loop(&p, k, "k")?.a)
    })
    .unwrap();
    sweep.first_instability().unwrap().clone()
}

/// The model reads the table as the section's system rearranged: the same structure, the same
/// Q(k) at every knot (columns [modes, flap], the hinge row the flap's), the flap's actuator
/// driving its generalized force with k_β. Exact: the numbers are copied, not computed.
#[test]
fn a_tabulated_flap_section_is_the_section() {
    let section = model("conner_flap_ase");
    let k = knots();
    let table = load(&as_table(&section, &k, 2), "table.json");
    let (s, t) = (section.system(), table.system());
    assert_eq!(s.structure().mass(), t.structure().mass());
    assert_eq!(s.structure().damping(), t.structure().damping());
    assert_eq!(s.structure().stiffness(), t.structure().stiffness());
    assert_eq!(
        t.structure().names(),
        &["plunge".to_string(), "pitch".into(), "flap".into()]
    );
    for &kk in &k {
        assert_eq!(s.q_full(kk), t.q_full(kk), "k = {kk}");
        assert_eq!(s.aero().gust_column(kk), t.aero().gust_column(kk));
    }
    let (a, b) = (&section.actuators()[0], &table.actuators()[0]);
    assert_eq!(
        (a.name.as_str(), a.gain, a.dynamics),
        ("flap", b.gain, b.dynamics)
    );
    assert_eq!(b.drives, "force:flap");
    // The applied hinge moment is the same column of the input map.
    let col = |m: &Model, name: &str| {
        let i = m.system().io().input_index(name).unwrap();
        m.system().io().input_map().column(i).into_owned()
    };
    assert_eq!(col(&section, "hinge_moment"), col(&table, "force:flap"));
}

/// Wherever the control column sits in the table, the model is the same, bit for bit.
#[test]
fn the_control_column_may_be_any_column() {
    let section = model("conner_flap_ase");
    let k = knots();
    let last = load(&as_table(&section, &k, 2), "last.json");
    for column in [0, 1] {
        let other = load(&as_table(&section, &k, column), "other.json");
        assert_eq!(last.system().structure(), other.system().structure());
        assert_eq!(
            last.system().aero(),
            other.system().aero(),
            "column {column}"
        );
    }
}

/// Invariance: open- and closed-loop flutter of the tabulated section against the section.
///
/// - With the same table and the same RFA (the section's aerodynamics replaced by the same
///   table, fitted with the modal model's settings), open-loop and closed-loop flutter are the
///   same to round-off: the state spaces are the same matrices, the controller's plunge-rate
///   gain rescaled by b (measured: 0 in speed and frequency, open and closed loop).
/// - Against the section's own analytic aerodynamics and its own fit (exact apparent mass,
///   its own k range), they agree to the two fits: measured 7.5e-4 (open-loop speed: the
///   table's fit is 8.6e-4 below p-k, the section's 1.2e-4), 4.2e-4 (closed-loop speed),
///   7.4e-4 (closed-loop frequency); tolerance 1e-2, about 10x.
/// - p-k on the table against p-k on the section: the spline's interpolation error (measured
///   3.0e-8).
#[test]
fn the_tabulated_section_flutters_as_the_section_open_and_closed_loop() {
    const SAME_RTOL: f64 = 1e-12;
    const FIT_RTOL: f64 = 1e-2;
    const SPLINE_RTOL: f64 = 3e-7;
    let section = model("conner_flap_ase");
    let k = knots();
    let table = load(&as_table(&section, &k, 2), "table.json");
    let b = section.system().semichord();
    let (k_section, k_modal) = controllers(b);
    let fit_t = table.case().unwrap().fit(false).unwrap();
    // The section on the same table, with the same fit settings.
    let same = section.with_system(
        section
            .system()
            .tabulated(&k, fluttersim::aero::table::Interpolation::Spline)
            .unwrap(),
    );
    let fit_same = same
        .case_with(table.rfa().clone())
        .unwrap()
        .fit(false)
        .unwrap();
    let fit_s = section.case().unwrap().fit(false).unwrap();
    let speeds = section.sweep().speeds();
    let open = |m: &Model, f: &fluttersim::case::LinearModel| {
        statespace_sweep(m.system(), &f.fit.realization, &speeds, &mut |_, _| {})
            .unwrap()
            .flutter[0]
            .clone()
    };
    let (ot, os, oa) = (
        open(&table, &fit_t),
        open(&same, &fit_same),
        open(&section, &fit_s),
    );
    within(
        "open loop, table vs same table",
        rel(ot.speed, os.speed),
        SAME_RTOL,
    );
    within(
        "open loop frequency, table vs same table",
        rel(ot.frequency, os.frequency),
        SAME_RTOL,
    );
    within(
        "open loop, table vs section",
        rel(ot.speed, oa.speed),
        FIT_RTOL,
    );
    let ct = closed_flutter(&table, &fit_t, &k_modal);
    let cs = closed_flutter(&same, &fit_same, &k_section);
    let ca = closed_flutter(&section, &fit_s, &k_section);
    println!(
        "closed loop: table {} m/s at {} rad/s, same table {}, section {} at {}",
        ct.speed, ct.frequency, cs.speed, ca.speed, ca.frequency
    );
    within(
        "closed loop, table vs same table",
        rel(ct.speed, cs.speed),
        SAME_RTOL,
    );
    within(
        "closed loop frequency, table vs same table",
        rel(ct.frequency, cs.frequency),
        SAME_RTOL,
    );
    within(
        "closed loop, table vs section",
        rel(ct.speed, ca.speed),
        FIT_RTOL,
    );
    within(
        "closed loop frequency, table vs section",
        rel(ct.frequency, ca.frequency),
        FIT_RTOL,
    );
    let pk_t = pk_sweep(table.system(), &speeds).unwrap().flutter[0].clone();
    let pk_s = pk_sweep(section.system(), &speeds).unwrap().flutter[0].clone();
    within(
        "p-k, table vs section",
        rel(pk_t.speed, pk_s.speed),
        SPLINE_RTOL,
    );
}

/// The OP4 route is the JSON route: QHH written as one record per k (our writer, ASCII
/// `1P,3E23.16` and binary), read through `aero.op4`, gives the same system bit for bit.
#[test]
fn the_op4_route_is_the_json_route() {
    let section = model("conner_flap_ase");
    let k = knots();
    let mut v = as_table(&section, &k, 2);
    let json_model = load(&v, "json.json");
    let dir =
        std::env::temp_dir().join(format!("fluttersim-control-columns-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let s = section.system();
    let records: Vec<Op4Matrix> = k
        .iter()
        .map(|&k| Op4Matrix::complex("QHH", s.q_full(k)))
        .collect();
    for binary in [false, true] {
        op4::write(&dir.join("qhh.op4"), &records, binary).unwrap();
        let aero = v["aero"].as_object_mut().unwrap();
        aero.remove("table");
        aero.insert(
            "op4".into(),
            json!({"file": "qhh.op4", "matrix": "QHH", "mach": 0.0,
                   "mkaero": [{"mach": [0.0], "k": k}]}),
        );
        let op4_model = Model::from_json_str(&v.to_string(), dir.join("op4.json"))
            .unwrap_or_else(|e| panic!("{}", chain(&e)));
        assert_eq!(
            json_model.system().aero(),
            op4_model.system().aero(),
            "binary {binary}"
        );
        assert_eq!(
            json_model.system().structure(),
            op4_model.system().structure()
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `models/conner_flap_table_ase.json` is [`as_table`] of `conner_flap_ase` (regenerate it with
/// `FLUTTERSIM_WRITE_MODELS=1 cargo test --release --test control_columns shipped`), and its
/// controller `models/controllers/conner_flap_table_suppression.json` the section's in modal
/// coordinates.
#[test]
fn the_shipped_table_model_is_the_tabulated_section() {
    let section = model("conner_flap_ase");
    let mut v = as_table(&section, &knots(), 2);
    v["name"] = json!("conner_flap_table_ase");
    v["description"] = json!(
        "conner_flap_ase as a modal model: modes plunge (h/b) and pitch, the flap a control \
         surface (modal.controls) whose column and hinge-moment row are Theodorsen's, Q(k) and \
         the gust column tabulated at 60 k from 0.001 to 3 (tests/control_columns.rs writes it \
         and checks it equals the section; docs/control.md)"
    );
    v["source"] = json!("models/conner_flap_ase.json, tabulated");
    let path = common::repo_path("models/conner_flap_table_ase.json");
    if std::env::var_os("FLUTTERSIM_WRITE_MODELS").is_some() {
        std::fs::write(&path, serde_json::to_string_pretty(&v).unwrap() + "\n").unwrap();
    }
    let shipped = model("conner_flap_table_ase");
    let generated = load(&v, "generated.json");
    assert_eq!(shipped.system().aero(), generated.system().aero());
    assert_eq!(shipped.system().structure(), generated.system().structure());
    assert_eq!(shipped.actuators(), generated.actuators());
    let text = std::fs::read_to_string(common::repo_path(
        "models/controllers/conner_flap_table_suppression.json",
    ))
    .unwrap();
    let shipped_k = Lti::from_json(&text, "shipped").unwrap();
    let (_, k) = controllers(section.system().semichord());
    assert_eq!(
        (shipped_k.inputs, shipped_k.outputs),
        (k.inputs.clone(), k.outputs.clone())
    );
    within(
        "shipped table controller vs the section's in modal coordinates",
        (&shipped_k.d - &k.d).norm(),
        1e-15,
    );
}

/// A locked surface is the plain modal model: the table's hinge stiffness x 1e3 and x 1e5
/// against the same table without the control column and hinge row (flutter determinant on
/// both, the same spline). The speed and frequency converge as 1/k_δ; extrapolated from the two
/// (Richardson), they are the plain model's. Measured: 9.3e-6 and 9.3e-8 (speed at x 1e3, x 1e5),
/// extrapolated 2.2e-10 (speed) and 3.8e-10 (frequency); tolerances about 10x.
#[test]
fn a_locked_surface_is_the_plain_modal_model() {
    const LIMIT_RTOL: f64 = 4e-9;
    use fluttersim::stability::determinant::{determinant_flutter, DeterminantSettings};
    let section = model("conner_flap_ase");
    let k = knots();
    let flutter = |m: &Model| {
        determinant_flutter(
            m.system(),
            &DeterminantSettings {
                k_min: 0.05,
                k_max: 1.0,
                ..DeterminantSettings::default()
            },
        )
        .unwrap()
        .into_iter()
        .find(|p| (10.0..40.0).contains(&p.speed))
        .expect("a crossing")
    };
    let stiff = |factor: f64| {
        let mut v = as_table(&section, &k, 2);
        let c = &mut v["modal"]["controls"][0];
        c["stiffness"] = json!(c["stiffness"].as_f64().unwrap() * factor);
        flutter(&load(&v, "stiff.json"))
    };
    let mut plain = as_table(&section, &k, 2);
    plain["modal"].as_object_mut().unwrap().remove("controls");
    for part in ["real", "imag"] {
        for m in plain["aero"]["table"][part].as_array_mut().unwrap() {
            let rows = m.as_array_mut().unwrap();
            rows.truncate(2);
            for row in rows {
                row.as_array_mut().unwrap().truncate(2);
            }
        }
    }
    for part in ["real", "imag"] {
        for col in plain["aero"]["gust"][part].as_array_mut().unwrap() {
            col.as_array_mut().unwrap().truncate(2);
        }
    }
    let p = flutter(&load(&plain, "plain.json"));
    let (p3, p5) = (stiff(1e3), stiff(1e5));
    within("k x 1e3 vs plain, speed", rel(p3.speed, p.speed), 1e-4);
    within("k x 1e5 vs plain, speed", rel(p5.speed, p.speed), 1e-6);
    // Error ~ 1/k: U(∞) = U₅ + (U₅ − U₃)/(100 − 1).
    let extrapolate = |a: f64, b: f64| b + (b - a) / 99.0;
    within(
        "locked surface (extrapolated) vs plain, speed",
        rel(extrapolate(p3.speed, p5.speed), p.speed),
        LIMIT_RTOL,
    );
    within(
        "locked surface (extrapolated) vs plain, frequency",
        rel(extrapolate(p3.frequency, p5.frequency), p.frequency),
        LIMIT_RTOL,
    );
}

/// Every malformed `modal.controls` is refused naming the field, the value and what was
/// expected.
#[test]
fn bad_control_surfaces_are_refused_with_the_field() {
    let section = model("conner_flap_ase");
    let k: Vec<f64> = vec![0.001, 0.5, 1.0];
    let good = as_table(&section, &k, 2);
    let case = |edit: &dyn Fn(&mut Value), wants: &[&str]| {
        let mut v = good.clone();
        edit(&mut v);
        let e = load_err(&v);
        for w in wants {
            assert!(e.contains(w), "{w:?} not in: {e}");
        }
    };
    // No control declared: the table has a column too many.
    case(
        &|v| {
            v["modal"].as_object_mut().unwrap().remove("controls");
            v["aero"]["load_rows"] = json!(["hinge"]);
        },
        &[
            "aero.table (k = 0.001)",
            "3 rows of 2 numbers each (n = 2 modes)",
        ],
    );
    fn control(v: &mut Value) -> &mut Value {
        &mut v["modal"]["controls"][0]
    }
    // Two controls for one control column.
    case(
        &|v| {
            let c = control(v).clone();
            let mut c2 = c.clone();
            c2["name"] = json!("tab");
            c2["column"] = json!(0);
            c2.as_object_mut().unwrap().remove("hinge_row");
            v["modal"]["controls"] = json!([c, c2]);
        },
        &["3 rows of 4 numbers each (2 modes and 2 control columns of modal.controls)"],
    );
    // The same column named twice.
    case(
        &|v| {
            let c = control(v).clone();
            let mut c2 = c.clone();
            c2["name"] = json!("tab");
            c2.as_object_mut().unwrap().remove("hinge_row");
            v["modal"]["controls"] = json!([c, c2]);
            for part in ["real", "imag"] {
                for m in v["aero"]["table"][part].as_array_mut().unwrap() {
                    for row in m.as_array_mut().unwrap() {
                        row.as_array_mut().unwrap().push(json!(0.0));
                    }
                }
            }
        },
        &[
            "`modal.controls[1].column` = 2",
            "modal.controls[0] is column 2",
        ],
    );
    case(
        &|v| control(v)["column"] = json!(3),
        &["`modal.controls[0].column` = 3", "0 to 2"],
    );
    case(
        &|v| control(v)["name"] = json!("pitch"),
        &[
            "`modal.controls[0].name` = \"pitch\"",
            "taken: plunge, pitch",
        ],
    );
    case(
        &|v| control(v)["hinge_row"] = json!(1),
        &[
            "`modal.controls[0].hinge_row` = 1",
            "after the 2 rows of the modes: 2 to 2",
        ],
    );
    case(
        &|v| control(v)["hinge_row"] = json!(3),
        &["`modal.controls[0].hinge_row` = 3"],
    );
    // Without a hinge row, the third row is an unnamed load row.
    case(
        &|v| {
            control(v).as_object_mut().unwrap().remove("hinge_row");
        },
        &["`aero.table` = 3 rows", "name the extra load rows"],
    );
    case(
        &|v| control(v)["inertia"] = json!(0.0),
        &["`modal.controls[0].inertia` = 0.0", "> 0"],
    );
    case(
        &|v| control(v)["stiffness"] = json!(-1.0),
        &["`modal.controls[0].stiffness` = -1.0"],
    );
    case(
        &|v| control(v)["damping"] = json!(-1.0),
        &["`modal.controls[0].damping` = -1.0", ">= 0"],
    );
    case(
        &|v| control(v)["coupling"] = json!([1.0]),
        &[
            "`modal.controls[0].coupling` = 1 numbers",
            "one per mode (2)",
        ],
    );
    case(
        &|v| control(v)["actuator"] = json!({"time_constant": 0.0}),
        &["`modal.controls[0].actuator.time_constant` = 0.0"],
    );
    case(
        &|v| control(v)["typo"] = json!(1),
        &["unknown field `typo`"],
    );
    case(
        &|v| v["modal"]["zeta"] = json!([0.01, 0.02]),
        &["`modal.zeta`", "given with `modal.controls`"],
    );
    // A coupling that makes the mass matrix indefinite is the coupling's fault, not the
    // modes' mass's.
    case(
        &|v| control(v)["coupling"] = json!([10.0, 10.0]),
        &[
            "`modal.controls[0].coupling` = [10.0, 10.0] with inertia 0.0003264",
            "I_d - m_hdT M^-1 m_hd > 0",
            "positive definite (here -",
        ],
    );
    let e = {
        let mut v = good.clone();
        control(&mut v)["coupling"] = json!([10.0, 10.0]);
        load_err(&v)
    };
    assert!(!e.contains("modal.mass"), "{e}");
}

/// A flap whose inertial coupling makes the mass matrix indefinite is named by the flap's own
/// fields (the section's and the wing's), not by the structure's mass: the flap's inertia about
/// its hinge less its coupling with the other coordinates must stay > 0.
#[test]
fn a_flap_that_makes_the_mass_indefinite_is_named_by_its_fields() {
    let err = |name: &str, edit: &dyn Fn(&mut Value)| {
        let text =
            std::fs::read_to_string(common::repo_path(&format!("models/{name}.json"))).unwrap();
        let mut v: Value = serde_json::from_str(&text).unwrap();
        edit(&mut v);
        load_err(&v)
    };
    let e = err("conner_flap_ase", &|v| {
        v["section"]["flap"]["static_moment"] = json!(0.05)
    });
    for want in [
        "`section.flap.static_moment` = 0.05 with section.flap.inertia = 0.0003264",
        "I_beta - m_betaT M^-1 m_beta > 0",
    ] {
        assert!(e.contains(want), "{want:?} not in: {e}");
    }
    assert!(!e.contains("section.mass"), "{e}");
    let e = err("goland", &|v| {
        v["wing"]["flap"] = json!({"y0": 1.8288, "y1": 4.8768, "hinge": 0.2,
            "static_moment": 30.0, "inertia": 0.2, "k_beta": 8000.0});
    });
    for want in [
        "`wing.flap.static_moment` = 30.0 with wing.flap.inertia = 0.2",
        "positive definite (here -",
    ] {
        assert!(e.contains(want), "{want:?} not in: {e}");
    }
    assert!(!e.contains("wing.mass"), "{e}");
}
