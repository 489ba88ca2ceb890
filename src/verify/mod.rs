//! The verification harness: every `fbi verify NAME` case, each a worked
//! example that sets up a problem with a known answer (an exact solution,
//! a series, a published value), runs the solvers on it and compares.
//!
//! The harness sits above the solvers: it imports `beam`, `fluid`,
//! `coupling`, `run` freely; none of them imports it (`tests/layering.rs`).

pub mod beam;
pub mod cases;
pub mod coupling;
pub mod fluid;

use crate::report::Task;

/// Every `fbi verify` task, in the order `fbi verify list` prints them.
pub fn tasks() -> Vec<Task> {
    let mut v = vec![
        Task {
            name: "ethier-steinman",
            about: "fluid: Ethier-Steinman exact 3D unsteady NS, L2 rates on 4^3..16^3",
            run: fluid::ethier_steinman,
        },
        Task {
            name: "duct",
            about: "fluid: square-duct Poiseuille flow rate vs series, 4x4..16x16",
            run: fluid::duct,
        },
        Task {
            name: "slip-flux",
            about: "fluid: slip walls (flat, rotated, curved) conserve the channel flux",
            run: fluid::slip_flux,
        },
    ];
    v.extend(beam::tasks());
    v.push(Task {
        name: "penalty-obstacle",
        about: "coupling: obstacle in steady flow, violation ~ 1/eps, force converges; 4C tip-node check at eps 1e13",
        run: coupling::penalty_obstacle,
    });
    v.push(Task {
        name: "penalty-fiber",
        about: "coupling: free light fibre in oscillating pseudo-1D flow, velocity error ~ 1/eps",
        run: coupling::penalty_fiber,
    });
    v.push(Task {
        name: "fibre-shear",
        about: "coupling: stiff free fibre in prescribed simple shear turns as Jeffery's slender-body limit, cot phi = cot phi_0 + gamma_dot t",
        run: coupling::fibre_shear,
    });
    v.push(Task {
        name: "lattice-segments",
        about: "coupling: paper-sized rotating lattice (1,200 elements, 114,688 hexes), segments per step over a quarter turn",
        run: coupling::lattice_segments,
    });
    v
}
