//! `adjustTimeStep yes` through `fbi run`: error-controlled steps land
//! exactly on write and end times, a rejected step is redone and counted,
//! a step that cannot meet the tolerance stops the run with the reason,
//! a prescribed flow refuses adaptive steps, and a fixed-step run's monitor
//! has the new columns (dt, time_error_estimate, rejected_steps).

mod common;

use std::path::{Path, PathBuf};

use common::{copy_case, set_entries};
use fbi::output::MonitorTable;
use fbi::run::restart;
use fbi::run::{run_case, RunOptions, RunSummary};

fn case(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("foam-cases")
        .join(name)
}

/// The channel at 12 x 4 x 4 cells with `entries` appended to its
/// controlDict and, when given, `scheme` as ddtSchemes default.
fn channel(entries: &str, scheme: Option<&str>) -> (tempfile::TempDir, PathBuf) {
    let (tmp, c) = copy_case(&case("channel"));
    set_entries(
        &c.join("system/blockMeshDict"),
        &[("nx", "12"), ("ny", "4"), ("nz", "4")],
    );
    append(&c.join("system/controlDict"), entries);
    if let Some(s) = scheme {
        let f = c.join("system/fvSchemes");
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(text.contains("CrankNicolson 1;"));
        std::fs::write(&f, text.replace("CrankNicolson 1;", &format!("{s};"))).unwrap();
    }
    (tmp, c)
}

fn append(file: &Path, text: &str) {
    let t = std::fs::read_to_string(file).unwrap() + "\n" + text + "\n";
    std::fs::write(file, t).unwrap();
}

fn run(c: &Path, end: f64) -> anyhow::Result<RunSummary> {
    run_case(
        c,
        &RunOptions {
            end_time: Some(end),
            ..Default::default()
        },
    )
}

fn monitor(c: &Path) -> MonitorTable {
    MonitorTable::read(&c.join("fbi/native/monitor.csv")).unwrap()
}

/// Write times 0.013 apart and the end time 0.05: every written time is
/// `k 0.013` bit for bit, the run ends at 0.05 bit for bit, every monitor
/// row's time is the previous one plus its dt (exactly), and no landing
/// step is left tiny (each at least half the one before).
#[test]
fn adaptive_steps_land_on_write_and_end_times() {
    let (_tmp, c) = channel("adjustTimeStep yes;\ntimeErrorTolerance 1e-3;", None);
    set_entries(
        &c.join("system/controlDict"),
        &[("writeControl", "runTime"), ("writeInterval", "0.013")],
    );
    let s = run(&c, 0.05).unwrap();
    assert_eq!(s.end_time.to_bits(), 0.05f64.to_bits());
    let times: Vec<f64> = restart::list(&c.join("fbi/native"))
        .unwrap()
        .iter()
        .map(|f| f.1.time)
        .collect();
    let expected: [f64; 5] = [0.0, 0.013, 2.0 * 0.013, 3.0 * 0.013, 0.05];
    assert_eq!(times.len(), expected.len(), "{times:?}");
    for (t, e) in times.iter().zip(expected) {
        assert_eq!(t.to_bits(), e.to_bits(), "{times:?}");
    }
    let m = monitor(&c);
    let (time, dt) = (m.column("time").unwrap(), m.column("dt").unwrap());
    assert_eq!(time.len() as u64, s.steps);
    assert!(s.steps < 50, "{} steps: no larger than deltaT", s.steps);
    for k in 1..time.len() {
        assert_eq!(time[k], time[k - 1] + dt[k], "row {k}");
    }
    // A landing step (ending on a write or the end time) below half the
    // step before it would be a remainder (unless a rejection shrank it).
    let rejected = m.column("rejected_steps").unwrap();
    for k in 1..time.len() {
        if expected.contains(&time[k]) && rejected[k] == 0.0 {
            assert!(
                dt[k] >= 0.5 * dt[k - 1],
                "a tiny step at t = {}: {dt:?}",
                time[k]
            );
        }
    }
    eprintln!("{} steps: {dt:?}", s.steps);
}

/// Backward Euler from deltaT 0.02 with a tolerance the second step (the
/// first with an estimate) misses: it is rejected, redone smaller, the
/// monitor row says how often, the profile counts it, the run ends.
#[test]
fn a_rejected_step_is_redone_and_counted() {
    let (_tmp, c) = channel(
        "adjustTimeStep yes;\ntimeErrorTolerance 2e-4;",
        Some("Euler"),
    );
    set_entries(&c.join("system/controlDict"), &[("deltaT", "0.02")]);
    let s = run(&c, 0.06).unwrap();
    let m = monitor(&c);
    let (rej, dt) = (m.column("rejected_steps").unwrap(), m.column("dt").unwrap());
    let total: f64 = rej.iter().sum();
    assert!(total >= 1.0, "no rejection: {rej:?}");
    assert_eq!(total as u64, s.profile.time_steps.rejected);
    let k = rej.iter().position(|&r| r > 0.0).unwrap();
    assert_eq!(k, 1, "the second step is the first with an estimate");
    assert!(dt[k] < 0.02 && dt[0] == 0.02, "{dt:?}");
    assert_eq!(s.end_time, 0.06);
    assert!(
        s.profile.fluid.solves as f64 > rej.len() as f64,
        "rejected attempts count as solves"
    );
}

/// A tolerance no step can meet: after 10 redone attempts the run stops,
/// naming the step, the estimate and the tolerance, and writes the last
/// good state.
#[test]
fn a_step_that_cannot_meet_the_tolerance_stops_the_run() {
    let (_tmp, c) = channel(
        "adjustTimeStep yes;\ntimeErrorTolerance 1e-15;",
        Some("Euler"),
    );
    let e = format!("{:#}", run(&c, 0.01).unwrap_err());
    assert!(
        e.contains("step 2 ")
            && e.contains("11 attempts rejected or failed")
            && e.contains("above timeErrorTolerance 1e-15")
            && e.contains("fluid_last_good.vtu"),
        "{e}"
    );
}

/// A prescribed flow has no fluid solve, hence no estimate.
#[test]
fn a_prescribed_flow_refuses_adaptive_steps() {
    let (_tmp, c) = copy_case(&case("fiber"));
    let bp = c.join("constant/beamProperties");
    append(
        &bp,
        "fluid { type prescribed; velocity (\"0.5*(1-cos(10*pi*t))\" \"0\" \"0\"); }",
    );
    append(
        &c.join("system/controlDict"),
        "adjustTimeStep yes;\ntimeErrorTolerance 1e-3;",
    );
    let e = format!("{:#}", run(&c, 0.01).unwrap_err());
    assert!(
        e.contains("controlDict") && e.contains("adjustTimeStep yes needs the native fluid"),
        "{e}"
    );
}

/// Fixed steps: dt is deltaT in every row, the estimate is 0 (none) until
/// the Crank–Nicolson predictor has its two past states and positive
/// after, nothing is rejected.
#[test]
fn a_fixed_step_monitor_has_the_time_step_columns() {
    let (_tmp, c) = channel("", None);
    run(&c, 0.005).unwrap();
    let m = monitor(&c);
    assert!(m.column("dt").unwrap().iter().all(|&d| d == 0.001));
    let e = m.column("time_error_estimate").unwrap();
    assert!(
        e[0] == 0.0 && e[1] == 0.0 && e[2..].iter().all(|x| x.is_finite() && *x > 0.0),
        "{e:?}"
    );
    assert!(m
        .column("rejected_steps")
        .unwrap()
        .iter()
        .all(|&r| r == 0.0));
}
