//! Boundary conditions of the native fluid, per patch name, and time functions.
//!
//! The types are plain data so that the case module can fill them from
//! OpenFOAM's `0/U` and `0/p`:
//!
//! | OpenFOAM (`U` / `p`)                          | [`VelocityBc`]                 |
//! |-----------------------------------------------|--------------------------------|
//! | `fixedValue` / `zeroGradient`                 | `Dirichlet` with `Constant`s   |
//! | `uniformFixedValue` (`table`, `constant`)     | `Dirichlet` with `Table`s      |
//! | `noSlip` / `zeroGradient`                     | `NoSlip`                       |
//! | `slip` / `zeroGradient`                       | `Slip`                         |
//! | `zeroGradient` / `fixedValue p0`              | `Pressure(p0)` (kinematic p0 times rho) |
//! | `zeroGradient` / `fixedValue 0`               | `ZeroTraction`                 |
//! | `directionMixed` (0/1 diagonal `valueFraction`) / `zeroGradient` | `Components`  |
//!
//! The natural condition of the Laplacian form of the viscous term is
//! `mu du/dn - p n = -p0 n`: exactly OpenFOAM's `zeroGradient` U with a fixed
//! pressure. Note that OpenFOAM's `p` is kinematic (p/rho); the caller
//! multiplies by rho.
//!
//! Time functions come from [`crate::function`], shared with the beams.

use std::sync::Arc;

use nalgebra::{Point3, Vector3};

pub use crate::function::{Expression, TimeFunction, TimeFunctionError};

/// A vector field of position and time (for manufactured/verification data).
pub type SpaceTimeField = Arc<dyn Fn(&Point3<f64>, f64) -> Vector3<f64> + Send + Sync>;

/// The condition on one patch.
#[derive(Clone)]
pub enum VelocityBc {
    /// u = (g_x(t), g_y(t), g_z(t)), uniform on the patch.
    Dirichlet([TimeFunction; 3]),
    /// u = g(x, t), for verification with exact solutions.
    DirichletField(SpaceTimeField),
    /// u = 0.
    NoSlip,
    /// u . n = 0 with zero tangential traction. The nodal normal is the
    /// consistent normal `sum_faces int N_a n dA` (an area-weighted average
    /// of the adjacent face normals, exact for mass conservation, also on
    /// curved walls); faces meeting at more than [`SLIP_CORNER_ANGLE_DEG`]
    /// form separate constraints (box edges: two, corners: u = 0). Imposed
    /// by replacing the node's momentum rows with their tangential
    /// projections plus the constraint rows `n . u = 0`.
    Slip,
    /// Traction `mu du/dn - p n = -p0(t) n` (a prescribed pressure, Pa).
    Pressure(TimeFunction),
    /// Do-nothing: `mu du/dn - p n = 0`.
    ZeroTraction,
    /// Some Cartesian components fixed, `u_i = g_i(t)` for `fixed[i]`, the
    /// others free with the natural condition `mu du_i/dn - p n_i = 0`
    /// (OpenFOAM's `directionMixed` with a diagonal 0/1 `valueFraction`;
    /// 4C's Dirichlet `ONOFF` per component). Where patches meet, a node
    /// takes NoSlip or Dirichlet when one of its patches has them, else the
    /// union of the fixed components of its `Components` patches (values
    /// from the first in patch order) and, for a node also on a slip wall,
    /// the component normal to that wall fixed to 0 (axis-aligned slip
    /// walls only).
    Components {
        fixed: [bool; 3],
        value: [TimeFunction; 3],
    },
}

impl std::fmt::Debug for VelocityBc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            VelocityBc::Dirichlet(g) => f.debug_tuple("Dirichlet").field(g).finish(),
            VelocityBc::DirichletField(_) => f.write_str("DirichletField(<closure>)"),
            VelocityBc::NoSlip => f.write_str("NoSlip"),
            VelocityBc::Slip => f.write_str("Slip"),
            VelocityBc::Pressure(p) => f.debug_tuple("Pressure").field(p).finish(),
            VelocityBc::ZeroTraction => f.write_str("ZeroTraction"),
            VelocityBc::Components { fixed, value } => f
                .debug_struct("Components")
                .field("fixed", fixed)
                .field("value", value)
                .finish(),
        }
    }
}

impl VelocityBc {
    /// A uniform constant velocity.
    pub fn constant(u: [f64; 3]) -> Self {
        VelocityBc::Dirichlet(u.map(TimeFunction::Constant))
    }

