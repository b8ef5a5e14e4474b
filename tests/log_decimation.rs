//! A wing's log keeps every k-th sample of the run (issues 29 and 33): the samples it keeps are
//! the run's own, bit for bit, the last sample is always there, every structural mode stays
//! below the log's Nyquist frequency, and the run itself (its report, growth measurement and
//! history) is the same whatever the log keeps. Goland's default log at 130 m/s fits in 5 MB.

mod common;

use std::collections::BTreeMap;
use std::process::Command;

use common::{model, repo_path};
use fluttersim::job::{self, InputKind, JobError, JobSettings};
use fluttersim::sim::Integrator;

/// Goland's default log at 130 m/s (5 s): 58.7 MB when every 72 µs sample was logged; 4.08 MB
/// measured with every 12th sample, 200 scene frames per second and no lag states
/// (2026-12-24). The goal is 5 MB.
const GOLAND_LOG_MAX_BYTES: u64 = 5_000_000;

/// Every message of a log by topic: (log time ns, payload).
fn messages(path: &std::path::Path) -> BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let bytes = std::fs::read(path).unwrap();
    let mut out: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        out.entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, m.data.to_vec()));
    }
    out
}

fn goland_settings(out: std::path::PathBuf, log_every: Option<u64>) -> JobSettings {
    let m = model("goland");
    let fit = m.fit_rfa().unwrap();
    let modes = job::modes_at(m.system(), &fit.realization, 130.0).unwrap();
    let (_, dt_s) = job::default_timing(&modes);
    JobSettings {
        speed: 130.0,
        input: InputKind::impulse_on(m.system(), "torsion1").unwrap(),
        impulse: 1.0,
        duration_s: 0.5,
        dt_s,
        log_every,
        integrator: Integrator::Exact,
        max_amplitude: job::DEFAULT_MAX_AMPLITUDE,
        out,
    }
}

fn bits(v: &[Vec<f64>]) -> Vec<Vec<u64>> {
    v.iter()
        .map(|r| r.iter().map(|x| x.to_bits()).collect())
        .collect()
}

