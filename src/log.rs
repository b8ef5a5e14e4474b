//! Output files: MCAP logs for Foxglove, and atomic writes of other outputs.
//!
//! Every file is written under a temporary name in the destination directory and renamed when
//! complete, so an interrupted or failed run never leaves a broken file under the final name.
//! MCAP specifics (what Foxglove and the `mcap` readers expect): zstd (level 1) chunks of 1 MiB, metadata and
//! attachments written before the first schema, `finish()` called explicitly, times in
//! nanoseconds from t = 0, no `null` in number fields.
//!
//! Two kinds of channel, and no schema written by hand:
//! - Foxglove's own messages (`foxglove.FrameTransform`, `foxglove.SceneUpdate`) are the types
//!   of the Foxglove SDK crate, protobuf-encoded with their **official descriptors**
//!   ([`McapLog::foxglove_channel`]).
//! - fluttersim's topics are JSON, with JSON Schemas **generated from the Rust types** that are
//!   serialized ([`McapLog::json_channel`], `schemars`), or, for the per-model output topics,
//!   from the same layout the messages are written from ([`topic_schema`]). Every schema keeps
//!   to what Foxglove's JSON-Schema parser reads: every object has `properties`, no `$ref`, no
//!   union types, no arrays of arrays ([`foxglove_schema_problems`] checks it).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use foxglove::schemas::{FrameTransform, SceneUpdate};
use foxglove::Encode;
use schemars::JsonSchema;
use serde::Serialize;
use serde_json::{json, Value};

use crate::error::LogError;
use crate::scene;
use crate::stability::{DivergencePoint, FlutterModeShape, FlutterPoint, ModeTable};
use crate::statespace::StateSpace;
use crate::system::{AeroelasticSystem, SignalKind, Visual, WingVisual};

pub(crate) use crate::files::{persist, temporary_sibling};
pub use crate::files::{write_atomically, VERSION};

pub mod layout;
pub mod topics;

pub use topics::{Topic, TopicLayout};

/// What a log records of the model it was made from (the model file's name, path and text),
/// as plain data: the output layer does not know the file format.
#[derive(Debug, Clone, Copy)]
pub struct ModelInfo<'a> {
    pub name: &'a str,
    pub path: &'a Path,
    pub json: &'a str,
}

/// Summary of a finished log.
#[derive(Debug, Clone, PartialEq)]
pub struct LogSummary {
    pub path: PathBuf,
    pub messages: u64,
    /// The topics that received at least one message, sorted (what a layout may show:
    /// [`layout::Template::cut`]).
    pub topics: Vec<String>,
}

/// An MCAP file being written. Dropped without [`McapLog::finish`], it removes its temporary
/// file and leaves nothing under the final name.
pub struct McapLog {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    /// The temporary file (deleted on drop unless persisted by `finish`).
    tmp: Option<tempfile::TempPath>,
    path: PathBuf,
    sequence: u32,
    messages: u64,
    last_time_ns: u64,
    topics: BTreeMap<u16, String>,
    /// The channels that received a message.
    used: std::collections::BTreeSet<u16>,
}

