//! `fbi bench blockmesh-tutorials`: fbi's blockMesh against OpenFOAM's
//! `blockMesh` on every `CASE/system/blockMeshDict` of the OpenFOAM
//! tutorials (Debian's openfoam-examples, `/usr/share/doc/openfoam-examples/examples`,
//! or `$FBI_TUTORIALS`).
//!
//! For each case, in order:
//! 1. copy the case to a temporary directory (without `constant/polyMesh`)
//!    and set `writePrecision 17` and `writeFormat ascii` in its
//!    controlDict, so the points blockMesh writes are the doubles it
//!    computed;
//! 2. build fbi's mesh from the copy's dictionary; an error is "refused by
//!    fbi" with its message (a panic is counted apart and fails the bench);
//! 3. run `blockMesh -case COPY` (FOAM_ETC=/usr/share/openfoam/etc,
//!    WM_PROJECT_DIR=/usr/share/openfoam, at most [`FOAM_TIMEOUT`]); a
//!    failure is "refused by blockMesh" with its FOAM FATAL lines;
//! 4. compare both with [`MeshComparison`] (cells, points to 1e-12 of the
//!    diagonal, patches, faces, owner, neighbour, cell zones): "identical"
//!    or "differing" with what differs.
//!
//! `FBI_BENCH_TUTORIALS_FILTER=SUBSTRING` keeps the cases whose path
//! contains it. Output (`$FBI_BENCH_DIR/blockmesh-tutorials`): one CSV row
//! per case, the report's JSON and a bar chart of the counts.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;

use crate::foam::blockmesh::compare::MeshComparison;
use crate::foam::blockmesh::BlockMeshSpec;
use crate::foam::polymesh::PolyMesh;
use crate::output::plot::{Figure, Panel};
use crate::report::{Cell, Check, Report, Table};

/// Where Debian's openfoam-examples keeps the tutorials.
pub const TUTORIALS: &str = "/usr/share/doc/openfoam-examples/examples";
/// Longest a single `blockMesh` may run (a `#codeStream` compiles first).
pub const FOAM_TIMEOUT: Duration = Duration::from_secs(300);
/// Points agree to this fraction of the bounding-box diagonal.
pub const REL_TOL: f64 = 1e-12;

/// The outcome for one tutorial case.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Identical,
    Differing,
    RefusedByFbi,
    RefusedByBlockMesh,
    RefusedByBoth,
    /// fbi panicked: a bug, whatever the input.
    FbiPanicked,
}

impl Outcome {
    pub const ALL: [Outcome; 6] = [
        Outcome::Identical,
        Outcome::Differing,
        Outcome::RefusedByFbi,
        Outcome::RefusedByBlockMesh,
        Outcome::RefusedByBoth,
        Outcome::FbiPanicked,
    ];
    pub fn name(&self) -> &'static str {
        match self {
            Outcome::Identical => "identical",
            Outcome::Differing => "differing",
            Outcome::RefusedByFbi => "refused by fbi",
            Outcome::RefusedByBlockMesh => "refused by blockMesh",
            Outcome::RefusedByBoth => "refused by both",
            Outcome::FbiPanicked => "fbi panicked",
        }
    }
}

/// One case's result.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CaseResult {
    /// Relative to the tutorials' root.
    pub case: String,
    pub outcome: Outcome,
    pub cells: Option<usize>,
    /// What differs, or why fbi / blockMesh refused.
    pub reason: String,
    pub seconds_fbi: f64,
    pub seconds_blockmesh: f64,
}

/// Every case directory under `root` with a `system/blockMeshDict` (or
/// `.gz`), sorted.
pub fn tutorial_cases(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() && !p.is_symlink() {
                stack.push(p);
            }
        }
        let sys = d.join("system");
        if sys.join("blockMeshDict").is_file() || sys.join("blockMeshDict.gz").is_file() {
            out.push(d);
        }
    }
    out.sort();
    out
}

/// The bench (see the module doc).
pub fn blockmesh_tutorials() -> anyhow::Result<Report> {
    let root =
        std::env::var_os("FBI_TUTORIALS").map_or_else(|| PathBuf::from(TUTORIALS), PathBuf::from);
    anyhow::ensure!(
        root.is_dir(),
        "{}: no OpenFOAM tutorials (install openfoam-examples, or set FBI_TUTORIALS)",
        root.display()
    );
    anyhow::ensure!(
        Path::new("/usr/bin/blockMesh").exists(),
        "/usr/bin/blockMesh: OpenFOAM's blockMesh is not installed (openfoam)"
    );
    let filter = std::env::var("FBI_BENCH_TUTORIALS_FILTER").unwrap_or_default();
    let cases: Vec<PathBuf> = tutorial_cases(&root)
        .into_iter()
        .filter(|c| c.to_string_lossy().contains(&filter))
        .collect();
    anyhow::ensure!(
        !cases.is_empty(),
        "{}: no case with system/blockMeshDict matches '{filter}'",
        root.display()
    );
    let scratch = tempfile_dir()?;
    let mut results = Vec::new();
    for (k, case) in cases.iter().enumerate() {
        let name = case
            .strip_prefix(&root)
            .unwrap_or(case)
            .display()
            .to_string();
        let r = one_case(case, &scratch.join(format!("case{k}")), name)?;
        eprintln!(
            "fbi: bench blockmesh-tutorials: {}/{}: {}: {}{}",
            k + 1,
            cases.len(),
            r.case,
            r.outcome.name(),
            if r.reason.is_empty() {
                String::new()
            } else {
                format!(" ({})", r.reason)
            }
        );
        results.push(r);
    }
    let _ = std::fs::remove_dir_all(&scratch);
    report(&root, &results)
}

