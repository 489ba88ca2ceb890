//! Linear solvers for the Newton systems: faer's sparse LU (symbolic
//! analysis once per pattern, numeric factorization per Newton iteration),
//! restarted GMRES(m) right-preconditioned with ILU(0) (the baseline of the
//! paper's code), and FGMRES(m) with the saddle-point block preconditioner
//! of [`crate::linalg`] (momentum block by Chebyshev, assembled Schur
//! approximation by AMG), which is kept across Newton iterations and time
//! steps and refreshed only when the iteration count grows.
//!
//! The matrix is square CSR with sorted columns and a full diagonal. faer
//! factors CSC matrices; a CSR array read as CSC is the transpose, so the LU
//! is of `A^T` and solves use the transposed solve.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};

use crate::linalg::{
    fgmres_in, CsrRef, FgmresWorkspace, Ilu0, KrylovParams, LinalgError, SaddleParams,
    SaddlePointPreconditioner, F32_OPERATOR_MIN_RTOL,
};

/// Which linear solver the Newton iterations use.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum LinearSolverKind {
    /// Direct below [`AUTO_DIRECT_MAX_UNKNOWNS`] unknowns, above it
    /// [`DEFAULT_BLOCK_FGMRES`] (with its ILU(0)-GMRES fallback).
    #[default]
    Auto,
    /// faer sparse LU.
    Direct,
    /// GMRES(`restart`) with ILU(0), relative tolerance `rtol` on the
    /// (unpreconditioned) residual, at most `max_iter` iterations.
    Gmres {
        restart: usize,
        rtol: f64,
        max_iter: usize,
    },
    /// FGMRES(`restart`) with the block preconditioner
    /// ([`crate::linalg::SaddlePointPreconditioner`], parameters from
    /// [`BlockPreconditioner`]),
    /// relative tolerance `rtol` on the true residual, at most `max_iter`
    /// iterations. The preconditioner is built once and refreshed
    /// numerically (same aggregates) when a solve needs more than
    /// `refresh_growth` times the iterations per decade of residual
    /// reduction of the first solve after the last refresh (plus 1), or
    /// fails; `refresh_growth = 0` refreshes it for every solve.
    BlockFgmres {
        restart: usize,
        rtol: f64,
        max_iter: usize,
        refresh_growth: f64,
    },
}

/// faer LU works to ~50k unknowns, but measured on this box ILU(0)-GMRES is
/// much cheaper well below that for our matrices: Ethier–Steinman 12^3
/// (8.8k unknowns) costs 1.3 s CPU per LU, and at 16^3 (19.6k) 17 Newton
/// iterations take 62 s CPU with LU against 10.6 s with GMRES.
pub const AUTO_DIRECT_MAX_UNKNOWNS: usize = 5_000;

/// ILU(0)-GMRES settings (the former default, kept as the baseline).
pub const DEFAULT_GMRES: LinearSolverKind = LinearSolverKind::Gmres {
    restart: 60,
    rtol: 1e-8,
    max_iter: DEFAULT_GMRES_MAX_ITER,
};

const DEFAULT_GMRES_MAX_ITER: usize = 2000;

/// Settings used by [`LinearSolverKind::Auto`] above the direct-solver limit.
pub const DEFAULT_BLOCK_FGMRES: LinearSolverKind = LinearSolverKind::BlockFgmres {
    restart: 60,
    rtol: 1e-8,
    max_iter: 300,
    refresh_growth: 1.5,
};

#[derive(Debug, thiserror::Error)]
pub enum LinearError {
    #[error("sparse LU failed: {0}")]
    Lu(String),
    #[error("ILU(0) zero pivot in row {row}")]
    ZeroPivot { row: usize },
    #[error("GMRES did not reach relative residual {rtol:e} in {iterations} iterations (reached {reached:e})")]
    GmresNotConverged {
        iterations: usize,
        rtol: f64,
        reached: f64,
    },
    #[error("GMRES breakdown: non-finite value after {iterations} iterations")]
    GmresNonFinite { iterations: usize },
    #[error("block-preconditioned FGMRES: {0}")]
    Block(crate::linalg::LinalgError),
}

