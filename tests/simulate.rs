//! Time-domain regression tests: growth and decay of the impulse response against the
//! state-space eigenvalues, the two integrators against each other, gust aerodynamics against
//! quasi-steady theory and Küssner's function, and the MCAP log read back.

mod common;

use std::f64::consts::PI;
use std::path::PathBuf;

use common::{model, rel, within, SHIPPED_MODELS};
use fluttersim::job::{self, InputKind, JobSettings};
use fluttersim::sim::{simulate, Excitation, Gust, Integrator, MemoryRecorder, SimSettings};
use fluttersim::stability::sweep::statespace_sweep;
use fluttersim::statespace::{Hysteretic, StateSpace};
use fluttersim::Model;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fluttersim-sim-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn flutter_speed(m: &Model) -> f64 {
    let fit = m.fit_rfa().unwrap();
    statespace_sweep(
        m.system(),
        &fit.realization,
        &m.sweep().speeds(),
        &mut |_, _| {},
    )
    .unwrap()
    .flutter[0]
        .speed
}

fn settings(m: &Model, speed: f64, out: PathBuf) -> JobSettings {
    // 40 periods of the critical mode at 200 samples a period; a growing run may stop earlier
    // at the amplitude bound, which still leaves tens of peaks.
    let fit = m.fit_rfa().unwrap();
    let modes = job::modes_at(m.system(), &fit.realization, speed).unwrap();
    let crit = modes.iter().max_by(|a, b| a.re.total_cmp(&b.re)).unwrap();
    let period = 2.0 * PI / crit.frequency;
    JobSettings {
        speed,
        input: InputKind::impulse_plunge(),
        impulse: 1e-3,
        duration_s: 40.0 * period,
        dt_s: period / 200.0,
        log_every: None,
        integrator: Integrator::Exact,
        max_amplitude: job::DEFAULT_MAX_AMPLITUDE,
        out,
    }
}

/// The design card's regression: for every shipped model the impulse response decays at 0.9
/// times the first instability speed (flutter or divergence) and grows at 1.1 times the
/// state-space flutter speed, and the growth rate identified from the logged response (matrix
/// pencil on the output the critical mode moves most, after 30 % of the run: the pole nearest
/// the mode's frequency, or the fastest-growing real pole of a static root) matches Re λ of the
/// critical eigenvalue. Measured: at most 4.7e-6 (dimitriadis_dn at 0.9 U_F; most below
/// 1e-10). The issue asked for 2 %; a line through the peaks was 5 % off at 0.9 U_F of
/// hodges_pierce, where the slowest lag root decays at the mode's own rate, and a line through
/// ln|y| 0.28 % off on ha145a_cg37 past divergence.
#[test]
fn impulse_response_grows_above_and_decays_below_flutter() {
    const PENCIL_RTOL: f64 = 5e-5;
    for name in SHIPPED_MODELS {
        let m = model(name);
        let uf = flutter_speed(&m);
        // Below the first instability: flutter, or divergence where it comes first (HA145A at
        // CG 37 %: divergence 216.5 ft/s, flutter 258 ft/s).
        let first = fluttersim::stability::divergence::divergence_speeds(m.system())
            .unwrap()
            .first()
            .map_or(uf, |d| d.speed.min(uf));
        for (speed, factor, grows) in [(0.9 * first, 0.9, false), (1.1 * uf, 1.1, true)] {
            let s = settings(&m, speed, tmp(&format!("{name}_{factor}.mcap")));
            let r = job::run(&m, &s, None).unwrap();
            let measured = r.measured_growth_rate.expect("enough peaks");
            println!(
                "{name:>20} at U = {:.4} ({factor} x first instability or flutter): predicted {:+.6}, measured {:+.6} 1/s ({:.3} %, on {} by {}, {})",
                s.speed,
                r.predicted_growth_rate,
                measured,
                100.0 * rel(measured, r.predicted_growth_rate),
                r.measured_on,
                r.measured_by,
                r.stop_reason
            );
            assert_eq!(r.stable, !grows, "{name} at {factor} U_F");
            assert_eq!(measured > 0.0, grows, "{name} at {factor} U_F");
            assert_eq!(r.measured_by, "matrix_pencil", "{name} at {factor} U_F");
            within(
                &format!("{name} at {factor} U_F: measured vs predicted growth rate"),
                rel(measured, r.predicted_growth_rate),
                PENCIL_RTOL,
            );
            let _ = std::fs::remove_file(&r.out);
        }
    }
}

