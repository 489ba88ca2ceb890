//! Boundary conditions as node roles: which velocity rows are Dirichlet,
//! which slip (tangential momentum + normal constraint), which patches add
//! a traction, which pressure is pinned. Built once per mesh by
//! [`Boundary::new`]; every Newton iteration then writes the data into the
//! trial state ([`Boundary::impose`]) and replaces the constrained rows
//! ([`Boundary::constrain_residual`], [`Boundary::constrain_matrix`]).

use nalgebra::{Point3, Vector3};

use crate::fluid::bc::{
    FluidBcs, PressureReference, TimeFunction, VelocityBc, SLIP_CORNER_ANGLE_DEG,
};
use crate::fluid::element::GAUSS2;
use crate::fluid::sparse::Pattern;
use crate::fluid::FluidError;
use crate::mesh::HexMesh;

/// How the velocity rows of a slip node are replaced: rows `free` become the
/// combination `v . (R_0, R_1, R_2)` of the momentum rows (tangential
/// equations), rows `fixed` become the constraint `c . u = 0`.
#[derive(Clone, Debug)]
pub(super) struct SlipNode {
    node: usize,
    free: Vec<(usize, [f64; 3])>,
    fixed: Vec<(usize, [f64; 3])>,
    /// Orthonormal basis of the constrained directions.
    normals: Vec<[f64; 3]>,
}

/// Where the value of a fixed component of a [`PartialNode`] comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
enum ComponentValue {
    /// Component `i` of the `Components` condition with this index.
    Bc(usize),
    /// Zero: the normal of an axis-aligned slip wall through the node.
    Zero,
}

/// A node with some velocity components fixed (`Components` patches).
#[derive(Clone, Debug)]
struct PartialNode {
    node: usize,
    comps: [Option<ComponentValue>; 3],
}

/// (node, vector) pairs, e.g. nodal integrals of N n.
type NodalVectors = Vec<(usize, [f64; 3])>;

/// The boundary data of one mesh and its conditions (per mesh): the
/// conditions per patch, Dirichlet and slip nodes, traction weights and
/// the pressure reference.
pub(super) struct Boundary {
    bcs: Vec<VelocityBc>,
    /// Patch name of each entry of `bcs` (for error messages).
    bc_patch: Vec<String>,
    /// Dirichlet nodes and the index of the BC that fixes them.
    fixed: Vec<(usize, usize)>,
    /// Per node: its velocity is Dirichlet data (one of `fixed`).
    dirichlet: Vec<bool>,
    slip: Vec<SlipNode>,
    /// Nodes with some components fixed, the others free.
    partial: Vec<PartialNode>,
    /// Per traction BC: (bc index, nodal integrals of N n over its faces).
    traction: Vec<(usize, NodalVectors)>,
    pressure_ref: Option<(usize, f64)>,
}

impl Boundary {
    /// Checks that every patch has exactly one condition whose time
    /// functions evaluate, then assigns node roles (NoSlip > Dirichlet >
    /// Components > Slip > traction/free), slip normals, traction weights
    /// and the pressure reference.
    pub(super) fn new(mesh: &HexMesh, bcs: &FluidBcs) -> Result<Boundary, FluidError> {
        let bc_of_patch = bc_of_patch(mesh, bcs)?;
        let bc_list: Vec<VelocityBc> = bcs.patches.iter().map(|p| p.bc.clone()).collect();
        check_time_functions(&bc_list, bcs)?;
        let role = node_roles(mesh, &bc_of_patch, &bc_list);
        let fixed: Vec<(usize, usize)> = role
            .iter()
            .enumerate()
            .filter_map(|(n, r)| r.filter(|(rr, _)| *rr >= RANK_DIRICHLET).map(|(_, b)| (n, b)))
            .collect();
        let slip = slip_nodes(mesh, &bc_of_patch, &bc_list, &role);
        let partial = partial_nodes(mesh, &bc_of_patch, &bc_list, &role, bcs)?;
        let traction = traction_weights(mesh, &bc_of_patch, &bc_list);
        let pressure_ref =
            pressure_reference(mesh, bcs.pressure_reference, &bc_list, &bc_of_patch)?;
        let mut dirichlet = vec![false; mesh.n_points()];
        for &(n, _) in &fixed {
            dirichlet[n] = true;
        }
        for p in &partial {
            dirichlet[p.node] = p.comps.iter().all(|c| c.is_some());
        }
        Ok(Boundary {
            bcs: bc_list,
            bc_patch: bcs.patches.iter().map(|p| p.patch.clone()).collect(),
            fixed,
            dirichlet,
            slip,
            partial,
            traction,
            pressure_ref,
        })
    }

