//! The `zubov` command line (thin: parsing and printing; the work is in the library).

use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use zubov::pipeline::{self, SimulateSummary};
use zubov::problem::Problem;

#[derive(Parser)]
#[command(
    name = "zubov",
    version,
    about = "Certified safe robust regions of attraction"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// The whole pipeline (so far: value data and empirical DOA); with no file, the embedded
    /// two-machine example.
    Run {
        problem: Option<PathBuf>,
        /// Output folder (default: out/<name>/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Reduced sizes for a fast smoke run.
        #[arg(long)]
        quick: bool,
    },
    /// Value data W̃_Ns (value_data.csv), a heat map (2-D) and the empirical DOA fraction.
    Simulate {
        problem: PathBuf,
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        quick: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => run(None, None, false),
        Some(Command::Run {
            problem,
            out,
            quick,
        }) => run(problem.as_deref(), out, quick),
        Some(Command::Simulate {
            problem,
            out,
            quick,
        }) => simulate(&problem, out, quick),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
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

fn out_dir(out: Option<PathBuf>, problem: &Problem) -> PathBuf {
    out.unwrap_or_else(|| Path::new("out").join(&problem.name))
}

fn run(path: Option<&Path>, out: Option<PathBuf>, quick: bool) -> Result<(), String> {
    let problem = load(path, quick)?;
    eprintln!("zubov run: {} — {}", problem.name, problem.description);
    eprintln!(
        "stages built so far: value data, empirical DOA (training and verification come next)"
    );
    let dir = out_dir(out, &problem);
    let summary = pipeline::simulate(&problem, &dir, quick)?;
    print_summary(&summary, &dir);
    Ok(())
}

fn simulate(path: &Path, out: Option<PathBuf>, quick: bool) -> Result<(), String> {
    let problem = load(Some(path), quick)?;
    let dir = out_dir(out, &problem);
    let summary = pipeline::simulate(&problem, &dir, quick)?;
    print_summary(&summary, &dir);
    Ok(())
}

fn print_summary(s: &SimulateSummary, dir: &Path) {
    println!("problem           {}", s.problem);
    println!(
        "value data        {} points × {} trajectories × {} steps, mean W = {:.4}",
        s.data_points, s.trajectories, s.horizon, s.mean_value
    );
    let f = &s.empirical_doa_fraction;
    let fx = &s.empirical_doa_fraction_x_only;
    println!("empirical DOA     {:.4} ± {:.4} of X_v (in X ∩ X_v); {:.4} ± {:.4} with X alone ({} points)", f.value, f.plus_minus, fx.value, fx.plus_minus, f.samples);
    println!();
    println!("stage             time (s)");
    let t = &s.timings_s;
    for (name, v) in [
        ("value data", t.value_data),
        ("heat map", t.heat_map),
        ("empirical DOA", t.empirical_doa),
        ("total", t.total),
    ] {
        println!("{name:<17} {v:>8.2}");
    }
    println!("\nwritten to {}", dir.display());
}
