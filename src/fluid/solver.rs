//! The fluid solver: setup once per mesh, then Newton per time step.
//!
//! A step reads as its stages: `begin_step` (start value, Dirichlet/slip
//! data at t_{n+1} into the trial state), then per Newton iteration
//! `assemble` (residual always, Jacobian when [`JacobianUpdate`] asks for a
//! new one; parallel over element colours), `add_coupling`,
//! `constrain_residual` / `constrain_matrix`, `linear.solve`, update;
//! `accept_step` commits the trial state. [`StepProfile`] times each stage.
//!
//! Only the residual decides convergence, so a kept (lagged) Jacobian, a
//! kept preconditioner or a loose linear tolerance change the cost of a
//! step, not the tolerance its solution satisfies.

use std::time::Instant;

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use super::bc::{FluidBcs, PressureReference, TimeFunction, VelocityBc, SLIP_CORNER_ANGLE_DEG};
use super::element::{
    element_kernel_with, gauss_points, ElementData, Geometry, KernelParams, GAUSS2,
};
use super::linear::{LinearSolver, LinearSolverKind};
use super::sparse::{Pattern, SharedMut, NDOF};
use super::FluidError;
use crate::mesh::HexMesh;
use rayon::prelude::*;

// Restart support (history, reuse reset) lives in its own file.
mod restart;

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
}

