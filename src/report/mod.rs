//! Output files: CSV, JSON, PNG.

pub mod raster;

use crate::problem::expr::Tape;
use crate::problem::Problem;
use raster::{viridis, Raster};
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

/// A 2-D heat map of values on a `side × side` grid over `bx` (row 0 at the bottom), with
/// the unsafe region greyed and the boundary of the safe set drawn in red. A colour bar
/// (0 at the bottom, 1 at the top) runs down the right edge.
pub fn write_heat_map(
    path: &Path,
    problem: &Problem,
    bx: &[[f64; 2]],
    side: usize,
    grid_values: &[f64],
) -> std::io::Result<()> {
    const PX: usize = 512;
    const BAR: usize = 24;
    let mut img = Raster::new(PX + BAR + 8, PX, [255, 255, 255]);
    let g = (!problem.safe.is_empty()).then(|| Tape::compile(&problem.safe, problem.n()));
    let mut unsafe_px = vec![false; PX * PX];
    for py in 0..PX {
        for px in 0..PX {
            let (gx, gy) = (px * side / PX, (PX - 1 - py) * side / PX);
            img.set(px, py, viridis(grid_values[gy * side + gx]));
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
    for py in 0..PX {
        for px in 0..PX {
            let u = unsafe_px[py * PX + px];
            if u {
                img.blend(px, py, [128, 128, 128], 0.6);
            }
            let edge = (px + 1 < PX && unsafe_px[py * PX + px + 1] != u)
                || (py + 1 < PX && unsafe_px[(py + 1) * PX + px] != u);
            if edge {
                img.set(px, py, [220, 30, 30]);
            }
        }
    }
    for py in 0..PX {
        let c = viridis(1.0 - py as f64 / (PX - 1) as f64);
        for bxp in 0..BAR {
            img.set(PX + 8 + bxp, py, c);
        }
    }
    img.save_png(path)
}