fn tempfile_dir() -> anyhow::Result<PathBuf> {
    let d = std::env::temp_dir().join(format!("fbi-bench-tutorials-{}", std::process::id()));
    std::fs::create_dir_all(&d).with_context(|| format!("cannot create {}", d.display()))?;
    Ok(d)
}

fn one_case(case: &Path, copy: &Path, name: String) -> anyhow::Result<CaseResult> {
    copy_tree(case, copy)
        .with_context(|| format!("cannot copy {} to {}", case.display(), copy.display()))?;
    let _ = std::fs::remove_dir_all(copy.join("constant/polyMesh"));
    full_precision(copy)?;
    let dict = copy.join("system/blockMeshDict");

    let t = Instant::now();
    let built = std::panic::catch_unwind(|| {
        BlockMeshSpec::read(&dict).and_then(|spec| spec.build().map(|m| (spec, m)))
    });
    let seconds_fbi = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let foam = run_blockmesh(copy);
    let seconds_blockmesh = t.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(copy);

    let mut r = CaseResult {
        case: name,
        outcome: Outcome::Identical,
        cells: None,
        reason: String::new(),
        seconds_fbi,
        seconds_blockmesh,
    };
    let ours = match built {
        Err(p) => {
            r.outcome = Outcome::FbiPanicked;
            r.reason = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            return Ok(r);
        }
        Ok(x) => x.map_err(|e| one_line(&e.to_string(), copy)),
    };
    let foam = match foam {
        Ok(Err(e)) => {
            r.outcome = Outcome::RefusedByFbi;
            r.reason = format!("cannot read the polyMesh blockMesh wrote: {e}");
            return Ok(r);
        }
        Ok(Ok(m)) => Ok(m),
        Err(e) => Err(e),
    };
    match (ours, foam) {
        (Err(a), Err(b)) => {
            r.outcome = Outcome::RefusedByBoth;
            r.reason = format!("fbi: {a}; blockMesh: {b}");
        }
        (Err(a), Ok(_)) => {
            r.outcome = Outcome::RefusedByFbi;
            r.reason = a;
        }
        (Ok(_), Err(b)) => {
            r.outcome = Outcome::RefusedByBlockMesh;
            r.reason = b;
        }
        (Ok((spec, mesh)), Ok(foam)) => {
            r.cells = Some(foam.n_cells());
            match MeshComparison::new(&spec, &mesh, &foam) {
                Ok(c) => {
                    let d = c.differences(REL_TOL);
                    if !d.is_empty() {
                        r.outcome = Outcome::Differing;
                        r.reason = d.join("; ");
                    }
                }
                Err(e) => {
                    r.outcome = Outcome::RefusedByFbi;
                    r.reason = format!("polyMesh: {e}");
                }
            }
        }
    }
    Ok(r)
}

/// blockMesh's mesh of the copy (Err inside: fbi cannot read what
/// blockMesh wrote), or blockMesh's FOAM FATAL lines.
fn run_blockmesh(copy: &Path) -> Result<Result<PolyMesh, String>, String> {
    let mut child = Command::new("blockMesh")
        .arg("-case")
        .arg(copy)
        .env("FOAM_ETC", "/usr/share/openfoam/etc")
        .env("WM_PROJECT_DIR", "/usr/share/openfoam")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start blockMesh: {e}"))?;
    // Read both pipes while waiting so a chatty blockMesh cannot block.
    let out = child.stdout.take().map(|mut s| {
        std::thread::spawn(move || {
            let mut b = String::new();
            let _ = std::io::Read::read_to_string(&mut s, &mut b);
            b
        })
    });
    let err = child.stderr.take().map(|mut s| {
        std::thread::spawn(move || {
            let mut b = String::new();
            let _ = std::io::Read::read_to_string(&mut s, &mut b);
            b
        })
    });
    let start = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break Some(s),
            Ok(None) if start.elapsed() > FOAM_TIMEOUT => {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(20)),
            Err(e) => return Err(format!("blockMesh: {e}")),
        }
    };
    let log = out.and_then(|h| h.join().ok()).unwrap_or_default()
        + &err.and_then(|h| h.join().ok()).unwrap_or_default();
    match status {
        None => Err(format!(
            "blockMesh ran longer than {} s",
            FOAM_TIMEOUT.as_secs()
        )),
        Some(s) if !s.success() => Err(one_line(&fatal_lines(&log), copy)),
        Some(_) => Ok(PolyMesh::read(&copy.join("constant/polyMesh"))
            .map_err(|e| one_line(&e.to_string(), copy))),
    }
}

