//! Turbulence in the time domain: gust-velocity realizations from rational filters driven by
//! white noise, and Welch's PSD estimate to check them.
//!
//! A filter `G(s)` driven by white noise of intensity `W` (`E[n(t)n(t+τ)] = W δ(τ)`) has the
//! one-sided output spectrum `Φ_w(ω) = (W/π)|G(iω)|²`. With `a = L/U`:
//!
//! - **Dryden** exactly: `G = (1 + √3 a s)/(1 + a s)²`, `W = σ² a`.
//! - **von Kármán** approximately. Its spectrum factors exactly as
//!   `|(1 + √(8/3) τ s)/(1 + τ s)² · (1 + τ s)^(1/6)|²`, `τ = 1.339 a`, `W = σ² a`; the
//!   fractional factor `(1 + τs)^(1/6)` is replaced by [`VON_KARMAN_PAIRS`] lead-lag pairs
//!   `∏ (1 + τs/z_i)/(1 + τs/p_i)`, two per decade (a least-squares fit of the log magnitude,
//!   each pair of unit gain at s = 0, so the variance is right at low frequency). The
//!   approximation's spectrum is within [`VON_KARMAN_APPROX_ERROR`] of von Kármán's for
//!   `10⁻³ ≤ τω ≤ 10⁶` (0.157 % measured on 3000 points, a test); beyond `τω = 10⁶` it falls as
//!   `ω⁻²` instead of `ω^(-5/3)` (for L = 762 m and U = 250 m/s that is 2.4·10⁵ rad/s).
//!
//! Both are cascades of first-order sections `(1 + s/ζ)/(1 + s/π)` (the first strictly proper),
//! a lower-triangular state space that stays well conditioned over the 9 decades of poles.
//!
//! A realization is exact at the samples: the filter's state starts from its stationary
//! covariance `X` (`A X + X Aᵀ + B W Bᵀ = 0`), so there is no start-up transient, and steps by
//! `x_{k+1} = Φ x_k + v_k`, `Φ = e^{AΔt}`, `v_k ~ N(0, X − Φ X Φᵀ)`. The samples are then a
//! gust table the simulation interpolates linearly (first-order hold), which passes the
//! spectrum times `sinc⁴(ωΔt/2)` (0.3 % low at ω = 0.1/Δt).
//!
//! The random numbers are xoshiro256++ (Blackman and Vigna, 2019) seeded by SplitMix64, and
//! normal by Box–Muller: a few lines kept here so that the gust of a seed never changes with a
//! dependency's version.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use super::Spectrum;
use crate::error::LinalgError;

/// Lead-lag pairs `(z_i, p_i)` (in units of 1/τ) replacing von Kármán's `(1 + τs)^(1/6)`.
pub const VON_KARMAN_PAIRS: [(f64, f64); 12] = [
    (1.319, 1.508),
    (3.603, 4.375),
    (11.85, 14.49),
    (39.81, 48.74),
    (134.1, 164.2),
    (451.6, 552.9),
    (1521.0, 1863.0),
    (5124.0, 6274.0),
    (17260.0, 21140.0),
    (58220.0, 71320.0),
    (198400.0, 244400.0),
    (758200.0, 998700.0),
];

/// Largest relative error of the approximated von Kármán spectrum for `10⁻³ ≤ τω ≤ 10⁶`
/// (0.157 % measured; the bound the test enforces, with room for the grid).
pub const VON_KARMAN_APPROX_ERROR: f64 = 2e-3;

/// A rational gust filter as a state space `x' = A x + b n`, `w = c·x`, with the white-noise
/// intensity `W` that gives the spectrum.
#[derive(Debug, Clone, PartialEq)]
pub struct GustFilter {
    a: DMatrix<f64>,
    b: DVector<f64>,
    c: DVector<f64>,
    intensity: f64,
}

/// One first-order section `(1 + s/zero)/(1 + s/pole)` (`zero = None`: `1/(1 + s/pole)`).
struct Section {
    pole: f64,
    zero: Option<f64>,
}

