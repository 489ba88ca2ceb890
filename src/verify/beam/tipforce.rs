//! `fbi verify beam-tipforce`: the inextensible elastica.
//!
//! Problem: a cantilever (L = 1, EI = 1, EA = GA = 1e7) under a dead tip force
//! k = P L^2 / EI = 1 .. 10.
//! Reference: the elliptic-integral tip shortening and deflection of beams.md
//! ([`ELASTICA`], 5 digits).
//! Checked: with 8 and 16 elements the largest tip error is <= 1e-3 L, for the
//! TF and SR elements ([`tipforce_study`], [`verify_tipforce`]).

use serde::Serialize;

use crate::beam::cases::*;
use crate::beam::system::*;
use crate::function::TimeFunction;
use crate::beam::BeamError;
use crate::report::{Check, Report};

use super::element_name;

/// Elastica reference (k, u/L, w/L) from beams.md.
pub const ELASTICA: [(f64, f64, f64); 5] = [
    (1.0, 0.05643, 0.30172),
    (2.0, 0.16064, 0.49346),
    (4.0, 0.32894, 0.66996),
    (5.0, 0.38763, 0.71379),
    (10.0, 0.55500, 0.81061),
];

#[derive(Clone, Debug, Serialize)]
pub struct TipForceRun {
    pub element: &'static str,
    pub elements: usize,
    /// (k, u/L, w/L, error u, error w)
    pub rows: Vec<(f64, f64, f64, f64, f64)>,
    pub max_error: f64,
}

/// Cantilever (L = 1, EI = 1, EA = GA = 1e7) under a dead tip force -k e_y,
/// k stepped through the elastica table in 4 substeps per entry.
pub fn tipforce_study(el: ElementType, n: usize) -> Result<TipForceRun, BeamError> {
    let mut sys = cantilever(el, n, 1.0, props(1e7, 1.0, 1.0))?;
    let tipn = tip(&sys);
    let mut c = sys.conditions().clone();
    c.point_forces.push(PointForce {
        node: sys.beam(0).nodes[tipn.node],
        force: [0.0, -1.0, 0.0],
        f: TimeFunction::proportional(1.0),
    });
    sys.set_conditions(c);
    let mut run = TipForceRun {
        element: element_name(el),
        elements: n,
        rows: vec![],
        max_error: 0.0,
    };
    for (k, u, w) in ELASTICA {
        let t0 = sys.state().time;
        for j in 1..=4 {
            sys.solve_static(t0 + (k - t0) * j as f64 / 4.0)?;
        }
        let p = sys.node_position(tipn);
        let (uu, ww) = (1.0 - p[0], -p[1]);
        run.rows.push((k, uu, ww, uu - u, ww - w));
        run.max_error = run.max_error.max((uu - u).abs()).max((ww - w).abs());
    }
    Ok(run)
}

/// `beam-tipforce`: the inextensible elastica (cantilever, dead tip force,
/// k = P L^2/EI up to 10). Tip shortening and deflection must lie within
/// 1e-3 L of the elliptic-integral values; the table has 5 digits, so
/// errors below ~1e-5 are at the reference's precision. TF uses the
/// assumed axial strain against membrane locking (EA L^2/EI = 1e7).
pub fn verify_tipforce() -> anyhow::Result<Report> {
    let mut r = Report::new("beam-tipforce");
    let mut runs = Vec::new();
    for el in [ElementType::TorsionFree, ElementType::SimoReissner] {
        for n in [4, 8, 16] {
            let run = tipforce_study(el, n)?;
            if n >= 8 {
                r.check(Check::at_most(
                    format!("{} {n} elements: max tip error / L", run.element),
                    run.max_error,
                    1e-3,
                ));
            }
            runs.push(run);
        }
    }
    r.detail("runs", &runs);
    Ok(r)
}
