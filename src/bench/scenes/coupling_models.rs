//! `fbi bench coupling-models`: the line and cross-section coupling models
//! on a cylinder in a box, refined from h = 2d to h = d/4, against a
//! body-fitted solution of the same cylinder.
//!
//! The scene (`foam-cases/cylinder-box`): a rigid cylinder of diameter
//! d = 0.1 along z at (0.4, 0.3) in the box [0, 1.2] x [0, 0.6] x [0, 0.1],
//! uniform inflow 1, zero-traction outflow, slip walls, nu = 0.05 (Re = 2),
//! steady (`ddtSchemes steadyState`, one solve), one cell deep in z, so the
//! flow is two-dimensional. The reference
//! (`foam-cases/cylinder-box-bodyfitted`) is something fbi did not
//! compute: the cylinder as a no-slip hole in an O-grid, blockMesh +
//! simpleFoam, its lines and drag stored in `reference/level-L/` (the
//! finest level stored is used; `summary.txt` has its drag).
//!
//! Per model (`line`, `crossSection` with 16 perimeter lines) and mesh
//! (nx = 6, 12, 24, 48: h = 0.2, 0.1, 0.05, 0.025 = 2d ... d/4;
//! `FBI_BENCH_CM_N` overrides the list), the native path (`fbi run`, a
//! child process): rms and max of |u_x - u_x,ref| over the reference
//! points of each line ([`LINES`]; points inside the cylinder are not in
//! the reference), and the drag per unit length, the net penalty force
//! over the coupled length (`penalty_force_total / coupled_length` of
//! monitor.csv), against the body-fitted drag. The coupling's own cost
//! (search, segmentation, integration: `t_search + t_segment +
//! t_integrate` of monitor.csv) is reported per run.
//!
//! The OpenFOAM path (`fbi run CASE --fluid openfoam`: pimpleFoam + the
//! fvOption + the beam sidecar, same lines of integration, per-cell terms)
//! runs the same case in time (Euler, dt = 0.01, to t = 3, where the
//! steady state is reached), sampled by a `sets` function object at the
//! reference's points; drag from the sidecar's `force_x`. Skipped when
//! OpenFOAM is not installed, or with `FBI_BENCH_CM_PATHS=native`. The
//! difference between the two paths is reported per mesh (rms over the
//! reference points).
//!
//! The cost per step of the geometry (search, segmentation, integration)
//! of each model: the default obstacle turned about z (re-searched every
//! step), 20 steps, from its profile.json, beside the fluid's.
//!
//! Checks: with crossSection the rms error on every line decreases from
//! each mesh to the next; the observed order between the two finest
//! meshes is reported; the drag at the finest mesh is within 5 % of the
//! body-fitted drag. The line model's figures are reported beside them
//! (no check: it is expected to stall below h = d).
//! Output (`$FBI_BENCH_DIR/coupling-models`): `coupling-models.csv`,
//! `coupling-models.json` (the report) and `coupling-models.svg`/`.png`,
//! written with the report by `fbi bench` ([`Report::write_plots`]).

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::Context;
use nalgebra::Vector3;
use serde::Serialize;

use super::obstacle_front::read_xy;
use super::openfoam::openfoam_unavailable;
use super::process::run_child;
use crate::bench::{bench_dir, load_average};
use crate::compare::native_velocity_at;
use crate::output::plot::{Colour, Figure, Layout, Mark, Panel, Series};
use crate::report::{Check, Report, Table};
use crate::verify::cases::edited_copy;

/// The cylinder's diameter.
pub const DIAMETER: f64 = 0.1;
/// The box's depth (the coupled length of the cylinder).
pub const DEPTH: f64 = 0.1;

/// A reference line: `name` as in the reference case's `sets`, along
/// coordinate `axis` through `at`.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct LineDef {
    pub name: &'static str,
    pub at: [f64; 3],
    pub axis: usize,
}

impl LineDef {
    pub fn point(&self, s: f64) -> Vector3<f64> {
        let mut p = Vector3::from(self.at);
        p[self.axis] = s;
        p
    }
}

