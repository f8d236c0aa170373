//! The verifier's benchmarks (`cargo bench --bench verify`; medians of `ZUBOV_BENCH_RUNS`,
//! default 5):
//! 1. head to head with α,β-CROWN on SafeROA's published network (tests/peer/): the
//!    inclusion proof, the refutation at the published c2 and the proof at c2 = 0.4765625;
//! 2. natural vs mean-value vs the default vs the second-order enclosure on that proof;
//! 3. the decrease condition for a 2×20 tanh network fitted to the two-machine quadratic
//!    Lyapunov function, W = [0.25, 0.75], and for a stored 2×30 network on the rigid rod
//!    (`benches/rigid_rod_network.json`, fitted the same way), the same network for every build;
//! 4. `zubov check` on each certificate against the search that produced it;
//! 5. the level search on SafeROA's band (`zubov verify --decrease LO:max`): its time and
//!    how many searches it needed.
//!
//! `ZUBOV_BENCH_ONLY=peer|two_machine|rigid_rod` runs one part; `ZUBOV_BENCH_SAVE=DIR`
//! writes each certificate there (to profile `zubov check` on it alone).

use std::path::Path;
use std::time::{Duration, Instant};
use zubov::lyapunov::ellipsoid::MapData;
use zubov::lyapunov::{lmi, quadratic_form};
use zubov::nn::fit::{fit, initial_network};
use zubov::nn::train::Schedule;
use zubov::nn::Mlp;
use zubov::problem::expr::Tape;
use zubov::problem::Problem;
use zubov::sim::halton_points;
use zubov::verify::certificate::check;
use zubov::verify::claims::{Claim, Function, ProblemView};
use zubov::verify::{largest_decrease, verify_claim, Band, Enclosure, Limits, Outcome, Subject, Verified};

fn runs() -> usize {
    std::env::var("ZUBOV_BENCH_RUNS").ok().and_then(|s| s.parse().ok()).unwrap_or(5)
}

/// `ZUBOV_BENCH_ONLY=peer|two_machine|rigid_rod` runs one part.
fn selected(part: &str) -> bool {
    std::env::var("ZUBOV_BENCH_ONLY").map_or(true, |only| only == part)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median time of `runs()` verifications, with the last result.
fn timed(view: &ProblemView, subject: &Subject, claim: &Claim, mode: Enclosure, limits: &Limits) -> (f64, Verified) {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..runs() {
        let t = Instant::now();
        let v = verify_claim(view, subject, claim, mode, limits).expect("verification runs");
        times.push(t.elapsed().as_secs_f64());
        last = Some(v);
    }
    (median(times), last.expect("at least one run"))
}

fn report(label: &str, seconds: f64, v: &Verified) {
    let (_, outcome) = v.outcomes.last().expect("a condition");
    let s = outcome.stats();
    println!(
        "{label:<44} {:<8} median {seconds:.3} s, {} boxes, {:.0} boxes/s, depth {}",
        outcome.verdict(),
        s.boxes,
        s.boxes_per_second(),
        s.depth
    );
    if let Some(cert) = &v.certificate {
        if let Ok(dir) = std::env::var("ZUBOV_BENCH_SAVE") {
            let name: String = label.trim().chars().map(|c| if c.is_alphanumeric() { c } else { '_' }).collect();
            let path = Path::new(&dir).join(format!("{name}.json"));
            cert.save(&path).expect("the certificate is written");
            println!("{:<44} certificate written to {}", "", path.display());
        }
        let mut times = Vec::new();
        for _ in 0..runs() {
            let r = check(cert).expect("the certificate checks");
            times.push(r.seconds);
        }
        let c = median(times);
        println!("{:<44} check median {c:.3} s: {:.1}× faster than the search", "", seconds / c);
    }
}

fn main() {
    if selected("peer") {
        peer();
    }
    if selected("two_machine") {
        let problem = example("two_machine");
        let (net, source) = fitted(&problem, &[2, 20, 20, 1], 1.0);
        band(&problem, &net, &source, 0.01);
    }
    // The rod's network is stored, not fitted here: the fit is chaotic in the last bits of P,
    // so a build that rounds one operation of the LMI's input differently fits another
    // network, whose band may be far harder, and two builds would not verify the same thing.
    // ROD_NETWORK is the fit below (`fitted(&problem, &[3, 30, 30, 1], 3e-3)`: the rod's
    // ellipsoids are small, ν ≤ 1.5e-3 with λ_max(P) = 1, so V = ν/3e-3 is fitted on the
    // bounding box of {ν ≤ 3e-3}, where the network resolves them), as one build made it.
    if selected("rigid_rod") {
        let problem = example("rigid_rod");
        let net = Mlp::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join(ROD_NETWORK)).expect("the rod's network");
        band(&problem, &net, &format!("read from {ROD_NETWORK}"), 0.1);
    }
}

