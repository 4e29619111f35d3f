//! Sparse ℓ1 data association for robotics. One lasso engine,
//! `min_α λ‖α‖₁ + ½‖[A I] α − b‖²` over a dictionary `A` of earlier observations (one column
//! each) and the identity (innovation), answers three questions a mapping system asks of every
//! new observation `b`: has this place been seen before (loop closure, place recognition), what
//! kind of place is it (categorization), and does it say something the map cannot (keyframes).
//!
//! * [`engine`]: dictionaries, the homotopy solver, Clarabel forms and the optimality
//!   certificate; it knows nothing of images or tasks.
//! * [`features`]: image descriptors (`thumb`, `hog`, `gist`, `centrist`, …) and their specs.
//! * [`datasets`]: image folders, feature matrices, ground truth, maps, the synthetic world.
//! * [`eval`]: precision–recall, confusion matrices, CSV output and plots.
//! * [`tasks`]: loop closure ([`tasks::loop_closure::LoopDetector`]), place recognition,
//!   categorization and keyframe selection on top of the engine.
//!
//! The `cli` feature (on by default) adds clap's derives to the choice enums and builds the
//! `l1place` binary; `default-features = false` is the library alone. The README is the user
//! guide; its Rust example runs as a doctest here.
//!
//! ```
//! use l1place::engine::{Dictionary, Homotopy, Normalization, Problem, Solver};
//!
//! let a = [1.0, 1.0, 0.0, /**/ 0.0, 1.0, 1.0];
//! let dictionary = Dictionary::from_col_major(3, 2, &a, Normalization::Normalize)?;
//! let solution = Homotopy::default().solve(&Problem::lasso(&dictionary, &[0.0, 0.7, 0.7], 0.05)?)?;
//! assert!(solution.x[1].abs() > solution.x[0].abs());
//! # Ok::<(), l1place::engine::EngineError>(())
//! ```

pub mod atomic;
pub mod datasets;
pub mod engine;
pub mod eval;
pub mod features;
#[path = "../tasks/mod.rs"]
pub mod tasks;

/// The README's code blocks, compiled and run as doctests (every README example runs).
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
