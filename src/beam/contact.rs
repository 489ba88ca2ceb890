//! Beam-to-beam penalty contact between circular cross-sections,
//! point-to-point (Wriggers & Zavarise 1997): for every pair of elements of
//! different contact bodies whose bounding boxes overlap, the closest points
//! of the two Hermite centrelines r1(xi), r2(eta) are found by Newton
//! (d . r1' = 0, d . r2' = 0 with d = r1 - r2), the gap is
//! g = |d| - (R1 + R2), and a penetrating pair (g < 0) stores the energy
//! eps_c / 2 g^2, i.e. a force eps_c (-g) along n = d / |d|.
//!
//! Invariants: the force and tangent are the exact gradient and Hessian of
//! that energy (the closest-point parameters depend on the DoFs through the
//! implicit function theorem), checked against finite differences; equal
//! and opposite forces through the same line, so linear and angular
//! momentum are untouched; a contact point on a node (the parameter at an
//! element end on both neighbours) is counted once.
//!
//! Point-to-point contact is the formulation for beams that cross at an
//! angle. For (nearly) parallel beams, where that closest-point problem is
//! singular, [`Formulation::GaussPointToSegment`] is line contact: every
//! Gauss point xi_g of the slave element (the one of the lower body) is
//! projected onto the master centreline (d . r2'(eta) = 0, xi fixed), and
//! the energy is eps_l / 2 sum_g w_g |r1'_0(xi_g)| <-g_g>^2 (eps_l per unit
//! length; a Gauss point keeps only its closest master element).
//!
//! A free beam end touching another beam's side (the closest points lie
//! beyond the end, so no pair owns them) is an end point contact in
//! point-to-point mode: the end point (xi = +-1 fixed) is projected onto
//! the other element, like a Gauss point with weight one. It takes over
//! continuously when a crossing slides off an end, so a fibre can leave a
//! post's tip. Not handled: self-contact, and a blend of the two
//! formulations by angle (each scene picks one).

// `!(x > 0.0)` on purpose: NaN must take the rejecting branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{Matrix2, SMatrix, SVector, Vector2, Vector3};

use super::external::External;
use super::hermite::HermiteElement;

/// What contact reads of the beams, implemented by
/// [`super::BeamSystem`]: contact sits below the system, which owns a
/// contact model and asks it for forces.
pub trait ContactBeams {
    /// The state the current element geometry is read from.
    type State;
    fn n_beams(&self) -> usize;
    /// The elements of beam `b`, consecutive.
    fn beam_elements(&self, b: usize) -> std::ops::Range<usize>;
    /// The beam element `e` belongs to.
    fn element_beam(&self, e: usize) -> usize;
    /// The stress-free centreline of element `e`.
    fn element_reference(&self, e: usize) -> &HermiteElement;
    /// The centreline of element `e` in state `st`.
    fn element_hermite(&self, e: usize, st: &Self::State) -> HermiteElement;
    /// The 12 centreline DoFs (d1, t1, d2, t2) of element `e`.
    fn element_centreline_dofs(&self, e: usize) -> [usize; 12];
}

/// Which contact formulation a system uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Formulation {
    /// One force per crossing (penalty in N/m). Default.
    #[default]
    PointToPoint,
    /// Line contact on the slave's Gauss points (penalty in N/m^2), with
    /// this many Gauss points per element.
    GaussPointToSegment { gauss_points: usize },
}

/// Contact parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactParams {
    /// Penalty eps_c: force per unit penetration of one contact point
    /// (N/m, point-to-point) or force per unit length and penetration
    /// (N/m^2, Gauss-point-to-segment). No default: it sets the
    /// penetration, ~ force / eps_c.
    pub penalty: f64,
    pub formulation: Formulation,
}

impl ContactParams {
    pub fn point_to_point(penalty: f64) -> Self {
        ContactParams {
            penalty,
            formulation: Formulation::PointToPoint,
        }
    }
    pub fn gauss_point_to_segment(penalty: f64, gauss_points: usize) -> Self {
        ContactParams {
            penalty,
            formulation: Formulation::GaussPointToSegment { gauss_points },
        }
    }
}

/// The contact model of a beam system: which beams take part, as which
/// body, with which radius. Built by [`BeamContact::new`], which also
/// finds the free beam ends once (they follow from the topology alone).
#[derive(Clone, Debug)]
pub struct BeamContact {
    pub params: ContactParams,
    /// Per system beam: the contact body it belongs to (`None`: no
    /// contact). Beams of one body (the segments of a polyline) do not
    /// touch each other: self-contact is not modelled.
    body: Vec<Option<usize>>,
    /// Per system beam: radius of the circular cross-section (m).
    radius: Vec<f64>,
    /// Per system beam: whether its start and end are free ends.
    free_ends: Vec<[bool; 2]>,
}

