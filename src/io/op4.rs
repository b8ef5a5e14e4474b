//! Nastran OUTPUT4 (OP4) matrix files: reading and writing.
//!
//! An OP4 file is a sequence of matrices, each a header and its columns:
//!
//! ```text
//! ASCII (formatted):   NCOL NROW FORM TYPE NAME     FORMAT      4I8, A8, then e.g. 1P,3E23.16
//!                      ICOL IROW NW                              per stored column, 3I8
//!                      values, fixed-width fields as FORMAT says (NW numbers; complex: re, im)
//!                      ...
//!                      NCOL+1 1 1 and one number                 the end of the matrix
//! binary (unformatted Fortran records, either byte order):
//!                      [24][NCOL NROW FORM TYPE NAME(8 bytes)][24]
//!                      [len][ICOL IROW NW, NW 4-byte words of values][len]   per column
//! ```
//!
//! TYPE is 1 (real single), 2 (real double), 3 (complex single), 4 (complex double). A column
//! stores the values from row IROW on (leading and trailing zeros trimmed; null columns
//! omitted). IROW = 0 marks the sparse ("string") form: the column holds strings, each a header
//! and consecutive values: `IS = IROW + 65536 (L + 1)` (one integer), or with NROW < 0 (BIGMAT)
//! two integers `L + 1, IROW`, L being the number of words of the string. In ASCII files NW
//! counts the numbers written (a complex value is two); in binary files it counts 4-byte words
//! (a double is two), as MSC and NX Nastran and pyNastran read them. Binary files with 64-bit
//! integers (a 48-byte header) are not read.
//!
//! Every malformed file is an [`Op4Error`] naming the file, the record (1-based, in file
//! order), the matrix and the column.

use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use num_complex::Complex64;
use thiserror::Error;

/// What can go wrong reading or writing an OP4 file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum Op4Error {
    /// The file cannot be read.
    #[error("{file}: cannot read the OP4 file")]
    Read {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The content is not a valid OP4 matrix.
    #[error("{file}: record {record}{matrix}{column}: {problem}")]
    Malformed {
        file: PathBuf,
        /// 1-based matrix record in file order.
        record: usize,
        /// ` (NAME)` when the header was read, else empty.
        matrix: String,
        /// `, column N` when inside a column, else empty.
        column: String,
        problem: String,
    },
    /// The file cannot be written.
    #[error("cannot write the OP4 file {file}")]
    Write {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// The values of a matrix.
#[derive(Debug, Clone, PartialEq)]
pub enum Op4Values {
    Real(DMatrix<f64>),
    Complex(DMatrix<Complex64>),
}

/// Precision of the stored numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Precision {
    Single,
    Double,
}

/// One matrix of an OP4 file.
#[derive(Debug, Clone, PartialEq)]
pub struct Op4Matrix {
    /// The name (up to 8 characters, trailing blanks removed).
    pub name: String,
    /// Nastran's matrix form (1 square, 2 rectangular, 6 symmetric, ...), kept as read.
    pub form: i32,
    pub precision: Precision,
    pub values: Op4Values,
}

impl Op4Matrix {
    /// A real matrix of double precision (form 1 if square, else 2).
    pub fn real(name: &str, m: DMatrix<f64>) -> Self {
        Self {
            name: name.to_string(),
            form: if m.is_square() { 1 } else { 2 },
            precision: Precision::Double,
            values: Op4Values::Real(m),
        }
    }

    /// A complex matrix of double precision.
    pub fn complex(name: &str, m: DMatrix<Complex64>) -> Self {
        Self {
            name: name.to_string(),
            form: if m.is_square() { 1 } else { 2 },
            precision: Precision::Double,
            values: Op4Values::Complex(m),
        }
    }

    pub fn shape(&self) -> (usize, usize) {
        match &self.values {
            Op4Values::Real(m) => m.shape(),
            Op4Values::Complex(m) => m.shape(),
        }
    }

    /// The values as complex numbers.
    pub fn to_complex(&self) -> DMatrix<Complex64> {
        match &self.values {
            Op4Values::Real(m) => m.map(|x| Complex64::new(x, 0.0)),
            Op4Values::Complex(m) => m.clone(),
        }
    }

    /// The values as real numbers: `None` if any imaginary part is non-zero.
    pub fn to_real(&self) -> Option<DMatrix<f64>> {
        match &self.values {
            Op4Values::Real(m) => Some(m.clone()),
            Op4Values::Complex(m) => m.iter().all(|z| z.im == 0.0).then(|| m.map(|z| z.re)),
        }
    }

    fn is_complex(&self) -> bool {
        matches!(self.values, Op4Values::Complex(_))
    }

    /// Nastran's TYPE code.
    fn type_code(&self) -> i32 {
        match (self.is_complex(), self.precision) {
            (false, Precision::Single) => 1,
            (false, Precision::Double) => 2,
            (true, Precision::Single) => 3,
            (true, Precision::Double) => 4,
        }
    }

    /// Column `j` as (re, im) pairs.
    fn column(&self, j: usize) -> Vec<(f64, f64)> {
        match &self.values {
            Op4Values::Real(m) => m.column(j).iter().map(|&x| (x, 0.0)).collect(),
            Op4Values::Complex(m) => m.column(j).iter().map(|z| (z.re, z.im)).collect(),
        }
    }
}

/// Reads every matrix of an OP4 file, ASCII or binary (detected from the first bytes).
pub fn read(path: &Path) -> Result<Vec<Op4Matrix>, Op4Error> {
    let bytes = std::fs::read(path).map_err(|source| Op4Error::Read {
        file: path.to_path_buf(),
        source,
    })?;
    parse(&bytes, path)
}

/// Parses the bytes of an OP4 file; `file` names it in errors.
pub fn parse(bytes: &[u8], file: &Path) -> Result<Vec<Op4Matrix>, Op4Error> {
    let first = |le: bool| -> Option<i32> {
        let b: [u8; 4] = bytes.get(..4)?.try_into().ok()?;
        Some(if le {
            i32::from_le_bytes(b)
        } else {
            i32::from_be_bytes(b)
        })
    };
    match (first(true), first(false)) {
        (Some(24), _) => Binary::new(bytes, file, true).matrices(),
        (_, Some(24)) => Binary::new(bytes, file, false).matrices(),
        (Some(48), _) | (_, Some(48)) => Err(Op4Error::Malformed {
            file: file.to_path_buf(),
            record: 1,
            matrix: String::new(),
            column: String::new(),
            problem: "a binary OP4 file with 64-bit integers (48-byte header): not supported; \
                      write it with 32-bit integers or as ASCII (OUTPUT4 with a positive unit)"
                .into(),
        }),
        _ => {
            let text = std::str::from_utf8(bytes).map_err(|e| Op4Error::Malformed {
                file: file.to_path_buf(),
                record: 1,
                matrix: String::new(),
                column: String::new(),
                problem: format!(
                    "neither a binary OP4 file (it does not begin with a 24-byte Fortran \
                     record) nor ASCII text ({e})"
                ),
            })?;
            Ascii::new(text, file).matrices()
        }
    }
}

/// The matrix being read, for error messages.
struct Place<'a> {
    file: &'a Path,
    record: usize,
    name: String,
    column: Option<usize>,
}

