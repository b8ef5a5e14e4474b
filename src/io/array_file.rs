//! Reading named arrays from NumPy `.npz` archives and MATLAB level-5 `.mat` files, as
//! `numpy.savez` / `numpy.savez_compressed` and `scipy.io.savemat` (or MATLAB's `save -v7`)
//! write them. The inverse of [`crate::io::export`]'s writers, into the same [`Array`]s.
//!
//! What is read, and what is refused (a [`Refusal`] naming the array, what it is and what was
//! expected):
//!
//! | | `.npz` | `.mat` |
//! |---|---|---|
//! | container | zip, members stored or deflated, zip64 (`numpy.savez` forces it) | level 5, either byte order, `miCOMPRESSED` elements (zlib) |
//! | numbers | `.npy` 1.0/2.0/3.0, dtype `<f8`, `>f8`, `<f4`, `>f4`, C or Fortran order | class `double` or `single`, data in any numeric storage type (MATLAB stores integer-valued doubles as small integers) |
//! | strings | dtype `<U`, `>U` (UTF-32) or `\|S` (bytes), 0-d or 1-d | `char` matrices (one name a row, padding trimmed) and cell arrays of `char` rows |
//! | refused | other dtypes (integers, booleans, complex, structured, pickled objects) | complex, integer and logical classes, sparse, struct, object and MATLAB `string` arrays; v7.3 (HDF5) and level-4 files |
//!
//! Numbers come back row-major with their shape (a `.mat` matrix is always 2-D or more).
//!
//! `matfile` (the crate) is not used: it skips `char` and cell arrays, which hold the names.
//!
//! ## References
//! - NumPy Enhancement Proposal 1, *A simple file format for NumPy arrays* (versions 1.0–3.0).
//! - MathWorks, *MAT-File Format*, version 7 (level 5), 2019: data types (Table 1-1), array
//!   classes (Table 1-3), the small data element format and `miCOMPRESSED`.

use std::io::Read;

use crate::io::export::Array;

/// Why a file or one of its arrays cannot be read: `array` names the array (none for the
/// container itself), `found` what it is, `expected` what would be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    pub array: Option<String>,
    pub found: String,
    pub expected: String,
}

impl Refusal {
    fn file(found: impl Into<String>, expected: impl Into<String>) -> Self {
        Self {
            array: None,
            found: found.into(),
            expected: expected.into(),
        }
    }

    fn array(name: &str, found: impl Into<String>, expected: impl Into<String>) -> Self {
        Self {
            array: Some(name.into()),
            found: found.into(),
            expected: expected.into(),
        }
    }
}

/// The largest member or decompressed element read (bytes): a controller is a few kilobytes, and
/// a corrupt size field must not make the reader allocate gigabytes.
pub const MAX_ELEMENT_BYTES: u64 = 1 << 28;

/// What the numeric arrays may be.
const FLOAT_EXPECTED: &str =
    "real floating-point numbers (float64 or float32) or strings (write `x.astype(float)`)";

// ---- .npz ---------------------------------------------------------------------------------------

/// The arrays of an `.npz` archive, in the archive's order (`NAME.npy` → `NAME`).
pub fn read_npz(bytes: &[u8]) -> Result<Vec<(String, Array)>, Refusal> {
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes)).map_err(|e| {
        Refusal::file(
            format!("not a zip archive ({e})"),
            "a NumPy .npz archive (numpy.savez or numpy.savez_compressed)",
        )
    })?;
    let mut out = Vec::with_capacity(zip.len());
    for i in 0..zip.len() {
        let mut member = zip.by_index(i).map_err(|e| {
            Refusal::file(
                format!("member {i} cannot be read ({e})"),
                "stored or deflated members (numpy.savez or numpy.savez_compressed)",
            )
        })?;
        let member_name = member.name().to_string();
        let Some(name) = member_name.strip_suffix(".npy") else {
            return Err(Refusal::file(
                format!("a member {member_name:?}"),
                "only NAME.npy members, as numpy.savez writes",
            ));
        };
        if member.size() > MAX_ELEMENT_BYTES {
            return Err(Refusal::array(
                name,
                format!("{} bytes", member.size()),
                format!("at most {MAX_ELEMENT_BYTES} bytes"),
            ));
        }
        let mut data = Vec::new();
        (&mut member)
            .take(MAX_ELEMENT_BYTES)
            .read_to_end(&mut data)
            .map_err(|e| {
                Refusal::array(
                    name,
                    format!("unreadable ({e})"),
                    "a stored or deflated member",
                )
            })?;
        out.push((name.to_string(), read_npy(name, &data)?));
    }
    Ok(out)
}

