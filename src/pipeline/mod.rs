//! The stages in order, with progress bars and timings: the ellipsoids, the value data and
//! the empirical DOA (`zubov simulate`), training, the neural ROAs, the reports of
//! `zubov run` and `zubov paper`.

mod ellipsoid;
pub mod memory;
pub mod neural;
pub mod paper;
mod plot;
pub mod train;

pub use ellipsoid::{ellipsoids, Ellipsoids};

use crate::lyapunov::initial_nu;
use crate::nn::Mlp;
use crate::problem::expr::Expr;
use crate::problem::{AlphaScale, Problem, SignalKind};
use crate::progress;
use crate::report;
use crate::sim::{
    self, empirical_doa, halton_points, uniform_points, value_data, Fraction, Kernel, Signals, ValueSpread,
};
use crate::verify::certificate::{check, Certificate};
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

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
    /// The faces of X_v outside X (`Problem::faces_outside_safe_set`) that the empirical DOA
    /// (with X alone) comes within `FACE_NEARNESS` of: each caps the certified sets.
    pub faces_outside_x_near_doa: Vec<String>,
    /// The axes on which X_v reaches beyond X_learn (`Problem::verify_beyond_learn`).
    pub verify_beyond_learn: Vec<String>,
    /// α as the value data used it (`nu` the initial Lyapunov function): the file's, or
    /// scaled (`alpha_scaling`).
    pub alpha: String,
    /// How α was scaled before the value data, where `[value] scale_alpha` asked for it.
    pub alpha_scaling: Option<AlphaScaling>,
    /// How the value data spread where the trajectories stay in X (`sim::ValueSpread`): a
    /// median near 0 or 1 says α's scale caps the certified sets.
    pub value_spread: ValueSpread,
    pub timings_s: Timings,
}

impl SimulateSummary {
    /// What the simulation says caps the certified sets before any network is trained: each
    /// axis on which X_v reaches beyond X_learn, each face of X_v outside X that the
    /// empirical DOA comes near, and value data crowding near 0 or 1 (`sim::ValueSpread`),
    /// with the factor on α that would centre them.
    pub fn warnings(&self) -> Vec<String> {
        let faces = self.faces_outside_x_near_doa.iter().map(|face| {
            format!(
                "the empirical DOA comes within {} % of the face {face} of the verification box, which lies \
                 outside the safe set X: no certified set contains a point of it, so sets stop short of it \
                 (docs/problem-file.md, \"The verification box\"); take [domain] verify a little inside",
                100.0 * FACE_NEARNESS
            )
        });
        let beyond = self.verify_beyond_learn.iter().map(|axis| {
            format!(
                "the verification box reaches beyond the learning box ({axis}): the network is trained on \
                 [domain] learn only and extrapolates outside it, so its level sets there are guesses"
            )
        });
        beyond.chain(faces).chain(self.spread_warning()).collect()
    }

    fn spread_warning(&self) -> Option<String> {
        let v = &self.value_spread;
        if v.is_well_spread() {
            return None;
        }
        let why = if v.median > 0.5 {
            format!(
                "{:.0} % of them at or above {}: the network can hardly tell the DOA from its outside, where W = 1",
                100.0 * v.saturated_fraction,
                sim::spread::SATURATED
            )
        } else {
            "the values inside the DOA lie below a network's error, and W jumps to 1 at its edge".to_string()
        };
        let said = format!("the median W where the trajectories stay in X is {:.3}; {why}", v.median);
        let factor = v.rounded_factor();
        if !factor.is_finite() {
            return Some(said);
        }
        Some(format!(
            "{said}, which caps the certified sets. Multiplying alpha by {factor} would move the median to about \
             0.5 (W becomes 1 - (1 - W)^{factor}): alpha = \"{factor}*({})\" (docs/problem-file.md, \"The scale of alpha\")",
            self.alpha
        ))
    }
}

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Timings {
    /// From the stage's start to its value data: ν (for `simulate`, the LMI) and α's pilot.
    pub setup: f64,
    pub value_data: f64,
    pub heat_map: f64,
    pub empirical_doa: f64,
    pub total: f64,
}

/// The two scenarios of paper §VII-A: Scenario 1 (`nominal`, W reduced to its centre) and
/// Scenario 2 (`robust`, the full W).
fn scenarios(problem: &Problem) -> [(&'static str, Problem); 2] {
    [("nominal", problem.nominal()), ("robust", problem.clone())]
}

/// Whether `problem`'s results may be written into `out`: not where it holds another
/// problem's (a report, a summary or a certificate naming another problem), which they
/// would replace. A run of the same problem replaces its own results.
pub fn claim_folder(out: &Path, problem: &str) -> Result<(), String> {
    match results_in(out) {
        Some((other, file)) if other != problem => Err(format!(
            "{} holds the results of problem `{other}` ({}): give --force to write `{problem}`'s over them, or \
             --out another folder",
            out.display(),
            file.display()
        )),
        _ => Ok(()),
    }
}

/// The problem whose results the folder holds, with the file that names it: the first JSON
/// file of it (in name order) whose `problem` is a name, or a certificate's problem.
fn results_in(out: &Path) -> Option<(String, std::path::PathBuf)> {
    let mut files: Vec<std::path::PathBuf> = std::fs::read_dir(out)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    files.into_iter().find_map(|file| {
        let value: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&file).ok()?).ok()?;
        let problem = &value["problem"];
        let name = problem.as_str().or_else(|| problem["name"].as_str())?;
        Some((name.to_string(), file))
    })
}

