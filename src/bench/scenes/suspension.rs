//! `fbi bench suspension`: the cost of beams and coupling per step against
//! the number of fibres N (issue 19's "ten thousand fibres").
//!
//! The case is `foam-cases/suspension` at its large mesh (48 x 16 x 16,
//! h = 1/16) with `fibres N` for N = 10, 100, 1,000, 10,000
//! (`FBI_BENCH_SUSPENSION_N=10,100` picks others): free 3-element
//! torsion-free fibres carried by the channel flow (fluidToBeam, Aitken).
//! Each N is one `fbi run COPY --end-time T` as a child process of
//! `FBI_BENCH_SUSPENSION_STEPS` steps (default 10 of dt = 1e-3 from rest;
//! the case runs 500), so its peak memory is its own. From each run's
//! `profile.json`:
//!
//! - beams + coupling seconds per step: the beam solves plus the coupling
//!   geometry (search, segmentation, integration), the stages that grow
//!   with N; and everything but the fluid solve and the output (wall -
//!   set-up - fluid - output, which adds the force evaluations and the
//!   monitors), the same figure with nothing left out;
//! - the fluid step for comparison (it does not depend on N: fluidToBeam).
//!
//! Reported: a least-squares fit log t = log a + p log N over the rows
//! (target p <= 1.05), microseconds per fibre per step at the largest N
//! (target <= 30), and the peak memory per fibre as the slope of a linear
//! fit of the child's peak against N (target <= 30 kB). The targets are
//! issue 19's; a miss is a failed check, reported as measured.

use std::path::Path;
use std::process::Command;

use anyhow::Context;
use serde::Serialize;

use super::process::run_child;
use crate::bench::{bench_dir, load_average};
use crate::report::{Check, Report, Table};
use crate::verify::cases::edited_copy;
use crate::verify::coupling::linear_fit;

/// The case's default size line, replaced in each copy.
const SIZE_LINE: &str = "nx 24;  ny 8;  nz 8;  fibres 100;";
/// The time step of the case (controlDict `deltaT`).
const DT: f64 = 1e-3;

/// One run of the suspension with N fibres.
#[derive(Clone, Debug, Serialize)]
pub struct SuspensionRow {
    pub fibres: usize,
    pub beam_elements: usize,
    pub steps: u64,
    /// Beam solves per step (ms).
    pub beams_ms: f64,
    /// Coupling geometry per step: search + segmentation + integration (ms).
    pub geometry_ms: f64,
    /// beams_ms + geometry_ms.
    pub beams_coupling_ms: f64,
    /// Wall - set-up - fluid - output per step (ms): all but the fluid and
    /// the output.
    pub non_fluid_ms: f64,
    pub fluid_ms: f64,
    /// Fixed-point iterations per step (mean).
    pub coupling_iterations: f64,
    pub beam_newton_iterations: f64,
    pub setup_seconds: f64,
    pub wall_seconds: f64,
    /// The child's peak resident memory (bytes).
    pub peak_bytes: u64,
    /// beams_coupling_ms per fibre (us).
    pub us_per_fibre: f64,
}

/// The numbers of fibres to run (`FBI_BENCH_SUSPENSION_N`, comma-separated).
fn counts() -> anyhow::Result<Vec<usize>> {
    match std::env::var("FBI_BENCH_SUSPENSION_N") {
        Ok(s) => s
            .split(',')
            .map(|v| {
                v.trim()
                    .parse()
                    .with_context(|| format!("FBI_BENCH_SUSPENSION_N: '{v}'"))
            })
            .collect(),
        Err(_) => Ok(vec![10, 100, 1_000, 10_000]),
    }
}

fn steps() -> anyhow::Result<u64> {
    match std::env::var("FBI_BENCH_SUSPENSION_STEPS") {
        Ok(s) => s.trim().parse().context("FBI_BENCH_SUSPENSION_STEPS"),
        Err(_) => Ok(10),
    }
}

