//! Component-wise velocity conditions (`VelocityBc::Components`, OpenFOAM's
//! `directionMixed`): the fixed components hold their data, the free ones
//! keep their momentum equation with the natural condition, and where
//! patches meet the node takes the documented union.

mod common;

use fbi::fluid::{FluidBcs, FluidError, FluidParams, FluidSolver, VelocityBc};
use fbi::mesh::HexMesh;
use nalgebra::Vector3;
use std::sync::Arc;

/// 4C's channel walls (`fbi_fluid_obstacle`): v and w fixed to 0, u free.
fn walls_fix_v_w() -> VelocityBc {
    VelocityBc::components([false, true, true], [0.0; 3])
}

fn max_deviation(s: &FluidSolver, u: Vector3<f64>) -> f64 {
    s.velocities()
        .iter()
        .map(|v| (v - u).norm())
        .fold(0.0, f64::max)
}

/// A uniform stream started from rest satisfies walls that fix only v and w
/// (u is free with zero shear), so it is the exact discrete solution after
/// every step, for backward Euler and Crank–Nicolson; with no-slip walls the
/// same start is visibly not uniform (the control that the condition acts).
#[test]
fn walls_fixing_v_and_w_keep_a_uniform_stream_uniform() {
    let mesh = HexMesh::structured_box([6, 3, 3], [0.0; 3], [3.0, 1.0, 1.0]);
    for (wall, uniform) in [(walls_fix_v_w(), true), (VelocityBc::NoSlip, false)] {
        for theta in [1.0, 0.5] {
            let mut bcs = FluidBcs::default()
                .with("xmin", VelocityBc::constant([1.0, 0.0, 0.0]))
                .with("xmax", VelocityBc::ZeroTraction);
            for p in ["ymin", "ymax", "zmin", "zmax"] {
                bcs = bcs.with(p, wall.clone());
            }
            let mut s = FluidSolver::new(mesh.clone(), common::tight_fluid(theta), bcs).unwrap();
            for _ in 0..3 {
                s.step(0.01).unwrap();
                let dev = max_deviation(&s, Vector3::new(1.0, 0.0, 0.0));
                eprintln!(
                    "{wall:?}, theta {theta}, t {:.2}: max |u - (1, 0, 0)| = {dev:.2e}",
                    s.time()
                );
                if uniform {
                    assert!(dev < 1e-11, "theta {theta}: {dev:e}");
                } else {
                    assert!(dev > 0.1, "theta {theta}: {dev:e}");
                }
            }
        }
    }
}

/// Plane Couette flow u = (y, 0, 0), p = 0 between a no-slip floor and a
/// lid that fixes u_x = 1 and u_y = 0 but leaves u_z free; the side walls
/// z = 0, 1 fix only w, leaving u_x (= y there, not 0) free. The flow lies
/// in the Q1 space, so the steady discrete solution is exact.
#[test]
fn couette_flow_under_a_lid_that_fixes_two_components() {
    let mesh = HexMesh::structured_box([3, 4, 2], [0.0; 3], [1.0, 1.0, 0.5]);
    let exact = |y: f64| Vector3::new(y, 0.0, 0.0);
    let bcs = FluidBcs::default()
        .with(
            "xmin",
            VelocityBc::DirichletField(Arc::new(move |x, _| exact(x.y))),
        )
        .with("xmax", VelocityBc::ZeroTraction)
        .with("ymin", VelocityBc::NoSlip)
        .with(
            "ymax",
            VelocityBc::components([true, true, false], [1.0, 0.0, 0.0]),
        )
        .with(
            "zmin",
            VelocityBc::components([false, false, true], [0.0; 3]),
        )
        .with(
            "zmax",
            VelocityBc::components([false, false, true], [0.0; 3]),
        );
    // Viscous (Re = 1): Newton from rest converges; the exact flow does
    // not depend on mu.
    let params = FluidParams {
        mu: 1.0,
        ..common::tight_fluid(1.0)
    };
    let mut s = FluidSolver::new(mesh.clone(), params, bcs).unwrap();
    s.solve_steady(&mut fbi::fluid::NoCoupling).unwrap();
    let err = mesh
        .points
        .iter()
        .enumerate()
        .map(|(n, x)| (s.velocity(n) - exact(x.y)).norm())
        .fold(0.0, f64::max);
    let p = s.pressures().iter().fold(0.0f64, |m, p| m.max(p.abs()));
    eprintln!("Couette: max |u - u_exact| = {err:.2e}, max |p| = {p:.2e}");
    assert!(err < 1e-10 && p < 1e-10, "{err:e} {p:e}");
    // The lid's free component and the side walls' free u_x are free,
    // not zero: u_x = y on the side walls.
    let side = mesh
        .points
        .iter()
        .position(|x| x.z == 0.0 && (x.y - 0.5).abs() < 1e-12)
        .unwrap();
    assert!((s.velocity(side).x - 0.5).abs() < 1e-10);
}