    /// The rows of the fixed components of the partially fixed nodes.
    fn partial_rows(&self) -> impl Iterator<Item = usize> + '_ {
        self.partial.iter().flat_map(|p| {
            (0..3)
                .filter(|&i| p.comps[i].is_some())
                .map(move |i| 4 * p.node + i)
        })
    }

    /// Per node: whether its whole velocity is Dirichlet data.
    pub(super) fn dirichlet(&self) -> &[bool] {
        &self.dirichlet
    }

    /// Puts the boundary data at `t` into the trial state: Dirichlet
    /// values, slip velocities projected onto the wall, the reference
    /// pressure.
    pub(super) fn impose(
        &self,
        mesh: &HexMesh,
        trial: &mut [f64],
        t: f64,
    ) -> Result<(), FluidError> {
        for &(n, b) in &self.fixed {
            let u = eval_dirichlet(&self.bcs[b], &mesh.points[n], t).map_err(|e| {
                FluidError::TimeFunction {
                    patch: self.bc_patch[b].clone(),
                    source: e,
                }
            })?;
            trial[4 * n..4 * n + 3].copy_from_slice(&u);
        }
        for p in &self.partial {
            for (i, c) in p.comps.iter().enumerate() {
                trial[4 * p.node + i] = match c {
                    None => continue,
                    Some(ComponentValue::Zero) => 0.0,
                    Some(ComponentValue::Bc(b)) => {
                        let VelocityBc::Components { value, .. } = &self.bcs[*b] else {
                            unreachable!("a partial node's value comes from a Components condition")
                        };
                        value[i].eval(t).map_err(|e| FluidError::TimeFunction {
                            patch: self.bc_patch[*b].clone(),
                            source: e,
                        })?
                    }
                };
            }
        }
        for s in &self.slip {
            let u = &mut trial[4 * s.node..4 * s.node + 3];
            for q in &s.normals {
                let un = u[0] * q[0] + u[1] * q[1] + u[2] * q[2];
                for i in 0..3 {
                    u[i] -= un * q[i];
                }
            }
        }
        if let Some((n, v)) = self.pressure_ref {
            trial[4 * n + 3] = v;
        }
        Ok(())
    }

    /// The traction patches' `p(t) int N n dA` into the residual.
    pub(super) fn add_traction(&self, residual: &mut [f64], t: f64) -> Result<(), FluidError> {
        for (b, weights) in &self.traction {
            let VelocityBc::Pressure(p0) = &self.bcs[*b] else {
                continue;
            };
            let p = p0.eval(t).map_err(|e| FluidError::TimeFunction {
                patch: self.bc_patch[*b].clone(),
                source: e,
            })?;
            for &(n, w) in weights {
                for i in 0..3 {
                    residual[4 * n + i] += p * w[i];
                }
            }
        }
        Ok(())
    }

    /// Dirichlet, slip and pressure-reference rows of the residual.
    pub(super) fn constrain_residual(&self, residual: &mut [f64], trial: &[f64]) {
        for &(n, _) in &self.fixed {
            for i in 0..3 {
                // The trial state holds the data, so the residual is 0.
                residual[4 * n + i] = 0.0;
            }
        }
        for r in self.partial_rows() {
            residual[r] = 0.0;
        }
        for s in &self.slip {
            let n = s.node;
            let r: [f64; 3] = [residual[4 * n], residual[4 * n + 1], residual[4 * n + 2]];
            for &(i, v) in &s.free {
                residual[4 * n + i] = v[0] * r[0] + v[1] * r[1] + v[2] * r[2];
            }
            let u = &trial[4 * n..4 * n + 3];
            for &(j, c) in &s.fixed {
                residual[4 * n + j] = c[0] * u[0] + c[1] * u[1] + c[2] * u[2];
            }
        }
        if let Some((n, v)) = self.pressure_ref {
            residual[4 * n + 3] = trial[4 * n + 3] - v;
        }
    }

    /// The same rows of the Jacobian (identity, tangential combinations,
    /// normal constraints); `diag` are the diagonal positions in `pat`.
    pub(super) fn constrain_matrix(&self, pat: &Pattern, diag: &[usize], values: &mut [f64]) {
        let set_identity_row = |values: &mut [f64], diag: &[usize], r: usize| {
            values[pat.row_ptr[r]..pat.row_ptr[r + 1]]
                .iter_mut()
                .for_each(|v| *v = 0.0);
            values[diag[r]] = 1.0;
        };
        for &(n, _) in &self.fixed {
            for i in 0..3 {
                set_identity_row(values, diag, 4 * n + i);
            }
        }
        for r in self.partial_rows() {
            set_identity_row(values, diag, r);
        }
        let mut rows: [Vec<f64>; 3] = Default::default();
        for s in &self.slip {
            let n = s.node;
            let len = pat.row_ptr[4 * n + 1] - pat.row_ptr[4 * n];
            for (i, row) in rows.iter_mut().enumerate() {
                row.clear();
                row.extend_from_slice(
                    &values[pat.row_ptr[4 * n + i]..pat.row_ptr[4 * n + i] + len],
                );
            }
            for &(i, v) in &s.free {
                let dst = &mut values[pat.row_ptr[4 * n + i]..pat.row_ptr[4 * n + i] + len];
                for (p, d) in dst.iter_mut().enumerate() {
                    *d = v[0] * rows[0][p] + v[1] * rows[1][p] + v[2] * rows[2][p];
                }
            }
            let k = pat.find(n, n).expect("diagonal");
            for &(j, c) in &s.fixed {
                let r0 = pat.row_ptr[4 * n + j];
                values[r0..r0 + len].iter_mut().for_each(|v| *v = 0.0);
                for m in 0..3 {
                    values[pat.index(n, j, k, m)] = c[m];
                }
            }
        }
        if let Some((n, _)) = self.pressure_ref {
            set_identity_row(values, diag, 4 * n + 3);
        }
    }
}

