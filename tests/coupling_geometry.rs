//! Coupling geometry, one test per geometric situation with reference
//! parameters: a beam through a node, along an edge, in a face, tangent to a
//! face, through several cells, partly and entirely outside, much shorter
//! and much longer than the cells, on a distorted mesh.

use fbi::beam::hermite::HermiteElement;
use fbi::coupling::geometry::{arc_length, Curve, GaussRule, Line};
use fbi::coupling::project::{integration_points, project_segment, ProjectParams};
use fbi::coupling::search::{search, SearchParams};
use fbi::coupling::segment::{segment, Segment, SegmentParams, Segmentation};
use fbi::mesh::locate::CellBins;
use fbi::mesh::trilinear::{xi_max_norm, InverseParams, Trilinear};
use fbi::mesh::HexMesh;
use nalgebra::Vector3;

fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

fn line(a: [f64; 3], b: [f64; 3]) -> Line {
    Line {
        a: v(a[0], a[1], a[2]),
        b: v(b[0], b[1], b[2]),
    }
}

/// The Hermite element of the curve r(eta) given its end values and
/// slopes dr/deta (length 2 makes the nodal tangents equal dr/deta).
fn hermite(
    r0: Vector3<f64>,
    dr0: Vector3<f64>,
    r1: Vector3<f64>,
    dr1: Vector3<f64>,
) -> HermiteElement {
    HermiteElement {
        d1: r0,
        t1: dr0,
        d2: r1,
        t2: dr1,
        length: 2.0,
    }
}

/// Search + segmentation + Gauss points, with the invariants every result
/// must satisfy checked on the way.
fn run<C: Curve>(mesh: &HexMesh, curves: &[C]) -> Segmentation {
    let bins = CellBins::new(mesh).unwrap();
    let pairs = search(mesh, &bins, curves, &SearchParams::default()).unwrap();
    let seg = segment(mesh, &bins, curves, &pairs, &SegmentParams::default()).unwrap();
    check_invariants(mesh, curves, &seg);
    seg
}

fn check_invariants<C: Curve>(mesh: &HexMesh, curves: &[C], seg: &Segmentation) {
    let rule = GaussRule::legendre(6);
    let inv = InverseParams::default();
    for (e, c) in curves.iter().enumerate() {
        let s = seg.of_element(e);
        let mut covered = 0.0;
        for (i, g) in s.iter().enumerate() {
            assert!(g.eta_a < g.eta_b, "element {e}: {g:?}");
            assert!(g.eta_a >= -1.0 && g.eta_b <= 1.0);
            assert_eq!(g.beam_element, e);
            if i > 0 {
                assert!(
                    s[i - 1].eta_b <= g.eta_a,
                    "element {e}: overlap {:?} {:?}",
                    s[i - 1],
                    g
                );
            }
            assert!(
                g.shared_with.windows(2).all(|w| w[0] < w[1])
                    && g.shared_with.iter().all(|&k| k > g.cell)
            );
            covered += arc_length(c, g.eta_a, g.eta_b);
            // Every Gauss point lies in the owner and in every sharing cell.
            let mut out = vec![zero_point(); rule.len()];
            project_segment(mesh, c, g, &rule, &inv, &mut out)
                .unwrap_or_else(|err| panic!("{err}"));
            for k in g.cells() {
                let hex = Trilinear::of_cell(mesh, k);
                for p in &out {
                    let xi = hex
                        .inverse(&c.r(p.eta), &inv)
                        .converged_xi()
                        .expect("converges");
                    assert!(
                        xi_max_norm(xi) <= 1.0 + 1e-8,
                        "element {e}, cell {k}, eta {}: xi {xi:?}",
                        p.eta
                    );
                }
            }
        }
        let total = arc_length(c, -1.0, 1.0);
        let unc = seg.uncovered_length[e];
        assert!(
            (covered + unc - total).abs() <= 1e-12 * total,
            "element {e}: {covered} + {unc} != {total}"
        );
    }
}

fn zero_point() -> fbi::coupling::project::ProjectionPoint {
    fbi::coupling::project::ProjectionPoint {
        eta: 0.0,
        xi: [0.0; 3],
        weight: 0.0,
        ds_deta: 0.0,
    }
}

/// (cell, shared_with, eta_a, eta_b) of the segments of one element.
fn summary(s: &[Segment]) -> Vec<(usize, Vec<usize>, f64, f64)> {
    s.iter()
        .map(|g| (g.cell, g.shared_with.clone(), g.eta_a, g.eta_b))
        .collect()
}

