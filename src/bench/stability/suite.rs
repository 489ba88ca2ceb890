//! `fbi bench stability`: the sweeps of the stress suite and their report.
//!
//! | sweep | base | values | what it stresses |
//! |---|---|---|---|
//! | penalty | obstacle (beamToFluid), fiber (fluidToBeam) | eps 1e0 .. 1e12 | conditioning of the fluid matrix; stiffness of the beam's fixed point |
//! | time step | obstacle, fiber, flexible obstacle | 1e-4 .. 1e-1 (three decades) | theta scheme, Newton, generalized-alpha |
//! | crossSection | obstacle with radius 0.1, `model crossSection` | eps 1e0 .. 1e12, dt 1e-4 .. 1e-1 | the perimeter lines' penalty |
//! | viscosity | obstacle | nu 1e-1 .. 1e-6 (cell Peclet 1.25 .. 1.25e5) | SUPG/PSPG in convection-dominated flow |
//! | stiffness | flexible obstacle | E 1e3 .. 1e13 | beam Newton from very soft to near-rigid |
//! | fibre density | fiber | rho 1e-3 .. 1e3 | the fixed point for light and heavy fibres |
//! | forced failure | flexible obstacle, fiber | beam Newton limited to 1, 3 iterations, unreachable tolerance | the failure path: detection, step/time/residual history, last good state |
//!
//! Each run is a fixed number of steps of a shrunk case (12x4x4 and 24x1x1
//! cells). The report passes when no run leaves a non-finite value without
//! an error, every diverged run names step, time, residual history and its
//! last good state, no run is refused before its first step, and every
//! sweep has at least one finished run. Diverging is allowed: which runs
//! diverge, where and why is the result, in `detail.runs` and `detail.table`.
//!
//! Setting: `FBI_STABILITY_KEEP=1` keeps every run's case copy and output
//! (under `$TMPDIR/fbi-stability-PID/`, one directory per run) for
//! inspection instead of removing them; the report names the directory in
//! `detail.kept_runs` (null when the runs were removed).

use serde::Serialize;

use super::sweep::{run_variant, Axis, Base, Outcome, Status, Variant};
use crate::output::plot::{Colour, Figure, Mark, Panel, Series};
use crate::report::{Check, Report};

/// One sweep: a base case, the parameter changed, its values, steps per run.
#[derive(Clone, Debug, Serialize)]
pub struct Sweep {
    pub base: Base,
    pub axis: Axis,
    pub values: Vec<f64>,
    pub steps: u64,
}

impl Sweep {
    pub fn variants(&self) -> Vec<Variant> {
        self.values
            .iter()
            .map(|&v| Variant::new(self.base, self.axis, v, self.steps))
            .collect()
    }
}

fn decades(lo: i32, hi: i32, step: usize) -> Vec<f64> {
    (lo..=hi).step_by(step).map(|k| 10f64.powi(k)).collect()
}

/// The sweeps of `fbi bench stability`.
pub fn suite() -> Vec<Sweep> {
    use Axis::*;
    use Base::*;
    let s = |base, axis, values, steps| Sweep {
        base,
        axis,
        values,
        steps,
    };
    vec![
        // 100 steps of 1e-3: the inflow ramp is complete (u_in = 1 at t = 0.1).
        s(Obstacle, Penalty, decades(0, 12, 1), 100),
        s(Fiber, Penalty, decades(0, 12, 1), 20),
        s(Obstacle, DeltaT, decades(-4, -1, 1), 40),
        s(Fiber, DeltaT, decades(-4, -1, 1), 40),
        s(FlexibleObstacle, DeltaT, decades(-4, -1, 1), 40),
        s(Obstacle, Viscosity, decades(-6, -1, 1), 100),
        s(ObstacleCrossSection, Penalty, decades(0, 12, 2), 100),
        s(ObstacleCrossSection, DeltaT, decades(-4, -1, 1), 40),
        s(FlexibleObstacle, Stiffness, decades(3, 13, 2), 100),
        s(Fiber, BeamDensity, decades(-3, 3, 1), 20),
        // Forced failures: the failure path itself must work.
        s(FlexibleObstacle, BeamNewtonLimit, vec![1.0, 3.0], 10),
        s(Fiber, BeamNewtonLimit, vec![1.0, 3.0], 10),
    ]
}

/// One line of the human-readable table.
pub fn table_row(o: &Outcome) -> String {
    let status = match &o.status {
        Status::Finished => "finished".to_string(),
        Status::Diverged { step, time, reason } => {
            format!("diverged at step {step} (t = {time:e}): {reason}")
        }
        Status::Refused { reason } => format!("refused: {reason}"),
    };
    format!(
        "{:<36} {:>4}/{:<4} newton<={:<3} coupling<={:<3} (unconv {:>3}) max|u| {:<10.4e} E_beam {:<10.4e} {:>6.1} s  {status}",
        o.label,
        o.steps_done,
        o.steps_planned,
        o.max_newton,
        o.max_coupling_iterations,
        o.unconverged_coupling_steps,
        o.max_u,
        o.beam_energy,
        o.wall_seconds
    )
}

