//! fbi's plots: panels of (x, y) series (linear or log-log, lines, dashes,
//! points, a legend) and bar panels, stacked or in a grid, written as SVG
//! and as PNG. Every plot of fbi goes through [`Figure`]: `fbi plot`
//! (monitors over time, the run's profile), `fbi compare`, and the studies
//! of `fbi verify`/`fbi bench` (their figures ride on the
//! [`Report`](crate::report::Report) and are written beside its JSON).
//!
//! The SVG comes from plotters' SVG backend, which writes text as `<text>`
//! elements and needs no font. The PNG is that same SVG rendered by resvg,
//! with DejaVu Sans (`fonts/DejaVuSans.ttf`, Bitstream Vera licence,
//! `fonts/DejaVuSans.LICENSE`) compiled into the binary: nothing is read
//! from the user's machine at run time, the two files cannot disagree, and
//! the SVG stays what plotters writes without a font feature (plotters'
//! bitmap backend would need its `ttf`/`ab_glyph` feature, which changes
//! how the SVG's text is laid out too).

use std::path::{Path, PathBuf};

use super::MonitorTable;

/// A colour of a series.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Colour(pub u8, pub u8, pub u8);

impl Colour {
    pub const BLUE: Colour = Colour(0, 0, 255);
    pub const RED: Colour = Colour(255, 0, 0);
    pub const GREEN: Colour = Colour(0, 255, 0);
    pub const MAGENTA: Colour = Colour(255, 0, 255);
    pub const CYAN: Colour = Colour(0, 255, 255);
    pub const BLACK: Colour = Colour(0, 0, 0);
    /// The colours of series that have no colour of their own, in order.
    pub const PALETTE: [Colour; 6] = [
        Colour::BLUE,
        Colour::RED,
        Colour::GREEN,
        Colour::BLACK,
        Colour::MAGENTA,
        Colour::CYAN,
    ];

    /// The `k`-th colour of [`Colour::PALETTE`] (cycling).
    pub fn nth(k: usize) -> Colour {
        Colour::PALETTE[k % Colour::PALETTE.len()]
    }

    fn rgb(self) -> plotters::style::RGBColor {
        plotters::style::RGBColor(self.0, self.1, self.2)
    }
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mark {
    /// A line of width 1.
    Line,
    /// A line of width 2.
    Thick,
    /// A dashed line (6 on, 4 off).
    Dashed,
    /// Filled circles of this radius, no line.
    Points(u32),
    /// A line of width 1 and filled circles of this radius.
    LinePoints(u32),
}

/// One series of a panel. Points with a non-finite coordinate (or, on a log
/// axis, a coordinate <= 0) are left out when drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// The legend's entry; a series without one is not in the legend.
    pub label: Option<String>,
    pub points: Vec<(f64, f64)>,
    pub colour: Colour,
    pub mark: Mark,
}

impl Series {
    /// A line of width 1 without a legend entry.
    pub fn new(points: Vec<(f64, f64)>, colour: Colour) -> Self {
        Series {
            label: None,
            points,
            colour,
            mark: Mark::Line,
        }
    }
    pub fn label(mut self, label: impl Into<String>) -> Self {
        self.label = Some(label.into());
        self
    }
    pub fn mark(mut self, mark: Mark) -> Self {
        self.mark = mark;
        self
    }
}

/// What a panel shows.
#[derive(Clone, Debug, PartialEq)]
pub enum Content {
    /// (x, y) series.
    Xy(Vec<Series>),
    /// Horizontal bars, one per (name, value), top to bottom.
    Bars(Vec<(String, f64)>),
}

/// One panel: a title, axis labels, linear or log axes, and its content.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub log_x: bool,
    pub log_y: bool,
    pub content: Content,
}

impl Panel {
    /// A panel of (x, y) series on linear axes (add them with
    /// [`Panel::series`]).
    pub fn xy(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Panel {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            log_x: false,
            log_y: false,
            content: Content::Xy(Vec::new()),
        }
    }
    /// Horizontal bars: `value_label` on the x axis, the names on the y axis.
    pub fn bars(
        title: impl Into<String>,
        value_label: impl Into<String>,
        bars: Vec<(String, f64)>,
    ) -> Self {
        Panel {
            title: title.into(),
            x_label: value_label.into(),
            y_label: String::new(),
            log_x: false,
            log_y: false,
            content: Content::Bars(bars),
        }
    }
    /// Both axes logarithmic.
    pub fn log_log(mut self) -> Self {
        self.log_x = true;
        self.log_y = true;
        self
    }
    /// Adds a series (an (x, y) panel only; a bar panel ignores it).
    pub fn series(mut self, s: Series) -> Self {
        if let Content::Xy(v) = &mut self.content {
            v.push(s);
        }
        self
    }
    /// The series of an (x, y) panel (none for bars).
    pub fn all_series(&self) -> &[Series] {
        match &self.content {
            Content::Xy(v) => v,
            Content::Bars(_) => &[],
        }
    }
}

