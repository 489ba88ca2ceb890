//! Beam verifications (`fbi verify beam-*`): worked examples against exact
//! solutions and published reference values (`docs/references.md`, section Beams),
//! one case per file. Each `*_study` function runs a parameterised version
//! that the cargo tests call with cheap settings; the `verify_*` functions
//! run the full study and turn it into a [`Report`](crate::report::Report).

mod bend45;
mod contact;
mod dynamics;
mod endmoment;
mod energy;
mod newton;
mod tipforce;

pub use bend45::*;
pub use contact::*;
pub use dynamics::*;
pub use endmoment::*;
pub use energy::*;
pub use newton::*;
pub use tipforce::*;

use crate::beam::system::ElementType;
use crate::report::Task;

/// The beam verifications for `fbi verify`.
pub fn tasks() -> Vec<Task> {
    vec![
        Task {
            name: "beam-endmoment",
            about: "cantilever rolled up by an end moment: tip vs exact circle, O(h^4)",
            run: verify_endmoment,
        },
        Task {
            name: "beam-tipforce",
            about: "inextensible elastica under a dead tip force, k = 1..10",
            run: verify_tipforce,
        },
        Task {
            name: "beam-45bend",
            about: "Bathe-Bolourchi 45-degree bend (SR) vs Simo & Vu-Quoc",
            run: verify_45bend,
        },
        Task {
            name: "beam-energy",
            about: "generalized-alpha energy: linear vibration exact, nonlinear swing O(dt^2)",
            run: verify_energy,
        },
        Task {
            name: "beam-dynamics",
            about: "Simo & Vu-Quoc right-angle cantilever (SR dynamics)",
            run: verify_dynamics,
        },
        Task {
            name: "beam-newton",
            about: "Newton convergence order on TF and SR statics",
            run: verify_newton,
        },
        Task {
            name: "beam-contact",
            about: "beam-to-beam point contact: crossing cantilevers vs formula, impact momentum/energy",
            run: verify_contact,
        },
    ]
}

fn element_name(el: ElementType) -> &'static str {
    match el {
        ElementType::TorsionFree => "TF",
        ElementType::SimoReissner => "SR",
    }
}
