//! Krylov solvers: preconditioned conjugate gradients for SPD systems
//! (optionally on the complement of a known null vector) and restarted
//! flexible GMRES, whose preconditioner may change from one iteration to
//! the next (inner Krylov solves, V-cycles of a nonsymmetric operator).
//!
//! Convergence is measured on the true (unpreconditioned) residual:
//! `||b - A x||_2 <= rtol ||b||_2`.

use rayon::prelude::*;

use super::csr::{CsrMatrix, CsrRef};
use super::LinalgError;

/// `y = A x` for a square operator.
pub trait LinearOperator {
    fn nrows(&self) -> usize;
    fn apply(&self, x: &[f64], y: &mut [f64]);
}

/// `z = M^{-1} r`: one application of a preconditioner. `&self` so the same
/// object serves nested solves; implementations keep scratch internally.
pub trait Preconditioner {
    fn apply(&self, r: &[f64], z: &mut [f64]);
}

impl LinearOperator for CsrRef<'_> {
    fn nrows(&self) -> usize {
        CsrRef::nrows(self)
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.spmv(x, y)
    }
}

impl LinearOperator for CsrMatrix {
    fn nrows(&self) -> usize {
        CsrMatrix::nrows(self)
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.spmv(x, y)
    }
}

impl<F: Fn(&[f64], &mut [f64])> Preconditioner for F {
    fn apply(&self, r: &[f64], z: &mut [f64]) {
        self(r, z)
    }
}

/// `z = r`.
#[derive(Clone, Copy, Debug, Default)]
pub struct IdentityPreconditioner;

impl Preconditioner for IdentityPreconditioner {
    fn apply(&self, r: &[f64], z: &mut [f64]) {
        z.copy_from_slice(r)
    }
}

/// Stopping and restart settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KrylovParams {
    /// Relative tolerance on the true residual, `||r|| <= rtol ||b||`. Default 1e-8.
    pub rtol: f64,
    /// Iteration limit (total, over restarts). Default 500.
    pub max_iter: usize,
    /// FGMRES restart length (ignored by PCG). Default 50.
    pub restart: usize,
}

impl Default for KrylovParams {
    fn default() -> Self {
        KrylovParams {
            rtol: 1e-8,
            max_iter: 500,
            restart: 50,
        }
    }
}

/// What a solve did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct KrylovStats {
    pub iterations: usize,
    /// `||b - A x|| / ||b||` at exit.
    pub relative_residual: f64,
    /// Relative residual after every iteration (PCG: recurrence residual;
    /// FGMRES: the least-squares estimate).
    pub history: Vec<f64>,
}

const VCHUNK: usize = 8192;

/// Chunk partials summed in chunk order: the same result for any thread
/// schedule (rayon's `sum` combines in the order work was stolen).
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let parts: Vec<f64> = a
        .par_chunks(VCHUNK)
        .zip(b.par_chunks(VCHUNK))
        .map(|(x, y)| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>())
        .collect();
    parts.iter().sum()
}

pub(crate) fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// `y += alpha x`.
pub(crate) fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    y.par_chunks_mut(VCHUNK)
        .zip(x.par_chunks(VCHUNK))
        .for_each(|(ys, xs)| ys.iter_mut().zip(xs).for_each(|(y, x)| *y += alpha * x));
}

/// Removes from `v` its component along the unit vector `n`.
fn project_out(n: Option<&[f64]>, v: &mut [f64]) {
    if let Some(n) = n {
        let c = dot(n, v);
        axpy(-c, n, v);
    }
}

