//! One stress run: an edited copy of a base case run to its end through
//! [`crate::run::run_case`], and what it left behind (summary or error,
//! monitor CSV, VTU files).
//!
//! A run that stops with an error after its first step is *diverged*; the
//! driver's message then carries step, time, reason and residual history,
//! and the last good state is written. A run refused before its first step
//! (a setup error) is *refused*. Non-finite values are looked for in every
//! monitor row and in every written VTU file: one found there without an
//! error is a NaN that left a solver silently.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use serde::Serialize;

use crate::output::csv::MonitorTable;
use crate::output::OutputError;
use crate::run::{run_case, RunError, RunOptions};
use crate::verify::cases::copy_case;

/// The base cases of the suite, shrunk to run in about a second.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "camelCase")]
pub enum Base {
    /// `foam-cases/obstacle` at 12x4x4 cells (h = 1/4): a rigid clamped
    /// beam imposing its (zero) velocity on the channel flow (beamToFluid).
    Obstacle,
    /// The same beam free to bend in the flow: fluidToBeam, dynamic,
    /// penalty 1e2 (the fluid does not feel the beam).
    FlexibleObstacle,
    /// The rigid obstacle with radius 0.1 coupled by the crossSection model
    /// (8 perimeter lines; beamToFluid).
    ObstacleCrossSection,
    /// `foam-cases/fiber` at 24x1x1 cells: a free fibre carried by the
    /// pseudo-1D flow (fluidToBeam, dynamic, penalty 1e2).
    Fiber,
}

impl Base {
    fn source(self) -> &'static str {
        match self {
            Base::Obstacle | Base::FlexibleObstacle | Base::ObstacleCrossSection => "obstacle",
            Base::Fiber => "fiber",
        }
    }

    /// deltaT of the shipped case (and of the beams' dynamic analysis).
    pub fn delta_t(self) -> f64 {
        match self {
            Base::Obstacle | Base::FlexibleObstacle | Base::ObstacleCrossSection => 1e-3,
            Base::Fiber => 1e-2,
        }
    }

    /// Cell size along the flow of the shrunk mesh (for the cell Peclet number).
    pub fn h(self) -> f64 {
        match self {
            Base::Obstacle | Base::FlexibleObstacle | Base::ObstacleCrossSection => 0.25,
            Base::Fiber => 0.125,
        }
    }

    /// The edits that turn the shipped case into the base: small mesh,
    /// output only at the first and last step.
    fn edits(self) -> Vec<Edit> {
        let mut e = vec![];
        match self {
            Base::Obstacle | Base::FlexibleObstacle | Base::ObstacleCrossSection => {
                e.push(Edit::new(
                    "system/caseSize",
                    "nx 24;  ny 8;  nz 8;",
                    "nx 12;  ny 4;  nz 4;",
                ));
                e.push(Edit::new(
                    "system/controlDict",
                    "writeInterval   50;",
                    "writeInterval   1000000;",
                ));
            }
            Base::Fiber => {
                e.push(Edit::new(
                    "system/controlDict",
                    "writeInterval   5;",
                    "writeInterval   1000000;",
                ));
            }
        }
        if self == Base::ObstacleCrossSection {
            e.push(Edit::new(
                "constant/beamProperties",
                "gaussPoints 6;",
                "gaussPoints 6;\n    model       crossSection;",
            ));
            e.push(Edit::new("constant/beamProperties", "radius 0.01;", "radius 0.1;"));
        }
        if self == Base::FlexibleObstacle {
            // The shipped obstacle is held by a rigid motion; clamp it
            // instead so that the beam is solved.
            e.push(Edit::new(
                "constant/beamProperties",
                "rigidRotation { centre (1.5 0 0.5); axis (0 1 0); omega 0; }",
                "dirichlet   ( { node start; dofs (clamp); } );",
            ));
            e.push(Edit::new(
                "constant/beamProperties",
                "analysis    { type dynamic; dt 0.001; endTime 0.5; }",
                "analysis    { type dynamic; dt 1e-3; endTime 1; }",
            ));
            e.push(Edit::new(
                "constant/beamProperties",
                "algorithm   beamToFluid;",
                "algorithm   fluidToBeam;",
            ));
            e.push(Edit::new(
                "constant/beamProperties",
                "penalty     1e4;",
                "penalty     1e2;",
            ));
        }
        e
    }

    /// The text of `axis`'s entry in the base, as shipped (after [`Base::edits`]).
    fn entry(self, axis: Axis) -> Option<(&'static str, &'static str)> {
        use Axis::*;
        use Base::*;
        Some(match (self, axis) {
            (Obstacle | ObstacleCrossSection, Penalty) => {
                ("constant/beamProperties", "penalty     1e4;")
            }
            (FlexibleObstacle, Penalty) => ("constant/beamProperties", "penalty     1e2;"),
            (Fiber, Penalty) => ("constant/beamProperties", "penalty         100;"),
            (Obstacle | FlexibleObstacle | ObstacleCrossSection, DeltaT) => {
                ("system/controlDict", "deltaT          0.001;")
            }
            (Fiber, DeltaT) => ("system/controlDict", "deltaT          0.01;"),
            (Obstacle | FlexibleObstacle | ObstacleCrossSection, Viscosity) => {
                ("constant/transportProperties", "nu              0.004;")
            }
            (Fiber, Viscosity) => ("constant/transportProperties", "nu              0.004;"),
            (Obstacle | FlexibleObstacle | ObstacleCrossSection, Stiffness) => {
                ("constant/beamProperties", "E 1e9;")
            }
            (Fiber, Stiffness) => ("constant/beamProperties", "E 1e3;"),
            (_, BeamDensity) => ("constant/beamProperties", "rho 1;"),
            (_, BeamNewtonLimit) => return None,
        })
    }
}

