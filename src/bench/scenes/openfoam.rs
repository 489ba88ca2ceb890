//! The OpenFOAM column of the obstacle benchmarks: the same case run by
//! `fbi run CASE --fluid openfoam` (pimpleFoam + the beam sidecar) in a
//! child process.

use std::path::Path;
use std::process::Command;

use anyhow::Context;
use nalgebra::Vector3;
use serde::Serialize;

use super::process::{run_child, ChildRun, ProcessPeak};
use super::{line_l2, line_x, LINE_SAMPLES};
use crate::compare::{openfoam_times, sample_cell_field};
use crate::output::csv::MonitorTable;
use crate::sidecar::launch::FoamEnv;
use crate::sidecar::serve::load_hex;
use crate::verify::cases::{resized_copy, set_entries};

/// Why the OpenFOAM path cannot run here (None: it can): the adapter
/// library, pimpleFoam and blockMesh must be there.
pub fn openfoam_unavailable() -> Option<String> {
    if let Err(e) = FoamEnv::detect() {
        return Some(e.to_string());
    }
    for exe in ["pimpleFoam", "blockMesh"] {
        let found = std::env::var_os("PATH")
            .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(exe).is_file()));
        if !found {
            return Some(format!(
                "{exe} is not on PATH (OpenFOAM v1912: adapters/openfoam/install.sh installs it)"
            ));
        }
    }
    None
}

/// Runs blockMesh on `case` (in its own process, before and outside the
/// measured run).
pub fn block_mesh(case: &Path) -> anyhow::Result<()> {
    FoamEnv::detect()?.run_utility(case, "blockMesh", &[])?;
    Ok(())
}

/// `fbi run CASE --fluid openfoam [--end-time T]` as a measured child.
pub fn run_openfoam_child(
    fbi: &Path,
    case: &Path,
    end_time: Option<f64>,
) -> anyhow::Result<ChildRun> {
    let mut c = Command::new(fbi);
    c.arg("run").arg(case).args(["--fluid", "openfoam"]);
    if let Some(t) = end_time {
        c.arg("--end-time").arg(t.to_string());
    }
    let r = run_child(&mut c, &case.join("log.fbi"))?;
    r.ensure_success()?;
    Ok(r)
}

/// Per-step wall times (s) of steps 1.. from a `monitor.csv` of either path
/// (columns `step` and `wall_seconds`).
pub fn step_walls(monitor: &Path) -> anyhow::Result<Vec<f64>> {
    let m = MonitorTable::read(monitor)?;
    let col = |name: &str| {
        m.index(name)
            .with_context(|| format!("{}: no column {name}", monitor.display()))
    };
    let (step, wall) = (col("step")?, col("wall_seconds")?);
    let mut out = Vec::new();
    for (k, r) in m.rows.iter().enumerate() {
        let num = |j: usize| -> anyhow::Result<f64> {
            r.get(j).copied().with_context(|| {
                format!("{}: line {}: bad field {}", monitor.display(), k + 2, j + 1)
            })
        };
        if num(step)? >= 1.0 {
            out.push(num(wall)?);
        }
    }
    Ok(out)
}

/// Settings of the OpenFOAM runs of `obstacle-convergence`.
#[derive(Clone, Debug, Serialize)]
pub struct FoamSteadyParams {
    /// pimpleFoam runs from rest to this time (the inflow ramp ends at
    /// t = 0.1). The coarsest mesh settles slowest: at h = 1/4 the cell
    /// RMS of the u_x change per time unit is 1e-2 at t = 8, 4.7e-3 at
    /// t = 12 and 3.8e-4 at t = 20, falling by ~0.75 per unit (at h = 1/16
    /// it is 7e-5 at t = 8). Default 20 (`FBI_BENCH_OPENFOAM_END`).
    pub end_time: f64,
    /// deltaT = courant * h (inflow 1). Default 0.16.
    pub courant: f64,
}

impl Default for FoamSteadyParams {
    fn default() -> Self {
        FoamSteadyParams {
            end_time: 20.0,
            courant: 0.16,
        }
    }
}

/// One mesh of the OpenFOAM column.
#[derive(Clone, Debug, Serialize)]
pub struct FoamPoint {
    pub n: usize,
    pub h: f64,
    pub cells: usize,
    pub dt: f64,
    pub steps: usize,
    /// The time whose u_x profile is used.
    pub time: f64,
    /// L2 (over the line, divided by its length) of u_x against the native
    /// finest mesh of the run, and relative to its L2 norm.
    pub l2_error_vs_native: f64,
    pub l2_error_vs_native_relative: f64,
    /// The same against the finest OpenFOAM mesh; None for that mesh.
    pub l2_error_vs_own_finest: Option<f64>,
    pub u_at_beam: f64,
    /// L2 over the line of the u_x change over the last written time unit
    /// (how far from steady the profile still is), and that unit.
    pub unsteadiness: f64,
    pub unsteadiness_over: f64,
    /// Wall time of `fbi run --fluid openfoam` (blockMesh not included).
    pub wall_seconds: f64,
    /// pimpleFoam's and the sidecar's peaks summed (bytes).
    pub peak_memory_bytes: u64,
    pub processes: Vec<ProcessPeak>,
    /// wait4's ru_maxrss (see [`super::process`]: not below the larger
    /// of the two, but it may be the benchmark's own resident size).
    pub maxrss_bytes: u64,
}

