//! The training stage (`zubov train`): value data → embedded samples → Adam + L-BFGS on the
//! loss (lossV) → the network ω̃, the state-space function ω_nn = ω̃ ∘ T({·}), and their
//! reports. Two modes (paper §VII-A): `robust` (the paper's method, full W) and `nominal` (W
//! reduced to its centre, one trajectory, point embedding: the framework of SafeROA, the paper's predecessor).

use super::{create_out, grid_points, value_data_for, write_error, write_json, write_text, Simulated, ValueData};
use crate::embed::{EmbedKind, Embedder, Xi};
use crate::nn::fit::initial_network;
use crate::nn::train::{
    optimise, parameters, CurvePoint, Loss, Normalisation, Objective, Samples, Schedule, Shape, Weights,
};
use crate::nn::Mlp;
use crate::problem::expr::Expr;
use crate::problem::{Embedding, Problem};
use crate::progress;
use crate::report;
use crate::sim::uniform_points;
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    Robust,
    Nominal,
}

impl std::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Mode, String> {
        match s {
            "robust" => Ok(Mode::Robust),
            "nominal" => Ok(Mode::Nominal),
            other => Err(format!("the mode is robust or nominal, not \"{other}\"")),
        }
    }
}

impl Mode {
    /// ν for `alpha`: the LMI (or given) ν of this mode's problem.
    pub fn nu(self, problem: &Problem) -> Result<Expr, String> {
        crate::lyapunov::initial_nu(&self.problem(problem))
    }

    /// The scenario this mode trains for, as `pipeline::scenarios` orders them (Scenario 1,
    /// W's centre, for the nominal mode; Scenario 2, the full W, for the robust one).
    pub fn scenario(self) -> usize {
        match self {
            Mode::Nominal => 0,
            Mode::Robust => 1,
        }
    }

    /// The method this mode's network is reported as.
    pub fn method(self) -> &'static str {
        match self {
            Mode::Robust => "robust_nn",
            Mode::Nominal => "nominal_nn",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Mode::Robust => "robust",
            Mode::Nominal => "nominal",
        }
    }

    /// The problem this mode trains on: the nominal mode has W = {w_c} and one trajectory.
    pub fn problem(self, problem: &Problem) -> Problem {
        match self {
            Mode::Robust => problem.clone(),
            Mode::Nominal => {
                let mut p = problem.nominal();
                p.value.trajectories = 1;
                p
            }
        }
    }

    /// How many networks this mode trains (`[train] restarts`).
    pub fn restarts(self, problem: &Problem) -> usize {
        match self {
            Mode::Nominal => problem.train.restarts.nominal,
            Mode::Robust => problem.train.restarts.robust,
        }
    }

    fn embedding(self, problem: &Problem) -> Embedding {
        match self {
            Mode::Robust => problem.value.embedding,
            Mode::Nominal => Embedding::Point,
        }
    }
}

