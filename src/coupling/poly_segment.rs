//! Segmentation on polyhedral cells ([`PolyCells`], OpenFOAM's
//! face-addressed meshes): the same output, invariant and sharing rules as
//! the hex segmentation ([`super::segment`]), with the cuts found on the
//! faces' triangles instead of the hexes' trilinear faces.
//!
//! Per element (independently, in parallel):
//!
//! 1. Samples as on hexahedra: pieces of equal eta no longer than
//!    [`SegmentParams::piece_length`] times the smallest candidate cell box
//!    edge, each bounded by the box of its Bezier control points.
//! 2. Every face of every candidate cell is taken once, so the two cells of
//!    a face see one and the same cut, as the fan triangles of
//!    [`PolyCells`]. For a triangle with unit normal n through its corner
//!    a and longest edge l, g(eta) = n . (r(eta) - a) / l is a cubic in eta
//!    for a Hermite element, so the cubic Hermite model of g from its values
//!    and slopes at two samples is g itself. On each piece whose box meets
//!    the triangle's, the model's extrema split the piece into parts on
//!    which g is monotone: a part whose ends have opposite signs holds one
//!    crossing, found by safeguarded Newton on g; an end or extremum with
//!    |g| <= `on_face_tol` (a curve touching or lying in the plane) is a cut
//!    itself. A cut counts when its point lies in the triangle within
//!    `touch_tol` (barycentric): a crossing on an edge between triangles or
//!    faces is found twice and merged in step 3; a cut too many only splits
//!    a segment that step 3 joins again, a missing one would not be
//!    repaired, hence the generous side of the tolerances.
//! 3. Cuts merged and intervals classified as on hexahedra (step 3 of
//!    [`super::segment`]), with the gauge of [`PolyCells`] in place of
//!    max |xi|: midpoint first, then ends and quarter points for pieces on
//!    a face or an edge shared by several cells.
//!
//! Elements that are straight lines or cubics are treated exactly (up to
//! round-off) by step 2; [`SegmentParams::inverse`] is not used here.

use nalgebra::Vector3;

use super::geometry::{arc_length, Curve};
use super::search::{pieces_for, CandidatePair};
use super::segment::{
    classify_interval, merge_cuts, quadratic_roots, segment_with, tile, Segment, SegmentError,
    SegmentParams, Segmentation,
};
use crate::mesh::locate::{Aabb, CellBins};
use crate::mesh::poly::PolyCells;

/// Segments every element against its candidate polyhedral cells; see the
/// module doc. `bins` must be the bins of `cells`.
pub fn segment_poly<C: Curve>(
    cells: &PolyCells,
    bins: &CellBins,
    curves: &[C],
    candidates: &[CandidatePair],
    params: &SegmentParams,
) -> Result<Segmentation, SegmentError> {
    segment_with(
        cells.n_cells(),
        bins,
        curves,
        candidates,
        |scratch: &mut PolyScratch, e, curve: &C, cell_list, out| {
            segment_element(cells, bins, curve, e, cell_list, params, scratch, out)
        },
    )
}

/// Reusable buffers of one element's segmentation.
#[derive(Clone, Debug, Default)]
struct PolyScratch {
    samples: Vec<Sample>,
    boxes: Vec<Aabb>,
    faces: Vec<usize>,
    pieces: Vec<usize>,
    cuts: Vec<f64>,
    touching: Vec<(usize, f64)>,
}

#[derive(Clone, Copy, Debug)]
struct Sample {
    eta: f64,
    r: Vector3<f64>,
    dr: Vector3<f64>,
}