impl<'a> Place<'a> {
    /// Record `record` of `file`, before its matrix's name is read.
    fn new(file: &'a Path, record: usize) -> Self {
        Self {
            file,
            record,
            name: String::new(),
            column: None,
        }
    }

    fn err(&self, problem: impl Into<String>) -> Op4Error {
        Op4Error::Malformed {
            file: self.file.to_path_buf(),
            record: self.record,
            matrix: if self.name.is_empty() {
                String::new()
            } else {
                format!(" ({})", self.name)
            },
            column: self
                .column
                .map(|c| format!(", column {c}"))
                .unwrap_or_default(),
            problem: problem.into(),
        }
    }
}

/// A matrix header.
struct Header {
    ncol: usize,
    nrow: usize,
    bigmat: bool,
    form: i32,
    complex: bool,
    precision: Precision,
}

fn header(place: &Place, ncol: i64, nrow: i64, form: i64, kind: i64) -> Result<Header, Op4Error> {
    const LIMIT: i64 = 1 << 24;
    if !(1..=LIMIT).contains(&ncol) {
        return Err(place.err(format!("NCOL = {ncol}: expected 1 to {LIMIT} columns")));
    }
    if nrow == 0 || nrow.abs() > LIMIT {
        return Err(place.err(format!(
            "NROW = {nrow}: expected 1 to {LIMIT} rows (negative for BIGMAT)"
        )));
    }
    if ncol.saturating_mul(nrow.abs()) > 1 << 28 {
        return Err(place.err(format!(
            "{} x {ncol}: larger than the 2^28 entries read densely",
            nrow.abs()
        )));
    }
    let (complex, precision) = match kind {
        1 => (false, Precision::Single),
        2 => (false, Precision::Double),
        3 => (true, Precision::Single),
        4 => (true, Precision::Double),
        other => {
            return Err(place.err(format!(
                "TYPE = {other}: expected 1 (real single), 2 (real double), 3 (complex single) \
                 or 4 (complex double)"
            )))
        }
    };
    Ok(Header {
        ncol: ncol as usize,
        nrow: nrow.unsigned_abs() as usize,
        bigmat: nrow < 0,
        form: i32::try_from(form).map_err(|_| place.err(format!("FORM = {form}")))?,
        complex,
        precision,
    })
}

/// Collects a matrix column by column.
struct Filler {
    re: DMatrix<f64>,
    im: Option<DMatrix<f64>>,
}

