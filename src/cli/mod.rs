//! Command-line front end: clap definitions and the thin glue from arguments to tasks. This is
//! the only place that prints, owns progress bars and decides exit codes.

mod categorize;
mod common;
mod demo;
mod describe;
mod interrupt;
mod keyframes;
mod loop_atoms;
mod loop_flags;
mod loop_map;
mod loop_report;
mod loops;
mod match_command;
mod match_fuse;
mod match_single;
mod matching;
mod solve;
mod stream;

use clap::parser::ValueSource;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use std::process::ExitCode;

/// Sparse ℓ1 data association for robotics: loop closure, place categorization and keyframe
/// discovery from one lasso engine, on any descriptor, online.
#[derive(Debug, Parser)]
#[command(name = "l1place", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

impl Cli {
    /// Parses an argument vector (used by `demo` to run the other subcommands).
    fn try_parse_args(args: &[String]) -> anyhow::Result<Cli> {
        Ok(Cli::try_parse_from(args)?)
    }
}

/// The subcommands.
#[derive(Debug, Subcommand)]
enum Command {
    /// All tasks on the built-in synthetic world, with its exact ground truth.
    Demo(demo::DemoArgs),
    /// Solve lasso / basis pursuit / BPDN for observations against a dictionary.
    #[command(after_help = common::LAMBDA_RULE_HELP)]
    Solve(solve::SolveArgs),
    /// Online loop-closure detection over the frames of SOURCE... played in order.
    #[command(after_help = common::LAMBDA_RULE_HELP)]
    Loops(loops::LoopsArgs),
    /// Place recognition of a query traversal against a fixed reference map.
    ///
    /// On image files each query set is located by the whole frame (--descriptor) or by HOG
    /// region windows, whichever gives its nearest places the larger margin (--fuse auto).
    #[command(after_help = common::LAMBDA_RULE_HELP)]
    Match(Box<match_command::MatchCommand>),
    /// Write the descriptors of SOURCE... as a .npy matrix, one row per frame.
    #[command(after_help = common::LAMBDA_RULE_HELP)]
    Describe(describe::DescribeArgs),
    /// Online loop closure over JSON lines on stdin (descriptors or image paths), one JSON
    /// line per frame on stdout; --map keeps the map across runs.
    #[command(after_help = common::LAMBDA_RULE_HELP)]
    Stream(stream::StreamArgs),
    /// Place categorization of labelled test images against labelled training images.
    #[command(after_help = common::LAMBDA_RULE_HELP)]
    Categorize(categorize::CategorizeArgs),
    /// Online keyframe discovery: by default the content stride (a frame every 6 frames that
    /// moved); --selector l1 keeps the frames the keyframes so far cannot explain.
    #[command(after_help = common::LAMBDA_RULE_HELP)]
    Keyframes(keyframes::KeyframesArgs),
}

/// Runs one parsed command.
fn dispatch(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Demo(args) => demo::run(args),
        Command::Solve(args) => solve::run(args),
        Command::Loops(args) => loops::run_loops(args),
        Command::Match(args) => match_command::run(*args),
        Command::Describe(args) => describe::run(args),
        Command::Stream(args) => stream::run(args),
        Command::Categorize(args) => categorize::run(args),
        Command::Keyframes(args) => keyframes::run(args),
    }
}

/// Parses the command line (noting whether `--descriptor` was spelled out, so a matrix SOURCE
/// can imply `file`), runs the subcommand, prints errors as one line.
pub fn run() -> ExitCode {
    let matches = Cli::command().get_matches();
    let given = matches.subcommand().is_some_and(|(_, sub)| {
        sub.ids().any(|id| id == "descriptor")
            && sub.value_source("descriptor") == Some(ValueSource::CommandLine)
    });
    common::note_descriptor_given(given);
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(cli) => cli,
        Err(error) => error.exit(),
    };
    if let Err(error) = interrupt::install() {
        eprintln!("warning: cannot handle SIGINT/SIGTERM: {error}");
    }
    let result = dispatch(cli);
    if let Err(error) = &result {
        eprintln!("error: {}", common::error_line(error));
    }
    // A run stopped by a signal says so in its exit code, whatever it could still write.
    match (interrupt::requested(), result) {
        (Some(signal), _) => ExitCode::from(interrupt::exit_code(signal)),
        (None, Ok(())) => ExitCode::SUCCESS,
        (None, Err(_)) => ExitCode::FAILURE,
    }
}
