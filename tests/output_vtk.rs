//! The VTU files fbi writes open in VTK 9's own XML reader (what ParaView
//! uses). Runs when Debian's python3-vtk9 is installed; otherwise says so,
//! or fails under FBI_REQUIRE_VTK=1 (tests/run installs it and sets that).

use std::process::Command;

use fbi::mesh::HexMesh;
use fbi::output::{write_hex_vtu, write_polyline_vtu, Field};

const VTK_PY: &str = "/usr/bin/python3";

fn vtk_available() -> bool {
    Command::new(VTK_PY).args(["-c", "import vtk"]).output().map(|o| o.status.success()).unwrap_or(false)
}

#[test]
fn vtu_files_open_in_vtk_xml_reader() {
    if !vtk_available() {
        // tests/run installs python3-vtk9 and sets FBI_REQUIRE_VTK=1: on CI
        // the README's "opens in VTK 9's XML reader" is always checked.
        assert!(
            std::env::var("FBI_REQUIRE_VTK").as_deref() != Ok("1"),
            "vtu_files_open_in_vtk_xml_reader: VTK is required (FBI_REQUIRE_VTK=1) but `{VTK_PY} -c \"import vtk\"` fails; \
             apt-get install python3-vtk9 (tests/run does)"
        );
        eprintln!("SKIPPED vtu_files_open_in_vtk_xml_reader: no python3-vtk9 (apt-get install python3-vtk9)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mesh = HexMesh::structured_box([3, 2, 2], [0.0; 3], [3.0, 1.0, 1.0]);
    let p: Vec<f64> = mesh.points.iter().map(|x| x.x).collect();
    let u: Vec<[f64; 3]> = mesh.points.iter().map(|x| [1.0, x.y, 0.0]).collect();
    let fluid = dir.path().join("fluid.vtu");
    write_hex_vtu(&fluid, &mesh, &[Field::scalar("p", &p), Field::vector("U", &u)], &[]).unwrap();
    let beam = dir.path().join("beam.vtu");
    let pts: Vec<[f64; 3]> = (0..11).map(|i| [1.5, 0.05 * i as f64, 0.5]).collect();
    write_polyline_vtu(&beam, &pts, &[(0..11).collect()], &[Field::scalar("radius", &[0.01; 11])], &[]).unwrap();
    let script = format!(
        r#"
import vtk
for path, cells, pts, arr in [("{f}", 12, 36, "U"), ("{b}", 1, 11, "radius")]:
    r = vtk.vtkXMLUnstructuredGridReader()
    r.SetFileName(path)
    r.Update()
    g = r.GetOutput()
    assert g.GetNumberOfCells() == cells, (path, g.GetNumberOfCells())
    assert g.GetNumberOfPoints() == pts, (path, g.GetNumberOfPoints())
    a = g.GetPointData().GetArray(arr)
    assert a is not None, (path, arr)
    if arr == "U":
        assert a.GetNumberOfComponents() == 3
        assert abs(a.GetRange(1)[1] - 1.0) < 1e-12
print("ok")
"#,
        f = fluid.display(),
        b = beam.display()
    );
    let out = Command::new(VTK_PY).args(["-c", &script]).output().unwrap();
    let log = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && log.contains("ok"), "VTK could not read fbi's VTU:\n{log}");
}
