//! `fbi bench obstacle-convergence`: the steady obstacle under mesh refinement.
//!
//! [`obstacle_convergence`]: the obstacle case (`foam-cases/obstacle`:
//! channel 3 x 1 x 1, inflow 1, slip walls, rho 1, mu 0.004, the rigid
//! beam at x = 1.5, z = 0.5, y in [0, 0.5], eps = 1e4) solved for its
//! steady state (Newton on the steady equations with the inlet at full
//! speed) at h = 1/4, 1/8, 1/16 and 1/32 (`FBI_BENCH_OBSTACLE_32=0`
//! stops at 1/16). The u_x profile along the channel line
//! y = 0.25, z = 0.5 (it crosses the beam at x = 1.5) is sampled at 385
//! points and compared, in the L2 norm over the line, with the finest
//! solution of the run: the reference is the finest mesh computed, so its
//! own error is not measured and the error of the next-finer mesh is
//! relative to it. Wall time and peak memory (VmHWM of this process,
//! reset before each mesh) per mesh.
//!
//! The OpenFOAM column: the same case on the same meshes by `fbi run
//! CASE --fluid openfoam` in a child process ([`openfoam`](super::openfoam)): pimpleFoam
//! from rest to t = 20 (`FBI_BENCH_OPENFOAM_END`) at deltaT = 0.16 h
//! (Courant 0.16), the profile of the last written time (OpenFOAM's cell
//! values interpolated to the line as `fbi compare` does), its L2 error
//! against the native finest mesh and against the finest OpenFOAM mesh,
//! the change over the last time unit (how steady it is), wall time and
//! the peaks of pimpleFoam and of the sidecar ([`process`](super::process)). The two
//! paths regularise the beam differently (see
//! [`crate::compare`]), so OpenFOAM's error against the native
//! reference has a floor that refinement at fixed eps does not remove.
//! Without OpenFOAM or the adapter the report says so (detail
//! `openfoam`, a table note) and has the native rows only.
//!
//! Results also as CSV (`obstacle-convergence.csv`: one row per path and
//! mesh; `obstacle-profiles.csv`: the profiles), SVG and PNG (with the
//! report's JSON, written by `fbi bench`) in the bench output directory
//! (`$FBI_BENCH_DIR` or `./fbi-bench`, sub-directory `obstacle-convergence`).

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use nalgebra::{Point3, Vector3};
use serde::Serialize;

use super::openfoam::{openfoam_convergence, openfoam_unavailable, FoamPoint, FoamSteadyParams};
use crate::bench::bench_dir;
use crate::case::{read_beam_case, read_fluid_bcs, Transport};
use crate::fluid::{CouplingTerms, FluidParams, FluidSolver, HookContext, LinearSolverKind};
use crate::mesh::locate::CellBins;
use crate::mesh::{hex8_shape, HexMesh};
use crate::output::plot::{Colour, Figure, Layout, Mark, Panel, Series};
use crate::report::{Cell, Check, Report, Table};
use crate::run::profile::{peak_memory_bytes, reset_peak_memory};
use crate::run::scene::{build_beams, build_coupling, load_mesh, time_dir};
use crate::verify::cases::resized_copy;

/// One mesh of the obstacle convergence study.
#[derive(Clone, Debug, Serialize)]
pub struct ConvergencePoint {
    /// Cells across the channel (h = 1 / n).
    pub n: usize,
    pub h: f64,
    pub cells: usize,
    pub unknowns: usize,
    pub newton_iterations: usize,
    pub linear_solver: String,
    /// L2 (over the line, divided by its length) error of u_x against the
    /// finest mesh of the run; None for the finest itself.
    pub l2_error: Option<f64>,
    /// The same relative to the reference's L2 norm.
    pub l2_error_relative: Option<f64>,
    /// u_x at the beam (x = 1.5) on the line.
    pub u_at_beam: f64,
    pub wall_seconds: f64,
    /// Peak resident memory during this point (bytes).
    pub peak_memory_bytes: Option<u64>,
}

/// Points of the sampled line y = 0.25, z = 0.5.
pub const LINE_SAMPLES: usize = 385;

