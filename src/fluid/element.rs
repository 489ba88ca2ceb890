//! The Q1-Q1 element kernel: residual and Newton Jacobian of one hex.
//!
//! Momentum (Laplacian form of the viscous term, natural condition
//! `mu du/dn - p n = t`), one-step-theta with the pressure and the
//! continuity equation fully implicit at t_{n+1}:
//!
//! ```text
//! R_M = rho (u - u_n)/dt + theta [rho (u.grad)u - f] + (1-theta) [rho (u_n.grad)u_n - f_n] + grad p
//! (w, R_M)_Galerkin with mu (grad w, theta grad u + (1-theta) grad u_n) and -(div w, p)
//!   + SUPG   sum_K (tau_M rho... ) : (tau_M (u.grad) w, R_M)_K
//!   + grad-div                    : (tau_C div w, div u)_K
//! (q, div u) + PSPG               : (tau_M / rho grad q, R_M)_K
//! ```
//!
//! R_M is the strong momentum residual without the viscous second
//! derivatives (they vanish on parallelepipeds and are dropped for Q1, as is
//! customary). `p_{n+1}` so defined approximates p(t_n + theta dt).
//!
//! Stabilisation parameters (Franca & Frey 1992 / Barrenechea & Valentin
//! 2002 in the form of Wall's thesis 1999 and 4C's
//! `Franca_Barrenechea_Valentin_Frey_Wall`), with `nu = mu/rho`, `m_k = 1/3`
//! (linear elements), reaction `sigma = 1/(theta dt)` (0 when steady), the
//! element length `h = (6 V_e / pi)^{1/3}` (diameter of the sphere of the
//! element's volume) and |u| at the Gauss point:
//!
//! ```text
//! tau_M = h^2 / ( max(4 nu / m_k, sigma h^2) + max(2 |u| h, 4 nu / m_k) )     [s]
//! tau_C = rho * min( m_k |u|^2 h^2 / (4 nu), |u| h / 2 )                       [Pa s]
//! ```
//!
//! Limits: viscous h^2 / (24 nu), advective h / (2|u|), small dt theta dt.
//! With [`TauTime::WithoutDt`] sigma is 0 in tau (4C's `..._wo_dt`): the
//! stabilisation, and so the discrete steady state, no longer depends on
//! the time step (with dt in tau, a smaller dt weakens SUPG/PSPG, and the
//! flow at the same time differs by more than the time error).
//! The Jacobian is exact, including the dependence of tau on |u| (at the
//! kinks of tau's max/min the branch taken): without that term Newton
//! contracts only linearly once SUPG/PSPG matter (measured on the obstacle
//! at h = 1/16, dt = 5e-2, Courant 0.8: about 0.1 per iteration).

use crate::mesh::{hex8_shape, hex8_shape_deriv};

/// Gauss points of the 2x2x2 rule (weights all 1): the two-point rule of
/// [`crate::quadrature`], as a constant for the kernel's unrolled loops.
pub(crate) const GAUSS2: [f64; 2] = [-0.577_350_269_189_625_8, 0.577_350_269_189_625_8];

/// Linear-element constant m_k of the stabilisation parameters.
pub const M_K: f64 = 1.0 / 3.0;

/// Whether the time step enters the stabilisation parameter tau_M.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "camelCase")]
pub enum TauTime {
    /// sigma = 1/(theta dt) in tau_M (Franca-Barrenechea-Valentin-Frey-Wall
    /// as 4C has it; the default).
    #[default]
    WithDt,
    /// sigma = 0 in tau_M: tau from viscosity and convection only.
    WithoutDt,
}

