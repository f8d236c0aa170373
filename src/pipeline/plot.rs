//! `roa_<scenario>.png` and `.svg`: the certified sets of one scenario over X_v, on the
//! empirical DOA as a shaded background, with X's complement greyed. 2-D problems get one
//! panel; larger ones a panel per pair of axes (i, j), a slice through 0 in the other
//! coordinates (its caption names them); 1-D ones one panel whose vertical axis shows
//! nothing (each set an interval, its boundary two vertical lines).

use super::neural::{LevelCoordinates, NeuralRoa};
use super::Ellipsoids;
use crate::nn::Mlp;
use crate::problem::expr::Tape;
use crate::problem::Problem;
use crate::report::figure::{Curve, Figure, Fill, Grid, LegendEntry, Panel, Swatch};
use crate::report::{figure, safe_layers, safe_legend};
use plotters::style::{Color, RGBColor};
use rayon::prelude::*;
use std::path::Path;

const DOA_FILL: RGBColor = RGBColor(190, 230, 190);

/// What one scenario's plot shows.
pub struct RoaSets<'a> {
    pub problem: &'a Problem,
    /// The problem as this scenario sees it (W reduced to its centre for Scenario 1).
    pub scenario: &'a Problem,
    pub ellipsoid: &'a Ellipsoids,
    /// The nominal and the robust network's results under this scenario.
    pub neural: &'a [NeuralRoa],
    pub networks: &'a [&'a Mlp; 2],
}

/// Nodes per side: of the grid the empirical DOA is simulated on, and of the grid each set's
/// boundary is traced on (between its nodes by bisection of the set's own test).
fn sides(quick: bool) -> (usize, usize) {
    if quick {
        (40, 80)
    } else {
        (100, 150)
    }
}

/// A membership test on states.
type Membership<'a> = Box<dyn Fn(&[f64]) -> bool + Sync + 'a>;

/// A set to draw: its legend line, colour and membership test.
struct Set<'a> {
    label: String,
    colour: RGBColor,
    contains: Membership<'a>,
}

pub fn write_roa_plots(out: &Path, sets: &RoaSets, quick: bool) -> Result<(), String> {
    let p = sets.problem;
    let drawn = sets_to_draw(sets)?;
    let (panels, shown): (Vec<Panel>, Vec<Vec<bool>>) =
        panel_axes(p.n()).into_iter().map(|axes| panel(sets, &drawn, axes, quick)).unzip();
    let mut legend = vec![LegendEntry {
        label: "empirical DOA (simulation, not proof)".into(),
        colour: DOA_FILL.into(),
        swatch: Swatch::Fill,
    }];
    // Each panel fills the DOA, then X's complement where the panel shows some (`panel`).
    if panels.iter().any(|panel| panel.fills.len() > 1) {
        legend.extend(safe_legend());
    }
    // A set's entry where some panel shows it.
    for (k, set) in drawn.iter().enumerate() {
        if shown.iter().any(|panel| panel[k]) {
            legend.push(LegendEntry { label: set.label.clone(), colour: set.colour.into(), swatch: Swatch::Line });
        }
    }
    let scenario = &sets.ellipsoid.scenario;
    let meaning = if scenario == "robust" { "every w in W" } else { "w at the centre of W" };
    let title = format!("{}: certified sets over X_v, scenario {scenario} ({meaning})", p.name);
    let figure = Figure { title, panels, legend, colour_bar: None };
    figure::save(&figure, &out.join(format!("roa_{scenario}")))
}

