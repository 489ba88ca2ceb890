//! The coupling model: on which lines of a beam the penalty integral is
//! taken. `model line;` (the default) integrates on the centreline;
//! `model crossSection;` on `sectionPoints` lines around the perimeter of
//! the circular cross-section (and, with `sectionCentreWeight w > 0`, on
//! the centreline too), so that the beam's radius enters the coupling.
//!
//! The algorithm, per beam element with centreline r(eta) and radius R:
//!
//! 1. A cross-section frame (e2, e3) at eta: e2 is the unit projection of a
//!    reference axis onto the plane normal to t = r'/|r'|, e3 = t x e2. The
//!    reference axis is the global axis least aligned with the element's
//!    chord, so the projection never degenerates on an element (t turns by
//!    less than 35 degrees within one). For a circular section the frame's
//!    twist does not move the circle, only the points on it, so the TF and
//!    SR elements use the same geometric frame.
//! 2. Perimeter line k (phi_k = 2 pi k / n): the offset r + a_k with
//!    a_k = R (cos phi_k e2 + sin phi_k e3), written as a Hermite element
//!    with the offset's nodal positions and tangents (da/deta by a central
//!    difference in eta). For a straight element this is exact (a parallel
//!    line); for a curved one it is the Hermite interpolant of the offset.
//! 3. Each line is a curve like the centreline: the existing search,
//!    segmentation at cell faces and Gauss-point projection find its cells,
//!    so a perimeter point may lie in a different cell than its centreline
//!    point.
//! 4. Weights: a Gauss point at eta of line k with parameter weight w gets
//!    w |r'(eta)| f_k, with the *centreline's* Jacobian and f_k = (1 - w_c)
//!    / n on the perimeter (w_c on the centreline). The f_k sum to one, so
//!    per unit centreline length the weights sum to the line model's:
//!    eps keeps its meaning (force per unit length per unit velocity).
//! 5. The beam velocity at a perimeter point is the centreline velocity of
//!    its section, sum_j H_j(eta) v_j (the line model's shape functions at
//!    the same eta): the section translates with the centreline; the
//!    velocity of the section's rotation, omega x a, is not included. That
//!    is exact for beams at rest and translating beams, and misses a
//!    relative O(R / distance to the rotation axis) for rotating ones.
//!    Because the point position's dependence on the tangent DoFs is not
//!    linearised either (nor the moment of the perimeter forces about the
//!    centreline), only beamToFluid accepts `crossSection`.
//!
//! Invariant: for every centreline element the fractions of its lines sum
//! to one.

use nalgebra::Vector3;
use serde::Deserialize;

use super::config::Algorithm;
use crate::beam::hermite::HermiteElement;

/// Where the velocity constraint is imposed.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "camelCase")]
pub enum CouplingModel {
    /// On the centreline (consistent while the mesh size is about the
    /// beam's diameter or larger).
    #[default]
    Line,
    /// On the perimeter of the circular cross-section.
    CrossSection,
}

/// The model and its integration lines.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectionParams {
    pub model: CouplingModel,
    /// crossSection: lines around the perimeter, at least 3. Default 8.
    pub points: usize,
    /// crossSection: share of the weight on the centreline, in [0, 1).
    /// Default 0.
    pub centre_weight: f64,
}

impl Default for SectionParams {
    fn default() -> Self {
        SectionParams {
            model: CouplingModel::Line,
            points: 8,
            centre_weight: 0.0,
        }
    }
}

/// The curves a coupling integrates on: line `k` is `curves[k]`, it belongs
/// to centreline element `element[k]` and carries the share `fraction[k]`
/// of that element's weight.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SectionLines {
    pub curves: Vec<HermiteElement>,
    pub element: Vec<usize>,
    pub fraction: Vec<f64>,
}

impl SectionLines {
    /// The line model: every centreline element once, with fraction 1.
    pub fn line(centre: &[HermiteElement]) -> SectionLines {
        SectionLines {
            curves: centre.to_vec(),
            element: (0..centre.len()).collect(),
            fraction: vec![1.0; centre.len()],
        }
    }

    /// The lines of `params.model` for centreline elements `centre` with
    /// `radius(e)` the cross-section radius of element e (the line model
    /// ignores it). Lines are ordered element by element.
    pub fn new(
        centre: &[HermiteElement],
        radius: impl Fn(usize) -> f64,
        params: &SectionParams,
    ) -> SectionLines {
        if params.model == CouplingModel::Line {
            return SectionLines::line(centre);
        }
        let n = params.points.max(1);
        let wc = params.centre_weight;
        let mut out = SectionLines::default();
        for (e, c) in centre.iter().enumerate() {
            if wc > 0.0 {
                out.curves.push(*c);
                out.element.push(e);
                out.fraction.push(wc);
            }
            let reference = reference_axis(c);
            for k in 0..n {
                let phi = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                out.curves.push(offset_curve(c, radius(e), phi, reference));
                out.element.push(e);
                out.fraction.push((1.0 - wc) / n as f64);
            }
        }
        out
    }

