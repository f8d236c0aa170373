//! Output files: CSV, JSON, PNG.

pub mod font;
pub mod raster;

use crate::nn::train::CurvePoint;
use crate::problem::expr::Tape;
use crate::problem::Problem;
use raster::{viridis, Raster, Rgb};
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

/// Heat-map panel size in pixels, and the colour bar's width.
const PX: usize = 512;
const BAR: usize = 24;
/// Room right of the colour bar for its labels.
const BAR_LABELS: usize = 22;

/// A 2-D heat map of values on a `side × side` grid over `bx` (row 0 at the bottom), with
/// the unsafe region greyed and the boundary of the safe set drawn in red. A colour bar
/// (0 at the bottom, 1 at the top, labelled) runs down the right edge.
pub fn write_heat_map(
    path: &Path,
    problem: &Problem,
    bx: &[[f64; 2]],
    side: usize,
    grid_values: &[f64],
) -> std::io::Result<()> {
    let mut img = Raster::new(PX + BAR + 8 + BAR_LABELS, PX, [255, 255, 255]);
    draw_panel(&mut img, 0, problem, bx, side, grid_values, &[]);
    draw_colour_bar(&mut img, PX + 8);
    img.save_png(path)
}

/// W̃_Ns (left) beside ω_nn (right) on the same grid of X_learn, each with the level sets
/// 0.1, 0.2, …, 0.9 drawn in white, and the colour bar at the right.
pub fn write_level_sets(
    path: &Path,
    problem: &Problem,
    side: usize,
    truth: &[f64],
    network: &[f64],
) -> std::io::Result<()> {
    let levels: Vec<f64> = (1..10).map(|k| k as f64 / 10.0).collect();
    let mut img = Raster::new(2 * PX + 16 + BAR + BAR_LABELS, PX, [255, 255, 255]);
    draw_panel(&mut img, 0, problem, &problem.learn, side, truth, &levels);
    draw_panel(&mut img, PX + 8, problem, &problem.learn, side, network, &levels);
    draw_colour_bar(&mut img, 2 * PX + 16);
    img.save_png(path)
}

/// One heat-map panel at horizontal offset `x0`: the values bilinearly interpolated between
/// cell centres, contours at `levels`, X's complement greyed and its boundary in red.
fn draw_panel(
    img: &mut Raster,
    x0: usize,
    problem: &Problem,
    bx: &[[f64; 2]],
    side: usize,
    grid_values: &[f64],
    levels: &[f64],
) {
    let g = (!problem.safe.is_empty()).then(|| Tape::compile(&problem.safe, problem.n()));
    let mut unsafe_px = vec![false; PX * PX];
    let mut band = vec![0usize; PX * PX];
    for py in 0..PX {
        for px in 0..PX {
            let v = interpolate(grid_values, side, px, PX - 1 - py);
            band[py * PX + px] = levels.iter().filter(|&&l| v >= l).count();
            img.set(x0 + px, py, viridis(v));
            if let Some(g) = &g {
                let x = [
                    bx[0][0] + (bx[0][1] - bx[0][0]) * (px as f64 + 0.5) / PX as f64,
                    bx[1][0] + (bx[1][1] - bx[1][0]) * ((PX - 1 - py) as f64 + 0.5) / PX as f64,
                ];
                let gv: Vec<f64> = g.eval_vec(&x);
                unsafe_px[py * PX + px] = !gv.iter().all(|&v| v < 1.0);
            }
        }
    }
    let edge = |grid: &dyn Fn(usize) -> bool, px: usize, py: usize| {
        let here = grid(py * PX + px);
        (px + 1 < PX && grid(py * PX + px + 1) != here) || (py + 1 < PX && grid((py + 1) * PX + px) != here)
    };
    for py in 0..PX {
        for px in 0..PX {
            let u = unsafe_px[py * PX + px];
            if u {
                img.blend(x0 + px, py, [128, 128, 128], 0.6);
            }
            if edge(&|i| band[i] % 2 == 1, px, py) {
                img.set(x0 + px, py, [255, 255, 255]);
            }
            if edge(&|i| unsafe_px[i], px, py) {
                img.set(x0 + px, py, [220, 30, 30]);
            }
        }
    }
}

/// The grid value at pixel (px, py) (py upwards), bilinear between cell centres.
fn interpolate(values: &[f64], side: usize, px: usize, py: usize) -> f64 {
    let coord = |p: usize| ((p as f64 + 0.5) * side as f64 / PX as f64 - 0.5).clamp(0.0, (side - 1) as f64);
    let (u, v) = (coord(px), coord(py));
    let (i, j) = ((u.floor() as usize).min(side.saturating_sub(2)), (v.floor() as usize).min(side.saturating_sub(2)));
    let (a, b) = (u - i as f64, v - j as f64);
    let at = |i: usize, j: usize| values[j.min(side - 1) * side + i.min(side - 1)];
    (1.0 - b) * ((1.0 - a) * at(i, j) + a * at(i + 1, j)) + b * ((1.0 - a) * at(i, j + 1) + a * at(i + 1, j + 1))
}

