//! Compressed sparse row matrices: an owned [`CsrMatrix`] and a borrowed
//! [`CsrRef`] over caller-owned arrays (the fluid solver's own
//! `row_ptr: Vec<usize>, col: Vec<u32>, values: Vec<f64>` layout), with
//! parallel SpMV, transpose and the sparse product used for Galerkin
//! operators.
//!
//! Invariant (checked by the constructors): `row_ptr` has `nrows + 1`
//! non-decreasing entries starting at 0, column indices of a row are
//! strictly increasing and `< ncols`, and `col.len() == val.len() ==
//! row_ptr[nrows]`. u32 columns halve the index traffic of SpMV; every
//! matrix here has fewer than 2^32 columns.

use rayon::prelude::*;

use super::LinalgError;

/// Rows per rayon task in row-parallel loops: large enough to amortise the
/// task, small enough to balance two threads on uneven rows.
const ROW_CHUNK: usize = 1024;

/// A borrowed CSR matrix.
#[derive(Clone, Copy, Debug)]
pub struct CsrRef<'a> {
    nrows: usize,
    ncols: usize,
    row_ptr: &'a [usize],
    col: &'a [u32],
    val: &'a [f64],
}

/// An owned CSR matrix.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CsrMatrix {
    nrows: usize,
    ncols: usize,
    row_ptr: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
}

fn check(
    nrows: usize,
    ncols: usize,
    row_ptr: &[usize],
    col: &[u32],
    val: &[f64],
) -> Result<(), LinalgError> {
    if row_ptr.len() != nrows + 1 || row_ptr[0] != 0 {
        return Err(LinalgError::BadRowPointer {
            expected_len: nrows + 1,
            len: row_ptr.len(),
        });
    }
    let nnz = row_ptr[nrows];
    if col.len() != nnz || val.len() != nnz {
        return Err(LinalgError::LengthMismatch {
            what: "col/val against row_ptr[nrows]",
            expected: nnz,
            found: col.len().min(val.len()),
        });
    }
    if ncols > u32::MAX as usize {
        return Err(LinalgError::TooLarge { ncols });
    }
    let bad = (0..nrows).into_par_iter().find_first(|&r| {
        let (a, b) = (row_ptr[r], row_ptr[r + 1]);
        if b < a || b > nnz {
            return true;
        }
        let c = &col[a..b];
        c.windows(2).any(|w| w[0] >= w[1]) || c.last().is_some_and(|&l| l as usize >= ncols)
    });
    match bad {
        Some(row) => Err(LinalgError::BadRow { row, ncols }),
        None => Ok(()),
    }
}

impl<'a> CsrRef<'a> {
    /// A checked view of raw CSR arrays.
    pub fn new(
        nrows: usize,
        ncols: usize,
        row_ptr: &'a [usize],
        col: &'a [u32],
        val: &'a [f64],
    ) -> Result<Self, LinalgError> {
        check(nrows, ncols, row_ptr, col, val)?;
        Ok(CsrRef {
            nrows,
            ncols,
            row_ptr,
            col,
            val,
        })
    }

    /// A view of arrays the caller has checked before ([`CsrRef::new`] on
    /// the same pattern): the check reads every column index, 2 % of a
    /// 96x32x32 fluid run when repeated per solve.
    pub(crate) fn new_prechecked(
        nrows: usize,
        ncols: usize,
        row_ptr: &'a [usize],
        col: &'a [u32],
        val: &'a [f64],
    ) -> Self {
        debug_assert!(check(nrows, ncols, row_ptr, col, val).is_ok());
        assert!(
            row_ptr.len() == nrows + 1 && val.len() == col.len(),
            "CsrRef::new_prechecked: array lengths"
        );
        CsrRef {
            nrows,
            ncols,
            row_ptr,
            col,
            val,
        }
    }

