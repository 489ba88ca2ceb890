//! The coupling state between beams and a fluid mesh: per coupled beam, the
//! pair search, segmentation, Gauss points and penalty matrices of its
//! current configuration, rebuilt only when the beam moved.
//!
//! [`Coupler::update`] is called after every change of the beam state. A
//! beam whose centreline DoFs did not change (within
//! [`CouplerParams::move_tol`] of the model size) keeps its pairs, segments
//! and matrices: a rigid obstacle is searched and integrated once. The
//! combined matrices are the concatenation of the per-beam triplets
//! (repeated entries add up wherever they are used).
//!
//! Index conventions follow [`super::penalty`]: fluid rows are mesh point
//! ids, beam rows are *vector* DoF ids `k = i / 3` of the beam system's
//! scalar DoF `i` (positions and tangents come in aligned triples).

use std::ops::Range;
use std::time::Instant;

use nalgebra::Vector3;
use rayon::prelude::*;
use thiserror::Error;

use super::penalty::{coupling_points, CouplingPoint, PenaltyMatrices, ScalarTriplets};
use super::project::{integration_points, ProjectError, ProjectParams};
use super::search::{search, SearchError, SearchParams};
use super::section::{CouplingModel, SectionLines, SectionParams};
use super::segment::{segment, SegmentError, SegmentParams};
use crate::beam::hermite::HermiteElement;
use crate::beam::{BeamState, BeamSystem};
use crate::fluid::CouplingTerms;
use crate::mesh::locate::CellBins;
use crate::mesh::{hex8_shape, HexMesh};

/// Parameters of the coupling geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CouplerParams {
    pub search: SearchParams,
    pub segment: SegmentParams,
    /// Gauss points per segment and projection tolerances.
    pub project: ProjectParams,
    /// The coupling model: centreline or cross-section perimeter lines.
    pub section: SectionParams,
    /// A beam whose centreline DoFs changed by at most `move_tol` times the
    /// beam model size since its geometry was built has not moved. Default
    /// 1e-12 (round-off of a beam at rest stays far below).
    pub move_tol: f64,
}

impl Default for CouplerParams {
    fn default() -> Self {
        CouplerParams {
            search: SearchParams::default(),
            segment: SegmentParams::default(),
            project: ProjectParams::default(),
            section: SectionParams::default(),
            move_tol: 1e-12,
        }
    }
}

#[derive(Debug, Error)]
pub enum CouplingError {
    #[error("coupling/beams: unknown beam '{name}'; known: {known}")]
    UnknownBeam { name: String, known: String },
    #[error("beam element {element}: centreline DoFs are not aligned triples (got {dofs:?})")]
    DofLayout { element: usize, dofs: [usize; 12] },
    #[error("beam '{beam}': pair search: {source}")]
    Search { beam: String, source: SearchError },
    #[error("beam '{beam}': segmentation: {source}")]
    Segment { beam: String, source: SegmentError },
    #[error("beam '{beam}': Gauss point projection failed: {source}")]
    Project { beam: String, source: ProjectError },
    #[error("beam '{beam}': coupling model crossSection needs a positive section radius, found {radius}")]
    NoRadius { beam: String, radius: f64 },
    #[error("{radii} radii given for {beams} beams")]
    RadiiCount { radii: usize, beams: usize },
    #[error("the fluid mesh has {cells} cells, its bins {bins}")]
    BinsMismatch { cells: usize, bins: usize },
}

/// The geometry and matrices of one beam in one configuration.
#[derive(Clone, Debug, Default)]
pub struct BeamGeometry {
    /// Centreline DoF values it was built from.
    snapshot: Vec<f64>,
    pub pairs: usize,
    pub segments: usize,
    /// Segments lying on a face or edge shared by several cells.
    pub shared_segments: usize,
    /// Arc length outside the mesh.
    pub uncovered_length: f64,
    /// Coupled length (sum of the arc-length weights).
    pub coupled_length: f64,
    /// Gauss points (global beam element ids).
    pub points: Vec<CouplingPoint>,
    pub matrices: PenaltyMatrices,
}

#[derive(Clone, Debug)]
struct CoupledBeam {
    name: String,
    elements: Range<usize>,
    /// Scalar centreline DoFs of the elements (for the moved test).
    dofs: Vec<usize>,
    /// Index in the system's beams.
    system_beam: usize,
    /// Cross-section radius (set by [`Coupler::with_radii`]).
    radius: f64,
    geometry: Option<BeamGeometry>,
}

