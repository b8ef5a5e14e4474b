//! Roger RFA fitter: recovery of known rational functions, the seed's Jones C(k), the exact
//! Theodorsen fit quality, every constraint, and bad inputs.

mod common;

use std::f64::consts::PI;

use common::{model, within};
use fluttersim::aero::RationalApprox;
use fluttersim::rfa::{
    default_lags, fit, fit_minimum_state, FitSettings, FitWarning, Lags, Samples,
};
use fluttersim::FitError;
use nalgebra::DMatrix;
use num_complex::Complex64;
use proptest::prelude::*;

/// Equality constraints are solved by Clarabel's KKT system: round-off of a 7×7 solve with
/// O(10) entries. Measured: at most 7.1e-15 (A0 = Q(0)).
const EQUALITY_TOL: f64 = 8e-14;
/// Recovery of exactly representable data (a 7×3 matrix, 3 lags, 30 samples on [0, 2]).
/// Measured: 3.1e-12 on coefficients of order 1.
const RECOVERY_TOL: f64 = 3e-11;
/// The same for random 2×2 data with random lags (ratio 2 to 8, so that the columns stay
/// distinct): the issue's ~1e-9, since the conditioning varies with the draw.
const RECOVERY_PROPERTY_TOL: f64 = 1e-9;

/// xorshift64*: deterministic coefficients without a rand dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

fn random_approx(seed: u64, rows: usize, cols: usize, gammas: &[f64]) -> RationalApprox {
    let mut rng = Rng(seed.max(1));
    RationalApprox {
        gammas: gammas.to_vec(),
        coefficients: (0..gammas.len() + 3)
            .map(|_| DMatrix::from_fn(rows, cols, |_, _| rng.next()))
            .collect(),
    }
}

/// Largest |entry| of a complex matrix.
fn cmax(m: &DMatrix<Complex64>) -> f64 {
    m.iter().map(|z| z.norm()).fold(0.0, f64::max)
}

fn grid(k_max: f64, n: usize) -> Vec<f64> {
    (0..n).map(|i| k_max * i as f64 / (n - 1) as f64).collect()
}

fn max_coefficient_difference(a: &RationalApprox, b: &RationalApprox) -> f64 {
    a.coefficients
        .iter()
        .zip(&b.coefficients)
        .map(|(x, y)| (x - y).abs().max())
        .fold(0.0, f64::max)
}

#[test]
fn recovers_known_coefficients_of_a_rectangular_matrix() {
    let gammas = [0.05, 0.2, 0.6];
    let truth = random_approx(7, 3, 2, &gammas);
    let samples = Samples::from_fn(grid(2.0, 30), |k| truth.eval(k)).unwrap();
    let settings = FitSettings {
        lags: Lags::Given(gammas.to_vec()),
        ..FitSettings::default()
    };
    let f = fit(&samples, &settings).unwrap();
    let diff = max_coefficient_difference(f.realization.as_roger().unwrap(), &truth);
    within("7x3 Roger data: recovered coefficients", diff, RECOVERY_TOL);
    assert_eq!(f.report.status, fluttersim::rfa::FitStatus::Solved);
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 24,
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::Direct(
            "tests/proptest-regressions/rfa.txt",
        ))),
        ..ProptestConfig::default()
    })]
    /// Any rational function of Roger's form with the fitter's lags is recovered.
    #[test]
    fn recovery_property(seed in 1u64..u64::MAX, g1 in 0.02f64..0.2, ratio in 2.0f64..8.0) {
        let gammas = [g1, g1 * ratio];
        let truth = random_approx(seed, 2, 2, &gammas);
        let samples = Samples::from_fn(grid(1.5, 25), |k| truth.eval(k)).unwrap();
        let f = fit(&samples, &FitSettings { lags: Lags::Given(gammas.to_vec()), ..FitSettings::default() }).unwrap();
        prop_assert!(max_coefficient_difference(f.realization.as_roger().unwrap(), &truth) < RECOVERY_PROPERTY_TOL);
    }
}

