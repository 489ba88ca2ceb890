//! The native fluid's driving API: coupling hook, state save/restore, error
//! reporting, time-function boundary data.

use fbi::fluid::{
    CouplingTerms, FluidBcs, FluidError, FluidParams, FluidSolver, HookContext, NewtonParams,
    TimeFunction, VelocityBc,
};
use fbi::mesh::HexMesh;

fn channel(n: [usize; 3], inlet: VelocityBc, params: FluidParams) -> FluidSolver {
    let mesh = HexMesh::structured_box(n, [0.0; 3], [3.0, 1.0, 1.0]);
    let bcs = FluidBcs::default()
        .with("xmin", inlet)
        .with("xmax", VelocityBc::ZeroTraction)
        .with("ymin", VelocityBc::NoSlip)
        .with("ymax", VelocityBc::NoSlip)
        .with("zmin", VelocityBc::NoSlip)
        .with("zmax", VelocityBc::NoSlip);
    FluidSolver::new(mesh, params, bcs).unwrap()
}

fn params() -> FluidParams {
    FluidParams {
        rho: 1.0,
        mu: 0.01,
        theta: 1.0,
        ..Default::default()
    }
}

#[test]
fn bc_errors_name_the_patch() {
    let mesh = HexMesh::structured_box([2, 2, 2], [0.0; 3], [1.0; 3]);
    let bcs = FluidBcs::default()
        .with("xmin", VelocityBc::NoSlip)
        .with("inlet", VelocityBc::NoSlip);
    match FluidSolver::new(mesh.clone(), params(), bcs) {
        Err(FluidError::UnknownPatch { patch, known }) => {
            assert_eq!(patch, "inlet");
            assert!(known.contains("zmax"));
        }
        other => panic!("{:?}", other.err()),
    }
    let bcs = FluidBcs::default().with("xmin", VelocityBc::NoSlip);
    assert!(matches!(
        FluidSolver::new(mesh.clone(), params(), bcs),
        Err(FluidError::MissingBc { .. })
    ));
    let bad = FluidParams {
        mu: -1.0,
        ..params()
    };
    let bcs = ["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"]
        .iter()
        .fold(FluidBcs::default(), |b, p| b.with(p, VelocityBc::NoSlip));
    assert!(matches!(
        FluidSolver::new(mesh, bad, bcs),
        Err(FluidError::InvalidParameter { name: "mu", .. })
    ));
}

/// A table-ramped inlet: the inflow follows the ramp and the outflow matches it.
#[test]
fn table_ramped_inlet_and_mass_balance() {
    let ramp = TimeFunction::table(vec![(0.0, 0.0), (0.2, 1.0)]).unwrap();
    let mut s = channel(
        [6, 2, 2],
        VelocityBc::scaled([1.0, 0.0, 0.0], &ramp),
        params(),
    );
    let st = s.step(0.1).unwrap();
    // One residual per assembled iterate: the last iterate's too when the
    // residual test ends the step, not when the step-relative velocity
    // test (NewtonParams::step_tol, from the second update on) does.
    assert!(
        st.newton_iterations >= 1
            && (st.residuals.len() == st.newton_iterations + 1
                || (st.newton_iterations >= 2 && st.residuals.len() == st.newton_iterations)),
        "{st:?}"
    );
    // Inlet nodes (interior of the inlet face: x = 0, y = z = 0.5) carry 0.5.
    let n = s
        .mesh()
        .points
        .iter()
        .position(|p| p.x == 0.0 && p.y == 0.5 && p.z == 0.5)
        .unwrap();
    assert!((s.velocity(n).x - 0.5).abs() < 1e-14);
    let (qi, qo) = (
        -s.patch_flux("xmin").unwrap(),
        s.patch_flux("xmax").unwrap(),
    );
    assert!(qi > 0.0 && ((qi - qo) / qi).abs() < 1e-9, "{qi} {qo}");
}

