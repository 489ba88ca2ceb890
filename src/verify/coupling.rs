//! Verifications of the penalty coupling (`fbi verify penalty-*`,
//! `fbi verify lattice-segments`).
//!
//! - [`penalty_obstacle`]: the rigid obstacle of `foam-cases/obstacle` in
//!   steady flow (inflow 1, slip walls, rho 1, mu 0.004) for eps over four
//!   decades. A penalty enforces K_FF u = 0 (the beam is at rest) up to
//!   g = f / eps with a force f that tends to the Lagrange multiplier of the
//!   exact constraint: the violation ||g|| must fall like 1/eps (log-log
//!   slope -1) and the force norm eps ||g|| converge (< 1 % change between
//!   the two largest eps). Also the reference check of 4C (the open-source
//!   successor of the paper's code), [`fourc_reference`]: on a 12 x 4 x 4
//!   channel with a clamped beam ending at a mesh node, eps = 1e13 pins the
//!   fluid velocity at that node to zero (|u| <= 1e-12).
//! - [`penalty_fiber`]: the free light fibre of `foam-cases/fiber` in the
//!   pseudo-1D oscillating flow u(t) = 0.5 (1 - cos(10 pi t)). Per unit
//!   length the fibre obeys rho A v' = eps (u - v): it lags the flow by
//!   e = -(rho A / eps) u' + O(eps^-2), so its velocity error against the
//!   fluid falls like 1/eps with the predicted amplitude
//!   rho A max|u'| / eps = 0.166 * 5 pi / eps.
//! - [`lattice_segments`]: the coupling geometry of the rotating lattice at
//!   the paper's size (1,200 elements, 114,688 hexes) over the quarter turn:
//!   every step the struts lie inside the tank (nothing uncovered) and the
//!   Gauss weights add up to the strut length 12 x 5/3 = 20; the segment
//!   count per step is reported next to the paper's 1,597 to 1,940.
//!
//! The coupling-cost benchmark lives in [`crate::bench::scenes`].

use std::path::{Path, PathBuf};

use anyhow::Context;
use nalgebra::Vector3;
use serde::Serialize;

use crate::coupling::config::{BeamForceWeighting, CouplingConfig};
use crate::coupling::coupler::{Coupler, CouplerParams};
use crate::beam::cases::{line_nodes, props};
use crate::beam::system::{BeamSpec, ElementType};
use crate::beam::BeamSystem;
use crate::fluid::{
    CouplingTerms, FluidBcs, FluidParams, FluidSolver, HookContext, LinearSolverKind, TimeFunction,
    VelocityBc,
};
use crate::mesh::locate::CellBins;
use crate::mesh::HexMesh;
use crate::report::{Check, Report};

/// Least-squares slope of log y against log x.
pub fn log_slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let num: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let den: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    num / den
}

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

/// The outcome of the 4C reference check.
#[derive(Clone, Debug, Serialize)]
pub struct FourCResult {
    /// Fluid velocity at the mesh node at the beam tip (0, 0, 0) after 2 steps.
    pub u_tip: [f64; 3],
    pub u_tip_norm: f64,
    /// Largest velocity in the channel (for scale).
    pub max_u: f64,
    pub violation: f64,
    /// Newton residual histories of the two steps.
    pub residuals: Vec<Vec<f64>>,
}

