//! Curves for the coupling geometry: the [`Curve`] trait (a C1 curve on the
//! element parameter eta in [-1, 1]), its implementations for Hermite beam
//! elements and straight lines, Gauss–Legendre rules and arc lengths.
//!
//! The geometry stages need only positions, first derivatives and a
//! conservative bounding box of any piece of the curve; nothing here knows
//! about beam mechanics.

use nalgebra::Vector3;

use crate::beam::hermite::HermiteElement;
use crate::mesh::locate::Aabb;

/// A C1 curve r(eta), eta in [-1, 1] (the element parameter).
pub trait Curve: Sync {
    /// Position r(eta).
    fn r(&self, eta: f64) -> Vector3<f64>;
    /// dr/deta.
    fn dr(&self, eta: f64) -> Vector3<f64>;
    /// A box that contains r([a, b]) for -1 <= a <= b <= 1 (need not be
    /// tight, must be conservative).
    fn bound(&self, a: f64, b: f64) -> Aabb;
}

/// The cubic Bezier control points of a cubic curve restricted to [a, b]:
/// the curve lies in their convex hull.
#[inline]
pub fn cubic_bezier_points<C: Curve + ?Sized>(c: &C, a: f64, b: f64) -> [Vector3<f64>; 4] {
    let (ra, rb) = (c.r(a), c.r(b));
    let s = (b - a) / 3.0;
    [ra, ra + c.dr(a) * s, rb - c.dr(b) * s, rb]
}

impl Curve for HermiteElement {
    #[inline]
    fn r(&self, eta: f64) -> Vector3<f64> {
        HermiteElement::r(self, eta)
    }
    #[inline]
    fn dr(&self, eta: f64) -> Vector3<f64> {
        HermiteElement::dr(self, eta)
    }
    /// The Hermite centreline is a cubic polynomial: the Bezier control
    /// points of the piece bound it.
    fn bound(&self, a: f64, b: f64) -> Aabb {
        Aabb::from_points(cubic_bezier_points(self, a, b).iter())
    }
}

/// A straight line from `a` (eta = -1) to `b` (eta = 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Line {
    pub a: Vector3<f64>,
    pub b: Vector3<f64>,
}

impl Curve for Line {
    #[inline]
    fn r(&self, eta: f64) -> Vector3<f64> {
        self.a + (self.b - self.a) * (0.5 * (eta + 1.0))
    }
    #[inline]
    fn dr(&self, _eta: f64) -> Vector3<f64> {
        (self.b - self.a) * 0.5
    }
    fn bound(&self, a: f64, b: f64) -> Aabb {
        Aabb::from_points([self.r(a), self.r(b)].iter())
    }
}

impl<C: Curve + ?Sized> Curve for &C {
    fn r(&self, eta: f64) -> Vector3<f64> {
        (**self).r(eta)
    }
    fn dr(&self, eta: f64) -> Vector3<f64> {
        (**self).dr(eta)
    }
    fn bound(&self, a: f64, b: f64) -> Aabb {
        (**self).bound(a, b)
    }
}

/// A Gauss–Legendre rule on [-1, 1].
#[derive(Clone, Debug, PartialEq)]
pub struct GaussRule {
    pub points: Vec<f64>,
    pub weights: Vec<f64>,
}

