//! The OpenFOAM mesh as the sidecar's coupling geometry sees it, read from
//! `constant/polyMesh`: a mesh of hexahedra only goes through the trilinear
//! hex path (what the sidecar always did, bit for bit), any other mesh
//! (snappyHexMesh's split-hex polyhedra, tetrahedra, prisms, polyhedral
//! duals) through the polyhedral path ([`crate::mesh::poly`],
//! [`crate::coupling::poly_segment`]). Both give a [`Segmentation`] with the
//! same invariant and the cell volumes for [`super::fv`].
//!
//! Why two paths: on a hex mesh the two agree to round-off (a trilinear
//! face and the fan of four triangles around its centre are the same plane
//! when the face is planar), not bit for bit, and results of existing hex
//! cases must not move.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;

use crate::beam::hermite::HermiteElement;
use crate::coupling::search::search_bins;
use crate::coupling::{segment_poly, SearchParams, SegmentParams, Segmentation};
use crate::foam::polymesh::{PolyMesh, PolyMeshError};
use crate::mesh::locate::{BinParams, CellBins};
use crate::mesh::poly::PolyCells;
use crate::mesh::HexMesh;

use super::fv::FvError;
use super::serve::SidecarError;

enum Kind {
    Hex(HexMesh),
    Poly(PolyCells),
}

/// The fluid cells, their bins and volumes.
pub struct FluidCells {
    kind: Kind,
    bins: CellBins,
    volumes: Vec<f64>,
}

impl FluidCells {
    /// Reads a `polyMesh` directory; errors name it (and the cell).
    pub fn read(path: &Path) -> Result<FluidCells, SidecarError> {
        let mesh_err = |source| SidecarError::Mesh {
            path: path.to_path_buf(),
            source,
        };
        let poly = PolyMesh::read(path).map_err(mesh_err)?;
        FluidCells::new(&poly, path)
    }

    /// The cells of a polyMesh read from `path` (for the messages).
    pub fn new(poly: &PolyMesh, path: &Path) -> Result<FluidCells, SidecarError> {
        let path: PathBuf = path.to_path_buf();
        match poly.to_hex() {
            Ok(mesh) => {
                let bins = CellBins::new(&mesh)?;
                let volumes = (0..mesh.n_cells())
                    .map(|c| mesh.signed_cell_volume(c))
                    .collect();
                Ok(FluidCells {
                    kind: Kind::Hex(mesh),
                    bins,
                    volumes,
                })
            }
            Err(PolyMeshError::NotHex { .. }) => {
                let cells = PolyCells::new(&poly.points, &poly.faces, &poly.owner, &poly.neighbour)
                    .map_err(|source| SidecarError::Cells { path, source })?;
                let bins = cells.bins(BinParams::default())?;
                Ok(FluidCells {
                    volumes: cells.volumes().to_vec(),
                    kind: Kind::Poly(cells),
                    bins,
                })
            }
            Err(source) => Err(SidecarError::Mesh { path, source }),
        }
    }

    pub fn n_cells(&self) -> usize {
        self.volumes.len()
    }

    /// Cell volumes: of the trilinear hexes, or OpenFOAM's on polyhedra.
    pub fn volumes(&self) -> &[f64] {
        &self.volumes
    }

    pub fn bins(&self) -> &CellBins {
        &self.bins
    }

    /// True when the mesh goes through the polyhedral path.
    pub fn is_polyhedral(&self) -> bool {
        matches!(self.kind, Kind::Poly(_))
    }

    /// The hex mesh, on the hex path.
    pub fn hex(&self) -> Option<&HexMesh> {
        match &self.kind {
            Kind::Hex(m) => Some(m),
            Kind::Poly(_) => None,
        }
    }

    /// The polyhedral cells, on the polyhedral path.
    pub fn poly(&self) -> Option<&PolyCells> {
        match &self.kind {
            Kind::Hex(_) => None,
            Kind::Poly(c) => Some(c),
        }
    }

    /// The cell containing `p` (lowest index on a shared face).
    pub fn locate(&self, p: &Vector3<f64>) -> Option<usize> {
        match &self.kind {
            Kind::Hex(m) => self.bins.locate(m, p).map(|x| x.0),
            Kind::Poly(c) => c.locate(&self.bins, p),
        }
    }

    /// Segments the beam elements against the cells (search, then
    /// segmentation on the mesh's path).
    pub fn segment(&self, curves: &[HermiteElement]) -> Result<Segmentation, FvError> {
        match &self.kind {
            Kind::Hex(m) => super::fv::segment_beams(m, &self.bins, curves),
            Kind::Poly(c) => {
                let pairs = search_bins(&self.bins, curves, &SearchParams::default())?;
                Ok(segment_poly(
                    c,
                    &self.bins,
                    curves,
                    &pairs,
                    &SegmentParams::default(),
                )?)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    /// A cell the polyhedral path cannot take (a U-shaped prism, not
    /// star-shaped from its centre) is refused with the directory and the
    /// cell; a broken file is named once (regression: the path was printed
    /// twice).
    #[test]
    fn errors_name_the_file_and_the_cell() {
        let u = [
            (0.0, 0.0),
            (3.0, 0.0),
            (3.0, 3.0),
            (2.0, 3.0),
            (2.0, 1.0),
            (1.0, 1.0),
            (1.0, 3.0),
            (0.0, 3.0),
        ];
        let points: Vec<Point3<f64>> = [0.0, 1.0]
            .iter()
            .flat_map(|&z| u.iter().map(move |&(x, y)| Point3::new(x, y, z)))
            .collect();
        let mut faces = vec![(0..8).rev().collect::<Vec<usize>>(), (8..16).collect()];
        for i in 0..8 {
            let j = (i + 1) % 8;
            faces.push(vec![i, j, j + 8, i + 8]);
        }
        let mesh =
            PolyMesh::from_cells(points, &[faces], &[("walls", "wall")], |_, _| Some(0)).unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("polyMesh");
        mesh.write(&dir).unwrap();
        let e = FluidCells::read(&dir).err().unwrap().to_string();
        assert!(
            e.starts_with(&format!("{}: cell 0 is not star-shaped", dir.display())),
            "{e}"
        );
        std::fs::write(
            dir.join("owner"),
            "FoamFile { format ascii; class labelList; object owner; }\n10\n(\n0 0 x\n)\n",
        )
        .unwrap();
        let e = FluidCells::read(&dir).err().unwrap().to_string();
        let d = dir.display().to_string();
        assert!(e.starts_with(&format!("{d}/owner")), "{e}");
        assert_eq!(e.matches(&d).count(), 1, "{e}");
    }
}