/// Runs the suspension with `n` fibres for `steps` steps as a child of `fbi`.
pub fn run_suspension(
    fbi: &Path,
    src: &Path,
    n: usize,
    steps: u64,
) -> anyhow::Result<SuspensionRow> {
    let line = format!("nx 48;  ny 16;  nz 16;  fibres {n};");
    let case = edited_copy(
        src,
        &format!("bench-suspension-{n}"),
        &[("system/caseSize", SIZE_LINE, &line)],
    )?;
    let end = format!("{}", steps as f64 * DT);
    let log = case.join("bench-run");
    let child = run_child(
        Command::new(fbi)
            .arg("run")
            .arg(&case)
            .args(["--end-time", &end, "--profile"]),
        &log,
    );
    let profile = std::fs::read_to_string(case.join("fbi/native/profile.json"));
    let _ = std::fs::remove_dir_all(&case);
    let child = child?;
    child.ensure_success()?;
    let p: serde_json::Value = serde_json::from_str(&profile.context("profile.json of the run")?)?;
    let num = |path: &[&str]| -> f64 {
        let mut v = &p;
        for k in path {
            v = &v[*k];
        }
        v.as_f64().unwrap_or(f64::NAN)
    };
    let s = num(&["steps"]);
    let ms = |x: f64| 1e3 * x / s;
    let beams = num(&["beams", "seconds"]);
    let geometry = num(&["coupling", "search_seconds"])
        + num(&["coupling", "segmentation_seconds"])
        + num(&["coupling", "integration_seconds"]);
    let fluid = num(&["fluid", "seconds"]);
    let output = num(&["output", "seconds"]) + num(&["output", "monitor_seconds"]);
    let (wall, setup) = (num(&["wall_seconds"]), num(&["setup_seconds"]));
    Ok(SuspensionRow {
        fibres: n,
        beam_elements: 3 * n,
        steps: s as u64,
        beams_ms: ms(beams),
        geometry_ms: ms(geometry),
        beams_coupling_ms: ms(beams + geometry),
        non_fluid_ms: ms(wall - setup - fluid - output),
        fluid_ms: ms(fluid),
        coupling_iterations: num(&["coupling", "iterations"]) / s,
        beam_newton_iterations: num(&["beams", "newton_iterations"]) / s,
        setup_seconds: setup,
        wall_seconds: child.wall_seconds,
        peak_bytes: child.peak_bytes(),
        us_per_fibre: 1e3 * ms(beams + geometry) / n as f64,
    })
}

/// `fbi bench suspension`.
pub fn bench_suspension() -> anyhow::Result<Report> {
    let fbi = std::env::current_exe().context("the fbi binary")?;
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/suspension");
    let steps = steps()?;
    let load_before = load_average();
    let mut rows = Vec::new();
    for n in counts()? {
        rows.push(run_suspension(&fbi, &src, n, steps)?);
    }
    anyhow::ensure!(
        rows.len() >= 2,
        "fbi bench suspension: needs at least two numbers of fibres"
    );
    let ln = |v: f64| v.ln();
    let x: Vec<f64> = rows.iter().map(|r| ln(r.fibres as f64)).collect();
    let (exponent, _) = linear_fit(
        &x,
        &rows
            .iter()
            .map(|r| ln(r.beams_coupling_ms))
            .collect::<Vec<_>>(),
    );
    let (exponent_all, _) = linear_fit(
        &x,
        &rows.iter().map(|r| ln(r.non_fluid_ms)).collect::<Vec<_>>(),
    );
    let nf: Vec<f64> = rows.iter().map(|r| r.fibres as f64).collect();
    let (bytes_per_fibre, base) = linear_fit(
        &nf,
        &rows.iter().map(|r| r.peak_bytes as f64).collect::<Vec<_>>(),
    );
    let largest = rows.iter().max_by_key(|r| r.fibres).expect("two rows");
    let mut r = Report::new("suspension");
    r.check(Check::at_most(
        "beams + coupling time per step against N: exponent of the power-law fit",
        exponent,
        1.05,
    ))
    .check(Check::at_most(
        format!(
            "beams + coupling us per 3-element fibre per step at N = {}",
            largest.fibres
        ),
        largest.us_per_fibre,
        30.0,
    ))
    .check(Check::at_most(
        "peak memory per fibre (kB, slope of peak against N)",
        bytes_per_fibre / 1e3,
        30.0,
    ));
    let mut t = Table::new(
        "suspension: beams + coupling per step against the number of fibres (48x16x16, fluidToBeam)",
        &[
            "fibres",
            "steps",
            "beams_ms",
            "geometry_ms",
            "beams_coupling_ms",
            "non_fluid_ms",
            "fluid_ms",
            "us_per_fibre",
            "coupling_iterations",
            "peak_mb",
        ],
    );
    for row in &rows {
        t.push(vec![
            row.fibres.into(),
            row.steps.into(),
            row.beams_ms.into(),
            row.geometry_ms.into(),
            row.beams_coupling_ms.into(),
            row.non_fluid_ms.into(),
            row.fluid_ms.into(),
            row.us_per_fibre.into(),
            row.coupling_iterations.into(),
            (row.peak_bytes as f64 / 1e6).into(),
        ])?;
    }
    let dir = bench_dir("suspension");
    std::fs::create_dir_all(&dir)?;
    t.write_csv(&dir.join("suspension.csv"))?;
    r.detail("rows", &rows)
        .detail("exponent_beams_coupling", exponent)
        .detail("exponent_all_but_fluid_and_output", exponent_all)
        .detail("peak_bytes_per_fibre", bytes_per_fibre)
        .detail("peak_bytes_at_zero_fibres", base)
        .detail(
            "steps",
            format!("{steps} steps of dt = 1e-3 from rest per N (the case runs 500); FBI_BENCH_SUSPENSION_STEPS, FBI_BENCH_SUSPENSION_N"),
        )
        .detail(
            "memory",
            "each N a child process; VmHWM sampled every 20 ms in /proc (src/bench/scenes/process.rs)",
        )
        .detail("threads", rayon::current_num_threads())
        .detail("load_average_1min_before", load_before)
        .detail("load_average_1min_after", load_average())
        .detail("output", dir.display().to_string());
    r.table(t);
    Ok(r)
}