/// Restoring a saved state and repeating a step reproduces it bit for bit.
#[test]
fn save_restore_repeats_steps() {
    let inlet = VelocityBc::Dirichlet([
        TimeFunction::expression("0.5*(1-cos(10*pi*t))").unwrap(),
        TimeFunction::Constant(0.0),
        TimeFunction::Constant(0.0),
    ]);
    let mut s = channel([6, 2, 2], inlet, params());
    s.step(0.02).unwrap();
    let saved = s.state().clone();
    s.step(0.02).unwrap();
    let after = s.state().clone();
    s.restore(saved.clone()).unwrap();
    assert_eq!(s.time(), saved.time);
    s.step(0.02).unwrap();
    assert!(s.state() == &after, "repeated step differs");
    let json = serde_json::to_string(&saved).unwrap();
    let back: fbi::fluid::FluidState = serde_json::from_str(&json).unwrap();
    // Exact round trip (serde_json's float_roundtrip): restart files lose nothing.
    assert!(back == saved, "JSON round trip changed the state");
    assert!(matches!(
        s.restore(fbi::fluid::FluidState {
            time: 0.0,
            step: 0,
            dofs: vec![0.0; 3]
        }),
        Err(FluidError::StateSize { .. })
    ));
}

/// A penalty hook `eps (u_a - v)` on one interior node drives that node's
/// velocity toward v (weak Dirichlet), and the Jacobian entries it adds keep
/// Newton quadratic (few iterations).
#[test]
fn coupling_hook_penalises_node_velocity() {
    let mesh = HexMesh::structured_box([4, 4, 4], [0.0; 3], [1.0; 3]);
    let bcs = ["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"]
        .iter()
        .fold(FluidBcs::default(), |b, p| b.with(p, VelocityBc::NoSlip));
    let mut s = FluidSolver::new(
        mesh,
        FluidParams {
            rho: 1.0,
            mu: 0.1,
            ..Default::default()
        },
        bcs,
    )
    .unwrap();
    let a = s
        .mesh()
        .points
        .iter()
        .position(|p| p.x == 0.5 && p.y == 0.5 && p.z == 0.5)
        .unwrap();
    let target = [0.2, -0.1, 0.05];
    let mut gap = Vec::new();
    for eps in [1e1, 1e3, 1e5] {
        let mut calls = 0;
        let mut hook = |_: &HookContext, t: &mut CouplingTerms| {
            calls += 1;
            t.blocks.push((a, a, eps));
            t.forces.push((a, target.map(|v| eps * v)));
        };
        let st = s.solve_step(0.1, &mut hook).unwrap();
        assert_eq!(calls, st.residuals.len(), "hook called once per assembly");
        assert!(st.newton_iterations <= 4, "{st:?}");
        s.accept_step(0.1);
        let u = s.velocity(a);
        gap.push(
            ((u.x - target[0]).powi(2) + (u.y - target[1]).powi(2) + (u.z - target[2]).powi(2))
                .sqrt(),
        );
    }
    assert!(
        gap[2] < 1e-3 * 0.23 && gap[2] < gap[1] && gap[1] < gap[0],
        "{gap:?}"
    );
    let mut outside = |_: &HookContext, t: &mut CouplingTerms| t.blocks.push((0, 124, 1.0));
    assert!(matches!(
        s.solve_step(0.1, &mut outside),
        Err(FluidError::CouplingOutsidePattern { a: 0, b: 124 })
    ));
}

/// A boundary function that produces NaN is reported as divergence with
/// step, time and residual history; too few Newton iterations as
/// non-convergence.
#[test]
fn failures_are_reported_not_hidden() {
    let nan = VelocityBc::Dirichlet([
        TimeFunction::expression("sqrt(t - 1)").unwrap(),
        TimeFunction::Constant(0.0),
        TimeFunction::Constant(0.0),
    ]);
    let mut s = channel([6, 2, 2], nan, params());
    match s.step(0.1) {
        Err(FluidError::Diverged {
            step,
            time,
            residuals,
            ..
        }) => {
            assert_eq!(step, 0);
            assert!((time - 0.1).abs() < 1e-15);
            assert!(!residuals.is_empty() && !residuals.last().unwrap().is_finite());
        }
        other => panic!("{other:?}"),
    }
    let p = FluidParams {
        newton: NewtonParams {
            max_iterations: 1,
            ..Default::default()
        },
        ..params()
    };
    let mut s = channel([6, 2, 2], VelocityBc::constant([1.0, 0.0, 0.0]), p);
    match s.step(0.1) {
        Err(FluidError::NotConverged { residuals, .. }) => assert_eq!(residuals.len(), 2),
        other => panic!("{other:?}"),
    }
}

