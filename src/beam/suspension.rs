//! The fibre-suspension generator: `count` straight fibres of one length
//! placed at random, without overlap, in a box (`geometry { type
//! suspension; ... }` in beamProperties).
//!
//! Placement is random sequential addition, fibre after fibre:
//!
//! 1. Draw a direction d: the configured `direction` (aligned), or
//!    uniform on the unit sphere (random: z = 2u - 1, phi = 2 pi v).
//! 2. Draw the centre c uniformly in the box shrunk on each axis i by
//!    h_i = |d_i| L / 2 + R (L the length, R the fibre radius): the whole
//!    fibre, its section included, lies in the box. An axis where the box
//!    is narrower than 2 h_i rejects the draw.
//! 3. Accept the fibre when its centreline keeps a distance of at least
//!    2 R + gap from every fibre placed before (segment-to-segment
//!    distance); else draw again, at most `MAX_ATTEMPTS` times per fibre.
//!
//! The neighbours of step 3 come from a uniform grid of cells of edge
//! L + 2 R + gap indexed by fibre centres: two fibres closer than 2 R + gap
//! have centres closer than that edge, so only the 27 cells around the
//! new centre are searched and the cost is linear in `count`.
//!
//! Invariants: the same parameters (seed included) give the same fibres
//! bit for bit on every platform (ChaCha8 from `rand_chacha`, whose
//! stream is fixed for a seed, and only IEEE arithmetic on its output);
//! every pair of fibres keeps the distance 2 R + gap; every fibre lies in
//! the box with its radius.

use std::collections::HashMap;

use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::rotation as rot;

/// Draws of one fibre before the generator gives up (the box is too full).
pub const MAX_ATTEMPTS: usize = 10_000;

/// pi / (2 sqrt 3): the volume fraction of hexagonally packed parallel
/// cylinders, above which no placement exists (random addition jams far
/// below it, and then reports the draws it made).
const DENSEST: f64 = 0.9069;

/// How the fibres point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Orientation {
    /// Uniform on the unit sphere.
    Random,
    /// All along this unit vector.
    Aligned([f64; 3]),
}

/// The parameters of a suspension (lengths in the model's unit).
#[derive(Clone, Debug, PartialEq)]
pub struct SuspensionParams {
    pub count: usize,
    /// Length of every fibre.
    pub length: f64,
    /// Radius of the fibres' section (the overlap test and the box margin).
    pub radius: f64,
    /// Smallest distance between the surfaces of two fibres (default 0).
    pub gap: f64,
    /// Corners of the box the fibres lie in, min < max on every axis.
    pub min: [f64; 3],
    pub max: [f64; 3],
    pub orientation: Orientation,
    pub seed: u64,
}

/// One fibre's centreline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fibre {
    pub start: [f64; 3],
    pub end: [f64; 3],
}

/// Why a set of parameters gives no suspension (field, message).
#[derive(Clone, Debug, PartialEq)]
pub struct SuspensionError {
    pub field: &'static str,
    pub message: String,
}

fn err(field: &'static str, message: impl Into<String>) -> SuspensionError {
    SuspensionError {
        field,
        message: message.into(),
    }
}

impl SuspensionParams {
    /// Checks every parameter.
    pub fn check(&self) -> Result<(), SuspensionError> {
        if self.count == 0 {
            return Err(err("count", "must be >= 1"));
        }
        if !(self.length > 0.0 && self.length.is_finite()) {
            return Err(err("length", format!("must be > 0 (got {})", self.length)));
        }
        if !(self.radius > 0.0 && self.radius.is_finite()) {
            return Err(err("radius", format!("must be > 0 (got {})", self.radius)));
        }
        if !(self.gap >= 0.0 && self.gap.is_finite()) {
            return Err(err("gap", format!("must be >= 0 (got {})", self.gap)));
        }
        for c in 0..3 {
            if !(self.min[c].is_finite() && self.max[c].is_finite() && self.min[c] < self.max[c]) {
                return Err(err(
                    "region",
                    format!(
                        "min {:?} must lie below max {:?} on every axis",
                        self.min, self.max
                    ),
                ));
            }
        }
        if let Orientation::Aligned(d) = self.orientation {
            let n = rot::dot(d, d).sqrt();
            if !(n > 0.0 && n.is_finite()) {
                return Err(err("direction", "must be a non-zero vector"));
            }
            let d = rot::scalef(d, 1.0 / n);
            for c in 0..3 {
                let h = d[c].abs() * 0.5 * self.length + self.radius;
                if 2.0 * h > self.max[c] - self.min[c] {
                    return Err(err(
                        "region",
                        format!(
                            "a fibre of length {} and radius {} along {:?} does not fit: axis {c} spans {}",
                            self.length,
                            self.radius,
                            d,
                            self.max[c] - self.min[c]
                        ),
                    ));
                }
            }
        }
        let phi = self.volume_fraction();
        if phi > DENSEST {
            return Err(err(
                "count",
                format!(
                    "fibre volume fraction {phi:.3} exceeds {DENSEST:.3}, the densest packing of parallel cylinders; \
                     enlarge the region or lower count, length or radius"
                ),
            ));
        }
        Ok(())
    }

