//! `fbi run CASE --restart latest|TIME` continues a run as if it had not
//! stopped: for the fluid-only channel, the obstacle (beamToFluid,
//! prescribed rotation), the fibre (fluidToBeam, Aitken), the lattice
//! (beamToFluid, rotating struts), the fibre in a prescribed flow, beams
//! alone (Simo–Reissner) and the contact scene (fibre on a post), a run
//! of N steps and a run of N/2 steps continued to N end in the same state
//! (max |difference| of velocity, pressure, beam positions and velocities
//! <= 1e-10, read from the final restart files at full precision), with
//! the same monitor rows (no duplicates) and a continued PVD series. A run
//! stopped by SIGTERM mid-run continues the same way; restarting without a
//! written time or from another mesh or beam model is an error naming the
//! file and the mismatch. With adaptive steps (`adjustTimeStep yes`) the
//! channel and the obstacle restart bit for bit from a write time.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::{copy_case, set_entries};
use fbi::run::restart::{self, RestartAt};
use fbi::run::{run_case, RunOptions, RunSummary};

const TOL: f64 = 1e-10;

fn case(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("foam-cases")
        .join(name)
}

fn run(c: &Path, end: f64, restart: Option<RestartAt>) -> RunSummary {
    let opts = RunOptions {
        end_time: Some(end),
        restart,
        ..Default::default()
    };
    run_case(c, &opts).unwrap_or_else(|e| panic!("{}: {e:#}", c.display()))
}

/// Max |a - b| over equally long arrays.
fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Differences of the final states of two runs of the same case.
#[derive(Debug, Default)]
struct Diffs {
    velocity: f64,
    pressure: f64,
    beam_x: f64,
    beam_v: f64,
    /// Nodal rotations and Simo–Reissner inertia-point states.
    beam_rot: f64,
}

impl Diffs {
    fn max(&self) -> f64 {
        self.velocity
            .max(self.pressure)
            .max(self.beam_x)
            .max(self.beam_v)
            .max(self.beam_rot)
    }
}

fn final_diffs(a: &Path, b: &Path) -> Diffs {
    let last = |c: &Path| {
        let (p, m) = restart::find(&c.join("fbi/native"), RestartAt::Latest).unwrap();
        let (_, arrays) = restart::read(&p).unwrap();
        (m, arrays)
    };
    let (ma, a) = last(a);
    let (mb, b) = last(b);
    assert_eq!((ma.step, ma.time.to_bits()), (mb.step, mb.time.to_bits()));
    let mut d = Diffs::default();
    if let (Some(ua), Some(ub)) = (a.get("fluid.dofs"), b.get("fluid.dofs")) {
        assert_eq!(ua.len(), ub.len());
        for (k, (x, y)) in ua.iter().zip(ub).enumerate() {
            let e = (x - y).abs();
            if k % 4 == 3 {
                d.pressure = d.pressure.max(e);
            } else {
                d.velocity = d.velocity.max(e);
            }
        }
    }
    if let (Some(xa), Some(xb)) = (a.get("beams.x"), b.get("beams.x")) {
        d.beam_x = max_diff(xa, xb);
        d.beam_v = max_diff(a.get("beams.v").unwrap(), b.get("beams.v").unwrap());
        for n in ["beams.rot", "beams.gp"] {
            d.beam_rot = d
                .beam_rot
                .max(max_diff(a.get(n).unwrap(), b.get(n).unwrap()));
        }
    }
    d
}

/// The monitor as (header, rows).
fn monitor(c: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let t = fbi::output::MonitorTable::read(&c.join("fbi/native/monitor.csv")).unwrap();
    (t.names, t.rows)
}