impl McapLog {
    /// Creates the log; `metadata` records and `attachments` (name, media type, bytes) are
    /// written first, before any schema (so no empty chunk stretches the timeline to 0).
    pub fn create(
        path: &Path,
        metadata: &[(&str, BTreeMap<String, String>)],
        attachments: &[(&str, &str, Vec<u8>)],
    ) -> Result<Self, LogError> {
        let (file, tmp) = temporary_sibling(path)?;
        let mcap_err = |source| LogError::Mcap {
            path: path.to_path_buf(),
            source,
        };
        let mut log = Self {
            writer: None,
            tmp: Some(tmp),
            path: path.to_path_buf(),
            sequence: 0,
            messages: 0,
            last_time_ns: 0,
            topics: BTreeMap::new(),
            used: Default::default(),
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

    /// The writer: present from `create` until `finish`, which consumes the log, so `None`
    /// cannot be observed through the public API; it is still an error, not a panic.
    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, LogError> {
        let path = self.path.clone();
        self.writer.as_mut().ok_or_else(|| finished(path))
    }

    /// Adds a JSON channel with a JSON-Schema schema; returns its id. The schema must keep to
    /// Foxglove's parser ([`foxglove_schema_problems`]): a schema it cannot read is an error
    /// here, not a channel Foxglove silently drops.
    pub fn channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &Value,
    ) -> Result<u16, LogError> {
        if let Some(problem) = foxglove_schema_problems(schema).into_iter().next() {
            return Err(LogError::Schema {
                topic: topic.to_string(),
                problem,
            });
        }
        let bytes = serde_json::to_vec(schema).unwrap_or_default();
        self.add_channel(topic, schema_name, "jsonschema", &bytes, "json")
    }

    /// Adds a JSON channel whose schema is generated from the message type `T`.
    pub fn json_channel<T: JsonSchema>(&mut self, topic: &str) -> Result<u16, LogError> {
        let schema = json_schema_of::<T>();
        let name = schema["title"].as_str().unwrap_or(topic).to_string();
        self.channel(topic, &name, &schema)
    }

    /// Adds a channel of one of Foxglove's own message types, with its official schema (the
    /// protobuf descriptor the Foxglove SDK ships).
    pub fn foxglove_channel<T: Encode>(&mut self, topic: &str) -> Result<u16, LogError> {
        let schema = T::get_schema().ok_or_else(|| LogError::Schema {
            topic: topic.to_string(),
            problem: format!("{} has no schema", std::any::type_name::<T>()),
        })?;
        let encoding = T::get_message_encoding();
        self.add_channel(
            topic,
            &schema.name,
            &schema.encoding,
            &schema.data,
            &encoding,
        )
    }

    fn add_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_encoding: &str,
        schema: &[u8],
        message_encoding: &str,
    ) -> Result<u16, LogError> {
        let path = self.path.clone();
        let mcap_err = |source| LogError::Mcap {
            path: path.clone(),
            source,
        };
        let sid = self
            .writer()?
            .add_schema(schema_name, schema_encoding, schema)
            .map_err(mcap_err)?;
        let cid = self
            .writer()?
            .add_channel(sid, topic, message_encoding, &BTreeMap::new())
            .map_err(mcap_err)?;
        self.topics.insert(cid, topic.to_string());
        Ok(cid)
    }

    /// Writes one message of a Foxglove type on a [`McapLog::foxglove_channel`].
    pub fn write_foxglove<T: Encode>(
        &mut self,
        channel: u16,
        t_s: f64,
        message: &T,
    ) -> Result<(), LogError> {
        let mut buf = Vec::with_capacity(message.encoded_len().unwrap_or(256));
        message.encode(&mut buf).map_err(|e| LogError::Schema {
            topic: self.topics.get(&channel).cloned().unwrap_or_default(),
            problem: format!("cannot encode the message: {e}"),
        })?;
        self.write_bytes(channel, t_s, &buf)
    }

    /// Writes one serializable message on a JSON channel (refusing non-finite numbers).
    pub fn write_json<T: Serialize>(
        &mut self,
        channel: u16,
        t_s: f64,
        message: &T,
    ) -> Result<(), LogError> {
        let value = serde_json::to_value(message).unwrap_or(Value::Null);
        self.write(channel, t_s, &value)
    }

    /// Writes one JSON message at time `t_s` (seconds from 0, non-decreasing).
    pub fn write(&mut self, channel: u16, t_s: f64, message: &Value) -> Result<(), LogError> {
        let topic = self.topics.get(&channel).cloned().unwrap_or_default();
        if let Some(field) = find_null(message, "") {
            return Err(LogError::NonFinite { topic, t_s, field });
        }
        let bytes = serde_json::to_vec(message).unwrap_or_default();
        self.write_bytes(channel, t_s, &bytes)
    }

    /// Writes one pre-encoded message (for JSON channels the caller guarantees a JSON object
    /// with no non-finite number); times as in [`McapLog::write`].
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
        self.writer()?
            .write_to_known_channel(&header, bytes)
            .map_err(|source| LogError::Mcap { path, source })?;
        self.messages += 1;
        self.used.insert(channel);
        Ok(())
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Writes the summary and footer, syncs, and renames to the final name.
    pub fn finish(mut self) -> Result<LogSummary, LogError> {
        let path = self.path.clone();
        let mut writer = self.writer.take().ok_or_else(|| finished(path.clone()))?;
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
        drop(file);
        let tmp = self.tmp.take().ok_or_else(|| finished(path.clone()))?;
        persist(tmp, &path)?;
        let mut topics: Vec<String> = self
            .used
            .iter()
            .filter_map(|c| self.topics.get(c).cloned())
            .collect();
        topics.sort();
        topics.dedup();
        Ok(LogSummary {
            path,
            messages: self.messages,
            topics,
        })
    }
}

/// The error of a log used after `finish` (unreachable through the public API).
fn finished(path: PathBuf) -> LogError {
    LogError::Io {
        path,
        source: std::io::Error::other("the log is already finished"),
    }
}

