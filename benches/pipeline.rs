//! Criterion benchmarks of the pipeline stages (figures recorded in the README).

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion};
use fluttersim::Model;

fn model(name: &str) -> Model {
    Model::from_path(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("models/{name}.json")))
        .expect("shipped model")
}

/// The `simulate` job's settings for 10 s at 1 kHz (exact integrator) into `out`.
fn ten_seconds_at_1khz(
    speed: f64,
    input: fluttersim::job::InputKind,
    out: &std::path::Path,
) -> fluttersim::job::JobSettings {
    fluttersim::job::JobSettings {
        speed,
        input,
        impulse: 1.0,
        duration_s: 10.0,
        dt_s: 1e-3,
        log_every: None,
        integrator: fluttersim::sim::Integrator::Exact,
        max_amplitude: fluttersim::job::DEFAULT_MAX_AMPLITUDE,
        out: out.to_path_buf(),
    }
}

/// The 2-DOF, 4-lag, 40-sample fit of exact Theodorsen (4 element QPs).
fn bench_fit(c: &mut Criterion) {
    let m = model("hodges_pierce");
    let k = m.rfa().sample_k(m.system());
    let samples = fluttersim::rfa::Samples::from_fn(k.clone(), |k| m.system().q(k)).unwrap();
    let settings = m.rfa().fit_settings(m.system(), &k).unwrap();
    c.bench_function("rfa_fit_2dof_4lags_40k", |b| {
        b.iter(|| fluttersim::rfa::fit(std::hint::black_box(&samples), &settings).unwrap())
    });
}

/// A 1000-speed state-space sweep with mode tracking and crossing refinement (2 DOF, 4 lags).
fn bench_sweep(c: &mut Criterion) {
    let m = model("hodges_pierce");
    let fit = m.fit_rfa().unwrap();
    let speeds: Vec<f64> = (1..=1000).map(|i| 3.0 * i as f64 / 1000.0).collect();
    c.bench_function("statespace_sweep_1000_speeds_2dof_4lags", |b| {
        b.iter(|| {
            fluttersim::stability::sweep::statespace_sweep(
                m.system(),
                &fit.realization,
                &speeds,
                &mut |_, _| {},
            )
            .unwrap()
        })
    });
}

/// The simulate job: 10 s at 1 kHz (10 001 samples, 5 topics) written to MCAP, including the
/// fit and the eigenvalues at the speed.
fn bench_simulate(c: &mut Criterion) {
    let m = model("wind_tunnel_wing");
    let out = std::env::temp_dir().join(format!("fluttersim-bench-{}.mcap", std::process::id()));
    let settings = ten_seconds_at_1khz(20.0, fluttersim::job::InputKind::impulse_plunge(), &out);
    let mut group = c.benchmark_group("simulate");
    group.sample_size(20);
    group.bench_function("simulate_10s_1khz_to_mcap", |b| {
        b.iter(|| fluttersim::job::run(&m, &settings, None).unwrap())
    });
    group.finish();
    let _ = std::fs::remove_file(out);
}

/// A 1000-speed sweep of a model with hysteretic damping (HA145A, g = 0.03: one eigenproblem
/// per speed with modal hysteresis, matched `gK/ω` at the crossings).
fn bench_sweep_hysteretic(c: &mut Criterion) {
    let m = model("ha145a_cg45");
    let fit = m.fit_rfa().unwrap();
    let speeds: Vec<f64> = (1..=1000).map(|i| 300.0 * i as f64 / 1000.0).collect();
    c.bench_function("statespace_sweep_1000_speeds_hysteretic_ha145a", |b| {
        b.iter(|| {
            fluttersim::stability::sweep::statespace_sweep(
                m.system(),
                &fit.realization,
                &speeds,
                &mut |_, _| {},
            )
            .unwrap()
        })
    });
}

/// The 50-mode Goland wing (300 states with 4 lags): the fit of its 50×50 (+ loads) Q(k), a
/// 100-speed sweep with tracking, and the issue-15 figures: 1000-speed sweeps (0.2 to 200 m/s)
/// of the 300-state Roger model and of the 108-state minimum-state model (8 roots), the
/// minimum-state fit with 8 and 16 roots, and 10 s
/// at 1 kHz of the 300-state model into MCAP. `benches/compare_numpy.sh` times NumPy's `eig`
/// loop on the same matrices.
fn bench_large(c: &mut Criterion) {
    let m = model("goland_50modes");
    let mut group = c.benchmark_group("goland_50modes");
    group.sample_size(10);
    group.bench_function("rfa_fit_50modes", |b| b.iter(|| m.fit_rfa().unwrap()));
    let fit = m.fit_rfa().unwrap();
    let sweep = |fit: &fluttersim::rfa::Fit, speeds: &[f64]| {
        fluttersim::stability::sweep::statespace_sweep(
            m.system(),
            &fit.realization,
            speeds,
            &mut |_, _| {},
        )
        .unwrap()
    };
    let speeds: Vec<f64> = (1..=100).map(|i| 2.0 * i as f64).collect();
    group.bench_function("statespace_sweep_100_speeds_300_states", |b| {
        b.iter(|| sweep(&fit, &speeds))
    });
    let speeds: Vec<f64> = (1..=1000).map(|i| 0.2 * i as f64).collect();
    group.bench_function("statespace_sweep_1000_speeds_300_states", |b| {
        b.iter(|| sweep(&fit, &speeds))
    });
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/goland_50modes.json");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("shipped model"))
            .expect("shipped model");
    let with_roots = |n: usize| {
        let mut v = v.clone();
        v["rfa"] = serde_json::json!({"method": "minimum_state", "lags": n});
        Model::from_json_str(&v.to_string(), "goland_50modes (minimum state)").unwrap()
    };
    // Issue 29: the minimum-state fit by variable projection, 8 and 16 roots.
    for n in [8, 16] {
        let ms = with_roots(n);
        group.bench_function(format!("rfa_fit_minimum_state_{n}_roots"), |b| {
            b.iter(|| ms.fit_rfa().unwrap())
        });
    }
    let minstate = with_roots(8).fit_rfa().unwrap();
    assert_eq!(minstate.realization.aero_states(), 8);
    group.bench_function(
        "statespace_sweep_1000_speeds_108_states_minimum_state",
        |b| b.iter(|| sweep(&minstate, &speeds)),
    );
    let out = std::env::temp_dir().join(format!(
        "fluttersim-bench-large-{}.mcap",
        std::process::id()
    ));
    let first_input = m.system().io().inputs()[0].name.clone();
    let settings = ten_seconds_at_1khz(
        100.0,
        fluttersim::job::InputKind::impulse_on(m.system(), &first_input).unwrap(),
        &out,
    );
    group.bench_function("simulate_10s_1khz_300_states_to_mcap", |b| {
        b.iter(|| fluttersim::job::run(&m, &settings, None).unwrap())
    });
    group.finish();
    let _ = std::fs::remove_file(out);
}

/// The default model's linear model as `simulate --speed 25` makes it: the fit, verified against
/// p-k along the model's sweep (crossings and the damping of every lightly damped mode).
fn bench_verified_fit(c: &mut Criterion) {
    let m = model("wind_tunnel_wing");
    c.bench_function("case_fit_verified_wind_tunnel_wing", |b| {
        b.iter(|| m.case().unwrap().fit(false).unwrap())
    });
}

criterion_group!(
    benches,
    bench_fit,
    bench_verified_fit,
    bench_sweep,
    bench_sweep_hysteretic,
    bench_simulate,
    bench_large
);
criterion_main!(benches);