/// Every unstable speed of the default wing, where the growing plunge mode is 3 % in frequency
/// from the decaying pitch mode: the measured growth is the prediction's (the pencil once took
/// the pitch mode at 30 m/s, -19.28 against +7.07 1/s). Measured: at most 7.7e-11 (40 m/s).
#[test]
fn growth_is_measured_at_every_unstable_speed_of_the_default_wing() {
    const PENCIL_RTOL: f64 = 1e-9;
    let m = model("wind_tunnel_wing");
    for u in [25.0, 27.5, 30.0, 32.5, 35.0, 37.5, 40.0] {
        let s = settings(&m, u, tmp(&format!("wtw_growth_{u}.mcap")));
        let r = job::run(&m, &s, None).unwrap();
        let measured = r.measured_growth_rate.expect("a measurement");
        println!(
            "U = {u}: predicted {:+.9}, measured {measured:+.9} ({}, {:.2e})",
            r.predicted_growth_rate,
            r.measured_by,
            rel(measured, r.predicted_growth_rate)
        );
        within(
            &format!("default wing at {u} m/s: measured vs predicted growth"),
            rel(measured, r.predicted_growth_rate),
            PENCIL_RTOL,
        );
        let _ = std::fs::remove_file(&r.out);
    }
}

/// The seed lecture's picture (Dimitriadis, lecture 001): the default wing decays at 15 m/s and
/// grows at 25 m/s.
#[test]
fn default_model_decays_at_15_and_grows_at_25() {
    let m = model("wind_tunnel_wing");
    for (u, grows) in [(15.0, false), (25.0, true)] {
        let mut s = settings(&m, u, tmp(&format!("wtw_{u}.mcap")));
        s.duration_s = 5.0;
        s.dt_s = 1e-3;
        let r = job::run(&m, &s, None).unwrap();
        assert_eq!(r.stable, !grows);
        assert_eq!(r.measured_growth_rate.unwrap() > 0.0, grows);
        let _ = std::fs::remove_file(&r.out);
    }
}

/// Exact discretization and Dopri5 (restarted at every sample and at every kink of the gust,
/// rtol = atol = 1e-10) give the same samples: for an impulse, a gust table with its rows on
/// samples and between them (held piecewise between rows), and 1-cos gusts that end on a
/// sample and inside a step (propagated exactly with the cosine's generator). Measured: 2.2e-10
/// to 3.6e-10 of the peak over 2000 steps (Dopri5's tolerance, 1e-10, accumulated). Before the
/// kinks were honoured, a table row between samples cost 1e-4 and a 1-cos end inside a step
/// 2.8e-8.
#[test]
fn exact_and_dopri5_agree() {
    const INTEGRATORS_RTOL: f64 = 3e-9;
    let m = model("wind_tunnel_wing");
    let fit = m.fit_rfa().unwrap();
    let gust_fit = m.fit_gust(m.rfa(), &fit.realization).unwrap();
    let ss = StateSpace::assemble(
        m.system(),
        &fit.realization,
        Some(&gust_fit.realization),
        20.0,
        Hysteretic::Omit,
    )
    .unwrap();
    for excitation in [
        Excitation::Impulse {
            input: 0,
            magnitude: 1.0,
        },
        Excitation::Gust(Gust::Table {
            t: vec![0.0, 0.05, 0.15, 0.3],
            w: vec![0.0, 0.2, -0.1, 0.0],
        }),
        // a table with kinks between samples
        Excitation::Gust(Gust::Table {
            t: vec![0.0, 0.0505, 0.1502, 0.3001],
            w: vec![0.0, 0.2, -0.1, 0.0],
        }),
        // a 1-cos gust that ends inside a step (2H/U = 0.12345 s) and one that ends on a step
        Excitation::Gust(Gust::OneMinusCosine {
            gradient_m: 1.2345,
            velocity_m_s: 0.2,
            speed: 20.0,
        }),
        Excitation::Gust(Gust::OneMinusCosine {
            gradient_m: 1.5,
            velocity_m_s: 0.2,
            speed: 20.0,
        }),
    ] {
        let mut runs = Vec::new();
        for integrator in [Integrator::Exact, Integrator::Dopri5] {
            let settings = SimSettings {
                duration_s: 2.0,
                dt_s: 1e-3,
                integrator,
                max_amplitude: 1e9,
                min_record_s: 0.0,
                amplitude_weights: vec![0.0; 6],
            };
            let mut rec = MemoryRecorder::default();
            simulate(&ss, &excitation, &settings, &mut rec, None).unwrap();
            runs.push(rec);
        }
        let peak = runs[0]
            .states
            .iter()
            .flatten()
            .map(|v| v.abs())
            .fold(0.0, f64::max);
        let diff = runs[0]
            .states
            .iter()
            .zip(&runs[1].states)
            .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
            .fold(0.0, f64::max);
        println!(
            "{excitation:?}: max |exact - dopri5| / peak = {:.2e}",
            diff / peak
        );
        assert_eq!(runs[0].t.len(), 2001);
        within(
            &format!(
                "exact vs dopri5 ({}), of the peak",
                match excitation {
                    Excitation::Impulse { .. } => "impulse",
                    Excitation::Gust(Gust::OneMinusCosine { .. }) => "1-cos gust",
                    Excitation::Gust(_) => "gust table",
                    Excitation::Command { .. } => "command",
                }
            ),
            diff / peak,
            INTEGRATORS_RTOL,
        );
    }
}

