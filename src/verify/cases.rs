//! Case directories for the harness: copies of the repository's cases
//! (as they are, with text edits, at the paper's size, or the obstacle
//! resized) in fresh temporary directories that the caller removes, and the
//! dictionary-entry edit applied to such copies. Used by the verifications,
//! the benchmarks and the cargo tests.

use std::path::{Path, PathBuf};

use anyhow::Context;

/// Copies a case directory (files and sub-directories, not `fbi/`) to `dst`.
pub fn copy_case(src: &Path, dst: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dst)?;
    for e in std::fs::read_dir(src).with_context(|| format!("cannot read {}", src.display()))? {
        let e = e?;
        let to = dst.join(e.file_name());
        if e.file_type()?.is_dir() {
            if e.file_name() != "fbi" {
                copy_case(&e.path(), &to)?;
            }
        } else {
            std::fs::copy(e.path(), &to)?;
        }
    }
    Ok(())
}

/// The lattice case of the repository.
pub fn lattice_case() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("foam-cases/lattice")
}

/// A copy of `src` with text replacements applied to some of its files
/// (`(relative path, from, to)`), in a fresh directory under the system
/// temp dir (the caller removes it).
pub fn edited_copy(src: &Path, tag: &str, edits: &[(&str, &str, &str)]) -> anyhow::Result<PathBuf> {
    let dst = std::env::temp_dir().join(format!("fbi-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dst);
    copy_case(src, &dst)?;
    for (file, from, to) in edits {
        let p = dst.join(file);
        let text =
            std::fs::read_to_string(&p).with_context(|| format!("cannot read {}", p.display()))?;
        anyhow::ensure!(
            text.contains(from),
            "{}: no '{from}' to replace",
            p.display()
        );
        std::fs::write(&p, text.replace(from, to))?;
    }
    Ok(dst)
}

/// A copy of a case at the paper's size: the one documented change of its
/// `system/caseSize` (the only active line is commented out, the last
/// commented entry line is made active). The caller removes the copy.
pub fn paper_size_copy(src: &Path, tag: &str) -> anyhow::Result<PathBuf> {
    let file = src.join("system/caseSize");
    let text = std::fs::read_to_string(&file)
        .with_context(|| format!("cannot read {}", file.display()))?;
    let lines: Vec<&str> = text.lines().collect();
    let is_entry = |l: &str| l.contains(';');
    let active: Vec<usize> = (0..lines.len())
        .filter(|&i| is_entry(lines[i]) && !lines[i].trim_start().starts_with("//"))
        .collect();
    let paper = (0..lines.len())
        .rev()
        .find(|&i| is_entry(lines[i]) && lines[i].trim_start().starts_with("// "));
    let (&[default], Some(paper)) = (active.as_slice(), paper) else {
        anyhow::bail!(
            "{}: expected one active size line and a commented paper line",
            file.display()
        );
    };
    let (from, to) = (
        lines[default],
        lines[paper].trim_start().trim_start_matches("// "),
    );
    edited_copy(src, tag, &[("system/caseSize", from, to)])
}

/// A temporary copy of the obstacle `case` at `n` cells across (3n x n x n
/// cells, the beam's elements unchanged): its `system/caseSize` line
/// rewritten. The caller removes it. Each call gets its own directory
/// (studies may run in parallel threads of one process).
pub fn resized_copy(case: &Path, n: usize, tag: &str) -> anyhow::Result<PathBuf> {
    static COPIES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = COPIES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tag = format!("{tag}-{k}");
    let text = std::fs::read_to_string(case.join("system/caseSize"))?;
    let from = text
        .lines()
        .find(|l| l.starts_with("nx "))
        .context("obstacle caseSize: no active 'nx' line")?
        .to_string();
    let elements = from
        .split("beamElements")
        .nth(1)
        .map(|s| s.trim().trim_end_matches(';').to_string())
        .context("obstacle caseSize: no beamElements")?;
    let to = format!("nx {};  ny {n};  nz {n};  beamElements {elements};", 3 * n);
    edited_copy(case, &tag, &[("system/caseSize", &from, &to)])
}

/// Sets top-level `key value;` entries of a dictionary file: the first line
/// whose first word is the key is replaced; a missing key is an error.
pub fn set_entries(file: &Path, entries: &[(&str, String)]) -> anyhow::Result<()> {
    let text =
        std::fs::read_to_string(file).with_context(|| format!("cannot read {}", file.display()))?;
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for (key, value) in entries {
        let line = lines
            .iter_mut()
            .find(|l| l.split_whitespace().next() == Some(key))
            .with_context(|| format!("{}: no entry '{key}'", file.display()))?;
        *line = format!("{key} {value};");
    }
    std::fs::write(file, lines.join("\n") + "\n")
        .with_context(|| format!("cannot write {}", file.display()))?;
    Ok(())
}
