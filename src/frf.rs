//! Frequency response with the exact (unfitted) aerodynamics, and the impulse response as its
//! inverse Fourier transform (seed lecture 001: `H(ω) q₀ = F`, FRF = `H⁻¹(ω)`).
//!
//! Exact: `H(ω) = −ω²M + iωC + (1 + i g sgn ω)K − ½ρU² Q(ωb/U)`, with Q evaluated at negative k
//! as `conj Q(|k|)` (a real system) and hysteretic damping odd in ω; the FRF from the system's
//! inputs to its displacement outputs is `G = O H⁻¹ B_f`. RFA: `G = C (iωI − A)⁻¹ B + D` of the
//! state-space model, its displacement rows and force columns.
//!
//! Impulse response: on the grid `ω_k = kΔω`, `Δω = 2π/T`, `T = N Δt`, `k = 0..N/2` (negative
//! frequencies by conjugate symmetry), `y(nΔt) = (1/T) Σ_k G(ω_k) e^{iω_k nΔt}` by one inverse FFT
//! of length N. N is the next power of two above `max(4·duration, 16/|σ|)/Δt`, σ the critical
//! growth rate, so the response has decayed to e⁻¹⁶ before it wraps around; Δt is the output
//! step, so the highest frequency resolved is the Nyquist frequency `π/Δt`. Valid for stable
//! speeds only (an unstable response has no Fourier transform).

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use realfft::RealFftPlanner;

use crate::error::{LinalgError, SimError};
use crate::linalg::lu::ComplexLu;
use crate::linalg::to_complex;
use crate::statespace::StateSpace;
use crate::system::AeroelasticSystem;

/// Largest FFT length: 2²⁴ points, whose half spectra take 128 MiB per signal (a section's
/// six signals: 0.8 GB), beside one real buffer of 128 MiB for the inverse transforms.
pub const MAX_FFT_POINTS: usize = 1 << 24;

/// Largest memory of the half spectra of all signals together (2 GiB): a 50-mode wing has 150
/// signals (displacements, rates, loads), and at its default step 2²⁴ points would take 20 GB.
pub const MAX_FFT_BYTES: f64 = 2.0 * 1024.0 * 1024.0 * 1024.0;

/// The exact FRF from the inputs to the displacement outputs (outputs × inputs; a section's
/// `[h, θ] / [plunge force, pitch moment]`) at ω (rad/s), speed U > 0.
///
/// At ω = 0 it is the static flexibility `O (K − ½ρU²Q(0))⁻¹ B_f`; it gives `h/F = 1/k_h` for a
/// section whose elastic axis is at the quarter chord (no aerodynamic moment, no coupling in
/// K):
///
/// ```
/// let m = fluttersim::Model::from_json_str(r#"{"name": "s", "section": {"semichord": 0.1,
///     "a": -0.5, "mass": 3.0, "static_moment": 0.05, "inertia": 0.01, "k_h": 2000.0,
///     "k_theta": 30.0}, "air": {"density": 1.2}, "aero": {"theodorsen": "exact"}}"#, "s.json").unwrap();
/// let g = fluttersim::frf::exact_frf(m.system(), 10.0, 0.0).unwrap();
/// assert!((g[(0, 0)].re - 1.0 / 2000.0).abs() < 1e-15);
/// ```
#[allow(non_snake_case)]
pub fn exact_frf(
    system: &AeroelasticSystem,
    speed: f64,
    omega: f64,
) -> Result<DMatrix<Complex64>, LinalgError> {
    let io = system.io();
    let rows: Vec<usize> = (0..io.output_map().nrows()).collect();
    let cols: Vec<usize> = (0..io.input_map().ncols()).collect();
    exact_frf_selected(system, speed, omega, &rows, &cols)
}

/// [`exact_frf`]'s entries `(rows[i], cols[j])` only (rows.len() × cols.len()): one LU of H(ω)
/// solved for the chosen inputs alone, the same numbers as the full table's.
#[allow(non_snake_case)]
pub fn exact_frf_selected(
    system: &AeroelasticSystem,
    speed: f64,
    omega: f64,
    rows: &[usize],
    cols: &[usize],
) -> Result<DMatrix<Complex64>, LinalgError> {
    let H = dynamic_stiffness(system, speed, omega);
    let io = system.io();
    let bf = io.input_map().select_columns(cols);
    let x = H
        .lu()
        .solve(&to_complex(&bf))
        .ok_or_else(|| LinalgError::Singular {
            what: "dynamic stiffness H(ω)".into(),
            context: format!("ω = {omega:?}, U = {speed:?}"),
        })?;
    Ok(to_complex(&io.output_map().select_rows(rows)) * x)
}

