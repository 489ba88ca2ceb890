//! What error-controlled time stepping needs from the solver: the local
//! time error of a solved step, and the Courant number of the accepted
//! state. The step size itself is the caller's choice.
//!
//! **The estimate** is Milne's device (Gresho & Sani, *Incompressible
//! Flow and the Finite Element Method*, 3.16.4): an explicit predictor
//! `u^P` of the step's own order `p`, extrapolated from accepted states,
//! beside the converged step `u^{n+1}`. Against the exact trajectory `phi`
//! through `u^n`, both errors are `c dt^{p+1} u^{(p+1)}` with known
//! constants, so the step's own error is `c_C / (c_C - c_P) (u^{n+1} -
//! u^P)`. The accepted states before `u^n` are not on `phi`: each is off
//! it by the local errors of the steps from it to `u^n` (one backward
//! step of the scheme), which enter `c_P` at the same order and are part
//! of the constants below (without them the factor would be 1/3 instead
//! of 1/2 for backward Euler, 1/13 instead of 1/12 for Crank–Nicolson):
//!
//! - theta = 1/2 (trapezoidal, p = 2): `c_C = dt^3 / 12`; the predictor is
//!   the quadratic through `u^{n-2}, u^{n-1}, u^n` with Lagrange weights
//!   `w_0, w_1, w_2`, `c_P = -dt (dt + dt_1) (dt + dt_1 + dt_2) / 6 - (w_1
//!   dt_1^3 + w_2 (dt_1^3 + dt_2^3)) / 12` (`dt_1, dt_2` the steps before);
//!   with equal steps the estimate is `|u^{n+1} - u^P| / 12`.
//! - any other theta (p = 1): `c_C = (theta - 1/2) dt^2`; the predictor is
//!   the line through `u^{n-1}, u^n`, the factor `(theta - 1/2) dt /
//!   (theta dt + (1 - theta) dt_1)`; backward Euler: `|u^{n+1} - u^P| / 2`
//!   (its line is the forward Euler step with the scheme's own `f(u^n)`).
//!   For theta near 1/2 this first-order estimate misses the dt^3 term
//!   that then dominates.
//!
//! Why extrapolated states and not AB2: AB2 needs the time derivatives
//! `u'^n, u'^{n-1}`, which one-step-theta does not compute. Recovering them
//! from the trapezoidal recursion `u'^{n+1} = 2 (u^{n+1} - u^n) / dt - u'^n`
//! needs a consistent `u'^0` and carries an undamped `(-1)^n` mode from
//! every inconsistency (a start from rest against ramped inflow data, a
//! change of step). The states are what the solver keeps anyway
//! ([`PastStates`](super::PastStates): extrapolated Newton start, restart
//! files), so the estimate is a function of accepted states only and a
//! restarted run reproduces it bit for bit. The price: the quadratic
//! predictor is twelve times less accurate than the corrector (AB2: five
//! times), so the difference is mostly the predictor's error; both are
//! `O(dt^3)` with known constants, which is all the device needs.
//!
//! The norm is the max over the velocity components of the nodes without
//! Dirichlet data: there `u^{n+1}` holds the data at `t_{n+1}` and the
//! difference would be the predictor's error on given data, not the
//! scheme's. The pressure is left out (an algebraic unknown; `p^{n+1}`
//! approximates `p(t_n + theta dt)`). Without enough accepted states (the
//! first step, the first two for theta = 1/2) there is no estimate.

use rayon::prelude::*;

use super::FluidSolver;
use crate::fluid::sparse::NDOF;
use crate::mesh::HEX_FACES;

impl FluidSolver {
    /// The order p of the time error estimate: local error O(dt^{p+1}).
    pub fn time_error_order(&self) -> u32 {
        if self.params.theta == 0.5 {
            2
        } else {
            1
        }
    }

