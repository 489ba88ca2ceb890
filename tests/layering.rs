//! The layering of `src/`: imports run downward only.
//!
//! cli -> harness (verify, bench, compare) -> run -> sidecar / coupling ->
//! beam / fluid -> linalg / mesh / foam. A solver never imports the driver,
//! the CLI or the harness, and the beams never import the fluid (what both
//! need, such as time functions, lives below both). This test reads every
//! `crate::NAME` path in the code of each module (comments left out) and
//! fails naming the file and line of an import that points upward.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The solver modules: none of them may import what sits above them.
const SOLVERS: &[&str] = &["beam", "fluid", "coupling", "linalg", "mesh", "foam", "sidecar"];
/// The driver, the CLI and the harness.
const ABOVE_SOLVERS: &[&str] = &["cli", "run", "verify", "bench", "compare"];

/// `(module, forbidden imports)`: each module's own rule.
fn rules() -> Vec<(&'static str, Vec<&'static str>)> {
    let mut r: Vec<(&str, Vec<&str>)> = SOLVERS.iter().map(|m| (*m, ABOVE_SOLVERS.to_vec())).collect();
    let add = |r: &mut Vec<(&str, Vec<&str>)>, m: &str, more: &[&'static str]| {
        r.iter_mut().find(|(n, _)| *n == m).unwrap().1.extend_from_slice(more);
    };
    // Beams know nothing of the fluid.
    add(&mut r, "beam", &["fluid", "sidecar", "coupling", "case"]);
    add(&mut r, "fluid", &["beam", "sidecar", "coupling", "case"]);
    // The bottom layer knows no physics.
    for m in ["linalg", "mesh", "foam"] {
        add(&mut r, m, &["beam", "fluid", "coupling", "sidecar", "case"]);
    }
    // Time functions and quadrature rules serve every solver and know none.
    for m in ["function", "quadrature"] {
        let mut forbidden = vec!["beam", "fluid", "coupling", "sidecar", "case"];
        forbidden.extend_from_slice(ABOVE_SOLVERS);
        r.push((m, forbidden));
    }
    // The run driver sits below the harness and the CLI.
    r.push(("run", vec!["cli", "verify", "bench", "compare"]));
    r.push(("case", ABOVE_SOLVERS.to_vec()));
    r.push(("output", ABOVE_SOLVERS.to_vec()));
    r.push(("report", vec!["cli", "run", "verify", "bench", "compare"]));
    // The harness is above the driver but below the CLI.
    for m in ["verify", "bench", "compare"] {
        r.push((m, vec!["cli"]));
    }
    r
}

/// The files of module `m`: `src/m.rs` or everything under `src/m/`.
fn module_files(src: &Path, m: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let file = src.join(format!("{m}.rs"));
    if file.is_file() {
        out.push(file);
    }
    let mut stack = vec![src.join(m)];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else { continue };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The top-level modules named by `crate::` paths on one line of code:
/// `crate::a::b`, and each item of `crate::{a::x, b}`.
fn crate_imports(line: &str) -> BTreeSet<String> {
    let ident = |s: &str| -> String { s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect() };
    let mut out = BTreeSet::new();
    let mut rest = line;
    while let Some(i) = rest.find("crate::") {
        let after = &rest[i + "crate::".len()..];
        if let Some(group) = after.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                let name = ident(item.trim());
                if !name.is_empty() {
                    out.insert(name);
                }
            }
        } else {
            let name = ident(after);
            if !name.is_empty() {
                out.insert(name);
            }
        }
        rest = after;
    }
    out
}

/// The code of a line: comments (`//`, including doc comments) left out.
fn code_of(line: &str) -> &str {
    match line.find("//") {
        Some(i) => &line[..i],
        None => line,
    }
}

fn violations(src: &Path) -> Vec<String> {
    let mut found = Vec::new();
    for (m, forbidden) in rules() {
        let files = module_files(src, m);
        assert!(!files.is_empty(), "module {m} has no files under {}", src.display());
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            for (k, line) in text.lines().enumerate() {
                for name in crate_imports(code_of(line)) {
                    if forbidden.contains(&name.as_str()) {
                        found.push(format!("{}:{}: module `{m}` imports `crate::{name}`: {}", f.display(), k + 1, line.trim()));
                    }
                }
            }
        }
    }
    found
}

#[test]
fn no_module_imports_a_layer_above_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let v = violations(&src);
    assert!(v.is_empty(), "imports against the layering:\n{}", v.join("\n"));
}

#[test]
fn the_scan_sees_plain_and_grouped_imports_and_skips_comments() {
    assert_eq!(crate_imports("use crate::run::scene::Scene;"), BTreeSet::from(["run".to_string()]));
    assert_eq!(
        crate_imports("use crate::{cli::Task, fluid, report::Report};"),
        BTreeSet::from(["cli".to_string(), "fluid".to_string(), "report".to_string()])
    );
    assert_eq!(
        crate_imports("let s = crate::run::run_case(&c, &o)?; crate::fluid::X"),
        BTreeSet::from(["run".to_string(), "fluid".to_string()])
    );
    assert!(crate_imports(code_of("/// see [`crate::run::run_case`]")).is_empty());
    // A planted violation is found, with its file and line.
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path();
    for m in SOLVERS.iter().chain(["function", "quadrature", "run", "case", "output", "report", "verify", "bench", "compare"].iter()) {
        std::fs::write(src.join(format!("{m}.rs")), "//! empty\n").unwrap();
    }
    std::fs::write(src.join("beam.rs"), "//! beams\nuse crate::fluid::TimeFunction;\n").unwrap();
    let v = violations(src);
    assert_eq!(v.len(), 1, "{v:?}");
    assert!(v[0].contains("beam.rs:2: module `beam` imports `crate::fluid`"), "{}", v[0]);
}
