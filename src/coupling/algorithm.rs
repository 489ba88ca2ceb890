//! Coupling algorithms: one time step of beams and fluid together.
//!
//! **beamToFluid** (one-way, the beams drive the fluid). The beams advance
//! first, by their own solve without fluid load (prescribed rigid motion,
//! Dirichlet data, or free dynamics); the coupling geometry follows the
//! beams that moved; then the fluid step sees the weak velocity constraint
//! in one-step-theta form: with g = K_FF u - K_FB v_b,
//!
//! r_fluid += theta eps g^{n+1} + (1 - theta) eps g^n,
//!
//! K_FF^{n+1} and v_b^{n+1} in the first term, the stored g^n (matrices and
//! velocities of the previous step) in the second; eps theta K_FF enters the
//! fluid Jacobian.
//!
//! **fluidToBeam** (one-way, the fluid drives the beams). The fluid is
//! solved once per step, unaware of the beams. The beams get the penalty
//! force eps (K_BF u_f - K_BB v_b); K_BB v_b is implicit in the beam Newton
//! (with its derivative -eps K_BB), while the fluid part F = eps K_BF u_f,
//! the fluid velocity sampled at the moving beam, is the variable of a
//! fixed-point loop over the beam step: solve the beams with F_k, rebuild
//! the geometry at the new configuration, F~ = eps K_BF(x_k) u_f, stop when
//! |F~ - F_k| <= tolerance |F~|, else F_{k+1} = F_k + w_k (F~ - F_k) with
//! Aitken's w_k ([`super::aitken`]). The loop gain is about dt |grad u|,
//! independent of eps. The force acts at t_{n+1} or, with
//! [`BeamForceWeighting::GenAlpha`], as (1 - alpha_f) f^{n+1} + alpha_f f^n.
//!
//! **twoWay** (both directions in one step): a partitioned loop over both
//! halves. With the fluid part of the beam force F_k (F_0 from the fluid
//! at t_n): the beams step with F_k as in fluidToBeam; the geometry follows
//! them; the fluid steps again from t_n with the beams' new velocities as
//! in beamToFluid; F~ = eps K_BF u_f^{n+1}; stop when |F~ - F_k| <=
//! tolerance |F~|, else relax F with Aitken. At the fixed point both halves
//! hold at once: the fluid felt the beams' velocity, the beams the fluid's
//! force, with the same penalty matrices (action equals reaction). Each
//! iteration costs one fluid and one beam solve. The gain of the loop is
//! about eps K_BB / (eps K_BB + rho_b A / dt) times the share of the
//! penalty in the fluid's local balance: below one, close to one for light
//! beams, where Aitken matters.

use std::time::Instant;

use nalgebra::Vector3;
use thiserror::Error;

use super::aitken::Aitken;
use super::config::{Acceleration, Algorithm, BeamForceWeighting, CouplingConfig};
use super::coupler::{
    ConstraintNorms, Coupler, CouplingError, Coverage, CoverageState, GeometryStats,
};
use super::quasi_newton::InterfaceQuasiNewton;
use crate::beam::config::{Analysis, BeamModel};
use crate::beam::system::ExternalHook;
use crate::beam::{BeamError, BeamState, BeamSystem, External, StepReport};
use crate::fluid::{CouplingTerms, FluidError, FluidSolver, HookContext, StepStats};
use crate::mesh::locate::CellBins;

/// Why a coupled step failed.
#[derive(Debug, Error)]
pub enum StepError {
    #[error("fluid: {0}")]
    Fluid(#[from] FluidError),
    #[error("beams: {0}")]
    Beam(#[from] BeamError),
    #[error("coupling geometry: {0}")]
    Coupling(#[from] CouplingError),
    #[error("{what} is not finite after the step")]
    NonFinite { what: &'static str },
    #[error("prescribed flow: {0}")]
    Prescribed(String),
    #[error(
        "a prescribed flow drives the beams only: use `coupling {{ algorithm fluidToBeam; }}`"
    )]
    PrescribedNeedsFluidToBeam,
    #[error(
        "coupling: fluidToBeam fixed point did not converge at t = {time:e}: {iterations} iterations, \
         last residual {residual:e} > tolerance {tolerance:e}; residual history {history:?} \
         (raise coupling/maxIterations, lower deltaT, or accept such steps with a warning: \
         `coupling {{ acceptUnconverged yes; }}`)"
    )]
    FixedPointNotConverged {
        time: f64,
        iterations: usize,
        residual: f64,
        tolerance: f64,
        history: Vec<f64>,
    },
}

