//! n-DOF modal models: the same physics tabulated, in other coordinates, or stacked gives the
//! same answer; an exactly rational Q(k) is recovered and state space = p-k = determinant;
//! rigid-body and in-plane modes; shapes from 1 to 10 DOF.

mod common;

use common::{model, rel, within};
use fluttersim::aero::table::Interpolation;
use fluttersim::aero::Aero;
use fluttersim::aero::RationalApprox;
use fluttersim::case::spec::Weighting;
use fluttersim::linalg::eigen_real;
use fluttersim::stability::determinant::{determinant_flutter, DeterminantSettings};
use fluttersim::stability::pk::{flutter_mode_shape, pk_sweep};
use fluttersim::stability::sweep::statespace_sweep;
use fluttersim::stability::FlutterPoint;
use fluttersim::statespace::{mac, Hysteretic, StateSpace};
use fluttersim::{AeroelasticSystem, RfaSpec, Structure, UnitSystem};
use nalgebra::DMatrix;

/// xorshift64*: deterministic numbers without a rand dependency.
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

fn first_in(points: &[FlutterPoint], lo: f64, hi: f64) -> Option<FlutterPoint> {
    points
        .iter()
        .find(|p| p.speed >= lo && p.speed <= hi && p.onset != Some(false))
        .cloned()
}

fn determinant_first(s: &AeroelasticSystem, lo: f64, hi: f64, k: (f64, f64)) -> FlutterPoint {
    let d = determinant_flutter(
        s,
        &DeterminantSettings {
            k_min: k.0,
            k_max: k.1,
            ..DeterminantSettings::default()
        },
    )
    .unwrap();
    d.into_iter()
        .find(|p| p.speed >= lo && p.speed <= hi)
        .expect("a determinant crossing")
}

fn sweep_of(
    s: &AeroelasticSystem,
    spec: &RfaSpec,
    speeds: &[f64],
) -> fluttersim::stability::sweep::EigenSweep {
    let fit = spec.fit(s).unwrap();
    statespace_sweep(s, &fit.realization, speeds, &mut |_, _| {}).unwrap()
}

/// The default wing written as a modal table of its own Q(k) at 41 knots on [0, 2]
/// (mass-normalised wind-off modes as coordinates, as a panel code would hand it over): p-k,
/// determinant and state space reproduce the section's flutter. p-k and the determinant see
/// only the interpolation (cubic spline, h = 0.05: measured 5.7e-6 on the speed, 1.7e-5 on the
/// frequency); the state space fits the table's own knots with the default (auto) lags:
/// measured 5.9e-4 from the exact p-k.
#[test]
fn section_written_as_a_modal_table_reproduces_its_flutter() {
    const INTERPOLATION_RTOL: f64 = 2e-4;
    const FIT_SPEED_RTOL: f64 = 6e-3;
    const FIT_FREQUENCY_RTOL: f64 = 2.5e-2;
    let m = model("wind_tunnel_wing");
    let section = m.system();
    let modes = section.wind_off_modes();
    let phi = DMatrix::from_fn(2, 2, |i, j| modes[j].shape[i]);
    let names: Vec<String> = modes.iter().map(|m| m.name.clone()).collect();
    let k: Vec<f64> = (0..=40).map(|i| 0.05 * i as f64).collect();
    let table = section
        .transformed(&phi, names)
        .unwrap()
        .tabulated(&k, Interpolation::Spline)
        .unwrap();
    // Mass-normalised: M = I, K = diag(ω²).
    assert!(
        (table.structure().mass() - DMatrix::identity(2, 2))
            .abs()
            .max()
            < 1e-12
    );
    let speeds = m.sweep().speeds();
    let pk_s = pk_sweep(section, &speeds).unwrap().flutter[0].clone();
    let pk_t = pk_sweep(&table, &speeds).unwrap().flutter[0].clone();
    let det_s = determinant_first(section, 1.0, 30.0, (0.01, 2.0));
    let det_t = determinant_first(&table, 1.0, 30.0, (0.01, 2.0));
    let ss_s = sweep_of(section, m.rfa(), &speeds).flutter[0].clone();
    let ss_t = sweep_of(&table, &RfaSpec::default(), &speeds).flutter[0].clone();
    println!(
        "section: p-k {:.9} det {:.9} ss {:.9}; table: p-k {:.9} det {:.9} ss {:.9}",
        pk_s.speed, det_s.speed, ss_s.speed, pk_t.speed, det_t.speed, ss_t.speed
    );
    println!(
        "table vs section: p-k {:.2e}, det {:.2e}, ss {:.2e} (speed); p-k {:.2e} (frequency)",
        rel(pk_t.speed, pk_s.speed),
        rel(det_t.speed, det_s.speed),
        rel(ss_t.speed, ss_s.speed),
        rel(pk_t.frequency, pk_s.frequency)
    );
    within(
        "section as a table: p-k speed vs the section",
        rel(pk_t.speed, pk_s.speed),
        INTERPOLATION_RTOL,
    );
    within(
        "section as a table: p-k frequency vs the section",
        rel(pk_t.frequency, pk_s.frequency),
        INTERPOLATION_RTOL,
    );
    within(
        "section as a table: determinant speed vs the section",
        rel(det_t.speed, det_s.speed),
        INTERPOLATION_RTOL,
    );
    println!(
        "state space on the table vs exact p-k: {:.2e} (speed), {:.2e} (frequency)",
        rel(ss_t.speed, pk_s.speed),
        rel(ss_t.frequency, pk_s.frequency)
    );
    within(
        "section as a table: state-space speed vs exact p-k",
        rel(ss_t.speed, pk_s.speed),
        FIT_SPEED_RTOL,
    );
    within(
        "section as a table: state-space frequency vs exact p-k",
        rel(ss_t.frequency, pk_s.frequency),
        FIT_FREQUENCY_RTOL,
    );
}

