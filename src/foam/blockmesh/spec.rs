//! Dictionary AST -> [`BlockMeshSpec`], with the checks blockMesh makes
//! while reading (index ranges, cell counts, inside-out blocks).

use std::path::Path;

use super::edges::{Arc, EdgeShape, SMALL};
use super::v3::{add, cross, dot, mag, scale, sub, V3};
use super::{BlockMeshError, BlockMeshSpec, BlockSpec, EdgeSpec, Grading, Loc, PatchSpec};
use crate::foam::dict::{Dict, FoamFile, Span, Tok, Token, Value};
use crate::foam::write::render_value;
use crate::mesh::HEX_FACES;

type Result<T> = std::result::Result<T, BlockMeshError>;

/// Reading context: the file name and the entry being read, for errors.
struct Ctx<'a> {
    file: &'a Path,
}

impl Ctx<'_> {
    fn loc(&self, span: Span) -> Loc {
        Loc::new(self.file, span)
    }

    fn invalid(&self, span: Span, entry: &str, message: impl Into<String>) -> BlockMeshError {
        BlockMeshError::Invalid {
            at: self.loc(span),
            entry: entry.to_string(),
            message: message.into(),
        }
    }

    fn unsupported(&self, span: Span, entry: &str, what: impl Into<String>) -> BlockMeshError {
        BlockMeshError::Unsupported {
            at: self.loc(span),
            entry: entry.to_string(),
            what: what.into(),
        }
    }

    /// A token that must hold a plain value: unexpanded `$var` and
    /// unresolved directives are reported as such.
    fn plain<'t>(&self, tok: &'t Tok, entry: &str) -> Result<&'t Token> {
        match &tok.token {
            Token::Var(v) => {
                Err(self.invalid(tok.span, entry, format!("unresolved variable ${v}")))
            }
            Token::Directive(d) => {
                Err(self.unsupported(tok.span, entry, format!("directive #{d}")))
            }
            t => Ok(t),
        }
    }

    fn number(&self, tok: &Tok, entry: &str) -> Result<f64> {
        self.plain(tok, entry)?.as_f64().ok_or_else(|| {
            self.invalid(
                tok.span,
                entry,
                format!("expected a number, found {}", tok.token.describe()),
            )
        })
    }

    fn label(&self, tok: &Tok, entry: &str) -> Result<i64> {
        match self.plain(tok, entry)? {
            Token::Int(i) => Ok(*i),
            t => Err(self.invalid(
                tok.span,
                entry,
                format!("expected an integer, found {}", t.describe()),
            )),
        }
    }

    fn list<'t>(&self, tok: &'t Tok, entry: &str, what: &str) -> Result<&'t [Tok]> {
        match self.plain(tok, entry)? {
            Token::List(l) => Ok(l),
            t => Err(self.invalid(
                tok.span,
                entry,
                format!("expected {what} '( ... )', found {}", t.describe()),
            )),
        }
    }

    fn vec3(&self, tok: &Tok, entry: &str) -> Result<V3> {
        let l = self.list(tok, entry, "a point")?;
        if l.len() != 3 {
            return Err(self.invalid(
                tok.span,
                entry,
                format!("expected a point (x y z), found a list of {}", l.len()),
            ));
        }
        Ok([
            self.number(&l[0], entry)?,
            self.number(&l[1], entry)?,
            self.number(&l[2], entry)?,
        ])
    }

    fn vertex(&self, tok: &Tok, entry: &str, n_vertices: usize) -> Result<usize> {
        let i = self.label(tok, entry)?;
        if i < 0 || i as usize >= n_vertices {
            return Err(BlockMeshError::VertexOutOfRange {
                at: self.loc(tok.span),
                entry: entry.to_string(),
                index: i,
                n_vertices,
            });
        }
        Ok(i as usize)
    }

    /// The tokens of a required primitive entry.
    fn tokens<'d>(&self, dict: &'d Dict, key: &str) -> Result<(&'d [Tok], Span)> {
        let e = dict.get(key).ok_or_else(|| BlockMeshError::Missing {
            at: self.loc(dict.span),
            entry: key.to_string(),
        })?;
        match &e.value {
            Value::Tokens(t) => Ok((t, e.span)),
            Value::Dict(_) => Err(self.invalid(e.span, key, "expected a list, found a dictionary")),
        }
    }

    /// A primitive entry that is a list `( ... )`. Like OpenFOAM, tokens
    /// after the list (a missing `;` swallowing the next entry) are ignored.
    fn single_list<'d>(&self, dict: &'d Dict, key: &str) -> Result<(&'d [Tok], Span)> {
        let (t, span) = self.tokens(dict, key)?;
        match t {
            [first, ..] => Ok((self.list(first, key, "a list")?, first.span)),
            [] => Err(self.invalid(span, key, "expected a list '( ... )', found nothing")),
        }
    }

    fn word(&self, tok: &Tok, entry: &str, what: &str) -> Result<String> {
        match self.plain(tok, entry)? {
            Token::Word(w) => Ok(w.clone()),
            Token::Str(s) => Ok(s.clone()),
            t => Err(self.invalid(
                tok.span,
                entry,
                format!("expected {what}, found {}", t.describe()),
            )),
        }
    }
}