/// One `.npy` file.
pub fn read_npy(name: &str, bytes: &[u8]) -> Result<Array, Refusal> {
    let bad = |found: String| Refusal::array(name, found, "a .npy file (NEP 1)");
    let npy = NpyHeader::read(name, bytes)?;
    let data = npy.data;
    let (descr, shape) = (npy.descr.as_str(), npy.shape);
    let count = shape
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .ok_or_else(|| bad(format!("a shape {shape:?} too large")))?;
    let element = |size: usize| {
        let need = count.checked_mul(size).filter(|&n| n <= data.len());
        need.map(|n| data[..n].chunks_exact(size)).ok_or_else(|| {
            bad(format!(
                "{} data bytes for shape {shape:?} of {descr}",
                data.len()
            ))
        })
    };
    let mut chars = descr.chars();
    let (order, kind) = (chars.next(), chars.next());
    let width: usize = chars.as_str().parse().unwrap_or(0);
    let big = order == Some('>');
    match (order, kind, width) {
        (Some('<' | '>'), Some('f'), 8 | 4) => {
            let values: Vec<f64> = element(width)?.map(|c| npy_float(c, width, big)).collect();
            let data = if npy.fortran {
                column_major_to_row_major(&shape, &values)
            } else {
                values
            };
            Ok(Array::F64 { shape, data })
        }
        (Some('<' | '>' | '|' | '='), Some(kind @ ('U' | 'S')), _) => {
            if shape.len() > 1 {
                return Err(Refusal::array(
                    name,
                    format!("strings of shape {shape:?}"),
                    "a 0-d or 1-d array of strings",
                ));
            }
            let unicode = kind == 'U';
            let item = width
                .max(1)
                .checked_mul(if unicode { 4 } else { 1 })
                .ok_or_else(|| bad(format!("a string width {width} too large")))?;
            let strings = element(item)?
                .map(|c| npy_string(c, unicode, big))
                .collect();
            Ok(Array::Str(strings))
        }
        (_, Some('O'), _) => Err(Refusal::array(
            name,
            "an array of Python objects (pickled)".to_string(),
            "strings as a NumPy string array (dtype <U, e.g. numpy.array(['theta', 'h_dot']))",
        )),
        (_, Some('c'), _) => Err(Refusal::array(
            name,
            format!("complex (dtype {descr})"),
            FLOAT_EXPECTED,
        )),
        _ => Err(Refusal::array(
            name,
            format!("of dtype {descr}"),
            FLOAT_EXPECTED,
        )),
    }
}

/// What a `.npy` header says: the dtype (`<f8`, `<U5`, ...), the memory order and the shape,
/// and the data bytes after it.
struct NpyHeader<'a> {
    descr: String,
    fortran: bool,
    shape: Vec<usize>,
    data: &'a [u8],
}

