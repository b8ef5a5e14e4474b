//! Where the verification of a model's linear model spends its time: the p-k sweep over
//! [`fluttersim::case::VERIFY_SPEEDS`] of the model's speeds, the first-order p-k roots of its lightly damped modes, the whole verified fit
//! ([`fluttersim::case::Case::fit`]) and the bare fit, each averaged over `N` runs:
//!
//! ```sh
//! cargo run --release --example probe_verify -- models/wind_tunnel_wing.json 200
//! ```

use fluttersim::case::LIGHT_DAMPING;
use fluttersim::stability::pk::{pk_sweep, PkForm, PkProblem};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .unwrap_or_else(|| "models/wind_tunnel_wing.json".into());
    let n: u32 = args.next().map(|a| a.parse()).transpose()?.unwrap_or(200);
    let model = fluttersim::Model::from_path(&path)?;
    let system = model.system().without_hysteretic_damping();
    let all = model.case()?.speeds().to_vec();
    // The verification's p-k sweep: VERIFY_SPEEDS of the case's speeds, evenly picked.
    let count = fluttersim::case::VERIFY_SPEEDS.min(all.len());
    let last = all.len() - 1;
    let speeds: Vec<f64> = (0..count)
        .map(|i| all[i * last / (count - 1).max(1)])
        .collect();
    let ms = |t: std::time::Instant| t.elapsed().as_secs_f64() * 1e3 / f64::from(n);

    let t = std::time::Instant::now();
    for _ in 0..n {
        std::hint::black_box(pk_sweep(&system, &speeds)?);
    }
    println!("p-k sweep, {} speeds: {:.3} ms", speeds.len(), ms(t));

    let first = PkProblem::with_form(&system, PkForm::FirstOrder)?;
    // The damping check's roots (at every speed, as the verification compares them).
    let pk_all = pk_sweep(&system, &all)?;
    let light: Vec<_> = pk_all
        .speeds
        .iter()
        .zip(&pk_all.roots)
        .flat_map(|(u, row)| {
            row.iter()
                .zip(&pk_all.mode_names)
                .map(move |(r, m)| (*u, r, m))
        })
        .filter(|(_, r, _)| r.p.im > 0.0 && r.damping().abs() < 1.5 * LIGHT_DAMPING)
        .collect();
    let t = std::time::Instant::now();
    for _ in 0..n {
        for (u, root, mode) in &light {
            std::hint::black_box(first.solve(*u, root.p, mode).ok());
        }
    }
    println!("first-order roots, {}: {:.3} ms", light.len(), ms(t));

    let t = std::time::Instant::now();
    for _ in 0..n {
        std::hint::black_box(model.case()?.fit(false)?);
    }
    println!("verified fit: {:.3} ms", ms(t));
    let t = std::time::Instant::now();
    for _ in 0..n {
        std::hint::black_box(model.fit_rfa()?);
    }
    println!("bare fit: {:.3} ms", ms(t));
    Ok(())
}
