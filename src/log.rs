//! Output files: MCAP logs for Foxglove, and atomic writes of other outputs.
//!
//! Every file is written under a temporary name in the destination directory and renamed when
//! complete, so an interrupted or failed run never leaves a broken file under the final name.
//! MCAP specifics (see shared/MCAP_FOXGLOVE.md): zstd (level 1) chunks of 1 MiB, JSON messages with
//! JSON-Schema schemas, metadata and attachments written before the first schema, `finish()`
//! called explicitly, times in nanoseconds from t = 0, no `null` in number fields.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use crate::error::LogError;
use crate::io::model_file::Model;
use crate::stability::{FlutterPoint, ModeTable};
use crate::statespace::StateSpace;
use crate::system::{AeroelasticSystem, TopicLayout, Visual};

/// The program version written into every log's metadata.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// A temporary sibling of `path`: `.NAME.partial-PID`.
fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.partial-{}", std::process::id()))
}

/// Writes `bytes` to `path` via a temporary file and a rename.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), LogError> {
    let tmp = temporary_path(path);
    let result = (|| {
        let mut f = File::create(&tmp).map_err(|source| LogError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        f.write_all(bytes)
            .and_then(|()| f.sync_all())
            .map_err(|source| LogError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        std::fs::rename(&tmp, path).map_err(|source| LogError::Io {
            path: path.to_path_buf(),
            source,
        })
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Summary of a finished log.
#[derive(Debug, Clone, PartialEq)]
pub struct LogSummary {
    pub path: PathBuf,
    pub messages: u64,
}

/// An MCAP file being written. Dropped without [`McapLog::finish`], it removes its temporary
/// file and leaves nothing under the final name.
pub struct McapLog {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    tmp: PathBuf,
    path: PathBuf,
    sequence: u32,
    messages: u64,
    last_time_ns: u64,
    topics: BTreeMap<u16, String>,
}

impl McapLog {
    /// Creates the log; `metadata` records and `attachments` (name, media type, bytes) are
    /// written first, before any schema (so no empty chunk stretches the timeline to 0).
    pub fn create(
        path: &Path,
        metadata: &[(&str, BTreeMap<String, String>)],
        attachments: &[(&str, &str, Vec<u8>)],
    ) -> Result<Self, LogError> {
        let tmp = temporary_path(path);
        let file = File::create(&tmp).map_err(|source| LogError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let mcap_err = |source| LogError::Mcap {
            path: path.to_path_buf(),
            source,
        };
        let mut log = Self {
            writer: None,
            tmp,
            path: path.to_path_buf(),
            sequence: 0,
            messages: 0,
            last_time_ns: 0,
            topics: BTreeMap::new(),
        };
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(1 << 20))
            .compression_threads(0)
            // zstd level 1: measured 40 ms for 10 s at 1 kHz against 54 ms at the default
            // level 3, files a few per cent larger.
            .compression_level(1)
            .profile("")
            .library(format!("fluttersim {VERSION}"))
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        let w = log.writer.insert(writer);
        for (name, map) in metadata {
            w.write_metadata(&mcap::records::Metadata {
                name: (*name).to_string(),
                metadata: map.clone(),
            })
            .map_err(mcap_err)?;
        }
        for (name, media_type, data) in attachments {
            w.attach(&mcap::Attachment {
                log_time: 0,
                create_time: 0,
                name: (*name).to_string(),
                media_type: (*media_type).to_string(),
                data: std::borrow::Cow::Borrowed(data),
            })
            .map_err(mcap_err)?;
        }
        Ok(log)
    }

    fn writer(&mut self) -> &mut mcap::Writer<BufWriter<File>> {
        self.writer.as_mut().expect("present until finish")
    }

    /// Adds a JSON channel with a JSON-Schema schema; returns its id.
    pub fn channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &Value,
    ) -> Result<u16, LogError> {
        let path = self.path.clone();
        let mcap_err = |source| LogError::Mcap {
            path: path.clone(),
            source,
        };
        let bytes = serde_json::to_vec(schema).expect("a Value serializes");
        let sid = self
            .writer()
            .add_schema(schema_name, "jsonschema", &bytes)
            .map_err(mcap_err)?;
        let cid = self
            .writer()
            .add_channel(sid, topic, "json", &BTreeMap::new())
            .map_err(mcap_err)?;
        self.topics.insert(cid, topic.to_string());
        Ok(cid)
    }

    /// Writes one JSON message at time `t_s` (seconds from 0, non-decreasing).
    pub fn write(&mut self, channel: u16, t_s: f64, message: &Value) -> Result<(), LogError> {
        let topic = self.topics.get(&channel).cloned().unwrap_or_default();
        if let Some(field) = find_null(message, "") {
            return Err(LogError::NonFinite { topic, t_s, field });
        }
        let bytes = serde_json::to_vec(message).expect("a Value serializes");
        self.write_bytes(channel, t_s, &bytes)
    }

    /// Writes one pre-serialized JSON message (the caller guarantees a JSON object with no
    /// non-finite number); times as in [`McapLog::write`].
    pub fn write_bytes(&mut self, channel: u16, t_s: f64, bytes: &[u8]) -> Result<(), LogError> {
        let t_ns = (t_s * 1e9).round();
        if !(t_ns.is_finite() && t_ns >= 0.0 && t_ns < u64::MAX as f64) {
            return Err(LogError::NonFinite {
                topic: self.topics.get(&channel).cloned().unwrap_or_default(),
                t_s,
                field: "log_time".into(),
            });
        }
        let t_ns = t_ns as u64;
        if t_ns < self.last_time_ns {
            return Err(LogError::TimeOrder {
                topic: self.topics.get(&channel).cloned().unwrap_or_default(),
                t_s,
                previous_s: self.last_time_ns as f64 * 1e-9,
            });
        }
        self.last_time_ns = t_ns;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.sequence = self.sequence.wrapping_add(1);
        let path = self.path.clone();
        self.writer()
            .write_to_known_channel(&header, bytes)
            .map_err(|source| LogError::Mcap { path, source })?;
        self.messages += 1;
        Ok(())
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Writes the summary and footer, syncs, and renames to the final name.
    pub fn finish(mut self) -> Result<LogSummary, LogError> {
        let path = self.path.clone();
        let mut writer = self.writer.take().expect("present until finish");
        writer.finish().map_err(|source| LogError::Mcap {
            path: path.clone(),
            source,
        })?;
        let buf = writer.into_inner();
        let file = buf.into_inner().map_err(|e| LogError::Io {
            path: path.clone(),
            source: e.into_error(),
        })?;
        file.sync_all().map_err(|source| LogError::Io {
            path: path.clone(),
            source,
        })?;
        std::fs::rename(&self.tmp, &path).map_err(|source| LogError::Io {
            path: path.clone(),
            source,
        })?;
        Ok(LogSummary {
            path,
            messages: self.messages,
        })
    }
}

impl Drop for McapLog {
    fn drop(&mut self) {
        if let Some(w) = self.writer.take() {
            // Unfinished: discard the partial file (the writer's own drop finishes into it).
            drop(w);
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// The path of the first `null` in `v` (serde_json's rendering of NaN and infinity).
fn find_null(v: &Value, at: &str) -> Option<String> {
    match v {
        Value::Null => Some(at.to_string()),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(i, x)| find_null(x, &format!("{at}[{i}]"))),
        Value::Object(o) => o.iter().find_map(|(k, x)| {
            let p = if at.is_empty() {
                k.clone()
            } else {
                format!("{at}.{k}")
            };
            find_null(x, &p)
        }),
        _ => None,
    }
}

/// A JSON-Schema object with number fields.
pub fn number_schema(title: &str, fields: &[&str]) -> Value {
    let props: serde_json::Map<String, Value> = fields
        .iter()
        .map(|f| ((*f).to_string(), json!({"type": "number"})))
        .collect();
    json!({"title": title, "type": "object", "properties": props, "required": fields})
}

/// The common metadata of every log: program version, model name and file.
pub fn common_metadata(
    model: &Model,
    settings: BTreeMap<String, String>,
) -> Vec<(&'static str, BTreeMap<String, String>)> {
    let mut program = BTreeMap::new();
    program.insert("name".to_string(), "fluttersim".to_string());
    program.insert("version".to_string(), VERSION.to_string());
    let mut m = BTreeMap::new();
    m.insert("name".to_string(), model.name().to_string());
    m.insert("path".to_string(), model.path().display().to_string());
    m.insert("json".to_string(), model.json().to_string());
    vec![("program", program), ("model", m), ("settings", settings)]
}

/// Writes a stability sweep: one `/flutter/modes` message per speed
/// `{speed, modes: [{name, frequency, damping, g, re, im}]}` with the log time equal to the
/// speed in model units (so Foxglove's timeline reads airspeed), and one `/flutter/crossings`
/// message after the last speed.
pub fn write_sweep_mcap(
    path: &Path,
    model: &Model,
    method: &str,
    table: &ModeTable,
    flutter: &[FlutterPoint],
) -> Result<LogSummary, LogError> {
    let mut settings = BTreeMap::new();
    settings.insert("method".to_string(), method.to_string());
    settings.insert(
        "log_time".to_string(),
        "airspeed in model units, as seconds".to_string(),
    );
    let mut log = McapLog::create(path, &common_metadata(model, settings), &[])?;
    let mode_schema = json!({
        "type": "object",
        "properties": {
            "name": {"type": "string"}, "frequency": {"type": "number"}, "damping": {"type": "number"},
            "g": {"type": "number"}, "re": {"type": "number"}, "im": {"type": "number"}
        }
    });
    let modes = log.channel(
        "/flutter/modes",
        "fluttersim.FlutterModes",
        &json!({"title": "fluttersim.FlutterModes", "type": "object", "properties": {
            "speed": {"type": "number"}, "modes": {"type": "array", "items": mode_schema}}}),
    )?;
    let point_schema = json!({"type": "object", "properties": {
        "speed": {"type": "number"}, "frequency": {"type": "number"},
        "reduced_frequency": {"type": "number"}, "mode": {"type": "string"}}});
    let crossings = log.channel(
        "/flutter/crossings",
        "fluttersim.FlutterCrossings",
        &json!({"title": "fluttersim.FlutterCrossings", "type": "object", "properties": {
            "flutter": {"type": "array", "items": point_schema}}}),
    )?;
    for (i, &u) in table.speeds.iter().enumerate() {
        let ms: Vec<Value> = (0..table.names.len())
            .map(|j| {
                let l = table.eigenvalues[i][j];
                json!({"name": table.names[j], "frequency": table.frequency(i, j),
                       "damping": table.damping(i, j), "g": 2.0 * table.damping(i, j),
                       "re": l.re, "im": l.im})
            })
            .collect();
        log.write(modes, u, &json!({"speed": u, "modes": ms}))?;
    }
    let last = table.speeds.last().copied().unwrap_or(0.0);
    let points: Vec<Value> = flutter
        .iter()
        .map(|p| {
            json!({"speed": p.speed, "frequency": p.frequency,
                         "reduced_frequency": p.reduced_frequency, "mode": p.mode})
        })
        .collect();
    log.write(crossings, last, &json!({"flutter": points}))?;
    log.finish()
}

/// The JSON Schema of `foxglove.FrameTransform` (from `@foxglove/schemas`, MIT).
pub fn frame_transform_schema() -> Value {
    let vec3 = json!({"title": "foxglove.Vector3", "type": "object", "properties": {
        "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}});
    json!({"title": "foxglove.FrameTransform",
        "description": "A transform between two reference frames in 3D space",
        "type": "object", "properties": {
        "timestamp": {"type": "object", "title": "time", "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}},
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": vec3,
        "rotation": {"title": "foxglove.Quaternion", "type": "object", "properties": {
            "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"},
            "w": {"type": "number"}}}}})
}

/// The JSON Schema of `foxglove.SceneUpdate`, with the fields this program fills (cubes) spelt
/// out and the other primitive arrays as arrays of objects (from `@foxglove/schemas`, MIT).
pub fn scene_update_schema() -> Value {
    let num = json!({"type": "number"});
    let vec3 = json!({"type": "object", "properties": {"x": num, "y": num, "z": num}});
    let quat = json!({"type": "object", "properties": {"x": num, "y": num, "z": num, "w": num}});
    let time = json!({"type": "object", "properties": {
        "sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}}});
    let objects = json!({"type": "array", "items": {"type": "object"}});
    json!({"title": "foxglove.SceneUpdate", "type": "object", "properties": {
        "deletions": objects,
        "entities": {"type": "array", "items": {"type": "object", "properties": {
            "timestamp": time, "frame_id": {"type": "string"}, "id": {"type": "string"},
            "lifetime": time, "frame_locked": {"type": "boolean"},
            "metadata": objects, "arrows": objects, "spheres": objects, "cylinders": objects,
            "lines": objects, "triangles": objects, "texts": objects, "models": objects,
            "cubes": {"type": "array", "items": {"type": "object", "properties": {
                "pose": {"type": "object", "properties": {"position": vec3, "orientation": quat}},
                "size": vec3,
                "color": {"type": "object", "properties": {"r": num, "g": num, "b": num, "a": num}}}}}}}}}})
}

/// What a simulation log carries besides the system's topics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RecorderOptions {
    /// A `/gust` topic with the gust velocity.
    pub gust: bool,
    /// A `/<prefix>/aero_states` topic with every aerodynamic state (`None`: only when there
    /// are at most [`AERO_STATES_LOGGED`] of them, so that large models' logs stay lean).
    pub aero_states: Option<bool>,
}

/// Aerodynamic states logged by default (a 2-DOF section with 8 lags has 16).
pub const AERO_STATES_LOGGED: usize = 32;

/// One topic's message template: the JSON written for each sample from the outputs.
struct TopicWriter {
    channel: u16,
    kind: TopicKind,
}

enum TopicKind {
    /// `,"name":` prefixes and the output index of each field.
    Fields(Vec<(Vec<u8>, usize)>),
    /// The `"names":[...]` fragment, then `,"key":` prefixes with their output indices.
    Arrays {
        names: Vec<u8>,
        arrays: Vec<(Vec<u8>, Vec<usize>)>,
    },
}

fn json_key(name: &str) -> Vec<u8> {
    let mut v = b",".to_vec();
    v.extend(serde_json::to_vec(name).unwrap_or_default());
    v.push(b':');
    v
}

fn push_number(buf: &mut Vec<u8>, x: f64) {
    // Non-finite numbers never reach a recorder (the simulation stops first); a finite f64
    // always serializes.
    let _ = serde_json::to_writer(&mut *buf, &x);
}

/// The JSON Schema of a topic, generated from the same layout the messages are written from,
/// so that they cannot disagree.
pub fn topic_schema(schema: &str, layout: &TopicLayout) -> Value {
    let num = json!({"type": "number"});
    let mut props = serde_json::Map::new();
    props.insert("t".into(), num.clone());
    let mut required = vec!["t".to_string()];
    match layout {
        TopicLayout::Fields(f) => {
            for (name, _) in f {
                props.insert(name.clone(), num.clone());
                required.push(name.clone());
            }
        }
        TopicLayout::Arrays { arrays, .. } => {
            props.insert(
                "names".into(),
                json!({"type": "array", "items": {"type": "string"}}),
            );
            required.push("names".into());
            for (key, _) in arrays {
                props.insert(key.clone(), json!({"type": "array", "items": num}));
                required.push(key.clone());
            }
        }
    }
    json!({"title": schema, "type": "object", "properties": props, "required": required})
}

/// Records a simulation to MCAP: the system's topics (`/section/state`, `/modal/state`, ...,
/// from its I/O maps), `/<prefix>/aero_states` `{t, x: [...]}`, `/gust` `{t, w}` (gust runs),
/// and for a section `/tf` (`foxglove.FrameTransform` world → section: plunge as −z, pitch
/// nose-up about the span axis) with one `/scene` (`foxglove.SceneUpdate`, a flat plate of the
/// chord locked to the `section` frame).
pub struct McapRecorder {
    log: McapLog,
    topics: Vec<TopicWriter>,
    aero: Option<(u16, usize, usize)>,
    gust: Option<u16>,
    tf: Option<u16>,
    buf: Vec<u8>,
}

#[derive(serde::Serialize)]
struct Time {
    sec: u64,
    nsec: u64,
}

impl Time {
    fn of(t_s: f64) -> Self {
        let ns = (t_s * 1e9).round().max(0.0) as u64;
        Self {
            sec: ns / 1_000_000_000,
            nsec: ns % 1_000_000_000,
        }
    }
}

#[derive(serde::Serialize)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(serde::Serialize)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(serde::Serialize)]
struct FrameTransform {
    timestamp: Time,
    parent_frame_id: &'static str,
    child_frame_id: &'static str,
    translation: Vector3,
    rotation: Quaternion,
}

#[derive(serde::Serialize)]
struct AeroMsg<'a> {
    t: f64,
    x: &'a [f64],
}

#[derive(serde::Serialize)]
struct GustMsg {
    t: f64,
    w: f64,
}

impl McapRecorder {
    /// Opens the log with the given metadata and attachments, adds the channels of `system`
    /// (its outputs as `ss` orders them) and, for a section, writes the scene at t = 0.
    pub fn create(
        path: &Path,
        metadata: &[(&str, BTreeMap<String, String>)],
        attachments: &[(&str, &str, Vec<u8>)],
        system: &AeroelasticSystem,
        ss: &StateSpace,
        options: RecorderOptions,
    ) -> Result<Self, LogError> {
        let mut log = McapLog::create(path, metadata, attachments)?;
        let mut topics = Vec::new();
        for t in system.io().topics() {
            let channel = log.channel(&t.topic, &t.schema, &topic_schema(&t.schema, &t.layout))?;
            let kind = match &t.layout {
                TopicLayout::Fields(f) => {
                    TopicKind::Fields(f.iter().map(|(n, i)| (json_key(n), *i)).collect())
                }
                TopicLayout::Arrays { names, arrays } => {
                    let mut frag = b",\"names\":".to_vec();
                    frag.extend(serde_json::to_vec(names).unwrap_or_default());
                    TopicKind::Arrays {
                        names: frag,
                        arrays: arrays
                            .iter()
                            .map(|(k, ix)| (json_key(k), ix.clone()))
                            .collect(),
                    }
                }
            };
            topics.push(TopicWriter { channel, kind });
        }
        let na = ss.aero_states() + ss.gust_states();
        let aero = if options.aero_states.unwrap_or(na <= AERO_STATES_LOGGED) {
            let id = log.channel(
                &format!("/{}/aero_states", system.prefix()),
                "fluttersim.AeroStates",
                &json!({"title": "fluttersim.AeroStates", "type": "object", "properties": {
                    "t": {"type": "number"}, "x": {"type": "array", "items": {"type": "number"}}},
                    "required": ["t", "x"]}),
            )?;
            Some((id, 2 * ss.dof(), na))
        } else {
            None
        };
        let gust = if options.gust {
            Some(log.channel(
                "/gust",
                "fluttersim.Gust",
                &number_schema("fluttersim.Gust", &["t", "w"]),
            )?)
        } else {
            None
        };
        let mut tf = None;
        if let Visual::Section { semichord: b, a } = system.visual() {
            tf = Some(log.channel("/tf", "foxglove.FrameTransform", &frame_transform_schema())?);
            let scene = log.channel("/scene", "foxglove.SceneUpdate", &scene_update_schema())?;
            let plate = json!({"deletions": [], "entities": [{
                "timestamp": {"sec": 0, "nsec": 0}, "frame_id": "section", "id": "chord",
                "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": true, "metadata": [],
                "arrows": [], "spheres": [], "cylinders": [], "lines": [], "triangles": [],
                "texts": [], "models": [],
                "cubes": [{"pose": {"position": {"x": a * b, "y": 0.0, "z": 0.0},
                                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                           "size": {"x": 2.0 * b, "y": 4.0 * b, "z": 0.04 * b},
                           "color": {"r": 0.2, "g": 0.5, "b": 0.9, "a": 0.9}}]}]});
            log.write(scene, 0.0, &plate)?;
        }
        Ok(Self {
            log,
            topics,
            aero,
            gust,
            tf,
            buf: Vec::with_capacity(512),
        })
    }

    fn put<T: serde::Serialize>(
        &mut self,
        channel: u16,
        t_s: f64,
        msg: &T,
    ) -> Result<(), LogError> {
        self.buf.clear();
        // Plain structs of numbers and strings always serialize.
        let _ = serde_json::to_writer(&mut self.buf, msg);
        let bytes = std::mem::take(&mut self.buf);
        let r = self.log.write_bytes(channel, t_s, &bytes);
        self.buf = bytes;
        r
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.log.messages()
    }

    /// Finishes the file (summary, footer, rename).
    pub fn finish(self) -> Result<LogSummary, LogError> {
        self.log.finish()
    }
}

impl crate::sim::Recorder for McapRecorder {
    /// Writes one sample; refuses non-finite numbers (the simulation stops before them).
    fn record(&mut self, s: &crate::sim::Sample) -> Result<(), LogError> {
        let t = s.t_s;
        let y = s.outputs;
        if let Some(i) = y.iter().chain(s.state).position(|v| !v.is_finite()) {
            return Err(LogError::NonFinite {
                topic: "outputs".into(),
                t_s: t,
                field: format!("value {i}"),
            });
        }
        for k in 0..self.topics.len() {
            let mut buf = std::mem::take(&mut self.buf);
            buf.clear();
            buf.extend_from_slice(b"{\"t\":");
            push_number(&mut buf, t);
            match &self.topics[k].kind {
                TopicKind::Fields(fields) => {
                    for (key, i) in fields {
                        buf.extend_from_slice(key);
                        push_number(&mut buf, y[*i]);
                    }
                }
                TopicKind::Arrays { names, arrays } => {
                    buf.extend_from_slice(names);
                    for (key, ix) in arrays {
                        buf.extend_from_slice(key);
                        buf.push(b'[');
                        for (j, i) in ix.iter().enumerate() {
                            if j > 0 {
                                buf.push(b',');
                            }
                            push_number(&mut buf, y[*i]);
                        }
                        buf.push(b']');
                    }
                }
            }
            buf.push(b'}');
            let r = self.log.write_bytes(self.topics[k].channel, t, &buf);
            self.buf = buf;
            r?;
        }
        if let Some((id, from, len)) = self.aero {
            self.put(
                id,
                t,
                &AeroMsg {
                    t,
                    x: &s.state[from..from + len],
                },
            )?;
        }
        if let Some(id) = self.gust {
            self.put(
                id,
                t,
                &GustMsg {
                    t,
                    w: s.gust_m_s.unwrap_or(0.0),
                },
            )?;
        }
        if let Some(id) = self.tf {
            let half = -0.5 * y[1]; // nose-up θ is a rotation of −θ about +y (x forward, z up)
            let frame = FrameTransform {
                timestamp: Time::of(t),
                parent_frame_id: "world",
                child_frame_id: "section",
                translation: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: -y[0],
                },
                rotation: Quaternion {
                    x: 0.0,
                    y: half.sin(),
                    z: 0.0,
                    w: half.cos(),
                },
            };
            self.put(id, t, &frame)?;
        }
        Ok(())
    }
}
