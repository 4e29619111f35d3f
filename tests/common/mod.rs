//! Shared helpers for the integration tests: where the real datasets are, and the rule that
//! their absence is a skip locally but a failure in CI (`L1PLACE_REQUIRE_DATA=1`).
#![allow(dead_code)]

pub mod problems;

use std::path::PathBuf;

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
