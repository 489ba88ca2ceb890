//! Issue 17: every study of `fbi verify`/`fbi bench` writes its plot (SVG
//! and PNG) beside its JSON, and `fbi bench blockmesh-tutorials` measures
//! the README's tutorial count.

mod common;

use std::path::Path;
use std::process::Command;

use common::{have_openfoam, TUTORIALS};

/// The last stdout line of a `--json` task, parsed.
fn last_json(out: &std::process::Output) -> serde_json::Value {
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout.lines().last().unwrap_or("");
    serde_json::from_str(line).unwrap_or_else(|e| {
        panic!(
            "{e}: {line}\nstderr:\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

/// Width and height of a PNG, after decoding every pixel.
fn png_size(path: &Path) -> (u32, u32) {
    let (w, h, _) = common::decode_png(path);
    (w, h)
}

/// The SVG parses as XML (Python's ElementTree) and names `text`.
fn svg_parses_with(path: &Path, text: &str) {
    let out = Command::new("/usr/bin/python3")
        .args([
            "-c",
            "import sys, xml.etree.ElementTree as E; r = E.parse(sys.argv[1]).getroot(); \
             print('\\n'.join((e.text or '').strip() for e in r.iter() if e.tag.endswith('text')))",
        ])
        .arg(path)
        .output()
        .expect("python3");
    assert!(
        out.status.success(),
        "{}: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let texts = String::from_utf8_lossy(&out.stdout);
    assert!(
        texts.lines().any(|l| l.contains(text)),
        "{}: no text '{text}' in {texts}",
        path.display()
    );
}

#[test]
fn verify_duct_writes_its_convergence_plot_beside_its_json() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(common::fbi_bin())
        .args(["verify", "duct", "--json"])
        .env("FBI_VERIFY_DIR", dir.path())
        .output()
        .unwrap();
    let report = last_json(&out);
    assert_eq!(report["passed"], true, "{report}");
    let d = dir.path().join("duct");
    let svg = d.join("duct.svg");
    assert_eq!(report["plots"][0]["svg"], svg.display().to_string());
    svg_parses_with(&svg, "flow-rate error");
    assert_eq!(png_size(&d.join("duct.png")), (800, 500));
    // The JSON beside the plot is the one printed.
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("duct.json")).unwrap()).unwrap();
    assert_eq!(file, report);
}

#[test]
fn blockmesh_tutorials_bench_counts_identical_meshes_and_plots_the_counts() {
    if !have_openfoam("blockmesh_tutorials_bench_counts_identical_meshes_and_plots_the_counts") {
        return;
    }
    assert!(
        Path::new(TUTORIALS).is_dir(),
        "{TUTORIALS} missing (openfoam-examples)"
    );
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(common::fbi_bin())
        .args(["bench", "blockmesh-tutorials", "--json"])
        .env("FBI_BENCH_DIR", dir.path())
        .env("FBI_BENCH_TUTORIALS_FILTER", "icoFoam/cavity/")
        .output()
        .unwrap();
    let r = last_json(&out);
    // cavity, cavityClipped, cavityGrade: all three as blockMesh makes them.
    assert_eq!(r["detail"]["cases"], 3, "{r}");
    assert_eq!(r["detail"]["identical"], 3, "{r}");
    assert_eq!(r["detail"]["summary"], "3 of 3 tutorial meshes identical");
    assert_eq!(r["passed"], true);
    let d = dir.path().join("blockmesh-tutorials");
    let csv = std::fs::read_to_string(d.join("blockmesh-tutorials.csv")).unwrap();
    assert!(
        csv.lines()
            .any(|l| l.starts_with("incompressible/icoFoam/cavity/cavityGrade,identical,")),
        "{csv}"
    );
    svg_parses_with(&d.join("blockmesh-tutorials.svg"), "refused by blockMesh");
    assert_eq!(png_size(&d.join("blockmesh-tutorials.png")).0, 900);
    assert!(d.join("blockmesh-tutorials.json").is_file());
}