/// How the closest-point problem of an element pair ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// A minimum with both parameters in [-1, 1] (up to round-off).
    Inside { xi: f64, eta: f64 },
    /// The minimum lies beyond an element end (another pair owns it).
    Outside,
    /// The centrelines are (nearly) parallel: no isolated closest point.
    Parallel,
    /// Newton did not converge.
    Failed,
}

/// Parameter slack at the element ends: a node point must be found by both
/// neighbouring element pairs (the duplicate is dropped).
const END_SLACK: f64 = 1e-9;
/// |r1' x r2'|^2 / (|r1'|^2 |r2'|^2) below this: parallel (angle < ~0.06 deg).
const PARALLEL_SIN2: f64 = 1e-6;

/// Closest points of two Hermite centrelines (element parameters), Newton
/// on grad |d|^2 / 2 = 0 from the closest points of the two chords.
pub fn closest_points(h1: &HermiteElement, h2: &HermiteElement) -> Projection {
    let (mut xi, mut eta) = chord_guess(h1, h2);
    for _ in 0..30 {
        let d = h1.r(xi) - h2.r(eta);
        let (a1, a2) = (h1.dr(xi), h2.dr(eta));
        let grad = Vector2::new(d.dot(&a1), -d.dot(&a2));
        let hess = hessian(h1, h2, xi, eta, &d);
        let det = hess.determinant();
        let cross2 = a1.cross(&a2).norm_squared();
        if cross2 <= PARALLEL_SIN2 * a1.norm_squared() * a2.norm_squared() {
            return Projection::Parallel;
        }
        if !(det > 0.0) {
            return Projection::Failed;
        }
        let step = hess.try_inverse().map(|hi| hi * grad);
        let Some(step) = step else {
            return Projection::Failed;
        };
        xi -= step[0];
        eta -= step[1];
        if xi.abs() > 3.0 || eta.abs() > 3.0 {
            return Projection::Outside;
        }
        if step.amax() < 1e-13 {
            let d = h1.r(xi) - h2.r(eta);
            let hess = hessian(h1, h2, xi, eta, &d);
            if !(hess[(0, 0)] > 0.0 && hess.determinant() > 0.0) {
                return Projection::Failed;
            }
            let inside = |s: f64| s.abs() <= 1.0 + END_SLACK;
            return if inside(xi) && inside(eta) {
                Projection::Inside { xi, eta }
            } else {
                Projection::Outside
            };
        }
    }
    Projection::Failed
}

/// Closest point eta on `h2` to the point `p` (Newton on d . r2' = 0 from
/// the chord projection); `None` outside [-1, 1] or without convergence.
pub fn project_point(p: &Vector3<f64>, h2: &HermiteElement) -> Option<f64> {
    let u = h2.d2 - h2.d1;
    let mut eta = (2.0 * (p - h2.d1).dot(&u) / u.norm_squared() - 1.0).clamp(-1.0, 1.0);
    for _ in 0..30 {
        let d = p - h2.r(eta);
        let a2 = h2.dr(eta);
        let h22 = a2.dot(&a2) - d.dot(&h2.ddr(eta));
        if !(h22 > 0.0) {
            return None;
        }
        let step = -d.dot(&a2) / h22;
        eta -= step;
        if eta.abs() > 3.0 {
            return None;
        }
        if step.abs() < 1e-13 {
            return (eta.abs() <= 1.0 + END_SLACK).then_some(eta);
        }
    }
    None
}

/// Hessian of |d|^2 / 2 with respect to (xi, eta).
fn hessian(
    h1: &HermiteElement,
    h2: &HermiteElement,
    xi: f64,
    eta: f64,
    d: &Vector3<f64>,
) -> Matrix2<f64> {
    let (a1, a2) = (h1.dr(xi), h2.dr(eta));
    Matrix2::new(
        a1.dot(&a1) + d.dot(&h1.ddr(xi)),
        -a1.dot(&a2),
        -a1.dot(&a2),
        a2.dot(&a2) - d.dot(&h2.ddr(eta)),
    )
}

/// Closest points of the chords d1-d2 of both elements, as (xi, eta).
fn chord_guess(h1: &HermiteElement, h2: &HermiteElement) -> (f64, f64) {
    let (u, v, w) = (h1.d2 - h1.d1, h2.d2 - h2.d1, h1.d1 - h2.d1);
    let (a, b, c, d, e) = (u.dot(&u), u.dot(&v), v.dot(&v), u.dot(&w), v.dot(&w));
    let den = a * c - b * b;
    let mut s = if den > 1e-12 * a * c {
        ((b * e - c * d) / den).clamp(0.0, 1.0)
    } else {
        0.5
    };
    let t = ((b * s + e) / c).clamp(0.0, 1.0);
    s = ((b * t - d) / a).clamp(0.0, 1.0);
    (2.0 * s - 1.0, 2.0 * t - 1.0)
}

