//! `fbi bench obstacle-front`: run time against error on the paper's
//! obstacle, every path judged against the body-fitted reference.
//!
//! The reference is something fbi did not compute: the finest level stored
//! in `foam-cases/obstacle-bodyfitted/reference/` (a no-slip cylinder of
//! the beam's radius, snappyHexMesh + pimpleFoam; its README says how fine
//! it is), u_x on its four lines at t = 0.5 ([`LINES`]).
//!
//! The paths, each a child process measured by [`super::process`] (wall
//! time, CPU time of the tree, peak memory summed over its processes),
//! on the obstacle resized to 3n x n x n cells with n beam elements:
//! - `native`: `fbi run CASE` (the Q1-Q1 FEM, both cores by rayon);
//!   u at t = 0.5 by its Q1 interpolation at the reference points;
//! - `openfoam`: `fbi run CASE --fluid openfoam` (pimpleFoam + the fvOption
//!   + the beam sidecar; blockMesh counted in its time);
//! - `porosity`: the cheapest peer a user could write, plain pimpleFoam
//!   with OpenFOAM's `explicitPorositySource` (DarcyForchheimer,
//!   d = eps / (4 h^2 nu)) on the four columns of cells around the beam
//!   line: the FV penalty of a beam at rest on cell edges (blockMesh and
//!   topoSet counted in its time).
//!
//! Both OpenFOAM runs sample the lines themselves with the reference's own
//! `sets` function object (`cellPoint`), copied from the reference case's
//! controlDict, so every path is sampled at the reference's points.
//! Every run writes at t = 0.5 only (`writeControl runTime; writeInterval
//! 0.5`): a front measures what the answer costs, not the output.
//!
//! Per run and line: rms and max over the reference points of |u_x -
//! u_x,ref|. The front of a path on a line is its lower envelope in
//! (wall time, rms error), interpolated log-log between its points
//! ([`Front`]); the checks compare the native front with the best of the
//! others at every measured wall time from 10 s to the largest native run.
//!
//! Without any `FBI_BENCH_FRONT_*` variable the default set runs
//! ([`default_variants`]); with one, the product of: sizes
//! `FBI_BENCH_FRONT_N` (default `8,16,32`), time steps
//! `FBI_BENCH_FRONT_DT` (default `1e-3,1e-2`), paths
//! `FBI_BENCH_FRONT_PATHS` (default `native,openfoam,porosity`),
//! the native stabilisation `FBI_BENCH_FRONT_TAU` (default
//! `withDt,withoutDt`: tau_M with and without 1/(theta dt)),
//! native steady solves `FBI_BENCH_FRONT_STEADY` (default `no`; `yes,no`
//! adds them: `ddtSchemes steadyState`, one steady solve per step),
//! MPI ranks of the OpenFOAM paths `FBI_BENCH_FRONT_NP` (default `1`;
//! `1,2` adds two ranks, since the native path uses both cores), reference
//! level `FBI_BENCH_FRONT_LEVEL` (default the finest stored).
//! Output (`$FBI_BENCH_DIR/obstacle-front`): `obstacle-front.csv`,
//! `obstacle-front.json` (the report) and `obstacle-front.svg`/`.png`
//! (written with the report by `fbi bench`, [`Report::write_plots`]).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::Context;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::openfoam::openfoam_unavailable;
use super::process::{run_child, ChildRun};
use crate::beam::config::GeometryConfig;
use crate::bench::{bench_dir, load_average};
use crate::case::{read_beam_case, Transport};
use crate::compare::native_velocity_at;
use crate::fluid::TauTime;
use crate::output::plot::{Colour, Figure, Layout, Mark, Panel, Series};
use crate::report::{Check, Report, Table};
use crate::sidecar::launch::FoamEnv;
use crate::verify::cases::{edited_copy, set_entries};

/// A reference line: `name` as in the reference case's `sets`, straight
/// from `start` to `end` along coordinate `axis`.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct LineDef {
    pub name: &'static str,
    pub start: [f64; 3],
    pub end: [f64; 3],
    pub axis: usize,
}

/// The reference lines (the `sets` of
/// `foam-cases/obstacle-bodyfitted/system/controlDict`; a test checks that
/// they agree).
pub const LINES: [LineDef; 4] = [
    LineDef {
        name: "x1.6_vertical",
        start: [1.6, 0.0, 0.5],
        end: [1.6, 1.0, 0.5],
        axis: 1,
    },
    LineDef {
        name: "x2.0_vertical",
        start: [2.0, 0.0, 0.5],
        end: [2.0, 1.0, 0.5],
        axis: 1,
    },
    LineDef {
        name: "y0.25_z0.53_streamwise",
        start: [0.0, 0.25, 0.53],
        end: [3.0, 0.25, 0.53],
        axis: 0,
    },
    LineDef {
        name: "y0.6_z0.5_streamwise",
        start: [0.0, 0.6, 0.5],
        end: [3.0, 0.6, 0.5],
        axis: 0,
    },
];

impl LineDef {
    /// The point at coordinate `s` along the axis.
    pub fn point(&self, s: f64) -> Vector3<f64> {
        let mut p = Vector3::from(self.start);
        p[self.axis] = s;
        p
    }
}

/// The time the reference is sampled at.
pub const END_TIME: f64 = 0.5;

/// u_x of one reference line: (coordinate along the axis, u_x).
#[derive(Clone, Debug)]
pub struct ReferenceLine {
    pub line: LineDef,
    pub samples: Vec<(f64, f64)>,
}

