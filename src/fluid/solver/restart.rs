//! What a restart needs from the solver beyond its accepted state: the
//! extrapolation history, and a reset of everything a step reuses from the
//! steps before it (the lagged Jacobian, factorisations, the block
//! preconditioner), after which the next step runs exactly as a freshly
//! built solver's would.

use super::{FluidError, FluidSolver, FluidState};

impl FluidSolver {
    /// The accepted state before the last accepted step and that step's dt
    /// (kept only with [`NewtonParams::extrapolate`](super::NewtonParams)).
    pub fn history(&self) -> Option<(&[f64], f64)> {
        self.history
            .previous
            .as_ref()
            .map(|(p, dt)| (p.as_slice(), *dt))
    }

    /// Replaces the accepted state and the extrapolation history (restart);
    /// checks both sizes.
    pub fn restore_with_history(
        &mut self,
        state: FluidState,
        history: Option<(Vec<f64>, f64)>,
    ) -> Result<(), FluidError> {
        if let Some((p, _)) = &history {
            if p.len() != self.n_dofs() {
                return Err(FluidError::StateSize {
                    expected: self.n_dofs(),
                    got: p.len(),
                });
            }
        }
        self.restore(state)?;
        self.history.previous = history;
        Ok(())
    }

    /// Forgets the Jacobian, factorisations and preconditioner kept from
    /// earlier steps: the next step assembles and builds them afresh, as
    /// a new solver would. The solution does not depend on this beyond the
    /// Newton tolerance; a restarted run relies on it for bitwise equality.
    pub fn forget_reuse(&mut self) {
        self.jacobian.forget(&self.params, &self.layout.pattern);
    }
}