/// The 4C check: 12 x 4 x 4 hex8 channel [-1.5, 1.5] x [-0.5, 0.5]^2,
/// mu = 0.004, rho = 1, inflow 0.1 ramped by 0.5 (1 - cos(200 pi t)) until
/// t = 0.005 at x = -1.5, zero traction at x = 1.5, slip on the four side
/// walls (the reference does not state them), theta = 1, dt = 1e-3, two
/// steps; a beam clamped at rest from (0, -0.5, 0) to (0, 0, 0) in 5
/// torsion-free elements, eps = 1e13, beamToFluid.
pub fn fourc_reference() -> anyhow::Result<FourCResult> {
    let mesh = HexMesh::structured_box([12, 4, 4], [-1.5, -0.5, -0.5], [1.5, 0.5, 0.5]);
    let ramp = TimeFunction::Ramp {
        kind: crate::function::RampKind::HalfCosine,
        start: 0.0,
        duration: 0.005,
    };
    let bcs = FluidBcs::default()
        .with("xmin", VelocityBc::scaled([0.1, 0.0, 0.0], &ramp))
        .with("xmax", VelocityBc::ZeroTraction)
        .with("ymin", VelocityBc::Slip)
        .with("ymax", VelocityBc::Slip)
        .with("zmin", VelocityBc::Slip)
        .with("zmax", VelocityBc::Slip);
    let params = FluidParams {
        rho: 1.0,
        mu: 0.004,
        theta: 1.0,
        linear: LinearSolverKind::Direct,
        ..Default::default()
    };
    let mut fluid = FluidSolver::new(mesh.clone(), params, bcs)?;
    let text = "beams { beam { element TF; geometry { type line; start (0 -0.5 0); end (0 0 0); elements 5; } \
                material { E 1e7; rho 1; } section { radius 0.01; } dirichlet ( { node start; dofs (clamp); } ); } } \
                analysis { type dynamic; dt 1e-3; endTime 2e-3; } coupling { algorithm beamToFluid; penalty 1e13; }";
    let file = Path::new("fourc/constant/beamProperties");
    let bc = crate::case::beams::parse_beam_case(crate::foam::parse_str(text, file)?.body, file)?;
    let mut beams = bc.model()?;
    let config = bc.coupling.clone().context("coupling")?;
    let bins = CellBins::new(&mesh)?;
    let mut coupler = Coupler::new(&beams.system, &[], config.penalty, CouplerParams::default())?;
    let mut alg = crate::coupling::algorithm::OneWayCoupling::new(config);
    let mut residuals = Vec::new();
    let mut violation = 0.0;
    for _ in 0..2 {
        let r = alg.step(&mut fluid, &mut beams, &mut coupler, &bins, 1e-3)?;
        residuals.push(r.fluid.map(|f| f.residuals).unwrap_or_default());
        violation = r.constraint.violation;
    }
    let tip = mesh
        .points
        .iter()
        .position(|p| p.coords.norm() < 1e-12)
        .context("no mesh node at (0, 0, 0)")?;
    let u = fluid.velocity(tip);
    Ok(FourCResult {
        u_tip: [u.x, u.y, u.z],
        u_tip_norm: u.norm(),
        max_u: fluid
            .velocities()
            .iter()
            .map(|v| v.norm())
            .fold(0.0, f64::max),
        violation,
        residuals,
    })
}

/// `fbi verify penalty-obstacle`.
pub fn penalty_obstacle() -> anyhow::Result<Report> {
    let eps = [1e2, 1e3, 1e4, 1e5, 1e6];
    let sweep = obstacle_sweep([24, 8, 8], 8, &eps)?;
    let mut r = obstacle_report("penalty-obstacle", &sweep);
    let f = fourc_reference()?;
    r.check(Check::at_most(
        "4C check: |u| at the beam tip node, eps = 1e13",
        f.u_tip_norm,
        1e-12,
    ));
    r.detail("mesh", "24 x 8 x 8, h = 1/8; beam of 8 TF elements");
    r.detail("fourc", &f);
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
    r
}

/// One run of the fibre sweep.
#[derive(Clone, Debug, Serialize)]
pub struct FiberPoint {
    pub eps: f64,
    /// max over t in [0.2, end] of (int |v_b - u|^2 ds / L)^(1/2).
    pub mismatch: f64,
    /// rho A max|u'| / eps.
    pub predicted: f64,
    /// Most fixed-point iterations in a step, and whether every step converged.
    pub max_iterations: usize,
    pub all_converged: bool,
    pub steps: u64,
}

/// The fibre case of the repository.
pub fn fiber_case() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/fiber")
}

/// Runs the fibre scene (in memory, nothing is written) to `end_time` for
/// each eps with the given force weighting.
pub fn fiber_sweep(
    case: &Path,
    eps: &[f64],
    weighting: BeamForceWeighting,
    end_time: Option<f64>,
) -> anyhow::Result<Vec<FiberPoint>> {
    let mut out = Vec::new();
    for &e in eps {
        let mut scene = crate::run::build_scene(case, end_time)?;
        let (Some(fl), Some(bs)) = (scene.fluid.as_mut(), scene.beams.as_mut()) else {
            anyhow::bail!("{}: not a coupled scene", case.display());
        };
        let base = scene
            .coupling
            .as_ref()
            .context("coupling")?
            .algorithm
            .config()
            .clone();
        let config = CouplingConfig {
            penalty: e,
            beam_force_weighting: weighting,
            ..base
        };
        let mut c = crate::run::build_coupling(&config, bs, fl.solver.mesh())?;
        let rho_a = bs.model.system.beams[0].props.rho_a;
        let (dt, n) = (fl.control.delta_t, fl.control.n_steps());
        let mut p = FiberPoint {
            eps: e,
            mismatch: 0.0,
            predicted: rho_a * 5.0 * std::f64::consts::PI / e,
            max_iterations: 0,
            all_converged: true,
            steps: n,
        };
        for _ in 0..n {
            let r = c
                .algorithm
                .step(&mut fl.solver, &mut bs.model, &mut c.coupler, &c.bins, dt)?;
            p.max_iterations = p.max_iterations.max(r.iterations);
            p.all_converged &= r.converged;
            if fl.solver.time() >= 0.2 - 1e-9 {
                let sys = &bs.model.system;
                let m = c
                    .coupler
                    .velocity_mismatch(fl.solver.mesh(), sys, sys.state(), &fl.solver.velocities())
                    .0;
                p.mismatch = p.mismatch.max(m);
            }
        }
        out.push(p);
    }
    Ok(out)
}

