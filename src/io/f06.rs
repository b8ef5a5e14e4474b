//! A speed sweep as Nastran's FLUTTER SUMMARY tables (the F06 output of SOL 145, method PK), so
//! that the tools that read Nastran's flutter results (pyNastran's `make_flutter_response`, its
//! V-g/V-f, root-locus and EAS plots) read fluttersim's.
//!
//! One table per mode (POINT = the mode's index, 1-based, in the order of the sweep's modes),
//! one row per airspeed, with Nastran's conventions:
//!
//! | column | value |
//! |---|---|
//! | KFREQ | k = ω b/V with b the model's reference semichord (Nastran: REFC/2) |
//! | 1./KFREQ | 1/k (0 where k = 0) |
//! | VELOCITY | V in model units |
//! | DAMPING | g = 2 Re p/Im p (negative when stable; Nastran's sign, opposite to ζ) |
//! | FREQUENCY | Im p/2π (Hz) |
//! | COMPLEX EIGENVALUE | Re p, Im p (rad/s) |
//!
//! A root with Im p = 0 (a static root past divergence) has no finite g: it is printed as
//! ±1.0E+30, as large as Nastran's own.
//!
//! After the tables, [`flutter_eigenvectors`] prints an "EIGENVECTOR FROM THE PK METHOD" page
//! per crossing (magnitude and phase, largest component 1.0).

use std::fmt::Write as _;

use num_complex::Complex64;

use crate::stability::eigenvector::FlutterEigenvector;
use crate::stability::kmethod::{KRoot, KSweep};
use crate::stability::ModeTable;

use super::fortran::e_format;

/// The flight condition printed in each table's heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct F06Condition {
    /// Reference semichord b (k = ωb/V).
    pub semichord: f64,
    /// Mach number (0 for incompressible aerodynamics).
    pub mach: f64,
    /// Density over the reference density (1 when the model's density is the reference).
    pub density_ratio: f64,
}

/// Nastran's E format with 7 decimals: `-1.2345678E-02`.
fn e7(x: f64) -> String {
    e_format(x, 7)
}

/// Nastran's eigenvector format, 6 decimals: `1.234568E-01`.
fn e6(x: f64) -> String {
    e_format(x, 6)
}

/// Nastran's damping g = 2 Re p / Im p.
pub fn nastran_g(re: f64, im: f64) -> f64 {
    if im.abs() > 1e-300 {
        2.0 * re / im.abs()
    } else if re >= 0.0 {
        1e30
    } else {
        -1e30
    }
}

/// The title block: what wrote the file, the layout and the method that computed it, and the
/// mode of each point.
fn title(s: &mut String, model: &str, layout: &str, computed_by: &str, names: &[String]) {
    let _ = writeln!(
        s,
        "1    fluttersim {} flutter summary of {model}",
        crate::files::VERSION
    );
    let _ = writeln!(
        s,
        "     (Nastran SOL 145 FLUTTER SUMMARY layout, method {layout}; computed by {computed_by})"
    );
    for (j, name) in names.iter().enumerate() {
        let _ = writeln!(s, "     POINT {:>4} = mode {name}", j + 1);
    }
}

/// A point's page header down to its column titles: `point` is the POINT line after the
/// indent, `blank_lines` the empty lines Nastran leaves before the columns.
fn point_header(s: &mut String, point: &str, blank_lines: usize, columns: &str) {
    let _ = writeln!(s, "1{:>118}", "SUBCASE 1");
    let _ = writeln!(s, "0{:>63}", "FLUTTER  SUMMARY");
    let _ = writeln!(
        s,
        "                         CONFIGURATION = AEROSG2D     XY-SYMMETRY = ASYMMETRIC     \
         XZ-SYMMETRY = ASYMMETRIC"
    );
    let _ = writeln!(s, "                         {point}");
    for _ in 0..blank_lines {
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "{columns}");
}

/// KFREQ and 1./KFREQ of root p at speed v (1./KFREQ = 0 for a static root).
fn kfreq(p: Complex64, v: f64, semichord: f64) -> (f64, f64) {
    let k = p.im.abs() * semichord / v;
    (k, if k > 0.0 { 1.0 / k } else { 0.0 })
}

