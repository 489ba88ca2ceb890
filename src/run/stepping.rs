//! How the time loop sizes and takes its steps: `deltaT` every step
//! (`adjustTimeStep no`, the default), or error-controlled
//! ([`super::timestep`]) with rejected steps redone.
//!
//! An adaptive step, in order: the controller plans dt (limits, landing on
//! the next write or end time); the scene's step-to-step state is copied
//! ([`Snapshot`]: the fluid's accepted state and past states, the beams'
//! state, the coupler and the coupling algorithm's history); the step is
//! taken; the controller judges its estimate. A rejected step, and a step
//! whose solver failed, is undone from the copy and redone with the
//! smaller dt, at most [`ControllerParams::max_rejections`] times. The
//! fixed path is the driver's step as before, bit for bit.
//!
//! Adaptive steps need the native fluid's estimate: fluid and coupled
//! scenes. A prescribed flow (no fluid solve) refuses `adjustTimeStep
//! yes`; beams-only cases step by their own analysis. Coupled beams take
//! the fluid's dt in every step (generalized-alpha uses the step's dt in
//! all its coefficients and keeps no dt-dependent data between steps; a
//! dynamic analysis' `dt` must still equal `deltaT`, the first step).

use super::driver::{advance, current_time, StepRecord};
use super::error::StepFailure;
use super::restart::StepSizes;
use super::scene::{Scene, SceneKind};
use super::timestep::{ControllerParams, StepControl, Verdict};
use super::RunOptions;
use crate::beam::config::Analysis;
use crate::beam::BeamState;
use crate::coupling::{Coupler, CouplingStepper};
use crate::fluid::{FluidState, PastStates};

/// The step sizing of a run.
pub(super) enum Stepping {
    /// `deltaT` every step, `n_steps` steps from the start time `start`.
    Fixed { dt: f64, n_steps: u64, start: f64 },
    /// Error-controlled steps to `end_time`, starting with `first_dt`
    /// (controlDict's deltaT).
    Adaptive {
        control: StepControl,
        first_dt: f64,
        end_time: f64,
    },
}

/// `n * dt` rounded once from the decimal `dt` is written as (its
/// shortest representation, `2.5e-3` = 25 / 10^4): `n * 25 / 10^4` is
/// exact in the integer part and correctly rounded by the division while
/// `n * 25 < 2^53` and `10^4` is exact (exponents up to 22); else the
/// binary product `n * dt`.
pub(super) fn decimal_multiple(n: u64, dt: f64) -> f64 {
    let binary = n as f64 * dt;
    let text = format!("{dt:e}");
    let Some((mantissa, exp)) = text.split_once('e') else {
        return binary;
    };
    let (int, frac) = mantissa.split_once('.').unwrap_or((mantissa, ""));
    let (Ok(digits), Ok(exp)) = (format!("{int}{frac}").parse::<u64>(), exp.parse::<i32>()) else {
        return binary;
    };
    let scale = frac.len() as i32 - exp;
    match digits.checked_mul(n) {
        Some(p) if p < 1 << 53 && (0..=22).contains(&scale) => p as f64 / 10f64.powi(scale),
        _ => binary,
    }
}

/// A step that was taken: its record (with dt and the rejections before
/// it) and the records of the rejected attempts (their work counts).
pub(super) struct Taken {
    pub rec: StepRecord,
    pub rejected: Vec<StepRecord>,
}

/// A step that could not be taken: the failure and the dt last tried.
pub(super) struct Failed {
    pub failure: StepFailure,
    pub dt: f64,
}

