//! The whole pipeline at `--quick` sizes (issue: end to end): the report has every field of
//! the output files of docs/output.md, every certificate it names passes `zubov check` and proves what it says, and a
//! tampered certificate does not.

use serde_json::Value;
use std::path::Path;
use zubov::pipeline::{run, save_checked, simulation_check, SIMULATED_POINTS};
use zubov::problem::Problem;
use zubov::sim::halton_points;
use zubov::verify::certificate::{check, Certificate};
use zubov::verify::claims::{decrease_outside, Claim};

fn fraction_ok(v: &Value) -> bool {
    let (x, pm) = (v["value"].as_f64(), v["plus_minus"].as_f64());
    matches!((x, pm), (Some(x), Some(pm)) if (0.0..=1.0).contains(&x) && (0.0..0.05).contains(&pm))
}

fn run_example(name: &str) -> (Value, std::path::PathBuf) {
    run_example_with(name, "")
}

/// The example with `extra` appended to its file (sections it does not have).
fn run_example_with(name: &str, extra: &str) -> (Value, std::path::PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("examples/{name}.toml"));
    let text = std::fs::read_to_string(&path).unwrap() + extra;
    let problem = Problem::from_str(&text, &path.display().to_string()).unwrap().quick();
    // One directory per file text: tests of the same example run side by side.
    let tag = if extra.is_empty() {
        name.to_string()
    } else {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        extra.hash(&mut h);
        format!("{name}-extra-{:x}", h.finish())
    };
    let dir = std::env::temp_dir().join(format!("zubov-pipeline-{tag}-{}", std::process::id()));
    let out = run(&problem, &dir, true).unwrap();
    let text = std::fs::read_to_string(dir.join("report.json")).unwrap();
    let report: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(report, out.report);
    (report, dir)
}

/// The report's network sets: both networks under both scenarios.
fn network_sets(report: &Value) -> impl Iterator<Item = &Value> {
    ["nominal", "robust"].into_iter().flat_map(move |s| ["nominal_nn", "robust_nn"].map(|m| &report["scenarios"][s][m]))
}