impl<'a> NpyHeader<'a> {
    fn read(name: &str, bytes: &'a [u8]) -> Result<Self, Refusal> {
        let bad = |found: String| Refusal::array(name, found, "a .npy file (NEP 1)");
        if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
            return Err(bad("no .npy magic string".into()));
        }
        let (header_len, start): (usize, usize) = match bytes[6] {
            1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
            2 | 3 if bytes.len() >= 12 => (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            ),
            v => return Err(bad(format!("format version {v}.{}", bytes[7]))),
        };
        let header = bytes
            .get(start..start.saturating_add(header_len))
            .ok_or_else(|| bad("a truncated header".into()))?;
        let header = String::from_utf8_lossy(header);
        let data = &bytes[start + header_len..];
        let descr =
            dict_value(&header, "descr").ok_or_else(|| bad("no 'descr' in the header".into()))?;
        let Some(descr) = descr.strip_prefix('\'').and_then(|d| d.split('\'').next()) else {
            return Err(Refusal::array(
                name,
                format!("a structured dtype {descr}"),
                FLOAT_EXPECTED,
            ));
        };
        let fortran = match dict_value(&header, "fortran_order") {
            Some(v) if v.starts_with("True") => true,
            Some(v) if v.starts_with("False") => false,
            _ => return Err(bad("no 'fortran_order' in the header".into())),
        };
        let shape = dict_value(&header, "shape")
            .and_then(parse_shape)
            .ok_or_else(|| bad("no 'shape' tuple in the header".into()))?;
        Ok(Self {
            descr: descr.to_string(),
            fortran,
            shape,
            data,
        })
    }
}

/// One `f8` or `f4` element (`width` bytes), big-endian when `big`.
fn npy_float(c: &[u8], width: usize, big: bool) -> f64 {
    match (width, big) {
        (8, false) => f64::from_le_bytes(c.try_into().unwrap_or([0; 8])),
        (8, true) => f64::from_be_bytes(c.try_into().unwrap_or([0; 8])),
        (_, false) => f64::from(f32::from_le_bytes(c.try_into().unwrap_or([0; 4]))),
        (_, true) => f64::from(f32::from_be_bytes(c.try_into().unwrap_or([0; 4]))),
    }
}

/// One string element: UTF-32 (`U`, big-endian when `big`) or bytes (`S`), NUL padding
/// trimmed.
fn npy_string(c: &[u8], unicode: bool, big: bool) -> String {
    let s: String = if unicode {
        c.chunks_exact(4)
            .map(|u| {
                let u = u.try_into().unwrap_or([0; 4]);
                let v = if big {
                    u32::from_be_bytes(u)
                } else {
                    u32::from_le_bytes(u)
                };
                char::from_u32(v).unwrap_or(char::REPLACEMENT_CHARACTER)
            })
            .collect()
    } else {
        String::from_utf8_lossy(c).into_owned()
    };
    s.trim_end_matches('\0').to_string()
}

/// The text after `'key':` in a .npy header dict, trimmed at the start.
fn dict_value<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let pat = format!("'{key}':");
    let at = header.find(&pat)? + pat.len();
    Some(header[at..].trim_start())
}

/// `(2, 3)`, `(2,)` or `()` at the start of `text`.
fn parse_shape(text: &str) -> Option<Vec<usize>> {
    let inner = text.strip_prefix('(')?.split(')').next()?;
    inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.trim_end_matches('L').parse().ok())
        .collect()
}

/// Column-major data (the first index fastest) of `shape` in row-major order (the last fastest).
fn column_major_to_row_major(shape: &[usize], data: &[f64]) -> Vec<f64> {
    let n = data.len();
    let mut out = vec![0.0; n];
    let mut index = vec![0usize; shape.len()];
    for value in out.iter_mut() {
        // `index` runs over row-major positions; its column-major offset:
        let mut offset = 0;
        let mut stride = 1;
        for (d, &i) in shape.iter().zip(&index) {
            offset += i * stride;
            stride *= d;
        }
        *value = data[offset];
        for (d, i) in shape.iter().zip(index.iter_mut()).rev() {
            *i += 1;
            if *i < *d {
                break;
            }
            *i = 0;
        }
    }
    out
}

// ---- .mat (level 5) -----------------------------------------------------------------------------