/// The stored body-fitted reference of `level` (None: the finest stored).
pub fn read_reference(level: Option<u32>) -> anyhow::Result<(u32, Vec<ReferenceLine>)> {
    let root =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/obstacle-bodyfitted/reference");
    let complete = |l: u32| {
        LINES
            .iter()
            .all(|d| root.join(format!("level-{l}/{}_U.xy", d.name)).is_file())
    };
    let level = match level {
        Some(l) => l,
        None => std::fs::read_dir(&root)
            .with_context(|| format!("cannot read {}", root.display()))?
            .flatten()
            .filter_map(|e| {
                e.file_name()
                    .to_str()?
                    .strip_prefix("level-")?
                    .parse::<u32>()
                    .ok()
            })
            .filter(|&l| complete(l))
            .max()
            .with_context(|| format!("{}: no complete reference level", root.display()))?,
    };
    anyhow::ensure!(
        complete(level),
        "{}: level {level} is not stored",
        root.display()
    );
    let lines = LINES
        .iter()
        .map(|d| {
            let f = root.join(format!("level-{level}/{}_U.xy", d.name));
            Ok(ReferenceLine {
                line: *d,
                samples: read_xy(&f)?,
            })
        })
        .collect::<anyhow::Result<_>>()?;
    Ok((level, lines))
}

/// (coordinate, u_x) rows of an OpenFOAM `raw` set file (columns s Ux Uy Uz).
pub(crate) fn read_xy(path: &Path) -> anyhow::Result<Vec<(f64, f64)>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .map(|(k, l)| {
            let v: Vec<f64> = l
                .split_whitespace()
                .map(str::parse)
                .collect::<Result<_, _>>()
                .with_context(|| format!("{}:{}: not numbers", path.display(), k + 1))?;
            anyhow::ensure!(
                v.len() >= 2,
                "{}:{}: expected s Ux Uy Uz",
                path.display(),
                k + 1
            );
            Ok((v[0], v[1]))
        })
        .collect()
}

/// Which solver a run uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrontPath {
    Native,
    Openfoam,
    Porosity,
}

impl FrontPath {
    pub const ALL: [FrontPath; 3] = [FrontPath::Native, FrontPath::Openfoam, FrontPath::Porosity];

    pub fn name(self) -> &'static str {
        match self {
            FrontPath::Native => "native",
            FrontPath::Openfoam => "openfoam",
            FrontPath::Porosity => "porosity",
        }
    }
}

/// One run of the front: a path, a mesh, a time step.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct Variant {
    pub path: FrontPath,
    /// Cells across the channel (3n x n x n, h = 1/n).
    pub n: usize,
    pub dt: f64,
    /// MPI ranks of the OpenFOAM paths (the native path always uses the
    /// rayon pool, both cores here).
    #[serde(default = "one")]
    pub np: usize,
    /// Native only: `nativeFluid { tau ...; }`, whether 1/(theta dt)
    /// enters the stabilisation.
    #[serde(default)]
    pub tau: TauTime,
    /// Native only: `ddtSchemes { default steadyState; }`, each step a
    /// steady solve at its end time (the flow at t = 0.5 is steady: the
    /// ramp ends at t = 0.1).
    #[serde(default)]
    pub steady: bool,
    /// Reports before `tau` said `tau_without_dt: true` for `withoutDt`.
    #[serde(default, skip_serializing)]
    tau_without_dt: bool,
}

fn one() -> usize {
    1
}

/// The `nativeFluid` keyword of a [`TauTime`].
fn tau_name(t: TauTime) -> &'static str {
    match t {
        TauTime::WithDt => "withDt",
        TauTime::WithoutDt => "withoutDt",
    }
}

impl Variant {
    /// The same run (time steps compared to 1e-12 relative).
    fn same(&self, o: &Variant) -> bool {
        self.path == o.path
            && self.n == o.n
            && self.np == o.np
            && self.tau == o.tau
            && self.steady == o.steady
            && (self.dt - o.dt).abs() <= 1e-12 * self.dt
    }

    fn describe(&self) -> String {
        let tau = match self.tau {
            TauTime::WithDt => String::new(),
            t => format!(" tau {}", tau_name(t)),
        };
        let steady = if self.steady { " steadyState" } else { "" };
        format!(
            "{} h = 1/{} dt = {} np = {}{tau}{steady}",
            self.path.name(),
            self.n,
            self.dt,
            self.np
        )
    }
}

/// The error of one run on one line.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LineError {
    pub line: String,
    pub rms: f64,
    pub max: f64,
    /// Reference points compared (the rest the run did not sample).
    pub points: usize,
}

/// One measured run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FrontRun {
    #[serde(flatten)]
    pub variant: Variant,
    pub wall_seconds: f64,
    pub cpu_seconds: f64,
    /// Largest summed per-process peak of the run's commands (bytes).
    pub peak_memory_bytes: u64,
    /// The time of the sampled fields.
    pub time: f64,
    pub errors: Vec<LineError>,
    /// When it ran (UTC) and the 1-minute load average just before.
    #[serde(default)]
    pub measured: String,
    #[serde(default)]
    pub load_average: Option<f64>,
}

/// The runs of an earlier `obstacle-front.json` (none when it is absent).
fn earlier_runs(path: &Path) -> anyhow::Result<Vec<FrontRun>> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(Vec::new());
    };
    let report: serde_json::Value = serde_json::from_str(text.trim())
        .with_context(|| format!("{}: not a report", path.display()))?;
    let runs = report
        .get("detail")
        .and_then(|d| d.get("runs"))
        .cloned()
        .unwrap_or_default();
    let mut runs: Vec<FrontRun> =
        serde_json::from_value(runs).with_context(|| format!("{}: detail.runs", path.display()))?;
    for r in &mut runs {
        if r.variant.tau_without_dt {
            r.variant.tau = TauTime::WithoutDt;
        }
    }
    Ok(runs)
}