impl Filler {
    fn new(h: &Header) -> Self {
        Self {
            re: DMatrix::zeros(h.nrow, h.ncol),
            im: h.complex.then(|| DMatrix::zeros(h.nrow, h.ncol)),
        }
    }

    /// Stores `numbers` (pairs when complex) from 1-based row `irow` of 1-based column `icol`.
    fn put(
        &mut self,
        place: &Place,
        icol: usize,
        irow: usize,
        numbers: &[f64],
    ) -> Result<(), Op4Error> {
        let per = if self.im.is_some() { 2 } else { 1 };
        if !numbers.len().is_multiple_of(per) {
            return Err(place.err(format!(
                "{} numbers: a complex matrix stores pairs (real, imaginary)",
                numbers.len()
            )));
        }
        let count = numbers.len() / per;
        let (nrow, _) = self.re.shape();
        if irow == 0 || irow - 1 + count > nrow {
            return Err(place.err(format!(
                "{count} values from row {irow}: beyond the {nrow} rows of the header"
            )));
        }
        if let Some((i, x)) = numbers.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(place.err(format!(
                "row {}: the value {x} is not a finite number",
                irow + i / per
            )));
        }
        for v in 0..count {
            self.re[(irow - 1 + v, icol - 1)] = numbers[v * per];
            if let Some(im) = &mut self.im {
                im[(irow - 1 + v, icol - 1)] = numbers[v * per + 1];
            }
        }
        Ok(())
    }

    fn finish(self, name: String, h: &Header) -> Op4Matrix {
        let values = match self.im {
            Some(im) => Op4Values::Complex(DMatrix::from_fn(h.nrow, h.ncol, |r, c| {
                Complex64::new(self.re[(r, c)], im[(r, c)])
            })),
            None => Op4Values::Real(self.re),
        };
        Op4Matrix {
            name,
            form: h.form,
            precision: h.precision,
            values,
        }
    }
}

/// Splits a string's header into (row, words of the string).
fn string_header(place: &Place, ints: &[i64], bigmat: bool) -> Result<(usize, usize), Op4Error> {
    match (bigmat, ints) {
        (false, [is]) if *is > 65536 => {
            let l = is / 65536 - 1;
            Ok(((is - 65536 * (l + 1)) as usize, l as usize))
        }
        (true, [l1, irow]) if *l1 >= 1 && *irow >= 1 => Ok((*irow as usize, (*l1 - 1) as usize)),
        _ => Err(place.err(format!(
            "sparse string header {ints:?}: expected {}",
            if bigmat {
                "two integers L+1, IROW (BIGMAT, NROW < 0)"
            } else {
                "one integer IS = IROW + 65536 (L + 1)"
            }
        ))),
    }
}

// ---------------------------------------------------------------------------------------------
// ASCII

struct Ascii<'a> {
    lines: Vec<&'a str>,
    at: usize,
    file: &'a Path,
}

/// A line's integers, if it holds integers only.
fn integers(line: &str) -> Option<Vec<i64>> {
    let v: Option<Vec<i64>> = line.split_whitespace().map(|t| t.parse().ok()).collect();
    v.filter(|v| !v.is_empty())
}

impl<'a> Ascii<'a> {
    fn new(text: &'a str, file: &'a Path) -> Self {
        Self {
            lines: text.lines().collect(),
            at: 0,
            file,
        }
    }

    fn matrices(mut self) -> Result<Vec<Op4Matrix>, Op4Error> {
        let mut out = Vec::new();
        loop {
            while self.at < self.lines.len() && self.lines[self.at].trim().is_empty() {
                self.at += 1;
            }
            if self.at >= self.lines.len() {
                break;
            }
            let record = out.len() + 1;
            out.push(self.matrix(record)?);
        }
        if out.is_empty() {
            return Err(Place::new(self.file, 1).err("no matrix in the file (empty)"));
        }
        Ok(out)
    }

    /// `1P,3E23.16` → (3 per line, width 23).
    fn format(place: &Place, text: &str) -> Result<(usize, usize), Op4Error> {
        let spec = text.rsplit(',').next().unwrap_or("").trim();
        let parsed = spec
            .find(['E', 'D'])
            .and_then(|e| {
                let per: usize = spec[..e].parse().ok()?;
                let width: usize = spec[e + 1..].split('.').next()?.parse().ok()?;
                Some((per, width))
            })
            .filter(|&(p, w)| p > 0 && w > 0);
        parsed.ok_or_else(|| {
            place.err(format!(
                "the header's format {text:?}: expected a Fortran format such as 1P,3E23.16 or \
                 1P,5E16.9"
            ))
        })
    }

    fn matrix(&mut self, record: usize) -> Result<Op4Matrix, Op4Error> {
        let mut place = Place::new(self.file, record);
        let (h, per_line, width) = self.matrix_header(&mut place)?;
        let mut fill = Filler::new(&h);
        while self.column(&mut place, &h, (per_line, width), &mut fill)? {}
        Ok(fill.finish(place.name.clone(), &h))
    }

