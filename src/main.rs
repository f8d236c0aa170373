//! The `zubov` command line (thin: parsing and printing; the work is in the library).

// `!(a < b)` is deliberate: it is true for NaN, which must fail a check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use clap::{Parser, Subcommand};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;
use zubov::nn::Mlp;
use zubov::pipeline::{self, SimulateSummary};
use zubov::problem::Problem;
use zubov::verify::certificate::{check, scenario_of, Certificate};
use zubov::verify::claims::{Claim, Function, ProblemView};
use zubov::verify::{
    largest_decrease, smt2, verify_claim, Band, Enclosure, Limits, Nu, Outcome, Outside, Subject, Verdict, Verified,
};

/// `println!` that ends the process quietly, with the status a SIGPIPE would give, when
/// stdout is closed (`zubov check CERT.json | head -1`) instead of panicking.
macro_rules! say {
    ($($arg:tt)*) => {
        if let Err(e) = writeln!(std::io::stdout(), $($arg)*) {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                std::process::exit(141);
            }
        }
    };
}

#[derive(Parser)]
#[command(name = "zubov", version, about = "Certified safe robust regions of attraction")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// The whole pipeline: E_c1 → E_c2 → value data → nominal and robust training → levels →
    /// verification → report, for Scenario 1 and 2; with no file, the embedded two-machine
    /// example. Exit status: 0 done, 2 bad input.
    Run {
        /// The problem file (TOML); none: the embedded two-machine example.
        problem: Option<PathBuf>,
        #[command(flatten)]
        output: Output,
    },
    /// Value data W̃_Ns (value_data.csv), a heat map (2-D) and the empirical DOA fraction.
    /// Exit status: 0 done, 2 bad input.
    Simulate {
        /// The problem file (TOML).
        problem: PathBuf,
        #[command(flatten)]
        output: Output,
    },
    /// Physics-informed training of the value function: network_<mode>.json (ω̃ on the
    /// embedding), omega_<mode>.json (ω_nn on the states, for `verify`), the loss curve
    /// (CSV, PNG), train_<mode>.json and, for 2-D problems, levels_<mode>.png.
    /// Exit status: 0 done, 2 bad input.
    Train {
        /// The problem file (TOML).
        problem: PathBuf,
        /// robust (the paper's method, full W) or nominal (W at its centre, one trajectory).
        #[arg(long, default_value = "robust")]
        mode: pipeline::train::Mode,
        #[command(flatten)]
        output: Output,
    },
    /// The initial ellipsoid E_c1 and the enlarged E_c2, Scenario 1 and 2, with certificates.
    /// Exit status: 0 done, 2 bad input.
    Ellipsoid {
        /// The problem file (TOML).
        problem: PathBuf,
        #[command(flatten)]
        output: Output,
    },
    /// The paper's four examples end to end: Table I beside the paper's and Figs. 1–4, written
    /// to out/paper/ (or --out), each example in a folder of its own.
    /// Exit status: 0 done, 2 bad input.
    Paper {
        #[command(flatten)]
        output: Output,
    },
    /// Verify a network trained anywhere against the paper's condition shapes.
    /// Exit status: 0 proved, 1 refuted, 3 unknown, 2 bad input.
    Verify(VerifyArgs),
    /// Re-verify a certificate from the file alone, and say what problem it is about.
    /// Exit status: 0 valid, 1 not valid (or not about --problem's problem), 2 bad input.
    Check {
        /// The certificate (JSON) that `run`, `ellipsoid` or `verify` wrote.
        certificate: PathBuf,
        /// A problem file the certificate must be about: its map, W (full, or at its centre
        /// for Scenario 1), safe set and X_v as loading resolves them (constants, closed
        /// loop), else the check fails.
        #[arg(long, value_name = "PROBLEM")]
        problem: Option<PathBuf>,
    },
    /// Write each condition of a certificate as an SMT-LIB2 query for dReal (unsat = holds):
    /// CERT.<k>.<condition>.smt2 for its k-th condition. Exit status: 0 done, 2 bad input.
    ExportSmt2 {
        /// The certificate (JSON).
        certificate: PathBuf,
        /// Folder for the .smt2 files (default: beside the certificate).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// Where a pipeline command writes, and at what sizes.
#[derive(clap::Args)]
struct Output {
    /// Output folder (default: out/<name>/, for `paper` out/paper/).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Reduced sizes for a fast smoke run (a tenth of the points and trajectories, shorter
    /// training and time limits).
    #[arg(long)]
    quick: bool,
    /// Write into a folder that holds another problem's results (its certificates among
    /// them), replacing what it holds.
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args)]
struct VerifyArgs {
    /// Problem file ([system], [safe] and [domain] are used).
    problem: PathBuf,
    /// The network V, in zubov's network JSON (PyTorch's weight order, out × in; tanh, relu, leaky_relu, sigmoid, softplus or identity layers).
    #[arg(long)]
    network: PathBuf,
    /// LO ≤ V ≤ HI ⇒ V∘f − V ≤ −ε (< 0 when ε = 0), g < 1, f ∈ X_v. `LO:max` finds the
    /// largest HI that verifies. With --outside: `HI`, or `LO:max` with LO where the search
    /// starts.
    #[arg(long, value_name = "LO:HI")]
    decrease: Option<String>,
    /// The required decrease ε of --decrease (0: strict decrease).
    #[arg(long, default_value_t = 0.0)]
    epsilon: f64,
    /// --decrease outside E_c2 = {ν < C2} instead of above LO: V ≤ HI ∧ ν ≥ C2 ⇒ the same
    /// conclusions, the decrease or else a step into E_c2, ν(f) < C2 (`[levels] lemma =
    /// "outside"`). Needs --nu.
    #[arg(long, value_name = "C2")]
    outside: Option<f64>,
    /// With --outside: only where ν ≤ CAP too, with ν(f) ≤ CAP a conclusion, so that the
    /// set proved is {V ≤ HI, ν ≤ CAP} ∪ E_c2 (the search then need not bound V where ν > CAP).
    #[arg(long, value_name = "CAP")]
    nu_cap: Option<f64>,
    /// A certificate whose ν --outside uses (an E_c2 certificate of `zubov run`: e_c2_robust.json).
    #[arg(long, value_name = "CERTIFICATE")]
    nu: Option<PathBuf>,
    /// V = network + λ·ν in every claim, with ν from --nu (`[levels] nu_weight`).
    #[arg(long, value_name = "λ")]
    nu_weight: Option<f64>,
    /// V ≤ LEVEL ⇒ the --into inequality.
    #[arg(long, value_name = "LEVEL")]
    inclusion: Option<f64>,
    /// "EXPR < C" or "EXPR <= C", EXPR over the states.
    #[arg(long, value_name = "\"EXPR < C\"")]
    into: Option<String>,
    /// Where to write the certificate when proved (default: certificate.json); an existing
    /// file is an error unless --force.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace the --out file if it exists.
    #[arg(long)]
    force: bool,
    /// natural, mean-value, both or second-order.
    #[arg(long, default_value = "second-order")]
    enclosure: Enclosure,
    /// Boxes judged before giving up with "unknown" (default 4000000, or what the free
    /// memory holds where that is fewer; a limit given that the memory cannot hold is an
    /// error).
    #[arg(long)]
    max_boxes: Option<usize>,
    /// Seconds per condition.
    #[arg(long, default_value_t = 600.0)]
    time_limit: f64,
    /// Points sampled for a counterexample before branch-and-bound.
    #[arg(long, default_value_t = 20_000)]
    samples: usize,
}