type V24 = SVector<f64, 24>;
type M24 = SMatrix<f64, 24, 24>;

/// One penetrating contact point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPoint {
    /// The two elements (system element indices).
    pub elements: [usize; 2],
    pub xi: f64,
    pub eta: f64,
    /// Contact points on the two centrelines.
    pub r1: [f64; 3],
    pub r2: [f64; 3],
    /// Gap |r1 - r2| - (R1 + R2) (< 0: penetration).
    pub gap: f64,
    /// Contact force magnitude (N): eps_c (-gap), times the Gauss weight
    /// for line contact.
    pub force: f64,
}

/// Energy, force and tangent of one element pair on its 24 centreline DoFs.
pub struct PairTerms {
    pub point: ContactPoint,
    pub energy: f64,
    /// Force on the DoFs (external-force sign: pushes the beams apart).
    pub force: V24,
    /// d force / d q.
    pub stiffness: M24,
}

/// The point-to-point contact terms of two elements with radii sum
/// `radii`; `None` when they do not penetrate (or have no isolated closest
/// point).
pub fn pair_terms(
    h1: &HermiteElement,
    h2: &HermiteElement,
    radii: f64,
    penalty: f64,
    elements: [usize; 2],
) -> Option<PairTerms> {
    let Projection::Inside { xi, eta } = closest_points(h1, h2) else {
        return None;
    };
    point_terms(h1, h2, (xi, eta), true, radii, penalty, elements)
}

/// The Gauss-point-to-segment terms of the slave point xi of `h1` (weight
/// `w` = Gauss weight times reference |r1'|) against `h2`.
pub fn gauss_point_terms(
    h1: &HermiteElement,
    h2: &HermiteElement,
    xi: f64,
    w: f64,
    radii: f64,
    penalty: f64,
    elements: [usize; 2],
) -> Option<PairTerms> {
    let eta = project_point(&h1.r(xi), h2)?;
    point_terms(h1, h2, (xi, eta), false, radii, penalty * w, elements)
}

/// Energy eps/2 g^2, force and tangent at the parameters (xi, eta): both
/// closest-point parameters when `both`, else xi fixed and eta the
/// projection.
fn point_terms(
    h1: &HermiteElement,
    h2: &HermiteElement,
    (xi, eta): (f64, f64),
    both: bool,
    radii: f64,
    penalty: f64,
    elements: [usize; 2],
) -> Option<PairTerms> {
    let (r1, r2) = (h1.r(xi), h2.r(eta));
    let d = r1 - r2;
    let dist = d.norm();
    let gap = dist - radii;
    if !(gap < 0.0) || dist == 0.0 {
        return None;
    }
    let n = d / dist;
    // d = A q with A = [H1(xi), -H2(eta)] (3 x 24).
    let (w1, w2) = (h1.weights(xi), h2.weights(eta));
    let (w1d, w2d) = (h1.weights_d1(xi), h2.weights_d1(eta));
    let mut a = SMatrix::<f64, 3, 24>::zeros();
    for k in 0..4 {
        for c in 0..3 {
            a[(c, 3 * k + c)] = w1[k];
            a[(c, 12 + 3 * k + c)] = -w2[k];
        }
    }
    // Mixed derivatives of |d|^2/2: B = d/dq of (d.r1', -d.r2') (2 x 24).
    let (a1, a2) = (h1.dr(xi), h2.dr(eta));
    let mut b = SMatrix::<f64, 2, 24>::zeros();
    let a1ta = a1.transpose() * a;
    let a2ta = a2.transpose() * a;
    for j in 0..24 {
        b[(0, j)] = a1ta[j];
        b[(1, j)] = -a2ta[j];
    }
    for k in 0..4 {
        for c in 0..3 {
            b[(0, 3 * k + c)] += d[c] * w1d[k];
            b[(1, 12 + 3 * k + c)] -= d[c] * w2d[k];
        }
    }
    let hs = hessian(h1, h2, xi, eta, &d);
    // B^T H^-1 B over the implicit parameters only.
    let implicit: M24 = if both {
        b.transpose() * hs.try_inverse()? * b
    } else {
        let b2 = b.row(1).transpose();
        b2 * b2.transpose() / hs[(1, 1)]
    };
    let grad_g: V24 = a.transpose() * n;
    // Hessian of |d|: (A^T (I - n n^T) A - B^T H^-1 B) / |d|.
    let p = nalgebra::Matrix3::identity() - n * n.transpose();
    let hess_g: M24 = (a.transpose() * p * a - implicit) / dist;
    let force = grad_g * (penalty * -gap);
    let stiffness = -(grad_g * grad_g.transpose() + hess_g * gap) * penalty;
    Some(PairTerms {
        point: ContactPoint {
            elements,
            xi,
            eta,
            r1: r1.into(),
            r2: r2.into(),
            gap,
            force: penalty * -gap,
        },
        energy: 0.5 * penalty * gap * gap,
        force,
        stiffness,
    })
}