/// What the child commands of a run cost together: times add up, the peak
/// is the largest (they run one after the other).
#[derive(Default)]
struct Cost {
    wall: f64,
    cpu: f64,
    peak: u64,
}

impl Cost {
    fn add(&mut self, r: &ChildRun) -> anyhow::Result<()> {
        r.ensure_success()?;
        self.wall += r.wall_seconds;
        self.cpu += r.cpu_seconds;
        self.peak = self.peak.max(r.peak_bytes());
        Ok(())
    }
}

/// A copy of the obstacle `src` at 3n x n x n cells and n beam elements,
/// stepping `dt` and writing at the end time only.
fn front_copy(src: &Path, v: &Variant) -> anyhow::Result<PathBuf> {
    let text = std::fs::read_to_string(src.join("system/caseSize"))?;
    let from = text
        .lines()
        .find(|l| l.starts_with("nx "))
        .context("obstacle caseSize: no active 'nx' line")?
        .to_string();
    let n = v.n;
    let to = format!("nx {};  ny {n};  nz {n};  beamElements {n};", 3 * n);
    let tag = format!(
        "front-{}-{n}-{:e}-np{}-{}",
        v.path.name(),
        v.dt,
        v.np,
        tau_name(v.tau)
    );
    // The beams step with the fluid: their `analysis { ... dt X; }` too.
    let beams = std::fs::read_to_string(src.join("constant/beamProperties"))?;
    let analysis = beams
        .lines()
        .find(|l| l.trim_start().starts_with("analysis"))
        .context("obstacle beamProperties: no one-line 'analysis' entry")?
        .to_string();
    let old_dt = analysis
        .split(';')
        .find_map(|e| e.trim().strip_prefix("dt "))
        .context("obstacle beamProperties: analysis has no dt")?
        .trim()
        .to_string();
    let new_analysis = analysis.replace(&format!("dt {old_dt};"), &format!("dt {};", v.dt));
    let case = edited_copy(
        src,
        &tag,
        &[
            ("system/caseSize", &from, &to),
            ("constant/beamProperties", &analysis, &new_analysis),
        ],
    )?;
    set_entries(
        &case.join("system/controlDict"),
        &[
            ("deltaT", v.dt.to_string()),
            ("endTime", END_TIME.to_string()),
            ("writeControl", "runTime".into()),
            ("writeInterval", END_TIME.to_string()),
        ],
    )?;
    if v.steady {
        let file = case.join("system/fvSchemes");
        let text = std::fs::read_to_string(&file)?;
        let from = "default         CrankNicolson 1;";
        anyhow::ensure!(text.contains(from), "{}: no '{from}'", file.display());
        std::fs::write(&file, text.replace(from, "default         steadyState;"))?;
    }
    if v.tau != TauTime::WithDt {
        let file = case.join("system/fvSolution");
        let mut text = std::fs::read_to_string(&file)?;
        text.push_str(&format!(
            "\nnativeFluid\n{{\n    tau {};\n}}\n",
            tau_name(v.tau)
        ));
        std::fs::write(&file, text)?;
    }
    Ok(case)
}

/// The reference case's `functions` dictionary (the `sets` of the lines),
/// appended to an OpenFOAM run's controlDict.
fn add_line_sampling(case: &Path) -> anyhow::Result<()> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("foam-cases/obstacle-bodyfitted/system/controlDict");
    let text = std::fs::read_to_string(&src)?;
    let start = text
        .find("\nfunctions")
        .with_context(|| format!("{}: no functions", src.display()))?;
    let block = &text[start..];
    let end = block.rfind('}').context("functions: no closing brace")?;
    let file = case.join("system/controlDict");
    let mut cd = std::fs::read_to_string(&file)?;
    cd.push_str(&block[..=end]);
    cd.push('\n');
    std::fs::write(&file, cd)?;
    Ok(())
}

/// The lines OpenFOAM sampled at its last written time:
/// (time, per line: coordinate rounded to 1e-6 -> u_x).
fn openfoam_lines(case: &Path) -> anyhow::Result<(f64, Vec<HashMap<String, f64>>)> {
    let dir = case.join("postProcessing/lines");
    let (time, last) = std::fs::read_dir(&dir)
        .with_context(|| format!("no sampled lines in {}", dir.display()))?
        .flatten()
        .filter_map(|e| Some((e.file_name().to_str()?.parse::<f64>().ok()?, e.path())))
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .with_context(|| format!("{}: no time directory", dir.display()))?;
    let lines = LINES
        .iter()
        .map(|d| {
            Ok(read_xy(&last.join(format!("{}_U.xy", d.name)))?
                .into_iter()
                .map(|(s, u)| (key(s), u))
                .collect())
        })
        .collect::<anyhow::Result<_>>()?;
    Ok((time, lines))
}

fn key(s: f64) -> String {
    format!("{s:.6}")
}

