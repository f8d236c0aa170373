//! Figures of sets and values over 2-D boxes, drawn with plotters, each saved twice: a PNG
//! and a vector SVG of the same drawing. A figure is a title, a grid of panels (each a chart
//! with ticked and labelled axes: a heat map, filled regions, boundary curves), a legend of
//! what the panels draw and, for heat maps, a labelled colour bar. Text is set in the
//! embedded DejaVu Sans, so no system font is needed.

use super::contour::{self, Node};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use std::path::Path;

/// DejaVu Sans (Bitstream Vera licence, `assets/fonts/LICENSE`): Latin, Greek and the
/// mathematical signs the labels use (ω, ν, ∪, ≤, ∈).
const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
pub const SANS: &str = "sans-serif";

/// One panel's side in pixels (its axes' labels included); at most `COLUMNS` panels a row.
const PANEL: u32 = 440;
const COLUMNS: usize = 3;
const TITLE: u32 = 40;
const LEGEND_ROW: u32 = 24;
/// Even sizes: plotters places each glyph at half the size above its top, rounded, and an odd
/// size rounds a digit and a point differently (the point floats above the line).
const LEGEND_FONT: u32 = 14;
const TITLE_FONT: u32 = 20;
const COLOUR_BAR: u32 = 110;
/// Heat maps in the PNG: each grid cell split into this many per side, bilinear between
/// the grid's values (the SVG draws the grid's cells as they are).
const UPSAMPLE: usize = 4;

/// A drawing's result on backend `DB`.
pub type Drawn<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// `side × side` nodes at the centres of the cells of a box: node (i, j) at column i from the
/// left, row j from the bottom; values and flags over it are stored row by row (`j * nx + i`).
#[derive(Clone, Copy, Debug)]
pub struct Grid {
    pub x: [f64; 2],
    pub y: [f64; 2],
    pub n: [usize; 2],
}

impl Grid {
    pub fn square(x: [f64; 2], y: [f64; 2], side: usize) -> Grid {
        Grid { x, y, n: [side, side] }
    }

    /// The data coordinates of grid coordinates (fractional column, row).
    pub fn at(&self, [i, j]: [f64; 2]) -> (f64, f64) {
        let along = |[lo, hi]: [f64; 2], k: f64, n: usize| lo + (hi - lo) * (k + 0.5) / n as f64;
        (along(self.x, i, self.n[0]), along(self.y, j, self.n[1]))
    }

    pub fn node(&self, [i, j]: Node) -> (f64, f64) {
        self.at([i as f64, j as f64])
    }

    /// Every node, row by row from the bottom.
    pub fn nodes(&self) -> Vec<(f64, f64)> {
        (0..self.n[1]).flat_map(|j| (0..self.n[0]).map(move |i| self.node([i, j]))).collect()
    }

    /// The boundary of the region `inside` flags at the nodes, as polylines in data
    /// coordinates, each crossing found by bisecting `predicate` (the region's definition)
    /// along its cell edge.
    pub fn boundary(&self, inside: &[bool], predicate: impl Fn((f64, f64)) -> bool) -> Vec<Vec<(f64, f64)>> {
        let locate = |a: Node, b: Node| {
            let (pa, pb) = (self.node(a), self.node(b));
            contour::bisect_crossing(|t| predicate((pa.0 + t * (pb.0 - pa.0), pa.1 + t * (pb.1 - pa.1))), 12)
        };
        self.in_data(contour::boundaries(self.n[0], self.n[1], inside, locate))
    }

    /// The curves where the field `values` crosses `level`, by linear interpolation.
    pub fn level_curves(&self, values: &[f64], level: f64) -> Vec<Vec<(f64, f64)>> {
        let flags: Vec<bool> = values.iter().map(|&v| v <= level).collect();
        let value = |[i, j]: Node| values[j * self.n[0] + i];
        let locate = |a: Node, b: Node| contour::linear_crossing(value(a), value(b), level);
        self.in_data(contour::boundaries(self.n[0], self.n[1], &flags, locate))
    }

    fn in_data(&self, lines: Vec<Vec<[f64; 2]>>) -> Vec<Vec<(f64, f64)>> {
        lines.into_iter().map(|line| line.into_iter().map(|p| self.at(p)).collect()).collect()
    }

    /// The rectangle (lower left, upper right) of the cells from column i0 to i1 of row j.
    fn cells(&self, j: usize, [i0, i1]: [usize; 2]) -> [(f64, f64); 2] {
        [self.at([i0 as f64 - 0.5, j as f64 - 0.5]), self.at([i1 as f64 + 0.5, j as f64 + 0.5])]
    }

