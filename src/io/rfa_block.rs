//! The model file's `rfa` block: its raw form and its validation into an [`RfaSpec`], with
//! errors that name the field, the value and what was expected.

use nalgebra::DMatrix;
use serde::Deserialize;

use crate::case::spec::{LagRule, RfaMethod, RfaSpec, Weighting};
use crate::error::{FitError, ModelError};
use crate::io::model_file::Checker;
use crate::system::AeroelasticSystem;

/// The `rfa` block as written (fields module [`crate::case::spec`]).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawRfa {
    lags: Option<usize>,
    k_max: Option<f64>,
    k_samples: Option<usize>,
    gammas: Option<Vec<f64>>,
    #[serde(default)]
    exact_at: Vec<f64>,
    #[serde(default)]
    optimize_lags: bool,
    exact_at_zero: Option<bool>,
    bound: Option<f64>,
    fixed_a1: Option<Vec<Vec<f64>>>,
    fixed_a2: Option<Vec<Vec<f64>>>,
    #[serde(default)]
    apparent_mass_a2: bool,
    between_knots: Option<usize>,
    refine: Option<bool>,
    weighting: Option<String>,
    lag_rule: Option<String>,
    method: Option<String>,
}

/// Validates the file's `rfa` block against the system it will fit. `apparent_mass` is the
/// A2 that `apparent_mass_a2: true` fixes (a section's), if the model has one.
pub(crate) fn spec_from_raw(
    check: &Checker,
    raw: RawRfa,
    system: &AeroelasticSystem,
    apparent_mass: Option<&DMatrix<f64>>,
    reference_speed: f64,
) -> Result<RfaSpec, ModelError> {
    let to_model = |e| setting_error(check, e);
    let mut spec = RfaSpec::default();
    spec.set_reference_speed(reference_speed)
        .map_err(to_model)?;
    samples_and_lags(check, &raw, &mut spec)?;
    let k_max = spec.k_max(system);
    for (i, &k) in raw.exact_at.iter().enumerate() {
        if !(k.is_finite() && k > 0.0 && k <= k_max) {
            return Err(check.invalid(
                &format!("rfa.exact_at[{i}]"),
                k,
                &format!(
                    "a reduced frequency with 0 < k <= rfa.k_max = {k_max} (k = 0 is exact_at_zero)"
                ),
            ));
        }
    }
    spec.set_exact_at(raw.exact_at.clone()).map_err(to_model)?;
    if let Some(b) = raw.bound {
        check.positive("rfa.bound", b, "coefficient bound")?;
        spec.set_bound(b).map_err(to_model)?;
    }
    spec.set_optimize_lags(raw.optimize_lags);
    if let Some(n) = raw.between_knots {
        spec.set_between_knots(n).map_err(to_model)?;
    }
    spec.set_refine(raw.refine.unwrap_or(true));
    spec.set_exact_at_zero(raw.exact_at_zero.unwrap_or(true));
    named_choices(check, &raw, &mut spec)?;
    fixed_matrices(check, &raw, system, apparent_mass, &mut spec)?;
    Ok(spec)
}

/// A setter's refusal as the model's error, its field prefixed with `rfa.`.
fn setting_error(check: &Checker, e: FitError) -> ModelError {
    match e {
        FitError::InvalidSetting {
            field,
            value,
            expected,
        } => check.invalid_text(&format!("rfa.{field}"), value, &expected),
        other => check.invalid_text("rfa", String::new(), &other.to_string()),
    }
}

