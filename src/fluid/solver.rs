//! The fluid solver: setup once per mesh, then Newton per time step.
//!
//! Set-up ([`FluidSolver::new`]): parameters checked, boundary conditions
//! turned into node roles (`Boundary::new`), the sparsity pattern and cell
//! geometry built (`Layout::new`), the linear solver bound to the pattern
//! (`JacobianCache::new`).
//!
//! A step (`newton`) reads as its stages: `start_value` (the accepted state
//! or its extrapolation), `Boundary::impose` (Dirichlet/slip data at
//! t_{n+1} into the trial state), the step's `StepPlan`, then per Newton
//! iteration `refill_coupling`, `assemble_iterate` (`assemble`: residual
//! always, Jacobian when [`JacobianUpdate`] asks for a new one, parallel
//! over element colours; traction, `add_coupling`, constrained rows),
//! `check_residual` and the residual test, `solve_correction`,
//! `apply_update` and the update tests; `accept_step` commits the trial
//! state. [`StepProfile`] times each stage.
//!
//! State by lifetime: per mesh `Boundary` and `Layout`; kept across steps
//! while it serves `JacobianCache` (lagged Jacobian, factorisations,
//! preconditioner); per step `StepPlan` and `Iterate`; per accepted step
//! the accepted [`FluidState`] and `NewtonHistory` (extrapolation).
//!
//! Only the residual decides convergence, so a kept (lagged) Jacobian, a
//! kept preconditioner or a loose linear tolerance change the cost of a
//! step, not the tolerance its solution satisfies.

use std::time::Instant;

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use super::bc::FluidBcs;
use super::element::{element_kernel_with, gauss_points, ElementData, ElementLength, Geometry, KernelParams, TauTime};
use super::lanes::{self, residual_lanes, LaneData, LANES};
use super::linear::{BlockPreconditioner, LinearSolver, LinearSolverKind, LinearStats};
use super::sparse::{Pattern, SharedMut, NDOF};
use super::FluidError;
use crate::mesh::HexMesh;
use rayon::prelude::*;

// Boundary data (node roles, slip rows, traction weights) and restart
// support (history, reuse reset) live in their own files.
mod boundary;
mod restart;
mod time_step;

pub(crate) use boundary::face_normal_weights;
use boundary::Boundary;

/// A body force density (N/m^3).
#[derive(Clone, Default)]
pub enum BodyForce {
    #[default]
    None,
    /// The same force density everywhere and always (e.g. rho * g).
    Uniform([f64; 3]),
    /// f(x, t), e.g. manufactured solutions.
    Field(super::bc::SpaceTimeField),
}

impl std::fmt::Debug for BodyForce {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BodyForce::None => f.write_str("None"),
            BodyForce::Uniform(v) => write!(f, "Uniform({v:?})"),
            BodyForce::Field(_) => f.write_str("Field(<closure>)"),
        }
    }
}

/// Which stabilisation terms are on (all by default).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stabilisation {
    /// Streamline-upwind Petrov-Galerkin term on the momentum equation.
    pub supg: bool,
    /// Pressure-stabilising Petrov-Galerkin term (needed for Q1-Q1).
    pub pspg: bool,
    /// Grad-div (least-squares incompressibility) term.
    pub grad_div: bool,
    /// Whether the time step enters tau_M.
    pub tau_time: TauTime,
    /// The element length in tau.
    pub length: ElementLength,
    /// tau from the velocity at the element centre (4C's `EVALUATION_TAU
    /// element_center`) instead of at every Gauss point.
    pub tau_at_centre: bool,
}

impl Default for Stabilisation {
    fn default() -> Self {
        Stabilisation {
            supg: true,
            pspg: true,
            grad_div: true,
            tau_time: TauTime::WithDt,
            length: ElementLength::VolumeEquivalentDiameter,
            tau_at_centre: false,
        }
    }
}

/// Newton iteration control.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewtonParams {
    /// Maximum Newton (linear solve) iterations per step. Default 20.
    pub max_iterations: usize,
    /// Converged when |r| <= max(atol, rtol |r_0|) (Euclidean norm of the
    /// constrained residual, r_0 at the step's first iterate). Default 1e-8.
    pub rtol: f64,
    /// Absolute residual tolerance (N). Default 1e-13.
    pub atol: f64,
    /// Also converged when the update satisfies |dx|_inf <= increment_tol |x|_inf. Default 1e-11.
    pub increment_tol: f64,
    /// Step-relative velocity tolerance of a time step (0 disables): also
    /// converged when the estimated velocity error of the iterate,
    /// `q / (1 - q) |du_k|_inf` (`du_k` the velocity part of the update
    /// k >= 1, `q = max(|du_k| / |du_{k-1}|, eta_k)`: the contraction
    /// measured in this step, or the relative residual `eta_k` the linear
    /// solve of `du_k` reached when that is larger), is at most `step_tol |u^{k+1} - u_n|_inf`, the velocity change
    /// of the step (Hairer & Wanner's stopping rule for simplified Newton,
    /// IV.8). The nonlinear error then stays a fraction `step_tol` of what
    /// one step changes, far below the time discretisation error, without
    /// solving to an absolute residual the extrapolated start already
    /// nearly meets; the first solve of such a step stops at relative
    /// residual `forcing_first`, later ones at `forcing_later`. Default 1e-4:
    /// on the obstacle at 24x8x8 (40 steps) the velocity error against
    /// exact Newton is 6.5e-8 for 1e-5, 1e-4 and 1e-3 alike, five decades
    /// below the time discretisation error at dt = 1e-3 (7.4e-3, from dt
    /// vs dt/2; `fbi bench fluid-linearisation`); at 48x16x16 and 96x32x32
    /// the lagged Jacobian contracts by ~7e-3 per iteration and 1e-5 asks
    /// for a third solve in most steps, 1e-4 does not.
    pub step_tol: f64,
    /// The first this many iterations of a step use Picard (frozen convective
    /// velocity) linearisation. Default 0.
    pub picard_iterations: usize,
    /// Divergence when |r| > divergence_factor * |r_0|. Default 1e8.
    pub divergence_factor: f64,
    /// When the Jacobian is assembled. Default [`JacobianUpdate::Lagged`].
    pub jacobian: JacobianUpdate,
    /// Inexact Newton: upper bound of the relative linear tolerance (forcing
    /// term) of an iterative solve, `eta_k = max(0.5 target / |r_k|,
    /// min(forcing_max, 0.9 (|r_k| / |r_{k-1}|)^2))` (Eisenstat–Walker
    /// choice 2; `eta_0 = forcing_max`), never below the solver's own rtol;
    /// with [`NewtonParams::step_tol`] (transient steps) `eta_0 =
    /// max(forcing_first, forcing_max)`, `eta_k = max(forcing_later,
    /// forcing_max)`. 0 solves every system to the solver's rtol. Default
    /// 1e-4.
    pub forcing_max: f64,
    /// Relative linear tolerance of the first solve of a step under
    /// [`NewtonParams::step_tol`] (at least `forcing_max`). Default 1e-4.
    /// Measured on the obstacle with 1e-2 instead: at large steps (h =
    /// 1/16, dt = 5e-2, Courant 0.8, 10 steps, three to four Newton
    /// iterations a step) 474 FGMRES iterations against 590, CPU time 7.4
    /// s against 9.6 s; at the paper's step (96x32x32, dt = 1e-3) a third
    /// solve in most steps and a median step of 0.81-0.82 s against
    /// 0.67-0.69 s (`fbi bench step-cost`, quiet machine): a loose first
    /// solve pays only where Newton needs more than two iterations anyway.
    pub forcing_first: f64,
    /// Relative linear tolerance of the second and later solves of a step
    /// under [`NewtonParams::step_tol`] (with `forcing_max > 0`). Their
    /// updates are ~1e-2 of the first (measured on the obstacle), so a
    /// loose solve still leaves a small error. Default 1e-2: at 24x8x8 (40
    /// steps) the error against exact Newton is 3.1e-7 (1e-3: 6.5e-8; the
    /// time discretisation error is 7.4e-3); at 48x16x16 the second solve
    /// takes 11-12 FGMRES iterations instead of 16-17.
    pub forcing_later: f64,
    /// Start Newton from the linear extrapolation `u_n + dt/dt_{n-1} (u_n -
    /// u_{n-1})` instead of `u_n` (Dirichlet data replaced). Default true:
    /// with [`NewtonParams::step_tol`] a better start means fewer linear
    /// iterations (with the relative residual test alone it would only
    /// tighten the absolute target).
    pub extrapolate: bool,
    /// `Some(k)`: do exactly k linear solves per step and accept the result
    /// without a convergence test (a semi-implicit scheme; k = 1 with
    /// extrapolation is the linearised one-step-theta); the linear solves
    /// then stop at relative residual `max(solver rtol, forcing_max)`.
    /// Default None.
    pub fixed_iterations: Option<usize>,
}

