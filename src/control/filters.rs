//! First-order low-pass filters on a controller's sensors (its inputs).
//!
//! A controller file may declare, beside the sensors it reads,
//! `"filters": {"beta": {"corner_hz": 30}}` or `{"time_constant": τ}`: the sensor `beta` then
//! reaches the controller through `1/(τs + 1)` (τ = 1/(2π f_c)). [`with_input_filters`] puts
//! the filters in series *before* the controller, so the controller [`Lti`] that
//! [`Lti::from_json`] returns already contains them: the closed-loop sweep, the gain sweep, the
//! margins (the broken loop is `−K F G`) and `simulate --controller` all see the filtered
//! sensors. The exported plant (`export`) does not contain them: they are the controller's,
//! declared in its file.

use std::collections::BTreeMap;

use nalgebra::DMatrix;
use serde::Deserialize;

use super::{ControlError, Lti};

/// A first-order low-pass `1/(τs + 1)` on one sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorFilter {
    /// The controller input (a plant output) it filters.
    pub sensor: String,
    /// τ (s), finite and > 0.
    pub time_constant: f64,
}

/// A filter as written in a controller file: exactly one of the two.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFilter {
    corner_hz: Option<f64>,
    time_constant: Option<f64>,
}

/// The filters of a controller file, checked against its `inputs`: a filter on a signal the
/// controller does not read, neither or both of `corner_hz` and `time_constant`, or a value
/// that is not finite and > 0 is an error naming `filters.<sensor>.<field>`.
pub(crate) fn parse_filters(
    raw: &BTreeMap<String, RawFilter>,
    inputs: &[String],
    source_name: &str,
) -> Result<Vec<SensorFilter>, ControlError> {
    let invalid = |field: String, found: String, expected: &str| ControlError::Invalid {
        source_name: source_name.into(),
        field,
        found,
        expected: expected.into(),
    };
    if let Some(sensor) = raw.keys().find(|s| !inputs.contains(s)) {
        return Err(invalid(
            format!("filters.{sensor}"),
            format!("{sensor:?}, which the controller does not read"),
            &format!("one of the controller's inputs: {}", inputs.join(", ")),
        ));
    }
    let mut out = Vec::with_capacity(raw.len());
    // In the order of the controller's inputs.
    for (sensor, f) in inputs.iter().filter_map(|s| raw.get_key_value(s)) {
        let (field, value) = match (f.corner_hz, f.time_constant) {
            (Some(v), None) => ("corner_hz", v),
            (None, Some(v)) => ("time_constant", v),
            (a, b) => {
                return Err(invalid(
                    format!("filters.{sensor}"),
                    if a.is_some() && b.is_some() {
                        "both corner_hz and time_constant".into()
                    } else {
                        "neither corner_hz nor time_constant".into()
                    },
                    "exactly one of corner_hz (Hz) and time_constant (s)",
                ))
            }
        };
        if !(value.is_finite() && value > 0.0) {
            return Err(invalid(
                format!("filters.{sensor}.{field}"),
                format!("{value}"),
                "a finite number > 0",
            ));
        }
        let time_constant = if field == "corner_hz" {
            1.0 / (std::f64::consts::TAU * value)
        } else {
            value
        };
        out.push(SensorFilter {
            sensor: sensor.clone(),
            time_constant,
        });
    }
    Ok(out)
}

/// `controller` with `filters` in series at its inputs: `K(s) F(s)`, `F` diagonal with
/// `1/(τs + 1)` on each filtered input and 1 on the others. States `[z_filters, x_controller]`
/// (the filters in the order of the inputs they filter); inputs and outputs the controller's. With
/// `ż = (y − z)/τ`: `A = [[A_F, 0], [B_K C_F, A_K]]`, `B = [[B_F], [B_K D_F]]`,
/// `C = [D_K C_F, C_K]`, `D = D_K D_F`. Every filter must name an input (see
/// [`Lti::from_json`], which checks it); none leaves the controller unchanged.
pub fn with_input_filters(controller: &Lti, filters: &[SensorFilter]) -> Lti {
    if filters.is_empty() {
        return controller.clone();
    }
    let (m, nf, nk) = (controller.inputs.len(), filters.len(), controller.states());
    let p = controller.outputs.len();
    let mut a_f = DMatrix::zeros(nf, nf);
    let mut b_f = DMatrix::zeros(nf, m);
    let mut c_f = DMatrix::zeros(m, nf);
    let mut d_f = DMatrix::identity(m, m);
    for (i, f) in filters.iter().enumerate() {
        let j = controller
            .inputs
            .iter()
            .position(|s| *s == f.sensor)
            .expect("parse_filters checked every filter's sensor");
        a_f[(i, i)] = -1.0 / f.time_constant;
        b_f[(i, j)] = 1.0 / f.time_constant;
        c_f[(j, i)] = 1.0;
        d_f[(j, j)] = 0.0;
    }
    let n = nf + nk;
    let mut a = DMatrix::zeros(n, n);
    a.view_mut((0, 0), (nf, nf)).copy_from(&a_f);
    a.view_mut((nf, 0), (nk, nf))
        .copy_from(&(&controller.b * &c_f));
    a.view_mut((nf, nf), (nk, nk)).copy_from(&controller.a);
    let mut b = DMatrix::zeros(n, m);
    b.view_mut((0, 0), (nf, m)).copy_from(&b_f);
    b.view_mut((nf, 0), (nk, m))
        .copy_from(&(&controller.b * &d_f));
    let mut c = DMatrix::zeros(p, n);
    c.view_mut((0, 0), (p, nf))
        .copy_from(&(&controller.d * &c_f));
    c.view_mut((0, nf), (p, nk)).copy_from(&controller.c);
    let d = &controller.d * &d_f;
    Lti {
        a,
        b,
        c,
        d,
        inputs: controller.inputs.clone(),
        outputs: controller.outputs.clone(),
    }
}
