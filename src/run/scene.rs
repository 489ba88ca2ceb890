//! Building a scene from a case directory: what it has decides what runs.
//!
//! | the case has | scene |
//! |---|---|
//! | a mesh (`system/blockMeshDict` or `constant/polyMesh`) and no `constant/beamProperties` | fluid only |
//! | `constant/beamProperties` and no mesh | beams only (time from beamProperties' `analysis`) |
//! | both, with a `coupling` dictionary in beamProperties | coupled (time from `system/controlDict`) |
//! | both, and `fluid { type prescribed; velocity (...); }` in beamProperties | beams in a prescribed flow (fluidToBeam, no fluid solve; time from controlDict) |
//!
//! A fluid case with beams but without `coupling` is refused: coupling is
//! never implied. In a coupled scene a dynamic beam analysis must use the
//! fluid's `deltaT` (its `endTime` is ignored: controlDict ends the run).

use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::beam::config::{Analysis, BeamModel};
use crate::case::beams::{BeamCase, BeamOutputConfig, FluidKind};
use crate::case::{read_beam_case, read_fluid_start, read_theta, Control, Transport};
use crate::coupling::config::CouplingConfig;
use crate::coupling::{Coupler, CouplerParams, CouplingStepper, ProjectParams};
use crate::fluid::{FluidParams, FluidSolver};
use crate::mesh::locate::CellBins;
use crate::mesh::HexMesh;

/// Which solvers a scene runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum SceneKind {
    Fluid,
    Beams,
    Coupled,
    /// Beams carried by a prescribed velocity field (no fluid solve).
    PrescribedFlow,
}

/// The native fluid of a scene and its run control.
pub struct FluidScene {
    pub solver: FluidSolver,
    pub control: Control,
}

/// A prescribed flow and its run control.
pub struct FlowScene {
    pub flow: super::prescribed::PrescribedFlow,
    pub control: Control,
}

/// The beams of a scene.
pub struct BeamScene {
    pub model: BeamModel,
    /// Equivalent radius of every system beam (for output).
    pub radii: Vec<f64>,
    pub output: BeamOutputConfig,
}

/// The coupling of a scene: geometry and matrices, cell bins of the fluid
/// mesh, and the algorithm's step-to-step state.
pub struct CouplingScene {
    pub coupler: Coupler,
    pub bins: CellBins,
    pub algorithm: CouplingStepper,
}

/// Everything a run advances.
pub struct Scene {
    pub case: PathBuf,
    pub kind: SceneKind,
    pub fluid: Option<FluidScene>,
    pub beams: Option<BeamScene>,
    pub coupling: Option<CouplingScene>,
    /// The prescribed flow of a [`SceneKind::PrescribedFlow`] scene.
    pub flow: Option<FlowScene>,
}

impl Scene {
    /// The fluid mesh of the scene (solved or prescribed flow).
    pub fn fluid_mesh(&self) -> Option<&HexMesh> {
        match (&self.fluid, &self.flow) {
            (Some(f), _) => Some(f.solver.mesh()),
            (None, Some(f)) => Some(f.flow.mesh()),
            (None, None) => None,
        }
    }
}

/// The mesh of a case: from `system/blockMeshDict` when it exists, else
/// from `constant/polyMesh`; `None` when the case has neither.
pub fn find_mesh(case: &Path) -> anyhow::Result<Option<HexMesh>> {
    if let Some(dict) = crate::foam::blockmesh::find_block_mesh_dict(case) {
        return Ok(Some(crate::foam::blockmesh::read_block_mesh_dict(&dict)?));
    }
    let poly = case.join("constant/polyMesh");
    if poly.is_dir() {
        return Ok(Some(
            crate::foam::polymesh::PolyMesh::read(&poly)?.to_hex()?,
        ));
    }
    Ok(None)
}

/// The mesh of a case (an error when it has none).
pub fn load_mesh(case: &Path) -> anyhow::Result<HexMesh> {
    find_mesh(case)?.with_context(|| {
        format!(
            "{}: no system/blockMeshDict and no constant/polyMesh",
            case.display()
        )
    })
}

