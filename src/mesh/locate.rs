//! Point location and box queries on a hex mesh (and box queries on any
//! cells given by their bounding boxes, [`CellBins::from_cell_boxes`]): a
//! uniform grid of bins over the cells' axis-aligned bounding boxes.
//!
//! Every cell is registered in each bin its (slightly inflated) bounding box
//! overlaps, in one compressed (CSR) array built in two passes, O(n) in the
//! number of cells. A trilinear hex lies in the convex hull of its nodes, so
//! the node bounding box is a true bound of the cell. Queries visit the bins
//! a point or box touches; a box query reports each cell once without
//! sorting: a cell is reported only from the bin that holds the low corner of
//! its overlap with the query box.

use nalgebra::Vector3;
use rayon::prelude::*;
use thiserror::Error;

use super::trilinear::{xi_max_norm, Inverse, InverseParams, Trilinear};
use super::HexMesh;

/// An axis-aligned box `[lo, hi]` (closed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
}

impl Aabb {
    /// The empty box (grows from the first point added).
    pub const EMPTY: Aabb = Aabb {
        lo: [f64::INFINITY; 3],
        hi: [f64::NEG_INFINITY; 3],
    };

    pub fn from_points<'a>(pts: impl IntoIterator<Item = &'a Vector3<f64>>) -> Aabb {
        let mut b = Aabb::EMPTY;
        for p in pts {
            b.grow(p);
        }
        b
    }

    #[inline]
    pub fn grow(&mut self, p: &Vector3<f64>) {
        for d in 0..3 {
            self.lo[d] = self.lo[d].min(p[d]);
            self.hi[d] = self.hi[d].max(p[d]);
        }
    }

    /// The box grown by `d` on every side.
    #[inline]
    pub fn inflated(&self, d: f64) -> Aabb {
        Aabb {
            lo: self.lo.map(|v| v - d),
            hi: self.hi.map(|v| v + d),
        }
    }

    #[inline]
    pub fn overlaps(&self, o: &Aabb) -> bool {
        (0..3).all(|d| self.lo[d] <= o.hi[d] && o.lo[d] <= self.hi[d])
    }

    #[inline]
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|d| self.lo[d] <= p[d] && p[d] <= self.hi[d])
    }

    /// Edge lengths (negative for the empty box).
    #[inline]
    pub fn extent(&self) -> [f64; 3] {
        [
            self.hi[0] - self.lo[0],
            self.hi[1] - self.lo[1],
            self.hi[2] - self.lo[2],
        ]
    }

    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb {
            lo: [
                self.lo[0].min(o.lo[0]),
                self.lo[1].min(o.lo[1]),
                self.lo[2].min(o.lo[2]),
            ],
            hi: [
                self.hi[0].max(o.hi[0]),
                self.hi[1].max(o.hi[1]),
                self.hi[2].max(o.hi[2]),
            ],
        }
    }

    pub fn is_finite(&self) -> bool {
        self.lo.iter().chain(self.hi.iter()).all(|v| v.is_finite())
    }
}

/// What can be wrong with a mesh handed to [`CellBins::new`].
#[derive(Debug, Error, PartialEq)]
pub enum LocateError {
    #[error("the mesh has no cells")]
    EmptyMesh,
    #[error("cell {cell} refers to node {node}, but the mesh has {n_points} points")]
    NodeOutOfRange {
        cell: usize,
        node: usize,
        n_points: usize,
    },
    #[error("cell {cell} has a non-finite node coordinate")]
    NonFinite { cell: usize },
    #[error("the mesh has {n_cells} cells; bins index cells with u32")]
    TooManyCells { n_cells: usize },
}

/// Parameters of [`CellBins`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BinParams {
    /// Bin edge as a multiple of the mean cell bounding-box edge. Default 1.
    pub bin_factor: f64,
    /// Upper bound on the number of bins per cell (memory cap); the bins
    /// are enlarged when the mesh's bounding box is sparsely filled.
    /// Default 4.
    pub max_bins_per_cell: f64,
    /// Cell boxes are inflated by this fraction of their diagonal so points
    /// on faces are found from both sides despite round-off. Default 1e-9.
    pub box_inflation: f64,
    /// Newton parameters of the point inversion used by [`CellBins::locate`].
    pub inverse: InverseParams,
}

impl Default for BinParams {
    fn default() -> Self {
        BinParams {
            bin_factor: 1.0,
            max_bins_per_cell: 4.0,
            box_inflation: 1e-9,
            inverse: InverseParams::default(),
        }
    }
}

