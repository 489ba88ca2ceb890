//! Verifications of the native fluid (`fbi verify ethier-steinman`, `duct`,
//! `slip-flux`), one worked example per file, each against an exact or
//! series solution or a conservation law.
//!
//! The step benchmarks live in [`crate::bench::fluid`].

mod duct;
mod ethier_steinman;
mod slip_flux;

pub use duct::*;
pub use ethier_steinman::*;
pub use slip_flux::*;
