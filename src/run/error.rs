//! Errors of a run's time loop, with the failed step as data.
//!
//! The messages are the ones `fbi run` prints; callers that need the step,
//! the time or the solver error (the stability sweep) match on the fields
//! (`anyhow::Error::downcast_ref::<RunError>()`) instead of parsing them.

use std::path::PathBuf;

use crate::beam::BeamError;
use crate::coupling::StepError;
use crate::fluid::FluidError;

/// A run stopped inside its time loop.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Step `step` (from `last_good_time` to `time`) failed; the state
    /// before it was written outside the series, or could not be.
    #[error(
        "{}: step {step} (t = {time:e}) failed: {failure}; last good state (t = {last_good_time:e}) {last_good}",
        case.display()
    )]
    StepFailed {
        case: PathBuf,
        step: u64,
        /// The time the step was to reach.
        time: f64,
        failure: StepFailure,
        last_good_time: f64,
        last_good: LastGood,
    },
    /// A restarted run could not recompute a step between the scheduled
    /// write time `from` and the written time `to` it continues from.
    #[error(
        "{}: recomputing step {step} on the way from {} to {}: {failure}",
        case.display(),
        from.display(),
        to.display()
    )]
    ReplayFailed {
        case: PathBuf,
        step: u64,
        from: PathBuf,
        to: PathBuf,
        failure: StepFailure,
    },
}

/// Why a step failed: the error of the failing solver, displayed with its
/// residual history.
#[derive(Debug)]
pub enum StepFailure {
    Fluid(FluidError),
    Beam(BeamError),
    Coupled(StepError),
    /// Adaptive steps: the step's local time error estimate exceeded the
    /// tolerance (`adjustTimeStep yes`; the step is redone smaller).
    TimeError { estimate: f64, tolerance: f64, dt: f64 },
    /// Adaptive steps: every attempt of the step was rejected or failed.
    Rejected { attempts: usize, last: Box<StepFailure> },
}

impl std::fmt::Display for StepFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let beam = |f: &mut std::fmt::Formatter<'_>, e: &BeamError| match e {
            BeamError::NotConverged { history, .. } => {
                write!(f, "beams: {e}; residual history {history:?}")
            }
            e => write!(f, "beams: {e}"),
        };
        match self {
            StepFailure::Fluid(e) => write!(f, "fluid: {e}"),
            StepFailure::Beam(e) => beam(f, e),
            StepFailure::Coupled(StepError::Beam(e)) => beam(f, e),
            StepFailure::Coupled(e) => write!(f, "{e}"),
            StepFailure::TimeError { estimate, tolerance, dt } => write!(
                f,
                "local time error estimate {estimate:e} above timeErrorTolerance {tolerance:e} at dt = {dt:e}"
            ),
            StepFailure::Rejected { attempts, last } => {
                write!(f, "adjustTimeStep: {attempts} attempts rejected or failed; the last: {last}")
            }
        }
    }
}

/// What became of the last good state after a failed step.
#[derive(Debug)]
pub enum LastGood {
    Written { files: Vec<PathBuf> },
    NotWritten(anyhow::Error),
}

impl std::fmt::Display for LastGood {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LastGood::Written { files } => {
                let names: Vec<String> = files.iter().map(|p| p.display().to_string()).collect();
                write!(f, "written to {}", names.join(", "))
            }
            LastGood::NotWritten(e) => write!(f, "could not be written: {e:#}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_failed_reads_as_the_driver_always_wrote_it() {
        let e = RunError::StepFailed {
            case: "cases/channel".into(),
            step: 3,
            time: 3e-3,
            failure: StepFailure::Fluid(FluidError::NotConverged {
                step: 3,
                time: 0.003,
                residuals: vec![1.0, 0.5],
            }),
            last_good_time: 2e-3,
            last_good: LastGood::Written {
                files: vec![
                    "out/fluid_last_good.vtu".into(),
                    "out/beams_last_good.vtu".into(),
                ],
            },
        };
        assert_eq!(
            format!("{:#}", anyhow::Error::from(e)),
            "cases/channel: step 3 (t = 3e-3) failed: fluid: step 3 (t = 0.003): Newton did not converge; residuals [1.0, 0.5]; last good state (t = 2e-3) written to out/fluid_last_good.vtu, out/beams_last_good.vtu"
        );
        let e = RunError::StepFailed {
            case: "c".into(),
            step: 1,
            time: 1.0,
            failure: StepFailure::Beam(BeamError::NotConverged {
                time: 1.0,
                iterations: 2,
                residual: 0.5,
                history: vec![1.0, 0.5],
            }),
            last_good_time: 0.0,
            last_good: LastGood::NotWritten(anyhow::anyhow!("disk full")),
        };
        assert_eq!(
            e.to_string(),
            "c: step 1 (t = 1e0) failed: beams: Newton did not converge at t = 1: 2 iterations, residual 5e-1; residual history [1.0, 0.5]; last good state (t = 0e0) could not be written: disk full"
        );
    }

    #[test]
    fn replay_failed_names_both_files() {
        let e = RunError::ReplayFailed {
            case: "c".into(),
            step: 7,
            from: "r/a".into(),
            to: "r/b".into(),
            failure: StepFailure::Coupled(StepError::NonFinite { what: "velocity" }),
        };
        assert_eq!(
            e.to_string(),
            "c: recomputing step 7 on the way from r/a to r/b: velocity is not finite after the step"
        );
    }
}
