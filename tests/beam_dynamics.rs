//! Cheap versions of `fbi verify beam-energy` and `beam-dynamics`.

use fbi::beam::system::ElementType;
use fbi::verify::beam::*;

#[test]
fn linear_vibration_conserves_energy_to_round_off() {
    for (el, steps) in [
        (ElementType::TorsionFree, 400),
        (ElementType::SimoReissner, 200),
    ] {
        let e = linear_vibration_study(el, 0.05, steps).unwrap();
        println!("{el:?}: max relative energy error over {steps} steps: {e:.3e}");
        assert!(e < 1e-10, "{el:?}: {e}");
    }
}

#[test]
fn nonlinear_swing_energy_error_is_second_order() {
    let e1 = swing_study(ElementType::TorsionFree, 0.05, 5.0).unwrap();
    let e2 = swing_study(ElementType::TorsionFree, 0.025, 5.0).unwrap();
    println!(
        "swing energy error {e1:.3e} -> {e2:.3e}, ratio {:.2}",
        e1 / e2
    );
    assert!(e1 < 0.05);
    assert!(e1 / e2 > 3.5 && e1 / e2 < 4.5, "ratio {}", e1 / e2);
}

#[test]
fn right_angle_cantilever_first_swing() {
    // Simo & Vu-Quoc's discretisation (5 elements per leg, dt = 0.25) up to t = 12.
    let run = rightangle_study(5, 0.25, 12.0).unwrap();
    let (t_tip, z_tip) = run.extremum(2, 2.0, 11.0, true);
    let (t_elbow, z_elbow) = run.extremum(1, 5.0, 12.0, false);
    let (e_min, e_max) = run.energy_after_pulse;
    println!("tip max {z_tip:.3} at {t_tip}, elbow min {z_elbow:.3} at {t_elbow}, energy {e_min:.4}..{e_max:.4}");
    // Le et al. 2012 Fig. 3: tip max 8.2; Exudyn (converged): tip max at t = 7.44, elbow min -4.06 at 10.87.
    assert!(
        ((z_tip - LE2012_TIP.0) / LE2012_TIP.0).abs() < 0.05,
        "{z_tip}"
    );
    assert!(
        ((t_tip - EXUDYN_TIP_MAX.0) / EXUDYN_TIP_MAX.0).abs() < 0.02,
        "{t_tip}"
    );
    assert!(
        ((z_elbow - EXUDYN_ELBOW_MIN.1) / EXUDYN_ELBOW_MIN.1).abs() < 0.05,
        "{z_elbow}"
    );
    assert!(
        ((t_elbow - EXUDYN_ELBOW_MIN.0) / EXUDYN_ELBOW_MIN.0).abs() < 0.02,
        "{t_elbow}"
    );
    assert!((e_max - e_min) / e_max < 0.02);
}

#[test]
fn right_angle_cantilever_linear_modes_match_an_independent_frame_model() {
    let m = rightangle_modes_study(5, 40, rightangle_props(), 6).unwrap();
    println!("{m:?}");
    for (k, d) in m.rel_diff.iter().enumerate() {
        assert!(
            *d < 1e-4,
            "mode {k}: SR {} vs frame {}",
            m.sr[k],
            m.frame[k]
        );
    }
}