impl GustFilter {
    /// The filter of `spectrum` at airspeed `speed` (model units).
    pub fn new(spectrum: &Spectrum, speed: f64) -> Self {
        let a = spectrum.scale_length() / speed;
        let sigma = spectrum.sigma();
        let mut sections = Vec::new();
        match spectrum {
            Spectrum::Dryden { .. } => {
                sections.push(Section {
                    pole: 1.0 / a,
                    zero: None,
                });
                sections.push(Section {
                    pole: 1.0 / a,
                    zero: Some(1.0 / (3f64.sqrt() * a)),
                });
            }
            Spectrum::VonKarman { .. } => {
                let tau = 1.339 * a;
                sections.push(Section {
                    pole: 1.0 / tau,
                    zero: None,
                });
                sections.push(Section {
                    pole: 1.0 / tau,
                    zero: Some(1.0 / ((8.0f64 / 3.0).sqrt() * tau)),
                });
                sections.extend(VON_KARMAN_PAIRS.iter().map(|&(z, p)| Section {
                    pole: p / tau,
                    zero: Some(z / tau),
                }));
            }
        }
        Self::cascade(&sections, sigma * sigma * a)
    }

    /// The state space of a cascade: section k has `x_k' = π_k (u_k − x_k)` and output
    /// `y_k = (1 − d_k) x_k + d_k u_k`, `d_k = π_k/ζ_k` (0 without a zero); `u_1 = n`,
    /// `u_{k+1} = y_k`, `w = y_last`. Every `u_k` is a row `r_k` of the states.
    fn cascade(sections: &[Section], intensity: f64) -> Self {
        let n = sections.len();
        let mut a = DMatrix::zeros(n, n);
        let mut b = DVector::zeros(n);
        let mut input = DVector::<f64>::zeros(n); // r_k; u_1 = n is b
        for (k, s) in sections.iter().enumerate() {
            if k == 0 {
                b[0] = s.pole;
            } else {
                for j in 0..n {
                    a[(k, j)] += s.pole * input[j];
                }
            }
            a[(k, k)] -= s.pole;
            let d = s.zero.map_or(0.0, |z| s.pole / z);
            // the first section is strictly proper, so its input (the noise) never feeds through
            input *= d;
            input[k] += 1.0 - d;
        }
        Self {
            a,
            b,
            c: input,
            intensity,
        }
    }

    /// States of the filter.
    pub fn states(&self) -> usize {
        self.b.len()
    }

    /// `G(iω)`.
    pub fn response(&self, omega: f64) -> Result<Complex64, LinalgError> {
        let n = self.states();
        let m = DMatrix::<Complex64>::identity(n, n) * Complex64::new(0.0, omega)
            - self.a.map(Complex64::from);
        let x =
            m.lu()
                .solve(&self.b.map(Complex64::from))
                .ok_or_else(|| LinalgError::Singular {
                    what: "iωI − A of the gust filter".into(),
                    context: format!("ω = {omega:?}"),
                })?;
        Ok(self.c.map(Complex64::from).dot(&x))
    }

    /// The one-sided spectrum the filter realizes, `(W/π)|G(iω)|²`.
    pub fn psd(&self, omega: f64) -> Result<f64, LinalgError> {
        Ok(self.intensity / std::f64::consts::PI * self.response(omega)?.norm_sqr())
    }

    /// The stationary covariance of the filter's state: `A X + X Aᵀ + b W bᵀ = 0`.
    pub fn covariance(&self) -> Result<DMatrix<f64>, LinalgError> {
        let rhs = -(&self.b * self.b.transpose()) * self.intensity;
        lyapunov(&self.a, &rhs).ok_or_else(|| LinalgError::Singular {
            what: "Lyapunov equation of the gust filter".into(),
            context: format!("{} states", self.states()),
        })
    }

    /// `samples` gust velocities at spacing `dt` from `seed`: exact samples of the stationary
    /// random process (module doc).
    pub fn realize(&self, dt: f64, samples: usize, seed: u64) -> Result<Vec<f64>, LinalgError> {
        let x_cov = self.covariance()?;
        let phi = (&self.a * dt).exp();
        let q = &x_cov - &phi * &x_cov * phi.transpose();
        let (l_x, l_q) = (sqrt_psd(&x_cov), sqrt_psd(&q));
        let mut rng = Normal::new(seed);
        let n = self.states();
        let mut z = DVector::zeros(n);
        let mut draw = |z: &mut DVector<f64>| z.iter_mut().for_each(|v| *v = rng.sample());
        draw(&mut z);
        let mut x = &l_x * &z;
        let mut next = DVector::zeros(n);
        let mut w = Vec::with_capacity(samples);
        for k in 0..samples {
            if k > 0 {
                draw(&mut z);
                next.gemv(1.0, &phi, &x, 0.0);
                next.gemv(1.0, &l_q, &z, 1.0);
                std::mem::swap(&mut x, &mut next);
            }
            w.push(self.c.dot(&x));
        }
        Ok(w)
    }
}

