//! Bounded fuzzing (proptest) of the model loader, the gust-file parser and the pipeline
//! behind them: whatever the input, a `Result`, never a panic or a hang. Regressions are kept
//! in tests/proptest-regressions/.

mod common;

use fluttersim::sim::Gust;
use fluttersim::stability::divergence::divergence_speeds;
use fluttersim::stability::sweep::statespace_sweep;
use fluttersim::statespace::StateSpace;
use fluttersim::Model;
use proptest::prelude::*;
use serde_json::Value;

/// The fuzzing runs from a fixed seed, so that CI is deterministic (a submission never fails
/// by chance); failures found are kept in `tests/proptest-regressions/` and replayed first.
/// A larger random run, outside CI: `FUZZ_SEED=random FUZZ_SCALE=20 cargo test --release --test
/// fuzz` (FUZZ_SEED=N for another fixed seed).
fn config(cases: u32, file: &'static str) -> ProptestConfig {
    let scale: u32 = std::env::var("FUZZ_SCALE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let rng_seed = match std::env::var("FUZZ_SEED").as_deref() {
        Ok("random") => proptest::test_runner::RngSeed::Random,
        Ok(n) => proptest::test_runner::RngSeed::Fixed(n.parse().unwrap_or(FUZZ_SEED)),
        Err(_) => proptest::test_runner::RngSeed::Fixed(FUZZ_SEED),
    };
    ProptestConfig {
        cases: cases * scale.max(1),
        rng_seed,
        failure_persistence: Some(Box::new(
            proptest::test_runner::FileFailurePersistence::Direct(file),
        )),
        ..ProptestConfig::default()
    }
}

/// The fixed seed of CI's fuzzing.
const FUZZ_SEED: u64 = 0x5eed_f1a7;

/// Numbers that break naive code: zero, signs, extremes, subnormals, near-boundary values.
fn nasty_number() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(-0.0),
        Just(1e-300),
        Just(-1e-300),
        Just(1e300),
        Just(-1e300),
        Just(f64::MIN_POSITIVE),
        Just(1.0),
        Just(-1.0),
        Just(0.5),
        -1e3f64..1e3,
        -2.0f64..2.0,
    ]
}

fn nasty_value() -> impl Strategy<Value = Value> {
    prop_oneof![
        nasty_number().prop_map(|x| serde_json::json!(x)),
        Just(Value::Null),
        Just(Value::Bool(true)),
        "[a-z]{0,8}".prop_map(Value::String),
        Just(serde_json::json!([])),
        Just(serde_json::json!({})),
        Just(serde_json::json!([0.1, 0.1])),
        Just(serde_json::json!(4)),
        Just(serde_json::json!(1_000_000_000u64)),
    ]
}

/// Every leaf path of a JSON object, as key lists.
fn paths(v: &Value, at: Vec<String>, out: &mut Vec<Vec<String>>) {
    if let Value::Object(o) = v {
        for (k, x) in o {
            let mut p = at.clone();
            p.push(k.clone());
            out.push(p.clone());
            paths(x, p, out);
        }
    }
}

fn set(v: &mut Value, path: &[String], new: Option<Value>) {
    let (last, head) = path.split_last().expect("non-empty");
    let mut cur = v;
    for k in head {
        cur = &mut cur[k.as_str()];
    }
    if let Value::Object(o) = cur {
        match new {
            Some(x) => {
                o.insert(last.clone(), x);
            }
            None => {
                o.remove(last);
            }
        }
    }
}

/// Loads, and when the model is valid, fits, assembles and sweeps a few speeds. Returns whether
/// the model loaded.
fn exercise(text: &str) -> bool {
    let Ok(m) = Model::from_json_str(text, "fuzz.json") else {
        return false;
    };
    let _ = divergence_speeds(m.system());
    let Ok(fit) = m.fit_rfa() else { return true };
    let s = m.sweep();
    let speeds: Vec<f64> = (1..=4)
        .map(|i| s.start() + (s.stop() - s.start()) * i as f64 / 4.0)
        .collect();
    let _ = statespace_sweep(m.system(), &fit.realization, &speeds, &mut |_, _| {});
    let _ = StateSpace::assemble(
        m.system(),
        &fit.realization,
        None,
        speeds[0],
        fluttersim::statespace::Hysteretic::AtFrequency(1.0),
    );
    let _ = m.fit_gust(m.rfa(), &fit.realization);
    true
}

fn shipped() -> Vec<Value> {
    common::SHIPPED_MODELS
        .iter()
        .map(|n| {
            serde_json::from_str(
                &std::fs::read_to_string(common::repo_path(&format!("models/{n}.json"))).unwrap(),
            )
            .unwrap()
        })
        .collect()
}

proptest! {
    #![proptest_config(config(256, "tests/proptest-regressions/fuzz_text.txt"))]
    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,400}") {
        let _ = exercise(&text);
        let _ = Gust::from_csv(&text, "fuzz.csv");
    }
}