/// A stiffened copy of the default wing barely moves, so its lift is the gust's alone.
fn rigid(name: &str) -> Model {
    common::model_edited(name, |v| {
        for k in ["k_h", "k_theta"] {
            let x = v["section"][k].as_f64().unwrap();
            v["section"][k] = serde_json::json!(x * 1e8);
        }
    })
}

/// A slowly varying gust (1-cosine over 2000 semichords) is quasi-steady: the peak lift is
/// that of an angle of attack w₀/U, 2πρUb·w₀, and the whole lift history follows the gust
/// `(w₀/2)(1 − cos(πUt/H))`, written out in the test. The unsteady lag is O(k) with
/// k = πb/H ≈ 0.003. Measured: peak 7.6e-5, history 5.9e-3 of the peak (the lag of the
/// circulation behind the gust as it rises).
#[test]
fn slow_gust_gives_quasi_steady_lift() {
    const PEAK_RTOL: f64 = 8e-4;
    const HISTORY_RTOL: f64 = 0.01;
    let m = rigid("wind_tunnel_wing");
    let (u, w0, b) = (20.0, 0.2, m.semichord());
    let h = 1000.0 * b;
    let fit = m.fit_rfa().unwrap();
    let gust_fit = m.fit_gust(m.rfa(), &fit.realization).unwrap();
    let ss = StateSpace::assemble(
        m.system(),
        &fit.realization,
        Some(&gust_fit.realization),
        u,
        Hysteretic::Omit,
    )
    .unwrap();
    let settings = SimSettings {
        duration_s: 2.0 * h / u,
        dt_s: 1e-3,
        integrator: Integrator::Exact,
        max_amplitude: 1e9,
        min_record_s: 0.0,
        amplitude_weights: vec![0.0; 6],
    };
    let mut rec = MemoryRecorder::default();
    simulate(
        &ss,
        &Excitation::Gust(Gust::OneMinusCosine {
            gradient_m: h,
            velocity_m_s: w0,
            speed: u,
        }),
        &settings,
        &mut rec,
        None,
    )
    .unwrap();
    // The gust written out here, independently of `Gust::velocity`.
    let w = |t: f64| {
        if u * t <= 2.0 * h {
            0.5 * w0 * (1.0 - (PI * u * t / h).cos())
        } else {
            0.0
        }
    };
    let lift_per_w = 2.0 * PI * m.system().density() * u * b;
    let peak = rec
        .outputs
        .iter()
        .map(|y| y[4])
        .fold(f64::NEG_INFINITY, f64::max);
    within(
        "slow 1-cos gust: peak lift vs quasi-steady 2πρUb·w0",
        rel(peak, lift_per_w * w0),
        PEAK_RTOL,
    );
    let history = rec
        .t
        .iter()
        .zip(&rec.outputs)
        .map(|(&t, y)| (y[4] - lift_per_w * w(t)).abs())
        .fold(0.0, f64::max);
    within(
        "slow 1-cos gust: lift history vs quasi-steady, of the peak",
        history / (lift_per_w * w0),
        HISTORY_RTOL,
    );
}