    pub fn len(&self) -> usize {
        self.curves.len()
    }

    pub fn is_empty(&self) -> bool {
        self.curves.is_empty()
    }

    /// The arc-length weight of a Gauss point of line `k` at `eta` with
    /// parameter weight `w`: w |r'(eta)| fraction, with the centreline's
    /// Jacobian (step 4 of the module doc).
    #[inline]
    pub fn arc_weight(&self, centre: &[HermiteElement], k: usize, eta: f64, w: f64) -> f64 {
        w * centre[self.element[k]].dr(eta).norm() * self.fraction[k]
    }
}

/// The set-up warning of a coupling model outside the mesh sizes it is
/// consistent for. `cell_sizes` are the sizes (smallest bounding-box
/// extent) of the cells the beam couples to; their median h is compared
/// with the diameter d = 2 `radius`:
/// - line with h < d: the line holds a tube of about the mesh size at
///   rest, not the beam, and refining the mesh thins the beam;
/// - crossSection with h > d: the perimeter points of a section lie in one
///   or two cells, whose whole Q1 field they pin: the beam is as thick as
///   the cells (on the cylinder box +161 % drag at h = d, +336 % at 2d).
/// None when the radius is unknown (0) or the model fits the mesh.
pub fn resolution_warning(
    beam: &str,
    model: CouplingModel,
    algorithm: Algorithm,
    radius: f64,
    cell_sizes: impl IntoIterator<Item = f64>,
) -> Option<String> {
    if !(radius > 0.0) {
        return None;
    }
    let mut h: Vec<f64> = cell_sizes.into_iter().filter(|x| x.is_finite()).collect();
    if h.is_empty() {
        return None;
    }
    h.sort_by(f64::total_cmp);
    let median = h[h.len() / 2];
    let d = 2.0 * radius;
    let remedy = if algorithm == Algorithm::BeamToFluid {
        "use `coupling { model crossSection; }`".to_string()
    } else {
        format!(
            "`model crossSection`, which imposes it on the beam's surface, is available for \
             beamToFluid only, not yet for {}",
            algorithm.keyword()
        )
    };
    match model {
        CouplingModel::Line => (median < d).then(|| {
            format!(
                "beam '{beam}': the fluid cells around it (h = {} m) are smaller than its diameter {} m: \
                 the line coupling model imposes the beam's velocity on a tube of about the cell size, \
                 not on the beam, so the result depends on the mesh; {remedy}",
                super::coupler::round_sig(median),
                super::coupler::round_sig(d)
            )
        }),
        CouplingModel::CrossSection => (median > d).then(|| {
            format!(
                "beam '{beam}': the fluid cells around it (h = {} m) are larger than its diameter {} m: \
                 the crossSection model's perimeter points pin the whole cells they lie in, so the beam \
                 acts as thick as the cells; `model line` is consistent for h at or above the diameter",
                super::coupler::round_sig(median),
                super::coupler::round_sig(d)
            )
        }),
    }
}

/// The global axis least aligned with the element's chord (its end tangent
/// when the chord vanishes).
fn reference_axis(c: &HermiteElement) -> Vector3<f64> {
    let chord = c.d2 - c.d1;
    let d = if chord.norm_squared() > 0.0 {
        chord
    } else {
        c.t1
    };
    let a = d.abs();
    if a.x <= a.y && a.x <= a.z {
        Vector3::x()
    } else if a.y <= a.z {
        Vector3::y()
    } else {
        Vector3::z()
    }
}

/// The cross-section frame (e2, e3) at eta (step 1 of the module doc).
pub fn section_frame(
    c: &HermiteElement,
    eta: f64,
    reference: Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let t = c.dr(eta).normalize();
    let e2 = (reference - t * reference.dot(&t)).normalize();
    (e2, t.cross(&e2))
}

