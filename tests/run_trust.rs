//! A run a user can trust (issue 17): the output directory of a run is
//! fresh or an explicit continuation, one run writes it at a time, and
//! input that would run to a wrong or meaningless result is an error or a
//! note, never a silent success.
//!
//! Each test runs the `fbi` binary on a copy of `foam-cases/channel`
//! shrunk to 6 x 2 x 2 cells and asserts exit code, message and what is
//! (not) left on disk.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A copy of the channel at 6 x 2 x 2 cells, written every step, to `end`.
fn channel(end: &str) -> (tempfile::TempDir, PathBuf) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/channel");
    let (tmp, dir) = common::copy_case(&src);
    common::set_cells(&dir, [6, 2, 2]);
    common::set_control(&dir, "endTime", end);
    common::set_control(&dir, "writeInterval", "1");
    (tmp, dir)
}

/// `fbi ARGS...`, waited for at most 120 s.
fn fbi(args: &[&str]) -> Output {
    let child = Command::new(common::fbi_bin())
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start fbi");
    let pid = child.id();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    match rx.recv_timeout(Duration::from_secs(120)) {
        Ok(out) => out.expect("fbi output"),
        Err(_) => {
            // SAFETY: kill(2) on the child we started.
            unsafe { libc::kill(pid as i32, libc::SIGKILL) };
            panic!("fbi {args:?} still running after 120 s")
        }
    }
}