/// [`exact_frf_selected`] at every ω of `omegas` (one table a frequency): the structural
/// matrices converted once, each H(ω) built entry by entry into one faer LU, the frequencies
/// split between two threads (each computed alone, so the split changes nothing). The same
/// numbers as [`exact_frf_selected`] to round-off (tests/frf.rs).
pub fn exact_frf_table(
    system: &AeroelasticSystem,
    speed: f64,
    omegas: &[f64],
    rows: &[usize],
    cols: &[usize],
) -> Result<Vec<DMatrix<Complex64>>, LinalgError> {
    let io = system.io();
    let bf = to_complex(&io.input_map().select_columns(cols));
    let out = to_complex(&io.output_map().select_rows(rows));
    let stiffness = DynamicStiffness::new(system, speed);
    let b = system.semichord();
    let one = |omega: f64| -> Result<DMatrix<Complex64>, LinalgError> {
        let q = system.q(omega * b / speed);
        // faer's factorization, one column at a time by ComplexLu's substitution (cheaper than
        // faer's blocked solve for the one or two inputs of a table).
        let lu = ComplexLu::new(stiffness.faer_at(omega, &q));
        let mut x = DMatrix::zeros(bf.nrows(), bf.ncols());
        for j in 0..bf.ncols() {
            let col: Vec<Complex64> = bf.column(j).iter().copied().collect();
            x.set_column(j, &DVector::from_vec(lu.solve(&col)));
        }
        if !x.iter().all(|z| z.re.is_finite() && z.im.is_finite()) {
            return Err(LinalgError::Singular {
                what: "dynamic stiffness H(ω)".into(),
                context: format!("ω = {omega:?}, U = {speed:?}"),
            });
        }
        Ok(&out * x)
    };
    let (lower, upper) = omegas.split_at(omegas.len().div_ceil(2));
    let (a, c) = crate::parallel::join(
        || lower.iter().map(|&w| one(w)).collect::<Result<Vec<_>, _>>(),
        || upper.iter().map(|&w| one(w)).collect::<Result<Vec<_>, _>>(),
    );
    let mut table = a?;
    table.extend(c?);
    Ok(table)
}

/// `H(ω)` of the module doc (generalized coordinates).
pub fn dynamic_stiffness(system: &AeroelasticSystem, speed: f64, omega: f64) -> DMatrix<Complex64> {
    let k = omega * system.semichord() / speed;
    dynamic_stiffness_with(system, speed, omega, &system.q(k))
}

/// `H(ω)` with `q` = Q(ωb/U) given (its first n rows are used).
fn dynamic_stiffness_with(
    system: &AeroelasticSystem,
    speed: f64,
    omega: f64,
    q: &DMatrix<Complex64>,
) -> DMatrix<Complex64> {
    DynamicStiffness::new(system, speed).at(omega, q)
}

/// The structural matrices of `H(ω)`, kept once for many frequencies.
struct DynamicStiffness {
    /// M, C, K (real).
    real: [DMatrix<f64>; 3],
    g: f64,
    /// K_g of per-mode hysteretic damping (`K + i sign(ω) K_g`).
    k_g: Option<DMatrix<f64>>,
    qd: f64,
}

impl DynamicStiffness {
    fn new(system: &AeroelasticSystem, speed: f64) -> Self {
        let s = system.structure();
        Self {
            real: [s.mass().clone(), s.damping().clone(), s.stiffness().clone()],
            g: s.hysteretic_g(),
            k_g: s.hysteretic_stiffness().cloned(),
            qd: 0.5 * system.density() * speed * speed,
        }
    }

    /// `H(ω)` with `q` = Q(ωb/U) (its first n rows).
    fn at(&self, omega: f64, q: &DMatrix<Complex64>) -> DMatrix<Complex64> {
        let n = self.real[0].nrows();
        DMatrix::from_fn(n, n, |i, j| self.entry(omega, q, i, j))
    }

