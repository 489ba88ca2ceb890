//! Torsion-free (TF) Kirchhoff beam element (Meier, Popp, Wall 2016; 4C's
//! beam3eb): the centreline alone, axial tension and isotropic bending,
//! no torsion, for a straight stress-free reference configuration.
//!
//! With a = r_s and b = r_ss (derivatives with respect to the reference arc
//! length s; the reference is straight, so s = (l/2)(xi + 1)) the stored
//! energy per unit length is
//!
//! e(a, b) = EA/2 (|a| - 1)^2 + EI/2 |a x b|^2 / |a|^4,
//!
//! i.e. the axial strain |r'| - 1 and the curvature vector
//! kappa = r' x r'' / |r'|^2 (the rate of rotation of the unit tangent per
//! unit reference length). Writing |a x b|^2 = |a|^2 |b|^2 - (a.b)^2 turns
//! the bending term into EI/2 (B/A - C^2/A^2) with A = a.a, B = b.b,
//! C = a.b, whose gradient and Hessian in (a, b) follow by the chain rule;
//! residual and tangent are their pull-backs through the Hermite weights,
//! so the tangent is the exact (symmetric) Hessian of the discrete energy.
//!
//! Membrane locking: with the axial strain evaluated pointwise, slender
//! beams (EA L^2 / EI >> 1) lock in bending-dominated states (measured:
//! tip error 2.8e-3 L for 8 elements at k = P L^2/EI = 10, EA L^2/EI = 1e7).
//! By default the axial strain is therefore an assumed strain (Meier, Popp &
//! Wall 2015, "minimally constrained strains"; 4C's ANS_BEAM3EB):
//! eps_bar(xi) = sum_i L_i(xi) (|r'(xi_i)| - 1), quadratic Lagrange through
//! the collocation points xi_i = -1, 0, 1, and the axial energy
//! EA/2 int eps_bar^2 ds = EA/2 eps^T M_L eps with the constant 3 x 3
//! matrix M_L = int L_i L_j ds. Still an exact energy, so residual and
//! tangent remain its exact gradient and Hessian.
//!
//! Quadrature: 4 Gauss points per element (bending, and the axial term in
//! its pointwise variant; M_L exactly). The bending integrand is rational
//! in xi; 4 points integrate its straight-reference polynomial part
//! (|r''|^2, quadratic in xi) exactly and give O(h^4) tip errors in the
//! roll-up tests.

// Index loops over parallel small arrays read closer to the maths.
#![allow(clippy::needless_range_loop)]

use nalgebra::{SMatrix, SVector};

use super::centreline::{hermite_points, HermitePoint, Mat12, Vec12};
use super::hermite::HermiteElement;
use crate::quadrature;

type V6 = SVector<f64, 6>;
type M6 = SMatrix<f64, 6, 6>;

/// Section stiffnesses of a TF element.
#[derive(Clone, Copy, Debug)]
pub struct TfStiffness {
    /// Axial stiffness EA (N).
    pub ea: f64,
    /// Bending stiffness EI (N m^2).
    pub ei: f64,
}

/// One TF element: its reference geometry and precomputed quadrature data.
#[derive(Clone, Debug)]
pub struct TfElement {
    pub reference: HermiteElement,
    pub stiffness: TfStiffness,
    /// Assumed (collocated, quadratic) axial strain against membrane locking (default true).
    pub assumed_axial_strain: bool,
    points: Vec<HermitePoint>,
    /// Collocation points xi = -1, 0, 1 of the assumed axial strain.
    colloc: Vec<HermitePoint>,
    /// M_L = int L_i L_j ds over the collocation Lagrange functions.
    ml: [[f64; 3]; 3],
}

/// Number of Gauss points of the TF elastic terms.
pub const TF_GAUSS_POINTS: usize = 4;