/// `k_max`, `k_samples`, and the lags: `gammas` (with a `lags` that agrees, if any) or
/// `lags`, a number of lags for the lag rule.
fn samples_and_lags(check: &Checker, raw: &RawRfa, spec: &mut RfaSpec) -> Result<(), ModelError> {
    let to_model = |e| setting_error(check, e);
    if let Some(k) = raw.k_max {
        check.positive("rfa.k_max", k, "reduced frequency")?;
        spec.set_k_max(k).map_err(to_model)?;
    }
    if let Some(n) = raw.k_samples {
        spec.set_k_samples(n).map_err(to_model)?;
    }
    match (&raw.gammas, raw.lags) {
        (Some(g), Some(n)) if g.len() != n => {
            return Err(check.invalid_text(
                "rfa.lags",
                n.to_string(),
                &format!("the number of rfa.gammas ({}) or no `lags`", g.len()),
            ))
        }
        (Some(g), _) => spec.set_gammas(g.clone()).map_err(to_model)?,
        (None, Some(n)) => spec.set_lags(n).map_err(to_model)?,
        (None, None) => {}
    }
    Ok(())
}

/// The settings named by a word: `lag_rule` (not with `gammas`), `method`, `weighting`.
fn named_choices(check: &Checker, raw: &RawRfa, spec: &mut RfaSpec) -> Result<(), ModelError> {
    if let Some(r) = &raw.lag_rule {
        if raw.gammas.is_some() {
            return Err(check.invalid_text(
                "rfa.lag_rule",
                format!("{r:?}"),
                "no lag rule when rfa.gammas gives the lags",
            ));
        }
        spec.set_lag_rule(LagRule::parse(r).ok_or_else(|| {
            check.invalid_text("rfa.lag_rule", format!("{r:?}"), "\"auto\" or \"seed\"")
        })?);
    }
    if let Some(m) = &raw.method {
        spec.set_method(RfaMethod::parse(m).ok_or_else(|| {
            check.invalid_text(
                "rfa.method",
                format!("{m:?}"),
                "\"roger\" or \"minimum_state\"",
            )
        })?);
    }
    if let Some(w) = &raw.weighting {
        spec.set_weighting(Weighting::parse(w).ok_or_else(|| {
            check.invalid_text(
                "rfa.weighting",
                format!("{w:?}"),
                "\"relative\" or \"uniform\"",
            )
        })?);
    }
    Ok(())
}

/// `fixed_a1` and `fixed_a2` (rows × n of `system`), or `apparent_mass_a2`: the section's
/// `apparent_mass` as A2 (not with `fixed_a2`).
fn fixed_matrices(
    check: &Checker,
    raw: &RawRfa,
    system: &AeroelasticSystem,
    apparent_mass: Option<&DMatrix<f64>>,
    spec: &mut RfaSpec,
) -> Result<(), ModelError> {
    let (rows, n) = (system.aero().rows(), system.dof());
    if let Some(m) = raw.fixed_a1.as_deref() {
        spec.set_fixed_a1(fixed_matrix(check, "rfa.fixed_a1", m, rows, n)?);
    }
    let fixed_a2 = match (raw.fixed_a2.as_deref(), raw.apparent_mass_a2) {
        (Some(_), true) => {
            return Err(check.invalid_text(
                "rfa.apparent_mass_a2",
                "true".into(),
                "either rfa.fixed_a2 or rfa.apparent_mass_a2, not both",
            ))
        }
        (Some(m), false) => Some(fixed_matrix(check, "rfa.fixed_a2", m, rows, n)?),
        (None, true) => Some(apparent_mass.cloned().ok_or_else(|| {
            check.invalid_text(
                "rfa.apparent_mass_a2",
                "true".into(),
                "a `section` model (only a section has a known apparent mass; use rfa.fixed_a2)",
            )
        })?),
        (None, false) => None,
    };
    if let Some(a2) = fixed_a2 {
        spec.set_fixed_a2(a2);
    }
    Ok(())
}

