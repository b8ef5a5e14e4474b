//! Continuation of one structural eigenvalue of the state space on its n×n rational
//! eigenproblem, for large models.
//!
//! The structural eigenvalues λ of `A` (states `[q̇, q, x_a]`) are the roots of
//!
//! ```text
//! T(λ) q = [λ²I − λR₀ − R₁ − Σ_p λ/(λ − p) W_p] q = 0,
//! ```
//!
//! the aerodynamic states eliminated ([`StateSpace::t_matrix`]). From a prediction σ (the
//! previous speed's λ extrapolated) the residual inverse iteration (Neumaier 1985) converges to
//! the root nearest σ with one LU of T(σ) (n×n) and O(n²) per iteration: with `v` the previous
//! shape,
//!
//! ```text
//! λ_{k+1}: vᴴ T(σ)⁻¹ T(λ) x_k = 0   (scalar Newton in λ),
//! x_{k+1} = x_k − T(σ)⁻¹ T(λ_{k+1}) x_k,   vᴴ x_{k+1} = 1.
//! ```
//!
//! `T(λ) x` is a combination of the fixed vectors `x, R₀x, R₁x, W_p x` with scalar weights in λ,
//! so the scalar Newton costs nothing once those are solved with T(σ). For a 50-mode model with 4
//! lags (300 states) that is ~0.2 ms per root against ~40 ms for all 300 eigenvalues.
//!
//! ## References
//! - A. Neumaier, *Residual inverse iteration for the nonlinear eigenvalue problem*, SIAM J.
//!   Numer. Anal. 22 (1985) 914–923.
//! - V. Mehrmann, H. Voss, *Nonlinear eigenvalue problems: a challenge for modern eigenvalue
//!   methods*, GAMM-Mitt. 27 (2004) 121–152.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use crate::statespace::{normalize_shape, StateSpace};

/// Convergence: `‖T(λ)x‖ <= RESIDUAL_RTOL · (|λ|²+‖R₀‖|λ|+‖R₁‖+Σ‖W_p‖) ‖x‖`, a relative
/// backward error a few hundred ulps above round-off.
pub const RESIDUAL_RTOL: f64 = 1e-13;
/// Convergence by settling: λ changed by less than this (relative) in the last iteration …
pub const LAMBDA_RTOL: f64 = 1e-13;
/// … and the shape by less than this: the shape only feeds the modal assurance criterion (which
/// a change of 1e-2 moves by 1e-4), and the shape of a mode near the top of a spectrum spanning
/// three decades (Goland with 50 modes: 85 000 rad/s against 46) wobbles by up to 3e-4 from one
/// iteration to the next once λ has settled to its last digit.
pub const SHAPE_RTOL: f64 = 1e-2;
/// Outer iterations before giving up (the caller then solves the full eigenproblem).
pub const MAX_ITERATIONS: usize = 40;
/// Scalar Newton steps in λ per outer iteration.
const NEWTON_STEPS: usize = 8;

/// A converged root.
#[derive(Debug, Clone, PartialEq)]
pub struct Continued {
    pub lambda: Complex64,
    /// Unit shape, largest entry real and positive.
    pub shape: Vec<Complex64>,
    pub iterations: usize,
}

/// The parts of T(λ) for one state space.
pub struct TParts {
    r0: DMatrix<Complex64>,
    r1: DMatrix<Complex64>,
    poles: Vec<(Complex64, DMatrix<Complex64>)>,
    scale: [f64; 3],
    /// `[R₀; R₁; W₁; …]` stacked ((2 + P)n × n) in faer, for one matrix-vector product per
    /// iteration (faer's is several times nalgebra's generic one for complex numbers).
    stack: faer::Mat<Complex64>,
}