/// The steady obstacle flow of `case` at `n` cells across (3n x n x n
/// cells, the beam's elements unchanged): u_x along the line, and the
/// point's figures (error fields empty).
pub fn steady_obstacle(case: &Path, n: usize) -> anyhow::Result<(ConvergencePoint, Vec<f64>)> {
    let tmp = resized_copy(case, n, &format!("obstacle-convergence-{n}"))?;
    let out = solve_steady_case(&tmp, n);
    let _ = std::fs::remove_dir_all(&tmp);
    out
}

/// Largest steady obstacle solved by LU in `obstacle-convergence`
/// (h = 1/8: 6.9k unknowns; at h = 1/16, 59k, LU took 44 s and 3.7 GB).
const STEADY_DIRECT_MAX_UNKNOWNS: usize = 10_000;

fn solve_steady_case(case: &Path, n: usize) -> anyhow::Result<(ConvergencePoint, Vec<f64>)> {
    reset_peak_memory();
    let wall = Instant::now();
    let mesh = load_mesh(case)?;
    let transport = Transport::read(case)?;
    let bcs = read_fluid_bcs(&time_dir(case, 0.0)?, &mesh, transport.rho)?;
    let mut params = FluidParams {
        rho: transport.rho,
        mu: transport.mu(),
        theta: 1.0,
        ..Default::default()
    };
    params.newton.max_iterations = 40;
    let unknowns = 4 * mesh.n_points();
    if unknowns <= STEADY_DIRECT_MAX_UNKNOWNS {
        // Steady Newton systems (no mass matrix) are hard for ILU(0)-GMRES;
        // the block-preconditioned FGMRES serves them (h = 1/32: 5 Newton
        // iterations, 35 s, 2.7 GB), LU only the small ones.
        params.linear = LinearSolverKind::Direct;
    }
    let mut fluid = FluidSolver::new(mesh.clone(), params, bcs)?;
    // The inlet ramp is over at t = 1: the steady problem has inflow 1.
    let mut st = fluid.state().clone();
    st.time = 1.0;
    fluid.restore(st)?;
    fluid.set_velocity(|_| Vector3::new(1.0, 0.0, 0.0));
    let bc = read_beam_case(case)?.context("obstacle: no beamProperties")?;
    let config = bc.coupling.clone().context("obstacle: no coupling")?;
    let beams = build_beams(&bc)?;
    let cpl = build_coupling(&config, &beams, &mesh)?;
    let vb = vec![Vector3::zeros(); cpl.coupler.n_beam_vectors()];
    let terms = cpl.coupler.fluid_terms(1.0, &vb, &[], mesh.n_points());
    let mut hook = |_: &HookContext, t: &mut CouplingTerms| {
        t.blocks.extend_from_slice(&terms.blocks);
        t.forces.extend_from_slice(&terms.forces);
    };
    let stats = fluid
        .solve_steady(&mut hook)
        .with_context(|| format!("steady obstacle flow at h = 1/{n}"))?;
    let u = line_profile(&mesh, &cpl.bins, &fluid.velocities())?;
    let point = ConvergencePoint {
        n,
        h: 1.0 / n as f64,
        cells: mesh.n_cells(),
        unknowns,
        newton_iterations: stats.newton_iterations,
        linear_solver: stats.linear_solver.into(),
        l2_error: None,
        l2_error_relative: None,
        u_at_beam: u[(LINE_SAMPLES - 1) / 2],
        wall_seconds: wall.elapsed().as_secs_f64(),
        peak_memory_bytes: peak_memory_bytes(),
    };
    Ok((point, u))
}

/// x of the line samples (uniform on [0, 3]).
pub fn line_x(k: usize) -> f64 {
    3.0 * k as f64 / (LINE_SAMPLES - 1) as f64
}

/// u_x interpolated (trilinearly in the containing hex) at the line samples.
pub fn line_profile(
    mesh: &HexMesh,
    bins: &CellBins,
    u: &[Vector3<f64>],
) -> anyhow::Result<Vec<f64>> {
    (0..LINE_SAMPLES)
        .map(|k| {
            let p = Vector3::new(line_x(k), 0.25, 0.5);
            // End points on the boundary: nudge inside.
            let q = Vector3::new(p.x.clamp(1e-12, 3.0 - 1e-12), p.y, p.z);
            let (cell, xi) = bins
                .locate(mesh, &q)
                .with_context(|| format!("line point {:?} not in the mesh", Point3::from(q)))?;
            let w = hex8_shape(xi);
            Ok(mesh.cells[cell]
                .iter()
                .zip(w)
                .map(|(&a, w)| w * u[a].x)
                .sum())
        })
        .collect()
}