#[test]
fn golands_log_keeps_every_kth_sample_of_the_full_run() {
    let d = std::env::temp_dir().join(format!("fluttersim-decimation-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let m = model("goland");
    let full = job::run(&m, &goland_settings(d.join("full.mcap"), Some(1)), None).unwrap();
    let dec = job::run(&m, &goland_settings(d.join("dec.mcap"), None), None).unwrap();
    let k = dec.log_every;
    let dt_s = goland_settings(d.join("x"), None).dt_s;
    assert_eq!(full.log_every, 1);
    assert_eq!(k, job::default_log_every(m.system(), &dec.modes, dt_s));
    assert!(
        k > 1,
        "a wing's default log is decimated: every {k}th sample"
    );

    // The run is the same: samples, history, growth measured, stop.
    assert_eq!(full.samples, dec.samples);
    assert_eq!(bits(&full.history), bits(&dec.history));
    assert_eq!(
        full.measured_growth_rate.map(f64::to_bits),
        dec.measured_growth_rate.map(f64::to_bits)
    );
    assert_eq!(full.stop_reason, dec.stop_reason);

    // Every structural mode below the log's Nyquist frequency (none aliased).
    let fastest = dec.modes.iter().map(|x| x.frequency).fold(0.0, f64::max);
    let nyquist = std::f64::consts::PI / (k as f64 * dt_s);
    assert!(
        nyquist >= 2.0 * fastest * (1.0 - 1e-12),
        "log Nyquist {nyquist} rad/s, fastest mode {fastest} rad/s"
    );

    // The log's time histories are the full run's samples 0, k, 2k, ... and the last, byte for
    // byte.
    let (f, g) = (messages(&full.out), messages(&dec.out));
    let n = full.samples as usize;
    let mut want: Vec<usize> = (0..n).step_by(k as usize).collect();
    if want.last() != Some(&(n - 1)) {
        want.push(n - 1);
    }
    for (topic, all) in &f {
        if topic == "/scene" {
            continue;
        }
        assert_eq!(all.len(), n, "{topic}: every sample in the full log");
        let kept = &g[topic];
        let picked: Vec<&(u64, Vec<u8>)> = want.iter().map(|&i| &all[i]).collect();
        assert_eq!(kept.len(), picked.len(), "{topic}");
        for (a, b) in kept.iter().zip(picked) {
            assert_eq!(a, b, "{topic}: a logged sample differs from the run's");
        }
    }
    assert!(g.keys().eq(f.keys()), "the same topics");
    // Scene frames: at logged samples, at most one per SCENE_DT_S.
    let times: std::collections::BTreeSet<u64> = g["/wing/tip"].iter().map(|m| m.0).collect();
    let frames: Vec<u64> = g["/scene"].iter().map(|m| m.0).collect();
    for w in frames.windows(2) {
        let gap = (w[1] - w[0]) as f64 * 1e-9;
        assert!(
            gap >= fluttersim::log::SCENE_DT_S * (1.0 - 1e-6),
            "frames {gap} s apart"
        );
    }
    assert!(frames.iter().all(|t| times.contains(t)));
    let _ = std::fs::remove_dir_all(&d);
}

/// The rule: the largest k with k·dt at most a quarter of the fastest mode's period; a section
/// logs every sample.
#[test]
fn the_default_log_step_resolves_the_fastest_mode_by_four_samples() {
    let m = model("goland");
    let fit = m.fit_rfa().unwrap();
    let modes = job::modes_at(m.system(), &fit.realization, 130.0).unwrap();
    let (_, dt) = job::default_timing(&modes);
    let k = job::default_log_every(m.system(), &modes, dt) as f64;
    let fastest = modes.iter().map(|x| x.frequency).fold(0.0, f64::max);
    let quarter = std::f64::consts::TAU / fastest / job::LOG_SAMPLES_PER_PERIOD;
    assert!(k * dt <= quarter * (1.0 + 1e-12) && (k + 1.0) * dt > quarter);
    // A step already coarser than that: every sample.
    assert_eq!(job::default_log_every(m.system(), &modes, quarter * 2.0), 1);
    let s = model("wind_tunnel_wing");
    let fit = s.fit_rfa().unwrap();
    let modes = job::modes_at(s.system(), &fit.realization, 15.0).unwrap();
    assert_eq!(job::default_log_every(s.system(), &modes, 1e-3), 1);
}

#[test]
fn log_every_zero_is_refused() {
    let d = std::env::temp_dir().join(format!("fluttersim-decimation0-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let e = job::run(
        &model("goland"),
        &goland_settings(d.join("zero.mcap"), Some(0)),
        None,
    )
    .unwrap_err();
    match &e {
        JobError::InvalidSetting { field, value, .. } => {
            assert_eq!((field.as_str(), value.as_str()), ("log_every", "0"), "{e}")
        }
        other => panic!("{other}"),
    }
    assert!(e.to_string().contains(">= 1"), "{e}");
    let o = Command::new(env!("CARGO_BIN_EXE_simulate"))
        .current_dir(repo_path(""))
        .args(["--model", "models/goland.json", "--speed", "130"])
        .args([
            "--log-every",
            "0",
            "--out",
            d.join("z.mcap").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("log_every") && err.contains(">= 1"), "{err}");
    assert!(!d.join("z.mcap").exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// `simulate --model models/goland.json --speed 130` with every default: 5 s, a log of at most
/// 5 MB whose time histories run at the log step the report states.
#[test]
fn golands_default_log_is_at_most_five_megabytes() {
    let d = std::env::temp_dir().join(format!("fluttersim-decimation5-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let out = d.join("goland.mcap");
    let o = Command::new(env!("CARGO_BIN_EXE_simulate"))
        .current_dir(repo_path(""))
        .args(["--model", "models/goland.json", "--speed", "130", "--json"])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let bytes = std::fs::metadata(&out).unwrap().len();
    println!(
        "goland 130 m/s default log: {bytes} B, every {}th of {} samples",
        v["log_every"], v["samples"]
    );
    assert!(bytes <= GOLAND_LOG_MAX_BYTES, "{bytes} B");
    let samples = v["samples"].as_u64().unwrap();
    let k = v["log_every"].as_u64().unwrap();
    let tip = messages(&out)["/wing/tip"].len() as u64;
    assert_eq!(
        tip,
        samples.div_ceil(k) + u64::from(!(samples - 1).is_multiple_of(k))
    );
    let _ = std::fs::remove_dir_all(&d);
}
