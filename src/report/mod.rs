//! Output files: CSV, and figures as PNG and SVG.

pub mod contour;
pub mod figure;

use crate::nn::train::CurvePoint;
use crate::problem::expr::Tape;
use crate::problem::Problem;
use figure::{Curve, Drawing, Drawn, Figure, Fill, Grid, Heat, LegendEntry, Panel, Swatch, SANS};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::io::Write;
use std::path::Path;

/// `value_data.csv`: header `x1,…,xn,W`, one row per point.
pub fn write_value_csv(path: &Path, problem: &Problem, points: &[Vec<f64>], values: &[f64]) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(f, "{},W", problem.states.join(","))?;
    for (x, w) in points.iter().zip(values) {
        let row: Vec<String> = x.iter().chain(std::iter::once(w)).map(|v| format!("{v:e}")).collect();
        writeln!(f, "{}", row.join(","))?;
    }
    f.flush()
}

/// The boundary of the safe set X (red) and its complement (greyed), for figures over a box.
const SAFE_BOUNDARY: RGBColor = RGBColor(220, 30, 30);
const UNSAFE_FILL: RGBColor = RGBColor(128, 128, 128);
/// Nodes per side of the grid on which X's boundary is traced (between nodes, by bisection).
const SAFE_GRID: usize = 120;
const FILL_REFINEMENT: usize = 3;

/// The safe set X = {g(x) < 1} as a test on states; None where the problem sets no g.
fn safe_set(problem: &Problem) -> Option<impl Fn(&[f64]) -> bool + Sync> {
    let g = (!problem.safe.is_empty()).then(|| Tape::compile(&problem.safe, problem.n()))?;
    Some(move |x: &[f64]| g.eval_vec::<f64>(x).iter().all(|&v| v < 1.0))
}

/// X's complement greyed and its boundary, over the 2-D box `bx` of a panel; none where the
/// problem has no safe set or the panel lies inside it. `embed` maps a point of the box to
/// the state (a 2-D problem's point itself, or a slice with the other coordinates fixed).
pub fn safe_layers(
    problem: &Problem,
    bx: [[f64; 2]; 2],
    side: usize,
    embed: &(dyn Fn((f64, f64)) -> Vec<f64> + Sync),
) -> Option<(Fill, Curve)> {
    let safe = safe_set(problem)?;
    let outside = |p: (f64, f64)| !safe(&embed(p));
    let flags_on = |grid: &Grid| grid.nodes().into_iter().map(outside).collect::<Vec<bool>>();
    let grid = Grid::square(bx[0], bx[1], side);
    let flags = flags_on(&grid);
    if !flags.contains(&true) {
        return None;
    }
    let curve = Curve { lines: grid.boundary(&flags, outside), colour: SAFE_BOUNDARY, width: 2 };
    // The fill on a grid FILL_REFINEMENT times finer, so that its cells' steps stay under
    // the boundary's line.
    let fine = Grid::square(bx[0], bx[1], FILL_REFINEMENT * side);
    Some((Fill { inside: flags_on(&fine), grid: fine, colour: UNSAFE_FILL.mix(0.45) }, curve))
}

/// The legend's entries for `safe_layers`.
pub fn safe_legend() -> [LegendEntry; 2] {
    [
        LegendEntry { label: "outside the safe set X".into(), colour: UNSAFE_FILL.mix(0.45), swatch: Swatch::Fill },
        LegendEntry { label: "boundary of X (g(x) = 1)".into(), colour: SAFE_BOUNDARY.into(), swatch: Swatch::Line },
    ]
}

/// X_learn of a 2-D problem, the box its heat maps cover.
fn learn_box(problem: &Problem) -> [[f64; 2]; 2] {
    [problem.learn[0], problem.learn[1]]
}

/// `safe_layers` over X_learn of a 2-D problem, computed once for all of a figure's panels.
fn learn_safe_layers(problem: &Problem) -> Option<(Fill, Curve)> {
    safe_layers(problem, learn_box(problem), SAFE_GRID, &|(x, y)| vec![x, y])
}

/// Values in [0, 1] on a `side × side` grid of cell centres over X_learn (row 0 at the
/// bottom: `Grid::nodes`, as `pipeline::grid_points` lays them), drawn as a heat map with
/// `safe`, X's complement greyed and its boundary; with white contours at `levels`.
fn heat_panel(
    problem: &Problem,
    caption: Option<String>,
    (side, values): (usize, &[f64]),
    levels: &[f64],
    safe: Option<&(Fill, Curve)>,
) -> Panel {
    let bx = learn_box(problem);
    let grid = Grid::square(bx[0], bx[1], side);
    let mut curves: Vec<Curve> =
        levels.iter().map(|&l| Curve { lines: grid.level_curves(values, l), colour: WHITE, width: 1 }).collect();
    let mut fills = Vec::new();
    if let Some((fill, boundary)) = safe {
        fills.push(fill.clone());
        curves.push(boundary.clone());
    }
    Panel {
        caption,
        labels: [problem.states[0].clone(), problem.states[1].clone()],
        x: bx[0],
        y: bx[1],
        heat: Some(Heat { grid, values: values.to_vec() }),
        fills,
        curves,
    }
}

/// `value.png` and `.svg` (a 2-D problem's): the value data W̃ on a `side × side` grid over
/// X_learn, with a colour bar.
pub fn write_heat_map(stem: &Path, problem: &Problem, side: usize, grid_values: &[f64]) -> Result<(), String> {
    let safe = learn_safe_layers(problem);
    let legend = if safe.is_some() { safe_legend().into() } else { vec![] };
    let panel = heat_panel(problem, None, (side, grid_values), &[], safe.as_ref());
    let title = format!("{}: value data W over X_learn ({side} × {side} grid)", problem.name);
    figure::save(&Figure { title, panels: vec![panel], legend, colour_bar: Some("W".into()) }, stem)
}

