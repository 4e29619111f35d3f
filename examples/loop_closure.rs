//! Online loop closure from a folder of images: each frame is described, handed to the
//! detector, and answered at once (the frames before it are its map).
//! `cargo run --release --example loop_closure -- FOLDER [DESCRIPTOR]`, e.g.
//! `... ../shared/datasets/rtabmap-corridor hog:64x48`.

use anyhow::{Context, Result};
use l1place::datasets::list_images;
use l1place::features::{load_grey, DescriptorSpec, Extractor};
use l1place::tasks::loop_closure::{LoopDetector, LoopSettings};
use std::path::Path;

/// The accepted loops `(frame, earlier frame)` (0-based, in file-name order) of the images in
/// `folder` whose file name does not end in one of `exclude`.
pub fn closed_loops(
    folder: &Path,
    descriptor: &str,
    exclude: &[&str],
) -> Result<Vec<(usize, usize)>> {
    let spec: DescriptorSpec = descriptor.parse()?;
    let extractor = Extractor::new(spec)?;
    let mut detector = LoopDetector::new(LoopSettings::default(), extractor.dim())?;
    let images = list_images(folder)?;
    let mut loops = Vec::new();
    for path in images
        .iter()
        .filter(|p| !exclude.iter().any(|e| p.ends_with(e)))
    {
        let image = load_grey(path).with_context(|| path.display().to_string())?;
        let record = detector.process(&extractor.describe(&image)?)?;
        if let (true, Some(earlier)) = (record.accepted, record.hypothesis) {
            loops.push((record.frame, earlier));
        }
    }
    Ok(loops)
}

pub fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let folder = args
        .get(1)
        .context("usage: loop_closure FOLDER [DESCRIPTOR]")?;
    let descriptor = args.get(2).map_or("hog:64x48", String::as_str);
    let loops = closed_loops(Path::new(folder), descriptor, &[])?;
    for (frame, earlier) in &loops {
        println!("frame {frame} closes a loop with frame {earlier}");
    }
    println!("{} loops", loops.len());
    Ok(())
}
