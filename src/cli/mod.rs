//! The `fbi` command line: argument parsing (clap) and dispatch to the
//! library's stages. Errors are reported once, with context, and map to a
//! non-zero exit code; nothing here panics on bad input.

use std::path::PathBuf;

mod mesh;
mod openfoam;

use clap::{Parser, Subcommand};

use crate::report::Report;

/// Exit code for a failed verification/benchmark (checks not met).
pub const EXIT_CHECKS_FAILED: i32 = 1;
/// Exit code for an error (bad input, I/O, solver failure).
pub const EXIT_ERROR: i32 = 2;

#[derive(Parser, Debug)]
#[command(
    name = "fbi",
    version,
    about = "Fluid-beam interaction: 1D beams embedded in 3D incompressible flow"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a case directory (fluid, beams, coupling as the case defines).
    Run {
        case: PathBuf,
        /// Override controlDict's endTime.
        #[arg(long)]
        end_time: Option<f64>,
        /// Fluid solver: the native FEM or OpenFOAM (pimpleFoam + beam sidecar).
        #[arg(long, value_enum, default_value_t = Fluid::Native)]
        fluid: Fluid,
        /// OpenFOAM only: MPI ranks (decomposePar + mpirun when > 1).
        #[arg(long, default_value_t = 1)]
        np: usize,
        /// OpenFOAM only: exchange transport between the fvOption and the sidecar.
        #[arg(long, default_value = "pipe")]
        exchange: crate::sidecar::Mode,
        /// Native only: print where the time went (assembly, linear solves,
        /// Newton, search, segmentation, integration, beams, output) and
        /// the peak memory; always written to fbi/native/profile.json.
        #[arg(long)]
        profile: bool,
        /// Native only: continue from a written time, `latest` or a time
        /// (state from fbi/native/restart/; monitor.csv and run.pvd are
        /// appended to).
        #[arg(long, value_name = "latest|TIME")]
        restart: Option<crate::run::RestartAt>,
    },
    /// Serve an OpenFOAM run started by hand as its beam sidecar (the case's
    /// fvOptions must have an fbiMomentumSource entry).
    Sidecar { case: PathBuf },
    /// Compare the native and the OpenFOAM path on a case (runs what has no
    /// results yet): L2 differences, line profiles, an SVG plot.
    Compare {
        case: PathBuf,
        #[arg(long)]
        json: bool,
        /// Run both paths again even when results exist.
        #[arg(long)]
        rerun: bool,
        /// End time of runs started here; later outputs are not compared.
        #[arg(long)]
        end_time: Option<f64>,
        /// MPI ranks of an OpenFOAM run started here.
        #[arg(long, default_value_t = 1)]
        np: usize,
    },
    /// Build the native mesh of a case from system/blockMeshDict and print its size.
    Mesh {
        case: PathBuf,
        /// Print {"cells", "points", "patches": {name: faces}} as one JSON line.
        #[arg(long)]
        json: bool,
        /// Also write constant/polyMesh for OpenFOAM.
        #[arg(long)]
        write_polymesh: bool,
    },
    /// Run a verification against a reference solution.
    Verify {
        /// Verification name; `fbi verify list` lists them.
        name: String,
        #[arg(long)]
        json: bool,
    },
    /// Run a benchmark (run time against error).
    Bench {
        /// Benchmark name; `fbi bench list` lists them.
        name: String,
        #[arg(long)]
        json: bool,
    },
    /// OpenFOAM file utilities.
    Foam {
        #[command(subcommand)]
        command: FoamCommand,
    },
}

/// Which fluid solver `fbi run` uses.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fluid {
    Native,
    Openfoam,
}

#[derive(Subcommand, Debug)]
pub enum FoamCommand {
    /// Parse every OpenFOAM dictionary file under DIR and report parsed/failed/skipped.
    ParseCheck {
        dir: PathBuf,
        #[arg(long)]
        json: bool,
    },
}

/// A named verification or benchmark.
pub struct Task {
    pub name: &'static str,
    pub about: &'static str,
    pub run: fn() -> anyhow::Result<Report>,
}