enum Failure {
    /// Bad input: exit 2.
    Input(String),
    /// A verdict other than success: exit with this code.
    Verdict(u8),
}

impl From<String> for Failure {
    fn from(e: String) -> Self {
        Failure::Input(e)
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => {
            eprintln!("zubov: no command given, so running the embedded two-machine example (`zubov --help` lists the commands)");
            run(None, &Output { out: None, quick: false, force: false })
        }
        Some(Command::Run { problem, output }) => run(problem.as_deref(), &output),
        Some(Command::Simulate { problem, output }) => simulate(&problem, &output),
        Some(Command::Ellipsoid { problem, output }) => ellipsoid(&problem, &output),
        Some(Command::Train { problem, mode, output }) => train(&problem, mode, &output),
        Some(Command::Paper { output }) => paper(&output),
        Some(Command::Verify(args)) => verify(&args),
        Some(Command::Check { certificate, problem }) => check_file(&certificate, problem.as_deref()),
        Some(Command::ExportSmt2 { certificate, out }) => export_smt2(&certificate, out),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Verdict(code)) => ExitCode::from(code),
        Err(Failure::Input(e)) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn load(path: Option<&Path>, quick: bool) -> Result<Problem, String> {
    let p = match path {
        Some(p) => Problem::from_file(p).map_err(|e| e.to_string())?,
        None => Problem::two_machine(),
    };
    Ok(if quick { p.quick() } else { p })
}

/// The folder a command on `problem` writes into: `--out` or out/<name>/, unless it holds
/// another problem's results and `--force` is not given.
fn out_dir(output: &Output, problem: &Problem) -> Result<PathBuf, String> {
    let dir = output.out.clone().unwrap_or_else(|| Path::new("out").join(&problem.name));
    if !output.force {
        pipeline::claim_folder(&dir, &problem.name)?;
    }
    Ok(dir)
}

fn run(path: Option<&Path>, args: &Output) -> Result<(), Failure> {
    let problem = load(path, args.quick)?;
    match problem.description.as_str() {
        "" => eprintln!("zubov run: {}", problem.name),
        description => eprintln!("zubov run: {} — {description}", problem.name),
    }
    let dir = out_dir(args, &problem)?;
    let output = pipeline::run(&problem, &dir, args.quick)?;
    print_run(&output);
    say!("report: {}, {}", dir.join("report.json").display(), dir.join("report.md").display());
    Ok(())
}

fn paper(args: &Output) -> Result<(), Failure> {
    let dir = args.out.clone().unwrap_or_else(|| Path::new("out").join("paper"));
    let outputs = pipeline::paper::paper(&dir, args.quick, args.force)?;
    for o in &outputs {
        say!("\n{}", o.report["problem"].as_str().unwrap_or(""));
        print_run(o);
    }
    say!("\nTable I: {}", dir.join("table1.md").display());
    Ok(())
}

/// One line for the simulation of every certified set, or a warning for each set that a
/// simulated trajectory contradicts.
fn print_simulation_checks(o: &pipeline::RunOutput) {
    let sets = o.ellipsoids.iter().map(|e| (&e.scenario, "ellipsoid", &e.simulation));
    let sets: Vec<_> = sets.chain(o.neural.iter().map(|r| (&r.scenario, r.method.as_str(), &r.simulation))).collect();
    let checks: Vec<_> = sets.iter().filter_map(|(s, m, c)| c.as_ref().map(|c| (s, m, c))).collect();
    let mut contradicted = false;
    for (scenario, method, c) in &checks {
        if c.points == 0 {
            say!("note: {method} ({scenario}): none of the volume points lies in the set; not simulated");
        }
        if let Some(x) = c.first_failure.as_ref().filter(|_| c.failures > 0) {
            contradicted = true;
            say!(
                "WARNING: {method} ({scenario}): {} of {} simulated points of the certified set did not stay in X ∩ X_v and converge within {} steps (first: {x:?}); re-check the certificate, or lengthen [doa] horizon",
                c.failures,
                c.points,
                c.horizon
            );
        }
    }
    if let (false, Some((_, _, c))) = (contradicted, checks.first()) {
        let points: usize = checks.iter().map(|(_, _, c)| c.points).sum();
        say!(
            "simulation: {points} points of the {} certified sets, {} signals × {} steps each: every trajectory stayed in X ∩ X_v and converged",
            checks.len(),
            c.signals,
            c.horizon
        );
    }
}

/// One line for the certificates the run wrote, each read back and re-checked (a failure
/// stops the run before this).
fn print_rechecks(o: &pipeline::RunOutput) {
    let ellipsoids = o.ellipsoids.iter().flat_map(|e| [&e.check_c1, &e.check_c2].into_iter().flatten());
    let all: Vec<&pipeline::Rechecked> = ellipsoids.chain(o.neural.iter().filter_map(|r| r.check.as_ref())).collect();
    let leaves: usize = all.iter().map(|c| c.leaves).sum();
    let seconds: f64 = all.iter().map(|c| c.seconds).sum();
    say!(
        "zubov check: all {} certificates written, read back and re-verified ({leaves} leaves, {seconds:.1} s)",
        all.len()
    );
}

/// The final table of `run`: every scenario × method, then the stage times.
fn print_run(o: &pipeline::RunOutput) {
    // The levels column is as wide as its longest entry (a capped set's is longer than 35).
    let w = o.neural.iter().map(|r| r.levels_text().chars().count()).fold(35, usize::max);
    say!("scenario  method      certified  {:<w$} volume of X_v", "levels");
    for (k, e) in o.ellipsoids.iter().enumerate() {
        let levels = format!("c1 = {:.4e}, c2 = {:.4e}", e.c1, e.c2);
        say!("{:<9} {:<11} {:<10} {:<w$} {}", e.scenario, "ellipsoid", "yes", levels, e.volume_fraction_c2);
        for r in &o.neural[2 * k..2 * k + 2] {
            let (certified, volume) =
                if r.certified { ("yes", r.volume_fraction.to_string()) } else { ("no", "—".into()) };
            say!("{:<9} {:<11} {:<10} {:<w$} {}", r.scenario, r.method, certified, r.levels_text(), volume);
        }
    }
    // Why a network set is not certified: its search's last word (report.json has them all).
    for r in o.neural.iter().filter(|r| !r.certified) {
        let last = r.attempts.last().map_or("nothing attempted", String::as_str);
        say!("not certified: {} {}: {last}", r.scenario, r.method);
    }
    let doa = |s: &str| o.report["scenarios"][s]["empirical_doa_fraction"]["value"].as_f64().unwrap_or(f64::NAN);
    say!("empirical DOA: {:.4} of X_v under Scenario 1, {:.4} under Scenario 2", doa("nominal"), doa("robust"));
    print_simulation_checks(o);
    print_rechecks(o);
    let t = &o.report["timings_s"];
    let secs = |k: &str| t[k].as_f64().unwrap_or(0.0);
    say!(
        "times (s): value data {:.1}, training {:.1}, levels {:.1}, verification {:.1}, total {:.1}",
        secs("value_data"),
        secs("training"),
        secs("levels"),
        secs("verification"),
        secs("total")
    );
}

fn simulate(path: &Path, args: &Output) -> Result<(), Failure> {
    let problem = load(Some(path), args.quick)?;
    let dir = out_dir(args, &problem)?;
    let summary = pipeline::simulate(&problem, &dir, args.quick)?;
    print_summary(&summary, &dir);
    Ok(())
}

fn train(path: &Path, mode: pipeline::train::Mode, args: &Output) -> Result<(), Failure> {
    let problem = load(Some(path), args.quick)?;
    let dir = out_dir(args, &problem)?;
    let t = pipeline::train_alone(&problem, mode, &dir, args.quick)?;
    let s = &t.summary;
    say!(
        "{} ({}): {} embedding, L = {}, hidden {:?}",
        s.problem,
        s.mode.name(),
        s.embedding.name(),
        s.inputs,
        s.hidden
    );
    say!(
        "  N_d = {}, N_pi = {}, N_traj = {}; Adam {} epochs + L-BFGS {} iterations ({}), {:.2} ms per pass",
        s.data_points,
        s.collocation_points,
        s.trajectories,
        s.adam_epochs,
        s.lbfgs_iterations,
        s.stopped_by,
        1e3 * s.seconds_per_evaluation
    );
    let monotone = if s.weights[2] > 0.0 { format!(", L_m {:.3e}", s.loss.monotone) } else { String::new() };
    say!(
        "  loss {:.3e} (L_d {:.3e}, L_pi {:.3e}{monotone}); held-out RMSE {:.3e}, max |error| {:.3e} at {} points",
        s.loss.total,
        s.loss.data,
        s.loss.physics,
        s.held_out.rmse,
        s.held_out.max_abs_error,
        s.held_out.points
    );
    if !s.restarts.is_empty() {
        let scores: Vec<String> = s.restarts.iter().map(|r| format!("seed {} {:.4}", r.seed, r.score)).collect();
        say!(
            "  restarts scored (certified volume of X_v under the mode's scenario): {}; kept seed {}",
            scores.join(", "),
            s.seed
        );
    }
    if let Some(r) = &s.refinement {
        let level = |l: Option<f64>| l.map_or("none".to_string(), |l| format!("{l:.4}"));
        let each: Vec<String> =
            r.rounds.iter().map(|k| format!("{}: {} ({:.4})", k.round, level(k.lowest_level), k.reach)).collect();
        say!(
            "  refinement, per round the lowest counterexample (and the sampled reach below it): {}; kept round {}",
            each.join(", "),
            r.kept
        );
    }
    say!(
        "  times: value data {:.2} s, embedding {:.2} s, training {:.2} s, total {:.2} s",
        s.timings_s.value_data,
        s.timings_s.embedding,
        s.timings_s.training,
        s.timings_s.total
    );
    say!("  wrote {}", dir.join(format!("network_{}.json", s.mode.name())).display());
    Ok(())
}

fn ellipsoid(path: &Path, args: &Output) -> Result<(), Failure> {
    let problem = load(Some(path), args.quick)?;
    let dir = out_dir(args, &problem)?;
    let results = pipeline::ellipsoid_stage(&problem, &dir, args.quick)?;
    print_ellipsoids(&results);
    say!("\nwritten to {} (e_c1_*.json, e_c2_*.json, ellipsoid.json)", dir.display());
    Ok(())
}

fn print_ellipsoids(results: &[pipeline::Ellipsoids]) {
    say!("scenario  method     c1            c2            vol E_c1 (X_v)     vol E_c2 (X_v)     t E_c1   t E_c2");
    for e in results {
        say!(
            "{:<9} {:<10} {:<13.6e} {:<13.6e} {:<18} {:<18} {:>6.3}s {:>7.3}s",
            e.scenario,
            e.method,
            e.c1,
            e.c2,
            e.volume_fraction_c1,
            e.volume_fraction_c2,
            e.timings_s.e_c1,
            e.timings_s.e_c2
        );
    }
}

fn print_summary(s: &SimulateSummary, dir: &Path) {
    for warning in s.warnings() {
        eprintln!("warning: {warning}");
    }
    say!("problem           {}", s.problem);
    say!(
        "value data        {} points × {} trajectories × {} steps, mean W = {:.4}",
        s.data_points,
        s.trajectories,
        s.horizon,
        s.mean_value
    );
    let v = &s.value_spread;
    say!(
        "                  W < 1 (every trajectory stays in X) at {:.1} % of them, median W there {:.3}",
        100.0 * v.staying_fraction,
        v.median
    );
    let f = &s.empirical_doa_fraction;
    let fx = &s.empirical_doa_fraction_x_only;
    say!("empirical DOA     {f} of X_v (in X ∩ X_v); {fx} with X alone ({} points)", f.samples);
    say!();
    say!("stage             time (s)");
    let t = &s.timings_s;
    for (name, v) in
        [("value data", t.value_data), ("heat map", t.heat_map), ("empirical DOA", t.empirical_doa), ("total", t.total)]
    {
        say!("{name:<17} {v:>8.2}");
    }
    say!("\nwritten to {}", dir.display());
}

/// The claim the flags ask for, and for the level search of `--decrease LO:max` the LO it
/// starts from (the claim's top is then ∞).
fn claim_of(args: &VerifyArgs) -> Result<(Claim, Option<f64>), String> {
    if args.outside.is_some() != args.nu.is_some() {
        return Err("--outside C2 and --nu CERTIFICATE go together".into());
    }
    if args.decrease.is_some() && !(args.epsilon >= 0.0) {
        return Err("--epsilon must be >= 0".into());
    }
    if args.nu_cap.is_some() && args.outside.is_none() {
        return Err("--nu-cap goes with --outside".into());
    }
    match (&args.decrease, args.inclusion, &args.into, args.outside) {
        (Some(band), None, None, Some(c2)) => outside_claim_of(band, Outside { c2, cap: args.nu_cap }, args.epsilon),
        (_, _, _, Some(_)) => Err("--outside needs --decrease HI or --decrease LO:max".into()),
        (Some(band), None, None, None) => {
            let (lo, hi) = band.split_once(':').ok_or("--decrease takes LO:HI or LO:max")?;
            let lo = decrease_level(lo)?;
            let search_max = hi.trim() == "max";
            let hi = if search_max { f64::INFINITY } else { decrease_level(hi)? };
            if !search_max && !(lo < hi) {
                return Err(format!("--decrease: LO = {lo} must be below HI = {hi}"));
            }
            Ok((Claim::Decrease { function: Function::V, lo, hi, epsilon: args.epsilon }, search_max.then_some(lo)))
        }
        (None, Some(level), Some(into), None) => {
            let (expr, bound, strict) = split_inequality(into)?;
            Ok((Claim::Inclusion { level, into: expr, bound, strict }, None))
        }
        (None, Some(_), None, None) => Err("--inclusion needs --into \"EXPR < C\"".into()),
        _ => Err("give either --decrease LO:HI or --inclusion LEVEL --into \"EXPR < C\"".into()),
    }
}

/// `--decrease HI --outside C2`, or `LO:max` (LO: where the search starts); the claim's
/// `hi` is ∞ for the search.
fn outside_claim_of(band: &str, outside: Outside, epsilon: f64) -> Result<(Claim, Option<f64>), String> {
    let Outside { c2, cap } = outside;
    if !(c2 > 0.0) || !c2.is_finite() {
        return Err(format!("--outside: C2 = {c2} must be a positive number"));
    }
    if let Some(cap) = cap.filter(|&cap| !(cap > c2) || !cap.is_finite()) {
        return Err(format!("--nu-cap: CAP = {cap} must be a number above C2 = {c2}"));
    }
    match band.split_once(':') {
        Some((lo, hi)) if hi.trim() == "max" => {
            Ok((Claim::DecreaseOutside { c2, hi: f64::INFINITY, epsilon, cap }, Some(decrease_level(lo)?)))
        }
        Some(_) => Err("with --outside, --decrease takes HI or LO:max (the claim has no lower level)".into()),
        None => Ok((Claim::DecreaseOutside { c2, hi: decrease_level(band)?, epsilon, cap }, None)),
    }
}

/// A level of --decrease.
fn decrease_level(text: &str) -> Result<f64, String> {
    text.trim().parse().map_err(|_| format!("--decrease: `{text}` is not a number"))
}

/// The ν of the certificate `path` (--nu), and the largest level up to which it proves ν's
/// decrease (its E_c2), if it proves one.
fn nu_of(path: &Path) -> Result<(Nu, Option<f64>), String> {
    let cert = Certificate::load(path)?;
    let proved = cert
        .claims
        .iter()
        .filter_map(|c| match c.claim {
            Claim::Decrease { function: Function::Nu, hi, .. } => Some(hi),
            _ => None,
        })
        .reduce(f64::max);
    let nu = cert.subject.nu.ok_or_else(|| format!("{}: the certificate has no nu", path.display()))?;
    Ok((nu, proved))
}

/// A C2 of --outside above the E_c2 that --nu's certificate proves: the condition may still
/// be proved, but {V ≤ HI} ∪ {ν < C2} is then no ROA by that certificate.
fn warn_beyond_e_c2(c2: Option<f64>, proved: Option<f64>, path: &Path) {
    let Some(c2) = c2 else { return };
    match proved {
        Some(level) if c2 <= level => {}
        Some(level) => eprintln!(
            "warning: --outside {c2} lies above the level {level} up to which {} proves nu's decrease (its E_c2): \
             the set this claim adds E_c2 to is no ROA by that certificate",
            path.display()
        ),
        None => eprintln!("warning: {} proves no decrease of nu: --outside's E_c2 is not established", path.display()),
    }
}

fn split_inequality(text: &str) -> Result<(String, f64, bool), String> {
    let (at, len, strict) = match (text.rfind("<="), text.rfind('<')) {
        (Some(i), _) => (i, 2, false),
        (None, Some(i)) => (i, 1, true),
        _ => return Err(format!("--into: expected \"EXPR < C\", got \"{text}\"")),
    };
    let c = text[at + len..].trim();
    let bound: f64 = c.parse().map_err(|_| format!("--into: `{c}` is not a number"))?;
    Ok((text[..at].trim().to_string(), bound, strict))
}

fn verify(args: &VerifyArgs) -> Result<(), Failure> {
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("certificate.json"));
    if out.exists() && !args.force {
        return Err(Failure::Input(format!(
            "{} exists: give --force to replace it, or --out another file",
            out.display()
        )));
    }
    let problem = Problem::from_file_for_conditions(&args.problem).map_err(|e| e.to_string())?;
    if let Some(w) = &problem.equilibrium_warning {
        eprintln!("note: {w} (the conditions checked here do not rely on it)");
    }
    let network = Mlp::from_file(&args.network)?;
    if network.inputs() != problem.n() {
        return Err(Failure::Input(format!(
            "the network takes {} inputs but the problem has {} states",
            network.inputs(),
            problem.n()
        )));
    }
    let view = ProblemView::of(&problem);
    let (claim, search_from) = claim_of(args)?;
    if args.nu_weight.is_some() && args.nu.is_none() {
        return Err(Failure::Input("--nu-weight needs --nu CERTIFICATE (V = network + λ·nu)".into()));
    }
    let nu = match args.nu.as_deref() {
        Some(path) => {
            let (nu, proved) = nu_of(path)?;
            warn_beyond_e_c2(args.outside, proved, path);
            Some(nu)
        }
        None => None,
    };
    let subject = Subject { network: Some(network), nu, nu_weight: args.nu_weight };
    if let (Some(boxes), Some(free)) = (args.max_boxes, zubov::system::available_memory()) {
        let bytes = boxes.saturating_mul(zubov::verify::search::bytes_per_box(view.domain().len()));
        if bytes > free {
            return Err(Failure::Input(format!(
                "--max-boxes {boxes} needs about {} of memory for the search tree, more than the {} available",
                zubov::system::describe_bytes(bytes),
                zubov::system::describe_bytes(free)
            )));
        }
    }
    let limits = Limits {
        max_boxes: args.max_boxes.unwrap_or(Limits::default().max_boxes),
        time: Duration::from_secs_f64(args.time_limit.max(0.0)),
        samples: args.samples,
        ..Limits::default()
    };
    let verified = if let Some(lo) = search_from {
        largest_band(&view, &subject, &claim, lo, args.enclosure, &limits)?
    } else {
        say!("claim     {}", claim.describe());
        say_weighted_value(&subject);
        let v = verify_claim(&view, &subject, &claim, args.enclosure, &limits)?;
        print_verified(&v);
        v
    };
    finish(verified, out)
}