    /// The flagged cells as one rectangle per run of neighbours in a row: what a region's
    /// fill draws (few elements in the SVG).
    fn runs(&self, inside: &[bool]) -> Vec<[(f64, f64); 2]> {
        let mut out = Vec::new();
        for j in 0..self.n[1] {
            let row = &inside[j * self.n[0]..][..self.n[0]];
            let mut i = 0;
            while i < row.len() {
                if row[i] {
                    let end = (i..row.len()).take_while(|&k| row[k]).last().unwrap_or(i);
                    out.push(self.cells(j, [i, end]));
                    i = end;
                }
                i += 1;
            }
        }
        out
    }
}

/// Values in [0, 1] on a grid, drawn in viridis (dark 0, yellow 1).
pub struct Heat {
    pub grid: Grid,
    pub values: Vec<f64>,
}

/// A region flagged on a grid, filled.
#[derive(Clone)]
pub struct Fill {
    pub grid: Grid,
    pub inside: Vec<bool>,
    pub colour: RGBAColor,
}

/// Polylines in data coordinates.
#[derive(Clone)]
pub struct Curve {
    pub lines: Vec<Vec<(f64, f64)>>,
    pub colour: RGBColor,
    pub width: u32,
}

/// One chart over the box `x × y`.
pub struct Panel {
    /// Above the chart, e.g. the slice a panel of a larger problem shows.
    pub caption: Option<String>,
    /// The axes' names; an empty vertical one draws that axis without ticks (one state).
    pub labels: [String; 2],
    pub x: [f64; 2],
    pub y: [f64; 2],
    pub heat: Option<Heat>,
    pub fills: Vec<Fill>,
    pub curves: Vec<Curve>,
}

pub enum Swatch {
    Fill,
    Line,
}

pub struct LegendEntry {
    pub label: String,
    pub colour: RGBAColor,
    pub swatch: Swatch,
}

pub struct Figure {
    pub title: String,
    pub panels: Vec<Panel>,
    pub legend: Vec<LegendEntry>,
    /// The label of a colour bar at the right (viridis from 0 to 1), for heat maps.
    pub colour_bar: Option<String>,
}

/// Registers the embedded font under plotters' sans-serif name (once per process).
fn register_font() -> Result<(), String> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| plotters::style::register_font(SANS, FontStyle::Normal, FONT).is_ok());
    ok.then_some(()).ok_or_else(|| "the embedded font does not load".to_string())
}

/// A backend-generic drawing, so one definition draws the PNG and the SVG.
pub trait Drawing {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, fine: bool) -> Drawn<DB>;
}

/// `drawing` into `stem.png` and `stem.svg`.
pub fn save(drawing: &impl Drawing, stem: &Path) -> Result<(), String> {
    register_font()?;
    let (png, svg) = (stem.with_extension("png"), stem.with_extension("svg"));
    let failed = |path: &Path, e: String| format!("cannot draw {}: {e}", path.display());
    {
        let root = BitMapBackend::new(&png, drawing.size()).into_drawing_area();
        drawing.draw(&root, true).and_then(|_| root.present()).map_err(|e| failed(&png, e.to_string()))?;
    }
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, drawing.size()).into_drawing_area();
        drawing.draw(&root, false).and_then(|_| root.present()).map_err(|e| failed(&svg, e.to_string()))?;
    }
    std::fs::write(&svg, text).map_err(|e| format!("cannot write {}: {e}", svg.display()))
}

impl Figure {
    fn columns(&self) -> usize {
        self.panels.len().clamp(1, COLUMNS)
    }

    fn rows(&self) -> usize {
        self.panels.len().max(1).div_ceil(COLUMNS)
    }

    fn legend_height(&self) -> u32 {
        match self.legend.len() {
            0 => 0,
            k => k as u32 * LEGEND_ROW + 16,
        }
    }

    fn panels_width(&self) -> u32 {
        self.columns() as u32 * PANEL + self.colour_bar.as_ref().map_or(0, |_| COLOUR_BAR)
    }
}