/// Errors of ω_nn against W̃_Ns at points not used for training.
#[derive(Clone, Debug, Serialize)]
pub struct HeldOut {
    pub points: usize,
    pub rmse: f64,
    pub max_abs_error: f64,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct TrainTimings {
    pub value_data: f64,
    pub embedding: f64,
    pub training: f64,
    pub total: f64,
}

/// What `train_<mode>.json` holds.
#[derive(Clone, Debug, Serialize)]
pub struct TrainSummary {
    pub problem: String,
    pub mode: Mode,
    pub embedding: EmbedKind,
    pub hull: &'static str,
    pub inputs: usize,
    pub hidden: Vec<usize>,
    pub data_points: usize,
    pub collocation_points: usize,
    pub trajectories: usize,
    /// α as the value data and the Zubov residual used it (scaled where the file asked).
    pub alpha: String,
    pub weights: [f64; 3],
    /// The initialisation of the network kept.
    pub seed: u64,
    /// With `[train] restarts` > 1, every network trained (the kept one is `seed`'s).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub restarts: Vec<Restart>,
    pub adam_epochs: usize,
    pub lbfgs_iterations: usize,
    /// Passes over all samples (loss + gradient), and their mean cost.
    pub evaluations: usize,
    pub seconds_per_evaluation: f64,
    pub stopped_by: &'static str,
    /// With `[train] refine`, each network of the refinement and the one kept. The
    /// optimiser's figures above are the training's before it; `loss`, `held_out`, the
    /// sample sizes and `seed` are the kept network's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refinement: Option<Refinement>,
    pub loss: Loss,
    pub held_out: HeldOut,
    pub timings_s: TrainTimings,
}

pub struct Trained {
    /// ω̃ on R^L.
    pub network: Mlp,
    /// ω_nn on the states: ω̃ with the embedding's zero inputs of a singleton removed.
    pub omega: Mlp,
    pub summary: TrainSummary,
    pub curve: Vec<CurvePoint>,
}

/// ω_nn(x) = ω̃(T({x})) as a network on the states: a singleton embeds as [x; 0 …], so the
/// columns of the first layer beyond the states multiply exact zeros and are dropped (the
/// function is the same, bit for bit).
pub fn state_network(network: &Mlp, n: usize) -> Mlp {
    let mut omega = network.clone();
    for row in &mut omega.layers[0].weight {
        row.truncate(n);
    }
    omega
}

/// How a restart's network is judged (`[train] restarts`): the larger the better.
pub type Score<'a> = &'a (dyn Fn(&Mlp) -> Result<f64, String> + Sync);

/// Where the level search's sampled conditions fail for a network ω_nn (`[train] refine`).
#[derive(Clone, Debug, Default)]
pub struct Counterexamples {
    /// At most the `keep` asked for, each as (its level ω_nn(x), x), lowest level first.
    pub points: Vec<(f64, Vec<f64>)>,
    /// The sampled fraction of X_v in the largest set those points leave certifiable (below
    /// the lowest one's level, with E_c2 where the lemma adds it): how the rounds' networks
    /// are compared.
    pub reach: f64,
}

/// Finds the counterexamples of ω_nn: `(omega, keep, round)`, the sample drawn afresh for
/// each round.
pub type FindCounterexamples<'a> = &'a (dyn Fn(&Mlp, usize, usize) -> Result<Counterexamples, String> + Sync);

/// What judges the networks beside their loss: `score` ranks restarts, `counterexamples`
/// feeds the refinement.
#[derive(Clone, Copy, Default)]
pub struct Guidance<'a> {
    pub score: Option<Score<'a>>,
    pub counterexamples: Option<FindCounterexamples<'a>>,
}

/// One network of the restarts: its initialisation, loss, score and training time.
#[derive(Clone, Debug, Serialize)]
pub struct Restart {
    pub seed: u64,
    pub loss: f64,
    pub score: f64,
    pub seconds: f64,
}

/// The refinement (`[train] refine`): each network it made, and which one was kept.
#[derive(Clone, Debug, Serialize)]
pub struct Refinement {
    /// Round 0 is the network as trained; round k the one after k rounds.
    pub rounds: Vec<RefineRound>,
    /// The round whose network is kept: the largest `reach` (the first on a tie).
    pub kept: usize,
}

/// One network of the refinement: the samples it was trained on, its training, and its
/// counterexamples.
#[derive(Clone, Debug, Serialize)]
pub struct RefineRound {
    pub round: usize,
    /// Sample sizes (each earlier round's counterexamples joined both with their copies).
    pub data_points: usize,
    pub collocation_points: usize,
    /// This round's training from the previous round's network (0 for round 0).
    pub lbfgs_iterations: usize,
    pub loss: f64,
    /// Counterexamples found (at most `[train] refine.points`), the least level among them
    /// (none where none was found) and `Counterexamples::reach`.
    pub counterexamples: usize,
    pub lowest_level: Option<f64>,
    pub reach: f64,
    /// This round's training and search.
    pub seconds: f64,
}