/// Space around and inside each panel, in pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    pub margin: u32,
    /// Below the plot: tick labels and the x label.
    pub x_label_area: u32,
    /// Left of the plot: tick labels and the y label (bar names on a bar
    /// panel take the larger of this and their own width).
    pub y_label_area: u32,
    /// Font size of a panel's title (the figure's title is 2 px larger).
    pub caption: u32,
}

impl Default for Layout {
    fn default() -> Self {
        Layout {
            margin: 10,
            x_label_area: 34,
            y_label_area: 70,
            caption: 16,
        }
    }
}

/// Panels in a grid of `columns` columns (row by row), with an optional
/// title above them, `size` pixels in all.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    pub title: Option<String>,
    pub panels: Vec<Panel>,
    pub columns: usize,
    pub size: (u32, u32),
    pub layout: Layout,
}

/// A plot that could not be drawn, rendered or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("{path}: cannot draw the plot: {message}")]
    Draw { path: PathBuf, message: String },
    #[error("{path}: cannot render the SVG as PNG: {message}")]
    Render { path: PathBuf, message: String },
    #[error(transparent)]
    Write(#[from] super::OutputError),
}

impl Figure {
    /// The panels one above the other, each `width` x `panel_height`.
    pub fn stacked(panels: Vec<Panel>, width: u32, panel_height: u32) -> Self {
        let n = panels.len().max(1) as u32;
        Figure {
            title: None,
            panels,
            columns: 1,
            size: (width, panel_height * n),
            layout: Layout::default(),
        }
    }
    /// The panels in `columns` columns, `size` pixels in all.
    pub fn grid(panels: Vec<Panel>, columns: usize, size: (u32, u32)) -> Self {
        Figure {
            title: None,
            panels,
            columns: columns.max(1),
            size,
            layout: Layout::default(),
        }
    }
    pub fn title(mut self, title: impl Into<String>) -> Self {
        self.title = Some(title.into());
        self
    }
    pub fn layout(mut self, layout: Layout) -> Self {
        self.layout = layout;
        self
    }

    /// The figure as an SVG document.
    pub fn to_svg(&self) -> Result<String, String> {
        let mut svg = String::new();
        draw(self, &mut svg)?;
        Ok(svg)
    }

    /// Writes the SVG to `path` (atomically).
    pub fn write_svg(&self, path: &Path) -> Result<(), PlotError> {
        let svg = self.to_svg().map_err(|message| PlotError::Draw {
            path: path.to_path_buf(),
            message,
        })?;
        super::write_atomic(path, svg.as_bytes())?;
        Ok(())
    }

    /// Writes the SVG to `svg_path` and the PNG rendered from it beside it
    /// (same name, `.png`); returns both paths.
    pub fn write(&self, svg_path: &Path) -> Result<[PathBuf; 2], PlotError> {
        let svg = self.to_svg().map_err(|message| PlotError::Draw {
            path: svg_path.to_path_buf(),
            message,
        })?;
        let png_path = svg_path.with_extension("png");
        let png = svg_to_png(&svg).map_err(|message| PlotError::Render {
            path: png_path.clone(),
            message,
        })?;
        super::write_atomic(svg_path, svg.as_bytes())?;
        super::write_atomic(&png_path, &png)?;
        Ok([svg_path.to_path_buf(), png_path])
    }
}

/// The font of every PNG: DejaVu Sans, compiled in.
const FONT: &[u8] = include_bytes!("fonts/DejaVuSans.ttf");