/// The damping, frequency (Hz) and complex eigenvalue columns of root p.
fn root_columns(p: Complex64) -> String {
    format!(
        "{}  {}  {}  {}",
        e7(nastran_g(p.re, p.im)),
        e7(p.im.abs() / std::f64::consts::TAU),
        e7(p.re),
        e7(p.im)
    )
}

/// The sweep as FLUTTER SUMMARY tables, preceded by a title block naming the points.
/// `computed_by` names the method that made `table` (`p-k`, `the state-space sweep`): the
/// layout and its METHOD field are PK's whatever it is, so that readers of PK files read it.
pub fn flutter_summary(
    table: &ModeTable,
    model: &str,
    computed_by: &str,
    condition: &F06Condition,
) -> String {
    let mut s = String::new();
    title(&mut s, model, "PK", computed_by, &table.names);
    pk_pages(&mut s, table, condition, 1);
    s
}

/// The PK pages of one sweep, POINT = `first_point` + the mode's index.
fn pk_pages(s: &mut String, table: &ModeTable, condition: &F06Condition, first_point: usize) {
    for j in 0..table.names.len() {
        let point = format!(
            "POINT = {:>4}     MACH NUMBER = {:.4}     DENSITY RATIO = {}     METHOD = PK",
            first_point + j,
            condition.mach,
            e7(condition.density_ratio)
        );
        point_header(
            s,
            &point,
            1,
            "        KFREQ            1./KFREQ       VELOCITY          DAMPING       FREQUENCY          COMPLEX   EIGENVALUE",
        );
        for (i, &v) in table.speeds.iter().enumerate() {
            let p = table.eigenvalues[i][j];
            let (k, inv) = kfreq(p, v, condition.semichord);
            let _ = writeln!(
                s,
                "     {k:>8.4}        {}  {}  {}",
                e7(inv),
                e7(v),
                root_columns(p)
            );
        }
        let _ = writeln!(s);
    }
}

/// Sweeps at several (density, Mach) combinations, as Nastran's PK prints the loops of a
/// FLUTTER card with several densities and Mach numbers: one PK page per mode of each
/// combination, in the order given, the POINT numbers going on from one combination to the
/// next (the first combination's modes are POINTs 1 to n, the second's n + 1 to 2n, ...), each
/// page with its combination's MACH NUMBER and DENSITY RATIO. The title block names the mode
/// and the combination of every POINT.
pub fn flutter_summary_loops(
    loops: &[(&ModeTable, F06Condition)],
    model: &str,
    computed_by: &str,
) -> String {
    let mut s = String::new();
    let mut names = Vec::new();
    for (table, c) in loops {
        for n in &table.names {
            names.push(format!(
                "{n} (density ratio {}, Mach {:.4})",
                e7(c.density_ratio),
                c.mach
            ));
        }
    }
    title(&mut s, model, "PK", computed_by, &names);
    let mut first = 1;
    for (table, c) in loops {
        pk_pages(&mut s, table, c, first);
        first += table.names.len();
    }
    s
}

/// The points of a matched-point run (Nastran's PKNL): each row's density and Mach number.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchedCondition {
    /// Reference semichord b (k = ωb/V).
    pub semichord: f64,
    /// The density of each point (model units), as the table's rows.
    pub densities: Vec<f64>,
    /// The Mach number of each point.
    pub machs: Vec<f64>,
}