    /// [`Self::at`] into faer's matrix, for its LU.
    fn faer_at(&self, omega: f64, q: &DMatrix<Complex64>) -> faer::Mat<Complex64> {
        let n = self.real[0].nrows();
        faer::Mat::from_fn(n, n, |i, j| self.entry(omega, q, i, j))
    }

    /// Entry (i, j) of `H(ω) = −ω²M + iωC + (1 + i g sign ω)K (+ i sign ω K_g) − ½ρU² Q`, the
    /// real matrices' products taken in real arithmetic: the real part `−ω²M + K − ½ρU² Re Q`,
    /// the imaginary part `ωC + gK − ½ρU² Im Q (+ K_g)` (the values of the complex products,
    /// whose other terms are zeros).
    fn entry(&self, omega: f64, q: &DMatrix<Complex64>, i: usize, j: usize) -> Complex64 {
        let sign = omega.signum();
        let (w2, g) = (-omega * omega, self.g * sign);
        let [m, c, k] = &self.real;
        let (kij, qij) = (k[(i, j)], q[(i, j)]);
        let re = m[(i, j)] * w2 + kij - qij.re * self.qd;
        let im = c[(i, j)] * omega + kij * g - qij.im * self.qd;
        match &self.k_g {
            Some(k_g) => Complex64::new(re, im + k_g[(i, j)] * sign),
            None => Complex64::new(re, im),
        }
    }
}

/// The RFA model's FRF from its first `inputs` inputs to its first `outputs` outputs at ω (the
/// displacement outputs and force inputs of the system, as [`exact_frf`]), by a dense complex
/// LU of `iωI − A`. For many frequencies use [`RfaFrf`], which diagonalizes once.
pub fn rfa_frf(
    ss: &StateSpace,
    omega: f64,
    outputs: usize,
    inputs: usize,
) -> Result<DMatrix<Complex64>, LinalgError> {
    let rows: Vec<usize> = (0..outputs).collect();
    let cols: Vec<usize> = (0..inputs).collect();
    rfa_frf_selected(ss, omega, &rows, &cols)
}

/// [`rfa_frf`] for the outputs `rows` and the inputs `cols` (rows.len() × cols.len()).
pub fn rfa_frf_selected(
    ss: &StateSpace,
    omega: f64,
    rows: &[usize],
    cols: &[usize],
) -> Result<DMatrix<Complex64>, LinalgError> {
    let n = ss.states();
    let a = to_complex(ss.a());
    let m = DMatrix::<Complex64>::identity(n, n) * Complex64::new(0.0, omega) - a;
    let b = to_complex(&ss.b().select_columns(cols));
    let x = m.lu().solve(&b).ok_or_else(|| LinalgError::Singular {
        what: "iωI − A".into(),
        context: format!("ω = {omega:?}"),
    })?;
    let c = to_complex(&ss.c().select_rows(rows));
    let d = to_complex(&ss.d().select_rows(rows).select_columns(cols));
    Ok(c * x + d)
}

/// The diagonalized FRF must agree with the LU at its check frequencies to this, relative to
/// the largest |G| there, or the LU is used at every frequency. Far below any RFA's fit error
/// (1e-3), far above the round-off of a well-conditioned eigenvector matrix: measured 2.6e-15
/// on the default wing (12 states) and 1.2e-8 on the 50-mode wing at 100 m/s (300 states, 25
/// torsion modes up to 11 000 rad/s beside lag roots of 5 rad/s). An eigenvector matrix near
/// defective (repeated lag roots at a vanishing speed) loses more, and that is when it trips.
pub const DIAGONAL_FRF_RTOL: f64 = 1e-6;

/// The largest modulus of a complex matrix.
pub fn largest(m: &DMatrix<Complex64>) -> f64 {
    m.iter().map(|z| z.norm()).fold(0.0, f64::max)
}