/// `fbi verify penalty-fiber`.
pub fn penalty_fiber() -> anyhow::Result<Report> {
    let eps = [1e2, 1e3, 1e4, 1e5];
    let case = fiber_case();
    let sweep = fiber_sweep(&case, &eps, BeamForceWeighting::EndOfStep, None)?;
    let mut r = fiber_report("penalty-fiber", &sweep);
    let ga = fiber_sweep(&case, &eps, BeamForceWeighting::GenAlpha, None)?;
    r.detail("sweep_gen_alpha_weighting", &ga);
    r.detail(
        "slope_gen_alpha_weighting",
        log_slope(&eps, &ga.iter().map(|p| p.mismatch).collect::<Vec<_>>()),
    );
    Ok(r)
}

/// The checks of a fibre sweep: log-log slope -1 over all eps, amplitude
/// within 10 % of rho A max|u'| / eps at the largest eps, fixed points converged.
pub fn fiber_report(name: &str, sweep: &[FiberPoint]) -> Report {
    let mut r = Report::new(name);
    let eps: Vec<f64> = sweep.iter().map(|p| p.eps).collect();
    let m: Vec<f64> = sweep.iter().map(|p| p.mismatch).collect();
    let slope = log_slope(&eps, &m);
    let last = sweep.last().expect("non-empty sweep");
    r.check(Check::at_most(
        "velocity error ~ 1/eps: |slope + 1|",
        (slope + 1.0).abs(),
        0.05,
    ));
    r.check(Check::at_most(
        "error / (rho A max|u'| / eps) - 1 at the largest eps",
        (last.mismatch / last.predicted - 1.0).abs(),
        0.1,
    ));
    r.check(Check::at_least(
        "fixed points converged (1 = all steps)",
        if sweep.iter().all(|p| p.all_converged) {
            1.0
        } else {
            0.0
        },
        1.0,
    ));
    r.detail("sweep", sweep);
    r.detail("slope", slope);
    r
}

/// Copies a case directory (files and sub-directories, not `fbi/`) to `dst`.
pub fn copy_case(src: &Path, dst: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dst)?;
    for e in std::fs::read_dir(src).with_context(|| format!("cannot read {}", src.display()))? {
        let e = e?;
        let to = dst.join(e.file_name());
        if e.file_type()?.is_dir() {
            if e.file_name() != "fbi" {
                copy_case(&e.path(), &to)?;
            }
        } else {
            std::fs::copy(e.path(), &to)?;
        }
    }
    Ok(())
}

/// The lattice case of the repository.
pub fn lattice_case() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/lattice")
}