/// Matched points as Nastran's PKNL FLUTTER SUMMARY tables: one per mode, one row per point,
/// the columns KFREQ, 1./KFREQ, DENSITY (model units, as Nastran prints RHOREF times the
/// ratio), MACH NO., VELOCITY, DAMPING (g = 2 Re p/Im p), FREQUENCY (Hz), COMPLEX EIGENVALUE.
pub fn flutter_summary_matched(
    table: &ModeTable,
    model: &str,
    computed_by: &str,
    condition: &MatchedCondition,
) -> String {
    let mut s = String::new();
    title(
        &mut s,
        model,
        "PKNL: matched points",
        computed_by,
        &table.names,
    );
    for j in 0..table.names.len() {
        point_header(
            &mut s,
            &format!("POINT = {:>4}     METHOD = PKNL", j + 1),
            2,
            "        KFREQ            1./KFREQ       DENSITY         MACH NO.         VELOCITY          DAMPING       FREQUENCY          COMPLEX   EIGENVALUE",
        );
        for (i, &v) in table.speeds.iter().enumerate() {
            let p = table.eigenvalues[i][j];
            let (k, inv) = kfreq(p, v, condition.semichord);
            let rho = condition.densities.get(i).copied().unwrap_or(f64::NAN);
            let mach = condition.machs.get(i).copied().unwrap_or(f64::NAN);
            let _ = writeln!(
                s,
                "     {k:>8.4}        {}  {}  {}  {}  {}",
                e7(inv),
                e7(rho),
                e7(mach),
                e7(v),
                root_columns(p)
            );
        }
        let _ = writeln!(s);
    }
    s
}

/// One row of a K-method page: KFREQ, 1./KFREQ, VELOCITY, DAMPING (g), FREQUENCY (Hz) and the
/// COMPLEX EIGENVALUE written as (gω/2, ω), so that 2 Re/Im is the damping column as on the PK
/// pages. A root without physical interpretation has velocity, damping and frequency 0 and its
/// eigenvalue ν = ω²/(1 + ig) of [`crate::stability::kmethod`].
fn k_row(s: &mut String, k: f64, r: &KRoot) {
    let (v, g, w, eig) = if r.physical {
        (
            r.speed,
            r.g,
            r.frequency,
            (0.5 * r.g * r.frequency, r.frequency),
        )
    } else {
        (0.0, 0.0, 0.0, (r.eigenvalue.re, r.eigenvalue.im))
    };
    let _ = writeln!(
        s,
        "     {k:>8.4}        {}  {}  {}  {}  {}  {}",
        e7(1.0 / k),
        e7(v),
        e7(g),
        e7(w / std::f64::consts::TAU),
        e7(eig.0),
        e7(eig.1)
    );
}

/// The K method ([`crate::stability::kmethod`]) at several (density, Mach) combinations as
/// Nastran's FLUTTER SUMMARY prints it. `sorted = false` (METHOD = K): one page per reduced
/// frequency (POINT = the k's place in the loops, going on from one combination to the next),
/// a row per root; `sorted = true` (METHOD = KE, whose roots Nastran sorts into modes): one
/// page per mode (POINT = the mode's place, going on), a row per reduced frequency, the layout
/// pyNastran reads. Each page has its combination's MACH NUMBER and DENSITY RATIO.
pub fn k_method_summary(loops: &[(&KSweep, F06Condition)], model: &str, sorted: bool) -> String {
    let method = if sorted { "KE" } else { "K" };
    let columns = "        KFREQ            1./KFREQ       VELOCITY          DAMPING       FREQUENCY          COMPLEX   EIGENVALUE";
    let mut s = String::new();
    let mut names = Vec::new();
    for (sweep, c) in loops {
        let what = |n: &str| {
            format!(
                "{n} (density ratio {}, Mach {:.4})",
                e7(c.density_ratio),
                c.mach
            )
        };
        if sorted {
            names.extend(sweep.mode_names.iter().map(|n| format!("mode {}", what(n))));
        } else {
            names.extend(
                sweep
                    .reduced_frequencies
                    .iter()
                    .map(|k| format!("k = {k} {}", what("")).replace("  (", " (")),
            );
        }
    }
    let _ = writeln!(
        s,
        "1    fluttersim {} flutter summary of {model}",
        crate::files::VERSION
    );
    let _ = writeln!(
        s,
        "     (Nastran SOL 145 FLUTTER SUMMARY layout, method {method}; computed by the K method, \
         the V-g method)"
    );
    for (j, name) in names.iter().enumerate() {
        let _ = writeln!(s, "     POINT {:>4} = {name}", j + 1);
    }
    let mut point = 1;
    for (sweep, c) in loops {
        let header = |s: &mut String, point: usize| {
            let line = format!(
                "POINT = {point:>4}     MACH NUMBER = {:.4}     DENSITY RATIO = {}     METHOD = {method}",
                c.mach,
                e7(c.density_ratio)
            );
            // Two blank lines before the columns, as Nastran's pages have them (pyNastran's KE
            // reader skips three lines after the POINT line).
            point_header(s, &line, 2, columns);
        };
        if sorted {
            for j in 0..sweep.mode_names.len() {
                header(&mut s, point);
                for (i, &k) in sweep.reduced_frequencies.iter().enumerate() {
                    k_row(&mut s, k, &sweep.roots[i][j]);
                }
                let _ = writeln!(s);
                point += 1;
            }
        } else {
            for (i, &k) in sweep.reduced_frequencies.iter().enumerate() {
                header(&mut s, point);
                for r in &sweep.roots[i] {
                    k_row(&mut s, k, r);
                }
                let _ = writeln!(s);
                point += 1;
            }
        }
    }
    s
}

