//! The element residual of [`super::element`] for [`LANES`] cells at once,
//! one cell per SIMD lane.
//!
//! A residual assembly (no Jacobian) runs twice per time step, and the
//! scalar kernel is compute-bound: one cell at a time it leaves three of
//! four AVX2 lanes idle. Here every quantity of the Gauss-point loop holds
//! one value per cell, and with AVX2 the lane loops are one vector
//! instruction each. Each lane does the scalar kernel's arithmetic in the
//! scalar kernel's order (Rust never fuses `a * b + c`), so the residual is
//! bit-identical to [`super::element::element_kernel_with`] (tested).

use super::element::{gauss_shape_values, tau, ElementGeometry, KernelParams};

/// Cells per call.
pub(crate) const LANES: usize = 4;

/// One value per lane.
type V = [f64; LANES];

/// Nodal data of [`LANES`] elements, lane-minor (dof order as
/// [`super::element::ElementData`]).
pub(crate) struct LaneData {
    /// (u, v, w, p) of node a: `q[a][c][lane]`.
    pub q: [[V; 4]; 8],
    /// Velocity at t_n.
    pub u_old: [[V; 3]; 8],
    /// Body force at the 8 Gauss points, new and old time.
    pub f: [[V; 3]; 8],
    pub f_old: [[V; 3]; 8],
}

impl LaneData {
    pub fn zero() -> LaneData {
        LaneData {
            q: [[[0.0; LANES]; 4]; 8],
            u_old: [[[0.0; LANES]; 3]; 8],
            f: [[[0.0; LANES]; 3]; 8],
            f_old: [[[0.0; LANES]; 3]; 8],
        }
    }
}

/// Whether the lanes compute the residual of `p`: the convective form with
/// tau at the Gauss points only (other options take the scalar kernel).
pub(crate) fn handles(p: &KernelParams) -> bool {
    !p.conservative && !p.tau_at_centre
}

