//! Harmonic balance of several nonlinearities (issue 31, docs/nonlinear.md): Lee, Price & Wong's
//! cubic-pitch section with a second, hardening cubic spring in plunge. With the second law
//! linear it is one-nonlinearity harmonic balance; with both, the harmonics 1, 3, 5 of every
//! coordinate agree with time integration (Dormand–Prince at 1e-10) to well within 1 %.

mod common;

use common::{model_edited, within};
use fluttersim::job::nonlinear::{feedbacks, run, sweep, NonlinearSettings, SweepSettings};
use fluttersim::job::{self, InputKind};
use fluttersim::nonlinear::balance::{refine_several, solve, solve_several, RefineStop};
use fluttersim::nonlinear::Method;
use fluttersim::Model;
use serde_json::json;

/// The cubic-pitch section (β = 3) with a cubic plunge spring `k_h (h + c h³)`.
fn two_cubics(c: f64) -> Model {
    model_edited("lee_price_wong_cubic", |v| {
        v["nonlinear"] = json!([
            {"coordinate": "pitch", "kind": "polynomial", "cubic": 3.0},
            {"coordinate": "plunge", "kind": "polynomial", "cubic": c}
        ]);
    })
}

/// Several-law balance with the second law linear against one-law balance: measured 0 in the
/// amplitudes and frequency (the same equivalent system, the same bisection, the same mode).
const ONE_LAW_RTOL: f64 = 1e-9;
/// Three harmonics against time integration (first harmonic of θ and h over the last 10
/// periods of a settled cycle, Dopri5 at 1e-10): measured 5.1e-8 (U* = 6.5) and 1.1e-5
/// (U* = 7.5; frequency 5.0e-6); the issue asks for 1 %. One harmonic alone is 0.72–0.81 %
/// (6.5) and 1.9–4.2 % (7.5) off (reported).
const SEVERAL_VS_TIME_RTOL: f64 = 1e-4;

#[test]
fn several_laws_with_a_linear_second_are_one_law_balance() {
    // cubic = 0: the plunge law is the linear spring (it exerts no force).
    let m = two_cubics(0.0);
    let fitted = job::fit_for(&m, &InputKind::impulse_plunge()).unwrap();
    let ss = fitted.state_space(m.system(), 7.0).unwrap();
    let fbs = feedbacks(&m, &ss).unwrap();
    let scale = 3f64.powf(-0.5);
    let one = solve(&ss, &fbs[0], 1e-3 * scale, 1e2 * scale, 300).unwrap();
    let several = solve_several(&ss, &fbs, 1e-3 * scale, 1e2 * scale, 300).unwrap();
    assert_eq!(one.len(), 1);
    assert_eq!(several.len(), 1);
    let (a, b) = (&one[0], &several[0]);
    let h = a.outputs.iter().find(|(n, _)| n == "h").unwrap().1;
    let worst = [
        (b.amplitudes[0] - a.amplitude).abs() / a.amplitude,
        (b.omega - a.omega).abs() / a.omega,
        (b.amplitudes[1] - h).abs() / h,
    ]
    .into_iter()
    .fold(0.0, f64::max);
    assert_eq!(a.stable, b.stable);
    within(
        "several-law balance, second law linear, vs one-law balance (theta, omega, h)",
        worst,
        ONE_LAW_RTOL,
    );
}

