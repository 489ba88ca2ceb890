//! The beam API the coupling layer uses: external forces and stiffness per
//! Newton iteration, state save/restore, current Hermite elements.

use fbi::beam::cases::*;
use fbi::beam::system::*;
use fbi::beam::TimeFunction;

fn cantilever_tf() -> BeamSystem {
    cantilever(ElementType::TorsionFree, 6, 1.0, props(1e4, 1.0, 1.0)).unwrap()
}

#[test]
fn hook_force_equals_point_force() {
    let mut a = cantilever_tf();
    let tipn = tip(&a);
    let nd = a.beam(0).nodes[tipn.node];
    let mut c = a.conditions().clone();
    c.point_forces.push(PointForce {
        node: nd,
        force: [0.0, -2.0, 0.5],
        f: TimeFunction::constant(1.0),
    });
    a.set_conditions(c);
    a.solve_static(1.0).unwrap();

    let mut b = cantilever_tf();
    let mut calls = 0;
    let mut hook = |_: &BeamSystem, _: &BeamState, ext: &mut External| {
        calls += 1;
        ext.force[nd.pos + 1] = -2.0;
        ext.force[nd.pos + 2] = 0.5;
    };
    b.solve_static_with(1.0, &mut hook).unwrap();
    assert!(calls > 2);
    let (pa, pb) = (a.node_position(tipn), b.node_position(tipn));
    for i in 0..3 {
        assert!((pa[i] - pb[i]).abs() < 1e-12, "{pa:?} vs {pb:?}");
    }
    // The Hermite element of the last element ends at the tip.
    let e = b.element_hermite(b.elements().len() - 1, b.state());
    assert!((e.r(1.0)[1] - pb[1]).abs() < 1e-14);
    assert_eq!(b.element_centreline_dofs(b.elements().len() - 1)[6], nd.pos);
}

#[test]
fn velocity_penalty_with_its_derivative_converges_and_damps() {
    // A penalty f = -eps int H^T H v ds (the K_BB term against a fluid at rest),
    // assembled from the current Hermite elements, with d f / d v = -eps K_BB.
    let mut sys = cantilever_tf();
    let eps = 0.5;
    let mut st = sys.state().clone();
    for nd in sys.beam(0).nodes.clone() {
        let s = sys.x0()[nd.pos];
        st.v[nd.pos + 1] = 0.1 * s * s;
        st.v[nd.tan + 1] = 0.2 * s;
    }
    sys.set_state(st);
    let kbb: Vec<(usize, usize, f64)> = (0..sys.elements().len())
        .flat_map(|e| {
            let m = fbi::beam::centreline::mass_matrix(sys.element(e).reference(), eps);
            let dofs = sys.element_centreline_dofs(e);
            (0..12).flat_map(move |i| (0..12).map(move |j| (dofs[i], dofs[j], m[(i, j)])))
        })
        .collect();
    let mut hook = |_: &BeamSystem, s: &BeamState, ext: &mut External| {
        for &(i, j, v) in &kbb {
            ext.force[i] -= v * s.v[j];
            ext.d_force_d_v.push((i, j, -v));
        }
    };
    let energy = |s: &BeamSystem| s.kinetic_energy(s.state()) + s.strain_energy(s.state());
    let mut e_prev = energy(&sys);
    let e0 = e_prev;
    for _ in 0..40 {
        let rep = sys.step_with(0.02, &mut hook).unwrap();
        assert!(
            rep.iterations <= 4,
            "Newton needed {} iterations: {:?}",
            rep.iterations,
            rep.residuals
        );
        let e = energy(&sys);
        assert!(e < e_prev, "energy must decrease under the damping penalty");
        e_prev = e;
    }
    assert!(e_prev < 0.9 * e0);
}

#[test]
fn repeated_coupled_step_from_a_saved_state_is_identical() {
    let mut sys = cantilever_tf();
    let nd = sys.beam(0).nodes[6];
    let saved = sys.state().clone();
    let mut hook = |_: &BeamSystem, _: &BeamState, ext: &mut External| ext.force[nd.pos + 2] = 1.0;
    sys.step_with(0.01, &mut hook).unwrap();
    let once = sys.state().clone();
    sys.set_state(saved);
    sys.step_with(0.01, &mut hook).unwrap();
    assert_eq!(&once, sys.state());
    assert!(sys.node_velocity(NodeRef { beam: 0, node: 6 })[2] > 0.0);
}