/// Create the output folder.
fn create_out(out: &Path) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))
}

/// The error of a failed write into `out`.
fn write_error(out: &Path) -> impl Fn(std::io::Error) -> String + '_ {
    move |e| format!("cannot write into {}: {e}", out.display())
}

/// `text` into `out/name`.
fn write_text(out: &Path, name: &str, text: &str) -> Result<(), String> {
    std::fs::write(out.join(name), text).map_err(write_error(out))
}

/// `value` as pretty JSON into `out/name`.
fn write_json<T: serde::Serialize>(out: &Path, name: &str, value: &T) -> Result<(), String> {
    write_text(out, name, &serde_json::to_string_pretty(value).map_err(|e| e.to_string())?)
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
    memory::check(problem)?;
    let start = Instant::now();
    let nu = initial_nu(problem)?;
    let (problem, scaling) = centre_alpha(problem, || Ok(nu.clone()))?;
    Ok(simulate_with_nu(&problem, &nu, scaling, out, quick, start)?.0)
}

/// What `centre_alpha` decided: the factor on α (1 where it kept α's scale), the pilot's
/// size and median W̃ before it, and why, in words.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AlphaScaling {
    pub factor: f64,
    pub pilot_points: usize,
    pub pilot_median: f64,
    pub reason: String,
}

/// The most points of the pilot value data that choose α's factor.
const PILOT_POINTS: usize = 1000;

/// The problem with α multiplied by the factor that moves the median W̃ of a pilot sample to
/// about 0.5 (`ValueSpread::alpha_factor`, three digits) where `[value] scale_alpha` asks for
/// it: by default where the pilot's values crowd (median outside [0.1, 0.9]), always with
/// `scale_alpha = true`; with `false` the problem as it is, and no pilot. The pilot: W̃ with
/// `nu` (the robust one, as `simulate`, `train` and `run` use it, so all three choose the
/// same factor) at up to `PILOT_POINTS` uniform points of X_learn drawn apart from the
/// training's. A pilot of which no sample stays in X keeps α's scale.
pub fn centre_alpha(
    problem: &Problem,
    nu: impl FnOnce() -> Result<Expr, String>,
) -> Result<(Problem, Option<AlphaScaling>), String> {
    let mode = problem.value.scale_alpha;
    if mode == AlphaScale::Keep {
        return Ok((problem.clone(), None));
    }
    let count = PILOT_POINTS.min(problem.train.data_points);
    let points = uniform_points(&problem.learn, count, problem.train.seed ^ 0x9170);
    let spread = ValueSpread::of(&value_data_for(problem, &nu()?, points, "alpha's scale")?.values);
    let median = format!("median W {:.3} where the trajectories stay in X, at {count} pilot points", spread.median);
    let factor = Some(spread.rounded_factor()).filter(|f| spread.staying > 0 && f.is_finite());
    let (factor, reason) = match factor {
        None => (1.0, format!("kept at its scale: no trajectory stays in X at {count} pilot points")),
        Some(_) if mode == AlphaScale::Auto && spread.is_well_spread() => {
            (1.0, format!("kept at its scale: the values are well spread, {median}, inside [0.1, 0.9]"))
        }
        Some(factor) => (factor, format!("multiplied by {factor} to centre the value data: {median}")),
    };
    let mut scaled = problem.clone();
    scaled.value.scale_alpha = AlphaScale::Keep;
    if factor != 1.0 {
        scaled.value.alpha = Expr::mul(Expr::num(factor), problem.value.alpha.clone());
        scaled.value.alpha_text = format!("{factor}*({})", problem.value.alpha_text);
    }
    eprintln!("alpha {reason}: alpha = \"{}\"", scaled.value.alpha_text);
    Ok((scaled, Some(AlphaScaling { factor, pilot_points: count, pilot_median: spread.median, reason })))
}

/// `simulate` with ν (named by `alpha`) already known, e.g. from the ellipsoid stage, for a
/// stage that started at `start` (its `timings_s.total` counts from there). Also returns the
/// value data, which robust training reuses.
fn simulate_with_nu(
    problem: &Problem,
    nu: &Expr,
    alpha_scaling: Option<AlphaScaling>,
    out: &Path,
    quick: bool,
    start: Instant,
) -> Result<(SimulateSummary, Simulated), String> {
    let mut timings = Timings { setup: start.elapsed().as_secs_f64(), ..Timings::default() };
    create_out(out)?;
    let points = uniform_points(&problem.learn, problem.train.data_points, problem.train.seed);
    let data = value_data_for(problem, nu, points, "value data")?;
    timings.value_data = data.seconds;
    report::write_value_csv(&out.join("value_data.csv"), problem, &data.points, &data.values)
        .map_err(write_error(out))?;

    let grid = if problem.n() == 2 {
        let t = Instant::now();
        let side = heat_map_side(quick);
        let grid = value_data_for(problem, nu, grid_points(&problem.learn, side), "heat map")?;
        report::write_heat_map(&out.join("value"), problem, side, &grid.values)?;
        timings.heat_map = t.elapsed().as_secs_f64();
        Some(grid)
    } else {
        None
    };

    let t = Instant::now();
    let doa = empirical_doa_of(problem, "empirical DOA");
    timings.empirical_doa = t.elapsed().as_secs_f64();
    timings.total = start.elapsed().as_secs_f64();

    let summary = SimulateSummary {
        problem: problem.name.clone(),
        data_points: data.points.len(),
        trajectories: problem.value.trajectories,
        horizon: problem.value.horizon,
        mean_value: data.values.iter().sum::<f64>() / data.values.len().max(1) as f64,
        empirical_doa_fraction: doa.in_x_and_xv,
        empirical_doa_fraction_x_only: doa.in_x,
        faces_outside_x_near_doa: doa.faces_reached.iter().map(|f| f.to_string()).collect(),
        verify_beyond_learn: problem.verify_beyond_learn(),
        alpha: problem.value.alpha_text.clone(),
        alpha_scaling,
        value_spread: ValueSpread::of(&data.values),
        timings_s: timings,
    };
    write_json(out, "simulate.json", &summary)?;
    Ok((summary, Simulated { data, grid }))
}

