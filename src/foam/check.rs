//! `fbi foam parse-check`: parse every OpenFOAM file under a directory.
//!
//! A file is considered when its text (decompressed if gzip) has a
//! `FoamFile { ... }` header; files in `format binary` are skipped.
//!
//! Some files are not valid dictionaries as they stand, and OpenFOAM itself
//! rejects them (checked against `foamDictionary` in tests/foam_parse_check.rs).
//! A parse error in one of these is an *expected failure*, reported with
//! its reason, never silently:
//! - OpenFOAM's negative parser tests, named `fatal-*` or `missed-*`
//!   (`IO/dictionary`); if one of these parses, that is a failure;
//! - templates that a tutorial's scripts turn into dictionaries: `*.m4`
//!   (m4 sources) and `*.template` (sed placeholders such as `1e-XXX`);
//! - files that include a file the tutorial does not ship (its `Allrun`
//!   generates or copies it): the file must parse when those includes are
//!   skipped, otherwise it is a failure.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::parser::{
    find_header, gunzip_if_needed, parse_bytes, parse_bytes_lenient, parse_header, ParseOptions,
};

/// The outcome of a parse check.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct CheckReport {
    pub parsed: usize,
    pub failed: usize,
    pub skipped: usize,
    /// Files without a `FoamFile` header: not OpenFOAM files, not checked.
    pub not_foam: usize,
    /// Files that are not dictionaries as shipped and fail as OpenFOAM does.
    pub expected_failures: usize,
    /// `file: reason` for each expected failure.
    pub expected: Vec<String>,
    /// `file:line:col: message`, sorted by file.
    pub failures: Vec<String>,
    /// Binary-format files.
    pub skipped_files: Vec<PathBuf>,
}

enum Outcome {
    NotFoam,
    Parsed,
    Failed(String),
    Skipped(PathBuf),
    ExpectedFailure(String),
}

/// Whether a file is a template (`*.m4`, `*.template`, possibly `.gz`).
pub fn is_template(path: &Path) -> bool {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let name = name.strip_suffix(".gz").unwrap_or(name);
    name.ends_with(".m4") || name.ends_with(".template")
}

/// Whether a file name marks an OpenFOAM negative parser test.
pub fn is_negative_test(path: &Path) -> bool {
    path.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.starts_with("fatal-") || n.starts_with("missed-"))
}

fn collect_files(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)?.filter_map(|e| e.ok()).collect();
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let ty = e.file_type()?;
        let p = e.path();
        if ty.is_dir() {
            collect_files(&p, out)?;
        } else if ty.is_file() || (ty.is_symlink() && p.is_file()) {
            out.push(p);
        }
    }
    Ok(())
}

fn check_one(path: &Path, opts: &ParseOptions) -> Outcome {
    let Ok(raw) = std::fs::read(path) else {
        return Outcome::Failed(format!("{}: cannot read", path.display()));
    };
    let bytes = match gunzip_if_needed(raw) {
        Ok(b) => b,
        Err(e) => return Outcome::Failed(format!("{}: cannot decompress: {e}", path.display())),
    };
    if find_header(&bytes).is_none() {
        return Outcome::NotFoam;
    }
    let binary = parse_header(&bytes, path)
        .and_then(|h| {
            h.token("format")
                .and_then(|t| t.as_word().map(|w| w == "binary"))
        })
        .unwrap_or(false);
    if binary {
        return Outcome::Skipped(path.to_path_buf());
    }
    let negative = is_negative_test(path);
    let err = match parse_bytes(&bytes, path, opts) {
        Ok(_) if negative => {
            return Outcome::Failed(format!(
                "{}: parsed, but is an invalid dictionary on purpose",
                path.display()
            ))
        }
        Ok(_) => return Outcome::Parsed,
        Err(e) => e,
    };
    let why =
        |reason: &str| Outcome::ExpectedFailure(format!("{}: {reason}: {err}", path.display()));
    if negative {
        return why("OpenFOAM negative parser test");
    }
    if is_template(path) {
        return why("template (m4/sed source, not a dictionary until its tutorial processes it)");
    }
    match parse_bytes_lenient(&bytes, path, opts) {
        Ok((_, missing)) if !missing.is_empty() => why(
            "includes a file the tutorial does not ship (parses when such includes are skipped)",
        ),
        _ => Outcome::Failed(err.to_string()),
    }
}

/// Parses every OpenFOAM file under `dir` (in parallel).
pub fn parse_check(dir: &Path, opts: &ParseOptions) -> std::io::Result<CheckReport> {
    let mut files = Vec::new();
    collect_files(dir, &mut files)?;
    let outcomes: Vec<Outcome> = files.par_iter().map(|f| check_one(f, opts)).collect();
    let mut r = CheckReport::default();
    for o in outcomes {
        match o {
            Outcome::NotFoam => r.not_foam += 1,
            Outcome::Parsed => r.parsed += 1,
            Outcome::Failed(m) => {
                r.failed += 1;
                r.failures.push(m);
            }
            Outcome::Skipped(p) => {
                r.skipped += 1;
                r.skipped_files.push(p);
            }
            Outcome::ExpectedFailure(m) => {
                r.expected_failures += 1;
                r.expected.push(m);
            }
        }
    }
    Ok(r)
}
