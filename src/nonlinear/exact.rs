//! Piecewise-linear nonlinearities propagated exactly, region by region.
//!
//! A region is one segment per nonlinearity. There the system is affine,
//! `ẋ = A_r x + γ_r` with `A_r = A + Σ b_i (k_i − s_i) c_iᵀ` and `γ_r = −Σ b_i o_i` (segment
//! `g = s y + o`), and `x(τ) = Φ x + Γ` from the exponential of `[[A_r, γ_r], [0, 0]] τ`
//! (cached per region for the full output step). A step that ends in another region is split
//! at the first crossing: for each coordinate that changed segment, the time it meets the
//! breakpoint next to its old segment is found by Newton's iteration on the exact propagator
//! (the derivative `c·(A_r x + γ_r)`), safeguarded by bisection within the bracket `[0, h]`,
//! to [`SWITCH_RTOL`] of the step; the earliest is taken. A pair of crossings that leaves and
//! re-enters a segment within one output step (a graze shorter than the step) is not seen.
//!
//! With an input ([`Forcing`]) the state is augmented with its generator's, `[x; z]`, and the
//! region's matrix with `b_w hᵀ` and `G`: still affine and time-invariant between the
//! generator's resets, which split a step where they fall inside it.

use std::collections::HashMap;

use nalgebra::{DMatrix, DVector};

use super::forcing::{Forcing, RESET_SNAP};
use super::{
    invalid, Feedback, NonlinearError, NonlinearRun, RunStop, Segments, Switch,
    MAX_SWITCHES_PER_STEP, SWITCH_RTOL,
};
use crate::statespace::StateSpace;

/// Newton iterations before a crossing search gives up (it converges in about five; each
/// failure to improve falls back on bisection, which needs 45 for 1e-13).
const MAX_CROSSING_ITERATIONS: usize = 200;

struct Regions<'a> {
    a: &'a DMatrix<f64>,
    forcing: Option<&'a Forcing>,
    feedbacks: &'a [Feedback],
    segments: &'a [Segments],
    dt: f64,
    cache: HashMap<Vec<usize>, (DMatrix<f64>, DVector<f64>)>,
    work: u64,
}