/// When the Newton matrix is (re)assembled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JacobianUpdate {
    /// Every Newton iteration (exact Newton).
    EveryIteration,
    /// Keep the last assembled Jacobian (across iterations and steps of the
    /// same dt and theta) while it serves: re-assemble when an iteration
    /// reduces the residual by less than `contraction` (a ratio, e.g.
    /// 0.1), or when the matrix is `max_age` steps old.
    Lagged { contraction: f64, max_age: usize },
}

impl Default for JacobianUpdate {
    fn default() -> Self {
        JacobianUpdate::Lagged {
            contraction: 0.05,
            max_age: 20,
        }
    }
}

impl Default for NewtonParams {
    fn default() -> Self {
        NewtonParams {
            max_iterations: 20,
            rtol: 1e-8,
            atol: 1e-13,
            increment_tol: 1e-11,
            step_tol: 1e-4,
            picard_iterations: 0,
            divergence_factor: 1e8,
            jacobian: JacobianUpdate::default(),
            forcing_max: 1e-4,
            forcing_first: 1e-4,
            forcing_later: 1e-2,
            extrapolate: true,
            fixed_iterations: None,
        }
    }
}

/// Physical and numerical parameters of the native fluid.
#[derive(Clone, Debug)]
pub struct FluidParams {
    /// Density rho (kg/m^3). Default 1.
    pub rho: f64,
    /// Dynamic viscosity mu (Pa s). Default 1e-2.
    pub mu: f64,
    /// One-step-theta parameter in (0, 1]: 1 backward Euler, 0.5
    /// Crank-Nicolson. Default 1.
    pub theta: f64,
    /// Steady equations (`ddtSchemes { default steadyState; }`): every
    /// "step" solves the steady problem with the boundary data of its end
    /// time, from the last solution, as simpleFoam steps its pseudo time.
    /// Default false.
    pub steady: bool,
    /// Body force density. Default none.
    pub body_force: BodyForce,
    /// The convective term `rho (u . grad) u`. Default true; false solves
    /// the (unsteady) Stokes equations, which are linear: every step (and
    /// steady solve) is then one linear solve to the linear solver's own
    /// tolerance, with no further Newton iteration (the coupling terms
    /// must be linear in the fluid unknowns, as the penalty terms are;
    /// [`NewtonParams::fixed_iterations`] `Some(k)` asks for k solves).
    pub convection: bool,
    /// The conservative convective form rho div(u u) (4C's `CONVFORM
    /// conservative`); default false, the convective form rho (u.grad)u.
    pub conservative: bool,
    pub stabilisation: Stabilisation,
    pub newton: NewtonParams,
    /// Linear solver; `Auto` picks LU for small and block-preconditioned
    /// FGMRES for large systems.
    pub linear: LinearSolverKind,
    /// The block preconditioner of block-preconditioned FGMRES. Default
    /// [`BlockPreconditioner::default`].
    pub block_preconditioner: BlockPreconditioner,
}

impl Default for FluidParams {
    fn default() -> Self {
        FluidParams {
            rho: 1.0,
            mu: 1e-2,
            theta: 1.0,
            steady: false,
            body_force: BodyForce::None,
            convection: true,
            conservative: false,
            stabilisation: Stabilisation::default(),
            newton: NewtonParams::default(),
            linear: LinearSolverKind::Auto,
            block_preconditioner: BlockPreconditioner::default(),
        }
    }
}

/// The solution at one time level: nodal (u, v, w, p), interleaved per node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FluidState {
    pub time: f64,
    /// Number of accepted time steps.
    pub step: usize,
    /// `dofs[4 n + c]`: velocity components c = 0..2 and pressure c = 3 of node n.
    pub dofs: Vec<f64>,
}

/// What one Newton solve did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct StepStats {
    /// Index of the step being solved (accepted steps before it).
    pub step: usize,
    /// Time at the end of the step.
    pub time: f64,
    pub newton_iterations: usize,
    /// Linear iterations of each Newton iteration (1 for direct solves).
    pub linear_iterations: Vec<usize>,
    /// |r| of every assembled iterate.
    pub residuals: Vec<f64>,
    pub assembly_seconds: f64,
    /// Factorization / preconditioner setup.
    pub setup_seconds: f64,
    pub solve_seconds: f64,
    /// "direct", "gmres-ilu0" or "fgmres-block".
    pub linear_solver: &'static str,
    /// Time and counts per stage.
    pub profile: StepProfile,
    /// The estimated local time error of the step (m/s, max norm over the
    /// velocities without Dirichlet data; [`FluidSolver::time_error_order`]
    /// and the `time_step` module say how); None without enough accepted
    /// states before the step, and for steady solves.
    pub time_error: Option<f64>,
}