/// Value data already computed for a problem: at the N_d training points of X_learn, and on
/// the heat-map grid (2-D problems).
pub struct Simulated {
    pub data: ValueData,
    pub grid: Option<ValueData>,
}

/// W̃_Ns at `points` with its computing time.
#[derive(Clone, Debug)]
pub struct ValueData {
    pub points: Vec<Vec<f64>>,
    pub values: Vec<f64>,
    pub seconds: f64,
}

/// W̃_Ns of `problem` (α naming `nu`) at `points`, with a progress bar labelled `label`.
pub fn value_data_for(problem: &Problem, nu: &Expr, points: Vec<Vec<f64>>, label: &str) -> Result<ValueData, String> {
    let t = Instant::now();
    let alpha = problem.alpha_expr(nu);
    check_alpha_positive(problem, &alpha, &points)?;
    let kernel = Kernel::new(problem, Some(&alpha));
    let v = &problem.value;
    // The signals are drawn inside the stage, so that its progress shows while they are.
    let values = with_bar(points.len(), label, |tick| {
        let signals = Signals::generate(v.signals, &problem.w_box, v.trajectories, v.horizon, v.seed, sim::LANES);
        value_data(&kernel, &signals, v.horizon, &points, tick)
    });
    Ok(ValueData { points, values, seconds: t.elapsed().as_secs_f64() })
}

/// An error at the first of `points` other than the origin where α ≤ 0 (or undefined): the
/// value data take the largest α over the trajectories at each step and never less than 0,
/// so such an α would silently count as 0, and W̃ would stay 0 where trajectories converge.
fn check_alpha_positive(problem: &Problem, alpha: &Expr, points: &[Vec<f64>]) -> Result<(), String> {
    let tape = crate::problem::expr::Tape::compile(std::slice::from_ref(alpha), problem.n());
    let away_from_origin = points.iter().filter(|x| x.iter().any(|&c| c != 0.0));
    match away_from_origin.map(|x| (x, tape.eval_one::<f64>(x))).find(|(_, a)| !(*a > 0.0)) {
        None => Ok(()),
        Some((x, a)) => Err(format!(
            "{}: [value] alpha = \"{}\" is {a:.4e} at x = ({}): alpha must be positive away from the origin \
             (paper §V), e.g. a positive multiple of nu",
            problem.value.alpha_at,
            problem.value.alpha_text,
            x.iter().map(|c| format!("{c:.4}")).collect::<Vec<_>>().join(", ")
        )),
    }
}

/// How near (a fraction of the axis's width) a DOA point must come to a face of X_v outside
/// X for the face to be reported.
pub const FACE_NEARNESS: f64 = 0.01;

/// The empirical DOA (docs/method.md, "Empirical DOA") over Halton points of X_v.
pub struct EmpiricalDoa {
    /// With X ∩ X_v, and with X alone.
    pub in_x_and_xv: Fraction,
    pub in_x: Fraction,
    /// The faces of X_v outside X that a point of the DOA with X alone comes near.
    pub faces_reached: Vec<crate::problem::Face>,
}

/// The empirical DOA of `problem`, its progress shown under `label`.
pub fn empirical_doa_of(problem: &Problem, label: &str) -> EmpiricalDoa {
    let points = halton_points(&problem.verify, problem.doa.points);
    let outcomes = with_bar(points.len(), label, |tick| empirical_doa_at(problem, &points, tick));
    let count = |f: fn(&sim::DoaOutcome) -> bool| outcomes.iter().filter(|o| f(o)).count();
    let inside: Vec<&Vec<f64>> = points.iter().zip(&outcomes).filter(|(_, o)| o.in_x).map(|(x, _)| x).collect();
    let near = |face: &crate::problem::Face| {
        let [lo, hi] = problem.verify[face.axis];
        inside.iter().any(|x| (x[face.axis] - face.at).abs() <= FACE_NEARNESS * (hi - lo))
    };
    EmpiricalDoa {
        in_x_and_xv: Fraction::of(count(|o| o.in_x_and_xv), points.len()),
        in_x: Fraction::of(inside.len(), points.len()),
        faces_reached: problem.faces_outside_safe_set().into_iter().filter(near).collect(),
    }
}

/// The empirical DOA's verdict at each point: `problem`'s `[doa]` settings and signal mix.
fn empirical_doa_at(problem: &Problem, points: &[Vec<f64>], tick: &(dyn Fn() + Sync)) -> Vec<sim::DoaOutcome> {
    let d = &problem.doa;
    let kernel = Kernel::new(problem, None);
    let signals = Signals::generate(
        SignalKind::Mixed,
        &problem.w_box,
        d.signals,
        d.horizon,
        problem.value.seed ^ 0xd0a,
        sim::LANES,
    );
    let criterion = sim::DoaCriterion { horizon: d.horizon, verify: &problem.verify, ball: d.ball };
    empirical_doa(&kernel, &signals, criterion, points, tick)
}

