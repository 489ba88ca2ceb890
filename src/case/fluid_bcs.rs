//! OpenFOAM's `0/U` and `0/p` mapped onto the native solver's boundary
//! conditions (see [`crate::fluid::bc`] for the table of correspondences).

use std::path::Path;

use crate::fluid::{FluidBcs, VelocityBc};
use crate::foam::field::{read_vol_field, FieldData, PatchField, VolField};
use crate::foam::FoamError;
use crate::function::{read_function1, TimeFunction};
use crate::mesh::HexMesh;

use super::entries::at;

/// A time directory's `U` and `p`, read once, their lengths checked against
/// the mesh: a nonuniform internalField or patch value written for another
/// mesh is an error, not a silent misread.
struct Fields {
    u: VolField<[f64; 3]>,
    p: VolField<f64>,
}

impl Fields {
    fn read(time_dir: &Path, mesh: &HexMesh) -> Result<Fields, FoamError> {
        let u: VolField<[f64; 3]> = read_vol_field(time_dir.join("U"))?;
        let p: VolField<f64> = read_vol_field(time_dir.join("p"))?;
        let sizes: Vec<(&str, usize)> = mesh.patches.iter().map(|p| (p.name.as_str(), p.faces.len())).collect();
        u.check_sizes(mesh.n_cells(), &sizes)?;
        p.check_sizes(mesh.n_cells(), &sizes)?;
        Ok(Fields { u, p })
    }

    /// Every mesh patch's condition. OpenFOAM's kinematic pressure is
    /// multiplied by `rho`.
    fn bcs(&self, mesh: &HexMesh, rho: f64) -> Result<FluidBcs, FoamError> {
        let (u, p) = (&self.u, &self.p);
        let mut bcs = FluidBcs::default();
        for patch in &mesh.patches {
            let missing = |file: &Path, span| at(file, span, &key(&patch.name), "no entry for this mesh patch");
            let pu = u.patch(&patch.name).ok_or_else(|| missing(&u.file, u.boundary_span))?;
            let pp = p.patch(&patch.name).ok_or_else(|| missing(&p.file, p.boundary_span))?;
            bcs = bcs.with(&patch.name, map_patch(&u.file, &p.file, pu, pp, rho)?);
        }
        Ok(bcs)
    }

    /// The initial state from the `internalField`s, as the native solver's
    /// unknowns (u, v, w, p per node). Uniform values hold at every node,
    /// boundary nodes included: the first step then starts from this field
    /// as given, and its explicit half (theta < 1) is evaluated with it. A
    /// per-cell (`nonuniform`) field is averaged onto each node over the
    /// cells that share it. The kinematic pressure is multiplied by `rho`.
    fn initial_state(&self, mesh: &HexMesh, rho: f64) -> Vec<f64> {
        let nodal_u = cell_to_node(mesh, &self.u.internal);
        let nodal_p = cell_to_node(mesh, &self.p.internal);
        let mut dofs = vec![0.0; 4 * mesh.n_points()];
        for n in 0..mesh.n_points() {
            dofs[4 * n..4 * n + 3].copy_from_slice(&nodal_u[n]);
            dofs[4 * n + 3] = rho * nodal_p[n];
        }
        dofs
    }
}

/// Reads `<time_dir>/U` and `<time_dir>/p` and maps every mesh patch.
/// OpenFOAM's kinematic pressure is multiplied by `rho`.
pub fn read_fluid_bcs(time_dir: &Path, mesh: &HexMesh, rho: f64) -> Result<FluidBcs, FoamError> {
    Fields::read(time_dir, mesh)?.bcs(mesh, rho)
}

/// [`read_fluid_bcs`] and the initial state from the same files, read once
/// ([`Fields::initial_state`]: the `internalField`s as nodal unknowns).
pub fn read_fluid_start(time_dir: &Path, mesh: &HexMesh, rho: f64) -> Result<(FluidBcs, Vec<f64>), FoamError> {
    let fields = Fields::read(time_dir, mesh)?;
    Ok((fields.bcs(mesh, rho)?, fields.initial_state(mesh, rho)))
}

