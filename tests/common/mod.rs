//! Shared helpers for integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output};
use std::time::{Duration, Instant};

/// Where Debian's OpenFOAM v1912 keeps its configuration.
pub const FOAM_ETC: &str = "/usr/share/openfoam/etc";
pub const WM_PROJECT_DIR: &str = "/usr/share/openfoam";
/// Debian's openfoam-examples tutorials.
pub const TUTORIALS: &str = "/usr/share/doc/openfoam-examples/examples";

/// True when the test suite must not skip OpenFOAM tests (set by tests/run, used on CI).
pub fn openfoam_required() -> bool {
    std::env::var("FBI_REQUIRE_OPENFOAM")
        .map(|v| v == "1")
        .unwrap_or(false)
}

/// Returns whether an OpenFOAM utility is available. When it is not, the
/// test either fails (FBI_REQUIRE_OPENFOAM=1) or prints why it skips.
pub fn have_openfoam(test: &str) -> bool {
    let ok = Path::new("/usr/bin/blockMesh").exists() && Path::new(FOAM_ETC).exists();
    if !ok {
        assert!(!openfoam_required(), "{test}: OpenFOAM is required (FBI_REQUIRE_OPENFOAM=1) but /usr/bin/blockMesh or {FOAM_ETC} is missing; run tests/run");
        eprintln!("SKIPPED {test}: OpenFOAM not installed (run tests/run to install it)");
    }
    ok
}

/// An OpenFOAM utility command with the environment Debian's package needs.
pub fn foam_command(utility: &str, case: &Path) -> Command {
    let mut c = Command::new(utility);
    c.arg("-case").arg(case);
    c.env("FOAM_ETC", FOAM_ETC)
        .env("WM_PROJECT_DIR", WM_PROJECT_DIR);
    c
}

/// Runs an OpenFOAM utility on a case, panicking with its log on failure.
pub fn run_foam(utility: &str, case: &Path) -> String {
    let out = foam_command(utility, case)
        .output()
        .unwrap_or_else(|e| panic!("cannot start {utility}: {e}"));
    let log =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "{utility} failed on {}:\n{log}",
        case.display()
    );
    log
}

/// Copies a directory tree (a case) into a fresh temporary directory.
pub fn copy_case(src: &Path) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dst = tmp.path().join(src.file_name().unwrap_or_default());
    // Without the case's own `fbi/` output: a run of the repository case
    // (the README's main job) must not leak restart files into a test.
    fbi::verify::cases::copy_case(src, &dst).expect("copy case");
    (tmp, dst)
}

/// Path to the `fbi` binary built for this test run.
pub fn fbi_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_fbi"))
}

/// The adapter's source and build directory.
pub fn adapter_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("adapters/openfoam")
}

/// True when OpenFOAM and an up-to-date adapter library are there; fails
/// instead of skipping under FBI_REQUIRE_OPENFOAM=1.
pub fn have_adapter(test: &str) -> bool {
    if !have_openfoam(test) {
        return false;
    }
    let lib = adapter_dir().join("build/libfbiMomentumSource.so");
    let Ok(built) = std::fs::metadata(&lib).and_then(|m| m.modified()) else {
        assert!(
            !openfoam_required(),
            "{test}: {} is missing; run adapters/openfoam/install.sh",
            lib.display()
        );
        eprintln!(
            "SKIPPED {test}: {} not built (run adapters/openfoam/install.sh)",
            lib.display()
        );
        return false;
    };
    for e in std::fs::read_dir(adapter_dir().join("src")).unwrap() {
        let src = e.unwrap().path();
        let changed = std::fs::metadata(&src).unwrap().modified().unwrap();
        assert!(
            changed <= built,
            "{test}: {} is newer than {}; rebuild with adapters/openfoam/install.sh",
            src.display(),
            lib.display()
        );
    }
    true
}

/// The internal field of a written volVectorField (ascii, nonuniform).
pub fn read_cell_vectors(path: &Path) -> Vec<[f64; 3]> {
    let f: fbi::foam::VolField<[f64; 3]> =
        fbi::foam::read_vol_field(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    match f.internal {
        fbi::foam::FieldData::Nonuniform(v) => v,
        fbi::foam::FieldData::Uniform(_) => panic!("{}: uniform internalField", path.display()),
    }
}

/// Largest component-wise difference of two vector fields.
pub fn max_abs_diff(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| (0..3).map(move |i| (x[i] - y[i]).abs()))
        .fold(0.0, f64::max)
}

