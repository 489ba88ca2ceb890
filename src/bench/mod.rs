//! The benchmark harness: every `fbi bench NAME` case, each measuring run
//! time and peak memory together with the error they buy.
//!
//! The harness sits above the solvers: it imports `beam`, `fluid`,
//! `coupling`, `run`, `sidecar` freely; none of them imports it
//! (`tests/layering.rs`).

pub mod blockmesh_tutorials;
pub mod exchange;
pub mod fluid;
pub mod linalg;
pub mod mesh;
pub mod scenes;
pub mod segmentation;
pub mod stability;

use std::path::PathBuf;

use crate::report::Task;

/// Every `fbi bench` task, in the order `fbi bench list` prints them.
pub fn tasks() -> Vec<Task> {
    vec![
        Task {
            name: "segmentation",
            about: "coupling geometry per step: search + segmentation + Gauss points, 1,200 elements in 114,688 hexes",
            run: segmentation::bench_segmentation,
        },
        Task {
            name: "exchange",
            about: "round trip of one step's sidecar exchange, pipe and file mode",
            run: exchange::exchange,
        },
        Task {
            name: "fluid-step",
            about: "fluid: time/iterations/memory per step, obstacle 24x8x8 and 48x16x16, former vs default solver (96x32x32 alone with FBI_FLUID_BENCH_LARGE=1)",
            run: fluid::bench_fluid_step,
        },
        Task {
            name: "fluid-linearisation",
            about: "fluid: velocity error vs a tight reference and time per step of Newton, inexact/lagged Newton and 1-2 linearised solves per step (obstacle 24x8x8, 48x16x16)",
            run: fluid::bench_fluid_linearisation,
        },
        Task {
            name: "coupling-cost",
            about: "coupling: search + segmentation + integration per step, paper-size lattice (114,688 hexes, 1,200 elements) over the quarter turn; vs the fluid solve at default size",
            run: scenes::coupling_cost,
        },
        Task {
            name: "obstacle-convergence",
            about: "obstacle: steady u_x along the line through the beam at h = 1/4, 1/8, 1/16, 1/32 (FBI_BENCH_OBSTACLE_32=0: to 1/16), native and OpenFOAM, L2 error vs finest, time, memory; CSV + SVG",
            run: scenes::obstacle_convergence,
        },
        Task {
            name: "obstacle-front",
            about: "obstacle t = 0.5: rms/max u_x error on four lines against the body-fitted reference vs wall time, CPU time, memory; native (tau with/without dt), OpenFOAM path, porosity stand-in at h = 1/8 .. 1/32, dt = 1e-3 .. 5e-2 (45 runs, ~1.2 h; FBI_BENCH_FRONT_N/DT/PATHS/TAU/NP/STEADY pick a product, FBI_BENCH_FRONT_REUSE=1 reuses earlier runs); CSV + JSON + SVG",
            run: scenes::obstacle_front,
        },
        Task {
            name: "coupling-models",
            about: "line vs crossSection coupling on a cylinder in a box (Re 2, steady, native), h = 2d .. d/4 (FBI_BENCH_CM_N), rms u_x error on three lines and drag per length against a body-fitted simpleFoam reference; CSV + JSON + SVG",
            run: scenes::coupling_models,
        },
        Task {
            name: "blockmesh-tutorials",
            about: "fbi's blockMesh vs OpenFOAM's blockMesh on every system/blockMeshDict of the OpenFOAM tutorials: identical / differing / refused by either, with reasons (FBI_BENCH_TUTORIALS_FILTER=SUBSTRING); CSV + JSON + SVG/PNG",
            run: blockmesh_tutorials::blockmesh_tutorials,
        },
        Task {
            name: "mesh-channel96",
            about: "build, write, read the paper's 96x32x32 channel mesh; vs blockMesh",
            run: mesh::channel96,
        },
        Task {
            name: "amg",
            about: "smoothed-aggregation AMG-PCG on the Q1 Laplacian of the 96x32x32 channel (and 48x16x16, 24x8x8), against Jacobi/ILU(0)",
            run: linalg::bench_amg,
        },
        Task {
            name: "amg-saddle",
            about: "block preconditioner (AMG Schur) + FGMRES on a synthetic Q1-Q1 PSPG Stokes system, 24x8x8 to 96x32x32",
            run: linalg::bench_saddle,
        },
        Task { name: "step-cost", about: "obstacle 96x32x32: wall time per step (first, median) and peak memory, native vs OpenFOAM side by side (FBI_BENCH_STEP_NATIVE/OPENFOAM steps, FBI_BENCH_STEP_SMALL=1: 24x8x8)", run: scenes::bench_step_cost },
        Task {
            name: "suspension",
            about: "fibre suspension 48x16x16 (fluidToBeam): beams + coupling ms per step for N = 10 .. 10,000 fibres, power-law exponent, us per fibre per step, peak memory per fibre (FBI_BENCH_SUSPENSION_N, _STEPS)",
            run: scenes::bench_suspension,
        },
        Task { name: "stability", about: "stress suite: penalty, time step, viscosity, beam stiffness, fibre density sweeps; divergence detected and reported, no silent NaN (FBI_STABILITY_KEEP=1 keeps the run directories)", run: stability::bench_stability },
    ]
}

/// Where benchmarks write their files: `$FBI_BENCH_DIR/NAME` or `./fbi-bench/NAME`.
pub fn bench_dir(name: &str) -> PathBuf {
    std::env::var_os("FBI_BENCH_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("fbi-bench"))
        .join(name)
}

/// The 1-minute load average (how shared the machine was).
pub fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}