/// The `sets` of `foam-cases/cylinder-box-bodyfitted/system/controlDict`.
pub const LINES: [LineDef; 3] = [
    // Behind the cylinder, 2 radii downstream of its axis.
    LineDef {
        name: "x0.6_vertical",
        at: [0.6, 0.0, 0.05],
        axis: 1,
    },
    // Across the cylinder's axis: the flow beside it.
    LineDef {
        name: "x0.4_vertical",
        at: [0.4, 0.0, 0.05],
        axis: 1,
    },
    // Streamwise, 2 radii off the axis.
    LineDef {
        name: "y0.4_streamwise",
        at: [0.0, 0.4, 0.05],
        axis: 0,
    },
];

/// The stored body-fitted reference: level, per line (coordinate, u_x),
/// drag per unit length.
#[derive(Clone, Debug)]
pub struct Reference {
    pub level: u32,
    pub lines: Vec<Vec<(f64, f64)>>,
    pub drag: f64,
}

fn reference_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/cylinder-box-bodyfitted/reference")
}

/// The finest complete level stored (or `level`).
pub fn read_reference(level: Option<u32>) -> anyhow::Result<Reference> {
    let root = reference_root();
    let complete = |l: u32| {
        let d = root.join(format!("level-{l}"));
        d.join("summary.txt").is_file()
            && LINES
                .iter()
                .all(|x| d.join(format!("{}_U.xy", x.name)).is_file())
    };
    let level = match level {
        Some(l) => l,
        None => std::fs::read_dir(&root)
            .with_context(|| format!("cannot read {}", root.display()))?
            .flatten()
            .filter_map(|e| e.file_name().to_str()?.strip_prefix("level-")?.parse().ok())
            .filter(|&l| complete(l))
            .max()
            .with_context(|| format!("{}: no complete reference level", root.display()))?,
    };
    anyhow::ensure!(
        complete(level),
        "{}: level {level} is not stored",
        root.display()
    );
    let dir = root.join(format!("level-{level}"));
    let lines = LINES
        .iter()
        .map(|l| read_xy(&dir.join(format!("{}_U.xy", l.name))))
        .collect::<anyhow::Result<_>>()?;
    let summary = dir.join("summary.txt");
    let text = std::fs::read_to_string(&summary)?;
    let drag = text
        .lines()
        .find_map(|l| l.strip_prefix("drag_per_length "))
        .and_then(|v| v.trim().parse().ok())
        .with_context(|| format!("{}: no drag_per_length", summary.display()))?;
    Ok(Reference { level, lines, drag })
}

/// One run: a model on a mesh.
#[derive(Clone, Debug, Serialize)]
pub struct ModelRun {
    /// `native` or `openfoam`.
    pub path: String,
    pub model: String,
    pub nx: usize,
    pub h: f64,
    pub h_over_d: f64,
    /// Per line: rms and max |u_x - u_x,ref|.
    pub rms: Vec<f64>,
    pub max: Vec<f64>,
    pub drag: f64,
    pub drag_error_relative: f64,
    pub segments: f64,
    /// Search + segmentation + integration of the coupling (s).
    pub t_coupling_geometry: f64,
    pub t_fluid: f64,
    pub wall_seconds: f64,
    /// u_x at the reference points, line after line (NaN: not sampled).
    #[serde(skip)]
    pub u: Vec<f64>,
}

/// The last row of a monitor.csv as (column, value) lookups.
fn last_monitor_row(path: &Path) -> anyhow::Result<impl Fn(&str) -> anyhow::Result<f64>> {
    monitor_row(path, 1)
}

/// The `from_end`-th row from the end (1: the last) of a monitor.csv.
fn monitor_row(
    path: &Path,
    from_end: usize,
) -> anyhow::Result<impl Fn(&str) -> anyhow::Result<f64>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<String> = lines
        .next()
        .context("empty monitor")?
        .split(',')
        .map(str::to_string)
        .collect();
    let rows: Vec<&str> = lines.collect();
    let row: Vec<f64> = rows
        .len()
        .checked_sub(from_end)
        .map(|k| rows[k])
        .context("monitor without enough rows")?
        .split(',')
        .map(|v| v.parse().unwrap_or(f64::NAN))
        .collect();
    let path = path.to_path_buf();
    Ok(move |c: &str| {
        let k = header
            .iter()
            .position(|h| h == c)
            .with_context(|| format!("{}: no column {c}", path.display()))?;
        Ok(row[k])
    })
}

