//! Verifications of the penalty coupling (`fbi verify penalty-*`,
//! `fbi verify lattice-segments`, `fbi verify fibre-shear`).
//!
//! One worked example per file; the case-copy helpers they share are in
//! [`crate::verify::cases`]. The coupling-cost benchmark lives in
//! [`crate::bench::scenes`].

mod fibre_shear;
mod fourc;
mod lattice_segments;
mod penalty_fiber;
mod penalty_obstacle;

pub use fibre_shear::fibre_shear;
pub use fourc::*;
pub use lattice_segments::*;
pub use penalty_fiber::*;
pub use penalty_obstacle::*;

/// Least-squares slope of log y against log x.
pub fn log_slope(x: &[f64], y: &[f64]) -> f64 {
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    linear_fit(&lx, &ly).0
}

/// Least-squares (slope, intercept) of y against x.
pub fn linear_fit(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let num: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let den: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let slope = num / den;
    (slope, my - slope * mx)
}