/// Preconditioned conjugate gradients for SPD `a` and a symmetric positive
/// (semi-)definite preconditioner, starting from the given `x`.
///
/// With `null_space = Some(n)` (a unit vector with `A n = 0`, e.g. the
/// normalised constant of a pure-Neumann Laplacian) `b` must be consistent;
/// `b`, every residual and every preconditioned residual are projected onto
/// the complement of `n`, and so is the returned `x`.
pub fn pcg(
    a: &dyn LinearOperator,
    m: &dyn Preconditioner,
    b: &[f64],
    x: &mut [f64],
    params: &KrylovParams,
    null_space: Option<&[f64]>,
) -> Result<KrylovStats, LinalgError> {
    let n = a.nrows();
    if b.len() != n || x.len() != n {
        return Err(LinalgError::LengthMismatch {
            what: "pcg: b/x against the operator",
            expected: n,
            found: b.len().min(x.len()),
        });
    }
    let solver = "PCG";
    let mut b_proj = b.to_vec();
    project_out(null_space, &mut b_proj);
    project_out(null_space, x);
    let bnorm = norm(&b_proj);
    let mut stats = KrylovStats::default();
    if bnorm == 0.0 {
        x.iter_mut().for_each(|v| *v = 0.0);
        return Ok(stats);
    }
    let mut r = vec![0.0; n];
    a.apply(x, &mut r);
    r.par_iter_mut().zip(&b_proj).for_each(|(r, b)| *r = b - *r);
    project_out(null_space, &mut r);
    let mut z = vec![0.0; n];
    m.apply(&r, &mut z);
    project_out(null_space, &mut z);
    let mut p = z.clone();
    let mut q = vec![0.0; n];
    let mut rz = dot(&r, &z);
    let mut rel = norm(&r) / bnorm;
    while rel > params.rtol && stats.iterations < params.max_iter {
        a.apply(&p, &mut q);
        let pq = dot(&p, &q);
        if !pq.is_finite() || !rz.is_finite() {
            return Err(LinalgError::NonFinite {
                solver,
                iterations: stats.iterations,
            });
        }
        if pq <= 0.0 {
            return Err(LinalgError::Breakdown {
                solver,
                iterations: stats.iterations,
                reason: "p^T A p <= 0: operator not positive definite",
            });
        }
        let alpha = rz / pq;
        axpy(alpha, &p, x);
        axpy(-alpha, &q, &mut r);
        stats.iterations += 1;
        rel = norm(&r) / bnorm;
        stats.history.push(rel);
        if rel <= params.rtol {
            break;
        }
        m.apply(&r, &mut z);
        project_out(null_space, &mut z);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        p.par_chunks_mut(VCHUNK)
            .zip(z.par_chunks(VCHUNK))
            .for_each(|(ps, zs)| ps.iter_mut().zip(zs).for_each(|(p, z)| *p = z + beta * *p));
    }
    project_out(null_space, x);
    // The recurrence residual drifts from the true one; report the truth.
    a.apply(x, &mut q);
    let true_rel = q
        .iter()
        .zip(&b_proj)
        .map(|(q, b)| (b - q) * (b - q))
        .sum::<f64>()
        .sqrt()
        / bnorm;
    stats.relative_residual = true_rel;
    if !true_rel.is_finite() {
        return Err(LinalgError::NonFinite {
            solver,
            iterations: stats.iterations,
        });
    }
    if rel > params.rtol {
        return Err(LinalgError::NotConverged {
            solver,
            iterations: stats.iterations,
            rtol: params.rtol,
            reached: true_rel,
        });
    }
    Ok(stats)
}

/// Vectors of [`fgmres_in`] kept between solves of the same size: a fresh
/// 3.4 MB vector per Krylov iteration (96x32x32) costs page faults.
#[derive(Debug, Default)]
pub struct FgmresWorkspace {
    v: Vec<Vec<f64>>,
    z: Vec<Vec<f64>>,
    w: Vec<f64>,
}

impl FgmresWorkspace {
    /// Drops vectors of another size; `v` gets its first vector.
    fn prepare(&mut self, n: usize) {
        for set in [&mut self.v, &mut self.z] {
            set.retain(|x| x.len() == n);
        }
        if self.w.len() != n {
            self.w = vec![0.0; n];
        }
        grow(&mut self.v, 1, n);
    }
}

/// At least `len` vectors of length `n` (allocated when first needed: a
/// solve that converges in 12 iterations touches 13, not `restart`).
fn grow(set: &mut Vec<Vec<f64>>, len: usize, n: usize) {
    while set.len() < len {
        set.push(vec![0.0; n]);
    }
}

