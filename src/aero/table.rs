//! Generalized aerodynamic forces tabulated at a list of reduced frequencies (a panel code's
//! QHH), interpolated in between.
//!
//! ## Interpolation
//! Per element, the real and imaginary parts are interpolated separately in k:
//! - [`Interpolation::Spline`] (default): a cubic spline through the knots, natural at the top
//!   end; at k = 0 the real part (even in k) has zero slope and the imaginary part (odd in k)
//!   zero curvature.
//! - [`Interpolation::Linear`]: straight lines between knots (Nastran's default for QHH).
//!
//! Above the largest tabulated k both extrapolate linearly from the last two knots; analyses
//! that go there say so (a table's high-k growth ~k² is not linear).
//!
//! ## Q(0) when the table starts above 0
//! Nastran decks usually start at k = 0.001. The rule: a knot at k = 0 is added with
//! `Q(0) = Re Q(k₁)`, the real part of the lowest tabulated k (the imaginary part of a
//! generalized force is odd in k and vanishes at 0; the real part is even and flat there). This
//! Q(0) is what static divergence uses and what the RFA's exact fit at k = 0 matches. Its error is
//! `O(k₁)`: for a Theodorsen section `Re C(k)` changes by 1.2e-3 between 0 and k = 0.001.
//!
//! ## References
//! - C. de Boor, *A Practical Guide to Splines*, Springer, 1978, ch. IV (cubic spline
//!   interpolation, end conditions).

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::error::SystemError;

/// Two knots closer than this are duplicates.
const K_DISTINCT_ATOL: f64 = 1e-12;

/// How a table is interpolated between knots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Interpolation {
    /// Cubic spline (module doc).
    #[default]
    Spline,
    /// Piecewise linear.
    Linear,
}

impl Interpolation {
    /// Parses the model file's `interpolation`.
    pub fn parse(text: &str) -> Option<Self> {
        match text {
            "spline" => Some(Self::Spline),
            "linear" => Some(Self::Linear),
            _ => None,
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Self::Spline => "spline",
            Self::Linear => "linear",
        }
    }
}

/// A complex matrix function of k sampled at knots, with its interpolant.
#[derive(Debug, Clone, PartialEq)]
pub struct Tabulated {
    k: Vec<f64>,
    values: Vec<DMatrix<Complex64>>,
    /// Second derivatives of the spline at the knots, real and imaginary parts packed as one
    /// complex number (empty for linear interpolation).
    d2: Vec<DMatrix<Complex64>>,
    interpolation: Interpolation,
    /// Whether the knot at k = 0 was added by the rule of the module doc.
    added_zero: bool,
}

/// [`Tabulated::new`]'s checks of the knots: one matrix per k, at least two, each k finite,
/// ≥ 0 and above the one before.
fn check_knots(k: &[f64], values: &[DMatrix<Complex64>], field: &str) -> Result<(), SystemError> {
    if k.len() != values.len() {
        return Err(SystemError::Shape {
            field: format!("{field}.k"),
            found: format!(
                "{} reduced frequencies for {} matrices",
                k.len(),
                values.len()
            ),
            expected: "one matrix per reduced frequency".into(),
        });
    }
    if k.len() < 2 {
        return Err(SystemError::Shape {
            field: format!("{field}.k"),
            found: format!("{} reduced frequencies", k.len()),
            expected: "at least two".into(),
        });
    }
    for (i, &ki) in k.iter().enumerate() {
        if !(ki.is_finite() && ki >= 0.0) {
            return Err(SystemError::InvalidValue {
                field: format!("{field}.k[{i}]"),
                value: format!("{ki:?}"),
                expected: "a finite reduced frequency >= 0".into(),
            });
        }
        if i > 0 && ki - k[i - 1] <= K_DISTINCT_ATOL {
            return Err(SystemError::InvalidValue {
                field: format!("{field}.k[{i}]"),
                value: format!("{ki:?}"),
                expected: format!(
                    "reduced frequencies in strictly increasing order (the one before is {})",
                    k[i - 1]
                ),
            });
        }
    }
    Ok(())
}

/// [`Tabulated::new`]'s checks of the matrices (at least one of them, as `check_knots`
/// ensures): at least one element, one shape, finite numbers.
fn check_values(k: &[f64], values: &[DMatrix<Complex64>], field: &str) -> Result<(), SystemError> {
    let shape = values[0].shape();
    if shape.0 == 0 || shape.1 == 0 {
        return Err(SystemError::Shape {
            field: field.into(),
            found: format!("{}x{} matrices", shape.0, shape.1),
            expected: "at least one element".into(),
        });
    }
    for (i, v) in values.iter().enumerate() {
        if v.shape() != shape {
            return Err(SystemError::Shape {
                field: format!("{field}[{i}]"),
                found: format!("{}x{}", v.nrows(), v.ncols()),
                expected: format!("{}x{}, as the first matrix", shape.0, shape.1),
            });
        }
        if let Some(j) = v
            .iter()
            .position(|z| !(z.re.is_finite() && z.im.is_finite()))
        {
            return Err(SystemError::InvalidValue {
                field: format!(
                    "{field}[{i}] (k = {}), element ({}, {})",
                    k[i],
                    j % shape.0,
                    j / shape.0
                ),
                value: format!("{}", v[j]),
                expected: "finite numbers".into(),
            });
        }
    }
    Ok(())
}

