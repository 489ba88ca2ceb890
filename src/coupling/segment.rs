//! Segmentation: cut every beam element at the faces of the hexes it
//! crosses, so that each piece [eta_a, eta_b] lies in one cell.
//!
//! Per element (independently, in parallel):
//!
//! 1. The element is sampled at the ends of pieces of equal eta no longer
//!    than [`SegmentParams::piece_length`] times the smallest candidate cell
//!    edge. For every candidate cell, the samples of the pieces whose Bezier
//!    box meets the cell box are projected into the cell (Newton on the
//!    trilinear map), giving xi(eta) and dxi/deta = J^-1 r'.
//! 2. For each of the 6 faces xi_k = s (s = +-1), g(eta) = s xi_k(eta) - 1
//!    is negative inside and positive outside. A sign change on a piece is a
//!    crossing, refined by Newton on the 4x4 system [x_hex(xi) - r(eta) = 0;
//!    xi_k = s] (with a bracketed fallback on g). A sample on the face
//!    (|g| <= `on_face_tol`) is a cut itself. A cubic Hermite model of g from
//!    the end values and slopes reveals a piece that leaves and re-enters
//!    between two samples (a curve tangent to, or grazing, a face); its
//!    extremum is evaluated and the piece split there. Crossings outside the
//!    face's own [-1, 1]^2 are not cuts of this cell.
//! 3. The cuts of all candidate cells, with -1 and 1, are sorted and merged
//!    within `eta_tol`. Each interval between consecutive cuts lies in one
//!    cell or on the boundary between several: the cells containing its
//!    midpoint (within `touch_tol`) are found; when several do, only those
//!    containing also the interval's ends and quarter points are kept (so a
//!    curve merely touching a face at the midpoint is not "shared"; if none
//!    contains all five, the one it lies deepest in). The lowest cell
//!    index owns the piece, the others are listed in
//!    [`Segment::shared_with`]. Neighbouring intervals with the same owner
//!    and sharing are merged. Intervals no cell contains are outside the
//!    mesh; their arc length is reported as uncovered.
//!
//! Invariant of the output: per element the segments are ascending, disjoint
//! and, with the uncovered intervals, tile [-1, 1] exactly (consecutive
//! segments share the very same f64 end point), so every piece of the beam
//! is counted once — this is what 4C's segment tracker achieves per pair;
//! here it holds by construction because the element is cut as a whole.
//!
//! For the finite-volume path (cell indicators, discontinuous across faces),
//! a segment with a non-empty `shared_with` lies on a face or an edge shared
//! by `1 + shared_with.len()` cells and its length and integrals are to be
//! split equally among `cell` and `shared_with`. The FEM path can ignore
//! `shared_with`: its shape functions are continuous across faces.

use nalgebra::Vector3;
use rayon::prelude::*;
use thiserror::Error;

use super::geometry::{arc_length, Curve};
use super::search::{curve_is_finite, pieces_for, CandidatePair};
use crate::mesh::locate::{Aabb, CellBins};
use crate::mesh::trilinear::{solve3, xi_max_norm, InverseParams, Trilinear};
use crate::mesh::HexMesh;

/// A piece [eta_a, eta_b] of one beam element inside one fluid cell.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    pub beam_element: usize,
    /// The cell that owns the piece (the lowest index among the cells it
    /// lies in).
    pub cell: usize,
    pub eta_a: f64,
    pub eta_b: f64,
    /// Other cells the piece lies in: non-empty only when it runs along a
    /// face or an edge shared with them, ascending. Empty vectors do not
    /// allocate.
    pub shared_with: Vec<usize>,
}

impl Segment {
    /// All cells the piece lies in (owner first).
    pub fn cells(&self) -> impl Iterator<Item = usize> + '_ {
        std::iter::once(self.cell).chain(self.shared_with.iter().copied())
    }

    /// The fraction of the piece each of [`cells`](Self::cells) gets in the
    /// finite-volume split: 1 / (1 + shared_with.len()).
    pub fn share(&self) -> f64 {
        1.0 / (1 + self.shared_with.len()) as f64
    }
}