impl Stepping {
    /// The stepping of a built scene: controlDict's (`adjustTimeStep`), or
    /// the beams' own analysis in a beams-only case.
    pub(super) fn of(scene: &Scene, opts: &RunOptions) -> anyhow::Result<Stepping> {
        if let Some(f) = &scene.fluid {
            let c = &f.control;
            return Ok(match c.adaptive {
                None => Stepping::Fixed {
                    dt: c.delta_t,
                    n_steps: c.n_steps(),
                    start: c.start_time,
                },
                Some(settings) => Stepping::Adaptive {
                    control: StepControl::new(
                        settings,
                        ControllerParams::default(),
                        f.solver.time_error_order(),
                        c.delta_t,
                    ),
                    first_dt: c.delta_t,
                    end_time: c.end_time,
                },
            });
        }
        if let Some(f) = &scene.flow {
            anyhow::ensure!(
                f.control.adaptive.is_none(),
                "{}: adjustTimeStep yes needs the native fluid's time error estimate; a prescribed flow is not solved (set adjustTimeStep no)",
                scene.case.join("system/controlDict").display()
            );
            return Ok(Stepping::Fixed {
                dt: f.control.delta_t,
                n_steps: f.control.n_steps(),
                start: f.control.start_time,
            });
        }
        let b = scene
            .beams
            .as_ref()
            .ok_or_else(|| anyhow::anyhow!("a scene without fluid has beams"))?;
        let (h, end) = match b.model.analysis {
            Analysis::Static { steps, end_time } => (end_time / steps as f64, end_time),
            Analysis::Dynamic { dt, end_time } => (dt, end_time),
        };
        let end = opts.end_time.unwrap_or(end);
        let t0 = b.model.system.state().time;
        Ok(Stepping::Fixed {
            dt: h,
            n_steps: ((end - t0) / h).round().max(0.0) as u64,
            start: t0,
        })
    }

    /// What a restart file records: the case's deltaT (the fixed step or
    /// the first adaptive one) and the controller's dt.
    pub(super) fn sizes(&self) -> StepSizes {
        match self {
            Stepping::Fixed { dt, .. } => StepSizes {
                delta_t: *dt,
                controller_dt: None,
            },
            Stepping::Adaptive {
                control, first_dt, ..
            } => StepSizes {
                delta_t: *first_dt,
                controller_dt: Some(control.dt()),
            },
        }
    }

    /// Restores the controller's dt from a restart file (a file written by
    /// a fixed-step run leaves deltaT).
    pub(super) fn restore_controller(&mut self, dt: Option<f64>) {
        if let (Stepping::Adaptive { control, .. }, Some(dt)) = (self, dt) {
            control.set_dt(dt);
        }
    }

    pub(super) fn is_adaptive(&self) -> bool {
        matches!(self, Stepping::Adaptive { .. })
    }

    /// The time reported for step `step` whose solvers are at `t`: with
    /// fixed steps `start + step * dt` with dt as written (the f64 nearest
    /// to 3 x 0.1 is 0.3, where the solvers' sum of steps prints as
    /// 0.30000000000000004 and ten of them as 0.9999999999999999), else `t`.
    pub(super) fn time_of(&self, step: u64, t: f64) -> f64 {
        match self {
            Stepping::Fixed { dt, start, .. } => {
                let exact = start + decimal_multiple(step, *dt);
                // The sum drifts by round-off only; anything else is not this schedule.
                if (exact - t).abs() <= 1e-6 * dt {
                    exact
                } else {
                    t
                }
            }
            Stepping::Adaptive { .. } => t,
        }
    }

    /// Whether the run is complete after step `step` at time `t`.
    pub(super) fn finished(&self, step: u64, t: f64) -> bool {
        match self {
            Stepping::Fixed { n_steps, .. } => step >= *n_steps,
            Stepping::Adaptive { end_time, .. } => t >= *end_time,
        }
    }

    /// The number of the last step: exact for fixed steps, an estimate
    /// at the controller's dt for adaptive ones (progress output).
    pub(super) fn last_step(&self, step: u64, t: f64) -> u64 {
        match self {
            Stepping::Fixed { n_steps, .. } => *n_steps,
            Stepping::Adaptive {
                control, end_time, ..
            } => step + ((end_time - t) / control.dt()).ceil().max(0.0) as u64,
        }
    }