/// The RFA model's FRF at many frequencies: `A = V Λ V⁻¹` once, then
/// `G(ω) = (C V) diag(1/(iω − λ)) (V⁻¹ B) + D`, O(states · outputs · inputs) per frequency
/// instead of a dense LU, O(states³). Checked against [`rfa_frf`] at three frequencies
/// (zero, |λ|max/2 and 2|λ|max); if they differ by more than [`DIAGONAL_FRF_RTOL`] every
/// frequency falls back to the LU.
pub struct RfaFrf<'a> {
    ss: &'a StateSpace,
    rows: Vec<usize>,
    cols: Vec<usize>,
    diagonal: Option<Diagonal>,
}

struct Diagonal {
    lambda: Vec<Complex64>,
    cv: DMatrix<Complex64>,
    vinv_b: DMatrix<Complex64>,
    d: DMatrix<Complex64>,
}

impl Diagonal {
    fn eval(&self, omega: f64) -> DMatrix<Complex64> {
        let iw = Complex64::new(0.0, omega);
        let mut g = self.d.clone();
        for (l, &lambda) in self.lambda.iter().enumerate() {
            let f = 1.0 / (iw - lambda);
            for r in 0..g.nrows() {
                let cr = self.cv[(r, l)] * f;
                for c in 0..g.ncols() {
                    g[(r, c)] += cr * self.vinv_b[(l, c)];
                }
            }
        }
        g
    }
}

impl<'a> RfaFrf<'a> {
    /// Diagonalizes `ss.a()` (falling back to the LU when that fails or does not check).
    pub fn new(ss: &'a StateSpace, outputs: usize, inputs: usize) -> Self {
        Self::selected(ss, (0..outputs).collect(), (0..inputs).collect())
    }

    /// The FRF of the outputs `rows` from the inputs `cols` only (each entry the same as in
    /// the whole table: the work per frequency scales with the entries asked for).
    pub fn selected(ss: &'a StateSpace, rows: Vec<usize>, cols: Vec<usize>) -> Self {
        let diagonal = Self::diagonalize(ss, &rows, &cols);
        Self {
            ss,
            rows,
            cols,
            diagonal,
        }
    }

    fn diagonalize(ss: &StateSpace, rows: &[usize], cols: &[usize]) -> Option<Diagonal> {
        let (lambda, v) = crate::linalg::eigen_real(ss.a(), || "the FRF's A".into()).ok()?;
        let b = to_complex(&ss.b().select_columns(cols));
        let vinv_b = v.clone().lu().solve(&b)?;
        let diagonal = Diagonal {
            cv: to_complex(&ss.c().select_rows(rows)) * v,
            vinv_b,
            d: to_complex(&ss.d().select_rows(rows).select_columns(cols)),
            lambda,
        };
        let top = diagonal.lambda.iter().map(|l| l.norm()).fold(0.0, f64::max);
        let mut scale = f64::MIN_POSITIVE;
        let mut diff = 0.0_f64;
        for omega in [0.0, 0.5 * top, 2.0 * top] {
            let lu = rfa_frf_selected(ss, omega, rows, cols).ok()?;
            scale = scale.max(largest(&lu));
            diff = diff.max(largest(&(diagonal.eval(omega) - &lu)));
        }
        (diff <= DIAGONAL_FRF_RTOL * scale).then_some(diagonal)
    }

    /// Whether the diagonal form is used (false: the LU at every frequency).
    pub fn is_diagonal(&self) -> bool {
        self.diagonal.is_some()
    }

    /// `G(ω)`, outputs × inputs.
    pub fn at(&self, omega: f64) -> Result<DMatrix<Complex64>, LinalgError> {
        match &self.diagonal {
            Some(d) => Ok(d.eval(omega)),
            None => rfa_frf_selected(self.ss, omega, &self.rows, &self.cols),
        }
    }
}

/// An impulse response computed by inverse FFT: rows of every output of the system
/// (displacements, rates, loads; the state-space outputs' order) at `t = nΔt`.
#[derive(Debug, Clone, PartialEq)]
pub struct FftImpulse {
    pub dt_s: f64,
    /// FFT length N (the record length is N·Δt).
    pub points: usize,
    /// `outputs[n]`: the outputs at `nΔt`, for `nΔt <= duration` (at n = 0 the limit t → 0+).
    pub outputs: Vec<Vec<f64>>,
    /// The impulse `c` in `c·δ(t)` of each output at t = 0 (the loads' apparent-mass reaction to
    /// the impulsive input; zero for displacements and rates), which no sample can hold.
    pub impulses: Vec<f64>,
}

