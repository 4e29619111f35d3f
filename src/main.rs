//! The `l1place` binary: parses the command line and hands over to the `cli` module.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    cli::run()
}