impl BlockMeshSpec {
    /// Reads a blockMeshDict body (no file name in errors).
    pub fn from_dict(dict: &Dict) -> Result<BlockMeshSpec> {
        Self::from_dict_in(dict, Path::new(""))
    }

    /// Reads a parsed blockMeshDict file; errors name the file.
    pub fn from_file(file: &FoamFile) -> Result<BlockMeshSpec> {
        Self::from_dict_in(&file.body, &file.path)
    }

    /// Reads a blockMeshDict body; errors name `file`.
    pub fn from_dict_in(dict: &Dict, file: &Path) -> Result<BlockMeshSpec> {
        let cx = Ctx { file };
        for key in ["namedVertices", "namedBlocks"] {
            if let Some(e) = dict.get(key) {
                return Err(cx.unsupported(e.span, key, "named vertices/blocks"));
            }
        }
        for key in ["mergePatchPairs", "faces"] {
            if let Some(e) = dict.get(key) {
                let empty = matches!(&e.value, Value::Tokens(t) if t.len() == 1
                    && matches!(&t[0].token, Token::List(l) if l.is_empty()));
                if !empty {
                    return Err(cx.unsupported(e.span, key, format!("a non-empty '{key}' list")));
                }
            }
        }

        let scale = read_scale(&cx, dict)?;
        let (vertices, vertex_spans) = read_vertices(&cx, dict)?;
        let edges = read_edges(&cx, dict, &vertices)?;
        let blocks = read_blocks(&cx, dict, &vertices)?;
        let mut default_patch = ("defaultFaces".to_string(), "empty".to_string());
        if let Some(d) = dict.dict("defaultPatch") {
            if let Some(t) = d.tokens("name") {
                default_patch.0 = single_word(&cx, t, "defaultPatch/name", d.span)?;
            }
            if let Some(t) = d.tokens("type") {
                default_patch.1 = single_word(&cx, t, "defaultPatch/type", d.span)?;
            }
        }
        // blockMesh looks for the old 'patches' syntax first.
        let patches = if dict.get("patches").is_some() {
            read_old_patches(&cx, dict, vertices.len(), &blocks)?
        } else if dict.get("boundary").is_some() {
            read_boundary(&cx, dict, vertices.len(), &blocks)?
        } else {
            return Err(BlockMeshError::Missing {
                at: cx.loc(dict.span),
                entry: "boundary".into(),
            });
        };
        for (i, p) in patches.iter().enumerate() {
            if let Some(q) = patches[..i].iter().find(|q| q.name == p.name) {
                return Err(cx.invalid(
                    p.span,
                    &format!("boundary/{}", p.name),
                    format!(
                        "duplicate patch name (first defined at line {})",
                        q.span.line
                    ),
                ));
            }
        }

        Ok(BlockMeshSpec {
            file: file.to_path_buf(),
            scale,
            vertices,
            vertex_spans,
            edges,
            blocks,
            patches,
            default_patch,
        })
    }
}

fn single_word(cx: &Ctx, t: &[Tok], entry: &str, span: Span) -> Result<String> {
    match t {
        [one] => cx.word(one, entry, "a word"),
        _ => Err(cx.invalid(
            t.first().map_or(span, |t| t.span),
            entry,
            "expected a single word",
        )),
    }
}

fn read_scale(cx: &Ctx, dict: &Dict) -> Result<f64> {
    let key = if dict.get("convertToMeters").is_some() {
        "convertToMeters"
    } else {
        "scale"
    };
    let Some(e) = dict.get(key) else {
        return Ok(1.0);
    };
    let Value::Tokens(t) = &e.value else {
        return Err(cx.invalid(e.span, key, "expected a number, found a dictionary"));
    };
    let [one] = t.as_slice() else {
        return Err(cx.invalid(
            e.span,
            key,
            format!("expected one number, found {} tokens", t.len()),
        ));
    };
    let s = cx.number(one, key)?;
    // blockMesh treats a non-positive scale as no scaling.
    Ok(if s > 0.0 { s } else { 1.0 })
}