    /// The header line `NCOL NROW FORM TYPE NAME FORMAT`: the header, the numbers per line and
    /// their width; the matrix's name goes into `place`.
    fn matrix_header(&mut self, place: &mut Place) -> Result<(Header, usize, usize), Op4Error> {
        let line = self.lines[self.at];
        self.at += 1;
        let ints: Vec<i64> = line
            .get(..32.min(line.len()))
            .unwrap_or("")
            .split_whitespace()
            .map(|t| t.parse().ok())
            .collect::<Option<Vec<_>>>()
            .filter(|v| v.len() == 4)
            .ok_or_else(|| {
                place.err(format!(
                    "header {:?}: expected NCOL NROW FORM TYPE (4I8), the name (A8) and a format",
                    line.chars().take(60).collect::<String>()
                ))
            })?;
        place.name = line
            .get(32..40.min(line.len()))
            .unwrap_or("")
            .trim()
            .to_string();
        let h = header(place, ints[0], ints[1], ints[2], ints[3])?;
        let (per_line, width) = Self::format(place, line.get(40..).unwrap_or(""))?;
        Ok((h, per_line, width))
    }

    /// One column (its header `ICOL IROW NW`, then its numbers, dense or as strings) into
    /// `fill`; `false` at the end-of-matrix column, whose dummy numbers are skipped.
    fn column(
        &mut self,
        place: &mut Place,
        h: &Header,
        (per_line, width): (usize, usize),
        fill: &mut Filler,
    ) -> Result<bool, Op4Error> {
        let Some(line) = self.lines.get(self.at).copied() else {
            return Err(place.err(format!(
                "the file ends before the end-of-matrix column {} (truncated?)",
                h.ncol + 1
            )));
        };
        self.at += 1;
        let (icol, irow, nw) = match integers(line).as_deref() {
            Some(&[icol, irow, nw]) => (icol, irow, nw),
            _ => {
                return Err(place.err(format!(
                    "line {}: {:?}: expected a column header ICOL IROW NW",
                    self.at,
                    line.chars().take(60).collect::<String>()
                )))
            }
        };
        if icol == h.ncol as i64 + 1 {
            // The end record's NW dummy numbers (a next header follows directly).
            let lines = (nw.max(0) as usize).div_ceil(per_line);
            self.at = (self.at + lines).min(self.lines.len());
            return Ok(false);
        }
        place.column = Some(icol.max(0) as usize);
        if !(1..=h.ncol as i64).contains(&icol) || irow < 0 || nw < 0 {
            return Err(place.err(format!(
                "column header {icol} {irow} {nw}: expected a column 1 to {} (or {} to end), \
                 a row >= 0 and a word count >= 0",
                h.ncol,
                h.ncol + 1
            )));
        }
        if irow > 0 {
            let numbers = self.numbers(place, width)?;
            if numbers.len() != nw as usize {
                return Err(place.err(format!(
                    "{} numbers where the column header says NW = {nw}",
                    numbers.len()
                )));
            }
            fill.put(place, icol as usize, irow as usize, &numbers)?;
        } else {
            // sparse: strings, each a header line then its numbers, until the next column
            while let Some(ints) = self.lines.get(self.at).and_then(|l| integers(l)) {
                if ints.len() == 3 {
                    break;
                }
                self.at += 1;
                let (row, _) = string_header(place, &ints, h.bigmat)?;
                let numbers = self.numbers(place, width)?;
                fill.put(place, icol as usize, row, &numbers)?;
            }
        }
        place.column = None;
        Ok(true)
    }

    /// The numbers of the value lines that follow (up to the next line of integers).
    fn numbers(&mut self, place: &Place, width: usize) -> Result<Vec<f64>, Op4Error> {
        let mut out = Vec::new();
        while let Some(line) = self.lines.get(self.at) {
            if line.trim().is_empty() || integers(line).is_some() {
                break;
            }
            let numbers = line_numbers(line.trim_end(), width).map_err(|bad| {
                place.err(format!(
                    "line {}: {bad:?} is not a number (fields of width {width})",
                    self.at + 1
                ))
            })?;
            out.extend(numbers);
            self.at += 1;
        }
        Ok(out)
    }
}

/// The numbers of a value line, read as Fortran E-format tokens one after the other (a field
/// may touch the next, or overflow its width: pyNastran writes `-2.5000000000000001E+300`, 24
/// characters, into E23.16); failing that, as fixed-width fields of `width` (the header's
/// format).
fn line_numbers(line: &str, width: usize) -> Result<Vec<f64>, String> {
    tokens(line).or_else(|bad| {
        line.as_bytes()
            .chunks(width)
            .map(|c| String::from_utf8_lossy(c).trim().replace(['D', 'd'], "E"))
            .filter(|s| !s.is_empty())
            .map(|s| s.parse().ok())
            .collect::<Option<Vec<f64>>>()
            .ok_or(bad)
    })
}

