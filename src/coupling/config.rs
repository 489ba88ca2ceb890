//! The `coupling` sub-dictionary of `constant/beamProperties`: which
//! algorithm couples beams and fluid, the penalty and its integration, and
//! the fixed-point control of the fluid-to-beam and two-way algorithms.
//!
//! ```text
//! coupling
//! {
//!     algorithm   beamToFluid;    // beamToFluid | fluidToBeam | twoWay
//!     penalty     1e4;            // eps (N s / m^2 per unit length)
//!     gaussPoints 6;              // per segment
//!     model       line;           // line | crossSection (see super::section)
//!     sectionPoints 8;            // crossSection: lines around the perimeter
//!     sectionCentreWeight 0;      // crossSection: weight share of the centreline
//!     beams       (obstacle);     // optional: coupled beams (default all)
//!     maxIterations 20;           // fluidToBeam / twoWay fixed point
//!     tolerance   1e-8;           // relative change of the beam force
//!     relaxation  0.5;            // initial Aitken factor
//!     aitken      on;             // Aitken dynamic (else constant) relaxation
//!     acceleration iqnIls;        // aitken | iqnIls (default: iqnIls for twoWay)
//!     reuseSteps  0;              // iqnIls: columns kept from earlier steps
//!     beamForceWeighting endOfStep;   // endOfStep | genAlpha
//!     acceptUnconverged no;       // yes: an unconverged fixed point is a warning
//! }
//! ```
//!
//! A fluidToBeam fixed point that has not met `tolerance` after
//! `maxIterations` fails the step (the run stops with step, time, iteration
//! count and residual history, the last good state written); with
//! `acceptUnconverged yes;` the step is accepted instead, reported on stderr
//! and as `coupling_converged 0` in monitor.csv.

use serde::Deserialize;

use super::section::{CouplingModel, SectionParams};

/// Which way information flows.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "camelCase")]
pub enum Algorithm {
    /// Beam motion is prescribed (or solved without fluid load); the fluid
    /// sees the weak velocity constraint.
    #[default]
    BeamToFluid,
    /// The fluid is solved once per step; the beam gets the penalty force,
    /// iterated to a fixed point in the beam geometry with Aitken relaxation.
    FluidToBeam,
    /// Both: per step a fixed point over a beam solve with the fluid's force
    /// and a fluid solve with the beams' velocity, Aitken-relaxed on the
    /// force. Native fluid only.
    TwoWay,
}

impl Algorithm {
    /// The dictionary keyword.
    pub fn keyword(self) -> &'static str {
        match self {
            Algorithm::BeamToFluid => "beamToFluid",
            Algorithm::FluidToBeam => "fluidToBeam",
            Algorithm::TwoWay => "twoWay",
        }
    }
}

/// At which time the penalty force acts on a dynamic beam.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "camelCase")]
pub enum BeamForceWeighting {
    /// f^{n+1}: the time at which the beam integrator (generalized-alpha in
    /// the Arnold–Brüls form, equilibrium at t_{n+1}) evaluates every
    /// external force.
    #[default]
    EndOfStep,
    /// (1 - alpha_f) f^{n+1} + alpha_f f^n: the weighting of the
    /// Chung–Hulbert form (equilibrium at t_{n+1-alpha_f}) used by the
    /// paper's code.
    GenAlpha,
}

/// How a fixed-point loop is accelerated.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "camelCase")]
pub enum Acceleration {
    /// Aitken's dynamic relaxation ([`super::aitken`]; `aitken off`:
    /// constant `relaxation`). The default of fluidToBeam.
    Aitken,
    /// Interface quasi-Newton, IQN-ILS ([`super::quasi_newton`]). The
    /// default of twoWay, whose loop gain is close to one.
    IqnIls,
}

/// Coupling parameters with their defaults.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields, rename_all = "camelCase")]
pub struct CouplingConfig {
    pub algorithm: Algorithm,
    /// Penalty parameter eps (> 0). Default 1e4.
    pub penalty: f64,
    /// Gauss points per segment. Default 6.
    pub gauss_points: usize,
    /// Where the constraint is imposed: the centreline (`line`, default)
    /// or the cross-section's perimeter (`crossSection`, beamToFluid only).
    pub model: CouplingModel,
    /// crossSection: integration lines around the perimeter (>= 3). Default 8.
    pub section_points: usize,
    /// crossSection: share of the weight on the centreline, in [0, 1). Default 0.
    pub section_centre_weight: f64,
    /// Names of the coupled beams; empty means every beam.
    pub beams: Vec<String>,
    /// Fixed-point iterations per step (fluidToBeam). Default 20.
    pub max_iterations: usize,
    /// Relative change of the beam force that ends the fixed point. Default 1e-8.
    pub tolerance: f64,
    /// Initial (and, without Aitken, constant) relaxation factor in (0, 1]. Default 0.5.
    pub relaxation: f64,
    /// Aitken's dynamic relaxation. Default on.
    pub aitken: bool,
    /// Fixed-point acceleration; default aitken for fluidToBeam, iqnIls
    /// for twoWay.
    pub acceleration: Option<Acceleration>,
    /// iqnIls: steps whose difference columns start the next step's loop.
    /// Default 0 (on the stiff obstacle post, 4 took 6-16 iterations per
    /// step instead of 14-15).
    pub reuse_steps: usize,
    /// Time weighting of the force on dynamic beams. Default endOfStep.
    pub beam_force_weighting: BeamForceWeighting,
    /// Accept a fluidToBeam fixed point that reached `max_iterations`
    /// without meeting `tolerance` (with a warning) instead of failing the
    /// step. Default off.
    pub accept_unconverged: bool,
}

