//! The command line: `simulate` writes its files and reports its stages; a bad file is a clear
//! error and exit 2.

use std::path::PathBuf;
use std::process::Command;

fn zubov() -> Command {
    Command::new(env!("CARGO_BIN_EXE_zubov"))
}

/// A folder of its own for test `tag`.
fn temp_folder(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("zubov-cli-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `temp_folder(tag)` and the problem file `name` written into it with `text`.
fn problem_file(tag: &str, name: &str, text: &str) -> (PathBuf, PathBuf) {
    let dir = temp_folder(tag);
    let file = dir.join(name);
    std::fs::write(&file, text).unwrap();
    (dir, file)
}

#[test]
fn simulate_writes_value_data_a_heat_map_and_a_summary() {
    let dir = temp_folder("simulate");
    let problem = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/two_machine.toml");
    let out = zubov().args(["simulate", problem, "--quick", "--out"]).arg(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(dir.join("value_data.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("x1,x2,W"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 500);
    assert!(rows.iter().all(|r| r.len() == 3 && (0.0..=1.0).contains(&r[2])));
    let png = std::fs::read(dir.join("value.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("simulate.json")).unwrap()).unwrap();
    let f = summary["empirical_doa_fraction"]["value"].as_f64().unwrap();
    assert!(f > 0.1 && f < 0.9, "{f}");
    // The total is the stage's wall time: its parts, the LMI and α's pilot (`setup`) among them.
    let t = &summary["timings_s"];
    let parts: f64 = ["setup", "value_data", "heat_map", "empirical_doa"].iter().map(|k| t[k].as_f64().unwrap()).sum();
    assert!(t["setup"].as_f64().unwrap() > 0.0 && parts <= t["total"].as_f64().unwrap(), "{t}");
    // stderr is a pipe here, not a terminal: each stage says in a plain line that it is done.
    let log = String::from_utf8_lossy(&out.stderr);
    for stage in ["value data", "heat map", "empirical DOA"] {
        assert!(log.lines().any(|l| l.starts_with(&format!("{stage}: done in "))), "{stage} in {log}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Where E_c2 already covers X_v, no network band can certify more, so none is searched;
/// the run's table says so for each network set, with the last of its attempts.
#[test]
fn run_says_why_a_network_set_is_not_certified() {
    let problem = "name = \"contracting\"\n[system]\nstate = [\"x1\", \"x2\"]\n\
                   map = [\"0.5*x1 + 0.1*x2^2\", \"0.5*x2\"]\n[domain]\nlearn = [[-1, 1], [-1, 1]]\n";
    let (dir, file) = problem_file("why", "contracting.toml", problem);
    let out = zubov().args(["run", "--quick", "--out"]).arg(dir.join("out")).arg(&file).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8_lossy(&out.stdout);
    for set in ["nominal nominal_nn", "nominal robust_nn", "robust nominal_nn", "robust robust_nn"] {
        let line = table.lines().find(|l| l.starts_with(&format!("not certified: {set}: "))).expect(set);
        assert!(line.contains("not searched") && line.contains("no more than E_c2's 1.000"), "{line}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_bad_problem_file_is_reported_with_its_line() {
    let bad = "name = \"b\"\n[system]\nstate = [\"x\"]\nmap = [\"0.5*y\"]\n[domain]\nlearn = [[-1, 1]]\n";
    let (dir, file) = problem_file("bad", "bad.toml", bad);
    let out = zubov().arg("simulate").arg(&file).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml:4:") && err.contains("undeclared name `y`"), "{err}");
    let missing = zubov().args(["simulate", "/nonexistent/problem.toml"]).output().unwrap();
    assert_eq!(missing.status.code(), Some(2));
    let err = String::from_utf8_lossy(&missing.stderr);
    // No line to point at: the file and the reason, without a line number.
    assert!(err.contains("/nonexistent/problem.toml: cannot read the problem file"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The peer's published inclusion, V ≤ 0.126953125 ⇒ V_P < 0.8591392713297208, as
/// `zubov verify` arguments writing its certificate to `out` (with `extra`).
fn peer_inclusion(out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let into = "21.9377*x1^2 + 21.6816*x1*x2 + 33.6321*x2^2 < 0.8591392713297208";
    let out = out.to_str().unwrap();
    peer_args(&[&["--inclusion", "0.126953125", "--into", into, "--out", out][..], extra].concat())
}

fn peer_args(extra: &[&str]) -> std::process::Output {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peer");
    let mut cmd = zubov();
    cmd.arg("verify").arg(format!("{dir}/problem.toml")).arg("--network").arg(format!("{dir}/network.json"));
    cmd.args(extra).output().unwrap()
}

#[test]
fn verify_exit_codes_say_proved_refuted_unknown_and_bad_input() {
    let dir = temp_folder("verify");
    let cert = dir.join("inclusion.json");
    let proved = peer_inclusion(&cert, &[]);
    assert_eq!(proved.status.code(), Some(0), "{}", String::from_utf8_lossy(&proved.stdout));
    assert!(String::from_utf8_lossy(&proved.stdout).contains("verdict   proved"));

    let checked = zubov().arg("check").arg(&cert).output().unwrap();
    assert_eq!(checked.status.code(), Some(0));
    let mut tampered: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&cert).unwrap()).unwrap();
    tampered["network"]["layers"][2]["bias"][0] = serde_json::json!(-1.0);
    let bad = dir.join("tampered.json");
    std::fs::write(&bad, tampered.to_string()).unwrap();
    let rejected = zubov().arg("check").arg(&bad).output().unwrap();
    assert_eq!(rejected.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&rejected.stdout).contains("NOT valid"));

    let smt = zubov().args(["export-smt2"]).arg(&cert).arg("--out").arg(&dir).output().unwrap();
    assert_eq!(smt.status.code(), Some(0));
    assert!(dir.join("inclusion.1.inclusion.smt2").exists());

    let refuted = peer_args(&["--decrease", "0.126953125:0.478515625", "--out", dir.join("x.json").to_str().unwrap()]);
    assert_eq!(refuted.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&refuted.stdout).contains("counterexample"));

    let unknown = peer_args(&["--decrease", "0.126953125:0.4765625", "--max-boxes", "50", "--samples", "0"]);
    assert_eq!(unknown.status.code(), Some(3));

    let bad_input = peer_args(&["--decrease", "0.5:0.1"]);
    assert_eq!(bad_input.status.code(), Some(2));
    let bad_expr = peer_args(&["--inclusion", "0.1", "--into", "x1 + zz < 1"]);
    assert_eq!(bad_expr.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad_expr.stderr).contains("undeclared name `zz`"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn verify_outside_e_c2_reads_nu_from_a_certificate() {
    let dir = temp_folder("outside");
    // ν = the quadratic that {V ≤ 0.126953125} lies in (the peer's inclusion), so outside
    // {ν < 0.859…} V > 0.1269…: the peer band's verdicts carry over, proved up to 0.4765625
    // and refuted at 0.478515625 (where the step does not enter {ν < 0.859…} either).
    let quadratic = "21.9377*x1^2 + 21.6816*x1*x2 + 33.6321*x2^2";
    let inclusion = dir.join("inclusion.json");
    let into = format!("{quadratic} < 0.8591392713297208");
    let proved = peer_args(&["--inclusion", "0.126953125", "--into", &into, "--out", inclusion.to_str().unwrap()]);
    assert_eq!(proved.status.code(), Some(0));
    let mut nu: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&inclusion).unwrap()).unwrap();
    nu["nu"] = serde_json::json!({ "kind": "given", "expr": quadratic });
    let nu_file = dir.join("nu.json");
    std::fs::write(&nu_file, nu.to_string()).unwrap();
    let (nu_path, out) = (nu_file.to_str().unwrap(), dir.join("outside.json"));
    let outside = |band: &[&str]| {
        // One --out file for every claim: each replaces the last.
        let c2 = ["--outside", "0.8591392713297208", "--nu", nu_path, "--out", out.to_str().unwrap(), "--force"];
        peer_args(&[band, &c2].concat())
    };
    let ok = outside(&["--decrease", "0.4765625"]);
    let text = String::from_utf8_lossy(&ok.stdout);
    assert_eq!(ok.status.code(), Some(0), "{text}");
    // This ν's certificate proves an inclusion, not ν's decrease: no E_c2, and it says so.
    let warned = String::from_utf8_lossy(&ok.stderr);
    assert!(warned.contains("proves no decrease of nu: --outside's E_c2 is not established"), "{warned}");
    assert!(text.contains("or nu(f(x,w)) < 0.8591392713297208"), "{text}");
    assert_eq!(zubov().arg("check").arg(&out).output().unwrap().status.code(), Some(0));
    let refuted = outside(&["--decrease", "0.478515625"]);
    assert_eq!(refuted.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&refuted.stdout).contains("or         FAILS"));
    // Within a cap on ν the claim states it, and its certificate checks and says so (alone,
    // without E_c2's chain, it proves the condition but establishes no set).
    let capped = outside(&["--decrease", "0.4765625", "--nu-cap", "1.5"]);
    let text = String::from_utf8_lossy(&capped.stdout);
    assert_eq!(capped.status.code(), Some(0), "{text}");
    assert!(text.contains("0.8591392713297208 <= nu(x) <= 1.5") && text.contains("nu(f(x,w)) <= 1.5"), "{text}");
    let checked = zubov().arg("check").arg(&out).output().unwrap();
    assert_eq!(checked.status.code(), Some(0));
    let checked = String::from_utf8_lossy(&checked.stdout);
    assert!(checked.contains("proved:  V(x) <= 0.4765625, 0.8591392713297208 <= nu(x) <= 1.5  =>"), "{checked}");
    // With a weight on ν, V is the sum, and the claim's line says so.
    let weighted = outside(&["--decrease", "0.4765625", "--nu-weight", "0.001", "--time-limit", "20"]);
    let text = String::from_utf8_lossy(&weighted.stdout);
    assert!(text.contains("where     V = network + 0.001*nu"), "{text}");

    for bad in [
        &["--decrease", "0.2:0.3", "--outside", "0.8", "--nu", nu_path][..],
        &["--decrease", "0.3", "--outside", "0.8"],
        &["--decrease", "0.3", "--outside", "0.8", "--nu", nu_path, "--nu-cap", "0.5"],
        &["--decrease", "0.2:0.3", "--nu-cap", "1.5"],
        &["--decrease", "0.2:0.3", "--nu-weight", "2"],
    ] {
        assert_eq!(peer_args(bad).status.code(), Some(2), "{bad:?}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `check` says what problem a certificate is about, so that one with its safe set deleted
/// no longer reads like the original; with `--problem` it fails unless the certificate's
/// problem is the file's.
#[test]
fn check_says_what_problem_a_certificate_is_about() {
    let dir = temp_folder("check-problem");
    let cert = dir.join("inclusion.json");
    let proved = peer_inclusion(&cert, &[]);
    assert_eq!(proved.status.code(), Some(0), "{}", String::from_utf8_lossy(&proved.stdout));
    let problem = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peer/problem.toml");
    let checked = zubov().arg("check").arg(&cert).args(["--problem", problem]).output().unwrap();
    let text = String::from_utf8_lossy(&checked.stdout);
    assert_eq!(checked.status.code(), Some(0), "{text}");
    for part in ["problem `", "x1+ = ", "x2+ = ", "X: ", "X_v: x1 in [", "the problem of ", "valid: "] {
        assert!(text.contains(part), "{part} in {text}");
    }
    let mut no_safe_set: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&cert).unwrap()).unwrap();
    no_safe_set["problem"]["safe"] = serde_json::json!([]);
    let edited = dir.join("no_safe_set.json");
    std::fs::write(&edited, no_safe_set.to_string()).unwrap();
    let alone = zubov().arg("check").arg(&edited).output().unwrap();
    let alone_text = String::from_utf8_lossy(&alone.stdout);
    assert_eq!(alone.status.code(), Some(0), "the inclusion does not use the safe set");
    assert!(alone_text.contains("X: all of R^n") && alone_text != text, "{alone_text}");
    let against = zubov().arg("check").arg(&edited).args(["--problem", problem]).output().unwrap();
    let against_text = String::from_utf8_lossy(&against.stdout);
    assert_eq!(against.status.code(), Some(1), "{against_text}");
    assert!(against_text.contains("NOT valid") && against_text.contains("the safe set"), "{against_text}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Sizes that cannot fit in memory are refused before any stage starts: exit 2, the file
/// and line of the key, the bytes needed against the bytes available. (A horizon of 10^12
/// aborted on an allocation; a network of 10^8 × 10^8 climbed past 9 GB.)
#[test]
fn sizes_that_cannot_fit_are_refused_with_their_line() {
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/two_machine.toml")).unwrap();
    let line_of = |text: &str, key: &str| 1 + text.lines().position(|l| l.starts_with(key)).unwrap();
    for (from, to, command, what) in [
        ("horizon = 500", "horizon = 1000000000000", "simulate", "[value] horizon = 1000000000000"),
        ("trajectories = 1000", "trajectories = 100000000000", "run", "[value] trajectories = 100000000000"),
    ] {
        assert!(base.contains(from), "{from}");
        let text = base.replacen(from, to, 1);
        let (dir, file) = problem_file("oversize", "oversize.toml", &text);
        let out = zubov().arg(command).arg(&file).arg("--out").arg(dir.join("out")).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        let at = format!("oversize.toml:{}: ", line_of(&text, to));
        assert!(err.contains(&at) && err.contains(what) && err.contains("available"), "{at} {what} in {err}");
        std::fs::remove_dir_all(&dir).ok();
    }
    let hidden = base.lines().find(|l| l.starts_with("hidden =")).unwrap();
    let text = base.replacen(hidden, "hidden = [100000000, 100000000]", 1);
    let (dir, file) = problem_file("oversize-net", "net.toml", &text);
    let out = zubov().arg("train").arg(&file).arg("--out").arg(dir.join("out")).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("net.toml:{}: the training needs", line_of(&text, "hidden ="))), "{err}");
    std::fs::remove_dir_all(&dir).ok();
    let boxes = peer_args(&["--decrease", "0.1:0.2", "--max-boxes", "100000000000000"]);
    let err = String::from_utf8_lossy(&boxes.stderr);
    assert_eq!(boxes.status.code(), Some(2), "{err}");
    assert!(err.contains("--max-boxes 100000000000000 needs about"), "{err}");
}

/// No command replaces what it should not: `verify --out` an existing file is an error
/// unless `--force`; a pipeline command into a folder that holds another problem's results
/// (certificates among them) is an error unless `--force`; `export-smt2` writes every
/// condition to a file of its own, two of one name included (E_c2's decrease and the
/// network's were both `decrease.smt2`, the second over the first).
#[test]
fn no_command_replaces_what_it_should_not() {
    let dir = temp_folder("replace");
    let examples = concat!(env!("CARGO_MANIFEST_DIR"), "/examples");
    let folder = dir.join("results");
    let ellipsoid = |name: &str, force: bool| {
        let mut cmd = zubov();
        cmd.arg("ellipsoid").arg(format!("{examples}/{name}.toml")).arg("--quick").arg("--out").arg(&folder);
        if force {
            cmd.arg("--force");
        }
        cmd.output().unwrap()
    };
    assert_eq!(ellipsoid("two_machine", false).status.code(), Some(0));
    assert_eq!(ellipsoid("two_machine", false).status.code(), Some(0), "a rerun replaces its own results");
    let other = ellipsoid("polynomial", false);
    let err = String::from_utf8_lossy(&other.stderr);
    assert_eq!(other.status.code(), Some(2), "{err}");
    assert!(err.contains("holds the results of problem `two_machine`") && err.contains("--force"), "{err}");
    let cert = folder.join("e_c2_robust.json");
    assert!(std::fs::read_to_string(&cert).unwrap().contains("\"two_machine\""), "nothing was replaced");

    // A certificate with two conditions named `decrease`: one file each.
    let mut twice: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&cert).unwrap()).unwrap();
    let claims = twice["claims"].as_array_mut().unwrap();
    claims.push(claims[1].clone());
    let doubled = dir.join("doubled.json");
    std::fs::write(&doubled, twice.to_string()).unwrap();
    let smt = zubov().arg("export-smt2").arg(&doubled).arg("--out").arg(&dir).output().unwrap();
    assert_eq!(smt.status.code(), Some(0));
    for file in ["doubled.1.box_in_safe_set.smt2", "doubled.2.decrease.smt2", "doubled.3.decrease.smt2"] {
        assert!(dir.join(file).exists(), "{file}");
    }
    assert_eq!(ellipsoid("polynomial", true).status.code(), Some(0), "--force writes over them");

    let out = dir.join("inclusion.json");
    assert_eq!(peer_inclusion(&out, &[]).status.code(), Some(0));
    let again = peer_inclusion(&out, &[]);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("exists: give --force"));
    assert_eq!(peer_inclusion(&out, &["--force"]).status.code(), Some(0));
    std::fs::remove_dir_all(&dir).ok();
}

/// A ReLU network trained elsewhere: V = |x1| + |x2| as relu(±x1) + relu(±x2), for the
/// contraction x⁺ = x/2 on [−1, 1]². V(f) − V = −V/2, so its decrease on 0.1 ≤ V ≤ 1 is
/// proved (and the certificate, ReLU layers and all, re-checks); {V ≤ 1.5} reaches x1 = 1,
/// so its inclusion in {x1 < 0.9} is refuted with a real point, and {V ≤ 0.8}'s is proved.
#[test]
fn verify_proves_and_refutes_a_relu_networks_claims() {
    let problem = "name = \"halving\"\n[system]\nstate = [\"x1\", \"x2\"]\nmap = [\"x1/2\", \"x2/2\"]\n\
                   [domain]\nlearn = [[-1, 1], [-1, 1]]\n";
    let (dir, file) = problem_file("relu", "halving.toml", problem);
    let network = r#"{"activation": "relu", "layers": [
        {"weight": [[1, 0], [-1, 0], [0, 1], [0, -1]], "bias": [0, 0, 0, 0]},
        {"weight": [[1, 1, 1, 1]], "bias": [0]}]}"#;
    std::fs::write(dir.join("relu.json"), network).unwrap();
    let verify = |args: &[&str]| {
        let mut cmd = zubov();
        cmd.arg("verify").arg(&file).arg("--network").arg(dir.join("relu.json")).args(args);
        cmd.arg("--out").arg(dir.join("certificate.json")).arg("--force").output().unwrap()
    };
    let decrease = verify(&["--decrease", "0.1:1"]);
    assert_eq!(decrease.status.code(), Some(0), "{}", String::from_utf8_lossy(&decrease.stdout));
    let checked = zubov().arg("check").arg(dir.join("certificate.json")).output().unwrap();
    assert_eq!(checked.status.code(), Some(0), "{}", String::from_utf8_lossy(&checked.stdout));
    let saved = std::fs::read_to_string(dir.join("certificate.json")).unwrap();
    assert!(saved.contains("\"relu\""), "the certificate names the activation");
    let inside = verify(&["--inclusion", "0.8", "--into", "x1 < 0.9"]);
    assert_eq!(inside.status.code(), Some(0), "{}", String::from_utf8_lossy(&inside.stdout));
    let outside = verify(&["--inclusion", "1.5", "--into", "x1 < 0.9"]);
    let text = String::from_utf8_lossy(&outside.stdout);
    assert_eq!(outside.status.code(), Some(1), "{text}");
    assert!(text.contains("counterexample"), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}