/// The restarted monitor has the uninterrupted one's rows: one per step, no
/// duplicate, every column but the timings equal to `TOL` (relative).
fn assert_same_monitor(a: &Path, b: &Path) {
    let (ha, ra) = monitor(a);
    let (hb, rb) = monitor(b);
    assert_eq!(ha, hb);
    assert_eq!(ra.len(), rb.len(), "monitor rows");
    let step = ha.iter().position(|h| h == "step").unwrap();
    for (k, (x, y)) in ra.iter().zip(&rb).enumerate() {
        assert_eq!(y[step], (k + 1) as f64, "row {k} of the restarted monitor");
        for (j, name) in ha.iter().enumerate() {
            if name.starts_with("t_") || name == "wall_seconds" {
                continue;
            }
            assert!(
                (x[j] - y[j]).abs() <= TOL * (1.0 + x[j].abs()),
                "row {k}, {name}: {} vs {}",
                x[j],
                y[j]
            );
        }
    }
}

/// The PVD series of `b` holds every dataset of `a`, in time order, each
/// (time, part) once.
fn assert_series_continues(a: &Path, b: &Path) {
    let entries = |c: &Path| -> Vec<(f64, String)> {
        let text = std::fs::read_to_string(c.join("fbi/native/run.pvd")).unwrap();
        text.lines()
            .filter(|l| l.contains("<DataSet"))
            .map(|l| {
                let attr = |k: &str| {
                    let s = l.find(&format!("{k}=\"")).unwrap() + k.len() + 2;
                    l[s..s + l[s..].find('"').unwrap()].to_string()
                };
                (attr("timestep").parse().unwrap(), attr("file"))
            })
            .collect()
    };
    let (ea, eb) = (entries(a), entries(b));
    assert!(eb.windows(2).all(|w| w[0].0 <= w[1].0), "{eb:?}");
    let mut files: Vec<&String> = eb.iter().map(|e| &e.1).collect();
    files.sort();
    files.dedup();
    assert_eq!(files.len(), eb.len(), "a dataset twice: {eb:?}");
    for e in &ea {
        assert!(
            eb.contains(e),
            "{e:?} missing from the restarted series {eb:?}"
        );
        assert!(b.join("fbi/native").join(&e.1).is_file());
    }
}

/// Runs `c` to `end` in one go and, in a second copy, to `half`, then
/// `--restart latest` to `end`; returns the differences.
fn uninterrupted_vs_restarted(c: &Path, half: f64, end: f64) -> Diffs {
    let tmp = tempfile::tempdir().unwrap();
    let b = tmp.path().join("restarted");
    copy_dir(c, &b);
    let sa = run(c, end, None);
    let s1 = run(&b, half, None);
    assert!(s1.steps < sa.steps);
    let sb = run(&b, end, Some(RestartAt::Latest));
    assert_eq!(sb.steps, sa.steps);
    assert_eq!(sb.restarted_from, Some(s1.end_time));
    assert_eq!(sb.end_time.to_bits(), sa.end_time.to_bits());
    assert_same_monitor(c, &b);
    assert_series_continues(c, &b);
    let d = final_diffs(c, &b);
    eprintln!(
        "{}: {} steps, restarted after {} (recomputed {}): {d:?}",
        c.display(),
        sa.steps,
        s1.steps,
        sb.replayed_steps
    );
    d
}

fn copy_dir(src: &Path, dst: &Path) {
    std::fs::create_dir_all(dst).unwrap();
    for e in std::fs::read_dir(src).unwrap() {
        let e = e.unwrap();
        let to = dst.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &to);
        } else {
            std::fs::copy(e.path(), &to).unwrap();
        }
    }
}

/// The channel at 12 x 4 x 4 cells, written every 10 steps.
fn coarse_channel() -> (tempfile::TempDir, PathBuf) {
    let (tmp, c) = copy_case(&case("channel"));
    set_entries(
        &c.join("system/blockMeshDict"),
        &[("nx", "12"), ("ny", "4"), ("nz", "4")],
    );
    set_entries(&c.join("system/controlDict"), &[("writeInterval", "10")]);
    (tmp, c)
}

