//! Every message of every channel of the logs the binaries write decodes as Foxglove decodes it:
//! Foxglove's own messages are protobuf with the official descriptors of the Foxglove SDK (and
//! decode with its types), our topics are JSON objects with the fields of a schema Foxglove's
//! JSON-Schema parser reads. (CI decodes the same logs again with third-party Python decoders:
//! tests/python/check_mcap.py.)

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use common::repo_path;
use fluttersim::log::foxglove_schema_problems;
use foxglove::schemas::{FrameTransform, SceneUpdate};
use foxglove::{Decode, Encode};

fn run(bin: &str, args: &[&str]) {
    let exe = match bin {
        "simulate" => env!("CARGO_BIN_EXE_simulate"),
        "flutter" => env!("CARGO_BIN_EXE_flutter"),
        "frf" => env!("CARGO_BIN_EXE_frf"),
        other => panic!("no binary {other}"),
    };
    let out = Command::new(exe)
        .current_dir(repo_path(""))
        .args(args)
        .output()
        .expect("the binary runs");
    assert!(
        out.status.success(),
        "{bin} {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The official descriptor of a Foxglove message, by schema name.
fn official(name: &str) -> Option<Vec<u8>> {
    match name {
        "foxglove.SceneUpdate" => SceneUpdate::get_schema(),
        "foxglove.FrameTransform" => FrameTransform::get_schema(),
        _ => None,
    }
    .map(|s| s.data.into_owned())
}

/// Decodes every message of `path`; returns messages per topic.
fn decode_all(path: &Path) -> BTreeMap<String, usize> {
    let bytes = std::fs::read(path).unwrap();
    let mut counts = BTreeMap::new();
    let mut checked_schemas = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        let schema = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        match m.channel.message_encoding.as_str() {
            "protobuf" => {
                assert_eq!(schema.encoding, "protobuf", "{topic}");
                checked_schemas.entry(topic.clone()).or_insert_with(|| {
                    let want = official(&schema.name).unwrap_or_else(|| {
                        panic!("{topic}: {} is not a Foxglove type", schema.name)
                    });
                    assert_eq!(
                        schema.data.as_ref(),
                        want.as_slice(),
                        "{topic}: not the official descriptor"
                    );
                });
                let ok = match schema.name.as_str() {
                    "foxglove.SceneUpdate" => SceneUpdate::decode(m.data.as_ref()).map(|u| {
                        assert!(!u.entities.is_empty(), "{topic}: an empty scene");
                    }),
                    _ => FrameTransform::decode(m.data.as_ref()).map(|f| {
                        assert!(f.rotation.is_some() && f.translation.is_some(), "{topic}");
                    }),
                };
                ok.unwrap_or_else(|e| panic!("{topic}: {e}"));
            }
            "json" => {
                assert_eq!(schema.encoding, "jsonschema", "{topic}");
                let s: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
                let problems = foxglove_schema_problems(&s);
                assert!(problems.is_empty(), "{topic}: {problems:?}");
                let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                let props = s["properties"].as_object().unwrap();
                let fields = v
                    .as_object()
                    .unwrap_or_else(|| panic!("{topic}: not an object"));
                for k in fields.keys() {
                    assert!(
                        props.contains_key(k),
                        "{topic}: field {k} not in the schema"
                    );
                }
                for r in s["required"].as_array().into_iter().flatten() {
                    assert!(
                        fields.contains_key(r.as_str().unwrap()),
                        "{topic}: {r} missing"
                    );
                }
            }
            other => panic!("{topic}: message encoding {other}"),
        }
        *counts.entry(topic).or_insert(0) += 1;
    }
    counts
}

fn tmp() -> PathBuf {
    let d = std::env::temp_dir().join(format!("fluttersim-fxschemas-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn every_log_of_every_binary_decodes() {
    let d = tmp();
    let p = |n: &str| d.join(n).to_string_lossy().into_owned();
    run(
        "simulate",
        &[
            "--speed",
            "25",
            "--duration",
            "1",
            "--out",
            &p("impulse.mcap"),
        ],
    );
    run(
        "simulate",
        &[
            "--speed",
            "20",
            "--input",
            "gust-1cos",
            "--duration",
            "1",
            "--out",
            &p("gust.mcap"),
        ],
    );
    run(
        "simulate",
        &[
            "--model",
            "models/goland.json",
            "--speed",
            "130",
            "--input",
            "impulse:torsion1",
            "--duration",
            "0.2",
            "--out",
            &p("wing.mcap"),
        ],
    );
    run("flutter", &["--mcap", &p("sweep.mcap"), "--quiet"]);
    run(
        "flutter",
        &[
            "--model",
            "models/goland.json",
            "--mcap",
            &p("wing_sweep.mcap"),
            "--quiet",
        ],
    );
    run("frf", &["--speed", "15", "--out", &p("fft.mcap")]);

    let section = decode_all(&d.join("impulse.mcap"));
    assert_eq!(section["/scene"], 1, "the plate is written once");
    assert_eq!(
        section["/tf"], section["/section/state"],
        "a transform per sample"
    );
    assert!(decode_all(&d.join("gust.mcap")).contains_key("/gust"));
    let wing = decode_all(&d.join("wing.mcap"));
    // 0.2 s at one frame per SCENE_DT_S of simulated time at most, drawn at logged samples
    // (a quarter of bending4's period apart): 39 frames measured.
    let most = (0.2 / fluttersim::log::SCENE_DT_S).round() as usize + 1;
    assert!((most * 3 / 4..=most).contains(&wing["/scene"]), "{wing:?}");
    let sweep = decode_all(&d.join("sweep.mcap"));
    assert_eq!(sweep["/flutter/crossings"], 1);
    assert!(
        !sweep.contains_key("/flutter/mode_shape"),
        "a section has no wing to animate"
    );
    let wing_sweep = decode_all(&d.join("wing_sweep.mcap"));
    let frames = fluttersim::log::MODE_FRAMES_PER_PERIOD * fluttersim::log::MODE_PERIODS + 1;
    assert_eq!(
        wing_sweep["/flutter/mode_shape"], frames,
        "one flutter mode animated"
    );
    assert!(decode_all(&d.join("fft.mcap")).contains_key("/tf"));
    let _ = std::fs::remove_dir_all(&d);
}

/// Each field of a shipped model's topics ([`fluttersim::log::topics::topics`], derived from
/// the I/O maps by their kinds and the rows of `OutputRows`) is the state-space output of the
/// same name, found independently by name among the state space's outputs: a section's and a
/// modal model's fields are their signals' names, a wing's named fields the wing builder's
/// outputs (`/wing/tip`'s `deflection_rate` is `tip_deflection_dot`), and every row exists.
#[test]
fn topic_fields_are_the_outputs_of_their_name() {
    use fluttersim::log::topics::{topics, TopicLayout};
    let wing_names = [
        ("deflection", "tip_deflection"),
        ("twist", "tip_twist"),
        ("deflection_rate", "tip_deflection_dot"),
        ("twist_rate", "tip_twist_dot"),
        ("bending_moment", "root_bending_moment"),
        ("torque", "root_torque"),
        ("beta", "flap"),
        ("beta_dot", "flap_dot"),
        ("hinge_moment", "F_flap"),
    ];
    let mut checked = 0;
    for name in [
        "wind_tunnel_wing",
        "hodges_pierce",
        "conner_flap",
        "goland",
        "goland_flap_ase",
        "wind_tunnel_wing_modal",
    ] {
        let model = common::model(name);
        let system = model.system();
        let all = system.io().all_outputs(system.units());
        let row_of = |topic: &str, field: &str| {
            let wanted = wing_names
                .iter()
                .find(|(f, _)| *f == field && topic.starts_with("/wing/"))
                .map_or(field, |(_, o)| *o);
            all.iter().position(|s| s.name == wanted)
        };
        let ts = topics(system);
        assert!(ts.len() >= 2, "{name}: {ts:?}");
        for t in &ts {
            match &t.layout {
                TopicLayout::Fields(fields) => {
                    for (field, row) in fields {
                        assert_eq!(
                            row_of(&t.topic, field),
                            Some(*row),
                            "{name} {} {field}",
                            t.topic
                        );
                        checked += 1;
                    }
                }
                TopicLayout::Arrays { names, arrays } => {
                    for (key, rows) in arrays {
                        assert_eq!(rows.len(), names.len(), "{name} {} {key}", t.topic);
                        for (item, row) in names.iter().zip(rows) {
                            let wanted = match key.as_str() {
                                "q_dot" => format!("{item}_dot"),
                                _ => item.clone(),
                            };
                            assert_eq!(all[*row].name, wanted, "{name} {} {key}", t.topic);
                            checked += 1;
                        }
                    }
                }
            }
        }
    }
    assert!(checked > 40, "fields checked: {checked}");
}
