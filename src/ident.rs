//! Identification of damped exponentials from a sampled response: the matrix-pencil method,
//! as flight flutter testing uses it to measure the damping of a mode from a free decay.
//!
//! A signal `y_k = Σ_i c_i z_i^k` (`z_i = e^{λ_i Δt}`) of M exponentials makes the Hankel
//! matrix `Y = [y_{j+l}]` (rows j = 0..N−L−1, columns l = 0..L) of rank M. With `Y = U Σ Vᴴ`
//! truncated to its M largest singular values, the rows of `V` without its last (`V₁`) and
//! first (`V₂`) entry span the same space shifted by one sample: the eigenvalues of `V₁⁺V₂`
//! are the `z_i`. Robust to noise and to exponentials of nearby rates (where a line through
//! the logarithm of the peaks is biased by the other terms).
//!
//! ## References
//! - Y. Hua, T. K. Sarkar, *Matrix pencil method for estimating parameters of exponentially
//!   damped/undamped sinusoids in noise*, IEEE Trans. ASSP 38 (1990) 814–824.
//! - T. K. Sarkar, O. Pereira, *Using the matrix pencil method to estimate the parameters of a
//!   sum of complex exponentials*, IEEE Antennas Propag. Mag. 37 (1995) 48–55.

use nalgebra::DMatrix;
use num_complex::Complex64;

/// Singular values below this fraction of the largest are noise: the model order is the number
/// above it (at most the order asked for). A simulated response carries round-off of ~1e-15 of
/// its size; a component below 1e-9 of it cannot be identified reliably anyway, and spurious
/// poles from the noise subspace land anywhere (near the mode's frequency too).
pub const SINGULAR_VALUE_RTOL: f64 = 1e-9;

/// Continuous-time poles `λ_i = ln(z_i)/Δt` of the dominant exponentials of `y` (samples Δt
/// apart; at most `order` of them, those whose singular values exceed
/// [`SINGULAR_VALUE_RTOL`] of the largest), by the matrix pencil with pencil parameter
/// L = N/3. Empty when the signal is too short (fewer than 3·order samples), zero or not finite.
///
/// ```
/// // y = e^{-0.1 t} cos(2t) + 0.5 e^{-0.3 t}: poles −0.1 ± 2i and −0.3.
/// let dt = 0.05;
/// let y: Vec<f64> = (0..400).map(|k| {
///     let t = k as f64 * dt;
///     (-0.1 * t).exp() * (2.0 * t).cos() + 0.5 * (-0.3 * t).exp()
/// }).collect();
/// let p = fluttersim::ident::matrix_pencil(&y, dt, 3);
/// assert!(p.iter().any(|l| (l.re + 0.1).abs() < 1e-9 && (l.im - 2.0).abs() < 1e-9));
/// assert!(p.iter().any(|l| (l.re + 0.3).abs() < 1e-9 && l.im.abs() < 1e-9));
/// ```
pub fn matrix_pencil(y: &[f64], dt: f64, order: usize) -> Vec<Complex64> {
    let n = y.len();
    if order == 0
        || n < 3 * order
        || !(dt.is_finite() && dt > 0.0)
        || y.iter().any(|v| !v.is_finite())
    {
        return Vec::new();
    }
    let scale = y.iter().map(|v| v.abs()).fold(0.0, f64::max);
    if scale <= 0.0 {
        return Vec::new();
    }
    let l = (n / 3).max(order);
    let rows = n - l;
    // faer's SVD: nalgebra's gives singular vectors of the small singular values that are
    // accurate only to ~1e-8, which V1⁺V2 amplifies into errors of several per cent in the
    // poles of two close modes (a regression test below).
    let h = faer::Mat::<f64>::from_fn(rows, l + 1, |j, c| y[j + c] / scale);
    let Ok(svd) = h.thin_svd() else {
        return Vec::new();
    };
    // faer sorts the singular values in decreasing order.
    let s = svd.S().column_vector();
    let top = s[0];
    let m = order
        .min(s.nrows())
        .min(
            (0..s.nrows())
                .filter(|&i| s[i] > SINGULAR_VALUE_RTOL * top)
                .count(),
        )
        .max(1);
    // V (L+1 × m): the right singular vectors kept.
    let vf = svd.V();
    let v = DMatrix::from_fn(l + 1, m, |r, c| vf[(r, c)]);
    let v1 = v.rows(0, l).into_owned();
    let v2 = v.rows(1, l).into_owned();
    // z = eig(V1⁺ V2) (m × m).
    let Ok(pinv) = v1.pseudo_inverse(1e-12) else {
        return Vec::new();
    };
    let a = pinv * v2;
    let Ok(z) = crate::linalg::eigenvalues_real(&a, || "the matrix pencil".into()) else {
        return Vec::new();
    };
    z.into_iter()
        .filter(|z| z.norm() > 0.0)
        .map(|z| z.ln() / dt)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two exponentials of nearly the same rate (the case that biases a line through the
    /// logarithm of the peaks): the pencil separates them.
    #[test]
    fn separates_a_mode_from_a_tail_of_the_same_rate() {
        let dt = 0.1;
        let y: Vec<f64> = (0..600)
            .map(|k| {
                let t = k as f64 * dt;
                (-0.060 * t).exp() * (0.65 * t + 0.3).cos() + 0.4 * (-0.065 * t).exp()
            })
            .collect();
        let p = matrix_pencil(&y, dt, 3);
        let mode = p
            .iter()
            .find(|l| (l.im - 0.65).abs() < 0.01)
            .expect("the oscillation");
        assert!((mode.re + 0.060).abs() < 1e-8, "{mode}");
    }

    #[test]
    fn degenerate_inputs_give_nothing() {
        assert!(matrix_pencil(&[1.0, 2.0], 0.1, 2).is_empty());
        assert!(matrix_pencil(&[0.0; 100], 0.1, 2).is_empty());
        assert!(matrix_pencil(&[f64::NAN; 100], 0.1, 2).is_empty());
        assert!(matrix_pencil(&[1.0; 100], 0.0, 2).is_empty());
    }

    /// The default wing's impulse response at 30 m/s, h over 0.32–1.08 s every 4 ms (the
    /// samples the growth measurement used): a growing mode 3 % in frequency from a decaying
    /// one a million times smaller. With nalgebra's SVD the pencil returned 6.621 + 37.83i for
    /// the growing mode, whose eigenvalue is 7.073959121549 + 39.114199417159i; with faer's it
    /// is within 1.6e-11 (measured; the bound is about 10x that).
    #[test]
    fn resolves_a_mode_beside_a_close_small_one() {
        const RTOL: f64 = 2e-10;
        let eigenvalue = Complex64::new(7.073959121549, 39.114199417159);
        let y: Vec<f64> = include_str!("../tests/data/pencil_wing_30ms.txt")
            .lines()
            .map(|l| l.parse().expect("a number per line"))
            .collect();
        let found = matrix_pencil(&y, 0.004, 12);
        let best = found
            .iter()
            .map(|l| (l - eigenvalue).norm() / eigenvalue.norm())
            .fold(f64::INFINITY, f64::min);
        assert!(best < RTOL, "{best:e} in {found:?}");
    }
}