impl Drop for McapLog {
    fn drop(&mut self) {
        // Unfinished: the writer's own drop finishes into the temporary file, which is then
        // deleted (dropping its TempPath).
        drop(self.writer.take());
        drop(self.tmp.take());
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

/// The JSON Schema of `T` as Foxglove reads it: draft 2020-12 with every subschema inlined (no
/// `$ref`, which Foxglove's parser does not follow), titled by `#[schemars(title)]`.
pub fn json_schema_of<T: JsonSchema>() -> Value {
    let generator = schemars::generate::SchemaSettings::draft2020_12()
        .with(|s| s.inline_subschemas = true)
        .into_generator();
    let schema = generator.into_root_schema_for::<T>();
    let mut v = serde_json::to_value(&schema).unwrap_or(Value::Null);
    if let Value::Object(o) = &mut v {
        o.remove("$schema");
    }
    v
}

/// What Foxglove's JSON-Schema parser (`parseJsonSchema` of its open-source app and of
/// Lichtblick) cannot read in `schema`, one problem per entry with its path: an object without
/// `properties` (the parser walks them and throws, and the channel is dropped), a `$ref`, a
/// union of types (`["number", "null"]`, `anyOf`, `oneOf`), an array without `items` or of
/// arrays.
pub fn foxglove_schema_problems(schema: &Value) -> Vec<String> {
    fn walk(v: &Value, at: &str, out: &mut Vec<String>) {
        let Value::Object(o) = v else {
            out.push(format!("{at}: a schema must be an object"));
            return;
        };
        for key in ["$ref", "anyOf", "oneOf", "allOf"] {
            if o.contains_key(key) {
                out.push(format!(
                    "{at}: `{key}` (Foxglove reads plain, inlined types only)"
                ));
            }
        }
        match o.get("type") {
            Some(Value::String(t)) if t == "object" => match o.get("properties") {
                Some(Value::Object(props)) => {
                    for (k, p) in props {
                        walk(p, &format!("{at}.{k}"), out);
                    }
                }
                _ => out.push(format!("{at}: an object without `properties`")),
            },
            Some(Value::String(t)) if t == "array" => match o.get("items") {
                Some(items) => {
                    if items.get("type").and_then(Value::as_str) == Some("array") {
                        out.push(format!("{at}: an array of arrays"));
                    }
                    walk(items, &format!("{at}[]"), out);
                }
                None => out.push(format!("{at}: an array without `items`")),
            },
            Some(Value::String(_)) => {}
            Some(other) => out.push(format!("{at}: type {other} (one type per field)")),
            None => out.push(format!("{at}: no `type`")),
        }
    }
    let mut out = Vec::new();
    walk(schema, "$", &mut out);
    out
}

/// The common metadata of every log: program version, model name and file.
pub fn common_metadata(
    model: &ModelInfo,
    settings: BTreeMap<String, String>,
) -> Vec<(&'static str, BTreeMap<String, String>)> {
    let mut program = BTreeMap::new();
    program.insert("name".to_string(), "fluttersim".to_string());
    program.insert("version".to_string(), VERSION.to_string());
    let mut m = BTreeMap::new();
    m.insert("name".to_string(), model.name.to_string());
    m.insert("path".to_string(), model.path.display().to_string());
    m.insert("json".to_string(), model.json.to_string());
    vec![("program", program), ("model", m), ("settings", settings)]
}

/// One mode at one speed of `/flutter/modes`.
#[derive(Serialize, JsonSchema)]
struct ModeMsg<'a> {
    /// The wind-off mode the branch continues from.
    name: &'a str,
    /// Frequency |Im λ| (rad/s, or the model's frequency unit).
    frequency: f64,
    /// The same in Hz (cycles per unit time).
    frequency_hz: f64,
    /// Damping ratio ζ = −Re λ/|λ|.
    damping: f64,
    /// Nastran's structural damping g = 2ζ.
    g: f64,
    /// Re λ.
    re: f64,
    /// Im λ.
    im: f64,
}

/// `/flutter/modes`: every mode at one airspeed.
#[derive(Serialize, JsonSchema)]
#[schemars(title = "fluttersim.FlutterModes")]
struct ModesMsg<'a> {
    /// Airspeed (model units).
    speed: f64,
    modes: Vec<ModeMsg<'a>>,
}

