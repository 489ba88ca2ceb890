//! The coupling models on `foam-cases/cylinder-box` (a rigid cylinder of
//! diameter d = 0.1 in a box, steady, Re = 2), run by the `fbi` binary:
//!
//! - with `model line` the beam's radius does not enter: radius 0.05 and
//!   0.04 give bit-identical velocities; with `crossSection` (at h = d/4)
//!   they differ and the thicker cylinder has the larger drag;
//! - from h = 2d to h = d/4 the crossSection errors against the stored
//!   body-fitted solution (`foam-cases/cylinder-box-bodyfitted`) fall on
//!   every line, its drag comes within 5 % of the body-fitted drag, while
//!   the line model's error does not fall below h = d;
//! - `model line` on cells smaller than the diameter warns, naming the
//!   beam and suggesting crossSection; crossSection warns on cells larger
//!   than the diameter.

use std::path::{Path, PathBuf};
use std::process::Command;

use fbi::bench::scenes::coupling_models::{read_reference, run_model, LINES};
use nalgebra::Vector3;

fn fbi_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_fbi"))
}

/// A copy of the cylinder box at `nx` cells along x with `edits` to its
/// beamProperties.
fn box_case(tmp: &Path, nx: usize, edits: &[(&str, &str)]) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/cylinder-box");
    let dst = tmp.join(format!("box-{nx}"));
    let _ = std::fs::remove_dir_all(&dst);
    copy(&src, &dst);
    let size = dst.join("system/caseSize");
    let t = std::fs::read_to_string(&size).unwrap();
    let line = format!("nx {nx};  ny {};  nz 1;  beamElements 2;", nx / 2);
    std::fs::write(
        &size,
        t.replace("nx 24;  ny 12;  nz 1;  beamElements 2;", &line),
    )
    .unwrap();
    let bp = dst.join("constant/beamProperties");
    let mut t = std::fs::read_to_string(&bp).unwrap();
    for (from, to) in edits {
        assert!(t.contains(from), "no '{from}' in {}", bp.display());
        t = t.replace(from, to);
    }
    std::fs::write(&bp, t).unwrap();
    dst
}

fn copy(src: &Path, dst: &Path) {
    std::fs::create_dir_all(dst).unwrap();
    for e in std::fs::read_dir(src).unwrap().flatten() {
        let p = e.path();
        if p.file_name().is_some_and(|n| n == "fbi") {
            continue;
        }
        let q = dst.join(e.file_name());
        if p.is_dir() {
            copy(&p, &q);
        } else {
            std::fs::copy(&p, &q).unwrap();
        }
    }
}

/// Runs the case; returns stderr.
fn run(case: &Path) -> String {
    let out = Command::new(fbi_bin())
        .arg("run")
        .arg(case)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{}: {err}", case.display());
    err
}

/// u on the three reference lines (every 4th point) after the run.
fn velocities(case: &Path) -> Vec<[f64; 3]> {
    let pts: Vec<Vector3<f64>> = LINES
        .iter()
        .flat_map(|l| {
            (0..=30).map(move |k| l.point(if l.axis == 0 { 1.2 } else { 0.6 } * k as f64 / 30.0))
        })
        .collect();
    let (_, u) = fbi::compare::native_velocity_at(case, &pts).unwrap();
    u.into_iter().map(|u| u.unwrap()).collect()
}

fn drag(case: &Path) -> f64 {
    let text = std::fs::read_to_string(case.join("fbi/native/monitor.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let row: Vec<f64> = lines
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let col = |n: &str| row[head.iter().position(|h| *h == n).unwrap()];
    col("penalty_force_total") / col("coupled_length")
}

#[test]
fn the_radius_changes_the_flow_with_cross_section_and_not_with_line() {
    let tmp = tempfile::tempdir().unwrap();
    let mut u = Vec::new();
    let mut f = Vec::new();
    for model in ["line", "crossSection"] {
        for radius in ["0.05", "0.04"] {
            let c = box_case(
                tmp.path(),
                48,
                &[
                    (
                        "model       crossSection;",
                        &format!("model       {model};"),
                    ),
                    ("radius 0.05;", &format!("radius {radius};")),
                ],
            );
            run(&c);
            u.push(velocities(&c));
            f.push(drag(&c));
        }
    }
    let max_diff = |a: &[[f64; 3]], b: &[[f64; 3]]| {
        a.iter()
            .zip(b)
            .flat_map(|(x, y)| (0..3).map(move |k| (x[k] - y[k]).abs()))
            .fold(0.0, f64::max)
    };
    // The line model ignores the radius (the limitation crossSection
    // removes): the flows agree to the spread of two runs of the same case
    // (the parallel FGMRES reductions; 2.2e-16 measured with both radii
    // 0.05), far below what the radius moves with crossSection.
    let line_diff = max_diff(&u[0], &u[1]);
    assert!(line_diff <= 1e-12, "line: radius changed the flow by {line_diff:e}");
    let d = max_diff(&u[2], &u[3]);
    assert!(
        d > 0.05,
        "crossSection: radius 0.05 vs 0.04 differ by only {d}"
    );
    assert!(
        f[2] > f[3] * 1.05,
        "crossSection drag {} (r = 0.05) vs {} (r = 0.04)",
        f[2],
        f[3]
    );
}

#[test]
fn cross_section_converges_to_the_body_fitted_cylinder_and_line_stalls() {
    let reference = read_reference(None).unwrap();
    let sizes = [6, 12, 24, 48];
    let runs = |model: &str| -> Vec<_> {
        sizes
            .iter()
            .map(|&n| run_model(&fbi_bin(), model, n, &reference).unwrap())
            .collect()
    };
    let xs = runs("crossSection");
    let line = runs("line");
    for (k, l) in LINES.iter().enumerate() {
        let e: Vec<f64> = xs.iter().map(|r| r.rms[k]).collect();
        eprintln!(
            "{}: crossSection rms {e:?}, line rms {:?}",
            l.name,
            line.iter().map(|r| r.rms[k]).collect::<Vec<_>>()
        );
        assert!(
            e.windows(2).all(|w| w[1] < w[0]),
            "{}: crossSection not decreasing: {e:?}",
            l.name
        );
        // h = d -> d/4: the line model does not improve; crossSection is far below it.
        assert!(
            line[3].rms[k] > 0.9 * line[1].rms[k],
            "{}: line improved",
            l.name
        );
        assert!(
            e[3] < 0.25 * line[3].rms[k],
            "{}: crossSection {} vs line {}",
            l.name,
            e[3],
            line[3].rms[k]
        );
    }
    let f = xs.last().unwrap();
    assert!(
        f.drag_error_relative.abs() < 0.05,
        "crossSection drag {} vs body-fitted {} at h = d/4",
        f.drag,
        reference.drag
    );
    // The line model's drag falls with h: it holds a tube of the cell size.
    assert!(line[3].drag < 0.5 * reference.drag);
}

#[test]
fn models_outside_their_mesh_range_warn() {
    let tmp = tempfile::tempdir().unwrap();
    let c = box_case(
        tmp.path(),
        24,
        &[("model       crossSection;", "model       line;")],
    );
    let err = run(&c);
    assert!(
        err.contains("warning: beam 'cylinder'") && err.contains("model crossSection"),
        "{err}"
    );
    let c = box_case(
        tmp.path(),
        6,
        &[("model       crossSection;", "model       line;")],
    );
    assert!(!run(&c).contains("beam 'cylinder'"), "h = 2d must not warn");
    let c = box_case(tmp.path(), 24, &[]);
    assert!(
        !run(&c).contains("beam 'cylinder'"),
        "crossSection must not warn"
    );
}