#[test]
fn fluid_channel_restarts_and_matches() {
    let (_tmp, c) = coarse_channel();
    let d = uninterrupted_vs_restarted(&c, 0.02, 0.04);
    assert!(d.max() <= TOL, "{d:?}");
    // --restart TIME from an earlier written time: the later restart files
    // are dropped, the monitor is cut back and continued.
    let s = run(&c, 0.04, Some(RestartAt::Time(0.01)));
    assert_eq!((s.steps, s.replayed_steps), (40, 0));
    assert_eq!(monitor(&c).1.len(), 40);
    let e = run_case(
        &c,
        &RunOptions {
            restart: Some(RestartAt::Time(0.015)),
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("no restart file at t = 0.015") && e.contains("written times: 0, 0.01"),
        "{e}"
    );
}

/// The end of a shorter run is written but off the write schedule: the
/// restart recomputes from the scheduled time before it, and still matches.
#[test]
fn restart_from_an_off_schedule_time_matches() {
    let (_tmp, c) = coarse_channel();
    let tmp = tempfile::tempdir().unwrap();
    let b = tmp.path().join("b");
    copy_dir(&c, &b);
    run(&c, 0.04, None);
    run(&b, 0.025, None);
    let s = run(&b, 0.04, Some(RestartAt::Latest));
    assert_eq!(s.replayed_steps, 5, "from t = 0.02 to 0.025");
    assert_same_monitor(&c, &b);
    let d = final_diffs(&c, &b);
    eprintln!("channel, off-schedule restart: {d:?}");
    assert!(d.max() <= TOL, "{d:?}");
}

fn append(file: &Path, text: &str) {
    let t = std::fs::read_to_string(file).unwrap() + "\n" + text + "\n";
    std::fs::write(file, t).unwrap();
}

/// Error-controlled steps (`adjustTimeStep yes`, written every 0.01): the
/// restart file holds the controller's dt and the estimate's past states,
/// so the restarted run plans the same steps (bit for bit).
const ADAPTIVE: &str = "adjustTimeStep yes;\ntimeErrorTolerance 1e-3;";

/// The coarse channel with adaptive steps restarts bit for bit at a write
/// time; the end of a shorter run off the write schedule is not a time
/// the steps of the longer run pass (it landed on its own end), and a
/// restart from it is refused with the reason.
#[test]
fn adaptive_channel_restarts_and_matches() {
    let (_tmp, c) = coarse_channel();
    set_entries(&c.join("system/controlDict"), &[("writeControl", "runTime"), ("writeInterval", "0.01")]);
    append(&c.join("system/controlDict"), ADAPTIVE);
    let d = uninterrupted_vs_restarted(&c, 0.02, 0.04);
    assert_eq!(d.max(), 0.0, "{d:?}");
    let (h, rows) = monitor(&c);
    let k = h.iter().position(|n| n == "dt").unwrap();
    assert!(rows.len() < 40 && rows.iter().any(|r| r[k] != rows[0][k]), "dt never changed");
    let tmp = tempfile::tempdir().unwrap();
    let b = tmp.path().join("b");
    copy_dir(&c, &b);
    std::fs::remove_dir_all(b.join("fbi")).unwrap();
    run(&b, 0.0234567, None);
    let e = format!("{:#}", run_case(&b, &RunOptions { end_time: Some(0.04), restart: Some(RestartAt::Latest), ..Default::default() }).unwrap_err());
    assert!(e.contains("do not pass t = 0.0234567") && e.contains("restart from a write time"), "{e}");
}

/// The coarse obstacle spun up about z (beamToFluid: geometry, g^n and the
/// beam state change every step) with adaptive steps restarts bit for bit.
#[test]
fn adaptive_obstacle_restarts_and_matches() {
    let (_tmp, c) = copy_case(&case("obstacle"));
    set_entries(&c.join("system/caseSize"), &[("nx", "12"), ("ny", "4"), ("nz", "4"), ("beamElements", "4")]);
    set_entries(&c.join("system/controlDict"), &[("writeControl", "runTime"), ("writeInterval", "0.01")]);
    append(&c.join("system/controlDict"), ADAPTIVE);
    set_entries(&c.join("constant/beamProperties"), &[("axis", "(0 0 1)"), ("omega", "\"20*t\"")]);
    let d = uninterrupted_vs_restarted(&c, 0.02, 0.04);
    assert_eq!(d.max(), 0.0, "{d:?}");
}

/// The obstacle at 12 x 4 x 4 cells and 4 elements, turned about z so that
/// it sweeps through the fluid (beamToFluid, prescribed rigid motion).
#[test]
fn obstacle_beam_to_fluid_restarts_and_matches() {
    let (_tmp, c) = copy_case(&case("obstacle"));
    set_entries(
        &c.join("system/caseSize"),
        &[
            ("nx", "12"),
            ("ny", "4"),
            ("nz", "4"),
            ("beamElements", "4"),
        ],
    );
    set_entries(&c.join("system/controlDict"), &[("writeInterval", "5")]);
    set_entries(
        &c.join("constant/beamProperties"),
        &[("axis", "(0 0 1)"), ("omega", "2")],
    );
    let d = uninterrupted_vs_restarted(&c, 0.01, 0.02);
    assert!(d.max() <= TOL, "{d:?}");
    // The beam moved (the test is not about a field at rest).
    let (h, rows) = monitor(&c);
    let k = h.iter().position(|n| n == "tip_x").unwrap();
    assert!((rows[19][k] - 1.5).abs() > 1e-3, "tip x {}", rows[19][k]);
}

/// The same sweeping obstacle with the crossSection coupling model (radius
/// 0.1, perimeter lines re-segmented every step).
#[test]
fn obstacle_cross_section_restarts_and_matches() {
    let (_tmp, c) = copy_case(&case("obstacle"));
    set_entries(
        &c.join("system/caseSize"),
        &[
            ("nx", "12"),
            ("ny", "4"),
            ("nz", "4"),
            ("beamElements", "4"),
        ],
    );
    set_entries(&c.join("system/controlDict"), &[("writeInterval", "5")]);
    set_entries(
        &c.join("constant/beamProperties"),
        &[
            ("axis", "(0 0 1)"),
            ("omega", "2"),
            ("radius", "0.1"),
            ("gaussPoints", "6; model crossSection"),
        ],
    );
    let d = uninterrupted_vs_restarted(&c, 0.01, 0.02);
    assert!(d.max() <= TOL, "{d:?}");
    let (h, rows) = monitor(&c);
    let k = h.iter().position(|n| n == "segments").unwrap();
    assert!(rows[19][k] >= 8.0 * 4.0, "perimeter lines segmented: {}", rows[19][k]);
}

/// The fibre: fluidToBeam with Aitken's relaxation (the force of the last
/// step carries over).
#[test]
fn fiber_fluid_to_beam_restarts_and_matches() {
    let (_tmp, c) = copy_case(&case("fiber"));
    let d = uninterrupted_vs_restarted(&c, 0.1, 0.2);
    assert!(d.max() <= TOL, "{d:?}");
    let (h, rows) = monitor(&c);
    let k = h.iter().position(|n| n == "coupling_iterations").unwrap();
    assert!(
        rows.iter().any(|r| r[k] >= 2.0),
        "a fixed point was iterated"
    );
}

/// The fibre in the prescribed flow (no fluid solve): the flow's time is
/// restored.
#[test]
fn fiber_in_a_prescribed_flow_restarts_and_matches() {
    let (_tmp, c) = copy_case(&case("fiber"));
    let bp = c.join("constant/beamProperties");
    let mut text = std::fs::read_to_string(&bp).unwrap();
    text += "\nfluid { type prescribed; velocity (\"0.5*(1-cos(10*pi*t))\" \"0\" \"0\"); }\n";
    std::fs::write(&bp, text).unwrap();
    let d = uninterrupted_vs_restarted(&c, 0.1, 0.2);
    assert!(d.max() <= TOL, "{d:?}");
}

/// The lattice, coarse (512 cells, 120 elements, dt 0.02): twelve struts
/// turning, segments changing from step to step.
#[test]
fn lattice_restarts_and_matches() {
    let (_tmp, c) = copy_case(&case("lattice"));
    set_entries(
        &c.join("system/caseSize"),
        &[("n", "4"), ("nr", "3"), ("nz", "8")],
    );
    set_entries(
        &c.join("system/controlDict"),
        &[("deltaT", "0.02"), ("writeInterval", "5")],
    );
    set_entries(&c.join("constant/beamProperties"), &[("dt", "0.02")]);
    let d = uninterrupted_vs_restarted(&c, 0.1, 0.2);
    assert!(d.max() <= TOL, "{d:?}");
}

const SR_FRAME: &str = r#"
FoamFile { version 2.0; format ascii; class dictionary; object beamProperties; }
beams
{
    frame
    {
        element     SR;
        geometry    { type polyline; points ((0 0 0) (10 0 0) (10 10 0)); elements 2; }
        material    { E 1e6; G 1e6; rho 1; }
        section     { area 1; i2 1e-3; i3 1e-3; it 1e-3; rotationalInertia (20 10 10); }
        dirichlet   ( { node start; dofs (position rotation); } );
        loads       ( { type pointForce; node 2; force (0 0 1); function ((0 0) (1 50) (2 0)); } );
    }
    rotor
    {
        element     SR;
        geometry    { type arc; start (0 -5 0); tangent (1 0 0); axis (0 0 1); radius 5; angle 90; elements 3; }
        material    { E 1e6; nu 0.3; rho 1; }
        section     { radius 0.1; }
        rigidRotation { centre (0 0 0); axis (0 0 1); omega "0.5*(1-cos(pi*t))"; }
    }
}
gravity (0 0 0);
analysis { type dynamic; dt 0.05; endTime 0.5; rhoInf 0.9; }
output   { writeInterval 2; }
monitors { elbow { beam frame; node 2; quantity displacement; } }
"#;

/// Beams alone: a Simo–Reissner frame under a load pulse and a rotating
/// SR arc (generalized-alpha with rotation and inertia-point states).
#[test]
fn simo_reissner_beams_restart_and_match() {
    let tmp = tempfile::tempdir().unwrap();
    let c = tmp.path().join("frame");
    std::fs::create_dir_all(c.join("constant")).unwrap();
    std::fs::write(c.join("constant/beamProperties"), SR_FRAME).unwrap();
    let d = uninterrupted_vs_restarted(&c, 0.2, 0.5);
    assert!(d.max() <= TOL, "{d:?}");
    let (h, rows) = monitor(&c);
    let k = h.iter().position(|n| n == "elbow_z").unwrap();
    assert!(rows[9][k].abs() > 1e-6, "the frame moved: {}", rows[9][k]);
}

/// The contact scene: a fibre carried onto a post (fluidToBeam and
/// beam-to-beam contact), restarted while the two touch.
#[test]
fn contact_scene_restarts_and_matches() {
    let (_tmp, c) = copy_case(&case("contact"));
    let d = uninterrupted_vs_restarted(&c, 0.6, 0.8);
    assert!(d.max() <= TOL, "{d:?}");
}

fn rows(case: &Path) -> usize {
    std::fs::read_to_string(case.join("fbi/native/monitor.csv"))
        .map(|t| t.lines().count().saturating_sub(1))
        .unwrap_or(0)
}

/// The obstacle at its default size (8,100 unknowns: the block-FGMRES
/// path, whose preconditioner is kept between steps), stopped by SIGTERM
/// after a few steps and restarted with the binary (from the step it
/// stopped at, or by recomputing one step from the written time before).
#[test]
fn a_run_stopped_by_sigterm_restarts_and_matches() {
    let (_tmp, a) = copy_case(&case("obstacle"));
    // Written every other step: the restart continues from a scheduled
    // time after the start (the block preconditioner is rebuilt there).
    set_entries(&a.join("system/controlDict"), &[("writeInterval", "2")]);
    set_entries(
        &a.join("constant/beamProperties"),
        &[("axis", "(0 0 1)"), ("omega", "2")],
    );
    let tmp = tempfile::tempdir().unwrap();
    let b = tmp.path().join("b");
    copy_dir(&a, &b);
    let end = "0.02";
    let fbi = |c: &Path, extra: &[&str]| {
        let mut cmd = Command::new(common::fbi_bin());
        cmd.arg("run").arg(c).args(["--end-time", end]).args(extra);
        cmd
    };
    let out = fbi(&a, &[]).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut child = fbi(&b, &[])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while rows(&b) < 3 {
        assert!(start.elapsed() < Duration::from_secs(120), "no progress");
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: signalling our own child process.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(128 + 15),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stopped = rows(&b);
    assert!((3..20).contains(&stopped), "stopped after {stopped} steps");
    let out = fbi(&b, &["--restart", "latest"]).output().unwrap();
    let log = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{log}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let recomputed = stopped % 2;
    assert!(
        log.contains(&format!("({recomputed} steps recomputed")),
        "stopped after {stopped}: {log}"
    );
    assert_same_monitor(&a, &b);
    assert_series_continues(&a, &b);
    let d = final_diffs(&a, &b);
    eprintln!("obstacle stopped by SIGTERM after {stopped} of 20 steps: {d:?}");
    assert!(d.max() <= TOL, "{d:?}");
}

#[test]
fn restart_errors_name_the_file_and_the_mismatch() {
    let (_tmp, c) = coarse_channel();
    let opts = |at| RunOptions {
        end_time: Some(0.02),
        restart: Some(at),
        ..Default::default()
    };
    let e = run_case(&c, &opts(RestartAt::Latest))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("fbi/native/restart") && e.contains("no written time to restart from"),
        "{e}"
    );
    run(&c, 0.01, None);
    // Another mesh.
    set_entries(&c.join("system/blockMeshDict"), &[("nx", "10")]);
    let e = format!("{:#}", run_case(&c, &opts(RestartAt::Latest)).unwrap_err());
    assert!(
        e.contains("step_000010.fbr")
            && e.contains("written for a mesh of 325 points and 192 cells")
            && e.contains("the case has a mesh of 275 points and 160 cells"),
        "{e}"
    );
    // Another beam model (obstacle with 4, then 6 elements).
    let (_tmp2, o) = copy_case(&case("obstacle"));
    let size = o.join("system/caseSize");
    set_entries(
        &size,
        &[("nx", "6"), ("ny", "2"), ("nz", "2"), ("beamElements", "4")],
    );
    run(&o, 0.002, None);
    set_entries(&size, &[("beamElements", "6")]);
    let e = format!("{:#}", run_case(&o, &opts(RestartAt::Latest)).unwrap_err());
    assert!(
        e.contains("step_000002.fbr")
            && e.contains("written for 1 beam(s) (obstacle) with 30 DoFs")
            && e.contains("the case has 1 beam(s) (obstacle) with 42 DoFs"),
        "{e}"
    );
}

#[test]
fn set_entries_edits_by_key() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("dict");
    std::fs::write(
        &p,
        "/* nx 1; */\n// nx 96;  ny 32;\nnx 24;  ny 8;\nanalysis { type dynamic; dt 0.01; }\nvertices ((0 0 0) (nx 0 0));\nr { axis (0 1 0); }\n",
    )
    .unwrap();
    set_entries(&p, &[("nx", "12"), ("dt", "0.02"), ("axis", "(0 0 1)")]);
    assert_eq!(
        std::fs::read_to_string(&p).unwrap(),
        "/* nx 1; */\n// nx 96;  ny 32;\nnx 12;  ny 8;\nanalysis { type dynamic; dt 0.02; }\nvertices ((0 0 0) (nx 0 0));\nr { axis (0 0 1); }\n"
    );
}
