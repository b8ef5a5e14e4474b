//! The fast state-space sweep of large models (issue 29) against a full eigensolve at every
//! speed: the n structural roots continued on their n×n problem from A(U) = A₀ + U A₁ + U² A₂
//! (a [`SpeedExpansion`], no state space assembled per speed), a full eigensolve only every
//! `CHECK_EVERY` requested speeds, at the ends and where a continuation fails. Same roots,
//! same crossings, to the full solve's own accuracy; and the expansion is the assembled A.

mod common;

use common::{model, repo_path, within};
use fluttersim::stability::sweep::{
    statespace_sweep_with, EigenSweep, Solver, SweepStatus, CHECK_EVERY,
};
use fluttersim::statespace::{Hysteretic, SpeedExpansion, StateSpace};
use fluttersim::Model;

/// Largest relative difference between the roots of two sweeps at their common speeds.
fn worst_root_difference(a: &EigenSweep, b: &EigenSweep) -> f64 {
    let mut worst: f64 = 0.0;
    for (ma, mb) in a.modes.iter().zip(&b.modes) {
        assert_eq!(ma.name, mb.name);
        for pa in &ma.points {
            if let Some(pb) = mb
                .points
                .iter()
                .find(|pb| (pa.speed - pb.speed).abs() <= 1e-12 * pb.speed)
            {
                worst = worst.max((pa.eigenvalue - pb.eigenvalue).norm() / pb.eigenvalue.norm());
            }
        }
    }
    worst
}

/// Both sweeps of `m` over `speeds`, `fast` against [`Solver::Full`]; their root and crossing
/// differences checked to `roots_rtol` and `crossing_rtol`.
fn fast_equals_full(
    m: &Model,
    speeds: &[f64],
    fast: Solver,
    roots_rtol: f64,
    crossing_rtol: f64,
) -> EigenSweep {
    let fit = m.fit_rfa().unwrap();
    let run = |solver: Solver| {
        statespace_sweep_with(m.system(), &fit.realization, speeds, solver, &mut |_, _| {}).unwrap()
    };
    let (a, b) = (run(fast), run(Solver::Full));
    // The requested speeds are the same; either may have inserted others (the full sweep of the
    // 50-mode wing re-tracks its 136–138 m/s step in 16 substeps after a jump between roots
    // there, which the continued one does not make), compared where both have them.
    let asked = |s: &EigenSweep| -> Vec<f64> {
        s.speeds
            .iter()
            .zip(&s.requested)
            .filter(|(_, r)| **r)
            .map(|(u, _)| *u)
            .collect()
    };
    assert_eq!(asked(&a), asked(&b), "{}: the requested speeds", m.name());
    let worst = worst_root_difference(&a, &b);
    println!(
        "{}: fast vs full: roots {worst:.2e}; flutter {:?} vs {:?}; {:?}, {} fallbacks",
        m.name(),
        a.flutter
            .iter()
            .map(|p| (p.speed, p.frequency))
            .collect::<Vec<_>>(),
        b.flutter
            .iter()
            .map(|p| (p.speed, p.frequency))
            .collect::<Vec<_>>(),
        a.statistics,
        a.continuation_fallbacks
    );
    within(
        &format!("{}: fast vs full sweep, roots", m.name()),
        worst,
        roots_rtol,
    );
    assert_eq!(a.flutter.len(), b.flutter.len(), "{}", m.name());
    for (p, q) in a.flutter.iter().zip(&b.flutter) {
        assert_eq!(p.mode, q.mode);
        within(
            &format!("{}: fast vs full, flutter speed of {}", m.name(), p.mode),
            common::rel(p.speed, q.speed),
            crossing_rtol,
        );
        within(
            &format!(
                "{}: fast vs full, flutter frequency of {}",
                m.name(),
                p.mode
            ),
            common::rel(p.frequency, q.frequency),
            crossing_rtol,
        );
    }
    assert_eq!(
        b.statistics.continued_roots, 0,
        "the full sweep continues nothing"
    );
    assert_eq!(a.divergence, b.divergence, "{}: divergence", m.name());
    assert_eq!(a.status, b.status, "{}: status", m.name());
    a
}

