//! Simo–Reissner (SR) beam element with a Hermite centreline and a
//! 3-noded objective triad interpolation (4C's beam3r "herm2line3";
//! Crisfield & Jelenić 1999, Meier's thesis).
//!
//! Element DoFs (21, local order): d1, t1, d2, t2 (centreline, 12), then
//! the spatial rotation increments of the triad nodes 1 (xi = -1), 2
//! (xi = +1) and 3 (the midpoint, triad only).
//!
//! Triad field: reference triad Lambda_r = Lambda_3 (for three nodes the
//! two "middle" nodes of Crisfield–Jelenić coincide), local rotation
//! vectors psi_i = log(Lambda_r^T Lambda_i), Lagrange-interpolated
//! psi(xi) = sum L_i psi_i, Lambda(xi) = Lambda_r exp(psi(xi)). The
//! interpolation is objective and path independent.
//!
//! Strains (material): Gamma = Lambda^T r' - E1, K = T(psi)^T psi', both
//! relative to their values in the reference configuration; stored energy
//! 1/2 (Gamma-Gamma0).C_F(Gamma-Gamma0) + 1/2 (K-K0).C_M(K-K0) with
//! C_F = diag(EA, GA2, GA3), C_M = diag(GIT, EI2, EI3).
//!
//! Quadrature (as 4C): the Gamma terms with 3-point Lobatto (reduced, against
//! shear/membrane locking), the curvature terms with 3-point Gauss, the
//! rotational inertia with 3-point Gauss, the centreline mass with 4-point
//! Gauss (exact).
//!
//! Residual and tangent: the residual is the derivative of the stored energy
//! (plus the rotational inertia virtual work) with respect to spatial
//! virtual rotations exp(eps) Lambda_i (a 9-slot forward dual) and the
//! explicit centreline variation; the tangent differentiates that residual
//! along all 21 Newton increment directions (q <- exp(Delta) q for the
//! triads) at once with an outer 21-slot dual.
//! Both are therefore exact derivatives of the discrete equations (the
//! tangent is not symmetric away from equilibrium, as for every
//! multiplicative rotation update).
//!
//! Rotational inertia (time integration): the Lie-group generalized-alpha
//! of Brüls, Cardona & Arnold (2012) applied at each inertia Gauss point to
//! the interpolated triad, with material angular velocity W and
//! acceleration A: h Delta = log(Lambda_n^T Lambda_{n+1}) with
//! Delta = W_n + h (1/2 - beta) a_n + h beta a_{n+1}, W_{n+1} = W_n +
//! h (1 - gamma) a_n + h gamma a_{n+1}, (1 - alpha_m) a_{n+1} + alpha_m a_n =
//! (1 - alpha_f) A_{n+1} + alpha_f A_n; inertia moment (spatial)
//! Lambda (C_rho A + W x C_rho W) at t_{n+1}.

// Index loops over parallel small arrays read closer to the maths.
#![allow(clippy::needless_range_loop)]

use nalgebra::{SMatrix, SVector};

use super::ad::{Dual, Real};
use super::centreline::{hermite_points, HermitePoint};
use super::hermite::HermiteElement;
use crate::quadrature;
use super::rotation::*;

/// Number of element DoFs.
pub const SR_DOFS: usize = 21;
pub type Vec21 = SVector<f64, SR_DOFS>;
pub type Mat21 = SMatrix<f64, SR_DOFS, SR_DOFS>;

/// Section properties of an SR element.
#[derive(Clone, Copy, Debug)]
pub struct SrSection {
    /// [EA, GA2, GA3] (N).
    pub c_f: [f64; 3],
    /// [GIT, EI2, EI3] (N m^2).
    pub c_m: [f64; 3],
    /// Mass moments of inertia per unit length [rho (I2+I3), rho I2, rho I3] (kg m).
    pub c_rho: [f64; 3],
}

/// Generalized-alpha parameters and step size as the element needs them.
#[derive(Clone, Copy, Debug)]
pub struct LieAlpha {
    pub h: f64,
    pub alpha_m: f64,
    pub alpha_f: f64,
    pub beta: f64,
    pub gamma: f64,
}

