//! A trailing-edge flap over a span range of the strip-theory wing (`UniformWing::flap_aero`,
//! `aero::strip::StripFlap`): its columns against a quadrature of the strip terms, its
//! hinge-moment entry against the flap section scaled, and the wing without the flap's row and
//! column against the plain wing. Only the aerodynamics exist so far (no flap structure).

mod common;

use common::within;
use fluttersim::aero::strip::StripAero;
use fluttersim::aero::theodorsen::{SectionAero, TheodorsenKind};
use fluttersim::io::model_file::ModelForm;
use fluttersim::wing::UniformWing;
use nalgebra::DMatrix;
use num_complex::Complex64;

fn goland() -> UniformWing {
    match common::model("goland").form() {
        ModelForm::Wing(w) => *w,
        _ => panic!("goland is a wing"),
    }
}

const KS: [f64; 5] = [0.0, 0.05, 0.2, 0.7, 2.0];

/// The flap's span, 30 % to 80 % of the semi-span, hinged at 60 % of the chord (c = 0.2).
fn flapped(w: &UniformWing) -> (StripAero, f64, f64, f64) {
    let (y0, y1, c) = (0.3 * w.semi_span, 0.8 * w.semi_span, 0.2);
    (
        w.flap_aero(TheodorsenKind::Exact, y0, y1, c).unwrap(),
        y0,
        y1,
        c,
    )
}

/// The flap's column, row and load-row entries against composite Simpson over 2000 intervals
/// of the strip terms (the flap section's Q at each station times the mode shapes there): the
/// code integrates by Gauss-Legendre on panels. Measured 8.6e-15 (largest entry difference
/// over the largest entry of Q); tolerance about 10x.
#[test]
fn the_flap_columns_integrate_the_strip_terms() {
    const QUADRATURE_RTOL: f64 = 1e-13;
    let w = goland();
    let (aero, y0, y1, c) = flapped(&w);
    let (nb, nt) = (w.bending_modes, w.torsion_modes);
    let n = nb + nt;
    let b = w.semichord();
    let intervals = 2000;
    let h = (y1 - y0) / intervals as f64;
    let stations: Vec<(f64, f64, Vec<f64>, Vec<f64>)> = (0..=intervals)
        .map(|i| {
            let y = y0 + h * i as f64;
            let weight = h / 3.0
                * if i == 0 || i == intervals {
                    1.0
                } else if i % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
            let (phi, psi) = w.mode_shapes_at(y);
            (y, weight, phi, psi)
        })
        .collect();
    let section = SectionAero::new(b, w.a(), TheodorsenKind::Exact).with_flap(c);
    let mut worst: f64 = 0.0;
    for k in KS {
        let q = aero.q(k);
        let s = section.q(k);
        // Rows 0..n and the flap row n, then the load rows n+1..n+4; column n the flap's.
        let mut expected = DMatrix::<Complex64>::zeros(n + 4, 1);
        let mut row = DMatrix::<Complex64>::zeros(1, n);
        for (y, wt, phi, psi) in &stations {
            for i in 0..nb {
                expected[(i, 0)] += s[(0, 2)] / b * phi[i] * *wt;
                row[(0, i)] += s[(2, 0)] / b * phi[i] * *wt;
            }
            for j in 0..nt {
                expected[(nb + j, 0)] += s[(1, 2)] * psi[j] * *wt;
                row[(0, nb + j)] += s[(2, 1)] * psi[j] * *wt;
            }
            expected[(n, 0)] += s[(2, 2)] * *wt;
            expected[(n + 1, 0)] += -s[(0, 2)] / b * *wt;
            expected[(n + 2, 0)] += -s[(0, 2)] / b * *y * *wt;
            expected[(n + 3, 0)] += s[(1, 2)] * *wt;
        }
        let scale = q.iter().map(|z| z.norm()).fold(0.0, f64::max);
        let col_err = (q.column(n) - &expected)
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max);
        let row_err = (q.view((n, 0), (1, n)) - &row)
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max);
        worst = worst.max(col_err.max(row_err) / scale);
    }
    within(
        "wing flap column and row vs Simpson of the strip terms",
        worst,
        QUADRATURE_RTOL,
    );
}