/// A matrix of `r` rows of `c` finite numbers, given as nested rows.
fn fixed_matrix(
    check: &Checker,
    field: &str,
    rows: &[Vec<f64>],
    r: usize,
    c: usize,
) -> Result<DMatrix<f64>, ModelError> {
    if rows.len() != r || rows.iter().any(|row| row.len() != c) {
        return Err(check.invalid_text(
            field,
            format!(
                "{} rows of lengths {:?}",
                rows.len(),
                rows.iter().map(Vec::len).collect::<Vec<_>>()
            ),
            &format!("a {r}x{c} matrix as nested rows"),
        ));
    }
    for (i, row) in rows.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            check.finite(&format!("{field}[{i}][{j}]"), *v, "coefficient")?;
        }
    }
    Ok(DMatrix::from_fn(r, c, |i, j| rows[i][j]))
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // k_max and the grid are copies of the settings: exactness is the point
mod tests {
    //! Each bad value of the `rfa` block is refused with an error that names the field, the
    //! value and what was expected; the smallest and largest valid values pass.

    use std::path::Path;

    use super::*;

    use crate::case::fixtures::section;

    fn raw(json: &str) -> RawRfa {
        serde_json::from_str(json).unwrap()
    }

    /// `spec_from_raw` on the section with the top speed 30 (m/s).
    fn spec(model: &crate::Model, raw: RawRfa, apparent_mass: bool) -> Result<RfaSpec, ModelError> {
        let check = Checker {
            path: Path::new("s.json"),
        };
        let a2 = model.section().map(|s| s.apparent_mass_a2());
        let a2 = a2.as_ref().filter(|_| apparent_mass);
        spec_from_raw(&check, raw, model.system(), a2, 30.0)
    }

    /// The error is `InvalidField` with exactly this field, value and expectation.
    fn refused(r: Result<RfaSpec, ModelError>, field: &str, value: &str, expected: &str) {
        match r {
            Err(ModelError::InvalidField {
                path,
                field: f,
                value: v,
                expected: e,
            }) => {
                assert_eq!(path, Path::new("s.json"));
                assert_eq!(
                    (f.as_str(), v.as_str(), e.as_str()),
                    (field, value, expected)
                );
            }
            other => panic!("expected {field} refused, got {other:?}"),
        }
    }

    fn bad(json: &str, field: &str, value: &str, expected: &str) {
        refused(spec(&section(), raw(json), true), field, value, expected);
    }