    pub fn nrows(&self) -> usize {
        self.nrows
    }
    pub fn ncols(&self) -> usize {
        self.ncols
    }
    pub fn nnz(&self) -> usize {
        self.col.len()
    }
    pub fn row_ptr(&self) -> &'a [usize] {
        self.row_ptr
    }
    pub fn col(&self) -> &'a [u32] {
        self.col
    }
    pub fn val(&self) -> &'a [f64] {
        self.val
    }

    /// Columns and values of row `r`.
    #[inline]
    pub fn row(&self, r: usize) -> (&'a [u32], &'a [f64]) {
        let (a, b) = (self.row_ptr[r], self.row_ptr[r + 1]);
        (&self.col[a..b], &self.val[a..b])
    }

    /// An owned copy.
    pub fn to_owned(&self) -> CsrMatrix {
        CsrMatrix {
            nrows: self.nrows,
            ncols: self.ncols,
            row_ptr: self.row_ptr.to_vec(),
            col: self.col.to_vec(),
            val: self.val.to_vec(),
        }
    }

    /// Same shape and column pattern as `o`.
    pub fn same_pattern(&self, o: &CsrRef) -> bool {
        self.nrows == o.nrows
            && self.ncols == o.ncols
            && self.row_ptr == o.row_ptr
            && self.col == o.col
    }

    /// `y = A x`, parallel over rows.
    pub fn spmv(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), self.ncols, "spmv: x has the wrong length");
        assert_eq!(y.len(), self.nrows, "spmv: y has the wrong length");
        y.par_chunks_mut(ROW_CHUNK).enumerate().for_each(|(c, ys)| {
            let r0 = c * ROW_CHUNK;
            for (k, yr) in ys.iter_mut().enumerate() {
                let (cols, vals) = self.row(r0 + k);
                *yr = dot_sparse(cols, vals, x);
            }
        });
    }

    /// `r = b - A x`, parallel over rows.
    pub fn residual(&self, b: &[f64], x: &[f64], r: &mut [f64]) {
        assert_eq!(x.len(), self.ncols, "residual: x has the wrong length");
        assert!(
            b.len() == self.nrows && r.len() == self.nrows,
            "residual: b/r have the wrong length"
        );
        r.par_chunks_mut(ROW_CHUNK)
            .zip(b.par_chunks(ROW_CHUNK))
            .enumerate()
            .for_each(|(c, (rs, bs))| {
                let r0 = c * ROW_CHUNK;
                for (k, (rr, &br)) in rs.iter_mut().zip(bs).enumerate() {
                    let (cols, vals) = self.row(r0 + k);
                    *rr = br - dot_sparse(cols, vals, x);
                }
            });
    }

    /// `y += alpha A x`, parallel over rows.
    pub fn spmv_add(&self, alpha: f64, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), self.ncols, "spmv_add: x has the wrong length");
        assert_eq!(y.len(), self.nrows, "spmv_add: y has the wrong length");
        y.par_chunks_mut(ROW_CHUNK).enumerate().for_each(|(c, ys)| {
            let r0 = c * ROW_CHUNK;
            for (k, yr) in ys.iter_mut().enumerate() {
                let (cols, vals) = self.row(r0 + k);
                *yr += alpha * dot_sparse(cols, vals, x);
            }
        });
    }

    /// The diagonal (0 where a row stores no diagonal entry).
    pub fn diagonal(&self) -> Vec<f64> {
        (0..self.nrows.min(self.ncols))
            .into_par_iter()
            .map(|r| {
                let (cols, vals) = self.row(r);
                cols.binary_search(&(r as u32))
                    .map(|k| vals[k])
                    .unwrap_or(0.0)
            })
            .collect()
    }

    /// Position in `col`/`val` of the diagonal entry of every row.
    pub fn diagonal_positions(&self) -> Result<Vec<usize>, LinalgError> {
        (0..self.nrows)
            .map(|r| {
                let (cols, _) = self.row(r);
                cols.binary_search(&(r as u32))
                    .map(|k| self.row_ptr[r] + k)
                    .map_err(|_| LinalgError::MissingDiagonal { row: r })
            })
            .collect()
    }

    /// `A^T` (counting sort by column: columns of the result come out sorted).
    pub fn transpose(&self) -> CsrMatrix {
        let (m, n) = (self.nrows, self.ncols);
        let mut row_ptr = vec![0usize; n + 1];
        for &c in self.col {
            row_ptr[c as usize + 1] += 1;
        }
        for i in 0..n {
            row_ptr[i + 1] += row_ptr[i];
        }
        let mut next = row_ptr.clone();
        let mut col = vec![0u32; self.nnz()];
        let mut val = vec![0.0; self.nnz()];
        for r in 0..m {
            let (cols, vals) = self.row(r);
            for (&c, &v) in cols.iter().zip(vals) {
                let p = next[c as usize];
                col[p] = r as u32;
                val[p] = v;
                next[c as usize] += 1;
            }
        }
        CsrMatrix {
            nrows: n,
            ncols: m,
            row_ptr,
            col,
            val,
        }
    }

    /// `A B` by Gustavson's row-by-row algorithm, parallel over blocks of
    /// rows (each block with its own dense accumulator of length `B.ncols`).
    pub fn matmul(&self, b: &CsrRef) -> Result<CsrMatrix, LinalgError> {
        if self.ncols != b.nrows {
            return Err(LinalgError::DimensionMismatch {
                op: "matmul",
                left: (self.nrows, self.ncols),
                right: (b.nrows, b.ncols),
            });
        }
        let nb = b.ncols;
        let blocks = row_blocks(self.row_ptr, 4 * rayon::current_num_threads().max(1));
        let parts: Vec<(Vec<usize>, Vec<u32>, Vec<f64>)> = blocks
            .par_iter()
            .map(|&(r0, r1)| {
                let mut acc = vec![0.0f64; nb];
                let mut mark = vec![u32::MAX; nb];
                let mut lens = Vec::with_capacity(r1 - r0);
                let mut col = Vec::new();
                let mut val = Vec::new();
                let mut cols_row: Vec<u32> = Vec::new();
                for r in r0..r1 {
                    cols_row.clear();
                    let (ac, av) = self.row(r);
                    for (&k, &a) in ac.iter().zip(av) {
                        let (bc, bv) = b.row(k as usize);
                        for (&j, &bb) in bc.iter().zip(bv) {
                            let j = j as usize;
                            if mark[j] != r as u32 {
                                mark[j] = r as u32;
                                acc[j] = 0.0;
                                cols_row.push(j as u32);
                            }
                            acc[j] += a * bb;
                        }
                    }
                    cols_row.sort_unstable();
                    lens.push(cols_row.len());
                    col.extend_from_slice(&cols_row);
                    val.extend(cols_row.iter().map(|&j| acc[j as usize]));
                }
                (lens, col, val)
            })
            .collect();
        Ok(concat_rows(self.nrows, nb, parts))
    }

    /// `A B` into `c`, whose pattern must contain that of the product (as
    /// returned by an earlier [`CsrRef::matmul`] of matrices with the same
    /// patterns): only values are computed, no sorting or allocation per row.
    pub fn matmul_numeric(&self, b: &CsrRef, c: &mut CsrMatrix) -> Result<(), LinalgError> {
        if self.ncols != b.nrows || c.nrows != self.nrows || c.ncols != b.ncols {
            return Err(LinalgError::DimensionMismatch {
                op: "matmul_numeric",
                left: (self.nrows, self.ncols),
                right: (b.nrows, b.ncols),
            });
        }
        let nb = b.ncols;
        let row_ptr = &c.row_ptr;
        let col = &c.col;
        let blocks = row_blocks(self.row_ptr, 4 * rayon::current_num_threads().max(1));
        // Split c's values into the disjoint ranges of the blocks.
        let mut slices: Vec<(usize, usize, &mut [f64])> = Vec::with_capacity(blocks.len());
        let mut rest: &mut [f64] = &mut c.val;
        let mut consumed = 0;
        for &(r0, r1) in &blocks {
            let (head, tail) = rest.split_at_mut(row_ptr[r1] - consumed);
            consumed = row_ptr[r1];
            slices.push((r0, r1, head));
            rest = tail;
        }
        let missing = slices
            .into_par_iter()
            .map(|(r0, r1, vals)| {
                let mut pos = vec![u32::MAX; nb];
                let base = row_ptr[r0];
                for r in r0..r1 {
                    let (p0, p1) = (row_ptr[r], row_ptr[r + 1]);
                    for p in p0..p1 {
                        pos[col[p] as usize] = (p - base) as u32;
                        vals[p - base] = 0.0;
                    }
                    let (ac, av) = self.row(r);
                    for (&k, &a) in ac.iter().zip(av) {
                        let (bc, bv) = b.row(k as usize);
                        for (&j, &bb) in bc.iter().zip(bv) {
                            let q = pos[j as usize];
                            if q == u32::MAX
                                || (q as usize) < p0 - base
                                || (q as usize) >= p1 - base
                            {
                                return Some(r);
                            }
                            vals[q as usize] += a * bb;
                        }
                    }
                    for p in p0..p1 {
                        pos[col[p] as usize] = u32::MAX;
                    }
                }
                None
            })
            .find_any(|m| m.is_some())
            .flatten();
        match missing {
            Some(row) => Err(LinalgError::PatternMismatch { row }),
            None => Ok(()),
        }
    }
}

