//! VTU output of a scene's states: the fluid on its hex mesh, the beams as
//! polylines resampled from their Hermite centrelines.

use std::path::Path;

use crate::beam::{BeamState, BeamSystem};
use crate::fluid::FluidSolver;
use super::{write_hex_vtu, write_polyline_vtu, Field, OutputError};

/// Points per beam element in the resampled centreline (the cubic is
/// smooth to the eye at 8).
pub const SAMPLES_PER_ELEMENT: usize = 8;

/// Writes the fluid's accepted state: point fields `U` and `p`.
pub fn write_fluid_vtu(path: &Path, fluid: &FluidSolver) -> Result<(), OutputError> {
    let u: Vec<[f64; 3]> = fluid.velocities().iter().map(|v| [v.x, v.y, v.z]).collect();
    let p = fluid.pressures();
    write_hex_vtu(
        path,
        fluid.mesh(),
        &[Field::vector("U", &u), Field::scalar("p", &p)],
        &[],
    )
}

/// Writes every beam of `system` in state `st` as one polyline through
/// [`SAMPLES_PER_ELEMENT`] points per element of its Hermite centreline,
/// with point fields `radius` (from `radii`, one per system beam),
/// `velocity` (the Hermite interpolation of the nodal velocities) and
/// `displacement` (from the stress-free centreline), and the cell field
/// `beam` (index of the system beam).
pub fn write_beams_vtu(
    path: &Path,
    system: &BeamSystem,
    st: &BeamState,
    radii: &[f64],
) -> Result<(), OutputError> {
    let m = SAMPLES_PER_ELEMENT;
    let mut points = Vec::new();
    let mut radius = Vec::new();
    let mut velocity = Vec::new();
    let mut displacement = Vec::new();
    let mut lines = Vec::new();
    let mut ids = Vec::new();
    for (b, info) in system.beams().iter().enumerate() {
        let mut line = Vec::new();
        let n_el = info.elements.len();
        for (k, e) in info.elements.clone().enumerate() {
            let r = system.element_hermite(e, st);
            let v = system.element_hermite_velocity(e, st);
            let r0 = *system.element(e).reference();
            let last = if k + 1 == n_el { m } else { m - 1 };
            for j in 0..=last {
                let eta = -1.0 + 2.0 * j as f64 / m as f64;
                let p = r.r(eta);
                line.push(points.len());
                points.push([p.x, p.y, p.z]);
                let vv = v.r(eta);
                velocity.push([vv.x, vv.y, vv.z]);
                let d = p - r0.r(eta);
                displacement.push([d.x, d.y, d.z]);
                radius.push(radii.get(b).copied().unwrap_or(0.0));
            }
        }
        lines.push(line);
        ids.push(b as f64);
    }
    write_polyline_vtu(
        path,
        &points,
        &lines,
        &[
            Field::scalar("radius", &radius),
            Field::vector("velocity", &velocity),
            Field::vector("displacement", &displacement),
        ],
        &[Field::scalar("beam", &ids)],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::beam::cases::{line_nodes, props};
    use crate::beam::system::{BeamSpec, ElementType};

    #[test]
    fn beams_resample_to_polylines() {
        let spec = |name: &str, a, b| BeamSpec {
            name: name.into(),
            element: ElementType::TorsionFree,
            props: props(1.0, 1.0, 1.0),
            nodes: line_nodes(a, b, 3),
            triads: None,
        };
        let sys = BeamSystem::new(
            &[
                spec("a", [0.0; 3], [1.0, 0.0, 0.0]),
                spec("b", [0.0, 1.0, 0.0], [0.0, 1.0, 1.0]),
            ],
            &[],
        )
        .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("beams.vtu");
        write_beams_vtu(&path, &sys, sys.state(), &[0.1, 0.2]).unwrap();
        let vtk = vtkio::Vtk::import(&path).unwrap();
        let vtkio::model::DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
            panic!()
        };
        let piece = pieces[0].load_piece_data(None).unwrap();
        // 3 elements x 8 samples + 1 end point per beam.
        assert_eq!(piece.num_points(), 2 * (3 * SAMPLES_PER_ELEMENT + 1));
        assert_eq!(piece.cells.types.len(), 2);
    }
}