    #[test]
    fn numbers_out_of_range_are_named() {
        bad(
            r#"{"k_max": 0.0}"#,
            "rfa.k_max",
            "0.0",
            "a finite number > 0 (reduced frequency)",
        );
        bad(
            r#"{"k_max": -1.0}"#,
            "rfa.k_max",
            "-1.0",
            "a finite number > 0 (reduced frequency)",
        );
        bad(
            r#"{"k_samples": 1}"#,
            "rfa.k_samples",
            "1",
            "between 2 and 100000 samples",
        );
        bad(
            r#"{"k_samples": 100001}"#,
            "rfa.k_samples",
            "100001",
            "between 2 and 100000 samples",
        );
        bad(r#"{"lags": 65}"#, "rfa.lags", "65", "at most 64 lags");
        bad(
            r#"{"bound": 0.0}"#,
            "rfa.bound",
            "0.0",
            "a finite number > 0 (coefficient bound)",
        );
        bad(
            r#"{"between_knots": 17}"#,
            "rfa.between_knots",
            "17",
            "at most 16 samples between two knots",
        );
    }

    #[test]
    fn lags_that_disagree_are_named() {
        bad(
            r#"{"gammas": [0.1, 0.2], "lags": 3}"#,
            "rfa.lags",
            "3",
            "the number of rfa.gammas (2) or no `lags`",
        );
        bad(
            r#"{"gammas": [0.1, 0.0]}"#,
            "rfa.gammas[1]",
            "0.0",
            "a finite lag > 0 (a lag <= 0 is an unstable or static pole)",
        );
        bad(
            r#"{"gammas": [0.2, 0.2]}"#,
            "rfa.gammas[1]",
            "0.2",
            "distinct lags (it repeats gammas[0] = 0.2)",
        );
        bad(
            r#"{"gammas": [0.1], "lag_rule": "seed"}"#,
            "rfa.lag_rule",
            "\"seed\"",
            "no lag rule when rfa.gammas gives the lags",
        );
    }

    /// `exact_at` lies in (0, k_max]: k_max itself passes, just above it and 0 do not.
    #[test]
    fn exact_points_outside_the_fit_range_are_named() {
        let m = section();
        assert!(spec(&m, raw(r#"{"k_max": 1.5, "exact_at": [1.5]}"#), false).is_ok());
        let expected = "a reduced frequency with 0 < k <= rfa.k_max = 1.5 (k = 0 is exact_at_zero)";
        bad(
            r#"{"k_max": 1.5, "exact_at": [0.5, 1.5000001]}"#,
            "rfa.exact_at[1]",
            "1.5000001",
            expected,
        );
        bad(
            r#"{"k_max": 1.5, "exact_at": [0.0]}"#,
            "rfa.exact_at[0]",
            "0.0",
            expected,
        );
    }

    #[test]
    fn unknown_words_are_named() {
        bad(
            r#"{"lag_rule": "geometric"}"#,
            "rfa.lag_rule",
            "\"geometric\"",
            "\"auto\" or \"seed\"",
        );
        bad(
            r#"{"method": "pade"}"#,
            "rfa.method",
            "\"pade\"",
            "\"roger\" or \"minimum_state\"",
        );
        bad(
            r#"{"weighting": "log"}"#,
            "rfa.weighting",
            "\"log\"",
            "\"relative\" or \"uniform\"",
        );
    }

    #[test]
    fn fixed_matrices_are_checked_against_the_system() {
        bad(
            r#"{"fixed_a1": [[1.0, 2.0]]}"#,
            "rfa.fixed_a1",
            "1 rows of lengths [2]",
            "a 2x2 matrix as nested rows",
        );
        let mut r = raw(r#"{"fixed_a2": [[1.0, 0.0], [0.0, 1.0]]}"#);
        r.fixed_a2.as_mut().unwrap()[1][0] = f64::INFINITY;
        refused(
            spec(&section(), r, false),
            "rfa.fixed_a2[1][0]",
            "inf",
            "a finite number (coefficient)",
        );
        bad(
            r#"{"fixed_a2": [[1.0, 0.0], [0.0, 1.0]], "apparent_mass_a2": true}"#,
            "rfa.apparent_mass_a2",
            "true",
            "either rfa.fixed_a2 or rfa.apparent_mass_a2, not both",
        );
        // Without a known apparent mass (the caller gives none: a modal model's case).
        refused(
            spec(&section(), raw(r#"{"apparent_mass_a2": true}"#), false),
            "rfa.apparent_mass_a2",
            "true",
            "a `section` model (only a section has a known apparent mass; use rfa.fixed_a2)",
        );
    }

    /// A valid block sets what it gives and leaves the defaults elsewhere.
    #[test]
    fn a_valid_block_sets_what_it_gives() {
        let m = section();
        let s = spec(
            &m,
            raw(
                r#"{"lags": 6, "k_max": 2.0, "k_samples": 2, "exact_at_zero": false,
                "weighting": "uniform", "method": "minimum_state", "apparent_mass_a2": true}"#,
            ),
            true,
        )
        .unwrap();
        assert_eq!(s.lags_for(m.system()).0.len(), 6);
        assert_eq!(s.k_max(m.system()), 2.0);
        assert_eq!(s.sample_k(m.system()), vec![0.0, 2.0]);
        assert!(!s.exact_at_zero() && s.refine());
        assert_eq!(s.weighting(), Weighting::Uniform);
        assert_eq!(s.method(), RfaMethod::MinimumState);
        let a2 = m.section().unwrap().apparent_mass_a2();
        assert_eq!(s.fixed_a2(), Some(&a2));
        assert!(s.fixed_a1().is_none() && s.bound().is_none());
    }
}