/// Everything the kernel needs besides nodal values.
#[derive(Clone, Copy, Debug)]
pub(crate) struct KernelParams {
    pub rho: f64,
    pub mu: f64,
    pub theta: f64,
    /// 1/dt, 0 for a steady solve.
    pub inv_dt: f64,
    pub supg: bool,
    pub pspg: bool,
    pub grad_div: bool,
    /// Whether tau sees the reaction 1/(theta dt).
    pub tau_time: TauTime,
    /// Full Newton linearisation (else Picard: convective velocity frozen).
    pub newton: bool,
    /// The convective term rho (u . grad) u (else unsteady Stokes: the
    /// equations are linear, SUPG vanishes and tau uses |u| = 0).
    pub convection: bool,
    /// The element length tau sees, as a factor on the volume-equivalent
    /// diameter (1, the default; [`ElementLength::factor`]).
    pub h_factor: f64,
    /// The conservative convective form rho div(u u) = rho (u.grad)u +
    /// rho u div u instead of the convective rho (u.grad)u, in the Galerkin
    /// and the strong residual: the two differ by the discrete divergence,
    /// which PSPG leaves nonzero. (4C's `CONVFORM conservative` names the
    /// same form; on 4C's two-way obstacle test this one does not move fbi
    /// towards 4C's values: `fbi verify 4c-twoway-obstacle`.)
    pub conservative: bool,
    /// tau from the velocity at the element centre (4C's `EVALUATION_TAU
    /// element_center`) instead of at each Gauss point.
    pub tau_at_centre: bool,
}

/// The element length h in tau (4C's `CHARELELENGTH_PC`): the diameter
/// of the sphere of the element's volume, `(6 V / pi)^(1/3)` (4C's
/// default `volume_equivalent_diameter`, fbi's), or the cube root of the
/// volume, `V^(1/3)` (4C's `root_of_volume`, what its FBI tests use; on a
/// cube also the stream length of a flow along an edge). The two differ
/// by the constant factor `(pi / 6)^(1/3) = 0.806`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ElementLength {
    #[default]
    VolumeEquivalentDiameter,
    RootOfVolume,
}

impl ElementLength {
    /// The factor on the volume-equivalent diameter.
    pub fn factor(self) -> f64 {
        match self {
            ElementLength::VolumeEquivalentDiameter => 1.0,
            ElementLength::RootOfVolume => (std::f64::consts::PI / 6.0).cbrt(),
        }
    }
}

impl KernelParams {
    /// The reaction tau_M sees: `1 / (theta dt)` with [`TauTime::WithDt`],
    /// 0 without it or when steady.
    #[inline]
    pub fn sigma_tau(&self) -> f64 {
        match self.tau_time {
            TauTime::WithDt if self.inv_dt > 0.0 => self.inv_dt / self.theta,
            _ => 0.0,
        }
    }
}

/// Nodal data of one element, dof order `4 a + c`.
pub(crate) struct ElementData {
    /// Node positions: the kernel reads the precomputed
    /// [`ElementGeometry`]; the test wrapper derives it from these.
    #[cfg_attr(not(test), allow(dead_code))]
    pub x: [[f64; 3]; 8],
    /// Current iterate (u, v, w, p) per node.
    pub q: [[f64; 4]; 8],
    /// Velocity at t_n.
    pub u_old: [[f64; 3]; 8],
    /// Body force (force per volume) at the 8 Gauss points: (new, old).
    pub f: [[f64; 3]; 8],
    pub f_old: [[f64; 3]; 8],
}

/// Physical Gauss point positions of an element (for body forces).
pub(crate) fn gauss_points(x: &[[f64; 3]; 8]) -> [[f64; 3]; 8] {
    let mut out = [[0.0; 3]; 8];
    let mut g = 0;
    for &c in &GAUSS2 {
        for &b in &GAUSS2 {
            for &a in &GAUSS2 {
                let n = hex8_shape([a, b, c]);
                for k in 0..8 {
                    for i in 0..3 {
                        out[g][i] += n[k] * x[k][i];
                    }
                }
                g += 1;
            }
        }
    }
    out
}

