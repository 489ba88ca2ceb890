//! Cheap versions of `fbi bench coupling-cost`, `fbi bench
//! obstacle-convergence` (native and OpenFOAM columns), `fbi bench
//! step-cost` and `fbi bench suspension`: the correctness parts (not the
//! timings).

mod common;

use std::path::Path;

use fbi::bench::scenes::openfoam::{openfoam_convergence, openfoam_unavailable, FoamSteadyParams};
use fbi::bench::scenes::step_cost::{cost_table, step_cost, StepCostParams};
use fbi::bench::scenes::{
    convergence_study, convergence_table, lattice_cost, line_l2, LINE_SAMPLES,
};

fn case(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("foam-cases")
        .join(name)
}

#[test]
fn suspension_run_reports_its_stages_and_memory() {
    let r = fbi::bench::scenes::suspension::run_suspension(
        &common::fbi_bin(),
        &case("suspension"),
        10,
        2,
    )
    .unwrap();
    assert_eq!((r.fibres, r.beam_elements, r.steps), (10, 30, 2));
    assert!(
        r.beams_ms > 0.0 && r.geometry_ms > 0.0 && r.fluid_ms > 0.0,
        "{r:?}"
    );
    assert!(
        r.non_fluid_ms >= r.beams_coupling_ms * 0.5 && r.peak_bytes > 0,
        "{r:?}"
    );
    assert!(
        r.coupling_iterations >= 1.0 && r.us_per_fibre.is_finite(),
        "{r:?}"
    );
}

#[test]
fn lattice_cost_rebuilds_every_strut_every_step_and_keeps_the_length() {
    let c = lattice_cost(&case("lattice"), 5).unwrap();
    assert!(c.all_rebuilt);
    assert_eq!((c.cells, c.beam_elements, c.steps), (4096, 120, 5));
    assert!(
        c.worst_length_error < 1e-9 && c.worst_uncovered == 0.0,
        "{c:?}"
    );
    assert!(c.segments_min >= 120 && c.segments_max >= c.segments_min);
    assert!(c.total_ms_mean > 0.0 && c.total_cpu_ms_mean.is_finite());
}

#[test]
fn obstacle_profiles_converge_towards_the_finest_mesh() {
    let (points, profiles) = convergence_study(&case("obstacle"), &[2, 4, 8]).unwrap();
    assert_eq!(profiles.len(), 3);
    assert!(profiles.iter().all(|p| p.len() == LINE_SAMPLES));
    let e: Vec<f64> = points.iter().filter_map(|p| p.l2_error).collect();
    assert_eq!(e.len(), 2);
    assert!(e[1] < e[0], "errors {e:?}");
    assert!(points[2].l2_error.is_none());
    // The beam holds the flow back on the line through it; at the inlet the
    // line sees the (steady, full-speed) inflow exactly.
    let finest = &profiles[2];
    assert!(points[2].u_at_beam < 0.1, "{}", points[2].u_at_beam);
    for u in &profiles {
        assert!((u[0] - 1.0).abs() < 1e-12, "inlet u_x {}", u[0]);
    }
    assert!(line_l2(finest) > 0.0);
}