/// Rotational state at one inertia Gauss point at the last converged step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GpRotState {
    pub q: Quat<f64>,
    /// Material angular velocity W.
    pub w: [f64; 3],
    /// Material angular acceleration A = dW/dt.
    pub wdot: [f64; 3],
    /// Generalized-alpha auxiliary acceleration.
    pub a: [f64; 3],
}

#[derive(Clone, Debug)]
struct TriadPoint {
    hp: HermitePoint,
    l: [f64; 3],
    dl: [f64; 3],
}

/// One SR element: reference geometry, section and quadrature data.
#[derive(Clone, Debug)]
pub struct SrElement {
    pub reference: HermiteElement,
    pub section: SrSection,
    /// Initial (stress-free) triads of nodes 1, 2, 3.
    pub q0: [Quat<f64>; 3],
    force_pts: Vec<TriadPoint>,
    moment_pts: Vec<TriadPoint>,
    inertia_pts: Vec<TriadPoint>,
    gamma0: Vec<[f64; 3]>,
    kappa0: Vec<[f64; 3]>,
}

/// Lagrange functions of the triad nodes at xi = -1, +1, 0 and their xi-derivatives.
fn lagrange3(xi: f64) -> ([f64; 3], [f64; 3]) {
    (
        [0.5 * xi * (xi - 1.0), 0.5 * xi * (xi + 1.0), 1.0 - xi * xi],
        [xi - 0.5, xi + 0.5, -2.0 * xi],
    )
}

fn triad_points(reference: &HermiteElement, rule: (Vec<f64>, Vec<f64>)) -> Vec<TriadPoint> {
    hermite_points(reference, rule)
        .into_iter()
        .map(|hp| {
            let (l, dl) = lagrange3(hp.xi);
            TriadPoint { hp, l, dl }
        })
        .collect()
}

/// Centreline derivative r' (w.r.t. reference arc length) at a point.
#[inline]
fn r_s<T: Real>(p: &HermitePoint, cl: &[V3<T>; 4]) -> V3<T> {
    let mut a = [T::cst(0.0); 3];
    for k in 0..4 {
        for i in 0..3 {
            a[i] += cl[k][i] * (p.h1[k] / p.jac);
        }
    }
    a
}

#[inline]
fn r_val<T: Real>(p: &HermitePoint, cl: &[V3<T>; 4]) -> V3<T> {
    let mut a = [T::cst(0.0); 3];
    for k in 0..4 {
        for i in 0..3 {
            a[i] += cl[k][i] * p.h0[k];
        }
    }
    a
}

/// The interpolated triad field of one element for given nodal triads.
struct TriadField<T> {
    qr: Quat<T>,
    psi: [V3<T>; 2],
}

impl<T: Real> TriadField<T> {
    fn new(q: &[Quat<T>; 3]) -> Self {
        let qr = q[2];
        let rc = qconj(qr);
        TriadField {
            qr,
            psi: [qlog(qmul(rc, q[0])), qlog(qmul(rc, q[1]))],
        }
    }
    fn psi_at(&self, l: &[f64; 3]) -> V3<T> {
        std::array::from_fn(|i| self.psi[0][i] * l[0] + self.psi[1][i] * l[1])
    }
    fn quat(&self, p: &TriadPoint) -> Quat<T> {
        qmul(self.qr, qexp(self.psi_at(&p.l)))
    }
    fn curvature(&self, p: &TriadPoint) -> V3<T> {
        let psi = self.psi_at(&p.l);
        let inv = 1.0 / p.hp.jac;
        let dpsi = self.psi_at(&[p.dl[0] * inv, p.dl[1] * inv, p.dl[2] * inv]);
        dexp_t_apply(psi, dpsi)
    }
}

impl SrElement {
    /// An element from its reference centreline and initial nodal triads.
    pub fn new(reference: HermiteElement, section: SrSection, q0: [Quat<f64>; 3]) -> Self {
        let force_pts = triad_points(&reference, quadrature::lobatto3());
        let moment_pts = triad_points(&reference, quadrature::gauss_legendre(3));
        let inertia_pts = triad_points(&reference, quadrature::gauss_legendre(3));
        let mut e = SrElement {
            reference,
            section,
            q0,
            force_pts,
            moment_pts,
            inertia_pts,
            gamma0: vec![],
            kappa0: vec![],
        };
        let cl = e.reference_centreline();
        let field = TriadField::new(&q0);
        e.gamma0 = e
            .force_pts
            .iter()
            .map(|p| sub(qrot_t(field.quat(p), r_s(&p.hp, &cl)), [1.0, 0.0, 0.0]))
            .collect();
        e.kappa0 = e.moment_pts.iter().map(|p| field.curvature(p)).collect();
        e
    }

