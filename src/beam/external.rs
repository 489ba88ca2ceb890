//! Forces from outside the beam model, on global DoFs: what a coupling
//! hook or the contact model adds to one Newton iteration.

/// Forces from outside the beam model (coupling, contact) for one Newton
/// iteration, on global DoFs. The beam residual gets -force, the tangent
/// -(d_force_d_x + c_vel * d_force_d_v).
#[derive(Clone, Debug, Default)]
pub struct External {
    pub force: Vec<f64>,
    /// (row, col, value) of d force / d x.
    pub d_force_d_x: Vec<(usize, usize, f64)>,
    /// (row, col, value) of d force / d v (e.g. -eps K_BB for a velocity penalty).
    pub d_force_d_v: Vec<(usize, usize, f64)>,
}

impl External {
    pub fn zeros(n: usize) -> Self {
        External {
            force: vec![0.0; n],
            ..Default::default()
        }
    }
}