/// The index into `bcs.patches` of every mesh patch: each patch exactly once.
fn bc_of_patch(mesh: &HexMesh, bcs: &FluidBcs) -> Result<Vec<usize>, FluidError> {
    let mut bc_of_patch: Vec<Option<usize>> = vec![None; mesh.patches.len()];
    for (i, pb) in bcs.patches.iter().enumerate() {
        let Some(pi) = mesh.patches.iter().position(|p| p.name == pb.patch) else {
            let known: Vec<&str> = mesh.patches.iter().map(|p| p.name.as_str()).collect();
            return Err(FluidError::UnknownPatch {
                patch: pb.patch.clone(),
                known: known.join(", "),
            });
        };
        if bc_of_patch[pi].is_some() {
            return Err(FluidError::DuplicateBc {
                patch: pb.patch.clone(),
            });
        }
        bc_of_patch[pi] = Some(i);
    }
    if let Some(pi) = bc_of_patch.iter().position(|b| b.is_none()) {
        return Err(FluidError::MissingBc {
            patch: mesh.patches[pi].name.clone(),
        });
    }
    Ok(bc_of_patch
        .into_iter()
        .map(|b| b.expect("checked"))
        .collect())
}

/// Every time function of the conditions evaluates (at t = 0).
fn check_time_functions(bc_list: &[VelocityBc], bcs: &FluidBcs) -> Result<(), FluidError> {
    for (i, bc) in bc_list.iter().enumerate() {
        let funcs: Vec<&TimeFunction> = match bc {
            VelocityBc::Dirichlet(g) => g.iter().collect(),
            VelocityBc::Pressure(p) => vec![p],
            VelocityBc::Components { fixed, value } => {
                (0..3).filter(|&i| fixed[i]).map(|i| &value[i]).collect()
            }
            _ => vec![],
        };
        for f in funcs {
            f.eval(0.0).map_err(|e| FluidError::TimeFunction {
                patch: bcs.patches[i].patch.clone(),
                source: e,
            })?;
        }
    }
    Ok(())
}

/// Node ranks: NoSlip > Dirichlet (all components fixed) > Components >
/// Slip > traction/free (no role).
const RANK_NOSLIP: u8 = 4;
const RANK_DIRICHLET: u8 = 3;
const RANK_COMPONENTS: u8 = 2;
const RANK_SLIP: u8 = 1;