    /// The reference nodal vectors [d1, t1, d2, t2].
    pub fn reference_centreline(&self) -> [[f64; 3]; 4] {
        let r = &self.reference;
        [r.d1.into(), r.t1.into(), r.d2.into(), r.t2.into()]
    }

    /// Number of inertia Gauss points (the length of the rotational state).
    pub fn n_inertia_points(&self) -> usize {
        self.inertia_pts.len()
    }

    /// Triads at the inertia points for nodal triads `q`.
    pub fn inertia_point_triads(&self, q: &[Quat<f64>; 3]) -> Vec<Quat<f64>> {
        let f = TriadField::new(q);
        self.inertia_pts.iter().map(|p| f.quat(p)).collect()
    }

    /// Interpolated triad at xi.
    pub fn triad_at(&self, q: &[Quat<f64>; 3], xi: f64) -> Quat<f64> {
        let (l, dl) = lagrange3(xi);
        let hp = HermitePoint {
            xi,
            jw: 0.0,
            jac: 1.0,
            h0: [0.0; 4],
            h1: [0.0; 4],
            h2: [0.0; 4],
        };
        TriadField::new(q).quat(&TriadPoint { hp, l, dl })
    }

    /// Stored elastic energy.
    pub fn energy(&self, cl: &[[f64; 3]; 4], q: &[Quat<f64>; 3]) -> f64 {
        self.elastic_energy(cl, q)
    }

    /// Rotational kinetic energy 1/2 int W.C_rho W ds of a rotational state.
    pub fn rotational_kinetic_energy(&self, states: &[GpRotState]) -> f64 {
        let c = self.section.c_rho;
        self.inertia_pts
            .iter()
            .zip(states)
            .map(|(p, s)| {
                0.5 * p.hp.jw
                    * (c[0] * s.w[0] * s.w[0] + c[1] * s.w[1] * s.w[1] + c[2] * s.w[2] * s.w[2])
            })
            .sum()
    }

    /// Rotational angular momentum int Lambda C_rho W ds (spatial) of a rotational state.
    pub fn rotational_momentum(&self, states: &[GpRotState]) -> [f64; 3] {
        let c = self.section.c_rho;
        let mut h = [0.0; 3];
        for (p, s) in self.inertia_pts.iter().zip(states) {
            let m = qrot(s.q, [c[0] * s.w[0], c[1] * s.w[1], c[2] * s.w[2]]);
            for i in 0..3 {
                h[i] += p.hp.jw * m[i];
            }
        }
        h
    }

    fn elastic_energy<T: Real>(&self, cl: &[V3<T>; 4], q: &[Quat<T>; 3]) -> T {
        let s = &self.section;
        let field = TriadField::new(q);
        let mut e = T::cst(0.0);
        for (p, g0) in self.force_pts.iter().zip(&self.gamma0) {
            let g = sub(
                qrot_t(field.quat(p), r_s(&p.hp, cl)),
                [T::cst(1.0 + g0[0]), T::cst(g0[1]), T::cst(g0[2])],
            );
            e += (g[0] * g[0] * s.c_f[0] + g[1] * g[1] * s.c_f[1] + g[2] * g[2] * s.c_f[2])
                * (0.5 * p.hp.jw);
        }
        for (p, k0) in self.moment_pts.iter().zip(&self.kappa0) {
            let k = sub(field.curvature(p), v3c(*k0));
            e += (k[0] * k[0] * s.c_m[0] + k[1] * k[1] * s.c_m[1] + k[2] * k[2] * s.c_m[2])
                * (0.5 * p.hp.jw);
        }
        e
    }