/// A flow that carries the beams in fluidToBeam: advanced once per step,
/// read at the mesh nodes. The native solver is one; a prescribed velocity
/// field ([`crate::run::prescribed::PrescribedFlow`]) is another.
pub trait DrivingFlow {
    fn flow_mesh(&self) -> &crate::mesh::HexMesh;
    fn nodal_velocities(&self) -> Vec<Vector3<f64>>;
    /// Advances by `dt`; the solver's statistics when the flow was solved.
    fn advance_flow(&mut self, dt: f64) -> Result<Option<StepStats>, StepError>;
}

impl DrivingFlow for FluidSolver {
    fn flow_mesh(&self) -> &crate::mesh::HexMesh {
        self.mesh()
    }

    fn nodal_velocities(&self) -> Vec<Vector3<f64>> {
        self.velocities()
    }

    fn advance_flow(&mut self, dt: f64) -> Result<Option<StepStats>, StepError> {
        Ok(Some(self.step(dt)?))
    }
}

/// What one coupled step did (times in seconds).
#[derive(Clone, Debug, Default)]
pub struct CouplingStepReport {
    pub fluid: Option<StepStats>,
    /// The last beam solve of the step.
    pub beam: Option<StepReport>,
    /// Beam solves (fixed-point iterations) in the step; 1 for beamToFluid.
    pub iterations: usize,
    /// Whether the fixed point met its tolerance (always true for beamToFluid).
    pub converged: bool,
    /// |F~ - F| / |F~| of every fixed-point iteration.
    pub residuals: Vec<f64>,
    /// Geometry work of the step (summed over iterations).
    pub geometry: GeometryStats,
    /// The fluid solve (or the evaluation of a prescribed flow).
    pub t_fluid: f64,
    pub t_beam: f64,
    /// The constraint at t_{n+1}.
    pub constraint: ConstraintNorms,
    /// Beams that began to leave, left entirely, or came back into the
    /// fluid mesh in this step (one line each, also printed on stderr).
    pub coverage_notes: Vec<String>,
}

/// Advances the beams by one step of `dt` with a force hook: a generalized-
/// alpha step for a dynamic analysis (consistent accelerations first at the
/// first step; a kinematic update without solve when every DoF is
/// prescribed), a static solve at t + dt for a static one.
pub fn advance_beams(
    model: &mut BeamModel,
    dt: f64,
    hook: &mut ExternalHook<'_>,
) -> Result<StepReport, BeamError> {
    match model.analysis {
        Analysis::Static { .. } => {
            let t = model.system.state().time + dt;
            model.system.solve_static_with(t, hook)
        }
        Analysis::Dynamic { .. } => {
            if model.system.state().step == 0 {
                model.system.initialize_accelerations()?;
            }
            // Prescribed motion (every DoF given): a kinematic update, no
            // assembly, no Newton solve, and no force can change it.
            if model.system.step_prescribed(dt)? {
                return Ok(StepReport {
                    time: model.system.state().time,
                    ..Default::default()
                });
            }
            model.system.step_with(dt, hook)
        }
    }
}

/// The fixed point's residual F~ - F and its size |F~ - F| / |F~| (absolute
/// when F~ = 0).
fn force_change(new: &[f64], force: &[f64]) -> (Vec<f64>, f64) {
    let r: Vec<f64> = new.iter().zip(force).map(|(a, b)| a - b).collect();
    let rn = r.iter().map(|x| x * x).sum::<f64>().sqrt();
    let scale = new.iter().map(|x| x * x).sum::<f64>().sqrt();
    (r, if scale > 0.0 { rn / scale } else { rn })
}

/// The fixed-point acceleration (quasi-Newton keeps columns across steps).
#[derive(Clone, Debug)]
enum Accelerator {
    Aitken(Aitken),
    QuasiNewton(InterfaceQuasiNewton),
}

impl Accelerator {
    fn new(config: &CouplingConfig) -> Self {
        match config.acceleration() {
            Acceleration::Aitken => {
                Accelerator::Aitken(Aitken::new(config.relaxation, config.aitken))
            }
            Acceleration::IqnIls => Accelerator::QuasiNewton(InterfaceQuasiNewton::new(
                config.relaxation,
                config.reuse_steps,
            )),
        }
    }

