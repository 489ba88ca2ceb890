//! `constant/polyMesh`: OpenFOAM's face-based mesh (points, faces, owner,
//! neighbour, boundary), read and written, and converted to and from the
//! native [`HexMesh`].
//!
//! Invariant of a [`PolyMesh`] made here: OpenFOAM's ordering — internal
//! faces first in upper-triangular order (owner < neighbour, sorted by
//! owner then neighbour, oriented owner -> neighbour), then the boundary
//! faces patch by patch, each oriented out of the domain.
//!
//! ASCII files are read through the dictionary parser (whose numeric fast
//! path holds the large lists), binary ones by a small scanner here; either
//! may be gzipped.

use std::fmt::Write as _;
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use nalgebra::Point3;

use crate::foam::dict::{FoamFile, Tok, Token};
use crate::foam::write::render_value;
use crate::mesh::topology::TopologyError;
use crate::mesh::{BoundaryFace, HexMesh, Patch, HEX_FACES};

/// One entry of the `boundary` file.
#[derive(Clone, Debug, PartialEq)]
pub struct PolyPatch {
    pub name: String,
    /// `patch`, `wall`, `empty`, `symmetryPlane`, `cyclic`, ...
    pub kind: String,
    pub n_faces: usize,
    pub start_face: usize,
    pub in_groups: Vec<String>,
    /// Other entries (`neighbourPatch`, `transform`, `physicalType`, ...) as written.
    pub extra: Vec<(String, String)>,
}

/// A polyhedral mesh in OpenFOAM's face-addressed form.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PolyMesh {
    pub points: Vec<Point3<f64>>,
    pub faces: Vec<Vec<usize>>,
    /// Owner cell of every face.
    pub owner: Vec<usize>,
    /// Neighbour cell of every internal face (`neighbour.len()` = number of internal faces).
    pub neighbour: Vec<usize>,
    pub boundary: Vec<PolyPatch>,
    /// Named cell sets (`cellZones`; blockMesh makes one per block zone name).
    pub cell_zones: Vec<CellZone>,
}

/// A named set of cells, ascending.
#[derive(Clone, Debug, PartialEq)]
pub struct CellZone {
    pub name: String,
    pub cells: Vec<usize>,
}

/// Why a polyMesh could not be read, written or converted.
#[derive(Debug, thiserror::Error)]
pub enum PolyMeshError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: {message}")]
    Syntax {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{path}: {message}")]
    Inconsistent { path: PathBuf, message: String },
    #[error("cell {cell} is not a hexahedron: {reason}")]
    NotHex { cell: usize, reason: String },
    #[error("cell {cell}: {message}")]
    BadCell { cell: usize, message: String },
    #[error(transparent)]
    Parse(#[from] crate::foam::FoamError),
    #[error(transparent)]
    Topology(#[from] TopologyError),
    #[error("patch '{patch}' face {face}: {message}")]
    BadPatchFace {
        patch: String,
        face: usize,
        message: String,
    },
    #[error(
        "{count} boundary faces belong to no patch (first: cell {cell}, local face {local_face})"
    )]
    Uncovered {
        count: usize,
        cell: usize,
        local_face: u8,
    },
}

