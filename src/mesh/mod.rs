//! The native hexahedral mesh: points, 8-node cells, named boundary patches.
//! ([`poly`] holds OpenFOAM's polyhedral cells for the coupling geometry of
//! the OpenFOAM path.)
//!
//! Invariants: cells use OpenFOAM's/VTK's hex ordering (nodes 0-3 the bottom
//! face counter-clockwise seen from above, 4-7 the top face above them), and
//! every cell has positive volume. Boundary faces list their nodes so that
//! the right-hand normal points out of the domain (OpenFOAM convention).
//! Local coordinates of a hex are xi in [-1, 1]^3, node k at
//! [`HEX_NODE_XI`]`[k]`.

pub mod topology;

use nalgebra::Point3;

pub mod locate;
pub mod poly;
pub mod trilinear;

/// Local coordinates of the 8 hex nodes (OpenFOAM/VTK order).
pub const HEX_NODE_XI: [[f64; 3]; 8] = [
    [-1.0, -1.0, -1.0],
    [1.0, -1.0, -1.0],
    [1.0, 1.0, -1.0],
    [-1.0, 1.0, -1.0],
    [-1.0, -1.0, 1.0],
    [1.0, -1.0, 1.0],
    [1.0, 1.0, 1.0],
    [-1.0, 1.0, 1.0],
];

/// Local node indices of the 6 hex faces, ordered so the right-hand normal
/// points out of the cell: xi0 = -1, xi0 = +1, xi1 = -1, xi1 = +1, xi2 = -1,
/// xi2 = +1 (the order of OpenFOAM's hex model faces).
pub const HEX_FACES: [[usize; 4]; 6] = [
    [0, 4, 7, 3],
    [1, 2, 6, 5],
    [0, 1, 5, 4],
    [3, 7, 6, 2],
    [0, 3, 2, 1],
    [4, 5, 6, 7],
];

/// Trilinear shape functions of the 8-node hex at local coordinates `xi`.
#[inline]
pub fn hex8_shape(xi: [f64; 3]) -> [f64; 8] {
    let mut n = [0.0; 8];
    for (k, x) in HEX_NODE_XI.iter().enumerate() {
        n[k] = 0.125 * (1.0 + x[0] * xi[0]) * (1.0 + x[1] * xi[1]) * (1.0 + x[2] * xi[2]);
    }
    n
}

/// Derivatives dN_k/dxi_j of the trilinear shape functions at `xi`.
#[inline]
pub fn hex8_shape_deriv(xi: [f64; 3]) -> [[f64; 3]; 8] {
    let mut d = [[0.0; 3]; 8];
    for (k, x) in HEX_NODE_XI.iter().enumerate() {
        let f = [1.0 + x[0] * xi[0], 1.0 + x[1] * xi[1], 1.0 + x[2] * xi[2]];
        d[k] = [0.125 * x[0] * f[1] * f[2], 0.125 * f[0] * x[1] * f[2], 0.125 * f[0] * f[1] * x[2]];
    }
    d
}

/// A boundary face: the cell it belongs to, which of the cell's 6 faces it
/// is ([`HEX_FACES`] index), and its 4 global nodes, outward normal.
#[derive(Clone, Debug, PartialEq)]
pub struct BoundaryFace {
    pub cell: usize,
    pub local_face: u8,
    pub nodes: [usize; 4],
}

/// A named boundary patch, with the OpenFOAM patch type from the mesh
/// (`patch`, `wall`, `symmetryPlane`, `empty`, ...).
#[derive(Clone, Debug, PartialEq)]
pub struct Patch {
    pub name: String,
    pub kind: String,
    pub faces: Vec<BoundaryFace>,
}

/// An unstructured mesh of trilinear hexahedra.
#[derive(Clone, Debug, Default)]
pub struct HexMesh {
    pub points: Vec<Point3<f64>>,
    pub cells: Vec<[usize; 8]>,
    pub patches: Vec<Patch>,
}