#[allow(clippy::too_many_arguments)]
fn segment_element<C: Curve + ?Sized>(
    mesh: &PolyCells,
    bins: &CellBins,
    curve: &C,
    element: usize,
    cells: &[usize],
    params: &SegmentParams,
    scratch: &mut PolyScratch,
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
    let PolyScratch {
        samples,
        boxes,
        faces,
        pieces,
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
    faces.clear();
    for &c in cells {
        faces.extend(mesh.faces_of(c));
    }
    faces.sort_unstable();
    faces.dedup();
    cuts.clear();
    cuts.push(-1.0);
    cuts.push(1.0);

    for &f in faces.iter() {
        let fbox = mesh.face_box(f);
        let e = fbox.extent();
        let fbox = fbox.inflated(1e-9 * (e[0] + e[1] + e[2]));
        pieces.clear();
        pieces.extend((0..n).filter(|&j| boxes[j].overlaps(&fbox)));
        if pieces.is_empty() {
            continue;
        }
        mesh.for_each_triangle(f, |t| {
            let Some(tri) = Triangle::new(t) else {
                return;
            };
            let tbox = Aabb::from_points(t.iter()).inflated(1e-9 * tri.l);
            for &j in pieces.iter() {
                if boxes[j].overlaps(&tbox) {
                    tri.cuts_on(curve, &samples[j], &samples[j + 1], params, cuts);
                }
            }
        });
    }

    merge_cuts(cuts, params.eta_tol);
    let lim = 1.0 + params.touch_tol;
    tile(curve, element, cuts, touching, out, |u, v, touching| {
        classify_interval(bins, curve, cells, u, v, lim, touching, |c, p| {
            Some(mesh.gauge(c, p))
        });
    })
}

/// One face triangle against the curve.
struct Triangle {
    t: [Vector3<f64>; 3],
    /// Unit normal divided by the longest edge: g = n . (r - a).
    n: Vector3<f64>,
    /// Raw normal (b - a) x (c - a) over its squared norm, for barycentric
    /// coordinates.
    m: Vector3<f64>,
    /// Longest edge.
    l: f64,
}

impl Triangle {
    /// None for a degenerate (zero-area) triangle, which no curve crosses.
    fn new(t: [Vector3<f64>; 3]) -> Option<Triangle> {
        let nn = (t[1] - t[0]).cross(&(t[2] - t[0]));
        let area2 = nn.norm_squared();
        let l = (t[1] - t[0])
            .norm()
            .max((t[2] - t[1]).norm())
            .max((t[0] - t[2]).norm());
        // Also refuses NaN.
        if area2.is_nan() || area2 <= 0.0 || l.is_nan() || l <= 0.0 {
            return None;
        }
        Some(Triangle {
            t,
            n: nn / (area2.sqrt() * l),
            m: nn / area2,
            l,
        })
    }

    #[inline]
    fn g(&self, r: &Vector3<f64>) -> f64 {
        self.n.dot(&(r - self.t[0]))
    }

    /// The point's projection on the plane lies in the triangle within
    /// `tol` (barycentric).
    fn contains(&self, x: &Vector3<f64>, tol: f64) -> bool {
        let (a, b, c) = (self.t[0] - x, self.t[1] - x, self.t[2] - x);
        let la = self.m.dot(&b.cross(&c));
        let lb = self.m.dot(&c.cross(&a));
        let lc = self.m.dot(&a.cross(&b));
        la >= -tol && lb >= -tol && lc >= -tol
    }

    /// Pushes the cuts of this triangle on the piece [a, b] (step 2).
    fn cuts_on<C: Curve + ?Sized>(
        &self,
        curve: &C,
        a: &Sample,
        b: &Sample,
        params: &SegmentParams,
        cuts: &mut Vec<f64>,
    ) {
        let tol = params.on_face_tol;
        let h = b.eta - a.eta;
        let (ga, gb) = (self.g(&a.r), self.g(&b.r));
        let (ma, mb) = (h * self.n.dot(&a.dr), h * self.n.dot(&b.dr));
        // Extrema of the cubic Hermite model in t in (0, 1).
        let mut roots = [f64::NAN; 2];
        quadratic_roots(
            6.0 * ga + 3.0 * ma - 6.0 * gb + 3.0 * mb,
            -6.0 * ga - 4.0 * ma + 6.0 * gb - 2.0 * mb,
            ma,
            &mut roots,
        );
        let mut ts: [f64; 2] = roots.map(|t| if t > 0.0 && t < 1.0 { t } else { f64::NAN });
        ts.sort_by(|x, y| x.total_cmp(y));
        // Nodes: a, the extrema (actual g there), b.
        let mut nodes = [(0.0, 0.0, Vector3::zeros()); 4];
        let mut k = 0;
        nodes[k] = (a.eta, ga, a.r);
        k += 1;
        for t in ts {
            if t.is_nan() {
                continue;
            }
            let eta = a.eta + t * h;
            let r = curve.r(eta);
            nodes[k] = (eta, self.g(&r), r);
            k += 1;
        }
        nodes[k] = (b.eta, gb, b.r);
        k += 1;
        let nodes = &nodes[..k];
        for (eta, g, r) in nodes {
            if g.abs() <= tol && self.contains(r, params.touch_tol) {
                cuts.push(*eta);
            }
        }
        for w in nodes.windows(2) {
            let ((e0, g0, _), (e1, g1, _)) = (w[0], w[1]);
            if (g0 < -tol && g1 > tol) || (g0 > tol && g1 < -tol) {
                let eta = self.root(curve, e0, g0, e1, g1);
                if self.contains(&curve.r(eta), params.touch_tol) {
                    cuts.push(eta);
                }
            }
        }
    }

    /// The crossing of g = 0 in [e0, e1] (g(e0) g(e1) < 0, g monotone):
    /// Newton from the secant estimate, bisection when a step would leave
    /// the bracket; stops when g vanishes to round-off or the step or the
    /// bracket is below round-off in eta.
    fn root<C: Curve + ?Sized>(&self, curve: &C, e0: f64, g0: f64, e1: f64, g1: f64) -> f64 {
        // Orient so that g(lo) < 0 < g(hi).
        let (mut lo, mut hi) = if g0 < 0.0 { (e0, e1) } else { (e1, e0) };
        let mut x = e0 + g0 / (g0 - g1) * (e1 - e0);
        for _ in 0..100 {
            let g = self.g(&curve.r(x));
            if g.abs() <= 1e-16 {
                return x;
            }
            if g < 0.0 {
                lo = x;
            } else {
                hi = x;
            }
            let round_off = 1e-15 * (1.0 + x.abs());
            if (hi - lo).abs() <= round_off {
                return x;
            }
            let xn = x - g / self.n.dot(&curve.dr(x));
            if (xn - lo) * (xn - hi) < 0.0 {
                if (xn - x).abs() <= round_off {
                    return xn;
                }
                x = xn;
            } else {
                x = 0.5 * (lo + hi);
            }
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::beam::hermite::HermiteElement;
    use crate::coupling::geometry::Line;
    use crate::coupling::search::{search, search_bins, SearchParams};
    use crate::coupling::segment::segment;
    use crate::mesh::locate::BinParams;
    use crate::mesh::HexMesh;

    fn cells_of_hex(m: &HexMesh) -> PolyCells {
        let p = crate::foam::polymesh::PolyMesh::from_hex(m).unwrap();
        PolyCells::new(&p.points, &p.faces, &p.owner, &p.neighbour).unwrap()
    }

    fn poly_segments<C: Curve>(cells: &PolyCells, curves: &[C]) -> Segmentation {
        let bins = cells.bins(BinParams::default()).unwrap();
        let pairs = search_bins(&bins, curves, &SearchParams::default()).unwrap();
        segment_poly(cells, &bins, curves, &pairs, &SegmentParams::default()).unwrap()
    }

    fn curved() -> Vec<HermiteElement> {
        vec![
            HermiteElement {
                d1: Vector3::new(0.05, 0.1, 0.1),
                t1: Vector3::new(1.0, 0.5, 0.2).normalize(),
                d2: Vector3::new(0.95, 0.7, 0.5),
                t2: Vector3::new(0.3, 1.0, 0.2).normalize(),
                length: 1.2,
            },
            // Leaves the box and comes back.
            HermiteElement {
                d1: Vector3::new(0.2, 0.5, 0.3),
                t1: Vector3::new(0.0, 0.0, 1.0),
                d2: Vector3::new(0.8, 0.5, 0.3),
                t2: Vector3::new(0.0, 0.0, -1.0),
                length: 1.5,
            },
        ]
    }

    /// On a hex mesh with planar faces, the polyhedral path finds the hex
    /// path's segments: same cells and sharing, ends to round-off; a beam
    /// along an edge is shared by the same four cells.
    #[test]
    fn agrees_with_the_hex_path_on_hexahedra() {
        let m = HexMesh::structured_box([5, 4, 3], [0.0; 3], [1.0, 0.8, 0.6]);
        let cells = cells_of_hex(&m);
        let bins = CellBins::new(&m).unwrap();
        let mut lines = vec![
            Line {
                a: Vector3::new(0.4, 0.0, 0.4),
                b: Vector3::new(0.4, 0.8, 0.4),
            },
            Line {
                a: Vector3::new(0.1, 0.2, 0.2),
                b: Vector3::new(0.7, 0.2, 0.5),
            },
        ];
        lines.push(Line {
            a: Vector3::new(-0.1, 0.33, 0.07),
            b: Vector3::new(1.1, 0.5, 0.55),
        });
        fn check<C: Curve>(m: &HexMesh, bins: &CellBins, cells: &PolyCells, curves: &[C]) {
            let pairs = search(m, bins, curves, &SearchParams::default()).unwrap();
            let hex = segment(m, bins, curves, &pairs, &SegmentParams::default()).unwrap();
            let poly = poly_segments(cells, curves);
            assert_eq!(
                hex.segments.len(),
                poly.segments.len(),
                "{:?}\n{:?}",
                hex.segments,
                poly.segments
            );
            for (x, y) in hex.segments.iter().zip(&poly.segments) {
                assert_eq!(
                    (x.beam_element, x.cell, &x.shared_with),
                    (y.beam_element, y.cell, &y.shared_with)
                );
                assert!((x.eta_a - y.eta_a).abs() < 1e-12 && (x.eta_b - y.eta_b).abs() < 1e-12);
            }
            for (x, y) in hex.uncovered_length.iter().zip(&poly.uncovered_length) {
                assert!((x - y).abs() < 1e-12, "{x} vs {y}");
            }
        }
        check(&m, &bins, &cells, &lines);
        check(&m, &bins, &cells, &curved());
        let poly = poly_segments(&cells, &lines[..1]);
        assert_eq!(poly.segments.len(), 4);
        assert!(poly.segments.iter().all(|s| s.shared_with.len() == 3));
    }

    /// A polyhedral cell: a coarse cube on top of 2 x 2 fine cubes, so its
    /// bottom is 4 faces and its sides 5-point faces (a snappyHexMesh
    /// refinement interface). Curves through it, along its split bottom and
    /// on its edges tile their length, every piece in its cell.
    #[test]
    fn tiles_a_refinement_interface() {
        // Points: a 3 x 3 x 2 lattice for the fine layer (z = 0, 0.5), and
        // the coarse cell's top corners (z = 1.5).
        let mut pts = Vec::new();
        for k in 0..2 {
            for j in 0..3 {
                for i in 0..3 {
                    pts.push(nalgebra::Point3::new(
                        0.5 * i as f64,
                        0.5 * j as f64,
                        0.5 * k as f64,
                    ));
                }
            }
        }
        let id = |i: usize, j: usize, k: usize| i + 3 * (j + 3 * k);
        for (x, y) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
            pts.push(nalgebra::Point3::new(x, y, 1.5));
        }
        let top = |q: usize| 18 + q;
        // Cells as outward faces: four fine hexes, then the coarse one.
        let mut cells_faces: Vec<Vec<Vec<usize>>> = Vec::new();
        for (i, j) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let n = [
                id(i, j, 0),
                id(i + 1, j, 0),
                id(i + 1, j + 1, 0),
                id(i, j + 1, 0),
                id(i, j, 1),
                id(i + 1, j, 1),
                id(i + 1, j + 1, 1),
                id(i, j + 1, 1),
            ];
            cells_faces.push(
                crate::mesh::HEX_FACES
                    .iter()
                    .map(|f| f.map(|l| n[l]).to_vec())
                    .collect(),
            );
        }
        let coarse = vec![
            vec![id(0, 0, 1), id(0, 1, 1), id(1, 1, 1), id(1, 0, 1)],
            vec![id(1, 0, 1), id(1, 1, 1), id(2, 1, 1), id(2, 0, 1)],
            vec![id(0, 1, 1), id(0, 2, 1), id(1, 2, 1), id(1, 1, 1)],
            vec![id(1, 1, 1), id(1, 2, 1), id(2, 2, 1), id(2, 1, 1)],
            vec![top(0), top(1), top(2), top(3)],
            vec![id(0, 0, 1), id(1, 0, 1), id(2, 0, 1), top(1), top(0)],
            vec![id(2, 0, 1), id(2, 1, 1), id(2, 2, 1), top(2), top(1)],
            vec![id(2, 2, 1), id(1, 2, 1), id(0, 2, 1), top(3), top(2)],
            vec![id(0, 2, 1), id(0, 1, 1), id(0, 0, 1), top(0), top(3)],
        ];
        cells_faces.push(coarse);
        let m = crate::foam::polymesh::PolyMesh::from_cells(
            pts,
            &cells_faces,
            &[("walls", "wall")],
            |_, _| Some(0),
        )
        .unwrap();
        let cells = PolyCells::new(&m.points, &m.faces, &m.owner, &m.neighbour).unwrap();
        assert_eq!(m.neighbour.len(), 8);
        let total: f64 = cells.volumes().iter().sum();
        assert!((total - 1.5).abs() < 1e-14, "{total}");
        let lines = [
            // Through the split bottom, across a fine-cell edge, out the top.
            Line {
                a: Vector3::new(0.3, 0.4, 0.1),
                b: Vector3::new(0.7, 0.55, 1.4),
            },
            // Lying on the coarse cell's split bottom face.
            Line {
                a: Vector3::new(0.1, 0.2, 0.5),
                b: Vector3::new(0.9, 0.7, 0.5),
            },
            // Along an edge of two fine cells, then on the coarse cell's
            // side (a boundary face).
            Line {
                a: Vector3::new(0.5, 0.0, 0.0),
                b: Vector3::new(0.5, 0.0, 1.5),
            },
            // Into the mesh and out again.
            Line {
                a: Vector3::new(-0.2, 0.5, 1.0),
                b: Vector3::new(1.3, 0.6, 0.2),
            },
        ];
        let seg = poly_segments(&cells, &lines);
        for (e, l) in lines.iter().enumerate() {
            let len = (l.b - l.a).norm();
            let s: f64 = seg
                .of_element(e)
                .iter()
                .map(|s| arc_length(l, s.eta_a, s.eta_b))
                .sum::<f64>()
                + seg.uncovered_length[e];
            assert!((s - len).abs() < 1e-13 * len, "line {e}: {s} vs {len}");
            for s in seg.of_element(e) {
                for t in [0.02, 0.25, 0.5, 0.75, 0.98] {
                    let p = l.r(s.eta_a + t * (s.eta_b - s.eta_a));
                    for c in s.cells() {
                        assert!(cells.gauge(c, &p) <= 1.0 + 1e-9, "line {e} {s:?} at {t}");
                    }
                }
            }
        }
        // The line on the split face is shared by the coarse cell (4) and
        // the fine cells it passes over, in three pieces.
        let on_face = seg.of_element(1);
        assert!(
            on_face.iter().all(|s| s.shared_with == vec![4]),
            "{on_face:?}"
        );
        assert_eq!(on_face.len(), 3, "{on_face:?}");
        // The edge line: two fine cells below z = 0.5, then the coarse cell
        // alone (the other side is outside).
        let edge = seg.of_element(2);
        assert_eq!(edge.len(), 2, "{edge:?}");
        assert_eq!((edge[0].cell, &edge[0].shared_with), (0, &vec![1]));
        assert_eq!((edge[1].cell, edge[1].shared_with.len()), (4, 0));
        assert!((seg.uncovered_length[3]) > 0.1);

        // A curve dipping 5e-4 below the split face between two samples
        // (found from the extremum of the cubic model), at the fine cells'
        // shared edge x = 0.5.
        let dip = [HermiteElement {
            d1: Vector3::new(0.2, 0.3, 0.8),
            t1: Vector3::new(1.0, 0.0, -2.00333),
            d2: Vector3::new(0.8, 0.3, 0.8),
            t2: Vector3::new(1.0, 0.0, 2.00333),
            length: 0.6,
        }];
        let zmin = (0..=1000)
            .map(|i| dip[0].r(-1.0 + 2e-3 * i as f64).z)
            .fold(f64::INFINITY, f64::min);
        assert!(zmin > 0.499 && zmin < 0.5, "{zmin}");
        let seg = poly_segments(&cells, &dip);
        let s = seg.of_element(0);
        assert_eq!(
            s.iter().map(|s| s.cell).collect::<Vec<_>>(),
            vec![4, 0, 1, 4],
            "{s:?}"
        );
        let total: f64 = s
            .iter()
            .map(|s| arc_length(&dip[0], s.eta_a, s.eta_b))
            .sum();
        let arc = arc_length(&dip[0], -1.0, 1.0);
        assert!((total - arc).abs() < 1e-13 * arc && seg.uncovered_length[0] == 0.0);
        for s in s {
            let p = dip[0].r(0.5 * (s.eta_a + s.eta_b));
            assert!(cells.gauge(s.cell, &p) < 1.0, "{s:?}");
        }
    }
}
