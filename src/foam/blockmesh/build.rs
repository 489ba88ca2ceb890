//! [`BlockMeshSpec`] -> [`HexMesh`]: block points, point merging on shared
//! block faces, cells, patches (OpenFOAM v1912 `blockDescriptor`,
//! `blockCreate`, `blockMeshMerge`, `blockMeshCreate`).

use std::collections::HashMap;

use nalgebra::Point3;

use super::edges::{Arc, Curve, EdgeShape, PolyLine, SMALL};
use super::v3::{add, mag_sqr, scale, sub, V3};
use super::{BlockMeshError, BlockMeshSpec, BlockSpec, MeshSize, MAX_LABEL};
use crate::mesh::{BoundaryFace, HexMesh, Patch, HEX_FACES, HEX_NODE_XI};

type Result<T> = std::result::Result<T, BlockMeshError>;

/// Local (start, end) block vertices of the 12 block edges, blockMesh's order.
const EDGE_ENDS: [(usize, usize); 12] = [
    (0, 1),
    (3, 2),
    (7, 6),
    (4, 5),
    (0, 3),
    (1, 2),
    (5, 6),
    (4, 7),
    (0, 4),
    (1, 5),
    (2, 6),
    (3, 7),
];

/// Point index inside a block of `n` cells.
#[inline]
fn point_label(n: [usize; 3], i: usize, j: usize, k: usize) -> usize {
    i + j * (n[0] + 1) + k * (n[0] + 1) * (n[1] + 1)
}

/// The (i, j, k) lattice index of a block's local vertex.
fn corner_ijk(n: [usize; 3], local: usize) -> [i64; 3] {
    let xi = HEX_NODE_XI[local];
    [0, 1, 2].map(|d| if xi[d] > 0.0 { n[d] as i64 } else { 0 })
}

struct CurvedEdge {
    start: usize,
    end: usize,
    curve: Curve,
}

impl BlockMeshSpec {
    /// Generates the mesh. Points, cells and boundary faces come in
    /// blockMesh's order; patches in dictionary order, then the default
    /// patch when some block faces are in no patch.
    ///
    /// Stages: checks of the spec, curved edges, the points of every block,
    /// the block faces, point merging across shared faces, cells, patches,
    /// checks of the cells.
    pub fn build(&self) -> Result<HexMesh> {
        self.check_indices()?;
        self.size()?;
        let curves = self.curved_edges();
        self.check_edges_on_blocks()?;
        let raw = self.raw_points(&curves);
        let faces = self.block_faces()?;
        let labels = self.merge_points(&faces, &raw)?;
        let points = self.merged_points(&raw, &labels);
        let cells = self.cells(&raw, &labels);
        let patches = self.patches(&faces, &cells)?;
        let BlockCells {
            cells,
            offsets: cell_offsets,
        } = cells;
        let mesh = HexMesh {
            points,
            cells,
            patches,
        };
        self.check_collapsed_cells(&mesh, &cell_offsets)?;
        self.check_cell_volumes(&mesh, &cell_offsets)?;
        Ok(mesh)
    }

    /// The curve of every `edges` entry, from its end vertices and points.
    fn curved_edges(&self) -> Vec<CurvedEdge> {
        self.edges
            .iter()
            .map(|e| {
                let (p0, p1) = (self.vertices[e.start], self.vertices[e.end]);
                let curve = match &e.shape {
                    // The spec reader rejected collinear arcs.
                    EdgeShape::Arc { mid } => {
                        Curve::Arc(Arc::new(p0, *mid, p1).expect("checked arc"))
                    }
                    EdgeShape::PolyLine { points } => {
                        Curve::PolyLine(PolyLine::new(with_ends(p0, points, p1)))
                    }
                    EdgeShape::BSpline { points } => {
                        Curve::BSpline(PolyLine::new(with_ends(p0, points, p1)))
                    }
                    EdgeShape::Spline { points } => {
                        Curve::Spline(PolyLine::new(with_ends(p0, points, p1)))
                    }
                };
                CurvedEdge {
                    start: e.start,
                    end: e.end,
                    curve,
                }
            })
            .collect()
    }

    /// The point lattice of every block (unscaled, before merging).
    fn raw_points(&self, curves: &[CurvedEdge]) -> RawPoints {
        let blocks: Vec<Vec<V3>> = self
            .blocks
            .iter()
            .map(|b| block_points(b, &self.vertices, curves))
            .collect();
        let mut offsets = Vec::with_capacity(self.blocks.len());
        let mut len = 0;
        for pts in &blocks {
            offsets.push(len);
            len += pts.len();
        }
        RawPoints {
            blocks,
            offsets,
            len,
        }
    }

