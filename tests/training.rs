//! Training (paper §VI-B): the Zubov residual vanishes on the exact value function of
//! closed-form cases, training recovers that function, and `zubov train` writes its files.

use std::process::Command;
use zubov::embed::{Embedder, Xi};
use zubov::nn::train::zubov_residual;
use zubov::nn::Mlp;
use zubov::pipeline::train::{train, Guidance, Mode};
use zubov::problem::{Embedding, Problem};

fn problem(text: &str) -> Problem {
    Problem::from_str(text, "test.toml").unwrap()
}

/// The domain and the training sizes both closed-form cases share.
macro_rules! scalar_domain_and_training {
    () => {
        r#"
    [domain]
    learn = [[-1, 1]]
    verify = [[-1, 1]]
    [train]
    hidden = [12, 12]
    data_points = 300
    collocation_points = 300
    adam_epochs = 100
    lbfgs_iterations = 3000
"#
    };
}

/// x⁺ = a·x, α = x², X = R: V(x) = x²/(1 − a²), W = 1 − exp(−V).
const LINEAR: &str = concat!(
    r#"
    name = "linear"
    [system]
    state = ["x"]
    map = ["0.5*x"]
    [value]
    alpha = "x^2"
    horizon = 200
    trajectories = 1
"#,
    scalar_domain_and_training!()
);

/// x⁺ = w·x, w ∈ [0.3, 0.7]: the worst case is w = 0.7 throughout, so on the set
/// F({x}) = [0.3x, 0.7x] (box centre c = 0.5x, radius r = 0.2|x|) the value function is
/// W = 1 − exp(−(|c| + r)²/(1 − 0.7²)), and on {x} the same with r = 0.
const PARAMETRIC: &str = concat!(
    r#"
    name = "parametric"
    [system]
    state = ["x"]
    disturbance = { w = [0.3, 0.7] }
    map = ["w*x"]
    [value]
    alpha = "x^2"
    horizon = 200
    trajectories = 64
    signals = "vertex"
    embedding = "box"
"#,
    scalar_domain_and_training!()
);

fn linear_exact(x: f64) -> f64 {
    -f64::exp_m1(-x * x / (1.0 - 0.25))
}

fn parametric_exact(t: &[f64]) -> f64 {
    let sup = t[0].abs() + t[1];
    -f64::exp_m1(-sup * sup / (1.0 - 0.49))
}

fn grid() -> impl Iterator<Item = f64> {
    (0..=400).map(|k| -1.0 + k as f64 / 200.0)
}

fn xi_of(p: &Problem) -> Xi {
    Xi::new(p, &p.alpha_expr(&zubov::problem::expr::Expr::zero()))
}

#[test]
fn the_residual_of_the_exact_value_function_vanishes() {
    let p = problem(LINEAR);
    let e = Embedder::new(&p, Embedding::Auto).unwrap();
    let xi = xi_of(&p);
    for x in grid() {
        let r = zubov_residual(linear_exact(e.singleton(&[x])[0]), linear_exact(e.image(&[x])[0]), xi.at(&[x]));
        assert!(r.abs() < 1e-15, "x = {x}: residual {r}");
    }
    let p = problem(PARAMETRIC);
    let e = Embedder::new(&p, Embedding::Box).unwrap();
    let xi = xi_of(&p);
    for x in grid() {
        let image = e.image(&[x]);
        assert!((image[0] - 0.5 * x).abs() < 1e-16 && (image[1] - 0.2 * x.abs()).abs() < 1e-16);
        let r = zubov_residual(parametric_exact(&e.singleton(&[x])), parametric_exact(&image), xi.at(&[x]));
        assert!(r.abs() < 1e-15, "x = {x}: residual {r}");
        // A wrong worst case (w = 0.6 in the denominator) leaves a residual: the test can fail.
        let wrong_w = |t: &[f64]| -f64::exp_m1(-(t[0].abs() + t[1]).powi(2) / (1.0 - 0.36));
        let wrong = zubov_residual(wrong_w(&e.singleton(&[x])), wrong_w(&image), xi.at(&[x]));
        assert!(x.abs() < 0.2 || wrong.abs() > 1e-3, "x = {x}: {wrong}");
    }
}

