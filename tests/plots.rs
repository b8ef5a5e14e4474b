//! What the SVG plots show (issue 34): the channels of a time plot chosen from a model's I/O
//! maps, the V-f band of the crossing modes, Hz and wrapped phases on the frequency plots, and
//! the options that change them, end to end through the binaries. The layout itself (texts in
//! the figure, legends in their column) is checked in a browser by tests/plots/check_plots.sh.

mod common;

use std::path::PathBuf;
use std::process::Command;

use common::repo_path;
use fluttersim::plot::{parse_plot_outputs, time_panels, PlotChannel};
use fluttersim::{LogError, Model};

fn model(name: &str) -> Model {
    Model::from_path(repo_path(&format!("models/{name}.json"))).expect("a shipped model")
}

/// The history's column names as `simulate` records them: every state-space output.
fn history_names(m: &Model, gust: bool) -> Vec<String> {
    let s = m.system();
    let mut names: Vec<String> = s
        .io()
        .all_outputs(s.units())
        .into_iter()
        .map(|o| o.name)
        .collect();
    if gust {
        names.push("gust w".into());
    }
    names
}

fn panels_of(m: &Model, which: &str, gust: bool) -> Result<Vec<fluttersim::plot::Panel>, LogError> {
    let s = m.system();
    time_panels(
        s.io(),
        s.structure().names(),
        &history_names(m, gust),
        &parse_plot_outputs(which),
        "torsion1",
        Some(("gust w", "m/s")),
    )
}

/// Goland's wing: by default its four physical outputs with their units, one panel each, the
/// envelope around each; `modal`: the eight modal amplitudes on one panel, the envelope around
/// the critical mode's only; names pick single channels, after the gust.
#[test]
fn a_wing_plots_its_physical_outputs_first() {
    let m = model("goland");
    let p = panels_of(&m, "physical", false).unwrap();
    let labels: Vec<&str> = p.iter().map(|p| p.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "tip_deflection (m)",
            "tip_twist (rad)",
            "root_bending_moment (N m)",
            "root_torque (N m)"
        ],
        "the outputs a wing's engineer reads, with units"
    );
    assert!(p.iter().all(|p| p.series.len() == 1 && p.envelopes == [0]));
    let names = history_names(&m, false);
    assert_eq!(
        names[p[1].series[0].1 - 1],
        "tip_twist",
        "columns are 1 + the name's index"
    );
    let modal = panels_of(&m, "modal", false).unwrap();
    assert_eq!(modal.len(), 1);
    assert_eq!(modal[0].series.len(), 8);
    let critical = modal[0].envelopes.clone();
    assert_eq!(critical.len(), 1, "one envelope: the critical mode's");
    assert_eq!(modal[0].series[critical[0]].0, "torsion1");
    let named = panels_of(&m, "lift, tip_twist,modal", true).unwrap();
    let labels: Vec<&str> = named.iter().map(|p| p.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "gust w (m/s)",
            "lift (N)",
            "tip_twist (rad)",
            "modal amplitudes q"
        ]
    );
    assert!(
        !named[0].response && named[0].envelopes.is_empty(),
        "the gust is an input"
    );
    // Repeats are drawn once.
    assert_eq!(panels_of(&m, "physical,physical", false).unwrap().len(), 4);
}

/// The section keeps its four panels (h, θ, lift, moment: physical outputs and loads fit in
/// MAX_PHYSICAL_PANELS); a modal table without physical outputs falls back to its modal
/// amplitudes.
#[test]
fn a_section_plots_h_theta_lift_and_moment_and_a_modal_table_its_modes() {
    let p = panels_of(&model("wind_tunnel_wing"), "", false).unwrap();
    let labels: Vec<&str> = p.iter().map(|p| p.label.as_str()).collect();
    assert_eq!(
        labels,
        ["h (m)", "theta (rad)", "lift (N/m)", "moment (N m/m)"]
    );
    let m = model("wind_tunnel_wing_modal");
    let p = panels_of(&m, "physical", false).unwrap();
    assert_eq!(p.len(), 1, "{p:?}");
    assert_eq!(p[0].label, "modal amplitudes q");
    assert_eq!(p[0].series.len(), m.system().structure().names().len());
}

/// A name the model does not have is an error naming it and what is available.
#[test]
fn an_unknown_plot_output_is_an_error() {
    let err = panels_of(&model("goland"), "tip_twist,tip_deflexion", false).unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(err, LogError::UnknownPlotChannel { ref name, .. } if name == "tip_deflexion")
    );
    assert!(
        text.contains("`tip_deflexion`")
            && text.contains("tip_deflection")
            && text.contains("`modal`"),
        "{text}"
    );
    assert_eq!(parse_plot_outputs("modal"), vec![PlotChannel::Modal]);
}