/// Where the time of one step (or, summed with [`StepProfile::add`], of a
/// run) went. Seconds are wall-clock.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct StepProfile {
    /// Steps summed into this profile.
    pub steps: usize,
    pub newton_iterations: usize,
    /// Residual + Jacobian assemblies, and their time (with boundary
    /// conditions and coupling terms).
    pub jacobian_assemblies: usize,
    pub jacobian_seconds: f64,
    /// Residual-only assemblies and their time.
    pub residual_assemblies: usize,
    pub residual_seconds: f64,
    /// Preconditioner / factorization builds or refreshes, and their time.
    pub preconditioner_builds: usize,
    pub preconditioner_seconds: f64,
    pub linear_solves: usize,
    pub linear_iterations: usize,
    pub linear_seconds: f64,
    /// The coupling hook's time (terms for every iteration).
    pub coupling_seconds: f64,
}

impl StepProfile {
    /// Accumulates another profile (e.g. over the steps of a run).
    pub fn add(&mut self, o: &StepProfile) {
        self.steps += o.steps;
        self.newton_iterations += o.newton_iterations;
        self.jacobian_assemblies += o.jacobian_assemblies;
        self.jacobian_seconds += o.jacobian_seconds;
        self.residual_assemblies += o.residual_assemblies;
        self.residual_seconds += o.residual_seconds;
        self.preconditioner_builds += o.preconditioner_builds;
        self.preconditioner_seconds += o.preconditioner_seconds;
        self.linear_solves += o.linear_solves;
        self.linear_iterations += o.linear_iterations;
        self.linear_seconds += o.linear_seconds;
        self.coupling_seconds += o.coupling_seconds;
    }

    /// Total of the timed stages (s).
    pub fn total_seconds(&self) -> f64 {
        self.jacobian_seconds
            + self.residual_seconds
            + self.preconditioner_seconds
            + self.linear_seconds
            + self.coupling_seconds
    }
}

impl std::fmt::Display for StepProfile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let k = self.steps.max(1) as f64;
        write!(
            f,
            "per step: {:.3} s = jacobian {:.3} s ({:.2}x) + residual {:.3} s ({:.2}x) + \
             preconditioner {:.3} s ({:.2}x) + linear {:.3} s ({:.1} it) + coupling {:.3} s; \
             {:.2} Newton",
            self.total_seconds() / k,
            self.jacobian_seconds / k,
            self.jacobian_assemblies as f64 / k,
            self.residual_seconds / k,
            self.residual_assemblies as f64 / k,
            self.preconditioner_seconds / k,
            self.preconditioner_builds as f64 / k,
            self.linear_seconds / k,
            self.linear_iterations as f64 / k,
            self.coupling_seconds / k,
            self.newton_iterations as f64 / k,
        )
    }
}

/// Read-only view of the Newton state given to a [`CouplingHook`].
pub struct HookContext<'a> {
    /// Time at the end of the step, t_{n+1}.
    pub time: f64,
    pub dt: f64,
    pub theta: f64,
    /// 0 for the first iterate of the step.
    pub newton_iteration: usize,
    /// Current iterate, interleaved (u, v, w, p) per node.
    pub dofs: &'a [f64],
}

impl HookContext<'_> {
    pub fn velocity(&self, node: usize) -> Vector3<f64> {
        Vector3::new(
            self.dofs[4 * node],
            self.dofs[4 * node + 1],
            self.dofs[4 * node + 2],
        )
    }
}

/// Extra momentum terms from a coupling, for one Newton iteration.
///
/// They enter the momentum residual of node `a` as
/// `r_a += sum_b c_ab u_b - f_a` and the Jacobian as `c_ab I_3` on the
/// velocity block (a, b): the penalty `eps K_FF` and `eps K_FB v_b`. Any
/// time weighting (theta) is the caller's choice, already in the numbers.
/// Node pairs must share a cell (K_FF of a segment inside one cell does).
#[derive(Clone, Debug, Default)]
pub struct CouplingTerms {
    /// (a, b, c_ab) entries; repeated pairs add up.
    pub blocks: Vec<(usize, usize, f64)>,
    /// (a, f_a) nodal forces (N); repeated nodes add up.
    pub forces: Vec<(usize, [f64; 3])>,
}

impl CouplingTerms {
    pub fn clear(&mut self) {
        self.blocks.clear();
        self.forces.clear();
    }
}

/// Called before every Newton assembly to (re)fill coupling terms.
pub trait CouplingHook {
    fn terms(&mut self, ctx: &HookContext, terms: &mut CouplingTerms);
}

impl<F: FnMut(&HookContext, &mut CouplingTerms)> CouplingHook for F {
    fn terms(&mut self, ctx: &HookContext, terms: &mut CouplingTerms) {
        self(ctx, terms)
    }
}

/// No coupling.
pub struct NoCoupling;

impl CouplingHook for NoCoupling {
    fn terms(&mut self, _: &HookContext, _: &mut CouplingTerms) {}
}

/// What the mesh fixes for every assembly (per mesh): the sparsity pattern
/// with its scatter map and colouring, the diagonal positions, the shape
/// gradients per cell.
struct Layout {
    pattern: Pattern,
    /// Position of each row's diagonal entry in the pattern.
    diag: Vec<usize>,
    /// Shape gradients per cell (shared by translated cells).
    geometry: Geometry,
}

impl Layout {
    fn new(mesh: &HexMesh) -> Layout {
        let pattern = Pattern::new(mesh.n_points(), &mesh.cells);
        let geometry = Geometry::new(&mesh.points, &mesh.cells);
        let diag = pattern.diagonal_positions();
        Layout {
            pattern,
            diag,
            geometry,
        }
    }
}

/// The Newton matrix and what the linear solver built from it, kept across
/// Newton iterations and steps (the lagged Jacobian) until dt, theta or the
/// coupling blocks change, an iteration contracts poorly, or it is
/// `max_age` steps old.
struct JacobianCache {
    /// Matrix values on the pattern: the last assembled Jacobian.
    values: Vec<f64>,
    /// Factorisations and block preconditioner (possibly of an older matrix).
    linear: LinearSolver,
    /// (1/dt, theta) of the Jacobian held in `values`, None when `values`
    /// holds no usable Jacobian.
    key: Option<(u64, u64)>,
    /// Steps accepted since it was assembled.
    age: usize,
    /// The coupling blocks inside it.
    blocks: Vec<(usize, usize, f64)>,
}

