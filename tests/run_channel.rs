//! `fbi run foam-cases/channel` end to end on a coarsened copy: the run
//! reaches its end time, writes VTU/PVD and the monitor, and — the channel
//! has slip walls, so the exact solution is plug flow u = u_in(t) e_x — the
//! outflow equals the inflow to solver tolerance once the ramp is over.

mod common;

use std::path::Path;
use std::process::Command;

use vtkio::model::{Attribute, DataSet, Vtk};

fn coarse_channel() -> (tempfile::TempDir, std::path::PathBuf) {
    let (tmp, case) = common::copy_case(Path::new("foam-cases/channel"));
    let bm = case.join("system/blockMeshDict");
    let text = std::fs::read_to_string(&bm).unwrap().replace("nx 24;  ny 8;  nz 8;", "nx 12;  ny 4;  nz 4;");
    assert!(text.contains("nx 12;"), "channel blockMeshDict changed its resolution line");
    std::fs::write(&bm, text).unwrap();
    let _ = std::fs::remove_dir_all(case.join("fbi"));
    (tmp, case)
}

fn column(csv: &fbi::output::MonitorTable, name: &str) -> Vec<f64> {
    csv.column(name).unwrap_or_else(|| panic!("no column {name} in {:?}", csv.names))
}

#[test]
fn channel_runs_and_outflow_equals_inflow_after_the_ramp() {
    let (_tmp, case) = coarse_channel();
    let out = Command::new(common::fbi_bin()).arg("run").arg(&case).args(["--end-time", "0.2"]).output().unwrap();
    let log = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "fbi run failed:\n{log}");

    let dir = case.join("fbi/native");
    let csv = fbi::output::MonitorTable::read(&dir.join("monitor.csv")).unwrap();
    let time = column(&csv, "time");
    assert_eq!(time.len(), 200, "one monitor row per step");
    assert!((time[199] - 0.2).abs() < 1e-12);
    let q_in = column(&csv, "flux_inlet");
    let q_out = column(&csv, "flux_outlet");
    for k in 0..time.len() {
        let exact = if time[k] < 0.1 { 0.5 * (1.0 - (10.0 * std::f64::consts::PI * time[k]).cos()) } else { 1.0 };
        // The inlet flux is the table value times the unit area (table exact at the steps).
        assert!((-q_in[k] - exact).abs() < 1e-9, "t = {}: inflow {} vs {exact}", time[k], -q_in[k]);
        assert!((q_out[k] + q_in[k]).abs() < 1e-9, "t = {}: outflow {} vs inflow {}", time[k], q_out[k], -q_in[k]);
    }

    let pvd = std::fs::read_to_string(dir.join("run.pvd")).unwrap();
    assert!(pvd.contains("fluid_000200.vtu"), "{pvd}");
    let Vtk { data: DataSet::UnstructuredGrid { pieces, .. }, .. } = Vtk::import(dir.join("fluid_000200.vtu")).unwrap() else {
        panic!("not an unstructured grid")
    };
    let piece = pieces[0].load_piece_data(None).unwrap();
    let points: Vec<f64> = piece.points.cast_into::<f64>().unwrap();
    let u = piece
        .data
        .point
        .iter()
        .find_map(|a| match a {
            Attribute::DataArray(d) if d.name == "U" => d.data.clone().cast_into::<f64>(),
            _ => None,
        })
        .unwrap();
    let mut worst: f64 = 0.0;
    for (x, v) in points.chunks(3).zip(u.chunks(3)) {
        if (x[0] - 3.0).abs() < 1e-12 {
            worst = worst.max((v[0] - 1.0).abs()).max(v[1].abs()).max(v[2].abs());
        }
    }
    assert!(worst < 1e-8, "outflow velocity differs from the inflow (1, 0, 0) by {worst:e} at t = 0.2");
}