/// `--decrease LO:max` (with or without --outside): the sampled candidate, then bisection to
/// the largest proved level of `claim`'s kind.
fn largest_band(
    view: &ProblemView,
    subject: &Subject,
    claim: &Claim,
    lo: f64,
    mode: Enclosure,
    limits: &Limits,
) -> Result<Verified, String> {
    let (outside, epsilon) = match *claim {
        Claim::Decrease { epsilon, .. } => (None, epsilon),
        Claim::DecreaseOutside { c2, epsilon, cap, .. } => (Some(Outside { c2, cap }), epsilon),
        _ => unreachable!("a level search is only for --decrease"),
    };
    let mut each = |hi: f64, _: &zubov::verify::Condition, outcome: &Outcome| {
        say!("  hi = {hi:<22} {:<8} {}", outcome.verdict(), stats_line(outcome));
    };
    let band = Band { view, subject, function: Function::V, lo, outside, epsilon, tolerance: 1e-3, cap: f64::INFINITY };
    let band = largest_decrease(&band, mode, limits, &mut each)?;
    let violated =
        if band.candidate_violated { " (violated at a sampled point: the search starts below it)" } else { "" };
    say!("candidate top level from sampling: {}{violated}", band.candidate);
    let best = band.best.map_or("none".into(), |b| b.to_string());
    say!("{} attempts; largest verified HI: {best}", band.attempts.len());
    band.proved.ok_or_else(|| "no level verified".to_string())
}