impl GaussRule {
    /// The n-point Gauss–Legendre rule (exact for polynomials of degree
    /// 2n - 1); nodes ascending. `n` is clamped to at least 1.
    pub fn legendre(n: usize) -> GaussRule {
        let (points, weights) = crate::quadrature::gauss_legendre(n.max(1));
        GaussRule { points, weights }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The nodes and weights mapped to [a, b].
    pub fn on(&self, a: f64, b: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        let (m, h) = (0.5 * (a + b), 0.5 * (b - a));
        self.points
            .iter()
            .zip(self.weights.iter())
            .map(move |(&x, &w)| (m + h * x, h * w))
    }
}

/// The arc length of r([a, b]) by adaptive Gauss–Legendre quadrature of
/// |r'| to a relative accuracy of about 1e-14 (for reference values and
/// length bookkeeping, not for the coupling integrals). A curve with a
/// cusp (r' = 0) converges slowly; the bisection depth is capped at 20.
pub fn arc_length<C: Curve + ?Sized>(c: &C, a: f64, b: f64) -> f64 {
    if b <= a {
        return 0.0;
    }
    let rule = GaussRule::legendre(10);
    let q = |a: f64, b: f64| rule.on(a, b).map(|(x, w)| w * c.dr(x).norm()).sum::<f64>();
    // Bisect until two halves agree with the whole to 1e-14 of the total
    // (an absolute bound, so round-off cannot keep the recursion going).
    fn rec(q: &dyn Fn(f64, f64) -> f64, a: f64, b: f64, whole: f64, tol: f64, depth: u32) -> f64 {
        let m = 0.5 * (a + b);
        let (l, r) = (q(a, m), q(m, b));
        if depth == 0 || (l + r - whole).abs() <= tol {
            l + r
        } else {
            rec(q, a, m, l, tol, depth - 1) + rec(q, m, b, r, tol, depth - 1)
        }
    }
    let whole = q(a, b);
    rec(&q, a, b, whole, 1e-14 * whole.abs().max(1e-300), 20)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_rules_integrate_polynomials_exactly() {
        for n in 1..=12 {
            let g = GaussRule::legendre(n);
            assert!(
                (g.weights.iter().sum::<f64>() - 2.0).abs() < 1e-14,
                "n = {n}"
            );
            assert!(g.points.windows(2).all(|w| w[0] < w[1]));
            for deg in 0..2 * n {
                let exact = if deg % 2 == 1 {
                    0.0
                } else {
                    2.0 / (deg as f64 + 1.0)
                };
                let got: f64 = g.on(-1.0, 1.0).map(|(x, w)| w * x.powi(deg as i32)).sum();
                assert!(
                    (got - exact).abs() < 1e-14,
                    "n = {n}, degree {deg}: {got} vs {exact}"
                );
            }
        }
        // Mapped to [0, 3]: integral of x^2 is 9.
        let g = GaussRule::legendre(6);
        assert!((g.on(0.0, 3.0).map(|(x, w)| w * x * x).sum::<f64>() - 9.0).abs() < 1e-13);
    }

    #[test]
    fn hermite_bound_contains_the_curve() {
        let e = HermiteElement {
            d1: Vector3::new(0.0, 0.0, 0.0),
            t1: Vector3::new(1.0, 2.0, 0.0),
            d2: Vector3::new(1.0, 0.0, 0.5),
            t2: Vector3::new(0.0, -3.0, 1.0),
            length: 1.3,
        };
        for (a, b) in [(-1.0, 1.0), (-0.3, 0.2), (0.5, 0.9)] {
            let bx = Curve::bound(&e, a, b).inflated(1e-14);
            for i in 0..=100 {
                let eta = a + (b - a) * i as f64 / 100.0;
                assert!(bx.contains(&e.r(eta)), "{eta} not in bound of [{a}, {b}]");
            }
        }
    }

    #[test]
    fn arc_length_of_a_parabola_and_a_line() {
        let l = Line {
            a: Vector3::new(1.0, 2.0, 3.0),
            b: Vector3::new(4.0, 6.0, 3.0),
        };
        assert!((arc_length(&l, -1.0, 1.0) - 5.0).abs() < 1e-14);
        assert!((arc_length(&l, 0.0, 1.0) - 2.5).abs() < 1e-14);
        // A parabola z = eta^2 over x = eta: length sqrt(5) + asinh(2)/2.
        let e = HermiteElement {
            d1: Vector3::new(-1.0, 0.0, 1.0),
            t1: Vector3::new(1.0, 0.0, -2.0),
            d2: Vector3::new(1.0, 0.0, 1.0),
            t2: Vector3::new(1.0, 0.0, 2.0),
            length: 2.0,
        };
        let exact = 5f64.sqrt() + 0.5 * 2f64.asinh();
        assert!((arc_length(&e, -1.0, 1.0) - exact).abs() < 1e-13);
    }
}