impl Drawing for Figure {
    /// Wide enough for the panels and for the longest legend line.
    fn size(&self) -> (u32, u32) {
        let width_of = |text: &str, size: u32| (SANS, size).into_font().box_size(text).map_or(0, |(w, _)| w);
        let widest = self.legend.iter().map(|e| width_of(&e.label, LEGEND_FONT) + 60).max().unwrap_or(0);
        let width = self.panels_width().max(widest).max(width_of(&self.title, TITLE_FONT) + 24);
        (width, TITLE + self.rows() as u32 * PANEL + self.legend_height())
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, fine: bool) -> Drawn<DB> {
        root.fill(&WHITE)?;
        let (width, _) = self.size();
        root.draw(&Text::new(self.title.clone(), (12, 12), (SANS, TITLE_FONT).into_font()))?;
        let left = (width - self.panels_width()) / 2;
        for (k, panel) in self.panels.iter().enumerate() {
            let (row, column) = ((k / COLUMNS) as u32, (k % COLUMNS) as u32);
            let area = root.clone().shrink((left + column * PANEL, TITLE + row * PANEL), (PANEL, PANEL));
            draw_panel(&area, panel, fine)?;
        }
        if let Some(label) = &self.colour_bar {
            let x = left + self.columns() as u32 * PANEL;
            draw_colour_bar(&root.clone().shrink((x, TITLE), (COLOUR_BAR, PANEL)), label)?;
        }
        let top = TITLE + self.rows() as u32 * PANEL + 8;
        for (k, entry) in self.legend.iter().enumerate() {
            let y = (top + k as u32 * LEGEND_ROW) as i32;
            let x = 16;
            match entry.swatch {
                Swatch::Fill => root.draw(&Rectangle::new([(x, y + 2), (x + 30, y + 16)], entry.colour.filled()))?,
                Swatch::Line => {
                    root.draw(&PathElement::new([(x, y + 9), (x + 30, y + 9)], entry.colour.stroke_width(3)))?
                }
            }
            root.draw(&Text::new(entry.label.clone(), (x + 40, y), (SANS, LEGEND_FONT).into_font()))?;
        }
        Ok(())
    }
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, panel: &Panel, fine: bool) -> Drawn<DB> {
    let mut builder = ChartBuilder::on(area);
    builder.margin(10).x_label_area_size(44).y_label_area_size(if panel.labels[1].is_empty() { 10 } else { 64 });
    if let Some(caption) = &panel.caption {
        builder.caption(caption, (SANS, 16));
    }
    let mut chart = builder.build_cartesian_2d(panel.x[0]..panel.x[1], panel.y[0]..panel.y[1])?;
    if let Some(heat) = &panel.heat {
        draw_heat(&mut chart, heat, fine)?;
    }
    for fill in &panel.fills {
        let rects = fill.grid.runs(&fill.inside).into_iter();
        chart.draw_series(rects.map(|r| Rectangle::new(r, fill.colour.filled())))?;
    }
    for curve in &panel.curves {
        let style = curve.colour.stroke_width(curve.width);
        chart.draw_series(curve.lines.iter().map(|line| PathElement::new(line.clone(), style)))?;
    }
    let mut mesh = chart.configure_mesh();
    mesh.disable_mesh()
        .x_desc(panel.labels[0].as_str())
        .label_style((SANS, 14))
        .axis_desc_style((SANS, 16))
        .x_labels(7)
        .y_labels(7);
    if panel.labels[1].is_empty() {
        mesh.disable_y_axis();
    } else {
        mesh.y_desc(panel.labels[1].as_str());
    }
    mesh.draw()?;
    let ([x0, x1], [y0, y1]) = (panel.x, panel.y);
    chart.draw_series(std::iter::once(Rectangle::new([(x0, y0), (x1, y1)], BLACK.stroke_width(1))))?;
    Ok(())
}

fn draw_heat<DB: DrawingBackend>(
    chart: &mut ChartContext<
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    heat: &Heat,
    fine: bool,
) -> Drawn<DB> {
    let split = if fine { UPSAMPLE } else { 1 };
    let g = heat.grid;
    let fine_grid = Grid { n: [g.n[0] * split, g.n[1] * split], ..g };
    let cells = (0..fine_grid.n[1]).flat_map(|j| (0..fine_grid.n[0]).map(move |i| (i, j)));
    chart.draw_series(cells.map(|(i, j)| {
        // The fine cell's centre in the coarse grid's coordinates.
        let at = |k: usize| (k as f64 + 0.5) / split as f64 - 0.5;
        let v = bilinear(&heat.values, g.n, at(i), at(j));
        Rectangle::new(fine_grid.cells(j, [i, i]), viridis(v).filled())
    }))?;
    Ok(())
}

/// The grid's value at fractional node coordinates (u, v), bilinear between nodes and
/// constant beyond the outer ones.
fn bilinear(values: &[f64], [nx, ny]: [usize; 2], u: f64, v: f64) -> f64 {
    let (u, v) = (u.clamp(0.0, (nx - 1) as f64), v.clamp(0.0, (ny - 1) as f64));
    let (i, j) = ((u.floor() as usize).min(nx.saturating_sub(2)), (v.floor() as usize).min(ny.saturating_sub(2)));
    let (a, b) = (u - i as f64, v - j as f64);
    let at = |i: usize, j: usize| values[j.min(ny - 1) * nx + i.min(nx - 1)];
    (1.0 - b) * ((1.0 - a) * at(i, j) + a * at(i + 1, j)) + b * ((1.0 - a) * at(i, j + 1) + a * at(i + 1, j + 1))
}

