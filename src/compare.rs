//! `fbi compare CASE`: the native and the OpenFOAM fluid paths on the same
//! case, at their common output times.
//!
//! Results are reused when they exist (`CASE/fbi/native/run.pvd`; time
//! directories with `U` plus `CASE/fbi/openfoam/monitor.csv`), else the
//! path is run (`--rerun` runs both again). Then, per common output time
//! (the start time excluded):
//!
//! - **cells**: the native nodal (Q1) velocity evaluated at every OpenFOAM
//!   cell centre (the trilinear image of xi = 0) against OpenFOAM's cell
//!   value; volume-weighted L2 of the difference of u and of u_x, and the
//!   L2 of the native field for scale;
//! - **lines**: both fields sampled along straight lines: the native field
//!   by its Q1 interpolation, OpenFOAM's after interpolating the cell values
//!   to the mesh points with inverse-distance weights (OpenFOAM's
//!   `volPointInterpolation` weights for interior points; boundary points
//!   use the adjacent cells too, not the patch values) and then
//!   trilinearly. Per line: the RMS over equally spaced points of the
//!   u_x difference, and the obstacle's effect on the line, the RMS of the
//!   native u_x minus the bulk velocity (the volume mean of native u_x,
//!   which is the plug flow a channel would have without the beams).
//!
//! Default lines, from the case: the "centreline" along the longest
//! extent of the domain (the flow direction of a channel) through the
//! centre of the beams' bounding box, and the "wake" line along the axis in
//! which the beams extend most, 1/12 of the domain length downstream of
//! the beams. For the obstacle channel these are (0..3, 0.25, 0.5) and
//! (1.75, 0..1, 0.5). An SVG plot of u_x on both lines at the last common
//! time goes to `CASE/fbi/compare.svg` (and `compare.png`).
//!
//! # Why the paths differ
//!
//! Both paths regularise the line differently, by construction. The FV
//! penalty acts on the indicator of the cells the beam crosses: a beam on
//! a cell edge holds the four cells around it, a 2h x 2h tube, at rest.
//! The Q1 penalty acts through the hat functions, which vanish at distance
//! h from the line: it holds the line of nodes and leaves the next nodes
//! free. So the FV obstacle is the stronger one. Measured on the obstacle
//! channel (eps = 1e4), OpenFOAM's centreline effect over the native one
//! and the check's ratio: 1.27 and 0.34 at h = 1/8, dt = 1e-3 (t = 0.5);
//! 1.37 and 0.46 at h = 1/8, dt = 0.01; 1.59 and 0.67 at h = 1/16,
//! dt = 0.01 (t = 0.4). At fixed eps the paths do not approach each other
//! under refinement: the native effect falls faster. The report gives both
//! effects (`rms_ux_effect`, `rms_ux_effect_openfoam`) so the split into
//! "stronger obstacle" and "different shape" can be read off.

use std::path::{Path, PathBuf};

use anyhow::Context;
use nalgebra::Vector3;
use serde::Serialize;

use crate::case::Control;
use crate::mesh::locate::CellBins;
use crate::mesh::trilinear::Trilinear;
use crate::mesh::{hex8_shape, HexMesh};
use crate::output::csv::MonitorTable;
use crate::output::PvdSeries;
use crate::report::{Check, Report};

use crate::sidecar::launch::{run_openfoam, OpenFoamOptions};
use crate::sidecar::serve::load_hex;
use crate::sidecar::Mode;

/// One beam quantity both monitors have (`<monitor>_{x,y,z}` of
/// beamProperties' monitors, the penalty force and its moment, the contact
/// columns), over the rows of common times.
#[derive(Clone, Debug, Serialize)]
pub struct MonitorComparison {
    pub column: String,
    /// Largest |native - OpenFOAM| over the common times.
    pub max_difference: f64,
    /// Largest |native| over them, for scale.
    pub scale: f64,
    /// The values at the last common time.
    pub native_last: f64,
    pub openfoam_last: f64,
}

/// Both paths on the case (h) and on its refined copy (h/2): the
/// native-OpenFOAM difference on each next to each path's own change.
#[derive(Clone, Debug, Serialize)]
pub struct Refinement {
    pub case: String,
    /// The time of the line comparison: the last output time all four runs have.
    pub time: f64,
    pub lines: Vec<RefinementFigures>,
    pub monitors: Vec<RefinementFigures>,
}

/// For a sample line: RMS of u_x differences over the line's points inside
/// every mesh; for a monitor column: largest differences over the times all
/// four monitors have.
#[derive(Clone, Debug, Serialize)]
pub struct RefinementFigures {
    pub name: String,
    /// native - OpenFOAM on the case and on the refined case.
    pub difference: f64,
    pub difference_refined: f64,
    /// Each path's change from the case to the refined case.
    pub native_change: f64,
    pub openfoam_change: f64,
}

/// A straight sample line from `a` to `b`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SampleLine {
    pub name: String,
    pub a: [f64; 3],
    pub b: [f64; 3],
}

/// Options of [`compare`].
#[derive(Clone, Debug)]
pub struct CompareOptions {
    /// Run both paths even when results exist. Default false.
    pub rerun: bool,
    /// End time for runs started here; only output times up to it are
    /// compared. Default: controlDict's endTime.
    pub end_time: Option<f64>,
    /// OpenFOAM ranks and exchange for a run started here. Default 1, pipe.
    pub np: usize,
    pub mode: Mode,
    /// Sample lines; empty: the defaults of the module doc.
    pub lines: Vec<SampleLine>,
    /// Sample points per mean cell edge along a line. Default 4.
    pub samples_per_cell: usize,
    /// The check: centreline u_x difference / obstacle effect at the last
    /// common time must not exceed this. Default 0.5: the part of the
    /// effect both paths share (effect - difference) exceeds the part they
    /// disagree on. Met on the obstacle at h = 1/8, not at h = 1/16
    /// (module doc, "Why the paths differ").
    pub max_relative_difference: f64,
    /// The same scene on a finer mesh (a copy of the case with more
    /// cells): both paths run there as well, and the report gives each
    /// path's own change from the case to it next to the native-OpenFOAM
    /// difference on both ([`Refinement`]). Default none.
    pub refined: Option<PathBuf>,
}