/// A network trained from one initialisation.
#[derive(Clone)]
struct Candidate {
    seed: u64,
    network: Mlp,
    omega: Mlp,
    loss: Loss,
    done: crate::nn::train::Optimised,
}

/// Each counterexample joins the samples with this many copies moved by up to
/// `JITTER` of X_v's half-width per axis: a failure found at one point is a small region.
const JITTER_COPIES: usize = 4;
const JITTER: f64 = 0.01;

/// The samples one optimisation runs on: the value data and the collocation points, embedded
/// and normalised, with the network's shape and the loss weights.
struct Fitting<'a> {
    p: &'a Problem,
    embedder: &'a Embedder,
    nu: &'a Expr,
    shape: Shape,
    weights: Weights,
    samples: Samples,
    normalisation: Normalisation,
    normalised: Samples,
}

impl<'a> Fitting<'a> {
    fn new(p: &'a Problem, embedder: &'a Embedder, nu: &'a Expr, data: &ValueData, collocation: &[Vec<f64>]) -> Self {
        let s = &p.train;
        let mut widths = vec![embedder.dim()];
        widths.extend(&s.hidden);
        widths.push(1);
        let weights = Weights { data: s.data_weight, physics: s.physics_weight, monotone: s.monotone_weight };
        let samples = embedded_samples(p, embedder, nu, data, collocation);
        let normalisation = Normalisation::of(&samples, &embedder.feature_states());
        let normalised = normalisation.apply(&samples);
        Fitting { p, embedder, nu, shape: Shape { widths }, weights, samples, normalisation, normalised }
    }

    /// Optimise from the parameters `theta` (of the network on normalised inputs) by
    /// `schedule`; the network as written (normalisation folded in) with its loss on the raw
    /// samples.
    /// `progress` sees each step's loss.
    fn fit(&self, seed: u64, theta: Vec<f64>, schedule: &Schedule, progress: &(dyn Fn(f64) + Sync)) -> Candidate {
        let objective = Objective { shape: &self.shape, samples: &self.normalised, weights: self.weights };
        let done = optimise(&objective, theta, schedule, &mut |c| progress(c.loss.total));
        let network = self.normalisation.fold(&self.shape.to_mlp(&done.theta));
        // The loss of the network as written (folding rounds), on the raw samples.
        let raw = Objective { shape: &self.shape, samples: &self.samples, weights: self.weights };
        let loss = raw.evaluate(&parameters(&network), &mut vec![0.0; self.shape.n_params()]);
        let omega = state_network(&network, self.p.n());
        Candidate { seed, network, omega, loss, done }
    }

    /// The initial parameters of `seed`.
    fn initial(&self, seed: u64) -> Vec<f64> {
        parameters(&initial_network(&self.shape.widths, seed))
    }

    /// The parameters, on these samples' normalised inputs, of `network` (on raw inputs).
    fn continuing(&self, network: &Mlp) -> Vec<f64> {
        parameters(&self.normalisation.unfold(network))
    }
}

/// The points `found` with `JITTER_COPIES` jittered copies each, kept inside X_learn.
fn jittered(p: &Problem, found: &[(f64, Vec<f64>)], seed: u64) -> Vec<Vec<f64>> {
    let half: Vec<f64> = p.verify.iter().map(|[lo, hi]| 0.5 * (hi - lo)).collect();
    let offsets = uniform_points(&vec![[-JITTER, JITTER]; p.n()], found.len() * JITTER_COPIES, seed);
    let mut out = Vec::with_capacity(found.len() * (1 + JITTER_COPIES));
    for (k, (_, x)) in found.iter().enumerate() {
        out.push(x.clone());
        for o in &offsets[k * JITTER_COPIES..(k + 1) * JITTER_COPIES] {
            let moved = x.iter().zip(o).zip(&half).zip(&p.learn);
            out.push(moved.map(|(((v, o), h), [lo, hi])| (v + o * h).clamp(*lo, *hi)).collect());
        }
    }
    out
}