/// Statistics of one linear solve.
#[derive(Clone, Copy, Debug, Default)]
pub struct LinearStats {
    pub iterations: usize,
    /// Relative residual reached (0 for direct solves).
    pub relative_residual: f64,
    /// Seconds spent factorizing / building the preconditioner.
    pub setup_seconds: f64,
    /// Seconds spent in the solve proper.
    pub solve_seconds: f64,
    /// The preconditioner (or factorization) was built or refreshed for this solve.
    pub rebuilt: bool,
    /// Relative tolerance the solve aimed at (0 for direct solves).
    pub rtol: f64,
}

/// A reusable linear solver bound to one CSR pattern.
pub(crate) enum LinearSolver {
    Direct {
        symbolic: Option<SymbolicLu<usize>>,
        /// The factorization of the current matrix, None after a change.
        lu: Option<Lu<usize, f64>>,
        row_ptr: Vec<usize>,
        col: Vec<usize>,
    },
    Gmres {
        restart: usize,
        rtol: f64,
        max_iter: usize,
        /// Built at the first solve.
        ilu: Option<Ilu0>,
        /// ILU(0) of the current matrix is in `ilu`.
        factored: bool,
        krylov: FgmresWorkspace,
    },
    Block(Box<BlockFgmres>),
}

/// State of the block-preconditioned FGMRES between solves.
pub(crate) struct BlockFgmres {
    restart: usize,
    rtol: f64,
    max_iter: usize,
    refresh_growth: f64,
    /// Parameters of `pre`, fixed when the solver is built.
    saddle: SaddleParams,
    pre: Option<SaddlePointPreconditioner>,
    /// Iterations per decade of residual reduction of the first solve
    /// after the last refresh.
    baseline: Option<f64>,
    /// The next solve refreshes the preconditioner.
    stale: bool,
    /// ILU(0)-GMRES fallback for systems the block preconditioner does not
    /// serve (measured: steady Stokes with traction boundaries, where
    /// diag(A) misrepresents the viscous block); once used it stays until
    /// the next [`LinearSolver::invalidate`].
    ilu: Option<Ilu0>,
    ilu_factored: bool,
    fallback: bool,
    /// Single-precision block (4 x 4) copy of the matrix for the SpMV of
    /// loose solves (relative tolerance >= [`F32_OPERATOR_MIN_RTOL`]), and
    /// whether it holds the current values.
    bsr: Option<crate::linalg::Bsr32<4, 4>>,
    bsr_current: bool,
    /// FGMRES vectors, kept between solves.
    krylov: FgmresWorkspace,
    /// Addresses and lengths of the row pointer and column arrays last
    /// checked by `CsrRef::new`.
    checked_pattern: Option<(usize, usize, usize, usize)>,
}

impl LinearSolver {
    /// A solver of `kind` with the default [`BlockPreconditioner`] (tests).
    #[cfg(test)]
    pub fn new(kind: LinearSolverKind, row_ptr: &[usize], col: &[u32]) -> LinearSolver {
        LinearSolver::with_block(kind, &BlockPreconditioner::default(), row_ptr, col)
    }

