//! Scene benchmarks: `fbi bench coupling-cost`, `fbi bench
//! obstacle-convergence` and `fbi bench step-cost` ([`step_cost`]).
//!
//! - [`coupling_cost`]: the rotating lattice at the paper's size (the one
//!   documented change of `foam-cases/lattice/system/caseSize`: 114,688
//!   hexes, 1,200 beam elements) driven through its quarter turn by its own
//!   prescribed motion at the case's dt = 1e-3 (500 steps). Every step the
//!   beams move, so every step re-searches, re-segments and re-integrates all
//!   12 struts ([`Coupler::update`](crate::coupling::Coupler::update):
//!   candidate pairs, segments, 6 Gauss points per segment, K_FF, K_FB,
//!   K_BB). Reported: ms per step per stage (mean), median and maximum of
//!   the total, the segment count range (paper: 1,597 to 1,940 with its
//!   mesh), the beam kinematic update per step. Target: <= 20 ms per step.
//!   Next to it, the fluid solve per step of the default-size lattice and
//!   obstacle cases (10 coupled steps each) for the coupling/fluid ratio.
//! - [`obstacle_convergence`]: the obstacle case (`foam-cases/obstacle`:
//!   channel 3 x 1 x 1, inflow 1, slip walls, rho 1, mu 0.004, the rigid
//!   beam at x = 1.5, z = 0.5, y in [0, 0.5], eps = 1e4) solved for its
//!   steady state (Newton on the steady equations with the inlet at full
//!   speed) at h = 1/4, 1/8, 1/16 and 1/32 (`FBI_BENCH_OBSTACLE_32=0`
//!   stops at 1/16). The u_x profile along the channel line
//!   y = 0.25, z = 0.5 (it crosses the beam at x = 1.5) is sampled at 385
//!   points and compared, in the L2 norm over the line, with the finest
//!   solution of the run: the reference is the finest mesh computed, so its
//!   own error is not measured and the error of the next-finer mesh is
//!   relative to it. Wall time and peak memory (VmHWM of this process,
//!   reset before each mesh) per mesh.
//!
//!   The OpenFOAM column: the same case on the same meshes by `fbi run
//!   CASE --fluid openfoam` in a child process ([`openfoam`]): pimpleFoam
//!   from rest to t = 20 (`FBI_BENCH_OPENFOAM_END`) at deltaT = 0.16 h
//!   (Courant 0.16), the profile of the last written time (OpenFOAM's cell
//!   values interpolated to the line as `fbi compare` does), its L2 error
//!   against the native finest mesh and against the finest OpenFOAM mesh,
//!   the change over the last time unit (how steady it is), wall time and
//!   the peaks of pimpleFoam and of the sidecar ([`process`]). The two
//!   paths regularise the beam differently (see
//!   [`crate::compare`]), so OpenFOAM's error against the native
//!   reference has a floor that refinement at fixed eps does not remove.
//!   Without OpenFOAM or the adapter the report says so (detail
//!   `openfoam`, a table note) and has the native rows only.
//!
//!   Results also as CSV (`obstacle-convergence.csv`: one row per path and
//!   mesh; `obstacle-profiles.csv`: the profiles) and SVG in the bench
//!   output directory (`$FBI_BENCH_DIR` or `./fbi-bench`, sub-directory
//!   `obstacle-convergence`).

pub mod openfoam;
pub mod process;
pub mod step_cost;

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use nalgebra::{Point3, Vector3};
use serde::Serialize;

use crate::run::profile::{cpu_seconds, peak_memory_bytes, reset_peak_memory};
use crate::run::scene::{build_beams, build_coupling, load_mesh, time_dir};
use crate::case::{read_beam_case, read_fluid_bcs, Transport};
use crate::verify::cases::{edited_copy, lattice_case, paper_size_copy};
use crate::coupling::{advance_beams, Coupler, CouplerParams};
use crate::fluid::{CouplingTerms, FluidParams, FluidSolver, HookContext, LinearSolverKind};
use crate::mesh::locate::CellBins;
use crate::mesh::{hex8_shape, HexMesh};
use crate::report::{Cell, Check, Report, Table};
use openfoam::{openfoam_convergence, openfoam_unavailable, FoamPoint, FoamSteadyParams};

