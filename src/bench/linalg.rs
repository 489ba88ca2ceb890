//! `fbi bench amg`: smoothed-aggregation AMG-PCG on the Q1 Laplacian of the
//! paper's channel.
//!
//! Problem: `-lap u = 1` on the 3 x 1 x 1 channel with Q1 hexes of spacing
//! 1/8, 1/16 and 1/32 (24x8x8, 48x16x16 and 96x32x32 cells; the last is the
//! paper's fluid mesh, 105,633 nodes), `u = 0` on the outlet face `xmax`
//! (eliminated), natural conditions elsewhere: the pressure-Poisson-like
//! operator of the fluid's Schur complement. PCG to `1e-8` relative
//! residual from zero. Reported per mesh: set-up and numeric-update time,
//! one V-cycle, PCG iterations and time, operator/grid complexity, level
//! sizes; on the finest mesh also Jacobi-PCG and ILU(0)-PCG on the same
//! matrix, and the peak resident memory (VmHWM). Targets on 2 threads at
//! 105k nodes: set-up < 0.5 s, < 20 iterations, solve < 0.3 s; the
//! iteration count should stay within a few iterations across the meshes
//! (h-independence). The figures come as report tables (text, and the
//! report's JSON under `--json`): one row per mesh, the finest mesh's
//! preconditioners side by side.

use std::time::Instant;

use serde::Serialize;

use crate::linalg::amg::{Amg, AmgParams, AmgStats};
use crate::linalg::csr::CsrMatrix;
use crate::linalg::ilu::Ilu0;
use crate::linalg::krylov::{pcg, KrylovParams, Preconditioner};
use crate::linalg::testing::{channel, eliminate, patch_nodes, q1_matrix, Q1Problem};
use crate::report::{Cell, Check, Report, RowLengthError, Table};
use crate::run::profile::{cpu_seconds, peak_memory_bytes};

/// One mesh of the benchmark.
#[derive(Clone, Debug, Serialize)]
pub struct LaplaceRun {
    pub cells: [usize; 3],
    pub unknowns: usize,
    pub nnz: usize,
    pub assembly_seconds: f64,
    pub setup_seconds: f64,
    pub update_seconds: f64,
    /// Median of 10 V-cycles.
    pub vcycle_seconds: f64,
    pub iterations: usize,
    pub solve_seconds: f64,
    pub relative_residual: f64,
    pub amg: AmgStats,
    /// Bytes held by the hierarchy.
    pub hierarchy_bytes: usize,
}

/// A baseline preconditioner on the same matrix.
#[derive(Clone, Debug, Serialize)]
pub struct BaselineRun {
    pub name: &'static str,
    pub setup_seconds: f64,
    pub iterations: usize,
    pub solve_seconds: f64,
    pub relative_residual: f64,
    pub converged: bool,
}