/// The `sets` function object sampling [`LINES`] at the reference's points.
fn sampling_functions() -> String {
    let mut sets = String::new();
    for l in &LINES {
        let (mut a, mut b) = (Vector3::from(l.at), Vector3::from(l.at));
        a[l.axis] = 0.0;
        b[l.axis] = if l.axis == 0 { 1.2 } else { 0.6 };
        sets.push_str(&format!(
            "            {} {{ type uniform; axis {}; start ({} {} {}); end ({} {} {}); nPoints {}; }}\n",
            l.name,
            ["x", "y", "z"][l.axis],
            a.x,
            a.y,
            a.z,
            b.x,
            b.y,
            b.z,
            if l.axis == 0 { 241 } else { 121 }
        ));
    }
    format!(
        "\nfunctions\n{{\n    lines\n    {{\n        type sets;\n        libs (\"libsampling.so\");\n        \
         writeControl writeTime;\n        interpolationScheme cellPoint;\n        setFormat raw;\n        \
         fields (U);\n        sets\n        (\n{sets}        );\n    }}\n}}\n"
    )
}

/// Per reference line, the run's u_x at the reference's points (None:
/// not sampled).
fn run_velocities(
    path: &str,
    case: &Path,
    reference: &Reference,
) -> anyhow::Result<Vec<Vec<Option<f64>>>> {
    if path == "native" {
        let points: Vec<Vector3<f64>> = reference
            .lines
            .iter()
            .zip(&LINES)
            .flat_map(|(r, l)| r.iter().map(|&(s, _)| l.point(s)))
            .collect();
        let (_, u) = native_velocity_at(case, &points)?;
        let mut at = u.into_iter();
        return Ok(reference
            .lines
            .iter()
            .map(|r| at.by_ref().take(r.len()).map(|u| u.map(|u| u[0])).collect())
            .collect());
    }
    let dir = case.join("postProcessing/lines");
    let last = std::fs::read_dir(&dir)
        .with_context(|| format!("no sampled lines in {}", dir.display()))?
        .flatten()
        .filter_map(|e| Some((e.file_name().to_str()?.parse::<f64>().ok()?, e.path())))
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .with_context(|| format!("{}: no time directory", dir.display()))?
        .1;
    let key = |s: f64| format!("{s:.6}");
    LINES
        .iter()
        .zip(&reference.lines)
        .map(|(l, r)| {
            let got: std::collections::HashMap<String, f64> =
                read_xy(&last.join(format!("{}_U.xy", l.name)))?
                    .into_iter()
                    .map(|(s, u)| (key(s), u))
                    .collect();
            Ok(r.iter().map(|&(s, _)| got.get(&key(s)).copied()).collect())
        })
        .collect()
}

/// Runs `model` at `nx` cells along x on a copy of the case, native path.
pub fn run_model(
    fbi: &Path,
    model: &str,
    nx: usize,
    reference: &Reference,
) -> anyhow::Result<ModelRun> {
    run_model_on("native", fbi, model, nx, reference)
}