fn read_vertices(cx: &Ctx, dict: &Dict) -> Result<(Vec<V3>, Vec<Span>)> {
    // `vertices List<vector> N(...)` arrives as one fast-path numeric list.
    if let Some(Tok {
        token: tok @ Token::Numeric(_),
        span,
    }) = dict.tokens("vertices").and_then(|t| t.last())
    {
        let v = tok
            .to_vec3s()
            .ok_or_else(|| cx.invalid(*span, "vertices", "expected a list of points (x y z)"))?;
        let spans = vec![*span; v.len()];
        return Ok((v, spans));
    }
    let (items, _) = cx.single_list(dict, "vertices")?;
    let mut v = Vec::with_capacity(items.len());
    let mut spans = Vec::with_capacity(items.len());
    for t in items {
        let entry = format!("vertices[{}]", v.len());
        if let Token::Word(w) = &t.token {
            return Err(cx.unsupported(
                t.span,
                &entry,
                format!("vertex form '{w} ...' (only (x y z) points)"),
            ));
        }
        v.push(cx.vec3(t, &entry)?);
        spans.push(t.span);
    }
    Ok((v, spans))
}

fn read_edges(cx: &Ctx, dict: &Dict, vertices: &[V3]) -> Result<Vec<EdgeSpec>> {
    if dict.get("edges").is_none() {
        return Ok(Vec::new());
    }
    let (items, _) = cx.single_list(dict, "edges")?;
    let mut edges: Vec<EdgeSpec> = Vec::new();
    let mut it = items.iter().peekable();
    while let Some(kind_tok) = it.next() {
        let entry = format!("edges[{}]", edges.len());
        let kind = cx.word(
            kind_tok,
            &entry,
            "an edge type (arc, polyLine, spline, BSpline)",
        )?;
        let mut next = |what: &str| {
            it.next().ok_or_else(|| {
                cx.invalid(
                    kind_tok.span,
                    &entry,
                    format!("{kind} edge: missing {what}"),
                )
            })
        };
        let s = next("start vertex")?;
        let start = cx.vertex(s, &entry, vertices.len())?;
        let e = next("end vertex")?;
        let end = cx.vertex(e, &entry, vertices.len())?;
        let shape = match kind.as_str() {
            "arc" => {
                let m = next("the mid point")?;
                if let Token::Word(w) = &m.token {
                    return Err(cx.unsupported(
                        m.span,
                        &entry,
                        format!("arc form '{w}' (OpenFOAM v1912 takes a mid point)"),
                    ));
                }
                let mid = cx.vec3(m, &entry)?;
                if Arc::new(vertices[start], mid, vertices[end]).is_none() {
                    return Err(cx.invalid(
                        m.span,
                        &entry,
                        "arc: start, mid point and end are collinear",
                    ));
                }
                EdgeShape::Arc { mid }
            }
            "polyLine" | "spline" | "BSpline" => {
                let l = next("the list of points")?;
                let points = match &l.token {
                    Token::Numeric(_) => l.token.to_vec3s().ok_or_else(|| {
                        cx.invalid(l.span, &entry, "expected a list of points (x y z)")
                    })?,
                    _ => cx
                        .list(l, &entry, "a list of points")?
                        .iter()
                        .map(|p| cx.vec3(p, &entry))
                        .collect::<Result<Vec<_>>>()?,
                };
                match kind.as_str() {
                    "polyLine" => EdgeShape::PolyLine { points },
                    "spline" => EdgeShape::Spline { points },
                    _ => EdgeShape::BSpline { points },
                }
            }
            "line" => {
                return Err(cx.unsupported(
                    kind_tok.span,
                    &entry,
                    "edge type 'line' (straight edges need no entry)",
                ))
            }
            other => {
                return Err(cx.unsupported(
                    kind_tok.span,
                    &entry,
                    format!("edge type '{other}' (arc, polyLine, spline, BSpline are)"),
                ))
            }
        };
        if start == end {
            return Err(cx.invalid(
                kind_tok.span,
                &entry,
                format!("{kind} edge from vertex {start} to itself"),
            ));
        }
        if let Some(j) = edges
            .iter()
            .position(|o| (o.start, o.end) == (start, end) || (o.start, o.end) == (end, start))
        {
            return Err(cx.invalid(
                kind_tok.span,
                &entry,
                format!("duplicate of curved edge edges[{j}] ({start} {end})"),
            ));
        }
        edges.push(EdgeSpec {
            start,
            end,
            shape,
            span: kind_tok.span,
        });
    }
    Ok(edges)
}

