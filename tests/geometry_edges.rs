//! Geometry edge cases of the coupling in full `fbi run`s on small meshes
//! (issue 8, item 2): beams along mesh lines, through mesh nodes, along
//! edges and in cell faces; beams partly and entirely outside the fluid
//! mesh; a fibre carried out through the outlet; beam elements 10x longer
//! and 100x shorter than the fluid cells.
//!
//! What must hold: every piece of a beam inside the mesh is coupled once
//! (coupled length + uncovered length = beam length, the coupled part
//! exact to 1e-12 for straight beams), parts outside are reported at
//! set-up (`fbi: warning: beam 'x': 0.125 of 0.5 m (25 %) outside the
//! fluid mesh, not coupled`) and during the run when a beam leaves, and
//! every monitor value stays finite.

mod common;

use std::path::{Path, PathBuf};

use common::{fbi_run, set_analysis, set_beams, set_cells, set_control, set_monitors, MonitorCsv};

fn base(case: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("foam-cases")
        .join(case)
}

/// A rigid straight beam (prescribed: omega 0 about its start) of the
/// obstacle's section.
fn rigid(name: &str, a: [f64; 3], b: [f64; 3], elements: usize) -> String {
    format!(
        "    {name}\n    {{\n        element TF;\n        geometry {{ type line; start ({} {} {}); end ({} {} {}); elements {elements}; }}\n        material {{ E 1e9; rho 1; }}\n        section {{ radius 0.01; }}\n        rigidRotation {{ centre ({} {} {}); axis (0 1 0); omega 0; }}\n    }}",
        a[0], a[1], a[2], b[0], b[1], b[2], a[0], a[1], a[2]
    )
}