fn stats_line(o: &Outcome) -> String {
    let s = o.stats();
    format!("{:.3} s, {} boxes ({:.0} boxes/s), depth {}", s.seconds, s.boxes, s.boxes_per_second(), s.depth)
}

fn print_verified(v: &Verified) {
    for (cond, outcome) in &v.outcomes {
        say!("condition {}: {} ({})", cond.spec.name, outcome.verdict(), stats_line(outcome));
        match outcome {
            Outcome::Refuted { point, .. } => {
                say!("counterexample:");
                for (name, x) in cond.spec.variables.iter().zip(point) {
                    say!("  {name} = {x:?}");
                }
                let values = cond.values_at(point);
                for (j, (atom, value)) in cond.atoms().iter().zip(values).enumerate() {
                    let np = cond.n_premise();
                    let role = if j < np {
                        "premise"
                    } else if j < np + cond.alternatives().len() {
                        "conclusion"
                    } else {
                        "or"
                    };
                    let ok = if cond.atom_holds(j, value) { "holds" } else { "FAILS" };
                    say!("  {role:<10} {ok:<5} value {value:e}: {}", shorten(&atom.describe_own()));
                }
            }
            Outcome::Unknown { reason, open, .. } => {
                say!("  {reason}");
                if let Some(open) = open {
                    say!("  {}", open.describe(cond));
                }
            }
            Outcome::Proved { .. } => {}
        }
    }
}