/// Every method of every scenario: the fields, and a certificate that checks for each set
/// reported certified. Returns how many neural sets were certified.
fn assert_report_and_certificates(report: &Value, dir: &Path) -> usize {
    let mut neural = 0;
    for scenario in ["nominal", "robust"] {
        for method in ["ellipsoid", "nominal_nn", "robust_nn"] {
            let m = &report["scenarios"][scenario][method];
            if method == "ellipsoid" {
                // c2 reaches the band's sampled top at most.
                assert!(m["c2"].as_f64() <= m["c2_sampled"].as_f64(), "{scenario}: {m}");
                assert!(m["c2_sampled_violated"].is_boolean(), "{scenario}: {m}");
            } else {
                assert!(m["candidates"]["samples"].as_u64().is_some_and(|n| n > 0), "{scenario}/{method}: {m}");
                assert_eq!(m["set"].is_string(), m["certified"] == true, "{scenario}/{method}: {m}");
            }
            let certified = m["certified"].as_bool().unwrap_or_else(|| panic!("{scenario}/{method}: {m}"));
            if !certified {
                assert!(m["certificate"].is_null(), "{scenario}/{method}: a certificate without a set");
                continue;
            }
            assert!(fraction_ok(&m["volume_fraction"]), "{scenario}/{method}: {m}");
            // Simulation tries to refute each certified set: none of its points may escape.
            let sim = &m["simulation"];
            assert!(sim["points"].as_u64().is_some_and(|n| n > 0), "{scenario}/{method}: {sim}");
            assert_eq!(sim["failures"], 0, "{scenario}/{method}: {sim}");
            // Under the lemma outside E_c2 there is no ω1: the band's bisection starts at ω̄1.
            let outside = m["lemma"] == "outside";
            let (lo, hi) = match method {
                "ellipsoid" => (m["c1"].as_f64().unwrap(), m["c2"].as_f64().unwrap()),
                _ if outside => (m["candidates"]["omega1_bar"].as_f64().unwrap(), m["omega2"].as_f64().unwrap()),
                _ => (m["omega1"].as_f64().unwrap(), m["omega2"].as_f64().unwrap()),
            };
            assert!((outside || lo > 0.0) && lo <= hi, "{scenario}/{method}: {lo} {hi}");
            let cert = Certificate::load(&dir.join(m["certificate"].as_str().unwrap())).unwrap();
            let checked = check(&cert).unwrap_or_else(|e| panic!("{scenario}/{method}: {e}"));
            // The run re-checked the very file it names, leaf for leaf.
            assert_eq!(m["check"]["file"], m["certificate"], "{scenario}/{method}");
            assert_eq!(m["check"]["leaves"].as_u64(), Some(checked.leaves as u64), "{scenario}/{method}");
            // Every leaf, bisections' reused ones included, closes by what its hint names.
            assert_eq!(checked.unhinted, 0, "{scenario}/{method}");
            let proves = |s: &str| checked.established.iter().any(|e| e.contains(s));
            assert!(proves("E_c2 = {x in X_v : nu(x) <= "), "{scenario}/{method}: {:?}", checked.established);
            if method != "ellipsoid" {
                neural += 1;
                // Within its cap on ν where it has one (the decrease outside E_c2).
                let within = m["nu_cap"].as_f64().map_or(String::new(), |cap| format!(", nu(x) <= {cap}"));
                assert!(proves(&format!("W = {{x in X_v : V(x) <= {hi}{within}}}")), "{:?}", checked.established);
                assert_eq!(proves("∪ {x in X_v : nu(x) <= "), outside, "{:?}", checked.established);
                if outside {
                    // W_ω2 ∪ E_c2 holds E_c2 (the same Halton points measure both).
                    let e_c2 = &report["scenarios"][scenario]["ellipsoid"]["volume_fraction"]["value"];
                    assert!(m["volume_fraction"]["value"].as_f64() >= e_c2.as_f64(), "{scenario}/{method}: {m}");
                }
                tampered_fails(&cert, lo, hi, dir);
            }
        }
    }
    // The sizes the run used: `--quick`'s (the tests run quick), and report.md says so.
    let sizes = &report["sizes"];
    assert_eq!(sizes["quick"], true, "{sizes}");
    assert_eq!(sizes["levels"]["samples"], 50_000, "{sizes}");
    assert!(sizes["value_data"]["points"].as_u64().is_some_and(|n| n > 0), "{sizes}");
    for key in ["trajectories", "horizon"] {
        assert!(sizes["value_data"][key].as_u64().is_some_and(|n| n > 0), "{sizes}");
    }
    let times = &report["timings_s"];
    for key in ["value_data", "training", "levels", "verification", "total"] {
        assert!(times[key].as_f64().is_some_and(|t| t >= 0.0), "timings_s.{key}");
    }
    // The two networks train at once: the stage's wall time holds each network's training,
    // and the value data are each network's, the simulate stage's counted once.
    let per_network = |key: &str| -> Vec<f64> {
        report["training"].as_array().unwrap().iter().map(|t| t["timings_s"][key].as_f64().unwrap()).collect()
    };
    let stage = times["training"].as_f64().unwrap();
    assert!(per_network("training").iter().all(|&t| t <= stage), "{times}");
    assert!(stage <= times["total"].as_f64().unwrap(), "{times}");
    assert_eq!(times["value_data"].as_f64().unwrap(), per_network("value_data").iter().sum::<f64>());
    assert!(fraction_ok(&report["empirical_doa_fraction"]));
    // The paper's examples spread their value data well (docs/problem-file.md, The scale of alpha).
    let spread = &report["value_spread"];
    let median = spread["median"].as_f64().unwrap();
    assert!(spread["staying"].as_u64().unwrap() > 0 && (0.1..=0.9).contains(&median), "{spread}");
    // Both networks trained with the α the value data used: the file's, whose values the pilot
    // found well spread.
    assert_eq!(report["alpha_scaling"]["factor"], 1.0, "{}", report["alpha_scaling"]);
    for t in report["training"].as_array().unwrap() {
        assert_eq!(t["alpha"], report["alpha"], "{}", t["mode"]);
    }
    for file in ["report.md", "roa_nominal.png", "roa_robust.svg", "network_robust.json", "omega_nominal.json"] {
        assert!(dir.join(file).exists(), "{file}");
    }
    svg_text_is_escaped(&std::fs::read_to_string(dir.join("roa_robust.svg")).unwrap());
    // report.md lists every set's attempts, as report.json does.
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let said = format!("Sizes (--quick): value data at {} points × ", sizes["value_data"]["points"]);
    assert!(md.contains(&said) && md.contains(&format!("alpha = {}", report["alpha"])), "{md}");
    // report.md says what each certificate proves and how to re-check it.
    let certificates = md.split("## Certificates").nth(1).expect("a certificates section");
    assert!(certificates.contains("`zubov check FILE`"), "{certificates}");
    for scenario in ["nominal", "robust"] {
        let s = &report["scenarios"][scenario];
        let files = [&s["ellipsoid"], &s["nominal_nn"], &s["robust_nn"]].map(|m| m["certificate"].as_str());
        for file in files.into_iter().flatten() {
            assert!(certificates.contains(&format!("| {file} | {scenario} | ")), "{file} in {certificates}");
        }
    }
    let log = md.split("## Level search").nth(1).expect("a level search section");
    for scenario in ["nominal", "robust"] {
        for method in ["nominal_nn", "robust_nn"] {
            let m = &report["scenarios"][scenario][method];
            let verdict = if m["certified"].as_bool().unwrap() { "certified" } else { "not certified" };
            let heading = format!("\n{scenario} {method} ({verdict}):\n");
            let section = log.split(&heading).nth(1).unwrap_or_else(|| panic!("{heading} in {log}"));
            let last = m["attempts"].as_array().unwrap().last().unwrap().as_str().unwrap();
            assert!(section.contains(&format!("- {last}\n")), "{last} under {heading}");
        }
    }
    neural
}