fn run(bin: &str, args: &[&str]) -> std::process::Output {
    let exe = match bin {
        "simulate" => env!("CARGO_BIN_EXE_simulate"),
        "flutter" => env!("CARGO_BIN_EXE_flutter"),
        _ => env!("CARGO_BIN_EXE_frf"),
    };
    Command::new(exe)
        .current_dir(repo_path(""))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fluttersim-plots-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Goland's V-g/V-f plot: frequencies in Hz, the flutter crossing labelled with its mode, the
/// V-f panel limited to the modes of the crossing's band (bending1 and torsion1: six modes
/// above 22.3 Hz left out, and said so), all of them with --plot-all-modes; the legend beside
/// the panels, marked for the layout check.
#[test]
fn the_goland_vf_plot_is_in_hz_and_shows_the_modes_that_flutter() {
    let d = tmpdir("vf");
    let svg = d.join("vf.svg");
    let plot = |extra: &[&str]| -> String {
        let mut args = vec![
            "--model",
            "models/goland.json",
            "--plot",
            svg.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = run("flutter", &args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read_to_string(&svg).unwrap()
    };
    let default = plot(&[]);
    assert!(default.contains("frequency (Hz)") && !default.contains("rad/s"));
    assert!(default.contains("torsion1: flutter 136.") && default.contains(" Hz"));
    assert!(
        default.contains("torsion1 (flutter)"),
        "the legend names the flutter mode"
    );
    assert!(default.contains("V-f: 6 modes above") && default.contains("the modes below 22.3 Hz"));
    assert!(default.contains("data-fluttersim=\"legend\""));
    let all = plot(&["--plot-all-modes"]);
    assert!(!all.contains("modes above") && all.contains("torsion4"));
    let o = run(
        "flutter",
        &["--model", "models/goland.json", "--plot-all-modes"],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--plot-all-modes applies to --plot"));
    let _ = std::fs::remove_dir_all(&d);
}

/// `simulate --plot-outputs` with a name the model lacks fails before the run, and nothing is
/// written;
/// a good list draws those channels.
#[test]
fn simulate_plot_outputs_end_to_end() {
    let d = tmpdir("sim");
    let (svg, mcap) = (d.join("t.svg"), d.join("t.mcap"));
    let args = |list: &'static str| {
        vec![
            "--model".to_string(),
            "models/goland.json".into(),
            "--speed".into(),
            "130".into(),
            "--duration".into(),
            "0.2".into(),
            "--out".into(),
            mcap.to_str().unwrap().into(),
            "--plot".into(),
            svg.to_str().unwrap().into(),
            "--plot-outputs".into(),
            list.into(),
        ]
    };
    let a = args("modal,lift");
    let o = run(
        "simulate",
        &a.iter().map(String::as_str).collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("modal amplitudes q") && text.contains("lift (N)"));
    assert!(!text.contains("tip_deflection (m)"));
    std::fs::remove_file(&svg).unwrap();
    std::fs::remove_file(&mcap).unwrap();
    let a = args("tip_deflexion");
    let o = run(
        "simulate",
        &a.iter().map(String::as_str).collect::<Vec<_>>(),
    );
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("tip_deflexion") && err.contains("tip_deflection"),
        "{err}"
    );
    assert!(!err.contains("drawing"), "refused before the run: {err}");
    assert!(!svg.exists() && !mcap.exists(), "nothing written");
    let _ = std::fs::remove_dir_all(&d);
}

/// The FRF plot: frequency in Hz on a log axis, phase within ±180° by default, unwrapped with
/// --unwrap-phase; the physical outputs first on a wing.
#[test]
fn frf_plots_in_hz_with_wrapped_phase_unless_asked() {
    let d = tmpdir("frf");
    let (svg, mcap) = (d.join("f.svg"), d.join("f.mcap"));
    let plot = |model: &str, extra: &[&str]| -> String {
        let mut args = vec![
            "--model",
            model,
            "--speed",
            "15",
            "--points",
            "300",
            "--out",
            mcap.to_str().unwrap(),
            "--plot",
            svg.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = run("frf", &args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read_to_string(&svg).unwrap()
    };
    let wrapped = plot("models/wind_tunnel_wing.json", &[]);
    assert!(wrapped.contains("(deg, wrapped)") && wrapped.contains("frequency (Hz)"));
    let unwrapped = plot("models/wind_tunnel_wing.json", &["--unwrap-phase"]);
    assert!(unwrapped.contains("(deg, unwrapped)"));
    let wing = plot("models/goland.json", &[]);
    let first_physical = wing.find("|tip_deflection/").expect("a tip deflection FRF");
    let first_modal = wing.find("|bending1/").expect("a modal FRF");
    assert!(first_physical < first_modal, "physical outputs first");
    let _ = std::fs::remove_dir_all(&d);
}
