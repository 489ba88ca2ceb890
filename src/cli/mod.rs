//! The `fbi` command line: argument parsing (clap) and dispatch to the
//! library's stages. Errors are reported once, with context, and map to a
//! non-zero exit code; nothing here panics on bad input.

use std::path::PathBuf;

mod mesh;
mod openfoam;

use clap::{Parser, Subcommand};

use crate::report::Task;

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
        /// The case directory (system/, constant/, 0/ as for OpenFOAM);
        /// output goes to CASE/fbi/native or CASE/fbi/openfoam.
        case: PathBuf,
        /// Override controlDict's endTime (a finite time).
        #[arg(long, value_parser = finite_time)]
        end_time: Option<f64>,
        /// Fluid solver: the native FEM or OpenFOAM (pimpleFoam + beam sidecar).
        #[arg(long, value_enum, default_value_t = Fluid::Native)]
        fluid: Fluid,
        /// OpenFOAM only: MPI ranks (decomposePar + mpirun when > 1).
        #[arg(long, default_value_t = 1)]
        np: usize,
        /// OpenFOAM only: exchange transport between the fvOption and the
        /// sidecar: `pipe` (named pipes, the fastest) or `file` (files
        /// renamed into place, where FIFOs are unavailable).
        #[arg(long, default_value = "pipe", value_parser = ["pipe", "file"])]
        exchange: String,
        /// Native only: print where the time went (assembly, linear solves,
        /// Newton, search, segmentation, integration, beams, output) and
        /// the peak memory; always written to fbi/native/profile.json.
        #[arg(long)]
        profile: bool,
        /// Continue from a written time, `latest` or a time: native, from
        /// fbi/native/restart/ (monitor.csv and run.pvd appended to);
        /// OpenFOAM, from its time directory (controlDict's startFrom set
        /// for the run) and the beams' state saved there in
        /// fbi/openfoam/restart/ (monitor.csv and beams.pvd appended to).
        #[arg(long, value_name = "latest|TIME")]
        restart: Option<crate::run::RestartAt>,
        /// OpenFOAM only: a pre-step of the case run before the solver
        /// (after blockMesh, which fbi runs only when there is no
        /// constant/polyMesh), repeatable, in order: an OpenFOAM utility
        /// with arguments (`--prepare topoSet`), run with `-case CASE`, or a
        /// script by its path (`--prepare ./Allrun.pre`), run in the case.
        #[arg(long, value_name = "STEP")]
        prepare: Vec<String>,
        /// Native only: run even when the memory estimate (printed at the
        /// start, from the mesh size and the linear solver) exceeds the
        /// available memory (MemAvailable).
        #[arg(long)]
        no_memory_check: bool,
    },
    /// Serve an OpenFOAM run started by hand as its beam sidecar (the case's
    /// fvOptions must have an fbiMomentumSource entry).
    Sidecar {
        /// The OpenFOAM case directory.
        case: PathBuf,
    },
    /// Compare the native and the OpenFOAM path on a case (runs what has no
    /// results yet): L2 differences, line profiles, an SVG plot.
    Compare {
        /// The case directory run on both paths.
        case: PathBuf,
        #[arg(long)]
        json: bool,
        /// Run both paths again even when results exist.
        #[arg(long)]
        rerun: bool,
        /// End time of runs started here; later outputs are not compared.
        #[arg(long, value_parser = finite_time)]
        end_time: Option<f64>,
        /// MPI ranks of an OpenFOAM run started here.
        #[arg(long, default_value_t = 1)]
        np: usize,
        /// A copy of the case on a finer mesh: both paths run there too and
        /// each path's change under refinement is reported next to the
        /// native-OpenFOAM difference.
        #[arg(long)]
        refined: Option<PathBuf>,
    },
    /// Plot monitor columns over time: CASE/fbi/native/monitor.csv (or
    /// fbi/openfoam/) to monitor.svg and monitor.png next to it, one panel
    /// per column; and the run's profile.json (`fbi run --profile`), when
    /// there is one, as a bar chart of its stage times (profile.svg/.png).
    Plot {
        /// The case directory of a run.
        case: PathBuf,
        /// Columns to plot (comma-separated); default: max_u and the
        /// iteration, violation and wall-time columns the monitor has.
        #[arg(long, value_delimiter = ',')]
        columns: Vec<String>,
        /// Plot the OpenFOAM path's monitor.
        #[arg(long)]
        openfoam: bool,
    },
    /// Build the native mesh of a case from system/blockMeshDict and print its size.
    Mesh {
        /// The case directory (its system/blockMeshDict).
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
        /// The directory searched (recursively) for OpenFOAM files.
        dir: PathBuf,
        #[arg(long)]
        json: bool,
    },
}

/// A time given on the command line: a finite number (`inf` would run
/// forever, `nan` never end).
fn finite_time(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(t) if t.is_finite() => Ok(t),
        Ok(t) => Err(format!("{t} is not a finite time")),
        Err(e) => Err(format!("{e}")),
    }
}

/// Parses arguments, runs, and returns the process exit code.
pub fn main() -> i32 {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", error_message(&e));
            EXIT_ERROR
        }
    }
}

/// The error and its causes joined by ": ", each cause left out when the
/// text so far already says it (a `path: source` message whose source is
/// also the next cause would print twice), with control characters and
/// undecodable bytes (a binary file's content quoted in a message)
/// escaped so that nothing raw reaches the terminal.
pub fn error_message(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if text.contains(&c) {
            continue;
        }
        if !text.is_empty() {
            text += ": ";
        }
        text += &c;
    }
    text.chars()
        .map(|ch| match ch {
            '\n' | '\t' => ch.to_string(),
            c if c.is_control() || c == '\u{fffd}' => c.escape_unicode().to_string(),
            c => c.to_string(),
        })
        .collect()
}

