//! The assembled beam system: DoF numbering, state, loads, prescribed
//! motions, Newton's method, static load stepping and generalized-alpha
//! time stepping.
//!
//! DoFs: every centreline node owns a position d (3) and a tangent t (3);
//! Simo–Reissner nodes also own a spatial rotation increment (3), and each
//! SR element has a triad-only midpoint node (3). Translational DoFs are
//! additive (`BeamState::x`); rotations are stored per rotation slot as the
//! rotation relative to the initial triad (`BeamState::rot`), updated
//! multiplicatively q <- exp(Delta) q. Joints share DoF indices.
//!
//! Time integration: the generalized-alpha method of Chung & Hulbert in the
//! form of Arnold & Brüls (2007) (equations of motion enforced at t_{n+1},
//! the alpha parameters acting through an auxiliary acceleration `a`),
//! which for vector spaces has exactly the Chung–Hulbert parameters and
//! spectral properties and extends to the rotation group (Brüls, Cardona
//! & Arnold 2012; see [`super::sr`]). With rho_inf = 1 it is the
//! trapezoidal rule for linear problems. External forces, including those
//! of a coupling hook, are evaluated at t_{n+1}.

// Index loops over parallel small arrays read closer to the maths.
#![allow(clippy::needless_range_loop)]

use faer::prelude::*;
use faer::sparse::{SparseColMat, Triplet};

use super::centreline::{self, Mat12};
use super::contact::{BeamContact, ContactBeams};
pub use super::external::External;
use super::hermite::HermiteElement;
use super::rotation::{self as rot, Quat};
use super::sr::{GpRotState, LieAlpha, SrElement, SrSection, SR_DOFS};
use super::tf::{TfElement, TfStiffness};
use crate::function::TimeFunction;
use super::BeamError;

/// Which element formulation a beam uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ElementType {
    /// Torsion-free Kirchhoff element (centreline only).
    TorsionFree,
    /// Simo–Reissner element with a triad field.
    SimoReissner,
}

/// Section resultant stiffnesses and inertias of a beam.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectionProps {
    /// Axial stiffness EA (N).
    pub ea: f64,
    /// Shear stiffnesses kappa G A in directions 2 and 3 (N).
    pub ga: [f64; 2],
    /// Torsional stiffness G IT (N m^2).
    pub git: f64,
    /// Bending stiffnesses E I2, E I3 (N m^2) (TF uses E I2).
    pub ei: [f64; 2],
    /// Mass per unit length rho A (kg/m).
    pub rho_a: f64,
    /// Mass moments of inertia per unit length [polar, 2, 3] (kg m).
    pub rho_i: [f64; 3],
}

/// Nodal positions and unit tangents of a beam.
pub type NodeList = Vec<([f64; 3], [f64; 3])>;
/// Initial SR triads: one per node, one per element midpoint.
pub type Triads = (Vec<Quat<f64>>, Vec<Quat<f64>>);

/// The geometry and properties of one beam, as the builder needs them.
#[derive(Clone, Debug)]
pub struct BeamSpec {
    pub name: String,
    pub element: ElementType,
    pub props: SectionProps,
    /// Nodal positions and unit tangents of the stress-free configuration
    /// (elements + 1 entries).
    pub nodes: NodeList,
    /// Initial triads: one per node and one per element midpoint (SR only;
    /// computed from the tangents when `None`).
    pub triads: Option<Triads>,
}

/// A node of one beam given by indices.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NodeRef {
    pub beam: usize,
    pub node: usize,
}

/// How two beam nodes at the same position are joined.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Shared position (a hinge).
    Position,
    /// Shared position and tangent (C1 continuity).
    PositionTangent,
    /// Shared position and rotation (SR: a rigid joint, tangents free).
    Rigid,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint {
    pub a: NodeRef,
    pub b: NodeRef,
    pub kind: JointKind,
}

/// Global DoF indices of one centreline node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NodeDofs {
    /// First of 3 position DoFs.
    pub pos: usize,
    /// First of 3 tangent DoFs.
    pub tan: usize,
    /// First of 3 rotation DoFs and the rotation slot (SR).
    pub rot: Option<(usize, usize)>,
}

/// What a global DoF is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DofKind {
    Translation,
    Rotation { slot: usize, comp: usize },
}

#[derive(Clone, Debug)]
pub enum ElementKind {
    Tf(TfElement),
    Sr(SrElement),
}

/// One element with its global DoFs.
#[derive(Clone, Debug)]
pub struct BeamElement {
    pub beam: usize,
    pub kind: ElementKind,
    /// 12 centreline DoFs (d1, t1, d2, t2), then 9 rotation DoFs for SR.
    pub dofs: Vec<usize>,
    /// Rotation slots of the triad nodes 1, 2, 3 (SR).
    pub slots: [usize; 3],
    /// Consistent centreline mass matrix.
    pub mass: Mat12,
    /// First inertia point in `BeamState::gp` (SR).
    pub gp_offset: usize,
}

impl BeamElement {
    pub fn reference(&self) -> &HermiteElement {
        match &self.kind {
            ElementKind::Tf(e) => &e.reference,
            ElementKind::Sr(e) => &e.reference,
        }
    }
}

/// One beam's nodes and element range.
#[derive(Clone, Debug)]
pub struct BeamInfo {
    pub name: String,
    pub element: ElementType,
    pub props: SectionProps,
    pub nodes: Vec<NodeDofs>,
    pub elements: std::ops::Range<usize>,
}

/// Everything that changes in time; `Clone` is the save/restore mechanism.
#[derive(Clone, Debug, PartialEq)]
pub struct BeamState {
    pub time: f64,
    pub step: usize,
    /// Translational DoF values (rotation entries unused, zero).
    pub x: Vec<f64>,
    pub v: Vec<f64>,
    /// Accelerations dv/dt.
    pub vdot: Vec<f64>,
    /// Generalized-alpha auxiliary accelerations.
    pub a: Vec<f64>,
    /// Rotation of every slot relative to its initial triad.
    pub rot: Vec<Quat<f64>>,
    /// Rotational state at the SR inertia points.
    pub gp: Vec<GpRotState>,
}

/// Generalized-alpha parameters (Chung & Hulbert) from the spectral radius at infinity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GenAlpha {
    pub rho_inf: f64,
    pub alpha_m: f64,
    pub alpha_f: f64,
    pub beta: f64,
    pub gamma: f64,
}

impl GenAlpha {
    pub fn new(rho_inf: f64) -> Self {
        let alpha_m = (2.0 * rho_inf - 1.0) / (rho_inf + 1.0);
        let alpha_f = rho_inf / (rho_inf + 1.0);
        let gamma = 0.5 + alpha_f - alpha_m;
        let beta = 0.25 * (gamma + 0.5) * (gamma + 0.5);
        GenAlpha {
            rho_inf,
            alpha_m,
            alpha_f,
            beta,
            gamma,
        }
    }
    fn lie(&self, h: f64) -> LieAlpha {
        LieAlpha {
            h,
            alpha_m: self.alpha_m,
            alpha_f: self.alpha_f,
            beta: self.beta,
            gamma: self.gamma,
        }
    }
    /// d(vdot_{n+1}) / d(x_{n+1}).
    pub fn c_acc(&self, h: f64) -> f64 {
        (1.0 - self.alpha_m) / ((1.0 - self.alpha_f) * self.beta * h * h)
    }
    /// d(v_{n+1}) / d(x_{n+1}).
    pub fn c_vel(&self, h: f64) -> f64 {
        self.gamma / (self.beta * h)
    }
}

impl Default for GenAlpha {
    fn default() -> Self {
        GenAlpha::new(1.0)
    }
}

/// Newton's method settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewtonParams {
    /// Iterations before a step counts as failed (default 40).
    pub max_iterations: usize,
    /// Converged when |R| <= residual_tol * |R_0| (R_0 the first residual of the step; default 1e-10).
    pub residual_tol: f64,
    /// Converged when the max increment <= increment_tol * model size (default 1e-12).
    pub increment_tol: f64,
    /// How often a failed step may be halved (default 8): a static load
    /// step, or a dynamic step, which is then taken as two half steps
    /// (each halved again if it fails, down to h / 2^max_halvings).
    pub max_halvings: usize,
    /// How often one Newton update may be halved because the residual
    /// norm did not decrease (backtracking; default 0: off).
    pub max_line_search_cuts: usize,
}

impl Default for NewtonParams {
    fn default() -> Self {
        NewtonParams {
            max_iterations: 40,
            residual_tol: 1e-10,
            increment_tol: 1e-12,
            max_halvings: 8,
            max_line_search_cuts: 0,
        }
    }
}

/// A dead point force at a node.
#[derive(Clone, Debug)]
pub struct PointForce {
    pub node: NodeDofs,
    pub force: [f64; 3],
    pub f: TimeFunction,
}

/// A point moment at a node: on the rotation DoFs for SR (a spatially
/// fixed moment), as the conservative pseudo-force m x t / |t|^2 on the
/// tangent DoFs for TF.
#[derive(Clone, Debug)]
pub struct PointMoment {
    pub node: NodeDofs,
    pub moment: [f64; 3],
    pub f: TimeFunction,
}

/// A dead load per unit reference length on a set of elements.
#[derive(Clone, Debug)]
pub struct LineLoad {
    pub elements: Vec<usize>,
    pub density: LineDensity,
    pub f: TimeFunction,
}

/// The density of a [`LineLoad`] at the reference centreline point X.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LineDensity {
    /// The same q everywhere.
    Uniform([f64; 3]),
    /// p (X - c)_perp: radial, from the unit `axis` through `centre`.
    Radial {
        centre: [f64; 3],
        axis: [f64; 3],
        p: f64,
    },
}

/// A prescribed DoF component.
#[derive(Clone, Debug)]
pub enum Prescribed {
    /// Translational DoF: x = base + f(t).
    Value {
        dof: usize,
        base: f64,
        f: TimeFunction,
    },
    /// Rotation vector component of a slot: psi_comp = f(t) (applied as
    /// increments; exact when all constrained components rotate about a
    /// fixed axis, in particular for clamping).
    Rotation {
        slot: usize,
        comp: usize,
        f: TimeFunction,
    },
}

