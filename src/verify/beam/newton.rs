//! `fbi verify beam-newton`: quadratic convergence of Newton's method.
//!
//! Problem: one static load step (5 % load increase) of a bent cantilever in
//! the asymptotic range of Newton's method ([`newton_study`]).
//! Reference: a consistent tangent gives order 2.
//! Checked: the order estimated from the last three increments above
//! round-off ([`convergence_order`]) is >= 1.8 for TF and SR
//! ([`verify_newton`]).

use crate::beam::cases::*;
use crate::beam::system::*;
use crate::function::TimeFunction;
use crate::beam::BeamError;
use crate::report::{Check, Report};

use super::element_name;

/// Estimated convergence order from a residual history: the order of the
/// last triple r_{k-1}, r_k, r_{k+1} with r_{k+1} above `floor` and
/// r_{k+1} < r_k < r_{k-1}: log(r_{k+1}/r_k) / log(r_k/r_{k-1}).
pub fn convergence_order(res: &[f64], floor: f64) -> Option<f64> {
    (2..res.len())
        .rev()
        .find(|&k| res[k] > floor && res[k] < res[k - 1] && res[k - 1] < res[k - 2])
        .map(|k| (res[k] / res[k - 1]).ln() / (res[k - 1] / res[k - 2]).ln())
}

/// Residual and increment history of one static load step in the asymptotic range of
/// Newton's method: cantilever L = 1, EI = 1, EA = GA = 100 bent by a dead
/// tip force t (0, -2, 1) to t = 1, then the load raised by 5 % in one
/// step, iterated until the round-off floor.
pub fn newton_study(el: ElementType) -> Result<StepReport, BeamError> {
    let mut sys = cantilever(el, 8, 1.0, props(100.0, 1.0, 1.0))?;
    let tipn = tip(&sys);
    let mut c = sys.conditions().clone();
    c.point_forces.push(PointForce {
        node: sys.beam(0).nodes[tipn.node],
        force: [0.0, -2.0, 1.0],
        f: TimeFunction::proportional(1.0),
    });
    sys.set_conditions(c);
    sys.run_static(4, 1.0)?;
    let mut np = sys.newton_params();
    np.residual_tol = 1e-15;
    np.increment_tol = 0.0;
    np.max_iterations = 12;
    np.max_halvings = 0;
    np.max_iterations = 6;
    sys.set_newton_params(np);
    let mut rep = StepReport::default();
    let mut hook = |_: &BeamSystem, _: &BeamState, _: &mut External| {};
    match sys.newton_history(1.05, &mut hook, &mut rep) {
        Ok(()) | Err(BeamError::NotConverged { .. }) => Ok(rep),
        Err(e) => Err(e),
    }
}

/// `beam-newton`: Newton's method with the consistent tangents converges
/// quadratically: the order estimated from the last three Newton
/// increments above round-off is ~2 (the increments measure the error;
/// residual norms of this stiff system mix axial and bending scales).
pub fn verify_newton() -> anyhow::Result<Report> {
    let mut r = Report::new("beam-newton");
    for el in [ElementType::TorsionFree, ElementType::SimoReissner] {
        let h = newton_study(el)?;
        let order = convergence_order(&h.increments, 1e-13).unwrap_or(f64::NAN);
        r.check(Check::at_least(
            format!("{} convergence order (increments)", element_name(el)),
            order,
            1.8,
        ));
        r.detail(&format!("{}_residuals", element_name(el)), &h.residuals);
        r.detail(&format!("{}_increments", element_name(el)), &h.increments);
    }
    Ok(r)
}
