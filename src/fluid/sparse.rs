//! The fluid's sparse matrix: a node-block CSR pattern built once per mesh,
//! values refilled every Newton iteration through a per-element scatter map.
//!
//! Unknowns are interleaved per node, `dof = 4 * node + c` (c = 0..2 velocity,
//! 3 pressure). Every pair of nodes sharing a cell owns a full 4x4 block, so
//! the scalar rows of one node have identical column lists; row `4A + i`
//! holds `4 * len(A)` entries with columns `4B + j` for the sorted node
//! neighbours `B` of `A`. Elements are coloured so that no two elements of a
//! colour share a node: assembly of one colour writes disjoint rows.

use rayon::prelude::*;

/// Degrees of freedom per node (u, v, w, p).
pub const NDOF: usize = 4;

/// The scalar CSR pattern of the fluid matrix and the element scatter map.
#[derive(Clone, Debug)]
pub struct Pattern {
    pub n_nodes: usize,
    /// Sorted neighbour nodes of each node (itself included), CSR style.
    pub nbr_ptr: Vec<usize>,
    pub nbr: Vec<u32>,
    /// Scalar CSR of size `4 n_nodes` (column indices sorted).
    pub row_ptr: Vec<usize>,
    pub col: Vec<u32>,
    /// For each cell, `scatter[64 c + 8 a + b]` is the position of node
    /// `cells[c][b]` in the neighbour list of node `cells[c][a]`.
    pub scatter: Vec<u32>,
    /// Cells grouped by colour; no two cells of one colour share a node.
    pub colours: Vec<Vec<u32>>,
}

impl Pattern {
    pub fn new(n_nodes: usize, cells: &[[usize; 8]]) -> Pattern {
        // Node -> cells.
        let mut cnt = vec![0usize; n_nodes + 1];
        for c in cells {
            for &n in c {
                cnt[n + 1] += 1;
            }
        }
        for i in 0..n_nodes {
            cnt[i + 1] += cnt[i];
        }
        let mut node_cells = vec![0u32; cnt[n_nodes]];
        let mut fill = cnt.clone();
        for (ci, c) in cells.iter().enumerate() {
            for &n in c {
                node_cells[fill[n]] = ci as u32;
                fill[n] += 1;
            }
        }
        let lists: Vec<Vec<u32>> = (0..n_nodes)
            .into_par_iter()
            .map(|a| {
                let mut l: Vec<u32> = Vec::with_capacity(27);
                for &ci in &node_cells[cnt[a]..cnt[a + 1]] {
                    l.extend(cells[ci as usize].iter().map(|&n| n as u32));
                }
                l.sort_unstable();
                l.dedup();
                l
            })
            .collect();
        let mut nbr_ptr = Vec::with_capacity(n_nodes + 1);
        nbr_ptr.push(0);
        for l in &lists {
            nbr_ptr.push(nbr_ptr.last().unwrap() + l.len());
        }
        let nbr: Vec<u32> = lists.into_iter().flatten().collect();

        let n = NDOF * n_nodes;
        let mut row_ptr = Vec::with_capacity(n + 1);
        row_ptr.push(0);
        for a in 0..n_nodes {
            let len = NDOF * (nbr_ptr[a + 1] - nbr_ptr[a]);
            for _ in 0..NDOF {
                row_ptr.push(row_ptr.last().unwrap() + len);
            }
        }
        let mut col = vec![0u32; *row_ptr.last().unwrap()];
        for a in 0..n_nodes {
            let nb = &nbr[nbr_ptr[a]..nbr_ptr[a + 1]];
            for i in 0..NDOF {
                let r = NDOF * a + i;
                let row = &mut col[row_ptr[r]..row_ptr[r + 1]];
                for (k, &b) in nb.iter().enumerate() {
                    for j in 0..NDOF {
                        row[NDOF * k + j] = (NDOF as u32) * b + j as u32;
                    }
                }
            }
        }

        let mut scatter = vec![0u32; 64 * cells.len()];
        scatter
            .par_chunks_mut(64)
            .zip(cells.par_iter())
            .for_each(|(s, c)| {
                for a in 0..8 {
                    let nb = &nbr[nbr_ptr[c[a]]..nbr_ptr[c[a] + 1]];
                    for b in 0..8 {
                        s[8 * a + b] = nb
                            .binary_search(&(c[b] as u32))
                            .expect("cell nodes are neighbours")
                            as u32;
                    }
                }
            });

        let colours = colour_cells(n_nodes, cells);
        Pattern {
            n_nodes,
            nbr_ptr,
            nbr,
            row_ptr,
            col,
            scatter,
            colours,
        }
    }

