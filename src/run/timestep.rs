//! Error-controlled time steps (`adjustTimeStep yes` in controlDict): the
//! size of every step from the local time error estimate of the step
//! before ([`StepStats::time_error`](crate::fluid::StepStats)), the
//! Courant and step limits, and the times a run must land on.
//!
//! Per step, in this order:
//!
//! 1. [`StepControl::plan`]: the controller's step `dt` (its state),
//!    clipped to `maxDeltaT` and to `maxCo` at the accepted state's
//!    Courant number, then fitted to the next landing time (write time or
//!    end time): within one step of it the step ends exactly there
//!    (`t + dt == landing` in floating point), within two the remainder is
//!    split in two equal steps, so no step shorter than half a step is
//!    ever left.
//! 2. The step is solved; [`StepControl::judge`] reads its estimate `e`
//!    against the tolerance `tol`: the proposal is `dt_taken min(growth,
//!    max(shrink, safety (tol / e)^(1 / (p + 1))))` (p the order of the
//!    estimate). `e > reject tol`: the step is rejected and redone from
//!    the accepted state with `dt = min(dt, proposal)`; `tol < e <= reject
//!    tol`: accepted, and the next steps shrink to the proposal; `e <=
//!    tol`: accepted, and `dt` grows to the proposal only when that is at
//!    least `keep_band` times `dt`, else it is kept.
//!
//! Why the band: the fluid solver keeps its Jacobian and preconditioner
//! while (1/dt, theta) stays the same, so every change of dt costs a new
//! assembly and preconditioner set-up. A step whose error is anywhere
//! between `(safety / keep_band)^(p + 1) tol` and `tol` keeps dt (with
//! the default `keep_band` 1: between 0.73 tol and tol for p = 2; 1.5
//! widens it to 0.22 tol). Measured on the obstacle (24 x 8 x 8, README
//! "Adaptive time steps"), a wider band did not pay: a rebuild costs a
//! fraction of a step there (block FGMRES: one assembly and an AMG set-up
//! against ~20 Krylov iterations), and holding dt below the proposal cost
//! more steps than the rebuilds saved (band 1.5: 43 / 77 steps, 10-11.5 /
//! 27.5 s; band 1: 36 / 67 steps, 7.5-8.4 / 22.9 s at tolerance 1e-3 /
//! 1e-4 with `tau withoutDt`). Where a rebuild is most of a step (a direct
//! factorisation) a wider band is the better choice. The Courant limit
//! shrinks dt to `safety` times the limit when it bites, so a slowly
//! accelerating flow does not change dt every step either.
//!
//! The controller's state is its `dt` alone (with the fluid's past states,
//! which hold the estimate's predictor): the restart file keeps it, and a
//! restarted run plans the same steps as the uninterrupted one.

use crate::case::AdaptiveControl;

/// The controller's constants (not case entries: the defaults are the usual
/// choices of the literature, e.g. Hairer & Wanner II.4, Gresho & Sani
/// 3.16.4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerParams {
    /// Factor on the optimal step (default 0.9).
    pub safety: f64,
    /// Largest growth of dt per step (default 2).
    pub growth: f64,
    /// Largest reduction of dt per step (default 0.2).
    pub shrink: f64,
    /// dt grows only when the proposal is at least this many times dt
    /// (default 1: see the module doc for the measurement).
    pub keep_band: f64,
    /// A step whose estimate exceeds this many times the tolerance is
    /// rejected (default 1.2).
    pub reject: f64,
    /// Rejections of one step before the run stops (default 10).
    pub max_rejections: usize,
}

impl Default for ControllerParams {
    fn default() -> Self {
        ControllerParams {
            safety: 0.9,
            growth: 2.0,
            shrink: 0.2,
            keep_band: 1.0,
            reject: 1.2,
            max_rejections: 10,
        }
    }
}

/// What [`StepControl::judge`] decided about a solved step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Accept,
    /// Redo the step from the accepted state with the (smaller) planned dt.
    Reject,
}

/// The step-size controller of one run (module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct StepControl {
    settings: AdaptiveControl,
    params: ControllerParams,
    /// The order p of the estimate (local error O(dt^{p+1})).
    order: u32,
    /// The step the controller takes next, before the limits and landing.
    dt: f64,
}

