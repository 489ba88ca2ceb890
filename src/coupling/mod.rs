//! 1D–3D coupling: pair search, segmentation of beam elements at fluid-cell
//! faces, Gauss-point-to-segment penalty integrals, coupling algorithms.
//!
//! Geometry stages (no physics): [`search()`] -> [`segment()`] (hexahedra)
//! or [`segment_poly()`] (OpenFOAM's polyhedra) -> [`integration_points`];
//! the [`section`] model says on which lines (the centreline, or the
//! perimeter of the cross-section) the stages run;
//! physics on top: [`penalty`] (K_FF, K_FB, K_BB),
//! [`Coupler`] (the matrices of the current beam configuration, rebuilt
//! only for beams that moved), [`algorithm`] (one coupled time step,
//! beamToFluid, fluidToBeam or twoWay), [`aitken`], [`quasi_newton`]. The
//! penalty studies are in [`crate::verify::coupling`]. Invariant: per beam element the segments tile the part of
//! [-1, 1] inside the mesh exactly once.

pub mod aitken;
pub mod algorithm;
pub mod config;
pub mod coupler;
pub mod geometry;
pub mod penalty;
pub mod poly_segment;
pub mod project;
pub mod quasi_newton;
pub mod search;
pub mod section;
pub mod segment;

pub use algorithm::{advance_beams, CouplingStepReport, CouplingStepper, StepError};
pub use coupler::{
    coverage_warnings, Coupler, CouplerParams, CouplingError, Coverage, CoverageState,
    GeometryStats,
};
pub use geometry::{Curve, GaussRule, Line};
pub use poly_segment::segment_poly;
pub use project::{integration_points, IntegrationPoints, ProjectParams, ProjectionPoint};
pub use search::{search, CandidatePair, SearchParams};
pub use section::{CouplingModel, SectionLines, SectionParams};
pub use segment::{segment, Segment, SegmentParams, Segmentation};