    /// Fibre volume over box volume (pi R^2 L count / V).
    pub fn volume_fraction(&self) -> f64 {
        let v: f64 = (0..3).map(|c| self.max[c] - self.min[c]).product();
        std::f64::consts::PI * self.radius * self.radius * self.length * self.count as f64 / v
    }
}

/// A uniform number in [0, 1) from the top 53 bits of one draw.
fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Places the fibres of `p` (see the module comment).
pub fn place(p: &SuspensionParams) -> Result<Vec<Fibre>, SuspensionError> {
    p.check()?;
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
    let min_dist = 2.0 * p.radius + p.gap;
    let cell = p.length + min_dist;
    let key = |c: [f64; 3]| -> [i64; 3] {
        std::array::from_fn(|i| ((c[i] - p.min[i]) / cell).floor() as i64)
    };
    let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    let mut out: Vec<Fibre> = Vec::with_capacity(p.count);
    let aligned = match p.orientation {
        Orientation::Aligned(d) => Some(rot::scalef(d, 1.0 / rot::dot(d, d).sqrt())),
        Orientation::Random => None,
    };
    for k in 0..p.count {
        let mut placed = false;
        for _ in 0..MAX_ATTEMPTS {
            let d = aligned.unwrap_or_else(|| {
                let z = 2.0 * uniform(&mut rng) - 1.0;
                let phi = 2.0 * std::f64::consts::PI * uniform(&mut rng);
                let s = (1.0 - z * z).max(0.0).sqrt();
                [s * phi.cos(), s * phi.sin(), z]
            });
            let mut c = [0.0; 3];
            let mut fits = true;
            for i in 0..3 {
                let h = d[i].abs() * 0.5 * p.length + p.radius;
                let (lo, hi) = (p.min[i] + h, p.max[i] - h);
                fits &= lo <= hi;
                c[i] = lo + (hi - lo) * uniform(&mut rng);
            }
            if !fits {
                continue;
            }
            let half = rot::scalef(d, 0.5 * p.length);
            let f = Fibre {
                start: rot::sub(c, half),
                end: rot::add(c, half),
            };
            let kc = key(c);
            let clear = (0..27).all(|n| {
                let o = [n % 3 - 1, n / 3 % 3 - 1, n / 9 - 1];
                let cell = [kc[0] + o[0], kc[1] + o[1], kc[2] + o[2]];
                grid.get(&cell).is_none_or(|list| {
                    list.iter().all(|&j| {
                        let g = &out[j as usize];
                        segment_distance(f.start, f.end, g.start, g.end) >= min_dist
                    })
                })
            });
            if clear {
                grid.entry(kc).or_default().push(out.len() as u32);
                out.push(f);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(err(
                "count",
                format!(
                    "fibre {k} of {} found no free place in {MAX_ATTEMPTS} draws: the region is too full \
                     (fibre volume fraction {:.3}); enlarge the region or lower count, radius or gap",
                    p.count,
                    p.volume_fraction()
                ),
            ));
        }
    }
    Ok(out)
}

/// The smallest distance between the segments [a0, a1] and [b0, b1]
/// (clamped closest points; parallel segments handled by the clamp).
pub fn segment_distance(a0: [f64; 3], a1: [f64; 3], b0: [f64; 3], b1: [f64; 3]) -> f64 {
    let d1 = rot::sub(a1, a0);
    let d2 = rot::sub(b1, b0);
    let r = rot::sub(a0, b0);
    let (a, e, f) = (rot::dot(d1, d1), rot::dot(d2, d2), rot::dot(d2, r));
    let (c, b) = (rot::dot(d1, r), rot::dot(d1, d2));
    let denom = a * e - b * b;
    // s on the first segment from the infinite lines (0 when parallel),
    // then t on the second, each clamped and s recomputed from t.
    let mut s = if denom > 1e-14 * a * e {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    let p = rot::add(a0, rot::scalef(d1, s));
    let q = rot::add(b0, rot::scalef(d2, t));
    let d = rot::sub(p, q);
    rot::dot(d, d).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(count: usize, orientation: Orientation) -> SuspensionParams {
        SuspensionParams {
            count,
            length: 0.1,
            radius: 0.005,
            gap: 0.0,
            min: [0.2, 0.1, 0.1],
            max: [2.8, 0.9, 0.9],
            orientation,
            seed: 7,
        }
    }

    /// Every pair by brute force: no overlap, all inside with the radius.
    fn check_fibres(p: &SuspensionParams, fibres: &[Fibre]) {
        assert_eq!(fibres.len(), p.count);
        for (i, f) in fibres.iter().enumerate() {
            let d = rot::sub(f.end, f.start);
            assert!((rot::dot(d, d).sqrt() - p.length).abs() < 1e-12);
            for q in [f.start, f.end] {
                for c in 0..3 {
                    assert!(
                        q[c] >= p.min[c] + p.radius - 1e-12 && q[c] <= p.max[c] - p.radius + 1e-12,
                        "{q:?}"
                    );
                }
            }
            for g in &fibres[i + 1..] {
                assert!(segment_distance(f.start, f.end, g.start, g.end) >= 2.0 * p.radius + p.gap);
            }
        }
    }

    #[test]
    fn random_fibres_do_not_overlap_and_lie_in_the_box() {
        let p = params(2000, Orientation::Random);
        let fibres = place(&p).unwrap();
        check_fibres(&p, &fibres);
        // Random orientation: the mean of d_i^2 is 1/3 on each axis.
        for c in 0..3 {
            let m: f64 = fibres
                .iter()
                .map(|f| ((f.end[c] - f.start[c]) / p.length).powi(2))
                .sum::<f64>()
                / fibres.len() as f64;
            assert!((m - 1.0 / 3.0).abs() < 0.03, "axis {c}: {m}");
        }
    }

    #[test]
    fn aligned_fibres_follow_the_direction_and_a_seed_repeats_bit_for_bit() {
        let mut p = params(500, Orientation::Aligned([2.0, 0.0, 0.0]));
        p.gap = 0.01;
        let a = place(&p).unwrap();
        check_fibres(&p, &a);
        assert!(a
            .iter()
            .all(|f| f.start[1] == f.end[1] && f.start[2] == f.end[2]));
        assert_eq!(a, place(&p).unwrap());
        p.seed = 8;
        assert_ne!(a, place(&p).unwrap());
    }

    #[test]
    fn a_full_box_and_bad_values_are_named() {
        let mut p = params(10, Orientation::Random);
        p.min = [0.0; 3];
        p.max = [0.12, 0.12, 0.12];
        p.radius = 0.02;
        assert_eq!(place(&p).unwrap_err().field, "count");
        let mut p = params(10, Orientation::Aligned([0.0, 0.0, 1.0]));
        p.max[2] = 0.15;
        assert_eq!(place(&p).unwrap_err().field, "region");
        let mut p = params(10, Orientation::Random);
        p.length = -1.0;
        assert_eq!(place(&p).unwrap_err().field, "length");
        let p = params(10, Orientation::Aligned([0.0; 3]));
        assert_eq!(place(&p).unwrap_err().field, "direction");
    }

    #[test]
    fn segment_distance_of_known_configurations() {
        // Crossing at right angles 1 apart; parallel and offset; end to end.
        assert!(
            (segment_distance(
                [-1.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, -1.0, 1.0],
                [0.0, 1.0, 1.0]
            ) - 1.0)
                .abs()
                < 1e-15
        );
        assert!(
            (segment_distance([0.0; 3], [1.0, 0.0, 0.0], [0.5, 0.3, 0.0], [1.5, 0.3, 0.0]) - 0.3)
                .abs()
                < 1e-15
        );
        assert!(
            (segment_distance([0.0; 3], [1.0, 0.0, 0.0], [3.0, 0.0, 0.0], [4.0, 0.0, 0.0]) - 2.0)
                .abs()
                < 1e-15
        );
    }
}
