//! A model written again as a `modal` model file (`export --format model`), carrying what the
//! source had: its control surfaces with their actuators (a section's flap, a wing's
//! `wing.flap`, a modal model's `modal.controls`) as `modal.controls` entries, and its `rfa`
//! block with the fit range the source used.
//!
//! The structure and the aerodynamics become a table of Q(k) at the requested reduced
//! frequencies ([`modal_json`]); every other part either survives exactly or the export is
//! refused with [`ModelError::NotExportable`] naming what would be lost. A control surface is
//! a coordinate whose name is an actuator's (the reader of `modal.controls` builds the
//! same coordinate, `src/io/control_columns.rs`): its row and column of the mass matrix
//! become `inertia` and `coupling`, its diagonal stiffness and damping `stiffness` and
//! `damping`, its row of Q the `hinge_row` (left out when the row is zero: the air does not
//! load that hinge), and its actuator is written as the source gave it.

use nalgebra::DMatrix;
use num_complex::Complex64;
use serde_json::{json, Map, Value};

use crate::control::{Actuator, ActuatorDynamics};
use crate::error::ModelError;
use crate::io::model_file::{modal_json, Model};
use crate::system::AeroelasticSystem;

/// The actuator as the model file writes it (`section.flap.actuator`, `modal.controls[i].actuator`).
pub fn actuator_json(a: &Actuator) -> Value {
    let mut v = match a.dynamics {
        ActuatorDynamics::FirstOrder { time_constant } => json!({ "time_constant": time_constant }),
        ActuatorDynamics::SecondOrder { frequency, damping } => {
            json!({ "frequency": frequency, "damping": damping })
        }
        ActuatorDynamics::Transfer {
            numerator,
            denominator,
            order,
        } => {
            // Normalized (leading denominator coefficient 1): read back, the same numbers.
            let mut den = vec![1.0];
            den.extend_from_slice(&denominator[..order]);
            json!({ "numerator": numerator[..order].to_vec(), "denominator": den })
        }
    };
    if let Some(p) = a.limits.max_position {
        v["max_position"] = json!(p);
    }
    if let Some(r) = a.limits.max_rate {
        v["max_rate"] = json!(r);
    }
    v
}

/// `model` as a `modal` model file with Q(k) (and the gust column) tabulated at `k`, `header`
/// giving `name`, `description`, `source`, with the model's `speeds` (and `dive`); in the mass-normalised wind-off modes when
/// `modal_coordinates`. Refused, naming what would be lost: a nonlinear block; control surfaces
/// with `modal_coordinates` (the wind-off modes mix the deflection into the modes); a surface
/// coupled to the modes by stiffness or damping, or whose actuator does not drive its own
/// hinge with its hinge stiffness; `rfa` settings in the source's coordinates with
/// `modal_coordinates`.
pub fn model_as_modal(
    model: &Model,
    k: &[f64],
    header: Map<String, Value>,
    modal_coordinates: bool,
) -> Result<Value, ModelError> {
    let refuse = |field: &str, lost: String| ModelError::NotExportable {
        path: model.path().to_path_buf(),
        field: field.into(),
        lost,
    };
    if !model.nonlinearities().is_empty() {
        return Err(refuse(
            "nonlinear",
            format!(
                "{} structural nonlinearities (a modal model file may carry them, but the \
                 export writes the linear model only)",
                model.nonlinearities().len()
            ),
        ));
    }
    let names = model.system().structure().names().to_vec();
    let surfaces = surfaces_of(model, &names, &refuse)?;
    let system = exported_system(model, &surfaces, modal_coordinates, &refuse)?;
    let mut header = header;
    // The speed range is part of the fit (the lag rule places lags for it).
    if let Some(speeds) = speeds_json(model) {
        header.insert("speeds".into(), speeds);
    }
    let mut v = modal_json(&system, k, header);
    if let Some(rfa) = rfa_json(model, modal_coordinates, &refuse)? {
        v["rfa"] = rfa;
    }
    if !surfaces.is_empty() {
        modal_controls(&mut v, (&system, k), &surfaces, &names, &refuse)?;
    }
    Ok(v)
}