/// Fortran E-format numbers written one after the other: `[sign] digits . digits [E|D] sign
/// exponent`, the exponent's digits ending before a digit followed by `.` (the next mantissa).
fn tokens(line: &str) -> Result<Vec<f64>, String> {
    let b = line.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b' ' {
            i += 1;
            continue;
        }
        let start = i;
        if b[i] == b'+' || b[i] == b'-' {
            i += 1;
        }
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        if i < b.len() && b[i] == b'.' {
            i += 1;
        }
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        let mantissa_end = i;
        let had_e = i < b.len() && matches!(b[i], b'E' | b'e' | b'D' | b'd');
        if had_e {
            i += 1;
        }
        // Fortran drops the E of a three-digit exponent (`1.0-300`): a sign right after the
        // mantissa is an exponent when digits follow that do not begin a mantissa.
        let sign = i < b.len() && (b[i] == b'+' || b[i] == b'-');
        let exponent_follows = {
            let mut j = i + 1;
            while j < b.len() && b[j].is_ascii_digit() {
                j += 1;
            }
            j > i + 1 && b.get(j) != Some(&b'.')
        };
        if sign && (had_e || exponent_follows) {
            i += 1;
        }
        // The exponent's digits, leaving the first digit of a following mantissa (`d.`).
        while i < b.len() && b[i].is_ascii_digit() && b.get(i + 1) != Some(&b'.') {
            i += 1;
        }
        let token = String::from_utf8_lossy(&b[start..i]).replace(['D', 'd'], "E");
        let with_e = if token[mantissa_end - start..].starts_with(['+', '-']) {
            format!(
                "{}E{}",
                &token[..mantissa_end - start],
                &token[mantissa_end - start..]
            )
        } else {
            token.clone()
        };
        match with_e.parse::<f64>() {
            Ok(x) if i > start => out.push(x),
            _ => {
                return Err(
                    String::from_utf8_lossy(&b[start..(i.max(start + 1)).min(b.len())])
                        .into_owned(),
                )
            }
        }
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// binary

struct Binary<'a> {
    bytes: &'a [u8],
    at: usize,
    file: &'a Path,
    le: bool,
}

impl<'a> Binary<'a> {
    fn new(bytes: &'a [u8], file: &'a Path, le: bool) -> Self {
        Self {
            bytes,
            at: 0,
            file,
            le,
        }
    }

    fn i32_at(&self, b: &[u8], i: usize) -> i32 {
        let w: [u8; 4] = b[4 * i..4 * i + 4].try_into().unwrap_or([0; 4]);
        if self.le {
            i32::from_le_bytes(w)
        } else {
            i32::from_be_bytes(w)
        }
    }