/// The seed's C(k) is R. T. Jones' form with poles −0.0455 and −0.3, so a two-lag Roger fit
/// of hodges_pierce_jones with those lags is exact: only round-off remains. Measured: at most
/// 9.6e-15 of |Q(3)|.
#[test]
fn jones_section_is_reproduced_to_round_off_with_its_lags() {
    const ROUND_OFF: f64 = 1e-13;
    let m = model("hodges_pierce_jones");
    let mut spec = m.rfa().clone();
    spec.set_gammas(vec![0.0455, 0.3]).unwrap();
    let f = m.fit_rfa_with(&spec).unwrap();
    within(
        "Jones section, its 2 lags: fit error",
        f.report.max_rel_error,
        ROUND_OFF,
    );
    // Off the fitted grid too.
    let scale = cmax(&m.system().q(3.0));
    for k in [0.013, 0.77, 3.0] {
        let d = cmax(&(f.realization.eval(k) - m.system().q(k)));
        within(
            &format!("Jones section, its 2 lags: off the grid at k = {k}"),
            d / scale,
            ROUND_OFF,
        );
    }
}

/// Exact Theodorsen, 4 lags by the seed's rule, k_max = 1, 40 samples: below 2 %.
/// Measured on hodges_pierce: 1.915 % (the worst element is Q_hθ near k = 0.026, where C(k)
/// turns fastest and the rule's first lag, 0.068, is too high to follow it).
#[test]
fn exact_theodorsen_four_seed_lags_are_within_two_percent() {
    const FOUR_LAG_TOL: f64 = 0.02;
    for name in common::SHIPPED_MODELS {
        let m = model(name);
        let mut spec = fluttersim::RfaSpec::default();
        spec.set_lag_rule(fluttersim::case::spec::LagRule::Seed);
        assert_eq!(
            (spec.lags(), spec.k_max(m.system()), spec.k_samples()),
            (4, 1.0, 40)
        );
        let f = m.fit_rfa_with(&spec).unwrap();
        println!(
            "{name:>20}: 4 seed lags, max rel error {:.4} %, rms {:.3e}, cond {:.0}",
            100.0 * f.report.max_rel_error,
            f.report.rms_error,
            f.report.condition_number
        );
        within(
            &format!("{name}: 4 seed lags, fit error"),
            f.report.max_rel_error,
            FOUR_LAG_TOL,
        );
        assert!(f.report.warnings.is_empty());
    }
}

/// The default fit of every shipped model (4 lags by the auto rule over the model's own speed
/// range): far below the seed rule's 1.9 %, the low-k error that dominated it gone. Measured:
/// at most 0.68 % (docs/rfa.md); bounded at 1 %, below what the seed's rule can reach.
#[test]
fn default_auto_lags_fit_within_one_percent() {
    const AUTO_LAG_TOL: f64 = 0.01;
    let mut worst: f64 = 0.0;
    for name in common::SHIPPED_MODELS {
        let m = model(name);
        let f = m.fit_rfa().unwrap();
        println!(
            "{name:>20}: {} -> max rel error {:.4} % at k = {:.4}",
            f.report.lag_choice,
            100.0 * f.report.max_rel_error,
            f.report.worst_k
        );
        worst = worst.max(f.report.max_rel_error);
        assert!(f.report.warnings.is_empty());
        assert!(
            f.report.lag_choice.contains("geometric"),
            "{name}: the default is the auto rule"
        );
    }
    within(
        "default (auto) lags: worst fit error of the shipped models",
        worst,
        AUTO_LAG_TOL,
    );
}

