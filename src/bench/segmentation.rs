//! `fbi bench segmentation`: the cost of the coupling geometry per time step.
//!
//! Scene (the size of the paper's rotating lattice: 114,688 hexes, 1,200
//! beam elements): a 112 x 32 x 32 box mesh of [0, 3.5] x [0, 1]^2 (h =
//! 1/32) and a cubic lattice of straight struts, 3 directions x 4 x 4 lines
//! of length 0.5, 25 elements each (element length 0.64 h), centred in the
//! box (so the turned lattice stays inside) and turned about a skew axis by a different angle in every pass, as
//! a rotating structure would be. One pass = pair search + segmentation +
//! projection of 6 Gauss points per segment. Reported: ms per pass (mean
//! per stage, median and minimum of the total over the passes, after one
//! warm-up pass) on the current rayon pool and (mean) on
//! one thread, candidate pairs, segments, and two correctness checks (the
//! lattice lies inside the mesh: nothing uncovered; the Gauss weights
//! reproduce the strut length). Target: <= 20 ms per pass on 2 threads.

use std::time::Instant;

use nalgebra::{Rotation3, Unit, Vector3};

use crate::coupling::geometry::Line;
use crate::coupling::project::{integration_points, ProjectParams};
use crate::coupling::search::{search, SearchParams};
use crate::coupling::segment::{segment, SegmentParams};
use crate::mesh::locate::CellBins;
use crate::mesh::HexMesh;
use crate::report::{Check, Report};

/// Size of the benchmark scene.
#[derive(Clone, Copy, Debug)]
pub struct LatticeBench {
    /// Mesh cells per direction (box [0, 3.5 n_x / 112] x [0, 1]^2 scaled so h is uniform).
    pub cells: [usize; 3],
    /// Lattice lines per direction and side (4 x 4 per direction).
    pub lines: usize,
    /// Elements per strut line.
    pub elements_per_line: usize,
    /// Timed passes.
    pub passes: usize,
}

impl LatticeBench {
    /// The paper-sized scene: 114,688 cells, 1,200 elements.
    pub fn full() -> Self {
        LatticeBench {
            cells: [112, 32, 32],
            lines: 4,
            elements_per_line: 25,
            passes: 20,
        }
    }
}

/// The lattice elements turned by `angle` about a skew axis through the
/// lattice centre.
pub fn lattice(b: &LatticeBench, centre: Vector3<f64>, side: f64, angle: f64) -> Vec<Line> {
    let axis = Unit::new_normalize(Vector3::new(0.3, 1.0, 0.6));
    let rot = Rotation3::from_axis_angle(&axis, angle);
    let mut out = Vec::with_capacity(3 * b.lines * b.lines * b.elements_per_line);
    let pos = |i: usize| -0.5 * side + side * i as f64 / (b.lines - 1).max(1) as f64;
    for dir in 0..3 {
        for i in 0..b.lines {
            for j in 0..b.lines {
                for e in 0..b.elements_per_line {
                    let mut p = [0.0; 3];
                    p[(dir + 1) % 3] = pos(i);
                    p[(dir + 2) % 3] = pos(j);
                    let mut q = p;
                    p[dir] = -0.5 * side + side * e as f64 / b.elements_per_line as f64;
                    q[dir] = -0.5 * side + side * (e + 1) as f64 / b.elements_per_line as f64;
                    let (p, q) = (Vector3::from(p), Vector3::from(q));
                    out.push(Line {
                        a: centre + rot * p,
                        b: centre + rot * q,
                    });
                }
            }
        }
    }
    out
}

