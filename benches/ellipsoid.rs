//! E_c1 (the Appendix theorem) and E_c2 (verified (dVP) with bisection on c2) for the
//! two-machine, rigid-rod and rational examples, Scenario 1 and 2: c1, c2, volume fractions
//! and times. `cargo bench --bench ellipsoid`; medians of `ZUBOV_BENCH_RUNS` (default 5).

use std::path::Path;
use zubov::pipeline::ellipsoids;
use zubov::problem::Problem;
use zubov::verify::Limits;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let runs: usize = std::env::var("ZUBOV_BENCH_RUNS").ok().and_then(|s| s.parse().ok()).unwrap_or(5);
    println!(
        "example      scenario  c1            c2            vol E_c1         vol E_c2         t E_c1 (s)  t E_c2 (s)"
    );
    for name in ["two_machine", "rigid_rod", "rational"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("examples/{name}.toml"));
        let problem = Problem::from_file(&path).expect("example");
        for (scenario, p) in [("nominal", problem.nominal()), ("robust", problem.clone())] {
            let mut t1 = Vec::new();
            let mut t2 = Vec::new();
            let mut last = None;
            for _ in 0..runs {
                let e = ellipsoids(&p, scenario, &Limits::default(), 1_000_000).expect("ellipsoids");
                t1.push(e.timings_s.e_c1);
                t2.push(e.timings_s.e_c2);
                last = Some(e);
            }
            let e = last.expect("one run");
            let f = |x: &zubov::sim::Fraction| format!("{:.4} ± {:.4}", x.value, x.plus_minus);
            println!(
                "{name:<12} {scenario:<9} {:<13.6e} {:<13.6e} {:<16} {:<16} {:>10.3} {:>11.3}",
                e.c1,
                e.c2,
                f(&e.volume_fraction_c1),
                f(&e.volume_fraction_c2),
                median(t1),
                median(t2)
            );
        }
    }
}