/// The FFT length [`impulse_response_fft`] takes for these settings, or the error it would
/// return (bad settings, more than [`MAX_FFT_POINTS`] points or [`MAX_FFT_BYTES`] of spectra),
/// so that a caller can check before computing anything else.
pub fn fft_points(
    system: &AeroelasticSystem,
    speed: f64,
    input: usize,
    duration_s: f64,
    dt_s: f64,
    growth_rate: f64,
) -> Result<usize, SimError> {
    let bad = |field: &str, value: f64, expected: &str| SimError::InvalidSetting {
        field: field.into(),
        value: format!("{value:?}"),
        expected: expected.into(),
    };
    if !(speed.is_finite() && speed > 0.0) {
        return Err(bad("speed", speed, "a finite airspeed > 0"));
    }
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err(bad("duration", duration_s, "a finite duration > 0 (s)"));
    }
    if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= duration_s) {
        return Err(bad("dt", dt_s, "a finite step with 0 < dt <= duration (s)"));
    }
    if !(growth_rate.is_finite() && growth_rate < 0.0) {
        return Err(bad(
            "speed",
            speed,
            &format!("a stable speed (the critical growth rate is {growth_rate} 1/s; an unstable response has no Fourier transform)"),
        ));
    }
    let ni = system.io().inputs().len();
    if input >= ni {
        return Err(bad(
            "input",
            input as f64,
            &format!("an input index < {ni}"),
        ));
    }
    let record = (4.0 * duration_s).max(16.0 / -growth_rate);
    let want = (record / dt_s).ceil();
    if want > MAX_FFT_POINTS as f64 {
        return Err(bad(
            "dt",
            dt_s,
            &format!("a step giving at most {MAX_FFT_POINTS} FFT points (record {record:.3e} s needs {want:.3e})"),
        ));
    }
    let n = (want as usize).next_power_of_two().max(16);
    let signals = 2 * system.io().output_map().nrows() + system.io().load_map().nrows();
    let bytes = (signals * (n / 2 + 1) * std::mem::size_of::<Complex64>()) as f64;
    if bytes > MAX_FFT_BYTES {
        // The largest power of two of points that fits, and the step that gives it.
        let fits = MAX_FFT_BYTES / (signals * std::mem::size_of::<Complex64>()) as f64 * 2.0;
        let points = 2f64.powi(fits.log2().floor() as i32);
        return Err(bad(
            "dt",
            dt_s,
            &format!(
                "a step of at least {:.3e} s (or a shorter duration): {n} FFT points of {signals} \
                 signals (record {record:.3e} s) would take {:.1} GB of spectra, above the {:.1} \
                 GB allowed",
                record / points,
                bytes / 1e9,
                MAX_FFT_BYTES / 1e9
            ),
        ));
    }
    Ok(n)
}

/// The impulse response to a unit impulse on input `input` (an index into the system's inputs)
/// by inverse FFT of the exact FRF; loads from `½ρU²Q(k)q(ω)`. `growth_rate` (σ < 0, 1/s) sets
/// the record length.
pub fn impulse_response_fft(
    system: &AeroelasticSystem,
    speed: f64,
    input: usize,
    duration_s: f64,
    dt_s: f64,
    growth_rate: f64,
) -> Result<FftImpulse, SimError> {
    let n = fft_points(system, speed, input, duration_s, dt_s, growth_rate)?;
    let t_total = n as f64 * dt_s;
    let dw = 2.0 * std::f64::consts::PI / t_total;
    let mut spectra = half_spectra(system, speed, input, n, dw)?;
    let a = -growth_rate;
    let (terms, impulses) = remove_asymptotes(&mut spectra, dw, a);
    let samples = ((duration_s / dt_s).round() as usize + 1).min(n);
    let columns = inverse_columns(&mut spectra, &terms, n, dt_s, a, samples)?;
    let outputs = (0..samples)
        .map(|i| columns.iter().map(|c| c[i]).collect())
        .collect();
    Ok(FftImpulse {
        dt_s,
        points: n,
        outputs,
        impulses,
    })
}