proptest! {
    #![proptest_config(config(160, "tests/proptest-regressions/fuzz_models.txt"))]
    /// One to three mutations of a shipped model: a field replaced by a nasty value, deleted,
    /// or an unknown field added; an `rfa` block with nasty entries sometimes appended.
    #[test]
    fn mutated_models_never_panic(
        which in 0usize..7,
        edits in prop::collection::vec((any::<prop::sample::Index>(), nasty_value(), 0u8..4), 1..4),
        rfa in prop::option::of((nasty_value(), nasty_value(), nasty_value())),
    ) {
        let mut v = shipped()[which].clone();
        for (idx, value, kind) in edits {
            let mut all = Vec::new();
            paths(&v, Vec::new(), &mut all);
            if all.is_empty() { break; }
            let p = all[idx.index(all.len())].clone();
            match kind {
                0 | 1 => set(&mut v, &p, Some(value)),
                2 => set(&mut v, &p, None),
                _ => {
                    let mut q = p.clone();
                    *q.last_mut().unwrap() = "zz_unknown".into();
                    set(&mut v, &q, Some(value));
                }
            }
        }
        if let (Some((lags, kmax, gammas)), Value::Object(o)) = (rfa, &mut v) {
            o.insert("rfa".into(), serde_json::json!({"lags": lags, "k_max": kmax, "gammas": gammas}));
        }
        let _ = exercise(&v.to_string());
    }
}

/// Numeric fields of a shipped model set to nasty numbers: most of these models still load,
/// so the fit, the assembly and the sweep behind the loader are exercised too, and the test
/// checks that they are (a strategy that only produced rejected files would test the loader
/// alone). Measured with the fixed seed: 58 of 201 models load (29 %; one is the replayed
/// regression).
#[test]
fn nasty_numbers_in_valid_models_never_panic() {
    const MIN_LOADED_SHARE: f64 = 0.2;
    let strategy = (
        0usize..common::SHIPPED_MODELS.len(),
        prop::collection::vec((any::<prop::sample::Index>(), nasty_number()), 1..3),
    );
    let loaded = std::cell::Cell::new(0usize);
    let cases = std::cell::Cell::new(0usize);
    let models = shipped();
    let mut runner = proptest::test_runner::TestRunner::new(config(
        200,
        "tests/proptest-regressions/fuzz_numbers.txt",
    ));
    runner
        .run(&strategy, |(which, edits)| {
            let mut v = models[which].clone();
            for (idx, x) in edits {
                let mut all = Vec::new();
                paths(&v, Vec::new(), &mut all);
                let numeric: Vec<Vec<String>> = all
                    .into_iter()
                    .filter(|p| {
                        let mut cur = &v;
                        for k in p {
                            cur = &cur[k.as_str()];
                        }
                        cur.is_number()
                    })
                    .collect();
                let p = numeric[idx.index(numeric.len())].clone();
                set(&mut v, &p, Some(serde_json::json!(x)));
            }
            cases.set(cases.get() + 1);
            loaded.set(loaded.get() + usize::from(exercise(&v.to_string())));
            Ok(())
        })
        .unwrap();
    let share = loaded.get() as f64 / cases.get() as f64;
    println!(
        "nasty numbers: {} of {} models loaded ({:.0} %)",
        loaded.get(),
        cases.get(),
        100.0 * share
    );
    assert!(
        share >= MIN_LOADED_SHARE,
        "only {share:.2} of the fuzzed models loaded"
    );
}

/// The regression CI once hit at random: a gust table whose velocity differences overflow
/// (rows (0.5, −1e300) and (1e300, 0)) must interpolate to finite values.
#[test]
fn gust_table_with_overflowing_differences_stays_finite() {
    let g = Gust::from_csv("0.5,-1e300\n1e300,0.0\n", "g.csv").unwrap();
    for t in [0.0, 0.5, 1.0, 1e299, 5e299, 1e300] {
        assert!(g.velocity(t).is_finite(), "t = {t}: {}", g.velocity(t));
    }
    let g = Gust::from_csv("0,1e308\n1,-1e308\n", "g.csv").unwrap();
    assert!(g.velocity(0.5).is_finite());
}

proptest! {
    #![proptest_config(config(256, "tests/proptest-regressions/fuzz_gust.txt"))]
    #[test]
    fn gust_rows_never_panic(rows in prop::collection::vec((nasty_number(), nasty_number(), "[ ,;#a-z0-9.e+-]{0,6}"), 0..12)) {
        let text: String = rows.iter().map(|(t, w, junk)| format!("{t},{w}{junk}\n")).collect();
        if let Ok(g) = Gust::from_csv(&text, "fuzz.csv") {
            for t in [-1.0, 0.0, 0.5, 1e300] {
                prop_assert!(g.velocity(t).is_finite());
            }
        }
    }
}
