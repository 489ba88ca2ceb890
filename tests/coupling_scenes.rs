//! The scene driver on the repository's cases (small and short): the
//! rotating lattice completes a quarter turn with the segment count
//! changing and no failed projection; the rigid obstacle is integrated
//! once; beams-only and fluid-only cases run; a diverging run stops with
//! the step, time and residuals and writes its last good state.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::copy_case;
use fbi::run::{run_case, RunOptions, SceneKind};

fn case(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("foam-cases")
        .join(name)
}

/// Replaces `from` by `to` in a case file (panics when `from` is absent).
fn edit(path: &Path, from: &str, to: &str) {
    let s = std::fs::read_to_string(path).unwrap();
    assert!(s.contains(from), "{}: no '{from}'", path.display());
    std::fs::write(path, s.replace(from, to)).unwrap();
}

/// The monitor columns by name.
fn monitor(case: &Path) -> BTreeMap<String, Vec<f64>> {
    let t = fbi::output::MonitorTable::read(&case.join("fbi/native/monitor.csv")).unwrap();
    let mut cols: BTreeMap<String, Vec<f64>> =
        t.names.iter().map(|n| (n.clone(), Vec::new())).collect();
    for r in &t.rows {
        for (n, v) in t.names.iter().zip(r) {
            cols.get_mut(n).unwrap().push(*v);
        }
    }
    cols
}

fn opts(end_time: Option<f64>) -> RunOptions {
    RunOptions {
        end_time,
        progress: false,
        ..Default::default()
    }
}

#[test]
fn lattice_completes_a_quarter_turn_with_changing_segments() {
    let (_tmp, c) = copy_case(&case("lattice"));
    // A coarse tank (4 x 4 core, 4 x 3 outer blocks, 8 layers: 512 cells)
    // and dt = 0.02: 25 steps to the quarter turn at t = 0.5.
    edit(
        &c.join("system/caseSize"),
        "n 8;   nr 6;   nz 16;",
        "n 4;   nr 3;   nz 8;",
    );
    edit(
        &c.join("system/controlDict"),
        "deltaT          0.001;",
        "deltaT          0.02;",
    );
    edit(&c.join("constant/beamProperties"), "dt 0.001;", "dt 0.02;");
    let s = run_case(&c, &opts(None)).unwrap();
    assert_eq!(s.kind, SceneKind::Coupled);
    assert_eq!((s.steps, s.cells, s.beam_elements), (25, 512, 120));
    assert!((s.end_time - 0.5).abs() < 1e-12);
    let m = monitor(&c);
    // The corner (5/6, 0, 5/6) has turned by pi/2 about z.
    let (x, y, z) = (m["corner_x"][24], m["corner_y"][24], m["corner_z"][24]);
    assert!(
        x.abs() < 1e-6 && (y - 5.0 / 6.0).abs() < 1e-6 && (z - 5.0 / 6.0).abs() < 1e-12,
        "corner at ({x}, {y}, {z})"
    );
    let seg = &m["segments"];
    let changes = seg.windows(2).filter(|w| w[0] != w[1]).count();
    assert!(changes >= 3, "segment counts {seg:?}");
    // Every step re-searched all 12 struts; nothing left the tank.
    assert!(m["beams_searched"].iter().all(|&b| b >= 12.0));
    assert!(m["uncovered_length"].iter().all(|&u| u == 0.0));
    assert!(m["violation"].iter().all(|v| v.is_finite() && *v > 0.0));
    let (lo, hi) = s.segments_range.unwrap();
    assert!(lo < hi, "{lo} .. {hi}");
    // The profile: the motion is prescribed (kinematic updates, no beam
    // Newton), beamToFluid makes one pass per step, every strut is rebuilt
    // every step, the fluid is solved every step.
    let p = &s.profile;
    assert!(p.beams.prescribed && p.beams.newton_iterations == 0);
    assert_eq!(p.beams.solves, 25);
    assert_eq!((p.coupling.iterations, p.coupling.max_iterations), (25, 1));
    assert_eq!(p.coupling.beams_searched, 12 * 25);
    assert_eq!(p.fluid.solves, 25);
    assert!(p.fluid.newton_iterations >= 25 && p.fluid.linear_solves >= 25);
    assert!(p.coupling.geometry_seconds() > 0.0 && p.peak_memory_bytes.unwrap_or(1) > 0);
}

#[test]
fn obstacle_geometry_is_built_once_and_the_series_has_both_parts() {
    let (_tmp, c) = copy_case(&case("obstacle"));
    let s = run_case(&c, &opts(Some(0.005))).unwrap();
    assert_eq!(s.steps, 5);
    let m = monitor(&c);
    assert!(
        m["beams_searched"].iter().all(|&b| b == 0.0),
        "{:?}",
        m["beams_searched"]
    );
    assert!(m["beams_reused"].iter().all(|&b| b >= 1.0));
    assert!(m["segments"].iter().all(|&n| n == 8.0));
    assert_eq!((s.geometry_rebuilt_steps, s.geometry_reused_steps), (0, 5));
    // Built once at set-up, never in a step: no search, segmentation or
    // integration time; the beam at rest is prescribed (no solve).
    let p = &s.profile;
    assert_eq!(p.coupling.beams_searched, 0);
    assert_eq!(p.coupling.geometry_seconds(), 0.0);
    assert!(p.beams.prescribed && p.beams.newton_iterations == 0);
    // The fluid is held back at the obstacle: a small but non-zero violation.
    assert!(
        m["violation"].iter().all(|v| *v > 0.0 && *v < 1e-5),
        "{:?}",
        m["violation"]
    );
    let pvd = std::fs::read_to_string(c.join("fbi/native/run.pvd")).unwrap();
    assert!(
        pvd.contains("part=\"0\" file=\"fluid_000005.vtu\"")
            && pvd.contains("part=\"1\" file=\"beams_000005.vtu\""),
        "{pvd}"
    );
    assert!(c.join("fbi/native/beams_000005.vtu").is_file());
}