/// Train in `mode`, from value data at N_d points (computed when `data` is `None`). With
/// `[train] restarts` = k > 1, k networks are trained on the same samples from the
/// initialisations seed, seed + 1, …, and the one `guidance.score` rates highest is kept (the
/// first on a tie); the score is needed then. With `[train] refine`, the kept network is
/// then refined on its counterexamples (`refine`), which `guidance.counterexamples` finds.
pub fn train(
    problem: &Problem,
    mode: Mode,
    nu: &Expr,
    data: Option<ValueData>,
    guidance: Guidance,
) -> Result<Trained, String> {
    let start = Instant::now();
    let p = mode.problem(problem);
    let settings = &p.train;
    let count = mode.restarts(&p);
    let score = match (count, guidance.score) {
        (1, _) => None,
        (_, Some(score)) => Some(score),
        (k, None) => return Err(format!("{k} restarts need a score to choose between their networks")),
    };
    let counterexamples = match (settings.refine.rounds, guidance.counterexamples) {
        (0, _) => None,
        (_, Some(c)) => Some(c),
        (_, None) => return Err("the refinement needs the level search's conditions to find counterexamples".into()),
    };
    let embedder = Embedder::new(&p, mode.embedding(&p))?;
    let mut timings = TrainTimings::default();

    let mut data = match data {
        Some(data) => data,
        None => value_data_for(
            &p,
            nu,
            uniform_points(&p.learn, settings.data_points, settings.seed),
            &format!("value data {}", mode.name()),
        )?,
    };
    let held_points = (settings.data_points / 5).max(100);
    let held = value_data_for(
        &p,
        nu,
        uniform_points(&p.learn, held_points, settings.seed ^ 0x4e1d),
        &format!("held-out data {}", mode.name()),
    )?;
    timings.value_data = data.seconds + held.seconds;

    let t = Instant::now();
    let mut collocation = uniform_points(&p.learn, settings.collocation_points, settings.seed ^ 0x9e37_79b9);
    let fitting = Fitting::new(&p, &embedder, nu, &data, &collocation);
    timings.embedding = t.elapsed().as_secs_f64();

    let schedule = Schedule {
        adam_epochs: settings.adam_epochs,
        lr: settings.learning_rate,
        lbfgs_iterations: settings.lbfgs_iterations,
        memory: settings.lbfgs_memory,
        time_limit: settings.time_limit,
        ..Schedule::default()
    };
    let label = match count {
        1 => format!("train {}", mode.name()),
        k => format!("train {} ×{k}", mode.name()),
    };
    let steps = count.saturating_mul(settings.adam_epochs.saturating_add(settings.lbfgs_iterations));
    let bar = progress::bar(steps, &label);
    let t = Instant::now();
    // The restarts train at once: each pass is parallel, but the optimiser's own work
    // between passes is not, and another restart's passes fill that time. Each network is
    // the same as trained alone (the loss is the same for any thread count).
    let seeds: Vec<u64> = (0..count).map(|r| settings.seed.wrapping_add(r as u64)).collect();
    // Each restart's latest loss, all of them in the bar's message.
    let losses = std::sync::Mutex::new(vec![None; count]);
    let progress = |restart: usize, loss: f64| {
        let mut losses = losses.lock().unwrap_or_else(|e| e.into_inner());
        losses[restart] = Some(loss);
        bar.inc(1);
        bar.set_message(loss_message(&losses));
    };
    let candidates: Vec<Candidate> = seeds
        .par_iter()
        .enumerate()
        .map(|(r, &seed)| fitting.fit(seed, fitting.initial(seed), &schedule, &|loss| progress(r, loss)))
        .collect();
    bar.finish_and_clear();
    let mut restarts = Vec::new();
    let mut best: Option<(f64, Candidate)> = None;
    for candidate in candidates {
        let rating = match score {
            Some(score) => score(&candidate.omega)?,
            None => 0.0,
        };
        let Candidate { seed, loss, done, .. } = &candidate;
        restarts.push(Restart { seed: *seed, loss: loss.total, score: rating, seconds: done.seconds });
        if best.as_ref().is_none_or(|(top, _)| rating > *top) {
            best = Some((rating, candidate));
        }
    }
    let (_, mut trained) = best.expect("at least one restart");
    // The curve moves out (the rounds go on from it); the optimiser's figures stay copied.
    let mut curve = std::mem::take(&mut trained.done.curve);
    let (done, sizes) = (trained.done.clone(), [data.points.len(), collocation.len()]);
    let (kept, refinement, [data_points, collocation_points]) = match counterexamples {
        None => (trained, None, sizes),
        Some(find) => {
            let samples = Growing { data: &mut data, collocation: &mut collocation };
            let (kept, refinement) = refine(&fitting, trained, samples, find, &mut curve)?;
            let k = &refinement.rounds[refinement.kept];
            let sizes = [k.data_points, k.collocation_points];
            (kept, Some(refinement), sizes)
        }
    };
    timings.training = t.elapsed().as_secs_f64();
    let Candidate { seed, network, omega, loss, .. } = kept;
    let held_out = held_out_error(&omega, &held);
    timings.total = start.elapsed().as_secs_f64();
    let summary = TrainSummary {
        problem: p.name.clone(),
        mode,
        embedding: embedder.kind,
        hull: embedder.hull_method(),
        inputs: embedder.dim(),
        hidden: settings.hidden.clone(),
        data_points,
        collocation_points,
        trajectories: p.value.trajectories,
        alpha: p.value.alpha_text.clone(),
        weights: [fitting.weights.data, fitting.weights.physics, fitting.weights.monotone],
        seed,
        restarts: if restarts.len() > 1 { restarts } else { Vec::new() },
        adam_epochs: done.adam_epochs,
        lbfgs_iterations: done.lbfgs_iterations,
        evaluations: done.evaluations,
        seconds_per_evaluation: done.seconds / done.evaluations.max(1) as f64,
        stopped_by: done.stopped_by,
        refinement,
        loss,
        held_out,
        timings_s: timings,
    };
    Ok(Trained { network, omega, summary, curve })
}