/// A rigid rotation about a fixed axis prescribed on every DoF of some beams.
#[derive(Clone, Debug)]
pub struct RigidRotation {
    pub beams: Vec<usize>,
    pub centre: [f64; 3],
    /// Unit axis.
    pub axis: [f64; 3],
    /// Angular velocity omega(t) (rad/s); the angle is its integral from 0.
    pub omega: TimeFunction,
}

/// Loads and prescribed motions.
#[derive(Clone, Debug, Default)]
pub struct Conditions {
    pub point_forces: Vec<PointForce>,
    pub point_moments: Vec<PointMoment>,
    pub line_loads: Vec<LineLoad>,
    pub prescribed: Vec<Prescribed>,
    pub rigid: Vec<RigidRotation>,
}

/// A hook called every Newton iteration with the system and the trial state.
pub type ExternalHook<'a> = dyn FnMut(&BeamSystem, &BeamState, &mut External) + 'a;

/// The outcome of one step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepReport {
    pub time: f64,
    pub iterations: usize,
    /// Residual norm (free DoFs) before each Newton solve and at convergence.
    pub residuals: Vec<f64>,
    /// Max norm of each Newton increment (translations / model size, rotations in rad).
    pub increments: Vec<f64>,
    /// Halvings of Newton updates by the line search.
    pub line_search_cuts: usize,
    /// Dynamic steps: failed Newton solves that were split into two half
    /// steps (0: the step was taken whole). `iterations` sums the
    /// iterations of the sub-steps that converged.
    pub halvings: usize,
}

/// Residual and tangent of the whole system.
pub struct Assembly {
    pub residual: Vec<f64>,
    pub tangent: Vec<(usize, usize, f64)>,
}

/// The beam model: topology, elements, conditions and the current state.
#[derive(Clone, Debug)]
pub struct BeamSystem {
    beams: Vec<BeamInfo>,
    elements: Vec<BeamElement>,
    dof_kind: Vec<DofKind>,
    conditions: Conditions,
    newton: NewtonParams,
    gen_alpha: GenAlpha,
    /// Reference values of the translational DoFs.
    x0: Vec<f64>,
    /// Size of the model (max bounding box extent), the increment scale.
    size: f64,
    /// Beam-to-beam contact (`None`: no contact search at all).
    contact: Option<BeamContact>,
    state: BeamState,
    free: Vec<Option<usize>>,
    n_free: usize,
}

impl BeamSystem {
    /// Numbers DoFs, builds elements and the initial state.
    pub fn new(specs: &[BeamSpec], joints: &[Joint]) -> Result<Self, BeamError> {
        let mut num = Numbering::default();
        let mut beams: Vec<BeamInfo> = Vec::new();
        let mut elements: Vec<BeamElement> = Vec::new();
        for (b, spec) in specs.iter().enumerate() {
            if spec.nodes.len() < 2 {
                return Err(BeamError::config(
                    &spec.name,
                    "a beam needs at least one element",
                ));
            }
            let mut nodes: Vec<NodeDofs> = Vec::with_capacity(spec.nodes.len());
            for n in 0..spec.nodes.len() {
                let nd = number_node(spec, NodeRef { beam: b, node: n }, joints, &beams, &mut num)?;
                nodes.push(nd);
            }
            let triads = initial_triads(spec)?;
            let first_el = elements.len();
            for e in 0..spec.nodes.len() - 1 {
                elements.push(build_element(spec, b, e, &nodes, triads.as_ref(), &mut num)?);
            }
            beams.push(BeamInfo {
                name: spec.name.clone(),
                element: spec.element,
                props: spec.props,
                nodes,
                elements: first_el..elements.len(),
            });
        }
        let size = model_size(&beams, &num.x0);
        let Numbering { dof_kind, x0, n_slots, n_gp } = num;
        let mut state = initial_state(&dof_kind, &x0, n_slots, n_gp);
        let mut sys = BeamSystem {
            beams,
            elements,
            dof_kind,
            conditions: Conditions::default(),
            newton: NewtonParams::default(),
            gen_alpha: GenAlpha::default(),
            x0,
            size,
            contact: None,
            state: state.clone(),
            free: vec![],
            n_free: 0,
        };
        sys.reset_gp_states(&mut state);
        sys.state = state;
        sys.update_free();
        Ok(sys)
    }

    /// Replaces loads and prescribed motions (recomputes the free DoF set).
    pub fn set_conditions(&mut self, c: Conditions) {
        self.conditions = c;
        self.update_free();
    }

    /// The beams: names, sections, node DoFs and element ranges.
    pub fn beams(&self) -> &[BeamInfo] {
        &self.beams
    }
    /// Beam `b`.
    pub fn beam(&self, b: usize) -> &BeamInfo {
        &self.beams[b]
    }
    /// All elements of all beams, with their global DoFs.
    pub fn elements(&self) -> &[BeamElement] {
        &self.elements
    }
    /// Element `e`.
    pub fn element(&self, e: usize) -> &BeamElement {
        &self.elements[e]
    }
    /// What each global DoF is.
    pub fn dof_kind(&self) -> &[DofKind] {
        &self.dof_kind
    }
    /// Loads and prescribed motions.
    pub fn conditions(&self) -> &Conditions {
        &self.conditions
    }
    /// Newton's method settings.
    pub fn newton_params(&self) -> NewtonParams {
        self.newton
    }
    /// Replaces Newton's method settings.
    pub fn set_newton_params(&mut self, p: NewtonParams) {
        self.newton = p;
    }
    /// Generalized-alpha parameters of the time stepping.
    pub fn gen_alpha(&self) -> GenAlpha {
        self.gen_alpha
    }
    /// Replaces the generalized-alpha parameters.
    pub fn set_gen_alpha(&mut self, ga: GenAlpha) {
        self.gen_alpha = ga;
    }
    /// Reference values of the translational DoFs.
    pub fn x0(&self) -> &[f64] {
        &self.x0
    }
    /// Size of the model (max bounding box extent), the increment scale.
    pub fn size(&self) -> f64 {
        self.size
    }
    /// Beam-to-beam contact (`None`: no contact search at all).
    pub fn contact(&self) -> Option<&BeamContact> {
        self.contact.as_ref()
    }
    /// Replaces the beam-to-beam contact model (`None`: no contact search).
    pub fn set_contact(&mut self, c: Option<BeamContact>) {
        self.contact = c;
    }

    pub fn n_dofs(&self) -> usize {
        self.dof_kind.len()
    }
    pub fn state(&self) -> &BeamState {
        &self.state
    }
    /// Restores a saved state (e.g. to repeat a coupled step).
    pub fn set_state(&mut self, s: BeamState) {
        self.state = s;
    }
    pub fn state_mut(&mut self) -> &mut BeamState {
        &mut self.state
    }

    fn update_free(&mut self) {
        let n = self.n_dofs();
        let mut fixed = vec![false; n];
        // The DoFs of each rotation component, found once (a held model
        // prescribes every component of every slot).
        let mut rotation_dofs: std::collections::HashMap<(usize, usize), Vec<usize>> =
            Default::default();
        for (i, k) in self.dof_kind.iter().enumerate() {
            if let DofKind::Rotation { slot, comp } = *k {
                rotation_dofs.entry((slot, comp)).or_default().push(i);
            }
        }
        for p in &self.conditions.prescribed {
            match p {
                Prescribed::Value { dof, .. } => fixed[*dof] = true,
                Prescribed::Rotation { slot, comp, .. } => {
                    for &i in rotation_dofs.get(&(*slot, *comp)).into_iter().flatten() {
                        fixed[i] = true;
                    }
                }
            }
        }
        for r in &self.conditions.rigid {
            for d in self.beam_dofs(&r.beams) {
                fixed[d] = true;
            }
        }
        let mut k = 0;
        self.free = fixed
            .iter()
            .map(|f| {
                if *f {
                    None
                } else {
                    k += 1;
                    Some(k - 1)
                }
            })
            .collect();
        self.n_free = k;
    }