/// The perimeter line at angle `phi` on radius `radius` as a Hermite
/// element (step 2 of the module doc).
fn offset_curve(
    c: &HermiteElement,
    radius: f64,
    phi: f64,
    reference: Vector3<f64>,
) -> HermiteElement {
    let (cp, sp) = (phi.cos(), phi.sin());
    let a = |eta: f64| {
        let (e2, e3) = section_frame(c, eta, reference);
        (e2 * cp + e3 * sp) * radius
    };
    let h = 1e-5;
    let da = |eta: f64| (a(eta + h) - a(eta - h)) / (2.0 * h);
    let s = 2.0 / c.length;
    HermiteElement {
        d1: c.d1 + a(-1.0),
        t1: c.t1 + da(-1.0) * s,
        d2: c.d2 + a(1.0),
        t2: c.t2 + da(1.0) * s,
        length: c.length,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(points: usize, centre_weight: f64) -> SectionParams {
        SectionParams {
            model: CouplingModel::CrossSection,
            points,
            centre_weight,
        }
    }

    #[test]
    fn straight_elements_give_parallel_lines_on_the_circle() {
        let c = HermiteElement::straight(Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.4, 0.9, 0.5));
        let l = SectionLines::new(&[c], |_| 0.02, &params(6, 0.0));
        assert_eq!((l.len(), l.element.as_slice()), (6, &[0usize; 6][..]));
        let t = (c.d2 - c.d1).normalize();
        let mut centroid = Vector3::zeros();
        for k in &l.curves {
            for eta in [-1.0, -0.3, 0.4, 1.0] {
                let off = k.r(eta) - c.r(eta);
                assert!((off.norm() - 0.02).abs() < 1e-12, "{}", off.norm());
                assert!(off.dot(&t).abs() < 1e-12);
                assert!((k.dr(eta) - c.dr(eta)).norm() < 1e-12);
            }
            centroid += k.r(0.0) - c.r(0.0);
        }
        assert!(centroid.norm() < 1e-12, "points centred on the axis");
        assert!((l.fraction.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn curved_offsets_stay_on_the_circle_and_fractions_sum_to_one() {
        // A quarter circle of radius 1 in 2 elements.
        let q = std::f64::consts::FRAC_PI_4;
        let pt = |a: f64| Vector3::new(a.cos(), a.sin(), 0.0);
        let tg = |a: f64| Vector3::new(-a.sin(), a.cos(), 0.0);
        let el = |a: f64, b: f64| HermiteElement {
            d1: pt(a),
            t1: tg(a),
            d2: pt(b),
            t2: tg(b),
            length: b - a,
        };
        let centre = [el(0.0, q), el(q, 2.0 * q)];
        let l = SectionLines::new(&centre, |_| 0.05, &params(8, 0.2));
        assert_eq!(l.len(), 18);
        for e in 0..2 {
            let f: f64 = (0..l.len())
                .filter(|&k| l.element[k] == e)
                .map(|k| l.fraction[k])
                .sum();
            assert!((f - 1.0).abs() < 1e-15);
        }
        for (k, curve) in l.curves.iter().enumerate() {
            let c = &centre[l.element[k]];
            for eta in [-1.0, -0.5, 0.0, 0.7, 1.0] {
                let off = curve.r(eta) - c.r(eta);
                let want = if l.fraction[k] == 0.2 { 0.0 } else { 0.05 };
                // The Hermite interpolant of the offset: exact at the nodes.
                assert!((off.norm() - want).abs() < 2e-4, "{}", off.norm());
                assert!(off.dot(&c.dr(eta).normalize()).abs() < 2e-4);
            }
        }
    }

    #[test]
    fn models_outside_their_mesh_range_warn() {
        let b2f = Algorithm::BeamToFluid;
        let w = resolution_warning("post", CouplingModel::Line, b2f, 0.05, [0.025, 0.03, 0.2])
            .expect("h = 0.03 < d = 0.1");
        assert!(
            w.contains("beam 'post'") && w.contains("crossSection") && w.contains("0.03"),
            "{w}"
        );
        assert!(resolution_warning("post", CouplingModel::Line, b2f, 0.05, [0.1, 0.2]).is_none());
        let xs = CouplingModel::CrossSection;
        assert!(resolution_warning("post", xs, b2f, 0.05, [0.01]).is_none());
        let w = resolution_warning("post", xs, b2f, 0.05, [0.2]).expect("h = 0.2 > d = 0.1");
        assert!(
            w.contains("larger than its diameter") && w.contains("model line"),
            "{w}"
        );
        assert!(resolution_warning("post", CouplingModel::Line, b2f, 0.0, [0.01]).is_none());
        let w = resolution_warning(
            "f",
            CouplingModel::Line,
            Algorithm::FluidToBeam,
            0.05,
            [0.01],
        )
        .unwrap();
        assert!(
            w.contains("beamToFluid only, not yet for fluidToBeam"),
            "{w}"
        );
    }

    #[test]
    fn the_line_model_is_the_centreline() {
        let c = HermiteElement::straight(Vector3::zeros(), Vector3::x());
        let l = SectionLines::new(&[c, c], |_| 0.1, &SectionParams::default());
        assert_eq!(l, SectionLines::line(&[c, c]));
        assert_eq!(l.arc_weight(&[c, c], 1, 0.3, 0.5), 0.5 * 0.5);
    }
}