/// E_c1, E_c2 and each certified network's set, in legend order.
fn sets_to_draw<'a>(sets: &'a RoaSets) -> Result<Vec<Set<'a>>, String> {
    let (p, e) = (sets.problem, sets.ellipsoid);
    let nu = std::sync::Arc::new(Tape::compile(&[e.nu.expr(&p.states)?], p.n()));
    let ellipsoid = |level: f64| {
        let nu = nu.clone();
        Box::new(move |x: &[f64]| nu.eval_one::<f64>(x) <= level) as Membership
    };
    let percent = |f: f64| format!("{:.1} % of X_v", 100.0 * f);
    let mut out = vec![
        Set {
            label: format!("E_c1 = {{ν ≤ c1}}, c1 = {:.4e}", e.c1),
            colour: RGBColor(240, 150, 20),
            contains: ellipsoid(e.c1),
        },
        Set {
            label: format!("E_c2 = {{ν ≤ c2}}, c2 = {:.4e}, {}", e.c2, percent(e.volume_fraction_c2.value)),
            colour: RGBColor(0, 0, 0),
            contains: ellipsoid(e.c2),
        },
    ];
    let colours = [RGBColor(30, 90, 220), RGBColor(200, 0, 200)];
    for (k, (name, roa)) in ["nominal", "robust"].iter().zip(sets.neural).enumerate() {
        if !roa.certified {
            continue;
        }
        let coordinates = LevelCoordinates::new(p, sets.networks[k], e, roa.lemma)?;
        let c2 = e.c2;
        let label = format!("{name} network's set: {}, {}", roa.levels_text(), percent(roa.volume_fraction.value));
        let contains = Box::new(move |x: &[f64]| {
            let (value, nu) = coordinates.at(x);
            roa.contains(value, nu, c2)
        });
        out.push(Set { label, colour: colours[k], contains });
    }
    Ok(out)
}

/// The axes (right, up) of each panel: every pair i < j, or (0, 0) for one state, where the
/// vertical axis shows nothing.
fn panel_axes(n: usize) -> Vec<(usize, usize)> {
    match n {
        1 => vec![(0, 0)],
        _ => (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).collect(),
    }
}

/// The state at point (u, v) of the panel on `axes`, 0 in the other coordinates.
fn state_at(n: usize, (i, j): (usize, usize), (u, v): (f64, f64)) -> Vec<f64> {
    let mut x = vec![0.0; n];
    // (Set last: where both axes are the one state, v means nothing.)
    x[j] = v;
    x[i] = u;
    x
}

/// One panel: axes (i, j) of X_v, the other coordinates 0; the empirical DOA and X's
/// complement filled, then the boundary of each of `drawn`; and whether the panel shows each
/// of `drawn` (some of it lies in the slice).
fn panel(sets: &RoaSets, drawn: &[Set], axes: (usize, usize), quick: bool) -> (Panel, Vec<bool>) {
    let (p, (i, j)) = (sets.problem, axes);
    let one_state = i == j;
    let bx = [p.verify[i], if one_state { [0.0, 1.0] } else { p.verify[j] }];
    let embed = |point: (f64, f64)| state_at(p.n(), axes, point);
    let (doa_side, side) = sides(quick);
    let doa_grid = Grid::square(bx[0], bx[1], doa_side);
    let doa_points: Vec<Vec<f64>> = doa_grid.nodes().into_iter().map(embed).collect();
    let doa = super::empirical_doa_at(sets.scenario, &doa_points, &|| {}).iter().map(|o| o.in_x_and_xv).collect();
    let mut fills = vec![Fill { grid: doa_grid, inside: doa, colour: DOA_FILL.mix(1.0) }];
    let (mut curves, mut shown) = (Vec::new(), Vec::new());
    let safe = safe_layers(p, bx, side, &embed);
    let grid = Grid::square(bx[0], bx[1], side);
    let nodes = grid.nodes();
    for set in drawn {
        let test = |point: (f64, f64)| (set.contains)(&embed(point));
        let flags: Vec<bool> = nodes.par_iter().map(|&point| test(point)).collect();
        let lines = grid.boundary(&flags, test);
        shown.push(!lines.is_empty() || flags.contains(&true));
        curves.push(Curve { lines, colour: set.colour, width: 2 });
    }
    if let Some((fill, boundary)) = safe {
        fills.push(fill);
        curves.push(boundary);
    }
    let others: Vec<String> =
        (0..p.n()).filter(|&k| k != i && k != j).map(|k| format!("{} = 0", p.states[k])).collect();
    let panel = Panel {
        caption: (!others.is_empty()).then(|| format!("slice {}", others.join(", "))),
        labels: [p.states[i].clone(), if one_state { String::new() } else { p.states[j].clone() }],
        x: bx[0],
        y: bx[1],
        heat: None,
        fills,
        curves,
    };
    (panel, shown)
}