/// What a variant changes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "camelCase")]
pub enum Axis {
    /// coupling/penalty eps.
    Penalty,
    /// controlDict deltaT (and the beams' analysis dt).
    DeltaT,
    /// transportProperties nu.
    Viscosity,
    /// Young's modulus E of the beam.
    Stiffness,
    /// Density rho of the beam material.
    BeamDensity,
    /// The beams' Newton limited to `value` iterations with unreachable
    /// tolerances (1e-300): a forced failure, to show that divergence is
    /// detected and reported (dynamic bases only).
    BeamNewtonLimit,
}

impl Axis {
    pub fn key(self) -> &'static str {
        match self {
            Axis::Penalty => "penalty",
            Axis::DeltaT => "deltaT",
            Axis::Viscosity => "nu",
            Axis::Stiffness => "E",
            Axis::BeamDensity => "rho",
            Axis::BeamNewtonLimit => "newton/maxIterations",
        }
    }
}

/// One textual edit of a case file: `from` must occur in it.
#[derive(Clone, Debug, Serialize)]
pub struct Edit {
    pub file: &'static str,
    pub from: String,
    pub to: String,
}

impl Edit {
    pub fn new(file: &'static str, from: impl Into<String>, to: impl Into<String>) -> Self {
        Edit {
            file,
            from: from.into(),
            to: to.into(),
        }
    }

    fn apply(&self, case: &Path) -> anyhow::Result<()> {
        let path = case.join(self.file);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        anyhow::ensure!(
            text.contains(&self.from),
            "{}: '{}' not found (the stress suite's edits no longer match the case)",
            path.display(),
            self.from
        );
        std::fs::write(&path, text.replacen(&self.from, &self.to, 1))?;
        Ok(())
    }
}

/// One run of the suite: a base case with one parameter changed.
#[derive(Clone, Debug, Serialize)]
pub struct Variant {
    pub base: Base,
    pub axis: Axis,
    pub value: f64,
    /// Number of time steps (end time = steps * deltaT).
    pub steps: u64,
    #[serde(skip)]
    edits: Vec<Edit>,
}