/// Components per line of an eigenvector table (Nastran's T1 .. R3 columns).
const PER_LINE: usize = 6;

/// The flutter eigenvectors ([`crate::stability::eigenvector`]) as Nastran prints them after
/// the FLUTTER SUMMARY, one page per crossing: "EIGENVECTOR FROM THE PK METHOD", the point
/// (the crossing's mode, as the summary's POINT), Mach number, density ratio and velocity, the
/// eigenvalue p = iω, then the complex eigenvector in magnitude/phase form: the generalized
/// coordinates as scalar points (TYPE S) six to a line, POINT ID. the first coordinate of the
/// line (1-based), the magnitudes on one line and the phases (degrees, 0 to 360) on the next.
/// The largest component is 1.0 (phase 0), as Nastran normalises them. `points` names the
/// summary's points (the modes of the sweep) so each crossing is labelled with its POINT.
pub fn flutter_eigenvectors(
    vectors: &[FlutterEigenvector],
    points: &[String],
    condition: &F06Condition,
) -> String {
    flutter_eigenvectors_each(vectors, points, &vec![*condition; vectors.len()])
}

/// [`flutter_eigenvectors`] with a flight condition per vector (`conditions[n]` for
/// `vectors[n]`: matched points, PKNL, whose crossings each have their own Mach number and
/// density). A vector without a condition is printed with Mach 0 and density ratio 1.
pub fn flutter_eigenvectors_each(
    vectors: &[FlutterEigenvector],
    points: &[String],
    conditions: &[F06Condition],
) -> String {
    let numbers: Vec<usize> = vectors
        .iter()
        .map(|e| {
            points
                .iter()
                .position(|m| *m == e.point.mode)
                .map_or(0, |j| j + 1)
        })
        .collect();
    flutter_eigenvectors_numbered(vectors, &numbers, conditions)
}

