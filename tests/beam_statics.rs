//! Cheap versions of the static beam verifications (`fbi verify beam-endmoment`,
//! `beam-tipforce`, `beam-45bend`).

use fbi::beam::system::ElementType;
use fbi::verify::beam::*;

#[test]
fn end_moment_tip_error_falls_like_h4() {
    // lambda = 0.75 (three quarters of a circle), 8 -> 16 elements.
    for el in [ElementType::TorsionFree, ElementType::SimoReissner] {
        let coarse = endmoment_study(el, 8, &[0.75]).unwrap();
        let fine = endmoment_study(el, 16, &[0.75]).unwrap();
        let order = (coarse.tip_error[0] / fine.tip_error[0]).log2();
        println!(
            "{el:?}: tip error {:.3e} -> {:.3e}, order {order:.2}",
            coarse.tip_error[0], fine.tip_error[0]
        );
        assert!(order > 3.5, "{el:?}: order {order}");
        assert!(fine.tip_error[0] < 5e-5);
    }
}

#[test]
fn sr_closes_the_full_circle() {
    let run = endmoment_study(ElementType::SimoReissner, 4, &[0.5, 1.0]).unwrap();
    assert!(run.tip_error[1] < 1e-10, "{:?}", run.tip_error);
}

#[test]
fn tip_force_matches_the_elastica() {
    for el in [ElementType::TorsionFree, ElementType::SimoReissner] {
        let run = tipforce_study(el, 8).unwrap();
        println!("{el:?}: max tip error / L = {:.3e}", run.max_error);
        assert!(run.max_error < 1e-3, "{el:?}: {:?}", run.rows);
    }
}

#[test]
fn bend_45_is_within_one_percent_of_simo_vu_quoc() {
    let run = bend45_study(8).unwrap();
    println!("tips {:?} rel. errors {:?}", run.tips, run.rel_error_svq);
    for e in &run.rel_error_svq {
        assert!(*e < 0.01, "{:?}", run.rel_error_svq);
    }
}