/// L2 norm over the line (trapezoidal rule, divided by the length).
pub fn line_l2(v: &[f64]) -> f64 {
    let n = v.len();
    let h = 1.0 / (n - 1) as f64;
    let s: f64 = (0..n)
        .map(|k| {
            let w = if k == 0 || k + 1 == n { 0.5 } else { 1.0 };
            w * v[k] * v[k]
        })
        .sum();
    (s * h).sqrt()
}

/// The study on meshes `ns` (ascending); errors against the last.
pub fn convergence_study(
    case: &Path,
    ns: &[usize],
) -> anyhow::Result<(Vec<ConvergencePoint>, Vec<Vec<f64>>)> {
    let mut points = Vec::new();
    let mut profiles = Vec::new();
    for &n in ns {
        let (p, u) = steady_obstacle(case, n)?;
        points.push(p);
        profiles.push(u);
    }
    let reference = profiles.last().context("no meshes")?.clone();
    let ref_norm = line_l2(&reference);
    for (p, u) in points.iter_mut().zip(&profiles).take(ns.len() - 1) {
        let d: Vec<f64> = u.iter().zip(&reference).map(|(a, b)| a - b).collect();
        let e = line_l2(&d);
        p.l2_error = Some(e);
        p.l2_error_relative = Some(e / ref_norm);
    }
    Ok((points, profiles))
}

/// The OpenFOAM settings of `obstacle-convergence`: the defaults with
/// `FBI_BENCH_OPENFOAM_END` applied.
pub fn foam_steady_params() -> anyhow::Result<FoamSteadyParams> {
    let mut p = FoamSteadyParams::default();
    if let Ok(v) = std::env::var("FBI_BENCH_OPENFOAM_END") {
        p.end_time = v
            .trim()
            .parse()
            .ok()
            .filter(|t: &f64| *t > 1.0)
            .with_context(|| format!("FBI_BENCH_OPENFOAM_END={v}: expected an end time > 1"))?;
    }
    Ok(p)
}