/// [`run_model`] on `path`: `native` (steady) or `openfoam` (in time to
/// t = 3, see the module doc).
pub fn run_model_on(
    path: &str,
    fbi: &Path,
    model: &str,
    nx: usize,
    reference: &Reference,
) -> anyhow::Result<ModelRun> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/cylinder-box");
    let model_edit = format!("model       {model};");
    let mut edits: Vec<(&str, &str, &str)> = vec![(
        "constant/beamProperties",
        "model       crossSection;",
        &model_edit,
    )];
    if path == "openfoam" {
        edits.extend([
            (
                "system/fvSchemes",
                "default         steadyState;",
                "default         Euler;",
            ),
            (
                "system/controlDict",
                "endTime         1;",
                "endTime         3;",
            ),
            (
                "system/controlDict",
                "deltaT          1;",
                "deltaT          0.01;",
            ),
            (
                "system/controlDict",
                "writeInterval   1;",
                "writeInterval   300;",
            ),
            (
                "constant/beamProperties",
                "analysis    { type dynamic; dt 1; endTime 1; }",
                "analysis    { type dynamic; dt 0.01; endTime 3; }",
            ),
        ]);
    }
    let case = edited_copy(
        &src,
        &format!("coupling-models-{path}-{model}-{nx}"),
        &edits,
    )?;
    let size = case.join("system/caseSize");
    let text = std::fs::read_to_string(&size)?;
    let line = format!("nx {nx};  ny {};  nz 1;  beamElements 2;", nx / 2);
    std::fs::write(
        &size,
        text.replace("nx 24;  ny 12;  nz 1;  beamElements 2;", &line),
    )?;
    let mut c = Command::new(fbi);
    c.arg("run").arg(&case);
    if path == "openfoam" {
        let cd = case.join("system/controlDict");
        let mut t = std::fs::read_to_string(&cd)?;
        t.push_str(&sampling_functions());
        std::fs::write(&cd, t)?;
        c.args(["--fluid", "openfoam"]);
    }
    let child = run_child(&mut c, &case.join("log.fbi"))?;
    anyhow::ensure!(
        child.exit_code == Some(0),
        "{}: fbi run failed (see {})",
        case.display(),
        case.join("log.err").display()
    );
    let u = run_velocities(path, &case, reference)?;
    let (mut rms, mut max) = (Vec::new(), Vec::new());
    for (r, u) in reference.lines.iter().zip(&u) {
        let (mut s2, mut m, mut n) = (0.0, 0.0f64, 0usize);
        for (&(_, uref), u) in r.iter().zip(u) {
            let u = u.context("a reference point not sampled")?;
            let e = (u - uref).abs();
            s2 += e * e;
            m = m.max(e);
            n += 1;
        }
        rms.push((s2 / n.max(1) as f64).sqrt());
        max.push(m);
    }
    let (drag, segments, t_geometry, t_fluid) = if path == "native" {
        let col = last_monitor_row(&case.join("fbi/native/monitor.csv"))?;
        (
            col("penalty_force_total")? / col("coupled_length")?,
            col("segments")?,
            col("t_search")? + col("t_segment")? + col("t_integrate")?,
            col("t_fluid")?,
        )
    } else {
        // The last row (the final time) has no fluid values: the one before.
        let col = monitor_row(&case.join("fbi/openfoam/monitor.csv"), 2)?;
        (
            col("force_x")? / col("coupled_length")?,
            col("segments")?,
            col("t_geometry")?,
            f64::NAN,
        )
    };
    let run = ModelRun {
        path: path.to_string(),
        u: u.into_iter()
            .flatten()
            .map(|x| x.unwrap_or(f64::NAN))
            .collect(),
        model: model.to_string(),
        nx,
        h: 1.2 / nx as f64,
        h_over_d: 1.2 / nx as f64 / DIAMETER,
        rms,
        max,
        drag,
        drag_error_relative: (drag - reference.drag) / reference.drag,
        segments,
        t_coupling_geometry: t_geometry,
        t_fluid,
        wall_seconds: child.wall_seconds,
    };
    let _ = std::fs::remove_dir_all(&case);
    Ok(run)
}

fn sizes_from_env() -> anyhow::Result<Vec<usize>> {
    match std::env::var("FBI_BENCH_CM_N") {
        Err(_) => Ok(vec![6, 12, 24, 48]),
        Ok(s) => s
            .split(',')
            .map(|x| {
                let n: usize = x
                    .trim()
                    .parse()
                    .with_context(|| format!("FBI_BENCH_CM_N: '{x}'"))?;
                anyhow::ensure!(n >= 2 && n % 2 == 0, "FBI_BENCH_CM_N: {n} is not even");
                Ok(n)
            })
            .collect(),
    }
}