/// The MAT-file (level 5) data types (`MI_*`, Table 1-1) and array classes (`MX_*`, Table 1-3),
/// which the writer in [`crate::io::export`] uses too.
pub(crate) const MI_INT8: u32 = 1;
pub(crate) const MI_UINT8: u32 = 2;
pub(crate) const MI_INT16: u32 = 3;
pub(crate) const MI_UINT16: u32 = 4;
pub(crate) const MI_INT32: u32 = 5;
pub(crate) const MI_UINT32: u32 = 6;
pub(crate) const MI_SINGLE: u32 = 7;
pub(crate) const MI_DOUBLE: u32 = 9;
pub(crate) const MI_INT64: u32 = 12;
pub(crate) const MI_UINT64: u32 = 13;
pub(crate) const MI_MATRIX: u32 = 14;
pub(crate) const MI_COMPRESSED: u32 = 15;
pub(crate) const MI_UTF8: u32 = 16;
pub(crate) const MI_UTF16: u32 = 17;
pub(crate) const MI_UTF32: u32 = 18;

pub(crate) const MX_CELL: u8 = 1;
pub(crate) const MX_CHAR: u8 = 4;
pub(crate) const MX_DOUBLE: u8 = 6;
pub(crate) const MX_SINGLE: u8 = 7;

/// The MATLAB class names (Table 1-3).
fn class_name(class: u8) -> &'static str {
    match class {
        1 => "a cell array",
        2 => "a struct",
        3 => "an object",
        4 => "char",
        5 => "a sparse matrix",
        6 => "double",
        7 => "single",
        8 => "int8",
        9 => "uint8",
        10 => "int16",
        11 => "uint16",
        12 => "int32",
        13 => "uint32",
        14 => "int64",
        15 => "uint64",
        16 => "a function handle",
        17 => "an opaque object (a MATLAB string array or a class instance)",
        _ => "an unknown class",
    }
}

/// A byte reader of one endianness.
#[derive(Clone, Copy)]
struct Order {
    big: bool,
}

impl Order {
    fn u32(self, b: &[u8]) -> u32 {
        let a = [b[0], b[1], b[2], b[3]];
        if self.big {
            u32::from_be_bytes(a)
        } else {
            u32::from_le_bytes(a)
        }
    }

    fn u16(self, b: &[u8]) -> u16 {
        if self.big {
            u16::from_be_bytes([b[0], b[1]])
        } else {
            u16::from_le_bytes([b[0], b[1]])
        }
    }

    /// The numbers of a numeric data element of type `kind`, or `None` for a non-numeric type.
    fn numbers(self, kind: u32, data: &[u8]) -> Option<Vec<f64>> {
        fn chunks<const N: usize>(data: &[u8], f: impl Fn([u8; N]) -> f64) -> Vec<f64> {
            data.chunks_exact(N)
                .map(|c| f(c.try_into().unwrap_or([0; N])))
                .collect()
        }
        let big = self.big;
        Some(match kind {
            MI_INT8 => data.iter().map(|&v| f64::from(v as i8)).collect(),
            MI_UINT8 => data.iter().map(|&v| f64::from(v)).collect(),
            MI_INT16 => chunks::<2>(data, |c| {
                f64::from(if big {
                    i16::from_be_bytes(c)
                } else {
                    i16::from_le_bytes(c)
                })
            }),
            MI_UINT16 => chunks::<2>(data, |c| {
                f64::from(if big {
                    u16::from_be_bytes(c)
                } else {
                    u16::from_le_bytes(c)
                })
            }),
            MI_INT32 => chunks::<4>(data, |c| {
                f64::from(if big {
                    i32::from_be_bytes(c)
                } else {
                    i32::from_le_bytes(c)
                })
            }),
            MI_UINT32 => chunks::<4>(data, |c| {
                f64::from(if big {
                    u32::from_be_bytes(c)
                } else {
                    u32::from_le_bytes(c)
                })
            }),
            MI_SINGLE => chunks::<4>(data, |c| {
                f64::from(if big {
                    f32::from_be_bytes(c)
                } else {
                    f32::from_le_bytes(c)
                })
            }),
            MI_DOUBLE => chunks::<8>(data, |c| {
                if big {
                    f64::from_be_bytes(c)
                } else {
                    f64::from_le_bytes(c)
                }
            }),
            // MATLAB writes only exactly representable values in a 64-bit integer type.
            MI_INT64 => chunks::<8>(data, |c| {
                (if big {
                    i64::from_be_bytes(c)
                } else {
                    i64::from_le_bytes(c)
                }) as f64
            }),
            MI_UINT64 => chunks::<8>(data, |c| {
                (if big {
                    u64::from_be_bytes(c)
                } else {
                    u64::from_le_bytes(c)
                }) as f64
            }),
            _ => return None,
        })
    }
}