impl Default for CouplingConfig {
    fn default() -> Self {
        CouplingConfig {
            algorithm: Algorithm::BeamToFluid,
            penalty: 1e4,
            gauss_points: 6,
            model: CouplingModel::Line,
            section_points: 8,
            section_centre_weight: 0.0,
            beams: Vec::new(),
            max_iterations: 20,
            tolerance: 1e-8,
            relaxation: 0.5,
            aitken: true,
            acceleration: None,
            reuse_steps: 0,
            beam_force_weighting: BeamForceWeighting::EndOfStep,
            accept_unconverged: false,
        }
    }
}

impl CouplingConfig {
    /// The acceleration in effect (the algorithm's default when not given).
    pub fn acceleration(&self) -> Acceleration {
        self.acceleration.unwrap_or(match self.algorithm {
            Algorithm::TwoWay => Acceleration::IqnIls,
            _ => Acceleration::Aitken,
        })
    }

    /// The coupling model's parameters.
    pub fn section(&self) -> SectionParams {
        SectionParams {
            model: self.model,
            points: self.section_points,
            centre_weight: self.section_centre_weight,
        }
    }

    /// Checks the model against the coupled beams' radii (`radius(name)`,
    /// None when the beam has no section radius) and the algorithm; the
    /// message names the entry and the beam.
    pub fn validate_model<'a>(
        &self,
        beams: impl IntoIterator<Item = &'a str>,
        radius: impl Fn(&str) -> Option<f64>,
    ) -> Result<(), String> {
        if self.model == CouplingModel::Line {
            return Ok(());
        }
        for b in beams {
            if !self.beams.is_empty() && !self.beams.iter().any(|n| n == b) {
                continue;
            }
            if self.algorithm != Algorithm::BeamToFluid {
                return Err(format!(
                    "coupling/model: crossSection is implemented for algorithm beamToFluid only \
                     (the beam force and its linearisation on the perimeter are not), \
                     but beam '{b}' is coupled with {}; use model line",
                    self.algorithm.keyword()
                ));
            }
            match radius(b) {
                Some(r) if r > 0.0 && r.is_finite() => {}
                r => {
                    return Err(format!(
                        "coupling/model: crossSection needs a positive section radius, \
                         beam '{b}' has {}; give `section {{ radius R; }}` or use model line",
                        r.map_or("none".to_string(), |r| r.to_string())
                    ))
                }
            }
        }
        Ok(())
    }

    /// Checks ranges; the message names the entry.
    pub fn validate(&self) -> Result<(), String> {
        if self.section_points < 3 {
            return Err(format!(
                "coupling/sectionPoints: must be at least 3, found {}",
                self.section_points
            ));
        }
        if !(self.section_centre_weight >= 0.0 && self.section_centre_weight < 1.0) {
            return Err(format!(
                "coupling/sectionCentreWeight: must lie in [0, 1), found {}",
                self.section_centre_weight
            ));
        }
        if !(self.penalty > 0.0 && self.penalty.is_finite()) {
            return Err(format!(
                "coupling/penalty: must be positive, found {}",
                self.penalty
            ));
        }
        if self.gauss_points == 0 {
            return Err("coupling/gaussPoints: must be at least 1".into());
        }
        if self.max_iterations == 0 {
            return Err("coupling/maxIterations: must be at least 1".into());
        }
        if !(self.tolerance > 0.0) {
            return Err(format!(
                "coupling/tolerance: must be positive, found {}",
                self.tolerance
            ));
        }
        if !(self.relaxation > 0.0 && self.relaxation <= 1.0) {
            return Err(format!(
                "coupling/relaxation: must lie in (0, 1], found {}",
                self.relaxation
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_from_foam_syntax_with_defaults_and_typo_hints() {
        let f = crate::foam::parse_str(
            "coupling { algorithm fluidToBeam; penalty 1e6; aitken off; }",
            std::path::Path::new("beamProperties"),
        )
        .unwrap();
        let c: CouplingConfig = crate::foam::de::from_dict(
            f.body.dict("coupling").unwrap(),
            std::path::Path::new("beamProperties"),
        )
        .unwrap();
        assert_eq!(c.algorithm, Algorithm::FluidToBeam);
        assert_eq!((c.penalty, c.aitken, c.gauss_points), (1e6, false, 6));
        c.validate().unwrap();
        let f = crate::foam::parse_str(
            "coupling { pennalty 1e6; }",
            std::path::Path::new("beamProperties"),
        )
        .unwrap();
        let e = crate::foam::de::from_dict::<CouplingConfig>(
            f.body.dict("coupling").unwrap(),
            std::path::Path::new("beamProperties"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("did you mean 'penalty'"), "{e}");
        let bad = CouplingConfig {
            relaxation: 1.5,
            ..Default::default()
        };
        assert!(bad.validate().unwrap_err().contains("coupling/relaxation"));
    }
}
