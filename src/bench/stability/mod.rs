//! Stress suite: small copies of the real cases run far from their
//! defaults (penalty, time step, viscosity, beam stiffness, fibre density),
//! each run classified as finished or diverged (with step and reason), and
//! checked for NaN that leaves a solver without being reported.
//!
//! Invariant: every figure comes from a real [`crate::run::run_case`] of an
//! edited copy of a case in `foam-cases/` (its summary or error, its
//! monitor CSV, its written VTU files); nothing is inferred.

pub mod suite;
pub mod sweep;

pub use suite::{bench_stability, run_suite, suite, table_row, Sweep};
pub use sweep::{run_variant, Axis, Base, Edit, Outcome, Status, Variant};