/// Runs the sweeps and checks the failure behaviour of every run.
pub fn run_suite(sweeps: &[Sweep]) -> anyhow::Result<Report> {
    let scratch = std::env::temp_dir().join(format!("fbi-stability-{}", std::process::id()));
    let keep = std::env::var("FBI_STABILITY_KEEP").is_ok_and(|v| v == "1");
    let mut runs = Vec::new();
    let mut sweeps_without_finish = Vec::new();
    for sw in sweeps {
        let mut any = false;
        for v in sw.variants() {
            let o = run_variant(&v, &scratch, keep)?;
            eprintln!("{}", table_row(&o));
            any |= o.finished();
            runs.push(o);
        }
        if !any {
            sweeps_without_finish.push(format!("{:?}/{}", sw.base, sw.axis.key()));
        }
    }
    if !keep {
        let _ = std::fs::remove_dir_all(&scratch);
    }
    let mut r = Report::new("stability");
    let silent: Vec<&Outcome> = runs
        .iter()
        .filter(|o| !o.silent_non_finite.is_empty())
        .collect();
    let undiagnosed: Vec<&Outcome> = runs
        .iter()
        .filter(|o| !o.missing_diagnostics.is_empty())
        .collect();
    let refused: Vec<&Outcome> = runs
        .iter()
        .filter(|o| matches!(o.status, Status::Refused { .. }))
        .collect();
    let diverged = runs
        .iter()
        .filter(|o| matches!(o.status, Status::Diverged { .. }))
        .count();
    r.check(Check::at_most(
        "runs with a non-finite value and no error (silent NaN)",
        silent.len() as f64,
        0.0,
    ));
    r.check(Check::at_most(
        "diverged runs without residual history or last good state",
        undiagnosed.len() as f64,
        0.0,
    ));
    r.check(Check::at_most(
        "runs refused before their first step",
        refused.len() as f64,
        0.0,
    ));
    let forced: Vec<&Outcome> = runs
        .iter()
        .filter(|o| o.axis == Axis::BeamNewtonLimit)
        .collect();
    let forced_diverged = forced
        .iter()
        .filter(|o| matches!(o.status, Status::Diverged { .. }))
        .count();
    r.check(Check::at_least(
        "forced beam-Newton failures detected as divergence (fraction)",
        if forced.is_empty() {
            1.0
        } else {
            forced_diverged as f64 / forced.len() as f64
        },
        1.0,
    ));
    // Forced failures have no finished run by design.
    sweeps_without_finish.retain(|s| !s.ends_with(Axis::BeamNewtonLimit.key()));
    r.check(Check::at_most(
        "sweeps without a finished run",
        sweeps_without_finish.len() as f64,
        0.0,
    ));
    r.detail("runs_total", runs.len());
    r.detail("finished", runs.iter().filter(|o| o.finished()).count());
    r.detail("diverged", diverged);
    r.detail(
        "silent_non_finite",
        silent
            .iter()
            .map(|o| (&o.label, &o.silent_non_finite))
            .collect::<Vec<_>>(),
    );
    r.detail(
        "missing_diagnostics",
        undiagnosed
            .iter()
            .map(|o| (&o.label, &o.missing_diagnostics))
            .collect::<Vec<_>>(),
    );
    r.detail("sweeps_without_finish", &sweeps_without_finish);
    r.detail("sweeps", sweeps);
    r.detail("table", runs.iter().map(table_row).collect::<Vec<_>>());
    r.detail("runs", &runs);
    r.detail("kept_runs", keep.then(|| scratch.display().to_string()));
    r.plot(
        &crate::bench::bench_dir("stability").join("stability.svg"),
        sweep_figure(&runs),
    );
    Ok(r)
}

/// One panel per sweep: the fraction of the planned steps each run
/// finished (1: the run reached its end) against the swept value, log x.
fn sweep_figure(runs: &[Outcome]) -> Figure {
    let mut sweeps: Vec<(Base, Axis)> = Vec::new();
    for o in runs {
        if !sweeps.contains(&(o.base, o.axis)) {
            sweeps.push((o.base, o.axis));
        }
    }
    let panels: Vec<Panel> = sweeps
        .iter()
        .map(|&(base, axis)| {
            let points = runs
                .iter()
                .filter(|o| (o.base, o.axis) == (base, axis))
                .map(|o| (o.value, o.steps_done as f64 / o.steps_planned.max(1) as f64))
                .collect();
            let mut p = Panel::xy(
                format!("{base:?}: {}", axis.key()),
                axis.key(),
                "steps done / planned",
            )
            .series(Series::new(points, Colour::BLUE).mark(Mark::LinePoints(4)));
            p.log_x = true;
            p
        })
        .collect();
    let rows = panels.len().div_ceil(2).max(1) as u32;
    Figure::grid(panels, 2, (1000, 300 * rows)).title("stability sweeps: how far each run got")
}

/// `fbi bench stability`.
pub fn bench_stability() -> anyhow::Result<Report> {
    run_suite(&suite())
}
