//! VTK XML unstructured grids (`.vtu`) through vtkio: the hex mesh with
//! nodal fields, and beam centrelines as polylines.

use std::path::Path;

use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, UnstructuredGridPiece, Version,
    VertexNumbers, Vtk,
};
use vtkio::xml::Compressor;

use super::{write_atomic, OutputError};
use crate::mesh::HexMesh;

/// Values of one field, one entry per point (or per cell).
#[derive(Clone, Copy, Debug)]
pub enum FieldData<'a> {
    Scalar(&'a [f64]),
    Vector(&'a [[f64; 3]]),
}

impl FieldData<'_> {
    fn len(&self) -> usize {
        match self {
            FieldData::Scalar(v) => v.len(),
            FieldData::Vector(v) => v.len(),
        }
    }
}

/// A named field to write.
#[derive(Clone, Copy, Debug)]
pub struct Field<'a> {
    pub name: &'a str,
    pub data: FieldData<'a>,
}

impl<'a> Field<'a> {
    pub fn scalar(name: &'a str, v: &'a [f64]) -> Self {
        Field { name, data: FieldData::Scalar(v) }
    }
    pub fn vector(name: &'a str, v: &'a [[f64; 3]]) -> Self {
        Field { name, data: FieldData::Vector(v) }
    }
}

fn attributes(path: &Path, fields: &[Field], expected: usize) -> Result<Vec<Attribute>, OutputError> {
    fields
        .iter()
        .map(|f| {
            if f.data.len() != expected {
                return Err(OutputError::FieldSize {
                    path: path.to_path_buf(),
                    field: f.name.to_string(),
                    got: f.data.len(),
                    expected,
                });
            }
            Ok(match f.data {
                FieldData::Scalar(v) => Attribute::scalars(f.name, 1).with_data(v.to_vec()),
                FieldData::Vector(v) => {
                    Attribute::vectors(f.name).with_data(v.iter().flatten().copied().collect::<Vec<f64>>())
                }
            })
        })
        .collect()
}

fn export(path: &Path, piece: UnstructuredGridPiece) -> Result<(), OutputError> {
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        byte_order: ByteOrder::LittleEndian,
        title: String::new(),
        file_path: None,
        data: DataSet::inline(piece),
    };
    let vtk_err = |e: &dyn std::fmt::Display| OutputError::Vtk { path: path.to_path_buf(), message: e.to_string() };
    // zlib level 3 with the zlib-rs backend (Cargo.toml): files a third
    // the size. vtkio feeds the encoder one value at a time, and flate2's
    // default miniz backend zeroes its 32 kB output buffer on every such
    // write: 0.78 s against 0.27 s for three 48x16x16 writes, same size.
    let xml = vtk.try_into_xml_format(Compressor::ZLib, 3).map_err(|e| vtk_err(&e))?;
    let mut bytes = Vec::new();
    xml.write(&mut bytes).map_err(|e| vtk_err(&e))?;
    write_atomic(path, &bytes)
}

/// Writes the hex mesh with point fields (one value per mesh point) and
/// cell fields (one per cell) as a `.vtu` file.
pub fn write_hex_vtu(path: &Path, mesh: &HexMesh, point_fields: &[Field], cell_fields: &[Field]) -> Result<(), OutputError> {
    let point_data = attributes(path, point_fields, mesh.n_points())?;
    let cell_data = attributes(path, cell_fields, mesh.n_cells())?;
    let points: Vec<f64> = mesh.points.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let connectivity: Vec<u64> = mesh.cells.iter().flatten().map(|&n| n as u64).collect();
    let offsets: Vec<u64> = (1..=mesh.n_cells() as u64).map(|c| 8 * c).collect();
    let piece = UnstructuredGridPiece {
        points: points.into(),
        cells: Cells {
            cell_verts: VertexNumbers::XML { connectivity, offsets },
            types: vec![CellType::Hexahedron; mesh.n_cells()],
        },
        data: Attributes { point: point_data, cell: cell_data },
    };
    export(path, piece)
}

/// Writes polylines (e.g. beam centrelines resampled from their Hermite
/// curves): `lines[i]` lists the point indices of polyline i.
pub fn write_polyline_vtu(
    path: &Path,
    points: &[[f64; 3]],
    lines: &[Vec<usize>],
    point_fields: &[Field],
    cell_fields: &[Field],
) -> Result<(), OutputError> {
    let point_data = attributes(path, point_fields, points.len())?;
    let cell_data = attributes(path, cell_fields, lines.len())?;
    let mut connectivity = Vec::new();
    let mut offsets = Vec::with_capacity(lines.len());
    for l in lines {
        connectivity.extend(l.iter().map(|&i| i as u64));
        offsets.push(connectivity.len() as u64);
    }
    let piece = UnstructuredGridPiece {
        points: points.iter().flatten().copied().collect::<Vec<f64>>().into(),
        cells: Cells { cell_verts: VertexNumbers::XML { connectivity, offsets }, types: vec![CellType::PolyLine; lines.len()] },
        data: Attributes { point: point_data, cell: cell_data },
    };
    export(path, piece)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_vtu_round_trips_through_vtkio() {
        let dir = tempfile::tempdir().unwrap();
        let mesh = HexMesh::structured_box([2, 1, 1], [0.0; 3], [2.0, 1.0, 1.0]);
        let p: Vec<f64> = mesh.points.iter().map(|x| x.x).collect();
        let u: Vec<[f64; 3]> = mesh.points.iter().map(|x| [x.y, 0.0, 1.0]).collect();
        let path = dir.path().join("fluid.vtu");
        write_hex_vtu(&path, &mesh, &[Field::scalar("p", &p), Field::vector("U", &u)], &[]).unwrap();
        let vtk = Vtk::import(&path).unwrap();
        let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else { panic!("not a grid") };
        let piece = pieces[0].load_piece_data(None).unwrap();
        assert_eq!(piece.num_points(), 12);
        assert_eq!(piece.cells.types, vec![CellType::Hexahedron; 2]);
        assert_eq!(piece.data.point.len(), 2);
        let Attribute::DataArray(arr) = &piece.data.point[1] else { panic!() };
        assert_eq!(arr.name, "U");
        assert_eq!(arr.data.clone().into_vec::<f64>().unwrap().len(), 36);
    }

    #[test]
    fn wrong_field_length_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let mesh = HexMesh::structured_box([1, 1, 1], [0.0; 3], [1.0; 3]);
        let p = vec![0.0; 3];
        let e = write_hex_vtu(&dir.path().join("x.vtu"), &mesh, &[Field::scalar("p", &p)], &[]).unwrap_err();
        assert!(e.to_string().contains("field 'p' has 3 values, expected 8"), "{e}");
    }

    #[test]
    fn polyline_vtu_writes() {
        let dir = tempfile::tempdir().unwrap();
        let pts = [[0.0, 0.0, 0.0], [0.5, 0.1, 0.0], [1.0, 0.0, 0.0]];
        let r = [0.01; 3];
        let path = dir.path().join("beams.vtu");
        write_polyline_vtu(&path, &pts, &[vec![0, 1, 2]], &[Field::scalar("radius", &r)], &[]).unwrap();
        let vtk = Vtk::import(&path).unwrap();
        let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else { panic!("not a grid") };
        let piece = pieces[0].load_piece_data(None).unwrap();
        assert_eq!(piece.cells.types, vec![CellType::PolyLine]);
    }
}
