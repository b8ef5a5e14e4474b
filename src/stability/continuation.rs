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
//! the root nearest σ with one LU of T(σ) (n×n) and O(n²) per iteration: with `v` the shape
//! where T(σ) was factored (a fixed normalization vector),
//!
//! ```text
//! λ_{k+1}: vᴴ T(σ)⁻¹ T(λ) x_k = 0   (scalar Newton in λ),
//! x_{k+1} = x_k − T(σ)⁻¹ T(λ_{k+1}) x_k,   vᴴ x_{k+1} = 1.
//! ```
//!
//! `T(λ) x` is a combination of the fixed vectors `x, R₀x, R₁x, W_p x` with scalar weights in λ,
//! and `vᴴT(σ)⁻¹ = zᴴ` with `z = T(σ)⁻ᴴ v` solved once, so the scalar Newton costs a few dot
//! products; an iteration is one product of the stacked parts with x and one solve. The roots of
//! one speed run together ([`continue_roots`]): their T(σ) as one product of the stacked parts
//! with their weights, their products with the parts as one matrix product. For a 50-mode
//! model with 4 lags (300 states) all 50 roots of a step take 3.7 ms, two iterations each
//! (`examples/probe_sweep --kernel`, on a loaded machine), against 30–60 ms for a full
//! eigensolve.
//!
//! ## References
//! - A. Neumaier, *Residual inverse iteration for the nonlinear eigenvalue problem*, SIAM J.
//!   Numer. Anal. 22 (1985) 914–923.
//! - V. Mehrmann, H. Voss, *Nonlinear eigenvalue problems: a challenge for modern eigenvalue
//!   methods*, GAMM-Mitt. 27 (2004) 121–152.

use faer::Mat;
use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::error::StateSpaceError;
use crate::linalg::lu::ComplexLu;
use crate::statespace::{normalize_shape, Hysteretic, SpeedExpansion, StateSpace};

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
    /// Whether T was factored for it at this speed (false: a kept factorization served).
    pub factored: bool,
}

/// The parts of T(λ) for one state space.
pub struct TParts {
    n: usize,
    /// `[R₀; R₁; W₁; …]` stacked ((2 + P)n × n, real), for one real matrix product per
    /// iteration with the real and imaginary parts of x.
    stack: Mat<f64>,
    /// The same blocks, each n×n column-major as one column (n² × (2 + P)): T(σ) of many σ
    /// at once is one product of this with their weights.
    blocks: Mat<f64>,
    /// The time-domain poles p of the W_p.
    poles: Vec<f64>,
    scale: [f64; 3],
}

impl TParts {
    /// The parts of `ss`'s first block row.
    pub fn new(ss: &StateSpace) -> Self {
        let n = ss.dof();
        let a = ss.a();
        Self::from_parts(
            &a.view((0, 0), (n, n)).into_owned(),
            &a.view((0, n), (n, n)).into_owned(),
            ss.pole_groups(),
        )
    }

    /// The parts at `speed` from a sweep's [`SpeedExpansion`], O(n²) (no state space is
    /// assembled).
    pub fn from_expansion(
        e: &SpeedExpansion,
        speed: f64,
        hysteretic: Hysteretic,
    ) -> Result<Self, StateSpaceError> {
        let (r0, r1, poles) = e.parts(speed, hysteretic)?;
        Ok(Self::from_parts(&r0, &r1, &poles))
    }

    fn from_parts(r0: &DMatrix<f64>, r1: &DMatrix<f64>, poles: &[(f64, DMatrix<f64>)]) -> Self {
        let n = r0.nrows();
        let scale = [
            r0.norm(),
            r1.norm(),
            poles.iter().map(|p| p.1.norm()).sum::<f64>(),
        ];
        let blocks: Vec<&DMatrix<f64>> = [r0, r1]
            .into_iter()
            .chain(poles.iter().map(|p| &p.1))
            .collect();
        let stack = Mat::<f64>::from_fn(blocks.len() * n, n, |i, j| blocks[i / n][(i % n, j)]);
        let blocks = Mat::<f64>::from_fn(n * n, blocks.len(), |i, b| blocks[b].as_slice()[i]);
        Self {
            n,
            stack,
            blocks,
            poles: poles.iter().map(|p| p.0).collect(),
            scale,
        }
    }