/// Goland's wing with 25 + 25 modes (300 states), the shipped model, over 100 speeds from 2 to
/// 200 m/s through its flutter at 136.79 m/s: the continued sweep's roots equal the full
/// solves' to the full solve's accuracy (a QR iteration on a matrix with ‖A‖ ≈ 7e9 gives its
/// eigenvalues to ε‖A‖, 1e-8 relative near 100 rad/s: measured 2.05e-8), the flutter speed and
/// frequency to what those roots allow (measured 5.8e-10 and 6.8e-10; the issue asks 1e-6).
/// It takes 3 full solves (where tracking starts, the first speed and the last) and continues
/// every other root: a performance tripwire.
#[test]
fn goland_50_modes_continued_equals_full() {
    const ROOTS_RTOL: f64 = 2e-7;
    const CROSSING_RTOL: f64 = 5e-9;
    let m = Model::from_path(repo_path("models/goland_50modes.json")).unwrap();
    let speeds: Vec<f64> = (1..=100).map(|i| 2.0 * f64::from(i)).collect();
    let a = fast_equals_full(&m, &speeds, Solver::Auto, ROOTS_RTOL, CROSSING_RTOL);
    assert_eq!(a.continuation_fallbacks, 0);
    let requested_checks = speeds.len().div_ceil(CHECK_EVERY) + 1;
    // The first state (its lowest speed) and each check, plus the crossings' refinement and
    // the jumps' re-tracking if any: a handful, against 100 speeds.
    assert!(
        a.statistics.full_solves <= requested_checks + 4,
        "{:?}",
        a.statistics
    );
    assert!(a.statistics.continued_roots >= 50 * (speeds.len() - requested_checks));
}

/// The kept factorizations (issue 29: each continued root iterates with the LU of T(σ) from an
/// earlier speed while that converges in a few iterations) on the fine grid of the 1000-speed
/// command, 0.2 m/s, through the 50-mode wing's flutter at 136.79 m/s: the roots equal the
/// full solves' at every speed to the full solve's accuracy (see above; measured 2.44e-8 with
/// the extrapolated start shapes, 1.5e-8 before), the flutter speed and frequency to 1e-6 as
/// the issue asks (measured 5.3e-9 and 2.2e-9), and T is factored for 1571 of 8950 continued
/// roots (1604 before; asserted: at most a quarter; without the kept factorizations every
/// continued root factors).
#[test]
fn goland_50_modes_fine_steps_keep_their_factorizations() {
    const ROOTS_RTOL: f64 = 2e-7;
    const CROSSING_RTOL: f64 = 1e-6;
    let m = Model::from_path(repo_path("models/goland_50modes.json")).unwrap();
    let speeds: Vec<f64> = (0..=150).map(|i| 120.0 + 0.2 * f64::from(i)).collect();
    let a = fast_equals_full(&m, &speeds, Solver::Auto, ROOTS_RTOL, CROSSING_RTOL);
    assert_eq!(a.continuation_fallbacks, 0);
    assert_eq!(a.flutter.len(), 1, "{:?}", a.flutter);
    let s = a.statistics;
    assert!(
        s.continued_roots >= 50 * (speeds.len() - 3),
        "{s:?}: every root continued"
    );
    assert!(s.factorizations * 4 <= s.continued_roots, "{s:?}");
}

/// The whole 1000-speed command's sweep (0.2 to 200 m/s, 0.2 m/s apart) of the 50-mode wing,
/// continued with kept factorizations (each with its normalization vector and z = T(σ)⁻ᴴv, so
/// a kept root costs no adjoint solve), against a full eigensolve at every speed: the roots to
/// 1e-6 (measured 1.26e-7, at the low speeds where the smallest roots are ε‖A‖ from the full
/// solve's), the flutter speed and frequency to 1e-6 as the issue asks (measured 5.3e-9 and
/// 2.2e-9), the same divergence points (from det(K − qA₀) = 0, none below 200 m/s); no fallback,
/// every iteration converged, and T factored for at most a tenth of the continued roots
/// (measured 1 660 of 51 350: a performance tripwire), in at most 2.5 iterations a root
/// (measured 2.06, 105 640 iterations, with the start shapes extrapolated from the last two
/// speeds; 2.93 from the previous shape alone).
#[test]
fn goland_50_modes_whole_command_sweep_equals_full() {
    const ROOTS_RTOL: f64 = 1e-6;
    const CROSSING_RTOL: f64 = 1e-6;
    let m = Model::from_path(repo_path("models/goland_50modes.json")).unwrap();
    let speeds: Vec<f64> = (1..=1000).map(|i| 0.2 * f64::from(i)).collect();
    let a = fast_equals_full(&m, &speeds, Solver::Auto, ROOTS_RTOL, CROSSING_RTOL);
    assert_eq!(a.continuation_fallbacks, 0);
    assert_eq!(a.status, SweepStatus::Converged);
    assert_eq!(a.flutter.len(), 1, "{:?}", a.flutter);
    let s = a.statistics;
    assert!(s.continued_roots >= 50 * (speeds.len() - 3), "{s:?}");
    assert!(s.factorizations * 10 <= s.continued_roots, "{s:?}");
    assert!(
        s.continuation_iterations * 2 <= s.continued_roots * 5,
        "{s:?}: iterations a root"
    );
}