type Result<T> = std::result::Result<T, PolyMeshError>;

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> PolyMeshError + '_ {
    move |source| PolyMeshError::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl PolyMesh {
    pub fn n_cells(&self) -> usize {
        self.owner
            .iter()
            .chain(&self.neighbour)
            .map(|&c| c + 1)
            .max()
            .unwrap_or(0)
    }

    pub fn n_internal_faces(&self) -> usize {
        self.neighbour.len()
    }

    /// The patch with this name.
    pub fn patch(&self, name: &str) -> Option<&PolyPatch> {
        self.boundary.iter().find(|p| p.name == name)
    }

    /// Checks sizes and ranges: every face has >= 3 valid points, owner
    /// covers all faces, patches tile the boundary faces in order.
    pub fn check(&self, path: &Path) -> Result<()> {
        let bad = |message: String| PolyMeshError::Inconsistent {
            path: path.to_path_buf(),
            message,
        };
        let np = self.points.len();
        if self.owner.len() != self.faces.len() {
            return Err(bad(format!(
                "{} faces but {} owners",
                self.faces.len(),
                self.owner.len()
            )));
        }
        if self.neighbour.len() > self.faces.len() {
            return Err(bad(format!(
                "{} neighbours but only {} faces",
                self.neighbour.len(),
                self.faces.len()
            )));
        }
        for (i, f) in self.faces.iter().enumerate() {
            if f.len() < 3 {
                return Err(bad(format!("face {i} has {} points", f.len())));
            }
            if let Some(&p) = f.iter().find(|&&p| p >= np) {
                return Err(bad(format!(
                    "face {i} refers to point {p}, but there are {np} points"
                )));
            }
        }
        let mut start = self.neighbour.len();
        for p in &self.boundary {
            if p.start_face != start {
                return Err(bad(format!(
                    "patch '{}' starts at face {}, expected {start}",
                    p.name, p.start_face
                )));
            }
            start += p.n_faces;
        }
        if start != self.faces.len() {
            return Err(bad(format!(
                "patches end at face {start}, but there are {} faces",
                self.faces.len()
            )));
        }
        Ok(())
    }

    // ------------------------------------------------------------------
    // HexMesh <-> PolyMesh
    // ------------------------------------------------------------------

    /// The polyMesh of a hex mesh in OpenFOAM's order. Fails when a cell
    /// face on the boundary is in no patch, or a patch names a face that is
    /// internal or already taken.
    pub fn from_hex(mesh: &HexMesh) -> Result<PolyMesh> {
        let topo = mesh.face_topology()?;
        let n_int = topo.internal.len();
        let n_faces = n_int + topo.boundary.len();
        let mut faces = Vec::with_capacity(n_faces);
        let mut owner = Vec::with_capacity(n_faces);
        let mut neighbour = Vec::with_capacity(n_int);
        for f in &topo.internal {
            faces.push(f.nodes.to_vec());
            owner.push(f.owner);
            neighbour.push(f.neighbour);
        }
        // (cell, local face) -> whether a patch took it; boundary is sorted.
        let mut taken = vec![false; topo.boundary.len()];
        let mut boundary = Vec::with_capacity(mesh.patches.len());
        for p in &mesh.patches {
            let start = faces.len();
            for (i, bf) in p.faces.iter().enumerate() {
                let bad = |message: String| PolyMeshError::BadPatchFace {
                    patch: p.name.clone(),
                    face: i,
                    message,
                };
                let Ok(slot) = topo.boundary.binary_search(&(bf.cell, bf.local_face)) else {
                    return Err(bad(format!(
                        "cell {} face {} is not a boundary face",
                        bf.cell, bf.local_face
                    )));
                };
                if taken[slot] {
                    return Err(bad(format!(
                        "cell {} face {} is already in a patch",
                        bf.cell, bf.local_face
                    )));
                }
                taken[slot] = true;
                let mut want = HEX_FACES[bf.local_face as usize].map(|l| mesh.cells[bf.cell][l]);
                let mut have = bf.nodes;
                want.sort_unstable();
                have.sort_unstable();
                if want != have {
                    return Err(bad(format!(
                        "nodes {:?} are not those of cell {} face {}",
                        bf.nodes, bf.cell, bf.local_face
                    )));
                }
                faces.push(bf.nodes.to_vec());
                owner.push(bf.cell);
            }
            boundary.push(PolyPatch {
                name: p.name.clone(),
                kind: p.kind.clone(),
                n_faces: faces.len() - start,
                start_face: start,
                in_groups: default_groups(&p.kind),
                extra: Vec::new(),
            });
        }
        if let Some(slot) = taken.iter().position(|t| !t) {
            let (cell, local_face) = topo.boundary[slot];
            return Err(PolyMeshError::Uncovered {
                count: taken.iter().filter(|t| !**t).count(),
                cell,
                local_face,
            });
        }
        Ok(PolyMesh {
            points: mesh.points.clone(),
            faces,
            owner,
            neighbour,
            boundary,
            cell_zones: Vec::new(),
        })
    }

    /// The hex mesh of a polyMesh whose cells are all hexahedra. Each
    /// cell's node order is rebuilt from its faces: node 0 is its lowest
    /// point label, nodes 1, 3, 4 its edge neighbours in increasing label
    /// order (1 and 3 swapped if needed for a right-handed cell). For a
    /// single-block blockMesh mesh this gives back blockMesh's cells.
    pub fn to_hex(&self) -> Result<HexMesh> {
        self.check(Path::new("polyMesh"))?;
        let n_cells = self.n_cells();
        // Outward faces of each cell: owner side as stored, neighbour reversed.
        let mut count = vec![0u8; n_cells];
        let mut cell_faces = vec![[usize::MAX; 6]; n_cells];
        let mut add = |c: usize, f: usize| -> Result<()> {
            if count[c] == 6 {
                return Err(PolyMeshError::NotHex {
                    cell: c,
                    reason: "more than 6 faces".into(),
                });
            }
            cell_faces[c][count[c] as usize] = f;
            count[c] += 1;
            Ok(())
        };
        for (f, &o) in self.owner.iter().enumerate() {
            add(o, f)?;
        }
        for (f, &n) in self.neighbour.iter().enumerate() {
            add(n, f)?;
        }
        if let Some(c) = count.iter().position(|&k| k != 6) {
            return Err(PolyMeshError::NotHex {
                cell: c,
                reason: format!("{} faces", count[c]),
            });
        }
        let mut cells = Vec::with_capacity(n_cells);
        for (c, fl) in cell_faces.iter().enumerate() {
            let mut quads = [[0usize; 4]; 6];
            for (q, &f) in quads.iter_mut().zip(fl) {
                let face = &self.faces[f];
                if face.len() != 4 {
                    return Err(PolyMeshError::NotHex {
                        cell: c,
                        reason: format!("face {f} has {} points", face.len()),
                    });
                }
                *q = [face[0], face[1], face[2], face[3]];
                if self.owner[f] != c {
                    q.reverse();
                }
            }
            cells.push(hex_from_faces(c, &quads)?);
        }
        let mut mesh = HexMesh {
            points: self.points.clone(),
            cells,
            patches: Vec::new(),
        };
        for c in 0..n_cells {
            if mesh.signed_cell_volume(c) <= 0.0 {
                return Err(PolyMeshError::NotHex {
                    cell: c,
                    reason: format!("non-positive volume {:e}", mesh.signed_cell_volume(c)),
                });
            }
        }
        for p in &self.boundary {
            let mut faces = Vec::with_capacity(p.n_faces);
            for (i, f) in (p.start_face..p.start_face + p.n_faces).enumerate() {
                let bad = |message: String| PolyMeshError::BadPatchFace {
                    patch: p.name.clone(),
                    face: i,
                    message,
                };
                let face = &self.faces[f];
                if face.len() != 4 {
                    return Err(bad(format!("{} points", face.len())));
                }
                let nodes = [face[0], face[1], face[2], face[3]];
                let cell = self.owner[f];
                let mut key = nodes;
                key.sort_unstable();
                let lf = HEX_FACES.iter().position(|lf| {
                    let mut k = lf.map(|l| mesh.cells[cell][l]);
                    k.sort_unstable();
                    k == key
                });
                let Some(lf) = lf else {
                    return Err(bad(format!("not a face of its owner cell {cell}")));
                };
                faces.push(BoundaryFace {
                    cell,
                    local_face: lf as u8,
                    nodes,
                });
            }
            mesh.patches.push(Patch {
                name: p.name.clone(),
                kind: p.kind.clone(),
                faces,
            });
        }
        Ok(mesh)
    }

    /// A polyMesh in OpenFOAM's order from cells given by their outward
    /// faces (point lists), for meshes fbi makes itself ([`tets_from_hex`],
    /// test meshes). Faces are matched by their point sets: a face of two
    /// cells is internal (owner the lower index, oriented as that cell
    /// lists it; the other cell must list it reversed), a face of one cell
    /// goes to the patch `patch_of(cell, face)` names (an index into
    /// `patches`, (name, type) pairs). Errors name the cell.
    pub fn from_cells(
        points: Vec<Point3<f64>>,
        cells: &[Vec<Vec<usize>>],
        patches: &[(&str, &str)],
        patch_of: impl Fn(usize, &[usize]) -> Option<usize>,
    ) -> Result<PolyMesh> {
        let bad = |cell: usize, message: String| PolyMeshError::BadCell { cell, message };
        let mut keyed: Vec<(Vec<usize>, usize, usize)> = Vec::new();
        for (c, faces) in cells.iter().enumerate() {
            for (k, f) in faces.iter().enumerate() {
                if f.len() < 3 || f.iter().any(|&p| p >= points.len()) {
                    return Err(bad(
                        c,
                        format!("face {k} ({f:?}) is not a face of the points"),
                    ));
                }
                let mut key = f.clone();
                key.sort_unstable();
                keyed.push((key, c, k));
            }
        }
        keyed.sort_unstable();
        let mut internal: Vec<(usize, usize, Vec<usize>)> = Vec::new();
        let mut boundary: Vec<Vec<(usize, Vec<usize>)>> = vec![Vec::new(); patches.len()];
        let mut i = 0;
        while i < keyed.len() {
            let mut j = i + 1;
            while j < keyed.len() && keyed[j].0 == keyed[i].0 {
                j += 1;
            }
            let (_, c0, k0) = &keyed[i];
            let f0 = &cells[*c0][*k0];
            match j - i {
                1 => {
                    let Some(p) = patch_of(*c0, f0).filter(|&p| p < patches.len()) else {
                        return Err(bad(
                            *c0,
                            format!("face {k0} ({f0:?}) has no neighbour and is on no patch"),
                        ));
                    };
                    boundary[p].push((*c0, f0.clone()));
                }
                2 => {
                    let (_, c1, k1) = &keyed[i + 1];
                    let f1 = &cells[*c1][*k1];
                    let mut rev = f1.clone();
                    rev.reverse();
                    let same_cycle = (0..rev.len())
                        .any(|r| (0..rev.len()).all(|q| rev[(q + r) % rev.len()] == f0[q]));
                    if c0 == c1 || !same_cycle {
                        return Err(bad(
                            *c0.max(c1),
                            format!(
                                "face {f0:?} is not the reverse of the face of cell {}",
                                c0.min(c1)
                            ),
                        ));
                    }
                    // keyed is sorted by cell within a key: c0 < c1.
                    internal.push((*c0, *c1, f0.clone()));
                }
                n => {
                    return Err(bad(*c0, format!("face {f0:?} is shared by {n} cells")));
                }
            }
            i = j;
        }
        internal.sort_unstable();
        let n_internal = internal.len();
        let mut mesh = PolyMesh {
            points,
            ..Default::default()
        };
        for (o, n, f) in internal {
            mesh.faces.push(f);
            mesh.owner.push(o);
            mesh.neighbour.push(n);
        }
        let mut start = n_internal;
        for (p, mut faces) in boundary.into_iter().enumerate() {
            faces.sort_unstable();
            let (name, kind) = patches[p];
            mesh.boundary.push(PolyPatch {
                name: name.to_string(),
                kind: kind.to_string(),
                n_faces: faces.len(),
                start_face: start,
                in_groups: default_groups(kind),
                extra: Vec::new(),
            });
            start += faces.len();
            for (c, f) in faces {
                mesh.faces.push(f);
                mesh.owner.push(c);
            }
        }
        Ok(mesh)
    }

    // ------------------------------------------------------------------
    // Reading
    // ------------------------------------------------------------------

    /// Reads a `polyMesh` directory (`points`, `faces`, `owner`,
    /// `neighbour`, `boundary`; each may be gzipped as `NAME.gz`). ASCII
    /// files go through the dictionary parser (its numeric fast path holds
    /// the big lists); binary files, which the parser does not take, through
    /// a small scanner here.
    pub fn read(dir: &Path) -> Result<PolyMesh> {
        let points = match MeshFile::open(dir, "points")? {
            MeshFile::Ascii(f) => {
                let t = f.last_list()?;
                t.token
                    .to_vec3s()
                    .ok_or_else(|| f.bad(t, "expected a list of points (x y z)"))?
                    .into_iter()
                    .map(Point3::from)
                    .collect()
            }
            MeshFile::Binary(path, data) => {
                let mut s = Scan::new(&data, &path);
                let h = s.header()?;
                s.vectors(&h)?
            }
        };
        let faces = match MeshFile::open(dir, "faces")? {
            MeshFile::Ascii(f) => {
                if f.class() == "faceCompactList" {
                    let d = f.data();
                    let (Some(o), Some(l)) = (d.first(), d.get(1)) else {
                        return Err(
                            f.bad_file("a faceCompactList needs two lists (offsets, labels)")
                        );
                    };
                    let offsets = o
                        .token
                        .to_labels()
                        .ok_or_else(|| f.bad(o, "expected a list of labels"))?;
                    let labels = l
                        .token
                        .to_labels()
                        .ok_or_else(|| f.bad(l, "expected a list of labels"))?;
                    compact_to_faces(&offsets, &labels).map_err(|m| f.bad(o, &m))?
                } else {
                    let t = f.last_list()?;
                    t.token
                        .to_label_lists()
                        .ok_or_else(|| f.bad(t, "expected a list of faces n(a b c ...)"))?
                }
            }
            MeshFile::Binary(path, data) => {
                let mut s = Scan::new(&data, &path);
                let h = s.header()?;
                if h.class == "faceCompactList" {
                    let offsets = s.labels(&h)?;
                    let labels = s.labels(&h)?;
                    compact_to_faces(&offsets, &labels).map_err(|m| s.err(m))?
                } else {
                    s.faces(&h)?
                }
            }
        };
        let labels = |name: &str| -> Result<Vec<usize>> {
            match MeshFile::open(dir, name)? {
                MeshFile::Ascii(f) => {
                    let t = f.last_list()?;
                    t.token
                        .to_labels()
                        .ok_or_else(|| f.bad(t, "expected a list of cell labels"))
                }
                MeshFile::Binary(path, data) => {
                    let mut s = Scan::new(&data, &path);
                    let h = s.header()?;
                    s.labels(&h)
                }
            }
        };
        let owner = labels("owner")?;
        let neighbour = labels("neighbour")?;
        let boundary = match MeshFile::open(dir, "boundary")? {
            MeshFile::Ascii(f) => read_boundary(&f)?,
            MeshFile::Binary(path, data) => {
                let mut s = Scan::new(&data, &path);
                s.header()?;
                s.boundary()?
            }
        };
        let cell_zones = read_cell_zones(dir)?;
        let mesh = PolyMesh {
            points,
            faces,
            owner,
            neighbour,
            boundary,
            cell_zones,
        };
        mesh.check(dir)?;
        Ok(mesh)
    }

    // ------------------------------------------------------------------
    // Writing
    // ------------------------------------------------------------------

    /// Writes the five polyMesh files (ASCII) into `dir`, creating it.
    /// Points are written with the shortest decimal that reads back to
    /// the same double, so a round trip is exact.
    pub fn write(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let n_cells = self.n_cells();
        let note = format!(
            "nPoints:{}  nCells:{}  nFaces:{}  nInternalFaces:{}",
            self.points.len(),
            n_cells,
            self.faces.len(),
            self.neighbour.len()
        );
        write_file(dir, "points", "vectorField", None, |w| {
            writeln!(w, "{}\n(", self.points.len())?;
            let mut line = String::new();
            for p in &self.points {
                line.clear();
                let _ = write!(line, "({} {} {})", Num(p.x), Num(p.y), Num(p.z));
                writeln!(w, "{line}")?;
            }
            writeln!(w, ")")
        })?;
        write_file(dir, "faces", "faceList", None, |w| {
            writeln!(w, "{}\n(", self.faces.len())?;
            for f in &self.faces {
                write!(w, "{}(", f.len())?;
                for (i, p) in f.iter().enumerate() {
                    if i > 0 {
                        w.write_all(b" ")?;
                    }
                    write!(w, "{p}")?;
                }
                writeln!(w, ")")?;
            }
            writeln!(w, ")")
        })?;
        let labels = |w: &mut dyn Write, l: &[usize]| -> std::io::Result<()> {
            writeln!(w, "{}\n(", l.len())?;
            for x in l {
                writeln!(w, "{x}")?;
            }
            writeln!(w, ")")
        };
        write_file(dir, "owner", "labelList", Some(&note), |w| {
            labels(w, &self.owner)
        })?;
        write_file(dir, "neighbour", "labelList", Some(&note), |w| {
            labels(w, &self.neighbour)
        })?;
        let zones = dir.join("cellZones");
        if self.cell_zones.is_empty() {
            if zones.exists() {
                std::fs::remove_file(&zones).map_err(io_err(&zones))?;
            }
        } else {
            write_file(dir, "cellZones", "regIOobject", None, |w| {
                writeln!(w, "{}\n(", self.cell_zones.len())?;
                for z in &self.cell_zones {
                    writeln!(
                        w,
                        "{}\n{{\n    type cellZone;\ncellLabels      List<label> \n{}\n(",
                        z.name,
                        z.cells.len()
                    )?;
                    for c in &z.cells {
                        writeln!(w, "{c}")?;
                    }
                    writeln!(w, ")\n;\n}}")?;
                }
                writeln!(w, ")")
            })?;
        }
        write_file(dir, "boundary", "polyBoundaryMesh", None, |w| {
            writeln!(w, "{}\n(", self.boundary.len())?;
            for p in &self.boundary {
                writeln!(w, "    {}\n    {{", p.name)?;
                writeln!(w, "        {:<16}{};", "type", p.kind)?;
                if !p.in_groups.is_empty() {
                    writeln!(
                        w,
                        "        {:<16}{}({});",
                        "inGroups",
                        p.in_groups.len(),
                        p.in_groups.join(" ")
                    )?;
                }
                writeln!(w, "        {:<16}{};", "nFaces", p.n_faces)?;
                writeln!(w, "        {:<16}{};", "startFace", p.start_face)?;
                for (k, v) in &p.extra {
                    if v.trim_start().starts_with('{') {
                        writeln!(w, "        {k} {v}")?;
                    } else {
                        writeln!(w, "        {k:<16}{v};")?;
                    }
                }
                writeln!(w, "    }}")?;
            }
            writeln!(w, ")")
        })?;
        Ok(())
    }
}