/// Parameters of [`segment`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentParams {
    /// Sample spacing: the longest piece between samples, as a fraction of
    /// the smallest bounding-box edge among the element's candidate cells.
    /// Default 0.5.
    pub piece_length: f64,
    /// Cap on the samples per element. Default 4096.
    pub max_pieces: usize,
    /// |g| <= this (reference coordinates) counts as "on the face". Default 1e-9.
    pub on_face_tol: f64,
    /// A point is in (or touches) a cell when max |xi_i| <= 1 + this.
    /// Default 5e-9: below the default inside tolerance of the Gauss-point
    /// projection (1e-8), so the points of a piece accepted here project
    /// inside.
    pub touch_tol: f64,
    /// Cuts closer than this in eta are one cut. Default 1e-10.
    pub eta_tol: f64,
    /// Newton parameters of the point projections.
    pub inverse: InverseParams,
}

impl Default for SegmentParams {
    fn default() -> Self {
        SegmentParams {
            piece_length: 0.5,
            max_pieces: 4096,
            on_face_tol: 1e-9,
            touch_tol: 5e-9,
            eta_tol: 1e-10,
            inverse: InverseParams::default(),
        }
    }
}

#[derive(Debug, Error, PartialEq)]
pub enum SegmentError {
    #[error("candidate pair {index}: beam element {element} out of range ({n_elements} elements)")]
    ElementOutOfRange {
        index: usize,
        element: usize,
        n_elements: usize,
    },
    #[error("candidate pair {index}: cell {cell} out of range ({n_cells} cells)")]
    CellOutOfRange {
        index: usize,
        cell: usize,
        n_cells: usize,
    },
    #[error("beam element {element}: non-finite centreline position")]
    NonFiniteCurve { element: usize },
    #[error("the cell bins were built for {bins} cells, the mesh has {mesh}")]
    BinsMismatch { bins: usize, mesh: usize },
}

/// The segments of all beam elements.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Segmentation {
    /// All segments, grouped by element, ascending in eta within an element.
    pub segments: Vec<Segment>,
    /// Segments of element e are `segments[offsets[e]..offsets[e + 1]]`.
    pub offsets: Vec<usize>,
    /// Arc length (current configuration) of the part of each element that
    /// lies in no cell.
    pub uncovered_length: Vec<f64>,
}

impl Segmentation {
    pub fn of_element(&self, e: usize) -> &[Segment] {
        &self.segments[self.offsets[e]..self.offsets[e + 1]]
    }

    pub fn n_elements(&self) -> usize {
        self.uncovered_length.len()
    }

    pub fn total_uncovered_length(&self) -> f64 {
        self.uncovered_length.iter().sum()
    }

    /// 4C's `gauss_point_projection` without segmentation at cell faces:
    /// the `n`-point rule over each element's covered range (its first
    /// segment's start to its last's end), each point given to the cell of
    /// the segment it falls in, as one-point pseudo-segments [eta_i -
    /// w_i / 2, eta_i + w_i / 2] whose midpoint rule is that point and
    /// weight. Inexact where the fluid field has a kink inside the range
    /// (a cell face): the comparison with 4C's tests that use it.
    pub fn unsegmented(&self, n: usize) -> Segmentation {
        let rule = super::geometry::GaussRule::legendre(n);
        let mut segments = Vec::new();
        let mut offsets = vec![0];
        for e in 0..self.n_elements() {
            let segs = self.of_element(e);
            if let (Some(first), Some(last)) = (segs.first(), segs.last()) {
                for (eta, w) in rule.on(first.eta_a, last.eta_b) {
                    let owner = segs
                        .iter()
                        .find(|s| eta >= s.eta_a && eta <= s.eta_b)
                        .unwrap_or(if eta < first.eta_a { first } else { last });
                    segments.push(Segment {
                        beam_element: owner.beam_element,
                        cell: owner.cell,
                        eta_a: eta - 0.5 * w,
                        eta_b: eta + 0.5 * w,
                        shared_with: owner.shared_with.clone(),
                    });
                }
            }
            offsets.push(segments.len());
        }
        Segmentation {
            segments,
            offsets,
            uncovered_length: self.uncovered_length.clone(),
        }
    }
}

/// Reusable buffers of [`segment_element`].
#[derive(Clone, Debug, Default)]
pub struct SegmentScratch {
    samples: Vec<Sample>,
    boxes: Vec<Aabb>,
    proj: Vec<(usize, Proj)>,
    cuts: Vec<f64>,
    touching: Vec<(usize, f64)>,
}

#[derive(Clone, Copy, Debug)]
struct Sample {
    eta: f64,
    r: Vector3<f64>,
    dr: Vector3<f64>,
}