/// One `gradingDescriptors`: a number or a list of sections, each a number
/// or `(length-fraction cell-fraction expansion)`.
fn read_grading(cx: &Ctx, tok: &Tok, entry: &str) -> Result<Grading> {
    if let Token::List(secs) = &tok.token {
        if secs.is_empty() {
            return Err(cx.invalid(tok.span, entry, "empty grading section list"));
        }
        let mut raw = Vec::with_capacity(secs.len());
        for s in secs {
            match &s.token {
                Token::List(t) => {
                    if t.len() != 3 {
                        return Err(cx.invalid(s.span, entry, format!(
                            "a grading section is (length-fraction cell-fraction expansion), found a list of {}",
                            t.len()
                        )));
                    }
                    let (l, c, e) = (
                        cx.number(&t[0], entry)?,
                        cx.number(&t[1], entry)?,
                        cx.number(&t[2], entry)?,
                    );
                    if !(l > 0.0 && c > 0.0 && e != 0.0 && e.is_finite()) {
                        return Err(cx.invalid(s.span, entry, format!("bad grading section ({l} {c} {e}): fractions must be > 0, expansion non-zero")));
                    }
                    raw.push((l, c, e));
                }
                _ => {
                    let e = cx.number(s, entry)?;
                    if e == 0.0 || !e.is_finite() {
                        return Err(cx.invalid(s.span, entry, format!("bad expansion ratio {e}")));
                    }
                    raw.push((1.0, 1.0, e));
                }
            }
        }
        Ok(Grading::sections(&raw))
    } else {
        let e = cx.number(tok, entry)?;
        if e == 0.0 || !e.is_finite() {
            return Err(cx.invalid(tok.span, entry, format!("bad expansion ratio {e}")));
        }
        Ok(Grading::ratio(e))
    }
}

fn read_blocks(cx: &Ctx, dict: &Dict, vertices: &[V3]) -> Result<Vec<BlockSpec>> {
    let (items, list_span) = cx.single_list(dict, "blocks")?;
    let mut blocks = Vec::new();
    let mut i = 0;
    while i < items.len() {
        let entry = format!("blocks[{}]", blocks.len());
        let start = &items[i];
        let missing = |what: &str| {
            cx.invalid(
                start.span,
                &entry,
                format!("block definition ends before {what}"),
            )
        };
        let model = cx.word(start, &entry, "a cell shape ('hex')")?;
        if model != "hex" {
            return Err(cx.unsupported(start.span, &entry, format!("block shape '{model}'")));
        }
        i += 1;
        let vt = items.get(i).ok_or_else(|| missing("its vertex list"))?;
        let vl = cx.list(vt, &entry, "8 vertex indices")?;
        if vl.len() != 8 {
            return Err(cx.invalid(
                vt.span,
                &entry,
                format!("a hex block needs 8 vertex indices, found {}", vl.len()),
            ));
        }
        let mut v = [0usize; 8];
        for (k, t) in vl.iter().enumerate() {
            v[k] = cx.vertex(t, &entry, vertices.len())?;
        }
        for a in 0..8 {
            if v[a + 1..].contains(&v[a]) {
                return Err(cx.unsupported(
                    vt.span,
                    &entry,
                    format!("collapsed block (vertex {} repeated)", v[a]),
                ));
            }
        }
        i += 1;
        let mut zone = None;
        if let Some(Tok {
            token: Token::Word(w),
            ..
        }) = items.get(i)
        {
            if w != "simpleGrading" && w != "edgeGrading" {
                zone = Some(w.clone());
                i += 1;
            }
        }
        let ct = items.get(i).ok_or_else(|| missing("its cell counts"))?;
        let (counts, count_span) = match &ct.token {
            Token::List(l) => {
                if l.len() != 3 {
                    return Err(cx.invalid(
                        ct.span,
                        &entry,
                        format!("expected 3 cell counts (nx ny nz), found {}", l.len()),
                    ));
                }
                i += 1;
                (
                    [
                        cx.label(&l[0], &entry)?,
                        cx.label(&l[1], &entry)?,
                        cx.label(&l[2], &entry)?,
                    ],
                    ct.span,
                )
            }
            Token::Int(_) => {
                if i + 3 > items.len() {
                    return Err(missing("its third cell count"));
                }
                let c = [
                    cx.label(&items[i], &entry)?,
                    cx.label(&items[i + 1], &entry)?,
                    cx.label(&items[i + 2], &entry)?,
                ];
                i += 3;
                (c, ct.span)
            }
            t => {
                return Err(cx.invalid(
                    ct.span,
                    &entry,
                    format!("expected cell counts (nx ny nz), found {}", t.describe()),
                ))
            }
        };
        if counts.iter().any(|&c| c <= 0) {
            return Err(BlockMeshError::ZeroCells {
                at: cx.loc(count_span),
                entry,
                cells: counts,
            });
        }
        let cells = counts.map(|c| c as usize);
        if let Some(Tok {
            token: Token::Word(w),
            span,
        }) = items.get(i)
        {
            if w == "simpleGrading" || w == "edgeGrading" {
                i += 1;
            } else {
                return Err(cx.invalid(
                    *span,
                    &entry,
                    format!("expected simpleGrading or edgeGrading, found word '{w}'"),
                ));
            }
        }
        let gt = items.get(i).ok_or_else(|| missing("its grading"))?;
        let gl = cx.list(gt, &entry, "a grading list")?;
        let g = gl
            .iter()
            .map(|t| read_grading(cx, t, &entry))
            .collect::<Result<Vec<_>>>()?;
        let grading: [Grading; 12] = match g.len() {
            1 => std::array::from_fn(|_| g[0].clone()),
            3 => std::array::from_fn(|e| g[e / 4].clone()),
            12 => std::array::from_fn(|e| g[e].clone()),
            n => {
                return Err(cx.invalid(
                    gt.span,
                    &entry,
                    format!("expected 1, 3 or 12 expansion ratios, found {n}"),
                ));
            }
        };
        i += 1;
        check_block_orientation(cx, &entry, start.span, &v, vertices)?;
        blocks.push(BlockSpec {
            vertices: v,
            zone,
            cells,
            grading,
            span: start.span,
        });
    }
    if blocks.is_empty() {
        return Err(cx.invalid(
            list_span,
            "blocks",
            "no blocks: the mesh would have zero cells",
        ));
    }
    Ok(blocks)
}