/// Adds the element residuals of the lanes' cells to `r[dof][lane]`.
pub(crate) fn residual_lanes(
    p: &KernelParams,
    d: &LaneData,
    geo: [&ElementGeometry; LANES],
    r: &mut [V; 32],
) {
    #[cfg(target_arch = "x86_64")]
    if crate::linalg::bsr::has_avx2_fma() {
        // SAFETY: the CPU has the features enabled for this function.
        unsafe { residual_avx2(p, d, geo, r) };
        return;
    }
    residual_body(p, d, geo, r);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn residual_avx2(
    p: &KernelParams,
    d: &LaneData,
    geo: [&ElementGeometry; LANES],
    r: &mut [V; 32],
) {
    residual_body(p, d, geo, r);
}

#[inline(always)]
fn residual_body(p: &KernelParams, d: &LaneData, geo: [&ElementGeometry; LANES], r: &mut [V; 32]) {
    thread_local! {
        static N: [[f64; 8]; 8] = gauss_shape_values();
    }
    let shape = N.with(|n| *n);
    let sigma_tau = p.sigma_tau();
    let (rho, mu, th) = (p.rho, p.mu, p.theta);
    let rdt = rho * p.inv_dt;
    let cv = if p.convection { 1.0 } else { 0.0 };
    let cvr = cv * rho;
    let oth = 1.0 - th;
    for g in 0..8 {
        let n = shape[g];
        let mut dx = [[[0.0; LANES]; 3]; 8];
        let mut w = [0.0; LANES];
        for k in 0..LANES {
            let gk = geo[k];
            w[k] = gk.det[g];
            for l in 0..8 {
                for i in 0..3 {
                    dx[l][i][k] = gk.dx[g][l][i];
                }
            }
        }
        let mut u = [[0.0; LANES]; 3];
        let mut uo = [[0.0; LANES]; 3];
        let mut gu = [[[0.0; LANES]; 3]; 3];
        let mut guo = [[[0.0; LANES]; 3]; 3];
        let mut pr = [0.0; LANES];
        let mut gp = [[0.0; LANES]; 3];
        for l in 0..8 {
            let nl = n[l];
            let q = &d.q[l];
            let qo = &d.u_old[l];
            for k in 0..LANES {
                pr[k] += nl * q[3][k];
            }
            for i in 0..3 {
                for k in 0..LANES {
                    u[i][k] += nl * q[i][k];
                    uo[i][k] += nl * qo[i][k];
                    gp[i][k] += q[3][k] * dx[l][i][k];
                }
                for j in 0..3 {
                    for k in 0..LANES {
                        gu[i][j][k] += q[i][k] * dx[l][j][k];
                        guo[i][j][k] += qo[i][k] * dx[l][j][k];
                    }
                }
            }
        }
        let mut tau_m_supg = [0.0; LANES];
        let mut tau_p = [0.0; LANES];
        let mut tau_c = [0.0; LANES];
        for k in 0..LANES {
            let speed = if p.convection {
                (u[0][k] * u[0][k] + u[1][k] * u[1][k] + u[2][k] * u[2][k]).sqrt()
            } else {
                0.0
            };
            let (tm, tc) = tau(rho, mu, sigma_tau, geo[k].h * p.h_factor, speed);
            tau_m_supg[k] = if p.supg { tm } else { 0.0 };
            tau_p[k] = if p.pspg { tm / rho } else { 0.0 };
            tau_c[k] = if p.grad_div { tc } else { 0.0 };
        }
        let f = &d.f[g];
        let fo = &d.f_old[g];
        let mut gal = [[0.0; LANES]; 3];
        let mut rm = [[0.0; LANES]; 3];
        for i in 0..3 {
            for k in 0..LANES {
                let conv = cvr * (gu[i][0][k] * u[0][k] + gu[i][1][k] * u[1][k] + gu[i][2][k] * u[2][k]);
                let conv_o =
                    cvr * (guo[i][0][k] * uo[0][k] + guo[i][1][k] * uo[1][k] + guo[i][2][k] * uo[2][k]);
                gal[i][k] = rdt * (u[i][k] - uo[i][k]) + th * (conv - f[i][k]) + oth * (conv_o - fo[i][k]);
                rm[i][k] = gal[i][k] + gp[i][k];
            }
        }
        let mut div = [0.0; LANES];
        for k in 0..LANES {
            div[k] = gu[0][0][k] + gu[1][1][k] + gu[2][2][k];
        }
        for l in 0..8 {
            let mut adv = [0.0; LANES];
            for k in 0..LANES {
                adv[k] = cv * (u[0][k] * dx[l][0][k] + u[1][k] * dx[l][1][k] + u[2][k] * dx[l][2][k]);
            }
            for i in 0..3 {
                for k in 0..LANES {
                    let visc = mu
                        * (dx[l][0][k] * (th * gu[i][0][k] + oth * guo[i][0][k])
                            + dx[l][1][k] * (th * gu[i][1][k] + oth * guo[i][1][k])
                            + dx[l][2][k] * (th * gu[i][2][k] + oth * guo[i][2][k]));
                    r[4 * l + i][k] += w[k]
                        * (n[l] * gal[i][k] + visc - dx[l][i][k] * pr[k]
                            + tau_m_supg[k] * adv[k] * rm[i][k]
                            + tau_c[k] * dx[l][i][k] * div[k]);
                }
            }
            for k in 0..LANES {
                r[4 * l + 3][k] += w[k]
                    * (n[l] * div[k]
                        + tau_p[k]
                            * (dx[l][0][k] * rm[0][k] + dx[l][1][k] * rm[1][k] + dx[l][2][k] * rm[2][k]));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fluid::element::{element_kernel_with, ElementData, TauTime};

    /// Four distorted cells with different nodal data in each lane give,
    /// lane by lane, the scalar kernel's residual bit for bit, with and
    /// without convection and for each tau variant.
    #[test]
    fn lanes_are_the_scalar_kernel_bit_for_bit() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let corners = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1.0, 1.0, 1.0],
            [0.0, 1.0, 1.0],
        ];
        let cells: Vec<ElementData> = (0..LANES)
            .map(|_| {
                let x = corners.map(|c| c.map(|v| 0.1 * (v + 0.15 * rnd())));
                ElementData {
                    x,
                    q: [[0.0; 4]; 8].map(|_| [rnd(), rnd(), rnd(), rnd()]),
                    u_old: [[0.0; 3]; 8].map(|_| [rnd(), rnd(), rnd()]),
                    f: [[0.0; 3]; 8].map(|_| [rnd(), rnd(), rnd()]),
                    f_old: [[0.0; 3]; 8].map(|_| [rnd(), rnd(), rnd()]),
                }
            })
            .collect();
        let geos: Vec<ElementGeometry> = cells.iter().map(|e| ElementGeometry::new(&e.x)).collect();
        let mut d = LaneData::zero();
        for (k, e) in cells.iter().enumerate() {
            for a in 0..8 {
                for c in 0..4 {
                    d.q[a][c][k] = e.q[a][c];
                }
                for c in 0..3 {
                    d.u_old[a][c][k] = e.u_old[a][c];
                    d.f[a][c][k] = e.f[a][c];
                    d.f_old[a][c][k] = e.f_old[a][c];
                }
            }
        }
        for (convection, tau_time, theta, inv_dt) in [
            (true, TauTime::WithDt, 0.5, 1e3),
            (true, TauTime::WithoutDt, 1.0, 20.0),
            (false, TauTime::WithDt, 0.5, 1e3),
            (true, TauTime::WithDt, 1.0, 0.0),
        ] {
            let p = KernelParams {
                rho: 1.3,
                mu: 0.004,
                theta,
                inv_dt,
                supg: true,
                pspg: true,
                grad_div: true,
                tau_time,
                newton: true,
                convection,
                h_factor: if convection { 1.0 } else { 0.806 },
                conservative: false,
                tau_at_centre: false,
            };
            let mut lanes = [[0.0; LANES]; 32];
            residual_lanes(&p, &d, [&geos[0], &geos[1], &geos[2], &geos[3]], &mut lanes);
            for (k, e) in cells.iter().enumerate() {
                let mut r = [0.0; 32];
                element_kernel_with(&p, e, &geos[k], &mut r, None);
                for i in 0..32 {
                    assert_eq!(
                        lanes[i][k].to_bits(),
                        r[i].to_bits(),
                        "lane {k} dof {i}: {} vs {} (convection {convection})",
                        lanes[i][k],
                        r[i]
                    );
                }
            }
        }
    }
}
