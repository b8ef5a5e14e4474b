//! A simulation log's per-model topics, derived from the system's I/O maps and its geometry:
//! the system knows its outputs, inputs and loads ([`crate::system::IoMaps`]), and only the
//! output layer knows how they are grouped into MCAP messages.
//!
//! | system ([`Visual`]) | topics |
//! |---|---|
//! | section | `/section/state {t, h, theta[, beta], h_dot, theta_dot[, beta_dot]}` (every displacement output, then every rate), `/section/loads {t, lift, moment[, hinge_moment]}` (every load) |
//! | modal (nothing to draw) | `/modal/state {t, names, q, q_dot}` (every displacement output and its rate), `/modal/forces {t, names, f}` (every load) |
//! | wing | `/wing/state` (the coordinates, as a modal model's), `/wing/tip`, `/wing/root`, `/wing/loads` (the wing's named outputs and loads), `/wing/forces` (the generalized forces), `/wing/flap` (the flap's coordinate, if any) |
//!
//! Rows are the state space's outputs in the order of [`OutputRows`]; the names of fields
//! are the signals' names ([`crate::system::IoMaps::all_outputs`]), except the wing's, which
//! name what the wing builder's outputs are (`/wing/tip`'s `deflection` is `tip_deflection`).

use crate::system::{AeroelasticSystem, OutputRows, Signal, SignalKind, Visual};

/// How the outputs of a [`Topic`] are laid out in its JSON message.
#[derive(Debug, Clone, PartialEq)]
pub enum TopicLayout {
    /// `{t, <field>: y[i], ...}`: one number field per output (a section's `h`, `theta`).
    Fields(Vec<(String, usize)>),
    /// `{t, names: [...], <key>: [y[i], ...], ...}`: arrays over named items (a modal model's
    /// `q` and `q_dot`).
    Arrays {
        names: Vec<String>,
        arrays: Vec<(String, Vec<usize>)>,
    },
}

/// One MCAP topic of a simulation: which outputs it carries and how.
#[derive(Debug, Clone, PartialEq)]
pub struct Topic {
    /// E.g. `/section/state`.
    pub topic: String,
    /// E.g. `fluttersim.SectionState`.
    pub schema: String,
    pub layout: TopicLayout,
}

/// The first segment of a system's topics (`/section/…`, `/wing/…`, `/modal/…`), also that of
/// `/<prefix>/control` and `/<prefix>/aero_states`: what the system draws as.
pub fn prefix(system: &AeroelasticSystem) -> &'static str {
    match system.visual() {
        Visual::Section { .. } => "section",
        Visual::Wing(_) => "wing",
        _ => "modal",
    }
}

/// The system's topics (the module's table), every row one of its state space's outputs.
pub fn topics(system: &AeroelasticSystem) -> Vec<Topic> {
    let io = system.io();
    let all = io.all_outputs(system.units());
    let y = OutputRows::new(io.outputs().len());
    match system.visual() {
        Visual::Section { hinge, .. } => section(&all, hinge.is_some()),
        Visual::Wing(v) => wing(&all, y, system.dof(), v.flap.as_ref().map(|f| f.coordinate)),
        _ => modal(&all, y),
    }
}

/// `(name, row)` of every signal of `all` whose kind is kept (rows are positions in `all`).
fn rows_where(all: &[Signal], keep: impl Fn(SignalKind) -> bool) -> Vec<(String, usize)> {
    all.iter()
        .enumerate()
        .filter(|(_, s)| keep(s.kind))
        .map(|(r, s)| (s.name.clone(), r))
        .collect()
}

fn section(all: &[Signal], flap: bool) -> Vec<Topic> {
    let (state, loads) = if flap {
        ("fluttersim.FlapSectionState", "fluttersim.FlapSectionLoads")
    } else {
        ("fluttersim.SectionState", "fluttersim.SectionLoads")
    };
    let state_rows = rows_where(all, |k| {
        matches!(k, SignalKind::Displacement | SignalKind::Rate { .. })
    });
    vec![
        Topic {
            topic: "/section/state".into(),
            schema: state.into(),
            layout: TopicLayout::Fields(state_rows),
        },
        Topic {
            topic: "/section/loads".into(),
            schema: loads.into(),
            layout: TopicLayout::Fields(rows_where(all, |k| k == SignalKind::Load)),
        },
    ]
}