/// The layer widths of `net`, inputs first: `[3, 30, 30, 1]`.
fn widths_of(net: &Mlp) -> String {
    let widths: Vec<usize> = std::iter::once(net.inputs()).chain(net.layers.iter().map(|l| l.bias.len())).collect();
    format!("{widths:?}")
}

/// The rod's [3, 30, 30, 1] network for the band benchmark (see `main`).
const ROD_NETWORK: &str = "benches/rigid_rod_network.json";

fn peer() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peer");
    let problem = Problem::from_file_for_conditions(&dir.join("problem.toml")).expect("peer problem");
    let net = Mlp::from_file(&dir.join("network.json")).expect("peer network");
    let (view, subject) = (ProblemView::of(&problem), Subject::network(&net));
    let limits = Limits::default();
    println!(
        "peer network (α,β-CROWN on this CPU: 1.6 s BaB for the inclusion, 48–65 s to refute, 3.0–9.3 s BaB to prove)"
    );
    let inclusion = Claim::Inclusion {
        level: 0.126953125,
        into: "21.9377*x1^2 + 21.6816*x1*x2 + 33.6321*x2^2".into(),
        bound: 0.8591392713297208,
        strict: true,
    };
    let (t, v) = timed(&view, &subject, &inclusion, Enclosure::default(), &limits);
    report("inclusion V <= 0.126953125", t, &v);
    for hi in [0.478515625, 0.4765625] {
        let claim = Claim::Decrease { function: Function::V, lo: 0.126953125, hi, epsilon: 0.0 };
        let (t, v) = timed(&view, &subject, &claim, Enclosure::default(), &limits);
        report(&format!("decrease band up to {hi}"), t, &v);
    }
    level_search(&view, &subject);
    println!("enclosures on the proof at 0.4765625 (one run each; natural stopped at 30 s):");
    let claim = Claim::Decrease { function: Function::V, lo: 0.126953125, hi: 0.4765625, epsilon: 0.0 };
    for mode in [Enclosure::Natural, Enclosure::MeanValue, Enclosure::Both, Enclosure::SecondOrder] {
        let limits = Limits { time: Duration::from_secs(30), ..Limits::default() };
        let t = Instant::now();
        let v = verify_claim(&view, &subject, &claim, mode, &limits).expect("runs");
        let (_, o) = v.outcomes.last().expect("a condition");
        println!(
            "  {mode:<10?} {:<8} {:.2} s, {} boxes, {:.0} boxes/s",
            o.verdict(),
            t.elapsed().as_secs_f64(),
            o.stats().boxes,
            o.stats().boxes_per_second()
        );
    }
}

/// The largest top of the peer's band from its c1 (`largest_decrease`, tolerance 1e-3 of the
/// band, as `zubov verify --decrease LO:max`): the median time and the searches of the last run.
fn level_search(view: &ProblemView, subject: &Subject) {
    let band = Band {
        view,
        subject,
        function: Function::V,
        lo: 0.126953125,
        outside: None,
        epsilon: 0.0,
        tolerance: 1e-3,
        cap: f64::INFINITY,
    };
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..runs() {
        let t = Instant::now();
        let found = largest_decrease(&band, Enclosure::default(), &Limits::default(), &mut |_, _, _| {});
        times.push(t.elapsed().as_secs_f64());
        last = Some(found.expect("the level search runs"));
    }
    let found = last.expect("at least one run");
    let searches = found.attempts.iter().filter(|a| a.verdict != "ViolatedBySampling").count();
    let best = found.best.map_or("none".into(), |b| format!("{b:.7}"));
    println!("{:<44} median {:.3} s, {searches} searches, top {best}", "level search from c1", median(times));
}

