//! Exports of a model's state space for other tools: JSON, NumPy `.npz`, MATLAB level-5 `.mat`,
//! Nastran OUTPUT4 (ASCII or binary; the matrices of [`to_op4`]).
//!
//! Every format holds the same named arrays (row-major shapes as numpy reports them):
//!
//! | name | shape | what |
//! |---|---|---|
//! | `A`, `B`, `C`, `D` | states×states, states×inputs, outputs×states, outputs×inputs | `ẋ = Ax + Bu`, `y = Cx + Du` |
//! | `state_names`, `input_names`, `output_names` | strings | in the order of the rows and columns |
//! | `output_units` | strings | one per output |
//! | `eigenvalues_re`, `eigenvalues_im` | states | of A (fluttersim's, for checking) |
//! | `speed`, `density`, `semichord` | 1 | the flight condition (model units) |
//! | `M`, `Cs`, `K` | n×n | structural mass, damping, stiffness |
//! | `mode_names` | n strings | the coordinates |
//! | `rfa_lags` | n_l | the lags γ_j (reduced) |
//! | `rfa_A0`, `rfa_A1`, `rfa_A2` | rows×n | polynomial part of the realization |
//! | `rfa_D`, `rfa_R`, `rfa_E` | rows×n_a, n_a, n_a×n | lag part `D (sI − R)⁻¹ E s` |
//! | `rfa_coefficients` | (3 + n_l)×rows×n | Roger's `A0 … A_{2+n_l}` (Roger fits only) |
//! | `rfa_max_rel_error` | 1 | the fit's largest relative element error |
//! | `rfa_element_max_rel_error` | rows×n | per element |
//! | `k`, `Q_re`, `Q_im` | nk, nk×rows×n | the generalized aerodynamic forces tabulated |
//! | `plant_A` … `plant_D`, `plant_input_names`, `plant_output_names`, `plant_state_names` | | with actuators only: the open-loop plant for control design, the actuators in series ([`crate::control::plant_with_actuators`]: inputs the system's then `<actuator>_command`, outputs the system's then `<actuator>_position`) |
//!
//! `.npz` is a zip archive (stored, no compression) of `.npy` files (format 1.0, little-endian
//! `<f8` and `<U` arrays). `.mat` is a MATLAB level-5 file: one `double` matrix per array
//! (N-dimensional where needed, column-major as MATLAB stores it) and `char` matrices for the
//! names (one row each, space-padded).
//!
//! ## References
//! - NumPy Enhancement Proposal 1, *A simple file format for NumPy arrays*.
//! - MathWorks, *MAT-File Format*, version 7 (level 5), 2019.
//! - PKWARE, *APPNOTE.TXT — .ZIP File Format Specification*, 6.3.

use std::path::Path;

use nalgebra::DMatrix;

use crate::error::LogError;
use crate::io::array_file::{
    MI_DOUBLE, MI_INT32, MI_INT8, MI_MATRIX, MI_UINT16, MI_UINT32, MX_CHAR, MX_DOUBLE,
};
use crate::io::model_file::Model;
use crate::linalg::eigenvalues_real;
use crate::rfa::Fit;
use crate::statespace::StateSpace;
use crate::system::AeroelasticSystem;

/// An exported array.
#[derive(Debug, Clone, PartialEq)]
pub enum Array {
    /// Row-major f64 data of the given shape.
    F64 { shape: Vec<usize>, data: Vec<f64> },
    /// A list of strings.
    Str(Vec<String>),
}

impl Array {
    fn matrix(m: &DMatrix<f64>) -> Self {
        let data = (0..m.nrows())
            .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
            .collect();
        Self::F64 {
            shape: vec![m.nrows(), m.ncols()],
            data,
        }
    }

    fn vector(v: Vec<f64>) -> Self {
        Self::F64 {
            shape: vec![v.len()],
            data: v,
        }
    }

    fn scalar(v: f64) -> Self {
        Self::F64 {
            shape: vec![1],
            data: vec![v],
        }
    }

