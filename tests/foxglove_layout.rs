//! The shipped Foxglove layouts (`foxglove/layout.json` for sections, `foxglove/wing_layout.json`
//! for wings) refer only to topics and fields the logs really contain, and their panels keep to
//! what Foxglove reads: titles under `foxglovePanelTitle`, a 3D camera that frames the model.

mod common;

use std::collections::BTreeMap;

use common::{model, repo_path};
use fluttersim::job::{self, InputKind, JobSettings};
use fluttersim::sim::{Gust, Integrator};
use fluttersim::stability::ModeTable;

/// First message of every JSON topic in an MCAP file; protobuf topics (Foxglove's own
/// messages, decoded by Foxglove itself) are listed with an empty object.
fn first_messages(bytes: &[u8]) -> BTreeMap<String, serde_json::Value> {
    let mut out = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        out.entry(m.channel.topic.clone()).or_insert_with(|| {
            if m.channel.message_encoding == "json" {
                serde_json::from_slice(&m.data).unwrap()
            } else {
                serde_json::json!({})
            }
        });
    }
    out
}

/// Resolves `/topic.a.b[0].c` against the first message of the topic.
fn resolves(messages: &BTreeMap<String, serde_json::Value>, path: &str) -> bool {
    let Some((topic, fields)) = path.split_once('.') else {
        return false;
    };
    let Some(mut v) = messages.get(topic) else {
        return false;
    };
    for part in fields.split('.') {
        let (name, index) = match part.split_once('[') {
            Some((n, i)) => (n, i.trim_end_matches(']').parse::<usize>().ok()),
            None => (part, None),
        };
        v = &v[name];
        if let Some(i) = index {
            v = &v[i];
        }
        if v.is_null() {
            return false;
        }
    }
    true
}

/// Checks `layout` (a file under foxglove/) against the first messages of real logs; returns
/// the 3D panel's camera distance.
fn check_layout(file: &str, messages: &BTreeMap<String, serde_json::Value>) -> f64 {
    let layout: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(repo_path(file)).unwrap()).unwrap();
    let mut checked = 0;
    let mut distance = None;
    for (id, panel) in layout["configById"].as_object().unwrap() {
        let title = panel["foxglovePanelTitle"].as_str();
        assert!(
            title.is_some_and(|t| !t.is_empty()),
            "{file}: {id} has no foxglovePanelTitle"
        );
        assert!(
            panel.get("title").is_none(),
            "{file}: {id}: `title` is not read"
        );
        for p in panel["paths"].as_array().into_iter().flatten() {
            let path = p["value"].as_str().unwrap();
            assert!(resolves(messages, path), "{file}: {id}: {path}");
            assert!(
                p["label"].as_str().is_some(),
                "{file}: {id}: {path} unlabelled"
            );
            checked += 1;
        }
        if let Some(x) = panel["xAxisPath"]["value"].as_str() {
            assert!(resolves(messages, x), "{file}: {id}: x axis {x}");
            checked += 1;
        }
        for topic in panel["topics"]
            .as_object()
            .into_iter()
            .flatten()
            .map(|(t, _)| t)
        {
            assert!(messages.contains_key(topic), "{file}: {id}: {topic}");
        }
        if id.starts_with("3D!") {
            distance = panel["cameraState"]["distance"].as_f64();
        }
    }
    assert!(checked >= 8, "{file}: {checked} paths");
    // Every panel the mosaic names exists.
    fn leaves(v: &serde_json::Value, out: &mut Vec<String>) {
        match v {
            serde_json::Value::String(s) => out.push(s.clone()),
            serde_json::Value::Object(o) => {
                for k in ["first", "second"] {
                    if let Some(x) = o.get(k) {
                        leaves(x, out);
                    }
                }
            }
            _ => {}
        }
    }
    let mut ids = Vec::new();
    leaves(&layout["layout"], &mut ids);
    for id in ids {
        assert!(layout["configById"].get(&id).is_some(), "{file}: {id}");
    }
    distance.unwrap_or_else(|| panic!("{file}: no 3D panel camera"))
}

fn sweep_log(m: &fluttersim::Model, path: &std::path::Path) {
    let fit = m.fit_rfa().unwrap();
    let sweep = fluttersim::stability::sweep::statespace_sweep(
        m.system(),
        &fit.realization,
        &m.sweep().speeds(),
        &mut |_, _| {},
    )
    .unwrap();
    let shapes =
        fluttersim::stability::pk::flutter_mode_shapes(m.system(), &sweep.flutter).unwrap();
    fluttersim::log::write_sweep_mcap(
        path,
        m,
        &fluttersim::log::SweepLog {
            method: "statespace",
            table: &ModeTable::from(&sweep),
            flutter: &sweep.flutter,
            divergence: &sweep.divergence,
            shapes: &shapes,
        },
    )
    .unwrap();
}

fn gust_run(m: &fluttersim::Model, speed: f64, duration_s: f64, out: &std::path::Path) {
    job::run(
        m,
        &JobSettings {
            speed,
            input: InputKind::Gust(Gust::OneMinusCosine {
                gradient_m: 1.0,
                velocity_m_s: 0.2,
                speed,
            }),
            impulse: 1.0,
            duration_s,
            dt_s: 1e-3,
            integrator: Integrator::Exact,
            max_amplitude: 100.0,
            out: out.to_path_buf(),
        },
        None,
    )
    .unwrap();
}

/// The section layout against a gust run and a sweep of the default wing; the camera frames
/// the 0.25 m plate (within a few chords).
#[test]
fn section_layout_paths_resolve_in_real_logs() {
    let dir = std::env::temp_dir().join(format!("fluttersim-layout-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let m = model("wind_tunnel_wing");
    gust_run(&m, 20.0, 0.5, &dir.join("sim.mcap"));
    sweep_log(&m, &dir.join("sweep.mcap"));
    let mut messages = first_messages(&std::fs::read(dir.join("sim.mcap")).unwrap());
    messages.extend(first_messages(
        &std::fs::read(dir.join("sweep.mcap")).unwrap(),
    ));
    let distance = check_layout("foxglove/layout.json", &messages);
    let chord = 2.0 * m.system().semichord();
    assert!(
        (1.5 * chord..=8.0 * chord).contains(&distance),
        "camera at {distance} m from a {chord} m chord"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The wing layout against a gust run and a sweep of Goland's wing (with its flutter mode
/// animation); the camera frames the 6.1 m span.
#[test]
fn wing_layout_paths_resolve_in_real_logs() {
    let dir = std::env::temp_dir().join(format!("fluttersim-wlayout-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let m = model("goland");
    gust_run(&m, 100.0, 0.05, &dir.join("sim.mcap"));
    sweep_log(&m, &dir.join("sweep.mcap"));
    let mut messages = first_messages(&std::fs::read(dir.join("sim.mcap")).unwrap());
    messages.extend(first_messages(
        &std::fs::read(dir.join("sweep.mcap")).unwrap(),
    ));
    assert!(messages.contains_key("/flutter/mode_shape"));
    let distance = check_layout("foxglove/wing_layout.json", &messages);
    let fluttersim::system::Visual::Wing(v) = m.system().visual() else {
        panic!("goland is a wing")
    };
    let span = *v.stations.last().unwrap();
    assert!(
        (1.2 * span..=4.0 * span).contains(&distance),
        "camera at {distance} m from a {span} m span"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
