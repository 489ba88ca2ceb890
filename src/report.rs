//! The JSON contract of `fbi verify NAME --json` and `fbi bench NAME --json`.
//!
//! Every verification and benchmark produces one [`Report`]: a name, an
//! overall verdict, a list of [`Check`]s (each a measured value against a
//! limit) and free-form detail (meshes, errors, rates, wall times, memory).
//! With `--json` the CLI prints exactly one JSON object as the last line of
//! stdout; otherwise a human-readable table.
//!
//! Benchmarks that measure rows of figures (one row per mesh, solver,
//! path) keep them in a [`Table`]: the same rows go to the report (as
//! column/row arrays), to a CSV file and to the human-readable output.
//!
//! A study (rates, fronts, penalty convergence, sweeps) adds its figures
//! with [`Report::plot`]; the one place that prints the JSON (the CLI's
//! task runner) writes them with [`Report::write_plots`]: each figure as
//! SVG and PNG, and the report's JSON as `NAME.json` beside them.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::output::plot::{Figure, PlotError};

/// How a measured value is compared against its limit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Cmp {
    /// value <= limit (errors, times, memory)
    AtMost,
    /// value >= limit (convergence rates)
    AtLeast,
}

/// A named verification or benchmark: what `fbi verify NAME` /
/// `fbi bench NAME` runs (the registries are [`crate::verify::tasks`] and
/// [`crate::bench::tasks`]).
pub struct Task {
    pub name: &'static str,
    pub about: &'static str,
    pub run: fn() -> anyhow::Result<Report>,
}

/// One measured quantity against its acceptance limit.
#[derive(Clone, Debug, Serialize)]
pub struct Check {
    pub what: String,
    pub value: f64,
    pub limit: f64,
    pub cmp: Cmp,
    pub ok: bool,
}

impl Check {
    /// A check that passes when `value <= limit`. NaN never passes.
    pub fn at_most(what: impl Into<String>, value: f64, limit: f64) -> Self {
        Check {
            what: what.into(),
            value,
            limit,
            cmp: Cmp::AtMost,
            ok: value <= limit,
        }
    }
    /// A check that passes when `value >= limit`. NaN never passes.
    pub fn at_least(what: impl Into<String>, value: f64, limit: f64) -> Self {
        Check {
            what: what.into(),
            value,
            limit,
            cmp: Cmp::AtLeast,
            ok: value >= limit,
        }
    }
}

/// The outcome of one `fbi verify` or `fbi bench` run.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub name: String,
    pub passed: bool,
    pub checks: Vec<Check>,
    /// Whatever detail helps a reader: meshes, errors, rates, timings.
    pub detail: serde_json::Value,
    /// Tables of measured rows (absent from the JSON when there are none).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub tables: Vec<Table>,
    /// Figures, written by [`Report::write_plots`] (in the JSON: their
    /// paths; absent when there are none).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub plots: Vec<Plot>,
}

/// A figure of a report and where it goes: `svg`, and the PNG beside it.
#[derive(Clone, Debug)]
pub struct Plot {
    pub svg: PathBuf,
    pub figure: Figure,
}

impl Plot {
    pub fn png(&self) -> PathBuf {
        self.svg.with_extension("png")
    }
}

impl Serialize for Plot {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(2))?;
        m.serialize_entry("svg", &self.svg.display().to_string())?;
        m.serialize_entry("png", &self.png().display().to_string())?;
        m.end()
    }
}

impl Report {
    pub fn new(name: impl Into<String>) -> Self {
        Report {
            name: name.into(),
            passed: true,
            checks: Vec::new(),
            detail: serde_json::json!({}),
            tables: Vec::new(),
            plots: Vec::new(),
        }
    }

    /// Adds a figure to be written to `svg` (and `svg` as `.png`) by
    /// [`Report::write_plots`].
    pub fn plot(&mut self, svg: &Path, figure: Figure) -> &mut Self {
        self.plots.push(Plot {
            svg: svg.to_path_buf(),
            figure,
        });
        self
    }

    /// Writes every figure as SVG and PNG and, into each directory that
    /// received one, the report's JSON as `NAME.json`; returns the paths
    /// written. A report without figures writes nothing.
    pub fn write_plots(&self) -> Result<Vec<PathBuf>, PlotError> {
        let mut written = Vec::new();
        let mut dirs: Vec<&Path> = Vec::new();
        for p in &self.plots {
            let dir = p.svg.parent().unwrap_or(Path::new("."));
            if !dir.as_os_str().is_empty() {
                std::fs::create_dir_all(dir).map_err(|source| crate::output::OutputError::Io {
                    path: dir.to_path_buf(),
                    source,
                })?;
            }
            written.extend(p.figure.write(&p.svg)?);
            if !dirs.contains(&dir) {
                dirs.push(dir);
            }
        }
        for d in dirs {
            let json = d.join(format!("{}.json", self.name));
            crate::output::write_atomic(&json, (self.to_json_line() + "\n").as_bytes())?;
            written.push(json);
        }
        Ok(written)
    }