    /// Takes one step of the scene (module doc).
    pub(super) fn take_step(&mut self, scene: &mut Scene) -> Result<Taken, Failed> {
        let (control, end_time) = match self {
            Stepping::Fixed { dt, .. } => {
                let dt = *dt;
                let mut rec = advance(scene, dt).map_err(|failure| Failed { failure, dt })?;
                rec.dt = dt;
                return Ok(Taken {
                    rec,
                    rejected: Vec::new(),
                });
            }
            Stepping::Adaptive {
                control, end_time, ..
            } => (control, *end_time),
        };
        let f = scene
            .fluid
            .as_ref()
            .expect("adaptive steps have a native fluid");
        let t = current_time(scene);
        let landing = f
            .control
            .next_write_time(t)
            .map_or(end_time, |w| w.min(end_time));
        let mut rejected = Vec::new();
        loop {
            let courant = scene
                .fluid
                .as_ref()
                .map_or(0.0, |f| f.solver.courant_rate());
            let dt = control.plan(t, landing, courant);
            let saved = Snapshot::take(scene);
            let (verdict, rec) = match advance(scene, dt) {
                Ok(mut rec) => {
                    rec.dt = dt;
                    let estimate = rec.fluid.as_ref().and_then(|s| s.time_error);
                    (control.judge(dt, estimate), Ok(rec))
                }
                Err(failure) => {
                    control.set_dt(control.dt().min(control.params().shrink * dt));
                    (Verdict::Reject, Err(failure))
                }
            };
            if verdict == Verdict::Accept {
                let mut rec = rec.expect("an accepted step succeeded");
                rec.rejected = rejected.len();
                return Ok(Taken { rec, rejected });
            }
            saved
                .restore(scene)
                .map_err(|failure| Failed { failure, dt })?;
            let failure = match rec {
                Ok(r) => {
                    let estimate = r.fluid.as_ref().and_then(|s| s.time_error);
                    rejected.push(r);
                    StepFailure::TimeError {
                        estimate: estimate.unwrap_or(f64::NAN),
                        tolerance: control.tolerance().unwrap_or(f64::NAN),
                        dt,
                    }
                }
                Err(failure) => {
                    let mut r = StepRecord::default();
                    (r.dt, r.time) = (dt, t + dt);
                    rejected.push(r);
                    failure
                }
            };
            if rejected.len() > control.params().max_rejections {
                return Err(Failed {
                    failure: StepFailure::Rejected {
                        attempts: rejected.len(),
                        last: Box::new(failure),
                    },
                    dt,
                });
            }
        }
    }
}

/// What a step changes in a scene, to undo a rejected one: the fluid's
/// accepted and past states, the beams' state, the coupler (geometry and
/// matrices) and the coupling algorithm (its history and accelerator).
struct Snapshot {
    fluid: Option<(FluidState, PastStates)>,
    beams: Option<BeamState>,
    coupling: Option<(Coupler, CouplingStepper)>,
}

impl Snapshot {
    fn take(scene: &Scene) -> Snapshot {
        debug_assert!(matches!(scene.kind, SceneKind::Fluid | SceneKind::Coupled));
        Snapshot {
            fluid: scene
                .fluid
                .as_ref()
                .map(|f| (f.solver.state().clone(), f.solver.history().clone())),
            beams: scene.beams.as_ref().map(|b| b.model.system.state().clone()),
            coupling: scene
                .coupling
                .as_ref()
                .map(|c| (c.coupler.clone(), c.algorithm.clone())),
        }
    }