/// `h[i] = v_i . w` for `i < h.len()` and returns `w . w`, in one pass over
/// the vectors (a chunk of `w` stays in cache). Chunk partials are summed in
/// chunk order: the result does not depend on the thread schedule.
fn multi_dot(v: &[Vec<f64>], w: &[f64], h: &mut [f64]) -> f64 {
    let k = h.len();
    let parts: Vec<Vec<f64>> = w
        .par_chunks(VCHUNK)
        .enumerate()
        .map(|(c, wc)| {
            let r0 = c * VCHUNK;
            let mut p = vec![0.0; k + 1];
            for (i, vi) in v[..k].iter().enumerate() {
                p[i] = vi[r0..r0 + wc.len()]
                    .iter()
                    .zip(wc)
                    .map(|(a, b)| a * b)
                    .sum();
            }
            p[k] = wc.iter().map(|a| a * a).sum();
            p
        })
        .collect();
    h.iter_mut().for_each(|x| *x = 0.0);
    let mut ww = 0.0;
    for p in &parts {
        for (x, q) in h.iter_mut().zip(p) {
            *x += q;
        }
        ww += p[k];
    }
    ww
}

/// `w += alpha sum_i c_i v_i` in one pass.
fn multi_axpy(alpha: f64, c: &[f64], v: &[Vec<f64>], w: &mut [f64]) {
    w.par_chunks_mut(VCHUNK).enumerate().for_each(|(ch, wc)| {
        let (r0, len) = (ch * VCHUNK, wc.len());
        for (ci, vi) in c.iter().zip(v) {
            let a = alpha * ci;
            for (x, y) in wc.iter_mut().zip(&vi[r0..r0 + len]) {
                *x += a * y;
            }
        }
    });
}

/// Restarted flexible GMRES with right preconditioning (Saad 1993): the
/// iterate is updated from the preconditioned directions `z_j = M_j^{-1}
/// v_j`, so `M` may vary between iterations. Starts from the given `x`.
pub fn fgmres(
    a: &dyn LinearOperator,
    m: &dyn Preconditioner,
    b: &[f64],
    x: &mut [f64],
    params: &KrylovParams,
) -> Result<KrylovStats, LinalgError> {
    fgmres_in(&mut FgmresWorkspace::default(), a, m, b, x, params)
}