/// Solves `A X + X Aᵀ = R` by the Kronecker form (small matrices: a filter, a few states).
pub(crate) fn lyapunov(a: &DMatrix<f64>, r: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    // vec(A X + X Aᵀ) = (I ⊗ A + A ⊗ I) vec(X), column-major vec
    let k = DMatrix::from_fn(n * n, n * n, |row, col| {
        let (i, j) = (row % n, row / n);
        let (p, q) = (col % n, col / n);
        let mut v = 0.0;
        if j == q {
            v += a[(i, p)];
        }
        if i == p {
            v += a[(j, q)];
        }
        v
    });
    let x = k.lu().solve(&DVector::from_column_slice(r.as_slice()))?;
    let x = DMatrix::from_column_slice(n, n, x.as_slice());
    Some((&x + x.transpose()) * 0.5)
}

/// `L` with `L Lᵀ = S` for a symmetric positive semi-definite `S` (eigenvalues below zero from
/// round-off are taken as zero).
fn sqrt_psd(s: &DMatrix<f64>) -> DMatrix<f64> {
    let sym = (s + s.transpose()) * 0.5;
    let e = sym.symmetric_eigen();
    let mut v = e.eigenvectors;
    for (j, &l) in e.eigenvalues.iter().enumerate() {
        let r = l.max(0.0).sqrt();
        v.column_mut(j).scale_mut(r);
    }
    v
}

/// Standard normal numbers from xoshiro256++ (module doc).
#[derive(Debug, Clone)]
pub struct Normal {
    s: [u64; 4],
    spare: Option<f64>,
}