/// The groups OpenFOAM puts a patch of this type in (`inGroups`).
fn default_groups(kind: &str) -> Vec<String> {
    match kind {
        "wall" | "empty" | "symmetryPlane" | "symmetry" | "wedge" | "cyclic" | "cyclicAMI"
        | "cyclicSlip" | "processor" | "processorCyclic" | "nonConformalCyclic" => {
            vec![kind.to_string()]
        }
        _ => Vec::new(),
    }
}

/// The hex mesh with every hexahedron split into six tetrahedra around its
/// diagonal from node 0 to node 6 (Kuhn's split), as a polyMesh with the
/// hex mesh's patches: a tet mesh of the same domain, for testing the
/// polyhedral path on tets. Two hexes split their shared face along the
/// same diagonal when their node orders agree (every cell of a blockMesh
/// block with its neighbours); where they do not, the triangles do not
/// match and [`PolyMesh::from_cells`] names the cell.
pub fn tets_from_hex(mesh: &HexMesh) -> Result<PolyMesh> {
    const KUHN: [[usize; 4]; 6] = [
        [0, 1, 2, 6],
        [0, 1, 5, 6],
        [0, 4, 5, 6],
        [0, 4, 7, 6],
        [0, 3, 7, 6],
        [0, 3, 2, 6],
    ];
    let mut cells = Vec::with_capacity(6 * mesh.n_cells());
    for hex in &mesh.cells {
        for t in KUHN {
            let mut v = t.map(|l| hex[l]);
            let x = v.map(|p| mesh.points[p].coords);
            if (x[1] - x[0]).dot(&(x[2] - x[0]).cross(&(x[3] - x[0]))) < 0.0 {
                v.swap(1, 2);
            }
            let [a, b, c, d] = v;
            cells.push(vec![
                vec![a, c, b],
                vec![a, b, d],
                vec![a, d, c],
                vec![b, c, d],
            ]);
        }
    }
    // The patch of each hex boundary face, by hex.
    let mut hex_faces: Vec<Vec<(usize, [usize; 4])>> = vec![Vec::new(); mesh.n_cells()];
    for (p, patch) in mesh.patches.iter().enumerate() {
        for f in &patch.faces {
            hex_faces[f.cell].push((p, f.nodes));
        }
    }
    let names: Vec<(&str, &str)> = mesh
        .patches
        .iter()
        .map(|p| (p.name.as_str(), p.kind.as_str()))
        .collect();
    PolyMesh::from_cells(mesh.points.clone(), &cells, &names, |tet, tri| {
        hex_faces[tet / 6]
            .iter()
            .find(|(_, q)| tri.iter().all(|p| q.contains(p)))
            .map(|h| h.0)
    })
}

