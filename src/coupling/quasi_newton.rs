//! Interface quasi-Newton with an inverse Jacobian from least squares,
//! IQN-ILS (Degroote, Bathe & Vierendeels 2009; the default of preCICE), for
//! a fixed point x = H(x) whose loop gain is close to one, where Aitken's
//! single factor stalls.
//!
//! With x~_k = H(x_k) and r_k = x~_k - x_k, the differences of the last
//! iterations of the step, V = [r_k - r_{k-1}, ...] and
//! W = [x~_k - x~_{k-1}, ...], give the least-squares coefficients
//! c = argmin |V c + r_k| and the update x_{k+1} = x~_k + W c. The first
//! iteration of a step relaxes by a constant factor unless columns of
//! earlier steps are kept (`reuse` > 0: the interface Jacobian changes
//! little from step to step, so they start the step with a good inverse).
//! Columns whose QR diagonal is tiny (nearly dependent on newer ones) are
//! dropped, newest kept first.

use nalgebra::{DMatrix, DVector};

/// The state of one step's quasi-Newton loop.
#[derive(Clone, Debug)]
pub struct InterfaceQuasiNewton {
    omega0: f64,
    /// x~ and r of the previous iterations, oldest first.
    history: Vec<(Vec<f64>, Vec<f64>)>,
    /// At most this many difference columns of the current step (default 30).
    max_columns: usize,
    /// Difference columns (V, W) of the last `reuse` steps, newest first.
    old: Vec<Vec<(DVector<f64>, DVector<f64>)>>,
    reuse: usize,
}

/// Relative size of a QR diagonal below which a column is dropped.
const FILTER: f64 = 1e-10;

impl InterfaceQuasiNewton {
    /// `omega0`: relaxation of the first iteration; `reuse`: steps whose
    /// columns are kept.
    pub fn new(omega0: f64, reuse: usize) -> Self {
        InterfaceQuasiNewton {
            omega0,
            history: Vec::new(),
            max_columns: 30,
            old: Vec::new(),
            reuse,
        }
    }

    /// Ends a step: its columns join the kept ones, the history is cleared.
    pub fn next_step(&mut self) {
        if self.reuse > 0 {
            let cols = self.columns();
            if !cols.is_empty() {
                self.old.insert(0, cols);
                self.old.truncate(self.reuse);
            }
        }
        self.history.clear();
    }

    /// The current step's difference columns, newest first.
    fn columns(&self) -> Vec<(DVector<f64>, DVector<f64>)> {
        let Some(m) = self.history.len().checked_sub(1) else {
            return Vec::new();
        };
        let newest = &self.history[m];
        let n = newest.0.len();
        (0..m)
            .rev()
            .map(|i| {
                let old = &self.history[i];
                (
                    DVector::from_iterator(n, newest.1.iter().zip(&old.1).map(|(a, b)| a - b)),
                    DVector::from_iterator(n, newest.0.iter().zip(&old.0).map(|(a, b)| a - b)),
                )
            })
            .collect()
    }

    /// Given x_k and its residual r_k = H(x_k) - x_k, replaces x by x_{k+1}.
    pub fn update(&mut self, x: &mut [f64], r: &[f64]) {
        let tilde: Vec<f64> = x.iter().zip(r).map(|(a, b)| a + b).collect();
        self.history.push((tilde.clone(), r.to_vec()));
        if self.history.len() > self.max_columns + 1 {
            self.history.remove(0);
        }
        let mut cols = self.columns();
        cols.extend(
            self.old
                .iter()
                .flatten()
                .filter(|c| c.0.len() == x.len())
                .cloned(),
        );
        if cols.is_empty() {
            for (xi, ri) in x.iter_mut().zip(r) {
                *xi += self.omega0 * ri;
            }
            return;
        }
        // At most as many columns as the interface has entries (newest kept).
        cols.truncate(x.len());
        let rk = DVector::from_column_slice(r);
        loop {
            let v = DMatrix::from_columns(&cols.iter().map(|c| c.0.clone()).collect::<Vec<_>>());
            let qr = v.qr();
            let rr = qr.r();
            let scale = rr.diagonal().amax();
            let bad = (0..cols.len()).find(|&j| !(rr[(j, j)].abs() > FILTER * scale));
            if let Some(j) = bad {
                cols.remove(j);
                if cols.is_empty() {
                    for (xi, ri) in x.iter_mut().zip(r) {
                        *xi += self.omega0 * ri;
                    }
                    return;
                }
                continue;
            }
            let rhs = -(qr.q().transpose() * &rk);
            let Some(c) = rr.solve_upper_triangular(&rhs) else {
                for (xi, ri) in x.iter_mut().zip(r) {
                    *xi += self.omega0 * ri;
                }
                return;
            };
            let mut next = DVector::from_vec(tilde);
            for (j, col) in cols.iter().enumerate() {
                next += &col.1 * c[j];
            }
            x.copy_from_slice(next.as_slice());
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// x = H(x) = A x + b with A of spectral radius 0.99 in several modes:
    /// plain iteration needs thousands of steps; IQN-ILS solves a linear
    /// fixed point of dimension n in at most n + 1 iterations.
    #[test]
    fn solves_a_linear_fixed_point_with_gain_near_one() {
        let n = 6;
        let a = DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                0.99 - 0.05 * i as f64
            } else {
                0.01 / (1.0 + (i + j) as f64)
            }
        });
        let b = DVector::from_fn(n, |i, _| 1.0 + i as f64);
        let exact = (DMatrix::identity(n, n) - &a).try_inverse().unwrap() * &b;
        let mut x = vec![0.0; n];
        let mut qn = InterfaceQuasiNewton::new(0.5, 0);
        let mut its = 0;
        for k in 1..=20 {
            let xv = DVector::from_column_slice(&x);
            let r = &a * &xv + &b - &xv;
            its = k;
            // The error is up to 1 / (1 - 0.99) = 100 times the residual.
            if r.norm() <= 1e-12 * exact.norm() {
                break;
            }
            qn.update(&mut x, r.as_slice());
        }
        let err = (DVector::from_column_slice(&x) - &exact).norm() / exact.norm();
        // n + 1 updates in exact arithmetic, plus the final evaluation, plus
        // one for round-off at the 1e-12 target.
        assert!(
            its <= n + 3 && err < 1e-9,
            "{its} iterations, error {err:e}"
        );
    }
}