#[test]
fn several_laws_harmonic_balance_matches_time_integration() {
    let m = two_cubics(0.5);
    let fitted = job::fit_for(&m, &InputKind::impulse_plunge()).unwrap();
    let scale = 3f64.powf(-0.5);
    let mut worst = 0.0_f64;
    for speed in [6.5, 7.5] {
        let ss = fitted.state_space(m.system(), speed).unwrap();
        let fbs = feedbacks(&m, &ss).unwrap();
        let sols = solve_several(&ss, &fbs, 1e-3 * scale, 1e2 * scale, 300).unwrap();
        assert_eq!(sols.len(), 1, "one cycle at U* = {speed}");
        assert!(sols[0].stable);
        let refined = refine_several(&ss, &fbs, &sols[0], 3).expect("Newton converges");
        // A start that does not match the nonlinearities says so (typed), not `None`.
        for wrong in [&fbs[..0], &fbs[..1]] {
            assert_eq!(
                refine_several(&ss, wrong, &sols[0], 3).unwrap_err(),
                RefineStop::MismatchedStart
            );
        }
        let settings = NonlinearSettings {
            speed,
            duration_s: 1500.0,
            dt_s: 0.05,
            initial: vec![("theta".into(), 0.05)],
            impulse: None,
            method: Method::Auto,
            lco: Default::default(),
        };
        let r = run(&m, &fitted, &settings, None, None).unwrap();
        assert_eq!(
            r.lco.status,
            fluttersim::nonlinear::lco::LcoStatus::Settled,
            "U* = {speed}"
        );
        let first = |name: &str| {
            r.lco
                .amplitudes
                .iter()
                .find(|a| a.name == name)
                .unwrap()
                .first_harmonic
        };
        let omega = 2.0 * std::f64::consts::PI * r.lco.frequency_hz.unwrap();
        for (i, name) in ["theta", "h"].into_iter().enumerate() {
            let t = first(name);
            let one = (sols[0].amplitudes[i] - t).abs() / t;
            let three = (refined.amplitudes[i] - t).abs() / t;
            println!(
                "U* = {speed}: {name} time integration {t:.6e}, one harmonic {:.6e} ({one:.2e}), harmonics 1, 3, 5 {:.6e} ({three:.2e})",
                sols[0].amplitudes[i], refined.amplitudes[i]
            );
            worst = worst.max(three);
        }
        let f = (refined.omega - omega).abs() / omega;
        println!(
            "U* = {speed}: frequency {:.6e} vs {omega:.6e} ({f:.2e})",
            refined.omega
        );
        worst = worst.max(f);
    }
    within(
        "two cubic springs: harmonic balance (1, 3, 5) vs time integration",
        worst,
        SEVERAL_VS_TIME_RTOL,
    );
}

#[test]
fn several_laws_refuse_an_asymmetric_one() {
    let m = model_edited("lee_price_wong_cubic", |v| {
        v["nonlinear"] = json!([
            {"coordinate": "pitch", "kind": "polynomial", "cubic": 3.0},
            {"coordinate": "plunge", "kind": "freeplay", "gap": 0.1, "offset": 0.05}
        ]);
    });
    let fitted = job::fit_for(&m, &InputKind::impulse_plunge()).unwrap();
    let ss = fitted.state_space(m.system(), 7.0).unwrap();
    let fbs = feedbacks(&m, &ss).unwrap();
    let e = solve_several(&ss, &fbs, 1e-3, 1.0, 30)
        .unwrap_err()
        .to_string();
    assert!(e.contains("freeplay (plunge)") && e.contains("odd"), "{e}");
    let e = solve_several(&ss, &fbs[..1], 1.0, 0.5, 30)
        .unwrap_err()
        .to_string();
    assert!(e.contains("a_min < a_max"), "{e}");
    assert!(solve_several(&ss, &[], 1e-3, 1.0, 30).is_err());
}

