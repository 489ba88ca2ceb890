//! Polyhedral cells for geometry queries, from OpenFOAM's face-addressed
//! description (points, faces, owner, neighbour).
//!
//! Each face is a fan of triangles around its centre (a triangle stays
//! itself); each cell is the union of the tetrahedra from its centre to the
//! fan triangles of its faces, OpenFOAM's face-centre tet decomposition.
//! Face centres, cell centres and volumes are computed as OpenFOAM computes
//! them (`primitiveMesh::makeFaceCentresAndAreas`, `makeCellCentresAndVols`),
//! so the volumes are the solver's `mesh.V()` to round-off, and the tets of a
//! cell add up to its volume.
//!
//! Why fans around face centres: the two cells of an internal face use the
//! very same triangles (the centre depends on the face's points only), so
//! the cells tile the domain without gaps or overlaps even where faces are
//! warped, and a point on a face is on the boundary of both cells.
//!
//! Point in cell: a cell is star-shaped from its centre when all its tets
//! have positive volume (what checkMesh's face-pyramid test and
//! snappyHexMesh's `minTetQuality` ask for as well). Then every ray from the
//! centre C leaves the cell once, through one fan triangle, and the gauge
//! rho(p) = |p - C| / |q - C|, q the point where the ray C -> p leaves the
//! cell, is below 1 inside, 1 on the boundary and above 1 outside: the
//! analogue of max |xi| on a hexahedron, continuous across the tets of a
//! cell. It is computed in the tet whose cone from C contains p (p - C =
//! alpha a + beta b + gamma c with the triangle's corners a, b, c relative to
//! C, all coefficients >= 0) as alpha + beta + gamma.
//!
//! Invariant of a [`PolyCells`]: every cell has at least four faces, is
//! closed (its outward face area vectors sum to zero, relative to their
//! magnitudes) and is star-shaped from its centre.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use thiserror::Error;

use super::locate::{Aabb, BinParams, CellBins, LocateError};

/// Why a face-addressed mesh cannot be used as [`PolyCells`].
#[derive(Clone, Debug, Error, PartialEq)]
pub enum PolyCellsError {
    #[error("the mesh has no cells")]
    Empty,
    #[error("{n_faces} faces but {n_owner} owners and {n_neighbour} neighbours")]
    Sizes {
        n_faces: usize,
        n_owner: usize,
        n_neighbour: usize,
    },
    #[error("face {face} has {n} points")]
    ShortFace { face: usize, n: usize },
    #[error("face {face} refers to point {point}, but there are {n_points} points")]
    PointOutOfRange {
        face: usize,
        point: usize,
        n_points: usize,
    },
    #[error("face {face} has a non-finite point coordinate")]
    NonFinite { face: usize },
    #[error("cell {cell} has {n_faces} faces (a cell needs at least 4)")]
    FewFaces { cell: usize, n_faces: usize },
    #[error(
        "cell {cell} is not closed: its outward face areas sum to {residual:e} of their total"
    )]
    Open { cell: usize, residual: f64 },
    #[error(
        "cell {cell} is not star-shaped from its centre: the tetrahedron from the centre to face {face} \
         (at points {points:?}) has volume {volume:e} (cell volume {cell_volume:e}); the polyhedral path \
         needs every such tetrahedron positive (checkMesh: face pyramids; snappyHexMesh: minTetQuality)"
    )]
    NotStarShaped {
        cell: usize,
        face: usize,
        points: [usize; 2],
        volume: f64,
        cell_volume: f64,
    },
}

/// A face of a cell: its index and whether the cell owns it (then the
/// stored orientation points out of the cell).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct CellFace {
    face: usize,
    owned: bool,
}

/// Polyhedral cells with their centres, volumes and bounding boxes (see the
/// module doc for the decomposition and the gauge).
#[derive(Clone, Debug)]
pub struct PolyCells {
    points: Vec<Vector3<f64>>,
    /// Points of face f: `face_points[face_start[f]..face_start[f + 1]]`.
    face_start: Vec<usize>,
    face_points: Vec<usize>,
    face_centres: Vec<Vector3<f64>>,
    /// Faces of cell c: `cell_faces[cell_start[c]..cell_start[c + 1]]`.
    cell_start: Vec<usize>,
    cell_faces: Vec<CellFace>,
    centres: Vec<Vector3<f64>>,
    volumes: Vec<f64>,
    boxes: Vec<Aabb>,
}