    /// Adds a check; the report passes only while every check passes.
    pub fn check(&mut self, c: Check) -> &mut Self {
        self.passed &= c.ok;
        self.checks.push(c);
        self
    }

    /// Sets one key of the detail object.
    pub fn detail(&mut self, key: &str, value: impl Serialize) -> &mut Self {
        if let serde_json::Value::Object(map) = &mut self.detail {
            map.insert(
                key.to_string(),
                serde_json::to_value(value).unwrap_or(serde_json::Value::Null),
            );
        }
        self
    }

    /// Adds a table (printed under the checks, serialised under `tables`).
    pub fn table(&mut self, t: Table) -> &mut Self {
        self.tables.push(t);
        self
    }

    /// The single-line JSON form printed last on stdout under `--json`.
    pub fn to_json_line(&self) -> String {
        // NaN/inf are not JSON: serialise them as null rather than failing.
        serde_json::to_string(self).unwrap_or_else(|e| {
            format!(
                "{{\"name\":\"{}\",\"passed\":false,\"error\":\"{e}\"}}",
                self.name
            )
        })
    }

    /// A human-readable table.
    pub fn to_table(&self) -> String {
        let mut s = format!(
            "{}: {}\n",
            self.name,
            if self.passed { "PASSED" } else { "FAILED" }
        );
        let w = self
            .checks
            .iter()
            .map(|c| c.what.len())
            .max()
            .unwrap_or(4)
            .max(4);
        for c in &self.checks {
            let op = match c.cmp {
                Cmp::AtMost => "<=",
                Cmp::AtLeast => ">=",
            };
            s += &format!(
                "  [{}] {:w$}  {:>12.5e} {op} {:<12.5e}\n",
                if c.ok { " ok " } else { "FAIL" },
                c.what,
                c.value,
                c.limit,
                w = w
            );
        }
        for t in &self.tables {
            s.push('\n');
            s += &t.to_text();
        }
        s
    }
}

/// One cell of a [`Table`].
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Cell {
    Int(i64),
    Float(f64),
    Text(String),
    /// Not measured (an empty CSV field, `-` in text, null in JSON).
    Empty,
}

impl From<f64> for Cell {
    fn from(v: f64) -> Self {
        Cell::Float(v)
    }
}
impl From<usize> for Cell {
    fn from(v: usize) -> Self {
        Cell::Int(i64::try_from(v).unwrap_or(i64::MAX))
    }
}
impl From<u64> for Cell {
    fn from(v: u64) -> Self {
        Cell::Int(i64::try_from(v).unwrap_or(i64::MAX))
    }
}
impl From<&str> for Cell {
    fn from(v: &str) -> Self {
        Cell::Text(v.to_string())
    }
}
impl From<String> for Cell {
    fn from(v: String) -> Self {
        Cell::Text(v)
    }
}
impl<T: Into<Cell>> From<Option<T>> for Cell {
    fn from(v: Option<T>) -> Self {
        v.map_or(Cell::Empty, Into::into)
    }
}

impl Cell {
    /// CSV form: floats in full precision (`{:e}`), text quoted when needed.
    fn csv(&self) -> String {
        match self {
            Cell::Int(i) => i.to_string(),
            Cell::Float(v) if v.is_finite() => format!("{v:e}"),
            Cell::Float(v) => v.to_string(),
            Cell::Text(t) if t.contains([',', '"', '\n']) => {
                format!("\"{}\"", t.replace('"', "\"\""))
            }
            Cell::Text(t) => t.clone(),
            Cell::Empty => String::new(),
        }
    }

    /// Text form: floats to 4 significant digits.
    fn text(&self) -> String {
        match self {
            Cell::Int(i) => i.to_string(),
            Cell::Float(v) if *v != 0.0 && v.is_finite() && (v.abs() >= 1e5 || v.abs() < 1e-3) => {
                format!("{v:.3e}")
            }
            Cell::Float(v) if v.is_finite() => {
                let digits = (3 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
                format!("{v:.digits$}")
            }
            Cell::Float(v) => v.to_string(),
            Cell::Text(t) => t.clone(),
            Cell::Empty => "-".into(),
        }
    }
}

/// A bench table: named columns and rows of cells, written as CSV, as
/// aligned text and (in a report) as JSON arrays. Invariant: every row has
/// one cell per column.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Table {
    pub name: String,
    pub columns: Vec<String>,
    pub rows: Vec<Vec<Cell>>,
    /// Lines printed under the text table (what was not run, and why).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

/// A row whose length does not match the table's columns.
#[derive(Debug, thiserror::Error)]
#[error("table {table}: row {row} has {got} cells for {expected} columns")]
pub struct RowLengthError {
    pub table: String,
    pub row: usize,
    pub got: usize,
    pub expected: usize,
}

impl Table {
    pub fn new(name: impl Into<String>, columns: &[&str]) -> Self {
        Table {
            name: name.into(),
            columns: columns.iter().map(|c| c.to_string()).collect(),
            ..Default::default()
        }
    }