/// Cell values onto the nodes: a uniform value everywhere, per-cell values
/// averaged over the cells around each node.
fn cell_to_node<T: crate::foam::field::FieldValue>(mesh: &HexMesh, data: &FieldData<T>) -> Vec<T> {
    match data {
        FieldData::Uniform(v) => vec![*v; mesh.n_points()],
        FieldData::Nonuniform(cells) => {
            let nc = T::NCOMP;
            let mut sum = vec![0.0; nc * mesh.n_points()];
            let mut count = vec![0usize; mesh.n_points()];
            for (cell, v) in mesh.cells.iter().zip(cells) {
                let c = v.components();
                for &n in cell {
                    count[n] += 1;
                    for k in 0..nc {
                        sum[nc * n + k] += c[k];
                    }
                }
            }
            (0..mesh.n_points())
                .map(|n| {
                    let m = count[n].max(1) as f64;
                    let c: Vec<f64> = (0..nc).map(|k| sum[nc * n + k] / m).collect();
                    T::from_components(&c)
                })
                .collect()
        }
    }
}

fn key(p: &str) -> String {
    format!("boundaryField/{p}")
}

fn map_patch(
    u_file: &Path,
    p_file: &Path,
    pu: &PatchField<[f64; 3]>,
    pp: &PatchField<f64>,
    rho: f64,
) -> Result<VelocityBc, FoamError> {
    let u_err = |msg: String| at(u_file, pu.dict.span, &key(&pu.name), msg);
    Ok(match pu.kind.as_str() {
        "fixedValue" => match &pu.value {
            Some(FieldData::Uniform(v)) => VelocityBc::constant(*v),
            Some(FieldData::Nonuniform(_)) => return Err(u_err("non-uniform fixedValue velocity is not supported by the native solver".into())),
            None => return Err(u_err("fixedValue needs 'value'".into())),
        },
        "uniformFixedValue" => {
            let f = read_function1(u_file, &pu.dict, "uniformValue", 3)?;
            let [x, y, z]: [TimeFunction; 3] = f.try_into().map_err(|_| u_err("uniformValue must be a vector".into()))?;
            VelocityBc::Dirichlet([x, y, z])
        }
        "noSlip" => VelocityBc::NoSlip,
        "slip" | "symmetryPlane" | "symmetry" => VelocityBc::Slip,
        "directionMixed" => direction_mixed(u_file, pu)?,
        "zeroGradient" | "inletOutlet" | "pressureInletOutletVelocity" => traction(p_file, pp, rho)?,
        "empty" => return Err(u_err("'empty' (2D) patches are not supported by the native 3D solver".into())),
        other => {
            let span = pu.dict.get("type").map_or(pu.dict.span, |e| e.span);
            return Err(at(u_file, span, &format!("{}/type", key(&pu.name)), format!(
                "unsupported velocity condition '{other}' (fbi knows fixedValue, uniformFixedValue, noSlip, slip, symmetryPlane, \
                 symmetry, directionMixed, zeroGradient, inletOutlet)"
            )))
        }
    })
}

