//! `fbi verify penalty-fiber`: a free light fibre lagging an oscillating flow.
//!
//! Problem: the free light fibre of `foam-cases/fiber` ([`fiber_case`]) in the
//! pseudo-1D oscillating flow u(t) = 0.5 (1 - cos(10 pi t)), for several eps
//! and both force weightings ([`fiber_sweep`]).
//! Reference: per unit length the fibre obeys rho A v' = eps (u - v): it lags
//! the flow by e = -(rho A / eps) u' + O(eps^-2), so its velocity error
//! against the fluid falls like 1/eps with the predicted amplitude
//! rho A max|u'| / eps = 0.166 * 5 pi / eps.
//! Checked ([`fiber_report`]): log-log slope of the mismatch against eps
//! within 0.05 of -1, the mismatch within 10 % of the predicted amplitude at
//! the largest eps, and every fixed point converged.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Serialize;

use crate::coupling::config::{BeamForceWeighting, CouplingConfig};
use crate::report::{Check, Report};

use super::log_slope;

/// One run of the fibre sweep.
#[derive(Clone, Debug, Serialize)]
pub struct FiberPoint {
    pub eps: f64,
    /// max over t in [0.2, end] of (int |v_b - u|^2 ds / L)^(1/2).
    pub mismatch: f64,
    /// rho A max|u'| / eps.
    pub predicted: f64,
    /// Most fixed-point iterations in a step, and whether every step converged.
    pub max_iterations: usize,
    pub all_converged: bool,
    pub steps: u64,
}

/// The fibre case of the repository.
pub fn fiber_case() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/fiber")
}

/// Runs the fibre scene (in memory, nothing is written) to `end_time` for
/// each eps with the given force weighting.
pub fn fiber_sweep(
    case: &Path,
    eps: &[f64],
    weighting: BeamForceWeighting,
    end_time: Option<f64>,
) -> anyhow::Result<Vec<FiberPoint>> {
    let mut out = Vec::new();
    for &e in eps {
        let mut scene = crate::run::build_scene(case, end_time)?;
        let (Some(fl), Some(bs)) = (scene.fluid.as_mut(), scene.beams.as_mut()) else {
            anyhow::bail!("{}: not a coupled scene", case.display());
        };
        let base = scene
            .coupling
            .as_ref()
            .context("coupling")?
            .algorithm
            .config()
            .clone();
        let config = CouplingConfig {
            penalty: e,
            beam_force_weighting: weighting,
            ..base
        };
        let mut c = crate::run::build_coupling(&config, bs, fl.solver.mesh())?;
        let rho_a = bs.model.system.beam(0).props.rho_a;
        let (dt, n) = (fl.control.delta_t, fl.control.n_steps());
        let mut p = FiberPoint {
            eps: e,
            mismatch: 0.0,
            predicted: rho_a * 5.0 * std::f64::consts::PI / e,
            max_iterations: 0,
            all_converged: true,
            steps: n,
        };
        for _ in 0..n {
            let r = c
                .algorithm
                .step(&mut fl.solver, &mut bs.model, &mut c.coupler, &c.bins, dt)?;
            p.max_iterations = p.max_iterations.max(r.iterations);
            p.all_converged &= r.converged;
            if fl.solver.time() >= 0.2 - 1e-9 {
                let sys = &bs.model.system;
                let m = c
                    .coupler
                    .velocity_mismatch(fl.solver.mesh(), sys, sys.state(), &fl.solver.velocities())
                    .0;
                p.mismatch = p.mismatch.max(m);
            }
        }
        out.push(p);
    }
    Ok(out)
}

/// `fbi verify penalty-fiber`.
pub fn penalty_fiber() -> anyhow::Result<Report> {
    let eps = [1e2, 1e3, 1e4, 1e5];
    let case = fiber_case();
    let sweep = fiber_sweep(&case, &eps, BeamForceWeighting::EndOfStep, None)?;
    let mut r = fiber_report("penalty-fiber", &sweep);
    let ga = fiber_sweep(&case, &eps, BeamForceWeighting::GenAlpha, None)?;
    r.detail("sweep_gen_alpha_weighting", &ga);
    r.detail(
        "slope_gen_alpha_weighting",
        log_slope(&eps, &ga.iter().map(|p| p.mismatch).collect::<Vec<_>>()),
    );
    Ok(r)
}

/// The checks of a fibre sweep: log-log slope -1 over all eps, amplitude
/// within 10 % of rho A max|u'| / eps at the largest eps, fixed points converged.
pub fn fiber_report(name: &str, sweep: &[FiberPoint]) -> Report {
    let mut r = Report::new(name);
    let eps: Vec<f64> = sweep.iter().map(|p| p.eps).collect();
    let m: Vec<f64> = sweep.iter().map(|p| p.mismatch).collect();
    let slope = log_slope(&eps, &m);
    let last = sweep.last().expect("non-empty sweep");
    r.check(Check::at_most(
        "velocity error ~ 1/eps: |slope + 1|",
        (slope + 1.0).abs(),
        0.05,
    ));
    r.check(Check::at_most(
        "error / (rho A max|u'| / eps) - 1 at the largest eps",
        (last.mismatch / last.predicted - 1.0).abs(),
        0.1,
    ));
    r.check(Check::at_least(
        "fixed points converged (1 = all steps)",
        if sweep.iter().all(|p| p.all_converged) {
            1.0
        } else {
            0.0
        },
        1.0,
    ));
    r.detail("sweep", sweep);
    r.detail("slope", slope);
    r.plot(
        &crate::verify::verify_dir(name).join(format!("{name}.svg")),
        crate::output::plot::study(
            format!("{name}: velocity mismatch against the penalty (slope {slope:.3})"),
            "eps",
            "max |u_beam - u_fluid|",
            vec![
                (
                    "measured".into(),
                    sweep.iter().map(|p| (p.eps, p.mismatch)).collect(),
                ),
                (
                    "rho A max|u'| / eps".into(),
                    sweep.iter().map(|p| (p.eps, p.predicted)).collect(),
                ),
            ],
        ),
    );
    r
}