    pub fn n_rows(&self) -> usize {
        NDOF * self.n_nodes
    }

    pub fn nnz(&self) -> usize {
        self.col.len()
    }

    /// Number of neighbours of node `a`.
    #[inline]
    #[cfg(test)]
    pub fn degree(&self, a: usize) -> usize {
        self.nbr_ptr[a + 1] - self.nbr_ptr[a]
    }

    /// Value index of entry (row `4a + i`, column `4 nbr(a)[k] + j`).
    #[inline]
    pub fn index(&self, a: usize, i: usize, k: usize, j: usize) -> usize {
        self.row_ptr[NDOF * a + i] + NDOF * k + j
    }

    /// Position of node `b` in the neighbour list of `a`, if they share a cell.
    pub fn find(&self, a: usize, b: usize) -> Option<usize> {
        self.nbr[self.nbr_ptr[a]..self.nbr_ptr[a + 1]]
            .binary_search(&(b as u32))
            .ok()
    }

    /// Position of the diagonal entry of every scalar row.
    pub fn diagonal_positions(&self) -> Vec<usize> {
        (0..self.n_rows())
            .map(|r| {
                let a = r / NDOF;
                let k = self.find(a, a).expect("diagonal in pattern");
                self.index(a, r % NDOF, k, r % NDOF)
            })
            .collect()
    }
}

/// Greedy colouring: each cell takes the lowest colour none of its nodes has seen.
fn colour_cells(n_nodes: usize, cells: &[[usize; 8]]) -> Vec<Vec<u32>> {
    let mut seen = vec![0u64; n_nodes];
    let mut colours: Vec<Vec<u32>> = Vec::new();
    for (ci, c) in cells.iter().enumerate() {
        let used = c.iter().fold(0u64, |m, &n| m | seen[n]);
        let k = (!used).trailing_zeros() as usize;
        assert!(
            k < 64,
            "more than 64 colours: mesh node valence is unreasonable"
        );
        for &n in c {
            seen[n] |= 1 << k;
        }
        if colours.len() <= k {
            colours.resize(k + 1, Vec::new());
        }
        colours[k].push(ci as u32);
    }
    colours
}

/// A raw pointer that may be shared between threads that write disjoint
/// indices (guaranteed by the element colouring).
#[derive(Clone, Copy)]
pub(crate) struct SharedMut(pub *mut f64);
unsafe impl Send for SharedMut {}
unsafe impl Sync for SharedMut {}

impl SharedMut {
    /// # Safety
    /// `i` is in bounds and no other thread accesses index `i` concurrently.
    #[inline]
    pub unsafe fn add(self, i: usize, v: f64) {
        *self.0.add(i) += v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::HexMesh;

    #[test]
    fn pattern_of_small_box() {
        let m = HexMesh::structured_box([3, 2, 2], [0.0; 3], [1.0; 3]);
        let p = Pattern::new(m.n_points(), &m.cells);
        // A corner node touches one cell (8 neighbours), an interior node 27.
        assert_eq!(p.degree(0), 8);
        let interior = 1 + 4 * (1 + 3);
        assert_eq!(p.degree(interior), 27);
        // Columns sorted, rows of one node identical.
        for r in 0..p.n_rows() {
            let row = &p.col[p.row_ptr[r]..p.row_ptr[r + 1]];
            assert!(row.windows(2).all(|w| w[0] < w[1]));
        }
        // Colouring: no two cells of a colour share a node, and all cells coloured.
        let mut total = 0;
        for cl in &p.colours {
            let mut owner = vec![false; m.n_points()];
            for &c in cl {
                for &n in &m.cells[c as usize] {
                    assert!(!owner[n]);
                    owner[n] = true;
                }
            }
            total += cl.len();
        }
        assert_eq!(total, m.n_cells());
        // Scatter map points at the right column.
        for (c, cell) in m.cells.iter().enumerate() {
            for a in 0..8 {
                for b in 0..8 {
                    let k = p.scatter[64 * c + 8 * a + b] as usize;
                    assert_eq!(p.col[p.index(cell[a], 1, k, 2)] as usize, 4 * cell[b] + 2);
                }
            }
        }
    }
}