/// Shape data at one point: N, dN/dx, det J.
#[inline]
pub(crate) fn shape_at(x: &[[f64; 3]; 8], xi: [f64; 3]) -> ([f64; 8], [[f64; 3]; 8], f64) {
    let n = hex8_shape(xi);
    let dn = hex8_shape_deriv(xi);
    let mut j = [[0.0; 3]; 3];
    for k in 0..8 {
        for r in 0..3 {
            for c in 0..3 {
                j[r][c] += x[k][r] * dn[k][c];
            }
        }
    }
    let det = j[0][0] * (j[1][1] * j[2][2] - j[1][2] * j[2][1])
        - j[0][1] * (j[1][0] * j[2][2] - j[1][2] * j[2][0])
        + j[0][2] * (j[1][0] * j[2][1] - j[1][1] * j[2][0]);
    let id = 1.0 / det;
    // inv[r][c] = d xi_r / d x_c
    let inv = [
        [
            (j[1][1] * j[2][2] - j[1][2] * j[2][1]) * id,
            (j[0][2] * j[2][1] - j[0][1] * j[2][2]) * id,
            (j[0][1] * j[1][2] - j[0][2] * j[1][1]) * id,
        ],
        [
            (j[1][2] * j[2][0] - j[1][0] * j[2][2]) * id,
            (j[0][0] * j[2][2] - j[0][2] * j[2][0]) * id,
            (j[0][2] * j[1][0] - j[0][0] * j[1][2]) * id,
        ],
        [
            (j[1][0] * j[2][1] - j[1][1] * j[2][0]) * id,
            (j[0][1] * j[2][0] - j[0][0] * j[2][1]) * id,
            (j[0][0] * j[1][1] - j[0][1] * j[1][0]) * id,
        ],
    ];
    let mut dx = [[0.0; 3]; 8];
    for k in 0..8 {
        for c in 0..3 {
            dx[k][c] = dn[k][0] * inv[0][c] + dn[k][1] * inv[1][c] + dn[k][2] * inv[2][c];
        }
    }
    (n, dx, det)
}

/// What the kernel needs of an element's geometry: shape gradients and
/// Jacobian determinants at the 8 Gauss points and the element length.
/// Computed once per mesh (see [`Geometry`]).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ElementGeometry {
    pub dx: [[[f64; 3]; 8]; 8],
    pub det: [f64; 8],
    pub h: f64,
}

impl ElementGeometry {
    pub fn new(x: &[[f64; 3]; 8]) -> ElementGeometry {
        let mut dx = [[[0.0; 3]; 8]; 8];
        let mut det = [0.0; 8];
        let mut g = 0;
        for &c in &GAUSS2 {
            for &b in &GAUSS2 {
                for &a in &GAUSS2 {
                    let (_, d, j) = shape_at(x, [a, b, c]);
                    dx[g] = d;
                    det[g] = j;
                    g += 1;
                }
            }
        }
        let vol: f64 = det.iter().sum();
        ElementGeometry {
            dx,
            det,
            h: (6.0 * vol / std::f64::consts::PI).cbrt(),
        }
    }
}

/// Geometry of every cell of a mesh, shared between cells that are
/// translates of each other (all cells of a uniform structured box share
/// one entry): `of_cell[c]` indexes `classes`.
#[derive(Clone, Debug)]
pub(crate) struct Geometry {
    pub classes: Vec<ElementGeometry>,
    pub of_cell: Vec<u32>,
}

impl Geometry {
    pub fn new(points: &[nalgebra::Point3<f64>], cells: &[[usize; 8]]) -> Geometry {
        use std::collections::HashMap;
        let mut classes: Vec<ElementGeometry> = Vec::new();
        let mut edges_of: Vec<[[f64; 3]; 7]> = Vec::new();
        let mut index: HashMap<[i64; 21], u32> = HashMap::new();
        let mut of_cell = Vec::with_capacity(cells.len());
        for cell in cells {
            let x = cell.map(|n| {
                let p = points[n];
                [p.x, p.y, p.z]
            });
            let mut e = [[0.0; 3]; 7];
            let mut size: f64 = 0.0;
            for k in 1..8 {
                for i in 0..3 {
                    e[k - 1][i] = x[k][i] - x[0][i];
                    size = size.max(e[k - 1][i].abs());
                }
            }
            // A coarse key finds candidates; the edge vectors must then
            // agree to round-off (1e-13 of the cell size).
            let q = size.max(f64::MIN_POSITIVE) * 1e-9;
            let mut key = [0i64; 21];
            for k in 0..7 {
                for i in 0..3 {
                    key[3 * k + i] = (e[k][i] / q).round() as i64;
                }
            }
            let tol = 1e-13 * size;
            let found = index.get(&key).copied().filter(|&ci| {
                let f = &edges_of[ci as usize];
                (0..7).all(|k| (0..3).all(|i| (f[k][i] - e[k][i]).abs() <= tol))
            });
            let ci = match found {
                Some(ci) => ci,
                None => {
                    let ci = classes.len() as u32;
                    classes.push(ElementGeometry::new(&x));
                    edges_of.push(e);
                    index.entry(key).or_insert(ci);
                    ci
                }
            };
            of_cell.push(ci);
        }
        Geometry { classes, of_cell }
    }