    fn restore(self, scene: &mut Scene) -> Result<(), StepFailure> {
        if let (Some(f), Some((state, past))) = (scene.fluid.as_mut(), self.fluid) {
            f.solver
                .restore_with_history(state, past)
                .map_err(StepFailure::Fluid)?;
        }
        if let (Some(b), Some(st)) = (scene.beams.as_mut(), self.beams) {
            b.model.system.set_state(st);
        }
        if let (Some(c), Some((coupler, algorithm))) = (scene.coupling.as_mut(), self.coupling) {
            c.coupler = coupler;
            c.algorithm = algorithm;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::run::scene::build_scene;

    /// Copies the repository case `name` (without output) to a temporary
    /// directory and writes the given files into it.
    fn case(name: &str, files: &[(&str, &str)]) -> tempfile::TempDir {
        fn copy(src: &Path, dst: &Path) {
            std::fs::create_dir_all(dst).unwrap();
            for e in std::fs::read_dir(src).unwrap().flatten() {
                let to = dst.join(e.file_name());
                if e.file_type().unwrap().is_dir() {
                    if e.file_name() != "fbi" {
                        copy(&e.path(), &to);
                    }
                } else {
                    std::fs::copy(e.path(), &to).unwrap();
                }
            }
        }
        let dir = tempfile::tempdir().unwrap();
        copy(
            &Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("foam-cases")
                .join(name),
            dir.path(),
        );
        for (f, text) in files {
            std::fs::write(dir.path().join(f), text).unwrap();
        }
        dir
    }

    /// Backward Euler from deltaT 0.02 with a tolerance the second step
    /// (the first with an estimate) misses by far.
    const CONTROL: &str =
        "startTime 0; endTime 0.1; deltaT 0.02; writeControl timeStep; writeInterval 100;\n\
                           adjustTimeStep yes; timeErrorTolerance 2e-4;";
    const EULER: &str = "ddtSchemes { default Euler; }";

    /// Adaptive steps with rejections, then the accepted step sizes again
    /// as plain steps on a fresh scene: the same state bit for bit, i.e. a
    /// rejected attempt leaves no trace (fluid, beams, coupling history).
    /// For the channel (fluid only) and the obstacle spun up about z
    /// (beamToFluid, the geometry and g^n change every step), with tau_M
    /// independent of dt: with the step in tau_M the obstacle's estimate
    /// stays above 2e-2 however small the redone step (a tiny step makes
    /// tau_M tiny, another discretisation near the beam), and the step
    /// fails after 11 attempts (README, "Adaptive time steps").
    #[test]
    fn a_rejected_step_is_redone_from_the_accepted_state() {
        let obstacle_beams = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("foam-cases/obstacle/constant/beamProperties"),
        )
        .unwrap()
        .replace("axis (0 1 0); omega 0;", "axis (0 0 1); omega \"20*t\";")
        .replace("dt 0.001;", "dt 0.02;");
        let cases = [
            case(
                "channel",
                &[("system/controlDict", CONTROL), ("system/fvSchemes", EULER)],
            ),
            case(
                "obstacle",
                &[
                    ("system/controlDict", CONTROL),
                    ("system/fvSchemes", EULER),
                    ("system/caseSize", "nx 12; ny 4; nz 4; beamElements 4;"),
                    ("constant/beamProperties", &obstacle_beams),
                ],
            ),
        ];
        let mut blockmesh =
            std::fs::read_to_string(cases[0].path().join("system/blockMeshDict")).unwrap();
        blockmesh = blockmesh.replace("nx 24;  ny 8;  nz 8;", "nx 12;  ny 4;  nz 4;");
        std::fs::write(cases[0].path().join("system/blockMeshDict"), blockmesh).unwrap();
        for dir in &cases {
            let fv = dir.path().join("system/fvSolution");
            let text = std::fs::read_to_string(&fv).unwrap() + "\nnativeFluid { tau withoutDt; }\n";
            std::fs::write(&fv, text).unwrap();
            let mut scene = build_scene(dir.path(), None).unwrap();
            let mut stepping = Stepping::of(&scene, &RunOptions::default()).unwrap();
            let (mut dts, mut rejected) = (Vec::new(), 0);
            while !stepping.finished(0, current_time(&scene)) {
                let taken = stepping
                    .take_step(&mut scene)
                    .unwrap_or_else(|f| panic!("{}", f.failure));
                rejected += taken.rejected.len();
                dts.push(taken.rec.dt);
            }
            assert!(
                rejected > 0,
                "{}: no step was rejected",
                dir.path().display()
            );
            assert_eq!(current_time(&scene), 0.1);
            let mut again = build_scene(dir.path(), None).unwrap();
            for &dt in &dts {
                advance(&mut again, dt).unwrap();
            }
            let f = |s: &Scene| s.fluid.as_ref().unwrap().solver.state().clone();
            assert!(
                f(&scene) == f(&again),
                "{}: fluid state differs",
                dir.path().display()
            );
            if let (Some(a), Some(b)) = (&scene.beams, &again.beams) {
                assert!(a.model.system.state() == b.model.system.state());
                assert_eq!(
                    scene.coupling.as_ref().unwrap().algorithm.history().0,
                    again.coupling.as_ref().unwrap().algorithm.history().0
                );
            }
            let lo = dts.iter().copied().fold(f64::INFINITY, f64::min);
            eprintln!(
                "{}: {} steps, dt {lo:e}..{:e}, {rejected} rejected; first {:?}",
                dir.path().display(),
                dts.len(),
                dts.iter().copied().fold(0.0, f64::max),
                &dts[..dts.len().min(12)]
            );
        }
    }

    #[test]
    fn multiples_of_decimal_steps_are_the_decimal_times() {
        assert_eq!(decimal_multiple(3, 0.1), 0.3);
        assert_eq!(decimal_multiple(10, 0.1), 1.0);
        assert_eq!(decimal_multiple(20, 0.001), 0.02);
        assert_eq!(decimal_multiple(7, 2.5e-3), 0.0175);
        assert_eq!(decimal_multiple(500, 1e-3), 0.5);
        assert_eq!(decimal_multiple(0, 0.1), 0.0);
        // No short decimal: the binary product.
        let third = 1.0 / 3.0;
        assert_eq!(decimal_multiple(3, third), 3.0 * third);
        assert_eq!(decimal_multiple(4, 2.0), 8.0);
    }
}