impl Default for Stabilisation {
    fn default() -> Self {
        Stabilisation {
            supg: true,
            pspg: true,
            grad_div: true,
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
    /// residual `forcing_max`, later ones at `forcing_later`. Default 1e-4:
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
    /// forcing_max`, `eta_k = forcing_later`. 0 solves every system to the solver's rtol. Default
    /// 1e-4.
    pub forcing_max: f64,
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
    /// Body force density. Default none.
    pub body_force: BodyForce,
    /// The convective term `rho (u . grad) u`. Default true; false solves
    /// the (unsteady) Stokes equations, which are linear: every step (and
    /// steady solve) is then one linear solve to the linear solver's own
    /// tolerance, with no further Newton iteration (the coupling terms
    /// must be linear in the fluid unknowns, as the penalty terms are;
    /// [`NewtonParams::fixed_iterations`] `Some(k)` asks for k solves).
    pub convection: bool,
    pub stabilisation: Stabilisation,
    pub newton: NewtonParams,
    /// Linear solver; `Auto` picks LU for small and block-preconditioned
    /// FGMRES for large systems.
    pub linear: LinearSolverKind,
}

impl Default for FluidParams {
    fn default() -> Self {
        FluidParams {
            rho: 1.0,
            mu: 1e-2,
            theta: 1.0,
            body_force: BodyForce::None,
            convection: true,
            stabilisation: Stabilisation::default(),
            newton: NewtonParams::default(),
            linear: LinearSolverKind::Auto,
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

/// How the velocity rows of a slip node are replaced: rows `free` become the
/// combination `v . (R_0, R_1, R_2)` of the momentum rows (tangential
/// equations), rows `fixed` become the constraint `c . u = 0`.
#[derive(Clone, Debug)]
struct SlipNode {
    node: usize,
    free: Vec<(usize, [f64; 3])>,
    fixed: Vec<(usize, [f64; 3])>,
    /// Orthonormal basis of the constrained directions.
    normals: Vec<[f64; 3]>,
}

/// (node, vector) pairs, e.g. nodal integrals of N n.
type NodalVectors = Vec<(usize, [f64; 3])>;

/// The native Q1-Q1 Navier-Stokes solver on a hex mesh.
pub struct FluidSolver {
    mesh: HexMesh,
    params: FluidParams,
    bcs: Vec<VelocityBc>,
    /// Patch name of each entry of `bcs` (for error messages).
    bc_patch: Vec<String>,
    /// Dirichlet nodes and the index of the BC that fixes them.
    fixed: Vec<(usize, usize)>,
    slip: Vec<SlipNode>,
    /// Per traction BC: (bc index, nodal integrals of N n over its faces).
    traction: Vec<(usize, NodalVectors)>,
    pressure_ref: Option<(usize, f64)>,
    pattern: Pattern,
    /// Shape gradients per cell (shared by translated cells).
    geometry: Geometry,
    diag: Vec<usize>,
    values: Vec<f64>,
    residual: Vec<f64>,
    linear: LinearSolver,
    state: FluidState,
    trial: Vec<f64>,
    terms: CouplingTerms,
    /// The accepted state before the last accepted step and that step's dt
    /// (for the extrapolated start).
    previous: Option<(Vec<f64>, f64)>,
    /// `previous` of the last few accepted states, keyed by their (step,
    /// time): a restored state of this run gets its extrapolation back, so
    /// repeating a step reproduces it.
    history: Vec<(usize, f64, Vec<f64>, f64)>,
    /// (1/dt, theta) of the Jacobian held in `values`, None when `values`
    /// holds no usable Jacobian; and the steps since it was assembled.
    jacobian_key: Option<(u64, u64)>,
    jacobian_age: usize,
    /// The coupling blocks inside the kept Jacobian.
    jacobian_blocks: Vec<(usize, usize, f64)>,
}

impl FluidSolver {
    /// Checks parameters and boundary conditions, builds the sparse pattern.
    pub fn new(mesh: HexMesh, params: FluidParams, bcs: FluidBcs) -> Result<Self, FluidError> {
        check_params(&params)?;
        let n_nodes = mesh.n_points();
        // Every patch exactly once.
        let mut bc_of_patch: Vec<Option<usize>> = vec![None; mesh.patches.len()];
        for (i, pb) in bcs.patches.iter().enumerate() {
            let Some(pi) = mesh.patches.iter().position(|p| p.name == pb.patch) else {
                let known: Vec<&str> = mesh.patches.iter().map(|p| p.name.as_str()).collect();
                return Err(FluidError::UnknownPatch {
                    patch: pb.patch.clone(),
                    known: known.join(", "),
                });
            };
            if bc_of_patch[pi].is_some() {
                return Err(FluidError::DuplicateBc {
                    patch: pb.patch.clone(),
                });
            }
            bc_of_patch[pi] = Some(i);
        }
        if let Some(pi) = bc_of_patch.iter().position(|b| b.is_none()) {
            return Err(FluidError::MissingBc {
                patch: mesh.patches[pi].name.clone(),
            });
        }
        let bc_list: Vec<VelocityBc> = bcs.patches.iter().map(|p| p.bc.clone()).collect();
        for (i, bc) in bc_list.iter().enumerate() {
            let funcs: Vec<&TimeFunction> = match bc {
                VelocityBc::Dirichlet(g) => g.iter().collect(),
                VelocityBc::Pressure(p) => vec![p],
                _ => vec![],
            };
            for f in funcs {
                f.eval(0.0).map_err(|e| FluidError::TimeFunction {
                    patch: bcs.patches[i].patch.clone(),
                    source: e,
                })?;
            }
        }

        // Node roles by priority: NoSlip > Dirichlet > Slip > traction/free.
        let rank = |bc: &VelocityBc| match bc {
            VelocityBc::NoSlip => 3,
            VelocityBc::Dirichlet(_) | VelocityBc::DirichletField(_) => 2,
            VelocityBc::Slip => 1,
            _ => 0,
        };
        let mut role: Vec<Option<(u8, usize)>> = vec![None; n_nodes];
        for (pi, patch) in mesh.patches.iter().enumerate() {
            let bi = bc_of_patch[pi].expect("checked");
            let r = rank(&bc_list[bi]);
            if r == 0 {
                continue;
            }
            for f in &patch.faces {
                for &n in &f.nodes {
                    if role[n].is_none_or(|(rr, _)| rr < r) {
                        role[n] = Some((r, bi));
                    }
                }
            }
        }
        let fixed: Vec<(usize, usize)> = role
            .iter()
            .enumerate()
            .filter_map(|(n, r)| r.filter(|(rr, _)| *rr >= 2).map(|(_, b)| (n, b)))
            .collect();

        // Slip normals: the consistent (mass-conserving) nodal normals
        // int N_a n dA of the adjacent slip faces (Engelman, Sani & Gresho
        // 1982), clustered by direction. With u_a orthogonal to them the
        // discrete flux through slip walls is exactly zero, curved or not.
        let mut face_normals: Vec<Vec<[f64; 3]>> = vec![Vec::new(); n_nodes];
        for (pi, patch) in mesh.patches.iter().enumerate() {
            if !matches!(bc_list[bc_of_patch[pi].expect("checked")], VelocityBc::Slip) {
                continue;
            }
            for f in &patch.faces {
                let w = face_normal_weights(&mesh, &f.nodes);
                for (k, &n) in f.nodes.iter().enumerate() {
                    if matches!(role[n], Some((1, _))) {
                        face_normals[n].push(w[k]);
                    }
                }
            }
        }
        let mut slip = Vec::new();
        for (n, fnrm) in face_normals.iter().enumerate() {
            if !fnrm.is_empty() {
                slip.push(slip_node(n, fnrm));
            }
        }

        // Traction patches: nodal integrals of N n.
        let mut traction = Vec::new();
        for (pi, patch) in mesh.patches.iter().enumerate() {
            let bi = bc_of_patch[pi].expect("checked");
            if !matches!(bc_list[bi], VelocityBc::Pressure(_)) {
                continue;
            }
            let mut acc: std::collections::BTreeMap<usize, [f64; 3]> = Default::default();
            for f in &patch.faces {
                let w = face_normal_weights(&mesh, &f.nodes);
                for (k, &n) in f.nodes.iter().enumerate() {
                    let e = acc.entry(n).or_insert([0.0; 3]);
                    for i in 0..3 {
                        e[i] += w[k][i];
                    }
                }
            }
            traction.push((bi, acc.into_iter().collect()));
        }

        let has_traction = bc_list.iter().any(|b| b.is_traction());
        let pressure_ref = match bcs.pressure_reference {
            PressureReference::Free => None,
            PressureReference::Node { node, value } => {
                if node >= n_nodes {
                    return Err(FluidError::InvalidParameter {
                        name: "pressure_reference.node",
                        value: node as f64,
                        reason: "no such node",
                    });
                }
                Some((node, value))
            }
            PressureReference::Auto if has_traction => None,
            PressureReference::Auto => mesh
                .patches
                .iter()
                .find_map(|p| p.faces.first())
                .map(|f| (f.nodes[0], 0.0)),
        };

        let pattern = Pattern::new(n_nodes, &mesh.cells);
        let geometry = Geometry::new(&mesh.points, &mesh.cells);
        let diag = pattern.diagonal_positions();
        let linear = LinearSolver::new(params.linear, &pattern.row_ptr, &pattern.col);
        let nnz = pattern.nnz();
        let ndof = pattern.n_rows();
        Ok(FluidSolver {
            mesh,
            params,
            bcs: bc_list,
            bc_patch: bcs.patches.iter().map(|p| p.patch.clone()).collect(),
            fixed,
            slip,
            traction,
            pressure_ref,
            pattern,
            geometry,
            diag,
            values: vec![0.0; nnz],
            residual: vec![0.0; ndof],
            linear,
            state: FluidState {
                time: 0.0,
                step: 0,
                dofs: vec![0.0; ndof],
            },
            trial: vec![0.0; ndof],
            terms: CouplingTerms::default(),
            previous: None,
            history: Vec::new(),
            jacobian_key: None,
            jacobian_age: 0,
            jacobian_blocks: Vec::new(),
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
        self.jacobian_key = None;
    }

    /// Replaces the linear solver (built afresh at the next solve).
    pub fn set_linear_solver(&mut self, kind: LinearSolverKind) {
        self.params.linear = kind;
        self.linear = LinearSolver::new(kind, &self.pattern.row_ptr, &self.pattern.col);
        self.jacobian_key = None;
    }

    /// Number of unknowns (4 per node).
    pub fn n_dofs(&self) -> usize {
        self.state.dofs.len()
    }

    /// Number of stored matrix entries.
    pub fn nnz(&self) -> usize {
        self.pattern.nnz()
    }

    /// "direct", "gmres-ilu0" or "fgmres-block": the solver `Auto` resolved to.
    pub fn linear_solver_name(&self) -> &'static str {
        self.linear.name()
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
        self.trial.copy_from_slice(&state.dofs);
        self.previous = self
            .history
            .iter()
            .find(|h| h.0 == state.step && h.1 == state.time)
            .map(|h| (h.2.clone(), h.3));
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
        self.trial.copy_from_slice(&self.state.dofs);
        self.previous = None;
    }

    /// Sets the accepted pressure from a field.
    pub fn set_pressure(&mut self, f: impl Fn(&Point3<f64>) -> f64) {
        for (n, x) in self.mesh.points.iter().enumerate() {
            self.state.dofs[4 * n + 3] = f(x);
        }
        self.trial.copy_from_slice(&self.state.dofs);
        self.previous = None;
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
        let kp = self.kernel_params(1.0 / dt, self.params.theta);
        self.newton(t_new, self.state.time, dt, kp, hook)
    }

    /// Accepts the trial state of the last [`solve_step`](Self::solve_step).
    pub fn accept_step(&mut self, dt: f64) {
        if self.params.newton.extrapolate {
            let mut prev = self.previous.take().map(|p| p.0).unwrap_or_default();
            prev.clear();
            prev.extend_from_slice(&self.state.dofs);
            self.previous = Some((prev, dt));
        }
        self.jacobian_age += 1;
        self.state.dofs.copy_from_slice(&self.trial);
        self.state.time += dt;
        self.state.step += 1;
        if let Some((prev, dt)) = &self.previous {
            if self.history.len() >= 3 {
                self.history.remove(0);
            }
            self.history
                .push((self.state.step, self.state.time, prev.clone(), *dt));
        }
    }

    /// Solves the steady equations at the current time (no time derivative,
    /// theta = 1) and accepts the result; time does not advance.
    pub fn solve_steady(&mut self, hook: &mut dyn CouplingHook) -> Result<StepStats, FluidError> {
        let t = self.state.time;
        let kp = self.kernel_params(0.0, 1.0);
        let saved = self.previous.take();
        let stats = self.newton(t, t, f64::INFINITY, kp, hook);
        self.previous = saved;
        let stats = stats?;
        self.state.dofs.copy_from_slice(&self.trial);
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
            newton: true,
            convection: self.params.convection,
        }
    }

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
        self.begin_step(t_new)?;
        let t_theta = t_old + kp.theta * (t_new - t_old);
        let key = (kp.inv_dt.to_bits(), kp.theta.to_bits());
        if self.jacobian_key != Some(key) {
            self.jacobian_key = None;
            self.linear.invalidate();
        }
        let (contraction, max_age) = match np.jacobian {
            JacobianUpdate::EveryIteration => (0.0, 0),
            JacobianUpdate::Lagged {
                contraction,
                max_age,
            } => (contraction, max_age),
        };
        if self.jacobian_age > max_age {
            self.jacobian_key = None;
        }
        // Stokes is linear: one solve to the solver's tolerance is the solution.
        let linear_problem = !self.params.convection;
        let fixed_iterations = if linear_problem {
            Some(np.fixed_iterations.unwrap_or(1))
        } else {
            np.fixed_iterations
        };
        let max_it = fixed_iterations.unwrap_or(np.max_iterations);
        let step_test = fixed_iterations.is_none() && np.step_tol > 0.0 && dt.is_finite();
        let mut dx = vec![0.0; self.n_dofs()];
        let mut r0 = None;
        let mut r_prev: Option<f64> = None;
        let mut du_prev: Option<f64> = None;
        for it in 0..=max_it {
            if fixed_iterations.is_some() && it == max_it {
                return Ok(stats);
            }
            let ctx = HookContext {
                time: t_new,
                dt,
                theta: kp.theta,
                newton_iteration: it,
                dofs: &self.trial,
            };
            let tc = Instant::now();
            self.terms.clear();
            hook.terms(&ctx, &mut self.terms);
            stats.profile.coupling_seconds += tc.elapsed().as_secs_f64();
            kp.newton = it >= np.picard_iterations;
            let picard = !kp.newton;
            // A new Jacobian when there is none, exact Newton asks for it,
            // the coupling blocks differ from those inside the kept one, or
            // Picard iterations run (and the first Newton iteration after
            // them); else the residual alone, and a new Jacobian only
            // when the kept one contracted the residual poorly.
            let mut want_jacobian = it < max_it
                && (self.jacobian_key.is_none()
                    || self.terms.blocks != self.jacobian_blocks
                    || matches!(np.jacobian, JacobianUpdate::EveryIteration)
                    || (np.picard_iterations > 0 && it <= np.picard_iterations));
            let mut passes = 0;
            loop {
                let ta = Instant::now();
                self.assemble(&kp, t_new, t_old, want_jacobian)?;
                self.add_traction(t_theta)?;
                self.add_coupling(want_jacobian)?;
                self.constrain_residual();
                if want_jacobian {
                    self.constrain_matrix();
                    self.jacobian_key = if picard { None } else { Some(key) };
                    self.jacobian_age = 0;
                    self.jacobian_blocks.clone_from(&self.terms.blocks);
                    self.linear.matrix_changed();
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
                if want_jacobian || passes > 1 || it == max_it {
                    break;
                }
                let (Some(a), Some(r0v)) = (r_prev, r0) else {
                    break;
                };
                let rn = norm(&self.residual);
                let target = np.atol.max(np.rtol * r0v);
                if rn <= target || rn <= contraction * a {
                    break;
                }
                want_jacobian = true;
            }
            let rn = norm(&self.residual);
            stats.residuals.push(rn);
            let r_first = *r0.get_or_insert(rn);
            if !rn.is_finite() {
                return Err(self.failure(&stats, "residual is not finite"));
            }
            if rn > np.divergence_factor * r_first.max(np.atol) {
                return Err(self.failure(
                    &stats,
                    "residual grew beyond divergence_factor times the first residual",
                ));
            }
            let target = np.atol.max(np.rtol * r_first);
            if fixed_iterations.is_some() {
                if it == max_it {
                    return Ok(stats);
                }
            } else if rn <= target {
                return Ok(stats);
            }
            if it == max_it {
                break;
            }
            // Inexact Newton forcing term (see NewtonParams::forcing_max).
            let loose = if linear_problem {
                0.0
            } else if fixed_iterations.is_some() {
                np.forcing_max
            } else if np.forcing_max > 0.0 && step_test {
                // The velocity test, not the residual, ends the step.
                if it == 0 {
                    np.forcing_max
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
            };
            r_prev = Some(rn);
            self.residual.iter_mut().for_each(|r| *r = -*r);
            let ls = self
                .linear
                .solve(
                    &self.pattern.row_ptr,
                    &self.pattern.col,
                    &self.values,
                    &self.residual,
                    &mut dx,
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
            let mut dmax: f64 = 0.0;
            let mut xmax: f64 = 0.0;
            // Velocity update and velocity change of the step.
            let (mut du, mut dstep): (f64, f64) = (0.0, 0.0);
            // f64::max drops NaN, so finiteness is tracked on its own.
            let mut finite = true;
            for (i, ((x, d), xo)) in self
                .trial
                .iter_mut()
                .zip(&dx)
                .zip(&self.state.dofs)
                .enumerate()
            {
                *x += d;
                finite &= d.is_finite();
                dmax = dmax.max(d.abs());
                xmax = xmax.max(x.abs());
                if i % NDOF != NDOF - 1 {
                    du = du.max(d.abs());
                    dstep = dstep.max((*x - xo).abs());
                }
            }
            if !finite || !dmax.is_finite() {
                return Err(self.failure(&stats, "Newton update is not finite"));
            }
            // The increment test is only meaningful for exact solves.
            if fixed_iterations.is_none() && loose == 0.0 && dmax <= np.increment_tol * xmax {
                return Ok(stats);
            }
            // Step-relative velocity test (transient steps only), from the
            // second update on: the contraction is measured in this step
            // (one from an earlier step misleads: measured on the
            // obstacle, a lagged Jacobian contracts worse as the flow
            // leaves the state it was assembled at).
            // The update du_k itself is only as exact as its linear solve:
            // the error left is bounded by the larger of the contraction and
            // the solve's relative residual.
            let q = du_prev
                .filter(|p| *p > 0.0)
                .map(|p| (du / p).max(ls.relative_residual));
            du_prev = Some(du);
            if let Some(q) = q {
                if step_test && q < 1.0 && q / (1.0 - q) * du <= np.step_tol * dstep {
                    return Ok(stats);
                }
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
        self.trial.copy_from_slice(&self.state.dofs);
        if !self.params.newton.extrapolate || !dt.is_finite() {
            return;
        }
        if let Some((prev, dt_prev)) = &self.previous {
            let w = dt / dt_prev;
            self.trial
                .par_iter_mut()
                .zip(prev.par_iter())
                .for_each(|(x, p)| *x += w * (*x - p));
        }
    }

    fn failure(&self, stats: &StepStats, reason: &'static str) -> FluidError {
        FluidError::Diverged {
            step: stats.step,
            time: stats.time,
            residuals: stats.residuals.clone(),
            reason,
        }
    }

    /// Puts the boundary data at `t` into the trial state.
    fn begin_step(&mut self, t: f64) -> Result<(), FluidError> {
        for &(n, b) in &self.fixed {
            let u = eval_dirichlet(&self.bcs[b], &self.mesh.points[n], t).map_err(|e| {
                FluidError::TimeFunction {
                    patch: self.bc_patch[b].clone(),
                    source: e,
                }
            })?;
            self.trial[4 * n..4 * n + 3].copy_from_slice(&u);
        }
        for s in &self.slip {
            let u = &mut self.trial[4 * s.node..4 * s.node + 3];
            for q in &s.normals {
                let un = u[0] * q[0] + u[1] * q[1] + u[2] * q[2];
                for i in 0..3 {
                    u[i] -= un * q[i];
                }
            }
        }
        if let Some((n, v)) = self.pressure_ref {
            self.trial[4 * n + 3] = v;
        }
        Ok(())
    }

    /// Element residuals into `residual` and, with `jacobian`, element
    /// Jacobians into `values`.
    fn assemble(
        &mut self,
        kp: &KernelParams,
        t_new: f64,
        t_old: f64,
        jacobian: bool,
    ) -> Result<(), FluidError> {
        if jacobian {
            self.values.par_iter_mut().for_each(|v| *v = 0.0);
        }
        self.residual.par_iter_mut().for_each(|v| *v = 0.0);
        let vals = SharedMut(self.values.as_mut_ptr());
        let res = SharedMut(self.residual.as_mut_ptr());
        let (mesh, pat, geo, x, xo, bf) = (
            &self.mesh,
            &self.pattern,
            &self.geometry,
            &self.trial,
            &self.state.dofs,
            &self.params.body_force,
        );
        for colour in &pat.colours {
            colour.par_iter().for_each(|&c| {
                let c = c as usize;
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
                let e = ElementData {
                    x: xe,
                    q: cell.map(|n| [x[4 * n], x[4 * n + 1], x[4 * n + 2], x[4 * n + 3]]),
                    u_old: cell.map(|n| [xo[4 * n], xo[4 * n + 1], xo[4 * n + 2]]),
                    f,
                    f_old,
                };
                let mut r = [0.0; 32];
                if !jacobian {
                    element_kernel_with(kp, &e, geo.of(c), &mut r, None);
                    for a in 0..8 {
                        for i in 0..NDOF {
                            // SAFETY: as below, rows of one colour are disjoint.
                            unsafe { res.add(NDOF * cell[a] + i, r[4 * a + i]) };
                        }
                    }
                    return;
                }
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

    fn add_traction(&mut self, t: f64) -> Result<(), FluidError> {
        for (b, weights) in &self.traction {
            let VelocityBc::Pressure(p0) = &self.bcs[*b] else {
                continue;
            };
            let p = p0.eval(t).map_err(|e| FluidError::TimeFunction {
                patch: self.bc_patch[*b].clone(),
                source: e,
            })?;
            for &(n, w) in weights {
                for i in 0..3 {
                    self.residual[4 * n + i] += p * w[i];
                }
            }
        }
        Ok(())
    }

    fn add_coupling(&mut self, jacobian: bool) -> Result<(), FluidError> {
        let nn = self.mesh.n_points();
        for &(a, b, c) in &self.terms.blocks {
            let k = if a < nn && b < nn {
                self.pattern.find(a, b)
            } else {
                None
            };
            let Some(k) = k else {
                return Err(FluidError::CouplingOutsidePattern { a, b });
            };
            for i in 0..3 {
                if jacobian {
                    self.values[self.pattern.index(a, i, k, i)] += c;
                }
                self.residual[4 * a + i] += c * self.trial[4 * b + i];
            }
        }
        for &(a, f) in &self.terms.forces {
            if a >= nn {
                return Err(FluidError::CouplingOutsidePattern { a, b: a });
            }
            for i in 0..3 {
                self.residual[4 * a + i] -= f[i];
            }
        }
        Ok(())
    }

    /// Dirichlet, slip and pressure-reference rows of the residual.
    fn constrain_residual(&mut self) {
        for &(n, _) in &self.fixed {
            for i in 0..3 {
                // The trial state holds the data, so the residual is 0.
                self.residual[4 * n + i] = 0.0;
            }
        }
        for s in &self.slip {
            let n = s.node;
            let r: [f64; 3] = [
                self.residual[4 * n],
                self.residual[4 * n + 1],
                self.residual[4 * n + 2],
            ];
            for &(i, v) in &s.free {
                self.residual[4 * n + i] = v[0] * r[0] + v[1] * r[1] + v[2] * r[2];
            }
            let u = &self.trial[4 * n..4 * n + 3];
            for &(j, c) in &s.fixed {
                self.residual[4 * n + j] = c[0] * u[0] + c[1] * u[1] + c[2] * u[2];
            }
        }
        if let Some((n, v)) = self.pressure_ref {
            self.residual[4 * n + 3] = self.trial[4 * n + 3] - v;
        }
    }

    /// The same rows of the Jacobian (identity, tangential combinations,
    /// normal constraints).
    fn constrain_matrix(&mut self) {
        let pat = &self.pattern;
        let set_identity_row = |values: &mut [f64], diag: &[usize], r: usize| {
            values[pat.row_ptr[r]..pat.row_ptr[r + 1]]
                .iter_mut()
                .for_each(|v| *v = 0.0);
            values[diag[r]] = 1.0;
        };
        for &(n, _) in &self.fixed {
            for i in 0..3 {
                set_identity_row(&mut self.values, &self.diag, 4 * n + i);
            }
        }
        let mut rows: [Vec<f64>; 3] = Default::default();
        for s in &self.slip {
            let n = s.node;
            let len = pat.row_ptr[4 * n + 1] - pat.row_ptr[4 * n];
            for (i, row) in rows.iter_mut().enumerate() {
                row.clear();
                row.extend_from_slice(
                    &self.values[pat.row_ptr[4 * n + i]..pat.row_ptr[4 * n + i] + len],
                );
            }
            for &(i, v) in &s.free {
                let dst = &mut self.values[pat.row_ptr[4 * n + i]..pat.row_ptr[4 * n + i] + len];
                for (p, d) in dst.iter_mut().enumerate() {
                    *d = v[0] * rows[0][p] + v[1] * rows[1][p] + v[2] * rows[2][p];
                }
            }
            let k = pat.find(n, n).expect("diagonal");
            for &(j, c) in &s.fixed {
                let r0 = pat.row_ptr[4 * n + j];
                self.values[r0..r0 + len].iter_mut().for_each(|v| *v = 0.0);
                for m in 0..3 {
                    self.values[pat.index(n, j, k, m)] = c[m];
                }
            }
        }
        if let Some((n, _)) = self.pressure_ref {
            set_identity_row(&mut self.values, &self.diag, 4 * n + 3);
        }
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

fn eval_dirichlet(
    bc: &VelocityBc,
    x: &Point3<f64>,
    t: f64,
) -> Result<[f64; 3], super::bc::TimeFunctionError> {
    Ok(match bc {
        VelocityBc::Dirichlet(g) => [g[0].eval(t)?, g[1].eval(t)?, g[2].eval(t)?],
        VelocityBc::DirichletField(f) => {
            let v = f(x, t);
            [v.x, v.y, v.z]
        }
        _ => [0.0; 3],
    })
}

fn norm(v: &[f64]) -> f64 {
    v.par_iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// `int_face N_k n dA` for the 4 nodes of a bilinear boundary face (outward n).
pub(crate) fn face_normal_weights(mesh: &HexMesh, nodes: &[usize; 4]) -> [[f64; 3]; 4] {
    let x = nodes.map(|n| mesh.points[n].coords);
    let mut w = [[0.0; 3]; 4];
    for &s in &GAUSS2 {
        for &r in &GAUSS2 {
            let n = [
                0.25 * (1.0 - r) * (1.0 - s),
                0.25 * (1.0 + r) * (1.0 - s),
                0.25 * (1.0 + r) * (1.0 + s),
                0.25 * (1.0 - r) * (1.0 + s),
            ];
            let dr = 0.25 * ((x[1] - x[0]) * (1.0 - s) + (x[2] - x[3]) * (1.0 + s));
            let ds = 0.25 * ((x[3] - x[0]) * (1.0 - r) + (x[2] - x[1]) * (1.0 + r));
            let a = dr.cross(&ds);
            for k in 0..4 {
                for i in 0..3 {
                    w[k][i] += n[k] * a[i];
                }
            }
        }
    }
    w
}

/// Row replacement for a slip node from the area vectors of its faces.
fn slip_node(node: usize, face_normals: &[[f64; 3]]) -> SlipNode {
    let cos_max = SLIP_CORNER_ANGLE_DEG.to_radians().cos();
    // Cluster: sums of area vectors whose directions agree within the angle.
    let mut clusters: Vec<Vector3<f64>> = Vec::new();
    for a in face_normals {
        let v = Vector3::from(*a);
        let d = v.normalize();
        match clusters
            .iter_mut()
            .find(|c| c.normalize().dot(&d) >= cos_max)
        {
            Some(c) => *c += v,
            None => clusters.push(v),
        }
    }
    // Orthonormal basis of the constrained directions.
    let mut q: Vec<Vector3<f64>> = Vec::new();
    for c in clusters {
        let mut v = c.normalize();
        for b in &q {
            v -= b * b.dot(&v);
        }
        if v.norm() > 1e-6 && q.len() < 3 {
            q.push(v.normalize());
        }
    }
    let mut free = Vec::new();
    let mut fixed = Vec::new();
    match q.len() {
        1 => {
            let n = q[0];
            let k = n.iamax();
            fixed.push((k, (n / n[k]).into()));
            for i in (0..3).filter(|&i| i != k) {
                let mut v = -n * n[i];
                v[i] += 1.0;
                free.push((i, v.into()));
            }
        }
        2 => {
            let t = q[0].cross(&q[1]).normalize();
            let i = t.iamax();
            free.push((i, t.into()));
            let others: Vec<usize> = (0..3).filter(|&j| j != i).collect();
            let (j, l) = (others[0], others[1]);
            // c = a q0 + b q1 with c[j] = 1, c[l] = 0 (and the swap).
            let det = q[0][j] * q[1][l] - q[1][j] * q[0][l];
            for (row, rhs) in [(j, [1.0, 0.0]), (l, [0.0, 1.0])] {
                let a = (rhs[0] * q[1][l] - q[1][j] * rhs[1]) / det;
                let b = (q[0][j] * rhs[1] - rhs[0] * q[0][l]) / det;
                fixed.push((row, (q[0] * a + q[1] * b).into()));
            }
        }
        _ => {
            for j in 0..3 {
                let mut c = [0.0; 3];
                c[j] = 1.0;
                fixed.push((j, c));
            }
        }
    }
    SlipNode {
        node,
        free,
        fixed,
        normals: q.iter().map(|v| [v.x, v.y, v.z]).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slip_node_single_normal_and_edge() {
        let s = slip_node(0, &[[0.0, 0.0, 2.0], [0.1, 0.0, 2.0]]);
        assert_eq!(s.normals.len(), 1);
        assert_eq!(s.fixed.len(), 1);
        assert_eq!(s.fixed[0].0, 2);
        // Free rows are tangential: orthogonal to the normal.
        let n = Vector3::from(s.normals[0]);
        for (_, v) in &s.free {
            assert!(Vector3::from(*v).dot(&n).abs() < 1e-14);
        }
        let e = slip_node(0, &[[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert_eq!(e.normals.len(), 2);
        assert_eq!(e.free.len(), 1);
        assert_eq!(e.free[0].0, 0);
        // Constraints pin v and w.
        for (j, c) in &e.fixed {
            let mut want = [0.0; 3];
            want[*j] = 1.0;
            assert!((0..3).all(|m| (c[m] - want[m]).abs() < 1e-14), "{c:?}");
        }
        let corner = slip_node(0, &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert_eq!(corner.fixed.len(), 3);
    }

    #[test]
    fn face_weights_sum_to_area_vector() {
        let m = HexMesh::structured_box([2, 2, 2], [0.0; 3], [2.0, 1.0, 1.0]);
        let f = &m.patch("xmax").unwrap().faces[0];
        let w = face_normal_weights(&m, &f.nodes);
        let s: Vector3<f64> = w.iter().map(|v| Vector3::from(*v)).sum();
        assert!((s - Vector3::new(0.25, 0.0, 0.0)).norm() < 1e-14);
    }
}
