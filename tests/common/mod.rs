//! Shared helpers for the integration tests: where the real datasets are, and the rule that
//! their absence is a skip locally but a failure in CI (`L1PLACE_REQUIRE_DATA=1`).
#![allow(dead_code)]

pub mod loops;
pub mod problems;

use std::path::{Path, PathBuf};

/// The folder holding the real datasets: `$L1PLACE_DATASETS`, else `../shared/datasets`.
pub fn datasets_root() -> PathBuf {
    match std::env::var_os("L1PLACE_DATASETS") {
        Some(path) => PathBuf::from(path),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/datasets"),
    }
}

/// The named dataset folder, or `None` with a one-line skip notice when it is absent.
/// Panics instead of skipping when `L1PLACE_REQUIRE_DATA` is set (CI).
pub fn dataset(name: &str) -> Option<PathBuf> {
    let path = datasets_root().join(name);
    if path.is_dir() {
        return Some(path);
    }
    if std::env::var_os("L1PLACE_REQUIRE_DATA").is_some() {
        panic!(
            "dataset {} is missing and L1PLACE_REQUIRE_DATA is set",
            path.display()
        );
    }
    eprintln!("skipped: dataset {} not found", path.display());
    None
}

/// Runs the `l1place` binary; returns (success, stdout, stderr).
pub fn l1place(args: &[&str]) -> (bool, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_l1place"))
        .args(args)
        .output()
        .expect("the binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Asserts stderr is exactly one `error:` line containing `needle`.
pub fn assert_one_line_error(stderr: &str, needle: &str) {
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line expected: {stderr}");
    assert!(lines[0].starts_with("error:"), "{stderr}");
    assert!(lines[0].contains(needle), "{needle:?} not in {stderr}");
}

/// Asserts the command `base` + `extra` fails with one `error:` line containing `needle`.
pub fn assert_refused(base: &[&str], extra: &[&str], needle: &str) {
    let args = [base, extra].concat();
    let (ok, _, stderr) = l1place(&args);
    assert!(!ok, "{args:?} succeeded");
    assert_one_line_error(&stderr, needle);
}

/// `match --json` of gardens-point's query/ against its reference/ with its ground truth and
/// `extra`, into `out`: the summary.
pub fn gardens_point_match(root: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let (reference, query) = (root.join("reference"), root.join("query"));
    let gt = root.join("gt_pairs.csv");
    let mut args = vec![
        "match",
        "--reference",
        reference.to_str().unwrap(),
        "--query",
        query.to_str().unwrap(),
        "--gt",
        gt.to_str().unwrap(),
        "--json",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    let (ok, stdout, stderr) = l1place(&args);
    assert!(ok, "{stderr}");
    serde_json::from_str(&stdout).expect("summary json")
}

/// Recall@1 of `method` in a `loops`/`match` summary.
pub fn recall_at_1(summary: &serde_json::Value, method: &str) -> f64 {
    summary["methods"][method]["recall_at_1"].as_f64().unwrap()
}

/// The JSON replies of `l1place stream ARGS` to `input` (one JSON line per frame), asserting
/// the run succeeds.
pub fn stream_replies(args: &[&str], input: String) -> Vec<serde_json::Value> {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let mut child = Command::new(env!("CARGO_BIN_EXE_l1place"))
        .arg("stream")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}