/// The words of an `inGroups` value as text: `1(wall)`, `List<word>
/// 2(a b)`, `0()`, `(a b)`.
fn group_words(v: &str) -> Vec<String> {
    let v = v.trim();
    let v = v.strip_prefix("List<word>").unwrap_or(v).trim_start();
    let v = v.trim_start_matches(|c: char| c.is_ascii_digit()).trim();
    let v = v.strip_prefix('(').unwrap_or(v);
    let v = v.strip_suffix(')').unwrap_or(v);
    v.split_whitespace().map(str::to_string).collect()
}

/// Reconstructs the OpenFOAM node order of a hex from its 6 outward quads.
fn hex_from_faces(cell: usize, quads: &[[usize; 4]; 6]) -> Result<[usize; 8]> {
    let not_hex = |reason: &str| PolyMeshError::NotHex {
        cell,
        reason: reason.to_string(),
    };
    let mut nodes: Vec<usize> = quads.iter().flatten().copied().collect();
    nodes.sort_unstable();
    nodes.dedup();
    if nodes.len() != 8 {
        return Err(not_hex(&format!("{} distinct points", nodes.len())));
    }
    // Edge neighbours of each node, from the face cycles.
    let mut nbr: [Vec<usize>; 8] = Default::default();
    let idx = |p: usize| nodes.binary_search(&p).expect("node of cell");
    for q in quads {
        for e in 0..4 {
            let (a, b) = (q[e], q[(e + 1) % 4]);
            for (x, y) in [(a, b), (b, a)] {
                let l = &mut nbr[idx(x)];
                if !l.contains(&y) {
                    l.push(y);
                }
            }
        }
    }
    if nbr.iter().any(|l| l.len() != 3) {
        return Err(not_hex("a point without exactly 3 edge neighbours"));
    }
    let neighbours = |p: usize| -> &Vec<usize> { &nbr[idx(p)] };
    let n0 = nodes[0];
    let mut nb = neighbours(n0).clone();
    nb.sort_unstable();
    let (a, b, n4) = (nb[0], nb[1], nb[2]);
    // The bottom face holds n0, a, b; outward it runs n0 -> n3 -> n2 -> n1.
    let bottom = quads
        .iter()
        .find(|q| q.contains(&n0) && q.contains(&a) && q.contains(&b))
        .ok_or_else(|| not_hex("no face through a corner and two of its neighbours"))?;
    let at = bottom.iter().position(|&p| p == n0).expect("n0 in bottom");
    let after = bottom[(at + 1) % 4];
    let (n1, n3) = if after == b { (a, b) } else { (b, a) };
    let n2 = bottom[(at + 2) % 4];
    let up =
        |p: usize| -> Option<usize> { neighbours(p).iter().copied().find(|q| !bottom.contains(q)) };
    let (n5, n6, n7) = match (up(n1), up(n2), up(n3)) {
        (Some(x), Some(y), Some(z)) => (x, y, z),
        _ => return Err(not_hex("bottom corner without a vertical edge")),
    };
    let hex = [n0, n1, n2, n3, n4, n5, n6, n7];
    // Every face of the rebuilt hex must be one of the given faces.
    let mut given: Vec<[usize; 4]> = quads
        .iter()
        .map(|q| {
            let mut k = *q;
            k.sort_unstable();
            k
        })
        .collect();
    given.sort_unstable();
    let mut built: Vec<[usize; 4]> = HEX_FACES
        .iter()
        .map(|lf| {
            let mut k = lf.map(|l| hex[l]);
            k.sort_unstable();
            k
        })
        .collect();
    built.sort_unstable();
    if given != built {
        return Err(not_hex("faces do not form a hexahedron"));
    }
    Ok(hex)
}

fn compact_to_faces(
    offsets: &[usize],
    labels: &[usize],
) -> std::result::Result<Vec<Vec<usize>>, String> {
    if offsets.is_empty() {
        return Ok(Vec::new());
    }
    let mut faces = Vec::with_capacity(offsets.len() - 1);
    for w in offsets.windows(2) {
        if w[1] < w[0] || w[1] > labels.len() {
            return Err(format!("bad faceCompactList offsets {} .. {}", w[0], w[1]));
        }
        faces.push(labels[w[0]..w[1]].to_vec());
    }
    Ok(faces)
}

/// One polyMesh file, parsed (ASCII) or raw (binary).
enum MeshFile {
    Ascii(FoamFile),
    Binary(PathBuf, Vec<u8>),
}

impl MeshFile {
    fn open(dir: &Path, name: &str) -> Result<MeshFile> {
        let (path, bytes) = read_file(dir, name)?;
        if crate::foam::is_binary(&bytes, &path) {
            return Ok(MeshFile::Binary(path, bytes));
        }
        let f = crate::foam::parse_bytes(&bytes, &path, &crate::foam::ParseOptions::default())?;
        Ok(MeshFile::Ascii(f))
    }
}

/// Accessors of a parsed list file, with errors naming file and line.
trait ListFile {
    fn data(&self) -> &[Tok];
    fn class(&self) -> String;
    fn bad(&self, at: &Tok, message: &str) -> PolyMeshError;
    fn bad_file(&self, message: &str) -> PolyMeshError;
    /// The list of a `N ( ... )` file body.
    fn last_list(&self) -> Result<&Tok>;
}

impl ListFile for FoamFile {
    fn data(&self) -> &[Tok] {
        self.data.as_deref().unwrap_or(&[])
    }