fn dispatch(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        Command::Verify { name, json } => run_task("verify", &crate::verify::tasks(), &name, json),
        Command::Bench { name, json } => run_task("bench", &crate::bench::tasks(), &name, json),
        Command::Run { case, end_time, fluid: Fluid::Openfoam, np, exchange, restart, prepare, .. } => {
            let exchange = exchange.parse().map_err(anyhow::Error::msg)?;
            openfoam::run(&case, end_time, np, exchange, restart, prepare)
        }
        Command::Run { prepare, .. } if !prepare.is_empty() => anyhow::bail!(
            "--prepare is for --fluid openfoam (OpenFOAM pre-steps such as topoSet); the native path reads system/blockMeshDict"
        ),
        Command::Run { exchange, .. } if exchange != "pipe" => anyhow::bail!(
            "--exchange {exchange} is for --fluid openfoam (the fvOption's transport to the sidecar); the native path has no exchange"
        ),
        Command::Run { np, .. } if np != 1 => anyhow::bail!(
            "--np {np} is for --fluid openfoam (MPI ranks of pimpleFoam); the native path runs in one process on \
             all cores (RAYON_NUM_THREADS limits them)"
        ),
        Command::Sidecar { case } => openfoam::sidecar(&case),
        Command::Compare { case, json, rerun, end_time, np, refined } => openfoam::compare(&case, json, rerun, end_time, np, refined),
        Command::Run { case, end_time, profile, restart, no_memory_check, .. } => {
            let opts = crate::run::RunOptions {
                end_time,
                restart,
                check_memory: !no_memory_check,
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
        Command::Plot { case, columns, openfoam } => plot(&case, columns, openfoam),
        Command::Foam {
            command: FoamCommand::ParseCheck { dir, json },
        } => foam_parse_check(&dir, json),
    }
}

fn plot(case: &std::path::Path, columns: Vec<String>, openfoam: bool) -> anyhow::Result<i32> {
    use anyhow::Context;
    let dir = case.join(if openfoam { "fbi/openfoam" } else { "fbi/native" });
    let csv = dir.join("monitor.csv");
    let table = crate::output::MonitorTable::read(&csv)?;
    let columns = if columns.is_empty() {
        ["max_u", "newton_iterations", "linear_iterations", "coupling_iterations", "violation", "penalty_force", "wall_seconds"]
            .iter()
            .filter(|c| table.index(c).is_some())
            .map(|c| c.to_string())
            .collect()
    } else {
        columns
    };
    anyhow::ensure!(!columns.is_empty(), "{}: no column to plot; name some with --columns", csv.display());
    let panels = crate::output::plot::monitor_panels(&table, &columns).map_err(|e| anyhow::anyhow!("{}: {e}", csv.display()))?;
    let [svg, png] = crate::output::plot::Figure::stacked(panels, 900, 260).write(&dir.join("monitor.svg"))?;
    println!("{}: {} over time ({} rows) in {} and {}", csv.display(), columns.join(", "), table.rows.len(), svg.display(), png.display());
    let profile = dir.join("profile.json");
    if profile.exists() {
        let text = std::fs::read_to_string(&profile).with_context(|| format!("cannot read {}", profile.display()))?;
        let p: crate::run::Profile = serde_json::from_str(&text).with_context(|| format!("{}: not a profile", profile.display()))?;
        let [svg, png] = p.figure().write(&dir.join("profile.svg"))?;
        println!("{}: stage times in {} and {}", profile.display(), svg.display(), png.display());
    }
    Ok(0)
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
        "parsed {}, failed {}, skipped {} (binary), expected failures {} (invalid as shipped, see EXPECTED lines), \
         {} files without a FoamFile header (not checked)",
        r.parsed, r.failed, r.skipped, r.expected_failures, r.not_foam
    );
    if json {
        let line = serde_json::json!({
            "parsed": r.parsed,
            "failed": r.failed,
            "skipped": r.skipped,
            "expected_failures": r.expected_failures,
            "not_foam": r.not_foam,
            "expected": r.expected,
            "failures": r.failures,
        });
        println!("{line}");
    }
    let checked = r.parsed + r.failed + r.skipped + r.expected_failures;
    anyhow::ensure!(
        checked > 0,
        "{}: no OpenFOAM file to check ({} files, none with a FoamFile header)",
        dir.display(),
        r.not_foam
    );
    Ok(if r.failed > 0 { EXIT_CHECKS_FAILED } else { 0 })
}

fn run_task(kind: &str, tasks: &[Task], name: &str, json: bool) -> anyhow::Result<i32> {
    if name == "list" {
        for t in tasks {
            println!("{:24} {}", t.name, t.about);
        }
        if kind == "verify" {
            println!("\n4C's FBI regression tests (4C-multiphysics/4C tests/input_files/):");
            for (test, what) in crate::verify::coupling::FOURC_TESTS {
                println!("  {test:32} {what}");
            }
        }
        return Ok(0);
    }
    let Some(task) = tasks.iter().find(|t| t.name == name) else {
        let names: Vec<&str> = tasks.iter().map(|t| t.name).collect();
        anyhow::bail!("unknown {kind} task '{name}'; known: {}", names.join(", "));
    };
    let report = (task.run)()?;
    for p in report.write_plots()? {
        eprintln!("fbi: {kind} {name}: wrote {}", p.display());
    }
    if json {
        println!("{}", report.to_json_line());
    } else {
        print!("{}", report.to_table());
    }
    Ok(if report.passed { 0 } else { EXIT_CHECKS_FAILED })
}