impl Variant {
    /// `base` with `axis` set to `value`, run for `steps` steps.
    pub fn new(base: Base, axis: Axis, value: f64, steps: u64) -> Self {
        let mut edits = base.edits();
        if let Some((file, from)) = base.entry(axis) {
            let key = from.split_whitespace().next().unwrap_or(axis.key());
            edits.push(Edit::new(file, from, format!("{key} {value:e};")));
        }
        if axis == Axis::BeamNewtonLimit {
            edits.push(Edit::new(
                "constant/beamProperties",
                "monitors",
                format!("newton {{ maxIterations {value}; residualTol 1e-300; incrementTol 1e-300; }}\n\nmonitors"),
            ));
        }
        if axis == Axis::DeltaT {
            // The beams' dynamic analysis must step with the fluid.
            let dt = match base {
                Base::Fiber => "dt 0.01;",
                Base::FlexibleObstacle => "dt 1e-3;",
                Base::Obstacle | Base::ObstacleCrossSection => "dt 0.001;",
            };
            edits.push(Edit::new(
                "constant/beamProperties",
                dt,
                format!("dt {value:e};"),
            ));
        }
        Variant {
            base,
            axis,
            value,
            steps,
            edits,
        }
    }

    /// The variant with one more edit of the case (applied last).
    pub fn with_edit(mut self, e: Edit) -> Self {
        self.edits.push(e);
        self
    }

    pub fn delta_t(&self) -> f64 {
        if self.axis == Axis::DeltaT {
            self.value
        } else {
            self.base.delta_t()
        }
    }

    /// A short name: `fiber/penalty=1e4`.
    pub fn label(&self) -> String {
        format!("{:?}/{}={:e}", self.base, self.axis.key(), self.value)
    }
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "camelCase")]
pub enum Status {
    Finished,
    /// Stopped by an error at `step` (time `time`).
    Diverged {
        step: u64,
        time: f64,
        reason: String,
    },
    /// Refused before the first step.
    Refused {
        reason: String,
    },
}

/// What one run did.
#[derive(Clone, Debug, Serialize)]
pub struct Outcome {
    pub label: String,
    pub base: Base,
    pub axis: Axis,
    pub value: f64,
    pub delta_t: f64,
    pub steps_planned: u64,
    #[serde(flatten)]
    pub status: Status,
    /// Completed steps (monitor rows).
    pub steps_done: usize,
    /// Largest Newton iteration count of a fluid step.
    pub max_newton: f64,
    /// Largest coupling (fixed-point) iteration count of a step.
    pub max_coupling_iterations: f64,
    /// Steps whose fixed point stopped at maxIterations without converging.
    pub unconverged_coupling_steps: usize,
    /// Largest fluid |u| over the completed steps.
    pub max_u: f64,
    /// Beam kinetic + strain energy at the last completed step, and its maximum.
    pub beam_energy: f64,
    pub max_beam_energy: f64,
    /// Non-finite values found in monitor rows or written VTU files of
    /// completed steps (a NaN that left a solver without an error).
    pub silent_non_finite: Vec<String>,
    /// Diverged runs: what the failure report lacks (step/time, residual
    /// history, last good state, finite last good state).
    pub missing_diagnostics: Vec<String>,
    pub wall_seconds: f64,
}

impl Outcome {
    pub fn finished(&self) -> bool {
        self.status == Status::Finished
    }
}