/// `sum_k vals[k] x[cols[k]]`.
#[inline(always)]
fn dot_sparse(cols: &[u32], vals: &[f64], x: &[f64]) -> f64 {
    // Two accumulators break the add dependency chain.
    let mut s0 = 0.0;
    let mut s1 = 0.0;
    let n2 = cols.len() / 2 * 2;
    let mut k = 0;
    while k < n2 {
        // SAFETY-free indexing: bounds are checked by the matrix invariant
        // at construction; the compiler keeps the checks on x.
        s0 += vals[k] * x[cols[k] as usize];
        s1 += vals[k + 1] * x[cols[k + 1] as usize];
        k += 2;
    }
    if k < cols.len() {
        s0 += vals[k] * x[cols[k] as usize];
    }
    s0 + s1
}

/// Splits rows into about `parts` contiguous blocks of similar nonzero counts.
pub(crate) fn row_blocks(row_ptr: &[usize], parts: usize) -> Vec<(usize, usize)> {
    let n = row_ptr.len() - 1;
    let nnz = row_ptr[n];
    let parts = parts.max(1).min(n.max(1));
    let mut out = Vec::with_capacity(parts);
    let mut r0 = 0;
    for p in 1..=parts {
        let target = nnz * p / parts;
        let mut r1 = if p == parts {
            n
        } else {
            row_ptr.partition_point(|&v| v < target).min(n)
        };
        r1 = r1.max(r0);
        if r1 > r0 || (p == parts && r0 < n) {
            out.push((r0, r1));
            r0 = r1;
        }
    }
    if out.is_empty() {
        out.push((0, n));
    }
    out
}