impl JacobianCache {
    fn new(params: &FluidParams, pattern: &Pattern) -> JacobianCache {
        JacobianCache {
            values: vec![0.0; pattern.nnz()],
            linear: linear_solver(params, pattern),
            key: None,
            age: 0,
            blocks: Vec::new(),
        }
    }

    /// At the start of a step with `key` = (1/dt, theta): a matrix of
    /// another key is unusable (and the preconditioner out of date), one
    /// older than `max_age` steps is re-assembled.
    fn expire(&mut self, key: (u64, u64), max_age: usize) {
        if self.key != Some(key) {
            self.key = None;
            self.linear.invalidate();
        }
        if self.age > max_age {
            self.key = None;
        }
    }

    /// A Jacobian was just assembled (with `blocks`) and constrained; `key`
    /// None marks it as not reusable (Picard).
    fn assembled(&mut self, key: Option<(u64, u64)>, blocks: &Vec<(usize, usize, f64)>) {
        self.key = key;
        self.age = 0;
        self.blocks.clone_from(blocks);
        self.linear.matrix_changed();
    }

    /// Forgets everything kept: a new linear solver, no usable matrix.
    fn forget(&mut self, params: &FluidParams, pattern: &Pattern) {
        self.linear = linear_solver(params, pattern);
        self.key = None;
        self.age = 0;
        self.blocks.clear();
    }
}

/// The linear solver `params` ask for, bound to `pattern`.
fn linear_solver(params: &FluidParams, pattern: &Pattern) -> LinearSolver {
    LinearSolver::with_block(
        params.linear,
        &params.block_preconditioner,
        &pattern.row_ptr,
        &pattern.col,
    )
}

/// The Newton iterate of the step being solved (per step, refreshed every
/// Newton iteration): the trial state, its residual and the coupling terms
/// at it.
struct Iterate {
    trial: Vec<f64>,
    residual: Vec<f64>,
    terms: CouplingTerms,
}

/// The accepted states before the current one and the steps that left
/// them: what the extrapolated Newton start and the local time error
/// estimate's predictor need (updated per accepted step, in restart files).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PastStates {
    /// The accepted state before the last accepted step, and that step's dt.
    pub previous: Option<(Vec<f64>, f64)>,
    /// The one before `previous`, and the step from it to `previous`.
    pub older: Option<(Vec<f64>, f64)>,
}

/// [`PastStates`] and their recent values (updated per accepted step).
#[derive(Default)]
struct NewtonHistory {
    past: PastStates,
    /// `past` of the last few accepted states, keyed by their (step, time):
    /// a restored state of this run gets its history back, so repeating a
    /// step reproduces it.
    recent: Vec<(usize, f64, PastStates)>,
}

impl NewtonHistory {
    /// `dofs`, the state before a step of `dt`, becomes `previous`; the
    /// former `previous` becomes `older` (buffers are recycled).
    fn remember(&mut self, dofs: &[f64], dt: f64) {
        let mut buf = self.past.older.take().map(|p| p.0).unwrap_or_default();
        buf.clear();
        buf.extend_from_slice(dofs);
        self.past.older = self.past.previous.replace((buf, dt));
    }

    /// Forgets the states before the current one (a new initial condition).
    fn clear(&mut self) {
        self.past = PastStates::default();
    }

    /// Files `past` under the newly accepted (step, time).
    fn record(&mut self, step: usize, time: f64) {
        if self.past.previous.is_some() {
            if self.recent.len() >= 3 {
                self.recent.remove(0);
            }
            self.recent.push((step, time, self.past.clone()));
        }
    }

    /// The `past` filed under (step, time), if any.
    fn lookup(&self, step: usize, time: f64) -> PastStates {
        self.recent
            .iter()
            .find(|h| h.0 == step && h.1 == time)
            .map(|h| h.2.clone())
            .unwrap_or_default()
    }
}

/// How one step's Newton loop runs, fixed at its start (per step).
struct StepPlan {
    /// t_n + theta dt: where the traction data are evaluated.
    t_theta: f64,
    /// (1/dt, theta) as bits: the key of a Jacobian assembled in this step.
    key: (u64, u64),
    /// A kept Jacobian is replaced when an iteration reduces the residual
    /// by less than this ratio, or when it is older than `max_age` steps.
    contraction: f64,
    max_age: usize,
    /// Stokes is linear: one solve to the solver's tolerance is the solution.
    linear_problem: bool,
    /// Exactly this many solves, no convergence test.
    fixed_iterations: Option<usize>,
    /// Index of the last iteration.
    max_it: usize,
    /// The step-relative velocity test ([`NewtonParams::step_tol`]) is on.
    step_test: bool,
}

impl StepPlan {
    fn new(
        np: &NewtonParams,
        convection: bool,
        kp: &KernelParams,
        t_new: f64,
        t_old: f64,
        dt: f64,
    ) -> StepPlan {
        let t_theta = t_old + kp.theta * (t_new - t_old);
        let key = (kp.inv_dt.to_bits(), kp.theta.to_bits());
        let (contraction, max_age) = match np.jacobian {
            JacobianUpdate::EveryIteration => (0.0, 0),
            JacobianUpdate::Lagged {
                contraction,
                max_age,
            } => (contraction, max_age),
        };
        let linear_problem = !convection;
        let fixed_iterations = if linear_problem {
            Some(np.fixed_iterations.unwrap_or(1))
        } else {
            np.fixed_iterations
        };
        let max_it = fixed_iterations.unwrap_or(np.max_iterations);
        let step_test = fixed_iterations.is_none() && np.step_tol > 0.0 && dt.is_finite();
        StepPlan {
            t_theta,
            key,
            contraction,
            max_age,
            linear_problem,
            fixed_iterations,
            max_it,
            step_test,
        }
    }

    /// Inexact Newton forcing term (see [`NewtonParams::forcing_max`]) of
    /// iteration `it` at residual `rn` (`r_prev` the previous one, `target`
    /// the residual tolerance); 0 for the solver's own tolerance.
    fn forcing(
        &self,
        np: &NewtonParams,
        it: usize,
        rn: f64,
        r_prev: Option<f64>,
        target: f64,
    ) -> f64 {
        if self.linear_problem {
            0.0
        } else if self.fixed_iterations.is_some() {
            np.forcing_max
        } else if np.forcing_max > 0.0 && self.step_test {
            // The velocity test, not the residual, ends the step.
            if it == 0 {
                np.forcing_first.max(np.forcing_max)
            } else {
                np.forcing_later.max(np.forcing_max)
            }
        } else if np.forcing_max > 0.0 {
            let ew = match r_prev {
                None => np.forcing_max,
                Some(a) => 0.9 * (rn / a).powi(2),
            };
            (0.5 * target / rn).max(ew.min(np.forcing_max))
        } else {
            0.0
        }
    }