/// A stability boundary of the sweep.
#[derive(Serialize, JsonSchema)]
struct CrossingMsg<'a> {
    /// `flutter` (an oscillatory mode's damping crosses zero) or `divergence` (a static root).
    kind: &'a str,
    /// Airspeed (model units).
    speed: f64,
    /// Frequency at the crossing (0 for divergence).
    frequency: f64,
    /// Reduced frequency k = ωb/U (0 for divergence).
    reduced_frequency: f64,
    /// The mode that crosses (`static` for divergence).
    mode: &'a str,
    /// `unstable` (damping becomes negative with increasing speed), `stable`, or `unknown`.
    onset: &'a str,
}

/// `/flutter/crossings`: every flutter and divergence speed found, in order of speed.
#[derive(Serialize, JsonSchema)]
#[schemars(title = "fluttersim.FlutterCrossings")]
struct CrossingsMsg<'a> {
    crossings: Vec<CrossingMsg<'a>>,
}

/// What a stability sweep log holds.
#[derive(Debug, Clone, Copy)]
pub struct SweepLog<'a> {
    /// `statespace` or `pk`.
    pub method: &'a str,
    pub table: &'a ModeTable,
    pub flutter: &'a [FlutterPoint],
    pub divergence: &'a [DivergencePoint],
    /// Flutter modes to animate in `/flutter/mode_shape` (models with a wing visual).
    pub shapes: &'a [FlutterModeShape],
}

/// Frames per period of an animated flutter mode, and periods shown.
pub const MODE_FRAMES_PER_PERIOD: usize = 48;
/// Periods of each animated flutter mode.
pub const MODE_PERIODS: usize = 3;

/// Writes a stability sweep: one `/flutter/crossings` message at log time 0, one
/// `/flutter/modes` message per speed with the log time equal to the speed in model units (so
/// Foxglove's timeline, and a Plot against log time, read airspeed), and for a wing each flutter mode animated in
/// `/flutter/mode_shape` (`foxglove.SceneUpdate`) after that: [`MODE_PERIODS`] periods of
/// `Re(ψ e^{iωt})`, one period per second of log time.
pub fn write_sweep_mcap(
    path: &Path,
    model: &ModelInfo,
    system: &AeroelasticSystem,
    sweep: &SweepLog,
) -> Result<LogSummary, LogError> {
    let table = sweep.table;
    let mut settings = BTreeMap::new();
    settings.insert("method".to_string(), sweep.method.to_string());
    settings.insert(
        "log_time".to_string(),
        "airspeed in model units, as seconds; then the flutter mode animations, one period per second".to_string(),
    );
    let mut log = McapLog::create(path, &common_metadata(model, settings), &[])?;
    let modes = log.json_channel::<ModesMsg>("/flutter/modes")?;
    let crossings = log.json_channel::<CrossingsMsg>("/flutter/crossings")?;
    // At log time 0, so that the log starts at airspeed 0 and a Plot against log time (elapsed
    // from the first message) reads the airspeed itself.
    log.write_json(
        crossings,
        0.0,
        &CrossingsMsg {
            crossings: crossing_messages(sweep),
        },
    )?;
    write_modes(&mut log, modes, table)?;
    let last = table.speeds.last().copied().unwrap_or(0.0);
    if let (Visual::Wing(v), false) = (system.visual(), sweep.shapes.is_empty()) {
        write_mode_shapes(&mut log, v, sweep.shapes, last)?;
    }
    log.finish()
}

/// The sweep's flutter and divergence points, by speed.
fn crossing_messages<'a>(sweep: &SweepLog<'a>) -> Vec<CrossingMsg<'a>> {
    let mut all: Vec<CrossingMsg> = sweep
        .flutter
        .iter()
        .map(|p| CrossingMsg {
            kind: "flutter",
            speed: p.speed,
            frequency: p.frequency,
            reduced_frequency: p.reduced_frequency,
            mode: &p.mode,
            onset: match p.onset {
                Some(true) => "unstable",
                Some(false) => "stable",
                None => "unknown",
            },
        })
        .chain(sweep.divergence.iter().map(|d| CrossingMsg {
            kind: "divergence",
            speed: d.speed,
            frequency: 0.0,
            reduced_frequency: 0.0,
            mode: "static",
            onset: "unknown",
        }))
        .collect();
    all.sort_by(|a, b| a.speed.total_cmp(&b.speed));
    all
}

/// One `/flutter/modes` message per speed of `table`, at the speed as log time.
fn write_modes(log: &mut McapLog, channel: u16, table: &ModeTable) -> Result<(), LogError> {
    for (i, &u) in table.speeds.iter().enumerate() {
        let ms = (0..table.names.len())
            .map(|j| {
                let l = table.eigenvalues[i][j];
                let frequency = table.frequency(i, j);
                ModeMsg {
                    name: &table.names[j],
                    frequency,
                    frequency_hz: frequency / std::f64::consts::TAU,
                    damping: table.damping(i, j),
                    g: 2.0 * table.damping(i, j),
                    re: l.re,
                    im: l.im,
                }
            })
            .collect();
        log.write_json(
            channel,
            u,
            &ModesMsg {
                speed: u,
                modes: ms,
            },
        )?;
    }
    Ok(())
}

