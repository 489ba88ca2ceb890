//! `fbi bench mesh-channel96`: the paper's channel mesh, 96 x 32 x 32 =
//! 98,304 hexes, built from `foam-cases/channel/system/blockMeshDict` (with
//! the paper's resolution), converted to a polyMesh in OpenFOAM order,
//! written, read back and converted back to hexes. Timed stage by stage;
//! when OpenFOAM is installed, `blockMesh` meshes the same dictionary in the
//! same run and its points and faces are compared with fbi's.
//!
//! Checks: the written polyMesh reads back to the same mesh (exactly: the
//! writer prints shortest round-trip decimals), and blockMesh's points
//! agree to its written precision (`writePrecision 10` in the case:
//! |x| <= 3, so 3e-10), faces and owners identical.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;

use crate::foam::blockmesh::BlockMeshSpec;
use crate::foam::polymesh::PolyMesh;
use crate::report::{Check, Report};

const CASE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/foam-cases/channel");

fn secs(t: Instant) -> f64 {
    t.elapsed().as_secs_f64()
}

/// A scratch directory removed on drop.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The channel's blockMeshDict at the paper's resolution.
fn paper_dict() -> anyhow::Result<String> {
    let path = Path::new(CASE).join("system/blockMeshDict");
    let text = std::fs::read_to_string(&path).with_context(|| path.display().to_string())?;
    let (small, paper) = (
        "\nnx 24;  ny 8;  nz 8;\n// nx 96;  ny 32;  nz 32;\n",
        "\nnx 96;  ny 32;  nz 32;\n",
    );
    anyhow::ensure!(
        text.contains(small),
        "{}: resolution lines not found",
        path.display()
    );
    Ok(text.replace(small, paper))
}

pub fn channel96() -> anyhow::Result<Report> {
    let mut r = Report::new("mesh-channel96");
    let text = paper_dict()?;
    let dict_path = Path::new(CASE).join("system/blockMeshDict");

    let t = Instant::now();
    let file = crate::foam::parse_str(&text, &dict_path)?;
    let spec = BlockMeshSpec::from_file(&file)?;
    let t_parse = secs(t);
    let t = Instant::now();
    let mesh = spec.build()?;
    let t_build = secs(t);
    let t = Instant::now();
    let poly = PolyMesh::from_hex(&mesh)?;
    let t_convert = secs(t);

    let scratch =
        Scratch(std::env::temp_dir().join(format!("fbi-bench-mesh-{}", std::process::id())));
    let case = scratch.0.join("channel");
    let t = Instant::now();
    let dir = crate::foam::polymesh::write_case_polymesh(&case, &poly)?;
    let t_write = secs(t);
    let t = Instant::now();
    let back = PolyMesh::read(&dir)?;
    let t_read = secs(t);
    let t = Instant::now();
    let hex = back.to_hex()?;
    let t_to_hex = secs(t);

    let point_mismatch = back
        .points
        .iter()
        .zip(&poly.points)
        .filter(|(a, b)| a != b)
        .count();
    let topo_mismatch = usize::from(
        back.faces != poly.faces || back.owner != poly.owner || back.neighbour != poly.neighbour,
    );
    let cell_mismatch = hex
        .cells
        .iter()
        .zip(&mesh.cells)
        .filter(|(a, b)| a != b)
        .count();
    r.check(Check::at_most(
        "read-back points differing",
        point_mismatch as f64,
        0.0,
    ));
    r.check(Check::at_most(
        "read-back faces/owner/neighbour differing",
        topo_mismatch as f64,
        0.0,
    ));
    r.check(Check::at_most(
        "to_hex cells differing from the built ones",
        cell_mismatch as f64,
        0.0,
    ));
    r.detail("cells", mesh.n_cells())
        .detail("points", mesh.n_points())
        .detail("faces", poly.faces.len())
        .detail("seconds_parse_dict", t_parse)
        .detail("seconds_build", t_build)
        .detail("seconds_hex_to_polymesh", t_convert)
        .detail("seconds_write_polymesh", t_write)
        .detail("seconds_read_polymesh", t_read)
        .detail("seconds_polymesh_to_hex", t_to_hex);

    if Path::new("/usr/bin/blockMesh").exists() {
        std::fs::create_dir_all(case.join("system"))?;
        for f in ["controlDict", "fvSchemes", "fvSolution"] {
            std::fs::copy(
                Path::new(CASE).join("system").join(f),
                case.join("system").join(f),
            )?;
        }
        std::fs::write(case.join("system/blockMeshDict"), &text)?;
        let t = Instant::now();
        let out = std::process::Command::new("blockMesh")
            .arg("-case")
            .arg(&case)
            .env("FOAM_ETC", "/usr/share/openfoam/etc")
            .env("WM_PROJECT_DIR", "/usr/share/openfoam")
            .output()?;
        let t_foam = secs(t);
        anyhow::ensure!(
            out.status.success(),
            "blockMesh failed:\n{}",
            String::from_utf8_lossy(&out.stdout)
        );
        let foam = PolyMesh::read(&case.join("constant/polyMesh"))?;
        let dist = foam
            .points
            .iter()
            .zip(&poly.points)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        let same = foam.points.len() == poly.points.len()
            && foam.faces == poly.faces
            && foam.owner == poly.owner;
        r.check(Check::at_most(
            "max |x_fbi - x_blockMesh| (blockMesh writes 10 digits)",
            dist,
            3e-10,
        ));
        r.check(Check::at_most(
            "faces/owner differing from blockMesh's",
            f64::from(u8::from(!same)),
            0.0,
        ));
        r.detail("seconds_blockMesh_incl_write", t_foam);
    } else {
        r.detail("blockMesh", "not installed: no comparison");
    }
    Ok(r)
}