impl Regions<'_> {
    /// The region's affine system over the augmented state `[x; z]`.
    fn system(&self, r: &[usize]) -> (DMatrix<f64>, DVector<f64>) {
        let n = self.a.nrows();
        let m = self.forcing.map_or(0, |f| f.signal.order());
        let mut a = DMatrix::zeros(n + m, n + m);
        let mut g = DVector::zeros(n + m);
        {
            let mut ax = a.view_mut((0, 0), (n, n));
            ax.copy_from(self.a);
            let mut gx = g.rows_mut(0, n);
            for ((f, s), &j) in self.feedbacks.iter().zip(self.segments).zip(r) {
                let gain = f.nonlinearity.stiffness - s.slope[j];
                if gain != 0.0 {
                    ax.ger(gain, &f.b, &f.c, 1.0);
                }
                gx.axpy(-s.intercept[j], &f.b, 1.0);
            }
        }
        if let Some(f) = self.forcing {
            a.view_mut((0, n), (n, m))
                .copy_from(&(&f.column * f.signal.h.transpose()));
            a.view_mut((n, n), (m, m)).copy_from(&f.signal.g);
        }
        (a, g)
    }

    fn propagator(&mut self, r: &[usize], tau: f64) -> (DMatrix<f64>, DVector<f64>) {
        let (a, g) = self.system(r);
        let n = a.nrows();
        let mut big = DMatrix::<f64>::zeros(n + 1, n + 1);
        big.view_mut((0, 0), (n, n)).copy_from(&(a * tau));
        big.view_mut((0, n), (n, 1)).copy_from(&(g * tau));
        let e = big.exp();
        self.work += 1;
        (
            e.view((0, 0), (n, n)).into_owned(),
            e.view((0, n), (n, 1)).column(0).into_owned(),
        )
    }

    /// `x(τ)`; `full` marks a whole output step (`τ` = dt), whose propagator is cached.
    fn propagate(&mut self, r: &[usize], x: &DVector<f64>, tau: f64, full: bool) -> DVector<f64> {
        if full {
            if !self.cache.contains_key(r) {
                let p = self.propagator(r, tau);
                self.cache.insert(r.to_vec(), p);
            }
            let (phi, gamma) = &self.cache[r];
            return phi * x + gamma;
        }
        let (phi, gamma) = self.propagator(r, tau);
        phi * x + gamma
    }

    fn region(&self, x: &DVector<f64>) -> Vec<usize> {
        self.feedbacks
            .iter()
            .zip(self.segments)
            .map(|(f, s)| s.segment(coordinate(f, x)))
            .collect()
    }

    /// The time in `[0, h]` at which coordinate `i`, leaving segment `r[i]` towards `to`,
    /// meets the breakpoint between them.
    fn crossing(
        &mut self,
        r: &[usize],
        x: &DVector<f64>,
        (h, full): (f64, bool),
        i: usize,
        up: bool,
    ) -> f64 {
        let seg = &self.segments[i];
        let boundary = if up {
            seg.breakpoints[r[i]]
        } else {
            seg.breakpoints[r[i] - 1]
        };
        let f = &self.feedbacks[i];
        // Inside the old segment g < 0 (signed towards the new one).
        let sign = if up { 1.0 } else { -1.0 };
        let g_of = |x: &DVector<f64>| sign * (coordinate(f, x) - boundary);
        let g0 = g_of(x);
        if g0 >= 0.0 {
            return 0.0;
        }
        let end = self.propagate(r, x, h, full);
        let gh = g_of(&end);
        let (a, gamma) = self.system(r);
        let (mut lo, mut hi) = (0.0, h);
        let (mut glo, mut ghi) = (g0, gh.max(f64::MIN_POSITIVE));
        let tol = SWITCH_RTOL * self.dt;
        let mut tau = lo - glo * (hi - lo) / (ghi - glo);
        for _ in 0..MAX_CROSSING_ITERATIONS {
            let xt = self.propagate(r, x, tau, false);
            let gt = g_of(&xt);
            if gt < 0.0 {
                lo = tau;
                glo = gt;
            } else {
                hi = tau;
                ghi = gt;
            }
            if gt == 0.0 {
                return tau;
            }
            let slope = sign * f.c.dot(&(&a * &xt + &gamma).rows(0, f.c.len()));
            let mut next = tau - gt / slope;
            if !(next > lo && next < hi) {
                next = 0.5 * (lo + hi);
            }
            if (next - tau).abs() <= tol || hi - lo <= tol {
                return next.clamp(lo, hi);
            }
            tau = next;
        }
        let _ = (glo, ghi);
        hi
    }
}

/// The coordinate of `f` in an (augmented) state.
fn coordinate(f: &Feedback, x: &DVector<f64>) -> f64 {
    f.c.dot(&x.rows(0, f.c.len()))
}