/// Errors of u_x against the reference, `value(line, s)` the run's u_x.
fn line_errors(
    reference: &[ReferenceLine],
    mut value: impl FnMut(usize, f64) -> Option<f64>,
) -> anyhow::Result<Vec<LineError>> {
    reference
        .iter()
        .enumerate()
        .map(|(k, r)| {
            let d: Vec<f64> = r
                .samples
                .iter()
                .filter_map(|&(s, u)| value(k, s).map(|v| (v - u).abs()))
                .collect();
            // The runs cover the whole channel: a lost point is a bug.
            anyhow::ensure!(
                d.len() * 100 >= r.samples.len() * 95,
                "{}: only {} of {} reference points sampled",
                r.line.name,
                d.len(),
                r.samples.len()
            );
            Ok(LineError {
                line: r.line.name.to_string(),
                rms: (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt(),
                max: d.iter().copied().fold(0.0, f64::max),
                points: d.len(),
            })
        })
        .collect()
}

/// Writes the porosity stand-in's topoSetDict (the cellZone `beam`: cells
/// whose centre is within h of the beam line across it) and fvOptions.
fn write_porosity(case: &Path, n: usize) -> anyhow::Result<()> {
    let bc = read_beam_case(case)?.context("obstacle: no beamProperties")?;
    let eps = bc
        .coupling
        .as_ref()
        .context("obstacle: no coupling")?
        .penalty;
    let beam = bc
        .properties
        .beams
        .values()
        .next()
        .context("obstacle: no beam")?;
    let GeometryConfig::Line { start, end, .. } = beam.geometry else {
        anyhow::bail!("obstacle: the porosity stand-in needs a straight beam");
    };
    let nu = Transport::read(case)?.nu;
    let h = 1.0 / n as f64;
    // The four cells around an edge have centres h/2 off the line; the
    // next ones 3h/2: a box of half-width h takes exactly the four.
    let lo: Vec<f64> = (0..3)
        .map(|i| start[i].min(end[i]) - if start[i] == end[i] { h } else { 0.0 })
        .collect();
    let hi: Vec<f64> = (0..3)
        .map(|i| start[i].max(end[i]) + if start[i] == end[i] { h } else { 0.0 })
        .collect();
    let d = eps / (4.0 * h * h * nu);
    let header = |class: &str, object: &str, location: &str| {
        format!("FoamFile {{ version 2.0; format ascii; class {class}; location \"{location}\"; object {object}; }}\n")
    };
    std::fs::write(
        case.join("system/topoSetDict"),
        header("dictionary", "topoSetDict", "system")
            + &format!(
                "actions\n(\n    {{ name beamCells; type cellSet; action new; source boxToCell; box ({} {} {}) ({} {} {}); }}\n    \
                 {{ name beam; type cellZoneSet; action new; source setToCellZone; set beamCells; }}\n);\n",
                lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]
            ),
    )?;
    std::fs::write(
        case.join("constant/fvOptions"),
        header("dictionary", "fvOptions", "constant")
            + &format!(
                "// d = eps / (4 h^2 nu): the penalty eps per unit length spread over\n\
                 // the four cells (cross-section 4 h^2) around the line.\n\
                 porosity\n{{\n    type explicitPorositySource;\n    explicitPorositySourceCoeffs\n    {{\n        \
                 selectionMode cellZone;\n        cellZone beam;\n        type DarcyForchheimer;\n        \
                 DarcyForchheimerCoeffs\n        {{\n            d ({d:e} {d:e} {d:e});\n            f (0 0 0);\n            \
                 coordinateSystem {{ origin (0 0 0); e1 (1 0 0); e2 (0 1 0); }}\n        }}\n    }}\n}}\n"
            ),
    )?;
    Ok(())
}

/// `np` slabs along the channel (`method simple`, as `fbi run --np` makes them).
fn write_decomposition(case: &Path, np: usize) -> anyhow::Result<()> {
    std::fs::write(
        case.join("system/decomposeParDict"),
        format!(
            "FoamFile {{ version 2.0; format ascii; class dictionary; object decomposeParDict; }}\n\
             numberOfSubdomains {np};\nmethod simple;\ncoeffs {{ n ({np} 1 1); }}\n"
        ),
    )?;
    Ok(())
}

/// Runs OpenFOAM's `program` on `case` as a measured child.
fn foam_child(env: &FoamEnv, case: &Path, program: &str) -> anyhow::Result<ChildRun> {
    let mut c = env.command(program);
    c.arg("-case").arg(case);
    run_child(&mut c, &case.join(format!("log.{program}")))
}