/// Every `<` of the SVG opens a tag: the legend's "g(x) < 1" must be written `&lt;`.
fn svg_text_is_escaped(svg: &str) {
    for (i, _) in svg.match_indices('<') {
        let next = svg[i + 1..].chars().next();
        assert!(next.is_some_and(|c| c.is_ascii_alphabetic() || c == '/'), "bare < at {i}: {}", &svg[i..i + 20]);
    }
}

/// V' = ω1 + ω2 − V maps the band [ω1, ω2] onto itself and turns every proved decrease into
/// an increase: the stored proof must fail. (Outside E_c2, ω1 is ω̄1: V' ≤ ω2 where V ≥ ω̄1,
/// which holds somewhere outside E_c2.)
/// The run's own writer refuses it too (a run that produced it would stop).
fn tampered_fails(cert: &Certificate, omega1: f64, omega2: f64, dir: &Path) {
    if cert.subject.nu_weight.is_some() {
        // The flip maps ω_nn's band onto itself, not V = ω_nn + λν's, and its claim may then
        // hold vacuously; tests/verifier.rs rejects a weighted certificate with λ changed.
        return;
    }
    let mut bad = cert.clone();
    let last = bad.subject.network.as_mut().unwrap().layers.last_mut().unwrap();
    last.weight[0].iter_mut().for_each(|w| *w = -*w);
    last.bias[0] = omega1 + omega2 - last.bias[0];
    assert!(check(&bad).is_err(), "a tampered network still checks");
    let written = save_checked(&bad, &dir.join("tampered.json")).expect_err("a tampered certificate saved as checked");
    assert!(written.contains("rejects the certificate this run just wrote"), "{written}");
}

