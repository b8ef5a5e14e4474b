//! Freeplay in the flap hinge of Conner's section, integrated region by region
//! (fluttersim::nonlinear): against the linear model, a piecewise-linear invariance, the
//! switching surface, and an independent adaptive integrator.

mod common;

use common::{model, rel, within};
use fluttersim::nonlinear::{simulate_freeplay, Freeplay, FreeplayRun};
use fluttersim::statespace::StateSpace;
use nalgebra::DVector;

/// Conner et al.'s freeplay of ±2.12° (0.037 rad), in the hinge spring of `conner_flap`.
const GAP: f64 = 0.037;

fn plant(speed: f64) -> (StateSpace, Freeplay) {
    let m = model("conner_flap");
    let fitted = m.case().unwrap().fit(false).unwrap();
    let ss = fitted.state_space(m.system(), speed).unwrap();
    let k = m.section().unwrap().flap.unwrap().k_beta;
    (
        ss,
        Freeplay {
            output: "beta".into(),
            input: "hinge_moment".into(),
            stiffness: k,
            gap: GAP,
        },
    )
}

/// A flap released from `beta0` (rad) at rest.
fn released(ss: &StateSpace, beta0: f64) -> DVector<f64> {
    let n = ss.dof();
    let mut x = DVector::zeros(ss.states());
    x[n + 2] = beta0; // the state is [q̇, q, x_a]: q = [h/b, θ, β]
    x
}

fn beta(ss: &StateSpace, run: &FreeplayRun) -> Vec<f64> {
    let i = ss.outputs().iter().position(|s| s.name == "beta").unwrap();
    run.states.iter().map(|x| (ss.c().row(i) * x)[0]).collect()
}

/// With no gap the freeplay is no nonlinearity: the run is the linear exact propagation.
/// Measured: 1.7e-13 of the largest state.
#[test]
fn no_gap_is_the_linear_model() {
    const LINEAR_RTOL: f64 = 2e-12;
    let (ss, mut fp) = plant(15.0);
    fp.gap = 0.0;
    let x0 = released(&ss, 0.05);
    let run = simulate_freeplay(&ss, &fp, &x0, 1.0, 1e-3).unwrap();
    let (phi, _, _) = fluttersim::sim::discretize(ss.a(), ss.b(), 1e-3);
    let mut x = x0.clone();
    let mut worst: f64 = 0.0;
    let scale = x0.amax();
    for xs in run.states.iter().skip(1) {
        x = &phi * &x;
        worst = worst.max((xs - &x).amax() / scale);
    }
    within(
        "freeplay with no gap vs the linear propagation",
        worst,
        LINEAR_RTOL,
    );
}

/// Piecewise linear with boundaries at ±δ: scaling the gap and the initial state together
/// scales the whole response (the switching times unchanged). Measured: 2.9e-12 (1.4e-12 with
/// the bisection of the first step; switches now by safeguarded Newton).
#[test]
fn the_response_scales_with_the_gap() {
    const SCALING_RTOL: f64 = 1e-11;
    let (ss, fp) = plant(15.0);
    let s = 3.7;
    let a = simulate_freeplay(&ss, &fp, &released(&ss, 2.0 * GAP), 2.0, 1e-3).unwrap();
    let big = Freeplay {
        gap: s * GAP,
        ..fp.clone()
    };
    let b = simulate_freeplay(&ss, &big, &released(&ss, 2.0 * s * GAP), 2.0, 1e-3).unwrap();
    assert!(a.switches.len() > 4, "{} switches", a.switches.len());
    assert_eq!(a.switches.len(), b.switches.len());
    let worst = a
        .states
        .iter()
        .zip(&b.states)
        .map(|(x, y)| (x * s - y).amax() / y.amax().max(1e-300))
        .fold(0.0, f64::max);
    let times = a
        .switches
        .iter()
        .zip(&b.switches)
        .map(|(p, q)| (p.0 - q.0).abs())
        .fold(0.0, f64::max);
    within("freeplay response scaled with its gap", worst, SCALING_RTOL);
    assert!(times < 1e-12, "switching times moved by {times}");
}

/// Every switch is on the switching surface |β| = δ (90 switches in 2 s). Measured: 5.6e-16
/// of δ (8.4e-15 with bisection).
#[test]
fn every_switch_is_on_the_gap_boundary() {
    const SURFACE_RTOL: f64 = 1e-13;
    let (ss, fp) = plant(15.0);
    let run = simulate_freeplay(&ss, &fp, &released(&ss, 3.0 * GAP), 2.0, 1e-3).unwrap();
    let worst = run
        .switches
        .iter()
        .map(|&(_, y, _)| (y.abs() - GAP).abs() / GAP)
        .fold(0.0, f64::max);
    println!("{} switches", run.switches.len());
    within("switch points vs the gap boundary", worst, SURFACE_RTOL);
}

