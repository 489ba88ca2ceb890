//! Verifications and the step benchmark of the native fluid.
//!
//! - [`ethier_steinman`]: the exact unsteady 3D solution of Ethier &
//!   Steinman (1994) on [-1, 1]^3, Dirichlet data from the exact solution on
//!   all six faces, Crank–Nicolson with dt proportional to h so that the
//!   O(dt^2) time error stays below the O(h^2) space error. Q1-Q1 should give
//!   velocity L2 rate 2 and pressure L2 rate >= 1 (1.5 is typical).
//!   With the pressure implicit in the theta scheme, p_{n+1} approximates
//!   p(t_n + theta dt); it is compared there.
//! - [`duct`]: steady Poiseuille flow in a square duct [-a, a]^2 driven by
//!   a pressure drop (traction `mu du/dn - p n = -p0 n` at inlet and outlet,
//!   no-slip walls); flow rate against the series solution, error O(h^2).
//! - [`slip_flux`]: a channel box with slip on all four lateral walls (also
//!   rotated out of the coordinate axes) and a quarter-annulus bend with
//!   curved slip walls conserve the flux to solver tolerance (consistent
//!   nodal normals).
//!
//! The step benchmarks live in [`crate::bench::fluid`].

use std::sync::Arc;
use std::time::Instant;

use nalgebra::{Point3, Rotation3, Vector3};
use serde::Serialize;

use crate::fluid::bc::{FluidBcs, PressureReference, TimeFunction, VelocityBc};
use crate::fluid::exact::{duct_flow_rate, EthierSteinman};
use crate::fluid::linear::LinearSolverKind;
use crate::fluid::solver::{FluidParams, FluidSolver, NoCoupling};
use crate::fluid::FluidError;
use crate::mesh::trilinear::Trilinear;
use crate::mesh::{hex8_shape, HexMesh};
use crate::report::{Check, Report};

/// 3-point Gauss rule on [-1, 1].
const G3: [(f64, f64); 3] = [
    (-0.774_596_669_241_483_4, 5.0 / 9.0),
    (0.0, 8.0 / 9.0),
    (0.774_596_669_241_483_4, 5.0 / 9.0),
];

/// L2 norms of (u_h - u) and of the mean-free pressure difference, with the
/// 3x3x3 Gauss rule per cell. `dofs` interleaved (u, v, w, p).
pub fn l2_errors(
    mesh: &HexMesh,
    dofs: &[f64],
    u: &dyn Fn(&Point3<f64>) -> Vector3<f64>,
    p: &dyn Fn(&Point3<f64>) -> f64,
) -> (f64, f64) {
    // Pass 1: means; pass 2: errors.
    let mut vol = 0.0;
    let (mut mean_h, mut mean_e) = (0.0, 0.0);
    let mut eu = 0.0;
    let mut samples = Vec::new();
    for cell in &mesh.cells {
        let xe = cell.map(|n| mesh.points[n].coords);
        let jacobian = Trilinear::new(&cell.map(|n| mesh.points[n]));
        for &(c, wc) in &G3 {
            for &(b, wb) in &G3 {
                for &(a, wa) in &G3 {
                    let det = jacobian.jacobian([a, b, c]).determinant();
                    let n = hex8_shape([a, b, c]);
                    let mut x = Vector3::zeros();
                    let mut uh = Vector3::zeros();
                    let mut ph = 0.0;
                    for k in 0..8 {
                        x += n[k] * xe[k];
                        let d = &dofs[4 * cell[k]..4 * cell[k] + 4];
                        uh += n[k] * Vector3::new(d[0], d[1], d[2]);
                        ph += n[k] * d[3];
                    }
                    let w = det * wa * wb * wc;
                    let xp = Point3::from(x);
                    eu += w * (uh - u(&xp)).norm_squared();
                    let pe = p(&xp);
                    vol += w;
                    mean_h += w * ph;
                    mean_e += w * pe;
                    samples.push((w, ph, pe));
                }
            }
        }
    }
    mean_h /= vol;
    mean_e /= vol;
    let ep: f64 = samples
        .iter()
        .map(|(w, ph, pe)| w * ((ph - mean_h) - (pe - mean_e)).powi(2))
        .sum();
    (eu.sqrt(), ep.sqrt())
}