fn max_error(net: &Mlp, exact: impl Fn(f64) -> f64) -> f64 {
    grid().map(|x| (net.forward(&[x]) - exact(x)).abs()).fold(0.0, f64::max)
}

#[test]
fn training_recovers_the_closed_form_value_functions() {
    let p = problem(LINEAR);
    let t = train(&p, Mode::Robust, &Mode::Robust.nu(&p).unwrap(), None, Guidance::default()).unwrap();
    let err = max_error(&t.omega, linear_exact);
    assert!(err <= 1e-3, "linear: max error {err}, loss {:?}", t.summary.loss);

    let p = problem(PARAMETRIC);
    let t = train(&p, Mode::Robust, &Mode::Robust.nu(&p).unwrap(), None, Guidance::default()).unwrap();
    assert_eq!(t.network.inputs(), 2);
    let err = max_error(&t.omega, |x| parametric_exact(&[x, 0.0]));
    assert!(err <= 1e-3, "parametric: max error {err}, loss {:?}", t.summary.loss);
    // ω̃ on the images, too: the set-valued function, not only its restriction to points.
    let on_sets = grid()
        .map(|x| (t.network.forward(&[0.5 * x, 0.2 * x.abs()]) - parametric_exact(&[0.5 * x, 0.2 * x.abs()])).abs());
    let err = on_sets.fold(0.0, f64::max);
    assert!(err <= 1e-3, "parametric on F({{x}}): max error {err}");
}

#[test]
fn the_nominal_mode_trains_on_the_centre_of_w() {
    let p = problem(PARAMETRIC);
    let t = train(&p, Mode::Nominal, &Mode::Nominal.nu(&p).unwrap(), None, Guidance::default()).unwrap();
    assert_eq!((t.summary.trajectories, t.network.inputs()), (1, 1));
    // Nominal W: w = 0.5 always, V = x²/(1 − 0.25); the robust one would be larger.
    let err = max_error(&t.omega, linear_exact);
    assert!(err <= 2e-3, "nominal: max error {err}");
}

#[test]
fn restarts_keep_the_network_the_score_rates_highest() {
    let mut p = problem(LINEAR);
    p.train.lbfgs_iterations = 200;
    let nu = Mode::Robust.nu(&p).unwrap();
    let single = train(&p, Mode::Robust, &nu, None, Guidance::default()).unwrap();
    assert_eq!((single.summary.seed, single.summary.restarts.len()), (1, 0));
    p.train.restarts = zubov::problem::Restarts { nominal: 1, robust: 3 };
    let missing = train(&p, Mode::Robust, &nu, None, Guidance::default()).err().unwrap_or_default();
    assert!(missing.contains("need a score"), "{missing}");
    // A score that differs between initialisations: the value at 0.9.
    let score = |omega: &Mlp| Ok(omega.forward(&[0.9]));
    let t = train(&p, Mode::Robust, &nu, None, Guidance { score: Some(&score), ..Guidance::default() }).unwrap();
    let runs = &t.summary.restarts;
    assert_eq!(runs.iter().map(|r| r.seed).collect::<Vec<_>>(), [1, 2, 3]);
    // The first of the best (min_by keeps the first of equals; max_by the last).
    let best = runs.iter().min_by(|a, b| b.score.total_cmp(&a.score)).unwrap();
    assert!(runs.iter().any(|r| r.score != best.score), "the initialisations should differ: {runs:?}");
    assert_eq!(t.summary.seed, best.seed);
    assert_eq!(t.omega.forward(&[0.9]), best.score);
    assert_eq!(t.summary.loss.total, best.loss);
    // The first restart is the single run, bit for bit.
    assert_eq!(runs[0].score, single.omega.forward(&[0.9]));
    // Lowest instead of highest: another network is kept.
    let lowest = |omega: &Mlp| Ok(-omega.forward(&[0.9]));
    let t_low = train(&p, Mode::Robust, &nu, None, Guidance { score: Some(&lowest), ..Guidance::default() }).unwrap();
    assert_ne!(t_low.summary.seed, t.summary.seed);
}