    /// The next Fortran record's payload.
    fn record(&mut self, place: &Place) -> Result<&'a [u8], Op4Error> {
        let b = self.bytes;
        let marker = |at: usize| -> Option<i32> {
            let w: [u8; 4] = b.get(at..at + 4)?.try_into().ok()?;
            Some(if self.le {
                i32::from_le_bytes(w)
            } else {
                i32::from_be_bytes(w)
            })
        };
        let len = marker(self.at)
            .ok_or_else(|| place.err("the file ends inside a record marker (truncated?)"))?;
        let len = usize::try_from(len)
            .map_err(|_| place.err(format!("record length {len}: expected >= 0")))?;
        let start = self.at + 4;
        let end = start
            .checked_add(len)
            .filter(|&e| e + 4 <= b.len())
            .ok_or_else(|| {
                place.err(format!(
                    "a record of {len} bytes at byte {} runs past the end of the file \
                     (truncated?)",
                    self.at
                ))
            })?;
        if marker(end) != Some(len as i32) {
            return Err(place.err(format!(
                "the record of {len} bytes at byte {} does not end with its length marker \
                 (not a Fortran unformatted file, or the wrong byte order)",
                self.at
            )));
        }
        self.at = end + 4;
        Ok(&b[start..end])
    }

    fn matrices(mut self) -> Result<Vec<Op4Matrix>, Op4Error> {
        let mut out = Vec::new();
        while self.at < self.bytes.len() {
            let record = out.len() + 1;
            out.push(self.matrix(record)?);
        }
        Ok(out)
    }

    fn value(&self, b: &[u8], word: usize, precision: Precision) -> f64 {
        match precision {
            Precision::Single => f32::from_bits(self.i32_at(b, word) as u32) as f64,
            Precision::Double => {
                let w: [u8; 8] = b[4 * word..4 * word + 8].try_into().unwrap_or([0; 8]);
                if self.le {
                    f64::from_le_bytes(w)
                } else {
                    f64::from_be_bytes(w)
                }
            }
        }
    }

    fn matrix(&mut self, record: usize) -> Result<Op4Matrix, Op4Error> {
        let mut place = Place::new(self.file, record);
        let h = self.matrix_header(&mut place)?;
        let mut fill = Filler::new(&h);
        while self.column(&mut place, &h, &mut fill)? {}
        Ok(fill.finish(place.name.clone(), &h))
    }

    /// The header record `NCOL NROW FORM TYPE NAME`; the matrix's name goes into `place`.
    fn matrix_header(&mut self, place: &mut Place) -> Result<Header, Op4Error> {
        let head = self.record(place)?;
        if head.len() != 24 {
            return Err(place.err(format!(
                "a header record of {} bytes: expected 24 (NCOL NROW FORM TYPE, NAME as 8 \
                 characters)",
                head.len()
            )));
        }
        place.name = String::from_utf8_lossy(&head[16..24]).trim().to_string();
        header(
            place,
            self.i32_at(head, 0) as i64,
            self.i32_at(head, 1) as i64,
            self.i32_at(head, 2) as i64,
            self.i32_at(head, 3) as i64,
        )
    }

    /// One column record (`ICOL IROW NW`, then its words, dense or as strings) into `fill`;
    /// `false` at the end-of-matrix record.
    fn column(
        &mut self,
        place: &mut Place,
        h: &Header,
        fill: &mut Filler,
    ) -> Result<bool, Op4Error> {
        let rec = self.record(place)?;
        if rec.len() < 12 || rec.len() % 4 != 0 {
            return Err(place.err(format!(
                "a column record of {} bytes: expected ICOL IROW NW and whole words",
                rec.len()
            )));
        }
        let (icol, irow, nw) = (
            self.i32_at(rec, 0) as i64,
            self.i32_at(rec, 1) as i64,
            self.i32_at(rec, 2) as i64,
        );
        let words = rec.len() / 4 - 3;
        if icol == h.ncol as i64 + 1 {
            return Ok(false);
        }
        place.column = Some(icol.max(0) as usize);
        if !(1..=h.ncol as i64).contains(&icol) || irow < 0 || nw != words as i64 {
            return Err(place.err(format!(
                "column header {icol} {irow} {nw} in a record of {words} value words: \
                 expected a column 1 to {} (or {} to end), a row >= 0 and NW = {words}",
                h.ncol,
                h.ncol + 1
            )));
        }
        let data = &rec[12..];
        if irow > 0 {
            let numbers = self.words(place, h, data, 0, words)?;
            fill.put(place, icol as usize, irow as usize, &numbers)?;
        } else {
            let mut w = 0;
            while w < words {
                let ints: Vec<i64> = if h.bigmat {
                    if w + 2 > words {
                        return Err(place.err("a string header runs past the record"));
                    }
                    vec![self.i32_at(data, w) as i64, self.i32_at(data, w + 1) as i64]
                } else {
                    vec![self.i32_at(data, w) as i64]
                };
                w += ints.len();
                let (row, len) = string_header(place, &ints, h.bigmat)?;
                fill.put(
                    place,
                    icol as usize,
                    row,
                    &self.words(place, h, data, w, len)?,
                )?;
                w += len;
            }
        }
        place.column = None;
        Ok(true)
    }

    /// The numbers of `count` words of a column record's `data` from word `from`: whole
    /// numbers (one word single, two double precision) within the record.
    fn words(
        &self,
        place: &Place,
        h: &Header,
        data: &[u8],
        from: usize,
        count: usize,
    ) -> Result<Vec<f64>, Op4Error> {
        let words = data.len() / 4;
        let words_per_number = match h.precision {
            Precision::Single => 1,
            Precision::Double => 2,
        };
        if !count.is_multiple_of(words_per_number) || from + count > words {
            return Err(place.err(format!(
                "{count} words from word {from}: not whole numbers of {} words \
                 within the {words} of the record",
                words_per_number
            )));
        }
        Ok((0..count / words_per_number)
            .map(|i| self.value(data, from + i * words_per_number, h.precision))
            .collect())
    }
}

// ---------------------------------------------------------------------------------------------
// writing

/// `x` as Fortran's 1PE23.16: `-1.2345678901234567E+00`, 17 significant digits (an f64
/// round-trips), right-aligned in 23 characters.
fn fortran_e(x: f64) -> String {
    let digits = |d: usize| super::fortran::e_format(x, d);
    // A three-digit exponent of a negative number would need 24 characters: one digit less.
    let mut s = digits(16);
    if s.len() > 23 {
        s = digits(15);
    }
    format!("{s:>23}")
}

/// Rows `first..=last` (0-based) holding the non-zero values of a column, if any.
fn stored_rows(col: &[(f64, f64)]) -> Option<(usize, usize)> {
    let nz = |v: &(f64, f64)| v.0 != 0.0 || v.1 != 0.0;
    let first = col.iter().position(nz)?;
    let last = col.iter().rposition(nz)?;
    Some((first, last))
}

