//! `system/blockMeshDict` -> native [`HexMesh`](crate::mesh::HexMesh), placing
//! every point where OpenFOAM v1912's `blockMesh` places it.
//!
//! Two stages with a typed value between them: [`BlockMeshSpec::from_dict`]
//! turns the dictionary AST into a checked [`BlockMeshSpec`] (indices in
//! range, cell counts positive, blocks not inside out), and
//! [`BlockMeshSpec::build`] generates the mesh: edge divisions with grading
//! along straight and curved edges, blockMesh's transfinite interpolation
//! of interior points, merging of points on shared block faces, patches.
//!
//! Invariant of the result: point, cell and boundary-face order are those
//! of `blockMesh` (blocks in order, cells `i` fastest, merged points at
//! their first occurrence), so the polyMesh written from it matches the one
//! `blockMesh` writes face for face.

mod build;
pub mod compare;
mod edges;
mod grading;
mod spec;
mod v3;

use std::fmt;
use std::path::{Path, PathBuf};

pub use edges::EdgeShape;
pub use grading::{Grading, GradingSection};

use crate::foam::dict::Span;

/// A place in a dictionary file, for error messages (`file:line:col`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Loc {
    /// The file, empty when the dictionary did not come from a file.
    pub file: PathBuf,
    /// 1-based line; 0 when unknown.
    pub line: u32,
    pub col: u32,
}

impl Loc {
    pub fn new(file: &Path, span: Span) -> Loc {
        Loc {
            file: file.to_path_buf(),
            line: span.line,
            col: span.col,
        }
    }
}

impl fmt::Display for Loc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = if self.file.as_os_str().is_empty() {
            "blockMeshDict".to_string()
        } else {
            self.file.display().to_string()
        };
        if self.line > 0 {
            write!(f, "{name}:{}:{}", self.line, self.col)
        } else {
            write!(f, "{name}")
        }
    }
}

/// Why a blockMeshDict could not be turned into a mesh. `entry` names the
/// dictionary entry (`blocks[2]`, `boundary/inlet/faces[0]`, `edges[1]`).
#[derive(Debug, thiserror::Error)]
pub enum BlockMeshError {
    #[error("{at}: missing entry '{entry}'")]
    Missing { at: Loc, entry: String },
    #[error("{at}: {entry}: {message}")]
    Invalid {
        at: Loc,
        entry: String,
        message: String,
    },
    #[error("{at}: {entry}: vertex index {index} out of range 0..{n_vertices}")]
    VertexOutOfRange {
        at: Loc,
        entry: String,
        index: i64,
        n_vertices: usize,
    },
    #[error("{at}: {entry}: a block needs at least one cell in each direction, found ({} {} {})", cells[0], cells[1], cells[2])]
    ZeroCells {
        at: Loc,
        entry: String,
        cells: [i64; 3],
    },
    #[error("{at}: {entry}: {what} is not supported")]
    Unsupported {
        at: Loc,
        entry: String,
        what: String,
    },
    #[error("{at}: {entry}: {message}")]
    Topology {
        at: Loc,
        entry: String,
        message: String,
    },
    #[error("{at}: blocks {a} and {b}: {message}")]
    Merge {
        at: Loc,
        a: usize,
        b: usize,
        message: String,
    },
    /// The file could not be read or parsed as a dictionary.
    #[error(transparent)]
    Parse(#[from] crate::foam::FoamError),
}

/// The largest count of cells or points a blockMeshDict may give:
/// OpenFOAM's (default, 32-bit) `label`.
pub const MAX_LABEL: u64 = i32::MAX as u64;

/// The size of a blockMesh mesh, known before it is built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MeshSize {
    pub cells: u64,
    /// Points before blocks sharing faces are merged (exact for one block).
    pub points: u64,
}

/// A block: 8 vertex indices (OpenFOAM hex order), cells per direction,
/// and the grading of its 12 edges (blockMesh's edge numbering: 0-3 along
/// the first direction, 4-7 the second, 8-11 the third).
#[derive(Clone, Debug, PartialEq)]
pub struct BlockSpec {
    pub vertices: [usize; 8],
    /// Optional cell zone name.
    pub zone: Option<String>,
    pub cells: [usize; 3],
    pub grading: [Grading; 12],
    pub span: Span,
}

/// A curved block edge between two vertices.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeSpec {
    pub start: usize,
    pub end: usize,
    pub shape: EdgeShape,
    pub span: Span,
}