/// `fbi bench obstacle-convergence`.
pub fn obstacle_convergence() -> anyhow::Result<Report> {
    // The paper's meshes; `FBI_BENCH_OBSTACLE_32=0` stops at 1/16 (the
    // OpenFOAM run at 1/32 alone takes ~20 min here).
    let mut ns = vec![4, 8, 16, 32];
    if std::env::var_os("FBI_BENCH_OBSTACLE_32").is_some_and(|v| v == "0") {
        ns.pop();
    }
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/obstacle");
    let params = foam_steady_params()?;
    let (points, profiles) = convergence_study(&src, &ns)?;
    let missing = openfoam_unavailable();
    let foam = match &missing {
        Some(why) => {
            eprintln!("obstacle-convergence: OpenFOAM column not run: {why}");
            None
        }
        None => {
            let fbi = std::env::current_exe().context("the fbi binary")?;
            let reference = profiles.last().context("no meshes")?;
            Some(openfoam_convergence(&fbi, &src, &ns, reference, &params)?)
        }
    };
    let dir = bench_dir("obstacle-convergence");
    std::fs::create_dir_all(&dir)?;
    let table = convergence_table(
        &points,
        foam.as_ref().map(|f| f.0.as_slice()),
        missing.as_deref(),
    )?;
    table.write_csv(&dir.join("obstacle-convergence.csv"))?;
    write_profiles(&dir, &points, &profiles, foam.as_ref())?;
    let mut r = Report::new("obstacle-convergence");
    r.plot(
        &dir.join("obstacle-convergence.svg"),
        figure(&points, &profiles, foam.as_ref()),
    );
    let errs: Vec<(f64, f64)> = points
        .iter()
        .filter_map(|p| p.l2_error.map(|e| (p.h, e)))
        .collect();
    // Errors against the finest mesh must fall with h (the rate against a
    // reference only twice finer is not the asymptotic one, so it is a detail).
    let falls = |e: &[f64]| e.windows(2).all(|w| w[1] < w[0]);
    r.check(Check::at_least(
        "L2 error of u_x falls with h (1 = every refinement)",
        f64::from(u8::from(falls(
            &errs.iter().map(|e| e.1).collect::<Vec<_>>(),
        ))),
        1.0,
    ));
    if errs.len() >= 2 {
        let (a, b) = (errs[errs.len() - 2], errs[errs.len() - 1]);
        r.detail("rate_last", (a.1 / b.1).ln() / (a.0 / b.0).ln());
    }
    if let Some((fp, _)) = &foam {
        let own: Vec<f64> = fp.iter().filter_map(|p| p.l2_error_vs_own_finest).collect();
        r.check(Check::at_least(
            "OpenFOAM: L2 error of u_x against its finest mesh falls with h (1 = every refinement)",
            f64::from(u8::from(falls(&own))),
            1.0,
        ));
        // Steady enough: the change per time unit decays by ~0.75 per unit
        // (FoamSteadyParams::end_time), so the distance to the steady
        // profile is ~4 times the last unit's change: at the limit 1e-2, a
        // tenth of the smallest errors the table reports (~1e-1).
        r.check(Check::at_most(
            "OpenFOAM: L2 change of the u_x profile over the last time unit (largest over meshes)",
            fp.iter().map(|p| p.unsteadiness).fold(0.0, f64::max),
            2.5e-3,
        ));
        r.detail("openfoam", &params).detail("openfoam_points", fp);
    } else {
        r.detail(
            "openfoam",
            format!("not run: {}", missing.as_deref().unwrap_or("")),
        );
    }
    r.detail(
        "reference",
        format!(
            "finest native mesh of the run, h = 1/{}",
            ns.last().copied().unwrap_or(0)
        ),
    )
    .detail(
        "line",
        "y = 0.25, z = 0.5, x in [0, 3], 385 samples; crosses the beam at x = 1.5",
    )
    .detail(
        "memory",
        "native: VmHWM of the bench process, reset before each mesh (/proc/self/clear_refs); \
         OpenFOAM: VmHWM of `fbi run --fluid openfoam` (the sidecar) and of its pimpleFoam, \
         sampled every 20 ms in /proc, summed (per process in openfoam_points)",
    )
    .detail("points", &points)
    .detail("output", dir.display().to_string());
    r.table(table);
    Ok(r)
}

/// One row per path and mesh: the table of the report and of
/// `obstacle-convergence.csv`. `missing`: why there are no OpenFOAM rows.
pub fn convergence_table(
    native: &[ConvergencePoint],
    foam: Option<&[FoamPoint]>,
    missing: Option<&str>,
) -> anyhow::Result<Table> {
    let mut t = Table::new(
        "obstacle-convergence (L2 of u_x on y = 0.25, z = 0.5 against the finest meshes)",
        &[
            "path",
            "n",
            "h",
            "cells",
            "newton_iterations",
            "time_steps",
            "l2_error_vs_native_finest",
            "l2_error_vs_own_finest",
            "l2_relative_vs_native_finest",
            "u_at_beam",
            "unsteadiness",
            "wall_seconds",
            "peak_memory_mb",
        ],
    );
    let mb = |b: Option<u64>| Cell::from(b.map(|b| b as f64 / 1e6));
    for p in native {
        t.push(vec![
            "native".into(),
            p.n.into(),
            p.h.into(),
            p.cells.into(),
            p.newton_iterations.into(),
            Cell::Empty,
            p.l2_error.into(),
            p.l2_error.into(),
            p.l2_error_relative.into(),
            p.u_at_beam.into(),
            Cell::Empty,
            p.wall_seconds.into(),
            mb(p.peak_memory_bytes),
        ])?;
    }
    for p in foam.unwrap_or_default() {
        t.push(vec![
            "openfoam".into(),
            p.n.into(),
            p.h.into(),
            p.cells.into(),
            Cell::Empty,
            p.steps.into(),
            p.l2_error_vs_native.into(),
            p.l2_error_vs_own_finest.into(),
            p.l2_error_vs_native_relative.into(),
            p.u_at_beam.into(),
            p.unsteadiness.into(),
            p.wall_seconds.into(),
            mb(Some(p.peak_memory_bytes)),
        ])?;
    }
    if let Some(why) = missing {
        t.note(format!("OpenFOAM column not run: {why}"));
    }
    Ok(t)
}

