//! `roa_<scenario>.png` and `.svg`: the certified sets of one scenario over X_v, on the
//! empirical DOA as a shaded background. 2-D problems get one panel; larger ones a panel per
//! pair of axes (i, j), a slice through 0 in the other coordinates; 1-D ones one panel whose
//! vertical axis shows nothing (each set an interval, drawn as a band).

use super::neural::NeuralRoa;
use super::Ellipsoids;
use crate::nn::Mlp;
use crate::problem::expr::Tape;
use crate::problem::Problem;
use crate::report::raster::{Raster, Rgb};
use rayon::prelude::*;
use std::path::Path;

const PX: usize = 400;
const GAP: usize = 12;
/// Below the panels: a line of axis text (the font at scale 1), then the legend in rows of
/// `LEGEND_ROW` pixels and columns of `LEGEND_COLUMN` (labels at scale 2).
const AXIS_LINE: usize = 14;
const LEGEND_ROW: usize = 18;
const LEGEND_COLUMN: usize = 206;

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

/// (label, colour) of each boundary, in legend order. A network's entry is its certified
/// set: W_ω2, or W_ω2 ∪ E_c2 under the lemma outside E_c2 (the SVG's text says which).
const ENTRIES: [(&str, Rgb); 6] = [
    ("empirical DOA", [200, 235, 200]),
    ("safe set X", [220, 30, 30]),
    ("E_c1", [240, 150, 20]),
    ("E_c2", [0, 0, 0]),
    ("nominal NN set", [30, 90, 220]),
    ("robust NN set", [200, 0, 200]),
];

pub fn write_roa_plots(out: &Path, sets: &RoaSets, quick: bool) -> Result<(), String> {
    let p = sets.problem;
    let pairs = panel_axes(p.n());
    let width = pairs.len() * (PX + GAP) + GAP;
    let columns = ((width - GAP) / LEGEND_COLUMN).max(1);
    let legend_top = GAP + PX + AXIS_LINE;
    let height = legend_top + ENTRIES.len().div_ceil(columns) * LEGEND_ROW + GAP;
    let mut img = Raster::new(width, height, [255, 255, 255]);
    for (k, &axes) in pairs.iter().enumerate() {
        let x0 = GAP + k * (PX + GAP);
        draw_panel(&mut img, x0, GAP, sets, axes, quick)?;
        img.text(x0, GAP + PX + 4, &axis_note(p, axes), [60, 60, 60], 1);
    }
    for (k, (label, colour)) in ENTRIES.iter().enumerate() {
        let (x0, y0) = (GAP + (k % columns) * LEGEND_COLUMN, legend_top + (k / columns) * LEGEND_ROW);
        for y in y0 + 1..y0 + 13 {
            (x0..x0 + 20).for_each(|x| img.set(x, y, *colour));
        }
        img.text(x0 + 26, y0, label, [0, 0, 0], 2);
    }
    let name = format!("roa_{}", sets.ellipsoid.scenario);
    let png = out.join(format!("{name}.png"));
    img.save_png(&png).map_err(super::write_error(out))?;
    let bytes = std::fs::read(&png).map_err(super::write_error(out))?;
    super::write_text(out, &format!("{name}.svg"), &svg(sets, img.width, img.height, &bytes))
}

/// The raster embedded (its axis lines and legend included), and below it each legend
/// entry again in text with what it stands for: the levels and volumes.
fn svg(sets: &RoaSets, w: usize, h: usize, png: &[u8]) -> String {
    let legend_h = 20 * ENTRIES.len() + 10;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{}\" font-family=\"sans-serif\" font-size=\"13\">\n",
        h + legend_h
    );
    s.push_str(&format!(
        "<image x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\" href=\"data:image/png;base64,{}\"/>\n",
        crate::report::base64(png)
    ));
    let (e, n) = (sets.ellipsoid, sets.neural);
    let level = |r: &NeuralRoa| match r.omega2 {
        Some(_) if r.certified => format!("{}, {:.4} of X_v", r.levels_text(), r.volume_fraction.value),
        _ => "not certified".into(),
    };
    let notes = [
        "simulation, not proof".to_string(),
        "g(x) < 1".into(),
        format!("c1 = {:.4e}", e.c1),
        format!("c2 = {:.4e}, {:.4} of X_v", e.c2, e.volume_fraction_c2.value),
        level(&n[0]),
        level(&n[1]),
    ];
    for (k, ((label, [r, g, b]), note)) in ENTRIES.iter().zip(&notes).enumerate() {
        let y = h + 10 + 20 * k;
        s.push_str(&format!("<rect x=\"{GAP}\" y=\"{y}\" width=\"28\" height=\"12\" fill=\"rgb({r},{g},{b})\"/>\n"));
        let text = xml_text(&format!("{label}: {note}"));
        s.push_str(&format!("<text x=\"{}\" y=\"{}\">{text}</text>\n", GAP + 36, y + 11));
    }
    s.push_str("</svg>\n");
    s
}