/// A boundary patch: block faces given by 4 vertex indices each.
#[derive(Clone, Debug, PartialEq)]
pub struct PatchSpec {
    pub name: String,
    /// OpenFOAM patch type: `patch`, `wall`, `symmetryPlane`, `empty`, ...
    pub kind: String,
    pub faces: Vec<[usize; 4]>,
    /// Where each face was given.
    pub face_spans: Vec<Span>,
    /// Further patch entries passed through to the polyMesh `boundary`
    /// file (`neighbourPatch`, `inGroups`, ...), as written.
    pub extra: Vec<(String, String)>,
    pub span: Span,
}

/// A checked description of a blockMesh mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockMeshSpec {
    /// The dictionary file, for error messages (may be empty).
    pub file: PathBuf,
    /// `convertToMeters` / `scale`; points are multiplied by it at the end.
    pub scale: f64,
    pub vertices: Vec<[f64; 3]>,
    pub vertex_spans: Vec<Span>,
    pub edges: Vec<EdgeSpec>,
    pub blocks: Vec<BlockSpec>,
    pub patches: Vec<PatchSpec>,
    /// Name and type of the patch that collects block faces no patch names
    /// (default `defaultFaces`, `empty`).
    pub default_patch: (String, String),
}

impl BlockMeshSpec {
    fn loc(&self, span: Span) -> Loc {
        Loc::new(&self.file, span)
    }

    /// Cell zones from the blocks' zone names, in order of first
    /// appearance, cells ascending (as blockMesh writes `cellZones`).
    pub fn cell_zones(&self) -> Vec<crate::foam::polymesh::CellZone> {
        let mut zones: Vec<crate::foam::polymesh::CellZone> = Vec::new();
        let mut first = 0;
        for b in &self.blocks {
            let n = b.cells[0] * b.cells[1] * b.cells[2];
            if let Some(name) = &b.zone {
                let i = match zones.iter().position(|z| &z.name == name) {
                    Some(i) => i,
                    None => {
                        zones.push(crate::foam::polymesh::CellZone {
                            name: name.clone(),
                            cells: Vec::new(),
                        });
                        zones.len() - 1
                    }
                };
                zones[i].cells.extend(first..first + n);
            }
            first += n;
        }
        zones
    }

    /// Adds to a polyMesh made from this spec's mesh what a [`HexMesh`]
    /// does not hold: the cell zones and the patch entries beyond the type
    /// (`neighbourPatch`, `transform`, `inGroups`, ...), so that the written
    /// polyMesh has what blockMesh's has.
    ///
    /// [`HexMesh`]: crate::mesh::HexMesh
    pub fn decorate(&self, poly: &mut crate::foam::polymesh::PolyMesh) {
        poly.cell_zones = self.cell_zones();
        for pp in &mut poly.boundary {
            let Some(ps) = self.patches.iter().find(|p| p.name == pp.name) else {
                continue;
            };
            for (k, v) in &ps.extra {
                if k == "inGroups" {
                    let inner = v
                        .trim()
                        .trim_start_matches(|c: char| c.is_ascii_digit())
                        .trim();
                    for g in inner
                        .trim_start_matches('(')
                        .trim_end_matches(')')
                        .split_whitespace()
                    {
                        if !pp.in_groups.iter().any(|x| x == g) {
                            pp.in_groups.push(g.to_string());
                        }
                    }
                } else {
                    pp.extra.push((k.clone(), v.clone()));
                }
            }
        }
    }

    /// Parses and checks a blockMeshDict file.
    pub fn read(path: &Path) -> Result<BlockMeshSpec, BlockMeshError> {
        let file = crate::foam::read_file(path)?;
        BlockMeshSpec::from_file(&file)
    }
}

/// The blockMeshDict of a case: `system/blockMeshDict`, else the legacy
/// `constant/polyMesh/blockMeshDict`; `None` when neither exists.
pub fn find_block_mesh_dict(case: &Path) -> Option<PathBuf> {
    [
        case.join("system/blockMeshDict"),
        case.join("constant/polyMesh/blockMeshDict"),
    ]
    .into_iter()
    .find(|p| p.is_file())
}

/// Reads a blockMeshDict file and generates its mesh.
pub fn read_block_mesh_dict(path: &Path) -> Result<crate::mesh::HexMesh, BlockMeshError> {
    BlockMeshSpec::read(path)?.build()
}