/// The hinge moment on the flap's own rotation, the flap's gust row and its lift are the flap
/// section's per unit span times the flap's span (the flap rotates rigidly: every strip of it
/// carries the same forces). Measured: 0 (the same products).
#[test]
fn the_flap_terms_are_the_flap_section_scaled_by_its_span() {
    const SCALED_RTOL: f64 = 1e-15;
    let w = goland();
    let (aero, y0, y1, c) = flapped(&w);
    let n = w.bending_modes + w.torsion_modes;
    let b = w.semichord();
    let section = SectionAero::new(b, w.a(), TheodorsenKind::Exact).with_flap(c);
    let l = y1 - y0;
    let mut worst: f64 = 0.0;
    for k in KS {
        let (q, s) = (aero.q(k), section.q(k));
        let g = aero.gust_column(k);
        let gs = section.gust_column(k);
        for (ours, theirs) in [
            (q[(n, n)], s[(2, 2)] * l),
            (q[(n + 1, n)], -s[(0, 2)] / b * l),
            (q[(n + 3, n)], s[(1, 2)] * l),
            (g[(n, 0)], gs[(2, 0)] * l),
        ] {
            worst = worst.max((ours - theirs).norm() / theirs.norm().max(f64::MIN_POSITIVE));
        }
    }
    within(
        "wing flap terms vs the flap section scaled",
        worst,
        SCALED_RTOL,
    );
}

/// A locked flap (β = 0) leaves the plain wing: without the flap's row and column, Q and the
/// gust column are the plain wing's, bit for bit.
#[test]
fn without_its_flap_the_wing_is_the_plain_wing() {
    let w = goland();
    let (aero, _, _, _) = flapped(&w);
    let plain = w
        .system(
            "goland",
            TheodorsenKind::Exact,
            1.225,
            fluttersim::units::UnitSystem::Si,
            None,
        )
        .unwrap();
    let n = w.bending_modes + w.torsion_modes;
    assert_eq!(aero.dof(), n + 1);
    assert_eq!(aero.rows(), n + 4);
    let keep: Vec<usize> = (0..n).chain(n + 1..n + 4).collect();
    for k in KS {
        let (q, p) = (aero.q(k), plain.q_full(k));
        let without = DMatrix::from_fn(n + 3, n, |r, c| q[(keep[r], c)]);
        assert_eq!(without, p, "k = {k}");
        let g = aero.gust_column(k);
        let without = DMatrix::from_fn(n + 3, 1, |r, _| g[(keep[r], 0)]);
        assert_eq!(Some(without), plain.aero().gust_column(k), "gust, k = {k}");
    }
}

/// A flap outside the span or a hinge outside the chord is refused, naming the field.
#[test]
fn a_flap_outside_the_wing_is_refused_with_the_field() {
    let w = goland();
    let l = w.semi_span;
    let kind = TheodorsenKind::Exact;
    for (y0, y1, c, wants) in [
        (-0.1, 1.0, 0.2, "wing.flap.y0"),
        (l, l, 0.2, "wing.flap.y0"),
        (1.0, 1.0, 0.2, "wing.flap.y1"),
        (1.0, l * 1.01, 0.2, "wing.flap.y1"),
        (1.0, f64::NAN, 0.2, "wing.flap.y1"),
        (1.0, 2.0, 1.0, "wing.flap.hinge"),
        (1.0, 2.0, w.a(), "wing.flap.hinge"),
    ] {
        let e = w.flap_aero(kind, y0, y1, c).unwrap_err().to_string();
        assert!(e.contains(wants), "{wants} not in {e}");
    }
}

/// Goland's wing with a flap over 30-80 % of the span (model file `wing.flap`), its hinge
/// stiffness scaled by `factor`; the flap's static moment and inertia are in the proportions of
/// Conner's flap to its section (S_β/S = 0.046, I_β/I_α = 0.024), its hinge frequency
/// √(k_β/I_β) = 200 rad/s.
fn goland_flap(factor: f64, actuator: bool) -> fluttersim::Model {
    common::model_edited("goland", |v| {
        let mut flap = serde_json::json!({
            "y0": 0.3 * 6.096, "y1": 0.8 * 6.096, "hinge": 0.2,
            "static_moment": 0.3, "inertia": 0.2,
            "k_beta": 8.0e3 * factor, "zeta_beta": 0.01
        });
        if actuator {
            flap["actuator"] = serde_json::json!({"time_constant": 0.01});
        }
        v["wing"]["flap"] = flap;
    })
}

