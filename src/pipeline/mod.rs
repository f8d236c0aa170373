//! The stages in order, with progress bars and timings. So far: the value data and the
//! empirical DOA (`zubov simulate`).

mod ellipsoid;
pub mod train;

pub use ellipsoid::{ellipsoids, Ellipsoids};

use crate::lyapunov::initial_nu;
use crate::problem::expr::Expr;
use crate::problem::Problem;
use crate::report;
use crate::sim::{self, empirical_doa, halton_points, padded, uniform_points, value_data, Fraction, Kernel, Signals};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
use std::time::Instant;

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub fn progress_bar(len: usize, label: &str) -> ProgressBar {
    let bar = ProgressBar::new(len as u64);
    let style = ProgressStyle::with_template("{prefix:>14} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    bar.set_style(style);
    bar.set_prefix(label.to_string());
    bar
}

/// What `simulate` measured.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SimulateSummary {
    pub problem: String,
    pub data_points: usize,
    pub trajectories: usize,
    pub horizon: usize,
    pub mean_value: f64,
    /// Fraction of X_v whose every simulated trajectory stays in X ∩ X_v and converges.
    pub empirical_doa_fraction: Fraction,
    /// The same with the constraint X alone (X_v ignored).
    pub empirical_doa_fraction_x_only: Fraction,
    pub timings_s: Timings,
}

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Timings {
    pub value_data: f64,
    pub heat_map: f64,
    pub empirical_doa: f64,
    pub total: f64,
}

/// Heat-map grid side (points per axis).
fn heat_map_side(quick: bool) -> usize {
    if quick {
        24
    } else {
        48
    }
}

/// `zubov simulate`: value data at N_d points of X_learn, a heat map for 2-D problems, and
/// the empirical DOA fraction of X_v. Writes into `out`.
pub fn simulate(problem: &Problem, out: &Path, quick: bool) -> Result<SimulateSummary, String> {
    simulate_with_nu(problem, &initial_nu(problem)?, out, quick)
}

/// `simulate` with ν (named by `alpha`) already known, e.g. from the ellipsoid stage.
fn simulate_with_nu(problem: &Problem, nu: &Expr, out: &Path, quick: bool) -> Result<SimulateSummary, String> {
    let start = Instant::now();
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let mut timings = Timings::default();
    let points = uniform_points(&problem.learn, problem.train.data_points, problem.train.seed);
    let data = value_data_for(problem, nu, points, "value data");
    timings.value_data = data.seconds;
    let io = |e: std::io::Error| format!("cannot write into {}: {e}", out.display());
    report::write_value_csv(&out.join("value_data.csv"), problem, &data.points, &data.values).map_err(io)?;

    if problem.n() == 2 {
        let t = Instant::now();
        let side = heat_map_side(quick);
        let grid = value_data_for(problem, nu, grid_points(&problem.learn, side), "heat map");
        report::write_heat_map(&out.join("value.png"), problem, &problem.learn, side, &grid.values).map_err(io)?;
        timings.heat_map = t.elapsed().as_secs_f64();
    }

    let t = Instant::now();
    let (doa, doa_x) = empirical_doa_fractions(problem);
    timings.empirical_doa = t.elapsed().as_secs_f64();
    timings.total = start.elapsed().as_secs_f64();

    let summary = SimulateSummary {
        problem: problem.name.clone(),
        data_points: data.points.len(),
        trajectories: problem.value.trajectories,
        horizon: problem.value.horizon,
        mean_value: data.values.iter().sum::<f64>() / data.values.len().max(1) as f64,
        empirical_doa_fraction: doa,
        empirical_doa_fraction_x_only: doa_x,
        timings_s: timings,
    };
    let json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
    std::fs::write(out.join("simulate.json"), json).map_err(io)?;
    Ok(summary)
}

/// W̃_Ns at `points` with its computing time.
#[derive(Clone, Debug)]
pub struct ValueData {
    pub points: Vec<Vec<f64>>,
    pub values: Vec<f64>,
    pub seconds: f64,
}