/// OpenFOAM's `directionMixed`, `u = F refValue + (I - F)(u_c + refGradient
/// / deltaCoeffs)` with the tensor `F = valueFraction`, as fixed Cartesian
/// components: F must be uniform and diagonal with entries 0 or 1 (F_ii = 1
/// fixes u_i = refValue_i, F_ii = 0 leaves u_i free, the FEM's natural
/// condition being OpenFOAM's zero gradient), refGradient zero.
fn direction_mixed(u_file: &Path, pu: &PatchField<[f64; 3]>) -> Result<VelocityBc, FoamError> {
    let entry = |name: &str, n: usize| -> Result<Vec<f64>, FoamError> {
        let k = format!("{}/{name}", key(&pu.name));
        let e = pu
            .dict
            .get(name)
            .ok_or_else(|| at(u_file, pu.dict.span, &k, format!("directionMixed needs '{name}'")))?;
        let toks = pu.dict.tokens(name).unwrap_or(&[]);
        let values = match toks {
            [w, v] if w.token.as_word() == Some("uniform") => v.token.to_f64s().filter(|c| c.len() == n),
            _ => None,
        };
        values.ok_or_else(|| {
            at(
                u_file,
                e.span,
                &k,
                format!(
                    "the native path reads 'uniform' with {n} components here (a non-uniform {name} has no per-patch \
                     component form)"
                ),
            )
        })
    };
    let f = entry("valueFraction", 6)?;
    let ref_value = entry("refValue", 3)?;
    let ref_gradient = entry("refGradient", 3)?;
    let k = |name: &str| format!("{}/{name}", key(&pu.name));
    let span = |name: &str| pu.dict.get(name).map_or(pu.dict.span, |e| e.span);
    // symmTensor order: xx xy xz yy yz zz.
    let diagonal = [f[0], f[3], f[5]];
    if [f[1], f[2], f[4]].iter().any(|&x| x != 0.0) || diagonal.iter().any(|&x| x != 0.0 && x != 1.0) {
        return Err(at(
            u_file,
            span("valueFraction"),
            &k("valueFraction"),
            format!(
                "the native path fixes Cartesian components: valueFraction must be diagonal with entries 0 or 1 \
                 (e.g. (0 0 0 1 0 1) fixes u_y and u_z), found ({})",
                f.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(" ")
            ),
        ));
    }
    if ref_gradient.iter().any(|&g| g != 0.0) {
        return Err(at(
            u_file,
            span("refGradient"),
            &k("refGradient"),
            "the native path's free components have the natural condition (zero gradient): refGradient must be (0 0 0)",
        ));
    }
    let fixed = diagonal.map(|x| x == 1.0);
    Ok(VelocityBc::components(fixed, [ref_value[0], ref_value[1], ref_value[2]]))
}