impl CoupledBeam {
    /// Searches, segments and integrates the beam in `state` anew; the
    /// seconds of search, segmentation and integration.
    fn rebuild(
        &mut self,
        mesh: &HexMesh,
        bins: &CellBins,
        system: &BeamSystem,
        state: &BeamState,
        params: &CouplerParams,
        vectors: &[[usize; 4]],
    ) -> Result<[f64; 3], CouplingError> {
        let b = self;
        let curves: Vec<HermiteElement> = b
            .elements
            .clone()
            .map(|e| system.element_hermite(e, state))
            .collect();
        let t0 = Instant::now();
        let radius = b.radius;
        let lines = SectionLines::new(&curves, |_| radius, &params.section);
        let pairs = search(mesh, bins, &lines.curves, &params.search).map_err(|source| {
            CouplingError::Search {
                beam: b.name.clone(),
                source,
            }
        })?;
        let t1 = Instant::now();
        let seg = segment(mesh, bins, &lines.curves, &pairs, &params.segment).map_err(|source| {
            CouplingError::Segment {
                beam: b.name.clone(),
                source,
            }
        })?;
        let t2 = Instant::now();
        let (seg, project) = if params.project.unsegmented {
            let one = ProjectParams {
                n_gauss: 1,
                ..params.project
            };
            (seg.unsegmented(params.project.n_gauss), one)
        } else {
            (seg, params.project)
        };
        let ip = integration_points(mesh, &lines.curves, &seg, &project).map_err(|source| {
            CouplingError::Project {
                beam: b.name.clone(),
                source,
            }
        })?;
        let first = b.elements.start;
        let local = coupling_points(&seg, &ip, &lines, &curves);
        let matrices = assemble_by_segment(mesh, &curves, |e| vectors[first + e], &local);
        let points: Vec<CouplingPoint> = local
            .into_iter()
            .map(|p| CouplingPoint {
                element: p.element + first,
                ..p
            })
            .collect();
        let times = [
            (t1 - t0).as_secs_f64(),
            (t2 - t1).as_secs_f64(),
            t2.elapsed().as_secs_f64(),
        ];
        b.geometry = Some(BeamGeometry {
            snapshot: b.dofs.iter().map(|&d| state.x[d]).collect(),
            pairs: pairs.len(),
            segments: seg.segments.len(),
            shared_segments: seg
                .segments
                .iter()
                .filter(|s| !s.shared_with.is_empty())
                .count(),
            uncovered_length: seg
                .uncovered_length
                .iter()
                .zip(&lines.fraction)
                .map(|(l, f)| l * f)
                .sum(),
            coupled_length: points.iter().map(|p| p.weight).sum(),
            points,
            matrices,
        });
        Ok(times)
    }
}

/// What one [`Coupler::update`] did (times in seconds).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GeometryStats {
    /// Beams searched and integrated anew / reused unchanged.
    pub searched: usize,
    pub reused: usize,
    /// Totals over all coupled beams after the update.
    pub pairs: usize,
    pub segments: usize,
    pub uncovered_length: f64,
    /// Coupled arc length (sum of the Gauss weights) of all coupled beams.
    pub coupled_length: f64,
    pub t_search: f64,
    pub t_segment: f64,
    /// Gauss point projection and matrix assembly.
    pub t_integrate: f64,
}

impl GeometryStats {
    /// Accumulates the work of several updates (counts of the last one).
    pub fn add(&mut self, o: &GeometryStats) {
        self.searched += o.searched;
        self.reused += o.reused;
        self.pairs = o.pairs;
        self.segments = o.segments;
        self.uncovered_length = o.uncovered_length;
        self.coupled_length = o.coupled_length;
        self.t_search += o.t_search;
        self.t_segment += o.t_segment;
        self.t_integrate += o.t_integrate;
    }
}

/// Penalty coupling between a beam system and a fluid mesh.
#[derive(Clone, Debug)]
pub struct Coupler {
    params: CouplerParams,
    penalty: f64,
    beams: Vec<CoupledBeam>,
    /// Vector DoF ids [d1, t1, d2, t2] of every beam element.
    element_vectors: Vec<[usize; 4]>,
    n_vectors: usize,
    matrices: PenaltyMatrices,
    scale: f64,
}

impl Coupler {
    /// Couples the beams named in `names` (all when empty; a polyline's
    /// segments `name[k]` go with `name`) with penalty `penalty`.
    pub fn new(
        system: &BeamSystem,
        names: &[String],
        penalty: f64,
        params: CouplerParams,
    ) -> Result<Self, CouplingError> {
        for n in names {
            if !system.beams().iter().any(|b| base_name(&b.name) == n) {
                let mut known: Vec<&str> =
                    system.beams().iter().map(|b| base_name(&b.name)).collect();
                known.dedup();
                return Err(CouplingError::UnknownBeam {
                    name: n.clone(),
                    known: known.join(", "),
                });
            }
        }
        let mut element_vectors = Vec::with_capacity(system.elements().len());
        for e in 0..system.elements().len() {
            let d = system.element_centreline_dofs(e);
            let ok = (0..4).all(|k| {
                d[3 * k] % 3 == 0 && d[3 * k + 1] == d[3 * k] + 1 && d[3 * k + 2] == d[3 * k] + 2
            });
            if !ok {
                return Err(CouplingError::DofLayout {
                    element: e,
                    dofs: d,
                });
            }
            element_vectors.push(std::array::from_fn(|k| d[3 * k] / 3));
        }
        let beams = system
            .beams()
            .iter()
            .enumerate()
            .filter(|(_, b)| names.is_empty() || names.iter().any(|n| n == base_name(&b.name)))
            .map(|(system_beam, b)| {
                let mut dofs: Vec<usize> = b
                    .elements
                    .clone()
                    .flat_map(|e| system.element_centreline_dofs(e))
                    .collect();
                dofs.sort_unstable();
                dofs.dedup();
                CoupledBeam {
                    name: b.name.clone(),
                    elements: b.elements.clone(),
                    dofs,
                    system_beam,
                    radius: 0.0,
                    geometry: None,
                }
            })
            .collect();
        Ok(Coupler {
            params,
            penalty,
            beams,
            element_vectors,
            n_vectors: system.n_dofs().div_ceil(3),
            matrices: PenaltyMatrices::default(),
            scale: system.size().max(f64::MIN_POSITIVE),
        })
    }