/// The native fluid of a case on `mesh`: controlDict (with `end_time`
/// overriding endTime), theta from fvSchemes, rho and nu from
/// transportProperties, BCs and the initial field (`internalField`) from
/// the start time's `U` and `p`.
pub fn build_fluid(
    case: &Path,
    mesh: HexMesh,
    end_time: Option<f64>,
) -> anyhow::Result<FluidScene> {
    let mut control = Control::read_native(case)?;
    if let Some(t) = end_time {
        anyhow::ensure!(
            t >= control.start_time,
            "--end-time {t} is before startTime {}",
            control.start_time
        );
        control.end_time = t;
        if let Some(msg) = control.too_short() {
            anyhow::bail!("--end-time {t}: {msg} ({})", case.join("system/controlDict").display());
        }
    }
    // steadyState: each step is a steady solve at its end time.
    let theta = read_theta(case)?;
    let transport = Transport::read(case)?;
    let start_dir = time_dir(case, control.start_time)?;
    let (bcs, initial) = read_fluid_start(&start_dir, &mesh, transport.rho)?;
    let mut params = FluidParams {
        rho: transport.rho,
        mu: transport.mu(),
        theta: theta.unwrap_or(1.0),
        steady: theta.is_none(),
        ..Default::default()
    };
    crate::fluid::NativeFluidSettings::read(case)?.apply(&mut params);
    let mut solver = FluidSolver::new(mesh, params, bcs)?;
    let mut st = solver.state().clone();
    st.time = control.start_time;
    st.dofs = initial;
    solver.restore(st)?;
    Ok(FluidScene { solver, control })
}

/// The beams of a beam case: the model and the radius of every system beam.
pub fn build_beams(bc: &BeamCase) -> anyhow::Result<BeamScene> {
    let model = bc.model()?;
    let radii = model
        .system
        .beams()
        .iter()
        .map(|b| bc.radius(&b.name).unwrap_or(0.0))
        .collect();
    Ok(BeamScene {
        model,
        radii,
        output: bc.output,
    })
}

/// The coupling between built beams and a fluid mesh, with the initial
/// geometry computed (errors name the beam whose geometry fails).
pub fn build_coupling(
    config: &CouplingConfig,
    beams: &BeamScene,
    mesh: &HexMesh,
) -> anyhow::Result<CouplingScene> {
    let params = CouplerParams {
        project: ProjectParams {
            n_gauss: config.gauss_points,
            ..Default::default()
        },
        section: config.section(),
        ..Default::default()
    };
    let bins = CellBins::new(mesh)?;
    let sys = &beams.model.system;
    let mut coupler =
        Coupler::new(sys, &config.beams, config.penalty, params)?.with_radii(&beams.radii)?;
    coupler.update(mesh, &bins, sys, sys.state())?;
    Ok(CouplingScene {
        coupler,
        bins,
        algorithm: CouplingStepper::new(config.clone()),
    })
}

/// Reads a case and builds its scene (see the module table).
pub fn build_scene(case: &Path, end_time: Option<f64>) -> anyhow::Result<Scene> {
    let mesh = find_mesh(case)?;
    let beam_case = read_beam_case(case)?;
    if let (Some(mesh), Some(bc)) = (&mesh, &beam_case) {
        if bc
            .fluid
            .as_ref()
            .is_some_and(|f| f.kind == FluidKind::Prescribed)
        {
            return build_prescribed(case, mesh.clone(), bc, end_time);
        }
    }
    let (kind, fluid, beams, coupling) = match (mesh, beam_case) {
        (None, None) => anyhow::bail!(
            "{}: nothing to run (no system/blockMeshDict, no constant/polyMesh, no constant/beamProperties)",
            case.display()
        ),
        (Some(mesh), None) => {
            anyhow::ensure!(
                case.join("constant/transportProperties").exists() || case.join("0/U").exists(),
                "{}: a mesh-only case (a mesh, but no constant/transportProperties and no 0/U): `fbi mesh {}` builds \
                 its mesh; a run also needs the fluid's files (foam-cases/channel has them all)",
                case.display(),
                case.display()
            );
            if let Some(h) = beam_hints(case) {
                eprintln!(
                    "fbi: note: {}: no constant/beamProperties, so this runs the fluid alone, though {h}",
                    case.display()
                );
            }
            (SceneKind::Fluid, Some(build_fluid(case, mesh, end_time)?), None, None)
        }
        (None, Some(bc)) => (SceneKind::Beams, None, Some(build_beams(&bc)?), None),
        (Some(mesh), Some(bc)) => {
            let Some(config) = bc.coupling.clone() else {
                anyhow::bail!(
                    "{}: the case has a fluid mesh and beams but no 'coupling' dictionary; add e.g. \
                     `coupling {{ algorithm beamToFluid; penalty 1e4; }}`",
                    bc.file.display()
                );
            };
            let beams = build_beams(&bc)?;
            let fluid = build_fluid(case, mesh, end_time)?;
            if let (Analysis::Dynamic { end_time: t, .. }, None) = (beams.model.analysis, end_time) {
                let e = fluid.control.end_time;
                if (t - e).abs() > 1e-9 * e.abs().max(t.abs()) {
                    eprintln!(
                        "fbi: note: {}: analysis endTime {t} is not used: in a coupled run controlDict's endTime {e} ends the beams too",
                        bc.file.display()
                    );
                }
            }
            if let Analysis::Dynamic { dt, .. } = beams.model.analysis {
                let d = fluid.control.delta_t;
                anyhow::ensure!(
                    (dt - d).abs() <= 1e-9 * d,
                    "{}: analysis dt {dt} differs from controlDict deltaT {d}; a coupled run steps beams and fluid with deltaT",
                    bc.file.display()
                );
            }
            let coupling = build_coupling(&config, &beams, fluid.solver.mesh())
                .with_context(|| format!("{}: initial coupling geometry", case.display()))?;
            (SceneKind::Coupled, Some(fluid), Some(beams), Some(coupling))
        }
    };
    Ok(Scene {
        case: case.to_path_buf(),
        kind,
        fluid,
        beams,
        coupling,
        flow: None,
    })
}

