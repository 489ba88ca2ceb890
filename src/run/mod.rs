//! `fbi run CASE`: the time loop of a scene, stage by stage.
//!
//! A run reads the case and builds what the scene needs ([`scene`]: native
//! fluid, beams, coupling — fluid-only, beams-only or coupled), then
//! advances step by step ([`driver`]); every step appends one monitor row,
//! and write steps add VTU files to one PVD series (part 0 the fluid, part 1
//! the beams). Output of the native path goes to `CASE/fbi/native/`.
//! Every written time also gets a restart file ([`restart`]); `--restart`
//! continues from one, appending to the monitor and the series.
//!
//! Invariant: a failed step never leaves a half-written file and never
//! loses the steps before it (monitors are flushed per row, VTU/PVD files
//! are renamed into place); the last good state is written before the run
//! returns its error. A restarted run continues the uninterrupted one:
//! same states (bit for bit, see [`restart`]), no duplicate monitor rows.

pub mod driver;
pub mod error;
pub mod memory;
pub mod prescribed;
pub mod profile;
pub mod restart;
pub mod scene;
mod stepping;
pub mod timestep;

pub use driver::{install_stop_handler, lock_output, native_output, run_scene, RunOptions, RunSummary};
pub use error::{LastGood, RunError, StepFailure};
pub use profile::{peak_memory_bytes, reset_peak_memory, Profile};
pub use restart::RestartAt;
pub use scene::{
    build_beams, build_coupling, build_fluid, build_scene, find_mesh, load_mesh, Scene, SceneKind,
};

/// Reads, builds and runs a case on the native path (the build counts as
/// the profile's set-up).
pub fn run_case(case: &std::path::Path, opts: &RunOptions) -> anyhow::Result<RunSummary> {
    let _lock = driver::lock_output(case)?;
    memory::check_case(case, opts.check_memory)?;
    let t = std::time::Instant::now();
    let scene = build_scene(case, opts.end_time)?;
    let setup = t.elapsed().as_secs_f64();
    let mut s = driver::run_locked(scene, opts)?;
    s.profile.setup_seconds = setup;
    s.profile.wall_seconds += setup;
    s.wall_seconds += setup;
    let json = serde_json::to_string_pretty(&s.profile)?;
    crate::output::write_atomic(&s.output.join("profile.json"), json.as_bytes())?;
    Ok(s)
}