    fn n(&self) -> usize {
        self.n
    }

    /// T(λ) (n × n).
    pub fn t(&self, l: Complex64) -> Mat<Complex64> {
        self.t_many(&[l])
            .pop()
            .unwrap_or_else(|| Mat::zeros(self.n, self.n))
    }

    /// T(λ) of every λ of `ls`: Σ_b w_b(λ) B_b for all of them as one real product of the
    /// stacked blocks with the weights' real and imaginary parts, then λ² on the diagonal.
    pub fn t_many(&self, ls: &[Complex64]) -> Vec<Mat<Complex64>> {
        let n = self.n;
        let nb = self.blocks.ncols();
        let mut w = Mat::<f64>::zeros(nb, 2 * ls.len());
        for (k, &l) in ls.iter().enumerate() {
            let (wk, _) = self.weights(l);
            for b in 0..nb {
                w[(b, 2 * k)] = wk[b + 1].re;
                w[(b, 2 * k + 1)] = wk[b + 1].im;
            }
        }
        let p = &self.blocks * &w;
        ls.iter()
            .enumerate()
            .map(|(k, &l)| {
                let (re, im) = (p.col(2 * k), p.col(2 * k + 1));
                let l2 = l * l;
                Mat::<Complex64>::from_fn(n, n, |i, j| {
                    let z = Complex64::new(re[j * n + i], im[j * n + i]);
                    if i == j {
                        z + l2
                    } else {
                        z
                    }
                })
            })
            .collect()
    }

    /// `g = zᴴT(λ)x` and `g' = zᴴT'(λ)x` from `zh = zᴴ[x, R₀x, R₁x, W_p x…]`.
    fn scalar(&self, l: Complex64, zh: &[Complex64]) -> (Complex64, Complex64) {
        let mut g = l * l * zh[0] - l * zh[1] - zh[2];
        let mut dg = 2.0 * l * zh[0] - zh[1];
        for (&p, &y) in self.poles.iter().zip(&zh[3..]) {
            g -= l / (l - p) * y;
            dg += p / ((l - p) * (l - p)) * y;
        }
        (g, dg)
    }