impl Tabulated {
    /// Validates (k finite, ≥ 0, strictly increasing; one finite matrix of one shape per k; at
    /// least two knots) and builds the interpolant. `field` names the table in messages.
    pub fn new(
        k: Vec<f64>,
        values: Vec<DMatrix<Complex64>>,
        interpolation: Interpolation,
        field: &str,
    ) -> Result<Self, SystemError> {
        check_knots(&k, &values, field)?;
        check_values(&k, &values, field)?;
        let (mut k, mut values) = (k, values);
        let added_zero = k[0] > 0.0;
        if added_zero {
            let q0 = values[0].map(|z| Complex64::new(z.re, 0.0));
            k.insert(0, 0.0);
            values.insert(0, q0);
        }
        let d2 = match interpolation {
            Interpolation::Linear => Vec::new(),
            Interpolation::Spline => spline_second_derivatives(&k, &values),
        };
        Ok(Self {
            k,
            values,
            d2,
            interpolation,
            added_zero,
        })
    }

    /// The knots, including the k = 0 knot of the rule when it was added.
    pub fn k(&self) -> &[f64] {
        &self.k
    }

    /// The matrices at the knots.
    pub fn values(&self) -> &[DMatrix<Complex64>] {
        &self.values
    }

    /// Largest tabulated k.
    pub fn k_max(&self) -> f64 {
        self.k[self.k.len() - 1]
    }

    /// Whether the k = 0 knot was added by the rule of the module doc.
    pub fn added_zero(&self) -> bool {
        self.added_zero
    }

    pub fn interpolation(&self) -> Interpolation {
        self.interpolation
    }

    pub fn shape(&self) -> (usize, usize) {
        self.values[0].shape()
    }

    /// The table with its rows and columns picked and reordered: element `(i, j)` of the
    /// result is element `(rows[i], cols[j])` of this one, or zero where `rows[i]` is `None`.
    ///
    /// The spline's second derivatives are picked the same way: they are linear in the data,
    /// element by element, so the result interpolates exactly as a table built from the
    /// picked values would (a zero row has zero curvature), and the k = 0 knot of the rule
    /// stays what it was. Indices must be in range (the caller validates them).
    pub fn rearranged(&self, rows: &[Option<usize>], cols: &[usize]) -> Self {
        let pick = |m: &DMatrix<Complex64>| {
            DMatrix::from_fn(rows.len(), cols.len(), |i, j| match rows[i] {
                Some(r) => m[(r, cols[j])],
                None => Complex64::new(0.0, 0.0),
            })
        };
        Self {
            k: self.k.clone(),
            values: self.values.iter().map(pick).collect(),
            d2: self.d2.iter().map(pick).collect(),
            interpolation: self.interpolation,
            added_zero: self.added_zero,
        }
    }

    /// The interpolated matrix at k; `k < 0` gives the conjugate of `|k|` (a real system).
    pub fn eval(&self, k: f64) -> DMatrix<Complex64> {
        if k < 0.0 {
            return self.eval(-k).map(|z| z.conj());
        }
        let n = self.k.len();
        // Interval [i, i+1] containing k; the last one beyond k_max (linear extrapolation).
        let i = self.k.partition_point(|&x| x <= k).clamp(1, n - 1) - 1;
        let (x0, x1) = (self.k[i], self.k[i + 1]);
        let h = x1 - x0;
        let t = (k - x0) / h;
        let (y0, y1) = (&self.values[i], &self.values[i + 1]);
        if self.interpolation == Interpolation::Linear || k > x1 || self.d2.is_empty() {
            return y0 * Complex64::from(1.0 - t) + y1 * Complex64::from(t);
        }
        // Cubic spline on [x0, x1] (de Boor): y = (1−t)y0 + t y1 + h²/6 [((1−t)³ − (1−t)) m0 + (t³ − t) m1].
        let (m0, m1) = (&self.d2[i], &self.d2[i + 1]);
        let s = 1.0 - t;
        let c0 = h * h / 6.0 * (s * s * s - s);
        let c1 = h * h / 6.0 * (t * t * t - t);
        y0 * Complex64::from(s)
            + y1 * Complex64::from(t)
            + m0 * Complex64::from(c0)
            + m1 * Complex64::from(c1)
    }
}