    /// Merges coincident points within block faces and the points of
    /// shared block faces; new labels in order of first occurrence.
    fn merge_points(&self, faces: &BlockFaces, raw: &RawPoints) -> Result<PointLabels> {
        let mut merge = UnionFind::new(raw.len);
        for (key, owners) in &faces.map {
            let (bp, fp) = owners[0];
            self.merge_collated(bp, fp, &raw.blocks[bp], raw.offsets[bp], &mut merge);
            if owners.len() == 2 {
                let (bn, fn_) = owners[1];
                self.merge_face(
                    key,
                    (bp, fp),
                    (bn, fn_),
                    &raw.blocks,
                    &raw.offsets,
                    &mut merge,
                )?;
            }
        }
        let mut label = vec![usize::MAX; raw.len];
        let mut n_points = 0;
        for p in 0..raw.len {
            let r = merge.find(p);
            if r == p {
                label[p] = n_points;
                n_points += 1;
            } else {
                label[p] = label[r];
            }
        }
        Ok(PointLabels { label, n_points })
    }

    /// The scaled merged points; the last block to write a merged point
    /// sets its position, as in blockMesh.
    fn merged_points(&self, raw: &RawPoints, labels: &PointLabels) -> Vec<Point3<f64>> {
        let mut points = vec![Point3::origin(); labels.n_points];
        for (b, pts) in raw.blocks.iter().enumerate() {
            for (i, p) in pts.iter().enumerate() {
                let q = scale(self.scale, *p);
                points[labels.label[raw.offsets[b] + i]] = Point3::new(q[0], q[1], q[2]);
            }
        }
        points
    }

    /// The hexes of every block, i fastest, in merged point labels.
    fn cells(&self, raw: &RawPoints, labels: &PointLabels) -> BlockCells {
        let mut cells = Vec::new();
        let mut offsets = Vec::with_capacity(self.blocks.len());
        for (b, blk) in self.blocks.iter().enumerate() {
            offsets.push(cells.len());
            let n = blk.cells;
            let l = |i, j, k| labels.label[raw.offsets[b] + point_label(n, i, j, k)];
            for k in 0..n[2] {
                for j in 0..n[1] {
                    for i in 0..n[0] {
                        cells.push([
                            l(i, j, k),
                            l(i + 1, j, k),
                            l(i + 1, j + 1, k),
                            l(i, j + 1, k),
                            l(i, j, k + 1),
                            l(i + 1, j, k + 1),
                            l(i + 1, j + 1, k + 1),
                            l(i, j + 1, k + 1),
                        ]);
                    }
                }
            }
        }
        BlockCells { cells, offsets }
    }

    /// The named patches, then the default patch for block faces in none.
    fn patches(&self, faces: &BlockFaces, cells: &BlockCells) -> Result<Vec<Patch>> {
        let (mut patches, assigned) = self.named_patches(faces, cells)?;
        let mut default_faces = Vec::new();
        for b in 0..self.blocks.len() {
            for (f, lf) in HEX_FACES.iter().enumerate() {
                let key = sorted(lf.map(|l| self.blocks[b].vertices[l]));
                if faces.map[&key].len() == 1 && !assigned.contains_key(&key) {
                    default_faces.extend(cells.boundary_faces(&self.blocks[b], b, f));
                }
            }
        }
        if !default_faces.is_empty() {
            self.add_default_patch(&mut patches, default_faces)?;
        }
        Ok(patches)
    }

    /// The `boundary` patches: each named block face once, never an
    /// internal one. Also returns which patch and face took each block face.
    fn named_patches(
        &self,
        faces: &BlockFaces,
        cells: &BlockCells,
    ) -> Result<(Vec<Patch>, Assigned)> {
        let mut assigned = Assigned::new();
        let mut patches = Vec::with_capacity(self.patches.len() + 1);
        for (pi, ps) in self.patches.iter().enumerate() {
            let mut bfaces = Vec::new();
            for (fi, f) in ps.faces.iter().enumerate() {
                let entry = format!("boundary/{}/faces[{fi}]", ps.name);
                let at = self.loc(ps.face_spans.get(fi).copied().unwrap_or(ps.span));
                let key = sorted(*f);
                let Some(owners) = faces.map.get(&key) else {
                    return Err(BlockMeshError::Topology {
                        at,
                        entry,
                        message: format!(
                            "face ({} {} {} {}) does not match any block face",
                            f[0], f[1], f[2], f[3]
                        ),
                    });
                };
                if owners.len() == 2 {
                    return Err(BlockMeshError::Topology {
                        at,
                        entry,
                        message: format!(
                            "face ({} {} {} {}) is internal, shared by blocks {} and {}",
                            f[0], f[1], f[2], f[3], owners[0].0, owners[1].0
                        ),
                    });
                }
                if let Some(&(other, ofi)) = assigned.get(&key) {
                    return Err(BlockMeshError::Topology {
                        at,
                        entry,
                        message: format!(
                            "face ({} {} {} {}) is already in patch '{}' (face {ofi})",
                            f[0], f[1], f[2], f[3], self.patches[other].name
                        ),
                    });
                }
                assigned.insert(key, (pi, fi));
                let (b, bf) = owners[0];
                bfaces.extend(cells.boundary_faces(&self.blocks[b], b, bf));
            }
            patches.push(Patch {
                name: ps.name.clone(),
                kind: ps.kind.clone(),
                faces: bfaces,
            });
        }
        Ok((patches, assigned))
    }

