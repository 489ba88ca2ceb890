//! The run profile and the work a scene does not need: a prescribed flow is
//! evaluated, never solved, and carries the fibre exactly like the native
//! solver's (pseudo-1D, uniform) flow; steps between write times write
//! nothing; the profile lands in profile.json.

mod common;

use std::path::{Path, PathBuf};

use common::copy_case;
use fbi::run::{run_case, RunOptions, SceneKind};

fn case(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("foam-cases")
        .join(name)
}

fn opts(end_time: Option<f64>) -> RunOptions {
    RunOptions {
        end_time,
        progress: false,
        ..Default::default()
    }
}

/// One monitor column by name.
fn column(case: &Path, name: &str) -> Vec<f64> {
    fbi::output::MonitorTable::read(&case.join("fbi/native/monitor.csv"))
        .unwrap()
        .column(name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

const PRESCRIBED: &str = r#"
fluid
{
    type        prescribed;
    velocity    ("0.5*(1-cos(10*pi*t))" "0" "0");
}
"#;

#[test]
fn a_prescribed_flow_carries_the_fibre_like_the_solved_one_without_a_fluid_solve() {
    let (_a, native) = copy_case(&case("fiber"));
    let (_b, given) = copy_case(&case("fiber"));
    let bp = given.join("constant/beamProperties");
    let text = std::fs::read_to_string(&bp).unwrap();
    std::fs::write(&bp, format!("{text}\n{PRESCRIBED}")).unwrap();
    let end = Some(0.2);
    let n = run_case(&native, &opts(end)).unwrap();
    let g = run_case(&given, &opts(end)).unwrap();
    assert_eq!(
        (n.kind, g.kind),
        (SceneKind::Coupled, SceneKind::PrescribedFlow)
    );
    assert_eq!((n.steps, g.steps), (20, 20));
    let (pn, pg) = (&n.profile, &g.profile);
    assert_eq!((pn.fluid.mode.as_str(), pn.fluid.solves), ("native", 20));
    assert!(pn.fluid.newton_iterations >= 20);
    assert_eq!(
        (
            pg.fluid.mode.as_str(),
            pg.fluid.solves,
            pg.fluid.evaluations
        ),
        ("prescribed", 0, 20)
    );
    assert_eq!(pg.fluid.newton_iterations + pg.fluid.linear_solves, 0);
    // The same fixed point in both: the native pseudo-1D flow is u_in(t).
    assert_eq!(pg.coupling.algorithm, "fluidToBeam");
    assert!(pg.coupling.iterations >= 20 && pg.coupling.unconverged_steps == 0);
    let (vn, vg) = (column(&native, "centre_x"), column(&given, "centre_x"));
    let (un, ug) = (column(&native, "max_u"), column(&given, "max_u"));
    let time = column(&given, "time");
    let mut du: f64 = 0.0;
    let step_tol = fbi::fluid::NewtonParams::default().step_tol;
    let inflow = |t: f64| 0.5 * (1.0 - (10.0 * std::f64::consts::PI * t).cos());
    let mut variation = 0.0;
    for k in 0..20 {
        let exact = inflow(time[k]);
        // The prescribed flow is the inflow exactly; the solved one up to
        // the Newton tolerance.
        assert!(
            (ug[k] - exact).abs() < 1e-12,
            "step {k}: {} vs {exact}",
            ug[k]
        );
        // Newton stops each step when its error estimate is below step_tol
        // times the step's velocity change, so the error after k steps is
        // bounded by step_tol times the velocity's variation up to t_k.
        variation += (exact - inflow(time[k] - 0.01)).abs();
        let bound = step_tol * variation;
        assert!(
            (un[k] - exact).abs() < bound,
            "step {k}: {} vs {exact} (bound {bound:e})",
            un[k]
        );
        du = du.max((un[k] - ug[k]).abs());
    }
    // The fibre, rho A v' = eps (u - v), follows both flows alike: its
    // velocities differ by about the flows' difference (plus the fixed
    // points' tolerance 1e-8).
    for k in 0..20 {
        let dv = (vn[k] - vg[k]).abs();
        assert!(
            dv <= 2.0 * du + 1e-8,
            "step {k}: v {} vs {} (flows differ by {du:e})",
            vn[k],
            vg[k]
        );
    }
    assert!(vg[19].abs() > 1e-3, "the fibre moves: {}", vg[19]);
    // Output only at write times (writeInterval 5: steps 5, 10, 15, 20, and t = 0).
    assert_eq!((pg.output.writes, pg.output.steps_without_output), (5, 16));
    let pvd = std::fs::read_to_string(given.join("fbi/native/run.pvd")).unwrap();
    assert!(
        pvd.contains("part=\"0\" file=\"fluid_000020.vtu\""),
        "{pvd}"
    );
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(given.join("fbi/native/profile.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(json["fluid"]["evaluations"], 20);
    assert!(g.profile.table().contains("no fluid solve"));
}

#[test]
fn a_prescribed_flow_is_refused_with_beam_to_fluid_and_bad_expressions_are_named() {
    let (_a, c) = copy_case(&case("fiber"));
    let bp = c.join("constant/beamProperties");
    let text = std::fs::read_to_string(&bp).unwrap();
    let b2f = text.replace("fluidToBeam", "beamToFluid");
    std::fs::write(&bp, format!("{b2f}\n{PRESCRIBED}")).unwrap();
    let e = format!("{:#}", run_case(&c, &opts(Some(0.02))).err().unwrap());
    assert!(e.contains("must be fluidToBeam"), "{e}");
    let bad = PRESCRIBED.replace("\"0\" \"0\"", "\"0\" \"sqrt(x-4)\"");
    std::fs::write(&bp, format!("{text}\n{bad}")).unwrap();
    let e = format!("{:#}", run_case(&c, &opts(Some(0.02))).err().unwrap());
    assert!(
        e.contains("velocity[2] = 'sqrt(x-4)'") && e.contains("beamProperties"),
        "{e}"
    );
    let two = PRESCRIBED.replace(" \"0\" \"0\"", " \"0\"");
    std::fs::write(&bp, format!("{text}\n{two}")).unwrap();
    let e = format!("{:#}", run_case(&c, &opts(Some(0.02))).err().unwrap());
    assert!(e.contains("three velocity expressions"), "{e}");
}