fn write_profiles(
    dir: &Path,
    points: &[ConvergencePoint],
    profiles: &[Vec<f64>],
    foam: Option<&(Vec<FoamPoint>, Vec<Vec<f64>>)>,
) -> anyhow::Result<()> {
    let mut cols = vec!["x".to_string()];
    cols.extend(points.iter().map(|p| format!("u_x_native_h1_{}", p.n)));
    let (fp, fu): (&[FoamPoint], &[Vec<f64>]) = foam.map_or((&[], &[]), |f| (&f.0, &f.1));
    cols.extend(fp.iter().map(|p| format!("u_x_openfoam_h1_{}", p.n)));
    let names: Vec<&str> = cols.iter().map(String::as_str).collect();
    let mut t = Table::new("obstacle-profiles", &names);
    for k in 0..LINE_SAMPLES {
        let mut row = vec![Cell::from(line_x(k))];
        row.extend(profiles.iter().chain(fu).map(|u| Cell::from(u[k])));
        t.push(row)?;
    }
    t.write_csv(&dir.join("obstacle-profiles.csv"))?;
    Ok(())
}

/// The steady profiles along the line (native solid, OpenFOAM dashed) above
/// the L2 errors against h, log-log.
fn figure(
    points: &[ConvergencePoint],
    profiles: &[Vec<f64>],
    foam: Option<&(Vec<FoamPoint>, Vec<Vec<f64>>)>,
) -> Figure {
    let (fp, fu): (&[FoamPoint], &[Vec<f64>]) = foam.map_or((&[], &[]), |f| (&f.0, &f.1));
    let along = |u: &[f64]| {
        (0..LINE_SAMPLES)
            .map(|k| (line_x(k), u[k]))
            .collect::<Vec<_>>()
    };
    let mut top = Panel::xy(
        "steady u_x on y = 0.25, z = 0.5 (beam at x = 1.5); solid native, dashed OpenFOAM",
        "x",
        "u_x",
    );
    for (i, (p, u)) in points.iter().zip(profiles).enumerate() {
        top = top
            .series(Series::new(along(u), Colour::nth(i)).label(format!("native h = 1/{}", p.n)));
    }
    for (i, (p, u)) in fp.iter().zip(fu).enumerate() {
        top = top.series(
            Series::new(along(u), Colour::nth(i))
                .mark(Mark::Dashed)
                .label(format!("OpenFOAM h = 1/{}", p.n)),
        );
    }
    let native: Vec<(f64, f64)> = points
        .iter()
        .filter_map(|p| p.l2_error.map(|e| (p.h, e)))
        .collect();
    let vs_native: Vec<(f64, f64)> = fp.iter().map(|p| (p.h, p.l2_error_vs_native)).collect();
    let vs_own: Vec<(f64, f64)> = fp
        .iter()
        .filter_map(|p| p.l2_error_vs_own_finest.map(|e| (p.h, e)))
        .collect();
    let mut bottom = Panel::xy(
        "L2 error of u_x: native and OpenFOAM vs native finest, OpenFOAM vs its finest",
        "h",
        "L2 error",
    )
    .log_log();
    for (series, c, label) in [
        (native, Colour::BLUE, "native vs native finest"),
        (vs_native, Colour::RED, "OpenFOAM vs native finest"),
        (vs_own, Colour::GREEN, "OpenFOAM vs OpenFOAM finest"),
    ] {
        if !series.is_empty() {
            bottom = bottom.series(
                Series::new(series, c)
                    .mark(Mark::LinePoints(4))
                    .label(label),
            );
        }
    }
    Figure::stacked(vec![top, bottom], 900, 360).layout(Layout {
        margin: 12,
        x_label_area: 36,
        y_label_area: 56,
        caption: 16,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_l2_of_a_constant_is_the_constant() {
        assert!((line_l2(&vec![2.0; LINE_SAMPLES]) - 2.0).abs() < 1e-14);
    }
}