/// The message of a FOAM FATAL ERROR (the lines after it, up to the
/// "From" line), on one line.
fn fatal_lines(log: &str) -> String {
    let mut lines = log
        .lines()
        .skip_while(|l| !l.contains("FOAM FATAL"))
        .skip(1);
    let msg: Vec<&str> = lines
        .by_ref()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .take_while(|l| !l.starts_with("From ") && !l.starts_with("in file"))
        .take(3)
        .collect();
    if msg.is_empty() {
        log.lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("failed")
            .trim()
            .to_string()
    } else {
        msg.join(" ")
    }
}

/// An error message on one line, the temporary copy's path left out.
fn one_line(s: &str, copy: &Path) -> String {
    let s = s.replace(&format!("{}/", copy.display()), "");
    s.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
}

fn copy_tree(src: &Path, dst: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dst)?;
    for e in std::fs::read_dir(src)? {
        let e = e?;
        let to = dst.join(e.file_name());
        let ty = e.file_type()?;
        if ty.is_dir() {
            copy_tree(&e.path(), &to)?;
        } else if ty.is_file() || e.path().is_file() {
            std::fs::copy(e.path(), &to)?;
        }
    }
    Ok(())
}

/// `writePrecision 17;` and `writeFormat ascii;` in the copy's controlDict
/// (decompressed from `controlDict.gz` if that is all there is): what
/// blockMesh writes is then the doubles it computed, in the format fbi's
/// reader knows for every file (a binary cellZones is not read yet).
fn full_precision(copy: &Path) -> anyhow::Result<()> {
    let cd = copy.join("system/controlDict");
    let gz = copy.join("system/controlDict.gz");
    let text = if cd.is_file() {
        std::fs::read_to_string(&cd)?
    } else if gz.is_file() {
        let mut s = String::new();
        std::io::Read::read_to_string(
            &mut flate2::read::MultiGzDecoder::new(std::fs::File::open(&gz)?),
            &mut s,
        )?;
        std::fs::remove_file(&gz)?;
        s
    } else {
        return Ok(());
    };
    let mut out: Vec<&str> = text
        .lines()
        .filter(|l| {
            let l = l.trim_start();
            !l.starts_with("writePrecision") && !l.starts_with("writeFormat")
        })
        .collect();
    out.push("writePrecision 17;");
    out.push("writeFormat ascii;");
    std::fs::write(&cd, out.join("\n") + "\n")?;
    Ok(())
}

fn report(root: &Path, results: &[CaseResult]) -> anyhow::Result<Report> {
    let count = |o: &Outcome| results.iter().filter(|r| r.outcome == *o).count();
    let mut r = Report::new("blockmesh-tutorials");
    let total = results.len();
    let identical = count(&Outcome::Identical);
    r.check(Check::at_most(
        "meshes differing from blockMesh's",
        count(&Outcome::Differing) as f64,
        0.0,
    ));
    r.check(Check::at_most(
        "fbi panics",
        count(&Outcome::FbiPanicked) as f64,
        0.0,
    ));
    r.detail("tutorials", root.display().to_string())
        .detail("cases", total)
        .detail("identical", identical)
        .detail(
            "summary",
            format!("{identical} of {total} tutorial meshes identical"),
        );
    for o in Outcome::ALL {
        r.detail(&o.name().replace(' ', "_"), count(&o));
    }
    let mut t = Table::new(
        "blockmesh-tutorials",
        &[
            "case",
            "outcome",
            "cells",
            "seconds_fbi",
            "seconds_blockMesh",
            "reason",
        ],
    );
    for c in results {
        t.push(vec![
            c.case.clone().into(),
            c.outcome.name().into(),
            Cell::from(c.cells),
            c.seconds_fbi.into(),
            c.seconds_blockmesh.into(),
            c.reason.clone().into(),
        ])?;
    }
    let dir = crate::bench::bench_dir("blockmesh-tutorials");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    t.write_csv(&dir.join("blockmesh-tutorials.csv"))?;
    r.table(t);
    let bars = Outcome::ALL
        .iter()
        .map(|o| (o.name().to_string(), count(o) as f64))
        .collect();
    r.plot(
        &dir.join("blockmesh-tutorials.svg"),
        Figure::stacked(
            vec![Panel::bars(
                format!("fbi's blockMesh against OpenFOAM's on {total} tutorial cases"),
                "cases",
                bars,
            )],
            900,
            320,
        ),
    );
    Ok(r)
}