fn assert_segments(got: &[Segment], want: &[(usize, &[usize], f64, f64)], tol: f64) {
    assert_eq!(got.len(), want.len(), "got {:?}", summary(got));
    for (g, w) in got.iter().zip(want) {
        assert_eq!(g.cell, w.0, "got {:?}", summary(got));
        assert_eq!(g.shared_with, w.1, "got {:?}", summary(got));
        assert!(
            (g.eta_a - w.2).abs() <= tol && (g.eta_b - w.3).abs() <= tol,
            "got {:?}, want {:?}",
            summary(got),
            w
        );
    }
}

/// 2 x 2 x 2 cells of size 1 on [0, 2]^3: cell (i, j, k) has index i + 2 j + 4 k.
fn box2() -> HexMesh {
    HexMesh::structured_box([2, 2, 2], [0.0; 3], [2.0; 3])
}

#[test]
fn through_a_node_on_the_diagonal() {
    let s = run(&box2(), &[line([0.25; 3], [1.75; 3])]);
    assert_segments(
        s.of_element(0),
        &[(0, &[], -1.0, 0.0), (7, &[], 0.0, 1.0)],
        1e-14,
    );
    assert_eq!(s.uncovered_length[0], 0.0);
}

#[test]
fn through_a_node_obliquely() {
    // r = N + t d, N = (1, 1, 1) the centre node, t in [-0.9, 0.6]: the node at eta = 0.2.
    let d = [0.3, 0.5, 0.7];
    let a = [1.0 - 0.9 * d[0], 1.0 - 0.9 * d[1], 1.0 - 0.9 * d[2]];
    let b = [1.0 + 0.6 * d[0], 1.0 + 0.6 * d[1], 1.0 + 0.6 * d[2]];
    let s = run(&box2(), &[line(a, b)]);
    assert_segments(
        s.of_element(0),
        &[(0, &[], -1.0, 0.2), (7, &[], 0.2, 1.0)],
        1e-12,
    );
}

#[test]
fn through_a_mesh_corner_node_from_outside() {
    // Enters the mesh exactly at its corner (0, 0, 0).
    let s = run(&box2(), &[line([-0.5, -0.25, -0.75], [0.5, 0.25, 0.75])]);
    assert_segments(s.of_element(0), &[(0, &[], 0.0, 1.0)], 1e-14);
    let half = (0.25f64 + 0.0625 + 0.5625).sqrt();
    assert!((s.uncovered_length[0] - half).abs() < 1e-14);
}

#[test]
fn along_an_interior_edge() {
    // x = y = 1: the edge shared by 4 cells in each layer; z = 1 at eta = 0.
    let s = run(&box2(), &[line([1.0, 1.0, 0.25], [1.0, 1.0, 1.75])]);
    assert_segments(
        s.of_element(0),
        &[(0, &[1, 2, 3], -1.0, 0.0), (4, &[5, 6, 7], 0.0, 1.0)],
        1e-14,
    );
}

#[test]
fn along_a_boundary_edge_and_in_a_boundary_face() {
    let s = run(
        &box2(),
        &[
            line([0.0, 0.0, 0.25], [0.0, 0.0, 1.75]),
            line([0.0, 0.4, 0.3], [0.0, 1.6, 0.3]),
        ],
    );
    assert_segments(
        s.of_element(0),
        &[(0, &[], -1.0, 0.0), (4, &[], 0.0, 1.0)],
        1e-14,
    );
    assert_segments(
        s.of_element(1),
        &[(0, &[], -1.0, 0.0), (2, &[], 0.0, 1.0)],
        1e-14,
    );
    assert_eq!(s.total_uncovered_length(), 0.0);
}

#[test]
fn in_an_interior_face() {
    // In the plane x = 1 between cells (0, j, k) and (1, j, k).
    let s = run(
        &box2(),
        &[
            line([1.0, 0.3, 0.5], [1.0, 1.7, 0.5]),
            line([1.0, 0.2, 0.3], [1.0, 1.8, 1.5]),
        ],
    );
    assert_segments(
        s.of_element(0),
        &[(0, &[1], -1.0, 0.0), (2, &[3], 0.0, 1.0)],
        1e-14,
    );
    // y = 1 at t = 0.5 (eta 0), z = 1 at t = 0.7 / 1.2 (eta 1/6).
    let e1 = 2.0 * 0.7 / 1.2 - 1.0;
    assert_segments(
        s.of_element(1),
        &[(0, &[1], -1.0, 0.0), (2, &[3], 0.0, e1), (6, &[7], e1, 1.0)],
        1e-13,
    );
}

