//! Unsteady Stokes (`convection: false`): the equations are linear, so a
//! step is exactly one linear solve, and it agrees with a solve iterated
//! to convergence to the linear solver's tolerance.

use fbi::fluid::{FluidBcs, FluidParams, FluidSolver, NewtonParams, TimeFunction, VelocityBc};
use fbi::mesh::HexMesh;

fn channel(newton: NewtonParams) -> FluidSolver {
    // 24 x 8 x 8 cells: 8.1k unknowns, above the direct-solver limit, so the
    // default (block-preconditioned FGMRES, rtol 1e-8) is what is tested.
    let mesh = HexMesh::structured_box([24, 8, 8], [0.0; 3], [3.0, 1.0, 1.0]);
    let ramp = TimeFunction::expression("0.5*(1-cos(10*pi*t))").unwrap();
    let bcs = FluidBcs::default()
        .with("xmin", VelocityBc::scaled([1.0, 0.0, 0.0], &ramp))
        .with("xmax", VelocityBc::ZeroTraction)
        .with("ymin", VelocityBc::NoSlip)
        .with("ymax", VelocityBc::NoSlip)
        .with("zmin", VelocityBc::Slip)
        .with("zmax", VelocityBc::Slip);
    let params = FluidParams {
        rho: 1.0,
        mu: 0.004,
        theta: 0.5,
        convection: false,
        newton,
        ..Default::default()
    };
    FluidSolver::new(mesh, params, bcs).unwrap()
}

#[test]
fn stokes_step_is_one_linear_solve_and_matches_the_converged_solve() {
    let mut one = channel(NewtonParams::default());
    // Reference: the same linear system solved three times in a row (each
    // solve reduces the residual by the solver's 1e-8).
    let mut converged = channel(NewtonParams {
        fixed_iterations: Some(3),
        ..Default::default()
    });
    assert_eq!(one.linear_solver_name(), "fgmres-block");
    let dt = 1e-2;
    for _ in 0..3 {
        let s = one.step(dt).unwrap();
        assert_eq!(s.newton_iterations, 1, "{s:?}");
        assert_eq!(s.profile.newton_iterations, 1);
        assert_eq!(s.profile.linear_solves, 1);
        assert_eq!(s.linear_iterations.len(), 1);
        let c = converged.step(dt).unwrap();
        assert_eq!(c.newton_iterations, 3);
    }
    let (a, b) = (one.state().dofs.clone(), converged.state().dofs.clone());
    let vel = |x: &[f64]| -> Vec<f64> { x.chunks(4).flat_map(|c| c[..3].to_vec()).collect() };
    let (ua, ub) = (vel(&a), vel(&b));
    let scale = ub.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.1, "the ramp drives the flow: max |u| = {scale}");
    let diff = ua
        .iter()
        .zip(&ub)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    // Solver tolerance 1e-8 on the residual; the error it leaves in u is
    // below 1e-6 of max |u| (measured 1e-8 .. 1e-7).
    assert!(
        diff <= 1e-6 * scale,
        "one solve vs converged: {diff:e} (max |u| {scale})"
    );
}