/// Runs `v` in a fresh copy under `scratch` (removed afterwards unless
/// `keep`). An `Err` is a fault of the suite itself (a case that no longer
/// matches its edits, an unreadable output), never the run's failure.
pub fn run_variant(v: &Variant, scratch: &Path, keep: bool) -> anyhow::Result<Outcome> {
    let name: String = v
        .label()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let dir = scratch.join(name);
    let _ = std::fs::remove_dir_all(&dir);
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("foam-cases")
        .join(v.base.source());
    copy_case(&src, &dir)?;
    for e in &v.edits {
        e.apply(&dir)?;
    }
    let opts = RunOptions {
        end_time: Some(v.steps as f64 * v.delta_t()),
        progress: false,
        ..Default::default()
    };
    let t0 = Instant::now();
    let result = run_case(&dir, &opts);
    let wall_seconds = t0.elapsed().as_secs_f64();
    let out = dir.join("fbi/native");
    let status = match &result {
        Ok(_) => Status::Finished,
        Err(e) => classify(e),
    };
    let mon = read_monitor(&out.join("monitor.csv"))?;
    let mut o = Outcome {
        label: v.label(),
        base: v.base,
        axis: v.axis,
        value: v.value,
        delta_t: v.delta_t(),
        steps_planned: v.steps,
        status,
        steps_done: mon.rows.len(),
        max_newton: mon.max("newton_iterations"),
        max_coupling_iterations: mon.max("coupling_iterations"),
        unconverged_coupling_steps: mon
            .column("coupling_converged")
            .map_or(0, |c| c.iter().filter(|x| **x != 1.0).count()),
        max_u: mon.max("max_u"),
        beam_energy: mon.last("beam_kinetic_energy") + mon.last("beam_strain_energy"),
        max_beam_energy: mon
            .rows
            .iter()
            .map(|r| mon.get(r, "beam_kinetic_energy") + mon.get(r, "beam_strain_energy"))
            .fold(0.0, f64::max),
        silent_non_finite: mon.non_finite(),
        missing_diagnostics: Vec::new(),
        wall_seconds,
    };
    // Every series file is the state after a completed step.
    for f in vtu_files(&out)?
        .iter()
        .filter(|f| !f.to_string_lossy().contains("last_good"))
    {
        if let Some(w) = vtu_non_finite(f)? {
            o.silent_non_finite.push(w);
        }
    }
    if let (Status::Diverged { .. }, Err(e)) = (&o.status, &result) {
        let msg = format!("{e:#}");
        if !(msg.contains("residuals [") || msg.contains("residual history [")) {
            o.missing_diagnostics
                .push("no residual history in the error".into());
        }
        if !msg.contains("written to") {
            o.missing_diagnostics
                .push("last good state not written".into());
        }
        for part in ["fluid", "beams"] {
            let p = out.join(format!("{part}_last_good.vtu"));
            if p.is_file() {
                if let Some(w) = vtu_non_finite(&p)? {
                    o.missing_diagnostics
                        .push(format!("last good state is not finite: {w}"));
                }
            }
        }
    }
    if !keep {
        let _ = std::fs::remove_dir_all(&dir);
    }
    Ok(o)
}

/// A failed step of the time loop ([`RunError::StepFailed`]) is a
/// divergence at that step; any other error happened before the first step.
fn classify(err: &anyhow::Error) -> Status {
    match err.downcast_ref::<RunError>() {
        Some(RunError::StepFailed {
            step,
            time,
            failure,
            ..
        }) => Status::Diverged {
            step: *step,
            time: *time,
            reason: shorten(&failure.to_string()),
        },
        _ => Status::Refused {
            reason: shorten(&format!("{err:#}")),
        },
    }
}

/// The reason without the long residual lists.
fn shorten(s: &str) -> String {
    let re = regex::Regex::new(r"\[([^\]]{0,80})[^\]]*\]").expect("valid regex");
    let s = re.replace_all(s, |c: &regex::Captures| {
        if c[0].len() > 84 {
            format!("[{}...]", &c[1])
        } else {
            c[0].to_string()
        }
    });
    s.chars().take(400).collect()
}