/// Node roles by rank, with the index of the deciding condition (the first
/// in patch order among equal ranks).
fn node_roles(
    mesh: &HexMesh,
    bc_of_patch: &[usize],
    bc_list: &[VelocityBc],
) -> Vec<Option<(u8, usize)>> {
    let rank = |bc: &VelocityBc| match bc {
        VelocityBc::NoSlip => RANK_NOSLIP,
        VelocityBc::Dirichlet(_) | VelocityBc::DirichletField(_) => RANK_DIRICHLET,
        VelocityBc::Components { .. } => RANK_COMPONENTS,
        VelocityBc::Slip => RANK_SLIP,
        _ => 0,
    };
    let mut role: Vec<Option<(u8, usize)>> = vec![None; mesh.n_points()];
    for (pi, patch) in mesh.patches.iter().enumerate() {
        let bi = bc_of_patch[pi];
        let r = rank(&bc_list[bi]);
        if r == 0 {
            continue;
        }
        for f in &patch.faces {
            for &n in &f.nodes {
                if role[n].is_none_or(|(rr, _)| rr < r) {
                    role[n] = Some((r, bi));
                }
            }
        }
    }
    role
}

/// Slip normals: the consistent (mass-conserving) nodal normals
/// int N_a n dA of the adjacent slip faces (Engelman, Sani & Gresho
/// 1982), clustered by direction. With u_a orthogonal to them the
/// discrete flux through slip walls is exactly zero, curved or not.
fn slip_nodes(
    mesh: &HexMesh,
    bc_of_patch: &[usize],
    bc_list: &[VelocityBc],
    role: &[Option<(u8, usize)>],
) -> Vec<SlipNode> {
    let mut face_normals: Vec<Vec<[f64; 3]>> = vec![Vec::new(); mesh.n_points()];
    for (pi, patch) in mesh.patches.iter().enumerate() {
        if !matches!(bc_list[bc_of_patch[pi]], VelocityBc::Slip) {
            continue;
        }
        for f in &patch.faces {
            let w = face_normal_weights(mesh, &f.nodes);
            for (k, &n) in f.nodes.iter().enumerate() {
                if matches!(role[n], Some((RANK_SLIP, _))) {
                    face_normals[n].push(w[k]);
                }
            }
        }
    }
    let mut slip = Vec::new();
    for (n, fnrm) in face_normals.iter().enumerate() {
        if !fnrm.is_empty() {
            slip.push(slip_node(n, fnrm));
        }
    }
    slip
}

/// Nodes whose rank is Components: the union of the fixed components of
/// their `Components` patches (the value of the first such patch in patch
/// order), plus the normal component of a slip wall through the node, which
/// must be axis-aligned (anything else has no component form).
fn partial_nodes(
    mesh: &HexMesh,
    bc_of_patch: &[usize],
    bc_list: &[VelocityBc],
    role: &[Option<(u8, usize)>],
    bcs: &FluidBcs,
) -> Result<Vec<PartialNode>, FluidError> {
    let mut comps: std::collections::BTreeMap<usize, [Option<ComponentValue>; 3]> =
        Default::default();
    for (pi, patch) in mesh.patches.iter().enumerate() {
        let bi = bc_of_patch[pi];
        let VelocityBc::Components { fixed, .. } = &bc_list[bi] else {
            continue;
        };
        for f in &patch.faces {
            for &n in &f.nodes {
                if !matches!(role[n], Some((RANK_COMPONENTS, _))) {
                    continue;
                }
                let c = comps.entry(n).or_insert([None; 3]);
                for i in 0..3 {
                    if fixed[i] && c[i].is_none() {
                        c[i] = Some(ComponentValue::Bc(bi));
                    }
                }
            }
        }
    }
    for (pi, patch) in mesh.patches.iter().enumerate() {
        if !matches!(bc_list[bc_of_patch[pi]], VelocityBc::Slip) {
            continue;
        }
        for f in &patch.faces {
            let w = face_normal_weights(mesh, &f.nodes);
            for (k, &n) in f.nodes.iter().enumerate() {
                let Some(c) = comps.get_mut(&n) else { continue };
                let a = Vector3::from(w[k]);
                let axis = a.iamax();
                if a[axis].abs() < (1.0 - 1e-9) * a.norm() {
                    let other = role[n].map_or(0, |(_, b)| b);
                    return Err(FluidError::UnsupportedBc {
                        patch: bcs.patches[bc_of_patch[pi]].patch.clone(),
                        reason: format!(
                            "this slip wall meets the component-wise condition of patch '{}' at node {n}, and its normal \
                             ({:.3}, {:.3}, {:.3}) is not along an axis: a node can fix Cartesian components only",
                            bcs.patches[other].patch,
                            a.x / a.norm(),
                            a.y / a.norm(),
                            a.z / a.norm()
                        ),
                    });
                }
                if c[axis].is_none() {
                    c[axis] = Some(ComponentValue::Zero);
                }
            }
        }
    }
    Ok(comps
        .into_iter()
        .map(|(node, comps)| PartialNode { node, comps })
        .collect())
}