    /// The weights of `[x, R₀x, R₁x, W_p x…]` in T(λ)x and in T'(λ)x.
    fn weights(&self, l: Complex64) -> (Vec<Complex64>, Vec<Complex64>) {
        let one = Complex64::new(1.0, 0.0);
        let mut w = vec![l * l, -l, -one];
        let mut d = vec![2.0 * l, -one, Complex64::new(0.0, 0.0)];
        for &p in &self.poles {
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

fn finite(z: Complex64) -> bool {
    z.re.is_finite() && z.im.is_finite()
}

fn norm(x: &[Complex64]) -> f64 {
    x.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt()
}

/// A factorization of T(σ), kept by a sweep from one speed to the next
/// ([`continue_roots_keeping`]), with the normalization vector `v` of the iterations that use
/// it and `z = T(σ)⁻ᴴ v`: Neumaier's `v` is any fixed vector not orthogonal to the
/// eigenvector, so a kept factorization keeps its `v` (the shape where it was factored) and
/// its `z`, and a root continued on it costs no adjoint solve.
#[derive(Debug, Clone)]
pub struct Factor {
    lu: ComplexLu,
    /// The shift σ it was factored at.
    sigma: Complex64,
    v: Vec<Complex64>,
    z: Vec<Complex64>,
}

impl Factor {
    /// T(σ)'s factorization with the normalization `v`; None for a `v` of the wrong length or
    /// a singular T(σ) (σ on a root: z not finite).
    fn new(t: Mat<Complex64>, sigma: Complex64, v: &[Complex64]) -> Option<Self> {
        let lu = ComplexLu::new(t);
        if v.len() != lu.n() {
            return None;
        }
        let z = lu.solve_adjoint(v);
        if z.iter().any(|&c| !finite(c)) {
            return None; // T(σ) singular: σ sits on a root
        }
        Some(Self {
            lu,
            sigma,
            v: v.to_vec(),
            z,
        })
    }
}

/// A kept factorization's `v` must correlate with the start shape `x0` at least this well
/// (`|vᴴx0| ≥ KEPT_NORMALIZATION |v| |x0|`, the square root of a MAC of 0.25) for the
/// normalization `vᴴx = 1` to be well scaled; else the root starts afresh. The sweep refuses
/// a step whose shapes correlate below a MAC of 0.8 anyway.
const KEPT_NORMALIZATION: f64 = 0.5;

/// Iterations a root may take on a kept factorization before it is solved again with a fresh
/// one at its prediction (which then takes two): beyond four, the fresh start is cheaper (one
/// LU costs about as much as three iterations at n = 50).
pub const KEPT_ITERATIONS: usize = 4;
/// A kept factorization that needed more than this many iterations is dropped after the step
/// (the next step factors T at its prediction): it has drifted far enough from the root that
/// the residual inverse iteration contracts slowly.
pub const KEPT_REFRESH_AFTER: usize = 3;
/// A kept factorization is tried only while its shift is within this fraction of |λ| (at least
/// `floor`, the caller's) of the root's prediction: farther, the iteration would contract too
/// slowly to pay, or be drawn to another root.
pub const KEPT_REACH: f64 = 0.02;

/// Continues the root nearest `sigma` from the shape `x0` (the previous speed's): None if the
/// iteration does not converge in [`MAX_ITERATIONS`] or T(σ) is singular (σ on a root: the
/// prediction is then the root, but that is the caller's full solve's business).
///
/// The scalar equation of the module doc, `vᴴ T(σ)⁻¹ T(λ) x = 0`, is `zᴴ T(λ) x = 0` with
/// `z = T(σ)⁻ᴴ v` solved once: each iteration then costs one product with the stacked parts
/// and one solve with T(σ), instead of a solve per part.
pub fn continue_root(parts: &TParts, sigma: Complex64, x0: &[Complex64]) -> Option<Continued> {
    continue_roots(parts, &[(sigma, x0)]).pop().flatten()
}

/// [`continue_root`] for several roots of the same T at once (each from its `(σ, x0)`): the
/// iterations run in step, the products of every unconverged root's x with the stacked parts
/// as one matrix product; each root's iterates are those of [`continue_root`] alone.
pub fn continue_roots(
    parts: &TParts,
    starts: &[(Complex64, &[Complex64])],
) -> Vec<Option<Continued>> {
    let mut factors = vec![None; starts.len()];
    continue_roots_keeping(parts, starts, &mut factors, 0.0)
}

/// [`continue_roots`] reusing factorizations from an earlier speed: `factors[i]` is root i's
/// (None: none kept), replaced on return by the one to keep for the next speed.
///
/// A root with a kept factorization whose shift is within [`KEPT_REACH`] of its prediction
/// (or `floor`, absolute) starts at its prediction and iterates with the kept LU in place of
/// T(σ)'s: Neumaier's residual inverse iteration converges with any fixed preconditioner near
/// T(λ), linearly at a rate that grows with the preconditioner's distance, and its fixed point
/// is T(λ)x = 0 whatever the preconditioner, so a converged root meets the same test
/// ([`RESIDUAL_RTOL`], or λ settled to [`LAMBDA_RTOL`] with the shape to [`SHAPE_RTOL`]). A
/// root that has not converged in [`KEPT_ITERATIONS`] is solved again from its prediction
/// with T(σ) factored there (as [`continue_roots`]), and that factorization is kept.
pub fn continue_roots_keeping(
    parts: &TParts,
    starts: &[(Complex64, &[Complex64])],
    factors: &mut [Option<Factor>],
    floor: f64,
) -> Vec<Option<Continued>> {
    let count = starts.len();
    let mut out: Vec<Option<Continued>> = vec![None; count];
    // Kept factorizations near their roots' predictions.
    let mut kept: Vec<Option<Root>> = (0..count)
        .map(|i| {
            let f = factors[i].take()?;
            let (sigma, x0) = starts[i];
            let near = (f.sigma - sigma).norm() <= KEPT_REACH * sigma.norm().max(floor);
            (finite(sigma) && near)
                .then(|| Root::start(parts, f, sigma, x0, false))
                .flatten()
        })
        .collect();
    let any_kept = kept.iter().any(Option::is_some);
    if any_kept {
        for (i, (c, f)) in run(parts, &mut kept, KEPT_ITERATIONS)
            .into_iter()
            .enumerate()
        {
            if let Some(c) = c {
                if c.iterations <= KEPT_REFRESH_AFTER {
                    factors[i] = f;
                }
                out[i] = Some(c);
            }
        }
    }
    // The others: T(σ) factored at the prediction, every one of them at once.
    let fresh: Vec<usize> = (0..count).filter(|&i| out[i].is_none()).collect();
    if fresh.is_empty() {
        return out;
    }
    // A σ that is not finite gets a placeholder T and fails in `Root::start`.
    let sigmas: Vec<Complex64> = fresh
        .iter()
        .map(|&i| {
            let s = starts[i].0;
            if finite(s) {
                s
            } else {
                Complex64::new(0.0, 0.0)
            }
        })
        .collect();
    let mut roots: Vec<Option<Root>> = vec![None; count];
    for (&i, t) in fresh.iter().zip(parts.t_many(&sigmas)) {
        let (sigma, x0) = starts[i];
        if !finite(sigma) {
            continue;
        }
        roots[i] = Factor::new(t, sigma, x0).and_then(|f| Root::start(parts, f, sigma, x0, true));
    }
    for (i, (c, f)) in run(parts, &mut roots, MAX_ITERATIONS)
        .into_iter()
        .enumerate()
    {
        if let Some(mut c) = c {
            c.factored = true;
            factors[i] = f;
            out[i] = Some(c);
        }
    }
    out
}

/// Iterates every root of `roots` in step, at most `cap` iterations each: each root's result
/// (None: not started, broken down or not converged) and, when it converged, its factorization.
fn run(
    parts: &TParts,
    roots: &mut [Option<Root>],
    cap: usize,
) -> Vec<(Option<Continued>, Option<Factor>)> {
    let n = parts.n();
    let mut out: Vec<(Option<Continued>, Option<Factor>)> = vec![(None, None); roots.len()];
    for it in 1..=cap {
        let active: Vec<usize> = (0..roots.len()).filter(|&i| roots[i].is_some()).collect();
        if active.is_empty() {
            break;
        }
        // [Re x, Im x] of every active root, times the stack: (2 + P)n × 2·active.
        let xs = Mat::<f64>::from_fn(n, 2 * active.len(), |i, j| {
            let x = roots[active[j / 2]]
                .as_ref()
                .map_or(Complex64::new(0.0, 0.0), |r| r.x[i]);
            if j % 2 == 0 {
                x.re
            } else {
                x.im
            }
        });
        let y = &parts.stack * &xs;
        for (k, &i) in active.iter().enumerate() {
            let Some(root) = roots[i].as_mut() else {
                continue;
            };
            if let Some(done) = root.iterate(parts, &y, k, it, cap) {
                let factor = roots[i].take().map(|r| r.factor);
                out[i] = match done {
                    Some(c) => (Some(c), factor),
                    None => (None, None),
                };
            }
        }
    }
    out
}

/// `zᴴ[x, R₀x, R₁x, W_p x…]`: `x`, then the n-blocks of the products `yr + i yi`.
fn projections(z: &[Complex64], x: &[Complex64], yr: &[f64], yi: &[f64]) -> Vec<Complex64> {
    let n = x.len();
    std::iter::once(x.iter().zip(z).map(|(a, c)| a * c.conj()).sum())
        .chain(yr.chunks_exact(n).zip(yi.chunks_exact(n)).map(|(br, bi)| {
            br.iter()
                .zip(bi)
                .zip(z)
                .map(|((&r, &i), c)| Complex64::new(r, i) * c.conj())
                .sum()
        }))
        .collect()
}

/// `Σ_b w_b v_b` of the vectors `[x, R₀x, R₁x, W_p x…]` (as [`projections`]): T(λ)x for the
/// weights of λ.
fn combination(w: &[Complex64], x: &[Complex64], yr: &[f64], yi: &[f64]) -> Vec<Complex64> {
    let n = x.len();
    let mut out = vec![Complex64::new(0.0, 0.0); n];
    for (a, v) in out.iter_mut().zip(x) {
        *a += w[0] * v;
    }
    for ((br, bi), wb) in yr.chunks_exact(n).zip(yi.chunks_exact(n)).zip(&w[1..]) {
        for ((a, &r), &i) in out.iter_mut().zip(br).zip(bi) {
            *a += wb * Complex64::new(r, i);
        }
    }
    out
}

/// One root's residual inverse iteration (its `v` and `z` are its factor's).
#[derive(Clone)]
struct Root {
    factor: Factor,
    x: Vec<Complex64>,
    lambda: Complex64,
    shape_change: f64,
}

impl Root {
    /// The iteration from λ = `sigma` and the shape `x0` with `factor` (T(σ)'s LU, or one
    /// kept from an earlier speed, with its v and z = F⁻ᴴ v): x = x0/(vᴴx0), which is x0/|x0|²
    /// for a `fresh` factor (v = x0). None for a start of the wrong length, a σ not finite, or
    /// a kept v that hardly correlates with x0 ([`KEPT_NORMALIZATION`]).
    fn start(
        parts: &TParts,
        factor: Factor,
        sigma: Complex64,
        x0: &[Complex64],
        fresh: bool,
    ) -> Option<Self> {
        let n = parts.n();
        if x0.len() != n || factor.lu.n() != n || factor.v.len() != n || !finite(sigma) {
            return None;
        }
        let x = if fresh {
            let vn = norm(x0).powi(2);
            if vn <= 0.0 {
                return None;
            }
            x0.iter().map(|c| c / vn).collect() // vᴴx = 1
        } else {
            let s: Complex64 = factor.v.iter().zip(x0).map(|(a, b)| a.conj() * b).sum();
            if !finite(s) || s.norm() < KEPT_NORMALIZATION * norm(&factor.v) * norm(x0) {
                return None;
            }
            x0.iter().map(|c| c / s).collect() // vᴴx = 1
        };
        Some(Self {
            factor,
            x,
            lambda: sigma,
            shape_change: f64::INFINITY,
        })
    }

    /// Iteration `it` (of `cap`) with `y` (this root's products in columns 2k, 2k+1): Some
    /// when finished (converged, or None when it broke down or reached the cap).
    fn iterate(
        &mut self,
        parts: &TParts,
        y: &Mat<f64>,
        k: usize,
        it: usize,
        cap: usize,
    ) -> Option<Option<Continued>> {
        let n = parts.n();
        // The fixed vectors [x, R₀x, R₁x, W_p x…]: x, then the blocks of y's columns.
        let (yr, yi) = (y.col_as_slice(2 * k), y.col_as_slice(2 * k + 1));
        let zh = projections(&self.factor.z, &self.x, yr, yi);
        let previous = self.lambda;
        // Scalar Newton on g(λ) = zᴴ T(λ) x.
        for _ in 0..NEWTON_STEPS {
            let (g, dg) = parts.scalar(self.lambda, &zh);
            if dg.norm() == 0.0 || !finite(g) {
                return Some(None);
            }
            let step = g / dg;
            self.lambda -= step;
            if step.norm() <= 1e-15 * self.lambda.norm().max(f64::MIN_POSITIVE) {
                break;
            }
        }
        let lambda = self.lambda;
        // Residual T(λ)x of the current x at the new λ; converged when it is round-off, or when
        // λ has settled and the shape no longer changes (the residual of a model whose modes
        // span four decades of frequency bottoms out above the strict bound).
        let (w, _) = parts.weights(lambda);
        let residual = combination(&w, &self.x, yr, yi);
        let settled = it > 1 && (lambda - previous).norm() <= LAMBDA_RTOL * lambda.norm();
        let xn = norm(&self.x);
        if norm(&residual) <= RESIDUAL_RTOL * parts.size(lambda) * xn
            || (settled && self.shape_change <= SHAPE_RTOL)
        {
            return Some(Some(Continued {
                lambda,
                shape: normalize_shape(self.x.clone(), n),
                iterations: it,
                factored: false,
            }));
        }
        // x ← x − F⁻¹ T(λ) x, vᴴx = 1.
        let u = self.factor.lu.solve(&residual);
        if u.iter().any(|&c| !finite(c)) {
            return Some(None);
        }
        self.shape_change = norm(&u) / xn;
        for (a, b) in self.x.iter_mut().zip(&u) {
            *a -= b;
        }
        let s: Complex64 = self
            .factor
            .v
            .iter()
            .zip(&self.x)
            .map(|(a, b)| a.conj() * b)
            .sum();
        if s.norm() == 0.0 || !s.re.is_finite() {
            return Some(None);
        }
        for a in &mut self.x {
            *a /= s;
        }
        (it == cap).then_some(None)
    }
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