    /// Sets the cross-section radius of every system beam (`radii[i]` of
    /// `system.beams()[i]`); the crossSection model needs a positive radius
    /// on every coupled beam.
    pub fn with_radii(mut self, radii: &[f64]) -> Result<Self, CouplingError> {
        let n = self.beams.iter().map(|b| b.system_beam + 1).max().unwrap_or(0);
        if radii.len() < n {
            return Err(CouplingError::RadiiCount {
                radii: radii.len(),
                beams: n,
            });
        }
        for b in &mut self.beams {
            b.radius = radii[b.system_beam];
        }
        self.check_radii()?;
        Ok(self)
    }

    fn check_radii(&self) -> Result<(), CouplingError> {
        if self.params.section.model == CouplingModel::Line {
            return Ok(());
        }
        match self.beams.iter().find(|b| !(b.radius > 0.0 && b.radius.is_finite())) {
            Some(b) => Err(CouplingError::NoRadius {
                beam: base_name(&b.name).to_string(),
                radius: b.radius,
            }),
            None => Ok(()),
        }
    }

    pub fn penalty(&self) -> f64 {
        self.penalty
    }

    pub fn params(&self) -> &CouplerParams {
        &self.params
    }

    /// The combined K_FF, K_FB, K_BB of the last update.
    pub fn matrices(&self) -> &PenaltyMatrices {
        &self.matrices
    }

    /// Number of beam vector DoFs (length of beam vector arrays).
    pub fn n_beam_vectors(&self) -> usize {
        self.n_vectors
    }

    /// The geometry of every coupled beam (name, geometry of the last update).
    pub fn geometries(&self) -> impl Iterator<Item = (&str, Option<&BeamGeometry>)> {
        self.beams
            .iter()
            .map(|b| (b.name.as_str(), b.geometry.as_ref()))
    }

    /// All Gauss points of the last update.
    pub fn points(&self) -> impl Iterator<Item = &CouplingPoint> {
        self.beams
            .iter()
            .filter_map(|b| b.geometry.as_ref())
            .flat_map(|g| g.points.iter())
    }

    /// Re-searches, re-segments and re-integrates every coupled beam that
    /// moved since its geometry was built (all of them the first time).
    pub fn update(
        &mut self,
        mesh: &HexMesh,
        bins: &CellBins,
        system: &BeamSystem,
        state: &BeamState,
    ) -> Result<GeometryStats, CouplingError> {
        if bins.n_cells() != mesh.n_cells() {
            return Err(CouplingError::BinsMismatch {
                cells: mesh.n_cells(),
                bins: bins.n_cells(),
            });
        }
        self.check_radii()?;
        let mut st = GeometryStats::default();
        let tol = self.params.move_tol * self.scale;
        let moved: Vec<bool> = self
            .beams
            .iter()
            .map(|b| match &b.geometry {
                None => true,
                Some(g) => b
                    .dofs
                    .iter()
                    .zip(&g.snapshot)
                    .any(|(&d, &x0)| !((state.x[d] - x0).abs() <= tol)),
            })
            .collect();
        st.searched = moved.iter().filter(|m| **m).count();
        st.reused = moved.len() - st.searched;
        let changed = st.searched > 0;
        // The moved beams in parallel, one task per beam: the stages'
        // own parallel loops then run inside the task (a fibre's handful of
        // elements is no work to spread over threads). Each beam's result
        // does not depend on the order. The stage times are the beams'
        // sums scaled to the wall time of the whole loop.
        let wall = Instant::now();
        let (params, vectors) = (&self.params, &self.element_vectors);
        let times: Vec<[f64; 3]> = self
            .beams
            .par_iter_mut()
            .zip(moved.par_iter())
            .filter(|(_, m)| **m)
            .map(|(b, _)| b.rebuild(mesh, bins, system, state, params, vectors))
            .collect::<Vec<_>>()
            .into_iter()
            // The first failing beam in input order, as a serial loop.
            .collect::<Result<_, _>>()?;
        let wall = wall.elapsed().as_secs_f64();
        let sum: f64 = times.iter().flatten().sum();
        let share = if sum > 0.0 { wall / sum } else { 0.0 };
        for t in &times {
            st.t_search += t[0] * share;
            st.t_segment += t[1] * share;
            st.t_integrate += t[2] * share;
        }
        if changed {
            let t = Instant::now();
            // The old combined lists go before the new ones are built, and
            // each new one is allocated at its size: with many beams these
            // lists are the coupling's largest allocation.
            self.matrices = PenaltyMatrices::default();
            let gs: Vec<&BeamGeometry> = self
                .beams
                .iter()
                .filter_map(|b| b.geometry.as_ref())
                .collect();
            let cat = |f: fn(&PenaltyMatrices) -> &ScalarTriplets| {
                let mut entries = Vec::with_capacity(gs.iter().map(|g| f(&g.matrices).entries.len()).sum());
                for g in &gs {
                    entries.extend_from_slice(&f(&g.matrices).entries);
                }
                ScalarTriplets { entries }
            };
            self.matrices = PenaltyMatrices {
                k_ff: cat(|m| &m.k_ff),
                k_fb: cat(|m| &m.k_fb),
                k_bb: cat(|m| &m.k_bb),
            };
            st.t_integrate += t.elapsed().as_secs_f64();
        }
        for g in self.beams.iter().filter_map(|b| b.geometry.as_ref()) {
            st.pairs += g.pairs;
            st.segments += g.segments;
            st.uncovered_length += g.uncovered_length;
            st.coupled_length += g.coupled_length;
        }
        Ok(st)
    }