/// The coupling geometry's cost per step of `model` (search +
/// segmentation + integration, s) on the default obstacle turned about z
/// (omega = 2: re-searched every step), 20 steps, from profile.json.
pub fn sweeping_geometry_cost(fbi: &Path, model: &str) -> anyhow::Result<(f64, f64)> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/obstacle");
    let bp = "constant/beamProperties";
    let case = edited_copy(
        &src,
        &format!("coupling-models-sweep-{model}"),
        &[
            (
                bp,
                "gaussPoints 6;",
                &format!("gaussPoints 6; model {model};"),
            ),
            (bp, "axis (0 1 0); omega 0;", "axis (0 0 1); omega 2;"),
            (
                "system/controlDict",
                "endTime         0.5;",
                "endTime         0.02;",
            ),
        ],
    )?;
    let mut c = Command::new(fbi);
    c.arg("run").arg(&case);
    let child = run_child(&mut c, &case.join("log.fbi"))?;
    anyhow::ensure!(
        child.exit_code == Some(0),
        "{}: fbi run failed",
        case.display()
    );
    let p: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(
        case.join("fbi/native/profile.json"),
    )?)?;
    let c = &p["coupling"];
    let f = |k: &str| {
        c[k].as_f64()
            .with_context(|| format!("profile.json: no coupling.{k}"))
    };
    let steps = f("steps")?;
    let geometry =
        (f("search_seconds")? + f("segmentation_seconds")? + f("integration_seconds")?) / steps;
    let fluid = p["fluid"]["seconds"]
        .as_f64()
        .context("profile.json: no fluid.seconds")?
        / steps;
    let _ = std::fs::remove_dir_all(&case);
    Ok((geometry, fluid))
}

/// `fbi bench coupling-models`.
pub fn coupling_models() -> anyhow::Result<Report> {
    let reference = read_reference(None)?;
    let sizes = sizes_from_env()?;
    let fbi = std::env::current_exe().context("the fbi binary")?;
    let dir = bench_dir("coupling-models");
    std::fs::create_dir_all(&dir)?;
    let mut paths = match std::env::var("FBI_BENCH_CM_PATHS") {
        Ok(p) => p.split(',').map(|x| x.trim().to_string()).collect(),
        Err(_) => vec!["native".to_string(), "openfoam".to_string()],
    };
    let missing = openfoam_unavailable();
    if let Some(why) = &missing {
        eprintln!("coupling-models: OpenFOAM path not run: {why}");
        paths.retain(|p| p != "openfoam");
    }
    let mut runs = Vec::new();
    for path in &paths {
        anyhow::ensure!(
            path == "native" || path == "openfoam",
            "FBI_BENCH_CM_PATHS: unknown path '{path}' (native, openfoam)"
        );
        for model in ["line", "crossSection"] {
            for &nx in &sizes {
                eprintln!(
                    "coupling-models: {path}, {model}, h = {:.3}d ...",
                    1.2 / nx as f64 / DIAMETER
                );
                let r = run_model_on(path, &fbi, model, nx, &reference)?;
                eprintln!(
                    "    rms u_x error {}, drag {:.4} ({:+.1} %), {:.1} s",
                    r.rms
                        .iter()
                        .map(|e| format!("{e:.3e}"))
                        .collect::<Vec<_>>()
                        .join(" / "),
                    r.drag,
                    100.0 * r.drag_error_relative,
                    r.wall_seconds
                );
                runs.push(r);
            }
        }
    }
    // Native against OpenFOAM, per model and mesh: rms over all reference points.
    let mut between = Vec::new();
    for a in runs.iter().filter(|r| r.path == "native") {
        if let Some(b) = runs
            .iter()
            .find(|b| b.path == "openfoam" && b.model == a.model && b.nx == a.nx)
        {
            let d: Vec<f64> =
                a.u.iter()
                    .zip(&b.u)
                    .map(|(x, y)| x - y)
                    .filter(|d| d.is_finite())
                    .collect();
            let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len().max(1) as f64).sqrt();
            between.push((a.model.clone(), a.h_over_d, rms));
        }
    }
    let mut table = Table::new(
        "coupling-models",
        &[
            "path",
            "model",
            "h/d",
            "rms x0.6",
            "rms x0.4",
            "rms y0.4",
            "max x0.6",
            "drag",
            "drag err %",
            "segments",
            "t_geometry s",
            "t_fluid s",
            "wall s",
        ],
    );
    for r in &runs {
        table.push(vec![
            r.path.as_str().into(),
            r.model.as_str().into(),
            r.h_over_d.into(),
            r.rms[0].into(),
            r.rms[1].into(),
            r.rms[2].into(),
            r.max[0].into(),
            r.drag.into(),
            (100.0 * r.drag_error_relative).into(),
            r.segments.into(),
            r.t_coupling_geometry.into(),
            r.t_fluid.into(),
            r.wall_seconds.into(),
        ])?;
    }
    table.note(format!(
        "reference: foam-cases/cylinder-box-bodyfitted/reference/level-{} (body-fitted, simpleFoam), drag {:.6} per unit length",
        reference.level, reference.drag
    ));
    table.write_csv(&dir.join("coupling-models.csv"))?;
    let mut report = Report::new("coupling-models");
    let xs: Vec<&ModelRun> = runs
        .iter()
        .filter(|r| r.model == "crossSection" && r.path == "native")
        .collect();
    let mut orders = Vec::new();
    for (k, line) in LINES.iter().enumerate() {
        let worst_ratio =
            xs.windows(2)
                .map(|w| w[1].rms[k] / w[0].rms[k])
                .fold(
                    f64::NAN,
                    |a: f64, b| if a.is_nan() || b > a { b } else { a },
                );
        report.check(Check::at_most(
            format!("crossSection, {}: largest ratio of rms errors from one mesh to the next (< 1: decreasing)", line.name),
            worst_ratio,
            1.0,
        ));
        if let [.., a, b] = xs.as_slice() {
            orders.push((line.name, (a.rms[k] / b.rms[k]).log2() / (a.h / b.h).log2()));
        }
    }
    if let Some(f) = xs.last() {
        report.check(Check::at_most(
            format!(
                "crossSection: |drag error| at h = {:.3}d (relative)",
                f.h_over_d
            ),
            f.drag_error_relative.abs(),
            0.05,
        ));
    }
    report.plot(
        &dir.join("coupling-models.svg"),
        figure(&runs, reference.level),
    );
    let mut sweep = Vec::new();
    for model in ["line", "crossSection"] {
        let (g, f) = sweeping_geometry_cost(&fbi, model)?;
        table.note(format!(
            "sweeping obstacle (24x8x8, omega 2, 20 steps), {model}: geometry {g:.3e} s/step, fluid {f:.3e} s/step"
        ));
        sweep.push((model, g, f));
    }
    for (model, h, d) in &between {
        table.note(format!(
            "native vs OpenFOAM, {model}, h/d = {h:.3}: rms u_x difference {d:.4}"
        ));
    }
    report
        .detail("native_vs_openfoam_rms", &between)
        .detail(
            "sweeping_obstacle_geometry_and_fluid_seconds_per_step",
            &sweep,
        )
        .detail("observed_order_crossSection_finest_pair", &orders)
        .detail(
            "reference",
            format!(
                "foam-cases/cylinder-box-bodyfitted/reference/level-{} (body-fitted, not fbi)",
                reference.level
            ),
        )
        .detail("reference_drag_per_length", reference.drag)
        .detail("runs", &runs)
        .detail("load_average_1min", load_average())
        .detail("output", dir.display().to_string());
    report.table(table);
    Ok(report)
}