    /// All DoFs of the listed beams (nodes and SR midpoints).
    fn beam_dofs(&self, beams: &[usize]) -> Vec<usize> {
        let mut out = Vec::new();
        for &b in beams {
            for e in self.beams[b].elements.clone() {
                out.extend_from_slice(&self.elements[e].dofs);
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Whether a DoF is free (not prescribed).
    pub fn is_free(&self, dof: usize) -> bool {
        self.free[dof].is_some()
    }

    /// Nodal triads (initial triad rotated by the slot rotation) of an SR element.
    fn element_triads(&self, e: &BeamElement, el: &SrElement, st: &BeamState) -> [Quat<f64>; 3] {
        std::array::from_fn(|k| rot::qnormalize(rot::qmul(st.rot[e.slots[k]], el.q0[k])))
    }

    fn element_centreline(e: &BeamElement, x: &[f64]) -> [[f64; 3]; 4] {
        std::array::from_fn(|k| [x[e.dofs[3 * k]], x[e.dofs[3 * k + 1]], x[e.dofs[3 * k + 2]]])
    }

    fn reset_gp_states(&self, st: &mut BeamState) {
        for e in &self.elements {
            if let ElementKind::Sr(el) = &e.kind {
                let q = self.element_triads(e, el, st);
                for (k, qq) in el.inertia_point_triads(&q).into_iter().enumerate() {
                    st.gp[e.gp_offset + k].q = qq;
                }
            }
        }
    }

    /// The Hermite centreline of element `e` in state `st`.
    pub fn element_hermite(&self, e: usize, st: &BeamState) -> HermiteElement {
        let el = &self.elements[e];
        let c = Self::element_centreline(el, &st.x);
        let v = |a: [f64; 3]| nalgebra::Vector3::new(a[0], a[1], a[2]);
        HermiteElement {
            d1: v(c[0]),
            t1: v(c[1]),
            d2: v(c[2]),
            t2: v(c[3]),
            length: el.reference().length,
        }
    }

    /// The Hermite interpolation of the centreline velocity of element `e`.
    pub fn element_hermite_velocity(&self, e: usize, st: &BeamState) -> HermiteElement {
        let el = &self.elements[e];
        let c = Self::element_centreline(el, &st.v);
        let v = |a: [f64; 3]| nalgebra::Vector3::new(a[0], a[1], a[2]);
        HermiteElement {
            d1: v(c[0]),
            t1: v(c[1]),
            d2: v(c[2]),
            t2: v(c[3]),
            length: el.reference().length,
        }
    }

    /// Global indices of the 12 centreline DoFs of element `e` (d1, t1, d2, t2).
    pub fn element_centreline_dofs(&self, e: usize) -> [usize; 12] {
        std::array::from_fn(|i| self.elements[e].dofs[i])
    }

    /// Current position of a node.
    pub fn node_position(&self, n: NodeRef) -> [f64; 3] {
        let d = self.beams[n.beam].nodes[n.node].pos;
        [self.state.x[d], self.state.x[d + 1], self.state.x[d + 2]]
    }
    /// Current velocity of a node.
    pub fn node_velocity(&self, n: NodeRef) -> [f64; 3] {
        let d = self.beams[n.beam].nodes[n.node].pos;
        [self.state.v[d], self.state.v[d + 1], self.state.v[d + 2]]
    }
    /// Current tangent DoF (r' w.r.t. reference arc length) of a node.
    pub fn node_tangent(&self, n: NodeRef) -> [f64; 3] {
        let d = self.beams[n.beam].nodes[n.node].tan;
        [self.state.x[d], self.state.x[d + 1], self.state.x[d + 2]]
    }
    /// Current triad (quaternion) of an SR node, as seen by the node's element.
    pub fn node_triad(&self, n: NodeRef) -> Option<Quat<f64>> {
        let b = &self.beams[n.beam];
        let (_, slot) = b.nodes[n.node].rot?;
        let (e, k) = if n.node < b.elements.len() {
            (b.elements.start + n.node, 0)
        } else {
            (b.elements.start + n.node - 1, 1)
        };
        match &self.elements[e].kind {
            ElementKind::Sr(el) => Some(rot::qnormalize(rot::qmul(self.state.rot[slot], el.q0[k]))),
            ElementKind::Tf(_) => None,
        }
    }

    /// Stored elastic energy of state `st`.
    pub fn strain_energy(&self, st: &BeamState) -> f64 {
        self.elements
            .iter()
            .map(|e| {
                let cl = Self::element_centreline(e, &st.x);
                match &e.kind {
                    ElementKind::Tf(el) => el.energy(&cl),
                    ElementKind::Sr(el) => el.energy(&cl, &self.element_triads(e, el, st)),
                }
            })
            .sum()
    }

    /// Kinetic energy: centreline (consistent mass) plus SR rotational part.
    pub fn kinetic_energy(&self, st: &BeamState) -> f64 {
        self.elements
            .iter()
            .map(|e| {
                let v = centreline::Vec12::from_fn(|i, _| st.v[e.dofs[i]]);
                let mut t = 0.5 * (v.transpose() * e.mass * v)[0];
                if let ElementKind::Sr(el) = &e.kind {
                    t += el.rotational_kinetic_energy(
                        &st.gp[e.gp_offset..e.gp_offset + el.n_inertia_points()],
                    );
                }
                t
            })
            .sum()
    }

    /// Angular momentum about the origin: int r x rho A v ds (4-point Gauss on
    /// the Hermite fields) plus the SR rotational part.
    pub fn angular_momentum(&self, st: &BeamState) -> [f64; 3] {
        let mut h = [0.0; 3];
        let (xs, ws) = crate::quadrature::gauss_legendre(4);
        for (k, e) in self.elements.iter().enumerate() {
            let r = self.element_hermite(k, st);
            let v = self.element_hermite_velocity(k, st);
            let rho_a = self.beams[e.beam].props.rho_a;
            for (xi, w) in xs.iter().zip(&ws) {
                let jw = w * e.reference().dr(*xi).norm();
                let m = r.r(*xi).cross(&v.r(*xi)) * (rho_a * jw);
                for i in 0..3 {
                    h[i] += m[i];
                }
            }
            if let ElementKind::Sr(el) = &e.kind {
                let hr = el
                    .rotational_momentum(&st.gp[e.gp_offset..e.gp_offset + el.n_inertia_points()]);
                for i in 0..3 {
                    h[i] += hr[i];
                }
            }
        }
        h
    }

    /// Potential of the dead point forces and line loads at time t: -f(t).x.
    pub fn load_potential(&self, st: &BeamState, t: f64) -> Result<f64, BeamError> {
        let f = self.dead_loads(t)?;
        Ok(-f.iter().zip(&st.x).map(|(a, b)| a * b).sum::<f64>())
    }

    /// Dead (configuration-independent) external forces at time t.
    fn dead_loads(&self, t: f64) -> Result<Vec<f64>, BeamError> {
        let mut f = vec![0.0; self.n_dofs()];
        for (k, p) in self.conditions.point_forces.iter().enumerate() {
            let s = factor(&p.f, t, || format!("point force {k}"))?;
            for i in 0..3 {
                f[p.node.pos + i] += s * p.force[i];
            }
        }
        for (k, m) in self.conditions.point_moments.iter().enumerate() {
            if let Some((r, _)) = m.node.rot {
                let s = factor(&m.f, t, || format!("point moment {k}"))?;
                for i in 0..3 {
                    f[r + i] += s * m.moment[i];
                }
            }
        }
        for (k, l) in self.conditions.line_loads.iter().enumerate() {
            let s = factor(&l.f, t, || format!("line load {k}"))?;
            for &e in &l.elements {
                let el = &self.elements[e];
                let fe = match l.density {
                    LineDensity::Uniform(q) => {
                        centreline::line_load(el.reference(), [s * q[0], s * q[1], s * q[2]])
                    }
                    LineDensity::Radial { centre, axis, p } => {
                        centreline::radial_line_load(el.reference(), centre, axis, s * p)
                    }
                };
                for i in 0..12 {
                    f[el.dofs[i]] += fe[i];
                }
            }
        }
        Ok(f)
    }

    /// Residual and tangent (all DoFs) of state `st` at time `t`.
    /// `dynamic`: the converged state of the last step and the step size.
    pub fn assemble(
        &self,
        st: &BeamState,
        t: f64,
        dynamic: Option<(&BeamState, f64)>,
        ext: Option<&External>,
    ) -> Result<Assembly, BeamError> {
        use rayon::prelude::*;
        let n = self.n_dofs();
        let ga = self.gen_alpha;
        let vdot_new: Option<Vec<f64>> = dynamic.map(|(prev, h)| self.accelerations(st, prev, h).1);
        let contributions: Vec<(Vec<usize>, Vec<f64>, Vec<f64>)> = self
            .elements
            .par_iter()
            // Elements without free DoFs (clamped or rigidly moved) contribute nothing.
            .filter(|e| e.dofs.iter().any(|&d| self.free[d].is_some()))
            .map(|e| {
                let cl = Self::element_centreline(e, &st.x);
                let nd = e.dofs.len();
                let mut f = vec![0.0; nd];
                let mut k = vec![0.0; nd * nd];
                match &e.kind {
                    ElementKind::Tf(el) => {
                        let (fe, ke) = el.residual_tangent(&cl);
                        for i in 0..12 {
                            f[i] = fe[i];
                            for j in 0..12 {
                                k[i * nd + j] = ke[(i, j)];
                            }
                        }
                    }
                    ElementKind::Sr(el) => {
                        let q = self.element_triads(e, el, st);
                        let lie = dynamic.map(|(prev, h)| {
                            (
                                ga.lie(h),
                                &prev.gp[e.gp_offset..e.gp_offset + el.n_inertia_points()],
                            )
                        });
                        let (fe, ke) =
                            el.residual_tangent(&cl, &q, lie.as_ref().map(|(l, s)| (l, *s)));
                        for i in 0..nd {
                            f[i] = fe[i];
                            for j in 0..nd {
                                k[i * nd + j] = ke[(i, j)];
                            }
                        }
                    }
                }
                if let (Some(vd), Some((_, h))) = (&vdot_new, dynamic) {
                    let ca = ga.c_acc(h);
                    for i in 0..12 {
                        for j in 0..12 {
                            let m = e.mass[(i, j)];
                            f[i] += m * vd[e.dofs[j]];
                            k[i * nd + j] += ca * m;
                        }
                    }
                }
                (e.dofs.clone(), f, k)
            })
            .collect();
        let mut r = vec![0.0; n];
        // Room for every entry pushed below: growing a list of millions of
        // entries (a suspension's) copies it and faults in fresh pages.
        let extra = 9 * self.conditions.point_moments.len()
            + ext.map_or(0, |e| e.d_force_d_x.len() + e.d_force_d_v.len());
        let mut trip: Vec<(usize, usize, f64)> =
            Vec::with_capacity(contributions.iter().map(|c| c.0.len() * c.0.len()).sum::<usize>() + extra);
        for (dofs, f, k) in &contributions {
            let nd = dofs.len();
            for i in 0..nd {
                r[dofs[i]] += f[i];
                for j in 0..nd {
                    let v = k[i * nd + j];
                    if v != 0.0 {
                        trip.push((dofs[i], dofs[j], v));
                    }
                }
            }
        }
        for (i, f) in self.dead_loads(t)?.into_iter().enumerate() {
            r[i] -= f;
        }
        // TF point moments: pseudo-force m x t / |t|^2 on the tangent DoFs.
        for (k, m) in self.conditions.point_moments.iter().enumerate() {
            if m.node.rot.is_some() {
                continue;
            }
            let s = factor(&m.f, t, || format!("point moment {k}"))?;
            let mm = [s * m.moment[0], s * m.moment[1], s * m.moment[2]];
            let d = m.node.tan;
            let tv = [st.x[d], st.x[d + 1], st.x[d + 2]];
            let t2 = rot::dot(tv, tv);
            let mxt = rot::cross(mm, tv);
            for i in 0..3 {
                r[d + i] -= mxt[i] / t2;
            }
            // d(m x t / |t|^2)/dt = skew(m)/|t|^2 - 2 (m x t) t^T / |t|^4.
            let sk = [
                [0.0, -mm[2], mm[1]],
                [mm[2], 0.0, -mm[0]],
                [-mm[1], mm[0], 0.0],
            ];
            for i in 0..3 {
                for j in 0..3 {
                    let df = sk[i][j] / t2 - 2.0 * mxt[i] * tv[j] / (t2 * t2);
                    trip.push((d + i, d + j, -df));
                }
            }
        }
        if let Some(c) = &self.contact {
            let mut ce = External::zeros(n);
            c.add_to(self, st, &mut ce);
            for (i, f) in ce.force.iter().enumerate() {
                r[i] -= f;
            }
            trip.extend(ce.d_force_d_x.iter().map(|&(i, j, v)| (i, j, -v)));
        }
        if let Some(ext) = ext {
            for (i, f) in ext.force.iter().enumerate() {
                r[i] -= f;
            }
            for &(i, j, v) in &ext.d_force_d_x {
                trip.push((i, j, -v));
            }
            if let Some((_, h)) = dynamic {
                let cv = ga.c_vel(h);
                for &(i, j, v) in &ext.d_force_d_v {
                    trip.push((i, j, -cv * v));
                }
            }
        }
        Ok(Assembly {
            residual: r,
            tangent: trip,
        })
    }

    /// (v, vdot, a) at n+1 of all DoFs from the trial x (translational entries only).
    fn accelerations(
        &self,
        st: &BeamState,
        prev: &BeamState,
        h: f64,
    ) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let ga = self.gen_alpha;
        let n = self.n_dofs();
        let mut v = vec![0.0; n];
        let mut vd = vec![0.0; n];
        let mut a = vec![0.0; n];
        for i in 0..n {
            if self.dof_kind[i] != DofKind::Translation {
                continue;
            }
            let an = (st.x[i] - prev.x[i] - h * prev.v[i] - h * h * (0.5 - ga.beta) * prev.a[i])
                / (ga.beta * h * h);
            a[i] = an;
            v[i] = prev.v[i] + h * ((1.0 - ga.gamma) * prev.a[i] + ga.gamma * an);
            vd[i] = ((1.0 - ga.alpha_m) * an + ga.alpha_m * prev.a[i] - ga.alpha_f * prev.vdot[i])
                / (1.0 - ga.alpha_f);
        }
        (v, vd, a)
    }

    /// Sets prescribed DoFs of `st` to their values at time t (prev: values at the start of the step).
    fn apply_prescribed(&self, st: &mut BeamState, prev_time: f64, t: f64) -> Result<(), BeamError> {
        // Rotation components: collect per slot.
        let mut per_slot: std::collections::BTreeMap<usize, Vec<(usize, &TimeFunction)>> =
            Default::default();
        for p in &self.conditions.prescribed {
            match p {
                Prescribed::Value { dof, base, f } => {
                    st.x[*dof] = base + factor(f, t, || format!("prescribed value of DoF {dof}"))?
                }
                Prescribed::Rotation { slot, comp, f } => {
                    per_slot.entry(*slot).or_default().push((*comp, f))
                }
            }
        }
        for (slot, comps) in per_slot {
            let what = |c: usize| format!("prescribed rotation component {c} of rotation slot {slot}");
            let mut all = [false; 3];
            for (c, _) in &comps {
                all[*c] = true;
            }
            if all.iter().all(|x| *x) {
                let mut psi = [0.0; 3];
                for (c, f) in &comps {
                    psi[*c] = factor(f, t, || what(*c))?;
                }
                st.rot[slot] = rot::qexp(psi);
            } else {
                let mut d = [0.0; 3];
                for (c, f) in &comps {
                    d[*c] = factor(f, t, || what(*c))? - factor(f, prev_time, || what(*c))?;
                }
                st.rot[slot] = rot::qnormalize(rot::qmul(rot::qexp(d), st.rot[slot]));
            }
        }
        for (k, r) in self.conditions.rigid.iter().enumerate() {
            let angle = r.omega.integral(0.0, t).map_err(|source| rigid_error(k, source))?;
            let q = rot::qexp(rot::scalef(r.axis, angle));
            for &b in &r.beams {
                for nd in &self.beams[b].nodes {
                    let p0 = rot::sub(
                        [self.x0[nd.pos], self.x0[nd.pos + 1], self.x0[nd.pos + 2]],
                        r.centre,
                    );
                    let p = rot::add(rot::qrot(q, p0), r.centre);
                    let t0 = [self.x0[nd.tan], self.x0[nd.tan + 1], self.x0[nd.tan + 2]];
                    let tt = rot::qrot(q, t0);
                    for i in 0..3 {
                        st.x[nd.pos + i] = p[i];
                        st.x[nd.tan + i] = tt[i];
                    }
                    if let Some((_, slot)) = nd.rot {
                        st.rot[slot] = q;
                    }
                }
                for e in self.beams[b].elements.clone() {
                    if let ElementKind::Sr(_) = self.elements[e].kind {
                        st.rot[self.elements[e].slots[2]] = q;
                    }
                }
            }
        }
        Ok(())
    }

    /// Exact velocities/accelerations of rigidly rotating DoFs at time t.
    fn apply_rigid_rates(&self, st: &mut BeamState, t: f64) -> Result<(), BeamError> {
        for (k, r) in self.conditions.rigid.iter().enumerate() {
            let w = r.omega.eval(t).map_err(|source| rigid_error(k, source))?;
            let wd = r.omega.derivative(t).map_err(|source| rigid_error(k, source))?;
            let om = rot::scalef(r.axis, w);
            let al = rot::scalef(r.axis, wd);
            for &b in &r.beams {
                for nd in &self.beams[b].nodes {
                    let p = rot::sub([st.x[nd.pos], st.x[nd.pos + 1], st.x[nd.pos + 2]], r.centre);
                    let tt = [st.x[nd.tan], st.x[nd.tan + 1], st.x[nd.tan + 2]];
                    for (base, y) in [(nd.pos, p), (nd.tan, tt)] {
                        let v = rot::cross(om, y);
                        let acc = rot::add(rot::cross(al, y), rot::cross(om, v));
                        st.v[base..base + 3].copy_from_slice(&v);
                        st.vdot[base..base + 3].copy_from_slice(&acc);
                        st.a[base..base + 3].copy_from_slice(&acc);
                    }
                }
            }
        }
        Ok(())
    }

    fn free_norm(&self, r: &[f64]) -> f64 {
        r.iter()
            .zip(&self.free)
            .filter(|(_, f)| f.is_some())
            .map(|(v, _)| v * v)
            .sum::<f64>()
            .sqrt()
    }

    /// Newton solve for the state at time t, starting from `prev`.
    fn newton(
        &self,
        prev: &BeamState,
        t: f64,
        dynamic: Option<f64>,
        hook: &mut ExternalHook<'_>,
    ) -> Result<(BeamState, StepReport), BeamError> {
        let mut report = StepReport::default();
        let st = self.newton_into(prev, t, dynamic, hook, &mut report)?;
        Ok((st, report))
    }

    /// One static Newton solve to pseudo-time t without step halving;
    /// `report` keeps the residual and increment history also on failure.
    pub fn newton_history(
        &mut self,
        t: f64,
        hook: &mut ExternalHook<'_>,
        report: &mut StepReport,
    ) -> Result<(), BeamError> {
        let prev = self.state.clone();
        let mut st = self.newton_into(&prev, t, None, hook, report)?;
        self.reset_gp_states(&mut st);
        st.step = prev.step + 1;
        self.state = st;
        Ok(())
    }

    fn newton_into(
        &self,
        prev: &BeamState,
        t: f64,
        dynamic: Option<f64>,
        hook: &mut ExternalHook<'_>,
        report: &mut StepReport,
    ) -> Result<BeamState, BeamError> {
        let mut st = prev.clone();
        st.time = t;
        self.apply_prescribed(&mut st, prev.time, t)?;
        *report = StepReport {
            time: t,
            ..Default::default()
        };
        let mut r0 = None;
        let mut ext = External::zeros(self.n_dofs());
        // The state before the last update, that update, its residual norm
        // and the step length taken: a residual that grew halves the step.
        let mut last: Option<(BeamState, Vec<f64>, f64, f64)> = None;
        let mut cuts = 0;
        for it in 0..=self.newton.max_iterations {
            ext.force.iter_mut().for_each(|v| *v = 0.0);
            ext.d_force_d_x.clear();
            ext.d_force_d_v.clear();
            if dynamic.is_some() {
                // The hook sees the trial velocities.
                let (v, vd, _) = self.accelerations(&st, prev, dynamic.unwrap_or(1.0));
                for i in 0..self.n_dofs() {
                    if self.dof_kind[i] == DofKind::Translation {
                        st.v[i] = v[i];
                        st.vdot[i] = vd[i];
                    }
                }
            }
            hook(self, &st, &mut ext);
            let asm = self.assemble(&st, t, dynamic.map(|h| (prev, h)), Some(&ext))?;
            let rn = self.free_norm(&asm.residual);
            if let Some((base, delta, rb, alpha)) = &mut last {
                // Backtracking on the residual norm: penalty contact
                // switching on and off between iterations otherwise cycles.
                if !(rn < *rb)
                    && cuts < self.newton.max_line_search_cuts
                    && it < self.newton.max_iterations
                {
                    *alpha *= 0.5;
                    st = base.clone();
                    self.update(&mut st, delta, *alpha);
                    report.line_search_cuts += 1;
                    cuts += 1;
                    continue;
                }
            }
            if !rn.is_finite() {
                return Err(BeamError::NotConverged {
                    time: t,
                    iterations: it,
                    residual: rn,
                    history: report.residuals.clone(),
                });
            }
            report.residuals.push(rn);
            let r0v = *r0.get_or_insert(rn);
            if rn <= self.newton.residual_tol * r0v || rn == 0.0 {
                report.iterations = it;
                return Ok(st);
            }
            if it == self.newton.max_iterations {
                break;
            }
            let delta = self.solve(&asm)?;
            let base = st.clone();
            let dmax = self.update(&mut st, &delta, 1.0);
            report.increments.push(dmax);
            if dmax <= self.newton.increment_tol {
                report.iterations = it + 1;
                return Ok(st);
            }
            cuts = 0;
            last = Some((base, delta, rn, 1.0));
        }
        Err(BeamError::NotConverged {
            time: t,
            iterations: self.newton.max_iterations,
            residual: *report.residuals.last().unwrap_or(&f64::NAN),
            history: report.residuals.clone(),
        })
    }

    /// Adds `alpha` times the Newton increment to `st` (rotations by the
    /// exponential map); returns the max increment (translations / model
    /// size, rotations in rad).
    fn update(&self, st: &mut BeamState, delta: &[f64], alpha: f64) -> f64 {
        let mut dmax: f64 = 0.0;
        let mut spins: std::collections::BTreeMap<usize, [f64; 3]> = Default::default();
        for (i, d) in delta.iter().enumerate() {
            let d = alpha * d;
            match self.dof_kind[i] {
                DofKind::Translation => {
                    st.x[i] += d;
                    dmax = dmax.max(d.abs() / self.size);
                }
                DofKind::Rotation { slot, comp } => {
                    spins.entry(slot).or_insert([0.0; 3])[comp] = d;
                    dmax = dmax.max(d.abs());
                }
            }
        }
        for (slot, w) in spins {
            st.rot[slot] = rot::qnormalize(rot::qmul(rot::qexp(w), st.rot[slot]));
        }
        dmax
    }

    /// Solves K_ff delta_f = -R_f (prescribed entries of delta are zero).
    fn solve(&self, asm: &Assembly) -> Result<Vec<f64>, BeamError> {
        let nf = self.n_free;
        let free = &self.free;
        let entries = asm
            .tangent
            .iter()
            .filter_map(move |&(i, j, v)| match (free[i], free[j]) {
                (Some(a), Some(b)) => Some((a, b, v)),
                _ => None,
            });
        let mut rhs = vec![0.0; nf];
        for (i, f) in self.free.iter().enumerate() {
            if let Some(k) = f {
                rhs[*k] = -asm.residual[i];
            }
        }
        let x = solve_by_components(nf, entries, &rhs)?;
        let mut delta = vec![0.0; self.n_dofs()];
        for (i, f) in self.free.iter().enumerate() {
            if let Some(k) = f {
                delta[i] = x[*k];
            }
        }
        Ok(delta)
    }

    /// One static (inertia-free) solve for the loads at pseudo-time t.
    pub fn solve_static(&mut self, t: f64) -> Result<StepReport, BeamError> {
        self.solve_static_with(t, &mut |_, _, _| {})
    }

    /// Static solve with an external contribution hook.
    pub fn solve_static_with(
        &mut self,
        t: f64,
        hook: &mut ExternalHook<'_>,
    ) -> Result<StepReport, BeamError> {
        let prev = self.state.clone();
        let mut reports = StepReport {
            time: t,
            ..Default::default()
        };
        // Halve the step on failure.
        let mut cur = prev.clone();
        let mut target = t;
        let mut halvings = 0;
        loop {
            match self.newton(&cur, target, None, hook) {
                Ok((mut st, rep)) => {
                    reports.iterations += rep.iterations;
                    reports.residuals = rep.residuals;
                    reports.increments = rep.increments;
                    reports.line_search_cuts += rep.line_search_cuts;
                    st.step = cur.step;
                    self.reset_gp_states(&mut st);
                    cur = st;
                    if target >= t {
                        break;
                    }
                    target = t;
                }
                Err(e @ BeamError::TimeFunction { .. }) => return Err(e),
                Err(e) => {
                    halvings += 1;
                    if halvings > self.newton.max_halvings {
                        return Err(e);
                    }
                    target = 0.5 * (cur.time + target);
                }
            }
        }
        cur.step = prev.step + 1;
        self.state = cur;
        Ok(reports)
    }

    /// Static analysis in `steps` equal load steps from the current time to `t_end`.
    pub fn run_static(&mut self, steps: usize, t_end: f64) -> Result<Vec<StepReport>, BeamError> {
        let t0 = self.state.time;
        (1..=steps)
            .map(|k| self.solve_static(t0 + (t_end - t0) * k as f64 / steps as f64))
            .collect()
    }

    /// Consistent initial accelerations: M vdot = f_ext - f_int on the free
    /// centreline DoFs (rotational accelerations start at zero).
    pub fn initialize_accelerations(&mut self) -> Result<(), BeamError> {
        let t = self.state.time;
        let asm = self.assemble(&self.state, t, None, None)?;
        let mut trip: Vec<(usize, usize, f64)> = Vec::new();
        for e in &self.elements {
            for i in 0..12 {
                for j in 0..12 {
                    trip.push((e.dofs[i], e.dofs[j], e.mass[(i, j)]));
                }
            }
        }
        // Rotation DoFs and prescribed DoFs get an identity row.
        let n = self.n_dofs();
        for i in 0..n {
            if self.dof_kind[i] != DofKind::Translation {
                trip.push((i, i, 1.0));
            }
        }
        let m_asm = Assembly {
            residual: asm
                .residual
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    if self.dof_kind[i] == DofKind::Translation {
                        *r
                    } else {
                        0.0
                    }
                })
                .collect(),
            tangent: trip,
        };
        let acc = self.solve(&m_asm)?;
        for i in 0..n {
            if self.dof_kind[i] == DofKind::Translation && self.is_free(i) {
                self.state.vdot[i] = acc[i];
                self.state.a[i] = acc[i];
            }
        }
        let mut st = self.state.clone();
        self.apply_rigid_rates(&mut st, t)?;
        self.state = st;
        Ok(())
    }

