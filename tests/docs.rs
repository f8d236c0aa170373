//! The documentation stays true: every `zubov` command and flag that the README and docs/
//! show exists in the build's `--help`, and the README's tutorial shows the example file as
//! it is and the output that the build prints for it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn zubov() -> Command {
    Command::new(env!("CARGO_BIN_EXE_zubov"))
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The README and every Markdown file of docs/, with their text.
fn documents() -> Vec<(PathBuf, String)> {
    let mut paths = vec![root().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    paths.extend(docs);
    paths.into_iter().map(|p| (p.clone(), std::fs::read_to_string(&p).unwrap())).collect()
}

/// Every command line a document shows: the text after `zubov ` in each inline code span and
/// in each line of a fenced block (lines ending in `\` joined with the next).
fn command_lines(text: &str) -> Vec<String> {
    let mut lines = Vec::new();
    let mut fenced = false;
    let mut pending = String::new();
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            pending.push_str(line.trim_end_matches('\\'));
            if !line.ends_with('\\') {
                lines.extend(after_zubov(&pending));
                pending.clear();
            }
        } else {
            let spans = line.split('`').skip(1).step_by(2);
            lines.extend(spans.flat_map(after_zubov));
        }
    }
    lines
}

/// What follows each `zubov ` in `s`, up to a comment.
fn after_zubov(s: &str) -> Vec<String> {
    let s = s.split(" # ").next().unwrap_or("");
    let starts: Vec<usize> = s
        .match_indices("zubov ")
        .map(|(i, _)| i)
        .filter(|&i| i == 0 || !s[..i].ends_with(|c: char| c.is_alphanumeric() || c == '_' || c == '/' || c == '-'))
        .collect();
    starts.iter().map(|&i| s[i + "zubov ".len()..].to_string()).collect()
}

fn help(subcommand: Option<&str>) -> String {
    let out = zubov().args(subcommand.into_iter().chain(["--help"])).output().unwrap();
    assert!(out.status.success(), "zubov {subcommand:?} --help failed");
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn every_command_and_flag_the_documents_show_exists() {
    let top = help(None);
    let mut helps: BTreeMap<String, String> = BTreeMap::new();
    let mut checked = 0;
    for (path, text) in documents() {
        for line in command_lines(&text) {
            let words: Vec<&str> =
                line.split_whitespace().map(|w| w.trim_matches(|c| "[](),;.'`".contains(c))).collect();
            let Some(&first) = words.first() else { continue };
            if first.starts_with('<') || first == "…" {
                continue; // a placeholder: `zubov <command> --help`
            }
            let subcommand = (!first.starts_with('-') && !first.contains('/') && !first.contains('.')).then_some(first);
            if let Some(sub) = subcommand {
                assert!(
                    top.contains(&format!("\n  {sub} ")),
                    "{}: `zubov {line}` names no command `{sub}`",
                    path.display()
                );
            }
            let key = subcommand.unwrap_or("").to_string();
            let text = helps.entry(key).or_insert_with(|| help(subcommand));
            for flag in words.iter().filter(|w| w.starts_with("--") && w.len() > 2) {
                let flag = flag.split('=').next().unwrap();
                assert!(
                    text.contains(&format!("{flag} ")) || text.contains(&format!("{flag}\n")),
                    "{}: `zubov {line}`: {flag} is not in `zubov {} --help`",
                    path.display(),
                    subcommand.unwrap_or("")
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 30, "only {checked} flags found: is the scan still reading the documents?");
}

#[test]
fn a_misspelt_flag_in_a_document_would_be_found() {
    let lines = command_lines(
        "Call `zubov verify P --network N --decrese 0:1` or\n```\n$ zubov check \\\n  --problem F\n```\n",
    );
    assert_eq!(lines, ["verify P --network N --decrese 0:1", "check   --problem F"]);
    assert!(!help(Some("verify")).contains("--decrese "), "the scan's premise: a wrong flag is absent from --help");
}

/// The fenced block that follows the first line of `text` containing `marker`.
fn block_after<'a>(text: &'a str, marker: &str) -> &'a str {
    let from = text.find(marker).unwrap_or_else(|| panic!("README has no `{marker}`"));
    let open = from + text[from..].find("```").unwrap();
    let body = open + text[open..].find('\n').unwrap() + 1;
    &text[body..body + text[body..].find("```").unwrap()]
}

/// The README's tutorial: its problem file is `examples/van_der_pol.toml` verbatim, and the
/// run's table, DOA and simulation lines, and the check's verdicts, are what the build prints.
#[test]
fn the_readme_tutorial_is_what_the_build_reads_and_prints() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let file = root().join("examples/van_der_pol.toml");
    assert_eq!(block_after(&readme, "**1. Write the problem.**"), std::fs::read_to_string(&file).unwrap());

    let dir = std::env::temp_dir().join(format!("zubov-docs-tutorial-{}", std::process::id()));
    let out = zubov().arg("run").arg(&file).arg("--out").arg(&dir).arg("--force").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let printed = String::from_utf8(out.stdout).unwrap();
    let shown = block_after(&readme, "**2. Run it.**");
    let deterministic =
        |l: &&str| !l.starts_with("zubov check:") && !l.starts_with("times") && !l.starts_with("report:");
    let printed: Vec<&str> = printed.lines().filter(deterministic).collect();
    assert_eq!(
        shown.lines().collect::<Vec<_>>(),
        printed,
        "README's run output (regenerate it from `zubov run examples/van_der_pol.toml`)"
    );

    let check = zubov().arg("check").arg(dir.join("robust_nn_robust.json")).output().unwrap();
    assert!(check.status.success());
    let checked = String::from_utf8(check.stdout).unwrap();
    let verdicts = |s: &str| -> Vec<String> {
        let untimed = |l: &str| l.strip_prefix("valid:").map_or(l, |v| v.split(" in ").next().unwrap()).to_string();
        s.lines().filter(|l| l.starts_with("valid:") || l.starts_with("  proved:")).map(untimed).collect()
    };
    let shown = block_after(&readme, "**4. Check the certificate.**");
    assert_eq!(verdicts(shown), verdicts(&checked), "README's check output");
    let _ = std::fs::remove_dir_all(&dir);
}
