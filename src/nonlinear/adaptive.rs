//! Smooth nonlinearities: `ẋ = A x + Σ b φ(c x)` by Dormand–Prince 5(4) with error control
//! (ode_solvers' `Dopri5`), restarted at every output sample so that each recorded state is
//! a step end (its dense output is far less accurate, docs/../STYLE pitfalls). The absolute
//! tolerance is the relative one times the largest of the initial state and the laws' scales.

use nalgebra::DVector;

use super::exact::diverged;
use super::{invalid, Feedback, NonlinearError, NonlinearRun, RunStop};
use crate::statespace::StateSpace;

/// Steps within one output interval before the integrator gives up (a stiff or exploding
/// response).
const MAX_STEPS_PER_SAMPLE: u32 = 100_000;

struct Rhs<'a> {
    ss: &'a StateSpace,
    feedbacks: &'a [Feedback],
}

impl ode_solvers::System<f64, DVector<f64>> for Rhs<'_> {
    fn system(&self, _t: f64, x: &DVector<f64>, dx: &mut DVector<f64>) {
        dx.gemv(1.0, self.ss.a(), x, 0.0);
        for f in self.feedbacks {
            dx.axpy(f.nonlinearity.feedback(f.y(x)), &f.b, 1.0);
        }
    }
}

/// The adaptive run of [`super::integrate`].
pub(super) fn run(
    ss: &StateSpace,
    feedbacks: &[Feedback],
    x0: &DVector<f64>,
    steps: usize,
    dt: f64,
    rtol: f64,
    bounds: &[f64],
) -> Result<NonlinearRun, NonlinearError> {
    let scale = feedbacks
        .iter()
        .filter_map(|f| f.nonlinearity.law.scale())
        .fold(x0.amax(), f64::max)
        .max(f64::MIN_POSITIVE);
    let atol = rtol * scale;
    let mut run = NonlinearRun {
        t: vec![0.0],
        states: vec![x0.clone()],
        switches: vec![],
        method: "dopri5",
        stop: RunStop::Completed,
        work: 0,
    };
    let mut x = x0.clone();
    for step in 1..=steps {
        let (t0, t1) = ((step - 1) as f64 * dt, step as f64 * dt);
        let mut solver = ode_solvers::Dopri5::from_param(
            Rhs { ss, feedbacks },
            t0,
            t1,
            dt,
            x.clone(),
            rtol,
            atol,
            0.9,
            0.04,
            0.2,
            10.0,
            dt,
            dt,
            MAX_STEPS_PER_SAMPLE,
            1000,
            ode_solvers::dop_shared::OutputType::Sparse,
        );
        let stats = solver.integrate().map_err(|e| {
            invalid(
                "dt",
                dt.to_string(),
                format!("an interval the adaptive integrator can cross ({e:?} at t = {t0} s)"),
            )
        })?;
        run.work += u64::from(stats.num_eval);
        x = solver
            .y_out()
            .last()
            .cloned()
            .ok_or_else(|| invalid("dt", dt.to_string(), "an interval with a step"))?;
        run.t.push(t1);
        run.states.push(x.clone());
        if let Some(t_s) = diverged(feedbacks, bounds, &x, t1) {
            run.stop = RunStop::Diverged { t_s };
            break;
        }
    }
    Ok(run)
}