/// The section in other coordinates q = Φη (Φ a random invertible matrix): the fit samples the
/// same Q at the same k and is covariant (exact constraints and the relative weights ‖L⁻¹QL⁻ᵀ‖
/// are invariant), so the state-space eigenvalues are the same to round-off (measured 2.1e-14
/// relative), and so are flutter speeds by every method (1e-14).
#[test]
fn other_coordinates_give_identical_eigenvalues() {
    const ROUND_OFF: f64 = 2e-13;
    for name in ["wind_tunnel_wing", "ha145a_cg45"] {
        let m = model(name);
        let s = m.system();
        let mut rng = Rng(17);
        let phi = DMatrix::from_fn(2, 2, |i, j| rng.next() + if i == j { 2.0 } else { 0.0 });
        let t = s
            .transformed(&phi, vec!["eta1".into(), "eta2".into()])
            .unwrap();
        let (fs, ft) = (m.rfa().fit(s).unwrap(), m.rfa().fit(&t).unwrap());
        let mut worst: f64 = 0.0;
        for u in [0.3, 0.7, 1.0, 1.3].map(|f| f * m.sweep().stop() * 0.7) {
            let eig = |sys: &AeroelasticSystem, fit: &fluttersim::rfa::Fit| {
                let ss = StateSpace::assemble(sys, &fit.realization, None, u, Hysteretic::Modal)
                    .unwrap();
                let mut e = fluttersim::linalg::eigenvalues_real(ss.a(), String::new).unwrap();
                e.sort_by(|a, b| a.im.total_cmp(&b.im).then(a.re.total_cmp(&b.re)));
                e
            };
            let (a, b) = (eig(s, &fs), eig(&t, &ft));
            let scale = a.iter().map(|z| z.norm()).fold(0.0, f64::max);
            for (x, y) in a.iter().zip(&b) {
                worst = worst.max((x - y).norm() / scale);
            }
        }
        let speeds = m.sweep().speeds();
        let (ps, pt) = (
            pk_sweep(s, &speeds).unwrap(),
            pk_sweep(&t, &speeds).unwrap(),
        );
        let (ss, st) = (
            sweep_of(s, m.rfa(), &speeds),
            sweep_of(&t, m.rfa(), &speeds),
        );
        println!(
            "{name}: eigenvalues differ by {worst:.2e} (relative); flutter p-k {:.3e}, state space {:.3e}",
            rel(pt.flutter[0].speed, ps.flutter[0].speed),
            rel(st.flutter[0].speed, ss.flutter[0].speed)
        );
        within(
            &format!("{name} in other coordinates: state-space eigenvalues"),
            worst,
            ROUND_OFF,
        );
        within(
            "other coordinates: p-k flutter speed",
            rel(pt.flutter[0].speed, ps.flutter[0].speed),
            ROUND_OFF,
        );
        within(
            "other coordinates: state-space flutter speed",
            rel(st.flutter[0].speed, ss.flutter[0].speed),
            ROUND_OFF,
        );
        // The physical outputs are the same in both coordinates: h/F of the FRF.
        let g = fluttersim::frf::exact_frf(s, 10.0, 20.0).unwrap();
        let h = fluttersim::frf::exact_frf(&t, 10.0, 20.0).unwrap();
        assert!((&g - &h).norm() < ROUND_OFF * g.norm());
    }
}

