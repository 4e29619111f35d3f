//! Command-line front end: clap definitions and the thin glue from arguments to tasks. This is
//! the only place that prints, owns progress bars and decides exit codes.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Sparse ℓ1 data association for robotics.
#[derive(Debug, Parser)]
#[command(name = "l1place", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
enum Command {
    /// Print the version of the engine.
    Version,
}

/// Parses the command line, runs the subcommand, prints errors as one line.
pub fn run() -> ExitCode {
    let cli = Cli::parse();
    let outcome: anyhow::Result<()> = match cli.command {
        Command::Version => {
            println!("l1place {}", env!("CARGO_PKG_VERSION"));
            Ok(())
        }
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