impl StepControl {
    /// A controller starting with `first_dt` (controlDict's deltaT).
    pub fn new(
        settings: AdaptiveControl,
        params: ControllerParams,
        order: u32,
        first_dt: f64,
    ) -> Self {
        StepControl {
            settings,
            params,
            order,
            dt: first_dt,
        }
    }

    /// The controller's step (its state, kept in restart files).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Restores the controller's step (restart).
    pub fn set_dt(&mut self, dt: f64) {
        self.dt = dt;
    }

    /// The tolerance, when the steps are error-controlled.
    pub fn tolerance(&self) -> Option<f64> {
        self.settings.tolerance
    }

    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    /// The step from `t`: the controller's dt within `maxDeltaT` and
    /// `maxCo` (`courant_rate`: the Courant number per unit step of the
    /// accepted state), fitted to `landing` (the next write or end time,
    /// > t). Without a tolerance, dt grows towards the Courant limit.
    pub fn plan(&mut self, t: f64, landing: f64, courant_rate: f64) -> f64 {
        let p = self.params;
        let co_limit = match self.settings.max_courant {
            Some(co) if courant_rate > 0.0 => co / courant_rate,
            _ => f64::INFINITY,
        };
        if self.settings.tolerance.is_none()
            && co_limit.is_finite()
            && p.safety * co_limit >= p.keep_band * self.dt
        {
            self.dt = (p.safety * co_limit).min(p.growth * self.dt);
        }
        if self.dt > co_limit {
            self.dt = p.safety * co_limit;
        }
        self.dt = self.dt.min(self.settings.max_delta_t);
        let rest = landing - t;
        if rest <= self.dt * (1.0 + 1e-6) {
            step_to(t, landing)
        } else if rest < 2.0 * self.dt {
            0.5 * rest
        } else {
            self.dt
        }
    }

    /// Judges a solved step of `dt_taken` by its estimate (module doc) and
    /// updates the controller's dt. No estimate (the first steps), or no
    /// tolerance: accepted, dt kept. A non-finite estimate is rejected.
    pub fn judge(&mut self, dt_taken: f64, estimate: Option<f64>) -> Verdict {
        let (Some(tol), Some(e)) = (self.settings.tolerance, estimate) else {
            return Verdict::Accept;
        };
        let p = self.params;
        if !e.is_finite() {
            self.dt = self.dt.min(p.shrink * dt_taken);
            return Verdict::Reject;
        }
        let factor = if e > 0.0 {
            p.safety * (tol / e).powf(1.0 / f64::from(self.order + 1))
        } else {
            p.growth
        };
        let proposal = dt_taken * factor.clamp(p.shrink, p.growth);
        if e > tol {
            self.dt = self.dt.min(proposal);
        } else if proposal >= p.keep_band * self.dt {
            self.dt = proposal.min(p.growth * self.dt);
        }
        if e > p.reject * tol {
            Verdict::Reject
        } else {
            Verdict::Accept
        }
    }
}