/// Sets entries `key value;` of an OpenFOAM-style dictionary file (a case
/// file of a test copy) by key, wherever the entry stands: on its own line,
/// several to a line (`nx 24;  ny 8;`), or inside a one-line
/// sub-dictionary (`analysis { type dynamic; dt 0.01; }`). Comments are
/// skipped, so a commented-out alternative is left alone. Panics when a
/// key is not an entry of the file or is one more than once.
pub fn set_entries(path: &Path, entries: &[(&str, &str)]) {
    let mut text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    for (key, value) in entries {
        let spans = entry_values(&text, key);
        assert!(
            spans.len() == 1,
            "{}: entry '{key}' found {} times (expected once)",
            path.display(),
            spans.len()
        );
        text.replace_range(spans[0].clone(), value);
    }
    std::fs::write(path, text).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
}

/// Byte ranges of the values of every entry `key value;` in `text`.
fn entry_values(text: &str, key: &str) -> Vec<std::ops::Range<usize>> {
    let b = text.as_bytes();
    let n = b.len();
    let mut out = Vec::new();
    let mut i = 0;
    // At the start of an entry: after the file start, '{', '}' or ';'.
    let mut entry_start = true;
    while i < n {
        if b[i..].starts_with(b"//") {
            while i < n && b[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        if b[i..].starts_with(b"/*") {
            i = text[i + 2..].find("*/").map_or(n, |k| i + 2 + k + 2);
            continue;
        }
        match b[i] {
            c if c.is_ascii_whitespace() => i += 1,
            b'{' | b'}' | b';' => {
                entry_start = true;
                i += 1;
            }
            b'(' | b')' => {
                entry_start = false;
                i += 1;
            }
            b'"' => {
                i = text[i + 1..].find('"').map_or(n, |k| i + 1 + k + 1);
                entry_start = false;
            }
            _ => {
                let start = i;
                while i < n && !b[i].is_ascii_whitespace() && !b"{};()\"".contains(&b[i]) {
                    i += 1;
                }
                if entry_start && &text[start..i] == key {
                    // The value runs to the ';' outside parentheses; a '{'
                    // first makes the key a sub-dictionary, not an entry.
                    let mut j = i;
                    while j < n && b[j].is_ascii_whitespace() {
                        j += 1;
                    }
                    let v0 = j;
                    let mut depth = 0i32;
                    while j < n {
                        match b[j] {
                            b'(' => depth += 1,
                            b')' => depth -= 1,
                            b';' if depth == 0 => break,
                            b'{' | b'}' if depth == 0 => break,
                            _ => {}
                        }
                        j += 1;
                    }
                    if j < n && b[j] == b';' && j > v0 {
                        out.push(v0..text[..j].trim_end().len());
                    }
                }
                entry_start = false;
            }
        }
    }
    out
}

/// Sets the cell counts of a copied case: the `nx ..; ny ..; nz ..;` line
/// of `system/caseSize` when the case has one (obstacle, lattice), else of
/// `system/blockMeshDict`. Other entries on that line are kept.
pub fn set_cells(case: &Path, n: [usize; 3]) {
    let file = if case.join("system/caseSize").exists() {
        case.join("system/caseSize")
    } else {
        case.join("system/blockMeshDict")
    };
    edit_line(&file, "nx ", |line| {
        let mut out = Vec::new();
        for part in line.split(';').map(str::trim).filter(|p| !p.is_empty()) {
            let key = part.split_whitespace().next().unwrap_or("");
            let v = match key {
                "nx" => n[0].to_string(),
                "ny" => n[1].to_string(),
                "nz" => n[2].to_string(),
                _ => part[key.len()..].trim().to_string(),
            };
            out.push(format!("{key} {v};"));
        }
        out.join("  ")
    });
}

/// Sets a top-level entry of `system/controlDict` (`endTime`, `deltaT`, ...).
pub fn set_control(case: &Path, key: &str, value: &str) {
    let file = case.join("system/controlDict");
    edit_line(&file, &format!("{key} "), |_| format!("{key}    {value};"));
}

/// Replaces the body of the top-level `beams { ... }` dictionary of
/// `constant/beamProperties`.
pub fn set_beams(case: &Path, body: &str) {
    replace_block(&case.join("constant/beamProperties"), "beams", body);
}

/// Replaces the body of the top-level `monitors { ... }` dictionary of
/// `constant/beamProperties`.
pub fn set_monitors(case: &Path, body: &str) {
    replace_block(&case.join("constant/beamProperties"), "monitors", body);
}

/// Sets the `analysis` entry of `constant/beamProperties` (`{ type dynamic; ... }`).
pub fn set_analysis(case: &Path, value: &str) {
    let file = case.join("constant/beamProperties");
    edit_line(&file, "analysis ", |_| format!("analysis    {value}"));
}

/// The first line of `file` that starts (after indentation, outside `//`
/// comments) with `start` is replaced by `f(line)`; panics when there is none.
fn edit_line(file: &Path, start: &str, f: impl Fn(&str) -> String) {
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let mut done = false;
    let lines: Vec<String> = text
        .lines()
        .map(|l| {
            if !done && l.trim_start().starts_with(start) {
                done = true;
                f(l.trim())
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(done, "{}: no line starts with '{start}'", file.display());
    std::fs::write(file, lines.join("\n") + "\n").unwrap();
}

/// Replaces the body of the top-level dictionary `key` (a line `key` then
/// a line `{`, up to its matching `}`).
fn replace_block(file: &Path, key: &str, body: &str) {
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let head = format!("\n{key}\n{{");
    let k = text
        .find(&head)
        .unwrap_or_else(|| panic!("{}: no top-level '{key}' dictionary", file.display()));
    let open = k + head.len() - 1;
    let mut depth = 0usize;
    let mut close = None;
    for (i, c) in text[open..].char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    close = Some(open + i);
                    break;
                }
            }
            _ => {}
        }
    }
    let close = close.unwrap_or_else(|| panic!("{}: '{key}' is not closed", file.display()));
    let new = format!("{}{{\n{body}\n{}", &text[..open], &text[close..]);
    std::fs::write(file, new).unwrap();
}

/// A run's `fbi/native/monitor.csv`: column names and rows.
pub struct MonitorCsv {
    pub names: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl MonitorCsv {
    pub fn read(case: &Path) -> MonitorCsv {
        let t = fbi::output::MonitorTable::read(&case.join("fbi/native/monitor.csv"))
            .unwrap_or_else(|e| panic!("{e}"));
        MonitorCsv {
            names: t.names,
            rows: t.rows,
        }
    }

    /// The values of one column over the rows.
    pub fn column(&self, name: &str) -> Vec<f64> {
        let i = self
            .names
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("monitor.csv has no column '{name}': {:?}", self.names));
        self.rows.iter().map(|r| r[i]).collect()
    }
}

/// Runs `fbi run CASE`: (exit success, stderr).
pub fn fbi_run(case: &Path) -> (bool, String) {
    let out = fbi_output(case, &[]);
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// Waits for `child` at most `limit` (polling every 20 ms): its exit status,
/// or `None` once a child still running after `limit` has been killed and
/// reaped. No test waits for a child forever.
pub fn try_wait_bounded(child: &mut Child, limit: Duration) -> Option<ExitStatus> {
    let t0 = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return Some(s);
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// [`try_wait_bounded`], a hang a test failure: panics naming `what` and
/// the limit, with `log()` (e.g. the child's log file) when it is not empty.
pub fn wait_bounded(
    child: &mut Child,
    limit: Duration,
    what: &str,
    log: impl Fn() -> String,
) -> ExitStatus {
    try_wait_bounded(child, limit).unwrap_or_else(|| {
        let log = log();
        if log.is_empty() {
            panic!("{what} still running after {limit:?}")
        } else {
            panic!("{what} still running after {limit:?}; log:\n{log}")
        }
    })
}

/// `fbi run CASE ARGS`, whatever its exit status.
pub fn fbi_output(case: &Path, args: &[&str]) -> Output {
    Command::new(fbi_bin())
        .arg("run")
        .arg(case)
        .args(args)
        .output()
        .expect("cannot start fbi")
}

/// `fbi run CASE ARGS`, failing with fbi's output and the case's
/// `log.pimpleFoam` (if any) when it does not succeed.
pub fn fbi_run_ok(case: &Path, args: &[&str]) -> Output {
    let out = fbi_output(case, args);
    assert!(
        out.status.success(),
        "fbi run {} {args:?} failed ({}):\n{}\n{}\nsolver log:\n{}",
        case.display(),
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
        std::fs::read_to_string(case.join("log.pimpleFoam")).unwrap_or_default()
    );
    out
}

/// Width, height and RGBA bytes of a PNG file (every pixel decoded).
pub fn decode_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut d = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut buf = vec![0; d.output_buffer_size().unwrap()];
    let info = d.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgba, "{}", path.display());
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// Fluid parameters of the exact-solution tests: rho 1, mu 0.004, theta as
/// given, Newton to 1e-12 relative / 1e-14 absolute with no step test.
pub fn tight_fluid(theta: f64) -> fbi::fluid::FluidParams {
    fbi::fluid::FluidParams {
        rho: 1.0,
        mu: 0.004,
        theta,
        newton: fbi::fluid::NewtonParams {
            rtol: 1e-12,
            atol: 1e-14,
            step_tol: 0.0,
            ..Default::default()
        },
        ..Default::default()
    }
}