/// Every `fbi verify` task, gathered from the modules that own them.
pub fn verifications() -> Vec<Task> {
    let mut v = vec![
        Task {
            name: "ethier-steinman",
            about: "fluid: Ethier-Steinman exact 3D unsteady NS, L2 rates on 4^3..16^3",
            run: crate::fluid::verify::ethier_steinman,
        },
        Task {
            name: "duct",
            about: "fluid: square-duct Poiseuille flow rate vs series, 4x4..16x16",
            run: crate::fluid::verify::duct,
        },
        Task {
            name: "slip-flux",
            about: "fluid: slip walls (flat, rotated, curved) conserve the channel flux",
            run: crate::fluid::verify::slip_flux,
        },
    ];
    v.extend(crate::beam::verify::tasks());
    v.push(Task {
        name: "penalty-obstacle",
        about: "coupling: obstacle in steady flow, violation ~ 1/eps, force converges; 4C tip-node check at eps 1e13",
        run: crate::coupling::verify::penalty_obstacle,
    });
    v.push(Task {
        name: "penalty-fiber",
        about: "coupling: free light fibre in oscillating pseudo-1D flow, velocity error ~ 1/eps",
        run: crate::coupling::verify::penalty_fiber,
    });
    v.push(Task {
        name: "lattice-segments",
        about: "coupling: paper-sized rotating lattice (1,200 elements, 114,688 hexes), segments per step over a quarter turn",
        run: crate::coupling::verify::lattice_segments,
    });
    v
}

/// Every `fbi bench` task.
pub fn benchmarks() -> Vec<Task> {
    vec![
        Task {
            name: "segmentation",
            about: "coupling geometry per step: search + segmentation + Gauss points, 1,200 elements in 114,688 hexes",
            run: crate::coupling::bench::bench_segmentation,
        },
        Task {
            name: "exchange",
            about: "round trip of one step's sidecar exchange, pipe and file mode",
            run: crate::sidecar::bench::exchange,
        },
        Task {
            name: "fluid-step",
            about: "fluid: time/iterations/memory per step, obstacle 24x8x8 and 48x16x16, former vs default solver (96x32x32 alone with FBI_FLUID_BENCH_LARGE=1)",
            run: crate::fluid::bench::bench_fluid_step,
        },
        Task {
            name: "fluid-linearisation",
            about: "fluid: velocity error vs a tight reference and time per step of Newton, inexact/lagged Newton and 1-2 linearised solves per step (obstacle 24x8x8, 48x16x16)",
            run: crate::fluid::bench::bench_fluid_linearisation,
        },
        Task {
            name: "coupling-cost",
            about: "coupling: search + segmentation + integration per step, paper-size lattice (114,688 hexes, 1,200 elements) over the quarter turn; vs the fluid solve at default size",
            run: crate::run::bench::coupling_cost,
        },
        Task {
            name: "obstacle-convergence",
            about: "obstacle: steady u_x along the line through the beam at h = 1/4, 1/8, 1/16, 1/32 (FBI_BENCH_OBSTACLE_32=0: to 1/16), native and OpenFOAM, L2 error vs finest, time, memory; CSV + SVG",
            run: crate::run::bench::obstacle_convergence,
        },
        Task {
            name: "mesh-channel96",
            about: "build, write, read the paper's 96x32x32 channel mesh; vs blockMesh",
            run: crate::foam::blockmesh::bench::channel96,
        },
        Task {
            name: "amg",
            about: "smoothed-aggregation AMG-PCG on the Q1 Laplacian of the 96x32x32 channel (and 48x16x16, 24x8x8), against Jacobi/ILU(0)",
            run: crate::linalg::bench::bench_amg,
        },
        Task {
            name: "amg-saddle",
            about: "block preconditioner (AMG Schur) + FGMRES on a synthetic Q1-Q1 PSPG Stokes system, 24x8x8 to 96x32x32",
            run: crate::linalg::bench::bench_saddle,
        },
        Task { name: "step-cost", about: "obstacle 96x32x32: wall time per step (first, median) and peak memory, native vs OpenFOAM side by side (FBI_BENCH_STEP_NATIVE/OPENFOAM steps, FBI_BENCH_STEP_SMALL=1: 24x8x8)", run: crate::run::bench::bench_step_cost },
        Task { name: "stability", about: "stress suite: penalty, time step, viscosity, beam stiffness, fibre density sweeps; divergence detected and reported, no silent NaN", run: crate::stability::bench_stability },
    ]
}