/// Renders an SVG document to PNG bytes (white background, 1 px per SVG
/// unit), its text in the embedded DejaVu Sans whatever family it names.
pub fn svg_to_png(svg: &str) -> Result<Vec<u8>, String> {
    use resvg::{tiny_skia, usvg};
    let fonts = usvg::FontdbResolver::new(|| {
        let mut db = usvg::fontdb::Database::new();
        db.load_font_data(FONT.to_vec());
        db.set_sans_serif_family("DejaVu Sans");
        db.set_serif_family("DejaVu Sans");
        db.set_monospace_family("DejaVu Sans");
        db
    });
    let resolvers = usvg::Resolvers {
        font: &fonts,
        ..Default::default()
    };
    let opt = usvg::Options {
        font_family: "DejaVu Sans".into(),
        ..Default::default()
    };
    let tree = usvg::Tree::from_str(svg, &opt, &resolvers).map_err(|e| e.to_string())?;
    let size = tree.size().to_int_size();
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| format!("empty image ({} x {})", size.width(), size.height()))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap.encode_png().map_err(|e| e.to_string())
}

/// A convergence study: one log-log panel, each named series a line with
/// its points (the palette's colours in order).
pub fn study(
    title: impl Into<String>,
    x_label: impl Into<String>,
    y_label: impl Into<String>,
    series: Vec<(String, Vec<(f64, f64)>)>,
) -> Figure {
    let panel = series.into_iter().enumerate().fold(
        Panel::xy(title, x_label, y_label).log_log(),
        |p, (k, (label, points))| {
            p.series(
                Series::new(points, Colour::nth(k))
                    .mark(Mark::LinePoints(4))
                    .label(label),
            )
        },
    );
    Figure::stacked(vec![panel], 800, 500)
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
            let y_label = if unit.is_empty() {
                c.clone()
            } else {
                format!("{c} ({unit})")
            };
            let points = t
                .iter()
                .zip(&v)
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .map(|(a, b)| (*a, *b))
                .collect();
            Ok(Panel::xy(c.clone(), "time (s)", y_label).series(Series::new(points, Colour::BLUE)))
        })
        .collect()
}

type Area<'a> =
    plotters::drawing::DrawingArea<plotters::backend::SVGBackend<'a>, plotters::coord::Shift>;

fn draw(fig: &Figure, out: &mut String) -> Result<(), String> {
    use plotters::prelude::*;
    let s = |e: &dyn std::fmt::Display| e.to_string();
    let root = SVGBackend::with_string(out, fig.size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| s(&e))?;
    let root = match &fig.title {
        Some(t) => root
            .titled(t, ("sans-serif", fig.layout.caption + 2))
            .map_err(|e| s(&e))?,
        None => root,
    };
    let rows = fig.panels.len().max(1).div_ceil(fig.columns);
    for (area, p) in root
        .split_evenly((rows, fig.columns))
        .iter()
        .zip(&fig.panels)
    {
        draw_panel(area, p, &fig.layout)?;
    }
    root.present().map_err(|e| s(&e))
}

fn draw_panel(area: &Area, p: &Panel, l: &Layout) -> Result<(), String> {
    use plotters::prelude::*;
    let series = match &p.content {
        Content::Bars(b) => return draw_bars(area, p, b, l),
        Content::Xy(v) => v,
    };
    let keep = |q: &(f64, f64)| {
        q.0.is_finite() && q.1.is_finite() && (!p.log_x || q.0 > 0.0) && (!p.log_y || q.1 > 0.0)
    };
    let pts = || {
        series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|q| keep(q))
    };
    let (x0, x1) = range(pts().map(|q| q.0), p.log_x);
    let (y0, y1) = range(pts().map(|q| q.1), p.log_y);
    let mut b = ChartBuilder::on(area);
    b.caption(&p.title, ("sans-serif", l.caption))
        .margin(l.margin)
        .x_label_area_size(l.x_label_area)
        .y_label_area_size(l.y_label_area);
    match (p.log_x, p.log_y) {
        (false, false) => xy(b.build_cartesian_2d(x0..x1, y0..y1), p, series, keep),
        (true, false) => xy(
            b.build_cartesian_2d((x0..x1).log_scale(), y0..y1),
            p,
            series,
            keep,
        ),
        (false, true) => xy(
            b.build_cartesian_2d(x0..x1, (y0..y1).log_scale()),
            p,
            series,
            keep,
        ),
        (true, true) => xy(
            b.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale()),
            p,
            series,
            keep,
        ),
    }
}

type Chart<'a, X, Y> = plotters::chart::ChartContext<
    'a,
    plotters::backend::SVGBackend<'a>,
    plotters::coord::cartesian::Cartesian2d<X, Y>,
>;
type DrawResult<T> = Result<T, plotters::drawing::DrawingAreaErrorKind<std::io::Error>>;