/// A locked flap is the plain wing: the hinge stiffness x 1e3 and x 1e5 converge to Goland's
/// flutter point as 1/k_β (flutter determinant), and extrapolated (Richardson) equal it.
/// Measured: 2.0e-5 and 2.0e-7 (speed at x 1e3, x 1e5), extrapolated 9.2e-11 (speed) and
/// 1.2e-10 (frequency); tolerances about 10x.
#[test]
fn a_locked_wing_flap_is_the_plain_wing() {
    const LIMIT_RTOL: f64 = 1.2e-9;
    use fluttersim::stability::determinant::{determinant_flutter, DeterminantSettings};
    let flutter = |m: &fluttersim::Model| {
        determinant_flutter(
            m.system(),
            &DeterminantSettings {
                k_min: 0.05,
                k_max: 2.0,
                ..DeterminantSettings::default()
            },
        )
        .unwrap()
        .into_iter()
        .find(|p| (100.0..200.0).contains(&p.speed))
        .expect("a crossing")
    };
    let plain = flutter(&common::model("goland"));
    let (p3, p5) = (
        flutter(&goland_flap(1e3, false)),
        flutter(&goland_flap(1e5, false)),
    );
    within(
        "wing flap k x 1e3 vs plain wing",
        common::rel(p3.speed, plain.speed),
        2e-4,
    );
    within(
        "wing flap k x 1e5 vs plain wing",
        common::rel(p5.speed, plain.speed),
        2e-6,
    );
    let extrapolate = |a: f64, b: f64| b + (b - a) / 99.0;
    within(
        "locked wing flap (extrapolated) vs plain wing, speed",
        common::rel(extrapolate(p3.speed, p5.speed), plain.speed),
        LIMIT_RTOL,
    );
    within(
        "locked wing flap (extrapolated) vs plain wing, frequency",
        common::rel(extrapolate(p3.frequency, p5.frequency), plain.frequency),
        LIMIT_RTOL,
    );
}

/// `wing.flap` with an actuator gives the flap coordinate, its signals and the actuator
/// (gain the total hinge stiffness); a zero-gain loop around it crosses where the open loop
/// does (the same matrices: exactly).
#[test]
fn a_wing_flap_with_an_actuator_is_an_actuated_input() {
    use fluttersim::control::{close_loop, plant_with_actuators, Lti};
    let m = goland_flap(1.0, true);
    let s = m.system();
    let n = 8;
    assert_eq!(s.dof(), n + 1);
    assert_eq!(s.structure().names()[n], "flap");
    assert!(s.io().input_index("force:flap").is_some());
    let acts = m.actuators();
    assert_eq!(acts.len(), 1);
    assert_eq!(acts[0].drives, "force:flap");
    within(
        "wing flap actuator gain vs k_beta (y1 - y0)",
        common::rel(acts[0].gain, 8.0e3 * 0.5 * 6.096),
        1e-15,
    );
    let fitted = m.case().unwrap().fit(false).unwrap();
    let ss = fitted.state_space(s, 120.0).unwrap();
    let p = plant_with_actuators(&Lti::from_state_space(&ss), &acts).unwrap();
    let k = Lti::from_json(
        r#"{"inputs": ["torsion1"], "outputs": ["flap_command"], "gain": [[0.0]]}"#,
        "zero",
    )
    .unwrap();
    assert_eq!(close_loop(&p, &k, "zero").unwrap().a, p.a);
    // A bad field of the block is named.
    let e = fluttersim::Model::from_json_str(
        &{
            let text = std::fs::read_to_string(common::repo_path("models/goland.json")).unwrap();
            let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
            v["wing"]["flap"] = serde_json::json!({"y0": 1.0, "y1": 2.0, "hinge": 0.2,
                "static_moment": 0.1, "inertia": 0.0, "k_beta": 1.0});
            v.to_string()
        },
        "bad.json",
    )
    .map(|_| ())
    .unwrap_err();
    let mut msg = e.to_string();
    let mut src = std::error::Error::source(&e);
    while let Some(x) = src {
        msg.push_str(&format!(": {x}"));
        src = x.source();
    }
    assert!(msg.contains("wing.flap.inertia"), "{msg}");
}