impl PolyCells {
    /// The cells of an OpenFOAM mesh: `faces[f]` oriented from `owner[f]`
    /// to `neighbour[f]` (internal faces first, as in every polyMesh).
    pub fn new(
        points: &[Point3<f64>],
        faces: &[Vec<usize>],
        owner: &[usize],
        neighbour: &[usize],
    ) -> Result<PolyCells, PolyCellsError> {
        if owner.len() != faces.len() || neighbour.len() > faces.len() {
            return Err(PolyCellsError::Sizes {
                n_faces: faces.len(),
                n_owner: owner.len(),
                n_neighbour: neighbour.len(),
            });
        }
        let n_cells = owner
            .iter()
            .chain(neighbour)
            .map(|&c| c + 1)
            .max()
            .unwrap_or(0);
        if n_cells == 0 {
            return Err(PolyCellsError::Empty);
        }
        let np = points.len();
        let mut face_start = Vec::with_capacity(faces.len() + 1);
        let mut face_points = Vec::with_capacity(faces.iter().map(Vec::len).sum());
        face_start.push(0);
        for (face, f) in faces.iter().enumerate() {
            if f.len() < 3 {
                return Err(PolyCellsError::ShortFace { face, n: f.len() });
            }
            if let Some(&point) = f.iter().find(|&&p| p >= np) {
                return Err(PolyCellsError::PointOutOfRange {
                    face,
                    point,
                    n_points: np,
                });
            }
            if f.iter()
                .any(|&p| !points[p].coords.iter().all(|x| x.is_finite()))
            {
                return Err(PolyCellsError::NonFinite { face });
            }
            face_points.extend_from_slice(f);
            face_start.push(face_points.len());
        }
        let points: Vec<Vector3<f64>> = points.iter().map(|p| p.coords).collect();
        let (face_centres, face_areas): (Vec<_>, Vec<_>) = faces
            .par_iter()
            .map(|f| face_centre_and_area(&points, f))
            .unzip();

        let mut cell_start = vec![0usize; n_cells + 1];
        for &c in owner.iter().chain(neighbour) {
            cell_start[c + 1] += 1;
        }
        for c in 0..n_cells {
            cell_start[c + 1] += cell_start[c];
        }
        let mut fill = cell_start.clone();
        let mut cell_faces = vec![
            CellFace {
                face: 0,
                owned: true
            };
            cell_start[n_cells]
        ];
        for (face, &c) in owner.iter().enumerate() {
            cell_faces[fill[c]] = CellFace { face, owned: true };
            fill[c] += 1;
        }
        for (face, &c) in neighbour.iter().enumerate() {
            cell_faces[fill[c]] = CellFace { face, owned: false };
            fill[c] += 1;
        }

        let mut cells = PolyCells {
            points,
            face_start,
            face_points,
            face_centres,
            cell_start,
            cell_faces,
            centres: Vec::new(),
            volumes: Vec::new(),
            boxes: Vec::new(),
        };
        let per_cell: Vec<(Vector3<f64>, f64, Aabb)> = (0..n_cells)
            .into_par_iter()
            .map(|c| cells.centre_volume_box(c, &face_areas))
            .collect::<Result<_, _>>()?;
        for (centre, volume, bounds) in per_cell {
            cells.centres.push(centre);
            cells.volumes.push(volume);
            cells.boxes.push(bounds);
        }
        (0..n_cells)
            .into_par_iter()
            .try_for_each(|c| cells.check_star_shaped(c))?;
        Ok(cells)
    }

    pub fn n_cells(&self) -> usize {
        self.volumes.len()
    }

    /// Cell volumes as OpenFOAM computes them.
    pub fn volumes(&self) -> &[f64] {
        &self.volumes
    }

    /// The cell centre (OpenFOAM's volume-weighted centroid), the apex of
    /// the cell's tets.
    pub fn centre(&self, cell: usize) -> Vector3<f64> {
        self.centres[cell]
    }