/// `lco`'s harmonic balance of several nonlinearities (`job::nonlinear::sweep`: solve_several,
/// refine_several, the shooting from the several-law one-harmonic cycle) against time
/// integration of the same model (`run`, Dopri5 at 1e-10, first harmonics over the last 10
/// periods): each point's θ and h amplitudes (h read from the plunge law's own refinement),
/// frequency and largest Floquet multiplier (the shooting from harmonic balance finds the
/// time integration's orbit). Measured: amplitudes 5.1e-8 (U* = 6.5) and 1.1e-5 (7.5; h
/// 2.6e-6), frequency 5.0e-6 (tolerance [`SEVERAL_VS_TIME_RTOL`]; the issue asks 1 %); largest
/// |μ| 4.2e-11 and 2.6e-10 (0.759250, 0.741396).
#[test]
fn lco_balances_several_nonlinearities_and_agrees_with_time_integration() {
    /// Largest |μ| of the shooting from harmonic balance against the time integration's own:
    /// the same orbit from two starts (Dopri5 at 1e-12, central differences of 1e-5);
    /// measured 4.2e-11 (U* = 6.5) and 2.6e-10 (7.5), about 10 times the larger.
    const SAME_ORBIT_TOL: f64 = 3e-9;
    let m = two_cubics(0.5);
    let fitted = job::fit_for(&m, &InputKind::impulse_plunge()).unwrap();
    let speeds = vec![6.5, 7.5];
    let (duration_s, dt_s) = (1500.0, 0.05);
    let initial = vec![("theta".to_string(), 0.05)];
    let settings = SweepSettings {
        speeds: speeds.clone(),
        duration_s,
        dt_s,
        initial: initial.clone(),
        method: Method::Auto,
        lco: Default::default(),
        up: false,
        down: false,
        harmonic_balance: true,
        controller: None,
    };
    let r = sweep(&m, &fitted, &settings, &mut |_, _| {}).unwrap();
    assert!(
        r.warnings.iter().all(|w| !w.contains("harmonic balance")),
        "{:?}",
        r.warnings
    );
    let (mut amplitude, mut frequency, mut multiplier) = (0.0_f64, 0.0_f64, 0.0_f64);
    for speed in speeds {
        let hb: Vec<_> = r
            .points
            .iter()
            .filter(|p| p.method == "harmonic_balance" && p.speed == speed)
            .collect();
        assert_eq!(hb.len(), 1, "one cycle at U* = {speed}");
        let p = hb[0];
        assert!(p.stable, "U* = {speed}");
        assert_eq!(p.shooting.as_deref(), Some("converged"), "U* = {speed}");
        let ti = run(
            &m,
            &fitted,
            &NonlinearSettings {
                speed,
                duration_s,
                dt_s,
                initial: initial.clone(),
                impulse: None,
                method: Method::Auto,
                lco: Default::default(),
            },
            None,
            None,
        )
        .unwrap();
        assert_eq!(
            ti.lco.status,
            fluttersim::nonlinear::lco::LcoStatus::Settled,
            "U* = {speed}"
        );
        for name in ["theta", "h"] {
            let t = ti
                .lco
                .amplitudes
                .iter()
                .find(|a| a.name == name)
                .unwrap()
                .first_harmonic;
            let d = (p.amplitude[name] - t).abs() / t;
            println!(
                "U* = {speed}: {name} lco harmonic balance {:.6e}, time integration {t:.6e} ({d:.2e})",
                p.amplitude[name]
            );
            amplitude = amplitude.max(d);
        }
        let f = ti.lco.frequency_hz.unwrap();
        frequency = frequency.max((p.frequency - f).abs() / f);
        let mu = ti.floquet.as_ref().expect("a settled cycle's multipliers");
        let d = (p.floquet_max.unwrap() - mu.max_modulus).abs();
        println!(
            "U* = {speed}: largest |mu| {:.9} (harmonic balance start) vs {:.9} ({d:.2e}); frequency {:.6e} vs {f:.6e} Hz",
            p.floquet_max.unwrap(),
            mu.max_modulus,
            p.frequency
        );
        multiplier = multiplier.max(d);
    }
    within(
        "lco: two cubic springs, harmonic balance amplitudes (theta, h) vs time integration",
        amplitude,
        SEVERAL_VS_TIME_RTOL,
    );
    within(
        "lco: two cubic springs, harmonic balance frequency vs time integration",
        frequency,
        SEVERAL_VS_TIME_RTOL,
    );
    within(
        "lco: two cubic springs, largest |mu| from harmonic balance vs time integration",
        multiplier,
        SAME_ORBIT_TOL,
    );
}