/// The same on a 2-DOF section (Hodges & Pierce's, 1000 speeds 3 mm/s apart through its
/// flutter at 2.18), forced to continue: the full solves' roots to 1e-10 (measured 8.4e-15),
/// the flutter speed and frequency to 1e-6 as the issue asks (measured 2.7e-13 and 1.9e-13).
/// Its roots move fast for their 2 % reach: T is factored for 1765 of 2070 continued roots
/// (a 2×2 LU costs nothing), so only that some factorizations are kept is asserted.
#[test]
fn a_two_dof_section_keeps_its_factorizations() {
    const ROOTS_RTOL: f64 = 1e-10;
    const CROSSING_RTOL: f64 = 1e-6;
    let m = model("hodges_pierce");
    let speeds: Vec<f64> = (1..=1000).map(|i| 0.003 * f64::from(i) + 0.007).collect();
    let a = fast_equals_full(&m, &speeds, Solver::Continuation, ROOTS_RTOL, CROSSING_RTOL);
    assert!(!a.flutter.is_empty());
    let s = a.statistics;
    assert!(s.continued_roots > 0, "{s:?}");
    assert!(s.factorizations < s.continued_roots, "{s:?}");
}

/// A doublet-lattice table (DLR's PanelAero, tests/data/dlm_*.json: modal models whose Q(k) is
/// tabulated and interpolated), forced to continue: the same roots and crossings as full
/// solves, to the same accuracy (measured: plate 1.3e-13 roots, 1.5e-14 crossing; the free
/// wing's rigid-body modes leave an untracked root at zero that round-off puts on the unstable
/// side, so its sweep solves nearly every speed in full, as it should: identical).
#[test]
fn dlm_tables_continued_equal_full() {
    const ROOTS_RTOL: f64 = 1e-10;
    const CROSSING_RTOL: f64 = 1e-10;
    for name in ["dlm_free_wing", "dlm_plate"] {
        let m = Model::from_path(repo_path(&format!("tests/data/{name}.json"))).unwrap();
        let speeds = m.sweep().speeds();
        let a = fast_equals_full(&m, &speeds, Solver::Continuation, ROOTS_RTOL, CROSSING_RTOL);
        assert!(
            a.statistics.continued_roots > 0,
            "{name}: {:?}",
            a.statistics
        );
    }
}

/// A(U) from the speed expansion is the assembled state space's A to round-off (1e-14 of its
/// largest entry; measured 2.2e-16), with and without hysteretic damping in either time-domain
/// form, and the expansion's n×n parts are its first block row.
#[test]
fn speed_expansion_is_the_assembled_matrix() {
    const SAME_RTOL: f64 = 1e-14;
    for (name, hs) in [
        ("goland", vec![Hysteretic::Omit]),
        (
            "ha145a_cg45",
            vec![
                Hysteretic::Omit,
                Hysteretic::Modal,
                Hysteretic::AtFrequency(17.0),
            ],
        ),
    ] {
        let m = model(name);
        let fit = m.fit_rfa().unwrap();
        let e = SpeedExpansion::new(m.system(), &fit.realization).unwrap();
        let n = m.system().dof();
        for &h in &hs {
            for u in [0.3, 0.5 * m.sweep().stop(), 1.7 * m.sweep().stop()] {
                let ss = StateSpace::assemble(m.system(), &fit.realization, None, u, h).unwrap();
                let a = e.a(u, h).unwrap();
                let scale = ss.a().amax();
                let diff = (&a - ss.a()).amax() / scale;
                within(
                    &format!("{} at U = {u} ({h:?}): expansion vs assembly", m.name()),
                    diff,
                    SAME_RTOL,
                );
                let (r0, r1, poles) = e.parts(u, h).unwrap();
                assert_eq!(r0, a.view((0, 0), (n, n)).into_owned());
                assert_eq!(r1, a.view((0, n), (n, n)).into_owned());
                assert_eq!(poles.len(), ss.pole_groups().len());
                for ((p, w), (q, v)) in poles.iter().zip(ss.pole_groups()) {
                    assert!((p - q).abs() <= 1e-14 * q.abs(), "{p} vs {q}");
                    within("pole group", (w - v).amax() / scale, SAME_RTOL);
                }
            }
        }
    }
}

/// Bad input to the expansion is an error naming it: a speed that is not finite and > 0, a
/// hysteretic frequency that is not (on a model with g > 0).
#[test]
fn speed_expansion_refuses_bad_speeds() {
    let m = model("ha145a_cg45");
    let fit = m.fit_rfa().unwrap();
    let e = SpeedExpansion::new(m.system(), &fit.realization).unwrap();
    for u in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let err = e.a(u, Hysteretic::Omit).unwrap_err().to_string();
        assert!(err.contains("speed"), "{err}");
        assert!(e.parts(u, Hysteretic::Omit).is_err());
    }
    for w in [0.0, -3.0, f64::NAN] {
        let err = e
            .parts(10.0, Hysteretic::AtFrequency(w))
            .unwrap_err()
            .to_string();
        assert!(err.contains("frequency"), "{err}");
    }
}
