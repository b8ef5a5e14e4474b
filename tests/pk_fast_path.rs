//! The fast p-k path of large models (issue 29) against the full eigenproblem. Above 12
//! coordinates p-k finds each root of frequency matching by n×n inverse iteration from its
//! guess ([`PkProblem::solve`]), and a sweep's first row computes the shape of only those
//! candidates that can be the best match; [`PkProblem::solve_full`] takes every root from the
//! 2n×2n companion eigenproblem instead. Started from the sweep's root, the full solve must
//! find the same root, and no two modes of a row may share one (the failure of an earlier
//! fast path: two of Goland's modes on one root at 340 m/s).

mod common;

use common::{model, within};
use fluttersim::stability::pk::{pk_sweep, PkProblem};

/// Largest |p_fast − p_full| / |p_full| over the compared roots of the 50-mode wing. Both stop
/// frequency matching at `max(PK_KTOL, 256 ε ω_max/|p|)` of k: a mode far below the highest
/// (this wing's frequencies span three decades) is matched only to some 1e-11 of its k, and
/// the two paths stop at different iterates within that (measured: 1.5e-10, 2026-12-25).
const ROOT_RTOL: f64 = 1.5e-9;
/// Smallest distance of two roots of a row, relative to the highest wind-off frequency, that
/// still counts as two roots (p-k's own `merged` test: 1e-8).
const DISTINCT: f64 = 1e-8;

#[test]
fn fast_pk_roots_are_the_full_eigenproblems_on_the_50_mode_wing() {
    let m = model("goland_50modes");
    let system = m.system().without_hysteretic_damping();
    let speeds: Vec<f64> = (0..14).map(|i| 5.0 + 15.0 * f64::from(i)).collect();
    let sweep = pk_sweep(&system, &speeds).unwrap();
    let problem = PkProblem::new(&system).unwrap();
    let omega_max = system.omega_max();
    let mut worst: f64 = 0.0;
    let mut closest = f64::INFINITY;
    // The first row (the candidates' shapes pruned), one in the middle and the last.
    for i in [0, speeds.len() / 2, speeds.len() - 1] {
        let row = &sweep.roots[i];
        for (j, (root, mode)) in row.iter().zip(&sweep.mode_names).enumerate() {
            let full = problem.solve_full(sweep.speeds[i], root.p, mode).unwrap();
            worst = worst.max((root.p - full.p).norm() / full.p.norm());
            for other in &row[j + 1..] {
                closest = closest.min((root.p - other.p).norm() / omega_max);
            }
        }
    }
    within(
        "fast p-k roots against the full eigenproblem (relative)",
        worst,
        ROOT_RTOL,
    );
    assert!(
        closest > DISTINCT,
        "two modes of a row on one root: {closest:.3e} of ω_max apart"
    );
}

/// The first-order form has no full path of its own: asking for one is an error naming the
/// form, not a panic.
#[test]
fn the_full_path_refuses_the_first_order_form() {
    let m = model("goland");
    let system = m.system();
    let problem =
        PkProblem::with_form(system, fluttersim::stability::pk::PkForm::FirstOrder).unwrap();
    let e = problem
        .solve_full(100.0, num_complex::Complex64::new(0.0, 50.0), "bending1")
        .unwrap_err()
        .to_string();
    assert!(e.contains("first-order"), "{e}");
}
