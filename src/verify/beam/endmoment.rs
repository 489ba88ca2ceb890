//! `fbi verify beam-endmoment`: a cantilever rolled up by an end moment.
//!
//! Problem: a cantilever (L = 1, EI = 1, EA = 1e4) under a tip moment
//! M = lambda 2 pi EI / L, lambda = 1/4, 1/2, 3/4, 1 (quarter to full circle).
//! Reference: the exact circle of radius L / phi, phi = 2 pi lambda.
//! Checked: the tip error falls at order >= 3.5 from 16 to 32 elements (cubic
//! Hermite centrelines: O(h^4)) and is <= 1e-5 L with 32 elements, for the
//! TF and SR elements. [`endmoment_study`] is the parameterised run the cargo
//! tests call cheaply; [`verify_endmoment`] the full study and its report.

use std::f64::consts::PI;

use serde::Serialize;

use crate::beam::cases::*;
use crate::beam::system::*;
use crate::function::TimeFunction;
use crate::beam::BeamError;
use crate::report::{Check, Report};

use super::element_name;

/// One end-moment run: tip error / L for each lambda.
#[derive(Clone, Debug, Serialize)]
pub struct EndMomentRun {
    pub element: &'static str,
    pub elements: usize,
    pub lambdas: Vec<f64>,
    pub tip_error: Vec<f64>,
    pub newton_iterations: usize,
}

/// Cantilever (L = 1, EI = 1, EA = 1e4) under a tip moment
/// M = lambda 2 pi EI / L about z, ramped through the lambdas in 4
/// substeps each. Exact tip (L sin(phi)/phi, L (1 - cos(phi))/phi), phi = 2 pi lambda.
pub fn endmoment_study(
    el: ElementType,
    n: usize,
    lambdas: &[f64],
) -> Result<EndMomentRun, BeamError> {
    let (l, ei) = (1.0, 1.0);
    let mut sys = cantilever(el, n, l, props(1e4, ei, 1.0))?;
    let tipn = tip(&sys);
    let mut c = sys.conditions().clone();
    c.point_moments.push(PointMoment {
        node: sys.beam(0).nodes[tipn.node],
        moment: [0.0, 0.0, 2.0 * PI * ei / l],
        f: TimeFunction::proportional(1.0),
    });
    sys.set_conditions(c);
    let mut run = EndMomentRun {
        element: element_name(el),
        elements: n,
        lambdas: lambdas.to_vec(),
        tip_error: vec![],
        newton_iterations: 0,
    };
    for &lam in lambdas {
        let t0 = sys.state().time;
        for s in 1..=4 {
            run.newton_iterations += sys
                .solve_static(t0 + (lam - t0) * s as f64 / 4.0)?
                .iterations;
        }
        let p = sys.node_position(tipn);
        let phi = 2.0 * PI * lam;
        let ex = [l * phi.sin() / phi, l * (1.0 - phi.cos()) / phi];
        run.tip_error
            .push(((p[0] - ex[0]).powi(2) + (p[1] - ex[1]).powi(2) + p[2].powi(2)).sqrt() / l);
    }
    Ok(run)
}

/// `beam-endmoment`: a cantilever rolled up by an end moment into circles
/// of 1/4, 1/2, 3/4 and 1 turn (lambda = M L / (2 pi EI)). The exact tip
/// lies on a circle of radius L/phi; cubic Hermite centrelines approximate
/// circles with O(h^4) error, so the tip error must fall ~16x per mesh
/// halving (4, 8, 16, 32 elements). The SR element closes the full circle
/// exactly (constant curvature is in its triad interpolation space).
pub fn verify_endmoment() -> anyhow::Result<Report> {
    let mut r = Report::new("beam-endmoment");
    let lambdas = [0.25, 0.5, 0.75, 1.0];
    let mut runs = Vec::new();
    for el in [ElementType::TorsionFree, ElementType::SimoReissner] {
        let rs: Vec<EndMomentRun> = [4, 8, 16, 32]
            .iter()
            .map(|&n| endmoment_study(el, n, &lambdas))
            .collect::<Result<_, _>>()?;
        for (k, lam) in lambdas.iter().enumerate() {
            let (e16, e32) = (rs[2].tip_error[k], rs[3].tip_error[k]);
            let name = element_name(el);
            if e16 > 1e-11 {
                r.check(Check::at_least(
                    format!("{name} lambda={lam}: order 16->32 elements"),
                    (e16 / e32).log2(),
                    3.5,
                ));
            }
            r.check(Check::at_most(
                format!("{name} lambda={lam}: tip error/L, 32 elements"),
                e32,
                1e-5,
            ));
        }
        runs.extend(rs);
    }
    r.detail("runs", &runs);
    r.detail(
        "reference",
        "exact circle; Hermite interpolation error O(h^4)",
    );
    Ok(r)
}