/// A copy of `src` with text replacements applied to some of its files
/// (`(relative path, from, to)`), in a fresh directory under the system
/// temp dir (the caller removes it).
pub fn edited_copy(src: &Path, tag: &str, edits: &[(&str, &str, &str)]) -> anyhow::Result<PathBuf> {
    let dst = std::env::temp_dir().join(format!("fbi-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dst);
    copy_case(src, &dst)?;
    for (file, from, to) in edits {
        let p = dst.join(file);
        let text =
            std::fs::read_to_string(&p).with_context(|| format!("cannot read {}", p.display()))?;
        anyhow::ensure!(
            text.contains(from),
            "{}: no '{from}' to replace",
            p.display()
        );
        std::fs::write(&p, text.replace(from, to))?;
    }
    Ok(dst)
}

/// A copy of a case at the paper's size: the one documented change of its
/// `system/caseSize` (the only active line is commented out, the last
/// commented entry line is made active). The caller removes the copy.
pub fn paper_size_copy(src: &Path, tag: &str) -> anyhow::Result<PathBuf> {
    let file = src.join("system/caseSize");
    let text = std::fs::read_to_string(&file)
        .with_context(|| format!("cannot read {}", file.display()))?;
    let lines: Vec<&str> = text.lines().collect();
    let is_entry = |l: &str| l.contains(';');
    let active: Vec<usize> = (0..lines.len())
        .filter(|&i| is_entry(lines[i]) && !lines[i].trim_start().starts_with("//"))
        .collect();
    let paper = (0..lines.len())
        .rev()
        .find(|&i| is_entry(lines[i]) && lines[i].trim_start().starts_with("// "));
    let (&[default], Some(paper)) = (active.as_slice(), paper) else {
        anyhow::bail!(
            "{}: expected one active size line and a commented paper line",
            file.display()
        );
    };
    let (from, to) = (
        lines[default],
        lines[paper].trim_start().trim_start_matches("// "),
    );
    edited_copy(src, tag, &[("system/caseSize", from, to)])
}

/// The coupling geometry of one lattice sample.
#[derive(Clone, Debug, Serialize)]
pub struct LatticeSample {
    pub time: f64,
    pub angle: f64,
    pub pairs: usize,
    pub segments: usize,
    pub shared_segments: usize,
    pub coupled_length: f64,
    pub uncovered_length: f64,
    pub seconds: f64,
}

/// Turns the lattice of `case` rigidly (the prescribed rotation of its
/// beamProperties, applied directly to the stress-free state) through
/// `samples + 1` equally spaced times in [0, t_end] and records the
/// coupling geometry at each.
pub fn lattice_geometry(
    case: &Path,
    t_end: f64,
    samples: usize,
) -> anyhow::Result<Vec<LatticeSample>> {
    let mesh = crate::run::load_mesh(case)?;
    let bins = CellBins::new(&mesh)?;
    let bc = crate::case::read_beam_case(case)?.context("lattice: no beamProperties")?;
    let model = bc.model()?;
    let sys = &model.system;
    let rot = sys
        .conditions
        .rigid
        .first()
        .context("lattice: no rigid rotation")?;
    let axis = nalgebra::Unit::new_normalize(Vector3::from(rot.axis));
    let centre = Vector3::from(rot.centre);
    let mut coupler = Coupler::new(sys, &[], 1.0, CouplerParams::default())?;
    let mut out = Vec::new();
    for k in 0..=samples {
        let t = t_end * k as f64 / samples as f64;
        let angle = rot.omega.integral(0.0, t)?;
        let q = nalgebra::Rotation3::from_axis_angle(&axis, angle);
        let mut st = sys.state().clone();
        for b in &sys.beams {
            for nd in &b.nodes {
                let p0 = Vector3::from_fn(|i, _| sys.x0[nd.pos + i]) - centre;
                let t0 = Vector3::from_fn(|i, _| sys.x0[nd.tan + i]);
                let (p, tt) = (q * p0 + centre, q * t0);
                for i in 0..3 {
                    st.x[nd.pos + i] = p[i];
                    st.x[nd.tan + i] = tt[i];
                }
            }
        }
        let g = coupler.update(&mesh, &bins, sys, &st)?;
        out.push(LatticeSample {
            time: t,
            angle,
            pairs: g.pairs,
            segments: g.segments,
            shared_segments: coupler
                .geometries()
                .filter_map(|(_, g)| g)
                .map(|g| g.shared_segments)
                .sum(),
            coupled_length: coupler
                .geometries()
                .filter_map(|(_, g)| g)
                .map(|g| g.coupled_length)
                .sum(),
            uncovered_length: g.uncovered_length,
            seconds: g.t_search + g.t_segment + g.t_integrate,
        });
    }
    Ok(out)
}

/// `fbi verify lattice-segments`: the paper-sized lattice (the documented
/// paper lines of `foam-cases/lattice`: 114,688 hexes, 1,200 elements)
/// turned through the quarter turn, sampled every 5e-3.
pub fn lattice_segments() -> anyhow::Result<Report> {
    let case = paper_size_copy(&lattice_case(), "lattice-paper")?;
    let samples = lattice_geometry(&case, 0.5, 100);
    let _ = std::fs::remove_dir_all(&case);
    let samples = samples?;
    let mut r = Report::new("lattice-segments");
    let worst_len = samples
        .iter()
        .map(|s| (s.coupled_length - 20.0).abs())
        .fold(0.0, f64::max);
    let worst_unc = samples
        .iter()
        .map(|s| s.uncovered_length)
        .fold(0.0, f64::max);
    let lo = samples.iter().map(|s| s.segments).min().unwrap_or(0);
    let hi = samples.iter().map(|s| s.segments).max().unwrap_or(0);
    let mut ms: Vec<f64> = samples.iter().map(|s| 1e3 * s.seconds).collect();
    ms.sort_by(f64::total_cmp);
    r.check(Check::at_most(
        "max |coupled length - 20| over the samples",
        worst_len,
        1e-9,
    ));
    r.check(Check::at_most("max uncovered length", worst_unc, 0.0));
    r.check(Check::at_least(
        "distinct segment counts over the turn",
        {
            let mut v: Vec<usize> = samples.iter().map(|s| s.segments).collect();
            v.sort_unstable();
            v.dedup();
            v.len() as f64
        },
        2.0,
    ));
    r.detail("segments_min", lo);
    r.detail("segments_max", hi);
    r.detail(
        "paper_segments",
        "1,597 to 1,940 per step (1,200 elements, 114,688 hexes)",
    );
    r.detail(
        "geometry_ms_median",
        ms.get(ms.len() / 2).copied().unwrap_or(f64::NAN),
    );
    r.detail("samples", &samples);
    Ok(r)
}
