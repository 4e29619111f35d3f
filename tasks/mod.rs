//! The three applications built on the engine: loop closure, place categorization and
//! keyframe discovery. Tasks take descriptors and return records; they never print.

pub mod categorize;
pub mod keyframes;
pub mod loop_closure;