    /// Holds every DoF at its current value from now on: the conditions
    /// become prescribed values (each translational DoF at its value, each
    /// rotation slot at its rotation), velocities and accelerations are
    /// zeroed, and contact is switched off. Every later step is then a
    /// kinematic update that leaves the state as it is
    /// ([`step_prescribed`](Self::step_prescribed)).
    pub fn hold(&mut self) {
        let zero = TimeFunction::constant(0.0);
        let mut c = Conditions::default();
        let mut psi: std::collections::HashMap<usize, [f64; 3]> = Default::default();
        for (i, k) in self.dof_kind.iter().enumerate() {
            match *k {
                DofKind::Translation => c.prescribed.push(Prescribed::Value {
                    dof: i,
                    base: self.state.x[i],
                    f: zero.clone(),
                }),
                DofKind::Rotation { slot, comp } => {
                    let v = *psi.entry(slot).or_insert_with(|| rot::qlog(self.state.rot[slot]));
                    c.prescribed.push(Prescribed::Rotation {
                        slot,
                        comp,
                        f: TimeFunction::constant(v[comp]),
                    });
                }
            }
        }
        let st = &mut self.state;
        for v in [&mut st.v, &mut st.vdot, &mut st.a] {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
        for g in &mut st.gp {
            g.w = [0.0; 3];
            g.wdot = [0.0; 3];
            g.a = [0.0; 3];
        }
        self.contact = None;
        self.set_conditions(c);
    }

    /// Whether every DoF is prescribed (Dirichlet data or rigid motion), so
    /// that a step needs no assembly and no Newton solve.
    pub fn is_fully_prescribed(&self) -> bool {
        self.n_free == 0
    }

    /// One generalized-alpha step of size h of a fully prescribed system as a
    /// kinematic update: the same state as [`step`](Self::step) (prescribed
    /// values, generalized-alpha rates of translations, rigid-motion rates)
    /// without assembling or solving. Returns false and does nothing when
    /// some DoF is free; on an error the state is unchanged.
    pub fn step_prescribed(&mut self, h: f64) -> Result<bool, BeamError> {
        if self.n_free != 0 {
            return Ok(false);
        }
        let prev = self.state.clone();
        let t = prev.time + h;
        let mut st = prev.clone();
        st.time = t;
        self.apply_prescribed(&mut st, prev.time, t)?;
        self.finish_step(&prev, st, h, t)?;
        Ok(true)
    }

    /// Completes a step from `prev` to the converged positions `st` at
    /// time t: generalized-alpha rates, rotational state at the inertia
    /// points, rigid-motion rates; `st` becomes the current state.
    fn finish_step(&mut self, prev: &BeamState, st: BeamState, h: f64, t: f64) -> Result<(), BeamError> {
        self.state = self.finished(prev, st, h, t)?;
        Ok(())
    }

    /// The state [`finish_step`](Self::finish_step) makes current.
    fn finished(&self, prev: &BeamState, mut st: BeamState, h: f64, t: f64) -> Result<BeamState, BeamError> {
        let (v, vd, a) = self.accelerations(&st, prev, h);
        for i in 0..self.n_dofs() {
            if self.dof_kind[i] == DofKind::Translation {
                st.v[i] = v[i];
                st.vdot[i] = vd[i];
                st.a[i] = a[i];
            }
        }
        let lie = self.gen_alpha.lie(h);
        for e in &self.elements {
            if let ElementKind::Sr(el) = &e.kind {
                let q = self.element_triads(e, el, &st);
                el.advance_rotational_state(
                    &q,
                    &lie,
                    &mut st.gp[e.gp_offset..e.gp_offset + el.n_inertia_points()],
                );
            }
        }
        self.apply_rigid_rates(&mut st, t)?;
        st.step = prev.step + 1;
        Ok(st)
    }

    /// One generalized-alpha step of size h.
    pub fn step(&mut self, h: f64) -> Result<StepReport, BeamError> {
        self.step_with(h, &mut |_, _, _| {})
    }

    /// One generalized-alpha step with an external contribution hook. A
    /// step whose Newton solve fails is taken as two half steps, each
    /// split again on failure, at most `newton.max_halvings` levels deep:
    /// some events are much faster than the step (a fibre slipping off a
    /// post's tip releases the post, which springs back within a fraction
    /// of it), and Newton from the start of the step does not reach a
    /// solution that far away. On failure the state is unchanged.
    pub fn step_with(
        &mut self,
        h: f64,
        hook: &mut ExternalHook<'_>,
    ) -> Result<StepReport, BeamError> {
        let prev = self.state.clone();
        let t = prev.time + h;
        let mut report = StepReport {
            time: t,
            ..Default::default()
        };
        let mut st = self.substeps(&prev, t, 0, hook, &mut report)?;
        st.step = prev.step + 1;
        self.state = st;
        Ok(report)
    }

    /// The converged state at time t from `prev`: one Newton solve, or,
    /// when it fails and `depth < max_halvings`, two half steps.
    fn substeps(
        &self,
        prev: &BeamState,
        t: f64,
        depth: usize,
        hook: &mut ExternalHook<'_>,
        report: &mut StepReport,
    ) -> Result<BeamState, BeamError> {
        let h = t - prev.time;
        match self.newton(prev, t, Some(h), hook) {
            Ok((st, rep)) => {
                report.iterations += rep.iterations;
                report.residuals = rep.residuals;
                report.increments = rep.increments;
                report.line_search_cuts += rep.line_search_cuts;
                self.finished(prev, st, h, t)
            }
            Err(e @ BeamError::TimeFunction { .. }) => Err(e),
            Err(_) if depth < self.newton.max_halvings => {
                report.halvings += 1;
                let mid = self.substeps(prev, prev.time + 0.5 * h, depth + 1, hook, report)?;
                self.substeps(&mid, t, depth + 1, hook, report)
            }
            Err(e) => Err(e),
        }
    }
}

impl ContactBeams for BeamSystem {
    type State = BeamState;
    fn n_beams(&self) -> usize {
        self.beams.len()
    }
    fn beam_elements(&self, b: usize) -> std::ops::Range<usize> {
        self.beams[b].elements.clone()
    }
    fn element_beam(&self, e: usize) -> usize {
        self.elements[e].beam
    }
    fn element_reference(&self, e: usize) -> &HermiteElement {
        self.elements[e].reference()
    }
    fn element_hermite(&self, e: usize, st: &BeamState) -> HermiteElement {
        BeamSystem::element_hermite(self, e, st)
    }
    fn element_centreline_dofs(&self, e: usize) -> [usize; 12] {
        BeamSystem::element_centreline_dofs(self, e)
    }
}

/// The DoF numbering while a system is built: the kinds and reference
/// values of the DoFs so far, and the rotation slots and SR inertia points
/// allocated.
#[derive(Default)]
struct Numbering {
    dof_kind: Vec<DofKind>,
    x0: Vec<f64>,
    n_slots: usize,
    n_gp: usize,
}

impl Numbering {
    /// Three DoFs of `kind` (components 0, 1, 2) with reference values
    /// `vals`; returns the first.
    fn alloc(&mut self, kind: DofKind, vals: [f64; 3]) -> usize {
        let first = self.dof_kind.len();
        for c in 0..3 {
            self.dof_kind.push(match kind {
                DofKind::Translation => DofKind::Translation,
                DofKind::Rotation { slot, .. } => DofKind::Rotation { slot, comp: c },
            });
            self.x0.push(vals[c]);
        }
        first
    }