    /// Bins over the cell boxes (the boxes of the cells' points, true
    /// bounds: the fan centres lie in the faces' convex hulls).
    pub fn bins(&self, params: BinParams) -> Result<CellBins, LocateError> {
        CellBins::from_cell_boxes(self.boxes.clone(), params)
    }

    /// The faces of a cell.
    pub fn faces_of(&self, cell: usize) -> impl Iterator<Item = usize> + '_ {
        self.cell_faces[self.cell_start[cell]..self.cell_start[cell + 1]]
            .iter()
            .map(|cf| cf.face)
    }

    fn points_of(&self, face: usize) -> &[usize] {
        &self.face_points[self.face_start[face]..self.face_start[face + 1]]
    }

    /// The bounding box of a face.
    pub fn face_box(&self, face: usize) -> Aabb {
        Aabb::from_points(self.points_of(face).iter().map(|&p| &self.points[p]))
    }

    /// Calls `f` with the triangles of a face, oriented as the face (from
    /// owner to neighbour): the face itself for a triangle, otherwise the
    /// fan (centre, p_i, p_i+1).
    pub fn for_each_triangle(&self, face: usize, mut f: impl FnMut([Vector3<f64>; 3])) {
        let p = self.points_of(face);
        if p.len() == 3 {
            f([self.points[p[0]], self.points[p[1]], self.points[p[2]]]);
            return;
        }
        let c = self.face_centres[face];
        for i in 0..p.len() {
            f([c, self.points[p[i]], self.points[p[(i + 1) % p.len()]]]);
        }
    }

    /// Calls `f` with the triangles of a cell's boundary, oriented outward.
    fn for_each_outward_triangle(&self, cell: usize, mut f: impl FnMut(usize, [Vector3<f64>; 3])) {
        for cf in &self.cell_faces[self.cell_start[cell]..self.cell_start[cell + 1]] {
            self.for_each_triangle(cf.face, |t| {
                f(cf.face, if cf.owned { t } else { [t[0], t[2], t[1]] })
            });
        }
    }

    /// The gauge of `p` in `cell` (module doc): < 1 inside, 1 on the
    /// boundary, > 1 outside.
    pub fn gauge(&self, cell: usize, p: &Vector3<f64>) -> f64 {
        let c = self.centres[cell];
        let d = p - c;
        let (mut best_min, mut best_sum) = (f64::NEG_INFINITY, f64::INFINITY);
        self.for_each_outward_triangle(cell, |_, t| {
            let (a, b, e) = (t[0] - c, t[1] - c, t[2] - c);
            let xa = b.cross(&e);
            let det = a.dot(&xa);
            let (al, be, ga) = (
                d.dot(&xa) / det,
                d.dot(&e.cross(&a)) / det,
                d.dot(&a.cross(&b)) / det,
            );
            let m = al.min(be).min(ga);
            if m > best_min {
                best_min = m;
                best_sum = al + be + ga;
            }
        });
        best_sum
    }

    /// The cell containing `p`: gauge <= 1 + 1e-9; when several do, the one
    /// `p` lies deepest in, and points within 1e-9 of the boundary of all of
    /// them go to the lowest index (the rule of
    /// [`CellBins::locate`] on hexahedra).
    pub fn locate(&self, bins: &CellBins, p: &Vector3<f64>) -> Option<usize> {
        let mut best: Option<(usize, f64)> = None;
        bins.for_each_cell_containing_box(p, |c| {
            let g = self.gauge(c, p);
            if g > 1.0 + 1e-9 {
                return;
            }
            let m = if g > 1.0 - 1e-9 { 1.0 } else { g };
            let better = match best {
                None => true,
                Some((bc, bm)) => m < bm || (m == bm && c < bc),
            };
            if better {
                best = Some((c, m));
            }
        });
        best.map(|b| b.0)
    }

    /// OpenFOAM's cell centre and volume (pyramids from the mean of the face
    /// centres), the closedness check and the box of the cell's points.
    fn centre_volume_box(
        &self,
        cell: usize,
        face_areas: &[Vector3<f64>],
    ) -> Result<(Vector3<f64>, f64, Aabb), PolyCellsError> {
        let faces = &self.cell_faces[self.cell_start[cell]..self.cell_start[cell + 1]];
        if faces.len() < 4 {
            return Err(PolyCellsError::FewFaces {
                cell,
                n_faces: faces.len(),
            });
        }
        let mut est = Vector3::zeros();
        for cf in faces {
            est += self.face_centres[cf.face];
        }
        est /= faces.len() as f64;
        let (mut sum_vc, mut sum_v) = (Vector3::zeros(), 0.0);
        let (mut net, mut total) = (Vector3::zeros(), 0.0);
        let mut bounds = Aabb::EMPTY;
        for cf in faces {
            let (fc, fa) = (self.face_centres[cf.face], face_areas[cf.face]);
            let out = if cf.owned { fa } else { -fa };
            let pyr = out.dot(&(fc - est));
            sum_vc += pyr * (0.75 * fc + 0.25 * est);
            sum_v += pyr;
            net += out;
            total += fa.norm();
            for &p in self.points_of(cf.face) {
                bounds.grow(&self.points[p]);
            }
        }
        let residual = net.norm() / total;
        if residual.is_nan() || residual > 1e-8 {
            return Err(PolyCellsError::Open { cell, residual });
        }
        let centre = if sum_v.abs() > 1e-300 {
            sum_vc / sum_v
        } else {
            est
        };
        Ok((centre, sum_v / 3.0, bounds))
    }

    fn check_star_shaped(&self, cell: usize) -> Result<(), PolyCellsError> {
        let c = self.centres[cell];
        let cell_volume = self.volumes[cell];
        let mut bad = None;
        let (mut k, mut last_face) = (0usize, usize::MAX);
        self.for_each_outward_triangle(cell, |face, t| {
            if face != last_face {
                (k, last_face) = (0, face);
            }
            let volume = (t[0] - c).dot(&(t[1] - c).cross(&(t[2] - c))) / 6.0;
            if bad.is_none() && (volume.is_nan() || volume <= 0.0) {
                let p = self.points_of(face);
                let points = if p.len() == 3 {
                    [p[0], p[1]]
                } else {
                    [p[k], p[(k + 1) % p.len()]]
                };
                bad = Some(PolyCellsError::NotStarShaped {
                    cell,
                    face,
                    points,
                    volume,
                    cell_volume,
                });
            }
            k += 1;
        });
        bad.map_or(Ok(()), Err)
    }
}

