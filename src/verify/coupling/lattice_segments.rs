//! `fbi verify lattice-segments`: the coupling geometry of the rotating lattice.
//!
//! Problem: the lattice of `foam-cases/lattice` at the paper's size (1,200
//! elements, 114,688 hexes) turned rigidly through the quarter turn, the
//! coupling geometry (pairs, segments, Gauss points) recomputed at 101 samples
//! ([`lattice_geometry`]).
//! Reference: the struts lie inside the tank and their total length is
//! 12 x 5/3 = 20; the paper reports 1,597 to 1,940 segments per step.
//! Checked: every sample's Gauss weights add up to 20 (within 1e-9), nothing
//! is uncovered, and the segment count changes over the turn; the counts are
//! reported next to the paper's.

use std::path::Path;

use anyhow::Context;
use nalgebra::Vector3;
use serde::Serialize;

use crate::coupling::coupler::{Coupler, CouplerParams};
use crate::mesh::locate::CellBins;
use crate::report::{Check, Report};
use crate::verify::cases::{lattice_case, paper_size_copy};

/// The coupling geometry of one lattice sample.
#[derive(Clone, Debug, Serialize)]
pub struct LatticeSample {
    pub time: f64,
    pub angle: f64,
    pub pairs: usize,
    pub segments: usize,
    pub shared_segments: usize,
    pub coupled_length: f64,
    pub uncovered_length: f64,
    pub seconds: f64,
}

/// Turns the lattice of `case` rigidly (the prescribed rotation of its
/// beamProperties, applied directly to the stress-free state) through
/// `samples + 1` equally spaced times in [0, t_end] and records the
/// coupling geometry at each.
pub fn lattice_geometry(
    case: &Path,
    t_end: f64,
    samples: usize,
) -> anyhow::Result<Vec<LatticeSample>> {
    let mesh = crate::run::load_mesh(case)?;
    let bins = CellBins::new(&mesh)?;
    let bc = crate::case::read_beam_case(case)?.context("lattice: no beamProperties")?;
    let model = bc.model()?;
    let sys = &model.system;
    let rot = sys
        .conditions()
        .rigid
        .first()
        .context("lattice: no rigid rotation")?;
    let axis = nalgebra::Unit::new_normalize(Vector3::from(rot.axis));
    let centre = Vector3::from(rot.centre);
    let mut coupler = Coupler::new(sys, &[], 1.0, CouplerParams::default())?;
    let mut out = Vec::new();
    for k in 0..=samples {
        let t = t_end * k as f64 / samples as f64;
        let angle = rot.omega.integral(0.0, t)?;
        let q = nalgebra::Rotation3::from_axis_angle(&axis, angle);
        let mut st = sys.state().clone();
        for b in sys.beams() {
            for nd in &b.nodes {
                let p0 = Vector3::from_fn(|i, _| sys.x0()[nd.pos + i]) - centre;
                let t0 = Vector3::from_fn(|i, _| sys.x0()[nd.tan + i]);
                let (p, tt) = (q * p0 + centre, q * t0);
                for i in 0..3 {
                    st.x[nd.pos + i] = p[i];
                    st.x[nd.tan + i] = tt[i];
                }
            }
        }
        let g = coupler.update(&mesh, &bins, sys, &st)?;
        out.push(LatticeSample {
            time: t,
            angle,
            pairs: g.pairs,
            segments: g.segments,
            shared_segments: coupler
                .geometries()
                .filter_map(|(_, g)| g)
                .map(|g| g.shared_segments)
                .sum(),
            coupled_length: coupler
                .geometries()
                .filter_map(|(_, g)| g)
                .map(|g| g.coupled_length)
                .sum(),
            uncovered_length: g.uncovered_length,
            seconds: g.t_search + g.t_segment + g.t_integrate,
        });
    }
    Ok(out)
}

/// `fbi verify lattice-segments`: the paper-sized lattice (the documented
/// paper lines of `foam-cases/lattice`: 114,688 hexes, 1,200 elements)
/// turned through the quarter turn, sampled every 5e-3.
pub fn lattice_segments() -> anyhow::Result<Report> {
    let case = paper_size_copy(&lattice_case(), "lattice-paper")?;
    let samples = lattice_geometry(&case, 0.5, 100);
    let _ = std::fs::remove_dir_all(&case);
    let samples = samples?;
    let mut r = Report::new("lattice-segments");
    let worst_len = samples
        .iter()
        .map(|s| (s.coupled_length - 20.0).abs())
        .fold(0.0, f64::max);
    let worst_unc = samples
        .iter()
        .map(|s| s.uncovered_length)
        .fold(0.0, f64::max);
    let lo = samples.iter().map(|s| s.segments).min().unwrap_or(0);
    let hi = samples.iter().map(|s| s.segments).max().unwrap_or(0);
    let mut ms: Vec<f64> = samples.iter().map(|s| 1e3 * s.seconds).collect();
    ms.sort_by(f64::total_cmp);
    r.check(Check::at_most(
        "max |coupled length - 20| over the samples",
        worst_len,
        1e-9,
    ));
    r.check(Check::at_most("max uncovered length", worst_unc, 0.0));
    r.check(Check::at_least(
        "distinct segment counts over the turn",
        {
            let mut v: Vec<usize> = samples.iter().map(|s| s.segments).collect();
            v.sort_unstable();
            v.dedup();
            v.len() as f64
        },
        2.0,
    ));
    r.detail("segments_min", lo);
    r.detail("segments_max", hi);
    r.detail(
        "paper_segments",
        "1,597 to 1,940 per step (1,200 elements, 114,688 hexes)",
    );
    r.detail(
        "geometry_ms_median",
        ms.get(ms.len() / 2).copied().unwrap_or(f64::NAN),
    );
    r.detail("samples", &samples);
    Ok(r)
}