/// Two uncoupled sections (Dimitriadis' two wings, same semichord and density) stacked as one
/// 4-DOF model: p-k and the determinant find each section's own crossing (measured 7e-16);
/// with uniform weights and the same lags the stack's fit is the two fits side by side and the
/// state space reproduces each section's crossing to round-off (2.9e-14); with the default
/// relative weights (whose measure of Q is the stack's) within the fit error (1.1e-5).
#[test]
fn stacked_sections_reproduce_each_section() {
    const ROUTES_RTOL: f64 = 3e-13;
    const RELATIVE_WEIGHTS_RTOL: f64 = 1e-4;
    let (a, b) = (model("dimitriadis_book"), model("dimitriadis_dn"));
    let stack =
        AeroelasticSystem::stacked("two_wings", &[a.system().clone(), b.system().clone()]).unwrap();
    assert_eq!(stack.dof(), 4);
    let speeds: Vec<f64> = (1..=160).map(|i| 0.5 * i as f64).collect();
    let pk = pk_sweep(&stack, &speeds).unwrap();
    // The same lags for the stack and the parts (the auto rule would choose from each one's own
    // frequencies).
    let lags = vec![0.01, 0.04, 0.15, 0.6];
    let mut uniform = RfaSpec::default();
    uniform.set_weighting(Weighting::Uniform);
    uniform.set_gammas(lags.clone()).unwrap();
    let ss_u = sweep_of(&stack, &uniform, &speeds);
    let mut relative = RfaSpec::default();
    relative.set_gammas(lags).unwrap();
    let ss_r = sweep_of(&stack, &relative, &speeds);
    for (part, prefix) in [(&a, "dimitriadis_book."), (&b, "dimitriadis_dn.")] {
        let own_pk = pk_sweep(part.system(), &speeds).unwrap().flutter[0].clone();
        let own_ss = sweep_of(part.system(), &uniform, &speeds).flutter[0].clone();
        let own_ssr = sweep_of(part.system(), &relative, &speeds).flutter[0].clone();
        let in_stack = |f: &[FlutterPoint]| {
            f.iter()
                .find(|p| p.mode.starts_with(prefix) && p.onset == Some(true))
                .cloned()
                .unwrap_or_else(|| panic!("{prefix} crossing in {f:?}"))
        };
        let (p, su, sr) = (
            in_stack(&pk.flutter),
            in_stack(&ss_u.flutter),
            in_stack(&ss_r.flutter),
        );
        println!(
            "{prefix} p-k {:.3e}, state space uniform {:.3e}, relative {:.3e}",
            rel(p.speed, own_pk.speed),
            rel(su.speed, own_ss.speed),
            rel(sr.speed, own_ssr.speed)
        );
        assert!(
            rel(p.speed, own_pk.speed) < ROUTES_RTOL
                && rel(p.frequency, own_pk.frequency) < ROUTES_RTOL
        );
        within(
            "stacked: uniform-weight state space vs the part alone",
            rel(su.speed, own_ss.speed),
            ROUTES_RTOL,
        );
        within(
            "stacked: relative-weight state space vs the part alone",
            rel(sr.speed, own_ssr.speed),
            RELATIVE_WEIGHTS_RTOL,
        );
    }
    let det = determinant_flutter(&stack, &DeterminantSettings::default()).unwrap();
    for part in [&a, &b] {
        let own = determinant_flutter(part.system(), &DeterminantSettings::default()).unwrap();
        for p in own.iter().filter(|p| p.speed < 80.0) {
            assert!(
                det.iter().any(|q| rel(q.speed, p.speed) < ROUTES_RTOL),
                "{} at {}",
                part.name(),
                p.speed
            );
        }
    }
}

