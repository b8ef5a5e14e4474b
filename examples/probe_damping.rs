//! Damping of the default linear model against p-k's complex and first-order forms along each
//! model's sweep (issue 27's |Δζ| ≤ 0.002 for |ζ| < 0.05):
//!
//! ```sh
//! cargo run --release --example probe_damping -- models/*.json tests/data/dlm_*.json
//! ```

use fluttersim::stability::continuation::{continue_root, TParts};
use fluttersim::stability::damping_ratio;
use fluttersim::stability::pk::{pk_sweep_with, PkForm, PkProblem};

fn main() -> anyhow::Result<()> {
    for path in std::env::args().skip(1) {
        let model = fluttersim::Model::from_path(&path)?;
        let case = model.case()?;
        let system = model.system();
        let linear = case.fit(false)?;
        let speeds: Vec<f64> = case.speeds().to_vec();
        let step = std::env::var("STEP")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or((speeds.len() / 40).max(1));
        let speeds: Vec<f64> = speeds.iter().step_by(step).copied().collect();
        let t = std::time::Instant::now();
        let complex = pk_sweep_with(system, &speeds, PkForm::Complex)?;
        let fo = PkProblem::with_form(system, PkForm::FirstOrder)?;
        let mut first = complex.clone();
        for (i, &u) in speeds.iter().enumerate() {
            for j in 0..first.mode_names.len() {
                match fo.solve(u, complex.roots[i][j].p, &first.mode_names[j]) {
                    Ok(r) => first.roots[i][j] = r,
                    Err(e) => println!("  first-order {} at {u}: {e}", first.mode_names[j]),
                }
            }
        }
        let tf = t.elapsed().as_secs_f64();
        let problem = PkProblem::new(system)?;
        let b = system.semichord();
        let (mut worst_c, mut worst_f) = ((0.0, String::new()), (0.0, String::new()));
        for (i, &u) in speeds.iter().enumerate() {
            let ss = linear.state_space(system, u)?;
            let parts = TParts::new(&ss);
            for j in 0..first.mode_names.len() {
                let rf = first.roots[i][j];
                let rc = complex.roots[i][j];
                if rf.p.im <= 0.0 || rf.damping().abs() >= 0.05 {
                    continue;
                }
                let k = rf.p.im.abs() * b / u;
                let x0 = problem.shape(u, k, rf.p);
                let Some(c) = continue_root(&parts, rf.p, &x0) else {
                    println!("  {} at {u}: no continued root", first.mode_names[j]);
                    continue;
                };
                let zs = damping_ratio(c.lambda);
                let (dc, df) = ((zs - rc.damping()).abs(), (zs - rf.damping()).abs());
                if df > 0.002 {
                    println!(
                        "  {} at {u:.3}: k {:.4}, ζ ss {zs:.5} first {:.5} complex {:.5}",
                        first.mode_names[j],
                        k,
                        rf.damping(),
                        rc.damping()
                    );
                }
                let tag = format!(
                    "{} at {u:.2} (ζ ss {zs:.5}, complex {:.5}, first {:.5})",
                    first.mode_names[j],
                    rc.damping(),
                    rf.damping()
                );
                if dc > worst_c.0 {
                    worst_c = (dc, tag.clone());
                }
                if df > worst_f.0 {
                    worst_f = (df, tag);
                }
            }
        }
        println!("{path}: first-order sweep {tf:.2} s; worst |Δζ| vs complex {:.5} {}; vs first-order {:.5} {}", worst_c.0, worst_c.1, worst_f.0, worst_f.1);
    }
    Ok(())
}
