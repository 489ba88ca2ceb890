//! `fbi verify duct`: steady Poiseuille flow in a square duct.
//!
//! Problem: the duct [-a, a]^2, a = 0.5, driven by a pressure drop (traction
//! `mu du/dn - p n = -p0 n` at inlet and outlet, no-slip walls), 4x4, 8x8 and
//! 16x16 cells across ([`duct_run`]).
//! Reference: the series solution for the flow rate ([`duct_flow_rate`]).
//! Checked: relative flow-rate error <= 1 % at 16x16 and at least halving per
//! refinement (O(h^2)).

use std::time::Instant;

use serde::Serialize;

use crate::fluid::bc::{FluidBcs, TimeFunction, VelocityBc};
use crate::fluid::exact::duct_flow_rate;
use crate::fluid::linear::LinearSolverKind;
use crate::fluid::solver::{FluidParams, FluidSolver, NoCoupling};
use crate::fluid::FluidError;
use crate::mesh::HexMesh;
use crate::report::{Check, Report};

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
    r.plot(
        &crate::verify::verify_dir("duct").join("duct.svg"),
        crate::output::plot::study(
            "square duct: flow-rate error against the series solution",
            "cells across the section",
            "|Q - Q_ref| / Q_ref",
            vec![(
                "native Q1-Q1".into(),
                runs.iter()
                    .map(|x| (x.cells_across as f64, x.relative_error))
                    .collect(),
            )],
        ),
    );
    Ok(r)
}