/// The samples the refinement adds to.
struct Growing<'a> {
    data: &'a mut ValueData,
    collocation: &'a mut Vec<Vec<f64>>,
}

/// Counterexample-guided refinement: each round, the lowest-level points where the level
/// search's sampled conditions fail (`find`) join both the value data (so that ω_nn is fitted
/// where it let a failing point in: a step that leaves X_v is a point whose value should be
/// high) and the collocation points (so that the Zubov residual and the monotonicity term
/// hold where the decrease failed), and L-BFGS continues from the network on all samples.
/// Each network's counterexamples are then searched afresh, and the network whose search
/// leaves the largest set (`Counterexamples::reach`) is kept, the one as trained included:
/// a round fixes the points it was shown and may open others. Stops early where no
/// counterexample is found. Why: the rod's (dW) failed in isolated pockets (a rise of 1e-4
/// at one place, steps out of X_v at another) that uniform samples rarely reach, and each
/// capped the certified level of the whole set.
fn refine(
    first: &Fitting,
    trained: Candidate,
    samples: Growing,
    find: FindCounterexamples,
    curve: &mut Vec<CurvePoint>,
) -> Result<(Candidate, Refinement), String> {
    let (p, nu) = (first.p, first.nu);
    let r = p.train.refine;
    let schedule = Schedule {
        adam_epochs: 0,
        lbfgs_iterations: r.iterations,
        memory: p.train.lbfgs_memory,
        time_limit: p.train.time_limit,
        ..Schedule::default()
    };
    let Growing { data, collocation } = samples;
    let t = Instant::now();
    let mut found = find(&trained.omega, r.points, 0)?;
    let mut rounds = vec![refine_round(0, [data.points.len(), collocation.len()], &trained, &found, 0, t)];
    let (mut kept, mut current) = (0, trained.clone());
    let mut best_network = trained;
    for round in 1..=r.rounds {
        if found.points.is_empty() {
            break;
        }
        let t = Instant::now();
        let points = jittered(p, &found.points, p.train.seed ^ (0x7e57 + round as u64));
        let extra = value_data_for(p, nu, points.clone(), &format!("refine {round}: value data"))?;
        data.points.extend(extra.points);
        data.values.extend(extra.values);
        collocation.extend(points);
        let fitting = Fitting::new(p, first.embedder, nu, data, collocation);
        let bar = progress::bar(r.iterations, &format!("refine {round}/{}", r.rounds));
        let progress = |loss: f64| {
            bar.inc(1);
            bar.set_message(loss_message(&[Some(loss)]));
        };
        current = fitting.fit(current.seed, fitting.continuing(&current.network), &schedule, &progress);
        bar.finish_and_clear();
        let offset = curve.last().map_or(0, |c| c.iteration + 1);
        curve.extend(current.done.curve.iter().map(|c| CurvePoint { iteration: c.iteration + offset, ..*c }));
        found = find(&current.omega, r.points, round)?;
        let iterations = current.done.lbfgs_iterations;
        let sizes = [data.points.len(), collocation.len()];
        rounds.push(refine_round(round, sizes, &current, &found, iterations, t));
        if found.reach > rounds[kept].reach {
            (kept, best_network) = (round, current.clone());
        }
    }
    Ok((best_network, Refinement { rounds, kept }))
}

