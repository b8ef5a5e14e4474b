//! Fixtures shared by the unit tests of several modules (`io::rfa_block`, `stability::pk`,
//! `case::spec`).

/// The default wind-tunnel section (the default model's numbers, 2 coordinates), Theodorsen's
/// exact C(k).
#[cfg(test)]
pub(crate) fn section() -> crate::Model {
    crate::Model::from_json_str(
        r#"{"name": "s", "section": {"semichord": 0.127, "a": -0.5, "mass": 3.3843,
        "static_moment": 0.0859, "inertia": 0.0135, "k_h": 2818.8, "k_theta": 37.3},
        "air": {"density": 1.225}, "aero": {"theodorsen": "exact"}}"#,
        "s.json",
    )
    .unwrap()
}