/// Traction patches: nodal integrals of N n.
fn traction_weights(
    mesh: &HexMesh,
    bc_of_patch: &[usize],
    bc_list: &[VelocityBc],
) -> Vec<(usize, NodalVectors)> {
    let mut traction = Vec::new();
    for (pi, patch) in mesh.patches.iter().enumerate() {
        let bi = bc_of_patch[pi];
        if !matches!(bc_list[bi], VelocityBc::Pressure(_)) {
            continue;
        }
        let mut acc: std::collections::BTreeMap<usize, [f64; 3]> = Default::default();
        for f in &patch.faces {
            let w = face_normal_weights(mesh, &f.nodes);
            for (k, &n) in f.nodes.iter().enumerate() {
                let e = acc.entry(n).or_insert([0.0; 3]);
                for i in 0..3 {
                    e[i] += w[k][i];
                }
            }
        }
        traction.push((bi, acc.into_iter().collect()));
    }
    traction
}

/// The pinned pressure (node, value): none with a traction boundary under
/// `Auto` (a `Components` patch that leaves a component along a face
/// normal free is one: its natural condition holds `-p n_i`), else the
/// first node of the first boundary face.
fn pressure_reference(
    mesh: &HexMesh,
    reference: PressureReference,
    bc_list: &[VelocityBc],
    bc_of_patch: &[usize],
) -> Result<Option<(usize, f64)>, FluidError> {
    let free_normal = |pi: usize| {
        let VelocityBc::Components { fixed, .. } = &bc_list[bc_of_patch[pi]] else {
            return false;
        };
        mesh.patches[pi].faces.iter().any(|f| {
            let a: Vector3<f64> = face_normal_weights(mesh, &f.nodes)
                .iter()
                .map(|v| Vector3::from(*v))
                .sum();
            (0..3).any(|i| !fixed[i] && a[i].abs() > 1e-3 * a.norm())
        })
    };
    let has_traction =
        bc_list.iter().any(|b| b.is_traction()) || (0..mesh.patches.len()).any(free_normal);
    Ok(match reference {
        PressureReference::Free => None,
        PressureReference::Node { node, value } => {
            if node >= mesh.n_points() {
                return Err(FluidError::InvalidParameter {
                    name: "pressure_reference.node",
                    value: node as f64,
                    reason: "no such node",
                });
            }
            Some((node, value))
        }
        PressureReference::Auto if has_traction => None,
        PressureReference::Auto => mesh
            .patches
            .iter()
            .find_map(|p| p.faces.first())
            .map(|f| (f.nodes[0], 0.0)),
    })
}

fn eval_dirichlet(
    bc: &VelocityBc,
    x: &Point3<f64>,
    t: f64,
) -> Result<[f64; 3], crate::fluid::bc::TimeFunctionError> {
    Ok(match bc {
        VelocityBc::Dirichlet(g) => [g[0].eval(t)?, g[1].eval(t)?, g[2].eval(t)?],
        VelocityBc::DirichletField(f) => {
            let v = f(x, t);
            [v.x, v.y, v.z]
        }
        _ => [0.0; 3],
    })
}

/// `int_face N_k n dA` for the 4 nodes of a bilinear boundary face (outward n).
pub(crate) fn face_normal_weights(mesh: &HexMesh, nodes: &[usize; 4]) -> [[f64; 3]; 4] {
    let x = nodes.map(|n| mesh.points[n].coords);
    let mut w = [[0.0; 3]; 4];
    for &s in &GAUSS2 {
        for &r in &GAUSS2 {
            let n = [
                0.25 * (1.0 - r) * (1.0 - s),
                0.25 * (1.0 + r) * (1.0 - s),
                0.25 * (1.0 + r) * (1.0 + s),
                0.25 * (1.0 - r) * (1.0 + s),
            ];
            let dr = 0.25 * ((x[1] - x[0]) * (1.0 - s) + (x[2] - x[3]) * (1.0 + s));
            let ds = 0.25 * ((x[3] - x[0]) * (1.0 - r) + (x[2] - x[1]) * (1.0 + r));
            let a = dr.cross(&ds);
            for k in 0..4 {
                for i in 0..3 {
                    w[k][i] += n[k] * a[i];
                }
            }
        }
    }
    w
}