impl TfElement {
    pub fn new(reference: HermiteElement, stiffness: TfStiffness) -> Self {
        let points = hermite_points(&reference, quadrature::gauss_legendre(TF_GAUSS_POINTS));
        let colloc = hermite_points(&reference, (vec![-1.0, 0.0, 1.0], vec![0.0; 3]));
        let mut ml = [[0.0; 3]; 3];
        for p in &points {
            let l = [
                0.5 * p.xi * (p.xi - 1.0),
                1.0 - p.xi * p.xi,
                0.5 * p.xi * (p.xi + 1.0),
            ];
            for i in 0..3 {
                for j in 0..3 {
                    ml[i][j] += p.jw * l[i] * l[j];
                }
            }
        }
        TfElement {
            reference,
            stiffness,
            assumed_axial_strain: true,
            points,
            colloc,
            ml,
        }
    }

    /// The pointwise (locking-prone) variant, for comparison.
    pub fn with_pointwise_axial_strain(mut self) -> Self {
        self.assumed_axial_strain = false;
        self
    }

    /// Axial strains |r'| - 1 at the collocation points, their unit tangents and |r'|.
    fn collocated(&self, q: &[[f64; 3]; 4]) -> [([f64; 3], f64); 3] {
        std::array::from_fn(|i| {
            let (a, _) = Self::strains(&self.colloc[i], q);
            (a, dot(a, a).sqrt())
        })
    }

    /// (a, b) = (r_s, r_ss) at a point from the 4 nodal vectors [d1, t1, d2, t2].
    fn strains(p: &HermitePoint, q: &[[f64; 3]; 4]) -> ([f64; 3], [f64; 3]) {
        let mut a = [0.0; 3];
        let mut b = [0.0; 3];
        for k in 0..4 {
            for i in 0..3 {
                a[i] += p.h1[k] * q[k][i];
                b[i] += p.h2[k] * q[k][i];
            }
        }
        let (j1, j2) = (1.0 / p.jac, 1.0 / (p.jac * p.jac));
        (a.map(|x| x * j1), b.map(|x| x * j2))
    }

    /// Stored energy of the element.
    pub fn energy(&self, q: &[[f64; 3]; 4]) -> f64 {
        let s = self.stiffness;
        let ea_pt = if self.assumed_axial_strain { 0.0 } else { s.ea };
        let mut e: f64 = self
            .points
            .iter()
            .map(|p| {
                let (a, b) = Self::strains(p, q);
                let (aa, bb, ab) = (dot(a, a), dot(b, b), dot(a, b));
                let eps = aa.sqrt() - 1.0;
                p.jw * (0.5 * ea_pt * eps * eps + 0.5 * s.ei * (bb / aa - ab * ab / (aa * aa)))
            })
            .sum();
        if self.assumed_axial_strain {
            let c = self.collocated(q);
            for i in 0..3 {
                for j in 0..3 {
                    e += 0.5 * s.ea * self.ml[i][j] * (c[i].1 - 1.0) * (c[j].1 - 1.0);
                }
            }
        }
        e
    }

    /// Internal force (energy gradient) and tangent stiffness (Hessian).
    pub fn residual_tangent(&self, q: &[[f64; 3]; 4]) -> (Vec12, Mat12) {
        let s = self.stiffness;
        let mut f = Vec12::zeros();
        let mut k = Mat12::zeros();
        let s_pt = TfStiffness {
            ea: if self.assumed_axial_strain { 0.0 } else { s.ea },
            ei: s.ei,
        };
        for p in &self.points {
            let (a, b) = Self::strains(p, q);
            let (g, h) = density_derivatives(a, b, s_pt);
            // d(a, b)/dq_k = (h1_k / J, h2_k / J^2) times the identity.
            let c: [[f64; 2]; 4] =
                std::array::from_fn(|n| [p.h1[n] / p.jac, p.h2[n] / (p.jac * p.jac)]);
            for n in 0..4 {
                for i in 0..3 {
                    f[3 * n + i] += p.jw * (c[n][0] * g[i] + c[n][1] * g[3 + i]);
                }
                for m in 0..4 {
                    for i in 0..3 {
                        for j in 0..3 {
                            let v = c[n][0] * c[m][0] * h[(i, j)]
                                + c[n][0] * c[m][1] * h[(i, 3 + j)]
                                + c[n][1] * c[m][0] * h[(3 + i, j)]
                                + c[n][1] * c[m][1] * h[(3 + i, 3 + j)];
                            k[(3 * n + i, 3 * m + j)] += p.jw * v;
                        }
                    }
                }
            }
        }
        if self.assumed_axial_strain {
            self.add_assumed_axial(q, &mut f, &mut k);
        }
        (f, k)
    }