/// Column `j`'s stored part, as both writers store it: its first stored row and its numbers
/// from there to the last nonzero row (real and imaginary parts interleaved for a complex
/// matrix); `None` for a column of zeros, which is not written.
fn stored_column(m: &Op4Matrix, j: usize) -> Option<(usize, Vec<f64>)> {
    let col = m.column(j);
    let (first, last) = stored_rows(&col)?;
    let mut numbers = Vec::with_capacity(2 * (last + 1 - first));
    for v in &col[first..=last] {
        numbers.push(v.0);
        if m.is_complex() {
            numbers.push(v.1);
        }
    }
    Some((first, numbers))
}

/// The matrices as an ASCII OP4 file (double precision, 1P,3E23.16, dense columns with leading
/// and trailing zeros trimmed), as Nastran's OUTPUT4 with a positive unit writes them.
pub fn to_ascii(matrices: &[Op4Matrix]) -> String {
    let mut s = String::new();
    for m in matrices {
        let (nrow, ncol) = m.shape();
        let type_code = if m.is_complex() { 4 } else { 2 };
        s.push_str(&format!(
            "{ncol:8}{nrow:8}{:8}{type_code:8}{:<8}1P,3E23.16\n",
            m.form,
            m.name.chars().take(8).collect::<String>()
        ));
        for j in 0..ncol {
            let Some((first, numbers)) = stored_column(m, j) else {
                continue;
            };
            s.push_str(&format!("{:8}{:8}{:8}\n", j + 1, first + 1, numbers.len()));
            for line in numbers.chunks(3) {
                for x in line {
                    s.push_str(&fortran_e(*x));
                }
                s.push('\n');
            }
        }
        s.push_str(&format!(
            "{:8}{:8}{:8}\n{}\n",
            ncol + 1,
            1,
            1,
            fortran_e(1.0)
        ));
    }
    s
}

/// The matrices as a binary OP4 file (Fortran unformatted records, 32-bit integers), in the
/// precision of each matrix, little-endian unless `big_endian`.
pub fn to_binary(matrices: &[Op4Matrix], big_endian: bool) -> Vec<u8> {
    let mut out = Vec::new();
    let int = |v: i32| {
        if big_endian {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        }
    };
    let record = |payload: Vec<u8>, out: &mut Vec<u8>| {
        out.extend(int(payload.len() as i32));
        out.extend(&payload);
        out.extend(int(payload.len() as i32));
    };
    for m in matrices {
        let (nrow, ncol) = m.shape();
        let mut head = Vec::with_capacity(24);
        for v in [ncol as i32, nrow as i32, m.form, m.type_code()] {
            head.extend(int(v));
        }
        let mut name = m.name.as_bytes().to_vec();
        name.resize(8, b' ');
        head.extend(&name[..8]);
        record(head, &mut out);
        let push = |x: f64, buf: &mut Vec<u8>| match (m.precision, big_endian) {
            (Precision::Single, false) => buf.extend((x as f32).to_le_bytes()),
            (Precision::Single, true) => buf.extend((x as f32).to_be_bytes()),
            (Precision::Double, false) => buf.extend(x.to_le_bytes()),
            (Precision::Double, true) => buf.extend(x.to_be_bytes()),
        };
        let words = match m.precision {
            Precision::Single => 1,
            Precision::Double => 2,
        };
        for j in 0..ncol {
            let Some((first, numbers)) = stored_column(m, j) else {
                continue;
            };
            let mut values = Vec::new();
            for x in numbers {
                push(x, &mut values);
            }
            let mut payload = Vec::with_capacity(12 + values.len());
            for v in [j as i32 + 1, first as i32 + 1, (values.len() / 4) as i32] {
                payload.extend(int(v));
            }
            payload.extend(values);
            record(payload, &mut out);
        }
        let mut end = Vec::new();
        for v in [ncol as i32 + 1, 1, words] {
            end.extend(int(v));
        }
        push(1.0, &mut end);
        record(end, &mut out);
    }
    out
}