/// A sharp-edged gust (the front reaches the leading edge at t = 0) gives Küssner's function:
/// L(s)/(2πρUbw) = ψ(s), s = Ut/b, with R. T. Jones' approximation
/// ψ(s) ≈ 1 − 0.5e^{−0.13s} − 0.5e^{−s} (Jones 1940; Bisplinghoff, Ashley & Halfman 1955, §5-7). Compared for
/// s ≥ 2, where the step has been smoothed over a chord-crossing by the fit. Measured: 0.026 of
/// the final lift. The bound is the accuracy of Jones' two-term form itself (a few per cent of
/// the exact Küssner function) with the 4-lag fit of Sears' function: a difference of
/// approximations, not round-off.
#[test]
fn sharp_edged_gust_follows_kussner() {
    const KUSSNER_TOL: f64 = 0.03;
    let m = rigid("wind_tunnel_wing");
    let (u, w0, b) = (20.0, 0.1, m.semichord());
    let fit = m.fit_rfa().unwrap();
    let gust_fit = m.fit_gust(m.rfa(), &fit.realization).unwrap();
    println!(
        "gust column fit: max rel error {:.4}",
        gust_fit.report.max_rel_error
    );
    let ss = StateSpace::assemble(
        m.system(),
        &fit.realization,
        Some(&gust_fit.realization),
        u,
        Hysteretic::Omit,
    )
    .unwrap();
    let dt = 1e-4;
    let table = Gust::Table {
        t: vec![0.0, dt, 10.0],
        w: vec![0.0, w0, w0],
    };
    let settings = SimSettings {
        duration_s: 30.0 * b / u,
        dt_s: dt,
        integrator: Integrator::Exact,
        max_amplitude: 1e9,
        min_record_s: 0.0,
        amplitude_weights: vec![0.0; 6],
    };
    let mut rec = MemoryRecorder::default();
    simulate(&ss, &Excitation::Gust(table), &settings, &mut rec, None).unwrap();
    let l_inf = 2.0 * PI * m.system().density() * u * b * w0;
    let mut worst: f64 = 0.0;
    for (t, y) in rec.t.iter().zip(&rec.outputs) {
        let s = u * t / b;
        if s >= 2.0 {
            let psi = 1.0 - 0.5 * (-0.13 * s).exp() - 0.5 * (-s).exp();
            worst = worst.max((y[4] / l_inf - psi).abs());
        }
    }
    println!("sharp-edged gust: max |L/L_inf - psi| for s >= 2: {worst:.4}");
    within(
        "sharp-edged gust vs Küssner (Jones), of the final lift",
        worst,
        KUSSNER_TOL,
    );
}

/// The log read back with the mcap crate: summary and statistics present, message counts per
/// topic, non-decreasing times, no chunk before the first message, every payload a JSON object
/// with the schema's fields, metadata and the RFA attachment.
#[test]
fn mcap_log_reads_back() {
    let m = model("wind_tunnel_wing");
    let out = tmp("readback.mcap");
    let s = JobSettings {
        speed: 20.0,
        input: InputKind::Gust(Gust::OneMinusCosine {
            gradient_m: 1.0,
            velocity_m_s: 0.2,
            speed: 20.0,
        }),
        impulse: 1.0,
        duration_s: 1.0,
        dt_s: 1e-3,
        log_every: None,
        integrator: Integrator::Exact,
        max_amplitude: job::DEFAULT_MAX_AMPLITUDE,
        out: out.clone(),
    };
    let r = job::run(&m, &s, None).unwrap();
    let bytes = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, r.messages);
    let samples = 1001u64;
    let mut counts = std::collections::BTreeMap::new();
    let mut last = 0u64;
    let first_time = mcap::MessageStream::new(&bytes)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .log_time;
    for ci in &summary.chunk_indexes {
        assert!(ci.message_start_time >= first_time);
    }
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        assert!(msg.log_time >= last);
        last = msg.log_time;
        let schema = msg.channel.schema.as_ref().unwrap();
        *counts.entry(msg.channel.topic.clone()).or_insert(0u64) += 1;
        if msg.channel.message_encoding == "protobuf" {
            // Foxglove's own messages (tests/foxglove_schemas.rs decodes them).
            assert!(schema.name.starts_with("foxglove."), "{}", schema.name);
            continue;
        }
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(msg.channel.message_encoding, "json");
        let schema: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&msg.data).unwrap();
        assert!(v.is_object());
        assert_eq!(schema["type"], "object");
        for (k, spec) in schema["properties"].as_object().unwrap() {
            let field = &v[k];
            match spec["type"].as_str().unwrap() {
                "number" => assert!(
                    field.is_f64() || field.is_i64() || field.is_u64(),
                    "{}: {k}",
                    msg.channel.topic
                ),
                "integer" => assert!(field.is_u64(), "{k}"),
                "string" => assert!(field.is_string(), "{k}"),
                "array" => assert!(field.is_array(), "{k}"),
                "object" => assert!(field.is_object(), "{k}"),
                "boolean" => assert!(field.is_boolean(), "{k}"),
                other => panic!("unexpected type {other}"),
            }
        }
    }
    for topic in [
        "/section/state",
        "/section/loads",
        "/section/aero_states",
        "/tf",
        "/gust",
    ] {
        assert_eq!(counts[topic], samples, "{topic}");
    }
    assert_eq!(counts["/scene"], 1);
    let names: Vec<String> = summary
        .metadata_indexes
        .iter()
        .map(|i| i.name.clone())
        .collect();
    for n in ["program", "model", "settings", "eigenvalues"] {
        assert!(names.contains(&n.to_string()), "{names:?}");
    }
    assert_eq!(summary.attachment_indexes.len(), 1);
    assert_eq!(summary.attachment_indexes[0].name, "rfa.json");
    let _ = std::fs::remove_file(&out);
}

