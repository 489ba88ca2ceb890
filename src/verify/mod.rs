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

use std::path::PathBuf;

use crate::report::Task;

/// Where a verification's figures and JSON go: `$FBI_VERIFY_DIR/NAME` or
/// `./fbi-verify/NAME`.
pub fn verify_dir(name: &str) -> PathBuf {
    std::env::var_os("FBI_VERIFY_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("fbi-verify"))
        .join(name)
}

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
        name: "4c-fluid-obstacle",
        about: "coupling: 4C's fbi_fluid_obstacle (beamToFluid, eps 1e13): fluid velocity at the beam tip node",
        run: coupling::fourc_fluid_obstacle,
    });
    v.push(Task {
        name: "4c-twoway-obstacle",
        about: "coupling: 4C's fbi_twoway_obstacle (two-way, eps 10): fluid velocity and beam tip displacement",
        run: coupling::fourc_twoway_obstacle,
    });
    v.push(Task {
        name: "4c-reissnerbeam-solidcoupling",
        about: "coupling: 4C's fbi_reissnerbeam_solidcoupling (fluidToBeam, SR beam, CN impulsive start)",
        run: coupling::fourc_reissnerbeam_solidcoupling,
    });
    v.push(Task {
        name: "4c-mortar-solidcoupling",
        about: "coupling: 4C's fbi_mortar_solidcoupling (as GPTS: equal forces in a uniform stream)",
        run: coupling::fourc_mortar_solidcoupling,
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
