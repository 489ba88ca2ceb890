//! What a restart needs from the solver beyond its accepted state: the
//! states before it (extrapolated Newton start, time error predictor), and
//! a reset of everything a step reuses from the steps before it (the
//! lagged Jacobian, factorisations, the block preconditioner), after which
//! the next step runs exactly as a freshly built solver's would.

use super::{FluidError, FluidSolver, FluidState, PastStates};

impl FluidSolver {
    /// The accepted states before the current one and the steps between
    /// them (for restart files and for undoing a rejected step).
    pub fn history(&self) -> &PastStates {
        &self.history.past
    }

    /// Replaces the accepted state and the states before it (restart,
    /// undoing a rejected step); checks every size.
    pub fn restore_with_history(
        &mut self,
        state: FluidState,
        past: PastStates,
    ) -> Result<(), FluidError> {
        for (p, _) in past.previous.iter().chain(&past.older) {
            if p.len() != self.n_dofs() {
                return Err(FluidError::StateSize {
                    expected: self.n_dofs(),
                    got: p.len(),
                });
            }
        }
        self.restore(state)?;
        self.history.past = past;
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