/// Parses arguments, runs, and returns the process exit code.
pub fn main() -> i32 {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            EXIT_ERROR
        }
    }
}

fn dispatch(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        Command::Verify { name, json } => run_task("verify", &verifications(), &name, json),
        Command::Bench { name, json } => run_task("bench", &benchmarks(), &name, json),
        Command::Run { fluid: Fluid::Openfoam, restart: Some(_), .. } => {
            anyhow::bail!("--restart is for the native path; OpenFOAM restarts from its own time directories (startFrom latestTime)")
        }
        Command::Run { case, end_time, fluid: Fluid::Openfoam, np, exchange, .. } => openfoam::run(&case, end_time, np, exchange),
        Command::Sidecar { case } => openfoam::sidecar(&case),
        Command::Compare { case, json, rerun, end_time, np } => openfoam::compare(&case, json, rerun, end_time, np),
        Command::Run { case, end_time, profile, restart, .. } => {
            let opts = crate::run::RunOptions {
                end_time,
                restart,
                progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
            };
            crate::run::install_stop_handler();
            let s = crate::run::run_case(&case, &opts)?;
            println!(
                "{}: {} steps to t = {}, {} cells, {} outputs in {} ({:.1} s)",
                s.case.display(),
                s.steps,
                s.end_time,
                s.cells,
                s.written,
                s.output.display(),
                s.wall_seconds
            );
            if let Some(t) = s.restarted_from {
                println!("restarted from t = {t} ({} steps recomputed to reach it)", s.replayed_steps);
            }
            if let Some((lo, hi)) = s.segments_range {
                println!(
                    "coupling: {lo}..{hi} segments, geometry rebuilt in {} steps and reused in {}, {:.2e} s/step geometry vs {:.2e} s/step fluid",
                    s.geometry_rebuilt_steps, s.geometry_reused_steps, s.mean_coupling_seconds, s.mean_fluid_seconds
                );
            }
            if profile {
                print!("{}", s.profile.table());
            }
            if let Some(sig) = s.interrupted {
                eprintln!(
                    "{}: stopped by signal {sig} after step {} (t = {}); that step is written",
                    s.case.display(),
                    s.steps,
                    s.end_time
                );
                return Ok(128 + sig);
            }
            Ok(0)
        }
        Command::Mesh {
            case,
            json,
            write_polymesh,
        } => mesh::run(&case, json, write_polymesh),
        Command::Foam {
            command: FoamCommand::ParseCheck { dir, json },
        } => foam_parse_check(&dir, json),
    }
}

fn foam_parse_check(dir: &std::path::Path, json: bool) -> anyhow::Result<i32> {
    use anyhow::Context;
    let opts = crate::foam::ParseOptions::default();
    let r = crate::foam::check::parse_check(dir, &opts)
        .with_context(|| format!("{}: cannot walk", dir.display()))?;
    for f in &r.expected {
        println!("EXPECTED {f}");
    }
    for f in &r.failures {
        println!("FAILED {f}");
    }
    println!(
        "parsed {}, failed {}, skipped {} (binary), expected failures {} (invalid as shipped, see EXPECTED lines)",
        r.parsed, r.failed, r.skipped, r.expected_failures
    );
    if json {
        let line = serde_json::json!({
            "parsed": r.parsed,
            "failed": r.failed,
            "skipped": r.skipped,
            "expected_failures": r.expected_failures,
            "expected": r.expected,
            "failures": r.failures,
        });
        println!("{line}");
    }
    Ok(if r.failed > 0 { EXIT_CHECKS_FAILED } else { 0 })
}

fn run_task(kind: &str, tasks: &[Task], name: &str, json: bool) -> anyhow::Result<i32> {
    if name == "list" {
        for t in tasks {
            println!("{:24} {}", t.name, t.about);
        }
        return Ok(0);
    }
    let Some(task) = tasks.iter().find(|t| t.name == name) else {
        let names: Vec<&str> = tasks.iter().map(|t| t.name).collect();
        anyhow::bail!("unknown {kind} task '{name}'; known: {}", names.join(", "));
    };
    let report = (task.run)()?;
    if json {
        println!("{}", report.to_json_line());
    } else {
        print!("{}", report.to_table());
    }
    Ok(if report.passed { 0 } else { EXIT_CHECKS_FAILED })
}