/// The step from `t` that ends exactly at `target` in floating point:
/// `t + step_to(t, target) == target` (the difference, nudged by an ulp
/// when the rounding of the sum misses).
fn step_to(t: f64, target: f64) -> f64 {
    let mut d = target - t;
    while t + d < target {
        d = d.next_up();
    }
    while t + d > target {
        d = d.next_down();
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A controller with the band 1.5 (the tests show the band at work).
    fn control(tol: Option<f64>, max_co: Option<f64>, max_dt: f64) -> StepControl {
        let settings = AdaptiveControl {
            tolerance: tol,
            max_courant: max_co,
            max_delta_t: max_dt,
        };
        let params = ControllerParams {
            keep_band: 1.5,
            ..Default::default()
        };
        StepControl::new(settings, params, 2, 1e-3)
    }

    #[test]
    fn step_to_lands_exactly() {
        for (t, target) in [
            (0.1, 0.3),
            (0.7, 1.0),
            (1e-3 * 7.0, 0.05),
            (0.3, 0.30000000000000004),
        ] {
            assert_eq!(t + step_to(t, target), target, "{t} -> {target}");
        }
    }

    /// Within a step of the landing time the step ends there exactly;
    /// within two, two equal halves; never a step below half of dt.
    #[test]
    fn plan_lands_on_write_and_end_times() {
        let mut c = control(Some(1e-3), None, f64::INFINITY);
        assert_eq!(c.plan(0.0, 0.05, 0.0), 1e-3);
        assert_eq!(c.plan(0.0496, 0.05, 0.0), step_to(0.0496, 0.05));
        assert_eq!(c.plan(0.0485, 0.05, 0.0), 0.5 * (0.05 - 0.0485));
        // Every step of a walk to 0.1 with landing times 0.033 and 0.1.
        let (mut t, mut steps) = (0.0, Vec::new());
        for landing in [0.033, 0.1] {
            while t < landing {
                let dt = c.plan(t, landing, 0.0);
                steps.push(dt);
                t += dt;
            }
            assert_eq!(t, landing);
        }
        assert!(
            steps
                .iter()
                .all(|d| (0.5e-3..=1e-3 * (1.0 + 1e-6)).contains(d)),
            "{steps:?}"
        );
    }

    #[test]
    fn plan_clips_to_max_delta_t_and_courant() {
        let mut c = control(Some(1e-3), Some(0.5), 4e-4);
        assert_eq!(c.plan(0.0, 1.0, 0.0), 4e-4);
        // Co = 2000 dt: the limit 2.5e-4, dt shrinks to 0.9 of it and stays
        // there while the flow speeds up by less than 1/0.9.
        assert_eq!(c.plan(0.0, 1.0, 2000.0), 0.9 * 2.5e-4);
        assert_eq!(c.plan(0.0, 1.0, 2100.0), 0.9 * 2.5e-4);
        // Courant alone: dt grows towards 0.9 of the limit, at most doubling,
        // and stops where the next growth would be less than 1.5 times.
        let mut c = control(None, Some(1.0), f64::INFINITY);
        assert_eq!(c.plan(0.0, 1.0, 100.0), 2e-3);
        assert_eq!(c.plan(0.0, 1.0, 100.0), 4e-3);
        assert_eq!(c.plan(0.0, 1.0, 100.0), 8e-3);
        assert_eq!(c.plan(0.0, 1.0, 100.0), 8e-3);
        assert_eq!(c.judge(0.009, Some(1.0)), Verdict::Accept);
    }

    /// The band: dt is kept for estimates between (0.9 / 1.5)^3 tol and
    /// tol, shrinks above (rejecting above 1.2 tol), grows below (at most
    /// doubling).
    #[test]
    fn judge_keeps_dt_in_the_band_and_rejects_above_it() {
        let tol = 1e-4;
        let mut c = control(Some(tol), None, f64::INFINITY);
        for e in [0.25 * tol, 0.5 * tol, tol] {
            assert_eq!(c.judge(1e-3, Some(e)), Verdict::Accept);
            assert_eq!(c.dt(), 1e-3, "estimate {e}");
        }
        assert_eq!(c.judge(1e-3, Some(0.2 * tol)), Verdict::Accept);
        assert!(
            (c.dt() - 1e-3 * 0.9 * 5f64.cbrt()).abs() < 1e-15,
            "{}",
            c.dt()
        );
        let mut c = control(Some(tol), None, f64::INFINITY);
        assert_eq!(c.judge(1e-3, Some(1e-9)), Verdict::Accept);
        assert_eq!(c.dt(), 2e-3);
        assert_eq!(c.judge(2e-3, Some(1.1 * tol)), Verdict::Accept);
        assert!((c.dt() - 2e-3 * 0.9 / 1.1f64.cbrt()).abs() < 1e-15);
        let before = c.dt();
        assert_eq!(c.judge(before, Some(8.0 * tol)), Verdict::Reject);
        assert!((c.dt() - before * 0.45).abs() < 1e-15, "{}", c.dt());
        assert_eq!(c.judge(c.dt(), Some(1e6 * tol)), Verdict::Reject);
        assert!((c.dt() - before * 0.45 * 0.2).abs() < 1e-15);
        assert_eq!(c.judge(1e-3, Some(f64::NAN)), Verdict::Reject);
        // The default band: any proposal above dt grows it; below 0.73 tol
        // of the estimate it is kept down to tol.
        let mut c = control(Some(tol), None, f64::INFINITY);
        c.params = ControllerParams::default();
        assert_eq!(c.judge(1e-3, Some(0.5 * tol)), Verdict::Accept);
        assert!((c.dt() - 1e-3 * 0.9 * 2f64.cbrt()).abs() < 1e-15);
        let before = c.dt();
        assert_eq!(c.judge(before, Some(0.9 * tol)), Verdict::Accept);
        assert_eq!(c.dt(), before);
        // No estimate yet: accepted, dt kept.
        let mut c = control(Some(tol), None, f64::INFINITY);
        assert_eq!(c.judge(1e-3, None), Verdict::Accept);
        assert_eq!(c.dt(), 1e-3);
    }

    /// The ramped channel of the fluid's estimate test (12 x 4 x 4, Re 100,
    /// inflow 0.5 (1 - cos(10 pi t)), tau_M without the step, so that a
    /// smaller step solves the same semi-discrete problem).
    fn channel(theta: f64) -> crate::fluid::FluidSolver {
        use crate::fluid::{
            FluidBcs, FluidParams, FluidSolver, Stabilisation, TimeFunction, VelocityBc,
        };
        let mesh = crate::mesh::HexMesh::structured_box([12, 4, 4], [0.0; 3], [3.0, 1.0, 1.0]);
        let ramp = TimeFunction::expression("0.5*(1-cos(10*pi*t))").unwrap();
        let bcs = FluidBcs::default()
            .with("xmin", VelocityBc::scaled([1.0, 0.0, 0.0], &ramp))
            .with("xmax", VelocityBc::ZeroTraction)
            .with("ymin", VelocityBc::NoSlip)
            .with("ymax", VelocityBc::NoSlip)
            .with("zmin", VelocityBc::NoSlip)
            .with("zmax", VelocityBc::NoSlip);
        let stabilisation = Stabilisation {
            tau_time: crate::fluid::TauTime::WithoutDt,
            ..Default::default()
        };
        let params = FluidParams {
            rho: 1.0,
            mu: 0.01,
            theta,
            stabilisation,
            ..Default::default()
        };
        FluidSolver::new(mesh, params, bcs).unwrap()
    }

    /// Max velocity difference of two runs of the channel.
    fn max_diff(a: &crate::fluid::FluidSolver, b: &crate::fluid::FluidSolver) -> f64 {
        let (a, b) = (&a.state().dofs, &b.state().dofs);
        (0..a.len())
            .filter(|i| i % 4 != 3)
            .map(|i| (a[i] - b[i]).abs())
            .fold(0.0, f64::max)
    }

    /// The channel from rest to t = 0.15 (the ramp and after) with
    /// adaptive steps from deltaT 1e-3: the velocity error at the end
    /// against fixed steps of 1e-4 falls as the tolerance falls, for
    /// backward Euler and Crank–Nicolson, and every step lands on 0.15.
    #[test]
    fn global_error_falls_with_the_tolerance() {
        let t_end = 0.15;
        for theta in [1.0, 0.5] {
            let mut reference = channel(theta);
            for _ in 0..1500 {
                reference.step(1e-4).unwrap();
            }
            let mut last = (f64::INFINITY, 0usize);
            for tol in [1e-2, 1e-3, 1e-4] {
                let mut s = channel(theta);
                let mut c = control(Some(tol), None, f64::INFINITY);
                c.order = s.time_error_order();
                let (mut steps, mut rejected) = (0, 0);
                while s.time() < t_end {
                    let dt = c.plan(s.time(), t_end, s.courant_rate());
                    let st = s.solve_step(dt, &mut crate::fluid::NoCoupling).unwrap();
                    match c.judge(dt, st.time_error) {
                        Verdict::Accept => {
                            s.accept_step(dt);
                            steps += 1;
                        }
                        Verdict::Reject => rejected += 1,
                    }
                }
                assert_eq!(s.time(), t_end);
                let e = max_diff(&s, &reference);
                eprintln!("theta {theta}, tolerance {tol:e}: {steps} steps, {rejected} rejected, error {e:.3e}");
                assert!(
                    e < last.0 && steps > last.1,
                    "theta {theta}, tolerance {tol:e}: error {e:e}, {steps} steps; before {last:?}"
                );
                last = (e, steps);
            }
        }
    }
}