/// Runs the benchmark at a given size.
pub fn run(b: &LatticeBench) -> anyhow::Result<Report> {
    let h = 1.0 / b.cells[1] as f64;
    let hi = [
        b.cells[0] as f64 * h,
        b.cells[1] as f64 * h,
        b.cells[2] as f64 * h,
    ];
    let mesh = HexMesh::structured_box(b.cells, [0.0; 3], hi);
    let t0 = Instant::now();
    let bins = CellBins::new(&mesh)?;
    let bins_ms = t0.elapsed().as_secs_f64() * 1e3;
    let centre = Vector3::new(0.5 * hi[0], 0.5 * hi[1], 0.5 * hi[2]);
    let side = 0.5 * hi[1];

    let (sp, gp, pp) = (
        SearchParams::default(),
        SegmentParams::default(),
        ProjectParams::default(),
    );
    let mut n_pairs = Vec::new();
    let mut n_segments = Vec::new();
    let mut n_shared = 0usize;
    let mut worst_uncovered: f64 = 0.0;
    let mut worst_length_err: f64 = 0.0;
    let mut times = [0.0f64; 3];
    let mut pass_ms = Vec::new();
    let mut one_thread_ms = 0.0;
    let n_elements = 3 * b.lines * b.lines * b.elements_per_line;
    let pool1 = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    for pass in 0..=b.passes {
        let angle = 0.1 + 0.37 * pass as f64;
        let lines = lattice(b, centre, side, angle);
        let t = Instant::now();
        let pairs = search(&mesh, &bins, &lines, &sp)?;
        let t_search = t.elapsed().as_secs_f64();
        let seg = segment(&mesh, &bins, &lines, &pairs, &gp)?;
        let t_seg = t.elapsed().as_secs_f64();
        let ip = integration_points(&mesh, &lines, &seg, &pp)?;
        let t_all = t.elapsed().as_secs_f64();
        if pass == 0 {
            continue; // warm-up
        }
        times[0] += t_search;
        times[1] += t_seg - t_search;
        times[2] += t_all - t_seg;
        pass_ms.push(t_all * 1e3);
        // The same pass on one thread.
        let t1 = Instant::now();
        pool1.install(|| -> anyhow::Result<()> {
            let pairs = search(&mesh, &bins, &lines, &sp)?;
            let seg = segment(&mesh, &bins, &lines, &pairs, &gp)?;
            integration_points(&mesh, &lines, &seg, &pp)?;
            Ok(())
        })?;
        one_thread_ms += t1.elapsed().as_secs_f64() * 1e3;

        n_pairs.push(pairs.len());
        n_segments.push(seg.segments.len());
        n_shared += seg
            .segments
            .iter()
            .filter(|s| !s.shared_with.is_empty())
            .count();
        worst_uncovered = worst_uncovered.max(seg.total_uncovered_length());
        let length: f64 = ip.points.iter().map(|p| p.arc_weight()).sum();
        let exact = side * (3 * b.lines * b.lines) as f64;
        worst_length_err = worst_length_err.max((length - exact).abs() / exact);
    }
    let np = b.passes.max(1) as f64;
    let ms = times.map(|t| t * 1e3 / np);
    let total = ms.iter().sum::<f64>();
    pass_ms.sort_by(f64::total_cmp);
    let median = pass_ms.get(pass_ms.len() / 2).copied().unwrap_or(f64::NAN);
    let mut r = Report::new("segmentation");
    // The median is the figure checked: on a shared machine single passes
    // can be slowed down several times by other processes.
    r.check(Check::at_most(
        "search+segmentation+projection ms per pass (median)",
        median,
        20.0,
    ))
    .check(Check::at_most(
        "uncovered length of a lattice inside the mesh",
        worst_uncovered,
        1e-12,
    ))
    .check(Check::at_most(
        "relative error of the strut length from the Gauss weights",
        worst_length_err,
        1e-12,
    ))
    .detail("cells", mesh.n_cells())
    .detail("beam_elements", n_elements)
    .detail("threads", rayon::current_num_threads())
    .detail("passes", b.passes)
    .detail("bins_build_ms", bins_ms)
    .detail("bins_dims", bins.dims())
    .detail("search_ms", ms[0])
    .detail("segmentation_ms", ms[1])
    .detail("projection_ms", ms[2])
    .detail("total_ms", total)
    .detail("total_ms_median", median)
    .detail("total_ms_min", pass_ms.first())
    .detail("total_ms_one_thread", one_thread_ms / np)
    .detail("candidate_pairs_min", n_pairs.iter().min())
    .detail("candidate_pairs_max", n_pairs.iter().max())
    .detail("segments_min", n_segments.iter().min())
    .detail("segments_max", n_segments.iter().max())
    .detail("shared_segments_per_pass", n_shared as f64 / np)
    .detail("gauss_points_per_segment", pp.n_gauss);
    Ok(r)
}

/// `fbi bench segmentation`.
pub fn bench_segmentation() -> anyhow::Result<Report> {
    run(&LatticeBench::full())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small version of the benchmark: the correctness checks hold (the
    /// timing check is not asserted).
    #[test]
    fn small_lattice_is_covered_and_integrates_its_length() {
        let b = LatticeBench {
            cells: [14, 8, 8],
            lines: 3,
            elements_per_line: 6,
            passes: 2,
        };
        let r = run(&b).unwrap();
        for c in r.checks.iter().skip(1) {
            assert!(c.ok, "{} = {} (limit {})", c.what, c.value, c.limit);
        }
        assert!(r.detail["segments_min"].as_u64().unwrap() >= 3 * 9 * 6);
    }
}