/// Runs one variant of the obstacle `src` and measures its error.
pub fn run_variant(
    fbi: &Path,
    src: &Path,
    v: &Variant,
    reference: &[ReferenceLine],
) -> anyhow::Result<FrontRun> {
    let load_average = load_average();
    let measured = utc_now();
    let case = front_copy(src, v)?;
    let mut cost = Cost::default();
    let (time, errors) = match v.path {
        FrontPath::Native => {
            let mut c = Command::new(fbi);
            c.arg("run").arg(&case);
            cost.add(&run_child(&mut c, &case.join("log.fbi"))?)?;
            let points: Vec<Vector3<f64>> = reference
                .iter()
                .flat_map(|r| r.samples.iter().map(|&(s, _)| inside(r.line.point(s))))
                .collect();
            let (time, u) = native_velocity_at(&case, &points)?;
            let mut at = u.into_iter();
            let per_line: Vec<Vec<Option<f64>>> = reference
                .iter()
                .map(|r| {
                    at.by_ref()
                        .take(r.samples.len())
                        .map(|u| u.map(|u| u[0]))
                        .collect()
                })
                .collect();
            let mut next = vec![0usize; reference.len()];
            let errors = line_errors(reference, |k, _| {
                let u = per_line[k][next[k]];
                next[k] += 1;
                u
            })?;
            (time, errors)
        }
        FrontPath::Openfoam | FrontPath::Porosity => {
            let env = FoamEnv::detect()?;
            add_line_sampling(&case)?;
            cost.add(&foam_child(&env, &case, "blockMesh")?)?;
            if v.path == FrontPath::Openfoam {
                let mut c = Command::new(fbi);
                c.arg("run")
                    .arg(&case)
                    .args(["--fluid", "openfoam", "--np", &v.np.to_string()]);
                cost.add(&run_child(&mut c, &case.join("log.fbi"))?)?;
            } else {
                write_porosity(&case, v.n)?;
                cost.add(&foam_child(&env, &case, "topoSet")?)?;
                if v.np > 1 {
                    write_decomposition(&case, v.np)?;
                    cost.add(&foam_child(&env, &case, "decomposePar")?)?;
                    let mut c = env.command("mpirun");
                    c.args([
                        "--allow-run-as-root",
                        "--oversubscribe",
                        "-np",
                        &v.np.to_string(),
                        "pimpleFoam",
                        "-parallel",
                        "-case",
                    ])
                    .arg(&case);
                    cost.add(&run_child(&mut c, &case.join("log.pimpleFoam"))?)?;
                } else {
                    cost.add(&foam_child(&env, &case, "pimpleFoam")?)?;
                }
            }
            let (time, lines) = openfoam_lines(&case)?;
            let errors = line_errors(reference, |k, s| lines[k].get(&key(s)).copied())?;
            (time, errors)
        }
    };
    anyhow::ensure!(
        (time - END_TIME).abs() < 1e-6,
        "{} h = 1/{} dt = {}: last fields at t = {time}, not {END_TIME}",
        v.path.name(),
        v.n,
        v.dt
    );
    let _ = std::fs::remove_dir_all(&case);
    Ok(FrontRun {
        variant: *v,
        wall_seconds: cost.wall,
        cpu_seconds: cost.cpu,
        peak_memory_bytes: cost.peak,
        time,
        errors,
        measured,
        load_average,
    })
}

/// Now, RFC 3339 in UTC to the second.
fn utc_now() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string()
}

/// A point on the channel's boundary moved 1e-9 inside (the native mesh is
/// [0, 3] x [0, 1] x [0, 1]; the search finds no cell on the boundary).
fn inside(p: Vector3<f64>) -> Vector3<f64> {
    let hi = [3.0, 1.0, 1.0];
    Vector3::from_fn(|i, _| p[i].clamp(1e-9, hi[i] - 1e-9))
}

/// The lower envelope of (wall time, error) points: the best error a path
/// buys within a wall time, interpolated log-log between its points.
#[derive(Clone, Debug, Serialize)]
pub struct Front {
    /// Pareto points, ascending in time, descending in error.
    pub points: Vec<(f64, f64)>,
}

impl Front {
    pub fn new(mut pts: Vec<(f64, f64)>) -> Front {
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut points: Vec<(f64, f64)> = Vec::new();
        for p in pts {
            if points.last().map_or(true, |l| p.1 < l.1) {
                points.push(p);
            }
        }
        Front { points }
    }

    /// The error at wall time `t`: None before the cheapest run; log-log
    /// interpolation between Pareto points; the last point's error after it.
    pub fn at(&self, t: f64) -> Option<f64> {
        let first = self.points.first()?;
        if t < first.0 {
            return None;
        }
        for w in self.points.windows(2) {
            let ((t0, e0), (t1, e1)) = (w[0], w[1]);
            if t <= t1 {
                let s = (t / t0).ln() / (t1 / t0).ln();
                return Some((e0.ln() + s * (e1 / e0).ln()).exp());
            }
        }
        self.points.last().map(|p| p.1)
    }
}

/// The parameters from the environment (module doc).
fn variants_from_env() -> anyhow::Result<Vec<Variant>> {
    let keys = ["N", "DT", "PATHS", "NP", "TAU", "STEADY"];
    if keys
        .iter()
        .all(|k| std::env::var_os(format!("FBI_BENCH_FRONT_{k}")).is_none())
    {
        return Ok(default_variants());
    }
    variants_from(|k, d| std::env::var(k).unwrap_or_else(|_| d.to_string()))
}

/// The default set: every path at h = 1/8 .. 1/32 and dt = 5e-2, at
/// 1/8, 1/16, 1/32 and dt = 1e-3 (the paper's), 1e-2, at 1/12 and 1/24
/// and dt = 1e-2; the native `tau withoutDt` up to 1/16 (its FGMRES needs
/// 3-13x the iterations of withDt, so larger meshes cost more than they
/// can gain here). About 45 runs, 1.2 h on the 2-core machine.
fn default_variants() -> Vec<Variant> {
    let rounds: [&[(&str, &str)]; 4] = [
        &[
            ("FBI_BENCH_FRONT_N", "8,16,32"),
            ("FBI_BENCH_FRONT_DT", "1e-3,1e-2"),
        ],
        &[
            ("FBI_BENCH_FRONT_N", "8,12,16,24,32"),
            ("FBI_BENCH_FRONT_DT", "5e-2"),
        ],
        &[
            ("FBI_BENCH_FRONT_N", "12,24"),
            ("FBI_BENCH_FRONT_DT", "1e-2"),
        ],
        &[
            ("FBI_BENCH_FRONT_N", "8,12,16"),
            ("FBI_BENCH_FRONT_DT", "1e-2,5e-2"),
            ("FBI_BENCH_FRONT_PATHS", "native"),
            ("FBI_BENCH_FRONT_TAU", "withoutDt"),
        ],
    ];
    let mut out: Vec<Variant> = Vec::new();
    for round in rounds {
        let vs = variants_from(|k, d| {
            round
                .iter()
                .find(|e| e.0 == k)
                .map_or(d, |e| e.1)
                .to_string()
        })
        .expect("the default rounds parse");
        for v in vs {
            if !out.iter().any(|o| o.same(&v)) {
                out.push(v);
            }
        }
    }
    out
}