/// The colour scale from 0 (bottom) to 1 (top), labelled at 0, 0.5 and 1.
fn draw_colour_bar(img: &mut Raster, x0: usize) {
    for py in 0..PX {
        let c = viridis(1.0 - py as f64 / (PX - 1) as f64);
        for bxp in 0..BAR {
            img.set(x0 + bxp, py, c);
        }
    }
    let labels = [("1", 0), ("0.5", (PX - font::HEIGHT) / 2), ("0", PX - font::HEIGHT)];
    for (text, y) in labels {
        img.text(x0 + BAR + 3, y, text, [0, 0, 0], 1);
    }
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

/// The loss curve on a log scale: total (black), data term (blue), physics term (orange),
/// monotonicity term (green, where it is on), one grey line per decade (labelled at the
/// left), a dashed line where Adam hands over to L-BFGS, and a legend.
pub fn write_loss_plot(path: &Path, curve: &[CurvePoint]) -> std::io::Result<()> {
    const W: usize = 720;
    const H: usize = 400;
    const M: usize = 20;
    /// The left margin, wide enough for a decade's label ("1e-10").
    const LEFT: usize = 40;
    let mut img = Raster::new(W, H, [255, 255, 255]);
    type Series = (fn(&CurvePoint) -> f64, Rgb);
    let all: [(Series, &str); 4] = [
        ((|c| c.loss.data, [40, 90, 200]), "L_d (data)"),
        ((|c| c.loss.physics, [230, 120, 20]), "L_pi (physics)"),
        ((|c| c.loss.monotone, [30, 150, 60]), "L_m (monotone)"),
        ((|c| c.loss.total, [0, 0, 0]), "total"),
    ];
    // A term that is off (zero throughout) is neither drawn nor named.
    let (series, names): (Vec<Series>, Vec<&str>) =
        all.into_iter().filter(|((f, _), _)| curve.iter().any(|c| f(c) != 0.0)).unzip();
    let logs = curve.iter().flat_map(|c| series.iter().map(move |(f, _)| f(c))).filter(|v| *v > 0.0).map(f64::log10);
    let (lo, hi) = logs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if curve.is_empty() || !lo.is_finite() {
        return img.save_png(path);
    }
    let (lo, hi) = (lo.floor(), hi.ceil().max(lo.floor() + 1.0));
    let x_of = |k: usize| LEFT + (W - LEFT - M) * k / curve.len().max(2).saturating_sub(1);
    let y_of = |v: f64| {
        let t = ((v.max(1e-300).log10() - lo) / (hi - lo)).clamp(0.0, 1.0);
        (H - M) as f64 - t * (H - 2 * M) as f64
    };
    let grey = [150, 150, 150];
    for d in 0..=(hi - lo) as usize {
        let y = y_of(10f64.powf(lo + d as f64)).round() as usize;
        (LEFT..W - M).for_each(|x| img.set(x, y, [210, 210, 210]));
        img.text(4, y.saturating_sub(3), &format!("1e{}", lo as i64 + d as i64), grey, 1);
    }
    if let Some(k) = curve.iter().position(|c| c.optimiser == "lbfgs") {
        (M..H - M).filter(|y| y % 8 < 4).for_each(|y| img.set(x_of(k), y, grey));
        let label = "Adam | L-BFGS";
        img.text(x_of(k).saturating_sub(font::text_width(label, 1) / 2).max(LEFT), 6, label, grey, 1);
    }
    // The first and last iteration under the ends of the curve, "iteration" between them.
    let (first, last) = (curve[0].iteration.to_string(), curve[curve.len() - 1].iteration.to_string());
    img.text(LEFT, H - M + 4, &first, grey, 1);
    img.text((W - font::text_width("iteration", 1)) / 2, H - M + 4, "iteration", grey, 1);
    img.text(W - M - font::text_width(&last, 1), H - M + 4, &last, grey, 1);
    for (k, ((_, colour), name)) in series.iter().zip(names).enumerate() {
        let (x, y) = (W - M - 130, 4 + 12 * k);
        (x..x + 16).for_each(|x| img.set(x, y + 3, *colour));
        img.text(x + 22, y, name, [0, 0, 0], 1);
    }
    for (f, colour) in series {
        for (k, pair) in curve.windows(2).enumerate() {
            let (a, b) = ((x_of(k) as f64, y_of(f(&pair[0]))), (x_of(k + 1) as f64, y_of(f(&pair[1]))));
            img.line(a, b, colour);
        }
    }
    img.save_png(path)
}

/// Standard base64 (RFC 4648, with padding), for embedding PNGs in SVG.
pub fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn base64_matches_rfc_4648_vectors() {
        let cases =
            [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foob", "Zm9vYg=="), ("fooba", "Zm9vYmE=")];
        for (plain, encoded) in cases {
            assert_eq!(super::base64(plain.as_bytes()), encoded);
        }
    }
}