/// A point of the curve projected into one cell.
#[derive(Clone, Copy, Debug)]
struct Proj {
    xi: [f64; 3],
    dxi: [f64; 3],
    ok: bool,
}

const NO_PROJ: Proj = Proj {
    xi: [0.0; 3],
    dxi: [0.0; 3],
    ok: false,
};

/// Segments every element against its candidate cells. `candidates` need
/// not be sorted (the output of [`search`](super::search::search) is).
pub fn segment<C: Curve>(
    mesh: &HexMesh,
    bins: &CellBins,
    curves: &[C],
    candidates: &[CandidatePair],
    params: &SegmentParams,
) -> Result<Segmentation, SegmentError> {
    if bins.n_cells() != mesh.n_cells() {
        return Err(SegmentError::BinsMismatch {
            bins: bins.n_cells(),
            mesh: mesh.n_cells(),
        });
    }
    segment_with(
        mesh.n_cells(),
        bins,
        curves,
        candidates,
        |scratch: &mut SegmentScratch, e, c: &C, cell_list, out| {
            segment_element(mesh, bins, c, e, cell_list, params, scratch, out)
        },
    )
}

/// The part of [`segment`] that does not depend on the cell shape: checks
/// the candidates, groups them per element (sorted, unique) and runs
/// `element(scratch, e, curve, cells, out) -> uncovered length` on every
/// element in parallel.
pub(crate) fn segment_with<C, S, F>(
    n_cells: usize,
    bins: &CellBins,
    curves: &[C],
    candidates: &[CandidatePair],
    element: F,
) -> Result<Segmentation, SegmentError>
where
    C: Curve,
    S: Default + Send,
    F: Fn(&mut S, usize, &C, &[usize], &mut Vec<Segment>) -> f64 + Sync + Send,
{
    if bins.n_cells() != n_cells {
        return Err(SegmentError::BinsMismatch {
            bins: bins.n_cells(),
            mesh: n_cells,
        });
    }
    let ne = curves.len();
    for (index, p) in candidates.iter().enumerate() {
        if p.beam_element >= ne {
            return Err(SegmentError::ElementOutOfRange {
                index,
                element: p.beam_element,
                n_elements: ne,
            });
        }
        if p.cell >= n_cells {
            return Err(SegmentError::CellOutOfRange {
                index,
                cell: p.cell,
                n_cells,
            });
        }
    }
    if let Some(element) = curves.iter().position(|c| !curve_is_finite(c)) {
        return Err(SegmentError::NonFiniteCurve { element });
    }
    let sorted;
    let cands: &[CandidatePair] = if candidates.windows(2).all(|w| w[0] <= w[1]) {
        candidates
    } else {
        let mut v = candidates.to_vec();
        v.sort_unstable();
        sorted = v;
        &sorted
    };
    // CSR of the candidate cells per element.
    let mut start = vec![0usize; ne + 1];
    for p in cands {
        start[p.beam_element + 1] += 1;
    }
    for e in 0..ne {
        start[e + 1] += start[e];
    }
    let cells: Vec<usize> = cands.iter().map(|p| p.cell).collect();
    let per: Vec<(Vec<Segment>, f64)> = curves
        .par_iter()
        .enumerate()
        .map_init(S::default, |scratch, (e, c)| {
            let mut cell_list = &cells[start[e]..start[e + 1]];
            let dedup;
            if cell_list.windows(2).any(|w| w[0] == w[1]) {
                let mut v = cell_list.to_vec();
                v.dedup();
                dedup = v;
                cell_list = &dedup;
            }
            let mut out = Vec::new();
            let unc = element(scratch, e, c, cell_list, &mut out);
            (out, unc)
        })
        .collect();
    let mut seg = Segmentation {
        segments: Vec::with_capacity(per.iter().map(|p| p.0.len()).sum()),
        offsets: Vec::with_capacity(ne + 1),
        uncovered_length: Vec::with_capacity(ne),
    };
    seg.offsets.push(0);
    for (s, u) in per {
        seg.segments.extend(s);
        seg.offsets.push(seg.segments.len());
        seg.uncovered_length.push(u);
    }
    Ok(seg)
}