/// blockMesh's `blockDescriptor::check`: every block face must point away
/// from the block centre.
fn check_block_orientation(
    cx: &Ctx,
    entry: &str,
    span: Span,
    v: &[usize; 8],
    vertices: &[V3],
) -> Result<()> {
    let p: Vec<V3> = v.iter().map(|&i| vertices[i]).collect();
    let centre = scale(1.0 / 8.0, p.iter().fold([0.0; 3], |s, &x| add(s, x)));
    let mut inward = Vec::new();
    for f in HEX_FACES {
        let q = f.map(|k| p[k]);
        let normal = scale(0.5, cross(sub(q[2], q[0]), sub(q[3], q[1])));
        let fc = scale(0.25, add(add(q[0], q[1]), add(q[2], q[3])));
        if mag(normal) > SMALL && dot(sub(fc, centre), normal) <= 0.0 {
            inward.push(format!("({} {} {} {})", v[f[0]], v[f[1]], v[f[2]], v[f[3]]));
        }
    }
    if inward.len() == 6 {
        return Err(cx.invalid(
            span,
            entry,
            "block is inside-out (left-handed vertex order)",
        ));
    }
    if !inward.is_empty() {
        return Err(cx.invalid(
            span,
            entry,
            format!("block has inward-pointing faces {}", inward.join(" ")),
        ));
    }
    Ok(())
}

/// A patch face: 4 vertex indices, or `(block face)` naming a block face.
fn read_face(
    cx: &Ctx,
    tok: &Tok,
    entry: &str,
    n_vertices: usize,
    blocks: &[BlockSpec],
) -> Result<[usize; 4]> {
    let l = cx.list(tok, entry, "a face")?;
    match l.len() {
        4 => {
            let mut f = [0usize; 4];
            for (k, t) in l.iter().enumerate() {
                f[k] = cx.vertex(t, entry, n_vertices)?;
            }
            Ok(f)
        }
        2 => {
            let b = cx.label(&l[0], entry)?;
            let fi = cx.label(&l[1], entry)?;
            if b < 0 || b as usize >= blocks.len() {
                return Err(cx.invalid(
                    tok.span,
                    entry,
                    format!("block index {b} out of range 0..{}", blocks.len()),
                ));
            }
            if !(0..6).contains(&fi) {
                return Err(cx.invalid(
                    tok.span,
                    entry,
                    format!("block face index {fi} out of range 0..6"),
                ));
            }
            let v = &blocks[b as usize].vertices;
            Ok(HEX_FACES[fi as usize].map(|k| v[k]))
        }
        n => Err(cx.invalid(
            tok.span,
            entry,
            format!("a patch face has 4 vertex indices (or 'block face'), found {n}"),
        )),
    }
}