    /// Prepares the loop of a new step.
    fn start_step(&mut self, config: &CouplingConfig) {
        match self {
            Accelerator::Aitken(a) => *a = Aitken::new(config.relaxation, config.aitken),
            Accelerator::QuasiNewton(q) => q.next_step(),
        }
    }

    /// x_{k+1} from x_k and r_k = H(x_k) - x_k.
    fn relax(&mut self, x: &mut [f64], r: &[f64]) {
        match self {
            Accelerator::Aitken(a) => a.relax(x, r),
            Accelerator::QuasiNewton(q) => q.update(x, r),
        }
    }
}

fn all_finite(v: &[Vector3<f64>]) -> bool {
    v.iter().all(|v| v.iter().all(|x| x.is_finite()))
}

/// One coupled time step by the case's algorithm (beamToFluid, fluidToBeam
/// or twoWay), and the state it carries from step to step.
#[derive(Clone, Debug)]
pub struct CouplingStepper {
    config: CouplingConfig,
    /// g^n = K_FF^n u^n - K_FB^n v_b^n on the fluid nodes (beamToFluid).
    fluid_old: Option<Vec<Vector3<f64>>>,
    /// The force on the beams at t_n, scalar DoFs (fluidToBeam).
    beam_old: Option<Vec<f64>>,
    /// The fixed point's acceleration, kept across steps.
    accelerator: Option<Accelerator>,
    /// How much of every beam the mesh held after the last step.
    coverage: Option<Vec<Coverage>>,
}

impl CouplingStepper {
    pub fn new(config: CouplingConfig) -> Self {
        CouplingStepper {
            config,
            fluid_old: None,
            beam_old: None,
            accelerator: None,
            coverage: None,
        }
    }

    pub fn config(&self) -> &CouplingConfig {
        &self.config
    }

    /// The history carried to the next step (restart): g^n on the fluid
    /// nodes (beamToFluid) and the force on the beams at t_n (fluidToBeam);
    /// None before the first step. (Aitken's factor starts afresh every step.)
    pub fn history(&self) -> (Option<&[Vector3<f64>]>, Option<&[f64]>) {
        (self.fluid_old.as_deref(), self.beam_old.as_deref())
    }

    /// Replaces the history (restart).
    pub fn set_history(
        &mut self,
        fluid_old: Option<Vec<Vector3<f64>>>,
        beam_old: Option<Vec<f64>>,
    ) {
        self.fluid_old = fluid_old;
        self.beam_old = beam_old;
    }

    /// One coupled step of `dt` (the fluid's time step). On error the beams
    /// are back at their state at t_n and the fluid's accepted state is
    /// untouched, so the caller holds the last good state.
    pub fn step(
        &mut self,
        fluid: &mut FluidSolver,
        beams: &mut BeamModel,
        coupler: &mut Coupler,
        bins: &CellBins,
        dt: f64,
    ) -> Result<CouplingStepReport, StepError> {
        let saved = beams.system.state().clone();
        let saved_fluid = fluid.state().clone();
        self.coverage.get_or_insert_with(|| coupler.coverage());
        let mut out = match self.config.algorithm {
            Algorithm::BeamToFluid => self.beam_to_fluid(fluid, beams, coupler, bins, dt),
            Algorithm::FluidToBeam => self.fluid_to_beam(fluid, beams, coupler, bins, dt),
            Algorithm::TwoWay => self.two_way(fluid, beams, coupler, bins, dt),
        };
        match &mut out {
            Ok(rep) => rep.coverage_notes = self.coverage_changes(coupler, beams),
            Err(_) => {
                beams.system.set_state(saved);
                fluid.restore(saved_fluid)?;
            }
        }
        out
    }