/// Segments one element against its candidate `cells` (ascending, unique),
/// appending to `out`; returns the uncovered arc length.
#[allow(clippy::too_many_arguments)]
pub fn segment_element<C: Curve + ?Sized>(
    mesh: &HexMesh,
    bins: &CellBins,
    curve: &C,
    element: usize,
    cells: &[usize],
    params: &SegmentParams,
    scratch: &mut SegmentScratch,
    out: &mut Vec<Segment>,
) -> f64 {
    if cells.is_empty() {
        return arc_length(curve, -1.0, 1.0);
    }
    let h = cells
        .iter()
        .map(|&c| {
            let e = bins.cell_box(c).extent();
            e[0].min(e[1]).min(e[2])
        })
        .fold(f64::INFINITY, f64::min);
    let n = pieces_for(curve, params.piece_length * h, params.max_pieces);
    let SegmentScratch {
        samples,
        boxes,
        proj,
        cuts,
        touching,
    } = scratch;
    samples.clear();
    boxes.clear();
    for j in 0..=n {
        let eta = if j == n {
            1.0
        } else {
            -1.0 + 2.0 * j as f64 / n as f64
        };
        samples.push(Sample {
            eta,
            r: curve.r(eta),
            dr: curve.dr(eta),
        });
    }
    for j in 0..n {
        boxes.push(curve.bound(samples[j].eta, samples[j + 1].eta));
    }
    proj.clear();
    proj.resize(n + 1, (usize::MAX, NO_PROJ));
    cuts.clear();
    cuts.push(-1.0);
    cuts.push(1.0);

    for (ci, &c) in cells.iter().enumerate() {
        let cbox = bins.cell_box(c);
        let hex = Trilinear::of_cell(mesh, c);
        let mut last_xi = [0.0; 3];
        for j in 0..n {
            if !boxes[j].overlaps(cbox) {
                continue;
            }
            let mut ends = [NO_PROJ; 2];
            for (k, end) in ends.iter_mut().enumerate() {
                let i = j + k;
                if proj[i].0 != ci {
                    let p = project(&hex, &samples[i], last_xi, &params.inverse);
                    proj[i] = (ci, p);
                }
                *end = proj[i].1;
                if end.ok {
                    last_xi = end.xi;
                }
            }
            let (a, b) = (&samples[j], &samples[j + 1]);
            if ends[0].ok && ends[1].ok {
                for face in 0..6 {
                    let fc = FaceCtx {
                        hex: &hex,
                        curve,
                        k: face / 2,
                        s: if face % 2 == 0 { -1.0 } else { 1.0 },
                        params,
                    };
                    fc.cuts_on(a.eta, &ends[0], b.eta, &ends[1], 4, cuts);
                }
            } else {
                direct_face_cuts(&hex, curve, a.eta, b.eta, params, cuts);
            }
        }
    }

    merge_cuts(cuts, params.eta_tol);
    let lim = 1.0 + params.touch_tol;
    tile(curve, element, cuts, touching, out, |u, v, touching| {
        classify_interval(bins, curve, cells, u, v, lim, touching, |c, p| {
            Trilinear::of_cell(mesh, c)
                .inverse(p, &params.inverse)
                .converged_xi()
                .map(xi_max_norm)
        });
    })
}

/// Sorts the cuts (which hold -1 and 1), clamps them to [-1, 1], merges
/// those within `eta_tol` of the one before and ends the list at exactly 1.
pub(crate) fn merge_cuts(cuts: &mut Vec<f64>, eta_tol: f64) {
    cuts.sort_unstable_by(|x, y| x.total_cmp(y));
    let mut kept = 0;
    for i in 0..cuts.len() {
        let v = cuts[i].clamp(-1.0, 1.0);
        if kept == 0 || v - cuts[kept - 1] > eta_tol {
            cuts[kept] = v;
            kept += 1;
        }
    }
    cuts.truncate(kept);
    // The last cut is exactly 1 (the end point may have absorbed a nearby cut).
    if let Some(l) = cuts.last_mut() {
        if 1.0 - *l <= eta_tol {
            *l = 1.0;
        } else {
            cuts.push(1.0);
        }
    }
}