/// The half spectra (bins 0 … n/2, spaced `dw`) of every signal of
/// [`impulse_response_fft`]: `[y, iω y, loads]`, each output's row.
#[allow(non_snake_case)]
fn half_spectra(
    system: &AeroelasticSystem,
    speed: f64,
    input: usize,
    n: usize,
    dw: f64,
) -> Result<Vec<Vec<Complex64>>, SimError> {
    let b = system.semichord();
    let io = system.io();
    let out = to_complex(io.output_map());
    let loads = to_complex(io.load_map());
    let bf = to_complex(io.input_map());
    let qd = 0.5 * system.density() * speed * speed;
    let (no, nl) = (out.nrows(), loads.nrows());
    let signals = 2 * no + nl;
    // Half spectra (0 … n/2) of the real signals: the inverse is real-to-complex's inverse.
    let half = n / 2 + 1;
    let mut spectra = vec![vec![Complex64::new(0.0, 0.0); half]; signals];
    let stiffness = DynamicStiffness::new(system, speed);
    let force = DVector::from_fn(bf.nrows(), |i, _| bf[(i, input)]);
    // The bins k0.. of every signal (`bins[s]` of signal s).
    let bins_from = |k0: usize, mut bins: Vec<&mut [Complex64]>| -> Result<(), SimError> {
        let len = bins.first().map_or(0, |b| b.len());
        for dk in 0..len {
            let k = k0 + dk;
            let w = k as f64 * dw;
            // Q(k) once: its first n rows for H(ω), all of them for the loads.
            let q_full = system.q_full(w * b / speed);
            let lu = ComplexLu::new(stiffness.faer_at(w, &q_full));
            let q = DVector::from_vec(lu.solve(force.as_slice()));
            if !q.iter().all(|z| z.re.is_finite() && z.im.is_finite()) {
                return Err(SimError::InvalidSetting {
                    field: "speed".into(),
                    value: speed.to_string(),
                    expected: format!("a speed where H(ω) is regular (singular at ω = {w:?})"),
                });
            }
            let y = &out * &q;
            let f = q_full * Complex64::from(qd) * &q;
            let l = &loads * f;
            let iw = Complex64::new(0.0, w);
            // [y, iω y, loads], signal by signal.
            let vals = y
                .iter()
                .copied()
                .chain(y.iter().map(|v| iw * v))
                .chain(l.iter().copied());
            for (s, v) in bins.iter_mut().zip(vals) {
                s[dk] = v;
            }
        }
        Ok(())
    };
    // The frequencies in two halves, one a thread (each bin is computed alone: the result does
    // not depend on the split).
    let split = half.div_ceil(2);
    let (lower, upper): (Vec<_>, Vec<_>) =
        spectra.iter_mut().map(|s| s.split_at_mut(split)).unzip();
    let (a, c) = crate::parallel::join(|| bins_from(0, lower), || bins_from(split, upper));
    a?;
    c?;
    Ok(spectra)
}