    /// Appends a row; refused when it does not have one cell per column.
    pub fn push(&mut self, row: Vec<Cell>) -> Result<&mut Self, RowLengthError> {
        if row.len() != self.columns.len() {
            return Err(RowLengthError {
                table: self.name.clone(),
                row: self.rows.len(),
                got: row.len(),
                expected: self.columns.len(),
            });
        }
        self.rows.push(row);
        Ok(self)
    }

    /// Adds a note line (text output only).
    pub fn note(&mut self, text: impl Into<String>) -> &mut Self {
        self.notes.push(text.into());
        self
    }

    /// Header line plus one line per row.
    pub fn to_csv(&self) -> String {
        let head: Vec<String> = self
            .columns
            .iter()
            .map(|c| Cell::Text(c.clone()).csv())
            .collect();
        let mut s = head.join(",") + "\n";
        for r in &self.rows {
            s += &r.iter().map(Cell::csv).collect::<Vec<_>>().join(",");
            s.push('\n');
        }
        s
    }

    /// Aligned columns (numbers right-aligned), the name above, notes below.
    pub fn to_text(&self) -> String {
        let cells: Vec<Vec<String>> = self
            .rows
            .iter()
            .map(|r| r.iter().map(Cell::text).collect())
            .collect();
        let w: Vec<usize> = (0..self.columns.len())
            .map(|j| {
                cells
                    .iter()
                    .map(|r| r[j].len())
                    .chain([self.columns[j].len()])
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        let mut s = format!("{}:\n", self.name);
        // Text columns (by their first row) left-aligned, numbers right.
        let left: Vec<bool> = (0..self.columns.len())
            .map(|j| {
                self.rows
                    .first()
                    .is_none_or(|r| matches!(r[j], Cell::Text(_)))
            })
            .collect();
        let line = |s: &mut String, r: &[String]| {
            let parts: Vec<String> = r
                .iter()
                .enumerate()
                .map(|(j, c)| {
                    if left[j] {
                        format!("{c:<w$}", w = w[j])
                    } else {
                        format!("{c:>w$}", w = w[j])
                    }
                })
                .collect();
            *s += &format!("  {}\n", parts.join("  ").trim_end());
        };
        line(&mut s, &self.columns);
        for r in &cells {
            line(&mut s, r);
        }
        for n in &self.notes {
            s += &format!("  note: {n}\n");
        }
        s
    }

    /// Writes [`Table::to_csv`] to `path` (atomically: a reader never sees
    /// half a file).
    pub fn write_csv(&self, path: &std::path::Path) -> Result<(), crate::output::OutputError> {
        crate::output::write_atomic(path, self.to_csv().as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_fails_both_directions() {
        assert!(!Check::at_most("x", f64::NAN, 1.0).ok);
        assert!(!Check::at_least("x", f64::NAN, 1.0).ok);
    }

    #[test]
    fn one_failed_check_fails_report() {
        let mut r = Report::new("t");
        r.check(Check::at_most("a", 0.5, 1.0))
            .check(Check::at_least("b", 0.5, 1.0));
        assert!(!r.passed);
        let v: serde_json::Value = serde_json::from_str(&r.to_json_line()).unwrap();
        assert_eq!(v["checks"].as_array().unwrap().len(), 2);
        assert_eq!(v["passed"], false);
        assert!(v.get("tables").is_none());
    }

    #[test]
    fn table_rows_go_to_csv_text_and_json_alike() {
        let mut t = Table::new("t", &["n", "error", "what"]);
        t.push(vec![4usize.into(), 0.25.into(), "a, b".into()])
            .unwrap();
        t.push(vec![8usize.into(), None::<f64>.into(), "c".into()])
            .unwrap();
        let e = t.push(vec![1usize.into()]).unwrap_err();
        assert_eq!((e.row, e.got, e.expected), (2, 1, 3));
        assert_eq!(t.to_csv(), "n,error,what\n4,2.5e-1,\"a, b\"\n8,,c\n");
        let text = t.to_text();
        assert_eq!(
            text,
            "t:\n  n   error  what\n  4  0.2500  a, b\n  8       -  c\n"
        );
        let mut r = Report::new("r");
        r.table(t);
        let v: serde_json::Value = serde_json::from_str(&r.to_json_line()).unwrap();
        assert_eq!(v["tables"][0]["rows"][1], serde_json::json!([8, null, "c"]));
        assert!(r.to_table().contains("t:\n"));
    }
}
