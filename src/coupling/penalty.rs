//! Penalty coupling matrices from Gauss points on beam segments.
//!
//! The penalty functional eps/2 * int |v_f(r(s)) - v_b(s)|^2 ds, discretised
//! with trilinear fluid shape functions N_k and Hermite beam shape functions
//! H_j, gives scalar matrices (each entry acts on 3-vectors as `value * I3`):
//!
//! K_FF(k, l) = int N_k N_l ds,  K_FB(k, j) = int N_k H_j ds,  K_BB(i, j) = int H_i H_j ds,
//!
//! with K_BF = K_FB^T. The fluid gets the force eps (K_FF v_f - K_FB v_b)
//! and eps K_FF in its Jacobian; the beam gets the external force
//! eps (K_BF v_f - K_BB v_b).
//!
//! Indices: fluid entries are mesh point ids; beam entries are *vector DoF*
//! ids, one per 3-vector of the Hermite centreline (nodal position or nodal
//! tangent), as returned by the caller's `element_dofs` map.

use nalgebra::Vector3;

use super::project::IntegrationPoints;
use super::section::SectionLines;
use super::segment::Segmentation;
use crate::beam::hermite::HermiteElement;
use crate::mesh::{hex8_shape, HexMesh};

/// One Gauss point of the coupling line integral.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CouplingPoint {
    /// Beam element the point lies on.
    pub element: usize,
    /// Beam element parameter in [-1, 1].
    pub eta: f64,
    /// Fluid cell containing the point, and the local coordinates there.
    pub cell: usize,
    pub xi: [f64; 3],
    /// Quadrature weight including the arc-length Jacobian ds/deta.
    pub weight: f64,
}

/// The coupling points of a segmentation's Gauss points (weights in arc
/// length). The segmentation is of `lines.curves` (the centreline in the
/// line model, the perimeter lines in the cross-section model, see
/// [`super::section`]); each point goes to its line's centreline element
/// with [`SectionLines::arc_weight`]. In the FEM path a segment on a face
/// shared by several cells is integrated once, in its owner cell: N_k is
/// continuous across faces, so the owner's shape functions give the same
/// integrals.
pub fn coupling_points(
    segmentation: &Segmentation,
    points: &IntegrationPoints,
    lines: &SectionLines,
    centre: &[HermiteElement],
) -> Vec<CouplingPoint> {
    points
        .with_segments(segmentation)
        .map(|(s, p)| CouplingPoint {
            element: lines.element[s.beam_element],
            eta: p.eta,
            cell: s.cell,
            xi: p.xi,
            weight: lines.arc_weight(centre, s.beam_element, p.eta, p.weight),
        })
        .collect()
}

/// A sparse scalar matrix as sorted, merged (row, col, value) triplets.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ScalarTriplets {
    pub entries: Vec<(usize, usize, f64)>,
}

impl ScalarTriplets {
    fn from_unsorted(mut raw: Vec<(usize, usize, f64)>) -> Self {
        raw.sort_unstable_by_key(|&(r, c, _)| (r, c));
        let mut entries: Vec<(usize, usize, f64)> = Vec::with_capacity(raw.len());
        for (r, c, v) in raw {
            match entries.last_mut() {
                Some(last) if last.0 == r && last.1 == c => last.2 += v,
                _ => entries.push((r, c, v)),
            }
        }
        ScalarTriplets { entries }
    }

    /// y += A x for 3-vector-valued x, y (A acting as `value * I3`).
    pub fn mul_add(&self, x: &[Vector3<f64>], y: &mut [Vector3<f64>]) {
        for &(r, c, v) in &self.entries {
            y[r] += x[c] * v;
        }
    }

    /// y += A^T x.
    pub fn mul_add_transpose(&self, x: &[Vector3<f64>], y: &mut [Vector3<f64>]) {
        for &(r, c, v) in &self.entries {
            y[c] += x[r] * v;
        }
    }

    /// Sum of all entries (for K_FF: the coupled length).
    pub fn sum(&self) -> f64 {
        self.entries.iter().map(|e| e.2).sum()
    }
}

/// K_FF, K_FB, K_BB of one configuration of the beams.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PenaltyMatrices {
    pub k_ff: ScalarTriplets,
    pub k_fb: ScalarTriplets,
    pub k_bb: ScalarTriplets,
}

