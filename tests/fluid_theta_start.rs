//! The start of one-step-theta: the first step's old state is the initial
//! field (`internalField`) as given, boundary nodes included, and its
//! explicit half (theta < 1) is evaluated with it. With 4C's impulsive start
//! (a fluid at rest, u = (1, 0, 0) on the walls and the inflow from t > 0)
//! the uniform stream is the exact discrete solution after every step for
//! theta = 1/2 and 1. Writing the boundary data of t = 0 into the old state
//! instead (an "initial field that satisfies the boundary values") breaks
//! it: the interior mass rows then see accelerations that are not a
//! gradient (measured 0.5-0.64 off uniform after one step), the control
//! below.

mod common;

use common::{copy_case, fbi_run_ok, set_cells, set_control, MonitorCsv};
use fbi::fluid::{FluidBcs, FluidSolver, VelocityBc};
use fbi::mesh::HexMesh;
use nalgebra::Vector3;
use std::path::Path;

fn solver(theta: f64) -> FluidSolver {
    let mesh = HexMesh::structured_box([4, 4, 4], [-0.5; 3], [0.5; 3]);
    let mut bcs = FluidBcs::default().with("xmax", VelocityBc::ZeroTraction);
    for p in ["xmin", "ymin", "ymax", "zmin", "zmax"] {
        bcs = bcs.with(p, VelocityBc::constant([1.0, 0.0, 0.0]));
    }
    FluidSolver::new(mesh, common::tight_fluid(theta), bcs).unwrap()
}

fn deviation(s: &FluidSolver) -> f64 {
    s.velocities()
        .iter()
        .map(|v| (v - Vector3::new(1.0, 0.0, 0.0)).norm())
        .fold(0.0, f64::max)
}

#[test]
fn an_impulsively_started_stream_is_uniform_after_every_step() {
    for theta in [1.0, 0.5] {
        let mut s = solver(theta);
        for _ in 0..3 {
            s.step(0.01).unwrap();
            let d = deviation(&s);
            eprintln!(
                "theta {theta}, t {:.2}: max |u - (1, 0, 0)| = {d:.2e}",
                s.time()
            );
            assert!(d < 1e-10, "theta {theta}: {d:e}");
        }
        // The control: the boundary data of t = 0 written into the old
        // state (interior at rest) is not a consistent start.
        let mut c = solver(theta);
        c.set_velocity(|x| {
            let on_wall = (x.x + 0.5).abs() < 1e-12
                || (x.y.abs() - 0.5).abs() < 1e-12
                || (x.z.abs() - 0.5).abs() < 1e-12;
            if on_wall {
                Vector3::new(1.0, 0.0, 0.0)
            } else {
                Vector3::zeros()
            }
        });
        c.step(0.01).unwrap();
        let d = deviation(&c);
        eprintln!("theta {theta}: with the t = 0 boundary data in the old state: {d:.2e}");
        assert!(d > 0.1, "{d:e}");
    }
}

/// The channel copied at 6 x 2 x 2, open at both ends (zero traction at
/// inlet and outlet), slip walls, `internalField` as given: a uniform
/// stream keeps its speed (no forcing, no shear), so `max_u` after every
/// step is the initial field's; before, `fbi run` started every case at
/// rest whatever `0/U` said.
fn open_channel(internal: &str, scheme: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let (tmp, case) = copy_case(&Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/channel"));
    set_cells(&case, [6, 2, 2]);
    set_control(&case, "endTime", "0.003");
    let u = case.join("0/U");
    let text = std::fs::read_to_string(&u).unwrap();
    let start = text.find("    inlet\n").unwrap();
    let end = start + text[start..].find("\n    }\n").unwrap() + 7;
    let text = format!(
        "{}    inlet {{ type zeroGradient; }}\n{}",
        &text[..start],
        &text[end..]
    );
    let text = text.replace(
        "internalField   uniform (0 0 0);",
        &format!("internalField   {internal};"),
    );
    std::fs::write(&u, text).unwrap();
    let p = case.join("0/p");
    let text = std::fs::read_to_string(&p).unwrap();
    let text = text.replacen(
        "type            zeroGradient;",
        "type            fixedValue;\n        value           uniform 0;",
        1,
    );
    std::fs::write(&p, text).unwrap();
    let s = case.join("system/fvSchemes");
    let text = std::fs::read_to_string(&s).unwrap();
    let i = text.find("ddtSchemes").unwrap();
    let j = i + text[i..].find('}').unwrap() + 1;
    std::fs::write(
        &s,
        format!(
            "{}ddtSchemes {{ default {scheme}; }}{}",
            &text[..i],
            &text[j..]
        ),
    )
    .unwrap();
    (tmp, case)
}

#[test]
fn fbi_run_starts_from_the_internal_field() {
    for scheme in ["Euler", "CrankNicolson 1"] {
        let (_tmp, case) = open_channel("uniform (0.5 0 0)", scheme);
        fbi_run_ok(&case, &[]);
        let max_u = MonitorCsv::read(&case).column("max_u");
        assert_eq!(max_u.len(), 3);
        for u in &max_u {
            assert!((u - 0.5).abs() < 1e-9, "{scheme}: {max_u:?}");
        }
        // Per-cell values, averaged onto the nodes: a uniform list is the
        // uniform field.
        let list = format!("nonuniform List<vector> 24({})", "(0.5 0 0) ".repeat(24));
        let (_tmp, case) = open_channel(&list, scheme);
        fbi_run_ok(&case, &[]);
        for u in MonitorCsv::read(&case).column("max_u") {
            assert!((u - 0.5).abs() < 1e-9, "{scheme}: {u}");
        }
    }
    // A list of the wrong length is an error naming the file and entry.
    let (_tmp, case) = open_channel("nonuniform List<vector> 2((1 0 0) (1 0 0))", "Euler");
    let out = common::fbi_output(&case, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("0/U") && err.contains("internalField"),
        "{err}"
    );
}