/// Uniform bins over the cell bounding boxes of one mesh. Holds no
/// reference to the mesh: pass the same mesh to the queries that need it.
#[derive(Clone, Debug)]
pub struct CellBins {
    origin: [f64; 3],
    inv_bin: [f64; 3],
    dims: [usize; 3],
    /// CSR: cells of bin b are `items[offsets[b]..offsets[b + 1]]`.
    offsets: Vec<u32>,
    items: Vec<u32>,
    boxes: Vec<Aabb>,
    bounds: Aabb,
    mean_edge: f64,
    params: BinParams,
}

impl CellBins {
    /// Bins with default parameters.
    pub fn new(mesh: &HexMesh) -> Result<CellBins, LocateError> {
        CellBins::with_params(mesh, BinParams::default())
    }

    pub fn with_params(mesh: &HexMesh, params: BinParams) -> Result<CellBins, LocateError> {
        let n = mesh.cells.len();
        if n == 0 {
            return Err(LocateError::EmptyMesh);
        }
        if n >= u32::MAX as usize {
            return Err(LocateError::TooManyCells { n_cells: n });
        }
        let np = mesh.points.len();
        let boxes: Vec<Aabb> = mesh
            .cells
            .par_iter()
            .enumerate()
            .map(|(cell, nodes)| {
                let mut b = Aabb::EMPTY;
                for &node in nodes {
                    let p = mesh.points.get(node).ok_or(LocateError::NodeOutOfRange {
                        cell,
                        node,
                        n_points: np,
                    })?;
                    if !p.coords.iter().all(|v| v.is_finite()) {
                        return Err(LocateError::NonFinite { cell });
                    }
                    b.grow(&p.coords);
                }
                Ok(b)
            })
            .collect::<Result<_, _>>()?;
        CellBins::from_cell_boxes(boxes, params)
    }

    /// Bins over given cell bounding boxes (true bounds of the cells, e.g.
    /// of polyhedra, see [`crate::mesh::poly`]); each is inflated by
    /// [`BinParams::box_inflation`] here, as for hexahedra.
    pub fn from_cell_boxes(
        mut boxes: Vec<Aabb>,
        params: BinParams,
    ) -> Result<CellBins, LocateError> {
        let n = boxes.len();
        if n == 0 {
            return Err(LocateError::EmptyMesh);
        }
        if n >= u32::MAX as usize {
            return Err(LocateError::TooManyCells { n_cells: n });
        }
        for (cell, b) in boxes.iter_mut().enumerate() {
            if !b.is_finite() {
                return Err(LocateError::NonFinite { cell });
            }
            let e = b.extent();
            let diag = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
            *b = b.inflated(params.box_inflation * diag);
        }
        let bounds = boxes.iter().fold(Aabb::EMPTY, |a, b| a.union(b));
        let mean_edge = boxes
            .iter()
            .map(|b| b.extent().iter().sum::<f64>())
            .sum::<f64>()
            / (3.0 * n as f64);
        let ext = bounds.extent();
        let mut bin = (params.bin_factor * mean_edge).max(1e-300);
        let count = |bin: f64| ext.map(|e| ((e / bin).ceil() as usize).max(1));
        let mut dims = count(bin);
        let cap = (params.max_bins_per_cell * n as f64).max(1.0);
        while (dims[0] as f64) * (dims[1] as f64) * (dims[2] as f64) > cap {
            bin *= 1.25;
            dims = count(bin);
        }
        let inv_bin = [0, 1, 2].map(|d| dims[d] as f64 / ext[d].max(1e-300));
        let mut bins = CellBins {
            origin: bounds.lo,
            inv_bin,
            dims,
            offsets: Vec::new(),
            items: Vec::new(),
            boxes,
            bounds,
            mean_edge,
            params,
        };
        let n_bins = dims[0] * dims[1] * dims[2];
        let mut counts = vec![0u32; n_bins + 1];
        for b in &bins.boxes {
            let (lo, hi) = (bins.bin_of(&b.lo), bins.bin_of(&b.hi));
            for k in lo[2]..=hi[2] {
                for j in lo[1]..=hi[1] {
                    for i in lo[0]..=hi[0] {
                        counts[bins.flat(i, j, k) + 1] += 1;
                    }
                }
            }
        }
        for b in 0..n_bins {
            counts[b + 1] += counts[b];
        }
        let mut fill = counts.clone();
        let mut items = vec![0u32; counts[n_bins] as usize];
        for (c, b) in bins.boxes.iter().enumerate() {
            let (lo, hi) = (bins.bin_of(&b.lo), bins.bin_of(&b.hi));
            for k in lo[2]..=hi[2] {
                for j in lo[1]..=hi[1] {
                    for i in lo[0]..=hi[0] {
                        let f = &mut fill[bins.flat(i, j, k)];
                        items[*f as usize] = c as u32;
                        *f += 1;
                    }
                }
            }
        }
        bins.offsets = counts;
        bins.items = items;
        Ok(bins)
    }