/// One data element: its type and its data.
struct Element<'a> {
    kind: u32,
    data: &'a [u8],
}

/// The data elements of `bytes` (after the header, or inside a matrix), in order.
fn elements<'a>(
    order: Order,
    mut bytes: &'a [u8],
    context: &str,
) -> Result<Vec<Element<'a>>, Refusal> {
    let mut out = Vec::new();
    while bytes.len() >= 8 {
        let tag = order.u32(&bytes[..4]);
        let (kind, size, data_start, padded) = if tag >> 16 != 0 {
            // Small data element: size in the upper 16 bits, data in the tag's last 4 bytes.
            (tag & 0xffff, (tag >> 16) as usize, 4, 8)
        } else {
            let size = order.u32(&bytes[4..8]) as usize;
            let padded = if tag == MI_COMPRESSED {
                8 + size
            } else {
                8 + size.div_ceil(8) * 8
            };
            (tag, size, 8, padded)
        };
        let data = bytes.get(data_start..data_start + size).ok_or_else(|| {
            Refusal::file(
                format!("{context}: an element of {size} bytes past the end of the file"),
                "a complete MATLAB level-5 MAT-file",
            )
        })?;
        out.push(Element { kind, data });
        bytes = bytes.get(padded.min(bytes.len())..).unwrap_or(&[]);
    }
    Ok(out)
}

/// The variables of a level-5 MAT-file, in the file's order.
pub fn read_mat(bytes: &[u8]) -> Result<Vec<(String, Array)>, Refusal> {
    const EXPECTED: &str = "a MATLAB level-5 MAT-file (scipy.io.savemat, or MATLAB's save -v7)";
    if bytes.starts_with(b"MATLAB 7.3") || bytes.get(512..520) == Some(b"\x89HDF\r\n\x1a\n") {
        return Err(Refusal::file(
            "a MATLAB v7.3 MAT-file (HDF5)",
            "a level-5 MAT-file: save it with save(FILE, ..., '-v7') in MATLAB, or with \
             scipy.io.savemat",
        ));
    }
    if bytes.len() < 128 {
        return Err(Refusal::file(
            format!("{} bytes, shorter than the 128-byte header", bytes.len()),
            EXPECTED,
        ));
    }
    let order = match &bytes[126..128] {
        b"IM" => Order { big: false },
        b"MI" => Order { big: true },
        _ => {
            return Err(Refusal::file(
                "no level-5 header (a level-4 MAT-file, or not a MAT-file)",
                EXPECTED,
            ))
        }
    };
    let mut out = Vec::new();
    for element in elements(order, &bytes[128..], "the file")? {
        let decompressed;
        let (kind, data) = if element.kind == MI_COMPRESSED {
            let mut inflated = Vec::new();
            flate2::read::ZlibDecoder::new(element.data)
                .take(MAX_ELEMENT_BYTES)
                .read_to_end(&mut inflated)
                .map_err(|e| {
                    Refusal::file(
                        format!("a compressed element that does not inflate ({e})"),
                        EXPECTED,
                    )
                })?;
            decompressed = inflated;
            let inner = elements(order, &decompressed, "a compressed element")?;
            match inner.into_iter().next() {
                Some(e) => (e.kind, e.data),
                None => continue,
            }
        } else {
            (element.kind, element.data)
        };
        if kind != MI_MATRIX {
            return Err(Refusal::file(
                format!("a top-level element of type {kind}"),
                EXPECTED,
            ));
        }
        let (name, array) = matrix(order, data, None)?;
        out.push((name, array?));
    }
    Ok(out)
}

