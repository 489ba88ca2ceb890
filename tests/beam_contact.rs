//! Beam-to-beam contact: the `beam-contact` verification (cheap: ~1 s),
//! and the `contact` sub-dictionary of beamProperties.

use std::path::Path;

use fbi::beam::contact::Formulation;
use fbi::verify::beam::{contact_crossing_study, verify_contact, CrossingSetup};
use fbi::case::beams::parse_beam_case;

#[test]
fn beam_contact_verification_passes() {
    let r = verify_contact().unwrap();
    for c in &r.checks {
        println!("{c:?}");
    }
    assert!(r.passed, "{}", r.to_json_line());
}

#[test]
fn crossing_force_matches_the_small_deflection_formula() {
    let s = CrossingSetup::default();
    for eps in [1e2, 1e4] {
        let run = contact_crossing_study(&s, eps, 4, 4).unwrap();
        assert_eq!(run.points, 1);
        let rel = (run.force - run.linear_force).abs() / run.linear_force;
        assert!(
            rel < 1e-5,
            "eps {eps}: {} vs {}",
            run.force,
            run.linear_force
        );
        assert!((run.penetration * eps - run.force).abs() < 1e-12 * run.force);
    }
}

const CASE: &str = r#"
beams
{
    a
    {
        element     TF;
        geometry    { type line; start (0 0 0); end (1 0 0); elements 4; }
        material    { E 1e7; rho 1; }
        section     { radius 0.01; i2 1e-7; i3 1e-7; it 2e-7; }
        dirichlet   ( { node start; dofs (clamp); } );
        loads       ( { type pointForce; node end; force (0 0 1e-3); } );
    }
    b
    {
        element     TF;
        geometry    { type line; start (0.75 -0.5 0.02005); end (0.75 0.25 0.02005); elements 3; }
        material    { E 1e7; rho 1; }
        section     { radius 0.01; i2 1e-7; i3 1e-7; it 2e-7; }
        dirichlet   ( { node start; dofs (clamp); } );
    }
}
analysis { type static; steps 4; }
contact
{
    penalty     1e6;
}
"#;

fn case(text: &str) -> Result<fbi::beam::BeamModel, String> {
    let file = "case/constant/beamProperties";
    let f = fbi::foam::parse_str(text, file).map_err(|e| e.to_string())?;
    let c = parse_beam_case(f.body, Path::new(file)).map_err(|e| e.to_string())?;
    c.model().map_err(|e| e.to_string())
}

#[test]
fn contact_dictionary_builds_a_contact_model_and_names_bad_entries() {
    let mut m = case(CASE).unwrap();
    m.run().unwrap();
    let sys = &m.system;
    let pts = sys.contact().unwrap().points(sys, sys.state());
    assert_eq!(pts.len(), 1, "{pts:?}");
    // Same set-up as CrossingSetup::default() (EI = 1, g0 = 5e-5); the
    // finite EA of this section (3.1e3) is the only difference.
    let expect = CrossingSetup::default().linear_force(1e6);
    assert!(
        (pts[0].force - expect).abs() < 1e-3 * expect,
        "{} vs {expect}",
        pts[0].force
    );

    let none = case(&CASE.replace("contact\n{\n    penalty     1e6;\n}", "")).unwrap();
    assert!(none.system.contact().is_none());

    let e = case(&CASE.replace("penalty     1e6", "pennalty 1e6")).unwrap_err();
    assert!(
        e.contains("beamProperties:") && e.contains("pennalty"),
        "{e}"
    );
    let e = case(&CASE.replace("penalty     1e6", "penalty -1")).unwrap_err();
    assert!(
        e.contains("beamProperties:25:") && e.contains("contact/penalty") && e.contains("> 0"),
        "{e}"
    );
    let line = case(&CASE.replace(
        "penalty     1e6;",
        "penalty 1e6; formulation gaussPointToSegment; gaussPoints 4;",
    ))
    .unwrap();
    assert_eq!(
        line.system.contact().unwrap().params.formulation,
        Formulation::GaussPointToSegment { gauss_points: 4 }
    );
    let e = case(&CASE.replace("penalty     1e6;", "penalty 1e6; gaussPoints 4;")).unwrap_err();
    assert!(e.contains("contact/gaussPoints"), "{e}");
    let e = case(&CASE.replace("penalty     1e6;", "penalty 1e6; formulation lineToLine;"))
        .unwrap_err();
    assert!(e.contains("lineToLine"), "{e}");
    let e = case(&CASE.replace("penalty     1e6;", "penalty 1e6; beams (a c);")).unwrap_err();
    assert!(e.contains("unknown beam 'c'"), "{e}");
}

/// Beam `b` crosses over beam `a` at x = 1 + s, where `a` ends (a free
/// end) for s > 0: the contact point leaves the pair's parameter range and
/// becomes an end point contact, with a gap continuous across s = 0.
fn end_crossing(s: f64, z: f64) -> Vec<fbi::beam::contact::ContactPoint> {
    let text = format!(
        r#"
beams
{{
    a
    {{
        element     TF;
        geometry    {{ type line; start (0 0 0); end (1 0 0); elements 4; }}
        material    {{ E 1e7; rho 1; }}
        section     {{ radius 0.01; }}
        dirichlet   ( {{ node start; dofs (clamp); }} );
    }}
    b
    {{
        element     TF;
        geometry    {{ type line; start ({x} -0.5 {z}); end ({x} 0.5 {z}); elements 3; }}
        material    {{ E 1e7; rho 1; }}
        section     {{ radius 0.01; }}
        dirichlet   ( {{ node start; dofs (clamp); }} );
    }}
}}
analysis {{ type static; steps 1; }}
contact {{ penalty 1e4; }}
"#,
        x = 1.0 + s
    );
    let m = case(&text).unwrap();
    let sys = &m.system;
    sys.contact().unwrap().points(sys, sys.state())
}

#[test]
fn a_crossing_that_slides_off_a_free_end_becomes_an_end_point_contact() {
    let z = 0.015;
    // Inside the range: an ordinary crossing, gap z - 2 R.
    let inside = end_crossing(-0.003, z);
    assert_eq!(inside.len(), 1, "{inside:?}");
    assert!(
        (inside[0].gap - (z - 0.02)).abs() < 1e-12,
        "{:?}",
        inside[0]
    );
    // Beyond the end: the end point (1, 0, 0) against b's centreline.
    for s in [0.003, 0.01] {
        let beyond = end_crossing(s, z);
        assert_eq!(beyond.len(), 1, "s {s}: {beyond:?}");
        let expect = (s * s + z * z).sqrt() - 0.02;
        assert!(
            (beyond[0].gap - expect).abs() < 1e-12,
            "s {s}: {} vs {expect}",
            beyond[0].gap
        );
    }
    // Continuous across the end.
    let (l, r) = (end_crossing(-1e-7, z), end_crossing(1e-7, z));
    assert!(
        (l[0].gap - r[0].gap).abs() < 1e-9,
        "{:?} vs {:?}",
        l[0],
        r[0]
    );
    // Far enough beyond, no contact.
    assert!(end_crossing(0.02, z).is_empty());
}