    /// Whether the update `u` (solved to relative residual `loose`, reached
    /// `relative_residual`) ends the step: the increment test, or the
    /// step-relative velocity test. Records `u.du` in `track`.
    fn update_converged(
        &self,
        np: &NewtonParams,
        track: &mut NewtonTrack,
        u: &UpdateNorms,
        loose: f64,
        relative_residual: f64,
    ) -> bool {
        // The increment test is only meaningful for exact solves.
        if self.fixed_iterations.is_none() && loose == 0.0 && u.dmax <= np.increment_tol * u.xmax {
            return true;
        }
        // Step-relative velocity test (transient steps only), from the
        // second update on: the contraction is measured in this step
        // (one from an earlier step misleads: measured on the
        // obstacle, a lagged Jacobian contracts worse as the flow
        // leaves the state it was assembled at).
        // The update du_k itself is only as exact as its linear solve:
        // the error left is bounded by the larger of the contraction and
        // the solve's relative residual.
        let q = track
            .du_prev
            .filter(|p| *p > 0.0)
            .map(|p| (u.du / p).max(relative_residual));
        track.du_prev = Some(u.du);
        if let Some(q) = q {
            if self.step_test && q < 1.0 && q / (1.0 - q) * u.du <= np.step_tol * u.dstep {
                return true;
            }
        }
        false
    }
}

/// What the Newton loop of one step carries from iteration to iteration.
#[derive(Default)]
struct NewtonTrack {
    /// |r| of the step's first iterate.
    r0: Option<f64>,
    /// |r| of the previous iterate.
    r_prev: Option<f64>,
    /// Velocity part |du|_inf of the previous update.
    du_prev: Option<f64>,
}

/// Norms of one Newton update, measured while it is added.
struct UpdateNorms {
    /// |dx|_inf and |x|_inf of the whole update and new iterate.
    dmax: f64,
    xmax: f64,
    /// Velocity update |du|_inf and velocity change of the step |u - u_n|_inf.
    du: f64,
    dstep: f64,
    /// Every entry of the update is finite (f64::max drops NaN).
    finite: bool,
}

/// The native Q1-Q1 Navier-Stokes solver on a hex mesh.
pub struct FluidSolver {
    mesh: HexMesh,
    params: FluidParams,
    boundary: Boundary,
    layout: Layout,
    /// The accepted state.
    state: FluidState,
    iterate: Iterate,
    jacobian: JacobianCache,
    history: NewtonHistory,
}

impl FluidSolver {
    /// Checks parameters and boundary conditions, builds the sparse pattern.
    pub fn new(mesh: HexMesh, params: FluidParams, bcs: FluidBcs) -> Result<Self, FluidError> {
        check_params(&params)?;
        let boundary = Boundary::new(&mesh, &bcs)?;
        let layout = Layout::new(&mesh);
        let jacobian = JacobianCache::new(&params, &layout.pattern);
        let ndof = layout.pattern.n_rows();
        Ok(FluidSolver {
            mesh,
            params,
            boundary,
            layout,
            state: FluidState {
                time: 0.0,
                step: 0,
                dofs: vec![0.0; ndof],
            },
            iterate: Iterate {
                trial: vec![0.0; ndof],
                residual: vec![0.0; ndof],
                terms: CouplingTerms::default(),
            },
            jacobian,
            history: NewtonHistory::default(),
        })
    }

    pub fn mesh(&self) -> &HexMesh {
        &self.mesh
    }

    pub fn params(&self) -> &FluidParams {
        &self.params
    }

    /// Replaces the Newton controls (takes effect at the next step).
    pub fn set_newton(&mut self, newton: NewtonParams) {
        self.params.newton = newton;
        self.jacobian.key = None;
    }

    /// Replaces the linear solver (built afresh at the next solve).
    pub fn set_linear_solver(&mut self, kind: LinearSolverKind) {
        self.params.linear = kind;
        self.jacobian.linear = linear_solver(&self.params, &self.layout.pattern);
        self.jacobian.key = None;
    }

    /// Number of unknowns (4 per node).
    pub fn n_dofs(&self) -> usize {
        self.state.dofs.len()
    }

    /// Number of stored matrix entries.
    pub fn nnz(&self) -> usize {
        self.layout.pattern.nnz()
    }