#[test]
fn two_machine_end_to_end() {
    let (report, dir) = run_example("two_machine");
    let neural = assert_report_and_certificates(&report, &dir);
    // Scenario 1: the nominal network certifies (paper §VII: its home ground).
    assert_eq!(report["scenarios"]["nominal"]["nominal_nn"]["certified"], true);
    assert!(neural >= 1);
    // The file's two robust restarts (kept at --quick) are both reported, and the kept one
    // is the better scored; the nominal network trains once. The score is the certified
    // volume under the mode's own scenario: the kept network's is the report's (the same
    // 10⁵ volume points).
    let trainings = report["training"].as_array().unwrap();
    let mode = |m: &str| trainings.iter().find(|t| t["mode"] == m).unwrap_or_else(|| panic!("{m}: {trainings:?}"));
    assert_eq!(mode("nominal")["restarts"].as_array().map_or(0, Vec::len), 0, "{trainings:?}");
    let robust = mode("robust");
    let runs = robust["restarts"].as_array().unwrap_or_else(|| panic!("{robust}"));
    assert_eq!(runs.iter().map(|r| r["seed"].as_u64().unwrap()).collect::<Vec<_>>(), [1, 2]);
    let score = |r: &Value| r["score"].as_f64().unwrap();
    // The first of the best (min_by keeps the first of equals; max_by the last).
    let best = runs.iter().min_by(|a, b| score(b).total_cmp(&score(a))).unwrap();
    assert_eq!(robust["seed"], best["seed"], "{robust}");
    assert_eq!(best["score"], report["scenarios"]["robust"]["robust_nn"]["volume_fraction"]["value"], "{robust}");
    assert!(runs.iter().all(|r| (0.0..=1.0).contains(&score(r))), "{robust}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn polynomial_end_to_end() {
    let (report, dir) = run_example("polynomial");
    assert_report_and_certificates(&report, &dir);
    // A given ν and c1: the ellipsoid chain rests on an assumption, never a proof.
    let cert = Certificate::load(&dir.join("e_c2_robust.json")).unwrap();
    assert!(!check(&cert).unwrap().assumptions.is_empty());
    std::fs::remove_dir_all(&dir).ok();
}

/// The polynomial example certified by the decrease outside E_c2 (`[levels] lemma`): no
/// inclusion condition, and the certified sets hold E_c2.
#[test]
fn polynomial_end_to_end_with_the_decrease_outside_e_c2() {
    let (report, dir) = run_example_with("polynomial", "\n[levels]\nlemma = \"outside\"\n");
    let neural = assert_report_and_certificates(&report, &dir);
    assert!(neural >= 1, "{report}");
    for m in network_sets(&report) {
        assert_eq!(m["lemma"], "outside");
        let attempts = m["attempts"].as_array().unwrap();
        // The cap the attempts stated is the report's, whether or not they certified.
        let capped = attempts.iter().any(|a| a.as_str().unwrap().contains("within ν ≤"));
        assert_eq!(m["nu_cap"].is_number(), capped, "{m}");
        assert!(attempts.iter().all(|a| !a.as_str().unwrap().contains("c2w2_inclusion")), "{attempts:?}");
        if let Some(file) = m["certificate"].as_str() {
            outside_a_larger_ellipsoid_proves_no_roa(&Certificate::load(&dir.join(file)).unwrap());
        }
    }
    // The plots' legends name the certified sets as unions.
    let legends: String =
        ["roa_nominal.svg", "roa_robust.svg"].iter().map(|f| std::fs::read_to_string(dir.join(f)).unwrap()).collect();
    assert!(legends.contains("∪ E_c2"), "no union in the plots' legends");
    std::fs::remove_dir_all(&dir).ok();
}

/// The decrease outside {ν ≤ 2 c2}, more than the proved E_c2: its condition still checks
/// (its premise only shrank, and the step into the ellipsoid it allows only grew) but the
/// chain does not hold, so no ROA is established from it.
fn outside_a_larger_ellipsoid_proves_no_roa(cert: &Certificate) {
    let mut bad = cert.clone();
    let last = bad.claims.last_mut().unwrap();
    let Claim::DecreaseOutside { c2, hi, epsilon, cap } = &mut last.claim else { panic!("{:?}", last.claim) };
    *c2 *= 2.0;
    last.conditions[0].condition = decrease_outside(&bad.problem, *c2, *cap, *hi, *epsilon);
    let checked = check(&bad).unwrap();
    assert!(!checked.established.iter().any(|e| e.contains("∪")), "{:?}", checked.established);
}

/// The simulation check refutes a set that is not a safe robust ROA (all of X_v: the
/// two-machine DOA is 31 % of it) and passes a small ball around the equilibrium.
#[test]
fn the_simulation_check_refutes_a_set_larger_than_the_doa() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/two_machine.toml");
    let problem = Problem::from_file(&path).unwrap();
    let first_in = |inside: &dyn Fn(&[f64]) -> bool| -> Vec<Vec<f64>> {
        halton_points(&problem.verify, 20_000).into_iter().filter(|x| inside(x)).take(SIMULATED_POINTS).collect()
    };
    let all = simulation_check(&problem, &first_in(&|_| true));
    assert_eq!(all.points, 200);
    assert!(all.failures > 20, "{all:?}");
    let x = all.first_failure.expect("a failing point");
    assert!(x.iter().zip(&problem.verify).all(|(v, [lo, hi])| lo <= v && v <= hi));
    let ball = simulation_check(&problem, &first_in(&|x| x.iter().map(|v| v * v).sum::<f64>() < 0.01));
    assert_eq!((ball.points, ball.failures), (200, 0), "{ball:?}");
}

