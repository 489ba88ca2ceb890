//! Line plots of monitor columns over time (`fbi plot CASE`): one panel per
//! column, stacked, as SVG (plotters' SVG backend, no font libraries).

use std::path::Path;

use super::MonitorTable;

/// One panel: a title, the y label, and (x, y) points.
pub struct Panel {
    pub title: String,
    pub y_label: String,
    pub points: Vec<(f64, f64)>,
}

/// The panels of `columns` of a monitor over its `time` column, with the
/// units of `monitor.units.json` ([`super::csv::column_meta`]). Non-finite
/// values are left out of a panel.
pub fn monitor_panels(table: &MonitorTable, columns: &[String]) -> Result<Vec<Panel>, String> {
    let t = table
        .column("time")
        .ok_or("the monitor has no 'time' column")?;
    columns
        .iter()
        .map(|c| {
            let v = table.column(c).ok_or_else(|| {
                format!(
                    "no column '{c}'; the monitor has: {}",
                    table.names.join(", ")
                )
            })?;
            let (unit, _) = super::csv::column_meta(c);
            Ok(Panel {
                title: c.clone(),
                y_label: if unit.is_empty() {
                    c.clone()
                } else {
                    format!("{c} ({unit})")
                },
                points: t
                    .iter()
                    .zip(&v)
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .map(|(a, b)| (*a, *b))
                    .collect(),
            })
        })
        .collect()
}

/// Writes the panels, stacked, to an SVG file.
pub fn write_svg(path: &Path, panels: &[Panel], x_label: &str) -> Result<(), String> {
    use plotters::prelude::*;
    let e = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let root = SVGBackend::new(path, (900, 260 * panels.len().max(1) as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    for (area, p) in root
        .split_evenly((panels.len().max(1), 1))
        .iter()
        .zip(panels)
    {
        let (x0, x1) = range(p.points.iter().map(|q| q.0));
        let (y0, y1) = range(p.points.iter().map(|q| q.1));
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(34)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(&p.y_label)
            .draw()
            .map_err(|x| e(&x))?;
        chart
            .draw_series(LineSeries::new(p.points.iter().copied(), &BLUE))
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))
}

/// A plotting range around the values, never empty.
fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}