/// A random structure (n = 3…10, frequencies over [1, 3]) with an exactly rational Q(k) of known
/// lags: the fit with those lags recovers every coefficient, and every flutter crossing of the
/// state space is found by p-k and the determinant at the same speed and frequency (all three
/// are exact there: on the neutral boundary Q(ik) is the Q of the state space). p-k's sweep
/// follows one root per wind-off mode and can miss a branch the state space follows (n = 6:
/// one born from a lag root at U = 4.09); p-k solved at that speed from its frequency finds
/// it neutral. At each crossing the frequency-domain flutter mode (`flutter_mode_shape`) is the
/// displacement part of the state-space eigenvector. Measured: coefficients to 3e-14, routes to
/// 2.5e-12, shapes to 1 − MAC = 5.6e-16 (n = 10; a wrong k in the flutter matrix gives 0.15).
#[test]
fn exactly_rational_models_agree_by_every_route() {
    const RECOVERY_TOL: f64 = 3e-13;
    const ROUTES_RTOL: f64 = 2.5e-11;
    // 1 - MAC of the p-k flutter mode and the state-space eigenvector: measured 5.6e-16 (n = 10).
    const SHAPE_MAC_TOL: f64 = 5e-15;
    let lags = [0.08, 0.4];
    for (n, seed) in [(3, 3u64), (4, 11), (6, 5), (10, 2)] {
        let (system, truth) = random_rational_system(n, seed, &lags);
        let mut spec = RfaSpec::default();
        spec.set_gammas(lags.to_vec()).unwrap();
        spec.set_k_max(2.0).unwrap();
        let fit = spec.fit(&system).unwrap();
        let roger = fit.realization.as_roger().unwrap();
        let diff = roger
            .coefficients
            .iter()
            .zip(&truth.coefficients)
            .map(|(a, b)| (a - b).abs().max())
            .fold(0.0, f64::max);
        let speeds: Vec<f64> = (1..=120).map(|i| 0.05 * i as f64).collect();
        let ss = statespace_sweep(&system, &fit.realization, &speeds, &mut |_, _| {}).unwrap();
        let pk = pk_sweep(&system, &speeds).unwrap();
        let det = determinant_flutter(
            &system,
            &DeterminantSettings {
                k_min: 0.01,
                k_max: 20.0,
                points: 2000,
            },
        )
        .unwrap();
        println!(
            "n = {n}: coefficients recovered to {diff:.2e}; crossings ss {:?}, p-k {:?}",
            ss.flutter.iter().map(|p| p.speed).collect::<Vec<_>>(),
            pk.flutter.iter().map(|p| p.speed).collect::<Vec<_>>()
        );
        assert!(diff < RECOVERY_TOL, "n = {n}");
        assert!(
            !ss.flutter.is_empty(),
            "n = {n}: the model is built to flutter"
        );
        // Every p-k crossing is a state-space crossing.
        for p in &pk.flutter {
            assert!(
                ss.flutter
                    .iter()
                    .any(|s| rel(s.speed, p.speed) < ROUTES_RTOL
                        && rel(s.frequency, p.frequency) < ROUTES_RTOL),
                "n = {n}: state space misses {p:?}"
            );
        }
        // Every state-space crossing is neutral in p-k (solved there from its frequency: a
        // branch p-k's sweep may not follow, e.g. one born from a lag root) and a root of the
        // determinant.
        let problem = fluttersim::stability::pk::PkProblem::new(&system).unwrap();
        let mut worst: f64 = 0.0;
        let mut worst_mac: f64 = 0.0;
        for s in &ss.flutter {
            if let Some(p) = pk
                .flutter
                .iter()
                .find(|p| rel(s.speed, p.speed) < ROUTES_RTOL)
            {
                worst = worst
                    .max(rel(s.speed, p.speed))
                    .max(rel(s.frequency, p.frequency));
            }
            if let Some(d) = det.iter().find(|d| rel(d.speed, s.speed) < ROUTES_RTOL) {
                worst = worst
                    .max(rel(d.speed, s.speed))
                    .max(rel(d.frequency, s.frequency));
            }
            let r = problem
                .solve(
                    s.speed,
                    num_complex::Complex64::new(0.0, s.frequency),
                    "check",
                )
                .unwrap();
            assert!(
                r.p.re.abs() < ROUTES_RTOL * r.p.norm() && rel(r.p.im, s.frequency) < ROUTES_RTOL,
                "n = {n}: {s:?} -> {:?}",
                r.p
            );
            assert!(
                det.iter().any(|d| rel(d.speed, s.speed) < ROUTES_RTOL
                    && rel(d.frequency, s.frequency) < ROUTES_RTOL),
                "n = {n}: determinant misses {s:?}"
            );
            // The flutter mode of the frequency domain (null vector of the flutter matrix at
            // k = ωb/U) is the displacement part of the state-space eigenvector there.
            let shape = flutter_mode_shape(&system, s).unwrap();
            let q = statespace_mode(&system, &fit.realization, s, Hysteretic::Omit);
            worst_mac = worst_mac.max(1.0 - mac(&shape, &q));
        }
        println!("  largest difference between routes: {worst:.2e}; 1 - MAC {worst_mac:.2e}");
        assert!(
            worst_mac < SHAPE_MAC_TOL,
            "n = {n}: 1 - MAC = {worst_mac:.2e}"
        );
    }
}

/// The displacement part of the state-space eigenvector (full eigensolve) whose eigenvalue is
/// nearest iω of the flutter point `f`, at its speed.
fn statespace_mode(
    system: &AeroelasticSystem,
    realization: &fluttersim::rfa::Realization,
    f: &FlutterPoint,
    h: Hysteretic,
) -> Vec<num_complex::Complex64> {
    let ssm = StateSpace::assemble(system, realization, None, f.speed, h).unwrap();
    let (values, vectors) = eigen_real(ssm.a(), String::new).unwrap();
    let at = num_complex::Complex64::new(0.0, f.frequency);
    let j = (0..values.len())
        .min_by(|&a, &b| (values[a] - at).norm().total_cmp(&(values[b] - at).norm()))
        .unwrap();
    (0..system.dof()).map(|r| vectors[(r, j)]).collect()
}