    /// Per coupled beam (a polyline's pieces `name[k]` together, in input
    /// order): its coupled length and the length outside the mesh, of the
    /// last update. Beams not updated yet are left out.
    pub fn coverage(&self) -> Vec<Coverage> {
        let mut out: Vec<Coverage> = Vec::new();
        // Entry of each base name: a lookup, not a scan, with many beams.
        let mut index: std::collections::HashMap<&str, usize> = Default::default();
        for b in &self.beams {
            let Some(g) = &b.geometry else { continue };
            let name = base_name(&b.name);
            let i = match index.get(name) {
                Some(&i) => i,
                None => {
                    index.insert(name, out.len());
                    out.push(Coverage {
                        beam: name.to_string(),
                        coupled: 0.0,
                        outside: 0.0,
                    });
                    out.len() - 1
                }
            };
            out[i].coupled += g.coupled_length;
            out[i].outside += g.uncovered_length;
        }
        out
    }

    /// [`super::section::resolution_warning`] of every coupled beam (a
    /// polyline's pieces together), from the cells of its Gauss points.
    pub fn resolution_warnings(
        &self,
        bins: &CellBins,
        algorithm: super::config::Algorithm,
    ) -> Vec<String> {
        let mut out = Vec::new();
        // The beams of each base name (a polyline's or a suspension's
        // pieces are consecutive), in input order.
        let mut groups: Vec<(&str, Vec<&CoupledBeam>)> = Vec::new();
        for b in &self.beams {
            let name = base_name(&b.name);
            match groups.last_mut() {
                Some((n, list)) if *n == name => list.push(b),
                _ => groups.push((name, vec![b])),
            }
        }
        for (name, list) in groups {
            let beams = || list.iter().copied();
            let radius = beams().map(|b| b.radius).fold(0.0, f64::max);
            let sizes = beams()
                .filter_map(|b| b.geometry.as_ref())
                .flat_map(|g| g.points.iter())
                .map(|p| {
                    let e = bins.cell_box(p.cell).extent();
                    e[0].min(e[1]).min(e[2])
                });
            out.extend(super::section::resolution_warning(
                name,
                self.params.section.model,
                algorithm,
                radius,
                sizes,
            ));
        }
        out
    }

    /// Scalar beam DoF values (`state.v`, forces) as vector DoFs.
    pub fn to_vectors(&self, scalar: &[f64]) -> Vec<Vector3<f64>> {
        (0..self.n_vectors)
            .map(|k| Vector3::from_fn(|c, _| scalar.get(3 * k + c).copied().unwrap_or(0.0)))
            .collect()
    }

    /// Vector DoF values back into a scalar array of `n` entries.
    pub fn to_scalars(&self, v: &[Vector3<f64>], n: usize) -> Vec<f64> {
        let mut out = vec![0.0; n];
        for (k, x) in v.iter().enumerate() {
            for c in 0..3 {
                if let Some(o) = out.get_mut(3 * k + c) {
                    *o = x[c];
                }
            }
        }
        out
    }