fn refine_round(
    round: usize,
    [data_points, collocation_points]: [usize; 2],
    network: &Candidate,
    found: &Counterexamples,
    lbfgs_iterations: usize,
    since: Instant,
) -> RefineRound {
    RefineRound {
        round,
        data_points,
        collocation_points,
        lbfgs_iterations,
        loss: network.loss.total,
        counterexamples: found.points.len(),
        lowest_level: found.points.first().map(|c| c.0),
        reach: found.reach,
        seconds: since.elapsed().as_secs_f64(),
    }
}

/// The data rows T({z_d}) with W̃_Ns(z_d), and at the collocation points T({z}), T(F({z})), ξ(z).
fn embedded_samples(
    p: &Problem,
    embedder: &Embedder,
    nu: &Expr,
    data: &ValueData,
    collocation: &[Vec<f64>],
) -> Samples {
    let xi = Xi::new(p, &p.alpha_expr(nu));
    let images: Vec<Vec<f64>> = collocation.par_iter().map(|z| embedder.image(z)).collect();
    Samples {
        dim: embedder.dim(),
        data: data.points.iter().flat_map(|z| embedder.singleton(z)).collect(),
        targets: data.values.clone(),
        singletons: collocation.iter().flat_map(|z| embedder.singleton(z)).collect(),
        images: images.concat(),
        xi: collocation.iter().map(|z| xi.at(z)).collect(),
        points: image_points(p, embedder, collocation),
    }
}

/// T({f(z, w)}) at a corner w of W for each collocation point z, the corners taken in turn
/// (bit j of the point's index picks w_j's end), for the monotonicity term: the extreme
/// points of each image (the two-machine counterexample to (dW) lay at one). Empty where the
/// term is off (λ_m = 0) or W is a point (Scenario 1), whose images are their own points.
fn image_points(p: &Problem, embedder: &Embedder, collocation: &[Vec<f64>]) -> Vec<f64> {
    if p.train.monotone_weight == 0.0 || p.w_is_point() {
        return Vec::new();
    }
    let w_box = &p.w_box;
    let corner = |k: usize| -> Vec<f64> {
        w_box.iter().enumerate().map(|(j, [lo, hi])| if (k >> j) & 1 == 0 { *lo } else { *hi }).collect()
    };
    let points: Vec<Vec<f64>> =
        collocation.par_iter().enumerate().map(|(k, z)| embedder.singleton(&embedder.point(z, &corner(k)))).collect();
    points.concat()
}