#[test]
fn tangent_to_a_face_from_inside_is_one_segment() {
    // z = 1 - 0.3 eta^2 touches the face z = 1 (shared with cell 4) at eta = 0.
    let c = hermite(
        v(0.1, 0.5, 0.7),
        v(0.4, 0.0, 0.6),
        v(0.9, 0.5, 0.7),
        v(0.4, 0.0, -0.6),
    );
    assert!((c.r(0.0).z - 1.0).abs() < 1e-15);
    let s = run(&box2(), &[c]);
    assert_segments(s.of_element(0), &[(0, &[], -1.0, 1.0)], 0.0);
}

#[test]
fn tangent_to_a_face_from_outside_is_one_segment() {
    let c = hermite(
        v(0.1, 0.5, 1.3),
        v(0.4, 0.0, -0.6),
        v(0.9, 0.5, 1.3),
        v(0.4, 0.0, 0.6),
    );
    let s = run(&box2(), &[c]);
    assert_segments(s.of_element(0), &[(4, &[], -1.0, 1.0)], 0.0);
}

#[test]
fn grazing_a_face_between_samples_is_cut_twice() {
    // z = 1.01 - 0.3 eta^2 crosses z = 1 at eta = -+sqrt(0.01 / 0.3); both
    // crossings lie between the same two samples of the element.
    let c = hermite(
        v(0.1, 0.5, 0.71),
        v(0.4, 0.0, 0.6),
        v(0.9, 0.5, 0.71),
        v(0.4, 0.0, -0.6),
    );
    let e0 = (0.01f64 / 0.3).sqrt();
    let s = run(&box2(), &[c]);
    assert_segments(
        s.of_element(0),
        &[(0, &[], -1.0, -e0), (4, &[], -e0, e0), (0, &[], e0, 1.0)],
        1e-12,
    );
}

#[test]
fn grazing_a_face_by_very_little() {
    // Dips 1e-6 into the upper cell: a piece of eta length 2 sqrt(1e-6 / 0.3).
    let c = hermite(
        v(0.1, 0.5, 0.700001),
        v(0.4, 0.0, 0.6),
        v(0.9, 0.5, 0.700001),
        v(0.4, 0.0, -0.6),
    );
    let e0 = (1e-6f64 / 0.3).sqrt();
    let s = run(&box2(), &[c]);
    assert_segments(
        s.of_element(0),
        &[(0, &[], -1.0, -e0), (4, &[], -e0, e0), (0, &[], e0, 1.0)],
        1e-12,
    );
}

/// Reference segmentation of a straight line in a structured grid of n^3
/// cells on the unit cube: all plane crossings, cells from the midpoints.
fn reference_line_in_grid(a: [f64; 3], b: [f64; 3], n: usize) -> Vec<(usize, f64, f64)> {
    let mut ts = vec![0.0, 1.0];
    for d in 0..3 {
        for i in 0..=n {
            let x = i as f64 / n as f64;
            if (b[d] - a[d]).abs() > 0.0 {
                let t = (x - a[d]) / (b[d] - a[d]);
                if t > 0.0 && t < 1.0 {
                    ts.push(t);
                }
            }
        }
    }
    ts.sort_by(f64::total_cmp);
    ts.dedup_by(|x, y| (*x - *y).abs() < 1e-13);
    let mut out = Vec::new();
    for w in ts.windows(2) {
        let t = 0.5 * (w[0] + w[1]);
        let idx: Vec<usize> = (0..3)
            .map(|d| ((a[d] + t * (b[d] - a[d])) * n as f64).floor() as usize)
            .collect();
        out.push((
            idx[0] + n * (idx[1] + n * idx[2]),
            2.0 * w[0] - 1.0,
            2.0 * w[1] - 1.0,
        ));
    }
    out
}

#[test]
fn several_cells_in_one_element() {
    let (a, b) = ([0.03, 0.11, 0.07], [0.93, 0.52, 0.74]);
    let m = HexMesh::structured_box([8, 8, 8], [0.0; 3], [1.0; 3]);
    let s = run(&m, &[line(a, b)]);
    let want = reference_line_in_grid(a, b, 8);
    assert!(want.len() > 10);
    let want: Vec<(usize, &[usize], f64, f64)> =
        want.iter().map(|&(c, x, y)| (c, &[][..], x, y)).collect();
    assert_segments(s.of_element(0), &want, 1e-12);
}