/// An adaptive Dormand–Prince integration of the nonlinear equations (ẋ = Ax + B_u k(β −
/// f(β)), no knowledge of the switches; tolerance 1e-12) ends where the region-by-region
/// propagation does. Measured: 2.0e-9 of the state's size after 1 s (Dopri5 steps across the
/// kinks of f).
#[test]
fn an_adaptive_integrator_agrees() {
    const DOPRI_RTOL: f64 = 2e-8;
    struct Rhs<'a> {
        ss: &'a StateSpace,
        fp: &'a Freeplay,
        out: usize,
        inp: usize,
    }
    impl ode_solvers::System<f64, DVector<f64>> for Rhs<'_> {
        fn system(&self, _t: f64, x: &DVector<f64>, dx: &mut DVector<f64>) {
            let y = (self.ss.c().row(self.out) * x)[0];
            let d = self.fp.gap;
            let f = if y > d {
                y - d
            } else if y < -d {
                y + d
            } else {
                0.0
            };
            dx.gemv(1.0, self.ss.a(), x, 0.0);
            dx.axpy(
                self.fp.stiffness * (y - f),
                &self.ss.b().column(self.inp),
                1.0,
            );
        }
    }
    let (ss, fp) = plant(15.0);
    let x0 = released(&ss, 2.0 * GAP);
    let run = simulate_freeplay(&ss, &fp, &x0, 1.0, 1e-3).unwrap();
    let rhs = Rhs {
        ss: &ss,
        fp: &fp,
        out: ss.outputs().iter().position(|s| s.name == "beta").unwrap(),
        inp: ss
            .input_names()
            .iter()
            .position(|s| s == "hinge_moment")
            .unwrap(),
    };
    let mut solver = ode_solvers::Dopri5::from_param(
        rhs,
        0.0,
        1.0,
        0.0,
        x0,
        1e-12,
        1e-12,
        0.9,
        0.04,
        0.2,
        10.0,
        1e-3,
        0.0,
        10_000_000,
        1000,
        ode_solvers::dop_shared::OutputType::Sparse,
    );
    solver.integrate().unwrap();
    let end = solver.y_out().last().unwrap();
    let ours = run.states.last().unwrap();
    let e = (end - ours).amax() / ours.amax();
    within(
        "freeplay: Dopri5 vs region-by-region, state at 1 s",
        e,
        DOPRI_RTOL,
    );
    assert!(rel(end.amax(), ours.amax()) < DOPRI_RTOL);
}

/// Below the linear flutter speed (24.17 m/s), at 18 m/s, the linear section is stable, but in
/// the gap the flap has no spring and the section with a free flap is not: a small release
/// neither dies out nor diverges; it settles into a limit cycle whose amplitude is set by the
/// gap (Conner et al. 1997 find limit cycles from 0.18 U_F). Measured: β's peak over the last
/// two seconds of twelve 1.794 δ, 8.9e-7 from the peak over the two before (532 switches).
#[test]
fn freeplay_makes_a_limit_cycle_below_flutter() {
    let (ss, fp) = plant(18.0);
    let run = simulate_freeplay(&ss, &fp, &released(&ss, 1.5 * GAP), 12.0, 1e-3).unwrap();
    let b = beta(&ss, &run);
    let peak = |from: f64, to: f64| {
        run.t
            .iter()
            .zip(&b)
            .filter(|(t, _)| **t >= from && **t < to)
            .map(|(_, y)| y.abs())
            .fold(0.0, f64::max)
    };
    let (late, earlier) = (peak(10.0, 12.0), peak(8.0, 10.0));
    println!(
        "LCO: peak beta {:.4} delta (last 2 s), {:.4} delta (before); {} switches",
        late / GAP,
        earlier / GAP,
        run.switches.len()
    );
    assert!(late > GAP && late < 20.0 * GAP, "{late}");
    within(
        "limit cycle: late vs earlier peak",
        rel(late, earlier),
        1e-5,
    );
    // The linear section alone decays from the same release.
    let linear = Freeplay { gap: 0.0, ..fp };
    let lin = simulate_freeplay(&ss, &linear, &released(&ss, 1.5 * GAP), 12.0, 1e-3).unwrap();
    let lb = beta(&ss, &lin);
    assert!(lb.last().unwrap().abs() < 1e-3 * GAP);
}

#[test]
fn bad_freeplay_settings_are_refused() {
    let (ss, fp) = plant(15.0);
    let x0 = released(&ss, 0.01);
    for (bad, field) in [
        (
            Freeplay {
                output: "bta".into(),
                ..fp.clone()
            },
            "output",
        ),
        (
            Freeplay {
                input: "hinge".into(),
                ..fp.clone()
            },
            "input",
        ),
        (
            Freeplay {
                gap: -0.01,
                ..fp.clone()
            },
            "gap",
        ),
        (
            Freeplay {
                stiffness: f64::NAN,
                ..fp.clone()
            },
            "stiffness",
        ),
        (
            Freeplay {
                output: "hinge_moment".into(),
                ..fp.clone()
            },
            "output",
        ),
    ] {
        let e = simulate_freeplay(&ss, &bad, &x0, 1.0, 1e-3)
            .unwrap_err()
            .to_string();
        assert!(e.contains(field), "{e}");
    }
    assert!(simulate_freeplay(&ss, &fp, &x0, 1.0, 0.0).is_err());
    assert!(simulate_freeplay(&ss, &fp, &DVector::zeros(3), 1.0, 1e-3).is_err());
}