    /// EA/2 eps^T M_L eps: gradient sum_ij EA M_ij eps_j deps_i and Hessian
    /// sum_ij EA M_ij (deps_i deps_j^T + eps_j d2eps_i).
    fn add_assumed_axial(&self, q: &[[f64; 3]; 4], f: &mut Vec12, k: &mut Mat12) {
        let ea = self.stiffness.ea;
        let c = self.collocated(q);
        // deps_i / dq (12) and d2eps_i / dq^2 (12 x 12).
        let mut de = [Vec12::zeros(); 3];
        let mut dde = [Mat12::zeros(); 3];
        for (i, p) in self.colloc.iter().enumerate() {
            let (a, n) = c[i];
            let u = [a[0] / n, a[1] / n, a[2] / n];
            let w: [f64; 4] = std::array::from_fn(|m| p.h1[m] / p.jac);
            for m in 0..4 {
                for x in 0..3 {
                    de[i][3 * m + x] = w[m] * u[x];
                }
            }
            for m in 0..4 {
                for o in 0..4 {
                    for x in 0..3 {
                        for y in 0..3 {
                            let proj = if x == y { 1.0 } else { 0.0 } - u[x] * u[y];
                            dde[i][(3 * m + x, 3 * o + y)] = w[m] * w[o] * proj / n;
                        }
                    }
                }
            }
        }
        for i in 0..3 {
            for j in 0..3 {
                let m = ea * self.ml[i][j];
                let ej = c[j].1 - 1.0;
                *f += de[i] * (m * ej);
                *k += de[i] * de[j].transpose() * m + dde[i] * (m * ej);
            }
        }
    }
}