/// The flutter mode of the frequency domain against the state-space eigenvector at the state
/// space's flutter point, on models with a semichord other than 1 (k = ωb/U, not ω/(bU)): they
/// differ by the fit's error only. Measured 1 − MAC: 2.3e-6 (wind_tunnel_wing, b = 0.127 m),
/// 5.9e-7 (HA145A CG 37 %, b = 3 ft); about 10× the larger is enforced.
#[test]
fn flutter_mode_is_the_statespace_eigenvector() {
    const SHAPE_MAC_TOL: f64 = 2e-5;
    for name in ["wind_tunnel_wing", "ha145a_cg37"] {
        let m = model(name);
        assert!((m.system().semichord() - 1.0).abs() > 0.5, "{name}");
        let fit = m.fit_rfa().unwrap();
        let s = statespace_sweep(
            m.system(),
            &fit.realization,
            &m.sweep().speeds(),
            &mut |_, _| {},
        )
        .unwrap();
        let f = first_in(&s.flutter, 0.0, f64::INFINITY).unwrap();
        let shape = flutter_mode_shape(m.system(), &f).unwrap();
        let h = if m.system().structure().hysteretic_g() > 0.0 {
            Hysteretic::AtFrequency(f.frequency)
        } else {
            Hysteretic::Omit
        };
        let q = statespace_mode(m.system(), &fit.realization, &f, h);
        let gap = 1.0 - mac(&shape, &q);
        println!("{name}: 1 - MAC = {gap:.2e}");
        assert!(gap < SHAPE_MAC_TOL, "{name}: {gap:.2e}");
    }
}

/// An n-DOF system whose Q is a rational function with the given lags: random SPD mass near
/// the identity, frequencies spread over a decade, aerodynamic stiffness with an unsymmetric
/// coupling (what makes binary flutter), aerodynamic damping and a small apparent mass.
fn random_rational_system(
    n: usize,
    seed: u64,
    lags: &[f64],
) -> (AeroelasticSystem, RationalApprox) {
    let mut rng = Rng(seed);
    let mut m = DMatrix::from_fn(n, n, |_, _| 0.1 * rng.next());
    m = &m * m.transpose() + DMatrix::identity(n, n);
    let k = DMatrix::from_diagonal(&nalgebra::DVector::from_fn(n, |i, _| {
        let w = 1.0 + 2.0 * i as f64 / (n - 1).max(1) as f64;
        w * w
    }));
    let mut a0 = DMatrix::from_fn(n, n, |_, _| 0.1 * rng.next());
    // The steady coupling of neighbouring modes, one way only (like the lift of pitch on
    // plunge): flutter where two frequencies approach.
    for i in 0..n - 1 {
        a0[(i, i + 1)] = -2.0 - 0.5 * rng.next();
    }
    let a1 = DMatrix::from_fn(n, n, |i, j| if i == j { -0.3 } else { 0.05 * rng.next() });
    let a2 = DMatrix::from_fn(n, n, |i, j| if i == j { -0.1 } else { 0.0 });
    let mut coefficients = vec![a0, a1, a2];
    for _ in lags {
        coefficients.push(DMatrix::from_fn(n, n, |_, _| 0.1 * rng.next()));
    }
    let truth = RationalApprox::new(lags.to_vec(), coefficients).unwrap();
    let names: Vec<String> = (1..=n).map(|i| format!("mode{i}")).collect();
    let structure = Structure::new(m, DMatrix::zeros(n, n), k, 0.0, names, "random").unwrap();
    let system = AeroelasticSystem::modal(
        format!("random{n}"),
        structure,
        Aero::Rational {
            q: truth.clone(),
            gust: None,
        },
        1.0,
        1.0,
        &[],
        UnitSystem::Nondimensional,
    )
    .unwrap();
    (system, truth)
}