/// Points of one certified set simulated like the empirical DOA (the scenario's `[doa]`
/// signals and horizon): a refutation attempt, not part of any proof. A point whose
/// trajectories do not all stay in X ∩ X_v and converge contradicts the certificate — or
/// the horizon is too short for it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SimulationCheck {
    pub points: usize,
    pub signals: usize,
    pub horizon: usize,
    pub failures: usize,
    pub first_failure: Option<Vec<f64>>,
}

/// `simulation_check` on every certified set of every scenario: E_c2, and W_ω2 of each
/// certified network (`roas` in scenario order), each on the sample its volume kept.
fn simulate_certified_sets(
    scenario_problems: &[Problem],
    ellipsoids: &mut [Ellipsoids],
    roas: &mut [neural::NeuralRoa],
    tick: &(dyn Fn() + Sync),
) {
    for (k, (p, e)) in scenario_problems.iter().zip(ellipsoids.iter_mut()).enumerate() {
        e.simulation = Some(simulation_check(p, &e.sample_c2));
        tick();
        for r in roas[2 * k..2 * k + 2].iter_mut().filter(|r| r.certified) {
            r.simulation = Some(simulation_check(p, &r.sample));
        }
        tick();
    }
}

/// Points of each certified set that `simulation_check` simulates.
pub const SIMULATED_POINTS: usize = 200;

/// The fraction of the volume `points` in a set (`hits`: whether each is in it) and the
/// set's first `SIMULATED_POINTS` of them, for `simulation_check`: one membership test per
/// point serves both.
fn fraction_and_sample(points: &[Vec<f64>], hits: impl Iterator<Item = bool>) -> (Fraction, Vec<Vec<f64>>) {
    let inside: Vec<&Vec<f64>> = points.iter().zip(hits).filter(|(_, h)| *h).map(|(x, _)| x).collect();
    let sample = inside.iter().take(SIMULATED_POINTS).map(|x| x.to_vec()).collect();
    (Fraction::of(inside.len(), points.len()), sample)
}

/// Simulate `points` of a certified set (the first Halton points of X_v in it).
pub fn simulation_check(problem: &Problem, points: &[Vec<f64>]) -> SimulationCheck {
    let outcomes = empirical_doa_at(problem, points, &|| {});
    let failed: Vec<&Vec<f64>> = points.iter().zip(&outcomes).filter(|(_, o)| !o.in_x_and_xv).map(|(x, _)| x).collect();
    SimulationCheck {
        points: points.len(),
        signals: problem.doa.signals,
        horizon: problem.doa.horizon,
        failures: failed.len(),
        first_failure: failed.first().map(|x| x.to_vec()),
    }
}

/// Cell centres of a `side × side` grid over a 2-D box, row-major from the bottom row: the
/// nodes of the heat maps' `report::figure::Grid`, which draws values at them.
pub fn grid_points(bx: &[[f64; 2]], side: usize) -> Vec<Vec<f64>> {
    report::figure::Grid::square(bx[0], bx[1], side).nodes().into_iter().map(|(x, y)| vec![x, y]).collect()
}

fn with_bar<T>(len: usize, label: &str, work: impl FnOnce(&(dyn Fn() + Sync)) -> T) -> T {
    let bar = progress::bar(len, label);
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

/// One scenario's E_c1 and E_c2 (`ellipsoids`), with a progress line that says how long
/// they may take while they run: `[initial] budget` at most each (E_c1's box proofs, E_c2's
/// bisection).
fn ellipsoids_in_progress(problem: &Problem, scenario: &str, quick: bool) -> Result<Ellipsoids, String> {
    let bar = progress::bar(1, &format!("E_c2 {scenario}"));
    bar.set_message(format!("E_c1's proofs and E_c2's bisection, at most {} s each", problem.initial_budget));
    let e = ellipsoids(problem, scenario, &crate::verify::Limits::default(), volume_points(quick));
    bar.set_message(String::new());
    bar.finish_and_clear();
    e
}

/// E_c1 and E_c2 under Scenario 1 (W reduced to its centre) and Scenario 2 (full W);
/// writes `e_c1_<scenario>.json`, `e_c2_<scenario>.json` and `ellipsoid.json` into `out`.
pub fn ellipsoid_stage(problem: &Problem, out: &Path, quick: bool) -> Result<Vec<Ellipsoids>, String> {
    create_out(out)?;
    let mut results: Vec<Ellipsoids> = Vec::new();
    for (scenario, p) in scenarios(problem) {
        let mut e = ellipsoids_in_progress(&p, scenario, quick)?;
        // A warning about ν on X_v holds for both scenarios: said once.
        for warning in e.warnings.iter().filter(|w| !results.iter().any(|r| r.warnings.contains(w))) {
            eprintln!("warning: {warning}");
        }
        e.check_c1 = Some(save_checked(&e.certificate_c1, &out.join(format!("e_c1_{scenario}.json")))?);
        e.check_c2 = Some(save_checked(&e.certificate_c2, &out.join(format!("e_c2_{scenario}.json")))?);
        results.push(e);
    }
    write_json(out, "ellipsoid.json", &results)?;
    Ok(results)
}

/// A certificate this run wrote, read back from its file and re-verified by `zubov check`
/// (the run's own proofs are not taken on its word).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Rechecked {
    pub file: String,
    pub leaves: usize,
    pub seconds: f64,
}