/// The control surfaces `surfaces` (coordinate, actuator) of `system` as `modal.controls`
/// of the exported file `v` (tabulated at `k`): each surface after the modes and faithful to
/// its actuator; a hinge row of the table kept only where the hinge is loaded; `modal`'s
/// mass, stiffness and damping the modes' blocks.
fn modal_controls(
    v: &mut Value,
    (system, k): (&AeroelasticSystem, &[f64]),
    surfaces: &[(usize, Actuator)],
    names: &[String],
    refuse: &dyn Fn(&str, String) -> ModelError,
) -> Result<(), ModelError> {
    let nm = system.dof() - surfaces.len();
    if let Some((_, (_, a))) = surfaces.iter().enumerate().find(|(i, (d, _))| *d != nm + i) {
        return Err(refuse(
            "actuator",
            format!(
                "the control surface {:?}: its coordinate is not after the modes (a \
                 `modal.controls` surface is)",
                a.name
            ),
        ));
    }
    let q: Vec<DMatrix<Complex64>> = k.iter().map(|&k| system.q_full(k)).collect();
    let gust: Vec<Option<DMatrix<Complex64>>> =
        k.iter().map(|&k| system.aero().gust_column(k)).collect();
    let mut controls = Vec::new();
    let mut drop_rows = Vec::new();
    for (d, a) in surfaces {
        let d = *d;
        surface_faithful(system, d, a, names, refuse)?;
        let hinge_loaded = q.iter().any(|q| q.row(d).iter().any(|z| z.norm() != 0.0))
            || gust.iter().flatten().any(|g| g[(d, 0)].norm() != 0.0);
        let mut entry = control_json(system, d, nm, a);
        if hinge_loaded {
            entry["hinge_row"] = json!(d - drop_rows.len());
        } else {
            drop_rows.push(d);
        }
        controls.push(entry);
    }
    drop_table_rows(v, &drop_rows);
    let st = system.structure();
    let block = |x: &DMatrix<f64>| {
        let b = x.view((0, 0), (nm, nm)).into_owned();
        crate::io::model_file::matrix_json(&b)
    };
    let modal = &mut v["modal"];
    modal["names"] = json!(names[..nm].to_vec());
    modal["mass"] = block(st.mass());
    modal["stiffness"] = block(st.stiffness());
    if st.damping().iter().any(|x| *x != 0.0) {
        modal["damping"] = block(st.damping());
    }
    modal["controls"] = Value::from(controls);
    Ok(())
}

/// The model's `speeds` (and `dive`), if it gives them.
fn speeds_json(model: &Model) -> Option<Value> {
    let s = model.speeds()?;
    let mut speeds = json!({"start": s.start(), "stop": s.stop(), "step": s.step()});
    if let Some(d) = model.dive_speed() {
        speeds["dive"] = json!(d);
    }
    Some(speeds)
}

/// The coordinate of each of the model's actuators (`names` the coordinates), in coordinate
/// order; an actuator that names no coordinate is refused.
fn surfaces_of(
    model: &Model,
    names: &[String],
    refuse: &dyn Fn(&str, String) -> ModelError,
) -> Result<Vec<(usize, Actuator)>, ModelError> {
    let mut surfaces: Vec<(usize, Actuator)> = Vec::new();
    for a in &model.actuators() {
        let Some(d) = names.iter().position(|n| *n == a.name) else {
            return Err(refuse(
                "actuator",
                format!(
                    "the actuator {:?}, which drives {:?} and names no coordinate (coordinates: \
                     {})",
                    a.name,
                    a.drives,
                    names.join(", ")
                ),
            ));
        };
        surfaces.push((d, a.clone()));
    }
    surfaces.sort_by_key(|(d, _)| *d);
    Ok(surfaces)
}

/// The system the export writes: the model's, or in its mass-normalised wind-off modes with
/// `modal_coordinates` (refused when the model has control surfaces).
fn exported_system(
    model: &Model,
    surfaces: &[(usize, Actuator)],
    modal_coordinates: bool,
    refuse: &dyn Fn(&str, String) -> ModelError,
) -> Result<AeroelasticSystem, ModelError> {
    let source = model.system();
    if !modal_coordinates {
        return Ok(source.clone());
    }
    if let Some((_, a)) = surfaces.first() {
        return Err(refuse(
            "--modal-coordinates",
            format!(
                "the control surface {:?} and its actuator: the wind-off modes mix its \
                 deflection into every mode, so it is no longer a coordinate an actuator \
                 can drive (export without --modal-coordinates)",
                a.name
            ),
        ));
    }
    let modes = source.wind_off_modes();
    let n = modes.len();
    let phi = DMatrix::from_fn(n, n, |i, j| modes[j].shape[i]);
    let mode_names = modes.iter().map(|m| m.name.clone()).collect();
    source
        .transformed(&phi, mode_names)
        .map_err(|e| ModelError::System {
            path: model.path().to_path_buf(),
            source: e,
        })
}