/// A free-free model: the default wing's section (elastic, flutters), a second section of the
/// same chord without springs (rigid plunge and rigid pitch, its elastic axis ahead of the
/// quarter chord so that its pitch is weathercock-stable) and an in-plane mode with no
/// aerodynamic coupling, stacked. The in-plane mode is recognised as inert and never reported;
/// the rigid-body modes start from their own shapes; the flutter is the elastic section's, by
/// p-k and the determinant (measured 9e-16 and 9e-15 from the section's p-k) and by the state
/// space within the fit error (the stack's lags differ from the section's: measured 8.7e-5 since
/// the auto lag rule reads only the aerodynamically coupled modes, 6.9e-4 before).
#[test]
fn rigid_body_and_in_plane_modes() {
    const ROUTES_RTOL: f64 = 1e-13;
    // About 10x the 8.7e-5 measured.
    const FIT_RTOL: f64 = 1e-3;
    let m = model("wind_tunnel_wing");
    let elastic = m.system().clone();
    let mut free = *m.section().unwrap();
    free.k_h = 0.0;
    free.k_theta = 0.0;
    free.a = -0.7;
    let free = free
        .system(
            "free",
            fluttersim::aero::theodorsen::TheodorsenKind::Exact,
            1.225,
            UnitSystem::Si,
        )
        .unwrap();
    let inplane = AeroelasticSystem::modal(
        "inplane",
        Structure::new(
            DMatrix::identity(1, 1),
            DMatrix::zeros(1, 1),
            DMatrix::from_element(1, 1, 150.0f64.powi(2)),
            0.0,
            vec!["lag".into()],
            "",
        )
        .unwrap(),
        Aero::Rational {
            q: RationalApprox::new(vec![], vec![DMatrix::zeros(1, 1); 3]).unwrap(),
            gust: None,
        },
        1.225,
        0.127,
        &[],
        UnitSystem::Si,
    )
    .unwrap();
    let stack =
        AeroelasticSystem::stacked("free_flyer", &[elastic.clone(), free, inplane]).unwrap();
    let rigid: Vec<bool> = stack.wind_off_modes().iter().map(|w| w.rigid).collect();
    assert_eq!(rigid.iter().filter(|r| **r).count(), 2, "{rigid:?}");
    let speeds = m.sweep().speeds();
    let pk = pk_sweep(&stack, &speeds).unwrap();
    let fit = m.rfa().fit(&stack).unwrap();
    let ss = statespace_sweep(&stack, &fit.realization, &speeds, &mut |_, _| {}).unwrap();
    let own_pk = pk_sweep(&elastic, &speeds).unwrap().flutter[0].clone();
    let own_ss = sweep_of(&elastic, m.rfa(), &speeds).flutter[0].clone();
    println!(
        "p-k {:?}\nstate space {:?}\nwarnings {:?}",
        pk.flutter, ss.flutter, ss.warnings
    );
    assert!(ss.modes.iter().any(|t| t.inert && t.name == "inplane.lag"));
    for f in [&pk.flutter, &ss.flutter] {
        assert!(
            f.iter().all(|p| p.mode.starts_with("wind_tunnel_wing.")),
            "{f:?}"
        );
    }
    let p = first_in(&pk.flutter, 0.0, 100.0).unwrap();
    let s = first_in(&ss.flutter, 0.0, 100.0).unwrap();
    println!(
        "stack vs the elastic section alone: p-k {:.2e}, state space {:.2e}",
        rel(p.speed, own_pk.speed),
        rel(s.speed, own_ss.speed)
    );
    within(
        "p-k vs the part alone",
        rel(p.speed, own_pk.speed),
        ROUTES_RTOL,
    );
    within(
        "state space vs the part alone",
        rel(s.speed, own_ss.speed),
        FIT_RTOL,
    );
    let d = determinant_first(&stack, 1.0, 30.0, (0.01, 10.0));
    println!(
        "determinant of the stack vs p-k of the section: {:.2e}",
        rel(d.speed, own_pk.speed)
    );
    within(
        "determinant vs the part alone",
        rel(d.speed, own_pk.speed),
        ROUTES_RTOL,
    );
    // Divergence with a singular stiffness. The section does not diverge (its elastic axis is
    // ahead of the quarter chord), and neither does the stack: the free section's rigid pitch
    // has aerodynamic stiffness (U = 0, dropped) and its rigid plunge has none, which makes the
    // pencil singular.
    use fluttersim::stability::divergence::divergence_speeds;
    assert!(divergence_speeds(&elastic).unwrap().is_empty());
    let div = divergence_speeds(&stack).unwrap();
    assert!(div.is_empty(), "{div:?}");
    // With its elastic axis behind the quarter chord the section diverges, and the stack with
    // it at the same speed. Measured: 3.6e-15 from the section alone (plain QZ of this singular
    // pencil happens to find it too; on the 4×4 pencils of `divergence.rs`'s tests it does not).
    // Requiring only μ > 0 (no ZERO_ROOT_RTOL), the stack above also "diverged" at
    // 4.5e10 m/s (a round-off zero root of the in-plane mode).
    let mut aft = *m.section().unwrap();
    aft.a = -0.2;
    let aft = aft
        .system(
            "aft",
            fluttersim::aero::theodorsen::TheodorsenKind::Exact,
            1.225,
            UnitSystem::Si,
        )
        .unwrap();
    let own = divergence_speeds(&aft).unwrap();
    let stack = AeroelasticSystem::stacked("free_flyer_aft", &[aft, stack]).unwrap();
    let div = divergence_speeds(&stack).unwrap();
    println!("divergence: section {own:?}, stack {div:?}");
    assert_eq!(own.len(), 1, "{own:?}");
    assert_eq!(div.len(), 1, "{div:?}");
    within(
        "divergence of the stack vs the section alone",
        rel(div[0].speed, own[0].speed),
        ROUTES_RTOL,
    );
}