/// The region-by-region run of [`super::integrate_forced`].
#[allow(clippy::too_many_arguments)]
pub(super) fn run(
    ss: &StateSpace,
    feedbacks: &[Feedback],
    segments: &[Segments],
    forcing: Option<&Forcing>,
    x0: &DVector<f64>,
    steps: usize,
    dt: f64,
    bounds: &[f64],
) -> Result<NonlinearRun, NonlinearError> {
    let n = ss.states();
    let mut regions = Regions {
        a: ss.a(),
        forcing,
        feedbacks,
        segments,
        dt,
        cache: HashMap::new(),
        work: 0,
    };
    // The augmented state [x; z] with a forcing.
    let (mut run, mut x) = NonlinearRun::start(x0, "exact", forcing);
    let mut r = regions.region(&x);
    let snap = RESET_SNAP * dt;
    for step in 1..=steps {
        let t_start = (step - 1) as f64 * dt;
        let t_end = step as f64 * dt;
        let mut t = t_start;
        // The resets inside the step split it; one within `snap` of its end is at the end.
        let inside: Vec<usize> = forcing.map_or_else(Vec::new, |f| {
            f.signal.resets_in(t_start + snap, t_end - snap).collect()
        });
        for &i in &inside {
            let f = forcing.map(|f| &f.signal.resets[i]);
            let Some((t_r, z)) = f else { break };
            advance(&mut regions, &mut r, &mut x, (t, *t_r), false, &mut run)?;
            t = *t_r;
            x.rows_mut(n, z.len()).copy_from(z);
            r = regions.region(&x);
        }
        advance(
            &mut regions,
            &mut r,
            &mut x,
            (t, t_end),
            inside.is_empty(),
            &mut run,
        )?;
        if let Some(f) = forcing {
            if let Some(last) = f.signal.resets_in(t_end - snap, t_end + snap).last() {
                let z = &f.signal.resets[last].1;
                x.rows_mut(n, z.len()).copy_from(z);
                r = regions.region(&x);
            }
            run.input.push(f.signal.h.dot(&x.rows(n, f.signal.order())));
        }
        run.t.push(t_end);
        let state = x.rows(0, n).into_owned();
        let stop = diverged(feedbacks, bounds, &state, t_end);
        run.states.push(state);
        if let Some(t_s) = stop {
            run.stop = RunStop::Diverged { t_s };
            break;
        }
    }
    run.work = regions.work;
    Ok(run)
}

/// Propagates `x` (in region `r`) from `t0` to `t1`, splitting at every switch; `full` marks
/// a whole output step, whose propagator is cached.
fn advance(
    regions: &mut Regions,
    r: &mut Vec<usize>,
    x: &mut DVector<f64>,
    (t0, t1): (f64, f64),
    full: bool,
    run: &mut NonlinearRun,
) -> Result<(), NonlinearError> {
    let mut t = t0;
    let mut full = full;
    for _ in 0..MAX_SWITCHES_PER_STEP {
        let h = if full { regions.dt } else { t1 - t };
        let next = regions.propagate(r, x, h, full);
        let r_next = regions.region(&next);
        if r_next == *r {
            *x = next;
            return Ok(());
        }
        // The earliest crossing of the coordinates that changed segment.
        let mut first: Option<(f64, usize, bool)> = None;
        for i in 0..r.len() {
            if r_next[i] == r[i] {
                continue;
            }
            let up = r_next[i] > r[i];
            let tau = regions.crossing(r, x, (h, full), i, up);
            if first.is_none_or(|(t0, _, _)| tau < t0) {
                first = Some((tau, i, up));
            }
        }
        let Some((tau, i, up)) = first else {
            unreachable!("a changed region has a changed coordinate")
        };
        *x = regions.propagate(r, x, tau, false);
        t += tau;
        full = false;
        r[i] = if up { r[i] + 1 } else { r[i] - 1 };
        run.switches.push(Switch {
            t_s: t,
            nonlinearity: i,
            y: coordinate(&regions.feedbacks[i], x),
            segment: r[i],
        });
    }
    Err(invalid(
        "dt",
        regions.dt.to_string(),
        format!(
            "a step with at most {MAX_SWITCHES_PER_STEP} switches (a coordinate \
             chatters at a breakpoint near t = {t}: use a smaller dt)"
        ),
    ))
}

/// `Some(t)` when a coordinate of `x` is past its bound or not finite.
pub(super) fn diverged(
    feedbacks: &[Feedback],
    bounds: &[f64],
    x: &DVector<f64>,
    t: f64,
) -> Option<f64> {
    feedbacks
        .iter()
        .zip(bounds)
        .any(|(f, b)| {
            let y = f.y(x).abs();
            y.is_nan() || y > *b
        })
        .then_some(t)
}