impl Default for CompareOptions {
    fn default() -> Self {
        CompareOptions {
            rerun: false,
            end_time: None,
            np: 1,
            mode: Mode::Pipe,
            lines: Vec::new(),
            samples_per_cell: 4,
            max_relative_difference: 0.5,
            refined: None,
        }
    }
}

/// The comparison at one time.
#[derive(Clone, Debug, Serialize)]
pub struct TimeComparison {
    pub time: f64,
    /// Volume-weighted L2 over the cells of |u_native - u_openfoam| and of
    /// the u_x difference; L2 of |u_native| for scale.
    pub l2_u_cells: f64,
    pub l2_ux_cells: f64,
    pub l2_u_native: f64,
    /// Volume-weighted L2 over the cells of native u_x minus `bulk_ux`:
    /// the obstacle's effect on the whole field, the scale of `l2_ux_cells`.
    pub l2_ux_effect_cells: f64,
    /// Volume mean of native u_x.
    pub bulk_ux: f64,
    pub lines: Vec<LineComparison>,
}

#[derive(Clone, Debug, Serialize)]
pub struct LineComparison {
    pub name: String,
    /// RMS over the line of the u_x difference.
    pub rms_ux_difference: f64,
    /// RMS over the line of native u_x minus the bulk velocity.
    pub rms_ux_effect: f64,
    /// The same for OpenFOAM's u_x (minus OpenFOAM's own bulk velocity).
    pub rms_ux_effect_openfoam: f64,
    /// Smallest native and OpenFOAM u_x on the line.
    pub min_ux_native: f64,
    pub min_ux_openfoam: f64,
}

/// A Q1 nodal vector field on a hex mesh, evaluated at fixed points.
struct Sampler {
    /// (cell, shape function values) per point, None outside the mesh.
    at: Vec<Option<(usize, [f64; 8])>>,
}

impl Sampler {
    fn new(mesh: &HexMesh, bins: &CellBins, points: &[Vector3<f64>]) -> Sampler {
        Sampler {
            at: points
                .iter()
                .map(|p| bins.locate(mesh, p).map(|(c, xi)| (c, hex8_shape(xi))))
                .collect(),
        }
    }

    fn eval(&self, mesh: &HexMesh, nodal: &[[f64; 3]]) -> Vec<Option<[f64; 3]>> {
        self.at
            .iter()
            .map(|a| {
                a.map(|(c, n)| {
                    let mut u = [0.0; 3];
                    for (k, &node) in mesh.cells[c].iter().enumerate() {
                        for i in 0..3 {
                            u[i] += n[k] * nodal[node][i];
                        }
                    }
                    u
                })
            })
            .collect()
    }
}

/// Inverse-distance weights from cell centres to mesh points.
struct CellToPoint {
    /// Per point: (cell, normalised weight).
    weights: Vec<Vec<(usize, f64)>>,
}

impl CellToPoint {
    fn new(mesh: &HexMesh, centres: &[Vector3<f64>]) -> CellToPoint {
        let mut weights = vec![Vec::new(); mesh.n_points()];
        for (c, nodes) in mesh.cells.iter().enumerate() {
            for &n in nodes {
                let d = (mesh.points[n].coords - centres[c]).norm();
                weights[n].push((c, 1.0 / d.max(1e-300)));
            }
        }
        for w in &mut weights {
            let s: f64 = w.iter().map(|x| x.1).sum();
            w.iter_mut().for_each(|x| x.1 /= s);
        }
        CellToPoint { weights }
    }

    fn apply(&self, cells: &[[f64; 3]]) -> Vec<[f64; 3]> {
        self.weights
            .iter()
            .map(|w| {
                let mut u = [0.0; 3];
                for &(c, f) in w {
                    for i in 0..3 {
                        u[i] += f * cells[c][i];
                    }
                }
                u
            })
            .collect()
    }
}

/// OpenFOAM cell values `cells` of `mesh` at `points`, interpolated as
/// [`compare`] does on its lines (inverse-distance weights to the mesh
/// points, then trilinear in the containing hex); None outside the mesh.
pub fn sample_cell_field(
    mesh: &HexMesh,
    cells: &[[f64; 3]],
    points: &[Vector3<f64>],
) -> anyhow::Result<Vec<Option<[f64; 3]>>> {
    anyhow::ensure!(
        cells.len() == mesh.n_cells(),
        "{} cell values for {} cells",
        cells.len(),
        mesh.n_cells()
    );
    let bins = CellBins::new(mesh)?;
    let centres: Vec<Vector3<f64>> = (0..mesh.n_cells())
        .map(|c| Trilinear::of_cell(mesh, c).map([0.0; 3]))
        .collect();
    let nodal = CellToPoint::new(mesh, &centres).apply(cells);
    Ok(Sampler::new(mesh, &bins, points).eval(mesh, &nodal))
}

/// The last fluid dataset of the native run of `case`
/// (`CASE/fbi/native/run.pvd`): its time and the velocity at `points` by
/// its Q1 interpolation (None outside the mesh).
pub fn native_velocity_at(
    case: &Path,
    points: &[Vector3<f64>],
) -> anyhow::Result<(f64, Vec<Option<[f64; 3]>>)> {
    let series = NativeSeries::read(case)?;
    let (time, file) = series
        .entries
        .last()
        .context("native run: no fluid datasets")?;
    let u = series.velocity(file)?;
    let bins = CellBins::new(&series.mesh)?;
    Ok((
        *time,
        Sampler::new(&series.mesh, &bins, points).eval(&series.mesh, &u),
    ))
}