/// One `miMATRIX`: its name and its array (or why it cannot be read). `outer` is the name of
/// the cell array it is an element of.
#[allow(clippy::type_complexity)]
fn matrix(
    order: Order,
    data: &[u8],
    outer: Option<&str>,
) -> Result<(String, Result<Array, Refusal>), Refusal> {
    let parts = elements(order, data, "a matrix")?;
    if parts.is_empty() {
        // An empty matrix (MATLAB writes a cell's [] this way).
        return Ok((
            String::new(),
            Ok(Array::F64 {
                shape: vec![0, 0],
                data: vec![],
            }),
        ));
    }
    if parts.len() < 3 || parts[0].data.len() < 8 {
        return Err(bad_matrix());
    }
    let flags = order.u32(&parts[0].data[..4]);
    let class = (flags & 0xff) as u8;
    let complex = flags & 0x800 != 0;
    let logical = flags & 0x200 != 0;
    let dims: Vec<usize> = match parts[1].kind {
        MI_INT32 => parts[1]
            .data
            .chunks_exact(4)
            .map(|c| order.u32(c) as usize)
            .collect(),
        _ => return Err(bad_matrix()),
    };
    let own = String::from_utf8_lossy(parts[2].data).into_owned();
    let name = outer.map_or_else(|| own.clone(), str::to_string);
    let Some(count) = dims.iter().try_fold(1usize, |n, &d| n.checked_mul(d)) else {
        return Err(bad_matrix());
    };
    let m = MatMatrix {
        order,
        parts: &parts,
        dims,
        count,
        name: &name,
    };
    let array = match class {
        MX_DOUBLE | MX_SINGLE if complex => {
            Err(m.refuse(format!("complex {}", class_name(class)), FLOAT_EXPECTED))
        }
        MX_DOUBLE | MX_SINGLE if logical => Err(m.refuse("logical".into(), FLOAT_EXPECTED)),
        MX_DOUBLE | MX_SINGLE => Ok(m.numbers()?),
        MX_CHAR => m.chars()?,
        MX_CELL if outer.is_none() => m.cells()?,
        _ => Err(m.refuse(
            class_name(class).to_string(),
            "a double matrix, or names as a char matrix or a cell array of char rows \
             (a MATLAB string array: cellstr(x))",
        )),
    };
    Ok((own, array))
}

/// A matrix whose flags, dimensions or name cannot be read: the file is not one.
fn bad_matrix() -> Refusal {
    Refusal::file(
        "a matrix without its flags, dimensions and name",
        "a MATLAB level-5 MAT-file",
    )
}

/// The parts of one `miMATRIX` after its flags: its dimensions (`count` elements), its name
/// (the cell array's for a cell), and its data elements from `parts[3]` on.
struct MatMatrix<'p, 'a> {
    order: Order,
    parts: &'p [Element<'a>],
    dims: Vec<usize>,
    count: usize,
    name: &'p str,
}

impl MatMatrix<'_, '_> {
    fn refuse(&self, found: String, expected: &str) -> Refusal {
        Refusal::array(self.name, found, expected)
    }

    /// A `double` or `single` matrix, its data in any numeric storage type.
    fn numbers(self) -> Result<Array, Refusal> {
        let Some(real) = self.parts.get(3) else {
            return Err(bad_matrix());
        };
        let values = self
            .order
            .numbers(real.kind, real.data)
            .filter(|v| v.len() == self.count)
            .ok_or_else(|| {
                Refusal::array(
                    self.name,
                    format!(
                        "data of type {} and {} bytes for dimensions {:?}",
                        real.kind,
                        real.data.len(),
                        self.dims
                    ),
                    "numbers matching the dimensions",
                )
            })?;
        Ok(Array::F64 {
            data: column_major_to_row_major(&self.dims, &values),
            shape: self.dims,
        })
    }