/// The refinement continues from the trained network on the points its finder names, with
/// their jittered copies added to the value data and the collocation points, round by round;
/// it keeps the network whose search reaches furthest, stops where the finder names none,
/// and the file's rounds need a finder.
#[test]
fn refinement_trains_on_the_counterexamples_it_is_given() {
    use zubov::pipeline::train::Counterexamples;
    let mut p = problem(LINEAR);
    p.train.lbfgs_iterations = 200;
    let nu = Mode::Robust.nu(&p).unwrap();
    let plain = train(&p, Mode::Robust, &nu, None, Guidance::default()).unwrap();
    p.train.refine = zubov::problem::Refine { rounds: 3, iterations: 300, points: 2 };
    let missing = train(&p, Mode::Robust, &nu, None, Guidance::default()).err().unwrap_or_default();
    assert!(missing.contains("refinement needs"), "{missing}");

    // A finder with nothing to report: round 0 only, the network as trained, bit for bit.
    let none = |_: &Mlp, _: usize, _: usize| Ok(Counterexamples::default());
    let guidance = Guidance { counterexamples: Some(&none), ..Guidance::default() };
    let same = train(&p, Mode::Robust, &nu, None, guidance).unwrap();
    let refinement = same.summary.refinement.as_ref().unwrap();
    assert_eq!((refinement.rounds.len(), refinement.kept), (1, 0));
    assert_eq!(same.network, plain.network);

    // "Counterexamples": the two grid points where ω_nn is farthest from the exact function;
    // the reach is minus the largest error, so that the best fit is kept.
    let rounds_seen = std::sync::Mutex::new(Vec::new());
    let worst = |omega: &Mlp, keep: usize, round: usize| {
        rounds_seen.lock().unwrap().push(round);
        let mut errors: Vec<(f64, f64)> = grid().map(|x| ((omega.forward(&[x]) - linear_exact(x)).abs(), x)).collect();
        errors.sort_by(|a, b| b.0.total_cmp(&a.0));
        let reach = -errors[0].0;
        let points = errors.iter().take(keep).map(|&(_, x)| (omega.forward(&[x]), vec![x])).collect();
        Ok(Counterexamples { points, reach })
    };
    let guidance = Guidance { counterexamples: Some(&worst), ..Guidance::default() };
    let refined = train(&p, Mode::Robust, &nu, None, guidance).unwrap();
    assert_eq!(*rounds_seen.lock().unwrap(), [0, 1, 2, 3]);
    let refinement = refined.summary.refinement.as_ref().unwrap();
    let rounds = &refinement.rounds;
    assert_eq!(rounds.len(), 4);
    assert_eq!(rounds[0].lbfgs_iterations, 0);
    for (k, r) in rounds.iter().enumerate() {
        // Each earlier round's two points with their four jittered copies, in both sample sets.
        assert_eq!((r.round, r.counterexamples), (k, 2));
        assert_eq!(r.data_points, plain.summary.data_points + 10 * k, "{r:?}");
        assert_eq!(r.collocation_points, plain.summary.collocation_points + 10 * k, "{r:?}");
        assert!(k == 0 || (r.lbfgs_iterations > 0 && r.lbfgs_iterations <= 300), "{r:?}");
    }
    // The kept network is the round of the largest reach, and its figures are the summary's.
    let best = (0..4).fold(0, |b, k| if rounds[k].reach > rounds[b].reach { k } else { b });
    assert_eq!(refinement.kept, best);
    assert_eq!(-max_error(&refined.omega, linear_exact), rounds[best].reach);
    assert_eq!(refined.summary.data_points, rounds[best].data_points);
    assert_eq!(refined.summary.loss.total, rounds[best].loss);
    // It went on from the trained network: more iterations on the same function fit it better.
    assert!(best > 0 && rounds[best].reach > rounds[0].reach, "{rounds:?}");
}

