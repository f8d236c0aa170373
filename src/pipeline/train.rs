//! The training stage (`zubov train`): value data → embedded samples → Adam + L-BFGS on the
//! loss (lossV) → the network ω̃, the state-space function ω_nn = ω̃ ∘ T({·}), and their
//! reports. Two modes (seed §VII-A): `robust` (the seed's method, full W) and `nominal` (W
//! reduced to its centre, one trajectory, point embedding: the framework of serry2025safe).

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

/// One network of the restarts: its initialisation, loss, score and training time.
#[derive(Clone, Debug, Serialize)]
pub struct Restart {
    pub seed: u64,
    pub loss: f64,
    pub score: f64,
    pub seconds: f64,
}

/// A network trained from one initialisation.
struct Candidate {
    seed: u64,
    network: Mlp,
    omega: Mlp,
    loss: Loss,
    done: crate::nn::train::Optimised,
}

/// Train in `mode`, from value data at N_d points (computed when `data` is `None`). With
/// `[train] restarts` = k > 1, k networks are trained on the same samples from the
/// initialisations seed, seed + 1, …, and the one `score` rates highest is kept (the first
/// on a tie); `score` is needed then.
pub fn train(
    problem: &Problem,
    mode: Mode,
    nu: &Expr,
    data: Option<ValueData>,
    score: Option<Score>,
) -> Result<Trained, String> {
    let start = Instant::now();
    let p = mode.problem(problem);
    let settings = &p.train;
    let count = mode.restarts(&p);
    let score = match (count, score) {
        (1, _) => None,
        (_, Some(score)) => Some(score),
        (k, None) => return Err(format!("{k} restarts need a score to choose between their networks")),
    };
    let embedder = Embedder::new(&p, mode.embedding(&p))?;
    let mut timings = TrainTimings::default();

    let data = match data {
        Some(data) => data,
        None => value_data_for(&p, nu, uniform_points(&p.learn, settings.data_points, settings.seed), "value data")?,
    };
    let held_points = (settings.data_points / 5).max(100);
    let held = value_data_for(&p, nu, uniform_points(&p.learn, held_points, settings.seed ^ 0x4e1d), "held-out data")?;
    timings.value_data = data.seconds + held.seconds;

    let t = Instant::now();
    let samples = embedded_samples(&p, &embedder, nu, &data, settings.collocation_points);
    timings.embedding = t.elapsed().as_secs_f64();

    let mut widths = vec![embedder.dim()];
    widths.extend(&settings.hidden);
    widths.push(1);
    let shape = Shape { widths: widths.clone() };
    let weights =
        Weights { data: settings.data_weight, physics: settings.physics_weight, monotone: settings.monotone_weight };
    let normalisation = Normalisation::of(&samples, &embedder.feature_states());
    let normalised = normalisation.apply(&samples);
    let objective = Objective { shape: &shape, samples: &normalised, weights };
    // The loss of a network as written (folding rounds), on the raw samples.
    let raw = Objective { shape: &shape, samples: &samples, weights };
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
    let bar = progress::bar(count * (settings.adam_epochs + settings.lbfgs_iterations), &label);
    let n = p.n();
    let train_from = |seed: u64| {
        let done = optimise(&objective, parameters(&initial_network(&widths, seed)), &schedule, &mut |c| {
            bar.inc(1);
            bar.set_message(format!("loss {:.3e}", c.loss.total));
        });
        let network = normalisation.fold(&shape.to_mlp(&done.theta));
        let loss = raw.evaluate(&parameters(&network), &mut vec![0.0; shape.n_params()]);
        let omega = state_network(&network, n);
        Candidate { seed, network, omega, loss, done }
    };
    let t = Instant::now();
    // The restarts train at once: each pass is parallel, but the optimiser's own work
    // between passes is not, and another restart's passes fill that time. Each network is
    // the same as trained alone (the loss is the same for any thread count).
    let seeds: Vec<u64> = (0..count).map(|r| settings.seed.wrapping_add(r as u64)).collect();
    let candidates: Vec<Candidate> = seeds.par_iter().map(|&seed| train_from(seed)).collect();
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
    timings.training = t.elapsed().as_secs_f64();
    let (_, Candidate { seed, network, omega, loss, done }) = best.expect("at least one restart");
    let held_out = held_out_error(&omega, &held);
    timings.total = start.elapsed().as_secs_f64();
    let summary = TrainSummary {
        problem: p.name.clone(),
        mode,
        embedding: embedder.kind,
        hull: embedder.hull_method(),
        inputs: embedder.dim(),
        hidden: settings.hidden.clone(),
        data_points: data.points.len(),
        collocation_points: samples.xi.len(),
        trajectories: p.value.trajectories,
        alpha: p.value.alpha_text.clone(),
        weights: [weights.data, weights.physics, weights.monotone],
        seed,
        restarts: if restarts.len() > 1 { restarts } else { Vec::new() },
        adam_epochs: done.adam_epochs,
        lbfgs_iterations: done.lbfgs_iterations,
        evaluations: done.evaluations,
        seconds_per_evaluation: done.seconds / done.evaluations.max(1) as f64,
        stopped_by: done.stopped_by,
        loss,
        held_out,
        timings_s: timings,
    };
    Ok(Trained { network, omega, summary, curve: done.curve })
}

/// The data rows T({z_d}) with W̃_Ns(z_d), and at N_pi fresh points T({z}), T(F({z})), ξ(z).
fn embedded_samples(p: &Problem, embedder: &Embedder, nu: &Expr, data: &ValueData, n_pi: usize) -> Samples {
    let xi = Xi::new(p, &p.alpha_expr(nu));
    let collocation = uniform_points(&p.learn, n_pi, p.train.seed ^ 0x9e37_79b9);
    let images: Vec<Vec<f64>> = collocation.par_iter().map(|z| embedder.image(z)).collect();
    Samples {
        dim: embedder.dim(),
        data: data.points.iter().flat_map(|z| embedder.singleton(z)).collect(),
        targets: data.values.clone(),
        singletons: collocation.iter().flat_map(|z| embedder.singleton(z)).collect(),
        images: images.concat(),
        xi: collocation.iter().map(|z| xi.at(z)).collect(),
        points: image_points(p, embedder, &collocation),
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
    score: Option<Score>,
    out: &Path,
    quick: bool,
) -> Result<Trained, String> {
    create_out(out)?;
    let (data, grid) = known.map_or((None, None), |k| (Some(k.data), k.grid));
    let trained = train(problem, mode, nu, data, score)?;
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
    report::write_loss_plot(&out.join(format!("loss_{m}.png")), &trained.curve).map_err(&io)?;
    if problem.n() == 2 {
        let p = mode.problem(problem);
        let side = super::heat_map_side(quick);
        let truth = match grid {
            Some(grid) => grid,
            None => value_data_for(&p, nu, grid_points(&p.learn, side), "level sets")?,
        };
        let net: Vec<f64> = truth.points.iter().map(|x| trained.omega.forward(x)).collect();
        report::write_level_sets(&out.join(format!("levels_{m}.png")), &p, side, &truth.values, &net).map_err(&io)?;
    }
    Ok(trained)
}
