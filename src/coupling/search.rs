//! Pair search: which fluid cells may a beam element touch?
//!
//! Each element is cut into a few pieces of equal parameter length, each no
//! longer than about one mean cell edge; each piece is bounded by the box of
//! the Bezier control points of its cubic (a true bound of the curve), the
//! box is inflated by [`SearchParams::margin`], and every cell whose bounding
//! box overlaps it is a candidate. Subdividing keeps the candidate set of a
//! long diagonal element close to the cells along it instead of the whole
//! block its single box would cover. The result is conservative: every cell
//! the curve meets is a candidate.

use rayon::prelude::*;
use thiserror::Error;

use super::geometry::Curve;
use crate::mesh::locate::CellBins;
use crate::mesh::HexMesh;

/// A beam element and a fluid cell whose bounding boxes overlap.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct CandidatePair {
    pub beam_element: usize,
    pub cell: usize,
}

/// Parameters of [`search`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchParams {
    /// Absolute inflation of the curve boxes (length units). Use a positive
    /// value to keep candidates valid while the beam moves by up to that
    /// distance. Default 0 (the boxes are exact bounds already; cell boxes
    /// carry their own round-off inflation).
    pub margin: f64,
    /// Largest piece of an element bounded by one box, in mean cell edges
    /// ([`CellBins::mean_cell_edge`]). Default 1.
    pub piece_length: f64,
    /// Cap on the pieces per element. Default 4096.
    pub max_pieces: usize,
}

impl Default for SearchParams {
    fn default() -> Self {
        SearchParams {
            margin: 0.0,
            piece_length: 1.0,
            max_pieces: 4096,
        }
    }
}

#[derive(Debug, Error, PartialEq)]
pub enum SearchError {
    #[error("beam element {element}: non-finite centreline position")]
    NonFiniteCurve { element: usize },
    #[error("the cell bins were built for {bins} cells, the mesh has {mesh}")]
    BinsMismatch { bins: usize, mesh: usize },
}

/// Upper bound of the arc length of `c` on [a, b]: the length of the cubic
/// Bezier control polygon (exact for straight lines).
pub(crate) fn polygon_length<C: Curve + ?Sized>(c: &C, a: f64, b: f64) -> f64 {
    let p = super::geometry::cubic_bezier_points(c, a, b);
    (p[1] - p[0]).norm() + (p[2] - p[1]).norm() + (p[3] - p[2]).norm()
}

/// Number of equal-eta pieces so each is at most `h` long (by the control
/// polygon bound), clamped to [1, max].
pub(crate) fn pieces_for<C: Curve + ?Sized>(c: &C, h: f64, max: usize) -> usize {
    let l = polygon_length(c, -1.0, 1.0);
    let n = (l / h).ceil();
    if n.is_finite() && n >= 1.0 {
        (n as usize).min(max.max(1))
    } else {
        1
    }
}

/// Candidate cells of one element, ascending, into `out` (cleared first).
pub fn candidates_of<C: Curve + ?Sized>(
    bins: &CellBins,
    curve: &C,
    params: &SearchParams,
    out: &mut Vec<usize>,
) {
    out.clear();
    let n = pieces_for(
        curve,
        params.piece_length * bins.mean_cell_edge(),
        params.max_pieces,
    );
    for i in 0..n {
        let a = -1.0 + 2.0 * i as f64 / n as f64;
        let b = if i + 1 == n {
            1.0
        } else {
            -1.0 + 2.0 * (i + 1) as f64 / n as f64
        };
        let q = curve.bound(a, b).inflated(params.margin);
        bins.for_each_cell_overlapping(&q, |c| out.push(c));
    }
    out.sort_unstable();
    out.dedup();
}

/// All candidate pairs, sorted by (beam element, cell). Parallel over elements.
pub fn search<C: Curve>(
    mesh: &HexMesh,
    bins: &CellBins,
    curves: &[C],
    params: &SearchParams,
) -> Result<Vec<CandidatePair>, SearchError> {
    if bins.n_cells() != mesh.n_cells() {
        return Err(SearchError::BinsMismatch {
            bins: bins.n_cells(),
            mesh: mesh.n_cells(),
        });
    }
    search_bins(bins, curves, params)
}