impl TParts {
    pub fn new(ss: &StateSpace) -> Self {
        let n = ss.dof();
        let a = ss.a();
        let c = |m: DMatrix<f64>| m.map(|v| Complex64::new(v, 0.0));
        let r0 = c(a.view((0, 0), (n, n)).into_owned());
        let r1 = c(a.view((0, n), (n, n)).into_owned());
        let poles: Vec<(Complex64, DMatrix<Complex64>)> = ss
            .pole_groups()
            .iter()
            .map(|(p, w)| (Complex64::new(*p, 0.0), c(w.clone())))
            .collect();
        let scale = [
            r0.norm(),
            r1.norm(),
            poles.iter().map(|p| p.1.norm()).sum::<f64>(),
        ];
        let blocks: Vec<&DMatrix<Complex64>> = [&r0, &r1]
            .into_iter()
            .chain(poles.iter().map(|p| &p.1))
            .collect();
        let stack =
            faer::Mat::<Complex64>::from_fn(blocks.len() * n, n, |i, j| blocks[i / n][(i % n, j)]);
        Self {
            r0,
            r1,
            poles,
            scale,
            stack,
        }
    }

    fn n(&self) -> usize {
        self.r0.nrows()
    }

    /// T(λ) (n × n), accumulated in place.
    pub fn t(&self, l: Complex64) -> DMatrix<Complex64> {
        let n = self.n();
        let mut t = self.r1.clone();
        for (a, r) in t.as_mut_slice().iter_mut().zip(self.r0.as_slice()) {
            *a = -*a - l * r;
        }
        for (p, w) in &self.poles {
            let f = l / (l - p);
            for (a, x) in t.as_mut_slice().iter_mut().zip(w.as_slice()) {
                *a -= f * x;
            }
        }
        for i in 0..n {
            t[(i, i)] += l * l;
        }
        t
    }

    /// The weights of `[x, R₀x, R₁x, W_p x…]` in T(λ)x and in T'(λ)x.
    fn weights(&self, l: Complex64) -> (Vec<Complex64>, Vec<Complex64>) {
        let one = Complex64::new(1.0, 0.0);
        let mut w = vec![l * l, -l, -one];
        let mut d = vec![2.0 * l, -one, Complex64::new(0.0, 0.0)];
        for (p, _) in &self.poles {
            w.push(-(l / (l - p)));
            d.push(p / ((l - p) * (l - p)));
        }
        (w, d)
    }

    /// The size of T(λ) for the convergence test.
    fn size(&self, l: Complex64) -> f64 {
        l.norm_sqr() + self.scale[0] * l.norm() + self.scale[1] + self.scale[2]
    }
}