/// A free fibre of the fiber case's section and material.
fn fibre(name: &str, a: [f64; 3], b: [f64; 3], elements: usize) -> String {
    format!(
        "    {name}\n    {{\n        element TF;\n        geometry {{ type line; start ({} {} {}); end ({} {} {}); elements {elements}; }}\n        material {{ E 1e3; rho 1; }}\n        section {{ area 0.166; i2 2.19e-3; i3 2.19e-3; it 4.38e-3; }}\n    }}",
        a[0], a[1], a[2], b[0], b[1], b[2]
    )
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The obstacle case (beamToFluid, [0,3]x[0,1]x[0,1]) on `cells`, two steps,
/// with these rigid beams; the monitor follows the first beam's end.
fn obstacle_with(
    beams: &[(&str, [f64; 3], [f64; 3], usize)],
    cells: [usize; 3],
) -> (tempfile::TempDir, PathBuf) {
    let (tmp, dir) = common::copy_case(&base("obstacle"));
    set_cells(&dir, cells);
    set_control(&dir, "endTime", "0.002");
    let body: Vec<String> = beams.iter().map(|b| rigid(b.0, b.1, b.2, b.3)).collect();
    set_beams(&dir, &body.join("\n"));
    set_monitors(
        &dir,
        &format!(
            "    tip {{ beam {}; node end; quantity position; }}",
            beams[0].0
        ),
    );
    (tmp, dir)
}

/// Every value of every monitor row is finite.
fn assert_finite(m: &MonitorCsv, what: &str) {
    assert!(!m.rows.is_empty(), "{what}: no monitor rows");
    for (k, r) in m.rows.iter().enumerate() {
        for (n, v) in m.names.iter().zip(r) {
            assert!(v.is_finite(), "{what}: row {k} {n} = {v}");
        }
    }
}

fn run_ok(dir: &Path, what: &str) -> (String, MonitorCsv) {
    let (ok, stderr) = fbi_run(dir);
    assert!(ok, "{what}: fbi run failed:\n{stderr}");
    assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    let m = MonitorCsv::read(dir);
    assert_finite(&m, what);
    (stderr, m)
}

/// On the 12x4x4 obstacle mesh (h = 1/4): a beam along an interior mesh
/// line (through the nodes, on edges shared by four cells), one lying in
/// the cell-face plane x = 1 (crossing face edges), one on the diagonal
/// through the node (0.75, 0.5, 0.5), one along the boundary edge y = z = 0.
/// Shared pieces have one owner: the coupled length is the total length.
#[test]
fn beams_on_mesh_lines_nodes_edges_and_faces_are_coupled_once() {
    let beams = [
        ("obstacle", [1.5, 0.0, 0.5], [1.5, 0.5, 0.5], 4),
        ("inFace", [1.0, 0.1, 0.3], [1.0, 0.9, 0.6], 4),
        ("diagonal", [0.5, 0.25, 0.25], [1.0, 0.75, 0.75], 4),
        ("boundaryEdge", [2.0, 0.0, 0.0], [2.5, 0.0, 0.0], 3),
    ];
    let (_tmp, dir) = obstacle_with(&beams, [12, 4, 4]);
    let (stderr, m) = run_ok(&dir, "mesh-line beams");
    assert!(!stderr.contains("outside the fluid mesh"), "{stderr}");
    let total: f64 = beams.iter().map(|b| dist(b.1, b.2)).sum();
    for (c, u) in m
        .column("coupled_length")
        .iter()
        .zip(m.column("uncovered_length"))
    {
        assert!(
            (c - total).abs() < 1e-12,
            "coupled {c} vs length {total} ({:e})",
            c - total
        );
        assert!(u.abs() < 1e-12, "uncovered {u}");
    }
    eprintln!(
        "mesh-line beams: coupled {} of {total}",
        m.column("coupled_length")[0]
    );
}

/// A beam crossing the top wall y = 1 (a quarter outside) and one entirely
/// above the channel: both named at set-up, the run goes on, the inside
/// part is coupled exactly.
#[test]
fn beams_partly_and_entirely_outside_are_reported_and_run() {
    let beams = [
        ("obstacle", [1.5, 0.0, 0.5], [1.5, 0.5, 0.5], 4),
        ("crossing", [2.3, 0.625, 0.5], [2.3, 1.125, 0.5], 4),
        ("away", [0.5, 1.5, 0.5], [0.5, 2.0, 0.5], 4),
    ];
    let (_tmp, dir) = obstacle_with(&beams, [12, 4, 4]);
    let (stderr, m) = run_ok(&dir, "outside beams");
    for w in [
        "fbi: warning: beam 'crossing': 0.125 of 0.5 m (25 %) outside the fluid mesh, not coupled\n",
        "fbi: warning: beam 'away': 0.5 of 0.5 m (100 %) outside the fluid mesh, not coupled: the beam runs uncoupled\n",
    ] {
        assert!(stderr.contains(w), "missing '{w}' in:\n{stderr}");
    }
    assert!(!stderr.contains("beam 'obstacle'"), "{stderr}");
    for (c, u) in m
        .column("coupled_length")
        .iter()
        .zip(m.column("uncovered_length"))
    {
        assert!((c - 0.875).abs() < 1e-12, "coupled {c} ({:e})", c - 0.875);
        assert!((u - 0.625).abs() < 1e-12, "uncovered {u} ({:e})", u - 0.625);
    }
}

/// A free fibre entirely outside the fiber channel: warned, runs uncoupled
/// (no force: it stays at rest), finite.
#[test]
fn free_fibre_entirely_outside_runs_uncoupled() {
    let (_tmp, dir) = common::copy_case(&base("fiber"));
    set_control(&dir, "endTime", "0.05");
    set_beams(&dir, &fibre("fibre", [1.5, 1.25, 0.5], [1.5, 1.75, 0.5], 4));
    let (stderr, m) = run_ok(&dir, "fibre outside");
    assert!(
        stderr.contains("fbi: warning: beam 'fibre': 0.5 of 0.5 m (100 %) outside the fluid mesh, not coupled: the beam runs uncoupled"),
        "{stderr}"
    );
    assert!(m.column("coupled_length").iter().all(|&c| c == 0.0));
    for axis in ["x", "y", "z"] {
        let v = m.column(&format!("centre_{axis}"));
        assert!(
            v.iter().all(|x| x.abs() < 1e-12),
            "centre velocity {axis}: {v:?}"
        );
    }
}

/// A slanted fibre near the outlet of the fiber channel (x = 3) is carried
/// out by the flow: coupling stops for the part that left (uncovered length
/// grows from 0 to the whole fibre, coupled + uncovered stays its length),
/// the run finishes, and stderr says when it began to leave and when it had
/// left, at the times where the monitor shows it.
#[test]
fn fibre_carried_out_through_the_outlet() {
    let (_tmp, dir) = common::copy_case(&base("fiber"));
    set_control(&dir, "writeInterval", "1000");
    let (a, b) = ([2.6, 0.25, 0.5], [2.8, 0.75, 0.5]);
    let l = dist(a, b);
    set_beams(&dir, &fibre("fibre", a, b, 8));
    let (stderr, m) = run_ok(&dir, "fibre through the outlet");
    // The set-up warnings come before the first step's line.
    let setup = stderr.split("step 1 ").next().unwrap_or("");
    assert!(
        !setup.contains("outside the fluid mesh"),
        "inside at set-up: {stderr}"
    );
    let (t, c, u) = (
        m.column("time"),
        m.column("coupled_length"),
        m.column("uncovered_length"),
    );
    for k in 0..t.len() {
        assert!(
            ((c[k] + u[k]) - l).abs() < 1e-3 * l,
            "t = {}: {} + {} vs {l}",
            t[k],
            c[k],
            u[k]
        );
    }
    let first_out = u
        .iter()
        .position(|&x| x > 1e-9 * l)
        .expect("the fibre never left");
    let all_out = c
        .iter()
        .position(|&x| x <= 1e-9 * l)
        .expect("the fibre never left entirely");
    assert!(
        0 < first_out && first_out < all_out,
        "{first_out} {all_out}"
    );
    assert!(
        c[all_out..].iter().all(|&x| x == 0.0),
        "coupled again after leaving"
    );
    // `fbi: t = 0.41: beam 'fibre' began to leave ...` at the monitor's time.
    let note = |what: &str, k: usize| {
        let tail = format!(": beam 'fibre' {what}: ");
        let line = stderr
            .lines()
            .find(|l| l.starts_with("fbi: t = ") && l.contains(&tail))
            .unwrap_or_else(|| panic!("no line '{tail}' in:\n{stderr}"));
        let at: f64 = line["fbi: t = ".len()..line.find(&tail).unwrap()]
            .parse()
            .unwrap();
        assert!(
            (at - t[k]).abs() <= 1e-5 * t[k],
            "{line}: monitor says t = {}",
            t[k]
        );
        line.to_string()
    };
    let began = note("began to leave the fluid mesh", first_out);
    let left = note(
        "has left the fluid mesh entirely: it is no longer coupled",
        all_out,
    );
    assert!(left.ends_with("(100 %) outside the fluid mesh"), "{left}");
    eprintln!("{began}\n{left}");
    eprintln!(
        "fibre of {l:.4} m: began to leave at t = {}, out at t = {}, run to t = {}",
        t[first_out],
        t[all_out],
        t[t.len() - 1]
    );
}

/// One beam element 10x longer than the cells (h = 1/4, element 2.55 m)
/// and a beam of 200 elements 0.01x the cell size from node to node: the
/// coupled length is exact and the run finite.
#[test]
fn elements_much_longer_and_much_shorter_than_cells() {
    let long = ("obstacle", [0.2, 0.3, 0.3], [2.7, 0.7, 0.6], 1);
    let short = ("short", [0.75, 0.25, 0.25], [1.0, 0.5, 0.5], 200);
    let (_tmp, dir) = obstacle_with(&[long, short], [12, 4, 4]);
    let (_, m) = run_ok(&dir, "long and short elements");
    let (ll, ls) = (dist(long.1, long.2), dist(short.1, short.2));
    assert!(ll / 0.25 > 10.0 && ls / 200.0 / 0.25 < 0.01);
    for (c, u) in m
        .column("coupled_length")
        .iter()
        .zip(m.column("uncovered_length"))
    {
        assert!(
            (c - ll - ls).abs() < 1e-12,
            "coupled {c} vs {} ({:e})",
            ll + ls,
            c - ll - ls
        );
        assert_eq!(u, 0.0);
    }
    // A free fibre of 100 elements 0.04x the cell length along the flow
    // (h = 1/8), dynamic, driven by the fluid.
    let (_tmp2, dir) = common::copy_case(&base("fiber"));
    set_control(&dir, "endTime", "0.05");
    set_beams(
        &dir,
        &fibre("fibre", [1.5, 0.25, 0.5], [1.5, 0.75, 0.5], 100),
    );
    set_analysis(&dir, "{ type dynamic; dt 0.01; endTime 1; }");
    let (_, m) = run_ok(&dir, "short fibre elements");
    for c in m.column("coupled_length") {
        assert!((c - 0.5).abs() < 1e-9, "coupled {c}");
    }
}
