//! fbi's blockMesh against OpenFOAM's: how a mesh fbi built from a
//! blockMeshDict differs from the polyMesh OpenFOAM's `blockMesh` wrote
//! from the same dictionary (`tests/mesh_blockmesh.rs`, `fbi bench
//! blockmesh-tutorials`).
//!
//! In order: cell and point counts, patches (name, type, face count), the
//! point sets order-free (largest distance to the nearest point, both
//! ways), the points index by index, then the face lists of the polyMesh
//! fbi would write (faces, owner, neighbour) and the cell zones. Points
//! are compared to a tolerance relative to the bounding-box diagonal, as
//! blockMesh writes them in decimal (`writePrecision 17` makes that exact).

use std::collections::HashMap;

use nalgebra::Point3;

use super::BlockMeshSpec;
use crate::foam::polymesh::PolyMesh;
use crate::mesh::HexMesh;

/// (name, type, faces) of each patch.
pub type PatchList = Vec<(String, String, usize)>;

/// What was compared; [`MeshComparison::differences`] judges it.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MeshComparison {
    /// (fbi, blockMesh)
    pub cells: (usize, usize),
    pub points: (usize, usize),
    /// (name, type, faces) of each patch, fbi's and blockMesh's.
    pub patches: (PatchList, PatchList),
    /// Largest distance from a point of either mesh to the nearest point of
    /// the other.
    pub nearest_distance: f64,
    /// Largest distance between points of the same index (None when the
    /// counts differ).
    pub indexwise_distance: Option<f64>,
    /// Bounding-box diagonal of blockMesh's points.
    pub diagonal: f64,
    pub faces_equal: bool,
    pub owner_equal: bool,
    pub neighbour_equal: bool,
    pub cell_zones_equal: bool,
}

impl MeshComparison {
    /// Compares fbi's `mesh` (built from `spec`) with `foam`, blockMesh's.
    /// Err when fbi's mesh cannot be turned into a polyMesh.
    pub fn new(
        spec: &BlockMeshSpec,
        mesh: &HexMesh,
        foam: &PolyMesh,
    ) -> Result<Self, crate::foam::polymesh::PolyMeshError> {
        let patches = |v: Vec<(&str, &str, usize)>| -> PatchList {
            v.into_iter()
                .map(|(a, b, n)| (a.to_string(), b.to_string(), n))
                .collect()
        };
        let ours = patches(
            mesh.patches
                .iter()
                .map(|p| (p.name.as_str(), p.kind.as_str(), p.faces.len()))
                .collect(),
        );
        let theirs = patches(
            foam.boundary
                .iter()
                .map(|p| (p.name.as_str(), p.kind.as_str(), p.n_faces))
                .collect(),
        );
        let nearest = if mesh.points.is_empty() || foam.points.is_empty() {
            f64::INFINITY
        } else {
            nearest_max_distance(&mesh.points, &foam.points)
                .max(nearest_max_distance(&foam.points, &mesh.points))
        };
        let indexwise = (mesh.points.len() == foam.points.len()).then(|| {
            mesh.points
                .iter()
                .zip(&foam.points)
                .map(|(a, b)| (a - b).norm())
                .fold(0.0, f64::max)
        });
        let poly = PolyMesh::from_hex(mesh)?;
        Ok(MeshComparison {
            cells: (mesh.n_cells(), foam.n_cells()),
            points: (mesh.n_points(), foam.points.len()),
            patches: (ours, theirs),
            nearest_distance: nearest,
            indexwise_distance: indexwise,
            diagonal: bbox_diagonal(&foam.points),
            faces_equal: poly.faces == foam.faces,
            owner_equal: poly.owner == foam.owner,
            neighbour_equal: poly.neighbour == foam.neighbour,
            cell_zones_equal: spec.cell_zones() == foam.cell_zones,
        })
    }

