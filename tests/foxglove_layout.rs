//! The shipped Foxglove layout refers only to topics and fields the logs really contain.

mod common;

use std::collections::BTreeMap;

use common::{model, repo_path};
use fluttersim::job::{self, InputKind, JobSettings};
use fluttersim::sim::{Gust, Integrator};
use fluttersim::stability::ModeTable;

/// First message of every topic in an MCAP file.
fn first_messages(bytes: &[u8]) -> BTreeMap<String, serde_json::Value> {
    let mut out = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        out.entry(m.channel.topic.clone())
            .or_insert_with(|| serde_json::from_slice(&m.data).unwrap());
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

#[test]
fn layout_paths_resolve_in_real_logs() {
    let dir = std::env::temp_dir().join(format!("fluttersim-layout-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let m = model("wind_tunnel_wing");
    let sim = dir.join("sim.mcap");
    job::run(
        &m,
        &JobSettings {
            speed: 20.0,
            input: InputKind::Gust(Gust::OneMinusCosine {
                gradient_m: 1.0,
                velocity_m_s: 0.2,
                speed: 20.0,
            }),
            impulse: 1.0,
            duration_s: 0.5,
            dt_s: 1e-3,
            integrator: Integrator::Exact,
            max_amplitude: 100.0,
            out: sim.clone(),
        },
        None,
    )
    .unwrap();
    let fit = m.fit_rfa().unwrap();
    let sweep = fluttersim::stability::sweep::statespace_sweep(
        m.system(),
        &fit.realization,
        &m.sweep().speeds(),
        &mut |_, _| {},
    )
    .unwrap();
    let sweep_path = dir.join("sweep.mcap");
    fluttersim::log::write_sweep_mcap(
        &sweep_path,
        &m,
        "statespace",
        &ModeTable::from(&sweep),
        &sweep.flutter,
    )
    .unwrap();
    let mut messages = first_messages(&std::fs::read(&sim).unwrap());
    messages.extend(first_messages(&std::fs::read(&sweep_path).unwrap()));

    let layout: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(repo_path("foxglove/layout.json")).unwrap())
            .unwrap();
    let mut checked = 0;
    for (id, panel) in layout["configById"].as_object().unwrap() {
        for p in panel["paths"].as_array().into_iter().flatten() {
            let path = p["value"].as_str().unwrap();
            assert!(resolves(&messages, path), "{id}: {path}");
            checked += 1;
        }
        if let Some(x) = panel["xAxisPath"]["value"].as_str() {
            assert!(resolves(&messages, x), "{id}: x axis {x}");
            checked += 1;
        }
        for topic in panel["topics"]
            .as_object()
            .into_iter()
            .flatten()
            .map(|(t, _)| t)
        {
            assert!(messages.contains_key(topic), "{id}: {topic}");
        }
    }
    assert!(checked >= 10);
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
        assert!(layout["configById"].get(&id).is_some(), "{id}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