/// The sweep's monitor: missing before the run created it (refused), then
/// read by [`MonitorTable::read`].
fn read_monitor(path: &Path) -> anyhow::Result<MonitorTable> {
    match MonitorTable::read(path) {
        // Refused before the monitor was created.
        Err(OutputError::Io { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => {
            Ok(MonitorTable::default())
        }
        r => Ok(r?),
    }
}

/// How the sweep reads a monitor: a missing column counts as 0, and a NaN
/// anywhere in a column makes its maximum NaN.
trait SweepMonitor {
    fn get(&self, row: &[f64], name: &str) -> f64;
    fn max(&self, name: &str) -> f64;
    fn last(&self, name: &str) -> f64;
    fn non_finite(&self) -> Vec<String>;
}

impl SweepMonitor for MonitorTable {
    fn get(&self, row: &[f64], name: &str) -> f64 {
        self.index(name)
            .and_then(|k| row.get(k).copied())
            .unwrap_or(0.0)
    }
    /// Largest value of a column (NaN if any is NaN: `f64::max` would hide it).
    fn max(&self, name: &str) -> f64 {
        self.column(name).map_or(0.0, |c| {
            c.iter().fold(0.0, |m, &x| {
                if x.is_nan() || m.is_nan() {
                    f64::NAN
                } else {
                    m.max(x)
                }
            })
        })
    }
    fn last(&self, name: &str) -> f64 {
        self.rows.last().map_or(0.0, |r| self.get(r, name))
    }
    fn non_finite(&self) -> Vec<String> {
        let mut w = Vec::new();
        for r in &self.rows {
            for (k, x) in r.iter().enumerate() {
                if !x.is_finite() {
                    w.push(format!(
                        "monitor.csv: step {} column {} = {x}",
                        self.get(r, "step"),
                        self.names[k]
                    ));
                }
            }
        }
        w
    }
}

fn vtu_files(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Ok(Vec::new());
    };
    let mut v = Vec::new();
    for e in rd {
        let p = e?.path();
        if p.extension().is_some_and(|x| x == "vtu") {
            v.push(p);
        }
    }
    v.sort();
    Ok(v)
}

/// The first non-finite point coordinate or data value of a VTU file.
fn vtu_non_finite(path: &Path) -> anyhow::Result<Option<String>> {
    use vtkio::model::{Attribute, DataSet, IOBuffer};
    let vtk = vtkio::Vtk::import(path)
        .map_err(|e| anyhow::anyhow!("{}: cannot read back: {e:?}", path.display()))?;
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        return Ok(None);
    };
    let name = path
        .file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .to_string();
    for p in pieces {
        let piece = p
            .into_loaded_piece_data(None)
            .map_err(|e| anyhow::anyhow!("{name}: {e:?}"))?;
        let mut arrays = vec![("points".to_string(), piece.points)];
        for a in piece.data.point.into_iter().chain(piece.data.cell) {
            if let Attribute::DataArray(d) = a {
                arrays.push((d.name, d.data));
            }
        }
        for (array, buf) in arrays {
            let values: Vec<f64> = match buf {
                IOBuffer::F64(v) => v,
                IOBuffer::F32(v) => v.into_iter().map(f64::from).collect(),
                _ => continue,
            };
            if let Some(k) = values.iter().position(|x| !x.is_finite()) {
                return Ok(Some(format!("{name}: {array}[{k}] = {}", values[k])));
            }
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failure_messages_are_split() {
        use crate::fluid::FluidError;
        use crate::run::{LastGood, StepFailure};
        let failed = RunError::StepFailed {
            case: "case".into(),
            step: 12,
            time: 1.2e-2,
            failure: StepFailure::Fluid(FluidError::NotConverged {
                step: 12,
                time: 0.012,
                residuals: vec![1.0, 2.0],
            }),
            last_good_time: 1.1e-2,
            last_good: LastGood::Written {
                files: vec!["x".into()],
            },
        };
        let s = classify(&anyhow::Error::from(failed));
        let Status::Diverged { step, time, reason } = s else {
            panic!("{s:?}")
        };
        assert_eq!((step, time), (12, 1.2e-2));
        assert_eq!(
            reason,
            "fluid: step 12 (t = 0.012): Newton did not converge; residuals [1.0, 2.0]"
        );
        // A message that only looks like a failed step is not one.
        assert!(matches!(
            classify(&anyhow::anyhow!(
                "case: step 12 (t = 1.2e-2) failed: x; last good state (t = 1.1e-2) written to x"
            )),
            Status::Refused { .. }
        ));
        let refused = classify(
            &anyhow::anyhow!("deltaT: must be positive").context("case/system/controlDict:3:1"),
        );
        let Status::Refused { reason } = refused else {
            panic!("{refused:?}")
        };
        assert_eq!(
            reason,
            "case/system/controlDict:3:1: deltaT: must be positive"
        );
        let long = format!("residuals [{}]", vec!["1.0"; 100].join(", "));
        assert!(shorten(&long).len() < 100 && shorten(&long).ends_with("...]"));
    }

    #[test]
    fn monitor_max_does_not_hide_nan() {
        let m = MonitorTable {
            names: vec!["time".into(), "max_u".into()],
            rows: vec![vec![0.0, 1.0], vec![1.0, f64::NAN], vec![2.0, 2.0]],
        };
        assert!(m.max("max_u").is_nan());
        assert_eq!(m.non_finite().len(), 1);
    }
}