/// rms u_x error against h/d, log-log, one panel per line, one series per model.
fn figure(runs: &[ModelRun], level: u32) -> Figure {
    let series = [
        ("native", "line", Colour::RED),
        ("native", "crossSection", Colour::BLUE),
        ("openfoam", "line", Colour::MAGENTA),
        ("openfoam", "crossSection", Colour::CYAN),
    ];
    let panels = LINES
        .iter()
        .enumerate()
        .map(|(k, line)| {
            let mut panel = Panel::xy(line.name, "h / d", "rms |u_x - u_ref|").log_log();
            for (path, model, colour) in series {
                let pts: Vec<(f64, f64)> = runs
                    .iter()
                    .filter(|r| r.model == model && r.path == path)
                    .map(|r| (r.h_over_d, r.rms[k]))
                    .collect();
                if !pts.is_empty() {
                    panel = panel.series(
                        Series::new(pts, colour)
                            .mark(Mark::LinePoints(3))
                            .label(format!("{path} {model}")),
                    );
                }
            }
            panel
        })
        .collect();
    Figure::grid(panels, LINES.len(), (1200, 420))
        .title(format!(
            "cylinder in a box: rms u_x error against body-fitted level {level} vs h/d"
        ))
        .layout(Layout {
            margin: 10,
            x_label_area: 32,
            y_label_area: 56,
            caption: 15,
        })
}
