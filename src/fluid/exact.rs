//! Exact solutions used by the fluid verifications
//! (`docs/references.md`, section Fluid).

use std::f64::consts::PI;

use nalgebra::{Point3, Vector3};

/// Ethier & Steinman (1994) exact unsteady 3D Navier–Stokes solution,
/// a = pi/4, d = pi/2, rho = 1, kinematic viscosity `nu`.
#[derive(Clone, Copy, Debug)]
pub struct EthierSteinman {
    pub nu: f64,
}

const A: f64 = PI / 4.0;
const D: f64 = PI / 2.0;

impl EthierSteinman {
    pub fn velocity(&self, x: &Point3<f64>, t: f64) -> Vector3<f64> {
        let (x, y, z) = (x.x, x.y, x.z);
        let g = (-D * D * self.nu * t).exp();
        Vector3::new(
            -A * ((A * x).exp() * (A * y + D * z).sin() + (A * z).exp() * (A * x + D * y).cos())
                * g,
            -A * ((A * y).exp() * (A * z + D * x).sin() + (A * x).exp() * (A * y + D * z).cos())
                * g,
            -A * ((A * z).exp() * (A * x + D * y).sin() + (A * y).exp() * (A * z + D * x).cos())
                * g,
        )
    }

    /// Kinematic pressure p / rho.
    pub fn pressure(&self, x: &Point3<f64>, t: f64) -> f64 {
        let (x, y, z) = (x.x, x.y, x.z);
        let g = (-2.0 * D * D * self.nu * t).exp();
        -(A * A / 2.0)
            * ((2.0 * A * x).exp()
                + (2.0 * A * y).exp()
                + (2.0 * A * z).exp()
                + 2.0 * (A * x + D * y).sin() * (A * z + D * x).cos() * (A * (y + z)).exp()
                + 2.0 * (A * y + D * z).sin() * (A * x + D * y).cos() * (A * (z + x)).exp()
                + 2.0 * (A * z + D * x).sin() * (A * y + D * z).cos() * (A * (x + y)).exp())
            * g
    }
}

/// Flow rate of Poiseuille flow through the square duct [-a, a]^2 driven by
/// the pressure gradient G = -dp/dx, dynamic viscosity `mu` (series to n = 199).
pub fn duct_flow_rate(a: f64, g: f64, mu: f64) -> f64 {
    let s: f64 = (1..200)
        .step_by(2)
        .map(|n| (n as f64 * PI / 2.0).tanh() / (n as f64).powi(5))
        .sum();
    4.0 * a.powi(4) * g / (3.0 * mu) * (1.0 - 192.0 / PI.powi(5) * s)
}

/// Axial velocity of square-duct Poiseuille flow at (y, z).
pub fn duct_velocity(a: f64, g: f64, mu: f64, y: f64, z: f64) -> f64 {
    let mut s = 0.0;
    for n in (1..200).step_by(2) {
        let nf = n as f64;
        let sign = if (n - 1) / 2 % 2 == 0 { 1.0 } else { -1.0 };
        // cosh ratio written to avoid overflow for large n.
        let ratio = ((nf * PI * z / (2.0 * a)).abs() - nf * PI / 2.0).exp()
            * (1.0 + (-nf * PI * z.abs() / a).exp())
            / (1.0 + (-nf * PI).exp());
        s += sign * (1.0 - ratio) * (nf * PI * y / (2.0 * a)).cos() / nf.powi(3);
    }
    16.0 * a * a * g / (mu * PI.powi(3)) * s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[allow(clippy::approx_constant)] // the reference spot value is -pi/4 to 6 digits
    fn ethier_steinman_spot_values() {
        let es = EthierSteinman { nu: 1.0 };
        let u = es.velocity(&Point3::origin(), 0.0);
        assert!((u - Vector3::repeat(-0.785398)).norm() < 1e-6);
        assert!((es.pressure(&Point3::origin(), 0.0) + 0.925275).abs() < 1e-6);
        let x = Point3::new(0.5, 0.5, 0.5);
        assert!((es.velocity(&x, 0.1) - Vector3::repeat(-1.187434)).norm() < 2e-6);
        assert!((es.pressure(&x, 0.1) + 2.114998).abs() < 1e-6);
    }

    #[test]
    fn ethier_steinman_is_divergence_free() {
        let es = EthierSteinman { nu: 0.3 };
        let x = Point3::new(0.2, -0.4, 0.7);
        let h = 1e-5;
        let mut div = 0.0;
        for i in 0..3 {
            let mut xp = x;
            let mut xm = x;
            xp[i] += h;
            xm[i] -= h;
            div += (es.velocity(&xp, 0.2)[i] - es.velocity(&xm, 0.2)[i]) / (2.0 * h);
        }
        assert!(div.abs() < 1e-8, "div = {div}");
    }

    #[test]
    fn duct_reference_numbers() {
        assert!((duct_flow_rate(1.0, 1.0, 1.0) - 0.5623081).abs() < 1e-6);
        assert!((duct_velocity(1.0, 1.0, 1.0, 0.0, 0.0) - 0.2946854).abs() < 1e-6);
        assert!(duct_velocity(1.0, 1.0, 1.0, 1.0, 0.3).abs() < 1e-12);
        assert!(duct_velocity(1.0, 1.0, 1.0, 0.2, 1.0).abs() < 1e-12);
    }
}
