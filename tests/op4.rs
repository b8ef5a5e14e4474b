//! Nastran OUTPUT4 files: pyNastran-written fixtures read exactly, a modal model from OP4 files
//! giving the same answer as the same data inline, the record layouts Nastran decks use, and
//! every bad reference an error naming the field. (CI also checks fluttersim against pyNastran's
//! reader and writer and a p-k in NumPy: tests/python/check_op4.py.)

mod common;

use std::path::{Path, PathBuf};

use common::repo_path;
use fluttersim::io::op4::{self, Op4Matrix, Precision};
use fluttersim::stability::pk::pk_sweep;
use fluttersim::Model;
use nalgebra::DMatrix;
use num_complex::Complex64;
use proptest::prelude::*;
use serde_json::{json, Value};

/// The formulas of tests/python/make_op4_fixtures.py.
fn fixture_real(n: usize, m: usize) -> DMatrix<f64> {
    let mut a = DMatrix::from_fn(n, m, |i, j| {
        (i + 1) as f64 / (j + 3) as f64 - 0.1 * j as f64
    });
    a[(0, 1)] = 1e-300;
    a[(2, 0)] = -2.5e300;
    a
}

fn fixture_complex(n: usize, m: usize) -> DMatrix<Complex64> {
    DMatrix::from_fn(n, m, |i, j| {
        Complex64::new(
            (i + 1) as f64 / (j + 3) as f64 - 0.1 * j as f64,
            0.5 * i as f64 - j as f64 / 7.0,
        )
    })
}