    /// Notes for the beams whose coverage changed (inside / partly /
    /// entirely outside the mesh) since the last step; printed on stderr.
    fn coverage_changes(&mut self, coupler: &Coupler, beams: &BeamModel) -> Vec<String> {
        let now = coupler.coverage();
        let t = beams.system.state().time;
        let old = self.coverage.replace(now.clone()).unwrap_or_default();
        let was: std::collections::HashMap<&str, CoverageState> =
            old.iter().map(|o| (o.beam.as_str(), o.state())).collect();
        let mut notes = Vec::new();
        for c in &now {
            let was = was.get(c.beam.as_str()).copied().unwrap_or(CoverageState::Inside);
            let what = match (was, c.state()) {
                (a, b) if a == b => continue,
                (CoverageState::Inside, CoverageState::Partly) => "began to leave the fluid mesh",
                (_, CoverageState::Outside) => {
                    "has left the fluid mesh entirely: it is no longer coupled"
                }
                (CoverageState::Outside, CoverageState::Partly) => "came back into the fluid mesh",
                (_, CoverageState::Partly) => "is partly outside the fluid mesh",
                (_, CoverageState::Inside) => {
                    "is inside the fluid mesh again, coupled over its length"
                }
            };
            let note = format!(
                "t = {}: beam '{}' {what}: {} the fluid mesh",
                super::coupler::round_sig(t),
                c.beam,
                c.outside_text()
            );
            eprintln!("fbi: {note}");
            notes.push(note);
        }
        notes
    }

    fn beam_to_fluid(
        &mut self,
        fluid: &mut FluidSolver,
        beams: &mut BeamModel,
        coupler: &mut Coupler,
        bins: &CellBins,
        dt: f64,
    ) -> Result<CouplingStepReport, StepError> {
        let mut rep = CouplingStepReport {
            iterations: 1,
            converged: true,
            ..Default::default()
        };
        let n_nodes = fluid.mesh().n_points();
        if self.fluid_old.is_none() {
            // g^0 of the initial states.
            rep.geometry.add(&coupler.update(
                fluid.mesh(),
                bins,
                &beams.system,
                beams.system.state(),
            )?);
            let vb = coupler.to_vectors(&beams.system.state().v);
            self.fluid_old = Some(coupler.matrices().fluid_residual(&fluid.velocities(), &vb));
        }
        let t = Instant::now();
        let br = advance_beams(
            beams,
            dt,
            &mut |_: &BeamSystem, _: &BeamState, _: &mut External| {},
        )?;
        rep.t_beam = t.elapsed().as_secs_f64();
        rep.beam = Some(br);
        let state = beams.system.state();
        rep.geometry
            .add(&coupler.update(fluid.mesh(), bins, &beams.system, state)?);
        let vb = coupler.to_vectors(&state.v);
        if !all_finite(&vb) {
            return Err(StepError::NonFinite {
                what: "beam velocity",
            });
        }
        let theta = fluid.params().theta;
        let old = self.fluid_old.as_deref().unwrap_or(&[]);
        let terms = coupler.fluid_terms(theta, &vb, old, n_nodes);
        let t = Instant::now();
        let mut hook = |_: &HookContext, out: &mut CouplingTerms| {
            out.blocks.extend_from_slice(&terms.blocks);
            out.forces.extend_from_slice(&terms.forces);
        };
        let fs = fluid.step_with(dt, &mut hook)?;
        rep.t_fluid = t.elapsed().as_secs_f64();
        rep.fluid = Some(fs);
        let uf = fluid.velocities();
        if !all_finite(&uf) {
            return Err(StepError::NonFinite {
                what: "fluid velocity",
            });
        }
        let g = coupler.matrices().fluid_residual(&uf, &vb);
        rep.constraint = coupler.constraint(&uf, &vb);
        if !rep.constraint.force_l2.is_finite() {
            return Err(StepError::NonFinite {
                what: "penalty force",
            });
        }
        self.fluid_old = Some(g);
        Ok(rep)
    }

    /// One fluidToBeam step in a flow that is not solved here (a prescribed
    /// velocity field): the flow advances, the beams follow. On error the
    /// beams are back at t_n (the flow's time is the caller's to reset).
    pub fn step_driven(
        &mut self,
        flow: &mut dyn DrivingFlow,
        beams: &mut BeamModel,
        coupler: &mut Coupler,
        bins: &CellBins,
        dt: f64,
    ) -> Result<CouplingStepReport, StepError> {
        if self.config.algorithm != Algorithm::FluidToBeam {
            return Err(StepError::PrescribedNeedsFluidToBeam);
        }
        let saved = beams.system.state().clone();
        self.coverage.get_or_insert_with(|| coupler.coverage());
        let mut out = self.fluid_to_beam(flow, beams, coupler, bins, dt);
        match &mut out {
            Ok(rep) => rep.coverage_notes = self.coverage_changes(coupler, beams),
            Err(_) => beams.system.set_state(saved),
        }
        out
    }