    fn class(&self) -> String {
        self.header_word("class").unwrap_or_default()
    }

    fn bad(&self, at: &Tok, message: &str) -> PolyMeshError {
        PolyMeshError::Syntax {
            path: self.path.clone(),
            line: at.span.line as usize,
            message: message.to_string(),
        }
    }

    fn bad_file(&self, message: &str) -> PolyMeshError {
        PolyMeshError::Inconsistent {
            path: self.path.clone(),
            message: message.to_string(),
        }
    }

    fn last_list(&self) -> Result<&Tok> {
        self.data()
            .last()
            .ok_or_else(|| self.bad_file("expected a list after the header"))
    }
}

/// The patches of a parsed `boundary` file: `N ( name { type ...; nFaces ...; startFace ...; } ... )`.
fn read_boundary(f: &FoamFile) -> Result<Vec<PolyPatch>> {
    let t = f.last_list()?;
    let Token::List(items) = &t.token else {
        return Err(f.bad(t, "expected a list of patches"));
    };
    let mut out = Vec::with_capacity(items.len() / 2);
    let mut it = items.iter();
    while let Some(name_tok) = it.next() {
        let Some(name) = name_tok.token.as_str() else {
            return Err(f.bad(
                name_tok,
                &format!("expected a patch name, found {}", name_tok.token.describe()),
            ));
        };
        let Some(Tok {
            token: Token::Dict(d),
            ..
        }) = it.next()
        else {
            return Err(f.bad(
                name_tok,
                &format!("patch '{name}': expected a dictionary after the name"),
            ));
        };
        let word = |key: &str| d.token(key).and_then(|t| t.as_str()).map(str::to_string);
        let label = |key: &str| {
            d.token(key)
                .and_then(|t| t.as_i64())
                .filter(|&v| v >= 0)
                .map(|v| v as usize)
        };
        let (Some(kind), Some(n_faces), Some(start_face)) =
            (word("type"), label("nFaces"), label("startFace"))
        else {
            return Err(f.bad(
                name_tok,
                &format!("patch '{name}' needs type, nFaces and startFace"),
            ));
        };
        let in_groups = match d.tokens("inGroups").and_then(|t| t.last()) {
            Some(Tok {
                token: Token::List(g),
                ..
            }) => g
                .iter()
                .filter_map(|t| t.token.as_str().map(str::to_string))
                .collect(),
            _ => Vec::new(),
        };
        let extra = d
            .entries
            .iter()
            .filter(|e| !matches!(e.key.as_str(), "type" | "nFaces" | "startFace" | "inGroups"))
            .map(|e| (e.key.clone(), render_value(&e.value)))
            .collect();
        out.push(PolyPatch {
            name: name.to_string(),
            kind,
            n_faces,
            start_face,
            in_groups,
            extra,
        });
    }
    Ok(out)
}

/// The `cellZones` file, if there is one (ASCII; a binary one is skipped).
/// `faceZones` and `pointZones` are not read: nothing in fbi uses them.
fn read_cell_zones(dir: &Path) -> Result<Vec<CellZone>> {
    if !dir.join("cellZones").exists() && !dir.join("cellZones.gz").exists() {
        return Ok(Vec::new());
    }
    let MeshFile::Ascii(f) = MeshFile::open(dir, "cellZones")? else {
        return Ok(Vec::new());
    };
    let t = f.last_list()?;
    // An empty list (`0()`, `0 ( )`) is read by the numeric fast path.
    let items = match &t.token {
        Token::List(items) => items.as_slice(),
        Token::Numeric(n) if n.is_empty() => &[],
        _ => return Err(f.bad(t, "expected a list of zones")),
    };
    let mut out = Vec::new();
    let mut it = items.iter();
    while let Some(name_tok) = it.next() {
        let (
            Some(name),
            Some(Tok {
                token: Token::Dict(d),
                ..
            }),
        ) = (name_tok.token.as_str(), it.next())
        else {
            return Err(f.bad(
                name_tok,
                "expected 'name { type cellZone; cellLabels ...; }'",
            ));
        };
        let cells = d
            .tokens("cellLabels")
            .and_then(|t| t.last())
            .and_then(|t| t.token.to_labels())
            .ok_or_else(|| f.bad(name_tok, &format!("cell zone '{name}': no cellLabels list")))?;
        out.push(CellZone {
            name: name.to_string(),
            cells,
        });
    }
    Ok(out)
}

/// Reads `dir/name`, or `dir/name.gz` decompressed.
fn read_file(dir: &Path, name: &str) -> Result<(PathBuf, Vec<u8>)> {
    let path = dir.join(name);
    match std::fs::read(&path) {
        Ok(d) => Ok((path, d)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let gz = dir.join(format!("{name}.gz"));
            if !gz.exists() {
                return Err(PolyMeshError::Io { path, source: e });
            }
            let f = std::fs::File::open(&gz).map_err(io_err(&gz))?;
            let mut d = Vec::new();
            flate2::read::GzDecoder::new(f)
                .read_to_end(&mut d)
                .map_err(io_err(&gz))?;
            Ok((gz, d))
        }
        Err(e) => Err(PolyMeshError::Io { path, source: e }),
    }
}

const BANNER: &str = r"/*--------------------------------*- C++ -*----------------------------------*\
  =========                 |
  \\      /  F ield         | OpenFOAM: The Open Source CFD Toolbox
   \\    /   O peration     |
    \\  /    A nd           | Written by fbi
     \\/     M anipulation  |
\*---------------------------------------------------------------------------*/
";

fn write_file(
    dir: &Path,
    object: &str,
    class: &str,
    note: Option<&str>,
    body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let path = dir.join(object);
    let f = std::fs::File::create(&path).map_err(io_err(&path))?;
    let mut w = BufWriter::with_capacity(1 << 20, f);
    let run = |w: &mut BufWriter<std::fs::File>| -> std::io::Result<()> {
        w.write_all(BANNER.as_bytes())?;
        writeln!(w, "FoamFile\n{{")?;
        writeln!(w, "    version     2.0;")?;
        writeln!(w, "    format      ascii;")?;
        writeln!(w, "    class       {class};")?;
        if let Some(n) = note {
            writeln!(w, "    note        \"{n}\";")?;
        }
        writeln!(w, "    location    \"constant/polyMesh\";")?;
        writeln!(w, "    object      {object};")?;
        writeln!(w, "}}")?;
        writeln!(
            w,
            "// * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * //\n\n"
        )?;
        body(w)?;
        writeln!(
            w,
            "\n\n// ************************************************************************* //"
        )?;
        w.flush()
    };
    run(&mut w).map_err(io_err(&path))
}

/// A double written as the shortest decimal that reads back exactly.
struct Num(f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let x = self.0;
        if x == 0.0 {
            f.write_str("0")
        } else if (1e-4..1e15).contains(&x.abs()) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

/// Writes a mesh to `case/constant/polyMesh` atomically: into a temporary
/// directory next to it, then renamed into place. A `blockMeshDict` kept
/// in the old polyMesh directory (legacy location) is carried over.
pub fn write_case_polymesh(case: &Path, mesh: &PolyMesh) -> Result<PathBuf> {
    let constant = case.join("constant");
    std::fs::create_dir_all(&constant).map_err(io_err(&constant))?;
    let pid = std::process::id();
    let tmp = constant.join(format!(".polyMesh.tmp.{pid}"));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(io_err(&tmp))?;
    }
    mesh.write(&tmp)?;
    let dst = constant.join("polyMesh");
    if dst.exists() {
        let legacy = dst.join("blockMeshDict");
        if legacy.exists() {
            std::fs::copy(&legacy, tmp.join("blockMeshDict")).map_err(io_err(&legacy))?;
        }
        let old = constant.join(format!(".polyMesh.old.{pid}"));
        std::fs::rename(&dst, &old).map_err(io_err(&dst))?;
        std::fs::rename(&tmp, &dst).map_err(io_err(&dst))?;
        std::fs::remove_dir_all(&old).map_err(io_err(&old))?;
    } else {
        std::fs::rename(&tmp, &dst).map_err(io_err(&dst))?;
    }
    Ok(dst)
}