#[inline]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Gradient (6) and Hessian (6x6) of the energy density e(a, b).
fn density_derivatives(a: [f64; 3], b: [f64; 3], s: TfStiffness) -> (V6, M6) {
    let (aa, bb, ab) = (dot(a, a), dot(b, b), dot(a, b));
    // Invariants X = (A, B, C) and their gradients / Hessians in (a, b).
    let ga = V6::new(2.0 * a[0], 2.0 * a[1], 2.0 * a[2], 0.0, 0.0, 0.0);
    let gb = V6::new(0.0, 0.0, 0.0, 2.0 * b[0], 2.0 * b[1], 2.0 * b[2]);
    let gc = V6::new(b[0], b[1], b[2], a[0], a[1], a[2]);
    let mut ha = M6::zeros();
    let mut hb = M6::zeros();
    let mut hc = M6::zeros();
    for i in 0..3 {
        ha[(i, i)] = 2.0;
        hb[(3 + i, 3 + i)] = 2.0;
        hc[(i, 3 + i)] = 1.0;
        hc[(3 + i, i)] = 1.0;
    }
    // Axial: EA/2 (sqrt(A) - 1)^2.
    let sa = aa.sqrt();
    let fa_ax = 0.5 * s.ea * (1.0 - 1.0 / sa);
    let faa_ax = 0.25 * s.ea / (aa * sa);
    // Bending: EI/2 (B/A - C^2/A^2).
    let ei = 0.5 * s.ei;
    let (a2, a3, a4) = (aa * aa, aa * aa * aa, aa * aa * aa * aa);
    let f_a = ei * (-bb / a2 + 2.0 * ab * ab / a3) + fa_ax;
    let f_b = ei / aa;
    let f_c = ei * (-2.0 * ab / a2);
    let f_aa = ei * (2.0 * bb / a3 - 6.0 * ab * ab / a4) + faa_ax;
    let f_ab = ei * (-1.0 / a2);
    let f_ac = ei * (4.0 * ab / a3);
    let f_cc = ei * (-2.0 / a2);
    let g = ga * f_a + gb * f_b + gc * f_c;
    let h = ha * f_a
        + hb * f_b
        + hc * f_c
        + ga * ga.transpose() * f_aa
        + (ga * gb.transpose() + gb * ga.transpose()) * f_ab
        + (ga * gc.transpose() + gc * ga.transpose()) * f_ac
        + gc * gc.transpose() * f_cc;
    (g, h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn element() -> TfElement {
        let r = HermiteElement::straight(Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.5, 0.0, 0.0));
        TfElement::new(r, TfStiffness { ea: 50.0, ei: 2.0 })
    }

    fn deformed() -> [[f64; 3]; 4] {
        [
            [0.01, -0.02, 0.0],
            [0.9, 0.3, -0.1],
            [1.3, 0.4, 0.2],
            [0.6, 0.8, 0.3],
        ]
    }

    fn flat(q: &[[f64; 3]; 4]) -> Vec12 {
        Vec12::from_fn(|i, _| q[i / 3][i % 3])
    }
    fn unflat(v: &Vec12) -> [[f64; 3]; 4] {
        std::array::from_fn(|k| [v[3 * k], v[3 * k + 1], v[3 * k + 2]])
    }

    #[test]
    fn reference_configuration_is_stress_free() {
        let e = element();
        let q = [[0.0; 3], [1.0, 0.0, 0.0], [1.5, 0.0, 0.0], [1.0, 0.0, 0.0]];
        let (f, _) = e.residual_tangent(&q);
        assert!(f.norm() < 1e-14);
        assert!(e.energy(&q).abs() < 1e-28);
    }

    #[test]
    fn residual_is_energy_gradient_and_tangent_its_jacobian() {
        check_derivatives(&element());
        check_derivatives(&element().with_pointwise_axial_strain());
    }

    fn check_derivatives(e: &TfElement) {
        let q = deformed();
        let (f, k) = e.residual_tangent(&q);
        let x = flat(&q);
        let h = 1e-6;
        for j in 0..12 {
            let mut xp = x;
            let mut xm = x;
            xp[j] += h;
            xm[j] -= h;
            let de = (e.energy(&unflat(&xp)) - e.energy(&unflat(&xm))) / (2.0 * h);
            assert!(
                (de - f[j]).abs() < 1e-6 * (1.0 + f[j].abs()),
                "f[{j}] {} vs {de}",
                f[j]
            );
            let (fp, _) = e.residual_tangent(&unflat(&xp));
            let (fm, _) = e.residual_tangent(&unflat(&xm));
            let col = (fp - fm) / (2.0 * h);
            for i in 0..12 {
                assert!(
                    (col[i] - k[(i, j)]).abs() < 1e-5 * (1.0 + k[(i, j)].abs()),
                    "K[{i},{j}] {} vs {}",
                    k[(i, j)],
                    col[i]
                );
            }
        }
    }

    #[test]
    fn rigid_motions_are_strain_free() {
        // A rotated and translated straight element carries no energy.
        let e = element();
        let rot = crate::beam::rotation::qexp([0.3, -0.7, 0.2]);
        let t = crate::beam::rotation::qrot(rot, [1.0, 0.0, 0.0]);
        let p2 = crate::beam::rotation::qrot(rot, [1.5, 0.0, 0.0]);
        let q = [
            [1.0, 2.0, 3.0],
            t,
            [1.0 + p2[0], 2.0 + p2[1], 3.0 + p2[2]],
            t,
        ];
        assert!(e.energy(&q).abs() < 1e-25);
        assert!(e.residual_tangent(&q).0.norm() < 1e-12);
    }
}
