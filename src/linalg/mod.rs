//! Sparse linear algebra for the native fluid solver: CSR matrices,
//! smoothed-aggregation algebraic multigrid, Krylov solvers (PCG, FGMRES)
//! and a block preconditioner for the interleaved (u, v, w, p) saddle-point
//! systems of the Q1-Q1 stabilised Navier–Stokes discretisation.
//!
//! Invariant: set-up (pattern analysis: strength, aggregates, product
//! patterns) is separate from numeric refresh (new values on the same
//! pattern, as after every Newton reassembly); every preconditioner is
//! applied through the [`Preconditioner`] trait with `&self`, so one
//! hierarchy serves any number of Krylov iterations and inner solves.
//!
//! The matrix type is our own [`CsrMatrix`] / [`CsrRef`] (u32 columns, f64
//! values, `usize` row pointers): it is exactly the layout the fluid solver
//! assembles into, so a borrowed view costs nothing, and faer's
//! `SparseRowMat` offers no parallel SpMV or Galerkin product on it.

pub mod amg;
pub mod bsr;
pub mod csr;
mod dense;
pub mod ilu;
pub mod krylov;
pub mod saddle;
pub mod smoother;
pub mod testing;

pub use amg::{Amg, AmgParams, AmgStats, StrengthMeasure};
pub use bsr::{Bsr32, F32_OPERATOR_MIN_RTOL};
pub use csr::{CsrMatrix, CsrRef};
pub use ilu::Ilu0;
pub use krylov::{
    fgmres, fgmres_in, pcg, FgmresWorkspace, IdentityPreconditioner, KrylovParams, KrylovStats,
    LinearOperator, Preconditioner,
};
pub use saddle::{SaddleParams, SaddlePointPreconditioner, SchurDiagonal, VelocitySolver};
pub use smoother::SmootherKind;

/// Errors of the sparse linear algebra.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum LinalgError {
    #[error("row pointer has {len} entries (expected {expected_len}) or does not start at 0")]
    BadRowPointer { expected_len: usize, len: usize },
    #[error("{what}: expected length {expected}, found {found}")]
    LengthMismatch {
        what: &'static str,
        expected: usize,
        found: usize,
    },
    #[error("row {row}: column indices not strictly increasing or not below {ncols}")]
    BadRow { row: usize, ncols: usize },
    #[error("{ncols} columns do not fit 32-bit column indices")]
    TooLarge { ncols: usize },
    #[error("entry ({row}, {col}) outside a {nrows} x {ncols} matrix")]
    EntryOutOfBounds {
        row: usize,
        col: usize,
        nrows: usize,
        ncols: usize,
    },
    #[error("{op}: shapes {left:?} and {right:?} do not match")]
    DimensionMismatch {
        op: &'static str,
        left: (usize, usize),
        right: (usize, usize),
    },
    #[error("row {row}: product entry outside the stored pattern")]
    PatternMismatch { row: usize },
    #[error("row {row} stores no diagonal entry")]
    MissingDiagonal { row: usize },
    #[error("row {row}: diagonal {value:e} is zero or not finite")]
    BadDiagonal { row: usize, value: f64 },
    #[error("matrix is not square: {nrows} x {ncols}")]
    NotSquare { nrows: usize, ncols: usize },
    #[error(
        "new values have a different pattern than the one the hierarchy was built for ({what})"
    )]
    PatternChanged { what: &'static str },
    #[error("{solver} did not reach relative residual {rtol:e} in {iterations} iterations (reached {reached:e})")]
    NotConverged {
        solver: &'static str,
        iterations: usize,
        rtol: f64,
        reached: f64,
    },
    #[error("{solver}: non-finite value after {iterations} iterations")]
    NonFinite {
        solver: &'static str,
        iterations: usize,
    },
    #[error("{solver}: breakdown after {iterations} iterations ({reason})")]
    Breakdown {
        solver: &'static str,
        iterations: usize,
        reason: &'static str,
    },
    #[error("coarse-grid factorisation of a {n} x {n} matrix failed: {reason}")]
    CoarseSolve { n: usize, reason: &'static str },
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        reason: &'static str,
    },
}
