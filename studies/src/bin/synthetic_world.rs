//! Dumps the truth of a built-in synthetic world (the one `l1place loops synthetic --seed S
//! --density D` plays) as CSV on stdout: one line per frame with its pose, place, visit and
//! type, and the place's designed twin (the earlier place it is a near-copy of, empty if none).
//! Used to classify the false loops of decision 23-loop-round4's addendum.
//!
//! `cargo run --release -p l1place-studies --bin synthetic_world -- SEED DENSITY`

use anyhow::{bail, Context, Result};
use l1place::datasets::{generate, SyntheticConfig};
use std::io::{BufWriter, Write};

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() != 2 {
        bail!("usage: synthetic_world SEED DENSITY");
    }
    let config = SyntheticConfig {
        seed: args[0].parse().context("SEED")?,
        density: args[1].parse().context("DENSITY")?,
        ..SyntheticConfig::default()
    };
    config.validate()?;
    let world = generate(&config);
    let mut out = BufWriter::new(std::io::stdout().lock());
    writeln!(out, "frame,x,y,place,visit,type,twin_of")?;
    for i in 0..world.len() {
        let p = world.place[i];
        let twin = world.twin_of[p].map(|q| q.to_string()).unwrap_or_default();
        let [x, y] = world.poses[i];
        let (v, t) = (world.visit[i], world.place_type[i]);
        writeln!(out, "{i},{x:.4},{y:.4},{p},{v},{t},{twin}")?;
    }
    out.flush()?;
    Ok(())
}