    /// A solver of `kind`; `block` configures the block preconditioner
    /// (when `kind` is or resolves to [`LinearSolverKind::BlockFgmres`]).
    pub fn with_block(
        kind: LinearSolverKind,
        block: &BlockPreconditioner,
        row_ptr: &[usize],
        col: &[u32],
    ) -> LinearSolver {
        let n = row_ptr.len() - 1;
        let kind = match kind {
            LinearSolverKind::Auto if n <= AUTO_DIRECT_MAX_UNKNOWNS => LinearSolverKind::Direct,
            LinearSolverKind::Auto => DEFAULT_BLOCK_FGMRES,
            k => k,
        };
        match kind {
            LinearSolverKind::Direct => LinearSolver::Direct {
                symbolic: None,
                lu: None,
                row_ptr: row_ptr.to_vec(),
                col: col.iter().map(|&c| c as usize).collect(),
            },
            LinearSolverKind::Gmres {
                restart,
                rtol,
                max_iter,
            } => LinearSolver::Gmres {
                restart: restart.max(1),
                rtol,
                max_iter,
                ilu: None,
                factored: false,
                krylov: FgmresWorkspace::default(),
            },
            LinearSolverKind::BlockFgmres {
                restart,
                rtol,
                max_iter,
                refresh_growth,
            } => LinearSolver::Block(Box::new(BlockFgmres {
                restart: restart.max(1),
                rtol,
                max_iter,
                refresh_growth,
                saddle: block.saddle_params(),
                pre: None,
                baseline: None,
                stale: true,
                ilu: None,
                ilu_factored: false,
                fallback: false,
                bsr: None,
                bsr_current: false,
                krylov: FgmresWorkspace::default(),
                checked_pattern: None,
            })),
            LinearSolverKind::Auto => unreachable!(),
        }
    }

    /// "direct", "gmres-ilu0" or "fgmres-block".
    pub fn name(&self) -> &'static str {
        match self {
            LinearSolver::Direct { .. } => "direct",
            LinearSolver::Gmres { .. } => "gmres-ilu0",
            LinearSolver::Block(_) => "fgmres-block",
        }
    }

    /// Marks a kept preconditioner as out of date (e.g. after a change of
    /// time step): the next solve refreshes it.
    pub fn invalidate(&mut self) {
        self.matrix_changed();
        if let LinearSolver::Block(b) = self {
            b.stale = true;
            b.fallback = false;
        }
    }

    /// The matrix values changed: factorizations are redone at the next
    /// solve; the block preconditioner is kept (its refresh follows the
    /// iteration count).
    pub fn matrix_changed(&mut self) {
        match self {
            LinearSolver::Direct { lu, .. } => *lu = None,
            LinearSolver::Gmres { factored, .. } => *factored = false,
            LinearSolver::Block(b) => {
                b.ilu_factored = false;
                b.bsr_current = false;
            }
        }
    }

    /// Solves `A x = b` for the CSR matrix (`row_ptr`, `col`, `values`);
    /// `x` is overwritten (Krylov solvers start from zero). An iterative
    /// solver stops at relative residual `max(rtol, loose)`: `loose` is the
    /// caller's forcing term (inexact Newton), 0 for the solver's own `rtol`.
    pub fn solve(
        &mut self,
        row_ptr: &[usize],
        col: &[u32],
        values: &[f64],
        b: &[f64],
        x: &mut [f64],
        loose: f64,
    ) -> Result<LinearStats, LinearError> {
        let n = b.len();
        match self {
            LinearSolver::Direct {
                symbolic,
                lu,
                row_ptr: rp,
                col: ci,
            } => {
                let t0 = std::time::Instant::now();
                let rebuilt = lu.is_none();
                if lu.is_none() {
                    let sym_mat = SymbolicSparseColMatRef::new_checked(n, n, rp, None, ci);
                    if symbolic.is_none() {
                        *symbolic = Some(
                            SymbolicLu::try_new(sym_mat)
                                .map_err(|e| LinearError::Lu(format!("{e:?}")))?,
                        );
                    }
                    let sym = symbolic
                        .clone()
                        .ok_or(LinearError::Lu("no symbolic LU".into()))?;
                    let mat = SparseColMatRef::new(sym_mat, values);
                    *lu = Some(
                        Lu::try_new_with_symbolic(sym, mat)
                            .map_err(|e| LinearError::Lu(format!("{e:?}")))?,
                    );
                }
                let lu = lu.as_ref().ok_or(LinearError::Lu("no numeric LU".into()))?;
                let setup = t0.elapsed().as_secs_f64();
                let t1 = std::time::Instant::now();
                x.copy_from_slice(b);
                // The CSC view of our CSR arrays is A^T.
                lu.solve_transpose_in_place(faer::ColMut::from_slice_mut(x));
                Ok(LinearStats {
                    iterations: 1,
                    relative_residual: 0.0,
                    setup_seconds: setup,
                    solve_seconds: t1.elapsed().as_secs_f64(),
                    rebuilt,
                    rtol: 0.0,
                })
            }
            LinearSolver::Gmres {
                restart,
                rtol,
                max_iter,
                ilu,
                factored,
                krylov,
            } => {
                let m = CsrRef::new(n, n, row_ptr, col, values).map_err(LinearError::Block)?;
                let params = KrylovParams {
                    rtol: rtol.max(loose),
                    max_iter: *max_iter,
                    restart: *restart,
                };
                ilu_gmres(ilu, factored, krylov, &m, b, x, &params)
            }
            LinearSolver::Block(bf) => {
                // The pattern is checked once; later solves on the same
                // arrays (same addresses and lengths) skip the check.
                let key = (
                    row_ptr.as_ptr() as usize,
                    row_ptr.len(),
                    col.as_ptr() as usize,
                    col.len(),
                );
                let m = if bf.checked_pattern == Some(key) && values.len() == col.len() {
                    CsrRef::new_prechecked(n, n, row_ptr, col, values)
                } else {
                    let m = CsrRef::new(n, n, row_ptr, col, values).map_err(LinearError::Block)?;
                    bf.checked_pattern = Some(key);
                    m
                };
                bf.solve(&m, b, x, loose)
            }
        }
    }
}