    /// An unconverged fixed point is an error unless `acceptUnconverged`.
    fn require_converged(&self, rep: &CouplingStepReport, time: f64) -> Result<(), StepError> {
        if rep.converged || self.config.accept_unconverged {
            return Ok(());
        }
        Err(StepError::FixedPointNotConverged {
            time,
            iterations: rep.iterations,
            residual: rep.residuals.last().copied().unwrap_or(f64::NAN),
            tolerance: self.config.tolerance,
            history: rep.residuals.clone(),
        })
    }

    /// The weight of f^{n+1} in the force on the beams; f^n gets 1 - w.
    fn force_weight(&self, beams: &BeamModel) -> f64 {
        match (self.config.beam_force_weighting, beams.analysis) {
            (BeamForceWeighting::GenAlpha, Analysis::Dynamic { .. }) => {
                1.0 - beams.system.gen_alpha().alpha_f
            }
            _ => 1.0,
        }
    }

    /// One beam solve from `saved` with the fluid force `w force + old` and
    /// the implicit penalty damping -w eps K_BB v_b.
    /// A fixed point's start: the beam force weight `w`, the previous
    /// step's weighted force `(1 - w) f_n`, and the accelerator for this
    /// step (kept across steps for its history).
    fn fixed_point_start(&mut self, beams: &BeamModel, n: usize) -> (f64, Vec<f64>, Accelerator) {
        let w = self.force_weight(beams);
        let old: Vec<f64> = self
            .beam_old
            .as_ref()
            .map_or(vec![0.0; n], |f| f.iter().map(|x| (1.0 - w) * x).collect());
        let mut acc = self
            .accelerator
            .take()
            .unwrap_or_else(|| Accelerator::new(&self.config));
        acc.start_step(&self.config);
        (w, old, acc)
    }

    /// The beam stage of a fixed-point iteration: the beam step under the
    /// force `(force, old, w)` from `saved`, then the coupling geometry at
    /// the new beam state; time, beam report and geometry go into `rep`.
    fn beam_stage(
        beams: &mut BeamModel,
        coupler: &mut Coupler,
        saved: &BeamState,
        fp: (&[f64], &[f64], f64),
        dt: f64,
        (mesh, bins): (&crate::mesh::HexMesh, &CellBins),
        rep: &mut CouplingStepReport,
    ) -> Result<(), StepError> {
        let t = Instant::now();
        let br = Self::beam_solve(beams, coupler, saved, fp, dt)?;
        rep.t_beam += t.elapsed().as_secs_f64();
        rep.beam = Some(br);
        let state = beams.system.state();
        rep.geometry
            .add(&coupler.update(mesh, bins, &beams.system, state)?);
        Ok(())
    }

    fn beam_solve(
        beams: &mut BeamModel,
        coupler: &Coupler,
        saved: &BeamState,
        (force, old, w): (&[f64], &[f64], f64),
        dt: f64,
    ) -> Result<StepReport, StepError> {
        beams.system.set_state(saved.clone());
        let damping = coupler.beam_damping(w);
        let applied: Vec<f64> = force.iter().zip(old).map(|(f, o)| w * f + o).collect();
        let mut hook = |_: &BeamSystem, st: &BeamState, ext: &mut External| {
            for (e, a) in ext.force.iter_mut().zip(&applied) {
                *e += a;
            }
            for &(i, j, v) in &damping {
                ext.force[i] -= v * st.v[j];
            }
            ext.d_force_d_v
                .extend(damping.iter().map(|&(i, j, v)| (i, j, -v)));
        };
        let br = advance_beams(beams, dt, &mut hook)?;
        let state = beams.system.state();
        if !state.x.iter().chain(&state.v).all(|x| x.is_finite()) {
            return Err(StepError::NonFinite { what: "beam state" });
        }
        Ok(br)
    }

