//! Fast cases of the stress suite (`fbi bench stability` runs them all):
//! extreme penalty, time step, viscosity, stiffness and fibre density on
//! the shrunk obstacle and fiber cases. Whatever a run does, it must either
//! finish with finite values everywhere, or stop with an error naming step,
//! time and residual history with a finite last good state written; it is
//! never refused before it starts (all values are physical).

mod common;

use fbi::bench::stability::{run_variant, Axis, Base, Edit, Outcome, Status, Variant};

fn run(base: Base, axis: Axis, value: f64, steps: u64) -> Outcome {
    run_v(Variant::new(base, axis, value, steps))
}

fn run_v(v: Variant) -> Outcome {
    let steps = v.steps;
    let tmp = tempfile::tempdir().unwrap();
    let o = run_variant(&v, tmp.path(), false).unwrap_or_else(|e| panic!("{}: {e:#}", v.label()));
    eprintln!("{}", fbi::bench::stability::table_row(&o));
    assert!(
        o.silent_non_finite.is_empty(),
        "{}: non-finite values without an error: {:?}",
        o.label,
        o.silent_non_finite
    );
    assert!(
        o.missing_diagnostics.is_empty(),
        "{}: diverged without diagnostics: {:?} ({:?})",
        o.label,
        o.missing_diagnostics,
        o.status
    );
    assert!(
        !matches!(o.status, Status::Refused { .. }),
        "{}: refused: {:?}",
        o.label,
        o.status
    );
    if o.finished() {
        assert_eq!(o.steps_done as u64, steps, "{}", o.label);
    }
    o
}

#[test]
fn shipped_parameters_finish_with_bounded_velocity() {
    // The inflow is 1: a sane run stays well below 10.
    for (base, axis, value, steps) in [
        (Base::Obstacle, Axis::Penalty, 1e4, 20),
        (Base::Fiber, Axis::Penalty, 1e2, 20),
        (Base::FlexibleObstacle, Axis::Stiffness, 1e9, 20),
    ] {
        let o = run(base, axis, value, steps);
        assert!(o.finished(), "{}: {:?}", o.label, o.status);
        assert!(
            o.max_u > 0.0 && o.max_u < 10.0,
            "{}: max|u| = {}",
            o.label,
            o.max_u
        );
    }
}

#[test]
fn extreme_penalty() {
    run(Base::Obstacle, Axis::Penalty, 1e12, 20);
    run(Base::Obstacle, Axis::Penalty, 1e0, 20);
    run(Base::Fiber, Axis::Penalty, 1e12, 10);
}

#[test]
fn cross_section_model_under_extreme_penalty_and_time_step() {
    let o = run(Base::ObstacleCrossSection, Axis::Penalty, 1e4, 20);
    assert!(o.finished() && o.max_u > 0.0 && o.max_u < 10.0, "{}: {:?} max|u| = {}", o.label, o.status, o.max_u);
    run(Base::ObstacleCrossSection, Axis::Penalty, 1e12, 20);
    run(Base::ObstacleCrossSection, Axis::Penalty, 1e0, 20);
    run(Base::ObstacleCrossSection, Axis::DeltaT, 1e-1, 10);
}

#[test]
fn extreme_time_steps() {
    run(Base::Obstacle, Axis::DeltaT, 1e-1, 10);
    run(Base::Fiber, Axis::DeltaT, 1e-1, 10);
    run(Base::FlexibleObstacle, Axis::DeltaT, 1e-4, 10);
}

#[test]
fn convection_dominated_flow() {
    // Cell Peclet number h |u| / (2 nu) = 0.25 / 2e-6 ~ 1e5.
    run(Base::Obstacle, Axis::Viscosity, 1e-6, 30);
}

#[test]
fn very_soft_and_near_rigid_beams() {
    run(Base::FlexibleObstacle, Axis::Stiffness, 1e3, 20);
    run(Base::FlexibleObstacle, Axis::Stiffness, 1e13, 20);
}

#[test]
fn light_and_heavy_fibres() {
    run(Base::Fiber, Axis::BeamDensity, 1e-3, 20);
    run(Base::Fiber, Axis::BeamDensity, 1e3, 20);
}