/// The block preconditioner of [`LinearSolverKind::BlockFgmres`] (and of
/// `Auto` above [`AUTO_DIRECT_MAX_UNKNOWNS`]), read from `system/fvSolution`
/// `nativeFluid { blockPreconditioner { ... } }`:
///
/// ```text
/// blockPreconditioner
/// {
///     velocity        chebyshev;  // jacobi | chebyshev | ilu0 | amg
///     chebyshevDegree 2;
///     pressureCycles  1;
///     schurDiagonal   rowSum;     // rowSum | diagonal
/// }
/// ```
///
/// The defaults are [`SaddleParams::default`] with a Chebyshev polynomial
/// of degree 2 on the momentum block. Measured on the obstacle at 48x16x16
/// (CN, dt 1e-3, FGMRES iterations per step over 3 Newton iterations):
/// Chebyshev 1: 82, 2: 42, 3: 43, Jacobi: 61; two pressure V-cycles
/// instead of one: 55. The Schur approximation, not the momentum solve,
/// bounds the rate, so degree 2 is the cheapest.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields, rename_all = "camelCase")]
pub struct BlockPreconditioner {
    /// Solver of the momentum block. Default `chebyshev`.
    pub velocity: VelocityBlockSolver,
    /// Degree of the Chebyshev polynomial (`velocity chebyshev` only), at
    /// least 1. Default 2.
    #[serde(deserialize_with = "at_least_one")]
    pub chebyshev_degree: usize,
    /// AMG V-cycles per solve of the approximate Schur complement, at
    /// least 1. Default 1.
    #[serde(deserialize_with = "at_least_one")]
    pub pressure_cycles: usize,
    /// The diagonal standing for the momentum block inside the Schur
    /// approximation. Default `rowSum`.
    pub schur_diagonal: SchurDiagonalChoice,
}

/// The momentum-block solver of [`BlockPreconditioner`]
/// ([`crate::linalg::VelocitySolver`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "camelCase")]
pub enum VelocityBlockSolver {
    /// `diag(A)^{-1}`.
    Jacobi,
    /// A Chebyshev polynomial in `diag(A)^{-1} A` (spectrum ratio 30).
    Chebyshev,
    /// ILU(0) of `A`.
    Ilu0,
    /// One AMG V-cycle on `A` (default AMG parameters).
    Amg,
}

/// The diagonal of `A` in the Schur approximation of [`BlockPreconditioner`]
/// ([`crate::linalg::SchurDiagonal`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "camelCase")]
pub enum SchurDiagonalChoice {
    /// `sum_j |a_ij|` (SIMPLEC-like, the lumped mass).
    RowSum,
    /// `a_ii` (SIMPLE).
    Diagonal,
}