    /// "direct", "gmres-ilu0" or "fgmres-block": the solver `Auto` resolved to.
    pub fn linear_solver_name(&self) -> &'static str {
        self.jacobian.linear.name()
    }

    /// The block preconditioner's settings when the linear solver is
    /// block-preconditioned FGMRES ("fgmres-block"), else None.
    pub fn block_preconditioner(&self) -> Option<BlockPreconditioner> {
        matches!(self.jacobian.linear, LinearSolver::Block(_))
            .then_some(self.params.block_preconditioner)
    }

    /// Time of the accepted state.
    pub fn time(&self) -> f64 {
        self.state.time
    }

    /// The accepted state (for output, monitors, restart).
    pub fn state(&self) -> &FluidState {
        &self.state
    }

    /// Replaces the accepted state (restart); checks its size.
    pub fn restore(&mut self, state: FluidState) -> Result<(), FluidError> {
        if state.dofs.len() != self.n_dofs() {
            return Err(FluidError::StateSize {
                expected: self.n_dofs(),
                got: state.dofs.len(),
            });
        }
        self.iterate.trial.copy_from_slice(&state.dofs);
        self.history.past = self.history.lookup(state.step, state.time);
        self.state = state;
        Ok(())
    }

    /// Velocity of node `n` in the accepted state.
    pub fn velocity(&self, n: usize) -> Vector3<f64> {
        let d = &self.state.dofs;
        Vector3::new(d[4 * n], d[4 * n + 1], d[4 * n + 2])
    }

    /// All nodal velocities of the accepted state.
    pub fn velocities(&self) -> Vec<Vector3<f64>> {
        (0..self.mesh.n_points())
            .map(|n| self.velocity(n))
            .collect()
    }

    /// All nodal pressures of the accepted state (Pa).
    pub fn pressures(&self) -> Vec<f64> {
        self.state
            .dofs
            .iter()
            .skip(3)
            .step_by(NDOF)
            .copied()
            .collect()
    }

    /// Sets the accepted velocity from a field (initial condition) at the current time.
    pub fn set_velocity(&mut self, f: impl Fn(&Point3<f64>) -> Vector3<f64>) {
        for (n, x) in self.mesh.points.iter().enumerate() {
            let u = f(x);
            self.state.dofs[4 * n..4 * n + 3].copy_from_slice(u.as_slice());
        }
        self.iterate.trial.copy_from_slice(&self.state.dofs);
        self.history.clear();
    }

    /// Sets the accepted pressure from a field.
    pub fn set_pressure(&mut self, f: impl Fn(&Point3<f64>) -> f64) {
        for (n, x) in self.mesh.points.iter().enumerate() {
            self.state.dofs[4 * n + 3] = f(x);
        }
        self.iterate.trial.copy_from_slice(&self.state.dofs);
        self.history.clear();
    }

    /// Flux `int u . n dA` through a patch (outward normal), accepted state.
    pub fn patch_flux(&self, patch: &str) -> Option<f64> {
        let p = self.mesh.patch(patch)?;
        let mut q = 0.0;
        for f in &p.faces {
            let w = face_normal_weights(&self.mesh, &f.nodes);
            for (k, &n) in f.nodes.iter().enumerate() {
                q += w[k][0] * self.state.dofs[4 * n]
                    + w[k][1] * self.state.dofs[4 * n + 1]
                    + w[k][2] * self.state.dofs[4 * n + 2];
            }
        }
        Some(q)
    }

    /// Advances the accepted state by `dt` (solve + accept).
    pub fn step(&mut self, dt: f64) -> Result<StepStats, FluidError> {
        self.step_with(dt, &mut NoCoupling)
    }

    /// Like [`step`](Self::step) with coupling terms refreshed every Newton iteration.
    pub fn step_with(
        &mut self,
        dt: f64,
        hook: &mut dyn CouplingHook,
    ) -> Result<StepStats, FluidError> {
        let stats = self.solve_step(dt, hook)?;
        self.accept_step(dt);
        Ok(stats)
    }

    /// Solves the step from the accepted state at t_n to t_n + dt into the
    /// trial state without accepting it (partitioned coupling iterates this).
    pub fn solve_step(
        &mut self,
        dt: f64,
        hook: &mut dyn CouplingHook,
    ) -> Result<StepStats, FluidError> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(FluidError::InvalidParameter {
                name: "dt",
                value: dt,
                reason: "must be positive and finite",
            });
        }
        let t_new = self.state.time + dt;
        if self.params.steady {
            // No time derivative, data of t_new; no extrapolation over
            // the pseudo step (the start is the last solution).
            let kp = self.kernel_params(0.0, 1.0);
            let saved = self.history.past.previous.take();
            let stats = self.newton(t_new, t_new, f64::INFINITY, kp, hook);
            self.history.past.previous = saved;
            return stats;
        }
        let kp = self.kernel_params(1.0 / dt, self.params.theta);
        let mut stats = self.newton(t_new, self.state.time, dt, kp, hook)?;
        stats.time_error = self.time_error_estimate(dt);
        Ok(stats)
    }

    /// Accepts the trial state of the last [`solve_step`](Self::solve_step).
    pub fn accept_step(&mut self, dt: f64) {
        self.history.remember(&self.state.dofs, dt);
        self.jacobian.age += 1;
        self.state.dofs.copy_from_slice(&self.iterate.trial);
        self.state.time += dt;
        self.state.step += 1;
        self.history.record(self.state.step, self.state.time);
    }

    /// Solves the steady equations at the current time (no time derivative,
    /// theta = 1) and accepts the result; time does not advance.
    pub fn solve_steady(&mut self, hook: &mut dyn CouplingHook) -> Result<StepStats, FluidError> {
        let t = self.state.time;
        let kp = self.kernel_params(0.0, 1.0);
        let stats = self.newton(t, t, f64::INFINITY, kp, hook);
        let stats = stats?;
        self.state.dofs.copy_from_slice(&self.iterate.trial);
        Ok(stats)
    }

    fn kernel_params(&self, inv_dt: f64, theta: f64) -> KernelParams {
        let s = self.params.stabilisation;
        KernelParams {
            rho: self.params.rho,
            mu: self.params.mu,
            theta,
            inv_dt,
            supg: s.supg,
            pspg: s.pspg,
            grad_div: s.grad_div,
            tau_time: s.tau_time,
            newton: true,
            convection: self.params.convection,
            h_factor: s.length.factor(),
            conservative: self.params.conservative,
            tau_at_centre: s.tau_at_centre,
        }
    }

    /// Newton's method for one step from the accepted state at `t_old` to
    /// `t_new`: start value and boundary data, then per iteration coupling
    /// terms, assembly, convergence test, linear solve and update.
    fn newton(
        &mut self,
        t_new: f64,
        t_old: f64,
        dt: f64,
        mut kp: KernelParams,
        hook: &mut dyn CouplingHook,
    ) -> Result<StepStats, FluidError> {
        let np = self.params.newton;
        let mut stats = StepStats {
            step: self.state.step,
            time: t_new,
            linear_solver: self.linear_solver_name(),
            ..Default::default()
        };
        stats.profile.steps = 1;
        self.start_value(dt);
        self.boundary
            .impose(&self.mesh, &mut self.iterate.trial, t_new)?;
        let plan = StepPlan::new(&np, self.params.convection, &kp, t_new, t_old, dt);
        self.jacobian.expire(plan.key, plan.max_age);
        let mut dx = vec![0.0; self.n_dofs()];
        let mut track = NewtonTrack::default();
        for it in 0..=plan.max_it {
            if plan.fixed_iterations.is_some() && it == plan.max_it {
                return Ok(stats);
            }
            self.refill_coupling(hook, t_new, dt, kp.theta, it, &mut stats.profile);
            kp.newton = it >= np.picard_iterations;
            self.assemble_iterate(&kp, &plan, it, t_new, t_old, &track, &mut stats)?;
            let rn = norm(&self.iterate.residual);
            stats.residuals.push(rn);
            let r_first = *track.r0.get_or_insert(rn);
            self.check_residual(&stats, rn, r_first)?;
            let target = np.atol.max(np.rtol * r_first);
            if plan.fixed_iterations.is_some() {
                if it == plan.max_it {
                    return Ok(stats);
                }
            } else if rn <= target {
                return Ok(stats);
            }
            if it == plan.max_it {
                break;
            }
            let loose = plan.forcing(&np, it, rn, track.r_prev, target);
            track.r_prev = Some(rn);
            let ls = self.solve_correction(&mut dx, loose, t_new, &mut stats)?;
            let update = self.apply_update(&dx);
            if !update.finite || !update.dmax.is_finite() {
                return Err(self.failure(&stats, "Newton update is not finite"));
            }
            if plan.update_converged(&np, &mut track, &update, loose, ls.relative_residual) {
                return Ok(stats);
            }
        }
        Err(FluidError::NotConverged {
            step: stats.step,
            time: t_new,
            residuals: stats.residuals,
        })
    }

    /// The Newton start: the accepted state, or its linear extrapolation.
    fn start_value(&mut self, dt: f64) {
        self.iterate.trial.copy_from_slice(&self.state.dofs);
        if !self.params.newton.extrapolate || !dt.is_finite() {
            return;
        }
        if let Some((prev, dt_prev)) = &self.history.past.previous {
            let w = dt / dt_prev;
            self.iterate
                .trial
                .par_iter_mut()
                .zip(prev.par_iter())
                .for_each(|(x, p)| *x += w * (*x - p));
        }
    }

    /// Refills the coupling terms at the iterate `it` (the hook's time goes
    /// to the profile).
    fn refill_coupling(
        &mut self,
        hook: &mut dyn CouplingHook,
        t_new: f64,
        dt: f64,
        theta: f64,
        it: usize,
        profile: &mut StepProfile,
    ) {
        let ctx = HookContext {
            time: t_new,
            dt,
            theta,
            newton_iteration: it,
            dofs: &self.iterate.trial,
        };
        let tc = Instant::now();
        self.iterate.terms.clear();
        hook.terms(&ctx, &mut self.iterate.terms);
        profile.coupling_seconds += tc.elapsed().as_secs_f64();
    }

    /// Whether iteration `it` starts with a new Jacobian: when there is
    /// none, exact Newton asks for it, the coupling blocks differ from
    /// those inside the kept one, or Picard iterations run (and the first
    /// Newton iteration after them).
    fn jacobian_due(&self, it: usize, max_it: usize) -> bool {
        let np = &self.params.newton;
        it < max_it
            && (self.jacobian.key.is_none()
                || self.iterate.terms.blocks != self.jacobian.blocks
                || matches!(np.jacobian, JacobianUpdate::EveryIteration)
                || (np.picard_iterations > 0 && it <= np.picard_iterations))
    }

    /// The constrained residual of the iterate and, when due, a new
    /// constrained Jacobian: with a kept Jacobian the residual alone, then a
    /// new Jacobian (second pass) only when the kept one contracted the
    /// residual poorly.
    #[allow(clippy::too_many_arguments)]
    fn assemble_iterate(
        &mut self,
        kp: &KernelParams,
        plan: &StepPlan,
        it: usize,
        t_new: f64,
        t_old: f64,
        track: &NewtonTrack,
        stats: &mut StepStats,
    ) -> Result<(), FluidError> {
        let np = self.params.newton;
        let picard = !kp.newton;
        let mut want_jacobian = self.jacobian_due(it, plan.max_it);
        let mut passes = 0;
        loop {
            let ta = Instant::now();
            self.assemble(kp, t_new, t_old, want_jacobian)?;
            self.boundary
                .add_traction(&mut self.iterate.residual, plan.t_theta)?;
            self.add_coupling(want_jacobian)?;
            self.boundary
                .constrain_residual(&mut self.iterate.residual, &self.iterate.trial);
            if want_jacobian {
                self.boundary.constrain_matrix(
                    &self.layout.pattern,
                    &self.layout.diag,
                    &mut self.jacobian.values,
                );
                let key = if picard { None } else { Some(plan.key) };
                self.jacobian.assembled(key, &self.iterate.terms.blocks);
            }
            let secs = ta.elapsed().as_secs_f64();
            stats.assembly_seconds += secs;
            if want_jacobian {
                stats.profile.jacobian_assemblies += 1;
                stats.profile.jacobian_seconds += secs;
            } else {
                stats.profile.residual_assemblies += 1;
                stats.profile.residual_seconds += secs;
            }
            passes += 1;
            if want_jacobian || passes > 1 || it == plan.max_it {
                return Ok(());
            }
            let (Some(a), Some(r0v)) = (track.r_prev, track.r0) else {
                return Ok(());
            };
            let rn = norm(&self.iterate.residual);
            let target = np.atol.max(np.rtol * r0v);
            if rn <= target || rn <= plan.contraction * a {
                return Ok(());
            }
            want_jacobian = true;
        }
    }

    /// A residual that is not finite or grew beyond `divergence_factor`
    /// times the first ends the step.
    fn check_residual(&self, stats: &StepStats, rn: f64, r_first: f64) -> Result<(), FluidError> {
        let np = &self.params.newton;
        if !rn.is_finite() {
            return Err(self.failure(stats, "residual is not finite"));
        }
        if rn > np.divergence_factor * r_first.max(np.atol) {
            return Err(self.failure(
                stats,
                "residual grew beyond divergence_factor times the first residual",
            ));
        }
        Ok(())
    }

    /// Solves `J dx = -r` to relative residual `loose` (0: the solver's
    /// own tolerance) and records the solve in `stats`.
    fn solve_correction(
        &mut self,
        dx: &mut [f64],
        loose: f64,
        t_new: f64,
        stats: &mut StepStats,
    ) -> Result<LinearStats, FluidError> {
        self.iterate.residual.iter_mut().for_each(|r| *r = -*r);
        let ls = self
            .jacobian
            .linear
            .solve(
                &self.layout.pattern.row_ptr,
                &self.layout.pattern.col,
                &self.jacobian.values,
                &self.iterate.residual,
                dx,
                loose,
            )
            .map_err(|e| FluidError::Linear {
                step: stats.step,
                time: t_new,
                residuals: stats.residuals.clone(),
                source: e,
            })?;
        stats.newton_iterations += 1;
        stats.linear_iterations.push(ls.iterations);
        stats.setup_seconds += ls.setup_seconds;
        stats.solve_seconds += ls.solve_seconds;
        let pr = &mut stats.profile;
        pr.newton_iterations += 1;
        pr.linear_solves += 1;
        pr.linear_iterations += ls.iterations;
        pr.linear_seconds += ls.solve_seconds;
        pr.preconditioner_seconds += ls.setup_seconds;
        if ls.rebuilt {
            pr.preconditioner_builds += 1;
        }
        Ok(ls)
    }

    /// Adds the update to the trial state and measures it.
    fn apply_update(&mut self, dx: &[f64]) -> UpdateNorms {
        let mut u = UpdateNorms {
            dmax: 0.0,
            xmax: 0.0,
            du: 0.0,
            dstep: 0.0,
            finite: true,
        };
        for (i, ((x, d), xo)) in self
            .iterate
            .trial
            .iter_mut()
            .zip(dx)
            .zip(&self.state.dofs)
            .enumerate()
        {
            *x += d;
            u.finite &= d.is_finite();
            u.dmax = u.dmax.max(d.abs());
            u.xmax = u.xmax.max(x.abs());
            if i % NDOF != NDOF - 1 {
                u.du = u.du.max(d.abs());
                u.dstep = u.dstep.max((*x - xo).abs());
            }
        }
        u
    }

    fn failure(&self, stats: &StepStats, reason: &'static str) -> FluidError {
        FluidError::Diverged {
            step: stats.step,
            time: stats.time,
            residuals: stats.residuals.clone(),
            reason,
        }
    }

    /// Element residuals into the iterate's residual and, with `jacobian`,
    /// element Jacobians into the matrix values.
    fn assemble(
        &mut self,
        kp: &KernelParams,
        t_new: f64,
        t_old: f64,
        jacobian: bool,
    ) -> Result<(), FluidError> {
        if jacobian {
            self.jacobian.values.par_iter_mut().for_each(|v| *v = 0.0);
        }
        self.iterate.residual.par_iter_mut().for_each(|v| *v = 0.0);
        let vals = SharedMut(self.jacobian.values.as_mut_ptr());
        let res = SharedMut(self.iterate.residual.as_mut_ptr());
        let (mesh, pat, geo, x, xo, bf) = (
            &self.mesh,
            &self.layout.pattern,
            &self.layout.geometry,
            &self.iterate.trial,
            &self.state.dofs,
            &self.params.body_force,
        );
        let element_data = |c: usize| {
            let cell = &mesh.cells[c];
            let xe = cell.map(|n| {
                let p = mesh.points[n];
                [p.x, p.y, p.z]
            });
            let (f, f_old) = match bf {
                BodyForce::None => ([[0.0; 3]; 8], [[0.0; 3]; 8]),
                BodyForce::Uniform(v) => ([*v; 8], [*v; 8]),
                BodyForce::Field(func) => {
                    let gp = gauss_points(&xe);
                    let ev = |t: f64| {
                        gp.map(|g| {
                            let v = func(&Point3::new(g[0], g[1], g[2]), t);
                            [v.x, v.y, v.z]
                        })
                    };
                    (ev(t_new), ev(t_old))
                }
            };
            ElementData {
                x: xe,
                q: cell.map(|n| [x[4 * n], x[4 * n + 1], x[4 * n + 2], x[4 * n + 3]]),
                u_old: cell.map(|n| [xo[4 * n], xo[4 * n + 1], xo[4 * n + 2]]),
                f,
                f_old,
            }
        };
        if !jacobian && lanes::handles(kp) {
            // The residual alone: LANES cells per kernel call (bit-identical
            // to the scalar kernel, see `lanes`).
            for colour in &pat.colours {
                colour.par_chunks(LANES).for_each(|group| {
                    let mut d = LaneData::zero();
                    let mut geos = [geo.of(group[0] as usize); LANES];
                    for k in 0..LANES {
                        // A short last group repeats its last cell; those
                        // lanes are computed and dropped.
                        let c = group[k.min(group.len() - 1)] as usize;
                        let e = element_data(c);
                        geos[k] = geo.of(c);
                        for a in 0..8 {
                            for i in 0..4 {
                                d.q[a][i][k] = e.q[a][i];
                            }
                            for i in 0..3 {
                                d.u_old[a][i][k] = e.u_old[a][i];
                                d.f[a][i][k] = e.f[a][i];
                                d.f_old[a][i][k] = e.f_old[a][i];
                            }
                        }
                    }
                    let mut r = [[0.0; LANES]; 32];
                    residual_lanes(kp, &d, geos, &mut r);
                    for (k, &c) in group.iter().enumerate() {
                        let cell = &mesh.cells[c as usize];
                        for a in 0..8 {
                            for i in 0..NDOF {
                                // SAFETY: rows of one colour are disjoint
                                // (as in the Jacobian pass below).
                                unsafe { res.add(NDOF * cell[a] + i, r[4 * a + i][k]) };
                            }
                        }
                    }
                });
            }
            return Ok(());
        }
        for colour in &pat.colours {
            colour.par_iter().for_each(|&c| {
                let c = c as usize;
                let cell = &mesh.cells[c];
                let e = element_data(c);
                let mut r = [0.0; 32];
                let mut k = [[0.0; 32]; 32];
                element_kernel_with(kp, &e, geo.of(c), &mut r, Some(&mut k));
                let sc = &pat.scatter[64 * c..64 * c + 64];
                for a in 0..8 {
                    let na = cell[a];
                    for i in 0..NDOF {
                        let base = pat.row_ptr[NDOF * na + i];
                        // SAFETY: rows of node `na` are written only by cells
                        // containing `na`, and no two cells of one colour
                        // share a node; indices are within the pattern.
                        unsafe {
                            res.add(NDOF * na + i, r[4 * a + i]);
                            for b in 0..8 {
                                let p0 = base + NDOF * sc[8 * a + b] as usize;
                                for j in 0..NDOF {
                                    vals.add(p0 + j, k[4 * a + i][4 * b + j]);
                                }
                            }
                        }
                    }
                }
            });
        }
        Ok(())
    }

    fn add_coupling(&mut self, jacobian: bool) -> Result<(), FluidError> {
        let nn = self.mesh.n_points();
        for &(a, b, c) in &self.iterate.terms.blocks {
            let k = if a < nn && b < nn {
                self.layout.pattern.find(a, b)
            } else {
                None
            };
            let Some(k) = k else {
                return Err(FluidError::CouplingOutsidePattern { a, b });
            };
            for i in 0..3 {
                if jacobian {
                    self.jacobian.values[self.layout.pattern.index(a, i, k, i)] += c;
                }
                self.iterate.residual[4 * a + i] += c * self.iterate.trial[4 * b + i];
            }
        }
        for &(a, f) in &self.iterate.terms.forces {
            if a >= nn {
                return Err(FluidError::CouplingOutsidePattern { a, b: a });
            }
            for i in 0..3 {
                self.iterate.residual[4 * a + i] -= f[i];
            }
        }
        Ok(())
    }
}

fn check_params(p: &FluidParams) -> Result<(), FluidError> {
    let bad = |name, value: f64, reason| {
        Err(FluidError::InvalidParameter {
            name,
            value,
            reason,
        })
    };
    if !(p.rho > 0.0 && p.rho.is_finite()) {
        return bad("rho", p.rho, "must be positive");
    }
    if !(p.mu > 0.0 && p.mu.is_finite()) {
        return bad("mu", p.mu, "must be positive");
    }
    if !(p.theta > 0.0 && p.theta <= 1.0) {
        return bad("theta", p.theta, "must lie in (0, 1]");
    }
    if p.newton.max_iterations == 0 {
        return bad("newton.max_iterations", 0.0, "must be at least 1");
    }
    Ok(())
}

fn norm(v: &[f64]) -> f64 {
    v.par_iter().map(|x| x * x).sum::<f64>().sqrt()
}