    /// The estimated local time error of the solved (not yet accepted)
    /// step of `dt` from the accepted state (module doc); None without
    /// enough accepted states before it.
    pub(super) fn time_error_estimate(&self, dt: f64) -> Option<f64> {
        let past = &self.history.past;
        let (u1, dt1) = past.previous.as_ref()?;
        let u0 = &self.state.dofs;
        let (gap, factor) = if self.time_error_order() == 2 {
            let (u2, dt2) = past.older.as_ref()?;
            // Lagrange weights of t_n, t_{n-1}, t_{n-2} at t_n + dt.
            let (a, b) = (dt + dt1, dt + dt1 + dt2);
            let w = [
                a * b / (dt1 * (dt1 + dt2)),
                -dt * b / (dt1 * dt2),
                dt * a / ((dt1 + dt2) * dt2),
            ];
            let gap = self.predictor_gap(|i| w[0] * u0[i] + w[1] * u1[i] + w[2] * u2[i]);
            // 12 (c_C - c_P) / dt^3 ... with dt^3 factored: see the module doc.
            let denominator = dt.powi(3)
                + 2.0 * dt * a * b
                + w[1] * dt1.powi(3)
                + w[2] * (dt1.powi(3) + dt2.powi(3));
            (gap, dt.powi(3) / denominator)
        } else {
            let w = dt / dt1;
            let theta = self.params.theta;
            let gap = self.predictor_gap(|i| u0[i] + w * (u0[i] - u1[i]));
            (
                gap,
                ((theta - 0.5) * dt / (theta * dt + (1.0 - theta) * dt1)).abs(),
            )
        };
        Some(factor * gap)
    }

    /// max |u^{n+1}_i - predictor(i)| over the velocity dofs i of the nodes
    /// without Dirichlet data; NaN when any difference is NaN.
    fn predictor_gap(&self, predictor: impl Fn(usize) -> f64 + Sync) -> f64 {
        let trial = &self.iterate.trial;
        let dirichlet = self.boundary.dirichlet();
        (0..self.mesh.n_points())
            .into_par_iter()
            .filter(|&n| !dirichlet[n])
            .map(|n| {
                (0..3)
                    .map(|c| (trial[NDOF * n + c] - predictor(NDOF * n + c)).abs())
                    .fold(0.0, nan_max)
            })
            .reduce(|| 0.0, nan_max)
    }

    /// The Courant number of the accepted state per unit step (1/s):
    /// `max_c sum_f |u_f . S_f| / (2 V_c)` over the cells, OpenFOAM's cell
    /// Courant number with the face velocity `u_f` the mean of the face's
    /// four nodal velocities and `S_f` its area vector. The Courant number
    /// of a step dt is `dt` times this.
    pub fn courant_rate(&self) -> f64 {
        let (mesh, d) = (&self.mesh, &self.state.dofs);
        mesh.cells
            .par_iter()
            .map(|cell| {
                let x = cell.map(|n| mesh.points[n]);
                let volume = crate::mesh::topology::hex_volume(&x);
                let flux: f64 = HEX_FACES
                    .iter()
                    .map(|f| {
                        let p = f.map(|l| x[l].coords);
                        let area = 0.5 * (p[2] - p[0]).cross(&(p[3] - p[1]));
                        let u: [f64; 3] = std::array::from_fn(|i| {
                            f.iter().map(|&l| d[NDOF * cell[l] + i]).sum::<f64>() / 4.0
                        });
                        (u[0] * area.x + u[1] * area.y + u[2] * area.z).abs()
                    })
                    .sum();
                flux / (2.0 * volume)
            })
            .reduce(|| 0.0, nan_max)
    }
}