/// Above flutter the run stops at the amplitude bound: an outcome with a finished log, no
/// non-finite number written.
#[test]
fn divergent_run_stops_cleanly() {
    let m = model("wind_tunnel_wing");
    let out = tmp("diverge.mcap");
    let s = JobSettings {
        speed: 30.0,
        input: InputKind::impulse_plunge(),
        impulse: 1.0,
        duration_s: 1000.0,
        dt_s: 1e-3,
        log_every: None,
        integrator: Integrator::Exact,
        max_amplitude: job::DEFAULT_MAX_AMPLITUDE,
        out: out.clone(),
    };
    let r = job::run(&m, &s, None).unwrap();
    assert_eq!(r.stop_reason, "diverged");
    assert!(r.stop_time_s.unwrap() < 1000.0);
    let bytes = std::fs::read(&out).unwrap();
    let stats = mcap::Summary::read(&bytes).unwrap().unwrap().stats.unwrap();
    assert_eq!(stats.message_count, r.messages);
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        if msg.channel.message_encoding == "protobuf" {
            use foxglove::Decode;
            if msg.channel.topic == "/tf" {
                let f = foxglove::schemas::FrameTransform::decode(msg.data.as_ref()).unwrap();
                let (t, r) = (f.translation.unwrap(), f.rotation.unwrap());
                assert!([t.x, t.y, t.z, r.x, r.y, r.z, r.w]
                    .iter()
                    .all(|v| v.is_finite()));
            }
            continue;
        }
        let text = String::from_utf8(msg.data.to_vec()).unwrap();
        assert!(!text.contains("null") && !text.contains("NaN") && !text.contains("inf"));
    }
    let _ = std::fs::remove_file(&out);
}

#[test]
fn gust_files_parse_and_reject_bad_rows() {
    let g = Gust::from_csv("t,w\n0,0\n0.5,1.0\n# note\n1.0,0\n", "g.csv").unwrap();
    assert!((g.velocity(0.25) - 0.5).abs() < 1e-15);
    assert!(g.velocity(2.0).abs() < 1e-15);
    for (text, needle) in [
        ("0,0\n1,x\n", "line 2"),
        ("0,0\n1,2,3\n", "two comma-separated"),
        ("0,0\n0,2\n", "greater than the previous"),
        ("-1,0\n1,2\n", "time >= 0"),
        ("0,0\n1,inf\n", "finite gust velocity"),
        ("0,0\n", "at least two"),
        ("", "at least two"),
    ] {
        let e = Gust::from_csv(text, "g.csv").unwrap_err().to_string();
        assert!(e.contains(needle) && e.contains("g.csv"), "{text:?}: {e}");
    }
}