#[test]
fn exact_at_zero_holds() {
    let m = model("hodges_pierce");
    let f = m.fit_rfa().unwrap();
    let q0 = m.system().q0();
    within(
        "exact at k = 0: |A0 - Q(0)|",
        (f.realization.a0() - q0).abs().max(),
        EQUALITY_TOL,
    );
    // Off: A0 differs from Q(0) (the least-squares optimum is not exact there).
    let mut spec = m.rfa().clone();
    spec.set_exact_at_zero(false);
    let free = m.fit_rfa_with(&spec).unwrap();
    let missed = (free.realization.a0() - m.system().q0()).abs().max();
    println!(
        "exact at zero off: |A0 - Q(0)| = {missed:.3e}; rms {:.4e} (free) vs {:.4e} (exact at 0)",
        free.report.rms_error, f.report.rms_error
    );
    assert!(missed > 1e-6);
}

/// A spec built in code is checked when it fits: an exact point above k_max (by less than 1:
/// the test is relative, to round-off) is refused by name; one at k_max is fitted.
#[test]
fn exact_points_beyond_k_max_are_refused_when_fitting() {
    let m = model("hodges_pierce");
    let mut spec = m.rfa().clone();
    spec.set_k_max(0.8).unwrap();
    spec.set_exact_at(vec![1.2]).unwrap();
    let e = spec.fit(m.system()).unwrap_err().to_string();
    assert!(
        e.contains("exact_at[0]") && e.contains("k_max = 0.8"),
        "{e}"
    );
    spec.set_exact_at(vec![0.8]).unwrap();
    assert!(spec.fit(m.system()).is_ok());
}

#[test]
fn exact_at_chosen_reduced_frequencies_holds() {
    let m = model("hodges_pierce");
    let mut spec = m.rfa().clone();
    spec.set_exact_at(vec![0.3, 0.62]).unwrap();
    let f = m.fit_rfa_with(&spec).unwrap();
    for k in [0.3, 0.62] {
        let d = cmax(&(f.realization.eval(k) - m.system().q(k)));
        within(&format!("exact at k = {k}: |fit - Q|"), d, EQUALITY_TOL);
    }
}

/// Fixing A2 to the theoretical apparent mass: for the section Q → 2πb²k²M̂ as k → ∞ and
/// s² = −k², so A2 = −2πb²[[1, −a], [−a, ⅛ + a²]].
#[test]
fn fixed_a2_and_a1_hold() {
    let m = model("hodges_pierce");
    let (b, a) = (m.section().unwrap().semichord, m.section().unwrap().a);
    let a2 = DMatrix::from_row_slice(2, 2, &[1.0, -a, -a, 0.125 + a * a]) * (-2.0 * PI * b * b);
    let (samples, base) = q_samples_and_settings();
    let settings = FitSettings {
        fixed_a2: Some(a2.clone()),
        ..base.clone()
    };
    let f = fit(&samples, &settings).unwrap();
    within(
        "fixed A2: |A2 - theory|",
        (f.realization.a2() - &a2).abs().max(),
        EQUALITY_TOL,
    );
    println!(
        "A2 fixed to theory: max rel error {:.4}",
        f.report.max_rel_error
    );
    let a1 = f.realization.a1().clone();
    let settings = FitSettings {
        fixed_a1: Some(a1.clone()),
        ..base
    };
    let g = fit(&samples, &settings).unwrap();
    within(
        "fixed A1: |A1 - given|",
        (g.realization.a1() - &a1).abs().max(),
        EQUALITY_TOL,
    );
    // Both fixed, with A0 exact at k = 0: only the lag terms are free (the minimum-state fit
    // panicked on an empty polynomial basis here).
    let settings = FitSettings {
        fixed_a2: Some(a2.clone()),
        ..settings
    };
    for fitted in [
        fit(&samples, &settings),
        fit_minimum_state(&samples, &settings),
    ] {
        let h = fitted.unwrap();
        within(
            "both fixed: |A1 - given|",
            (h.realization.a1() - &a1).abs().max(),
            EQUALITY_TOL,
        );
        within(
            "both fixed: |A2 - theory|",
            (h.realization.a2() - &a2).abs().max(),
            EQUALITY_TOL,
        );
    }
}