    #[inline]
    pub fn of(&self, cell: usize) -> &ElementGeometry {
        &self.classes[self.of_cell[cell] as usize]
    }
}

/// Shape function values at the 8 Gauss points (the same for every element).
pub(crate) fn gauss_shape_values() -> [[f64; 8]; 8] {
    let mut out = [[0.0; 8]; 8];
    let mut g = 0;
    for &c in &GAUSS2 {
        for &b in &GAUSS2 {
            for &a in &GAUSS2 {
                out[g] = hex8_shape([a, b, c]);
                g += 1;
            }
        }
    }
    out
}

/// Element length h = (6 V / pi)^{1/3}.
#[cfg(test)]
pub(crate) fn element_length(x: &[[f64; 3]; 8]) -> f64 {
    let mut vol = 0.0;
    for &c in &GAUSS2 {
        for &b in &GAUSS2 {
            for &a in &GAUSS2 {
                vol += shape_at(x, [a, b, c]).2;
            }
        }
    }
    (6.0 * vol / std::f64::consts::PI).cbrt()
}

/// The stabilisation parameters (tau_M [s], tau_C [Pa s]) documented above.
#[inline]
pub fn tau(rho: f64, mu: f64, sigma: f64, h: f64, speed: f64) -> (f64, f64) {
    let nu = mu / rho;
    let visc = 4.0 * nu / M_K;
    let tau_m = h * h / ((sigma * h * h).max(visc) + (2.0 * speed * h).max(visc));
    let tau_c = rho * (M_K * speed * speed * h * h / (4.0 * nu)).min(0.5 * speed * h);
    (tau_m, tau_c)
}

/// The derivatives (d tau_M / d|u|, d tau_C / d|u|) of [`tau`] (one-sided
/// at the kinks of its max/min: the branch `tau` takes).
#[inline]
fn tau_speed_derivative(rho: f64, mu: f64, sigma: f64, h: f64, speed: f64) -> (f64, f64) {
    let nu = mu / rho;
    let visc = 4.0 * nu / M_K;
    let a = (sigma * h * h).max(visc);
    let b = 2.0 * speed * h;
    let dtm = if b > visc { -h * h * 2.0 * h / ((a + b) * (a + b)) } else { 0.0 };
    let dtc = if M_K * speed * speed * h * h / (4.0 * nu) < 0.5 * speed * h {
        rho * M_K * speed * h * h / (2.0 * nu)
    } else {
        rho * 0.5 * h
    };
    (dtm, dtc)
}

/// Adds the element residual `r` (32) and, if `k` is given, the Jacobian
/// `k[row][col]` (32 x 32) of one element.
#[cfg(test)]
pub(crate) fn element_kernel(
    p: &KernelParams,
    e: &ElementData,
    r: &mut [f64; 32],
    k: Option<&mut [[f64; 32]; 32]>,
) {
    let geo = ElementGeometry::new(&e.x);
    debug_assert!((geo.h - element_length(&e.x)).abs() <= 1e-14 * geo.h);
    element_kernel_with(p, e, &geo, r, k)
}