    /// The fluid's one-step-theta share of the penalty for a step to
    /// t_{n+1}: with g^n = K_FF^n u^n - K_FB^n v_b^n (`old`, empty at the
    /// start) the momentum residual gets
    /// theta eps (K_FF u - K_FB v_b)^{n+1} + (1 - theta) eps g^n, i.e.
    /// blocks theta eps K_FF and forces theta eps K_FB v_b - (1 - theta) eps g^n.
    pub fn fluid_terms(
        &self,
        theta: f64,
        v_b: &[Vector3<f64>],
        old: &[Vector3<f64>],
        n_nodes: usize,
    ) -> CouplingTerms {
        let e = self.penalty;
        let blocks = self
            .matrices
            .k_ff
            .entries
            .iter()
            .map(|&(a, b, c)| (a, b, theta * e * c))
            .collect();
        let mut f = vec![Vector3::zeros(); n_nodes];
        let mut touched = vec![false; n_nodes];
        for &(a, j, c) in &self.matrices.k_fb.entries {
            f[a] += v_b[j] * (theta * e * c);
            touched[a] = true;
        }
        for (a, g) in old.iter().enumerate() {
            if g.norm_squared() > 0.0 {
                f[a] -= g * ((1.0 - theta) * e);
                touched[a] = true;
            }
        }
        let forces = (0..n_nodes)
            .filter(|&a| touched[a])
            .map(|a| (a, [f[a].x, f[a].y, f[a].z]))
            .collect();
        CouplingTerms { blocks, forces }
    }

    /// eps K_BF v_f on the scalar beam DoFs (`n` entries): the fluid part of
    /// the beam force, which carries the geometric nonlinearity.
    pub fn beam_fluid_force(&self, v_f: &[Vector3<f64>], n: usize) -> Vec<f64> {
        let mut h = vec![Vector3::zeros(); self.n_vectors];
        self.matrices.k_fb.mul_add_transpose(v_f, &mut h);
        let mut out = self.to_scalars(&h, n);
        out.iter_mut().for_each(|x| *x *= self.penalty);
        out
    }

    /// The full force on the beam, eps (K_BF v_f - K_BB v_b), scalar DoFs.
    pub fn beam_force(&self, v_f: &[Vector3<f64>], v_b_scalar: &[f64]) -> Vec<f64> {
        let h = self
            .matrices
            .beam_residual(v_f, &self.to_vectors(v_b_scalar));
        let mut out = self.to_scalars(&h, v_b_scalar.len());
        out.iter_mut().for_each(|x| *x *= self.penalty);
        out
    }

    /// eps K_BB expanded to scalar DoF triplets, times `w`.
    pub fn beam_damping(&self, w: f64) -> Vec<(usize, usize, f64)> {
        let s = w * self.penalty;
        let k_bb = &self.matrices.k_bb.entries;
        let mut out = Vec::with_capacity(3 * k_bb.len());
        out.extend(
            k_bb.iter()
                .flat_map(|&(i, j, v)| (0..3).map(move |c| (3 * i + c, 3 * j + c, s * v))),
        );
        out
    }

    /// Velocity mismatch along the beams at the Gauss points: the L2 norm
    /// (int |v_b - u_f(r)|^2 ds / L)^(1/2) and the largest point value.
    pub fn velocity_mismatch(
        &self,
        mesh: &HexMesh,
        system: &BeamSystem,
        state: &BeamState,
        v_f: &[Vector3<f64>],
    ) -> (f64, f64) {
        let (mut s2, mut len, mut max) = (0.0, 0.0, 0.0f64);
        let mut cache: Option<(usize, HermiteElement)> = None;
        for p in self.points() {
            let vel = match &cache {
                Some((e, h)) if *e == p.element => *h,
                _ => {
                    let h = system.element_hermite_velocity(p.element, state);
                    cache = Some((p.element, h));
                    h
                }
            };
            let vb = vel.r(p.eta);
            let n = hex8_shape(p.xi);
            let uf: Vector3<f64> = mesh.cells[p.cell]
                .iter()
                .zip(n)
                .map(|(&k, w)| v_f[k] * w)
                .sum();
            let d = (vb - uf).norm();
            s2 += p.weight * d * d;
            len += p.weight;
            max = max.max(d);
        }
        if len > 0.0 {
            ((s2 / len).sqrt(), max)
        } else {
            (0.0, 0.0)
        }
    }

    /// The penalty force of the fluid on the beams, eps int (u_f - v_b) ds,
    /// and its moment about the origin, eps int r x (u_f - v_b) ds, at the
    /// Gauss points (r: the centreline point of the section, also in the
    /// crossSection model). The OpenFOAM path reports the same integrals
    /// with its cell velocities (`sidecar::fv::CellCoupling`).
    pub fn beam_force_and_moment(
        &self,
        mesh: &HexMesh,
        system: &BeamSystem,
        state: &BeamState,
        v_f: &[Vector3<f64>],
    ) -> (Vector3<f64>, Vector3<f64>) {
        let (mut force, mut moment) = (Vector3::zeros(), Vector3::zeros());
        let mut cache: Option<(usize, HermiteElement, HermiteElement)> = None;
        for p in self.points() {
            let (r, vel) = match &cache {
                Some((e, r, v)) if *e == p.element => (*r, *v),
                _ => {
                    let r = system.element_hermite(p.element, state);
                    let v = system.element_hermite_velocity(p.element, state);
                    cache = Some((p.element, r, v));
                    (r, v)
                }
            };
            let n = hex8_shape(p.xi);
            let uf: Vector3<f64> = mesh.cells[p.cell]
                .iter()
                .zip(n)
                .map(|(&k, w)| v_f[k] * w)
                .sum();
            let f = (uf - vel.r(p.eta)) * (self.penalty * p.weight);
            force += f;
            moment += r.r(p.eta).cross(&f);
        }
        (force, moment)
    }
}

