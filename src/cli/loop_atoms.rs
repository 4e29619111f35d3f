//! `loops --atoms` and `stream --atoms`: each frame's block of atoms ([`AtomSpec`]), described
//! from its image with the run's descriptor, for a detector whose frames are blocks.

use super::common::{self, Loaded};
use anyhow::{bail, Context, Result};
use l1place::datasets::{parse_sources, Source};
use l1place::features::{
    describe_atoms, describe_views, load_grey, AtomSpec, DescriptorSpec, Extractor,
};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One block of atoms per frame, each atom a descriptor.
pub type Blocks = Vec<Vec<Vec<f64>>>;

/// The blocks of atoms of `loaded`'s frames (one per frame, in order) and the seconds their
/// description took; `None` with one atom per frame. Image sources only.
pub fn frame_blocks(
    loaded: &Loaded,
    spec: DescriptorSpec,
    atoms: &AtomSpec,
) -> Result<Option<(Blocks, f64)>> {
    if *atoms == AtomSpec::One {
        return Ok(None);
    }
    let started = Instant::now();
    let images = matches!(parse_sources(&loaded.sources), Ok(Source::Images(_)));
    if !images || loaded.frames.world.is_some() {
        bail!(
            "--atoms {atoms} needs image sources (a frame's atoms are crops of its image): {}",
            loaded.sources.join(" ")
        );
    }
    let extractor = Extractor::new(spec)?;
    let paths: Vec<PathBuf> = loaded.frames.names.iter().map(PathBuf::from).collect();
    let bar = common::progress_bar(paths.len(), "atoms");
    let blocks = describe_atoms(&extractor, atoms, &paths, &|k| bar.set_position(k as u64))
        .with_context(|| format!("--atoms {atoms}: reading {}", loaded.sources.join(" ")))?;
    bar.finish_and_clear();
    Ok(Some((blocks, started.elapsed().as_secs_f64())))
}

/// The block of atoms of one image (`stream`'s image lines).
pub fn image_block(extractor: &Extractor, atoms: &AtomSpec, path: &Path) -> Result<Vec<Vec<f64>>> {
    let image = load_grey(path)?;
    let views = atoms.views(&image)?;
    Ok(describe_views(extractor, &views)?)
}
