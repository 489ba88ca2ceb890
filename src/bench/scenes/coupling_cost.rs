//! `fbi bench coupling-cost`: search, segmentation and integration per step.
//!
//! [`coupling_cost`]: the rotating lattice at the paper's size (the one
//! documented change of `foam-cases/lattice/system/caseSize`: 114,688
//! hexes, 1,200 beam elements) driven through its quarter turn by its own
//! prescribed motion at the case's dt = 1e-3 (500 steps). Every step the
//! beams move, so every step re-searches, re-segments and re-integrates all
//! 12 struts ([`Coupler::update`](crate::coupling::Coupler::update):
//! candidate pairs, segments, 6 Gauss points per segment, K_FF, K_FB,
//! K_BB). Reported: ms per step per stage (mean), median and maximum of
//! the total, the segment count range (paper: 1,597 to 1,940 with its
//! mesh), the beam kinematic update per step. Target: <= 20 ms per step.
//! Next to it, the fluid solve per step of the default-size lattice and
//! obstacle cases (10 coupled steps each) for the coupling/fluid ratio.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use serde::Serialize;

use crate::bench::load_average;
use crate::case::read_beam_case;
use crate::coupling::{advance_beams, Coupler, CouplerParams};
use crate::mesh::locate::CellBins;
use crate::report::{Check, Report, Table};
use crate::run::profile::cpu_seconds;
use crate::run::scene::load_mesh;
use crate::verify::cases::{edited_copy, lattice_case, paper_size_copy};

/// Coupling geometry of the lattice over its motion, one update per step.
#[derive(Clone, Debug, Default, Serialize)]
pub struct LatticeCost {
    pub cells: usize,
    pub beam_elements: usize,
    pub steps: usize,
    pub dt: f64,
    pub bins_ms: f64,
    /// Means per step (ms).
    pub search_ms: f64,
    pub segmentation_ms: f64,
    pub integration_ms: f64,
    pub total_ms_mean: f64,
    pub total_ms_median: f64,
    pub total_ms_max: f64,
    /// CPU time of the process (all threads) per step in search +
    /// segmentation + integration (ms): on a shared machine a truer figure
    /// of the work than the wall time.
    pub total_cpu_ms_mean: f64,
    /// The beams' kinematic update per step (ms, wall and CPU).
    pub beam_update_ms: f64,
    pub beam_update_cpu_ms: f64,
    pub segments_min: usize,
    pub segments_max: usize,
    pub pairs_min: usize,
    pub pairs_max: usize,
    /// Largest |coupled length - 20| and uncovered length over the steps.
    pub worst_length_error: f64,
    pub worst_uncovered: f64,
    /// Whether every step re-built every strut's geometry.
    pub all_rebuilt: bool,
}

/// Steps the lattice of `case` by its prescribed motion for `steps` steps of
/// its analysis dt and updates the coupling geometry after each.
pub fn lattice_cost(case: &Path, steps: usize) -> anyhow::Result<LatticeCost> {
    let mesh = load_mesh(case)?;
    let t = Instant::now();
    let bins = CellBins::new(&mesh)?;
    let bins_ms = 1e3 * t.elapsed().as_secs_f64();
    let bc = read_beam_case(case)?.context("lattice: no beamProperties")?;
    let mut model = bc.model()?;
    let dt = match model.analysis {
        crate::beam::config::Analysis::Dynamic { dt, .. } => dt,
        _ => anyhow::bail!("lattice: expected a dynamic analysis"),
    };
    let mut coupler = Coupler::new(&model.system, &[], 100.0, CouplerParams::default())?;
    coupler.update(&mesh, &bins, &model.system, model.system.state())?;
    let n_beams = model.system.beams().len();
    let mut c = LatticeCost {
        cells: mesh.n_cells(),
        beam_elements: model.system.elements().len(),
        steps,
        dt,
        bins_ms,
        segments_min: usize::MAX,
        pairs_min: usize::MAX,
        all_rebuilt: true,
        ..Default::default()
    };
    let mut totals = Vec::with_capacity(steps);
    let (mut t_beam, mut cpu_beam, mut cpu_geo) = (0.0, 0.0, 0.0);
    for _ in 0..steps {
        let (t, c0) = (Instant::now(), cpu_seconds());
        advance_beams(&mut model, dt, &mut |_, _, _| {})?;
        t_beam += t.elapsed().as_secs_f64();
        let c1 = cpu_seconds();
        cpu_beam += c1 - c0;
        let sys = &model.system;
        let g = coupler.update(&mesh, &bins, sys, sys.state())?;
        cpu_geo += cpu_seconds() - c1;
        c.all_rebuilt &= g.searched == n_beams;
        c.search_ms += 1e3 * g.t_search;
        c.segmentation_ms += 1e3 * g.t_segment;
        c.integration_ms += 1e3 * g.t_integrate;
        totals.push(1e3 * (g.t_search + g.t_segment + g.t_integrate));
        c.segments_min = c.segments_min.min(g.segments);
        c.segments_max = c.segments_max.max(g.segments);
        c.pairs_min = c.pairs_min.min(g.pairs);
        c.pairs_max = c.pairs_max.max(g.pairs);
        let len: f64 = coupler.points().map(|p| p.weight).sum();
        c.worst_length_error = c.worst_length_error.max((len - 20.0).abs());
        c.worst_uncovered = c.worst_uncovered.max(g.uncovered_length);
    }
    let n = steps.max(1) as f64;
    c.search_ms /= n;
    c.segmentation_ms /= n;
    c.integration_ms /= n;
    c.total_ms_mean = totals.iter().sum::<f64>() / n;
    totals.sort_by(f64::total_cmp);
    c.total_ms_median = totals.get(totals.len() / 2).copied().unwrap_or(f64::NAN);
    c.total_ms_max = totals.last().copied().unwrap_or(f64::NAN);
    c.beam_update_ms = 1e3 * t_beam / n;
    c.beam_update_cpu_ms = 1e3 * cpu_beam / n;
    c.total_cpu_ms_mean = 1e3 * cpu_geo / n;
    Ok(c)
}

