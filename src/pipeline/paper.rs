//! `zubov paper`: the paper's four examples end to end, Table I with our figures beside the
//! seed's, and Figs. 1–4 (the ROA plots of each example under both scenarios).

use super::train::Mode;
use super::{run, RunOutput};
use crate::problem::{Problem, SEED_EXAMPLES};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The paper's Table I, per example: (NN_nom, NN_prop) rows as printed — loss, t_ev, t_t,
/// t_e (unperturbed/perturbed), t_v (GPU; NA = verification failed). The rational example
/// has no NN_nom row.
type SeedRow = [&'static str; 5];
const SEED_TABLE: [(&str, Option<SeedRow>, SeedRow); 4] = [
    (
        "two_machine",
        Some(["9e-6", "1.9", "227.0", "0.6/6.2", "16.0/NA"]),
        ["4.0e-6", "278.0", "218.7", "0.6/6.1", "17.2/19.5"],
    ),
    (
        "polynomial",
        Some(["4.3e-5", "0.5", "215.0", "0.6/6.5", "22.9/22.9"]),
        ["7.8e-5", "245.4", "211.0", "0.6/7.8", "15.7/38.6"],
    ),
    (
        "rigid_rod",
        Some(["1.4e-4", "0.9", "656.8", "66.5/399.0", "26.3/NA"]),
        ["1.0e-4", "683.7", "622.2", "65.5/385.5", "23.4/43.0"],
    ),
    ("rational", None, ["2.0e-6", "1369.0", "613.3", "7.4", "42.3"]),
];

/// Run every example into `out/<name>/`; write `table1.md`, `table1.json` and the figures
/// `fig<k>_<name>_<scenario>.png` and `.svg` into `out`.
pub fn paper(out: &Path, quick: bool, force: bool) -> Result<Vec<RunOutput>, String> {
    let start = Instant::now();
    let mut outputs = Vec::new();
    for (k, (file, text)) in SEED_EXAMPLES.iter().enumerate() {
        let problem = Problem::from_str(text, file).map_err(|e| e.to_string())?;
        let problem = if quick { problem.quick() } else { problem };
        eprintln!("zubov paper: {} ({}/{})", problem.name, k + 1, SEED_EXAMPLES.len());
        let dir = out.join(&problem.name);
        if !force {
            super::claim_folder(&dir, &problem.name)?;
        }
        let o = run(&problem, &dir, quick)?;
        for (scenario, format) in ["nominal", "robust"].into_iter().flat_map(|s| [(s, "png"), (s, "svg")]) {
            let from = dir.join(format!("roa_{scenario}.{format}"));
            let to = out.join(format!("fig{}_{}_{scenario}.{format}", k + 1, problem.name));
            std::fs::copy(&from, &to).map_err(|e| format!("cannot copy {}: {e}", from.display()))?;
        }
        outputs.push(o);
    }
    let total = start.elapsed().as_secs_f64();
    super::write_text(out, "table1.md", &table_markdown(&outputs, total))?;
    let reports: Vec<&serde_json::Value> = outputs.iter().map(|o| &o.report).collect();
    super::write_json(out, "table1.json", &serde_json::json!({ "examples": reports, "total_s": total }))?;
    Ok(outputs)
}

fn table_markdown(outputs: &[RunOutput], total: f64) -> String {
    let mut md = String::from("# Table I — ours beside the paper's\n\n");
    md.push_str(&format!(
        "Ours: {} threads, certified by zubov's interval branch-and-bound on the CPU. Paper: MATLAB on a laptop, α,β-CROWN on an H100. t_e and t_v are unperturbed/perturbed (Scenario 1/2); volumes are fractions of X_v.\n\n",
        rayon::current_num_threads()
    ));
    md.push_str("| example | network | N_s | N_d/N_pi | N_traj | loss | t_ev (s) | t_t (s) | t_e (s) | t_v (s) | certified S1/S2 | volume S1/S2 | paper: loss, t_ev, t_t, t_e, t_v |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for o in outputs {
        for mode in [Mode::Nominal, Mode::Robust] {
            md.push_str(&table_row(o, mode));
        }
    }
    md.push_str(
        "\n| example | E_c2 S1/S2 | nominal NN S1/S2 | robust NN S1/S2 | empirical DOA S1/S2 | robust NN / DOA (S2) |\n|---|---|---|---|---|---|\n",
    );
    for o in outputs {
        md.push_str(&volumes_row(&o.report));
    }
    let _ = writeln!(md, "\nTotal: {total:.0} s.\n");
    for (k, o) in outputs.iter().enumerate() {
        let name = o.report["problem"].as_str().unwrap_or("");
        let _ = writeln!(
            md,
            "Fig. {}: {name}\n\n![S1](fig{}_{name}_nominal.png) ![S2](fig{}_{name}_robust.png)\n",
            k + 1,
            k + 1,
            k + 1
        );
    }
    md
}

/// A set's volume fraction where it is certified.
fn certified_volume(set: &serde_json::Value) -> Option<f64> {
    set["volume_fraction"]["value"].as_f64().filter(|_| set["certified"].as_bool() == Some(true))
}

fn volume_text(set: &serde_json::Value) -> String {
    certified_volume(set).map_or("—".into(), |v| format!("{v:.3}"))
}

/// Table I's row of one example's network: our sizes and times beside the paper's.
fn table_row(o: &RunOutput, mode: Mode) -> String {
    let r = &o.report;
    let name = r["problem"].as_str().unwrap_or("");
    // `trainings` holds the nominal network's summary, then the robust one's.
    let k = match mode {
        Mode::Nominal => 0,
        Mode::Robust => 1,
    };
    let (t, method, e) = (&o.trainings[k], mode.method(), &o.ellipsoids);
    let set = |scenario: &str| &r["scenarios"][scenario][method];
    let secs = |scenario: &str, key: &str| set(scenario)["timings_s"][key].as_f64().unwrap_or(0.0);
    let certified = |s: &str| if set(s)["certified"].as_bool() == Some(true) { "yes" } else { "no" };
    let seed = SEED_TABLE.iter().find(|(n, _, _)| *n == name);
    let seed_row = seed.and_then(|(_, nom, prop)| match mode {
        Mode::Nominal => *nom,
        Mode::Robust => Some(*prop),
    });
    format!(
        "| {name} | NN_{} | {} | {}/{} | {} | {:.1e} | {:.1} | {:.1} | {:.1}/{:.1} | {:.1}/{:.1} | {}/{} | {}/{} | {} |\n",
        match mode {
            Mode::Nominal => "nom",
            Mode::Robust => "prop",
        },
        o.simulation.horizon,
        t.data_points,
        t.collocation_points,
        t.trajectories,
        t.loss.total,
        t.timings_s.value_data,
        t.timings_s.training,
        e[0].timings_s.e_c2 + secs("nominal", "levels"),
        e[1].timings_s.e_c2 + secs("robust", "levels"),
        secs("nominal", "verification"),
        secs("robust", "verification"),
        certified("nominal"),
        certified("robust"),
        volume_text(set("nominal")),
        volume_text(set("robust")),
        seed_row.map_or("—".to_string(), |s| s.join(", ")),
    )
}

/// One example's certified volumes beside its empirical DOA, under both scenarios.
fn volumes_row(r: &serde_json::Value) -> String {
    let v = |s: &str, m: &str| volume_text(&r["scenarios"][s][m]);
    let doa = |s: &str| r["scenarios"][s]["empirical_doa_fraction"]["value"].as_f64().unwrap_or(f64::NAN);
    let ratio = certified_volume(&r["scenarios"]["robust"]["robust_nn"])
        .map_or("—".into(), |v| format!("{:.0} %", 100.0 * v / doa("robust")));
    format!(
        "| {} | {}/{} | {}/{} | {}/{} | {:.3}/{:.3} | {ratio} |\n",
        r["problem"].as_str().unwrap_or(""),
        v("nominal", "ellipsoid"),
        v("robust", "ellipsoid"),
        v("nominal", "nominal_nn"),
        v("robust", "nominal_nn"),
        v("nominal", "robust_nn"),
        v("robust", "robust_nn"),
        doa("nominal"),
        doa("robust"),
    )
}