/// The product of the lists `list(key, default)` gives.
fn variants_from(list: impl Fn(&str, &str) -> String) -> anyhow::Result<Vec<Variant>> {
    let ns: Vec<usize> = list("FBI_BENCH_FRONT_N", "8,16,32")
        .split(',')
        .map(|s| {
            s.trim()
                .parse()
                .with_context(|| format!("FBI_BENCH_FRONT_N: '{s}' is not a cell count"))
        })
        .collect::<anyhow::Result<_>>()?;
    let dts: Vec<f64> = list("FBI_BENCH_FRONT_DT", "1e-3,1e-2")
        .split(',')
        .map(|s| {
            s.trim()
                .parse()
                .with_context(|| format!("FBI_BENCH_FRONT_DT: '{s}' is not a time step"))
        })
        .collect::<anyhow::Result<_>>()?;
    let paths: Vec<FrontPath> = list("FBI_BENCH_FRONT_PATHS", "native,openfoam,porosity")
        .split(',')
        .map(|s| {
            FrontPath::ALL
                .into_iter()
                .find(|p| p.name() == s.trim())
                .with_context(|| {
                    format!("FBI_BENCH_FRONT_PATHS: '{s}' is not native, openfoam or porosity")
                })
        })
        .collect::<anyhow::Result<_>>()?;
    let nps: Vec<usize> = list("FBI_BENCH_FRONT_NP", "1")
        .split(',')
        .map(|s| match s.trim().parse::<usize>() {
            Ok(k) if k >= 1 => Ok(k),
            _ => anyhow::bail!("FBI_BENCH_FRONT_NP: '{s}' is not a rank count >= 1"),
        })
        .collect::<anyhow::Result<_>>()?;
    let all = [TauTime::WithDt, TauTime::WithoutDt];
    let taus: Vec<TauTime> = list("FBI_BENCH_FRONT_TAU", "withDt")
        .split(',')
        .map(|s| {
            all.into_iter()
                .find(|&t| tau_name(t) == s.trim())
                .with_context(|| format!("FBI_BENCH_FRONT_TAU: '{s}' is not withDt or withoutDt"))
        })
        .collect::<anyhow::Result<_>>()?;
    let steadies: Vec<bool> = list("FBI_BENCH_FRONT_STEADY", "no")
        .split(',')
        .map(|s| match s.trim() {
            "no" => Ok(false),
            "yes" => Ok(true),
            _ => anyhow::bail!("FBI_BENCH_FRONT_STEADY: '{s}' is not yes or no"),
        })
        .collect::<anyhow::Result<_>>()?;
    let mut out = Vec::new();
    for &path in &paths {
        for &n in &ns {
            anyhow::ensure!(
                n >= 2 && n % 2 == 0,
                "FBI_BENCH_FRONT_N: {n} must be even (the beam on cell edges)"
            );
            for &dt in &dts {
                // Native: the rayon pool, and tau with and without dt;
                // OpenFOAM: the rank counts.
                let (ranks, taus): (&[usize], &[TauTime]) = if path == FrontPath::Native {
                    (&[1], &taus)
                } else {
                    (&nps, &[TauTime::WithDt])
                };
                let steadies: &[bool] = if path == FrontPath::Native {
                    &steadies
                } else {
                    &[false]
                };
                for &np in ranks {
                    for &tau in taus {
                        for &steady in steadies {
                            out.push(Variant {
                                path,
                                n,
                                dt,
                                np,
                                tau,
                                steady,
                                tau_without_dt: false,
                            });
                        }
                    }
                }
            }
        }
    }
    Ok(out)
}