fn at_least_one<'de, D: serde::Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    let k = <usize as serde::Deserialize>::deserialize(d)?;
    if k == 0 {
        return Err(serde::de::Error::custom("must be at least 1"));
    }
    Ok(k)
}

impl Default for BlockPreconditioner {
    fn default() -> Self {
        BlockPreconditioner {
            velocity: VelocityBlockSolver::Chebyshev,
            chebyshev_degree: 2,
            pressure_cycles: 1,
            schur_diagonal: SchurDiagonalChoice::RowSum,
        }
    }
}

impl BlockPreconditioner {
    /// The parameters of [`SaddlePointPreconditioner`].
    pub fn saddle_params(&self) -> SaddleParams {
        use crate::linalg::{SchurDiagonal, VelocitySolver};
        SaddleParams {
            velocity: match self.velocity {
                VelocityBlockSolver::Jacobi => VelocitySolver::Jacobi,
                VelocityBlockSolver::Chebyshev => VelocitySolver::Chebyshev {
                    degree: self.chebyshev_degree,
                    ratio: 30.0,
                },
                VelocityBlockSolver::Ilu0 => VelocitySolver::Ilu0,
                VelocityBlockSolver::Amg => VelocitySolver::Amg(Default::default()),
            },
            pressure_cycles: self.pressure_cycles,
            schur_diagonal: match self.schur_diagonal {
                SchurDiagonalChoice::RowSum => SchurDiagonal::AbsRowSum,
                SchurDiagonalChoice::Diagonal => SchurDiagonal::Diagonal,
            },
            ..Default::default()
        }
    }
}

impl BlockFgmres {
    /// The ILU(0)-GMRES fallback; `spent` iterations of failed attempts are
    /// added to the count.
    fn solve_ilu(
        &mut self,
        m: &CsrRef,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        spent: usize,
    ) -> Result<LinearStats, LinearError> {
        let params = KrylovParams {
            rtol: tol,
            max_iter: DEFAULT_GMRES_MAX_ITER,
            restart: self.restart,
        };
        let mut stats = ilu_gmres(&mut self.ilu, &mut self.ilu_factored, &mut self.krylov, m, b, x, &params)?;
        stats.iterations += spent;
        Ok(stats)
    }

    /// Builds or refreshes the preconditioner for `m`.
    fn refresh(&mut self, m: &CsrRef) -> Result<(), LinearError> {
        match &mut self.pre {
            Some(p) => p.update(m),
            None => SaddlePointPreconditioner::new(m, self.saddle).map(|p| {
                self.pre = Some(p);
            }),
        }
        .map_err(LinearError::Block)?;
        self.stale = false;
        self.baseline = None;
        Ok(())
    }

