//! Training at the paper's sizes (`cargo bench --bench train`): for each of the four examples,
//! the robust network trained as its problem file says (100 Adam epochs, then L-BFGS up to
//! the file's budget), against the paper's Table I: the time to reach the paper's total loss
//! (read off the loss curve), the final losses, the iterations and the cost per pass.
//! One run each (a run is 30–90 s); the value data is computed first and not timed here.
//!
//! `ZUBOV_BENCH_ONLY=two_machine|polynomial|rigid_rod|rational` runs one example;
//! `ZUBOV_BENCH_ONLY=pass` times only one loss-and-gradient pass at the rod's sizes.

use std::path::Path;
use std::time::Instant;
use zubov::nn::fit::initial_network;
use zubov::nn::train::{parameters, Objective, Samples, Shape, Weights};
use zubov::pipeline::train::{train, Guidance, Mode};
use zubov::pipeline::value_data_for;
use zubov::problem::Problem;
use zubov::sim::uniform_points;

/// (example, the paper's total loss and training time in seconds, our target time).
const PAPER: [(&str, f64, f64, f64); 4] = [
    ("two_machine", 4.0e-6, 218.7, 30.0),
    ("polynomial", 7.8e-5, 211.0, 30.0),
    ("rigid_rod", 1.0e-4, 622.2, 90.0),
    ("rational", 2.0e-6, 613.3, 30.0),
];

/// The median time of one loss-and-gradient pass at the rod's sizes (box embedding: 6
/// inputs; 2×30; N_d = N_pi = 7000), on fixed pseudo-random samples: the paper's loss, and
/// with the monotonicity term (one image point per collocation point) beside it.
fn pass() {
    let (dim, n) = (6, 7000);
    let rows = |shift: f64| -> Vec<f64> { (0..n * dim).map(|k| (k as f64 * 0.37 + shift).sin()).collect() };
    let seed_loss = Samples {
        dim,
        data: rows(0.0),
        targets: (0..n).map(|k| (k as f64 * 0.11).cos()).collect(),
        singletons: rows(1.0),
        images: rows(2.0),
        xi: (0..n).map(|k| 0.5 + 0.4 * (k as f64).sin()).collect(),
        points: Vec::new(),
    };
    let monotone = Samples { points: rows(2.5), ..seed_loss.clone() };
    let net = initial_network(&[dim, 30, 30, 1], 1);
    let shape = Shape::of(&net);
    let theta = parameters(&net);
    let median = |samples: &Samples, monotone: f64| {
        let weights = Weights { data: 0.1, physics: 1.0, monotone };
        let objective = Objective { shape: &shape, samples, weights };
        let mut grad = vec![0.0; theta.len()];
        let mut times: Vec<f64> = (0..200)
            .map(|_| {
                let t = Instant::now();
                objective.evaluate(&theta, &mut grad);
                t.elapsed().as_secs_f64()
            })
            .collect();
        times.sort_by(f64::total_cmp);
        times[100]
    };
    let (plain, with) = (median(&seed_loss, 0.0), median(&monotone, 10.0));
    println!("one pass, 6 -> 30 -> 30 -> 1, N_d = N_pi = 7000: median {:.2} ms (200 passes)", 1e3 * plain);
    println!("  with the monotonicity term: median {:.2} ms ({:.2}x)", 1e3 * with, with / plain);
}

fn main() {
    let only = std::env::var("ZUBOV_BENCH_ONLY").ok();
    if only.as_deref() == Some("pass") {
        return pass();
    }
    println!("| example | N_d/N_pi | value data (s) | time to the paper's loss (s) | target (s) | final loss | L_d | L_pi | Adam + L-BFGS | ms/pass | training (s) | paper: loss, t_t (s) |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (name, paper_loss, paper_time, target) in PAPER {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("examples/{name}.toml"));
        let mut problem = Problem::from_file(&path).expect("example");
        // One network's training: restarts repeat it from other initialisations.
        problem.train.restarts = zubov::problem::Restarts::both(1);
        let nu = Mode::Robust.nu(&problem).expect("ν");
        let s = &problem.train;
        let data = value_data_for(&problem, &nu, uniform_points(&problem.learn, s.data_points, s.seed), "value data")
            .expect("value data");
        let data_seconds = data.seconds;
        let t = train(&problem, Mode::Robust, &nu, Some(data), Guidance::default()).expect("training");
        let reached = t.curve.iter().find(|c| c.loss.total <= paper_loss).map(|c| c.seconds);
        let m = &t.summary;
        println!(
            "| {name} | {}/{} | {data_seconds:.1} | {} | {target:.0} | {:.2e} | {:.2e} | {:.2e} | {} + {} | {:.2} | {:.1} | {paper_loss:.1e}, {paper_time} |",
            m.data_points,
            m.collocation_points,
            reached.map_or("not reached".to_string(), |r| format!("{r:.1}")),
            m.loss.total,
            m.loss.data,
            m.loss.physics,
            m.adam_epochs,
            m.lbfgs_iterations,
            1e3 * m.seconds_per_evaluation,
            m.timings_s.training,
        );
    }
}
