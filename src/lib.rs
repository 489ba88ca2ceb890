//! fbi — fluid–beam interaction.
//!
//! Slender bodies modelled as geometrically exact 1D beams, embedded in a 3D
//! incompressible flow on a background hexahedral mesh that does not resolve
//! them, coupled on the beam centreline by a penalty on the velocity mismatch.
//!
//! The crate is a pipeline of stages with typed data between them:
//!
//! | module | concept |
//! |---|---|
//! | [`foam`] | OpenFOAM file formats: dictionaries, polyMesh, fields, blockMeshDict |
//! | [`mesh`] | the native hex mesh, trilinear map and its inverse, point location |
//! | [`fluid`] | native Q1-Q1 stabilised Navier–Stokes FEM |
//! | [`beam`] | Hermite centrelines, torsion-free and Simo–Reissner beams, time integration |
//! | [`coupling`] | pair search, segmentation, penalty matrices, coupling algorithms |
//! | [`sidecar`] | the OpenFOAM path: exchange protocol and the beam sidecar |
//! | [`case`] | a case directory turned into typed configuration |
//! | [`output`] | VTU/PVD, CSV monitors, plots |
//! | [`run`] | the `fbi run` driver: scene set-up, time loop, restart, output |
//! | [`compare`] | `fbi compare`: the native and the OpenFOAM path on one case |
//! | [`verify`], [`bench`] | the harness: `fbi verify` / `fbi bench` cases, above the solvers |
//! | [`report`] | the JSON contract of `fbi verify` / `fbi bench` |

pub mod beam;
pub mod bench;
pub mod case;
pub mod cli;
pub mod compare;
pub mod coupling;
pub mod fluid;
pub mod function;
pub mod linalg;
pub mod foam;
pub mod mesh;
pub mod output;
pub mod quadrature;
pub mod report;
pub mod run;
pub mod sidecar;
pub mod verify;