/// Each flutter mode of `shapes` animated on the wing `v` in `/flutter/mode_shape`, from log
/// time `start` on.
fn write_mode_shapes(
    log: &mut McapLog,
    v: &WingVisual,
    shapes: &[FlutterModeShape],
    start: f64,
) -> Result<(), LogError> {
    let channel = log.foxglove_channel::<SceneUpdate>("/flutter/mode_shape")?;
    let span = v.stations.last().copied().unwrap_or(1.0);
    let mut t = start;
    for m in shapes {
        let unit = scene::normalised_mode(v, &m.shape);
        let frames = MODE_FRAMES_PER_PERIOD * MODE_PERIODS;
        for f in 0..=frames {
            let phase = std::f64::consts::TAU * f as f64 / MODE_FRAMES_PER_PERIOD as f64;
            let q = scene::mode_at_phase(&unit, phase);
            // The unit shape drawn at a tenth of the span, as simulate's view scale does.
            let scale = scene::VIEW_FRACTION * span;
            let mut update = scene::wing_scene(v, &q, scale, t, "flutter_mode");
            if let Some(label) = update.entities[0].texts.first_mut() {
                label.text = format!(
                    "{} flutter at U = {:.4}, {:.3} rad/s (shape normalised)",
                    m.point.mode, m.point.speed, m.point.frequency
                );
            }
            log.write_foxglove(channel, t, &update)?;
            t += 1.0 / MODE_FRAMES_PER_PERIOD as f64;
        }
    }
    Ok(())
}

/// What a simulation log carries besides the system's topics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RecorderOptions {
    /// A `/gust` topic with the gust velocity.
    pub gust: bool,
    /// A `/<prefix>/aero_states` topic with every aerodynamic state (`None`: only when there
    /// are at most [`AERO_STATES_LOGGED`] of them, so that large models' logs stay lean).
    pub aero_states: Option<bool>,
    /// The view scale of a wing's deformation in `/scene` (`None`: 1); see [`scene::view_scale`].
    pub view_scale: Option<f64>,
    /// Write every `log_every`-th sample of the run (0 and 1: every sample), and always the
    /// last one: the samples written are the run's own, unchanged (no interpolation, no
    /// filter). A wing's `/scene` frames are drawn from the samples written,
    /// one frame per [`SCENE_DT_S`] of simulated time at most.
    pub log_every: u64,
}

/// Aerodynamic states logged by default: a 2-DOF section with 8 lags has 16. Goland's 8-mode
/// wing with 4 lags has 32, which were 38 % of its log's bytes (5 s at 130 m/s: 4.3 of 11.3 MB
/// of JSON before compression), and are not logged unless asked for.
pub const AERO_STATES_LOGGED: usize = 16;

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

impl TopicKind {
    /// The message at time `t` over the outputs `y`, into `buf` (cleared first).
    fn encode(&self, buf: &mut Vec<u8>, t: f64, y: &[f64]) {
        buf.clear();
        buf.extend_from_slice(b"{\"t\":");
        push_number(buf, t);
        match self {
            TopicKind::Fields(fields) => {
                for (key, i) in fields {
                    buf.extend_from_slice(key);
                    push_number(buf, y[*i]);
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
                        push_number(buf, y[*i]);
                    }
                    buf.push(b']');
                }
            }
        }
        buf.push(b'}');
    }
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
    /// A section's flap (semichord, elastic axis, hinge): its frame on `/tf` too.
    flap: Option<(f64, f64, f64)>,
    wing: Option<WingScene>,
    /// The fields of `/<prefix>/control` as `topic.field`, for the summary.
    control_fields: Vec<String>,
    buf: Vec<u8>,
    /// [`RecorderOptions::log_every`] (at least 1).
    every: u64,
    /// Samples received so far.
    received: u64,
    /// The last sample received when it was not written (written by [`McapRecorder::finish`],
    /// so that the log ends where the run ended).
    pending: Option<OwnedSample>,
}

/// The channels of the system's topics ([`topics::topics`]) and their message templates.
fn output_topics(
    log: &mut McapLog,
    system: &AeroelasticSystem,
) -> Result<Vec<TopicWriter>, LogError> {
    let mut writers = Vec::new();
    for t in topics::topics(system) {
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
        writers.push(TopicWriter { channel, kind });
    }
    Ok(writers)
}

