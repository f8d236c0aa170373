//! `zubov paper --quick`: all four of the paper's examples end to end, Table I and Figs. 1–4.

use zubov::pipeline::paper::paper;

#[test]
fn paper_quick_writes_table_one_and_the_four_figures() {
    let out = std::env::temp_dir().join(format!("zubov-paper-{}", std::process::id()));
    let outputs = paper(&out, true, false).unwrap();
    let names = ["two_machine", "polynomial", "rigid_rod", "rational"];
    let reported: Vec<&str> = outputs.iter().map(|o| o.report["problem"].as_str().unwrap()).collect();
    assert_eq!(reported, names);

    let table = std::fs::read_to_string(out.join("table1.md")).unwrap();
    for (k, name) in names.iter().enumerate() {
        // Two network rows with the paper's figures beside ours (the rational example has no
        // NN_nom row in the paper), one comparison row, and the figure of each scenario.
        for network in ["NN_nom", "NN_prop"] {
            let row = table.lines().find(|l| l.starts_with(&format!("| {name} | {network} |")));
            assert!(row.is_some(), "{name} {network} in\n{table}");
        }
        assert_eq!(table.lines().filter(|l| l.starts_with(&format!("| {name} | "))).count(), 3, "{name}");
        for scenario in ["nominal", "robust"] {
            let figure = format!("fig{}_{name}_{scenario}.png", k + 1);
            assert!(std::fs::metadata(out.join(&figure)).is_ok_and(|m| m.len() > 1000), "{figure}");
            assert!(table.contains(&figure), "{figure} not embedded");
        }
    }
    // The paper has no nominal network for the rational example.
    assert!(table.lines().any(|l| l.starts_with("| rational | NN_nom |") && l.ends_with("| — |")));
    assert!(table.contains("Total: "));

    // table1.json holds every run's report, as each run wrote it, and every set reported
    // certified names a certificate that the run re-checked.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("table1.json")).unwrap()).unwrap();
    let examples = json["examples"].as_array().unwrap();
    for (report, name) in examples.iter().zip(names) {
        let written: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join(name).join("report.json")).unwrap()).unwrap();
        assert_eq!(report, &written, "{name}");
        for scenario in ["nominal", "robust"] {
            for method in ["ellipsoid", "nominal_nn", "robust_nn"] {
                let m = &report["scenarios"][scenario][method];
                // Every network set was sampled for its candidates, those that found no ω1
                // too (the rod's networks): the report carries what the sampling found.
                if method != "ellipsoid" {
                    let c = &m["candidates"];
                    assert!(c["samples"].as_u64().is_some_and(|n| n > 0), "{name} {scenario} {method}: {c}");
                    assert!(c["omega1_bar"].as_f64().is_some(), "{name} {scenario} {method}: {c}");
                }
                if m["certified"] == true {
                    assert!(m["check"]["leaves"].as_u64().is_some_and(|n| n > 0), "{name} {scenario} {method}: {m}");
                    assert!(out.join(name).join(m["certificate"].as_str().unwrap()).exists());
                }
            }
        }
    }
    assert!(json["total_s"].as_f64().is_some_and(|t| t > 0.0));
    std::fs::remove_dir_all(&out).ok();
}