/// Step 3 after the cuts: every interval between consecutive cuts goes to
/// the cells `classify(u, v, touching)` puts into `touching` (ascending,
/// (cell, depth)); none: uncovered. Neighbouring intervals with the same
/// cells are one segment. Appends to `out`, returns the uncovered arc
/// length.
pub(crate) fn tile<C: Curve + ?Sized>(
    curve: &C,
    element: usize,
    cuts: &[f64],
    touching: &mut Vec<(usize, f64)>,
    out: &mut Vec<Segment>,
    mut classify: impl FnMut(f64, f64, &mut Vec<(usize, f64)>),
) -> f64 {
    let first = out.len();
    let mut uncovered = 0.0;
    for w in 0..cuts.len() - 1 {
        let (u, v) = (cuts[w], cuts[w + 1]);
        classify(u, v, touching);
        if touching.is_empty() {
            uncovered += arc_length(curve, u, v);
            continue;
        }
        let owner = touching[0].0;
        let shared = &touching[1..];
        if let Some(prev) = out[first..].last_mut() {
            if prev.eta_b == u
                && prev.cell == owner
                && prev.shared_with.len() == shared.len()
                && prev.shared_with.iter().zip(shared).all(|(a, b)| *a == b.0)
            {
                prev.eta_b = v;
                continue;
            }
        }
        out.push(Segment {
            beam_element: element,
            cell: owner,
            eta_a: u,
            eta_b: v,
            shared_with: shared.iter().map(|t| t.0).collect(),
        });
    }
    uncovered
}

fn project(hex: &Trilinear, s: &Sample, xi0: [f64; 3], params: &InverseParams) -> Proj {
    let (res, _) = hex.inverse_from(&s.r, xi0, params);
    let Some(xi) = res.converged_xi() else {
        // A far-away start may fail where the centre succeeds.
        if xi0 != [0.0; 3] {
            return project(hex, s, [0.0; 3], params);
        }
        return NO_PROJ;
    };
    match solve3(&hex.jacobian(xi), &s.dr) {
        Some(d) => Proj {
            xi,
            dxi: [d[0], d[1], d[2]],
            ok: true,
        },
        None => NO_PROJ,
    }
}

/// The cells (ascending) in which the interval (u, v) lies, into `touching`,
/// with `depth(cell, p)` the point's depth in a candidate cell (<= 1
/// inside: max |xi| on a hex, the gauge on a polyhedron; None: unknown) and
/// `lim` = 1 + touch tolerance.
#[allow(clippy::too_many_arguments)]
pub(crate) fn classify_interval<C: Curve + ?Sized>(
    bins: &CellBins,
    curve: &C,
    cells: &[usize],
    u: f64,
    v: f64,
    lim: f64,
    touching: &mut Vec<(usize, f64)>,
    depth: impl Fn(usize, &Vector3<f64>) -> Option<f64>,
) {
    touching.clear();
    let m = 0.5 * (u + v);
    let pm = curve.r(m);
    bins.for_each_cell_containing_box(&pm, |c| {
        if cells.binary_search(&c).is_err() {
            return;
        }
        if let Some(d) = depth(c, &pm) {
            if d <= lim {
                touching.push((c, d));
            }
        }
    });
    if touching.len() > 1 {
        // Shared only if the piece lies in the cell away from its midpoint
        // too (a curve touching a face at the midpoint is not on it): test
        // the ends and quarter points as well, and keep the cells containing
        // all five. The ends matter for Gauss points close to them.
        let q = [
            curve.r(u),
            curve.r(u + 0.25 * (v - u)),
            curve.r(u + 0.75 * (v - u)),
            curve.r(v),
        ];
        for t in touching.iter_mut() {
            for p in &q {
                let d = depth(t.0, p).unwrap_or(f64::INFINITY);
                t.1 = t.1.max(d);
                if t.1 > lim {
                    break;
                }
            }
        }
        let deepest = touching
            .iter()
            .copied()
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        touching.retain(|t| t.1 <= lim);
        if touching.is_empty() {
            touching.extend(deepest);
        }
    }
    touching.sort_unstable_by_key(|t| t.0);
}

/// One face xi_k = s of one cell against the curve.
struct FaceCtx<'a, C: ?Sized> {
    hex: &'a Trilinear,
    curve: &'a C,
    k: usize,
    s: f64,
    params: &'a SegmentParams,
}