    #[inline]
    fn bin_of(&self, p: &[f64; 3]) -> [usize; 3] {
        [0, 1, 2].map(|d| {
            let t = ((p[d] - self.origin[d]) * self.inv_bin[d]).floor();
            if t <= 0.0 {
                0
            } else {
                (t as usize).min(self.dims[d] - 1)
            }
        })
    }

    #[inline]
    fn flat(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    #[inline]
    fn bin_cells(&self, b: usize) -> &[u32] {
        &self.items[self.offsets[b] as usize..self.offsets[b + 1] as usize]
    }

    pub fn n_cells(&self) -> usize {
        self.boxes.len()
    }

    /// The (inflated) bounding box of a cell.
    #[inline]
    pub fn cell_box(&self, cell: usize) -> &Aabb {
        &self.boxes[cell]
    }

    /// The bounding box of the whole mesh.
    pub fn bounds(&self) -> &Aabb {
        &self.bounds
    }

    /// The mean edge of the cells' bounding boxes: a mesh length scale.
    pub fn mean_cell_edge(&self) -> f64 {
        self.mean_edge
    }

    pub fn params(&self) -> &BinParams {
        &self.params
    }

    /// Bins per direction.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Calls `f` once for every cell whose bounding box overlaps `q`.
    pub fn for_each_cell_overlapping(&self, q: &Aabb, mut f: impl FnMut(usize)) {
        if !q.overlaps(&self.bounds) {
            return;
        }
        let (lo, hi) = (self.bin_of(&q.lo), self.bin_of(&q.hi));
        for k in lo[2]..=hi[2] {
            for j in lo[1]..=hi[1] {
                for i in lo[0]..=hi[0] {
                    for &c in self.bin_cells(self.flat(i, j, k)) {
                        let b = &self.boxes[c as usize];
                        if !b.overlaps(q) {
                            continue;
                        }
                        // Report from one bin only: the one holding the low
                        // corner of the overlap of the two boxes.
                        let s = [
                            b.lo[0].max(q.lo[0]),
                            b.lo[1].max(q.lo[1]),
                            b.lo[2].max(q.lo[2]),
                        ];
                        if self.bin_of(&s) == [i, j, k] {
                            f(c as usize);
                        }
                    }
                }
            }
        }
    }

    /// The cells whose bounding boxes overlap `q`, ascending.
    pub fn cells_overlapping(&self, q: &Aabb) -> Vec<usize> {
        let mut v = Vec::new();
        self.for_each_cell_overlapping(q, |c| v.push(c));
        v.sort_unstable();
        v
    }

    /// Calls `f(cell)` for every cell whose bounding box contains `p`.
    pub fn for_each_cell_containing_box(&self, p: &Vector3<f64>, mut f: impl FnMut(usize)) {
        let q = [p[0], p[1], p[2]];
        if !self.bounds.contains(p) {
            return;
        }
        let b = self.bin_of(&q);
        for &c in self.bin_cells(self.flat(b[0], b[1], b[2])) {
            if self.boxes[c as usize].contains(p) {
                f(c as usize);
            }
        }
    }

    /// The cell containing `p` and the local coordinates of `p` in it.
    /// When several cells contain `p` (within the inside tolerance), the one
    /// `p` lies deepest in (smallest max |xi|) wins; points within 1e-9 of
    /// the boundary of all of them (on a shared face, edge or node) go to
    /// the lowest index, so neither round-off nor the order of the bins
    /// decides.
    pub fn locate(&self, mesh: &HexMesh, p: &Vector3<f64>) -> Option<(usize, [f64; 3])> {
        let mut best: Option<(usize, [f64; 3], f64)> = None;
        self.for_each_cell_containing_box(p, |c| {
            if let Inverse::Inside { xi } =
                Trilinear::of_cell(mesh, c).inverse(p, &self.params.inverse)
            {
                // Within 1e-9 of the boundary counts as on it: round-off must
                // not pick the cell.
                let d = xi_max_norm(xi);
                let m = if d > 1.0 - 1e-9 { 1.0 } else { d };
                let better = match best {
                    None => true,
                    Some((bc, _, bm)) => m < bm || (m == bm && c < bc),
                };
                if better {
                    best = Some((c, xi, m));
                }
            }
        });
        best.map(|(c, xi, _)| (c, xi))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_meshes() {
        assert_eq!(
            CellBins::new(&HexMesh::default()).unwrap_err(),
            LocateError::EmptyMesh
        );
        let mut m = HexMesh::structured_box([1, 1, 1], [0.0; 3], [1.0; 3]);
        m.cells[0][3] = 99;
        assert_eq!(
            CellBins::new(&m).unwrap_err(),
            LocateError::NodeOutOfRange {
                cell: 0,
                node: 99,
                n_points: 8
            }
        );
        let mut m = HexMesh::structured_box([1, 1, 1], [0.0; 3], [1.0; 3]);
        m.points[2].x = f64::NAN;
        assert_eq!(
            CellBins::new(&m).unwrap_err(),
            LocateError::NonFinite { cell: 0 }
        );
    }

    #[test]
    fn locate_in_structured_box() {
        let n = [7, 5, 3];
        let m = HexMesh::structured_box(n, [0.0; 3], [7.0, 5.0, 3.0]);
        let bins = CellBins::new(&m).unwrap();
        let cid = |i: usize, j: usize, k: usize| i + 7 * (j + 5 * k);
        let p = Vector3::new(3.25, 4.5, 0.75);
        let (c, xi) = bins.locate(&m, &p).unwrap();
        assert_eq!(c, cid(3, 4, 0));
        assert!((xi[0] + 0.5).abs() < 1e-12 && xi[1].abs() < 1e-12 && (xi[2] - 0.5).abs() < 1e-12);
        assert!(bins.locate(&m, &Vector3::new(-0.1, 1.0, 1.0)).is_none());
        assert!(bins
            .locate(&m, &Vector3::new(7.0 + 1e-6, 1.0, 1.0))
            .is_none());
        // A node shared by 8 cells goes to the lowest index.
        let (c, _) = bins.locate(&m, &Vector3::new(2.0, 3.0, 1.0)).unwrap();
        assert_eq!(c, cid(1, 2, 0));
        // The domain's corner and faces are inside.
        assert_eq!(
            bins.locate(&m, &Vector3::new(7.0, 5.0, 3.0)).unwrap().0,
            m.n_cells() - 1
        );
    }

    #[test]
    fn box_query_reports_each_cell_once_and_matches_brute_force() {
        let m = HexMesh::structured_box([9, 4, 6], [-1.0, 0.0, 0.0], [2.0, 1.0, 3.0]);
        let bins = CellBins::new(&m).unwrap();
        let queries = [
            Aabb {
                lo: [0.1, 0.2, 0.3],
                hi: [0.9, 0.6, 2.2],
            },
            Aabb {
                lo: [-5.0, -5.0, -5.0],
                hi: [5.0, 5.0, 5.0],
            },
            Aabb {
                lo: [0.0, 0.25, 1.0],
                hi: [0.0, 0.25, 1.0],
            },
            Aabb {
                lo: [3.0, 0.0, 0.0],
                hi: [4.0, 1.0, 1.0],
            },
        ];
        for q in queries {
            let mut seen = Vec::new();
            bins.for_each_cell_overlapping(&q, |c| seen.push(c));
            let n_seen = seen.len();
            seen.sort_unstable();
            seen.dedup();
            assert_eq!(seen.len(), n_seen, "a cell was reported twice for {q:?}");
            let brute: Vec<usize> = (0..m.n_cells())
                .filter(|&c| bins.cell_box(c).overlaps(&q))
                .collect();
            assert_eq!(seen, brute, "{q:?}");
            assert_eq!(bins.cells_overlapping(&q), brute);
        }
    }

    #[test]
    fn locate_matches_brute_force_on_a_jittered_mesh() {
        let mut m = HexMesh::structured_box([6, 6, 6], [0.0; 3], [1.0; 3]);
        let mut s = 1u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64) / ((1u64 << 53) as f64)
        };
        let h = 1.0 / 6.0;
        for p in m.points.iter_mut() {
            let interior = (0..3).all(|d| p[d] > 1e-9 && p[d] < 1.0 - 1e-9);
            if interior {
                for d in 0..3 {
                    p[d] += 0.25 * h * (2.0 * rnd() - 1.0);
                }
            }
        }
        let bins = CellBins::new(&m).unwrap();
        let params = InverseParams::default();
        for _ in 0..500 {
            let p = Vector3::new(rnd(), rnd(), rnd());
            let (c, xi) = bins
                .locate(&m, &p)
                .expect("every point of the unit cube is in the mesh");
            let t = Trilinear::of_cell(&m, c);
            assert!((t.map(xi) - p).norm() < 1e-11);
            let n_inside = (0..m.n_cells())
                .filter(|&k| Trilinear::of_cell(&m, k).inverse(&p, &params).is_inside())
                .count();
            assert!(n_inside >= 1);
        }
    }
}
