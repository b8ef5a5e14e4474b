//! End-to-end tests of the `fit` binary.

mod common;

use std::process::Command;

use common::repo_path;

/// `fit` with `args` (which include `--json`), asserted to succeed: its JSON.
fn fit_json(args: &[&str]) -> serde_json::Value {
    let out = fit(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn fit(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_fit"))
        .current_dir(repo_path(""))
        .args(args)
        .output()
        .expect("fit binary runs")
}

#[test]
fn json_contract() {
    let v = fit_json(&[
        "--model",
        "models/hodges_pierce_jones.json",
        "--gammas",
        "0.0455,0.3",
        "--json",
    ]);
    assert_eq!(v["gammas"], serde_json::json!([0.0455, 0.3]));
    assert_eq!(v["status"], "Solved");
    assert!(v["max_rel_error"].as_f64().unwrap() < 1e-12);
    assert!(v["rms_error"].as_f64().unwrap() < 1e-12);
    let a = v["A"].as_array().unwrap();
    assert_eq!(a.len(), 5, "A0, A1, A2 and two lag matrices");
    assert_eq!(a[0].as_array().unwrap().len(), 2);
    assert_eq!(a[0][0].as_array().unwrap().len(), 2);
}

#[test]
fn lags_k_max_and_optimization_options() {
    let out = fit(&[
        "--model",
        "models/hodges_pierce.json",
        "--lags",
        "3",
        "--k-max",
        "0.8",
        "--optimize-lags",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["gammas"].as_array().unwrap().len(), 3);
    assert_eq!(v["k_max"], 0.8);
    // What the optimizer found, not the better of start and end: it must have improved on the
    // seed's lags (measured: objective 3.5e-3 -> 2.6e-4).
    let o = &v["lag_optimization"];
    assert_eq!(o["improved"], true);
    assert!(o["objective_after"].as_f64().unwrap() < 0.5 * o["objective_before"].as_f64().unwrap());
}

#[test]
fn human_report_names_the_pieces() {
    let out = fit(&[]);
    assert!(out.status.success());
    let t = String::from_utf8(out.stdout).unwrap();
    for s in [
        "lags",
        "status     Solved",
        "max relative",
        "A2 (apparent mass)",
        "condition",
    ] {
        assert!(t.contains(s), "{s} in {t}");
    }
}

#[test]
fn bad_options_fail_with_a_message() {
    for (args, needle) in [
        (vec!["--gammas", "0.1,0.1"], "gammas[1]"),
        (vec!["--gammas", "0.1,-2"], "gammas[1]"),
        (vec!["--k-max", "0"], "--k-max"),
        (vec!["--k-samples", "1"], "--k-samples"),
        (vec!["--lags", "30", "--k-samples", "5"], "too few samples"),
        (
            vec!["--lags", "2", "--gammas", "0.1"],
            "cannot be used with",
        ),
        (
            vec!["--bound", "1e-6", "--exact-at", "0.5"],
            "did not solve",
        ),
    ] {
        let out = fit(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

/// `fit --out` writes the model with the fitted (here optimized) lags: fitting that file again,
/// with no options, gives the same lags and the same fit, bit for bit, and the other binaries
/// read it.
#[test]
fn out_writes_a_model_that_reproduces_the_fit() {
    let dir = std::env::temp_dir().join(format!("fluttersim-fit-out-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("fitted.json");
    let first = fit(&[
        "--model",
        "models/hodges_pierce.json",
        "--lags",
        "6",
        "--optimize-lags",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let again = fit(&["--model", out.to_str().unwrap(), "--json"]);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    let (a, b): (serde_json::Value, serde_json::Value) = (
        serde_json::from_slice(&first.stdout).unwrap(),
        serde_json::from_slice(&again.stdout).unwrap(),
    );
    assert_eq!(a["gammas"], b["gammas"]);
    assert_eq!(a["gammas"].as_array().unwrap().len(), 6);
    assert_eq!(a["max_rel_error"], b["max_rel_error"]);
    assert_eq!(a["A"], b["A"]);
    assert!(
        b["lag_choice"].as_str().unwrap().starts_with("given"),
        "{}",
        b["lag_choice"]
    );
    let m = fluttersim::Model::from_path(&out).unwrap();
    assert_eq!(m.name(), "hodges_pierce");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A negative number is a value with a message about its range, not an unknown argument.
#[test]
fn negative_numbers_are_values() {
    let out = fit(&["--k-max", "-1"]);
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("k_max") && e.contains("> 0"), "{e}");
    assert!(!e.contains("unexpected argument"), "{e}");
}

/// The conditioning warning fires on the right side of its threshold (1e5): lags far above
/// k_max = 1 make the design matrix ill-conditioned; with the default wing's Q(k), lags
/// 0.2, 8, 16 give a condition number of 8.5e4 (no warning) and 0.2, 10, 20 give 1.6e5 (the
/// warning, naming the number).
#[test]
fn the_conditioning_warning_sits_at_its_threshold() {
    let run = |gammas: &str| -> serde_json::Value {
        let o = fit(&["--gammas", gammas, "--json"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let conditioned = |v: &serde_json::Value| {
        v["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains("ill-conditioned"))
    };
    let below = run("0.2,8,16");
    let c = below["condition_number"].as_f64().unwrap();
    assert!((5e4..1e5).contains(&c), "{c}");
    assert!(!conditioned(&below));
    let above = run("0.2,10,20");
    let c = above["condition_number"].as_f64().unwrap();
    assert!((1e5..3e5).contains(&c), "{c}");
    assert!(conditioned(&above), "{above}");
}

/// `fit --method minimum_state --json` gives D (rows × n_l) and E (n_l × cols), the start that
/// won and the objective after every iteration (never rising: each alternating half-step and
/// each accepted Levenberg–Marquardt step lowers it); `null` for Roger's form. The text report
/// names the start instead of a condition number.
#[test]
fn minimum_state_json_gives_d_e_and_the_history() {
    let v = fit_json(&[
        "--model",
        "models/goland.json",
        "--method",
        "minimum_state",
        "--lags",
        "8",
        "--json",
    ]);
    assert_eq!(v["method"], "minimum_state");
    assert_eq!(v["aero_states"], 8);
    let m = &v["minimum_state"];
    let rows = v["elements"].as_array().unwrap().len() / 8;
    assert_eq!(m["D"].as_array().unwrap().len(), rows);
    assert_eq!(m["D"][0].as_array().unwrap().len(), 8);
    assert_eq!(m["E"].as_array().unwrap().len(), 8);
    assert_eq!(m["E"][0].as_array().unwrap().len(), 8);
    assert!(
        ["karpel", "svd"].contains(&m["start"].as_str().unwrap()),
        "{m}"
    );
    let h: Vec<f64> = m["history"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(h.len() > 2, "{h:?}");
    assert!(
        h.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-12)),
        "the objective rose: {h:?}"
    );
    let roger = fit_json(&["--model", "models/goland.json", "--json"]);
    assert!(roger["minimum_state"].is_null());
    let text = String::from_utf8_lossy(
        &fit(&[
            "--model",
            "models/goland.json",
            "--method",
            "minimum_state",
            "--lags",
            "8",
        ])
        .stdout,
    )
    .to_string();
    assert!(
        text.contains("start") && !text.contains("condition"),
        "{text}"
    );
}