/// Hydrostatics: a closed no-slip box under gravity stays at rest and the
/// pressure is exactly linear, p(bottom) - p(top) = rho g H (Q1 represents it,
/// and the stabilised residual vanishes for it).
#[test]
fn body_force_gives_hydrostatic_pressure() {
    let mesh = HexMesh::structured_box([3, 3, 4], [0.0; 3], [1.0, 1.0, 2.0]);
    let bcs = ["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"]
        .iter()
        .fold(FluidBcs::default(), |b, p| b.with(p, VelocityBc::NoSlip));
    let (rho, g) = (1000.0, 9.81);
    let p = FluidParams {
        rho,
        mu: 1e-3,
        body_force: fbi::fluid::BodyForce::Uniform([0.0, 0.0, -rho * g]),
        ..Default::default()
    };
    let mut s = FluidSolver::new(mesh, p, bcs).unwrap();
    s.step(0.1).unwrap();
    let umax = s.velocities().iter().map(|u| u.norm()).fold(0.0, f64::max);
    assert!(umax < 1e-10, "fluid at rest: |u| = {umax}");
    let pr = s.pressures();
    for (n, x) in s.mesh().points.iter().enumerate() {
        let expect = pr[0] - rho * g * (x.z - s.mesh().points[0].z);
        assert!(
            (pr[n] - expect).abs() < 1e-8 * rho * g,
            "node {n}: {} vs {expect}",
            pr[n]
        );
    }
}

/// `steady: true` (ddtSchemes steadyState): a step solves the steady
/// problem with the data of its end time. Two pseudo steps of a ramped
/// inlet land on the steady solution of the final inflow (the same as
/// `solve_steady` there) and do not depend on the step size.
#[test]
fn steady_steps_solve_the_steady_problem_at_their_end_time() {
    let f = TimeFunction::table(vec![(0.0, 0.0), (1.0, 1.0), (10.0, 1.0)]).unwrap();
    let ramp = VelocityBc::scaled([1.0, 0.0, 0.0], &f);
    let steady = FluidParams { steady: true, ..params() };
    let mut a = channel([6, 3, 3], ramp.clone(), steady.clone());
    a.step(0.5).unwrap();
    a.step(1.5).unwrap();
    assert!((a.time() - 2.0).abs() < 1e-15);
    let mut b = channel([6, 3, 3], ramp.clone(), steady);
    b.step(2.0).unwrap();
    let mut c = channel([6, 3, 3], ramp, params());
    let mut st = c.state().clone();
    st.time = 2.0;
    c.restore(st).unwrap();
    c.solve_steady(&mut fbi::fluid::NoCoupling).unwrap();
    let d = |x: &FluidSolver, y: &FluidSolver| {
        x.velocities().iter().zip(y.velocities()).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max)
    };
    let umax = c.velocities().iter().map(|u| u.norm()).fold(0.0, f64::max);
    assert!(umax > 0.5, "the inflow drives a flow: {umax}");
    assert!(d(&a, &c) < 1e-8 * umax, "two steps vs solve_steady: {}", d(&a, &c));
    assert!(d(&b, &c) < 1e-8 * umax, "one step vs solve_steady: {}", d(&b, &c));
    // After the first pseudo step (t = 0.5) the inflow was 0.5: half the flow.
    let mut h = channel(
        [6, 3, 3],
        VelocityBc::scaled([1.0, 0.0, 0.0], &f),
        FluidParams { steady: true, ..params() },
    );
    h.step(0.5).unwrap();
    let uh = h.velocities().iter().map(|u| u.norm()).fold(0.0, f64::max);
    assert!((uh / umax - 0.5).abs() < 0.1, "{uh} vs {umax}");
}