/// Outputs the system's maps do not name (a closed loop's actuator positions) go to one topic
/// of their own, `/<prefix>/control`: its writer (if there are any) and its fields as
/// `topic.field`.
fn control_topic(
    log: &mut McapLog,
    system: &AeroelasticSystem,
    ss: &StateSpace,
) -> Result<(Option<TopicWriter>, Vec<String>), LogError> {
    let fields: Vec<(String, usize)> = ss
        .outputs()
        .iter()
        .enumerate()
        .filter(|(_, s)| s.kind == SignalKind::Other)
        .map(|(i, s)| (s.name.clone(), i))
        .collect();
    if fields.is_empty() {
        return Ok((None, Vec::new()));
    }
    let prefix = topics::prefix(system);
    let layout = TopicLayout::Fields(fields.clone());
    let schema = "fluttersim.Control";
    let channel = log.channel(
        &format!("/{prefix}/control"),
        schema,
        &topic_schema(schema, &layout),
    )?;
    let kind = TopicKind::Fields(fields.iter().map(|(n, i)| (json_key(n), *i)).collect());
    let names = fields
        .iter()
        .map(|(n, _)| format!("/{prefix}/control.{n}"))
        .collect();
    Ok((Some(TopicWriter { channel, kind }), names))
}

/// The drawings of a simulation log: a section's `/tf` (and its flap's frame) with its plate
/// written at t = 0 on `/scene`, or a wing's `/scene` drawn while the run streams.
#[derive(Default)]
struct Drawing {
    tf: Option<u16>,
    flap: Option<(f64, f64, f64)>,
    wing: Option<WingScene>,
}

impl Drawing {
    fn create(
        log: &mut McapLog,
        system: &AeroelasticSystem,
        options: RecorderOptions,
    ) -> Result<Self, LogError> {
        let mut d = Self::default();
        match system.visual() {
            Visual::Section {
                semichord,
                a,
                hinge,
            } => {
                d.tf = Some(log.foxglove_channel::<FrameTransform>("/tf")?);
                d.flap = hinge.map(|c| (*semichord, *a, c));
                let scene = log.foxglove_channel::<SceneUpdate>("/scene")?;
                let plate = match hinge {
                    Some(c) => scene::flapped_plate(*semichord, *a, *c),
                    None => scene::section_plate(*semichord, *a),
                };
                log.write_foxglove(scene, 0.0, &plate)?;
            }
            Visual::Wing(v) => {
                let n = v.deflection.ncols();
                let o = system.io().output_map();
                let from_outputs = o.nrows() >= n
                    && o.ncols() == n
                    && o.rows(0, n) == nalgebra::DMatrix::<f64>::identity(n, n);
                d.wing = Some(WingScene {
                    from_outputs,
                    channel: log.foxglove_channel::<SceneUpdate>("/scene")?,
                    visual: v.clone(),
                    scale: options.view_scale.unwrap_or(1.0),
                    next_t_s: 0.0,
                });
            }
            _ => {}
        }
        Ok(d)
    }
}

/// A copy of a [`crate::sim::Sample`] held until the run ends.
struct OwnedSample {
    t_s: f64,
    state: Vec<f64>,
    outputs: Vec<f64>,
    gust_m_s: Option<f64>,
}

/// `/<prefix>/aero_states`: every aerodynamic (lag and gust) state.
#[derive(Serialize, JsonSchema)]
#[schemars(title = "fluttersim.AeroStates")]
struct AeroMsg<'a> {
    /// Time (s).
    t: f64,
    /// The states, in the order of the state space's `state_names` after the coordinates and rates.
    x: &'a [f64],
}

/// `/gust`: the vertical gust velocity at the reference point.
#[derive(Serialize, JsonSchema)]
#[schemars(title = "fluttersim.Gust")]
struct GustMsg {
    /// Time (s).
    t: f64,
    /// Gust velocity (model units, up).
    w: f64,
}

/// Simulated time between two frames of the wing's `/scene` (200 frames per simulated second:
/// 17 per cycle of Goland's 71.6 rad/s torsion1 at 130 m/s; a 5 s run writes 1000, 1.2 MB of
/// its log; at 2 ms it wrote 2500).
pub const SCENE_DT_S: f64 = 5e-3;