    fn solve(
        &mut self,
        m: &CsrRef,
        b: &[f64],
        x: &mut [f64],
        loose: f64,
    ) -> Result<LinearStats, LinearError> {
        let tol = self.rtol.max(loose);
        if self.fallback {
            return self.solve_ilu(m, b, x, tol, 0);
        }
        let params = KrylovParams {
            rtol: tol,
            max_iter: self.max_iter,
            restart: self.restart,
        };
        let mut setup = 0.0;
        let mut rebuilt = false;
        if self.stale || self.pre.is_none() || self.refresh_growth <= 0.0 {
            let t0 = std::time::Instant::now();
            if self.refresh(m).is_err() {
                // Measured: Ethier-Steinman 16^3 (all-Dirichlet velocity,
                // one pinned pressure) gives a non-finite Schur diagonal.
                self.fallback = true;
                self.pre = None;
                return self.solve_ilu(m, b, x, tol, 0);
            }
            setup += t0.elapsed().as_secs_f64();
            rebuilt = true;
        }
        let t1 = std::time::Instant::now();
        // The single-precision operator serves loose solves only (its
        // rounding would stall tight ones near 1e-7).
        let single = tol >= F32_OPERATOR_MIN_RTOL;
        if single && self.bsr.is_none() {
            self.bsr = crate::linalg::Bsr32::from_csr(m);
            self.bsr_current = true;
        } else if single && !self.bsr_current {
            if let Some(bsr) = &mut self.bsr {
                bsr.refill(m);
            }
            self.bsr_current = true;
        }
        let op: &dyn crate::linalg::LinearOperator = match (&self.bsr, single) {
            (Some(bsr), true) => bsr,
            _ => m,
        };
        x.iter_mut().for_each(|v| *v = 0.0);
        let pre = self.pre.as_ref().expect("built above");
        let mut result = fgmres_in(&mut self.krylov, op, pre, b, x, &params);
        let mut iterations = 0;
        let mut retry_setup = 0.0;
        if result.is_err() && !rebuilt {
            // A kept preconditioner that no longer serves: refresh and retry once.
            iterations = self.max_iter;
            let t0 = std::time::Instant::now();
            if self.refresh(m).is_err() {
                self.fallback = true;
                self.pre = None;
                return self.solve_ilu(m, b, x, tol, iterations);
            }
            retry_setup = t0.elapsed().as_secs_f64();
            rebuilt = true;
            x.iter_mut().for_each(|v| *v = 0.0);
            let op: &dyn crate::linalg::LinearOperator = match (&self.bsr, single) {
                (Some(bsr), true) => bsr,
                _ => m,
            };
            result = fgmres_in(
                &mut self.krylov,
                op,
                self.pre.as_ref().expect("built"),
                b,
                x,
                &params,
            );
        }
        // A failed block solve falls back to ILU(0)-GMRES (whose errors
        // are the ones reported).
        let Ok(st) = result else {
            self.fallback = true;
            return self.solve_ilu(m, b, x, tol, iterations + self.max_iter);
        };
        // Iterations per decade (loose and tight solves compare) decide
        // when the kept preconditioner is refreshed.
        let decades = (-st.relative_residual.max(1e-300).log10()).max(1.0);
        let rate = st.iterations as f64 / decades;
        match self.baseline {
            None => self.baseline = Some(rate.max(1.0)),
            Some(b0) => {
                if rate > self.refresh_growth * b0 + 1.0 {
                    self.stale = true;
                }
            }
        }
        Ok(LinearStats {
            iterations: iterations + st.iterations,
            relative_residual: st.relative_residual,
            setup_seconds: setup + retry_setup,
            solve_seconds: t1.elapsed().as_secs_f64() - retry_setup,
            rebuilt,
            rtol: tol,
        })
    }
}

