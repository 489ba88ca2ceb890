//! Where a run's time goes: per-stage seconds and work counts summed over
//! the steps, and the process's peak memory.
//!
//! The driver fills a [`Profile`] from what every stage reports (the fluid's
//! [`StepStats`](crate::fluid::StepStats), the coupling's
//! [`CouplingStepReport`](crate::coupling::CouplingStepReport), its own
//! timers around beam solves, monitors and output); `fbi run --profile`
//! prints it as a table ([`Profile::table`]) and writes `profile.json` next
//! to the monitors. The counts make skipped work visible: a prescribed
//! motion has zero beam Newton iterations, a beam at rest is reused instead
//! of re-searched, beamToFluid makes one coupling pass per step, steps
//! between write times write nothing, a prescribed flow has no fluid solve.

use serde::{Deserialize, Serialize};

/// The fluid stage.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct FluidProfile {
    /// "native" (solved), "prescribed" (evaluated, no solve) or "none".
    pub mode: String,
    /// Linear solver of the native fluid ("direct", "gmres-ilu0", ...).
    pub linear_solver: String,
    /// Settings of the block preconditioner (`nativeFluid {
    /// blockPreconditioner { ... } }`) when `linear_solver` is
    /// "fgmres-block".
    pub block_preconditioner: Option<crate::fluid::BlockPreconditioner>,
    /// Time steps with a fluid solve.
    pub solves: u64,
    /// Time steps whose velocity was evaluated from the prescribed function.
    pub evaluations: u64,
    pub newton_iterations: u64,
    /// Linear solves and their Krylov iterations (1 per direct solve).
    pub linear_solves: u64,
    pub linear_iterations: u64,
    pub max_linear_iterations: u64,
    pub assembly_seconds: f64,
    /// Factorization / preconditioner set-up.
    pub setup_seconds: f64,
    pub solve_seconds: f64,
    /// Jacobian assemblies and preconditioner (factorisation) builds: a
    /// change of dt forces both.
    pub jacobian_assemblies: u64,
    pub preconditioner_builds: u64,
    /// Whole fluid stage (solve or evaluation), including the parts above.
    pub seconds: f64,
}

/// The coupling stage.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct CouplingProfile {
    /// "beamToFluid", "fluidToBeam" or "" (no coupling).
    pub algorithm: String,
    pub steps: u64,
    /// Beam solves of the fixed point summed over the steps (beamToFluid: one
    /// pass per step, no iteration).
    pub iterations: u64,
    pub max_iterations: u64,
    /// Steps whose fixed point did not meet its tolerance.
    pub unconverged_steps: u64,
    /// Beam geometries built (searched, segmented, integrated) and reused.
    pub beams_searched: u64,
    pub beams_reused: u64,
    pub search_seconds: f64,
    pub segmentation_seconds: f64,
    /// Gauss points and penalty matrices.
    pub integration_seconds: f64,
    /// Smallest and largest segment count over the steps.
    pub segments: Option<(usize, usize)>,
}

impl CouplingProfile {
    /// Search + segmentation + integration.
    pub fn geometry_seconds(&self) -> f64 {
        self.search_seconds + self.segmentation_seconds + self.integration_seconds
    }
}

/// The beam stage.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct BeamProfile {
    /// Beam steps (a fluidToBeam step may solve several times).
    pub solves: u64,
    pub newton_iterations: u64,
    /// Every DoF is prescribed: steps are kinematic updates without solve.
    pub prescribed: bool,
    pub seconds: f64,
}

/// Output and monitors.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct OutputProfile {
    /// Write times (VTU + PVD), including the initial state.
    pub writes: u64,
    /// Steps between write times (nothing written, no output time spent).
    pub steps_without_output: u64,
    pub seconds: f64,
    /// Monitor rows (norms, fluxes, beam energies) and the velocity mismatch.
    pub monitor_seconds: f64,
}

/// The time steps: their sizes and, with `adjustTimeStep yes`, the
/// rejected attempts (whose work is counted in the stages too).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct TimeStepProfile {
    pub adaptive: bool,
    pub rejected: u64,
    /// Fluid and beam seconds of the rejected attempts.
    pub rejected_seconds: f64,
    /// Smallest and largest accepted step.
    pub dt_range: Option<(f64, f64)>,
}

impl TimeStepProfile {
    /// Records an accepted step of size dt.
    pub fn accepted(&mut self, dt: f64) {
        let r = self.dt_range.get_or_insert((dt, dt));
        *r = (r.0.min(dt), r.1.max(dt));
    }
}

