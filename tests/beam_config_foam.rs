//! beamProperties in OpenFOAM dictionary syntax through the foam parser and
//! its serde Deserializer into the beam configuration structs.

use fbi::beam::config::{Analysis, BeamModel, BeamProperties};
use std::path::Path;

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

monitors
{
    tip { beam flag; node end; quantity position; }
}
"#;

fn model(text: &str) -> Result<BeamModel, String> {
    let file = fbi::foam::parse_str(text, "constant/beamProperties").map_err(|e| e.to_string())?;
    let cfg: BeamProperties = fbi::foam::from_dict(&file.body, Path::new("constant/beamProperties")).map_err(|e| e.to_string())?;
    BeamModel::from_config(&cfg).map_err(|e| e.to_string())
}

#[test]
fn foam_cantilever_reaches_the_elastica() {
    let mut m = model(CANTILEVER).unwrap();
    let samples = m.run().unwrap();
    let tip = samples.last().unwrap().values[0].1;
    // k = 1: u/L = 0.05643, w/L = 0.30172.
    assert!((1.0 - tip[0] - 0.05643).abs() < 1e-4 && (tip[1] + 0.30172).abs() < 1e-4, "{tip:?}");
}

#[test]
fn foam_frame_with_tables_expressions_and_rigid_rotation() {
    let text = r#"
beams
{
    frame
    {
        element     SR;
        geometry    { type polyline; points ((0 0 0) (10 0 0) (10 10 0)); elements 2; }
        material    { E 1e6; G 1e6; rho 1; }
        section     { area 1; i2 1e-3; i3 1e-3; it 1e-3; rotationalInertia (20 10 10); }
        dirichlet   ( { node start; dofs (position rotation); } );
        loads       ( { type pointForce; node 2; force (0 0 1); function ((0 0) (1 50) (2 0)); } );
    }
    rotor
    {
        element     SR;
        geometry    { type arc; start (0 -5 0); tangent (1 0 0); axis (0 0 1); radius 5; angle 90; elements 3; }
        material    { E 1e6; nu 0.3; rho 1; }
        section     { radius 0.1; }
        rigidRotation { centre (0 0 0); axis (0 0 1); omega "0.5*(1-cos(pi*t))"; }
    }
}
gravity (0 0 0);
analysis { type dynamic; dt 0.25; endTime 1; rhoInf 0.9; }
monitors { elbow { beam frame; node 2; quantity displacement; } }
"#;
    let mut m = model(text).unwrap();
    assert_eq!(m.analysis, Analysis::Dynamic { dt: 0.25, end_time: 1.0 });
    assert!((m.system.gen_alpha().rho_inf - 0.9).abs() < 1e-15);
    let samples = m.run().unwrap();
    assert_eq!(samples.len(), 5);
    let z = samples.last().unwrap().values[0].1[2];
    assert!(z > 0.0 && z < 1.0, "elbow moves up under the pulse: {z}");
}

#[test]
fn foam_errors_name_the_entry() {
    let bad = CANTILEVER.replace("E 1e7;", "E -1e7;");
    assert!(model(&bad).unwrap_err().contains("beams.flag.material.E"));
    let typo = CANTILEVER.replace("rho 1;", "rhoo 1;");
    let err = model(&typo).unwrap_err();
    assert!(err.contains("rhoo"), "{err}");
    let expr = CANTILEVER.replace("force (0 -1 0); }", "force (0 -1 0); function \"sin(\"; }");
    let err = model(&expr).unwrap_err();
    assert!(err.contains("beams.flag.loads[0].function"), "{err}");
}
