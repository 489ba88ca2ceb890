//! Newton's method with the consistent tangents converges quadratically.

use fbi::beam::system::ElementType;
use fbi::verify::beam::{convergence_order, newton_study};

#[test]
fn newton_converges_quadratically() {
    for el in [ElementType::TorsionFree, ElementType::SimoReissner] {
        let rep = newton_study(el).unwrap();
        println!("{el:?} residuals:  {:?}", rep.residuals);
        println!("{el:?} increments: {:?}", rep.increments);
        let order = convergence_order(&rep.increments, 1e-13).unwrap();
        assert!(order > 1.8, "{el:?}: order {order}");
        // Each increment is at most a modest multiple of the previous one squared.
        let inc = &rep.increments;
        for k in 1..inc.len() {
            if inc[k] > 1e-13 {
                assert!(
                    inc[k] < 20.0 * inc[k - 1] * inc[k - 1],
                    "{el:?}: increment {k}: {} vs {}",
                    inc[k],
                    inc[k - 1]
                );
            }
        }
    }
}