/// Writes the matrices to `path` (ASCII, or binary little-endian), via a temporary file.
pub fn write(path: &Path, matrices: &[Op4Matrix], binary: bool) -> Result<(), Op4Error> {
    let bytes = if binary {
        to_binary(matrices, false)
    } else {
        to_ascii(matrices).into_bytes()
    };
    crate::files::write_atomically(path, &bytes).map_err(|e| Op4Error::Write {
        file: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    })
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact round trips are the point
mod tests {
    use super::*;

    fn sample() -> Vec<Op4Matrix> {
        let q = DMatrix::from_fn(3, 3, |r, c| {
            Complex64::new(
                1.0 + r as f64 - 0.5 * c as f64,
                if r == c { 0.0 } else { 1e-3 * (r + c) as f64 },
            )
        });
        let mut k = DMatrix::zeros(3, 3);
        k[(0, 0)] = 1.0;
        k[(2, 2)] = -2.5e-300;
        k[(1, 2)] = std::f64::consts::PI;
        vec![Op4Matrix::complex("QHH", q), Op4Matrix::real("KHH", k)]
    }

    #[test]
    fn ascii_and_binary_round_trip_exactly() {
        let m = sample();
        let f = Path::new("t.op4");
        assert_eq!(parse(to_ascii(&m).as_bytes(), f).unwrap(), m);
        assert_eq!(parse(&to_binary(&m, false), f).unwrap(), m);
        assert_eq!(parse(&to_binary(&m, true), f).unwrap(), m);
    }

    #[test]
    fn fortran_format_is_23_wide_with_a_signed_exponent() {
        assert_eq!(fortran_e(1.0), " 1.0000000000000000E+00");
        assert_eq!(fortran_e(-0.25), "-2.5000000000000000E-01");
        assert_eq!(fortran_e(1e-300).len(), 23);
        assert_eq!(fortran_e(-1e-300).len(), 23);
        for x in [std::f64::consts::E, -1.0 / 3.0, 6.02214076e23, 5e-324] {
            assert_eq!(fortran_e(x).trim().parse::<f64>().unwrap(), x);
        }
    }

    #[test]
    fn overflowing_fields_and_dropped_exponent_letters_are_read() {
        let v = line_numbers(
            " 3.3333333333333331E-01 6.6666666666666663E-01-2.5000000000000001E+300",
            23,
        )
        .unwrap();
        assert_eq!(v, vec![1.0 / 3.0, 2.0 / 3.0, -2.5e300]);
        let v = line_numbers("5.0000000000000000E+001.0000000000000000E-300", 23).unwrap();
        assert_eq!(v, vec![5.0, 1e-300]);
        let v = line_numbers(" 1.000000000000000-300-2.500000000000000+300", 22).unwrap();
        assert_eq!(v, vec![1e-300, -2.5e300]);
        assert!(line_numbers(" 1.0E+00 x.5", 8).is_err());
    }

    #[test]
    fn sparse_strings_are_read_in_both_forms() {
        // column 1: rows 2-3 = 1.5, 2.5; column 2: row 1 = 4.0 (small form: IS = IROW + 65536 (L+1))
        let small = format!(
            "{:8}{:8}{:8}{:8}{:<8}1P,3E23.16\n{:8}{:8}{:8}\n{:12}\n{}{}\n{:8}{:8}{:8}\n{:12}\n{}\n{:8}{:8}{:8}\n{}\n",
            2, 3, 2, 2, "SP", 1, 0, 3, 2 + 65536 * 3, fortran_e(1.5), fortran_e(2.5),
            2, 0, 2, 1 + 65536 * 2, fortran_e(4.0), 3, 1, 1, fortran_e(1.0)
        );
        let big = format!(
            "{:8}{:8}{:8}{:8}{:<8}1P,3E23.16\n{:8}{:8}{:8}\n{:8}{:8}\n{}{}\n{:8}{:8}{:8}\n{:8}{:8}\n{}\n{:8}{:8}{:8}\n{}\n",
            2, -3, 2, 2, "SP", 1, 0, 4, 3, 2, fortran_e(1.5), fortran_e(2.5),
            2, 0, 3, 2, 1, fortran_e(4.0), 3, 1, 1, fortran_e(1.0)
        );
        for text in [small, big] {
            let m = parse(text.as_bytes(), Path::new("s.op4")).unwrap();
            let r = m[0].to_real().unwrap();
            assert_eq!(r.shape(), (3, 2));
            assert_eq!(
                (r[(1, 0)], r[(2, 0)], r[(0, 1)], r[(0, 0)]),
                (1.5, 2.5, 4.0, 0.0)
            );
        }
    }

    #[test]
    fn malformed_files_name_the_record_and_column() {
        let good = to_ascii(&sample());
        let cases: Vec<(String, &str)> = vec![
            (String::new(), "empty"),
            (good[..good.len() / 2].to_string(), "record 1 (QHH)"),
            (
                good.replacen(
                    "       3       3       1       4",
                    "       3       3       1       7",
                    1,
                ),
                "TYPE = 7",
            ),
            (
                good.replacen(" 1.0000000000000000E+00", "                    NaN", 1),
                "not a finite number",
            ),
            (
                good.replacen("       1       1       6", "       1       2       6", 1),
                "beyond the 3 rows",
            ),
            (
                good.replacen("       1       1       6", "       1       1       5", 1),
                "NW = 5",
            ),
            (good.replacen("1P,3E23.16", "garbage", 1), "format"),
        ];
        for (text, needle) in cases {
            let e = parse(text.as_bytes(), Path::new("bad.op4"))
                .unwrap_err()
                .to_string();
            assert!(e.contains("bad.op4") && e.contains(needle), "{needle}: {e}");
        }
        let bin = to_binary(&sample(), false);
        for cut in [20, 40, bin.len() - 2] {
            let e = parse(&bin[..cut], Path::new("bad.op4"))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("bad.op4") && (e.contains("truncated") || e.contains("ASCII")),
                "{cut}: {e}"
            );
        }
    }
}