/// Integrates the penalty matrices over coupling points.
///
/// `elements[e]` is the Hermite curve of beam element `e` (only its length
/// enters the shape functions); `element_dofs(e)` its 4 vector DoF ids
/// [d1, t1, d2, t2].
pub fn assemble(
    mesh: &HexMesh,
    elements: &[HermiteElement],
    element_dofs: impl Fn(usize) -> [usize; 4],
    points: &[CouplingPoint],
) -> PenaltyMatrices {
    let mut ff = Vec::with_capacity(points.len() * 64);
    let mut fb = Vec::with_capacity(points.len() * 32);
    let mut bb = Vec::with_capacity(points.len() * 16);
    for p in points {
        let n = hex8_shape(p.xi);
        let nodes = &mesh.cells[p.cell];
        let h = elements[p.element].weights(p.eta);
        let dofs = element_dofs(p.element);
        for a in 0..8 {
            let wa = p.weight * n[a];
            for b in 0..8 {
                ff.push((nodes[a], nodes[b], wa * n[b]));
            }
            for j in 0..4 {
                fb.push((nodes[a], dofs[j], wa * h[j]));
            }
        }
        for i in 0..4 {
            for j in 0..4 {
                bb.push((dofs[i], dofs[j], p.weight * h[i] * h[j]));
            }
        }
    }
    PenaltyMatrices {
        k_ff: ScalarTriplets::from_unsorted(ff),
        k_fb: ScalarTriplets::from_unsorted(fb),
        k_bb: ScalarTriplets::from_unsorted(bb),
    }
}

impl PenaltyMatrices {
    /// The constraint residual on the fluid nodes, g = K_FF v_f - K_FB v_b.
    pub fn fluid_residual(&self, v_f: &[Vector3<f64>], v_b: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        let mut g = vec![Vector3::zeros(); v_f.len()];
        self.k_ff.mul_add(v_f, &mut g);
        let mut kb = vec![Vector3::zeros(); v_f.len()];
        self.k_fb.mul_add(v_b, &mut kb);
        for (gi, ki) in g.iter_mut().zip(&kb) {
            *gi -= ki;
        }
        g
    }

    /// The beam-side residual h = K_BF v_f - K_BB v_b (the beam force is eps h).
    pub fn beam_residual(&self, v_f: &[Vector3<f64>], v_b: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        let mut h = vec![Vector3::zeros(); v_b.len()];
        self.k_fb.mul_add_transpose(v_f, &mut h);
        let mut kb = vec![Vector3::zeros(); v_b.len()];
        self.k_bb.mul_add(v_b, &mut kb);
        for (hi, ki) in h.iter_mut().zip(&kb) {
            *hi -= ki;
        }
        h
    }

    /// The L2 norm of the constraint violation, ||K_FF v_f - K_FB v_b||.
    pub fn violation(&self, v_f: &[Vector3<f64>], v_b: &[Vector3<f64>]) -> f64 {
        self.fluid_residual(v_f, v_b)
            .iter()
            .map(|g| g.norm_squared())
            .sum::<f64>()
            .sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight beam element along x at y = z = 0.3 through a single unit
    /// cell, integrated with 6 Gauss points per its length.
    fn one_cell_setup() -> (HexMesh, Vec<HermiteElement>, Vec<CouplingPoint>) {
        let mesh = HexMesh::structured_box([1, 1, 1], [0.0; 3], [1.0; 3]);
        let e = HermiteElement::straight(Vector3::new(0.0, 0.3, 0.3), Vector3::new(1.0, 0.3, 0.3));
        let (x, w) = crate::quadrature::gauss_legendre(6);
        let points = x
            .iter()
            .zip(&w)
            .map(|(&eta, &wt)| {
                let r = e.r(eta);
                CouplingPoint {
                    element: 0,
                    eta,
                    cell: 0,
                    xi: [2.0 * r.x - 1.0, 2.0 * r.y - 1.0, 2.0 * r.z - 1.0],
                    weight: wt * e.dr(eta).norm(),
                }
            })
            .collect();
        (mesh, vec![e], points)
    }

    #[test]
    fn kff_sums_to_coupled_length() {
        let (mesh, els, pts) = one_cell_setup();
        let m = assemble(&mesh, &els, |_| [0, 1, 2, 3], &pts);
        assert!((m.k_ff.sum() - 1.0).abs() < 1e-12, "{}", m.k_ff.sum());
        // K_BB restricted to the position functions integrates H^d_1 + H^d_2 = 1 as well.
        let pos: f64 = m
            .k_bb
            .entries
            .iter()
            .filter(|e| e.0 % 2 == 0 && e.1 % 2 == 0)
            .map(|e| e.2)
            .sum();
        assert!((pos - 1.0).abs() < 1e-12);
    }

    #[test]
    fn matching_rigid_translation_has_no_violation() {
        let (mesh, els, pts) = one_cell_setup();
        let m = assemble(&mesh, &els, |_| [0, 1, 2, 3], &pts);
        let c = Vector3::new(0.2, -1.0, 0.5);
        let v_f = vec![c; mesh.n_points()];
        // Rigid translation: nodal positions move with c, tangents do not change.
        let v_b = vec![c, Vector3::zeros(), c, Vector3::zeros()];
        assert!(m.violation(&v_f, &v_b) < 1e-13);
        let h = m.beam_residual(&v_f, &v_b);
        assert!(h.iter().all(|x| x.norm() < 1e-13));
        // A mismatch gives a fluid force whose total is (v_f - v_b) * length.
        let v_b0 = vec![Vector3::zeros(); 4];
        let g = m.fluid_residual(&v_f, &v_b0);
        let total: Vector3<f64> = g.iter().sum();
        assert!((total - c).norm() < 1e-12);
    }
}