/// The deformed wing drawn into `/scene` while a run streams.
struct WingScene {
    channel: u16,
    visual: WingVisual,
    scale: f64,
    next_t_s: f64,
    /// The coordinates are the first outputs (a wing's maps put them there), so the scene can
    /// be drawn from the outputs alone (as `frf` records them); otherwise from the state.
    from_outputs: bool,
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
        let mut writers = output_topics(&mut log, system)?;
        let (control, control_fields) = control_topic(&mut log, system, ss)?;
        writers.extend(control);
        let na = ss.aero_states() + ss.gust_states();
        let aero = if options.aero_states.unwrap_or(na <= AERO_STATES_LOGGED) {
            let id =
                log.json_channel::<AeroMsg>(&format!("/{}/aero_states", topics::prefix(system)))?;
            Some((id, 2 * ss.dof(), na))
        } else {
            None
        };
        let gust = if options.gust {
            Some(log.json_channel::<GustMsg>("/gust")?)
        } else {
            None
        };
        let drawing = Drawing::create(&mut log, system, options)?;
        Ok(Self {
            log,
            topics: writers,
            aero,
            gust,
            tf: drawing.tf,
            flap: drawing.flap,
            wing: drawing.wing,
            control_fields,
            buf: Vec::with_capacity(512),
            every: options.log_every.max(1),
            received: 0,
            pending: None,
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

    /// Finishes the file (summary, footer, rename), after the run's last sample if
    /// [`RecorderOptions::log_every`] skipped it. The summary's topics list the fields of
    /// `/<prefix>/control` too (`/section/control.flap_command`), which depend on the run: a
    /// layout cut to the log keeps only the series it has ([`layout::cut`]).
    pub fn finish(mut self) -> Result<LogSummary, LogError> {
        if let Some(p) = self.pending.take() {
            self.write_sample(&crate::sim::Sample {
                t_s: p.t_s,
                state: &p.state,
                outputs: &p.outputs,
                gust_m_s: p.gust_m_s,
            })?;
        }
        let fields = std::mem::take(&mut self.control_fields);
        let mut summary = self.log.finish()?;
        let written = |f: &String| {
            f.split_once('.')
                .is_some_and(|(t, _)| summary.topics.iter().any(|w| w == t))
        };
        let fields: Vec<String> = fields.into_iter().filter(written).collect();
        summary.topics.extend(fields);
        summary.topics.sort();
        Ok(summary)
    }
}

impl crate::sim::Recorder for McapRecorder {
    /// Writes one sample (every [`RecorderOptions::log_every`]-th, and the last at
    /// [`McapRecorder::finish`]); refuses non-finite numbers (the simulation stops before them).
    fn record(&mut self, s: &crate::sim::Sample) -> Result<(), LogError> {
        let k = self.received;
        self.received += 1;
        if k.is_multiple_of(self.every) {
            self.pending = None;
            return self.write_sample(s);
        }
        if let Some(i) = s.outputs.iter().chain(s.state).position(|v| !v.is_finite()) {
            return Err(LogError::NonFinite {
                topic: "outputs".into(),
                t_s: s.t_s,
                field: format!("value {i}"),
            });
        }
        let p = self.pending.get_or_insert_with(|| OwnedSample {
            t_s: 0.0,
            state: Vec::with_capacity(s.state.len()),
            outputs: Vec::with_capacity(s.outputs.len()),
            gust_m_s: None,
        });
        p.t_s = s.t_s;
        p.state.clear();
        p.state.extend_from_slice(s.state);
        p.outputs.clear();
        p.outputs.extend_from_slice(s.outputs);
        p.gust_m_s = s.gust_m_s;
        Ok(())
    }
}

impl McapRecorder {
    fn write_sample(&mut self, s: &crate::sim::Sample) -> Result<(), LogError> {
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
            self.topics[k].kind.encode(&mut buf, t, y);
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
        self.write_drawings(s)
    }

    /// A section's frames on `/tf`; a wing's `/scene`, at most once per [`SCENE_DT_S`].
    fn write_drawings(&mut self, s: &crate::sim::Sample) -> Result<(), LogError> {
        let (t, y) = (s.t_s, s.outputs);
        if let Some(id) = self.tf {
            let frame = scene::section_transform(t, y[0], y[1]);
            self.log.write_foxglove(id, t, &frame)?;
            if let (Some((b, a, c)), Some(beta)) = (self.flap, y.get(2)) {
                let frame = scene::flap_transform(t, b, a, c, *beta);
                self.log.write_foxglove(id, t, &frame)?;
            }
        }
        if let Some(w) = &mut self.wing {
            let n = w.visual.deflection.ncols();
            let q = if w.from_outputs {
                y.get(..n)
            } else {
                crate::statespace::displacements(s.state, n)
            };
            if let (true, Some(q)) = (t >= w.next_t_s, q) {
                let update = scene::wing_scene(&w.visual, q, w.scale, t, "wing");
                self.log.write_foxglove(w.channel, t, &update)?;
                w.next_t_s = t + SCENE_DT_S * (1.0 - 1e-9);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Threads writing the same path at once each use their own temporary file: the result is
    /// one of the writes, whole, and no temporary file is left behind.
    #[test]
    fn concurrent_atomic_writes_do_not_collide() {
        let dir = std::env::temp_dir().join(format!("fluttersim-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("out.txt");
        let contents: Vec<String> = (0..8).map(|i| format!("{i}").repeat(100_000)).collect();
        std::thread::scope(|s| {
            for c in &contents {
                let path = &path;
                s.spawn(move || write_atomically(path, c.as_bytes()).unwrap());
            }
        });
        let got = std::fs::read_to_string(&path).unwrap();
        assert!(contents.contains(&got));
        let left: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
        assert_eq!(left.len(), 1, "{left:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The schema that made Foxglove drop `/scene` (issue 13): arrays of bare objects.
    #[test]
    fn objects_without_properties_are_found() {
        let bad = json!({"type": "object", "properties": {
            "entities": {"type": "array", "items": {"type": "object", "properties": {
                "arrows": {"type": "array", "items": {"type": "object"}}}}}}});
        let p = foxglove_schema_problems(&bad);
        assert_eq!(
            p,
            vec!["$.entities[].arrows[]: an object without `properties`"]
        );
    }

    #[test]
    fn unions_references_and_nested_arrays_are_found() {
        let bad = json!({"type": "object", "properties": {
            "a": {"type": ["number", "null"]},
            "b": {"$ref": "#/$defs/B", "type": "object", "properties": {}},
            "c": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}},
            "d": {"anyOf": [{"type": "number"}, {"type": "string"}], "type": "number"},
            "e": {"type": "array"},
            "f": {}}});
        let p = foxglove_schema_problems(&bad);
        assert_eq!(p.len(), 6, "{p:#?}");
        for (field, what) in [
            ("$.a", "type"),
            ("$.b", "$ref"),
            ("$.c", "array of arrays"),
            ("$.d", "anyOf"),
            ("$.e", "without `items`"),
            ("$.f", "no `type`"),
        ] {
            assert!(
                p.iter().any(|s| s.starts_with(field) && s.contains(what)),
                "{field}: {p:#?}"
            );
        }
    }

    /// Every schema generated from our message types is one Foxglove reads: no `$ref` although
    /// the types nest, titled as the channels' schema names.
    #[test]
    fn generated_schemas_keep_to_foxglove_rules() {
        for (schema, title) in [
            (json_schema_of::<AeroMsg>(), "fluttersim.AeroStates"),
            (json_schema_of::<GustMsg>(), "fluttersim.Gust"),
            (json_schema_of::<ModesMsg>(), "fluttersim.FlutterModes"),
            (
                json_schema_of::<CrossingsMsg>(),
                "fluttersim.FlutterCrossings",
            ),
        ] {
            assert_eq!(schema["title"], title);
            assert_eq!(
                foxglove_schema_problems(&schema),
                Vec::<String>::new(),
                "{schema:#}"
            );
        }
        let modes = json_schema_of::<ModesMsg>();
        let mode = &modes["properties"]["modes"]["items"]["properties"];
        for field in [
            "name",
            "frequency",
            "frequency_hz",
            "damping",
            "g",
            "re",
            "im",
        ] {
            assert!(mode.get(field).is_some(), "{field} in {mode:#}");
        }
    }

    /// A serialized message validates against the schema of its type in the fields it has: the
    /// same names, no field the schema does not know.
    #[test]
    fn messages_have_the_fields_of_their_schema() {
        let msg = serde_json::to_value(ModesMsg {
            speed: 1.0,
            modes: vec![ModeMsg {
                name: "m",
                frequency: 1.0,
                frequency_hz: 0.5,
                damping: 0.1,
                g: 0.2,
                re: -0.1,
                im: 1.0,
            }],
        })
        .unwrap();
        let schema = json_schema_of::<ModesMsg>();
        let fields = |v: &Value| -> Vec<String> {
            let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
            k.sort();
            k
        };
        assert_eq!(fields(&msg), fields(&schema["properties"]));
        assert_eq!(
            fields(&msg["modes"][0]),
            fields(&schema["properties"]["modes"]["items"]["properties"])
        );
    }
}
