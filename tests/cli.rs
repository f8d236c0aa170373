//! The command line: `simulate` writes its files; a bad file is a clear error and exit 2.

use std::process::Command;

fn zubov() -> Command {
    Command::new(env!("CARGO_BIN_EXE_zubov"))
}

#[test]
fn simulate_writes_value_data_a_heat_map_and_a_summary() {
    let dir = std::env::temp_dir().join(format!("zubov-cli-{}", std::process::id()));
    let problem = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/two_machine.toml");
    let out = zubov()
        .args(["simulate", problem, "--quick", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("value_data.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("x1,x2,W"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 500);
    assert!(rows
        .iter()
        .all(|r| r.len() == 3 && (0.0..=1.0).contains(&r[2])));
    let png = std::fs::read(dir.join("value.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("simulate.json")).unwrap()).unwrap();
    let f = summary["empirical_doa_fraction"]["value"].as_f64().unwrap();
    assert!(f > 0.1 && f < 0.9, "{f}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_bad_problem_file_is_reported_with_its_line() {
    let dir = std::env::temp_dir().join(format!("zubov-cli-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.toml");
    std::fs::write(
        &file,
        "name = \"b\"\n[system]\nstate = [\"x\"]\nmap = [\"0.5*y\"]\n[domain]\nlearn = [[-1, 1]]\n",
    )
    .unwrap();
    let out = zubov().arg("simulate").arg(&file).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml:4:") && err.contains("undeclared name `y`"),
        "{err}"
    );
    let missing = zubov()
        .args(["simulate", "/nonexistent/problem.toml"])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("cannot read the problem file"));
    std::fs::remove_dir_all(&dir).ok();
}