    /// Gives the block faces in no patch to the default patch. As OpenFOAM's
    /// polyMesh: an empty last patch of that name takes the faces (and
    /// keeps its type); elsewhere the name clashes.
    fn add_default_patch(
        &self,
        patches: &mut Vec<Patch>,
        default_faces: Vec<BoundaryFace>,
    ) -> Result<()> {
        let (name, kind) = &self.default_patch;
        match self.patches.iter().position(|p| &p.name == name) {
            Some(i) if i + 1 == patches.len() && patches[i].faces.is_empty() => {
                patches[i].faces = default_faces;
            }
            Some(i) => {
                return Err(BlockMeshError::Topology {
                    at: self.loc(self.patches[i].span),
                    entry: format!("boundary/{name}"),
                    message: format!(
                        "some block faces are in no patch, and the default patch '{name}' already has faces or is not the last patch"
                    ),
                });
            }
            None => patches.push(Patch {
                name: name.clone(),
                kind: kind.clone(),
                faces: default_faces,
            }),
        }
        Ok(())
    }

    /// Points merged within a block face (coincident vertices, an axis)
    /// collapse cells: blockMesh then writes prisms, which a hex mesh
    /// cannot hold.
    fn check_collapsed_cells(&self, mesh: &HexMesh, cell_offsets: &[usize]) -> Result<()> {
        for (b, blk) in self.blocks.iter().enumerate() {
            let end = cell_offsets.get(b + 1).copied().unwrap_or(mesh.cells.len());
            let collapsed = (cell_offsets[b]..end).find(|&c| {
                let mut s = mesh.cells[c];
                s.sort_unstable();
                s.windows(2).any(|w| w[0] == w[1])
            });
            if let Some(c) = collapsed {
                return Err(BlockMeshError::Unsupported {
                    at: self.loc(blk.span),
                    entry: format!("blocks[{b}]"),
                    what: format!(
                        "a block whose cells collapse onto coincident points (cell {} of the block; e.g. vertices on an axis), giving prisms, not hexes",
                        c - cell_offsets[b]
                    ),
                });
            }
        }
        Ok(())
    }

    /// Every cell of positive volume (a twisted block or a bad curved edge
    /// inverts some).
    fn check_cell_volumes(&self, mesh: &HexMesh, cell_offsets: &[usize]) -> Result<()> {
        for (b, blk) in self.blocks.iter().enumerate() {
            let end = cell_offsets.get(b + 1).copied().unwrap_or(mesh.cells.len());
            if let Some(c) = (cell_offsets[b]..end).find(|&c| mesh.signed_cell_volume(c) <= 0.0) {
                let n = blk.cells;
                let local = c - cell_offsets[b];
                let (i, j, k) = (local % n[0], (local / n[0]) % n[1], local / (n[0] * n[1]));
                return Err(BlockMeshError::Topology {
                    at: self.loc(blk.span),
                    entry: format!("blocks[{b}]"),
                    message: format!(
                        "cell ({i} {j} {k}) of the block has non-positive volume {:e} (twisted block or bad curved edge?)",
                        mesh.signed_cell_volume(c)
                    ),
                });
            }
        }
        Ok(())
    }

    /// The number of cells and (at most, before merging shared faces) of
    /// points, counted without building anything; an error naming the
    /// block that takes a count past [`MAX_LABEL`] (or past u64).
    pub fn size(&self) -> Result<MeshSize> {
        let (mut cells, mut points) = (0u64, 0u64);
        for (b, blk) in self.blocks.iter().enumerate() {
            let n = blk.cells.map(|c| c as u64);
            let c = n[0].checked_mul(n[1]).and_then(|x| x.checked_mul(n[2]));
            let p = (n[0] + 1).checked_mul(n[1] + 1).and_then(|x| x.checked_mul(n[2] + 1));
            let total = c
                .and_then(|c| cells.checked_add(c))
                .zip(p.and_then(|p| points.checked_add(p)));
            match total {
                Some((c, p)) if c <= MAX_LABEL && p <= MAX_LABEL => (cells, points) = (c, p),
                _ => {
                    return Err(BlockMeshError::Invalid {
                        at: self.loc(blk.span),
                        entry: format!("blocks[{b}]"),
                        message: format!(
                            "{} x {} x {} cells take the mesh past {MAX_LABEL} cells or points \
                             (OpenFOAM's 32-bit labels, the largest mesh fbi builds)",
                            n[0], n[1], n[2]
                        ),
                    })
                }
            }
        }
        Ok(MeshSize { cells, points })
    }