/// The OpenFOAM column at h = 1/4 and 1/8 against the native h = 1/8:
/// errors finite and falling with h, the finest's own error absent, the
/// beam holding the line back, the profile steady, both processes'
/// memory measured, and the table with one row per path and mesh.
#[test]
fn openfoam_column_converges_and_sits_in_the_table() {
    const TEST: &str = "openfoam_column_converges_and_sits_in_the_table";
    let ns = [4, 8];
    let (native, profiles) = convergence_study(&case("obstacle"), &ns).unwrap();
    if !common::have_adapter(TEST) {
        // The bench says why instead of leaving the column out silently.
        let why = openfoam_unavailable().expect("have_adapter and the bench disagree");
        let t = convergence_table(&native, None, Some(&why)).unwrap();
        assert!(t.to_text().contains("OpenFOAM column not run"));
        return;
    }
    assert_eq!(openfoam_unavailable(), None);
    let params = FoamSteadyParams {
        end_time: 12.0,
        ..Default::default()
    };
    let fbi = common::fbi_bin();
    let (foam, fu) =
        openfoam_convergence(&fbi, &case("obstacle"), &ns, &profiles[1], &params).unwrap();
    assert_eq!((foam.len(), fu.len()), (2, 2));
    let e: Vec<f64> = foam.iter().map(|p| p.l2_error_vs_native).collect();
    assert!(e.iter().all(|e| e.is_finite() && *e > 0.0), "{e:?}");
    assert!(e[1] < e[0], "errors vs native h = 1/8: {e:?}");
    let own = foam[0].l2_error_vs_own_finest.unwrap();
    assert!(own.is_finite() && own > 0.0, "{own}");
    assert!(foam[1].l2_error_vs_own_finest.is_none());
    for p in &foam {
        // The FV penalty holds the cells around the beam at rest.
        assert!(
            p.u_at_beam.abs() < 0.1,
            "h = 1/{}: u at beam {}",
            p.n,
            p.u_at_beam
        );
        assert!(p.unsteadiness < 1e-2, "h = 1/{}: {}", p.n, p.unsteadiness);
        assert_eq!((p.cells, p.time), (3 * p.n.pow(3), 12.0));
        let names: Vec<&str> = p.processes.iter().map(|q| q.name.as_str()).collect();
        assert!(
            names.contains(&"pimpleFoam") && names.contains(&"fbi"),
            "{names:?}"
        );
        let sum: u64 = p.processes.iter().map(|q| q.peak_bytes).sum();
        assert!(p.processes.iter().all(|q| q.peak_bytes > 0) && p.peak_memory_bytes == sum);
        // wait4's figure is never below the largest sampled process.
        let big = p.processes.iter().map(|q| q.peak_bytes).max().unwrap();
        assert!(big <= p.maxrss_bytes + (4 << 20), "{:?}", p.processes);
    }
    let t = convergence_table(&native, Some(&foam), None).unwrap();
    assert_eq!(t.rows.len(), 4);
    let csv = t.to_csv();
    assert_eq!(
        csv.lines().filter(|l| l.starts_with("openfoam,")).count(),
        2
    );
    assert_eq!(csv.lines().filter(|l| l.starts_with("native,")).count(), 2);
}

/// step-cost at 24x8x8: both paths ran the steps asked for, first step and
/// median per path, positive ratios; memory of every process measured.
#[test]
fn step_cost_runs_both_paths_side_by_side() {
    const TEST: &str = "step_cost_runs_both_paths_side_by_side";
    let p = StepCostParams {
        paper_size: false,
        native_steps: 3,
        openfoam_steps: 5,
    };
    let have = common::have_adapter(TEST);
    let c = step_cost(&common::fbi_bin(), &case("obstacle"), &p).unwrap();
    assert_eq!(c.cells, [24, 8, 8]);
    let n = &c.native;
    assert_eq!(n.steps, 3);
    assert!(n.first_step_seconds > 0.0 && n.median_step_seconds.unwrap() > 0.0);
    assert_eq!(n.processes.len(), 1, "{:?}", n.processes);
    assert!(n.peak_memory_bytes == n.processes[0].peak_bytes && n.peak_memory_bytes > 0);
    assert!(n.peak_memory_bytes <= n.maxrss_bytes + (4 << 20), "{n:?}");
    let t = cost_table(&c).unwrap();
    if !have {
        assert!(c.openfoam.is_none() && c.openfoam_missing.is_some());
        assert!(t.to_text().contains("OpenFOAM not run"));
        return;
    }
    let o = c.openfoam.as_ref().expect("OpenFOAM column");
    assert_eq!(o.steps, 5);
    assert!(o.first_step_seconds > 0.0 && o.median_step_seconds.unwrap() > 0.0);
    assert!(o.processes.iter().any(|q| q.name == "pimpleFoam"));
    let (sr, mr) = (c.step_ratio.unwrap(), c.memory_ratio.unwrap());
    assert!(sr.is_finite() && sr > 0.0 && mr.is_finite() && mr > 0.0);
    assert_eq!(t.rows.len(), 3);
}