/// Write `cert` to `path`, read it back and check it. A certificate that fails is a bug in
/// zubov itself, so the run stops with an error instead of reporting the set.
pub fn save_checked(cert: &Certificate, path: &Path) -> Result<Rechecked, String> {
    cert.save(path)?;
    let checked = check(&Certificate::load(path)?).map_err(|e| {
        format!("{}: `zubov check` rejects the certificate this run just wrote (a bug in zubov): {e}", path.display())
    })?;
    let file = path.file_name().map_or_else(String::new, |f| f.to_string_lossy().into_owned());
    Ok(Rechecked { file, leaves: checked.leaves, seconds: checked.seconds })
}

/// What `zubov run` produced.
pub struct RunOutput {
    pub ellipsoids: Vec<Ellipsoids>,
    pub simulation: SimulateSummary,
    pub trainings: Vec<train::TrainSummary>,
    /// Scenario 1 (nominal, robust NN), then Scenario 2 (nominal, robust NN).
    pub neural: Vec<neural::NeuralRoa>,
    pub report: serde_json::Value,
    pub total_seconds: f64,
}

/// `zubov train`: the training stage alone. With `[train] restarts` > 1 the networks are
/// compared as `run` compares them, and with `[train] refine` the network is refined on the
/// counterexamples `run` would meet, against this mode's E_c2, which is computed for that
/// (and not written).
pub fn train_alone(problem: &Problem, mode: train::Mode, out: &Path, quick: bool) -> Result<train::Trained, String> {
    memory::check(problem)?;
    // α's scale from the robust ν, as `simulate` and `run` choose it, for either mode.
    let (problem, _) = centre_alpha(problem, || train::Mode::Robust.nu(problem))?;
    let problem = &problem;
    if mode.restarts(problem) == 1 && problem.train.refine.rounds == 0 {
        return train::train_stage(problem, mode, &mode.nu(problem)?, None, train::Guidance::default(), out, quick);
    }
    let (name, scenario) = scenarios(problem).into_iter().nth(mode.scenario()).expect("two scenarios");
    let e = ellipsoids_in_progress(&scenario, name, quick)?;
    train_scored(problem, mode, (&scenario, &e), None, &Verified::default(), out, quick)
}

/// The restarts' verifications, by network: scoring a restart verifies it under its mode's
/// scenario, and `run` takes the kept network's from here instead of verifying it again.
#[derive(Default)]
struct Verified(Mutex<Vec<(Mlp, neural::NeuralRoa)>>);

impl Verified {
    /// The list; a panic elsewhere while it was held leaves it as it was, still usable.
    fn done(&self) -> std::sync::MutexGuard<'_, Vec<(Mlp, neural::NeuralRoa)>> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn push(&self, omega: &Mlp, roa: neural::NeuralRoa) {
        self.done().push((omega.clone(), roa));
    }

    fn take(&self, method: &str, scenario: &str, omega: &Mlp) -> Option<neural::NeuralRoa> {
        let mut done = self.done();
        let at = done.iter().position(|(net, r)| r.method == method && r.scenario == scenario && net == omega)?;
        Some(done.swap_remove(at).1)
    }
}

/// The training stage of `mode`, with α from `e`'s ν, and restarts scored and the network
/// refined against `e` under `scenario`, the mode's own; each restart's verification goes into
/// `verified`.
fn train_scored(
    problem: &Problem,
    mode: train::Mode,
    (scenario, e): (&Problem, &Ellipsoids),
    known: Option<Simulated>,
    verified: &Verified,
    out: &Path,
    quick: bool,
) -> Result<train::Trained, String> {
    let settings = neural::NeuralSettings::new(scenario, quick);
    // The score is the certified volume. Why not the sampled levels alone, which save the
    // verification: the verified ω2 can stop well below the sampled ω̄2 (the decrease fails
    // where sampling missed it), and that ranked the two-machine example's networks wrongly.
    let score = |omega: &Mlp| {
        let mut roa = neural::neural_roa(scenario, mode.method(), omega, e, &settings)?;
        let points = settings.volume_points.min(neural::SCORE_VOLUME_POINTS);
        neural::measure_volume(&mut roa, scenario, omega, e, points)?;
        let certified = roa.volume_fraction.value;
        verified.push(omega, roa);
        Ok(certified)
    };
    let counterexamples =
        |omega: &Mlp, keep: usize, round: usize| neural::counterexamples(scenario, omega, e, &settings, keep, round);
    let guidance = train::Guidance { score: Some(&score), counterexamples: Some(&counterexamples) };
    train::train_stage(problem, mode, &e.nu.expr(&problem.states)?, known, guidance, out, quick)
}

