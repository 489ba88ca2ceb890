//! Scene benchmarks, one per file: `fbi bench coupling-cost`
//! ([`coupling_cost()`]), `fbi bench coupling-models`
//! ([`coupling_models()`]: line vs crossSection against a body-fitted
//! cylinder), `fbi bench obstacle-convergence`
//! ([`obstacle_convergence()`]), `fbi bench obstacle-front`
//! ([`obstacle_front()`]: run time against error, judged against the
//! body-fitted reference), `fbi bench step-cost` ([`step_cost`]) and
//! `fbi bench suspension` ([`suspension`]: beams + coupling against the
//! number of fibres);
//! [`openfoam`] and [`process`] run and measure the OpenFOAM child
//! processes obstacle-front and step-cost compare against.

mod coupling_cost;
pub mod coupling_models;
mod obstacle_convergence;
pub mod obstacle_front;
pub mod openfoam;
pub mod process;
pub mod step_cost;
pub mod suspension;

pub use coupling_cost::*;
pub use coupling_models::coupling_models;
pub use obstacle_convergence::*;
pub use obstacle_front::obstacle_front;
pub use step_cost::bench_step_cost;
pub use suspension::bench_suspension;