/// The surface at coordinate `d` is what `modal.controls` reads back: no stiffness or damping
/// coupling with another coordinate, and an actuator that drives its own hinge moment with the
/// hinge stiffness as its gain.
fn surface_faithful(
    system: &AeroelasticSystem,
    d: usize,
    a: &Actuator,
    names: &[String],
    refuse: &dyn Fn(&str, String) -> ModelError,
) -> Result<(), ModelError> {
    let n = system.dof();
    let st = system.structure();
    let kk = st.stiffness();
    for (what, mat) in [("stiffness", kk), ("damping", st.damping())] {
        if let Some(j) = (0..n).find(|&j| j != d && (mat[(d, j)] != 0.0 || mat[(j, d)] != 0.0)) {
            return Err(refuse(
                &format!("{what} [{d}, {j}]"),
                format!(
                    "the {what} coupling {:e} of the control surface {:?} with {:?} (a \
                     `modal.controls` surface has only its own hinge {what})",
                    mat[(d, j)],
                    a.name,
                    names[j]
                ),
            ));
        }
    }
    // Exact comparisons: the readers write these very numbers (1 in the input map of the
    // hinge moment, the hinge stiffness as the actuator's gain).
    #[allow(clippy::float_cmp)]
    let faithful = system.io().input_index(&a.drives).is_some_and(|j| {
        let col = system.io().input_map().column(j).into_owned();
        (0..n).all(|r| (r == d) == (col[r] != 0.0)) && col[d] == 1.0
    }) && a.gain == kk[(d, d)];
    if !faithful {
        return Err(refuse(
            "actuator",
            format!(
                "the actuator {:?} driving {:?} with the gain {}: a `modal.controls` \
                 actuator drives its own surface's hinge moment with the hinge stiffness {}",
                a.name,
                a.drives,
                a.gain,
                kk[(d, d)]
            ),
        ));
    }
    Ok(())
}

/// The `modal.controls` entry of the surface at coordinate `d` (after `nm` modes), without its
/// `hinge_row`.
fn control_json(system: &AeroelasticSystem, d: usize, nm: usize, a: &Actuator) -> Value {
    let st = system.structure();
    let m = st.mass();
    json!({
        "name": a.name,
        "column": d,
        "inertia": m[(d, d)],
        "coupling": (0..nm).map(|j| m[(j, d)]).collect::<Vec<_>>(),
        "stiffness": st.stiffness()[(d, d)],
        "damping": st.damping()[(d, d)],
        "actuator": actuator_json(a),
    })
}

/// The surfaces' hinge rows keep their places (after the modes' rows); a surface the air does
/// not load has no row: `drop_rows` are removed from the table and the gust column.
fn drop_table_rows(v: &mut Value, drop_rows: &[usize]) {
    if drop_rows.is_empty() {
        return;
    }
    for key in ["table", "gust"] {
        for part in ["real", "imag"] {
            if let Some(Value::Array(per_k)) = v["aero"][key].get_mut(part) {
                for rows in per_k.iter_mut() {
                    if let Value::Array(r) = rows {
                        for &d in drop_rows.iter().rev() {
                            r.remove(d);
                        }
                    }
                }
            }
        }
    }
}

/// The source's `rfa` block with the fit range it used made explicit (`k_max`: a table's default
/// is its own largest knot, a section's the lag rule's), `apparent_mass_a2` written out as the
/// `fixed_a2` it stands for. With `modal_coordinates`, settings given in the source's
/// coordinates (`fixed_a1`, `fixed_a2`, `apparent_mass_a2`) are refused.
fn rfa_json(
    model: &Model,
    modal_coordinates: bool,
    refuse: &dyn Fn(&str, String) -> ModelError,
) -> Result<Option<Value>, ModelError> {
    let file: Value = serde_json::from_str(model.json()).map_err(|source| ModelError::Parse {
        path: model.path().to_path_buf(),
        source,
    })?;
    let mut rfa = match file.get("rfa") {
        Some(Value::Object(r)) => r.clone(),
        _ => Map::new(),
    };
    for key in ["fixed_a1", "fixed_a2", "apparent_mass_a2"] {
        if modal_coordinates && rfa.get(key).is_some_and(|v| *v != Value::Bool(false)) {
            return Err(refuse(
                &format!("rfa.{key}"),
                format!(
                    "rfa.{key}, a matrix in the source's coordinates (export without \
                     --modal-coordinates)"
                ),
            ));
        }
    }
    if rfa.remove("apparent_mass_a2") == Some(Value::Bool(true)) {
        if let Some(a2) = model.rfa().fixed_a2() {
            rfa.insert("fixed_a2".into(), json!(crate::rfa::matrix_rows(a2)));
        }
    }
    // k_samples samples an analytic model: a table is fitted on its knots.
    rfa.remove("k_samples");
    rfa.entry("k_max")
        .or_insert_with(|| json!(model.rfa().k_max(model.system())));
    Ok(Some(Value::Object(rfa)))
}
