#![doc = include_str!("../README.md")]

pub mod atomic;
pub mod datasets;
pub mod engine;
pub mod eval;
pub mod features;
#[path = "../tasks/mod.rs"]
pub mod tasks;
