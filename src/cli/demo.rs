//! `l1place demo`: every task on the built-in synthetic world, with its exact ground truth, in
//! a few seconds and with no data to download. Each part runs through the same code path as
//! its own subcommand (the demo just supplies the arguments), so what the demo shows is what
//! the tools do.

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `l1place demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder (default: a new folder under runs/).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The demo's parts: a title and the subcommand arguments after `l1place`.
fn parts() -> Vec<(&'static str, Vec<&'static str>)> {
    vec![
        (
            "loop closure on the synthetic route (8×6 thumbnails, the paper's raw-image basis)",
            vec![
                "loops",
                "synthetic",
                "--descriptor",
                "thumb:8x6",
                "--method",
                "both",
            ],
        ),
        (
            "place categorization of unseen synthetic places (class-sum rule vs 1-NN)",
            vec!["categorize", "--train", "synthetic", "--method", "both"],
        ),
        (
            "keyframe discovery along the synthetic route (GIST)",
            vec!["keyframes", "synthetic"],
        ),
    ]
}

/// Runs `l1place demo`.
pub fn run(args: DemoArgs) -> Result<()> {
    let root = super::common::OutputArgs {
        out: args.out,
        json: false,
    }
    .folder("demo")?;
    let started = std::time::Instant::now();
    for (title, argv) in parts() {
        super::common::emit(&format!("== {title}"));
        let name = argv[0];
        let out = root.join(name);
        let mut full: Vec<String> = std::iter::once("l1place")
            .chain(argv)
            .map(String::from)
            .collect();
        full.push("--out".into());
        full.push(out.display().to_string());
        super::dispatch(super::Cli::try_parse_args(&full)?)?;
    }
    super::common::emit(&format!(
        "demo finished in {:.1} s; summaries and plots under {}",
        started.elapsed().as_secs_f64(),
        root.display()
    ));
    Ok(())
}