/// `text` with the characters XML reserves escaped ("g(x) < 1" would end the SVG's text).
fn xml_text(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// The axes (right, up) of each panel: every pair i < j, or (0, 0) for one state, where the
/// vertical axis repeats the horizontal one's slice.
fn panel_axes(n: usize) -> Vec<(usize, usize)> {
    match n {
        1 => vec![(0, 0)],
        _ => (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).collect(),
    }
}

/// What a panel's axes show, e.g. "x1 in [-3.000, 3.000] (right), x2 in [-3.000, 3.000] (up)".
fn axis_note(p: &Problem, (i, j): (usize, usize)) -> String {
    let range = |k: usize| format!("{} in [{:.3}, {:.3}]", p.states[k], p.verify[k][0], p.verify[k][1]);
    match i == j {
        true => format!("{} (right)", range(i)),
        false => format!("{} (right), {} (up)", range(i), range(j)),
    }
}

/// One panel at (x0, y0): axes (i, j) of X_v, the other coordinates 0.
fn draw_panel(
    img: &mut Raster,
    x0: usize,
    y0: usize,
    sets: &RoaSets,
    axes: (usize, usize),
    quick: bool,
) -> Result<(), String> {
    let p = sets.problem;
    let (n, xv) = (p.n(), p.verify.clone());
    let point = |u: f64, v: f64| {
        let mut x = vec![0.0; n];
        x[axes.1] = xv[axes.1][0] + (xv[axes.1][1] - xv[axes.1][0]) * v;
        // (Set last: where both axes are the one state, the panel's rows repeat each other.)
        x[axes.0] = xv[axes.0][0] + (xv[axes.0][1] - xv[axes.0][0]) * u;
        x
    };
    // Background: the empirical DOA on a coarse grid of the slice.
    let side = if quick { 40 } else { 100 };
    let grid: Vec<Vec<f64>> = (0..side * side)
        .map(|k| point(((k % side) as f64 + 0.5) / side as f64, ((k / side) as f64 + 0.5) / side as f64))
        .collect();
    let doa: Vec<bool> = super::empirical_doa_at(sets.scenario, &grid, &|| {}).iter().map(|o| o.in_x_and_xv).collect();

    let nu = Tape::compile(&[sets.ellipsoid.nu.expr(&p.states)?], p.n());
    let safe = (!p.safe.is_empty()).then(|| Tape::compile(&p.safe, p.n()));
    let e = sets.ellipsoid;
    let (c1, c2) = (e.c1, e.c2);
    let coordinates =
        [0, 1].map(|k| super::neural::LevelCoordinates::new(p, sets.networks[k], e, sets.neural[k].lemma));
    let coordinates = coordinates.into_iter().collect::<Result<Vec<_>, String>>()?;
    // Per pixel: [unsafe, E_c1, E_c2, W nominal, W robust].
    let masks: Vec<[bool; 5]> = (0..PX * PX)
        .into_par_iter()
        .map(|k| {
            let (px, py) = (k % PX, PX - 1 - k / PX);
            let x = point((px as f64 + 0.5) / PX as f64, (py as f64 + 0.5) / PX as f64);
            let v: f64 = nu.eval_one(&x);
            let unsafe_ = safe.as_ref().is_some_and(|g| !g.eval_vec::<f64>(&x).iter().all(|&g| g < 1.0));
            // (`contains` is false where nothing is certified: no network evaluation there.)
            let r = &sets.neural;
            let inside = |k: usize| {
                r[k].certified && {
                    let (value, nu) = coordinates[k].with_nu(&x, v);
                    r[k].contains(value, nu, c2)
                }
            };
            [unsafe_, v <= c1, v <= c2, inside(0), inside(1)]
        })
        .collect();
    for (k, mask) in masks.iter().enumerate() {
        let (px, py) = (k % PX, k / PX);
        let (gx, gy) = (px * side / PX, (PX - 1 - py) * side / PX);
        if doa[gy * side + gx] {
            img.set(x0 + px, y0 + py, ENTRIES[0].1);
        }
        if mask[0] {
            img.blend(x0 + px, y0 + py, [128, 128, 128], 0.5);
        }
    }
    for (m, entry) in (0..5).zip(1..) {
        for k in 0..PX * PX {
            let (px, py) = (k % PX, k / PX);
            let here = masks[k][m];
            let edge = (px + 1 < PX && masks[k + 1][m] != here) || (py + 1 < PX && masks[k + PX][m] != here);
            if edge {
                for (dx, dy) in [(0, 0), (1, 0), (0, 1)] {
                    img.set(x0 + px + dx, y0 + py + dy, ENTRIES[entry].1);
                }
            }
        }
    }
    for t in 0..PX {
        for (a, b) in [(t, 0), (t, PX - 1), (0, t), (PX - 1, t)] {
            img.set(x0 + a, y0 + b, [90, 90, 90]);
        }
    }
    Ok(())
}