/// Models of 1, 3 and 10 DOF run through the whole pipeline (fit, assembly, sweep, simulation
/// state space); a realization or an I/O map of the wrong shape is an error, never a panic.
#[test]
fn shapes_from_one_to_ten_dof() {
    for n in [1usize, 3, 10] {
        let lags = [0.1, 0.5];
        let (system, truth) = if n == 1 {
            let s = Structure::new(
                DMatrix::identity(1, 1),
                DMatrix::zeros(1, 1),
                DMatrix::from_element(1, 1, 4.0),
                0.0,
                vec!["only".into()],
                "",
            )
            .unwrap();
            let truth =
                RationalApprox::new(lags.to_vec(), vec![DMatrix::from_element(1, 1, -0.5); 5])
                    .unwrap();
            let sys = AeroelasticSystem::modal(
                "one",
                s,
                Aero::Rational {
                    q: truth.clone(),
                    gust: None,
                },
                1.0,
                1.0,
                &[],
                UnitSystem::Nondimensional,
            )
            .unwrap();
            (sys, truth)
        } else {
            random_rational_system(n, 7, &lags)
        };
        let mut spec = RfaSpec::default();
        spec.set_gammas(lags.to_vec()).unwrap();
        let fit = spec.fit(&system).unwrap();
        let ss =
            StateSpace::assemble(&system, &fit.realization, None, 1.0, Hysteretic::Omit).unwrap();
        assert_eq!(ss.states(), (2 + lags.len()) * n);
        assert_eq!(ss.outputs().len(), 3 * n);
        statespace_sweep(&system, &fit.realization, &[0.5, 1.0, 1.5], &mut |_, _| {}).unwrap();
        // A realization of another size.
        let other = if n == 1 { 2 } else { n - 1 };
        let wrong = fluttersim::rfa::Realization::Roger(
            RationalApprox::new(lags.to_vec(), vec![DMatrix::zeros(other, other); 5]).unwrap(),
        );
        let e = StateSpace::assemble(&system, &wrong, None, 1.0, Hysteretic::Omit).unwrap_err();
        assert!(e.to_string().contains(&format!("({n}, {n})")), "{e}");
        let e = statespace_sweep(&system, &wrong, &[1.0], &mut |_, _| {}).unwrap_err();
        assert!(e.to_string().contains("expected"), "{e}");
        // An aerodynamic model of another size.
        let e = AeroelasticSystem::modal(
            "bad",
            system.structure().clone(),
            Aero::Rational {
                q: RationalApprox::new(lags.to_vec(), vec![DMatrix::zeros(other, other); 5])
                    .unwrap(),
                gust: None,
            },
            1.0,
            1.0,
            &[],
            UnitSystem::Nondimensional,
        )
        .unwrap_err();
        assert!(e.to_string().contains("aero"), "{e}");
        let _ = truth;
    }
}