fn concat_rows(
    nrows: usize,
    ncols: usize,
    parts: Vec<(Vec<usize>, Vec<u32>, Vec<f64>)>,
) -> CsrMatrix {
    let nnz: usize = parts.iter().map(|p| p.1.len()).sum();
    let mut row_ptr = Vec::with_capacity(nrows + 1);
    row_ptr.push(0);
    let mut col = Vec::with_capacity(nnz);
    let mut val = Vec::with_capacity(nnz);
    for (lens, c, v) in parts {
        for l in lens {
            row_ptr.push(row_ptr.last().unwrap() + l);
        }
        col.extend_from_slice(&c);
        val.extend_from_slice(&v);
    }
    debug_assert_eq!(row_ptr.len(), nrows + 1);
    CsrMatrix {
        nrows,
        ncols,
        row_ptr,
        col,
        val,
    }
}

impl CsrMatrix {
    /// A checked matrix from raw arrays.
    pub fn new(
        nrows: usize,
        ncols: usize,
        row_ptr: Vec<usize>,
        col: Vec<u32>,
        val: Vec<f64>,
    ) -> Result<Self, LinalgError> {
        check(nrows, ncols, &row_ptr, &col, &val)?;
        Ok(CsrMatrix {
            nrows,
            ncols,
            row_ptr,
            col,
            val,
        })
    }

    /// Arrays known to satisfy the invariant (built inside this module tree).
    pub(crate) fn from_parts_unchecked(
        nrows: usize,
        ncols: usize,
        row_ptr: Vec<usize>,
        col: Vec<u32>,
        val: Vec<f64>,
    ) -> Self {
        debug_assert!(check(nrows, ncols, &row_ptr, &col, &val).is_ok());
        CsrMatrix {
            nrows,
            ncols,
            row_ptr,
            col,
            val,
        }
    }