/// Bounding box of an element's centreline (the convex hull of its Bezier
/// control points contains the cubic) grown by `grow`.
fn element_box(h: &HermiteElement, grow: f64) -> ([f64; 3], [f64; 3]) {
    let s = h.length / 3.0;
    let pts = [h.d1, h.d1 + h.t1 * s, h.d2 - h.t2 * s, h.d2];
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in pts {
        for c in 0..3 {
            lo[c] = lo[c].min(p[c] - grow);
            hi[c] = hi[c].max(p[c] + grow);
        }
    }
    (lo, hi)
}

/// Per system beam: whether its start and end are free ends, i.e. not
/// shared with another beam of the same contact body (a polyline's inner
/// corners are not ends). Reference positions decide, so the answer is
/// the same for every state.
fn free_ends<S: ContactBeams + ?Sized>(sys: &S, body: &[Option<usize>]) -> Vec<[bool; 2]> {
    let ends = |b: usize| {
        let r = sys.beam_elements(b);
        [
            sys.element_reference(r.start).d1,
            sys.element_reference(r.end - 1).d2,
        ]
    };
    // The beams of each body: an end is compared with its own body's
    // beams only (a suspension of N fibres, N bodies, is then linear in N).
    let mut members: std::collections::HashMap<usize, Vec<usize>> = Default::default();
    for (b, id) in body.iter().enumerate() {
        if let Some(id) = id {
            members.entry(*id).or_default().push(b);
        }
    }
    (0..sys.n_beams())
        .map(|b| {
            let [p0, p1] = ends(b);
            let tol = 1e-9 * (p1 - p0).norm().max(f64::MIN_POSITIVE);
            let same = body[b].and_then(|id| members.get(&id)).map_or(&[][..], |v| v.as_slice());
            let shared = |p: Vector3<f64>| {
                same.iter().any(|&o| o != b && ends(o).iter().any(|q| (q - p).norm() <= tol))
            };
            [!shared(p0), !shared(p1)]
        })
        .collect()
}

impl BeamContact {
    /// The contact model of `sys` with per-beam `body` and `radius` (one
    /// entry per system beam).
    pub fn new<S: ContactBeams + ?Sized>(
        sys: &S,
        params: ContactParams,
        body: Vec<Option<usize>>,
        radius: Vec<f64>,
    ) -> Self {
        let free_ends = free_ends(sys, &body);
        BeamContact {
            params,
            body,
            radius,
            free_ends,
        }
    }

    /// Per system beam: the contact body (`None`: no contact).
    pub fn body(&self) -> &[Option<usize>] {
        &self.body
    }

    /// Per system beam: the cross-section radius (m).
    pub fn radius(&self) -> &[f64] {
        &self.radius
    }