    fn two_way(
        &mut self,
        fluid: &mut FluidSolver,
        beams: &mut BeamModel,
        coupler: &mut Coupler,
        bins: &CellBins,
        dt: f64,
    ) -> Result<CouplingStepReport, StepError> {
        let mut rep = CouplingStepReport::default();
        let n = beams.system.n_dofs();
        let n_nodes = fluid.mesh().n_points();
        let saved = beams.system.state().clone();
        let saved_fluid = fluid.state().clone();
        rep.geometry
            .add(&coupler.update(fluid.mesh(), bins, &beams.system, &saved)?);
        let mut uf = fluid.velocities();
        if self.fluid_old.is_none() {
            let vb = coupler.to_vectors(&saved.v);
            self.fluid_old = Some(coupler.matrices().fluid_residual(&uf, &vb));
        }
        if self.beam_old.is_none() {
            self.beam_old = Some(coupler.beam_force(&uf, &saved.v));
        }
        let (w, old, mut aitken) = self.fixed_point_start(beams, n);
        let g_old = self.fluid_old.clone().unwrap_or_default();
        let theta = fluid.params().theta;
        let mut force = coupler.beam_fluid_force(&uf, n);
        for k in 1..=self.config.max_iterations {
            let fp = (&force[..], &old[..], w);
            Self::beam_stage(
                beams,
                coupler,
                &saved,
                fp,
                dt,
                (fluid.mesh(), bins),
                &mut rep,
            )?;
            rep.iterations = k;
            let state = beams.system.state();
            let vb = coupler.to_vectors(&state.v);
            fluid.restore(saved_fluid.clone())?;
            let terms = coupler.fluid_terms(theta, &vb, &g_old, n_nodes);
            let mut hook = |_: &HookContext, out: &mut CouplingTerms| {
                out.blocks.extend_from_slice(&terms.blocks);
                out.forces.extend_from_slice(&terms.forces);
            };
            let t = Instant::now();
            rep.fluid = Some(fluid.step_with(dt, &mut hook)?);
            rep.t_fluid += t.elapsed().as_secs_f64();
            uf = fluid.velocities();
            let new = coupler.beam_fluid_force(&uf, n);
            let (r, rel) = force_change(&new, &force);
            rep.residuals.push(rel);
            if !rel.is_finite() {
                return Err(StepError::NonFinite {
                    what: "penalty force",
                });
            }
            if rel <= self.config.tolerance {
                rep.converged = true;
                break;
            }
            if k < self.config.max_iterations {
                aitken.relax(&mut force, &r);
            }
        }
        self.accelerator = Some(aitken);
        self.require_converged(&rep, saved.time + dt)?;
        let state = beams.system.state();
        let vb = coupler.to_vectors(&state.v);
        self.fluid_old = Some(coupler.matrices().fluid_residual(&uf, &vb));
        self.beam_old = Some(coupler.beam_force(&uf, &state.v));
        rep.constraint = coupler.constraint(&uf, &vb);
        Ok(rep)
    }

    fn fluid_to_beam<F: DrivingFlow + ?Sized>(
        &mut self,
        fluid: &mut F,
        beams: &mut BeamModel,
        coupler: &mut Coupler,
        bins: &CellBins,
        dt: f64,
    ) -> Result<CouplingStepReport, StepError> {
        let mut rep = CouplingStepReport::default();
        let n = beams.system.n_dofs();
        let saved = beams.system.state().clone();
        rep.geometry
            .add(&coupler.update(fluid.flow_mesh(), bins, &beams.system, &saved)?);
        if self.beam_old.is_none() {
            // f^0 of the initial states.
            self.beam_old = Some(coupler.beam_force(&fluid.nodal_velocities(), &saved.v));
        }
        let t = Instant::now();
        rep.fluid = fluid.advance_flow(dt)?;
        rep.t_fluid = t.elapsed().as_secs_f64();
        let uf = fluid.nodal_velocities();
        if !all_finite(&uf) {
            return Err(StepError::NonFinite {
                what: "fluid velocity",
            });
        }
        let (w, old, mut aitken) = self.fixed_point_start(beams, n);
        let mut force = coupler.beam_fluid_force(&uf, n);
        for k in 1..=self.config.max_iterations {
            let fp = (&force[..], &old[..], w);
            Self::beam_stage(
                beams,
                coupler,
                &saved,
                fp,
                dt,
                (fluid.flow_mesh(), bins),
                &mut rep,
            )?;
            rep.iterations = k;
            let new = coupler.beam_fluid_force(&uf, n);
            let (r, rel) = force_change(&new, &force);
            rep.residuals.push(rel);
            if rel <= self.config.tolerance {
                rep.converged = true;
                break;
            }
            if k < self.config.max_iterations {
                aitken.relax(&mut force, &r);
            }
        }
        self.accelerator = Some(aitken);
        self.require_converged(&rep, saved.time + dt)?;
        let state = beams.system.state();
        self.beam_old = Some(coupler.beam_force(&uf, &state.v));
        rep.constraint = coupler.constraint(&uf, &coupler.to_vectors(&state.v));
        Ok(rep)
    }
}
