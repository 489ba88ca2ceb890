//! `fbi verify beam-45bend`: Bathe & Bolourchi's 45-degree bend.
//!
//! Problem: a 45-degree arc of radius 100, unit square section, clamped at one
//! end and loaded by a dead tip force along z (P = 300, 450, 600), SR element.
//! Reference: Simo & Vu-Quoc's tip positions ([`SVQ_45`]); Bathe & Bolourchi's
//! ([`BB_45`]) are reported beside them.
//! Checked: with 8 elements and more every tip coordinate is within 1 % of
//! Simo & Vu-Quoc, and the distance to the 32-element tip at least halves per
//! mesh doubling ([`bend45_study`], [`verify_45bend`]).

use std::f64::consts::PI;

use serde::Serialize;

use crate::beam::cases::*;
use crate::beam::system::*;
use crate::function::TimeFunction;
use crate::beam::BeamError;
use crate::report::{Check, Report};

/// Simo & Vu-Quoc tip positions for P = 300, 450, 600.
pub const SVQ_45: [(f64, [f64; 3]); 3] = [
    (300.0, [22.33, 58.84, 40.08]),
    (450.0, [18.62, 52.32, 48.39]),
    (600.0, [15.79, 47.23, 53.37]),
];
/// Bathe & Bolourchi tip positions.
pub const BB_45: [[f64; 3]; 3] = [[22.5, 59.2, 39.5], [18.6, 52.3, 48.4], [15.9, 47.2, 53.4]];

#[derive(Clone, Debug, Serialize)]
pub struct BendRun {
    pub elements: usize,
    /// Tip position for each load of [`SVQ_45`].
    pub tips: Vec<[f64; 3]>,
    /// Max over components of |x - x_SVQ| / |x_SVQ| per load.
    pub rel_error_svq: Vec<f64>,
    pub newton_iterations: usize,
}

/// The 45-degree bend with `n` SR elements, loads in 3 substeps each.
pub fn bend45_study(n: usize) -> Result<BendRun, BeamError> {
    let (nodes, tn, tm) = arc_nodes(
        [0.0; 3],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, -1.0],
        100.0,
        PI / 4.0,
        n,
    );
    let (e, g) = (1e7, 5e6);
    let p = SectionProps {
        ea: e,
        ga: [g * 5.0 / 6.0; 2],
        git: g / 6.0,
        ei: [e / 12.0; 2],
        rho_a: 1.0,
        rho_i: [1.0 / 6.0, 1.0 / 12.0, 1.0 / 12.0],
    };
    let spec = BeamSpec {
        name: "bend".into(),
        element: ElementType::SimoReissner,
        props: p,
        nodes,
        triads: Some((tn, tm)),
    };
    let mut sys = BeamSystem::new(&[spec], &[])?;
    let tipn = tip(&sys);
    let c = Conditions {
        prescribed: clamp(&sys, NodeRef { beam: 0, node: 0 }, false),
        point_forces: vec![PointForce {
            node: sys.beam(0).nodes[tipn.node],
            force: [0.0, 0.0, 1.0],
            f: TimeFunction::proportional(1.0),
        }],
        ..Default::default()
    };
    sys.set_conditions(c);
    let mut run = BendRun {
        elements: n,
        tips: vec![],
        rel_error_svq: vec![],
        newton_iterations: 0,
    };
    for (load, refx) in SVQ_45 {
        let t0 = sys.state().time;
        for j in 1..=3 {
            run.newton_iterations += sys
                .solve_static(t0 + (load - t0) * j as f64 / 3.0)?
                .iterations;
        }
        let x = sys.node_position(tipn);
        run.rel_error_svq.push(
            (0..3)
                .map(|i| ((x[i] - refx[i]) / refx[i]).abs())
                .fold(0.0, f64::max),
        );
        run.tips.push(x);
    }
    Ok(run)
}

/// `beam-45bend`: Bathe & Bolourchi's 45-degree bend (radius 100, unit
/// square section, dead tip load P along z), SR element. Tip positions at
/// P = 300, 450, 600 must lie within 1 % (per coordinate) of Simo &
/// Vu-Quoc's values, and the solution must converge as elements are
/// added (4, 8, 16, 32).
pub fn verify_45bend() -> anyhow::Result<Report> {
    let mut r = Report::new("beam-45bend");
    let runs: Vec<BendRun> = [4, 8, 16, 32]
        .iter()
        .map(|&n| bend45_study(n))
        .collect::<Result<_, _>>()?;
    for run in &runs {
        if run.elements >= 8 {
            for (k, (load, _)) in SVQ_45.iter().enumerate() {
                r.check(Check::at_most(
                    format!(
                        "{} elements, P={load}: max rel. error vs Simo & Vu-Quoc",
                        run.elements
                    ),
                    run.rel_error_svq[k],
                    0.01,
                ));
            }
        }
    }
    // Convergence: distance to the 32-element tip shrinks with refinement.
    let fine = &runs[3].tips;
    let dist = |a: &[[f64; 3]]| {
        a.iter()
            .zip(fine)
            .map(|(x, y)| {
                ((x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2) + (x[2] - y[2]).powi(2)).sqrt()
            })
            .fold(0.0, f64::max)
    };
    let (d4, d8, d16) = (
        dist(&runs[0].tips),
        dist(&runs[1].tips),
        dist(&runs[2].tips),
    );
    r.check(Check::at_most(
        "|tip(8) - tip(32)| / |tip(4) - tip(32)|",
        d8 / d4,
        0.5,
    ));
    r.check(Check::at_most(
        "|tip(16) - tip(32)| / |tip(8) - tip(32)|",
        d16 / d8,
        0.5,
    ));
    r.detail("runs", &runs);
    r.detail("distance_to_32_elements", [d4, d8, d16]);
    r.detail("simo_vu_quoc", SVQ_45);
    r.detail("bathe_bolourchi", BB_45);
    Ok(r)
}
