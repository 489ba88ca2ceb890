//! Small builders for the standard beam problems used by the verifications
//! and tests: straight clamped cantilevers, arcs, L-frames.

use super::rotation::{self as rot, Quat};
use super::system::*;
use crate::function::TimeFunction;
use super::BeamError;

/// Nodes of a straight beam from `a` to `b` with `n` elements.
pub fn line_nodes(a: [f64; 3], b: [f64; 3], n: usize) -> NodeList {
    let d = rot::sub(b, a);
    let l = rot::dot(d, d).sqrt();
    let t = rot::scalef(d, 1.0 / l);
    (0..=n)
        .map(|k| (rot::add(a, rot::scalef(d, k as f64 / n as f64)), t))
        .collect()
}

/// Nodes and SR triads of a circular arc starting at `start` with unit
/// tangent `tangent`, turning about the unit `axis` (right hand) by `angle`
/// (rad) on radius `radius`, with `n` elements. The centre is
/// start - radius (tangent x axis).
pub fn arc_nodes(
    start: [f64; 3],
    tangent: [f64; 3],
    axis: [f64; 3],
    radius: f64,
    angle: f64,
    n: usize,
) -> (NodeList, Vec<Quat<f64>>, Vec<Quat<f64>>) {
    let centre = rot::sub(start, rot::scalef(rot::cross(tangent, axis), radius));
    let q0 = rot::triad_from_tangent(tangent, Some(rot::cross(axis, tangent)));
    let at = |phi: f64| {
        let q = rot::qexp(rot::scalef(axis, phi));
        (
            rot::add(centre, rot::qrot(q, rot::sub(start, centre))),
            rot::qrot(q, tangent),
            rot::qmul(q, q0),
        )
    };
    let mut nodes = Vec::new();
    let mut tn = Vec::new();
    let mut tm = Vec::new();
    for k in 0..=n {
        let (p, t, q) = at(angle * k as f64 / n as f64);
        nodes.push((p, t));
        tn.push(q);
        if k < n {
            tm.push(at(angle * (k as f64 + 0.5) / n as f64).2);
        }
    }
    (nodes, tn, tm)
}

/// Props of a beam from resultant stiffnesses (shear = EA, torsion = EI unless given).
pub fn props(ea: f64, ei: f64, rho_a: f64) -> SectionProps {
    SectionProps {
        ea,
        ga: [ea, ea],
        git: ei,
        ei: [ei, ei],
        rho_a,
        rho_i: [2.0 * rho_a * 1e-3, rho_a * 1e-3, rho_a * 1e-3],
    }
}

/// Clamps node `n` of beam `b`: position and rotation (SR) or position and
/// tangent (TF). `clamp_tangent` additionally fixes the SR tangent DoFs.
pub fn clamp(sys: &BeamSystem, node: NodeRef, clamp_tangent: bool) -> Vec<Prescribed> {
    let nd = sys.beam(node.beam).nodes[node.node];
    let mut out = Vec::new();
    let zero = TimeFunction::constant(0.0);
    for c in 0..3 {
        out.push(Prescribed::Value {
            dof: nd.pos + c,
            base: sys.x0()[nd.pos + c],
            f: zero.clone(),
        });
    }
    match nd.rot {
        Some((_, slot)) => {
            for c in 0..3 {
                out.push(Prescribed::Rotation {
                    slot,
                    comp: c,
                    f: zero.clone(),
                });
            }
            if clamp_tangent {
                for c in 0..3 {
                    out.push(Prescribed::Value {
                        dof: nd.tan + c,
                        base: sys.x0()[nd.tan + c],
                        f: zero.clone(),
                    });
                }
            }
        }
        None => {
            for c in 0..3 {
                out.push(Prescribed::Value {
                    dof: nd.tan + c,
                    base: sys.x0()[nd.tan + c],
                    f: zero.clone(),
                });
            }
        }
    }
    out
}

/// A straight cantilever along x of length `l`, clamped at x = 0.
pub fn cantilever(
    element: ElementType,
    n: usize,
    l: f64,
    p: SectionProps,
) -> Result<BeamSystem, BeamError> {
    let spec = BeamSpec {
        name: "cantilever".into(),
        element,
        props: p,
        nodes: line_nodes([0.0; 3], [l, 0.0, 0.0], n),
        triads: None,
    };
    let mut sys = BeamSystem::new(&[spec], &[])?;
    let c = Conditions {
        prescribed: clamp(&sys, NodeRef { beam: 0, node: 0 }, false),
        ..Default::default()
    };
    sys.set_conditions(c);
    Ok(sys)
}

/// The tip node of a single-beam system.
pub fn tip(sys: &BeamSystem) -> NodeRef {
    NodeRef {
        beam: 0,
        node: sys.beam(0).nodes.len() - 1,
    }
}