/// Where a component-wise wall meets an axis-aligned slip wall the node
/// fixes the union (the slip normal component to 0), so the uniform stream
/// stays exact; a slip wall that is not axis-aligned has no component form
/// at such a node and is refused, naming both patches.
#[test]
fn components_meet_slip_walls_by_the_documented_rule() {
    let bcs = |ywall: VelocityBc| {
        FluidBcs::default()
            .with("xmin", VelocityBc::constant([1.0, 0.0, 0.0]))
            .with("xmax", VelocityBc::ZeroTraction)
            .with("ymin", ywall.clone())
            .with("ymax", ywall)
            .with("zmin", VelocityBc::Slip)
            .with("zmax", VelocityBc::Slip)
    };
    let mesh = HexMesh::structured_box([4, 2, 2], [0.0; 3], [2.0, 1.0, 1.0]);
    let mut s = FluidSolver::new(mesh.clone(), common::tight_fluid(0.5), bcs(walls_fix_v_w())).unwrap();
    s.step(0.01).unwrap();
    let dev = max_deviation(&s, Vector3::new(1.0, 0.0, 0.0));
    assert!(dev < 1e-11, "{dev:e}");
    let mut tilted = mesh;
    for x in &mut tilted.points {
        x.z += 0.3 * x.y;
    }
    match FluidSolver::new(tilted, common::tight_fluid(0.5), bcs(walls_fix_v_w())) {
        Err(FluidError::UnsupportedBc { patch, reason }) => {
            assert!(
                patch.starts_with('z') && reason.contains("'ymin'") || reason.contains("'ymax'"),
                "{patch}: {reason}"
            );
            assert!(reason.contains("not along an axis"), "{reason}");
        }
        other => panic!("{:?}", other.map(|_| ())),
    }
}

/// The same `0/U` on both fluid paths: walls written as OpenFOAM's
/// `directionMixed` fixing v and w (4C's channel walls) run natively and in
/// pimpleFoam with the beam sidecar; on both the walls hold u_y = u_z = 0
/// and let u_x slide (nonzero there), and the obstacle has a drag on both
/// (their sizes differ as the two paths' penalties do at h = 1/4: 0.10
/// and 0.68 at t = 0.1, see `fbi compare`).
#[test]
fn direction_mixed_walls_run_on_both_paths() {
    let (_t, case) = common::copy_case(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/obstacle-small"),
    );
    let u = case.join("0/U");
    let text = std::fs::read_to_string(&u).unwrap().replace(
        "walls  { type slip; }",
        "walls  { type directionMixed; refValue uniform (0 0 0); refGradient uniform (0 0 0); \
         valueFraction uniform (0 0 0 1 0 1); value uniform (0 0 0); }",
    );
    std::fs::write(&u, text).unwrap();
    common::set_control(&case, "endTime", "0.1");
    common::fbi_run_ok(&case, &[]);
    let native = common::MonitorCsv::read(&case).column("force_x");
    let drag_native = *native.last().unwrap();
    assert!(drag_native > 0.0, "{native:?}");
    if !common::have_adapter("direction_mixed_walls_run_on_both_paths") {
        return;
    }
    common::fbi_run_ok(&case, &["--fluid", "openfoam"]);
    let m = fbi::output::MonitorTable::read(&case.join("fbi/openfoam/monitor.csv")).unwrap();
    let drag_foam = *m.column("force_x").unwrap().last().unwrap();
    eprintln!("drag at t = 0.1: native {drag_native:.4e}, OpenFOAM {drag_foam:.4e}");
    assert!(drag_foam > 0.0, "{drag_foam}");
    let field: fbi::foam::field::VolField<[f64; 3]> =
        fbi::foam::field::read_vol_field(case.join("0.1/U")).unwrap();
    let walls = field.patch("walls").unwrap();
    let values = match walls.value.as_ref().unwrap() {
        fbi::foam::field::FieldData::Nonuniform(v) => v.clone(),
        fbi::foam::field::FieldData::Uniform(v) => vec![*v],
    };
    let max_yz = values
        .iter()
        .map(|v| v[1].abs().max(v[2].abs()))
        .fold(0.0, f64::max);
    let max_x = values.iter().map(|v| v[0].abs()).fold(0.0, f64::max);
    eprintln!("OpenFOAM walls at t = 0.1: max |u_x| {max_x:.3e}, max |u_y|, |u_z| {max_yz:.1e}");
    assert!(max_yz < 1e-12 && max_x > 0.1, "{max_x} {max_yz}");
}