    /// What the dictionary reader guarantees, checked again for specs built
    /// in code: indices in range, cells in every direction, arcs not degenerate.
    fn check_indices(&self) -> Result<()> {
        let n = self.vertices.len();
        let bad = |at, entry: String, message: String| {
            Err(BlockMeshError::Invalid { at, entry, message })
        };
        for (b, blk) in self.blocks.iter().enumerate() {
            if let Some(&v) = blk.vertices.iter().find(|&&v| v >= n) {
                return Err(BlockMeshError::VertexOutOfRange {
                    at: self.loc(blk.span),
                    entry: format!("blocks[{b}]"),
                    index: v as i64,
                    n_vertices: n,
                });
            }
            if blk.cells.contains(&0) {
                return Err(BlockMeshError::ZeroCells {
                    at: self.loc(blk.span),
                    entry: format!("blocks[{b}]"),
                    cells: blk.cells.map(|c| c as i64),
                });
            }
            if blk.grading.iter().any(|g| g.sections.is_empty()) {
                return bad(
                    self.loc(blk.span),
                    format!("blocks[{b}]"),
                    "empty grading".into(),
                );
            }
        }
        for (i, e) in self.edges.iter().enumerate() {
            if e.start >= n || e.end >= n {
                return Err(BlockMeshError::VertexOutOfRange {
                    at: self.loc(e.span),
                    entry: format!("edges[{i}]"),
                    index: e.start.max(e.end) as i64,
                    n_vertices: n,
                });
            }
            if let EdgeShape::Arc { mid } = &e.shape {
                if Arc::new(self.vertices[e.start], *mid, self.vertices[e.end]).is_none() {
                    return bad(
                        self.loc(e.span),
                        format!("edges[{i}]"),
                        "arc: start, mid point and end are collinear".into(),
                    );
                }
            }
        }
        for p in &self.patches {
            if let Some(f) = p.faces.iter().find(|f| f.iter().any(|&v| v >= n)) {
                return bad(
                    self.loc(p.span),
                    format!("boundary/{}", p.name),
                    format!("face {f:?} refers to a vertex >= {n}"),
                );
            }
        }
        Ok(())
    }

    /// blockMesh's topology check: every curved edge must be a block edge.
    fn check_edges_on_blocks(&self) -> Result<()> {
        for (ei, e) in self.edges.iter().enumerate() {
            let on_block = self.blocks.iter().any(|b| {
                EDGE_ENDS.iter().any(|&(s, t)| {
                    let (a, c) = (b.vertices[s], b.vertices[t]);
                    (a, c) == (e.start, e.end) || (c, a) == (e.start, e.end)
                })
            });
            if !on_block {
                return Err(BlockMeshError::Topology {
                    at: self.loc(e.span),
                    entry: format!("edges[{ei}]"),
                    message: format!(
                        "curved edge {} {} {} does not correspond to a block edge",
                        e.shape.kind(),
                        e.start,
                        e.end
                    ),
                });
            }
        }
        Ok(())
    }

    /// Block faces keyed by their sorted vertex labels: one owner for a
    /// boundary block face, two (lower block first) for a shared one.
    fn block_faces(&self) -> Result<BlockFaces> {
        let mut map: HashMap<[usize; 4], Vec<(usize, usize)>> = HashMap::new();
        for (b, blk) in self.blocks.iter().enumerate() {
            for (f, lf) in HEX_FACES.iter().enumerate() {
                let key = sorted(lf.map(|l| blk.vertices[l]));
                let owners = map.entry(key).or_default();
                if owners.len() == 2 {
                    return Err(BlockMeshError::Topology {
                        at: self.loc(blk.span),
                        entry: format!("blocks[{b}]"),
                        message: format!(
                            "block face ({} {} {} {}) is shared by more than two blocks ({}, {}, {b})",
                            key[0], key[1], key[2], key[3], owners[0].0, owners[1].0
                        ),
                    });
                }
                if owners.first().is_some_and(|o| o.0 == b) {
                    return Err(BlockMeshError::Topology {
                        at: self.loc(blk.span),
                        entry: format!("blocks[{b}]"),
                        message: "two faces of the block have the same vertices".into(),
                    });
                }
                owners.push((b, f));
            }
        }
        Ok(BlockFaces { map })
    }

    /// The sub-face point lattice of block face `f`: for each sub-face
    /// its 4 points, in the owner block's local point labels.
    fn sub_faces(blk: &BlockSpec, f: usize) -> Vec<[usize; 4]> {
        let n = blk.cells;
        let pl = |i, j, k| point_label(n, i, j, k);
        let mut out = Vec::new();
        match f {
            0 | 1 => {
                let i = if f == 0 { 0 } else { n[0] };
                for k in 0..n[2] {
                    for j in 0..n[1] {
                        out.push([
                            pl(i, j, k),
                            pl(i, j, k + 1),
                            pl(i, j + 1, k + 1),
                            pl(i, j + 1, k),
                        ]);
                    }
                }
            }
            2 | 3 => {
                let j = if f == 2 { 0 } else { n[1] };
                for i in 0..n[0] {
                    for k in 0..n[2] {
                        out.push([
                            pl(i, j, k),
                            pl(i + 1, j, k),
                            pl(i + 1, j, k + 1),
                            pl(i, j, k + 1),
                        ]);
                    }
                }
            }
            _ => {
                let k = if f == 4 { 0 } else { n[2] };
                for i in 0..n[0] {
                    for j in 0..n[1] {
                        out.push([
                            pl(i, j, k),
                            pl(i, j + 1, k),
                            pl(i + 1, j + 1, k),
                            pl(i + 1, j, k),
                        ]);
                    }
                }
            }
        }
        out
    }