/// The native results: the hex mesh of the first fluid VTU and (time, file)
/// of every fluid dataset (PVD part 0).
struct NativeSeries {
    mesh: HexMesh,
    entries: Vec<(f64, PathBuf)>,
}

fn read_vtu(path: &Path) -> anyhow::Result<(Vec<f64>, Vec<u64>, Vec<[f64; 3]>)> {
    use vtkio::model::{Attribute, DataSet, VertexNumbers};
    let vtk =
        vtkio::Vtk::import(path).with_context(|| format!("cannot read {}", path.display()))?;
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        anyhow::bail!("{}: not an unstructured grid", path.display());
    };
    let piece = pieces.first().context("no piece")?.load_piece_data(None)?;
    let points: Vec<f64> = piece.points.cast_into().context("points are not numbers")?;
    let conn = match piece.cells.cell_verts {
        VertexNumbers::XML {
            connectivity,
            offsets,
        } => {
            anyhow::ensure!(
                offsets
                    .iter()
                    .enumerate()
                    .all(|(i, &o)| o == 8 * (i as u64 + 1)),
                "{}: not a hexahedral grid",
                path.display()
            );
            connectivity
        }
        VertexNumbers::Legacy { .. } => anyhow::bail!("{}: legacy cell layout", path.display()),
    };
    let u = piece
        .data
        .point
        .iter()
        .find_map(|a| match a {
            Attribute::DataArray(d) if d.name == "U" => d.data.cast_into::<f64>(),
            _ => None,
        })
        .with_context(|| format!("{}: no point field U", path.display()))?;
    anyhow::ensure!(
        u.len() == points.len(),
        "{}: U has {} values for {} points",
        path.display(),
        u.len() / 3,
        points.len() / 3
    );
    Ok((
        points,
        conn,
        u.chunks(3).map(|c| [c[0], c[1], c[2]]).collect(),
    ))
}

impl NativeSeries {
    fn read(case: &Path) -> anyhow::Result<NativeSeries> {
        let pvd = case.join("fbi/native/run.pvd");
        let series = PvdSeries::resume(&pvd, f64::INFINITY)?;
        let dir = pvd.parent().unwrap_or(case);
        let entries: Vec<(f64, PathBuf)> = series
            .entries()
            .iter()
            .filter(|e| e.part == 0)
            .map(|e| (e.time, dir.join(&e.file)))
            .collect();
        let first = entries
            .first()
            .with_context(|| format!("{}: no fluid datasets", pvd.display()))?;
        let (points, conn, _) = read_vtu(&first.1)?;
        let mesh = HexMesh {
            points: points
                .chunks(3)
                .map(|p| nalgebra::Point3::new(p[0], p[1], p[2]))
                .collect(),
            cells: conn
                .chunks(8)
                .map(|c| std::array::from_fn(|k| c[k] as usize))
                .collect(),
            patches: Vec::new(),
        };
        Ok(NativeSeries { mesh, entries })
    }

    fn velocity(&self, file: &Path) -> anyhow::Result<Vec<[f64; 3]>> {
        let (points, _, u) = read_vtu(file)?;
        anyhow::ensure!(
            points.len() == 3 * self.mesh.n_points(),
            "{}: the mesh changed",
            file.display()
        );
        Ok(u)
    }
}

/// OpenFOAM's written times of `case` (directories named by a number that
/// hold a `U`), ascending by time.
pub(crate) fn openfoam_times(case: &Path) -> Vec<(f64, PathBuf)> {
    let mut t: Vec<(f64, PathBuf)> = std::fs::read_dir(case)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let v: f64 = e.file_name().to_str()?.parse().ok()?;
            e.path().join("U").is_file().then(|| (v, e.path()))
        })
        .collect();
    t.sort_by(|a, b| a.0.total_cmp(&b.0));
    t
}

fn have_openfoam_results(case: &Path, start: f64) -> bool {
    case.join("fbi/openfoam/monitor.csv").is_file()
        && openfoam_times(case).iter().any(|t| t.0 > start)
}

/// The mean of a monitor.csv column (NaN and zero-step rows skipped).
fn monitor_mean(path: &Path, column: &str) -> Option<f64> {
    let m = MonitorTable::read(path).ok()?;
    let k = m.index(column)?;
    let (mut s, mut n) = (0.0, 0);
    for r in &m.rows {
        // Column 1 is `step` in both monitors.
        let (step, v) = (*r.get(1)?, *r.get(k)?);
        if step > 0.0 && v.is_finite() {
            s += v;
            n += 1;
        }
    }
    (n > 0).then(|| s / n as f64)
}

