//! Value data for the two-machine example at the paper's sizes (N_d = 5000, N_traj = 1000,
//! N_s = 500; the paper's Table I: 278 s in MATLAB), and the tape evaluator against the same map
//! written as a native Rust closure. Run: `cargo bench --bench value_data`.
//! Prints medians of 5 runs; `ZUBOV_BENCH_RUNS` changes the count.

use std::time::Instant;
use zubov::lyapunov::initial_nu;
use zubov::num::Pack;
use zubov::problem::expr::Tape;
use zubov::problem::Problem;
use zubov::sim::{uniform_points, value_data, Kernel, Signals, LANES};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn runs() -> usize {
    std::env::var("ZUBOV_BENCH_RUNS").ok().and_then(|s| s.parse().ok()).unwrap_or(5)
}

fn main() {
    let problem = Problem::two_machine();
    let nu = initial_nu(&problem).expect("nu");
    let alpha = problem.alpha_expr(&nu);
    let kernel = Kernel::new(&problem, Some(&alpha));
    let v = &problem.value;
    let signals = Signals::generate(v.signals, &problem.w_box, v.trajectories, v.horizon, v.seed, LANES);
    let points = uniform_points(&problem.learn, problem.train.data_points, problem.train.seed);

    let mut times = Vec::new();
    for r in 0..runs() {
        let t = Instant::now();
        let w = value_data(&kernel, &signals, v.horizon, &points, &|| {});
        times.push(t.elapsed().as_secs_f64());
        let mean = w.iter().sum::<f64>() / w.len() as f64;
        eprintln!("run {r}: {:.2} s (mean W = {mean:.4})", times[r]);
    }
    println!(
        "value data, two-machine, N_d = {}, N_traj = {}, N_s = {}, {} threads: median {:.2} s (paper: 278 s)",
        points.len(),
        v.trajectories,
        v.horizon,
        rayon::current_num_threads(),
        median(times)
    );

    tape_vs_native(&problem);
    rigid_rod();
}

/// Rigid-rod value data at the paper's sizes (N_d = 7000, N_traj = 3000): time and peak RSS.
fn rigid_rod() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/rigid_rod.toml");
    let problem = Problem::from_file(std::path::Path::new(path)).expect("rod");
    let nu = initial_nu(&problem).expect("nu");
    let kernel = Kernel::new(&problem, Some(&problem.alpha_expr(&nu)));
    let v = &problem.value;
    let signals = Signals::generate(v.signals, &problem.w_box, v.trajectories, v.horizon, v.seed, LANES);
    let points = uniform_points(&problem.learn, problem.train.data_points, problem.train.seed);
    let t = Instant::now();
    let w = value_data(&kernel, &signals, v.horizon, &points, &|| {});
    println!(
        "value data, rigid rod, N_d = {}, N_traj = {}, N_s = {}: {:.2} s, mean W = {:.4}, peak RSS {} MiB",
        points.len(),
        v.trajectories,
        v.horizon,
        t.elapsed().as_secs_f64(),
        w.iter().sum::<f64>() / w.len() as f64,
        peak_rss_kib() / 1024
    );
}

/// The process's peak resident set size (VmHWM), in KiB.
fn peak_rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM:")).map(|l| l.to_string()))
        .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}

/// The map alone, 10⁷ evaluations: the tape over Pack<LANES> (how simulation runs it) and
/// over plain f64, each against the same map as a native closure over f64.
fn tape_vs_native(problem: &Problem) {
    let n_eval = 10_000_000usize;
    let tape = Tape::compile(&problem.map, 3);
    let native = |x1: f64, x2: f64, w: f64| -> (f64, f64) {
        let dt = 0.2;
        let s = (std::f64::consts::PI / 3.0).sin();
        (x1 + dt * x2, x2 - dt * (w * x2 + (x1 + std::f64::consts::PI / 3.0).sin() - s))
    };
    let mut tape_times = Vec::new();
    let mut scalar_times = Vec::new();
    let mut native_times = Vec::new();
    for _ in 0..runs() {
        let (mut a, mut b) = (0.3, 0.1);
        let mut regs = zubov::problem::expr::Registers::new();
        let mut out = [0.0; 2];
        let t = Instant::now();
        for _ in 0..n_eval {
            tape.eval(&[std::hint::black_box(a), b, 0.5], &mut regs, &mut out);
            (a, b) = (out[0], out[1]);
        }
        scalar_times.push(t.elapsed().as_secs_f64());
        std::hint::black_box((a, b));

        let mut x = [Pack::<LANES>([0.3; LANES]), Pack([0.1; LANES])];
        let w = Pack([0.5; LANES]);
        let mut regs = zubov::problem::expr::Registers::new();
        let mut out = [Pack([0.0; LANES]); 2];
        let t = Instant::now();
        for _ in 0..n_eval / LANES {
            tape.eval(&[x[0], x[1], w], &mut regs, &mut out);
            x = [out[0], out[1]];
        }
        tape_times.push(t.elapsed().as_secs_f64());
        std::hint::black_box(x);

        let (mut a, mut b) = (0.3, 0.1);
        let t = Instant::now();
        for _ in 0..n_eval {
            (a, b) = native(std::hint::black_box(a), b, 0.5);
        }
        native_times.push(t.elapsed().as_secs_f64());
        std::hint::black_box((a, b));
    }
    let (tt, st, nt) = (median(tape_times), median(scalar_times), median(native_times));
    let ns = |t: f64| t / n_eval as f64 * 1e9;
    println!(
        "map evaluations: tape over Pack<{LANES}> {:.1} ns/eval, tape over f64 {:.1} ns/eval, native closure {:.1} ns/eval; ratios to native {:.2} (pack), {:.2} (f64)",
        ns(tt),
        ns(st),
        ns(nt),
        tt / nt,
        st / nt
    );
}
