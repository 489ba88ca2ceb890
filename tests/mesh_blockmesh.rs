//! fbi's blockMesh against OpenFOAM v1912's `blockMesh`: for each
//! dictionary, run `blockMesh` in a temporary copy (with `writePrecision 17`
//! so the written points are the doubles blockMesh computed) and compare
//! cells, points, patches, the point sets (nearest-point distance, order
//! free) and the face lists of the polyMesh fbi would write.

mod common;

use std::path::{Path, PathBuf};

use fbi::foam::blockmesh::compare::MeshComparison;
use fbi::foam::blockmesh::{read_block_mesh_dict, BlockMeshSpec};
use fbi::foam::polymesh::PolyMesh;
use fbi::mesh::HexMesh;

use common::{copy_case, have_openfoam, run_foam, TUTORIALS};

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// Sets `writePrecision 17` in a (copied) case's controlDict.
fn full_precision(case: &Path) {
    let cd = case.join("system/controlDict");
    let text = std::fs::read_to_string(&cd).unwrap();
    let mut out: Vec<String> = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("writePrecision"))
        .map(str::to_string)
        .collect();
    out.push("writePrecision 17;".into());
    std::fs::write(&cd, out.join("\n") + "\n").unwrap();
}

/// Runs blockMesh on a copy of `case` and compares with fbi's mesh
/// ([`MeshComparison`], the comparison of `fbi bench blockmesh-tutorials`).
fn compare_with_blockmesh(case: &Path) {
    if !have_openfoam("compare_with_blockmesh") {
        return;
    }
    let (_tmp, copy) = copy_case(case);
    full_precision(&copy);
    run_foam("blockMesh", &copy);
    let foam = PolyMesh::read(&copy.join("constant/polyMesh")).unwrap();
    let spec = BlockMeshSpec::read(&case.join("system/blockMeshDict")).unwrap();
    let mesh = spec.build().unwrap();
    let c = MeshComparison::new(&spec, &mesh, &foam).unwrap();
    eprintln!(
        "{}: {} cells, {} points; nearest-point max distance {:e}, index-wise {:?} (diagonal {})",
        case.display(),
        mesh.n_cells(),
        mesh.n_points(),
        c.nearest_distance,
        c.indexwise_distance,
        c.diagonal
    );
    // Same point order and OpenFOAM's face order: the polyMesh fbi writes
    // is blockMesh's, face for face.
    let d = c.differences(1e-12);
    assert!(d.is_empty(), "{}: {}", case.display(), d.join("; "));
}

#[test]
fn channel_matches_blockmesh() {
    compare_with_blockmesh(&repo("foam-cases/channel"));
}

#[test]
fn cavity_matches_blockmesh() {
    compare_with_blockmesh(&Path::new(TUTORIALS).join("incompressible/icoFoam/cavity/cavity"));
}

#[test]
fn graded_multiblock_tutorials_match_blockmesh() {
    // cavityGrade: 4 blocks, simpleGrading; pitzDaily: 5 blocks,
    // edgeGrading, multi-section grading given as $macros.
    compare_with_blockmesh(&Path::new(TUTORIALS).join("incompressible/icoFoam/cavity/cavityGrade"));
    compare_with_blockmesh(&Path::new(TUTORIALS).join("incompressible/simpleFoam/pitzDaily"));
}

#[test]
fn arc_ogrid_matches_blockmesh() {
    // Cylinder O-grid: square core, 4 outer blocks bounded by arcs (some
    // given against the block edge direction), radial grading.
    compare_with_blockmesh(&repo("foam-cases/tank-mesh"));
    let m = read_block_mesh_dict(&repo("foam-cases/tank-mesh/system/blockMeshDict")).unwrap();
    // Wall points lie on the cylinder r = 0.5 (arcs are exact circles).
    let wall = m.patch("wall").unwrap();
    for f in &wall.faces {
        for &n in &f.nodes {
            let p = m.points[n];
            assert!(((p.x * p.x + p.y * p.y).sqrt() - 0.5).abs() < 1e-15, "{p}");
        }
    }
}

#[test]
fn polyline_spline_edgegrading_match_blockmesh() {
    compare_with_blockmesh(&repo("tests/data/blockmesh/curved-edges"));
}

fn same_hex_mesh(a: &HexMesh, b: &HexMesh) {
    assert_eq!(a.n_cells(), b.n_cells());
    assert_eq!(a.points, b.points);
    let sorted = |c: &[usize; 8]| {
        let mut s = *c;
        s.sort_unstable();
        s
    };
    for (c, (x, y)) in a.cells.iter().zip(&b.cells).enumerate() {
        assert_eq!(sorted(x), sorted(y), "cell {c}");
    }
    assert_eq!(a.patches.len(), b.patches.len());
    for (p, q) in a.patches.iter().zip(&b.patches) {
        assert_eq!(
            (&p.name, &p.kind, p.faces.len()),
            (&q.name, &q.kind, q.faces.len())
        );
        for (f, g) in p.faces.iter().zip(&q.faces) {
            assert_eq!(f.cell, g.cell);
            assert_eq!(f.nodes, g.nodes);
        }
    }
}

#[test]
fn reads_back_the_polymesh_blockmesh_wrote() {
    if !have_openfoam("reads_back_the_polymesh_blockmesh_wrote") {
        return;
    }
    for case in [
        repo("foam-cases/tank-mesh"),
        Path::new(TUTORIALS).join("incompressible/simpleFoam/pitzDaily"),
    ] {
        let (_tmp, copy) = copy_case(&case);
        full_precision(&copy);
        run_foam("blockMesh", &copy);
        let read = PolyMesh::read(&copy.join("constant/polyMesh"))
            .unwrap()
            .to_hex()
            .unwrap();
        let built = read_block_mesh_dict(&case.join("system/blockMeshDict")).unwrap();
        same_hex_mesh(&read, &built);
        for c in 0..read.n_cells() {
            assert!(read.signed_cell_volume(c) > 0.0);
        }
    }
}