#[test]
fn coefficient_bounds_hold_and_are_active() {
    let m = model("hodges_pierce");
    let free = m.fit_rfa().unwrap();
    // A0 is fixed by exact_at_zero and is not bounded; the others are.
    let largest_free = |f: &fluttersim::rfa::Fit| {
        f.realization.as_roger().unwrap().coefficients[1..]
            .iter()
            .map(|c| c.abs().max())
            .fold(0.0, f64::max)
    };
    let biggest = largest_free(&free);
    let bound = 0.7 * biggest;
    let mut spec = m.rfa().clone();
    spec.set_bound(bound).unwrap();
    let f = m.fit_rfa_with(&spec).unwrap();
    let largest = largest_free(&f);
    println!(
        "bound {bound:.4}: largest |A| {largest:.6} (free {biggest:.4}), iterations {}",
        f.report.iterations
    );
    // Interior point: feasible to its tolerance 1e-12 relative to the data scale.
    assert!(largest <= bound * (1.0 + 1e-8));
    assert!(largest >= bound * (1.0 - 1e-6), "the bound is active");
}

/// A tiny bound contradicts an exact fit at k = 0.3 and 0.6: Clarabel's status comes back
/// intact.
#[test]
fn contradictory_constraints_keep_the_solver_status() {
    let m = model("hodges_pierce");
    let mut spec = m.rfa().clone();
    spec.set_bound(1e-3).unwrap();
    spec.set_exact_at(vec![0.3, 0.6]).unwrap();
    match m.fit_rfa_with(&spec) {
        Err(FitError::NotSolved {
            status, row, col, ..
        }) => {
            println!("status {status:?} at ({row}, {col})");
            assert!(matches!(
                status,
                clarabel::solver::SolverStatus::PrimalInfeasible
                    | clarabel::solver::SolverStatus::AlmostPrimalInfeasible
            ));
        }
        other => panic!("expected NotSolved, got {other:?}"),
    }
}

#[test]
fn lag_optimization_reduces_the_error() {
    let m = model("hodges_pierce");
    let mut spec = m.rfa().clone();
    spec.set_optimize_lags(true);
    let f = m.fit_rfa_with(&spec).unwrap();
    let o = f.report.lag_optimization.as_ref().expect("reported");
    println!(
        "lag optimization: {:?} -> {:?}, objective {:.3e} -> {:.3e}",
        o.gammas_before,
        f.realization.lags(),
        o.objective_before,
        o.objective_after
    );
    assert!(o.improved);
    assert!(o.objective_after < 0.5 * o.objective_before);
    assert!(f.realization.lags().iter().all(|&g| g > 0.0));
}

#[test]
fn close_lags_warn_about_conditioning() {
    let m = model("hodges_pierce");
    let mut spec = m.rfa().clone();
    spec.set_gammas(vec![0.1, 0.10001, 0.5]).unwrap();
    let f = m.fit_rfa_with(&spec).unwrap();
    println!(
        "close lags: condition number {:.3e}",
        f.report.condition_number
    );
    assert!(f.report.condition_number > fluttersim::rfa::CONDITION_WARNING);
    assert!(
        f.report
            .warnings
            .iter()
            .any(|w| matches!(w, FitWarning::IllConditioned { .. })
                && w.to_string().contains("ill-conditioned")),
        "{:?}",
        f.report.warnings
    );
    // Clarabel ends AlmostSolved on an element of this fit (measured 2026-12-24): a typed
    // status, and a warning, never silent.
    assert_eq!(f.report.status, fluttersim::rfa::FitStatus::AlmostSolved);
    assert!(
        f.report
            .warnings
            .iter()
            .any(|w| matches!(w, FitWarning::AlmostSolved { .. })
                && w.to_string().contains("AlmostSolved")),
        "{:?}",
        f.report.warnings
    );
    let good = m.fit_rfa().unwrap();
    assert!(good.report.condition_number < 1e4);
}