impl<C: Curve + ?Sized> FaceCtx<'_, C> {
    /// g = s xi_k - 1 (negative inside) and dg/deta.
    #[inline]
    fn g(&self, p: &Proj) -> (f64, f64) {
        (self.s * p.xi[self.k] - 1.0, self.s * p.dxi[self.k])
    }

    #[inline]
    fn class(&self, g: f64) -> i8 {
        if g.abs() <= self.params.on_face_tol {
            0
        } else if g < 0.0 {
            -1
        } else {
            1
        }
    }

    /// The other two local coordinates within the face.
    #[inline]
    fn in_face(&self, xi: &[f64; 3]) -> bool {
        let lim = 1.0 + self.params.touch_tol;
        (0..3).all(|d| d == self.k || xi[d].abs() <= lim)
    }

    fn project_at(&self, eta: f64, xi0: [f64; 3]) -> Proj {
        let s = Sample {
            eta,
            r: self.curve.r(eta),
            dr: self.curve.dr(eta),
        };
        project(self.hex, &s, xi0, &self.params.inverse)
    }

    /// Pushes the cuts of this face on [a, b] given the projections of both
    /// ends.
    fn cuts_on(&self, a: f64, pa: &Proj, b: f64, pb: &Proj, depth: u32, cuts: &mut Vec<f64>) {
        let (ga, da) = self.g(pa);
        let (gb, db) = self.g(pb);
        let (ca, cb) = (self.class(ga), self.class(gb));
        if ca == 0 && self.in_face(&pa.xi) {
            cuts.push(a);
        }
        if cb == 0 && self.in_face(&pb.xi) {
            cuts.push(b);
        }
        if ca * cb < 0 {
            if let Some((eta, xi)) = self.root(a, pa, ga, b, pb, gb) {
                if self.in_face(&xi) {
                    cuts.push(eta);
                }
            }
            return;
        }
        if depth == 0 {
            return;
        }
        // No sign change: does the curve leave this side between the
        // samples? Look at the extrema of the cubic Hermite model of g.
        let h = b - a;
        let (ma, mb) = (h * da, h * db);
        let qa = 6.0 * ga + 3.0 * ma - 6.0 * gb + 3.0 * mb;
        let qb = -6.0 * ga - 4.0 * ma + 6.0 * gb - 2.0 * mb;
        let qc = ma;
        let model = |t: f64| {
            let (t2, t3) = (t * t, t * t * t);
            ga * (2.0 * t3 - 3.0 * t2 + 1.0)
                + ma * (t3 - 2.0 * t2 + t)
                + gb * (3.0 * t2 - 2.0 * t3)
                + mb * (t3 - t2)
        };
        let sigma = if ca != 0 { -(ca as f64) } else { -(cb as f64) };
        let scale = ga.abs().max(gb.abs());
        let mut roots = [f64::NAN; 2];
        quadratic_roots(qa, qb, qc, &mut roots);
        for t in roots {
            if !(t > 0.0 && t < 1.0) {
                continue;
            }
            let q = model(t);
            let suspicious = if sigma == 0.0 {
                q.abs() > self.params.on_face_tol
            } else {
                q * sigma > -0.5 * scale
            };
            if !suspicious {
                continue;
            }
            let em = a + t * h;
            let xi0 = lerp3(&pa.xi, &pb.xi, t);
            let pm = self.project_at(em, xi0);
            if !pm.ok {
                continue;
            }
            let (gm, _) = self.g(&pm);
            if self.class(gm) == 0 && self.in_face(&pm.xi) {
                cuts.push(em);
            }
            self.cuts_on(a, pa, em, &pm, depth - 1, cuts);
            self.cuts_on(em, &pm, b, pb, depth - 1, cuts);
            return;
        }
    }

    /// The crossing of g = 0 between a and b (g(a) g(b) < 0): Newton on the
    /// 4x4 face system from the secant estimate, then a bracketed fallback.
    fn root(
        &self,
        a: f64,
        pa: &Proj,
        ga: f64,
        b: f64,
        pb: &Proj,
        gb: f64,
    ) -> Option<(f64, [f64; 3])> {
        let t = ga / (ga - gb);
        let eta0 = a + t * (b - a);
        let xi0 = lerp3(&pa.xi, &pb.xi, t);
        let slack = 1e-9 * (b - a);
        if let Some((eta, xi)) = face_newton(
            self.hex,
            self.curve,
            self.k,
            self.s,
            eta0,
            xi0,
            &self.params.inverse,
        ) {
            if eta >= a - slack && eta <= b + slack {
                return Some((eta.clamp(a, b), xi));
            }
        }
        self.bracketed(a, ga, b, xi0)
    }

    /// Safeguarded Newton (rtsafe) on g(eta), each evaluation one point
    /// projection.
    fn bracketed(&self, a: f64, ga: f64, b: f64, mut xi: [f64; 3]) -> Option<(f64, [f64; 3])> {
        // Orient so that g(lo) < 0 < g(hi).
        let (mut lo, mut hi) = if ga < 0.0 { (a, b) } else { (b, a) };
        let mut x = 0.5 * (a + b);
        let mut last = (x, xi);
        for _ in 0..100 {
            let p = self.project_at(x, xi);
            if !p.ok {
                return None;
            }
            xi = p.xi;
            last = (x, xi);
            let (g, dg) = self.g(&p);
            if g.abs() < 1e-14 || (hi - lo).abs() < 1e-15 {
                break;
            }
            if g < 0.0 {
                lo = x;
            } else {
                hi = x;
            }
            let xn = x - g / dg;
            let inside = (xn - lo) * (xn - hi) < 0.0;
            x = if inside && dg.is_finite() {
                xn
            } else {
                0.5 * (lo + hi)
            };
        }
        Some(last)
    }
}