    /// The residual in the scalar type `S` (f64 for the residual itself,
    /// `Dual<f64, 21>` seeded with the Newton increments for the tangent).
    ///
    /// Rotation rows: derivative of the stored energy plus the rotational
    /// inertia virtual work with respect to spatial virtual rotations
    /// exp(eps) Lambda_i, by a 9-slot inner dual. Centreline rows: the
    /// explicit variation int (H' / J)^T Lambda C_F (Gamma - Gamma0) ds.
    fn residual_generic<S: Real>(
        &self,
        cl: &[V3<S>; 4],
        q: &[Quat<S>; 3],
        dynamics: Option<(&LieAlpha, &[GpRotState])>,
    ) -> [S; SR_DOFS] {
        type D<S> = Dual<S, 9>;
        let s = &self.section;
        let q_d: [Quat<D<S>>; 3] = std::array::from_fn(|k| {
            let e = |i: usize| D::variable(S::cst(0.0), 3 * k + i) * 0.5;
            qmul([D::cst(1.0), e(0), e(1), e(2)], q[k].map(D::constant))
        });
        let field = TriadField::new(&q_d);
        let mut out = [S::cst(0.0); SR_DOFS];
        let mut pe = D::<S>::cst(0.0);
        for (p, g0) in self.force_pts.iter().zip(&self.gamma0) {
            let rs = r_s(&p.hp, cl);
            let qp = field.quat(p);
            let g = sub(
                qrot_t(qp, rs.map(D::constant)),
                [D::cst(1.0 + g0[0]), D::cst(g0[1]), D::cst(g0[2])],
            );
            pe += (g[0] * g[0] * s.c_f[0] + g[1] * g[1] * s.c_f[1] + g[2] * g[2] * s.c_f[2])
                * (0.5 * p.hp.jw);
            let fm = [g[0].v * s.c_f[0], g[1].v * s.c_f[1], g[2].v * s.c_f[2]];
            let fs = qrot(qp.map(|x| x.v), fm);
            for k in 0..4 {
                let w = p.hp.jw * p.hp.h1[k] / p.hp.jac;
                for i in 0..3 {
                    out[3 * k + i] += fs[i] * w;
                }
            }
        }
        for (p, k0) in self.moment_pts.iter().zip(&self.kappa0) {
            let k = sub(field.curvature(p), v3c(*k0));
            pe += (k[0] * k[0] * s.c_m[0] + k[1] * k[1] * s.c_m[1] + k[2] * k[2] * s.c_m[2])
                * (0.5 * p.hp.jw);
        }
        if let Some((ga, states)) = dynamics {
            let c = s.c_rho;
            for (p, st) in self.inertia_pts.iter().zip(states) {
                let qd = field.quat(p);
                let qv: Quat<S> = qd.map(|x| x.v);
                let m = inertia_moment(ga, st, qv, c);
                // Spatial virtual rotation at the point: 2 vec(q(eps) conj(q)).
                let w = qmul(qd, qconj(qv.map(D::constant)));
                let th = [w[1] * 2.0, w[2] * 2.0, w[3] * 2.0];
                pe += (th[0] * D::constant(m[0])
                    + th[1] * D::constant(m[1])
                    + th[2] * D::constant(m[2]))
                    * p.hp.jw;
            }
        }
        out[12..].copy_from_slice(&pe.d);
        out
    }

    /// Residual (elastic + rotational inertia) at the configuration.
    pub fn residual(
        &self,
        cl: &[[f64; 3]; 4],
        q: &[Quat<f64>; 3],
        dynamics: Option<(&LieAlpha, &[GpRotState])>,
    ) -> Vec21 {
        let r = self.residual_generic(cl, q, dynamics);
        Vec21::from_fn(|i, _| r[i])
    }

    /// Residual and its consistent tangent with respect to the DoF increments
    /// (additive for the centreline, q <- exp(Delta) q for the triads), in one
    /// pass with all 21 increment directions as dual slots.
    pub fn residual_tangent(
        &self,
        cl: &[[f64; 3]; 4],
        q: &[Quat<f64>; 3],
        dynamics: Option<(&LieAlpha, &[GpRotState])>,
    ) -> (Vec21, Mat21) {
        type O = Dual<f64, SR_DOFS>;
        let cl_o: [V3<O>; 4] =
            std::array::from_fn(|k| std::array::from_fn(|i| O::variable(cl[k][i], 3 * k + i)));
        let q_o: [Quat<O>; 3] = std::array::from_fn(|n| {
            let e = |c: usize| O::variable(0.0, 12 + 3 * n + c) * 0.5;
            qmul([O::cst(1.0), e(0), e(1), e(2)], q[n].map(O::constant))
        });
        let r = self.residual_generic(&cl_o, &q_o, dynamics);
        (
            Vec21::from_fn(|i, _| r[i].v),
            Mat21::from_fn(|i, j| r[i].d[j]),
        )
    }

