//! `fbi verify penalty-obstacle`: the penalty constraint of a beam at rest.
//!
//! Problem: the rigid obstacle of `foam-cases/obstacle` in steady flow
//! (inflow 1, slip walls, rho 1, mu 0.004) for eps over four decades
//! ([`obstacle_sweep`]). A penalty enforces K_FF u = 0 (the beam is at rest)
//! up to g = f / eps with a force f that tends to the Lagrange multiplier of
//! the exact constraint.
//! Reference: the penalty limit: the violation ||g|| falls like 1/eps and the
//! force eps ||g|| converges. (4C's own check of this constraint is
//! `fbi verify 4c-fluid-obstacle`, [`super::fourc_fluid_obstacle`].)
//! Checked ([`obstacle_report`]): log-log slope of the violation within 0.05
//! of -1, penalty force norm and net force changing < 1 % between the two
//! largest eps.

use anyhow::Context;
use nalgebra::Vector3;
use serde::Serialize;

use crate::beam::cases::{line_nodes, props};
use crate::beam::system::{BeamSpec, ElementType};
use crate::beam::BeamSystem;
use crate::coupling::coupler::{Coupler, CouplerParams};
use crate::fluid::{
    CouplingTerms, FluidBcs, FluidParams, FluidSolver, HookContext, LinearSolverKind,
    VelocityBc,
};
use crate::mesh::locate::CellBins;
use crate::mesh::HexMesh;
use crate::report::{Check, Report};

use super::log_slope;

/// A straight torsion-free beam (no conditions: the studies prescribe its
/// velocity, zero, directly).
fn rod(start: [f64; 3], end: [f64; 3], elements: usize) -> anyhow::Result<BeamSystem> {
    let spec = BeamSpec {
        name: "beam".into(),
        element: ElementType::TorsionFree,
        props: props(1e9, 1e3, 1.0),
        nodes: line_nodes(start, end, elements),
        triads: None,
    };
    Ok(BeamSystem::new(&[spec], &[])?)
}

/// One steady solution of the obstacle sweep.
#[derive(Clone, Debug, Serialize)]
pub struct ObstaclePoint {
    pub eps: f64,
    /// ||K_FF u - K_FB v_b||.
    pub violation: f64,
    /// eps ||K_FF u - K_FB v_b||.
    pub force_l2: f64,
    /// |sum eps g|: the drag on the obstacle.
    pub force_total: f64,
    pub newton_iterations: usize,
}

/// Steady obstacle flow on an `cells` box mesh of [0, 3] x [0, 1]^2 for
/// each eps (ascending; each solve starts from the previous one).
pub fn obstacle_sweep(
    cells: [usize; 3],
    elements: usize,
    eps: &[f64],
) -> anyhow::Result<Vec<ObstaclePoint>> {
    let mesh = HexMesh::structured_box(cells, [0.0; 3], [3.0, 1.0, 1.0]);
    let bcs = FluidBcs::default()
        .with("xmin", VelocityBc::constant([1.0, 0.0, 0.0]))
        .with("xmax", VelocityBc::ZeroTraction)
        .with("ymin", VelocityBc::Slip)
        .with("ymax", VelocityBc::Slip)
        .with("zmin", VelocityBc::Slip)
        .with("zmax", VelocityBc::Slip);
    let mut params = FluidParams {
        rho: 1.0,
        mu: 0.004,
        theta: 1.0,
        linear: LinearSolverKind::Direct,
        ..Default::default()
    };
    params.newton.max_iterations = 40;
    let mut fluid = FluidSolver::new(mesh.clone(), params, bcs)?;
    fluid.set_velocity(|_| Vector3::new(1.0, 0.0, 0.0));
    let bins = CellBins::new(&mesh)?;
    let beam = rod([1.5, 0.0, 0.5], [1.5, 0.5, 0.5], elements)?;
    let mut out = Vec::new();
    for &e in eps {
        let mut c = Coupler::new(&beam, &[], e, CouplerParams::default())?;
        c.update(&mesh, &bins, &beam, beam.state())?;
        let vb = vec![Vector3::zeros(); c.n_beam_vectors()];
        let terms = c.fluid_terms(1.0, &vb, &[], mesh.n_points());
        let mut hook = |_: &HookContext, t: &mut CouplingTerms| {
            t.blocks.extend_from_slice(&terms.blocks);
            t.forces.extend_from_slice(&terms.forces);
        };
        let st = fluid
            .solve_steady(&mut hook)
            .with_context(|| format!("steady obstacle flow, eps = {e}"))?;
        let n = c.constraint(&fluid.velocities(), &vb);
        out.push(ObstaclePoint {
            eps: e,
            violation: n.violation,
            force_l2: n.force_l2,
            force_total: n.force_total,
            newton_iterations: st.newton_iterations,
        });
    }
    Ok(out)
}

/// `fbi verify penalty-obstacle`.
pub fn penalty_obstacle() -> anyhow::Result<Report> {
    let eps = [1e2, 1e3, 1e4, 1e5, 1e6];
    let sweep = obstacle_sweep([24, 8, 8], 8, &eps)?;
    let mut r = obstacle_report("penalty-obstacle", &sweep);
    r.detail("mesh", "24 x 8 x 8, h = 1/8; beam of 8 TF elements");
    Ok(r)
}

/// The checks of an obstacle sweep: slope of the violation over the two
/// largest eps, relative change of the force norm there.
pub fn obstacle_report(name: &str, sweep: &[ObstaclePoint]) -> Report {
    let mut r = Report::new(name);
    let n = sweep.len();
    let (a, b) = (&sweep[n - 2], &sweep[n - 1]);
    let slope = log_slope(&[a.eps, b.eps], &[a.violation, b.violation]);
    let change = (b.force_l2 - a.force_l2).abs() / b.force_l2;
    let change_total = (b.force_total - a.force_total).abs() / b.force_total;
    r.check(Check::at_most(
        "violation ~ 1/eps: |slope + 1| over the two largest eps",
        (slope + 1.0).abs(),
        0.05,
    ));
    r.check(Check::at_most(
        "penalty force norm: relative change, two largest eps",
        change,
        0.01,
    ));
    r.check(Check::at_most(
        "net penalty force (drag): relative change, two largest eps",
        change_total,
        0.01,
    ));
    r.detail("sweep", sweep);
    r.detail(
        "violation_slope_all",
        log_slope(
            &sweep.iter().map(|p| p.eps).collect::<Vec<_>>(),
            &sweep.iter().map(|p| p.violation).collect::<Vec<_>>(),
        ),
    );
    r.detail("violation_slope_last", slope);
    r.plot(
        &crate::verify::verify_dir(name).join(format!("{name}.svg")),
        crate::output::plot::study(
            format!("{name}: constraint violation against the penalty (slope {slope:.3})"),
            "eps",
            "||K_FF u - K_FB v_b||",
            vec![(
                "violation".into(),
                sweep.iter().map(|p| (p.eps, p.violation)).collect(),
            )],
        ),
    );
    r
}