// ----------------------------------------------------------------------
// Scanner for polyMesh files
// ----------------------------------------------------------------------

/// The FoamFile header entries a list reader needs.
struct Header {
    binary: bool,
    class: String,
    /// Bytes per label in binary files (from `arch`, default 4).
    label_bytes: usize,
    /// Bytes per scalar in binary files (default 8).
    scalar_bytes: usize,
}

struct Scan<'a> {
    s: &'a [u8],
    pos: usize,
    path: &'a Path,
}

fn is_delim(c: u8) -> bool {
    c.is_ascii_whitespace() || matches!(c, b'(' | b')' | b'{' | b'}' | b';' | b'"' | b'[' | b']')
}

impl<'a> Scan<'a> {
    fn new(s: &'a [u8], path: &'a Path) -> Self {
        Scan { s, pos: 0, path }
    }

    fn line(&self) -> usize {
        1 + self.s[..self.pos.min(self.s.len())]
            .iter()
            .filter(|&&c| c == b'\n')
            .count()
    }

    fn err(&self, message: impl Into<String>) -> PolyMeshError {
        PolyMeshError::Syntax {
            path: self.path.to_path_buf(),
            line: self.line(),
            message: message.into(),
        }
    }

    fn skip_ws(&mut self) {
        loop {
            while self.pos < self.s.len() && self.s[self.pos].is_ascii_whitespace() {
                self.pos += 1;
            }
            if self.s[self.pos..].starts_with(b"//") {
                while self.pos < self.s.len() && self.s[self.pos] != b'\n' {
                    self.pos += 1;
                }
            } else if self.s[self.pos..].starts_with(b"/*") {
                match self.s[self.pos + 2..].windows(2).position(|w| w == b"*/") {
                    Some(k) => self.pos += k + 4,
                    None => self.pos = self.s.len(),
                }
            } else {
                return;
            }
        }
    }

    fn peek(&mut self) -> Option<u8> {
        self.skip_ws();
        self.s.get(self.pos).copied()
    }

    fn expect(&mut self, c: u8) -> Result<()> {
        match self.peek() {
            Some(x) if x == c => {
                self.pos += 1;
                Ok(())
            }
            Some(x) => Err(self.err(format!("expected '{}', found '{}'", c as char, x as char))),
            None => Err(self.err(format!("expected '{}', found end of file", c as char))),
        }
    }