/// Roots of a t^2 + b t + c (real ones; NaN otherwise), numerically stable.
pub(crate) fn quadratic_roots(a: f64, b: f64, c: f64, out: &mut [f64; 2]) {
    *out = [f64::NAN; 2];
    let scale = a.abs().max(b.abs()).max(c.abs());
    if scale == 0.0 {
        return;
    }
    if a.abs() <= 1e-14 * scale {
        if b != 0.0 {
            out[0] = -c / b;
        }
        return;
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return;
    }
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    out[0] = q / a;
    if q != 0.0 {
        out[1] = c / q;
    }
}

#[inline]
fn lerp3(a: &[f64; 3], b: &[f64; 3], t: f64) -> [f64; 3] {
    [
        a[0] + t * (b[0] - a[0]),
        a[1] + t * (b[1] - a[1]),
        a[2] + t * (b[2] - a[2]),
    ]
}

/// Newton on [x_hex(xi) - r(eta) = 0; xi_k = s]: with xi_k fixed, three
/// equations in the two face coordinates and eta (the 4x4 system of 4C with
/// its trivial row eliminated). Returns (eta, xi) when converged.
pub fn face_newton<C: Curve + ?Sized>(
    hex: &Trilinear,
    curve: &C,
    k: usize,
    s: f64,
    eta0: f64,
    xi0: [f64; 3],
    params: &InverseParams,
) -> Option<(f64, [f64; 3])> {
    let (p, q) = ((k + 1) % 3, (k + 2) % 3);
    let tol = params.tol * hex.size();
    let mut xi = xi0;
    xi[k] = s;
    let mut eta = eta0;
    for _ in 0..=params.max_iter {
        let f = hex.map(xi) - curve.r(eta);
        if f.norm() <= tol {
            return Some((eta, xi));
        }
        let j = hex.jacobian(xi);
        let a = nalgebra::Matrix3::from_columns(&[
            j.column(p).into_owned(),
            j.column(q).into_owned(),
            -curve.dr(eta),
        ]);
        let d = solve3(&a, &(-f))?;
        let m = d.amax();
        let scale = if m > params.max_step {
            params.max_step / m
        } else {
            1.0
        };
        xi[p] += scale * d[0];
        xi[q] += scale * d[1];
        eta += scale * d[2];
        if xi[p].abs() > params.far || xi[q].abs() > params.far || eta.abs() > 3.0 {
            return None;
        }
    }
    None
}