/// One Ethier–Steinman run.
#[derive(Clone, Debug, Serialize)]
pub struct EthierSteinmanRun {
    pub cells_per_side: usize,
    pub h: f64,
    pub unknowns: usize,
    pub dt: f64,
    pub steps: usize,
    pub velocity_l2_error: f64,
    pub pressure_l2_error: f64,
    pub newton_iterations: usize,
    pub linear_iterations: usize,
    pub linear_solver: &'static str,
    pub seconds: f64,
}

/// Ethier–Steinman on an n^3 mesh of [-1, 1]^3 with nu = `nu`, Crank–Nicolson,
/// `steps` steps to `t_end`.
pub fn ethier_steinman_run(
    n: usize,
    nu: f64,
    t_end: f64,
    steps: usize,
    linear: LinearSolverKind,
) -> Result<EthierSteinmanRun, FluidError> {
    let t0 = Instant::now();
    let es = EthierSteinman { nu };
    let mesh = HexMesh::structured_box([n; 3], [-1.0; 3], [1.0; 3]);
    let params = FluidParams {
        rho: 1.0,
        mu: nu,
        theta: 0.5,
        linear,
        ..Default::default()
    };
    let field: crate::fluid::bc::SpaceTimeField =
        Arc::new(move |x: &Point3<f64>, t: f64| es.velocity(x, t));
    let mut bcs = FluidBcs {
        pressure_reference: PressureReference::Auto,
        ..Default::default()
    };
    for p in ["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"] {
        bcs = bcs.with(p, VelocityBc::DirichletField(field.clone()));
    }
    let mut s = FluidSolver::new(mesh, params, bcs)?;
    s.set_velocity(|x| es.velocity(x, 0.0));
    s.set_pressure(|x| es.pressure(x, 0.0));
    let dt = t_end / steps as f64;
    let (mut newton, mut lin) = (0, 0);
    for _ in 0..steps {
        let st = s.step(dt)?;
        newton += st.newton_iterations;
        lin += st.linear_iterations.iter().sum::<usize>();
    }
    let t = s.time();
    let t_p = t - 0.5 * dt;
    let (eu, ep) = l2_errors(s.mesh(), &s.state().dofs, &|x| es.velocity(x, t), &|x| {
        es.pressure(x, t_p)
    });
    Ok(EthierSteinmanRun {
        cells_per_side: n,
        h: 2.0 / n as f64,
        unknowns: s.n_dofs(),
        dt,
        steps,
        velocity_l2_error: eu,
        pressure_l2_error: ep,
        newton_iterations: newton,
        linear_iterations: lin,
        linear_solver: s.linear_solver_name(),
        seconds: t0.elapsed().as_secs_f64(),
    })
}

fn rate(e_coarse: f64, e_fine: f64, h_coarse: f64, h_fine: f64) -> f64 {
    (e_coarse / e_fine).ln() / (h_coarse / h_fine).ln()
}

/// Runs the Ethier–Steinman study on `meshes` (cells per side), nu = 1,
/// t_end = 0.2, dt = t_end / (n/2) (so dt = h/5), and checks the rates
/// between the two finest meshes.
pub fn ethier_steinman_study(meshes: &[usize]) -> anyhow::Result<Report> {
    let (nu, t_end) = (1.0, 0.2);
    let mut runs = Vec::new();
    for &n in meshes {
        runs.push(ethier_steinman_run(
            n,
            nu,
            t_end,
            (n / 2).max(1),
            LinearSolverKind::Auto,
        )?);
    }
    let mut r = Report::new("ethier-steinman");
    let rates: Vec<(f64, f64)> = runs
        .windows(2)
        .map(|w| {
            (
                rate(
                    w[0].velocity_l2_error,
                    w[1].velocity_l2_error,
                    w[0].h,
                    w[1].h,
                ),
                rate(
                    w[0].pressure_l2_error,
                    w[1].pressure_l2_error,
                    w[0].h,
                    w[1].h,
                ),
            )
        })
        .collect();
    let (ru, rp) = *rates.last().expect("at least two meshes");
    r.check(Check::at_least("velocity L2 rate (two finest)", ru, 1.8));
    r.check(Check::at_least(
        "pressure L2 rate, mean removed (two finest)",
        rp,
        1.0,
    ));
    r.detail("nu", nu)
        .detail("t_end", t_end)
        .detail("theta", 0.5);
    r.detail("runs", &runs);
    r.detail(
        "velocity_rates",
        rates.iter().map(|x| x.0).collect::<Vec<_>>(),
    );
    r.detail(
        "pressure_rates",
        rates.iter().map(|x| x.1).collect::<Vec<_>>(),
    );
    Ok(r)
}

