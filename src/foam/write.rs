//! Writing dictionaries in OpenFOAM's layout: banner, `FoamFile` header,
//! entries with keywords padded to column 16, sub-dictionaries in braces,
//! long lists one element per line (with a count where OpenFOAM's reader
//! expects one: after `List<T>` and in list files).
//!
//! Invariant: `parse(write(x)) == x` up to spans, for every AST the parser
//! can produce (floats keep a '.' or exponent so they re-read as floats).

use std::fmt::Write as _;
use std::path::Path;

use super::dict::{Dict, FoamFile, NumList, NumShape, Tok, Token, Value};
use super::error::FoamError;

const BANNER: &str = r"/*--------------------------------*- C++ -*----------------------------------*\
  =========                 |
  \\      /  F ield         | OpenFOAM: The Open Source CFD Toolbox
   \\    /   O peration     | Version:  v1912
    \\  /    A nd           | Written by fbi (fluid-beam interaction)
     \\/     M anipulation  |
\*---------------------------------------------------------------------------*/
";
const SEPARATOR: &str =
    "// * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * //\n";
const FOOTER: &str =
    "// ************************************************************************* //\n";

/// Lists longer than this (or holding lists/dicts) go one element per line.
const SHORT_LIST: usize = 10;

/// A `FoamFile` header dictionary (`version 2.0; format ascii; class ...;
/// location "..."; object ...;`).
pub fn header(class: &str, object: &str, location: Option<&str>) -> Dict {
    let mut h = Dict::default();
    h.push("version", Value::tokens([Token::Float(2.0)]));
    h.push("format", Value::word("ascii"));
    h.push("class", Value::word(class));
    if let Some(loc) = location {
        h.push("location", Value::tokens([Token::Str(loc.to_string())]));
    }
    h.push("object", Value::word(object));
    h
}

/// The whole text of a file: banner, header, body or list data, footer.
pub fn write_foam_file(f: &FoamFile) -> String {
    let mut out = String::with_capacity(4096);
    out.push_str(BANNER);
    if let Some(h) = &f.header {
        out.push_str("FoamFile\n{\n");
        write_entries(h, 1, &mut out, false);
        out.push_str("}\n");
    }
    out.push_str(SEPARATOR);
    out.push('\n');
    match &f.data {
        Some(data) => {
            write_data(data, &mut out);
            out.push_str("\n\n");
        }
        None => {
            write_entries(&f.body, 0, &mut out, true);
            out.push('\n');
        }
    }
    out.push_str(FOOTER);
    out
}