    /// A fixed direction `u` scaled by a scalar time function (an
    /// expression or table ramp).
    pub fn scaled(u: [f64; 3], f: &TimeFunction) -> Self {
        VelocityBc::Dirichlet(u.map(|c| f.scaled(c)))
    }

    /// Components `fixed` held at the constants `u` (the others free).
    pub fn components(fixed: [bool; 3], u: [f64; 3]) -> Self {
        VelocityBc::Components {
            fixed,
            value: u.map(TimeFunction::Constant),
        }
    }

    pub(crate) fn is_traction(&self) -> bool {
        matches!(self, VelocityBc::Pressure(_) | VelocityBc::ZeroTraction)
    }
}

/// Faces whose normals differ by more than this angle (degrees) are treated
/// as different walls at a slip node (each adds one normal constraint).
pub const SLIP_CORNER_ANGLE_DEG: f64 = 60.0;

/// Where the pressure level comes from.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum PressureReference {
    /// Fix p = 0 at one boundary node when no traction patch exists, else nothing.
    #[default]
    Auto,
    /// Fix p = `value` at `node` (the node's continuity equation is dropped).
    Node { node: usize, value: f64 },
    /// Never fix the pressure (the caller guarantees a traction boundary).
    Free,
}

/// One patch's condition.
#[derive(Clone, Debug)]
pub struct PatchBc {
    pub patch: String,
    pub bc: VelocityBc,
}

/// The boundary conditions of a fluid problem: every mesh patch must be named
/// exactly once.
#[derive(Clone, Debug, Default)]
pub struct FluidBcs {
    pub patches: Vec<PatchBc>,
    pub pressure_reference: PressureReference,
}

impl FluidBcs {
    /// Adds (builder style) a condition for `patch`.
    pub fn with(mut self, patch: &str, bc: VelocityBc) -> Self {
        self.patches.push(PatchBc {
            patch: patch.to_string(),
            bc,
        });
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_interpolates_and_clamps() {
        let f = TimeFunction::table(vec![(0.0, 0.0), (1.0, 2.0), (3.0, 2.0)]).unwrap();
        assert_eq!(f.eval(-1.0).unwrap(), 0.0);
        assert!((f.eval(0.25).unwrap() - 0.5).abs() < 1e-15);
        assert_eq!(f.eval(2.0).unwrap(), 2.0);
        assert_eq!(f.eval(10.0).unwrap(), 2.0);
        assert!(matches!(
            TimeFunction::table(vec![(0.0, 0.0), (0.0, 1.0)]),
            Err(TimeFunctionError::TableNotIncreasing { index: 1, .. })
        ));
        assert_eq!(
            TimeFunction::table(vec![]).unwrap_err(),
            TimeFunctionError::EmptyTable
        );
    }

    #[test]
    fn expression_in_floats_with_functions() {
        let f = TimeFunction::expression("0.5*(1-cos(10*pi*t))").unwrap();
        let t: f64 = 0.03;
        let exact = 0.5 * (1.0 - (10.0 * std::f64::consts::PI * t).cos());
        assert!((f.eval(t).unwrap() - exact).abs() < 1e-14);
        // Integer literals are floats: 1/2 is 0.5, not 0.
        assert_eq!(
            TimeFunction::expression("1/2").unwrap().eval(0.0).unwrap(),
            0.5
        );
        assert!(
            (TimeFunction::expression("2e-1*t^2 + max(t, 3)")
                .unwrap()
                .eval(2.0)
                .unwrap()
                - 3.8)
                .abs()
                < 1e-14
        );
        assert!(matches!(
            TimeFunction::expression("foo(t)"),
            Err(TimeFunctionError::Eval { .. })
        ));
        assert!(matches!(
            TimeFunction::expression("(1 + t"),
            Err(TimeFunctionError::Parse { .. })
        ));
    }

    #[test]
    fn scaled_vector_bc() {
        let f = TimeFunction::expression("sin(t)").unwrap();
        let VelocityBc::Dirichlet(g) = VelocityBc::scaled([2.0, 0.0, -1.0], &f) else {
            panic!()
        };
        assert!((g[0].eval(0.7).unwrap() - 2.0 * 0.7f64.sin()).abs() < 1e-14);
        assert!((g[2].eval(0.7).unwrap() + 0.7f64.sin()).abs() < 1e-14);
    }
}