/// A run's profile.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Profile {
    pub steps: u64,
    pub wall_seconds: f64,
    /// Reading the case, building meshes, solvers and the initial geometry.
    pub setup_seconds: f64,
    pub fluid: FluidProfile,
    pub coupling: CouplingProfile,
    pub beams: BeamProfile,
    pub output: OutputProfile,
    pub time_steps: TimeStepProfile,
    /// VmHWM of the process at the end of the run (bytes), when readable.
    pub peak_memory_bytes: Option<u64>,
}

impl Profile {
    /// Seconds not attributed to a stage (driver bookkeeping, state copies).
    pub fn other_seconds(&self) -> f64 {
        self.wall_seconds
            - self.setup_seconds
            - self.fluid.seconds
            - self.coupling.geometry_seconds()
            - self.beams.seconds
            - self.output.seconds
            - self.output.monitor_seconds
    }

    /// The stages in the order of the run: (name, seconds, work done).
    pub fn stages(&self) -> Vec<(String, f64, String)> {
        let per = |x: u64| {
            if self.steps > 0 {
                format!("{:.2}", x as f64 / self.steps as f64)
            } else {
                "-".into()
            }
        };
        let mut rows: Vec<(String, f64, String)> = Vec::new();
        rows.push((
            "setup (case, mesh, solvers)".into(),
            self.setup_seconds,
            String::new(),
        ));
        let f = &self.fluid;
        match f.mode.as_str() {
            "native" => {
                let other = f.seconds - f.assembly_seconds - f.setup_seconds - f.solve_seconds;
                rows.push((
                    "fluid: assembly".into(),
                    f.assembly_seconds,
                    format!(
                        "{} Newton iterations ({} per step)",
                        f.newton_iterations,
                        per(f.newton_iterations)
                    ),
                ));
                rows.push((
                    "fluid: linear set-up".into(),
                    f.setup_seconds,
                    format!(
                        "{}: {} builds, {} Jacobian assemblies",
                        f.linear_solver, f.preconditioner_builds, f.jacobian_assemblies
                    ),
                ));
                rows.push((
                    "fluid: linear solves".into(),
                    f.solve_seconds,
                    format!(
                        "{} solves, {} iterations (max {})",
                        f.linear_solves, f.linear_iterations, f.max_linear_iterations
                    ),
                ));
                rows.push((
                    "fluid: rest of the step".into(),
                    other,
                    format!("{} solves", f.solves),
                ));
            }
            "prescribed" => rows.push((
                "fluid: prescribed velocity".into(),
                f.seconds,
                format!("{} evaluations, no fluid solve", f.evaluations),
            )),
            _ => {}
        }
        let c = &self.coupling;
        if !c.algorithm.is_empty() {
            let reuse = format!(
                "geometry built {} times, reused {} times",
                c.beams_searched, c.beams_reused
            );
            rows.push(("coupling: search".into(), c.search_seconds, reuse));
            rows.push((
                "coupling: segmentation".into(),
                c.segmentation_seconds,
                c.segments.map_or(String::new(), |(a, b)| {
                    format!("{a}..{b} segments per step")
                }),
            ));
            rows.push((
                "coupling: integration".into(),
                c.integration_seconds,
                if c.algorithm == "beamToFluid" {
                    format!("{}: one pass per step, no coupling iterations", c.algorithm)
                } else {
                    format!(
                        "{}: {} iterations ({} per step, max {}, {} steps unconverged)",
                        c.algorithm,
                        c.iterations,
                        per(c.iterations),
                        c.max_iterations,
                        c.unconverged_steps
                    )
                },
            ));
        }
        let b = &self.beams;
        if b.solves > 0 || b.seconds > 0.0 {
            rows.push((
                "beams".into(),
                b.seconds,
                if b.prescribed {
                    format!(
                        "{} kinematic updates (motion prescribed: no solve)",
                        b.solves
                    )
                } else {
                    format!(
                        "{} solves, {} Newton iterations",
                        b.solves, b.newton_iterations
                    )
                },
            ));
        }
        let o = &self.output;
        rows.push((
            "output (VTU/PVD)".into(),
            o.seconds,
            format!(
                "{} writes, {} steps without output",
                o.writes, o.steps_without_output
            ),
        ));
        rows.push(("monitors".into(), o.monitor_seconds, String::new()));
        let ts = &self.time_steps;
        if let Some((lo, hi)) = ts.dt_range {
            rows.push((
                "time steps (rejected: in the above)".into(),
                ts.rejected_seconds,
                format!(
                    "dt {lo:.3e}..{hi:.3e}{}",
                    if ts.adaptive {
                        format!(" (adaptive), {} rejected (their seconds)", ts.rejected)
                    } else {
                        String::new()
                    }
                ),
            ));
        }
        rows.push(("other".into(), self.other_seconds(), String::new()));
        rows
    }

