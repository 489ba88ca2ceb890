//! Block-sparse (BSR) copy of an interleaved CSR matrix whose rows come in
//! node groups of `B` with dense `B x B` node blocks (the fluid's
//! (u, v, w, p) pattern), for the SpMV of the Krylov solver.
//!
//! Invariant: the pattern was checked once ([`Bsr4::from_csr`]); a refill
//! copies values only. The SpMV reads one u32 column index per 16 values
//! (CSR reads one per value), about a third less memory traffic: the
//! Krylov iterations at 96x32x32 are bound by memory bandwidth.

use rayon::prelude::*;

use super::csr::CsrRef;
use super::krylov::LinearOperator;

const B: usize = 4;
const BB: usize = B * B;

/// A square matrix of 4 x 4 node blocks.
#[derive(Clone, Debug)]
pub struct Bsr4 {
    /// Block rows (nodes).
    n: usize,
    row_ptr: Vec<usize>,
    col: Vec<u32>,
    /// Row-major 4 x 4 blocks.
    val: Vec<[f64; BB]>,
}

impl Bsr4 {
    /// The block form of `m`, or None when `m` is not made of dense 4 x 4
    /// node blocks (rows `4a..4a+4` with the same node columns, each node
    /// column with all 4 components).
    pub fn from_csr(m: &CsrRef) -> Option<Bsr4> {
        let nr = m.nrows();
        if nr % B != 0 || m.ncols() != nr {
            return None;
        }
        let n = nr / B;
        let rp = m.row_ptr();
        let col = m.col();
        let mut row_ptr = Vec::with_capacity(n + 1);
        row_ptr.push(0);
        let mut bcol = Vec::new();
        for a in 0..n {
            let r0 = B * a;
            let len = rp[r0 + 1] - rp[r0];
            if len % B != 0 {
                return None;
            }
            let c0 = &col[rp[r0]..rp[r0 + 1]];
            for i in 1..B {
                if col[rp[r0 + i]..rp[r0 + i + 1]] != *c0 {
                    return None;
                }
            }
            for k in 0..len / B {
                let node = c0[B * k] / B as u32;
                for j in 0..B {
                    if c0[B * k + j] != B as u32 * node + j as u32 {
                        return None;
                    }
                }
                bcol.push(node);
            }
            row_ptr.push(bcol.len());
        }
        let mut b = Bsr4 {
            n,
            row_ptr,
            val: vec![[0.0; BB]; bcol.len()],
            col: bcol,
        };
        b.refill(m);
        Some(b)
    }

    /// New values of the matrix this was built from (same pattern).
    pub fn refill(&mut self, m: &CsrRef) {
        let rp = m.row_ptr();
        let v = m.val();
        let brp = &self.row_ptr;
        let chunks: Vec<(usize, &mut [[f64; BB]])> = {
            let mut out = Vec::new();
            let mut rest: &mut [[f64; BB]] = &mut self.val;
            let step = 2048;
            let mut a0 = 0;
            while a0 < self.n {
                let a1 = (a0 + step).min(self.n);
                let (h, t) = rest.split_at_mut(brp[a1] - brp[a0]);
                out.push((a0, h));
                rest = t;
                a0 = a1;
            }
            out
        };
        chunks.into_par_iter().for_each(|(a0, blocks)| {
            let base = brp[a0];
            let mut a = a0;
            for (p, blk) in blocks.iter_mut().enumerate() {
                let p = p + base;
                while brp[a + 1] <= p {
                    a += 1;
                }
                let k = p - brp[a];
                for i in 0..B {
                    let s = rp[B * a + i] + B * k;
                    blk[B * i..B * i + B].copy_from_slice(&v[s..s + B]);
                }
            }
        });
    }

    /// `y = A x`.
    pub fn spmv(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), B * self.n, "bsr spmv: x has the wrong length");
        assert_eq!(y.len(), B * self.n, "bsr spmv: y has the wrong length");
        const CH: usize = 512;
        y.par_chunks_mut(B * CH).enumerate().for_each(|(c, ys)| {
            let a0 = c * CH;
            for (k, yb) in ys.chunks_exact_mut(B).enumerate() {
                let a = a0 + k;
                let mut s = [0.0f64; B];
                for p in self.row_ptr[a]..self.row_ptr[a + 1] {
                    let j = B * self.col[p] as usize;
                    let xb = &x[j..j + B];
                    let blk = &self.val[p];
                    for i in 0..B {
                        s[i] += blk[B * i] * xb[0]
                            + blk[B * i + 1] * xb[1]
                            + blk[B * i + 2] * xb[2]
                            + blk[B * i + 3] * xb[3];
                    }
                }
                yb.copy_from_slice(&s);
            }
        });
    }
}

impl LinearOperator for Bsr4 {
    fn nrows(&self) -> usize {
        B * self.n
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.spmv(x, y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::testing::{patch_nodes, stokes_matrix, StokesProblem};
    use crate::mesh::HexMesh;

    #[test]
    fn block_spmv_equals_csr_spmv_and_refills() {
        let m = HexMesh::structured_box([3, 2, 2], [0.0; 3], [1.0; 3]);
        let fixed = patch_nodes(&m, &["xmin"]);
        let mut a = stokes_matrix(&m, &StokesProblem::default(), &fixed);
        let mut b = Bsr4::from_csr(&a.view()).expect("fluid pattern is node-blocked");
        let x: Vec<f64> = (0..a.nrows()).map(|i| (i as f64 * 0.37).sin()).collect();
        let (mut y1, mut y2) = (vec![0.0; a.nrows()], vec![0.0; a.nrows()]);
        for round in 0..2 {
            a.spmv(&x, &mut y1);
            b.spmv(&x, &mut y2);
            let err = y1
                .iter()
                .zip(&y2)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-12, "round {round}: {err}");
            a.val_mut()
                .iter_mut()
                .enumerate()
                .for_each(|(i, v)| *v += i as f64 * 1e-3);
            b.refill(&a.view());
        }
        // A scalar Laplacian is not node-blocked.
        let l = crate::linalg::testing::lap1d(8);
        assert!(Bsr4::from_csr(&l.view()).is_none());
    }
}