/// `zubov run`: E_c1 and E_c2 (both scenarios), the value data and the empirical DOA, the
/// nominal and the robust network, their levels and verification under both scenarios;
/// writes the certificates, `report.json`, `report.md` and the ROA plots into `out`.
pub fn run(problem: &Problem, out: &Path, quick: bool) -> Result<RunOutput, String> {
    memory::check(problem)?;
    let start = Instant::now();
    let mut ellipsoids = ellipsoid_stage(problem, out, quick)?;
    let nu_of = |e: &Ellipsoids| e.nu.expr(&problem.states);
    // The robust ν of the ellipsoid stage is the ν that `alpha` names: no second LMI. α's
    // scale, where it is to be centred, is chosen once here for both networks.
    let nu = nu_of(&ellipsoids[1])?;
    let simulate_start = Instant::now();
    let (problem, scaling) = centre_alpha(problem, || Ok(nu.clone()))?;
    let problem = &problem;
    let (sim, values) = simulate_with_nu(problem, &nu, scaling, out, quick, simulate_start)?;
    // Said now, not after the training: the user may stop and mend the file.
    for warning in sim.warnings() {
        eprintln!("warning: {warning}");
    }
    let scenario_problems = scenarios(problem).map(|(_, p)| p);
    // Each network trains with its own scenario's ν, and its restarts are compared there.
    let verified = Verified::default();
    let train_mode = |mode: train::Mode, known| {
        let k = mode.scenario();
        train_scored(problem, mode, (&scenario_problems[k], &ellipsoids[k]), known, &verified, out, quick)
    };
    // The two modes train at once, as a mode's restarts do (`train::train_stage`): the
    // optimiser's work between passes is serial, and the other mode's passes fill it. Each
    // network is the one it would be alone; its training time is then time shared.
    let t = Instant::now();
    let (robust, nominal) =
        rayon::join(|| train_mode(train::Mode::Robust, Some(values)), || train_mode(train::Mode::Nominal, None));
    let (robust, nominal) = (robust?, nominal?);
    let training_seconds = t.elapsed().as_secs_f64();

    let settings = neural::NeuralSettings::new(problem, quick);
    let mut roas = Vec::new();
    for (scenario_problem, e) in scenario_problems.iter().zip(&ellipsoids) {
        for (mode, net) in [(train::Mode::Nominal, &nominal.omega), (train::Mode::Robust, &robust.omega)] {
            let method = mode.method();
            let bar = progress::bar(1, &format!("verify {method} {}", e.scenario));
            let mut roa = match verified.take(method, &e.scenario, net) {
                Some(scored) => scored,
                None => neural::neural_roa(scenario_problem, method, net, e, &settings)?,
            };
            neural::measure_volume(&mut roa, scenario_problem, net, e, settings.volume_points)?;
            bar.finish_and_clear();
            if let Some(c) = &roa.certificate {
                roa.check = Some(save_checked(c, &out.join(format!("{method}_{}.json", e.scenario)))?);
            }
            roas.push(roa);
        }
    }
    let nets = [&nominal.omega, &robust.omega];
    with_bar(2 * ellipsoids.len(), "simulate certified sets", |tick| {
        simulate_certified_sets(&scenario_problems, &mut ellipsoids, &mut roas, tick)
    });
    for (k, (e, scenario)) in ellipsoids.iter().zip(&scenario_problems).enumerate() {
        let neural = &roas[2 * k..2 * k + 2];
        let sets = plot::RoaSets { problem, scenario, ellipsoid: e, neural, networks: &nets };
        plot::write_roa_plots(out, &sets, quick)?;
    }
    let trainings = vec![nominal.summary, robust.summary];
    // Scenario 1's own yardstick: the empirical DOA with W reduced to its centre.
    let doa =
        [empirical_doa_of(&scenario_problems[0], "empirical DOA nominal").in_x_and_xv, sim.empirical_doa_fraction];
    let total_seconds = start.elapsed().as_secs_f64();
    let stages = StageSeconds { training: training_seconds, total: total_seconds };
    let mut report = report_json(problem, &ellipsoids, &sim, &doa, &trainings, &roas, stages);
    report["sizes"] = sizes_json(problem, &settings, quick);
    write_json(out, "report.json", &report)?;
    write_text(out, "report.md", &report_markdown(problem, &report))?;
    Ok(RunOutput { ellipsoids, simulation: sim, trainings, neural: roas, report, total_seconds })
}

/// Wall-clock times of `run`'s stages that the report cannot sum from its parts.
struct StageSeconds {
    /// Both networks, trained at once (their held-out value data included).
    training: f64,
    total: f64,
}

/// The sizes a run used (after `--quick`, which `Problem::quick` applied to the file's), so
/// that a report says what its figures rest on.
fn sizes_json(problem: &Problem, settings: &neural::NeuralSettings, quick: bool) -> serde_json::Value {
    let (v, t, d, l) = (&problem.value, &problem.train, &problem.doa, &problem.levels);
    serde_json::json!({
        "quick": quick,
        "value_data": {
            "points": t.data_points,
            "trajectories": v.trajectories,
            "horizon": v.horizon,
            "signals": v.signals.name(),
        },
        "training": {
            "hidden": t.hidden,
            "collocation_points": t.collocation_points,
            "adam_epochs": t.adam_epochs,
            "lbfgs_iterations": t.lbfgs_iterations,
            "restarts": { "nominal": t.restarts.nominal, "robust": t.restarts.robust },
            "refine_rounds": t.refine.rounds,
        },
        "empirical_doa": { "points": d.points, "signals": d.signals, "horizon": d.horizon },
        "levels": {
            "samples": settings.samples,
            "volume_points": settings.volume_points,
            "condition_time_s": l.condition_time,
            "budget_s": l.budget,
            "max_boxes": l.max_boxes,
        },
    })
}