    /// Element pairs of different bodies whose grown boxes overlap, without
    /// pairs that share DoFs (joined elements), sorted. The boxes are
    /// binned in a uniform grid of cells twice their mean largest edge; a
    /// pair is tested in the cells both boxes touch and kept only in the
    /// cell of the larger of their lower corners (one cell of their
    /// overlap), so each pair is found once and the search is linear in the
    /// number of elements for beams spread in space (a sweep along one axis
    /// is not: every box overlaps all others in x across a suspension).
    pub fn candidates<S: ContactBeams + ?Sized>(&self, sys: &S, st: &S::State) -> Vec<[usize; 2]> {
        let mut boxes: Vec<(usize, usize, [f64; 3], [f64; 3])> = Vec::new();
        for bi in 0..sys.n_beams() {
            let Some(body) = self.body[bi] else { continue };
            for e in sys.beam_elements(bi) {
                let (lo, hi) = element_box(&sys.element_hermite(e, st), self.radius[bi]);
                boxes.push((e, body, lo, hi));
            }
        }
        let finite = |b: &(usize, usize, [f64; 3], [f64; 3])| b.2.iter().chain(&b.3).all(|v| v.is_finite());
        if boxes.len() < 2 || !boxes.iter().all(finite) {
            return Self::candidates_sweep(sys, boxes);
        }
        let edge = |b: &(usize, usize, [f64; 3], [f64; 3])| (0..3).map(|c| b.3[c] - b.2[c]).fold(0.0, f64::max);
        let mean = boxes.iter().map(edge).sum::<f64>() / boxes.len() as f64;
        let mut origin = [f64::INFINITY; 3];
        let mut top = [f64::NEG_INFINITY; 3];
        for b in &boxes {
            for c in 0..3 {
                origin[c] = origin[c].min(b.2[c]);
                top[c] = top[c].max(b.3[c]);
            }
        }
        // At most 2^20 cells along an axis keeps keys exact.
        let span = (0..3).map(|c| top[c] - origin[c]).fold(0.0, f64::max);
        let cell = (2.0 * mean).max(span / 1048576.0).max(f64::MIN_POSITIVE);
        let key = |p: &[f64; 3]| -> [i64; 3] { std::array::from_fn(|c| ((p[c] - origin[c]) / cell).floor() as i64) };
        let mut grid: std::collections::HashMap<[i64; 3], Vec<u32>> = Default::default();
        for (k, b) in boxes.iter().enumerate() {
            let (a, z) = (key(&b.2), key(&b.3));
            for i in a[0]..=z[0] {
                for j in a[1]..=z[1] {
                    for l in a[2]..=z[2] {
                        grid.entry([i, j, l]).or_default().push(k as u32);
                    }
                }
            }
        }
        let mut out = Vec::new();
        for (cell_key, list) in &grid {
            for (n, &i) in list.iter().enumerate() {
                let (ei, bi, lo, hi) = boxes[i as usize];
                for &j in &list[n + 1..] {
                    let (ej, bj, lo2, hi2) = boxes[j as usize];
                    if bi == bj || (0..3).any(|c| lo2[c] > hi[c] || lo[c] > hi2[c]) {
                        continue;
                    }
                    let corner: [f64; 3] = std::array::from_fn(|c| lo[c].max(lo2[c]));
                    if key(&corner) != *cell_key {
                        continue;
                    }
                    let (da, db) = (sys.element_centreline_dofs(ei), sys.element_centreline_dofs(ej));
                    if da.iter().any(|d| db.contains(d)) {
                        continue;
                    }
                    out.push(if ei < ej { [ei, ej] } else { [ej, ei] });
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// The pairs of [`Self::candidates`] by a sweep along x: for boxes
    /// that are not all finite (every comparison with NaN fails, so such a
    /// box pairs as the sweep meets it) and trivial sets.
    fn candidates_sweep<S: ContactBeams + ?Sized>(
        sys: &S,
        mut boxes: Vec<(usize, usize, [f64; 3], [f64; 3])>,
    ) -> Vec<[usize; 2]> {
        boxes.sort_by(|a, b| a.2[0].total_cmp(&b.2[0]));
        let mut out = Vec::new();
        for i in 0..boxes.len() {
            let (ei, bi, lo, hi) = boxes[i];
            for &(ej, bj, lo2, hi2) in &boxes[i + 1..] {
                if lo2[0] > hi[0] {
                    break;
                }
                if bi == bj || (1..3).any(|c| lo2[c] > hi[c] || lo[c] > hi2[c]) {
                    continue;
                }
                let (da, db) = (
                    sys.element_centreline_dofs(ei),
                    sys.element_centreline_dofs(ej),
                );
                if da.iter().any(|d| db.contains(d)) {
                    continue;
                }
                out.push(if ei < ej { [ei, ej] } else { [ej, ei] });
            }
        }
        out.sort_unstable();
        out
    }

    /// All penetrating contact points of state `st`.
    pub fn evaluate<S: ContactBeams + ?Sized>(&self, sys: &S, st: &S::State) -> Vec<PairTerms> {
        match self.params.formulation {
            Formulation::PointToPoint => self.evaluate_point_to_point(sys, st),
            Formulation::GaussPointToSegment { gauss_points } => {
                self.evaluate_gpts(sys, st, gauss_points)
            }
        }
    }

    /// Line contact: every slave Gauss point with its closest master element.
    fn evaluate_gpts<S: ContactBeams + ?Sized>(&self, sys: &S, st: &S::State, n_gp: usize) -> Vec<PairTerms> {
        let beam_of = |e: usize| sys.element_beam(e);
        let (xs, ws) = crate::quadrature::gauss_legendre(n_gp);
        let mut best: std::collections::BTreeMap<(usize, usize), PairTerms> = Default::default();
        for [ea, eb] in self.candidates(sys, st) {
            // The slave is the element of the lower body.
            let (e1, e2) = if self.body[beam_of(ea)] <= self.body[beam_of(eb)] {
                (ea, eb)
            } else {
                (eb, ea)
            };
            let radii = self.radius[beam_of(e1)] + self.radius[beam_of(e2)];
            let (h1, h2) = (sys.element_hermite(e1, st), sys.element_hermite(e2, st));
            let h1_ref = sys.element_reference(e1);
            for (g, (xi, w)) in xs.iter().zip(&ws).enumerate() {
                let jw = w * h1_ref.dr(*xi).norm();
                let Some(t) =
                    gauss_point_terms(&h1, &h2, *xi, jw, radii, self.params.penalty, [e1, e2])
                else {
                    continue;
                };
                match best.get(&(e1, g)) {
                    Some(o) if o.point.gap <= t.point.gap => {}
                    _ => {
                        best.insert((e1, g), t);
                    }
                }
            }
        }
        best.into_values().collect()
    }

    /// The deepest end point contact of the pair: a free end of either
    /// element projected onto the other.
    fn end_terms<S: ContactBeams + ?Sized>(
        &self,
        sys: &S,
        (e1, h1): (usize, &HermiteElement),
        (e2, h2): (usize, &HermiteElement),
        radii: f64,
    ) -> Option<PairTerms> {
        let ends = |e: usize| {
            let b = sys.element_beam(e);
            let r = sys.beam_elements(b);
            let mut xs = Vec::new();
            if e == r.start && self.free_ends[b][0] {
                xs.push(-1.0);
            }
            if e == r.end - 1 && self.free_ends[b][1] {
                xs.push(1.0);
            }
            xs
        };
        let eps = self.params.penalty;
        let mut best: Option<PairTerms> = None;
        let mut keep = |t: Option<PairTerms>| {
            if let Some(t) = t {
                if best.as_ref().is_none_or(|b| t.point.gap < b.point.gap) {
                    best = Some(t);
                }
            }
        };
        for xi in ends(e1) {
            keep(gauss_point_terms(h1, h2, xi, 1.0, radii, eps, [e1, e2]));
        }
        for eta in ends(e2) {
            keep(gauss_point_terms(h2, h1, eta, 1.0, radii, eps, [e2, e1]));
        }
        best
    }

    /// Point-to-point: a point on a node is counted once.
    fn evaluate_point_to_point<S: ContactBeams + ?Sized>(&self, sys: &S, st: &S::State) -> Vec<PairTerms> {
        let beam_of = |e: usize| sys.element_beam(e);
        let mut out: Vec<PairTerms> = Vec::new();
        for [e1, e2] in self.candidates(sys, st) {
            let (b1, b2) = (beam_of(e1), beam_of(e2));
            let radii = self.radius[b1] + self.radius[b2];
            let (h1, h2) = (sys.element_hermite(e1, st), sys.element_hermite(e2, st));
            let Some(t) = pair_terms(&h1, &h2, radii, self.params.penalty, [e1, e2])
                .or_else(|| self.end_terms(sys, (e1, &h1), (e2, &h2), radii))
            else {
                continue;
            };
            let tol = 1e-7 * radii;
            let same = |p: &PairTerms| {
                let bodies = |e: usize| self.body[beam_of(e)];
                let close =
                    |a: [f64; 3], b: [f64; 3]| (Vector3::from(a) - Vector3::from(b)).norm() <= tol;
                bodies(p.point.elements[0]) == bodies(t.point.elements[0])
                    && bodies(p.point.elements[1]) == bodies(t.point.elements[1])
                    && close(p.point.r1, t.point.r1)
                    && close(p.point.r2, t.point.r2)
            };
            if !out.iter().any(same) {
                out.push(t);
            }
        }
        out
    }

    /// Adds the contact forces and their derivatives of state `st`.
    pub fn add_to<S: ContactBeams + ?Sized>(&self, sys: &S, st: &S::State, ext: &mut External) {
        for t in self.evaluate(sys, st) {
            let [e1, e2] = t.point.elements;
            let (d1, d2) = (
                sys.element_centreline_dofs(e1),
                sys.element_centreline_dofs(e2),
            );
            let dof = |i: usize| if i < 12 { d1[i] } else { d2[i - 12] };
            for i in 0..24 {
                ext.force[dof(i)] += t.force[i];
                for j in 0..24 {
                    let v = t.stiffness[(i, j)];
                    if v != 0.0 {
                        ext.d_force_d_x.push((dof(i), dof(j), v));
                    }
                }
            }
        }
    }

    /// Penalty energy of state `st` (sum of eps_c / 2 g^2, Gauss-weighted for line contact).
    pub fn energy<S: ContactBeams + ?Sized>(&self, sys: &S, st: &S::State) -> f64 {
        self.evaluate(sys, st).iter().map(|t| t.energy).sum()
    }

    /// The penetrating contact points of state `st`.
    pub fn points<S: ContactBeams + ?Sized>(&self, sys: &S, st: &S::State) -> Vec<ContactPoint> {
        self.evaluate(sys, st)
            .into_iter()
            .map(|t| t.point)
            .collect()
    }

    /// What a monitor row reports of the contact in state `st`.
    pub fn summary<S: ContactBeams + ?Sized>(&self, sys: &S, st: &S::State) -> ContactSummary {
        let pts = self.points(sys, st);
        ContactSummary {
            points: pts.len(),
            penetration: pts.iter().map(|p| -p.gap).fold(0.0, f64::max),
            force: pts.iter().fold(0.0, |s, p| s + p.force),
        }
    }
}

/// The contact columns of a monitor row, the same on both fluid paths
/// (`fbi/native/monitor.csv` and `fbi/openfoam/monitor.csv`), in the order of
/// [`ContactSummary::COLUMNS`]: the number of penetrating contact points,
/// the deepest penetration (m, 0 without contact; against the penalty's
/// expectation force / eps_c) and the sum of the contact forces (N).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactSummary {
    pub points: usize,
    pub penetration: f64,
    pub force: f64,
}

impl ContactSummary {
    pub const COLUMNS: [&'static str; 3] = ["contact_points", "contact_penetration", "contact_force"];

    /// The values in the order of [`ContactSummary::COLUMNS`].
    pub fn values(&self) -> [f64; 3] {
        [self.points as f64, self.penetration, self.force]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    /// Two curved elements crossing at an angle, penetrating.
    fn pair() -> (HermiteElement, HermiteElement) {
        let h1 = HermiteElement {
            d1: v(-1.0, 0.1, 0.0),
            t1: v(1.0, 0.2, 0.1).normalize(),
            d2: v(1.0, -0.1, 0.05),
            t2: v(1.0, -0.3, 0.0).normalize(),
            length: 2.0,
        };
        let h2 = HermiteElement {
            d1: v(0.2, -1.0, 0.15),
            t1: v(0.1, 1.0, -0.2).normalize(),
            d2: v(-0.1, 1.1, 0.1),
            t2: v(-0.2, 1.0, 0.1).normalize(),
            length: 2.1,
        };
        (h1, h2)
    }

    fn with(h1: &HermiteElement, h2: &HermiteElement, q: &V24) -> (HermiteElement, HermiteElement) {
        let g = |k: usize| Vector3::new(q[3 * k], q[3 * k + 1], q[3 * k + 2]);
        let mut a = *h1;
        let mut b = *h2;
        a.d1 += g(0);
        a.t1 += g(1);
        a.d2 += g(2);
        a.t2 += g(3);
        b.d1 += g(4);
        b.t1 += g(5);
        b.d2 += g(6);
        b.t2 += g(7);
        (a, b)
    }

    #[test]
    fn grid_candidates_are_the_sweep_candidates() {
        // 400 random fibres of 3 elements, dense enough for many overlaps.
        let v = serde_json::json!({
            "beams": { "f": {
                "element": "TF",
                "geometry": { "type": "suspension", "count": 400, "length": 0.2, "elements": 3,
                    "region": { "min": [0, 0, 0], "max": [1, 1, 1] }, "orientation": "random", "seed": 5 },
                "material": { "E": 1e5, "rho": 1.0 },
                "section": { "radius": 0.01 }
            }},
            "contact": { "penalty": 1e3 }
        });
        let cfg: crate::beam::BeamProperties = serde_json::from_value(v).unwrap();
        let m = crate::beam::BeamModel::from_config(&cfg).unwrap();
        let (sys, st) = (&m.system, m.system.state());
        let c = sys.contact().unwrap();
        let grid = c.candidates(sys, st);
        let mut boxes = Vec::new();
        for bi in 0..sys.n_beams() {
            for e in sys.beam_elements(bi) {
                let (lo, hi) = element_box(&ContactBeams::element_hermite(sys, e, st), c.radius[bi]);
                boxes.push((e, c.body[bi].unwrap(), lo, hi));
            }
        }
        let sweep = BeamContact::candidates_sweep(sys, boxes);
        assert!(grid.len() > 100, "{}", grid.len());
        assert_eq!(grid, sweep);
    }

    #[test]
    fn closest_point_is_stationary_and_inside() {
        let (h1, h2) = pair();
        let Projection::Inside { xi, eta } = closest_points(&h1, &h2) else {
            panic!("{:?}", closest_points(&h1, &h2));
        };
        let d = h1.r(xi) - h2.r(eta);
        assert!(d.dot(&h1.dr(xi)).abs() < 1e-12 && d.dot(&h2.dr(eta)).abs() < 1e-12);
        // A brute-force search finds no closer pair of points.
        let mut best = f64::INFINITY;
        for i in 0..=200 {
            for j in 0..=200 {
                let (s, t) = (-1.0 + i as f64 / 100.0, -1.0 + j as f64 / 100.0);
                best = best.min((h1.r(s) - h2.r(t)).norm());
            }
        }
        assert!(d.norm() <= best + 1e-12, "{} vs {best}", d.norm());
    }

    #[test]
    fn parallel_and_distant_pairs_are_classified() {
        let a = HermiteElement::straight(v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0));
        let b = HermiteElement::straight(v(0.0, 0.1, 0.0), v(1.0, 0.1, 0.0));
        assert_eq!(closest_points(&a, &b), Projection::Parallel);
        let c = HermiteElement::straight(v(3.0, -1.0, 0.1), v(3.0, 1.0, 0.1));
        assert_eq!(closest_points(&a, &c), Projection::Outside);
    }

    #[test]
    fn force_and_tangent_are_the_derivatives_of_the_energy() {
        let (h1, h2) = pair();
        let (eps, radii) = (1e3, 0.3);
        let t = pair_terms(&h1, &h2, radii, eps, [0, 1]).expect("penetrating");
        assert!(t.point.gap < -0.05, "{}", t.point.gap);
        let energy = |q: &V24| {
            let (a, b) = with(&h1, &h2, q);
            pair_terms(&a, &b, radii, eps, [0, 1]).map_or(0.0, |t| t.energy)
        };
        let force = |q: &V24| {
            let (a, b) = with(&h1, &h2, q);
            pair_terms(&a, &b, radii, eps, [0, 1]).map_or(V24::zeros(), |t| t.force)
        };
        let h = 1e-6;
        let (mut ef, mut kf) = (0.0f64, 0.0f64);
        for j in 0..24 {
            let mut qp = V24::zeros();
            qp[j] = h;
            let fd_e = (energy(&qp) - energy(&-qp)) / (2.0 * h);
            ef = ef.max((-fd_e - t.force[j]).abs());
            let fd_k = (force(&qp) - force(&-qp)) / (2.0 * h);
            for i in 0..24 {
                kf = kf.max((fd_k[i] - t.stiffness[(i, j)]).abs());
            }
        }
        let (fs, ks) = (t.force.amax(), t.stiffness.amax());
        println!("force err {ef:e} / {fs:e}, tangent err {kf:e} / {ks:e}");
        assert!(ef < 1e-7 * fs, "force vs -dE/dq: {ef:e}");
        assert!(kf < 1e-6 * ks, "tangent vs d force/dq: {kf:e}");
        // Line contact: one Gauss point (xi fixed) projected onto h2.
        let (xi, w) = (0.3, 0.7);
        let gp = gauss_point_terms(&h1, &h2, xi, w, 0.6, eps, [0, 1]).expect("penetrating");
        let force_g = |q: &V24| {
            let (a, b) = with(&h1, &h2, q);
            gauss_point_terms(&a, &b, xi, w, 0.6, eps, [0, 1]).map_or(V24::zeros(), |t| t.force)
        };
        let energy_g = |q: &V24| {
            let (a, b) = with(&h1, &h2, q);
            gauss_point_terms(&a, &b, xi, w, 0.6, eps, [0, 1]).map_or(0.0, |t| t.energy)
        };
        let (mut egf, mut kgf) = (0.0f64, 0.0f64);
        for j in 0..24 {
            let mut qp = V24::zeros();
            qp[j] = h;
            egf = egf.max(((energy_g(&qp) - energy_g(&-qp)) / (2.0 * h) + gp.force[j]).abs());
            let fd_k = (force_g(&qp) - force_g(&-qp)) / (2.0 * h);
            for i in 0..24 {
                kgf = kgf.max((fd_k[i] - gp.stiffness[(i, j)]).abs());
            }
        }
        println!(
            "GPTS: force err {egf:e} / {:e}, tangent err {kgf:e} / {:e}",
            gp.force.amax(),
            gp.stiffness.amax()
        );
        assert!(egf < 1e-7 * gp.force.amax() && kgf < 1e-6 * gp.stiffness.amax());
        // Equal and opposite: the position-DoF forces of the two elements cancel.
        for c in 0..3 {
            let s: f64 = [0, 2, 4, 6].iter().map(|k| t.force[3 * k + c]).sum();
            assert!(s.abs() < 1e-12 * fs, "{s}");
        }
    }
}