    /// A word or number token.
    fn word(&mut self) -> Result<&'a str> {
        self.skip_ws();
        let start = self.pos;
        while self.pos < self.s.len() && !is_delim(self.s[self.pos]) {
            self.pos += 1;
        }
        if start == self.pos {
            return Err(match self.s.get(self.pos) {
                Some(&c) => self.err(format!("expected a word or number, found '{}'", c as char)),
                None => self.err("unexpected end of file"),
            });
        }
        std::str::from_utf8(&self.s[start..self.pos]).map_err(|_| self.err("invalid UTF-8"))
    }

    fn string_or_word(&mut self) -> Result<String> {
        if self.peek() == Some(b'"') {
            self.pos += 1;
            let start = self.pos;
            while self.pos < self.s.len() && self.s[self.pos] != b'"' {
                self.pos += 1;
            }
            let v = String::from_utf8_lossy(&self.s[start..self.pos]).into_owned();
            self.pos += 1;
            Ok(v)
        } else {
            Ok(self.word()?.to_string())
        }
    }

    #[inline]
    fn label(&mut self) -> Result<usize> {
        self.skip_ws();
        let start = self.pos;
        let mut v: usize = 0;
        while self.pos < self.s.len() && self.s[self.pos].is_ascii_digit() {
            v = v * 10 + (self.s[self.pos] - b'0') as usize;
            self.pos += 1;
        }
        if start == self.pos || (self.pos < self.s.len() && !is_delim(self.s[self.pos])) {
            return Err(self.err("expected a non-negative integer"));
        }
        Ok(v)
    }

    #[inline]
    fn float(&mut self) -> Result<f64> {
        let w = self.word()?;
        w.parse::<f64>()
            .map_err(|_| self.err(format!("expected a number, found '{w}'")))
    }

    fn header(&mut self) -> Result<Header> {
        if self.word()? != "FoamFile" {
            return Err(self.err("expected the FoamFile header"));
        }
        self.expect(b'{')?;
        let mut h = Header {
            binary: false,
            class: String::new(),
            label_bytes: 4,
            scalar_bytes: 8,
        };
        while self.peek() != Some(b'}') {
            let key = self.word()?.to_string();
            let val = self.string_or_word()?;
            self.expect(b';')?;
            match key.as_str() {
                "format" => h.binary = val == "binary",
                "class" => h.class = val,
                "arch" => {
                    for part in val.split(';') {
                        if let Some(b) = part.strip_prefix("label=") {
                            h.label_bytes = b.parse::<usize>().unwrap_or(32) / 8;
                        }
                        if let Some(b) = part.strip_prefix("scalar=") {
                            h.scalar_bytes = b.parse::<usize>().unwrap_or(64) / 8;
                        }
                    }
                }
                _ => {}
            }
        }
        self.pos += 1;
        if h.label_bytes != 4 && h.label_bytes != 8 || h.scalar_bytes != 8 && h.scalar_bytes != 4 {
            return Err(self.err("unsupported binary label/scalar size in 'arch'"));
        }
        Ok(h)
    }

    /// The `N (` that opens a list; returns N and whether it is a uniform
    /// `N{x}` list (then the brace has been consumed).
    fn open_list(&mut self) -> Result<(usize, bool)> {
        let n = self.label()?;
        match self.peek() {
            Some(b'(') => {
                self.pos += 1;
                Ok((n, false))
            }
            Some(b'{') => {
                self.pos += 1;
                Ok((n, true))
            }
            _ => Err(self.err("expected '(' after the list size")),
        }
    }

    fn raw(&mut self, bytes: usize) -> Result<&'a [u8]> {
        if self.pos + bytes > self.s.len() {
            return Err(self.err("binary list runs past the end of the file"));
        }
        let r = &self.s[self.pos..self.pos + bytes];
        self.pos += bytes;
        Ok(r)
    }

    fn bin_label(h: &Header, b: &[u8]) -> i64 {
        if h.label_bytes == 4 {
            i32::from_le_bytes(b.try_into().expect("4 bytes")) as i64
        } else {
            i64::from_le_bytes(b.try_into().expect("8 bytes"))
        }
    }

    fn labels(&mut self, h: &Header) -> Result<Vec<usize>> {
        let (n, uniform) = self.open_list()?;
        if uniform {
            let v = self.label()?;
            self.expect(b'}')?;
            return Ok(vec![v; n]);
        }
        let mut out = Vec::with_capacity(n);
        if h.binary && n > 0 {
            let raw = self.raw(n * h.label_bytes)?;
            for c in raw.chunks_exact(h.label_bytes) {
                let v = Self::bin_label(h, c);
                if v < 0 {
                    return Err(self.err(format!("negative label {v}")));
                }
                out.push(v as usize);
            }
        } else {
            for _ in 0..n {
                out.push(self.label()?);
            }
        }
        self.expect(b')')?;
        Ok(out)
    }

    fn vectors(&mut self, h: &Header) -> Result<Vec<Point3<f64>>> {
        let (n, uniform) = self.open_list()?;
        let mut out = Vec::with_capacity(n);
        if uniform {
            self.expect(b'(')?;
            let p = Point3::new(self.float()?, self.float()?, self.float()?);
            self.expect(b')')?;
            self.expect(b'}')?;
            return Ok(vec![p; n]);
        }
        if h.binary && n > 0 {
            let sb = h.scalar_bytes;
            let raw = self.raw(n * 3 * sb)?;
            let f = |c: &[u8]| -> f64 {
                if sb == 8 {
                    f64::from_le_bytes(c.try_into().expect("8 bytes"))
                } else {
                    f32::from_le_bytes(c.try_into().expect("4 bytes")) as f64
                }
            };
            for c in raw.chunks_exact(3 * sb) {
                out.push(Point3::new(f(&c[..sb]), f(&c[sb..2 * sb]), f(&c[2 * sb..])));
            }
        } else {
            for _ in 0..n {
                self.expect(b'(')?;
                let p = Point3::new(self.float()?, self.float()?, self.float()?);
                self.expect(b')')?;
                out.push(p);
            }
        }
        self.expect(b')')?;
        Ok(out)
    }

    /// An ASCII `faceList`: `N ( k(a b ...) ... )`.
    fn faces(&mut self, h: &Header) -> Result<Vec<Vec<usize>>> {
        if h.binary {
            return Err(self.err("binary faces must be a faceCompactList"));
        }
        let (n, uniform) = self.open_list()?;
        if uniform {
            return Err(self.err("a uniform face list is not a mesh"));
        }
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            let k = self.label()?;
            self.expect(b'(')?;
            let mut f = Vec::with_capacity(k);
            for _ in 0..k {
                f.push(self.label()?);
            }
            self.expect(b')')?;
            out.push(f);
        }
        self.expect(b')')?;
        Ok(out)
    }

    /// The raw text of an entry value up to its `;` (or a `{...}` block).
    fn value_text(&mut self) -> Result<String> {
        self.skip_ws();
        let start = self.pos;
        let mut depth = 0i32;
        while self.pos < self.s.len() {
            match self.s[self.pos] {
                b'(' | b'{' | b'[' => depth += 1,
                b')' | b'}' | b']' => {
                    depth -= 1;
                    if depth == 0 && self.s[start] == b'{' {
                        self.pos += 1;
                        return Ok(String::from_utf8_lossy(&self.s[start..self.pos]).into_owned());
                    }
                    if depth < 0 {
                        return Err(self.err("unbalanced bracket in patch entry"));
                    }
                }
                b';' if depth == 0 => {
                    let v = String::from_utf8_lossy(&self.s[start..self.pos])
                        .trim()
                        .to_string();
                    self.pos += 1;
                    return Ok(v);
                }
                _ => {}
            }
            self.pos += 1;
        }
        Err(self.err("patch entry without ';'"))
    }

    /// The body of a `boundary` file: `N ( name { ... } ... )`.
    fn boundary(&mut self) -> Result<Vec<PolyPatch>> {
        let (n, uniform) = self.open_list()?;
        if uniform {
            return Err(self.err("expected a list of patches"));
        }
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            let name = self.word()?.to_string();
            self.expect(b'{')?;
            let line = self.line();
            let mut p = PolyPatch {
                name,
                kind: String::new(),
                n_faces: usize::MAX,
                start_face: usize::MAX,
                in_groups: Vec::new(),
                extra: Vec::new(),
            };
            while self.peek() != Some(b'}') {
                let key = self.word()?.to_string();
                let v = self.value_text()?;
                let num = |v: &str, s: &Self| {
                    v.parse::<usize>()
                        .map_err(|_| s.err(format!("{key}: expected an integer, found '{v}'")))
                };
                match key.as_str() {
                    "type" => p.kind = v,
                    "nFaces" => p.n_faces = num(&v, self)?,
                    "startFace" => p.start_face = num(&v, self)?,
                    "inGroups" => p.in_groups = group_words(&v),
                    _ => p.extra.push((key, v)),
                }
            }
            self.pos += 1;
            if p.kind.is_empty() || p.n_faces == usize::MAX || p.start_face == usize::MAX {
                return Err(PolyMeshError::Syntax {
                    path: self.path.to_path_buf(),
                    line,
                    message: format!("patch '{}' needs type, nFaces and startFace", p.name),
                });
            }
            out.push(p);
        }
        self.expect(b')')?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_round_trip_through_files() {
        let m = HexMesh::structured_box([3, 2, 2], [0.0; 3], [0.3, 0.1, 1e-5]);
        let pm = PolyMesh::from_hex(&m).unwrap();
        assert_eq!(pm.n_cells(), 12);
        assert_eq!(pm.n_internal_faces(), 2 * 2 * 2 + 3 * 2 + 3 * 2);
        let dir = tempfile::tempdir().unwrap();
        pm.write(dir.path()).unwrap();
        let back = PolyMesh::read(dir.path()).unwrap();
        assert_eq!(back, pm);
        let h = back.to_hex().unwrap();
        // A structured box is a single block: node order comes back exactly.
        assert_eq!(h.cells, m.cells);
        assert_eq!(h.points, m.points);
        for (a, b) in h.patches.iter().zip(&m.patches) {
            assert_eq!(a, b);
        }
    }

    #[test]
    fn number_format_round_trips() {
        for &x in &[
            0.1,
            -0.0,
            1.0 / 3.0,
            1e-20,
            2.5e17,
            -7.0,
            123456.789,
            f64::MIN_POSITIVE,
        ] {
            let s = Num(x).to_string();
            assert_eq!(
                s.parse::<f64>().unwrap(),
                if x == 0.0 { 0.0 } else { x },
                "{s}"
            );
        }
    }

    #[test]
    fn uncovered_boundary_face_is_an_error() {
        let mut m = HexMesh::structured_box([1, 1, 1], [0.0; 3], [1.0; 3]);
        m.patches.pop();
        assert!(matches!(
            PolyMesh::from_hex(&m),
            Err(PolyMeshError::Uncovered { count: 1, .. })
        ));
    }

    #[test]
    fn patch_face_on_internal_face_is_an_error() {
        let mut m = HexMesh::structured_box([2, 1, 1], [0.0; 3], [2.0, 1.0, 1.0]);
        let f = BoundaryFace {
            cell: 0,
            local_face: 1,
            nodes: HEX_FACES[1].map(|l| m.cells[0][l]),
        };
        m.patches[0].faces.push(f);
        assert!(matches!(
            PolyMesh::from_hex(&m),
            Err(PolyMeshError::BadPatchFace { .. })
        ));
    }

    #[test]
    fn reads_comments_uniform_lists_and_binary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x");
        std::fs::write(
            &p,
            "/* c */ FoamFile { format ascii; class labelList; } // x\n3{7}\n",
        )
        .unwrap();
        let data = std::fs::read(&p).unwrap();
        let mut s = Scan::new(&data, &p);
        let h = s.header().unwrap();
        assert_eq!(s.labels(&h).unwrap(), vec![7, 7, 7]);

        let mut bin =
            b"FoamFile { format binary; class labelList; arch \"LSB;label=32;scalar=64\"; }\n2\n("
                .to_vec();
        bin.extend_from_slice(&5i32.to_le_bytes());
        bin.extend_from_slice(&9i32.to_le_bytes());
        bin.extend_from_slice(b")\n");
        let mut s = Scan::new(&bin, &p);
        let h = s.header().unwrap();
        assert_eq!(s.labels(&h).unwrap(), vec![5, 9]);
    }

    /// A hex box written to a temporary polyMesh directory, for edits of
    /// single files by the tests below.
    fn box_dir() -> (tempfile::TempDir, PathBuf, PolyMesh) {
        let m = HexMesh::structured_box([2, 1, 1], [0.0; 3], [2.0, 1.0, 1.0]);
        let pm = PolyMesh::from_hex(&m).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("polyMesh");
        pm.write(&d).unwrap();
        (dir, d, pm)
    }

    fn write_mesh_file(dir: &Path, name: &str, format: &str, class: &str, body: &str) {
        std::fs::write(
            dir.join(name),
            format!(
                "FoamFile\n{{\n    version 2.0;\n    format {format};\n    class {class};\n    \
                 location \"constant/polyMesh\";\n    object {name};\n}}\n\n{body}\n"
            ),
        )
        .unwrap();
    }

    /// snappyHexMesh, polyDualMesh and extrudeMesh write empty zone lists
    /// as `0()`; other writers as `0` and `()` on lines of their own. Both
    /// read, for all three zone files (regression: "cellZones:18: expected
    /// a list of zones").
    #[test]
    fn empty_zone_lists_read() {
        for body in ["0()", "0\n(\n)\n", "()"] {
            let (_t, d, pm) = box_dir();
            for z in ["cellZones", "faceZones", "pointZones"] {
                write_mesh_file(&d, z, "ascii", "regIOobject", body);
            }
            let back = PolyMesh::read(&d).unwrap_or_else(|e| panic!("{body:?}: {e}"));
            assert!(back.cell_zones.is_empty());
            assert_eq!(back.faces, pm.faces);
        }
    }

    /// Non-empty zones as snappyHexMesh writes them (cellZones with
    /// `List<label>`, faceZones with a flipMap); a zone without cells.
    #[test]
    fn zone_lists_as_snappy_writes_them_read() {
        let (_t, d, _) = box_dir();
        write_mesh_file(
            &d,
            "cellZones",
            "ascii",
            "regIOobject",
            "2\n(\nbox\n{\n    type cellZone;\ncellLabels      List<label> 1(1);\n}\n\
             empty\n{\n    type cellZone;\ncellLabels      List<label> 0();\n}\n)",
        );
        write_mesh_file(
            &d,
            "faceZones",
            "ascii",
            "regIOobject",
            "1\n(\nmid\n{\n    type faceZone;\nfaceLabels      List<label> 1(0);\n\
             flipMap         List<bool> 1(0);\n}\n)",
        );
        write_mesh_file(&d, "pointZones", "ascii", "regIOobject", "0\n(\n)");
        let back = PolyMesh::read(&d).unwrap();
        assert_eq!(
            back.cell_zones,
            vec![
                CellZone {
                    name: "box".into(),
                    cells: vec![1]
                },
                CellZone {
                    name: "empty".into(),
                    cells: vec![]
                }
            ]
        );
    }

    /// Patch entries other than type/nFaces/startFace: every form of
    /// `inGroups` OpenFOAM writes, `physicalType`, `transform`,
    /// `neighbourPatch`, a sub-dictionary; in an ASCII and in a
    /// binary-headed `boundary` file (whose entries are text either way).
    #[test]
    fn boundary_entries_other_than_the_three_read() {
        for format in ["ascii", "binary"] {
            let (_t, d, pm) = box_dir();
            let mut body = format!("{}\n(\n", pm.boundary.len());
            let extras = [
                "inGroups 1(wall);\nphysicalType wall;",
                "inGroups List<word> 2(inflow velocityInlet);\ntransform unknown;",
                "inGroups 0();\nneighbourPatch other;\nmatchTolerance 0.0001;",
                "physicalType patch;\ncoupleInfo { sampleMode nearestCell; offset (0 0 0); }",
            ];
            for (i, p) in pm.boundary.iter().enumerate() {
                body += &format!(
                    "{}\n{{\n type {};\n {}\n nFaces {};\n startFace {};\n}}\n",
                    p.name,
                    p.kind,
                    extras[i % extras.len()],
                    p.n_faces,
                    p.start_face
                );
            }
            body += ")";
            write_mesh_file(&d, "boundary", format, "polyBoundaryMesh", &body);
            let back = PolyMesh::read(&d).unwrap_or_else(|e| panic!("{format}: {e}"));
            let b = &back.boundary;
            assert_eq!(b.len(), pm.boundary.len());
            for (x, y) in b.iter().zip(&pm.boundary) {
                assert_eq!(
                    (&x.name, &x.kind, x.n_faces, x.start_face),
                    (&y.name, &y.kind, y.n_faces, y.start_face),
                    "{format}"
                );
            }
            assert_eq!(b[0].in_groups, vec!["wall"], "{format}");
            assert_eq!(b[1].in_groups, vec!["inflow", "velocityInlet"], "{format}");
            assert!(b[2].in_groups.is_empty(), "{format}");
            let extra = |i: usize, k: &str| {
                b[i].extra
                    .iter()
                    .find(|e| e.0 == k)
                    .map(|e| e.1.clone())
                    .unwrap_or_else(|| panic!("{format}: patch {i} has no {k}: {:?}", b[i].extra))
            };
            assert_eq!(extra(0, "physicalType"), "wall");
            assert_eq!(extra(1, "transform"), "unknown");
            assert_eq!(extra(2, "neighbourPatch"), "other");
            assert!(extra(3, "coupleInfo").contains("nearestCell"));
            // Written back and read again: the same patches.
            back.write(&d).unwrap();
            assert_eq!(
                PolyMesh::read(&d).unwrap().boundary,
                back.boundary,
                "{format}"
            );
        }
    }

    /// Six tets per hex, conforming (every internal triangle has two
    /// cells), the patches' areas those of the hex mesh; checkMesh's
    /// upper-triangular order.
    #[test]
    fn tets_from_a_hex_box() {
        let m = HexMesh::structured_box([3, 2, 2], [0.0; 3], [3.0, 2.0, 2.0]);
        let t = tets_from_hex(&m).unwrap();
        assert_eq!(t.n_cells(), 72);
        t.check(Path::new("tets")).unwrap();
        // 4 faces per tet, boundary faces once, internal twice.
        let n_boundary = t.faces.len() - t.n_internal_faces();
        assert_eq!(4 * 72, 2 * t.n_internal_faces() + n_boundary);
        assert_eq!(n_boundary, 2 * (2 * 3 * 2 + 2 * 3 * 2 + 2 * 2 * 2));
        assert!(t.owner.iter().zip(&t.neighbour).all(|(o, n)| o < n));
        assert!(t
            .owner
            .iter()
            .zip(&t.neighbour)
            .collect::<Vec<_>>()
            .windows(2)
            .all(|w| w[0] <= w[1]));
        for (tp, hp) in t.boundary.iter().zip(&m.patches) {
            assert_eq!((&tp.name, tp.n_faces), (&hp.name, 2 * hp.faces.len()));
        }
        // Swapping a hex's node order breaks the match of its faces.
        let mut bad = m.clone();
        bad.cells[1].rotate_left(4);
        bad.cells[1] = {
            let c = bad.cells[1];
            [c[0], c[3], c[2], c[1], c[4], c[7], c[6], c[5]]
        };
        assert!(matches!(
            tets_from_hex(&bad),
            Err(PolyMeshError::BadCell { .. })
        ));
    }

    #[test]
    fn syntax_error_names_line() {
        let p = PathBuf::from("owner");
        let data = b"FoamFile { format ascii; class labelList; }\n3\n(\n1\nx\n2\n)".to_vec();
        let mut s = Scan::new(&data, &p);
        let h = s.header().unwrap();
        let e = s.labels(&h).unwrap_err().to_string();
        assert!(e.starts_with("owner:5:"), "{e}");
    }
}