fn report_json(
    problem: &Problem,
    ellipsoids: &[Ellipsoids],
    sim: &SimulateSummary,
    doa: &[Fraction; 2],
    trainings: &[train::TrainSummary],
    roas: &[neural::NeuralRoa],
    stages: StageSeconds,
) -> serde_json::Value {
    let neural_entry = |r: &neural::NeuralRoa, c2: f64| {
        serde_json::json!({
            "certified": r.certified,
            "lemma": r.lemma,
            "levels": r.levels_text(),
            "set": r.set_text(c2),
            "omega1": r.omega1,
            "omega2": r.omega2,
            "nu_cap": r.nu_cap,
            "nu_weight": r.nu_weight,
            "epsilon": r.epsilon,
            "volume_fraction": r.volume_fraction,
            "simulation": r.simulation,
            "certificate": r.certified.then(|| format!("{}_{}.json", r.method, r.scenario)),
            "check": r.check,
            "candidates": r.candidates,
            "attempts": r.attempts,
            "timings_s": r.timings_s,
        })
    };
    let scenario = |k: usize| {
        let e = &ellipsoids[k];
        serde_json::json!({
            "ellipsoid": {
                "certified": true,
                "method": e.method,
                "c1": e.c1,
                "c2": e.c2,
                "c2_sampled": e.c2_candidate,
                "c2_sampled_violated": e.c2_candidate_violated,
                "volume_fraction": e.volume_fraction_c2,
                "volume_fraction_c1": e.volume_fraction_c1,
                "simulation": e.simulation,
                "certificate": format!("e_c2_{}.json", e.scenario),
                "check": e.check_c2,
            },
            "nominal_nn": neural_entry(&roas[2 * k], e.c2),
            "robust_nn": neural_entry(&roas[2 * k + 1], e.c2),
            "empirical_doa_fraction": doa[k],
        })
    };
    let ellipsoid_time: f64 = ellipsoids.iter().map(|e| e.timings_s.e_c1 + e.timings_s.e_c2).sum();
    let levels: f64 = roas.iter().map(|r| r.timings_s.levels).sum();
    let verification: f64 = roas.iter().map(|r| r.timings_s.verification).sum::<f64>() + ellipsoid_time;
    serde_json::json!({
        "problem": problem.name,
        "scenarios": {"nominal": scenario(0), "robust": scenario(1)},
        "empirical_doa_fraction": sim.empirical_doa_fraction,
        "empirical_doa_fraction_x_only": sim.empirical_doa_fraction_x_only,
        "faces_outside_x_near_doa": sim.faces_outside_x_near_doa,
        "verify_beyond_learn": sim.verify_beyond_learn,
        "alpha": sim.alpha,
        "alpha_scaling": sim.alpha_scaling,
        "value_spread": sim.value_spread,
        "training": trainings,
        "timings_s": {
            // The robust network's value data are the simulate stage's, counted once.
            "value_data": trainings.iter().map(|t| t.timings_s.value_data).sum::<f64>(),
            "training": stages.training,
            "levels": levels,
            "verification": verification,
            "total": stages.total,
        },
    })
}

fn report_markdown(problem: &Problem, report: &serde_json::Value) -> String {
    let mut md = format!("# {}\n\n{}\n\n", problem.name, problem.description);
    md.push_str(&sets_markdown(report));
    md.push_str(&sizes_markdown(report));
    md.push_str(&training_markdown(report));
    md.push_str(&certificates_markdown(report));
    md.push_str(&level_search_markdown(report));
    md.push_str("\n![Scenario 1](roa_nominal.png)\n\n![Scenario 2](roa_robust.png)\n");
    md
}

/// What each certificate of the run proves, and how to re-check it.
fn certificates_markdown(report: &serde_json::Value) -> String {
    let mut md = String::from(
        "\n## Certificates\n\nEach certificate proves that its set is a safe robust region of attraction within \
         X ∩ X_v: from every point of it, every trajectory under every disturbance sequence in W (Scenario 1: W's \
         centre) stays in X ∩ X_v and converges to the origin. Re-check one from the file alone with `zubov check \
         FILE`; `zubov check FILE --problem PROBLEM.toml` also fails unless it is about that file's problem.\n\n\
         | certificate | scenario | set proved |\n|---|---|---|\n",
    );
    for scenario in ["nominal", "robust"] {
        let s = &report["scenarios"][scenario];
        let e = &s["ellipsoid"];
        let c2 = number_text(&e["c2"]);
        if let Some(file) = e["certificate"].as_str() {
            md.push_str(&format!("| {file} | {scenario} | E_c2 = {{x ∈ X_v : ν(x) ≤ {c2}}}, through E_c1 |\n"));
        }
        for method in ["nominal_nn", "robust_nn"] {
            let m = &s[method];
            if let (Some(file), Some(set)) = (m["certificate"].as_str(), m["set"].as_str()) {
                md.push_str(&format!("| {file} | {scenario} | {set} |\n"));
            }
        }
    }
    md
}

/// A volume fraction as `0.1234 ± 0.0005`.
fn fraction_text(v: &serde_json::Value) -> String {
    match (v["value"].as_f64(), v["plus_minus"].as_f64()) {
        (Some(value), Some(plus_minus)) => Fraction { value, plus_minus, samples: 0 }.to_string(),
        _ => "—".into(),
    }
}

fn number_text(v: &serde_json::Value) -> String {
    v.as_f64().map_or("—".to_string(), |x| format!("{x:.4e}"))
}