/// W̃_Ns of `problem` (α naming `nu`) at `points`, with a progress bar labelled `label`.
pub fn value_data_for(problem: &Problem, nu: &Expr, points: Vec<Vec<f64>>, label: &str) -> ValueData {
    let t = Instant::now();
    let kernel = Kernel::new(problem, Some(&problem.alpha_expr(nu)));
    let v = &problem.value;
    let signals = padded(Signals::generate(v.signals, &problem.w_box, v.trajectories, v.horizon, v.seed));
    let values = with_bar(points.len(), label, |tick| value_data(&kernel, &signals, v.horizon, &points, tick));
    ValueData { points, values, seconds: t.elapsed().as_secs_f64() }
}

/// The empirical DOA (DESIGN §5) over Halton points of X_v: with X ∩ X_v, and with X alone.
pub fn empirical_doa_fractions(problem: &Problem) -> (Fraction, Fraction) {
    let d = &problem.doa;
    let kernel = Kernel::new(problem, None);
    let signals = padded(Signals::mixed(&problem.w_box, d.signals, d.horizon, problem.value.seed ^ 0xd0a));
    let points = halton_points(&problem.verify, d.points);
    let outcomes = with_bar(points.len(), "empirical DOA", |tick| {
        let criterion = sim::DoaCriterion { horizon: d.horizon, verify: &problem.verify, ball: d.ball };
        empirical_doa(&kernel, &signals, criterion, &points, tick)
    });
    let count = |f: fn(&sim::DoaOutcome) -> bool| outcomes.iter().filter(|o| f(o)).count();
    (Fraction::of(count(|o| o.in_x_and_xv), points.len()), Fraction::of(count(|o| o.in_x), points.len()))
}

/// Cell centres of a `side × side` grid over a 2-D box, row-major from the bottom row.
pub fn grid_points(bx: &[[f64; 2]], side: usize) -> Vec<Vec<f64>> {
    let coord = |[lo, hi]: [f64; 2], i: usize| lo + (hi - lo) * (i as f64 + 0.5) / side as f64;
    (0..side).flat_map(|j| (0..side).map(move |i| vec![coord(bx[0], i), coord(bx[1], j)])).collect()
}

fn with_bar<T>(len: usize, label: &str, work: impl FnOnce(&(dyn Fn() + Sync)) -> T) -> T {
    let bar = progress_bar(len, label);
    let tick = || bar.inc(1);
    let result = work(&tick);
    bar.finish_and_clear();
    result
}

/// Points for the Monte Carlo volume fractions.
fn volume_points(quick: bool) -> usize {
    if quick {
        100_000
    } else {
        1_000_000
    }
}

/// E_c1 and E_c2 under Scenario 1 (W reduced to its centre) and Scenario 2 (full W);
/// writes `e_c1_<scenario>.json`, `e_c2_<scenario>.json` and `ellipsoid.json` into `out`.
pub fn ellipsoid_stage(problem: &Problem, out: &Path, quick: bool) -> Result<Vec<Ellipsoids>, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let limits = crate::verify::Limits::default();
    let mut results = Vec::new();
    for (scenario, p) in [("nominal", problem.nominal()), ("robust", problem.clone())] {
        let bar = progress_bar(1, &format!("E_c2 {scenario}"));
        let e = ellipsoids(&p, scenario, &limits, volume_points(quick))?;
        bar.finish_and_clear();
        e.certificate_c1.save(&out.join(format!("e_c1_{scenario}.json")))?;
        e.certificate_c2.save(&out.join(format!("e_c2_{scenario}.json")))?;
        results.push(e);
    }
    let json = serde_json::to_string_pretty(&results).map_err(|e| e.to_string())?;
    std::fs::write(out.join("ellipsoid.json"), json)
        .map_err(|e| format!("cannot write into {}: {e}", out.display()))?;
    Ok(results)
}