/// Row replacement for a slip node from the area vectors of its faces.
fn slip_node(node: usize, face_normals: &[[f64; 3]]) -> SlipNode {
    let cos_max = SLIP_CORNER_ANGLE_DEG.to_radians().cos();
    // Cluster: sums of area vectors whose directions agree within the angle.
    let mut clusters: Vec<Vector3<f64>> = Vec::new();
    for a in face_normals {
        let v = Vector3::from(*a);
        let d = v.normalize();
        match clusters
            .iter_mut()
            .find(|c| c.normalize().dot(&d) >= cos_max)
        {
            Some(c) => *c += v,
            None => clusters.push(v),
        }
    }
    // Orthonormal basis of the constrained directions.
    let mut q: Vec<Vector3<f64>> = Vec::new();
    for c in clusters {
        let mut v = c.normalize();
        for b in &q {
            v -= b * b.dot(&v);
        }
        if v.norm() > 1e-6 && q.len() < 3 {
            q.push(v.normalize());
        }
    }
    let mut free = Vec::new();
    let mut fixed = Vec::new();
    match q.len() {
        1 => {
            let n = q[0];
            let k = n.iamax();
            fixed.push((k, (n / n[k]).into()));
            for i in (0..3).filter(|&i| i != k) {
                let mut v = -n * n[i];
                v[i] += 1.0;
                free.push((i, v.into()));
            }
        }
        2 => {
            let t = q[0].cross(&q[1]).normalize();
            let i = t.iamax();
            free.push((i, t.into()));
            let others: Vec<usize> = (0..3).filter(|&j| j != i).collect();
            let (j, l) = (others[0], others[1]);
            // c = a q0 + b q1 with c[j] = 1, c[l] = 0 (and the swap).
            let det = q[0][j] * q[1][l] - q[1][j] * q[0][l];
            for (row, rhs) in [(j, [1.0, 0.0]), (l, [0.0, 1.0])] {
                let a = (rhs[0] * q[1][l] - q[1][j] * rhs[1]) / det;
                let b = (q[0][j] * rhs[1] - rhs[0] * q[0][l]) / det;
                fixed.push((row, (q[0] * a + q[1] * b).into()));
            }
        }
        _ => {
            for j in 0..3 {
                let mut c = [0.0; 3];
                c[j] = 1.0;
                fixed.push((j, c));
            }
        }
    }
    SlipNode {
        node,
        free,
        fixed,
        normals: q.iter().map(|v| [v.x, v.y, v.z]).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slip_node_single_normal_and_edge() {
        let s = slip_node(0, &[[0.0, 0.0, 2.0], [0.1, 0.0, 2.0]]);
        assert_eq!(s.normals.len(), 1);
        assert_eq!(s.fixed.len(), 1);
        assert_eq!(s.fixed[0].0, 2);
        // Free rows are tangential: orthogonal to the normal.
        let n = Vector3::from(s.normals[0]);
        for (_, v) in &s.free {
            assert!(Vector3::from(*v).dot(&n).abs() < 1e-14);
        }
        let e = slip_node(0, &[[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert_eq!(e.normals.len(), 2);
        assert_eq!(e.free.len(), 1);
        assert_eq!(e.free[0].0, 0);
        // Constraints pin v and w.
        for (j, c) in &e.fixed {
            let mut want = [0.0; 3];
            want[*j] = 1.0;
            assert!((0..3).all(|m| (c[m] - want[m]).abs() < 1e-14), "{c:?}");
        }
        let corner = slip_node(0, &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert_eq!(corner.fixed.len(), 3);
    }

    #[test]
    fn face_weights_sum_to_area_vector() {
        let m = HexMesh::structured_box([2, 2, 2], [0.0; 3], [2.0, 1.0, 1.0]);
        let f = &m.patch("xmax").unwrap().faces[0];
        let w = face_normal_weights(&m, &f.nodes);
        let s: Vector3<f64> = w.iter().map(|v| Vector3::from(*v)).sum();
        assert!((s - Vector3::new(0.25, 0.0, 0.0)).norm() < 1e-14);
    }
}