    /// The squared merge tolerance of a block face: a tenth of the smallest
    /// squared point distance within its sub-faces (blockMesh's rule).
    fn face_merge_tolerance(&self, b: usize, f: usize, pts: &[V3]) -> f64 {
        let collate = self.collate_sqr_dist(b);
        let mut tol = f64::MAX;
        for q in Self::sub_faces(&self.blocks[b], f) {
            for a in 0..4 {
                for c in 0..4 {
                    if a != c {
                        let d = mag_sqr(sub(pts[q[a]], pts[q[c]]));
                        if d >= collate {
                            tol = tol.min(d);
                        }
                    }
                }
            }
        }
        tol / 10.0
    }

    /// Squared distance below which points of one block face are the same
    /// point (collapsed edges): (10 SMALL * bounding-box span)^2.
    fn collate_sqr_dist(&self, b: usize) -> f64 {
        let v = self.blocks[b].vertices.map(|i| self.vertices[i]);
        let mut lo = v[0];
        let mut hi = v[0];
        for p in &v {
            for d in 0..3 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        mag_sqr(scale(10.0 * SMALL, sub(hi, lo)))
    }

    /// Merges coincident points within one block face (collapsed block edges).
    fn merge_collated(&self, b: usize, f: usize, pts: &[V3], offset: usize, merge: &mut UnionFind) {
        let collate = self.collate_sqr_dist(b);
        for q in Self::sub_faces(&self.blocks[b], f) {
            for a in 0..4 {
                for c in 0..4 {
                    if a != c && mag_sqr(sub(pts[q[a]], pts[q[c]])) < collate {
                        merge.union(offset + q[a], offset + q[c]);
                    }
                }
            }
        }
    }

    /// Merges the points of a block face shared by blocks `p` and `n`:
    /// lattice point (a, b) of the face in one block is lattice point
    /// (a, b) in the other, counted from the same vertices; each pair must
    /// lie within the merge tolerance, as blockMesh requires.
    fn merge_face(
        &self,
        key: &[usize; 4],
        (bp, fp): (usize, usize),
        (bn, _fn): (usize, usize),
        block_points: &[Vec<V3>],
        offsets: &[usize],
        merge: &mut UnionFind,
    ) -> Result<()> {
        let (p, n) = (&self.blocks[bp], &self.blocks[bn]);
        let err = |message: String| BlockMeshError::Merge {
            at: self.loc(n.span),
            a: bp,
            b: bn,
            message,
        };
        let face = HEX_FACES[fp];
        let local_in = |blk: &BlockSpec, g: usize| {
            blk.vertices
                .iter()
                .position(|&v| v == g)
                .expect("shared vertex")
        };
        let g = face.map(|l| p.vertices[l]);
        let ijk = |blk: &BlockSpec, g: usize| corner_ijk(blk.cells, local_in(blk, g));
        // Lattice directions along face edges g0 -> g1 and g0 -> g3 in both blocks.
        let dir = |blk: &BlockSpec, from: usize, to: usize| -> Option<([i64; 3], i64)> {
            let (a, b) = (ijk(blk, from), ijk(blk, to));
            let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let nz: Vec<usize> = (0..3).filter(|&k| d[k] != 0).collect();
            if nz.len() != 1 {
                return None;
            }
            let len = d[nz[0]].abs();
            Some((d.map(|x| x.signum()), len))
        };
        let face_str = format!("({} {} {} {})", key[0], key[1], key[2], key[3]);
        let bad = || {
            err(format!("shared face {face_str} has its vertices in a different cyclic order in the two blocks"))
        };
        let (pa, la) = dir(p, g[0], g[1]).ok_or_else(bad)?;
        let (pb, lb) = dir(p, g[0], g[3]).ok_or_else(bad)?;
        let (na, la_n) = dir(n, g[0], g[1]).ok_or_else(bad)?;
        let (nb, lb_n) = dir(n, g[0], g[3]).ok_or_else(bad)?;
        if la != la_n || lb != lb_n {
            return Err(err(format!(
                "inconsistent number of cells on shared face {face_str}: {la} x {lb} in block {bp}, {la_n} x {lb_n} in block {bn}"
            )));
        }
        let tol = self.face_merge_tolerance(bp, fp, &block_points[bp]);
        let (op, on) = (ijk(p, g[0]), ijk(n, g[0]));
        for a in 0..=la {
            for b in 0..=lb {
                let at = |o: [i64; 3], da: [i64; 3], db: [i64; 3]| {
                    [0, 1, 2].map(|k| (o[k] + a * da[k] + b * db[k]) as usize)
                };
                let ip = at(op, pa, pb);
                let inn = at(on, na, nb);
                let lp = point_label(p.cells, ip[0], ip[1], ip[2]);
                let ln = point_label(n.cells, inn[0], inn[1], inn[2]);
                let (xp, xn) = (block_points[bp][lp], block_points[bn][ln]);
                let d2 = mag_sqr(sub(xp, xn));
                if d2.is_nan() || d2 >= tol {
                    return Err(err(format!(
                        "inconsistent point locations on shared face {face_str}: ({:.6e} {:.6e} {:.6e}) in block {bp} is {:.3e} from ({:.6e} {:.6e} {:.6e}) in block {bn}, merge tolerance {:.3e}; probably inconsistent grading or curved edges",
                        xp[0], xp[1], xp[2], d2.sqrt(), xn[0], xn[1], xn[2], tol.sqrt()
                    )));
                }
                merge.union(offsets[bp] + lp, offsets[bn] + ln);
            }
        }
        Ok(())
    }
}

/// The (patch, face entry) that took a block face, keyed as in [`BlockFaces`].
type Assigned = HashMap<[usize; 4], (usize, usize)>;

/// The points of every block before merging, block after block.
struct RawPoints {
    blocks: Vec<Vec<V3>>,
    /// Label of each block's first point in the concatenation.
    offsets: Vec<usize>,
    len: usize,
}

/// Merged label of every raw point.
struct PointLabels {
    label: Vec<usize>,
    n_points: usize,
}

/// The cells of all blocks, block after block.
struct BlockCells {
    cells: Vec<[usize; 8]>,
    /// Index of each block's first cell.
    offsets: Vec<usize>,
}

impl BlockCells {
    /// The boundary faces on face `f` of block `b`, in blockMesh's order.
    fn boundary_faces(&self, blk: &BlockSpec, b: usize, f: usize) -> Vec<BoundaryFace> {
        let n = blk.cells;
        let cell = |i: usize, j: usize, k: usize| self.offsets[b] + i + n[0] * (j + n[1] * k);
        let mut out = Vec::new();
        let mut push = |c: usize| {
            out.push(BoundaryFace {
                cell: c,
                local_face: f as u8,
                nodes: HEX_FACES[f].map(|l| self.cells[c][l]),
            })
        };
        match f {
            0 | 1 => {
                let i = if f == 0 { 0 } else { n[0] - 1 };
                for k in 0..n[2] {
                    for j in 0..n[1] {
                        push(cell(i, j, k));
                    }
                }
            }
            2 | 3 => {
                let j = if f == 2 { 0 } else { n[1] - 1 };
                for i in 0..n[0] {
                    for k in 0..n[2] {
                        push(cell(i, j, k));
                    }
                }
            }
            _ => {
                let k = if f == 4 { 0 } else { n[2] - 1 };
                for i in 0..n[0] {
                    for j in 0..n[1] {
                        push(cell(i, j, k));
                    }
                }
            }
        }
        out
    }
}

struct BlockFaces {
    map: HashMap<[usize; 4], Vec<(usize, usize)>>,
}

fn sorted(mut f: [usize; 4]) -> [usize; 4] {
    f.sort_unstable();
    f
}

fn with_ends(p0: V3, inner: &[V3], p1: V3) -> Vec<V3> {
    let mut v = Vec::with_capacity(inner.len() + 2);
    v.push(p0);
    v.extend_from_slice(inner);
    v.push(p1);
    v
}

/// Union-find whose root is the smallest label of its class, so that a
/// class is numbered where it first occurs (blockMesh's merge list).
struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n).collect(),
        }
    }

    fn find(&mut self, mut x: usize) -> usize {
        let mut r = x;
        while self.parent[r] != r {
            r = self.parent[r];
        }
        while self.parent[x] != r {
            let next = self.parent[x];
            self.parent[x] = r;
            x = next;
        }
        r
    }

    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra < rb {
            self.parent[rb] = ra;
        } else if rb < ra {
            self.parent[ra] = rb;
        }
    }
}