/// The larger of two values, NaN when either is (`f64::max` drops NaN).
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use nalgebra::{Point3, Vector3};

    use crate::fluid::{
        BodyForce, FluidBcs, FluidParams, FluidSolver, NewtonParams, Stabilisation, TauTime, TimeFunction,
        VelocityBc,
    };
    use crate::mesh::HexMesh;

    /// Newton far below the errors measured.
    fn tight_newton() -> NewtonParams {
        NewtonParams {
            rtol: 1e-10,
            atol: 1e-12,
            step_tol: 0.0,
            ..Default::default()
        }
    }

    /// max |a - b| over the velocities of the nodes without Dirichlet data.
    fn free_velocity_diff(s: &FluidSolver, a: &[f64], b: &[f64]) -> f64 {
        let d = s.boundary.dirichlet();
        (0..s.mesh.n_points())
            .filter(|&n| !d[n])
            .flat_map(|n| (0..3).map(move |c| 4 * n + c))
            .map(|i| (a[i] - b[i]).abs())
            .fold(0.0, f64::max)
    }

    /// u = (g(t), 0, 0), p = 0 with g = exp(2 t) in the unit cube (2^3
    /// cells), driven by the body force rho g'(t) e_x, slip walls at y and
    /// z, zero traction at x: u lies in the Q1 space and its strong
    /// residual vanishes, so the discrete solution has no spatial error, no
    /// stabilisation acts, and every node integrates u' = g'(t) by the
    /// theta rule, whose local error is known exactly, `dt (theta g'(t +
    /// dt) + (1 - theta) g'(t)) - (g(t + dt) - g(t))`. With steps of
    /// varying size (the variable-step Lagrange weights and Milne
    /// constants), the estimate is within 10 % of it for backward Euler and
    /// Crank–Nicolson.
    #[test]
    fn estimate_is_the_local_error_of_a_uniform_accelerated_flow() {
        let (g, dg) = (|t: f64| (2.0 * t).exp(), |t: f64| 2.0 * (2.0 * t).exp());
        for theta in [1.0, 0.5] {
            let mesh = HexMesh::structured_box([2, 2, 2], [0.0; 3], [1.0; 3]);
            let mut bcs = FluidBcs::default();
            for p in ["xmin", "xmax"] {
                bcs = bcs.with(p, VelocityBc::ZeroTraction);
            }
            for p in ["ymin", "ymax", "zmin", "zmax"] {
                bcs = bcs.with(p, VelocityBc::Slip);
            }
            let force = BodyForce::Field(Arc::new(move |_: &Point3<f64>, t| {
                Vector3::new(dg(t), 0.0, 0.0)
            }));
            let params = FluidParams {
                rho: 1.0,
                mu: 0.01,
                theta,
                body_force: force,
                newton: tight_newton(),
                ..Default::default()
            };
            let mut s = FluidSolver::new(mesh, params, bcs).unwrap();
            s.set_velocity(|_| Vector3::new(g(0.0), 0.0, 0.0));
            for (k, dt) in [0.02, 0.025, 0.017, 0.03, 0.02, 0.011, 0.024]
                .into_iter()
                .enumerate()
            {
                let t = s.time();
                let est = s.step(dt).unwrap().time_error;
                let truth =
                    (dt * (theta * dg(t + dt) + (1.0 - theta) * dg(t)) - (g(t + dt) - g(t))).abs();
                if k < 2 {
                    continue;
                }
                let r = est.unwrap() / truth;
                eprintln!("theta {theta}, step {k}, dt {dt}: estimate / true local error {r:.3}");
                assert!(
                    (0.9..=1.1).contains(&r),
                    "theta {theta}, step {k}, dt {dt}: estimate {est:?}, true {truth:e}"
                );
            }
        }
    }

    /// The obstacle case's channel without the obstacle at 12 x 4 x 4 cells
    /// (Re 100), started from rest by its inflow ramp 0.5 (1 - cos(10 pi
    /// t)), tau_M without the step (with it, a dt / 64 reference is another
    /// spatial discretisation: see `TauTime`).
    fn channel(theta: f64) -> FluidSolver {
        let mesh = HexMesh::structured_box([12, 4, 4], [0.0; 3], [3.0, 1.0, 1.0]);
        let ramp = TimeFunction::expression("0.5*(1-cos(10*pi*t))").unwrap();
        let bcs = FluidBcs::default()
            .with("xmin", VelocityBc::scaled([1.0, 0.0, 0.0], &ramp))
            .with("xmax", VelocityBc::ZeroTraction)
            .with("ymin", VelocityBc::NoSlip)
            .with("ymax", VelocityBc::NoSlip)
            .with("zmin", VelocityBc::NoSlip)
            .with("zmax", VelocityBc::NoSlip);
        let stabilisation = Stabilisation {
            tau_time: TauTime::WithoutDt,
            ..Default::default()
        };
        let params = FluidParams {
            rho: 1.0,
            mu: 0.01,
            theta,
            newton: tight_newton(),
            stabilisation,
            ..Default::default()
        };
        FluidSolver::new(mesh, params, bcs).unwrap()
    }

    /// Backward Euler in the ramped channel: the estimate against the true
    /// local error of the same step (from the accepted state u^n, 32
    /// Crank–Nicolson steps of dt / 32, ~1 % of the error measured), within
    /// a factor 3 at two step sizes and three times of the ramp (measured:
    /// 1.1-2.7). Crank–Nicolson is not checked here: its true local error
    /// in this channel is O(dt^2), not O(dt^3), and the estimate sees the
    /// O(dt^3) part only (README, "Adaptive time steps", has the figures).
    #[test]
    fn estimate_tracks_the_local_error_of_backward_euler() {
        let mut reference = channel(0.5);
        for dt in [0.01f64, 0.005] {
            let mut s = channel(1.0);
            let mut ratios = Vec::new();
            for k in 1..=(0.08 / dt).round() as usize {
                let u_n = s.state().clone();
                let est = s.step(dt).unwrap().time_error;
                if k % (0.02 / dt).round() as usize != 0 || k as f64 * dt < 0.03 {
                    continue;
                }
                reference.restore(u_n).unwrap();
                for _ in 0..32 {
                    reference.step(dt / 32.0).unwrap();
                }
                let truth = free_velocity_diff(&s, &s.state().dofs, &reference.state().dofs);
                ratios.push(est.unwrap() / truth);
            }
            eprintln!("backward Euler, dt {dt}: estimate / true local error {ratios:.3?}");
            assert_eq!(ratios.len(), 3);
            assert!(
                ratios.iter().all(|r| (1.0 / 3.0..=3.0).contains(r)),
                "dt {dt}: {ratios:?}"
            );
        }
    }

    /// No estimate without the accepted states the predictor needs: one
    /// before the step for theta = 1, two for theta = 1/2.
    #[test]
    fn no_estimate_without_history() {
        let mut be = channel(1.0);
        assert_eq!(be.step(0.01).unwrap().time_error, None);
        assert!(be.step(0.01).unwrap().time_error.is_some());
        let mut cn = channel(0.5);
        assert_eq!(cn.step(0.01).unwrap().time_error, None);
        assert_eq!(cn.step(0.01).unwrap().time_error, None);
        assert!(cn.step(0.01).unwrap().time_error.is_some());
        assert_eq!((be.time_error_order(), cn.time_error_order()), (1, 2));
    }

    /// The Courant number of uniform flow (1, 0, 0) through cells of
    /// length 1/4 is 4 dt, OpenFOAM's value; along the diagonal (1, 1, 1)
    /// it is (4 + 8 + 8) dt on cells 1/4 x 1/8 x 1/8.
    #[test]
    fn courant_rate_is_openfoams() {
        let mut s = channel(1.0);
        s.set_velocity(|_| Vector3::new(1.0, 0.0, 0.0));
        assert!(
            (s.courant_rate() - 4.0).abs() < 1e-12,
            "{}",
            s.courant_rate()
        );
        let mesh = HexMesh::structured_box([4, 8, 8], [0.0; 3], [1.0; 3]);
        let bcs = ["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"]
            .iter()
            .fold(FluidBcs::default(), |b, p| b.with(p, VelocityBc::NoSlip));
        let mut s = FluidSolver::new(mesh, FluidParams::default(), bcs).unwrap();
        s.set_velocity(|_| Vector3::new(1.0, 1.0, 1.0));
        assert!(
            (s.courant_rate() - 20.0).abs() < 1e-12,
            "{}",
            s.courant_rate()
        );
    }
}