/// `fbi bench obstacle-front`: every variant run, the table, the fronts
/// and their checks, the plot.
pub fn obstacle_front() -> anyhow::Result<Report> {
    let level = std::env::var("FBI_BENCH_FRONT_LEVEL")
        .ok()
        .map(|s| {
            s.trim()
                .parse::<u32>()
                .with_context(|| format!("FBI_BENCH_FRONT_LEVEL: '{s}'"))
        })
        .transpose()?;
    let (level, reference) = read_reference(level)?;
    let mut variants = variants_from_env()?;
    let missing = openfoam_unavailable();
    if let Some(why) = &missing {
        eprintln!("obstacle-front: OpenFOAM paths not run: {why}");
        variants.retain(|v| v.path == FrontPath::Native);
    }
    let fbi = std::env::current_exe().context("the fbi binary")?;
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/obstacle");
    let dir = bench_dir("obstacle-front");
    std::fs::create_dir_all(&dir)?;
    // FBI_BENCH_FRONT_REUSE=1: the runs of an earlier report in the same
    // directory stand for their variants (a front built over several
    // invocations; each run says when it was measured).
    let earlier: Vec<FrontRun> =
        if std::env::var_os("FBI_BENCH_FRONT_REUSE").is_some_and(|v| v == "1") {
            earlier_runs(&dir.join("obstacle-front.json"))?
        } else {
            Vec::new()
        };
    let mut runs: Vec<FrontRun> = earlier
        .iter()
        .filter(|r| !variants.iter().any(|v| v.same(&r.variant)))
        .cloned()
        .collect();
    let mut failures: Vec<(String, String)> = Vec::new();
    for (k, v) in variants.iter().enumerate() {
        let what = v.describe();
        if let Some(r) = earlier.iter().find(|r| r.variant.same(v)) {
            eprintln!(
                "obstacle-front [{}/{}]: {what}: reused ({:.1} s wall, measured {})",
                k + 1,
                variants.len(),
                r.wall_seconds,
                r.measured
            );
            runs.push(r.clone());
            continue;
        }
        eprintln!("obstacle-front [{}/{}]: {what} ...", k + 1, variants.len());
        // A run that fails (pimpleFoam beyond its Courant limit, a
        // diverging Newton) is reported and left off the front.
        let r = match run_variant(&fbi, &src, v, &reference) {
            Ok(r) => r,
            Err(e) => {
                let e = format!("{e:#}");
                eprintln!("    failed: {}", e.lines().next().unwrap_or(""));
                failures.push((v.describe(), e));
                continue;
            }
        };
        eprintln!(
            "    {:.1} s wall, {:.1} s CPU, {:.0} MB; rms u_x error {}",
            r.wall_seconds,
            r.cpu_seconds,
            r.peak_memory_bytes as f64 / 1e6,
            r.errors
                .iter()
                .map(|e| format!("{:.3e}", e.rms))
                .collect::<Vec<_>>()
                .join(" / ")
        );
        runs.push(r);
        // Each finished run is kept: a later failure loses nothing.
        let table = front_table(&runs, level)?;
        table.write_csv(&dir.join("obstacle-front.csv"))?;
    }
    let fronts = fronts(&runs);
    let mut r = Report::new("obstacle-front");
    r.plot(
        &dir.join("obstacle-front.svg"),
        figure(&runs, &fronts, level),
    );
    front_checks(&mut r, &runs, &fronts);
    r.detail("failed_runs", &failures);
    r.detail(
        "reference",
        format!("foam-cases/obstacle-bodyfitted/reference/level-{level} (body-fitted, not fbi)"),
    )
    .detail("runs", &runs)
    .detail("fronts", &fronts)
    .detail("threads", rayon::current_num_threads())
    .detail("load_average_1min", load_average())
    .detail(
        "openfoam",
        missing.map_or("run".to_string(), |w| format!("not run: {w}")),
    )
    .detail("output", dir.display().to_string());
    let mut table = front_table(&runs, level)?;
    for (what, e) in &failures {
        table.note(format!(
            "failed: {what}: {}",
            e.lines().next().unwrap_or("")
        ));
    }
    r.table(table);
    Ok(r)
}

/// Per path and line, the front of rms error against wall time.
fn fronts(runs: &[FrontRun]) -> Vec<(FrontPath, &'static str, Front)> {
    let mut out = Vec::new();
    for path in FrontPath::ALL {
        for (k, line) in LINES.iter().enumerate() {
            let pts: Vec<(f64, f64)> = runs
                .iter()
                .filter(|r| r.variant.path == path)
                .map(|r| (r.wall_seconds, r.errors[k].rms))
                .collect();
            if !pts.is_empty() {
                out.push((path, line.name, Front::new(pts)));
            }
        }
    }
    out
}

