//! The integration tests, one binary (as ripgrep's tests/tests.rs): one module per area, the
//! shared helpers in `common` (datasets, the CLI binary, generated problems) and `exact_path`
//! (the lasso path written out). `cargo test --release NAME::` runs one area, e.g. `cli::`.

mod common;
mod exact_path;

mod camera_step;
mod categorize;
mod categorize_kernel;
mod checkpoints;
mod clarabel;
mod cli;
mod cli_consistency;
mod content_stride;
mod crosscheck;
mod datasets;
mod eval;
mod examples;
mod features;
mod homotopy;
mod hostile;
mod interrupt;
mod keyframes;
mod loop_atoms;
mod loop_chance;
mod loop_closure;
mod loop_null;
mod map;
mod map_session;
mod match_descriptor;
mod match_fusion;
mod match_regions;
mod outside_map;
mod properties;
mod skipped;
mod stream;
mod synthetic;
mod working_set;