fn read_faces(
    cx: &Ctx,
    tok: &Tok,
    entry: &str,
    n_vertices: usize,
    blocks: &[BlockSpec],
) -> Result<(Vec<[usize; 4]>, Vec<Span>)> {
    let l = cx.list(tok, entry, "a list of faces")?;
    let mut faces = Vec::with_capacity(l.len());
    let mut spans = Vec::with_capacity(l.len());
    for (k, t) in l.iter().enumerate() {
        faces.push(read_face(
            cx,
            t,
            &format!("{entry}[{k}]"),
            n_vertices,
            blocks,
        )?);
        spans.push(t.span);
    }
    Ok((faces, spans))
}

/// OpenFOAM v1912's polyPatch types (blockMesh refuses any other).
const POLY_PATCH_TYPES: &[&str] = &[
    "patch",
    "wall",
    "empty",
    "symmetry",
    "symmetryPlane",
    "wedge",
    "cyclic",
    "cyclicAMI",
    "cyclicACMI",
    "cyclicPeriodicAMI",
    "cyclicRepeatAMI",
    "cyclicSlip",
    "nonuniformTransformCyclic",
    "oldCyclic",
    "processor",
    "processorCyclic",
    "mappedPatch",
    "mappedWall",
    "mappedVariableThicknessWall",
    "overset",
    "regionCoupledAMI",
    "regionCoupledWall",
];

fn read_boundary(
    cx: &Ctx,
    dict: &Dict,
    n_vertices: usize,
    blocks: &[BlockSpec],
) -> Result<Vec<PatchSpec>> {
    let (items, _) = cx.single_list(dict, "boundary")?;
    let mut patches = Vec::new();
    let mut i = 0;
    while i < items.len() {
        let name_tok = &items[i];
        let name = cx.word(
            name_tok,
            &format!("boundary[{}]", patches.len()),
            "a patch name",
        )?;
        let entry = format!("boundary/{name}");
        let Some(Tok {
            token: Token::Dict(pd),
            ..
        }) = items.get(i + 1)
        else {
            return Err(cx.invalid(
                name_tok.span,
                &entry,
                "expected a patch dictionary '{ type ...; faces (...); }' after the name",
            ));
        };
        i += 2;
        let kind = match pd.tokens("type") {
            Some(t) => single_word(cx, t, &format!("{entry}/type"), pd.span)?,
            None => {
                return Err(BlockMeshError::Missing {
                    at: cx.loc(pd.span),
                    entry: format!("{entry}/type"),
                })
            }
        };
        if !POLY_PATCH_TYPES.contains(&kind.as_str()) {
            let span = pd.get("type").map_or(pd.span, |e| e.span);
            return Err(cx.invalid(
                span,
                &format!("{entry}/type"),
                format!(
                    "unknown patch type '{kind}' (OpenFOAM knows {})",
                    POLY_PATCH_TYPES.join(", ")
                ),
            ));
        }
        let faces_entry = format!("{entry}/faces");
        let (faces, face_spans) = match pd.get("faces") {
            Some(e) => match &e.value {
                Value::Tokens(t) if t.len() == 1 => {
                    read_faces(cx, &t[0], &faces_entry, n_vertices, blocks)?
                }
                _ => return Err(cx.invalid(e.span, &faces_entry, "expected one list of faces")),
            },
            None => {
                return Err(BlockMeshError::Missing {
                    at: cx.loc(pd.span),
                    entry: faces_entry,
                })
            }
        };
        let extra = pd
            .entries
            .iter()
            .filter(|e| e.key != "type" && e.key != "faces")
            .map(|e| (e.key.clone(), render_value(&e.value)))
            .collect();
        patches.push(PatchSpec {
            name,
            kind,
            faces,
            face_spans,
            extra,
            span: name_tok.span,
        });
    }
    Ok(patches)
}