fn viridis(v: f64) -> RGBColor {
    ViridisRGB.get_color(v.clamp(0.0, 1.0) as f32)
}

/// The colour scale from 0 (bottom) to 1 (top) with ticks and `label`.
fn draw_colour_bar<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, label: &str) -> Drawn<DB> {
    let mut chart = ChartBuilder::on(area)
        .margin_top(10 + 21)
        .margin_bottom(10 + 44)
        .margin_left(8)
        .margin_right(52)
        .y_label_area_size(0)
        .right_y_label_area_size(44)
        .build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
    const STEPS: usize = 100;
    chart.draw_series((0..STEPS).map(|k| {
        let (lo, hi) = (k as f64 / STEPS as f64, (k + 1) as f64 / STEPS as f64);
        Rectangle::new([(0.0, lo), (1.0, hi)], viridis(0.5 * (lo + hi)).filled())
    }))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .set_all_tick_mark_size(5)
        .y_desc(label)
        .label_style((SANS, 14))
        .axis_desc_style((SANS, 16))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_font_loads_and_sets_the_labels_glyphs() {
        register_font().unwrap();
        let font = (SANS, 15).into_font();
        let (w, h) = font.box_size("ω_nn(x) ≤ 0.5 ∪ E_c2").unwrap();
        assert!(w > 100 && h > 8, "{w} × {h}");
    }

    #[test]
    fn a_grids_runs_cover_exactly_its_flagged_cells() {
        let g = Grid::square([0.0, 4.0], [0.0, 2.0], 4);
        // Row 0: cells 1, 2 (one run); row 2: cells 0 and 3 (two runs).
        let mut inside = vec![false; 16];
        for k in [1, 2, 8, 11] {
            inside[k] = true;
        }
        let runs = g.runs(&inside);
        assert_eq!(runs, vec![[(1.0, 0.0), (3.0, 0.5)], [(0.0, 1.0), (1.0, 1.5)], [(3.0, 1.0), (4.0, 1.5)]]);
    }

    #[test]
    fn bilinear_interpolation_is_exact_on_a_plane_and_clamped_outside() {
        let (nx, ny) = (5, 4);
        let plane = |u: f64, v: f64| 0.3 * u - 0.2 * v + 1.0;
        let values: Vec<f64> = (0..nx * ny).map(|k| plane((k % nx) as f64, (k / nx) as f64)).collect();
        for (u, v) in [(0.0, 0.0), (1.25, 2.5), (3.9, 3.0), (4.0, 0.1)] {
            assert!((bilinear(&values, [nx, ny], u, v) - plane(u, v)).abs() < 1e-12, "({u}, {v})");
        }
        assert_eq!(bilinear(&values, [nx, ny], -1.0, -1.0), plane(0.0, 0.0));
    }

    #[test]
    fn a_figure_draws_into_a_png_and_an_svg_with_its_texts() {
        let g = Grid::square([-1.0, 1.0], [-1.0, 1.0], 30);
        let disc = |(x, y): (f64, f64)| x * x + y * y <= 0.25;
        let inside: Vec<bool> = g.nodes().into_iter().map(disc).collect();
        let curve = Curve { lines: g.boundary(&inside, disc), colour: RED, width: 2 };
        let panel = Panel {
            caption: Some("slice z = 0".into()),
            labels: ["x".into(), "y".into()],
            x: g.x,
            y: g.y,
            heat: None,
            fills: vec![Fill { grid: g, inside, colour: GREEN.mix(0.3) }],
            curves: vec![curve],
        };
        let legend = vec![LegendEntry { label: "disc r < 1/2".into(), colour: RED.into(), swatch: Swatch::Line }];
        let figure = Figure { title: "a test".into(), panels: vec![panel], legend, colour_bar: None };
        let stem = std::env::temp_dir().join(format!("zubov-figure-{}", std::process::id()));
        save(&figure, &stem).unwrap();
        let png = std::fs::read(stem.with_extension("png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
        for text in ["a test", "slice z = 0", "disc r &lt; 1/2", "<polyline"] {
            assert!(svg.contains(text), "no {text} in the SVG");
        }
        std::fs::remove_file(stem.with_extension("png")).ok();
        std::fs::remove_file(stem.with_extension("svg")).ok();
    }
}