impl HexMesh {
    /// An `nx x ny x nz` box `[lo, hi]` with uniform spacing and six patches
    /// named `xmin, xmax, ymin, ymax, zmin, zmax` (kind `patch`).
    /// Point index: `i + (nx+1) * (j + (ny+1) * k)`; cell index likewise.
    pub fn structured_box(n: [usize; 3], lo: [f64; 3], hi: [f64; 3]) -> HexMesh {
        let [nx, ny, nz] = n;
        assert!(nx > 0 && ny > 0 && nz > 0, "structured_box needs at least one cell per direction");
        let pid = |i: usize, j: usize, k: usize| i + (nx + 1) * (j + (ny + 1) * k);
        let mut points = Vec::with_capacity((nx + 1) * (ny + 1) * (nz + 1));
        for k in 0..=nz {
            for j in 0..=ny {
                for i in 0..=nx {
                    let t = [i as f64 / nx as f64, j as f64 / ny as f64, k as f64 / nz as f64];
                    points.push(Point3::new(
                        lo[0] + t[0] * (hi[0] - lo[0]),
                        lo[1] + t[1] * (hi[1] - lo[1]),
                        lo[2] + t[2] * (hi[2] - lo[2]),
                    ));
                }
            }
        }
        let cid = |i: usize, j: usize, k: usize| i + nx * (j + ny * k);
        let mut cells = Vec::with_capacity(nx * ny * nz);
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    cells.push([
                        pid(i, j, k),
                        pid(i + 1, j, k),
                        pid(i + 1, j + 1, k),
                        pid(i, j + 1, k),
                        pid(i, j, k + 1),
                        pid(i + 1, j, k + 1),
                        pid(i + 1, j + 1, k + 1),
                        pid(i, j + 1, k + 1),
                    ]);
                }
            }
        }
        let mut patches = Vec::new();
        let names = ["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"];
        for (lf, name) in names.iter().enumerate() {
            let dir = lf / 2;
            let at_max = lf % 2 == 1;
            let mut faces = Vec::new();
            for k in 0..nz {
                for j in 0..ny {
                    for i in 0..nx {
                        let idx = [i, j, k];
                        let on = if at_max { idx[dir] == n[dir] - 1 } else { idx[dir] == 0 };
                        if !on {
                            continue;
                        }
                        let c = cid(i, j, k);
                        let nodes = HEX_FACES[lf].map(|l| cells[c][l]);
                        faces.push(BoundaryFace { cell: c, local_face: lf as u8, nodes });
                    }
                }
            }
            patches.push(Patch { name: name.to_string(), kind: "patch".into(), faces });
        }
        HexMesh { points, cells, patches }
    }

    pub fn n_cells(&self) -> usize {
        self.cells.len()
    }

    pub fn n_points(&self) -> usize {
        self.points.len()
    }

    /// The patch with this name, if any.
    pub fn patch(&self, name: &str) -> Option<&Patch> {
        self.patches.iter().find(|p| p.name == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shape_functions_partition_unity_and_derivatives() {
        let xi = [0.3, -0.7, 0.1];
        let n = hex8_shape(xi);
        assert!((n.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        let d = hex8_shape_deriv(xi);
        let h = 1e-6;
        for j in 0..3 {
            let mut xp = xi;
            let mut xm = xi;
            xp[j] += h;
            xm[j] -= h;
            let (np, nm) = (hex8_shape(xp), hex8_shape(xm));
            for k in 0..8 {
                assert!(((np[k] - nm[k]) / (2.0 * h) - d[k][j]).abs() < 1e-9);
            }
        }
        for (k, x) in HEX_NODE_XI.iter().enumerate() {
            let n = hex8_shape(*x);
            for (l, v) in n.iter().enumerate() {
                assert_eq!(*v, if k == l { 1.0 } else { 0.0 });
            }
        }
    }

    #[test]
    fn structured_box_counts() {
        let m = HexMesh::structured_box([3, 2, 4], [0.0; 3], [3.0, 1.0, 1.0]);
        assert_eq!(m.n_cells(), 24);
        assert_eq!(m.n_points(), 4 * 3 * 5);
        assert_eq!(m.patch("xmin").unwrap().faces.len(), 8);
        assert_eq!(m.patch("zmax").unwrap().faces.len(), 6);
    }

    #[test]
    fn boundary_faces_point_outward() {
        let m = HexMesh::structured_box([2, 2, 2], [0.0; 3], [1.0; 3]);
        let c = nalgebra::Point3::new(0.5, 0.5, 0.5);
        for p in &m.patches {
            for f in &p.faces {
                let x = f.nodes.map(|n| m.points[n]);
                let normal = (x[2] - x[0]).cross(&(x[3] - x[1]));
                let centre = nalgebra::center(&x[0], &x[2]);
                assert!(normal.dot(&(centre - c)) > 0.0, "patch {} face {:?}", p.name, f);
            }
        }
    }
}