/// Coupling against fluid time per step of a coupled run.
#[derive(Clone, Debug, Serialize)]
pub struct CostRow {
    pub case: String,
    pub steps: u64,
    pub cells: usize,
    pub beam_elements: usize,
    pub segments: Option<(usize, usize)>,
    pub coupling_seconds_per_step: f64,
    pub fluid_seconds_per_step: f64,
    pub ratio: f64,
}

/// `fbi bench coupling-cost`.
pub fn coupling_cost() -> anyhow::Result<Report> {
    let case = paper_size_copy(&lattice_case(), "coupling-cost-lattice")?;
    let lat = lattice_cost(&case, 500);
    let _ = std::fs::remove_dir_all(&case);
    let lat = lat?;
    let mut rows = Vec::new();
    for name in ["lattice", "obstacle"] {
        let src = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("foam-cases")
            .join(name);
        let tmp = edited_copy(&src, &format!("coupling-cost-{name}"), &[])?;
        let opts = crate::run::RunOptions {
            end_time: Some(0.01),
            progress: false,
            ..Default::default()
        };
        let s = crate::run::run_case(&tmp, &opts);
        let _ = std::fs::remove_dir_all(&tmp);
        let s = s?;
        rows.push(CostRow {
            case: format!("{name} (default size)"),
            steps: s.steps,
            cells: s.cells,
            beam_elements: s.beam_elements,
            segments: s.segments_range,
            coupling_seconds_per_step: s.mean_coupling_seconds,
            fluid_seconds_per_step: s.mean_fluid_seconds,
            ratio: s.mean_coupling_seconds / s.mean_fluid_seconds,
        });
    }
    let mut r = Report::new("coupling-cost");
    // The median is checked: single steps on a shared machine can be slowed
    // down several times by other processes.
    r.check(Check::at_most(
        "paper-size lattice: search + segmentation + integration ms per step (median)",
        lat.total_ms_median,
        20.0,
    ))
    .check(Check::at_most(
        "paper-size lattice: |coupled length - 20| (every step)",
        lat.worst_length_error,
        1e-9,
    ))
    .check(Check::at_most(
        "paper-size lattice: uncovered length (every step)",
        lat.worst_uncovered,
        0.0,
    ))
    .check(Check::at_least(
        "paper-size lattice: every strut re-built every step (1 = yes)",
        f64::from(u8::from(lat.all_rebuilt)),
        1.0,
    ));
    for row in &rows {
        r.check(Check::at_most(
            format!("{}: coupling / fluid time per step", row.case),
            row.ratio,
            0.1,
        ));
    }
    r.detail("lattice_paper_size", &lat)
        .detail(
            "paper_segments",
            "1,597 to 1,940 per step (1,200 elements, 114,688 hexes)",
        )
        .detail("threads", rayon::current_num_threads())
        .detail("load_average_1min", load_average())
        .detail("fluid_rows", &rows);
    let mut t = Table::new(
        "coupling-cost: coupling geometry vs fluid solve per step",
        &[
            "case",
            "steps",
            "cells",
            "beam_elements",
            "coupling_seconds_per_step",
            "fluid_seconds_per_step",
            "ratio",
        ],
    );
    for row in &rows {
        t.push(vec![
            row.case.as_str().into(),
            row.steps.into(),
            row.cells.into(),
            row.beam_elements.into(),
            row.coupling_seconds_per_step.into(),
            row.fluid_seconds_per_step.into(),
            row.ratio.into(),
        ])?;
    }
    r.table(t);
    Ok(r)
}