/// The state space is checked against p-k where both are exact (at its flutter crossings) and
/// where p-k is a good approximation (lightly damped modes): every shipped model agrees with
/// its default fit; a one-lag fit of the default wing, which moves the flutter speed by 6 %,
/// is caught.
#[test]
fn statespace_is_checked_against_pk() {
    use fluttersim::stability::check::{statespace_against_pk, warnings, LIGHT_DAMPING, ZETA_TOL};
    let mut damped = 0;
    for name in common::SHIPPED_MODELS
        .iter()
        .chain(&["wind_tunnel_wing_modal"])
    {
        let m = model(name);
        let fit = m.fit_rfa().unwrap();
        let s = statespace_sweep(
            m.system(),
            &fit.realization,
            &m.sweep().speeds(),
            &mut |_, _| {},
        )
        .unwrap();
        let c = statespace_against_pk(m.system(), &fit.realization, &s).unwrap();
        assert!(c.iter().any(|c| c.kind == "flutter"), "{name}");
        assert!(warnings(&c).is_empty(), "{name}: {:?}", warnings(&c));
        // Agreement where the damping is not ≈ 0 too (a sign error in the comparison,
        // ζ_ss + ζ_pk, would pass at flutter points): at the first speed of the sweep where a
        // mode's |ζ| is between ZETA_TOL and LIGHT_DAMPING, alone. With hysteretic damping the
        // check compares the roots without g, so the speed is found on the sweep without g.
        let bare = m.system().without_hysteretic_damping();
        let guide = if m.system().structure().hysteretic_g() > 0.0 {
            statespace_sweep(&bare, &fit.realization, &m.sweep().speeds(), &mut |_, _| {}).unwrap()
        } else {
            s.clone()
        };
        let at = guide.speeds.iter().enumerate().find(|&(i, _)| {
            guide.modes.iter().any(|t| {
                let z = t.points[i].damping().abs();
                !t.inert && z > ZETA_TOL && z < LIGHT_DAMPING && t.points[i].frequency() > 0.0
            })
        });
        if let Some((_, &u)) = at {
            let one = statespace_sweep(m.system(), &fit.realization, &[u], &mut |_, _| {}).unwrap();
            let c = statespace_against_pk(m.system(), &fit.realization, &one).unwrap();
            let checked: Vec<_> = c
                .iter()
                .filter(|c| c.kind.starts_with("sweep") && c.statespace_damping.abs() > ZETA_TOL)
                .collect();
            assert!(
                !checked.is_empty() && checked.iter().all(|c| c.agrees),
                "{name}: {c:?}"
            );
            println!("{name}: {} comparisons at U = {u}", checked.len());
            damped += checked.len();
        }
    }
    println!("{damped} lightly damped comparisons with |ζ| > {ZETA_TOL}");
    // 27 of them over the shipped models (measured; 3 per model, 6 on HA145A CG 37 %): fewer
    // means a model is no longer checked off the neutral point.
    assert!(damped >= 27, "{damped}");
    // With hysteretic damping, past flutter: HA145A at 170 ft/s has its pitch mode at ζ = -0.0087
    // in the sweep (modal viscous g) and -0.0009 by p-k (igK), a disagreement of the damping
    // models, not of the fit, that used to be reported as the fit's. Without g the mode is more
    // unstable there (past LIGHT_DAMPING), so only the crossing is compared; the loop above
    // compares HA145A's roots without g where they are lightly damped (9 comparisons).
    let m = model("ha145a_cg45");
    let fit = m.fit_rfa().unwrap();
    let one = statespace_sweep(m.system(), &fit.realization, &[170.0], &mut |_, _| {}).unwrap();
    let c = statespace_against_pk(m.system(), &fit.realization, &one).unwrap();
    println!("HA145A at 170 ft/s: {c:?}");
    assert!(c.iter().all(|c| c.kind == "flutter"), "{c:?}");
    assert!(warnings(&c).is_empty(), "{:?}", warnings(&c));
    let m = model("wind_tunnel_wing");
    let mut spec = m.rfa().clone();
    spec.set_lags(1).unwrap();
    let fit = spec.fit(m.system()).unwrap();
    let s = statespace_sweep(
        m.system(),
        &fit.realization,
        &m.sweep().speeds(),
        &mut |_, _| {},
    )
    .unwrap();
    let w = warnings(&statespace_against_pk(m.system(), &fit.realization, &s).unwrap());
    println!("{w:?}");
    assert!(
        w.iter()
            .any(|w| w.contains("plunge") && w.contains("flutter")),
        "{w:?}"
    );
}

/// The shipped modal example is the default wing tabulated at Nastran-like reduced frequencies
/// (0.001 … 10) in its mass-normalised wind-off modes: it flutters where the section does, by
/// p-k to the interpolation error (measured 2.3e-6) and by the state space within the fit
/// (1.1e-3 from the section's p-k).
#[test]
fn shipped_modal_example_is_the_default_wing() {
    const INTERPOLATION_RTOL: f64 = 2.5e-5;
    const FIT_RTOL: f64 = 1e-2;
    let (section, table) = (model("wind_tunnel_wing"), model("wind_tunnel_wing_modal"));
    assert!(matches!(table.form(), fluttersim::ModelForm::Modal));
    assert!(
        (table.system().structure().mass() - DMatrix::identity(2, 2))
            .abs()
            .max()
            < 1e-12
    );
    let speeds = section.sweep().speeds();
    let p_s = pk_sweep(section.system(), &speeds).unwrap().flutter[0].clone();
    let p_t = pk_sweep(table.system(), &speeds).unwrap().flutter[0].clone();
    let s_t = sweep_of(table.system(), table.rfa(), &speeds).flutter[0].clone();
    println!(
        "modal example: p-k {:.2e}, state space {:.2e} from the section's p-k",
        rel(p_t.speed, p_s.speed),
        rel(s_t.speed, p_s.speed)
    );
    within(
        "table vs analytic: p-k speed",
        rel(p_t.speed, p_s.speed),
        INTERPOLATION_RTOL,
    );
    within(
        "table vs analytic: state-space speed vs p-k",
        rel(s_t.speed, p_s.speed),
        FIT_RTOL,
    );
    assert_eq!(
        fluttersim::log::topics::topics(table.system())[0].topic,
        "/modal/state"
    );
    assert!(table.system().has_gust());
}