#[test]
fn forced_beam_failure_is_detected_reported_and_last_good_state_written() {
    for base in [Base::FlexibleObstacle, Base::Fiber] {
        let o = run(base, Axis::BeamNewtonLimit, 1.0, 5);
        let Status::Diverged { step, time, reason } = &o.status else {
            panic!(
                "{}: a beam Newton of 1 iteration with tolerance 1e-300 did not fail: {:?}",
                o.label, o.status
            )
        };
        assert_eq!(*step, 1, "{}", o.label);
        assert!((time - o.delta_t).abs() < 1e-12, "{}: t = {time}", o.label);
        assert!(reason.contains("beams"), "{}: {reason}", o.label);
        assert_eq!(o.steps_done, 0, "{}", o.label);
    }
}

/// A fluidToBeam fixed point that cannot converge (2 iterations, tolerance
/// 1e-300, below round-off) stops the run at step 1 with
/// iteration count, last residual and history, unless the case accepts it
/// with `acceptUnconverged yes;` (then every step is counted unconverged).
#[test]
fn unconverged_fixed_point_is_an_error_unless_accepted() {
    let strict = || {
        Variant::new(Base::Fiber, Axis::Penalty, 1e2, 5)
            .with_edit(Edit::new(
                "constant/beamProperties",
                "maxIterations   20;",
                "maxIterations   2;",
            ))
            .with_edit(Edit::new(
                "constant/beamProperties",
                "tolerance       1e-8;",
                "tolerance       1e-300;",
            ))
    };
    let o = run_v(strict());
    let Status::Diverged { step, time, reason } = &o.status else {
        panic!(
            "{}: an unconverged fixed point was accepted: {:?}",
            o.label, o.status
        )
    };
    assert_eq!((*step, o.steps_done), (1, 0), "{reason}");
    assert!((time - 0.01).abs() < 1e-12, "t = {time}");
    for part in [
        "fixed point did not converge at t = 1e-2",
        "2 iterations",
        "> tolerance 1e-300",
        "residual history [",
        "acceptUnconverged yes",
    ] {
        assert!(reason.contains(part), "'{part}' not in: {reason}");
    }
    // The sweep's case that used to go on unconverged (one step at 20
    // iterations, beam energy 6.33 against <= 0.05 physical).
    let o = run(Base::Fiber, Axis::DeltaT, 1e-1, 40);
    let Status::Diverged { reason, step, .. } = &o.status else {
        panic!("{}: {:?}", o.label, o.status)
    };
    assert!(
        reason.contains("did not converge") && reason.contains("20 iterations"),
        "{reason}"
    );
    eprintln!("{}: step {step}: {reason}", o.label);
    let o = run_v(strict().with_edit(Edit::new(
        "constant/beamProperties",
        "aitken          on;",
        "aitken          on;\n    acceptUnconverged yes;",
    )));
    assert!(o.finished(), "{:?}", o.status);
    assert_eq!(o.unconverged_coupling_steps, 5, "{}", o.label);
    assert_eq!(o.max_coupling_iterations, 2.0);
}

/// A NaN in the fluid's velocity field (put into the accepted state of a
/// built scene) stops the coupled and the fluid-only run at step 1 with an
/// error naming step and time; it does not go on as a finite-looking run.
#[test]
fn nan_in_the_fluid_field_stops_the_run() {
    let base = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases");
    for (case, cells) in [("obstacle", [6, 2, 2]), ("channel", [6, 2, 2])] {
        let (_tmp, dir) = common::copy_case(&base.join(case));
        common::set_cells(&dir, cells);
        common::set_control(&dir, "endTime", "0.003");
        let mut scene = fbi::run::build_scene(&dir, None).unwrap();
        let f = scene.fluid.as_mut().unwrap();
        let mut st = f.solver.state().clone();
        st.dofs[4 * 7 + 1] = f64::NAN;
        f.solver.restore(st).unwrap();
        let e = fbi::run::run_scene(scene, &fbi::run::RunOptions::default())
            .err()
            .unwrap_or_else(|| panic!("{case}: a NaN velocity did not stop the run"));
        let msg = format!("{e:#}");
        eprintln!("{case}: {msg}");
        assert!(msg.contains("step 1 (t = 1e-3) failed"), "{case}: {msg}");
        assert!(
            msg.contains("not finite") || msg.contains("NaN"),
            "{case}: {msg}"
        );
    }
}