/// The seed's rule γ_n = 1.7 k_max n²/(n_l + 1)²: the values for n_l = 4, k_max = 1, and
/// linear scaling with k_max (lags are reduced frequencies).
#[test]
fn seed_lag_rule() {
    let expected = [0.068, 0.272, 0.612, 1.088];
    for (g, e) in default_lags(4, 1.0).iter().zip(expected) {
        assert!((g - e).abs() < 1e-15, "{g} vs {e}");
    }
    for (a, b) in default_lags(3, 2.5).iter().zip(default_lags(3, 1.0)) {
        assert!((a - 2.5 * b).abs() < 1e-15);
    }
    assert_eq!(default_lags(6, 1.0).len(), 6);
}

fn q_samples_and_settings() -> (Samples, FitSettings) {
    let m = model("hodges_pierce");
    let k = m.rfa().sample_k(m.system());
    let samples = Samples::from_fn(k.clone(), |k| m.system().q(k)).unwrap();
    (samples, m.rfa().fit_settings(m.system(), &k).unwrap())
}

fn q_samples() -> Samples {
    q_samples_and_settings().0
}

fn expect_setting_error(settings: FitSettings, field: &str) {
    match fit(&q_samples(), &settings) {
        Err(e @ FitError::InvalidSetting { .. }) => {
            let msg = e.to_string();
            println!("{msg}");
            assert!(msg.contains(field), "{msg}");
            assert!(msg.contains("expected"), "{msg}");
        }
        other => panic!("expected InvalidSetting for {field}, got {other:?}"),
    }
}

#[test]
fn bad_lags_are_rejected() {
    for (g, field) in [
        (vec![0.1, 0.1], "gammas[1]"),
        (vec![0.1, -0.3], "gammas[1]"),
        (vec![f64::NAN], "gammas[0]"),
        (vec![0.0], "gammas[0]"),
    ] {
        expect_setting_error(
            FitSettings {
                lags: Lags::Given(g),
                ..FitSettings::default()
            },
            field,
        );
    }
    expect_setting_error(
        FitSettings {
            k_max: 0.0,
            ..FitSettings::default()
        },
        "k_max",
    );
    expect_setting_error(
        FitSettings {
            bound: Some(-1.0),
            ..FitSettings::default()
        },
        "bound",
    );
    // A weight of zero drops its sample from the fit: refused like a negative one or NaN, and
    // so is a weight list of the wrong length.
    let n = q_samples().k().len();
    for (bad, field) in [
        (0.0, "weights[3]"),
        (-1.0, "weights[3]"),
        (f64::NAN, "weights[3]"),
    ] {
        let mut w = vec![1.0; n];
        w[3] = bad;
        expect_setting_error(
            FitSettings {
                weights: Some(w),
                ..FitSettings::default()
            },
            field,
        );
    }
    expect_setting_error(
        FitSettings {
            weights: Some(vec![1.0; n - 1]),
            ..FitSettings::default()
        },
        "weights",
    );
    expect_setting_error(
        FitSettings {
            exact_at: vec![0.123],
            ..FitSettings::default()
        },
        "exact_at[0]",
    );
    expect_setting_error(
        FitSettings {
            exact_at: vec![0.0],
            ..FitSettings::default()
        },
        "exact_at[0]",
    );
    expect_setting_error(
        FitSettings {
            fixed_a2: Some(DMatrix::zeros(3, 3)),
            ..FitSettings::default()
        },
        "fixed_a2",
    );
}

#[test]
fn bad_samples_are_rejected() {
    let z = || DMatrix::from_element(2, 2, Complex64::new(1.0, 0.0));
    for (k, field) in [
        (vec![0.0, -0.1], "k[1]"),
        (vec![0.0, f64::INFINITY], "k[1]"),
        (vec![0.0, 0.5, 0.5], "increasing order"),
        (vec![0.0, 0.5, 0.2], "increasing order"),
        (vec![], "one or more samples"),
    ] {
        let n = k.len();
        let e = Samples::new(k, (0..n).map(|_| z()).collect()).unwrap_err();
        assert!(e.to_string().contains(field), "{e}");
    }
    let e = Samples::new(vec![0.0, 1.0], vec![z(), DMatrix::zeros(3, 2)]).unwrap_err();
    assert!(e.to_string().contains("shape"), "{e}");
    let mut bad = z();
    bad[(0, 1)] = Complex64::new(f64::NAN, 0.0);
    let e = Samples::new(vec![0.0, 1.0], vec![z(), bad]).unwrap_err();
    assert!(e.to_string().contains("finite"), "{e}");
}