fn xy<'a, X, Y>(
    chart: DrawResult<Chart<'a, X, Y>>,
    p: &Panel,
    series: &[Series],
    keep: impl Fn(&(f64, f64)) -> bool,
) -> Result<(), String>
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>
        + plotters::coord::ranged1d::ValueFormatter<f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>
        + plotters::coord::ranged1d::ValueFormatter<f64>,
{
    use plotters::prelude::*;
    let s = |e: &dyn std::fmt::Display| e.to_string();
    let mut chart = chart.map_err(|e| s(&e))?;
    // plotters writes log ticks with all their digits (0.000000000001);
    // linear axes keep its own labels.
    let short = |v: &f64| log_tick(*v);
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(&p.x_label).y_desc(&p.y_label);
    if p.log_x {
        mesh.x_label_formatter(&short);
    }
    if p.log_y {
        mesh.y_label_formatter(&short);
    }
    mesh.draw().map_err(|e| s(&e))?;
    for se in series {
        let c = se.colour.rgb();
        let pts: Vec<(f64, f64)> = se.points.iter().copied().filter(|q| keep(q)).collect();
        let width = if se.mark == Mark::Thick { 2 } else { 1 };
        let line = match se.mark {
            Mark::Line | Mark::Thick | Mark::LinePoints(_) => Some(
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(width)))
                    .map_err(|e| s(&e))?,
            ),
            Mark::Dashed => Some(
                chart
                    .draw_series(DashedLineSeries::new(
                        pts.iter().copied(),
                        6,
                        4,
                        c.stroke_width(1),
                    ))
                    .map_err(|e| s(&e))?,
            ),
            Mark::Points(_) => None,
        };
        // The legend shows the line when there is one, else a dot.
        if let (Some(a), Some(label)) = (line, &se.label) {
            a.label(label).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(width))
            });
        }
        if let Mark::Points(r) | Mark::LinePoints(r) = se.mark {
            let a = chart
                .draw_series(pts.iter().map(|&q| Circle::new(q, r, c.filled())))
                .map_err(|e| s(&e))?;
            if let (Mark::Points(_), Some(label)) = (se.mark, &se.label) {
                a.label(label)
                    .legend(move |(x, y)| Circle::new((x + 10, y), 3, c.filled()));
            }
        }
    }
    if series.iter().any(|x| x.label.is_some()) {
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE)
            .draw()
            .map_err(|e| s(&e))?;
    }
    Ok(())
}

/// Horizontal bars with their names on the left and each value written at
/// the end of its bar.
fn draw_bars(area: &Area, p: &Panel, bars: &[(String, f64)], l: &Layout) -> Result<(), String> {
    use plotters::prelude::*;
    let s = |e: &dyn std::fmt::Display| e.to_string();
    let n = bars.len().max(1);
    let top = bars
        .iter()
        .map(|b| b.1)
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let top = if top > 0.0 { top * 1.25 } else { 1.0 };
    // About 7 px a character at 12 px: the names must fit on the left.
    let names = bars.iter().map(|b| b.0.chars().count()).max().unwrap_or(0) as u32;
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", l.caption))
        .margin(l.margin)
        .x_label_area_size(l.x_label_area)
        .y_label_area_size(l.y_label_area.max(7 * names + 16))
        .build_cartesian_2d(0.0..top, (0..n - 1).into_segmented())
        .map_err(|e| s(&e))?;
    // Bar k is drawn at n - 1 - k so the first bar is on top.
    let name = |v: &SegmentValue<usize>| match v {
        SegmentValue::CenterOf(i) | SegmentValue::Exact(i) => bars
            .get(n - 1 - (*i).min(n - 1))
            .map_or(String::new(), |b| b.0.clone()),
        SegmentValue::Last => String::new(),
    };
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(n)
        .y_label_formatter(&name)
        .x_desc(&p.x_label)
        .draw()
        .map_err(|e| s(&e))?;
    let value = |v: f64| if v.is_finite() { v.max(0.0) } else { 0.0 };
    chart
        .draw_series(
            Histogram::horizontal(&chart)
                .style(Colour::BLUE.rgb().filled())
                .margin(4)
                .data(
                    bars.iter()
                        .enumerate()
                        .map(|(k, b)| (n - 1 - k, value(b.1))),
                ),
        )
        .map_err(|e| s(&e))?;
    chart
        .draw_series(bars.iter().enumerate().map(|(k, b)| {
            Text::new(
                format!(" {:.4}", b.1),
                (value(b.1), SegmentValue::CenterOf(n - 1 - k)),
                ("sans-serif", 12),
            )
        }))
        .map_err(|e| s(&e))?;
    Ok(())
}