/// [`flutter_eigenvectors_each`] with the summary's POINT of each vector given
/// (`point_numbers[n]` for `vectors[n]`): the loops of [`flutter_summary_loops`], whose POINTs
/// go on from one combination to the next.
pub fn flutter_eigenvectors_numbered(
    vectors: &[FlutterEigenvector],
    point_numbers: &[usize],
    conditions: &[F06Condition],
) -> String {
    let mut s = String::new();
    for (n, e) in vectors.iter().enumerate() {
        let condition = conditions.get(n).copied().unwrap_or(F06Condition {
            semichord: 0.0,
            mach: 0.0,
            density_ratio: 1.0,
        });
        let point = point_numbers.get(n).copied().unwrap_or(0);
        let _ = writeln!(s, "1{:>118}", "SUBCASE 1");
        let _ = writeln!(s, "0");
        let _ = writeln!(s, "{:>70}", "EIGENVECTOR FROM THE PK METHOD");
        let _ = writeln!(
            s,
            "      POINT = {point:>4}     MACH NUMBER = {:.4}     DENSITY RATIO = {}     \
             VELOCITY = {}",
            condition.mach,
            e7(condition.density_ratio),
            e7(e.point.speed)
        );
        let _ = writeln!(
            s,
            "      EIGENVALUE = {}  {}     (mode {}, {} at {:.6} Hz)",
            e7(0.0),
            e7(e.point.frequency),
            e.point.mode,
            match e.point.onset {
                Some(false) => "becomes stable again",
                Some(true) => "becomes unstable",
                None => "crossing",
            },
            e.point.frequency / std::f64::consts::TAU
        );
        let _ = writeln!(
            s,
            "{:>62}{:>10}",
            "C O M P L E X   E I G E N V E C T O R   N O .",
            n + 1
        );
        let _ = writeln!(s, "{:>66}", "(MAGNITUDE/PHASE)");
        for (j, c) in e.components.iter().enumerate() {
            let _ = writeln!(s, "      COMPONENT {:>4} = {}", j + 1, c.coordinate);
        }
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "      POINT ID.   TYPE          T1             T2             T3             R1             R2             R3"
        );
        for (row, chunk) in e.components.chunks(PER_LINE).enumerate() {
            let mut mags = format!("0 {:>12}      S   ", row * PER_LINE + 1);
            let mut phases = format!("  {:>12}          ", "");
            for c in chunk {
                let _ = write!(mags, "  {:>13}", e6(c.magnitude));
                let _ = write!(phases, "  {:>13.4}", c.phase_deg);
            }
            let _ = writeln!(s, "{}", mags.trim_end());
            let _ = writeln!(s, "{}", phases.trim_end());
        }
        let _ = writeln!(s);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_complex::Complex64;

    #[test]
    fn rows_have_the_seven_columns_nastran_prints() {
        let table = ModeTable {
            speeds: vec![10.0, 20.0],
            names: vec!["plunge".into(), "pitch".into()],
            eigenvalues: vec![
                vec![Complex64::new(-1.0, 30.0), Complex64::new(-2.0, 50.0)],
                vec![Complex64::new(0.5, 32.0), Complex64::new(-3.0, 0.0)],
            ],
        };
        let c = F06Condition {
            semichord: 0.5,
            mach: 0.0,
            density_ratio: 1.0,
        };
        let text = flutter_summary(&table, "m", "p-k (complex form)", &c);
        assert!(text.contains("method PK; computed by p-k (complex form)"));
        assert_eq!(text.matches("FLUTTER  SUMMARY").count(), 2);
        let rows: Vec<Vec<f64>> = text
            .lines()
            .map(|l| {
                l.split_whitespace()
                    .map(|t| t.parse::<f64>())
                    .collect::<Result<Vec<_>, _>>()
            })
            .filter_map(Result::ok)
            .filter(|r| r.len() == 7)
            .collect();
        assert_eq!(rows.len(), 4);
        // k = 30 · 0.5/10, g = 2 Re/Im, f = Im/2π
        let r = &rows[0];
        assert!((r[0] - 1.5).abs() < 1e-12 && (r[1] - 1.0 / 1.5).abs() < 1e-7);
        assert!((r[3] + 2.0 / 30.0).abs() < 1e-9, "g = 2 (-1)/30");
        assert!((r[4] - 30.0 / std::f64::consts::TAU).abs() < 1e-6);
        // a static root: g as large as Nastran's, k = 0
        assert_eq!((rows[3][0], rows[3][3]), (0.0, -1e30));
        let matched = flutter_summary_matched(
            &table,
            "m",
            "p-k",
            &MatchedCondition {
                semichord: 0.5,
                densities: vec![1.225, 0.9],
                machs: vec![0.0, 0.5],
            },
        );
        let nine: Vec<Vec<f64>> = matched
            .lines()
            .filter_map(|l| {
                l.split_whitespace()
                    .map(|t| t.parse::<f64>())
                    .collect::<Result<Vec<_>, _>>()
                    .ok()
            })
            .filter(|r| r.len() == 9)
            .collect();
        assert_eq!(nine.len(), 4);
        assert_eq!((nine[1][2], nine[1][3], nine[1][4]), (0.9, 0.5, 20.0));
        assert!(matched.contains("METHOD = PKNL"));
        let subcase = text.lines().find(|l| l.contains("SUBCASE")).unwrap();
        assert!(
            subcase.find("SUBCASE").unwrap() >= 109,
            "pyNastran looks at columns 109+"
        );
    }
}