/// [`super::penalty::assemble`]'s K_FF, K_FB, K_BB with the Gauss points of
/// one segment (consecutive points of the same element and cell) summed in
/// dense 8 x 8, 8 x 4 and 4 x 4 blocks before they are emitted: one sixth of
/// the triplets at 6 points per segment, and no sort (repeated entries add
/// up wherever the matrices are used). K_BB is summed per element.
pub(crate) fn assemble_by_segment(
    mesh: &HexMesh,
    elements: &[HermiteElement],
    element_dofs: impl Fn(usize) -> [usize; 4],
    points: &[CouplingPoint],
) -> PenaltyMatrices {
    let mut ff = Vec::new();
    let mut fb = Vec::new();
    let mut bb = Vec::new();
    let mut kff = [[0.0; 8]; 8];
    let mut kfb = [[0.0; 4]; 8];
    let mut kbb = [[0.0; 4]; 4];
    for (k, p) in points.iter().enumerate() {
        let h = elements[p.element].weights(p.eta);
        let n = hex8_shape(p.xi);
        for a in 0..8 {
            let wa = p.weight * n[a];
            for b in 0..8 {
                kff[a][b] += wa * n[b];
            }
            for c in 0..4 {
                kfb[a][c] += wa * h[c];
            }
        }
        for a in 0..4 {
            for b in 0..4 {
                kbb[a][b] += p.weight * h[a] * h[b];
            }
        }
        let next = points.get(k + 1);
        let dofs = element_dofs(p.element);
        if next.is_none_or(|q| q.element != p.element || q.cell != p.cell) {
            let nodes = &mesh.cells[p.cell];
            for a in 0..8 {
                for b in 0..8 {
                    ff.push((nodes[a], nodes[b], kff[a][b]));
                }
                for c in 0..4 {
                    fb.push((nodes[a], dofs[c], kfb[a][c]));
                }
            }
            kff = [[0.0; 8]; 8];
            kfb = [[0.0; 4]; 8];
        }
        if next.is_none_or(|q| q.element != p.element) {
            for a in 0..4 {
                for b in 0..4 {
                    bb.push((dofs[a], dofs[b], kbb[a][b]));
                }
            }
            kbb = [[0.0; 4]; 4];
        }
    }
    PenaltyMatrices {
        k_ff: ScalarTriplets { entries: ff },
        k_fb: ScalarTriplets { entries: fb },
        k_bb: ScalarTriplets { entries: bb },
    }
}

/// `name[k]` -> `name`.
/// How much of a beam the fluid mesh holds (lengths in the current
/// configuration, m).
#[derive(Clone, Debug, PartialEq)]
pub struct Coverage {
    pub beam: String,
    /// Coupled length (sum of the Gauss weights of its segments).
    pub coupled: f64,
    /// Arc length outside every cell: not coupled.
    pub outside: f64,
}

impl Coverage {
    pub fn length(&self) -> f64 {
        self.coupled + self.outside
    }

    /// Where the beam is: a part outside counts from 1e-9 of its length
    /// (round-off of a beam ending on the boundary stays far below).
    pub fn state(&self) -> CoverageState {
        let tol = 1e-9 * self.length();
        if self.outside <= tol {
            CoverageState::Inside
        } else if self.coupled <= tol {
            CoverageState::Outside
        } else {
            CoverageState::Partly
        }
    }

    /// `0.125 of 0.5 m (25 %) outside` (6 significant digits).
    pub fn outside_text(&self) -> String {
        let l = self.length();
        let pct = if l > 0.0 {
            100.0 * self.outside / l
        } else {
            0.0
        };
        format!(
            "{} of {} m ({} %) outside",
            round_sig(self.outside),
            round_sig(l),
            round_sig(pct)
        )
    }
}

/// Whether a beam is inside the fluid mesh.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CoverageState {
    Inside,
    Partly,
    Outside,
}

/// `x` to 6 significant digits, without trailing zeros (0.125, 25, 1.3e-5).
pub fn round_sig(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let r: f64 = format!("{x:.5e}").parse().unwrap_or(x);
    format!("{r}")
}

/// The set-up warnings of a coupling: one line per beam that lies partly or
/// entirely outside the fluid mesh (those parts are not coupled).
pub fn coverage_warnings(coverage: &[Coverage]) -> Vec<String> {
    coverage
        .iter()
        .filter_map(|c| match c.state() {
            CoverageState::Inside => None,
            CoverageState::Partly => Some(format!(
                "beam '{}': {} the fluid mesh, not coupled",
                c.beam,
                c.outside_text()
            )),
            CoverageState::Outside => Some(format!(
                "beam '{}': {} the fluid mesh, not coupled: the beam runs uncoupled",
                c.beam,
                c.outside_text()
            )),
        })
        .collect()
}

