//! `l1place match`'s arguments and dispatch: the whole frame fused with region windows
//! ([`super::match_fuse`]; the default on image files, `--fuse auto`), one atom per place
//! ([`super::match_single`]; the default elsewhere, and with `--fuse none`), or blocks of
//! atoms or region windows alone ([`super::matching`]).

use super::loops;
use super::match_fuse::{self, FuseArgs};
use super::matching::{run_blocks, AtomArgs, MatchFields};
use anyhow::{bail, Result};
use clap::{ArgMatches, Args, FromArgMatches};
use l1place::features::AtomSpec;
use l1place::tasks::fusion::FuseForm;

/// Arguments of `l1place match`: those of [`loops::MatchArgs`], [`AtomArgs`] and
/// [`FuseArgs`].
#[derive(Debug)]
pub struct MatchCommand {
    inner: loops::MatchArgs,
    fields: MatchFields,
    atoms: AtomArgs,
    fuse: FuseArgs,
}

impl FromArgMatches for MatchCommand {
    fn from_arg_matches(matches: &ArgMatches) -> Result<Self, clap::Error> {
        Ok(MatchCommand {
            inner: loops::MatchArgs::from_arg_matches(matches)?,
            fields: MatchFields::from_arg_matches(matches)?,
            atoms: AtomArgs::from_arg_matches(matches)?,
            fuse: FuseArgs::from_arg_matches(matches)?,
        })
    }

    fn update_from_arg_matches(&mut self, matches: &ArgMatches) -> Result<(), clap::Error> {
        *self = MatchCommand::from_arg_matches(matches)?;
        Ok(())
    }
}

impl Args for MatchCommand {
    fn augment_args(command: clap::Command) -> clap::Command {
        FuseArgs::augment_args(AtomArgs::augment_args(loops::MatchArgs::augment_args(
            command,
        )))
    }

    fn augment_args_for_update(command: clap::Command) -> clap::Command {
        MatchCommand::augment_args(command)
    }
}

/// Runs `l1place match`.
pub fn run(args: MatchCommand) -> Result<()> {
    let d = &args.fields.detector;
    if d.tau_floor.is_some() || d.null_offset.is_some() {
        bail!(
            "--tau-floor and --null-offset are loops and stream options: match decides each \
             query by its margin at a fixed τ"
        );
    }
    let form = args.fuse.form(&args.fields, &args.atoms);
    if form != FuseForm::None {
        return match_fuse::run(args.fields, &args.atoms, &args.fuse, form);
    }
    if args.atoms.atoms == AtomSpec::One && args.atoms.regions.is_none() {
        return loops::run_match(args.inner);
    }
    run_blocks(args.fields, &args.atoms)
}
