//! Geometrically exact beams: Hermite centrelines, torsion-free (Kirchhoff)
//! and Simo–Reissner elements, static and generalized-alpha dynamic solves.
//!
//! Invariant: the centreline of every element is the cubic Hermite curve of
//! its nodal positions and tangents ([`hermite::HermiteElement`]); the
//! coupling layer only ever sees these 12 centreline DoFs per element.
//!
//! Layout: [`tf`] and [`sr`] are the element kernels (energy, residual,
//! consistent tangent); [`system`] numbers DoFs, assembles, runs Newton,
//! load stepping and time stepping; [`config`] is the `beamProperties`
//! input (the `fbi verify beam-*` studies are in [`crate::verify::beam`]),
//! with two generators: [`stent`] and the fibre [`suspension`]. [`ad`] and
//! [`rotation`] are the dual-number and finite-rotation helpers the SR
//! kernel is written with. [`contact`] is beam-to-beam point-to-point
//! penalty contact (`contact { penalty ...; }` in beamProperties), part of
//! [`BeamSystem::assemble`] when [`BeamSystem::contact`] is set;
//! [`linear_frame`] is an independent linear frame FE used as a
//! small-amplitude reference.
//!
//! For the coupling layer: [`BeamModel::from_config`] builds a model,
//! [`BeamSystem::step_with`] / [`BeamSystem::solve_static_with`] take a
//! hook that adds forces and their derivatives ([`External`]) every Newton
//! iteration (fluid penalty coupling); [`BeamSystem::assemble`] exposes residual and tangent;
//! `state()` / `set_state()` save and restore; `element_hermite[_velocity]`
//! give each element's current centreline.

pub mod ad;
pub mod cases;
pub mod centreline;
pub mod config;
pub mod contact;
pub mod external;
pub mod hermite;
pub mod linear_frame;
pub mod rotation;
pub mod sr;
pub mod stent;
pub mod suspension;
pub mod system;
pub mod tf;

pub use config::{BeamModel, BeamProperties};
pub use system::{BeamState, BeamSystem, ElementType, External, NodeRef, StepReport};
pub use crate::function::TimeFunction;

/// Errors of the beam module.
#[derive(Debug, thiserror::Error)]
pub enum BeamError {
    /// Bad input; `entry` names the configuration entry.
    #[error("{entry}: {message}")]
    Config { entry: String, message: String },
    #[error(
        "Newton did not converge at t = {time}: {iterations} iterations, residual {residual:e}"
    )]
    NotConverged {
        time: f64,
        iterations: usize,
        residual: f64,
        /// Residual norms of the failed attempt.
        history: Vec<f64>,
    },
    #[error("beam linear solver: {0}")]
    LinearSolver(String),
    /// A load or motion factor could not be evaluated; `what` names what
    /// the function drives (e.g. `line load 0`).
    #[error("{what}: {source}")]
    TimeFunction {
        what: String,
        source: crate::function::TimeFunctionError,
    },
}

impl BeamError {
    pub fn config(entry: impl Into<String>, message: impl Into<String>) -> Self {
        BeamError::Config {
            entry: entry.into(),
            message: message.into(),
        }
    }
}