/// `levels_<mode>.png` and `.svg`: the value data W̃ (left) beside the trained ω_nn (right)
/// on the same grid of X_learn, each with the level sets 0.1, 0.2, …, 0.9 in white.
pub fn write_level_sets(
    stem: &Path,
    problem: &Problem,
    mode: &str,
    side: usize,
    truth: &[f64],
    network: &[f64],
) -> Result<(), String> {
    let levels: Vec<f64> = (1..10).map(|k| k as f64 / 10.0).collect();
    let safe = learn_safe_layers(problem);
    let panels = vec![
        heat_panel(problem, Some("value data W".into()), (side, truth), &levels, safe.as_ref()),
        heat_panel(problem, Some(format!("network ω_nn ({mode})")), (side, network), &levels, safe.as_ref()),
    ];
    let mut legend = vec![LegendEntry {
        label: "level sets 0.1, 0.2, …, 0.9 (white)".into(),
        colour: RGBColor(170, 170, 170).into(),
        swatch: Swatch::Line,
    }];
    if safe.is_some() {
        legend.extend(safe_legend());
    }
    let title = format!("{}: value data and the {mode} network on X_learn", problem.name);
    figure::save(&Figure { title, panels, legend, colour_bar: Some("value".into()) }, stem)
}

/// `loss_<mode>.csv`: one row per iteration.
pub fn write_loss_csv(path: &Path, curve: &[CurvePoint]) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(f, "iteration,optimiser,total,data,physics,monotone,seconds")?;
    for c in curve {
        let l = &c.loss;
        let (i, o, s) = (c.iteration, c.optimiser, c.seconds);
        writeln!(f, "{i},{o},{:e},{:e},{:e},{:e},{s:.4}", l.total, l.data, l.physics, l.monotone)?;
    }
    f.flush()
}

/// The loss curve of one training on a log scale: the total (black), the data term (blue),
/// the physics term (orange), the monotonicity term (green, where it is on), a dashed line
/// where Adam hands over to L-BFGS, and a legend.
struct LossPlot<'a> {
    title: String,
    curve: &'a [CurvePoint],
}

type Series = (fn(&CurvePoint) -> f64, RGBColor, &'static str);

impl LossPlot<'_> {
    /// The terms to draw: a term that is off (zero throughout) is neither drawn nor named.
    fn series(&self) -> Vec<Series> {
        let all: [Series; 4] = [
            (|c| c.loss.data, RGBColor(40, 90, 200), "L_d (data)"),
            (|c| c.loss.physics, RGBColor(230, 120, 20), "L_pi (physics)"),
            (|c| c.loss.monotone, RGBColor(30, 150, 60), "L_m (monotone)"),
            (|c| c.loss.total, BLACK, "total"),
        ];
        all.into_iter().filter(|(f, _, _)| self.curve.iter().any(|c| f(c) > 0.0)).collect()
    }

    /// The decades the positive losses span, [10^lo, 10^hi].
    fn decades(&self, series: &[Series]) -> Option<(f64, f64)> {
        let logs = self.curve.iter().flat_map(|c| series.iter().map(move |(f, _, _)| f(c)));
        let logs = logs.filter(|v| *v > 0.0 && v.is_finite()).map(f64::log10);
        let (lo, hi) = logs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        lo.is_finite().then(|| (lo.floor(), hi.ceil().max(lo.floor() + 1.0)))
    }
}

impl Drawing for LossPlot<'_> {
    fn size(&self) -> (u32, u32) {
        (760, 440)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, _fine: bool) -> Drawn<DB> {
        root.fill(&WHITE)?;
        let series = self.series();
        let (Some((lo, hi)), Some(first), Some(last)) = (self.decades(&series), self.curve.first(), self.curve.last())
        else {
            root.draw(&Text::new(format!("{}: no loss recorded", self.title), (12, 12), (SANS, 20)))?;
            return Ok(());
        };
        let iterations = first.iteration as f64..(last.iteration as f64).max(first.iteration as f64 + 1.0);
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (SANS, 20))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(iterations, (10f64.powf(lo)..10f64.powf(hi)).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("iteration")
            .y_desc("loss")
            .label_style((SANS, 14))
            .axis_desc_style((SANS, 16))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .bold_line_style(RGBColor(225, 225, 225))
            .max_light_lines(0)
            .draw()?;
        let grey = RGBColor(120, 120, 120);
        if let Some(handover) = self.curve.iter().find(|c| c.optimiser == "lbfgs") {
            let x = handover.iteration as f64;
            let line = [(x, 10f64.powf(lo)), (x, 10f64.powf(hi))];
            chart
                .draw_series(DashedLineSeries::new(line, 6, 4, grey.stroke_width(1)))?
                .label("Adam → L-BFGS")
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], grey));
        }
        for (f, colour, name) in series {
            let points = self.curve.iter().map(|c| (c.iteration as f64, f(c))).filter(|(_, v)| *v > 0.0);
            chart
                .draw_series(LineSeries::new(points, colour.stroke_width(if name == "total" { 2 } else { 1 })))?
                .label(name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], colour.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .label_font((SANS, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(grey)
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
        Ok(())
    }
}

/// `loss_<mode>.png` and `.svg`.
pub fn write_loss_plot(stem: &Path, title: &str, curve: &[CurvePoint]) -> Result<(), String> {
    figure::save(&LossPlot { title: title.to_string(), curve }, stem)
}