fn run(case: &Path, more: &[&str]) -> Output {
    let mut a = vec!["run", case.to_str().unwrap()];
    a.extend_from_slice(more);
    fbi(&a)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn ok(o: &Output, what: &str) {
    assert!(o.status.success(), "{what}: {:?}\n{}", o.status, stderr(o));
}

fn out_dir(case: &Path) -> PathBuf {
    case.join("fbi/native")
}

/// The steps of the restart files in `fbi/native/restart/`.
fn restart_steps(case: &Path) -> Vec<u64> {
    let mut v: Vec<u64> = std::fs::read_dir(out_dir(case).join("restart"))
        .unwrap()
        .filter_map(|e| {
            let n = e.unwrap().file_name().into_string().unwrap();
            n.strip_prefix("step_")?.strip_suffix(".fbr")?.parse().ok()
        })
        .collect();
    v.sort();
    v
}

fn monitor_times(case: &Path) -> Vec<f64> {
    common::MonitorCsv::read(case).column("time")
}

/// Regression (issue 17): a fresh run left the previous run's restart
/// files in place, and a later `--restart latest` continued the older,
/// longer run (monitor.csv jumped from t = 0.004 to 5.101, exit 0).
#[test]
fn fresh_run_moves_the_previous_output_aside() {
    let (_t, case) = channel("0.005");
    ok(&run(&case, &[]), "first run");
    assert_eq!(restart_steps(&case).last(), Some(&5));
    let o = run(&case, &["--end-time", "0.002"]);
    ok(&o, "second run");
    let e = stderr(&o);
    assert!(
        e.contains("fbi: note: a fresh run: the previous run's output")
            && e.contains("native.previous"),
        "{e}"
    );
    assert_eq!(
        restart_steps(&case),
        [0, 1, 2],
        "restart files of the older run are left"
    );
    assert!(case
        .join("fbi/native.previous/restart/step_000005.fbr")
        .is_file());
    assert!(!out_dir(&case).join("fluid_000005.vtu").exists());
    let o = run(&case, &["--restart", "latest", "--end-time", "0.003"]);
    ok(&o, "restart");
    assert!(
        stdout(&o).contains("restarted from t = 0.002"),
        "{}",
        stdout(&o)
    );
    let t = monitor_times(&case);
    assert_eq!(t, [0.001, 0.002, 0.003]);
    assert!(t.windows(2).all(|w| w[1] > w[0]), "{t:?}");
}

/// Regression (issue 17): `--restart 0.05` deleted the later restart
/// files without a word and left the later VTU files in place.
#[test]
fn restart_names_and_removes_what_it_discards() {
    let (_t, case) = channel("0.004");
    ok(&run(&case, &[]), "first run");
    assert!(out_dir(&case).join("fluid_000004.vtu").is_file());
    let o = run(&case, &["--restart", "0.002", "--end-time", "0.002"]);
    ok(&o, "restart");
    let e = stderr(&o);
    assert!(
        e.contains(
            "--restart from t = 0.002 (step 2) discards what the previous run wrote after it: \
             2 restart files (step_000003.fbr … step_000004.fbr), 2 VTU files (fluid_000003.vtu … fluid_000004.vtu), \
             2 monitor.csv rows"
        ),
        "{e}"
    );
    for k in [3, 4] {
        let f = out_dir(&case).join(format!("fluid_{k:06}.vtu"));
        assert!(!f.exists(), "{} is left", f.display());
    }
    assert!(out_dir(&case).join("fluid_000002.vtu").is_file());
    assert_eq!(restart_steps(&case), [0, 1, 2]);
}

/// Polls until `path` exists (at most 60 s).
fn wait_for(path: &Path) {
    let t0 = Instant::now();
    while !path.exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "{} never appeared",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Regression (issue 17): two runs on one case both exited 0 and mixed
/// their files. The second refuses, naming the first's PID; the lock of a
/// killed run is taken over with a note.
#[test]
fn one_run_per_output_directory() {
    let (_t, case) = channel("1000");
    common::set_control(&case, "writeInterval", "100000");
    let lock = case.join("fbi/native.lock");
    let mut first = Command::new(common::fbi_bin())
        .arg("run")
        .arg(&case)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for(&lock);
    let o = run(&case, &["--end-time", "0.001"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains(&format!(
            "another fbi run (PID {}) is writing this output directory",
            first.id()
        )),
        "{e}"
    );
    assert!(e.contains("native.lock"), "{e}");
    // SIGKILL: the first run cannot remove its lock.
    first.kill().unwrap();
    first.wait().unwrap();
    assert!(lock.is_file());
    let o = run(&case, &["--end-time", "0.001"]);
    ok(&o, "run after the killed one");
    let e = stderr(&o);
    assert!(
        e.contains(&format!(
            "took over the lock of process {}, which no longer runs",
            first.id()
        )),
        "{e}"
    );
    assert!(!lock.exists(), "the lock outlives its run");
}

/// Regression (issue 17): `nx 100000` allocated for 24 s and aborted with
/// "memory allocation of 216 bytes failed" (exit 134). The estimate is
/// printed and checked before the mesh is built. (200 GB: a machine with
/// more available memory would run it.)
#[test]
fn a_mesh_too_large_for_memory_is_refused_before_allocation() {
    let (_t, case) = channel("0.001");
    common::set_cells(&case, [100_000, 8, 8]);
    let o = run(&case, &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("the native run needs about 199 GB for 6400000 cells (32400324 unknowns, block FGMRES), more than the"),
        "{e}"
    );
    assert!(
        e.contains("available (MemAvailable") && e.contains("--no-memory-check"),
        "{e}"
    );
    assert!(
        !e.contains("panicked") && !e.contains("memory allocation"),
        "{e}"
    );
    assert!(!out_dir(&case).exists(), "a refused run wrote output");
}

/// The estimate of a run that fits is printed, and `--no-memory-check`
/// is accepted.
#[test]
fn the_memory_estimate_is_printed_at_the_start() {
    let (_t, case) = channel("0.001");
    let o = run(&case, &["--no-memory-check"]);
    ok(&o, "run");
    let e = stderr(&o);
    assert!(
        e.contains("fbi: memory: about 22 MB for 24 cells (252 unknowns, direct LU); ")
            && e.contains(" available"),
        "{e}"
    );
}

/// Regression (issue 17): nx = ny = nz = 1e5 (1e15 cells) aborted with a
/// 24 PB allocation; the cell count is refused where the block is given.
#[test]
fn cell_counts_past_32_bit_labels_are_refused_by_block() {
    let (_t, case) = channel("0.001");
    common::set_cells(&case, [100_000, 100_000, 100_000]);
    let dict = case.join("system/blockMeshDict");
    let text = std::fs::read_to_string(&dict).unwrap();
    let line = text[..text.find("hex (").unwrap()].matches('\n').count() + 1;
    for args in [vec!["run"], vec!["mesh"], vec!["run", "--no-memory-check"]] {
        let mut a = args.clone();
        a.insert(1, case.to_str().unwrap());
        let o = fbi(&a);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(
            e.contains(&format!("blockMeshDict:{line}:"))
                && e.contains("blocks[0]: 100000 x 100000 x 100000 cells take the mesh past 2147483647 cells or points"),
            "{args:?}: {e}"
        );
    }
}

/// A copy of the obstacle at 6 x 2 x 2 cells to t = 0.002.
fn obstacle() -> (tempfile::TempDir, PathBuf) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/obstacle");
    let (tmp, dir) = common::copy_case(&src);
    common::set_cells(&dir, [6, 2, 2]);
    common::set_control(&dir, "endTime", "0.002");
    (tmp, dir)
}

fn line_of(file: &Path, needle: &str) -> usize {
    let text = std::fs::read_to_string(file).unwrap();
    text[..text.find(needle).unwrap()].matches('\n').count() + 1
}

/// Regression (issue 17): `deltaT` larger than `endTime` printed
/// "0 steps to t = 0" and exited 0; `--end-time inf` ran forever.
#[test]
fn a_run_shorter_than_one_step_or_endless_is_refused() {
    let (_t, case) = channel("0.0005");
    let o = run(&case, &[]);
    let e = stderr(&o);
    let line = line_of(&case.join("system/controlDict"), "deltaT ");
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains(&format!(
            "controlDict:{line}:1: deltaT: deltaT 0.001 is longer than the run (endTime 0.0005 - startTime 0 = 0.0005): no whole step fits"
        )),
        "{e}"
    );
    let (_t, case) = channel("0.002");
    let o = run(&case, &["--end-time", "0.0004"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("--end-time 0.0004: deltaT 0.001 is longer than the run"),
        "{e}"
    );
    for bad in ["--end-time=inf", "--end-time=-inf", "--end-time=nan"] {
        let o = run(&case, &[bad]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{bad}: {e}");
        assert!(e.contains("is not a finite time"), "{bad}: {e}");
    }
    assert!(!out_dir(&case).exists(), "a refused run wrote output");
}

/// Regression (issue 17): `--np 4` (and `--exchange file`) were ignored
/// on the native path.
#[test]
fn np_on_the_native_path_is_refused() {
    let (_t, case) = channel("0.001");
    let o = run(&case, &["--np", "4"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("--np 4 is for --fluid openfoam"), "{e}");
    let o = run(&case, &["--exchange", "file"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("--exchange file is for --fluid openfoam"), "{e}");
    ok(&run(&case, &["--np", "1"]), "--np 1");
}

/// Regression (issue 17): `fbi run foam-cases/tank-mesh` said "no such
/// file: no such file".
#[test]
fn a_mesh_only_case_says_so() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/tank-mesh");
    let (_t, case) = common::copy_case(&src);
    let o = run(&case, &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("a mesh-only case") && e.contains("`fbi mesh "),
        "{e}"
    );
    assert!(!e.contains("no such file: no such file"), "{e}");
    assert!(!out_dir(&case).exists());
}

/// Regression (issue 17): the obstacle without constant/beamProperties ran
/// as a plain channel without a word although system/caseSize sets
/// beamElements; beamProperties' `analysis { endTime }` was ignored
/// silently in a coupled run.
#[test]
fn beams_meant_but_not_run_and_ignored_analysis_end_are_noted() {
    let (_t, case) = obstacle();
    let props = case.join("constant/beamProperties");
    let text = std::fs::read_to_string(&props).unwrap();
    std::fs::write(&props, text.replace("endTime 0.5;", "endTime 7;")).unwrap();
    let o = run(&case, &[]);
    ok(&o, "coupled");
    let e = stderr(&o);
    assert!(
        e.contains("beamProperties: analysis endTime 7 is not used: in a coupled run controlDict's endTime 0.002 ends the beams too"),
        "{e}"
    );
    std::fs::rename(&props, case.join("constant/beamproperties")).unwrap();
    let o = run(&case, &[]);
    ok(&o, "fluid alone");
    let e = stderr(&o);
    assert!(
        e.contains("no constant/beamProperties, so this runs the fluid alone, though ")
            && e.contains("constant/beamproperties looks like a misnamed constant/beamProperties")
            && e.contains("system/caseSize sets beamElements"),
        "{e}"
    );
}

/// Regression (issue 17): an error with an I/O cause printed it twice
/// ("X: Not a directory (os error 20): Not a directory (os error 20)").
#[test]
fn an_io_error_is_printed_once() {
    let (_t, case) = channel("0.001");
    std::fs::create_dir_all(case.join("fbi")).unwrap();
    std::fs::write(out_dir(&case), "not a directory").unwrap();
    let o = run(&case, &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert_eq!(e.matches("Not a directory").count(), 1, "{e}");
}

/// Regression (issue 17): a `run.pvd` that is a directory left a
/// `.run.pvd.tmpNNN` behind.
#[test]
fn a_failed_atomic_write_leaves_no_temporary() {
    let (_t, case) = channel("0.002");
    ok(&run(&case, &[]), "first run");
    let pvd = out_dir(&case).join("run.pvd");
    std::fs::remove_file(&pvd).unwrap();
    std::fs::create_dir(&pvd).unwrap();
    let o = run(&case, &["--restart", "latest", "--end-time", "0.003"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("run.pvd"), "{e}");
    let left: Vec<String> = std::fs::read_dir(out_dir(&case))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.contains(".tmp"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

/// Regression (issue 17): binary junk as controlDict was echoed raw to the
/// terminal.
#[test]
fn binary_junk_is_not_echoed_raw() {
    let (_t, case) = channel("0.001");
    let junk: Vec<u8> = (0..=255u8).cycle().take(600).collect();
    std::fs::write(case.join("system/controlDict"), junk).unwrap();
    let o = run(&case, &[]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8(o.stderr.clone()).expect("stderr is UTF-8");
    assert!(e.contains("system/controlDict:"), "{e}");
    let raw: Vec<char> = e
        .chars()
        .filter(|c| (c.is_control() && *c != '\n') || *c == '\u{fffd}')
        .collect();
    assert!(raw.is_empty(), "raw characters {raw:?} in {e:?}");
}

/// Regression (issue 17): times were printed as sums of steps
/// (0.9999999999999999); counts in monitor.csv as floats (`2.1e1`) and
/// without units.
#[test]
fn times_are_whole_steps_and_counts_integers_with_units() {
    let (_t, case) = channel("1");
    common::set_control(&case, "deltaT", "0.1");
    common::set_control(&case, "writeInterval", "5");
    let o = run(&case, &[]);
    ok(&o, "run");
    assert!(stdout(&o).contains("10 steps to t = 1, "), "{}", stdout(&o));
    let text = std::fs::read_to_string(out_dir(&case).join("monitor.csv")).unwrap();
    let rows: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
    let col = |name: &str| rows[0].iter().position(|n| *n == name).unwrap();
    assert_eq!(rows.last().unwrap()[col("time")], "1e0", "{text}");
    assert_eq!(rows[3][col("time")], "3e-1", "{text}");
    for name in [
        "step",
        "newton_iterations",
        "linear_iterations",
        "rejected_steps",
    ] {
        for r in &rows[1..] {
            assert!(
                r[col(name)].parse::<u64>().is_ok(),
                "{name}: {}",
                r[col(name)]
            );
        }
    }
    let units: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out_dir(&case).join("monitor.units.json")).unwrap(),
    )
    .unwrap();
    let cols = units["columns"].as_array().unwrap();
    assert_eq!(cols.len(), rows[0].len());
    for (c, name) in cols.iter().zip(&rows[0]) {
        assert_eq!(c["name"], *name);
    }
    assert_eq!(cols[col("time")]["unit"], "s");
    assert_eq!(cols[col("step")]["integer"], true);
    assert_eq!(cols[col("max_u")]["unit"], "m/s");
    // The readers of the code read integer columns as before.
    let t = fbi::output::MonitorTable::read(&out_dir(&case).join("monitor.csv")).unwrap();
    assert_eq!(
        t.column("step").unwrap(),
        (1..=10).map(f64::from).collect::<Vec<_>>()
    );
    let pvd = std::fs::read_to_string(out_dir(&case).join("run.pvd")).unwrap();
    assert!(
        pvd.contains("timestep=\"1e0\"") && !pvd.contains("9.999"),
        "{pvd}"
    );
}

/// Regression (issue 17): `fbi foam parse-check` on files without a
/// FoamFile header reported "parsed 0, failed 0, skipped 0" and exit 0.
#[test]
fn parse_check_counts_files_without_a_header() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("notes.txt"), "hello\n").unwrap();
    std::fs::write(d.path().join("Allrun"), "#!/bin/sh\n").unwrap();
    let o = fbi(&["foam", "parse-check", d.path().to_str().unwrap()]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("no OpenFOAM file to check (2 files, none with a FoamFile header)"),
        "{e}"
    );
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/channel/system/controlDict");
    std::fs::copy(src, d.path().join("controlDict")).unwrap();
    let o = fbi(&["foam", "parse-check", d.path().to_str().unwrap()]);
    ok(&o, "parse-check");
    assert!(
        stdout(&o).contains("parsed 1, failed 0, skipped 0 (binary)"),
        "{}",
        stdout(&o)
    );
    assert!(
        stdout(&o).contains("2 files without a FoamFile header (not checked)"),
        "{}",
        stdout(&o)
    );
}

/// Regression (issue 17): `<CASE>` had no help text, `--exchange` did not
/// list its values.
#[test]
fn run_help_names_the_case_and_the_exchange_values() {
    let o = fbi(&["run", "--help"]);
    ok(&o, "help");
    let h = stdout(&o);
    assert!(h.contains("The case directory"), "{h}");
    assert!(h.contains("[possible values: pipe, file]"), "{h}");
    assert!(h.contains("--no-memory-check"), "{h}");
    let o = run(Path::new("x"), &["--exchange", "fifo"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("[possible values: pipe, file]"),
        "{}",
        stderr(&o)
    );
}

/// Regression (issue 17): `fbi compare --end-time 0.02` ran both paths and
/// then failed with "no output time in common"; now it refuses before
/// running anything.
#[test]
fn compare_before_the_first_write_time_is_refused_before_running() {
    let (_t, case) = obstacle();
    let o = fbi(&["compare", case.to_str().unwrap(), "--end-time", "0.02"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("--end-time 0.02 is before the first write time t = 0.05 of system/controlDict"),
        "{e}"
    );
    assert!(
        !out_dir(&case).exists() && !case.join("fbi/openfoam").exists(),
        "something ran"
    );
}

/// Issue 17 ("no pictures"): `fbi plot CASE` draws monitor columns over
/// time as SVG and PNG next to monitor.csv; the SVG parses as XML (Python's
/// ElementTree) with one line per panel, the PNG decodes at the SVG's size
/// with its text drawn (the embedded font: no font file on this machine is
/// read), and the run's profile.json becomes a bar chart of its stages.
#[test]
fn plot_draws_monitor_columns_over_time_as_svg() {
    let (_t, case) = channel("0.005");
    ok(&run(&case, &[]), "run");
    let c = case.to_str().unwrap();
    let o = fbi(&["plot", c, "--columns", "max_u,newton_iterations"]);
    ok(&o, "plot");
    let svg = out_dir(&case).join("monitor.svg");
    assert!(
        stdout(&o).contains("max_u, newton_iterations over time (5 rows)"),
        "{}",
        stdout(&o)
    );
    let parsed = Command::new("/usr/bin/python3")
        .args(["-c", "import sys, xml.etree.ElementTree as E; r = E.parse(sys.argv[1]).getroot(); print(sum(1 for e in r.iter() if e.tag.endswith('polyline') and e.get('stroke') == '#0000FF'))"])
        .arg(&svg)
        .output()
        .expect("python3");
    assert!(
        parsed.status.success(),
        "{}",
        String::from_utf8_lossy(&parsed.stderr)
    );
    assert_eq!(String::from_utf8_lossy(&parsed.stdout).trim(), "2");
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.contains("max_u (m/s)") && text.contains("newton_iterations (1)"),
        "axis labels with units"
    );
    let (w, h, rgba) = common::decode_png(&out_dir(&case).join("monitor.png"));
    assert_eq!((w, h), (900, 520), "two stacked panels of 900 x 260");
    // Anti-aliased 1 px lines: blue well above red and green.
    assert!(
        rgba.chunks(4)
            .filter(|p| p[2] > 200 && p[0] < 200 && p[1] < 200 && p[2] - p[0] > 60)
            .count()
            > 500,
        "blue lines drawn"
    );
    assert!(
        rgba.chunks(4).filter(|p| p[0] < 60 && p[2] < 60).count() > 500,
        "dark text drawn"
    );
    // The profile: one bar per stage, named on the axis.
    let profile = std::fs::read_to_string(out_dir(&case).join("profile.svg")).unwrap();
    for stage in ["fluid: linear solves", "output (VTU/PVD)", "other"] {
        assert!(
            profile.contains(&format!(">\n{stage}\n</text>")),
            "{stage} in profile.svg"
        );
    }
    let (w, _, _) = common::decode_png(&out_dir(&case).join("profile.png"));
    assert_eq!(w, 900);
    assert!(stdout(&o).contains("stage times in"), "{}", stdout(&o));
    let o = fbi(&["plot", c, "--columns", "max_uu"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("no column 'max_uu'; the monitor has: time, step"),
        "{}",
        stderr(&o)
    );
}