fn shorten(s: &str) -> String {
    if s.chars().count() > 160 {
        format!("{}…", s.chars().take(160).collect::<String>())
    } else {
        s.to_string()
    }
}

fn finish(v: Verified, out: PathBuf) -> Result<(), Failure> {
    say!("verdict   {}", v.verdict());
    match (v.verdict(), v.certificate) {
        (Verdict::Proved, Some(cert)) => {
            cert.save(&out)?;
            say!("certificate written to {} (re-check: zubov check {})", out.display(), out.display());
            Ok(())
        }
        (Verdict::Refuted, _) => Err(Failure::Verdict(1)),
        _ => Err(Failure::Verdict(3)),
    }
}

/// What `V` names where a subject weighs ν in (`Subject::nu_weight`).
fn say_weighted_value(subject: &Subject) {
    if let Some(lambda) = subject.nu_weight {
        say!("where     V = network + {lambda}*nu");
    }
}

fn check_file(path: &Path, problem: Option<&Path>) -> Result<(), Failure> {
    let cert = Certificate::load(path)?;
    for line in cert.problem.describe() {
        say!("{line}");
    }
    if let Some(file) = problem {
        let problem = Problem::from_file_for_conditions(file).map_err(|e| e.to_string())?;
        match scenario_of(&cert, &problem) {
            Ok(_) if problem.w_is_point() => say!("the problem of {}", file.display()),
            Ok(scenario) => say!("the problem of {} ({scenario} scenario)", file.display()),
            Err(e) => {
                say!("NOT valid for {}: {e}", file.display());
                return Err(Failure::Verdict(1));
            }
        }
    }
    for c in &cert.claims {
        say!("claim     {}", c.claim.describe());
    }
    say_weighted_value(&cert.subject);
    match check(&cert) {
        Ok(r) => {
            say!("valid: {} leaves re-verified in {:.3} s", r.leaves, r.seconds);
            if r.unhinted > 0 {
                say!("  {} of them closed only by all the rules, not by the enclosures their hint names", r.unhinted);
            }
            for e in &r.established {
                say!("  proved:  {e}");
            }
            for a in &r.assumptions {
                say!("  assumed: {a}");
            }
            Ok(())
        }
        Err(e) => {
            say!("NOT valid: {e}");
            Err(Failure::Verdict(1))
        }
    }
}

fn export_smt2(path: &Path, out: Option<PathBuf>) -> Result<(), Failure> {
    let cert = Certificate::load(path)?;
    let dir = out.unwrap_or_else(|| path.parent().map(Path::to_path_buf).unwrap_or_default());
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("certificate");
    // Numbered: a certificate may hold two conditions of one name (E_c2's decrease and the
    // network's), and each gets a file of its own.
    for (k, (name, text)) in smt2::export(&cert)?.into_iter().enumerate() {
        let file = dir.join(format!("{stem}.{}.{name}.smt2", k + 1));
        std::fs::write(&file, text).map_err(|e| format!("cannot write {}: {e}", file.display()))?;
        say!("{}", file.display());
    }
    Ok(())
}