/// Where benchmarks write their files: `$FBI_BENCH_DIR/NAME` or `./fbi-bench/NAME`.
pub fn bench_dir(name: &str) -> PathBuf {
    std::env::var_os("FBI_BENCH_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("fbi-bench"))
        .join(name)
}

/// Coupling geometry of the lattice over its motion, one update per step.
#[derive(Clone, Debug, Default, Serialize)]
pub struct LatticeCost {
    pub cells: usize,
    pub beam_elements: usize,
    pub steps: usize,
    pub dt: f64,
    pub bins_ms: f64,
    /// Means per step (ms).
    pub search_ms: f64,
    pub segmentation_ms: f64,
    pub integration_ms: f64,
    pub total_ms_mean: f64,
    pub total_ms_median: f64,
    pub total_ms_max: f64,
    /// CPU time of the process (all threads) per step in search +
    /// segmentation + integration (ms): on a shared machine a truer figure
    /// of the work than the wall time.
    pub total_cpu_ms_mean: f64,
    /// The beams' kinematic update per step (ms, wall and CPU).
    pub beam_update_ms: f64,
    pub beam_update_cpu_ms: f64,
    pub segments_min: usize,
    pub segments_max: usize,
    pub pairs_min: usize,
    pub pairs_max: usize,
    /// Largest |coupled length - 20| and uncovered length over the steps.
    pub worst_length_error: f64,
    pub worst_uncovered: f64,
    /// Whether every step re-built every strut's geometry.
    pub all_rebuilt: bool,
}

/// Steps the lattice of `case` by its prescribed motion for `steps` steps of
/// its analysis dt and updates the coupling geometry after each.
pub fn lattice_cost(case: &Path, steps: usize) -> anyhow::Result<LatticeCost> {
    let mesh = load_mesh(case)?;
    let t = Instant::now();
    let bins = CellBins::new(&mesh)?;
    let bins_ms = 1e3 * t.elapsed().as_secs_f64();
    let bc = read_beam_case(case)?.context("lattice: no beamProperties")?;
    let mut model = bc.model()?;
    let dt = match model.analysis {
        crate::beam::config::Analysis::Dynamic { dt, .. } => dt,
        _ => anyhow::bail!("lattice: expected a dynamic analysis"),
    };
    let mut coupler = Coupler::new(&model.system, &[], 100.0, CouplerParams::default())?;
    coupler.update(&mesh, &bins, &model.system, model.system.state())?;
    let n_beams = model.system.beams.len();
    let mut c = LatticeCost {
        cells: mesh.n_cells(),
        beam_elements: model.system.elements.len(),
        steps,
        dt,
        bins_ms,
        segments_min: usize::MAX,
        pairs_min: usize::MAX,
        all_rebuilt: true,
        ..Default::default()
    };
    let mut totals = Vec::with_capacity(steps);
    let (mut t_beam, mut cpu_beam, mut cpu_geo) = (0.0, 0.0, 0.0);
    for _ in 0..steps {
        let (t, c0) = (Instant::now(), cpu_seconds());
        advance_beams(&mut model, dt, &mut |_, _, _| {})?;
        t_beam += t.elapsed().as_secs_f64();
        let c1 = cpu_seconds();
        cpu_beam += c1 - c0;
        let sys = &model.system;
        let g = coupler.update(&mesh, &bins, sys, sys.state())?;
        cpu_geo += cpu_seconds() - c1;
        c.all_rebuilt &= g.searched == n_beams;
        c.search_ms += 1e3 * g.t_search;
        c.segmentation_ms += 1e3 * g.t_segment;
        c.integration_ms += 1e3 * g.t_integrate;
        totals.push(1e3 * (g.t_search + g.t_segment + g.t_integrate));
        c.segments_min = c.segments_min.min(g.segments);
        c.segments_max = c.segments_max.max(g.segments);
        c.pairs_min = c.pairs_min.min(g.pairs);
        c.pairs_max = c.pairs_max.max(g.pairs);
        let len: f64 = coupler.points().map(|p| p.weight).sum();
        c.worst_length_error = c.worst_length_error.max((len - 20.0).abs());
        c.worst_uncovered = c.worst_uncovered.max(g.uncovered_length);
    }
    let n = steps.max(1) as f64;
    c.search_ms /= n;
    c.segmentation_ms /= n;
    c.integration_ms /= n;
    c.total_ms_mean = totals.iter().sum::<f64>() / n;
    totals.sort_by(f64::total_cmp);
    c.total_ms_median = totals.get(totals.len() / 2).copied().unwrap_or(f64::NAN);
    c.total_ms_max = totals.last().copied().unwrap_or(f64::NAN);
    c.beam_update_ms = 1e3 * t_beam / n;
    c.beam_update_cpu_ms = 1e3 * cpu_beam / n;
    c.total_cpu_ms_mean = 1e3 * cpu_geo / n;
    Ok(c)
}

/// The 1-minute load average (how shared the machine was).
pub fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Coupling against fluid time per step of a coupled run.
#[derive(Clone, Debug, Serialize)]
pub struct CostRow {
    pub case: String,
    pub steps: u64,
    pub cells: usize,
    pub beam_elements: usize,
    pub segments: Option<(usize, usize)>,
    pub coupling_seconds_per_step: f64,
    pub fluid_seconds_per_step: f64,
    pub ratio: f64,
}

/// `fbi bench coupling-cost`.
pub fn coupling_cost() -> anyhow::Result<Report> {
    let case = paper_size_copy(&lattice_case(), "coupling-cost-lattice")?;
    let lat = lattice_cost(&case, 500);
    let _ = std::fs::remove_dir_all(&case);
    let lat = lat?;
    let mut rows = Vec::new();
    for name in ["lattice", "obstacle"] {
        let src = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("foam-cases")
            .join(name);
        let tmp = edited_copy(&src, &format!("coupling-cost-{name}"), &[])?;
        let opts = crate::run::RunOptions {
            end_time: Some(0.01),
            progress: false,
            ..Default::default()
        };
        let s = crate::run::run_case(&tmp, &opts);
        let _ = std::fs::remove_dir_all(&tmp);
        let s = s?;
        rows.push(CostRow {
            case: format!("{name} (default size)"),
            steps: s.steps,
            cells: s.cells,
            beam_elements: s.beam_elements,
            segments: s.segments_range,
            coupling_seconds_per_step: s.mean_coupling_seconds,
            fluid_seconds_per_step: s.mean_fluid_seconds,
            ratio: s.mean_coupling_seconds / s.mean_fluid_seconds,
        });
    }
    let mut r = Report::new("coupling-cost");
    // The median is checked: single steps on a shared machine can be slowed
    // down several times by other processes.
    r.check(Check::at_most(
        "paper-size lattice: search + segmentation + integration ms per step (median)",
        lat.total_ms_median,
        20.0,
    ))
    .check(Check::at_most(
        "paper-size lattice: |coupled length - 20| (every step)",
        lat.worst_length_error,
        1e-9,
    ))
    .check(Check::at_most(
        "paper-size lattice: uncovered length (every step)",
        lat.worst_uncovered,
        0.0,
    ))
    .check(Check::at_least(
        "paper-size lattice: every strut re-built every step (1 = yes)",
        f64::from(u8::from(lat.all_rebuilt)),
        1.0,
    ));
    for row in &rows {
        r.check(Check::at_most(
            format!("{}: coupling / fluid time per step", row.case),
            row.ratio,
            0.1,
        ));
    }
    r.detail("lattice_paper_size", &lat)
        .detail(
            "paper_segments",
            "1,597 to 1,940 per step (1,200 elements, 114,688 hexes)",
        )
        .detail("threads", rayon::current_num_threads())
        .detail("load_average_1min", load_average())
        .detail("fluid_rows", &rows);
    let mut t = Table::new(
        "coupling-cost: coupling geometry vs fluid solve per step",
        &[
            "case",
            "steps",
            "cells",
            "beam_elements",
            "coupling_seconds_per_step",
            "fluid_seconds_per_step",
            "ratio",
        ],
    );
    for row in &rows {
        t.push(vec![
            row.case.as_str().into(),
            row.steps.into(),
            row.cells.into(),
            row.beam_elements.into(),
            row.coupling_seconds_per_step.into(),
            row.fluid_seconds_per_step.into(),
            row.ratio.into(),
        ])?;
    }
    r.table(t);
    Ok(r)
}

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

/// A temporary copy of the obstacle `case` at `n` cells across (3n x n x n
/// cells, the beam's elements unchanged): its `system/caseSize` line
/// rewritten. The caller removes it. Each call gets its own directory
/// (studies may run in parallel threads of one process).
pub fn resized_copy(case: &Path, n: usize, tag: &str) -> anyhow::Result<PathBuf> {
    static COPIES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = COPIES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tag = format!("{tag}-{k}");
    let text = std::fs::read_to_string(case.join("system/caseSize"))?;
    let from = text
        .lines()
        .find(|l| l.starts_with("nx "))
        .context("obstacle caseSize: no active 'nx' line")?
        .to_string();
    let elements = from
        .split("beamElements")
        .nth(1)
        .map(|s| s.trim().trim_end_matches(';').to_string())
        .context("obstacle caseSize: no beamElements")?;
    let to = format!("nx {};  ny {n};  nz {n};  beamElements {elements};", 3 * n);
    edited_copy(case, &tag, &[("system/caseSize", &from, &to)])
}

/// Sets top-level `key value;` entries of a dictionary file: the first line
/// whose first word is the key is replaced; a missing key is an error.
pub fn set_entries(file: &Path, entries: &[(&str, String)]) -> anyhow::Result<()> {
    let text =
        std::fs::read_to_string(file).with_context(|| format!("cannot read {}", file.display()))?;
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for (key, value) in entries {
        let line = lines
            .iter_mut()
            .find(|l| l.split_whitespace().next() == Some(key))
            .with_context(|| format!("{}: no entry '{key}'", file.display()))?;
        *line = format!("{key} {value};");
    }
    std::fs::write(file, lines.join("\n") + "\n")
        .with_context(|| format!("cannot write {}", file.display()))?;
    Ok(())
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
    plot(
        &dir.join("obstacle-convergence.svg"),
        &points,
        &profiles,
        foam.as_ref(),
    )
    .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    let mut r = Report::new("obstacle-convergence");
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

fn plot(
    path: &Path,
    points: &[ConvergencePoint],
    profiles: &[Vec<f64>],
    foam: Option<&(Vec<FoamPoint>, Vec<Vec<f64>>)>,
) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let (fp, fu): (&[FoamPoint], &[Vec<f64>]) = foam.map_or((&[], &[]), |f| (&f.0, &f.1));
    let root = SVGBackend::new(path, (900, 720)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(360);
    let (lo, hi) = profiles
        .iter()
        .chain(fu)
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let pad = 0.05 * (hi - lo).max(1e-6);
    let mut chart = ChartBuilder::on(&top)
        .caption(
            "steady u_x on y = 0.25, z = 0.5 (beam at x = 1.5); solid native, dashed OpenFOAM",
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..3.0, (lo - pad)..(hi + pad))?;
    chart.configure_mesh().x_desc("x").y_desc("u_x").draw()?;
    let colors = [BLUE, RED, GREEN, BLACK, MAGENTA];
    for (i, (p, u)) in points.iter().zip(profiles).enumerate() {
        let c = colors[i % colors.len()];
        chart
            .draw_series(LineSeries::new(
                (0..LINE_SAMPLES).map(|k| (line_x(k), u[k])),
                &c,
            ))?
            .label(format!("native h = 1/{}", p.n))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    for (i, (p, u)) in fp.iter().zip(fu).enumerate() {
        let c = colors[i % colors.len()];
        chart
            .draw_series(DashedLineSeries::new(
                (0..LINE_SAMPLES).map(|k| (line_x(k), u[k])),
                6,
                4,
                c.stroke_width(1),
            ))?
            .label(format!("OpenFOAM h = 1/{}", p.n))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 8, y)], c));
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE)
        .draw()?;
    let native: Vec<(f64, f64)> = points
        .iter()
        .filter_map(|p| p.l2_error.map(|e| (p.h, e)))
        .collect();
    let vs_native: Vec<(f64, f64)> = fp.iter().map(|p| (p.h, p.l2_error_vs_native)).collect();
    let vs_own: Vec<(f64, f64)> = fp
        .iter()
        .filter_map(|p| p.l2_error_vs_own_finest.map(|e| (p.h, e)))
        .collect();
    let all: Vec<(f64, f64)> = native
        .iter()
        .chain(&vs_native)
        .chain(&vs_own)
        .copied()
        .filter(|e| e.1 > 0.0 && e.1.is_finite())
        .collect();
    if !all.is_empty() {
        let (hmin, hmax) = all.iter().fold((f64::INFINITY, 0.0f64), |(a, b), e| {
            (a.min(e.0), b.max(e.0))
        });
        let (emin, emax) = all.iter().fold((f64::INFINITY, 0.0f64), |(a, b), e| {
            (a.min(e.1), b.max(e.1))
        });
        let mut chart = ChartBuilder::on(&bottom)
            .caption(
                "L2 error of u_x: native and OpenFOAM vs native finest, OpenFOAM vs its finest",
                ("sans-serif", 16),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(
                (hmin / 1.5..hmax * 1.5).log_scale(),
                (emin / 2.0..emax * 2.0).log_scale(),
            )?;
        chart
            .configure_mesh()
            .x_desc("h")
            .y_desc("L2 error")
            .draw()?;
        for (series, c, label) in [
            (&native, BLUE, "native vs native finest"),
            (&vs_native, RED, "OpenFOAM vs native finest"),
            (&vs_own, GREEN, "OpenFOAM vs OpenFOAM finest"),
        ] {
            if series.is_empty() {
                continue;
            }
            chart
                .draw_series(LineSeries::new(series.iter().copied(), &c))?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
            chart.draw_series(series.iter().map(|&p| Circle::new(p, 4, c.filled())))?;
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// `fbi bench step-cost` (see [`step_cost`]).
pub fn bench_step_cost() -> anyhow::Result<Report> {
    let params = step_cost::StepCostParams::from_env()?;
    let fbi = std::env::current_exe().context("the fbi binary")?;
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/obstacle");
    let c = step_cost::step_cost(&fbi, &src, &params)?;
    let table = step_cost::cost_table(&c)?;
    let dir = bench_dir("step-cost");
    std::fs::create_dir_all(&dir)?;
    table.write_csv(&dir.join("step-cost.csv"))?;
    let mut r = Report::new("step-cost");
    r.check(Check::at_least(
        "native: time steps run",
        c.native.steps as f64,
        params.native_steps as f64,
    ));
    if let Some(o) = &c.openfoam {
        r.check(Check::at_least(
            "OpenFOAM: time steps run",
            o.steps as f64,
            params.openfoam_steps as f64,
        ));
    }
    r.detail("params", &params)
        .detail("cost", &c)
        .detail(
            "openfoam",
            c.openfoam_missing
                .as_ref()
                .map_or("run".to_string(), |w| format!("not run: {w}")),
        )
        .detail(
            "step_time",
            "monitor.csv wall_seconds per step: native = fluid + coupling + beams + output; \
             OpenFOAM = time between two velocity frames at the sidecar (pimpleFoam's step + the sidecar's)",
        )
        .detail(
            "memory",
            "each path a child process; VmHWM of every process of its tree sampled every 20 ms in /proc, \
             summed (OpenFOAM: sidecar + pimpleFoam; blockMesh ran before, not counted); maxrss_bytes is \
             wait4's ru_maxrss, not below the largest process (see src/run/bench/process.rs)",
        )
        .detail("threads", rayon::current_num_threads())
        .detail("load_average_1min", load_average())
        .detail("output", dir.display().to_string());
    r.table(table);
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_l2_of_a_constant_is_the_constant() {
        assert!((line_l2(&vec![2.0; LINE_SAMPLES]) - 2.0).abs() < 1e-14);
    }
}