/// Restarted GMRES right-preconditioned with ILU(0) (FGMRES with a fixed
/// preconditioner is GMRES), from x = 0, to `|b - A x| <= rtol |b|`. The
/// factorization in `ilu` is redone when `factored` is false.
fn ilu_gmres(
    ilu: &mut Option<Ilu0>,
    factored: &mut bool,
    krylov: &mut FgmresWorkspace,
    m: &CsrRef,
    b: &[f64],
    x: &mut [f64],
    params: &KrylovParams,
) -> Result<LinearStats, LinearError> {
    let t0 = std::time::Instant::now();
    let rebuilt = !*factored;
    if rebuilt {
        match ilu {
            Some(f) => f.update(m),
            None => Ilu0::new(m).map(|f| *ilu = Some(f)),
        }
        .map_err(|e| match e {
            LinalgError::BadDiagonal { row, .. } => LinearError::ZeroPivot { row },
            e => LinearError::Block(e),
        })?;
        *factored = true;
    }
    let setup = t0.elapsed().as_secs_f64();
    let t1 = std::time::Instant::now();
    let pre = ilu.as_ref().expect("factored above");
    x.iter_mut().for_each(|v| *v = 0.0);
    let st = fgmres_in(krylov, m, pre, b, x, params).map_err(|e| match e {
        LinalgError::NotConverged { iterations, rtol, reached, .. } => {
            LinearError::GmresNotConverged { iterations, rtol, reached }
        }
        LinalgError::NonFinite { iterations, .. } | LinalgError::Breakdown { iterations, .. } => {
            LinearError::GmresNonFinite { iterations }
        }
        e => LinearError::Block(e),
    })?;
    Ok(LinearStats {
        iterations: st.iterations,
        relative_residual: st.relative_residual,
        setup_seconds: setup,
        solve_seconds: t1.elapsed().as_secs_f64(),
        rebuilt,
        rtol: params.rtol,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A non-symmetric 2D convection-diffusion matrix on an n x n grid.
    fn conv_diff(n: usize) -> (Vec<usize>, Vec<u32>, Vec<f64>) {
        let mut rp = vec![0];
        let (mut col, mut val) = (Vec::new(), Vec::new());
        for j in 0..n {
            for i in 0..n {
                let r = i + n * j;
                let mut e: Vec<(usize, f64)> = vec![(r, 4.0)];
                if j > 0 {
                    e.push((r - n, -1.2));
                }
                if i > 0 {
                    e.push((r - 1, -1.3));
                }
                if i + 1 < n {
                    e.push((r + 1, -0.7));
                }
                if j + 1 < n {
                    e.push((r + n, -0.8));
                }
                e.sort_by_key(|p| p.0);
                for (c, v) in e {
                    col.push(c as u32);
                    val.push(v);
                }
                rp.push(col.len());
            }
        }
        (rp, col, val)
    }

    #[test]
    fn direct_and_gmres_solve_conv_diff() {
        let (rp, col, val) = conv_diff(30);
        let n = rp.len() - 1;
        let x_true: Vec<f64> = (0..n).map(|i| ((i * 7) % 13) as f64 - 6.0).collect();
        let mut b = vec![0.0; n];
        CsrRef::new(n, n, &rp, &col, &val).unwrap().spmv(&x_true, &mut b);
        for kind in [
            LinearSolverKind::Direct,
            LinearSolverKind::Gmres {
                restart: 10,
                rtol: 1e-12,
                max_iter: 500,
            },
        ] {
            let mut s = LinearSolver::new(kind, &rp, &col);
            let mut x = vec![0.0; n];
            let st = s.solve(&rp, &col, &val, &b, &mut x, 0.0).unwrap();
            let err = x
                .iter()
                .zip(&x_true)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-9, "{kind:?}: error {err}, stats {st:?}");
            // Refill values (same pattern) and solve again: symbolic reuse.
            let val2: Vec<f64> = val.iter().map(|v| 2.0 * v).collect();
            // Factorizations are kept until the caller reports new values.
            s.matrix_changed();
            let st2 = s.solve(&rp, &col, &val2, &b, &mut x, 0.0).unwrap();
            let err2 = x
                .iter()
                .zip(&x_true)
                .map(|(a, b)| (2.0 * a - b).abs())
                .fold(0.0, f64::max);
            assert!(err2 < 1e-9, "{kind:?} refill: error {err2}, stats {st2:?}");
        }
    }

    #[test]
    fn ilu0_is_exact_for_tridiagonal() {
        // Tridiagonal: ILU(0) = LU, so one preconditioned GMRES step suffices.
        let n: usize = 50;
        let mut rp = vec![0];
        let (mut col, mut val) = (Vec::new(), Vec::new());
        for r in 0..n {
            for c in r.saturating_sub(1)..(r + 2).min(n) {
                col.push(c as u32);
                val.push(if c == r {
                    3.0
                } else if c < r {
                    -1.0
                } else {
                    -1.5
                });
            }
            rp.push(col.len());
        }
        let m = CsrRef::new(n, n, &rp, &col, &val).unwrap();
        let ilu = Ilu0::new(&m).unwrap();
        let b: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let mut x = vec![0.0; n];
        let params = KrylovParams { rtol: 1e-12, max_iter: 10, restart: 5 };
        let st = crate::linalg::fgmres(&m, &ilu, &b, &mut x, &params).unwrap();
        let (it, rel) = (st.iterations, st.relative_residual);
        assert!(it <= 2 && rel < 1e-12, "it {it} rel {rel}");
    }
}