    /// From `(row, col, value)` triplets; duplicates are summed.
    pub fn from_triplets(
        nrows: usize,
        ncols: usize,
        t: &[(usize, usize, f64)],
    ) -> Result<Self, LinalgError> {
        if let Some(&(r, c, _)) = t.iter().find(|&&(r, c, _)| r >= nrows || c >= ncols) {
            return Err(LinalgError::EntryOutOfBounds {
                row: r,
                col: c,
                nrows,
                ncols,
            });
        }
        let mut row_ptr = vec![0usize; nrows + 1];
        for &(r, _, _) in t {
            row_ptr[r + 1] += 1;
        }
        for i in 0..nrows {
            row_ptr[i + 1] += row_ptr[i];
        }
        let mut next = row_ptr.clone();
        let mut tmp: Vec<(u32, f64)> = vec![(0, 0.0); t.len()];
        for &(r, c, v) in t {
            tmp[next[r]] = (c as u32, v);
            next[r] += 1;
        }
        let mut out_ptr = Vec::with_capacity(nrows + 1);
        out_ptr.push(0);
        let mut col = Vec::with_capacity(t.len());
        let mut val = Vec::with_capacity(t.len());
        for r in 0..nrows {
            let row = &mut tmp[row_ptr[r]..row_ptr[r + 1]];
            row.sort_unstable_by_key(|e| e.0);
            for &(c, v) in row.iter() {
                if col.len() > *out_ptr.last().unwrap() && *col.last().unwrap() == c {
                    *val.last_mut().unwrap() += v;
                } else {
                    col.push(c);
                    val.push(v);
                }
            }
            out_ptr.push(col.len());
        }
        CsrMatrix::new(nrows, ncols, out_ptr, col, val)
    }

    /// The `n x n` identity.
    pub fn identity(n: usize) -> Self {
        CsrMatrix {
            nrows: n,
            ncols: n,
            row_ptr: (0..=n).collect(),
            col: (0..n as u32).collect(),
            val: vec![1.0; n],
        }
    }