fn base_name(n: &str) -> &str {
    n.split('[').next().unwrap_or(n)
}

/// Norms of the constraint on the fluid side, g = K_FF v_f - K_FB v_b.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ConstraintNorms {
    /// ||g|| (Euclidean over all nodal components).
    pub violation: f64,
    /// ||eps g||.
    pub force_l2: f64,
    /// |sum_a eps g_a|: the net penalty force on the fluid (minus the net
    /// force on the beams; N_k sum to one).
    pub force_total: f64,
}

impl Coupler {
    /// [`ConstraintNorms`] of the current matrices.
    pub fn constraint(&self, v_f: &[Vector3<f64>], v_b: &[Vector3<f64>]) -> ConstraintNorms {
        let g = self.matrices.fluid_residual(v_f, v_b);
        let violation = g.iter().map(|x| x.norm_squared()).sum::<f64>().sqrt();
        let total: Vector3<f64> = g.iter().sum();
        ConstraintNorms {
            violation,
            force_l2: self.penalty * violation,
            force_total: self.penalty * total.norm(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::beam::cases::{line_nodes, props};
    use crate::beam::system::{BeamSpec, ElementType};

    fn rod(start: [f64; 3], end: [f64; 3], n: usize) -> BeamSystem {
        let spec = BeamSpec {
            name: "rod".into(),
            element: ElementType::TorsionFree,
            props: props(1e4, 1.0, 1.0),
            nodes: line_nodes(start, end, n),
            triads: None,
        };
        BeamSystem::new(&[spec], &[]).unwrap()
    }

    #[test]
    fn unmoved_beams_reuse_their_geometry_and_moved_ones_do_not() {
        let mesh = HexMesh::structured_box([4, 4, 4], [0.0; 3], [1.0; 3]);
        let bins = CellBins::new(&mesh).unwrap();
        let mut sys = rod([0.1, 0.3, 0.35], [0.9, 0.6, 0.4], 3);
        let mut c = Coupler::new(&sys, &[], 10.0, CouplerParams::default()).unwrap();
        let s = c.update(&mesh, &bins, &sys, sys.state()).unwrap();
        assert_eq!((s.searched, s.reused), (1, 0));
        assert!(s.segments > 3 && s.pairs >= s.segments);
        // K_FF sums to the coupled length (the rod is straight and inside).
        let len: f64 = Vector3::new(0.8, 0.3, 0.05).norm();
        assert!((c.matrices().k_ff.sum() - len).abs() < 1e-12);
        let s = c.update(&mesh, &bins, &sys, sys.state()).unwrap();
        assert_eq!((s.searched, s.reused), (0, 1));
        let mut st = sys.state().clone();
        for x in st.x.iter_mut() {
            *x += 1e-3;
        }
        sys.set_state(st);
        let s = c.update(&mesh, &bins, &sys, sys.state()).unwrap();
        assert_eq!((s.searched, s.reused), (1, 0));
        assert!(Coupler::new(&sys, &["nope".into()], 1.0, CouplerParams::default()).is_err());
    }

    /// The segment-summed matrices act like penalty::assemble's (the same
    /// products with any vectors, to round-off).
    #[test]
    fn segment_sums_act_like_the_point_by_point_assembly() {
        let mesh = HexMesh::structured_box([5, 4, 3], [0.0; 3], [1.0; 3]);
        let bins = CellBins::new(&mesh).unwrap();
        let sys = rod([0.05, 0.1, 0.2], [0.95, 0.8, 0.7], 3);
        let mut c = Coupler::new(&sys, &[], 1.0, CouplerParams::default()).unwrap();
        c.update(&mesh, &bins, &sys, sys.state()).unwrap();
        let pts: Vec<CouplingPoint> = c.points().copied().collect();
        let curves: Vec<HermiteElement> = (0..3)
            .map(|e| sys.element_hermite(e, sys.state()))
            .collect();
        let vec_of = |e: usize| c.element_vectors[e];
        let reference = super::super::penalty::assemble(&mesh, &curves, vec_of, &pts);
        let fast = assemble_by_segment(&mesh, &curves, vec_of, &pts);
        assert!(fast.k_ff.entries.len() * 3 < reference.k_ff.entries.len() * 6);
        let vf: Vec<Vector3<f64>> = mesh
            .points
            .iter()
            .map(|p| Vector3::new(p.x.sin(), p.y * p.z, 1.0 - p.x))
            .collect();
        let vb: Vec<Vector3<f64>> = (0..c.n_beam_vectors())
            .map(|k| Vector3::new(k as f64, 1.0, -0.5 * k as f64))
            .collect();
        let (a, b) = (
            reference.fluid_residual(&vf, &vb),
            fast.fluid_residual(&vf, &vb),
        );
        let (ra, rb) = (
            reference.beam_residual(&vf, &vb),
            fast.beam_residual(&vf, &vb),
        );
        for (x, y) in a.iter().zip(&b).chain(ra.iter().zip(&rb)) {
            assert!((x - y).norm() < 1e-14, "{x} vs {y}");
        }
        assert!((reference.k_ff.sum() - fast.k_ff.sum()).abs() < 1e-14);
    }

    fn coupled_length(sys: &BeamSystem, mesh: &HexMesh, section: SectionParams, r: f64) -> f64 {
        let bins = CellBins::new(mesh).unwrap();
        let params = CouplerParams {
            section,
            ..Default::default()
        };
        let mut c = Coupler::new(sys, &[], 10.0, params)
            .unwrap()
            .with_radii(&[r])
            .unwrap();
        let s = c.update(mesh, &bins, sys, sys.state()).unwrap();
        assert!((s.coupled_length - c.matrices().k_ff.sum()).abs() < 1e-12);
        c.matrices().k_ff.sum()
    }

    /// eps keeps its meaning: per unit length the cross-section points weigh
    /// what the line model's do (K_FF sums to the coupled length in both),
    /// on a straight rod and on a curved one, with and without a centre
    /// share.
    #[test]
    fn cross_section_weights_sum_to_the_line_models_per_length() {
        use crate::coupling::section::CouplingModel;
        let mesh = HexMesh::structured_box([8, 8, 8], [0.0; 3], [1.0; 3]);
        let (nodes, _, _) = crate::beam::cases::arc_nodes(
            [0.5, 0.2, 0.5],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            0.3,
            std::f64::consts::FRAC_PI_2,
            4,
        );
        let arc = BeamSystem::new(
            &[BeamSpec {
                name: "arc".into(),
                element: ElementType::TorsionFree,
                props: props(1e4, 1.0, 1.0),
                nodes,
                triads: None,
            }],
            &[],
        )
        .unwrap();
        for sys in [rod([0.1, 0.3, 0.35], [0.9, 0.6, 0.4], 3), arc] {
            let line = coupled_length(&sys, &mesh, SectionParams::default(), 0.0);
            for (points, centre_weight) in [(8, 0.0), (5, 0.3)] {
                let xs = SectionParams {
                    model: CouplingModel::CrossSection,
                    points,
                    centre_weight,
                };
                let l = coupled_length(&sys, &mesh, xs, 0.04);
                assert!((l - line).abs() < 1e-9 * line, "{l} vs {line}");
            }
        }
        // Radius 0 with crossSection is an error naming the beam.
        let sys = rod([0.1, 0.3, 0.35], [0.9, 0.6, 0.4], 3);
        let xs = CouplerParams {
            section: SectionParams {
                model: CouplingModel::CrossSection,
                ..Default::default()
            },
            ..Default::default()
        };
        let e = Coupler::new(&sys, &[], 1.0, xs)
            .unwrap()
            .with_radii(&[0.0])
            .unwrap_err();
        assert!(e.to_string().contains("beam 'rod'"), "{e}");
    }

    #[test]
    fn matching_velocities_give_no_constraint_and_no_force() {
        let mesh = HexMesh::structured_box([3, 3, 3], [0.0; 3], [1.0; 3]);
        let bins = CellBins::new(&mesh).unwrap();
        let sys = rod([0.2, 0.2, 0.5], [0.8, 0.7, 0.5], 4);
        let mut c = Coupler::new(&sys, &[], 100.0, CouplerParams::default()).unwrap();
        c.update(&mesh, &bins, &sys, sys.state()).unwrap();
        let u = Vector3::new(0.3, -0.2, 0.1);
        let v_f = vec![u; mesh.n_points()];
        // Beam translating with u: positions move with u, tangents are fixed.
        let mut v = vec![0.0; sys.n_dofs()];
        for nd in &sys.beam(0).nodes {
            v[nd.pos..nd.pos + 3].copy_from_slice(u.as_slice());
        }
        let vb = c.to_vectors(&v);
        let n = c.constraint(&v_f, &vb);
        assert!(n.violation < 1e-13 && n.force_total < 1e-11, "{n:?}");
        assert!(c.beam_force(&v_f, &v).iter().all(|f| f.abs() < 1e-11));
        let (l2, max) = c.velocity_mismatch(&mesh, &sys, sys.state(), &v_f);
        assert!(
            (l2 - u.norm()).abs() < 1e-12 && (max - u.norm()).abs() < 1e-12,
            "beam at rest vs moving fluid"
        );
        // The fluid terms with theta = 1 and a beam at rest: eps K_FF blocks, no forces.
        let t = c.fluid_terms(
            1.0,
            &vec![Vector3::zeros(); c.n_beam_vectors()],
            &[],
            mesh.n_points(),
        );
        let total: f64 = t.blocks.iter().map(|b| b.2).sum();
        let len: f64 = Vector3::new(0.6, 0.5, 0.0).norm();
        assert!((total - 100.0 * len).abs() < 1e-10);
        assert!(t.forces.iter().all(|f| f.1 == [0.0; 3]));
    }
}