/// The outlet-Dirichlet Q1 Laplacian of the channel with `cells_per_unit`
/// cells per unit length, and its load vector for `f = 1`.
pub fn channel_laplacian(cells_per_unit: usize) -> (CsrMatrix, Vec<f64>, [usize; 3]) {
    let mesh = channel(cells_per_unit);
    let k = q1_matrix(&mesh, &Q1Problem::default());
    let fixed = patch_nodes(&mesh, &["xmax"]);
    let (a, free) = eliminate(&k, &fixed);
    // Load of f = 1: row sums of the consistent mass matrix = integral of N_i.
    let h3 = (1.0 / cells_per_unit as f64).powi(3);
    let mass = q1_matrix(
        &mesh,
        &Q1Problem {
            diffusion: [0.0; 3],
            mass: 1.0,
        },
    );
    let mut load = vec![0.0; mesh.n_points()];
    mass.spmv(&vec![1.0; mesh.n_points()], &mut load);
    debug_assert!((load.iter().sum::<f64>() - 3.0).abs() < 1e-9 * 3.0 / h3);
    let b = free.iter().map(|&i| load[i]).collect();
    (a, b, [3 * cells_per_unit, cells_per_unit, cells_per_unit])
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Set-up, update, V-cycle and PCG of the AMG on one channel mesh.
pub fn laplace_run(
    cells_per_unit: usize,
    params: &AmgParams,
) -> Result<(LaplaceRun, CsrMatrix, Vec<f64>), crate::linalg::LinalgError> {
    let t = Instant::now();
    let (a, b, cells) = channel_laplacian(cells_per_unit);
    let assembly_seconds = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut amg = Amg::new(&a.view(), *params)?;
    let setup_seconds = t.elapsed().as_secs_f64();
    let t = Instant::now();
    amg.update(&a.view())?;
    let update_seconds = t.elapsed().as_secs_f64();
    let mut z = vec![0.0; a.nrows()];
    amg.apply(&b, &mut z);
    let vcycle_seconds = median(
        (0..10)
            .map(|_| {
                let t = Instant::now();
                amg.apply(&b, &mut z);
                t.elapsed().as_secs_f64()
            })
            .collect(),
    );
    let mut x = vec![0.0; a.nrows()];
    let t = Instant::now();
    let s = pcg(
        &a,
        &amg,
        &b,
        &mut x,
        &KrylovParams {
            rtol: 1e-8,
            max_iter: 200,
            restart: 0,
        },
        None,
    )?;
    let solve_seconds = t.elapsed().as_secs_f64();
    let run = LaplaceRun {
        cells,
        unknowns: a.nrows(),
        nnz: a.nnz(),
        assembly_seconds,
        setup_seconds,
        update_seconds,
        vcycle_seconds,
        iterations: s.iterations,
        solve_seconds,
        relative_residual: s.relative_residual,
        amg: amg.stats().clone(),
        hierarchy_bytes: amg.bytes(),
    };
    Ok((run, a, b))
}

/// PCG with `m` (set up in `setup_seconds`) on `A x = b`.
fn baseline(
    name: &'static str,
    a: &CsrMatrix,
    b: &[f64],
    m: &dyn Preconditioner,
    setup_seconds: f64,
    max_iter: usize,
) -> BaselineRun {
    let mut x = vec![0.0; a.nrows()];
    let t = Instant::now();
    let r = pcg(
        a,
        m,
        b,
        &mut x,
        &KrylovParams {
            rtol: 1e-8,
            max_iter,
            restart: 0,
        },
        None,
    );
    let solve_seconds = t.elapsed().as_secs_f64();
    let (iterations, relative_residual, converged) = match r {
        Ok(s) => (s.iterations, s.relative_residual, true),
        Err(crate::linalg::LinalgError::NotConverged {
            iterations,
            reached,
            ..
        }) => (iterations, reached, false),
        Err(_) => (0, f64::NAN, false),
    };
    BaselineRun {
        name,
        setup_seconds,
        iterations,
        solve_seconds,
        relative_residual,
        converged,
    }
}

/// Jacobi- and ILU(0)-PCG on the same matrix.
pub fn baselines(a: &CsrMatrix, b: &[f64]) -> Result<Vec<BaselineRun>, crate::linalg::LinalgError> {
    let t = Instant::now();
    let inv_d: Vec<f64> = a.diagonal().iter().map(|d| 1.0 / d).collect();
    let jac = move |r: &[f64], z: &mut [f64]| {
        z.iter_mut()
            .zip(r)
            .zip(&inv_d)
            .for_each(|((z, r), d)| *z = r * d)
    };
    let jac_setup = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let ilu = Ilu0::new(&a.view())?;
    let ilu_setup = t.elapsed().as_secs_f64();
    Ok(vec![
        baseline("jacobi", a, b, &jac, jac_setup, 2000),
        baseline("ilu0", a, b, &ilu, ilu_setup, 2000),
    ])
}

/// `fbi bench amg` (see the module documentation).
pub fn bench_amg() -> anyhow::Result<Report> {
    let params = AmgParams::default();
    let mut report = Report::new("amg");
    let mut runs = Vec::new();
    let mut base = Vec::new();
    for cpu in [8, 16, 32] {
        let (run, a, b) = laplace_run(cpu, &params)?;
        eprintln!("amg: {} done", cells_text(run.cells));
        if cpu == 32 {
            base = baselines(&a, &b)?;
            eprintln!("amg: baselines at {} done", cells_text(run.cells));
        }
        runs.push(run);
    }
    let fine = runs.last().expect("three runs");
    report.detail("baselines_96x32x32", &base);
    let its: Vec<usize> = runs.iter().map(|r| r.iterations).collect();
    let spread = its.iter().max().unwrap() - its.iter().min().unwrap();
    report
        .check(Check::at_most(
            "set-up seconds at 96x32x32",
            fine.setup_seconds,
            0.5,
        ))
        .check(Check::at_most(
            "PCG iterations at 96x32x32",
            fine.iterations as f64,
            20.0,
        ))
        .check(Check::at_most(
            "PCG solve seconds at 96x32x32",
            fine.solve_seconds,
            0.3,
        ))
        .check(Check::at_most(
            "iteration spread over h = 1/8, 1/16, 1/32",
            spread as f64,
            4.0,
        ))
        .check(Check::at_most(
            "relative residual at 96x32x32",
            fine.relative_residual,
            1e-8,
        ));
    let peak = peak_memory_bytes();
    if let Some(p) = peak {
        report.check(Check::at_most(
            "peak memory (VmHWM) GB",
            p as f64 / 1e9,
            4.0,
        ));
    }
    report
        .detail("threads", rayon::current_num_threads())
        .detail("runs", &runs)
        .detail("peak_memory_bytes", peak)
        .table(amg_table(&runs)?)
        .table(preconditioner_table(fine, &base)?);
    Ok(report)
}

/// `24x8x8`.
fn cells_text(c: [usize; 3]) -> String {
    format!("{}x{}x{}", c[0], c[1], c[2])
}

/// Sizes joined by spaces (`105633 4052 143`).
fn sizes_text(v: &[usize]) -> String {
    v.iter().map(usize::to_string).collect::<Vec<_>>().join(" ")
}

/// One row per mesh of `fbi bench amg`.
pub fn amg_table(runs: &[LaplaceRun]) -> Result<Table, RowLengthError> {
    let mut t = Table::new(
        "amg: SA-AMG-PCG on the Q1 Laplacian of the channel (rtol 1e-8)",
        &[
            "cells",
            "unknowns",
            "nnz",
            "assembly_seconds",
            "setup_seconds",
            "update_seconds",
            "vcycle_seconds",
            "pcg_iterations",
            "solve_seconds",
            "relative_residual",
            "operator_complexity",
            "grid_complexity",
            "level_rows",
            "hierarchy_mb",
        ],
    );
    for r in runs {
        t.push(vec![
            cells_text(r.cells).into(),
            r.unknowns.into(),
            r.nnz.into(),
            r.assembly_seconds.into(),
            r.setup_seconds.into(),
            r.update_seconds.into(),
            r.vcycle_seconds.into(),
            r.iterations.into(),
            r.solve_seconds.into(),
            r.relative_residual.into(),
            r.amg.operator_complexity.into(),
            r.amg.grid_complexity.into(),
            sizes_text(&r.amg.rows).into(),
            (r.hierarchy_bytes as f64 / 1e6).into(),
        ])?;
    }
    Ok(t)
}

/// The AMG run of one mesh and the baselines on its matrix, one row per
/// preconditioner.
pub fn preconditioner_table(
    amg: &LaplaceRun,
    baselines: &[BaselineRun],
) -> Result<Table, RowLengthError> {
    let mut t = Table::new(
        format!(
            "amg: preconditioners of PCG at {} (same matrix, rtol 1e-8)",
            cells_text(amg.cells)
        ),
        &[
            "preconditioner",
            "setup_seconds",
            "pcg_iterations",
            "solve_seconds",
            "relative_residual",
            "converged",
        ],
    );
    let yes_no = |c: bool| Cell::from(if c { "yes" } else { "no" });
    t.push(vec![
        "amg".into(),
        amg.setup_seconds.into(),
        amg.iterations.into(),
        amg.solve_seconds.into(),
        amg.relative_residual.into(),
        yes_no(amg.relative_residual <= 1e-8),
    ])?;
    for b in baselines {
        t.push(vec![
            b.name.into(),
            b.setup_seconds.into(),
            b.iterations.into(),
            b.solve_seconds.into(),
            b.relative_residual.into(),
            yes_no(b.converged),
        ])?;
    }
    Ok(t)
}

/// One row per velocity solver and mesh of `fbi bench amg-saddle`.
pub fn saddle_table(runs: &[SaddleRun]) -> Result<Table, RowLengthError> {
    let mut t = Table::new(
        "amg-saddle: FGMRES(60) with the block preconditioner on the Q1-Q1 Stokes system (rtol 1e-8)",
        &[
            "velocity",
            "cells",
            "unknowns",
            "nnz",
            "setup_seconds",
            "setup_cpu_seconds",
            "update_seconds",
            "fgmres_iterations",
            "solve_seconds",
            "solve_cpu_seconds",
            "relative_residual",
            "schur_level_rows",
        ],
    );
    for r in runs {
        t.push(vec![
            r.velocity.as_str().into(),
            cells_text(r.cells).into(),
            r.unknowns.into(),
            r.nnz.into(),
            r.setup_seconds.into(),
            r.setup_cpu_seconds.into(),
            r.update_seconds.into(),
            r.iterations.into(),
            r.solve_seconds.into(),
            r.solve_cpu_seconds.into(),
            r.relative_residual.into(),
            sizes_text(&r.schur_levels).into(),
        ])?;
    }
    Ok(t)
}

/// One velocity-solver variant of `fbi bench amg-saddle`.
#[derive(Clone, Debug, Serialize)]
pub struct SaddleRun {
    pub velocity: String,
    pub cells: [usize; 3],
    pub unknowns: usize,
    pub nnz: usize,
    pub setup_seconds: f64,
    pub setup_cpu_seconds: f64,
    pub update_seconds: f64,
    pub iterations: usize,
    pub solve_seconds: f64,
    pub solve_cpu_seconds: f64,
    pub relative_residual: f64,
    pub schur_levels: Vec<usize>,
}

/// FGMRES(60) to 1e-8 with the block preconditioner on the synthetic Q1-Q1
/// PSPG Stokes system of the channel (rho 1, mu 0.004, dt 1e-3, theta 1/2,
/// no-slip/inflow Dirichlet on xmin and the walls as identity rows).
pub fn saddle_run(
    cells_per_unit: usize,
    velocity: crate::linalg::VelocitySolver,
) -> anyhow::Result<SaddleRun> {
    use crate::linalg::testing::{stokes_matrix, StokesProblem};
    use crate::linalg::{fgmres, SaddleParams, SaddlePointPreconditioner};
    let mesh = channel(cells_per_unit);
    let fixed = patch_nodes(&mesh, &["xmin", "ymin", "ymax", "zmin", "zmax"]);
    let a = stokes_matrix(&mesh, &StokesProblem::default(), &fixed);
    let b: Vec<f64> = (0..a.nrows())
        .map(|i| {
            if i % 4 < 3 && fixed[i / 4] {
                0.0
            } else {
                ((i as u64).wrapping_mul(2654435761) % 1000) as f64 / 500.0 - 1.0
            }
        })
        .collect();
    let params = SaddleParams {
        velocity,
        ..Default::default()
    };
    let (t, c) = (Instant::now(), cpu_seconds());
    let mut pre = SaddlePointPreconditioner::new(&a.view(), params)?;
    let (setup_seconds, setup_cpu_seconds) = (t.elapsed().as_secs_f64(), cpu_seconds() - c);
    let t = Instant::now();
    pre.update(&a.view())?;
    let update_seconds = t.elapsed().as_secs_f64();
    let mut x = vec![0.0; a.nrows()];
    let (t, c) = (Instant::now(), cpu_seconds());
    let s = fgmres(
        &a,
        &pre,
        &b,
        &mut x,
        &KrylovParams {
            rtol: 1e-8,
            max_iter: 400,
            restart: 60,
        },
    )?;
    Ok(SaddleRun {
        velocity: format!("{velocity:?}"),
        cells: [3 * cells_per_unit, cells_per_unit, cells_per_unit],
        unknowns: a.nrows(),
        nnz: a.nnz(),
        setup_seconds,
        setup_cpu_seconds,
        update_seconds,
        iterations: s.iterations,
        solve_seconds: t.elapsed().as_secs_f64(),
        solve_cpu_seconds: cpu_seconds() - c,
        relative_residual: s.relative_residual,
        schur_levels: pre.pressure_amg().stats().rows.clone(),
    })
}

/// `fbi bench amg-saddle`: the block preconditioner (AMG on the assembled
/// Schur approximation, Chebyshev(3) or ILU(0) on the momentum block) on
/// the synthetic Stokes system at 24x8x8, 48x16x16 and the paper's
/// 96x32x32 (422,532 unknowns). Reported: set-up, update, FGMRES
/// iterations and time per mesh, peak memory. Checks: iterations at
/// 96x32x32 within 5 of those at 24x8x8 (h-independence), residual reached.
pub fn bench_saddle() -> anyhow::Result<Report> {
    use crate::linalg::VelocitySolver;
    let mut report = Report::new("amg-saddle");
    let mut runs = Vec::new();
    for velocity in [
        VelocitySolver::Chebyshev {
            degree: 3,
            ratio: 30.0,
        },
        VelocitySolver::Ilu0,
    ] {
        let mut its = Vec::new();
        for cpu in [8, 16, 32] {
            let r = saddle_run(cpu, velocity)?;
            eprintln!("amg-saddle: {velocity:?} {} done", cells_text(r.cells));
            its.push(r.iterations);
            report.check(Check::at_most(
                format!("relative residual {:?} {:?}", velocity, r.cells),
                r.relative_residual,
                1e-8,
            ));
            runs.push(r);
        }
        report.check(Check::at_most(
            format!("iteration growth 24x8x8 -> 96x32x32, {velocity:?}"),
            its[2] as f64 - its[0] as f64,
            5.0,
        ));
    }
    let peak = peak_memory_bytes();
    if let Some(p) = peak {
        report.check(Check::at_most(
            "peak memory (VmHWM) GB",
            p as f64 / 1e9,
            4.0,
        ));
    }
    report
        .detail("threads", rayon::current_num_threads())
        .detail("runs", &runs)
        .detail("peak_memory_bytes", peak)
        .table(saddle_table(&runs)?);
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::VelocitySolver;

    /// The column named `name` of row `row`.
    fn cell<'a>(t: &'a Table, row: usize, name: &str) -> &'a Cell {
        let j = t.columns.iter().position(|c| c == name).unwrap();
        &t.rows[row][j]
    }

    #[test]
    fn bench_tables_carry_the_runs_figures() {
        let (run, a, b) = laplace_run(2, &AmgParams::default()).unwrap();
        let t = amg_table(std::slice::from_ref(&run)).unwrap();
        assert_eq!(t.rows.len(), 1);
        assert_eq!(cell(&t, 0, "cells"), &Cell::from("6x2x2"));
        assert_eq!(cell(&t, 0, "unknowns"), &Cell::from(run.unknowns));
        assert_eq!(cell(&t, 0, "pcg_iterations"), &Cell::from(run.iterations));
        assert_eq!(
            cell(&t, 0, "relative_residual"),
            &Cell::from(run.relative_residual)
        );
        assert_eq!(
            cell(&t, 0, "level_rows"),
            &Cell::from(sizes_text(&run.amg.rows))
        );
        assert!(run.relative_residual <= 1e-8);

        let base = baselines(&a, &b).unwrap();
        let t = preconditioner_table(&run, &base).unwrap();
        let names: Vec<&Cell> = (0..3).map(|k| cell(&t, k, "preconditioner")).collect();
        assert_eq!(names, [&"amg".into(), &"jacobi".into(), &"ilu0".into()]);
        for (k, bl) in base.iter().enumerate() {
            assert_eq!(
                cell(&t, k + 1, "pcg_iterations"),
                &Cell::from(bl.iterations)
            );
            assert_eq!(
                cell(&t, k + 1, "converged"),
                &Cell::from(if bl.converged { "yes" } else { "no" })
            );
        }
        assert_eq!(cell(&t, 0, "converged"), &Cell::from("yes"));

        let r = saddle_run(2, VelocitySolver::Ilu0).unwrap();
        let t = saddle_table(std::slice::from_ref(&r)).unwrap();
        assert_eq!(cell(&t, 0, "velocity"), &Cell::from("Ilu0"));
        assert_eq!(cell(&t, 0, "fgmres_iterations"), &Cell::from(r.iterations));
        assert_eq!(cell(&t, 0, "unknowns"), &Cell::from(r.unknowns));
        // The report carries the table to text and JSON.
        let mut rep = Report::new("amg-saddle");
        rep.table(t);
        assert!(rep.to_table().contains("fgmres_iterations"));
        let v: serde_json::Value = serde_json::from_str(&rep.to_json_line()).unwrap();
        assert_eq!(
            v["tables"][0]["rows"][0][7],
            serde_json::json!(r.iterations)
        );
    }
}