/// Continues the root nearest `sigma` from the shape `x0` (the previous speed's): None if the
/// iteration does not converge in [`MAX_ITERATIONS`] or T(σ) is singular (σ on a root: the
/// prediction is then the root, but that is the caller's full solve's business).
pub fn continue_root(parts: &TParts, sigma: Complex64, x0: &[Complex64]) -> Option<Continued> {
    let n = parts.n();
    if x0.len() != n || !(sigma.re.is_finite() && sigma.im.is_finite()) {
        return None;
    }
    // T(σ) in faer (its LU is 2.4× nalgebra's at n = 50), factored once.
    let t = parts.t(sigma);
    let lu = faer::Mat::<Complex64>::from_fn(n, n, |i, j| t[(i, j)]).partial_piv_lu();
    let v = DVector::from_column_slice(x0);
    let vn = v.norm_squared();
    if vn <= 0.0 {
        return None;
    }
    let mut x = v.clone() / Complex64::new(vn, 0.0); // vᴴx = 1
    let mut lambda = sigma;
    let mut shape_change = f64::INFINITY;
    for it in 1..=MAX_ITERATIONS {
        let previous = lambda;
        // The fixed vectors [x, R₀x, R₁x, W_p x…] (one product with the stack) and their
        // solves with T(σ), all right-hand sides at once.
        let xf = faer::Mat::<Complex64>::from_fn(n, 1, |i, _| x[i]);
        let y = &parts.stack * &xf;
        let blocks = 1 + y.nrows() / n;
        let rhs = faer::Mat::<Complex64>::from_fn(n, blocks, |i, j| {
            if j == 0 {
                x[i]
            } else {
                y[((j - 1) * n + i, 0)]
            }
        });
        let vecs: Vec<DVector<Complex64>> = (0..blocks)
            .map(|j| DVector::from_fn(n, |i, _| rhs[(i, j)]))
            .collect();
        let sol = faer::linalg::solvers::Solve::solve(&lu, &rhs);
        let solved: Vec<DVector<Complex64>> = (0..vecs.len())
            .map(|j| DVector::from_fn(n, |i, _| sol[(i, j)]))
            .collect();
        if solved
            .iter()
            .any(|y| y.iter().any(|z| !(z.re.is_finite() && z.im.is_finite())))
        {
            return None; // T(σ) singular: σ sits on a root
        }
        let vh: Vec<Complex64> = solved.iter().map(|y| v.dotc(y)).collect();
        // Scalar Newton on g(λ) = vᴴ T(σ)⁻¹ T(λ) x.
        for _ in 0..NEWTON_STEPS {
            let (w, d) = parts.weights(lambda);
            let g: Complex64 = w.iter().zip(&vh).map(|(a, b)| a * b).sum();
            let dg: Complex64 = d.iter().zip(&vh).map(|(a, b)| a * b).sum();
            if dg.norm() == 0.0 || !(g.re.is_finite() && g.im.is_finite()) {
                return None;
            }
            let step = g / dg;
            lambda -= step;
            if step.norm() <= 1e-15 * lambda.norm().max(f64::MIN_POSITIVE) {
                break;
            }
        }
        // Residual of the current x at the new λ; converged when it is round-off, or when λ has
        // settled and the shape no longer changes (the residual of a model whose modes span
        // four decades of frequency bottoms out above the strict bound).
        let (w, _) = parts.weights(lambda);
        let residual: DVector<Complex64> = vecs
            .iter()
            .zip(&w)
            .fold(DVector::zeros(n), |acc, (b, c)| acc + b * *c);
        let settled = it > 1 && (lambda - previous).norm() <= LAMBDA_RTOL * lambda.norm();
        if residual.norm() <= RESIDUAL_RTOL * parts.size(lambda) * x.norm()
            || (settled && shape_change <= SHAPE_RTOL)
        {
            return Some(Continued {
                lambda,
                shape: normalize_shape(x.iter().copied().collect(), n),
                iterations: it,
            });
        }
        let u: DVector<Complex64> = solved
            .iter()
            .zip(&w)
            .fold(DVector::zeros(n), |acc, (b, c)| acc + b * *c);
        shape_change = u.norm() / x.norm();
        x -= u;
        let s = v.dotc(&x);
        if s.norm() == 0.0 || !s.re.is_finite() {
            return None;
        }
        x /= s;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a state space whose eigenvalues are known (any: computed by Schur), the continuation
    /// from a nearby σ lands on the eigenvalue nearest it, to round-off.
    #[test]
    fn converges_to_an_eigenvalue_of_the_state_space() {
        // A 2-DOF section state space with 4 lags.
        let m = crate::Model::from_path(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/models/wind_tunnel_wing.json"
        ))
        .unwrap();
        let fit = m.fit_rfa().unwrap();
        let ss = StateSpace::assemble(
            m.system(),
            &fit.realization,
            None,
            20.0,
            crate::statespace::Hysteretic::Omit,
        )
        .unwrap();
        let eig = crate::linalg::eigenvalues_real(ss.a(), String::new).unwrap();
        let parts = TParts::new(&ss);
        for target in eig.iter().filter(|z| z.im > 1.0) {
            let sigma = target * Complex64::new(1.01, 0.005);
            let x0 = ss.mode_shape(sigma);
            let c = continue_root(&parts, sigma, &x0).expect("converges");
            assert!(
                (c.lambda - target).norm() < 1e-10 * target.norm(),
                "{} vs {target}",
                c.lambda
            );
            assert!(c.iterations <= 12, "{} iterations", c.iterations);
        }
        // A shape of another length, or a σ that is not finite, is no start (each alone).
        let target = eig.iter().find(|z| z.im > 1.0).unwrap();
        let sigma = target * Complex64::new(1.01, 0.005);
        let x0 = ss.mode_shape(sigma);
        assert!(continue_root(&parts, sigma, &x0[1..]).is_none());
        let nan = Complex64::new(f64::NAN, sigma.im);
        assert!(continue_root(&parts, nan, &x0).is_none());
    }
}