/// `zubov run` so far: E_c1 and E_c2 under both scenarios, the value data and the empirical
/// DOA; writes `report.json` and `report.md` beside the stage outputs.
pub struct RunOutput {
    pub ellipsoids: Vec<Ellipsoids>,
    pub simulation: SimulateSummary,
    pub report: serde_json::Value,
}

pub fn run(problem: &Problem, out: &Path, quick: bool) -> Result<RunOutput, String> {
    let start = Instant::now();
    let ellipsoids = ellipsoid_stage(problem, out, quick)?;
    // The robust ν of the ellipsoid stage is the ν that `alpha` names: no second LMI.
    let sim = simulate_with_nu(problem, &ellipsoids[1].nu.expr(&problem.states)?, out, quick)?;
    let scenario = |e: &Ellipsoids| {
        serde_json::json!({
            "ellipsoid": {
                "certified": true,
                "method": e.method,
                "c1": e.c1,
                "c2": e.c2,
                "volume_fraction": e.volume_fraction_c2,
                "volume_fraction_c1": e.volume_fraction_c1,
                "certificate": format!("e_c2_{}.json", e.scenario),
            },
            "nominal_nn": {"certified": false, "note": "training is not built yet"},
            "robust_nn": {"certified": false, "note": "training is not built yet"},
        })
    };
    let verification: f64 = ellipsoids.iter().map(|e| e.timings_s.e_c1 + e.timings_s.e_c2).sum();
    let report = serde_json::json!({
        "problem": problem.name,
        "scenarios": {
            "nominal": scenario(&ellipsoids[0]),
            "robust": scenario(&ellipsoids[1]),
        },
        "empirical_doa_fraction": sim.empirical_doa_fraction,
        "empirical_doa_fraction_x_only": sim.empirical_doa_fraction_x_only,
        "timings_s": {
            "value_data": sim.timings_s.value_data,
            "training": null,
            "levels": null,
            "verification": verification,
            "total": start.elapsed().as_secs_f64(),
        },
    });
    let io = |e: std::io::Error| format!("cannot write into {}: {e}", out.display());
    std::fs::write(out.join("report.json"), serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?)
        .map_err(io)?;
    std::fs::write(out.join("report.md"), report_markdown(problem, &ellipsoids, &sim)).map_err(io)?;
    Ok(RunOutput { ellipsoids, simulation: sim, report })
}

fn report_markdown(problem: &Problem, ellipsoids: &[Ellipsoids], sim: &SimulateSummary) -> String {
    let f = |x: &Fraction| format!("{:.4} ± {:.4}", x.value, x.plus_minus);
    let mut md = format!("# {}\n\n{}\n\n", problem.name, problem.description);
    md.push_str("| scenario | method | c1 | c2 | volume of E_c2 in X_v | certificate | t E_c1 (s) | t E_c2 (s) |\n");
    md.push_str("|---|---|---|---|---|---|---|---|\n");
    for e in ellipsoids {
        md.push_str(&format!(
            "| {} | {} | {:.6e} | {:.6e} | {} | e_c2_{}.json | {:.3} | {:.3} |\n",
            e.scenario,
            e.method,
            e.c1,
            e.c2,
            f(&e.volume_fraction_c2),
            e.scenario,
            e.timings_s.e_c1,
            e.timings_s.e_c2
        ));
    }
    md.push_str(&format!(
        "\nEmpirical DOA: {} of X_v in X ∩ X_v ({} with X alone), {} points.\n\n",
        f(&sim.empirical_doa_fraction),
        f(&sim.empirical_doa_fraction_x_only),
        sim.empirical_doa_fraction.samples
    ));
    md.push_str(&format!(
        "Value data: {} points × {} trajectories × {} steps in {:.2} s (`value_data.csv`).\n",
        sim.data_points, sim.trajectories, sim.horizon, sim.timings_s.value_data
    ));
    if problem.n() == 2 {
        md.push_str("\n![value function](value.png)\n");
    }
    md.push_str("\nThe neural-network ROAs (training and their verification) are not built yet.\n");
    md
}
