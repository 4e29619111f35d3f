//! Command-line front end: clap definitions and the thin glue from arguments to tasks. This is
//! the only place that prints, owns progress bars and decides exit codes.

mod categorize;
mod common;
mod keyframes;
mod loops;
mod solve;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Sparse ℓ1 data association for robotics: loop closure, place categorization and keyframe
/// discovery from one lasso engine, on any descriptor, online.
#[derive(Debug, Parser)]
#[command(name = "l1place", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
enum Command {
    /// Solve lasso / basis pursuit / BPDN for observations against a dictionary.
    Solve(solve::SolveArgs),
    /// Online loop-closure detection over the frames of SOURCE... played in order.
    Loops(loops::LoopsArgs),
    /// Place recognition of a query traversal against a fixed reference map.
    Match(loops::MatchArgs),
    /// Place categorization of labelled test images against labelled training images.
    Categorize(categorize::CategorizeArgs),
    /// Online keyframe discovery: keep the frames the keyframes so far cannot explain.
    Keyframes(keyframes::KeyframesArgs),
}

/// Parses the command line, runs the subcommand, prints errors as one line.
pub fn run() -> ExitCode {
    let cli = Cli::parse();
    let outcome = match cli.command {
        Command::Solve(args) => solve::run(args),
        Command::Loops(args) => loops::run_loops(args),
        Command::Match(args) => loops::run_match(args),
        Command::Categorize(args) => categorize::run(args),
        Command::Keyframes(args) => keyframes::run(args),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