    /// The stage times as a bar chart (`fbi plot`), the run's steps, wall
    /// time and peak memory in the title.
    pub fn figure(&self) -> crate::output::plot::Figure {
        use crate::output::plot::{Figure, Panel};
        let bars: Vec<(String, f64)> = self.stages().into_iter().map(|(n, t, _)| (n, t)).collect();
        let h = 80 + 34 * bars.len() as u32;
        Figure::stacked(
            vec![Panel::bars(self.summary_line(), "seconds", bars)],
            900,
            h.max(260),
        )
    }

    fn summary_line(&self) -> String {
        format!(
            "profile: {} steps, {:.3} s wall, peak memory {}",
            self.steps,
            self.wall_seconds,
            self.peak_memory_bytes
                .map_or("unknown".into(), |m| format!("{:.1} MB", m as f64 / 1e6))
        )
    }

    /// The profile as an aligned text table.
    pub fn table(&self) -> String {
        let w = self.wall_seconds.max(f64::MIN_POSITIVE);
        let rows = self.stages();
        let mut s = self.summary_line() + "\n";
        s += &format!(
            "  {:<30} {:>10} {:>6}  {}\n",
            "stage", "seconds", "%", "work"
        );
        for (name, t, note) in rows {
            s += &format!(
                "  {:<30} {:>10.4} {:>6.1}  {}\n",
                name,
                t,
                100.0 * t / w,
                note
            );
        }
        s
    }
}

/// The peak resident set size of this process (VmHWM of
/// `/proc/self/status`, bytes); None where that file does not exist.
pub fn peak_memory_bytes() -> Option<u64> {
    status_kb("VmHWM:").map(|k| k * 1024)
}

/// CPU seconds used by this process so far (all threads).
pub fn cpu_seconds() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec into `t`.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) };
    if rc != 0 {
        return f64::NAN;
    }
    t.tv_sec as f64 + 1e-9 * t.tv_nsec as f64
}

/// The current resident set size (VmRSS, bytes).
pub fn resident_memory_bytes() -> Option<u64> {
    status_kb("VmRSS:").map(|k| k * 1024)
}

/// Resets the peak (VmHWM) to the current resident size, so that one
/// process can measure the peak of several runs in turn (Linux >= 4.0:
/// writing 5 to `/proc/self/clear_refs`). Returns whether it worked.
pub fn reset_peak_memory() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

fn status_kb(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    line[key.len()..].split_whitespace().next()?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peak_memory_is_read_and_not_below_the_resident_size() {
        // The resident size first: the peak read after it covers it.
        let rss = resident_memory_bytes();
        let (Some(peak), Some(rss)) = (peak_memory_bytes(), rss) else {
            return; // not Linux
        };
        assert!(peak >= rss && rss > 0, "peak {peak}, rss {rss}");
        // Touch 64 MB: the peak covers it (other test threads only add).
        let v = std::hint::black_box(vec![1u8; 64 << 20]);
        let after = peak_memory_bytes().unwrap();
        assert!(after >= (64 << 20) && after >= peak, "{after} vs {peak}");
        drop(v);
    }

    #[test]
    fn the_table_names_every_stage_and_the_skipped_work() {
        let p = Profile {
            steps: 10,
            wall_seconds: 2.0,
            fluid: FluidProfile {
                mode: "prescribed".into(),
                evaluations: 10,
                seconds: 0.1,
                ..Default::default()
            },
            coupling: CouplingProfile {
                algorithm: "fluidToBeam".into(),
                iterations: 30,
                max_iterations: 3,
                ..Default::default()
            },
            beams: BeamProfile {
                solves: 30,
                newton_iterations: 60,
                seconds: 0.5,
                prescribed: false,
            },
            ..Default::default()
        };
        let t = p.table();
        for s in [
            "no fluid solve",
            "30 iterations (3.00 per step, max 3",
            "30 solves, 60 Newton iterations",
            "steps without output",
        ] {
            assert!(t.contains(s), "{s} not in\n{t}");
        }
        assert!((p.other_seconds() - 1.4).abs() < 1e-12);
    }
}
