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
