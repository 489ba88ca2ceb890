//! Gauss points per segment, projected into the segment's cell: the
//! quadrature points of the coupling integrals (Gauss-point-to-segment).
//!
//! On a segment [eta_a, eta_b] the n-point Gauss–Legendre rule gives points
//! eta_i with weights w_i (eta_b - eta_a) / 2: `weight` integrates over the
//! element parameter eta. The arc-length Jacobian of the current
//! configuration, |r'(eta_i)|, is stored separately in `ds_deta`, so the
//! consumer picks the measure: `weight * ds_deta` integrates over the current
//! arc length, `weight * l / 2` over the reference arc length of an element
//! of initial length l.

use rayon::prelude::*;
use thiserror::Error;

use super::geometry::{Curve, GaussRule};
use super::segment::{Segment, Segmentation};
use crate::mesh::trilinear::{xi_max_norm, Inverse, InverseParams, Trilinear};
use crate::mesh::HexMesh;

/// A quadrature point on a beam element and its image in a fluid cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProjectionPoint {
    /// Element parameter.
    pub eta: f64,
    /// Local coordinates in the segment's cell.
    pub xi: [f64; 3],
    /// Quadrature weight for integrals over eta (Gauss weight times
    /// (eta_b - eta_a) / 2).
    pub weight: f64,
    /// |dr/deta| at eta (current configuration).
    pub ds_deta: f64,
}

impl ProjectionPoint {
    /// Weight for integrals over the current arc length.
    pub fn arc_weight(&self) -> f64 {
        self.weight * self.ds_deta
    }
}

/// Parameters of [`integration_points`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProjectParams {
    /// Gauss points per segment. Default 6 (as 4C).
    pub n_gauss: usize,
    /// Newton parameters of the projection (its `inside_tol` decides
    /// whether a point counts as inside; default 1e-8).
    pub inverse: InverseParams,
    /// The rule over whole elements, not per segment (4C's
    /// `gauss_point_projection`; [`super::segment::Segmentation::unsegmented`]).
    /// Default false.
    pub unsegmented: bool,
}

impl Default for ProjectParams {
    fn default() -> Self {
        ProjectParams {
            n_gauss: 6,
            inverse: InverseParams::default(),
            unsegmented: false,
        }
    }
}

#[derive(Debug, Error, PartialEq)]
pub enum ProjectError {
    #[error("beam element {element}, cell {cell}: projection of the Gauss point at eta = {eta} did not converge")]
    NotConverged {
        element: usize,
        cell: usize,
        eta: f64,
    },
    #[error("beam element {element}, cell {cell}: Gauss point at eta = {eta} projects outside the cell, xi = {xi:?}")]
    Outside {
        element: usize,
        cell: usize,
        eta: f64,
        xi: [f64; 3],
    },
    #[error(
        "segment {segment} refers to beam element {element}, but there are {n_elements} curves"
    )]
    ElementOutOfRange {
        segment: usize,
        element: usize,
        n_elements: usize,
    },
}

/// Projects the Gauss points of one segment into its cell, writing them
/// into `out` (one per rule point). Errors when a point does not project
/// inside the cell within `params.inverse.inside_tol`.
pub fn project_segment<C: Curve + ?Sized>(
    mesh: &HexMesh,
    curve: &C,
    seg: &Segment,
    rule: &GaussRule,
    params: &InverseParams,
    out: &mut [ProjectionPoint],
) -> Result<(), ProjectError> {
    let hex = Trilinear::of_cell(mesh, seg.cell);
    let mut xi0 = [0.0; 3];
    for ((eta, w), o) in rule.on(seg.eta_a, seg.eta_b).zip(out.iter_mut()) {
        let (res, _) = hex.inverse_from(&curve.r(eta), xi0, params);
        let xi = match res {
            Inverse::Inside { xi } => xi,
            Inverse::Outside { xi } => {
                return Err(ProjectError::Outside {
                    element: seg.beam_element,
                    cell: seg.cell,
                    eta,
                    xi,
                })
            }
            Inverse::NotConverged { .. } => {
                return Err(ProjectError::NotConverged {
                    element: seg.beam_element,
                    cell: seg.cell,
                    eta,
                })
            }
        };
        debug_assert!(xi_max_norm(xi) <= 1.0 + params.inside_tol);
        xi0 = xi;
        *o = ProjectionPoint {
            eta,
            xi,
            weight: w,
            ds_deta: curve.dr(eta).norm(),
        };
    }
    Ok(())
}

/// The Gauss points of all segments.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IntegrationPoints {
    /// Points per segment (the rule's size).
    pub per_segment: usize,
    /// Points of segment i are `points[i * per_segment..(i + 1) * per_segment]`.
    pub points: Vec<ProjectionPoint>,
}

impl IntegrationPoints {
    pub fn of_segment(&self, i: usize) -> &[ProjectionPoint] {
        &self.points[i * self.per_segment..(i + 1) * self.per_segment]
    }

    /// Every point with its segment (beam element, cell, sharing), in the
    /// order of `segmentation.segments`.
    pub fn with_segments<'a>(
        &'a self,
        segmentation: &'a Segmentation,
    ) -> impl Iterator<Item = (&'a Segment, &'a ProjectionPoint)> + 'a {
        segmentation
            .segments
            .iter()
            .enumerate()
            .flat_map(move |(i, s)| self.of_segment(i).iter().map(move |p| (s, p)))
    }
}

/// Projects the Gauss points of every segment, in parallel over segments.
pub fn integration_points<C: Curve>(
    mesh: &HexMesh,
    curves: &[C],
    segmentation: &Segmentation,
    params: &ProjectParams,
) -> Result<IntegrationPoints, ProjectError> {
    let rule = GaussRule::legendre(params.n_gauss);
    let n = rule.len();
    for (i, s) in segmentation.segments.iter().enumerate() {
        if s.beam_element >= curves.len() {
            return Err(ProjectError::ElementOutOfRange {
                segment: i,
                element: s.beam_element,
                n_elements: curves.len(),
            });
        }
    }
    let zero = ProjectionPoint {
        eta: 0.0,
        xi: [0.0; 3],
        weight: 0.0,
        ds_deta: 0.0,
    };
    let mut points = vec![zero; n * segmentation.segments.len()];
    points
        .par_chunks_mut(n)
        .zip(segmentation.segments.par_iter())
        .try_for_each(|(out, seg)| {
            project_segment(
                mesh,
                &curves[seg.beam_element],
                seg,
                &rule,
                &params.inverse,
                out,
            )
        })?;
    Ok(IntegrationPoints {
        per_segment: n,
        points,
    })
}
