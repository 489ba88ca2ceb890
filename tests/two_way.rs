//! Two-way coupling on the obstacle scene (12 x 4 x 4, short runs).
//!
//! 1. A beam whose motion is prescribed feels no force, so twoWay must
//!    reproduce beamToFluid: the same fluid terms, the same geometry.
//! 2. A clamped elastic post (E = 1e9, rho = 1) is pushed downstream by the
//!    flow and pushes back on it: the quasi-Newton fixed point converges
//!    every step, the tip moves downstream by at most twice the static
//!    deflection under the whole drag of the rigid obstacle at a tip
//!    (dynamic overshoot), and the drag approaches the rigid one as the
//!    post's spring takes the load.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::{copy_case, set_cells, set_entries, MonitorCsv};
use fbi::run::{run_case, RunOptions};

/// Replaces the one line of `path` that contains `from` by `to`.
fn replace_line(path: &Path, from: &str, to: &str) {
    let s = std::fs::read_to_string(path).unwrap();
    let line = s.lines().find(|l| l.contains(from)).unwrap().to_string();
    std::fs::write(path, s.replace(&line, to)).unwrap();
}

/// The obstacle on 12 x 4 x 4; `algorithm` and, when `elastic`, a clamped
/// post instead of the prescribed one.
fn obstacle(algorithm: &str, elastic: bool) -> (tempfile::TempDir, PathBuf) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/obstacle");
    let (tmp, c) = copy_case(&src);
    set_cells(&c, [12, 4, 4]);
    let props = c.join("constant/beamProperties");
    set_entries(&props, &[("algorithm", algorithm)]);
    if elastic {
        replace_line(
            &props,
            "rigidRotation",
            "        dirichlet   ( { node start; dofs (clamp); } );",
        );
    }
    (tmp, c)
}

/// Runs to `end`; the monitor's columns by name.
fn run(c: &Path, end: f64) -> BTreeMap<String, Vec<f64>> {
    let opts = RunOptions {
        end_time: Some(end),
        progress: false,
        ..Default::default()
    };
    run_case(c, &opts).unwrap();
    let m = MonitorCsv::read(c);
    m.names.iter().map(|n| (n.clone(), m.column(n))).collect()
}

#[test]
fn two_way_with_a_prescribed_beam_is_beam_to_fluid() {
    let (_a, one) = obstacle("beamToFluid", false);
    let (_b, two) = obstacle("twoWay", false);
    let (m1, m2) = (run(&one, 0.005), run(&two, 0.005));
    for col in ["max_u", "violation", "penalty_force_total"] {
        for (a, b) in m1[col].iter().zip(&m2[col]) {
            assert!(
                (a - b).abs() <= 1e-8 * a.abs().max(1e-12),
                "{col}: {a} vs {b}"
            );
        }
    }
    assert!(m2["coupling_converged"].iter().all(|&c| c == 1.0));
}

#[test]
fn an_elastic_post_converges_every_step_and_bends_downstream() {
    let (_a, rigid) = obstacle("beamToFluid", false);
    let (_b, post) = obstacle("twoWay", true);
    let (r, p) = (run(&rigid, 0.01), run(&post, 0.01));
    let its = &p["coupling_iterations"];
    assert!(
        p["coupling_converged"].iter().all(|&c| c == 1.0) && its.iter().all(|&k| k <= 20.0),
        "iterations {its:?}"
    );
    // Static tip deflection under the rigid obstacle's whole drag at the
    // tip: F L^3 / (3 E I), E = 1e9, I = pi r^4 / 4 with r = 0.01, L = 0.5.
    let f = *r["penalty_force_total"].last().unwrap();
    let ei = 1e9 * std::f64::consts::PI * 1e-8 / 4.0;
    let bound = f * 0.125 / (3.0 * ei);
    let dx = p["tip_x"].last().unwrap() - 1.5;
    assert!(
        dx > 0.0 && dx < 2.0 * bound,
        "tip moved {dx:e} (bound {bound:e})"
    );
    // The drag grows towards the rigid one while the post's spring loads.
    let ratio: Vec<f64> = p["penalty_force_total"]
        .iter()
        .zip(&r["penalty_force_total"])
        .map(|(a, b)| a / b)
        .collect();
    let (first, last) = (ratio[1], *ratio.last().unwrap());
    assert!(first < last && last < 1.1, "drag ratio {ratio:?}");
}
