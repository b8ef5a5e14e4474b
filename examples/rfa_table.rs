//! Prints the table of docs/rfa.md: for every shipped model, the state-space flutter speed and
//! frequency against the flutter determinant (exact aerodynamics), and the fit's largest
//! relative error, for both lag rules and 2, 4, 6 and 8 lags.
//!
//! `cargo run --release --example rfa_table`

use std::path::PathBuf;

use fluttersim::rfa::spec::LagRule;
use fluttersim::stability::determinant::{determinant_flutter, DeterminantSettings};
use fluttersim::stability::sweep::statespace_sweep;
use fluttersim::Model;

const MODELS: [&str; 8] = [
    "wind_tunnel_wing",
    "wind_tunnel_wing_modal",
    "hodges_pierce",
    "dimitriadis_book",
    "dimitriadis_dn",
    "ha145a_cg45",
    "ha145a_cg37",
    "goland",
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("| model | lag rule | lags | fit max error | flutter speed | frequency |");
    println!("|---|---|---|---|---|---|");
    for name in MODELS {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("models/{name}.json"));
        let model = Model::from_path(path)?;
        let reference = determinant_flutter(model.system(), &DeterminantSettings::default())?;
        let speeds = model.sweep().speeds();
        let reference = reference
            .iter()
            .find(|p| p.speed <= *speeds.last().unwrap())
            .ok_or("no flutter in the sweep")?;
        for rule in [LagRule::Auto, LagRule::Seed] {
            for lags in [2, 4, 6, 8] {
                let mut spec = model.rfa().clone();
                spec.set_lag_rule(rule);
                spec.set_lags(lags)?;
                let fit = model.fit_rfa_with(&spec)?;
                let sweep =
                    statespace_sweep(model.system(), &fit.realization, &speeds, &mut |_, _| {})?;
                let (ds, df) = match sweep.flutter.iter().find(|p| p.onset != Some(false)) {
                    Some(p) => (
                        format!("{:+.1e}", p.speed / reference.speed - 1.0),
                        format!("{:+.1e}", p.frequency / reference.frequency - 1.0),
                    ),
                    None => ("none".into(), "".into()),
                };
                println!(
                    "| {name} | {} | {lags} | {:.1e} | {ds} | {df} |",
                    rule.name(),
                    fit.report.max_rel_error
                );
            }
        }
    }
    Ok(())
}