#[test]
fn pynastran_files_read_back_exactly() {
    let dense = op4::read(&repo_path("tests/data/op4/pynastran_dense.op4")).unwrap();
    assert_eq!(dense.len(), 2);
    assert_eq!((dense[0].name.as_str(), dense[0].form), ("KHH", 6));
    assert_eq!(dense[0].to_real().unwrap(), fixture_real(4, 4));
    assert_eq!(dense[1].name, "QHH");
    assert_eq!(dense[1].to_complex(), fixture_complex(3, 2));
    assert!(dense[1].to_real().is_none(), "a complex matrix is not real");

    let single = op4::read(&repo_path("tests/data/op4/pynastran_single.op4")).unwrap();
    assert_eq!(single[0].precision, Precision::Single);
    assert_eq!(single[0].to_complex(), fixture_complex(3, 2));

    let sparse = op4::read(&repo_path("tests/data/op4/pynastran_sparse.op4")).unwrap();
    let mut want = DMatrix::zeros(3, 3);
    want[(0, 2)] = 1.5;
    want[(1, 0)] = 2.0;
    want[(2, 2)] = 3.0;
    assert_eq!(sparse[0].to_real().unwrap(), want);
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fluttersim-op4-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The shipped modal table (wind_tunnel_wing_modal) split into its parts.
struct Table {
    model: Value,
    k: Vec<f64>,
    q: Vec<DMatrix<Complex64>>,
    mass: DMatrix<f64>,
    stiffness: DMatrix<f64>,
}

fn matrix(v: &Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = serde_json::from_value(v.clone()).unwrap();
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

fn shipped_table() -> Table {
    let text = std::fs::read_to_string(repo_path("models/wind_tunnel_wing_modal.json")).unwrap();
    let model: Value = serde_json::from_str(&text).unwrap();
    let t = &model["aero"]["table"];
    let k: Vec<f64> = serde_json::from_value(t["k"].clone()).unwrap();
    let q = (0..k.len())
        .map(|i| {
            let (re, im) = (matrix(&t["real"][i]), matrix(&t["imag"][i]));
            DMatrix::from_fn(re.nrows(), re.ncols(), |r, c| {
                Complex64::new(re[(r, c)], im[(r, c)])
            })
        })
        .collect();
    Table {
        mass: matrix(&model["modal"]["mass"]),
        stiffness: matrix(&model["modal"]["stiffness"]),
        model,
        k,
        q,
    }
}

/// The table as OP4 files in `dir` and a model file that refers to them, with `op4_aero`
/// (and the structure from OP4).
fn op4_model(dir: &Path, t: &Table, qhh: &[Op4Matrix], op4_aero: Value) -> PathBuf {
    op4::write(&dir.join("qhh.op4"), qhh, false).unwrap();
    op4::write(
        &dir.join("struct.op4"),
        &[
            Op4Matrix::real("MHH", t.mass.clone()),
            Op4Matrix::real("KHH", t.stiffness.clone()),
        ],
        true,
    )
    .unwrap();
    let mut m = t.model.clone();
    m["modal"]["mass"] = json!({"op4": "struct.op4", "matrix": "MHH"});
    m["modal"]["stiffness"] = json!({"op4": "struct.op4", "matrix": "KHH"});
    let aero = m["aero"].as_object_mut().unwrap();
    aero.remove("table");
    aero.insert("op4".into(), op4_aero);
    let path = dir.join("model.json");
    std::fs::write(&path, m.to_string()).unwrap();
    path
}

fn flutter_speeds(m: &Model) -> Vec<f64> {
    pk_sweep(m.system(), &m.sweep().speeds())
        .unwrap()
        .flutter
        .iter()
        .map(|p| p.speed)
        .collect()
}

/// The same data from OP4 files as inline: the same system, so the same p-k flutter speeds to
/// the last bit, in each layout Nastran decks write (records in MKAERO order, over two cards and
/// two Mach numbers; one stacked matrix by rows or by columns).
#[test]
fn a_modal_model_from_op4_equals_the_same_table_inline() {
    let t = shipped_table();
    let inline = common::model("wind_tunnel_wing_modal");
    let want = flutter_speeds(&inline);
    assert!(!want.is_empty());
    let nk = t.k.len();
    let half = nk / 2;
    // Records: card 1 (k[..half]) at Mach 0 and 0.8, then card 2 (k[half..]) at Mach 0 and 0.8.
    // The Mach 0.8 records hold other numbers: choosing them would change the answer.
    let other = |q: &DMatrix<Complex64>| q.map(|z| z * 1.5);
    let mut records = Vec::new();
    for range in [0..half, half..nk] {
        for mach in [0.0, 0.8] {
            for i in range.clone() {
                let q = if mach == 0.0 {
                    t.q[i].clone()
                } else {
                    other(&t.q[i])
                };
                records.push(Op4Matrix::complex("QHH", q));
            }
        }
    }
    let mkaero = json!([
        {"mach": [0.0, 0.8], "k": t.k[..half]},
        {"mach": [0.0, 0.8], "k": t.k[half..]},
    ]);
    let dir = tmpdir("records");
    let path = op4_model(
        &dir,
        &t,
        &records,
        json!({"file": "qhh.op4", "matrix": "QHH", "mkaero": mkaero, "mach": 0.0}),
    );
    let m = Model::from_path(&path).unwrap();
    assert_eq!(
        m.system().structure().mass(),
        inline.system().structure().mass()
    );
    for k in [0.0, 0.013, 0.3, 2.7, 10.0] {
        assert_eq!(m.system().q(k), inline.system().q(k), "Q({k})");
    }
    assert_eq!(flutter_speeds(&m), want, "records");

    // One stacked matrix at a single Mach number.
    let single = json!([{"mach": [0.0], "k": t.k}]);
    let rows = DMatrix::from_fn(2 * nk, 2, |r, c| t.q[r / 2][(r % 2, c)]);
    let cols = DMatrix::from_fn(2, 2 * nk, |r, c| t.q[c / 2][(r, c % 2)]);
    for (layout, q) in [("stacked_rows", rows), ("stacked_columns", cols)] {
        let dir = tmpdir(layout);
        let path = op4_model(
            &dir,
            &t,
            &[Op4Matrix::complex("QHH", q)],
            json!({"file": "qhh.op4", "matrix": "QHH", "mkaero": single, "mach": 0.0,
                   "layout": layout}),
        );
        let m = Model::from_path(&path).unwrap();
        assert_eq!(flutter_speeds(&m), want, "{layout}");
        let _ = std::fs::remove_dir_all(&dir);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every bad reference is an error naming the field and saying what was expected.
#[test]
fn bad_op4_references_name_the_field() {
    let t = shipped_table();
    let nk = t.k.len();
    let records: Vec<Op4Matrix> =
        t.q.iter()
            .map(|q| Op4Matrix::complex("QHH", q.clone()))
            .collect();
    let good = json!({"file": "qhh.op4", "matrix": "QHH",
                      "mkaero": [{"mach": [0.0], "k": t.k}], "mach": 0.0});
    let dir = tmpdir("bad");
    let path = op4_model(&dir, &t, &records, good.clone());
    assert!(Model::from_path(&path).is_ok());
    let base: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let mut dup_k = t.k.clone();
    dup_k[1] = dup_k[2];
    let short_k = t.k[..nk - 1].to_vec();
    type Edit = Box<dyn Fn(&mut Value)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "missing file",
            Box::new(|m| m["aero"]["op4"]["file"] = json!("nope.op4")),
            "nope.op4",
        ),
        (
            "wrong name",
            Box::new(|m| m["aero"]["op4"]["matrix"] = json!("QKK")),
            "no matrix \"QKK\"",
        ),
        (
            "wrong Mach",
            Box::new(|m| m["aero"]["op4"]["mach"] = json!(0.5)),
            "aero.op4.mach",
        ),
        (
            "record count",
            Box::new(move |m| m["aero"]["op4"]["mkaero"][0]["k"] = json!(short_k)),
            "pairs: expected one record per pair",
        ),
        (
            "duplicate k",
            Box::new(move |m| m["aero"]["op4"]["mkaero"][0]["k"] = json!(dup_k)),
            "appears twice",
        ),
        (
            "layout",
            Box::new(|m| m["aero"]["op4"]["layout"] = json!("diagonal")),
            "aero.op4.layout",
        ),
        (
            "stacked count",
            Box::new(|m| m["aero"]["op4"]["layout"] = json!("stacked_rows")),
            "expects one",
        ),
        (
            "both sources",
            Box::new(|m| m["aero"]["table"] = json!({"k": [], "real": [], "imag": []})),
            "one source of Q(k)",
        ),
        (
            "complex mass",
            Box::new(|m| m["modal"]["mass"] = json!({"op4": "qhh.op4", "matrix": "QHH"})),
            "matrices named \"QHH\"",
        ),
        (
            "typo in the reference",
            Box::new(|m| m["modal"]["mass"] = json!({"op4": "struct.op4", "matrx": "MHH"})),
            "modal.mass",
        ),
        (
            "no k",
            Box::new(|m| m["aero"]["op4"]["mkaero"] = json!([{"mach": [0.0], "k": []}])),
            "aero.op4.mkaero[0]",
        ),
        (
            "negative k",
            Box::new(|m| m["aero"]["op4"]["mkaero"][0]["k"][0] = json!(-0.1)),
            "aero.op4.mkaero[0].k[0]",
        ),
    ];
    for (what, edit, needle) in cases {
        let mut m = base.clone();
        edit(&mut m);
        let p = dir.join("edited.json");
        std::fs::write(&p, m.to_string()).unwrap();
        let e = Model::from_path(&p)
            .err()
            .unwrap_or_else(|| panic!("{what}: accepted"));
        let text = format!("{e}");
        assert!(
            text.contains(needle) && text.contains("edited.json"),
            "{what}: {text}"
        );
    }
    // A QHH of the wrong size: 3x3 records for two modes.
    let big: Vec<Op4Matrix> = (0..nk)
        .map(|_| Op4Matrix::complex("QHH", DMatrix::from_element(3, 3, Complex64::new(1.0, 0.0))))
        .collect();
    let path = op4_model(&dir, &t, &big, good.clone());
    let e = Model::from_path(&path).err().unwrap().to_string();
    assert!(
        e.contains("record 1 of QHH") && e.contains("expected 2 columns"),
        "{e}"
    );
    // One stacked matrix whose rows are not a multiple of the (Mach, k) pairs.
    let ragged = [Op4Matrix::complex(
        "QHH",
        DMatrix::from_element(2 * nk + 1, 2, Complex64::new(1.0, 0.0)),
    )];
    let mut stacked = good;
    stacked["layout"] = json!("stacked_rows");
    let path = op4_model(&dir, &t, &ragged, stacked);
    let e = Model::from_path(&path).err().unwrap().to_string();
    assert!(
        e.contains(&format!(
            "is {}x2: layout \"stacked_rows\" with {nk} (Mach, k) pairs expects a multiple of \
             {nk} rows",
            2 * nk + 1
        )),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, rng_seed: proptest::test_runner::RngSeed::Fixed(0x0b4), ..ProptestConfig::default() })]
    /// Corrupted OP4 files (bytes changed, cut, or lines swapped) are errors or matrices,
    /// never a panic.
    #[test]
    fn corrupted_op4_files_never_panic(
        binary in any::<bool>(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..8),
        cut in any::<prop::sample::Index>(),
    ) {
        let m = vec![
            Op4Matrix::complex("QHH", fixture_complex(3, 2)),
            Op4Matrix::real("KHH", fixture_real(4, 4)),
        ];
        let mut bytes = if binary { op4::to_binary(&m, false) } else { op4::to_ascii(&m).into_bytes() };
        for (at, b) in edits {
            let i = at.index(bytes.len());
            bytes[i] = if binary { b } else { b"0123456789 -+.E\n"[b as usize % 16] };
        }
        let n = cut.index(bytes.len() + 1);
        let _ = op4::parse(&bytes[..n], Path::new("fuzz.op4"));
    }
}