    /// A `char` matrix, one name a row (padding trimmed).
    fn chars(self) -> Result<Result<Array, Refusal>, Refusal> {
        let Some(chars) = self.parts.get(3) else {
            return Err(bad_matrix());
        };
        let order = self.order;
        let units: Vec<char> = match chars.kind {
            MI_UTF8 | MI_UINT8 | MI_INT8 => String::from_utf8_lossy(chars.data).chars().collect(),
            MI_UINT16 | MI_UTF16 => {
                char::decode_utf16(chars.data.chunks_exact(2).map(|c| order.u16(c)))
                    .map(|c| c.unwrap_or(char::REPLACEMENT_CHARACTER))
                    .collect()
            }
            MI_UTF32 => chars
                .data
                .chunks_exact(4)
                .map(|c| char::from_u32(order.u32(c)).unwrap_or(char::REPLACEMENT_CHARACTER))
                .collect(),
            k => {
                return Ok(Err(self.refuse(
                    format!("characters of data type {k}"),
                    "UTF-8 or UTF-16 characters",
                )))
            }
        };
        let dims = &self.dims;
        if dims.len() != 2 || units.len() != self.count {
            return Ok(Err(self.refuse(
                format!("a char array of dimensions {dims:?}"),
                "a char matrix, one name a row",
            )));
        }
        let (rows, cols) = (dims[0], dims[1]);
        let strings = (0..rows)
            .map(|i| {
                let s: String = (0..cols).map(|j| units[j * rows + i]).collect();
                s.trim_end_matches([' ', '\0']).to_string()
            })
            .collect();
        Ok(Ok(Array::Str(strings)))
    }

    /// A cell array of `char` rows (an empty cell is an empty name).
    fn cells(self) -> Result<Result<Array, Refusal>, Refusal> {
        // Not `with_capacity(count)`: the dimensions are the file's word, the cells are read.
        let mut strings = Vec::new();
        for cell in &self.parts[3..] {
            if cell.kind != MI_MATRIX {
                return Err(bad_matrix());
            }
            match matrix(self.order, cell.data, Some(self.name))?.1 {
                Ok(Array::Str(s)) if s.len() == 1 => strings.extend(s),
                Ok(Array::Str(s)) if s.is_empty() => strings.push(String::new()),
                Ok(Array::F64 { data, .. }) if data.is_empty() => strings.push(String::new()),
                Ok(_) => {
                    return Ok(Err(self.refuse(
                        "a cell array with an element that is not one char row".into(),
                        "a cell array of char rows, e.g. {'theta', 'h_dot'}",
                    )))
                }
                Err(r) => return Ok(Err(r)),
            }
        }
        if strings.len() != self.count {
            return Err(bad_matrix());
        }
        Ok(Ok(Array::Str(strings)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::export::{to_mat, to_npz};

    fn sample() -> Vec<(String, Array)> {
        vec![
            (
                "A".into(),
                Array::F64 {
                    shape: vec![2, 3],
                    data: vec![1.0, 2.0, 3.0, 4.0, 5.0, -6.5e-300],
                },
            ),
            (
                "inputs".into(),
                Array::Str(vec!["theta".into(), "h_dot".into()]),
            ),
        ]
    }

    #[test]
    fn our_own_npz_and_mat_read_back_bit_for_bit() {
        assert_eq!(read_npz(&to_npz(&sample())), Ok(sample()));
        let mat = read_mat(&to_mat(&sample(), "test")).expect("our .mat");
        assert_eq!(mat, sample());
    }

    #[test]
    fn fortran_order_is_transposed_back() {
        // [[1, 2, 3], [4, 5, 6]] stored column-major: 1 4 2 5 3 6.
        let rows = column_major_to_row_major(&[2, 3], &[1.0, 4.0, 2.0, 5.0, 3.0, 6.0]);
        assert_eq!(rows, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    fn garbage_is_refused_not_a_panic() {
        for bytes in [
            &b""[..],
            b"PK\x03\x04",
            b"\x93NUMPY\x01\x00\xff\xff{",
            &[0u8; 200],
        ] {
            assert!(read_npz(bytes).is_err());
            assert!(read_mat(bytes).is_err());
            assert!(read_npy("x", bytes).is_err());
        }
    }
}