fn read_old_patches(
    cx: &Ctx,
    dict: &Dict,
    n_vertices: usize,
    blocks: &[BlockSpec],
) -> Result<Vec<PatchSpec>> {
    let (items, _) = cx.single_list(dict, "patches")?;
    let mut patches = Vec::new();
    let mut i = 0;
    while i < items.len() {
        let entry0 = format!("patches[{}]", patches.len());
        let kind = cx.word(&items[i], &entry0, "a patch type")?;
        let name_tok = items.get(i + 1).ok_or_else(|| {
            cx.invalid(items[i].span, &entry0, "patch type without name and faces")
        })?;
        let name = cx.word(name_tok, &entry0, "a patch name")?;
        let entry = format!("patches/{name}");
        let ft = items
            .get(i + 2)
            .ok_or_else(|| cx.invalid(name_tok.span, &entry, "patch without a face list"))?;
        if kind == "cyclic" {
            return Err(cx.unsupported(
                items[i].span,
                &entry,
                "old-style cyclic patch (blockMesh rejects it too; use 'boundary')",
            ));
        }
        let (faces, face_spans) =
            read_faces(cx, ft, &format!("{entry}/faces"), n_vertices, blocks)?;
        patches.push(PatchSpec {
            name,
            kind,
            faces,
            face_spans,
            extra: Vec::new(),
            span: name_tok.span,
        });
        i += 3;
    }
    Ok(patches)
}

#[cfg(test)]
pub(crate) mod ast {
    //! Hand-built dictionary ASTs for tests (no parser needed).
    use crate::foam::dict::{Dict, Entry, Span, Tok, Token, Value};

    pub fn t(token: Token) -> Tok {
        Tok {
            token,
            span: Span { line: 1, col: 1 },
        }
    }
    pub fn w(s: &str) -> Tok {
        t(Token::Word(s.into()))
    }
    pub fn i(v: i64) -> Tok {
        t(Token::Int(v))
    }
    pub fn f(v: f64) -> Tok {
        t(Token::Float(v))
    }
    pub fn l(items: Vec<Tok>) -> Tok {
        t(Token::List(items))
    }
    pub fn ints(v: &[i64]) -> Tok {
        l(v.iter().map(|&x| i(x)).collect())
    }
    pub fn pt(p: [f64; 3]) -> Tok {
        l(p.iter().map(|&x| f(x)).collect())
    }
    pub fn d(entries: Vec<(&str, Value)>) -> Dict {
        Dict {
            entries: entries
                .into_iter()
                .enumerate()
                .map(|(k, (key, value))| Entry {
                    key: key.into(),
                    value,
                    span: Span {
                        line: k as u32 + 1,
                        col: 1,
                    },
                })
                .collect(),
            span: Span { line: 1, col: 1 },
        }
    }
    pub fn one(v: Tok) -> Value {
        Value::Tokens(vec![v])
    }