/// Writes a file (creating parent directories), replacing it atomically.
pub fn write_file(path: impl AsRef<Path>, f: &FoamFile) -> Result<(), FoamError> {
    let path = path.as_ref();
    let io = |source| FoamError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let tmp = path.with_extension("fbi-tmp");
    std::fs::write(&tmp, write_foam_file(f)).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// The entries of a dictionary as text (no braces), at an indent level.
pub fn write_dict(d: &Dict) -> String {
    let mut out = String::new();
    write_entries(d, 0, &mut out, false);
    out
}

fn indent(out: &mut String, level: usize) {
    for _ in 0..level {
        out.push_str("    ");
    }
}

fn write_entries(d: &Dict, level: usize, out: &mut String, spaced: bool) {
    for (i, e) in d.entries.iter().enumerate() {
        if spaced && i > 0 {
            out.push('\n');
        }
        match &e.value {
            Value::Dict(sub) => {
                if !spaced && i > 0 && level == 0 {
                    out.push('\n');
                }
                indent(out, level);
                write_key(&e.key, out);
                out.push('\n');
                write_braced(sub, level, out);
            }
            Value::Tokens(toks) => {
                indent(out, level);
                write_key(&e.key, out);
                if !toks.is_empty() {
                    let pad = 16usize.saturating_sub(e.key.chars().count()).max(1);
                    out.extend(std::iter::repeat_n(' ', pad));
                    write_tokens(toks, level, out);
                }
                out.push_str(";\n");
            }
        }
    }
}

/// A key as written: pattern keys (quoted) get inner quotes escaped again.
fn write_key(key: &str, out: &mut String) {
    match super::dict::pattern_of(key) {
        Some(inner) => write_string(inner, out),
        None => out.push_str(key),
    }
}

fn write_string(s: &str, out: &mut String) {
    out.push('"');
    for c in s.chars() {
        // The lexer reads a backslash-escaped quote or newline as the bare
        // character.
        if c == '"' || c == '\n' {
            out.push('\\');
        }
        out.push(c);
    }
    out.push('"');
}

fn write_braced(d: &Dict, level: usize, out: &mut String) {
    indent(out, level);
    out.push_str("{\n");
    write_entries(d, level + 1, out, false);
    indent(out, level);
    out.push_str("}\n");
}

fn write_tokens(toks: &[Tok], level: usize, out: &mut String) {
    let mut after_list_word = false;
    for (i, t) in toks.iter().enumerate() {
        if i > 0 && !out.ends_with('\n') {
            out.push(' ');
        }
        write_token(
            &t.token,
            level,
            out,
            if after_list_word {
                Count::Lead
            } else if i > 0 && matches!(toks[i - 1].token, Token::Int(_)) {
                // An integer before a bare `(` would read back as its count.
                Count::Inline
            } else {
                Count::No
            },
        );
        after_list_word = matches!(&t.token, Token::Word(w) if super::dict::is_list_word(w));
    }
}

/// List data of a list file: counts before lists, one element per line.
fn write_data(toks: &[Tok], out: &mut String) {
    for (i, t) in toks.iter().enumerate() {
        if i > 0 {
            out.push('\n');
        }
        write_token(
            &t.token,
            0,
            out,
            if i == 0 { Count::Lead } else { Count::Inline },
        );
    }
}

fn is_simple(t: &Token) -> bool {
    matches!(
        t,
        Token::Word(_)
            | Token::Str(_)
            | Token::Int(_)
            | Token::Float(_)
            | Token::Var(_)
            | Token::Punct(_)
    )
}

fn write_float(x: f64, out: &mut String) {
    if x.is_nan() {
        out.push_str("nan");
    } else if x.is_infinite() {
        // The reader takes an overflowing literal as infinite and the word
        // `inf` as a word: write the literal so it reads back as a number.
        out.push_str(if x > 0.0 { "1e999" } else { "-1e999" });
    } else {
        let _ = write!(out, "{x:?}");
    }
}

/// A number in numeric list data: integral values without ".0".
fn write_num(x: f64, out: &mut String) {
    if x.fract() == 0.0 && x.abs() < 1e15 {
        let _ = write!(out, "{}", x as i64);
    } else {
        write_float(x, out);
    }
}

/// Whether a list gets its count written, and how: OpenFOAM's reader takes
/// `N` on its own line before `(` only as the first token of list data or
/// after a `List<T>` word; elsewhere the count must touch the `(`.
#[derive(Clone, Copy, PartialEq)]
enum Count {
    No,
    Lead,
    Inline,
}

impl Count {
    fn inner(self) -> Count {
        if self == Count::No {
            Count::No
        } else {
            Count::Inline
        }
    }
}

fn write_token(t: &Token, level: usize, out: &mut String, counted: Count) {
    match t {
        Token::Word(w) => out.push_str(w),
        Token::Str(s) => write_string(s, out),
        Token::Int(i) => {
            let _ = write!(out, "{i}");
        }
        Token::Float(x) => write_float(*x, out),
        Token::List(l) => write_list(l, level, out, counted),
        Token::Bracket(l) => {
            out.push('[');
            write_tokens(l, level, out);
            out.push(']');
        }
        Token::Dict(d) => {
            out.push('\n');
            write_braced(d, level, out);
            indent(out, level);
        }
        Token::Var(v) => {
            let plain = !v.is_empty()
                && v.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_.:/".contains(c));
            out.push('$');
            if plain {
                out.push_str(v);
            } else {
                let _ = write!(out, "{{{v}}}");
            }
        }
        Token::Directive(d) => {
            out.push('#');
            out.push_str(d);
        }
        // `#eval{ ... }` keeps its brace-balanced text, which may hold `#}`
        // and so cannot be written as `#{...#}`; the string form reads back
        // to the same text.
        Token::Verbatim(v) if v.contains("#}") => write_string(v, out),
        Token::Verbatim(v) => {
            out.push_str("#{");
            out.push_str(v);
            out.push_str("#}");
        }
        Token::Punct(c) => out.push(*c),
        Token::Numeric(n) => write_numeric(n, out, counted),
    }
}

fn write_list(l: &[Tok], level: usize, out: &mut String, counted: Count) {
    let short = l.len() <= SHORT_LIST && l.iter().all(|t| is_simple(&t.token));
    if short {
        if counted != Count::No {
            let _ = write!(out, "{}", list_count(l));
        }
        out.push('(');
        write_tokens(l, level, out);
        // A word may hold parentheses; one left open would swallow the `)`.
        if matches!(l.last().map(|t| &t.token), Some(Token::Word(w)) if leaves_paren_open(w)) {
            out.push(' ');
        }
        out.push(')');
        return;
    }
    match counted {
        Count::Lead => {
            let _ = write!(out, "\n{}\n", list_count(l));
            indent(out, level);
        }
        Count::Inline => {
            let _ = write!(out, "{}", list_count(l));
        }
        Count::No => {
            out.push('\n');
            indent(out, level);
        }
    }
    out.push_str("(\n");
    let counted = counted.inner();
    let mut i = 0;
    while i < l.len() {
        indent(out, level + 1);
        // A `name { ... }` pair stays together.
        if matches!(l[i].token, Token::Word(_) | Token::Str(_))
            && matches!(l.get(i + 1).map(|t| &t.token), Some(Token::Dict(_)))
        {
            write_token(&l[i].token, level + 1, out, counted);
            write_token(&l[i + 1].token, level + 1, out, counted);
            i += 2;
            if out.ends_with("    ") {
                let n = out.trim_end_matches(' ').len();
                out.truncate(n);
            }
            continue;
        }
        write_token(&l[i].token, level + 1, out, counted);
        out.push('\n');
        i += 1;
    }
    indent(out, level);
    out.push(')');
}

/// Whether the lexer, reading `w`, would still be inside a parenthesis at
/// its end (words balance parentheses: `div((phi,U))`, but also `<(`).
fn leaves_paren_open(w: &str) -> bool {
    let mut depth = 0usize;
    for c in w.bytes() {
        match c {
            b'(' => depth += 1,
            b')' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    depth > 0
}

fn list_count(l: &[Tok]) -> usize {
    let pairs = l
        .windows(2)
        .filter(|w| {
            matches!(w[0].token, Token::Word(_) | Token::Str(_))
                && matches!(w[1].token, Token::Dict(_))
        })
        .count();
    l.len() - pairs
}

fn write_numeric(n: &NumList, out: &mut String, counted: Count) {
    let len = n.len();
    let long = len > SHORT_LIST;
    match (counted, long) {
        (Count::Lead, true) => {
            let _ = write!(out, "\n{len}\n");
        }
        (Count::No, true) => out.push('\n'),
        (Count::No, false) => {}
        _ => {
            let _ = write!(out, "{len}");
        }
    }
    out.reserve(n.values.len() * 12);
    // A float list whose values are all integral keeps its ".0"s, or it
    // would read back as an integer list.
    let num: fn(f64, &mut String) = if !n.integer && n.values.iter().all(|x| x.fract() == 0.0) {
        write_float
    } else {
        write_num
    };
    out.push('(');
    if long {
        out.push('\n');
    }
    for (i, e) in n.elements().enumerate() {
        if i > 0 && !long {
            out.push(' ');
        }
        match &n.shape {
            NumShape::Flat => num(e[0], out),
            shape => {
                if let NumShape::Ragged(_) = shape {
                    let _ = write!(out, "{}", e.len());
                }
                out.push('(');
                for (k, &x) in e.iter().enumerate() {
                    if k > 0 {
                        out.push(' ');
                    }
                    num(x, out);
                }
                out.push(')');
            }
        }
        if long {
            out.push('\n');
        }
    }
    out.push(')');
}

/// Writes a value back in dictionary syntax on one line: the pass-through
/// entries of a patch (blockMeshDict `boundary`, polyMesh `boundary`) that
/// fbi keeps as text and writes back unchanged.
pub(crate) fn render_value(v: &Value) -> String {
    match v {
        Value::Tokens(t) => render_tokens(t),
        Value::Dict(d) => render_dict(d),
    }
}

fn render_dict(d: &Dict) -> String {
    let mut s = String::from("{ ");
    for e in &d.entries {
        s.push_str(&e.key);
        match &e.value {
            Value::Tokens(t) => {
                s.push(' ');
                s.push_str(&render_tokens(t));
                s.push_str("; ");
            }
            Value::Dict(d) => {
                s.push(' ');
                s.push_str(&render_dict(d));
                s.push(' ');
            }
        }
    }
    s.push('}');
    s
}

fn render_tokens(t: &[Tok]) -> String {
    t.iter()
        .map(|t| render_token(&t.token))
        .collect::<Vec<_>>()
        .join(" ")
}

fn render_token(t: &Token) -> String {
    match t {
        Token::Word(w) => w.clone(),
        Token::Str(s) => format!("\"{s}\""),
        Token::Int(i) => i.to_string(),
        Token::Float(x) => format!("{x:?}"),
        Token::List(l) => format!("({})", render_tokens(l)),
        Token::Bracket(l) => format!("[{}]", render_tokens(l)),
        Token::Dict(d) => render_dict(d),
        Token::Var(v) => format!("${v}"),
        Token::Directive(d) => format!("#{d}"),
        Token::Verbatim(v) => format!("#{{{v}#}}"),
        Token::Punct(c) => c.to_string(),
        Token::Numeric(n) => {
            let width = match &n.shape {
                NumShape::Tuples(w) => *w,
                _ => 1,
            };
            let num = |x: f64| {
                if n.integer {
                    (x as i64).to_string()
                } else {
                    format!("{x:?}")
                }
            };
            let items: Vec<String> = n
                .elements()
                .map(|e| {
                    let inner: Vec<String> = e.iter().map(|&x| num(x)).collect();
                    match (&n.shape, width) {
                        (NumShape::Flat, _) => inner.join(" "),
                        (NumShape::Ragged(_), _) => format!("{}({})", e.len(), inner.join(" ")),
                        _ => format!("({})", inner.join(" ")),
                    }
                })
                .collect();
            format!("({})", items.join(" "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::foam::parse_str;

    fn strip_spans(d: &mut Dict) {
        d.span = Default::default();
        for e in &mut d.entries {
            e.span = Default::default();
            match &mut e.value {
                Value::Dict(s) => strip_spans(s),
                Value::Tokens(t) => strip_tok_spans(t),
            }
        }
    }

    fn strip_tok_spans(t: &mut [Tok]) {
        for t in t {
            t.span = Default::default();
            match &mut t.token {
                Token::List(l) | Token::Bracket(l) => strip_tok_spans(l),
                Token::Dict(d) => strip_spans(d),
                _ => {}
            }
        }
    }

    #[test]
    fn round_trip_of_a_mixed_dictionary() {
        let src = r#"
FoamFile { version 2.0; format ascii; class dictionary; object test; }
a 1; b 1.0; c 1e-05; s "quoted \"x\""; w word;
dims [0 1 -1 0 0 0 0];
v (1 2.5 3);
long (0 1 2 3 4 5 6 7 8 9 10 11);
nested ((0 0 0) (1 0 0));
"(U|k).*" { solver PCG; relTol 0; }
field nonuniform List<vector> 2((0 0 0) (1 2 3));
faces List<face> 2(4(0 1 2 3) 3(4 5 6));
patches ( inlet { type patch; } outlet { type patch; } );
sub { deeper { x 1; } y (a b); }
empty ();
"#;
        let mut a = parse_str(src, "a").unwrap();
        let text = write_foam_file(&a);
        let mut b = parse_str(&text, "b").unwrap_or_else(|e| panic!("{e}\n{text}"));
        strip_spans(&mut a.body);
        strip_spans(&mut b.body);
        assert_eq!(a.body, b.body, "{text}");
        assert_eq!(a.header_word("object").as_deref(), Some("test"));
        assert!(text.contains("a               1;\n"), "{text}");
    }

    #[test]
    fn values_render_on_one_line() {
        let f = parse_str(
            "p { type cyclic; neighbourPatch \"q\"; rotationAxis (0 0 1); angle 1.5; sub { n 2; } }",
            "p",
        )
        .unwrap();
        let Value::Dict(p) = &f.body.entries[0].value else {
            panic!("{:?}", f.body)
        };
        let rendered: Vec<String> = p.entries.iter().map(|e| render_value(&e.value)).collect();
        assert_eq!(
            rendered,
            ["cyclic", "\"q\"", "(0 0 1)", "1.5", "{ n 2; }"],
            "{p:?}"
        );
    }

    #[test]
    fn list_files_round_trip_with_counts() {
        let src = "FoamFile { version 2.0; format ascii; class vectorField; object points; }\n3\n(\n(0 0 0)\n(1 0 0)\n(1 1 0.5)\n)\n";
        let a = parse_str(src, "points").unwrap();
        let text = write_foam_file(&a);
        let b = parse_str(&text, "points").unwrap();
        assert_eq!(
            a.data.as_ref().map(|d| d[0].token.clone()),
            b.data.as_ref().map(|d| d[0].token.clone())
        );
        let big = NumList::vectors(&vec![[0.5, 1.0, -2.0]; 20]);
        let f = FoamFile {
            data: Some(vec![Tok::new(Token::Numeric(big.clone()))]),
            header: Some(header("vectorField", "points", Some("constant/polyMesh"))),
            ..Default::default()
        };
        let text = write_foam_file(&f);
        assert!(text.contains("\n20\n(\n(0.5 1 -2)\n"), "{text}");
        let back = parse_str(&text, "points").unwrap();
        assert_eq!(
            back.data.unwrap()[0].token.to_vec3s().unwrap(),
            vec![[0.5, 1.0, -2.0]; 20]
        );
    }
}