/// `fluttersim.ModalState` over the first `n` displacement outputs and their rates.
fn modal_state(topic: &str, all: &[Signal], y: OutputRows, n: usize) -> Topic {
    Topic {
        topic: topic.into(),
        schema: "fluttersim.ModalState".into(),
        layout: TopicLayout::Arrays {
            names: all[..n].iter().map(|s| s.name.clone()).collect(),
            arrays: vec![
                ("q".into(), (0..n).map(|i| y.displacement(i)).collect()),
                ("q_dot".into(), (0..n).map(|i| y.rate(i)).collect()),
            ],
        },
    }
}

/// `fluttersim.ModalForces` over the first `n` loads.
fn modal_forces(topic: &str, all: &[Signal], y: OutputRows, n: usize) -> Topic {
    Topic {
        topic: topic.into(),
        schema: "fluttersim.ModalForces".into(),
        layout: TopicLayout::Arrays {
            names: (0..n).map(|j| all[y.load(j)].name.clone()).collect(),
            arrays: vec![("f".into(), (0..n).map(|j| y.load(j)).collect())],
        },
    }
}

fn modal(all: &[Signal], y: OutputRows) -> Vec<Topic> {
    let outputs = all.iter().filter(|s| s.is_displacement()).count();
    let loads = all.iter().filter(|s| s.kind == SignalKind::Load).count();
    vec![
        modal_state("/modal/state", all, y, outputs),
        modal_forces("/modal/forces", all, y, loads),
    ]
}

/// A wing topic of named signals: (topic, schema, [(field, signal, which row of it)]).
type Named = (
    &'static str,
    &'static str,
    &'static [(&'static str, &'static str, Row)],
);

/// Which row of a named signal a field is.
#[derive(Clone, Copy)]
enum Row {
    Displacement,
    Rate,
    Load,
}

/// The wing builder's named outputs and loads ([`crate::wing`]), as the topics group them.
const WING_NAMED: [Named; 3] = [
    (
        "/wing/tip",
        "fluttersim.WingTip",
        &[
            ("deflection", "tip_deflection", Row::Displacement),
            ("twist", "tip_twist", Row::Displacement),
            ("deflection_rate", "tip_deflection", Row::Rate),
            ("twist_rate", "tip_twist", Row::Rate),
        ],
    ),
    (
        "/wing/root",
        "fluttersim.WingRoot",
        &[
            ("bending_moment", "root_bending_moment", Row::Displacement),
            ("torque", "root_torque", Row::Displacement),
        ],
    ),
    (
        "/wing/loads",
        "fluttersim.WingLoads",
        &[
            ("lift", "lift", Row::Load),
            ("aero_root_bending", "aero_root_bending", Row::Load),
            ("aero_torque", "aero_torque", Row::Load),
        ],
    ),
];

/// A wing's topics: its `n` coordinates are its first outputs and its generalized forces its
/// first loads (the wing builder's maps); `flap` is the flap's coordinate.
fn wing(all: &[Signal], y: OutputRows, n: usize, flap: Option<usize>) -> Vec<Topic> {
    let mut topics = vec![modal_state("/wing/state", all, y, n)];
    for (topic, schema, fields) in WING_NAMED {
        let row = |name: &str, r: Row| {
            let at = |kind: SignalKind| all.iter().position(|s| s.kind == kind && s.name == name);
            match r {
                Row::Displacement => at(SignalKind::Displacement),
                Row::Rate => at(SignalKind::Displacement).map(|i| y.rate(i)),
                Row::Load => at(SignalKind::Load),
            }
        };
        let layout: Vec<(String, usize)> = fields
            .iter()
            .filter_map(|(field, name, r)| Some(((*field).to_string(), row(name, *r)?)))
            .collect();
        if !layout.is_empty() {
            topics.push(Topic {
                topic: topic.into(),
                schema: schema.into(),
                layout: TopicLayout::Fields(layout),
            });
        }
    }
    topics.push(modal_forces("/wing/forces", all, y, n));
    if let Some(f) = flap {
        // β, its rate and the aerodynamic hinge moment.
        topics.push(Topic {
            topic: "/wing/flap".into(),
            schema: "fluttersim.WingFlap".into(),
            layout: TopicLayout::Fields(vec![
                ("beta".into(), y.displacement(f)),
                ("beta_dot".into(), y.rate(f)),
                ("hinge_moment".into(), y.load(f)),
            ]),
        });
    }
    topics
}
