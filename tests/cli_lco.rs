//! End-to-end tests of the `lco` binary and of `simulate` on a nonlinear model.

mod common;

use std::process::Command;

use common::repo_path;

fn bin(name: &str, args: &[&str]) -> std::process::Output {
    let exe = match name {
        "lco" => env!("CARGO_BIN_EXE_lco"),
        _ => env!("CARGO_BIN_EXE_simulate"),
    };
    Command::new(exe)
        .current_dir(repo_path(""))
        .args(args)
        .output()
        .expect("binary runs")
}

fn ok_json(name: &str, args: &[&str]) -> serde_json::Value {
    let out = bin(name, args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The cubic section below and above its linear flutter speed (6.285): decayed at 6, a
/// limit cycle at 7 in both sweeps and by harmonic balance; the JSON contract, CSV, SVG, MCAP.
#[test]
fn lco_sweeps_the_cubic_section() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("lco.csv");
    let svg = dir.path().join("lco.svg");
    let mcap = dir.path().join("lco.mcap");
    let v = ok_json(
        "lco",
        &[
            "--model",
            "models/lee_price_wong_cubic.json",
            "--speeds",
            "6:7:1",
            "--duration",
            "1500",
            "--dt",
            "0.05",
            "--json",
            "--csv",
            csv.to_str().unwrap(),
            "--plot",
            svg.to_str().unwrap(),
            "--mcap",
            mcap.to_str().unwrap(),
        ],
    );
    let points = v["points"].as_array().unwrap();
    let ti: Vec<_> = points
        .iter()
        .filter(|p| p["method"] == "time_integration")
        .collect();
    assert_eq!(ti.len(), 4, "{points:?}");
    for p in &ti {
        for key in [
            "speed",
            "amplitude",
            "frequency",
            "method",
            "direction",
            "stable",
        ] {
            assert!(p.get(key).is_some(), "{key} missing in {p}");
        }
        let lco = p["speed"].as_f64().unwrap() > 6.5;
        assert_eq!(p["status"], if lco { "settled" } else { "decayed" }, "{p}");
        let theta = p["amplitude"]["theta"].as_f64().unwrap();
        assert!(
            if lco {
                theta > 0.2 && theta < 0.4
            } else {
                theta == 0.0
            },
            "{p}"
        );
    }
    let hb: Vec<_> = points
        .iter()
        .filter(|p| p["method"] == "harmonic_balance")
        .collect();
    assert_eq!(hb.len(), 1, "one branch, at U* = 7: {hb:?}");
    assert_eq!(hb[0]["stable"], true);
    assert_eq!(v["onset"], 7.0);
    let uf = v["linear_flutter_speed"].as_f64().unwrap();
    assert!((uf - 6.2847).abs() < 1e-3, "{uf}");
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("speed,method,direction"), "{text}");
    assert_eq!(text.lines().count(), 1 + points.len());
    let s = std::fs::read_to_string(&svg).unwrap();
    assert!(s.contains("<svg") && s.contains("linear flutter"), "{s}");
    assert!(std::fs::metadata(&mcap).unwrap().len() > 0);
}

#[test]
fn lco_refuses_a_linear_model_and_bad_speeds() {
    let out = bin("lco", &["--model", "models/wind_tunnel_wing.json"]);
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("no `nonlinear` block"), "{e}");
    let out = bin(
        "lco",
        &[
            "--model",
            "models/lee_price_wong_cubic.json",
            "--speeds",
            "7:6:1",
        ],
    );
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("stop"), "{e}");
}

/// `simulate` on the freeplay model measures the limit cycle instead of a growth rate: the
/// flap's LCO at 18 m/s of 1.794 gaps (tests/freeplay.rs), settled.
#[test]
fn simulate_measures_the_freeplay_lco() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fp.mcap");
    let v = ok_json(
        "simulate",
        &[
            "--model",
            "models/conner_flap_freeplay.json",
            "--speed",
            "18",
            "--duration",
            "12",
            "--dt",
            "0.001",
            "--initial",
            "beta=0.0555",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(v["integrator"], "exact");
    assert_eq!(v["lco"]["status"], "settled", "{v}");
    let beta = v["lco"]["amplitudes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["name"] == "beta")
        .unwrap();
    let peak = beta["peak"].as_f64().unwrap() / 0.037;
    assert!((peak - 1.794).abs() < 1e-3, "{peak}");
    assert!(v["linear_growth_rate"].as_f64().unwrap() < 0.0);
    assert!(std::fs::metadata(&out).unwrap().len() > 0);
    // Bad --initial names are refused with the names there are.
    let o = bin(
        "simulate",
        &[
            "--model",
            "models/conner_flap_freeplay.json",
            "--speed",
            "18",
            "--initial",
            "gamma=0.1",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("gamma") && e.contains("beta"), "{e}");
}