/// The empirical DOA, the certified sets of both scenarios and the stage times.
fn sets_markdown(report: &serde_json::Value) -> String {
    let (frac, num) = (fraction_text, number_text);
    let mut md = String::new();
    md.push_str(&format!(
        "Empirical DOA (X ∩ X_v): {} of X_v under Scenario 1, {} under Scenario 2 ({} with X alone).\n\n",
        frac(&report["scenarios"]["nominal"]["empirical_doa_fraction"]),
        frac(&report["empirical_doa_fraction"]),
        frac(&report["empirical_doa_fraction_x_only"])
    ));
    md.push_str("| scenario | method | certified | levels | volume fraction of X_v | certificate |\n|---|---|---|---|---|---|\n");
    for scenario in ["nominal", "robust"] {
        let s = &report["scenarios"][scenario];
        let e = &s["ellipsoid"];
        let sampled = match e["c2_sampled_violated"].as_bool() {
            Some(true) => format!("a sampled violation at {}", num(&e["c2_sampled"])),
            _ => format!("no sampled violation up to {}", num(&e["c2_sampled"])),
        };
        md.push_str(&format!(
            "| {scenario} | ellipsoid | yes | c1 = {}, c2 = {} ({sampled}) | {} | {} |\n",
            num(&e["c1"]),
            num(&e["c2"]),
            frac(&e["volume_fraction"]),
            e["certificate"].as_str().unwrap_or("—")
        ));
        for method in ["nominal_nn", "robust_nn"] {
            let m = &s[method];
            let certified = m["certified"].as_bool() == Some(true);
            md.push_str(&format!(
                "| {scenario} | {method} | {} | {} | {} | {} |\n",
                if certified { "yes" } else { "no" },
                m["levels"].as_str().unwrap_or("—"),
                if certified { frac(&m["volume_fraction"]) } else { "—".into() },
                m["certificate"].as_str().unwrap_or("—")
            ));
        }
    }
    let t = &report["timings_s"];
    md.push_str(&format!(
        "\nTimes (s): value data {:.1}, training {:.1}, levels {:.1}, verification {:.1}, total {:.1}.\n",
        t["value_data"].as_f64().unwrap_or(0.0),
        t["training"].as_f64().unwrap_or(0.0),
        t["levels"].as_f64().unwrap_or(0.0),
        t["verification"].as_f64().unwrap_or(0.0),
        t["total"].as_f64().unwrap_or(0.0)
    ));
    md
}

/// The sizes the run used and the α of its value data (`sizes_json`).
fn sizes_markdown(report: &serde_json::Value) -> String {
    let z = &report["sizes"];
    let (v, t, d, l) = (&z["value_data"], &z["training"], &z["empirical_doa"], &z["levels"]);
    let mode = if z["quick"].as_bool() == Some(true) { "--quick" } else { "full" };
    format!(
        "\nSizes ({mode}): value data at {} points × {} trajectories × {} steps ({} signals) with alpha = \"{}\"{}; \
         networks {} trained on {} collocation points, {} Adam epochs then up to {} L-BFGS iterations; empirical \
         DOA at {} points × {} signals × {} steps; level search on {} samples, volumes by {} points.\n",
        v["points"],
        v["trajectories"],
        v["horizon"],
        v["signals"].as_str().unwrap_or("?"),
        report["alpha"].as_str().unwrap_or("?"),
        match report["alpha_scaling"]["reason"].as_str() {
            Some(reason) => format!(" (alpha {reason})"),
            None => " (alpha as the file gives it: scale_alpha = false)".into(),
        },
        t["hidden"],
        t["collocation_points"],
        t["adam_epochs"],
        t["lbfgs_iterations"],
        d["points"],
        d["signals"],
        d["horizon"],
        l["samples"],
        l["volume_points"],
    )
}

/// Each network's training, and its refinement where it had one.
fn training_markdown(report: &serde_json::Value) -> String {
    let num = number_text;
    let mut md = String::new();
    md.push_str(
        "\n| mode | embedding | seed (restarts: seed score) | loss | L_d | L_pi | held-out RMSE | training (s) |\n|---|---|---|---|---|---|---|---|\n",
    );
    for tr in report["training"].as_array().into_iter().flatten() {
        let restarts: Vec<String> = tr["restarts"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|r| format!("{} {:.4}", r["seed"], r["score"].as_f64().unwrap_or(f64::NAN)))
            .collect();
        let seed = if restarts.is_empty() {
            tr["seed"].to_string()
        } else {
            format!("{} ({})", tr["seed"], restarts.join(", "))
        };
        md.push_str(&format!(
            "| {} | {} | {seed} | {} | {} | {} | {} | {:.1} |\n",
            tr["mode"].as_str().unwrap_or(""),
            tr["embedding"].as_str().unwrap_or(""),
            num(&tr["loss"]["total"]),
            num(&tr["loss"]["data"]),
            num(&tr["loss"]["physics"]),
            num(&tr["held_out"]["rmse"]),
            tr["timings_s"]["training"].as_f64().unwrap_or(0.0)
        ));
    }
    for tr in report["training"].as_array().into_iter().flatten() {
        let Some(rounds) = tr["refinement"]["rounds"].as_array() else { continue };
        let each: Vec<String> = rounds
            .iter()
            .map(|r| format!("{}: {} ({})", r["round"], num(&r["lowest_level"]), num(&r["reach"])))
            .collect();
        md.push_str(&format!(
            "\nRefinement of the {} network, per round the lowest sampled counterexample (and the fraction of X_v below it): {}; kept round {}.\n",
            tr["mode"].as_str().unwrap_or(""),
            each.join(", "),
            tr["refinement"]["kept"]
        ));
    }
    md
}

/// Every network set's verification attempts, in order: the last says why a set that is
/// not certified stopped.
fn level_search_markdown(report: &serde_json::Value) -> String {
    let mut md = String::from("\n## Level search\n");
    for scenario in ["nominal", "robust"] {
        for method in ["nominal_nn", "robust_nn"] {
            let m = &report["scenarios"][scenario][method];
            let verdict = if m["certified"].as_bool() == Some(true) { "certified" } else { "not certified" };
            md.push_str(&format!("\n{scenario} {method} ({verdict}):\n"));
            for attempt in m["attempts"].as_array().into_iter().flatten() {
                md.push_str(&format!("- {}\n", attempt.as_str().unwrap_or("")));
            }
        }
    }
    md
}
