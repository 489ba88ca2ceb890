//! `fbi verify ethier-steinman`: the exact unsteady 3D Navier-Stokes solution.
//!
//! Problem: Ethier & Steinman (1994) on [-1, 1]^3, Dirichlet data from the
//! exact solution on all six faces, Crank-Nicolson with dt proportional to h
//! so that the O(dt^2) time error stays below the O(h^2) space error; meshes
//! 4^3, 8^3, 16^3 (32^3 with `FBI_FLUID_ES32=1`).
//! Reference: the exact velocity and pressure ([`EthierSteinman`]). With the
//! pressure implicit in the theta scheme, p_{n+1} approximates
//! p(t_n + theta dt); it is compared there.
//! Checked: on the two finest meshes the velocity L2 rate is >= 1.8 and the
//! mean-free pressure L2 rate >= 1 (Q1-Q1: 2 and typically 1.5)
//! ([`ethier_steinman_study`], [`l2_errors`]).

use std::sync::Arc;
use std::time::Instant;

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use crate::fluid::bc::{FluidBcs, PressureReference, VelocityBc};
use crate::fluid::exact::EthierSteinman;
use crate::fluid::linear::LinearSolverKind;
use crate::fluid::solver::{FluidParams, FluidSolver};
use crate::fluid::FluidError;
use crate::mesh::trilinear::Trilinear;
use crate::mesh::{hex8_shape, HexMesh};
use crate::report::{Check, Report};

/// L2 norms of (u_h - u) and of the mean-free pressure difference, with the
/// 3x3x3 Gauss rule per cell. `dofs` interleaved (u, v, w, p).
pub fn l2_errors(
    mesh: &HexMesh,
    dofs: &[f64],
    u: &dyn Fn(&Point3<f64>) -> Vector3<f64>,
    p: &dyn Fn(&Point3<f64>) -> f64,
) -> (f64, f64) {
    let (gx, gw) = crate::quadrature::gauss_legendre(3);
    let g3: Vec<(f64, f64)> = gx.into_iter().zip(gw).collect();
    // Pass 1: means; pass 2: errors.
    let mut vol = 0.0;
    let (mut mean_h, mut mean_e) = (0.0, 0.0);
    let mut eu = 0.0;
    let mut samples = Vec::new();
    for cell in &mesh.cells {
        let xe = cell.map(|n| mesh.points[n].coords);
        let jacobian = Trilinear::new(&cell.map(|n| mesh.points[n]));
        for &(c, wc) in &g3 {
            for &(b, wb) in &g3 {
                for &(a, wa) in &g3 {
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
    r.plot(
        &crate::verify::verify_dir("ethier-steinman").join("ethier-steinman.svg"),
        crate::output::plot::study(
            format!("Ethier-Steinman, nu = {nu}, t = {t_end}: L2 errors against h (rates {ru:.2}, {rp:.2})"),
            "h",
            "L2 error",
            vec![
                ("velocity".into(), runs.iter().map(|x| (x.h, x.velocity_l2_error)).collect()),
                ("pressure (mean removed)".into(), runs.iter().map(|x| (x.h, x.pressure_l2_error)).collect()),
            ],
        ),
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