/// A tick label of a log axis: up to three significant digits, in
/// exponent form outside [1e-3, 1e5).
fn log_tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !a.is_finite() {
        return format!("{v}");
    }
    if (1e-3..1e5).contains(&a) {
        let digits = (2 - a.log10().floor() as i32).max(0) as usize;
        let t = format!("{v:.digits$}");
        return if t.contains('.') {
            t.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            t
        };
    }
    let t = format!("{v:.2e}");
    match t.split_once('e') {
        Some((m, e)) if m.contains('.') => {
            format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
        }
        _ => t,
    }
}

/// A plotting range around the values, never empty; on a log axis a factor
/// around them and always positive.
fn range(v: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if !lo.is_finite() {
        return if log { (0.1, 10.0) } else { (0.0, 1.0) };
    }
    if log {
        return (lo / 1.25, hi * 1.25);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// plotters writes a text element as `<text ...>\nTEXT\n</text>`.
    fn has_text(svg: &str, t: &str) -> bool {
        svg.contains(&format!(">\n{t}\n</text>"))
    }

    fn decode(png: &[u8]) -> (u32, u32, Vec<u8>) {
        let mut d = png::Decoder::new(std::io::Cursor::new(png))
            .read_info()
            .unwrap();
        let mut buf = vec![0; d.output_buffer_size().unwrap()];
        let info = d.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    /// The PNG is the SVG rendered, text included: the title's pixels are
    /// dark where an SVG without text would leave them white.
    #[test]
    fn png_is_the_svg_rendered_with_the_embedded_font() {
        let fig = Figure::stacked(
            vec![Panel::xy("x", "t", "u")
                .series(Series::new(vec![(0.0, 1.0), (1.0, 2.0)], Colour::BLUE))],
            300,
            200,
        );
        let svg = fig.to_svg().unwrap();
        let (w, h, px) = decode(&svg_to_png(&svg).unwrap());
        assert_eq!((w, h), (300, 200));
        assert!(px.iter().any(|&b| b < 128));
        let text_only = r#"<svg xmlns="http://www.w3.org/2000/svg" width="60" height="30"><text x="2" y="24" font-family="sans-serif" font-size="24">Ag</text></svg>"#;
        let (_, _, px) = decode(&svg_to_png(text_only).unwrap());
        let dark = px.chunks(4).filter(|p| p[0] < 100).count();
        assert!(dark > 30, "text drew {dark} dark pixels");
    }

    #[test]
    fn log_log_panels_leave_out_points_they_cannot_draw() {
        let p = Panel::xy("front", "wall time (s)", "error")
            .log_log()
            .series(
                Series::new(
                    vec![(1.0, 1e-2), (10.0, 1e-3), (0.0, 1.0), (f64::NAN, 1.0)],
                    Colour::RED,
                )
                .label("a"),
            )
            .series(
                Series::new(vec![(2.0, 5e-3)], Colour::BLUE)
                    .mark(Mark::Points(3))
                    .label("b"),
            );
        let fig = Figure::grid(vec![p.clone(), p], 2, (800, 300)).title("two");
        let svg = fig.to_svg().unwrap();
        assert!(has_text(&svg, "two") && has_text(&svg, "front"));
        // Per panel one red line for the series and one in the legend.
        let red = svg
            .lines()
            .filter(|l| l.starts_with("<polyline") && l.contains("stroke=\"#FF0000\""))
            .count();
        assert_eq!(red, 4);
        assert!(!svg.contains("NaN"));
    }

    #[test]
    fn log_ticks_are_short() {
        let t: Vec<String> = [1e-12, 2.5e-4, 0.001, 0.01, 0.0123456, 1.0, 20.0, 123456.0]
            .into_iter()
            .map(log_tick)
            .collect();
        assert_eq!(
            t,
            ["1e-12", "2.5e-4", "0.001", "0.01", "0.0123", "1", "20", "1.23e5"]
        );
    }

    #[test]
    fn bars_name_each_bar_on_the_axis() {
        let fig = Figure::stacked(
            vec![Panel::bars(
                "profile",
                "seconds",
                vec![
                    ("fluid: linear solves".into(), 3.0),
                    ("output".into(), 0.5),
                    ("other".into(), f64::NAN),
                ],
            )],
            600,
            300,
        );
        let svg = fig.to_svg().unwrap();
        for n in ["fluid: linear solves", "output", "other", "seconds"] {
            assert!(has_text(&svg, n), "{n}");
        }
        assert!(svg_to_png(&svg).is_ok());
    }
}
