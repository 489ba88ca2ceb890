//! A prescribed flow: the fluid velocity given by expressions of (x, y, z, t)
//! at the mesh nodes, evaluated every step instead of solved.
//!
//! Useful for fibre transport studies (`fluid { type prescribed; velocity
//! (...); }` in beamProperties with `coupling { algorithm fluidToBeam; }`):
//! the beams see the flow through the same Q1 interpolation and penalty as
//! with the native solver, at the cost of one evaluation per node and step.
//! Invariant: the nodal velocities always belong to [`PrescribedFlow::time`].

use evalexpr::{ContextWithMutableVariables, DefaultNumericTypes, Node, Value};
use nalgebra::Vector3;
use thiserror::Error;

use crate::coupling::algorithm::DrivingFlow;
use crate::coupling::StepError;
use crate::fluid::StepStats;
use crate::mesh::HexMesh;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum PrescribedError {
    #[error("fluid/velocity[{component}]: cannot parse '{expr}': {reason}")]
    Parse {
        component: usize,
        expr: String,
        reason: String,
    },
    #[error("fluid/velocity[{component}] = '{expr}' at ({x}, {y}, {z}), t = {t}: {reason}")]
    Eval {
        component: usize,
        expr: String,
        x: f64,
        y: f64,
        z: f64,
        t: f64,
        reason: String,
    },
}

/// The velocity field u(x, y, z, t) on a hex mesh's nodes.
pub struct PrescribedFlow {
    mesh: HexMesh,
    sources: Vec<String>,
    trees: Vec<Node<DefaultNumericTypes>>,
    time: f64,
    u: Vec<Vector3<f64>>,
}

impl PrescribedFlow {
    /// Parses the three component expressions and evaluates them at `t0`.
    pub fn new(mesh: HexMesh, velocity: &[String], t0: f64) -> Result<Self, PrescribedError> {
        let trees = velocity
            .iter()
            .enumerate()
            .map(|(i, src)| {
                evalexpr::build_operator_tree::<DefaultNumericTypes>(
                    &crate::function::floatify_literals(src),
                )
                .map_err(|e| PrescribedError::Parse {
                    component: i,
                    expr: src.clone(),
                    reason: e.to_string(),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        if trees.len() != 3 {
            return Err(PrescribedError::Parse {
                component: trees.len(),
                expr: String::new(),
                reason: "three components expected".into(),
            });
        }
        let mut f = PrescribedFlow {
            u: vec![Vector3::zeros(); mesh.n_points()],
            mesh,
            sources: velocity.to_vec(),
            trees,
            time: t0,
        };
        f.evaluate()?;
        Ok(f)
    }

    pub fn mesh(&self) -> &HexMesh {
        &self.mesh
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    /// Nodal velocities at [`time`](Self::time).
    pub fn velocities(&self) -> &[Vector3<f64>] {
        &self.u
    }

    /// Moves to time `t` (a restart) and evaluates there; on error the time stays.
    pub fn set_time(&mut self, t: f64) -> Result<(), PrescribedError> {
        let old = self.time;
        self.time = t;
        if let Err(e) = self.evaluate() {
            self.time = old;
            self.evaluate()?;
            return Err(e);
        }
        Ok(())
    }

    /// Moves to t + dt and evaluates there; on error the time stays.
    pub fn advance(&mut self, dt: f64) -> Result<(), PrescribedError> {
        self.time += dt;
        if let Err(e) = self.evaluate() {
            self.time -= dt;
            return Err(e);
        }
        Ok(())
    }

    fn evaluate(&mut self) -> Result<(), PrescribedError> {
        let t = self.time;
        let err = |component: usize, p: &nalgebra::Point3<f64>, reason: String, s: &[String]| {
            PrescribedError::Eval {
                component,
                expr: s[component].clone(),
                x: p.x,
                y: p.y,
                z: p.z,
                t,
                reason,
            }
        };
        let origin = nalgebra::Point3::origin();
        let mut ctx = crate::function::expression_context(t)
            .map_err(|e| err(0, &origin, e.to_string(), &self.sources))?;
        for (a, p) in self.mesh.points.iter().enumerate() {
            for (name, v) in [("x", p.x), ("y", p.y), ("z", p.z)] {
                ctx.set_value(name.into(), Value::Float(v))
                    .map_err(|e| err(0, p, e.to_string(), &self.sources))?;
            }
            for c in 0..3 {
                let v = self.trees[c]
                    .eval_number_with_context(&ctx)
                    .map_err(|e| err(c, p, e.to_string(), &self.sources))?;
                if !v.is_finite() {
                    return Err(err(c, p, format!("not finite ({v})"), &self.sources));
                }
                self.u[a][c] = v;
            }
        }
        Ok(())
    }
}

impl DrivingFlow for PrescribedFlow {
    fn flow_mesh(&self) -> &HexMesh {
        &self.mesh
    }

    fn nodal_velocities(&self) -> Vec<Vector3<f64>> {
        self.u.clone()
    }

    fn advance_flow(&mut self, dt: f64) -> Result<Option<StepStats>, StepError> {
        self.advance(dt)
            .map_err(|e| StepError::Prescribed(e.to_string()))?;
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evaluates_space_and_time_and_names_bad_expressions() {
        let mesh = HexMesh::structured_box([2, 1, 1], [0.0; 3], [2.0, 1.0, 1.0]);
        let v = [
            "x*t".to_string(),
            "2".to_string(),
            "sin(pi*y/2)".to_string(),
        ];
        let mut f = PrescribedFlow::new(mesh, &v, 0.0).unwrap();
        f.advance(0.5).unwrap();
        for (p, u) in f.mesh().points.iter().zip(f.velocities()) {
            let want = Vector3::new(0.5 * p.x, 2.0, (std::f64::consts::PI * p.y / 2.0).sin());
            assert!((u - want).norm() < 1e-14, "{p} {u}");
        }
        assert_eq!(f.time(), 0.5);
        let mesh = HexMesh::structured_box([1, 1, 1], [0.0; 3], [1.0; 3]);
        let bad = ["1".to_string(), "sqrt(x-2)".to_string(), "0".to_string()];
        let e = PrescribedFlow::new(mesh.clone(), &bad, 0.0).err().unwrap();
        assert!(e.to_string().contains("velocity[1] = 'sqrt(x-2)'"), "{e}");
        // Caught when parsed or when first evaluated: either way component 0.
        let bad = ["1 +".to_string(), "0".to_string(), "0".to_string()];
        let e = PrescribedFlow::new(mesh, &bad, 0.0).err().unwrap();
        assert!(e.to_string().contains("velocity[0]"), "{e}");
    }
}