#[test]
fn bad_simulation_settings_are_errors() {
    let m = model("wind_tunnel_wing");
    let base = JobSettings {
        speed: 20.0,
        input: InputKind::impulse_plunge(),
        impulse: 1.0,
        duration_s: 1.0,
        dt_s: 1e-3,
        log_every: None,
        integrator: Integrator::Exact,
        max_amplitude: 100.0,
        out: tmp("never.mcap"),
    };
    for (s, needle) in [
        (
            JobSettings {
                speed: 0.0,
                ..base.clone()
            },
            "speed",
        ),
        (
            JobSettings {
                speed: f64::NAN,
                ..base.clone()
            },
            "speed",
        ),
        (
            JobSettings {
                duration_s: 0.0,
                ..base.clone()
            },
            "duration",
        ),
        (
            JobSettings {
                dt_s: -1e-3,
                ..base.clone()
            },
            "dt",
        ),
        (
            JobSettings {
                dt_s: 1e-12,
                duration_s: 1.0,
                ..base.clone()
            },
            "at most",
        ),
        (
            JobSettings {
                dt_s: 2.0,
                ..base.clone()
            },
            "no longer than the duration",
        ),
        (
            JobSettings {
                impulse: 0.0,
                ..base.clone()
            },
            "impulse",
        ),
        (
            JobSettings {
                max_amplitude: 0.0,
                ..base.clone()
            },
            "max_amplitude",
        ),
        (
            JobSettings {
                out: PathBuf::from("/no/such/dir/x.mcap"),
                ..base.clone()
            },
            "cannot create",
        ),
    ] {
        let e = job::run(&m, &s, None).unwrap_err();
        let mut msg = e.to_string();
        let mut src = std::error::Error::source(&e);
        while let Some(c) = src {
            msg.push_str(": ");
            msg.push_str(&c.to_string());
            src = c.source();
        }
        assert!(msg.contains(needle), "{needle}: {msg}");
    }
    assert!(!tmp("never.mcap").exists());
}

/// Between divergence (216.5 ft/s) and flutter (258 ft/s) HA145A at CG 37 % grows through a
/// static root: the prediction must be that real root (the tracked oscillatory modes are
/// stable there), measured as the fastest-growing real pole of the matrix pencil. Measured:
/// 1.4e-14 (a line through ln|y| was 2.5e-3 off: the slower roots still in the response bend
/// it).
#[test]
fn static_divergence_is_the_critical_root_between_divergence_and_flutter() {
    const GROWTH_RTOL: f64 = 1e-12;
    let m = model("ha145a_cg37");
    let mut s = settings(&m, 240.0, tmp("cg37_240.mcap"));
    s.duration_s = 5.0;
    s.dt_s = 1e-3;
    let r = job::run(&m, &s, None).unwrap();
    println!(
        "HA145A CG 37 % at 240 ft/s: {:?}, predicted {:+.6}, measured {:?}",
        r.critical_mode.name, r.predicted_growth_rate, r.measured_growth_rate
    );
    assert!(!r.stable);
    assert!(r.critical_mode.name.contains("divergence"));
    assert!(r.critical_mode.im.abs() < 1e-9);
    within(
        "HA145A CG 37 % static root: measured vs predicted growth",
        rel(r.measured_growth_rate.unwrap(), r.predicted_growth_rate),
        GROWTH_RTOL,
    );
    let _ = std::fs::remove_file(&r.out);
}

/// Default timing: 5 s at 1 kHz for the wind-tunnel wing (4.8 and 8.7 Hz modes), and for the
/// nondimensional Hodges–Pierce section (periods near 10) at least 20 periods of the slowest
/// mode with 50 to 1000 samples per period of the fastest.
#[test]
fn default_timing_fits_the_model() {
    let m = model("wind_tunnel_wing");
    let fit = m.fit_rfa().unwrap();
    let (d, dt) = job::default_timing(&job::modes_at(m.system(), &fit.realization, 15.0).unwrap());
    assert_eq!((d, dt), (job::DEFAULT_DURATION_S, job::DEFAULT_DT_S));
    let hp = model("hodges_pierce");
    let fit = hp.fit_rfa().unwrap();
    let modes = job::modes_at(hp.system(), &fit.realization, 1.5).unwrap();
    let (d, dt) = job::default_timing(&modes);
    let slow = modes
        .iter()
        .map(|x| x.frequency)
        .fold(f64::INFINITY, f64::min);
    let fast = modes.iter().map(|x| x.frequency).fold(0.0, f64::max);
    assert!(d >= 20.0 * 2.0 * PI / slow * (1.0 - 1e-12));
    let per_period = 2.0 * PI / fast / dt;
    assert!(
        (50.0 * (1.0 - 1e-12)..=1000.0 * (1.0 + 1e-12)).contains(&per_period),
        "{per_period}"
    );
}
