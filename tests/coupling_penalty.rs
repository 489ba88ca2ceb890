//! Cheap versions of `fbi verify penalty-obstacle` and `penalty-fiber`:
//! the penalty constraint converges like 1/eps, the penalty force
//! converges, the fibre lags the flow by
//! rho A u' / eps; and `fbi verify fibre-shear` in full.

use fbi::coupling::config::BeamForceWeighting;
use fbi::verify::coupling::*;

#[test]
fn obstacle_violation_falls_like_one_over_eps_and_the_force_converges() {
    // 12 x 4 x 4 channel (h = 1/4), a beam of 4 elements, four decades.
    let sweep = obstacle_sweep([12, 4, 4], 4, &[1e2, 1e3, 1e4, 1e5, 1e6]).unwrap();
    let r = obstacle_report("obstacle-small", &sweep);
    assert!(r.passed, "{}", r.to_table());
    // Over the whole sweep too (the smallest eps is already asymptotic here).
    let eps: Vec<f64> = sweep.iter().map(|p| p.eps).collect();
    let v: Vec<f64> = sweep.iter().map(|p| p.violation).collect();
    assert!((log_slope(&eps, &v) + 1.0).abs() < 0.05, "{sweep:?}");
    assert!(sweep.iter().all(|p| p.force_total > 0.0));
}

#[test]
fn fibre_velocity_error_falls_like_one_over_eps() {
    let sweep = fiber_sweep(
        &fiber_case(),
        &[1e2, 1e3, 1e4],
        BeamForceWeighting::EndOfStep,
        Some(0.4),
    )
    .unwrap();
    let r = fiber_report("fiber-small", &sweep);
    assert!(r.passed, "{}", r.to_table());
}

/// `fbi verify fibre-shear` in full (1-2 s): a stiff fibre in simple shear
/// follows cot phi = cot phi_0 + gamma_dot t to 1e-2 rad, straight and
/// centred.
#[test]
fn a_stiff_fibre_in_shear_turns_as_the_slender_body_limit() {
    let r = fibre_shear().unwrap();
    assert!(r.passed, "{}", r.to_table());
}