/// The traction condition of a velocity patch left free: p fixes its level.
fn traction(p_file: &Path, pp: &PatchField<f64>, rho: f64) -> Result<VelocityBc, FoamError> {
    let p_err = |msg: String| at(p_file, pp.dict.span, &key(&pp.name), msg);
    match pp.kind.as_str() {
        "fixedValue" => match &pp.value {
            Some(FieldData::Uniform(v)) if *v == 0.0 => Ok(VelocityBc::ZeroTraction),
            Some(FieldData::Uniform(v)) => Ok(VelocityBc::Pressure(TimeFunction::Constant(rho * v))),
            _ => Err(p_err("a fixedValue pressure at a free-velocity patch must be uniform".into())),
        },
        "uniformFixedValue" => {
            let f = read_function1(p_file, &pp.dict, "uniformValue", 1)?.remove(0);
            Ok(VelocityBc::Pressure(f.scaled(rho)))
        }
        other => Err(at(
            p_file,
            pp.dict.get("type").map_or(pp.dict.span, |e| e.span),
            &format!("{}/type", key(&pp.name)),
            format!(
                "a patch with zeroGradient velocity needs a fixedValue or uniformFixedValue pressure (zero traction or a prescribed \
                 pressure), found '{other}'"
            ),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const U: &str = r#"FoamFile { version 2.0; format ascii; class volVectorField; object U; }
dimensions [0 1 -1 0 0 0 0];
internalField uniform (0 0 0);
boundaryField
{
    xmin { type uniformFixedValue; uniformValue { type scale; scale { type halfCosineRamp; start 0; duration 0.1; } value constant (1 0 0); } }
    xmax { type zeroGradient; }
    "(ymin|ymax)" { type slip; }
    zmin { type noSlip; }
    zmax { type fixedValue; value uniform (0 0 2); }
}
"#;
    const P: &str = r#"FoamFile { version 2.0; format ascii; class volScalarField; object p; }
dimensions [0 2 -2 0 0 0 0];
internalField uniform 0;
boundaryField
{
    xmax { type fixedValue; value uniform 0; }
    ".*" { type zeroGradient; }
}
"#;

    fn case(u: &str, p: &str) -> tempfile::TempDir {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("U"), u).unwrap();
        std::fs::write(d.path().join("p"), p).unwrap();
        d
    }

    #[test]
    fn maps_every_patch() {
        let d = case(U, P);
        let mesh = HexMesh::structured_box([2, 2, 2], [0.0; 3], [1.0; 3]);
        let bcs = read_fluid_bcs(d.path(), &mesh, 1.0).unwrap();
        let by = |n: &str| &bcs.patches.iter().find(|p| p.patch == n).unwrap().bc;
        let VelocityBc::Dirichlet(g) = by("xmin") else { panic!("{:?}", by("xmin")) };
        assert!((g[0].eval(0.05).unwrap() - 0.5).abs() < 1e-15 && g[1].eval(0.05).unwrap() == 0.0);
        assert!(matches!(by("xmax"), VelocityBc::ZeroTraction));
        assert!(matches!(by("ymin"), VelocityBc::Slip) && matches!(by("ymax"), VelocityBc::Slip));
        assert!(matches!(by("zmin"), VelocityBc::NoSlip));
        let VelocityBc::Dirichlet(g) = by("zmax") else { panic!() };
        assert_eq!(g[2].eval(3.0).unwrap(), 2.0);
    }

    #[test]
    fn unsupported_and_missing_patches_are_named() {
        let d = case(&U.replace("type slip;", "type fancyWall;"), P);
        let mesh = HexMesh::structured_box([1, 1, 1], [0.0; 3], [1.0; 3]);
        let e = read_fluid_bcs(d.path(), &mesh, 1.0).unwrap_err().to_string();
        assert!(e.contains("boundaryField/\"(ymin|ymax)\"/type: unsupported velocity condition 'fancyWall'"), "{e}");
        let d = case(&U.replace("zmin { type noSlip; }", ""), P);
        let e = read_fluid_bcs(d.path(), &mesh, 1.0).unwrap_err().to_string();
        assert!(e.contains("boundaryField/zmin: no entry"), "{e}");
        let d = case(U, &P.replace("xmax { type fixedValue; value uniform 0; }", ""));
        let e = read_fluid_bcs(d.path(), &mesh, 1.0).unwrap_err().to_string();
        assert!(e.contains("needs a fixedValue or uniformFixedValue pressure"), "{e}");
    }

    #[test]
    fn direction_mixed_fixes_the_components_of_its_value_fraction() {
        let wall = "zmin { type directionMixed; refValue uniform (0.5 0 0); refGradient uniform (0 0 0); \
                    valueFraction uniform (1 0 0 1 0 0); value uniform (0.5 0 0); }";
        let d = case(&U.replace("zmin { type noSlip; }", wall), P);
        let mesh = HexMesh::structured_box([2, 2, 2], [0.0; 3], [1.0; 3]);
        let bcs = read_fluid_bcs(d.path(), &mesh, 1.0).unwrap();
        let bc = &bcs.patches.iter().find(|p| p.patch == "zmin").unwrap().bc;
        let VelocityBc::Components { fixed, value } = bc else { panic!("{bc:?}") };
        assert_eq!(*fixed, [true, true, false]);
        assert_eq!(value[0].eval(0.0).unwrap(), 0.5);
        // Off-diagonal or fractional fractions and a gradient have no
        // component form: errors at their line.
        for (bad, want) in [
            ("valueFraction uniform (1 0 0 1 0 0)", "valueFraction uniform (1 0.5 0 1 0 0)"),
            ("valueFraction uniform (1 0 0 1 0 0)", "valueFraction uniform (0.3 0 0 1 0 0)"),
            ("refGradient uniform (0 0 0)", "refGradient uniform (0 0 1)"),
            ("valueFraction uniform (1 0 0 1 0 0);", ""),
            ("refValue uniform (0.5 0 0)", "refValue nonuniform List<vector> 0()"),
        ] {
            let d = case(&U.replace("zmin { type noSlip; }", &wall.replace(bad, want)), P);
            let e = read_fluid_bcs(d.path(), &mesh, 1.0).unwrap_err().to_string();
            assert!(e.contains("/U:9:") && e.contains("boundaryField/zmin/"), "{want}: {e}");
            eprintln!("{e}");
        }
    }
}