#[test]
fn too_few_samples_and_missing_zero_sample() {
    let s = Samples::from_fn(vec![0.0, 0.5, 1.0], |_| {
        DMatrix::from_element(1, 1, Complex64::new(1.0, 0.2))
    })
    .unwrap();
    // 5 real equations for 7 coefficients.
    assert!(matches!(
        fit(&s, &FitSettings::default()),
        Err(FitError::TooFewSamples {
            equations: 5,
            unknowns: 7
        })
    ));
    let s = Samples::from_fn(grid(1.0, 20).into_iter().skip(1).collect(), |_| {
        DMatrix::from_element(1, 1, Complex64::new(1.0, 0.2))
    })
    .unwrap();
    let e = fit(&s, &FitSettings::default()).unwrap_err();
    assert!(e.to_string().contains("a sample at k = 0"), "{e}");
}

#[test]
fn bad_rfa_blocks_in_model_files() {
    let text = std::fs::read_to_string(common::repo_path("models/hodges_pierce.json")).unwrap();
    let with = |rfa: &str| text.replacen("\"air\"", &format!("\"rfa\": {rfa},\n  \"air\""), 1);
    for (rfa, needle) in [
        (r#"{"gammas": [0.1, 0.1]}"#, "rfa.gammas[1]"),
        (r#"{"gammas": [0.1, 0.2], "lags": 3}"#, "rfa.lags"),
        (r#"{"k_max": -1}"#, "rfa.k_max"),
        (r#"{"k_samples": 1}"#, "rfa.k_samples"),
        (r#"{"exact_at": [5.0]}"#, "rfa.exact_at[0]"),
        (r#"{"k_max": 0.8, "exact_at": [1.2]}"#, "rfa.exact_at[0]"),
        (r#"{"lag": 4}"#, "unknown field `lag`"),
        (r#"{"fixed_a1": [[1, 2]]}"#, "rfa.fixed_a1"),
        (
            r#"{"fixed_a2": [[1, 0], [0, 1]], "apparent_mass_a2": true}"#,
            "rfa.apparent_mass_a2",
        ),
    ] {
        let e = fluttersim::Model::from_json_str(&with(rfa), "m.json").unwrap_err();
        let msg = format!(
            "{e}: {}",
            std::error::Error::source(&e)
                .map(|s| s.to_string())
                .unwrap_or_default()
        );
        assert!(
            msg.contains(needle) && msg.contains("m.json"),
            "{rfa}: {msg}"
        );
    }
    let ok = fluttersim::Model::from_json_str(
        &with(r#"{"lags": 2, "k_max": 0.8, "k_samples": 30, "exact_at": [0.4]}"#),
        "m.json",
    )
    .unwrap();
    assert_eq!(ok.rfa().lags(), 2);
    assert_eq!(ok.rfa().gammas(), None);
    assert_eq!(ok.rfa().sample_k(ok.system()).len(), 31);
    let given =
        fluttersim::Model::from_json_str(&with(r#"{"gammas": [0.2, 0.05]}"#), "m.json").unwrap();
    assert_eq!(given.rfa().gammas(), Some(&[0.2, 0.05][..]));
    assert_eq!(given.rfa().lags(), 2);
    // The apparent mass from the file equals the independent formula of `fixed_a2_and_a1_hold`
    // and is honoured by the fit.
    let am =
        fluttersim::Model::from_json_str(&with(r#"{"apparent_mass_a2": true}"#), "m.json").unwrap();
    let (b, a) = (am.section().unwrap().semichord, am.section().unwrap().a);
    let theory = DMatrix::from_row_slice(2, 2, &[1.0, -a, -a, 0.125 + a * a]) * (-2.0 * PI * b * b);
    assert!((am.rfa().fixed_a2().unwrap() - &theory).abs().max() < 1e-14);
    let f = am.fit_rfa().unwrap();
    assert!((f.realization.a2() - &theory).abs().max() < EQUALITY_TOL);
    let fixed = fluttersim::Model::from_json_str(
        &with(r#"{"fixed_a1": [[0.5, 0], [0, -0.25]]}"#),
        "m.json",
    )
    .unwrap();
    let f = fixed.fit_rfa().unwrap();
    assert!(
        (f.realization.a1() - DMatrix::from_row_slice(2, 2, &[0.5, 0.0, 0.0, -0.25]))
            .abs()
            .max()
            < EQUALITY_TOL
    );
}

/// The QP (Clarabel) solves the least-squares problem it is given to the solver's precision:
/// with A0 = Q(0) fixed and nothing else constrained, its coefficients equal the plain least
/// squares of the remaining terms, solved independently here by SVD, element by element
/// (default settings, weighted): on the section (hodges_pierce, 5.5e-12 measured relative to
/// the largest coefficient) and on the wing as a modal table (tabulated Q in wind-off
/// coordinates, 8.3e-14).
#[test]
fn the_qp_solution_is_the_least_squares_solution() {
    // Each about 10x what is measured.
    qp_is_least_squares("hodges_pierce", 5e-11);
    qp_is_least_squares("wind_tunnel_wing_modal", 1e-12);
}

fn qp_is_least_squares(name: &str, rtol: f64) {
    let m = model(name);
    let k = m.rfa().sample_k(m.system());
    let samples = Samples::from_fn(k.clone(), |k| m.system().q(k)).unwrap();
    let settings = m.rfa().fit_settings(m.system(), &k).unwrap();
    assert!(settings.exact_at_zero && settings.exact_at.is_empty() && settings.bound.is_none());
    // The model's weights per sample (1/|Q(k)|, the error made relative) scale its two rows.
    let w = settings.weights.clone().unwrap();
    let f = fit(&samples, &settings).unwrap();
    let roger = f.realization.as_roger().unwrap();
    let (k, q) = (samples.k(), samples.values());
    let zero = k.iter().position(|&k| k == 0.0).unwrap();
    // Columns: A1 (ik), A2 (-k²), lag j (ik/(ik + γj)); rows: Re and Im at each k.
    let basis = |k: f64| -> Vec<Complex64> {
        let s = Complex64::new(0.0, k);
        [s, s * s]
            .into_iter()
            .chain(roger.gammas.iter().map(|&g| s / (s + g)))
            .collect()
    };
    let terms = 2 + roger.gammas.len();
    let a = DMatrix::from_fn(2 * k.len(), terms, |r, c| {
        let z = w[r / 2] * basis(k[r / 2])[c];
        if r % 2 == 0 {
            z.re
        } else {
            z.im
        }
    });
    let svd = a.svd(true, true);
    let (rows, cols) = samples.shape();
    let scale = roger
        .coefficients
        .iter()
        .map(|m| m.abs().max())
        .fold(0.0, f64::max);
    let mut worst = 0.0_f64;
    for i in 0..rows {
        for j in 0..cols {
            let a0 = q[zero][(i, j)].re;
            let b = nalgebra::DVector::from_fn(2 * k.len(), |r, _| {
                let z = w[r / 2] * (q[r / 2][(i, j)] - a0);
                if r % 2 == 0 {
                    z.re
                } else {
                    z.im
                }
            });
            let x = svd.solve(&b, 1e-14).unwrap();
            worst = worst.max((roger.coefficients[0][(i, j)] - a0).abs());
            for t in 0..terms {
                worst = worst.max((roger.coefficients[t + 1][(i, j)] - x[t]).abs());
            }
        }
    }
    within(
        &format!("{name}: QP vs SVD least squares"),
        worst / scale,
        rtol,
    );
}
