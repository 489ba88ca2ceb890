//! `fbi verify slip-flux`: slip walls conserve the flux.
//!
//! Problem: a 3x1x1 channel with slip on all four lateral walls, axis-aligned
//! and rotated out of the coordinate axes ([`slip_channel_fluxes`]), and a
//! quarter-annulus bend with curved slip walls ([`slip_bend_fluxes`]).
//! Reference: conservation of mass: with consistent nodal normals no flux
//! leaves through a slip wall.
//! Checked: |outflow - inflow| / inflow <= 1e-8 in all three, and the flux
//! through the curved walls <= 1e-8 of the inflow.

use std::sync::Arc;

use nalgebra::{Point3, Rotation3, Vector3};

use crate::fluid::bc::{FluidBcs, VelocityBc};
use crate::fluid::solver::{FluidParams, FluidSolver};
use crate::fluid::FluidError;
use crate::mesh::HexMesh;
use crate::report::{Check, Report};

/// Inflow and outflow of a 3x1x1 channel with slip lateral walls and a
/// non-uniform inlet profile, the box rotated by `rotation` (so the walls
/// need not be coordinate planes). Returns (inflow, outflow, unknowns).
pub fn slip_channel_fluxes(
    n: [usize; 3],
    rotation: Rotation3<f64>,
) -> Result<(f64, f64, usize), FluidError> {
    let mut mesh = HexMesh::structured_box(n, [0.0; 3], [3.0, 1.0, 1.0]);
    for p in &mut mesh.points {
        *p = rotation * *p;
    }
    let inv = rotation.inverse();
    let rot = rotation;
    let profile: crate::fluid::bc::SpaceTimeField = Arc::new(move |x: &Point3<f64>, _t: f64| {
        let l = inv * x;
        let ux = 0.5 + 16.0 * l.y * (1.0 - l.y) * l.z * (1.0 - l.z) + 0.3 * l.y;
        rot * Vector3::new(ux, 0.0, 0.0)
    });
    let params = FluidParams {
        rho: 1.0,
        mu: 0.01,
        theta: 1.0,
        ..Default::default()
    };
    let bcs = FluidBcs::default()
        .with("xmin", VelocityBc::DirichletField(profile))
        .with("xmax", VelocityBc::ZeroTraction)
        .with("ymin", VelocityBc::Slip)
        .with("ymax", VelocityBc::Slip)
        .with("zmin", VelocityBc::Slip)
        .with("zmax", VelocityBc::Slip);
    let mut s = FluidSolver::new(mesh, params, bcs)?;
    for _ in 0..3 {
        s.step(0.1)?;
    }
    let q_in = -s.patch_flux("xmin").expect("patch");
    let q_out = s.patch_flux("xmax").expect("patch");
    Ok((q_in, q_out, s.n_dofs()))
}

/// A quarter-annulus bend, radii 1 and 2, height 1, `n = [n_phi, n_r, n_z]`
/// cells: slip on both curved walls and on the two flat ones, inlet profile
/// `4 (r-1)(2-r)` along the bend at phi = 0, zero traction at phi = pi/2.
/// Returns (inflow, outflow, flux through the inner and outer curved walls).
pub fn slip_bend_fluxes(n: [usize; 3]) -> Result<(f64, f64, f64, f64), FluidError> {
    let mut mesh = HexMesh::structured_box(n, [0.0; 3], [1.0; 3]);
    for p in &mut mesh.points {
        let (phi, r) = (p.x * std::f64::consts::FRAC_PI_2, 1.0 + p.y);
        *p = Point3::new(r * phi.sin(), r * phi.cos(), p.z);
    }
    let profile: crate::fluid::bc::SpaceTimeField = Arc::new(|x: &Point3<f64>, _t: f64| {
        let r = (x.x * x.x + x.y * x.y).sqrt();
        Vector3::new(4.0 * (r - 1.0) * (2.0 - r), 0.0, 0.0)
    });
    let params = FluidParams {
        rho: 1.0,
        mu: 0.01,
        theta: 1.0,
        ..Default::default()
    };
    let bcs = FluidBcs::default()
        .with("xmin", VelocityBc::DirichletField(profile))
        .with("xmax", VelocityBc::ZeroTraction)
        .with("ymin", VelocityBc::Slip)
        .with("ymax", VelocityBc::Slip)
        .with("zmin", VelocityBc::Slip)
        .with("zmax", VelocityBc::Slip);
    let mut s = FluidSolver::new(mesh, params, bcs)?;
    for _ in 0..3 {
        s.step(0.1)?;
    }
    let f = |p: &str| s.patch_flux(p).expect("patch");
    Ok((-f("xmin"), f("xmax"), f("ymin"), f("ymax")))
}

/// `fbi verify slip-flux`: outflow = inflow to solver tolerance with slip
/// lateral walls, axis-aligned, rotated, and on the curved walls of a bend.
pub fn slip_flux() -> anyhow::Result<Report> {
    let mut r = Report::new("slip-flux");
    let cases = [
        ("aligned", Rotation3::identity()),
        ("rotated", Rotation3::from_euler_angles(0.3, -0.5, 0.8)),
    ];
    for (name, rot) in cases {
        let (qi, qo, n) = slip_channel_fluxes([12, 4, 4], rot)?;
        r.check(Check::at_most(
            format!("|outflow - inflow| / inflow, {name}"),
            ((qo - qi) / qi).abs(),
            1e-8,
        ));
        r.detail(
            name,
            serde_json::json!({"inflow": qi, "outflow": qo, "unknowns": n}),
        );
    }
    let (qi, qo, q_inner, q_outer) = slip_bend_fluxes([12, 4, 2])?;
    r.check(Check::at_most(
        "|outflow - inflow| / inflow, curved bend",
        ((qo - qi) / qi).abs(),
        1e-8,
    ));
    r.check(Check::at_most(
        "|flux through the curved walls| / inflow",
        (q_inner.abs() + q_outer.abs()) / qi,
        1e-8,
    ));
    r.detail(
        "bend",
        serde_json::json!({"inflow": qi, "outflow": qo, "inner_wall": q_inner, "outer_wall": q_outer}),
    );
    Ok(r)
}