/// Second derivatives of the cubic spline through `(k, values)` per element, real and imaginary
/// parts packed: natural at the top end; at a knot k = 0, zero slope for the real part and zero
/// curvature (natural) for the imaginary part; a bottom knot above 0 is natural for both.
fn spline_second_derivatives(k: &[f64], values: &[DMatrix<Complex64>]) -> Vec<DMatrix<Complex64>> {
    let n = k.len();
    let (rows, cols) = values[0].shape();
    let mut out = vec![DMatrix::<Complex64>::zeros(rows, cols); n];
    let zero_start = k[0] == 0.0;
    for r in 0..rows {
        for c in 0..cols {
            let re: Vec<f64> = values.iter().map(|v| v[(r, c)].re).collect();
            let im: Vec<f64> = values.iter().map(|v| v[(r, c)].im).collect();
            let m_re = spline_1d(k, &re, if zero_start { Some(0.0) } else { None });
            let m_im = spline_1d(k, &im, None);
            for i in 0..n {
                out[i][(r, c)] = Complex64::new(m_re[i], m_im[i]);
            }
        }
    }
    out
}

/// Second derivatives `m_i` of the cubic spline through `(x_i, y_i)`: natural at the top end; at
/// the bottom end a given slope (clamped) or natural (`None`). Thomas algorithm on the
/// tridiagonal system (diagonally dominant, no pivoting needed).
pub fn spline_1d(x: &[f64], y: &[f64], left_slope: Option<f64>) -> Vec<f64> {
    let n = x.len();
    // Fewer than 2 knots (or 2 with both ends natural): a straight line, no curvature.
    if n < 2 || (n < 3 && left_slope.is_none()) {
        return vec![0.0; n];
    }
    // Rows i = 0..n: a_i m_{i-1} + b_i m_i + c_i m_{i+1} = d_i.
    let (mut a, mut b, mut c, mut d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    match left_slope {
        Some(s) => {
            let h = x[1] - x[0];
            b[0] = h / 3.0;
            c[0] = h / 6.0;
            d[0] = (y[1] - y[0]) / h - s;
        }
        None => b[0] = 1.0,
    }
    for i in 1..n - 1 {
        let (h0, h1) = (x[i] - x[i - 1], x[i + 1] - x[i]);
        a[i] = h0 / 6.0;
        b[i] = (h0 + h1) / 3.0;
        c[i] = h1 / 6.0;
        d[i] = (y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0;
    }
    // The last row is natural, m_{n-1} = 0: elimination stops before it.
    for i in 1..n - 1 {
        let w = a[i] / b[i - 1];
        b[i] -= w * c[i - 1];
        d[i] -= w * d[i - 1];
    }
    let mut m = vec![0.0; n];
    for i in (0..n - 1).rev() {
        m[i] = (d[i] - c[i] * m[i + 1]) / b[i];
    }
    m
}

/// Aerodynamics from tables: the generalized forces (rows × n) and optionally a gust column
/// (rows × 1), each with its own knots.
#[derive(Debug, Clone, PartialEq)]
pub struct AeroTable {
    q: Tabulated,
    gust: Option<Tabulated>,
}

impl AeroTable {
    /// Checks that the gust column has the rows of `q` and one column.
    pub fn new(q: Tabulated, gust: Option<Tabulated>) -> Result<Self, SystemError> {
        if let Some(g) = &gust {
            if g.shape() != (q.shape().0, 1) {
                return Err(SystemError::Shape {
                    field: "aero.gust".into(),
                    found: format!("{}x{}", g.shape().0, g.shape().1),
                    expected: format!("a column of {} rows, one per row of the table", q.shape().0),
                });
            }
        }
        Ok(Self { q, gust })
    }

    pub fn q(&self) -> &Tabulated {
        &self.q
    }

    pub fn gust(&self) -> Option<&Tabulated> {
        self.gust.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(k: &[f64], f: impl Fn(f64) -> Complex64, interp: Interpolation) -> Tabulated {
        Tabulated::new(
            k.to_vec(),
            k.iter()
                .map(|&k| DMatrix::from_element(1, 1, f(k)))
                .collect(),
            interp,
            "t",
        )
        .unwrap()
    }

    /// A cubic spline reproduces knots exactly, and a cubic polynomial whose end conditions it
    /// meets (slope 0 at 0 for the real part, curvature 0 at both ends for the imaginary part is
    /// not a cubic; use a quadratic-free odd line) to round-off.
    #[test]
    fn spline_passes_through_knots_and_reproduces_lines() {
        let k = [0.0, 0.1, 0.3, 0.6, 1.0, 1.7];
        let t = table(&k, |k| Complex64::new(2.0, 3.0 * k), Interpolation::Spline);
        for &x in &k {
            assert!((t.eval(x)[(0, 0)] - Complex64::new(2.0, 3.0 * x)).norm() < 1e-14);
        }
        for x in [0.05, 0.45, 1.3] {
            assert!((t.eval(x)[(0, 0)] - Complex64::new(2.0, 3.0 * x)).norm() < 1e-13);
        }
        // Conjugate at negative k.
        assert!((t.eval(-0.45)[(0, 0)] - Complex64::new(2.0, -1.35)).norm() < 1e-13);
        // Too few knots for curvature, clamped or not: none (one knot used to index past it).
        assert_eq!(spline_1d(&[0.5], &[1.0], Some(0.0)), vec![0.0]);
        assert_eq!(spline_1d(&[0.0, 1.0], &[1.0, 3.0], None), vec![0.0, 0.0]);
    }

    /// The interpolation error of a smooth function falls as h⁴ (spline) and h² (linear): halving
    /// the spacing divides it by at least ~16 and by 4 (measured 24.3: the natural end condition's
    /// O(h²) error decays into the interior faster than h⁴ alone; 4.0).
    #[test]
    fn interpolation_errors_converge_at_their_orders() {
        let f = |k: f64| Complex64::new((2.0 * k).cos(), (3.0 * k).sin());
        let err = |n: usize, interp| {
            let k: Vec<f64> = (0..=n).map(|i| i as f64 / n as f64).collect();
            let t = table(&k, f, interp);
            (0..1000)
                .map(|i| 0.2 + 0.6 * i as f64 / 1000.0)
                .map(|x| (t.eval(x)[(0, 0)] - f(x)).norm())
                .fold(0.0, f64::max)
        };
        let spline = err(20, Interpolation::Spline) / err(40, Interpolation::Spline);
        let linear = err(20, Interpolation::Linear) / err(40, Interpolation::Linear);
        assert!(spline > 12.0, "{spline}");
        assert!((3.5..4.5).contains(&linear), "{linear}");
    }

    #[test]
    fn a_table_above_zero_gets_the_real_part_at_zero() {
        let t = table(
            &[0.001, 0.1, 0.5],
            |k| Complex64::new(1.0 + k, 2.0 * k),
            Interpolation::Linear,
        );
        assert!(t.added_zero());
        assert!(t.k()[0].abs() < f64::MIN_POSITIVE);
        assert!((t.eval(0.0)[(0, 0)] - Complex64::new(1.001, 0.0)).norm() < 1e-15);
    }

    /// Picking rows and columns of a table interpolates exactly as a table built from the
    /// picked values (the spline is per element): bit for bit, added k = 0 knot included.
    #[test]
    fn a_rearranged_table_is_the_table_of_the_picked_values() {
        let k = [0.001, 0.1, 0.3, 0.7, 1.5];
        let f = |k: f64, r: usize, c: usize| {
            Complex64::new((r + 2 * c) as f64 + k * k, (r as f64 - c as f64) * k.sin())
        };
        let full =
            |rows: usize, cols: usize, g: &dyn Fn(usize, usize) -> Option<(usize, usize)>| {
                Tabulated::new(
                    k.to_vec(),
                    k.iter()
                        .map(|&k| {
                            DMatrix::from_fn(rows, cols, |i, j| {
                                g(i, j).map_or(Complex64::new(0.0, 0.0), |(r, c)| f(k, r, c))
                            })
                        })
                        .collect(),
                    Interpolation::Spline,
                    "t",
                )
                .unwrap()
            };
        let original = full(3, 3, &|i, j| Some((i, j)));
        let rows = [Some(0), Some(2), None];
        let cols = [2, 0];
        let picked = original.rearranged(&rows, &cols);
        let direct = full(3, 2, &|i, j| rows[i].map(|r| (r, cols[j])));
        assert_eq!(picked, direct);
        for x in [0.0, 0.05, 0.5, 1.2, 2.0] {
            assert_eq!(picked.eval(x), direct.eval(x));
        }
    }

    #[test]
    fn bad_tables_are_errors_naming_the_knot() {
        let one = |v: f64| DMatrix::from_element(1, 1, Complex64::new(v, 0.0));
        let e = Tabulated::new(
            vec![0.0, 0.2, 0.1],
            vec![one(1.0); 3],
            Interpolation::Spline,
            "aero.table",
        )
        .unwrap_err();
        assert!(e.to_string().contains("aero.table.k[2]"), "{e}");
        let e = Tabulated::new(
            vec![0.0, 0.2],
            vec![one(1.0), one(f64::NAN)],
            Interpolation::Spline,
            "aero.table",
        )
        .unwrap_err();
        assert!(e.to_string().contains("aero.table[1]"), "{e}");
        let e = Tabulated::new(
            vec![0.0],
            vec![one(1.0)],
            Interpolation::Spline,
            "aero.table",
        )
        .unwrap_err();
        assert!(e.to_string().contains("at least two"), "{e}");
    }
}