    /// Rotational state at the inertia points after a converged step.
    pub fn advance_rotational_state(
        &self,
        q: &[Quat<f64>; 3],
        ga: &LieAlpha,
        states: &mut [GpRotState],
    ) {
        let field = TriadField::new(q);
        for (p, st) in self.inertia_pts.iter().zip(states.iter_mut()) {
            let qn = field.quat(p);
            let (w, wdot, a) = lie_alpha_update(ga, st, qn);
            *st = GpRotState { q: qn, w, wdot, a };
        }
    }

    /// Stress resultants at the moment points: (xi, spatial force, spatial moment) for output.
    pub fn centreline_point(&self, cl: &[[f64; 3]; 4], xi: f64) -> [f64; 3] {
        let hp = HermitePoint {
            xi,
            jw: 0.0,
            jac: 1.0,
            h0: self.reference.weights(xi),
            h1: [0.0; 4],
            h2: [0.0; 4],
        };
        r_val(&hp, cl)
    }
}

/// Lie-group generalized-alpha update at one point: (W, A, a) at n+1.
fn lie_alpha_update<S: Real>(
    ga: &LieAlpha,
    st: &GpRotState,
    q_new: Quat<S>,
) -> ([S; 3], [S; 3], [S; 3]) {
    let dth = qlog(qmul(qconj(st.q.map(S::cst)), q_new));
    let h = ga.h;
    let a_new: [S; 3] = std::array::from_fn(|i| {
        (dth[i] / h - st.w[i] - st.a[i] * ((0.5 - ga.beta) * h)) / (ga.beta * h)
    });
    let w: [S; 3] = std::array::from_fn(|i| {
        a_new[i] * (h * ga.gamma) + st.w[i] + st.a[i] * (h * (1.0 - ga.gamma))
    });
    let wdot: [S; 3] = std::array::from_fn(|i| {
        (a_new[i] * (1.0 - ga.alpha_m) + st.a[i] * ga.alpha_m - st.wdot[i] * ga.alpha_f)
            / (1.0 - ga.alpha_f)
    });
    (w, wdot, a_new)
}