/// A problem of one state (x⁺ = x − 0.2 (w x − x³), stable for |x| < √w): the pipeline runs,
/// every certificate it names checks, and the ROA plot is a panel whose sets are intervals,
/// each bounded by two vertical lines.
#[test]
fn a_one_state_problem_runs_end_to_end_with_intervals_in_its_plot() {
    let text = "name = \"one\"\n[system]\nstate = [\"x\"]\ndisturbance = { w = [0.4, 0.6] }\n\
                map = [\"x - 0.2*(w*x - x^3)\"]\n[safe]\ng = [\"x^2/4\"]\n[domain]\n\
                learn = [[-1.8, 1.8]]\nverify = [[-1.8, 1.8]]\n[value]\nalpha = \"0.1*nu\"\n";
    let problem = Problem::from_str(text, "one.toml").unwrap().quick();
    let dir = std::env::temp_dir().join(format!("zubov-pipeline-one-{}", std::process::id()));
    let report = run(&problem, &dir, true).unwrap().report;
    for scenario in ["nominal", "robust"] {
        for method in ["ellipsoid", "nominal_nn", "robust_nn"] {
            if let Some(file) = report["scenarios"][scenario][method]["certificate"].as_str() {
                check(&Certificate::load(&dir.join(file)).unwrap()).unwrap_or_else(|e| panic!("{file}: {e}"));
            }
        }
    }
    assert_eq!(report["scenarios"]["robust"]["ellipsoid"]["certified"], true);
    // In the vector plot, E_c1's boundary (orange) is vertical lines: one at each end of
    // its interval, from the bottom of the panel to its top.
    let svg = std::fs::read_to_string(dir.join("roa_robust.svg")).unwrap();
    let lines: Vec<Vec<(i64, i64)>> = svg
        .split("<polyline")
        .filter(|element| element.contains("stroke=\"#F09614\""))
        .map(|element| {
            let points = element.split("points=\"").nth(1).unwrap().split('"').next().unwrap();
            points
                .split_whitespace()
                .map(|p| p.split_once(',').unwrap())
                .map(|(x, y)| (x.parse().unwrap(), y.parse().unwrap()))
                .collect()
        })
        .collect();
    // (The legend's swatch is an orange line of two points.)
    let (swatches, lines): (Vec<_>, Vec<_>) = lines.into_iter().partition(|line| line.len() == 2);
    assert_eq!(swatches.len(), 1, "E_c1 is not in the legend once: {swatches:?}");
    assert_eq!(lines.len(), 2, "E_c1's interval has two ends: {lines:?}");
    for line in &lines {
        assert!(line.iter().all(|p| p.0 == line[0].0), "not vertical: {line:?}");
        let (top, bottom) = (line.iter().map(|p| p.1).min().unwrap(), line.iter().map(|p| p.1).max().unwrap());
        assert!(bottom - top > 300, "{line:?} does not span the panel");
    }
    assert!(svg.contains("E_c1 = {ν ≤ c1}"), "E_c1 is not in the legend");
    std::fs::remove_dir_all(&dir).ok();
}

/// `[levels] nu_weight`: the sets are sublevel sets of V = ω_nn + λ·ν, and every certificate
/// says so and checks.
#[test]
fn polynomial_end_to_end_with_the_value_plus_nu() {
    let (report, dir) = run_example_with("polynomial", "\n[levels]\nlemma = \"outside\"\nnu_weight = 1\n");
    let neural = assert_report_and_certificates(&report, &dir);
    assert!(neural >= 1, "{report}");
    for m in network_sets(&report) {
        assert_eq!(m["nu_weight"], 1.0, "{m}");
        if let Some(file) = m["certificate"].as_str() {
            assert_eq!(Certificate::load(&dir.join(file)).unwrap().subject.nu_weight, Some(1.0));
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