/// OpenFOAM's face centre and area vector: a triangle's centroid and half
/// cross product; otherwise the area-weighted centroids of the triangles
/// from the point average to each edge.
fn face_centre_and_area(points: &[Vector3<f64>], f: &[usize]) -> (Vector3<f64>, Vector3<f64>) {
    let p = |i: usize| points[f[i]];
    let n = f.len();
    if n == 3 {
        return (
            (p(0) + p(1) + p(2)) / 3.0,
            0.5 * (p(1) - p(0)).cross(&(p(2) - p(0))),
        );
    }
    let mut mean = p(0);
    for i in 1..n {
        mean += p(i);
    }
    mean /= n as f64;
    let (mut sum_n, mut sum_a, mut sum_ac) = (Vector3::zeros(), 0.0, Vector3::zeros());
    for i in 0..n {
        let (a, b) = (p(i), p((i + 1) % n));
        let c = a + b + mean;
        let nv = (b - a).cross(&(mean - a));
        let area = nv.norm();
        sum_n += nv;
        sum_a += area;
        sum_ac += area * c;
    }
    if sum_a < 1e-300 {
        return (mean, Vector3::zeros());
    }
    (sum_ac / (3.0 * sum_a), 0.5 * sum_n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::HexMesh;

    /// Cells of a hex mesh through its faces (OpenFOAM's face order is not
    /// needed here: any owner/neighbour split with outward owner faces).
    fn cells_of_hex(m: &HexMesh) -> PolyCells {
        let topo = m.face_topology().unwrap();
        let mut faces = Vec::new();
        let (mut owner, mut neighbour) = (Vec::new(), Vec::new());
        for f in &topo.internal {
            faces.push(f.nodes.to_vec());
            owner.push(f.owner);
            neighbour.push(f.neighbour);
        }
        for &(c, lf) in &topo.boundary {
            faces.push(
                crate::mesh::HEX_FACES[lf as usize]
                    .map(|l| m.cells[c][l])
                    .to_vec(),
            );
            owner.push(c);
        }
        PolyCells::new(&m.points, &faces, &owner, &neighbour).unwrap()
    }

    /// On a jittered hex mesh (planar faces only on the boundary), the
    /// volumes are those of the trilinear hexes to round-off where the
    /// faces are planar and add up to the box volume exactly (the cells
    /// tile it), and the gauge is < 1 at the centres, 1 on faces.
    #[test]
    fn volumes_and_gauge_on_hexahedra() {
        let mut m = HexMesh::structured_box([3, 3, 2], [0.0; 3], [3.0, 3.0, 2.0]);
        let c = cells_of_hex(&m);
        for k in 0..m.n_cells() {
            assert!((c.volumes()[k] - 1.0).abs() < 1e-14, "{}", c.volumes()[k]);
            assert!(c.gauge(k, &c.centre(k)) < 1e-15);
        }
        // The shared face of cells 0 and 1 is x = 1: gauge 1 from both.
        let p = Vector3::new(1.0, 0.3, 0.7);
        for k in [0, 1] {
            assert!((c.gauge(k, &p) - 1.0).abs() < 1e-14, "{}", c.gauge(k, &p));
        }
        assert!((c.gauge(0, &Vector3::new(0.75, 0.5, 0.5)) - 0.5).abs() < 1e-14);
        assert!(c.gauge(2, &p) > 1.5);

        m.points[m.cells[4][6]].x += 0.2;
        m.points[m.cells[4][6]].z -= 0.15;
        let c = cells_of_hex(&m);
        let total: f64 = c.volumes().iter().sum();
        assert!((total - 18.0).abs() < 1e-13, "{total}");
        let bins = c.bins(BinParams::default()).unwrap();
        // Points on a lattice: each is in exactly one cell (off faces).
        let mut s = 3u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64) / ((1u64 << 53) as f64)
        };
        for _ in 0..300 {
            let p = Vector3::new(3.0 * rnd(), 3.0 * rnd(), 2.0 * rnd());
            let inside: Vec<usize> = (0..c.n_cells()).filter(|&k| c.gauge(k, &p) < 1.0).collect();
            assert_eq!(inside.len(), 1, "{p:?}: {inside:?}");
            assert_eq!(c.locate(&bins, &p), Some(inside[0]));
        }
        assert_eq!(c.locate(&bins, &Vector3::new(3.1, 1.0, 1.0)), None);
    }

    /// A cell that is not star-shaped from its centre is refused by name
    /// (a U-shaped prism, whose centroid lies in the gap between its arms);
    /// an open cell too.
    #[test]
    fn refuses_open_and_non_star_shaped_cells() {
        let m = HexMesh::structured_box([1, 1, 1], [0.0; 3], [1.0; 3]);
        let topo = m.face_topology().unwrap();
        let faces: Vec<Vec<usize>> = topo
            .boundary
            .iter()
            .map(|&(c, lf)| {
                crate::mesh::HEX_FACES[lf as usize]
                    .map(|l| m.cells[c][l])
                    .to_vec()
            })
            .collect();
        assert!(PolyCells::new(&m.points, &faces, &[0; 6], &[]).is_ok());
        assert!(matches!(
            PolyCells::new(&m.points, &faces[..5], &[0; 5], &[]),
            Err(PolyCellsError::Open { cell: 0, .. })
        ));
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
        let pts: Vec<Point3<f64>> = [0.0, 1.0]
            .iter()
            .flat_map(|&z| u.iter().map(move |&(x, y)| Point3::new(x, y, z)))
            .collect();
        let mut faces = vec![(0..8).rev().collect::<Vec<usize>>(), (8..16).collect()];
        for i in 0..8 {
            let j = (i + 1) % 8;
            faces.push(vec![i, j, j + 8, i + 8]);
        }
        let e = PolyCells::new(&pts, &faces, &[0; 10], &[]).unwrap_err();
        assert!(
            matches!(e, PolyCellsError::NotStarShaped { cell: 0, .. }),
            "{e}"
        );
        assert!(
            e.to_string().starts_with("cell 0 is not star-shaped"),
            "{e}"
        );
    }
}