impl Normal {
    /// The generator of `seed` (SplitMix64 fills the state, as the xoshiro authors advise).
    pub fn new(seed: u64) -> Self {
        let mut x = seed;
        let mut next = || {
            x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Self {
            s: [next(), next(), next(), next()],
            spare: None,
        }
    }

    /// The next 64 random bits (xoshiro256++).
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in (0, 1]: the top 53 bits, never 0 (for the logarithm).
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal number (Box–Muller, both of each pair used).
    pub fn sample(&mut self) -> f64 {
        if let Some(v) = self.spare.take() {
            return v;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// Welch's estimate of the one-sided PSD of `x` (sampled at `dt`) per rad/s, so that it
/// integrates over ω to the variance: Hann-windowed segments of `segment` samples overlapping
/// by half, each with its mean removed. Returns `(ω, Φ)` for ω = 0 … π/dt and the number of
/// segments averaged; None when `x` is shorter than one segment or `segment < 2`.
///
/// ## References
/// - P. D. Welch, *The use of fast Fourier transform for the estimation of power spectra*,
///   IEEE Trans. Audio Electroacoust. 15 (1967) 70–73.
pub fn welch(x: &[f64], dt: f64, segment: usize) -> Option<(Vec<f64>, Vec<f64>, usize)> {
    if segment < 2 || x.len() < segment {
        return None;
    }
    let window: Vec<f64> = (0..segment)
        .map(|i| {
            let s = (std::f64::consts::PI * i as f64 / segment as f64).sin();
            s * s
        })
        .collect();
    let u: f64 = window.iter().map(|w| w * w).sum();
    let fft = realfft::RealFftPlanner::<f64>::new().plan_fft_forward(segment);
    let bins = segment / 2 + 1;
    let mut psd = vec![0.0; bins];
    let step = segment / 2;
    let mut count = 0;
    let mut buf = fft.make_input_vec();
    let mut spectrum = fft.make_output_vec();
    let mut start = 0;
    while start + segment <= x.len() {
        let seg = &x[start..start + segment];
        let mean = seg.iter().sum::<f64>() / segment as f64;
        for ((b, v), w) in buf.iter_mut().zip(seg).zip(&window) {
            *b = (v - mean) * w;
        }
        // the lengths are the planner's own: process cannot fail
        if fft.process(&mut buf, &mut spectrum).is_err() {
            return None;
        }
        for (p, b) in psd.iter_mut().zip(&spectrum) {
            *p += b.norm_sqr();
        }
        count += 1;
        start += step;
    }
    // two-sided per Hz: dt |X|²/U; one-sided doubles all but 0 and Nyquist; per rad/s ÷ 2π
    let scale = dt / (u * count as f64) / std::f64::consts::TAU;
    for (i, p) in psd.iter_mut().enumerate() {
        let one_sided = if i == 0 || (segment.is_multiple_of(2) && i == bins - 1) {
            1.0
        } else {
            2.0
        };
        *p *= scale * one_sided;
    }
    let d_omega = std::f64::consts::TAU / (segment as f64 * dt);
    let omega = (0..bins).map(|i| i as f64 * d_omega).collect();
    Some((omega, psd, count))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference output of xoshiro256++ for the state {1, 2, 3, 4} (the authors' C code:
    /// 41943041, 58720359, 3588806011781223, 3591011842654386).
    #[test]
    fn xoshiro_matches_the_reference_sequence() {
        let mut g = Normal {
            s: [1, 2, 3, 4],
            spare: None,
        };
        let got: Vec<u64> = (0..4).map(|_| g.next_u64()).collect();
        assert_eq!(
            got,
            [41943041, 58720359, 3588806011781223, 3591011842654386]
        );
    }

    /// Mean 0 and variance 1 of 10⁶ normals, within 5 standard errors (1/√n and √(2/n)).
    #[test]
    fn normals_have_unit_variance() {
        let mut g = Normal::new(7);
        let n = 1_000_000;
        let v: Vec<f64> = (0..n).map(|_| g.sample()).collect();
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let se = 1.0 / (n as f64).sqrt();
        assert!(mean.abs() < 5.0 * se, "mean {mean}");
        assert!((var - 1.0).abs() < 5.0 * 2f64.sqrt() * se, "variance {var}");
    }

    /// The filters' spectra: Dryden's exactly (to round-off: 1.3e-15 measured), von Kármán's
    /// within the stated approximation error over the stated band (1.57e-3 measured).
    #[test]
    fn filters_give_their_spectra() {
        let speed = 25.0;
        for spectrum in [
            Spectrum::Dryden {
                sigma: 1.5,
                scale_length: 762.0,
            },
            Spectrum::VonKarman {
                sigma: 1.5,
                scale_length: 762.0,
            },
        ] {
            let f = GustFilter::new(&spectrum, speed);
            let tau = 1.339 * 762.0 / speed;
            let mut worst: f64 = 0.0;
            for i in 0..=900 {
                let tw = 10f64.powf(-3.0 + 9.0 * i as f64 / 900.0);
                let w = tw / tau;
                let rel = f.psd(w).unwrap() / spectrum.phi(w, speed) - 1.0;
                worst = worst.max(rel.abs());
            }
            let bound = match spectrum {
                Spectrum::Dryden { .. } => 1e-14,
                Spectrum::VonKarman { .. } => VON_KARMAN_APPROX_ERROR,
            };
            println!(
                "measured {} filter spectrum error {worst:.3e}",
                spectrum.name()
            );
            assert!(worst < bound, "{}: {worst}", spectrum.name());
        }
    }

    /// The Lyapunov covariance gives the variance σ²: Dryden exactly (2e-16 measured), von
    /// Kármán within its approximation (−4.8e-4 measured: the ±0.16 % ripple integrated, and the
    /// tail above τω = 10⁶ that the approximation cuts off).
    #[test]
    fn filter_variance_is_sigma_squared() {
        for (spectrum, tol) in [
            (
                Spectrum::Dryden {
                    sigma: 2.0,
                    scale_length: 300.0,
                },
                2e-15,
            ),
            (
                Spectrum::VonKarman {
                    sigma: 2.0,
                    scale_length: 300.0,
                },
                1e-3,
            ),
        ] {
            let f = GustFilter::new(&spectrum, 40.0);
            let x = f.covariance().unwrap();
            let var = (f.c.transpose() * &x * &f.c)[(0, 0)];
            println!(
                "measured {} filter variance/σ² − 1 = {:.3e}",
                spectrum.name(),
                var / 4.0 - 1.0
            );
            assert!((var / 4.0 - 1.0).abs() < tol, "{}: {var}", spectrum.name());
        }
    }

    /// Welch of a white sequence of variance 1 at dt is flat at dt/π per rad/s (integrating to
    /// 1 over 0…π/dt), within 5 standard errors of the average over all bins.
    #[test]
    fn welch_of_white_noise_is_flat() {
        let mut g = Normal::new(3);
        let dt = 0.01;
        let x: Vec<f64> = (0..200_000).map(|_| g.sample()).collect();
        let (omega, psd, count) = welch(&x, dt, 256).unwrap();
        assert_eq!(omega.len(), 129);
        let inner = &psd[1..psd.len() - 1];
        let mean = inner.iter().sum::<f64>() / inner.len() as f64;
        let expected = dt / std::f64::consts::PI;
        // each bin averages `count` segments; the bins are nearly independent
        let se = expected / ((count * inner.len()) as f64).sqrt();
        assert!((mean - expected).abs() < 5.0 * se, "{mean} vs {expected}");
        assert!(welch(&x[..10], dt, 256).is_none());
    }
}