#[test]
fn element_much_longer_than_the_cells() {
    let (a, b) = ([0.001, 0.013, 0.997], [0.999, 0.971, 0.002]);
    let m = HexMesh::structured_box([32, 32, 32], [0.0; 3], [1.0; 3]);
    let s = run(&m, &[line(a, b)]);
    let want = reference_line_in_grid(a, b, 32);
    assert!(want.len() > 90, "{}", want.len());
    let want: Vec<(usize, &[usize], f64, f64)> =
        want.iter().map(|&(c, x, y)| (c, &[][..], x, y)).collect();
    assert_segments(s.of_element(0), &want, 1e-12);
}

#[test]
fn elements_much_shorter_than_the_cells() {
    let s = run(
        &box2(),
        &[
            line([0.3, 0.4, 0.5], [0.3001, 0.4, 0.5]),
            line([0.99995, 0.4, 0.5], [1.00005, 0.4, 0.5]),
        ],
    );
    assert_segments(s.of_element(0), &[(0, &[], -1.0, 1.0)], 0.0);
    assert_segments(
        s.of_element(1),
        &[(0, &[], -1.0, 0.0), (1, &[], 0.0, 1.0)],
        1e-9,
    );
}

#[test]
fn partly_outside_the_mesh() {
    let s = run(&box2(), &[line([-0.5, 0.5, 0.5], [1.5, 0.5, 0.5])]);
    assert_segments(
        s.of_element(0),
        &[(0, &[], -0.5, 0.5), (1, &[], 0.5, 1.0)],
        1e-14,
    );
    assert!((s.uncovered_length[0] - 0.5).abs() < 1e-14);
}

#[test]
fn leaving_and_reentering_the_mesh() {
    // An arch z = 0.8 + 0.4 (1 - eta^2) in a mesh of height 1: outside for
    // |eta| < sqrt(0.5).
    let m = HexMesh::structured_box([2, 1, 1], [0.0; 3], [2.0, 1.0, 1.0]);
    let c = hermite(
        v(0.2, 0.5, 0.8),
        v(0.8, 0.0, 0.8),
        v(1.8, 0.5, 0.8),
        v(0.8, 0.0, -0.8),
    );
    let s = run(&m, &[c]);
    let e0 = 0.5f64.sqrt();
    assert_segments(
        s.of_element(0),
        &[(0, &[], -1.0, -e0), (1, &[], e0, 1.0)],
        1e-12,
    );
    let outside = arc_length(&c, -e0, e0);
    assert!((s.uncovered_length[0] - outside).abs() < 1e-11);
}

#[test]
fn entirely_outside_the_mesh() {
    let l = line([3.0, 0.0, 0.0], [4.0, 1.0, 0.0]);
    let s = run(&box2(), &[l]);
    assert!(s.of_element(0).is_empty());
    assert!((s.uncovered_length[0] - 2f64.sqrt()).abs() < 1e-14);
}

/// A structured mesh on the unit cube with interior nodes moved randomly by
/// up to `amp` cell sizes (faces become bilinear, not planar).
fn jittered_mesh(n: usize, amp: f64, seed: u64) -> HexMesh {
    let mut m = HexMesh::structured_box([n; 3], [0.0; 3], [1.0; 3]);
    let mut s = seed;
    let h = 1.0 / n as f64;
    for p in m.points.iter_mut() {
        if (0..3).all(|d| p[d] > 1e-12 && p[d] < 1.0 - 1e-12) {
            for d in 0..3 {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let r = ((s >> 11) as f64) / ((1u64 << 53) as f64);
                p[d] += amp * h * (2.0 * r - 1.0);
            }
        }
    }
    m
}

#[test]
fn along_an_edge_of_a_distorted_mesh() {
    // Hex edges are straight even in a distorted mesh: a beam from node to
    // node along one lies on the boundary of the 4 cells around it.
    let n = 4;
    let m = jittered_mesh(n, 0.2, 11);
    let pid = |i: usize, j: usize, k: usize| i + (n + 1) * (j + (n + 1) * k);
    let (pa, pb) = (m.points[pid(2, 2, 1)].coords, m.points[pid(2, 2, 2)].coords);
    let s = run(&m, &[Line { a: pa, b: pb }]);
    let cid = |i: usize, j: usize, k: usize| i + n * (j + n * k);
    let four = [cid(1, 1, 1), cid(2, 1, 1), cid(1, 2, 1), cid(2, 2, 1)];
    assert_segments(s.of_element(0), &[(four[0], &four[1..], -1.0, 1.0)], 0.0);
}

