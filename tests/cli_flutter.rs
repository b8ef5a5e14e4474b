//! End-to-end tests of the `flutter` binary.

mod common;

use std::process::Command;

use common::{rel, repo_path};

fn flutter(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_flutter"))
        .current_dir(repo_path(""))
        .args(args)
        .output()
        .expect("flutter binary runs")
}

fn json_of(args: &[&str]) -> serde_json::Value {
    let out = flutter(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON object")
}

#[test]
fn json_contract_of_both_methods() {
    let det = json_of(&[
        "--model",
        "models/hodges_pierce.json",
        "--method",
        "determinant",
        "--json",
    ]);
    let pk = json_of(&[
        "--model",
        "models/hodges_pierce.json",
        "--method",
        "pk",
        "--json",
    ]);
    assert_eq!(det["model"], "hodges_pierce");
    assert_eq!(det["method"], "determinant");
    assert_eq!(pk["method"], "pk");
    for v in [&det, &pk] {
        let f = &v["flutter"][0];
        for key in ["speed", "frequency", "reduced_frequency"] {
            assert!(f[key].is_f64(), "{key} in {f}");
        }
        assert!(v["divergence"][0]["speed"].is_f64());
    }
    let (ud, up) = (
        det["flutter"][0]["speed"].as_f64().unwrap(),
        pk["flutter"][0]["speed"].as_f64().unwrap(),
    );
    assert!(rel(ud, up) < 1e-6);
    // p-k also reports the sweep: every speed, every mode.
    let sweep = pk["sweep"].as_array().unwrap();
    assert_eq!(sweep.len(), 60);
    assert_eq!(sweep[0]["modes"].as_array().unwrap().len(), 2);
}

#[test]
fn default_model_runs_and_prints_a_table() {
    let out = flutter(&[]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("wind_tunnel_wing"));
    assert!(text.contains("becomes unstable"));
}

#[test]
fn speeds_option_sets_the_sweep() {
    let v = json_of(&[
        "--model",
        "models/hodges_pierce.json",
        "--speeds",
        "1:2:0.5",
        "--json",
    ]);
    assert_eq!(v["sweep"].as_array().unwrap().len(), 3);
    assert!(
        v["flutter"].as_array().unwrap().is_empty(),
        "no flutter below U = 2"
    );
}

#[test]
fn bad_inputs_exit_non_zero_with_a_message() {
    for (args, needle) in [
        (
            vec!["--model", "tests/data/negative_mass.json"],
            "section.mass",
        ),
        (
            vec!["--model", "no/such/model.json"],
            "cannot read the model file",
        ),
        (vec!["--speeds", "0:10:1"], "start = 0"),
        (vec!["--speeds", "5:1:1"], "stop = 1"),
        (vec!["--speeds", "1:10"], "START:STOP:STEP"),
        (vec!["--method", "determinant", "--k-range", "0:1"], "k_min"),
        (vec!["--method", "magic"], "invalid value 'magic'"),
    ] {
        let out = flutter(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} must fail");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