/// [`search`] on the cell boxes alone (the candidates need nothing else),
/// for meshes that are not a [`HexMesh`].
pub fn search_bins<C: Curve>(
    bins: &CellBins,
    curves: &[C],
    params: &SearchParams,
) -> Result<Vec<CandidatePair>, SearchError> {
    let per: Vec<Vec<CandidatePair>> = curves
        .par_iter()
        .enumerate()
        .map_init(Vec::new, |cells, (e, c)| {
            if !curve_is_finite(c) {
                return Err(SearchError::NonFiniteCurve { element: e });
            }
            candidates_of(bins, c, params, cells);
            Ok(cells
                .iter()
                .map(|&cell| CandidatePair {
                    beam_element: e,
                    cell,
                })
                .collect())
        })
        .collect::<Result<_, _>>()?;
    Ok(per.concat())
}

/// Positions and tangents at both ends finite (enough for a cubic), and a
/// finite bound.
pub(crate) fn curve_is_finite<C: Curve + ?Sized>(c: &C) -> bool {
    let ends = [c.r(-1.0), c.r(1.0), c.dr(-1.0), c.dr(1.0)];
    ends.iter().all(|v| v.iter().all(|x| x.is_finite())) && c.bound(-1.0, 1.0).is_finite()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coupling::geometry::Line;
    use crate::mesh::trilinear::{InverseParams, Trilinear};
    use nalgebra::Vector3;

    #[test]
    fn candidates_contain_every_cell_the_curve_meets() {
        let m = HexMesh::structured_box([10, 10, 10], [0.0; 3], [1.0; 3]);
        let bins = CellBins::new(&m).unwrap();
        let lines = [
            Line {
                a: Vector3::new(0.01, 0.02, 0.03),
                b: Vector3::new(0.97, 0.91, 0.88),
            },
            Line {
                a: Vector3::new(0.5, 0.5, -0.5),
                b: Vector3::new(0.5, 0.5, 1.5),
            },
            Line {
                a: Vector3::new(0.3, 0.3, 0.3),
                b: Vector3::new(0.31, 0.3, 0.3),
            },
        ];
        let pairs = search(&m, &bins, &lines, &SearchParams::default()).unwrap();
        assert!(pairs.windows(2).all(|w| w[0] < w[1]), "sorted and unique");
        let params = InverseParams::default();
        for (e, l) in lines.iter().enumerate() {
            for i in 0..=2000 {
                let p = l.r(-1.0 + i as f64 / 1000.0);
                for c in (0..m.n_cells()).filter(|&c| bins.cell_box(c).contains(&p)) {
                    if Trilinear::of_cell(&m, c).inverse(&p, &params).is_inside() {
                        assert!(
                            pairs
                                .binary_search(&CandidatePair {
                                    beam_element: e,
                                    cell: c
                                })
                                .is_ok(),
                            "element {e} meets cell {c} at {p:?}"
                        );
                    }
                }
            }
        }
        // The diagonal element is bounded piecewise: far fewer candidates
        // than the 1000 cells its single bounding box covers.
        let n0 = pairs.iter().filter(|p| p.beam_element == 0).count();
        assert!(n0 < 200, "{n0} candidates");
        // The vertical line at a node: the 4 columns of cells around it.
        assert_eq!(pairs.iter().filter(|p| p.beam_element == 1).count(), 40);
    }

    #[test]
    fn non_finite_curves_are_rejected() {
        let m = HexMesh::structured_box([2, 2, 2], [0.0; 3], [1.0; 3]);
        let bins = CellBins::new(&m).unwrap();
        let l = [Line {
            a: Vector3::new(0.0, f64::NAN, 0.0),
            b: Vector3::new(1.0, 1.0, 1.0),
        }];
        assert_eq!(
            search(&m, &bins, &l, &SearchParams::default()).unwrap_err(),
            SearchError::NonFiniteCurve { element: 0 }
        );
    }
}
