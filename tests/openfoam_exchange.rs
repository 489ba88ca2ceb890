//! The fbiMomentumSource adapter driven by a Rust sidecar through the real
//! pimpleFoam: sign and implicitness of the penalty, pipe against file
//! mode, serial against decomposed runs, and crash handling on both sides.
//!
//! Cases: adapters/openfoam/test-cases/{periodic,channel}. The adapter
//! library must be built (adapters/openfoam/install.sh, which tests/run
//! calls); without OpenFOAM the tests skip, unless FBI_REQUIRE_OPENFOAM=1.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use common::{adapter_dir, copy_case, foam_command, have_adapter, run_foam, wait_bounded};
use fbi::sidecar::{Exchange, ExchangeError, ExchangeParams, Mode, Sources, Velocities};

/// A fresh copy of a test case with its mesh, the exchange set to `mode`,
/// the adapter's timeout and, optionally, another endTime.
struct Case {
    _tmp: tempfile::TempDir,
    dir: PathBuf,
    params: ExchangeParams,
}

fn case(name: &str, mode: Mode, timeout_s: u32, end_time: Option<&str>) -> Case {
    let (tmp, dir) = copy_case(&adapter_dir().join("test-cases").join(name));
    run_foam("blockMesh", &dir);
    let fvoptions = dir.join("system/fvOptions");
    let text = std::fs::read_to_string(&fvoptions).unwrap();
    let text = text
        .replace("mode        pipe;", &format!("mode        {mode};"))
        .replace("timeout     20;", &format!("timeout     {timeout_s};"));
    std::fs::write(&fvoptions, text).unwrap();
    if let Some(t) = end_time {
        let cd = dir.join("system/controlDict");
        let text = std::fs::read_to_string(&cd).unwrap();
        let text: String = text
            .lines()
            .map(|l| {
                if l.starts_with("endTime") {
                    format!("endTime {t};\n")
                } else {
                    format!("{l}\n")
                }
            })
            .collect();
        std::fs::write(&cd, text).unwrap();
    }
    let params = ExchangeParams {
        mode,
        dir: dir.join("fbi-exchange"),
        timeout: Duration::from_secs(20),
    };
    Case {
        _tmp: tmp,
        dir,
        params,
    }
}

/// pimpleFoam on the case, serial or under mpirun; output in log.solver.
fn start_solver(dir: &Path, np: usize) -> Child {
    start(dir, "pimpleFoam", np)
}

fn start(dir: &Path, solver: &str, np: usize) -> Child {
    let log = std::fs::File::create(dir.join("log.solver")).unwrap();
    let lib_dir = adapter_dir().join("build");
    let mut c = if np == 1 {
        foam_command(solver, dir)
    } else {
        let mut c = Command::new("mpirun");
        c.args([
            "--oversubscribe",
            "-np",
            &np.to_string(),
            "-x",
            "FOAM_ETC",
            "-x",
            "WM_PROJECT_DIR",
            "-x",
            "LD_LIBRARY_PATH",
            solver,
            "-parallel",
            "-case",
        ])
        .arg(dir);
        // OpenMPI refuses root (CI, sessions) unless told twice.
        c.env("OMPI_ALLOW_RUN_AS_ROOT", "1")
            .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
        c.env("FOAM_ETC", common::FOAM_ETC)
            .env("WM_PROJECT_DIR", common::WM_PROJECT_DIR);
        c
    };
    c.env("LD_LIBRARY_PATH", lib_dir)
        .stdin(Stdio::null())
        .stdout(log.try_clone().unwrap())
        .stderr(log);
    c.spawn()
        .unwrap_or_else(|e| panic!("cannot start {solver}: {e}"))
}

fn solver_log(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("log.solver")).unwrap_or_default()
}