#[test]
fn in_a_face_of_a_distorted_mesh() {
    // The iso-line xi_1 = 0.3 of the (bilinear) face xi_0 = 1 of a cell is
    // straight: a beam along it lies in the face shared by two cells.
    let n = 4;
    let m = jittered_mesh(n, 0.2, 5);
    let cid = |i: usize, j: usize, k: usize| i + n * (j + n * k);
    let (c0, c1) = (cid(1, 2, 1), cid(2, 2, 1));
    let hex = Trilinear::of_cell(&m, c0);
    let (pa, pb) = (hex.map([1.0, 0.3, -1.0]), hex.map([1.0, 0.3, 1.0]));
    let s = run(&m, &[Line { a: pa, b: pb }]);
    assert_segments(s.of_element(0), &[(c0, &[c1], -1.0, 1.0)], 0.0);
}

#[test]
fn gauss_points_carry_eta_weights_and_arc_jacobians() {
    // Control points (0.1, 0.2, 0.3), (0.5, 0.53, 0.3), (0.78, 0.63, 0.4),
    // (0.85, 0.9, 0.8): inside the unit cube.
    let c = hermite(
        v(0.1, 0.2, 0.3),
        v(0.6, 0.5, 0.0),
        v(0.85, 0.9, 0.8),
        v(0.1, 0.4, 0.6),
    );
    let m = jittered_mesh(5, 0.15, 3);
    let curves = [c];
    let seg = run(&m, &curves);
    let ip = integration_points(&m, &curves, &seg, &ProjectParams::default()).unwrap();
    assert_eq!(ip.per_segment, 6);
    assert_eq!(ip.points.len(), 6 * seg.segments.len());
    assert!(ip.with_segments(&seg).all(|(g, p)| p.eta > g.eta_a && p.eta < g.eta_b));
    assert_eq!(ip.with_segments(&seg).count(), ip.points.len());
    let w_eta: f64 = ip.points.iter().map(|p| p.weight).sum();
    assert!(
        (w_eta - 2.0).abs() < 1e-13,
        "eta weights sum to the parameter length 2: {w_eta}"
    );
    let len: f64 = ip.points.iter().map(|p| p.arc_weight()).sum();
    let exact = arc_length(&c, -1.0, 1.0);
    // 6-point Gauss per segment on |r'| (not a polynomial): close, not exact.
    assert!((len - exact).abs() < 1e-6 * exact, "{len} vs {exact}");
    for (i, g) in seg.segments.iter().enumerate() {
        let hex = Trilinear::of_cell(&m, g.cell);
        for p in ip.of_segment(i) {
            assert!(p.eta > g.eta_a && p.eta < g.eta_b);
            assert!((hex.map(p.xi) - c.r(p.eta)).norm() < 1e-11);
            assert!(xi_max_norm(p.xi) <= 1.0 + 1e-8);
        }
    }
}

#[test]
fn grazing_a_warped_face_of_a_distorted_mesh() {
    // The iso-line xi_1 = 0.1 of the warped top face of a cell is straight;
    // lift it off the face along the normal by delta - c eta^2: the curve
    // dips through the face into the cell above near eta = -+sqrt(delta / c)
    // (approximately: the face is not flat).
    let n = 4;
    let m = jittered_mesh(n, 0.2, 21);
    let cid = |i: usize, j: usize, k: usize| i + n * (j + n * k);
    let (c0, c1) = (cid(1, 1, 1), cid(1, 1, 2));
    let hex = Trilinear::of_cell(&m, c0);
    let (a, b) = (hex.map([-0.8, 0.1, 1.0]), hex.map([0.8, 0.1, 1.0]));
    let mut nrm = (b - a)
        .cross(&hex.jacobian([0.0, 0.1, 1.0]).column(1))
        .normalize();
    if nrm.dot(&(hex.map([0.0, 0.0, 1.0]) - hex.map([0.0; 3]))) < 0.0 {
        nrm = -nrm;
    }
    let h = 0.25;
    let (delta, c) = (1e-3 * h, 0.05 * h);
    let r = |eta: f64| a + (b - a) * (0.5 * (eta + 1.0)) + nrm * (delta - c * eta * eta);
    let dr = |eta: f64| (b - a) * 0.5 - nrm * (2.0 * c * eta);
    let curve = hermite(r(-1.0), dr(-1.0), r(1.0), dr(1.0));
    let s = run(&m, &[curve]);
    let g = s.of_element(0);
    assert_eq!(
        g.iter().map(|g| g.cell).collect::<Vec<_>>(),
        vec![c0, c1, c0],
        "{:?}",
        summary(g)
    );
    let e0 = (delta / c).sqrt();
    for (cut, approx) in [(g[0].eta_b, -e0), (g[1].eta_b, e0)] {
        assert!((cut - approx).abs() < 0.02, "cut {cut} vs about {approx}");
        // The cut point lies on the face xi_2 = 1 of the lower cell.
        let xi = hex
            .inverse(&curve.r(cut), &InverseParams::default())
            .converged_xi()
            .unwrap();
        assert!((xi[2] - 1.0).abs() < 1e-10, "{xi:?}");
    }
}