/// Fallback when the samples of a piece cannot be projected into a cell
/// (far from a strongly distorted cell): Newton on every face from the
/// piece's ends and midpoint, keeping the crossings inside the piece and
/// inside the face.
fn direct_face_cuts<C: Curve + ?Sized>(
    hex: &Trilinear,
    curve: &C,
    a: f64,
    b: f64,
    params: &SegmentParams,
    cuts: &mut Vec<f64>,
) {
    let lim = 1.0 + params.touch_tol;
    for face in 0..6 {
        let (k, s) = (face / 2, if face % 2 == 0 { -1.0 } else { 1.0 });
        for eta0 in [a, 0.5 * (a + b), b] {
            if let Some((eta, xi)) = face_newton(hex, curve, k, s, eta0, [0.0; 3], &params.inverse)
            {
                if eta >= a && eta <= b && xi.iter().all(|v| v.abs() <= lim) {
                    cuts.push(eta);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coupling::geometry::Line;
    use nalgebra::Point3;

    fn distorted_hex() -> Trilinear {
        let x = crate::mesh::HEX_NODE_XI.map(|s| {
            let p = [0.5 * (s[0] + 1.0), 0.5 * (s[1] + 1.0), 0.5 * (s[2] + 1.0)];
            Point3::new(
                p[0] + 0.15 * p[1] * p[2],
                p[1] - 0.1 * p[0] * p[2],
                p[2] + 0.2 * p[0] * p[1],
            )
        });
        Trilinear::new(&x)
    }

    #[test]
    fn quadratic_roots_are_stable() {
        let mut r = [0.0; 2];
        quadratic_roots(1.0, -1e8, 1.0, &mut r);
        r.sort_by(f64::total_cmp);
        assert!((r[0] - 1e-8).abs() < 1e-22 && (r[1] - 1e8).abs() < 1e-6);
        quadratic_roots(0.0, 2.0, -1.0, &mut r);
        assert_eq!(r[0], 0.5);
        assert!(r[1].is_nan());
        quadratic_roots(1.0, 0.0, 1.0, &mut r);
        assert!(r[0].is_nan() && r[1].is_nan());
    }

    /// The 4x4 face Newton finds the point where a line pierces a warped
    /// face; the point is on the line and on the face.
    #[test]
    fn face_newton_pierces_a_warped_face() {
        let hex = distorted_hex();
        let a = hex.map([0.1, -0.2, -0.5]);
        let b = hex.map([0.3, 0.4, 1.6]);
        let l = Line { a, b };
        let (eta, xi) =
            face_newton(&hex, &l, 2, 1.0, 0.0, [0.0; 3], &InverseParams::default()).unwrap();
        assert_eq!(xi[2], 1.0);
        assert!((hex.map(xi) - l.r(eta)).norm() < 1e-12);
        assert!(eta > -1.0 && eta < 1.0 && xi[0].abs() < 1.0 && xi[1].abs() < 1.0);
        // A line parallel to the face plane has a singular system.
        let flat = Trilinear::new(&crate::mesh::HEX_NODE_XI.map(|s| Point3::new(s[0], s[1], s[2])));
        let l = Line {
            a: Vector3::new(-0.5, 0.0, 0.5),
            b: Vector3::new(0.5, 0.0, 0.5),
        };
        assert!(face_newton(&flat, &l, 2, 1.0, 0.0, [0.0; 3], &InverseParams::default()).is_none());
    }

    /// The fallback that does without sample projections finds the same
    /// cuts as the sampled path.
    #[test]
    fn direct_face_cuts_agree_with_the_sampled_path() {
        let hex = distorted_hex();
        let l = Line {
            a: hex.map([-1.4, 0.2, -0.3]),
            b: hex.map([1.3, -0.1, 0.4]),
        };
        let params = SegmentParams::default();
        let mut direct = Vec::new();
        direct_face_cuts(&hex, &l, -1.0, 1.0, &params, &mut direct);
        direct.sort_by(f64::total_cmp);
        direct.dedup_by(|x, y| (*x - *y).abs() < 1e-12);
        let mut sampled = Vec::new();
        let n = 8;
        let proj: Vec<Proj> = (0..=n)
            .map(|j| {
                let eta = -1.0 + 2.0 * j as f64 / n as f64;
                project(
                    &hex,
                    &Sample {
                        eta,
                        r: l.r(eta),
                        dr: l.dr(eta),
                    },
                    [0.0; 3],
                    &params.inverse,
                )
            })
            .collect();
        for j in 0..n {
            let (a, b) = (
                -1.0 + 2.0 * j as f64 / n as f64,
                -1.0 + 2.0 * (j + 1) as f64 / n as f64,
            );
            for face in 0..6 {
                let fc = FaceCtx {
                    hex: &hex,
                    curve: &l,
                    k: face / 2,
                    s: if face % 2 == 0 { -1.0 } else { 1.0 },
                    params: &params,
                };
                fc.cuts_on(a, &proj[j], b, &proj[j + 1], 4, &mut sampled);
            }
        }
        sampled.sort_by(f64::total_cmp);
        assert_eq!(direct.len(), 2, "{direct:?}");
        assert_eq!(sampled.len(), 2, "{sampled:?}");
        for (x, y) in direct.iter().zip(&sampled) {
            assert!((x - y).abs() < 1e-12, "{direct:?} vs {sampled:?}");
        }
    }
}