/// [`fgmres`] with its vectors in `ws` (reused across calls).
///
/// Orthogonalisation is classical Gram–Schmidt in two fused passes (all
/// inner products, then all updates), repeated once when the new vector
/// lost most of its norm ("twice is enough", Giraud et al. 2005): 2k + 3
/// vector passes at iteration k where modified Gram–Schmidt needs ~5k.
pub fn fgmres_in(
    ws: &mut FgmresWorkspace,
    a: &dyn LinearOperator,
    m: &dyn Preconditioner,
    b: &[f64],
    x: &mut [f64],
    params: &KrylovParams,
) -> Result<KrylovStats, LinalgError> {
    let n = a.nrows();
    if b.len() != n || x.len() != n {
        return Err(LinalgError::LengthMismatch {
            what: "fgmres: b/x against the operator",
            expected: n,
            found: b.len().min(x.len()),
        });
    }
    let solver = "FGMRES";
    let mut stats = KrylovStats::default();
    let bnorm = norm(b);
    if bnorm == 0.0 {
        x.iter_mut().for_each(|v| *v = 0.0);
        return Ok(stats);
    }
    let mr = params.restart.max(1);
    ws.prepare(n);
    let FgmresWorkspace { v, z, w } = ws;
    let mut h = vec![vec![0.0; mr]; mr + 1];
    let mut hk = vec![0.0; mr + 1];
    let mut ck = vec![0.0; mr + 1];
    let (mut cs, mut sn, mut g) = (vec![0.0; mr], vec![0.0; mr], vec![0.0; mr + 1]);
    loop {
        // True residual at the (re)start.
        let r = &mut v[0];
        a.apply(x, r);
        r.par_iter_mut().zip(b).for_each(|(r, b)| *r = b - *r);
        let beta = norm(r);
        stats.relative_residual = beta / bnorm;
        if !beta.is_finite() {
            return Err(LinalgError::NonFinite {
                solver,
                iterations: stats.iterations,
            });
        }
        if stats.relative_residual <= params.rtol {
            return Ok(stats);
        }
        if stats.iterations >= params.max_iter {
            return Err(LinalgError::NotConverged {
                solver,
                iterations: stats.iterations,
                rtol: params.rtol,
                reached: stats.relative_residual,
            });
        }
        r.par_iter_mut().for_each(|e| *e /= beta);
        g.iter_mut().for_each(|e| *e = 0.0);
        g[0] = beta;
        let mut k = 0;
        while k < mr && stats.iterations < params.max_iter {
            grow(z, k + 1, n);
            m.apply(&v[k], &mut z[k]);
            a.apply(&z[k], w);
            // Classical Gram–Schmidt against v_0..v_k, twice if needed.
            let hcol = &mut hk[..k + 1];
            let w0 = multi_dot(v, w, hcol).sqrt();
            multi_axpy(-1.0, hcol, v, w);
            let mut wn = norm(w);
            if wn < 0.5 * w0 {
                let c = &mut ck[..k + 1];
                multi_dot(v, w, c);
                multi_axpy(-1.0, c, v, w);
                for (hi, ci) in hcol.iter_mut().zip(c.iter()) {
                    *hi += ci;
                }
                wn = norm(w);
            }
            for (i, hi) in hcol.iter().enumerate() {
                h[i][k] = *hi;
            }
            if !wn.is_finite() {
                return Err(LinalgError::NonFinite {
                    solver,
                    iterations: stats.iterations,
                });
            }
            h[k + 1][k] = wn;
            for i in 0..k {
                let t = cs[i] * h[i][k] + sn[i] * h[i + 1][k];
                h[i + 1][k] = -sn[i] * h[i][k] + cs[i] * h[i + 1][k];
                h[i][k] = t;
            }
            let d = h[k][k].hypot(h[k + 1][k]);
            (cs[k], sn[k]) = if d == 0.0 {
                (1.0, 0.0)
            } else {
                (h[k][k] / d, h[k + 1][k] / d)
            };
            h[k][k] = d;
            h[k + 1][k] = 0.0;
            g[k + 1] = -sn[k] * g[k];
            g[k] *= cs[k];
            stats.iterations += 1;
            k += 1;
            let est = g[k].abs() / bnorm;
            stats.history.push(est);
            if est <= params.rtol || wn == 0.0 {
                break;
            }
            let inv = 1.0 / wn;
            grow(v, k + 1, n);
            v[k].par_iter_mut()
                .zip(w.par_iter())
                .for_each(|(vk, wi)| *vk = wi * inv);
        }
        // x += Z y with H y = g (upper triangular k x k).
        let mut y = vec![0.0; k];
        for i in (0..k).rev() {
            let mut s = g[i];
            for j in i + 1..k {
                s -= h[i][j] * y[j];
            }
            if h[i][i] == 0.0 {
                return Err(LinalgError::Breakdown {
                    solver,
                    iterations: stats.iterations,
                    reason: "singular Hessenberg matrix",
                });
            }
            y[i] = s / h[i][i];
        }
        multi_axpy(1.0, &y, z, x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::linalg::testing::lap1d;

    #[test]
    fn cg_converges_in_at_most_n_steps_and_reports_true_residual() {
        let a = lap1d(50);
        let b: Vec<f64> = (0..50).map(|i| (i as f64).cos()).collect();
        let mut x = vec![0.0; 50];
        let s = pcg(
            &a,
            &IdentityPreconditioner,
            &b,
            &mut x,
            &KrylovParams {
                rtol: 1e-10,
                ..Default::default()
            },
            None,
        )
        .unwrap();
        assert!(s.iterations <= 50 + 5, "{}", s.iterations);
        let mut r = vec![0.0; 50];
        a.residual(&b, &x, &mut r);
        assert!(norm(&r) / norm(&b) < 1e-9);
        assert!((norm(&r) / norm(&b) - s.relative_residual).abs() < 1e-12);
    }

    #[test]
    fn cg_reports_non_convergence() {
        let a = lap1d(400);
        let b = vec![1.0; 400];
        let mut x = vec![0.0; 400];
        let e = pcg(
            &a,
            &IdentityPreconditioner,
            &b,
            &mut x,
            &KrylovParams {
                rtol: 1e-12,
                max_iter: 10,
                restart: 1,
            },
            None,
        )
        .unwrap_err();
        assert!(
            matches!(e, LinalgError::NotConverged { iterations: 10, .. }),
            "{e}"
        );
    }

    #[test]
    fn fgmres_solves_nonsymmetric_system_with_restarts() {
        // Convection-diffusion in 1D: tridiag(-1-c, 2, -1+c).
        let n = 200;
        let c = 0.4;
        let mut t = Vec::new();
        for i in 0..n {
            t.push((i, i, 2.0));
            if i > 0 {
                t.push((i, i - 1, -1.0 - c));
            }
            if i + 1 < n {
                t.push((i, i + 1, -1.0 + c));
            }
        }
        let a = CsrMatrix::from_triplets(n, n, &t).unwrap();
        let b: Vec<f64> = (0..n).map(|i| 1.0 + (i as f64 * 0.1).sin()).collect();
        // Jacobi as a closure preconditioner.
        let jac = |r: &[f64], z: &mut [f64]| z.iter_mut().zip(r).for_each(|(z, r)| *z = r / 2.0);
        let mut x = vec![0.0; n];
        let s = fgmres(
            &a,
            &jac,
            &b,
            &mut x,
            &KrylovParams {
                rtol: 1e-10,
                max_iter: 2000,
                restart: 20,
            },
        )
        .unwrap();
        let mut r = vec![0.0; n];
        a.residual(&b, &x, &mut r);
        assert!(
            norm(&r) / norm(&b) <= 1e-10 * 1.01,
            "{}",
            norm(&r) / norm(&b)
        );
        assert!(s.iterations > 20, "restarts were exercised");
        // Exact preconditioner: one iteration.
        let mut x = vec![0.0; n];
        let exact = |r: &[f64], z: &mut [f64]| {
            z.iter_mut().for_each(|v| *v = 0.0);
            let _ = fgmres(
                &a,
                &IdentityPreconditioner,
                r,
                z,
                &KrylovParams {
                    rtol: 1e-13,
                    max_iter: 1000,
                    restart: 200,
                },
            );
        };
        let s = fgmres(
            &a,
            &exact,
            &b,
            &mut x,
            &KrylovParams {
                rtol: 1e-10,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(s.iterations <= 2, "{}", s.iterations);
    }

    #[test]
    fn cg_with_null_space_solves_singular_neumann_problem() {
        // 1D pure Neumann Laplacian: rows sum to zero.
        let n = 64;
        let mut t = Vec::new();
        for i in 0..n {
            let d = if i == 0 || i == n - 1 { 1.0 } else { 2.0 };
            t.push((i, i, d));
            if i > 0 {
                t.push((i, i - 1, -1.0));
            }
            if i + 1 < n {
                t.push((i, i + 1, -1.0));
            }
        }
        let a = CsrMatrix::from_triplets(n, n, &t).unwrap();
        let one = vec![1.0 / (n as f64).sqrt(); n];
        // Inconsistent rhs: its mean is projected away.
        let b: Vec<f64> = (0..n).map(|i| 1.0 + (i as f64 * 0.3).sin()).collect();
        let mut x = vec![0.0; n];
        let s = pcg(
            &a,
            &IdentityPreconditioner,
            &b,
            &mut x,
            &KrylovParams {
                rtol: 1e-10,
                ..Default::default()
            },
            Some(&one),
        )
        .unwrap();
        assert!(s.relative_residual <= 1e-9);
        assert!(dot(&x, &one).abs() < 1e-10);
    }
}
