//! End-to-end tests of the `frf` binary.

mod common;

use std::process::Command;

use common::repo_path;

fn frf(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_frf"))
        .current_dir(repo_path(""))
        .args(args)
        .output()
        .expect("frf runs")
}

#[test]
fn outputs_and_the_mcap_overlay_simulate_topics() {
    let d = std::env::temp_dir().join(format!("fluttersim-cli-frf-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let (mcap, csv, svg) = (d.join("fft.mcap"), d.join("frf.csv"), d.join("frf.svg"));
    let o = frf(&[
        "--speed",
        "15",
        "--duration",
        "2",
        "--out",
        mcap.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
        "--plot",
        svg.to_str().unwrap(),
        "--points",
        "500",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["critical_growth_rate"].as_f64().unwrap() < 0.0);
    assert!(!v["peaks"]["h/plunge_force"].as_array().unwrap().is_empty());
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 501);
    assert!(text.starts_with(
        "omega,h/plunge_force_exact_mag,h/plunge_force_exact_phase_deg,h/plunge_force_rfa_mag"
    ));
    assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
    let bytes = std::fs::read(&mcap).unwrap();
    let mut topics = std::collections::BTreeSet::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        topics.insert(m.unwrap().channel.topic.clone());
    }
    for t in ["/section/state", "/section/loads", "/tf", "/scene"] {
        assert!(topics.contains(t), "{t}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn unstable_speed_and_bad_options_fail() {
    for (args, needle) in [
        (vec!["--speed", "25"], "stable speed"),
        (vec!["--speed", "0"], "--speed 0"),
        (vec!["--speed", "15", "--points", "1"], "--points 1"),
        (vec!["--speed", "15", "--omega-max", "-3"], "--omega-max -3"),
        (vec!["--speed", "15", "--dt", "0"], "dt"),
    ] {
        let o = frf(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}