/// The default sample lines of the module doc.
fn default_lines(case: &Path, mesh: &HexMesh) -> anyhow::Result<Vec<SampleLine>> {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in &mesh.points {
        for i in 0..3 {
            lo[i] = lo[i].min(p[i]);
            hi[i] = hi[i].max(p[i]);
        }
    }
    let ext: Vec<f64> = (0..3).map(|i| hi[i] - lo[i]).collect();
    let flow = (0..3).fold(0, |a, k| if ext[k] > ext[a] { k } else { a });
    // Bounding box of the beams (sampled centrelines), or the domain.
    let (mut blo, mut bhi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    if let Some(bc) = crate::case::beams::read_beam_case(case)? {
        let m = bc.model()?;
        let sys = &m.system;
        for e in 0..sys.elements().len() {
            let h = sys.element_hermite(e, sys.state());
            for k in 0..=8 {
                let r = h.r(-1.0 + 0.25 * k as f64);
                for i in 0..3 {
                    blo[i] = blo[i].min(r[i]);
                    bhi[i] = bhi[i].max(r[i]);
                }
            }
        }
    }
    if !blo[0].is_finite() {
        let c: Vec<f64> = (0..3).map(|i| 0.5 * (lo[i] + hi[i])).collect();
        blo = [c[0], c[1], c[2]];
        bhi = blo;
    }
    let centre: [f64; 3] = std::array::from_fn(|i| 0.5 * (blo[i] + bhi[i]));
    let mut a = centre;
    let mut b = centre;
    a[flow] = lo[flow];
    b[flow] = hi[flow];
    let centreline = SampleLine {
        name: "centreline".into(),
        a,
        b,
    };
    let others: Vec<usize> = (0..3).filter(|&i| i != flow).collect();
    let span = |i: usize| bhi[i] - blo[i];
    let across = if span(others[0]) == 0.0 && span(others[1]) == 0.0 {
        if ext[others[0]] >= ext[others[1]] {
            others[0]
        } else {
            others[1]
        }
    } else if span(others[0]) >= span(others[1]) {
        others[0]
    } else {
        others[1]
    };
    let mut a = centre;
    a[flow] = (bhi[flow] + ext[flow] / 12.0).min(hi[flow]);
    let mut b = a;
    a[across] = lo[across];
    b[across] = hi[across];
    Ok(vec![
        centreline,
        SampleLine {
            name: "wake".into(),
            a,
            b,
        },
    ])
}

/// Runs (or reuses) both paths and compares them; see the module doc.
pub fn compare(case: &Path, opts: &CompareOptions) -> anyhow::Result<Report> {
    let control = Control::read_native(case)?;
    let t_end = opts.end_time.unwrap_or(control.end_time);
    // Before running anything: both paths write on controlDict's schedule.
    let first_write = match control.write {
        crate::case::WriteControl::TimeStep(n) => control.start_time + n as f64 * control.delta_t,
        crate::case::WriteControl::RunTime(_) => control.next_write_time(control.start_time).unwrap_or(control.end_time),
        // Refused by read_native (cpuTime, clockTime); none: the end only.
        _ => control.end_time,
    };
    anyhow::ensure!(
        t_end >= first_write - 1e-6 * control.delta_t,
        "{}: --end-time {t_end} is before the first write time t = {first_write} of system/controlDict \
         (writeControl/writeInterval): the paths would have no output time in common; use --end-time {first_write} or later",
        case.display()
    );
    let ran = ensure_runs(case, opts, &control)?;
    let native = NativeSeries::read(case)?;
    let foam_mesh = load_hex(&case.join("constant/polyMesh"))?;
    let times = common_times(case, &native, &control, t_end)?;
    let samplers = Samplers::new(case, opts, &native.mesh, &foam_mesh)?;

    let c = compare_times(&native, &foam_mesh, &samplers, &times)?;

    let svg = case.join("fbi/compare.svg");
    let last = c.times.last().context("no comparison")?;
    plot(&svg, &samplers.lines, &c.last_profiles, last.time)
        .with_context(|| format!("cannot write {}", svg.display()))?;
    let monitors = MonitorPair::read(case, control.delta_t)?;
    let refinement = match &opts.refined {
        Some(fine) => Some(refinement(case, fine, opts, &samplers, &times, &monitors)?),
        None => None,
    };
    let mut r = report(case, opts, &foam_mesh, &samplers.lines, &c, ran, &svg, control.end_time)?;
    r.detail("monitors", monitors.compare());
    if let Some(f) = refinement {
        r.detail("refinement", f);
    }
    Ok(r)
}

/// Both monitors of a case, restricted to the beam columns they share
/// ([`MonitorComparison`]) and to the rows of common times.
struct MonitorPair {
    columns: Vec<String>,
    /// (time, native values, OpenFOAM values) per common time.
    rows: Vec<(f64, Vec<f64>, Vec<f64>)>,
}

impl MonitorPair {
    fn read(case: &Path, dt: f64) -> anyhow::Result<MonitorPair> {
        let n = MonitorTable::read(&case.join("fbi/native/monitor.csv"))?;
        let f = MonitorTable::read(&case.join("fbi/openfoam/monitor.csv"))?;
        const SHARED: [&str; 9] = [
            "force_x",
            "force_y",
            "force_z",
            "torque_x",
            "torque_y",
            "torque_z",
            "contact_points",
            "contact_penetration",
            "contact_force",
        ];
        // Beam monitors have no unit of their own (column_meta's "").
        let columns: Vec<String> = n
            .names
            .iter()
            .filter(|c| f.index(c).is_some())
            .filter(|c| SHARED.contains(&c.as_str()) || crate::output::csv::column_meta(c).0.is_empty())
            .cloned()
            .collect();
        let (tn, tf) = (
            n.index("time").context("native monitor.csv: no 'time' column")?,
            f.index("time").context("OpenFOAM monitor.csv: no 'time' column")?,
        );
        let pick = |t: &MonitorTable, r: &[f64]| -> Vec<f64> {
            columns.iter().map(|c| r[t.index(c).unwrap_or(0)]).collect()
        };
        let rows = n
            .rows
            .iter()
            .filter_map(|a| {
                let b = f.rows.iter().find(|b| (b[tf] - a[tn]).abs() <= 1e-6 * dt)?;
                Some((a[tn], pick(&n, a), pick(&f, b)))
            })
            .collect();
        Ok(MonitorPair { columns, rows })
    }

    fn compare(&self) -> Vec<MonitorComparison> {
        self.columns
            .iter()
            .enumerate()
            .map(|(k, c)| MonitorComparison {
                column: c.clone(),
                max_difference: self.rows.iter().map(|r| (r.1[k] - r.2[k]).abs()).fold(0.0, f64::max),
                scale: self.rows.iter().map(|r| r.1[k].abs()).fold(0.0, f64::max),
                native_last: self.rows.last().map_or(0.0, |r| r.1[k]),
                openfoam_last: self.rows.last().map_or(0.0, |r| r.2[k]),
            })
            .collect()
    }
}

/// u_x of both paths of `case` at time `t` on `points` (None where a
/// point is outside a mesh or the run has no output at t).
fn line_ux(case: &Path, t: f64, dt: f64, points: &[Vector3<f64>]) -> anyhow::Result<[Vec<Option<f64>>; 2]> {
    let native = NativeSeries::read(case)?;
    let vtu = &native
        .entries
        .iter()
        .find(|e| (e.0 - t).abs() <= 1e-6 * dt)
        .with_context(|| format!("{}: the native run has no output at t = {t}", case.display()))?
        .1;
    let un = native.velocity(vtu)?;
    let bins = CellBins::new(&native.mesh)?;
    let a = Sampler::new(&native.mesh, &bins, points).eval(&native.mesh, &un);
    let dir = openfoam_times(case)
        .into_iter()
        .find(|e| (e.0 - t).abs() <= 1e-6 * dt)
        .with_context(|| format!("{}: the OpenFOAM run has no output at t = {t}", case.display()))?
        .1;
    let foam_mesh = load_hex(&case.join("constant/polyMesh"))?;
    let uf = read_openfoam_velocity(&dir, &foam_mesh)?;
    let b = sample_cell_field(&foam_mesh, &uf, points)?;
    Ok([a, b].map(|v| v.into_iter().map(|u| u.map(|u| u[0])).collect()))
}

/// Runs (or reuses) both paths on `fine` and sets each path's change from
/// `case` next to the native-OpenFOAM differences: on the sample lines of
/// `case` at the last output time both have, and on the shared monitor
/// columns at every common time.
fn refinement(
    case: &Path,
    fine: &Path,
    opts: &CompareOptions,
    samplers: &Samplers,
    times: &[(f64, PathBuf, PathBuf)],
    coarse: &MonitorPair,
) -> anyhow::Result<Refinement> {
    let control = Control::read(fine)?;
    ensure_runs(fine, opts, &control).with_context(|| format!("{}: refined case", fine.display()))?;
    let dt = control.delta_t;
    let fine_times = openfoam_times(fine);
    let (t, _, _) = times
        .iter()
        .rev()
        .find(|c| fine_times.iter().any(|f| (f.0 - c.0).abs() <= 1e-6 * dt))
        .with_context(|| format!("{} and {}: no output time in common", case.display(), fine.display()))?;
    let mut lines = Vec::new();
    for (l, pts) in samplers.lines.iter().zip(&samplers.line_points) {
        let [n0, f0] = line_ux(case, *t, dt, pts)?;
        let [n1, f1] = line_ux(fine, *t, dt, pts)?;
        let q: Vec<[f64; 4]> = (0..pts.len())
            .filter_map(|k| Some([n0[k]?, f0[k]?, n1[k]?, f1[k]?]))
            .collect();
        anyhow::ensure!(!q.is_empty(), "sample line '{}' lies outside the meshes", l.name);
        let rms = |i: usize, j: usize| (q.iter().map(|p| (p[i] - p[j]).powi(2)).sum::<f64>() / q.len() as f64).sqrt();
        lines.push(RefinementFigures {
            name: l.name.clone(),
            difference: rms(0, 1),
            difference_refined: rms(2, 3),
            native_change: rms(0, 2),
            openfoam_change: rms(1, 3),
        });
    }
    let fm = MonitorPair::read(fine, dt)?;
    let mut monitors = Vec::new();
    for (k, c) in coarse.columns.iter().enumerate() {
        let Some(j) = fm.columns.iter().position(|x| x == c) else { continue };
        let (mut d0, mut d1, mut cn, mut cf) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for a in &coarse.rows {
            let Some(b) = fm.rows.iter().find(|b| (b.0 - a.0).abs() <= 1e-6 * dt) else { continue };
            d0 = d0.max((a.1[k] - a.2[k]).abs());
            d1 = d1.max((b.1[j] - b.2[j]).abs());
            cn = cn.max((a.1[k] - b.1[j]).abs());
            cf = cf.max((a.2[k] - b.2[j]).abs());
        }
        monitors.push(RefinementFigures {
            name: c.clone(),
            difference: d0,
            difference_refined: d1,
            native_change: cn,
            openfoam_change: cf,
        });
    }
    Ok(Refinement {
        case: fine.display().to_string(),
        time: *t,
        lines,
        monitors,
    })
}

/// Runs the paths whose results are missing (both with `--rerun`); returns
/// what ran (steps, wall time) for the report.
fn ensure_runs(
    case: &Path,
    opts: &CompareOptions,
    control: &Control,
) -> anyhow::Result<serde_json::Map<String, serde_json::Value>> {
    let mut ran = serde_json::Map::new();
    if opts.rerun || !case.join("fbi/native/run.pvd").is_file() {
        let s = crate::run::run_case(
            case,
            &crate::run::RunOptions {
                end_time: opts.end_time,
                progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
                ..Default::default()
            },
        )
        .with_context(|| format!("{}: native run", case.display()))?;
        ran.insert(
            "native".into(),
            serde_json::json!({"steps": s.steps, "wall_seconds": s.wall_seconds}),
        );
    }
    if opts.rerun || !have_openfoam_results(case, control.start_time) {
        let o = OpenFoamOptions {
            np: opts.np,
            mode: opts.mode,
            end_time: opts.end_time,
            ..Default::default()
        };
        let s =
            run_openfoam(case, &o).with_context(|| format!("{}: OpenFOAM run", case.display()))?;
        ran.insert(
            "openfoam".into(),
            serde_json::json!({"steps": s.serve.steps, "wall_seconds": s.wall_seconds}),
        );
    }
    Ok(ran)
}

/// The output times both paths wrote after the start time and up to
/// `t_end`: (time, OpenFOAM time directory, native VTU file).
fn common_times(
    case: &Path,
    native: &NativeSeries,
    control: &Control,
    t_end: f64,
) -> anyhow::Result<Vec<(f64, PathBuf, PathBuf)>> {
    let tol = 1e-6 * control.delta_t;
    let times: Vec<(f64, PathBuf, PathBuf)> = openfoam_times(case)
        .into_iter()
        .filter(|(t, _)| *t > control.start_time + tol && *t <= t_end + tol)
        .filter_map(|(t, dir)| {
            native
                .entries
                .iter()
                .find(|e| (e.0 - t).abs() <= tol)
                .map(|e| (t, dir, e.1.clone()))
        })
        .collect();
    anyhow::ensure!(
        !times.is_empty(),
        "{}: the native and OpenFOAM results have no output time in common",
        case.display()
    );
    Ok(times)
}

/// Where the fields are compared, built once for all times: the OpenFOAM
/// cell centres and volumes, the sample lines and their points, and the
/// samplers of both meshes there.
struct Samplers {
    centres: Vec<Vector3<f64>>,
    volumes: Vec<f64>,
    at_centres: Sampler,
    to_points: CellToPoint,
    lines: Vec<SampleLine>,
    line_points: Vec<Vec<Vector3<f64>>>,
    native_on_lines: Vec<Sampler>,
    foam_on_lines: Vec<Sampler>,
}

impl Samplers {
    fn new(
        case: &Path,
        opts: &CompareOptions,
        native_mesh: &HexMesh,
        foam_mesh: &HexMesh,
    ) -> anyhow::Result<Samplers> {
        let native_bins = CellBins::new(native_mesh)?;
        let foam_bins = CellBins::new(foam_mesh)?;
        let centres: Vec<Vector3<f64>> = (0..foam_mesh.n_cells())
            .map(|c| Trilinear::of_cell(foam_mesh, c).map([0.0; 3]))
            .collect();
        let volumes: Vec<f64> = (0..foam_mesh.n_cells())
            .map(|c| foam_mesh.signed_cell_volume(c))
            .collect();
        let at_centres = Sampler::new(native_mesh, &native_bins, &centres);
        let to_points = CellToPoint::new(foam_mesh, &centres);
        let lines = if opts.lines.is_empty() {
            default_lines(case, foam_mesh)?
        } else {
            opts.lines.clone()
        };
        let h = foam_bins.mean_cell_edge();
        let line_points: Vec<Vec<Vector3<f64>>> = lines
            .iter()
            .map(|l| {
                let (a, b) = (Vector3::from(l.a), Vector3::from(l.b));
                let n = (((b - a).norm() / h) * opts.samples_per_cell as f64)
                    .ceil()
                    .max(1.0) as usize;
                (0..=n)
                    .map(|k| a + (b - a) * (k as f64 / n as f64))
                    .collect()
            })
            .collect();
        let native_on_lines: Vec<Sampler> = line_points
            .iter()
            .map(|p| Sampler::new(native_mesh, &native_bins, p))
            .collect();
        let foam_on_lines: Vec<Sampler> = line_points
            .iter()
            .map(|p| Sampler::new(foam_mesh, &foam_bins, p))
            .collect();
        Ok(Samplers {
            centres,
            volumes,
            at_centres,
            to_points,
            lines,
            line_points,
            native_on_lines,
            foam_on_lines,
        })
    }
}

/// The comparison at every common time, and the profiles of the last.
struct Comparison {
    times: Vec<TimeComparison>,
    last_profiles: Vec<Profile>,
}

fn compare_times(
    native: &NativeSeries,
    foam_mesh: &HexMesh,
    samplers: &Samplers,
    times: &[(f64, PathBuf, PathBuf)],
) -> anyhow::Result<Comparison> {
    let mut results = Vec::new();
    let mut last_profiles = Vec::new();
    for (t, dir, vtu) in times {
        let un = native.velocity(vtu)?;
        let uf = read_openfoam_velocity(dir, foam_mesh)?;
        let cells = cell_differences(samplers, &native.mesh, &un, &uf)?;
        let (per_line, profiles) =
            line_profiles(samplers, &native.mesh, foam_mesh, &un, &uf, &cells)?;
        last_profiles = profiles;
        results.push(TimeComparison {
            time: *t,
            l2_u_cells: (cells.d2 / cells.vol).sqrt(),
            l2_ux_cells: (cells.dx2 / cells.vol).sqrt(),
            l2_u_native: (cells.n2 / cells.vol).sqrt(),
            l2_ux_effect_cells: (cells.effect2 / cells.vol).sqrt(),
            bulk_ux: cells.bulk,
            lines: per_line,
        });
    }
    Ok(Comparison {
        times: results,
        last_profiles,
    })
}

/// OpenFOAM's cell velocities of one time directory.
fn read_openfoam_velocity(dir: &Path, foam_mesh: &HexMesh) -> anyhow::Result<Vec<[f64; 3]>> {
    let field: crate::foam::VolField<[f64; 3]> = crate::foam::read_vol_field(dir.join("U"))?;
    let uf = field.internal.values(foam_mesh.n_cells());
    anyhow::ensure!(
        uf.len() == foam_mesh.n_cells(),
        "{}: {} values for {} cells",
        dir.join("U").display(),
        uf.len(),
        foam_mesh.n_cells()
    );
    Ok(uf)
}

/// Volume integrals over the OpenFOAM cells of one time: the volume, the
/// squared differences of u and u_x, the squared native u, the obstacle's
/// effect (native u_x minus its bulk, squared) and the two bulk velocities.
struct CellDifferences {
    vol: f64,
    d2: f64,
    dx2: f64,
    n2: f64,
    effect2: f64,
    bulk: f64,
    bulk_foam: f64,
}

/// The native field at every OpenFOAM cell centre against the cell value.
fn cell_differences(
    s: &Samplers,
    native_mesh: &HexMesh,
    un: &[[f64; 3]],
    uf: &[[f64; 3]],
) -> anyhow::Result<CellDifferences> {
    let (mut vol, mut d2, mut dx2, mut n2, mut bulk, mut bulk_foam) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut native_at_centres = Vec::with_capacity(uf.len());
    for (c, u) in s.at_centres.eval(native_mesh, un).into_iter().enumerate() {
        let u = u.with_context(|| {
            format!(
                "OpenFOAM cell {c} (centre {:?}) lies outside the native mesh",
                s.centres[c]
            )
        })?;
        native_at_centres.push(u[0]);
        let v = s.volumes[c];
        let d: Vec<f64> = (0..3).map(|i| u[i] - uf[c][i]).collect();
        vol += v;
        d2 += v * d.iter().map(|x| x * x).sum::<f64>();
        dx2 += v * d[0] * d[0];
        n2 += v * u.iter().map(|x| x * x).sum::<f64>();
        bulk += v * u[0];
        bulk_foam += v * uf[c][0];
    }
    let (bulk, bulk_foam) = (bulk / vol, bulk_foam / vol);
    let effect2: f64 = native_at_centres
        .iter()
        .zip(&s.volumes)
        .map(|(u, v)| v * (u - bulk).powi(2))
        .sum();
    Ok(CellDifferences {
        vol,
        d2,
        dx2,
        n2,
        effect2,
        bulk,
        bulk_foam,
    })
}

/// A profile along one line: (distance from its start, native u_x,
/// OpenFOAM u_x) at the points inside both meshes.
type Profile = Vec<(f64, f64, f64)>;

/// Both fields along every sample line: the per-line RMS differences and
/// effects, and the profiles.
fn line_profiles(
    s: &Samplers,
    native_mesh: &HexMesh,
    foam_mesh: &HexMesh,
    un: &[[f64; 3]],
    uf: &[[f64; 3]],
    cells: &CellDifferences,
) -> anyhow::Result<(Vec<LineComparison>, Vec<Profile>)> {
    let (bulk, bulk_foam) = (cells.bulk, cells.bulk_foam);
    let foam_points = s.to_points.apply(uf);
    let mut per_line = Vec::new();
    let mut profiles = Vec::new();
    for (k, l) in s.lines.iter().enumerate() {
        let a = s.native_on_lines[k].eval(native_mesh, un);
        let b = s.foam_on_lines[k].eval(foam_mesh, &foam_points);
        let pairs: Profile = s.line_points[k]
            .iter()
            .zip(a.iter().zip(&b))
            .filter_map(|(p, (a, b))| {
                Some((
                    (p - s.line_points[k][0]).norm(),
                    a.as_ref()?[0],
                    b.as_ref()?[0],
                ))
            })
            .collect();
        anyhow::ensure!(
            !pairs.is_empty(),
            "sample line '{}' lies outside the mesh",
            l.name
        );
        let n = pairs.len() as f64;
        per_line.push(LineComparison {
            name: l.name.clone(),
            rms_ux_difference: (pairs.iter().map(|p| (p.1 - p.2).powi(2)).sum::<f64>() / n)
                .sqrt(),
            rms_ux_effect: (pairs.iter().map(|p| (p.1 - bulk).powi(2)).sum::<f64>() / n).sqrt(),
            rms_ux_effect_openfoam: (pairs
                .iter()
                .map(|p| (p.2 - bulk_foam).powi(2))
                .sum::<f64>()
                / n)
                .sqrt(),
            min_ux_native: pairs.iter().map(|p| p.1).fold(f64::INFINITY, f64::min),
            min_ux_openfoam: pairs.iter().map(|p| p.2).fold(f64::INFINITY, f64::min),
        });
        profiles.push(pairs);
    }
    Ok((per_line, profiles))
}

/// The report: the check on the first line at the last time, and the details.
fn report(
    case: &Path,
    opts: &CompareOptions,
    foam_mesh: &HexMesh,
    lines: &[SampleLine],
    c: &Comparison,
    ran: serde_json::Map<String, serde_json::Value>,
    svg: &Path,
    case_end: f64,
) -> anyhow::Result<Report> {
    let last = c.times.last().context("no comparison")?;
    let mut report = Report::new("compare");
    let first = &last.lines[0];
    let ratio = first.rms_ux_difference / first.rms_ux_effect;
    let what = format!("{} u_x RMS difference / obstacle effect at t = {}", first.name, last.time);
    // The limit is set for the developed flow at the case's endTime; an
    // earlier time (a shorter --end-time) is reported, not judged by it.
    let one_way_to_beams = crate::case::beams::read_beam_case(case)?
        .and_then(|b| b.coupling)
        .is_some_and(|c| c.algorithm == crate::coupling::config::Algorithm::FluidToBeam);
    if one_way_to_beams {
        // fluidToBeam: the fluid does not feel the beams, there is no
        // obstacle effect to judge the difference by; the beams are
        // compared by their monitors.
        report.detail("not_checked", format!(
            "{what}: {ratio:.4} (effect {:.3e}, difference {:.3e}), not checked: with fluidToBeam \
             the fluid does not feel the beams, there is no obstacle effect; see 'monitors' for the beams",
            first.rms_ux_effect, first.rms_ux_difference
        ));
    } else if last.time >= case_end * (1.0 - 1e-9) {
        report.check(Check::at_most(what, ratio, opts.max_relative_difference));
    } else {
        report.detail("not_checked", format!(
            "{what}: {ratio:.4}, not checked: the limit {} is set for the flow at controlDict's endTime {case_end}, \
             the comparison ends at t = {}",
            opts.max_relative_difference, last.time
        ));
    }
    report
        .detail("case", case.display().to_string())
        .detail("cells", foam_mesh.n_cells())
        .detail("lines", lines)
        .detail("times", &c.times)
        .detail("centreline_rms_ux_difference", first.rms_ux_difference)
        .detail("centreline_rms_ux_effect", first.rms_ux_effect)
        .detail(
            "seconds_per_step",
            serde_json::json!({
                "native": monitor_mean(&case.join("fbi/native/monitor.csv"), "wall_seconds"),
                "openfoam": monitor_mean(&case.join("fbi/openfoam/monitor.csv"), "wall_seconds"),
            }),
        )
        .detail("ran", serde_json::Value::Object(ran))
        .detail("plot", svg.display().to_string())
        .detail(
            "profiles",
            lines
                .iter()
                .zip(&c.last_profiles)
                .map(|(l, p)| serde_json::json!({"line": l.name, "time": last.time, "s_native_openfoam": p}))
                .collect::<Vec<_>>(),
        );
    Ok(report)
}

/// u_x along each line, native and OpenFOAM, one panel per line.
fn plot(
    path: &Path,
    lines: &[SampleLine],
    profiles: &[Vec<(f64, f64, f64)>],
    time: f64,
) -> anyhow::Result<()> {
    use crate::output::plot::{Colour, Figure, Layout, Panel, Series};
    let panels = lines
        .iter()
        .zip(profiles)
        .map(|(line, prof)| {
            let caption = format!(
                "u_x at t = {time} on {} ({:.3} {:.3} {:.3}) -> ({:.3} {:.3} {:.3})",
                line.name, line.a[0], line.a[1], line.a[2], line.b[0], line.b[1], line.b[2]
            );
            Panel::xy(caption, "distance along the line (m)", "u_x (m/s)")
                .series(Series::new(prof.iter().map(|p| (p.0, p.1)).collect(), Colour::BLUE).label("native (Q1 FEM)"))
                .series(
                    Series::new(prof.iter().map(|p| (p.0, p.2)).collect(), Colour::RED)
                        .label("OpenFOAM (cells -> points)"),
                )
        })
        .collect();
    let layout = Layout {
        margin: 12,
        x_label_area: 36,
        y_label_area: 56,
        caption: 16,
    };
    Figure::stacked(panels, 900, 360).layout(layout).write(path)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn openfoam_times_are_numbered_dirs_with_u_in_time_order() {
        let dir = tempfile::tempdir().unwrap();
        for (name, with_u) in [
            ("10", true),
            ("2", false),
            ("0.5", true),
            ("0", true),
            ("constant", true),
            ("1e-3", true),
        ] {
            std::fs::create_dir_all(dir.path().join(name)).unwrap();
            if with_u {
                std::fs::write(dir.path().join(name).join("U"), "").unwrap();
            }
        }
        // A file named like a time is not a time directory.
        std::fs::write(dir.path().join("3"), "").unwrap();
        let t = openfoam_times(dir.path());
        let times: Vec<f64> = t.iter().map(|x| x.0).collect();
        assert_eq!(times, [0.0, 1e-3, 0.5, 10.0]);
        assert_eq!(t[3].1, dir.path().join("10"));
    }

    #[test]
    fn cell_to_point_reproduces_linear_fields_inside() {
        // Inverse-distance weights of a uniform grid are symmetric, so a
        // linear cell field is exact at interior points.
        let mesh = HexMesh::structured_box([3, 3, 3], [0.0; 3], [3.0; 3]);
        let centres: Vec<Vector3<f64>> = (0..mesh.n_cells())
            .map(|c| Trilinear::of_cell(&mesh, c).map([0.0; 3]))
            .collect();
        let f = |p: &Vector3<f64>| [1.0 + 2.0 * p.x, -p.y + 0.5 * p.z, 3.0];
        let cells: Vec<[f64; 3]> = centres.iter().map(f).collect();
        let pts = CellToPoint::new(&mesh, &centres).apply(&cells);
        let bins = CellBins::new(&mesh).unwrap();
        for (n, p) in mesh.points.iter().enumerate() {
            let interior = (0..3).all(|i| p[i] > 0.5 && p[i] < 2.5);
            if interior {
                let e = f(&p.coords);
                assert!(
                    (0..3).all(|i| (pts[n][i] - e[i]).abs() < 1e-12),
                    "{p:?}: {:?} vs {e:?}",
                    pts[n]
                );
            }
        }
        // The Q1 sampler reproduces the nodal field.
        let nodal: Vec<[f64; 3]> = mesh.points.iter().map(|p| f(&p.coords)).collect();
        let q = [
            Vector3::new(1.3, 0.2, 2.9),
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(3.5, 1.0, 1.0),
        ];
        let s = Sampler::new(&mesh, &bins, &q).eval(&mesh, &nodal);
        for (p, u) in q.iter().zip(&s).take(2) {
            let e = f(p);
            assert!((0..3).all(|i| (u.unwrap()[i] - e[i]).abs() < 1e-12));
        }
        assert!(s[2].is_none());
    }
}