    /// A box [0, s]^3 split into `blocks` blocks along x, `n` cells each way per block.
    pub fn boxes(nblocks: usize, n: [i64; 3], grading: Vec<Tok>) -> Dict {
        let mut verts = Vec::new();
        for z in [0.0, 1.0] {
            for y in [0.0, 1.0] {
                for x in 0..=nblocks {
                    verts.push(pt([x as f64, y, z]));
                }
            }
        }
        let m = nblocks as i64 + 1;
        let v = |x: i64, y: i64, z: i64| x + m * (y + 2 * z);
        let mut blocks = Vec::new();
        for b in 0..nblocks as i64 {
            blocks.push(w("hex"));
            blocks.push(ints(&[
                v(b, 0, 0),
                v(b + 1, 0, 0),
                v(b + 1, 1, 0),
                v(b, 1, 0),
                v(b, 0, 1),
                v(b + 1, 0, 1),
                v(b + 1, 1, 1),
                v(b, 1, 1),
            ]));
            blocks.push(ints(&n));
            blocks.push(w("simpleGrading"));
            blocks.push(l(grading.clone()));
        }
        let last = nblocks as i64;
        let inlet = d(vec![
            ("type", one(w("patch"))),
            (
                "faces",
                one(l(vec![ints(&[
                    v(0, 0, 0),
                    v(0, 0, 1),
                    v(0, 1, 1),
                    v(0, 1, 0),
                ])])),
            ),
        ]);
        let outlet = d(vec![
            ("type", one(w("wall"))),
            (
                "faces",
                one(l(vec![ints(&[
                    v(last, 0, 0),
                    v(last, 1, 0),
                    v(last, 1, 1),
                    v(last, 0, 1),
                ])])),
            ),
        ]);
        d(vec![
            ("scale", one(f(2.0))),
            ("vertices", one(l(verts))),
            ("blocks", one(l(blocks))),
            ("edges", one(l(vec![]))),
            (
                "boundary",
                one(l(vec![
                    w("inlet"),
                    t(Token::Dict(inlet)),
                    w("outlet"),
                    t(Token::Dict(outlet)),
                ])),
            ),
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::ast::*;
    use super::*;

    #[test]
    fn reads_blocks_grading_and_boundary() {
        let g = vec![
            f(2.0),
            l(vec![
                l(vec![f(0.2), f(0.3), f(4.0)]),
                l(vec![f(0.8), f(0.7), f(1.0)]),
            ]),
            f(-2.0),
        ];
        let s = BlockMeshSpec::from_dict(&boxes(2, [3, 4, 5], g)).unwrap();
        assert_eq!(s.scale, 2.0);
        assert_eq!(s.vertices.len(), 12);
        assert_eq!(s.blocks.len(), 2);
        assert_eq!(s.blocks[1].cells, [3, 4, 5]);
        assert_eq!(s.blocks[0].grading[3], Grading::ratio(2.0));
        assert_eq!(s.blocks[0].grading[7].sections.len(), 2);
        assert!((s.blocks[0].grading[7].sections[0].cell_fraction - 0.3).abs() < 1e-15);
        assert_eq!(s.blocks[0].grading[11], Grading::ratio(0.5));
        assert_eq!(s.patches.len(), 2);
        assert_eq!(s.patches[1].kind, "wall");
        assert_eq!(
            s.default_patch,
            ("defaultFaces".to_string(), "empty".to_string())
        );
    }

    fn with_blocks(blocks: Vec<Tok>) -> Dict {
        let mut dct = boxes(1, [1, 1, 1], vec![f(1.0)]);
        for e in &mut dct.entries {
            if e.key == "blocks" {
                e.value = one(l(blocks.clone()));
            }
        }
        dct
    }

    #[test]
    fn vertex_out_of_range_is_named() {
        let dct = with_blocks(vec![
            w("hex"),
            ints(&[0, 1, 3, 2, 4, 5, 7, 99]),
            ints(&[1, 1, 1]),
            w("simpleGrading"),
            l(vec![f(1.0)]),
        ]);
        let e = BlockMeshSpec::from_dict(&dct).unwrap_err();
        assert!(
            matches!(
                e,
                BlockMeshError::VertexOutOfRange {
                    index: 99,
                    n_vertices: 8,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("blocks[0]"), "{e}");
    }

    #[test]
    fn zero_cells_is_an_error() {
        let dct = with_blocks(vec![
            w("hex"),
            ints(&[0, 1, 3, 2, 4, 5, 7, 6]),
            ints(&[4, 0, 1]),
            w("simpleGrading"),
            l(vec![f(1.0)]),
        ]);
        let e = BlockMeshSpec::from_dict(&dct).unwrap_err();
        assert!(
            matches!(
                e,
                BlockMeshError::ZeroCells {
                    cells: [4, 0, 1],
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn inside_out_block_is_an_error() {
        let dct = with_blocks(vec![
            w("hex"),
            ints(&[4, 5, 7, 6, 0, 1, 3, 2]),
            ints(&[1, 1, 1]),
            w("simpleGrading"),
            l(vec![f(1.0)]),
        ]);
        let e = BlockMeshSpec::from_dict(&dct).unwrap_err();
        assert!(e.to_string().contains("inside-out"), "{e}");
    }

    #[test]
    fn old_style_counts_and_bad_grading_count() {
        let dct = with_blocks(vec![
            w("hex"),
            ints(&[0, 1, 3, 2, 4, 5, 7, 6]),
            i(2),
            i(3),
            i(4),
            w("edgeGrading"),
            l(vec![f(1.0), f(2.0)]),
        ]);
        let e = BlockMeshSpec::from_dict(&dct).unwrap_err();
        assert!(
            e.to_string()
                .contains("1, 3 or 12 expansion ratios, found 2"),
            "{e}"
        );
        let dct = with_blocks(vec![
            w("hex"),
            ints(&[0, 1, 3, 2, 4, 5, 7, 6]),
            w("zone1"),
            i(2),
            i(3),
            i(4),
            w("simpleGrading"),
            l(vec![f(1.0)]),
        ]);
        let s = BlockMeshSpec::from_dict(&dct).unwrap();
        assert_eq!(s.blocks[0].cells, [2, 3, 4]);
        assert_eq!(s.blocks[0].zone.as_deref(), Some("zone1"));
    }

    #[test]
    fn missing_blocks_entry() {
        let mut dct = boxes(1, [1, 1, 1], vec![f(1.0)]);
        dct.entries.retain(|e| e.key != "blocks");
        let e = BlockMeshSpec::from_dict(&dct).unwrap_err();
        assert!(
            matches!(&e, BlockMeshError::Missing { entry, .. } if entry == "blocks"),
            "{e}"
        );
    }
}