/// [`element_kernel`] with the element's geometry precomputed.
pub(crate) fn element_kernel_with(
    p: &KernelParams,
    e: &ElementData,
    geo: &ElementGeometry,
    r: &mut [f64; 32],
    mut k: Option<&mut [[f64; 32]; 32]>,
) {
    thread_local! {
        static N: [[f64; 8]; 8] = gauss_shape_values();
    }
    let shape = N.with(|n| *n);
    let h = geo.h * p.h_factor;
    let sigma_tau = p.sigma_tau();
    let (rho, mu, th) = (p.rho, p.mu, p.theta);
    let rdt = rho * p.inv_dt;
    // The element centre's velocity (N_l = 1/8 there) and speed, when tau
    // is evaluated there.
    let centre = (p.tau_at_centre && p.convection).then(|| {
        let mut u = [0.0; 3];
        for l in 0..8 {
            for i in 0..3 {
                u[i] += 0.125 * e.q[l][i];
            }
        }
        (u, (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt())
    });
    for g in 0..8 {
        let n = shape[g];
        let dx = &geo.dx[g];
        let w = geo.det[g];
        let mut u = [0.0; 3];
        let mut uo = [0.0; 3];
        let mut gu = [[0.0; 3]; 3];
        let mut guo = [[0.0; 3]; 3];
        let mut pr = 0.0;
        let mut gp = [0.0; 3];
        for l in 0..8 {
            pr += n[l] * e.q[l][3];
            for i in 0..3 {
                u[i] += n[l] * e.q[l][i];
                uo[i] += n[l] * e.u_old[l][i];
                gp[i] += e.q[l][3] * dx[l][i];
                for j in 0..3 {
                    gu[i][j] += e.q[l][i] * dx[l][j];
                    guo[i][j] += e.u_old[l][i] * dx[l][j];
                }
            }
        }
        let speed = if p.convection {
            (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt()
        } else {
            0.0
        };
        // Without convection the advective velocity is zero (Stokes).
        let cv = if p.convection { 1.0 } else { 0.0 };
        let newton = p.newton && p.convection;
        // The speed tau sees, its velocity and d u_tau / d u_b (N_b(x_g) or 1/8).
        let (speed_tau, u_tau, n_tau) = match centre {
            Some((u_c, speed_c)) => (speed_c, u_c, [0.125; 8]),
            None => (speed, u, n),
        };
        let (tau_m, tau_c) = tau(rho, mu, sigma_tau, h, speed_tau);
        let tau_m_supg = if p.supg { tau_m } else { 0.0 };
        let tau_p = if p.pspg { tau_m / rho } else { 0.0 };
        let tau_c = if p.grad_div { tau_c } else { 0.0 };
        let f = e.f[g];
        let fo = e.f_old[g];
        // Galerkin "mass + convection + force" part and strong residual.
        let mut gal = [0.0; 3];
        let mut rm = [0.0; 3];
        let div = gu[0][0] + gu[1][1] + gu[2][2];
        let div_o = guo[0][0] + guo[1][1] + guo[2][2];
        for i in 0..3 {
            let mut conv = cv * rho * (gu[i][0] * u[0] + gu[i][1] * u[1] + gu[i][2] * u[2]);
            let mut conv_o = cv * rho * (guo[i][0] * uo[0] + guo[i][1] * uo[1] + guo[i][2] * uo[2]);
            if p.conservative {
                conv += cv * rho * u[i] * div;
                conv_o += cv * rho * uo[i] * div_o;
            }
            gal[i] = rdt * (u[i] - uo[i]) + th * (conv - f[i]) + (1.0 - th) * (conv_o - fo[i]);
            rm[i] = gal[i] + gp[i];
        }
        let mut adv = [0.0; 8];
        for l in 0..8 {
            adv[l] = cv * (u[0] * dx[l][0] + u[1] * dx[l][1] + u[2] * dx[l][2]);
        }
        for l in 0..8 {
            for i in 0..3 {
                let visc = mu
                    * (dx[l][0] * (th * gu[i][0] + (1.0 - th) * guo[i][0])
                        + dx[l][1] * (th * gu[i][1] + (1.0 - th) * guo[i][1])
                        + dx[l][2] * (th * gu[i][2] + (1.0 - th) * guo[i][2]));
                r[4 * l + i] += w
                    * (n[l] * gal[i] + visc - dx[l][i] * pr
                        + tau_m_supg * adv[l] * rm[i]
                        + tau_c * dx[l][i] * div);
            }
            r[4 * l + 3] +=
                w * (n[l] * div + tau_p * (dx[l][0] * rm[0] + dx[l][1] * rm[1] + dx[l][2] * rm[2]));
        }
        let Some(k) = k.as_deref_mut() else { continue };
        if newton && speed_tau > 0.0 {
            // tau(|u|) linearised: d r / d tau times d tau / d u_b, with
            // d|u|/du_j = u_j / |u| where tau is evaluated and du/du_b = N_b
            // there.
            let (dtm, dtc) = tau_speed_derivative(rho, mu, sigma_tau, h, speed_tau);
            let dm = if p.supg { dtm } else { 0.0 };
            let dp = if p.pspg { dtm / rho } else { 0.0 };
            let dc = if p.grad_div { dtc } else { 0.0 };
            let unit = [u_tau[0] / speed_tau, u_tau[1] / speed_tau, u_tau[2] / speed_tau];
            for an in 0..8 {
                let mut s = [0.0; 4];
                for i in 0..3 {
                    s[i] = w * (dm * adv[an] * rm[i] + dc * dx[an][i] * div);
                }
                s[3] = w * dp * (dx[an][0] * rm[0] + dx[an][1] * rm[1] + dx[an][2] * rm[2]);
                for (i, si) in s.iter().enumerate() {
                    let row = &mut k[4 * an + i];
                    for bn in 0..8 {
                        for j in 0..3 {
                            row[4 * bn + j] += si * unit[j] * n_tau[bn];
                        }
                    }
                }
            }
        }
        let tr = th * rho;
        for bn in 0..8 {
            // dRM_i/du_bj = mb delta_ij + (Newton) tr N_b G_ij
            let mb = rdt * n[bn] + tr * adv[bn];
            let gb = if newton { tr * n[bn] } else { 0.0 };
            // The conservative form's tr (N_b div u delta_ij + u_i dN_b/dx_j)
            // (its second part with Newton only).
            let cons = |i: usize, j: usize| -> f64 {
                if !(p.conservative && p.convection) {
                    return 0.0;
                }
                let mut c = if newton { tr * u[i] * dx[bn][j] } else { 0.0 };
                if i == j {
                    c += tr * n[bn] * div;
                }
                c
            };
            for an in 0..8 {
                let lap = dx[an][0] * dx[bn][0] + dx[an][1] * dx[bn][1] + dx[an][2] * dx[bn][2];
                let sa = tau_m_supg * adv[an];
                for i in 0..3 {
                    let row = &mut k[4 * an + i];
                    for j in 0..3 {
                        let d_ij = gb * gu[i][j] + if i == j { mb } else { 0.0 } + cons(i, j);
                        let mut v = n[an] * d_ij + sa * d_ij + tau_c * dx[an][i] * dx[bn][j];
                        if i == j {
                            v += th * mu * lap;
                        }
                        if newton {
                            v += tau_m_supg * n[bn] * dx[an][j] * rm[i];
                        }
                        row[4 * bn + j] += w * v;
                    }
                    row[4 * bn + 3] += w * (-dx[an][i] * n[bn] + sa * dx[bn][i]);
                }
                let row = &mut k[4 * an + 3];
                for j in 0..3 {
                    let mut s = dx[an][j] * mb;
                    for i in 0..3 {
                        s += dx[an][i] * (gb * gu[i][j] + cons(i, j));
                    }
                    row[4 * bn + j] += w * (n[an] * dx[bn][j] + tau_p * s);
                }
                row[4 * bn + 3] += w * tau_p * lap;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss2_is_the_two_point_rule_of_the_quadrature_module() {
        let (x, w) = crate::quadrature::gauss_legendre(2);
        for k in 0..2 {
            assert!((x[k] - GAUSS2[k]).abs() <= f64::EPSILON, "point {k}: {} vs {}", x[k], GAUSS2[k]);
            assert!((w[k] - 1.0).abs() <= 2.0 * f64::EPSILON, "weight {k}: {}", w[k]);
        }
    }

    fn sample_element() -> ElementData {
        // A distorted hex with arbitrary nodal values.
        let mut x = crate::mesh::HEX_NODE_XI
            .map(|v| [0.5 * (v[0] + 1.0), 0.4 * (v[1] + 1.0), 0.3 * (v[2] + 1.0)]);
        x[6][0] += 0.07;
        x[2][2] -= 0.03;
        x[5][1] += 0.05;
        let mut q = [[0.0; 4]; 8];
        let mut u_old = [[0.0; 3]; 8];
        for l in 0..8 {
            for c in 0..4 {
                q[l][c] = ((l * 4 + c) as f64 * 0.37).sin() * 2.0;
            }
            for c in 0..3 {
                u_old[l][c] = ((l * 3 + c) as f64 * 0.91).cos();
            }
        }
        let f = [[0.3, -0.2, 1.0]; 8];
        ElementData {
            x,
            q,
            u_old,
            f,
            f_old: [[0.1, 0.0, -0.5]; 8],
        }
    }

    /// A fluid whose tau_M and tau_C are set by |u| at every Gauss point of
    /// the sample element (away from the kinks of their max/min).
    fn convective_params(tau_time: TauTime) -> KernelParams {
        KernelParams {
            rho: 1.3,
            mu: 0.05,
            theta: 0.5,
            inv_dt: 10.0,
            supg: true,
            pspg: true,
            grad_div: true,
            tau_time,
            newton: true,
            convection: true,
            h_factor: 1.0,
            conservative: false,
            tau_at_centre: false,
        }
    }

    /// The largest difference between the kernel's Jacobian and a central
    /// difference quotient of its residual over the columns `cols` of the
    /// sample element, relative to the largest Jacobian entry, and where.
    fn worst_fd_difference(
        p: &KernelParams,
        cols: impl Iterator<Item = usize>,
    ) -> (f64, usize, usize) {
        let mut r0 = [0.0; 32];
        let mut k = Box::new([[0.0; 32]; 32]);
        element_kernel(p, &sample_element(), &mut r0, Some(&mut k));
        let scale = k.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let h = 1e-6;
        let mut worst = (0.0f64, 0, 0);
        for col in cols {
            let mut ep = sample_element();
            let mut em = sample_element();
            ep.q[col / 4][col % 4] += h;
            em.q[col / 4][col % 4] -= h;
            let (mut rp, mut rm) = ([0.0; 32], [0.0; 32]);
            element_kernel(p, &ep, &mut rp, None);
            element_kernel(p, &em, &mut rm, None);
            for row in 0..32 {
                let d = ((rp[row] - rm[row]) / (2.0 * h) - k[row][col]).abs() / scale;
                if d > worst.0 {
                    worst = (d, row, col);
                }
            }
        }
        worst
    }

    #[test]
    fn pressure_columns_exact_in_convective_regime() {
        // tau depends on |u| but not on p: the pressure columns must
        // match a difference quotient to round-off.
        let p = convective_params(TauTime::WithDt);
        let (worst, row, col) = worst_fd_difference(&p, (3..32).step_by(4));
        assert!(worst < 1e-8, "row {row} col {col}: {worst:e}");
    }

    /// At a steady state (u = u_old, f = f_old) the residual of backward
    /// Euler has no time term left: it depends on dt only through tau, so
    /// with `withoutDt` it is the same at dt = 1 and dt = 1e-3, and with
    /// `withDt` it is not.
    #[test]
    fn tau_without_dt_makes_the_steady_residual_independent_of_dt() {
        let mut e = sample_element();
        for l in 0..8 {
            e.u_old[l] = [e.q[l][0], e.q[l][1], e.q[l][2]];
        }
        e.f_old = e.f;
        let residual = |tau_time, inv_dt| {
            let p = KernelParams {
                rho: 1.0,
                mu: 0.004,
                theta: 1.0,
                inv_dt,
                supg: true,
                pspg: true,
                grad_div: true,
                tau_time,
                newton: true,
                convection: true,
                h_factor: 1.0,
                conservative: false,
                tau_at_centre: false,
            };
            let mut r = [0.0; 32];
            element_kernel(&p, &e, &mut r, None);
            r
        };
        let diff = |a: [f64; 32], b: [f64; 32]| a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        let scale = residual(TauTime::WithDt, 1.0).iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let without = diff(residual(TauTime::WithoutDt, 1.0), residual(TauTime::WithoutDt, 1e3));
        let with = diff(residual(TauTime::WithDt, 1.0), residual(TauTime::WithDt, 1e3));
        assert!(without <= 1e-13 * scale, "withoutDt: {without:e} of {scale:e}");
        assert!(with > 1e-3 * scale, "withDt: {with:e} of {scale:e}");
    }

    #[test]
    fn jacobian_exact_with_frozen_tau() {
        // Without SUPG/grad-div and with PSPG tau set by |u|... use a fluid
        // whose tau is speed independent (viscous and reaction dominated).
        let p = KernelParams {
            rho: 1.0,
            mu: 100.0,
            theta: 1.0,
            inv_dt: 1.0,
            supg: true,
            pspg: true,
            grad_div: false,
            tau_time: TauTime::WithDt,
            newton: true,
            convection: true,
            h_factor: 1.0,
            conservative: false,
            tau_at_centre: false,
        };
        let (worst, row, col) = worst_fd_difference(&p, 0..32);
        assert!(worst < 1e-7, "row {row} col {col}: {worst:e}");
    }

    /// In the convective regime (tau_M and tau_C set by |u| at every
    /// Gauss point, away from the kinks) every column matches a difference
    /// quotient: the tau(|u|) terms are in the Jacobian.
    #[test]
    fn jacobian_exact_in_convective_regime() {
        for tau_time in [TauTime::WithDt, TauTime::WithoutDt] {
            let p = convective_params(tau_time);
            let (worst, row, col) = worst_fd_difference(&p, 0..32);
            assert!(worst < 1e-7, "{tau_time:?}: row {row} col {col}: {worst:e}");
        }
    }

    /// tau from the element centre's velocity: the Jacobian (with d tau /
    /// d u_b through the centre) matches the difference quotients.
    #[test]
    fn tau_at_centre_jacobian() {
        for conservative in [false, true] {
            let p = KernelParams {
                tau_at_centre: true,
                conservative,
                ..convective_params(TauTime::WithDt)
            };
            let (worst, row, col) = worst_fd_difference(&p, 0..32);
            assert!(worst < 1e-7, "row {row} col {col}: {worst:e}");
        }
    }

    /// The conservative convective form: its Jacobian matches the
    /// difference quotients too, and its residual differs from the
    /// convective form's by rho u div u only (zero for a divergence-free
    /// linear field).
    #[test]
    fn conservative_form_jacobian_and_residual() {
        let p = KernelParams {
            conservative: true,
            ..convective_params(TauTime::WithDt)
        };
        let (worst, row, col) = worst_fd_difference(&p, 0..32);
        assert!(worst < 1e-7, "row {row} col {col}: {worst:e}");
        // u = (y, z, x) is divergence-free: both forms agree to round-off.
        let mut e = sample_element();
        for l in 0..8 {
            let x = e.x[l];
            e.q[l] = [x[1], x[2], x[0], 0.0];
            e.u_old[l] = [x[1], x[2], x[0]];
        }
        let (mut a, mut b) = ([0.0; 32], [0.0; 32]);
        element_kernel(&p, &e, &mut a, None);
        element_kernel(&convective_params(TauTime::WithDt), &e, &mut b, None);
        let d = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(d < 1e-13, "{d:e}");
        // A compressive field u = (x, 0, 0) is not: they differ.
        for l in 0..8 {
            e.q[l] = [e.x[l][0], 0.0, 0.0, 0.0];
        }
        element_kernel(&p, &e, &mut a, None);
        element_kernel(&convective_params(TauTime::WithDt), &e, &mut b, None);
        let d = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(d > 1e-3, "{d:e}");
    }

    #[test]
    fn tau_limits() {
        let (h, rho, mu) = (0.1, 2.0, 0.5);
        let nu = mu / rho;
        let (tm, tc) = tau(rho, mu, 0.0, h, 0.0);
        assert!((tm - h * h / (24.0 * nu)).abs() < 1e-15 && tc == 0.0);
        let (tm, _) = tau(rho, mu, 0.0, h, 1e6);
        assert!((tm - h / 2e6).abs() / tm < 1e-3);
        let (tm, _) = tau(rho, mu, 1e9, h, 1.0);
        assert!((tm - 1e-9).abs() / tm < 1e-3);
    }
}