fn example(name: &str) -> Problem {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("examples/{name}.toml"));
    Problem::from_file(&path).expect("example")
}

/// A `widths` network fitted to ν/`level` (ν = xᵀPx of the problem's LMI) on the bounding
/// box of {ν ≤ `level`} within X_v, and what it took.
fn fitted(problem: &Problem, widths: &[usize], level: f64) -> (Mlp, String) {
    let data = MapData { map: &problem.map, n: problem.n(), w_box: &problem.w_box };
    let p = lmi::solve(&data.linearisation().expect("linearisation").vertices).expect("LMI").p;
    let nu = Tape::compile(&[quadratic_form(&p)], problem.n());
    let p_inv = p.clone().try_inverse().expect("P invertible");
    let fit_box: Vec<[f64; 2]> = problem
        .verify
        .iter()
        .enumerate()
        .map(|(i, [lo, hi])| {
            let r = (level * p_inv[(i, i)]).sqrt();
            [lo.max(-r), hi.min(r)]
        })
        .collect();
    let xs = halton_points(&fit_box, 4000);
    let ys: Vec<f64> = xs.iter().map(|x| nu.eval_one::<f64>(x) / level).collect();
    let mut net = initial_network(widths, 7);
    let t = Instant::now();
    // 1 000 L-BFGS pairs: with 50 the rod's fit stays at MSE ~7e-5, too coarse for its
    // decrease to hold just above the band's bottom.
    let schedule =
        Schedule { adam_epochs: 2000, lr: 3e-3, lbfgs_iterations: 3000, memory: 1000, ..Schedule::default() };
    let mse = fit(&mut net, &xs, &ys, &schedule).data;
    (net, format!("fitted to x'Px in {:.1} s (MSE {mse:.2e})", t.elapsed().as_secs_f64()))
}

/// The decrease condition of `net` on the largest band above `lo` and within its fit (V ≤ 1)
/// that verifies (found once, untimed, each attempt printed), timed at 98 % of it with the
/// first-order and the default enclosures, and its check.
fn band(problem: &Problem, net: &Mlp, source: &str, lo: f64) {
    let name = &problem.name;
    println!("\n{name}: {} network {source}, W = {:?}", widths_of(net), problem.w_box);
    let view = ProblemView::of(problem);
    let subject = Subject::network(net);
    let limits = Limits { time: Duration::from_secs(120), ..Limits::default() };
    // The band's top at most 1: the level set ν = `level` the network was fitted inside.
    let band = Band {
        view: &view,
        subject: &subject,
        function: Function::V,
        lo,
        outside: None,
        epsilon: 0.0,
        tolerance: 1e-3,
        cap: 1.0,
    };
    let each = &mut |hi: f64, _: &_, o: &Outcome| {
        let s = o.stats();
        eprintln!("  attempt up to {hi:.6}: {} ({} boxes, {:.1} s)", o.verdict(), s.boxes, s.seconds);
    };
    let found = largest_decrease(&band, Enclosure::default(), &limits, each).expect("band search");
    let Some(best) = found.best else {
        println!("  no band above {lo} verified ({} attempts)", found.attempts.len());
        return;
    };
    let hi = lo + 0.98 * (best - lo);
    println!(
        "  largest verified band [{lo}, {best:.6}] after {} attempts; timing [{lo}, {hi:.6}]",
        found.attempts.len()
    );
    let claim = Claim::Decrease { function: Function::V, lo, hi, epsilon: 0.0 };
    for mode in [Enclosure::Both, Enclosure::SecondOrder] {
        let (t, v) = timed(&view, &subject, &claim, mode, &limits);
        report(&format!("  {name} decrease (dW shape), {mode:?}"), t, &v);
        if let Some((_, Outcome::Refuted { .. } | Outcome::Unknown { .. })) = v.outcomes.last() {
            println!("  (not proved at 98 % of the band)");
        }
    }
}