/// `zubov train` with `[train] refine`: the mode's E_c2 is computed, the rounds are run
/// against its level search's conditions and reported, the kept network is the one written,
/// and the loss curve goes on through the rounds.
#[test]
fn train_refines_on_its_level_searchs_counterexamples() {
    let dir = std::env::temp_dir().join(format!("zubov-refine-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let source = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/van_der_pol.toml");
    let text = std::fs::read_to_string(source).unwrap();
    assert!(!text.contains("[train]"), "test setup: van_der_pol.toml has no [train] table");
    let text = text + "\n[train]\nrefine = { rounds = 2 }\n";
    let file = dir.join("vdp.toml");
    std::fs::write(&file, text).unwrap();
    let out = zubov().arg("train").arg(&file).args(["--quick", "--out"]).arg(&dir).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("refinement, per round the lowest counterexample"), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("train_robust.json")).unwrap()).unwrap();
    let refinement = &summary["refinement"];
    let rounds = refinement["rounds"].as_array().unwrap_or_else(|| panic!("{summary}"));
    assert!((1..=3).contains(&rounds.len()), "{refinement}");
    let kept = refinement["kept"].as_u64().unwrap() as usize;
    let reach = |k: usize| rounds[k]["reach"].as_f64().unwrap();
    assert!((0..rounds.len()).all(|k| reach(k) <= reach(kept)), "{refinement}");
    assert_eq!(summary["loss"]["total"], rounds[kept]["loss"]);
    assert_eq!(summary["data_points"], rounds[kept]["data_points"]);
    for r in &rounds[1..] {
        assert!(r["lbfgs_iterations"].as_u64().unwrap() > 0, "{r}");
    }
    let csv = std::fs::read_to_string(dir.join("loss_robust.csv")).unwrap();
    let iterations = summary["adam_epochs"].as_u64().unwrap() + summary["lbfgs_iterations"].as_u64().unwrap();
    assert!(rounds.len() == 1 || csv.lines().count() as u64 > iterations + 1, "the curve goes on through the rounds");
    std::fs::remove_dir_all(&dir).ok();
}

fn zubov() -> Command {
    Command::new(env!("CARGO_BIN_EXE_zubov"))
}

#[test]
fn train_writes_the_networks_the_curve_and_the_plots() {
    let dir = std::env::temp_dir().join(format!("zubov-train-{}", std::process::id()));
    let problem = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/two_machine.toml");
    let out = zubov().args(["train", problem, "--quick", "--mode", "nominal", "--out"]).arg(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let omega = Mlp::from_file(&dir.join("omega_nominal.json")).unwrap();
    assert_eq!(omega.inputs(), 2);
    let full: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("network_nominal.json")).unwrap()).unwrap();
    assert_eq!(full["embedding"], "point");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("train_nominal.json")).unwrap()).unwrap();
    assert!(summary["loss"]["total"].as_f64().unwrap() < 1e-2, "{summary}");
    assert!(summary["held_out"]["rmse"].as_f64().unwrap() < 0.1, "{summary}");
    let csv = std::fs::read_to_string(dir.join("loss_nominal.csv")).unwrap();
    assert!(csv.starts_with("iteration,optimiser,total,data,physics,monotone,seconds\n") && csv.lines().count() > 100);
    for png in ["loss_nominal.png", "levels_nominal.png"] {
        assert_eq!(&std::fs::read(dir.join(png)).unwrap()[1..4], b"PNG");
    }
    let bad = zubov().args(["train", problem, "--mode", "sideways"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("robust or nominal"));
    std::fs::remove_dir_all(&dir).ok();
}