/// `fbi verify ethier-steinman`: meshes 4^3, 8^3, 16^3 and, with
/// FBI_FLUID_ES32=1, 32^3 (ILU(0)-GMRES, several minutes).
pub fn ethier_steinman() -> anyhow::Result<Report> {
    let mut meshes = vec![4, 8, 16];
    if std::env::var("FBI_FLUID_ES32")
        .map(|v| v == "1")
        .unwrap_or(false)
    {
        meshes.push(32);
    }
    ethier_steinman_study(&meshes)
}

/// One duct run.
#[derive(Clone, Debug, Serialize)]
pub struct DuctRun {
    pub cells_across: usize,
    pub unknowns: usize,
    /// Flux through the outlet patch.
    pub flow_rate_outlet: f64,
    /// Minus the flux through the inlet patch.
    pub flow_rate_inlet: f64,
    pub relative_error: f64,
    pub newton_iterations: usize,
    pub seconds: f64,
}

/// Steady duct flow: cross-section [-a, a]^2 with a = 0.5 and `n` x `n`
/// cells, length n/4 cells of the same size (at least 2), mu = 1, rho = 1,
/// pressure drop G L with G = 1.
pub fn duct_run(n: usize, linear: LinearSolverKind) -> Result<DuctRun, FluidError> {
    let t0 = Instant::now();
    let (a, g, mu) = (0.5, 1.0, 1.0);
    let h = 2.0 * a / n as f64;
    let nx = (n / 4).max(2);
    let len = nx as f64 * h;
    let mesh = HexMesh::structured_box([nx, n, n], [0.0, -a, -a], [len, a, a]);
    let params = FluidParams {
        rho: 1.0,
        mu,
        theta: 1.0,
        linear,
        ..Default::default()
    };
    let bcs = FluidBcs::default()
        .with(
            "xmin",
            VelocityBc::Pressure(TimeFunction::Constant(g * len)),
        )
        .with("xmax", VelocityBc::ZeroTraction)
        .with("ymin", VelocityBc::NoSlip)
        .with("ymax", VelocityBc::NoSlip)
        .with("zmin", VelocityBc::NoSlip)
        .with("zmax", VelocityBc::NoSlip);
    let mut s = FluidSolver::new(mesh, params, bcs)?;
    let st = s.solve_steady(&mut NoCoupling)?;
    let q_out = s.patch_flux("xmax").expect("patch exists");
    let q_in = -s.patch_flux("xmin").expect("patch exists");
    let q = duct_flow_rate(a, g, mu);
    Ok(DuctRun {
        cells_across: n,
        unknowns: s.n_dofs(),
        flow_rate_outlet: q_out,
        flow_rate_inlet: q_in,
        relative_error: (q_out - q).abs() / q,
        newton_iterations: st.newton_iterations,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// `fbi verify duct`: 4x4, 8x8, 16x16 cross-sections; flow rate within 1 % at
/// 16x16 and the error falling under refinement.
pub fn duct() -> anyhow::Result<Report> {
    let runs: Vec<DuctRun> = [4, 8, 16]
        .iter()
        .map(|&n| duct_run(n, LinearSolverKind::Auto))
        .collect::<Result<_, _>>()?;
    let mut r = Report::new("duct");
    let e: Vec<f64> = runs.iter().map(|x| x.relative_error).collect();
    r.check(Check::at_most(
        "flow rate relative error at 16x16",
        e[2],
        0.01,
    ));
    r.check(Check::at_most("error ratio 8x8 / 4x4", e[1] / e[0], 0.5));
    r.check(Check::at_most("error ratio 16x16 / 8x8", e[2] / e[1], 0.5));
    r.detail("reference_flow_rate", duct_flow_rate(0.5, 1.0, 1.0));
    r.detail("runs", &runs);
    r.detail(
        "rates",
        e.windows(2)
            .map(|w| (w[0] / w[1]).log2())
            .collect::<Vec<_>>(),
    );
    Ok(r)
}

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