#[test]
fn fluid_only_channel_still_runs() {
    let (_tmp, c) = copy_case(&case("channel"));
    let s = run_case(&c, &opts(Some(0.002))).unwrap();
    assert_eq!((s.kind, s.steps, s.beam_elements), (SceneKind::Fluid, 2, 0));
    let m = monitor(&c);
    let (qi, qo) = (m["flux_inlet"][1], m["flux_outlet"][1]);
    // Mass balance to solver tolerance, in the units of tests/run_channel.rs
    // (inflow 1 through a unit section): Newton stops at 1e-8 of the step's
    // initial residual, so at the start of the ramp (q ~ 1e-3) the balance
    // is not 1e-10 of q.
    assert!((qi + qo).abs() < 1e-9 && qo > 0.0, "{qi} {qo}");
}

const CANTILEVER: &str = r#"
FoamFile { version 2.0; format ascii; class dictionary; object beamProperties; }
beams
{
    flag
    {
        element     TF;
        geometry    { type line; start (0 0 0); end (1 0 0); elements 8; }
        material    { E 1e7; rho 1; }
        section     { area 1; i2 1e-7; i3 1e-7; it 2e-7; }
        dirichlet   ( { node start; dofs (clamp); } );
        loads       ( { type pointForce; node end; force (0 -1 0); } );
    }
}
analysis { type static; steps 4; }
output   { writeInterval 2; }
monitors { tip { beam flag; node end; quantity position; } }
"#;

#[test]
fn beams_only_case_runs_the_beams_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let c = tmp.path().join("cantilever");
    std::fs::create_dir_all(c.join("constant")).unwrap();
    std::fs::write(c.join("constant/beamProperties"), CANTILEVER).unwrap();
    let s = run_case(&c, &opts(None)).unwrap();
    assert_eq!(
        (s.kind, s.steps, s.written, s.cells),
        (SceneKind::Beams, 4, 3, 0)
    );
    let m = monitor(&c);
    // The inextensible elastica at k = P L^2 / EI = 1: u/L = 0.05643, w/L = 0.30172.
    let (x, y) = (m["tip_x"][3], m["tip_y"][3]);
    assert!(
        (1.0 - x - 0.05643).abs() < 1e-4 && (y + 0.30172).abs() < 1e-4,
        "tip ({x}, {y})"
    );
    assert!(m["beam_strain_energy"][3] > 0.0);
    let pvd = std::fs::read_to_string(c.join("fbi/native/run.pvd")).unwrap();
    for f in ["beams_000000.vtu", "beams_000002.vtu", "beams_000004.vtu"] {
        assert!(pvd.contains(&format!("part=\"1\" file=\"{f}\"")), "{pvd}");
    }
    // A dynamic beams-only case: a free fall under gravity, v = g t.
    let dynamic = CANTILEVER
        .replace("dirichlet   ( { node start; dofs (clamp); } );", "")
        .replace(
            "loads       ( { type pointForce; node end; force (0 -1 0); } );",
            "",
        )
        .replace(
            "analysis { type static; steps 4; }",
            "gravity (0 0 -10); analysis { type dynamic; dt 0.01; endTime 0.1; }",
        )
        .replace("quantity position", "quantity velocity");
    std::fs::write(c.join("constant/beamProperties"), dynamic).unwrap();
    let s = run_case(&c, &opts(None)).unwrap();
    assert_eq!(s.steps, 10);
    let m = monitor(&c);
    assert!(
        (m["tip_z"][9] + 1.0).abs() < 1e-9,
        "v_z = {}",
        m["tip_z"][9]
    );
}

#[test]
fn a_diverging_run_reports_and_writes_its_last_good_state() {
    let (_tmp, c) = copy_case(&case("channel"));
    edit(
        &c.join("system/blockMeshDict"),
        "nx 24;  ny 8;  nz 8;",
        "nx 4;  ny 2;  nz 2;",
    );
    // An inflow that becomes NaN after t = 0.0025 (step 3).
    edit(
        &c.join("0/U"),
        "type        halfCosineRamp;\n                start       0;\n                duration    0.1;",
        "type expression; expression \"sqrt(0.0025-t)\";",
    );
    let e = run_case(&c, &opts(Some(0.005))).unwrap_err();
    let msg = format!("{e:#}");
    assert!(
        msg.contains("step 3 (t = 3") && msg.contains("failed") && msg.contains("residuals"),
        "{msg}"
    );
    assert!(
        msg.contains("last good state (t = 2") && msg.contains("written to"),
        "{msg}"
    );
    assert!(c.join("fbi/native/fluid_last_good.vtu").is_file());
    // The completed steps are in the monitor.
    assert_eq!(monitor(&c)["step"], vec![1.0, 2.0]);
}

#[test]
fn lattice_geometry_covers_the_struts_at_every_angle() {
    use fbi::verify::cases::lattice_case;
    use fbi::verify::coupling::lattice_geometry;
    let s = lattice_geometry(&lattice_case(), 0.5, 20).unwrap();
    for x in &s {
        assert!(
            (x.coupled_length - 20.0).abs() < 1e-9 && x.uncovered_length == 0.0,
            "{x:?}"
        );
    }
    // In the mesh faces y = 0 at t = 0 (every segment shared), off them in between.
    assert_eq!(s[0].shared_segments, s[0].segments);
    assert!(s[10].shared_segments < s[10].segments);
}