/// What, in a case without `constant/beamProperties`, suggests that beams
/// were meant: a misnamed beamProperties, the OpenFOAM path's
/// `fbiMomentumSource` in fvOptions, `beamElements` set in `system/`.
fn beam_hints(case: &Path) -> Option<String> {
    let mut hints = Vec::new();
    let files = |dir: &str| -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(case.join(dir))
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.is_file())
            .collect();
        v.sort();
        v
    };
    let name = |p: &Path| p.file_name().map_or(String::new(), |n| n.to_string_lossy().into_owned());
    for p in files("constant") {
        if name(&p).to_lowercase().starts_with("beamprop") {
            hints.push(format!("constant/{} looks like a misnamed constant/beamProperties", name(&p)));
        }
    }
    for dir in ["system", "constant"] {
        for p in files(dir) {
            // Small dictionaries only: a mesh or a field is no hint.
            if p.metadata().map_or(true, |m| m.len() > 1 << 20) {
                continue;
            }
            let text = std::fs::read(&p).map(|b| String::from_utf8_lossy(&b).into_owned()).unwrap_or_default();
            for (word, what) in [
                ("fbiMomentumSource", "has the OpenFOAM path's coupling (fbiMomentumSource)"),
                ("beamElements", "sets beamElements"),
            ] {
                if text.contains(word) {
                    hints.push(format!("{dir}/{} {what}", name(&p)));
                }
            }
        }
    }
    (!hints.is_empty()).then(|| hints.join("; "))
}

/// Beams in a prescribed flow: controlDict for the time, the mesh for the
/// interpolation, no BCs or transport (nothing is solved).
fn build_prescribed(
    case: &Path,
    mesh: HexMesh,
    bc: &BeamCase,
    end_time: Option<f64>,
) -> anyhow::Result<Scene> {
    let config = bc.coupling.clone().with_context(|| {
        format!(
            "{}: a prescribed fluid needs `coupling {{ algorithm fluidToBeam; penalty ...; }}`",
            bc.file.display()
        )
    })?;
    anyhow::ensure!(
        config.algorithm == crate::coupling::config::Algorithm::FluidToBeam,
        "{}: a prescribed fluid drives the beams only: coupling/algorithm must be fluidToBeam",
        bc.file.display()
    );
    let mut control = Control::read_native(case)?;
    if let Some(t) = end_time {
        control.end_time = t;
        if let Some(msg) = control.too_short() {
            anyhow::bail!("--end-time {t}: {msg} ({})", case.join("system/controlDict").display());
        }
    }
    let velocity = &bc.fluid.as_ref().context("fluid")?.velocity;
    let flow = super::prescribed::PrescribedFlow::new(mesh, velocity, control.start_time)
        .map_err(|e| anyhow::anyhow!("{}: {e}", bc.file.display()))?;
    let beams = build_beams(bc)?;
    if let Analysis::Dynamic { dt, .. } = beams.model.analysis {
        let d = control.delta_t;
        anyhow::ensure!(
            (dt - d).abs() <= 1e-9 * d,
            "{}: analysis dt {dt} differs from controlDict deltaT {d}",
            bc.file.display()
        );
    }
    let coupling = build_coupling(&config, &beams, flow.mesh())
        .with_context(|| format!("{}: initial coupling geometry", case.display()))?;
    Ok(Scene {
        case: case.to_path_buf(),
        kind: SceneKind::PrescribedFlow,
        fluid: None,
        beams: Some(beams),
        coupling: Some(coupling),
        flow: Some(FlowScene { flow, control }),
    })
}

/// The directory of a written time (`0`, `0.5`, ...) matching `t`.
pub fn time_dir(case: &Path, t: f64) -> anyhow::Result<PathBuf> {
    let mut best: Option<(f64, PathBuf)> = None;
    for e in std::fs::read_dir(case).with_context(|| format!("cannot read {}", case.display()))? {
        let e = e?;
        if let Some(v) = e.file_name().to_str().and_then(|n| n.parse::<f64>().ok()) {
            if (v - t).abs() <= 1e-9 * (1.0 + t.abs()) && e.path().is_dir() {
                best = Some((v, e.path()));
            }
        }
    }
    best.map(|b| b.1)
        .with_context(|| format!("{}: no time directory for startTime {t}", case.display()))
}