    /// What differs, in the order of the module doc; empty when the meshes
    /// are the same (points within `rel_tol` times the diagonal).
    pub fn differences(&self, rel_tol: f64) -> Vec<String> {
        let tol = rel_tol * self.diagonal;
        let mut d = Vec::new();
        if self.cells.0 != self.cells.1 {
            d.push(format!(
                "cells: {} (fbi) vs {} (blockMesh)",
                self.cells.0, self.cells.1
            ));
        }
        if self.points.0 != self.points.1 {
            d.push(format!(
                "points: {} (fbi) vs {} (blockMesh)",
                self.points.0, self.points.1
            ));
        }
        if self.patches.0 != self.patches.1 {
            let show = |v: &[(String, String, usize)]| {
                v.iter()
                    .map(|(n, k, f)| format!("{n} {k} {f}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            d.push(format!(
                "patches: [{}] (fbi) vs [{}] (blockMesh)",
                show(&self.patches.0),
                show(&self.patches.1)
            ));
        }
        // NaN never passes.
        let within = |x: f64| x <= tol;
        if !within(self.nearest_distance) {
            d.push(format!(
                "point sets differ by {:e} (diagonal {:e})",
                self.nearest_distance, self.diagonal
            ));
        } else if let Some(i) = self.indexwise_distance.filter(|i| !within(*i)) {
            d.push(format!("point order differs ({i:e})"));
        }
        for (ok, what) in [
            (self.faces_equal, "faces"),
            (self.owner_equal, "owner"),
            (self.neighbour_equal, "neighbour"),
            (self.cell_zones_equal, "cell zones"),
        ] {
            if !ok {
                d.push(format!("{what} differ"));
            }
        }
        d
    }
}

/// The diagonal of the points' bounding box (0 for no points).
pub fn bbox_diagonal(p: &[Point3<f64>]) -> f64 {
    let Some(first) = p.first() else { return 0.0 };
    let (lo, hi) = p
        .iter()
        .fold((*first, *first), |(lo, hi), q| (lo.inf(q), hi.sup(q)));
    (hi - lo).norm()
}

/// Largest distance from a point of `a` to its nearest point in `b`
/// (uniform bins of `b`'s bounding box, so it does not rely on point
/// order). `b` must not be empty.
pub fn nearest_max_distance(a: &[Point3<f64>], b: &[Point3<f64>]) -> f64 {
    let (lo, hi) = b
        .iter()
        .fold((b[0], b[0]), |(lo, hi), q| (lo.inf(q), hi.sup(q)));
    let n = (b.len() as f64).cbrt().ceil().max(1.0) as usize;
    let size = (hi - lo).map(|s| s.max(1e-300) / n as f64);
    let bin = |p: &Point3<f64>| -> [i64; 3] {
        [0, 1, 2].map(|d| (((p[d] - lo[d]) / size[d]).floor() as i64).clamp(0, n as i64 - 1))
    };
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, p) in b.iter().enumerate() {
        grid.entry(bin(p)).or_default().push(i);
    }
    let mut worst: f64 = 0.0;
    for p in a {
        let c = bin(p);
        let mut best = f64::INFINITY;
        let mut r = 1;
        loop {
            for dx in -r..=r {
                for dy in -r..=r {
                    for dz in -r..=r {
                        if let Some(v) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                            for &i in v {
                                best = best.min((p - b[i]).norm());
                            }
                        }
                    }
                }
            }
            // A hit within r-1 bins of spacing is the nearest for sure.
            if best <= (r as f64 - 1.0) * size.min() && best.is_finite() || r as usize > n {
                break;
            }
            r += 1;
        }
        worst = worst.max(best);
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_distance_ignores_order_and_sees_a_moved_point() {
        let a: Vec<Point3<f64>> = (0..27)
            .map(|k| Point3::new((k % 3) as f64, (k / 3 % 3) as f64, (k / 9) as f64))
            .collect();
        let mut b = a.clone();
        b.reverse();
        assert_eq!(nearest_max_distance(&a, &b), 0.0);
        b[5].x += 0.25;
        assert!((nearest_max_distance(&b, &a) - 0.25).abs() < 1e-15);
        assert!((bbox_diagonal(&a) - 12f64.sqrt()).abs() < 1e-15);
    }
}