/// Spatial inertia moment Lambda (C_rho A + W x C_rho W) at n+1.
fn inertia_moment<S: Real>(ga: &LieAlpha, st: &GpRotState, q_new: Quat<S>, c: [f64; 3]) -> V3<S> {
    let (w, wdot, _) = lie_alpha_update(ga, st, q_new);
    let jw = [w[0] * c[0], w[1] * c[1], w[2] * c[2]];
    let gyro = cross(w, jw);
    let m = [
        wdot[0] * c[0] + gyro[0],
        wdot[1] * c[1] + gyro[1],
        wdot[2] * c[2] + gyro[2],
    ];
    qrot(q_new, m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn section() -> SrSection {
        SrSection {
            c_f: [100.0, 40.0, 30.0],
            c_m: [2.0, 3.0, 4.0],
            c_rho: [0.5, 0.2, 0.3],
        }
    }

    fn element() -> SrElement {
        let r = HermiteElement::straight(Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.2, 0.0, 0.0));
        let q0 = triad_from_tangent([1.0, 0.0, 0.0], None);
        SrElement::new(r, section(), [q0, q0, q0])
    }

    fn deformed() -> ([[f64; 3]; 4], [Quat<f64>; 3]) {
        let cl = [
            [0.01, -0.02, 0.0],
            [0.9, 0.3, -0.1],
            [1.1, 0.4, 0.2],
            [0.6, 0.8, 0.3],
        ];
        let q = [
            qexp([0.1, 0.2, 0.3]),
            qexp([-0.4, 0.5, 0.9]),
            qexp([0.2, 0.3, 0.5]),
        ];
        (cl, q)
    }

    /// Applies an increment: additive on the centreline, exp(Delta) q on the triads.
    fn perturb(
        cl: &[[f64; 3]; 4],
        q: &[Quat<f64>; 3],
        j: usize,
        h: f64,
    ) -> ([[f64; 3]; 4], [Quat<f64>; 3]) {
        let mut cl = *cl;
        let mut q = *q;
        if j < 12 {
            cl[j / 3][j % 3] += h;
        } else {
            let mut v = [0.0; 3];
            v[(j - 12) % 3] = h;
            q[(j - 12) / 3] = qmul(qexp(v), q[(j - 12) / 3]);
        }
        (cl, q)
    }

    #[test]
    fn reference_configuration_is_stress_free() {
        let e = element();
        let cl = e.reference_centreline();
        let f = e.residual(&cl, &e.q0, None);
        assert!(f.norm() < 1e-12, "{}", f.norm());
    }

    #[test]
    fn residual_is_energy_derivative() {
        let e = element();
        let (cl, q) = deformed();
        let f = e.residual(&cl, &q, None);
        let h = 1e-6;
        for j in 0..SR_DOFS {
            let (cp, qp) = perturb(&cl, &q, j, h);
            let (cm, qm) = perturb(&cl, &q, j, -h);
            let fd = (e.energy(&cp, &qp) - e.energy(&cm, &qm)) / (2.0 * h);
            assert!(
                (fd - f[j]).abs() < 1e-6 * (1.0 + f[j].abs()),
                "f[{j}] {} vs {fd}",
                f[j]
            );
        }
    }

    fn check_tangent(e: &SrElement, dynamics: Option<(&LieAlpha, &[GpRotState])>) {
        let (cl, q) = deformed();
        let (f, k) = e.residual_tangent(&cl, &q, dynamics);
        assert!((f - e.residual(&cl, &q, dynamics)).norm() < 1e-12 * (1.0 + f.norm()));
        let h = 1e-6;
        for j in 0..SR_DOFS {
            let (cp, qp) = perturb(&cl, &q, j, h);
            let (cm, qm) = perturb(&cl, &q, j, -h);
            let col = (e.residual(&cp, &qp, dynamics) - e.residual(&cm, &qm, dynamics)) / (2.0 * h);
            for i in 0..SR_DOFS {
                let tol = 1e-6 * (1.0 + k.column(j).amax());
                assert!(
                    (col[i] - k[(i, j)]).abs() < tol,
                    "K[{i},{j}] {} vs fd {}",
                    k[(i, j)],
                    col[i]
                );
            }
        }
    }

    #[test]
    fn static_tangent_matches_finite_differences() {
        check_tangent(&element(), None);
    }

    #[test]
    fn dynamic_tangent_matches_finite_differences() {
        let e = element();
        let ga = LieAlpha {
            h: 0.05,
            alpha_m: 0.2,
            alpha_f: 0.4,
            beta: 0.3025,
            gamma: 0.7,
        };
        let (_, q) = deformed();
        // Last step's triads: slightly different from the current ones, with some velocity.
        let qn = [
            qmul(qexp([0.01, -0.02, 0.03]), q[0]),
            qmul(qexp([0.02, 0.0, -0.01]), q[1]),
            qmul(qexp([-0.01, 0.01, 0.02]), q[2]),
        ];
        let states: Vec<GpRotState> = e
            .inertia_point_triads(&qn)
            .into_iter()
            .map(|qq| GpRotState {
                q: qq,
                w: [0.3, -0.2, 0.5],
                wdot: [0.1, 0.4, -0.3],
                a: [0.2, 0.1, 0.0],
            })
            .collect();
        check_tangent(&e, Some((&ga, &states)));
    }

    #[test]
    fn rigid_rotation_is_strain_free_and_objective() {
        let e = element();
        let (cl, q) = deformed();
        let rot = qexp([0.7, -1.1, 0.4]);
        let cl2 = cl.map(|v| qrot(rot, v));
        let q2 = q.map(|qq| qmul(rot, qq));
        let (e1, e2) = (e.energy(&cl, &q), e.energy(&cl2, &q2));
        assert!((e1 - e2).abs() < 1e-12 * e1, "{e1} vs {e2}");
        let mut cl0 = e.reference_centreline().map(|v| qrot(rot, v));
        cl0[0] = add(cl0[0], [1.0, 2.0, 3.0]);
        cl0[2] = add(cl0[2], [1.0, 2.0, 3.0]);
        let q0 = e.q0.map(|qq| qmul(rot, qq));
        assert!(e.energy(&cl0, &q0).abs() < 1e-24);
    }
}
