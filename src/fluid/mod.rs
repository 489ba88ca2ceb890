//! Native incompressible Navier–Stokes: Q1-Q1 hexahedra with PSPG/SUPG/grad-div
//! stabilisation, one-step-theta in time, Newton per step.
//!
//! Invariant: unknowns are nodal (u, v, w, p) interleaved per node
//! (`dof = 4 node + c`); the sparse pattern is built once per mesh and only
//! values change afterwards; every step either converges or returns a
//! [`FluidError`] carrying step, time and residual history.
//!
//! Stages: [`bc`] (typed boundary conditions and time functions),
//! `element` (the kernel and the stabilisation parameters, documented
//! there), `sparse` (pattern, scatter map, colouring), [`linear`] (LU,
//! ILU(0)-GMRES), [`settings`] (the case's `nativeFluid` switches),
//! [`solver`] (the time stepper). The verifications (Ethier–Steinman,
//! duct flow, slip flux) are in [`crate::verify::fluid`], the step
//! benchmarks in [`crate::bench::fluid`].
//!
//! ```
//! use fbi::fluid::{FluidBcs, FluidParams, FluidSolver, TimeFunction, VelocityBc};
//! use fbi::mesh::HexMesh;
//!
//! // A 3x1x1 channel: ramped inlet, zero-traction outlet, no-slip walls.
//! let mesh = HexMesh::structured_box([6, 2, 2], [0.0; 3], [3.0, 1.0, 1.0]);
//! let ramp = TimeFunction::expression("0.5*(1-cos(10*pi*t))")?;
//! let bcs = FluidBcs::default()
//!     .with("xmin", VelocityBc::scaled([1.0, 0.0, 0.0], &ramp))
//!     .with("xmax", VelocityBc::ZeroTraction)
//!     .with("ymin", VelocityBc::NoSlip)
//!     .with("ymax", VelocityBc::NoSlip)
//!     .with("zmin", VelocityBc::NoSlip)
//!     .with("zmax", VelocityBc::NoSlip);
//! let params = FluidParams { rho: 1.0, mu: 0.01, theta: 0.5, ..Default::default() };
//! let mut fluid = FluidSolver::new(mesh, params, bcs)?;
//! let stats = fluid.step(0.05)?;
//! // `step` fails unless Newton converged (the update's error estimate below
//! // `step_tol` times the step's velocity change, or the residual tolerance).
//! assert!(stats.newton_iterations >= 1 && stats.residuals.len() >= 1);
//! // What enters leaves (the continuity rows sum to the boundary flux).
//! let (q_in, q_out) = (-fluid.patch_flux("xmin").unwrap(), fluid.patch_flux("xmax").unwrap());
//! assert!((q_in - q_out).abs() < 1e-10 * q_in);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod bc;
mod element;
mod lanes;
pub mod exact;
pub mod linear;
pub mod settings;
pub mod solver;
mod sparse;

pub use bc::{FluidBcs, PatchBc, PressureReference, TimeFunction, TimeFunctionError, VelocityBc};
pub use element::{tau, ElementLength, TauTime};
pub use linear::{
    BlockPreconditioner, LinearError, LinearSolverKind, SchurDiagonalChoice, VelocityBlockSolver,
    DEFAULT_BLOCK_FGMRES, DEFAULT_GMRES,
};
pub use settings::NativeFluidSettings;
pub use solver::{
    BodyForce, CouplingHook, CouplingTerms, FluidParams, FluidSolver, FluidState, HookContext,
    JacobianUpdate, NewtonParams, NoCoupling, PastStates, Stabilisation, StepProfile, StepStats,
};

/// Errors of the native fluid.
#[derive(Debug, thiserror::Error)]
pub enum FluidError {
    #[error("boundary condition given for unknown patch '{patch}'; the mesh has: {known}")]
    UnknownPatch { patch: String, known: String },
    #[error("patch '{patch}' has no boundary condition")]
    MissingBc { patch: String },
    #[error("patch '{patch}' has more than one boundary condition")]
    DuplicateBc { patch: String },
    #[error("patch '{patch}': {reason}")]
    UnsupportedBc { patch: String, reason: String },
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("time function of patch {patch}: {source}")]
    TimeFunction {
        patch: String,
        source: TimeFunctionError,
    },
    #[error("step {step} (t = {time}): {reason}; residuals {residuals:?}")]
    Diverged {
        step: usize,
        time: f64,
        residuals: Vec<f64>,
        reason: &'static str,
    },
    #[error("step {step} (t = {time}): Newton did not converge; residuals {residuals:?}")]
    NotConverged {
        step: usize,
        time: f64,
        residuals: Vec<f64>,
    },
    #[error("step {step} (t = {time}): linear solver failed: {source}; residuals {residuals:?}")]
    Linear {
        step: usize,
        time: f64,
        residuals: Vec<f64>,
        source: LinearError,
    },
    #[error("coupling entry for nodes ({a}, {b}) lies outside the fluid pattern (nodes must share a cell)")]
    CouplingOutsidePattern { a: usize, b: usize },
    #[error("state has {got} unknowns, the solver {expected}")]
    StateSize { expected: usize, got: usize },
}
