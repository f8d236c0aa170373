//! Run the whole pipeline through the library, as `zubov run` does, and read its results:
//! the problem file given (default `examples/van_der_pol.toml`), at `--quick` sizes, into a
//! temporary folder; then each scenario's certified sets and the certificates that prove them.
//!
//! `cargo run --release --example run_pipeline [PROBLEM.toml]`

use std::path::PathBuf;
use zubov::problem::Problem;

fn main() -> Result<(), String> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let path = std::env::args().nth(1).map_or_else(|| root.join("examples/van_der_pol.toml"), PathBuf::from);
    let problem = Problem::from_file(&path).map_err(|e| e.to_string())?.quick();
    let out = std::env::temp_dir().join(format!("zubov-example-{}", std::process::id()));
    let run = zubov::pipeline::run(&problem, &out, true)?;
    println!("{}: {:.1} s, results in {}", problem.name, run.total_seconds, out.display());
    for e in &run.ellipsoids {
        println!("{:<8} E_c2 = {{nu <= {:.4e}}}: {:.4} of X_v", e.scenario, e.c2, e.volume_fraction_c2.value);
    }
    for roa in &run.neural {
        let set = roa.set_text(run.ellipsoids.iter().find(|e| e.scenario == roa.scenario).map_or(0.0, |e| e.c2));
        match set {
            Some(set) => println!("{:<8} {}: {set}, {:.4} of X_v", roa.scenario, roa.method, roa.volume_fraction.value),
            None => println!("{:<8} {}: not certified", roa.scenario, roa.method),
        }
    }
    for (scenario, sets) in run.report["scenarios"].as_object().into_iter().flatten() {
        let certificates = ["ellipsoid", "nominal_nn", "robust_nn"].map(|m| sets[m]["certificate"].as_str());
        println!(
            "{scenario:<8} certificates: {}",
            certificates.iter().flatten().cloned().collect::<Vec<_>>().join(", ")
        );
    }
    Ok(())
}