    pub fn view(&self) -> CsrRef<'_> {
        CsrRef {
            nrows: self.nrows,
            ncols: self.ncols,
            row_ptr: &self.row_ptr,
            col: &self.col,
            val: &self.val,
        }
    }
    pub fn nrows(&self) -> usize {
        self.nrows
    }
    pub fn ncols(&self) -> usize {
        self.ncols
    }
    pub fn nnz(&self) -> usize {
        self.col.len()
    }
    pub fn row_ptr(&self) -> &[usize] {
        &self.row_ptr
    }
    pub fn col(&self) -> &[u32] {
        &self.col
    }
    pub fn val(&self) -> &[f64] {
        &self.val
    }
    /// Values, for refilling on a fixed pattern.
    pub fn val_mut(&mut self) -> &mut [f64] {
        &mut self.val
    }
    #[inline]
    pub fn row(&self, r: usize) -> (&[u32], &[f64]) {
        let (a, b) = (self.row_ptr[r], self.row_ptr[r + 1]);
        (&self.col[a..b], &self.val[a..b])
    }
    pub fn spmv(&self, x: &[f64], y: &mut [f64]) {
        self.view().spmv(x, y)
    }
    pub fn residual(&self, b: &[f64], x: &[f64], r: &mut [f64]) {
        self.view().residual(b, x, r)
    }
    pub fn diagonal(&self) -> Vec<f64> {
        self.view().diagonal()
    }
    pub fn transpose(&self) -> CsrMatrix {
        self.view().transpose()
    }
    pub fn matmul(&self, b: &CsrMatrix) -> Result<CsrMatrix, LinalgError> {
        self.view().matmul(&b.view())
    }
    /// Bytes held by the arrays.
    pub fn bytes(&self) -> usize {
        self.row_ptr.len() * 8 + self.col.len() * 4 + self.val.len() * 8
    }
    /// Sets every entry of row `r` to zero except the diagonal, set to `d`.
    pub fn set_identity_row(&mut self, r: usize, d: f64) {
        let (a, b) = (self.row_ptr[r], self.row_ptr[r + 1]);
        for p in a..b {
            self.val[p] = if self.col[p] as usize == r { d } else { 0.0 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dense(a: &CsrMatrix) -> Vec<Vec<f64>> {
        let mut d = vec![vec![0.0; a.ncols()]; a.nrows()];
        for r in 0..a.nrows() {
            let (c, v) = a.row(r);
            for (&j, &x) in c.iter().zip(v) {
                d[r][j as usize] = x;
            }
        }
        d
    }

    /// A deterministic pseudo-random sparse matrix.
    fn random(m: usize, n: usize, per_row: usize, seed: u64) -> CsrMatrix {
        let mut s = seed;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let mut t = Vec::new();
        for r in 0..m {
            for _ in 0..per_row {
                let c = (next() % n as u64) as usize;
                let v = (next() % 1000) as f64 / 250.0 - 2.0;
                t.push((r, c, v));
            }
        }
        CsrMatrix::from_triplets(m, n, &t).unwrap()
    }

    #[test]
    fn triplets_sum_duplicates_and_spmv_matches_dense() {
        let a =
            CsrMatrix::from_triplets(2, 3, &[(0, 2, 1.0), (0, 0, 2.0), (0, 2, 3.0), (1, 1, -1.0)])
                .unwrap();
        assert_eq!(a.row_ptr(), &[0, 2, 3]);
        assert_eq!(a.col(), &[0, 2, 1]);
        assert_eq!(a.val(), &[2.0, 4.0, -1.0]);
        let b = random(3000, 2000, 7, 11);
        let x: Vec<f64> = (0..2000).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut y = vec![0.0; 3000];
        b.spmv(&x, &mut y);
        let d = dense(&b);
        for r in 0..3000 {
            let e: f64 = (0..2000).map(|j| d[r][j] * x[j]).sum();
            assert!((e - y[r]).abs() < 1e-12, "row {r}");
        }
        let mut res = vec![0.0; 3000];
        let rhs = vec![1.0; 3000];
        b.residual(&rhs, &x, &mut res);
        assert!(res
            .iter()
            .zip(&y)
            .all(|(r, y)| (r - (1.0 - y)).abs() < 1e-12));
    }

    #[test]
    fn transpose_and_matmul_match_dense() {
        let a = random(300, 200, 5, 3);
        let b = random(200, 250, 4, 5);
        let at = a.transpose();
        let (da, dat) = (dense(&a), dense(&at));
        for i in 0..300 {
            for j in 0..200 {
                assert_eq!(da[i][j], dat[j][i]);
            }
        }
        let c = a.matmul(&b).unwrap();
        let (db, dc) = (dense(&b), dense(&c));
        for i in 0..300 {
            for j in 0..250 {
                let e: f64 = (0..200).map(|k| da[i][k] * db[k][j]).sum();
                assert!((e - dc[i][j]).abs() < 1e-12);
            }
        }
        // Numeric refill on the same pattern with new values.
        let mut a2 = a.clone();
        a2.val_mut().iter_mut().for_each(|v| *v *= 2.0);
        let mut c2 = c.clone();
        a2.view().matmul_numeric(&b.view(), &mut c2).unwrap();
        assert!(c2
            .val()
            .iter()
            .zip(c.val())
            .all(|(x, y)| (x - 2.0 * y).abs() < 1e-12));
        assert!(a.matmul(&random(100, 10, 2, 1)).is_err());
    }

    #[test]
    fn bad_arrays_are_rejected_with_the_row() {
        let e = CsrMatrix::new(2, 2, vec![0, 2, 3], vec![1, 0, 1], vec![1.0; 3]).unwrap_err();
        assert!(matches!(e, LinalgError::BadRow { row: 0, .. }), "{e}");
        let e = CsrMatrix::new(2, 2, vec![0, 1, 2], vec![0, 2], vec![1.0; 2]).unwrap_err();
        assert!(matches!(e, LinalgError::BadRow { row: 1, .. }), "{e}");
        assert!(CsrMatrix::from_triplets(2, 2, &[(2, 0, 1.0)]).is_err());
    }

    #[test]
    fn row_blocks_cover_all_rows() {
        let a = random(1000, 50, 3, 9);
        for parts in [1, 3, 8, 2000] {
            let b = row_blocks(a.row_ptr(), parts);
            assert_eq!(b[0].0, 0);
            assert_eq!(b.last().unwrap().1, 1000);
            assert!(b.windows(2).all(|w| w[0].1 == w[1].0 && w[0].0 < w[0].1));
        }
    }
}