/// Per line: the native front against the best other at every measured
/// wall time from 10 s (from the cheapest native run when all native runs
/// are faster) to the largest native run (the ratio native / best other; at most 1 passes).
fn front_checks(r: &mut Report, runs: &[FrontRun], fronts: &[(FrontPath, &'static str, Front)]) {
    let native: Vec<f64> = runs
        .iter()
        .filter(|r| r.variant.path == FrontPath::Native)
        .map(|r| r.wall_seconds)
        .collect();
    let native_end = native.iter().copied().fold(0.0, f64::max);
    // From 10 s (the window), or from the cheapest native run
    // when every native run is faster.
    let from = if native_end >= 10.0 {
        10.0
    } else {
        native.iter().copied().fold(f64::INFINITY, f64::min)
    };
    let mut times: Vec<f64> = runs
        .iter()
        .map(|r| r.wall_seconds)
        .filter(|&t| (from..=native_end).contains(&t))
        .collect();
    times.sort_by(f64::total_cmp);
    for line in LINES {
        let of = |p: FrontPath| {
            fronts
                .iter()
                .find(|f| f.0 == p && f.1 == line.name)
                .map(|f| &f.2)
        };
        let Some(native) = of(FrontPath::Native) else {
            continue;
        };
        let others: Vec<&Front> = [FrontPath::Openfoam, FrontPath::Porosity]
            .into_iter()
            .filter_map(of)
            .collect();
        if others.is_empty() {
            continue;
        }
        // The worst ratio over the times where some other path has a value.
        let worst = times
            .iter()
            .filter_map(|&t| {
                let best = others
                    .iter()
                    .filter_map(|f| f.at(t))
                    .fold(f64::INFINITY, f64::min);
                best.is_finite()
                    .then(|| native.at(t).map_or(f64::INFINITY, |e| e / best))
            })
            .fold(0.0, f64::max);
        r.check(Check::at_most(
            format!(
                "{}: native rms error / best other path's at equal wall time (worst over {from:.0} s .. {native_end:.0} s)",
                line.name
            ),
            worst,
            1.0,
        ));
    }
}

/// One row per run: the table of the report and of `obstacle-front.csv`.
fn front_table(runs: &[FrontRun], level: u32) -> anyhow::Result<Table> {
    let mut cols = vec![
        "path",
        "n",
        "dt",
        "np",
        "tau",
        "steady",
        "wall_seconds",
        "cpu_seconds",
        "peak_memory_mb",
    ];
    let names: Vec<String> = LINES
        .iter()
        .flat_map(|l| [format!("{}_rms", l.name), format!("{}_max", l.name)])
        .collect();
    cols.extend(names.iter().map(String::as_str));
    let mut t = Table::new(
        format!("obstacle-front (t = {END_TIME}, errors of u_x against body-fitted level {level})"),
        &cols,
    );
    for r in runs {
        let mut row = vec![
            r.variant.path.name().into(),
            r.variant.n.into(),
            r.variant.dt.into(),
            r.variant.np.into(),
            (if r.variant.path == FrontPath::Native {
                tau_name(r.variant.tau)
            } else {
                ""
            })
            .into(),
            (if r.variant.steady { "yes" } else { "" }).into(),
            r.wall_seconds.into(),
            r.cpu_seconds.into(),
            (r.peak_memory_bytes as f64 / 1e6).into(),
        ];
        for e in &r.errors {
            row.push(e.rms.into());
            row.push(e.max.into());
        }
        t.push(row)?;
    }
    Ok(t)
}

/// Error against wall time, log-log, one panel per line: every run a
/// point, each path's front a line.
fn figure(runs: &[FrontRun], fronts: &[(FrontPath, &'static str, Front)], level: u32) -> Figure {
    let colour = |p: FrontPath| match p {
        FrontPath::Native => Colour::BLUE,
        FrontPath::Openfoam => Colour::RED,
        FrontPath::Porosity => Colour::GREEN,
    };
    let panels = LINES
        .iter()
        .enumerate()
        .map(|(k, line)| {
            let mut panel = Panel::xy(line.name, "wall time (s)", "rms |u_x - u_x,ref|").log_log();
            for p in FrontPath::ALL {
                let pts: Vec<(f64, f64)> = runs
                    .iter()
                    .filter(|r| r.variant.path == p)
                    .map(|r| (r.wall_seconds, r.errors[k].rms))
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                panel = panel.series(Series::new(pts, colour(p)).mark(Mark::Points(4)));
                if let Some(f) = fronts.iter().find(|f| f.0 == p && f.1 == line.name) {
                    panel = panel.series(
                        Series::new(f.2.points.clone(), colour(p))
                            .mark(Mark::Thick)
                            .label(p.name()),
                    );
                }
            }
            panel
        })
        .collect();
    Figure::grid(panels, 2, (1000, 800))
        .title(format!(
            "obstacle, t = {END_TIME}: rms u_x error against body-fitted level {level} vs wall time"
        ))
        .layout(Layout {
            margin: 10,
            x_label_area: 32,
            y_label_area: 56,
            caption: 15,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The line table is the reference case's `sets`: same names, ends and axes.
    #[test]
    fn lines_are_the_reference_cases_sets() {
        let cd = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("foam-cases/obstacle-bodyfitted/system/controlDict"),
        )
        .unwrap();
        let vector = |row: &str, key: &str| -> Vec<f64> {
            let rest = &row[row
                .find(&format!("{key} ("))
                .unwrap_or_else(|| panic!("{key} in {row}"))
                + key.len()
                + 2..];
            rest[..rest.find(')').unwrap()]
                .split_whitespace()
                .map(|x| x.parse().unwrap())
                .collect()
        };
        for l in LINES {
            let row = cd
                .lines()
                .find(|r| {
                    r.trim_start()
                        .strip_prefix(l.name)
                        .is_some_and(|x| x.trim_start().starts_with('{'))
                })
                .unwrap_or_else(|| panic!("{}", l.name));
            let axis = ["x", "y", "z"][l.axis];
            assert!(
                row.contains(&format!("axis {axis};")),
                "{}: axis {axis} not in {row}",
                l.name
            );
            assert_eq!(vector(row, "start"), l.start.to_vec(), "{row}");
            assert_eq!(vector(row, "end"), l.end.to_vec(), "{row}");
        }
    }

    #[test]
    fn the_front_keeps_the_lower_envelope_and_interpolates_log_log() {
        let f = Front::new(vec![(10.0, 1.0), (5.0, 2.0), (20.0, 1.5), (40.0, 0.25)]);
        assert_eq!(f.points, vec![(5.0, 2.0), (10.0, 1.0), (40.0, 0.25)]);
        assert_eq!(f.at(4.0), None);
        assert!(
            (f.at(20.0).unwrap() - 0.5).abs() < 1e-12,
            "{:?}",
            f.at(20.0)
        );
        assert_eq!(f.at(100.0), Some(0.25));
    }

    #[test]
    fn errors_are_rms_and_max_over_the_reference_points_and_lost_points_fail() {
        let line = ReferenceLine {
            line: LINES[0],
            samples: (0..20).map(|k| (k as f64 * 0.05, 1.0)).collect(),
        };
        let e = line_errors(std::slice::from_ref(&line), |_, s| {
            Some(if s < 0.5 { 1.0 } else { 1.2 })
        })
        .unwrap();
        assert_eq!(e[0].points, 20);
        assert!((e[0].max - 0.2).abs() < 1e-12);
        assert!((e[0].rms - (0.5f64 * 0.04).sqrt()).abs() < 1e-12);
        assert!(line_errors(std::slice::from_ref(&line), |_, s| (s < 0.5).then_some(1.0)).is_err());
    }

    #[test]
    fn the_default_set_is_the_four_rounds_without_repeats() {
        let v = default_variants();
        assert_eq!(v.len(), 18 + 15 + 6 + 6);
        for (i, a) in v.iter().enumerate() {
            assert!(v[i + 1..].iter().all(|b| !a.same(b)), "{a:?} twice");
        }
        assert_eq!(v.iter().filter(|x| x.tau == TauTime::WithoutDt).count(), 6);
    }

    #[test]
    fn the_stored_reference_reads() {
        let (level, lines) = read_reference(None).unwrap();
        assert!(level >= 4);
        for l in lines {
            assert!(
                l.samples.len() > 150,
                "{}: {}",
                l.line.name,
                l.samples.len()
            );
        }
    }
}