#[test]
fn checkmesh_passes_on_the_polymesh_fbi_writes() {
    if !have_openfoam("checkmesh_passes_on_the_polymesh_fbi_writes") {
        return;
    }
    for case in [
        repo("foam-cases/channel"),
        repo("foam-cases/tank-mesh"),
        repo("tests/data/blockmesh/curved-edges"),
    ] {
        let (_tmp, copy) = copy_case(&case);
        let out = std::process::Command::new(common::fbi_bin())
            .args(["mesh", "--write-polymesh"])
            .arg(&copy)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let log = run_foam("checkMesh", &copy);
        assert!(
            log.contains("Mesh OK."),
            "{}: checkMesh:\n{log}",
            case.display()
        );
        // What fbi wrote reads back to the mesh it built, exactly.
        let back = PolyMesh::read(&copy.join("constant/polyMesh")).unwrap();
        let spec = BlockMeshSpec::read(&case.join("system/blockMeshDict")).unwrap();
        assert_eq!(back.cell_zones, spec.cell_zones());
        let back = back.to_hex().unwrap();
        let built = read_block_mesh_dict(&case.join("system/blockMeshDict")).unwrap();
        same_hex_mesh(&back, &built);
    }
}

/// `fbi mesh --json`'s last stdout line.
fn mesh_json(case: &Path) -> serde_json::Value {
    let out = std::process::Command::new(common::fbi_bin())
        .args(["mesh", "--json"])
        .arg(case)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
}

#[test]
fn mesh_json_from_dict_and_from_polymesh_agree() {
    let case = repo("foam-cases/channel");
    let j = mesh_json(&case);
    assert_eq!(j["cells"], 24 * 8 * 8);
    assert_eq!(j["points"], 25 * 9 * 9);
    assert_eq!(j["patches"]["inlet"], 64);
    assert_eq!(j["patches"]["outlet"], 64);
    assert_eq!(j["patches"]["walls"], 4 * 24 * 8);
    // Without a blockMeshDict, fbi mesh reads constant/polyMesh.
    let (_tmp, copy) = copy_case(&case);
    let out = std::process::Command::new(common::fbi_bin())
        .args(["mesh", "--write-polymesh"])
        .arg(&copy)
        .output()
        .unwrap();
    assert!(out.status.success());
    std::fs::remove_file(copy.join("system/blockMeshDict")).unwrap();
    assert_eq!(mesh_json(&copy), j);
}

#[test]
fn reads_binary_and_compressed_polymesh() {
    if !have_openfoam("reads_binary_and_compressed_polymesh") {
        return;
    }
    let case = repo("foam-cases/tank-mesh");
    let built = read_block_mesh_dict(&case.join("system/blockMeshDict")).unwrap();
    let expected = PolyMesh::from_hex(&built).unwrap();
    for (format, compression) in [("binary", "off"), ("binary", "on"), ("ascii", "on")] {
        let (_tmp, copy) = copy_case(&case);
        let cd = copy.join("system/controlDict");
        let text = std::fs::read_to_string(&cd).unwrap();
        let text = text
            .replace(
                "writeFormat     ascii;",
                &format!("writeFormat     {format};"),
            )
            .replace(
                "writeCompression off;",
                &format!("writeCompression {compression};"),
            );
        std::fs::write(&cd, text).unwrap();
        run_foam("blockMesh", &copy);
        let dir = copy.join("constant/polyMesh");
        // v1912 compresses ASCII files only.
        assert_eq!(
            dir.join("points.gz").exists(),
            compression == "on" && format == "ascii"
        );
        let read = PolyMesh::read(&dir).unwrap();
        assert_eq!(read.points, expected.points, "{format}/{compression}");
        assert_eq!(read.faces, expected.faces, "{format}/{compression}");
        assert_eq!(read.owner, expected.owner);
        assert_eq!(read.neighbour, expected.neighbour);
        let names: Vec<_> = read
            .boundary
            .iter()
            .map(|p| (&p.name, &p.kind, p.n_faces, p.start_face))
            .collect();
        let want: Vec<_> = expected
            .boundary
            .iter()
            .map(|p| (&p.name, &p.kind, p.n_faces, p.start_face))
            .collect();
        assert_eq!(names, want);
    }
}

#[test]
fn cyclic_patch_entries_survive_write_polymesh() {
    if !have_openfoam("cyclic_patch_entries_survive_write_polymesh") {
        return;
    }
    // boxTurb16: three pairs of cyclic patches with neighbourPatch entries.
    let (_tmp, copy) = copy_case(&Path::new(TUTORIALS).join("DNS/dnsFoam/boxTurb16"));
    let out = std::process::Command::new(common::fbi_bin())
        .args(["mesh", "--write-polymesh"])
        .arg(&copy)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let poly = PolyMesh::read(&copy.join("constant/polyMesh")).unwrap();
    let cyclic: Vec<_> = poly
        .boundary
        .iter()
        .filter(|p| p.kind == "cyclic")
        .collect();
    assert_eq!(cyclic.len(), 6);
    for p in cyclic {
        let nbr = p
            .extra
            .iter()
            .find(|(k, _)| k == "neighbourPatch")
            .map(|(_, v)| v.as_str());
        let partner = poly
            .patch(nbr.expect("neighbourPatch"))
            .expect("partner patch");
        assert_eq!(partner.n_faces, p.n_faces);
    }
    let log = run_foam("checkMesh", &copy);
    assert!(log.contains("Mesh OK."), "{log}");
}