/// Connects to the solver, failing with its log if it dies first.
fn connect(params: &ExchangeParams, solver: &mut Child, dir: &Path) -> Exchange {
    let p = params.clone();
    let h = std::thread::spawn(move || Exchange::connect(&p));
    loop {
        if h.is_finished() {
            return h
                .join()
                .unwrap()
                .unwrap_or_else(|e| panic!("connect: {e}; solver log:\n{}", solver_log(dir)));
        }
        if let Some(s) = solver.try_wait().unwrap() {
            panic!(
                "pimpleFoam exited ({s}) before connecting; log:\n{}",
                solver_log(dir)
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The internal field of a written volVectorField (ascii).
fn read_u(path: &Path) -> Vec<[f64; 3]> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let rest = &text[text
        .find("internalField")
        .unwrap_or_else(|| panic!("{}: no internalField", path.display()))..];
    let rest = &rest[rest.find("List<vector>").unwrap_or_else(|| {
        panic!(
            "{}: internalField is not a nonuniform List<vector>",
            path.display()
        )
    }) + 12..];
    let open = rest.find('(').unwrap();
    let n: usize = rest[..open].trim().parse().unwrap();
    let nums: Vec<f64> = rest[open + 1..]
        .split(|c: char| c == '(' || c == ')' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .take(3 * n)
        .map(|s| s.parse().unwrap())
        .collect();
    assert_eq!(nums.len(), 3 * n, "{}: short internalField", path.display());
    nums.chunks(3).map(|c| [c[0], c[1], c[2]]).collect()
}

fn max_diff(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| (0..3).map(move |i| (x[i] - y[i]).abs()))
        .fold(0.0, f64::max)
}

// --- the channel's sidecar --------------------------------------------------

/// The penalised band: a 2x2x2 block of cells in the middle of the channel
/// (cells are numbered i + 16 (j + 4 k)).
fn band() -> Vec<usize> {
    let mut b = Vec::new();
    for k in 1..3 {
        for j in 1..3 {
            for i in 7..9 {
                b.push(i + 16 * (j + 4 * k));
            }
        }
    }
    b
}
const KAPPA: f64 = 200.0;
const TARGET: [f64; 3] = [0.1, 0.0, 0.0];

/// A constant penalty pulling the band towards TARGET. Every other step the
/// request also asks for cell 0, so request changes are exercised.
/// `on_step(k)` runs after step k's sources went out.
fn serve_band(
    ex: &mut Exchange,
    mut on_step: impl FnMut(usize),
) -> Result<Vec<Velocities>, ExchangeError> {
    let band = band();
    let sources = Sources {
        cells: band.clone(),
        kappa: vec![KAPPA; band.len()],
        su: vec![TARGET.map(|t| KAPPA * t); band.len()],
    };
    ex.send_cell_request(&band)?;
    let mut seen = Vec::new();
    let mut expect = band.len();
    while let Some(v) = ex.recv_velocities()? {
        assert_eq!(
            v.u.len(),
            expect,
            "step {}: velocities for the active request",
            v.time_index
        );
        let mut next = band.clone();
        if seen.len() % 2 == 0 {
            next.push(0);
        }
        expect = next.len();
        ex.send_cell_request(&next)?;
        ex.send_sources(&sources)?;
        seen.push(v);
        on_step(seen.len());
    }
    Ok(seen)
}

struct ChannelRun {
    u: Vec<[f64; 3]>,
    steps: usize,
}

/// The coupled channel to t = 0.4 (20 steps), serial or on `np` ranks.
fn run_channel(mode: Mode, np: usize) -> ChannelRun {
    let c = case("channel", mode, 20, None);
    if np > 1 {
        run_foam("decomposePar", &c.dir);
    }
    Exchange::prepare(&c.params).unwrap();
    let mut solver = start_solver(&c.dir, np);
    let mut ex = connect(&c.params, &mut solver, &c.dir);
    assert_eq!(ex.mesh().n_cells, 256);
    assert_eq!(ex.mesh().n_ranks, np);
    let seen = serve_band(&mut ex, |_| {})
        .unwrap_or_else(|e| panic!("sidecar: {e}; solver log:\n{}", solver_log(&c.dir)));
    let status = wait_bounded(&mut solver, Duration::from_secs(60), "pimpleFoam", || {
        solver_log(&c.dir)
    });
    assert!(
        status.success(),
        "pimpleFoam failed ({status}):\n{}",
        solver_log(&c.dir)
    );
    // Steps 1..20 in order, time and dt as the controlDict says.
    assert_eq!(
        seen.iter().map(|v| v.time_index).collect::<Vec<_>>(),
        (1..=20).collect::<Vec<u64>>()
    );
    assert!(seen.iter().all(|v| (v.dt - 0.02).abs() < 1e-12));
    if np > 1 {
        run_foam("reconstructPar", &c.dir);
    }
    ChannelRun {
        u: read_u(&c.dir.join("0.4/U")),
        steps: seen.len(),
    }
}

fn serial_pipe_channel() -> &'static ChannelRun {
    static RUN: OnceLock<ChannelRun> = OnceLock::new();
    RUN.get_or_init(|| run_channel(Mode::Pipe, 1))
}

// --- tests --------------------------------------------------------------------

/// Uniform flow in a fully periodic box with a uniform penalty: every cell
/// follows the implicit-Euler recursion u^{n+1} = (u^n + dt su)/(1 + dt kappa)
/// exactly. kappa dt = 10 would blow up any explicit treatment (factor -9
/// per step), and a wrong sign would push u away from su/kappa.
fn periodic_recursion(solver_name: &str) {
    let c = case("periodic", Mode::Pipe, 20, None);
    Exchange::prepare(&c.params).unwrap();
    let mut solver = start(&c.dir, solver_name, 1);
    let mut ex = connect(&c.params, &mut solver, &c.dir);
    let n = ex.mesh().n_cells;
    assert_eq!(n, 64);
    let (kappa, target, dt) = (1000.0, [0.2, 0.0, 0.1], 0.01);
    let cells: Vec<usize> = (0..n).collect();
    ex.send_cell_request(&cells).unwrap();
    let sources = Sources {
        cells: cells.clone(),
        kappa: vec![kappa; n],
        su: vec![target.map(|t| kappa * t); n],
    };
    let mut expected = [1.0, 0.5, -0.25];
    let mut steps = 0;
    while let Some(v) = ex.recv_velocities().unwrap() {
        let err = max_diff(&v.u, &vec![expected; n]);
        assert!(
            err < 1e-10,
            "step {}: velocities off the recursion by {err:e}",
            v.time_index
        );
        ex.send_sources(&sources).unwrap();
        for i in 0..3 {
            expected[i] = (expected[i] + dt * kappa * target[i]) / (1.0 + dt * kappa);
        }
        steps += 1;
    }
    assert!(
        wait_bounded(&mut solver, Duration::from_secs(60), solver_name, || {
            solver_log(&c.dir)
        })
        .success(),
        "{}",
        solver_log(&c.dir)
    );
    assert_eq!(steps, 5);
    let u = read_u(&c.dir.join("0.05/U"));
    let err = max_diff(&u, &vec![expected; n]);
    assert!(err < 1e-10, "written U off the recursion by {err:e}");
    // Five steps of factor 1/11 brought u within 1e-5 of the target.
    assert!(max_diff(&u, &vec![target; n]) < 1e-5);
}

#[test]
fn periodic_box_follows_the_implicit_penalty_recursion_pimple() {
    if have_adapter("periodic_box_follows_the_implicit_penalty_recursion_pimple") {
        periodic_recursion("pimpleFoam");
    }
}

#[test]
fn periodic_box_follows_the_implicit_penalty_recursion_piso() {
    if have_adapter("periodic_box_follows_the_implicit_penalty_recursion_piso") {
        periodic_recursion("pisoFoam");
    }
}

#[test]
fn channel_penalty_slows_the_band_towards_its_target() {
    if !have_adapter("channel_penalty_slows_the_band_towards_its_target") {
        return;
    }
    let coupled = serial_pipe_channel();
    assert_eq!(coupled.steps, 20);
    // The same channel without the option.
    let c = case("channel", Mode::Pipe, 20, None);
    std::fs::remove_file(c.dir.join("system/fvOptions")).unwrap();
    let mut solver = start_solver(&c.dir, 1);
    assert!(
        wait_bounded(&mut solver, Duration::from_secs(60), "pimpleFoam", || {
            solver_log(&c.dir)
        })
        .success(),
        "{}",
        solver_log(&c.dir)
    );
    let free = read_u(&c.dir.join("0.4/U"));
    let mean_ux =
        |u: &[[f64; 3]]| band().iter().map(|&b| u[b][0]).sum::<f64>() / band().len() as f64;
    let (with, without) = (mean_ux(&coupled.u), mean_ux(&free));
    eprintln!(
        "band mean u_x: coupled {with:.4}, uncoupled {without:.4}, target {}",
        TARGET[0]
    );
    assert!(without > 0.9, "uncoupled band flows at {without}");
    // kappa dt = 4 against convection u/h = 8 1/s: u_x stays within a fraction of the inflow.
    assert!(
        (with - TARGET[0]).abs() < 0.1 * (without - TARGET[0]),
        "coupled band at {with}, uncoupled {without}"
    );
}

#[test]
fn channel_file_mode_matches_pipe_mode() {
    if !have_adapter("channel_file_mode_matches_pipe_mode") {
        return;
    }
    let file = run_channel(Mode::File, 1);
    let d = max_diff(&file.u, &serial_pipe_channel().u);
    eprintln!("file vs pipe: max |dU| = {d:e}");
    assert!(d <= 1e-12, "file and pipe mode differ by {d:e}");
}

#[test]
fn channel_on_two_ranks_matches_serial() {
    if !have_adapter("channel_on_two_ranks_matches_serial") {
        return;
    }
    let par = run_channel(Mode::Pipe, 2);
    let d = max_diff(&par.u, &serial_pipe_channel().u);
    eprintln!("2 ranks vs serial: max |dU| = {d:e}");
    // Linear solves to 1e-13 (measured: 2e-14 after 20 steps).
    assert!(d <= 1e-11, "decomposed run differs from serial by {d:e}");
}

/// The sidecar as a process of its own, for the kill tests: this test
/// binary re-run with FBI_TEST_PEER_DIR set serves the band and writes
/// `<dir>/peer-step-<k>` after each step.
#[test]
fn sidecar_peer_process() {
    let Ok(dir) = std::env::var("FBI_TEST_PEER_DIR") else {
        return;
    };
    let mode: Mode = std::env::var("FBI_TEST_PEER_MODE")
        .unwrap()
        .parse()
        .unwrap();
    let params = ExchangeParams {
        mode,
        dir: PathBuf::from(&dir),
        timeout: Duration::from_secs(20),
    };
    let mut ex = Exchange::connect(&params).unwrap();
    serve_band(&mut ex, |k| {
        std::fs::write(Path::new(&dir).join(format!("peer-step-{k}")), "").unwrap()
    })
    .unwrap();
}

fn killed_sidecar_stops_the_solver(mode: Mode) {
    // A long run that only the kill ends; the adapter's timeout is 30 s, so
    // an exit well before that comes from EOF (pipe) or the pid check (file).
    let c = case("channel", mode, 30, Some("1000"));
    Exchange::prepare(&c.params).unwrap();
    let mut peer = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "sidecar_peer_process",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("FBI_TEST_PEER_DIR", &c.params.dir)
        .env("FBI_TEST_PEER_MODE", mode.to_string())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut solver = start_solver(&c.dir, 1);
    let marker = c.params.dir.join("peer-step-3");
    let t0 = Instant::now();
    while !marker.exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the peer never reached step 3; solver log:\n{}",
            solver_log(&c.dir)
        );
        assert!(
            solver.try_wait().unwrap().is_none(),
            "pimpleFoam ended early:\n{}",
            solver_log(&c.dir)
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    peer.kill().unwrap();
    peer.wait().unwrap();
    let killed = Instant::now();
    let status = wait_bounded(
        &mut solver,
        Duration::from_secs(45),
        "pimpleFoam after the sidecar was killed",
        || solver_log(&c.dir),
    );
    let log = solver_log(&c.dir);
    eprintln!(
        "{mode}: pimpleFoam exited {:?} after the kill ({status})",
        killed.elapsed()
    );
    assert!(
        !status.success(),
        "pimpleFoam succeeded although its sidecar died:\n{log}"
    );
    let want = match mode {
        Mode::Pipe => "the sidecar closed",
        Mode::File => "died while the adapter waited",
    };
    assert!(
        log.contains("fbiMomentumSource 'fbiCoupling' (rank 0)") && log.contains(want),
        "no clear message ('{want}') in:\n{log}"
    );
}

#[test]
fn killed_sidecar_stops_the_solver_pipe() {
    if have_adapter("killed_sidecar_stops_the_solver_pipe") {
        killed_sidecar_stops_the_solver(Mode::Pipe);
    }
}

#[test]
fn killed_sidecar_stops_the_solver_file() {
    if have_adapter("killed_sidecar_stops_the_solver_file") {
        killed_sidecar_stops_the_solver(Mode::File);
    }
}

fn killed_solver_fails_the_sidecar(mode: Mode) {
    let c = case("channel", mode, 30, Some("1000"));
    Exchange::prepare(&c.params).unwrap();
    let mut solver = start_solver(&c.dir, 1);
    let mut ex = connect(&c.params, &mut solver, &c.dir);
    // Killed, not reaped: in file mode the zombie must count as dead.
    let e = serve_band(&mut ex, |k| {
        if k == 3 {
            solver.kill().unwrap();
        }
    })
    .unwrap_err();
    let _ = solver.wait();
    let msg = e.to_string();
    eprintln!("{mode}: {msg}");
    let want = match mode {
        Mode::Pipe => "the adapter closed",
        Mode::File => "the adapter process",
    };
    assert!(
        msg.starts_with("rank 0: ") && msg.contains(want) && !msg.contains("timed out"),
        "unclear error: {msg}"
    );
}

#[test]
fn killed_solver_fails_the_sidecar_pipe() {
    if have_adapter("killed_solver_fails_the_sidecar_pipe") {
        killed_solver_fails_the_sidecar(Mode::Pipe);
    }
}

#[test]
fn killed_solver_fails_the_sidecar_file() {
    if have_adapter("killed_solver_fails_the_sidecar_file") {
        killed_solver_fails_the_sidecar(Mode::File);
    }
}

fn mode_of(p: &Path) -> u32 {
    use std::os::unix::fs::PermissionsExt;
    std::fs::symlink_metadata(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .permissions()
        .mode()
        & 0o7777
}

/// Regression (issue 17), the adapter's side of the exchange: its FIFOs
/// were created 0666 in a directory anyone could enter, and a FIFO planted
/// by another user was used. Now: directories 0700, FIFOs 0600, another
/// user's FIFO refused with a message that says so.
#[test]
fn adapter_exchange_is_private_and_refuses_foreign_fifos() {
    if !have_adapter("adapter_exchange_is_private_and_refuses_foreign_fifos") {
        return;
    }
    // No sidecar: the adapter creates the exchange and then times out.
    let c = case("channel", Mode::Pipe, 2, None);
    let mut solver = start_solver(&c.dir, 1);
    let status = wait_bounded(&mut solver, Duration::from_secs(60), "pimpleFoam without a sidecar", || {
        solver_log(&c.dir)
    });
    assert!(!status.success(), "{}", solver_log(&c.dir));
    let rank = c.params.dir.join("rank0");
    assert_eq!(mode_of(&c.params.dir), 0o700);
    assert_eq!(mode_of(&rank), 0o700);
    for f in ["a2s.fifo", "s2a.fifo"] {
        assert_eq!(mode_of(&rank.join(f)), 0o600, "{f}");
    }
    // Another user's FIFO in its place (planting one needs root, as
    // tests/run and CI run).
    let fifo = rank.join("a2s.fifo");
    let cpath = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    if unsafe { libc::lchown(cpath.as_ptr(), 65534, 65534) } != 0 {
        assert_ne!(unsafe { libc::geteuid() }, 0, "root could not chown");
        eprintln!("adapter_exchange_is_private_and_refuses_foreign_fifos: not root, no foreign FIFO");
        return;
    }
    let mut solver = start_solver(&c.dir, 1);
    let status = wait_bounded(&mut solver, Duration::from_secs(60), "pimpleFoam with a foreign FIFO", || {
        solver_log(&c.dir)
    });
    let log = solver_log(&c.dir);
    assert!(!status.success(), "{log}");
    assert!(
        log.contains("a2s.fifo: owned by user 65534, not by this user"),
        "no clear message in:\n{log}"
    );
}