/// Edge points and their parameters for the 12 block edges, and whether
/// any edge is curved (blockMesh's `edgesPointsWeights`).
fn edge_points_weights(
    b: &BlockSpec,
    vertices: &[V3],
    curves: &[CurvedEdge],
) -> ([Vec<V3>; 12], [Vec<f64>; 12], bool) {
    let mut pts: [Vec<V3>; 12] = Default::default();
    let mut wts: [Vec<f64>; 12] = Default::default();
    let mut any_curved = false;
    for e in 0..12 {
        let (s, t) = EDGE_ENDS[e];
        let (gs, gt) = (b.vertices[s], b.vertices[t]);
        let n = b.cells[e / 4];
        let grading = &b.grading[e];
        if let Some(c) = curves
            .iter()
            .find(|c| (c.start, c.end) == (gs, gt) || (c.start, c.end) == (gt, gs))
        {
            any_curved = true;
            if (c.start, c.end) == (gs, gt) {
                let d = grading.divisions(n);
                pts[e] = d.iter().map(|&l| c.curve.position(l)).collect();
                wts[e] = d;
            } else {
                let d = grading.inverse().divisions(n);
                let p: Vec<V3> = d.iter().map(|&l| c.curve.position(l)).collect();
                pts[e] = (0..=n).map(|i| p[n - i]).collect();
                wts[e] = (0..=n).map(|i| 1.0 - d[n - i]).collect();
            }
        } else {
            let d = grading.divisions(n);
            let line = Curve::Line {
                p0: vertices[gs],
                p1: vertices[gt],
            };
            pts[e] = d.iter().map(|&l| line.position(l)).collect();
            wts[e] = d;
        }
    }
    (pts, wts, any_curved)
}