    fn stack(ms: &[DMatrix<f64>]) -> Self {
        let (r, c) = ms.first().map_or((0, 0), |m| m.shape());
        let data = ms
            .iter()
            .flat_map(|m| (0..r).flat_map(move |i| (0..c).map(move |j| m[(i, j)])))
            .collect();
        Self::F64 {
            shape: vec![ms.len(), r, c],
            data,
        }
    }
}

/// Which file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportFormat {
    Json,
    Npz,
    Mat,
    /// Nastran OUTPUT4 (ASCII): see [`to_op4`].
    Op4,
    /// The same as a binary OP4 file (little-endian, double precision).
    Op4Binary,
}

/// Errors of an export.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    #[error("rational function fit")]
    Fit(#[from] crate::error::FitError),
    #[error("the linear model")]
    Case(#[from] crate::case::CaseError),
    #[error("state-space model")]
    StateSpace(#[from] crate::error::StateSpaceError),
    #[error("eigenvalues")]
    Linalg(#[from] crate::error::LinalgError),
    #[error("writing the export")]
    Write(#[from] LogError),
    #[error("`speed` = {0:?}: expected a finite airspeed > 0 (model units)")]
    Speed(f64),
    #[error("the plant with actuators")]
    Control(#[from] crate::control::ControlError),
}

/// The named arrays of the module doc for `model` at `speed`, with Q tabulated at `k`.
pub fn contents(model: &Model, speed: f64, k: &[f64]) -> Result<Vec<(String, Array)>, ExportError> {
    Ok(contents_with_trust(model, speed, k)?.0)
}

/// [`contents`] and the linear model's check against p-k ([`crate::case::Trust`]), which is also
/// among the arrays as `trust` (its summary line, then its warnings).
pub fn contents_with_trust(
    model: &Model,
    speed: f64,
    k: &[f64],
) -> Result<(Vec<(String, Array)>, crate::case::Trust), ExportError> {
    if !(speed.is_finite() && speed > 0.0) {
        return Err(ExportError::Speed(speed));
    }
    let system = model.system();
    let fitted = model.case()?.fit(false)?;
    let ss = fitted.state_space(system, speed)?;
    let fit = &fitted.fit;
    let mut out = state_space_arrays(&ss, system, speed)?;
    out.extend(rfa_arrays(fit));
    let q: Vec<DMatrix<num_complex::Complex64>> = k.iter().map(|&k| system.q_full(k)).collect();
    out.push(("k".into(), Array::vector(k.to_vec())));
    out.push((
        "Q_re".into(),
        Array::stack(&q.iter().map(|m| m.map(|z| z.re)).collect::<Vec<_>>()),
    ));
    out.push((
        "Q_im".into(),
        Array::stack(&q.iter().map(|m| m.map(|z| z.im)).collect::<Vec<_>>()),
    ));
    let actuators = model.actuators();
    if !actuators.is_empty() {
        out.extend(plant_arrays(&ss, &actuators)?);
    }
    let mut trust = fitted.trust;
    trust.warnings.extend(trust.outside(speed));
    let mut lines = vec![trust.summary()];
    lines.extend(fit.report.warnings.iter().map(ToString::to_string));
    lines.extend(trust.warnings.iter().cloned());
    out.push(("trust".into(), Array::Str(lines)));
    Ok((out, trust))
}

/// The state space's matrices, names and eigenvalues, the flight condition and the structure.
fn state_space_arrays(
    ss: &StateSpace,
    system: &AeroelasticSystem,
    speed: f64,
) -> Result<Vec<(String, Array)>, ExportError> {
    let eig = eigenvalues_real(ss.a(), || format!("the state-space model at U = {speed}"))?;
    let s = system.structure();
    Ok(vec![
        ("A".into(), Array::matrix(ss.a())),
        ("B".into(), Array::matrix(ss.b())),
        ("C".into(), Array::matrix(ss.c())),
        ("D".into(), Array::matrix(ss.d())),
        ("state_names".into(), Array::Str(ss.state_names().to_vec())),
        ("input_names".into(), Array::Str(ss.input_names().to_vec())),
        (
            "output_names".into(),
            Array::Str(ss.outputs().iter().map(|s| s.name.clone()).collect()),
        ),
        (
            "output_units".into(),
            Array::Str(ss.outputs().iter().map(|s| s.unit.clone()).collect()),
        ),
        (
            "eigenvalues_re".into(),
            Array::vector(eig.iter().map(|z| z.re).collect()),
        ),
        (
            "eigenvalues_im".into(),
            Array::vector(eig.iter().map(|z| z.im).collect()),
        ),
        ("speed".into(), Array::scalar(speed)),
        ("density".into(), Array::scalar(system.density())),
        ("semichord".into(), Array::scalar(system.semichord())),
        ("M".into(), Array::matrix(s.mass())),
        ("Cs".into(), Array::matrix(s.damping())),
        ("K".into(), Array::matrix(s.stiffness())),
        ("mode_names".into(), Array::Str(s.names().to_vec())),
    ])
}

/// The fit's realization (lags, polynomial and lag parts, Roger's coefficients) and errors.
fn rfa_arrays(fit: &Fit) -> Vec<(String, Array)> {
    let r = &fit.realization;
    let lag = r.lag_form();
    let mut out: Vec<(String, Array)> = vec![
        ("rfa_lags".into(), Array::vector(r.lags().to_vec())),
        ("rfa_A0".into(), Array::matrix(r.a0())),
        ("rfa_A1".into(), Array::matrix(r.a1())),
        ("rfa_A2".into(), Array::matrix(r.a2())),
        ("rfa_D".into(), Array::matrix(&lag.d)),
        ("rfa_R".into(), Array::vector(lag.r.clone())),
        ("rfa_E".into(), Array::matrix(&lag.e)),
        (
            "rfa_max_rel_error".into(),
            Array::scalar(fit.report.max_rel_error),
        ),
    ];
    if let Some(roger) = r.as_roger() {
        out.push(("rfa_coefficients".into(), Array::stack(&roger.coefficients)));
    }
    let (rows, cols) = r.shape();
    let mut per = DMatrix::zeros(rows, cols);
    for e in &fit.report.elements {
        per[(e.row, e.col)] = e.max_rel_error;
    }
    out.push(("rfa_element_max_rel_error".into(), Array::matrix(&per)));
    out
}

/// The open-loop plant with the actuators in series (`plant_*`).
fn plant_arrays(
    ss: &StateSpace,
    actuators: &[crate::control::Actuator],
) -> Result<Vec<(String, Array)>, ExportError> {
    let plant = crate::control::plant_with_actuators(
        &crate::control::Lti::from_state_space(ss),
        actuators,
    )?;
    let mut states = ss.state_names().to_vec();
    for a in actuators {
        let order = a.lti().states();
        states.extend((0..order).map(|i| format!("{}_actuator_{i}", a.name)));
    }
    Ok(vec![
        ("plant_A".into(), Array::matrix(&plant.a)),
        ("plant_B".into(), Array::matrix(&plant.b)),
        ("plant_C".into(), Array::matrix(&plant.c)),
        ("plant_D".into(), Array::matrix(&plant.d)),
        ("plant_state_names".into(), Array::Str(states)),
        ("plant_input_names".into(), Array::Str(plant.inputs)),
        ("plant_output_names".into(), Array::Str(plant.outputs)),
    ])
}

/// Writes the state space of `model` at `speed` to `path` (atomically); returns the linear
/// model's check against p-k, for the report.
pub fn export(
    model: &Model,
    speed: f64,
    k: &[f64],
    format: ExportFormat,
    path: &Path,
) -> Result<crate::case::Trust, ExportError> {
    let (arrays, trust) = contents_with_trust(model, speed, k)?;
    let bytes = match format {
        ExportFormat::Json => to_json(&arrays),
        ExportFormat::Npz => to_npz(&arrays),
        ExportFormat::Mat => to_mat(
            &arrays,
            &format!(
                "fluttersim {} export of {}",
                crate::files::VERSION,
                model.name()
            ),
        ),
        ExportFormat::Op4 => crate::io::op4::to_ascii(&to_op4(&arrays)).into_bytes(),
        ExportFormat::Op4Binary => crate::io::op4::to_binary(&to_op4(&arrays), false),
    };
    crate::files::write_atomically(path, &bytes)?;
    Ok(trust)
}

/// The arrays as Nastran OUTPUT4 matrices, named as a Nastran user expects them: `A`, `B`, `C`,
/// `D` (the state space), `MHH`, `BHH`, `KHH` (structure), `QHH` (one complex record per
/// tabulated k, all named `QHH`, as a SOL 145 DMAP loop writes them), `KLIST` (the k of the
/// records, a column), `EIGRE`, `EIGIM` (the eigenvalues of A, columns). Names, units and the
/// RFA are in the other formats.
pub fn to_op4(arrays: &[(String, Array)]) -> Vec<crate::io::op4::Op4Matrix> {
    use crate::io::op4::Op4Matrix;
    let get = |name: &str| arrays.iter().find(|(n, _)| n == name).map(|(_, a)| a);
    let matrix = |a: &Array| -> Option<DMatrix<f64>> {
        match a {
            Array::F64 { shape, data } if shape.len() == 2 => {
                Some(DMatrix::from_row_slice(shape[0], shape[1], data))
            }
            Array::F64 { shape, data } if shape.len() == 1 => {
                Some(DMatrix::from_column_slice(shape[0], 1, data))
            }
            _ => None,
        }
    };
    let mut out = Vec::new();
    for (from, to) in [
        ("A", "A"),
        ("B", "B"),
        ("C", "C"),
        ("D", "D"),
        ("M", "MHH"),
        ("Cs", "BHH"),
        ("K", "KHH"),
    ] {
        if let Some(m) = get(from).and_then(matrix) {
            out.push(Op4Matrix::real(to, m));
        }
    }
    if let (Some(Array::F64 { shape, data: re }), Some(Array::F64 { data: im, .. })) =
        (get("Q_re"), get("Q_im"))
    {
        if let [nk, rows, cols] = shape[..] {
            for i in 0..nk {
                let at = |r: usize, c: usize| i * rows * cols + r * cols + c;
                out.push(Op4Matrix::complex(
                    "QHH",
                    DMatrix::from_fn(rows, cols, |r, c| {
                        num_complex::Complex64::new(re[at(r, c)], im[at(r, c)])
                    }),
                ));
            }
        }
    }
    for (from, to) in [
        ("k", "KLIST"),
        ("eigenvalues_re", "EIGRE"),
        ("eigenvalues_im", "EIGIM"),
    ] {
        if let Some(m) = get(from).and_then(matrix) {
            out.push(Op4Matrix::real(to, m));
        }
    }
    out
}

/// The arrays as one JSON object: numbers as nested lists of the array's shape, names as lists.
pub fn to_json(arrays: &[(String, Array)]) -> Vec<u8> {
    fn nest(shape: &[usize], data: &[f64]) -> serde_json::Value {
        match shape {
            [first, rest @ ..] if !rest.is_empty() => {
                let size: usize = rest.iter().product();
                serde_json::Value::from(
                    (0..*first)
                        .map(|i| nest(rest, &data[i * size..(i + 1) * size]))
                        .collect::<Vec<_>>(),
                )
            }
            _ => serde_json::Value::from(data.to_vec()),
        }
    }
    let mut map = serde_json::Map::new();
    for (name, a) in arrays {
        let v = match a {
            Array::F64 { shape, data } => nest(shape, data),
            Array::Str(s) => serde_json::Value::from(s.clone()),
        };
        map.insert(name.clone(), v);
    }
    let mut out = serde_json::to_vec_pretty(&serde_json::Value::Object(map)).unwrap_or_default();
    out.push(b'\n');
    out
}

/// The width of a string array's fixed-width elements, in characters: its longest string's (at
/// least 1), as NumPy's `<U` and MATLAB's char arrays store them.
fn string_width(s: &[String]) -> usize {
    s.iter()
        .map(|x| x.chars().count())
        .max()
        .unwrap_or(0)
        .max(1)
}

/// One `.npy` file (format 1.0).
pub fn npy(a: &Array) -> Vec<u8> {
    let (descr, shape, payload): (String, Vec<usize>, Vec<u8>) = match a {
        Array::F64 { shape, data } => (
            "<f8".into(),
            shape.clone(),
            data.iter().flat_map(|v| v.to_le_bytes()).collect(),
        ),
        Array::Str(s) => {
            let width = string_width(s);
            let mut bytes = Vec::with_capacity(s.len() * width * 4);
            for x in s {
                let mut n = 0;
                for c in x.chars() {
                    bytes.extend((c as u32).to_le_bytes());
                    n += 1;
                }
                bytes.extend(std::iter::repeat_n(0u8, 4 * (width - n)));
            }
            (format!("<U{width}"), vec![s.len()], bytes)
        }
    };
    let dims = match shape.len() {
        1 => format!("({},)", shape[0]),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {dims}, }}");
    // Magic (6) + version (2) + length (2) + header + '\n' is a multiple of 64.
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - total % 64) % 64));
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend((header.len() as u16).to_le_bytes());
    out.extend(header.as_bytes());
    out.extend(payload);
    out
}

/// A zip archive of stored (uncompressed) `NAME.npy` members.
pub fn to_npz(arrays: &[(String, Array)]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut central = Vec::new();
    for (name, a) in arrays {
        let data = npy(a);
        let file = format!("{name}.npy");
        let crc = crc32fast::hash(&data);
        let offset = out.len() as u32;
        let size = data.len() as u32;
        // Local file header.
        out.extend(0x0403_4b50u32.to_le_bytes());
        out.extend(20u16.to_le_bytes()); // version needed
        out.extend(0u16.to_le_bytes()); // flags
        out.extend(0u16.to_le_bytes()); // method: stored
        out.extend(0u16.to_le_bytes()); // time
        out.extend(0x21u16.to_le_bytes()); // date: 1980-01-01
        out.extend(crc.to_le_bytes());
        out.extend(size.to_le_bytes());
        out.extend(size.to_le_bytes());
        out.extend((file.len() as u16).to_le_bytes());
        out.extend(0u16.to_le_bytes()); // extra
        out.extend(file.as_bytes());
        out.extend(&data);
        // Central directory entry.
        central.extend(0x0201_4b50u32.to_le_bytes());
        central.extend(20u16.to_le_bytes()); // made by
        central.extend(20u16.to_le_bytes()); // needed
        central.extend(0u16.to_le_bytes());
        central.extend(0u16.to_le_bytes());
        central.extend(0u16.to_le_bytes());
        central.extend(0x21u16.to_le_bytes());
        central.extend(crc.to_le_bytes());
        central.extend(size.to_le_bytes());
        central.extend(size.to_le_bytes());
        central.extend((file.len() as u16).to_le_bytes());
        central.extend(0u16.to_le_bytes()); // extra
        central.extend(0u16.to_le_bytes()); // comment
        central.extend(0u16.to_le_bytes()); // disk
        central.extend(0u16.to_le_bytes()); // internal attributes
        central.extend(0u32.to_le_bytes()); // external attributes
        central.extend(offset.to_le_bytes());
        central.extend(file.as_bytes());
    }
    let cd_offset = out.len() as u32;
    let cd_size = central.len() as u32;
    out.extend(central);
    out.extend(0x0605_4b50u32.to_le_bytes());
    out.extend(0u16.to_le_bytes());
    out.extend(0u16.to_le_bytes());
    out.extend((arrays.len() as u16).to_le_bytes());
    out.extend((arrays.len() as u16).to_le_bytes());
    out.extend(cd_size.to_le_bytes());
    out.extend(cd_offset.to_le_bytes());
    out.extend(0u16.to_le_bytes());
    out
}

/// The MAT-file array classes as the array-flags word holds them.
const MX_CHAR_CLASS: u32 = MX_CHAR as u32;
const MX_DOUBLE_CLASS: u32 = MX_DOUBLE as u32;

/// A tagged data element, padded to 8 bytes.
fn mat_element(kind: u32, data: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(8 + data.len() + 7);
    out.extend(kind.to_le_bytes());
    out.extend((data.len() as u32).to_le_bytes());
    out.extend(data);
    while out.len() % 8 != 0 {
        out.push(0);
    }
    out
}

/// One `miMATRIX` element: class, dims (column-major data), name, real part.
fn mat_matrix(name: &str, class: u32, dims: &[usize], data_kind: u32, data: &[u8]) -> Vec<u8> {
    let mut body = Vec::new();
    let flags: Vec<u8> = [class, 0u32].iter().flat_map(|v| v.to_le_bytes()).collect();
    body.extend(mat_element(MI_UINT32, &flags));
    let d: Vec<u8> = dims
        .iter()
        .flat_map(|&v| (v as i32).to_le_bytes())
        .collect();
    body.extend(mat_element(MI_INT32, &d));
    body.extend(mat_element(MI_INT8, name.as_bytes()));
    body.extend(mat_element(data_kind, data));
    mat_element(MI_MATRIX, &body)
}

/// A MATLAB level-5 MAT-file of the arrays: doubles with their shape (a vector as a column),
/// names as space-padded char matrices (one string per row).
pub fn to_mat(arrays: &[(String, Array)], description: &str) -> Vec<u8> {
    let mut out = Vec::new();
    let mut text = format!("MATLAB 5.0 MAT-file, {description}").into_bytes();
    text.truncate(116);
    text.resize(116, b' ');
    out.extend(text);
    out.extend([0u8; 8]); // subsystem data offset
    out.extend(0x0100u16.to_le_bytes());
    out.extend(b"IM");
    for (name, a) in arrays {
        match a {
            Array::F64 { shape, data } => {
                // MATLAB is column-major: dims reversed would transpose; instead write the data in
                // column-major order of the same dims.
                let dims: Vec<usize> = if shape.len() == 1 {
                    vec![shape[0], 1]
                } else {
                    shape.clone()
                };
                let col = to_column_major(&dims, data);
                let bytes: Vec<u8> = col.iter().flat_map(|v| v.to_le_bytes()).collect();
                out.extend(mat_matrix(name, MX_DOUBLE_CLASS, &dims, MI_DOUBLE, &bytes));
            }
            Array::Str(s) => {
                let width = string_width(s);
                let rows = s.len();
                let padded: Vec<Vec<u16>> = s
                    .iter()
                    .map(|x| {
                        let mut u: Vec<u16> = x.chars().map(|c| c as u32 as u16).collect();
                        u.resize(width, b' ' as u16);
                        u
                    })
                    .collect();
                // Column-major: for each column, every row.
                let mut bytes = Vec::with_capacity(rows * width * 2);
                for c in 0..width {
                    for row in &padded {
                        bytes.extend(row[c].to_le_bytes());
                    }
                }
                out.extend(mat_matrix(
                    name,
                    MX_CHAR_CLASS,
                    &[rows, width],
                    MI_UINT16,
                    &bytes,
                ));
            }
        }
    }
    out
}

/// Row-major data of shape `dims` in column-major (Fortran) order.
fn to_column_major(dims: &[usize], data: &[f64]) -> Vec<f64> {
    let n: usize = dims.iter().product();
    let mut out = vec![0.0; n];
    let mut index = vec![0usize; dims.len()];
    for value in data.iter().take(n) {
        // Column-major offset of the current (row-major-advancing) index.
        let mut off = 0;
        let mut stride = 1;
        for (d, &i) in dims.iter().zip(&index) {
            off += i * stride;
            stride *= d;
        }
        out[off] = *value;
        for k in (0..dims.len()).rev() {
            index[k] += 1;
            if index[k] < dims[k] {
                break;
            }
            index[k] = 0;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_aligned_and_says_the_shape() {
        let a = Array::F64 {
            shape: vec![2, 3],
            data: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        };
        let b = npy(&a);
        let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        let header = std::str::from_utf8(&b[10..10 + hlen]).unwrap();
        assert!(header.contains("'shape': (2, 3)") && header.ends_with('\n'));
        assert_eq!(b.len(), 10 + hlen + 48);
    }

    #[test]
    fn column_major_of_a_matrix_is_its_transpose_read_row_wise() {
        // [[1, 2, 3], [4, 5, 6]] column-major: 1 4 2 5 3 6.
        let c = to_column_major(&[2, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(
            c.iter().map(|v| *v as i32).collect::<Vec<_>>(),
            vec![1, 4, 2, 5, 3, 6]
        );
    }
}