#[test]
fn a_beam_along_cell_edges_is_shared_by_four_cells() {
    // docs/references.md (finite-volume facts): a vertical beam at x = 1.5, z = 0.5 in the 96 x 32 x 32
    // channel runs along cell edges shared by 4 cells; for the finite-volume
    // path each of them gets a quarter of every piece.
    let m = HexMesh::structured_box([96, 32, 32], [0.0; 3], [3.0, 1.0, 1.0]);
    let ne = 10;
    let beams: Vec<Line> = (0..ne)
        .map(|e| {
            line(
                [1.5, 0.1 + 0.08 * e as f64, 0.5],
                [1.5, 0.1 + 0.08 * (e + 1) as f64, 0.5],
            )
        })
        .collect();
    let s = run(&m, &beams);
    let mut per_cell = std::collections::BTreeMap::new();
    for g in &s.segments {
        assert_eq!(g.shared_with.len(), 3, "{g:?}");
        let len = arc_length(&beams[g.beam_element], g.eta_a, g.eta_b);
        for c in g.cells() {
            *per_cell.entry(c).or_insert(0.0) += len / (1 + g.shared_with.len()) as f64;
        }
    }
    let total: f64 = per_cell.values().sum();
    assert!((total - 0.8).abs() < 1e-14);
    // y in [0.1, 0.9] crosses rows j = 3..=28 (y = 3/32 .. 29/32): 26 rows x 4 cells.
    assert_eq!(per_cell.len(), 26 * 4);
    let full_row = 1.0 / 32.0 / 4.0;
    assert!(per_cell.values().all(|&l| l <= full_row + 1e-15));
}

#[test]
fn a_zero_length_element_is_one_empty_segment() {
    let s = run(&box2(), &[line([0.3, 0.4, 0.5], [0.3, 0.4, 0.5])]);
    assert_segments(s.of_element(0), &[(0, &[], -1.0, 1.0)], 0.0);
    assert_eq!(s.uncovered_length[0], 0.0);
}

#[test]
fn bad_candidates_are_reported_and_unsorted_ones_accepted() {
    use fbi::coupling::segment::SegmentError;
    use fbi::coupling::CandidatePair;
    let m = box2();
    let bins = CellBins::new(&m).unwrap();
    let l = [line([0.5, 0.5, 0.5], [1.5, 0.5, 0.5])];
    let p = SegmentParams::default();
    let bad = [CandidatePair {
        beam_element: 0,
        cell: 8,
    }];
    assert_eq!(
        segment(&m, &bins, &l, &bad, &p).unwrap_err(),
        SegmentError::CellOutOfRange {
            index: 0,
            cell: 8,
            n_cells: 8
        }
    );
    let bad = [CandidatePair {
        beam_element: 1,
        cell: 0,
    }];
    assert_eq!(
        segment(&m, &bins, &l, &bad, &p).unwrap_err(),
        SegmentError::ElementOutOfRange {
            index: 0,
            element: 1,
            n_elements: 1
        }
    );
    let unsorted = [
        CandidatePair {
            beam_element: 0,
            cell: 1,
        },
        CandidatePair {
            beam_element: 0,
            cell: 0,
        },
    ];
    let s = segment(&m, &bins, &l, &unsorted, &p).unwrap();
    assert_segments(
        s.of_element(0),
        &[(0, &[], -1.0, 0.0), (1, &[], 0.0, 1.0)],
        1e-15,
    );
}