/// The u_x line profile of OpenFOAM's written field in `dir`.
fn foam_profile(mesh: &crate::mesh::HexMesh, dir: &Path) -> anyhow::Result<Vec<f64>> {
    let file = dir.join("U");
    let field: crate::foam::VolField<[f64; 3]> = crate::foam::read_vol_field(&file)?;
    let u = field.internal.values(mesh.n_cells());
    let points: Vec<Vector3<f64>> = (0..LINE_SAMPLES)
        .map(|k| Vector3::new(line_x(k).clamp(1e-12, 3.0 - 1e-12), 0.25, 0.5))
        .collect();
    sample_cell_field(mesh, &u, &points)?
        .into_iter()
        .enumerate()
        .map(|(k, v)| {
            v.map(|v| v[0]).with_context(|| {
                format!(
                    "{}: line point x = {} not in the mesh",
                    file.display(),
                    line_x(k)
                )
            })
        })
        .collect()
}

/// The steady obstacle by OpenFOAM at `n` cells across: the point (errors
/// against `native_reference` only) and its u_x profile.
pub fn steady_openfoam(
    fbi: &Path,
    case: &Path,
    n: usize,
    native_reference: &[f64],
    p: &FoamSteadyParams,
) -> anyhow::Result<(FoamPoint, Vec<f64>)> {
    let tmp = resized_copy(case, n, &format!("obstacle-convergence-openfoam-{n}"))?;
    let out = solve_openfoam(fbi, &tmp, n, native_reference, p);
    if out.is_ok() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    out.with_context(|| format!("OpenFOAM obstacle at h = 1/{n} (case {})", tmp.display()))
}

fn solve_openfoam(
    fbi: &Path,
    case: &Path,
    n: usize,
    native_reference: &[f64],
    p: &FoamSteadyParams,
) -> anyhow::Result<(FoamPoint, Vec<f64>)> {
    let h = 1.0 / n as f64;
    let dt = p.courant * h;
    // Written every time unit: the last two writes give the unsteadiness.
    let every = (1.0 / dt).round().max(1.0) as usize;
    set_entries(
        &case.join("system/controlDict"),
        &[
            ("deltaT", format!("{dt}")),
            ("endTime", format!("{}", p.end_time)),
            ("writeInterval", format!("{every}")),
        ],
    )?;
    block_mesh(case)?;
    let run = run_openfoam_child(fbi, case, None)?;
    let steps = step_walls(&case.join("fbi/openfoam/monitor.csv"))?.len();
    let mesh = load_hex(&case.join("constant/polyMesh"))?;
    let times = openfoam_times(case);
    anyhow::ensure!(
        times.len() >= 2,
        "{}: fewer than two written times",
        case.display()
    );
    let (t1, d1) = &times[times.len() - 1];
    let (t0, d0) = &times[times.len() - 2];
    let u = foam_profile(&mesh, d1)?;
    let u0 = foam_profile(&mesh, d0)?;
    let diff =
        |a: &[f64], b: &[f64]| line_l2(&a.iter().zip(b).map(|(x, y)| x - y).collect::<Vec<_>>());
    let e = diff(&u, native_reference);
    let point = FoamPoint {
        n,
        h,
        cells: mesh.n_cells(),
        dt,
        steps,
        time: *t1,
        l2_error_vs_native: e,
        l2_error_vs_native_relative: e / line_l2(native_reference),
        l2_error_vs_own_finest: None,
        u_at_beam: u[(LINE_SAMPLES - 1) / 2],
        unsteadiness: diff(&u, &u0),
        unsteadiness_over: t1 - t0,
        wall_seconds: run.wall_seconds,
        peak_memory_bytes: run.peak_bytes(),
        processes: run.processes.clone(),
        maxrss_bytes: run.maxrss_bytes,
    };
    Ok((point, u))
}

/// The OpenFOAM column on meshes `ns` (ascending): errors against the
/// native reference and against the last (finest) OpenFOAM mesh.
pub fn openfoam_convergence(
    fbi: &Path,
    case: &Path,
    ns: &[usize],
    native_reference: &[f64],
    p: &FoamSteadyParams,
) -> anyhow::Result<(Vec<FoamPoint>, Vec<Vec<f64>>)> {
    let mut points = Vec::new();
    let mut profiles = Vec::new();
    for &n in ns {
        let (pt, u) = steady_openfoam(fbi, case, n, native_reference, p)?;
        eprintln!(
            "obstacle-convergence: OpenFOAM h = 1/{n}: {} steps, error vs native finest {:.4}, {:.1} s, {:.0} MB",
            pt.steps,
            pt.l2_error_vs_native,
            pt.wall_seconds,
            pt.peak_memory_bytes as f64 / 1e6
        );
        points.push(pt);
        profiles.push(u);
    }
    let finest = profiles.last().context("no meshes")?.clone();
    for (pt, u) in points.iter_mut().zip(&profiles).take(ns.len() - 1) {
        let d: Vec<f64> = u.iter().zip(&finest).map(|(a, b)| a - b).collect();
        pt.l2_error_vs_own_finest = Some(line_l2(&d));
    }
    Ok((points, profiles))
}