/// Takes the asymptotes of each half spectrum out of it (bins spaced `dw`, decay rate `a` =
/// −σ), returning each signal's `(jump, kink)` and its impulse `c`.
///
/// The impulse makes the displacements kink and the rates jump at t = 0, and the loads carry
/// an impulse there (the apparent-mass reaction): Y(ω) → c + J/(iω) + S/(iω)² + O(ω⁻³).
/// Left in the spectrum, cut at the Nyquist frequency, the jump rings over the first samples
/// (9 % of J at Δt, decaying as 1/n) and t = 0 shows J/2 + c/Δt. All three are taken out of
/// the spectrum, fitted to its real and imaginary parts at two high bins (to
/// O((ω_mode/ω)²)): the jump as J e^{−at} and the kink as S' t e^{−at} (a = the decay rate,
/// transforms J/(a + iω) and S'/(a + iω)², S' = S + aJ), added back exactly in time
/// ([`inverse_columns`]). t = 0 is then the limit t → 0+ that a time integration records, and c
/// is reported apart.
fn remove_asymptotes(
    spectra: &mut [Vec<Complex64>],
    dw: f64,
    a: f64,
) -> (Vec<(f64, f64)>, Vec<f64>) {
    let half = spectra.first().map_or(0, Vec::len);
    let signals = spectra.len();
    let top = half.saturating_sub(2).max(2);
    let (k1, k2) = (top, top / 2);
    let (w1, w2) = (k1 as f64 * dw, k2 as f64 * dw);
    let mut terms = Vec::with_capacity(signals);
    let mut impulses = Vec::with_capacity(signals);
    let inv = |w: f64| 1.0 / (w * w);
    for s in spectra.iter_mut() {
        let (y1, y2) = (s[k1], s[k2]);
        // Re Y = c − S/ω², ω Im Y = −J + K/ω².
        let kink = (y1.re - y2.re) / (inv(w2) - inv(w1));
        let c = y1.re + kink * inv(w1);
        let (x1, x2) = (w1 * y1.im, w2 * y2.im);
        let k3 = (x1 - x2) / (inv(w1) - inv(w2));
        let jump = -(x1 - k3 * inv(w1));
        let kink = kink + a * jump;
        for (k, v) in s.iter_mut().enumerate() {
            let p = Complex64::new(a, k as f64 * dw);
            *v -= Complex64::new(c, 0.0) + jump / p + kink / (p * p);
        }
        terms.push((jump, kink));
        impulses.push(c);
    }
    (terms, impulses)
}

/// The first `samples` of each signal in time: the inverse real FFT (length `n`, step `dt_s`)
/// of its half spectrum without the asymptotes, with the jump and kink `terms` (decay rate
/// `a`) added back ([`remove_asymptotes`]).
fn inverse_columns(
    spectra: &mut [Vec<Complex64>],
    terms: &[(f64, f64)],
    n: usize,
    dt_s: f64,
    a: f64,
    samples: usize,
) -> Result<Vec<Vec<f64>>, SimError> {
    let half = n / 2 + 1;
    let t_total = n as f64 * dt_s;
    let wrap = 1.0 / (1.0 - (-a * t_total).exp());
    let inverse = RealFftPlanner::<f64>::new().plan_fft_inverse(n);
    let mut real = inverse.make_output_vec();
    let mut columns = Vec::with_capacity(spectra.len());
    for (s, (jump, kink)) in spectra.iter_mut().zip(terms) {
        // The 0 and Nyquist bins of a real signal are real.
        s[0].im = 0.0;
        s[half - 1].im = 0.0;
        inverse
            .process(s, &mut real)
            .map_err(|e| SimError::InvalidSetting {
                field: "fft".into(),
                value: n.to_string(),
                expected: format!("an inverse real FFT ({e})"),
            })?;
        columns.push(
            real[..samples]
                .iter()
                .enumerate()
                .map(|(i, v)| {
                    let t = i as f64 * dt_s;
                    v / t_total + (jump * wrap + kink * t) * (-a * t).exp()
                })
                .collect::<Vec<f64>>(),
        );
    }
    Ok(columns)
}

/// A peak of an FRF magnitude at a structural mode.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Resonance {
    /// The mode (its wind-off name).
    pub mode: String,
    /// Frequency of the peak (rad/s).
    pub frequency: f64,
    pub magnitude: f64,
}

/// Narrowest band (a fraction of the mode's frequency) a peak is looked for in around a mode,
/// for lightly damped modes whose half-power band is narrower than the grid resolves.
pub const MIN_RESONANCE_BAND: f64 = 0.02;

/// The peaks of `|values|` that are resonances: for each mode `(name, ω_m, ζ_m)`, the local
/// maximum nearest ω_m inside its half-power band |ω − ω_m| ≤ max(|ζ_m|, 2 %)·ω_m (and two grid
/// steps); then the other local maxima, which are not at a mode (the shoulders beside a zero of
/// the FRF near a mode, e.g. θ/M of a section around the plunge mode).
pub fn resonances(
    omegas: &[f64],
    values: &[f64],
    modes: &[(String, f64, f64)],
) -> (Vec<Resonance>, Vec<(f64, f64)>) {
    let all = peaks(omegas, values);
    let step = if omegas.len() > 1 {
        (omegas[omegas.len() - 1] - omegas[0]) / (omegas.len() - 1) as f64
    } else {
        0.0
    };
    let mut used = vec![false; all.len()];
    let mut found = Vec::new();
    for (name, w, zeta) in modes {
        let band = (zeta.abs().max(MIN_RESONANCE_BAND) * w).max(2.0 * step);
        let best = all
            .iter()
            .enumerate()
            .filter(|(i, p)| !used[*i] && (p.0 - w).abs() <= band)
            .min_by(|a, b| (a.1 .0 - w).abs().total_cmp(&(b.1 .0 - w).abs()));
        if let Some((i, p)) = best {
            used[i] = true;
            found.push(Resonance {
                mode: name.clone(),
                frequency: p.0,
                magnitude: p.1,
            });
        }
    }
    found.sort_by(|a, b| a.frequency.total_cmp(&b.frequency));
    let others = all
        .into_iter()
        .zip(used)
        .filter(|(_, u)| !u)
        .map(|(p, _)| p)
        .collect();
    (found, others)
}

