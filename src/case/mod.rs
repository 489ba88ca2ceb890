//! A case directory (OpenFOAM layout plus `constant/beamProperties`) turned
//! into typed configuration; decides what a scene needs.
//!
//! Invariant: every value read from a case file is checked where it is read,
//! and a bad one becomes an error naming file, line, column and entry.

pub mod beams;
pub mod control;
pub mod entries;
pub mod fluid_bcs;

pub use beams::{read_beam_case, read_beam_properties, BeamCase};
pub use control::{read_theta, AdaptiveControl, Control, Transport, WriteControl};
pub use fluid_bcs::{read_fluid_bcs, read_fluid_start};