    /// A new rotation slot.
    fn slot(&mut self) -> usize {
        self.n_slots += 1;
        self.n_slots - 1
    }
}

/// The DoFs of node `here` of `spec`: new ones, or those of an earlier
/// node it is jointed to (position; tangent for a C1 joint; rotation for a
/// rigid one), after checking that the joined nodes coincide.
fn number_node(spec: &BeamSpec, here: NodeRef, joints: &[Joint], beams: &[BeamInfo], num: &mut Numbering) -> Result<NodeDofs, BeamError> {
    let (n, (p, t)) = (here.node, &spec.nodes[here.node]);
    let sr = spec.element == ElementType::SimoReissner;
    // The node allocated later borrows the DoFs of the earlier one.
    let earlier = |a: NodeRef, b: NodeRef| (a.beam, a.node) < (b.beam, b.node);
    let joint = joints.iter().find_map(|j| {
        let (src, dst) = if earlier(j.a, j.b) {
            (j.a, j.b)
        } else {
            (j.b, j.a)
        };
        (dst == here).then_some(Joint {
            a: src,
            b: dst,
            kind: j.kind,
        })
    });
    let other = joint.map(|j| {
        let src = &beams[j.a.beam].nodes;
        (j.kind, src.get(j.a.node).copied())
    });
    let shared = match other {
        Some((kind, Some(src))) => Some((kind, src)),
        Some((_, None)) => {
            return Err(BeamError::config(
                &spec.name,
                "joint refers to a node that does not exist",
            ))
        }
        None => None,
    };
    if let Some((_, src)) = shared {
        let d: f64 = (0..3)
            .map(|i| (num.x0[src.pos + i] - p[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        if d > 1e-9 * (1.0 + p.iter().map(|v| v.abs()).fold(0.0, f64::max)) {
            return Err(BeamError::config(
                &spec.name,
                format!("joint at node {n}: the joined nodes are {d:e} apart"),
            ));
        }
    }
    let pos = match shared {
        Some((_, src)) => src.pos,
        None => num.alloc(DofKind::Translation, *p),
    };
    let tan = match shared {
        Some((JointKind::PositionTangent, src)) => src.tan,
        _ => num.alloc(DofKind::Translation, *t),
    };
    let rot = if sr {
        match shared {
            Some((JointKind::Rigid, src)) if src.rot.is_some() => src.rot,
            Some((JointKind::Rigid, _)) => {
                return Err(BeamError::config(
                    &spec.name,
                    "a rigid joint needs Simo-Reissner beams on both sides",
                ))
            }
            _ => {
                let slot = num.slot();
                Some((num.alloc(DofKind::Rotation { slot, comp: 0 }, [0.0; 3]), slot))
            }
        }
    } else {
        None
    };
    Ok(NodeDofs { pos, tan, rot })
}

/// The initial triads of an SR beam (given or by default), `None` for TF.
fn initial_triads(spec: &BeamSpec) -> Result<Option<Triads>, BeamError> {
    let sr = spec.element == ElementType::SimoReissner;
    let n_el = spec.nodes.len() - 1;
    Ok(if sr {
        Some(match &spec.triads {
            Some((tn, tm)) if tn.len() == n_el + 1 && tm.len() == n_el => {
                (tn.clone(), tm.clone())
            }
            Some(_) => {
                return Err(BeamError::config(
                    &spec.name,
                    "triads: expected one per node and one per element midpoint",
                ))
            }
            None => default_triads(&spec.nodes),
        })
    } else {
        None
    })
}

/// Element `e` of beam `b` on the numbered `nodes`: its reference
/// geometry, DoFs (12 centreline, then 9 rotation for SR with a new
/// midpoint slot), mass matrix and formulation.
fn build_element(spec: &BeamSpec, b: usize, e: usize, nodes: &[NodeDofs], triads: Option<&Triads>, num: &mut Numbering) -> Result<BeamElement, BeamError> {
    let (p1, t1) = spec.nodes[e];
    let (p2, t2) = spec.nodes[e + 1];
    let l = centreline::reference_length(p1, t1, p2, t2);
    if l.is_nan() || l <= 0.0 || l.is_infinite() {
        return Err(BeamError::config(
            &spec.name,
            format!("element {e} has zero length"),
        ));
    }
    let v = |a: [f64; 3]| nalgebra::Vector3::new(a[0], a[1], a[2]);
    let reference = HermiteElement {
        d1: v(p1),
        t1: v(t1),
        d2: v(p2),
        t2: v(t2),
        length: l,
    };
    let (na, nb) = (nodes[e], nodes[e + 1]);
    let mut dofs: Vec<usize> = Vec::with_capacity(SR_DOFS);
    for nd in [na, nb] {
        for c in 0..3 {
            dofs.push(nd.pos + c);
        }
        for c in 0..3 {
            dofs.push(nd.tan + c);
        }
    }
    let mass = centreline::mass_matrix(&reference, spec.props.rho_a);
    let p = spec.props;
    let (kind, slots, gp_offset) = if let Some((tn, tm)) = triads {
        let mid_slot = num.slot();
        let mid_dof = num.alloc(DofKind::Rotation { slot: mid_slot, comp: 0 }, [0.0; 3]);
        let (ra, rb) = (na.rot.expect("SR node"), nb.rot.expect("SR node"));
        for first in [ra.0, rb.0, mid_dof] {
            for c in 0..3 {
                dofs.push(first + c);
            }
        }
        let section = SrSection {
            c_f: [p.ea, p.ga[0], p.ga[1]],
            c_m: [p.git, p.ei[0], p.ei[1]],
            c_rho: p.rho_i,
        };
        let el = SrElement::new(reference, section, [tn[e], tn[e + 1], tm[e]]);
        let off = num.n_gp;
        num.n_gp += el.n_inertia_points();
        (ElementKind::Sr(el), [ra.1, rb.1, mid_slot], off)
    } else {
        (
            ElementKind::Tf(TfElement::new(
                reference,
                TfStiffness {
                    ea: p.ea,
                    ei: p.ei[0],
                },
            )),
            [usize::MAX; 3],
            0,
        )
    };
    Ok(BeamElement {
        beam: b,
        kind,
        dofs,
        slots,
        mass,
        gp_offset,
    })
}

/// The largest extent of the reference node positions (the scale of
/// translational increments).
fn model_size(beams: &[BeamInfo], x0: &[f64]) -> f64 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for b in beams {
        for nd in &b.nodes {
            for i in 0..3 {
                lo[i] = lo[i].min(x0[nd.pos + i]);
                hi[i] = hi[i].max(x0[nd.pos + i]);
            }
        }
    }
    (0..3)
        .map(|i| hi[i] - lo[i])
        .fold(0.0, f64::max)
        .max(1e-300)
}

/// The stress-free state at rest: reference translations, identity rotations.
fn initial_state(dof_kind: &[DofKind], x0: &[f64], n_slots: usize, n_gp: usize) -> BeamState {
    let n = dof_kind.len();
    BeamState {
        time: 0.0,
        step: 0,
        x: x0
            .iter()
            .zip(dof_kind)
            .map(|(v, k)| if *k == DofKind::Translation { *v } else { 0.0 })
            .collect(),
        v: vec![0.0; n],
        vdot: vec![0.0; n],
        a: vec![0.0; n],
        rot: vec![[1.0, 0.0, 0.0, 0.0]; n_slots],
        gp: vec![
            GpRotState {
                q: [1.0, 0.0, 0.0, 0.0],
                w: [0.0; 3],
                wdot: [0.0; 3],
                a: [0.0; 3]
            };
            n_gp
        ],
    }
}

/// The value of a load or motion factor at t; `what` names what it drives.
fn factor(f: &TimeFunction, t: f64, what: impl FnOnce() -> String) -> Result<f64, BeamError> {
    f.eval(t).map_err(|source| BeamError::TimeFunction { what: what(), source })
}

/// The error of rigid rotation `k`'s angular velocity.
fn rigid_error(k: usize, source: crate::function::TimeFunctionError) -> BeamError {
    BeamError::TimeFunction { what: format!("angular velocity of rigid rotation {k}"), source }
}

/// Default SR triads: the smallest rotation from e1 to the nodal tangent at
/// the first node, transported along the beam by the smallest rotations
/// between successive tangents; midpoints halfway (geodesically) between the
/// element's end triads, aligned with the Hermite tangent at xi = 0.
pub fn default_triads(nodes: &[([f64; 3], [f64; 3])]) -> Triads {
    let mut tn = vec![rot::triad_from_tangent(nodes[0].1, None)];
    for k in 1..nodes.len() {
        let a = normalize(nodes[k - 1].1);
        let b = normalize(nodes[k].1);
        tn.push(rot::qnormalize(rot::qmul(
            rot::quat_between(a, b),
            tn[k - 1],
        )));
    }
    let mut tm = Vec::with_capacity(nodes.len() - 1);
    for k in 0..nodes.len() - 1 {
        let (p1, t1) = nodes[k];
        let (p2, t2) = nodes[k + 1];
        let rel = rot::qlog(rot::qmul(rot::qconj(tn[k]), tn[k + 1]));
        let mid = rot::qmul(tn[k], rot::qexp(rot::scalef(rel, 0.5)));
        let l = centreline::reference_length(p1, t1, p2, t2);
        let v = |a: [f64; 3]| nalgebra::Vector3::new(a[0], a[1], a[2]);
        let he = HermiteElement {
            d1: v(p1),
            t1: v(t1),
            d2: v(p2),
            t2: v(t2),
            length: l,
        };
        let tmid: [f64; 3] = he.dr(0.0).normalize().into();
        let g1 = rot::qrot(mid, [1.0, 0.0, 0.0]);
        tm.push(rot::qnormalize(rot::qmul(rot::quat_between(g1, tmid), mid)));
    }
    (tn, tm)
}

fn normalize(a: [f64; 3]) -> [f64; 3] {
    let n = rot::dot(a, a).sqrt();
    [a[0] / n, a[1] / n, a[2] / n]
}

/// Components of at most this many unknowns are solved by a dense LU.
const DENSE_COMPONENT: usize = 96;

/// The connected components of the graph of a matrix's entries (rows and
/// columns the same unknowns): per unknown its component, components
/// numbered in the order of their smallest unknown, and their count.
fn components(n: usize, entries: impl Iterator<Item = (usize, usize, f64)>) -> (Vec<usize>, usize) {
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for (i, j, _) in entries {
        let (a, b) = (root(&mut parent, i), root(&mut parent, j));
        if a != b {
            // The smaller index stays the root.
            parent[a.max(b)] = a.min(b);
        }
    }
    let mut id = vec![usize::MAX; n];
    let mut count = 0;
    for i in 0..n {
        let r = root(&mut parent, i);
        if id[r] == usize::MAX {
            id[r] = count;
            count += 1;
        }
        id[i] = id[r];
    }
    (id, count)
}

/// Solves an n x n system given by its entries (duplicates summed) one
/// connected component at a time: beams that share no DoF and no tangent
/// entry (no joint, no contact between them) are independent systems.
/// One component (a single beam, or beams joined or in contact) is solved
/// by [`solve_sparse`] exactly as the whole system was before; several are
/// solved in parallel, each by a dense LU up to [`DENSE_COMPONENT`]
/// unknowns and by [`solve_sparse`] above, so a suspension of N fibres
/// costs N small factorisations instead of one of size N (and its entries
/// are held once, bucketed by component, not as a global triplet list).
pub fn solve_by_components<I>(n: usize, entries: I, rhs: &[f64]) -> Result<Vec<f64>, BeamError>
where
    I: Iterator<Item = (usize, usize, f64)> + Clone,
{
    use rayon::prelude::*;
    let (id, count) = components(n, entries.clone());
    if count <= 1 {
        let trip: Vec<Triplet<usize, usize, f64>> = entries.map(|(i, j, v)| Triplet::new(i, j, v)).collect();
        return solve_sparse(n, &trip, rhs);
    }
    // Unknowns of each component in increasing order, their local index,
    // and the entries bucketed by component (counting sort: one flat array).
    let mut start = vec![0usize; count + 1];
    let mut local = vec![0u32; n];
    for i in 0..n {
        local[i] = start[id[i] + 1] as u32;
        start[id[i] + 1] += 1;
    }
    for c in 0..count {
        start[c + 1] += start[c];
    }
    let mut members = vec![0usize; n];
    let mut fill = start.clone();
    for i in 0..n {
        members[fill[id[i]]] = i;
        fill[id[i]] += 1;
    }
    let mut estart = vec![0usize; count + 1];
    for (i, _, _) in entries.clone() {
        estart[id[i] + 1] += 1;
    }
    for c in 0..count {
        estart[c + 1] += estart[c];
    }
    let mut flat = vec![(0u32, 0u32, 0.0f64); estart[count]];
    let mut efill = estart.clone();
    for (i, j, v) in entries {
        let c = id[i];
        flat[efill[c]] = (local[i], local[j], v);
        efill[c] += 1;
    }
    let solved: Vec<Vec<f64>> = (0..count)
        .into_par_iter()
        .with_min_len(16)
        .map(|c| {
            let m = &members[start[c]..start[c + 1]];
            let e = &flat[estart[c]..estart[c + 1]];
            let b: Vec<f64> = m.iter().map(|&i| rhs[i]).collect();
            if m.len() > DENSE_COMPONENT {
                let trip: Vec<Triplet<usize, usize, f64>> =
                    e.iter().map(|&(i, j, v)| Triplet::new(i as usize, j as usize, v)).collect();
                return solve_sparse(m.len(), &trip, &b);
            }
            let mut a = nalgebra::DMatrix::<f64>::zeros(m.len(), m.len());
            for &(i, j, v) in e {
                a[(i as usize, j as usize)] += v;
            }
            match a.lu().solve(&nalgebra::DVector::from_vec(b)) {
                Some(x) if x.iter().all(|v| v.is_finite()) => Ok(x.as_slice().to_vec()),
                _ => Err(BeamError::LinearSolver(
                    "singular tangent (no solution); are rigid-body modes constrained?".into(),
                )),
            }
        })
        .collect::<Result<_, _>>()?;
    let mut out = vec![0.0; n];
    for (c, x) in solved.iter().enumerate() {
        for (&i, v) in members[start[c]..start[c + 1]].iter().zip(x) {
            out[i] = *v;
        }
    }
    Ok(out)
}

/// Sparse LU solve of an n x n system given as triplets (duplicates summed).
pub fn solve_sparse(
    n: usize,
    trip: &[Triplet<usize, usize, f64>],
    rhs: &[f64],
) -> Result<Vec<f64>, BeamError> {
    if n == 0 {
        return Ok(vec![]);
    }
    let a = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, trip)
        .map_err(|e| BeamError::LinearSolver(format!("{e:?}")))?;
    let lu = a
        .sp_lu()
        .map_err(|e| BeamError::LinearSolver(format!("{e:?}")))?;
    let b = Col::from_fn(n, |i| rhs[i]);
    let x = lu.solve(&b);
    let out: Vec<f64> = (0..n).map(|i| x[i]).collect();
    if out.iter().any(|v| !v.is_finite()) {
        return Err(BeamError::LinearSolver(
            "singular tangent (non-finite solution); are rigid-body modes constrained?".into(),
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::beam::cases::*;

    /// A TF beam with a tip moment and an SR beam, both clamped, displaced
    /// away from equilibrium, in a dynamic step with an external spring-damper.
    fn mixed_system() -> (BeamSystem, BeamState, BeamState, f64) {
        let p = SectionProps {
            ea: 50.0,
            ga: [30.0, 20.0],
            git: 2.0,
            ei: [3.0, 4.0],
            rho_a: 1.5,
            rho_i: [0.3, 0.1, 0.2],
        };
        let a = BeamSpec {
            name: "tf".into(),
            element: ElementType::TorsionFree,
            props: p,
            nodes: line_nodes([0.0; 3], [1.0, 0.0, 0.0], 2),
            triads: None,
        };
        let b = BeamSpec {
            name: "sr".into(),
            element: ElementType::SimoReissner,
            props: p,
            nodes: line_nodes([0.0, 1.0, 0.0], [0.0, 1.0, 1.0], 2),
            triads: None,
        };
        let mut sys = BeamSystem::new(&[a, b], &[]).unwrap();
        let mut pres = clamp(&sys, NodeRef { beam: 0, node: 0 }, false);
        pres.extend(clamp(&sys, NodeRef { beam: 1, node: 0 }, false));
        let c = Conditions {
            prescribed: pres,
            point_moments: vec![PointMoment {
                node: sys.beams[0].nodes[2],
                moment: [0.2, -0.5, 0.7],
                f: TimeFunction::constant(1.0),
            }],
            point_forces: vec![PointForce {
                node: sys.beams[1].nodes[2],
                force: [0.3, 0.1, 0.0],
                f: TimeFunction::constant(1.0),
            }],
            ..Default::default()
        };
        sys.set_conditions(c);
        sys.gen_alpha = GenAlpha::new(0.6);
        let mut prev = sys.state().clone();
        for (i, v) in prev.v.iter_mut().enumerate() {
            if sys.is_free(i) && sys.dof_kind[i] == DofKind::Translation {
                *v = 0.1 * ((i as f64) * 0.7).sin();
                prev.a[i] = 0.2 * ((i as f64) * 1.3).cos();
                prev.vdot[i] = 0.3 * ((i as f64) * 0.4).sin();
            }
        }
        for (k, g) in prev.gp.iter_mut().enumerate() {
            g.w = [0.1 * k as f64, -0.2, 0.05];
            g.a = [0.0, 0.1, -0.1];
        }
        let mut st = prev.clone();
        for (i, x) in st.x.iter_mut().enumerate() {
            if sys.is_free(i) && sys.dof_kind[i] == DofKind::Translation {
                *x += 0.05 * ((i as f64) * 2.1).cos();
            }
        }
        for (s, q) in st.rot.iter_mut().enumerate() {
            *q = rot::qmul(rot::qexp([0.1 * s as f64, 0.05, -0.08]), *q);
        }
        (sys, prev, st, 0.1)
    }

    fn external(sys: &BeamSystem, st: &BeamState, prev: &BeamState, h: f64) -> External {
        let (v, _, _) = sys.accelerations(st, prev, h);
        let mut e = External::zeros(sys.n_dofs());
        let d = sys.beams[1].nodes[1].pos;
        for i in 0..3 {
            e.force[d + i] = -2.0 * (st.x[d + i] - sys.x0[d + i]) - 0.5 * v[d + i];
            e.d_force_d_x.push((d + i, d + i, -2.0));
            e.d_force_d_v.push((d + i, d + i, -0.5));
        }
        e
    }

    #[test]
    fn system_tangent_matches_finite_differences() {
        let (sys, prev, st, h) = mixed_system();
        let t = 0.3;
        let ext = external(&sys, &st, &prev, h);
        let asm = sys.assemble(&st, t, Some((&prev, h)), Some(&ext)).unwrap();
        let n = sys.n_dofs();
        let mut k = vec![0.0; n * n];
        for &(i, j, v) in &asm.tangent {
            k[i * n + j] += v;
        }
        let eps = 1e-6;
        let perturbed = |j: usize, e: f64| {
            let mut s = st.clone();
            match sys.dof_kind[j] {
                DofKind::Translation => s.x[j] += e,
                DofKind::Rotation { slot, comp } => {
                    let mut w = [0.0; 3];
                    w[comp] = e;
                    s.rot[slot] = rot::qmul(rot::qexp(w), s.rot[slot]);
                }
            }
            let ext = external(&sys, &s, &prev, h);
            sys.assemble(&s, t, Some((&prev, h)), Some(&ext)).unwrap().residual
        };
        let scale = k.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for j in (0..n).filter(|&j| sys.is_free(j)) {
            let (rp, rm) = (perturbed(j, eps), perturbed(j, -eps));
            for i in (0..n).filter(|&i| sys.is_free(i)) {
                let fd = (rp[i] - rm[i]) / (2.0 * eps);
                assert!(
                    (fd - k[i * n + j]).abs() < 1e-6 * scale,
                    "K[{i},{j}] = {} vs fd {fd}",
                    k[i * n + j]
                );
            }
        }
    }

    #[test]
    fn independent_blocks_solve_as_the_whole_system() {
        // Two decoupled 2x2 blocks and a 1x1, given out of order: the same
        // solution as one sparse LU, to round-off.
        let e = [
            (0, 0, 4.0), (3, 3, 2.0), (0, 2, 1.0), (2, 0, 1.0), (2, 2, 3.0),
            (1, 1, 5.0), (3, 4, -1.0), (4, 3, -1.0), (4, 4, 6.0), (0, 0, 1.0),
        ];
        let trip: Vec<_> = e.iter().map(|&(i, j, v)| Triplet::new(i, j, v)).collect();
        let rhs = [1.0, 2.0, 3.0, 4.0, 5.0];
        let (id, count) = components(5, e.iter().copied());
        assert_eq!((id, count), (vec![0, 1, 0, 2, 2], 3));
        let a = solve_by_components(5, e.iter().copied(), &rhs).unwrap();
        let b = solve_sparse(5, &trip, &rhs).unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-14, "{a:?} {b:?}");
        }
        let singular = [(0, 0, 1.0), (1, 1, 0.0)];
        assert!(solve_by_components(2, singular.iter().copied(), &[1.0, 1.0]).is_err());
    }

    #[test]
    fn saved_state_reproduces_a_step() {
        let (mut sys, _, _, _) = mixed_system();
        sys.initialize_accelerations().unwrap();
        let saved = sys.state().clone();
        sys.step(0.05).unwrap();
        let first = sys.state().clone();
        sys.set_state(saved);
        sys.step(0.05).unwrap();
        assert_eq!(&first, sys.state());
    }

    /// A dynamic step whose Newton solve fails is taken as two half steps:
    /// the same state as two explicit half steps, one step on the counter;
    /// with halving off the step fails and leaves the state alone.
    #[test]
    fn failed_dynamic_step_is_taken_as_two_half_steps() {
        let (mut sys, _, _, _) = mixed_system();
        // Loads large enough for a geometrically nonlinear step.
        let mut c = sys.conditions.clone();
        for f in &mut c.point_forces {
            f.force = f.force.map(|x| 5.0 * x);
        }
        for m in &mut c.point_moments {
            m.moment = m.moment.map(|x| 5.0 * x);
        }
        sys.set_conditions(c);
        sys.initialize_accelerations().unwrap();
        let h = 0.05;
        let saved = sys.state().clone();
        let mut halves = sys.clone();
        let its: Vec<usize> = (0..2)
            .map(|_| halves.step(0.5 * h).unwrap().iterations)
            .collect();
        let whole = sys.clone().step(h).unwrap();
        let max_half = *its.iter().max().unwrap();
        println!("whole step {} iterations, halves {its:?}", whole.iterations);
        assert!(whole.iterations > max_half && whole.halvings == 0);
        // Too few iterations for the whole step, enough for each half.
        sys.newton.max_iterations = max_half;
        let rep = sys.step(h).unwrap();
        assert_eq!(rep.halvings, 1);
        assert_eq!(rep.iterations, its.iter().sum::<usize>());
        assert_eq!(sys.state().step, saved.step + 1);
        let scale = halves.state().x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (a, b) in sys.state().x.iter().zip(&halves.state().x) {
            assert!((a - b).abs() <= 1e-12 * scale, "{a} vs {b}");
        }
        sys.set_state(saved.clone());
        sys.newton.max_halvings = 0;
        assert!(matches!(sys.step(h), Err(BeamError::NotConverged { .. })));
        assert_eq!(sys.state(), &saved);
    }

    #[test]
    fn rigid_rotation_is_followed_exactly() {
        let p = props(1e3, 1.0, 1.0);
        let spec = BeamSpec {
            name: "blade".into(),
            element: ElementType::SimoReissner,
            props: p,
            nodes: line_nodes([0.5, 0.0, 0.0], [1.5, 0.0, 0.0], 3),
            triads: None,
        };
        let mut sys = BeamSystem::new(&[spec], &[]).unwrap();
        let omega = TimeFunction::Polynomial(vec![(2.0, 0.0), (1.0, 1.0)]);
        sys.set_conditions(Conditions {
            rigid: vec![RigidRotation {
                beams: vec![0],
                centre: [0.0; 3],
                axis: [0.0, 0.0, 1.0],
                omega,
            }],
            ..Default::default()
        });
        sys.initialize_accelerations().unwrap();
        // The kinematic update of a fully prescribed system is the step.
        let mut kin = sys.clone();
        assert!(kin.is_fully_prescribed());
        for _ in 0..10 {
            sys.step(0.05).unwrap();
            assert!(kin.step_prescribed(0.05).unwrap());
        }
        let (a, b) = (sys.state(), kin.state());
        for (x, y) in [(&a.x, &b.x), (&a.v, &b.v), (&a.a, &b.a)] {
            assert!(x
                .iter()
                .zip(y)
                .all(|(p, q)| (p - q).abs() <= 1e-14 * (1.0 + p.abs())));
        }
        assert_eq!(a.step, b.step);
        let t: f64 = sys.state().time;
        let angle = 2.0 * t + 0.5 * t * t;
        let w = 2.0 + t;
        let tipn = NodeRef { beam: 0, node: 3 };
        let p = sys.node_position(tipn);
        let v = sys.node_velocity(tipn);
        assert!(
            (p[0] - 1.5 * angle.cos()).abs() < 1e-10 && (p[1] - 1.5 * angle.sin()).abs() < 1e-10,
            "{p:?}"
        );
        assert!(
            (v[0] + 1.5 * w * angle.sin()).abs() < 1e-8
                && (v[1] - 1.5 * w * angle.cos()).abs() < 1e-8,
            "{v:?}"
        );
        let q = sys.node_triad(tipn).unwrap();
        let g1 = rot::qrot(q, [1.0, 0.0, 0.0]);
        assert!((g1[0] - angle.cos()).abs() < 1e-10 && (g1[1] - angle.sin()).abs() < 1e-10);
        assert!(sys.strain_energy(sys.state()) < 1e-20);
    }
}

#[cfg(test)]
mod prescribed_rotation_tests {
    use super::*;
    use crate::beam::cases::*;

    #[test]
    fn prescribed_end_rotation_rolls_the_beam_into_a_half_circle() {
        // Root clamped, tip rotation about z prescribed to pi (x, y components
        // free): the bending moment is uniform, the tip lands at (0, 2L/pi).
        let mut sys = cantilever(ElementType::SimoReissner, 8, 1.0, props(1e4, 1.0, 1.0)).unwrap();
        let tipn = tip(&sys);
        let (_, slot) = sys.beams[0].nodes[tipn.node].rot.unwrap();
        let mut c = sys.conditions.clone();
        c.prescribed.push(Prescribed::Rotation {
            slot,
            comp: 2,
            f: TimeFunction::Polynomial(vec![(std::f64::consts::PI, 1.0)]),
        });
        sys.set_conditions(c);
        sys.run_static(8, 1.0).unwrap();
        let p = sys.node_position(tipn);
        let exact = [0.0, 2.0 / std::f64::consts::PI, 0.0];
        let err = ((p[0] - exact[0]).powi(2) + (p[1] - exact[1]).powi(2) + p[2].powi(2)).sqrt();
        assert!(err < 1e-4, "tip {p:?}, error {err:e}");
        let g1 = rot::qrot(sys.node_triad(tipn).unwrap(), [1.0, 0.0, 0.0]);
        assert!(
            (g1[0] + 1.0).abs() < 1e-10,
            "tip triad turned by pi: {g1:?}"
        );
    }
}
