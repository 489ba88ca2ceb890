//! Cheap versions of the native fluid verifications (`fbi verify ethier-steinman`,
//! `duct`, `slip-flux`), asserting the same rates and tolerances.

use fbi::fluid::linear::LinearSolverKind;
use fbi::verify::fluid::{duct_run, ethier_steinman_study, slip_bend_fluxes, slip_channel_fluxes};
use nalgebra::Rotation3;

/// Ethier–Steinman on 4^3 and 8^3 (nu = 1, Crank–Nicolson, dt = h/5, t = 0.2):
/// Q1-Q1 velocity L2 rate >= 1.8 and mean-free pressure L2 rate >= 1.0.
/// Measured: velocity 0.266 -> 0.0757 (rate 1.81), pressure 1.24 -> 0.393 (1.65).
#[test]
fn ethier_steinman_rates_on_coarse_meshes() {
    let r = ethier_steinman_study(&[4, 8]).unwrap();
    assert!(r.passed, "{}", r.to_table());
}

/// Square duct, pressure-driven, no-slip walls: flow rate error falls by more
/// than 2x per refinement and is below 1 % at 16x16.
#[test]
fn duct_flow_rate_converges() {
    let q = fbi::fluid::exact::duct_flow_rate(0.5, 1.0, 1.0);
    let e: Vec<f64> = [4, 8, 16]
        .iter()
        .map(|&n| {
            let r = duct_run(n, LinearSolverKind::Auto).unwrap();
            // Inflow equals outflow: the continuity rows sum to int div u = 0.
            assert!((r.flow_rate_inlet - r.flow_rate_outlet).abs() < 1e-10 * q);
            r.relative_error
        })
        .collect();
    assert!(e[2] < 0.01, "{e:?}");
    assert!(e[1] < 0.5 * e[0] && e[2] < 0.5 * e[1], "{e:?}");
}

/// The same duct solved with ILU(0)-GMRES gives the direct solver's answer.
#[test]
fn duct_gmres_matches_direct() {
    let d = duct_run(8, LinearSolverKind::Direct).unwrap();
    let g = duct_run(
        8,
        LinearSolverKind::Gmres {
            restart: 30,
            rtol: 1e-10,
            max_iter: 3000,
        },
    )
    .unwrap();
    assert!(
        (d.flow_rate_outlet - g.flow_rate_outlet).abs() < 1e-8 * d.flow_rate_outlet,
        "{d:?} {g:?}"
    );
}

/// Slip on all lateral walls: what enters leaves, also with the channel
/// rotated so that the walls are not coordinate planes (edges carry two
/// normal constraints).
#[test]
fn slip_walls_conserve_flux() {
    for rot in [
        Rotation3::identity(),
        Rotation3::from_euler_angles(0.3, -0.5, 0.8),
    ] {
        let (qi, qo, _) = slip_channel_fluxes([9, 3, 3], rot).unwrap();
        assert!(qi > 0.5, "inflow {qi}");
        assert!(((qo - qi) / qi).abs() < 1e-8, "inflow {qi} outflow {qo}");
    }
}

/// Curved slip walls (quarter-annulus bend): with consistent nodal normals
/// the walls carry no flux and the outflow equals the inflow.
#[test]
fn curved_slip_walls_conserve_flux() {
    let (qi, qo, q_in_wall, q_out_wall) = slip_bend_fluxes([8, 3, 2]).unwrap();
    assert!(qi > 0.5, "inflow {qi}");
    assert!(((qo - qi) / qi).abs() < 1e-8, "inflow {qi} outflow {qo}");
    assert!(
        q_in_wall.abs() < 1e-9 * qi && q_out_wall.abs() < 1e-9 * qi,
        "{q_in_wall} {q_out_wall}"
    );
}