/// The phase of `values` in degrees, unwrapped: no jump of more than 180° between neighbours
/// (starting in (−180°, 180°]).
pub fn unwrapped_phase_deg(values: impl IntoIterator<Item = Complex64>) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for z in values {
        let mut p = z.arg().to_degrees();
        if let Some(&prev) = out.last() {
            p += 360.0 * ((prev - p) / 360.0).round();
        }
        out.push(p);
    }
    out
}

/// Shifts the unwrapped phase `values` by whole turns to agree with `reference` at index `at`
/// (e.g. the RFA's phase onto the exact one at the largest response: two unwrapped curves that
/// start at a zero of the FRF may otherwise differ by 360°).
pub fn align_phase_deg(reference: &[f64], values: &mut [f64], at: usize) {
    if let (Some(r), Some(v)) = (reference.get(at), values.get(at)) {
        let turns = ((r - v) / 360.0).round();
        if turns.is_finite() && turns != 0.0 {
            values.iter_mut().for_each(|p| *p += 360.0 * turns);
        }
    }
}

/// Local maxima of `|values|` on an increasing grid, refined by a parabola through the three
/// samples around each: `(ω, |G|)` pairs.
pub fn peaks(omegas: &[f64], values: &[f64]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for i in 1..values.len().saturating_sub(1) {
        let (a, b, c) = (values[i - 1], values[i], values[i + 1]);
        if b > a && b >= c {
            let denom = a - 2.0 * b + c;
            let h = omegas[i + 1] - omegas[i];
            let (w, m) = if denom < 0.0 {
                let d = 0.5 * (a - c) / denom;
                (omegas[i] + d * h, b - 0.25 * (a - c) * d)
            } else {
                (omegas[i], b)
            };
            out.push((w, m));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A two-mode magnitude with a shoulder: the peak at the mode is a resonance, the shoulder
    /// 30 % away is not, and a mode without a peak in its band has none.
    #[test]
    fn resonances_are_the_peaks_at_modes() {
        let omegas: Vec<f64> = (0..=1000).map(|i| i as f64 * 0.1).collect();
        let bump = |w: f64, w0: f64, z: f64| {
            1.0 / (((w0 * w0 - w * w).powi(2) + (2.0 * z * w0 * w).powi(2)).sqrt())
        };
        let values: Vec<f64> = omegas
            .iter()
            .map(|&w| bump(w, 30.0, 0.05) + 0.5 * bump(w, 39.0, 0.02))
            .collect();
        let modes = [("a".to_string(), 30.0, 0.05), ("b".to_string(), 60.0, 0.05)];
        let (found, others) = resonances(&omegas, &values, &modes);
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(found[0].mode, "a");
        assert!((found[0].frequency - 30.0).abs() < 0.2, "{found:?}");
        assert_eq!(others.len(), 1, "{others:?}");
        assert!((others[0].0 - 39.0).abs() < 0.2, "{others:?}");
    }

    #[test]
    fn phase_unwraps_through_180_degrees() {
        let z: Vec<Complex64> = (0..8)
            .map(|i| Complex64::from_polar(1.0, -(i as f64) * 1.0))
            .collect();
        let p = unwrapped_phase_deg(z);
        for (i, v) in p.iter().enumerate() {
            assert!((v + (i as f64).to_degrees()).abs() < 1e-9, "{p:?}");
        }
    }
}