#[allow(clippy::needless_range_loop)]
/// The (unscaled) points of one block, blockMesh's `block::createPoints`
/// without curved faces: a weighted blend of the 12 edge points with
/// corrections from the curved edges.
fn block_points(b: &BlockSpec, vertices: &[V3], curves: &[CurvedEdge]) -> Vec<V3> {
    let n = b.cells;
    let [ni, nj, nk] = n;
    let v = |l: usize| vertices[b.vertices[l]];
    let (p000, p100, p110, p010) = (v(0), v(1), v(2), v(3));
    let (p001, p101, p111, p011) = (v(4), v(5), v(6), v(7));
    let (p, w, curved) = edge_points_weights(b, vertices, curves);

    let mut out = vec![[0.0; 3]; (ni + 1) * (nj + 1) * (nk + 1)];
    out[point_label(n, 0, 0, 0)] = p000;
    out[point_label(n, ni, 0, 0)] = p100;
    out[point_label(n, ni, nj, 0)] = p110;
    out[point_label(n, 0, nj, 0)] = p010;
    out[point_label(n, 0, 0, nk)] = p001;
    out[point_label(n, ni, 0, nk)] = p101;
    out[point_label(n, ni, nj, nk)] = p111;
    out[point_label(n, 0, nj, nk)] = p011;

    let lerp = |a: V3, b: V3, t: f64| add(a, scale(t, sub(b, a)));
    for k in 0..=nk {
        for j in 0..=nj {
            for i in 0..=ni {
                if (i == 0 || i == ni) && (j == 0 || j == nj) && (k == 0 || k == nk) {
                    continue;
                }
                let (w0, w1, w2, w3) = (w[0][i], w[1][i], w[2][i], w[3][i]);
                let (w4, w5, w6, w7) = (w[4][j], w[5][j], w[6][j], w[7][j]);
                let (w8, w9, w10, w11) = (w[8][k], w[9][k], w[10][k], w[11][k]);

                let mut wx1 = (1.0 - w0) * (1.0 - w4) * (1.0 - w8) + w0 * (1.0 - w5) * (1.0 - w9);
                let mut wx2 = (1.0 - w1) * w4 * (1.0 - w11) + w1 * w5 * (1.0 - w10);
                let mut wx3 = (1.0 - w2) * w7 * w11 + w2 * w6 * w10;
                let mut wx4 = (1.0 - w3) * (1.0 - w7) * w8 + w3 * (1.0 - w6) * w9;
                let s = wx1 + wx2 + wx3 + wx4;
                wx1 /= s;
                wx2 /= s;
                wx3 /= s;
                wx4 /= s;

                let mut wy1 = (1.0 - w4) * (1.0 - w0) * (1.0 - w8) + w4 * (1.0 - w1) * (1.0 - w11);
                let mut wy2 = (1.0 - w5) * w0 * (1.0 - w9) + w5 * w1 * (1.0 - w10);
                let mut wy3 = (1.0 - w6) * w3 * w9 + w6 * w2 * w10;
                let mut wy4 = (1.0 - w7) * (1.0 - w3) * w8 + w7 * (1.0 - w2) * w11;
                let s = wy1 + wy2 + wy3 + wy4;
                wy1 /= s;
                wy2 /= s;
                wy3 /= s;
                wy4 /= s;

                let mut wz1 = (1.0 - w8) * (1.0 - w0) * (1.0 - w4) + w8 * (1.0 - w3) * (1.0 - w7);
                let mut wz2 = (1.0 - w9) * w0 * (1.0 - w5) + w9 * w3 * (1.0 - w6);
                let mut wz3 = (1.0 - w10) * w1 * w5 + w10 * w2 * w6;
                let mut wz4 = (1.0 - w11) * (1.0 - w1) * w4 + w11 * (1.0 - w2) * w7;
                let s = wz1 + wz2 + wz3 + wz4;
                wz1 /= s;
                wz2 /= s;
                wz3 /= s;
                wz4 /= s;

                let ex1 = lerp(p000, p100, w0);
                let ex2 = lerp(p010, p110, w1);
                let ex3 = lerp(p011, p111, w2);
                let ex4 = lerp(p001, p101, w3);
                let ey1 = lerp(p000, p010, w4);
                let ey2 = lerp(p100, p110, w5);
                let ey3 = lerp(p101, p111, w6);
                let ey4 = lerp(p001, p011, w7);
                let ez1 = lerp(p000, p001, w8);
                let ez2 = lerp(p100, p101, w9);
                let ez3 = lerp(p110, p111, w10);
                let ez4 = lerp(p010, p011, w11);

                let terms = [
                    (wx1, ex1),
                    (wx2, ex2),
                    (wx3, ex3),
                    (wx4, ex4),
                    (wy1, ey1),
                    (wy2, ey2),
                    (wy3, ey3),
                    (wy4, ey4),
                    (wz1, ez1),
                    (wz2, ez2),
                    (wz3, ez3),
                    (wz4, ez4),
                ];
                let mut x = scale(terms[0].0, terms[0].1);
                for &(wt, e) in &terms[1..] {
                    x = add(x, scale(wt, e));
                }
                x = [x[0] / 3.0, x[1] / 3.0, x[2] / 3.0];

                if curved {
                    let idx = [i, i, i, i, j, j, j, j, k, k, k, k];
                    let mut c = scale(terms[0].0, sub(p[0][idx[0]], terms[0].1));
                    for e in 1..12 {
                        c = add(c, scale(terms[e].0, sub(p[e][idx[e]], terms[e].1)));
                    }
                    x = add(x, c);
                }
                out[point_label(n, i, j, k)] = x;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::spec::ast::*;
    use super::*;
    use crate::foam::dict::Token;

    #[test]
    fn single_block_matches_structured_box() {
        let s = BlockMeshSpec::from_dict(&boxes(1, [3, 2, 4], vec![f(1.0)])).unwrap();
        let m = s.build().unwrap();
        let r = HexMesh::structured_box([3, 2, 4], [0.0; 3], [2.0; 3]);
        assert_eq!(m.cells, r.cells);
        for (a, b) in m.points.iter().zip(&r.points) {
            assert!((a - b).norm() < 1e-15, "{a} {b}");
        }
        assert_eq!(
            m.patch("inlet").unwrap().faces,
            r.patch("xmin").unwrap().faces
        );
        assert_eq!(m.patch("outlet").unwrap().faces.len(), 2 * 4);
        // The 4 remaining block faces go to the default patch.
        assert_eq!(
            m.patch("defaultFaces").unwrap().faces.len(),
            2 * (3 * 4 + 3 * 2)
        );
    }

    #[test]
    fn shared_faces_merge_points() {
        let s =
            BlockMeshSpec::from_dict(&boxes(3, [2, 3, 4], vec![f(1.0), f(2.0), f(0.5)])).unwrap();
        let m = s.build().unwrap();
        assert_eq!(m.n_cells(), 3 * 24);
        assert_eq!(m.n_points(), 7 * 4 * 5);
        let t = m.face_topology().unwrap();
        let covered: usize = m.patches.iter().map(|p| p.faces.len()).sum();
        assert_eq!(covered, t.boundary.len());
        for c in 0..m.n_cells() {
            assert!(m.signed_cell_volume(c) > 0.0);
        }
    }

    #[test]
    fn inconsistent_grading_between_blocks_is_reported() {
        let mut dct = boxes(2, [2, 3, 4], vec![f(1.0)]);
        // Grade the second block along y only: its face shared with block 0 no longer matches.
        if let Some(e) = dct.entries.iter_mut().find(|e| e.key == "blocks") {
            if let crate::foam::dict::Value::Tokens(t) = &mut e.value {
                if let Token::List(items) = &mut t[0].token {
                    items[9] = l(vec![f(1.0), f(3.0), f(1.0)]);
                }
            }
        }
        let s = BlockMeshSpec::from_dict(&dct).unwrap();
        let e = s.build().unwrap_err();
        assert!(matches!(e, BlockMeshError::Merge { a: 0, b: 1, .. }), "{e}");
        assert!(
            e.to_string().contains("inconsistent point locations"),
            "{e}"
        );
    }

    #[test]
    fn patch_face_not_on_a_block() {
        let mut dct = boxes(2, [1, 1, 1], vec![f(1.0)]);
        if let Some(e) = dct.entries.iter_mut().find(|e| e.key == "boundary") {
            if let crate::foam::dict::Value::Tokens(t) = &mut e.value {
                if let Token::List(items) = &mut t[0].token {
                    if let Token::Dict(pd) = &mut items[1].token {
                        // (1 4 10 7) is the internal face between the two blocks.
                        pd.entries[1].value = one(l(vec![ints(&[1, 4, 10, 7])]));
                    }
                }
            }
        }
        let s = BlockMeshSpec::from_dict(&dct).unwrap();
        let e = s.build().unwrap_err();
        assert!(
            e.to_string()
                .contains("is internal, shared by blocks 0 and 1"),
            "{e}"
        );
    }
}
