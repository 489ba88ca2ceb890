//! Gauss–Legendre and Gauss–Lobatto quadrature on [-1, 1]: the one rule
//! every part of fbi integrates with (beam elements, coupling segments,
//! contact, time-function integrals, test problems).
//!
//! Rules of up to 6 points are tabulated (points and weights correctly
//! rounded); more points are computed by Newton's method on P_n, whose
//! weights can be a few ulps off the correctly rounded ones.

/// Points and weights of the n-point Gauss–Legendre rule on [-1, 1]
/// (exact for polynomials of degree 2n - 1), points ascending.
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    assert!(n > 0, "a quadrature rule needs at least one point");
    match tabulated(n) {
        Some((x, w)) => (x.to_vec(), w.to_vec()),
        None => newton(n),
    }
}

/// Three-point Gauss–Lobatto rule (Simpson): xi = -1, 0, 1.
pub fn lobatto3() -> (Vec<f64>, Vec<f64>) {
    (vec![-1.0, 0.0, 1.0], vec![1.0 / 3.0, 4.0 / 3.0, 1.0 / 3.0])
}

/// The correctly rounded rules of 1..=6 points.
fn tabulated(n: usize) -> Option<(&'static [f64], &'static [f64])> {
    Some(match n {
        1 => (&[0.0], &[2.0]),
        2 => (&[-0.577_350_269_189_625_8, 0.577_350_269_189_625_8], &[1.0, 1.0]),
        3 => (&[-0.774_596_669_241_483_4, 0.0, 0.774_596_669_241_483_4], &[5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0]),
        4 => (
            &[-0.861_136_311_594_052_6, -0.339_981_043_584_856_3, 0.339_981_043_584_856_3, 0.861_136_311_594_052_6],
            &[0.347_854_845_137_453_9, 0.652_145_154_862_546_1, 0.652_145_154_862_546_1, 0.347_854_845_137_453_9],
        ),
        5 => (
            &[-0.906_179_845_938_664, -0.538_469_310_105_683_1, 0.0, 0.538_469_310_105_683_1, 0.906_179_845_938_664],
            &[
                0.236_926_885_056_189_1,
                0.478_628_670_499_366_5,
                0.568_888_888_888_888_9,
                0.478_628_670_499_366_5,
                0.236_926_885_056_189_1,
            ],
        ),
        6 => (
            &[
                -0.932_469_514_203_152,
                -0.661_209_386_466_264_5,
                -0.238_619_186_083_196_9,
                0.238_619_186_083_196_9,
                0.661_209_386_466_264_5,
                0.932_469_514_203_152,
            ],
            &[
                0.171_324_492_379_170_3,
                0.360_761_573_048_138_6,
                0.467_913_934_572_691,
                0.467_913_934_572_691,
                0.360_761_573_048_138_6,
                0.171_324_492_379_170_3,
            ],
        ),
        _ => return None,
    })
}

/// Newton on P_n from a Chebyshev-like initial guess for each root.
fn newton(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n.div_ceil(2) {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 1 { z } else { p1 };
            let pm = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (z * pn - pm) / (z * z - 1.0);
            let dz = pn / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        x[i] = -z;
        x[n - 1 - i] = z;
        let wi = 2.0 / ((1.0 - z * z) * dp * dp);
        w[i] = wi;
        w[n - 1 - i] = wi;
    }
    if n % 2 == 1 {
        x[n / 2] = 0.0;
    }
    (x, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rules_integrate_polynomials_exactly() {
        for n in 1..=12 {
            let (x, w) = gauss_legendre(n);
            assert!((w.iter().sum::<f64>() - 2.0).abs() < 1e-14, "n = {n}");
            for deg in 0..2 * n {
                let exact = if deg % 2 == 1 { 0.0 } else { 2.0 / (deg as f64 + 1.0) };
                let q: f64 = x.iter().zip(&w).map(|(xi, wi)| wi * xi.powi(deg as i32)).sum();
                assert!((q - exact).abs() < 1e-14, "n = {n}, degree {deg}: {q} vs {exact}");
            }
            assert!(x.windows(2).all(|p| p[0] < p[1]));
        }
        let (x, w) = lobatto3();
        let q: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(2)).sum();
        assert!((q - 2.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn six_point_rule_matches_tables() {
        let (x, w) = gauss_legendre(6);
        assert!((x[5] - 0.932_469_514_203_152_1).abs() < 1e-15);
        assert!((w[3] - 0.467_913_934_572_691).abs() < 1e-15);
    }

    #[test]
    fn newton_agrees_with_the_tables_to_round_off() {
        for n in 1..=6 {
            let (tx, tw) = tabulated(n).unwrap();
            let (x, w) = newton(n);
            for k in 0..n {
                assert!((x[k] - tx[k]).abs() < 1e-15 && (w[k] - tw[k]).abs() < 2e-15, "n = {n}, point {k}");
            }
        }
    }
}