/// "loss 1.234e-5", or with restarts each one's: "losses 1.234e-5, not started".
/// The latest loss of each restart, `not started` for one that has none yet.
fn loss_message(losses: &[Option<f64>]) -> String {
    let each: Vec<String> =
        losses.iter().map(|l| l.map_or_else(|| "not started".to_string(), |l| format!("{l:.3e}"))).collect();
    match each.len() {
        1 => format!("loss {}", each[0]),
        _ => format!("losses {}", each.join(", ")),
    }
}

fn held_out_error(omega: &Mlp, held: &ValueData) -> HeldOut {
    let errors: Vec<f64> = held.points.iter().zip(&held.values).map(|(x, w)| omega.forward(x) - w).collect();
    let n = errors.len().max(1) as f64;
    HeldOut {
        points: errors.len(),
        rmse: (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
        max_abs_error: errors.iter().fold(0.0, |a, e| a.max(e.abs())),
    }
}

/// A network file with how its inputs are formed, so that other tools can use ω̃ as trained.
#[derive(Serialize)]
struct NetworkFile<'a> {
    #[serde(flatten)]
    network: &'a Mlp,
    embedding: EmbedKind,
    states: &'a [String],
    note: &'static str,
}

/// `zubov train`: train and write `network_<mode>.json` (ω̃), `omega_<mode>.json` (ω_nn, for
/// `zubov verify`), `loss_<mode>.csv`, `loss_<mode>.png`, `train_<mode>.json` and, for 2-D
/// problems, `levels_<mode>.png` (W̃_Ns beside ω_nn, level sets 0.1 … 0.9 drawn on both).
/// `known` is value data of this mode's problem already computed (by `simulate`).
pub fn train_stage(
    problem: &Problem,
    mode: Mode,
    nu: &Expr,
    known: Option<Simulated>,
    guidance: Guidance,
    out: &Path,
    quick: bool,
) -> Result<Trained, String> {
    create_out(out)?;
    let (data, grid) = known.map_or((None, None), |k| (Some(k.data), k.grid));
    let trained = train(problem, mode, nu, data, guidance)?;
    let m = mode.name();
    let file = NetworkFile {
        network: &trained.network,
        embedding: trained.summary.embedding,
        states: &problem.states,
        note: "inputs are T(X): point [x], box [centre; radius], zonotope [centre; generators]; omega_nn(x) = net([x; 0...])",
    };
    write_json(out, &format!("network_{m}.json"), &file)?;
    write_text(out, &format!("omega_{m}.json"), &trained.omega.to_json())?;
    write_json(out, &format!("train_{m}.json"), &trained.summary)?;
    let io = write_error(out);
    report::write_loss_csv(&out.join(format!("loss_{m}.csv")), &trained.curve).map_err(&io)?;
    let title = format!("{}: training loss of the {m} network", problem.name);
    report::write_loss_plot(&out.join(format!("loss_{m}")), &title, &trained.curve)?;
    if problem.n() == 2 {
        let p = mode.problem(problem);
        let side = super::heat_map_side(quick);
        let truth = match grid {
            Some(grid) => grid,
            None => value_data_for(&p, nu, grid_points(&p.learn, side), &format!("level sets {m}"))?,
        };
        let net: Vec<f64> = truth.points.iter().map(|x| trained.omega.forward(x)).collect();
        report::write_level_sets(&out.join(format!("levels_{m}")), &p, m, side, &truth.values, &net)?;
    }
    Ok(trained)
}

#[cfg(test)]
mod tests {
    use super::loss_message;

    #[test]
    fn the_progress_message_gives_every_restarts_loss() {
        assert_eq!(loss_message(&[Some(1.25e-5)]), "loss 1.250e-5");
        assert_eq!(loss_message(&[Some(2.5e-6), None]), "losses 2.500e-6, not started");
        assert_eq!(loss_message(&[Some(f64::NAN)]), "loss NaN", "a loss that is NaN says so");
    }
}
