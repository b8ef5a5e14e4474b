//! The cost of a state-space sweep, apart from the rest of `flutter`: the fit, then the sweep
//! of the given speeds by continuation (the default for large models) and, with `--full`, by a
//! full eigensolve at every speed, with the sweep's statistics and the largest difference
//! between the two (docs/performance.md):
//!
//! ```sh
//! cargo run --release --example probe_sweep -- models/goland_50modes.json 0.2:200:0.2 [--full]
//! ```

use fluttersim::stability::sweep::{statespace_sweep_with, Solver};

/// CPU time of the process so far (user + system, all threads), s: on a shared machine the
/// wall time of a phase depends on the others' load.
fn cpu_s() -> f64 {
    // SAFETY: getrusage writes the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(u.ru_utime) + t(u.ru_stime)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .map_or("models/goland_50modes.json", String::as_str);
    let range = args.get(1).map_or("0.2:200:0.2", String::as_str);
    let full = args.iter().any(|a| a == "--full");
    let v: Vec<f64> = range.split(':').map(str::parse).collect::<Result<_, _>>()?;
    let [start, stop, step] = v[..] else {
        anyhow::bail!("speeds as start:stop:step");
    };
    let speeds: Vec<f64> = (0..)
        .map(|i| start + step * f64::from(i))
        .take_while(|u| *u <= stop * (1.0 + 1e-12))
        .collect();
    let model = fluttersim::Model::from_path(path)?;
    let t = std::time::Instant::now();
    let fit = model.fit_rfa()?;
    println!("fit: {:.3} s", t.elapsed().as_secs_f64());
    let run = |solver: Solver| -> anyhow::Result<_> {
        let t = std::time::Instant::now();
        let c = cpu_s();
        let s = statespace_sweep_with(
            model.system(),
            &fit.realization,
            &speeds,
            solver,
            &mut |_, _| {},
        )?;
        let st = s.statistics;
        println!(
            "{solver:?}: {} speeds in {:.3} s ({:.3} s CPU), {:?} ({:.2} iterations a continued \
             root), fallbacks {}, status: {}, flutter {:?}",
            speeds.len(),
            t.elapsed().as_secs_f64(),
            cpu_s() - c,
            st,
            st.continuation_iterations as f64 / st.continued_roots.max(1) as f64,
            s.continuation_fallbacks,
            s.status,
            s.flutter
                .iter()
                .map(|p| (p.speed, p.frequency))
                .collect::<Vec<_>>()
        );
        Ok(s)
    };
    let fast = run(Solver::Auto)?;
    if args.iter().any(|a| a == "--kernel") {
        kernel(&model, &fit, &fast)?;
    }
    if full {
        let slow = run(Solver::Full)?;
        let mut worst: f64 = 0.0;
        for (a, b) in fast.modes.iter().zip(&slow.modes) {
            for (p, q) in a.points.iter().zip(&b.points) {
                worst = worst.max((p.eigenvalue - q.eigenvalue).norm() / q.eigenvalue.norm());
            }
        }
        println!("largest relative eigenvalue difference: {worst:.2e}");
    }
    Ok(())
}

/// The continuation's parts timed on their own at the sweep's middle speed.
fn kernel(
    model: &fluttersim::Model,
    fit: &fluttersim::rfa::Fit,
    sweep: &fluttersim::stability::sweep::EigenSweep,
) -> anyhow::Result<()> {
    use fluttersim::stability::continuation::{continue_roots, TParts};
    use fluttersim::statespace::{Hysteretic, SpeedExpansion};
    let e = SpeedExpansion::new(model.system(), &fit.realization)?;
    let i = sweep.speeds.len() / 2;
    let (u, u1) = (sweep.speeds[i], sweep.speeds[i + 1]);
    let reps = 20;
    // The least of 10 rounds: the machine is shared.
    let best = |f: &mut dyn FnMut()| -> f64 {
        (0..10)
            .map(|_| {
                let t = std::time::Instant::now();
                for _ in 0..reps {
                    f();
                }
                t.elapsed().as_secs_f64() / reps as f64 * 1e6
            })
            .fold(f64::INFINITY, f64::min)
    };
    let us = best(&mut || {
        std::hint::black_box(TParts::from_expansion(&e, u1, Hysteretic::Omit).ok());
    });
    println!("parts: {us:.1} us");
    let parts = TParts::from_expansion(&e, u1, Hysteretic::Omit)?;
    let ss = fluttersim::statespace::StateSpace::assemble(
        model.system(),
        &fit.realization,
        None,
        u,
        Hysteretic::Omit,
    )?;
    let shapes: Vec<Vec<num_complex::Complex64>> = sweep
        .modes
        .iter()
        .map(|m| ss.mode_shape(m.points[i].eigenvalue))
        .collect();
    let starts: Vec<(num_complex::Complex64, &[num_complex::Complex64])> = sweep
        .modes
        .iter()
        .zip(&shapes)
        .map(|(m, s)| (m.points[i].eigenvalue, s.as_slice()))
        .collect();
    let us = best(&mut || {
        for (l, _) in &starts {
            std::hint::black_box(parts.t(*l).partial_piv_lu());
        }
    });
    println!("T(σ) and its LU, {} roots: {us:.1} us", starts.len());
    let us = best(&mut || {
        for (l, _) in &starts {
            std::hint::black_box(parts.t(*l));
        }
    });
    println!("T(σ) alone: {us:.1} us");
    let mut iterations = 0;
    let us = best(&mut || {
        iterations = continue_roots(&parts, &starts)
            .iter()
            .flatten()
            .map(|c| c.iterations)
            .sum::<usize>();
    });
    println!(
        "continue_roots, {} roots: {us:.1} us ({iterations} iterations)",
        starts.len()
    );
    Ok(())
}
